"""GTFS reader: a feed (a folder or a zip) read, checked and typed, or refused by file, row, field.

Why not a GTFS library
----------------------
gtfs-kit (maintained, pandas based) pulls geopandas and shapely, counts a frequency-based trip
template once (7 trips on a weekday of transitfeed's ``good_feed`` instead of 140), and its
reader raises pandas errors rather than naming the file, row and field of a broken value.
partridge is unmaintained, transitfeed is Python 2 era, and the MobilityData validator is Java.
So this module is a small reader of its own. It reads only the eight files the timetable stage
(:mod:`pipeline.timetable`) needs (agency, stops, routes, trips, stop_times, calendar,
calendar_dates, frequencies); other GTFS files are only checked for being GTFS file names. The
specification: https://gtfs.org/documentation/schedule/reference/

Reading at agency scale
-----------------------
Every value is kept as text (no type guessing) and every row keeps its row number. Files are
parsed by ``pyarrow.csv`` into text columns (its CSV dialect is that of Python's ``csv`` module:
quotes, doubled quotes, any mix of CRLF, LF and CR); rows with a different number of cells than
the header go through ``csv`` one by one, and a file whose rows span lines (a line break inside a
quoted field), starts with a blank line or has a field over ``csv.field_size_limit()`` is read
entirely by ``csv``, so its row numbers and messages stay those of ``csv``. The checks run on
the distinct values of a column (a few thousand trip_ids or times among millions of stop_times
rows) with the same pandas expressions as for a small feed, then map back to the rows; sorting
and grouping use integer codes. A feed of 200 routes, 100 000 trips and 3 million stop_times rows
(120 MB) reads, with a year of :func:`pipeline.timetable.trips_per_date`, in a few seconds and
well under 1 GB (``bench/gtfs.py``).

Broken feeds
------------
:func:`read_feed` raises :class:`FeedError` (an :class:`models.errors.InputError`, so also a
``ValueError``) naming the file, row and field for what the specification forbids: a missing
required file or column, an empty required file, a value of the wrong format (time, date,
integer, enum), a duplicate id, a reference to an undefined id, stop times that are missing at
the ends of a trip or run backwards, a file that is not UTF-8 (UTF-16, invalid bytes, NUL
characters), a zip that is not a zip. Row numbers count the header as row 1, so row N is line N
of the file in an editor (for files without line breaks inside quoted fields). It warns with
:class:`FeedWarning` (also kept in ``Feed.warnings``) for what the specification tolerates:
unknown files or columns, a UTF-8 byte-order mark, mixed line endings, rows with missing or
extra empty cells, values with surrounding whitespace, blank rows, trips without stop_times.
``docs/gtfs_feeds.md`` lists the policy and the outcome on every transitfeed test feed.

Zip archives are read member by member in memory with :mod:`zipfile`; nothing is extracted to
disk. Members with absolute paths, ``..`` parts or drive letters are ignored with a warning;
members in subfolders are ignored (GTFS files must sit at the root of the archive).
"""

from __future__ import annotations

import csv
import functools
import io
import re
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from models.errors import InputError
from pipeline.service_day import TIME_RE, WEEKDAYS

__all__ = ["Feed", "FeedError", "FeedWarning", "as_feed", "read_feed"]

_MAX_MEMBER_BYTES = 2**31  # refuse zip members that inflate beyond 2 GiB
_MAX_LISTED_PROBLEMS = 10

# ---------------------------------------------------------------------------------------------
# Errors and warnings


