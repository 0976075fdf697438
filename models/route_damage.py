"""Distress at many locations along one wheel path, from response tables.

``distress.evaluate`` computes a layered response per load block (about 20 ms), too slow for
thousands of locations x tens of load blocks x several strategies. This module computes the
layered responses a model needs once, on a grid of wheel loads, asphalt moduli and lateral
offsets (``response_table``), interpolates them per block and location, and accumulates the
damage with each model's own rule, vectorised over locations and horizons
(``location_damage``).

Tables
------
A ``ResponseTable`` holds, for one structure, tyre pressure and tyre layout, the responses at
the model's points (see ``QUANTITIES``) for wheel loads on a fixed logarithmic lattice
P_k = 2^(k/4) N (4 nodes per doubling; only the nodes spanning the data are computed), asphalt
modulus factors on the lattice 2^(j/4) (only when speeds are given) and lateral offsets
0-0.8 m at 0.05 m between the wheel-position centre and the evaluation point (plus half the
dual spacing). Values are interpolated bilinearly in (log P, log E), of log |value| where all
four corners are positive, else of the value itself; below the lowest load node the response is
scaled in proportion to the load (used only for loads < 1/16 of the largest). Each lattice node
is one ``layered.response`` call, cached (``functools.lru_cache``) so that tables of
overlapping load ranges share nodes.

Asphalt stiffness and speed
---------------------------
The layer's ``modulus_pa`` is its modulus at ``MasterCurve.reference_speed_m_s`` (60 km/h) and
the layer temperature; at another speed it is scaled by |E*|(t(v), T) / |E*|(t(v_ref), T) of a
sigmoidal master curve (``MasterCurve``, MEPDG / Witczak form) with the A-VTS viscosity shift,
loading time t = L_eff / v and L_eff = 2 (a + Z_eff), Z_eff the Odemark equivalent depth of the
asphalt mid-depth (NCHRP 1-37A Appendix CC-3; frequency f = 1 / t as in the 2004 MEPDG, not
the 1 / (2 pi t) of Al-Qadi et al. 2008). Speeds below ``MIN_SPEED_M_S`` are clipped and
flagged.

Wander
------
With ``wander_sd_m > 0`` the wheel-position centre is normal about the wheel-path centre
(Pavement ME's treatment of ordinary traffic). For an evaluation point at lateral position e,
the wheel positions w = e -+ x_j (x_j the table offsets) get the normal probability of the
interval between the neighbouring positions' midpoints (the outermost ones take the tails);
each block's repetitions are split over the offsets by these weights, each offset with its own
response, and applied in order (offsets ascending) by the model's accumulation rule. With
``wander_sd_m == 0`` the same code runs with one offset of weight 1. Damage is evaluated at the
tyre centre and, for a dual, also between the tyres (e = 0 and e = s / 2 from the dual centre);
the largest is reported.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numba
import numpy as np
from scipy import interpolate, special

from models import distress, layered, pavement
from models.errors import InputError
from models.structures import PavementStructure, tyre_loads

__all__ = [
    "MIN_SPEED_M_S",
    "MODELS",
    "QUANTITIES",
    "DistressArray",
    "LocationDamage",
    "MasterCurve",
    "ResponseTable",
    "clear_response_cache",
    "effective_length_m",
    "location_damage",
    "modulus_ratio",
    "response_table",
]

MIN_SPEED_M_S = 1.0
"""Speeds below this [m/s] are clipped to it (standing traffic is outside the models)."""

MODELS = ("mepdg", "paper-layered", "paper", "esal")
"""Model names accepted by ``location_damage`` (as ``distress.MODELS``)."""

QUANTITIES = ("mepdg-flexible", "mepdg-rigid", "paper-layered")
"""Response tables: vertical strains at the MEPDG points (flexible), largest horizontal
tensile stress at the slab bottom (rigid), vertical stresses at the top of the granular layer
and of the subgrade (paper-layered)."""

_IN = 0.0254
_LOAD_STEP = 2.0 ** 0.25  # lattice ratio of the wheel-load nodes
_MODULUS_STEP = 2.0 ** 0.25  # lattice ratio of the asphalt modulus factors
_OFFSET_STEP_M = 0.05
_OFFSET_MAX_M = 0.8
_LOWEST_LOAD_FRACTION = 1.0 / 16.0
_CHUNK_VALUES = 1 << 21  # responses interpolated at once by _Context.block_chunks (16 MB)
_PSI_PA = 6894.757293168361


# --------------------------------------------------------------------------------------------
# asphalt master curve
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MasterCurve:
    """Sigmoidal dynamic-modulus master curve with the A-VTS time-temperature shift.

    log10 |E*| = delta + alpha / (1 + exp(beta + gamma log10 t_r))   (|E*| in Pa),
    log10 t_r = log10 t - c (log10 eta(T) - log10 eta(T_ref)),
    log10 log10 eta(T) = A + VTS log10 T_R   (eta [cP], T_R [deg Rankine]),

    t the loading time [s] (MEPDG: t = 1 / f).

    Defaults: the Witczak 1-37A predictive equation (Andrei, Witczak and Mirza 1999; NCHRP
    1-37A 2004, Part 2 Ch. 2) written as a master curve at T_ref = 70 F for a dense-graded mix
    of this module's choice (6 % passing No. 200, 40 % retained on No. 4, 20 % on 3/8 in, 0 %
    on 3/4 in, 7 % air voids, 11 % effective binder by volume) and the MEPDG level-3 binder
    defaults for PG 64-22 (A = 10.98, VTS = -3.680, read from secondary material; verify):
    delta = -1.249937 + 0.029232 p200 - 0.001767 p200^2 - 0.002841 p4 - 0.058097 Va
    - 0.802208 Vbeff / (Vbeff + Va) + log10(1e5 psi in Pa), alpha = 3.871977 - 0.0021 p4
    + 0.003958 p38 - 0.000017 p38^2 + 0.005470 p34, beta = -0.603313 - 0.393532 log10
    eta_ref [1e6 P], gamma = 0.313351, c = 0.393532 / 0.313351 (``from_witczak``). Only ratios
    of |E*| are used here (see ``modulus_ratio``), so the mix's absolute modulus does not
    matter, only the curve's slope at the layer temperature.

    Parameters
    ----------
    delta, alpha : float
        [log10 Pa] lower asymptote and span.
    beta, gamma : float
        [-] sigmoid shape at the reference temperature (t in s).
    shift_c : float
        [-] c of the viscosity shift.
    a_vts, vts : float
        A-VTS viscosity-temperature coefficients (T in deg Rankine, eta in cP).
    reference_temperature_c : float
        T_ref [deg C] of beta.
    max_viscosity_p : float
        Viscosity cap [P] (MEPDG: 2.7e10 P).
    reference_speed_m_s : float
        Speed at which a layer's ``modulus_pa`` applies [m/s] (60 km/h).
    source : str
    """

    delta: float = 6.689804760676459
    alpha: float = 3.860337
    beta: float = -1.0084256832938558
    gamma: float = 0.313351
    shift_c: float = 0.393532 / 0.313351
    a_vts: float = 10.98
    vts: float = -3.680
    reference_temperature_c: float = (70.0 - 32.0) * 5.0 / 9.0
    max_viscosity_p: float = 2.7e10
    reference_speed_m_s: float = 60.0 / 3.6
    source: str = (
        "Witczak 1-37A |E*| equation (NCHRP 1-37A 2004 Part 2 Ch. 2) as a master curve at 70 F, "
        "dense-graded mix p200 6, p4 40, p38 20, p34 0, Va 7, Vbeff 11 (this module's choice), "
        "PG 64-22 A 10.98 VTS -3.680 (MEPDG level 3, secondary material; verify)"
    )

    def __post_init__(self) -> None:
        for name in ("delta", "alpha", "beta", "gamma", "shift_c", "a_vts", "vts",
                     "reference_temperature_c"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise InputError(f"MasterCurve.{name} must be a finite number, got {v!r}")
        for name in ("alpha", "gamma", "max_viscosity_p", "reference_speed_m_s"):
            v = getattr(self, name)
            if not v > 0:
                raise InputError(f"MasterCurve.{name} must be > 0, got {v!r}")

    @classmethod
    def from_witczak(
        cls, p200: float = 6.0, p4: float = 40.0, p38: float = 20.0, p34: float = 0.0,
        air_voids_pct: float = 7.0, vbeff_pct: float = 11.0, a_vts: float = 10.98,
        vts: float = -3.680, **kwargs,
    ) -> MasterCurve:
        """The Witczak 1-37A equation as a master curve (gradation in %, volumes in %)."""
        va, vb = air_voids_pct, vbeff_pct
        delta_psi5 = (-1.249937 + 0.029232 * p200 - 0.001767 * p200**2 - 0.002841 * p4
                      - 0.058097 * va - 0.802208 * vb / (vb + va))
        alpha = 3.871977 - 0.0021 * p4 + 0.003958 * p38 - 0.000017 * p38**2 + 0.005470 * p34
        probe = cls(a_vts=a_vts, vts=vts, **kwargs)
        log_eta_ref = probe.log10_viscosity_p(probe.reference_temperature_c) - 6.0  # [1e6 P]
        return cls(
            delta=delta_psi5 + math.log10(1e5 * _PSI_PA),
            alpha=alpha,
            beta=float(-0.603313 - 0.393532 * log_eta_ref),
            gamma=0.313351,
            shift_c=0.393532 / 0.313351,
            a_vts=a_vts,
            vts=vts,
            **kwargs,
        )

    def log10_viscosity_p(self, temperature_c):
        """log10 binder viscosity [P] from A-VTS, capped at ``max_viscosity_p``."""
        t_r = (np.asarray(temperature_c, dtype=float) * 9.0 / 5.0 + 32.0) + 459.67
        log_cp = 10.0 ** (self.a_vts + self.vts * np.log10(t_r))
        return np.minimum(log_cp - 2.0, math.log10(self.max_viscosity_p))  # cP -> P

    def modulus_pa(self, loading_time_s, temperature_c):
        """|E*| [Pa] at loading time t [s] and temperature [deg C]."""
        t = np.asarray(loading_time_s, dtype=float)
        shift = self.shift_c * (
            self.log10_viscosity_p(temperature_c)
            - self.log10_viscosity_p(self.reference_temperature_c)
        )
        log_tr = np.log10(t) - shift
        return 10.0 ** (self.delta + self.alpha / (1.0 + np.exp(self.beta + self.gamma * log_tr)))


def effective_length_m(structure: PavementStructure, contact_radius: float | np.ndarray):
    """MEPDG effective length L_eff = 2 (a + Z_eff) [m] at the asphalt mid-depth.

    Z_eff = sum over the asphalt above the mid-depth of h_i (E_i / E_subgrade)^(1/3) (Odemark,
    NCHRP 1-37A Appendix CC-3), with the layers' reference moduli. Zero asphalt: 2 a.
    """
    layers = structure.layers
    e_sg = layers[-1].modulus_pa
    h_ac = sum(lay.thickness_m for lay in _asphalt_layers(structure))
    z_mid, z_eff, top = 0.5 * h_ac, 0.0, 0.0
    for lay in _asphalt_layers(structure):
        part = max(0.0, min(lay.thickness_m, z_mid - top))
        z_eff += part * (lay.modulus_pa / e_sg) ** (1.0 / 3.0)
        top += lay.thickness_m
    return 2.0 * (np.asarray(contact_radius, dtype=float) + z_eff)


def modulus_ratio(
    master_curve: MasterCurve, speed_m_s, temperature_c: float, length_m
) -> np.ndarray:
    """|E*|(L / v, T) / |E*|(L / v_ref, T) [-] (1 exactly at the reference speed)."""
    v = np.asarray(speed_m_s, dtype=float)
    e = master_curve.modulus_pa(length_m / v, temperature_c)
    e_ref = master_curve.modulus_pa(length_m / master_curve.reference_speed_m_s, temperature_c)
    return e / e_ref


def _asphalt_layers(structure):
    out = []
    for lay in structure.layers:
        if lay.material != "asphalt":
            break
        out.append(lay)
    return out


def _asphalt_temperature_c(structure) -> float:
    ac = _asphalt_layers(structure)
    h = sum(lay.thickness_m for lay in ac)
    return sum(lay.thickness_m * lay.temperature_for_month_c(None) for lay in ac) / h


# --------------------------------------------------------------------------------------------
# response tables
# --------------------------------------------------------------------------------------------


def _points(structure: PavementStructure, quantity: str, coef) -> tuple[float, ...]:
    """Depths [m] of a quantity's points (MEPDG: as ``distress.mepdg``)."""
    depths = structure.depths_m
    layers = structure.layers
    if quantity == "mepdg-flexible":
        z = []
        n_ac = len(_asphalt_layers(structure))
        for i in range(n_ac):
            mid, _ = distress.asphalt_rut_sublayers_m(layers[i].thickness_m, coef)
            z.extend(depths[i] + mid)
        z += [depths[i] + 0.5 * layers[i].thickness_m for i in range(n_ac, len(layers) - 1)]
        z += [depths[-1] + 1e-9, depths[-1] + coef.subgrade_probe_m]
        return tuple(float(v) for v in z)
    if quantity == "mepdg-rigid":
        return (float(layers[0].thickness_m),)
    if quantity == "paper-layered":
        gran = [i for i, lay in enumerate(layers) if lay.material == "granular"]
        return tuple(float(depths[i]) for i in gran[:1]) + (float(depths[-1]),)
    raise InputError(f"quantity must be one of {list(QUANTITIES)}, got {quantity!r}")


