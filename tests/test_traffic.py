"""Tests of pipeline.traffic: the demo network, the train's SUMO trajectories, config errors,
the traffic state a trip records at the signals ahead of the train (ends of green at the route's
signalised approaches and the cars each left halting, which flag a band whose demand saturates
the signals: the ``traffic`` dataset, the report's note).

The SUMO runs are shared by a module fixture: two service patterns (weekday am_peak and
midday) x two seeded trips, two worker processes at a time, about 5 s on two cores.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline import traffic
from pipeline.config import ConfigError, TrainVehicleType, load_route
from pipeline.sumo_network import build_network, read_net
from pipeline.sumo_trip import Approach
from pipeline.traffic import TrafficConfigError
from reports.route_data import saturation_note

DEMO = Path(__file__).resolve().parents[1] / "data" / "routes" / "demo"
NOMINAL_STOPS = {"ST01": 150, "ST02": 900, "ST03": 1600, "ST04": 2350, "ST05": 3100, "ST06": 3900}
# Distinct dwell per stop so a mix-up shows; 22.25 s is not a multiple of the 0.5 s step.
DWELL = {"ST01": 20.0, "ST02": 35.0, "ST03": 22.25, "ST04": 30.0, "ST05": 15.0, "ST06": 40.0}
PEAK = {"pattern": "weekday_am_peak", "day_type": "weekday", "band": "am_peak", "dwell_s": DWELL}
OFFPEAK = {"pattern": "weekday_midday", "day_type": "weekday", "band": "midday", "dwell_s": DWELL}
BASE_SEED = 11
K = 2


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("sumo-cache")


@pytest.fixture(scope="module")
def cfg():
    return load_route(DEMO).sumo


@pytest.fixture(scope="module")
def geometry(cache) -> traffic.RouteGeometry:
    return traffic.route_geometry(DEMO, cache)


@pytest.fixture(scope="module")
def runs(cache, cfg) -> pd.DataFrame:
    """K seeded trips of two patterns through the product's call (two at a time, threads that
    wait on worker processes), with the pattern, day type, band, trip, seed and demand."""
    from concurrent.futures import ThreadPoolExecutor

    jobs = [(p, k) for p in (PEAK, OFFPEAK) for k in range(K)]

    def one(job):
        p, k = job
        vph = cfg.vehicles_per_hour(p["day_type"], p["band"])
        df = traffic.simulate_trip(cfg, p["pattern"], p["day_type"], p["band"], vph,
                                   p["dwell_s"], BASE_SEED + k, cache)
        head = pd.DataFrame({"pattern": p["pattern"], "day_type": p["day_type"],
                             "band": p["band"], "trip": np.full(len(df), k, dtype=np.int64),
                             "seed": np.full(len(df), BASE_SEED + k, dtype=np.int64),
                             "vehicles_per_hour": float(vph)}, index=df.index)
        return pd.concat([head, df], axis=1)

    with ThreadPoolExecutor(2) as pool:
        return pd.concat(list(pool.map(one, jobs)), ignore_index=True)


def trips(runs: pd.DataFrame):
    for (pattern, trip), df in runs.groupby(["pattern", "trip"], sort=True):
        yield pattern, trip, df.reset_index(drop=True)


# --- network -----------------------------------------------------------------------------


def test_network_is_the_specified_demo_route(cfg, geometry):
    # Straight arterial from x = 0 to x = 4200 m: lanes plus junction lanes add up exactly.
    assert geometry.length_m == pytest.approx(4200.0, abs=0.01)
    assert geometry.route_edges == cfg.route_edges == ("EB0", "EB1", "EB2", "EB3", "EB4", "EB5")
    starts = [geometry.edge_start_m[e] for e in cfg.route_edges]
    assert starts[0] == 0.0 and np.all(np.diff(starts) > 0)
    # Five signalised junctions between the six edges, one stop on each edge.
    assert sum(e.startswith(":J") for e in geometry.edge_start_m) == 5
    assert list(geometry.stops) == list(NOMINAL_STOPS)
    for stop_id, chainage in NOMINAL_STOPS.items():
        assert geometry.stops[stop_id].chainage_m == pytest.approx(chainage, abs=0.01)
        assert geometry.stops[stop_id].end_m - geometry.stops[stop_id].start_m >= cfg.train.length_m


def test_stop_chainages_helper(cache):
    got = traffic.stop_chainages(DEMO, cache)
    assert list(got) == list(NOMINAL_STOPS)
    assert got == pytest.approx({k: float(v) for k, v in NOMINAL_STOPS.items()}, abs=0.01)


def test_network_build_is_cached_by_input_hash(cache, tmp_path):
    net = traffic.build_network(DEMO, cache)
    mtime = net.stat().st_mtime_ns
    assert traffic.build_network(DEMO, cache) == net and net.stat().st_mtime_ns == mtime
    assert not list(cache.glob("*.tmp*"))
    # A changed input builds a different file.
    route = copy_route(tmp_path)
    edg = route / "sumo" / "demo.edg.xml"
    edg.write_text(edg.read_text().replace('speed="13.89"', 'speed="11.11"'))
    assert traffic.build_network(route, cache) != net


# --- trajectories --------------------------------------------------------------------------


def test_result_layout(runs):
    assert list(runs.columns) == ["pattern", "day_type", "band", "trip", "seed",
                                  "vehicles_per_hour", *traffic.TRAJECTORY_COLUMNS]
    assert set(runs["pattern"]) == {PEAK["pattern"], OFFPEAK["pattern"]}
    for _, trip, df in trips(runs):
        assert df["seed"].iloc[0] == BASE_SEED + trip
        assert df["time_s"].iloc[0] == 0.0
        np.testing.assert_allclose(np.diff(df["time_s"]), 0.5)  # step_length_s
    assert runs.loc[runs["band"] == "am_peak", "vehicles_per_hour"].eq(1400).all()
    assert runs.loc[runs["band"] == "midday", "vehicles_per_hour"].eq(700).all()


def test_chainage_never_decreases_and_spans_the_route(runs, geometry, cfg):
    for _, _, df in trips(runs):
        x = df["chainage_m"].to_numpy()
        assert np.all(np.diff(x) >= 0.0)
        # Enters with its rear at the route start (front at its length, plus SUMO's 0.1 m).
        assert x[0] == pytest.approx(cfg.train.length_m, abs=0.2)
        # Last sample is within one step of the end; the next step leaves the network.
        assert geometry.length_m - x[-1] <= cfg.train.max_speed_m_s * 0.5 + 1e-6


def test_chainage_agrees_with_the_edge_reported(runs, geometry):
    # The odometer-based chainage and the network's edge offsets are independent: they must
    # put every sample inside the edge (or junction lane) SUMO says the train is on.
    ends = dict(zip(geometry.edge_start_m, list(geometry.edge_start_m.values())[1:] + [geometry.length_m]))
    for _, _, df in trips(runs):
        start = df["edge"].map(geometry.edge_start_m)
        end = df["edge"].map(ends)
        assert start.notna().all(), set(df["edge"]) - set(geometry.edge_start_m)
        assert (df["chainage_m"] >= start - 1e-6).all() and (df["chainage_m"] <= end + 1e-6).all()


def test_speed_within_zero_and_top_speed(runs):
    assert runs["speed_m_s"].min() >= 0.0
    assert runs["speed_m_s"].max() <= 70.0 / 3.6 + 1e-9
    # The arterial is signed 70 km/h, so the train does reach its top speed.
    assert runs["speed_m_s"].max() == pytest.approx(19.44, abs=0.01)


def test_acceleration_within_vehicle_limits(runs, cfg):
    tr = cfg.train
    a = runs["accel_m_s2"]
    assert a.max() <= tr.accel_m_s2 + 1e-9
    assert a.min() >= -tr.emergency_decel_m_s2 - 1e-9
    # Braking harder than service braking is rare (cars cutting in); red lights and stops
    # are braked for with service braking (--tls.yellow.min-decel, see TrainVehicleType).
    assert (a < -tr.decel_m_s2 - 1e-6).mean() < 0.02
    for _, _, df in trips(runs):
        # Oracle: SUMO's acceleration is the speed change over the last step.
        v = df["speed_m_s"].to_numpy()
        np.testing.assert_allclose(np.diff(v) / 0.5, df["accel_m_s2"].to_numpy()[1:], atol=1e-9)


def test_train_stands_at_each_stop_for_its_dwell(runs, geometry):
    for pattern, trip, df in trips(runs):
        visited = [s for s in dict.fromkeys(df["stop_id"]) if s]
        assert visited == list(DWELL), (pattern, trip)
        for stop_id, dwell in DWELL.items():
            at = df[df["stop_id"] == stop_id]
            # Consecutive samples, standing time = dwell rounded up to the 0.5 s step.
            assert np.all(np.diff(at.index) == 1)
            assert len(at) * 0.5 == pytest.approx(np.ceil(dwell / 0.5) * 0.5), (pattern, trip, stop_id)
            # Standing still, front at the platform's far end (SUMO's stopping point).
            assert at["chainage_m"].max() - at["chainage_m"].min() < 1e-9
            stop = geometry.stops[stop_id]
            assert at["chainage_m"].iloc[0] == pytest.approx(stop.end_m, abs=0.01)
            # The first sample carries the speed of the step that ended at the stopping point
            # (below one step of service braking), then the train stands at exactly 0 m/s.
            assert at["speed_m_s"].iloc[0] <= 1.2 * 0.5 + 1e-9
            assert (at["speed_m_s"].iloc[1:] == 0.0).all()


def test_peak_traffic_slows_the_train(runs):
    mean_speed = runs.groupby(["pattern", "trip"])["speed_m_s"].mean().unstack("pattern")
    peak, offpeak = mean_speed[PEAK["pattern"]], mean_speed[OFFPEAK["pattern"]]
    # Same seeds in both patterns (same departure offsets): the difference is the traffic.
    assert peak.mean() < offpeak.mean()
    assert (peak < offpeak).all()


def test_same_seed_same_trajectory_different_seed_different(runs, cache):
    first = runs[(runs["pattern"] == PEAK["pattern"]) & (runs["trip"] == 0)]
    first = first[list(traffic.TRAJECTORY_COLUMNS)].reset_index(drop=True)
    again = traffic.simulate_trip(DEMO, PEAK["pattern"], "weekday", "am_peak", 1400, DWELL,
                                  BASE_SEED, cache)
    pd.testing.assert_frame_equal(again, first)
    assert again.attrs["seed"] == BASE_SEED and again.attrs["insert_s"] >= again.attrs["depart_s"]
    other = runs[(runs["pattern"] == PEAK["pattern"]) & (runs["trip"] == 1)]
    assert len(other) != len(first) or not np.array_equal(other["speed_m_s"], first["speed_m_s"])


def test_simulate_trip_is_safe_from_threads(runs, cache):
    # Each call runs SUMO in its own worker process, so concurrent calls from threads work and
    # give what the module's runs gave for the same seeds.
    from concurrent.futures import ThreadPoolExecutor

    def run(trip):
        return traffic.simulate_trip(DEMO, OFFPEAK["pattern"], "weekday", "midday", 700, DWELL,
                                     BASE_SEED + trip, cache)

    with ThreadPoolExecutor(2) as pool:
        got = list(pool.map(run, range(K)))
    for trip, df in enumerate(got):
        want = runs[(runs["pattern"] == OFFPEAK["pattern"]) & (runs["trip"] == trip)]
        pd.testing.assert_frame_equal(df, want[list(traffic.TRAJECTORY_COLUMNS)].reset_index(drop=True))


def _trip_in_pool_worker(cache: str) -> float:
    df = traffic.simulate_trip(DEMO, "p", "weekday", "early", 300, {"ST01": 10}, 3, cache)
    return float(df["chainage_m"].iloc[-1])


def test_simulate_trip_works_in_a_daemonic_pool_worker(cache):
    # multiprocessing.Pool and Dask workers are daemonic: they may not start multiprocessing
    # children, so the worker is a plain subprocess.
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(1) as pool:
        end = pool.apply(_trip_in_pool_worker, (str(cache),))
    assert end > 4150.0


def test_caller_process_never_loads_libsumo(runs):
    assert "libsumo" not in sys.modules


def test_the_sumo_worker_loads_none_of_the_pipelines_heavy_libraries(cache, tmp_path):
    # The worker process lives for the whole SUMO simulation: it unpickles the plan the
    # calling process made and runs pipeline.sumo_trip, without pandas, pyarrow, scipy, numba
    # or the pipeline's config (which imports the physics models).
    import pickle

    spec = traffic._prepare(DEMO, "p", 300.0, DWELL, 3, cache)
    plan, depart = traffic._trip_plan(spec, tmp_path)
    assert depart > 0 and (tmp_path / "trip.rou.xml").is_file()
    (tmp_path / "plan.pkl").write_bytes(pickle.dumps(plan))
    code = textwrap.dedent(f"""
        import pickle, sys
        import pipeline.sumo_trip
        with open({str(tmp_path / "plan.pkl")!r}, "rb") as f:
            plan = pickle.load(f)
        heavy = ("pandas", "pyarrow", "scipy", "numba", "pipeline.config", "pipeline.traffic",
                 "sumolib", "models.road")
        print(sorted(m for m in heavy if m in sys.modules), type(plan).__name__)
    """)
    root = str(Path(__file__).resolve().parents[1])
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, cwd=root)
    assert proc.stdout.split() == ["[]", "TripPlan"], proc.stderr


def test_parquet_works_in_a_process_that_imported_libsumo(tmp_path):
    # platform.md: libsumo vendors its own libarrow; check pyarrow still writes and reads there.
    code = textwrap.dedent(f"""
        import libsumo, pandas as pd
        pd.DataFrame({{"a": [1.0, 2.0]}}).to_parquet({str(tmp_path / "x.parquet")!r})
        assert pd.read_parquet({str(tmp_path / "x.parquet")!r})["a"].tolist() == [1.0, 2.0]
        print("roundtrip ok", flush=True)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "roundtrip ok" in proc.stdout, proc.stderr
    # Rarely (once in a fresh-clone CI run under load, in none of 44 runs by hand) such a
    # process aborts *at exit* with "terminate called without an active exception" (SIGABRT),
    # after the roundtrip: the C++ runtime of libsumo's vendored libarrow tearing down. The pipeline never writes Parquet
    # in a libsumo process, and the SUMO worker's result is read from its file whatever its
    # exit code (pipeline.traffic._run_in_worker), so only that exit abort is tolerated here.
    if proc.returncode != 0:
        assert proc.returncode == -6 and "terminate called" in proc.stderr, proc.stderr


