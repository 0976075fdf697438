"""Tests of models.comfort against ISO 8041-1 design goals, exact oracles and the paper's tables."""

from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from models import comfort
from models.comfort import (
    a_w_bands,
    a_w_time,
    band_rms,
    comfort_reactions,
    comfort_summary,
    crest_factor,
    dose_measure,
    evdv,
    iir_gain_error,
    l_aw,
    mtvv,
    third_octave_bands,
    vdv,
    weighted_signal,
    weighting_gain,
)

# --- weighting gains ---------------------------------------------------------------------------

# ISO 8041-1:2017 design-goal factors at exact 1/3-octave centres 10^(k/10) Hz (physics notes 4).
# They are printed to 4 significant figures, so 0.5 % is a tolerance on the model, not on rounding.
DESIGN_GOALS = [
    ("Wk", 0, 0.4825),
    ("Wk", 6, 0.9648),
    ("Wk", 8, 1.054),
    ("Wk", 9, 1.037),
    ("Wk", 10, 0.9884),
    ("Wk", 12, 0.7743),
    ("Wk", 20, 0.08873),
    ("Wd", 0, 1.011),
    ("Wb", 0, 0.3853),
]


@pytest.mark.parametrize(("weighting", "k", "expected"), DESIGN_GOALS)
def test_weighting_gain_matches_iso_8041_design_goals(weighting, k, expected):
    gain = weighting_gain(10.0 ** (k / 10.0), weighting)
    assert isinstance(gain, float)
    assert gain == pytest.approx(expected, rel=5e-3)


def test_weighting_gain_is_vectorised_and_band_limited():
    f = np.array([[0.0, 1.0], [10.0, 1000.0]])
    g = weighting_gain(f, "Wk")
    assert g.shape == f.shape
    assert g[0, 0] == 0.0  # high-pass: no response at DC
    assert g[1, 1] < 1e-2  # low-pass above 100 Hz


@pytest.mark.parametrize("weighting", ["Wk", "Wd", "Wb"])
@pytest.mark.parametrize("f_hz", [0.5, 1.0, 2.5, 5.0, 8.0, 12.5, 31.5])
def test_weighted_rms_of_sine_fft_is_exact(weighting, f_hz):
    # 40 s at 400 Hz holds a whole number of cycles for every f: the DFT method is exact.
    fs, amp = 400.0, 0.7
    t = np.arange(int(40 * fs)) / fs
    x = amp * np.sin(2 * np.pi * f_hz * t + 0.3)
    expected = weighting_gain(f_hz, weighting) * amp / np.sqrt(2)
    assert a_w_time(x, fs, weighting) == pytest.approx(expected, rel=1e-2)
    assert a_w_time(x, fs, weighting) == pytest.approx(expected, rel=1e-9)  # exact in fact


@pytest.mark.parametrize("weighting", ["Wk", "Wb"])
@pytest.mark.parametrize("f_hz", [0.5, 2.0, 8.0, 20.0])
def test_weighted_rms_of_sine_iir_within_one_percent(weighting, f_hz):
    # Causal bilinear filter from rest: drop the first 10 s of start-up transient (the 0.4 Hz
    # high-pass settles in a few seconds), then rms over a whole number of cycles.
    fs, amp = 1000.0, 1.3
    t = np.arange(int(30 * fs)) / fs
    x = amp * np.sin(2 * np.pi * f_hz * t)
    y = weighted_signal(x, fs, weighting, method="iir")[int(10 * fs) :]
    expected = weighting_gain(f_hz, weighting) * amp / np.sqrt(2)
    assert np.sqrt(np.mean(y**2)) == pytest.approx(expected, rel=1e-2)


def test_iir_gain_error_is_as_documented():
    # Documented in the module docstring: 3.4 % max over 0.1-80 Hz at 1 kHz, < 0.14 % to 20 Hz.
    for w in ("Wk", "Wd", "Wb"):
        assert iir_gain_error(1000.0, w) < 0.035
        assert iir_gain_error(1000.0, w, 0.1, 20.0) < 0.0014
        assert iir_gain_error(2000.0, w) < 0.009


def test_weighted_signal_keeps_shape_along_last_axis():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((3, 2048))
    y = weighted_signal(x, 256.0, "Wk")
    assert y.shape == x.shape
    np.testing.assert_allclose(y[1], weighted_signal(x[1], 256.0, "Wk"))


