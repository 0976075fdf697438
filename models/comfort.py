"""Whole-body vibration comfort measures (paper section 2.1-2.2, eqs 1-4, Table 1).

Frequency weightings Wk, Wd (ISO 2631-1:1997 Annex A, ISO 8041-1:2017) and Wb (ISO 2631-4,
rail vehicles) as analogue transfer functions; weighting of sampled signals; one-third-octave band
rms; the band method for a_w (paper eq 3); VDV (eq 1), eVDV (eq 2), crest factor and MTVV with
the rule that picks VDV or eVDV; L_aw (eq 4) with the floor-to-seat factor 1.4; and the comfort
reactions of Table 1 (ISO 2631-1 Annex C).

All accelerations are in [m/s^2], frequencies in [Hz], times in [s]. Functions are pure: arrays
in, arrays out; signals are sampled along the last axis.

Weighting of a sampled signal
-----------------------------
``method="fft"`` (default) multiplies the DFT of the record by the exact complex analogue
response W(j 2 pi f_k) at every bin. It is exact for a record that is periodic over its length
(the usual view of a stationary simulation record) and, by Parseval, its rms equals the exact
weighted rms sqrt(sum |W(f_k)|^2 |X_k|^2); a non-periodic record sees circular wrap-around near
its ends. ``method="iir"`` is the bilinear transform of the same analogue filter (causal, starts
from rest). Its gain error is frequency warping, f_analogue = (fs / pi) tan(pi f / fs); with the
100 Hz band limit warped as well, the maximum relative gain error over 0.1-80 Hz is 3.4 % at
fs = 1 kHz (Wk, Wd, Wb alike) and falls as 1/fs^2 (0.84 % at 2 kHz, 0.21 % at 4 kHz); over
0.1-20 Hz, which holds the paper's 0.45-14 Hz band, it is under 0.14 % at 1 kHz.
``iir_gain_error`` computes it for any fs and band.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy import signal as _sps

__all__ = [
    "FLOOR_TO_SEAT",
    "WEIGHTINGS",
    "ComfortSummary",
    "WeightingParameters",
    "a_w_bands",
    "a_w_time",
    "band_rms",
    "comfort_reactions",
    "comfort_summary",
    "crest_factor",
    "dose_measure",
    "evdv",
    "iir_gain_error",
    "l_aw",
    "mtvv",
    "seat_from_floor",
    "third_octave_bands",
    "vdv",
    "weighted_signal",
    "weighting_analog_ba",
    "weighting_gain",
    "weighting_response",
]

FLOOR_TO_SEAT = 1.4
"""Floor-to-seat vibration ratio of paper section 2.2 (floor = 1.4 x seat) [-]."""

EIGHT_HOURS_S = 28800.0
"""Daily exposure time of paper eq 2 (8 h) [s]."""

CREST_FACTOR_LIMIT = 9.0
"""Crest factor above which the basic rms method is insufficient (ISO 2631-1:1997, 6.2.1)."""

MTVV_RATIO_LIMIT = 1.5
"""MTVV / a_w above which additional methods are used (ISO 2631-1:1997, 6.3.3)."""

VDV_RATIO_LIMIT = 1.75
"""VDV / (a_w T^(1/4)) above which additional methods are used (ISO 2631-1:1997, 6.3.3)."""

_BAND_EDGE = 10.0 ** (1.0 / 20.0)  # ratio of a 1/3-octave band edge to its centre (base 10)
_NOMINAL_TOLERANCE = 1.03  # nominal 1/3-octave values differ from exact ones by < 3 %


@dataclass(frozen=True)
class WeightingParameters:
    """Analogue frequency-weighting parameters (ISO 2631-1:1997 Annex A, Table A.1 layout).

    W(s) = H_h H_l H_t H_s with

    - H_h = s^2 / (s^2 + sqrt(2) w1 s + w1^2)  (2nd-order Butterworth high-pass),
    - H_l = w2^2 / (s^2 + sqrt(2) w2 s + w2^2)  (2nd-order Butterworth low-pass),
    - H_t = K (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)  (acceleration-velocity transition),
    - H_s = (1 + s/(Q5 w5) + (s/w5)^2) / (1 + s/(Q6 w6) + (s/w6)^2) (w5/w6)^2  (upward step),

    w_i = 2 pi f_i. H_s tends to (w5/w6)^2 at low frequency and to 1 at high frequency; with this
    normalisation Wk (K = 1) and Wb (K = 1.024 = 0.4 (4/2.5)^2) reproduce the ISO 8041-1 design
    goals. ``f5 = None`` means no step (Wd).

    Parameters
    ----------
    name : str
        Weighting name.
    f1, f2, f3, f4 : float
        High-pass, low-pass and transition corner frequencies [Hz].
    q4 : float
        Transition quality factor [-].
    f5, f6 : float or None
        Upward-step corner frequencies [Hz].
    q5, q6 : float or None
        Upward-step quality factors [-].
    k : float
        Gain factor [-].
    """

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float | None = None
    f6: float | None = None
    q6: float | None = None
    k: float = 1.0

    def __post_init__(self) -> None:
        for field in ("f1", "f2", "f3", "f4", "q4", "k"):
            value = getattr(self, field)
            if not value > 0:
                raise ValueError(
                    f"WeightingParameters {self.name!r}: {field} must be > 0, got {value!r}"
                )
        step = (self.f5, self.q5, self.f6, self.q6)
        if any(v is None for v in step) and not all(v is None for v in step):
            raise ValueError(
                f"WeightingParameters {self.name!r}: f5, q5, f6, q6 must all be given or all "
                f"be None, got {step!r}"
            )
        if step[0] is not None and not all(v > 0 for v in step):
            raise ValueError(
                f"WeightingParameters {self.name!r}: f5, q5, f6, q6 must be > 0, got {step!r}"
            )


WEIGHTINGS = MappingProxyType(
    {
        # ISO 2631-1:1997 Table A.1 / ISO 8041-1:2017: vertical, seated/standing/lying.
        "Wk": WeightingParameters("Wk", 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0),
        # ISO 2631-1:1997 Table A.1: horizontal.
        "Wd": WeightingParameters("Wd", 0.4, 100.0, 2.0, 2.0, 0.63),
        # ISO 2631-4 (after BS 6841 Wb): vertical, rail vehicles; K = 0.4 x (4/2.5)^2.
        "Wb": WeightingParameters("Wb", 0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.90, 4.0, 0.95, 1.024),
    }
)
"""Standard weightings by name (read-only)."""


def _weighting(weighting: str | WeightingParameters) -> WeightingParameters:
    if isinstance(weighting, WeightingParameters):
        return weighting
    if isinstance(weighting, str) and weighting in WEIGHTINGS:
        return WEIGHTINGS[weighting]
    raise ValueError(
        f"weighting must be one of {sorted(WEIGHTINGS)} or a WeightingParameters, got {weighting!r}"
    )


def _positive_scalar(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _signal(name: str, x: np.ndarray, min_samples: int = 2) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < min_samples:
        raise ValueError(
            f"{name} must have at least {min_samples} samples along its last axis, "
            f"got shape {x.shape}"
        )
    return x


def weighting_analog_ba(
    weighting: str | WeightingParameters = "Wk",
) -> tuple[np.ndarray, np.ndarray]:
    """Analogue transfer function W(s) as polynomial coefficients.

    Parameters
    ----------
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting.

    Returns
    -------
    b, a : numpy.ndarray
        Numerator and denominator coefficients in descending powers of s [s in rad/s], for use
        with ``scipy.signal.freqs`` or ``scipy.signal.bilinear``.

    Notes
    -----
    W(s) = H_h H_l H_t H_s, ISO 2631-1:1997 Annex A; see ``WeightingParameters``.
    """
    p = _weighting(weighting)
    w1, w2, w3, w4 = (2.0 * np.pi * f for f in (p.f1, p.f2, p.f3, p.f4))
    sq2 = np.sqrt(2.0)
    b = np.polymul([1.0, 0.0, 0.0], [w2**2])  # H_h numerator s^2, H_l numerator w2^2
    a = np.polymul([1.0, sq2 * w1, w1**2], [1.0, sq2 * w2, w2**2])
    b = np.polymul(b, [p.k / w3, p.k])
    a = np.polymul(a, [1.0 / w4**2, 1.0 / (p.q4 * w4), 1.0])
    if p.f5 is not None:
        w5, w6 = 2.0 * np.pi * p.f5, 2.0 * np.pi * p.f6
        b = np.polymul(b, np.array([1.0 / w5**2, 1.0 / (p.q5 * w5), 1.0]) * (w5 / w6) ** 2)
        a = np.polymul(a, [1.0 / w6**2, 1.0 / (p.q6 * w6), 1.0])
    return b, a


def weighting_response(
    frequency_hz: float | np.ndarray, weighting: str | WeightingParameters = "Wk"
) -> np.ndarray:
    """Complex frequency response W(j 2 pi f) of a frequency weighting.

    Parameters
    ----------
    frequency_hz : float or array_like
        Frequency [Hz], >= 0.
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting.

    Returns
    -------
    numpy.ndarray of complex
        W(j 2 pi f) [-], same shape as ``frequency_hz``.

    References
    ----------
    ISO 2631-1:1997 Annex A; ISO 8041-1:2017 (weighting definitions); ISO 2631-4 (Wb).
    """
    p = _weighting(weighting)
    f = np.asarray(frequency_hz, dtype=float)
    if np.any(f < 0):
        raise ValueError(f"frequency_hz must be >= 0, got minimum {float(np.nanmin(f))!r}")
    s = 2j * np.pi * f
    with np.errstate(invalid="ignore"):  # NaN frequencies propagate quietly
        w1, w2, w3, w4 = (2.0 * np.pi * x for x in (p.f1, p.f2, p.f3, p.f4))
        sq2 = np.sqrt(2.0)
        h = s**2 / (s**2 + sq2 * w1 * s + w1**2)
        h = h * w2**2 / (s**2 + sq2 * w2 * s + w2**2)
        h = h * p.k * (1.0 + s / w3) / (1.0 + s / (p.q4 * w4) + (s / w4) ** 2)
        if p.f5 is not None:
            w5, w6 = 2.0 * np.pi * p.f5, 2.0 * np.pi * p.f6
            h = (
                h
                * (1.0 + s / (p.q5 * w5) + (s / w5) ** 2)
                / (1.0 + s / (p.q6 * w6) + (s / w6) ** 2)
            )
            h = h * (w5 / w6) ** 2
    return h


def weighting_gain(
    frequency_hz: float | np.ndarray, weighting: str | WeightingParameters = "Wk"
) -> float | np.ndarray:
    """Gain |W(j 2 pi f)| of a frequency weighting.

    Parameters
    ----------
    frequency_hz : float or array_like
        Frequency [Hz], >= 0.
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting: Wk vertical and Wd horizontal (ISO 2631-1:1997), Wb vertical for
        rail vehicles (ISO 2631-4).

    Returns
    -------
    float or numpy.ndarray
        Weighting factor [-]; at the exact 1/3-octave centres these are the ISO 8041-1 design
        goals (e.g. Wk at 1 Hz: 0.4825).

    References
    ----------
    ISO 2631-1:1997 Annex A and Table 3; ISO 8041-1:2017; ISO 2631-4.
    """
    g = np.abs(weighting_response(frequency_hz, weighting))
    return float(g) if g.ndim == 0 else g


def iir_gain_error(
    fs_hz: float,
    weighting: str | WeightingParameters = "Wk",
    f_low_hz: float = 0.1,
    f_high_hz: float = 80.0,
    n_points: int = 400,
) -> float:
    """Maximum relative gain error of the bilinear-transform weighting filter.

    Parameters
    ----------
    fs_hz : float
        Sampling frequency [Hz].
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting.
    f_low_hz, f_high_hz : float
        Frequency range checked, log-spaced [Hz]; ``f_high_hz`` < fs/2.
    n_points : int
        Number of check frequencies.

    Returns
    -------
    float
        max |(|W_digital| - |W|) / |W||  [-] over the range.
    """
    fs_hz = _positive_scalar("fs_hz", fs_hz)
    if not 0 < f_low_hz < f_high_hz < fs_hz / 2:
        raise ValueError(
            f"need 0 < f_low_hz < f_high_hz < fs_hz/2 = {fs_hz / 2}, "
            f"got f_low_hz={f_low_hz!r}, f_high_hz={f_high_hz!r}"
        )
    f = np.geomspace(f_low_hz, f_high_hz, n_points)
    _, hd = _sps.sosfreqz(_iir_sos(weighting, fs_hz), worN=f, fs=fs_hz)
    g = weighting_gain(f, weighting)
    return float(np.max(np.abs(np.abs(hd) - g) / g))


@functools.lru_cache(maxsize=4)
def _dft_weighting(n: int, fs_hz: float, weighting: WeightingParameters) -> np.ndarray:
    """W(j 2 pi f) on the rfft bins of ``n`` samples at ``fs_hz`` (read-only), with the
    Nyquist bin of an even ``n`` kept real, as a real signal's must stay. The last few are
    kept: a vehicle run's comfort rows weight each floor point's record (same n and fs) with
    the same two or three weightings, and evaluating a response costs about a third of an FFT
    of the record."""
    h = weighting_response(np.fft.rfftfreq(n, d=1.0 / fs_hz), weighting)
    if n % 2 == 0:
        h[-1] = h[-1].real
    h.setflags(write=False)
    return h


def _iir_sos(weighting: str | WeightingParameters, fs_hz: float) -> np.ndarray:
    b, a = weighting_analog_ba(weighting)
    z, p, k = _sps.tf2zpk(b, a)
    zd, pd, kd = _sps.bilinear_zpk(z, p, k, fs_hz)
    return _sps.zpk2sos(zd, pd, kd)


def weighted_signal(
    signal: np.ndarray,
    fs_hz: float,
    weighting: str | WeightingParameters = "Wk",
    method: str = "fft",
) -> np.ndarray:
    """Frequency-weighted acceleration a_w(t) of a sampled signal.

    Parameters
    ----------
    signal : array_like
        Acceleration a(t) [m/s^2], uniformly sampled along the last axis.
    fs_hz : float
        Sampling frequency [Hz].
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting.
    method : {"fft", "iir"}
        ``"fft"``: DFT multiplied by the exact analogue response (exact for a record periodic
        over its length; circular at the ends). ``"iir"``: bilinear-transform filter, causal,
        from rest; gain error from frequency warping, see ``iir_gain_error`` (3.4 % max over
        0.1-80 Hz at 1 kHz, under 0.14 % over 0.1-20 Hz).

    Returns
    -------
    numpy.ndarray
        a_w(t) [m/s^2], same shape as ``signal``.

    References
    ----------
    ISO 2631-1:1997 Annex A; ISO 8041-1:2017.
    """
    x = _signal("signal", signal)
    fs_hz = _positive_scalar("fs_hz", fs_hz)
    params = _weighting(weighting)
    if method == "fft":
        n = x.shape[-1]
        spectrum = np.fft.rfft(x, axis=-1)
        return np.fft.irfft(spectrum * _dft_weighting(n, fs_hz, params), n=n, axis=-1)
    if method == "iir":
        return _sps.sosfilt(_iir_sos(weighting, fs_hz), x, axis=-1)
    raise ValueError(f"method must be one of ['fft', 'iir'], got {method!r}")


def third_octave_bands(
    f_low_hz: float = 0.45, f_high_hz: float = 14.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base-10 one-third-octave bands covering a frequency range.

    Parameters
    ----------
    f_low_hz, f_high_hz : float
        Range [Hz], as band edges or nominal centres (paper section 5.1: 0.45-14 Hz, the edges
        of the 0.5 Hz and 12.5 Hz bands).

    Returns
    -------
    centres, lower, upper : numpy.ndarray
        Exact centres 10^(k/10) [Hz] and band edges centre x 10^(-+1/20) [Hz].

    Notes
    -----
    A band is included when its exact centre lies in [f_low_hz, f_high_hz] widened by 3 % on
    each side, so nominal values select their band: (0.45, 14) and (0.5, 12.5) both give the
    15 bands 0.501-12.59 Hz. Base-10 bands as in IEC 61260-1 and ISO 8041-1.
    """
    f_low_hz = _positive_scalar("f_low_hz", f_low_hz)
    f_high_hz = _positive_scalar("f_high_hz", f_high_hz)
    if not f_low_hz < f_high_hz:
        raise ValueError(
            f"f_low_hz must be < f_high_hz, got f_low_hz={f_low_hz!r}, f_high_hz={f_high_hz!r}"
        )
    k_lo = math.ceil(10.0 * math.log10(f_low_hz / _NOMINAL_TOLERANCE) - 1e-9)
    k_hi = math.floor(10.0 * math.log10(f_high_hz * _NOMINAL_TOLERANCE) + 1e-9)
    if k_hi < k_lo:
        raise ValueError(f"no 1/3-octave band centre lies in [{f_low_hz}, {f_high_hz}] Hz")
    centres = 10.0 ** (np.arange(k_lo, k_hi + 1) / 10.0)
    return centres, centres / _BAND_EDGE, centres * _BAND_EDGE


