"""Quarter-car parameters, passive transfer functions and invariant frequencies.

The quarter car of the paper (section 4.1, eqs 29-31): a sprung mass ``m2`` (body corner) on a
spring ``k`` and a damper ``c``, an unsprung mass ``m1`` (wheel with hub motor) on a tyre of
stiffness ``kt``. Coordinates are vertical displacements from static equilibrium, positive up;
``q`` is the road elevation under the tyre.

References
----------
.. [1] Seed paper, "Research on Human-Vehicle-Road Friendliness Based on Improved SH-GH-ADD
   Control", eqs 29-31 (motion), 37 and 42 (transfer functions), 38, 39 and 43 (frequencies).
.. [2] S. M. Savaresi, C. Spelta, "Mixed Sky-Hook and ADD: approaching the filtering limits of a
   semi-active suspension", ASME J. Dyn. Sys. Meas. Control 129(4), 2007.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

G = 9.81
"""Gravitational acceleration [m/s^2] (the paper's value, section 3)."""


@dataclass(frozen=True)
class QuarterCar:
    """One corner of the vehicle: sprung and unsprung mass, spring, tyre and damper range.

    Parameters
    ----------
    m_sprung : float
        Sprung mass carried by this corner, m2 [kg].
    m_unsprung : float
        Unsprung mass of this wheel (tyre, rim, hub motor, upright), m1 [kg].
    k_suspension : float
        Suspension spring stiffness, k [N/m].
    k_tyre : float
        Tyre vertical stiffness, kt [N/m].
    c_passive : float
        Damping coefficient of the passive damper [N s/m].
    c_min, c_max : float
        Range of the semi-active damper [N s/m]; ``c_min <= c_max``.

    Raises
    ------
    ValueError
        Naming the field and the value when a mass or stiffness is not positive, a damping is
        negative or not finite, or ``c_min > c_max``.
    """

    m_sprung: float
    m_unsprung: float
    k_suspension: float
    k_tyre: float
    c_passive: float
    c_min: float
    c_max: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"QuarterCar.{f.name} must be a number, got {value!r}") from None
            if not math.isfinite(x):
                raise ValueError(f"QuarterCar.{f.name} must be finite, got {value!r}")
            if f.name in ("m_sprung", "m_unsprung", "k_suspension", "k_tyre") and x <= 0:
                raise ValueError(f"QuarterCar.{f.name} must be > 0, got {value!r}")
            if f.name.startswith("c_") and x < 0:
                raise ValueError(f"QuarterCar.{f.name} must be >= 0, got {value!r}")
        if self.c_min > self.c_max:
            raise ValueError(
                f"QuarterCar.c_min ({self.c_min!r}) must not exceed QuarterCar.c_max ({self.c_max!r})"
            )

    @classmethod
    def from_paper(cls) -> QuarterCar:
        """A quarter of the paper's lead car (Table 2).

        Split: the lead car's sprung mass 18245 kg rests on four corners (4561.25 kg each); the
        Table 2 unsprung mass 7044 kg is the car's four wheel assemblies with hub motors
        (1761 kg each); spring, tyre and damper values are per corner, as printed. This split
        gives the invariant frequencies quoted in the physics notes (w1 = 1.078 Hz,
        w3 = 4.543 Hz, w4 = 2.151 Hz).
        """
        return cls(
            m_sprung=18245.0 / 4.0,
            m_unsprung=7044.0 / 4.0,
            k_suspension=130_000.0,
            k_tyre=1_155_000.0,
            c_passive=10_000.0,
            c_min=3_330.0,
            c_max=30_000.0,
        )

    @property
    def static_tyre_load(self) -> float:
        """Static tyre force [N]: (m_sprung + m_unsprung) g."""
        return (self.m_sprung + self.m_unsprung) * G

    def with_damping(self, c_passive: float | None = None, c_min: float | None = None,
                     c_max: float | None = None) -> QuarterCar:
        """A copy with other damping values [N s/m]."""
        return QuarterCar(
            self.m_sprung, self.m_unsprung, self.k_suspension, self.k_tyre,
            self.c_passive if c_passive is None else c_passive,
            self.c_min if c_min is None else c_min,
            self.c_max if c_max is None else c_max,
        )


def _denominator(car: QuarterCar, s: np.ndarray, c: float) -> np.ndarray:
    m1, m2, k, kt = car.m_unsprung, car.m_sprung, car.k_suspension, car.k_tyre
    return (m1 * m2 * s**4 + c * (m1 + m2) * s**3 + (k * (m1 + m2) + kt * m2) * s**2
            + c * kt * s + k * kt)


