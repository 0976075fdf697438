"""The train kernel's in-loop load sums (issue 15): equal to the sums of the stored series."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from models import road, train
from pipeline import damage
from pipeline.assess import segment_wheel_loads, segment_wheel_loads_from_sums
from pipeline.config import Segment

DT = 1e-3
EVERY = 5


def _segments(bounds):
    return [Segment(id=f"S{i}", chainage_start_m=a, chainage_end_m=b, slab_thickness_m=0.3,
                    stiffness_radius_m=0.5, b=1.0, cbr_class="80", road_class="B")
            for i, (a, b) in enumerate(bounds)]


@pytest.fixture(scope="module")
def runs():
    """A 12 s run that starts at rest, accelerates, brakes to a stop and stands (ds = 0)."""
    p = train.TrainParams.from_paper()
    length = 260.0
    left, right = road.two_tracks(length + 60.0, 0.05, "C", seed=3)
    t = np.arange(0.0, 14.0, DT)
    v = np.interp(t, [0, 4, 8, 11, 14], [0.0, 12.0, 12.0, 0.0, 0.0])
    x = 35.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    a = np.gradient(v, DT)
    traj = train.Trajectory(t, x, v, a)
    bounds = ((0.0, 40.0), (40.0, 95.0), (95.0, 170.0), (200.0, length))  # a gap on purpose
    grid = train.LoadGrid(length_m=length, cell_m=0.5, segments=bounds)
    full = train.simulate(p, "improved-sh-gh-add", left, right, traj, DT, output_every=EVERY,
                          load_grid=grid)
    lean = train.simulate(p, "improved-sh-gh-add", left, right, traj, DT, output_every=EVERY,
                          load_grid=grid, series=False)
    return full, lean, grid, _segments(bounds)


def test_cell_sums_equal_the_sums_of_the_stored_series(runs):
    full, _, grid, _ = runs
    ls = full.load_sums
    ref = damage.path_loads(full.wheel_chainage, full.tyre_force_dynamic, full.static_wheel_load,
                            full.speed, full.wheel_names, grid.length_m, grid.cell_m)
    got = damage.path_loads_from_sums(ls.cell_distance_m, ls.cell_force_distance_n_m,
                                      ls.cell_speed_distance_m2_s, full.static_wheel_load,
                                      full.wheel_names, grid.cell_m)
    assert ls.cell_distance_m.shape == (12, grid.n_cells) == ref.force_n.shape
    np.testing.assert_array_equal(got.coverage(), ref.coverage())
    assert ref.coverage().any(axis=1).all() and not ref.coverage().all()  # partly covered
    np.testing.assert_allclose(got.force_n, ref.force_n, rtol=1e-6)   # float32 outputs
    np.testing.assert_allclose(got.speeds(), ref.speeds(), rtol=1e-6, atol=1e-6)
    # an axle's two wheels share their chainage: their speed and coverage rows are kept once
    assert got.speed_m_s.shape == (6, grid.n_cells)
    assert got.speed_row == (0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5)
    # the raw sums against numpy's over the stored samples, to round-off
    wc, fd = full.wheel_chainage, full.tyre_force_dynamic
    for w in (0, 5, 11):
        ds = np.clip(np.diff(wc[w], append=wc[w, -1]), 0.0, None)
        idx = np.floor(wc[w] / grid.cell_m).astype(int)
        ok = (ds > 0) & (idx >= 0) & (idx < grid.n_cells)
        d = np.bincount(idx[ok], ds[ok], grid.n_cells)
        f = np.bincount(idx[ok], ds[ok] * (full.static_wheel_load[w] + fd[w, ok]), grid.n_cells)
        np.testing.assert_allclose(ls.cell_distance_m[w], d, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ls.cell_force_distance_n_m[w], f, rtol=1e-12, atol=1e-6)


def test_segment_sums_equal_the_segment_loads_of_the_stored_series(runs):
    full, _, _, segs = runs
    ls = full.load_sums
    ref = segment_wheel_loads(full.wheel_chainage, full.tyre_force_dynamic, full.wheel_names,
                              full.static_wheel_load, segs)
    got = segment_wheel_loads_from_sums(ls.segment_distance_m, ls.segment_force2_distance_n2_m,
                                        ls.segment_max_force_n, full.wheel_names,
                                        full.static_wheel_load, segs)
    assert len(ref) > 12 and set(ref.segment_id) == {"S0", "S1"}  # S2 under half, S3 not reached
    pd.testing.assert_frame_equal(got, ref, check_exact=False, rtol=1e-12)


def test_lean_run_keeps_only_floor_samples_with_identical_sums(runs):
    full, lean, _, _ = runs
    assert not lean.series and lean.tyre_force_dynamic.shape == (12, 0)
    assert lean.body_displacement.shape[1] == 0 and lean.damping.shape[1] == 0
    np.testing.assert_array_equal(lean.floor_acceleration, full.floor_acceleration)
    for k in ("cell_distance_m", "cell_force_distance_n_m", "cell_speed_distance_m2_s",
              "segment_distance_m", "segment_force2_distance_n2_m", "segment_max_force_n"):
        np.testing.assert_array_equal(getattr(lean.load_sums, k), getattr(full.load_sums, k))
    np.testing.assert_array_equal(lean.switches, full.switches)
    np.testing.assert_array_equal(lean.lift_offs, full.lift_offs)


def test_load_grid_checks_its_fields():
    with pytest.raises(ValueError, match="segments"):
        train.LoadGrid(100.0, 1.0, ((0.0, 50.0), (40.0, 100.0)))
    with pytest.raises(ValueError, match="length_m"):
        train.LoadGrid(0.0, 1.0)
    assert train.LoadGrid(10.0, 3.0).n_cells == 4