def band_rms(
    signal: np.ndarray,
    fs_hz: float,
    centres_hz: np.ndarray | None = None,
    *,
    f_low_hz: float = 0.45,
    f_high_hz: float = 14.0,
    min_bins: int = 2,
) -> np.ndarray:
    """Rms acceleration a_i in one-third-octave bands (paper eq 3, a_i).

    Parameters
    ----------
    signal : array_like
        Acceleration [m/s^2], sampled along the last axis.
    fs_hz : float
        Sampling frequency [Hz].
    centres_hz : array_like, optional
        Exact band centres [Hz] (e.g. from ``third_octave_bands``); default: the bands of
        [f_low_hz, f_high_hz].
    f_low_hz, f_high_hz : float
        Range used when ``centres_hz`` is None [Hz].
    min_bins : int
        Minimum number of DFT bins (spacing fs/N) required in the narrowest (lowest) band; the
        record must last at least min_bins / bandwidth. Default 2 (17.3 s for the 0.5 Hz band).

    Returns
    -------
    numpy.ndarray
        Band rms [m/s^2], shape ``signal.shape[:-1] + (n_bands,)``.

    Raises
    ------
    ValueError
        If the record is too short for the lowest band or a band reaches beyond fs/2.

    Notes
    -----
    Ideal (brick-wall) bands in the frequency domain: a_i^2 is the one-sided power of the DFT
    bins with lower <= f < upper (no window), so by Parseval the band powers add up to the
    signal power in the covered range. The mean (0 Hz) is excluded.
    """
    x = _signal("signal", signal)
    fs_hz = _positive_scalar("fs_hz", fs_hz)
    if centres_hz is None:
        centres, lower, upper = third_octave_bands(f_low_hz, f_high_hz)
    else:
        centres = np.atleast_1d(np.asarray(centres_hz, dtype=float))
        if centres.ndim != 1 or centres.size == 0 or np.any(~(centres > 0)):
            raise ValueError(
                f"centres_hz must be a 1-D array of positive values, got {centres_hz!r}"
            )
        lower, upper = centres / _BAND_EDGE, centres * _BAND_EDGE
    n = x.shape[-1]
    duration = n / fs_hz
    width = upper - lower
    needed = min_bins / float(np.min(width))
    if duration < needed * (1 - 1e-12):
        raise ValueError(
            f"signal too short for the lowest band ({lower[0]:.4g}-{upper[0]:.4g} Hz): "
            f"min_bins={min_bins} needs a record of at least {needed:.4g} s "
            f"({math.ceil(needed * fs_hz)} samples at fs_hz={fs_hz}), got {duration:.4g} s "
            f"({n} samples)"
        )
    if np.max(upper) > fs_hz / 2:
        raise ValueError(
            f"highest band upper edge {np.max(upper):.4g} Hz exceeds the Nyquist frequency "
            f"fs_hz/2 = {fs_hz / 2} Hz"
        )
    freqs = np.fft.rfftfreq(n, d=1.0 / fs_hz)
    lo = np.searchsorted(freqs, lower, side="left")
    hi = np.searchsorted(freqs, upper, side="left")
    # one signal at a time: a spectrum is 2-3 times its signal's size while it is computed
    # (36 MB more for the 9 floor points of an 18 km trip at 200 Hz), the same values
    out = np.empty(x.shape[:-1] + (len(lo),))
    for idx in np.ndindex(x.shape[:-1]):
        spectrum = np.fft.rfft(x[idx])
        power = np.abs(spectrum) ** 2 / n**2
        del spectrum
        power[1:] *= 2.0
        if n % 2 == 0:
            power[-1] /= 2.0  # the Nyquist bin is not doubled
        power[0] = 0.0
        # bins lower <= f < upper are contiguous; summed band by band (numpy's pairwise sum),
        # not as a matrix product: BLAS sums in an order that depends on its thread count, and
        # a result must not depend on the machine's cores or the task runner
        out[idx] = np.sqrt([power[a:b].sum() for a, b in zip(lo, hi)])
    return out


