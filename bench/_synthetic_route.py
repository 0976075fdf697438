"""A synthetic route folder like the demo's, of any length: the generator of ``bench/scale.py``.

``python bench/_synthetic_route.py OUT_DIR --length-km 9 [--stops-per-km 1.4] ...`` writes one.

The route is built the way ``data/routes/demo`` is (its files are the model; its
``route.toml`` is read for everything that is not about the corridor's length):

* SUMO plain XML, built by ``netconvert`` with the pipeline's own options
  (:func:`pipeline.sumo_network.build_network`): a straight arterial W -> E along the x axis,
  2 lanes per direction at 70 km/h (EB0..EBn the train's route, WB0..WBn back), with
  ``signals`` four-arm junctions J1..Jn of type ``traffic_light``, each with a 300 m cross
  street north and south (1 lane per direction, 50 km/h). Junctions are spaced evenly with a
  seeded jitter of up to +-20 % of the spacing (at least 150 m apart).
* Fixed-time signal plans of the demo (90 s cycle: arterial green 47 s, yellow 4, all-red 2;
  cross street green 31 s, yellow 4, all-red 2; the same netconvert link indices), offsets
  seeded in steps of 5 s.
* ``stops`` bus stops (40 m platforms on the kerb lane EBk_0), ids ``ST01``.. equal to the
  GTFS stop_ids, evenly spaced from chainage 150 m to the end minus 300 m with a seeded jitter,
  kept 15 m clear of a lane's start and 60 m clear of the stop line at its end. Positions are
  lane positions on the *built* network: the generator builds it once, reads the chainage
  frame with :func:`pipeline.sumo_network.route_geometry` and then places stops and segments on
  it, so they agree with what ``validate`` checks (segments end within 1 m of the route's end).
* A GTFS feed as the demo's: agency, routes (ART1), stops (on a line in lon/lat near the demo's
  origin), shapes (both directions), calendar (one service per day type, 2027-2036), trips and
  stop_times in both directions (direction 0 is assessed) at 6 m/s between stops, dwell 30 s
  (45 s at every fourth stop), headways per day type and band (weekday peaks 2 min, weekday
  off-peak 5 min, weekend 200 s as in the demo).
* ``route.toml``: day types x time bands (5 bands and 2 day types are the demo's own), one
  ``[[sumo.demand]]`` per pattern (the demo's profile: weekday peaks ~1450 veh/h, midday 700,
  shoulders 400, weekend 400-700, each x U(0.85, 1.15) seeded, rounded to 50 veh/h),
  ``max_trip_s`` scaled with the scheduled run time (2.4 x, at least the demo's 1800 s), the
  demo's ``[sumo]`` options and ``[sumo.train]``, and the demo's ``[vehicle]``, ``[road]``,
  ``[[structures]]``, ``[damage]``, ``[control]`` and ``[schedule]`` verbatim; segments of
  about ``segment_m`` (700 m, the demo's) each taking one of the demo's six segments'
  pavement, structure, paper coefficients and ISO 8608 class, drawn with the seed.

Same arguments, same bytes: everything random comes from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import shutil
import sys
import tomllib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "data" / "routes" / "demo"

XSI = 'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"'
WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")
ABBR = {w: w[:3] for w in WEEKDAYS}

#: the demo's five bands (used when 5 bands are asked for)
DEMO_BANDS = (("early", "06:00:00", "07:00:00"), ("am_peak", "07:00:00", "09:00:00"),
              ("midday", "09:00:00", "16:00:00"), ("pm_peak", "16:00:00", "19:00:00"),
              ("evening", "19:00:00", "22:00:00"))
SERVICE_START_S, SERVICE_END_S = 6 * 3600, 22 * 3600

PLATFORM_M = 40.0          # demo platforms: 40 m (the 31.64 m train fits)
STOP_CLEAR_START_M = 15.0  # platform starts at least this far into its lane
STOP_CLEAR_END_M = 60.0    # ... and ends at least this far before the lane's end (stop line)
RUN_SPEED_M_S = 6.0        # scheduled speed between stops (the demo's: 750 m in 125 s)
CROSS_STREET_M = 300.0
MIN_JUNCTION_GAP_M = 150.0
TRIP_LIMIT_FACTOR = 2.4    # demo: max_trip_s 1800 s for a 755 s scheduled run


@dataclasses.dataclass(frozen=True)
class RouteSpec:
    """What to generate. ``stops``/``signals`` default to the per-km densities (the demo's:
    6 stops and 5 signals on 4.2 km)."""

    length_km: float
    stops_per_km: float = 1.4
    signals_per_km: float = 1.2
    day_types: int = 4
    bands: int = 5
    seed: int = 0
    segment_m: float = 700.0
    name: str | None = None
    sumo_step_s: float | None = None  # [sumo] step_length_s; None: the demo's (0.5 s)

    @property
    def length_m(self) -> float:
        return 1000.0 * self.length_km

    @property
    def n_stops(self) -> int:
        return max(2, int(round(self.stops_per_km * self.length_km)))

    @property
    def n_signals(self) -> int:
        return max(0, int(round(self.signals_per_km * self.length_km)))

    @property
    def route_name(self) -> str:
        return self.name or f"scale-{self.length_km:g}km".replace(".", "p")


# --------------------------------------------------------------------------------------------
# service day: day types and bands


def day_type_groups(n: int) -> list[tuple[str, tuple[str, ...]]]:
    """``n`` day types (1..7) covering the week: 2 is the demo's weekday/weekend; from 3 on the
    last ``n - 1`` days of the week are day types of their own and the rest is the first."""
    if not 1 <= n <= 7:
        raise ValueError(f"day types must be 1..7, got {n}")
    if n == 1:
        return [("all-days", WEEKDAYS)]
    if n == 2:
        return [("weekday", WEEKDAYS[:5]), ("weekend", WEEKDAYS[5:])]
    first = WEEKDAYS[:8 - n]
    name = ABBR[first[0]] if len(first) == 1 else f"{ABBR[first[0]]}-{ABBR[first[-1]]}"
    return [(name, first)] + [(ABBR[w], (w,)) for w in WEEKDAYS[8 - n:]]


def hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def time_bands(n: int) -> list[tuple[str, int, int]]:
    """``n`` bands over 06:00-22:00: the demo's five for 5, else equal parts (10 min steps)."""
    if n < 1:
        raise ValueError(f"bands must be >= 1, got {n}")
    if n == 5:
        def sec(t):
            h, m, s = map(int, t.split(":"))
            return 3600 * h + 60 * m + s
        return [(name, sec(a), sec(b)) for name, a, b in DEMO_BANDS]
    span = SERVICE_END_S - SERVICE_START_S
    edges = [SERVICE_START_S + int(round(span * k / n / 600.0)) * 600 for k in range(n + 1)]
    if len(set(edges)) != len(edges):
        raise ValueError(f"{n} bands do not fit 06:00-22:00 in 10-minute steps")
    return [(f"band{k + 1}", edges[k], edges[k + 1]) for k in range(n)]