# --- bad config ----------------------------------------------------------------------------


def copy_route(tmp_path: Path) -> Path:
    route = tmp_path / "route"
    shutil.copytree(DEMO, route)
    return route


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_unknown_edge_in_route_edges_is_named(tmp_path, cache):
    route = copy_route(tmp_path)
    edit(route / "route.toml", '"EB2", "EB3"', '"EB2x", "EB3"')
    with pytest.raises(TrafficConfigError, match=r"route_edges.*unknown edge 'EB2x'.*did you mean EB2"):
        traffic.route_geometry(route, cache)
    with pytest.raises(TrafficConfigError, match="EB2x"):
        traffic.simulate_trip(route, "p", "weekday", "midday", 700, DWELL, 1, cache)


def test_unconnected_route_edges_are_named(tmp_path, cache):
    route = copy_route(tmp_path)
    edit(route / "route.toml", '"EB2", "EB3"', '"EB3"')
    with pytest.raises(TrafficConfigError, match="no connection from edge 'EB1' to the next edge 'EB3'"):
        traffic.route_geometry(route, cache)


def test_unknown_stop_id_in_dwell_is_named(cache):
    with pytest.raises(TrafficConfigError, match=r"unknown stop_id 'ST07'.*demo\.add\.xml"):
        traffic.simulate_trip(DEMO, "p", "weekday", "midday", 700, {**DWELL, "ST07": 20}, 1, cache)
    with pytest.raises(TrafficConfigError, match=r"dwell_s\['ST02'\]"):
        traffic.simulate_trip(DEMO, "p", "weekday", "midday", 700, {**DWELL, "ST02": -5}, 1, cache)


