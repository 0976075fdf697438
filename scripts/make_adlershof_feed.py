"""Write the tutorial's GTFS feed: a bus line on SUMO's own OSM network of Berlin-Adlershof.

``python scripts/make_adlershof_feed.py [OUT_DIR]`` (default ``data/feeds/adlershof``).

The network is ``tools/game/DRT/osm.net.xml`` of the eclipse-sumo package (an OSM extract of
Adlershof, UTM zone 33, with footways, service roads and tram track). The line "A1" is made up
for trackwear's tutorial and tests; it follows Adlergestell and Rudower Chaussee both ways:

* direction 0: Adlergestell -> Rudower Chaussee (west end), with shapes.txt;
* direction 1: back, without shapes (so ``init-route`` matches it from its stops alone).

Stops are placed 4 m to the kerb side of the rightmost lane a bus may use, near the middle of
chosen edges, with a few metres of deterministic scatter (GTFS stop coordinates are rarely
better), and converted to WGS84 through the network's own projection.

Service (frequencies.txt, exact_times 0): weekdays every 10 min 07:00-09:00 and every 20 min
09:00-12:00; Saturdays every 20 min 09:00-12:00; no Sunday service. Berlin's public holidays
that fall on a weekday run the Saturday service (calendar_dates.txt: WKDY removed, SAT added),
2027-2036. The files are committed; this script documents how they were made.
"""

from __future__ import annotations

import csv
import datetime as dt
import math
import sys
from pathlib import Path

import sumolib

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.demand import sumo_tools_dir  # noqa: E402

NET = sumo_tools_dir() / "game" / "DRT" / "osm.net.xml"

#: (edge, fraction along its bus lane, stop_id, name) per direction, in driving order
STOPS = {
    0: [("153021549", 0.55, "A1-0-01", "Adlergestell/Glienicker Weg"),
        ("670062912#1", 0.5, "A1-0-02", "Rudower Chaussee/Wegedornstr."),
        ("670062907#6", 0.5, "A1-0-03", "Rudower Chaussee/Kekulestr."),
        ("143308546#7", 0.5, "A1-0-04", "Rudower Chaussee/Max-Born-Str."),
        ("143308532#2", 0.5, "A1-0-05", "Rudower Chaussee/Newtonstr."),
        ("143308532#5", 0.75, "A1-0-06", "Rudower Chaussee West")],
    1: [("46039050#0", 0.3, "A1-1-06", "Rudower Chaussee West"),
        ("46039050#4", 0.5, "A1-1-05", "Rudower Chaussee/Newtonstr."),
        ("143308542#8", 0.5, "A1-1-04", "Rudower Chaussee/Max-Born-Str."),
        ("143308542#11", 0.5, "A1-1-03", "Rudower Chaussee/Kekulestr."),
        ("143308549#1", 0.5, "A1-1-02", "Rudower Chaussee/Wegedornstr."),
        ("461514282#1", 0.6, "A1-1-01", "Adlergestell/Glienicker Weg")],
}
ENDS = {0: ("153021549", "143308532#5"), 1: ("46039050#0", "461514282#1")}


def bus_lane(edge):
    return next(ln for ln in edge.getLanes() if ln.allows("bus"))


def kerb_point(lane, pos: float, offset: float = 4.0) -> tuple[float, float]:
    """A point ``offset`` metres to the right of the lane's centre line at ``pos``."""
    shape = lane.getShape()
    x, y = sumolib.geomhelper.positionAtShapeOffset(shape, pos)
    x0, y0 = sumolib.geomhelper.positionAtShapeOffset(shape, max(pos - 2.0, 0.0))
    x1, y1 = sumolib.geomhelper.positionAtShapeOffset(shape, min(pos + 2.0, lane.getLength()))
    dx, dy = x1 - x0, y1 - y0
    norm = math.hypot(dx, dy) or 1.0
    return x + offset * dy / norm, y - offset * dx / norm  # to the right of travel


def easter(year: int) -> dt.date:
    """Gregorian Easter Sunday (anonymous algorithm)."""
    a, b, c = year % 19, year // 100, year % 100
    d, e = b // 4, b % 4
    f = (b + 8) // 25
    g = (b - f + 1) // 3
    h = (19 * a + b - d - g + 15) % 30
    i, k = c // 4, c % 4
    l = (32 + 2 * e + 2 * i - h - k) % 7
    m = (a + 11 * h + 22 * l) // 451
    month = (h + l - 7 * m + 114) // 31
    day = (h + l - 7 * m + 114) % 31 + 1
    return dt.date(year, month, day)


def berlin_holidays(year: int) -> list[dt.date]:
    e = easter(year)
    fixed = [dt.date(year, 1, 1), dt.date(year, 3, 8), dt.date(year, 5, 1),
             dt.date(year, 10, 3), dt.date(year, 12, 25), dt.date(year, 12, 26)]
    moving = [e - dt.timedelta(days=2), e + dt.timedelta(days=1), e + dt.timedelta(days=39),
              e + dt.timedelta(days=50)]
    return sorted(fixed + moving)


