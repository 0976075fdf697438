"""Vehicle parameters, invariant frequencies and the eight switching laws (issue 2)."""

import numpy as np
import pytest

from models import control, vehicle
from models.control import STRATEGIES, damping
from models.vehicle import QuarterCar

CAR = QuarterCar.from_paper()
B1, B2 = vehicle.switching_thresholds(CAR)
CMIN, CMAX = CAR.c_min, CAR.c_max


def test_strategy_names():
    assert STRATEGIES == ("passive", "sh", "gh", "add", "sh-add", "gh-add", "mixed-sh-gh",
                          "improved-sh-gh-add", "clipped-hybrid")
    with pytest.raises(ValueError, match="strategy must be one of .*'skyhook'"):
        control.strategy_code("skyhook")


def test_invariant_frequencies_of_paper_car():
    w = vehicle.invariant_frequencies(CAR)
    assert round(w["w1"], 3) == 1.078
    assert round(w["w3"], 3) == 4.543
    assert round(w["w4"], 3) == 2.151
    assert B1 == pytest.approx(2 * np.pi * w["w4"]) and B2 == pytest.approx(2 * np.pi * w["w1"])


def test_w1_w3_are_invariant_points_of_body_transfer():
    w = vehicle.invariant_frequencies(CAR)
    for key in ("w1", "w3"):
        gains = [abs(vehicle.body_transfer(CAR, w[key], c)) for c in (0.0, 3330.0, 3e4, 1e7)]
        np.testing.assert_allclose(gains, gains[0], rtol=1e-9)
    # away from them the gain does depend on c
    g = [abs(vehicle.body_transfer(CAR, 2.0, c)) for c in (3330.0, 3e4)]
    assert abs(g[0] - g[1]) > 0.01


def test_transfer_functions_static_gain_and_paper_form():
    assert vehicle.body_transfer(CAR, 0.0) == pytest.approx(1.0)
    assert vehicle.wheel_transfer(CAR, 0.0) == pytest.approx(1.0)
    # the printed eq 37 (no c kt s term) differs near wheel hop
    assert abs(vehicle.body_transfer(CAR, 4.0, paper_form=True)
               - vehicle.body_transfer(CAR, 4.0)) > 1e-3


def law(strategy, z2d, z1d, z2dd=0.0, z1dd=0.0):
    return damping(strategy, z2d, z1d, z2dd, z1dd, CAR)


def test_passive():
    assert law("passive", 1.0, -1.0, 5.0, 5.0) == CAR.c_passive


@pytest.mark.parametrize("z2d, z1d, expected", [
    (0.2, 0.1, CMAX),    # z2' = 0.2, v_d = 0.1: product > 0
    (0.2, 0.3, CMIN),    # v_d < 0
    (-0.2, -0.1, CMAX),  # both negative
    (0.0, 0.1, CMIN),    # product 0 -> c_min
])
def test_sky_hook_eq32(z2d, z1d, expected):
    assert law("sh", z2d, z1d) == expected


@pytest.mark.parametrize("z2d, z1d, expected", [
    (0.2, 0.1, CMIN),   # z1' v_d = 0.1*0.1 > 0
    (0.0, 0.1, CMAX),   # v_d = -0.1: z1' v_d < 0
    (0.3, -0.1, CMAX),  # v_d = 0.4, z1' < 0
])
def test_ground_hook_eq33(z2d, z1d, expected):
    assert law("gh", z2d, z1d) == expected


def test_add_body_eq34():
    assert law("add", 0.2, 0.1, z2dd=1.0) == CMAX
    assert law("add", 0.2, 0.1, z2dd=-1.0) == CMIN


def test_sh_add_eq36_selects_by_b2_squared():
    # |z2''| > b2 |z2'|: ADD branch; ADD says c_max (z2'' v_d > 0) while SH would say c_min
    z2d, z1d = -0.01, -0.02  # v_d = 0.01 > 0, z2' v_d < 0 -> SH gives c_min
    z2dd = 1.01 * B2 * 0.01
    assert law("sh-add", z2d, z1d, z2dd=z2dd) == CMAX
    z2dd = 0.99 * B2 * 0.01  # below the crossover: SH branch
    assert law("sh-add", z2d, z1d, z2dd=z2dd) == CMIN
    # with the printed b (not b^2) the branch would differ: b2 = 6.77 rad/s, b2^2 = 45.9
    z2dd = 0.5  # z2''^2 = 0.25 ; b2 z2'^2 = 6.8e-4 (ADD) ; b2^2 z2'^2 = 4.6e-3 (ADD)
    assert law("sh-add", z2d, z1d, z2dd=z2dd) == CMAX