def test_bus_stop_off_the_route_is_named(tmp_path, cache):
    route = copy_route(tmp_path)
    edit(route / "sumo" / "demo.add.xml", 'id="ST04" name="ST04" lane="EB3_0"',
         'id="ST04" name="ST04" lane="WB3_0"')
    with pytest.raises(TrafficConfigError, match=r"busStop 'ST04' is on lane 'WB3_0'.*not in route_edges"):
        traffic.route_geometry(route, cache)


def test_netconvert_failure_names_file_and_id(tmp_path, cache):
    route = copy_route(tmp_path)
    edit(route / "sumo" / "demo.edg.xml", 'from="J2" to="J3"', 'from="J2" to="J9"')
    with pytest.raises(TrafficConfigError) as err:
        traffic.build_network(route, cache)
    msg = str(err.value)
    assert "netconvert failed" in msg and "demo.edg.xml" in msg and "J9" in msg


def test_sumo_start_failure_quotes_sumo(tmp_path, cache):
    route = copy_route(tmp_path)
    edit(route / "sumo" / "demo.add.xml", "</additional>",
         '<chargingStation id="CS1" lane="nope_0" startPos="0" endPos="10"/></additional>')
    with pytest.raises(traffic.TrafficSimulationError,
                       match=r"(?s)SUMO could not start.*demo\.add\.xml.*lane nope_0.*'CS1'"):
        traffic.simulate_trip(route, "p", "weekday", "early", 300, {"ST01": 10}, 1, cache)


