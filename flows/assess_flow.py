"""Prefect flow ``assess-route``: thin tasks over the plain stages of :mod:`pipeline.assess`.

extract (plan the route) -> transform (SUMO trips, vehicle simulations fanned out over
(pattern, strategy, seed)) -> load (atomic Parquet datasets, artifacts, report).

Vehicle runs: one ``simulate-vehicle`` task per day type and strategy, the unit of caching.
The strategies of a day type that are not cached yet (two or more) are simulated together
first, a ``simulate-lanes`` task per sample trip (:func:`pipeline.assess.run_vehicles`: the
lanes of one kernel, each run equal to the strategy's run alone), and their
``simulate-vehicle`` tasks take those runs as their result.

Task runners: a process pool by default (libsumo is not thread-safe; each SUMO trip also runs
in its own child process) that starts a fresh pool when a worker process is killed
(:mod:`flows.runners`), or Dask (``runner="dask"``) on an existing dask.distributed scheduler
(``dask_address``) or a local cluster.

Caching: the simulation tasks' cache keys are the sha256 of the route's input files, the
package version, a hash of the sources of ``models/`` and ``pipeline/``
(:func:`pipeline.provenance.source_hash`) and the task's own arguments (not Prefect's
TASK_SOURCE, which would miss a change deep in ``models/``), so a re-run with the same inputs
and code reuses the stored results and a change to a model recomputes. The damage parts are
keyed on every input file and the vehicle runs they read (:func:`damage_key`): a changed
pavement structure recomputes the damage stage only.
"""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Sequence
from datetime import timedelta

from prefect import flow, get_run_logger, task
from prefect.artifacts import create_markdown_artifact, create_table_artifact
from prefect.cache_policies import NO_CACHE
from prefect.context import FlowRunContext
from prefect.schedules import Cron

from flows.runners import RespawningProcessPoolTaskRunner
from models.errors import InputError
from pipeline import assess, damage, memory
from pipeline.config import RouteConfig, SumoConfig, load_route
from reports.route_data import saturation_note


def traffic_key(context, parameters) -> str:
    """Cache key of a pattern's SUMO trips: inputs, code, version, the jobs (pattern, demand,
    dwell, seed of each trip)."""
    p = parameters
    return assess.provenance_key("traffic", p["input_hashes"], list(p["jobs"]))


def vehicle_key(context, parameters) -> str:
    """Cache key of a day type's vehicle runs: inputs, code, version, strategy and the runs'
    traffic jobs (pattern, trip, demand, dwell, seed).

    The trajectory arguments are determined by the inputs and the jobs, so they are not hashed
    (DataFrames hash badly).
    """
    p = parameters
    return assess.provenance_key("vehicle", p["input_hashes"], p["strategy"], list(p["jobs"]))


def damage_key(context, parameters) -> str | None:
    """Cache key of a damage part: the route's input files (all of them: the pavement
    structures, damage models and timetable are in them), code, version, the part (kind,
    strategy), the run's strategies, horizons and sample trips, and the vehicle runs it reads:
    each run's tag and the file of its path loads (named by the vehicle task's own cache key,
    :class:`pipeline.damage.StoredPathLoads`), so a re-run with unchanged inputs takes the part
    from the cache and a change to anything it reads (a structure, a model, a vehicle run)
    computes it again.

    None (no caching) when a run's path loads are held in memory instead of a file: nothing
    short of hashing the arrays would then say they are the same.
    """
    p = parameters
    runs = []
    for c in p["cases"]:
        pl = c["path_loads"]
        if not isinstance(pl, damage.StoredPathLoads):
            return None
        runs.append([c["tag"], pl.name, pl.nbytes])
    plan = p["plan"]
    return assess.provenance_key("damage", plan.input_hashes, p["kind"], p["strategy"],
                                 list(plan.strategies), list(plan.years), plan.seeds, runs)


CACHE_DAYS = 30

STARTUP_TIMEOUT_S = 180
"""Longest wait for the temporary Prefect server to start [s]."""

KILL_WORKER_ONCE = "TRACKWEAR_TEST_KILL_WORKER_ONCE"
"""Fault injection for tests: ``"<task name>:<marker file>"`` makes the first worker process
that runs that task (and creates the marker file) SIGKILL itself half a second into it, as the
out-of-memory killer would."""