def a_w_bands(
    signal: np.ndarray,
    fs_hz: float,
    weighting: str | WeightingParameters = "Wk",
    f_low_hz: float = 0.45,
    f_high_hz: float = 14.0,
    *,
    min_bins: int = 2,
) -> float | np.ndarray:
    """Frequency-weighted rms acceleration by the 1/3-octave band method (paper eq 3).

    a_w = [sum_i (w_i a_i)^2]^(1/2), with a_i from ``band_rms`` and w_i = |W(f_i)| the exact
    weighting gain at the exact band centre (the ISO 8041-1 design goal).

    Parameters
    ----------
    signal : array_like
        Unweighted acceleration [m/s^2], sampled along the last axis.
    fs_hz : float
        Sampling frequency [Hz].
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting.
    f_low_hz, f_high_hz : float
        Band range [Hz]; the paper uses 0.45-14 Hz (bands 0.5-12.5 Hz).
    min_bins : int
        See ``band_rms``.

    Returns
    -------
    float or numpy.ndarray
        a_w [m/s^2].

    References
    ----------
    Paper eq 3; ISO 2631-1:1997, 6.4 and Table 3.
    """
    centres, _, _ = third_octave_bands(f_low_hz, f_high_hz)
    a_i = band_rms(signal, fs_hz, centres, min_bins=min_bins)
    w_i = weighting_gain(centres, weighting)
    out = np.sqrt(np.sum((w_i * a_i) ** 2, axis=-1))
    return float(out) if out.ndim == 0 else out


