"""The nightly pipeline end to end (issue 6): Prefect flow, Dask runner, serve, atomicity, CLI.

One real Prefect server for the session (``prefect_server`` in conftest). The route is the demo
route with its day cut into one band per day type, so a run is 2 patterns x 1 trip.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from pipeline import assess, datasets, schemas, timetable

from .conftest import DEMO

STRATS = ["passive", "improved-sh-gh-add"]
NAMES = ("trajectories", "traffic", "wheel_loads", "comfort", "spectra", "damage", "runs")


def small_route(dst: Path, name: str = "small") -> Path:
    """The demo route with one time band per day type (06-22 h) and its own name."""
    shutil.copytree(DEMO, dst)
    toml = dst / "route.toml"
    text = toml.read_text()
    text = re.sub(r"\[\[timetable\.time_bands\]\]\n(?:[^\[\n].*\n|\n)*", "", text)
    text = re.sub(r"\[\[sumo\.demand\]\]\n(?:[^\[\n].*\n|\n)*", "", text)
    text = text.replace('name = "demo"', f'name = "{name}"', 1)
    # the wander comparison is tested in test_damage_stage; here it would only add time
    text = text.replace("compare_wander_sd_m = 0.25", "compare_wander_sd_m = 0.0")
    text += """
[[timetable.time_bands]]
name = "day"
start = "06:00:00"
end = "22:00:00"

[[sumo.demand]]
day_type = "weekday"
band = "day"
vehicles_per_hour = 900

