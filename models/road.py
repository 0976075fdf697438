"""Road profiles: ISO 8608 roughness classes, random profiles and the International Roughness Index.

Units: chainage and elevation in metres; spatial frequency ``n`` in cycles/m (the unit of
ISO 8608, the name says so); displacement PSD G_d in m^3 (m^2 per cycle/m).

References
----------
.. [1] ISO 8608:2016, Mechanical vibration - Road surface profiles - Reporting of measured data.
.. [2] ASTM E1926-08(2021), Standard Practice for Computing International Roughness Index of
   Roads from Longitudinal Profile Measurements.
.. [3] M. W. Sayers, "On the calculation of International Roughness Index from longitudinal road
   profile", Transportation Research Record 1501, 1995.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

N0 = 0.1
"""Reference spatial frequency n0 of ISO 8608 [cycles/m]."""

WAVINESS = 2.0
"""Exponent w of the ISO 8608 PSD G_d(n) = G_d(n0) (n / n0)^-w."""

ISO8608_GD0 = {
    "A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6,
    "E": 4096e-6, "F": 16384e-6, "G": 65536e-6, "H": 262144e-6,
}
"""Geometric-mean G_d(n0) of each ISO 8608 class [m^3] (ISO 8608:2016, Table C.1)."""

N_MIN_ISO = 0.011
N_MAX_ISO = 2.83
"""The spatial-frequency range of ISO 8608's classification [cycles/m]."""


def _check_class(road_class: str) -> str:
    key = str(road_class).strip().upper()
    if key not in ISO8608_GD0:
        raise ValueError(f"road_class must be one of {', '.join(ISO8608_GD0)}; got {road_class!r}")
    return key


def class_bounds(road_class: str) -> tuple[float, float]:
    """Lower and upper G_d(n0) of an ISO 8608 class [m^3].

    The bounds are the geometric midpoints between neighbouring classes' means, i.e. half and
    twice the geometric mean (class B: 32e-6 to 128e-6 m^3). Class A starts at 0 and H has no
    upper bound in the standard; here A's lower bound is returned as 0 and H's upper as inf.
    """
    key = _check_class(road_class)
    g = ISO8608_GD0[key]
    lower = 0.0 if key == "A" else g / 2.0
    upper = math.inf if key == "H" else g * 2.0
    return lower, upper


def classify(gd0: float) -> str:
    """ISO 8608 class of a measured G_d(n0) [m^3] (by the class bounds, not the means)."""
    if not (gd0 >= 0):
        raise ValueError(f"gd0 must be >= 0 m^3, got {gd0!r}")
    for key in ISO8608_GD0:
        lo, hi = class_bounds(key)
        if lo <= gd0 < hi:
            return key
    return "H"


def psd(n_cycles_per_m, road_class: str = "B", gd0: float | None = None):
    """ISO 8608 one-sided displacement PSD G_d(n) = G_d(n0) (n / n0)^-2 [m^3].

    Parameters
    ----------
    n_cycles_per_m : array_like
        Spatial frequency [cycles/m], > 0.
    road_class : str
        ISO 8608 class A-H (geometric-mean G_d(n0)); ignored when ``gd0`` is given.
    gd0 : float, optional
        G_d(n0) [m^3] to use instead of the class mean.
    """
    g = ISO8608_GD0[_check_class(road_class)] if gd0 is None else float(gd0)
    n = np.asarray(n_cycles_per_m, dtype=float)
    if np.any(n <= 0):
        raise ValueError("n_cycles_per_m must be > 0 cycles/m")
    return g * (n / N0) ** (-WAVINESS)