_NODE_STORE = None


def use_node_store(store) -> None:
    """Keep the table nodes' layered responses in ``store`` as well as in memory.

    ``store`` has ``get(key) -> ndarray or None`` and ``put(key, ndarray)`` (None: memory
    only). The key is a SHA-256 of the node's arguments and of the sources of ``layered``,
    ``structures`` and this module, so a code change never reads an old response. The
    pipeline gives a folder store so that nightly runs and tests reuse the ~70 ms responses.
    """
    global _NODE_STORE
    _NODE_STORE = store


def node_store():
    """The store given to :func:`use_node_store`, or None."""
    return _NODE_STORE


@functools.lru_cache(maxsize=1)
def _code_stamp() -> str:
    import hashlib
    import inspect

    from models import structures as _structures

    h = hashlib.sha256()
    for mod in (layered, _structures, sys.modules[__name__]):
        h.update(inspect.getsource(mod).encode())
    return h.hexdigest()


@functools.lru_cache(maxsize=8192)
def _node(structure, quantity, depths, pressure_pa, layout, dual_spacing_m, load_n, factor,
          offsets):
    """Responses [n_offsets, n_depths] at one load and modulus factor (one layered call)."""
    key = None
    if _NODE_STORE is not None:
        import hashlib

        key = hashlib.sha256(repr((_code_stamp(), structure, quantity, depths, pressure_pa,
                                   layout, dual_spacing_m, load_n, factor, offsets))
                             .encode()).hexdigest()
        hit = _NODE_STORE.get(key)
        if hit is not None:
            hit = np.array(hit, dtype=float)
            hit.flags.writeable = False
            return hit
    out = _node_response(structure, quantity, depths, pressure_pa, layout, dual_spacing_m,
                         load_n, factor, offsets)
    if key is not None:
        _NODE_STORE.put(key, out)
    return out


def _node_response(structure, quantity, depths, pressure_pa, layout, dual_spacing_m, load_n,
                   factor, offsets):
    layers = structure.layers
    n_ac = len(_asphalt_layers(structure))
    moduli = tuple(
        lay.modulus_pa * factor if i < n_ac else lay.modulus_pa for i, lay in enumerate(layers)
    )
    struct = layered.Structure(structure.thickness_m, moduli, tuple(lay.poisson for lay in layers))
    loads = tyre_loads(load_n, pressure_pa, layout, dual_spacing_m)
    pts = np.array([[x, 0.0, z] for x in offsets for z in depths])
    res = layered.response(struct, loads, pts)
    shape = (len(offsets), len(depths))
    if quantity == "mepdg-flexible":
        out = np.asarray(res.epsilon_z).reshape(shape)
    elif quantity == "mepdg-rigid":
        out = (-np.minimum(res.sigma_x, res.sigma_y)).reshape(shape)
    else:
        out = np.asarray(res.sigma_z).reshape(shape)
    out = np.array(out, dtype=float)
    out.flags.writeable = False
    return out


def clear_response_cache() -> None:
    """Forget the cached layered responses of the table nodes."""
    _node.cache_clear()


