"""Semi-active damper control laws of the paper (eqs 32-36, 40, 41, 45), by name.

Every law maps one corner's sensor values to a damping coefficient [N s/m]:

* ``z2d``, ``z1d``: body and wheel vertical velocity [m/s] (positive up);
* ``z2dd``, ``z1dd``: body and wheel vertical acceleration [m/s^2];
* ``v_d = z2d - z1d``: damper stroke velocity [m/s].

"c_max when the condition holds, else c_min" for the switching laws:

============================ ========================================= =========
strategy                     c_max when                                paper
============================ ========================================= =========
``sh``                       ``z2d * v_d > 0``                         eq 32
``gh``                       ``z1d * v_d < 0``                         eq 33
``add`` (body)               ``z2dd * v_d > 0``                        eq 34
wheel ADD (in ``gh-add``)    ``z1dd * v_d < 0``                        eq 41
``sh-add``                   ADD if ``z2dd^2 - b2^2 z2d^2 >= 0`` else SH  eq 36
``gh-add``                   GH if ``z1dd^2 - b1^2 z1d^2 >= 0`` else wheel ADD  eq 40
``improved-sh-gh-add``       SH-ADD if ``z1dd > 0``, GH-ADD if ``z1dd < 0``  eq 45
``mixed-sh-gh``              continuous, see :func:`mixed_sh_gh`        eq 35
``clipped-hybrid``           continuous, see :func:`clipped_hybrid`     (none)
============================ ========================================= =========

``clipped-hybrid`` is not the paper's: it is the clipped (semi-active) realisation of an ideal
linear damper plus sky-hook plus ground-hook, a continuous family that contains passive
(gain 0) and so lets the tuning (:mod:`pipeline.tune`) answer whether any setting beats passive
on both road and comfort.

Choices where the paper's typography is not physical (documented per function):

* eqs 36 and 40 print ``beta * v^2``; only ``b^2 * v^2`` is dimensionally consistent (b is an
  angular crossover frequency [rad/s], Savaresi & Spelta 2007). We use ``b^2``.
* b1 = 2 pi w4 and b2 = 2 pi w1 come from the car (:func:`models.vehicle.switching_thresholds`).
* eq 35 prints ``+ (1 - u) c_g z1'``; the ground-hook force opposes the wheel velocity, so the
  ground term is ``-z1'`` (physics notes, section 2).
* eq 45 leaves ``z1dd == 0`` open; we use SH-ADD there (the road-protecting GH-ADD branch is for
  a wheel accelerating downwards, i.e. ``z1dd < 0`` strictly, as printed).
* Equality in eqs 32-34 and 41 (a product exactly 0) selects c_min: the damper is not asked for
  force when it would do no work.

Controller realisation (:class:`ControllerOptions`): the laws read sampled sensors; the command
is held between samples (zero-order hold, 1 kHz default); accelerations are those measured at the
previous controller sample, which breaks the algebraic loop between ADD and the acceleration it
causes; an optional first-order lag models the damper's own response (default off).

The laws are one table, :data:`LAWS`: a row per strategy with its name, report label and colour,
equation numbers, whether it reads accelerations, and its compiled function. Everything else is
derived from it: :data:`STRATEGIES` (the names; a name's index is its compiled code), the
integrators' need to measure accelerations (:func:`reads_acceleration`), the report's labels and
colours and the command-line help (:func:`strategy_help`). The compiled kernel
:func:`damping_law`, shared by the quarter-car and the train integrators, has one branch per row
and raises on any other code.

Adding a law: write its function with the common signature (``passive_law`` ...), add its row to
:data:`LAWS` and its branch to :func:`damping_law`; ``tests/test_control_table.py`` fails until
all three exist and ``reads_acceleration`` says what the function reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from models.errors import InputError

MIXED_WEIGHT = 0.3
"""Weight u of sky-hook against ground-hook in mixed SH-GH (eq 35), the paper's value."""