def test_gh_add_eq40_selects_by_b1_squared():
    z2d, z1d = 0.0, 0.02  # v_d = -0.02; GH says c_max (z1' v_d < 0)
    # above the crossover |z1''| > b1 |z1'|: GH branch -> c_max even though wheel ADD says c_min
    assert law("gh-add", z2d, z1d, z1dd=-1.01 * B1 * 0.02) == CMAX
    # below it: wheel ADD (eq 41), z1'' v_d = (-)(-) > 0 -> c_min
    assert law("gh-add", z2d, z1d, z1dd=-0.99 * B1 * 0.02) == CMIN


def test_gh_add_wheel_add_branch_signs():
    z2d, z1d = 0.03, 0.02  # v_d = +0.01
    small = 0.5 * B1 * 0.02
    assert law("gh-add", z2d, z1d, z1dd=-small) == CMAX  # z1'' v_d < 0
    assert law("gh-add", z2d, z1d, z1dd=+small) == CMIN


def test_improved_eq45_picks_branch_by_wheel_acceleration():
    state = dict(z2d=-0.01, z1d=-0.02, z2dd=0.0)  # v_d = 0.01; SH: c_min; GH: z1' v_d < 0: c_max
    # wheel accelerating up: SH-ADD (here SH branch since z2''=0): c_min
    assert law("improved-sh-gh-add", **state, z1dd=+1.0) == law("sh-add", **state, z1dd=+1.0) == CMIN
    # wheel accelerating down: GH-ADD; |z1''| > b1 |z1'|: GH: c_max
    assert law("improved-sh-gh-add", **state, z1dd=-1.0) == law("gh-add", **state, z1dd=-1.0) == CMAX


def _branchy(strategy, z2d, z1d, z2dd, z1dd):
    """The mixed laws written as the paper's branches (eqs 36, 40, 45) over the single laws."""
    v_d = z2d - z1d

    def sh_add():
        if z2dd * z2dd - B2 * B2 * z2d * z2d >= 0.0:
            return control.add_body(z2dd, v_d, CMIN, CMAX)
        return control.sky_hook(z2d, v_d, CMIN, CMAX)

    def gh_add():
        if z1dd * z1dd - B1 * B1 * z1d * z1d >= 0.0:
            return control.ground_hook(z1d, v_d, CMIN, CMAX)
        return control.add_wheel(z1dd, v_d, CMIN, CMAX)

    if strategy == "sh-add":
        return sh_add()
    if strategy == "gh-add":
        return gh_add()
    return gh_add() if z1dd < 0.0 else sh_add()


def test_branch_free_mixed_laws_decide_as_the_equations_branches():
    # every sign and zero of each input, both sides of each crossover, and the crossovers
    # themselves (where the tests' >= decides), plus random states
    vals = (-0.3, -1e-3, -0.0, 0.0, 1e-3, 0.3)
    states = [(a, b, c, d) for a in vals for b in vals for c in vals for d in vals]
    for z2d, z1d in ((0.01, -0.02), (-0.01, 0.02)):
        for k in (0.99, 1.0, 1.01):
            states.append((z2d, z1d, k * B2 * abs(z2d), 0.0))
            states.append((z2d, z1d, 0.0, -k * B1 * abs(z1d)))
    rng = np.random.default_rng(7)
    states += [tuple(x) for x in rng.standard_normal((2000, 4)) * (0.05, 0.05, 2.0, 20.0)]
    for strategy in ("sh-add", "gh-add", "improved-sh-gh-add"):
        for z2d, z1d, z2dd, z1dd in states:
            got = law(strategy, z2d, z1d, z2dd=z2dd, z1dd=z1dd)
            assert got == _branchy(strategy, z2d, z1d, z2dd, z1dd), (strategy, z2d, z1d, z2dd,
                                                                     z1dd)


def test_mixed_sh_gh_eq35_ground_term_opposes_wheel_velocity():
    u, g = control.MIXED_WEIGHT, CAR.c_max
    z2d, z1d = 0.05, -0.05  # v_d = 0.1, both terms active
    expected = g * (u * z2d + (1 - u) * (-z1d)) / 0.1
    assert law("mixed-sh-gh", z2d, z1d) == pytest.approx(np.clip(expected, CMIN, CMAX))
    z2d, z1d = 0.005, -0.001  # v_d = 0.006: F/v_d = 3e4*(0.3*0.005+0.7*0.001)/0.006 = 11000
    assert law("mixed-sh-gh", z2d, z1d) == pytest.approx(11000.0)
    assert law("mixed-sh-gh", 0.1, 0.1) == CMIN  # v_d = 0