@pytest.mark.parametrize("n", [2048, 2047])
@pytest.mark.parametrize("w", ["Wk", "Wd", "Wb"])
def test_weighted_signal_equals_the_dft_times_the_response_on_every_call(n, w):
    """The kept per-record response (comfort._dft_weighting) is the analogue response on the
    rfft bins, Nyquist bin real for even n; a second call with the same record length reuses
    it and gives the same signal (nothing mutates it)."""
    rng = np.random.default_rng(n)
    x = rng.standard_normal(n)
    h = comfort.weighting_response(np.fft.rfftfreq(n, d=1.0 / 200.0), w)
    if n % 2 == 0:
        h[-1] = h[-1].real
    expected = np.fft.irfft(np.fft.rfft(x) * h, n=n)
    first = weighted_signal(x, 200.0, w)
    np.testing.assert_allclose(first, expected, rtol=0, atol=1e-15 * np.abs(expected).max())
    np.testing.assert_array_equal(weighted_signal(x, 200.0, w), first)
    assert not comfort._dft_weighting(n, 200.0, comfort.WEIGHTINGS[w]).flags.writeable


# --- bands and the band method (eq 3) -------------------------------------------------------------


def test_third_octave_bands_paper_range():
    centres, lower, upper = third_octave_bands(0.45, 14.0)
    np.testing.assert_allclose(centres, 10.0 ** (np.arange(-3, 12) / 10.0), rtol=1e-14)
    assert centres.size == 15  # 0.5 ... 12.5 Hz nominal
    np.testing.assert_allclose(upper / lower, 10.0**0.1, rtol=1e-14)
    np.testing.assert_allclose(np.sqrt(lower * upper), centres, rtol=1e-14)
    assert lower[0] == pytest.approx(0.4467, abs=1e-4)  # paper: "0.45"
    assert upper[-1] == pytest.approx(14.125, abs=1e-3)  # paper: "14"
    np.testing.assert_array_equal(third_octave_bands(0.5, 12.5)[0], centres)


def test_band_rms_of_sine_at_band_centre():
    fs, amp = 100.0, 0.9
    t = np.arange(int(100 * fs)) / fs
    x = amp * np.sin(2 * np.pi * 1.0 * t)  # 1 Hz is the exact centre 10^0, on a DFT bin
    a_i = band_rms(x, fs)
    centres, _, _ = third_octave_bands(0.45, 14.0)
    i = int(np.argmin(np.abs(centres - 1.0)))
    assert a_i[i] == pytest.approx(amp / np.sqrt(2), rel=1e-9)
    assert np.delete(a_i, i).max() < 1e-9 * amp
    assert a_w_bands(x, fs, "Wk") == pytest.approx(0.4825 * amp / np.sqrt(2), rel=5e-3)


def test_band_rms_is_parseval_consistent():
    rng = np.random.default_rng(7)
    fs = 64.0
    x = rng.standard_normal((2, int(60 * fs)))
    centres, lower, upper = third_octave_bands(0.45, 14.0)
    a_i = band_rms(x, fs, centres)
    assert a_i.shape == (2, centres.size)
    spec = np.fft.rfft(x, axis=-1)
    f = np.fft.rfftfreq(x.shape[-1], 1 / fs)
    inside = (f >= lower[0]) & (f < upper[-1])
    power = 2 * np.sum(np.abs(spec[:, inside]) ** 2, axis=-1) / x.shape[-1] ** 2
    np.testing.assert_allclose(np.sum(a_i**2, axis=-1), power, rtol=1e-12)


def test_band_and_time_a_w_agree_for_narrowband_signal():
    # A sum of sines inside 0.5-12.5 Hz at band centres: eq 3 and time-domain weighting agree.
    fs = 200.0
    t = np.arange(int(100 * fs)) / fs
    x = 0.3 * np.sin(2 * np.pi * 1.0 * t) + 0.2 * np.sin(2 * np.pi * 10.0 * t)
    assert a_w_bands(x, fs, "Wk") == pytest.approx(a_w_time(x, fs, "Wk"), rel=1e-9)


# --- doses ----------------------------------------------------------------------------------------


def test_vdv_of_sine_matches_closed_form():
    # int_0^T (a sin)^4 dt = 3 a^4 T / 8 over whole cycles.
    fs, amp, dur = 500.0, 0.8, 20.0
    t = np.arange(int(dur * fs)) / fs
    x = amp * np.sin(2 * np.pi * 4.0 * t)
    assert vdv(x, fs) == pytest.approx(amp * (3 * dur / 8) ** 0.25, rel=1e-9)


def test_crest_factor_and_mtvv_of_sine():
    fs, amp = 500.0, 0.8
    t = np.arange(int(10 * fs)) / fs
    x = amp * np.sin(2 * np.pi * 5.0 * t)  # 100 samples a cycle: the peak is sampled
    assert crest_factor(x) == pytest.approx(np.sqrt(2), rel=1e-6)
    assert mtvv(x, fs) == pytest.approx(amp / np.sqrt(2), rel=1e-6)