def _fault_injection(task_name: str) -> None:
    import signal
    import threading

    spec = os.environ.get(KILL_WORKER_ONCE, "")
    name, _, marker = spec.partition(":")
    if name != task_name or not marker:
        return
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:  # another worker was killed already
        return
    threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGKILL)).start()


def _trim_worker(task, task_run, state) -> None:
    """Task hook (completed or failed), run in the worker process: return the task's freed
    memory to the system (:func:`pipeline.memory.trim`) before the worker waits for the next
    task."""
    memory.trim()


TRIM = {"on_completion": [_trim_worker], "on_failure": [_trim_worker]}
"""The hooks of the tasks that run in worker processes."""


@task(name="plan-route", cache_policy=NO_CACHE)
def plan_route(route_dir: str, strategies: Sequence[str], years: Sequence[int] | None,
               seeds: int | None) -> assess.Plan:
    """Read the route, its timetable and passes; list the jobs."""
    return assess.prepare(route_dir, strategies, years, seeds)


def retry_unless_bad_input(task, task_run, state) -> bool:
    """Retry condition of the SUMO task: a crashed or killed worker process may succeed in a
    fresh one; bad input (an :class:`models.errors.InputError`, e.g. a route file SUMO rejects)
    never does, so it fails at once instead of after a retry."""
    try:
        exc = state.result(raise_on_failure=False)
    except Exception:  # the result cannot be read: let the retry policy decide
        return True
    return not isinstance(exc, InputError)


@task(name="simulate-traffic", task_run_name="traffic {pattern} trips {trips}",
      cache_key_fn=traffic_key, cache_expiration=timedelta(days=CACHE_DAYS),
      persist_result=True, retries=1, retry_delay_seconds=2,
      retry_condition_fn=retry_unless_bad_input, **TRIM)
def simulate_traffic(sumo: SumoConfig, input_hashes: dict, pattern: str, trips: list,
                     jobs: list, cache_dir: str | None = None) -> list:
    """The SUMO sample trips of a pattern, one after the other (``input_hashes``, the traffic
    stage's :func:`pipeline.assess.stage_hashes`, keys the cache; ``trips`` names the task).

    One task per pattern, not per trip, for the reason :func:`simulate_vehicle` gives: a demo
    trip is 1-3 s of SUMO, a Prefect task about 0.1 s on top. Each trip still runs in a
    SUMO worker process of its own.
    """
    return [assess.run_traffic(sumo, job, cache_dir=cache_dir) for job in jobs]


@task(name="simulate-vehicle",
      task_run_name="simulate {day_type} {strategy} ({n_runs} trips)",
      cache_key_fn=vehicle_key, cache_expiration=timedelta(days=CACHE_DAYS),
      persist_result=True, **TRIM)
def simulate_vehicle(config: RouteConfig, input_hashes: dict, day_type: str, strategy: str,
                     n_runs: int, jobs: list, trajectories: list,
                     precomputed: list | None = None) -> list:
    """The train with one damper strategy over every sample trip of a day type
    (``input_hashes``, the vehicle stage's :func:`pipeline.assess.stage_hashes`, and the runs'
    traffic ``jobs`` key the cache; ``n_runs`` names the task).

    ``trajectories`` holds one list per pattern, in the order the patterns first appear in
    ``jobs``. One task per day type and strategy, not per trip:
    a Prefect task costs about 0.1 s of wall time on top of its work here
    (``bench/prefect_overhead.py``) and a demo vehicle run one or two seconds. A new strategy
    still runs only its own tasks; a changed pavement, none.

    ``precomputed``: the results of :func:`simulate_lanes` for the day type's sample trips,
    which simulated this strategy with others (then ``trajectories`` may be empty; not part of the
    cache key: the runs are the same, to the bit).
    """
    _fault_injection("simulate-vehicle")
    if precomputed is not None:
        # the runs were simulated with the day type's other strategies (simulate_lanes, one
        # task per sample trip, in the order of jobs); their path loads are stored under this
        # task's cache key already
        cases = [c for part in precomputed for c in part[strategy]]
        if len(cases) != len(jobs):
            raise RuntimeError(f"{len(jobs)} runs but {len(cases)} simulated with the lanes")
        return cases
    flat = [t for bundle in trajectories for t in bundle]
    if len(flat) != len(jobs):
        raise RuntimeError(f"{len(jobs)} runs but {len(flat)} trajectories")
    # each run's path loads go to a file of their own, under this task's cache key: the
    # result (what the flow's process holds and the cache keeps) names the file
    key = vehicle_key(None, {"input_hashes": input_hashes, "strategy": strategy, "jobs": jobs})
    store = damage.PathLoadStore()
    cases = []
    for i, (job, t) in enumerate(zip(jobs, flat)):
        case = assess.run_vehicle(config, job["pattern"], strategy, job["trip"], t)
        case["path_loads"] = store.put(key, i, case["path_loads"])
        cases.append(case)
    return cases


