"""Onboarding a real line: a GTFS route mapped onto a SUMO network, written as a route folder.

:func:`init_route` is ``trackwear init-route``. For each direction of the line it

1. takes the direction's most frequent stop sequence (by runs, frequency trips expanded) from
   ``stop_times.txt``;
2. projects the stops' WGS84 coordinates onto the network through the network's own
   projection (``<location projParameter>``, sumolib + pyproj);
3. matches the line to the network's edges a bus may use, as SUMO's ``gtfs2pt`` does: with
   ``shapes.txt`` the shape is map-matched by :func:`sumolib.route.mapTrace` and each stop
   taken on the matched path; without a shape (or where the shape does not match), each stop
   gets its nearby bus-lane candidates and the sequence of candidates with the least driving
   distance between consecutive stops (sumolib's shortest paths for ``bus``) plus a penalty per
   metre off the lane wins (a Viterbi search over the candidates; no router of our own);
4. places a ``<busStop>`` (id = GTFS stop_id) on the train's lane (the rightmost lane a bus may
   use, :func:`pipeline.sumo_network.train_lanes`), centred at the stop's projection, as long
   as the train plus margins, moved to the neighbouring route edge where an edge is too short;
5. writes ``route.toml`` (route edges, time bands and day types from the feed, random
   background demand, a default segmentation, each commented), ``sumo/busstops.add.xml``, and
   copies the network and the feed into the folder, so the folder is the unit a nightly run
   reads.

Both directions of a line are assessed as two route folders (``OUT_DIR/direction_0`` and
``OUT_DIR/direction_1`` with ``--direction both``): each direction loads its own carriageway
lane, so its pavement, wheel paths, stops and signals are its own, and a route is one wheel
path in this project's data model (chainage, segments, hot spots).
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import io
import math
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from models.errors import InputError
from pipeline.atomic import atomic_write
from pipeline.config import SumoConfig, TrainVehicleType
from pipeline.service_day import WEEKDAYS, format_time
from pipeline.sumo_network import (
    TRAIN_VCLASS,
    RouteGeometry,
    bus_lanes,
    geometry_on,
    read_net,
    train_lanes,
)

__all__ = ["DEFAULT_SEGMENT_M", "MatchedStop", "OnboardedRoute", "PLATFORM_MARGIN_M",
           "init_route", "summary_table"]

DEFAULT_SEGMENT_M = 500.0
"""Default segment length of a new route [m]."""

PLATFORM_MARGIN_M = 4.0
"""A platform is the train's length plus this at each end [m] (the demo's 40 m)."""

SEARCH_RADIUS_M = 60.0
"""Stops look for bus lanes this far first, then 2x and 4x [m]."""

OFF_LANE_PENALTY = 5.0
"""Matching cost per metre between a stop's coordinate and a candidate lane, in metres of
driving (a stop 10 m off a lane costs as much as a 50 m detour)."""

DEFAULT_VEHICLES_PER_HOUR = 600.0
"""Placeholder background demand of a new route: car trips per hour over the whole network."""


@dataclasses.dataclass(frozen=True)
class MatchedStop:
    """A GTFS stop placed on the network."""

    stop_id: str
    name: str
    edge: str
    lane: str
    start_m: float      # platform start, along its lane [m]
    end_m: float        # platform end, along its lane [m]
    offset_m: float     # distance from the GTFS coordinate to the platform centre [m]
    chainage_m: float = float("nan")


@dataclasses.dataclass(frozen=True)
class OnboardedRoute:
    """One direction of a line, written as a route folder."""

    folder: Path
    name: str
    route_id: str
    direction_id: int
    route_edges: tuple[str, ...]
    stops: tuple[MatchedStop, ...]
    geometry: RouteGeometry
    matched_by: str           # "shape" or "stops"
    notes: tuple[str, ...]    # what the user should look at


# ---------------------------------------------------------------------------------------------
# The feed: one stop sequence per direction, day types and bands


def _runs_of(feed, route_id: str, direction: int):
    from pipeline.timetable import _runs

    runs = _runs(feed)
    return runs[(runs["route_id"] == route_id) & (runs["direction_id"] == direction)]


def _stop_sequence(feed, route_id: str, direction: int) -> tuple[list[str], list[str]]:
    """(the most frequent stop sequence, notes about the others)."""
    runs = _runs_of(feed, route_id, direction)
    st = feed.stop_times[feed.stop_times["trip_id"].isin(set(runs["trip_id"]))]
    seqs = {t: tuple(g.sort_values("stop_sequence")["stop_id"]) for t, g in
            st.groupby("trip_id", sort=False)}
    count = Counter(seqs[t] for t in runs["trip_id"] if t in seqs)
    if not count:
        raise InputError(f"{feed.source}: route {route_id!r} direction {direction} has no trips "
                         f"with stop_times")
    best = max(count, key=lambda s: (count[s], len(s)))
    notes = []
    others = {s for s in count if s != best}
    extra = sorted({x for s in others for x in s} - set(best))
    if others:
        notes.append(f"{len(others)} other stop sequence(s) in {sum(count[s] for s in others)} "
                     f"of {sum(count.values())} runs; the route follows the most frequent one")
    if extra:
        notes.append(f"stops served only by other sequences (validate will ask for their "
                     f"busStops): {', '.join(extra)}")
    return list(best), notes


def _first_date(feed):
    """The feed's first service date (calendar start_date or calendar_dates date)."""
    import pandas as pd

    dates = []
    if len(feed.calendar):
        dates.append(pd.Timestamp(min(feed.calendar["start_date"])))
    if len(feed.calendar_dates):
        dates.append(pd.Timestamp(min(feed.calendar_dates["date"])))
    return min(dates).date()