@dataclass(frozen=True)
class ResponseTable:
    """Responses on a grid of wheel loads, asphalt modulus factors and lateral offsets.

    Attributes
    ----------
    quantity : str
        One of ``QUANTITIES``; unit: strain [-] (mepdg-flexible) or stress [Pa].
    depths_m : tuple of float
        Depths of the points [m].
    loads_n : numpy.ndarray
        Wheel-load nodes [N] (both tyres of a dual), ascending.
    modulus_factors : numpy.ndarray
        Asphalt modulus factors [-] applied to every asphalt layer, ascending.
    offsets_m : numpy.ndarray
        Lateral offsets of the point from the wheel-position centre [m], ascending.
    values : numpy.ndarray
        [n_factors, n_loads, n_offsets, n_depths].
    structure, pressure_pa, layout, dual_spacing_m
        What the table was computed for.
    """

    quantity: str
    depths_m: tuple[float, ...]
    loads_n: np.ndarray
    modulus_factors: np.ndarray
    offsets_m: np.ndarray
    values: np.ndarray
    structure: PavementStructure
    pressure_pa: float
    layout: str
    dual_spacing_m: float | None
    _slope: np.ndarray = field(repr=False, default=None)
    _slope_e: np.ndarray = field(repr=False, default=None)

    def __post_init__(self) -> None:
        # monotone piecewise-cubic (PCHIP) slopes d value / d log P and d value / d log E at
        # the nodes
        for name, nodes, axis in (("_slope", self.loads_n, 1),
                                  ("_slope_e", self.modulus_factors, 0)):
            if len(nodes) > 1:
                slope = interpolate.PchipInterpolator(
                    np.log(nodes), self.values, axis=axis).derivative()(np.log(nodes))
            else:
                slope = np.zeros_like(self.values)
            slope = np.asarray(slope, dtype=float)
            slope.flags.writeable = False
            object.__setattr__(self, name, slope)

    def prepare(self, load_n: np.ndarray, factor: np.ndarray | None = None):
        """Interpolation indices and weights for loads [N] and modulus factors [-] (arrays of
        one shape, flattened); loads must be >= 0."""
        load_n = np.asarray(load_n, dtype=float).ravel()
        ip0, ip1, wp = _bracket(np.log(self.loads_n), np.log(np.maximum(load_n, 1e-300)))
        hp = _hermite(wp, np.log(self.loads_n), ip0, ip1)
        scale = np.where(load_n < self.loads_n[0], load_n / self.loads_n[0], 1.0)
        if factor is None:
            factor = np.ones_like(load_n)
        factor = np.asarray(factor, dtype=float).ravel()
        ie0, ie1, we = _bracket(np.log(self.modulus_factors), np.log(factor))
        he = _hermite(we, np.log(self.modulus_factors), ie0, ie1)
        return ie0, ie1, he, ip0, ip1, wp, hp, scale

    def interpolate(self, prepared, offset_indices) -> np.ndarray:
        """Values [len(offset_indices), n_loads, n_depths] at the prepared loads and factors:
        cubic Hermite with PCHIP node slopes in log P, then in log E (E slopes interpolated
        linearly in log P)."""
        ie0, ie1, he, ip0, ip1, wp, hp, scale = prepared
        j = np.asarray(offset_indices, dtype=int)[:, None]

        def col(h):
            return h[None, :, None]

        def along_load(ie):
            idx0 = (ie[None, :], ip0[None, :], j)
            idx1 = (ie[None, :], ip1[None, :], j)
            v = (col(hp[0]) * self.values[idx0] + col(hp[1]) * self._slope[idx0]
                 + col(hp[2]) * self.values[idx1] + col(hp[3]) * self._slope[idx1])
            if len(self.modulus_factors) == 1:
                return v, None
            de = (1.0 - col(wp)) * self._slope_e[idx0] + col(wp) * self._slope_e[idx1]
            return v, de

        v0, d0 = along_load(ie0)
        if len(self.modulus_factors) == 1:
            return v0 * scale[None, :, None]
        v1, d1 = along_load(ie1)
        out = col(he[0]) * v0 + col(he[1]) * d0 + col(he[2]) * v1 + col(he[3]) * d1
        return out * scale[None, :, None]


def _hermite(t, nodes, i0, i1):
    """Cubic Hermite basis (h00, h10 dx, h01, h11 dx) at fraction t of [nodes[i0], nodes[i1]]."""
    dx = nodes[i1] - nodes[i0]
    t2 = t * t
    t3 = t2 * t
    return (2 * t3 - 3 * t2 + 1, (t3 - 2 * t2 + t) * dx, -2 * t3 + 3 * t2, (t3 - t2) * dx)


_hermite_1 = numba.njit(cache=True, inline="always")(_hermite)
"""The compiled :func:`_hermite`, for one value (the MEPDG kernel's interpolation)."""


def _bracket(nodes_log: np.ndarray, u: np.ndarray):
    n = len(nodes_log)
    if n == 1:
        zero = np.zeros(np.shape(u), dtype=int)
        return zero, zero, np.zeros(np.shape(u))
    i = np.clip(np.searchsorted(nodes_log, u, side="right") - 1, 0, n - 2)
    w = np.clip((u - nodes_log[i]) / (nodes_log[i + 1] - nodes_log[i]), 0.0, 1.0)
    return i, i + 1, w


def _lattice(lo: float, hi: float, step: float, margin: int = 1) -> np.ndarray:
    """Nodes step^k spanning [lo, hi] with ``margin`` extra nodes each side."""
    k0 = math.floor(math.log(lo) / math.log(step) + 1e-9)
    k1 = math.ceil(math.log(hi) / math.log(step) - 1e-9)
    k0, k1 = k0 - margin, max(k1, k0 + 1) + margin
    return np.array([math.exp(k * math.log(step)) for k in range(k0, k1 + 1)])


def _offsets(layout: str, dual_spacing_m: float | None, wander_sd_m: float) -> np.ndarray:
    e_max = 0.0 if layout == "single" else 0.5 * dual_spacing_m
    top = max(_OFFSET_MAX_M, e_max + 4.0 * wander_sd_m)
    n = math.ceil(top / _OFFSET_STEP_M - 1e-9)
    grid = [round(k * _OFFSET_STEP_M, 12) for k in range(n + 1)]
    if layout == "dual":
        grid.append(float(0.5 * dual_spacing_m))
    return np.array(sorted(set(grid)))


def response_table(
    structure: PavementStructure,
    quantity: str,
    *,
    pressure_pa: float,
    layout: str = "single",
    dual_spacing_m: float | None = None,
    loads_n=None,
    modulus_factors=(1.0,),
    offsets_m=None,
    coefficients: distress.MepdgCoefficients | None = None,
) -> ResponseTable:
    """A response table (one cached ``layered.response`` per load and modulus node).

    Parameters
    ----------
    structure : PavementStructure
    quantity : {"mepdg-flexible", "mepdg-rigid", "paper-layered"}
    pressure_pa : float
        Tyre contact pressure [Pa].
    layout, dual_spacing_m
        As ``structures.tyre_loads``.
    loads_n : array_like or None
        Wheel-load nodes [N]; None: the lattice 2^(k/4) N from 0.3 to 2.5 x 62 kN.
    modulus_factors : array_like
        Asphalt modulus factors [-] (scale every asphalt layer's ``modulus_pa``).
    offsets_m : array_like or None
        Lateral offsets [m]; None: 0-0.8 m at 0.05 m (and half the dual spacing).
    coefficients : distress.MepdgCoefficients, optional
        For the MEPDG asphalt sublayering and subgrade probe depth.
    """
    if not isinstance(structure, PavementStructure):
        raise InputError(
            f"structure must be a structures.PavementStructure, got {type(structure).__name__}"
        )
    coef = coefficients or distress.MepdgCoefficients()
    depths = _points(structure, quantity, coef)
    tyre_loads(62e3, pressure_pa, layout, dual_spacing_m)  # validates pressure and layout
    if loads_n is None:
        loads_n = _lattice(0.3 * 62e3, 2.5 * 62e3, _LOAD_STEP)
    loads_n = np.sort(np.asarray(loads_n, dtype=float))
    factors = np.sort(np.asarray(modulus_factors, dtype=float))
    offsets = _offsets(layout, dual_spacing_m, 0.0) if offsets_m is None else np.sort(
        np.asarray(offsets_m, dtype=float))
    if not (np.all(loads_n > 0) and np.all(factors > 0) and np.all(offsets >= 0)):
        raise InputError("response_table: loads_n and modulus_factors must be > 0, offsets >= 0")
    spacing = None if dual_spacing_m is None else float(dual_spacing_m)
    off_key = tuple(float(x) for x in offsets)
    values = np.array([
        [_node(structure, quantity, depths, float(pressure_pa), layout, spacing, float(p),
               float(f), off_key) for p in loads_n]
        for f in factors
    ])
    values.flags.writeable = False
    return ResponseTable(quantity, depths, loads_n, factors, offsets, values, structure,
                         float(pressure_pa), layout, spacing)


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------


def _readonly(a) -> np.ndarray:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class DistressArray:
    """One distress along the wheel path.

    Attributes
    ----------
    name : str
    values : numpy.ndarray
        [n_horizons, n_locations] in ``unit``.
    unit : str
        "mm", "-" or "%".
    valid : numpy.ndarray
        [n_horizons, n_locations] bool: inside the model's calibration and free of flagged
        conditions.
    validity_note : str
        The range checked and why values are invalid; notes the caller must report.
    """

    name: str
    values: np.ndarray
    unit: str
    valid: np.ndarray
    validity_note: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", _readonly(np.asarray(self.values, dtype=float)))
        object.__setattr__(self, "valid", _readonly(np.asarray(self.valid, dtype=bool)))