@dataclass(frozen=True)
class RoadProfile:
    """A road elevation profile along one wheel track.

    Attributes
    ----------
    chainage : ndarray
        Distance along the road [m], uniformly spaced.
    elevation : ndarray
        Elevation [m].
    road_class : str or None
        ISO 8608 class it was generated for (None for a measured profile).
    seed : int or None
    n_min, n_max : float
        Spatial-frequency band of the generated content [cycles/m].
    """

    chainage: np.ndarray = field(repr=False)
    elevation: np.ndarray = field(repr=False)
    road_class: str | None = None
    seed: int | None = None
    n_min: float = float("nan")
    n_max: float = float("nan")

    @property
    def dx(self) -> float:
        """Sample spacing [m]."""
        return float(self.chainage[1] - self.chainage[0])

    @property
    def length(self) -> float:
        """Length [m]."""
        return float(self.chainage[-1] - self.chainage[0])

    def at(self, x_m) -> np.ndarray:
        """Elevation at chainage(s) ``x_m`` [m], linear between samples."""
        return np.interp(x_m, self.chainage, self.elevation)

    def iri(self, segment_length_m: float | None = None):
        """International Roughness Index [m/km] (see :func:`iri`)."""
        return iri(self.elevation, self.dx, segment_length_m=segment_length_m)

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame({"chainage_m": self.chainage, "elevation_m": self.elevation})

    @classmethod
    def from_arrays(cls, chainage, elevation) -> RoadProfile:
        """A measured profile; resampled to uniform spacing if it is not uniform."""
        x = np.asarray(chainage, dtype=float)
        z = np.asarray(elevation, dtype=float)
        if x.ndim != 1 or x.shape != z.shape or x.size < 2:
            raise ValueError("chainage and elevation must be 1-D arrays of the same length >= 2")
        if not np.all(np.isfinite(x)) or not np.all(np.isfinite(z)):
            bad = int(np.argmax(~(np.isfinite(x) & np.isfinite(z))))
            raise ValueError(f"profile sample {bad} is not finite")
        d = np.diff(x)
        if np.any(d <= 0):
            bad = int(np.argmax(d <= 0)) + 1
            raise ValueError(f"chainage must increase; sample {bad} is {x[bad]!r} after {x[bad-1]!r}")
        if not np.allclose(d, d[0], rtol=1e-6, atol=1e-9):
            xs = np.arange(x[0], x[-1] + 0.5 * np.median(d), np.median(d))
            z = np.interp(xs, x, z)
            x = xs
        return cls(chainage=x, elevation=z)