def _day_types(feed, route_id: str, start) -> list[tuple[str, list[str]]]:
    """Weekdays grouped by the services the line runs on them (the most common set over a
    year of dates: a holiday exception does not make a weekday a day type of its own)."""
    import pandas as pd

    from pipeline.timetable import _activity

    runs = feed.trips[feed.trips["route_id"] == route_id]
    services = sorted(set(runs["service_id"]))
    dates = pd.date_range(pd.Timestamp(start), periods=364, freq="D")
    active = _activity(feed, services, dates)  # [service, date]
    by_weekday: dict[int, Counter] = {w: Counter() for w in range(7)}
    any_service: dict[int, bool] = dict.fromkeys(range(7), False)
    for j, d in enumerate(dates):
        key = tuple(s for i, s in enumerate(services) if active[i, j])
        by_weekday[d.weekday()][key] += 1
        any_service[d.weekday()] |= bool(key)
    groups: dict[tuple, list[int]] = {}
    for w in range(7):
        if not any_service[w]:
            continue
        mode = by_weekday[w].most_common(1)[0][0]
        groups.setdefault(mode or ("none", w), []).append(w)
    out = []
    for days in groups.values():
        names = [WEEKDAYS[w] for w in days]
        if days == [0, 1, 2, 3, 4]:
            name = "weekday"
        elif days == [5, 6]:
            name = "weekend"
        elif len(days) == 1:
            name = WEEKDAYS[days[0]]
        else:
            name = "_".join(n[:3] for n in names)
        out.append((name, names))
    return out


def _time_bands(feed, route_id: str, direction: int, max_bands: int = 5) -> list[tuple[str, int, int]]:
    """Bands from the line's departures: hours with equal trips per hour merged, at most
    ``max_bands``, spanning every first departure of the direction (whole hours)."""
    runs = _runs_of(feed, route_id, direction)
    start_s = runs["start_s"].to_numpy(float)
    h0 = int(math.floor(start_s.min() / 3600.0))
    h1 = int(math.floor(start_s.max() / 3600.0)) + 1
    # trips per hour of the busiest service (the weekday timetable in most feeds)
    busiest = runs["service_id"].value_counts().index[0]
    hours = np.floor(runs.loc[runs["service_id"] == busiest, "start_s"].to_numpy(float) / 3600)
    counts = [int((hours == h).sum()) for h in range(h0, h1)]
    bands = [[h0 + i, h0 + i + 1, c] for i, c in enumerate(counts)]
    merged = [bands[0]]
    for b in bands[1:]:
        if b[2] == merged[-1][2]:
            merged[-1][1] = b[1]
        else:
            merged.append(b)
    while len(merged) > max_bands:
        diffs = [abs(merged[i][2] - merged[i + 1][2]) for i in range(len(merged) - 1)]
        i = int(np.argmin(diffs))
        a, b = merged[i], merged[i + 1]
        width_a, width_b = a[1] - a[0], b[1] - b[0]
        merged[i] = [a[0], b[1], (a[2] * width_a + b[2] * width_b) / (width_a + width_b)]
        del merged[i + 1]
    return [(f"t{a:02d}00_{b:02d}00", a * 3600, b * 3600) for a, b, _ in merged]


# ---------------------------------------------------------------------------------------------
# Map matching


@dataclasses.dataclass(frozen=True)
class _Candidate:
    edge: object
    lane: object
    pos: float
    dist: float


def _candidates(net, x: float, y: float, stop: str, where: str, limit: int = 8) -> list[_Candidate]:
    for radius in (SEARCH_RADIUS_M, 2 * SEARCH_RADIUS_M, 4 * SEARCH_RADIUS_M):
        found: dict[str, _Candidate] = {}
        for edge, _ in net.getNeighboringEdges(x, y, radius):
            if edge.getFunction() != "" or not edge.allows(TRAIN_VCLASS):
                continue
            lane = bus_lanes(edge)[0]
            pos, dist = lane.getClosestLanePosAndDist((x, y))
            if dist <= radius and (edge.getID() not in found or dist < found[edge.getID()].dist):
                found[edge.getID()] = _Candidate(edge, lane, float(pos), float(dist))
        if found:
            return sorted(found.values(), key=lambda c: c.dist)[:limit]
    raise InputError(f"{where}: stop {stop!r} is more than {4 * SEARCH_RADIUS_M:g} m from any "
                     f"lane of the network a bus may use; check its stop_lat/stop_lon or the "
                     f"network's extent")


