"""The SUMO network of a route: netconvert into a cache, the route's geometry and bus stops.

- :func:`build_network` runs ``netconvert`` on the route's plain-XML nodes/edges (and optional
  connections/traffic-light files) into a cache folder, keyed by a hash of the inputs.
- :func:`route_geometry` gives the route length, the chainage at which each route edge starts
  and the stops (``<busStop>`` in the additional file) with their chainages. Chainage is the
  distance along ``route_edges`` from the start of the first edge, junction lanes included.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

from models.errors import InputError, SimulationError
from pipeline.atomic import atomic_write
from pipeline.config import RouteConfig, SumoConfig, load_route

__all__ = ["NETCONVERT_OPTIONS", "TRAIN_VCLASS", "BusStop", "RouteGeometry", "Signal", "TrafficConfigError",
           "TrafficSimulationError", "as_sumo_config", "build_network", "route_geometry",
           "bus_lanes", "stop_chainages", "sumo_binary", "sumo_version", "train_lanes"]

#: netconvert options always used; they are part of the network cache key.
NETCONVERT_OPTIONS = (
    "--no-turnarounds", "true",               # no U-turn connections at the junctions
    "--offset.disable-normalization", "true",  # keep the coordinates of the nodes file
)


class TrafficConfigError(InputError):
    """The route's SUMO inputs or the call's arguments are wrong; the message says where."""


class TrafficSimulationError(SimulationError):
    """A SUMO run failed or the train did not complete its trip; the message says which."""


def as_sumo_config(route) -> SumoConfig:
    """The ``[sumo]`` part of a route: a SumoConfig, a RouteConfig, or a route folder/file."""
    if isinstance(route, SumoConfig):
        return route
    if isinstance(route, RouteConfig):
        return route.sumo
    return load_route(route).sumo


# --------------------------------------------------------------------------------------------
# Network
# --------------------------------------------------------------------------------------------


def sumo_binary(name: str) -> str:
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


def sumo_version() -> str:
    try:
        return metadata.version("eclipse-sumo")
    except metadata.PackageNotFoundError:  # SUMO from the OS: ask the binary
        out = subprocess.run([sumo_binary("netconvert"), "--version"], capture_output=True, text=True)
        return out.stdout.splitlines()[0] if out.stdout else "unknown"


def default_cache_dir() -> Path:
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
        The ``.net.xml`` file; with ``[sumo] net`` (a built network) that file itself.

    Raises
    ------
    TrafficConfigError
        netconvert rejected the inputs; the message names the input files and quotes
        netconvert's errors, which name the offending node or edge id.
    """
    cfg = as_sumo_config(route)
    if cfg.net is not None:  # a built network ([sumo] net) is used as it is
        return cfg.net
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    inputs = _network_inputs(cfg)
    h = hashlib.sha256()
    h.update(sumo_version().encode())
    h.update("\0".join(NETCONVERT_OPTIONS).encode())
    for option, file in inputs:
        h.update(option.encode() + b"\0" + file.read_bytes() + b"\0")
    target = cache / f"{cfg.name}-{h.hexdigest()[:16]}.net.xml"
    if target.is_file():
        return target
    cmd = [sumo_binary("netconvert")]
    for option, file in inputs:
        cmd += [option, str(file)]
    with atomic_write(target, suffix=".tmp.net.xml") as tmp:
        cmd += [*NETCONVERT_OPTIONS, "--output-file", str(tmp)]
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
class Signal:
    """A signalised connection the train passes: the stop line is at ``chainage_m``."""

    tls_id: str
    junction: str
    chainage_m: float


@dataclasses.dataclass(frozen=True)
class RouteGeometry:
    """Chainage frame of the route.

    Chainage is defined once, here: the distance [m] along the lanes the train drives (its lane
    on each route edge, see :func:`train_lanes`, plus the junction lanes between them), from
    the start of its lane on the first route edge. ``route.toml`` segments, bus stops, the
    trajectories and every dataset use it.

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
    lanes : dict
        ``edge -> lane id`` the train drives on each route edge.
    signals : tuple of Signal
        Signalised connections on the route, in order.
    lane_changes : tuple of str
        Route edges at whose end the train must change lanes to reach the next edge (SUMO then
        makes that change; a guided line normally has none).
    lane_length_m : dict
        ``edge -> length [m]`` of the train's lane on each route edge.
    """

    route_edges: tuple[str, ...]
    length_m: float
    edge_start_m: dict[str, float]
    stops: dict[str, BusStop]
    lanes: dict[str, str] = dataclasses.field(default_factory=dict)
    signals: tuple[Signal, ...] = ()
    lane_changes: tuple[str, ...] = ()
    lane_length_m: dict[str, float] = dataclasses.field(default_factory=dict)

    def edge_end_m(self, edge: str) -> float:
        """Chainage [m] at which the train's lane on a route edge ends."""
        return self.edge_start_m[edge] + self.lane_length_m[edge]