def test_stuck_train_is_reported_with_its_position(tmp_path, cache):
    route = copy_route(tmp_path)
    edit(route / "route.toml", "max_trip_s = 1800", "max_trip_s = 40")
    with pytest.raises(traffic.TrafficSimulationError,
                       match=r"did not reach the end of the route within max_trip_s = 40 s.*chainage \d+ m on edge 'EB0'"):
        traffic.simulate_trip(route, "p", "weekday", "early", 300, {"ST01": 30}, 1, cache)


def test_missing_input_file_is_named(tmp_path):
    route = copy_route(tmp_path)
    os.remove(route / "sumo" / "demo.tll.xml")
    with pytest.raises(ConfigError, match=r"field 'sumo\.tll': file .*demo\.tll\.xml does not exist"):
        load_route(route)


def test_unknown_sumo_key_and_demand_band_are_named(tmp_path, cfg):
    route = copy_route(tmp_path)
    edit(route / "route.toml", "warmup_s = 300", "warm_up_s = 300")
    with pytest.raises(ConfigError, match=r"unknown key 'sumo\.warm_up_s': did you mean warmup_s\?"):
        load_route(route)
    with pytest.raises(ConfigError, match=r"day_type='weekday', band='night'"):
        cfg.vehicles_per_hour("weekday", "night")