@dataclass(frozen=True)
class LocationDamage:
    """Distress per horizon and location of one model on one wheel path.

    Attributes
    ----------
    model : str
        ``mepdg``, ``paper-layered``, ``paper`` or ``esal``.
    headline : str
        Name of the model's main distress (``total_rut``, ``fatigue_damage``,
        ``delta_granular``, ``permanent_deformation``, ``esal``).
    distresses : Mapping[str, DistressArray]
    lateral_position_m : numpy.ndarray
        [n_horizons, n_locations] lateral position of the evaluation point from the
        wheel-position centre [m] where the headline distress is largest (0: under the tyre
        of a single, between the tyres of a dual; s / 2: under a tyre of a dual).
    wander_sd_m : float
    coefficients : object
        The coefficient dataclass used.
    """

    model: str
    headline: str
    distresses: Mapping[str, DistressArray]
    lateral_position_m: np.ndarray
    wander_sd_m: float
    coefficients: object

    def __post_init__(self) -> None:
        object.__setattr__(self, "distresses", MappingProxyType(dict(self.distresses)))
        object.__setattr__(self, "lateral_position_m", _readonly(self.lateral_position_m))

    def __getitem__(self, name: str) -> DistressArray:
        if name not in self.distresses:
            raise KeyError(f"distress must be one of {list(self.distresses)}, got {name!r}")
        return self.distresses[name]

    @property
    def values(self) -> np.ndarray:
        """The headline distress [n_horizons, n_locations]."""
        return self.distresses[self.headline].values


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------


def _check_inputs(wheel_load_n, repetitions, speed_m_s, wander_sd_m):
    p = np.asarray(wheel_load_n, dtype=float)
    if p.ndim != 2 or p.size == 0:
        raise InputError(
            f"wheel_load_n must be a 2-D array [n_blocks, n_locations] [N], got shape {p.shape}"
        )
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise InputError("wheel_load_n must be finite and >= 0 [N] (got NaN, inf or negative)")
    n = np.asarray(repetitions, dtype=float)
    if n.ndim != 2 or n.shape[1] != p.shape[0]:
        raise InputError(
            f"repetitions must be [n_horizons, n_blocks] with n_blocks = {p.shape[0]} "
            f"(wheel_load_n rows), got shape {n.shape}"
        )
    if not np.all(np.isfinite(n)) or np.any(n < 0):
        raise InputError("repetitions must be finite and >= 0 [-]")
    v = None
    if speed_m_s is not None:
        v = np.asarray(speed_m_s, dtype=float)
        if v.shape != p.shape:
            raise InputError(
                f"speed_m_s must have the shape of wheel_load_n {p.shape}, got {v.shape}"
            )
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise InputError("speed_m_s must be finite and >= 0 [m/s]")
    if not (isinstance(wander_sd_m, int | float) and math.isfinite(wander_sd_m)
            and wander_sd_m >= 0):
        raise InputError(f"wander_sd_m must be a finite number >= 0 [m], got {wander_sd_m!r}")
    return p, n, v


def _wander_weights(offsets: np.ndarray, e: float, sd: float) -> list[tuple[int, float]]:
    """(offset index, probability) of the wheel positions w = e -+ x_j, offsets ascending."""
    j_e = int(np.argmin(np.abs(offsets - e)))
    if sd == 0.0:
        return [(j_e, 1.0)]
    w = np.concatenate([e - offsets, e + offsets])
    j = np.concatenate([np.arange(len(offsets)), np.arange(len(offsets))])
    w, first = np.unique(w, return_index=True)
    j = j[first]
    edges = np.concatenate([[-np.inf], 0.5 * (w[1:] + w[:-1]), [np.inf]])
    mass = special.ndtr(edges[1:] / sd) - special.ndtr(edges[:-1] / sd)
    acc = np.zeros(len(offsets))
    np.add.at(acc, j, mass)
    return [(int(k), float(acc[k])) for k in range(len(offsets)) if acc[k] > 0]


# --------------------------------------------------------------------------------------------
# location_damage
# --------------------------------------------------------------------------------------------


def location_damage(
    model: str,
    structure: PavementStructure | None,
    wheel_load_n,
    repetitions,
    *,
    pressure_pa: float,
    layout: str = "single",
    dual_spacing_m: float | None = None,
    speed_m_s=None,
    wander_sd_m: float = 0.0,
    master_curve: MasterCurve | None = None,
    coefficients=None,
    bedrock_depth_m: float | None = None,
) -> LocationDamage:
    """Distress at every location of a wheel path, for several horizons.

    Parameters
    ----------
    model : {"mepdg", "paper-layered", "paper", "esal"}
    structure : PavementStructure or None
        Required for ``mepdg`` and ``paper-layered``; a concrete surface selects the JPCP
        fatigue branch of ``mepdg``.
    wheel_load_n : array_like
        [n_blocks, n_locations] total (static + dynamic) load of the wheel position [N] (both
        tyres of a dual), >= 0. A block is e.g. one axle of one service pattern.
    repetitions : array_like
        [n_horizons, n_blocks] axle passes of each block within each horizon [-]. Blocks are
        applied in row order within each horizon; horizons are independent.
    pressure_pa : float
        Tyre contact pressure [Pa].
    layout, dual_spacing_m
        Tyre layout as ``structures.tyre_loads``.
    speed_m_s : array_like or None
        [n_blocks, n_locations] speed [m/s] for the asphalt modulus (``MasterCurve``); None:
        every asphalt layer at its ``modulus_pa``. Clipped below at ``MIN_SPEED_M_S``.
    wander_sd_m : float
        Standard deviation of the lateral wheel position [m] (0: guided).
    master_curve : MasterCurve, optional
        Default ``MasterCurve()``.
    coefficients : optional
        ``distress.MepdgCoefficients`` (mepdg flexible), ``distress.JpcpCoefficients`` (mepdg
        rigid), ``distress.PaperLayeredCoefficients``, ``pavement.PavementModel`` (paper),
        ``distress.EsalCoefficients``.
    bedrock_depth_m : float or None
        Bedrock below the top of the subgrade [m] (mepdg flexible).

    Returns
    -------
    LocationDamage
        mepdg flexible: total_rut, asphalt_rut, granular_rut, subgrade_rut [mm];
        mepdg rigid: fatigue_damage [-], cracking [%]; paper-layered: delta_granular,
        delta_subgrade [mm]; paper: permanent_deformation [mm]; esal: esal [-].

    Notes
    -----
    Accumulation as ``distress``: strain hardening per asphalt sublayer and unbound layer
    (mepdg), equivalent passes of eq 5 (paper, paper-layered, ``pavement``), Miner's sum
    (JPCP), a plain sum (esal), vectorised over locations and horizons. ``paper`` uses eq 7
    with axle load = 2 x wheel load and ``esal`` (2 P / 80 kN)^4 without a mean dynamic factor
    (the dynamic load is already in the wheel load); neither has a lateral dimension, so
    wander and speed do not enter them.
    """
    if model not in MODELS:
        raise InputError(f"model must be one of {list(MODELS)}, got {model!r}")
    p, reps, v = _check_inputs(wheel_load_n, repetitions, speed_m_s, wander_sd_m)
    wander_sd_m = float(wander_sd_m)
    if model == "paper":
        return _paper(p, reps, coefficients, wander_sd_m)
    if model == "esal":
        return _esal(p, reps, coefficients, wander_sd_m)
    if not isinstance(structure, PavementStructure):
        raise InputError(
            f"structure must be a structures.PavementStructure for model {model!r}, "
            f"got {type(structure).__name__}"
        )
    tyre_loads(62e3, pressure_pa, layout, dual_spacing_m)  # validates
    rigid = structure.surface == "rigid"
    quantity = {"mepdg": "mepdg-rigid" if rigid else "mepdg-flexible",
                "paper-layered": "paper-layered"}[model]
    if model == "mepdg" and not rigid:
        coef = coefficients or distress.MepdgCoefficients()
    else:
        coef = None
    ctx = _Context(structure, quantity, p, reps, v, float(pressure_pa), layout,
                   dual_spacing_m, wander_sd_m, master_curve or MasterCurve(), coef)
    if model == "mepdg" and rigid:
        return _jpcp(ctx, coefficients or distress.JpcpCoefficients())
    if model == "mepdg":
        return _mepdg_flexible(ctx, coef, bedrock_depth_m)
    return _paper_layered(ctx, coefficients or distress.PaperLayeredCoefficients())


