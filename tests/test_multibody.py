"""The constrained-multibody core (issue 4) against hand statics and exact linear solutions."""

import numpy as np
import pytest
from scipy.linalg import expm

from models import multibody as mb
from models import vehicle
from models.vehicle import QuarterCar

G = 9.81
DT = 1e-3


def semi_trailer(c=4000.0, wheels=True):
    """A tractor on four corners and a trailer hinged to its rear, on one axle at its tail.

    Tractor: 8000 kg, 4 m long, CG mid-length, corners at x = +-1.5 m, y = +-1 m. Trailer:
    6000 kg, 6 m long, CG mid-length, hinged (vertical joint) at its front end to the tractor's
    point 1.8 m behind the tractor CG, one axle of two wheels at its tail (x = -3 m).
    With ``wheels=False`` the tyres act on the bodies directly (statically determinate case).
    """
    bodies = [mb.RigidBody("tractor", 8000.0, 12000.0, 3000.0),
              mb.RigidBody("trailer", 6000.0, 20000.0, 2500.0)]
    springs, dampers, tyres = [], [], []
    corners = [("tractor", 1.5, 1.0), ("tractor", 1.5, -1.0), ("tractor", -1.5, 1.0),
               ("tractor", -1.5, -1.0), ("trailer", -3.0, 1.0), ("trailer", -3.0, -1.0)]
    for i, (b, x, y) in enumerate(corners):
        p = mb.Point(b, x, y)
        if wheels:
            w = f"w{i}"
            bodies.append(mb.RigidBody(w, 300.0, dofs=("bounce",)))
            springs.append(mb.SpringDamper(f"s{i}", p, mb.Point(w), 200_000.0))
            dampers.append(mb.SemiActiveDamper(f"d{i}", p, mb.Point(w), c, 1000.0, 20000.0,
                                               10.0, 5.0))
            tyres.append(mb.Tyre(f"t{i}", mb.Point(w), 1.0e6, track=i % 2, offset_m=-x))
        else:
            tyres.append(mb.Tyre(f"t{i}", p, 1.0e6, track=i % 2, offset_m=-x))
    joints = [mb.Joint("hitch", mb.Point("tractor", -1.8), mb.Point("trailer", 3.0))]
    sensors = [mb.Sensor("floor", mb.Point("trailer", 1.0, 0.5))]
    return mb.MultibodySystem(tuple(bodies), tuple(springs), tuple(dampers), tuple(tyres),
                              tuple(joints), tuple(sensors))


def test_point_rows_and_constraint_jacobian():
    sys = semi_trailer()
    row = sys.point_row(mb.Point("tractor", 1.5, -1.0))
    assert row[:3].tolist() == [1.0, 1.5, -1.0] and not row[3:].any()
    g = sys.constraint_jacobian()
    assert g.shape == (1, sys.n_coordinates)
    np.testing.assert_array_equal(g[0, :6], [1.0, -1.8, 0.0, -1.0, -3.0, 0.0])
    assert sys.coordinate_names[:4] == ("tractor.bounce", "tractor.pitch", "tractor.roll",
                                        "trailer.bounce")


def test_statics_of_a_determinate_semi_trailer():
    # hand statics: the trailer rests half on its axle and half on the hitch (CG mid-length);
    # the tractor carries its weight plus the hitch load, split between its axles by levers
    st = semi_trailer(wheels=False).statics(G)
    w_tr, w_tl = 8000.0 * G, 6000.0 * G
    hitch = w_tl / 2.0
    assert st.joint_force[0] == pytest.approx(-hitch, rel=1e-12)  # on the tractor: downwards
    assert st.tyre_load[4] + st.tyre_load[5] == pytest.approx(w_tl / 2.0, rel=1e-12)
    # tractor moments about its CG: front axle a - rear axle a = hitch * 1.8 (hitch behind CG)
    front = st.tyre_load[0] + st.tyre_load[1]
    rear = st.tyre_load[2] + st.tyre_load[3]
    assert front + rear == pytest.approx(w_tr + hitch, rel=1e-12)
    assert 1.5 * (front - rear) == pytest.approx(-hitch * 1.8, rel=1e-12)
    assert st.tyre_load.sum() == pytest.approx(w_tr + w_tl, rel=1e-12)