def test_train_parameters_are_validated():
    assert TrainVehicleType.from_crrc_art().length_m == 31.64
    with pytest.raises(ConfigError, match="emergency_decel_m_s2"):
        TrainVehicleType(decel_m_s2=3.0, emergency_decel_m_s2=2.5)
    with pytest.raises(ConfigError, match="train.accel_m_s2 must be > 0"):
        TrainVehicleType(accel_m_s2=0)


def test_train_enters_moving_by_default_and_from_rest_at_a_terminus(runs, cfg, tmp_path, cache):
    """``[sumo] train_entry``: "moving" (the demo's, and the default) inserts the train at the
    highest speed SUMO finds safe at the route's start, so the passes do not all accelerate
    from rest over its first metres; "standing" starts it from rest, as at a terminus. Both
    serve every stop (the moving entry still stops at ST01, 130-170 m in)."""
    assert cfg.train_entry == "moving"
    for pattern, trip, df in trips(runs):
        v0 = df["speed_m_s"].iloc[0]
        assert 3.0 < v0 <= cfg.train.max_speed_m_s + 1e-9, (pattern, trip, v0)
    route = copy_route(tmp_path)
    edit(route / "route.toml", 'train_entry = "moving"', 'train_entry = "standing"')
    standing = load_route(route).sumo
    assert standing.train_entry == "standing"
    df = traffic.simulate_trip(standing, "p", "weekday", "midday", 700, DWELL, BASE_SEED, cache)
    assert df["speed_m_s"].iloc[0] == 0.0
    assert df["speed_m_s"].iloc[1] == pytest.approx(standing.train.accel_m_s2 * 0.5)
    assert [s for s in dict.fromkeys(df["stop_id"]) if s] == list(DWELL)
    moving = runs[(runs["pattern"] == OFFPEAK["pattern"]) & (runs["trip"] == 0)]
    # the same trip otherwise: the moving train reaches the first stop sooner
    first = lambda d: d.loc[d["stop_id"] == "ST01", "time_s"].iloc[0]  # noqa: E731
    assert first(moving) < first(df)


