"""Checks of a route's parts against each other, run by ``prepare`` (so by ``run`` and
``validate`` alike) before anything is simulated.

Each check raises :class:`models.errors.InputError` with a message that names the file, the
field or row, the value found and what is allowed:

- :func:`check_time_bands`: every trip of the line falls in a time band and a day type;
- :func:`check_served_stops`: every GTFS stop the line serves has a ``<busStop>``;
- :func:`check_stop_order`: the bus stops lie along ``route_edges`` in the trips'
  ``stop_sequence`` order (reversed order: the edges are the other direction's);
- :func:`check_segments`: the segments cover exactly ``[0, route length]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from models.errors import InputError
from pipeline.config import RouteConfig
from pipeline.service_day import format_time
from pipeline.sumo_network import RouteGeometry

__all__ = ["SEGMENT_TOLERANCE_M", "check_segments", "check_served_stops", "check_stop_order",
           "check_time_bands", "served_stop_order"]

SEGMENT_TOLERANCE_M = 1.0
"""The last segment may end this close to the route's end [m] (edge lengths are rounded to
centimetres by netconvert; a metre is the resolution of the damage results)."""


def _listing(items: Sequence[str], n: int = 5) -> str:
    shown = ", ".join(items[:n])
    return shown + (f" and {len(items) - n} more" if len(items) > n else "")


def check_time_bands(cfg: RouteConfig, runs: pd.DataFrame, dates: pd.DatetimeIndex) -> None:
    """No trip of the line outside every time band or on a weekday in no day type.

    ``runs`` and ``dates`` are :func:`pipeline.timetable.unassigned`'s.
    """
    tt = cfg.timetable
    where = f"{tt.gtfs}"
    if len(runs):
        bands = ", ".join(f"{b.name} {b.start}-{b.end}" for b in tt.time_bands)
        first = [f"trip {r.trip_id!r} at {format_time(r.start_s)}" for r in runs.itertuples()]
        raise InputError(
            f"{where}: {len(runs)} trip(s) of route {tt.route_id!r} direction "
            f"{tt.direction_id} start outside every [[timetable.time_bands]] of {cfg.path} "
            f"({bands}): {_listing(first)}; add or widen a band to cover them")
    if len(dates):
        days = sorted({d.day_name().lower() for d in dates})
        names = ", ".join(f"{d.name} ({' '.join(d.weekdays)})" for d in tt.day_types)
        raise InputError(
            f"{where}: route {tt.route_id!r} direction {tt.direction_id} has trips on "
            f"{', '.join(days)} (first {dates[0].date()}), a weekday in no "
            f"[[timetable.day_types]] of {cfg.path} ({names}); add it to a day type")


def served_stop_order(dwells: pd.DataFrame) -> list[str]:
    """Stops in the trips' ``stop_sequence`` order, over every pattern (first visit)."""
    d = dwells.sort_values(["stop_sequence"], kind="stable")
    return list(dict.fromkeys(str(s) for s in d["stop_id"]))


def check_served_stops(cfg: RouteConfig, geometry: RouteGeometry, dwells: pd.DataFrame,
                       stop_names: dict[str, str] | None = None) -> None:
    """Every stop the line's trips serve has a ``<busStop>`` of the same id on the route."""
    missing = [s for s in served_stop_order(dwells) if s not in geometry.stops]
    if missing:
        names = stop_names or {}
        shown = [f"{s!r}" + (f" ({names[s]})" if names.get(s) else "") for s in missing]
        have = ", ".join(geometry.stops) or "none"
        raise InputError(
            f"{cfg.sumo.additional}: no <busStop> for GTFS stop(s) {_listing(shown)} served "
            f"by route {cfg.timetable.route_id!r} direction {cfg.timetable.direction_id} "
            f"(stop_times.txt); every served stop needs a <busStop id=\"<stop_id>\"> on the "
            f"route's lanes (busStops there: {have})")


