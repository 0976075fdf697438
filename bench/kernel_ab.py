"""A/B timing of the train kernel: this checkout's ``models/`` against a git revision's.

Run: ``.venv/bin/python bench/kernel_ab.py [REV] [--rounds 20] [--seconds 30] [--knots]`` (REV
defaults to ``HEAD``: the uncommitted changes against the last commit). ``--knots``: the
trajectory as SUMO-like 0.5 s samples, which REV resamples to arrays of the steps and the
checkout evaluates in the kernel (:class:`models.train.KnotTrajectory`, as the route's runs).

On a shared 2-core VM one run of a benchmark can be 30-50 % slower than the next, so two
numbers from two runs of ``bench/train.py`` cannot tell a 10 % change. This bench runs the
two versions side by side instead: one long-lived worker process per version (each with its
own numba cache, compiled before timing), asked in turn to run the same case, round after
round, so a burst of load from a neighbour hits both. Per case it reports the best of the
rounds for each version, their ratio, and whether the outputs agree (floor accelerations,
segment load sums, switch counts).

Only the kernel is timed (:func:`models.multibody.run` on a compiled system: no model build,
no result object), in the route's configuration: in-loop sums over 0.5 m cells and two
segments, the floor accelerations kept every 5th step, no other series. Cases:
:data:`CASES`; 60 km/h on class B, 1 kHz, one core.

Two copies of the *same* code gave ratios of 0.89-1.04 here (process placement, and the
machine's phases within a run); read a ratio inside 0.9-1.1 as no change.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)  # the parent reads this checkout's strategy names

from models import control  # noqa: E402

ROUTE_INTEGRATOR = "ab2"
"""The route's integrator (:data:`pipeline.assess.VEHICLE_INTEGRATOR`; not imported, so that
the parent stays light). A REV older than the integrator cannot run its cases."""

CASES = ((control.REFERENCE, ROUTE_INTEGRATOR), (control.PROPOSED, ROUTE_INTEGRATOR),
         (control.PROPOSED, "rk4"))
"""(strategy, integrator): passive and the proposed law with the route's integrator, the
proposed law with RK4; ``--strategies`` adds others with the route's integrator."""

_WORKER = r"""
import json, os, sys, time
import numpy as np
from models import control, multibody as mb, road, train
secs = float(sys.argv[1])
params = train.TrainParams.from_paper()
speed = 60 / 3.6
left, right = road.two_tracks(speed * secs + 60, 0.05, "B", seed=1)
mode = sys.argv[2]  # "steps": the 1 kHz arrays; "frame": SUMO-like 0.5 s samples resampled;
                   # "knots": the same samples evaluated in the kernel (models.train.KnotTrajectory)
traj = train.constant_speed(speed, secs, 1e-3, start_chainage_m=35.0)
knots = None
if mode != "steps":
    import pandas as pd
    ts = np.arange(0.0, secs + 1e-9, 0.5)
    frame = pd.DataFrame({"time_s": ts, "chainage_m": 35.0 + speed * ts,
                          "speed_m_s": np.full(ts.size, speed), "accel_m_s2": np.zeros(ts.size)})
    traj = train.Trajectory.from_frame(frame, 1e-3)
    if mode == "knots":
        knots = train.KnotTrajectory.from_frame(frame, 1e-3).knots()
tracks, x0, dx, nn = train._tracks(left, right)
ctrl = train.controller_options({})
segs = np.array([[0.0, speed * secs / 3], [speed * secs / 3, speed * secs + 40.0]])
cp = params.system().compile(9.81)

def go(strategy, method):
    given = knots is None
    kw = {} if given else {"knots": knots}
    return mb.run(cp, control.strategy_code(strategy), tracks, x0, dx, nn,
                  traj.chainage if given else None, traj.accel if given else None, 1e-3,
                  ctrl.hold_steps(1e-3), ctrl.damper_time_constant_s,
                  ctrl.mixed_weight, params.c_max, 5, dwell_steps=ctrl.dwell_steps(1e-3),
                  series=False, speed=traj.speed if given else None, cell_dx=0.5,
                  n_cells=int((speed * secs + 100.0) / 0.5), segments=segs, method=method, **kw)

for line in sys.stdin:
    strategy, method = line.split()
    t0 = time.perf_counter()
    out = go(strategy, method)
    el = time.perf_counter() - t0
    print(json.dumps({"ns_per_step": el / (traj.t.size - 1) * 1e9,
                      "sensor": out["sensor"][:, ::97].ravel().tolist(),
                      "seg_f2": out["seg_f2"].ravel().tolist(),
                      "switches": int(out["switches"].sum())}), flush=True)
"""