class _Context:
    """Table, interpolation per block, wander weights and speed flags of one evaluation."""

    def __init__(self, structure, quantity, p, reps, v, pressure, layout, spacing, sd, mc,
                 coef):
        self.structure, self.p, self.reps, self.sd = structure, p, reps, sd
        self.layout, self.spacing = layout, spacing
        used = np.any(reps > 0, axis=0)  # blocks with passes in some horizon
        self.speed_clipped = np.zeros(p.shape[1], dtype=bool)
        factor = None
        has_ac = bool(_asphalt_layers(structure))
        if v is not None and has_ac:
            self.speed_clipped = np.any((v < MIN_SPEED_M_S) & used[:, None], axis=0)
            tyre = p / 2.0 if layout == "dual" else p
            a = np.sqrt(np.maximum(tyre, 1e-9) / (math.pi * pressure))
            length = effective_length_m(structure, a)
            factor = modulus_ratio(mc, np.maximum(v, MIN_SPEED_M_S),
                                   _asphalt_temperature_c(structure), length)
            factors = _lattice(float(factor.min()), float(factor.max()), _MODULUS_STEP)
        else:
            factors = np.array([1.0])
        positive = p[p > 0]
        hi = float(positive.max()) if positive.size else 62e3
        lo = max(float(positive.min()) if positive.size else hi, hi * _LOWEST_LOAD_FRACTION)
        self.table = response_table(
            structure, quantity, pressure_pa=pressure, layout=layout, dual_spacing_m=spacing,
            loads_n=_lattice(lo, hi, _LOAD_STEP), modulus_factors=factors,
            offsets_m=_offsets(layout, spacing, sd), coefficients=coef,
        )
        self.factor = factor
        offsets = self.table.offsets_m
        self.positions = [0.0] if layout == "single" else [0.0, 0.5 * float(spacing)]
        self.weights = [_wander_weights(offsets, e, sd) for e in self.positions]
        self.needed = sorted({j for ws in self.weights for j, _ in ws})
        self.tail_note = ""
        if sd > 0 and offsets[-1] < self.positions[-1] + 3.0 * sd:
            self.tail_note = "wander tails beyond the table's largest offset are lumped there"

    def block_chunks(self):
        """Consecutive blocks b0 .. b1 - 1 at a time: (b0, b1, {offset index: response
        [b1 - b0, n_locations, n_depths]}), as many blocks a chunk as fit in
        :data:`_CHUNK_VALUES` values (at least one).

        The interpolation is elementwise, so a chunk's values are those of its blocks one at a
        time, bit for bit; a chunk only spares the per-block cost of the numpy calls (an 18 km
        route's damage stage makes about 250 000 of them).
        """
        n_b, n_loc = self.p.shape
        n_dep = self.table.values.shape[3]
        step = max(1, _CHUNK_VALUES // max(1, len(self.needed) * n_loc * n_dep))
        for b0 in range(0, n_b, step):
            b1 = min(n_b, b0 + step)
            prep = self.table.prepare(self.p[b0:b1],
                                      None if self.factor is None else self.factor[b0:b1])
            vals = self.table.interpolate(prep, self.needed).reshape(
                len(self.needed), b1 - b0, n_loc, n_dep)
            yield b0, b1, {j: vals[k] for k, j in enumerate(self.needed)}

    def blocks(self):
        """Per block b: {offset index: response [n_locations, n_depths]} (read-only use: the
        arrays are views of a chunk's, :meth:`block_chunks`)."""
        for b0, b1, chunk in self.block_chunks():
            for b in range(b0, b1):
                yield b, {j: v[b - b0] for j, v in chunk.items()}

    def speed_note(self) -> str:
        if self.factor is None:
            return "asphalt at the layers' modulus_pa (no speed given)"
        return (f"asphalt modulus scaled by the master curve to each block's speed (reference "
                f"{MasterCurve().reference_speed_m_s * 3.6:g} km/h); speeds below "
                f"{MIN_SPEED_M_S:g} m/s are clipped to it, so locations where the train stops "
                f"get the damage of creeping at {MIN_SPEED_M_S:g} m/s, a lower bound (standing "
                f"at a stop is outside the models)")

    def wander_note(self) -> str:
        if self.sd == 0:
            return "zero lateral wander (guided): every pass on one wheel path"
        return (f"lateral wander normal with sd {self.sd:g} m over offsets at "
                f"{_OFFSET_STEP_M:g} m" + (f"; {self.tail_note}" if self.tail_note else ""))


def _pick(totals, *components):
    """Per [horizon, location], the lateral position with the largest total, and the
    components there. totals: [n_e, n_h, n_loc]."""
    idx = np.argmax(totals, axis=0)[None]
    pick = [np.take_along_axis(np.asarray(c), idx, axis=0)[0] for c in (totals, *components)]
    return idx[0], pick


def _mepdg_flexible(ctx: _Context, coef, bedrock_depth_m) -> LocationDamage:
    """MEPDG rut per location, as distress.mepdg (flexible) for one location.

    Asphalt sublayers: eps_p = c N^k with c = eps_z k_z 10^k1r T^k2r; blocks by strain hardening
    (N_eq = (|eps_p| / |c|)^(1/k), eps_p = c (N_eq + n)^k). The wander sub-blocks of one block
    are combined first: c_eff = sgn(S) |S|^k, S = sum_j w_j sgn(c_j) |c_j|^(1/k). For strains of
    one sign this equals applying the sub-blocks in turn (the power law separates); where they
    differ in sign (near-surface sublayers in extension under a distant wheel) the sequential
    rule would flip the sign of the whole accumulated strain, so the sub-block subtracts its
    equivalent passes instead. Unbound layers and subgrade: the Tseng-Lytton law, sub-blocks
    applied in turn (offsets ascending) by strain hardening; a sub-block whose asymptote is
    below the damage already reached adds nothing (as in distress.mepdg). The subgrade's
    plastic strain 152 mm below its top follows the top's equivalent passes (distress.mepdg)
    for one lateral position; under wander it is hardened on its own strain, because the
    sub-blocks' strain ratios differ and tying the lower point to the top made the decay
    length, and the subgrade rut, diverge (the two rules agree when the ratio is the same in
    every block, and differ by < 1 % for the 55-70 kN blocks of the tests).

    The block loop runs compiled, location by location (:func:`_mepdg_blocks`, about 2 x
    faster than numpy on a route's blocks); the vectorised numpy form it replaced is kept as
    :func:`_mepdg_accumulate_vectorised`, the reference the tests compare it with.
    """
    st = ctx.structure
    layers = st.layers
    depths = st.depths_m
    n_ac = len(_asphalt_layers(st))
    h_ac = sum(lay.thickness_m for lay in layers[:n_ac])
    sub_mid, sub_h, sub_layer = [], [], []
    for i in range(n_ac):
        mid, h = distress.asphalt_rut_sublayers_m(layers[i].thickness_m, coef)
        sub_mid.extend(depths[i] + mid)
        sub_h.extend(h)
        sub_layer.extend([i] * len(h))
    sub_mid, sub_h = np.array(sub_mid), np.array(sub_h)
    n_sub = len(sub_h)
    kz = np.array(distress.k_z(sub_mid / _IN, h_ac / _IN)) if n_ac else np.zeros(0)
    kfac = np.array([
        distress.asphalt_plastic_ratio(1.0, layers[sub_layer[j]].temperature_for_month_c(None)
                                       * 9.0 / 5.0 + 32.0, kz[j], coef)
        for j in range(n_sub)
    ])
    expo = coef.k3r_passes * coef.beta3r
    unbound = list(range(n_ac, len(layers) - 1))
    tl = [distress.tseng_lytton_parameters(layers[i].moisture_content_pct, coef) for i in unbound]
    gran_k = [coef.beta_s1_granular * coef.k_s1_granular * layers[i].thickness_m * tl[k][2]
              for k, i in enumerate(unbound)]
    sg_beta, sg_rho, sg_ratio = distress.tseng_lytton_parameters(
        layers[-1].moisture_content_pct, coef)
    k_sg = coef.beta_s1_subgrade * coef.k_s1_subgrade
    n_e, (n_h, n_loc) = len(ctx.positions), (ctx.reps.shape[0], ctx.p.shape[1])
    plastic = np.zeros((n_e, n_h, n_sub, n_loc))
    delta_gr = np.zeros((n_e, n_h, len(unbound), n_loc))
    top = np.zeros((n_e, n_h, n_loc))
    probe = np.zeros((n_e, n_h, n_loc))
    neg_strain = np.zeros(n_loc, dtype=bool)
    state = (plastic, delta_gr, top, probe, neg_strain)
    laws = (kfac, expo, gran_k, tl, k_sg, sg_ratio, sg_beta, sg_rho)
    _mepdg_accumulate(ctx, laws, state)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ac = np.sum(plastic * sub_h[None, None, :, None], axis=2)
        gr = np.sum(delta_gr, axis=2)
        bad_decay = (top > 0) & ((probe <= 0) | (probe >= top))
        k = np.log(top / probe) / coef.subgrade_probe_m
        h = math.inf if bedrock_depth_m is None else float(bedrock_depth_m)
        sg = np.where(top > 0, top * (-np.expm1(-k * h)) / k, 0.0)
        sg = np.where(bad_decay, np.nan, sg)
    total = ac + gr + sg
    idx, (total, ac, gr, sg) = _pick(np.where(np.isnan(total), -np.inf, total), ac, gr, sg)
    total = ac + gr + sg
    total_mm = 1000.0 * total
    # clipped speeds (stops) are noted, not invalid: the value there is a lower bound
    base_ok = np.isfinite(total_mm)
    notes = [
        "MEPDG (NCHRP 1-37A) national calibration: mixed truck traffic with 254 mm wander, total "
        "rut mostly below 25.4 mm; valid requires total rut <= 25.4 mm"
        + ("" if ctx.sd > 0 else "; zero wander puts every pass on one line, a lateral "
           "distribution the calibration sections did not have (the point transfer functions "
           "are those of repeated-load tests, which do)"),
        ctx.wander_note(),
        ctx.speed_note(),
    ]
    if np.any(kz < 0):
        notes.append(f"k_z < 0 in {int(np.sum(kz < 0))} asphalt sublayer(s) near the surface "
                     "(not clipped)")
    if np.any(neg_strain):
        notes.append("asphalt sublayer(s) in vertical extension under the load at "
                     f"{int(np.sum(neg_strain))} location(s): negative rut contribution")
    if np.any(bad_decay):
        notes.append("subgrade plastic strain does not decay with depth at some locations: "
                     "subgrade rut NaN, invalid")
    if any(layers[i].material == "cement-treated" for i in unbound):
        notes.append("cement-treated layers given the granular unbound rut model (MEPDG: "
                     "non-rutting)")
    note = "; ".join(notes)
    # zero wander is reported in the note, not made invalid: the transfer functions act on the
    # strain at a point, which a guided wheel repeats exactly (the lead's choice, see the note)
    valid = base_ok & (total_mm <= 25.4)
    comp_valid = base_ok
    mk = DistressArray
    return LocationDamage(
        model="mepdg",
        headline="total_rut",
        distresses={
            "total_rut": mk("total_rut", total_mm, "mm", valid, note),
            "asphalt_rut": mk("asphalt_rut", 1000.0 * ac, "mm", comp_valid & valid, note),
            "granular_rut": mk("granular_rut", 1000.0 * gr, "mm", comp_valid & valid, note),
            "subgrade_rut": mk("subgrade_rut", 1000.0 * sg, "mm", comp_valid & valid, note),
        },
        lateral_position_m=np.asarray(ctx.positions)[idx],
        wander_sd_m=ctx.sd,
        coefficients=coef,
    )


def _mepdg_accumulate_vectorised(ctx: _Context, laws, state) -> None:
    """The block loop of :func:`_mepdg_flexible` in numpy, vectorised over locations: the
    reference :func:`_mepdg_accumulate` (compiled, location by location) is tested against."""
    kfac, expo, gran_k, tl, k_sg, sg_ratio, sg_beta, sg_rho = laws
    plastic, delta_gr, top, probe, neg_strain = state
    n_sub = kfac.shape[0]
    unbound = range(len(gran_k))
    j_centre = [_wander_weights(ctx.table.offsets_m, e, 0.0)[0][0] for e in ctx.positions]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for b, resp in ctx.blocks():
            for ie, weights in enumerate(ctx.weights):
                if n_sub:
                    # asphalt: the block's wander sub-blocks combined in closed form (see
                    # _mepdg_flexible's docstring), then one strain-hardening step
                    s_eff = 0.0
                    for j, w in weights:
                        c = resp[j][:, :n_sub].T * kfac[:, None]  # [n_sub, n_loc]
                        s_eff = s_eff + w * np.sign(c) * np.abs(c) ** (1.0 / expo)
                        if j == j_centre[ie]:
                            neg_strain |= np.any(resp[j][:, :n_sub] < 0, axis=1)
                    c = np.sign(s_eff) * np.abs(s_eff) ** expo
                    nz = c != 0
                    absc = np.where(nz, np.abs(c), 1.0)
                    pl = plastic[ie]
                    n_eq = (np.abs(pl) / absc) ** (1.0 / expo)
                    nb = ctx.reps[:, b][:, None, None]
                    plastic[ie] = np.where(nz, c * (n_eq + nb) ** expo, pl)
                for j, w in weights:
                    eps = resp[j]  # [n_loc, n_points]
                    n = (ctx.reps[:, b] * w)[:, None]  # [n_h, 1]
                    for k in range(len(unbound)):
                        beta, rho, _ = tl[k]
                        asym = gran_k[k] * eps[:, n_sub + k]
                        delta_gr[ie, :, k] = _tseng_lytton_step(delta_gr[ie, :, k], asym, n,
                                                                beta, rho)[0]
                    asym_top = k_sg * eps[:, -2] * sg_ratio
                    asym_probe = k_sg * eps[:, -1] * sg_ratio
                    new_top, ok, n_tot = _tseng_lytton_step(top[ie], asym_top, n, sg_beta, sg_rho)
                    if len(weights) == 1:  # one lateral position: as distress.mepdg
                        probe[ie] = np.where(
                            ok, asym_probe * np.exp(-((sg_rho / n_tot) ** sg_beta)), probe[ie])
                    else:
                        probe[ie] = _tseng_lytton_step(probe[ie], asym_probe, n, sg_beta,
                                                       sg_rho)[0]
                    top[ie] = new_top


def _mepdg_accumulate(ctx: _Context, laws, state) -> None:
    """The block loop of :func:`_mepdg_flexible`, compiled (:func:`_mepdg_blocks`)."""
    kfac, expo, gran_k, tl, k_sg, sg_ratio, sg_beta, sg_rho = laws
    t = ctx.table
    n_depths = t.values.shape[3]
    if n_depths != kfac.shape[0] + len(gran_k) + 2:
        raise AssertionError(f"response table depths {n_depths} != sublayers "
                             f"{kfac.shape[0]} + unbound {len(gran_k)} + 2")
    w_ptr = np.cumsum([0] + [len(ws) for ws in ctx.weights]).astype(np.int64)
    w_j = np.array([j for ws in ctx.weights for j, _ in ws], dtype=np.int64)
    w_w = np.array([w for ws in ctx.weights for _, w in ws], dtype=float)
    j_centre = np.array([_wander_weights(t.offsets_m, e, 0.0)[0][0] for e in ctx.positions],
                        dtype=np.int64)
    p = np.ascontiguousarray(ctx.p, dtype=float)
    factor = (np.ones_like(p) if ctx.factor is None
              else np.ascontiguousarray(ctx.factor, dtype=float).reshape(p.shape))
    # writable C arrays throughout (the table's are read-only): one compiled signature
    table = [np.require(a, dtype=float, requirements=["C", "W"])
             for a in (t.values, t._slope, t._slope_e)]
    _mepdg_blocks(*table, np.log(t.loads_n),
                  np.log(t.modulus_factors), float(t.loads_n[0]), p, factor,
                  np.ascontiguousarray(ctx.reps, dtype=float), w_ptr, w_j, w_w, j_centre,
                  np.asarray(ctx.needed, dtype=np.int64), np.asarray(kfac, dtype=float),
                  float(expo), np.asarray(gran_k, dtype=float),
                  np.array([x[0] for x in tl], dtype=float),
                  np.array([x[1] for x in tl], dtype=float), float(k_sg), float(sg_ratio),
                  float(sg_beta), float(sg_rho), *state)


# --- the compiled MEPDG flexible accumulation ----------------------------------------------

@numba.njit(cache=True, inline="always")
def _bracket_1(nodes_log, u):
    """:func:`_bracket` of one value: (i0, i1, w)."""
    n = nodes_log.shape[0]
    if n == 1:
        return 0, 0, 0.0
    i = np.searchsorted(nodes_log, u, side="right") - 1
    if i < 0:
        i = 0
    elif i > n - 2:
        i = n - 2
    w = (u - nodes_log[i]) / (nodes_log[i + 1] - nodes_log[i])
    if w < 0.0:
        w = 0.0
    elif w > 1.0:
        w = 1.0
    return i, i + 1, w


@numba.njit(cache=True, inline="always")
def _log0(delta):
    """ln(delta) of a Tseng-Lytton state (-inf for delta = 0, which is never negative)."""
    return np.log(delta) if delta > 0 else -np.inf


@numba.njit(cache=True, inline="always")
def _tl_log_1(log_delta, log_asym, pos, n, beta, inv_beta, rho):
    """:func:`_tseng_lytton_step` of one value, on the logarithm of delta: (log delta,
    updated, N total).

    ``log_asym`` = ln(asym) when ``pos`` (asym > 0). With L = ln(delta), the equivalent passes
    are N_eq = rho (ln asym - L)^(-1/beta) and the update is L' = ln asym - (rho / N)^beta: no
    logarithm of delta / asym and no exponential per step (delta = 0 is L = -inf, N_eq = 0;
    delta >= asym is ln asym - L <= 0, N_eq = inf, no update), the same arithmetic otherwise,
    so the states agree with the vectorised step to round-off."""
    if not pos:
        return log_delta, False, 1.0
    if log_delta == -np.inf:
        n_eq = 0.0
    else:
        g = log_asym - log_delta
        if not g > 0.0:
            return log_delta, False, 1.0
        n_eq = rho / g ** inv_beta
    n_tot = n_eq + n
    if np.isfinite(n_eq) and n_tot > 0:
        return log_asym - (rho / n_tot) ** beta, True, n_tot
    return log_delta, False, 1.0


@numba.njit(cache=True)
def _mepdg_blocks(values, slope, slope_e, log_loads, log_factors, load0, p, factor, reps,
                  w_ptr, w_j, w_w, j_centre, needed, kfac, expo, gran_k, tl_beta, tl_rho,
                  k_sg, sg_ratio, sg_beta, sg_rho, plastic, delta_gr, top, probe, neg_strain):
    """The block loop of :func:`_mepdg_flexible`, location by location (locations are
    independent; at each, the blocks in row order), as the vectorised form it replaced
    (:func:`_mepdg_accumulate_vectorised`; tests compare the two): the same arithmetic
    operation by operation, but for the asphalt sublayers' strain hardening, which is carried
    in equivalent passes (see the comment there), and the unbound layers' and the subgrade's
    Tseng-Lytton states, which are carried as logarithms within a location
    (:func:`_tl_log_1`: a logarithm per asymptote and offset instead of a logarithm and an
    exponential per horizon and step).

    values, slope, slope_e : the response table and its PCHIP slopes [factors, loads, offsets,
    depths]; p, factor : [blocks, locations]; reps : [horizons, blocks]; w_ptr, w_j, w_w : the
    wander weights of each lateral position (CSR); needed : the offsets any position uses. The
    state arrays plastic [positions, horizons, sublayers, locations], delta_gr [positions,
    horizons, unbound layers, locations], top, probe [positions, horizons, locations] and
    neg_strain [locations] are updated in place.
    """
    n_b, n_loc = p.shape
    n_h = reps.shape[0]
    n_e = w_ptr.shape[0] - 1
    n_sub = kfac.shape[0]
    n_un = gran_k.shape[0]
    n_dep = values.shape[3]
    n_f = log_factors.shape[0]
    n_need = needed.shape[0]
    inv_expo = 1.0 / expo
    resp = np.zeros((values.shape[2], n_dep))
    s_eff = np.zeros(n_sub)
    n_acc = np.zeros((n_e, n_h, n_sub))  # equivalent passes per position, horizon, sublayer
    s_last = np.zeros((n_e, n_sub))       # S of the last block with S != 0
    # the Tseng-Lytton states of this location as logarithms (see _tl_log_1); a single-offset
    # position's probe is set from the top's passes, not stepped, so it stays a value
    l_gr = np.empty((n_e, n_h, n_un))
    l_top = np.empty((n_e, n_h))
    l_probe = np.empty((n_e, n_h))
    log_a = np.empty(n_un)
    inv_beta = 1.0 / tl_beta
    pos_a = np.zeros(n_un, dtype=np.bool_)
    sg_inv_beta = 1.0 / sg_beta
    single = np.empty(n_e, dtype=np.bool_)  # a position of one offset (no wander)
    for ie in range(n_e):
        single[ie] = w_ptr[ie + 1] - w_ptr[ie] == 1
    for loc in range(n_loc):
        n_acc[:] = 0.0
        s_last[:] = 0.0
        for ie in range(n_e):
            for h in range(n_h):
                for u in range(n_un):
                    l_gr[ie, h, u] = _log0(delta_gr[ie, h, u, loc])
                l_top[ie, h] = _log0(top[ie, h, loc])
                l_probe[ie, h] = probe[ie, h, loc] if single[ie] else _log0(probe[ie, h, loc])
        for b in range(n_b):
            load = p[b, loc]
            ip0, ip1, wp = _bracket_1(log_loads, np.log(max(load, 1e-300)))
            hp0, hp1, hp2, hp3 = _hermite_1(wp, log_loads, ip0, ip1)
            scale = load / load0 if load < load0 else 1.0
            ie0, ie1, we = _bracket_1(log_factors, np.log(factor[b, loc]))
            he0, he1, he2, he3 = _hermite_1(we, log_factors, ie0, ie1)
            for q in range(n_need):
                j = needed[q]
                for d in range(n_dep):
                    v0 = (hp0 * values[ie0, ip0, j, d] + hp1 * slope[ie0, ip0, j, d]
                          + hp2 * values[ie0, ip1, j, d] + hp3 * slope[ie0, ip1, j, d])
                    if n_f == 1:
                        resp[j, d] = v0 * scale
                        continue
                    d0 = (1.0 - wp) * slope_e[ie0, ip0, j, d] + wp * slope_e[ie0, ip1, j, d]
                    v1 = (hp0 * values[ie1, ip0, j, d] + hp1 * slope[ie1, ip0, j, d]
                          + hp2 * values[ie1, ip1, j, d] + hp3 * slope[ie1, ip1, j, d])
                    d1 = (1.0 - wp) * slope_e[ie1, ip0, j, d] + wp * slope_e[ie1, ip1, j, d]
                    resp[j, d] = (he0 * v0 + he1 * d0 + he2 * v1 + he3 * d1) * scale
            for ie in range(n_e):
                one = single[ie]
                if n_sub > 0:
                    for s in range(n_sub):
                        s_eff[s] = 0.0
                    for k in range(w_ptr[ie], w_ptr[ie + 1]):
                        j = w_j[k]
                        w = w_w[k]
                        for s in range(n_sub):
                            c = resp[j, s] * kfac[s]
                            s_eff[s] = s_eff[s] + w * np.sign(c) * np.abs(c) ** inv_expo
                        if j == j_centre[ie]:
                            for s in range(n_sub):
                                if resp[j, s] < 0:
                                    neg_strain[loc] = True
                    # strain hardening in equivalent passes: with eps_p = c N^k and
                    # c = sgn(S) |S|^k, the next block's N_eq = (|eps_p| / |c'|)^(1/k) is
                    # N |S| / |S'|, so no power is taken per block and horizon; eps_p is formed
                    # once after the last block (equal to the vectorised form to round-off)
                    for s in range(n_sub):
                        s_new = s_eff[s]
                        if s_new != 0:
                            ratio = np.abs(s_last[ie, s]) / np.abs(s_new)
                            for h in range(n_h):
                                n_acc[ie, h, s] = n_acc[ie, h, s] * ratio + reps[h, b]
                            s_last[ie, s] = s_new
                for k in range(w_ptr[ie], w_ptr[ie + 1]):
                    j = w_j[k]
                    w = w_w[k]
                    # the asymptotes' logarithms: once per offset, for every horizon
                    for u in range(n_un):
                        asym = gran_k[u] * resp[j, n_sub + u]
                        pos_a[u] = asym > 0
                        log_a[u] = np.log(asym) if pos_a[u] else 0.0
                    asym_top = k_sg * resp[j, n_dep - 2] * sg_ratio
                    asym_probe = k_sg * resp[j, n_dep - 1] * sg_ratio
                    pos_top = asym_top > 0
                    log_top = np.log(asym_top) if pos_top else 0.0
                    pos_probe = asym_probe > 0
                    log_probe = np.log(asym_probe) if pos_probe and not one else 0.0
                    for h in range(n_h):
                        n = reps[h, b] * w
                        for u in range(n_un):
                            l_gr[ie, h, u] = _tl_log_1(l_gr[ie, h, u], log_a[u], pos_a[u], n,
                                                       tl_beta[u], inv_beta[u], tl_rho[u])[0]
                        new_top, ok, n_tot = _tl_log_1(l_top[ie, h], log_top, pos_top, n,
                                                       sg_beta, sg_inv_beta, sg_rho)
                        if one:
                            if ok:
                                l_probe[ie, h] = asym_probe * np.exp(
                                    -((sg_rho / n_tot) ** sg_beta))
                        else:
                            l_probe[ie, h] = _tl_log_1(l_probe[ie, h], log_probe, pos_probe,
                                                       n, sg_beta, sg_inv_beta, sg_rho)[0]
                        l_top[ie, h] = new_top
        for ie in range(n_e):
            for h in range(n_h):
                for u in range(n_un):
                    delta_gr[ie, h, u, loc] = np.exp(l_gr[ie, h, u])
                top[ie, h, loc] = np.exp(l_top[ie, h])
                probe[ie, h, loc] = l_probe[ie, h] if single[ie] else np.exp(l_probe[ie, h])
            for s in range(n_sub):
                c = np.sign(s_last[ie, s]) * np.abs(s_last[ie, s]) ** expo
                for h in range(n_h):
                    plastic[ie, h, s, loc] = c * n_acc[ie, h, s] ** expo


def warm() -> None:
    """Compile :func:`_mepdg_blocks` (or load it from numba's cache) on a tiny case, so that a
    timed run or a fresh worker does not pay for it (benchmarks call this first)."""
    one = np.ones((1, 1, 1, 3))
    z1 = np.zeros(1)
    _mepdg_blocks(one, one, one, z1, z1, 1.0, np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)),
                  np.array([0, 1], dtype=np.int64), np.zeros(1, dtype=np.int64), np.ones(1),
                  np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), np.ones(1), 0.5,
                  np.zeros(0), np.zeros(0), np.zeros(0), 1.0, 1.0, 1.0, 1.0,
                  np.zeros((1, 1, 1, 1)), np.zeros((1, 1, 0, 1)), np.zeros((1, 1, 1)),
                  np.zeros((1, 1, 1)), np.zeros(1, dtype=np.bool_))


