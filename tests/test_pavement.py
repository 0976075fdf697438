"""Tests of models.pavement against the paper's Tables 7-9 and hand-computed oracles."""

import math
from dataclasses import FrozenInstanceError, asdict, replace

import numpy as np
import pytest

from models.pavement import (
    LIMITATIONS,
    PavementModel,
    accumulate_deformation_mm,
    axle_stress_kpa,
    cbr_b,
    deformation_from_load_mm,
    dlc,
    equivalent_passes,
    fourth_power_dynamic_factor,
    fourth_power_esal,
    mean_axle_dynamic_load_kn,
    passes_over_horizons,
    permanent_deformation_mm,
)

PAPER = PavementModel.from_paper()
STATIC_AXLE_LOAD_KN = 98.85  # P_s of the Table 9 reproduction (physics notes 5)

# Paper Table 7: rms tyre dynamic load [N] as [[right front, left front], [right rear, left rear]].
TABLE7_N = {
    "Passive": [[6130.37, 5986.38], [4212.19, 4286.77]],
    "SH-ADD": [[5189.49, 5124.45], [3993.22, 4010.30]],
    "GH-ADD": [[5334.68, 5252.87], [4269.64, 4307.22]],
    "Mixed SH-GH": [[5007.03, 4927.51], [3953.55, 3973.28]],
    "Improved SH-GH-ADD": [[4669.01, 4597.94], [3512.42, 3537.48]],
}
# Paper Table 8 horizons and Table 9 permanent deformation [mm] at 1, 5, 10 years.
TABLE8_PASSES = (105120, 525600, 1051200)
TABLE9_MM = {
    "Passive": (3.98, 14.74, 25.90),
    "SH-ADD": (3.87, 14.32, 25.16),
    "GH-ADD": (3.91, 14.47, 25.43),
    "Mixed SH-GH": (3.85, 14.24, 25.01),
    "Improved SH-GH-ADD": (3.77, 13.96, 24.53),
}
# Paper Table 9 "Increase percentage" (the same in each year, since N^0.813 cancels).
TABLE9_PERCENT = {"SH-ADD": 2.86, "GH-ADD": 1.81, "Mixed SH-GH": 4.62, "Improved SH-GH-ADD": 5.28}


def test_from_paper_coefficients():
    m = PavementModel.from_paper()
    assert (m.a, m.m, m.n, m.r_m, m.h_m, m.b) == (0.00180, 0.490, 0.881, 0.5, 0.52, 0.01)
    assert (m.k_deformation, m.n_exponent) == (18e-6, 0.813)
    assert m.stress_range_kpa == (20.0, 150.0) and m.deformation_range_mm == (1.0, 21.0)
    assert asdict(m)["h_m"] == 0.52  # coefficients can be recorded with results
    with pytest.raises(FrozenInstanceError):
        m.b = 0.02
    assert len(LIMITATIONS) >= 3


@pytest.mark.parametrize(
    ("cbr", "b"),
    [
        ("80", 0.01),
        ("45", 0.017),
        ("25", 0.017),
        ("10", 0.025),
        ("7", 0.025),
        (80, 0.01),
        (45.0, 0.017),
        ("7%", 0.025),
        (" 10 ", 0.025),
    ],
)
def test_cbr_b(cbr, b):
    assert cbr_b(cbr) == b
    assert PAPER.with_cbr(cbr).b == b


def test_table7_dynamic_load_passive():
    # ((6130.37 + 5986.38) + (4212.19 + 4286.77)) / 2 / 1000 = 10.307855 kN (notes: 10.31 kN)
    p_d = mean_axle_dynamic_load_kn(TABLE7_N["Passive"])
    assert p_d == pytest.approx(10.307855, abs=1e-9)
    all_p_d = mean_axle_dynamic_load_kn(np.array(list(TABLE7_N.values())))
    assert all_p_d.shape == (5,)


def test_axle_stress_paper_operating_point():
    # 0.0018 * 0.5^0.49 * 109.157855^0.881 / 0.52^2 * 1000 = 296.0 kPa
    s = axle_stress_kpa(STATIC_AXLE_LOAD_KN + 10.307855, PAPER)
    assert s == pytest.approx(295.997, abs=1e-3)
    np.testing.assert_allclose(
        axle_stress_kpa(np.array([50.0, 100.0]), PAPER),
        [axle_stress_kpa(50.0, PAPER), axle_stress_kpa(100.0, PAPER)],
    )


def test_table8_pass_counts():
    np.testing.assert_array_equal(passes_over_horizons(288, [1, 5, 10]), TABLE8_PASSES)
    assert passes_over_horizons(288, 1 / 365) == pytest.approx(288)
    # growth: geometric series of yearly traffic
    assert passes_over_horizons(100, 2, days_per_year=300, annual_growth=0.1) == pytest.approx(
        100 * 300 * (1 + 1.1)
    )