def test_unknown_train_entry_is_named_with_the_allowed_values(tmp_path):
    route = copy_route(tmp_path)
    edit(route / "route.toml", 'train_entry = "moving"', 'train_entry = "rolling"')
    with pytest.raises(ConfigError, match=r"field 'sumo\.train_entry': allowed values moving, "
                                          r"standing; got 'rolling'"):
        load_route(route)


# --------------------------------------------------------------------------------------------
# The traffic state at the signals ahead of the train
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def approaches(cfg, cache):
    net = build_network(cfg, cache)
    return traffic.route_approaches(net, traffic.route_geometry(cfg, cache))


def test_approaches_are_the_route_movement_at_each_signal(cfg, cache, approaches):
    geo = traffic.route_geometry(cfg, cache)
    net = read_net(str(build_network(cfg, cache)))
    assert [a.tls_id for a in approaches] == [s.tls_id for s in geo.signals]
    assert [a.chainage_m for a in approaches] == [s.chainage_m for s in geo.signals]
    edges = cfg.route_edges
    for tls, links, lanes, edge, *_ in approaches:
        nxt = edges[edges.index(edge) + 1]
        # every lane of the approach edge that leads on along the route, each link the signal's
        assert lanes == tuple(sorted(ln.getID() for ln in net.getEdge(edge).getLanes()
                                     if any(c.getTo().getID() == nxt for c in ln.getOutgoing())))
        conns = [c for ln in net.getEdge(edge).getLanes() for c in ln.getOutgoing()
                 if c.getTo().getID() == nxt]
        assert links == tuple(sorted(c.getTLLinkIndex() for c in conns))
        assert all(c.getTLSID() == tls for c in conns)
    # a car's free-flow time grows along the route, at most the lane speeds'
    free = np.array([a.from_s for a in approaches])
    assert np.all(np.diff(free) > 0)
    assert free[0] >= approaches[0].chainage_m / max(net.getEdge(e).getSpeed() for e in edges)