def _spectrum_amplitudes(m: int, dx_m: float, road_class: str, gd0, n_min, n_max):
    dn = 1.0 / (m * dx_m)
    k = np.arange(m // 2 + 1)
    n = k * dn
    amp = np.zeros(k.size)
    band = (n >= n_min) & (n <= n_max) & (k > 0) & (k < m / 2)
    amp[band] = np.sqrt(2.0 * psd(n[band], road_class, gd0) * dn)
    return amp


def _synthesise(amp: np.ndarray, phase: np.ndarray, m: int) -> np.ndarray:
    # z_j = sum_k A_k cos(2 pi k j / m + phi_k), evaluated by one inverse real FFT
    spec = 0.5 * m * amp * np.exp(1j * phase)
    return np.fft.irfft(spec, m)


def _check_band(length_m, dx_m, n_min, n_max):
    for name, v in (("length_m", length_m), ("dx_m", dx_m)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0 m, got {v!r}")
    if dx_m > length_m:
        raise ValueError(f"dx_m ({dx_m!r}) must not exceed length_m ({length_m!r})")
    nyq = 0.5 / dx_m
    n_max = min(nyq, N_MAX_ISO) if n_max is None else n_max
    if not (n_min > 0 and n_max > n_min):
        raise ValueError(f"need 0 < n_min < n_max cycles/m, got n_min={n_min!r}, n_max={n_max!r}")
    if n_max > nyq:
        raise ValueError(f"n_max={n_max!r} cycles/m exceeds the Nyquist frequency 1/(2 dx_m) = {nyq:g}")
    return n_min, n_max


def profile(length_m: float, dx_m: float, road_class: str = "B", seed: int | None = 0,
            n_min: float = N_MIN_ISO, n_max: float | None = None,
            gd0: float | None = None) -> RoadProfile:
    """A random road profile of an ISO 8608 class by harmonic superposition.

    Parameters
    ----------
    length_m : float
        Profile length [m].
    dx_m : float
        Sample spacing [m].
    road_class : str
        ISO 8608 class "A" to "H" (geometric-mean G_d(n0)).
    seed : int or None
        Seed of the random phases: the same seed gives the same profile.
    n_min, n_max : float
        Band of the harmonics [cycles/m]; default ISO 8608's 0.011 to min(2.83, 1 / (2 dx_m)).
    gd0 : float, optional
        G_d(n0) [m^3] instead of the class mean.

    Returns
    -------
    RoadProfile

    Notes
    -----
    ``z(x) = sum_i A_i cos(2 pi n_i x + phi_i)`` with ``n_i = i / (M dx)``,
    ``A_i = sqrt(2 G_d(n_i) dn)`` and phases uniform on [0, 2 pi) (ISO 8608 Annex D). The sum is
    evaluated at all M samples by one inverse FFT, so it costs O(M log M); the profile is
    periodic over M dx, with M the number of samples.
    """
    n_min, n_max = _check_band(length_m, dx_m, n_min, n_max)
    key = _check_class(road_class)
    m = int(round(length_m / dx_m)) + 1
    m += m % 2  # even length: exact real FFT pairs
    amp = _spectrum_amplitudes(m, dx_m, key, gd0, n_min, n_max)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * np.pi, amp.size)
    z = _synthesise(amp, phase, m)
    x = np.arange(m) * dx_m
    return RoadProfile(chainage=x, elevation=z, road_class=key, seed=seed, n_min=n_min,
                       n_max=n_max)


def exponential_coherence(n_cycles_per_m, track_m: float, decay: float = 1.0):
    """Left/right coherence gamma(n) = exp(-decay n track) [-].

    A one-parameter model (not from a standard): long waves are common to both tracks, short ones
    independent. ``decay`` = 1 gives gamma = 0.77 at 0.1 cycles/m and 0.07 at 1 cycle/m for a
    2.65 m track, the range reported for asphalt roads (e.g. Bogsjo 2007).
    """
    return np.exp(-decay * np.asarray(n_cycles_per_m, dtype=float) * track_m)


def two_tracks(length_m: float, dx_m: float, road_class: str = "B", seed: int | None = 0,
               track_m: float = 2.65, coherence: str | None = "exponential",
               decay: float = 1.0, n_min: float = N_MIN_ISO, n_max: float | None = None,
               gd0: float | None = None) -> tuple[RoadProfile, RoadProfile]:
    """Left and right wheel-track profiles of one road.

    The left track equals ``profile(..., seed=seed)``. The right track shares each harmonic with
    weight gamma(n) and adds an independent one with weight sqrt(1 - gamma^2), so both tracks
    have the ISO PSD in expectation and the coherence gamma(n). ``coherence=None`` gives two
    independent tracks; ``"identical"`` the same profile twice.
    """
    left = profile(length_m, dx_m, road_class, seed, n_min, n_max, gd0)
    if coherence == "identical":
        return left, left
    m = left.chainage.size
    amp = _spectrum_amplitudes(m, dx_m, left.road_class, gd0, left.n_min, left.n_max)
    rng = np.random.default_rng(seed)
    phase_l = rng.uniform(0.0, 2.0 * np.pi, amp.size)
    phase_i = rng.uniform(0.0, 2.0 * np.pi, amp.size)
    n = np.arange(amp.size) / (m * dx_m)
    if coherence is None:
        gamma = np.zeros_like(n)
    elif coherence == "exponential":
        gamma = exponential_coherence(n, track_m, decay)
    else:
        raise ValueError(f"coherence must be 'exponential', 'identical' or None; got {coherence!r}")
    spec = 0.5 * m * amp * (gamma * np.exp(1j * phase_l)
                            + np.sqrt(1.0 - gamma**2) * np.exp(1j * phase_i))
    right = RoadProfile(chainage=left.chainage, elevation=np.fft.irfft(spec, m),
                        road_class=left.road_class, seed=seed, n_min=left.n_min, n_max=left.n_max)
    return left, right


# --- International Roughness Index (ASTM E1926) ---------------------------------------------

IRI_SPEED_M_S = 80.0 / 3.6
"""Simulated speed of the IRI reference quarter car [m/s] (80 km/h)."""

GOLDEN_CAR = {"k1": 653.0, "k2": 63.3, "c": 6.0, "mu": 0.15}
"""Reference quarter car of ASTM E1926 per unit sprung mass: tyre k1 and spring k2 [1/s^2],
damper c [1/s], unsprung/sprung mass ratio mu [-]."""


def _golden_car_matrices():
    k1, k2, c, mu = (GOLDEN_CAR[k] for k in ("k1", "k2", "c", "mu"))
    # state (zs, zs', zu, zu'), input road elevation y
    a = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-k2, -c, k2, c],
                  [0.0, 0.0, 0.0, 1.0],
                  [k2 / mu, c / mu, -(k1 + k2) / mu, -c / mu]])
    b = np.array([0.0, 0.0, 0.0, k1 / mu])
    return a, b


def golden_car_response(frequency_hz):
    """Steady-state (zs' - zu') per unit road elevation of the IRI reference car [1/s], complex."""
    a, b = _golden_car_matrices()
    out = []
    for f in np.atleast_1d(np.asarray(frequency_hz, dtype=float)):
        s = 2j * np.pi * f
        x = np.linalg.solve(s * np.eye(4) - a, b)
        out.append(x[1] - x[3])
    return np.array(out)


