"""Tuning per route (issue 14, part 3): the Pareto filter, the parameter box, tuned parameters
through route.toml into a run, and the surrogate's agreement with the train model."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from models import control, train
from models.control import LAWS, LawParams
from models.vehicle import switching_thresholds
from pipeline import tune
from pipeline.config import ConfigError, load_route

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "data" / "routes" / "demo"


# --- the Pareto filter --------------------------------------------------------------------

def test_non_dominated_returns_exactly_the_non_dominated_points():
    f = np.array([
        [1.0, 5.0],   # 0 front (best road)
        [2.0, 3.0],   # 1 front
        [3.0, 3.0],   # 2 dominated by 1 (worse road, same comfort)
        [2.0, 3.0],   # 3 equal to 1: equal points do not dominate each other
        [4.0, 1.0],   # 4 front (best comfort)
        [4.0, 2.0],   # 5 dominated by 4
        [5.0, 5.0],   # 6 dominated by everything
        [1.5, 4.0],   # 7 front
        [np.nan, 0.0],  # 8 not a valid point
        [3.9, 1.0 + 1e-12],  # 9 front: better road than 4, comfort a hair worse
    ])
    got = tune.non_dominated(f)
    assert got.tolist() == [True, True, False, True, True, False, False, True, False, True]
    # brute force on random sets: a point is kept iff nobody weakly dominates it strictly
    rng = np.random.default_rng(7)
    for _ in range(20):
        g = np.round(rng.random((40, 2)), 1)  # ties on purpose
        want = [not any((g[j] <= g[i]).all() and (g[j] < g[i]).any() for j in range(len(g)))
                for i in range(len(g))]
        assert tune.non_dominated(g).tolist() == want
    with pytest.raises(ValueError, match="2-D"):
        tune.non_dominated([1.0, 2.0])


def test_knee_is_nearest_the_ideal_point_after_scaling():
    f = np.array([[0.0, 10.0], [1.0, 4.0], [3.0, 1.0], [10.0, 0.0]])
    # scaled: (0,1), (.1,.4), (.3,.1), (1,0): distances 1, .41, .32, 1
    assert tune.knee(f) == 2
    assert tune.knee(np.array([[5.0, 5.0]])) == 0


# --- the parameter box --------------------------------------------------------------------

def test_decoded_points_lie_in_the_physical_box_with_sorted_range():
    p = train.TrainParams.from_paper()
    b1, b2 = switching_thresholds(p.quarter_car(0))
    rng = np.random.default_rng(1)
    for row in LAWS:
        box = tune.bounds(row.name, p.c_min, p.c_max, b1, b2)
        assert tuple(box) == row.parameters
        for x in rng.random((50, len(row.parameters))):
            lp = tune.decode(row.name, x, box)
            given = lp.given()
            assert set(given) == set(row.parameters)
            for k in ("c_passive", "c_min", "c_max"):
                if k in given:
                    assert p.c_min - 1e-6 <= given[k] <= p.c_max + 1e-6
            if "c_min" in given:
                assert given["c_min"] <= given["c_max"]
            if "u" in given:
                assert 0.0 <= given["u"] <= 1.0
            # encode is decode's inverse (up to the sorting of the range)
            back = tune.decode(row.name, tune._encode(row.name, lp, box), box)
            for k, v in given.items():
                assert back.given()[k] == pytest.approx(v, rel=1e-9)


# --- tuned parameters through route.toml into a run ----------------------------------------

def _route_with(tmp_path: Path, extra: str) -> Path:
    dst = tmp_path / "demo"
    shutil.copytree(DEMO, dst, ignore=shutil.ignore_patterns("out", "__pycache__"))
    with open(dst / "route.toml", "a", encoding="utf-8") as f:
        f.write("\n" + extra)
    return dst


def _frame_for_snippet() -> pd.DataFrame:
    rows = [dict(law="sh-add", role="knee", c_passive=np.nan, c_min=4100.0, c_max=21000.0,
                 b1=np.nan, b2=9.5, u=np.nan, gain=np.nan, road_surrogate_n=900.0,
                 comfort_surrogate=0.2, road_train_n=950.0, comfort_train=0.21,
                 comfort_metric="a_w"),
            dict(law="clipped-hybrid", role="knee", c_passive=8000.0, c_min=3330.0,
                 c_max=26000.0, b1=np.nan, b2=np.nan, u=0.4567, gain=12000.0,
                 road_surrogate_n=880.0, comfort_surrogate=0.19, road_train_n=np.nan,
                 comfort_train=np.nan, comfort_metric="a_w")]
    return pd.DataFrame(rows)


def test_tuned_parameters_round_trip_through_route_toml_into_a_run(tmp_path):
    from pipeline import assess

    snippet = tune.snippet(_frame_for_snippet(), "demo")
    assert snippet.count("[[control.laws]]") == 2
    route = _route_with(tmp_path, snippet)
    cfg = load_route(route)
    lp = cfg.control.law_params("sh-add")
    assert lp == LawParams(c_min=4100.0, c_max=21000.0, b2=9.5)
    assert cfg.control.law_params("clipped-hybrid") == LawParams(
        c_passive=8000.0, c_min=3330.0, c_max=26000.0, u=0.4567, gain=12000.0)
    assert cfg.control.law_params("gh-add") is None
    # the run's parameters say which values each law used
    plan = assess.prepare(route, ["sh-add", "gh-add"], [1], 1)
    used = plan.parameters["law_parameters"]
    assert used["sh-add"] == {"tuned": True, "c_min": 4100.0, "c_max": 21000.0, "b2": 9.5}
    assert used["gh-add"]["tuned"] is False
    # and the vehicle stage runs with them: equal to the train model given the same values
    traj = train.constant_speed(14.0, 60.0, 0.01, start_chainage_m=40.0).to_frame()
    got = assess.run_vehicle(cfg, "p", "sh-add", 0, traj)
    untuned = assess.run_vehicle(load_route(DEMO), "p", "sh-add", 0, traj)
    a = got["wheel_loads"]["rms_dynamic_load_kn"].to_numpy(float)
    assert a.size
    b = untuned["wheel_loads"]["rms_dynamic_load_kn"].to_numpy(float)
    assert not np.allclose(a, b)
    params = cfg.vehicle.train_params()
    left, right = assess.route_road(cfg, track_m=params.track_m)
    res = train.simulate(params, "sh-add", left, right,
                         train.Trajectory.from_frame(traj, assess.VEHICLE_DT_S),
                         assess.VEHICLE_DT_S, output_every=assess.OUTPUT_EVERY,
                         controller=cfg.control.options(), law_params=lp,
                         integrator=assess.VEHICLE_INTEGRATOR,
                         hold_at_rest=assess.VEHICLE_HOLD_AT_REST)
    assert res.params.c_min == 4100.0 and res.params.c_max == 21000.0
    assert float(res.damping.max()) <= 21000.0 + 1e-9
    assert float(res.damping.min()) >= 4100.0 - 1e-9
    wl = assess.segment_wheel_loads(res.wheel_chainage, res.tyre_force_dynamic,
                                    res.wheel_names, res.static_wheel_load, cfg.segments)
    # the run sums in the kernel's loop, this in numpy: equal to round-off
    np.testing.assert_allclose(wl["rms_dynamic_load_kn"].to_numpy(float), a, rtol=1e-12)


@pytest.mark.parametrize(("extra", "message"), [
    ('[[control.laws]]\nstrategy = "sh"\nb2 = 5.0\n', r"control.laws\[0\].b2'.*sh does not "
                                                     r"read b2; its parameters: c_min, c_max"),
    ('[[control.laws]]\nstrategy = "sh"\nc_max = 50000.0\n',
     r"control.laws\[0\].c_max'.*physical range.*3330..30000"),
    ('[[control.laws]]\nstrategy = "sh"\nc_min = 20000.0\nc_max = 10000.0\n',
     r"control.laws\[0\].c_min'.*exceeds c_max"),
    ('[[control.laws]]\nstrategy = "sh"\n[[control.laws]]\nstrategy = "sh"\n',
     r"control.laws\[1\].strategy'.*twice"),
    ('[[control.laws]]\nstrategy = "skyhook"\n', r"allowed values passive, sh, gh"),
])
def test_bad_tuned_parameters_name_the_field(tmp_path, extra, message):
    route = _route_with(tmp_path, extra)
    with pytest.raises(ConfigError, match=message):
        load_route(route)


# --- the surrogate ------------------------------------------------------------------------

def _synthetic_cases():
    """Two 'patterns': cruising at 40 and 55 km/h with a stop, over the demo's road."""
    out = []
    for name, v, w in (("a", 40 / 3.6, 3.0), ("b", 55 / 3.6, 1.0)):
        t = np.arange(0.0, 70.0, 0.1)
        speed = np.where((t > 30) & (t < 40), 0.0, v)
        x = 80.0 + np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * 0.1)])
        out.append(tune.TuneCase(name, w, pd.DataFrame({
            "time_s": t, "chainage_m": x, "speed_m_s": speed,
            "accel_m_s2": np.gradient(speed, t)})))
    return out