@task(name="simulate-lanes",
      task_run_name="lanes {day_type} {pattern} trip {trip} ({n_strategies} strategies)",
      cache_policy=NO_CACHE, **TRIM)
def simulate_lanes(config: RouteConfig, day_type: str, pattern: str, trip: int,
                   n_strategies: int, strategies: list, index: int, keys: list,
                   trajectories: list, position: int) -> dict:
    """Several strategies' runs over one sample trip at once
    (:func:`pipeline.assess.run_vehicles`, the lanes of one kernel): ``{strategy: [case]}``.

    ``trajectories`` is the trip's pattern's traffic result, the trip at ``position``. Not
    cached itself: its runs become the results of the strategies' own
    :func:`simulate_vehicle` tasks (``precomputed``), cached under their keys; each run's path
    loads are stored under its strategy's key (``keys``) at the trip's place ``index`` in the
    day type's runs, where :func:`simulate_vehicle` would have stored them.
    """
    _fault_injection("simulate-lanes")
    store = damage.PathLoadStore()
    cases = assess.run_vehicles(config, pattern, strategies, trip, trajectories[position])
    return {s: [dict(case, path_loads=store.put(key, index, case["path_loads"]))]
            for s, key, case in zip(strategies, keys, cases)}


@task(name="compute-damage", task_run_name="damage {kind} {strategy}",
      cache_key_fn=damage_key, cache_expiration=timedelta(days=CACHE_DAYS),
      persist_result=True, **TRIM)
def compute_damage(kind: str, plan: assess.Plan, strategy: str, cases: list) -> dict:
    """One strategy's part of the damage stage (guided, or the wander comparison); its cache
    key is :func:`damage_key`."""
    return assess.damage_part(kind, plan, strategy, cases)


@task(name="assemble-datasets", cache_policy=NO_CACHE)
def assemble_datasets(plan: assess.Plan, trajectories: list, cases: list,
                      damage_frames: dict) -> dict:
    """Reduce the stage results to the run's datasets."""
    return assess.finish(plan, trajectories, cases, damage_frames)


@task(name="write-datasets", cache_policy=NO_CACHE)
def write_datasets(out_dir: str, plan: assess.Plan, frames: dict, run_id: str,
                   started_at: dt.datetime) -> None:
    """Write all partitions atomically, the runs row last."""
    assess.write_outputs(out_dir, plan, frames, run_id, started_at,
                         dt.datetime.now(dt.UTC))


@task(name="build-report", cache_policy=NO_CACHE)
def build_report(out_dir: str, route: str, run_id: str) -> str:
    """The PDF report of the run."""
    from reports.route_report import build_report as _build

    return str(_build(out_dir, route, run_id))


def _cached(key: str) -> bool:
    """Whether :func:`simulate_vehicle` has a live cached result under ``key`` (Prefect's
    result store, as the task's own cache lookup reads it). A wrong answer costs time only:
    a cached strategy simulated with the others is then taken from the cache all the same, and
    one thought cached but not runs alone."""
    from prefect.results import get_result_store

    try:
        return bool(get_result_store().update_for_task(simulate_vehicle).exists(key))
    except Exception:  # pragma: no cover - any failure to read the store: simulate it
        return False


