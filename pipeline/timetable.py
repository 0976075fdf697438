"""Timetable stage: how often the train passes each road section (N of the paper's eq 8).

The stage reads a GTFS feed (a folder or a zip), expands it into the runs of every trip on
every service date, groups them into service patterns (day type x time band) for the SUMO
stage, and counts passes over assessment horizons of N years for the damage stage.

Why not a GTFS library
----------------------
gtfs-kit (maintained, pandas based) pulls geopandas and shapely, counts a frequency-based trip
template once (7 trips on a weekday of transitfeed's ``good_feed`` instead of 140), and its
reader raises pandas errors rather than naming the file, row and field of a broken value.
partridge is unmaintained, transitfeed is Python 2 era, and the MobilityData validator is Java.
So this module carries a small reader of its own: the ``csv`` module (exact row numbers, no
type guessing, every value kept as text) and pandas for the vectorised checks and counts. It
reads only the eight files the counts need (agency, stops, routes, trips, stop_times,
calendar, calendar_dates, frequencies); other GTFS files are only checked for being GTFS file
names.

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

Broken feeds
------------
``read_feed`` raises :class:`FeedError` (a ``ValueError``) naming the file, row and field for
what the specification forbids: a missing required file or
column, an empty required file, a value of the wrong format (time, date, integer, enum), a
duplicate id, a reference to an undefined id, stop times that are missing at the ends of a trip
or run backwards, a file that is not UTF-8 (UTF-16, invalid bytes, NUL characters), a zip that
is not a zip. Row numbers count the header as row 1, so row N is line N of the file in an
editor (for files without line breaks inside quoted fields). It warns with
:class:`FeedWarning` (also kept in ``Feed.warnings``) for what the specification tolerates:
unknown files or columns, a UTF-8 byte-order mark, mixed line endings, rows with missing or
extra empty cells, values with surrounding whitespace, blank rows, trips without stop_times.

API
---
``read_feed(path) -> Feed``; ``trips_per_date(feed_or_path, start_date, end_date)`` (dates
inclusive); ``trip_runs(feed)``; ``trips_covering_section(feed, route_id, direction_id,
section)``; ``load_timetable_config(route_toml_or_dict)``; ``service_patterns``,
``pattern_dwells``, ``pattern_departures`` (day type x time band); ``daily_passes`` and
``passes_by_horizon`` (paper Table 8); ``build_timetable(config)`` runs them all for one route
and returns a :class:`TimetableResult`. Every function taking ``feed`` also takes a path.

Zip archives are read member by member in memory with :mod:`zipfile`; nothing is extracted to
disk. Members with absolute paths, ``..`` parts or drive letters are ignored with a warning;
members in subfolders are ignored (GTFS files must sit at the root of the archive).
"""

from __future__ import annotations

import csv
import io
import math
import re
import tomllib
import warnings
import zipfile
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import date, datetime
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "DAYS_PER_YEAR",
    "UNASSIGNED",
    "WEEKDAYS",
    "DayType",
    "Feed",
    "FeedError",
    "FeedWarning",
    "TimeBand",
    "TimetableConfig",
    "TimetableResult",
    "build_timetable",
    "daily_passes",
    "format_time",
    "load_timetable_config",
    "parse_time",
    "passes_by_horizon",
    "pattern_departures",
    "pattern_dwells",
    "read_feed",
    "service_patterns",
    "trip_runs",
    "trips_covering_section",
    "trips_per_date",
]

DAYS_PER_YEAR = 365
"""Service dates per horizon year (paper Table 8)."""

WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")
UNASSIGNED = "unassigned"
"""Day type and band name of trips outside every configured day type or time band."""

_MAX_MEMBER_BYTES = 2**31  # refuse zip members that inflate beyond 2 GiB
_MAX_LISTED_PROBLEMS = 10

# ---------------------------------------------------------------------------------------------
# Errors and warnings


class FeedError(ValueError):
    """A GTFS feed that cannot be used; the message names file, row and field.

    Attributes
    ----------
    problems : tuple of str
        Every problem found in the phase that failed (the message lists the first ten).
    feed : str
        The feed path as given.
    warnings : tuple of str
        Warnings collected before the error (not emitted).
    """

    def __init__(self, message: str, problems: Sequence[str] = (), feed: str = "",
                 warnings: Sequence[str] = ()):
        super().__init__(message)
        self.problems = tuple(problems) or (message,)
        self.feed = feed
        self.warnings = tuple(warnings)


class FeedWarning(UserWarning):
    """Something the GTFS specification tolerates but that is worth knowing."""


class _Report:
    """Collects the problems of one feed; errors of a phase are raised together."""

    def __init__(self, source: str):
        self.source = source
        self.errors: list[str] = []
        self.warnings: list[str] = []

    def error(self, message: str) -> None:
        self.errors.append(message)

    def warn(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)

    def check(self) -> None:
        if not self.errors:
            return
        errs = self.errors
        lines = [errs[0]]
        lines += [f"  also: {e}" for e in errs[1:_MAX_LISTED_PROBLEMS]]
        if len(errs) > _MAX_LISTED_PROBLEMS:
            lines.append(f"  ... and {len(errs) - _MAX_LISTED_PROBLEMS} more problems")
        lines.append(f"  (feed: {self.source})")
        raise FeedError("\n".join(lines), errs, self.source, self.warnings)


def _shown(value: str) -> str:
    return f"'{value}'" if value != "" else "empty"


def _n(count: int, noun: str) -> str:
    """'1 row', '3 rows'."""
    return f"{count} {noun}" + ("" if count == 1 else "s")


# ---------------------------------------------------------------------------------------------
# GTFS vocabulary

_REQUIRED_FILES = ("agency.txt", "stops.txt", "routes.txt", "trips.txt", "stop_times.txt")
_OPTIONAL_FILES = ("calendar.txt", "calendar_dates.txt", "frequencies.txt")
_KNOWN_FILES = frozenset(
    _REQUIRED_FILES
    + _OPTIONAL_FILES
    + (
        "fare_attributes.txt", "fare_rules.txt", "timeframes.txt", "rider_categories.txt",
        "fare_media.txt", "fare_products.txt", "fare_leg_rules.txt", "fare_leg_join_rules.txt",
        "fare_transfer_rules.txt", "areas.txt", "stop_areas.txt", "networks.txt",
        "route_networks.txt", "shapes.txt", "transfers.txt", "pathways.txt", "levels.txt",
        "location_groups.txt", "location_group_stops.txt", "locations.geojson",
        "booking_rules.txt", "translations.txt", "feed_info.txt", "attributions.txt",
    )
)
_KNOWN_COLUMNS: dict[str, tuple[str, ...]] = {
    "agency.txt": ("agency_id", "agency_name", "agency_url", "agency_timezone", "agency_lang",
                   "agency_phone", "agency_fare_url", "agency_email", "cemv_support"),
    "stops.txt": ("stop_id", "stop_code", "stop_name", "tts_stop_name", "stop_desc", "stop_lat",
                  "stop_lon", "zone_id", "stop_url", "location_type", "parent_station",
                  "stop_timezone", "wheelchair_boarding", "level_id", "platform_code",
                  "stop_access"),
    "routes.txt": ("route_id", "agency_id", "route_short_name", "route_long_name", "route_desc",
                   "route_type", "route_url", "route_color", "route_text_color",
                   "route_sort_order", "continuous_pickup", "continuous_drop_off", "network_id",
                   "cemv_support"),
    "trips.txt": ("route_id", "service_id", "trip_id", "trip_headsign", "trip_short_name",
                  "direction_id", "block_id", "shape_id", "wheelchair_accessible",
                  "bikes_allowed", "cars_allowed"),
    "stop_times.txt": ("trip_id", "arrival_time", "departure_time", "stop_id",
                       "location_group_id", "location_id", "stop_sequence", "stop_headsign",
                       "start_pickup_drop_off_window", "end_pickup_drop_off_window",
                       "pickup_type", "drop_off_type", "continuous_pickup",
                       "continuous_drop_off", "shape_dist_traveled", "timepoint",
                       "pickup_booking_rule_id", "drop_off_booking_rule_id"),
    "calendar.txt": ("service_id",) + WEEKDAYS + ("start_date", "end_date"),
    "calendar_dates.txt": ("service_id", "date", "exception_type"),
    "frequencies.txt": ("trip_id", "start_time", "end_time", "headway_secs", "exact_times"),
}
_REQUIRED_COLUMNS: dict[str, tuple[str, ...]] = {
    "agency.txt": ("agency_name", "agency_url", "agency_timezone"),
    "stops.txt": ("stop_id",),
    "routes.txt": ("route_id", "route_type"),
    "trips.txt": ("route_id", "service_id", "trip_id"),
    "stop_times.txt": ("trip_id", "stop_id", "stop_sequence", "arrival_time", "departure_time"),
    "calendar.txt": _KNOWN_COLUMNS["calendar.txt"],
    "calendar_dates.txt": _KNOWN_COLUMNS["calendar_dates.txt"],
    "frequencies.txt": ("trip_id", "start_time", "end_time", "headway_secs"),
}
_ROUTE_TYPES = frozenset(range(8)) | {11, 12} | frozenset(range(100, 1800))
_TIME_RE = r"^(\d{1,3}):([0-5]\d):([0-5]\d)$"
_INT_RE = r"^\d+$"

