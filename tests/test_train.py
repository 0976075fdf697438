"""The three-car articulated train (issue 4): statics, oracles, drift, braking, result object."""

import numpy as np
import pandas as pd
import pytest

from models import quarter_car, road, train
from models.control import STRATEGIES
from models.vehicle import G, QuarterCar, invariant_frequencies

DT = 1e-3
P3 = train.TrainParams.from_paper()
P1 = train.TrainParams.from_paper(n_cars=1)


def flat(length=2000.0, dx=0.1):
    x = np.arange(0.0, length, dx)
    return road.RoadProfile(chainage=x, elevation=np.zeros_like(x))


def corner_stiffness(p):
    """Spring and tyre in series: the static stiffness of one corner [N/m]."""
    return p.k_suspension * p.k_tyre / (p.k_suspension + p.k_tyre)


# --- statics -------------------------------------------------------------------------------

def test_geometry_of_the_paper_train():
    assert P3.length_m == pytest.approx(31.64, abs=1e-9)
    assert [c.m_sprung for c in P3.cars] == [18245.0, 18000.0, 18245.0]
    for c in P3.cars:
        assert c.wheelbase_m == pytest.approx(5.2)
        assert c.cg_from_front_m == pytest.approx(c.length_m / 2)
        assert c.i_pitch == pytest.approx(c.m_sprung * (c.length_m**2 + 3.4**2) / 12)
        assert c.i_roll == pytest.approx(c.m_sprung * (2.65**2 + 3.4**2) / 12)
    assert len(P3.wheel_names) == 12 and P3.wheel_names[0] == "car1.axle1.left"
    assert P3.wheel_names[3] == "car1.axle2.right"
    np.testing.assert_allclose(P3.wheel_offset_m[:4], [2.697, 2.697, 7.897, 7.897])
    np.testing.assert_allclose(P3.joint_offset_m, [10.594, 21.046])
    assert P3.floor_point_names[:2] == ("car1.front_aisle", "car1.rear_aisle")
    assert P3.quarter_car(0) == QuarterCar.from_paper()


def test_static_loads_sum_to_weight_and_joints_carry_the_geometric_share():
    st = train.statics(P3)
    assert st.wheel_load.sum() == pytest.approx(P3.weight, rel=1e-12)
    assert P3.total_mass == pytest.approx(2 * 18245 + 18000 + 3 * 7044)
    # Hand statics (docs/train_model.md): every corner has the same series stiffness, the
    # train is symmetric, so the middle car does not pitch and the two joints carry equal and
    # opposite forces J (up on the lead car). Compatibility of the lead car's rear end and the
    # middle car's front end, with k the series corner stiffness:
    #   (m_lead g - J) / 4k - J e^2 / (4k a^2) = (m_mid g + 2 J) / 4k
    #   => J = (m_lead - m_mid) g / (3 + (e/a)^2)
    # e = lead CG to joint, a = half wheelbase. The wheel masses hang on their own tyres and
    # load every corner alike, so they drop out.
    lead, mid = P3.cars[0], P3.cars[1]
    e, a = lead.length_m - lead.cg_from_front_m, lead.wheelbase_m / 2
    j = (lead.m_sprung - mid.m_sprung) * G / (3 + (e / a) ** 2)
    np.testing.assert_allclose(st.joint_force, [j, -j], rtol=1e-9)
    # lead car by levers: front and rear axle carry its weight minus J, J acting e behind CG
    w_lead = lead.mass * G
    axles = st.axle_load()
    assert axles[0].sum() == pytest.approx(w_lead - j, rel=1e-12)
    assert (axles[0, 0] - axles[0, 1]) * a == pytest.approx(j * e, rel=1e-9)
    # middle car: weight plus the two joint loads, equally on both axles
    assert axles[1, 0] == pytest.approx(axles[1, 1], rel=1e-12)
    assert axles[1].sum() == pytest.approx(mid.mass * G + 2 * j, rel=1e-12)
    # a free-standing car carries exactly its weight, a quarter per wheel
    st1 = train.statics(P1)
    np.testing.assert_allclose(st1.wheel_load, P1.quarter_car(0).static_tyre_load, rtol=1e-12)
    assert st1.joint_force.size == 0


