"""validate runs every check run runs (issue 13): each check has a failing fixture with its
exact message, checked through ``prepare`` (what ``run`` calls first) and, for one of them,
through the ``validate`` command's exit code; then the SUMO checks of ``validate``: a signal
plan that holds the train, a teleport at a red signal named as such, a user's background route
file that cannot be routed."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from models.errors import InputError
from pipeline import checks, traffic
from pipeline.assess import prepare

from .conftest import DEMO

TRACKWEAR = Path(sys.executable).with_name("trackwear")


def copy_demo(tmp_path: Path) -> Path:
    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    return route


def edit(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))


def test_demo_passes_every_check():
    plan = prepare(DEMO)
    assert plan.seeds == 3 and len(plan.traffic_jobs) == 10 * plan.seeds  # 10 patterns


def test_served_stop_without_bus_stop(tmp_path):
    route = copy_demo(tmp_path)
    add = route / "sumo" / "demo.add.xml"
    edit(add, '    <busStop id="ST03" name="ST03" lane="EB2_0" startPos="322.80" endPos="362.80" '
              'friendlyPos="false"/>  <!-- chainage 1600 m -->\n', "")
    with pytest.raises(InputError) as e:
        prepare(route)
    assert str(e.value) == (
        f"{add.resolve()}: no <busStop> for GTFS stop(s) 'ST03' (Central Interchange) served by route "
        "'ART1' direction 0 (stop_times.txt); every served stop needs a <busStop "
        "id=\"<stop_id>\"> on the route's lanes (busStops there: ST01, ST02, ST04, ST05, ST06)")
    # the command: exit 2, the same message, no traceback, nothing simulated
    r = subprocess.run([str(TRACKWEAR), "validate", str(route)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and str(e.value) in r.stderr and "Traceback" not in r.stderr


def test_bus_stops_out_of_stop_sequence_order(tmp_path):
    route = copy_demo(tmp_path)
    add = route / "sumo" / "demo.add.xml"
    edit(add, 'busStop id="ST02" name="ST02"', 'busStop id="STX" name="STX"')
    edit(add, 'busStop id="ST03" name="ST03"', 'busStop id="ST02" name="ST02"')
    edit(add, 'busStop id="STX" name="STX"', 'busStop id="ST03" name="ST03"')
    with pytest.raises(InputError) as e:
        prepare(route)
    assert str(e.value) == (
        f"{add.resolve()}: bus stops out of stop_sequence order: route 'ART1' direction 0 "
        "(pattern weekday.early) visits 'ST02' before 'ST03', but along [sumo] route_edges "
        "'ST03' is at chainage 900 m and 'ST02' at 1600 m")


def test_direction_inconsistent_with_the_edges(tmp_path):
    route = copy_demo(tmp_path)
    edit(route / "route.toml", "direction_id = 0", "direction_id = 1")
    with pytest.raises(InputError) as e:
        prepare(route)
    assert str(e.value) == (
        f"{(route / 'route.toml').resolve()}: timetable.direction_id = 1: its trips visit the "
        "stops in the reverse order of [sumo] route_edges (first stop 'ST06' is at chainage "
        "3900 m, last 'ST01' at 150 m): the edges are the other direction's; use that "
        "direction's edges and bus stops, or the other direction_id")


@pytest.mark.parametrize("end, what", [
    (4070, "ends 130.0 m short of the route's end (chainage_end_m = 4070 m"),
    (9200, "runs 5000.0 m past the route's end (chainage_end_m = 9200 m"),
])
def test_segments_must_cover_the_route_exactly(tmp_path, end, what):
    route = copy_demo(tmp_path)
    edit(route / "route.toml", "chainage_start_m = 3500\nchainage_end_m = 4200",
         f"chainage_start_m = 3500\nchainage_end_m = {end}")
    with pytest.raises(InputError) as e:
        prepare(route)
    assert str(e.value) == (
        f"{(route / 'route.toml').resolve()}: field 'segments[5].chainage_end_m': segment "
        f"'S06' {what}, route length 4200.0 m along the train's lanes, junction lanes "
        "included; `trackwear route-info` lists them): the segments must cover exactly "
        "[0, 4200.0] m")


def test_trip_outside_every_time_band(tmp_path):
    route = copy_demo(tmp_path)
    edit(route / "route.toml", 'name = "early"\nstart = "06:00:00"',
         'name = "early"\nstart = "06:10:00"')
    with pytest.raises(InputError) as e:
        prepare(route)
    msg = str(e.value)
    assert msg == (
        f"{(route / 'gtfs').resolve()}: 5 trip(s) of route 'ART1' direction 0 start outside "
        f"every [[timetable.time_bands]] of {(route / 'route.toml').resolve()} (early "
        "06:10:00-07:00:00, am_peak 07:00:00-09:00:00, midday 09:00:00-16:00:00, pm_peak "
        "16:00:00-19:00:00, evening 19:00:00-22:00:00): trip 'ART1_0_WKDY_060000' at 06:00:00, "
        "trip 'ART1_0_WKND_060000' at 06:00:00, trip 'ART1_0_WKND_060320' at 06:03:20, trip "
        "'ART1_0_WKDY_060500' at 06:05:00, trip 'ART1_0_WKND_060640' at 06:06:40; add or "
        "widen a band to cover them")
    assert "unassigned" not in msg


def test_weekday_in_no_day_type(tmp_path):
    route = copy_demo(tmp_path)
    edit(route / "route.toml", 'weekdays = ["saturday", "sunday"]', 'weekdays = ["saturday"]')
    with pytest.raises(InputError) as e:
        prepare(route)
    assert "has trips on sunday (first 2027-01-03), a weekday in no [[timetable.day_types]]" \
        in str(e.value)


# ---------------------------------------------------------------------------------------------
# SUMO checks of validate


def _long_red(route: Path, red_s: int) -> None:
    """J2's arterial approach red for red_s seconds from t = 0, then the usual program."""
    tll = route / "sumo" / "demo.tll.xml"
    edit(tll, '<tlLogic id="J2" type="static" programID="0" offset="25">\n',
         '<tlLogic id="J2" type="static" programID="0" offset="0">\n'
         f'        <phase duration="{red_s}" state="GGgrrrrGGgrrrr"/>\n')