# ---------------------------------------------------------------------------------------------
# Times


def parse_time(value: str) -> int:
    """Seconds after "noon minus 12 h" of the service day for a GTFS time.

    Parameters
    ----------
    value : str
        ``HH:MM:SS`` or ``H:MM:SS``; hours may exceed 23 (``25:10:00``).

    Returns
    -------
    int
        Time of day [s], 0 at the start of the service day.
    """
    m = re.match(_TIME_RE, str(value).strip())
    if m is None:
        raise ValueError(f"time is {_shown(str(value))}; expected HH:MM:SS")
    h, mi, s = (int(g) for g in m.groups())
    return h * 3600 + mi * 60 + s


def format_time(seconds: float) -> str:
    """``HH:MM:SS`` for a time of day [s] (hours may exceed 23)."""
    s = int(round(float(seconds)))
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _times(s: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """(seconds with NaN for empty, bad-format mask) for a text Series of GTFS times."""
    ext = s.str.extract(_TIME_RE)
    ok = ext[0].notna().to_numpy()
    secs = np.full(len(s), np.nan)
    if ok.any():
        parts = ext[ok].astype(np.int64).to_numpy()
        secs[ok] = parts[:, 0] * 3600 + parts[:, 1] * 60 + parts[:, 2]
    bad = (s != "").to_numpy() & ~ok
    return secs, bad


def _dates(s: pd.Series) -> tuple[pd.Series, np.ndarray]:
    """(datetime64 Series, bad mask) for a text Series of GTFS dates YYYYMMDD."""
    parsed = pd.to_datetime(s.where(s.str.fullmatch(r"\d{8}"), None), format="%Y%m%d",
                            errors="coerce")
    return parsed, parsed.isna().to_numpy()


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


# ---------------------------------------------------------------------------------------------
# Reading: sources, decoding, CSV


def _unsafe_member(name: str) -> bool:
    if name.startswith(("/", "\\")) or "\\" in name or re.match(r"^[A-Za-z]:", name):
        return True
    return any(part == ".." for part in PurePosixPath(name).parts)


def _read_members(path: Path, report: _Report) -> tuple[list[str], dict[str, bytes], list[str]]:
    """Names of the files at the root of a folder or zip, the bytes of those this module reads,
    and the names of files in subfolders."""
    names: list[str] = []
    members: dict[str, bytes] = {}
    nested: list[str] = []
    wanted = set(_REQUIRED_FILES + _OPTIONAL_FILES)
    if path.is_dir():
        for f in sorted(path.iterdir()):
            if f.is_file():
                names.append(f.name)
                if f.name in wanted:
                    members[f.name] = f.read_bytes()
            elif f.is_dir():
                nested.extend(f"{f.name}/{g.name}" for g in sorted(f.iterdir()) if g.is_file())
        return names, members, nested
    if not path.exists():
        report.error(f"{path}: no such file or folder")
        return names, members, nested
    if not zipfile.is_zipfile(path):
        report.error(f"{path.name}: not a zip archive (and not a folder); a GTFS feed is a zip "
                     "of .txt files or a folder of them")
        return names, members, nested
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                name = info.filename
                if info.is_dir():
                    continue
                if _unsafe_member(name):
                    report.warn(f"zip member '{name}' has an unsafe path (absolute or with '..'); "
                                "ignored, nothing extracted")
                    continue
                if "/" in name:
                    nested.append(name)
                    continue
                if name in names:
                    report.error(f"zip member '{name}' appears more than once in {path.name}")
                    continue
                names.append(name)
                if name not in wanted:
                    continue
                if info.file_size > _MAX_MEMBER_BYTES:
                    report.error(f"zip member '{name}' inflates to {info.file_size} bytes; "
                                 f"larger than the {_MAX_MEMBER_BYTES} bytes accepted")
                    continue
                with zf.open(info) as fh:
                    data = fh.read(_MAX_MEMBER_BYTES + 1)
                if len(data) > _MAX_MEMBER_BYTES:
                    report.error(f"zip member '{name}' inflates beyond {_MAX_MEMBER_BYTES} bytes")
                    continue
                members[name] = data
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, RuntimeError,
            NotImplementedError) as exc:
        report.error(f"{path.name}: cannot read the zip archive ({exc})")
    return names, members, nested


def _locate(data: bytes, offset: int) -> tuple[int, str | None]:
    """Row (header = 1) and column name of a byte offset in a CSV file."""
    line = data.count(b"\n", 0, offset) + 1
    text = data.decode("utf-8", errors="replace").replace("\x00", "\ufffd")
    header: list[str] | None = None
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        for row_no, rec in enumerate(reader, start=1):
            if header is None:
                header = [h.strip() for h in rec]
            if reader.line_num >= line:
                for i, v in enumerate(rec):
                    if "\ufffd" in v and row_no > 1 and i < len(header):
                        return row_no, header[i]
                return row_no, None
    except csv.Error:
        pass
    return line, None


def _decode(name: str, data: bytes, report: _Report) -> str | None:
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        report.error(f"{name}: encoded as UTF-16 (byte-order mark {data[:2].hex(' ').upper()}); "
                     "GTFS files must be UTF-8")
        return None
    if data.startswith(b"\xef\xbb\xbf"):
        report.warn(f"{name}: starts with a UTF-8 byte-order mark (BOM); ignored")
        data = data[3:]
    nul = data.find(b"\x00")
    if nul >= 0:
        row, col = _locate(data, nul)
        where = f"field '{col}'" if col else ("the header" if row == 1 else "a field")
        report.error(f"{name} row {row}: {where} contains a NUL character (byte 0x00); "
                     "GTFS files are UTF-8 text without NUL")
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        row, col = _locate(data, exc.start)
        where = f"field '{col}'" if col else ("the header" if row == 1 else "a field")
        report.error(f"{name} row {row}: {where} has byte 0x{data[exc.start]:02X}, which is not "
                     "valid UTF-8; GTFS files must be UTF-8")
        return None


@dataclass
class _Table:
    name: str
    df: pd.DataFrame  # known columns as text, plus "_row" (row number, header = 1)
    header: tuple[str, ...]
    empty_file: bool = False

    def col(self, column: str) -> pd.Series:
        if column in self.df.columns:
            return self.df[column]
        return pd.Series([""] * len(self.df), index=self.df.index, dtype=object)

    def has(self, column: str) -> bool:
        return column in self.df.columns