def test_braking_shifts_load_by_m_a_h_over_wheelbase_for_one_car():
    # one car: exactly (m_s h_s + m_u r) a / L from rear to front axle (first moment of the
    # car's mass about the road; hub motors, no anti-dive geometry)
    car = P1.cars[0]
    shift = (train.statics(P1, -1.0).axle_load() - train.statics(P1).axle_load())[0]
    expected = (car.m_sprung * car.cg_height_m + car.m_unsprung * P1.tyre_radius_m) * 1.0 / 5.2
    assert shift[0] == pytest.approx(expected, rel=1e-9)
    assert shift[1] == pytest.approx(-expected, rel=1e-9)
    # the body-only formula m_s a h_s / L is 8 % lower: the wheels' own inertia adds
    assert car.m_sprung * 2.31 / 5.2 == pytest.approx(expected / 1.0893, rel=1e-3)


def test_braking_in_the_articulated_train_is_redistributed_by_the_joints():
    a_x = -1.0
    d = train.statics(P3, a_x).wheel_load - train.statics(P3).wheel_load
    dj = train.statics(P3, a_x).joint_force - train.statics(P3).joint_force
    # global balance: no load is created, and the ground reactions' moment balances the sum of
    # the cars' pitching moments (the joints are internal forces)
    assert abs(d.sum()) < 1e-6
    moments = sum(P3.pitch_moment_per_accel(i) * a_x for i in range(3))  # nose-up positive
    x_ahead = -P3.wheel_offset_m  # moment arm about the nose, ahead positive
    assert np.sum(d * x_ahead) == pytest.approx(-moments, rel=1e-9)
    # independent flexibility solution: each car a rigid beam on four corners of series
    # stiffness k; joint forces J1, J2 from the two compatibility conditions
    k = corner_stiffness(P3)
    cars = P3.cars
    e_rear = [c.length_m - c.cg_from_front_m for c in cars]
    e_front = [c.cg_from_front_m for c in cars]
    a = cars[0].wheelbase_m / 2

    def car_motion(f_up, m_up):
        return f_up / (4 * k), m_up / (4 * k * a * a)  # bounce [m], pitch [rad]

    def mismatch(j):
        j1, j2 = j
        m = [P3.pitch_moment_per_accel(i) * a_x for i in range(3)]
        z1, t1 = car_motion(j1, m[0] - e_rear[0] * j1)
        z2, t2 = car_motion(-j1 + j2, m[1] - e_front[1] * j1 - e_rear[1] * j2)
        z3, t3 = car_motion(-j2, m[2] - e_front[2] * j2)
        return np.array([(z1 - e_rear[0] * t1) - (z2 + e_front[1] * t2),
                         (z2 - e_rear[1] * t2) - (z3 + e_front[2] * t3)]), (z1, t1, z2, t2, z3, t3)

    r0 = mismatch((0.0, 0.0))[0]
    jac = np.column_stack([mismatch((1.0, 0.0))[0] - r0, mismatch((0.0, 1.0))[0] - r0])
    j = np.linalg.solve(jac, -r0)
    np.testing.assert_allclose(dj, j, rtol=1e-7)
    z1, t1, z2, t2, z3, t3 = mismatch(j)[1]
    axle = d.reshape(3, 2, 2).sum(axis=2)
    for i, (z, t) in enumerate(((z1, t1), (z2, t2), (z3, t3))):
        front = -2 * k * (z + a * t)
        rear = -2 * k * (z - a * t)
        np.testing.assert_allclose(axle[i], [front, rear], rtol=1e-7)
    # the lead car's front axle still gains load, but less than a free car would
    free = (cars[0].m_sprung * 2.31 + cars[0].m_unsprung * 0.534) / 5.2
    assert 0 < axle[0, 0] < free


def test_braking_simulation_settles_on_the_static_shift():
    traj = train.constant_accel(20.0, -1.0, 20.0, DT)  # stops at t = 20 s
    r = train.simulate(P3, "passive", flat(), flat(), traj, DT, output_every=10)
    expected = train.statics(P3, -1.0).wheel_load - train.statics(P3).wheel_load
    late = (r.t > 17.0) & (r.t < 19.9)
    got = r.tyre_force_dynamic[:, late].mean(axis=1)
    np.testing.assert_allclose(got, expected, rtol=0, atol=5e-3 * np.abs(expected).max())
    assert r.body_displacement[1, late].mean() < 0  # the lead car pitches nose down