@pytest.mark.parametrize("strategy", list(TABLE9_MM))
@pytest.mark.parametrize("year_index", [0, 1, 2])
def test_table9_deformation_from_eq8(strategy, year_index):
    # Eq 8 with P_s = 98.85 kN and P_d = mean over axles of the summed wheel rms (Table 7).
    # All 15 values reproduce to the table's 0.01 mm; the worst is 0.005 mm (Mixed, 10 years).
    p_d = mean_axle_dynamic_load_kn(TABLE7_N[strategy])
    value = deformation_from_load_mm(TABLE8_PASSES[year_index], STATIC_AXLE_LOAD_KN, p_d, PAPER)
    assert value == pytest.approx(TABLE9_MM[strategy][year_index], abs=0.01)


def _table9_percent(strategy):
    d = [
        deformation_from_load_mm(
            1e6, STATIC_AXLE_LOAD_KN, mean_axle_dynamic_load_kn(TABLE7_N[s]), PAPER
        )
        for s in ("Passive", strategy)
    ]
    return 100 * (d[0] - d[1]) / d[0]


@pytest.mark.parametrize("strategy", ["SH-ADD", "GH-ADD", "Improved SH-GH-ADD"])
def test_table9_increase_percentage(strategy):
    # Printed to 0.01 %; the Improved value is 5.285 %, so allow 0.01 percentage point + rounding.
    assert _table9_percent(strategy) == pytest.approx(TABLE9_PERCENT[strategy], abs=0.011)


def test_table9_mixed_percentage_is_inconsistent_in_the_paper():
    # Paper prints 4.62 % for Mixed SH-GH; its own deformations give (25.90 - 25.01) / 25.90 =
    # 3.44 % (and eq 8 gives 3.42 %). The deformations are right, the percentage is not.
    assert _table9_percent("Mixed SH-GH") == pytest.approx(3.42, abs=0.01)
    assert 100 * (25.90 - 25.01) / 25.90 == pytest.approx(3.44, abs=0.01)
    assert abs(_table9_percent("Mixed SH-GH") - TABLE9_PERCENT["Mixed SH-GH"]) > 1.0


def test_deformation_scalars_arrays_and_zero_passes():
    assert permanent_deformation_mm(0, 100.0, PAPER) == 0.0
    d = permanent_deformation_mm(np.array([1e5, 1e6]), 100.0, PAPER)
    assert d.shape == (2,)
    assert d[1] / d[0] == pytest.approx(10**0.813)
    assert isinstance(permanent_deformation_mm(1e5, 100.0, PAPER), float)


def test_equivalent_passes_inverts_eq5():
    d = permanent_deformation_mm(12345.0, 80.0, PAPER)
    assert equivalent_passes(d, 80.0, PAPER) == pytest.approx(12345.0, rel=1e-12)
    assert equivalent_passes(0.0, 80.0, PAPER) == 0.0


# --- strain hardening -----------------------------------------------------------------------------


def test_two_blocks_at_one_level_equal_one_block_of_their_sum():
    split = accumulate_deformation_mm([(3e5, 120.0), (7e5, 120.0)], PAPER)
    whole = accumulate_deformation_mm([(1e6, 120.0)], PAPER)
    assert split.delta_p_mm == pytest.approx(whole.delta_p_mm, rel=1e-12)
    assert whole.delta_p_mm == pytest.approx(permanent_deformation_mm(1e6, 120.0, PAPER))
    assert split.equivalent_passes == pytest.approx((0.0, 3e5), rel=1e-12)


def test_two_levels_against_hand_computed_value_in_both_orders():
    # B = 0.01, k = 18e-6, n = 0.813; blocks (1e5 passes, 100 kPa) then (1e5 passes, 50 kPa).
    #   g1 = 18e-6 (e^1.0 - 1) = 3.0929e-5 mm; g2 = 18e-6 (e^0.5 - 1) = 1.1677e-5 mm
    #   after block 1: d1 = g1 (1e5)^0.813 = 0.35923 mm
    #   N_eq at 50 kPa: (d1 / g2)^(1/0.813) = 331 390 passes
    #   after block 2: g2 (331 390 + 1e5)^0.813 = 0.44512 mm
    # Eq 5 is separable, so the reverse order gives the same final value (but not the same
    # intermediate one: 50 kPa first gives g2 (1e5)^0.813 = 0.13562 mm).
    forward = accumulate_deformation_mm([(1e5, 100.0), (1e5, 50.0)], PAPER)
    reverse = accumulate_deformation_mm([(1e5, 50.0), (1e5, 100.0)], PAPER)
    assert forward.delta_p_after_block_mm[0] == pytest.approx(0.35923, abs=1e-5)
    assert forward.equivalent_passes[1] == pytest.approx(331390, rel=1e-5)
    assert forward.delta_p_mm == pytest.approx(0.44512, abs=1e-5)
    assert reverse.delta_p_mm == pytest.approx(0.44512, abs=1e-5)
    assert reverse.delta_p_after_block_mm[0] == pytest.approx(0.13562, abs=1e-5)
    # strain hardening gives less than adding the two blocks' deformations from zero
    assert forward.delta_p_mm < 0.35923 + 0.13562


