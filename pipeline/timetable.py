"""Timetable stage: how often the train passes each road section (N of the paper's eq 8).

The stage takes a GTFS feed read by :mod:`pipeline.gtfs`, expands it into the runs of every
trip on every service date, groups them into service patterns (day type x time band, from
:mod:`pipeline.service_day`) for the SUMO stage, and counts passes over assessment horizons of
N years for the damage stage.

GTFS rules applied (https://gtfs.org/documentation/schedule/reference/)
----------------------------------------------------------------------
* A service runs on a date when calendar.txt has its weekday flag set and the date lies in
  [start_date, end_date]; calendar_dates.txt exception_type 1 adds the date, 2 removes it. A
  service may be defined by calendar_dates.txt alone.
* A trip listed in frequencies.txt is a template: it runs at ``start_time + k * headway_secs``
  for every k with a start before ``end_time`` (end exclusive), for both ``exact_times`` 1
  (the schedule is exact) and 0 (headway-based; the nominal start times are used, so the
  count is the same). Its own stop_times give the offsets from its first departure. A
  template is not also counted as a timetabled trip.
* Times are seconds after "noon minus 12 h" of the service date and may exceed 24:00:00: a trip
  starting at 24:30:00 belongs to the service date it started on, never to the next date.
* A trip is assigned to a time band by its first departure time (departure at its first stop),
  and to a day type by the weekday of its service date.

Conventions (paper Table 8)
---------------------------
* A horizon of N years is N x 365 consecutive service dates from ``start_date`` (leap days are
  ordinary dates; the 10-year horizon from 2027-01-01 ends 2036-12-28).
* With an annual growth rate g, the trips on the date with index i (0 for ``start_date``) are
  multiplied by (1 + g)^k with k = floor(i / 365).
* Passes per section = trips of the route and direction that serve the section. A section is
  given by its two bounding stops (``section=(stop_a, stop_b)``, in either order); a trip
  serves it when its stop_times visit both stops. Without a section every trip of the route
  and direction counts, which is right for routes whose trips all run end to end (the demo).
  For trips that visit one bounding stop twice (loops) the trip still counts once.
* Paper Table 8: 288 passes a day -> 105 120 / 525 600 / 1 051 200 passes in 1 / 5 / 10 years.

API
---
``service_patterns``, ``pattern_dwells`` (day type x time band) and ``passes_by_horizon``
(paper Table 8), as :func:`pipeline.assess.prepare` calls them with the route's typed
``[timetable]`` (day types and time bands are tuples of :class:`pipeline.service_day.DayType`
and :class:`~pipeline.service_day.TimeBand`, validated by :mod:`pipeline.config`);
``trips_per_date(feed_or_path, start_date, end_date)`` (dates inclusive) for checks against
other tools. All count trips through one path (:func:`_tally`). Every function taking ``feed``
also takes a path. ``read_feed``, ``Feed``, ``FeedError`` and ``FeedWarning`` are those of
:mod:`pipeline.gtfs`, re-exported.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import date, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.gtfs import Feed, FeedError, FeedWarning, as_feed, read_feed
from pipeline.service_day import UNASSIGNED, WEEKDAYS, DayType, TimeBand, format_time

__all__ = [
    "DAYS_PER_YEAR",
    "Feed",
    "FeedError",
    "FeedWarning",
    "passes_by_horizon",
    "pattern_dwells",
    "read_feed",
    "service_patterns",
    "trips_per_date",
    "unassigned",
]

DAYS_PER_YEAR = 365
"""Service dates per horizon year (paper Table 8)."""


def _as_date(value: Any, name: str = "start_date") -> date:
    if isinstance(value, pd.Timestamp):
        return value.date()
    if isinstance(value, datetime):
        return value.date()
    if isinstance(value, date):
        return value
    if isinstance(value, np.datetime64):
        return pd.Timestamp(value).date()
    if isinstance(value, str):
        for fmt in ("%Y-%m-%d", "%Y%m%d"):
            try:
                return datetime.strptime(value.strip(), fmt).date()
            except ValueError:
                pass
    raise ValueError(f"{name} is {value!r}; expected a date (YYYY-MM-DD, YYYYMMDD or datetime.date)")



def _service_day_items(items: Sequence[Any], kind: type, name: str) -> tuple:
    """``items`` as a tuple, each a ``kind`` (pipeline.config builds and validates them)."""
    out = tuple(items)
    bad = [x for x in out if not isinstance(x, kind)]
    if isinstance(items, (str, dict)) or bad:
        got = items if isinstance(items, (str, dict)) else bad[0]
        raise TypeError(f"{name} must be a sequence of pipeline.service_day.{kind.__name__} "
                        f"(the route's cfg.timetable.{name}); got {got!r}")
    return out


# ---------------------------------------------------------------------------------------------
# Runs and service dates


def _runs(feed: Feed) -> pd.DataFrame:
    """Every run of every trip on its service day, frequencies expanded; cached on the feed.

    Returns
    -------
    DataFrame (shared: do not modify)
        run_id (trip_id, or ``trip_id@HH:MM:SS`` for a frequency run), trip_id, route_id,
        direction_id, service_id, start_s (first departure [s] of the service day),
        template_start_s (first departure of the trip's own stop_times [s]; add
        ``start_s - template_start_s`` to them to get the run's times), exact_times
        (<NA> for a timetabled trip, 0 or 1 for a frequency run). Trips without stop_times are
        left out.
    """
    if "runs" in feed._cache:
        return feed._cache["runs"]
    st = feed.stop_times
    first = st.drop_duplicates("trip_id", keep="first")[["trip_id", "departure_s"]]
    first = first.rename(columns={"departure_s": "template_start_s"})
    trips = feed.trips.merge(first, on="trip_id", how="inner")
    fr = feed.frequencies
    is_freq = trips["trip_id"].isin(set(fr["trip_id"]))
    plain = trips[~is_freq].assign(run_id=lambda d: d["trip_id"],
                                   start_s=lambda d: d["template_start_s"], exact_times=pd.NA)
    parts = [plain]
    if len(fr):
        n = np.ceil((fr["end_s"].to_numpy() - fr["start_s"].to_numpy())
                    / fr["headway_s"].to_numpy()).astype(np.int64)
        idx = np.repeat(np.arange(len(fr)), n)
        k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        runs = pd.DataFrame({
            "trip_id": fr["trip_id"].to_numpy()[idx],
            "start_s": fr["start_s"].to_numpy()[idx] + k * fr["headway_s"].to_numpy()[idx],
            "exact_times": fr["exact_times"].to_numpy()[idx],
        }).merge(trips, on="trip_id", how="inner")
        runs["run_id"] = runs["trip_id"] + "@" + runs["start_s"].map(format_time)
        parts.append(runs)
    out = pd.concat(parts, ignore_index=True)
    out["exact_times"] = out["exact_times"].astype("Int64")
    out = out[["run_id", "trip_id", "route_id", "direction_id", "service_id", "start_s",
               "template_start_s", "exact_times"]]
    out = out.sort_values(["route_id", "direction_id", "start_s", "run_id"],
                          kind="stable").reset_index(drop=True)
    feed._cache["runs"] = out
    return out


def _activity(feed: Feed, services: Sequence[str], dates: pd.DatetimeIndex) -> np.ndarray:
    """Boolean matrix [service, date]: does the service run on the date (GTFS calendar rules)."""
    days = dates.values.astype("datetime64[D]").astype(np.int64)
    weekday = dates.weekday.to_numpy()
    pos = {s: i for i, s in enumerate(services)}
    active = np.zeros((len(services), len(dates)), dtype=bool)
    cal = feed.calendar[feed.calendar["service_id"].isin(pos)]
    if len(cal):
        rows = cal["service_id"].map(pos).to_numpy()
        flags = cal[list(WEEKDAYS)].to_numpy(dtype=bool)[:, weekday]
        start = cal["start_date"].values.astype("datetime64[D]").astype(np.int64)[:, None]
        end = cal["end_date"].values.astype("datetime64[D]").astype(np.int64)[:, None]
        active[rows] = flags & (days[None, :] >= start) & (days[None, :] <= end)
    cd = feed.calendar_dates[feed.calendar_dates["service_id"].isin(pos)]
    if len(cd) and len(dates):
        col = cd["date"].values.astype("datetime64[D]").astype(np.int64) - days[0]
        inside = (col >= 0) & (col < len(dates))
        rows = cd["service_id"].map(pos).to_numpy()[inside]
        col = col[inside]
        active[rows, col] = cd["exception_type"].to_numpy()[inside] == 1
    return active


def _date_range(start: date, end: date) -> pd.DatetimeIndex:
    if end < start:
        raise ValueError(f"end_date {end} is before start_date {start}")
    return pd.date_range(pd.Timestamp(start), pd.Timestamp(end), freq="D")


def _tally(feed: Feed, runs: pd.DataFrame, key: np.ndarray, n_keys: int,
           dates: pd.DatetimeIndex) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Trips per date and key: the one count behind every public function of this module.

    Parameters
    ----------
    runs : DataFrame
        Runs (rows of :func:`_runs`) to count.
    key : array of int
        Column of each run in the result, in [0, n_keys) (a time band, a route and direction).
    dates : DatetimeIndex
        Service dates.

    Returns
    -------
    services : list of str
        The runs' service_ids, sorted.
    active : bool array [service, date]
        Does the service run on the date (:func:`_activity`).
    trips : int array [date, key]
        Runs per date and key.
    """
    services = sorted(set(runs["service_id"]))
    active = _activity(feed, services, dates)
    c = np.zeros((len(services), n_keys), dtype=np.int64)
    if len(runs):
        svc = pd.Index(services).get_indexer(runs["service_id"])
        np.add.at(c, (svc, np.asarray(key, dtype=np.int64)), 1)
    return services, active, active.T.astype(np.int64) @ c


def trips_per_date(feed_or_path: Feed | str | Path, start_date: Any, end_date: Any) -> pd.DataFrame:
    """Trips per service date, route and direction (frequencies expanded).

    The same count as the passes of :func:`passes_by_horizon` (without growth or section), for
    every route and direction of the feed at once.

    Parameters
    ----------
    feed_or_path : Feed or path
    start_date, end_date : date or str
        First and last service date, both included (``YYYY-MM-DD``, ``YYYYMMDD`` or dates).

    Returns
    -------
    DataFrame
        date (datetime64, the service date: a trip starting at 24:30:00 counts on the date it
        started), route_id, direction_id (nullable Int64), trips (int). One row per date and
        (route_id, direction_id) pair of trips.txt, zeros included.
    """
    feed = as_feed(feed_or_path)
    dates = _date_range(_as_date(start_date, "start_date"), _as_date(end_date, "end_date"))
    runs = _runs(feed)
    pairs = (feed.trips[["route_id", "direction_id"]].drop_duplicates()
             .sort_values(["route_id", "direction_id"]).reset_index(drop=True))
    key = pairs.assign(g=np.arange(len(pairs)))
    r = runs.merge(key, on=["route_id", "direction_id"], how="left")
    _, _, trips = _tally(feed, r, r["g"].to_numpy(), len(pairs), dates)  # [date, pair]
    return pd.DataFrame({
        "date": np.repeat(dates.values, len(pairs)),
        "route_id": np.tile(pairs["route_id"].to_numpy(), len(dates)),
        "direction_id": pd.array(np.tile(pairs["direction_id"].to_numpy(), len(dates)),
                                 dtype="Int64"),
        "trips": trips.reshape(-1),
    })


# ---------------------------------------------------------------------------------------------
# Selection of a route, direction and section


def _section_trips(feed: Feed, route_id: str, direction_id: int | None,
                   section: tuple[str, str] | None = None) -> set[str]:
    """trip_ids of a route and direction that serve a section.

    ``direction_id`` 0 or 1, or None for both directions. ``section``: stop_ids of the two stops
    bounding the section, in either order; a trip serves the section when its stop_times visit
    both stops. None: every trip of the route and direction (right for routes whose trips all
    run end to end). Frequency templates are included once (their runs all serve the section).
    """
    _check_route(feed, route_id, direction_id)
    trips = feed.trips[feed.trips["route_id"] == route_id]
    if direction_id is not None:
        trips = trips[trips["direction_id"] == direction_id]
    ids = set(trips["trip_id"])
    if section is not None:
        a, b = _check_section(feed, section)
        st = feed.stop_times[feed.stop_times["trip_id"].isin(ids)]
        at_a = set(st.loc[st["stop_id"] == a, "trip_id"])
        at_b = set(st.loc[st["stop_id"] == b, "trip_id"])
        ids &= at_a & at_b
    return ids


def _check_route(feed: Feed, route_id: str, direction_id: int | None) -> None:
    routes = list(feed.routes["route_id"])
    if route_id not in routes:
        shown = ", ".join(routes[:20]) + (" ..." if len(routes) > 20 else "")
        raise FeedError(f"routes.txt: route_id '{route_id}' is not in the feed (routes: {shown})",
                        feed=feed.source)
    if direction_id is not None:
        if direction_id not in (0, 1):
            raise ValueError(f"direction_id is {direction_id!r}; expected 0, 1 or None")
        dirs = feed.trips.loc[feed.trips["route_id"] == route_id, "direction_id"]
        if not (dirs == direction_id).any():
            have = sorted({str(d) for d in dirs.astype(object).where(dirs.notna(), "empty")})
            raise FeedError(f"trips.txt: route '{route_id}' has no trips with direction_id "
                            f"{direction_id} (direction_id values: {', '.join(have)})",
                            feed=feed.source)


def _check_section(feed: Feed, section: tuple[str, str]) -> tuple[str, str]:
    if isinstance(section, str) or len(section) != 2:
        raise ValueError(f"section is {section!r}; expected two stop_ids (stop_a, stop_b)")
    known = set(feed.stops["stop_id"])
    for s in section:
        if s not in known:
            raise FeedError(f"stops.txt: stop_id '{s}' (a section bound) is not in the feed",
                            feed=feed.source)
    return section[0], section[1]


def _selected_runs(feed: Feed, route_id: str, direction_id: int | None,
                   section: tuple[str, str] | None) -> pd.DataFrame:
    ids = _section_trips(feed, route_id, direction_id, section)
    runs = _runs(feed)
    return runs[runs["trip_id"].isin(ids)].reset_index(drop=True)


# ---------------------------------------------------------------------------------------------
# Day types and time bands


def _band_index(start_s: np.ndarray, bands: Sequence[TimeBand]) -> np.ndarray:
    idx = np.full(len(start_s), len(bands), dtype=np.int64)
    for i, b in enumerate(bands):
        idx[(start_s >= b.start_s) & (start_s < b.end_s)] = i
    return idx


def _day_type_index(dates: pd.DatetimeIndex, day_types: Sequence[DayType]) -> np.ndarray:
    lut = np.full(7, len(day_types), dtype=np.int64)
    for i, dt in enumerate(day_types):
        lut[list(dt.indices)] = i
    return lut[dates.weekday.to_numpy()]


def _horizon_dates(start: date, n_days: int) -> pd.DatetimeIndex:
    return pd.date_range(pd.Timestamp(start), periods=n_days, freq="D")


@dataclass
class _Counts:
    """Trips per date and band of one route/direction/section over a window."""

    dates: pd.DatetimeIndex
    runs: pd.DataFrame          # selected runs with "band" and "svc" columns
    services: list[str]
    active: np.ndarray          # [service, date]
    per_band: np.ndarray        # [date, band (+ unassigned)]
    day_type: np.ndarray        # [date] index into day types (len = unassigned)


def _counts(feed: Feed, route_id: str, direction_id: int | None, start: date, n_days: int,
            section: tuple[str, str] | None, bands: Sequence[TimeBand],
            day_types: Sequence[DayType]) -> _Counts:
    runs = _selected_runs(feed, route_id, direction_id, section).copy()
    dates = _horizon_dates(start, n_days)
    runs["band"] = _band_index(runs["start_s"].to_numpy(), bands)
    services, active, per_band = _tally(feed, runs, runs["band"].to_numpy(), len(bands) + 1,
                                        dates)
    runs["svc"] = pd.Index(services).get_indexer(runs["service_id"]) if len(runs) else []
    return _Counts(dates, runs, services, active, per_band, _day_type_index(dates, day_types))


def _warn_coverage(cn: _Counts, route_id: str, direction_id: int | None, feed: Feed) -> None:
    total = cn.per_band.sum(axis=1)
    if not len(total):
        return
    where = f"route '{route_id}'" + ("" if direction_id is None else f" direction {direction_id}")
    if not total.any():
        warnings.warn(f"{where} has no trips between {cn.dates[0].date()} and "
                      f"{cn.dates[-1].date()} [feed: {feed.source}]", FeedWarning, stacklevel=3)
        return
    # a line without service on some weekdays (no Sunday service) leaves up to six dates
    # without trips at either end of a horizon: only a gap of a week or more is reported
    first = int(np.flatnonzero(total)[0])
    if first >= 7:
        warnings.warn(f"{where} has no trips before {cn.dates[first].date()}, inside the horizon "
                      f"that starts {cn.dates[0].date()}: the feed's service starts late "
                      f"[feed: {feed.source}]", FeedWarning, stacklevel=3)
    last = int(np.flatnonzero(total)[-1])
    if last < len(total) - 7:
        warnings.warn(f"{where} has no trips after {cn.dates[last].date()}, inside the horizon "
                      f"that ends {cn.dates[-1].date()}: the feed's service ends early "
                      f"[feed: {feed.source}]", FeedWarning, stacklevel=3)


def _patterns(day_types: Sequence[DayType], bands: Sequence[TimeBand]) -> list[tuple[int, int]]:
    return [(d, b) for d in range(len(day_types)) for b in range(len(bands))]


def _pattern_mask(cn: _Counts, d: int, b: int, nd: int, nb: int) -> tuple[np.ndarray, np.ndarray]:
    """(date mask, per-date trips) of pattern (d, b); d == nd or b == nb is 'unassigned'."""
    if d == nd and b == nb:  # everything outside the configured patterns
        inside = cn.day_type < nd
        per_date = cn.per_band[:, nb] + np.where(inside, 0, cn.per_band[:, :nb].sum(axis=1))
        return per_date > 0, per_date
    days = cn.day_type == d
    per_date = np.where(days, cn.per_band[:, b], 0)
    return days, per_date


def _window(feed, route_id: str, direction_id: int | None, start_date: Any,
            day_types: Sequence[DayType], time_bands: Sequence[TimeBand], years: int,
            section: tuple[str, str] | None):
    """The checked arguments of a pattern function and the counts over its window."""
    feed = as_feed(feed)
    dts = _service_day_items(day_types, DayType, "day_types")
    bands = _service_day_items(time_bands, TimeBand, "time_bands")
    years = _positive_int(years, "years")
    cn = _counts(feed, route_id, direction_id, _as_date(start_date), years * DAYS_PER_YEAR,
                 section, bands, dts)
    return feed, dts, bands, years, cn


# ---------------------------------------------------------------------------------------------
# Public pattern and pass functions


def service_patterns(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                     start_date: Any, day_types: Sequence[DayType],
                     time_bands: Sequence[TimeBand], years: int = 1, *,
                     section: tuple[str, str] | None = None) -> pd.DataFrame:
    """Service patterns (day type x time band) of a route and direction.

    Parameters
    ----------
    feed : Feed or path
    route_id : str
    direction_id : int or None
        0 or 1; None for both directions.
    start_date : date or str
        First service date of the window.
    day_types : sequence of pipeline.service_day.DayType
        The route's day types (``cfg.timetable.day_types``); a date belongs to the day type of
        its weekday.
    time_bands : sequence of pipeline.service_day.TimeBand
        The route's time bands (``cfg.timetable.time_bands``), [start_s, end_s), not
        overlapping.
    years : int
        Window of ``years * 365`` service dates.
    section : (str, str), optional
        Bounding stop_ids; a trip serves the section when it visits both (:func:`_section_trips`).

    Returns
    -------
    DataFrame
        One row per pattern ``"<day_type>.<band>"``: pattern, day_type, band, band_start_s,
        band_end_s [s], service_days (dates of the day type in the window with at least one trip
        in the band), trips_per_day (mean over those dates), trips_per_year (trips in the window
        / years), headway_s (mean gap between consecutive first departures in the band, averaged
        over its service days [s]; NaN with fewer than two trips). A row ``"unassigned"`` is
        added when trips fall outside every pattern (first departure outside all bands, or a
        weekday in no day type), so trips_per_year sums to all trips per year.
    """
    feed, dts, bands, years, cn = _window(feed, route_id, direction_id, start_date, day_types,
                                          time_bands, years, section)
    nd, nb = len(dts), len(bands)
    rows = []
    for d, b in _patterns(dts, bands) + [(nd, nb)]:
        days, per_date = _pattern_mask(cn, d, b, nd, nb)
        served = days & (per_date > 0)
        if d == nd and not per_date.any():
            continue
        total = int(per_date.sum())
        n_served = int(served.sum())
        head = _mean_headway(cn, d, b, nd, nb, served)
        band = bands[b] if b < nb else None
        rows.append({
            "pattern": _pattern_name(dts, bands, d, b),
            "day_type": dts[d].name if d < nd else UNASSIGNED,
            "band": band.name if band else UNASSIGNED,
            "band_start_s": float(band.start_s) if band else np.nan,
            "band_end_s": float(band.end_s) if band else np.nan,
            "service_days": n_served,
            "trips_per_day": total / n_served if n_served else 0.0,
            "trips_per_year": total / years,
            "headway_s": head,
        })
    return pd.DataFrame(rows, columns=["pattern", "day_type", "band", "band_start_s",
                                       "band_end_s", "service_days", "trips_per_day",
                                       "trips_per_year", "headway_s"])


def _pattern_name(dts: Sequence[DayType], bands: Sequence[TimeBand], d: int, b: int) -> str:
    if d == len(dts) and b == len(bands):
        return UNASSIGNED
    return f"{dts[d].name}.{bands[b].name}"


def _runs_on(cn: _Counts, day: int, d: int, b: int, nd: int, nb: int) -> pd.DataFrame:
    """Runs of pattern (d, b) on one date index."""
    r = cn.runs
    on = cn.active[r["svc"].to_numpy(), day] if len(r) else np.zeros(0, bool)
    if d == nd and b == nb:
        keep = on & ((r["band"].to_numpy() == nb) | (cn.day_type[day] == nd))
    else:
        keep = on & (r["band"].to_numpy() == b)
    return r[keep]


def _signature_groups(cn: _Counts, served: np.ndarray) -> list[tuple[bytes, np.ndarray]]:
    """Dates grouped by the set of active services (same timetable), most dates first."""
    days = np.flatnonzero(served)
    groups: dict[bytes, list[int]] = {}
    for day in days:
        groups.setdefault(cn.active[:, day].tobytes(), []).append(day)
    return sorted(((k, np.array(v)) for k, v in groups.items()), key=lambda kv: (-len(kv[1]),
                                                                                  kv[1][0]))


def _mean_headway(cn: _Counts, d: int, b: int, nd: int, nb: int, served: np.ndarray) -> float:
    heads, weights = [], []
    for _, days in _signature_groups(cn, served):
        dep = np.sort(_runs_on(cn, int(days[0]), d, b, nd, nb)["start_s"].to_numpy())
        if len(dep) >= 2:
            heads.append((dep[-1] - dep[0]) / (len(dep) - 1))
            weights.append(len(days))
    return float(np.average(heads, weights=weights)) if heads else float("nan")


def unassigned(feed: Feed | str | Path, route_id: str, direction_id: int | None,
               start_date: Any, day_types: Sequence[DayType], time_bands: Sequence[TimeBand],
               years: int = 1) -> tuple[pd.DataFrame, pd.DatetimeIndex]:
    """Trips that fall in no service pattern over the window (``validate`` reports them).

    Returns
    -------
    runs : DataFrame
        run_id, trip_id, service_id, start_s of every run whose first departure lies outside
        every time band and whose service runs on a date of the window, by start time.
    dates : DatetimeIndex
        Dates of the window with trips whose weekday is in no day type.
    """
    feed, dts, bands, years, cn = _window(feed, route_id, direction_id, start_date, day_types,
                                          time_bands, years, None)
    runs = cn.runs
    if len(runs):
        running = cn.active.any(axis=1)[runs["svc"].to_numpy()] if cn.active.size else \
            np.zeros(len(runs), bool)
        runs = runs[(runs["band"].to_numpy() == len(bands)) & running]
    runs = runs.sort_values(["start_s", "run_id"])[["run_id", "trip_id", "service_id", "start_s"]]
    total = cn.per_band.sum(axis=1) if cn.per_band.size else np.zeros(len(cn.dates))
    dates = cn.dates[(cn.day_type == len(dts)) & (total > 0)]
    return runs.reset_index(drop=True), dates


def pattern_dwells(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                   start_date: Any, day_types: Sequence[DayType],
                   time_bands: Sequence[TimeBand], years: int = 1, *,
                   section: tuple[str, str] | None = None) -> pd.DataFrame:
    """Dwell times at stops per service pattern, from stop_times.

    The runs of a pattern are the runs in its band whose service runs on at least one date of
    its day type in the window; each run counts once.

    Returns
    -------
    DataFrame
        pattern, stop_sequence, stop_id, dwell_s (median of departure - arrival over the runs
        [s]; 0 where arrival = departure, NaN at untimed stops), arrival_offset_s and
        departure_offset_s (median times after the run's first departure [s]), trips (runs).
    """
    feed, dts, bands, years, cn = _window(feed, route_id, direction_id, start_date, day_types,
                                          time_bands, years, section)
    nd, nb = len(dts), len(bands)
    st = feed.stop_times
    parts = []
    for d, b in _patterns(dts, bands) + [(nd, nb)]:
        days, per_date = _pattern_mask(cn, d, b, nd, nb)
        groups = _signature_groups(cn, days & (per_date > 0))
        if not groups:
            continue
        runs = pd.concat([_runs_on(cn, int(g[0]), d, b, nd, nb) for _, g in groups])
        runs = runs.drop_duplicates("run_id")
        m = runs[["run_id", "trip_id", "template_start_s"]].merge(st, on="trip_id")
        m["dwell_s"] = m["departure_s"] - m["arrival_s"]
        m["arrival_offset_s"] = m["arrival_s"] - m["template_start_s"]
        m["departure_offset_s"] = m["departure_s"] - m["template_start_s"]
        g = m.groupby(["stop_sequence", "stop_id"], sort=True)
        out = g[["dwell_s", "arrival_offset_s", "departure_offset_s"]].median()
        out["trips"] = g["run_id"].nunique()
        out = out.reset_index()
        out.insert(0, "pattern", _pattern_name(dts, bands, d, b))
        parts.append(out)
    cols = ["pattern", "stop_sequence", "stop_id", "dwell_s", "arrival_offset_s",
            "departure_offset_s", "trips"]
    if not parts:
        return pd.DataFrame(columns=cols)
    return pd.concat(parts, ignore_index=True)[cols]


def _positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} is {value!r}; expected a positive whole number of years")
    return int(value)