[[sumo.demand]]
day_type = "weekend"
band = "day"
vehicles_per_hour = 500
"""
    toml.write_text(text)
    return dst


@pytest.fixture(scope="module")
def route(tmp_path_factory):
    return small_route(tmp_path_factory.mktemp("routes") / "small")


@pytest.fixture(scope="module")
def process_run(route, tmp_path_factory, prefect_server):
    from flows import assess_flow

    out = tmp_path_factory.mktemp("out-process")
    run_id = assess_flow.run(route, out, strategies=STRATS, seeds=1, runner="process",
                             run_id="process-run", report=True, use_cache=False)
    return out, run_id


def assert_same_data(out_a, run_a, out_b, run_b, names=NAMES[:-1]):
    """The datasets ``names`` of run ``run_a`` under ``out_a`` and of ``run_b`` under ``out_b``
    are equal, exactly, but for the run id."""
    for name in names:
        a = datasets.read(out_a, name, route="small", run_id=run_a).drop(columns=["run_id"])
        b = datasets.read(out_b, name, route="small", run_id=run_b).drop(columns=["run_id"])
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def frames(out, run_id):
    return {n: datasets.read(out, n, route="small", run_id=run_id) for n in NAMES}


def test_end_to_end_datasets_schemas_and_passes(process_run, route):
    out, run_id = process_run
    f = frames(out, run_id)
    for name in NAMES:
        part = out / "datasets" / name / "route=small" / f"run_id={run_id}" / "part-0.parquet"
        assert part.exists(), name
        sch = pq.read_schema(part)
        want = schemas.schema(name)
        assert sch.names == want.names and sch.types == want.types, name
        assert json.loads(sch.metadata[b"trackwear.units"].decode()) == schemas.units(name)
        assert len(f[name]) > 0, name
    assert f["runs"].status.tolist() == ["succeeded"]
    # one traffic row per SUMO sample trip, its trip time the trajectory's
    traj = f["trajectories"].groupby(["pattern", "trip"]).time_s.max()
    tr = f["traffic"].set_index(["pattern", "trip"]).sort_index()
    assert tr.index.equals(traj.sort_index().index)
    np.testing.assert_allclose(tr.trip_s, traj.sort_index())
    # passes as the timetable says (288 a day, every day)
    feed = timetable.read_feed(route / "gtfs")
    exp = timetable.passes_by_horizon(feed, "ART1", 0, "2027-01-01", horizons_years=(1, 5, 10))
    dmg = f["damage"]
    for h, n in zip(exp.horizon_years, exp.passes):
        assert set(dmg[dmg.horizon_years == h].passes) == {int(n)}
    assert set(dmg[dmg.horizon_years == 1].passes) == {105_120}
    # the PDF report of the run was written
    assert (out / "reports" / "small" / f"{run_id}.pdf").stat().st_size > 10_000


def test_damage_decreases_where_dynamic_load_decreases(process_run):
    out, run_id = process_run
    dmg = datasets.read(out, "damage", route="small", run_id=run_id)
    dmg = dmg[dmg.damage_model == "paper"]  # the paper's segment model: eq 7 on rms loads
    wl = datasets.read(out, "wheel_loads", route="small", run_id=run_id)
    load = wl.groupby(["strategy", "segment_id"]).rms_dynamic_load_kn.mean().unstack(0)
    d10 = dmg[dmg.horizon_years == 10].set_index(["segment_id", "strategy"]).delta_p_mm.unstack()
    lower_load = load["improved-sh-gh-add"] < load["passive"]
    lower_damage = d10["improved-sh-gh-add"] < d10["passive"]
    # per segment, the governing load decides: same sign of change for load and damage
    gov = dmg[dmg.horizon_years == 10].set_index(["segment_id", "strategy"]).dynamic_load_kn.unstack()
    np.testing.assert_array_equal(gov["improved-sh-gh-add"] < gov["passive"], lower_damage)
    assert lower_load.index.equals(lower_damage.index)
    # the road is fixed: the same spots, so segments differ but each is reproducible
    assert d10["passive"].nunique() > 1


def _prefect_servers_with(marker: str) -> list[int]:
    """Pids of Prefect server processes whose environment holds ``marker``."""
    import psutil

    pids = []
    for p in psutil.process_iter(["cmdline"]):
        try:
            if "prefect.server" in " ".join(p.info["cmdline"] or ()) and marker in "".join(
                    f"{k}={v}" for k, v in p.environ().items()):
                pids.append(p.pid)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return pids


@pytest.fixture
def dask_cluster(tmp_path):
    """An external ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, started
    as an operator would, with no Prefect settings in their environment (the flow's API reaches
    them in the task's settings). Yields (address, marker) and stops them."""
    import os
    import socket
    import time

    from distributed import Client

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    marker = str(tmp_path / "dask-worker-home")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env["PREFECT_HOME"] = marker  # a worker's own temporary server would carry this
    dask = Path(sys.executable).with_name("dask")
    addr = f"tcp://127.0.0.1:{port}"
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker-0", "worker-1")]
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], env=env, stdout=logs[0],
                              stderr=subprocess.STDOUT)]
    try:
        procs += [subprocess.Popen([str(dask), "worker", addr, "--nthreads", "1", "--host",
                                    "127.0.0.1", "--no-dashboard"], env=env, stdout=log,
                                   stderr=subprocess.STDOUT) for log in logs[1:]]
        deadline = time.monotonic() + 120
        while True:
            try:
                with Client(addr, timeout=5) as c:
                    if len(c.scheduler_info()["workers"]) == 2:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, (tmp_path / "scheduler.log").read_text()
            time.sleep(1)
        yield addr, marker
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        for log in logs:
            log.close()


def test_external_dask_workers_give_identical_data_and_report_to_the_flow_api(
        process_run, route, tmp_path, prefect_server, dask_cluster):
    """``dask scheduler`` + 2 ``dask worker`` processes: the same data as the process runner;
    the workers report their task runs to the flow's Prefect API and start no server of their
    own (none is left after they stop)."""
    from flows import assess_flow

    addr, marker = dask_cluster
    out_p, run_p = process_run
    out = tmp_path / "out"
    run_d = assess_flow.run(route, out, strategies=STRATS, seeds=1, runner="dask",
                            dask_address=addr, run_id="dask-run", report=False,
                            use_cache=False)
    assert_same_data(out_p, run_p, out, run_d)
    assert _prefect_servers_with(marker) == []  # while the workers run
    states = _task_states(f"assess {route}")  # the latest run of the route: this one
    assert states["traffic"] == ["Completed"] * 2 and states["simulate"] == ["Completed"] * 4
    # the workers' log: their task runs, and no temporary server
    logs = "".join((tmp_path / f"worker-{i}.log").read_text() for i in range(2))
    assert "Task run 'simulate" in logs and "Starting temporary server" not in logs