def _is_weekend(days: tuple[str, ...]) -> bool:
    return all(d in ("saturday", "sunday") for d in days)


def _peak(start_s: int, end_s: int) -> bool:
    mid = 0.5 * (start_s + end_s) / 3600.0
    return 7.0 <= mid < 9.0 or 16.0 <= mid < 19.0


def headway_s(days: tuple[str, ...], start_s: int, end_s: int) -> int:
    """The demo's headways: weekend 200 s; weekday peaks 120 s, otherwise 300 s."""
    if _is_weekend(days):
        return 200
    return 120 if _peak(start_s, end_s) else 300


def demand_vph(days: tuple[str, ...], start_s: int, end_s: int, rng) -> float:
    mid = 0.5 * (start_s + end_s) / 3600.0
    if _is_weekend(days):
        base = 650.0 if 9.0 <= mid < 17.0 else 400.0
    elif _peak(start_s, end_s):
        base = 1450.0
    elif 9.0 <= mid < 16.0:
        base = 700.0
    else:
        base = 400.0
    return float(50 * round(base * rng.uniform(0.85, 1.15) / 50))


# --------------------------------------------------------------------------------------------
# SUMO plain XML


def junction_positions(spec: RouteSpec, rng) -> list[float]:
    n, length = spec.n_signals, spec.length_m
    if n == 0:
        return []
    gap = length / (n + 1)
    if gap < MIN_JUNCTION_GAP_M:
        raise ValueError(f"{n} signals on {length:.0f} m are closer than {MIN_JUNCTION_GAP_M} m")
    xs = [gap * (k + 1) + rng.uniform(-0.2, 0.2) * gap for k in range(n)]
    xs = [10.0 * round(x / 10.0) for x in xs]
    for a, b in zip([0.0] + xs, xs + [length]):
        if b - a < MIN_JUNCTION_GAP_M:  # pragma: no cover - the jitter keeps 0.6 x gap
            raise ValueError("junctions too close; lower signals_per_km")
    return xs