# --- oracles -------------------------------------------------------------------------------

@pytest.mark.parametrize("strategy", STRATEGIES)
def test_one_car_on_one_road_is_four_quarter_cars(strategy):
    # lead car alone, the same road under all four wheels at the same chainage: symmetric, so
    # it moves in pure bounce and each corner is the quarter car of QuarterCar.from_paper()
    # with the same integrator conventions. The only difference is the order of floating-point
    # sums (four corners on one body), so agreement is at round-off (found ~1e-13).
    prof = road.profile(400.0, 0.05, "C", seed=3)
    traj = train.constant_speed(15.0, 20.0, DT)
    r = train.simulate(P1, strategy, prof, prof, traj, DT, wheel_delays=False)
    q = quarter_car.simulate(QuarterCar.from_paper(), strategy, prof.at(traj.chainage), DT)

    def rel(a, b):
        return np.abs(a - b).max() / np.abs(b).max()

    for w in range(4):
        assert rel(r.tyre_force_dynamic[w], q.tyre_force_dynamic) < 1e-6
        assert rel(r.wheel_displacement[w], q.wheel_displacement) < 1e-6
        assert rel(r.wheel_acceleration[w], q.wheel_acceleration) < 1e-6
        np.testing.assert_allclose(r.damping[w], q.damping, rtol=1e-6)
        assert r.switches[w] == q.switches
    assert rel(r.body_displacement[0], q.body_displacement) < 1e-6
    assert rel(r.body_acceleration[0], q.body_acceleration) < 1e-6
    assert rel(r.floor_acceleration[0], q.body_acceleration) < 1e-6
    # pure bounce: pitch and roll stay at round-off (the axle positions 5.297 -+ 2.6 m are not
    # exactly symmetric in binary)
    assert np.abs(r.body_displacement[1:3]).max() < 1e-12 * np.abs(q.body_displacement).max()
    assert r.lift_offs.sum() == 4 * q.lift_offs


@pytest.mark.parametrize("strategy", ["sh", "improved-sh-gh-add"])
def test_one_car_matches_quarter_cars_with_damper_lag_and_slow_controller(strategy):
    prof = road.profile(300.0, 0.05, "C", seed=5)
    traj = train.constant_speed(12.0, 15.0, DT)
    opts = dict(damper_time_constant_s=0.01, sample_rate_hz=250.0)
    r = train.simulate(P1, strategy, prof, prof, traj, DT, wheel_delays=False, **opts)
    q = quarter_car.simulate(QuarterCar.from_paper(), strategy, prof.at(traj.chainage), DT, **opts)
    scale = np.abs(q.tyre_force_dynamic).max()
    assert np.abs(r.tyre_force_dynamic - q.tyre_force_dynamic).max() < 1e-6 * scale
    np.testing.assert_allclose(r.damping, np.broadcast_to(q.damping, r.damping.shape), rtol=1e-6)
    assert r.switches.tolist() == [q.switches] * 4 and q.switches > 0


def sines(x, comps, v):
    return sum(a * np.sin(2 * np.pi * f / v * x + ph) for f, a, ph in comps)


LEFT = [(0.7, 4e-3, 0.3), (1.1, 3e-3, 1.0), (2.3, 1.5e-3, 2.0), (4.4, 8e-4, 0.5),
        (7.9, 4e-4, 1.7), (13.0, 2e-4, 2.9)]
RIGHT = [(0.7, 3e-3, 1.3), (1.1, 3e-3, 0.2), (2.3, 1.0e-3, 0.7), (4.4, 1e-3, 2.5),
         (7.9, 3e-4, 0.1), (13.0, 2e-4, 1.1)]