def _tseng_lytton_step(delta, asym, n, beta, rho):
    """One strain-hardening step of delta = asym exp(-(rho / N)^beta), vectorised.

    delta [n_h, n_loc], asym [n_loc], n [n_h, 1]; as distress._unbound_equivalent_passes and
    the update in distress._mepdg_flexible_at. Returns (delta, updated mask, N total)."""
    pos = asym > 0
    safe = np.where(pos, asym, 1.0)
    x = delta / safe
    n_eq = np.where(delta <= 0, 0.0,
                    np.where(x >= 1.0, np.inf, rho / (-np.log(np.where(x > 0, x, 0.5)))
                             ** (1.0 / beta)))
    n_tot = n_eq + n
    ok = pos & np.isfinite(n_eq) & (n_tot > 0)
    new = np.where(ok, asym * np.exp(-((rho / np.where(ok, n_tot, 1.0)) ** beta)), delta)
    return new, ok, np.where(ok, n_tot, 1.0)


def _jpcp(ctx: _Context, coef) -> LocationDamage:
    slab = ctx.structure.layers[0]
    n_e, n_h, n_loc = len(ctx.positions), ctx.reps.shape[0], ctx.p.shape[1]
    damage = np.zeros((n_e, n_h, n_loc))
    with np.errstate(divide="ignore", over="ignore"):
        for b, resp in ctx.blocks():
            for ie, weights in enumerate(ctx.weights):
                for j, w in weights:
                    tension = resp[j][:, 0]
                    pos = tension > 0
                    log_n = coef.c1 * (slab.modulus_of_rupture_pa / np.where(pos, tension, 1.0)
                                       ) ** coef.c2 + coef.c0
                    inv_nf = np.where(pos, 10.0 ** (-log_n), 0.0)
                    damage[ie] = damage[ie] + (ctx.reps[:, b] * w)[:, None] * inv_nf
    idx, (fd,) = _pick(damage)
    with np.errstate(divide="ignore"):
        cracking = np.where(fd == 0, 0.0, 100.0 / (1.0 + coef.c4 * fd**coef.c5))
    note = "; ".join([
        "layered elastic interior loading of an infinite slab (Pavement ME: edge loading with "
        "curling), so the slab stress is low and the damage a lower bound; never valid against "
        "the JPCP calibration (LTPP sections, edge stresses, mixed traffic)",
        ctx.wander_note(),
    ])
    invalid = np.zeros((n_h, n_loc), dtype=bool)
    return LocationDamage(
        model="mepdg",
        headline="fatigue_damage",
        distresses={
            "fatigue_damage": DistressArray("fatigue_damage", fd, "-", invalid, note),
            "cracking": DistressArray("cracking", cracking, "%", invalid, note),
        },
        lateral_position_m=np.asarray(ctx.positions)[idx],
        wander_sd_m=ctx.sd,
        coefficients=coef,
    )