def _take(futures: list) -> list:
    """The futures' values, in order; each future is dropped from ``futures`` as soon as its
    value is taken. A process-pool task's future keeps the task's pickled result for as long
    as it lives, besides the value: an 18 km route's 480 vehicle runs carry 0.7 GB of path
    loads, which the futures would hold a second time."""
    out = []
    for i, f in enumerate(futures):
        out.append(f.result())
        futures[i] = None
    return out


def _with_path_loads(bundles: list, calls: list, plan: assess.Plan, t_bundles: list,
                     rerun) -> list:
    """The vehicle tasks' results, each with the files of its runs' path loads.

    A cached result names files under ``$TRACKWEAR_CACHE/path_loads``
    (:class:`pipeline.damage.PathLoadStore`); when that folder was cleared (or pruned) since
    the result was cached, the task runs again with ``rerun(day type, strategy, jobs,
    trajectories)`` (a cache refresh), which writes them anew. ``calls`` holds each task's
    (day type, strategy, jobs) and ``t_bundles`` the traffic tasks' results, a pattern's trips
    in each, in the order of the plan's patterns.
    """
    patterns = list(dict.fromkeys(j["pattern"] for j in plan.traffic_jobs))
    by_pattern = dict(zip(patterns, t_bundles))
    redo = {}
    for i, bundle in enumerate(bundles):
        if not all(c["path_loads"].available() for c in bundle
                   if isinstance(c["path_loads"], damage.StoredPathLoads)):
            day, s, jobs = calls[i]
            get_run_logger().warning(
                "simulate %s %s: the cached runs' path loads are gone from %s; simulating "
                "again", day, s, damage.PathLoadStore().root)
            redo[i] = rerun(day, s, jobs, [by_pattern[p] for p in
                                           dict.fromkeys(j["pattern"] for j in jobs)])
    for i, fut in redo.items():
        bundles[i] = fut.result()
    return bundles


def _in_flight(submit, limit: int | None):
    """``submit`` that first waits until fewer than ``limit`` of the futures it returned are
    unfinished (no limit: ``submit`` itself).

    Prefect's process-pool task runner pickles a task's arguments as soon as it is submitted
    and keeps the bytes until the task has run: eight damage parts of an 18 km route submitted
    at once would hold all their vehicle runs' path loads a second time (84 MB a part). With
    ``limit`` = the pool's workers, a part is pickled when a worker is about to be free.
    """
    if not limit:
        return submit
    from prefect.futures import as_completed

    pending: list = []

    def call(*args, **kwargs):
        while len(pending) >= limit:
            pending.remove(next(as_completed(pending)))
        fut = submit(*args, **kwargs)
        pending.append(fut)
        return fut

    return call


def _progress(futures: list, label: str) -> None:
    """A progress bar (stderr) over the simulation tasks as they finish."""
    from prefect.futures import as_completed
    from tqdm import tqdm

    with tqdm(total=len(futures), desc=label, unit="task", mininterval=1.0,
              disable=None) as bar:  # disable=None: no bar when stderr is not a terminal
        for _ in as_completed(futures):
            bar.update(1)


def _artifacts(plan: assess.Plan, frames: dict, run_id: str) -> None:
    """A table of the headline model's route values at the longest horizon, and a summary."""
    dmg_cfg = plan.config.damage
    h = max(plan.years)
    rk = frames["rankings"]
    rk = rk[(rk.damage_model == dmg_cfg.headline) & (rk.seed == -1) & (rk.horizon_years == h)
            & (rk.wander_sd_m == dmg_cfg.wander_sd_m)]
    table = [{k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()}
             for r in rk[["strategy", "distress", "route_value", "unit", "valid"]]
             .to_dict("records")]
    key = f"{plan.route}-damage".lower().replace("_", "-")
    create_table_artifact(table=table, key=key, description=(
        f"{dmg_cfg.headline}: worst segment's 95th-percentile location at {h} years, run "
        f"{run_id}"))
    valid = rk[rk.valid.astype(bool) & rk.distress.isin(("total_rut", "delta_granular",
                                                          "permanent_deformation"))]
    if len(valid):
        best = valid.sort_values("route_value").iloc[0]
        line = (f"least rut at {h} years ({dmg_cfg.headline}, valid results only): "
                f"**{best.strategy}** ({best.route_value:.2f} {best.unit})")
    else:
        line = f"no recommendation: every {dmg_cfg.headline} route value is outside calibration"
    md = (f"# {plan.parameters.get('route_title', plan.route)}: run {run_id}\n\n"
          f"* strategies: {', '.join(plan.strategies)}\n* horizons: {list(plan.years)} years\n"
          f"* sample trips per pattern: {plan.seeds}\n* {line}\n")
    create_markdown_artifact(markdown=md, key=f"{plan.route}-summary".lower().replace("_", "-"))