def _growth_factors(n_days: int, annual_growth: float) -> np.ndarray:
    g = float(annual_growth)
    if not math.isfinite(g) or g <= -1.0:
        raise ValueError(f"annual_growth is {annual_growth!r}; expected a number > -1 "
                         "(0.02 for 2 % a year)")
    k = np.arange(n_days) // DAYS_PER_YEAR
    return (1.0 + g) ** k


def passes_by_horizon(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                      start_date: Any, horizons_years: Sequence[int] = (1, 5, 10),
                      annual_growth: float = 0.0, *, section: tuple[str, str] | None = None,
                      day_types: Sequence[DayType] | None = None,
                      time_bands: Sequence[TimeBand] | None = None,
                      ) -> pd.DataFrame:
    """Passes of a route and direction over a section for horizons of N years (paper Table 8).

    A horizon of N years is N x 365 consecutive service dates from start_date; with growth g the
    trips on a date of year k (k = floor(day_index / 365)) count (1 + g)^k times.

    Parameters
    ----------
    feed : Feed or path
    route_id : str
    direction_id : int or None
    start_date : date or str
    horizons_years : sequence of int
        Horizons [years], e.g. (1, 5, 10).
    annual_growth : float
        Annual growth rate of the service [1/year], e.g. 0.02.
    section : (str, str), optional
        Bounding stop_ids; a trip serves the section when it visits both (:func:`_section_trips`).
    day_types, time_bands : optional
        Give both to split the passes per pattern (as in :func:`service_patterns`).

    Returns
    -------
    DataFrame
        horizon_years, days, pattern, day_type, band, passes (float). Without day_types and
        time_bands: one row per horizon with pattern = day_type = band = "all". With them: one
        row per horizon and pattern (plus "unassigned" when trips fall outside all patterns);
        ``groupby("horizon_years").passes.sum()`` gives the totals.

    Warns
    -----
    FeedWarning
        When the route has no trips at the end of the longest horizon (the feed's service ends
        inside it): those dates count 0 passes.
    """
    feed = as_feed(feed)
    horizons = [_positive_int(h, "horizons_years entry") for h in horizons_years]
    if not horizons:
        raise ValueError("horizons_years is empty; expected e.g. (1, 5, 10)")
    split = day_types is not None or time_bands is not None
    if split and (day_types is None or time_bands is None):
        raise ValueError("give both day_types and time_bands to split passes per pattern, "
                         "or neither")
    dts = _service_day_items(day_types or (), DayType, "day_types")
    bands = _service_day_items(time_bands or (), TimeBand, "time_bands")
    n_days = max(horizons) * DAYS_PER_YEAR
    cn = _counts(feed, route_id, direction_id, _as_date(start_date), n_days, section, bands, dts)
    _warn_coverage(cn, route_id, direction_id, feed)
    f = _growth_factors(n_days, annual_growth)
    nd, nb = len(dts), len(bands)
    series: list[tuple[str, str, str, np.ndarray]] = []
    if not split:
        series.append(("all", "all", "all", cn.per_band.sum(axis=1)))
    else:
        for d, b in _patterns(dts, bands) + [(nd, nb)]:
            _, per_date = _pattern_mask(cn, d, b, nd, nb)
            if d == nd and not per_date.any():
                continue
            series.append((_pattern_name(dts, bands, d, b),
                           dts[d].name if d < nd else UNASSIGNED,
                           bands[b].name if b < nb else UNASSIGNED, per_date))
    rows = []
    for h in horizons:
        n = h * DAYS_PER_YEAR
        for pattern, day_type, band, per_date in series:
            rows.append({"horizon_years": h, "days": n, "pattern": pattern, "day_type": day_type,
                         "band": band, "passes": float(np.dot(per_date[:n], f[:n]))})
    return pd.DataFrame(rows, columns=["horizon_years", "days", "pattern", "day_type", "band",
                                       "passes"])