@pytest.mark.parametrize("integrator", ["rk4", "rk2", "ab2"])
def test_passive_train_matches_its_frequency_domain_steady_state(integrator):
    # two different sums of sinusoids on the left and right tracks, wheelbase delays on; the
    # exact steady state from the reduced linear system (frequency_response) is the oracle;
    # the midpoint rule is held to RK4's bounds, the route's Adams-Bashforth 2
    # (pipeline.assess.VEHICLE_INTEGRATOR) to bounds of its own (below)
    v, s0, dur = 10.0, 35.0, 40.0
    x = np.arange(0.0, s0 + v * dur + 5.0, v * DT)
    left = road.RoadProfile(chainage=x, elevation=sines(x, LEFT, v))
    right = road.RoadProfile(chainage=x, elevation=sines(x, RIGHT, v))
    traj = train.constant_speed(v, dur, DT, start_chainage_m=s0)
    r = train.simulate(P3, "passive", left, right, traj, DT, integrator=integrator)
    fr = train.frequency_response(P3, [c[0] for c in LEFT], v)
    t = r.t

    def steady(h):
        out = 0.0
        for i, f in enumerate(c[0] for c in LEFT):
            for k, comps in enumerate((LEFT, RIGHT)):
                _, a, ph = comps[i]
                psi = 2 * np.pi * f / v * s0 + ph
                out = out + a * np.imag(h[i, :, k][:, None] * np.exp(1j * (2 * np.pi * f * t + psi)))
        return out

    sel = t > 20.0  # slowest transient: pitch 0.66 Hz, zeta 0.14, tau 1.7 s
    for sim, h in ((r.tyre_force_dynamic, fr.tyre_force), (r.floor_acceleration, fr.floor_acceleration),
                   (r.body_displacement, fr.body_displacement)):
        ex = steady(h)
        rms_sim = np.sqrt(np.mean(sim[:, sel] ** 2, axis=1))
        rms_ex = np.sqrt(np.mean(ex[:, sel] ** 2, axis=1))
        np.testing.assert_allclose(rms_sim, rms_ex, rtol=0.01)
        # stronger: the waveforms agree to 1e-3 (found 1.5e-4: the road is linear between
        # steps inside the integrator, 13 Hz at 1 kHz)
        err = np.sqrt(np.mean((sim[:, sel] - ex[:, sel]) ** 2, axis=1))
        # the midpoint rule: rms within 2e-4 as RK4, waveforms 1.1e-3 (its phase error at 13 Hz);
        # Adams-Bashforth 2: rms within 4e-4, waveforms 2.8e-3 (a phase error of 2.8e-3 rad at
        # 13 Hz, 34 us: its error constant is 5/12 against the midpoint rule's 1/6)
        assert np.all(err < {"rk4": 1e-3, "rk2": 2e-3, "ab2": 4e-3}[integrator] * rms_ex)
        if integrator == "ab2":
            np.testing.assert_allclose(rms_sim, rms_ex, rtol=1e-3)
    assert r.lift_offs_total == 0 and r.samples_off_road.sum() == 0


@pytest.mark.parametrize("strategy", ["mixed-sh-gh", "clipped-hybrid"])
def test_adams_bashforth_corrects_its_history_to_the_damping_in_force(strategy):
    # laws whose damping changes at every controller sample: Adams-Bashforth 2 extrapolates
    # the previous step's accelerations, taken with the damping then; corrected to the damping
    # now in force, its rms tyre loads and floor accelerations stay within 0.7-1.5e-4 of a
    # 0.5 ms RK4 reference over these 30 s (RK4 at 1 ms: 4.8-5.5e-5); uncorrected they were up
    # to 5.0e-4 (mixed SH-GH, floor) and 5.5e-4 (clipped hybrid, tyre) off
    v, dur = 60 / 3.6, 30.0
    left, right = road.two_tracks(v * dur + 60.0, 0.05, "B", seed=1)
    ref = train.simulate(P3, strategy, left, right,
                         train.constant_speed(v, dur, DT / 2, start_chainage_m=35.0), DT / 2,
                         output_every=10)
    r = train.simulate(P3, strategy, left, right,
                       train.constant_speed(v, dur, DT, start_chainage_m=35.0), DT,
                       output_every=5, integrator="ab2")
    assert r.t.size == ref.t.size
    sel = ref.t >= 5.0

    def rms(x):
        return np.sqrt(np.mean(x[:, sel] ** 2, axis=1))

    for got, want in ((r.tyre_force_dynamic, ref.tyre_force_dynamic),
                      (r.floor_acceleration, ref.floor_acceleration)):
        np.testing.assert_allclose(rms(got), rms(want), rtol=3e-4)
    assert r.switches_total > 0


def test_constraint_drift_below_1e_9_m_over_600_s():
    v = 15.0
    left, right = road.two_tracks(v * 600 + 60.0, 0.1, "C", seed=11)
    traj = train.constant_speed(v, 600.0, DT, start_chainage_m=35.0)
    r = train.simulate(P3, "improved-sh-gh-add", left, right, traj, DT, output_every=1000)
    assert r.t.size == 601
    assert r.switches_total > 10_000
    assert r.constraint_drift_m < 1e-9
    assert r.constraint_drift_velocity_m_s < 1e-9


