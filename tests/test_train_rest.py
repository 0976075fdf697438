"""The train held at rest (models.train.simulate(hold_at_rest=True), issue 15): a train that
stands still is not integrated once its state is at rest; what a route reads changes by about
1e-6 for the passive train, and within the switching laws' own sensitivity for the others."""

from __future__ import annotations

import numpy as np
import pytest

from models import road, train

DT = 1e-3
EVERY = 5


def _trajectory(stand_s: float, moving_after: bool = True):
    """Start at rest, accelerate, brake to a stop, stand ``stand_s``, drive off again."""
    t_stop = 11.0
    t_end = t_stop + stand_s + (8.0 if moving_after else 0.0)
    t = np.arange(0.0, t_end, DT)
    knots_t = [0, 4, 8, t_stop, t_stop + stand_s]
    knots_v = [0.0, 12.0, 12.0, 0.0, 0.0]
    if moving_after:
        knots_t += [t_stop + stand_s + 6.0, t_end]
        knots_v += [9.0, 9.0]
    v = np.interp(t, knots_t, knots_v)
    v[(t >= t_stop) & (t <= t_stop + stand_s)] = 0.0
    x = 35.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    a = np.gradient(v, DT)
    a[v == 0.0] = 0.0
    return train.Trajectory(t, x, v, a)


@pytest.fixture(scope="module")
def setting():
    p = train.TrainParams.from_paper()
    left, right = road.two_tracks(400.0, 0.05, "C", seed=5)
    grid = train.LoadGrid(length_m=330.0, cell_m=0.5, segments=((0.0, 120.0), (120.0, 330.0)))
    return p, left, right, grid


@pytest.fixture(params=["rk2", "ab2"])
def integrator(request):
    """The route's integrators (pipeline.assess.VEHICLE_INTEGRATOR and the one before it):
    over a hold, Adams-Bashforth 2 keeps its history (the state it describes is the held one,
    at rest) and goes on with it at the drive-off."""
    return request.param


def _pair(setting, strategy, traj, integrator, **kw):
    p, left, right, grid = setting
    args = (p, strategy, left, right, traj, DT)
    kw = dict(output_every=EVERY, load_grid=grid, integrator=integrator, **kw)
    return (train.simulate(*args, **kw), train.simulate(*args, hold_at_rest=True, **kw))


def _rms(x):
    return np.sqrt(np.mean(x ** 2, axis=-1))


def test_passive_train_held_at_rest_changes_results_by_its_tolerance(setting, integrator):
    """Held at rest with velocities below 1e-6 m/s, the passive train's outputs after the
    stand differ by a few 1e-6 (relative) from the integrated ones: what is left of the motion."""
    traj = _trajectory(25.0)
    free, held = _pair(setting, "passive", traj, integrator)
    # the hold took place: the state is exactly constant over most of the stand
    q = held.body_displacement
    constant = np.all(q[:, 1:] == q[:, :-1], axis=0)
    stand = (held.speed[1:] == 0.0)
    assert constant.sum() > 0.2 * stand.sum()  # the paper train settles in about 17 s
    assert not np.all(free.body_displacement[:, 1:] == free.body_displacement[:, :-1], axis=0).any()
    # what the route reads agrees to well below any figure it reports
    np.testing.assert_allclose(_rms(held.floor_acceleration), _rms(free.floor_acceleration),
                               rtol=1e-5)
    a, b = free.load_sums, held.load_sums
    np.testing.assert_allclose(b.segment_force2_distance_n2_m, a.segment_force2_distance_n2_m,
                               rtol=1e-5)
    np.testing.assert_allclose(b.cell_force_distance_n_m, a.cell_force_distance_n_m, rtol=1e-5)
    np.testing.assert_array_equal(b.cell_distance_m, a.cell_distance_m)
    # at rest, held against decaying: a residual mode of 1e-7 m on a tyre of ~1e6 N/m
    np.testing.assert_allclose(held.tyre_force_dynamic, free.tyre_force_dynamic, atol=1.0)
    assert np.max(np.abs(free.tyre_force_dynamic)) > 1e3  # the comparison means something