def _leg(net, a: _Candidate, b: _Candidate, cache: dict) -> tuple[float, tuple]:
    """Driving distance [m] from candidate a to candidate b, and the edges."""
    if a.edge is b.edge:
        return (b.pos - a.pos, (a.edge,)) if b.pos > a.pos else (math.inf, ())
    key = (a.edge.getID(), b.edge.getID())
    if key not in cache:
        path, cost = net.getShortestPath(a.edge, b.edge, vClass=TRAIN_VCLASS)
        cache[key] = (cost, tuple(path)) if path else (math.inf, ())
    cost, path = cache[key]
    if not path:
        return math.inf, ()
    return cost - a.pos - (bus_lanes(b.edge)[0].getLength() - b.pos), path


def _match_by_stops(net, cands: list[list[_Candidate]]) -> tuple[list[_Candidate], list]:
    """Viterbi over the stops' candidates: least driving distance plus off-lane penalty."""
    cache: dict = {}
    score = [OFF_LANE_PENALTY * c.dist for c in cands[0]]
    back: list[list[int]] = []
    for k in range(1, len(cands)):
        new, arg = [], []
        for b in cands[k]:
            best, best_i = math.inf, -1
            for i, a in enumerate(cands[k - 1]):
                if not math.isfinite(score[i]):
                    continue
                d, _ = _leg(net, a, b, cache)
                total = score[i] + d + OFF_LANE_PENALTY * b.dist
                if total < best:
                    best, best_i = total, i
            new.append(best)
            arg.append(best_i)
        score, back = new, back + [arg]
    if not any(math.isfinite(s) for s in score):
        return [], []
    idx = [int(np.argmin(score))]  # walk the back pointers from the best last candidate
    for arg in reversed(back):
        idx.append(arg[idx[-1]])
    idx.reverse()
    chosen = [cands[k][i] for k, i in enumerate(idx)]
    legs = [_leg(net, chosen[k], chosen[k + 1], cache)[1] for k in range(len(chosen) - 1)]
    return chosen, legs


def _match_by_shape(net, shape_xy: list[tuple[float, float]],
                    cands: list[list[_Candidate]]) -> tuple[list[_Candidate], list] | None:
    """Map-match the shape with sumolib; each stop takes a candidate on the matched path."""
    import sumolib

    edges = sumolib.route.mapTrace(shape_xy, net, SEARCH_RADIUS_M, vClass=TRAIN_VCLASS,
                                   fillGaps=5000)
    if not edges:
        return None
    edges = [e for e in edges if e.getFunction() == ""]
    index = {e.getID(): i for i, e in enumerate(edges)}
    chosen, last = [], -1
    for opts in cands:
        on = [c for c in opts if index.get(c.edge.getID(), -1) >= last]
        if not on:
            return None
        best = min(on, key=lambda c: c.dist)
        if index[best.edge.getID()] == last and chosen and best.pos <= chosen[-1].pos:
            return None
        chosen.append(best)
        last = index[best.edge.getID()]
    # between stops the matched shape is kept unless it detours (a matcher's U-turn through a
    # side street at a junction cluster): then sumolib's shortest bus path between the stops
    cache: dict = {}
    legs = []
    for a, b in zip(chosen, chosen[1:]):
        traced = tuple(edges[index[a.edge.getID()]:index[b.edge.getID()] + 1])
        shortest, path = _leg(net, a, b, cache)
        traced_m = sum(bus_lanes(e)[0].getLength() for e in traced[1:-1]) + \
            (bus_lanes(a.edge)[0].getLength() - a.pos) + b.pos if len(traced) > 1 else b.pos - a.pos
        ids = [e.getID() for e in traced]
        reverses = any(x.lstrip("-") == y.lstrip("-") and x != y for x, y in zip(ids, ids[1:]))
        legs.append(path if reverses or traced_m > 1.1 * shortest + 20.0 else traced)
    return chosen, legs


def _join(legs: Sequence[tuple], first) -> list:
    """One edge list from the legs between stops (junction-internal edges left out)."""
    path = [first]
    for leg in legs:
        for e in leg:
            if e is not path[-1] and e.getFunction() == "":
                path.append(e)
    return path


def _extend_upstream(path: list, room_m: float, first_start_m: float) -> list:
    """Prepend upstream edges until the train fits behind the first platform."""
    have = first_start_m
    guard = 0
    while have < room_m and guard < 5:
        head = path[0]
        preds = [e for e in head.getIncoming()
                 if e.getFunction() == "" and e.allows(TRAIN_VCLASS) and e not in path
                 and e.getFromNode() is not head.getToNode()
                 and any(c.getToLane().allows(TRAIN_VCLASS) for c in e.getConnections(head))]
        if not preds:
            break
        pred = max(preds, key=lambda e: e.getLength())
        path.insert(0, pred)
        have += bus_lanes(pred)[0].getLength()
        guard += 1
    return path