@pytest.mark.parametrize("field, value", [
    ("m_sprung", 0.0), ("m_unsprung", -1.0), ("k_tyre", 0.0), ("c_min", -5.0),
    ("k_suspension", float("nan")),
])
def test_quarter_car_validation_names_field(field, value):
    kw = dict(m_sprung=1.0, m_unsprung=1.0, k_suspension=1.0, k_tyre=1.0, c_passive=1.0,
              c_min=0.5, c_max=2.0)
    kw[field] = value
    with pytest.raises(ValueError, match=field):
        QuarterCar(**kw)


def test_c_min_above_c_max():
    with pytest.raises(ValueError, match="c_min .*c_max"):
        CAR.with_damping(c_min=5e4)


def test_controller_options_validation():
    with pytest.raises(ValueError, match="sample_rate_hz"):
        control.ControllerOptions(sample_rate_hz=0)
    with pytest.raises(ValueError, match="mixed_weight"):
        control.ControllerOptions(mixed_weight=1.5)
    with pytest.raises(ValueError, match="exceeds the integration rate"):
        control.ControllerOptions(sample_rate_hz=2000).hold_steps(1e-3)


# --- clipped hybrid (not the paper's) and per-law parameters --------------------------------

def test_clipped_hybrid_is_passive_at_zero_gain_and_clips_the_hybrid_force():
    lp = control.LawParams(gain=0.0)
    args = lp.resolve(CAR.c_passive, CMIN, CMAX, B1, B2, 0.3, CMAX)
    for z2d, z1d in ((0.2, -0.1), (-0.3, 0.05), (0.0, 0.4), (0.1, 0.1)):
        c = control.damping_law(control.strategy_code("clipped-hybrid"), z2d, z1d, 0.0, 0.0,
                                *args)
        assert c == CAR.c_passive
    # c v_d = c0 v_d + G (u z2' - (1 - u) z1'), then clipped
    G, u, c0 = 5000.0, 0.6, 8000.0
    z2d, z1d = 0.3, -0.1
    v = z2d - z1d
    want = c0 + G * (u * z2d - (1 - u) * z1d) / v
    assert CMIN < want < CMAX
    assert control.clipped_hybrid(z2d, z1d, v, c0, CMIN, CMAX, u, G) == pytest.approx(want)
    assert control.clipped_hybrid(z2d, z1d, v, c0, CMIN, CMAX, u, 1e7) == CMAX
    assert control.clipped_hybrid(z2d, 0.5, z2d - 0.5, c0, CMIN, CMAX, 1.0, 1e7) == CMIN
    assert control.clipped_hybrid(0.1, 0.1, 0.0, c0, CMIN, CMAX, u, G) == c0


def test_law_params_resolve_and_reject_bad_values():
    lp = control.LawParams(c_min=4000.0, b2=5.0)
    assert lp.given() == {"c_min": 4000.0, "b2": 5.0}
    assert lp.resolve(1.0, 2.0, 9000.0, 3.0, 4.0, 0.3, 7.0) == (1.0, 4000.0, 9000.0, 3.0, 5.0,
                                                               0.3, 7.0)
    with pytest.raises(ValueError, match="c_min .* above c_max"):
        control.LawParams(c_min=4000.0).resolve(1.0, 2.0, 3000.0, 3.0, 4.0, 0.3, 7.0)
    for bad, msg in ((dict(u=1.5), "u must be in"), (dict(b1=0.0), "b1 must be > 0"),
                     (dict(c_max=-1.0), "c_max must be a finite"),
                     (dict(c_min=5.0, c_max=4.0), "c_min .* exceeds"),
                     (dict(gain=float("nan")), "gain must be a finite")):
        with pytest.raises(ValueError, match=msg):
            control.LawParams(**bad)
    # every law's parameters are LawParams fields
    for row in control.LAWS:
        assert set(row.parameters) <= set(control.LAW_PARAMETERS), row.name
        assert row.parameters, row.name


def test_law_params_change_the_quarter_car_run_and_none_changes_nothing():
    from models import quarter_car as qc

    rng = np.random.default_rng(3)
    road = np.cumsum(rng.normal(0.0, 2e-4, 4000))
    base = qc.simulate(CAR, "sh-add", road, 1e-3)
    same = qc.simulate(CAR, "sh-add", road, 1e-3, law_params=control.LawParams())
    np.testing.assert_array_equal(base.tyre_force_dynamic, same.tyre_force_dynamic)
    explicit = qc.simulate(CAR, "sh-add", road, 1e-3,
                           law_params=control.LawParams(c_min=CMIN, c_max=CMAX, b2=B2))
    np.testing.assert_array_equal(base.tyre_force_dynamic, explicit.tyre_force_dynamic)
    other = qc.simulate(CAR, "sh-add", road, 1e-3,
                        law_params=control.LawParams(c_max=0.5 * CMAX, b2=0.3 * B2))
    assert not np.array_equal(base.tyre_force_dynamic, other.tyre_force_dynamic)
    assert other.damping.max() <= 0.5 * CMAX
