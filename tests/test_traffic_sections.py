"""A trip simulated in sections (``[sumo] section_m``): each section a SUMO simulation of its own
with the background traffic of its stretch of the corridor, joined at served stops.

The demo route (4.2 km) in sections of 1.5 km is cut at ST03 and ST05. The train alone gives
the whole trip's trajectory to round-off (the join loses nothing: same clock, same signal
phases, the same step to move off); in traffic, the joined trip is one continuous trajectory
that serves every stop for its dwell.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline import traffic
from pipeline.config import ConfigError, load_route
from pipeline.demand import od_table, window_od
from pipeline.sumo_network import build_network, read_net

DEMO = Path(__file__).resolve().parents[1] / "data" / "routes" / "demo"
# 22.25 s and 15.0 s: dwells off and on the 0.5 s step grid
DWELL = {"ST01": 20.0, "ST02": 35.0, "ST03": 22.25, "ST04": 30.0, "ST05": 15.0, "ST06": 40.0}
SEED = 11


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("sumo-cache")


@pytest.fixture(scope="module")
def cfg():
    return load_route(DEMO).sumo


@pytest.fixture(scope="module")
def sectioned(cfg):
    return dataclasses.replace(cfg, section_m=1500.0)


@pytest.fixture(scope="module")
def geometry(cfg, cache):
    return traffic.route_geometry(cfg, cache)


def test_sections_are_cut_at_served_stops_near_each_multiple_of_the_length(cfg, sectioned,
                                                                          geometry):
    served = tuple(DWELL.items())
    assert traffic.section_stops(cfg, geometry, served) == ()
    assert traffic.section_stops(sectioned, geometry, served) == ("ST03", "ST05")
    # a stop without dwell is not a cut (the sections join with the train at rest)
    no_st03 = tuple((s, 0.0 if s == "ST03" else d) for s, d in served)
    assert traffic.section_stops(sectioned, geometry, no_st03) == ("ST02", "ST05")
    # round(4200 / L) sections: 2 km make two (cut nearest 2100 m), 3 km one
    assert traffic.section_stops(dataclasses.replace(cfg, section_m=2000.0), geometry,
                                 served) == ("ST04",)
    assert traffic.section_stops(dataclasses.replace(cfg, section_m=3000.0), geometry,
                                 served) == ()


def test_the_train_alone_in_sections_drives_the_whole_trip(cfg, sectioned, cache):
    whole = traffic.simulate_trip(cfg, "p", "weekday", "midday", 0.0, DWELL, SEED, cache)
    parts = traffic.simulate_trip(sectioned, "p", "weekday", "midday", 0.0, DWELL, SEED, cache)
    assert [s["start_stop"] for s in parts.attrs["sections"]] == ["", "ST03", "ST05"]
    assert "sections" not in whole.attrs
    assert len(parts) == len(whole)
    for c in ("time_s", "chainage_m", "speed_m_s", "accel_m_s2"):
        np.testing.assert_allclose(parts[c], whole[c], rtol=0, atol=1e-9, err_msg=c)
    assert (parts["edge"] == whole["edge"]).all() and (parts["stop_id"] == whole["stop_id"]).all()
    waits = lambda d: [(w["tls_id"], round(w["chainage_m"], 6), w["wait_s"], w["time_s"])  # noqa: E731
                       for w in d.attrs["signal_waits"]]
    assert waits(parts) == waits(whole) and len(waits(whole)) >= 3
    assert parts.attrs["insert_s"] == whole.attrs["insert_s"]
    # validate's smoke run drives the sections as run will, and says where they are cut
    smoke = traffic.smoke_run(sectioned, DWELL, cache)
    assert smoke.sections == ("ST03", "ST05") and smoke.stops_served == tuple(DWELL)
    assert traffic.smoke_run(cfg, DWELL, cache).sections == ()


def test_a_sectioned_trip_in_traffic_is_one_continuous_trajectory(sectioned, cache, geometry):
    vph = sectioned.vehicles_per_hour("weekday", "am_peak")
    assert vph > 0
    df = traffic.simulate_trip(sectioned, "p", "weekday", "am_peak", vph, DWELL, SEED, cache)
    step = sectioned.step_length_s
    np.testing.assert_allclose(np.diff(df["time_s"]), step, rtol=0, atol=1e-9)
    dx = np.diff(df["chainage_m"])
    assert dx.min() >= 0.0 and dx.max() <= sectioned.train.max_speed_m_s * step + 1e-9
    assert np.abs(np.diff(df["speed_m_s"])).max() <= sectioned.train.emergency_decel_m_s2 * step + 1e-9
    assert df["chainage_m"].iloc[-1] == pytest.approx(geometry.length_m, abs=20.0)
    assert [s for s in dict.fromkeys(df["stop_id"]) if s] == list(DWELL)
    for stop, dwell in DWELL.items():
        at = df.loc[df["stop_id"] == stop, "time_s"]
        assert at.iloc[-1] - at.iloc[0] >= dwell - step - 1e-9, stop
    starts = [s["start_s"] for s in df.attrs["sections"]]
    assert starts[0] == 0.0 and np.all(np.diff(starts) > 0)
    # the same seed gives the same trip
    again = traffic.simulate_trip(sectioned, "p", "weekday", "am_peak", vph, DWELL, SEED, cache)
    assert again["chainage_m"].equals(df["chainage_m"]) and again["time_s"].equals(df["time_s"])


def test_a_sections_traffic_is_the_corridors_within_its_stretch(cfg, cache, geometry):
    """window_od keeps each path's part inside the stretch at the path's rate, so every edge
    there carries the whole table's flow, and no car enters or leaves elsewhere."""
    net_file = build_network(cfg, cache)
    full = od_table(cfg, net_file)
    lo, hi = 1000.0, 2500.0
    part = window_od(full, net_file, geometry, lo, hi)
    assert 0 < len(part) < len(full)
    net = read_net(str(net_file))
    route_nodes = {net.getEdge(e).getFromNode().getID(): geometry.edge_start_m[e]
                   for e in geometry.route_edges}

    def flows(table):
        f: dict[str, float] = {}
        for rate, edges in table:
            for e in edges:
                f[e] = f.get(e, 0.0) + rate
        return f

    f_full, f_part = flows(full), flows(part)
    for e, rate in f_part.items():
        assert rate == pytest.approx(f_full[e]), e
        for node in (net.getEdge(e).getFromNode().getID(), net.getEdge(e).getToNode().getID()):
            if node in route_nodes:
                assert lo <= route_nodes[node] <= hi, (e, node)
    inside = [e for e in geometry.route_edges
              if lo <= geometry.edge_start_m[e] and e in f_part]
    assert inside, "the route's own edges in the stretch carry traffic"


