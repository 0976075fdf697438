"""Benchmark the demo assessment: wall time, share of each stage, speed-up from 1 to 2 workers.

Run: ``.venv/bin/python bench/pipeline.py [--route data/routes/demo] [--strategies all]``.

The stages are the plain ones of :mod:`pipeline.assess` (the Prefect flow wraps the same
functions); the simulation stages fan out over a process pool of 1 and then 2 workers. Prefect's
own overhead (temporary server start, task bookkeeping) is measured separately by timing
``trackwear run`` on the same route with ``--no-cache``.
"""

from __future__ import annotations

import argparse
import functools
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

# run as a script, this file's folder comes first on sys.path and its name would shadow the
# ``pipeline`` package
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

from models.control import STRATEGIES  # noqa: E402
from pipeline import assess  # noqa: E402


def _warm(_):
    # compile (or load from cache) the numba kernels in each worker before timing
    import numpy as np

    from models import train

    p = train.TrainParams.from_paper()
    from models import road

    left, right = road.two_tracks(200.0, 0.05, "B", seed=0)
    train.simulate(p, "passive", left, right, train.constant_speed(5.0, 1.0, 1e-3), 1e-3)
    from models import route_damage

    route_damage.warm()
    return np.nan


def timed_run(route, strategies, workers):
    stages = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(_warm, range(workers)))
        t0 = time.perf_counter()
        plan = assess.prepare(route, strategies, None, 1)
        stages["plan (GTFS, patterns, passes)"] = time.perf_counter() - t0
        t = time.perf_counter()
        trajs = list(pool.map(functools.partial(assess.run_traffic, plan.config.sumo),
                              plan.traffic_jobs))
        stages["traffic (SUMO trips)"] = time.perf_counter() - t
        t = time.perf_counter()
        # a trip's strategies together, as the flow runs them (pipeline.assess.run_vehicles)
        cases = [c for trip_cases in pool.map(
            functools.partial(assess.run_vehicles, plan.config),
            [j["pattern"] for j in plan.traffic_jobs],
            [list(plan.strategies)] * len(trajs), [j["trip"] for j in plan.traffic_jobs], trajs)
            for c in trip_cases]
        stages["vehicle (train simulations)"] = time.perf_counter() - t
        t = time.perf_counter()
        dmg = assess.damage_all(plan, cases, lambda *a: pool.submit(assess.damage_part, *a),
                                lambda futures: [f.result() for f in futures],
                                release=True)  # as the flow
        stages["damage (per strategy, wander, sensitivity)"] = time.perf_counter() - t
    t = time.perf_counter()
    frames = assess.finish(plan, trajs, cases, dmg)
    stages["assemble datasets"] = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        import datetime as dt

        now = dt.datetime.now(dt.UTC)
        assess.write_outputs(out, plan, frames, "bench", now, now)
        stages["write Parquet"] = time.perf_counter() - t
        t = time.perf_counter()
        from reports.route_report import build_report

        build_report(out, plan.route, "bench")
        stages["PDF report"] = time.perf_counter() - t
    return stages, len(plan.traffic_jobs), len(cases)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--route", default="data/routes/demo")
    ap.add_argument("--strategies", default="all", help="comma-separated, or 'all'")
    ap.add_argument("--skip-cli", action="store_true", help="do not time `trackwear run`")
    args = ap.parse_args(argv)
    strategies = STRATEGIES if args.strategies == "all" else args.strategies.split(",")
    totals = {}
    for workers in (1, 2):
        stages, n_traffic, n_vehicle = timed_run(args.route, strategies, workers)
        total = sum(stages.values())
        totals[workers] = total
        print(f"\n{workers} worker(s): {n_traffic} SUMO trips, {n_vehicle} vehicle runs, "
              f"wall {total:.1f} s")
        for k, v in stages.items():
            print(f"  {k:34s} {v:7.1f} s  {100 * v / total:5.1f} %")
    print(f"\nspeed-up 1 -> 2 workers: {totals[1] / totals[2]:.2f} x (machine: {os.cpu_count()} cores)")
    if not args.skip_cli:
        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "flows.cli", "run", args.route, "--out", out,
                            "--no-cache", "--seeds", "1",  # as the timed stages above
                            "--strategies", ",".join(strategies)], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            print(f"`trackwear run --no-cache` (Prefect, process pool of 2, report): "
                  f"{time.perf_counter() - t:.1f} s")


if __name__ == "__main__":
    main()