def nodes_xml(spec: RouteSpec, xs: list[float]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f"<!-- trackwear synthetic route {spec.route_name} (bench/_synthetic_route.py, seed "
             f"{spec.seed}): straight {spec.length_m / 1000:g} km arterial (x axis, west to east) "
             f"with {len(xs)} signalised junctions and a {CROSS_STREET_M:g} m cross street each "
             f"side. Coordinates in metres. -->",
             f'<nodes {XSI} xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/nodes_file.xsd">',
             '    <node id="W" x="0.00" y="0.00" type="priority"/>']
    for k, x in enumerate(xs, 1):
        lines.append(f'    <node id="J{k}" x="{x:.2f}" y="0.00" type="traffic_light"/>')
    lines.append(f'    <node id="E" x="{spec.length_m:.2f}" y="0.00" type="priority"/>')
    for k, x in enumerate(xs, 1):
        lines.append(f'    <node id="N{k}" x="{x:.2f}" y="{CROSS_STREET_M:.2f}" type="priority"/>')
        lines.append(f'    <node id="S{k}" x="{x:.2f}" y="{-CROSS_STREET_M:.2f}" type="priority"/>')
    lines.append("</nodes>")
    return "\n".join(lines) + "\n"


def edges_xml(spec: RouteSpec, xs: list[float]) -> str:
    chain = ["W"] + [f"J{k}" for k in range(1, len(xs) + 1)] + ["E"]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Arterial: 2 lanes per direction, 70 km/h (19.44 m/s), eastbound EB0..EBn is the "
             "train route, westbound WB0..WBn. Cross streets: 1 lane per direction, 50 km/h "
             "(13.89 m/s). As the demo's. -->",
             f'<edges {XSI} xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/edges_file.xsd">']
    art = 'priority="3" numLanes="2" speed="19.44"'
    for i, (a, b) in enumerate(zip(chain, chain[1:])):
        lines.append(f'    <edge id="EB{i}" from="{a}" to="{b}" {art}/>')
    for i, (a, b) in enumerate(zip(chain, chain[1:])):
        lines.append(f'    <edge id="WB{i}" from="{b}" to="{a}" {art}/>')
    cross = 'priority="2" numLanes="1" speed="13.89"'
    for k in range(1, len(xs) + 1):
        for side in "NS":
            lines.append(f'    <edge id="{side}{k}_in" from="{side}{k}" to="J{k}" {cross}/>')
            lines.append(f'    <edge id="{side}{k}_out" from="J{k}" to="{side}{k}" {cross}/>')
    lines.append("</edges>")
    return "\n".join(lines) + "\n"


#: the demo's fixed-time plan (link indices of netconvert's four-arm junctions)
PHASES = ((47, "rrrGGGgrrrGGGg"), (4, "rrryyyyrrryyyy"), (2, "rrrrrrrrrrrrrr"),
          (31, "GGgrrrrGGgrrrr"), (4, "yyyrrrryyyrrrr"), (2, "rrrrrrrrrrrrrr"))


def tll_xml(xs: list[float], rng) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Fixed-time signal plans of the demo, 90 s cycle, offsets seeded (5 s steps). -->",
             f'<tlLogics {XSI} xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/tllogic_file.xsd">']
    for k in range(1, len(xs) + 1):
        offset = 5 * int(rng.integers(0, 18))
        lines.append(f'    <tlLogic id="J{k}" type="static" programID="0" offset="{offset}">')
        for dur, state in PHASES:
            lines.append(f'        <phase duration="{dur}" state="{state}"/>')
        lines.append("    </tlLogic>")
    lines.append("</tlLogics>")
    return "\n".join(lines) + "\n"