def test_failed_run_leaves_no_partial_partitions_and_rerun_completes(route, tmp_path):
    from concurrent.futures import Executor, Future

    class FlakyExecutor(Executor):
        """Runs each call at once; the 4th call (a vehicle run) dies like a lost worker."""

        def __init__(self):
            self.n = 0

        def submit(self, fn, *args, **kwargs):
            self.n += 1
            fut = Future()
            if self.n == 4:
                fut.set_exception(RuntimeError("worker lost"))
            else:
                fut.set_result(fn(*args, **kwargs))
            return fut

    with pytest.raises(RuntimeError, match="worker lost"):
        assess.assess(route, tmp_path, strategies=STRATS, seeds=1, run_id="r1",
                      executor=FlakyExecutor())
    runs = datasets.read(tmp_path, "runs", route="small", run_id="r1")
    assert runs.status.tolist() == ["failed"] and "worker lost" in runs.error.iloc[0]
    for name in NAMES[:-1]:
        assert not (tmp_path / "datasets" / name).exists(), name
    assert not (tmp_path / ".staging").exists()
    assess.assess(route, tmp_path, strategies=STRATS, seeds=1, run_id="r1")
    runs = datasets.read(tmp_path, "runs", route="small", run_id="r1")
    assert runs.status.tolist() == ["succeeded"]
    assert len(datasets.read(tmp_path, "damage", route="small", run_id="r1")) > 0


def test_rerun_same_inputs_same_data(route, tmp_path):
    a = tmp_path / "a"
    b = tmp_path / "b"
    assess.assess(route, a, strategies=["passive"], seeds=1, run_id="x")
    assess.assess(route, b, strategies=["passive"], seeds=1, run_id="x")
    for name in NAMES[:-1]:
        pd.testing.assert_frame_equal(datasets.read(a, name), datasets.read(b, name),
                                      check_exact=True)


def test_flow_failure_in_a_task_records_failed_run(route, tmp_path, prefect_server):
    from flows import assess_flow

    bad = tmp_path / "bad"
    shutil.copytree(route, bad)
    toml = bad / "route.toml"
    toml.write_text(toml.read_text().replace('"EB3"', '"EB3X"', 1))
    # the flow itself, as a scheduled deployment runs it (``run`` checks the inputs before)
    with pytest.raises(Exception, match="EB3X"):
        assess_flow.assess_route(str(bad), str(tmp_path / "out"), strategies=["passive"],
                                 seeds=1, run_id="bad-run", report=False, use_cache=False)
    runs = datasets.read(tmp_path / "out", "runs", route="small", run_id="bad-run")
    assert runs.status.tolist() == ["failed"] and "EB3X" in runs.error.iloc[0]
    assert not (tmp_path / "out" / "datasets" / "damage").exists()


def test_run_on_bad_input_fails_before_writing_anything(route, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(route, bad)
    toml = bad / "route.toml"
    toml.write_text(toml.read_text().replace('"EB3"', '"EB3X"', 1))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "flows.cli", "run", str(bad), "--out", str(out)],
                       capture_output=True, text=True, timeout=240)
    assert r.returncode == 2
    assert "route.toml" in r.stderr and "EB3X" in r.stderr
    assert not out.exists()