ROUTE_DAMPER_TIME_CONSTANT_S = 0.010
"""Damper lag of route assessments [s] (``[control]`` default): the fast end of what real
semi-active dampers deliver (MR dampers 10-25 ms, Koo et al. 2004; valve dampers 10-20 ms).
The paper's case keeps the ideal damper (0 s)."""

ROUTE_MIN_DWELL_S = 0.010
"""Minimum dwell between switches of route assessments [s] (``[control]`` default): a valve
is not asked to switch again before it has responded (one time constant). Assumed."""

@dataclass(frozen=True)
class ControllerOptions:
    """How a control law is realised in the integrators.

    Parameters
    ----------
    sample_rate_hz : float
        Controller sample rate [Hz]; the command is held between samples (zero-order hold).
        Default 1000 Hz, the usual rate of semi-active damper controllers. Must be at most the
        integration rate; it is rounded to a whole number of integration steps.
    damper_time_constant_s : float
        First-order lag of the damper between command and delivered damping [s]; 0 (default,
        the paper's ideal damper) means the damper follows the command at once. Real dampers:
        MR dampers respond in about 10-25 ms (Koo, Goncalves and Ahmadian 2004, "A
        comprehensive analysis of the response time of MR dampers", Smart Mater. Struct. 13,
        351-358), continuously variable valves in about 10-20 ms; routes use 10 ms
        (:data:`ROUTE_DAMPER_TIME_CONSTANT_S`).
    min_dwell_s : float
        Minimum time between two switches of the command [s]; a switch asked for sooner is not
        made (the command is held). 0 (default) means none. A switch is a change of more than
        half of c_max - c_min, as counted in the results.
    mixed_weight : float
        Weight u of eq 35, 0 <= u <= 1 (default 0.3, the paper's).
    mixed_gain : float or None
        Gain G of eq 35 [N s/m] (the sky- and ground-hook coefficients c_sky = c_g = G);
        None (default) uses the car's c_max.
    """

    sample_rate_hz: float = 1000.0
    damper_time_constant_s: float = 0.0
    mixed_weight: float = MIXED_WEIGHT
    mixed_gain: float | None = None
    min_dwell_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be > 0, got {self.sample_rate_hz!r}")
        if not (math.isfinite(self.damper_time_constant_s) and self.damper_time_constant_s >= 0):
            raise ValueError(
                f"damper_time_constant_s must be >= 0, got {self.damper_time_constant_s!r}")
        if not (0.0 <= self.mixed_weight <= 1.0):
            raise ValueError(f"mixed_weight must be in [0, 1], got {self.mixed_weight!r}")
        if self.mixed_gain is not None and not (self.mixed_gain >= 0):
            raise ValueError(f"mixed_gain must be >= 0, got {self.mixed_gain!r}")
        if not (math.isfinite(self.min_dwell_s) and self.min_dwell_s >= 0):
            raise ValueError(f"min_dwell_s must be >= 0, got {self.min_dwell_s!r}")

    def dwell_steps(self, dt: float) -> int:
        """Integration steps of ``min_dwell_s`` at step ``dt`` (0: no dwell)."""
        return int(math.ceil(self.min_dwell_s / dt - 1e-9)) if self.min_dwell_s > 0 else 0

    def hold_steps(self, dt: float) -> int:
        """Integration steps per controller sample for step ``dt`` [s]."""
        n = int(round(1.0 / (self.sample_rate_hz * dt)))
        if n < 1:
            raise ValueError(
                f"sample_rate_hz ({self.sample_rate_hz!r}) exceeds the integration rate 1/dt "
                f"({1.0 / dt:g} Hz); lower sample_rate_hz or dt")
        return n


LAW_PARAMETERS = ("c_passive", "c_min", "c_max", "b1", "b2", "u", "gain")
"""Every parameter a law can be given (:class:`LawParams`), in the compiled laws' order."""