def body_transfer(car: QuarterCar, frequency_hz, c: float | None = None, *, paper_form: bool = False):
    """Passive transfer function body displacement / road displacement, H_z2 (eq 37).

    Parameters
    ----------
    car : QuarterCar
    frequency_hz : array_like
        Frequencies [Hz].
    c : float, optional
        Damping [N s/m]; default ``car.c_passive``.
    paper_form : bool
        If True, evaluate eq 37 as printed, whose denominator omits the ``c kt s`` term.

    Returns
    -------
    numpy.ndarray of complex
        H_z2(j 2 pi f) [-].

    Notes
    -----
    From eqs 29-31 the denominator is
    ``m1 m2 s^4 + c (m1 + m2) s^3 + (k (m1 + m2) + kt m2) s^2 + c kt s + k kt``.
    The printed eq 37 drops ``c kt s``; without it H_z2(0) is still 1 but the response near the
    wheel-hop frequency is wrong, so the consistent form is the default.
    """
    c = car.c_passive if c is None else float(c)
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    num = c * car.k_tyre * s + car.k_tyre * car.k_suspension
    den = _denominator(car, s, c)
    if paper_form:
        den = den - c * car.k_tyre * s
    return num / den


def wheel_transfer(car: QuarterCar, frequency_hz, c: float | None = None, *,
                   paper_form: bool = False):
    """Passive transfer function wheel displacement / road displacement, H_z1 (eq 42).

    Same denominator as :func:`body_transfer` (with ``paper_form`` the printed one); numerator
    ``kt (m2 s^2 + c s + k)`` as printed.
    """
    c = car.c_passive if c is None else float(c)
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    num = car.k_tyre * (car.m_sprung * s**2 + c * s + car.k_suspension)
    den = _denominator(car, s, c)
    if paper_form:
        den = den - c * car.k_tyre * s
    return num / den


def tyre_force_transfer(car: QuarterCar, frequency_hz, c: float | None = None):
    """Dynamic tyre force / road displacement [N/m]: kt (1 - H_z1)."""
    return car.k_tyre * (1.0 - wheel_transfer(car, frequency_hz, c))


def invariant_frequencies(car: QuarterCar) -> dict[str, float]:
    """Invariant frequencies w1, w2, w3 (eqs 38-39) and w4 (eq 43) [Hz].

    Notes
    -----
    w1 and w3 are the frequencies where |H_z2| is the same for every damping c (checked in the
    tests); w2 is the wheel on its tyre alone; w4 is both masses on the tyre with the suspension
    locked (the resonance of H_z1 as c -> infinity), above which added damping lowers the wheel
    response (Fig. 14). The dimensionally consistent form (physics notes, section 2) is
    ``w1,3 = (1/2pi) sqrt((m2 kt + 2 m2 k + 2 m1 k -/+ alpha) / (2 m1 m2))`` with alpha of eq 39,
    ``w2 = (1/2pi) sqrt(kt / m1)``, ``w4 = (1/2pi) sqrt(kt / (m1 + m2))``. Eq 38 as printed
    carries an extra factor m1 m2 under the root and 1/sqrt(2 m1 m2) outside, which is not in
    Hz; the consistent form gives w1 = 1.078 Hz, w3 = 4.543 Hz, w4 = 2.151 Hz for
    :meth:`QuarterCar.from_paper`.
    """
    m1, m2, k, kt = car.m_unsprung, car.m_sprung, car.k_suspension, car.k_tyre
    alpha = math.sqrt(4 * m1**2 * k**2 - 4 * m1 * k * m2 * kt + 8 * m2 * k**2 * m1
                      + m2**2 * kt**2 + 4 * m2**2 * k * kt + 4 * m2**2 * k**2)
    base = m2 * kt + 2 * m2 * k + 2 * m1 * k
    two_pi = 2 * math.pi
    return {
        "w1": math.sqrt((base - alpha) / (2 * m1 * m2)) / two_pi,
        "w2": math.sqrt(kt / m1) / two_pi,
        "w3": math.sqrt((base + alpha) / (2 * m1 * m2)) / two_pi,
        "w4": math.sqrt(kt / (m1 + m2)) / two_pi,
    }


def switching_thresholds(car: QuarterCar) -> tuple[float, float]:
    """Crossover angular frequencies (b1, b2) [rad/s] of GH-ADD (eq 40) and SH-ADD (eq 36).

    b1 = 2 pi w4 (eq 43) and b2 = 2 pi w1 (eq 38), as the paper chooses them.
    """
    w = invariant_frequencies(car)
    return 2 * math.pi * w["w4"], 2 * math.pi * w["w1"]