def _exact_linear(sys, u_tracks, dt):
    """Exact response of the passive linear system to a road linear between samples.

    Joints eliminated (q = T r); first-order hold discretisation by one matrix exponential.
    Returns coordinates (coords x samples).
    """
    t = sys.null_space()
    mm = np.diag(sys.mass_vector)
    mr, kr, cr = (t.T @ x @ t for x in (mm, sys.stiffness_matrix(), sys.damping_matrix()))
    br = t.T @ sys.road_input_matrix()
    nr, nt = t.shape[1], br.shape[1]
    minv = np.linalg.inv(mr)
    a = np.zeros((2 * nr, 2 * nr))
    a[:nr, nr:] = np.eye(nr)
    a[nr:, :nr] = -minv @ kr
    a[nr:, nr:] = -minv @ cr
    b = np.zeros((2 * nr, nt))
    b[nr:] = minv @ br
    big = np.zeros((2 * nr + 2 * nt, 2 * nr + 2 * nt))
    big[:2 * nr, :2 * nr] = a * dt
    big[:2 * nr, 2 * nr:2 * nr + nt] = b * dt
    big[2 * nr:2 * nr + nt, 2 * nr + nt:] = np.eye(nt)
    e = expm(big)
    ad, g0, g1 = e[:2 * nr, :2 * nr], e[:2 * nr, 2 * nr:2 * nr + nt], e[:2 * nr, 2 * nr + nt:]
    x = np.zeros(2 * nr)
    out = np.empty((sys.n_coordinates, u_tracks.shape[1]))
    out[:, 0] = 0.0
    for i in range(u_tracks.shape[1] - 1):
        x = ad @ x + (g0 - g1) @ u_tracks[:, i] + g1 @ u_tracks[:, i + 1]
        out[:, i + 1] = t @ x[:nr]
    return out


def _road_grid(sys, n, dx, seed):
    rng = np.random.default_rng(seed)
    x = np.arange(-10.0, n * dx + 10.0, dx)
    tracks = np.cumsum(rng.normal(0.0, 2e-4, (2, x.size)), axis=1)
    tracks -= tracks.mean(axis=1, keepdims=True)
    return x, tracks


def test_index1_integration_matches_exact_elimination():
    # the index-1 form with Baumgarte and RK4 against the exact solution of the reduced system
    sys = semi_trailer()
    cp = sys.compile(G)
    v, n = 10.0, 5000
    x, tracks = _road_grid(sys, n, v * DT, seed=3)
    chain = v * DT * np.arange(n)
    out = mb.run(cp, 0, tracks, [x[0], x[0]], [v * DT, v * DT], [x.size, x.size], chain,
                 np.zeros(n), DT, 1, 0.0, 0.3, 20000.0)
    u = np.array([np.interp(chain - t.offset_m, x, tracks[t.track]) for t in sys.tyres])
    exact = _exact_linear(sys, u, DT)
    scale = np.abs(exact).max(axis=1)
    err = np.abs(out["q"] - exact).max(axis=1)
    # RK4 at 1 kHz, error O((w dt)^4): found 1e-8 (bodies) to 3e-7 (wheels: 9 Hz hop, rough road)
    assert np.all(err <= 1e-6 * scale + 1e-15)
    assert out["drift"] < 1e-12 and out["drift_velocity"] < 1e-12
    assert out["switches"].sum() == 0 and out["lift_offs"].sum() == 0


def test_joint_force_balances_the_trailer():
    # trailer bounce: m a = sum of its suspension forces + joint force (which is on the
    # tractor's point a; the trailer receives the opposite)
    sys = semi_trailer()
    cp = sys.compile(G)
    v, n = 10.0, 3000
    x, tracks = _road_grid(sys, n, v * DT, seed=5)
    out = mb.run(cp, 0, tracks, [x[0], x[0]], [v * DT, v * DT], [x.size, x.size],
                 v * DT * np.arange(n), np.zeros(n), DT, 1, 0.0, 0.3, 20000.0)
    q, acc = out["q"], out["acc"]
    vel = np.gradient(q, DT, axis=1)
    i = sys.coordinate("trailer", "bounce")
    susp = 0.0
    for s, d in zip(sys.springs[4:], sys.dampers[4:]):
        dz = (sys.point_row(s.upper) - sys.point_row(s.lower)) @ q
        dv = (sys.point_row(d.upper) - sys.point_row(d.lower)) @ vel
        susp = susp - s.k * dz - d.c_passive * dv
    residual = 6000.0 * acc[i] - susp - (-out["joint"][0])
    sel = slice(10, -10)  # np.gradient is one-sided at the ends
    assert np.abs(residual[sel]).max() < 2e-3 * np.abs(out["joint"][0][sel]).max()


def test_drift_stays_at_round_off_with_switching_dampers():
    sys = semi_trailer()
    cp = sys.compile(G)
    v, n = 15.0, 100_000
    x, tracks = _road_grid(sys, n, v * DT, seed=7)
    out = mb.run(cp, 7, tracks, [x[0], x[0]], [v * DT, v * DT], [x.size, x.size],
                 v * DT * np.arange(n), np.zeros(n), DT, 1, 0.0, 0.3, 20000.0, every=100)
    assert out["switches"].sum() > 100
    assert out["drift"] < 1e-12