@dataclass(frozen=True)
class LawParams:
    """One law's own parameter values (tuned per route); None keeps the vehicle's value.

    Parameters
    ----------
    c_passive : float, optional
        Passive damping [N s/m]; the base damping of ``clipped-hybrid``.
    c_min, c_max : float, optional
        The range the law commands [N s/m]; it must lie inside the damper's physical range
        (the vehicle's ``c_min``, ``c_max``), checked where the law is applied.
    b1, b2 : float, optional
        Crossover angular frequencies of GH-ADD (eq 40) and SH-ADD (eq 36) [rad/s]; default
        2 pi w4 and 2 pi w1 of each car (:func:`models.vehicle.switching_thresholds`).
    u : float, optional
        Sky-hook weight of eq 35 and of ``clipped-hybrid``, 0 <= u <= 1.
    gain : float, optional
        Gain G of eq 35 and of ``clipped-hybrid`` [N s/m].

    Raises
    ------
    ValueError
        Naming the field when a value is negative, not finite, u is outside [0, 1], a crossover
        frequency is not positive, or c_min exceeds c_max.
    """

    c_passive: float | None = None
    c_min: float | None = None
    c_max: float | None = None
    b1: float | None = None
    b2: float | None = None
    u: float | None = None
    gain: float | None = None

    def __post_init__(self) -> None:
        for f in LAW_PARAMETERS:
            v = getattr(self, f)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0:
                raise ValueError(f"LawParams.{f} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, f, float(v))
        for f in ("b1", "b2"):
            if getattr(self, f) is not None and getattr(self, f) <= 0:
                raise ValueError(f"LawParams.{f} must be > 0 rad/s, got {getattr(self, f)!r}")
        if self.u is not None and self.u > 1:
            raise ValueError(f"LawParams.u must be in [0, 1], got {self.u!r}")
        if self.c_min is not None and self.c_max is not None and self.c_min > self.c_max:
            raise ValueError(f"LawParams.c_min ({self.c_min!r}) exceeds c_max ({self.c_max!r})")

    def given(self) -> dict[str, float]:
        """The parameters set (not None), in :data:`LAW_PARAMETERS` order."""
        return {f: getattr(self, f) for f in LAW_PARAMETERS if getattr(self, f) is not None}

    def resolve(self, c_passive: float, c_min: float, c_max: float, b1: float, b2: float,
                u: float, gain: float) -> tuple[float, ...]:
        """(c_passive, c_min, c_max, b1, b2, u, gain) with these values over the defaults given.

        Raises
        ------
        ValueError
            If the resulting c_min exceeds c_max.
        """
        base = dict(zip(LAW_PARAMETERS, (c_passive, c_min, c_max, b1, b2, u, gain)))
        base.update(self.given())
        if base["c_min"] > base["c_max"]:
            raise ValueError(f"law parameters give c_min ({base['c_min']!r}) above c_max "
                             f"({base['c_max']!r})")
        return tuple(float(base[f]) for f in LAW_PARAMETERS)


# --- the laws, compiled; each returns a damping coefficient [N s/m] -------------------------

@numba.njit(cache=True, inline="always")
def clip(c, c_min, c_max):
    """``c`` limited to the damper's range [c_min, c_max] (what a semi-active damper can do)."""
    if c < c_min:
        return c_min
    if c > c_max:
        return c_max
    return c


@numba.njit(cache=True, inline="always")
def sky_hook(z2d, v_d, c_min, c_max):
    """Switched sky-hook, eq 32: c_max if z2' v_d > 0, else c_min."""
    return c_max if z2d * v_d > 0.0 else c_min


@numba.njit(cache=True, inline="always")
def ground_hook(z1d, v_d, c_min, c_max):
    """Switched ground-hook, eq 33: c_max if z1' v_d < 0, else c_min."""
    return c_max if z1d * v_d < 0.0 else c_min


@numba.njit(cache=True, inline="always")
def add_body(z2dd, v_d, c_min, c_max):
    """Acceleration-driven damper on the body, eq 34: c_max if z2'' v_d > 0, else c_min."""
    return c_max if z2dd * v_d > 0.0 else c_min


@numba.njit(cache=True, inline="always")
def add_wheel(z1dd, v_d, c_min, c_max):
    """Acceleration-driven damper on the wheel, eq 41: c_max if z1'' v_d < 0, else c_min."""
    return c_max if z1dd * v_d < 0.0 else c_min


# The mixed laws decide by the signs of products of what the sensors read, which change from
# one sample and one corner to the next, so a processor mispredicts them as branches. Each
# law here first selects the product whose sign decides (both candidates computed; a
# selection conditioned on a floating-point comparison compiles to a blend, not a branch),
# then compares it once: the improved law's call took 5 ns instead of 20 on random states,
# and a train kernel step with 12 such corners 681 ns instead of 751 (bench/kernel_ab.py,
# issue 15). The decisions are eqs 32-41's comparisons (-(x) > 0 exactly where x < 0), as
# tests/test_control.py checks against the branches.

@numba.njit(cache=True, inline="always")
def _sh_add_sign(z2d, z2dd, v_d, b2):
    """Positive where SH-ADD (eq 36) commands c_max: ADD's product z2'' v_d (eq 34) where
    z2''^2 - b2^2 z2'^2 >= 0, else sky-hook's z2' v_d (eq 32)."""
    use_add = z2dd * z2dd - b2 * b2 * z2d * z2d >= 0.0
    return z2dd * v_d if use_add else z2d * v_d


@numba.njit(cache=True, inline="always")
def _gh_add_sign(z1d, z1dd, v_d, b1):
    """Positive where GH-ADD (eq 40) commands c_max: ground-hook's -z1' v_d (eq 33) where
    z1''^2 - b1^2 z1'^2 >= 0, else the wheel ADD's -z1'' v_d (eq 41)."""
    use_gh = z1dd * z1dd - b1 * b1 * z1d * z1d >= 0.0
    return -(z1d * v_d) if use_gh else -(z1dd * v_d)


@numba.njit(cache=True, inline="always")
def sh_add(z2d, z2dd, v_d, c_min, c_max, b2):
    """Mixed SH-ADD, eq 36 with b2^2: ADD if z2''^2 - b2^2 z2'^2 >= 0, else SH.

    b2 [rad/s] = 2 pi w1 (eq 38). The printed ``beta_2 z2'^2`` is not dimensionally consistent;
    the squared crossover frequency is Savaresi & Spelta's (2007) form.
    """
    return c_max if _sh_add_sign(z2d, z2dd, v_d, b2) > 0.0 else c_min


@numba.njit(cache=True, inline="always")
def gh_add(z1d, z1dd, v_d, c_min, c_max, b1):
    """Mixed GH-ADD, eq 40 with b1^2: GH if z1''^2 - b1^2 z1'^2 >= 0, else wheel ADD (eq 41).

    b1 [rad/s] = 2 pi w4 (eq 43).
    """
    return c_max if _gh_add_sign(z1d, z1dd, v_d, b1) > 0.0 else c_min


@numba.njit(cache=True, inline="always")
def mixed_sh_gh(z2d, z1d, v_d, c_min, c_max, u, gain):
    """Mixed sky-hook / ground-hook, eq 35, realised by a semi-active damper.

    F = G [u s_sky + (1 - u) s_gnd], s_sky = z2' if z2' v_d >= 0 else 0,
    s_gnd = -z1' if -z1' v_d >= 0 else 0, c = clip(F / v_d, c_min, c_max).

    The printed eq 35 has ``+ (1 - u) c_g z1'``; the ground-hook force opposes the wheel
    velocity, hence ``-z1'``. At v_d = 0 no force can be produced and c_min is commanded.
    """
    if v_d == 0.0:
        return c_min
    s_sky = z2d if z2d * v_d >= 0.0 else 0.0
    s_gnd = -z1d if -z1d * v_d >= 0.0 else 0.0
    return clip(gain * (u * s_sky + (1.0 - u) * s_gnd) / v_d, c_min, c_max)


# --- one law per row: every law takes the same arguments ------------------------------------
#
# (z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain) -> damping [N s/m]; units as
# in :func:`damping_law`. Compiled and inlined into :func:`damping_law`, so the integrators'
# kernels are cached by numba like any other function (no generated code).

@numba.njit(cache=True, inline="always")
def passive_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Passive damper: the constant c_passive whatever the sensors read."""
    return c_passive


@numba.njit(cache=True, inline="always")
def sh_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Switched sky-hook (eq 32)."""
    return sky_hook(z2d, z2d - z1d, c_min, c_max)


@numba.njit(cache=True, inline="always")
def gh_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Switched ground-hook (eq 33)."""
    return ground_hook(z1d, z2d - z1d, c_min, c_max)


@numba.njit(cache=True, inline="always")
def add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Acceleration-driven damper on the body (eq 34)."""
    return add_body(z2dd, z2d - z1d, c_min, c_max)


@numba.njit(cache=True, inline="always")
def sh_add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Mixed SH-ADD (eq 36 with b2^2, branches eqs 32 and 34)."""
    return sh_add(z2d, z2dd, z2d - z1d, c_min, c_max, b2)


@numba.njit(cache=True, inline="always")
def gh_add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Mixed GH-ADD (eq 40 with b1^2, branches eqs 33 and 41)."""
    return gh_add(z1d, z1dd, z2d - z1d, c_min, c_max, b1)


@numba.njit(cache=True, inline="always")
def mixed_sh_gh_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Mixed sky-hook / ground-hook with weight u and gain G (eq 35)."""
    return mixed_sh_gh(z2d, z1d, z2d - z1d, c_min, c_max, u, gain)


@numba.njit(cache=True, inline="always")
def improved_sh_gh_add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Improved SH-GH-ADD, eq 45: GH-ADD (eq 40) if z1'' < 0, else SH-ADD (eq 36).

    The paper leaves z1'' = 0 open; SH-ADD is used there (module docstring).
    """
    v_d = z2d - z1d
    gh = _gh_add_sign(z1d, z1dd, v_d, b1)
    sh = _sh_add_sign(z2d, z2dd, v_d, b2)
    return c_max if (gh if z1dd < 0.0 else sh) > 0.0 else c_min


@numba.njit(cache=True, inline="always")
def clipped_hybrid(z2d, z1d, v_d, c_base, c_min, c_max, u, gain):
    """Clipped hybrid damper: passive + sky-hook + ground-hook force, clipped (not the paper's).

    The ideal (active) force this damper tries to deliver, as damping force ``c v_d`` opposing
    the stroke velocity ``v_d = z2' - z1'``, is

        c v_d = c_base v_d + G [u z2' - (1 - u) z1']

    (a linear damper ``c_base``, a sky-hook ``u G`` on the body and a ground-hook ``(1 - u) G``
    on the wheel). A semi-active damper can only dissipate, within its range, so
    ``c = clip(c_base + G (u z2' - (1 - u) z1') / v_d, c_min, c_max)``: the clipped-optimal
    realisation of Tseng and Hedrick (1994, "Semi-active control laws - optimal and
    sub-optimal", Vehicle System Dynamics 23(1), 545-569) applied to the hybrid sky-hook /
    ground-hook reference of Goncalves and Ahmadian (2003, "A hybrid control policy for
    semi-active vehicle suspensions", Shock and Vibration 10(1), 59-69). Unlike eq 35 the
    terms are summed before clipping, and the linear term makes ``G = 0`` the passive damper
    ``c_base`` exactly: the family runs continuously from passive to sky-hook and ground-hook.
    At ``v_d = 0`` the damper cannot produce force; ``clip(c_base)`` is commanded.
    """
    if v_d == 0.0:
        return clip(c_base, c_min, c_max)
    return clip(c_base + gain * (u * z2d - (1.0 - u) * z1d) / v_d, c_min, c_max)


@numba.njit(cache=True, inline="always")
def clipped_hybrid_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Clipped hybrid, base damping ``c_passive`` (:func:`clipped_hybrid`; not the paper's)."""
    return clipped_hybrid(z2d, z1d, z2d - z1d, c_passive, c_min, c_max, u, gain)


# --- the table ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Law:
    """One semi-active damper strategy: its name, what the report prints, what it reads.

    Attributes
    ----------
    name : str
        Strategy name used in configuration, Parquet and the command line.
    label : str
        Printed name in reports (the paper's, without 'suspension' / 'control').
    equations : tuple of str
        The paper's equation numbers, the law's own first, then those it switches between.
    reads_acceleration : bool
        True if the law reads z2'' or z1'' (the integrators then measure accelerations at each
        controller sample); tests check it against what the function actually reads.
    colour : str
        Colour of the strategy in every figure (Okabe-Ito palette, colour-blind safe).
    summary : str
        One line for command-line help.
    fn : numba dispatcher
        The compiled law, signature ``(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2,
        u, gain) -> c [N s/m]``.
    parameters : tuple of str
        The :class:`LawParams` fields the law reads: what ``trackwear tune`` searches and what
        ``[[control.laws]]`` may set for it.
    reference : str
        Source of a law that is not the paper's ("" for the paper's own laws).
    """

    name: str
    label: str
    equations: tuple[str, ...]
    reads_acceleration: bool
    colour: str
    summary: str
    fn: object
    parameters: tuple[str, ...] = ()
    reference: str = ""


LAWS = (
    Law("passive", "Passive", (), False, "#000000",
        "constant passive damping", passive_law, ("c_passive",)),
    Law("sh", "SH", ("32",), False, "#E69F00",
        "switched sky-hook on body velocity", sh_law, ("c_min", "c_max")),
    Law("gh", "GH", ("33",), False, "#56B4E9",
        "switched ground-hook on wheel velocity", gh_law, ("c_min", "c_max")),
    Law("add", "ADD", ("34",), True, "#009E73",
        "acceleration-driven damper on body acceleration", add_law, ("c_min", "c_max")),
    Law("sh-add", "SH-ADD", ("36", "32", "34"), True, "#0072B2",
        "sky-hook or ADD by the body's crossover frequency", sh_add_law,
        ("c_min", "c_max", "b2")),
    Law("gh-add", "GH-ADD", ("40", "33", "41"), True, "#D55E00",
        "ground-hook or wheel ADD by the wheel's crossover frequency", gh_add_law,
        ("c_min", "c_max", "b1")),
    Law("mixed-sh-gh", "Mixed SH-GH", ("35",), False, "#CC79A7",
        "continuous blend of sky-hook and ground-hook (u = 0.3)", mixed_sh_gh_law,
        ("c_min", "c_max", "u", "gain")),
    Law("improved-sh-gh-add", "Improved SH-GH-ADD", ("45", "36", "40"), True, "#7F3C8D",
        "SH-ADD while the wheel accelerates up, GH-ADD while it accelerates down",
        improved_sh_gh_add_law, ("c_min", "c_max", "b1", "b2")),
    Law("clipped-hybrid", "Clipped hybrid", (), False, "#999999",
        "passive plus sky-hook plus ground-hook force, clipped to the damper's range "
        "(not the paper's)", clipped_hybrid_law, ("c_passive", "c_min", "c_max", "u", "gain"),
        "Tseng & Hedrick 1994 (clipped optimal); Goncalves & Ahmadian 2003 (hybrid SH-GH)"),
)
"""Every control law, once. The row index is the compiled strategy code."""

STRATEGIES = tuple(law.name for law in LAWS)
"""The strategy names, in a fixed order (their index is the compiled code)."""

PAPER_STRATEGIES = ("passive", "sh-add", "gh-add", "mixed-sh-gh", "improved-sh-gh-add")
"""The five strategies of the paper's Tables 4-9, in the paper's row order."""

PROPOSED = "improved-sh-gh-add"
"""The paper's proposed law (its title's improved SH-GH-ADD)."""

REFERENCE = "passive"
"""The strategy every reduction is measured against."""


def _code(fn) -> int:
    """Row of ``fn`` in :data:`LAWS` (a compile-time constant of :func:`damping_law`)."""
    return next(i for i, law in enumerate(LAWS) if law.fn is fn)


_PASSIVE = _code(passive_law)
_SH = _code(sh_law)
_GH = _code(gh_law)
_ADD = _code(add_law)
_SH_ADD = _code(sh_add_law)
_GH_ADD = _code(gh_add_law)
_MIXED_SH_GH = _code(mixed_sh_gh_law)
_IMPROVED = _code(improved_sh_gh_add_law)
_CLIPPED = _code(clipped_hybrid_law)

PASSIVE_CODE = _PASSIVE
"""The passive law's code: its damping never moves, so a kernel need not evaluate it."""


def strategy_code(strategy: str) -> int:
    """Index of ``strategy`` in :data:`STRATEGIES` (its row in :data:`LAWS`).

    Raises
    ------
    InputError
        If the name is unknown; the message lists the allowed names.
    """
    if isinstance(strategy, str):
        key = strategy.strip().lower()
        if key in STRATEGIES:
            return STRATEGIES.index(key)
    raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}; got {strategy!r}")


def law(strategy: str) -> Law:
    """The row of :data:`LAWS` for a strategy name (:class:`InputError` if unknown)."""
    return LAWS[strategy_code(strategy)]


def reads_acceleration(codes) -> np.ndarray:
    """Per strategy code, whether its law reads accelerations (bool array, shape of ``codes``).

    Raises
    ------
    InputError
        If a code is not a row of :data:`LAWS`.
    """
    c = np.asarray(codes)
    if c.size and (not np.issubdtype(c.dtype, np.integer) or c.min() < 0
                   or c.max() >= len(LAWS)):
        raise InputError(f"strategy codes must be whole numbers 0-{len(LAWS) - 1} (rows of "
                         f"models.control.LAWS); got {np.unique(c).tolist()!r}")
    table = np.array([law_.reads_acceleration for law_ in LAWS], dtype=np.bool_)
    return table[c.astype(np.int64)] if c.size else np.zeros(c.shape, dtype=np.bool_)


def strategy_help() -> str:
    """One line per strategy for command-line help: ``name: summary (eq N)``."""
    lines = []
    for row in LAWS:
        n = len(row.equations)
        eqs = f" (eq{'s' if n > 1 else ''} {', '.join(row.equations)})" if n else ""
        lines.append(f"{row.name}: {row.summary}{eqs}")
    return "\n".join(lines)


@numba.njit(cache=True)
def damping_law(code, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Damping coefficient [N s/m] of strategy ``code`` (row of :data:`LAWS`) for one corner.

    Parameters
    ----------
    code : int
        Row of the strategy in :data:`LAWS` (index in :data:`STRATEGIES`).
    z2d, z1d : float
        Body and wheel velocity [m/s].
    z2dd, z1dd : float
        Body and wheel acceleration [m/s^2].
    c_passive, c_min, c_max : float
        Passive damping and the semi-active range [N s/m].
    b1, b2 : float
        Crossover angular frequencies of GH-ADD and SH-ADD [rad/s] (eqs 40, 36).
    u, gain : float
        Weight [-] and gain [N s/m] of mixed SH-GH (eq 35) and of the clipped hybrid law.

    Raises
    ------
    ValueError
        If ``code`` is not a row of :data:`LAWS` (never a fall-through to another law).

    Notes
    -----
    One branch per row of :data:`LAWS`; the codes are the rows of the laws' functions, found
    when this module is imported. A row without a branch raises here
    (``tests/test_control_table.py`` runs every row).
    """
    if code == _PASSIVE:
        return passive_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _SH:
        return sh_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _GH:
        return gh_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _ADD:
        return add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _SH_ADD:
        return sh_add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _GH_ADD:
        return gh_add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _MIXED_SH_GH:
        return mixed_sh_gh_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain)
    if code == _IMPROVED:
        return improved_sh_gh_add_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u,
                                      gain)
    if code == _CLIPPED:
        return clipped_hybrid_law(z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u,
                                  gain)
    raise ValueError("damping_law: unknown strategy code (not a row of models.control.LAWS)")


@numba.njit(cache=True, inline="always")
def _each_corner(law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain,
                 out):
    """``out[row, d] = law(...)`` of every corner ``d`` (:func:`damping_laws`; ``law`` is one
    of the laws' compiled functions, specialised and inlined per law)."""
    for d in range(out.shape[1]):
        out[row, d] = law(z2d[row, d], z1d[row, d], z2dd[row, d], z1dd[row, d],
                          c_passive[row, d], c_min[row, d], c_max[row, d], b1[row, d],
                          b2[row, d], u, gain[row, d])


@numba.njit(cache=True)
def damping_laws(code, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain,
                 out):
    """:func:`damping_law` of one strategy ``code`` for many corners: ``out[row, d]`` [N s/m].

    Every argument but ``code``, ``row`` and ``u`` is a 2-D array with a row of one value per
    corner; row ``row`` of each is read (of ``out``, written): a kernel passes its per-run
    tables whole (a row's slice would cost a reference count). Equal to :func:`damping_law`
    corner by corner, to the bit: the same law functions, inlined, with the strategy chosen
    once for all corners instead of once per corner (:mod:`models.batch`).

    Raises
    ------
    ValueError
        If ``code`` is not a row of :data:`LAWS`.
    """
    if code == _PASSIVE:
        _each_corner(passive_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2,
                     u, gain, out)
    elif code == _SH:
        _each_corner(sh_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u,
                     gain, out)
    elif code == _GH:
        _each_corner(gh_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u,
                     gain, out)
    elif code == _ADD:
        _each_corner(add_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u,
                     gain, out)
    elif code == _SH_ADD:
        _each_corner(sh_add_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2,
                     u, gain, out)
    elif code == _GH_ADD:
        _each_corner(gh_add_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2,
                     u, gain, out)
    elif code == _MIXED_SH_GH:
        _each_corner(mixed_sh_gh_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1,
                     b2, u, gain, out)
    elif code == _IMPROVED:
        _each_corner(improved_sh_gh_add_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min,
                     c_max, b1, b2, u, gain, out)
    elif code == _CLIPPED:
        _each_corner(clipped_hybrid_law, row, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max,
                     b1, b2, u, gain, out)
    else:
        raise ValueError("damping_laws: unknown strategy code (not a row of models.control.LAWS)")


def damping(strategy: str, z2d: float, z1d: float, z2dd: float, z1dd: float, car,
            options: ControllerOptions | None = None) -> float:
    """Damping [N s/m] that ``strategy`` commands for one corner of ``car`` (a QuarterCar).

    Convenience wrapper of :func:`damping_law` with the thresholds derived from the car.
    """
    from models.vehicle import switching_thresholds

    options = options or ControllerOptions()
    b1, b2 = switching_thresholds(car)
    gain = car.c_max if options.mixed_gain is None else options.mixed_gain
    return float(damping_law(strategy_code(strategy), float(z2d), float(z1d), float(z2dd),
                             float(z1dd), car.c_passive, car.c_min, car.c_max, b1, b2,
                             options.mixed_weight, gain))