def test_serve_registers_scheduled_deployment(route, prefect_server):
    cli = [sys.executable, "-m", "flows.cli", "serve", str(route), "--register-only"]
    r = subprocess.run(cli, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    from prefect.client.orchestration import get_client

    async def read():
        async with get_client() as client:
            return await client.read_deployment_by_name("assess-route/small")

    import asyncio

    dep = asyncio.run(read())
    crons = [s.schedule.cron for s in dep.schedules]
    assert crons == ["30 1 * * *"]
    assert dep.parameters["route_dir"] == str(route.resolve())


def test_validate_names_file_and_field(route, tmp_path):
    ok = subprocess.run([sys.executable, "-m", "flows.cli", "validate", str(route)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "OK" in ok.stdout
    bad = tmp_path / "bad"
    shutil.copytree(route, bad)
    toml = bad / "route.toml"
    toml.write_text(toml.read_text().replace("slab_thickness_m = 0.52", "slab_thickness_m = -1", 1))
    r = subprocess.run([sys.executable, "-m", "flows.cli", "validate", str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "route.toml" in r.stderr and "segments[0].slab_thickness_m" in r.stderr
    assert "Traceback" not in r.stderr


def test_sumo_task_retries_a_crash_but_not_bad_input():
    from prefect.states import Failed

    from flows.assess_flow import retry_unless_bad_input, simulate_traffic
    from pipeline.traffic import TrafficConfigError, TrafficSimulationError

    assert simulate_traffic.retries == 1
    assert simulate_traffic.retry_condition_fn is retry_unless_bad_input
    bad = Failed(data=TrafficConfigError("unknown edge 'EB3X'"))
    crash = Failed(data=TrafficSimulationError("the SUMO worker process failed (exit -9)"))
    assert retry_unless_bad_input(simulate_traffic, None, bad) is False
    assert retry_unless_bad_input(simulate_traffic, None, crash) is True


def _task_runs_by_name(flow_run_name: str) -> dict[str, str]:
    """State name of each task run of the latest flow run called ``flow_run_name``."""
    return dict(_task_runs(flow_run_name))


def _task_runs(flow_run_name: str) -> list[tuple[str, str]]:
    """(name, state name) of every task run of the latest flow run called ``flow_run_name``."""
    import asyncio

    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import (
        FlowRunFilter,
        FlowRunFilterName,
        TaskRunFilter,
        TaskRunFilterFlowRunId,
    )
    from prefect.client.schemas.sorting import FlowRunSort

    async def read():
        async with get_client() as client:
            runs = await client.read_flow_runs(
                flow_run_filter=FlowRunFilter(name=FlowRunFilterName(any_=[flow_run_name])),
                sort=FlowRunSort.START_TIME_DESC, limit=1)
            assert runs, flow_run_name
            return await client.read_task_runs(task_run_filter=TaskRunFilter(
                flow_run_id=TaskRunFilterFlowRunId(any_=[runs[0].id])))

    return [(tr.name, tr.state.name if tr.state else "?") for tr in asyncio.run(read())]


def _flow_run_messages(flow_run_name: str, run_id: str) -> list[str]:
    """The log messages (the flow's and its tasks', in order) of the flow run called
    ``flow_run_name`` that wrote the datasets of ``run_id``."""
    import asyncio

    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import (
        FlowRunFilter,
        FlowRunFilterName,
        LogFilter,
        LogFilterFlowRunId,
    )
    from prefect.client.schemas.sorting import LogSort

    async def messages(client, flow_run_id) -> list[str]:
        out: list[str] = []
        while True:
            page = await client.read_logs(log_filter=LogFilter(
                flow_run_id=LogFilterFlowRunId(any_=[flow_run_id])),
                sort=LogSort.TIMESTAMP_ASC, offset=len(out), limit=200)
            out += [log.message for log in page]
            if len(page) < 200:
                return out

    async def read():
        async with get_client() as client:
            runs = await client.read_flow_runs(
                flow_run_filter=FlowRunFilter(name=FlowRunFilterName(any_=[flow_run_name])))
            for run in runs:
                found = await messages(client, run.id)
                if any(m.startswith(f"wrote the datasets of run {run_id} ") for m in found):
                    return found
        raise AssertionError(f"no flow run {flow_run_name!r} wrote run {run_id}")

    return asyncio.run(read())


def test_the_flow_ends_its_idle_workers_between_stages(process_run, route):
    """The flow ends its process pool's workers (and what they hold) once the simulations are
    gathered, so the damage parts start on fresh ones, and once the damage stage is done,
    since it submits no task after it: its own assembling, writing and report run without
    them. It logs how many it ended (messages read up to the writing: the API may get the
    last ones after the run returns)."""
    messages = _flow_run_messages(f"assess {route}", process_run[1])
    ended = [m for m in messages if m.startswith("ended ") and "idle worker" in m]
    assert [m.split(" after the ")[1] for m in ended] == ["simulations", "damage stage"], ended
    assert all(1 <= int(m.split()[1]) <= (os.cpu_count() or 1) for m in ended), ended

    def first(test):
        return next(i for i, m in enumerate(messages) if test(m))

    order = [first(lambda m: m.startswith("simulated ")), first(lambda m: m == ended[0]),
             first(lambda m: m.startswith("computed the damage stage")),
             first(lambda m: m == ended[1]), first(lambda m: m.startswith("assembled ")),
             first(lambda m: m.startswith("wrote the datasets"))]
    assert order == sorted(order), messages


def _task_states(flow_run_name: str) -> dict[str, list[str]]:
    """State names of the task runs of the latest flow run called ``flow_run_name``, by the
    first word of the task run's name (traffic, simulate, damage, ...)."""
    out: dict[str, list[str]] = {}
    for name, state in _task_runs_by_name(flow_run_name).items():
        out.setdefault(name.split(" ")[0], []).append(state)
    return out


def test_pavement_change_reruns_no_simulation(process_run, route, tmp_path, prefect_server):
    """A changed pavement structure (a segment's structure and a layer's thickness) re-runs
    the damage stage only: every SUMO trip and vehicle run of the flow run is Cached."""
    from flows import assess_flow

    changed = tmp_path / "pavement"
    shutil.copytree(route, changed)
    toml = changed / "route.toml"
    text = toml.read_text()
    text = text.replace('pavement = "arterial_ac"', 'pavement = "arterial_ac_weak_subgrade"', 1)
    text = text.replace("thickness_m = 0.18", "thickness_m = 0.21", 1)
    toml.write_text(text)
    out_p, run_p = process_run
    run_c = assess_flow.run(changed, tmp_path / "out", strategies=STRATS, seeds=1,
                            runner="process", run_id="pavement-run", report=False)
    states = _task_states(f"assess {changed}")
    sims = states["traffic"] + states["simulate"]
    assert len(states["traffic"]) == 2 and len(states["simulate"]) == 4, states
    assert set(sims) == {"Cached"}, states
    assert set(states["damage"]) == {"Completed"}, states
    # the simulations' data are the process run's; the damage is recomputed and differs
    assert_same_data(out_p, run_p, tmp_path / "out", run_c,
                     names=("trajectories", "wheel_loads", "comfort"))
    d_p = datasets.read(out_p, "damage", route="small", run_id=run_p)
    d_c = datasets.read(tmp_path / "out", "damage", route="small", run_id=run_c)
    key = ["distress", "segment_id", "strategy", "horizon_years", "wander_sd_m"]
    mepdg = [d[d.damage_model == "mepdg"].sort_values(key).reset_index(drop=True)
             for d in (d_p, d_c)]
    assert len(mepdg[0]) == len(mepdg[1]) > 0
    assert not np.allclose(mepdg[0].value, mepdg[1].value)


def test_warm_rerun_takes_every_task_from_the_cache(process_run, route, tmp_path,
                                                    prefect_server):
    """A re-run with unchanged inputs and code: every SUMO trip, vehicle run and damage part
    is Cached (the damage parts keyed on the inputs and the runs' path-load files,
    :func:`flows.assess_flow.damage_key`), and every dataset equals the first run's."""
    from flows import assess_flow

    again = tmp_path / "again"
    shutil.copytree(route, again)  # its own flow-run name; same contents, same cache keys
    run_a = assess_flow.run(again, tmp_path / "out", strategies=STRATS, seeds=1,
                            runner="process", run_id="again-run", report=False)
    states = _task_states(f"assess {again}")
    assert len(states["traffic"]) == 2 and len(states["simulate"]) == 4, states
    assert len(states["damage"]) >= len(STRATS), states  # a guided part each, wander parts
    assert set(states["traffic"] + states["simulate"] + states["damage"]) == {"Cached"}, states
    out_p, run_p = process_run
    assert_same_data(out_p, run_p, tmp_path / "out", run_a)


def test_damage_key_covers_what_a_part_reads(process_run, route):
    """The damage part's key changes with the part, the strategies, the horizons and a run's
    path-load file, and is None (no caching) for path loads held in memory."""
    from flows import assess_flow
    from pipeline import damage as dmg

    plan = assess.prepare(route, STRATS, None, 1)
    stored = dmg.StoredPathLoads(name="ab/0.npz", x0_m=0.0, dx_m=0.5, wheel_names=("w",),
                                 n_cells=4, nbytes=100)
    cases = [{"tag": {"pattern": "p", "strategy": "passive", "seed": 0}, "path_loads": stored}]
    base = {"kind": "guided", "plan": plan, "strategy": "passive", "cases": cases}
    key = assess_flow.damage_key(None, base)
    assert key is not None and key == assess_flow.damage_key(None, dict(base))
    other = dataclasses.replace(stored, name="cd/0.npz")
    variants = [dict(base, kind="wander"), dict(base, strategy="sh"),
                dict(base, plan=dataclasses.replace(plan, years=(1,))),
                dict(base, plan=dataclasses.replace(plan, strategies=("passive",))),
                dict(base, cases=[dict(cases[0], path_loads=other)])]
    keys = [assess_flow.damage_key(None, v) for v in variants]
    assert len(set(keys + [key])) == len(keys) + 1
    in_memory = dmg.PathLoads(x0_m=0.0, dx_m=0.5, wheel_names=("w",),
                              force_n=np.zeros((1, 4), np.float32),
                              speed_m_s=np.zeros((1, 4), np.float32),
                              covered=np.ones((1, 4), bool))
    assert assess_flow.damage_key(None, dict(base, cases=[dict(cases[0],
                                                               path_loads=in_memory)])) is None


def test_cleared_path_load_files_are_simulated_again(process_run, route, tmp_path,
                                                    prefect_server, monkeypatch):
    """A cached vehicle task's result names its runs' path-load files under
    ``$TRACKWEAR_CACHE/path_loads``; with that folder emptied since (here: another, empty
    one), the run simulates those runs again (a cache refresh, which writes the files anew)
    instead of failing, and its data equal the cached run's."""
    from flows import assess_flow

    monkeypatch.setenv("TRACKWEAR_CACHE", str(tmp_path / "cache"))
    cleared = tmp_path / "cleared"
    shutil.copytree(route, cleared)  # its own flow-run name; same contents, same cache keys
    run_c = assess_flow.run(cleared, tmp_path / "out", strategies=STRATS, seeds=1,
                            runner="process", run_id="cleared-run", report=False)
    states: dict[str, list[str]] = {}
    for name, st in _task_runs(f"assess {cleared}"):
        states.setdefault(name.split(" ")[0], []).append(st)
    assert sorted(states["traffic"]) == ["Cached"] * 2, states
    assert sorted(states["simulate"]) == ["Cached"] * 4 + ["Completed"] * 4, states
    files = list((tmp_path / "cache" / "path_loads").rglob("*.npz"))
    assert len(files) == 4  # 2 patterns x 1 trip x 2 strategies
    out_p, run_p = process_run
    assert_same_data(out_p, run_p, tmp_path / "out", run_c)


def test_new_strategy_runs_only_its_own_simulations(process_run, route, tmp_path,
                                                    prefect_server):
    """Adding a strategy to a cached route: its vehicle runs compute, all else is Cached."""
    from flows import assess_flow

    added = tmp_path / "added"
    shutil.copytree(route, added)  # its own flow-run name; same contents, same cache keys
    assess_flow.run(added, tmp_path / "out", strategies=STRATS + ["sh-add"], seeds=1,
                    runner="process", run_id="added-run", report=False)
    states = {}
    for name, st in _task_runs_by_name(f"assess {added}").items():
        states.setdefault("sh-add" if " sh-add " in name else name.split(" ")[0], []).append(st)
    assert states["sh-add"] == ["Completed"] * 2, states
    assert set(states["traffic"]) == {"Cached"} and len(states["traffic"]) == 2, states
    assert set(states["simulate"]) == {"Cached"} and len(states["simulate"]) == 4, states


def test_killed_vehicle_worker_costs_a_retry_not_the_run(process_run, route, tmp_path,
                                                         prefect_server, monkeypatch):
    """A vehicle worker SIGKILLed half a second into its task (as the OOM killer would; the
    route's runs are simulated by the simulate-lanes tasks): the
    process pool starts afresh, the lost tasks run again, the data equal the undisturbed run's."""
    from flows import assess_flow

    marker = tmp_path / "killed"
    monkeypatch.setenv(assess_flow.KILL_WORKER_ONCE, f"simulate-lanes:{marker}")
    run_k = assess_flow.run(route, tmp_path, strategies=STRATS, seeds=1, runner="process",
                            run_id="killed-run", report=False, use_cache=False)
    assert marker.exists()  # a worker was killed
    out_p, run_p = process_run
    assert_same_data(out_p, run_p, tmp_path, run_k)
    assert datasets.read(tmp_path, "runs", route="small",
                         run_id=run_k).status.tolist() == ["succeeded"]


def test_damage_parts_are_submitted_no_faster_than_workers_free(prefect_server):
    """flows.assess_flow._in_flight: a task's arguments are pickled at submission, so no more
    are submitted than `limit`; _take gives the values in order and drops each future."""
    import threading
    import time

    from prefect import flow, task
    from prefect.task_runners import ThreadPoolTaskRunner

    from flows.assess_flow import _in_flight, _take

    lock = threading.Lock()
    state = {"now": 0, "most": 0, "finished": 0, "most_unfinished": 0}

    @task
    def part(i: int) -> int:
        with lock:
            state["now"] += 1
            state["most"] = max(state["most"], state["now"])
        time.sleep(0.3)
        with lock:
            state["now"] -= 1
            state["finished"] += 1
        return i * i

    @flow(task_runner=ThreadPoolTaskRunner(max_workers=4))
    def fan_out(limit):
        submit = _in_flight(part.submit, limit)
        futures = []
        for i in range(6):
            futures.append(submit(i))
            with lock:  # submitted, and not returned yet (an upper bound of those unfinished)
                unfinished = len(futures) - state["finished"]
            state["most_unfinished"] = max(state["most_unfinished"], unfinished)
        values = _take(futures)
        return values, futures

    values, futures = fan_out(2)
    assert values == [i * i for i in range(6)]
    assert futures == [None] * 6
    assert state["most_unfinished"] <= 2 and state["most"] <= 2
    # without a limit the four threads run four parts at once
    state.update(most=0, most_unfinished=0, finished=0)
    values, _ = fan_out(None)
    assert values == [i * i for i in range(6)] and state["most"] > 2


def test_an_api_url_exported_after_import_reaches_threads_without_the_flow_context(tmp_path):
    """Prefect reads its global settings at import; ``_ensure_api`` (which the CLI and the
    test fixture reach after importing Prefect) rebuilds them, so a thread without the flow's
    settings context (where Prefect's events worker may first start) sees the API's URL and
    starts no temporary server of its own."""
    code = textwrap.dedent("""
        import json, os, threading
        from flows import assess_flow
        from prefect.settings import PREFECT_API_URL
        os.environ["PREFECT_API_URL"] = "http://127.0.0.1:9/api"
        seen = {}
        def look(key):
            seen[key] = PREFECT_API_URL.value()
        for key, before in (("before", None), ("after", assess_flow._ensure_api)):
            if before is not None:
                before()
            t = threading.Thread(target=look, args=(key,))
            t.start()
            t.join()
        print(json.dumps(seen))
    """)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    repo = Path(__file__).resolve().parents[1]
    env.update(PREFECT_HOME=str(tmp_path / "home"), PYTHONPATH=str(repo))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, cwd=repo)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen == {"before": None, "after": "http://127.0.0.1:9/api"}