def test_modes_of_the_passive_train():
    m = train.modes(P3)
    assert len(m) == 19  # 9 body + 12 wheel coordinates - 2 joints
    assert len(set(m)) == 19 and m["car1.bounce"] > 0
    body = [n for n in m if n.split(".")[1] in ("bounce", "pitch", "roll")]
    wheels = [n for n in m if n.endswith(("hop", "tramp"))]
    assert len(body) == 7 and len(wheels) == 12
    assert all(0.5 < m[n] < 1.0 for n in body)
    assert all(4.0 < m[n] < 4.5 for n in wheels)
    assert np.all((m.damping_ratio > 0.05) & (m.damping_ratio < 0.3))
    # one free car: bounce and the all-wheels-in-phase hop are the quarter car's two modes
    m1 = train.modes(P1)
    qc = P1.quarter_car(0)
    mu, ms, k, kt, c = qc.m_unsprung, qc.m_sprung, qc.k_suspension, qc.k_tyre, qc.c_passive
    roots = np.roots([mu * ms, c * (mu + ms), k * (mu + ms) + kt * ms, c * kt, k * kt])
    fq = np.sort(np.abs(roots[roots.imag > 0])) / (2 * np.pi)
    assert m1["car1.bounce"] == pytest.approx(fq[0], rel=1e-9)
    assert np.min(np.abs(m1.frequency_hz - fq[1])) < 1e-9 * fq[1]
    assert invariant_frequencies(qc)["w1"] > m1["car1.bounce"]
    df = m.to_frame()
    assert list(df.columns) == ["mode", "frequency_hz", "damping_ratio", "participation",
                                "description"]


# --- result object, trajectories, inputs ---------------------------------------------------