def _worker(path: str, cache: str, seconds: float, mode: str = "steps") -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=path, NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS="1",
               NUMBA_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-c", _WORKER, str(seconds), mode],
                            stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env, cwd=tempfile.gettempdir())


def _ask(proc: subprocess.Popen, strategy: str, method: str) -> dict:
    proc.stdin.write(f"{strategy} {method}\n")
    proc.stdin.flush()
    line = proc.stdout.readline()
    if not line:
        raise RuntimeError(f"a kernel worker ({proc.args[0]}) stopped; run it alone to see why")
    return json.loads(line)


def _agree(a: dict, b: dict) -> str:
    import numpy as np

    dev = 0.0
    for key in ("sensor", "seg_f2"):
        x, y = np.asarray(a[key]), np.asarray(b[key])
        dev = max(dev, float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300)))
    same = "identical" if dev == 0.0 else f"max rel. difference {dev:.1e}"
    return f"{same}, switches {a['switches']} / {b['switches']}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", nargs="?", default="HEAD", help="git revision to compare against")
    ap.add_argument("--rounds", type=int, default=20, help="runs of each case per version")
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated time per run [s]")
    ap.add_argument("--strategies", default="",
                    help=f"comma list of more strategies to time with {ROUTE_INTEGRATOR} (of "
                         f"{', '.join(control.STRATEGIES)})")
    ap.add_argument("--knots", action="store_true",
                    help="the trajectory as 0.5 s samples: REV runs them resampled to 1 kHz "
                         "arrays, the checkout evaluates them in the kernel (KnotTrajectory)")
    args = ap.parse_args(argv)
    extra = [s.strip() for s in args.strategies.split(",") if s.strip()]
    for s in extra:
        if s not in control.STRATEGIES:
            ap.error(f"--strategies: unknown strategy {s!r}; allowed: "
                     f"{', '.join(control.STRATEGIES)}")
    cases = CASES + tuple((s, ROUTE_INTEGRATOR) for s in extra
                          if (s, ROUTE_INTEGRATOR) not in CASES)
    with tempfile.TemporaryDirectory(prefix="trackwear-kernel-ab-") as tmp:
        rev_dir = os.path.join(tmp, "rev")
        os.makedirs(rev_dir)
        archive = subprocess.run(["git", "-C", ROOT, "archive", args.rev, "models"],
                                 capture_output=True, check=False)
        if archive.returncode != 0:
            print(f"error: git archive {args.rev} models: "
                  f"{archive.stderr.decode().strip()}", file=sys.stderr)
            return 2
        subprocess.run(["tar", "-x", "-C", rev_dir], input=archive.stdout, check=True)
        procs = {args.rev: _worker(rev_dir, os.path.join(tmp, "cache-rev"), args.seconds,
                                   "frame" if args.knots else "steps"),
                 "checkout": _worker(ROOT, os.path.join(tmp, "cache-checkout"), args.seconds,
                                     "knots" if args.knots else "steps")}
        try:
            for strategy, method in cases:  # compile and warm, not timed
                for p in procs.values():
                    _ask(p, strategy, method)
            best: dict = {}
            last: dict = {}
            for _ in range(args.rounds):
                for strategy, method in cases:
                    for name, p in procs.items():
                        r = _ask(p, strategy, method)
                        key = (name, strategy, method)
                        best[key] = min(best.get(key, float("inf")), r["ns_per_step"])
                        last[key] = r
        finally:
            for p in procs.values():
                p.stdin.close()
                p.wait()
            shutil.rmtree(rev_dir, ignore_errors=True)
    print(f"kernel only, route configuration, {args.seconds:g} s at 1 kHz, best of "
          f"{args.rounds} rounds; ratio = {args.rev} time / checkout time (> 1: checkout faster)")
    for strategy, method in cases:
        a, b = best[(args.rev, strategy, method)], best[("checkout", strategy, method)]
        print(f"{strategy:20s} {method}: {args.rev} {a:5.0f} ns/step ({1e6 / a:5.0f} x real "
              f"time), checkout {b:5.0f} ns/step ({1e6 / b:5.0f} x), ratio {a / b:.3f}; "
              f"outputs {_agree(last[(args.rev, strategy, method)], last[('checkout', strategy, method)])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
