"""SUMO's cost per trip on a generated long route, per background demand (issue 15).

Run: ``.venv/bin/python bench/traffic.py [--length-km 18] [--demands 400,700,1000,1350,1600]
[--seed 0] [--section-km 4] [--warmup-s 300] [--overlap-m 1000] [--flows] [--no-state]
[--car-action-step-s 1] [--sumo-step-s 1]``.

Generates the route as ``bench/scale.py`` does (``bench/_synthetic_route.py``: an arterial
corridor of the demo's kind, 2 lanes a direction, 1.2 signalised junctions a km), then runs one
SUMO trip of the train per demand (``vehicles_per_hour`` at each end of the arterial, the
``arterial`` background model), each in this process, with every stop served for 20 s. Prints
the wall time of each trip, the train's trip time, the vehicles in the network at the end and
whether SUMO was still inserting cars late (``pending``: the demand is beyond what the
signals let in), and the trip's traffic state at the signals ahead of the train
(:func:`pipeline.traffic.traffic_state`, the ``traffic`` dataset's columns): the ends of green
observed (``greens``), the share of them that left cars queueing (``failed``), the cars left per
approach lane (``left``) and whether that flags the trip ``saturated``; ``--no-state``: without
recording it (what recording costs); ``--car-action-step-s 1``: the background cars decide
once a second instead of every step (SUMO's ``actionStepLength``); ``--sumo-step-s 1``: the
whole simulation, the train included, at 1 s steps (``[sumo] step_length_s``; the demo's is
0.5 s). The trip's cost grows with the vehicles SUMO moves: with the demand and,
once the corridor saturates, with its queues.

``--section-km L``: the trip in sections of about L km (``[sumo] section_m``), each a SUMO
simulation of its own in a worker process (as the stage runs them), with the traffic of its
stretch only; prints the sections instead of the end-of-run counts (``in net`` and
``pending`` are those of one in-process simulation).

``--flows``: for the whole-route trips, the cars per hour that entered the arterial's edges at a
quarter, half and three quarters of the route in each direction from ``--count-from`` seconds
(default 1200: an 18 km corridor is still filling for about its cars' mean travel time after
the 300 s warm-up) to the train's arrival (``passed``, cars already on an edge then included) against the corridor model's flow there
(``demand``, :func:`pipeline.demand.od_table`): below the corridor's capacity the two agree;
where its junctions cannot pass the demand, the flow falls along the corridor and queues grow.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import os
import sys
import tempfile
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]


def _generator():
    spec = importlib.util.spec_from_file_location(
        "trackwear_bench_synthetic_route", os.path.join(_HERE, "_synthetic_route.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _watched_edges(net_file, route_edges) -> list[str]:
    """The route's edges at 1/4, 1/2 and 3/4 of its edges and the opposite edges between the
    same junctions."""
    from pipeline.sumo_network import read_net

    net = read_net(str(net_file))
    out = []
    for i in (len(route_edges) // 4, len(route_edges) // 2, 3 * len(route_edges) // 4):
        e = net.getEdge(route_edges[i])
        out.append(e.getID())
        out += [o.getID() for o in e.getToNode().getOutgoing()
                if o.getToNode() == e.getFromNode() and o.getFunction() != "internal"]
    return out


def _state(traffic, out, spec) -> str:
    """The trip's traffic state at the signals ahead of the train (pipeline.traffic.traffic_state)."""
    if not spec.approaches:
        return ""
    st = traffic.traffic_state(out["_green_ends"], spec.approaches)
    flag = {True: "saturated", False: "", None: "too few greens"}[st["saturated"]]
    return (f"  greens {st['green_ends']:4d} failed {st['cycle_failure_share']:5.2f} left "
            f"{st['residual_queue_veh_per_lane']:5.2f} veh/lane {flag}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length-km", type=float, default=18.0)
    ap.add_argument("--demands", default="400,700,1000,1350,1600",
                    help="vehicles_per_hour values, comma-separated")
    ap.add_argument("--seed", type=int, default=0, help="traffic seed of every trip")
    ap.add_argument("--section-km", type=float, default=0.0,
                    help="simulate each trip in sections of about this length (0: whole)")
    ap.add_argument("--warmup-s", type=float, default=None,
                    help="[sumo] warmup_s (default: the generated route's, 300 s)")
    ap.add_argument("--overlap-m", type=float, default=None,
                    help="[sumo] section_overlap_m (default 1000 m)")
    ap.add_argument("--flows", action="store_true",
                    help="whole-route trips: flow passed against demand at three points")
    ap.add_argument("--no-state", action="store_true",
                    help="do not record the traffic state (its cost: against a run without)")
    ap.add_argument("--count-from", type=float, default=1200.0,
                    help="--flows counts from this simulation time [s]")
    ap.add_argument("--car-action-step-s", type=float, default=0.0,
                    help="the background cars' actionStepLength [s] (SUMO: how often a "
                         "driver decides; 0: every step, as the pipeline runs): what a "
                         "coarser decision interval saves and what it changes")
    ap.add_argument("--sumo-step-s", type=float, default=None,
                    help="[sumo] step_length_s (default the generated route's, the demo's "
                         "0.5 s)")
    args = ap.parse_args(argv)
    if args.car_action_step_s > 0:
        from pipeline import demand

        demand.CAR_VTYPE["actionStepLength"] = f"{args.car_action_step_s:g}"
    import pipeline.sumo_trip as sumo_trip
    import pipeline.traffic as traffic
    from pipeline.sumo_network import build_network, geometry_on

    gen = _generator()
    with tempfile.TemporaryDirectory() as tmp:
        folder = gen.generate(os.path.join(tmp, "route"),
                              gen.RouteSpec(args.length_km, day_types=1, bands=1))
        cfg = traffic.as_sumo_config(folder)
        cfg = dataclasses.replace(
            cfg, section_m=1000.0 * args.section_km,
            warmup_s=cfg.warmup_s if args.warmup_s is None else args.warmup_s,
            section_overlap_m=cfg.section_overlap_m if args.overlap_m is None else args.overlap_m,
            step_length_s=cfg.step_length_s if args.sumo_step_s is None else args.sumo_step_s)
        net = build_network(cfg, os.path.join(tmp, "cache"))
        geo = geometry_on(cfg, net)
        dwell = {s: 20.0 for s in geo.stops}
        print(f"{args.length_km:g} km, {len(geo.stops)} stops, {len(geo.signals)} signals, "
              f"step {cfg.step_length_s:g} s, {os.cpu_count()} cores")
        print(f"{'veh/h':>6s} {'wall s':>7s} {'trip s':>7s} {'x real':>7s} {'in net':>7s} "
              f"{'pending':>8s}")
        total = 0.0
        for vph in (float(v) for v in args.demands.split(",")):
            spec = traffic._prepare(cfg, "bench", vph, dwell, args.seed,
                                    os.path.join(tmp, "cache"))
            if args.no_state:
                spec = dataclasses.replace(spec, approaches=())
            if spec.splits:
                t0 = time.perf_counter()
                out = traffic._run_in_worker(spec)
                wall = time.perf_counter() - t0
                trip = float(out["time_s"][-1])
                total += wall
                print(f"{vph:6.0f} {wall:7.1f} {trip:7.0f} {trip / wall:7.0f} "
                      f"{len(spec.splits) + 1:>7d} sections, cut at {', '.join(spec.splits)}"
                      + _state(traffic, out, spec))
                continue
            seen = {}
            drive = sumo_trip._drive
            watch = _watched_edges(net, cfg.route_edges) if args.flows else []
            passed = {e: set() for e in watch}

            def counting(libsumo, plan, seen=seen, drive=drive, passed=passed):
                if passed:
                    step = libsumo.simulationStep

                    def sampled():
                        step()
                        if libsumo.simulation.getTime() >= args.count_from:
                            for e, ids in passed.items():
                                ids.update(libsumo.edge.getLastStepVehicleIDs(e))

                    libsumo.simulationStep = sampled
                rows = drive(libsumo, plan)
                seen["t_end"] = libsumo.simulation.getTime()
                seen["running"] = libsumo.vehicle.getIDCount()
                seen["pending"] = len(libsumo.simulation.getPendingVehicles())
                return rows

            sumo_trip._drive = counting
            try:
                t0 = time.perf_counter()
                out = traffic._run_trip(spec)
                wall = time.perf_counter() - t0
            finally:
                sumo_trip._drive = drive
            trip = float(out["time_s"][-1])
            total += wall
            print(f"{vph:6.0f} {wall:7.1f} {trip:7.0f} {trip / wall:7.0f} "
                  f"{seen['running']:7d} {seen['pending']:8d}" + _state(traffic, out, spec))
            if passed and seen["t_end"] <= args.count_from + 60.0:
                print(f"        --flows: the train arrived at {seen['t_end']:.0f} s, before "
                      f"--count-from {args.count_from:g} s had a minute to count")
            elif passed:
                from pipeline.demand import od_table

                od = od_table(cfg, net)
                hours = (seen["t_end"] - args.count_from) / 3600.0
                print("        " + "  ".join(
                    f"{e}: demand {vph * sum(r for r, p in od if e in p):.0f} passed "
                    f"{len(ids) / hours:.0f}" for e, ids in passed.items()) + " veh/h")
        print(f"total {total:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