def test_result_object_decimation_and_frame():
    left, right = road.two_tracks(300.0, 0.05, "B", seed=2)
    traj = train.constant_speed(60 / 3.6, 10.0, DT, start_chainage_m=32.0)
    full = train.simulate(P3, "sh-add", left, right, traj, DT)
    dec = train.simulate(P3, "sh-add", left, right, traj, DT, output_every=5)
    assert full.tyre_force_dynamic.shape == (12, traj.t.size)
    assert dec.tyre_force_dynamic.shape == (12, (traj.t.size - 1) // 5 + 1)
    # decimation stores every 5th sample of the same run (the integration is unchanged)
    np.testing.assert_array_equal(dec.tyre_force_dynamic, full.tyre_force_dynamic[:, ::5])
    np.testing.assert_array_equal(dec.floor_acceleration, full.floor_acceleration[:, ::5])
    np.testing.assert_array_equal(dec.switches, full.switches)
    assert dec.sample_dt == pytest.approx(5e-3) and dec.dt == DT
    assert full.floor_acceleration.shape == (6, traj.t.size)
    assert full.damping.shape == (12, traj.t.size) and full.switches.shape == (12,)
    assert set(np.unique(full.damping)) <= {P3.c_min, P3.c_max}
    assert full.body_motion_names[:3] == ("car1.bounce", "car1.pitch", "car1.roll")
    assert full.joint_names == ("joint1", "joint2") and full.joint_force_dynamic.shape[0] == 2
    np.testing.assert_allclose(full.wheel_chainage[:, 0], 32.0 - P3.wheel_offset_m)
    assert full.static_wheel_load.sum() == pytest.approx(P3.weight)
    assert np.all(full.tyre_force_dynamic >= -full.static_wheel_load[:, None])
    assert full.samples_off_road.sum() == 0 and full.constraint_drift_m < 1e-12
    df = full.to_frame()
    assert len(df) == traj.t.size and "car1.axle1.left.tyre_force_dynamic_n" in df
    assert "car1.front_aisle.acceleration_m_s2" in df and "joint1.force_dynamic_n" in df
    s = full.summary(skip_s=2.0)
    assert 0 < s["car1.axle1.left.dlc"] < 0.3
    assert full.suspension_travel().shape == (12, traj.t.size)


def test_wheels_see_the_road_at_their_own_chainage():
    x = np.arange(0.0, 200.0, 0.01)
    bump = road.RoadProfile(chainage=x, elevation=np.where((x > 100) & (x < 100.5), 0.01, 0.0))
    v = 10.0
    r = train.simulate(P3, "passive", bump, bump, train.constant_speed(v, 12.0, DT, 40.0), DT)
    t_peak = r.t[np.argmax(np.abs(r.tyre_force_dynamic), axis=1)]
    arrival = (100.0 - 40.0 + P3.wheel_offset_m) / v
    np.testing.assert_allclose(t_peak, arrival + (t_peak[0] - arrival[0]), atol=2e-3)
    # a wheel behind the road's start sees its first elevation and is counted: the lead axle
    # (2.697 m behind the nose) for its first 270 steps, the tail axle for the whole second
    r2 = train.simulate(P3, "passive", bump, bump, train.constant_speed(v, 1.0, DT), DT)
    assert r2.samples_off_road[0] == 270 and r2.samples_off_road[-1] == 1001


def test_lift_off_clamps_tyre_force():
    x = np.arange(0.0, 200.0, 0.01)
    step = road.RoadProfile(chainage=x, elevation=np.where((x > 60) & (x < 60.3), 0.15, 0.0))
    r = train.simulate(P3, "passive", step, step, train.constant_speed(15.0, 4.0, DT, 40.0), DT)
    assert r.lift_offs[:2].min() >= 1
    np.testing.assert_allclose(r.tyre_force_dynamic.min(axis=1), -r.static_wheel_load)


def test_trajectory_from_sumo_frame():
    df = pd.DataFrame({"time_s": [0.0, 1.0, 2.0, 3.0, 4.0],
                       "chainage_m": [0.0, 5.0, 12.0, 12.0, 13.0],
                       "speed_m_s": [5.0, 6.0, 4.0, 0.0, 1.0],
                       "accel_m_s2": [1.0, 1.0, -2.0, -4.0, 1.0]})
    tr = train.Trajectory.from_frame(df, 0.01)
    assert tr.t.size == 401 and tr.dt == pytest.approx(0.01)
    assert np.all(np.diff(tr.chainage) >= 0)
    np.testing.assert_allclose(tr.chainage[::100], df.chainage_m, atol=1e-12)
    np.testing.assert_allclose(tr.accel[::100], df.accel_m_s2)
    with pytest.raises(ValueError, match="lacks column.*accel_m_s2.*present: time_s"):
        train.Trajectory.from_frame(df.drop(columns="accel_m_s2"), 0.01)
    bad = df.assign(chainage_m=[0.0, 5.0, 4.0, 6.0, 7.0])
    with pytest.raises(ValueError, match="chainage_m must not decrease; row 2"):
        train.Trajectory.from_frame(bad, 0.01)
    # a trajectory at another step is resampled by simulate
    coarse = train.constant_speed(10.0, 2.0, 0.01, start_chainage_m=40.0)
    r = train.simulate(P3, "passive", flat(), flat(), coarse, DT, output_every=10)
    assert r.t.size == 201 and r.dt == DT


@pytest.mark.parametrize("call, exc, match", [
    (lambda: train.simulate(P3, "bogus", flat(), flat(), train.constant_speed(1, 1, DT), DT),
     ValueError, "strategy must be one of"),
    (lambda: train.simulate(P3, "sh", np.zeros(10), flat(), train.constant_speed(1, 1, DT), DT),
     ValueError, "road_left must be a road profile"),
    (lambda: train.simulate(P3, "sh", flat(), flat(), train.constant_speed(1, 1, DT), DT,
                            output_every=0), ValueError, "output_every"),
    (lambda: train.simulate(P3, "sh", flat(), flat(), train.constant_speed(1, 1, DT), DT,
                            sample_rate=5), TypeError, "sample_rate"),
    (lambda: train.simulate(P3, "sh", flat(), flat(), None, DT), ValueError, "Trajectory"),
    (lambda: train.TrainParams.from_paper(n_cars=0), ValueError, "n_cars"),
    (lambda: train.Trajectory(t=[0.0, 1.0, 3.0], chainage=[0, 1, 2], speed=[1, 1, 1],
                              accel=[0, 0, 0]), ValueError, "uniformly spaced"),
])
def test_bad_input(call, exc, match):
    with pytest.raises(exc, match=match):
        call()
