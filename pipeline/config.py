"""Route configuration (``route.toml``): read as data with tomllib, validated field by field.

Every error is a :class:`ConfigError` (a ValueError) whose message names the file, the field
(as a dotted path such as ``segments[2].cbr_class``), the allowed values and the value found.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from models.pavement import CBR_B
from models.road import ISO8608_GD0

ROUTE_NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
TIME_RE = re.compile(r"^(\d{1,2}):([0-5]\d):([0-5]\d)$")
WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")


class ConfigError(ValueError):
    """A route configuration that cannot be used; the message names file and field."""


@dataclass(frozen=True)
class Segment:
    """A pavement segment [chainage_start_m, chainage_end_m) with its structure."""

    id: str
    chainage_start_m: float
    chainage_end_m: float
    slab_thickness_m: float
    stiffness_radius_m: float
    b: float
    cbr_class: str | None
    road_class: str
    structure: str = ""

    @property
    def length_m(self) -> float:
        return self.chainage_end_m - self.chainage_start_m


@dataclass(frozen=True)
class DayType:
    name: str
    weekdays: tuple[str, ...]


@dataclass(frozen=True)
class TimeBand:
    name: str
    start_s: int
    end_s: int


@dataclass(frozen=True)
class RouteConfig:
    """A validated route configuration. Paths are absolute."""

    path: Path
    name: str
    title: str
    gtfs: Path
    route_id: str
    direction_id: int
    start_date: dt.date
    horizons_years: tuple[int, ...]
    annual_growth: float
    day_types: tuple[DayType, ...]
    time_bands: tuple[TimeBand, ...]
    sumo: dict[str, Any]
    demand: dict[tuple[str, str], float]
    road_seed: int
    road_dx_m: float
    profile_csv: Path | None
    segments: tuple[Segment, ...]
    schedule_cron: str
    schedule_timezone: str
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def route_dir(self) -> Path:
        return self.path.parent

    @property
    def length_m(self) -> float:
        return self.segments[-1].chainage_end_m

    def input_files(self) -> list[Path]:
        """Every file the assessment reads, for cache keys and provenance."""
        files = [self.path]
        if self.gtfs.is_dir():
            files += sorted(p for p in self.gtfs.iterdir() if p.is_file())
        else:
            files.append(self.gtfs)
        for key in ("nodes", "edges", "additional", "connections", "tll"):
            if self.sumo.get(key):
                files.append(self.route_dir / self.sumo[key])
        if self.profile_csv is not None:
            files.append(self.profile_csv)
        return files

    def input_hashes(self) -> dict[str, str]:
        """Relative path -> sha256 of every input file."""
        out = {}
        for p in self.input_files():
            out[str(p.relative_to(self.route_dir))] = hashlib.sha256(p.read_bytes()).hexdigest()
        return out


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, msg: str):
        raise ConfigError(f"{self.path}: field '{where}': {msg}")

    def get(self, table: dict, key: str, where: str, kind, required=True, default=None):
        full = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.fail(full, f"is missing ({kind_name(kind)} required)")
            return default
        value = table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            self.fail(full, f"must be {kind_name(kind)}, got {value!r}")
        return value


def kind_name(kind) -> str:
    return {str: "a string", int: "an integer", float: "a number", list: "a list",
            dict: "a table", bool: "true or false"}.get(kind, str(kind))


def _parse_time(r: _Reader, value: str, where: str) -> int:
    m = TIME_RE.match(value)
    if not m:
        r.fail(where, f"must be a time HH:MM:SS, got {value!r}")
    return int(m.group(1)) * 3600 + int(m.group(2)) * 60 + int(m.group(3))


def load_route(route_dir_or_file) -> RouteConfig:
    """Read and validate ``route.toml`` (a folder holding one, or the file itself).

    Raises
    ------
    ConfigError
        Naming the file and field, the allowed values and the value found.
    """
    p = Path(route_dir_or_file)
    path = (p / "route.toml") if p.is_dir() else p
    path = path.resolve()
    if not path.exists():
        raise ConfigError(f"{path}: route configuration not found (expected a route.toml)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text: {exc}") from None
    r = _Reader(path)
    base = path.parent

    route = r.get(raw, "route", "", dict)
    name = r.get(route, "name", "route", str)
    if not ROUTE_NAME_RE.match(name):
        r.fail("route.name", f"must be 1-64 letters, digits, '-' or '_', got {name!r}")
    title = r.get(route, "title", "route", str, required=False, default=name)

    tt = r.get(raw, "timetable", "", dict)
    gtfs = base / r.get(tt, "gtfs", "timetable", str)
    if not gtfs.exists():
        r.fail("timetable.gtfs", f"GTFS feed {gtfs} does not exist")
    route_id = r.get(tt, "route_id", "timetable", str)
    direction_id = r.get(tt, "direction_id", "timetable", int)
    if direction_id not in (0, 1):
        r.fail("timetable.direction_id", f"must be 0 or 1, got {direction_id!r}")
    sd = tt.get("start_date")
    if isinstance(sd, dt.date) and not isinstance(sd, dt.datetime):
        start_date = sd
    elif isinstance(sd, str):
        try:
            start_date = dt.date.fromisoformat(sd)
        except ValueError:
            r.fail("timetable.start_date", f"must be a date YYYY-MM-DD, got {sd!r}")
    else:
        r.fail("timetable.start_date", f"must be a date YYYY-MM-DD, got {sd!r}")
    horizons = r.get(tt, "horizons_years", "timetable", list, required=False, default=[1, 5, 10])
    if not horizons or any(not isinstance(h, int) or isinstance(h, bool) or h < 1 for h in horizons):
        r.fail("timetable.horizons_years", f"must be a list of whole years >= 1, got {horizons!r}")
    growth = r.get(tt, "annual_growth", "timetable", float, required=False, default=0.0)
    if not (-0.5 < growth < 1.0):
        r.fail("timetable.annual_growth", f"must be a fraction in (-0.5, 1), got {growth!r}")
    day_types = []
    for i, d in enumerate(r.get(tt, "day_types", "timetable", list)):
        w = f"timetable.day_types[{i}]"
        if not isinstance(d, dict):
            r.fail(w, f"must be a table, got {d!r}")
        dn = r.get(d, "name", w, str)
        days = r.get(d, "weekdays", w, list)
        bad = [x for x in days if x not in WEEKDAYS]
        if bad or not days:
            r.fail(f"{w}.weekdays", f"allowed values {', '.join(WEEKDAYS)}; got {days!r}")
        day_types.append(DayType(dn, tuple(days)))
    seen = [d for dtp in day_types for d in dtp.weekdays]
    if len(seen) != len(set(seen)):
        r.fail("timetable.day_types", "a weekday belongs to more than one day type")
    bands = []
    for i, b in enumerate(r.get(tt, "time_bands", "timetable", list)):
        w = f"timetable.time_bands[{i}]"
        if not isinstance(b, dict):
            r.fail(w, f"must be a table, got {b!r}")
        bn = r.get(b, "name", w, str)
        s = _parse_time(r, r.get(b, "start", w, str), f"{w}.start")
        e = _parse_time(r, r.get(b, "end", w, str), f"{w}.end")
        if e <= s:
            r.fail(f"{w}.end", f"must be after start ({b['start']}), got {b['end']!r}")
        bands.append(TimeBand(bn, s, e))
    for i, (a, b) in enumerate(zip(bands, bands[1:])):
        if b.start_s < a.end_s:
            r.fail(f"timetable.time_bands[{i + 1}].start", "bands must be in order and not overlap")

    sumo = r.get(raw, "sumo", "", dict)
    for key in ("nodes", "edges", "additional"):
        f = r.get(sumo, key, "sumo", str)
        if not (base / f).exists():
            r.fail(f"sumo.{key}", f"file {base / f} does not exist")
    edges = r.get(sumo, "route_edges", "sumo", list)
    if not edges or any(not isinstance(e, str) for e in edges):
        r.fail("sumo.route_edges", f"must be a non-empty list of SUMO edge ids, got {edges!r}")
    demand = {}
    dnames = {d.name for d in day_types}
    bnames = {b.name for b in bands}
    for i, dm in enumerate(r.get(sumo, "demand", "sumo", list, required=False, default=[])):
        w = f"sumo.demand[{i}]"
        dtn = r.get(dm, "day_type", w, str)
        bn = r.get(dm, "band", w, str)
        if dtn not in dnames:
            r.fail(f"{w}.day_type", f"allowed values {', '.join(sorted(dnames))}; got {dtn!r}")
        if bn not in bnames:
            r.fail(f"{w}.band", f"allowed values {', '.join(sorted(bnames))}; got {bn!r}")
        vph = r.get(dm, "vehicles_per_hour", w, float)
        if vph < 0:
            r.fail(f"{w}.vehicles_per_hour", f"must be >= 0, got {vph!r}")
        demand[(dtn, bn)] = vph

    road = r.get(raw, "road", "", dict, required=False, default={})
    seed = r.get(road, "seed", "road", int, required=False, default=0)
    dx = r.get(road, "dx_m", "road", float, required=False, default=0.05)
    if not (0.005 <= dx <= 0.5):
        r.fail("road.dx_m", f"must be between 0.005 and 0.5 m, got {dx!r}")
    csv = road.get("profile_csv")
    profile_csv = None
    if csv is not None:
        if not isinstance(csv, str):
            r.fail("road.profile_csv", f"must be a file name, got {csv!r}")
        profile_csv = base / csv
        if not profile_csv.exists():
            r.fail("road.profile_csv", f"file {profile_csv} does not exist")

    segs = []
    for i, s in enumerate(r.get(raw, "segments", "", list)):
        w = f"segments[{i}]"
        if not isinstance(s, dict):
            r.fail(w, f"must be a table, got {s!r}")
        sid = r.get(s, "id", w, str)
        if not ROUTE_NAME_RE.match(sid):
            r.fail(f"{w}.id", f"must be letters, digits, '-' or '_', got {sid!r}")
        a = r.get(s, "chainage_start_m", w, float)
        e = r.get(s, "chainage_end_m", w, float)
        if e <= a:
            r.fail(f"{w}.chainage_end_m", f"must exceed chainage_start_m ({a}), got {e!r}")
        h = r.get(s, "slab_thickness_m", w, float)
        if h <= 0:
            r.fail(f"{w}.slab_thickness_m", f"must be > 0 m, got {h!r}")
        rr = r.get(s, "stiffness_radius_m", w, float)
        if rr <= 0:
            r.fail(f"{w}.stiffness_radius_m", f"must be > 0 m, got {rr!r}")
        cbr = s.get("cbr_class")
        b = s.get("b")
        if cbr is None and b is None:
            r.fail(f"{w}.cbr_class", f"give cbr_class (one of {', '.join(CBR_B)}) or b")
        if cbr is not None:
            cbr = str(cbr)
            if cbr not in CBR_B:
                r.fail(f"{w}.cbr_class", f"allowed values {', '.join(CBR_B)}; got {s['cbr_class']!r}")
            if b is None:
                b = CBR_B[cbr]
        if not isinstance(b, (int, float)) or isinstance(b, bool) or b <= 0:
            r.fail(f"{w}.b", f"must be a number > 0 [1/kPa], got {b!r}")
        rc = r.get(s, "road_class", w, str)
        if rc.upper() not in ISO8608_GD0:
            r.fail(f"{w}.road_class", f"allowed values {', '.join(ISO8608_GD0)}; got {rc!r}")
        segs.append(Segment(sid, a, e, h, rr, float(b), cbr, rc.upper(),
                            str(s.get("structure", ""))))
    if not segs:
        r.fail("segments", "at least one segment is required")
    if segs[0].chainage_start_m != 0:
        r.fail("segments[0].chainage_start_m", f"must be 0, got {segs[0].chainage_start_m!r}")
    for i, (a, b) in enumerate(zip(segs, segs[1:])):
        if b.chainage_start_m != a.chainage_end_m:
            r.fail(f"segments[{i + 1}].chainage_start_m",
                   f"must equal the previous segment's end {a.chainage_end_m}, got {b.chainage_start_m!r}")
    ids = [s.id for s in segs]
    if len(ids) != len(set(ids)):
        r.fail("segments", f"segment ids must be unique, got {ids}")

    sched = r.get(raw, "schedule", "", dict, required=False, default={})
    cron = r.get(sched, "cron", "schedule", str, required=False, default="30 1 * * *")
    if len(cron.split()) != 5:
        r.fail("schedule.cron", f"must be a 5-field cron expression, got {cron!r}")
    tz = r.get(sched, "timezone", "schedule", str, required=False, default="UTC")

    return RouteConfig(
        path=path, name=name, title=title, gtfs=gtfs, route_id=route_id,
        direction_id=direction_id, start_date=start_date, horizons_years=tuple(horizons),
        annual_growth=growth, day_types=tuple(day_types), time_bands=tuple(bands), sumo=sumo,
        demand=demand, road_seed=seed, road_dx_m=dx, profile_csv=profile_csv,
        segments=tuple(segs), schedule_cron=cron, schedule_timezone=tz, raw=raw)