def additional_xml(stops: list[tuple[str, str, float, float, float]]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Bus stops of route ART1, ids equal to the GTFS stop_ids; 40 m platforms on the "
             "kerb lane of the eastbound arterial; positions are lane positions (chainage minus "
             "the lane's start on the built network). -->",
             f'<additional {XSI} xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">']
    for sid, lane, a, b, c in stops:
        lines.append(f'    <busStop id="{sid}" name="{sid}" lane="{lane}" startPos="{a:.2f}" '
                     f'endPos="{b:.2f}" friendlyPos="false"/>  <!-- chainage {c:.0f} m -->')
    lines.append("</additional>")
    return "\n".join(lines) + "\n"


def place_stops(spec: RouteSpec, geo, rng) -> list[tuple[str, str, float, float, float]]:
    """(stop_id, lane, startPos, endPos, centre chainage) on the built network's chainage."""
    length = geo.length_m
    n = spec.n_stops
    first, last = 150.0, length - 300.0
    if last <= first:
        raise ValueError(f"route of {length:.0f} m is too short for stops")
    gap = (last - first) / (n - 1)
    if gap < 2 * (PLATFORM_M + 20.0):
        raise ValueError(f"{n} stops on {length:.0f} m are too close; lower stops_per_km")
    targets = [first + k * gap + (rng.uniform(-0.1, 0.1) * gap if 0 < k < n - 1 else 0.0)
               for k in range(n)]
    edges = list(geo.route_edges)
    out = []
    prev_end = -math.inf
    for k, c in enumerate(targets, 1):
        # the route edge whose lane holds c, else the next (c in a junction)
        e = next((e for e in edges if geo.edge_start_m[e] <= c < geo.edge_end_m(e)), None)
        if e is None:
            e = next(e for e in edges if geo.edge_start_m[e] > c)
        lo = geo.edge_start_m[e] + STOP_CLEAR_START_M + PLATFORM_M / 2
        hi = geo.edge_end_m(e) - STOP_CLEAR_END_M - PLATFORM_M / 2
        if hi < lo:
            raise ValueError(f"edge {e} is too short for a bus stop")
        c = min(max(c, lo), hi)
        if c - PLATFORM_M / 2 < prev_end + 20.0:
            raise ValueError(f"stop ST{k:02d} would overlap the previous one; lower stops_per_km")
        prev_end = c + PLATFORM_M / 2
        start = c - PLATFORM_M / 2 - geo.edge_start_m[e]
        out.append((f"ST{k:02d}", geo.lanes[e], start, start + PLATFORM_M, c))
    return out


# --------------------------------------------------------------------------------------------
# GTFS


def _write_csv(path: Path, header: list[str], rows) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


LAT0, LON0 = 27.83, 113.13  # the demo's western terminus
HEADING_LAT_PER_M = 0.0000015625  # the demo's line rises 0.006559 deg over 4.2 km


def lonlat(x: float, side: float = 0.0) -> tuple[float, float]:
    lat = LAT0 + HEADING_LAT_PER_M * x + side / 111_320.0
    lon = LON0 + x / (111_320.0 * math.cos(math.radians(LAT0)))
    return lat, lon


def schedule(stops: list[tuple], length_m: float) -> list[tuple[str, float, float, float]]:
    """(stop_id, arrival offset, departure offset, shape_dist) of direction 0 [s, m]."""
    out, t = [], 0.0
    for k, (sid, _lane, _a, _b, c) in enumerate(stops):
        if k:
            t += (c - stops[k - 1][4]) / RUN_SPEED_M_S
        dwell = 0.0 if k in (0, len(stops) - 1) else (45.0 if k % 4 == 2 else 30.0)
        out.append((sid, t, t + dwell, c))
        t += dwell
    return out