def _platform(lane, pos: float, length: float) -> tuple[float, float] | None:
    lane_len = lane.getLength()
    if lane_len < length:
        return None
    start = min(max(pos - 0.5 * length, 0.0), lane_len - length)
    return start, start + length


# ---------------------------------------------------------------------------------------------
# Writing


def _read_shape(gtfs: Path, shape_id: str) -> list[tuple[float, float]]:
    """(lon, lat) points of a shape from shapes.txt (folder or zip), by shape_pt_sequence."""
    if gtfs.is_dir():
        p = gtfs / "shapes.txt"
        if not p.is_file():
            return []
        text = p.read_text(encoding="utf-8-sig")
    else:
        with zipfile.ZipFile(gtfs) as z:
            if "shapes.txt" not in z.namelist():
                return []
            text = z.read("shapes.txt").decode("utf-8-sig")
    pts = []
    for row in csv.DictReader(io.StringIO(text)):
        if row.get("shape_id") == shape_id:
            try:
                pts.append((int(row["shape_pt_sequence"]), float(row["shape_pt_lon"]),
                            float(row["shape_pt_lat"])))
            except (KeyError, ValueError) as exc:
                raise InputError(f"{gtfs}/shapes.txt: shape {shape_id!r}: a point with a bad "
                                 f"shape_pt_sequence, shape_pt_lat or shape_pt_lon ({exc})") from None
    return [(lon, lat) for _, lon, lat in sorted(pts)]


def _copy_inputs(folder: Path, gtfs: Path, net_file: Path) -> tuple[str, str]:
    (folder / "sumo").mkdir(parents=True, exist_ok=True)
    if net_file.suffix == ".gz":
        net_rel = f"sumo/{net_file.name}"
        shutil.copyfile(net_file, folder / net_rel)
    else:
        net_rel = f"sumo/{net_file.name}.gz"
        with open(net_file, "rb") as src, gzip.open(folder / net_rel, "wb", compresslevel=6) as dst:
            shutil.copyfileobj(src, dst)
    if gtfs.is_dir():
        dst = folder / "gtfs"
        dst.mkdir(exist_ok=True)
        for p in sorted(gtfs.iterdir()):
            if p.is_file() and p.suffix == ".txt":
                shutil.copyfile(p, dst / p.name)
        gtfs_rel = "gtfs"
    else:
        gtfs_rel = f"gtfs/{gtfs.name}"
        (folder / "gtfs").mkdir(exist_ok=True)
        shutil.copyfile(gtfs, folder / gtfs_rel)
    return net_rel, gtfs_rel


