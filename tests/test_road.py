"""ISO 8608 profiles and the IRI (issue 2)."""

import numpy as np
import pytest
from scipy.signal import welch

from models import road


def test_class_means_and_bounds():
    assert road.ISO8608_GD0["B"] == pytest.approx(64e-6)
    assert road.class_bounds("B") == pytest.approx((32e-6, 128e-6))
    # neighbouring classes share a bound (geometric midpoints), not the upper-bound convention
    assert road.class_bounds("B")[1] == pytest.approx(road.class_bounds("C")[0])
    assert road.classify(64e-6) == "B" and road.classify(130e-6) == "C"


def test_profile_psd_matches_iso_in_octave_bands():
    dx = 0.05
    p = road.profile(8000.0, dx, "B", seed=3, n_min=0.011, n_max=2.83)
    f, pxx = welch(p.elevation, fs=1 / dx, nperseg=2**15)
    lows = 0.04 * 2.0 ** np.arange(6)  # octave bands 0.04-2.56 cycles/m, all inside the band
    for lo in lows:
        sel = (f >= lo) & (f < 2 * lo)
        ratio = pxx[sel].mean() / road.psd(f[sel], "B").mean()
        # Welch estimate of a random-phase sum: 15 % is the tolerance per octave band
        assert ratio == pytest.approx(1.0, rel=0.15), (lo, ratio)


def test_profile_variance_equals_psd_integral():
    p = road.profile(4000.0, 0.1, "C", seed=1, n_min=0.05, n_max=2.0)
    n = np.linspace(0.05, 2.0, 200001)
    var = np.trapezoid(road.psd(n, "C"), n)
    # deterministic amplitudes: the sample variance equals sum A^2/2 to the grid's resolution
    assert p.elevation.var() == pytest.approx(var, rel=0.02)


def test_profile_seeded():
    a = road.profile(500.0, 0.1, "B", seed=7)
    b = road.profile(500.0, 0.1, "B", seed=7)
    c = road.profile(500.0, 0.1, "B", seed=8)
    np.testing.assert_array_equal(a.elevation, b.elevation)
    assert not np.allclose(a.elevation, c.elevation)
    assert a.chainage[0] == 0 and a.dx == pytest.approx(0.1)
    assert a.length >= 500.0


def test_two_tracks_coherence():
    left, right = road.two_tracks(3000.0, 0.1, "B", seed=5, track_m=2.65)
    np.testing.assert_array_equal(left.elevation, road.profile(3000.0, 0.1, "B", seed=5).elevation)
    assert right.elevation.var() == pytest.approx(left.elevation.var(), rel=0.2)
    from scipy.signal import coherence

    f, coh = coherence(left.elevation, right.elevation, fs=10.0, nperseg=2**12)
    lo = (f > 0.03) & (f < 0.08)
    hi = (f > 1.0) & (f < 2.0)
    assert coh[lo].mean() > 0.5 > coh[hi].mean()
    same_l, same_r = road.two_tracks(100.0, 0.1, "B", seed=1, coherence="identical")
    assert same_l is same_r


def test_iri_flat_is_zero():
    assert road.iri(np.zeros(2000), 0.1) == 0.0


def test_iri_sinusoid_matches_exact_steady_state():
    wavelength, amp, dx = 5.0, 0.004, 0.05
    x = np.arange(0.0, 4000.0, dx)
    y = amp * np.sin(2 * np.pi * x / wavelength)
    v = road.IRI_SPEED_M_S
    h = abs(road.golden_car_response(v / wavelength)[0])
    # mean of |A sin| is 2A/pi; slope = velocity / v; m/m -> m/km
    expected = 1000.0 * (2 / np.pi) * amp * h / v
    assert road.iri(y, dx, smooth=False) == pytest.approx(expected, rel=0.005)


def test_iri_grows_with_class_and_segments():
    values = [road.profile(2000.0, 0.05, c, seed=11).iri() for c in "ABCD"]
    assert all(b > a for a, b in zip(values, values[1:]))
    # the PSD quadruples per class, so IRI (an rms-like slope) doubles
    assert values[1] / values[0] == pytest.approx(2.0, rel=1e-6)
    seg = road.profile(1000.0, 0.05, "B", seed=2).iri(segment_length_m=100.0)
    assert seg.shape == (11,) and np.all(seg > 0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(length_m=-1.0, dx_m=0.1), "length_m"),
    (dict(length_m=100.0, dx_m=0.0), "dx_m"),
    (dict(length_m=100.0, dx_m=0.1, road_class="Z"), "road_class"),
    (dict(length_m=100.0, dx_m=0.1, n_max=10.0), "n_max"),
])
def test_profile_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        road.profile(**kwargs)


def test_iri_bad_input():
    with pytest.raises(ValueError, match="finite"):
        road.iri(np.array([0.0, np.nan, 0.0, 0.0]), 0.1)