def make_task_runner(runner: str = "process", dask_address: str | None = None,
                     workers: int | None = None):
    """The task runner for ``runner`` ("process" or "dask").

    The process pool starts afresh when the kernel kills one of its workers, and resubmits the
    tasks lost with it (:class:`flows.runners.RespawningProcessPoolTaskRunner`); Dask
    reschedules a lost worker's tasks itself.
    """
    if runner == "process":
        return RespawningProcessPoolTaskRunner(max_workers=workers or min(2, os.cpu_count() or 1))
    if runner == "dask":
        from prefect_dask import DaskTaskRunner

        if dask_address:
            return DaskTaskRunner(address=dask_address)
        return DaskTaskRunner(cluster_kwargs={"n_workers": workers or min(2, os.cpu_count() or 1),
                                              "threads_per_worker": 1, "processes": True,
                                              "dashboard_address": None})
    raise ValueError(f"runner must be 'process' or 'dask', got {runner!r}")


@flow(name="assess-route", flow_run_name="assess {route_dir}", log_prints=True)
def assess_route(route_dir: str, out_dir: str = "out",
                 strategies: Sequence[str] = assess.STRATEGIES,
                 years: Sequence[int] | None = None, seeds: int | None = None,
                 run_id: str | None = None, report: bool = True,
                 use_cache: bool = True) -> str:
    """Assess one route end to end; returns the run id."""
    from pipeline import datasets

    logger = get_run_logger()
    started = dt.datetime.now(dt.UTC)
    run_id = datasets.check_name("run_id", run_id or assess.new_run_id(started))
    route_dir = str(route_dir)
    on_failure = (lambda route: _report_failure(out_dir, route, run_id)) if report else None
    with assess.RunRecorder(out_dir, route_dir, run_id, started, on_failure) as rec:
        plan = rec.plan = plan_route(route_dir, list(strategies), list(years) if years else None,
                                     seeds)
        opts = {} if use_cache else {"refresh_cache": True}
        traffic = simulate_traffic.with_options(**opts)
        vehicle = simulate_vehicle.with_options(**opts)
        # each stage is keyed on what it reads (pipeline.assess.stage_hashes): a change of the
        # pavement structures or damage models recomputes no simulation
        t_hashes, v_hashes = plan.stage_hashes["traffic"], plan.stage_hashes["vehicle"]

        damage.PathLoadStore().prune((CACHE_DAYS + 1) * 86400.0)
        calls: list = []  # (day type, strategy, jobs) of each vehicle task, in order

        def submit_vehicle(day, s, jobs, tfs, task=vehicle, precomputed=None):
            if precomputed is not None:
                return task.submit(plan.config, v_hashes, day, s, len(jobs), jobs, [],
                                   precomputed)
            return task.submit(plan.config, v_hashes, day, s, len(jobs), jobs, tfs)

        lanes: dict = {}  # day type -> (strategies simulated together, a future per trip)

        def lanes_call(day, jobs, tfs):
            # the day type's strategies whose runs are not cached, together (if they are
            # two or more), one task per sample trip
            if day not in lanes:
                keys = {s: vehicle_key(None, {"input_hashes": v_hashes, "strategy": s,
                                              "jobs": jobs}) for s in plan.strategies}
                todo = [s for s in plan.strategies if not (use_cache and _cached(keys[s]))]
                futures = []
                if len(todo) >= 2:
                    by_pattern = dict(zip(dict.fromkeys(j["pattern"] for j in jobs), tfs))
                    seen: dict = {}
                    for i, job in enumerate(jobs):  # a task per trip, in the order of jobs
                        k = seen[job["pattern"]] = seen.get(job["pattern"], -1) + 1
                        futures.append(simulate_lanes.submit(
                            plan.config, day, job["pattern"], job["trip"], len(todo), todo,
                            i, [keys[s] for s in todo], by_pattern[job["pattern"]], k))
                else:
                    todo = []
                lanes[day] = (todo, futures)
            return lanes[day]

        def vehicle_call(day, s, jobs, tfs):
            calls.append((day, s, jobs))
            todo, futures = lanes_call(day, jobs, tfs)
            return submit_vehicle(day, s, jobs, tfs,
                                  precomputed=futures if s in todo else None)

        def gather(traj_futures, case_futures):
            _progress(traj_futures + case_futures, f"{plan.route}: simulations")
            t_bundles = _take(traj_futures)
            return t_bundles, _with_path_loads(
                _take(case_futures), calls, plan, t_bundles,
                lambda day, s, jobs, tfs: submit_vehicle(
                    day, s, jobs, tfs, vehicle.with_options(refresh_cache=True)))

        trajectories, cases = assess.simulate_all(
            plan, lambda p, jobs: traffic.submit(plan.config.sumo, t_hashes, p,
                                                 [j["trip"] for j in jobs], jobs),
            vehicle_call, gather, bundled=True)
        logger.info("simulated %d trips and %d vehicle runs", len(trajectories), len(cases))
        memory.trim()  # the futures' pickled results, dropped as the values were taken
        # the damage parts start on fresh workers, without what the SUMO and vehicle tasks
        # left in theirs (the train kernels, the road and demand caches)
        _recycle_workers(logger, "simulations")
        # release: each run's path loads are freed once no damage part needs them; a part's
        # runs are pickled when it is submitted, so no more are submitted than can run
        workers = getattr(FlowRunContext.get().task_runner, "max_workers", None)
        submit = _in_flight(compute_damage.with_options(**opts).submit, workers)
        dmg = assess.damage_all(  # a part reads only its runs' tags and path loads
            plan, cases, lambda kind, p, s, cs: submit(kind, p, s, [
                {"tag": c["tag"], "path_loads": c["path_loads"]} for c in cs]),
            _take, release=True)
        logger.info("computed the damage stage")
        # no task is submitted after this one: the idle workers' memory (the modules,
        # kernels and caches of the simulations and damage parts) would stay through the
        # flow's own assembling, writing and reporting
        _recycle_workers(logger, "damage stage")
        frames = assemble_datasets(plan, trajectories, cases, dmg)
        logger.info("assembled %d datasets", len(frames))
        if note := saturation_note(frames["traffic"]):
            logger.warning(note)
        # the vehicle runs' frames and the damage parts are in the frames now: free them
        # before writing and reporting
        del trajectories, cases, dmg
        memory.trim()
        write_datasets(out_dir, plan, frames, run_id, started)
        logger.info("wrote the datasets of run %s to %s", run_id, out_dir)
        _artifacts(plan, frames, run_id)
        del frames  # the report reads the Parquet it was written to
        memory.trim()
        if report:
            path = build_report(out_dir, plan.route, run_id)
            logger.info("report: %s", path)
        return run_id


