"""Background traffic on a real OSM network (issue 13): SUMO's randomTrips + duarouter for
passenger cars never put a car where its class is not allowed (footways, service roads closed
to cars, tram track), and SUMO inserts and drives every car without a permission error."""

from __future__ import annotations

import subprocess
import types
import xml.etree.ElementTree as ET

import pytest

from pipeline.demand import CAR_VCLASS, random_background, sumo_tools_dir
from pipeline.sumo_network import read_net, sumo_binary

NET = sumo_tools_dir() / "game" / "DRT" / "osm.net.xml"


@pytest.fixture(scope="module")
def net():
    return read_net(str(NET))


def test_the_network_has_edges_cars_may_not_use(net):
    types_ = {e.getType() for e in net.getEdges() if not e.allows(CAR_VCLASS)}
    assert {"highway.footway", "railway.tram"} <= types_
    assert any(e.getType() == "highway.service" and not e.allows(CAR_VCLASS)
               for e in net.getEdges())
    closed = sum(not e.allows(CAR_VCLASS) for e in net.getEdges())
    assert closed > 0.3 * len(net.getEdges())  # a random edge choice would hit one often


def test_random_background_uses_only_lanes_cars_may_use(net, tmp_path):
    cfg = types.SimpleNamespace(fringe_factor=5.0)
    rou = random_background(cfg, NET, 1200.0, 900.0, seed=3, folder=tmp_path)
    root = ET.parse(rou).getroot()
    vehicles = root.findall("vehicle")
    assert len(vehicles) > 150  # 1200 veh/h over 900 s, less the unroutable trips
    for v in vehicles:
        edges = v.find("route").get("edges").split()
        bad = [e for e in edges if not net.getEdge(e).allows(CAR_VCLASS)]
        assert not bad, (v.get("id"), bad)
    # SUMO itself: every car inserted on a lane that allows passenger cars, no permission error
    info, log = tmp_path / "tripinfo.xml", tmp_path / "sumo.log"
    proc = subprocess.run([sumo_binary("sumo"), "--net-file", str(NET), "--route-files", str(rou),
                           "--end", "2400", "--tripinfo-output", str(info), "--log", str(log),
                           "--no-step-log", "true"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = log.read_text()
    assert "not allowed" not in text and "No connection" not in text, text[-2000:]
    trips = ET.parse(info).getroot().findall("tripinfo")
    assert len(trips) > 0.8 * len(vehicles)
    for t in trips:
        assert net.getLane(t.get("departLane")).allows(CAR_VCLASS), t.attrib
        assert net.getLane(t.get("arrivalLane")).allows(CAR_VCLASS), t.attrib