def test_mtvv_sees_a_one_second_burst():
    fs = 100.0
    x = np.full(int(20 * fs), 0.1)
    x[500:600] = 1.0  # 1 s burst
    assert mtvv(x, fs, tau_s=1.0) == pytest.approx(1.0, rel=1e-12)
    assert mtvv(x, fs, tau_s=2.0) == pytest.approx(np.sqrt((1.0 + 0.01) / 2), rel=1e-12)
    # exponential integration from rest: 1 - exp(-1) of the burst's mean square after 1 s
    expected = np.sqrt(0.01 * np.exp(-1.0) + 1.0 * (1 - np.exp(-1.0)))
    assert mtvv(x, fs, integration="exponential") == pytest.approx(expected, rel=1e-2)


def test_dose_measure_rule():
    # Paper section 5.1: passive floor peak 2.201, rms 0.639 -> crest 3.44 -> eVDV.
    assert 2.201 / 0.639 == pytest.approx(3.44, abs=5e-3)
    assert dose_measure(2.201 / 0.639) == "eVDV"
    assert dose_measure(9.0) == "eVDV"
    assert dose_measure(9.01) == "VDV"
    assert dose_measure(4.0, mtvv_ratio=1.6) == "VDV"
    assert dose_measure(4.0, vdv_ratio=1.8) == "VDV"


# Paper Table 4: a_w [m/s^2] -> eVDV [m/s^1.75], eVDV = 1.4 a_w 28800^(1/4); table precision 0.01.
TABLE4_CONSISTENT = [
    ("Passive", 0.197, 3.59),
    ("SH-ADD", 0.167, 3.05),
    ("Mixed SH-GH", 0.173, 3.15),
    ("Improved SH-GH-ADD", 0.165, 3.01),
]


@pytest.mark.parametrize(("strategy", "a_w", "expected"), TABLE4_CONSISTENT)
def test_table4_evdv_from_a_w(strategy, a_w, expected):
    assert evdv(a_w) == pytest.approx(expected, abs=0.01)
    assert evdv(a_w, exposure_s=28800) == evdv(a_w)


def test_table4_gh_add_row_is_inconsistent_in_the_paper():
    # Paper prints 0.185 -> 3.40; eq 2 gives 3.374 (-> 3.37). Keep the paper's number visible.
    value = evdv(0.185)
    assert value == pytest.approx(3.374, abs=1e-3)
    assert abs(value - 3.40) > 0.02


def test_evdv_exposure_scaling():
    assert evdv(1.0, exposure_s=1.0) == pytest.approx(1.4)
    assert evdv(0.2, exposure_s=16 * 3600) / evdv(0.2) == pytest.approx(2**0.25)
    np.testing.assert_allclose(evdv(np.array([0.1, 0.2])), 1.4 * np.array([0.1, 0.2]) * 28800**0.25)


# Paper Table 6: weighted rms seat acceleration [m/s^2] -> L_aw [dB]; floor = 1.4 x seat, eq 4.
TABLE6 = [
    ("Passive", 0.480, 113.632),
    ("SH-ADD", 0.385, 111.709),
    ("GH-ADD", 0.446, 112.990),
    ("Mixed SH-GH", 0.399, 112.019),
    ("Improved SH-GH-ADD", 0.315, 109.965),
]


@pytest.mark.parametrize(("strategy", "seat", "expected"), TABLE6)
def test_table6_l_aw_from_seat_rms(strategy, seat, expected):
    # The seat rms is printed to 3 decimals; the worst row (passive) is 0.007 dB off.
    assert l_aw(1.4 * seat) == pytest.approx(expected, abs=0.01)
    assert comfort.seat_from_floor(1.4 * seat) == pytest.approx(seat)


def test_tables_4_and_6_disagree_on_the_weighted_level():
    # Table 4 gives the passive floor a_w = 0.197 m/s^2 (eq 3, 0.45-14 Hz), i.e. a seat level of
    # 0.197 / 1.4 = 0.141 m/s^2 and L_aw = 103.0 dB; Table 6 gives a passive seat rms of
    # 0.480 m/s^2 (113.6 dB), 3.4 times higher. Both cannot be the weighted rms of one floor
    # signal under section 2.2; the models follow the equations, not either table's level.
    assert l_aw(0.197) == pytest.approx(102.97, abs=0.01)
    assert 0.480 / (0.197 / 1.4) == pytest.approx(3.41, abs=0.01)