def test_sections_need_the_arterial_background(tmp_path):
    route = tmp_path / "route"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    text = toml.read_text()
    anchor = "max_trip_s = 1800"
    assert anchor in text
    toml.write_text(text.replace(anchor, 'section_m = 1500\nbackground = "random"\n' + anchor))
    with pytest.raises(ConfigError, match=r"field 'sumo\.section_m': sections need "
                                          r"sumo\.background = \"arterial\".*here 'random'"):
        load_route(route)
    toml.write_text(text.replace(anchor, "section_m = -5\n" + anchor))
    with pytest.raises(ConfigError, match=r"sumo\.section_m"):
        load_route(route)
    toml.write_text(text.replace(anchor, "section_m = 1500\n" + anchor))
    assert load_route(route).sumo.section_m == 1500.0


def test_a_train_inserted_late_at_its_start_stop_stood_there_meanwhile():
    """_join_sections: section 2's train entered its stop 1.5 s after the step at which it
    moved off there in section 1 (a car stood on its place): those steps are rest rows at the
    stop, on the first section's clock, and section 2's earlier rows are not used."""
    def piece(t, x, v, insert, edge, stop):
        n = len(t)
        return {"time_s": np.asarray(t, float) - insert, "chainage_m": np.asarray(x, float),
                "speed_m_s": np.asarray(v, float), "accel_m_s2": np.zeros(n),
                "edge": np.full(n, edge, dtype=object), "stop_id": np.asarray(stop, dtype=object),
                "_insert_s": np.asarray([insert]), "_signal_waits": [],
                "_depart_s": np.asarray([insert - 0.5])}

    one = piece([10.0, 10.5, 11.0], [30.0, 35.0, 40.0], [10.0, 5.0, 0.0], 10.0, "A",
                ["", "", "S"])
    two = piece([13.0, 13.5], [40.0, 40.5], [0.0, 1.0], 13.0, "B", ["S", ""])
    s1 = traffic._Section(0, end_stop="S")
    s2 = traffic._Section(1, "S", arrive_s=11.0, move_s=11.5)
    out = traffic._join_sections([(s1, one), (s2, two)], 0.5)
    np.testing.assert_allclose(out["time_s"], [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5])
    np.testing.assert_allclose(out["chainage_m"], [30, 35, 40, 40, 40, 40, 40, 40.5])
    np.testing.assert_allclose(out["speed_m_s"], [10, 5, 0, 0, 0, 0, 0, 1])
    assert list(out["stop_id"]) == ["", "", "S", "S", "S", "S", "S", ""]
    assert list(out["edge"]) == ["A"] * 3 + ["B"] * 5
    assert out["_sections"] == [("", 10.0), ("S", 11.5)]