def _parse_csv(name: str, text: str, report: _Report) -> _Table | None:
    crlf = text.count("\r\n")
    lf = text.count("\n") - crlf
    cr = text.count("\r") - crlf
    if sum(n > 0 for n in (crlf, lf, cr)) > 1:
        report.warn(f"{name}: mixes line endings (CRLF {crlf}, LF {lf}, CR {cr}); read anyway")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        records = list(reader)
    except csv.Error as exc:
        report.error(f"{name} row {reader.line_num}: not valid CSV ({exc})")
        return None
    known = _KNOWN_COLUMNS[name]
    if not records or not any(c.strip() for c in records[0]):
        if len(records) > 1:
            report.error(f"{name} row 1: header row is empty")
            return None
        return _Table(name, pd.DataFrame({"_row": pd.Series([], dtype=np.int64)}), (), True)
    raw_header = records[0]
    header = [h.strip() for h in raw_header]
    changed = [r for r, h in zip(raw_header, header) if r != h]
    if changed:
        report.warn(f"{name}: column names with surrounding whitespace read without it: "
                    + ", ".join(repr(c) for c in changed))
    seen: set[str] = set()
    for h in header:
        if h and h in seen:
            report.error(f"{name} row 1: column '{h}' appears more than once in the header")
        seen.add(h)
    unknown = [h for h in header if h and h not in known]
    if unknown:
        hints = []
        for u in unknown:
            case = [k for k in known if k.lower() == u.lower()]
            close = [k for k in known if k.replace("_", "") == u.replace("_", "").lower()]
            if case:
                hints.append(f"'{u}' (did you mean '{case[0]}'? names are case-sensitive)")
            elif close:
                hints.append(f"'{u}' (did you mean '{close[0]}'?)")
            else:
                hints.append(f"'{u}'")
        report.warn(f"{name}: unknown columns ignored: " + ", ".join(hints))
    if "" in header:
        report.warn(f"{name}: {_n(header.count(''), 'column')} without a name in the header; "
                    "ignored")
    n = len(header)
    rows: list[list[str]] = []
    row_numbers: list[int] = []
    short: list[int] = []
    long_empty: list[int] = []
    blank: list[int] = []
    for row_no, rec in enumerate(records[1:], start=2):
        if not any(c.strip() for c in rec):
            blank.append(row_no)
            continue
        if len(rec) < n:
            short.append(row_no)
            rec = rec + [""] * (n - len(rec))
        elif len(rec) > n:
            extra = [c for c in rec[n:] if c.strip()]
            if extra:
                report.error(f"{name} row {row_no}: {len(rec)} cells but the header has {n} "
                             f"columns (extra cell '{extra[0]}')")
                continue
            long_empty.append(row_no)
            rec = rec[:n]
        rows.append(rec)
        row_numbers.append(row_no)
    if blank:
        report.warn(f"{name}: {_n(len(blank), 'blank row')} ignored (first: row {blank[0]})")
    if short:
        report.warn(f"{name}: {_n(len(short), 'row')} with fewer cells than the header's {n} "
                    f"columns (first: row {short[0]}); the missing cells are read as empty")
    if long_empty:
        report.warn(f"{name}: {_n(len(long_empty), 'row')} with empty cells beyond the header's "
                    f"{n} columns (first: row {long_empty[0]}); ignored")
    keep = [i for i, h in enumerate(header) if h in known and header.index(h) == i]
    arr = np.array(rows, dtype=object).reshape(len(rows), n) if rows else np.empty((0, n), object)
    data: dict[str, Any] = {}
    stripped = 0
    for i in keep:
        raw = pd.Series(arr[:, i], dtype=object)
        clean = raw.str.strip() if len(raw) else raw
        stripped += int((clean != raw).sum()) if len(raw) else 0
        data[header[i]] = clean
    if stripped:
        report.warn(f"{name}: {_n(stripped, 'value')} with surrounding whitespace read without it")
    df = pd.DataFrame(data)
    df["_row"] = np.asarray(row_numbers, dtype=np.int64)
    return _Table(name, df, tuple(header))


# ---------------------------------------------------------------------------------------------
# Reading: checks


def _flag(report: _Report, tab: _Table, column: str, bad: np.ndarray | pd.Series,
          expected: str) -> None:
    """Report the first row where ``bad`` is True: file, row, field, value, expectation."""
    bad = np.asarray(bad, dtype=bool)
    idx = np.flatnonzero(bad)
    if not len(idx):
        return
    i = idx[0]
    value = tab.col(column).iat[i]
    more = f" ({_n(len(idx) - 1, 'more row')} like this)" if len(idx) > 1 else ""
    report.error(f"{tab.name} row {tab.df['_row'].iat[i]}: field '{column}' is {_shown(value)}; "
                 f"expected {expected}{more}")


def _flag_row(report: _Report, tab: _Table, bad: np.ndarray | pd.Series, message) -> None:
    """Report the first bad row with a message built from that row (a callable of the row)."""
    bad = np.asarray(bad, dtype=bool)
    idx = np.flatnonzero(bad)
    if not len(idx):
        return
    row = tab.df.iloc[idx[0]]
    more = f" ({_n(len(idx) - 1, 'more row')} like this)" if len(idx) > 1 else ""
    report.error(f"{tab.name} row {row['_row']}: {message(row)}{more}")


def _required_values(report: _Report, tab: _Table, columns: Iterable[str]) -> None:
    for c in columns:
        if tab.has(c):
            _flag(report, tab, c, tab.col(c) == "", f"a value; {c} is required")


def _unique(report: _Report, tab: _Table, columns: Sequence[str], what: str) -> None:
    cols = list(columns)
    dup = tab.df.duplicated(cols, keep=False).to_numpy()
    later = tab.df.duplicated(cols, keep="first").to_numpy()
    idx = np.flatnonzero(later)
    if not len(idx):
        return
    row = tab.df.iloc[idx[0]]
    same = dup & (tab.df[cols] == row[cols]).all(axis=1).to_numpy()
    first_row = tab.df["_row"].to_numpy()[np.flatnonzero(same)[0]]
    value = ", ".join(f"{c} '{row[c]}'" for c in cols)
    more = f" ({_n(len(idx) - 1, 'more duplicate')})" if len(idx) > 1 else ""
    report.error(f"{tab.name} row {row['_row']}: {value} already appears at row {first_row}; "
                 f"{what} must be unique{more}")


def _references(report: _Report, tab: _Table, column: str, valid: set[str], target: str,
                allow_empty: bool = True) -> None:
    s = tab.col(column)
    bad = ~s.isin(valid)
    if allow_empty:
        bad &= s != ""
    _flag(report, tab, column, bad, f"an id defined in {target}")


def _int_in(report: _Report, tab: _Table, column: str, allowed: Iterable[int] | None,
            expected: str, allow_empty: bool) -> None:
    s = tab.col(column)
    ok_fmt = s.str.fullmatch(_INT_RE).fillna(False).to_numpy(dtype=bool)
    bad = ~ok_fmt
    if allowed is not None:
        allowed = set(allowed)
        vals = pd.to_numeric(s.where(ok_fmt, None), errors="coerce")
        bad |= ok_fmt & ~vals.isin(allowed).to_numpy()
    if allow_empty:
        bad &= (s != "").to_numpy()
    _flag(report, tab, column, bad, expected)


def _check_agency(report: _Report, t: _Table) -> set[str]:
    _required_values(report, t, _REQUIRED_COLUMNS["agency.txt"])
    if len(t.df) > 1:
        if not t.has("agency_id"):
            report.error("agency.txt: column 'agency_id' is missing; it is required when the feed "
                         f"has more than one agency ({len(t.df)} rows)")
        else:
            _flag(report, t, "agency_id", t.col("agency_id") == "",
                  "a value; agency_id is required when the feed has more than one agency")
    if t.has("agency_id"):
        _unique(report, t, ["agency_id"], "agency_id")
    return set(t.col("agency_id")) - {""}


