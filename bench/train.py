"""Benchmark the compiled 3-car train model (issue 4): real-time factor per strategy.

Run: ``.venv/bin/python bench/train.py`` (``--seconds 300`` simulated time per strategy,
``--output-every 10`` stored-sample decimation; the integration always runs at 1 kHz).
All twelve corners run the strategy; one core (NUMBA_NUM_THREADS=1). Target: at least 500 x
real time.

Compile time is reported apart from run time, twice: cold (a fresh process with an empty numba
cache directory, i.e. what a user pays once) and warm (the first call in this process, loading
the kernels from the numba cache in ``models/__pycache__``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from models import batch, control, road, train  # noqa: E402

_COLD = """
import time
t0 = time.perf_counter()
from models import control, road, train
params = train.TrainParams.from_paper()
left, right = road.two_tracks(200.0, 0.05, "B", seed=1)
t1 = time.perf_counter()
train.simulate(params, control.PROPOSED, left, right,
               train.constant_speed(10.0, 1.0, 1e-3, start_chainage_m=35.0), 1e-3)
t2 = time.perf_counter()
train.simulate_lanes(params, [control.PROPOSED] * 8, left, right,
                     train.constant_speed(10.0, 1.0, 1e-3, start_chainage_m=35.0), 1e-3)
print(t2 - t1, time.perf_counter() - t2)
"""


def cold_compile_seconds() -> tuple[float, float]:
    """First-call times in a fresh interpreter with an empty numba cache [s]: the train
    kernel's (:func:`models.train.simulate`), then the lanes kernel's
    (:func:`models.train.simulate_lanes`)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_NUM_THREADS="1")
        out = subprocess.run([sys.executable, "-c", _COLD], env=env, capture_output=True,
                             text=True, check=True)
    one, lanes = out.stdout.strip().splitlines()[-1].split()
    return float(one), float(lanes)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=300.0, help="simulated time per strategy [s]")
    ap.add_argument("--output-every", type=int, default=10, help="store every k-th step")
    ap.add_argument("--repeats", type=int, default=3, help="runs per strategy (best is kept)")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-cache compile run")
    args = ap.parse_args(argv)
    dt = 1e-3
    speed = 60 / 3.6
    params = train.TrainParams.from_paper()
    left, right = road.two_tracks(speed * args.seconds + 60.0, 0.05, "B", seed=1)
    traj = train.constant_speed(speed, args.seconds, dt, start_chainage_m=35.0)
    n = traj.t.size
    if not args.no_cold:
        one, lanes = cold_compile_seconds()
        print(f"first call, empty numba cache (compile): {one:.2f} s; the lanes kernel's "
              f"(models.train.simulate_lanes, once more): {lanes:.2f} s")
    t0 = time.perf_counter()
    train.simulate(params, "passive", left, right,
                   train.constant_speed(speed, 0.01, dt, start_chainage_m=35.0), dt)
    print(f"first call in this process (numba cache load): {time.perf_counter() - t0:.2f} s")
    print(f"3 cars, 12 controlled corners, 21 coordinates, 2 joints; {args.seconds:g} s at 1 kHz, "
          f"60 km/h class B, output every {args.output_every} steps, best of {args.repeats}")
    print(f"{'strategy':20s} {'ns/step':>9s} {'x real time':>12s} {'switches/s':>11s}")
    # round-robin over strategies, so that a burst of load from a neighbour on a shared
    # machine costs one run of each strategy rather than all repeats of one
    best = {s: np.inf for s in control.STRATEGIES}
    switches = {}
    for _ in range(args.repeats):
        for s in control.STRATEGIES:
            t0 = time.perf_counter()
            r = train.simulate(params, s, left, right, traj, dt, output_every=args.output_every)
            best[s] = min(best[s], time.perf_counter() - t0)
            switches[s] = r.switches_per_second
    rtf = {}
    for s in control.STRATEGIES:
        rtf[s] = args.seconds / best[s]
        print(f"{s:20s} {best[s] / (n - 1) * 1e9:9.0f} {rtf[s]:12.0f} {switches[s]:11.1f}")
    el = np.inf
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        train.simulate(params, control.PROPOSED, left, right, traj, dt, output_every=1)
        el = min(el, time.perf_counter() - t0)
    print(f"{control.PROPOSED} storing every step (output_every=1): {args.seconds / el:.0f} x "
          f"real time")
    print(f"minimum real-time factor over strategies: {min(rtf.values()):.0f} x (target 500 x)")
    # what a route assessment runs: the loads summed in the kernel's loop over 0.5 m cells and
    # the segments, only the floor accelerations kept (200 Hz), against every series kept
    length = speed * args.seconds + 35.0
    grid = train.LoadGrid(length, 0.5, tuple((a, min(a + 700.0, length))
                                             for a in np.arange(0.0, length, 700.0)))
    lean = {"load_grid": grid, "series": False}
    results = {}
    for label, kw in (("RK4, every series kept", {}),
                      ("RK4, in-loop sums, floor only", lean),
                      ("RK2, in-loop sums, floor only", {**lean, "integrator": "rk2"}),
                      ("AB2, in-loop sums, floor only (route)", {**lean, "integrator": "ab2"})):
        el = np.inf
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            r = train.simulate(params, control.PROPOSED, left, right, traj, dt,
                               output_every=5, **kw)
            el = min(el, time.perf_counter() - t0)
        results[label] = r
        print(f"{control.PROPOSED}, output every 5 steps, {label:38s}: "
              f"{args.seconds / el:5.0f} x real time, result {_result_bytes(r) / 1e6:7.1f} MB")
    print(f"  ({args.seconds:g} s at 1 kHz; the route's cells: {grid.n_cells} x 12 wheels)")
    # the route's runs of a trip in the lanes of one kernel (models.batch): every strategy
    # of a trip together, against the same runs one after another (pipeline.assess's
    # run_vehicles and run_vehicle), and the proposed law in all eight lanes
    route = {"output_every": 5, "load_grid": grid, "hold_at_rest": True}
    print(f"the route's configuration (AB2, in-loop sums, floor only), runs in the lanes of one "
          f"kernel ({batch.LANES} lanes), x real time per run:")
    for label, group in ((f"{control.PROPOSED} x {batch.LANES}", [control.PROPOSED] * batch.LANES),
                         (f"the {len(control.STRATEGIES)} strategies", list(control.STRATEGIES))):
        alone = lanes = np.inf
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for s in group:
                train.simulate(params, s, left, right, traj, dt, series=False, integrator="ab2",
                               **route)
            t1 = time.perf_counter()
            train.simulate_lanes(params, group, left, right, traj, dt, **route)
            t2 = time.perf_counter()
            alone, lanes = min(alone, t1 - t0), min(lanes, t2 - t1)
        k = len(group)
        print(f"  {label:28s}: one at a time {k * args.seconds / alone:5.0f} x "
              f"({alone / k / (n - 1) * 1e9:4.0f} ns/step), in lanes {k * args.seconds / lanes:5.0f} x "
              f"({lanes / k / (n - 1) * 1e9:4.0f} ns/step): {alone / lanes:4.2f} times faster")
    # a trip with stops, as a route's: the route's settings with and without the hold at rest
    # at least two stop-to-stop cycles, so that the trip stands at its stops whatever --seconds
    trip_s = max(args.seconds, 2.0 * stop_cycle_s())
    stops = stop_and_go(trip_s, dt)
    left_s, right_s = road.two_tracks(float(stops.chainage[-1]) + 60.0, 0.05, "B", seed=2)
    standing = float(np.mean(stops.speed == 0.0))
    print(f"a trip with stops ({trip_s:.0f} s: 700 m between stops, 50 km/h, 1.0 / 1.2 m/s^2, "
          f"{STOP_DWELL_S:g} s dwell; standing {100 * standing:.0f} % of the time), in-loop "
          "sums, floor only; x real time, integrated throughout / held at rest:")
    grid_s = train.LoadGrid(float(stops.chainage[-1]) + 35.0, 0.5, ((0.0, 700.0),))
    print(f"  {'strategy':20s} {'RK2':>13s} {'AB2 (route)':>13s}  AB2 / RK2 held")
    for s in control.STRATEGIES:
        el = {}
        # interleaved, so that a neighbour's burst of load costs every variant one run
        for _ in range(args.repeats):
            for key in (("rk2", False), ("rk2", True), ("ab2", False), ("ab2", True)):
                t0 = time.perf_counter()
                train.simulate(params, s, left_s, right_s, stops, dt, output_every=5,
                               load_grid=grid_s, series=False, integrator=key[0],
                               hold_at_rest=key[1])
                el[key] = min(el.get(key, np.inf), time.perf_counter() - t0)
        print(f"  {s:20s} " + "  ".join(f"{trip_s / el[(m, False)]:5.0f} /{trip_s / el[(m, True)]:5.0f}"
                                        for m in ("rk2", "ab2"))
              + f"  {el[('rk2', True)] / el[('ab2', True)]:5.2f} x")
    # accuracy of the integrators at 1 kHz against RK4 at 0.5 ms (the controller still
    # sampling at 1 kHz), per strategy
    print("at 1 kHz against RK4 at 0.5 ms (max over wheels / floor points of the relative "
          "difference of rms values, after 5 s):")
    print(f"  {'strategy':20s} {'tyre load: RK4':>15s} {'RK2':>8s} {'AB2':>8s}   "
          f"{'floor acceleration: RK4':>24s} {'RK2':>8s} {'AB2':>8s}")
    fine = train.constant_speed(speed, args.seconds, dt / 2, start_chainage_m=35.0)
    for s in control.STRATEGIES:
        ref = train.simulate(params, s, left, right, fine, dt / 2, output_every=10)
        sel = ref.t >= 5.0

        def rms(x, sel=sel):
            return np.sqrt(np.mean(x[:, sel] ** 2, axis=1))

        dty, dfl = [], []
        for m in ("rk4", "rk2", "ab2"):
            b = train.simulate(params, s, left, right, traj, dt, output_every=5, integrator=m)
            dty.append(np.max(np.abs(rms(b.tyre_force_dynamic) / rms(ref.tyre_force_dynamic) - 1)))
            dfl.append(np.max(np.abs(rms(b.floor_acceleration) / rms(ref.floor_acceleration) - 1)))
        print(f"  {s:20s} {dty[0]:15.1e} {dty[1]:8.1e} {dty[2]:8.1e}   {dfl[0]:24.1e} "
              f"{dfl[1]:8.1e} {dfl[2]:8.1e}")