def a_w_time(
    signal: np.ndarray,
    fs_hz: float,
    weighting: str | WeightingParameters = "Wk",
    method: str = "fft",
) -> float | np.ndarray:
    """Frequency-weighted rms acceleration from the weighted time signal.

    a_w = [(1/T) int a_w(t)^2 dt]^(1/2) over the whole record (ISO 2631-1:1997, 6.1, eq 1),
    with the full weighting band 0.4-100 Hz (not truncated to 0.45-14 Hz as in paper eq 3).

    Parameters
    ----------
    signal : array_like
        Unweighted acceleration [m/s^2], sampled along the last axis.
    fs_hz : float
        Sampling frequency [Hz].
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting.
    method : {"fft", "iir"}
        See ``weighted_signal``.

    Returns
    -------
    float or numpy.ndarray
        a_w [m/s^2].
    """
    aw = weighted_signal(signal, fs_hz, weighting, method)
    out = np.sqrt(np.mean(aw**2, axis=-1))
    return float(out) if out.ndim == 0 else out


def vdv(a_w_t: np.ndarray, fs_hz: float) -> float | np.ndarray:
    """Fourth-power vibration dose value (paper eq 1).

    VDV = (int_0^T a_w(t)^4 dt)^(1/4), by the rectangle rule over the record.

    Parameters
    ----------
    a_w_t : array_like
        Frequency-weighted acceleration a_w(t) [m/s^2], sampled along the last axis.
    fs_hz : float
        Sampling frequency [Hz].

    Returns
    -------
    float or numpy.ndarray
        VDV over the record duration [m/s^1.75].

    References
    ----------
    Paper eq 1; ISO 2631-1:1997, 6.3.2.
    """
    x = _signal("a_w_t", a_w_t, min_samples=1)
    fs_hz = _positive_scalar("fs_hz", fs_hz)
    # (x^2)^2, not x**4: numpy raises to the 4th with pow() per element, about 6 x slower
    # over a route's records (same value to round-off)
    out = (np.sum(np.square(np.square(x)), axis=-1) / fs_hz) ** 0.25
    return float(out) if out.ndim == 0 else out