def _check_stops(report: _Report, t: _Table) -> None:
    _required_values(report, t, ["stop_id"])
    _unique(report, t, ["stop_id"], "stop_id")
    _int_in(report, t, "location_type", range(5), "0, 1, 2, 3 or 4 (or empty)", True)
    lt = t.col("location_type").replace("", "0")
    located = lt.isin(["0", "1", "2"]).to_numpy()
    for c, lo, hi in (("stop_lat", -90.0, 90.0), ("stop_lon", -180.0, 180.0)):
        if located.any() and not t.has(c):
            report.error(f"stops.txt: column '{c}' is missing; it is required for stops, stations "
                         "and entrances (location_type 0, 1, 2)")
            continue
        s = t.col(c)
        v = pd.to_numeric(s, errors="coerce").to_numpy(dtype=float)
        bad_fmt = (s != "").to_numpy() & ~(np.isfinite(v) & (v >= lo) & (v <= hi))
        _flag(report, t, c, bad_fmt, f"a number in [{lo:g}, {hi:g}]")
        _flag(report, t, c, located & (s == "").to_numpy(),
              "a value; it is required for location_type 0, 1 and 2")
    if t.has("stop_name"):
        _flag(report, t, "stop_name", located & (t.col("stop_name") == "").to_numpy(),
              "a value; stop_name is required for location_type 0, 1 and 2")
    elif located.any():
        report.error("stops.txt: column 'stop_name' is missing; it is required for stops, "
                     "stations and entrances (location_type 0, 1, 2)")
    ps = t.col("parent_station")
    _flag(report, t, "parent_station", lt.isin(["2", "3", "4"]).to_numpy() & (ps == "").to_numpy(),
          "a value; parent_station is required for location_type 2, 3 and 4")
    _references(report, t, "parent_station", set(t.col("stop_id")), "stops.txt (stop_id)")


def _check_routes(report: _Report, t: _Table, agencies: set[str], n_agencies: int) -> None:
    _required_values(report, t, ["route_id", "route_type"])
    _unique(report, t, ["route_id"], "route_id")
    _int_in(report, t, "route_type", _ROUTE_TYPES,
            "a GTFS route_type (0-7, 11, 12) or an extended type (100-1799)", True)
    names = (t.col("route_short_name") == "") & (t.col("route_long_name") == "")
    _flag_row(report, t, names, lambda r: "fields 'route_short_name' and 'route_long_name' are "
              "both empty; one of them is required")
    aid = t.col("agency_id")
    if n_agencies > 1:
        _flag(report, t, "agency_id", aid == "",
              "a value; agency_id is required when the feed has more than one agency")
    if agencies:
        _references(report, t, "agency_id", agencies, "agency.txt (agency_id)")


def _check_calendar(report: _Report, t: _Table) -> None:
    _required_values(report, t, ["service_id"])
    _unique(report, t, ["service_id"], "service_id in calendar.txt")
    for d in WEEKDAYS:
        _int_in(report, t, d, (0, 1), "0 or 1", False)
    parsed = {}
    for c in ("start_date", "end_date"):
        parsed[c], bad = _dates(t.col(c))
        _flag(report, t, c, bad, "YYYYMMDD")
    order = (parsed["end_date"] < parsed["start_date"]).to_numpy()
    _flag_row(report, t, order, lambda r: f"end_date '{r['end_date']}' is before start_date "
              f"'{r['start_date']}'")


def _check_calendar_dates(report: _Report, t: _Table) -> None:
    _required_values(report, t, ["service_id"])
    _, bad = _dates(t.col("date"))
    _flag(report, t, "date", bad, "YYYYMMDD")
    _int_in(report, t, "exception_type", (1, 2), "1 (service added) or 2 (service removed)", False)
    _unique(report, t, ["service_id", "date"], "(service_id, date)")


def _check_trips(report: _Report, t: _Table, routes: set[str], services: set[str]) -> None:
    _required_values(report, t, ["route_id", "service_id", "trip_id"])
    _unique(report, t, ["trip_id"], "trip_id")
    _int_in(report, t, "direction_id", (0, 1), "0 or 1 (or empty)", True)
    _references(report, t, "route_id", routes, "routes.txt (route_id)")
    _references(report, t, "service_id", services, "calendar.txt or calendar_dates.txt (service_id)")


def _check_stop_times(report: _Report, t: _Table, trips: set[str], stops: _Table) -> None:
    _required_values(report, t, ["trip_id", "stop_id", "stop_sequence"])
    _int_in(report, t, "stop_sequence", None, "a non-negative integer", True)
    _references(report, t, "trip_id", trips, "trips.txt (trip_id)")
    _references(report, t, "stop_id", set(stops.col("stop_id")), "stops.txt (stop_id)")
    lt = dict(zip(stops.col("stop_id"), stops.col("location_type").replace("", "0")))
    station = t.col("stop_id").map(lt).isin(["1", "2", "3"]).to_numpy()
    _flag(report, t, "stop_id", station,
          "a stop or platform (location_type 0 or 4), not a station, entrance or node")
    for c in ("arrival_time", "departure_time"):
        _, bad = _times(t.col(c))
        _flag(report, t, c, bad, "HH:MM:SS")
    _unique(report, t, ["trip_id", "stop_sequence"], "(trip_id, stop_sequence)")


def _check_stop_time_order(report: _Report, t: _Table) -> None:
    """Both times or neither, departure after arrival, timed ends, times not decreasing."""
    arr_s = t.col("arrival_time")
    dep_s = t.col("departure_time")
    has_a = (arr_s != "").to_numpy()
    has_d = (dep_s != "").to_numpy()
    _flag_row(report, t, has_a & ~has_d, lambda r: f"field 'departure_time' is empty but "
              f"arrival_time is '{r['arrival_time']}'; give both times or neither")
    _flag_row(report, t, has_d & ~has_a, lambda r: f"field 'arrival_time' is empty but "
              f"departure_time is '{r['departure_time']}'; give both times or neither")
    arr, _ = _times(arr_s)
    dep, _ = _times(dep_s)
    _flag_row(report, t, dep < arr, lambda r: f"departure_time '{r['departure_time']}' is before "
              f"arrival_time '{r['arrival_time']}'")
    df = pd.DataFrame({"trip_id": t.col("trip_id").to_numpy(),
                       "seq": pd.to_numeric(t.col("stop_sequence")).to_numpy(),
                       "arr": arr, "dep": dep, "pos": np.arange(len(t.df))})
    df = df.sort_values(["trip_id", "seq"], kind="stable")
    ends = np.zeros(len(t.df), dtype=bool)
    for keep in ("first", "last"):
        end = df.drop_duplicates("trip_id", keep=keep)
        ends[end["pos"].to_numpy()[np.isnan(end["arr"].to_numpy()) | np.isnan(end["dep"].to_numpy())]] = True
    _flag_row(report, t, ends, lambda r: f"trip '{r['trip_id']}' has no arrival_time/"
              f"departure_time at stop_sequence {r['stop_sequence']}; the first and last stops of "
              "a trip must be timed")
    timed = df[np.isfinite(df["arr"].to_numpy()) & np.isfinite(df["dep"].to_numpy())]
    prev = timed.groupby("trip_id", sort=False)["dep"].shift()
    back = np.zeros(len(t.df), dtype=bool)
    back[timed["pos"].to_numpy()[(timed["arr"] < prev).to_numpy()]] = True
    _flag_row(report, t, back, lambda r: f"trip '{r['trip_id']}' arrives at stop_sequence "
              f"{r['stop_sequence']} at '{r['arrival_time']}', before it left the previous timed "
              "stop; times must not decrease along stop_sequence")