def _foh_discretise(dt: float):
    """Exact first-order-hold discretisation: x[k+1] = Ad x[k] + B0 y[k] + B1 y[k+1]."""
    a, b = _golden_car_matrices()
    m = np.zeros((6, 6))
    m[:4, :4] = a * dt
    m[:4, 4] = b * dt
    m[4, 5] = 1.0
    e = expm(m)
    ad = e[:4, :4]
    g0 = e[:4, 4]  # response to a constant input over the step
    g1 = e[:4, 5]  # response to a unit ramp over the step (Franklin & Powell's FOH)
    return ad, g0 - g1, g1


def iri(elevation, dx_m: float, segment_length_m: float | None = None,
        speed_m_s: float = IRI_SPEED_M_S, smooth: bool = True):
    """International Roughness Index of a longitudinal profile [m/km] (ASTM E1926).

    Parameters
    ----------
    elevation : array_like
        Profile elevation [m] at spacing ``dx_m``.
    dx_m : float
        Sample spacing [m].
    segment_length_m : float, optional
        If given, the IRI of each consecutive segment of this length (the last one may be
        shorter) is returned as an array; the reference car runs continuously over the whole
        profile, as a profiler does.
    speed_m_s : float
        Reference speed [m/s]; the standard's 80 km/h.
    smooth : bool
        Apply the standard's 250 mm moving average when ``dx_m`` < 0.25 m.

    Returns
    -------
    float or ndarray
        IRI [m/km] (numerically equal to mm/m).

    Notes
    -----
    The reference quarter car (:data:`GOLDEN_CAR`) is integrated exactly for a profile that is
    linear between samples (first-order-hold state-transition matrix, as in Sayers 1995). It
    starts with both masses on the mean elevation of the first 11 m and their velocities at the
    mean slope there (ASTM E1926 section 8). IRI is the mean rectified suspension slope
    ``|zs' - zu'| / v`` times 1000.
    """
    y = np.asarray(elevation, dtype=float)
    if y.ndim != 1 or y.size < 3:
        raise ValueError("elevation must be a 1-D array with at least 3 samples")
    if not np.all(np.isfinite(y)):
        raise ValueError(f"elevation must be finite; sample {int(np.argmax(~np.isfinite(y)))} is not")
    if not (np.isfinite(dx_m) and dx_m > 0):
        raise ValueError(f"dx_m must be > 0 m, got {dx_m!r}")
    if smooth and dx_m < 0.25:
        w = max(1, int(round(0.25 / dx_m)))
        if w > 1 and y.size > w:
            # centred moving average; edges padded with the end values so chainage is kept
            padded = np.pad(y, (w // 2, w - 1 - w // 2), mode="edge")
            y = np.convolve(padded, np.ones(w) / w, mode="valid")
    dt = dx_m / speed_m_s
    ad, b0, b1 = _foh_discretise(dt)
    n11 = max(2, min(y.size - 1, int(round(11.0 / dx_m)) + 1))
    slope0 = (y[n11 - 1] - y[0]) / ((n11 - 1) * dx_m)
    x = np.array([y[0], slope0 * speed_m_s, y[0], slope0 * speed_m_s])
    rs = _run_golden_car(ad, b0, b1, y, x)  # rectified slope at each sample [m/m]
    rs = rs / speed_m_s
    if segment_length_m is None:
        return float(1000.0 * rs[1:].mean())
    if not (segment_length_m > 0):
        raise ValueError(f"segment_length_m must be > 0 m, got {segment_length_m!r}")
    per = max(1, int(round(segment_length_m / dx_m)))
    vals = []
    for start in range(1, rs.size, per):
        vals.append(1000.0 * rs[start:start + per].mean())
    return np.array(vals)


def _run_golden_car(ad, b0, b1, y, x0):
    return _golden_loop(np.ascontiguousarray(ad), np.ascontiguousarray(b0),
                        np.ascontiguousarray(b1), np.ascontiguousarray(y), x0)


def _golden_loop_py(ad, b0, b1, y, x0):
    n = y.size
    rs = np.empty(n)
    x = x0.copy()
    rs[0] = abs(x[1] - x[3])
    for i in range(n - 1):
        x = ad @ x + b0 * y[i] + b1 * y[i + 1]
        rs[i + 1] = abs(x[1] - x[3])
    return rs


try:  # compiled when numba is present (it is a dependency); the Python loop is the reference
    import numba

    _golden_loop = numba.njit(cache=True)(_golden_loop_py)
except ImportError:  # pragma: no cover
    _golden_loop = _golden_loop_py