def _busstops_xml(stops: Sequence[MatchedStop]) -> str:
    root = ET.Element("additional")
    root.append(ET.Comment(" written by trackwear init-route: one <busStop> per GTFS stop, "
                           "id = stop_id, on the train's lane "))
    for s in stops:
        ET.SubElement(root, "busStop", id=s.stop_id, name=s.name, lane=s.lane,
                      startPos=f"{s.start_m:.2f}", endPos=f"{s.end_m:.2f}")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _route_toml(name: str, title: str, route_id: str, direction: int, start, gtfs_rel: str,
                net_rel: str, edges: Sequence[str], day_types, bands, length_m: float,
                segment_m: float, stops: Sequence[MatchedStop], geometry: RouteGeometry,
                vehicles_per_hour: float, source: str) -> str:
    lines = [
        "# trackwear route configuration: data only, read with tomllib, never executed.",
        f"# Written by `trackwear init-route` from {source}.",
        "# Chainage: metres along the lanes the train drives (its lane on each route edge plus",
        "# the junction lanes between them) from the start of the first route edge; see",
        "# `trackwear route-info` for the edges, stops, signals and segments on that scale.",
        "",
        "[route]",
        f"name = {_toml_str(name)}",
        f"title = {_toml_str(title)}",
        f"description = {_toml_str(f'GTFS route {route_id}, direction {direction}: {len(stops)} stops, {length_m:.0f} m')}",
        "",
        "[timetable]",
        f"gtfs = {_toml_str(gtfs_rel)}                 # a copy of the feed (folder or .zip)",
        f"route_id = {_toml_str(route_id)}",
        f"direction_id = {direction}",
        f"start_date = \"{start.isoformat()}\"     # first service date of the horizons",
        "horizons_years = [1, 5, 10]",
        "annual_growth = 0.0",
        "",
        "# Day types group service dates by weekday: these are the weekdays the line's services",
        "# run on, grouped by the service_ids they run (read from calendar.txt and",
        "# calendar_dates.txt). A holiday counts under its own weekday's day type, with the trips",
        "# that actually run that date (e.g. a Monday holiday running Saturday service).",
    ]
    for dname, days in day_types:
        lines += ["[[timetable.day_types]]", f"name = {_toml_str(dname)}",
                  "weekdays = [" + ", ".join(_toml_str(d) for d in days) + "]", ""]
    lines += ["# Time bands: whole hours from the first to the last departure of the line, hours",
              "# with the same trips per hour merged (at most five bands)."]
    for bname, a, b in bands:
        lines += ["[[timetable.time_bands]]", f"name = {_toml_str(bname)}",
                  f"start = \"{format_time(a)}\"", f"end = \"{format_time(b)}\"", ""]
    lines += [
        "[sumo]",
        f"net = {_toml_str(net_rel)}   # a copy of the network",
        "additional = \"sumo/busstops.add.xml\"            # <busStop>s written by init-route",
        "route_edges = [",
        *[f"    {_toml_str(e)}," for e in edges],
        "]",
        f"# {len(edges)} edges, {length_m:.1f} m, {len(geometry.signals)} signals",
        "step_length_s = 0.5",
        "sample_trips = 3                     # seeds per pattern: the report's P50 / P95",
        "warmup_s = 300",
        "depart_window_s = 90",
        "train_entry = \"moving\"               # enters in service; \"standing\" if the route "
        "starts at a terminus",
        "max_trip_s = 1800",
        "max_signal_wait_s = 180              # validate's smoke run: a longer red is an error",
        "background = \"random\"               # SUMO randomTrips + duarouter, passenger cars",
        "fringe_factor = 5.0",
        "",
        "# Background traffic per day type and band: car trips started per hour over the whole",
        f"# network. PLACEHOLDER ({vehicles_per_hour:g} veh/h everywhere): set it from counts, or",
        "# give each band its own routes (background = \"routes\", [[sumo.demand]] routes).",
    ]
    for dname, _ in day_types:
        for bname, _, _ in bands:
            lines += ["[[sumo.demand]]", f"day_type = {_toml_str(dname)}",
                      f"band = {_toml_str(bname)}", f"vehicles_per_hour = {vehicles_per_hour:g}",
                      ""]
    lines += [
        "[vehicle]",
        "preset = \"paper\"",
        "",
        "[road]",
        "seed = 1             # the generated ISO 8608 profile; give profile_csv for a measured one",
        "dx_m = 0.05",
        "",
        "# ASSUMED pavement: the demo's typical bus arterial (asphalt 0.18 m, crushed stone",
        "# 0.30 m, CBR 6 subgrade). Replace with the as-built structure of each segment.",
        "[[structures]]",
        "name = \"assumed_ac\"",
        "source = \"ASSUMED: trackwear's typical urban bus arterial; replace with the as-built\"",
        "",
        "[[structures.layers]]", "material = \"asphalt\"", "thickness_m = 0.18",
        "modulus_pa = 3.0e9", "poisson = 0.35", "temperature_c = 25.0", "",
        "[[structures.layers]]", "material = \"granular\"", "thickness_m = 0.30",
        "modulus_pa = 2.5e8", "poisson = 0.35", "moisture_content_pct = 5.0", "",
        "[[structures.layers]]", "material = \"subgrade\"", "modulus_pa = 6.0e7",
        "poisson = 0.40", "moisture_content_pct = 15.0", "",
        f"# Segments: about {segment_m:g} m each, covering exactly [0, {length_m:.2f}] m. Split or",
        "# join them where the structure or the road class changes. slab_thickness_m,",
        "# stiffness_radius_m and cbr_class feed only the paper's own model (eqs 5-7).",
    ]
    n = max(1, int(round(length_m / segment_m)))
    cuts = [round(length_m * i / n, 2) for i in range(n + 1)]
    cuts[-1] = round(length_m, 2)
    for i in range(n):
        lines += ["[[segments]]", f"id = \"S{i + 1:02d}\"", f"chainage_start_m = {cuts[i]:.2f}",
                  f"chainage_end_m = {cuts[i + 1]:.2f}", "pavement = \"assumed_ac\"",
                  "structure = \"ASSUMED asphalt 0.18 m on 0.30 m crushed stone, CBR 6\"",
                  "slab_thickness_m = 0.52", "stiffness_radius_m = 0.5", "cbr_class = \"80\"",
                  "road_class = \"B\"              # ISO 8608 class: measure or survey", ""]
    lines += ["[schedule]", "cron = \"30 1 * * *\"", "timezone = \"UTC\"", ""]
    return "\n".join(lines)


def _directions(feed, route_id: str, direction: str) -> list[int]:
    trips = feed.trips[feed.trips["route_id"] == route_id]
    have = sorted(int(d) for d in set(trips["direction_id"].dropna()))
    if direction == "both":
        if not have:
            raise InputError(f"{feed.source}: trips.txt: route {route_id!r} has no direction_id; "
                             f"give --direction 0 (all its trips are then one direction)")
        return have
    d = int(direction)
    if d not in have:
        raise InputError(f"{feed.source}: trips.txt: route {route_id!r} has no trips with "
                         f"direction_id {d} (direction_id values: "
                         f"{', '.join(map(str, have)) or 'none'})")
    return [d]


