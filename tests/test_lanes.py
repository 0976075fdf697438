"""Several strategies over one trip in the lanes of one kernel (models.batch, issue 15): each
lane's run equals the run of that strategy alone (models.train.simulate, the route's
configuration), value for value, and the pipeline's runs equal run_vehicle's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from models import batch, control, road, train
from models.control import LawParams
from pipeline import assess
from pipeline.config import load_route

from .conftest import DEMO

DT = 1e-3
EVERY = 5


def _stop_and_go() -> train.KnotTrajectory:
    """0.5 s samples (as SUMO's) of a trip: drive off, cruise, brake to a stop, stand 12 s,
    drive off again."""
    t = np.arange(0.0, 40.0 + 1e-9, 0.5)
    v = np.interp(t, [0, 6, 12, 18, 30, 36, 40], [0, 13, 13, 0, 0, 11, 11])
    v[(t >= 18) & (t <= 30)] = 0.0
    x = 35.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.5)])
    a = np.gradient(v, 0.5)
    a[v == 0.0] = 0.0
    return train.KnotTrajectory.from_frame(pd.DataFrame(
        {"time_s": t, "chainage_m": x, "speed_m_s": v, "accel_m_s2": a}), DT)


@pytest.fixture(scope="module")
def setting():
    p = train.TrainParams.from_paper()
    traj = _stop_and_go()
    left, right = road.two_tracks(500.0, 0.05, "C", seed=7)
    grid = train.LoadGrid(length_m=450.0, cell_m=0.5, segments=((0.0, 150.0), (150.0, 450.0)))
    return p, left, right, traj, grid


def _alone(setting, strategy, law_params=None):
    p, left, right, traj, grid = setting
    return train.simulate(p, strategy, left, right, traj, DT, output_every=EVERY,
                          load_grid=grid, series=False, integrator="ab2", hold_at_rest=True,
                          law_params=law_params)


def _assert_same(a: train.TrainResult, b: train.TrainResult) -> None:
    assert a.strategy == b.strategy
    for f in ("t", "chainage", "speed", "accel", "floor_acceleration", "switches", "lift_offs",
              "samples_off_road", "static_wheel_load"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    for f in ("cell_distance_m", "cell_force_distance_n_m", "cell_speed_distance_m2_s",
              "segment_distance_m", "segment_force2_distance_n2_m", "segment_max_force_n"):
        np.testing.assert_array_equal(getattr(a.load_sums, f), getattr(b.load_sums, f),
                                      err_msg=f)
    assert a.constraint_drift_m == b.constraint_drift_m
    assert a.constraint_drift_velocity_m_s == b.constraint_drift_velocity_m_s
    assert a.params == b.params


def test_every_strategy_in_lanes_equals_its_run_alone(setting):
    """Nine strategies and a tenth run with other law parameters: a group of eight lanes, the
    remainder (two, fewer than MIN_GROUP) alone; the trip stands, so lanes are held at rest
    at different steps."""
    p, left, right, traj, grid = setting
    strategies = list(control.STRATEGIES) + ["sh-add"]
    lps = [None] * len(control.STRATEGIES) + [LawParams(c_min=2.0 * p.c_min, b2=3.0)]
    assert len(strategies) // batch.LANES == 1 and len(strategies) % batch.LANES < batch.MIN_GROUP
    res = train.simulate_lanes(p, strategies, left, right, traj, DT, output_every=EVERY,
                               load_grid=grid, hold_at_rest=True, law_params=lps)
    assert [r.strategy for r in res] == strategies
    for s, lp, r in zip(strategies, lps, res):
        _assert_same(_alone(setting, s, lp), r)
    assert res[-1].switches_total != res[4].switches_total  # the law parameters were applied


def test_a_padded_group_and_law_parameters_per_lane(setting):
    """Five runs (a group padded with copies of its first), each with its own damper range,
    thresholds or mixed-law weight and gain: every lane as its run alone."""
    p, left, right, traj, grid = setting
    strategies = ["improved-sh-gh-add", "mixed-sh-gh", "gh-add", "improved-sh-gh-add",
                  "clipped-hybrid"]
    lps = [LawParams(c_max=0.8 * p.c_max, b1=20.0), LawParams(u=0.6, gain=0.5 * p.c_max),
           None, LawParams(b1=40.0, b2=2.0), LawParams(c_passive=0.5 * p.c_passive)]
    assert batch.MIN_GROUP <= len(strategies) < batch.LANES
    res = train.simulate_lanes(p, strategies, left, right, traj, DT, output_every=EVERY,
                               load_grid=grid, hold_at_rest=True, law_params=lps)
    for s, lp, r in zip(strategies, lps, res):
        _assert_same(_alone(setting, s, lp), r)
    assert res[0].switches_total != res[3].switches_total


def test_lanes_without_hold_and_with_arrays_per_step(setting):
    """The steps given as arrays (a Trajectory), no hold at rest, a damper lag and a dwell."""
    p, left, right, traj, grid = setting
    t = np.arange(0.0, 20.0, DT)
    v = np.interp(t, [0, 5, 20], [0, 12, 12])
    x = 35.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    steps = train.Trajectory(t, x, v, np.gradient(v, DT))
    strategies = ["sh", "gh", "add", "sh-add", "gh-add", "improved-sh-gh-add"]
    opts = {"damper_time_constant_s": 0.005, "min_dwell_s": 0.004}
    res = train.simulate_lanes(p, strategies, left, right, steps, DT, output_every=EVERY,
                               load_grid=grid, **opts)
    for s, r in zip(strategies, res):
        ref = train.simulate(p, s, left, right, steps, DT, output_every=EVERY, load_grid=grid,
                             series=False, integrator="ab2", **opts)
        _assert_same(ref, r)


def test_damping_laws_equal_damping_law_corner_by_corner():
    rng = np.random.default_rng(3)
    n = 64
    cols = [rng.normal(0.0, 0.3, n), rng.normal(0.0, 0.3, n), rng.normal(0.0, 3.0, n),
            rng.normal(0.0, 30.0, n)]
    for c in cols:
        c[::7] = 0.0  # the laws' boundaries
    z2d, z1d, z2dd, z1dd = (c.reshape(2, -1) for c in cols)
    shape = z2d.shape
    cp = np.full(shape, 3000.0)
    lo = rng.uniform(500.0, 1500.0, shape)
    hi = rng.uniform(4000.0, 9000.0, shape)
    b1 = np.full(shape, 30.0)
    b2 = np.full(shape, 4.0)
    gain = np.full(shape, 6000.0)
    for code in range(len(control.LAWS)):
        out = np.zeros(shape)
        for row in range(shape[0]):
            control.damping_laws(code, row, z2d, z1d, z2dd, z1dd, cp, lo, hi, b1, b2, 0.3,
                                 gain, out)
        ref = np.array([[control.damping_law(code, z2d[r, d], z1d[r, d], z2dd[r, d],
                                             z1dd[r, d], cp[r, d], lo[r, d], hi[r, d],
                                             b1[r, d], b2[r, d], 0.3, gain[r, d])
                         for d in range(shape[1])] for r in range(shape[0])])
        np.testing.assert_array_equal(out, ref, err_msg=control.STRATEGIES[code])
    with pytest.raises(ValueError, match="unknown strategy code"):
        control.damping_laws(len(control.LAWS), 0, z2d, z1d, z2dd, z1dd, cp, lo, hi, b1, b2,
                             0.3, gain, np.zeros(shape))


def test_lanes_refuse_systems_that_differ_beyond_the_damper_laws(setting):
    p, left, right, traj, grid = setting
    tracks, x0, dx, nn = train._tracks(left, right)
    a = p.system().compile(9.81)
    b = dataclasses.replace(p, k_tyre=1.1 * p.k_tyre).system().compile(9.81)
    chain = np.linspace(35.0, 45.0, 100)
    with pytest.raises(ValueError, match="lane 1's system differs from lane 0's in 'ty_k'"):
        batch.run_lanes([a, b], [0, 0], tracks, x0, dx, nn, chain, np.zeros(100), DT, 1, 0.0,
                        0.3, 1000.0, 1)
    with pytest.raises(ValueError, match="one strategy code per lane"):
        batch.run_lanes(a, np.zeros((2, 12), dtype=int), tracks, x0, dx, nn, chain,
                        np.zeros(100), DT, 1, 0.0, 0.3, 1000.0, 1)
    with pytest.raises(ValueError, match="law_params: one per strategy"):
        train.simulate_lanes(p, ["sh", "gh"], left, right, traj, DT, law_params=[None])


def test_run_vehicles_equals_run_vehicle_per_strategy():
    """The pipeline's runs of a sample trip: the same dataset rows and path loads, whether
    each strategy runs alone (run_vehicle) or all together (run_vehicles)."""
    cfg = load_route(DEMO)
    t = np.arange(0.0, 60.0 + 1e-9, 0.5)
    v = np.interp(t, [0, 8, 30, 40, 48, 60], [0, 12, 12, 0, 0, 10])
    x = 10.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.5)])
    a = np.gradient(v, 0.5)
    frame = pd.DataFrame({"time_s": t, "chainage_m": x, "speed_m_s": v, "accel_m_s2": a})
    strategies = list(control.STRATEGIES)
    many = assess.run_vehicles(cfg, "weekday-am", strategies, 0, frame)
    for s, case in zip(strategies, many):
        one = assess.run_vehicle(cfg, "weekday-am", s, 0, frame)
        assert one["tag"] == case["tag"]
        for k in ("wheel_loads", "comfort", "spectra"):
            pd.testing.assert_frame_equal(one[k], case[k], check_exact=True)
        for f in ("force_n", "speed_m_s", "covered"):
            np.testing.assert_array_equal(getattr(one["path_loads"], f),
                                          getattr(case["path_loads"], f))
