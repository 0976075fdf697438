"""The train kernel evaluating the trajectory from SUMO's samples (models.train.KnotTrajectory,
issue 15): the same run, to the bit, as the trajectory resampled to every step beforehand, and
no array of the steps."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pandas as pd
import pytest

from models import multibody as mb
from models import road, train

DT = 1e-3


def _sumo_like(duration_s: float, seed: int = 0) -> pd.DataFrame:
    """A SUMO-like trajectory at 0.5 s: accelerate, cruise, brake to a stop, stand, go again."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 0.5)
    phase = (t % 60.0)
    v = np.where(phase < 10, 1.2 * phase, np.where(phase < 35, 12.0, np.where(
        phase < 45, 12.0 - 1.2 * (phase - 35), 0.0)))
    v = np.clip(v + np.where(v > 0.5, rng.normal(0, 0.2, t.size), 0.0), 0.0, None)
    x = 35.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.5)])
    a = np.concatenate([[0.0], np.diff(v) / 0.5])
    return pd.DataFrame({"time_s": t, "chainage_m": x, "speed_m_s": v, "accel_m_s2": a})


@pytest.fixture(scope="module")
def case():
    frame = _sumo_like(130.0, seed=4)
    length = float(frame["chainage_m"].iloc[-1]) + 10.0
    left, right = road.two_tracks(length + 60.0, 0.05, "C", seed=3)
    grid = train.LoadGrid(length_m=length, cell_m=0.5,
                          segments=((0.0, 300.0), (300.0, 700.0), (750.0, length)))
    return train.TrainParams.from_paper(), left, right, frame, grid


def _assert_same_result(a: train.TrainResult, b: train.TrainResult) -> None:
    for f in dataclasses.fields(train.TrainResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f.name
        elif isinstance(x, train.LoadSums):
            for g in dataclasses.fields(train.LoadSums):
                xv, yv = getattr(x, g.name), getattr(y, g.name)
                if isinstance(xv, np.ndarray):
                    assert np.array_equal(xv, yv), f"load_sums.{g.name}"
        else:
            assert x == y, f.name


@pytest.mark.parametrize("strategy, series, integrator, hold", [
    ("improved-sh-gh-add", False, "ab2", True),   # as the pipeline runs it
    ("improved-sh-gh-add", False, "rk2", True),
    ("improved-sh-gh-add", True, "rk4", False),
    ("passive", True, "rk2", True),
])
def test_the_run_is_the_resampled_trajectorys_to_the_bit(case, strategy, series, integrator,
                                                          hold):
    params, left, right, frame, grid = case
    runs = [train.simulate(params, strategy, left, right, kind.from_frame(frame, DT), DT,
                           output_every=5, load_grid=grid, series=series,
                           integrator=integrator, hold_at_rest=hold)
            for kind in (train.Trajectory, train.KnotTrajectory)]
    assert runs[0].t.size == (train.Trajectory.from_frame(frame, DT).t.size - 1) // 5 + 1
    assert runs[0].load_sums.segment_distance_m.sum() > 0
    _assert_same_result(*runs)


def test_resample_gives_the_values_the_kernel_evaluates(case):
    frame = case[3]
    got = train.KnotTrajectory.from_frame(frame, DT).resample()
    want = train.Trajectory.from_frame(frame, DT)
    for name in ("t", "chainage", "speed", "accel"):
        assert np.array_equal(getattr(got, name), getattr(want, name)), name
    assert train.KnotTrajectory.from_frame(frame, DT).n_steps == want.t.size


def test_a_step_other_than_the_trajectorys_is_the_run_at_that_step(case):
    params, left, right, frame, grid = case
    knots = train.KnotTrajectory.from_frame(frame, 2e-3)
    runs = [train.simulate(params, "improved-sh-gh-add", left, right, tr, 1e-3, output_every=5,
                           load_grid=grid, series=False)
            for tr in (knots, train.Trajectory.from_frame(frame, 1e-3))]
    _assert_same_result(*runs)


@pytest.mark.parametrize("edit, message", [
    (lambda f: f.drop(columns="speed_m_s"), "lacks column(s) speed_m_s"),
    (lambda f: f.assign(chainage_m=f["chainage_m"].where(f.index != 9, 0.0)),
     "chainage_m must not decrease; row 9"),
    (lambda f: f.assign(time_s=f["time_s"].where(f.index != 4, 1.0)), "time_s must increase; row 4"),
    (lambda f: f.assign(accel_m_s2=f["accel_m_s2"].where(f.index != 7, np.nan)),
     "accel_m_s2: row 7 is not finite"),
])
def test_bad_samples_get_the_messages_of_the_resampled_trajectory(case, edit, message):
    frame = edit(case[3].copy())
    for kind in (train.Trajectory, train.KnotTrajectory):
        with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
            kind.from_frame(frame, DT)


def test_the_kernel_takes_per_step_arrays_or_knots_not_both(case):
    params, left, right, frame, _ = case
    cp = params.system().compile(9.81)
    tracks, x0, dx, nn = train._tracks(left, right)
    knots = train.KnotTrajectory.from_frame(frame, DT).knots()
    full = train.Trajectory.from_frame(frame, DT)
    with pytest.raises(ValueError, match="not both"):
        mb.run(cp, 0, tracks, x0, dx, nn, full.chainage, full.accel, DT, 5, 0.0, 0.5, 1.0,
               knots=knots)
    with pytest.raises(ValueError, match="Knots.c must have shape"):
        dataclasses.replace(knots, c=knots.c[:, :-1])


def test_no_array_of_the_steps_is_made(case):
    # Twice the steps (half the step) with the same stored samples (twice output_every): the
    # resampled trajectory's four arrays of the steps double, the run from knots stays the same
    params, left, right, frame, grid = case

    def peak(kind, dt, every):
        kw = dict(output_every=every, load_grid=grid, series=False, sample_rate_hz=500.0)
        train.simulate(params, "passive", left, right, kind.from_frame(frame, dt), dt, **kw)
        tracemalloc.start()
        try:
            train.simulate(params, "passive", left, right, kind.from_frame(frame, dt), dt, **kw)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    step_array = 8 * train.KnotTrajectory.from_frame(frame, 1e-3).n_steps   # 1.04 MB
    resampled = peak(train.Trajectory, 0.5e-3, 10) - peak(train.Trajectory, 1e-3, 5)
    knots = peak(train.KnotTrajectory, 0.5e-3, 10) - peak(train.KnotTrajectory, 1e-3, 5)
    assert resampled > 4 * step_array
    assert abs(knots) < 0.05 * step_array