# --- validity checks ------------------------------------------------------------------------------


def test_paper_operating_point_is_flagged_outside_calibration():
    stress = axle_stress_kpa(STATIC_AXLE_LOAD_KN + 10.307855, PAPER)  # 296 kPa > 150 kPa
    result = accumulate_deformation_mm([(TABLE8_PASSES[2], stress)], PAPER)
    assert result.delta_p_mm == pytest.approx(25.90, abs=0.01)  # and > 21 mm
    assert result.stress_in_range == (False,)
    assert not result.deformation_in_range
    assert not result.valid
    assert any("296" in m and "20-150 kPa" in m for m in result.messages)
    assert any("25.9" in m and "1-21 mm" in m for m in result.messages)
    assert result.model is PAPER


def test_in_range_case_is_valid():
    result = accumulate_deformation_mm([(2e6, 140.0)], PAPER)
    assert 1.0 <= result.delta_p_mm <= 21.0
    assert result.valid and result.messages == ()


# --- secondary indicators -------------------------------------------------------------------------


def test_dlc_and_fourth_power():
    assert dlc(10.307855, STATIC_AXLE_LOAD_KN) == pytest.approx(0.10428, abs=1e-5)
    assert fourth_power_esal(100.0, 100.0, 288) == pytest.approx(288)
    np.testing.assert_allclose(
        fourth_power_esal(np.array([50.0, 200.0]), 100.0, 10), [0.625, 160.0]
    )
    assert fourth_power_dynamic_factor(0.0) == 1.0
    # E[(1 + X)^4] for X ~ N(0, 0.2^2) = 1 + 6 (0.04) + 3 (0.0016)
    assert fourth_power_dynamic_factor(0.2) == pytest.approx(1.2448)
    rng = np.random.default_rng(3)
    sample = np.mean((1 + 0.2 * rng.standard_normal(400_000)) ** 4)
    assert sample == pytest.approx(1.2448, rel=5e-3)


# --- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize("h", [0.0, -0.52])
def test_non_positive_thickness_raises(h):
    with pytest.raises(ValueError, match=r"PavementModel\.h_m must be a positive.*" + str(h)):
        replace(PAPER, h_m=h)


@pytest.mark.parametrize("cbr", ["50", 50, "CBR80", None, True, 7.5])
def test_unknown_cbr_class_raises(cbr):
    with pytest.raises(
        ValueError, match=r"cbr_class must be one of \['80', '45', '25', '10', '7'\]"
    ):
        cbr_b(cbr)


def test_cbr_class_must_match_b():
    with pytest.raises(ValueError, match=r"cbr_class='80' requires b=0.01"):
        replace(PAPER, b=0.02)
    assert replace(PAPER, b=0.02, cbr_class=None).b == 0.02


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: permanent_deformation_mm(-1, 100.0, PAPER),
            r"passes must be >= 0, got minimum -1",
        ),
        (lambda: permanent_deformation_mm(1, -5.0, PAPER), "stress_kpa must be >= 0"),
        (lambda: axle_stress_kpa(-10.0, PAPER), "load_kn must be >= 0"),
        (lambda: accumulate_deformation_mm([(-5, 100.0)], PAPER), r"blocks\[0\] passes"),
        (lambda: accumulate_deformation_mm([(5, 100.0), (5, -1)], PAPER), r"blocks\[1\] stress"),
        (lambda: accumulate_deformation_mm([], PAPER), "at least one"),
        (lambda: passes_over_horizons(-288, 1), "passes_per_day"),
        (lambda: passes_over_horizons(288, -1), "years"),
        (lambda: passes_over_horizons(288, 1, annual_growth=-1.0), "annual_growth"),
        (lambda: dlc(1.0, 0.0), "static_load must be > 0"),
        (lambda: fourth_power_esal(100.0, 0.0, 1), "reference_load_kn"),
        (lambda: mean_axle_dynamic_load_kn([1.0, 2.0]), "n_axles"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_nan_propagates():
    assert math.isnan(permanent_deformation_mm(float("nan"), 100.0, PAPER))
