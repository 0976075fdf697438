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
- The train (:class:`TrainVehicleType`) enters at the start of the first route edge at rest,
  at ``warmup_s + U(0, depart_window_s)`` drawn from the seed, keeps to its lane (guided: the
  rightmost lane a bus may use, :func:`pipeline.sumo_network.train_lanes`; SUMO changes lanes
  only where the route needs it),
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
import io
import json
import math
import os
import pickle
import re
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.config import SumoConfig
from pipeline.demand import (
    TRAIN_ID,
    background_vehicles,
    od_table,
    random_background,
    routes_xml,
    sumo_attributes,
)
from pipeline.sumo_network import (
    BusStop,
    RouteGeometry,
    TrafficConfigError,
    TrafficSimulationError,
    as_sumo_config,
    build_network,
    geometry_on,
    route_geometry,
    stop_chainages,
    sumo_binary,
    unknown_name,
)

__all__ = [
    "TRAJECTORY_COLUMNS",
    "BusStop",
    "RouteGeometry",
    "TrafficConfigError",
    "TrafficSimulationError",
    "build_network",
    "route_geometry",
    "SignalWait",
    "SmokeRun",
    "simulate_trip",
    "smoke_run",
    "stop_chainages",
    "sumo_attributes",
]

#: Columns of a trajectory frame, in order.
TRAJECTORY_COLUMNS = ("time_s", "chainage_m", "speed_m_s", "accel_m_s2", "edge", "stop_id")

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
    depart_lane: int = 0
    routes: Path | None = None      # the band's own background file (background "routes")
    smoke: bool = False             # the train alone (validate's smoke run)
    signals: tuple = ()             # Signal records of the route, for messages
    lane_changes: bool = False      # the route needs a lane change somewhere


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
                     int(seed), lane, routes, smoke, geometry.signals, bool(geometry.lane_changes))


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
    if spec.smoke:
        depart = 0.0
    horizon = depart + cfg.max_trip_s
    vehicles = background_vehicles(spec.od, spec.vehicles_per_hour, horizon, traffic_rng)

    with tempfile.TemporaryDirectory(prefix="trackwear-sumo-") as tmp:
        rou = Path(tmp) / "trip.rou.xml"
        rou.write_text(routes_xml(cfg, spec.od, vehicles, depart, spec.served, spec.depart_lane),
                       encoding="utf-8")
        route_files = [rou]
        if spec.routes is not None:
            route_files.append(spec.routes)
        elif cfg.background == "random" and not spec.smoke:
            extra = random_background(cfg, spec.net_file, spec.vehicles_per_hour, horizon,
                                      int(traffic_rng.integers(2**31)), Path(tmp))
            if extra is not None:
                route_files.append(extra)
        log = Path(tmp) / "sumo-stderr.log"
        args = [
            sumo_binary("sumo"), "--net-file", str(spec.net_file),
            "--additional-files", str(cfg.additional),
            "--route-files", ",".join(str(f) for f in route_files),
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
                    rows, t0, waits = _drive(libsumo, spec, horizon, what)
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
    out["_signal_waits"] = waits
    return out


@dataclasses.dataclass(frozen=True)
class SignalWait:
    """The train standing at a signal: which, where, for how long."""

    tls_id: str
    chainage_m: float
    wait_s: float
    time_s: float       # since the train's insertion, when the wait began


SIGNAL_REACH_M = 40.0
"""A train standing still off a platform within this distance before a signal's stop line is
waiting at that signal [m]."""


def _signal_ahead(signals, chainage_m: float) -> str:
    """The id of the route's signal whose stop line is just ahead (within
    :data:`SIGNAL_REACH_M`), else "". Computed from the route geometry only: no query of
    SUMO's state, so recording waits cannot change the simulation."""
    for sig in signals:
        if -1.0 <= sig.chainage_m - chainage_m <= SIGNAL_REACH_M:
            return sig.tls_id
    return ""


def _blocked_cause(libsumo, spec: _TripSpec, stand: dict | None, now: float) -> str:
    """Why the train stands: the signal ahead, the vehicle ahead, or nothing found (called
    only when the trip fails, so its query of SUMO cannot change a result)."""
    v = libsumo.vehicle
    if stand is not None and stand.get("tls"):
        return (f"it stood {now - stand['since']:.0f} s at the signal {stand['tls']!r}: the "
                f"network's signal plan holds the route's movement longer than SUMO's "
                f"teleport time; check that program (validate's smoke run reports waits over "
                f"max_signal_wait_s = {spec.cfg.max_signal_wait_s:g} s)")
    leader = v.getLeader(TRAIN_ID, 50.0) if TRAIN_ID in v.getIDList() else None
    if leader and leader[0]:
        return (f"it stood behind vehicle {leader[0]!r} ({leader[1]:.0f} m ahead) in a queue "
                f"that did not move (gridlock); lower the demand or check the junction design")
    return "it could not move on (gridlock); lower the demand or check the junction design"


def _drive(libsumo, spec: _TripSpec, horizon: float, what: str):
    """Step the started simulation until the train leaves the route; one row per step.

    Also records every wait of the train at a signal (:class:`SignalWait`: standing still off a
    platform just before a signal's stop line), so that a signal plan holding the train is named
    as the cause instead of "gridlock".
    """
    cfg, v, sim = spec.cfg, libsumo.vehicle, libsumo.simulation
    rows: list[tuple[float, float, float, float, str, str]] = []
    waits: list[SignalWait] = []
    stand: dict | None = None  # current standstill off a bus stop: since, chainage, tls
    t0 = odo0 = pos0 = None
    while True:
        libsumo.simulationStep()
        now = sim.getTime()
        if TRAIN_ID in sim.getStartingTeleportIDList():
            at = rows[-1][1] if rows else 0.0
            edge = rows[-1][4] if rows else cfg.route_edges[0]
            raise TrafficSimulationError(
                f"the train was teleported by SUMO near chainage {at:.0f} m on edge {edge!r} "
                f"({what}, {spec.vehicles_per_hour:g} veh/h): "
                + _blocked_cause(libsumo, spec, stand, now))
        if TRAIN_ID in sim.getArrivedIDList():
            if stand is not None and stand.get("tls"):
                waits.append(SignalWait(stand["tls"], stand["at"], now - stand["since"],
                                        stand["since"] - t0))
            return rows, t0, waits
        if t0 is None:
            if TRAIN_ID not in sim.getDepartedIDList():
                if now > horizon:
                    raise TrafficSimulationError(
                        f"the train could not enter the network on edge {cfg.route_edges[0]!r} "
                        f"within {cfg.max_trip_s:g} s ({what}): its entry lane stays blocked"
                    )
                continue
            t0, odo0, pos0 = now, v.getDistance(TRAIN_ID), v.getLanePosition(TRAIN_ID)
            # guided: keeps to its lane; strategic changes only where the route needs one
            v.setLaneChangeMode(TRAIN_ID, 0 if not spec.lane_changes else 513)
        elif now - t0 > cfg.max_trip_s:
            cause = _blocked_cause(libsumo, spec, stand, now) if stand is not None else \
                "it was still moving"
            raise TrafficSimulationError(
                f"the train did not reach the end of the route within max_trip_s = "
                f"{cfg.max_trip_s:g} s ({what}); last at chainage {rows[-1][1]:.0f} m on "
                f"edge {rows[-1][4]!r}: {cause}"
            )
        stop_id = ""
        at_stop = v.isAtBusStop(TRAIN_ID)
        if at_stop:
            stops = v.getStops(TRAIN_ID, 1)
            stop_id = stops[0].stoppingPlaceID if stops else ""
        speed = v.getSpeed(TRAIN_ID)
        chain = pos0 + v.getDistance(TRAIN_ID) - odo0  # odometer: never decreases
        if speed < 0.1 and not at_stop:
            signal = _signal_ahead(spec.signals, chain)
            if stand is None:
                stand = {"since": now, "at": chain, "tls": signal}
            elif signal and not stand["tls"]:
                stand["tls"] = signal
        elif stand is not None:
            if stand["tls"]:
                waits.append(SignalWait(stand["tls"], stand["at"], now - stand["since"],
                                        stand["since"] - t0))
            stand = None
        rows.append((now - t0, chain, speed, v.getAcceleration(TRAIN_ID),
                     v.getRoadID(TRAIN_ID), stop_id))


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
    spec = _prepare(route, pattern, vehicles_per_hour, dwell_s, seed, cache_dir, day_type, band)
    arrays = _run_in_worker(spec)
    df = _frame(arrays)
    df.attrs.update(pattern=str(pattern), day_type=day_type, band=band, seed=int(seed),
                    vehicles_per_hour=float(vehicles_per_hour),
                    depart_s=float(arrays["_depart_s"][0]),
                    insert_s=float(arrays["_insert_s"][0]),
                    signal_waits=[dataclasses.asdict(w) for w in arrays["_signal_waits"]])
    return df


@dataclasses.dataclass(frozen=True)
class SmokeRun:
    """The train alone over the route (``validate``): how long, and where it waited."""

    trip_s: float
    length_m: float
    stops_served: tuple[str, ...]
    signal_waits: tuple[SignalWait, ...]
    max_signal_wait_s: float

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
                   tuple(arrays["_signal_waits"]), cfg.max_signal_wait_s)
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
