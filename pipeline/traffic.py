"""Traffic stage: how the virtual rail train drives in mixed traffic, simulated with SUMO.

For each service pattern (day type x time band) the train runs along the route's ``route_edges``
through background traffic at that band's demand, stops at the timetable's stops for the
timetable's dwell times, and the stage records its trajectory: time, chainage, speed,
longitudinal acceleration and SUMO edge, every simulation step.

Layers
------
- The ``[sumo]`` section arrives typed: :class:`pipeline.config.SumoConfig` (with the train's
  SUMO vehicle type, :class:`pipeline.config.TrainVehicleType`), read by
  :func:`pipeline.config.load_route`.
- :func:`build_network` (:mod:`pipeline.sumo_network`) runs ``netconvert`` on the route's plain-XML nodes/edges (and optional
  connections/traffic-light files) into a cache folder, keyed by a hash of the inputs.
- :func:`route_geometry` gives the route length, the chainage at which each route edge starts
  and the stops (``<busStop>`` in the additional file) with their chainages.
- :func:`simulate_trip` runs one SUMO simulation through libsumo in a new worker process and
  returns the train's trajectory; :func:`simulate_patterns` runs K seeded sample trips per
  pattern (optionally several processes at a time) and writes them to Parquet.

Model
-----
- Background traffic: SUMO passenger cars (Krauss, SUMO's documented defaults), by the model
  ``[sumo] background`` names (:mod:`pipeline.demand`): the corridor model ``arterial``
  (Poisson arrivals at the two ends and the cross streets, sumolib's shortest paths for the
  passenger class), ``random`` (SUMO's randomTrips.py + duarouter, seeded per trip) or the
  band's own ``routes`` file. Traffic runs ``warmup_s`` before the train's departure window.
- The train (:class:`TrainVehicleType`) enters at the start of the first route edge, moving
  at the highest speed SUMO finds safe there or from rest (``[sumo] train_entry``,
  :func:`pipeline.demand.routes_xml`),
  at ``warmup_s + U(0, depart_window_s)`` drawn from the seed, keeps to its lane (guided: the
  rightmost lane a bus may use, :func:`pipeline.sumo_network.train_lanes`; SUMO changes lanes
  only where the route needs it),
  stops at each ``<busStop>`` given a dwell (front at the platform's far end) for that dwell,
  and leaves the network at the end of the last route edge.
- ``[sumo] section_m > 0``: each trip runs as several SUMO simulations, cut at served stops
  (:func:`section_stops`), each with the arterial traffic of its own stretch
  (:func:`pipeline.demand.window_od`) and joined where the train moved off the stop
  (:func:`_join_sections`); the train alone drives the same trajectory as in one simulation.
- Chainage is the position of the train's front [m] along ``route_edges``, from the start of
  the first edge (junction lanes included), the reference of ``route.toml`` chainages. It comes
  from SUMO's odometer, so it never decreases; the first value is about the train's length.

libsumo runs one simulation per process and is not thread-safe, so it is only ever imported in
a worker process (a plain subprocess of the same interpreter, one per trip); the calling process,
which writes Parquet, never loads it. This works from any thread and from daemonic processes
(``multiprocessing.Pool``, Dask workers), where ``multiprocessing`` children are not allowed.
The calling process draws the trip's traffic and writes its route file (:func:`_trip_plan`);
the worker runs :mod:`pipeline.sumo_trip` alone, which imports numpy and libsumo but none of
the pipeline's heavier libraries (121 MB against 267 MB per worker).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.config import SumoConfig
from pipeline.demand import (
    background_vehicles,
    od_table,
    random_background,
    routes_xml,
    sumo_attributes,
    window_od,
)
from pipeline.sumo_network import (
    BusStop,
    RouteGeometry,
    TrafficConfigError,
    TrafficSimulationError,
    as_sumo_config,
    build_network,
    geometry_on,
    read_net,
    route_geometry,
    stop_chainages,
    sumo_binary,
    unknown_name,
)
from pipeline.sumo_trip import (
    TRAJECTORY_COLUMNS,
    WORKER_CODE,
    Approach,
    SignalWait,
    TripFailed,
    TripPlan,
    run_trip,
)

__all__ = [
    "TRAJECTORY_COLUMNS",
    "BusStop",
    "RouteGeometry",
    "TrafficConfigError",
    "TrafficSimulationError",
    "build_network",
    "route_geometry",
    "SATURATED_FAILURE_SHARE",
    "SignalWait",
    "SmokeRun",
    "route_approaches",
    "simulate_trip",
    "smoke_run",
    "stop_chainages",
    "sumo_attributes",
    "traffic_state",
]


# --------------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _TripSpec:
    """One trip as the calling process knows it before its traffic is drawn (:func:`_trip_plan`
    turns it into the worker's :class:`~pipeline.sumo_trip.TripPlan`)."""

    cfg: SumoConfig
    net_file: Path
    od: tuple[tuple[float, tuple[str, ...]], ...]
    served: tuple[tuple[str, float], ...]
    pattern: str
    vehicles_per_hour: float
    seed: int
    depart_lane: int = 0
    routes: Path | None = None      # the band's own background file (background "routes")
    smoke: bool = False             # the train alone (validate's smoke run)
    signals: tuple = ()             # Signal records of the route, for messages
    lane_changes: bool = False      # the route needs a lane change somewhere
    geometry: RouteGeometry | None = None
    splits: tuple[str, ...] = ()    # bus stops between sections ([sumo] section_m)
    approaches: tuple[Approach, ...] = ()   # route_approaches(), for the traffic state


@dataclasses.dataclass(frozen=True)
class _Section:
    """One section of a sectioned trip (:func:`section_stops`): its index, the stop it starts
    from (with the times the train stood and moved off there in the previous section) and the
    stop it ends at ("" for the last)."""

    index: int
    start_stop: str = ""
    arrive_s: float = 0.0
    move_s: float = 0.0
    end_stop: str = ""


def section_stops(cfg: SumoConfig, geometry: RouteGeometry,
                  served: tuple[tuple[str, float], ...]) -> tuple[str, ...]:
    """The served stops at which a trip is cut into sections (``[sumo] section_m``).

    The route is cut into ``n = round(length / section_m)`` sections (at least one): for each
    ``k = 1 .. n - 1`` the served stop with a dwell (the train stands there, so the two
    sections join at rest) whose platform end is nearest to ``k x length / n``, each cut
    beyond the previous one. None with ``section_m = 0``.
    """
    if cfg.section_m <= 0:
        return ()
    n = max(1, round(geometry.length_m / cfg.section_m))
    cands = [(geometry.stops[s].end_m, s) for s, dwell in served if dwell > 0]
    cuts: list[str] = []
    prev = 0.0
    for k in range(1, n):
        later = [c for c in cands if c[0] > prev]
        if not later:
            break
        prev, stop = min(later, key=lambda c: abs(c[0] - k * geometry.length_m / n))
        cuts.append(stop)
    return tuple(cuts)


#: Share of the observed ends of green, at the signals ahead of the train, that left cars
#: queueing, above which a trip's traffic is flagged ``saturated``.
SATURATED_FAILURE_SHARE = 0.5

#: Fewer observed ends of green than this and a trip is neither flagged nor cleared.
MIN_GREEN_ENDS = 10


def route_approaches(net_file, geometry: RouteGeometry) -> tuple[Approach, ...]:
    """The route's signalised approaches, in route order: for each signal on the route
    (:attr:`RouteGeometry.signals`), the signal's links from the route edge that reaches it to
    the next route edge (the route's movement, all lanes, not only the train's), the lanes
    they leave from, that edge and the stop line's chainage [m]; ``from_s`` is a car's
    free-flow time [s] from the route's start to the stop line (each route edge's length at
    its speed limit), which :func:`_observed_approaches` turns into a simulation's time.
    """
    net = read_net(str(net_file))
    edges = geometry.route_edges
    free, t = {}, 0.0
    for e in edges:
        t += geometry.lane_length_m[e] / net.getEdge(e).getSpeed()
        free[e] = t
    by_node = {net.getEdge(e).getToNode().getID(): i for i, e in enumerate(edges[:-1])}
    out: list[Approach] = []
    for sig in geometry.signals:
        i = by_node.get(sig.junction)
        if i is None:
            continue
        e_in, e_out = net.getEdge(edges[i]), edges[i + 1]
        conns = [c for ln in e_in.getLanes() for c in ln.getOutgoing()
                 if c.getTo().getID() == e_out and c.getTLSID() == sig.tls_id]
        if not conns:
            continue
        out.append(Approach(sig.tls_id, tuple(sorted({c.getTLLinkIndex() for c in conns})),
                            tuple(sorted({c.getFromLane().getID() for c in conns})), edges[i],
                            float(sig.chainage_m), free[edges[i]], len(out)))
    return tuple(out)


def traffic_state(green_ends: np.ndarray, approaches: tuple[Approach, ...]) -> dict:
    """A trip's traffic state at the signals ahead of the train, from its ends of green
    (``_green_ends`` of :func:`pipeline.sumo_trip.run_trip`).

    Below a signal's capacity the queue each red builds clears in the next green, but for a
    car or two of random arrivals; where the demand exceeds what the green passes, cars are
    left over cycle after cycle (a *cycle failure*, the field measure of an oversaturated
    approach) and the queue grows for as long as the demand lasts: the train's trip time then
    depends on how long the simulation has run, not only on the band's demand, and a trip
    simulated in sections (``[sumo] section_m``) starts each section with the queues of a
    fresh warm-up. The ends of green are those the trip's SUMO simulation observed
    (:func:`pipeline.sumo_trip._green_end_watch`): at the approaches the train had not passed
    yet, once the background could have reached them.

    Returns
    -------
    dict
        ``green_ends`` (observed), ``cycle_failure_share`` (of those, the share that left
        cars halting; NaN without any), ``residual_queue_veh_per_lane`` (cars left halting
        per approach lane, the mean; NaN without any) and ``saturated``: ``cycle_failure_share
        > SATURATED_FAILURE_SHARE``, or None with fewer than :data:`MIN_GREEN_ENDS` ends.

    Notes
    -----
    The threshold is this project's choice: more than half the cycles. On the 18 km benchmark
    arterial (``bench/traffic.py --demands 700,1000,1200,1350 --seed S``, seeds 0-2; 2 lanes a
    direction, 90 s cycles, 47 s of green), whole route: 0.03 of the greens failed at
    700 veh/h, 0.15-0.22 at 1000 (a demand its junctions pass in full: the cars counted past
    them equal it, ``--flows``), 0.34-0.46 at 1200 and 0.50-0.62 at 1350 (fewer cars pass
    than arrive). The share measures the simulated queues, and a short simulation has had
    little time to grow them: on a 4.5 km corridor 0.38-0.46 failed even at 1600 veh/h, and
    the 18 km route in 4 km sections 0.20 at 1350 (``docs/new_route.md`` section 6).
    """
    ends = np.asarray(green_ends, dtype=float).reshape(-1, 3)
    n = len(ends)
    if n == 0:
        return {"green_ends": 0, "cycle_failure_share": float("nan"),
                "residual_queue_veh_per_lane": float("nan"), "saturated": None}
    lanes = np.array([len(a.lanes) for a in approaches], dtype=float)
    left = ends[:, 2]
    share = float(np.mean(left > 0))
    return {"green_ends": int(n), "cycle_failure_share": share,
            "residual_queue_veh_per_lane": float(np.mean(left / lanes[ends[:, 1].astype(int)])),
            "saturated": None if n < MIN_GREEN_ENDS else bool(share > SATURATED_FAILURE_SHARE)}


def _check_dwell(cfg: SumoConfig, geometry: RouteGeometry, dwell_s: Mapping[str, float],
                 pattern: str) -> tuple[tuple[str, float], ...]:
    if not isinstance(dwell_s, Mapping):
        raise TrafficConfigError(f"pattern {pattern!r}: dwell_s must be a mapping stop_id -> seconds")
    for stop_id, dwell in dwell_s.items():
        if stop_id not in geometry.stops:
            raise unknown_name("stop_id", str(stop_id), geometry.stops, f"pattern {pattern!r} dwell_s",
                           f"the <busStop> ids of {cfg.additional}")
        if isinstance(dwell, bool) or not isinstance(dwell, int | float | np.number) \
                or not math.isfinite(dwell) or dwell < 0:
            raise TrafficConfigError(
                f"pattern {pattern!r} dwell_s[{stop_id!r}] must be a finite number of seconds >= 0, got {dwell!r}"
            )
    return tuple((s, float(dwell_s[s])) for s in geometry.stops if s in dwell_s)


def _prepare(route, pattern: str, vehicles_per_hour: float, dwell_s: Mapping[str, float],
             seed: int, cache_dir, day_type: str | None = None, band: str | None = None,
             smoke: bool = False) -> _TripSpec:
    cfg = as_sumo_config(route)
    if isinstance(vehicles_per_hour, bool) or not isinstance(vehicles_per_hour, int | float | np.number) \
            or not math.isfinite(vehicles_per_hour) or vehicles_per_hour < 0:
        raise TrafficConfigError(
            f"pattern {pattern!r}: vehicles_per_hour must be a finite number >= 0, got {vehicles_per_hour!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise TrafficConfigError(f"pattern {pattern!r}: seed must be an integer >= 0, got {seed!r}")
    net_file = build_network(cfg, cache_dir)
    geometry = geometry_on(cfg, net_file)
    served = _check_dwell(cfg, geometry, dwell_s, pattern)
    routes = None
    od: tuple = ()
    if not smoke:
        if cfg.background == "arterial":
            od = od_table(cfg, net_file)
        elif cfg.background == "routes":
            routes = cfg.demand_of(day_type, band).routes
    lane = int(geometry.lanes[cfg.route_edges[0]].rsplit("_", 1)[1])
    return _TripSpec(cfg, net_file, od, served, str(pattern), float(vehicles_per_hour),
                     int(seed), lane, routes, smoke, geometry.signals, bool(geometry.lane_changes),
                     geometry, section_stops(cfg, geometry, served),
                     () if smoke else route_approaches(net_file, geometry))


def _section_window(spec: _TripSpec, sec: _Section) -> tuple[float, float]:
    """The chainage stretch [m] whose background traffic a section simulates: from its start
    stop to its end stop (the route's ends for the first and last), ``section_overlap_m``
    beyond each."""
    geo, cfg = spec.geometry, spec.cfg
    lo = geo.stops[sec.start_stop].end_m if sec.start_stop else 0.0
    hi = geo.stops[sec.end_stop].end_m if sec.end_stop else geo.length_m
    return lo - cfg.section_overlap_m, hi + cfg.section_overlap_m


def _trip_plan(spec: _TripSpec, folder: Path,
               section: _Section | None = None) -> tuple[TripPlan, float]:
    """Draw the trip's traffic from its seed, write its route files into ``folder`` and give
    the worker's :class:`~pipeline.sumo_trip.TripPlan` and the train's planned departure [s].

    Runs in the calling process, so the worker imports nothing of the pipeline but
    :mod:`pipeline.sumo_trip`. The random streams are the seed's: the train's departure offset
    from ``[seed, 0]``, the background vehicles (and ``randomTrips.py``'s seed) from
    ``[seed, 1]``, SUMO's own from ``seed``.

    ``section``: one section of a sectioned trip (``[sumo] section_m``). Its background is the
    arterial table's part within the section's stretch (:func:`pipeline.demand.window_od`),
    drawn from ``[seed, 1, k]`` for section ``k > 0`` (SUMO's seed ``seed + k``), from
    ``warmup_s`` before the train stood at its start stop in the previous section (SUMO's
    clock is the trip's: the signals are in the same phases); the train is inserted standing
    at that stop then and moves off when it did there.
    """
    cfg = spec.cfg
    k = section.index if section is not None else 0
    od = spec.od
    if section is not None and od:
        od = window_od(od, spec.net_file, spec.geometry, *_section_window(spec, section))
    served, resume, offset, first_edge = spec.served, None, 0.0, cfg.route_edges[0]
    lane = spec.depart_lane
    if k == 0:
        train_rng = np.random.default_rng([spec.seed, 0])
        traffic_rng = np.random.default_rng([spec.seed, 1])
        depart = cfg.warmup_s + float(train_rng.uniform(0.0, cfg.depart_window_s))
        if spec.smoke:
            depart = 0.0
        begin = 0.0
    else:
        traffic_rng = np.random.default_rng([spec.seed, 1, k])
        stop = spec.geometry.stops[section.start_stop]
        edges = cfg.route_edges[cfg.route_edges.index(stop.edge):]
        resume = (stop.stop_id, section.move_s - cfg.step_length_s, edges)
        order = list(spec.geometry.stops)
        here = order.index(stop.stop_id)
        served = tuple((s, d) for s, d in spec.served if order.index(s) > here)
        offset, first_edge = float(spec.geometry.edge_start_m[stop.edge]), stop.edge
        lane = int(stop.lane.rsplit("_", 1)[1])
        depart = section.arrive_s
        begin = max(0.0, depart - (0.0 if spec.smoke else cfg.warmup_s))
    horizon = depart + cfg.max_trip_s
    approaches = _observed_approaches(spec, section, begin)
    vehicles = background_vehicles(od, spec.vehicles_per_hour, horizon, traffic_rng, begin)
    rou = folder / "trip.rou.xml"
    rou.write_text(routes_xml(cfg, od, vehicles, depart, served, lane, resume),
                   encoding="utf-8")
    route_files = [rou]
    if spec.routes is not None:
        route_files.append(spec.routes)
    elif cfg.background == "random" and not spec.smoke:
        extra = random_background(cfg, spec.net_file, spec.vehicles_per_hour, horizon,
                                  int(traffic_rng.integers(2**31)), folder)
        if extra is not None:
            route_files.append(extra)
    args = (
        sumo_binary("sumo"), "--net-file", str(spec.net_file),
        "--additional-files", str(cfg.additional),
        "--route-files", ",".join(str(f) for f in route_files),
        "--step-length", f"{cfg.step_length_s:g}", "--seed", str((spec.seed + k) % 2**31),
        # the insertion check fires at horizon, the trip check max_trip_s after insertion
        "--begin", f"{begin:.2f}", "--end", f"{horizon + cfg.max_trip_s + 60:.1f}",
        "--tls.yellow.min-decel", f"{cfg.train.decel_m_s2:g}",
        "--time-to-teleport", "300", "--collision.action", "warn",
        "--no-step-log", "true", "--no-warnings", "true", "--verbose", "false",
        "--duration-log.disable", "true",
    )
    what = f"pattern {spec.pattern!r}, seed {spec.seed}"
    if section is not None:
        what += f", section {k + 1} of {len(spec.splits) + 1}" + (
            f" from bus stop {section.start_stop!r}" if section.start_stop else "")
    plan = TripPlan(
        sumo_args=args, log_file=str(folder / "sumo-stderr.log"), what=what,
        vehicles_per_hour=spec.vehicles_per_hour, first_edge=first_edge,
        horizon_s=horizon, max_trip_s=cfg.max_trip_s, max_signal_wait_s=cfg.max_signal_wait_s,
        signals=tuple((sig.tls_id, float(sig.chainage_m)) for sig in spec.signals),
        lane_changes=spec.lane_changes, net_file=str(spec.net_file),
        additional=str(cfg.additional), chainage_offset_m=offset,
        end_stop=section.end_stop if section is not None else "",
        approaches=approaches,
    )
    return plan, depart


def _observed_approaches(spec: _TripSpec, section: _Section | None, begin: float) -> tuple:
    """The approaches a trip's simulation (or one section's) observes, each with ``from_s``
    the time [s] from which its background can have reached it: ``begin`` plus a car's free-flow time
    from where the simulated traffic starts (the route's start, or the section's stretch) to
    its stop line. A section observes the approaches between its start and end stops (the
    next one observes those beyond)."""
    if not spec.approaches:
        return ()
    lo, hi = 0.0, math.inf
    if section is not None and section.index > 0:
        lo = spec.geometry.stops[section.start_stop].end_m
    if section is not None and section.end_stop:
        hi = spec.geometry.stops[section.end_stop].end_m
    entry = 0.0 if section is None else max(0.0, _section_window(spec, section)[0])
    at = [0.0] + [a.chainage_m for a in spec.approaches]
    free = [0.0] + [a.from_s for a in spec.approaches]
    t_entry = float(np.interp(entry, at, free))
    return tuple(a._replace(from_s=begin + max(0.0, a.from_s - t_entry))
                 for a in spec.approaches if lo < a.chainage_m <= hi)


def _run_trip(spec: _TripSpec) -> dict[str, np.ndarray]:
    """Run one trip's SUMO simulation in this process (benchmarks; the stage uses
    :func:`_run_in_worker`): libsumo must not have run a simulation in this process before."""
    if spec.splits:
        raise ValueError("a sectioned trip ([sumo] section_m) runs one SUMO simulation per "
                         "section, each in a process of its own: use _run_in_worker")
    with tempfile.TemporaryDirectory(prefix="trackwear-trip-") as tmp:
        plan, depart = _trip_plan(spec, Path(tmp))
        try:
            out = run_trip(plan)
        except TripFailed as exc:
            raise TrafficSimulationError(str(exc)) from None
    out["_depart_s"] = np.asarray([depart])
    return out


def _frame(arrays: Mapping[str, np.ndarray]) -> pd.DataFrame:
    df = pd.DataFrame({c: arrays[c] for c in TRAJECTORY_COLUMNS})
    df["edge"] = df["edge"].astype(str)
    df["stop_id"] = df["stop_id"].astype(str)
    return df


def _run_in_worker(spec: _TripSpec) -> dict[str, np.ndarray]:
    """Run :func:`_run_trip` in a new Python process and return its arrays.

    A plain subprocess of this interpreter rather than ``multiprocessing``: it also works from
    daemonic processes (``multiprocessing.Pool`` and Dask workers may not have children), from
    any thread, and does not re-import the caller's ``__main__``. Every trip gets a fresh
    process, so libsumo never runs two simulations in one process. A sectioned trip runs its
    sections one after the other, a process each, and joins them (:func:`_join_sections`).
    """
    if not spec.splits:
        return _run_plan_in_worker(spec, None)
    sec = _Section(0, end_stop=spec.splits[0])
    pieces = []
    for k in range(len(spec.splits) + 1):
        out = _run_plan_in_worker(spec, sec)
        pieces.append((sec, out))
        if k < len(spec.splits):
            arrive, move = (float(x) for x in out["_split_s"])
            sec = _Section(k + 1, spec.splits[k], arrive, move,
                           spec.splits[k + 1] if k + 1 < len(spec.splits) else "")
    return _join_sections(pieces, spec.cfg.step_length_s)


def _join_sections(pieces, step_s: float) -> dict[str, np.ndarray]:
    """One trajectory from a sectioned trip's sections: each section's rows from the step at
    which the train moved off its start stop in the previous section (the previous section's
    rows end just before it), on the first section's clock. A train inserted at its start stop
    later than that step (a car stood on its place) stood there meanwhile: those steps are
    filled at rest."""
    first = pieces[0][1]
    t0 = float(first["_insert_s"][0])
    cols = {c: [] for c in TRAJECTORY_COLUMNS}
    waits: list[SignalWait] = []
    ends: list[np.ndarray] = []
    for sec, out in pieces:
        ins = float(out["_insert_s"][0])
        t = np.asarray(out["time_s"]) + ins  # the trip's clock
        i0 = 0 if sec.index == 0 else int(np.searchsorted(t, sec.move_s - 1e-6))
        if i0 == t.size:
            raise TrafficSimulationError(f"section {sec.index + 1} from bus stop "
                                         f"{sec.start_stop!r} recorded no step after "
                                         f"{sec.move_s:g} s")
        if sec.index > 0 and t[i0] > sec.move_s + 1e-6:
            gap = np.arange(sec.move_s, t[i0] - 1e-6, step_s)
            cols["time_s"].append(gap - t0)
            cols["chainage_m"].append(np.full(gap.size, out["chainage_m"][i0]))
            cols["speed_m_s"].append(np.zeros(gap.size))
            cols["accel_m_s2"].append(np.zeros(gap.size))
            cols["edge"].append(np.full(gap.size, out["edge"][i0], dtype=object))
            cols["stop_id"].append(np.full(gap.size, sec.start_stop, dtype=object))
        cols["time_s"].append(t[i0:] - t0)
        for c in TRAJECTORY_COLUMNS[1:]:
            cols[c].append(np.asarray(out[c])[i0:])
        waits += [dataclasses.replace(w, time_s=w.time_s + ins - t0) for w in out["_signal_waits"]]
        ends.append(out.get("_green_ends", np.empty((0, 3))))
    joined: dict = {c: np.concatenate(v) for c, v in cols.items()}
    joined["_green_ends"] = np.concatenate(ends).reshape(-1, 3)
    joined["_insert_s"] = np.asarray([t0])
    joined["_depart_s"] = first["_depart_s"]
    joined["_signal_waits"] = waits
    joined["_sections"] = [(sec.start_stop, sec.move_s if sec.index else t0) for sec, _ in pieces]
    return joined


def _run_plan_in_worker(spec: _TripSpec, section: _Section | None) -> dict[str, np.ndarray]:
    """One SUMO simulation (a trip, or one section of it) in a new Python process."""
    with tempfile.TemporaryDirectory(prefix="trackwear-trip-") as tmp:
        plan, depart = _trip_plan(spec, Path(tmp), section)
        what = plan.what
        plan_file, result_file = Path(tmp) / "plan.pkl", Path(tmp) / "result.pkl"
        plan_file.write_bytes(pickle.dumps(plan, protocol=pickle.HIGHEST_PROTOCOL))
        paths = [os.path.abspath(p) for p in sys.path if p]  # the child imports as we do
        proc = subprocess.run(
            [sys.executable, "-c", WORKER_CODE, json.dumps(paths), str(plan_file), str(result_file)],
            capture_output=True, text=True,
        )
        if not result_file.is_file():
            tail = "\n  ".join((proc.stderr or proc.stdout).strip().splitlines()[-10:])
            raise TrafficSimulationError(
                f"the SUMO worker process failed ({what}, exit code {proc.returncode}):\n  {tail}"
            )
        result = pickle.loads(result_file.read_bytes())
    if "ok" in result:
        result["ok"]["_depart_s"] = np.asarray([depart])
        return result["ok"]
    raise TrafficSimulationError(result["message"])


def simulate_trip(route: str | os.PathLike[str] | SumoConfig, pattern: str, day_type: str, band: str,
                  vehicles_per_hour: float, dwell_s: Mapping[str, float], seed: int,
                  cache_dir: str | os.PathLike[str] | None = None) -> pd.DataFrame:
    """Simulate one trip of the train through background traffic.

    The simulation runs in a new worker process (libsumo allows one simulation per process and
    is not thread-safe), so this can be called from any process or thread.

    Parameters
    ----------
    route : path or SumoConfig
        Route folder, its ``route.toml``, or a loaded config.
    pattern : str
        Service pattern label, used in messages.
    day_type, band : str
        Day type and time band of the pattern (labels; the demand is ``vehicles_per_hour``).
    vehicles_per_hour : float
        Background traffic [veh/h] entering the arterial at each of its two ends; each cross
        street adds ``cross_street_share`` times that (see :class:`DemandBand`).
    dwell_s : mapping
        ``stop_id -> dwell [s]`` of the stops the train serves; stops of the route missing here
        are passed without stopping. A dwell of 0 s is a stop with no standing time.
    seed : int
        Seed of the background traffic, the train's departure offset in the window and SUMO's
        random numbers: same seed, same trajectory.
    cache_dir : path, optional
        Network cache folder (see :func:`build_network`).

    Returns
    -------
    pandas.DataFrame
        One row per simulation step while the train is in the network: ``time_s`` [s] since
        its departure, ``chainage_m`` [m] of its front along the route (never decreasing),
        ``speed_m_s`` [m/s], ``accel_m_s2`` [m/s^2] (SUMO's acceleration over the last step),
        ``edge`` (SUMO edge id; ``:J1_11`` style ids are junction lanes) and ``stop_id`` (the
        busStop the train stands at, else ""). ``attrs`` holds the pattern, seed, demand, the
        planned departure ``depart_s`` and the actual insertion time ``insert_s`` in the
        simulation [s] (later than planned if its entry lane was occupied), the train's
        ``signal_waits`` and the ``traffic_state`` at the signals ahead of it
        (:func:`traffic_state`: whether the band's demand saturates them).

    Raises
    ------
    TrafficConfigError
        Bad config or arguments (unknown edge or stop id, netconvert failure, ...).
    TrafficSimulationError
        SUMO failed, or the train was stuck, teleported or not inserted.
    """
    spec = _prepare(route, pattern, vehicles_per_hour, dwell_s, seed, cache_dir, day_type, band)
    arrays = _run_in_worker(spec)
    df = _frame(arrays)
    df.attrs.update(pattern=str(pattern), day_type=day_type, band=band, seed=int(seed),
                    vehicles_per_hour=float(vehicles_per_hour),
                    depart_s=float(arrays["_depart_s"][0]),
                    insert_s=float(arrays["_insert_s"][0]),
                    signal_waits=[dataclasses.asdict(w) for w in arrays["_signal_waits"]],
                    traffic_state=traffic_state(arrays["_green_ends"], spec.approaches))
    if "_sections" in arrays:
        df.attrs["sections"] = [{"start_stop": stop, "start_s": move - df.attrs["insert_s"]}
                                for stop, move in arrays["_sections"]]
    return df


@dataclasses.dataclass(frozen=True)
class SmokeRun:
    """The train alone over the route (``validate``): how long, and where it waited."""

    trip_s: float
    length_m: float
    stops_served: tuple[str, ...]
    signal_waits: tuple[SignalWait, ...]
    max_signal_wait_s: float
    sections: tuple[str, ...] = ()
    """The stops at which the trip was cut into sections (``[sumo] section_m``)."""

    @property
    def long_waits(self) -> tuple[SignalWait, ...]:
        """Waits at a signal longer than the route's ``max_signal_wait_s``."""
        return tuple(w for w in self.signal_waits if w.wait_s > self.max_signal_wait_s)


def smoke_run(route: str | os.PathLike[str] | SumoConfig, dwell_s: Mapping[str, float],
              cache_dir: str | os.PathLike[str] | None = None) -> SmokeRun:
    """Run the train alone over the route in SUMO, with the given dwells (``validate``).

    Catches what a full run would fail on before any traffic is simulated: a route SUMO cannot
    drive (no connection, a lane the train may not use), a stop it cannot serve, a teleport
    (with its cause), and a signal that holds the train longer than ``[sumo]
    max_signal_wait_s`` (the network's own signal plan: OSM-derived programs can hold a minor
    movement for many minutes).

    Raises
    ------
    TrafficConfigError
        SUMO rejected the inputs, or the train waited longer than ``max_signal_wait_s`` at a
        signal (the message names each signal, its chainage and the wait).
    TrafficSimulationError
        The train was teleported or did not finish within ``max_trip_s``; the message says why.
    """
    cfg = as_sumo_config(route)
    spec = _prepare(cfg, "smoke run", 0.0, dwell_s, 0, cache_dir, smoke=True)
    arrays = _run_in_worker(spec)
    served = tuple(dict.fromkeys(s for s in arrays["stop_id"] if s))
    run = SmokeRun(float(arrays["time_s"][-1]), float(arrays["chainage_m"][-1]), served,
                   tuple(arrays["_signal_waits"]), cfg.max_signal_wait_s, spec.splits)
    if run.long_waits:
        listing = "; ".join(f"signal {w.tls_id!r} at chainage {w.chainage_m:.0f} m held the "
                            f"train {w.wait_s:.0f} s" for w in run.long_waits)
        raise TrafficConfigError(
            f"{cfg.route_toml}: smoke run (the train alone): {listing}, longer than "
            f"[sumo] max_signal_wait_s = {cfg.max_signal_wait_s:g} s; the network's signal "
            f"plan for that movement needs a shorter cycle (or raise the limit)")
    missing = [s for s, _ in spec.served if s not in served]
    if missing:
        raise TrafficSimulationError(
            f"{cfg.route_toml}: smoke run (the train alone): the train passed bus stop(s) "
            f"{', '.join(missing)} without stopping")
    return run