def test_surrogate_objectives_are_its_quarter_car_and_respond_to_parameters():
    from models import quarter_car as qc

    cfg = load_route(DEMO)
    cases = _synthetic_cases()
    sur = tune.Surrogate(cfg, cases)
    assert sur.comfort_metric in ("a_w", "VDV")
    road, comfort, _ = sur.evaluate("passive")
    # by hand for pattern a: the quarter car over the road at the front wheel's chainage
    params = cfg.vehicle.train_params()
    from pipeline.assess import route_road

    left, _ = route_road(cfg, track_m=params.track_m)
    per = []
    for c in cases:
        tr = train.Trajectory.from_frame(c.trajectory, tune.DT_S)
        z = np.interp(tr.chainage - params.wheel_offset_m[0], left.chainage, left.elevation)
        res = qc.simulate(params.quarter_car(0), "passive", z, tune.DT_S,
                          controller=cfg.control.options())
        v = np.clip(tr.speed, 0, None)
        per.append(np.sqrt(np.sum(res.tyre_force_dynamic ** 2 * v) / v.sum()))
    assert road == pytest.approx(0.75 * per[0] + 0.25 * per[1], rel=1e-12)
    soft = sur.evaluate("passive", LawParams(c_passive=params.c_min))
    hard = sur.evaluate("passive", LawParams(c_passive=params.c_max))
    # the damping changes both objectives (not monotonically: the body and wheel resonances
    # pull opposite ways), and a re-run gives the same numbers
    assert soft[0] != road and hard[0] != road and soft[1] != comfort and hard[1] != comfort
    assert sur.evaluate("passive") == (road, comfort, 0.0)
    assert sur.evaluate("clipped-hybrid", LawParams(gain=0.0))[:2] == (road, comfort)