def test_no_hold_while_the_train_moves_or_before_it_settles(setting, integrator):
    """A run without a stand, and one whose stand is too short to settle, are the same with
    and without the hold, bit for bit."""
    for traj in (_trajectory(0.0), _trajectory(0.05)):
        free, held = _pair(setting, "improved-sh-gh-add", traj, integrator)
        np.testing.assert_array_equal(held.floor_acceleration, free.floor_acceleration)
        np.testing.assert_array_equal(held.load_sums.segment_force2_distance_n2_m,
                                      free.load_sums.segment_force2_distance_n2_m)
        np.testing.assert_array_equal(held.switches, free.switches)


def test_switching_law_held_at_rest_stays_within_its_own_sensitivity(setting, integrator):
    """Improved SH-GH-ADD: the hold changes rms values by less than a road 1e-12 m higher
    does, ten times over, or by less than half the integrator's own distance from RK4, and
    drops the switches of the valves at rest.

    The midpoint rule meets the first (found below 1e-6). Adams-Bashforth 2 flips a valve at
    0.3 s after the drive-off (the held state differs from the decaying one by its residual
    motion): its rms values move by 8e-4, against its 4.3e-3 from RK4 on this trip."""
    p, left, right, grid = setting
    traj = _trajectory(25.0)
    free, held = _pair(setting, "improved-sh-gh-add", traj, integrator)
    nudged = road.RoadProfile(left.chainage, left.elevation + 1e-12, left.road_class, left.seed,
                              left.n_min, left.n_max)
    other = train.simulate(p, "improved-sh-gh-add", nudged, right, traj, DT, output_every=EVERY,
                           load_grid=grid, integrator=integrator)
    noise = np.max(np.abs(_rms(other.floor_acceleration) / _rms(free.floor_acceleration) - 1))
    diff = np.max(np.abs(_rms(held.floor_acceleration) / _rms(free.floor_acceleration) - 1))
    rk4 = train.simulate(p, "improved-sh-gh-add", left, right, traj, DT, output_every=EVERY)
    own = np.max(np.abs(_rms(free.floor_acceleration) / _rms(rk4.floor_acceleration) - 1))
    assert diff < max(10 * noise, 1e-6, own / 2), (diff, noise, own)
    assert diff < 1e-2
    f2 = free.load_sums.segment_force2_distance_n2_m
    np.testing.assert_allclose(held.load_sums.segment_force2_distance_n2_m, f2, rtol=0.05)
    # the valves chatter on round-off velocities at rest; held, they do not
    assert held.switches.sum() < free.switches.sum()
    stand_end = 11.0 + 25.0
    late = (free.t > stand_end - 5.0) & (free.t < stand_end)
    assert np.all(np.abs(free.floor_acceleration[:, late]) < 1e-6)  # at rest indeed


@pytest.mark.parametrize("method", ["rk4", "rk2", "ab2"])
def test_the_step_that_comes_to_rest_is_integrated_in_full(setting, method):
    """The hold starts at the step after the one whose state is found at rest: that step
    still evaluates all its stages, so the held state is the one the integrator reaches
    without a hold, bit for bit (a hold decided within a step once skipped the Runge-Kutta
    rules' later stages and advanced with the previous step's slopes)."""
    p, left, right, _ = setting
    traj = _trajectory(25.0, moving_after=False)
    args = (p, "passive", left, right, traj, DT)
    free = train.simulate(*args, integrator=method)
    held = train.simulate(*args, integrator=method, hold_at_rest=True)
    q = held.body_displacement
    constant = np.flatnonzero(np.all(q[:, 1:] == q[:, :-1], axis=0))
    assert constant.size > 0  # the hold took place
    first = constant[0]       # the first held step's row holds the state the hold keeps
    np.testing.assert_array_equal(q[:, :first + 1], free.body_displacement[:, :first + 1])
    np.testing.assert_array_equal(held.wheel_displacement[:, :first + 1],
                                  free.wheel_displacement[:, :first + 1])
