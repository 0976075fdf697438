"""The damper as built (issue 14, part 1): a first-order lag whose step response is the
first-order solution, a minimum dwell that bounds the switching rate, the route's [control]
defaults, and lag 0 with no dwell reproducing the ideal damper exactly."""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pandas as pd
import pytest

from models import quarter_car, road, train
from models.control import ControllerOptions
from models.vehicle import QuarterCar
from pipeline import assess
from pipeline.config import ControlConfig, load_route

from .conftest import DEMO

CAR = QuarterCar.from_paper()
DT = 1e-3


def test_step_response_of_the_damper_is_first_order():
    """After a switch of the command (held for the dwell, so constant), the delivered damping is
    c(t) = c_cmd + (c_0 - c_cmd) exp(-t / tau) at every step: the force at a given damper
    velocity follows the first-order solution."""
    tau, dwell = 0.010, 0.050
    prof = road.profile(200.0, 0.05, "C", seed=4)
    r = quarter_car.simulate_on_profile(CAR, "sh", prof, 15.0, DT, 5.0,
                                        damper_time_constant_s=tau, min_dwell_s=dwell)
    c = r.damping
    levels = (CAR.c_min, CAR.c_max)
    start = np.flatnonzero(np.abs(np.diff(c)) > 0)[0] + 1   # first step of the first change
    c0 = c[start - 1]
    target = levels[1] if abs(c0 - levels[0]) < abs(c0 - levels[1]) else levels[0]
    n = int(round(dwell / DT))
    t = (np.arange(n) + 1) * DT
    expected = target + (c0 - target) * np.exp(-t / tau)
    np.testing.assert_allclose(c[start:start + n], expected, rtol=1e-12, atol=1e-9)
    assert abs(c[start + n - 1] - target) < 0.01 * abs(c0 - target)  # 5 tau: within 1 %


def test_minimum_dwell_bounds_the_switching_rate():
    prof = road.profile(400.0, 0.05, "B", seed=1)
    free = quarter_car.simulate_on_profile(CAR, "add", prof, 60 / 3.6, DT, 20.0)
    held = quarter_car.simulate_on_profile(CAR, "add", prof, 60 / 3.6, DT, 20.0,
                                           min_dwell_s=0.010)
    assert free.switches_per_second > 150          # the ideal ADD switches hundreds of times
    assert 0 < held.switches_per_second <= 100.0 + 1 / held.duration_s  # one per 10 ms at most
    assert ControllerOptions(min_dwell_s=0.010).dwell_steps(DT) == 10
    assert ControllerOptions().dwell_steps(DT) == 0


def test_route_control_defaults_and_round_trip(tmp_path):
    cfg = load_route(DEMO)
    assert cfg.control == ControlConfig(0.010, 0.010, 1000.0)
    assert cfg.control.options() == ControllerOptions(damper_time_constant_s=0.010,
                                                      min_dwell_s=0.010)
    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    toml.write_text(toml.read_text() + "\n[control]\ndamper_time_constant_s = 0.02\n"
                    "min_dwell_s = 0.0\n")
    got = load_route(route).control
    assert got == ControlConfig(0.02, 0.0, 1000.0)
    assert assess.prepare(route).parameters["control"] == {
        "damper_time_constant_s": 0.02, "min_dwell_s": 0.0, "sample_rate_hz": 1000.0,
        "laws": []}


def _trajectory(seconds: float = 30.0) -> pd.DataFrame:
    t = np.arange(0.0, seconds, 0.5)
    v = np.minimum(1.0 * t, 12.0)
    x = np.concatenate([[40.0], 40.0 + np.cumsum(0.5 * 0.5 * (v[1:] + v[:-1]))])
    a = np.gradient(v, t)
    return pd.DataFrame({"time_s": t, "chainage_m": x, "speed_m_s": v, "accel_m_s2": a})


def test_lag_zero_and_no_dwell_reproduce_the_ideal_damper_exactly():
    cfg = load_route(DEMO)
    ideal = dataclasses.replace(cfg, control=ControlConfig(0.0, 0.0, 1000.0))
    traj = _trajectory(75.0)  # 40 m to about 880 m: segment S01 whole
    got = assess.run_vehicle(ideal, "p", "improved-sh-gh-add", 0, traj)
    # the same run through the model with the paper's ideal damper (no controller options)
    params = cfg.vehicle.train_params()
    left, right = assess.route_road(cfg, track_m=params.track_m)
    res = train.simulate(params, "improved-sh-gh-add", left, right,
                         train.Trajectory.from_frame(traj, assess.VEHICLE_DT_S),
                         assess.VEHICLE_DT_S, output_every=assess.OUTPUT_EVERY,
                         integrator=assess.VEHICLE_INTEGRATOR,
                         hold_at_rest=assess.VEHICLE_HOLD_AT_REST)
    wl = assess.segment_wheel_loads(res.wheel_chainage, res.tyre_force_dynamic, res.wheel_names,
                                    res.static_wheel_load, cfg.segments)
    assert len(wl) > 0
    # the route run sums its loads in the kernel's loop, this in numpy: equal to round-off
    np.testing.assert_allclose(got["wheel_loads"]["rms_dynamic_load_kn"].to_numpy(),
                               wl["rms_dynamic_load_kn"].to_numpy(), rtol=1e-12)
    assert got["comfort"]["switches_per_s"].iloc[0] == pytest.approx(res.switches_per_second)
    # and the route default (10 ms lag, 10 ms dwell) is a different damper
    real = assess.run_vehicle(cfg, "p", "improved-sh-gh-add", 0, traj)
    assert real["comfort"]["switches_per_s"].iloc[0] < got["comfort"]["switches_per_s"].iloc[0]
    assert not np.array_equal(real["wheel_loads"]["rms_dynamic_load_kn"].to_numpy(),
                              wl["rms_dynamic_load_kn"].to_numpy())
    assert math.isfinite(real["comfort"]["switches_per_s"].iloc[0])