def _check_frequencies(report: _Report, t: _Table, trips: set[str]) -> None:
    _required_values(report, t, ["trip_id", "start_time", "end_time", "headway_secs"])
    _references(report, t, "trip_id", trips, "trips.txt (trip_id)")
    s0, bad0 = _times(t.col("start_time"))
    s1, bad1 = _times(t.col("end_time"))
    _flag(report, t, "start_time", bad0, "HH:MM:SS")
    _flag(report, t, "end_time", bad1, "HH:MM:SS")
    hw = t.col("headway_secs")
    _flag(report, t, "headway_secs",
          (hw != "").to_numpy() & ~(hw.str.fullmatch(_INT_RE).fillna(False).to_numpy(dtype=bool)
                                    & (pd.to_numeric(hw, errors="coerce").fillna(0) > 0).to_numpy()),
          "a positive integer number of seconds")
    _int_in(report, t, "exact_times", (0, 1), "0 or 1 (or empty)", True)
    _flag_row(report, t, s1 <= s0, lambda r: f"end_time '{r['end_time']}' is not after "
              f"start_time '{r['start_time']}'")
    df = pd.DataFrame({"trip_id": t.col("trip_id").to_numpy(), "s0": s0, "s1": s1,
                       "pos": np.arange(len(t.df)), "row": t.df["_row"].to_numpy()})
    df = df.dropna().sort_values(["trip_id", "s0"], kind="stable")
    prev_end = df.groupby("trip_id", sort=False)["s1"].shift()
    prev_row = df.groupby("trip_id", sort=False)["row"].shift()
    over = (df["s0"] < prev_end).to_numpy()
    if over.any():
        i = np.flatnonzero(over)[0]
        r = t.df.iloc[df["pos"].iat[i]]
        report.error(f"frequencies.txt row {r['_row']}: the window {r['start_time']}-"
                     f"{r['end_time']} of trip '{r['trip_id']}' overlaps the window at row "
                     f"{int(prev_row.iat[i])}; frequency windows of a trip must not overlap")


# ---------------------------------------------------------------------------------------------
# The feed


@dataclass(frozen=True, eq=False, repr=False)
class Feed:
    """A validated GTFS feed: the tables the timetable stage uses, typed.

    Attributes
    ----------
    source : str
        Path of the folder or zip.
    agency, stops, routes : DataFrame
        As in the feed (text), ``stops`` with float ``stop_lat``/``stop_lon`` [deg].
    trips : DataFrame
        trip_id, route_id, service_id, direction_id (nullable Int64), shape_id.
    stop_times : DataFrame
        trip_id, stop_id, stop_sequence (int), arrival_s, departure_s (time of day [s], NaN
        for untimed stops), sorted by trip_id and stop_sequence.
    calendar : DataFrame
        service_id, monday..sunday (bool), start_date, end_date (datetime64).
    calendar_dates : DataFrame
        service_id, date (datetime64), exception_type (1 added, 2 removed).
    frequencies : DataFrame
        trip_id, start_s, end_s, headway_s [s], exact_times (0 or 1).
    warnings : tuple of str
        What the specification tolerates but was found (also emitted as FeedWarning).
    """

    source: str
    agency: pd.DataFrame
    stops: pd.DataFrame
    routes: pd.DataFrame
    trips: pd.DataFrame
    stop_times: pd.DataFrame
    calendar: pd.DataFrame
    calendar_dates: pd.DataFrame
    frequencies: pd.DataFrame
    warnings: tuple[str, ...] = ()
    _cache: dict = field(default_factory=dict, compare=False)

    def __repr__(self) -> str:
        return (f"Feed({self.source!r}: {len(self.routes)} routes, {len(self.trips)} trips, "
                f"{len(self.stop_times)} stop_times, {len(self.frequencies)} frequencies, "
                f"{len(self.warnings)} warnings)")


def read_feed(path: str | Path) -> Feed:
    """Read and validate a GTFS feed (a folder of .txt files or a zip of them).

    Parameters
    ----------
    path : str or Path
        Folder or ``.zip``. Zip members are read in memory, never extracted.

    Returns
    -------
    Feed

    Raises
    ------
    FeedError
        For a feed the stage cannot use; the message names file, row and field.

    Warns
    -----
    FeedWarning
        For what the GTFS specification tolerates (unknown files or columns, a BOM, ...).
    """
    path = Path(path)
    report = _Report(str(path))
    names, members, nested = _read_members(path, report)
    report.check()
    for name in sorted(names):
        if name not in _KNOWN_FILES:
            report.warn(f"{name}: not a GTFS file name; ignored")
    for name in nested:
        report.warn(f"{name}: in a subfolder; ignored (GTFS files sit at the root)")

    tables: dict[str, _Table] = {}
    for name in _REQUIRED_FILES + _OPTIONAL_FILES:
        if name not in members:
            if name in _REQUIRED_FILES:
                hint = [n for n in nested if n.rsplit("/", 1)[-1] == name]
                report.error(f"required file {name} is missing"
                             + (f" (found '{hint[0]}' in a subfolder; GTFS files must be at the "
                                "root)" if hint else ""))
            continue
        text = _decode(name, members[name], report)
        if text is None:
            continue
        tab = _parse_csv(name, text, report)
        if tab is None:
            continue
        if tab.empty_file:
            if name in _REQUIRED_FILES:
                report.error(f"{name} is empty; expected a header row and data")
            else:
                report.warn(f"{name} is empty; ignored")
            continue
        tables[name] = tab
    has_calendar = "calendar.txt" in members or "calendar_dates.txt" in members
    if not has_calendar:
        report.error("required file calendar.txt is missing (and there is no calendar_dates.txt); "
                     "one of them must define the service dates")
    report.check()

    for name, tab in tables.items():
        missing = [c for c in _REQUIRED_COLUMNS[name] if not tab.has(c)]
        if missing:
            s = "s" if len(missing) > 1 else ""
            report.error(f"{name}: required column{s} " + ", ".join(f"'{c}'" for c in missing)
                         + " missing (required: " + ", ".join(_REQUIRED_COLUMNS[name])
                         + "; present: " + ", ".join(h for h in tab.header if h) + ")")
    report.check()

    cal = tables.get("calendar.txt")
    cdates = tables.get("calendar_dates.txt")
    freq = tables.get("frequencies.txt")
    agencies = _check_agency(report, tables["agency.txt"])
    _check_stops(report, tables["stops.txt"])
    _check_routes(report, tables["routes.txt"], agencies, len(tables["agency.txt"].df))
    if cal is not None:
        _check_calendar(report, cal)
    if cdates is not None:
        _check_calendar_dates(report, cdates)
    services = set()
    for t in (cal, cdates):
        if t is not None:
            services |= set(t.col("service_id")) - {""}
    _check_trips(report, tables["trips.txt"], set(tables["routes.txt"].col("route_id")), services)
    trip_ids = set(tables["trips.txt"].col("trip_id"))
    _check_stop_times(report, tables["stop_times.txt"], trip_ids, tables["stops.txt"])
    if freq is not None:
        _check_frequencies(report, freq, trip_ids)
    report.check()
    _check_stop_time_order(report, tables["stop_times.txt"])
    report.check()

    feed = _build(str(path), tables, report)
    for w in report.warnings:
        warnings.warn(f"{w} [feed: {path}]", FeedWarning, stacklevel=2)
    return feed