STOP_DWELL_S = 20.0
"""Dwell at each stop of :func:`stop_and_go` [s]."""


def stop_cycle_s(spacing_m: float = 700.0, v_max: float = 50 / 3.6, accel: float = 1.0,
                 decel: float = 1.2) -> float:
    """Duration of one stop-to-stop cycle of :func:`stop_and_go`, dwell included [s]."""
    t_acc, t_dec = v_max / accel, v_max / decel
    return t_acc + t_dec + (spacing_m - 0.5 * v_max * (t_acc + t_dec)) / v_max + STOP_DWELL_S


def stop_and_go(seconds: float, dt: float, spacing_m: float = 700.0, v_max: float = 50 / 3.6,
                accel: float = 1.0, decel: float = 1.2) -> train.Trajectory:
    """A trip of ``seconds`` from stop to stop: accelerate, cruise, brake, dwell."""
    t_acc, t_dec = v_max / accel, v_max / decel
    cruise = (spacing_m - 0.5 * v_max * (t_acc + t_dec)) / v_max
    cycle_t = [0.0, t_acc, t_acc + cruise, t_acc + cruise + t_dec,
               t_acc + cruise + t_dec + STOP_DWELL_S]
    period = cycle_t[-1]
    t = np.arange(0.0, seconds, dt)
    phase = np.mod(t, period)
    v = np.interp(phase, cycle_t, [0.0, v_max, v_max, 0.0, 0.0])
    a = np.select([phase < cycle_t[1], phase < cycle_t[2], phase < cycle_t[3]],
                  [accel, 0.0, -decel], 0.0)
    # while dwelling two speeds of 0 add exactly 0: the chainage stands still, as the kernel's
    # hold at rest asks
    x = 35.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    return train.Trajectory(t, x, v, a)


def _result_bytes(r) -> int:
    """Bytes of the arrays a train result holds (its time series and sums)."""
    import dataclasses

    total = 0
    for f in dataclasses.fields(r):
        v = getattr(r, f.name)
        if isinstance(v, np.ndarray):
            total += v.nbytes
        elif dataclasses.is_dataclass(v) and not isinstance(v, type) and f.name == "load_sums":
            total += sum(getattr(v, g.name).nbytes for g in dataclasses.fields(v)
                         if isinstance(getattr(v, g.name), np.ndarray))
    return total


if __name__ == "__main__":
    main()