def test_smoke_run_reports_a_signal_that_holds_the_train(tmp_path):
    route = copy_demo(tmp_path)
    _long_red(route, 280)
    edit(route / "route.toml", "max_trip_s = 1800", "max_trip_s = 1800\nmax_signal_wait_s = 60")
    plan = prepare(route)
    with pytest.raises(InputError) as e:
        checks.check_simulation(plan, tmp_path / "cache")
    msg = str(e.value)
    assert re.search(r": smoke run \(the train alone\): signal 'J2' at chainage 12[34]\d m held the "
                     r"train \d+ s, longer than \[sumo\] max_signal_wait_s = 60 s; the "
                     r"network's signal plan for that movement needs a shorter cycle", msg), msg


def test_teleport_at_a_red_signal_names_the_signal_not_gridlock(tmp_path):
    route = copy_demo(tmp_path)
    _long_red(route, 1000)
    plan = prepare(route)
    with pytest.raises(traffic.TrafficSimulationError) as e:
        checks.check_simulation(plan, tmp_path / "cache")
    msg = str(e.value)
    assert re.search(r"the train was teleported by SUMO near chainage 12[34]\d m on edge 'EB1'",
                     msg), msg
    assert "at the signal 'J2'" in msg and "gridlock" not in msg, msg


def test_smoke_run_of_the_demo_is_clean(tmp_path):
    smoke = checks.check_simulation(prepare(DEMO), tmp_path / "cache")
    assert smoke.stops_served == ("ST01", "ST02", "ST03", "ST04", "ST05", "ST06")
    assert not smoke.long_waits and 4150 < smoke.length_m <= 4200.5
    assert all(w.tls_id in {"J1", "J2", "J3", "J4", "J5"} for w in smoke.signal_waits)


def test_background_routes_file_that_cannot_be_routed(tmp_path):
    route = copy_demo(tmp_path)
    (route / "sumo" / "bad.rou.xml").write_text(
        '<routes><vType id="car" vClass="passenger"/>'
        '<vehicle id="v0" type="car" depart="0"><route edges="EB0 NOPE"/></vehicle></routes>')
    toml = route / "route.toml"
    text = toml.read_text()
    text = text.replace('cross_street_share = 0.1 ',
                        'background = "routes"\ncross_street_share = 0.1 ')
    text = re.sub(r"vehicles_per_hour = \d+", 'routes = "sumo/bad.rou.xml"', text)
    toml.write_text(text)
    plan = prepare(route)
    with pytest.raises(InputError) as e:
        checks.check_simulation(plan, tmp_path / "cache")
    assert "field 'sumo.demand[0].routes'" in str(e.value)
    assert "bad.rou.xml is not routable" in str(e.value) and "NOPE" in str(e.value)