def _eq5_rate(stress_kpa: np.ndarray, model: pavement.PavementModel) -> np.ndarray:
    """What one pass at ``stress_kpa`` [kPa] (>= 0) adds to delta_p^(1/n_exp) under eq 5's
    strain hardening: (k (exp(B sigma) - 1))^(1/n_exp) [mm^(1/n_exp)].

    Eq 5 separates into g(sigma) N^n_exp, so the equivalent-passes rule (for each block, the
    passes at its stress that give the current delta_p, then eq 5 at those plus the block's)
    telescopes: delta_p^(1/n_exp) grows by N_i g(sigma_i)^(1/n_exp) per block, and after all
    blocks delta_p = [sum_i N_i g(sigma_i)^(1/n_exp)]^n_exp
    (:func:`models.pavement.accumulate_deformation_mm`, which steps through the blocks, gives
    the same to round-off). A zero stress adds nothing, as the rule's infinite equivalent
    passes do.
    """
    # g(sigma) is eq 5 at one pass
    g = pavement.permanent_deformation_mm(1.0, stress_kpa, model)
    return np.asarray(g, dtype=float) ** (1.0 / model.n_exponent)


def _range_ok(model: pavement.PavementModel, stress_kpa, used, delta):
    """Stress of every used block in range [n_loc] and deformation in range [n_h, n_loc]."""
    s_lo, s_hi = model.stress_range_kpa
    d_lo, d_hi = model.deformation_range_mm
    s_ok = np.all(((stress_kpa >= s_lo) & (stress_kpa <= s_hi)) | ~used[:, None], axis=0)
    return s_ok[None, :] & (delta >= d_lo) & (delta <= d_hi)


