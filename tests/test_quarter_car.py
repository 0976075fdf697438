"""Quarter-car integrator against exact oracles (issue 2)."""

import numpy as np
import pytest

from models import quarter_car, road, vehicle
from models.control import STRATEGIES
from models.vehicle import QuarterCar

CAR = QuarterCar.from_paper()
DT = 1e-3


def sines(t, comps):
    return sum(a * np.sin(2 * np.pi * f * t + ph) for f, a, ph in comps)


COMPONENTS = [(0.7, 4e-3, 0.3), (1.1, 3e-3, 1.0), (2.3, 1.5e-3, 2.0), (4.4, 8e-4, 0.5),
              (7.9, 4e-4, 1.7), (13.0, 2e-4, 2.9)]


def test_passive_matches_transfer_function_steady_state():
    t = np.arange(0.0, 80.0, DT)
    res = quarter_car.simulate(CAR, "passive", sines(t, COMPONENTS), DT)
    hz1 = [vehicle.wheel_transfer(CAR, f) for f, _, _ in COMPONENTS]
    hz2 = [vehicle.body_transfer(CAR, f) for f, _, _ in COMPONENTS]
    force = sum(a * abs(CAR.k_tyre * (1 - h)) * np.sin(2 * np.pi * f * t + ph + np.angle(1 - h))
                for (f, a, ph), h in zip(COMPONENTS, hz1))
    acc = sum(-a * (2 * np.pi * f) ** 2 * abs(h) * np.sin(2 * np.pi * f * t + ph + np.angle(h))
              for (f, a, ph), h in zip(COMPONENTS, hz2))
    sel = t > 30.0  # transients (slowest: body mode, zeta 0.2, tau ~ 1 s) have died out
    for sim, exact in ((res.tyre_force_dynamic, force), (res.body_acceleration, acc)):
        rms_sim = np.sqrt(np.mean(sim[sel] ** 2))
        rms_exact = np.sqrt(np.mean(exact[sel] ** 2))
        assert rms_sim == pytest.approx(rms_exact, rel=0.01)
        # stronger than the issue asks: the waveform itself agrees
        assert np.sqrt(np.mean((sim[sel] - exact[sel]) ** 2)) < 1e-3 * rms_exact
    assert res.lift_offs == 0 and res.switches == 0


@pytest.mark.parametrize("strategy", STRATEGIES[1:])
def test_semi_active_with_degenerate_range_is_passive(strategy):
    car = CAR.with_damping(c_min=CAR.c_passive, c_max=CAR.c_passive)
    z = road.profile(300.0, 0.01, "C", seed=4)
    a = quarter_car.simulate_on_profile(car, "passive", z, 15.0, DT)
    b = quarter_car.simulate_on_profile(car, strategy, z, 15.0, DT)
    for name in ("body_displacement", "wheel_velocity", "body_acceleration",
                 "tyre_force_dynamic", "damping"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_at_rest_stays_at_rest():
    res = quarter_car.simulate(CAR, "improved-sh-gh-add", np.zeros(5000), DT)
    assert np.all(res.body_displacement == 0) and np.all(res.tyre_force_dynamic == 0)


def test_result_object_and_frame():
    z = road.profile(200.0, 0.02, "B", seed=1)
    res = quarter_car.simulate_on_profile(CAR, "sh-add", z, 60 / 3.6, DT)
    df = res.to_frame()
    assert list(df.columns)[:2] == ["time_s", "body_displacement_m"]
    assert len(df) == res.t.size
    s = res.summary()
    assert s["rms_tyre_force_dynamic_n"] > 0 and 0 < s["dlc"] < 1
    assert res.switches > 0 and set(np.unique(res.damping)) <= {CAR.c_min, CAR.c_max}


def test_lift_off_clamps_tyre_force():
    t = np.arange(0.0, 3.0, DT)
    bump = np.where((t > 1.0) & (t < 1.02), 0.15, 0.0)  # a 15 cm step up and down
    res = quarter_car.simulate(CAR, "passive", bump, DT)
    assert res.lift_offs >= 1
    assert res.tyre_force_dynamic.min() == pytest.approx(-CAR.static_tyre_load)


def test_damper_lag_smooths_command():
    z = road.profile(200.0, 0.02, "B", seed=1)
    res = quarter_car.simulate_on_profile(CAR, "sh", z, 15.0, DT, damper_time_constant_s=0.01)
    inner = (res.damping > CAR.c_min + 1) & (res.damping < CAR.c_max - 1)
    assert inner.mean() > 0.1  # intermediate values exist while the valve moves


def test_sample_rate_holds_command():
    z = road.profile(100.0, 0.01, "B", seed=1)
    res = quarter_car.simulate_on_profile(CAR, "sh", z, 10.0, DT, sample_rate_hz=100.0)
    changes = np.flatnonzero(np.diff(res.damping)) + 1
    assert np.all(changes % 10 == 0)


@pytest.mark.parametrize("call, match", [
    (lambda: quarter_car.simulate(CAR, "passive", [0.0, np.nan, 0.0], DT), "road_z.*sample 1"),
    (lambda: quarter_car.simulate(CAR, "bogus", np.zeros(10), DT), "strategy must be one of"),
    (lambda: quarter_car.simulate(CAR, "sh", np.zeros(10), 0.0), "dt must be > 0"),
    (lambda: quarter_car.simulate(CAR, "sh", np.zeros(10), -1e-3), "dt must be > 0"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_unknown_option_is_type_error():
    with pytest.raises(TypeError, match="sample_rate"):
        quarter_car.simulate(CAR, "sh", np.zeros(10), DT, sample_rate=5)