@pytest.mark.slow
def test_surrogate_ranks_the_default_laws_as_the_train_model_on_the_demo(tmp_path):
    """The surrogate's ranking of every law at its default parameters against the train's, on
    the demo's own SUMO trips (the agreement is reported by ``tune`` and in the closing note)."""
    from pipeline import assess

    plan = assess.prepare(DEMO, control.STRATEGIES, [1], 1)
    cases = tune._cases(plan, tmp_path, 2, lambda m: None, 1)  # the most travelled pattern
    cfg = plan.config
    sur = tune.Surrogate(cfg, cases)
    p = cfg.vehicle.train_params()
    b1, b2 = switching_thresholds(p.quarter_car(0))
    ctrl = cfg.control.options()
    s_road, s_comf, t_road, t_comf = [], [], [], []
    for s in control.STRATEGIES:
        lp = tune._default_params(p, s, ctrl)
        r, c, _ = sur.evaluate(s, lp)
        tr, tc, _ = tune.train_objectives(cfg, cases, s, lp, sur.comfort_metric)
        s_road.append(r)
        s_comf.append(c)
        t_road.append(tr)
        t_comf.append(tc)
    road = tune.rank_agreement(s_road, t_road)
    comfort = tune.rank_agreement(s_comf, t_comf)
    print("agreement", road, comfort)
    assert road["spearman"] >= AGREEMENT_RHO["road"]
    assert comfort["spearman"] >= AGREEMENT_RHO["comfort"]