def _paper_layered(ctx: _Context, coef) -> LocationDamage:
    st = ctx.structure
    has_gran = any(lay.material == "granular" for lay in st.layers)
    targets = ([("granular", coef.granular)] if has_gran else []) + [("subgrade", coef.subgrade)]
    n_e, n_h, n_loc = len(ctx.positions), ctx.reps.shape[0], ctx.p.shape[1]
    n_b = ctx.p.shape[0]
    # eq 5 by strain hardening, block by block in its closed form (:func:`_eq5_rate`): the sum
    # of each block's passes times its rate, per target layer, lateral position and horizon
    root = np.zeros((len(targets), n_e, n_h, n_loc))
    centre_stress = np.zeros((len(targets), n_e, n_b, n_loc))
    j_centre = [_wander_weights(ctx.table.offsets_m, e, 0.0)[0][0] for e in ctx.positions]
    for b0, b1, resp in ctx.block_chunks():
        # (offset, layer): the chunk's blocks' rates there [b1 - b0, n_loc], shared by the
        # positions (elementwise: as block by block)
        rate = {}
        for ie, weights in enumerate(ctx.weights):
            for t in range(len(targets)):
                centre_stress[t, ie, b0:b1] = resp[j_centre[ie]][:, :, t] / 1000.0
            for j, _ in weights:
                for t, (_, model) in enumerate(targets):
                    if (j, t) not in rate:
                        rate[j, t] = _eq5_rate(np.maximum(resp[j][:, :, t] / 1000.0, 0.0),
                                               model)
        for b in range(b0, b1):  # the sums in block order, as block by block
            for ie, weights in enumerate(ctx.weights):
                for j, w in weights:
                    n = (ctx.reps[:, b] * w)[:, None]
                    for t in range(len(targets)):
                        root[t, ie] += n * rate[j, t][b - b0][None, :]
    delta = np.stack([root[t] ** model.n_exponent for t, (_, model) in enumerate(targets)])
    used = np.any(ctx.reps > 0, axis=0)
    out, lateral = {}, None
    for t, (label, model) in enumerate(targets):
        idx, (d,) = _pick(delta[t])
        # stresses checked at the reported position with the wheel on its nominal path
        s = np.where(idx[:, None, :] == 0, centre_stress[t, 0][None], centre_stress[t, -1][None])
        ok = np.stack([_range_ok(model, s[h], used, d[h:h + 1])[0] for h in range(n_h)])
        note = "; ".join([
            f"eq 5 calibrated for {model.stress_range_kpa[0]:g}-{model.stress_range_kpa[1]:g} "
            f"kPa on the {label} and {model.deformation_range_mm[0]:g}-"
            f"{model.deformation_range_mm[1]:g} mm (after Theyse); the stress of every block "
            "with passes is checked at the reported position with the wheel on its path",
            ctx.wander_note(), ctx.speed_note(),
        ])
        out[f"delta_{label}"] = DistressArray(f"delta_{label}", d, "mm", ok, note)
        if lateral is None:
            lateral = np.asarray(ctx.positions)[idx]
    headline = "delta_granular" if has_gran else "delta_subgrade"
    return LocationDamage("paper-layered", headline, out, lateral, ctx.sd, coef)


def _paper(p, reps, coef, sd) -> LocationDamage:
    model = coef or pavement.PavementModel.from_paper()
    stress = np.asarray(pavement.axle_stress_kpa(2.0 * p / 1000.0, model))  # [n_b, n_loc]
    # eq 5 by strain hardening over the blocks, in its closed form (:func:`_eq5_rate`); the
    # passes' sum over blocks as einsum: the same sums on any core count
    delta = np.einsum("hb,bl->hl", reps, _eq5_rate(stress, model)) ** model.n_exponent
    used = np.any(reps > 0, axis=0)
    ok = _range_ok(model, stress, used, delta)
    note = (f"eq 5 calibrated for {model.stress_range_kpa[0]:g}-{model.stress_range_kpa[1]:g} "
            f"kPa and {model.deformation_range_mm[0]:g}-{model.deformation_range_mm[1]:g} mm; "
            "eq 6 is a concrete-slab stress regression fed 2 x wheel load as axle load (eq 7); no "
            "lateral dimension: wander and speed do not enter")
    return LocationDamage(
        "paper", "permanent_deformation",
        {"permanent_deformation": DistressArray("permanent_deformation", delta, "mm", ok, note)},
        np.zeros(delta.shape), sd, model,
    )


def _esal(p, reps, coef, sd) -> LocationDamage:
    coef = coef or distress.EsalCoefficients()
    per_block = (2.0 * p / 1000.0 / coef.standard_axle_kn) ** coef.exponent  # [n_b, n_loc]
    esal = np.einsum("hb,bl->hl", reps, per_block)  # not BLAS: the same sums on any core count
    n_h, n_loc = esal.shape
    note = (f"AASHO fourth-power load equivalence ({coef.standard_axle_kn:g} kN axle, exponent "
            f"{coef.exponent:g}) of 2 x the total wheel load per location (dynamic load "
            "included, no mean dynamic factor); structure, wander and speed do not enter")
    return LocationDamage(
        "esal", "esal",
        {"esal": DistressArray("esal", esal, "-", np.ones((n_h, n_loc), bool), note)},
        np.zeros((n_h, n_loc)), sd, coef,
    )