def init_route(out_dir, gtfs, route_id: str, net, direction: str = "both", *,
               name: str | None = None, segment_m: float = DEFAULT_SEGMENT_M,
               vehicles_per_hour: float = DEFAULT_VEHICLES_PER_HOUR,
               overwrite: bool = False) -> list[OnboardedRoute]:
    """Map a GTFS line onto a SUMO network and write one route folder per direction.

    Parameters
    ----------
    out_dir : path
        Folder to write. With one direction it is the route folder; with ``both`` it holds
        ``direction_0`` and ``direction_1``.
    gtfs : path
        The agency's feed (folder or .zip).
    route_id : str
        GTFS route_id of the line.
    net : path
        A SUMO network with a geo-projection (``.net.xml`` or ``.net.xml.gz``, e.g. OSM through
        netconvert).
    direction : {"0", "1", "both"}
    name : str, optional
        Route name (default ``<route_id>-d<direction>``).
    segment_m : float
        Default segment length [m].
    vehicles_per_hour : float
        Placeholder background demand written for every band [veh/h, whole network].
    overwrite : bool
        Replace an existing ``route.toml``.

    Returns
    -------
    list of OnboardedRoute
    """
    from pipeline import gtfs as gtfs_reader

    gtfs, net_file = Path(gtfs).resolve(), Path(net).resolve()
    out_dir = Path(out_dir)
    for p, what in ((gtfs, "--gtfs"), (net_file, "--net")):
        if not p.exists():
            raise InputError(f"{what} {p}: no such file or folder")
    if direction not in ("0", "1", "both"):
        raise InputError(f"--direction must be 0, 1 or both, got {direction!r}")
    if not segment_m > 0:
        raise InputError(f"--segment-m must be > 0, got {segment_m!r}")
    feed = gtfs_reader.read_feed(gtfs)
    if route_id not in set(feed.routes["route_id"]):
        known = ", ".join(list(feed.routes["route_id"])[:20])
        raise InputError(f"{gtfs}: routes.txt: route_id {route_id!r} is not in the feed "
                         f"(routes: {known})")
    dirs = _directions(feed, route_id, direction)
    try:
        net_obj = read_net(str(net_file))
    except Exception as exc:  # sumolib raises plain exceptions for a broken file
        raise InputError(f"--net {net_file}: not a readable SUMO network: {exc}") from None
    if not net_obj.hasGeoProj():
        raise InputError(f"--net {net_file}: the network has no geo-projection (<location "
                         f"projParameter=...>), so GTFS coordinates cannot be placed on it; "
                         f"build it from OSM with netconvert, which writes one")
    # everything is written in a staging folder beside OUT_DIR and moved into place at the end:
    # a failure in any direction leaves nothing behind
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        results = _onboard(feed, net_obj, net_file, gtfs, route_id, dirs, direction, name,
                           segment_m, vehicles_per_hour, overwrite, out_dir, stage)
        for r in results:
            target = r.folder
            staged = stage / target.relative_to(out_dir) if target != out_dir else stage / "_"
            if target.exists():
                shutil.rmtree(target)
            target.parent.mkdir(parents=True, exist_ok=True)
            staged.rename(target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return results


def _onboard(feed, net_obj, net_file: Path, gtfs: Path, route_id: str, dirs, direction: str,
             name, segment_m: float, vehicles_per_hour: float, overwrite: bool, out_dir: Path,
             stage: Path) -> list[OnboardedRoute]:
    """Match and write each direction into ``stage``; the results name their final folders."""
    from pipeline.config import NAME_RE

    start = _first_date(feed)
    day_types = _day_types(feed, route_id, start)
    train = TrainVehicleType()
    platform = train.length_m + 2 * PLATFORM_MARGIN_M
    stops_df = feed.stops.set_index("stop_id")
    results = []
    for d in dirs:
        final = out_dir / f"direction_{d}" if len(dirs) > 1 or direction == "both" else out_dir
        folder = stage / final.relative_to(out_dir) if final != out_dir else stage / "_"
        rname = name or f"{route_id}-d{d}"
        if len(dirs) > 1 and name:
            rname = f"{name}-d{d}"
        if not NAME_RE.match(rname):
            rname = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in rname)[:64]
        if final.exists() and any(final.iterdir()) and not overwrite:
            raise InputError(f"{final} exists and is not empty; choose another OUT_DIR or pass "
                             f"--overwrite (which replaces it)")
        where = f"{gtfs} route {route_id!r} direction {d}"
        seq, notes = _stop_sequence(feed, route_id, d)
        xy = []
        for s in seq:
            row = stops_df.loc[s]
            try:
                lat, lon = float(row["stop_lat"]), float(row["stop_lon"])
            except (TypeError, ValueError):
                raise InputError(f"{gtfs}/stops.txt: stop {s!r} has no stop_lat/stop_lon; "
                                 f"init-route needs the coordinates of every served stop") from None
            xy.append(net_obj.convertLonLat2XY(lon, lat))
        cands = [_candidates(net_obj, x, y, s, where) for (x, y), s in zip(xy, seq)]
        matched, matched_by = None, "stops"
        trips = feed.trips[(feed.trips["route_id"] == route_id) & (feed.trips["direction_id"] == d)]
        shape_ids = [s for s in trips["shape_id"].dropna().astype(str) if s] \
            if "shape_id" in trips else []
        if shape_ids:
            shape = _read_shape(gtfs, Counter(shape_ids).most_common(1)[0][0])
            if len(shape) >= 2:
                trace = [net_obj.convertLonLat2XY(lon, lat) for lon, lat in shape]
                matched = _match_by_shape(net_obj, trace, cands)
                if matched is not None:
                    matched_by = "shape"
                else:
                    notes.append("shapes.txt did not match the network's bus lanes; matched "
                                 "from the stops instead")
        if matched is None:
            matched = _match_by_stops(net_obj, cands)
        chosen, legs = matched
        if not chosen:
            raise InputError(f"{where}: no path for a bus through the stops in stop_sequence "
                             f"order ({', '.join(seq)}) on {net_file}: the network's lanes or "
                             f"turns do not allow the line as timetabled")
        path = _join(legs, chosen[0].edge)
        path = _extend_upstream(path, platform + 10.0,
                                max(chosen[0].pos - 0.5 * platform, 0.0))
        edges = tuple(e.getID() for e in path)
        lanes, _, _ = train_lanes(net_obj, edges, where)
        lane_of = {e.getID(): ln for e, ln in zip(path, lanes)}
        placed = []
        for s, c, (x, y) in zip(seq, chosen, xy):
            lane = lane_of[c.edge.getID()]
            pos, _ = lane.getClosestLanePosAndDist((x, y))
            spot = _platform(lane, float(pos), platform)
            if spot is None:  # the edge is too short: the nearest neighbour on the route
                i = edges.index(c.edge.getID())
                options = []
                for j in (i - 1, i + 1):
                    if 0 <= j < len(path):
                        ln = lane_of[path[j].getID()]
                        p2, _ = ln.getClosestLanePosAndDist((x, y))
                        sp = _platform(ln, float(p2), platform)
                        if sp is not None:
                            cx, cy = _at(ln, 0.5 * (sp[0] + sp[1]))
                            options.append((math.hypot(cx - x, cy - y), ln, sp))
                if not options:
                    raise InputError(
                        f"{where}: stop {s!r}: edge {c.edge.getID()!r} and its neighbours on "
                        f"the route are shorter than a platform ({platform:.1f} m: the train "
                        f"plus {PLATFORM_MARGIN_M:g} m at each end); place its <busStop> by hand")
                _, lane, spot = min(options, key=lambda o: o[0])
                notes.append(f"stop {s}: moved to edge {lane.getEdge().getID()} (its own edge "
                             f"{c.edge.getID()} is shorter than a platform)")
            cx, cy = _at(lane, 0.5 * (spot[0] + spot[1]))
            placed.append(MatchedStop(s, str(stops_df.loc[s].get("stop_name", "") or ""),
                                      lane.getEdge().getID(), lane.getID(), spot[0], spot[1],
                                      math.hypot(cx - x, cy - y)))
        for a, b in zip(placed, placed[1:]):
            if a.lane == b.lane and b.start_m < a.end_m:
                raise InputError(f"{where}: the platforms of stops {a.stop_id!r} and "
                                 f"{b.stop_id!r} overlap on lane {a.lane}; place them by hand")
        folder.mkdir(parents=True, exist_ok=True)
        net_rel, gtfs_rel = _copy_inputs(folder, gtfs, net_file)
        additional = folder / "sumo" / "busstops.add.xml"
        with atomic_write(additional, suffix=".tmp.xml") as tmp:
            tmp.write_text(_busstops_xml(placed), encoding="utf-8")
        probe = SumoConfig(route_toml=folder / "route.toml", name=rname, nodes=None, edges=None,
                           additional=additional, connections=None, tll=None, route_edges=edges,
                           step_length_s=0.5, sample_trips=1, warmup_s=300.0,
                           depart_window_s=90.0, max_trip_s=1800.0, cross_street_share=0.1,
                           train=train, demand=(), net=folder / net_rel)
        geometry = geometry_on(probe, folder / net_rel)
        placed = [dataclasses.replace(p, chainage_m=geometry.stops[p.stop_id].chainage_m)
                  for p in placed]
        bands = _time_bands(feed, route_id, d)
        title = str(feed.routes.set_index("route_id").loc[route_id].get("route_long_name", "")
                    or route_id)
        text = _route_toml(rname, f"{route_id} direction {d}: {title}", route_id, d, start,
                           gtfs_rel, net_rel, edges, day_types, bands, geometry.length_m,
                           segment_m, placed, geometry, vehicles_per_hour,
                           f"{gtfs.name} and {net_file.name}")
        with atomic_write(folder / "route.toml", suffix=".tmp.toml") as tmp:
            tmp.write_text(text, encoding="utf-8")
        far = [p for p in placed if p.offset_m > 30.0]
        if far:
            notes.append("platforms more than 30 m from their GTFS coordinates: " + ", ".join(
                f"{p.stop_id} ({p.offset_m:.0f} m)" for p in far))
        results.append(OnboardedRoute(final, rname, route_id, d, edges, tuple(placed), geometry,
                                      matched_by, tuple(notes)))
    return results


