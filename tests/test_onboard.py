"""trackwear init-route on SUMO's OSM network of Adlershof (issue 13): both directions, each
stop on the lane the train drives (never the footway that OSM networks put at lane 0), the
feed's day types and bands, and bad input that leaves nothing behind."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pipeline import onboard
from pipeline.config import load_route
from pipeline.demand import sumo_tools_dir
from pipeline.sumo_network import read_net, route_geometry

from .conftest import REPO

TRACKWEAR = Path(sys.executable).with_name("trackwear")
FEED = REPO / "data" / "feeds" / "adlershof"
NET = sumo_tools_dir() / "game" / "DRT" / "osm.net.xml"


@pytest.fixture(scope="module")
def routes(tmp_path_factory):
    out = tmp_path_factory.mktemp("onboard") / "a1"
    return onboard.init_route(out, FEED, "A1", NET, "both")


def test_both_directions_are_route_folders(routes):
    assert [r.direction_id for r in routes] == [0, 1]
    assert [r.folder.name for r in routes] == ["direction_0", "direction_1"]
    assert [r.matched_by for r in routes] == ["shape", "stops"]  # direction 1 has no shape
    for r in routes:
        cfg = load_route(r.folder)
        assert cfg.sumo.net.name == "osm.net.xml.gz" and cfg.sumo.background == "random"
        assert cfg.timetable.direction_id == r.direction_id
        assert [(d.name, d.weekdays) for d in cfg.timetable.day_types] == [
            ("weekday", ("monday", "tuesday", "wednesday", "thursday", "friday")),
            ("saturday", ("saturday",))]
        assert [(b.name, b.start, b.end) for b in cfg.timetable.time_bands] == [
            ("t0700_0900", "07:00:00", "09:00:00"), ("t0900_1200", "09:00:00", "12:00:00")]
        assert cfg.segments[0].chainage_start_m == 0
        assert cfg.segments[-1].chainage_end_m == pytest.approx(r.geometry.length_m, abs=0.01)


def test_stops_are_on_the_trains_lane_in_timetable_order(routes):
    net = read_net(str(NET))
    for r in routes:
        geo = route_geometry(load_route(r.folder).sumo)
        ids = [s.stop_id for s in r.stops]
        assert list(geo.stops) == ids  # chainage order = stop_sequence order
        assert ids == sorted(ids, reverse=r.direction_id == 1)
        for s in r.stops:
            lane = net.getLane(s.lane)
            assert lane.allows("bus") and s.lane == geo.lanes[s.edge]
            assert not net.getEdge(s.edge).getLane(0).allows("bus")  # lane 0 is a footway here
            assert s.end_m - s.start_m >= 31.64 and s.offset_m < 10.0
        assert 2000 < geo.length_m < 2500 and len(geo.signals) >= 8


def test_bad_input_leaves_nothing_behind(tmp_path):
    far = sumo_tools_dir() / "game" / "fkk_in" / "ingolstadt.net.xml.gz"  # another city
    out = tmp_path / "x"
    r = subprocess.run([str(TRACKWEAR), "init-route", str(out), "--gtfs", str(FEED),
                        "--route-id", "A1", "--net", str(far)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2, r.stderr
    assert "stop 'A1-0-01' is more than 240 m from any lane of the network a bus may use" \
        in r.stderr
    assert list(tmp_path.iterdir()) == []
    r = subprocess.run([str(TRACKWEAR), "init-route", str(out), "--gtfs", str(FEED),
                        "--route-id", "B9", "--net", str(NET)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2 and "route_id 'B9' is not in the feed (routes: A1)" in r.stderr
    assert list(tmp_path.iterdir()) == []