def test_bushing_equals_spring_plus_passive_damper():
    # one element (spring with c) against a spring and a separate passive damper: the compiled
    # form merges a damper with the spring between the same points; both paths must agree
    def car(bush):
        b = (mb.RigidBody("body", 4000.0, dofs=("bounce",)),
             mb.RigidBody("wheel", 500.0, dofs=("bounce",)))
        top, bot = mb.Point("body"), mb.Point("wheel")
        tyre = (mb.Tyre("t", bot, 1e6),)
        if bush:
            return mb.MultibodySystem(b, (mb.bushing("bush", top, bot, 1.3e5, 8000.0),), (),
                                      tyre)
        return mb.MultibodySystem(b, (mb.SpringDamper("s", top, bot, 1.3e5),),
                                  (mb.SemiActiveDamper("d", top, bot, 8000.0, 1e3, 3e4, 1.0, 1.0),),
                                  tyre)
    n = 4000
    x = np.arange(0.0, 50.0, 0.01)
    z = 0.01 * np.sin(2 * np.pi * 0.3 * x)
    res = []
    for bush in (True, False):
        cp = car(bush).compile(G)
        res.append(mb.run(cp, 0, z[None, :], [0.0], [0.01], [x.size], 0.01 * np.arange(n),
                          np.zeros(n), DT, 1, 0.0, 0.3, 3e4))
    np.testing.assert_allclose(res[0]["q"], res[1]["q"], rtol=0, atol=1e-15)
    assert car(True).springs[0].kind == "bushing"


def test_modes_and_frequency_response_of_a_quarter_car():
    qc = QuarterCar.from_paper()
    sys = mb.MultibodySystem(
        (mb.RigidBody("body", qc.m_sprung, dofs=("bounce",)),
         mb.RigidBody("wheel", qc.m_unsprung, dofs=("bounce",))),
        (mb.SpringDamper("spring", mb.Point("body"), mb.Point("wheel"), qc.k_suspension),),
        (mb.SemiActiveDamper("damper", mb.Point("body"), mb.Point("wheel"), qc.c_passive,
                             qc.c_min, qc.c_max, 1.0, 1.0),),
        (mb.Tyre("tyre", mb.Point("wheel"), qc.k_tyre),))
    m1, m2, k, kt, c = qc.m_unsprung, qc.m_sprung, qc.k_suspension, qc.k_tyre, qc.c_passive
    roots = np.roots([m1 * m2, c * (m1 + m2), k * (m1 + m2) + kt * m2, c * kt, k * kt])
    roots = roots[roots.imag > 0]
    roots = roots[np.argsort(np.abs(roots))]
    md = sys.modal()
    np.testing.assert_allclose(md.frequency_hz, np.abs(roots) / (2 * np.pi), rtol=1e-10)
    np.testing.assert_allclose(md.damping_ratio, -roots.real / np.abs(roots), rtol=1e-9)
    f = np.array([0.5, 1.078, 4.4, 12.0])
    h = sys.frequency_response(f)
    np.testing.assert_allclose(h[:, 0, 0], vehicle.body_transfer(qc, f), rtol=1e-12)
    np.testing.assert_allclose(h[:, 1, 0], vehicle.wheel_transfer(qc, f), rtol=1e-12)


def test_index1_operators_from_one_factorisation():
    sys = semi_trailer()
    cp = sys.compile(G)
    g = sys.constraint_jacobian()[:, cp.coupled]
    minv = 1.0 / sys.mass_vector[cp.coupled]
    # G P = 0 (accelerations from forces respect the joints), G R = I, P symmetric
    np.testing.assert_allclose(g @ cp.p_c, 0.0, atol=1e-15)
    np.testing.assert_allclose(g @ cp.r_c, np.eye(1), atol=1e-12)
    np.testing.assert_allclose(cp.p_c, cp.p_c.T, atol=1e-18)
    # uncoupled coordinates (roll, wheels) keep their own inverse mass
    assert set(cp.coupled.tolist()) == {0, 1, 3, 4}
    assert np.all(np.diag(cp.p_c) < minv)


@pytest.mark.parametrize("make, match", [
    (lambda: mb.MultibodySystem((mb.RigidBody("a", 1.0, 1.0, 1.0), mb.RigidBody("a", 2.0, 1.0, 1.0))),
     "duplicate body name"),
    (lambda: mb.MultibodySystem((mb.RigidBody("a", 1.0, 1.0, 1.0),),
                                tyres=(mb.Tyre("t", mb.Point("b"), 1.0),)), "unknown body 'b'"),
    (lambda: mb.MultibodySystem((mb.RigidBody("a", 1.0, 1.0, 1.0),),
                                joints=(mb.Joint("j", mb.Point("a"), mb.Point("a", 1.0)),)),
     "joins body 'a' to itself"),
    (lambda: mb.RigidBody("a", 1.0, dofs=("pitch",)), "include 'bounce'"),
    (lambda: mb.RigidBody("a", 1.0), "i_pitch must be finite and > 0"),
    (lambda: mb.RigidBody("a", -1.0, dofs=("bounce",)), "mass must be"),
    (lambda: mb.MultibodySystem((mb.RigidBody("a", 1.0, dofs=("bounce",)),),
                                loads=(mb.Load("l", "a", "pitch", 1.0),)), "no coordinate a.pitch"),
    (lambda: mb.SemiActiveDamper("d", mb.Point("a"), mb.Point("b"), 1.0, 5.0, 2.0, 0.0, 0.0),
     "c_min"),
])
def test_bad_models_raise_naming_the_element(make, match):
    with pytest.raises(mb.ModelError, match=match):
        make()
    assert issubclass(mb.ModelError, ValueError)