def evdv(a_w: float | np.ndarray, exposure_s: float = EIGHT_HOURS_S) -> float | np.ndarray:
    """Estimated vibration dose value (paper eq 2).

    eVDV = 1.4 a_w T^(1/4).

    Parameters
    ----------
    a_w : float or array_like
        Frequency-weighted rms acceleration [m/s^2], >= 0.
    exposure_s : float
        Exposure time T [s]; default 8 h = 28 800 s (paper section 5.1).

    Returns
    -------
    float or numpy.ndarray
        eVDV [m/s^1.75].

    References
    ----------
    Paper eq 2; ISO 2631-1:1997, 6.3.3 and Annex B.
    """
    a = np.asarray(a_w, dtype=float)
    if np.any(a < 0):
        raise ValueError(f"a_w must be >= 0, got minimum {float(np.nanmin(a))!r}")
    exposure_s = _positive_scalar("exposure_s", exposure_s)
    out = 1.4 * a * exposure_s**0.25
    return float(out) if out.ndim == 0 else out


def crest_factor(a_w_t: np.ndarray) -> float | np.ndarray:
    """Crest factor: peak |a_w(t)| over rms a_w(t).

    Parameters
    ----------
    a_w_t : array_like
        Acceleration time signal [m/s^2], sampled along the last axis; ISO 2631-1 applies it to
        the frequency-weighted signal (the paper quotes 2.201 / 0.639 = 3.44 for the floor).

    Returns
    -------
    float or numpy.ndarray
        Crest factor [-]; nan for an all-zero signal.

    References
    ----------
    ISO 2631-1:1997, 6.2.1; paper section 5.1.
    """
    x = _signal("a_w_t", a_w_t, min_samples=1)
    rms = np.sqrt(np.mean(x**2, axis=-1))
    peak = np.max(np.abs(x), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(rms > 0, peak / np.where(rms > 0, rms, 1.0), np.nan)
    return float(out) if out.ndim == 0 else out


def mtvv(
    a_w_t: np.ndarray, fs_hz: float, tau_s: float = 1.0, integration: str = "linear"
) -> float | np.ndarray:
    """Maximum transient vibration value: the maximum running rms of a_w(t).

    Parameters
    ----------
    a_w_t : array_like
        Frequency-weighted acceleration [m/s^2], sampled along the last axis.
    fs_hz : float
        Sampling frequency [Hz].
    tau_s : float
        Integration time [s]; ISO 2631-1 recommends 1 s.
    integration : {"linear", "exponential"}
        ``"linear"``: rms over every window of length tau (the record must be at least tau
        long). ``"exponential"``: a_w(t0) = [(1/tau) int a_w(t)^2 exp((t - t0)/tau) dt]^(1/2)
        from rest (ISO 2631-1, 6.3.1).

    Returns
    -------
    float or numpy.ndarray
        MTVV [m/s^2].

    References
    ----------
    ISO 2631-1:1997, 6.3.1.
    """
    x = _signal("a_w_t", a_w_t, min_samples=1)
    fs_hz = _positive_scalar("fs_hz", fs_hz)
    tau_s = _positive_scalar("tau_s", tau_s)
    sq = x**2
    if integration == "linear":
        m = int(round(tau_s * fs_hz))
        if m < 1 or m > x.shape[-1]:
            raise ValueError(
                f"tau_s={tau_s} s at fs_hz={fs_hz} needs {m} samples (>= 1 and <= the record "
                f"length), got a record of {x.shape[-1]} samples"
            )
        c = np.cumsum(sq, axis=-1)
        c = np.concatenate([np.zeros(c.shape[:-1] + (1,)), c], axis=-1)
        running = (c[..., m:] - c[..., :-m]) / m
    elif integration == "exponential":
        alpha = math.exp(-1.0 / (tau_s * fs_hz))
        running = _sps.lfilter([1.0 - alpha], [1.0, -alpha], sq, axis=-1)
    else:
        raise ValueError(
            f"integration must be one of ['linear', 'exponential'], got {integration!r}"
        )
    out = np.sqrt(np.max(running, axis=-1))
    return float(out) if out.ndim == 0 else out


def dose_measure(
    crest: float, *, mtvv_ratio: float | None = None, vdv_ratio: float | None = None
) -> str:
    """Choose the dose measure: "VDV" (eq 1) or "eVDV" (eq 2).

    Parameters
    ----------
    crest : float
        Crest factor [-].
    mtvv_ratio : float, optional
        MTVV / a_w [-]; if given, > 1.5 also selects VDV (ISO 2631-1, 6.3.3).
    vdv_ratio : float, optional
        VDV / (a_w T^(1/4)) [-]; if given, > 1.75 also selects VDV (ISO 2631-1, 6.3.3).

    Returns
    -------
    str
        "VDV" when the crest factor exceeds 9 (paper section 2.1; ISO 2631-1, 6.2.1) or a given
        ratio exceeds its limit, else "eVDV". The paper's passive floor has 3.44 -> "eVDV".
    """
    crest = float(crest)
    if not crest >= 0:
        raise ValueError(f"crest must be a number >= 0, got {crest!r}")
    if crest > CREST_FACTOR_LIMIT:
        return "VDV"
    if mtvv_ratio is not None and mtvv_ratio > MTVV_RATIO_LIMIT:
        return "VDV"
    if vdv_ratio is not None and vdv_ratio > VDV_RATIO_LIMIT:
        return "VDV"
    return "eVDV"


def seat_from_floor(
    a_floor: float | np.ndarray, floor_to_seat: float = FLOOR_TO_SEAT
) -> float | np.ndarray:
    """Seat acceleration from floor acceleration: a_seat = a_floor / 1.4 (paper section 2.2).

    Parameters
    ----------
    a_floor : float or array_like
        Weighted rms floor acceleration [m/s^2].
    floor_to_seat : float
        Floor-to-seat ratio [-], 1.4 in the paper.

    Returns
    -------
    float or numpy.ndarray
        Weighted rms seat acceleration [m/s^2].
    """
    floor_to_seat = _positive_scalar("floor_to_seat", floor_to_seat)
    out = np.asarray(a_floor, dtype=float) / floor_to_seat
    return float(out) if out.ndim == 0 else out


def l_aw(
    a_floor: float | np.ndarray,
    floor_to_seat: float = FLOOR_TO_SEAT,
    reference: float = 1e-6,
) -> float | np.ndarray:
    """Weighted vibration level L_aw (paper eq 4).

    L_aw = 20 log10(a_f / (1.4 x 10^-6)) = 20 log10(a_seat / 10^-6).

    Parameters
    ----------
    a_floor : float or array_like
        Weighted rms floor acceleration a_f [m/s^2], > 0.
    floor_to_seat : float
        Floor-to-seat ratio [-] (1.4).
    reference : float
        Reference seat acceleration [m/s^2] (10^-6).

    Returns
    -------
    float or numpy.ndarray
        L_aw [dB]. Paper Table 6: seat 0.480 m/s^2 (floor 0.672) -> 113.63 dB.

    References
    ----------
    Paper eq 4 and section 2.2.
    """
    a = np.asarray(a_floor, dtype=float)
    if np.any(~(a > 0) & ~np.isnan(a)):
        raise ValueError(f"a_floor must be > 0, got minimum {float(np.nanmin(a))!r}")
    floor_to_seat = _positive_scalar("floor_to_seat", floor_to_seat)
    reference = _positive_scalar("reference", reference)
    out = 20.0 * np.log10(a / (floor_to_seat * reference))
    return float(out) if out.ndim == 0 else out


# Paper Table 1 (ISO 2631-1:1997 Annex C.2.3): (lower, upper, wording); bounds inclusive, None open.
_REACTIONS: tuple[tuple[float | None, float | None, str], ...] = (
    (None, 0.315, "No discomfort"),
    (0.315, 0.63, "Some discomfort"),
    (0.5, 1.0, "Quite uncomfortable"),
    (0.8, 1.6, "Uncomfortable"),
    (1.25, 2.5, "Very uncomfortable"),
    (2.0, None, "Extremely uncomfortable"),
)


def comfort_reactions(a_seat: float) -> list[str]:
    """Comfort reactions for a weighted rms seat acceleration (paper Table 1).

    Parameters
    ----------
    a_seat : float
        Weighted rms seat acceleration [m/s^2], >= 0.

    Returns
    -------
    list of str
        Every Table 1 reaction whose range contains ``a_seat`` (the ranges overlap), in order:
        "No discomfort" (< 0.315), "Some discomfort" (0.315-0.63), "Quite uncomfortable"
        (0.5-1.0), "Uncomfortable" (0.8-1.6), "Very uncomfortable" (1.25-2.5), "Extremely
        uncomfortable" (> 2.0). Closed ranges include both ends; so 0.315 is "Some discomfort".

    References
    ----------
    Paper Table 1; ISO 2631-1:1997, Annex C.2.3.
    """
    try:
        a = float(a_seat)
    except (TypeError, ValueError):
        raise ValueError(f"a_seat must be a number >= 0, got {a_seat!r}") from None
    if not (a >= 0 and math.isfinite(a)):
        raise ValueError(f"a_seat must be a finite number >= 0, got {a_seat!r}")
    out = []
    for lo, hi, text in _REACTIONS:
        if lo is None:
            ok = a < hi
        elif hi is None:
            ok = a > lo
        else:
            ok = lo <= a <= hi
        if ok:
            out.append(text)
    return out


@dataclass(frozen=True)
class ComfortSummary:
    """Comfort measures of one floor acceleration record (paper section 5.1-5.2).

    Attributes
    ----------
    weighting : str
        Weighting name.
    band_hz : tuple of float
        Band range of the eq 3 method [Hz].
    exposure_s : float
        Exposure time T for eVDV [s].
    duration_s : float
        Record duration [s].
    a_w : float
        Floor a_w by the band method, eq 3 [m/s^2].
    a_w_time : float
        Floor a_w from the full-band weighted time signal [m/s^2].
    evdv : float
        eVDV = 1.4 a_w T^(1/4), eq 2, from the band a_w [m/s^1.75].
    vdv : float
        VDV of the weighted floor signal over the record, eq 1 [m/s^1.75].
    vdv_exposure : float
        VDV scaled to the exposure assuming the record repeats: vdv (T / duration)^(1/4)
        [m/s^1.75].
    crest_factor : float
        Crest factor of the weighted floor signal [-].
    mtvv : float
        MTVV (1 s linear running rms) of the weighted floor signal [m/s^2].
    seat_rms : float
        Seat a_w = a_w / floor_to_seat [m/s^2].
    l_aw_db : float
        L_aw, eq 4 [dB].
    reactions : tuple of str
        Table 1 reactions for ``seat_rms``.
    recommended_dose : str
        "VDV" if crest factor > 9, else "eVDV".
    """

    weighting: str
    band_hz: tuple[float, float]
    exposure_s: float
    duration_s: float
    a_w: float
    a_w_time: float
    evdv: float
    vdv: float
    vdv_exposure: float
    crest_factor: float
    mtvv: float
    seat_rms: float
    l_aw_db: float
    reactions: tuple[str, ...]
    recommended_dose: str


def comfort_summary(
    a_floor_t: np.ndarray,
    fs_hz: float,
    weighting: str | WeightingParameters = "Wk",
    exposure_s: float = EIGHT_HOURS_S,
    band: tuple[float, float] = (0.45, 14.0),
    *,
    floor_to_seat: float = FLOOR_TO_SEAT,
    method: str = "fft",
    min_bins: int = 2,
) -> ComfortSummary:
    """All comfort measures of one floor acceleration record.

    Parameters
    ----------
    a_floor_t : array_like
        Unweighted vertical floor acceleration, 1-D [m/s^2].
    fs_hz : float
        Sampling frequency [Hz].
    weighting : {"Wk", "Wd", "Wb"} or WeightingParameters
        Frequency weighting (paper: ISO 2631-1, vertical Wk).
    exposure_s : float
        Exposure time for eVDV [s], 8 h default.
    band : tuple of float
        Band range for eq 3 [Hz], paper 0.45-14 Hz.
    floor_to_seat : float
        Floor-to-seat ratio [-], 1.4.
    method : {"fft", "iir"}
        Time-domain weighting method, see ``weighted_signal``.
    min_bins : int
        See ``band_rms``.

    Returns
    -------
    ComfortSummary

    Notes
    -----
    As in the paper, a_w (eq 3) and eVDV (eq 2) are computed at the floor and L_aw (eq 4) and the
    Table 1 reactions from seat = floor / 1.4. Crest factor, VDV and MTVV use the full-band
    weighted floor signal (ISO 2631-1, 6.2-6.3).
    """
    x = _signal("a_floor_t", a_floor_t)
    if x.ndim != 1:
        raise ValueError(f"a_floor_t must be 1-D, got shape {x.shape}")
    fs_hz = _positive_scalar("fs_hz", fs_hz)
    exposure_s = _positive_scalar("exposure_s", exposure_s)
    p = _weighting(weighting)
    f_low, f_high = (float(v) for v in band)
    a_w = float(a_w_bands(x, fs_hz, p, f_low, f_high, min_bins=min_bins))
    aw_t = weighted_signal(x, fs_hz, p, method)
    duration = x.size / fs_hz
    v = float(vdv(aw_t, fs_hz))
    crest = float(crest_factor(aw_t))
    seat = float(seat_from_floor(a_w, floor_to_seat))
    return ComfortSummary(
        weighting=p.name,
        band_hz=(f_low, f_high),
        exposure_s=exposure_s,
        duration_s=duration,
        a_w=a_w,
        a_w_time=float(np.sqrt(np.mean(aw_t**2))),
        evdv=float(evdv(a_w, exposure_s)),
        vdv=v,
        vdv_exposure=v * (exposure_s / duration) ** 0.25,
        crest_factor=crest,
        mtvv=float(mtvv(aw_t, fs_hz, tau_s=min(1.0, duration))),
        seat_rms=seat,
        l_aw_db=float(l_aw(a_w, floor_to_seat)) if a_w > 0 else float("-inf"),
        reactions=tuple(comfort_reactions(seat)),
        recommended_dose=dose_measure(crest) if np.isfinite(crest) else "eVDV",
    )