def write(path: Path, header: list[str], rows: list[list]) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def main(out: Path) -> None:
    net = sumolib.net.readNet(str(NET))
    out.mkdir(parents=True, exist_ok=True)
    stops, stop_times, trips, shapes, freq = [], [], [], [], []
    for direction, items in STOPS.items():
        a, b = (net.getEdge(e) for e in ENDS[direction])
        path, _ = net.getShortestPath(a, b, vClass="bus")
        along = {}
        pos = 0.0
        for e in path:
            along[e.getID()] = pos
            pos += bus_lane(e).getLength()
        offsets = []
        for k, (edge_id, frac, stop_id, name) in enumerate(items):
            lane = bus_lane(net.getEdge(edge_id))
            x, y = kerb_point(lane, frac * lane.getLength())
            x += 3.0 * math.sin(7.3 * k + direction)   # deterministic scatter of a few metres
            y += 3.0 * math.cos(5.1 * k + direction)
            lon, lat = net.convertXY2LonLat(x, y)
            stops.append([stop_id, name, f"{lat:.6f}", f"{lon:.6f}", "0"])
            offsets.append(along[edge_id] + frac * lane.getLength())
        for service in ("WKDY", "SAT"):
            trip_id = f"A1-{direction}-{service}"
            trips.append(["A1", service, trip_id, items[-1][3], direction,
                          "A1-0" if direction == 0 else ""])
            t = 0.0
            for k, (_edge, _, stop_id, _) in enumerate(items):
                if k:
                    t += (offsets[k] - offsets[k - 1]) / 7.0
                arr = t
                dep = t + (0.0 if k in (0, len(items) - 1) else 30.0)
                stop_times.append([trip_id, hms(7 * 3600 + arr), hms(7 * 3600 + dep), stop_id,
                                   k + 1, "0"])
                t = dep
            windows = ([("07:00:00", "09:00:00", 600), ("09:00:00", "12:00:00", 1200)]
                       if service == "WKDY" else [("09:00:00", "12:00:00", 1200)])
            for start, end, headway in windows:
                freq.append([trip_id, start, end, headway, 0])
        if direction == 0:
            pts, seq = [], 0
            for e in path:
                for x, y in bus_lane(e).getShape():
                    if pts and math.hypot(x - pts[-1][0], y - pts[-1][1]) < 20.0:
                        continue
                    pts.append((x, y))
            for x, y in pts:
                lon, lat = net.convertXY2LonLat(x, y)
                seq += 1
                shapes.append(["A1-0", f"{lat:.6f}", f"{lon:.6f}", seq])
    write(out / "agency.txt", ["agency_id", "agency_name", "agency_url", "agency_timezone",
                               "agency_lang"],
          [["TWA", "trackwear tutorial transit (fictional)", "https://example.org/trackwear",
            "Europe/Berlin", "de"]])
    write(out / "routes.txt", ["route_id", "agency_id", "route_short_name", "route_long_name",
                               "route_type"],
          [["A1", "TWA", "A1", "Adlergestell - Rudower Chaussee (tutorial line)", "3"]])
    write(out / "stops.txt", ["stop_id", "stop_name", "stop_lat", "stop_lon", "location_type"],
          stops)
    write(out / "trips.txt", ["route_id", "service_id", "trip_id", "trip_headsign",
                              "direction_id", "shape_id"], trips)
    write(out / "stop_times.txt", ["trip_id", "arrival_time", "departure_time", "stop_id",
                                   "stop_sequence", "timepoint"], stop_times)
    write(out / "frequencies.txt", ["trip_id", "start_time", "end_time", "headway_secs",
                                    "exact_times"], freq)
    write(out / "shapes.txt", ["shape_id", "shape_pt_lat", "shape_pt_lon", "shape_pt_sequence"],
          shapes)
    write(out / "calendar.txt", ["service_id", "monday", "tuesday", "wednesday", "thursday",
                                 "friday", "saturday", "sunday", "start_date", "end_date"],
          [["WKDY", 1, 1, 1, 1, 1, 0, 0, "20270101", "20361231"],
           ["SAT", 0, 0, 0, 0, 0, 1, 0, "20270101", "20361231"]])
    cd = []
    for year in range(2027, 2037):
        for day in berlin_holidays(year):
            if day.weekday() < 5:
                cd.append(["WKDY", day.strftime("%Y%m%d"), 2])
                cd.append(["SAT", day.strftime("%Y%m%d"), 1])
    write(out / "calendar_dates.txt", ["service_id", "date", "exception_type"], cd)
    print(f"wrote {out}: {len(stops)} stops, {len(trips)} template trips, {len(cd) // 2} "
          f"holidays on weekdays")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "data" / "feeds" / "adlershof")