@lru_cache(maxsize=8)
def read_net(net_file: str):
    """The network as a :class:`sumolib.net.Net` (internal edges included), shared per process.

    Read without sumolib's routing cache (``maxcache=0``). That cache keeps each search's
    distance table per origin edge, unsettled entries included, and answers a later query
    from it: a path can then depend on which queries ran before it, and two threads
    routing on the same (shared) net write into the same table, so the paths, and the
    background traffic drawn over them, depended on the threads' timing (the flaky
    same-seed test of ``tests/test_traffic.py``). Without it every ``getShortestPath`` is a
    fresh Dijkstra search, exact, and only reads the net, so it is safe from threads.
    """
    import sumolib

    return sumolib.net.readNet(net_file, withInternal=True, maxcache=0)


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


def unknown_name(kind: str, value: str, known: Iterable[str], where: str, source: str) -> TrafficConfigError:
    known = sorted(known)
    close = difflib.get_close_matches(value, known, n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    listing = ", ".join(known[:20]) + (" ..." if len(known) > 20 else "")
    return TrafficConfigError(
        f"{where}: unknown {kind} {value!r}: not in {source} (there: {listing}){hint}"
    )


TRAIN_VCLASS = "bus"
"""SUMO vehicle class of the train (its lanes must allow it)."""


def bus_lanes(edge) -> list:
    """The lanes of a sumolib edge the train may use, rightmost first."""
    return [ln for ln in edge.getLanes() if ln.allows(TRAIN_VCLASS)]


def train_lanes(net, route_edges: tuple[str, ...], where: str) -> tuple[list, list, list[str]]:
    """The lane the train drives on each route edge, and the connections between them.

    The train keeps to the kerb-side lane its class may use: on each edge the rightmost lane
    that allows ``bus`` (on OSM networks lane 0 is often a footway) and that continues, through
    a connection, onto such a lane of the next edge, found backwards from the last edge so the
    lanes form one connected path where the network allows it.

    Returns
    -------
    lanes : list of sumolib lanes, one per route edge
    connections : list of sumolib connections, one per consecutive pair
    lane_changes : list of str
        Edges at whose end no connected path exists from the lane taken, so the train must
        change lanes on the edge (SUMO's strategic lane change does it).
    """
    edges = [net.getEdge(e) for e in route_edges]
    for i, edge in enumerate(edges):
        if not bus_lanes(edge):
            raise TrafficConfigError(
                f"{where}: edge {edge.getID()!r} has no lane that allows vClass {TRAIN_VCLASS!r} "
                f"(lanes allow: {'; '.join(' '.join(sorted(ln.getPermissions())) or '-' for ln in edge.getLanes())})")
        if i + 1 < len(edges):
            conns = [c for c in edge.getConnections(edges[i + 1])
                     if c.getFromLane().allows(TRAIN_VCLASS) and c.getToLane().allows(TRAIN_VCLASS)]
            if not conns:
                nxt = edges[i + 1]
                raise TrafficConfigError(
                    f"{where}: no connection from edge {edge.getID()!r} to the next edge "
                    f"{nxt.getID()!r} for vClass {TRAIN_VCLASS!r} (at junction "
                    f"{edge.getToNode().getID()!r}); consecutive route edges must be connected")
    # backwards: lanes of each edge from which the rest of the route is reachable lane by lane
    ok: list[set] = [set() for _ in edges]
    ok[-1] = {ln.getID() for ln in bus_lanes(edges[-1])}
    for i in range(len(edges) - 2, -1, -1):
        for c in edges[i].getConnections(edges[i + 1]):
            if c.getToLane().getID() in ok[i + 1] and c.getFromLane().allows(TRAIN_VCLASS):
                ok[i].add(c.getFromLane().getID())
    lanes, conns, changes = [], [], []
    current = None
    for i, edge in enumerate(edges):
        candidates = [ln for ln in bus_lanes(edge) if ln.getID() in ok[i]] or bus_lanes(edge)
        if current is None or current.getEdge() is not edge:
            current = candidates[0]
        lanes.append(current)
        if i + 1 == len(edges):
            break
        nxt_ok = ok[i + 1]
        own = [c for c in edge.getConnections(edges[i + 1]) if c.getFromLane() is current
               and c.getToLane().allows(TRAIN_VCLASS)]
        own.sort(key=lambda c: (c.getToLane().getID() not in nxt_ok, c.getToLane().getIndex()))
        if own:
            conns.append(own[0])
            current = own[0].getToLane()
        else:  # the lane taken does not continue: change lanes on this edge
            changes.append(edge.getID())
            alt = [c for c in edge.getConnections(edges[i + 1])
                   if c.getFromLane().allows(TRAIN_VCLASS) and c.getToLane().allows(TRAIN_VCLASS)]
            alt.sort(key=lambda c: (c.getToLane().getID() not in nxt_ok, c.getFromLane().getIndex()))
            conns.append(alt[0])
            current = alt[0].getToLane()
    return lanes, conns, changes


def geometry_on(cfg: SumoConfig, net_file: Path) -> RouteGeometry:
    net = read_net(str(net_file))
    where = f"{cfg.route_toml} [sumo] route_edges"
    source = f"the network {cfg.net}" if cfg.net is not None else f"the network built from {cfg.edges}"
    normal = [e.getID() for e in net.getEdges(withInternal=False)]
    for edge_id in cfg.route_edges:
        if not net.hasEdge(edge_id) or net.getEdge(edge_id).getFunction() == "internal":
            raise unknown_name("edge", edge_id, normal, where, source)
    seen = set()
    for edge_id in cfg.route_edges:
        if edge_id in seen:
            raise TrafficConfigError(f"{where}: edge {edge_id!r} appears twice; the route must not loop")
        seen.add(edge_id)
    lanes, conns, changes = train_lanes(net, cfg.route_edges, where)
    starts: dict[str, float] = {}
    lengths: dict[str, float] = {}
    signals = []
    pos = 0.0
    for i, edge_id in enumerate(cfg.route_edges):
        starts[edge_id] = pos
        lengths[edge_id] = lanes[i].getLength()
        pos += lanes[i].getLength()
        if i + 1 == len(cfg.route_edges):
            break
        conn = conns[i]
        if conn.getTLSID():
            signals.append(Signal(conn.getTLSID(), net.getEdge(edge_id).getToNode().getID(), pos))
        via = conn.getViaLaneID()
        guard = 0
        while via and guard < 10:
            via_lane = net.getLane(via)
            starts.setdefault(via_lane.getEdge().getID(), pos)
            pos += via_lane.getLength()
            outs = [c for c in via_lane.getOutgoing() if c.getViaLaneID()]
            via = outs[0].getViaLaneID() if outs else ""
            guard += 1
    lane_of = {e: ln.getID() for e, ln in zip(cfg.route_edges, lanes)}

    stops = []
    for s in _read_bus_stops(cfg.additional):
        lane_id = s["lane"]
        edge_id = lane_id.rsplit("_", 1)[0]
        if edge_id not in lane_of:
            raise TrafficConfigError(
                f"{cfg.additional}: busStop {s['id']!r} is on lane {lane_id!r} of edge {edge_id!r}, "
                f"which is not in route_edges ({', '.join(cfg.route_edges)})"
            )
        if lane_id != lane_of[edge_id]:
            raise TrafficConfigError(
                f"{cfg.additional}: busStop {s['id']!r} is on lane {lane_id!r}; the train keeps to "
                f"the kerb-side lane its class may use, so stops on edge {edge_id} must be on "
                f"{lane_of[edge_id]}"
            )
        length = net.getLane(lane_id).getLength()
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
    return RouteGeometry(cfg.route_edges, pos, starts, {b.stop_id: b for b in stops}, lane_of,
                         tuple(signals), tuple(changes), lengths)


def route_geometry(route: str | os.PathLike[str] | SumoConfig,
                   cache_dir: str | os.PathLike[str] | None = None) -> RouteGeometry:
    """Route length, edge start chainages and stops of a route (builds the network if needed).

    Raises
    ------
    TrafficConfigError
        Unknown or unconnected edge in ``route_edges``; a ``<busStop>`` off the route, off the
        kerb lane, outside its lane or shorter than the train.
    """
    cfg = as_sumo_config(route)
    return geometry_on(cfg, build_network(cfg, cache_dir))


def stop_chainages(route: str | os.PathLike[str] | SumoConfig,
                   cache_dir: str | os.PathLike[str] | None = None) -> dict[str, float]:
    """``stop_id -> chainage [m]`` of each stop's platform centre, in route order."""
    return {k: s.chainage_m for k, s in route_geometry(route, cache_dir).stops.items()}