def check_stop_order(cfg: RouteConfig, geometry: RouteGeometry, dwells: pd.DataFrame) -> None:
    """Bus stops along ``route_edges`` in the order the trips of each pattern visit them."""
    tt = cfg.timetable
    for pattern, d in dwells.groupby("pattern", sort=False):
        order = [s for s in served_stop_order(d) if s in geometry.stops]
        if len(order) < 2:
            continue
        chain = [geometry.stops[s].chainage_m for s in order]
        if all(a < b for a, b in zip(chain, chain[1:])):
            continue
        if all(a > b for a, b in zip(chain, chain[1:])):
            raise InputError(
                f"{cfg.path}: timetable.direction_id = {tt.direction_id}: its trips visit the "
                f"stops in the reverse order of [sumo] route_edges (first stop {order[0]!r} is "
                f"at chainage {chain[0]:.0f} m, last {order[-1]!r} at {chain[-1]:.0f} m): the "
                f"edges are the other direction's; use that direction's edges and bus stops, "
                f"or the other direction_id")
        for (a, ca), (b, cb) in zip(zip(order, chain), zip(order[1:], chain[1:])):
            if cb <= ca:
                raise InputError(
                    f"{cfg.sumo.additional}: bus stops out of stop_sequence order: route "
                    f"{tt.route_id!r} direction {tt.direction_id} (pattern {pattern}) visits "
                    f"{a!r} before {b!r}, but along [sumo] route_edges {b!r} is at chainage "
                    f"{cb:.0f} m and {a!r} at {ca:.0f} m")


def check_segments(cfg: RouteConfig, geometry: RouteGeometry) -> None:
    """The segments cover exactly ``[0, route length]`` (within :data:`SEGMENT_TOLERANCE_M`).

    The config already makes them contiguous from 0; here the end is checked against the
    route's length on the network (chainage along the train's lanes, junction lanes included).
    """
    last = cfg.segments[-1]
    i = len(cfg.segments) - 1
    end, length = last.chainage_end_m, geometry.length_m
    if abs(end - length) <= SEGMENT_TOLERANCE_M:
        return
    what = (f"ends {length - end:.1f} m short of the route's end" if end < length else
            f"runs {end - length:.1f} m past the route's end")
    raise InputError(
        f"{cfg.path}: field 'segments[{i}].chainage_end_m': segment {last.id!r} {what} "
        f"(chainage_end_m = {end:g} m, route length {length:.1f} m along the train's lanes, "
        f"junction lanes included; `trackwear route-info` lists them): the segments must "
        f"cover exactly [0, {length:.1f}] m")


def check_simulation(plan, cache_dir=None):
    """What only SUMO can tell, before a run: background inputs, then the train alone.

    - ``background = "routes"``: every band's route file is routed by ``duarouter`` (every
      vehicle's edges and class);
    - ``background = "random"``: ``randomTrips.py`` builds ten minutes of the largest band's
      demand (it fails on a network without edges for passenger cars);
    - ``background = "arterial"``: the corridor's background routes are built;
    - a smoke run of the train alone over the route with the dwells of the pattern serving
      the most stops (:func:`pipeline.traffic.smoke_run`): an impossible route, a teleport, a
      signal holding the train longer than ``max_signal_wait_s``.

    Returns
    -------
    pipeline.traffic.SmokeRun
    """
    import tempfile
    from pathlib import Path

    from pipeline import demand, traffic

    sumo = plan.config.sumo
    net_file = traffic.build_network(sumo, cache_dir)
    if sumo.background == "routes":
        for i, d in enumerate(sumo.demand):
            demand.check_routes_file(net_file, d.routes,
                                     f"{sumo.route_toml}: field 'sumo.demand[{i}].routes'")
    elif sumo.background == "random":
        peak = max((d.vehicles_per_hour or 0.0 for d in sumo.demand), default=0.0)
        if peak > 0:
            with tempfile.TemporaryDirectory(prefix="trackwear-validate-") as tmp:
                out = demand.random_background(sumo, net_file, peak, 600.0, 0, Path(tmp))
                if out is None or "<vehicle" not in out.read_text(encoding="utf-8"):
                    raise InputError(
                        f"{sumo.route_toml}: sumo.background = \"random\": randomTrips.py found "
                        f"no routable car trip on {net_file} at {peak:g} veh/h")
    else:
        demand.od_table(sumo, net_file)
    jobs = sorted(plan.traffic_jobs, key=lambda j: -len(j["dwell_s"]))
    dwell = jobs[0]["dwell_s"] if jobs else {}
    return traffic.smoke_run(sumo, dwell, cache_dir)