class FeedError(InputError):
    """A GTFS feed that cannot be used; the message names file, row and field.

    An :class:`models.errors.InputError` (the CLI exits 2), so also a ``ValueError``.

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
_INT_RE = r"^\d+$"

# ---------------------------------------------------------------------------------------------
# Times and dates: the rules, applied to the distinct values of a column (_Table.per_value)

_TIME_ASCII = r"^(?P<h>[0-9]{1,3}):(?P<m>[0-5][0-9]):(?P<s>[0-5][0-9])$"
"""TIME_RE for ASCII digits, for pyarrow (RE2); values it misses are tried with TIME_RE itself."""


def _times_of(s: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """(seconds with NaN for empty, bad-format mask) for a text Series of GTFS times.

    A value is a time when it matches ``pipeline.service_day.TIME_RE`` (``H:MM:SS`` to
    ``HHH:MM:SS``); the ASCII matches are parsed by pyarrow, any other non-empty value is tried
    with TIME_RE (its ``\\d`` also takes non-ASCII digits, which ``int`` reads).
    """
    values = s.to_numpy(dtype=object)
    secs = np.full(len(values), np.nan)
    if not len(values):
        return secs, np.zeros(0, dtype=bool)
    ex = pc.extract_regex(pa.array(values, type=pa.string()), _TIME_ASCII)
    ok = ex.is_valid().to_numpy(zero_copy_only=False)
    if ok.any():
        h, m, sec = (pc.cast(pc.struct_field(ex, [k]), pa.float64()).to_numpy(zero_copy_only=False)
                     for k in range(3))
        secs[ok] = (h * 3600 + m * 60 + sec)[ok]
    nonempty = values != ""
    for i in np.flatnonzero(nonempty & ~ok):
        match = TIME_RE.search(values[i])
        if match:
            hh, mm, ss = (int(g) for g in match.groups())
            secs[i] = hh * 3600 + mm * 60 + ss
            ok[i] = True
    return secs, nonempty & ~ok


def _dates_of(s: pd.Series) -> tuple[pd.Series, np.ndarray]:
    """(datetime64 Series, bad mask) for a text Series of GTFS dates YYYYMMDD."""
    parsed = pd.to_datetime(s.where(s.str.fullmatch(r"\d{8}"), None), format="%Y%m%d",
                            errors="coerce")
    return parsed, parsed.isna().to_numpy()


def _int_bad(s: pd.Series, allowed: Iterable[int] | None, allow_empty: bool) -> np.ndarray:
    """Mask of the values of a text Series that are not integers (in ``allowed``)."""
    ok_fmt = s.str.fullmatch(_INT_RE).fillna(False).to_numpy(dtype=bool)
    bad = ~ok_fmt
    if allowed is not None:
        allowed = set(allowed)
        vals = pd.to_numeric(s.where(ok_fmt, None), errors="coerce")
        bad |= ok_fmt & ~vals.isin(allowed).to_numpy()
    if allow_empty:
        bad &= (s != "").to_numpy()
    return bad



# ---------------------------------------------------------------------------------------------
# Reading: sources, decoding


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



def _decode(name: str, data: bytes, report: _Report) -> bytes | None:
    """The bytes of a file checked to be UTF-8 text without NUL, BOM removed; None if not."""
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
    if data.isascii():
        return data
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        row, col = _locate(data, exc.start)
        where = f"field '{col}'" if col else ("the header" if row == 1 else "a field")
        report.error(f"{name} row {row}: {where} has byte 0x{data[exc.start]:02X}, which is not "
                     "valid UTF-8; GTFS files must be UTF-8")
        return None
    return data


# ---------------------------------------------------------------------------------------------
# Reading: tables of text columns


def _text_array(values: Sequence[str]) -> pa.ChunkedArray:
    return pa.chunked_array([pa.array(list(values), type=pa.string())])


class _Table:
    """One file of the feed: its known columns as text, and the row number of every row.

    Parameters
    ----------
    name : str
        File name (``stop_times.txt``).
    cols : dict of str to pyarrow.ChunkedArray
        Known columns (first occurrence in the header), values stripped of whitespace.
    rows : array of int
        Row number of each row in the file (header = row 1).
    header : tuple of str
        The header's column names (stripped), known or not.
    empty_file : bool
        The file has no header.

    A column is held as pyarrow text until a check asks for it; then as integer codes of its
    distinct values (:meth:`codes`; the text is dropped, ``uniq[code]`` gives it back), which
    checks read directly, through a rule applied to the distinct values (:meth:`per_value`) or
    as a pandas Series sharing the distinct str objects (:meth:`col`). Results are cached in
    ``cache``.
    """

    def __init__(self, name: str, cols: dict[str, pa.ChunkedArray], rows: np.ndarray,
                 header: tuple[str, ...], empty_file: bool = False):
        self.name = name
        self.columns = tuple(cols)
        self._text = dict(cols)
        self.rows = np.asarray(rows, dtype=np.int64)
        self.header = header
        self.empty_file = empty_file
        self.cache: dict[Any, Any] = {}

    def __len__(self) -> int:
        return len(self.rows)

    def has(self, column: str) -> bool:
        return column in self.columns

    def col(self, column: str) -> pd.Series:
        """The column as a Series of str (all empty for a column the file does not have)."""
        key = ("col", column)
        if key not in self.cache:
            idx, uniq = self.codes(column)
            self.cache[key] = pd.Series(uniq[idx], dtype=object)
        return self.cache[key]

    def codes(self, column: str) -> tuple[np.ndarray, np.ndarray]:
        """(code of each row's value, distinct values as an object array); ``uniq[code]`` is
        the column."""
        key = ("codes", column)
        if key not in self.cache:
            n = len(self)
            a = self._text.pop(column, None)
            if a is None or not n:
                idx = np.zeros(n, dtype=np.int32)
                uniq = np.array([""] if n else [], dtype=object)
            else:
                enc = [c for c in pc.dictionary_encode(a).chunks if len(c)]
                if all(c.dictionary.equals(enc[0].dictionary) for c in enc[1:]):
                    uniq_a = enc[0].dictionary
                    idx = np.concatenate([c.indices.to_numpy(zero_copy_only=False) for c in enc])
                else:  # chunks encoded against different dictionaries
                    uniq_a = pc.unique(a)
                    idx = pc.index_in(a, value_set=uniq_a).to_numpy(zero_copy_only=False)
                uniq = uniq_a.to_numpy(zero_copy_only=False).astype(object, copy=False)
                del a, enc
            self.cache[key] = (idx, uniq)
        return self.cache[key]

    def per_value(self, column: str, rule: Callable[[pd.Series], Any]) -> Any:
        """``rule`` (a function of a text Series, returning arrays or Series of its length, or a
        tuple of them) applied to the distinct values of ``column`` and spread to every row."""
        idx, uniq = self.codes(column)
        out = rule(pd.Series(uniq, dtype=object))

        def spread(v):
            if isinstance(v, pd.Series):
                return pd.Series(v.to_numpy()[idx])
            return np.asarray(v)[idx]

        return tuple(spread(v) for v in out) if isinstance(out, tuple) else spread(out)

    def value(self, column: str, i: int) -> str:
        """The value of ``column`` in row position ``i`` (empty for a missing column)."""
        if column in self._text:
            return self._text[column][int(i)].as_py()
        if column not in self.columns:
            return ""
        idx, uniq = self.codes(column)
        return uniq[idx[i]]

    def row(self, i: int) -> dict[str, Any]:
        """Row position ``i`` as a mapping column -> value, with ``"_row"`` its row number."""
        out: dict[str, Any] = {c: self.value(c, i) for c in self.columns}
        out["_row"] = int(self.rows[i])
        return out


def _empty(tab: _Table, column: str) -> np.ndarray:
    idx, uniq = tab.codes(column)
    return np.asarray(uniq == "", dtype=bool)[idx]


def _times(tab: _Table, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(seconds, bad-format mask) of a time column (:func:`_times_of`), cached."""
    key = ("times", column)
    if key not in tab.cache:
        tab.cache[key] = tab.per_value(column, _times_of)
    return tab.cache[key]


def _dates(tab: _Table, column: str) -> tuple[pd.Series, np.ndarray]:
    """(datetime64 Series, bad mask) of a date column (:func:`_dates_of`)."""
    return tab.per_value(column, _dates_of)


def _sequence(tab: _Table, distinct: bool = False) -> np.ndarray:
    """stop_sequence as numbers (checked to be integers before), of every row or (``distinct``)
    of each distinct text (``tab.codes("stop_sequence")[1]``)."""
    key = ("sequence",)
    if key not in tab.cache:
        tab.cache[key] = pd.to_numeric(pd.Series(tab.codes("stop_sequence")[1],
                                                 dtype=object)).to_numpy()
    return tab.cache[key] if distinct else tab.cache[key][tab.codes("stop_sequence")[0]]


def _stop_time_order(tab: _Table) -> tuple[np.ndarray, np.ndarray]:
    """(positions of stop_times sorted by trip_id then stop_sequence (stable), the trip code of
    each sorted row: equal codes, same trip)."""
    key = ("order",)
    if key not in tab.cache:
        idx, uniq = tab.codes("trip_id")
        rank = np.empty(len(uniq), dtype=np.int32 if len(uniq) < 2**31 else np.int64)
        rank[np.argsort(uniq, kind="stable")] = np.arange(len(uniq))  # str order, as pandas
        trip = rank[idx]
        seq_idx, _ = tab.codes("stop_sequence")
        values, seq_rank = np.unique(_sequence(tab, distinct=True), return_inverse=True)
        if len(uniq) * max(len(values), 1) < 2**62:  # one integer key, one stable sort
            sort_key = trip.astype(np.int64)
            sort_key *= len(values)
            sort_key += seq_rank.reshape(-1).astype(np.int64)[seq_idx]
            order = np.argsort(sort_key, kind="stable")
            del sort_key
        else:
            order = np.lexsort((_sequence(tab), trip))
        tab.cache[key] = (order, trip[order])
    return tab.cache[key]


def _sorted_times(tab: _Table) -> tuple[np.ndarray, np.ndarray]:
    """(arrival, departure) [s] of stop_times in :func:`_stop_time_order`; the times in file
    order are then dropped from the cache."""
    key = ("sorted_times",)
    if key not in tab.cache:
        order, _ = _stop_time_order(tab)
        tab.cache[key] = tuple(_times(tab, c)[0][order] for c in ("arrival_time",
                                                                  "departure_time"))
        for c in ("arrival_time", "departure_time"):
            tab.cache.pop(("times", c), None)
    return tab.cache[key]


# ---------------------------------------------------------------------------------------------
# Reading: CSV

_PY_WHITESPACE = ("\t\n\x0b\x0c\r\x1c\x1d\x1e\x1f \x85\xa0\u1680\u2000\u2001\u2002\u2003\u2004"
                  "\u2005\u2006\u2007\u2008\u2009\u200a\u2028\u2029\u202f\u205f\u3000")
"""The characters ``str.strip()`` removes (``str.isspace``); tests/test_gtfs_scale.py checks."""
_NOT_WHITESPACE = "\u180e\u200b\u200c\u200d\u2060\ufeff\x1b\x7f\xad\x00\x01"


@functools.cache
def _arrow_strips_like_python() -> bool:
    """Does pyarrow's utf8_trim_whitespace remove exactly the characters str.strip removes?"""
    probe = pa.array([c + "x" + c for c in _PY_WHITESPACE + _NOT_WHITESPACE])
    return pc.utf8_trim_whitespace(probe).to_pylist() == [s.strip() for s in probe.to_pylist()]


def _python_strip(a: pa.ChunkedArray) -> pa.ChunkedArray:
    """str.strip of every value (of each distinct value, spread back)."""
    uniq = pc.unique(a)
    clean = pa.array([v.strip() for v in uniq.to_pylist()], type=pa.string())
    return pa.chunked_array([clean.take(pc.index_in(a, value_set=uniq))])


def _stripper(data: bytes) -> Callable[[pa.ChunkedArray], pa.ChunkedArray]:
    """A function removing surrounding whitespace from text columns, as ``str.strip()`` does."""
    if data.isascii() and not any(b in data for b in (b"\x1c", b"\x1d", b"\x1e", b"\x1f")):
        return pc.ascii_trim_whitespace  # ASCII whitespace of str.strip but \x1c-\x1f
    if _arrow_strips_like_python():
        return pc.utf8_trim_whitespace
    return _python_strip


def _header(name: str, raw_header: list[str], report: _Report) -> tuple[list[str], list[int]]:
    """Header checks; (column names stripped, positions of the known columns kept)."""
    known = _KNOWN_COLUMNS[name]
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
    keep = [i for i, h in enumerate(header) if h in known and header.index(h) == i]
    return header, keep


def _fit_row(name: str, n: int, row_no: int, rec: list[str], report: _Report, blank: list,
             short: list, long_empty: list) -> list[str] | None:
    """A row of ``n`` cells, or None: a blank row (noted in ``blank``), a short row padded
    (``short``), extra empty cells dropped (``long_empty``), non-empty extra cells an error."""
    if not any(c.strip() for c in rec):
        blank.append(row_no)
        return None
    if len(rec) < n:
        short.append(row_no)
        return rec + [""] * (n - len(rec))
    if len(rec) > n:
        extra = [c for c in rec[n:] if c.strip()]
        if extra:
            report.error(f"{name} row {row_no}: {len(rec)} cells but the header has {n} "
                         f"columns (extra cell '{extra[0]}')")
            return None
        long_empty.append(row_no)
        return rec[:n]
    return rec


def _row_warnings(name: str, n: int, blank: Sequence[int], short: Sequence[int],
                  long_empty: Sequence[int], report: _Report) -> None:
    if len(blank):
        report.warn(f"{name}: {_n(len(blank), 'blank row')} ignored (first: row {blank[0]})")
    if len(short):
        report.warn(f"{name}: {_n(len(short), 'row')} with fewer cells than the header's {n} "
                    f"columns (first: row {short[0]}); the missing cells are read as empty")
    if len(long_empty):
        report.warn(f"{name}: {_n(len(long_empty), 'row')} with empty cells beyond the header's "
                    f"{n} columns (first: row {long_empty[0]}); ignored")


def _parse_csv(name: str, data: bytes, report: _Report) -> _Table | None:
    """A checked file (bytes, UTF-8, no BOM) as a table of text columns, or None (reported).

    pyarrow.csv parses it when its rows map one to one to lines (:func:`_arrow_records`);
    otherwise the ``csv`` module does (:func:`_parse_text`). Both give the same table, warnings
    and errors.
    """
    cr = data.count(b"\r")
    crlf = data.count(b"\r\n") if cr else 0
    lf = data.count(b"\n") - crlf
    cr -= crlf
    if sum(n > 0 for n in (crlf, lf, cr)) > 1:
        report.warn(f"{name}: mixes line endings (CRLF {crlf}, LF {lf}, CR {cr}); read anyway")
    got = _arrow_records(data, crlf + lf + cr)
    if got is None:
        return _parse_text(name, data.decode("utf-8"), report)
    raw_header, body, body_rows, ragged, empty_lines = got
    header, keep = _header(name, raw_header, report)
    n = len(header)
    blank = list(empty_lines)
    short: list[int] = []
    long_empty: list[int] = []
    kept_rows: list[int] = []
    kept_cells: list[list[str]] = []
    for row_no, rec in ragged:
        rec = _fit_row(name, n, row_no, rec, report, blank, short, long_empty)
        if rec is not None:
            kept_rows.append(row_no)
            kept_cells.append(rec)
    cols = [body.column(i) for i in range(n)]
    rows = body_rows
    if kept_rows:  # ragged rows back in file order
        rows = np.concatenate([body_rows, np.asarray(kept_rows, dtype=np.int64)])
        order = pa.array(np.argsort(rows, kind="stable"))
        rows = rows[order.to_numpy()]
        cols = [pa.chunked_array(c.chunks + [pa.array([r[i] for r in kept_cells], pa.string())],
                                 type=pa.string()).take(order) for i, c in enumerate(cols)]
    strip = _stripper(data)

    def blank_of(c: pa.ChunkedArray) -> np.ndarray:
        return pc.equal(pc.binary_length(strip(c)), 0).to_numpy(zero_copy_only=False)

    # rows whose cells are all empty or whitespace are blank rows, as in csv's reading
    cand = np.flatnonzero(blank_of(cols[0])) if len(rows) else np.zeros(0, dtype=np.int64)
    for c in cols[1:]:
        if not len(cand):
            break
        cand = cand[blank_of(c.take(pa.array(cand)))]
    if len(cand):
        blank += rows[cand].tolist()
        keep_pos = pa.array(np.flatnonzero(~np.isin(np.arange(len(rows)), cand)))
        rows = rows[keep_pos.to_numpy()]
        cols = [c.take(keep_pos) if i in keep else c for i, c in enumerate(cols)]
    blank.sort()
    _row_warnings(name, n, blank, short, long_empty, report)
    out: dict[str, pa.ChunkedArray] = {}
    stripped = 0
    for i in keep:
        raw = cols[i]
        clean = strip(raw)
        changed = int(pc.sum(pc.not_equal(pc.binary_length(clean), pc.binary_length(raw)))
                      .as_py() or 0)
        stripped += changed
        out[header[i]] = clean if changed else raw
    if stripped:
        report.warn(f"{name}: {_n(stripped, 'value')} with surrounding whitespace read without it")
    return _Table(name, out, rows, tuple(header))


def _arrow_records(data: bytes, n_terminators: int):
    """The records of a CSV file parsed by pyarrow, or None where only ``csv`` is exact.

    Returns
    -------
    None, or a tuple
        raw_header (cells of row 1), body (pyarrow Table of the rows with as many cells as the
        header, text columns), body_rows (their row numbers), ragged (row number and cells of
        each other row, parsed by ``csv``, in file order), empty_lines (row numbers of empty
        lines). None (so the ``csv`` module reads the file) for an empty file, a first line that
        is blank or not the whole header, a record spanning lines, a field longer than
        ``csv.field_size_limit()``, or any parse error.
    """
    if not data or data[:1] in (b"\n", b"\r"):
        return None
    ends = [p for p in (data.find(b"\n"), data.find(b"\r")) if p >= 0]
    first = data[:min(ends)] if ends else data
    try:
        raw_header = next(csv.reader([first.decode("utf-8")]))
    except (csv.Error, StopIteration):
        return None
    n = len(raw_header)
    if not any(c.strip() for c in raw_header):
        return None
    names = [f"c{i}" for i in range(n)]
    ragged: list[tuple[int | None, str]] = []

    def keep_ragged(row) -> str:
        ragged.append((row.number, row.text))
        return "skip"

    def read(threads: bool) -> pa.Table:
        return pacsv.read_csv(
            pa.BufferReader(data),
            read_options=pacsv.ReadOptions(column_names=names, use_threads=threads),
            parse_options=pacsv.ParseOptions(newlines_in_values=True,
                                             invalid_row_handler=keep_ragged),
            convert_options=pacsv.ConvertOptions(column_types=dict.fromkeys(names, pa.string()),
                                                 strings_can_be_null=False,
                                                 quoted_strings_can_be_null=False))

    try:
        t = read(True)
        if ragged:  # row numbers of invalid rows are known only to a single-threaded read
            ragged.clear()
            t = read(False)
    except (pa.ArrowException, ValueError):
        return None
    if t.num_rows < 1 or [t.column(i)[0].as_py() for i in range(n)] != raw_header:
        return None
    limit = csv.field_size_limit()
    quoted = b'"' in data  # only a quoted value can hold a line break
    for i in range(n):
        c = t.column(i)
        if (pc.max(pc.binary_length(c)).as_py() or 0) > limit:
            return None
        if quoted and pc.any(pc.match_substring_regex(c, r"[\r\n]")).as_py():
            return None  # csv's row numbers count records, not lines
    n_records = t.num_rows + len(ragged)  # header included; empty lines are not records
    n_lines = n_terminators + (0 if data[-1:] in (b"\n", b"\r") else 1)
    tail = 0  # line ends closing the file
    while data[len(data) - tail - 1] in (10, 13):
        tail += 1
    tail_lines = 0  # empty lines at the end
    if tail:
        end = data[-tail:]
        tail_lines = end.count(b"\n") + end.count(b"\r") - end.count(b"\r\n") - 1
    if n_records == n_lines - tail_lines:
        line_no = np.arange(1, n_records + 1, dtype=np.int64)
        empty_lines = np.arange(n_records + 1, n_lines + 1, dtype=np.int64)
    else:
        line_no, empty_lines = _line_numbers(data)
        if len(line_no) != n_records:  # a record spans lines: csv's row numbers differ
            return None
    body = t.slice(1)
    if not ragged:
        return raw_header, body, line_no[1:], [], empty_lines.tolist()
    if any(num is None or num < 2 or num > n_records for num, _ in ragged):
        return None
    rag_pos = np.array([num - 1 for num, _ in ragged], dtype=np.int64)  # record index
    is_body = np.ones(n_records, dtype=bool)
    is_body[0] = False
    is_body[rag_pos] = False
    if int(is_body.sum()) != body.num_rows:
        return None
    rag_lines = line_no[rag_pos]
    texts = [text for _, text in ragged]
    if any('"' in text for text in texts):  # parse csv's line, not pyarrow's copy of the row
        starts, _ = _lines(data)
        bounds = np.append(starts, len(data))
        texts = [data[bounds[k - 1]:bounds[k]].decode("utf-8") for k in rag_lines]
    cells = []
    try:
        for text in texts:
            cells.append(next(csv.reader(io.StringIO(text, newline=""))))
    except (csv.Error, StopIteration):
        return None
    if any("\n" in c or "\r" in c for rec in cells for c in rec):
        return None  # a record running to the end of the file inside quotes
    rag = sorted(zip(rag_lines.tolist(), cells), key=lambda x: x[0])
    return raw_header, body, line_no[is_body], rag, empty_lines.tolist()


def _lines(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) byte offsets of every line (end: where its line end starts); CRLF, LF and CR
    end lines, as in the ``csv`` module."""
    b = np.frombuffer(data, dtype=np.uint8)
    is_n = b == 10
    is_r = b == 13
    lone_r = is_r.copy()
    lone_r[:-1] &= ~is_n[1:]
    last = np.flatnonzero(is_n | lone_r)  # last byte of each line end
    del is_n, is_r, lone_r
    crlf = (b[last] == 10) & (last > 0) & (b[np.maximum(last - 1, 0)] == 13)
    starts = np.concatenate([[0], last + 1])
    ends = np.concatenate([last - crlf, [len(b)]])
    if starts[-1] == len(b):  # no line after a final line end
        starts, ends = starts[:-1], ends[:-1]
    return starts, ends


def _line_numbers(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(numbers of the non-empty lines, numbers of the empty lines)."""
    starts, ends = _lines(data)
    full = ends > starts
    return np.flatnonzero(full) + 1, np.flatnonzero(~full) + 1


def _parse_text(name: str, text: str, report: _Report) -> _Table | None:
    """The ``csv`` module's reading of a file (see :func:`_parse_csv`)."""
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        records = list(reader)
    except csv.Error as exc:
        report.error(f"{name} row {reader.line_num}: not valid CSV ({exc})")
        return None
    if not records or not any(c.strip() for c in records[0]):
        if len(records) > 1:
            report.error(f"{name} row 1: header row is empty")
            return None
        return _Table(name, {}, np.zeros(0, dtype=np.int64), (), True)
    header, keep = _header(name, records[0], report)
    n = len(header)
    rows: list[list[str]] = []
    row_numbers: list[int] = []
    short: list[int] = []
    long_empty: list[int] = []
    blank: list[int] = []
    for row_no, rec in enumerate(records[1:], start=2):
        rec = _fit_row(name, n, row_no, rec, report, blank, short, long_empty)
        if rec is not None:
            rows.append(rec)
            row_numbers.append(row_no)
    _row_warnings(name, n, blank, short, long_empty, report)
    arr = np.array(rows, dtype=object).reshape(len(rows), n) if rows else np.empty((0, n), object)
    data: dict[str, pa.ChunkedArray] = {}
    stripped = 0
    for i in keep:
        raw = pd.Series(arr[:, i], dtype=object)
        clean = raw.str.strip() if len(raw) else raw
        stripped += int((clean != raw).sum()) if len(raw) else 0
        data[header[i]] = _text_array(clean.tolist())
    if stripped:
        report.warn(f"{name}: {_n(stripped, 'value')} with surrounding whitespace read without it")
    return _Table(name, data, np.asarray(row_numbers, dtype=np.int64), tuple(header))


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
    value = tab.value(column, i)
    more = f" ({_n(len(idx) - 1, 'more row')} like this)" if len(idx) > 1 else ""
    report.error(f"{tab.name} row {tab.rows[i]}: field '{column}' is {_shown(value)}; "
                 f"expected {expected}{more}")


def _flag_row(report: _Report, tab: _Table, bad: np.ndarray | pd.Series,
              message: Callable[[dict[str, Any]], str]) -> None:
    """Report the first bad row with a message built from that row (a callable of the row)."""
    bad = np.asarray(bad, dtype=bool)
    idx = np.flatnonzero(bad)
    if not len(idx):
        return
    row = tab.row(idx[0])
    more = f" ({_n(len(idx) - 1, 'more row')} like this)" if len(idx) > 1 else ""
    report.error(f"{tab.name} row {row['_row']}: {message(row)}{more}")


def _required_values(report: _Report, tab: _Table, columns: Iterable[str]) -> None:
    for c in columns:
        if tab.has(c):
            _flag(report, tab, c, _empty(tab, c), f"a value; {c} is required")


def _unique(report: _Report, tab: _Table, columns: Sequence[str], what: str) -> None:
    cols = list(columns)
    key = np.zeros(len(tab), dtype=np.int64)
    size = 1
    for c in cols:
        idx, uniq = tab.codes(c)
        key = key * max(len(uniq), 1) + idx
        size *= max(len(uniq), 1)
    if size <= 4 * len(tab) + 2**20 and (not len(key) or np.bincount(key).max() < 2):
        return  # every key once (counted in a table of all possible keys)
    later = pd.Series(key).duplicated(keep="first").to_numpy()
    idx = np.flatnonzero(later)
    if not len(idx):
        return
    row = tab.row(idx[0])
    first_row = tab.rows[np.flatnonzero(key == key[idx[0]])[0]]
    value = ", ".join(f"{c} '{row[c]}'" for c in cols)
    more = f" ({_n(len(idx) - 1, 'more duplicate')})" if len(idx) > 1 else ""
    report.error(f"{tab.name} row {row['_row']}: {value} already appears at row {first_row}; "
                 f"{what} must be unique{more}")


def _references(report: _Report, tab: _Table, column: str, valid: set[str], target: str,
                allow_empty: bool = True) -> None:
    def bad_of(s: pd.Series) -> np.ndarray:
        bad = ~s.isin(valid)
        if allow_empty:
            bad &= s != ""
        return bad.to_numpy()

    _flag(report, tab, column, tab.per_value(column, bad_of), f"an id defined in {target}")


_INT64_MAX = 2 ** 63 - 1


def _over_int64(s: pd.Series) -> np.ndarray:
    """Mask of the integer texts of a Series too large for a 64-bit integer."""
    return np.array([bool(re.fullmatch(_INT_RE, v)) and int(v) > _INT64_MAX for v in s],
                    dtype=bool)


def _int_in(report: _Report, tab: _Table, column: str, allowed: Iterable[int] | None,
            expected: str, allow_empty: bool) -> None:
    allowed = None if allowed is None else set(allowed)
    _flag(report, tab, column, tab.per_value(column, lambda s: _int_bad(s, allowed, allow_empty)),
          expected)


def _check_agency(report: _Report, t: _Table) -> set[str]:
    _required_values(report, t, _REQUIRED_COLUMNS["agency.txt"])
    if len(t) > 1:
        if not t.has("agency_id"):
            report.error("agency.txt: column 'agency_id' is missing; it is required when the feed "
                         f"has more than one agency ({len(t)} rows)")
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
        parsed[c], bad = _dates(t, c)
        _flag(report, t, c, bad, "YYYYMMDD")
    order = (parsed["end_date"] < parsed["start_date"]).to_numpy()
    _flag_row(report, t, order, lambda r: f"end_date '{r['end_date']}' is before start_date "
              f"'{r['start_date']}'")


def _check_calendar_dates(report: _Report, t: _Table) -> None:
    _required_values(report, t, ["service_id"])
    _, bad = _dates(t, "date")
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
    _flag(report, t, "stop_sequence", t.per_value("stop_sequence", _over_int64),
          f"a non-negative integer up to {_INT64_MAX}")
    _references(report, t, "trip_id", trips, "trips.txt (trip_id)")
    _references(report, t, "stop_id", set(stops.col("stop_id")), "stops.txt (stop_id)")
    lt = dict(zip(stops.col("stop_id"), stops.col("location_type").replace("", "0")))
    station = t.per_value("stop_id", lambda s: s.map(lt).isin(["1", "2", "3"]).to_numpy())
    _flag(report, t, "stop_id", station,
          "a stop or platform (location_type 0 or 4), not a station, entrance or node")
    for c in ("arrival_time", "departure_time"):
        _, bad = _times(t, c)
        _flag(report, t, c, bad, "HH:MM:SS")
    _unique(report, t, ["trip_id", "stop_sequence"], "(trip_id, stop_sequence)")


def _check_stop_time_order(report: _Report, t: _Table) -> None:
    """Both times or neither, departure after arrival, timed ends, times not decreasing."""
    has_a = ~_empty(t, "arrival_time")
    has_d = ~_empty(t, "departure_time")
    _flag_row(report, t, has_a & ~has_d, lambda r: f"field 'departure_time' is empty but "
              f"arrival_time is '{r['arrival_time']}'; give both times or neither")
    _flag_row(report, t, has_d & ~has_a, lambda r: f"field 'arrival_time' is empty but "
              f"departure_time is '{r['departure_time']}'; give both times or neither")
    arr, _ = _times(t, "arrival_time")
    dep, _ = _times(t, "departure_time")
    _flag_row(report, t, dep < arr, lambda r: f"departure_time '{r['departure_time']}' is before "
              f"arrival_time '{r['arrival_time']}'")
    del arr, dep
    order, trip = _stop_time_order(t)  # sorted by trip_id, stop_sequence
    a, d = _sorted_times(t)
    new_trip = np.ones(len(trip), dtype=bool)
    new_trip[1:] = trip[1:] != trip[:-1]
    last = np.ones(len(trip), dtype=bool)
    last[:-1] = new_trip[1:]
    untimed = np.isnan(a) | np.isnan(d)
    ends = np.zeros(len(t), dtype=bool)
    ends[order[(new_trip | last) & untimed]] = True
    _flag_row(report, t, ends, lambda r: f"trip '{r['trip_id']}' has no arrival_time/"
              f"departure_time at stop_sequence {r['stop_sequence']}; the first and last stops of "
              "a trip must be timed")
    pos = np.flatnonzero(~untimed)  # timed stops; each compared with the previous one
    del untimed, new_trip, last, ends
    back_t = np.zeros(len(pos), dtype=bool)
    back_t[1:] = (trip[pos[1:]] == trip[pos[:-1]]) & (a[pos[1:]] < d[pos[:-1]])
    back = np.zeros(len(t), dtype=bool)
    back[order[pos[back_t]]] = True
    _flag_row(report, t, back, lambda r: f"trip '{r['trip_id']}' arrives at stop_sequence "
              f"{r['stop_sequence']} at '{r['arrival_time']}', before it left the previous timed "
              "stop; times must not decrease along stop_sequence")


def _check_frequencies(report: _Report, t: _Table, trips: set[str]) -> None:
    _required_values(report, t, ["trip_id", "start_time", "end_time", "headway_secs"])
    _references(report, t, "trip_id", trips, "trips.txt (trip_id)")
    s0, bad0 = _times(t, "start_time")
    s1, bad1 = _times(t, "end_time")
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
                       "pos": np.arange(len(t)), "row": t.rows})
    df = df.dropna().sort_values(["trip_id", "s0"], kind="stable")
    prev_end = df.groupby("trip_id", sort=False)["s1"].shift()
    prev_row = df.groupby("trip_id", sort=False)["row"].shift()
    over = (df["s0"] < prev_end).to_numpy()
    if over.any():
        i = np.flatnonzero(over)[0]
        r = t.row(df["pos"].iat[i])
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

    has_calendar = "calendar.txt" in members or "calendar_dates.txt" in members
    tables: dict[str, _Table] = {}
    for name in _REQUIRED_FILES + _OPTIONAL_FILES:
        if name not in members:
            if name in _REQUIRED_FILES:
                hint = [n for n in nested if n.rsplit("/", 1)[-1] == name]
                report.error(f"required file {name} is missing"
                             + (f" (found '{hint[0]}' in a subfolder; GTFS files must be at the "
                                "root)" if hint else ""))
            continue
        data = _decode(name, members.pop(name), report)  # the bytes are dropped once parsed
        if data is None:
            continue
        tab = _parse_csv(name, data, report)
        del data
        if tab is None:
            continue
        if tab.empty_file:
            if name in _REQUIRED_FILES:
                report.error(f"{name} is empty; expected a header row and data")
            else:
                report.warn(f"{name} is empty; ignored")
            continue
        tables[name] = tab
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
    _check_routes(report, tables["routes.txt"], agencies, len(tables["agency.txt"]))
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
    order, _ = _stop_time_order(st_t)  # by trip_id, then stop_sequence as a number (stable)
    arr, dep = _sorted_times(st_t)
    trip_code, trip_ids = st_t.codes("trip_id")
    stop_code, stop_ids = st_t.codes("stop_id")
    stop_times = pd.DataFrame({  # ids as the distinct str objects: 8 bytes a row
        "trip_id": trip_ids[trip_code[order]],
        "stop_id": stop_ids[stop_code[order]],
        "stop_sequence": pd.Series(_sequence(st_t)[order]).to_numpy(dtype=np.int64),
        "arrival_s": arr, "departure_s": dep,
    }, copy=False)  # no copy into 2-D blocks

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
            "start_s": _times(fr_t, "start_time")[0],
            "end_s": _times(fr_t, "end_time")[0],
            "headway_s": pd.to_numeric(fr_t.col("headway_secs")).to_numpy(dtype=np.int64),
            "exact_times": pd.to_numeric(fr_t.col("exact_times").replace("", "0"))
            .to_numpy(dtype=np.int64),
        })

    untimed = sorted(set(trips["trip_id"]) - set(trip_ids))
    if untimed:
        report.warn(f"trips.txt: {_n(len(untimed), 'trip')} without stop_times, not counted "
                    f"(first: '{untimed[0]}')")
    agency = df("agency.txt", ["agency_id", "agency_name", "agency_url", "agency_timezone"])
    return Feed(source, agency, stops, routes, trips, stop_times, calendar, cdates, frequencies,
                tuple(report.warnings))



def as_feed(feed_or_path: Feed | str | Path) -> Feed:
    """``feed_or_path`` itself if it is a :class:`Feed`, else :func:`read_feed` of the path."""
    return feed_or_path if isinstance(feed_or_path, Feed) else read_feed(feed_or_path)