AGREEMENT_RHO = {"road": 0.9, "comfort": 0.9}
"""Lower bounds of Spearman's rho between surrogate and train rankings on the demo (measured
values are in the closing note of issue 14; the bounds are below them, not tuned to pass)."""


# --- the tuning dataset and its report section -----------------------------------------------

def _constructed_result() -> tune.TuneResult:
    """A tuning run built by hand: passive, sh and clipped-hybrid with known objectives."""
    pts = []

    def add(law, source, road, comfort, **values):
        pts.append({"law": law, "params": LawParams(**values), "source": source,
                    "road_surrogate_n": road, "comfort_surrogate": comfort,
                    "switches_per_s": 0.0})

    add("passive", "default", 100.0, 1.00, c_passive=10000.0)
    add("passive", "lhs", 90.0, 1.10, c_passive=5000.0)
    add("sh", "default", 105.0, 0.95, c_min=3330.0, c_max=30000.0)
    add("sh", "lhs", 95.0, 0.97, c_min=4000.0, c_max=20000.0)   # beats passive on both
    add("sh", "lhs", 120.0, 1.20, c_min=5000.0, c_max=9000.0)   # dominated
    add("clipped-hybrid", "default", 98.0, 1.05, c_passive=10000.0, c_min=3330.0,
        c_max=30000.0, u=0.3, gain=30000.0)
    add("clipped-hybrid", "lhs", 80.0, 1.30, c_passive=6000.0, c_min=3330.0,
        c_max=25000.0, u=0.1, gain=40000.0)
    frame = tune._frame(pts, "a_w")
    todo = tune._to_verify(frame)
    for i in list(frame.index[frame["source"] == "default"]) + todo:
        frame.loc[i, ["road_train_n", "comfort_train", "switches_train_per_s"]] = (
            frame.loc[i, "road_surrogate_n"] * 1.1, frame.loc[i, "comfort_surrogate"] * 0.6,
            1.0)
        frame.loc[i, "verified"] = True
    return tune.TuneResult(route="demo", points=frame, comfort_metric="a_w", crest_factor=4.0,
                           snippet=tune.snippet(frame, "demo"),
                           agreement=tune.agreement_of(frame),
                           timings={"evaluations": len(frame), "total_s": 60.0},
                           summary=tune.summarise(frame))


def test_tuning_rows_roles_and_verdict():
    res = _constructed_result()
    f = res.points
    assert f.loc[f["law"] == "sh", "dominated_in_law"].tolist() == [False, False, True]
    # the front of all laws: passive lhs (90, 1.10)? dominated by nobody; sh lhs (95, .97),
    # sh default (105, .95), clipped lhs (80, 1.30)
    front = f[~f["dominated"]][["law", "source"]].apply(tuple, axis=1).tolist()
    assert sorted(front) == sorted([("passive", "lhs"), ("sh", "lhs"), ("sh", "default"),
                                    ("clipped-hybrid", "lhs")])
    assert res.summary["beats_passive_surrogate"] == ["sh"]
    assert res.summary["beats_passive_train"] == ["sh"]
    assert res.agreement["road"]["spearman"] == pytest.approx(1.0)
    assert "[[control.laws]]" in res.snippet and 'strategy = "sh"' in res.snippet
    import tomllib

    laws = [t["strategy"] for t in tomllib.loads(res.snippet)["control"]["laws"]]
    assert laws == ["sh", "clipped-hybrid"]  # passive, the reference, only as a comment
    assert '# strategy = "passive"' in res.snippet
    assert tune.has_role(f["role"], "front_best_road").sum() == 1
    assert f.loc[tune.has_role(f["role"], "front_best_road"), "law"].item() == "clipped-hybrid"