def _build(source: str, tables: dict[str, _Table], report: _Report) -> Feed:
    def df(name: str, columns: Sequence[str]) -> pd.DataFrame:
        t = tables.get(name)
        if t is None:
            return pd.DataFrame({c: pd.Series([], dtype=object) for c in columns})
        return pd.DataFrame({c: t.col(c).to_numpy() for c in columns})

    stops = df("stops.txt", ["stop_id", "stop_name", "stop_lat", "stop_lon", "location_type",
                             "parent_station"])
    for c in ("stop_lat", "stop_lon"):
        stops[c] = pd.to_numeric(stops[c], errors="coerce")
    routes = df("routes.txt", ["route_id", "agency_id", "route_short_name", "route_long_name",
                               "route_type"])
    trips = df("trips.txt", ["trip_id", "route_id", "service_id", "direction_id", "shape_id"])
    trips["direction_id"] = pd.to_numeric(trips["direction_id"].where(trips["direction_id"] != "")
                                          ).astype("Int64")

    st_t = tables["stop_times.txt"]
    arr, _ = _times(st_t.col("arrival_time"))
    dep, _ = _times(st_t.col("departure_time"))
    stop_times = pd.DataFrame({
        "trip_id": st_t.col("trip_id").to_numpy(),
        "stop_id": st_t.col("stop_id").to_numpy(),
        "stop_sequence": pd.to_numeric(st_t.col("stop_sequence")).to_numpy(dtype=np.int64),
        "arrival_s": arr, "departure_s": dep,
    }).sort_values(["trip_id", "stop_sequence"], kind="stable").reset_index(drop=True)

    calendar = df("calendar.txt", ["service_id", *WEEKDAYS, "start_date", "end_date"])
    for d in WEEKDAYS:
        calendar[d] = calendar[d] == "1"
    for c in ("start_date", "end_date"):
        calendar[c] = pd.to_datetime(calendar[c], format="%Y%m%d")
    cdates = df("calendar_dates.txt", ["service_id", "date", "exception_type"])
    cdates["date"] = pd.to_datetime(cdates["date"], format="%Y%m%d")
    cdates["exception_type"] = pd.to_numeric(cdates["exception_type"]).astype(np.int64)

    fr_t = tables.get("frequencies.txt")
    if fr_t is None:
        frequencies = pd.DataFrame({"trip_id": pd.Series([], dtype=object),
                                    "start_s": pd.Series([], dtype=float),
                                    "end_s": pd.Series([], dtype=float),
                                    "headway_s": pd.Series([], dtype=np.int64),
                                    "exact_times": pd.Series([], dtype=np.int64)})
    else:
        frequencies = pd.DataFrame({
            "trip_id": fr_t.col("trip_id").to_numpy(),
            "start_s": _times(fr_t.col("start_time"))[0],
            "end_s": _times(fr_t.col("end_time"))[0],
            "headway_s": pd.to_numeric(fr_t.col("headway_secs")).to_numpy(dtype=np.int64),
            "exact_times": pd.to_numeric(fr_t.col("exact_times").replace("", "0"))
            .to_numpy(dtype=np.int64),
        })

    untimed = sorted(set(trips["trip_id"]) - set(stop_times["trip_id"]))
    if untimed:
        report.warn(f"trips.txt: {_n(len(untimed), 'trip')} without stop_times, not counted "
                    f"(first: '{untimed[0]}')")
    agency = df("agency.txt", ["agency_id", "agency_name", "agency_url", "agency_timezone"])
    return Feed(source, agency, stops, routes, trips, stop_times, calendar, cdates, frequencies,
                tuple(report.warnings))


def _as_feed(feed_or_path: Feed | str | Path) -> Feed:
    return feed_or_path if isinstance(feed_or_path, Feed) else read_feed(feed_or_path)


# ---------------------------------------------------------------------------------------------
# Runs and service dates


def trip_runs(feed: Feed | str | Path) -> pd.DataFrame:
    """Every run of every trip on its service day, frequencies expanded.

    Parameters
    ----------
    feed : Feed or path

    Returns
    -------
    DataFrame
        run_id (trip_id, or ``trip_id@HH:MM:SS`` for a frequency run), trip_id, route_id,
        direction_id, service_id, start_s (first departure [s] of the service day),
        template_start_s (first departure of the trip's own stop_times [s]; add
        ``start_s - template_start_s`` to them to get the run's times), exact_times
        (<NA> for a timetabled trip, 0 or 1 for a frequency run). Trips without stop_times are
        left out.
    """
    return _runs(_as_feed(feed)).copy()


def _runs(feed: Feed) -> pd.DataFrame:
    """trip_runs, cached on the feed (do not modify the result)."""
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


