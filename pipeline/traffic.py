"""Traffic stage: how the virtual rail train drives in mixed traffic, simulated with SUMO.

For each service pattern (day type x time band) the train runs along the route's ``route_edges``
through background traffic at that band's demand, stops at the timetable's stops for the
timetable's dwell times, and the stage records its trajectory: time, chainage, speed,
longitudinal acceleration and SUMO edge, every simulation step.

Layers
------
- :func:`load_sumo_config` reads the ``[sumo]`` section of a route's ``route.toml`` into a frozen
  :class:`SumoConfig` (with the train's SUMO vehicle type, :class:`TrainVehicleType`).
- :func:`build_network` runs ``netconvert`` on the route's plain-XML nodes/edges (and optional
  connections/traffic-light files) into a cache folder, keyed by a hash of the inputs.
- :func:`route_geometry` gives the route length, the chainage at which each route edge starts
  and the stops (``<busStop>`` in the additional file) with their chainages.
- :func:`simulate_trip` runs one SUMO simulation through libsumo in a new worker process and
  returns the train's trajectory; :func:`simulate_patterns` runs K seeded sample trips per
  pattern (optionally several processes at a time) and writes them to Parquet.

Model
-----
- Background traffic: SUMO passenger cars (Krauss, SUMO's documented defaults) generated in
  Python from the seed as Poisson arrivals. ``vehicles_per_hour`` of ``[[sumo.demand]]`` enter
  the arterial at each of its two ends (the directional arterial flow); each cross street adds
  ``cross_street_share`` of that. Destinations follow the same weights (gravity model), routes
  are shortest paths. Traffic runs ``warmup_s`` before the train's departure window opens.
- The train (:class:`TrainVehicleType`) enters at the start of the first route edge at rest,
  at ``warmup_s + U(0, depart_window_s)`` drawn from the seed, keeps to the kerb lane (guided),
  stops at each ``<busStop>`` given a dwell (front at the platform's far end) for that dwell,
  and leaves the network at the end of the last route edge.
- Chainage is the position of the train's front [m] along ``route_edges``, from the start of
  the first edge (junction lanes included), the reference of ``route.toml`` chainages. It comes
  from SUMO's odometer, so it never decreases; the first value is about the train's length.

libsumo runs one simulation per process and is not thread-safe, so it is only ever imported in
a worker process (a plain subprocess of the same interpreter, one per trip); the calling process,
which writes Parquet, never loads it. This works from any thread and from daemonic processes
(``multiprocessing.Pool``, Dask workers), where ``multiprocessing`` children are not allowed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import hashlib
import io
import json
import math
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "TRAJECTORY_COLUMNS",
    "BusStop",
    "DemandBand",
    "RouteGeometry",
    "SumoConfig",
    "TrafficConfigError",
    "TrafficSimulationError",
    "TrainVehicleType",
    "build_network",
    "load_sumo_config",
    "route_geometry",
    "simulate_patterns",
    "simulate_trip",
    "stop_chainages",
]

#: Columns of a trajectory frame, in order.
TRAJECTORY_COLUMNS = ("time_s", "chainage_m", "speed_m_s", "accel_m_s2", "edge", "stop_id")

#: netconvert options always used; they are part of the network cache key.
NETCONVERT_OPTIONS = (
    "--no-turnarounds", "true",               # no U-turn connections at the junctions
    "--offset.disable-normalization", "true",  # keep the coordinates of the nodes file
)

TRAIN_ID = "train"
TRAIN_TYPE_ID = "art"
CAR_TYPE_ID = "car"

_SUMO_KEYS = {
    "nodes", "edges", "additional", "connections", "tll", "route_edges", "step_length_s",
    "sample_trips", "warmup_s", "depart_window_s", "max_trip_s", "cross_street_share", "train",
    "demand",
}


class TrafficConfigError(ValueError):
    """The route's SUMO inputs or the call's arguments are wrong; the message says where."""


class TrafficSimulationError(RuntimeError):
    """A SUMO run failed or the train did not complete its trip; the message says which."""


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class TrainVehicleType:
    """SUMO vehicle type of the virtual rail train (CRRC ART, three cars).

    Parameters
    ----------
    length_m : float
        Overall length [m]. 31.64 m for the three-car ART (CRRC, reported by People's Daily,
        2019-03-05, "three-carriage vehicle is 31.64 meters long").
    width_m : float
        Body width [m]. 2.65 m assumed (typical low-floor tram / ART body width); SUMO uses it
        for drawing and lateral checks only.
    mass_kg : float
        Fully loaded mass [kg], 51 t (project brief). SUMO stores it for energy/emission models;
        the Krauss car-following model does not use it.
    max_speed_m_s : float
        Top speed [m/s]; 70 km/h for ART (CRRC; People's Daily 2019-03-05).
    accel_m_s2 : float
        Maximum acceleration [m/s^2]. 1.0 m/s^2 assumed: a service value typical of low-floor
        trams and electric articulated buses (no CRRC datasheet value at hand).
    decel_m_s2 : float
        Service braking [m/s^2]. 1.2 m/s^2 assumed, typical tram service braking; SUMO plans
        stops, red lights and following with it.
    emergency_decel_m_s2 : float
        Emergency braking [m/s^2], the hard limit SUMO never exceeds. 2.5 m/s^2 assumed (rubber
        tyres on dry asphalt allow more; passengers standing are the limit).
    min_gap_m : float
        Standstill gap to the vehicle ahead [m] (SUMO default 2.5 m).
    tau_s : float
        Desired time headway [s] (SUMO default 1 s).
    sigma : float
        Krauss driver imperfection [-]; 0 because the train follows a guided path under an
        assisted-driving system, so it does not dawdle (cars use SUMO's 0.5).

    Notes
    -----
    The train uses SUMO's Krauss model with ``speedFactor`` 1 (no speed deviation), so it drives
    at exactly ``min(max_speed_m_s, lane speed)`` when free. Its trajectory therefore obeys
    ``-emergency_decel_m_s2 <= accel <= accel_m_s2`` and ``0 <= speed <= max_speed_m_s``. SUMO's
    option ``--tls.yellow.min-decel`` is set to ``decel_m_s2`` so that the train brakes for
    yellow and red lights with its service braking (SUMO's default 3 m/s^2 would let it plan
    those stops with its emergency braking); where it cannot stop with service braking it
    drives on, covered by the signal plans' all-red clearance time.
    """

    length_m: float = 31.64
    width_m: float = 2.65
    mass_kg: float = 51_000.0
    max_speed_m_s: float = 70.0 / 3.6
    accel_m_s2: float = 1.0
    decel_m_s2: float = 1.2
    emergency_decel_m_s2: float = 2.5
    min_gap_m: float = 2.5
    tau_s: float = 1.0
    sigma: float = 0.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise TrafficConfigError(f"train.{field.name} must be a finite number, got {value!r}")
            if field.name == "sigma":
                if not 0.0 <= value <= 1.0:
                    raise TrafficConfigError(f"train.sigma must be in [0, 1], got {value!r}")
            elif value <= 0:
                raise TrafficConfigError(f"train.{field.name} must be > 0, got {value!r}")
        if self.emergency_decel_m_s2 < self.decel_m_s2:
            raise TrafficConfigError(
                f"train.emergency_decel_m_s2 ({self.emergency_decel_m_s2}) must be >= "
                f"train.decel_m_s2 ({self.decel_m_s2})"
            )

    @classmethod
    def from_crrc_art(cls) -> TrainVehicleType:
        """The three-car CRRC ART, fully loaded (the defaults)."""
        return cls()

    def sumo_attributes(self) -> dict[str, str]:
        """Attributes of the SUMO ``<vType>`` element."""
        return {
            "id": TRAIN_TYPE_ID,
            "vClass": "bus",
            "carFollowModel": "Krauss",
            "length": f"{self.length_m:g}",
            "width": f"{self.width_m:g}",
            "mass": f"{self.mass_kg:g}",
            "maxSpeed": f"{self.max_speed_m_s:.6f}",
            "accel": f"{self.accel_m_s2:g}",
            "decel": f"{self.decel_m_s2:g}",
            "apparentDecel": f"{self.decel_m_s2:g}",
            "emergencyDecel": f"{self.emergency_decel_m_s2:g}",
            "minGap": f"{self.min_gap_m:g}",
            "tau": f"{self.tau_s:g}",
            "sigma": f"{self.sigma:g}",
            "speedFactor": "1",
            "speedDev": "0",
            "guiShape": "bus/flexible",
        }


#: Background car type: SUMO's documented passenger-car defaults, written out so that results
#: do not change if SUMO's built-in defaults do (sumo.dlr.de/docs/Vehicle_Type_Parameter_Defaults).
CAR_VTYPE = {
    "id": CAR_TYPE_ID, "vClass": "passenger", "carFollowModel": "Krauss", "length": "5",
    "minGap": "2.5", "accel": "2.6", "decel": "4.5", "emergencyDecel": "9", "sigma": "0.5",
    "tau": "1", "speedFactor": "normc(1,0.1,0.2,2)",
}


@dataclasses.dataclass(frozen=True)
class DemandBand:
    """Background traffic of one day type and time band.

    ``vehicles_per_hour`` [veh/h] enters the arterial at each of its two ends (the directional
    arterial flow); each cross street adds ``cross_street_share`` times that.
    """

    day_type: str
    band: str
    vehicles_per_hour: float


@dataclasses.dataclass(frozen=True)
class SumoConfig:
    """The ``[sumo]`` section of a route's ``route.toml``, paths resolved.

    Attributes
    ----------
    route_toml : Path
        The file read.
    name : str
        Route name (``[route] name``), used in cache file names.
    nodes, edges, additional : Path
        Plain-XML nodes and edges, and the additional file with the ``<busStop>`` elements.
    connections, tll : Path or None
        Optional plain-XML connections and traffic-light programs.
    route_edges : tuple of str
        SUMO edge ids the train drives, from start to end.
    step_length_s : float
        Simulation step [s].
    sample_trips : int
        Default number K of sample trips per pattern.
    warmup_s : float
        Background traffic runs this long [s] before the train's departure window opens.
    depart_window_s : float
        The train departs at ``warmup_s + U(0, depart_window_s)`` [s], drawn from the seed.
    max_trip_s : float
        A trip taking longer [s] is an error (gridlock, blocked insertion).
    cross_street_share : float
        Background flow entering from each cross street, as a fraction [-] of the flow entering
        the arterial at each of its ends (``[[sumo.demand]] vehicles_per_hour``).
    train : TrainVehicleType
        The train's SUMO vehicle type.
    demand : tuple of DemandBand
        Background demand per day type and band.
    """

    route_toml: Path
    name: str
    nodes: Path
    edges: Path
    additional: Path
    connections: Path | None
    tll: Path | None
    route_edges: tuple[str, ...]
    step_length_s: float
    sample_trips: int
    warmup_s: float
    depart_window_s: float
    max_trip_s: float
    cross_street_share: float
    train: TrainVehicleType
    demand: tuple[DemandBand, ...]

    @property
    def route_dir(self) -> Path:
        return self.route_toml.parent

    def vehicles_per_hour(self, day_type: str, band: str) -> float:
        """Background demand [veh/h] of a day type and band, from ``[[sumo.demand]]``."""
        for d in self.demand:
            if d.day_type == day_type and d.band == band:
                return d.vehicles_per_hour
        have = ", ".join(f"{d.day_type}/{d.band}" for d in self.demand) or "none"
        raise TrafficConfigError(
            f"{self.route_toml}: no [[sumo.demand]] entry for day_type={day_type!r}, "
            f"band={band!r} (entries: {have})"
        )


def _number(table: Mapping[str, Any], key: str, where: str, default: float | None = None,
            *, minimum: float | None = None, strict: bool = False) -> float:
    if key not in table:
        if default is None:
            raise TrafficConfigError(f"{where}: missing key {key!r}")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TrafficConfigError(f"{where}: {key} must be a number, got {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        op = ">" if strict else ">="
        raise TrafficConfigError(f"{where}: {key} must be {op} {minimum:g}, got {value!r}")
    return float(value)


def load_sumo_config(route: str | os.PathLike[str]) -> SumoConfig:
    """Read the ``[sumo]`` section of a route's ``route.toml``.

    Parameters
    ----------
    route : path
        The route folder (holding ``route.toml``) or the ``route.toml`` file itself.

    Returns
    -------
    SumoConfig

    Raises
    ------
    TrafficConfigError
        Missing file or key, wrong type or value, unknown key in ``[sumo]``; the message names
        the file and the key.
    """
    path = Path(route)
    toml_path = path / "route.toml" if path.is_dir() else path
    if not toml_path.is_file():
        raise TrafficConfigError(f"route config not found: {toml_path}")
    try:
        doc = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise TrafficConfigError(f"{toml_path}: not valid TOML: {exc}") from exc
    sumo = doc.get("sumo")
    where = f"{toml_path} [sumo]"
    if not isinstance(sumo, dict):
        raise TrafficConfigError(f"{toml_path}: missing [sumo] section")
    unknown = sorted(set(sumo) - _SUMO_KEYS)
    if unknown:
        raise TrafficConfigError(
            f"{where}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(_SUMO_KEYS))})"
        )
    base = toml_path.parent

    def file_key(key: str, required: bool) -> Path | None:
        if key not in sumo:
            if required:
                raise TrafficConfigError(f"{where}: missing key {key!r} (a path relative to {base})")
            return None
        value = sumo[key]
        if not isinstance(value, str) or not value:
            raise TrafficConfigError(f"{where}: {key} must be a file path, got {value!r}")
        file = (base / value).resolve()
        if not file.is_file():
            raise TrafficConfigError(f"{where}: {key} = {value!r}: file not found: {file}")
        return file

    edges = sumo.get("route_edges")
    if (not isinstance(edges, list) or not edges
            or not all(isinstance(e, str) and e for e in edges)):
        raise TrafficConfigError(
            f"{where}: route_edges must be a non-empty list of SUMO edge ids, got {edges!r}"
        )
    sample_trips = sumo.get("sample_trips", 1)
    if isinstance(sample_trips, bool) or not isinstance(sample_trips, int) or sample_trips < 1:
        raise TrafficConfigError(f"{where}: sample_trips must be an integer >= 1, got {sample_trips!r}")

    train_table = sumo.get("train", {})
    if not isinstance(train_table, dict):
        raise TrafficConfigError(f"{where}: train must be a table, got {train_table!r}")
    allowed = {f.name for f in dataclasses.fields(TrainVehicleType)}
    bad = sorted(set(train_table) - allowed)
    if bad:
        raise TrafficConfigError(
            f"{toml_path} [sumo.train]: unknown key(s) {', '.join(bad)} (allowed: {', '.join(sorted(allowed))})"
        )
    try:
        train = TrainVehicleType(**{k: train_table[k] for k in train_table})
    except TrafficConfigError as exc:  # the dataclass names the field; say which file
        raise TrafficConfigError(f"{where}: {exc}") from None

    demand_rows = sumo.get("demand", [])
    if not isinstance(demand_rows, list):
        raise TrafficConfigError(f"{where}: demand must be an array of tables [[sumo.demand]]")
    demand = []
    seen: set[tuple[str, str]] = set()
    for i, row in enumerate(demand_rows):
        w = f"{toml_path} [[sumo.demand]] entry {i + 1}"
        if not isinstance(row, dict):
            raise TrafficConfigError(f"{w}: must be a table")
        day_type, band = row.get("day_type"), row.get("band")
        if not isinstance(day_type, str) or not isinstance(band, str):
            raise TrafficConfigError(f"{w}: day_type and band must be strings, got {day_type!r}, {band!r}")
        if (day_type, band) in seen:
            raise TrafficConfigError(f"{w}: duplicate entry for {day_type}/{band}")
        seen.add((day_type, band))
        vph = _number(row, "vehicles_per_hour", w, minimum=0.0)
        demand.append(DemandBand(day_type, band, vph))

    share = _number(sumo, "cross_street_share", where, 0.1, minimum=0.0)
    route_name = doc.get("route", {}).get("name", base.name) if isinstance(doc.get("route"), dict) else base.name
    return SumoConfig(
        route_toml=toml_path.resolve(),
        name=str(route_name),
        nodes=file_key("nodes", True),
        edges=file_key("edges", True),
        additional=file_key("additional", True),
        connections=file_key("connections", False),
        tll=file_key("tll", False),
        route_edges=tuple(edges),
        step_length_s=_number(sumo, "step_length_s", where, 0.5, minimum=0.0, strict=True),
        sample_trips=sample_trips,
        warmup_s=_number(sumo, "warmup_s", where, 300.0, minimum=0.0),
        depart_window_s=_number(sumo, "depart_window_s", where, 90.0, minimum=0.0),
        max_trip_s=_number(sumo, "max_trip_s", where, 1800.0, minimum=0.0, strict=True),
        cross_street_share=share,
        train=train,
        demand=tuple(demand),
    )


def _as_config(route: str | os.PathLike[str] | SumoConfig) -> SumoConfig:
    return route if isinstance(route, SumoConfig) else load_sumo_config(route)


# --------------------------------------------------------------------------------------------
# Network
# --------------------------------------------------------------------------------------------


def _sumo_binary(name: str) -> str:
    try:  # the eclipse-sumo wheel sets SUMO_HOME on import: SUMO then validates XML inputs
        import sumo  # noqa: F401
    except ImportError:  # SUMO installed otherwise; sumolib looks in SUMO_HOME and PATH
        pass
    import sumolib  # pure Python; does not load libsumo

    binary = sumolib.checkBinary(name)
    if not (Path(binary).is_file() or shutil.which(binary)):
        raise TrafficSimulationError(
            f"SUMO binary {name!r} not found (looked for {binary}); install eclipse-sumo "
            "or set SUMO_HOME"
        )
    return binary


def _sumo_version() -> str:
    try:
        return metadata.version("eclipse-sumo")
    except metadata.PackageNotFoundError:  # SUMO from the OS: ask the binary
        out = subprocess.run([_sumo_binary("netconvert"), "--version"], capture_output=True, text=True)
        return out.stdout.splitlines()[0] if out.stdout else "unknown"


def _default_cache_dir() -> Path:
    return Path(tempfile.gettempdir()) / "trackwear-sumo-cache"


def _network_inputs(cfg: SumoConfig) -> list[tuple[str, Path]]:
    items = [("--node-files", cfg.nodes), ("--edge-files", cfg.edges)]
    if cfg.connections is not None:
        items.append(("--connection-files", cfg.connections))
    if cfg.tll is not None:
        items.append(("--tllogic-files", cfg.tll))
    return items


def build_network(route: str | os.PathLike[str] | SumoConfig,
                  cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """Build the route's SUMO network with netconvert, or reuse the cached build.

    Parameters
    ----------
    route : path or SumoConfig
        Route folder, its ``route.toml``, or a loaded config.
    cache_dir : path, optional
        Folder for built networks (default: ``<tempdir>/trackwear-sumo-cache``). The file name
        carries a hash of the input files' bytes, the netconvert options and the SUMO version,
        so a changed input builds a new network. Written atomically (temp file, then rename).

    Returns
    -------
    Path
        The ``.net.xml`` file.

    Raises
    ------
    TrafficConfigError
        netconvert rejected the inputs; the message names the input files and quotes
        netconvert's errors, which name the offending node or edge id.
    """
    cfg = _as_config(route)
    cache = Path(cache_dir) if cache_dir is not None else _default_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    inputs = _network_inputs(cfg)
    h = hashlib.sha256()
    h.update(_sumo_version().encode())
    h.update("\0".join(NETCONVERT_OPTIONS).encode())
    for option, file in inputs:
        h.update(option.encode() + b"\0" + file.read_bytes() + b"\0")
    target = cache / f"{cfg.name}-{h.hexdigest()[:16]}.net.xml"
    if target.is_file():
        return target
    fd, tmp_name = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp.net.xml", dir=cache)
    os.close(fd)
    tmp = Path(tmp_name)
    cmd = [_sumo_binary("netconvert")]
    for option, file in inputs:
        cmd += [option, str(file)]
    cmd += [*NETCONVERT_OPTIONS, "--output-file", str(tmp)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cache)
        if proc.returncode != 0:
            lines = [ln.strip() for ln in (proc.stderr + "\n" + proc.stdout).splitlines()
                     if ln.strip() and not ln.startswith(("Warning", "Quitting"))]
            detail = "\n  ".join(lines[:20])
            files = ", ".join(str(f) for _, f in inputs)
            raise TrafficConfigError(
                f"netconvert failed (exit {proc.returncode}) building the network of route "
                f"{cfg.name!r} from {files}:\n  {detail}"
            )
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target


@dataclasses.dataclass(frozen=True)
class BusStop:
    """A ``<busStop>`` on the route; positions are chainages [m] along the route."""

    stop_id: str
    edge: str
    lane: str
    start_m: float
    end_m: float

    @property
    def chainage_m(self) -> float:
        """Centre of the platform [m]."""
        return 0.5 * (self.start_m + self.end_m)


@dataclasses.dataclass(frozen=True)
class RouteGeometry:
    """Chainage frame of the route.

    Attributes
    ----------
    route_edges : tuple of str
        Edge ids in driving order.
    length_m : float
        Route length [m]: lanes of the route edges plus the junction lanes between them.
    edge_start_m : dict
        Chainage [m] at which each route edge, and each internal (junction) lane on the
        route, begins.
    stops : dict
        ``stop_id -> BusStop`` in route order, for every ``<busStop>`` in the additional file.
    """

    route_edges: tuple[str, ...]
    length_m: float
    edge_start_m: dict[str, float]
    stops: dict[str, BusStop]


@lru_cache(maxsize=8)
def _read_net(net_file: str):
    import sumolib

    return sumolib.net.readNet(net_file, withInternal=True)


def _read_bus_stops(additional: Path) -> list[dict[str, Any]]:
    try:
        root = ET.parse(additional).getroot()
    except ET.ParseError as exc:
        raise TrafficConfigError(f"{additional}: not valid XML: {exc}") from exc
    stops = []
    for el in root.iter("busStop"):
        sid, lane = el.get("id"), el.get("lane")
        if not sid or not lane:
            raise TrafficConfigError(f"{additional}: a <busStop> lacks 'id' or 'lane': {ET.tostring(el, 'unicode').strip()}")
        try:
            start = float(el.get("startPos", "0"))
            end = float(el.get("endPos", "nan"))
        except ValueError as exc:
            raise TrafficConfigError(f"{additional}: busStop {sid!r}: startPos/endPos must be numbers") from exc
        stops.append({"id": sid, "lane": lane, "start": start, "end": end})
    ids = [s["id"] for s in stops]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise TrafficConfigError(f"{additional}: duplicate busStop id(s) {', '.join(dup)}")
    return stops


def _unknown(kind: str, value: str, known: Iterable[str], where: str, source: str) -> TrafficConfigError:
    known = sorted(known)
    close = difflib.get_close_matches(value, known, n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    listing = ", ".join(known[:20]) + (" ..." if len(known) > 20 else "")
    return TrafficConfigError(
        f"{where}: unknown {kind} {value!r}: not in {source} (there: {listing}){hint}"
    )


def _geometry(cfg: SumoConfig, net_file: Path) -> RouteGeometry:
    net = _read_net(str(net_file))
    where = f"{cfg.route_toml} [sumo] route_edges"
    normal = [e.getID() for e in net.getEdges(withInternal=False)]
    for edge_id in cfg.route_edges:
        if not net.hasEdge(edge_id) or net.getEdge(edge_id).getFunction() == "internal":
            raise _unknown("edge", edge_id, normal, where, f"the network built from {cfg.edges}")
    starts: dict[str, float] = {}
    pos = 0.0
    lane_index = 0  # the train keeps to the kerb lane
    for i, edge_id in enumerate(cfg.route_edges):
        edge = net.getEdge(edge_id)
        if edge_id in starts:
            raise TrafficConfigError(f"{where}: edge {edge_id!r} appears twice; the route must not loop")
        starts[edge_id] = pos
        lane = edge.getLane(min(lane_index, edge.getLaneNumber() - 1))
        pos += lane.getLength()
        if i + 1 == len(cfg.route_edges):
            break
        nxt = net.getEdge(cfg.route_edges[i + 1])
        conns = edge.getConnections(nxt)
        if not conns:
            raise TrafficConfigError(
                f"{where}: no connection from edge {edge_id!r} to the next edge {nxt.getID()!r} "
                f"(at junction {edge.getToNode().getID()!r}); consecutive route edges must be connected"
            )
        conn = next((c for c in conns if c.getFromLane().getIndex() == lane.getIndex()), conns[0])
        via = conn.getViaLaneID()
        guard = 0
        while via and guard < 10:
            via_lane = net.getLane(via)
            starts.setdefault(via_lane.getEdge().getID(), pos)
            pos += via_lane.getLength()
            outs = [c for c in via_lane.getOutgoing() if c.getViaLaneID()]
            via = outs[0].getViaLaneID() if outs else ""
            guard += 1

    stops = []
    for s in _read_bus_stops(cfg.additional):
        lane_id = s["lane"]
        edge_id = lane_id.rsplit("_", 1)[0]
        if edge_id not in starts or edge_id.startswith(":"):
            raise TrafficConfigError(
                f"{cfg.additional}: busStop {s['id']!r} is on lane {lane_id!r} of edge {edge_id!r}, "
                f"which is not in route_edges ({', '.join(cfg.route_edges)})"
            )
        edge = net.getEdge(edge_id)
        idx = lane_id.rsplit("_", 1)[1]
        if idx != "0":
            raise TrafficConfigError(
                f"{cfg.additional}: busStop {s['id']!r} is on lane {lane_id!r}; the train keeps to "
                f"the kerb lane, so stops must be on lane index 0 ({edge_id}_0)"
            )
        length = edge.getLane(0).getLength()
        end = length if math.isnan(s["end"]) else s["end"]
        if not 0.0 <= s["start"] < end <= length + 1e-6:
            raise TrafficConfigError(
                f"{cfg.additional}: busStop {s['id']!r}: need 0 <= startPos < endPos <= lane length "
                f"{length:.2f} m of {lane_id}, got startPos={s['start']}, endPos={end}"
            )
        if end - s["start"] < cfg.train.length_m:
            raise TrafficConfigError(
                f"{cfg.additional}: busStop {s['id']!r} is {end - s['start']:.2f} m long, shorter "
                f"than the train ({cfg.train.length_m} m)"
            )
        stops.append(BusStop(s["id"], edge_id, lane_id, starts[edge_id] + s["start"], starts[edge_id] + end))
    stops.sort(key=lambda b: b.start_m)
    return RouteGeometry(cfg.route_edges, pos, starts, {b.stop_id: b for b in stops})


def route_geometry(route: str | os.PathLike[str] | SumoConfig,
                   cache_dir: str | os.PathLike[str] | None = None) -> RouteGeometry:
    """Route length, edge start chainages and stops of a route (builds the network if needed).

    Raises
    ------
    TrafficConfigError
        Unknown or unconnected edge in ``route_edges``; a ``<busStop>`` off the route, off the
        kerb lane, outside its lane or shorter than the train.
    """
    cfg = _as_config(route)
    return _geometry(cfg, build_network(cfg, cache_dir))


def stop_chainages(route: str | os.PathLike[str] | SumoConfig,
                   cache_dir: str | os.PathLike[str] | None = None) -> dict[str, float]:
    """``stop_id -> chainage [m]`` of each stop's platform centre, in route order."""
    return {k: s.chainage_m for k, s in route_geometry(route, cache_dir).stops.items()}


# --------------------------------------------------------------------------------------------
# Background demand
# --------------------------------------------------------------------------------------------


def _od_table(cfg: SumoConfig, net_file: Path) -> tuple[tuple[float, tuple[str, ...]], ...]:
    """Background routes and their hourly rates per unit of ``vehicles_per_hour``.

    Vehicles enter on the edges leaving fringe nodes (nodes with one neighbour) and leave on
    the edges reaching them. The fringe nodes at the two ends of the route weigh 1, the others
    (cross streets) ``cross_street_share``; a fringe node emits ``weight x vehicles_per_hour``
    vehicles per hour. A destination is drawn among the other fringe nodes with the same
    weights (a gravity model), and the vehicle takes the shortest path.

    Returns
    -------
    tuple of (rate, edges)
        ``rate`` [-] times ``vehicles_per_hour`` is the route's flow [veh/h].
    """
    net = _read_net(str(net_file))
    first = net.getEdge(cfg.route_edges[0]).getFromNode().getID()
    last = net.getEdge(cfg.route_edges[-1]).getToNode().getID()
    fringe: dict[str, tuple[list[Any], list[Any]]] = {}
    for node in net.getNodes():
        neighbours = {e.getFromNode().getID() for e in node.getIncoming()}
        neighbours |= {e.getToNode().getID() for e in node.getOutgoing()}
        neighbours.discard(node.getID())
        if len(neighbours) == 1:
            fringe[node.getID()] = (
                [e for e in node.getOutgoing() if e.getFunction() != "internal"],
                [e for e in node.getIncoming() if e.getFunction() != "internal"],
            )
    weight = {n: 1.0 if n in (first, last) else cfg.cross_street_share for n in fringe}
    table = []
    for o in sorted(fringe):
        dests = [d for d in sorted(fringe) if d != o and fringe[d][1] and weight[d] > 0]
        total = sum(weight[d] for d in dests)
        if weight[o] <= 0 or total <= 0:
            continue
        for entry in fringe[o][0]:
            for d in dests:
                for exit_edge in fringe[d][1]:
                    path, _ = net.getShortestPath(entry, exit_edge)
                    if path:
                        rate = (weight[o] / len(fringe[o][0])
                                * weight[d] / total / len(fringe[d][1]))
                        table.append((rate, tuple(e.getID() for e in path)))
    if not table:
        raise TrafficConfigError(
            f"{cfg.edges}: no background routes between the network's fringe edges"
        )
    return tuple(table)


def _background_vehicles(od: Sequence[tuple[float, tuple[str, ...]]], vehicles_per_hour: float,
                         horizon_s: float, rng: np.random.Generator) -> list[tuple[float, int]]:
    """Poisson arrivals over ``[0, horizon_s)``: (depart [s], route index), by depart."""
    rates = np.array([r for r, _ in od]) * vehicles_per_hour / 3600.0
    if rates.sum() <= 0:
        return []
    n = int(rng.poisson(rates.sum() * horizon_s))
    departs = np.sort(rng.uniform(0.0, horizon_s, size=n))
    routes = rng.choice(len(od), size=n, p=rates / rates.sum())
    return list(zip(departs.tolist(), routes.tolist()))


def _routes_xml(cfg: SumoConfig, od, vehicles, train_depart_s: float,
                served: Sequence[tuple[str, float]]) -> str:
    root = ET.Element("routes")
    ET.SubElement(root, "vType", CAR_VTYPE)
    ET.SubElement(root, "vType", cfg.train.sumo_attributes())
    for i, (_, edges) in enumerate(od):
        ET.SubElement(root, "route", id=f"bg{i}", edges=" ".join(edges))
    train_written = False

    def add_train() -> None:
        veh = ET.SubElement(root, "vehicle", id=TRAIN_ID, type=TRAIN_TYPE_ID,
                            depart=f"{train_depart_s:.2f}", departLane="0", departPos="base",
                            departSpeed="0", arrivalPos="max")
        ET.SubElement(veh, "route", edges=" ".join(cfg.route_edges))
        for stop_id, dwell in served:
            ET.SubElement(veh, "stop", busStop=stop_id, duration=f"{dwell:.3f}")

    for k, (depart, route_index) in enumerate(vehicles):
        if not train_written and depart >= train_depart_s:
            add_train()
            train_written = True
        ET.SubElement(root, "vehicle", id=f"c{k}", type=CAR_TYPE_ID, route=f"bg{route_index}",
                      depart=f"{depart:.2f}", departLane="best", departSpeed="max")
    if not train_written:
        add_train()
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _TripSpec:
    """Everything a worker process needs for one trip (picklable, no open handles)."""

    cfg: SumoConfig
    net_file: Path
    od: tuple[tuple[float, tuple[str, ...]], ...]
    served: tuple[tuple[str, float], ...]
    pattern: str
    vehicles_per_hour: float
    seed: int


def _check_dwell(cfg: SumoConfig, geometry: RouteGeometry, dwell_s: Mapping[str, float],
                 pattern: str) -> tuple[tuple[str, float], ...]:
    if not isinstance(dwell_s, Mapping):
        raise TrafficConfigError(f"pattern {pattern!r}: dwell_s must be a mapping stop_id -> seconds")
    for stop_id, dwell in dwell_s.items():
        if stop_id not in geometry.stops:
            raise _unknown("stop_id", str(stop_id), geometry.stops, f"pattern {pattern!r} dwell_s",
                           f"the <busStop> ids of {cfg.additional}")
        if isinstance(dwell, bool) or not isinstance(dwell, int | float | np.number) \
                or not math.isfinite(dwell) or dwell < 0:
            raise TrafficConfigError(
                f"pattern {pattern!r} dwell_s[{stop_id!r}] must be a finite number of seconds >= 0, got {dwell!r}"
            )
    return tuple((s, float(dwell_s[s])) for s in geometry.stops if s in dwell_s)


def _prepare(route, pattern: str, vehicles_per_hour: float, dwell_s: Mapping[str, float],
             seed: int, cache_dir) -> _TripSpec:
    cfg = _as_config(route)
    if isinstance(vehicles_per_hour, bool) or not isinstance(vehicles_per_hour, int | float | np.number) \
            or not math.isfinite(vehicles_per_hour) or vehicles_per_hour < 0:
        raise TrafficConfigError(
            f"pattern {pattern!r}: vehicles_per_hour must be a finite number >= 0, got {vehicles_per_hour!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise TrafficConfigError(f"pattern {pattern!r}: seed must be an integer >= 0, got {seed!r}")
    net_file = build_network(cfg, cache_dir)
    geometry = _geometry(cfg, net_file)
    served = _check_dwell(cfg, geometry, dwell_s, pattern)
    return _TripSpec(cfg, net_file, _od_table(cfg, net_file), served, str(pattern),
                     float(vehicles_per_hour), int(seed))


def _error_lines(log: Path) -> str:
    """SUMO's "Error: ..." messages from its captured stderr (they name file, element and id)."""
    if not log.is_file():
        return ""
    text = log.read_text(errors="replace")
    errors = re.findall(r"Error: .*", text) or [ln.strip() for ln in text.splitlines() if ln.strip()][-5:]
    return "\n  ".join(dict.fromkeys(errors))


@contextlib.contextmanager
def _stderr_to(path: Path):
    """Send this process's file descriptor 2 (where SUMO's C++ code writes) to ``path``."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(path, "wb") as f:
        os.dup2(f.fileno(), 2)
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


def _run_trip(spec: _TripSpec) -> dict[str, np.ndarray]:
    """Run one SUMO simulation in this process (the worker) and record the train."""
    with contextlib.redirect_stdout(io.StringIO()):
        # Only ever imported in the worker. Silences libsumo's import-time note that pyarrow's
        # version differs from its vendored libarrow: this process does not use pyarrow, and
        # the test suite checks Parquet in a process that imported libsumo (platform.md).
        import libsumo

    cfg = spec.cfg
    what = f"pattern {spec.pattern!r}, seed {spec.seed}"
    train_rng = np.random.default_rng([spec.seed, 0])
    traffic_rng = np.random.default_rng([spec.seed, 1])
    depart = cfg.warmup_s + float(train_rng.uniform(0.0, cfg.depart_window_s))
    horizon = depart + cfg.max_trip_s
    vehicles = _background_vehicles(spec.od, spec.vehicles_per_hour, horizon, traffic_rng)

    with tempfile.TemporaryDirectory(prefix="trackwear-sumo-") as tmp:
        rou = Path(tmp) / "trip.rou.xml"
        rou.write_text(_routes_xml(cfg, spec.od, vehicles, depart, spec.served), encoding="utf-8")
        log = Path(tmp) / "sumo-stderr.log"
        args = [
            _sumo_binary("sumo"), "--net-file", str(spec.net_file),
            "--additional-files", str(cfg.additional), "--route-files", str(rou),
            "--step-length", f"{cfg.step_length_s:g}", "--seed", str(spec.seed % 2**31),
            # the insertion check fires at horizon, the trip check max_trip_s after insertion
            "--begin", "0", "--end", f"{horizon + cfg.max_trip_s + 60:.1f}",
            "--tls.yellow.min-decel", f"{cfg.train.decel_m_s2:g}",
            "--time-to-teleport", "300", "--collision.action", "warn",
            "--no-step-log", "true", "--no-warnings", "true", "--verbose", "false",
            "--duration-log.disable", "true",
        ]
        with _stderr_to(log):
            try:
                libsumo.start(args)
            except Exception as exc:  # libsumo.TraCIException says only "Process Error"
                with contextlib.suppress(Exception):
                    libsumo.close()
                failure = TrafficSimulationError(
                    f"SUMO could not start ({what}; net {spec.net_file}, additional "
                    f"{cfg.additional}):\n  {exc}"
                )
            else:
                failure = None
                try:
                    rows, t0 = _drive(libsumo, spec, horizon, what)
                except libsumo.TraCIException as exc:
                    failure = TrafficSimulationError(f"SUMO failed ({what}): {exc}")
                finally:
                    with contextlib.suppress(Exception):  # already failing or closed
                        libsumo.close()
        if failure is not None:
            detail = _error_lines(log)
            if detail:
                failure = TrafficSimulationError(f"{failure.args[0]}\n  {detail}")
            raise failure
    cols = list(zip(*rows))
    out = {name: np.asarray(col, dtype=float) for name, col in zip(TRAJECTORY_COLUMNS[:4], cols[:4])}
    out["edge"] = np.asarray(cols[4], dtype=object)
    out["stop_id"] = np.asarray(cols[5], dtype=object)
    out["_depart_s"] = np.asarray([depart])
    out["_insert_s"] = np.asarray([t0])
    return out


def _drive(libsumo, spec: _TripSpec, horizon: float, what: str):
    """Step the started simulation until the train leaves the route; one row per step."""
    cfg, v, sim = spec.cfg, libsumo.vehicle, libsumo.simulation
    rows: list[tuple[float, float, float, float, str, str]] = []
    t0 = odo0 = pos0 = None
    while True:
        libsumo.simulationStep()
        now = sim.getTime()
        if TRAIN_ID in sim.getStartingTeleportIDList():
            at = rows[-1][1] if rows else 0.0
            raise TrafficSimulationError(
                f"the train was teleported by SUMO near chainage {at:.0f} m ({what}, "
                f"{spec.vehicles_per_hour:g} veh/h): it was stuck for 300 s (gridlock); "
                "lower the demand or check the junction design"
            )
        if TRAIN_ID in sim.getArrivedIDList():
            return rows, t0
        if t0 is None:
            if TRAIN_ID not in sim.getDepartedIDList():
                if now > horizon:
                    raise TrafficSimulationError(
                        f"the train could not enter the network on edge {cfg.route_edges[0]!r} "
                        f"within {cfg.max_trip_s:g} s ({what}): its entry lane stays blocked"
                    )
                continue
            t0, odo0, pos0 = now, v.getDistance(TRAIN_ID), v.getLanePosition(TRAIN_ID)
            v.setLaneChangeMode(TRAIN_ID, 0)  # guided: keeps to its (kerb) lane
        elif now - t0 > cfg.max_trip_s:
            raise TrafficSimulationError(
                f"the train did not reach the end of the route within max_trip_s = "
                f"{cfg.max_trip_s:g} s ({what}); last at chainage {rows[-1][1]:.0f} m on "
                f"edge {rows[-1][4]!r}"
            )
        stop_id = ""
        if v.isAtBusStop(TRAIN_ID):
            stops = v.getStops(TRAIN_ID, 1)
            stop_id = stops[0].stoppingPlaceID if stops else ""
        rows.append((
            now - t0,
            pos0 + v.getDistance(TRAIN_ID) - odo0,  # odometer: never decreases
            v.getSpeed(TRAIN_ID),
            v.getAcceleration(TRAIN_ID),
            v.getRoadID(TRAIN_ID),
            stop_id,
        ))


def _frame(arrays: Mapping[str, np.ndarray]) -> pd.DataFrame:
    df = pd.DataFrame({c: arrays[c] for c in TRAJECTORY_COLUMNS})
    df["edge"] = df["edge"].astype(str)
    df["stop_id"] = df["stop_id"].astype(str)
    return df


_WORKER_CODE = "import sys, json; sys.path[:0] = json.loads(sys.argv[1]); " \
    "from pipeline.traffic import _worker_main; _worker_main(sys.argv[2], sys.argv[3])"


def _worker_main(spec_file: str, result_file: str) -> None:
    """Entry point of the worker process: one trip, result or error pickled to a file."""
    with open(spec_file, "rb") as f:
        spec = pickle.load(f)
    try:
        result: dict[str, Any] = {"ok": _run_trip(spec)}
    except TrafficConfigError as exc:
        result = {"error": "config", "message": str(exc)}
    except TrafficSimulationError as exc:
        result = {"error": "simulation", "message": str(exc)}
    with open(result_file, "wb") as f:
        pickle.dump(result, f, protocol=pickle.HIGHEST_PROTOCOL)


def _run_in_worker(spec: _TripSpec) -> dict[str, np.ndarray]:
    """Run :func:`_run_trip` in a new Python process and return its arrays.

    A plain subprocess of this interpreter rather than ``multiprocessing``: it also works from
    daemonic processes (``multiprocessing.Pool`` and Dask workers may not have children), from
    any thread, and does not re-import the caller's ``__main__``. Every trip gets a fresh
    process, so libsumo never runs two simulations in one process.
    """
    what = f"pattern {spec.pattern!r}, seed {spec.seed}"
    with tempfile.TemporaryDirectory(prefix="trackwear-trip-") as tmp:
        spec_file, result_file = Path(tmp) / "spec.pkl", Path(tmp) / "result.pkl"
        spec_file.write_bytes(pickle.dumps(spec, protocol=pickle.HIGHEST_PROTOCOL))
        paths = [os.path.abspath(p) for p in sys.path if p]  # the child imports as we do
        proc = subprocess.run(
            [sys.executable, "-c", _WORKER_CODE, json.dumps(paths), str(spec_file), str(result_file)],
            capture_output=True, text=True,
        )
        if not result_file.is_file():
            tail = "\n  ".join((proc.stderr or proc.stdout).strip().splitlines()[-10:])
            raise TrafficSimulationError(
                f"the SUMO worker process failed ({what}, exit code {proc.returncode}):\n  {tail}"
            )
        result = pickle.loads(result_file.read_bytes())
    if "ok" in result:
        return result["ok"]
    cls = TrafficConfigError if result["error"] == "config" else TrafficSimulationError
    raise cls(result["message"])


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
        simulation [s] (later than planned if its entry lane was occupied).

    Raises
    ------
    TrafficConfigError
        Bad config or arguments (unknown edge or stop id, netconvert failure, ...).
    TrafficSimulationError
        SUMO failed, or the train was stuck, teleported or not inserted.
    """
    spec = _prepare(route, pattern, vehicles_per_hour, dwell_s, seed, cache_dir)
    arrays = _run_in_worker(spec)
    df = _frame(arrays)
    df.attrs.update(pattern=str(pattern), day_type=day_type, band=band, seed=int(seed),
                    vehicles_per_hour=float(vehicles_per_hour),
                    depart_s=float(arrays["_depart_s"][0]),
                    insert_s=float(arrays["_insert_s"][0]))
    return df


_PATTERN_KEYS = {"pattern", "day_type", "band", "dwell_s", "vehicles_per_hour"}


def simulate_patterns(route: str | os.PathLike[str] | SumoConfig,
                      patterns: Sequence[Mapping[str, Any]], sample_trips: int | None = None,
                      base_seed: int = 0, out_dir: str | os.PathLike[str] | None = None,
                      processes: int = 1,
                      cache_dir: str | os.PathLike[str] | None = None) -> pd.DataFrame:
    """Simulate K sample trips per service pattern.

    Parameters
    ----------
    route : path or SumoConfig
        Route folder, its ``route.toml``, or a loaded config.
    patterns : sequence of mapping
        Each with ``pattern`` (unique label), ``day_type``, ``band`` and ``dwell_s``
        (``stop_id -> s``); optional ``vehicles_per_hour`` overrides the ``[[sumo.demand]]``
        entry of the day type and band.
    sample_trips : int, optional
        K trips per pattern (default ``[sumo] sample_trips``).
    base_seed : int
        Trip k of every pattern uses seed ``base_seed + k``: patterns share departure offsets
        (common random numbers), so their differences come from traffic and dwell times.
    out_dir : path, optional
        If given, the result is also written to ``out_dir/trajectories.parquet`` (temporary
        file, then atomic rename).
    processes : int
        Trips simulated at a time, each in its own worker process.
    cache_dir : path, optional
        Network cache folder (see :func:`build_network`).

    Returns
    -------
    pandas.DataFrame
        ``pattern, day_type, band, trip, seed, vehicles_per_hour`` followed by the trajectory
        columns of :func:`simulate_trip`, trips in order.
    """
    cfg = _as_config(route)
    k = cfg.sample_trips if sample_trips is None else sample_trips
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise TrafficConfigError(f"sample_trips must be an integer >= 1, got {sample_trips!r}")
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
        raise TrafficConfigError(f"processes must be an integer >= 1, got {processes!r}")
    specs: list[tuple[dict[str, Any], int, _TripSpec]] = []
    names: set[str] = set()
    for i, p in enumerate(patterns):
        if not isinstance(p, Mapping):
            raise TrafficConfigError(f"patterns[{i}] must be a mapping, got {type(p).__name__}")
        missing = sorted({"pattern", "day_type", "band", "dwell_s"} - set(p))
        extra = sorted(set(p) - _PATTERN_KEYS)
        if missing or extra:
            raise TrafficConfigError(
                f"patterns[{i}]: missing key(s) {missing}, unknown key(s) {extra} "
                f"(allowed: {', '.join(sorted(_PATTERN_KEYS))})"
            )
        name = str(p["pattern"])
        if name in names:
            raise TrafficConfigError(f"patterns[{i}]: duplicate pattern {name!r}")
        names.add(name)
        vph = p.get("vehicles_per_hour")
        if vph is None:
            vph = cfg.vehicles_per_hour(p["day_type"], p["band"])
        meta = {"pattern": name, "day_type": str(p["day_type"]), "band": str(p["band"]),
                "vehicles_per_hour": float(vph)}
        for trip in range(k):
            specs.append((meta, trip, _prepare(cfg, name, vph, p["dwell_s"], base_seed + trip, cache_dir)))

    frames = []
    if specs:
        # Threads only wait on worker processes; each trip runs in its own process.
        with ThreadPoolExecutor(max_workers=min(processes, len(specs))) as pool:
            results = pool.map(_run_in_worker, [spec for _, _, spec in specs])
            for (meta, trip, spec), arrays in zip(specs, results):
                df = _frame(arrays)
                head = pd.DataFrame({
                    "pattern": meta["pattern"], "day_type": meta["day_type"], "band": meta["band"],
                    "trip": np.full(len(df), trip, dtype=np.int64),
                    "seed": np.full(len(df), spec.seed, dtype=np.int64),
                    "vehicles_per_hour": meta["vehicles_per_hour"],
                }, index=df.index)
                frames.append(pd.concat([head, df], axis=1))
    columns = ["pattern", "day_type", "band", "trip", "seed", "vehicles_per_hour", *TRAJECTORY_COLUMNS]
    result = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=columns)
    if out_dir is not None:
        _write_parquet(result, Path(out_dir) / "trajectories.parquet", cfg)
    return result


def _write_parquet(df: pd.DataFrame, target: Path, cfg: SumoConfig) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    target.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"trackwear.traffic"] = json.dumps({
        "route": cfg.name, "route_edges": list(cfg.route_edges), "sumo": _sumo_version(),
        "step_length_s": cfg.step_length_s, "train": dataclasses.asdict(cfg.train),
        "units": {"time_s": "s", "chainage_m": "m (train front)", "speed_m_s": "m/s",
                  "accel_m_s2": "m/s^2"},
    }).encode()
    table = table.replace_schema_metadata(meta)
    fd, tmp = tempfile.mkstemp(prefix=target.name + ".", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, target)
    finally:
        Path(tmp).unlink(missing_ok=True)