def test_tuning_outputs_and_the_route_report_section(tmp_path):
    import io
    import sys

    import pypdf

    sys.path.insert(0, str(Path(__file__).parent))
    import report_fixtures as rf

    from pipeline import datasets
    from reports import route_report as rr

    res = _constructed_result()
    paths = tune.write_outputs(tmp_path, res, "tune-20270101T000000Z-abcd")
    back = datasets.read(tmp_path, "tuning", "demo")
    assert len(back) == len(res.points)
    assert back["verified"].sum() == res.points["verified"].sum()
    assert paths["snippet"].read_text() == res.snippet
    text = " ".join(p.extract_text() for p in pypdf.PdfReader(paths["report"]).pages)
    assert "Damper tuning" in text and "Pareto chart" in text
    # the route report of a run in the same OUT shows the route's latest tuning
    rf.write_fixture_run(tmp_path, route="demo")
    tuned = tune.write_outputs(tmp_path, res, "tune-20270102T000000Z-abcd")
    assert tuned["dataset"].is_dir()
    pdf = rr.build_report(tmp_path, "demo")
    text = " ".join(" ".join((p.extract_text() or "").split())
                    for p in pypdf.PdfReader(io.BytesIO(pdf.read_bytes())).pages)
    assert "Damper tuning" in text
    assert "tune-20270102T000000Z-abcd" in text
    assert "SH has a setting better than passive on both objectives" in text


def test_search_counts_batches_and_stops_at_the_deadline():
    p = train.TrainParams.from_paper()
    b1, b2 = switching_thresholds(p.quarter_car(0))
    laws = ("passive", "sh")
    boxes = {s: tune.bounds(s, p.c_min, p.c_max, b1, b2) for s in laws}
    calls = []

    def evaluate(jobs):  # an analytic trade-off: more damping, less road load, worse comfort
        calls.append(len(jobs))
        out = []
        for _s, v in jobs:
            c = v.get("c_passive", v.get("c_max"))
            out.append((1e4 / c, c / 1e4 + 0.1 * v.get("c_min", 0.0) / 1e4, 0.0))
        return out

    pts = tune.search(laws, evaluate, boxes, {"passive": 20, "sh": 30}, seed=3)
    assert len(pts) == sum(calls) == (12 + 18) + 3 * (round(20 * 0.4 / 3) + round(30 * 0.4 / 3))
    assert [p["source"] for p in pts].count("lhs") == 30
    # the same seed gives the same points
    again = tune.search(laws, evaluate, boxes, {"passive": 20, "sh": 30}, seed=3)
    assert [q["params"] for q in again] == [q["params"] for q in pts]
    # a deadline already passed: only the first batch of the hypercube
    calls.clear()
    ticks = iter(range(1, 100))
    few = tune.search(laws, evaluate, boxes, {"passive": 20, "sh": 30}, seed=3,
                      deadline=0.5, clock=lambda: next(ticks))
    assert len(calls) == 1 and len(few) == 12 // 4 + 18 // 4
    assert {q["law"] for q in few} == set(laws)
    # time to spare: refinement goes on past three rounds, up to MAX_ROUNDS
    calls.clear()
    more = tune.search(laws, evaluate, boxes, {"passive": 20, "sh": 30}, seed=3,
                       deadline=10.0, clock=lambda: 0.0)
    per_round = round(20 * 0.4 / 3) + round(30 * 0.4 / 3)
    assert len(more) == 30 + tune.MAX_ROUNDS * per_round
    assert {q["source"] for q in more} >= {f"refine{tune.MAX_ROUNDS}"}