def write_gtfs(folder: Path, spec: RouteSpec, stops, length_m: float, groups, bands) -> float:
    """Write the feed; returns the scheduled run time of direction 0 [s]."""
    folder.mkdir(parents=True, exist_ok=True)
    _write_csv(folder / "agency.txt", ["agency_id", "agency_name", "agency_url",
                                       "agency_timezone", "agency_lang"],
               [["TWD", "trackwear synthetic transit", "https://example.org/trackwear",
                 "Asia/Shanghai", "en"]])
    _write_csv(folder / "feed_info.txt", ["feed_publisher_name", "feed_publisher_url",
                                          "feed_lang", "feed_start_date", "feed_end_date",
                                          "feed_version"],
               [["trackwear", "https://example.org/trackwear", "en", "20270101", "20361231",
                 f"{spec.route_name}-seed{spec.seed}"]])
    _write_csv(folder / "routes.txt", ["route_id", "agency_id", "route_short_name",
                                       "route_long_name", "route_desc", "route_type",
                                       "route_color", "route_text_color"],
               [["ART1", "TWD", "ART1", "Synthetic virtual-rail line",
                 f"Guided rubber-tyred virtual rail train on a {length_m / 1000:.1f} km "
                 f"synthetic arterial", 3, "C8102E", "FFFFFF"]])
    rows = []
    for k, (sid, _lane, _a, _b, c) in enumerate(stops):
        lat, lon = lonlat(c, side=-8.0)
        rows.append([sid, f"Stop {k + 1}", f"{lat:.6f}", f"{lon:.6f}", 0])
    _write_csv(folder / "stops.txt", ["stop_id", "stop_name", "stop_lat", "stop_lon",
                                      "location_type"], rows)
    (la, lo), (lb, lob) = lonlat(0.0), lonlat(length_m)
    _write_csv(folder / "shapes.txt", ["shape_id", "shape_pt_lat", "shape_pt_lon",
                                       "shape_pt_sequence", "shape_dist_traveled"],
               [["ART1_0", f"{la:.6f}", f"{lo:.6f}", 1, 0],
                ["ART1_0", f"{lb:.6f}", f"{lob:.6f}", 2, f"{length_m:.0f}"],
                ["ART1_1", f"{lb:.6f}", f"{lob:.6f}", 1, 0],
                ["ART1_1", f"{la:.6f}", f"{lo:.6f}", 2, f"{length_m:.0f}"]])
    cal = []
    for name, days in groups:
        cal.append([name.upper()] + [int(w in days) for w in WEEKDAYS] + ["20270101", "20361231"])
    _write_csv(folder / "calendar.txt", ["service_id", *WEEKDAYS, "start_date", "end_date"], cal)
    sched0 = schedule(stops, length_m)
    # direction 1: the same stops backwards, same run times and dwells mirrored
    total = sched0[-1][1]
    sched1 = [(sid, total - dep, total - arr, length_m - dist)
              for sid, arr, dep, dist in reversed(sched0)]
    trips, stop_times = [], []
    for name, days in groups:
        svc = name.upper()
        for _band, start, end in bands:
            h = headway_s(days, start, end)
            for t0 in range(start, end, h):
                for direction, sched in ((0, sched0), (1, sched1)):
                    trip_id = f"ART1_{direction}_{svc}_{hms(t0).replace(':', '')}"
                    trips.append(["ART1", svc, trip_id,
                                  "East Terminus" if direction == 0 else "West Terminus",
                                  direction, f"ART1_{direction}"])
                    for seq, (sid, arr, dep, dist) in enumerate(sched, 1):
                        stop_times.append([trip_id, hms(t0 + arr), hms(t0 + dep), sid, seq, 1,
                                           f"{dist:.0f}"])
    _write_csv(folder / "trips.txt", ["route_id", "service_id", "trip_id", "trip_headsign",
                                      "direction_id", "shape_id"], trips)
    _write_csv(folder / "stop_times.txt", ["trip_id", "arrival_time", "departure_time",
                                           "stop_id", "stop_sequence", "timepoint",
                                           "shape_dist_traveled"], stop_times)
    return total