def test_nan_propagates():
    assert np.isnan(evdv(float("nan")))
    assert np.isnan(l_aw(float("nan")))
    assert np.isnan(weighting_gain(float("nan")))


# --- Table 1 reactions ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a_seat", "expected"),
    [
        (0.0, ["No discomfort"]),
        (0.2, ["No discomfort"]),
        (0.315, ["Some discomfort"]),
        (0.55, ["Some discomfort", "Quite uncomfortable"]),
        (0.9, ["Quite uncomfortable", "Uncomfortable"]),
        (1.4, ["Uncomfortable", "Very uncomfortable"]),
        (2.2, ["Very uncomfortable", "Extremely uncomfortable"]),
        (3.0, ["Extremely uncomfortable"]),
    ],
)
def test_comfort_reactions_overlapping_bands(a_seat, expected):
    assert comfort_reactions(a_seat) == expected


def test_paper_improved_strategy_sits_on_the_table1_boundary():
    # Paper section 5.2 says the Improved strategy goes "from some discomfort to no discomfort"
    # with a seat rms of 0.315 m/s^2 (Table 6); Table 1 puts "no discomfort" strictly below 0.315.
    assert comfort_reactions(0.480) == ["Some discomfort"]
    assert comfort_reactions(0.315) == ["Some discomfort"]
    assert comfort_reactions(0.3149) == ["No discomfort"]


# --- summary --------------------------------------------------------------------------------------


def test_comfort_summary_of_sine():
    fs, amp, f0 = 200.0, 1.0, 1.0
    t = np.arange(int(40 * fs)) / fs
    x = amp * np.sin(2 * np.pi * f0 * t)
    s = comfort_summary(x, fs)
    a_w = 0.4825 * amp / np.sqrt(2)
    assert s.a_w == pytest.approx(a_w, rel=5e-3)
    assert s.a_w_time == pytest.approx(s.a_w, rel=1e-9)
    assert s.evdv == pytest.approx(evdv(s.a_w))
    assert s.seat_rms == pytest.approx(s.a_w / 1.4)
    assert s.l_aw_db == pytest.approx(l_aw(s.a_w))
    # the weighting shifts the phase, so the sampled peak may miss the true one by 1e-4
    assert s.crest_factor == pytest.approx(np.sqrt(2), rel=1e-4)
    assert s.recommended_dose == "eVDV"
    assert s.reactions == ("No discomfort",)
    assert s.vdv_exposure == pytest.approx(s.vdv * (28800 / 40.0) ** 0.25)
    assert s.weighting == "Wk" and s.band_hz == (0.45, 14.0)
    with pytest.raises(FrozenInstanceError):
        s.a_w = 0.0


# --- bad input ------------------------------------------------------------------------------------


def test_unknown_weighting_raises_naming_allowed_values():
    with pytest.raises(ValueError, match=r"weighting must be one of \['Wb', 'Wd', 'Wk'\].*'Wx'"):
        weighting_gain(1.0, "Wx")
    with pytest.raises(ValueError, match="weighting"):
        weighted_signal(np.zeros(100), 100.0, "wk")


def test_signal_too_short_for_lowest_band_raises():
    x = np.zeros(int(10 * 100))  # 10 s < 17.3 s needed for 2 bins in the 0.5 Hz band
    with pytest.raises(ValueError, match=r"signal too short for the lowest band.*17\.\d+ s"):
        a_w_bands(x, 100.0)
    assert a_w_bands(x, 100.0, min_bins=1) == 0.0  # 8.6 s suffices for one bin


def test_band_above_nyquist_raises():
    with pytest.raises(ValueError, match="Nyquist"):
        band_rms(np.zeros(4000), 20.0)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: evdv(-0.1), "a_w must be >= 0"),
        (lambda: evdv(0.1, exposure_s=0), "exposure_s"),
        (lambda: l_aw(0.0), "a_floor must be > 0"),
        (lambda: comfort_reactions(-1.0), "a_seat"),
        (lambda: weighted_signal(np.zeros(10), 10.0, "Wk", method="x"), r"method.*'x'"),
        (lambda: weighted_signal(np.zeros(10), -1.0), "fs_hz"),
        (lambda: mtvv(np.zeros(10), 10.0, tau_s=5.0), "tau_s"),
        (lambda: mtvv(np.zeros(10), 10.0, integration="x"), "integration"),
        (lambda: third_octave_bands(14.0, 0.45), "f_low_hz must be < f_high_hz"),
        (lambda: vdv(np.zeros(0), 10.0), "a_w_t"),
        (lambda: weighting_gain(-1.0), "frequency_hz"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
