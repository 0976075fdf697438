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
============================ ========================================= =========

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

The compiled kernel :func:`damping_law` is shared by the quarter-car and the train integrators;
strategies are passed to it by their index in :data:`STRATEGIES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba

STRATEGIES = (
    "passive",
    "sh",
    "gh",
    "add",
    "sh-add",
    "gh-add",
    "mixed-sh-gh",
    "improved-sh-gh-add",
)
"""The eight strategy names, in a fixed order (their index is the compiled code)."""

PAPER_STRATEGIES = ("passive", "sh-add", "gh-add", "mixed-sh-gh", "improved-sh-gh-add")
"""The five strategies of the paper's Tables 4-9, in the paper's row order."""

MIXED_WEIGHT = 0.3
"""Weight u of sky-hook against ground-hook in mixed SH-GH (eq 35), the paper's value."""

PASSIVE, SH, GH, ADD, SH_ADD, GH_ADD, MIXED_SH_GH, IMPROVED = range(8)


def strategy_code(strategy: str) -> int:
    """Index of ``strategy`` in :data:`STRATEGIES`.

    Raises
    ------
    ValueError
        If the name is unknown; the message lists the allowed names.
    """
    if isinstance(strategy, str):
        key = strategy.strip().lower()
        if key in STRATEGIES:
            return STRATEGIES.index(key)
    raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}; got {strategy!r}")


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
        First-order lag of the damper between command and delivered damping [s]; 0 (default)
        means the damper follows the command at once. Real valves: 5-20 ms.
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

    def hold_steps(self, dt: float) -> int:
        """Integration steps per controller sample for step ``dt`` [s]."""
        n = int(round(1.0 / (self.sample_rate_hz * dt)))
        if n < 1:
            raise ValueError(
                f"sample_rate_hz ({self.sample_rate_hz!r}) exceeds the integration rate 1/dt "
                f"({1.0 / dt:g} Hz); lower sample_rate_hz or dt")
        return n


# --- the laws, compiled; each returns a damping coefficient [N s/m] -------------------------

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


@numba.njit(cache=True, inline="always")
def sh_add(z2d, z2dd, v_d, c_min, c_max, b2):
    """Mixed SH-ADD, eq 36 with b2^2: ADD if z2''^2 - b2^2 z2'^2 >= 0, else SH.

    b2 [rad/s] = 2 pi w1 (eq 38). The printed ``beta_2 z2'^2`` is not dimensionally consistent;
    the squared crossover frequency is Savaresi & Spelta's (2007) form.
    """
    if z2dd * z2dd - b2 * b2 * z2d * z2d >= 0.0:
        return add_body(z2dd, v_d, c_min, c_max)
    return sky_hook(z2d, v_d, c_min, c_max)


@numba.njit(cache=True, inline="always")
def gh_add(z1d, z1dd, v_d, c_min, c_max, b1):
    """Mixed GH-ADD, eq 40 with b1^2: GH if z1''^2 - b1^2 z1'^2 >= 0, else wheel ADD (eq 41).

    b1 [rad/s] = 2 pi w4 (eq 43).
    """
    if z1dd * z1dd - b1 * b1 * z1d * z1d >= 0.0:
        return ground_hook(z1d, v_d, c_min, c_max)
    return add_wheel(z1dd, v_d, c_min, c_max)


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
    c = gain * (u * s_sky + (1.0 - u) * s_gnd) / v_d
    if c < c_min:
        return c_min
    if c > c_max:
        return c_max
    return c


@numba.njit(cache=True)
def damping_law(code, z2d, z1d, z2dd, z1dd, c_passive, c_min, c_max, b1, b2, u, gain):
    """Damping coefficient [N s/m] of strategy ``code`` (index in STRATEGIES) for one corner.

    Parameters
    ----------
    code : int
        Index of the strategy in :data:`STRATEGIES`.
    z2d, z1d : float
        Body and wheel velocity [m/s].
    z2dd, z1dd : float
        Body and wheel acceleration [m/s^2].
    c_passive, c_min, c_max : float
        Passive damping and the semi-active range [N s/m].
    b1, b2 : float
        Crossover angular frequencies of GH-ADD and SH-ADD [rad/s] (eqs 40, 36).
    u, gain : float
        Weight [-] and gain [N s/m] of mixed SH-GH (eq 35).
    """
    v_d = z2d - z1d
    if code == 0:
        return c_passive
    if code == 1:
        return sky_hook(z2d, v_d, c_min, c_max)
    if code == 2:
        return ground_hook(z1d, v_d, c_min, c_max)
    if code == 3:
        return add_body(z2dd, v_d, c_min, c_max)
    if code == 4:
        return sh_add(z2d, z2dd, v_d, c_min, c_max, b2)
    if code == 5:
        return gh_add(z1d, z1dd, v_d, c_min, c_max, b1)
    if code == 6:
        return mixed_sh_gh(z2d, z1d, v_d, c_min, c_max, u, gain)
    # code == 7: improved SH-GH-ADD, eq 45
    if z1dd < 0.0:
        return gh_add(z1d, z1dd, v_d, c_min, c_max, b1)
    return sh_add(z2d, z2dd, v_d, c_min, c_max, b2)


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