def _at(lane, pos: float) -> tuple[float, float]:
    import sumolib

    return sumolib.geomhelper.positionAtShapeOffset(lane.getShape(), pos)


def summary_table(routes: Sequence[OnboardedRoute]) -> str:
    """What ``init-route`` prints: per direction the folder, edges, stops and length."""
    out = []
    for r in routes:
        g = r.geometry
        out.append(f"{r.folder}/route.toml: route {r.name!r} (GTFS {r.route_id} direction "
                   f"{r.direction_id}), matched by {r.matched_by}")
        out.append(f"  {len(r.route_edges)} edges, {g.length_m:.1f} m, {len(g.signals)} "
                   f"signals, {len(r.stops)} stops:")
        out.append(f"  {'stop_id':<12} {'chainage_m':>10} {'edge':<16} {'off_m':>6}  name")
        for s in r.stops:
            out.append(f"  {s.stop_id:<12} {s.chainage_m:>10.1f} {s.edge:<16} "
                       f"{s.offset_m:>6.1f}  {s.name}")
        for n in r.notes:
            out.append(f"  note: {n}")
    return "\n".join(out)


def _shown(path: Path) -> str:
    """A path relative to the working folder where it lies inside it."""
    import os

    try:
        return os.path.relpath(path) if Path(path).resolve().is_relative_to(Path.cwd()) else str(path)
    except ValueError:
        return str(path)