# --------------------------------------------------------------------------------------------
# route.toml


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_table(name: str, table: dict, array: bool = False) -> list[str]:
    """A table (or one item of an array of tables) with scalar keys first, then sub-tables."""
    out = [f"[[{name}]]" if array else f"[{name}]"]
    subs = []
    for k, v in table.items():
        if isinstance(v, dict):
            subs.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            subs.append((k, v, True))
        else:
            out.append(f"{k} = {_toml_value(v)}")
    out.append("")
    for k, v, arr in subs:
        if arr:
            for item in v:
                out += _toml_table(f"{name}.{k}", item, array=True)
        else:
            out += _toml_table(f"{name}.{k}", v)
    return out


def route_toml(spec: RouteSpec, demo: dict, groups, bands, demand, route_edges, segments,
               max_trip_s: float) -> str:
    lines = [f"# trackwear synthetic route, generated by bench/_synthetic_route.py (seed "
             f"{spec.seed}); the demo's route.toml with a {spec.length_km:g} km corridor.", ""]
    lines += _toml_table("route", {
        "name": spec.route_name,
        "title": f"Synthetic virtual-rail line ({spec.n_stops} stops, {spec.n_signals} signals, "
                 f"{spec.length_km:g} km)",
        "description": f"bench/_synthetic_route.py: {spec.day_types} day types x {spec.bands} "
                       f"bands, seed {spec.seed}"})
    tt = {k: v for k, v in demo["timetable"].items() if k not in ("day_types", "time_bands")}
    tt["gtfs"] = "gtfs"
    lines += _toml_table("timetable", tt)
    for name, days in groups:
        lines += _toml_table("timetable.day_types", {"name": name, "weekdays": list(days)},
                             array=True)
    for name, a, b in bands:
        lines += _toml_table("timetable.time_bands", {"name": name, "start": hms(a),
                                                      "end": hms(b)}, array=True)
    sumo = {k: v for k, v in demo["sumo"].items() if k not in ("demand", "train")}
    sumo.update(nodes="sumo/route.nod.xml", edges="sumo/route.edg.xml",
                additional="sumo/route.add.xml", route_edges=list(route_edges),
                max_trip_s=float(max_trip_s))
    if spec.sumo_step_s is not None:
        sumo["step_length_s"] = float(spec.sumo_step_s)
    if spec.n_signals:
        sumo["tll"] = "sumo/route.tll.xml"
    else:
        sumo.pop("tll", None)
    lines += _toml_table("sumo", sumo)
    lines += _toml_table("sumo.train", demo["sumo"]["train"])
    for (dt_name, band), vph in demand.items():
        lines += _toml_table("sumo.demand", {"day_type": dt_name, "band": band,
                                             "vehicles_per_hour": vph}, array=True)
    for key in ("vehicle", "road", "control"):
        if key in demo:
            lines += _toml_table(key, demo[key])
    for st in demo.get("structures", []):
        lines += _toml_table("structures", st, array=True)
    if "damage" in demo:
        lines += _toml_table("damage", demo["damage"])
    for seg in segments:
        lines += _toml_table("segments", seg, array=True)
    if "schedule" in demo:
        lines += _toml_table("schedule", demo["schedule"])
    return "\n".join(lines)


def segments_along(spec: RouteSpec, demo: dict, length_m: float, rng) -> list[dict]:
    templates = [{k: v for k, v in s.items() if k not in ("id", "chainage_start_m",
                                                           "chainage_end_m")}
                 for s in demo["segments"]]
    n = max(1, int(round(length_m / spec.segment_m)))
    bounds = [float(round(length_m * k / n)) for k in range(n)] + [round(length_m, 2)]
    picks = rng.integers(0, len(templates), size=n)
    out = []
    for k in range(n):
        seg = {"id": f"S{k + 1:03d}", "chainage_start_m": bounds[k],
               "chainage_end_m": bounds[k + 1]}
        seg.update(templates[int(picks[k])])
        out.append(seg)
    return out


# --------------------------------------------------------------------------------------------


def demand_table(spec: RouteSpec) -> dict[tuple[str, str], float]:
    """``(day type, band) -> vehicles_per_hour`` of the route ``generate`` writes."""
    rng = np.random.default_rng([spec.seed, 3])
    return {(g, b): demand_vph(days, a, e, rng) for g, days in day_type_groups(spec.day_types)
            for b, a, e in time_bands(spec.bands)}