def trips_per_date(feed_or_path: Feed | str | Path, start_date: Any, end_date: Any) -> pd.DataFrame:
    """Trips per service date, route and direction (frequencies expanded).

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
    feed = _as_feed(feed_or_path)
    dates = _date_range(_as_date(start_date, "start_date"), _as_date(end_date, "end_date"))
    runs = _runs(feed)
    pairs = (feed.trips[["route_id", "direction_id"]].drop_duplicates()
             .sort_values(["route_id", "direction_id"]).reset_index(drop=True))
    services = sorted(set(runs["service_id"]))
    active = _activity(feed, services, dates).astype(np.int64)
    key = pairs.assign(g=np.arange(len(pairs)))
    r = runs.merge(key, on=["route_id", "direction_id"], how="left")
    counts = np.zeros((len(services), len(pairs)), dtype=np.int64)
    if len(r):
        svc = pd.Index(services).get_indexer(r["service_id"])
        np.add.at(counts, (svc, r["g"].to_numpy()), 1)
    trips = active.T @ counts  # [date, pair]
    out = pd.DataFrame({
        "date": np.repeat(dates.values, len(pairs)),
        "route_id": np.tile(pairs["route_id"].to_numpy(), len(dates)),
        "direction_id": pd.array(np.tile(pairs["direction_id"].to_numpy(), len(dates)),
                                 dtype="Int64"),
        "trips": trips.reshape(-1),
    })
    return out


# ---------------------------------------------------------------------------------------------
# Selection of a route, direction and section


def trips_covering_section(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                           section: tuple[str, str] | None = None) -> list[str]:
    """Trips of a route and direction that serve a section.

    Parameters
    ----------
    feed : Feed or path
    route_id : str
    direction_id : int or None
        0 or 1; None for both directions.
    section : (str, str) or None
        stop_ids of the two stops bounding the section, in either order. A trip serves the
        section when its stop_times visit both stops. None: every trip of the route and
        direction (right for routes whose trips all run end to end).

    Returns
    -------
    list of str
        trip_ids (frequency templates included once; their runs all serve the section).
    """
    feed = _as_feed(feed)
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
    return sorted(ids)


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
    ids = set(trips_covering_section(feed, route_id, direction_id, section))
    runs = _runs(feed)
    return runs[runs["trip_id"].isin(ids)].reset_index(drop=True)


# ---------------------------------------------------------------------------------------------
# Day types and time bands


@dataclass(frozen=True)
class DayType:
    """A group of service dates by weekday, e.g. weekday = monday..friday."""

    name: str
    weekdays: tuple[str, ...]

    @property
    def indices(self) -> tuple[int, ...]:
        """Weekday numbers, Monday = 0."""
        return tuple(WEEKDAYS.index(w) for w in self.weekdays)


@dataclass(frozen=True)
class TimeBand:
    """A part of the service day, [start_s, end_s) [s after the start of the service day]."""

    name: str
    start_s: int
    end_s: int

    @property
    def start(self) -> str:
        return format_time(self.start_s)

    @property
    def end(self) -> str:
        return format_time(self.end_s)


def _day_types(items: Any, where: str = "day_types") -> tuple[DayType, ...]:
    """Day types from DayType objects, objects with .name and .weekdays, route.toml tables
    {name, weekdays}, or one mapping {name: weekdays}."""
    if items is None:
        return ()
    if isinstance(items, Mapping):
        items = [{"name": k, "weekdays": v} for k, v in items.items()]
    out: list[DayType] = []
    owner: dict[str, str] = {}
    for i, item in enumerate(items):
        if isinstance(item, DayType):
            dt = item
        elif not isinstance(item, Mapping) and hasattr(item, "name") and hasattr(item, "weekdays"):
            wds = (item.weekdays,) if isinstance(item.weekdays, str) else item.weekdays
            dt = DayType(str(item.name), tuple(str(w).strip().lower() for w in wds))
        else:
            if "name" not in item or "weekdays" not in item:
                raise ValueError(f"{where}[{i}]: needs 'name' and 'weekdays' (got {sorted(item)})")
            wds = item["weekdays"]
            if isinstance(wds, str):
                wds = [wds]
            dt = DayType(str(item["name"]), tuple(str(w).strip().lower() for w in wds))
        for w in dt.weekdays:
            if w not in WEEKDAYS:
                raise ValueError(f"{where}[{i}] ('{dt.name}'): weekday '{w}' is not one of "
                                 + ", ".join(WEEKDAYS))
            if w in owner:
                raise ValueError(f"{where}[{i}] ('{dt.name}'): weekday '{w}' is already in day "
                                 f"type '{owner[w]}'; a date must belong to one day type")
            owner[w] = dt.name
        if dt.name in {d.name for d in out} or dt.name == UNASSIGNED:
            raise ValueError(f"{where}[{i}]: day type name '{dt.name}' is used twice or reserved")
        out.append(dt)
    return tuple(out)


DayTypesLike = Iterable[Any] | Mapping[str, Any]
"""DayType objects (or any with .name, .weekdays), route.toml tables {name, weekdays}, or one
mapping {name: [weekdays]}."""
TimeBandsLike = Iterable[Any] | Mapping[str, Any]
"""TimeBand objects (or any with .name, .start_s, .end_s), route.toml tables {name, start, end},
or one mapping {name: (start, end)}; times as HH:MM:SS or seconds."""


def _band_time(value: Any) -> int:
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        if not math.isfinite(value) or value < 0 or value != int(value):
            raise ValueError(value)
        return int(value)
    return parse_time(value)


def _time_bands(items: Any, where: str = "time_bands") -> tuple[TimeBand, ...]:
    """Time bands from TimeBand objects, objects with .name/.start_s/.end_s, route.toml tables
    {name, start, end}, or one mapping {name: (start, end)}; times as HH:MM:SS or seconds."""
    if items is None:
        return ()
    if isinstance(items, Mapping):
        listed = []
        for k, v in items.items():
            if isinstance(v, Mapping):
                listed.append({"name": k, **v})
            elif isinstance(v, (list, tuple)) and len(v) == 2:
                listed.append({"name": k, "start": v[0], "end": v[1]})
            else:
                raise ValueError(f"{where}['{k}'] is {v!r}; expected (start, end)")
        items = listed
    out: list[TimeBand] = []
    for i, item in enumerate(items):
        if isinstance(item, TimeBand):
            band = item
        elif not isinstance(item, Mapping) and all(hasattr(item, a) for a in ("name", "start_s",
                                                                               "end_s")):
            band = TimeBand(str(item.name), _band_time(item.start_s), _band_time(item.end_s))
        else:
            if not {"name", "start", "end"} <= set(item):
                raise ValueError(f"{where}[{i}]: needs 'name', 'start' and 'end' "
                                 f"(got {sorted(item)})")
            times = []
            for key in ("start", "end"):
                try:
                    times.append(_band_time(item[key]))
                except ValueError:
                    raise ValueError(f"{where}[{i}] ('{item['name']}'): {key} is "
                                     f"{item[key]!r}; expected HH:MM:SS") from None
            band = TimeBand(str(item["name"]), times[0], times[1])
        if band.end_s <= band.start_s:
            raise ValueError(f"{where}[{i}] ('{band.name}'): end {band.end} is not after "
                             f"start {band.start}")
        for other in out:
            if band.start_s < other.end_s and other.start_s < band.end_s:
                raise ValueError(f"{where}[{i}] ('{band.name}', {band.start}-{band.end}) overlaps "
                                 f"'{other.name}' ({other.start}-{other.end})")
            if band.name == other.name:
                raise ValueError(f"{where}[{i}]: band name '{band.name}' is used twice")
        if band.name == UNASSIGNED:
            raise ValueError(f"{where}[{i}]: band name '{UNASSIGNED}' is reserved")
        out.append(band)
    return tuple(out)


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
    services = sorted(set(runs["service_id"]))
    active = _activity(feed, services, dates)
    runs["band"] = _band_index(runs["start_s"].to_numpy(), bands)
    runs["svc"] = pd.Index(services).get_indexer(runs["service_id"]) if len(runs) else []
    c = np.zeros((len(services), len(bands) + 1), dtype=np.int64)
    if len(runs):
        np.add.at(c, (runs["svc"].to_numpy(), runs["band"].to_numpy()), 1)
    per_band = active.T.astype(np.int64) @ c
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
    first = int(np.flatnonzero(total)[0])
    if first > 0:
        warnings.warn(f"{where} has no trips before {cn.dates[first].date()}, inside the horizon "
                      f"that starts {cn.dates[0].date()}: the feed's service starts late "
                      f"[feed: {feed.source}]", FeedWarning, stacklevel=3)
    last = int(np.flatnonzero(total)[-1])
    if last < len(total) - 1:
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


# ---------------------------------------------------------------------------------------------
# Public pattern and pass functions


def service_patterns(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                     start_date: Any, day_types: DayTypesLike,
                     time_bands: TimeBandsLike, years: int = 1, *,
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
    day_types : DayTypesLike
        As in route.toml ``[[timetable.day_types]]`` (tables {name, weekdays}), DayType
        objects, or a mapping {name: [weekdays]}. A date belongs to the day type of its weekday.
    time_bands : TimeBandsLike
        As in route.toml ``[[timetable.time_bands]]`` (tables {name, start, end}, [start, end)
        in HH:MM:SS), TimeBand objects, or a mapping {name: (start, end)} with HH:MM:SS or
        seconds.
    years : int
        Window of ``years * 365`` service dates.
    section : (str, str), optional
        Bounding stop_ids; see :func:`trips_covering_section`.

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
    feed = _as_feed(feed)
    dts, bands = _day_types(day_types), _time_bands(time_bands)
    years = _positive_int(years, "years")
    cn = _counts(feed, route_id, direction_id, _as_date(start_date), years * DAYS_PER_YEAR,
                 section, bands, dts)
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


def pattern_departures(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                       start_date: Any, day_types: DayTypesLike,
                       time_bands: TimeBandsLike, years: int = 1, *,
                       section: tuple[str, str] | None = None) -> pd.DataFrame:
    """First departures of each pattern on its most common timetable.

    The dates of a pattern are grouped by the set of services running on them; the group with
    the most dates (ties: the earliest) stands for the pattern.

    Returns
    -------
    DataFrame
        pattern, day_type, band, date (first date of that timetable), n_days (dates with that
        timetable), service_days (all dates of the pattern with trips), run_id, trip_id,
        departure_s [s], departure_time (HH:MM:SS), sorted by pattern and departure.
    """
    feed = _as_feed(feed)
    dts, bands = _day_types(day_types), _time_bands(time_bands)
    years = _positive_int(years, "years")
    cn = _counts(feed, route_id, direction_id, _as_date(start_date), years * DAYS_PER_YEAR,
                 section, bands, dts)
    nd, nb = len(dts), len(bands)
    parts = []
    for d, b in _patterns(dts, bands) + [(nd, nb)]:
        days, per_date = _pattern_mask(cn, d, b, nd, nb)
        served = days & (per_date > 0)
        groups = _signature_groups(cn, served)
        if not groups:
            continue
        _, gdays = groups[0]
        r = _runs_on(cn, int(gdays[0]), d, b, nd, nb).sort_values("start_s", kind="stable")
        parts.append(pd.DataFrame({
            "pattern": _pattern_name(dts, bands, d, b),
            "day_type": dts[d].name if d < nd else UNASSIGNED,
            "band": bands[b].name if b < nb else UNASSIGNED,
            "date": cn.dates[int(gdays[0])],
            "n_days": len(gdays),
            "service_days": int(served.sum()),
            "run_id": r["run_id"].to_numpy(),
            "trip_id": r["trip_id"].to_numpy(),
            "departure_s": r["start_s"].to_numpy(dtype=float),
            "departure_time": [format_time(s) for s in r["start_s"]],
        }))
    cols = ["pattern", "day_type", "band", "date", "n_days", "service_days", "run_id", "trip_id",
            "departure_s", "departure_time"]
    if not parts:
        return pd.DataFrame(columns=cols)
    return pd.concat(parts, ignore_index=True)[cols]


def pattern_dwells(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                   start_date: Any, day_types: DayTypesLike,
                   time_bands: TimeBandsLike, years: int = 1, *,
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
    feed = _as_feed(feed)
    dts, bands = _day_types(day_types), _time_bands(time_bands)
    years = _positive_int(years, "years")
    cn = _counts(feed, route_id, direction_id, _as_date(start_date), years * DAYS_PER_YEAR,
                 section, bands, dts)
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


def daily_passes(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                 start_date: Any, days: int, annual_growth: float = 0.0, *,
                 section: tuple[str, str] | None = None) -> pd.DataFrame:
    """Passes of a route and direction over a section, date by date.

    Returns
    -------
    DataFrame
        date, day_index (0 at start_date), year_index k = day_index // 365, trips,
        growth_factor (1 + g)^k, passes = trips x growth_factor.
    """
    feed = _as_feed(feed)
    if isinstance(days, bool) or not isinstance(days, (int, np.integer)) or days < 1:
        raise ValueError(f"days is {days!r}; expected a positive whole number")
    cn = _counts(feed, route_id, direction_id, _as_date(start_date), int(days), section, (), ())
    trips = cn.per_band.sum(axis=1)
    f = _growth_factors(len(trips), annual_growth)
    return pd.DataFrame({"date": cn.dates, "day_index": np.arange(len(trips)),
                         "year_index": np.arange(len(trips)) // DAYS_PER_YEAR, "trips": trips,
                         "growth_factor": f, "passes": trips * f})


def passes_by_horizon(feed: Feed | str | Path, route_id: str, direction_id: int | None,
                      start_date: Any, horizons_years: Sequence[int] = (1, 5, 10),
                      annual_growth: float = 0.0, *, section: tuple[str, str] | None = None,
                      day_types: DayTypesLike | None = None,
                      time_bands: TimeBandsLike | None = None,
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
        Bounding stop_ids; see :func:`trips_covering_section`.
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
    feed = _as_feed(feed)
    horizons = [_positive_int(h, "horizons_years entry") for h in horizons_years]
    if not horizons:
        raise ValueError("horizons_years is empty; expected e.g. (1, 5, 10)")
    split = day_types is not None or time_bands is not None
    if split and (day_types is None or time_bands is None):
        raise ValueError("give both day_types and time_bands to split passes per pattern, "
                         "or neither")
    dts, bands = _day_types(day_types), _time_bands(time_bands)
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


# ---------------------------------------------------------------------------------------------
# Route configuration and the stage


@dataclass(frozen=True)
class TimetableConfig:
    """The ``[timetable]`` section of a route.toml, checked and typed."""

    gtfs: Path
    route_id: str
    direction_id: int | None
    start_date: date
    horizons_years: tuple[int, ...]
    annual_growth: float
    day_types: tuple[DayType, ...]
    time_bands: tuple[TimeBand, ...]


def load_timetable_config(source: str | Path | Mapping[str, Any], *,
                          base_dir: str | Path | None = None) -> TimetableConfig:
    """Read the ``[timetable]`` section of a route.toml.

    Parameters
    ----------
    source : path or mapping
        route.toml path, or its parsed content (whole file or the ``[timetable]`` table).
    base_dir : path, optional
        Folder that a relative ``gtfs`` path is relative to (default: the route.toml's folder,
        or the working directory for a mapping).

    Returns
    -------
    TimetableConfig
    """
    if isinstance(source, Mapping):
        where = "[timetable]"
        data = dict(source)
        root = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(source)
        where = f"{path} [timetable]"
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML ({exc})") from None
        root = Path(base_dir) if base_dir is not None else path.parent
    if "timetable" in data and isinstance(data["timetable"], Mapping):
        data = dict(data["timetable"])
    required = ("gtfs", "route_id", "start_date", "day_types", "time_bands")
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"{where}: missing keys " + ", ".join(repr(k) for k in missing)
                         + f" (required: {', '.join(required)}; present: {', '.join(data)})")
    gtfs = Path(str(data["gtfs"]))
    direction = data.get("direction_id", None)
    if direction is not None and (isinstance(direction, bool) or direction not in (0, 1)):
        raise ValueError(f"{where}: direction_id is {direction!r}; expected 0 or 1")
    try:
        start = _as_date(data["start_date"])
    except ValueError:
        raise ValueError(f"{where}: start_date is {data['start_date']!r}; expected YYYY-MM-DD") \
            from None
    horizons = data.get("horizons_years", [1, 5, 10])
    try:
        horizons = tuple(_positive_int(h, "horizons_years entry") for h in horizons)
    except (ValueError, TypeError):
        raise ValueError(f"{where}: horizons_years is {horizons!r}; expected positive whole "
                         "numbers of years such as [1, 5, 10]") from None
    growth = data.get("annual_growth", 0.0)
    if isinstance(growth, bool) or not isinstance(growth, (int, float)) or growth <= -1:
        raise ValueError(f"{where}: annual_growth is {growth!r}; expected a number > -1")
    return TimetableConfig(
        gtfs=gtfs if gtfs.is_absolute() else root / gtfs,
        route_id=str(data["route_id"]),
        direction_id=direction,
        start_date=start,
        horizons_years=horizons,
        annual_growth=float(growth),
        day_types=_day_types(data["day_types"], f"{where} day_types"),
        time_bands=_time_bands(data["time_bands"], f"{where} time_bands"),
    )


@dataclass(frozen=True)
class TimetableResult:
    """Everything the SUMO and damage stages need from the timetable of one route."""

    config: TimetableConfig
    feed: Feed
    patterns: pd.DataFrame        # service_patterns
    dwells: pd.DataFrame          # pattern_dwells
    departures: pd.DataFrame      # pattern_departures
    passes: pd.DataFrame          # passes_by_horizon, totals
    passes_by_pattern: pd.DataFrame  # passes_by_horizon, per pattern


def build_timetable(config: TimetableConfig | str | Path | Mapping[str, Any], *,
                    section: tuple[str, str] | None = None) -> TimetableResult:
    """Run the timetable stage for one route (route.toml path, parsed dict or config)."""
    cfg = config if isinstance(config, TimetableConfig) else load_timetable_config(config)
    feed = read_feed(cfg.gtfs)
    args = (feed, cfg.route_id, cfg.direction_id, cfg.start_date, cfg.day_types, cfg.time_bands)
    return TimetableResult(
        config=cfg,
        feed=feed,
        patterns=service_patterns(*args, section=section),
        dwells=pattern_dwells(*args, section=section),
        departures=pattern_departures(*args, section=section),
        passes=passes_by_horizon(feed, cfg.route_id, cfg.direction_id, cfg.start_date,
                                 cfg.horizons_years, cfg.annual_growth, section=section),
        passes_by_pattern=passes_by_horizon(
            feed, cfg.route_id, cfg.direction_id, cfg.start_date, cfg.horizons_years,
            cfg.annual_growth, section=section, day_types=cfg.day_types,
            time_bands=cfg.time_bands),
    )