def test_traffic_state_from_ends_of_green():
    appr = (Approach("J1", (0,), ("a_0", "a_1"), "a", 100.0, 5.0, 0),
            Approach("J2", (0,), ("b_0",), "b", 900.0, 60.0, 1))
    ends = np.array([[90, 0, 0], [180, 0, 4], [150, 1, 1], [240, 1, 0]], dtype=float)
    st = traffic.traffic_state(ends, appr)
    assert st["green_ends"] == 4
    assert st["cycle_failure_share"] == 0.5
    # per lane: 0/2, 4/2, 1/1, 0/1
    assert st["residual_queue_veh_per_lane"] == pytest.approx((0 + 2 + 1 + 0) / 4)
    assert st["saturated"] is None  # too few ends of green to tell
    many = np.array([[90 * k, k % 2, 1 if k % 3 else 0] for k in range(12)], dtype=float)
    st = traffic.traffic_state(many, appr)
    assert st["cycle_failure_share"] == pytest.approx(8 / 12) and st["saturated"] is True
    many[:, 2] = 0
    assert traffic.traffic_state(many, appr)["saturated"] is False
    empty = traffic.traffic_state(np.empty((0, 3)), appr)
    assert empty["green_ends"] == 0 and np.isnan(empty["cycle_failure_share"])
    assert empty["saturated"] is None


def _cycle_s(net_file: Path, tls: str) -> float:
    for tl in ET.parse(net_file).getroot().iter("tlLogic"):
        if tl.get("id") == tls:
            return sum(float(p.get("duration")) for p in tl.iter("phase"))
    raise AssertionError(tls)


def test_a_trip_records_every_end_of_green_and_the_queues_grow_with_the_demand(cfg, cache,
                                                                              approaches):
    light = traffic.simulate_trip(cfg, "p", "d", "b", 0.0, DWELL, 3, cache_dir=cache)
    heavy = traffic.simulate_trip(cfg, "p", "d", "b", 1800.0, DWELL, 3, cache_dir=cache)
    for df in (light, heavy):
        st = df.attrs["traffic_state"]
        assert st["green_ends"] >= len(approaches)
    # no background: nothing queues as a green ends (the train's own approach is not observed)
    assert light.attrs["traffic_state"]["cycle_failure_share"] == 0.0
    assert light.attrs["traffic_state"]["residual_queue_veh_per_lane"] == 0.0
    st = heavy.attrs["traffic_state"]
    assert st["cycle_failure_share"] > 0.0 and st["residual_queue_veh_per_lane"] > 0.0


def test_ends_of_green_are_one_cycle_apart_and_stop_when_the_train_passes(cfg, cache,
                                                                         approaches):
    net = build_network(cfg, cache)
    spec = traffic._prepare(cfg, "p", 900.0, DWELL, 5, cache)
    out = traffic._run_in_worker(spec)
    ends = out["_green_ends"]
    t_ins = float(out["_insert_s"][0])
    for j, (tls, *_rest, chain, _free, _index) in enumerate(approaches):
        t = ends[ends[:, 1] == j, 0]
        assert len(t) > 0, tls
        # read at SUMO's predicted switches: none missed (static programs)
        np.testing.assert_allclose(np.diff(t), _cycle_s(net, tls))
        passed = t_ins + out["time_s"][np.searchsorted(out["chainage_m"], chain)]
        assert t.max() <= passed


def test_the_report_notes_saturated_trips_only():
    rows = pd.DataFrame({"pattern": ["wd.am", "wd.am", "wd.op"], "trip": [0, 1, 0],
                         "vehicles_per_hour": [1350.0, 1350.0, 600.0],
                         "cycle_failure_share": [0.62, 0.4, 0.02],
                         "saturated": pd.array([True, False, None], dtype="boolean")})
    note = saturation_note(rows)
    assert "1 of 3 sample trips" in note and "wd.am (1 of 2 trips, 1,350 veh/h, 62 %" in note
    assert "wd.op" not in note
    rows["saturated"] = pd.array([False, False, None], dtype="boolean")
    assert saturation_note(rows) == ""
    assert saturation_note(rows.iloc[:0]) == ""
