"""One SUMO trip inside its worker process: start libsumo, step it, record the train.

This is the part of the traffic stage (:mod:`pipeline.traffic`) that runs beside libsumo, in
a worker process of its own (libsumo runs one simulation per process and is not
thread-safe). It imports the standard library, numpy and libsumo only, so that the worker,
one per trip and alive for the whole simulation, does not carry pandas, pyarrow, scipy and
numba, which the rest of the pipeline imports: on this machine a worker that imported
:mod:`pipeline.traffic` held 267 MB (RSS) once libsumo was loaded, this module's worker 121 MB.

The calling process prepares everything else (:func:`pipeline.traffic._trip_plan`): the
background vehicles drawn from the seed, the route file, SUMO's command line. What the
worker needs arrives as a :class:`TripPlan` of plain values.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import pickle
import re
import sys
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = ["SIGNAL_REACH_M", "TRAIN_ID", "TRAJECTORY_COLUMNS", "Approach", "SignalWait",
           "TripFailed", "TripPlan", "run_trip"]

#: SUMO vehicle id of the train.
TRAIN_ID = "train"

#: Columns of a trajectory frame, in order.
TRAJECTORY_COLUMNS = ("time_s", "chainage_m", "speed_m_s", "accel_m_s2", "edge", "stop_id")

SIGNAL_REACH_M = 40.0
"""A train standing still off a platform within this distance before a signal's stop line is
waiting at that signal [m]."""


@dataclasses.dataclass(frozen=True)
class SignalWait:
    """The train standing at a signal: which, where, for how long."""

    tls_id: str
    chainage_m: float
    wait_s: float
    time_s: float       # since the train's insertion, when the wait began


class Approach(NamedTuple):
    """A signalised approach of the route whose ends of green a trip records
    (:func:`pipeline.traffic.route_approaches`)."""

    tls_id: str
    links: tuple[int, ...]      # the signal's links of the route movement
    lanes: tuple[str, ...]      # the approach lanes they leave from
    edge: str                   # the approach edge
    chainage_m: float           # the stop line's chainage [m]
    from_s: float               # observed from this simulation time [s] (the traffic's arrival)
    index: int                  # its place among the route's approaches


@dataclasses.dataclass(frozen=True)
class TripPlan:
    """What the worker needs for one trip, as plain values (picklable without the pipeline).

    Attributes
    ----------
    sumo_args : tuple of str
        SUMO's command line for ``libsumo.start`` (binary, network, route files, options).
    log_file : str
        Where SUMO's standard error goes (its "Error: ..." lines are quoted on a failure).
    what : str
        The trip in messages ("pattern 'mon-thu/am_peak', seed 11").
    vehicles_per_hour : float
        The band's demand [veh/h], for messages.
    first_edge : str
        The route's first edge, where the train enters.
    horizon_s : float
        Simulation time [s] by which the train must have entered the network.
    max_trip_s, max_signal_wait_s : float
        The route's limits [s] (``[sumo]``).
    signals : tuple of (tls_id, chainage_m)
        The route's signals and the chainages of their stop lines [m].
    lane_changes : bool
        The route needs a lane change somewhere (else the train keeps to its lane).
    net_file, additional : str
        SUMO's input files, for messages.
    chainage_offset_m : float
        Route chainage [m] of the start of ``first_edge`` (a section of a trip that begins
        beyond the route's first edge, :func:`pipeline.traffic.simulate_trip`): the recorded
        chainages are the route's.
    end_stop : str
        A section that ends at a bus stop: the recording ends as the train moves off from it
        (that step's row is the next section's first), and ``run_trip`` gives ``_split_s``.
    approaches : tuple of Approach
        The route's signalised approaches whose ends of green are recorded (``_green_ends``),
        each with the simulation time [s] before which the background traffic cannot have
        reached it.
    """

    sumo_args: tuple[str, ...]
    log_file: str
    what: str
    vehicles_per_hour: float
    first_edge: str
    horizon_s: float
    max_trip_s: float
    max_signal_wait_s: float
    signals: tuple[tuple[str, float], ...] = ()
    lane_changes: bool = False
    net_file: str = ""
    additional: str = ""
    chainage_offset_m: float = 0.0
    end_stop: str = ""
    approaches: tuple[Approach, ...] = ()


class TripFailed(Exception):
    """SUMO failed, or the train was stuck, teleported or not inserted (the message says
    which, where and why); :mod:`pipeline.traffic` raises it as a ``TrafficSimulationError``."""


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


def run_trip(plan: TripPlan) -> dict[str, Any]:
    """Run one SUMO simulation in this process and record the train, every step.

    Returns
    -------
    dict
        The :data:`TRAJECTORY_COLUMNS` as arrays (``edge`` and ``stop_id`` of dtype object),
        ``_insert_s`` (the train's insertion time [s], a one-element array),
        ``_signal_waits`` (a list of :class:`SignalWait`), ``_green_ends`` (an ``(n, 3)``
        array: simulation time [s], the approach's ``index``, cars still halting on the
        approach lanes as that green ended; see :func:`_green_end_watch`) and, with
        ``plan.end_stop``, ``_split_s``: the times [s] the train came to stand at that stop and
        moved off from it (the moving row, not recorded here).

    Raises
    ------
    TripFailed
        SUMO could not start or failed, or the train was teleported, stuck or not inserted.
    """
    with contextlib.redirect_stdout(io.StringIO()):
        # Only ever imported in the worker. Silences libsumo's import-time note that pyarrow's
        # version differs from its vendored libarrow: this process does not use pyarrow, and
        # the test suite checks Parquet in a process that imported libsumo (platform.md).
        import libsumo

    log = Path(plan.log_file)
    with _stderr_to(log):
        try:
            libsumo.start(list(plan.sumo_args))
        except Exception as exc:  # libsumo.TraCIException says only "Process Error"
            with contextlib.suppress(Exception):
                libsumo.close()
            failure = TripFailed(
                f"SUMO could not start ({plan.what}; net {plan.net_file}, additional "
                f"{plan.additional}):\n  {exc}"
            )
        else:
            failure = None
            try:
                rows, t0, waits, split, ends = _drive(libsumo, plan)
            except libsumo.TraCIException as exc:
                failure = TripFailed(f"SUMO failed ({plan.what}): {exc}")
            except TripFailed as exc:
                failure = exc
            finally:
                with contextlib.suppress(Exception):  # already failing or closed
                    libsumo.close()
    if failure is not None:
        detail = _error_lines(log)
        if detail:
            failure = TripFailed(f"{failure.args[0]}\n  {detail}")
        raise failure
    cols = list(zip(*rows))
    out: dict[str, Any] = {name: np.asarray(col, dtype=float)
                           for name, col in zip(TRAJECTORY_COLUMNS[:4], cols[:4])}
    out["edge"] = np.asarray(cols[4], dtype=object)
    out["stop_id"] = np.asarray(cols[5], dtype=object)
    out["_insert_s"] = np.asarray([t0])
    out["_signal_waits"] = waits
    out["_green_ends"] = np.asarray(ends, dtype=float).reshape(-1, 3)
    if plan.end_stop:
        out["_split_s"] = np.asarray(split, dtype=float)
    return out


def _signal_ahead(signals, chainage_m: float) -> str:
    """The id of the route's signal whose stop line is just ahead (within
    :data:`SIGNAL_REACH_M`), else "". Computed from the route geometry only: no query of
    SUMO's state, so recording waits cannot change the simulation."""
    for tls_id, at in signals:
        if -1.0 <= at - chainage_m <= SIGNAL_REACH_M:
            return tls_id
    return ""


def _blocked_cause(libsumo, plan: TripPlan, stand: dict | None, now: float) -> str:
    """Why the train stands: the signal ahead, the vehicle ahead, or nothing found (called
    only when the trip fails, so its query of SUMO cannot change a result)."""
    v = libsumo.vehicle
    if stand is not None and stand.get("tls"):
        return (f"it stood {now - stand['since']:.0f} s at the signal {stand['tls']!r}: the "
                f"network's signal plan holds the route's movement longer than SUMO's "
                f"teleport time; check that program (validate's smoke run reports waits over "
                f"max_signal_wait_s = {plan.max_signal_wait_s:g} s)")
    leader = v.getLeader(TRAIN_ID, 50.0) if TRAIN_ID in v.getIDList() else None
    if leader and leader[0]:
        return (f"it stood behind vehicle {leader[0]!r} ({leader[1]:.0f} m ahead) in a queue "
                f"that did not move (gridlock); lower the demand or check the junction design")
    return "it could not move on (gridlock); lower the demand or check the junction design"


def _drive(libsumo, plan: TripPlan):
    """Step the started simulation until the train leaves the route; one row per step.

    Also records every wait of the train at a signal (:class:`SignalWait`: standing still off a
    platform just before a signal's stop line), so that a signal plan holding the train is named
    as the cause instead of "gridlock". With ``plan.end_stop`` it ends at the first step at
    which the train moves after standing at that stop (without that step's row).
    """
    v, sim = libsumo.vehicle, libsumo.simulation
    what = plan.what
    rows: list[tuple[float, float, float, float, str, str]] = []
    waits: list[SignalWait] = []
    stand: dict | None = None  # current standstill off a bus stop: since, chainage, tls
    t0 = odo0 = pos0 = None
    arrived_end: float | None = None   # when the train came to stand at plan.end_stop
    ends: list[tuple[float, int, int]] = []
    watch = _green_end_watch(libsumo, plan.approaches, ends)

    def close_stand(now: float) -> None:
        """The standstill ends: a wait at a signal is recorded."""
        if stand is not None and stand["tls"]:
            waits.append(SignalWait(stand["tls"], stand["at"], now - stand["since"],
                                    stand["since"] - t0))

    while True:
        libsumo.simulationStep()
        now = sim.getTime()
        if TRAIN_ID in sim.getStartingTeleportIDList():
            at = rows[-1][1] if rows else 0.0
            edge = rows[-1][4] if rows else plan.first_edge
            raise TripFailed(
                f"the train was teleported by SUMO near chainage {at:.0f} m on edge {edge!r} "
                f"({what}, {plan.vehicles_per_hour:g} veh/h): "
                + _blocked_cause(libsumo, plan, stand, now))
        if TRAIN_ID in sim.getArrivedIDList():
            close_stand(now)
            if plan.end_stop:
                raise TripFailed(f"the train left the route without stopping at bus stop "
                                 f"{plan.end_stop!r}, where this section ends ({what})")
            return rows, t0, waits, None, ends
        if t0 is None:
            if TRAIN_ID not in sim.getDepartedIDList():
                watch(now, -np.inf, "")
                if now > plan.horizon_s:
                    raise TripFailed(
                        f"the train could not enter the network on edge {plan.first_edge!r} "
                        f"within {plan.max_trip_s:g} s ({what}): its entry lane stays blocked"
                    )
                continue
            t0, odo0 = now, v.getDistance(TRAIN_ID)
            pos0 = plan.chainage_offset_m + v.getLanePosition(TRAIN_ID)
            # guided: keeps to its lane; strategic changes only where the route needs one
            v.setLaneChangeMode(TRAIN_ID, 0 if not plan.lane_changes else 513)
        elif now - t0 > plan.max_trip_s:
            cause = _blocked_cause(libsumo, plan, stand, now) if stand is not None else \
                "it was still moving"
            raise TripFailed(
                f"the train did not reach the end of the route within max_trip_s = "
                f"{plan.max_trip_s:g} s ({what}); last at chainage {rows[-1][1]:.0f} m on "
                f"edge {rows[-1][4]!r}: {cause}"
            )
        stop_id = ""
        at_stop = v.isAtBusStop(TRAIN_ID)
        if at_stop:
            stops = v.getStops(TRAIN_ID, 1)
            stop_id = stops[0].stoppingPlaceID if stops else ""
        speed = v.getSpeed(TRAIN_ID)
        if plan.end_stop:
            if at_stop and stop_id == plan.end_stop:
                if arrived_end is None:
                    arrived_end = now
            elif arrived_end is not None and speed > 0.0:
                close_stand(now)
                return rows, t0, waits, (arrived_end, now), ends
        chain = pos0 + v.getDistance(TRAIN_ID) - odo0  # odometer: never decreases
        if speed < 0.1 and not at_stop:
            signal = _signal_ahead(plan.signals, chain)
            if stand is None:
                stand = {"since": now, "at": chain, "tls": signal}
            elif signal and not stand["tls"]:
                stand["tls"] = signal
        elif stand is not None:
            close_stand(now)
            stand = None
        road = v.getRoadID(TRAIN_ID)
        rows.append((now - t0, chain, speed, v.getAcceleration(TRAIN_ID), road, stop_id))
        watch(now, chain, road)


def _green_end_watch(libsumo, approaches, ends: list):
    """A function ``(now, chainage, road)``, called every step (before the train's insertion
    with chainage -inf), that records in ``ends`` each end of green at the approaches the
    train has not passed yet: ``(time, Approach.index, cars halting on its approach lanes)``.

    A green ends at the first step at which none of the route movement's links of the signal
    shows green (``G``/``g``). The cars halting then (SUMO's halting: slower than 0.1 m/s) are
    the queue that green did not clear: a *cycle failure* when there is any. Only reads of
    SUMO's state (it cannot change the simulation). Each signal's state is read at the steps
    at which SUMO said it would next switch (``getNextSwitch``), so the cost is a few reads a
    cycle, not one a step; an actuated signal that ends a phase early is read at its predicted
    switch, a few steps late. An approach is not observed while the train is on its edge (a
    train standing at a stop there holds cars that are not the signal's queue), before its
    ``from_s`` (the corridor is still filling) or once the train has passed its stop
    line.
    """
    if not approaches:
        return lambda now, chain, road: None
    tl, lane = libsumo.trafficlight, libsumo.lane
    n = len(approaches)
    green: list[bool | None] = [None] * n
    check = [0.0] * n
    first = 0

    def watch(now: float, chain: float, road: str) -> None:
        nonlocal first
        while first < n and approaches[first].chainage_m <= chain:
            first += 1
        for j in range(first, n):
            if now < check[j]:
                continue
            a = approaches[j]
            state = tl.getRedYellowGreenState(a.tls_id)
            check[j] = tl.getNextSwitch(a.tls_id)
            now_green = any(state[i] in "Gg" for i in a.links)
            if green[j] and not now_green and now >= a.from_s and road != a.edge:
                ends.append((now, a.index,
                             sum(lane.getLastStepHaltingNumber(ln) for ln in a.lanes)))
            green[j] = now_green

    return watch


#: What the worker process runs: this module only (``sys.argv``: the caller's ``sys.path`` as
#: JSON, the plan's pickle, the result's pickle).
WORKER_CODE = "import sys, json; sys.path[:0] = json.loads(sys.argv[1]); " \
    "from pipeline.sumo_trip import _worker_main; _worker_main(sys.argv[2], sys.argv[3])"


def _worker_main(plan_file: str, result_file: str) -> None:
    """Entry point of the worker process: one trip, its arrays or its failure pickled to a file."""
    with open(plan_file, "rb") as f:
        plan = pickle.load(f)
    try:
        result: dict[str, Any] = {"ok": run_trip(plan)}
    except TripFailed as exc:
        result = {"error": "simulation", "message": str(exc)}
    with open(result_file, "wb") as f:
        pickle.dump(result, f, protocol=pickle.HIGHEST_PROTOCOL)
