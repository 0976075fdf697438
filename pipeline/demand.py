"""Background traffic and the route file of one SUMO trip: who drives where, and the train.

Background traffic is SUMO passenger cars (vClass ``passenger``, Krauss, SUMO's documented
defaults, :data:`CAR_VTYPE`). ``[sumo] background`` picks one of three models:

``arterial`` (default for plain-XML corridors such as the demo)
    Poisson arrivals drawn from the seed: ``vehicles_per_hour`` of ``[[sumo.demand]]`` enter
    the corridor at each of its two ends (the directional arterial flow); each cross street adds
    ``cross_street_share`` of that, and at each junction a car turns off onto its cross streets
    with the same share (a turning model, as SUMO's ``jtrrouter``), so the directional flow
    stays about ``vehicles_per_hour`` along the whole corridor. Routes are sumolib's shortest
    paths for the passenger class, between fringe edges cars may use.
``random`` (default for a built network, ``[sumo] net``)
    SUMO's ``randomTrips.py`` with ``--validate`` (trips routed by ``duarouter``; unroutable
    ones dropped): ``vehicles_per_hour`` car trips per hour over the whole network
    (``--insertion-rate``), between edges that allow passenger cars (``--vclass passenger``),
    trips starting and ending at the fringe weighted by ``fringe_factor``, seeded per trip.
``routes``
    The band's own SUMO route file (``[[sumo.demand]] routes``: vehicles, flows, or routes a
    user built with routeSampler from counts), passed to SUMO as it is. ``validate`` routes it
    with ``duarouter`` to check every vehicle's edges and class.

No model routes on its own: paths come from sumolib or duarouter, with vehicle-class
permissions, so no car is ever inserted on a footway, a service road closed to cars or tram
track.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import SumoConfig, TrainVehicleType
from pipeline.sumo_network import TRAIN_VCLASS, TrafficConfigError, read_net, sumo_binary
from pipeline.sumo_trip import TRAIN_ID

__all__ = ["CAR_TYPE_ID", "CAR_VCLASS", "CAR_VTYPE", "TRAIN_ID", "TRAIN_TYPE_ID",
           "background_vehicles", "check_routes_file", "od_table", "random_background",
           "routes_xml", "sumo_attributes", "sumo_tools_dir"]

TRAIN_TYPE_ID = "art"
CAR_TYPE_ID = "car"


def sumo_attributes(train: TrainVehicleType) -> dict[str, str]:
    """Attributes of the SUMO ``<vType>`` element of the train.

    The train uses SUMO's Krauss model with ``speedFactor`` 1 (no speed deviation), so it drives
    at exactly ``min(max_speed_m_s, lane speed)`` when free. Its trajectory therefore obeys
    ``-emergency_decel_m_s2 <= accel <= accel_m_s2`` and ``0 <= speed <= max_speed_m_s``. SUMO's
    option ``--tls.yellow.min-decel`` is set to ``decel_m_s2`` so that the train brakes for
    yellow and red lights with its service braking (SUMO's default 3 m/s^2 would let it plan
    those stops with its emergency braking); where it cannot stop with service braking it
    drives on, covered by the signal plans' all-red clearance time.
    """
    return {
        "id": TRAIN_TYPE_ID,
        "vClass": TRAIN_VCLASS,
        "carFollowModel": "Krauss",
        "length": f"{train.length_m:g}",
        "width": f"{train.width_m:g}",
        "mass": f"{train.mass_kg:g}",
        "maxSpeed": f"{train.max_speed_m_s:.6f}",
        "accel": f"{train.accel_m_s2:g}",
        "decel": f"{train.decel_m_s2:g}",
        "apparentDecel": f"{train.decel_m_s2:g}",
        "emergencyDecel": f"{train.emergency_decel_m_s2:g}",
        "minGap": f"{train.min_gap_m:g}",
        "tau": f"{train.tau_s:g}",
        "sigma": f"{train.sigma:g}",
        "speedFactor": "1",
        "speedDev": "0",
        "guiShape": "bus/flexible",
    }


#: Background car type: SUMO's documented passenger-car defaults, written out so that results
#: do not change if SUMO's built-in defaults do (sumo.dlr.de/docs/Vehicle_Type_Parameter_Defaults).
CAR_VCLASS = "passenger"
"""SUMO vehicle class of background cars."""

CAR_VTYPE = {
    "id": CAR_TYPE_ID, "vClass": CAR_VCLASS, "carFollowModel": "Krauss", "length": "5",
    "minGap": "2.5", "accel": "2.6", "decel": "4.5", "emergencyDecel": "9", "sigma": "0.5",
    "tau": "1", "speedFactor": "normc(1,0.1,0.2,2)",
}


# --------------------------------------------------------------------------------------------
# Background demand
# --------------------------------------------------------------------------------------------


def od_table(cfg: SumoConfig, net_file: Path) -> tuple[tuple[float, tuple[str, ...]], ...]:
    """Background routes and their hourly rates per unit of ``vehicles_per_hour``.

    Vehicles enter on the edges leaving fringe nodes (nodes with one neighbour) and leave on
    the edges reaching them, among the edges passenger cars may use; paths are sumolib's
    shortest paths for the passenger class. The fringe nodes at the two ends of the route weigh
    1, the others (cross streets) ``cross_street_share``; a fringe node of weight ``w`` emits
    ``w x vehicles_per_hour`` vehicles per hour.

    Destinations follow a turning model (a Markov chain along the path, the form of SUMO's
    ``jtrrouter``): at every junction it passes where cross streets of total weight ``W_J``
    meet it, a car turns off with probability ``p_J = min(1, W_J / 2)``, onto each of those
    streets with probability ``w / 2``; a car that never turns off leaves at the far end. A
    path's share among its origin's paths is therefore ``prod (1 - p_J)`` over the junctions
    it passes, times ``w_d / 2`` if it ends on a cross street (``1`` at a route end), normalised
    per origin edge. The turn-off balances the cross streets' inflow (``W_J / 2`` of the flow
    per direction), so on a corridor the directional arterial flow stays about
    ``vehicles_per_hour`` on every section however many junctions the corridor has (within
    ``W_J / 4`` of it: a cross-street car may also cross straight over).

    Destinations used to follow the origins' weights (a gravity model): on an
    18 km corridor with 22 signalised junctions that loaded its middle sections with 1.7 x
    ``vehicles_per_hour``, beyond the capacity of the signals, and the queues grew without
    bound (SUMO's cost with them); a section's flow must not depend on the corridor's length.

    Returns
    -------
    tuple of (rate, edges)
        ``rate`` [-] times ``vehicles_per_hour`` is the route's flow [veh/h].

    Notes
    -----
    The table is computed once per process for a network file (its path, size and
    modification time) and the route's ``route_edges`` and ``cross_street_share``: every trip
    of a route asks for it, and its shortest paths are exact searches (see
    :func:`pipeline.sumo_network.read_net`), about 0.5 s on the 18 km benchmark corridor.
    """
    st = Path(net_file).stat()
    return _od_table(str(net_file), st.st_mtime_ns, st.st_size, tuple(cfg.route_edges),
                     float(cfg.cross_street_share), str(cfg.net or cfg.edges))


@functools.lru_cache(maxsize=16)
def _od_table(net_file: str, _mtime_ns: int, _size: int, route_edges: tuple[str, ...],
              cross_street_share: float, source: str) -> tuple[tuple[float, tuple[str, ...]], ...]:
    net = read_net(net_file)
    first = net.getEdge(route_edges[0]).getFromNode().getID()
    last = net.getEdge(route_edges[-1]).getToNode().getID()
    fringe: dict[str, tuple[list[Any], list[Any]]] = {}
    junction_of: dict[str, str] = {}   # fringe node -> its one neighbour
    for node in net.getNodes():
        neighbours = {e.getFromNode().getID() for e in node.getIncoming()}
        neighbours |= {e.getToNode().getID() for e in node.getOutgoing()}
        neighbours.discard(node.getID())
        if len(neighbours) == 1:
            fringe[node.getID()] = (
                [e for e in node.getOutgoing()
                 if e.getFunction() != "internal" and e.allows(CAR_VCLASS)],
                [e for e in node.getIncoming()
                 if e.getFunction() != "internal" and e.allows(CAR_VCLASS)],
            )
            junction_of[node.getID()] = next(iter(neighbours))
    ends = {first, last}
    weight = {n: 1.0 if n in ends else cross_street_share for n in fringe}
    cross_weight: dict[str, float] = {}
    for n in fringe:
        if n not in ends and weight[n] > 0 and fringe[n][1]:
            cross_weight[junction_of[n]] = cross_weight.get(junction_of[n], 0.0) + weight[n]
    stay = {j: 1.0 - min(1.0, w / 2.0) for j, w in cross_weight.items()}

    table = []
    for o in sorted(fringe):
        dests = [d for d in sorted(fringe) if d != o and fringe[d][1] and weight[d] > 0]
        if weight[o] <= 0 or not dests:
            continue
        for entry in fringe[o][0]:
            paths = []
            for d in dests:
                for exit_edge in fringe[d][1]:
                    path, _ = net.getShortestPath(entry, exit_edge, vClass=CAR_VCLASS)
                    if not path:
                        continue
                    # the junctions passed: the path's inner nodes but its entry junction
                    # (a cross street's car has just turned in there) and its exit junction
                    inner = [e.getToNode().getID() for e in path[:-1]]
                    skip = {junction_of[d]} | ({junction_of[o]} if o not in ends else set())
                    share = 1.0 if d in ends else weight[d] / 2.0
                    for j in inner:
                        if j not in skip:
                            share *= stay.get(j, 1.0)
                    if share > 0:
                        paths.append((share / len(fringe[d][1]), path))
            total = sum(s for s, _ in paths)
            for share, path in paths:
                table.append((weight[o] / len(fringe[o][0]) * share / total,
                              tuple(e.getID() for e in path)))
    if not table:
        raise TrafficConfigError(
            f"{source}: no background routes for passenger cars between the "
            "network's fringe edges (sumo.background = \"arterial\")"
        )
    return tuple(table)


def background_vehicles(od: Sequence[tuple[float, tuple[str, ...]]], vehicles_per_hour: float,
                         horizon_s: float, rng: np.random.Generator,
                         start_s: float = 0.0) -> list[tuple[float, int]]:
    """Poisson arrivals over ``[start_s, horizon_s)``: (depart [s], route index), by depart."""
    rates = np.array([r for r, _ in od]) * vehicles_per_hour / 3600.0
    if rates.sum() <= 0 or horizon_s <= start_s:
        return []
    n = int(rng.poisson(rates.sum() * (horizon_s - start_s)))
    departs = np.sort(rng.uniform(start_s, horizon_s, size=n))
    routes = rng.choice(len(od), size=n, p=rates / rates.sum())
    return list(zip(departs.tolist(), routes.tolist()))


def window_od(od: Sequence[tuple[float, tuple[str, ...]]], net_file, geometry, lo_m: float,
              hi_m: float) -> tuple[tuple[float, tuple[str, ...]], ...]:
    """The arterial table :func:`od_table` clipped to the stretch ``[lo_m, hi_m]`` of the
    route's chainage: each path's part inside it, with the path's rate; equal parts merged.

    A node's chainage is its own on the route (the start of the route edge leaving it), or that
    of the nearest route node by links for the others (a cross street's fringe node has its
    junction's). An edge is inside when both its nodes are. A path entering the stretch at its
    upstream end starts on the first edge inside it, so each section of a sectioned trip
    (``[sumo] section_m``) carries the flows the whole corridor's table gives there, the
    arterial's ``vehicles_per_hour`` on every section included (:func:`od_table`'s turning
    model), with the stretch's own cross streets.
    """
    net = read_net(str(net_file))
    chain: dict[str, float] = {}
    for e in geometry.route_edges:
        chain.setdefault(net.getEdge(e).getFromNode().getID(), float(geometry.edge_start_m[e]))
    chain.setdefault(net.getEdge(geometry.route_edges[-1]).getToNode().getID(),
                     float(geometry.length_m))
    frontier = list(chain)
    while frontier:  # breadth first from the route's nodes
        nxt = []
        for nid in frontier:
            node = net.getNode(nid)
            for e in list(node.getOutgoing()) + list(node.getIncoming()):
                for m in (e.getFromNode().getID(), e.getToNode().getID()):
                    if m not in chain:
                        chain[m] = chain[nid]
                        nxt.append(m)
        frontier = nxt

    def inside(eid: str) -> bool:
        e = net.getEdge(eid)
        a = chain.get(e.getFromNode().getID())
        b = chain.get(e.getToNode().getID())
        return a is not None and b is not None and lo_m <= a <= hi_m and lo_m <= b <= hi_m

    merged: dict[tuple[str, ...], float] = {}
    for rate, edges in od:
        run: list[str] = []
        for eid in list(edges) + [None]:
            if eid is not None and inside(eid):
                run.append(eid)
            elif run:
                merged[tuple(run)] = merged.get(tuple(run), 0.0) + rate
                run = []
    return tuple((rate, edges) for edges, rate in merged.items())


def routes_xml(cfg: SumoConfig, od, vehicles, train_depart_s: float,
               served: Sequence[tuple[str, float]], depart_lane: int = 0,
               resume: tuple[str, float, Sequence[str]] | None = None) -> str:
    """The route file of one trip: the train (and the arterial model's cars, if any).

    The train is inserted with its rear at the start of the route's first edge
    (``departPos="base"``) at SUMO's ``departSpeed="max"`` when ``cfg.train_entry`` is
    ``"moving"``: the highest speed that is safe there for the vehicles ahead and lets it stop
    at its next stop, as a train running in service enters a section of its line. With
    ``"standing"`` it starts from rest (``departSpeed="0"``), as at a terminus. A standing
    start where the line does not start puts a spurious rut peak on the route's first metres,
    which every pass would then accelerate over from rest.

    ``resume = (stop_id, until_s, edges)``: a later section of a sectioned trip. The train is
    inserted standing at that bus stop (``departPos="stop"``), drives ``edges`` (from the
    stop's edge to the route's end) and leaves the stop at ``until_s``, the step before the
    one at which it moved off in the previous section (SUMO moves a vehicle one step after its
    stop's end: the same trajectory, to round-off, with the same traffic); ``served`` are the
    stops after it.
    """
    root = ET.Element("routes")
    if od:
        ET.SubElement(root, "vType", CAR_VTYPE)
    ET.SubElement(root, "vType", sumo_attributes(cfg.train))
    for i, (_, edges) in enumerate(od):
        ET.SubElement(root, "route", id=f"bg{i}", edges=" ".join(edges))
    train_written = False

    def add_train() -> None:
        if resume is None:
            pos, speed, edges = "base", "max" if cfg.train_entry == "moving" else "0", \
                cfg.route_edges
        else:
            pos, speed, edges = "stop", "0", resume[2]
        veh = ET.SubElement(root, "vehicle", id=TRAIN_ID, type=TRAIN_TYPE_ID,
                            depart=f"{train_depart_s:.2f}", departLane=str(depart_lane),
                            departPos=pos, departSpeed=speed, arrivalPos="max")
        ET.SubElement(veh, "route", edges=" ".join(edges))
        if resume is not None:
            ET.SubElement(veh, "stop", busStop=resume[0], duration="0",
                          until=f"{resume[1]:.3f}")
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
# SUMO's tools: randomTrips + duarouter, and checking a user's routes
# --------------------------------------------------------------------------------------------


def sumo_tools_dir() -> Path:
    """SUMO's ``tools`` folder: the eclipse-sumo wheel's, else ``$SUMO_HOME/tools``.

    The wheel's own folder comes first: importing libsumo may point ``SUMO_HOME`` at the
    ``sumo-data`` package, which has no tools.
    """
    sumo_binary("sumo")  # imports the wheel, which sets PROJ_DATA for SUMO's C++ tools
    places = []
    try:
        import sumo

        places.append(Path(sumo.__file__).parent / "tools")
    except ImportError:  # SUMO installed otherwise
        pass
    if os.environ.get("SUMO_HOME"):
        places.append(Path(os.environ["SUMO_HOME"]) / "tools")
    for tools in places:
        if (tools / "randomTrips.py").is_file():
            return tools
    raise TrafficConfigError(f"SUMO's tools (randomTrips.py) not found in "
                             f"{', '.join(map(str, places)) or 'no SUMO_HOME'}; install "
                             f"eclipse-sumo or set SUMO_HOME to a SUMO with its tools")


def _car_vtype_file(folder: Path) -> Path:
    path = folder / "car.vtype.xml"
    root = ET.Element("additional")
    ET.SubElement(root, "vType", CAR_VTYPE)
    path.write_text(ET.tostring(root, encoding="unicode"), encoding="utf-8")
    return path


def _tail(proc: subprocess.CompletedProcess, n: int = 12) -> str:
    lines = [ln for ln in (proc.stderr + "\n" + proc.stdout).splitlines()
             if ln.strip() and "proj.db" not in ln]
    return "\n  ".join(lines[-n:])


def random_background(cfg: SumoConfig, net_file: Path, vehicles_per_hour: float,
                      horizon_s: float, seed: int, folder: Path) -> Path | None:
    """Random car trips over the network, routed and validated by SUMO's own tools.

    Runs ``randomTrips.py --validate`` (which routes every trip with ``duarouter`` and drops
    those it cannot route) for passenger cars: ``vehicles_per_hour`` trips per hour
    (``--insertion-rate``) departing in ``[0, horizon_s)``, at least 300 m long, starting and
    ending on edges that allow passenger cars (``--vclass passenger``), fringe edges weighted by
    ``cfg.fringe_factor``. Same seed, same trips.

    Returns
    -------
    Path or None
        The route file (``<folder>/background.rou.xml``, with the car vType), or None for a
        demand of 0 veh/h.
    """
    if vehicles_per_hour <= 0:
        return None
    tools = sumo_tools_dir()
    out = folder / "background.rou.xml"
    cmd = [
        sys.executable, str(tools / "randomTrips.py"), "--net-file", str(net_file),
        "--output-trip-file", str(folder / "background.trips.xml"), "--route-file", str(out),
        "--seed", str(int(seed) % 2**31), "--begin", "0", "--end", f"{horizon_s:.1f}",
        "--insertion-rate", f"{vehicles_per_hour:g}", "--vclass", CAR_VCLASS,
        "--trip-attributes", f'type="{CAR_TYPE_ID}" departLane="best" departSpeed="max"',
        "--additional-files", str(_car_vtype_file(folder)), "--validate",
        "--fringe-factor", f"{cfg.fringe_factor:g}", "--min-distance", "300",
        "--prefix", "bg",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=folder)
    if proc.returncode != 0 or not out.is_file():
        raise TrafficConfigError(
            f"SUMO randomTrips.py could not build background traffic on {net_file} "
            f"(sumo.background = \"random\", {vehicles_per_hour:g} veh/h, exit "
            f"{proc.returncode}):\n  {_tail(proc)}")
    return out


def check_routes_file(net_file: Path, routes: Path, where: str) -> int:
    """Route a user's background file with ``duarouter``; the number of vehicles it holds.

    Every vehicle, trip and flow must be routable on the network for its vehicle class.

    Raises
    ------
    TrafficConfigError
        duarouter's errors (they name the vehicle and the edge), or a file with no vehicle.
    """
    with tempfile.TemporaryDirectory(prefix="trackwear-duarouter-") as tmp:
        out = Path(tmp) / "checked.rou.xml"
        proc = subprocess.run(
            [sumo_binary("duarouter"), "--net-file", str(net_file), "--route-files", str(routes),
             "--output-file", str(out), "--no-step-log", "true", "--ignore-errors", "false",
             "--repair", "false"], capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0:
            raise TrafficConfigError(f"{where}: {routes} is not routable on {net_file} "
                                     f"(duarouter exit {proc.returncode}):\n  {_tail(proc)}")
        root = ET.parse(out).getroot()
    n = sum(1 for el in root if el.tag in ("vehicle", "trip", "flow"))
    if n == 0:
        raise TrafficConfigError(f"{where}: {routes} holds no <vehicle>, <trip> or <flow>")
    return n
