"""Prefect's cost per task: the same route run through the plain stages and through the flow.

Run: ``.venv/bin/python bench/prefect_overhead.py [--route data/routes/demo] [--seeds 3]
[--strategies passive,sh-add,improved-sh-gh-add] [--sizes 1,3] [--workers 2]``.

For each case (the first 1, then 3 strategies):

1. ``pipeline.assess.assess`` on a ``ProcessPoolExecutor`` of ``--workers`` (no Prefect);
2. the flow ``assess-route`` (``flows.assess_flow.run``, ``--no-cache``, no report) on the
   flow's process pool of the same size, against one temporary Prefect server started first
   and timed apart;
3. the same flow again with the cache: every simulation is a cache hit.

Both kinds of run compute the same datasets from fresh worker processes (each loads the
compiled kernels from numba's cache once; the bench compiles them first). The difference of
(2) and (1) is what Prefect adds: the flow run's start, workers importing Prefect, task-run
bookkeeping, state reports to the API, result persistence, and moving arguments and results
between processes with cloudpickle. Its growth from the small to the large case, divided by the
growth in task runs (counted on the API), is the cost per task; the rest is a fixed cost per
flow run. (3) is what a fully cached re-run costs.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import numpy as np  # noqa: E402

from pipeline import assess  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--route", default="data/routes/demo")
    ap.add_argument("--seeds", type=int, default=3, help="sample trips per pattern (nightly: 3)")
    ap.add_argument("--strategies", default="passive,sh-add,improved-sh-gh-add",
                    help="the largest case's strategies; the smaller cases take the first ones")
    ap.add_argument("--sizes", default="1,3", help="strategy counts of the cases")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1, help="runs of each kind (best is kept)")
    args = ap.parse_args(argv)
    every = args.strategies.split(",")
    sizes = [int(k) for k in args.sizes.split(",")]
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("PREFECT_HOME", os.path.join(tmp, "prefect-home"))
        _compile()  # the kernels into numba's cache, so that no timed run compiles them
        from flows import assess_flow

        t = time.perf_counter()
        assess_flow._ensure_api()
        server = time.perf_counter() - t
        for size in sizes:
            strategies = every[:size]
            plan = assess.prepare(args.route, strategies, None, args.seeds)
            plain, flow, n_tasks = np.inf, np.inf, 0
            for k in range(args.repeats):  # alternating, best of each: a neighbour's burst of
                t = time.perf_counter()     # load costs one run of each, not all of one kind
                with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
                    assess.assess(args.route, os.path.join(tmp, f"plain{size}-{k}"), strategies,
                                  None, args.seeds, run_id="plain", executor=pool)
                plain = min(plain, time.perf_counter() - t)
                before = _task_runs()
                t = time.perf_counter()
                assess_flow.run(args.route, os.path.join(tmp, f"flow{size}-{k}"), strategies,
                                None, args.seeds, workers=args.workers, run_id="flow",
                                report=False, use_cache=False, checked=True)
                flow = min(flow, time.perf_counter() - t)
                n_tasks = _task_runs() - before
            t = time.perf_counter()
            assess_flow.run(args.route, os.path.join(tmp, f"warm{size}"), strategies, None,
                            args.seeds, workers=args.workers, run_id="warm", report=False,
                            use_cache=True, checked=True)
            warm = time.perf_counter() - t
            rows.append(dict(size=size, trips=len(plan.traffic_jobs),
                             runs=len(plan.traffic_jobs) * size, tasks=n_tasks, plain=plain,
                             flow=flow, warm=warm))
        noop = [(n, _empty_flow(n, args.workers)) for n in (20, 80)]
        per_task = (noop[1][1] - noop[0][1]) / (noop[1][0] - noop[0][0])
        fixed = noop[0][1] - per_task * noop[0][0]
    print(f"\nroute {args.route}, {args.seeds} seed(s), {args.workers} workers, "
          f"{os.cpu_count()} cores; temporary Prefect server start {server:.1f} s (apart)")
    print(f"{'strategies':>10s} {'trips':>5s} {'runs':>5s} {'tasks':>5s} {'plain s':>8s} "
          f"{'flow s':>7s} {'extra s':>8s} {'share':>6s} {'cached s':>8s}")
    for r in rows:
        extra = r["flow"] - r["plain"]
        print(f"{r['size']:10d} {r['trips']:5d} {r['runs']:5d} {r['tasks']:5d} "
              f"{r['plain']:8.1f} {r['flow']:7.1f} {extra:8.1f} {100 * extra / r['flow']:5.1f}% "
              f"{r['warm']:8.1f}")
    # the per-task cost itself, free of the simulations' noise: flows of empty tasks
    print(f"empty tasks on the same runner: {noop[0][0]} in {noop[0][1]:.1f} s, {noop[1][0]} in "
          f"{noop[1][1]:.1f} s: {per_task:.3f} s of wall time per task, {fixed:.1f} s per flow run")
    b = rows[-1]
    mean_task = b["plain"] / b["tasks"]
    print(f"largest case: {b['tasks']} task runs, {mean_task:.2f} s of the plain run's wall time per "
          f"task; Prefect's cost per task is {100 * per_task / mean_task:.1f} % of it (target < 5 %)")


def _empty_flow(n: int, workers: int) -> float:
    """Wall time of a flow of ``n`` empty tasks on the flow's task runner [s]."""
    from prefect import flow, task

    from flows.assess_flow import _api_in_settings, make_task_runner

    @task(persist_result=False)
    def empty(i: int) -> int:
        return i

    @flow(task_runner=make_task_runner("process", workers=workers))
    def empties(k: int) -> list:
        return [f.result() for f in [empty.submit(i) for i in range(k)]]

    with _api_in_settings():
        t = time.perf_counter()
        empties(n)
        return time.perf_counter() - t


def _compile() -> None:
    from models import road, train

    p = train.TrainParams.from_paper()
    left, right = road.two_tracks(200.0, 0.05, "B", seed=0)
    for integrator in ("rk4", "rk2"):
        train.simulate(p, "passive", left, right, train.constant_speed(5.0, 1.0, 1e-3), 1e-3,
                       integrator=integrator, load_grid=train.LoadGrid(100.0, 1.0, ((0, 50),)),
                       series=False)
    from models import route_damage

    route_damage.warm()


def _task_runs() -> int:
    """Task runs recorded by the API (both flow runs of this bench)."""
    import asyncio

    from prefect.client.orchestration import get_client

    async def count():
        n = 0
        async with get_client() as client:
            while True:  # the API returns at most 200 a page
                page = await client.read_task_runs(limit=200, offset=n)
                n += len(page)
                if len(page) < 200:
                    return n

    return asyncio.run(count())


if __name__ == "__main__":
    main()