def _recycle_workers(logger, after: str) -> None:
    """End the flow's idle worker processes (a process pool's; a Dask cluster keeps its own):
    a later task would start fresh ones (:meth:`flows.runners.RespawningProcessPoolTaskRunner
    .recycle_workers`)."""
    recycle = getattr(FlowRunContext.get().task_runner, "recycle_workers", None)
    if recycle is not None:
        logger.info("ended %d idle worker processes after the %s", recycle(), after)


def _report_failure(out_dir, route: str, run_id: str) -> None:
    """A failed run still gets a report that says so (best effort: the error is what matters)."""
    try:
        from reports.route_report import build_report as _build

        _build(out_dir, route, run_id)
    except Exception as exc:  # pragma: no cover - never hide the run's own error
        get_run_logger().warning("could not write the failure report: %s", exc)


def _ensure_api() -> None:
    """Without PREFECT_API_URL, start one temporary server and export its URL.

    Otherwise the flow and each worker process would start a temporary server of its own
    (about 8 s each on this class of machine); workers inherit the exported URL.
    """
    from prefect.settings import PREFECT_API_URL

    if os.environ.get("PREFECT_API_URL"):
        _global_settings_from_environment()
        return
    if PREFECT_API_URL.value():
        return
    # no telemetry: a nightly run may have no network, and a failed report is an ERROR line
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    from prefect.server.api.server import SubprocessASGIServer
    from prefect.settings import PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS

    server = SubprocessASGIServer()
    # Prefect waits 20 s by default; a first start (database migrations) on a loaded 2-core
    # machine takes 25-40 s, and a nightly run must not fail for that
    server.start(timeout=max(STARTUP_TIMEOUT_S, PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS.value()))
    os.environ["PREFECT_API_URL"] = server.api_url
    _global_settings_from_environment()