def generate(out_dir, spec: RouteSpec, overwrite: bool = True) -> Path:
    """Write the route folder ``out_dir`` (route.toml, sumo/, gtfs/); returns its path.

    The network is built with netconvert into the pipeline's network cache (the same build the
    run then reuses)."""
    from pipeline import sumo_network

    out = Path(out_dir)
    if out.exists():
        if not overwrite:
            raise FileExistsError(out)
        shutil.rmtree(out)
    (out / "sumo").mkdir(parents=True)
    (out / "gtfs").mkdir()
    demo = tomllib.loads((DEMO / "route.toml").read_text(encoding="utf-8"))
    rng_net, rng_tls, rng_stops, _, rng_seg = (
        np.random.default_rng([spec.seed, k]) for k in range(5))
    xs = junction_positions(spec, rng_net)
    (out / "sumo" / "route.nod.xml").write_text(nodes_xml(spec, xs), encoding="utf-8")
    (out / "sumo" / "route.edg.xml").write_text(edges_xml(spec, xs), encoding="utf-8")
    if xs:
        (out / "sumo" / "route.tll.xml").write_text(tll_xml(xs, rng_tls), encoding="utf-8")
    route_edges = [f"EB{i}" for i in range(len(xs) + 1)]
    groups = day_type_groups(spec.day_types)
    bands = time_bands(spec.bands)
    demand = demand_table(spec)  # rng [seed, 3]

    # 1. a provisional folder (no stops, one segment) to read the built network's chainage
    (out / "sumo" / "route.add.xml").write_text(additional_xml([]), encoding="utf-8")
    one_segment = [{"id": "S001", "chainage_start_m": 0.0, "chainage_end_m": spec.length_m,
                    **{k: v for k, v in demo["segments"][0].items()
                       if k not in ("id", "chainage_start_m", "chainage_end_m")}}]
    (out / "route.toml").write_text(route_toml(spec, demo, groups, bands, demand, route_edges,
                                               one_segment, 1800.0), encoding="utf-8")
    geo = sumo_network.route_geometry(out)
    # 2. stops, feed, segments on that chainage
    stops = place_stops(spec, geo, rng_stops)
    (out / "sumo" / "route.add.xml").write_text(additional_xml(stops), encoding="utf-8")
    run_s = write_gtfs(out / "gtfs", spec, stops, geo.length_m, groups, bands)
    max_trip = max(1800.0, 60.0 * math.ceil(TRIP_LIMIT_FACTOR * (run_s + 450.0 / RUN_SPEED_M_S)
                                            / 60.0))
    segments = segments_along(spec, demo, geo.length_m, rng_seg)
    (out / "route.toml").write_text(route_toml(spec, demo, groups, bands, demand, route_edges,
                                               segments, max_trip), encoding="utf-8")
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir")
    ap.add_argument("--length-km", type=float, required=True)
    ap.add_argument("--stops-per-km", type=float, default=1.4)
    ap.add_argument("--signals-per-km", type=float, default=1.2)
    ap.add_argument("--day-types", type=int, default=4)
    ap.add_argument("--bands", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--segment-m", type=float, default=700.0)
    ap.add_argument("--name", default=None)
    ap.add_argument("--sumo-step-s", type=float, default=None,
                    help="[sumo] step_length_s (default the demo's)")
    a = ap.parse_args(argv)
    spec = RouteSpec(a.length_km, a.stops_per_km, a.signals_per_km, a.day_types, a.bands,
                     a.seed, a.segment_m, a.name, a.sumo_step_s)
    path = generate(a.out_dir, spec)
    print(f"wrote {path}: {spec.n_stops} stops, {spec.n_signals} signals, "
          f"{spec.day_types} day types x {spec.bands} bands")
    return 0


if __name__ == "__main__":
    # as a script this folder would come first on sys.path and bench/pipeline.py would shadow
    # the pipeline package
    _here = str(Path(__file__).resolve().parent)
    sys.path[:] = [p for p in sys.path if str(Path(p or ".").resolve()) != _here]
    sys.exit(main())