def _short(text: str, n: int) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def route_info(route_dir) -> str:
    """``trackwear route-info``: the route on its chainage, to place segments and check stops.

    Chainage is metres along the lanes the train drives, junction lanes included, from the
    start of its lane on the first route edge (:class:`pipeline.sumo_network.RouteGeometry`).
    """
    from pipeline import checks
    from pipeline.config import load_route
    from pipeline.sumo_network import build_network

    cfg = load_route(route_dir)
    net_file = build_network(cfg.sumo)
    geo = geometry_on(cfg.sumo, net_file)
    net = read_net(str(net_file))
    out = [f"route {cfg.name!r}: {len(geo.route_edges)} edges, {geo.length_m:.2f} m along the "
           f"train's lanes (junction lanes included), network {_shown(net_file)}"]
    out.append("")
    out.append(f"{'edge':<20} {'lane':<24} {'start_m':>9} {'end_m':>9}  street")
    for e in geo.route_edges:
        street = net.getEdge(e).getName() or ""
        out.append(f"{e:<20} {geo.lanes[e]:<24} {geo.edge_start_m[e]:>9.1f} "
                   f"{geo.edge_end_m(e):>9.1f}  {street}")
    if geo.lane_changes:
        out.append(f"lane changes needed at the end of: {', '.join(geo.lane_changes)}")
    out.append("")
    out.append(f"{'stop_id':<14} {'edge':<20} {'start_m':>9} {'end_m':>9} {'chainage_m':>10}")
    for s in geo.stops.values():
        out.append(f"{s.stop_id:<14} {s.edge:<20} {s.start_m:>9.1f} {s.end_m:>9.1f} "
                   f"{s.chainage_m:>10.1f}")
    out.append("")
    out.append(f"{'chainage_m':>10}  {'signal':<32} junction")
    for sig in geo.signals:
        out.append(f"{sig.chainage_m:>10.1f}  {_short(sig.tls_id, 32):<32} "
                   f"{_short(sig.junction, 40)}")
    if not geo.signals:
        out.append("(no signalised junction on the route)")
    out.append("")
    out.append(f"{'segment':<10} {'start_m':>9} {'end_m':>9}  {'pavement':<24} road_class")
    for s in cfg.segments:
        out.append(f"{s.id:<10} {s.chainage_start_m:>9.1f} {s.chainage_end_m:>9.1f}  "
                   f"{s.pavement or '-':<24} {s.road_class}")
    try:
        checks.check_segments(cfg, geo)
        out.append(f"segments cover [0, {geo.length_m:.1f}] m")
    except InputError as exc:
        out.append(f"segments: {exc}")
    return "\n".join(out)