def _global_settings_from_environment() -> None:
    """Rebuild Prefect's global settings from the environment, when they lack its API URL.

    Prefect reads its settings once, at import. A URL exported later is in the environment but
    not in the global settings, which a thread without the flow's settings context reads; if
    Prefect's events worker is first used from such a thread it finds no API and starts a
    temporary server of its own (``prefect.events.worker.EventsWorker.instance``), which can
    outlive its process. The test sessions, which export their shared server's URL after
    import, left such a server behind in about 1 run of 3.
    """
    from prefect import context

    if context.GLOBAL_SETTINGS_CONTEXT.settings.api.url != os.environ.get("PREFECT_API_URL"):
        context.refresh_global_settings_context()


def run(route_dir, out_dir="out", strategies=assess.STRATEGIES, years=None, seeds=None,
        runner="process", dask_address=None, workers=None, run_id=None, report=True,
        use_cache=True, checked=False) -> str:
    """Run the flow with the chosen task runner (the CLI's ``run``).

    The inputs are checked first (:func:`pipeline.assess.prepare`): bad input raises before a
    Prefect server starts or anything is written. A scheduled run, which calls the flow itself,
    records a failure of that check as a failed run instead.
    """
    if not checked:  # the CLI has checked already
        assess.prepare(route_dir, strategies, years, seeds)
    _ensure_api()
    f = assess_route.with_options(task_runner=make_task_runner(runner, dask_address, workers))
    with _api_in_settings():
        return f(route_dir=str(route_dir), out_dir=str(out_dir), strategies=list(strategies),
                 years=list(years) if years else None, seeds=seeds, run_id=run_id,
                 report=report, use_cache=use_cache)


def _api_in_settings():
    """Put the API URL into Prefect's settings context for the flow run.

    Task runners ship the settings context, not the environment, to their workers: a Dask
    worker process started elsewhere (``dask worker``) knows the flow's API only from it. A URL
    exported after Prefect read its settings (:func:`_ensure_api`) is in the environment but
    not in those settings, and each such worker would start a temporary Prefect server of its
    own, report its task runs there, and leave that server behind if it is killed.
    """
    from prefect.settings import PREFECT_API_URL, temporary_settings

    url = os.environ.get("PREFECT_API_URL") or PREFECT_API_URL.value()
    return temporary_settings(updates={PREFECT_API_URL: url})


def deployments_for(route_dirs: Sequence[str], out_dir: str = "out"):
    """One deployment of ``assess-route`` per route, scheduled by its ``[schedule]`` cron."""
    deps = []
    for rd in route_dirs:
        cfg = load_route(rd)
        deps.append(assess_route.to_deployment(
            name=cfg.name, schedule=Cron(cfg.schedule.cron, timezone=cfg.schedule.timezone),
            parameters={"route_dir": str(cfg.route_dir), "out_dir": str(out_dir)},
            description=f"Nightly assessment of {cfg.title}", tags=["trackwear", cfg.name]))
    return deps


def serve(route_dirs: Sequence[str], out_dir: str = "out", register_only: bool = False):
    """Create one scheduled deployment per route on the Prefect server and serve them.

    Needs a Prefect server (``prefect server start``; set PREFECT_API_URL): the temporary
    server that a bare flow run starts cannot schedule. ``register_only`` applies the
    deployments and returns their ids without serving.
    """
    deps = deployments_for(route_dirs, out_dir)
    if register_only:
        return [d.apply() for d in deps]
    from prefect import serve as prefect_serve

    prefect_serve(*deps)
    return []
