"""Road-friendliness measures: axle stress and permanent deformation (paper section 2.3).

Axle-load stress sigma_v (paper eqs 6, 7), permanent deformation delta_p (eqs 5, 8) with every
coefficient a field of a frozen ``PavementModel``, B by CBR class, the dynamic load coefficient,
accumulation of several load levels on one section by strain hardening (equivalent passes),
passes over horizons (Table 8), a calibration-range check carried in the result, and a
fourth-power load-equivalence count as a secondary indicator.

Units follow the paper's regressions and the names say so: loads in [kN] (``load_kn``),
stresses in [kPa] (``stress_kpa``), deformations in [mm], lengths in [m].

Limits (see ``LIMITATIONS``): the coefficients are not traceable to a primary source here; eq 6 is
a concrete-slab stress regression (Chinese cement-concrete pavement design practice, JTG D40
family) while the exponential deformation law (after Theyse, South African HVS data) was
calibrated for subgrade-level vertical stresses of roughly 20-150 kPa and deformations of
1-21 mm. The paper's own operating point (about 296 kPa, up to 25.9 mm) lies outside that range.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from numbers import Real
from types import MappingProxyType

import numpy as np

__all__ = [
    "CBR_B",
    "LIMITATIONS",
    "DeformationResult",
    "PavementModel",
    "accumulate_deformation_mm",
    "axle_stress_kpa",
    "cbr_b",
    "deformation_from_load_mm",
    "dlc",
    "equivalent_passes",
    "fourth_power_dynamic_factor",
    "fourth_power_esal",
    "mean_axle_dynamic_load_kn",
    "passes_over_horizons",
    "permanent_deformation_mm",
]

_MPA_TO_KPA = 1000.0  # the "x 1000" of eqs 6-8: the regression gives MPa

CBR_B = MappingProxyType({"80": 0.01, "45": 0.017, "25": 0.017, "10": 0.025, "7": 0.025})
"""B of eq 5 [1/kPa] by granular-layer CBR class [%] (paper section 2.3, South African
materials); read-only."""

LIMITATIONS = (
    "Pavement coefficients (A, m, n, r, h, B, 18e-6, 0.813) are taken from the paper and are not "
    "traceable to a primary source here.",
    "Eq 6 is a concrete-slab stress regression (JTG D40 family); eq 5 expects a vertical "
    "compressive stress on granular layer / subgrade.",
    "The exponential deformation law (after Theyse, South African HVS data) was calibrated for "
    "roughly 20-150 kPa and 1-21 mm; results outside are extrapolations and are flagged.",
    "Zero lateral wander (guided vehicle) concentrates all passes on one wheel path.",
)
"""Statements to report with every pavement result (physics notes, section 5)."""


@dataclass(frozen=True)
class PavementModel:
    """Coefficients of the stress (eqs 6-7) and deformation (eqs 5, 8) laws.

    Parameters
    ----------
    a : float
        Regression coefficient A of eq 6 [-] (result in MPa for r in m, P in kN, h in m).
    m : float
        Exponent of the relative stiffness radius in eq 6 [-].
    n : float
        Exponent of the axle load in eq 6 [-].
    r_m : float
        Relative stiffness radius of the concrete slab r [m].
    h_m : float
        Slab thickness h [m].
    b : float
        Material coefficient B of eq 5 [1/kPa] (see ``cbr_b``).
    k_deformation : float
        Leading coefficient of eq 5 [mm] (18e-6).
    n_exponent : float
        Exponent of the number of passes in eq 5 [-] (0.813).
    stress_range_kpa : tuple of float
        Stress range over which eq 5 was calibrated [kPa].
    deformation_range_mm : tuple of float
        Deformation range over which eq 5 was calibrated [mm].
    cbr_class : str or None
        CBR class B was taken from, for the record (None: B set directly).

    Notes
    -----
    ``dataclasses.asdict(model)`` records every coefficient with a result.
    """

    a: float
    m: float
    n: float
    r_m: float
    h_m: float
    b: float
    k_deformation: float = 18e-6
    n_exponent: float = 0.813
    stress_range_kpa: tuple[float, float] = (20.0, 150.0)
    deformation_range_mm: tuple[float, float] = (1.0, 21.0)
    cbr_class: str | None = None

    def __post_init__(self) -> None:
        for field in ("a", "r_m", "h_m", "b", "k_deformation", "n_exponent"):
            value = getattr(self, field)
            if not (isinstance(value, Real) and value > 0 and math.isfinite(value)):
                raise ValueError(
                    f"PavementModel.{field} must be a positive finite number, got {value!r}"
                )
        for field in ("m", "n"):
            value = getattr(self, field)
            if not (isinstance(value, Real) and math.isfinite(value)):
                raise ValueError(f"PavementModel.{field} must be a finite number, got {value!r}")
        for field in ("stress_range_kpa", "deformation_range_mm"):
            lo, hi = getattr(self, field)
            if not 0 <= lo < hi:
                raise ValueError(
                    f"PavementModel.{field} must be (low, high) with 0 <= low < high, "
                    f"got {(lo, hi)!r}"
                )
        if self.cbr_class is not None:
            key = _cbr_key(self.cbr_class)
            if key != self.cbr_class or CBR_B[key] != self.b:
                raise ValueError(
                    f"PavementModel.cbr_class={self.cbr_class!r} requires b={CBR_B[key]} "
                    f"(cbr_class must be one of {list(CBR_B)} as a string); got b={self.b!r}. "
                    "Use with_cbr() or set cbr_class=None when b is given directly"
                )

    @classmethod
    def from_paper(cls) -> PavementModel:
        """The paper's coefficients (section 2.3): A 0.00180, m 0.490, n 0.881, r 0.5 m,
        h 0.52 m, B 0.01 (CBR >= 80 %), 18e-6 and 0.813 of eq 5."""
        return cls(
            a=0.00180,
            m=0.490,
            n=0.881,
            r_m=0.5,
            h_m=0.52,
            b=0.01,
            k_deformation=18e-6,
            n_exponent=0.813,
            cbr_class="80",
        )

    def with_cbr(self, cbr_class: str | float) -> PavementModel:
        """A copy with B for a CBR class (``cbr_b``)."""
        key = _cbr_key(cbr_class)
        return replace(self, b=CBR_B[key], cbr_class=key)


def _cbr_key(cbr_class: str | float) -> str:
    key = None
    if isinstance(cbr_class, str):
        key = cbr_class.strip().rstrip("%").strip()
    elif isinstance(cbr_class, int | float) and not isinstance(cbr_class, bool):
        if math.isfinite(cbr_class) and float(cbr_class).is_integer():
            key = str(int(cbr_class))
    if key not in CBR_B:
        raise ValueError(
            f"cbr_class must be one of {list(CBR_B)} (string or number, CBR in %), "
            f"got {cbr_class!r}"
        )
    return key


def cbr_b(cbr_class: str | float) -> float:
    """Coefficient B of eq 5 for a granular-layer CBR class.

    Parameters
    ----------
    cbr_class : {"80", "45", "25", "10", "7"} or number
        CBR class [%]; strings or numbers, a trailing "%" is allowed.

    Returns
    -------
    float
        B [1/kPa]: 0.01 (CBR >= 80 %), 0.017 (45 % or 25 %), 0.025 (10 % or 7 %).

    References
    ----------
    Paper section 2.3, after eq 5.
    """
    return CBR_B[_cbr_key(cbr_class)]


def _nonnegative(name: str, value: float | np.ndarray) -> np.ndarray:
    x = np.asarray(value, dtype=float)
    if np.any(x < 0):
        raise ValueError(f"{name} must be >= 0, got minimum {float(np.nanmin(x))!r}")
    return x


def _out(x: np.ndarray) -> float | np.ndarray:
    return float(x) if np.ndim(x) == 0 else x


def axle_stress_kpa(load_kn: float | np.ndarray, model: PavementModel) -> float | np.ndarray:
    """Axle-load stress (paper eq 6; eq 7 with load_kn = P_s + P_d).

    sigma_v = A r^m P^n h^-2 x 1000.

    Parameters
    ----------
    load_kn : float or array_like
        Axle load P [kN], >= 0 (static P_s, or P_s + P_d for eq 7).
    model : PavementModel
        Coefficients A, m, n, r, h.

    Returns
    -------
    float or numpy.ndarray
        sigma_v [kPa]. Paper: P = 98.85 + 10.31 kN -> 296.0 kPa.

    References
    ----------
    Paper eqs 6-7 (after ref [25]).
    """
    p = _nonnegative("load_kn", load_kn)
    return _out(model.a * model.r_m**model.m * p**model.n / model.h_m**2 * _MPA_TO_KPA)


def permanent_deformation_mm(
    passes: float | np.ndarray, stress_kpa: float | np.ndarray, model: PavementModel
) -> float | np.ndarray:
    """Permanent deformation after N passes at one stress level (paper eq 5).

    delta_p = k N^n_exp (exp(B sigma_v) - 1), k = 18e-6 mm, n_exp = 0.813.

    Parameters
    ----------
    passes : float or array_like
        Number of load passes N [-], >= 0.
    stress_kpa : float or array_like
        Vertical compressive stress sigma_v [kPa], >= 0.
    model : PavementModel
        Coefficients B, k_deformation, n_exponent.

    Returns
    -------
    float or numpy.ndarray
        delta_p [mm]; broadcasts ``passes`` against ``stress_kpa``.

    Notes
    -----
    Calibrated for roughly 20-150 kPa and 1-21 mm (``model.stress_range_kpa``,
    ``model.deformation_range_mm``); ``accumulate_deformation_mm`` reports the check.

    References
    ----------
    Paper eq 5 (after ref [24], Theyse).
    """
    n = _nonnegative("passes", passes)
    s = _nonnegative("stress_kpa", stress_kpa)
    return _out(model.k_deformation * n**model.n_exponent * np.expm1(model.b * s))


def deformation_from_load_mm(
    passes: float | np.ndarray,
    static_load_kn: float | np.ndarray,
    dynamic_load_kn: float | np.ndarray,
    model: PavementModel,
) -> float | np.ndarray:
    """Permanent deformation from static and dynamic axle load (paper eq 8).

    delta_p = k N^n_exp (exp(B A r^m (P_s + P_d)^n h^-2 x 1000) - 1).

    Parameters
    ----------
    passes : float or array_like
        Number of passes N [-].
    static_load_kn : float or array_like
        Static axle load P_s [kN].
    dynamic_load_kn : float or array_like
        Dynamic load P_d [kN] (paper: ``mean_axle_dynamic_load_kn`` of the rms tyre loads).
    model : PavementModel
        Coefficients.

    Returns
    -------
    float or numpy.ndarray
        delta_p [mm]. Paper Table 9: P_s 98.85 kN, passive P_d 10.31 kN -> 3.98 / 14.74 /
        25.90 mm at 105 120 / 525 600 / 1 051 200 passes.
    """
    load = _nonnegative("static_load_kn", static_load_kn) + _nonnegative(
        "dynamic_load_kn", dynamic_load_kn
    )
    return permanent_deformation_mm(passes, axle_stress_kpa(load, model), model)


def equivalent_passes(
    deformation_mm: float | np.ndarray, stress_kpa: float | np.ndarray, model: PavementModel
) -> float | np.ndarray:
    """Passes at a stress level that give a deformation (inverse of eq 5).

    N_eq = (delta_p / (k (exp(B sigma_v) - 1)))^(1 / n_exp).

    Parameters
    ----------
    deformation_mm : float or array_like
        Permanent deformation delta_p [mm], >= 0.
    stress_kpa : float or array_like
        Stress sigma_v [kPa], >= 0.
    model : PavementModel
        Coefficients.

    Returns
    -------
    float or numpy.ndarray
        N_eq [-]; 0 where delta_p = 0, inf where delta_p > 0 at zero stress.

    References
    ----------
    Strain-hardening (equivalent-passes) method, NCHRP 1-37A (MEPDG) Part 3 Ch. 3.
    """
    d = _nonnegative("deformation_mm", deformation_mm)
    g = model.k_deformation * np.expm1(model.b * _nonnegative("stress_kpa", stress_kpa))
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(d == 0, 0.0, (d / g) ** (1.0 / model.n_exponent))
    return _out(n)


@dataclass(frozen=True)
class DeformationResult:
    """Deformation accumulated over load blocks on one section, with validity flags.

    Attributes
    ----------
    delta_p_mm : float
        Final permanent deformation [mm].
    passes : tuple of float
        Passes of each block [-].
    stress_kpa : tuple of float
        Stress of each block [kPa].
    equivalent_passes : tuple of float
        N_eq at the start of each block: passes at that block's stress that give the
        deformation already accumulated [-].
    delta_p_after_block_mm : tuple of float
        Deformation after each block [mm].
    stress_in_range : tuple of bool
        Whether each block's stress is inside ``model.stress_range_kpa``.
    deformation_in_range : bool
        Whether ``delta_p_mm`` is inside ``model.deformation_range_mm``.
    valid : bool
        All checks pass.
    messages : tuple of str
        One message per failed check (empty if ``valid``).
    model : PavementModel
        The coefficients used.
    """

    delta_p_mm: float
    passes: tuple[float, ...]
    stress_kpa: tuple[float, ...]
    equivalent_passes: tuple[float, ...]
    delta_p_after_block_mm: tuple[float, ...]
    stress_in_range: tuple[bool, ...]
    deformation_in_range: bool
    valid: bool
    messages: tuple[str, ...]
    model: PavementModel


def accumulate_deformation_mm(
    blocks: Iterable[tuple[float, float]], model: PavementModel
) -> DeformationResult:
    """Deformation over several load levels on one section by strain hardening.

    For each block (N_i, sigma_i) in order: N_eq = passes at sigma_i giving the current
    delta_p (``equivalent_passes``), then delta_p = eq 5 at (N_eq + N_i, sigma_i).

    Parameters
    ----------
    blocks : iterable of (passes, stress_kpa)
        Load blocks in the order they are applied: passes [-] >= 0, stress [kPa] >= 0.
    model : PavementModel
        Coefficients and calibrated ranges.

    Returns
    -------
    DeformationResult
        Final and per-block deformation with the calibration-range checks: every block stress
        against ``model.stress_range_kpa`` and the final deformation against
        ``model.deformation_range_mm``.

    Notes
    -----
    Two blocks at one stress equal one block of their sum. Because eq 5 separates into
    g(sigma) N^n_exp, the equivalent-passes rule reduces to the closed form
    delta_p = [sum_i N_i g(sigma_i)^(1/n_exp)]^n_exp with g = k (exp(B sigma) - 1), so for this
    law the order of the blocks does not change the final deformation (it does change the
    intermediate values and would matter for a non-separable law).

    References
    ----------
    Equivalent-passes (strain-hardening) accumulation, NCHRP 1-37A (MEPDG) Part 3 Ch. 3;
    paper eq 5.
    """
    blocks = [tuple(b) for b in blocks]
    if not blocks:
        raise ValueError("blocks must hold at least one (passes, stress_kpa) pair, got none")
    passes, stresses, n_eq, after = [], [], [], []
    delta = 0.0
    for i, block in enumerate(blocks):
        if len(block) != 2:
            raise ValueError(f"blocks[{i}] must be (passes, stress_kpa), got {block!r}")
        n_i, s_i = float(block[0]), float(block[1])
        if not (n_i >= 0 and math.isfinite(n_i)):
            raise ValueError(f"blocks[{i}] passes must be a finite number >= 0, got {block[0]!r}")
        if not (s_i >= 0 and math.isfinite(s_i)):
            raise ValueError(
                f"blocks[{i}] stress_kpa must be a finite number >= 0, got {block[1]!r}"
            )
        start = float(equivalent_passes(delta, s_i, model))
        if math.isfinite(start):
            delta = float(permanent_deformation_mm(start + n_i, s_i, model))
        # a zero-stress block (start = inf) adds no deformation
        passes.append(n_i)
        stresses.append(s_i)
        n_eq.append(start)
        after.append(delta)
    s_lo, s_hi = model.stress_range_kpa
    d_lo, d_hi = model.deformation_range_mm
    stress_ok = tuple(s_lo <= s <= s_hi for s in stresses)
    deform_ok = d_lo <= delta <= d_hi
    messages = [
        f"blocks[{i}] stress {s:.4g} kPa is outside the calibrated range {s_lo:g}-{s_hi:g} kPa"
        for i, (s, ok) in enumerate(zip(stresses, stress_ok))
        if not ok
    ]
    if not deform_ok:
        messages.append(
            f"deformation {delta:.4g} mm is outside the calibrated range {d_lo:g}-{d_hi:g} mm"
        )
    return DeformationResult(
        delta_p_mm=delta,
        passes=tuple(passes),
        stress_kpa=tuple(stresses),
        equivalent_passes=tuple(n_eq),
        delta_p_after_block_mm=tuple(after),
        stress_in_range=stress_ok,
        deformation_in_range=deform_ok,
        valid=all(stress_ok) and deform_ok,
        messages=tuple(messages),
        model=model,
    )


def dlc(
    rms_dynamic_load: float | np.ndarray, static_load: float | np.ndarray
) -> float | np.ndarray:
    """Dynamic load coefficient DLC = rms dynamic load / static load.

    Parameters
    ----------
    rms_dynamic_load : float or array_like
        Rms of the dynamic tyre (or axle) load, any force unit, >= 0.
    static_load : float or array_like
        Static load in the same unit, > 0.

    Returns
    -------
    float or numpy.ndarray
        DLC [-]; measured values for heavy vehicles are typically 0.1-0.3.

    References
    ----------
    Sweatman (1983); OECD DIVINE (1998).
    """
    d = _nonnegative("rms_dynamic_load", rms_dynamic_load)
    s = np.asarray(static_load, dtype=float)
    if np.any(~(s > 0)):
        raise ValueError(f"static_load must be > 0, got minimum {float(np.nanmin(s))!r}")
    return _out(d / s)


def mean_axle_dynamic_load_kn(wheel_rms_n: np.ndarray) -> float | np.ndarray:
    """The paper's P_d: mean over axles of the sum of the wheels' rms dynamic loads.

    Parameters
    ----------
    wheel_rms_n : array_like
        Rms dynamic tyre loads [N], shape (..., n_axles, n_wheels_per_axle), e.g. Table 7 as
        [[right front, left front], [right rear, left rear]].

    Returns
    -------
    float or numpy.ndarray
        P_d [kN]. Paper Table 7 passive: ((6130.37 + 5986.38) + (4212.19 + 4286.77)) / 2 / 1000
        = 10.31 kN.

    Notes
    -----
    Paper section 5.3 ("the average of the front axle and the rear axle"). Adding the two
    wheels' rms values is exact only for fully correlated wheel loads; it bounds the axle rms
    from above.
    """
    w = _nonnegative("wheel_rms_n", wheel_rms_n)
    if w.ndim < 2:
        raise ValueError(
            f"wheel_rms_n must have shape (..., n_axles, n_wheels_per_axle), got {w.shape}"
        )
    return _out(np.mean(np.sum(w, axis=-1), axis=-1) / 1000.0)


def passes_over_horizons(
    passes_per_day: float,
    years: float | np.ndarray,
    days_per_year: float = 365,
    annual_growth: float = 0.0,
) -> float | np.ndarray:
    """Cumulative passes over one or more horizons (paper Table 8).

    N(Y) = passes_per_day x days_per_year x sum of (1 + g)^y over the years, i.e.
    Y for g = 0 and ((1 + g)^Y - 1) / g otherwise.

    Parameters
    ----------
    passes_per_day : float
        Passes at the section per day in the first year [-], >= 0 (paper: 288).
    years : float or array_like
        Horizons [year], >= 0.
    days_per_year : float
        Operating days per year [-], > 0 (paper: 365).
    annual_growth : float
        Annual traffic growth rate g [-], > -1.

    Returns
    -------
    float or numpy.ndarray
        Cumulative passes [-]; paper: 105 120 / 525 600 / 1 051 200 at 1 / 5 / 10 years.
    """
    ppd = float(passes_per_day)
    if not (ppd >= 0 and math.isfinite(ppd)):
        raise ValueError(f"passes_per_day must be a finite number >= 0, got {passes_per_day!r}")
    dpy = float(days_per_year)
    if not (dpy > 0 and math.isfinite(dpy)):
        raise ValueError(f"days_per_year must be a finite number > 0, got {days_per_year!r}")
    g = float(annual_growth)
    if not (g > -1 and math.isfinite(g)):
        raise ValueError(f"annual_growth must be a finite number > -1, got {annual_growth!r}")
    y = _nonnegative("years", years)
    factor = y if g == 0 else np.expm1(y * np.log1p(g)) / g
    return _out(ppd * dpy * factor)


def fourth_power_esal(
    load_kn: float | np.ndarray,
    reference_load_kn: float,
    passes: float | np.ndarray,
    exponent: float = 4.0,
) -> float | np.ndarray:
    """Equivalent standard axle loads by the fourth-power law (secondary indicator).

    ESAL = N (P / P_ref)^4.

    Parameters
    ----------
    load_kn : float or array_like
        Axle load P [kN], >= 0.
    reference_load_kn : float
        Reference (standard) axle load P_ref [kN], > 0 (e.g. 80 kN AASHO, 100 kN JTG D40).
    passes : float or array_like
        Passes N [-], >= 0.
    exponent : float
        Load-equivalence exponent [-], 4 by default.

    Returns
    -------
    float or numpy.ndarray
        ESAL [-], elementwise (sum over load levels for a total).

    References
    ----------
    AASHO Road Test (HRB Special Report 61E, 1962).
    """
    p = _nonnegative("load_kn", load_kn)
    ref = float(reference_load_kn)
    if not (ref > 0 and math.isfinite(ref)):
        raise ValueError(
            f"reference_load_kn must be a finite number > 0, got {reference_load_kn!r}"
        )
    n = _nonnegative("passes", passes)
    return _out(n * (p / ref) ** float(exponent))


def fourth_power_dynamic_factor(dlc_value: float | np.ndarray) -> float | np.ndarray:
    """Mean fourth-power damage of a Gaussian dynamic load relative to the static load.

    E[(P_s + X)^4] / P_s^4 = 1 + 6 DLC^2 + 3 DLC^4 for X ~ N(0, (DLC P_s)^2).

    Parameters
    ----------
    dlc_value : float or array_like
        Dynamic load coefficient [-], >= 0.

    Returns
    -------
    float or numpy.ndarray
        Damage factor [-] (1.06 at DLC = 0.1, 1.24 at 0.2).

    References
    ----------
    Cebon, D. (1999), Handbook of Vehicle-Road Interaction, Swets & Zeitlinger.
    """
    c = _nonnegative("dlc_value", dlc_value)
    return _out(1.0 + 6.0 * c**2 + 3.0 * c**4)
