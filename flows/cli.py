"""The ``trackwear`` command line.

Prefect is imported only by the sub-commands that orchestrate (``run``, ``serve``), so
``validate``, ``report``, ``paper`` and ``compare`` start fast.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import traceback
import warnings
from pathlib import Path

from models.errors import InputError, SimulationError, TrackwearError

log = logging.getLogger("trackwear")


def _compare(args) -> int:
    """Quarter-car comparison of all strategies on an ISO 8608 road at constant speed."""
    from models import quarter_car, road
    from models.control import STRATEGIES
    from models.vehicle import QuarterCar

    car = QuarterCar.from_paper()
    speed = args.speed_kmh / 3.6
    prof = road.profile(speed * args.seconds + 1.0, 0.05, args.road_class, seed=args.seed)
    rows = []
    base = None
    for s in STRATEGIES:
        r = quarter_car.simulate_on_profile(car, s, prof, speed, 1e-3, duration_s=args.seconds,
                                            damper_time_constant_s=args.lag_ms / 1e3,
                                            min_dwell_s=args.dwell_ms / 1e3)
        sm = r.summary(skip_s=2.0)
        if base is None:
            base = sm
        rows.append((s, sm))
    damper = ("ideal damper (the paper's)" if args.lag_ms == 0 and args.dwell_ms == 0 else
              f"damper lag {args.lag_ms:g} ms, minimum dwell {args.dwell_ms:g} ms")
    print(f"Quarter car (paper lead car / 4), ISO 8608 class {args.road_class}, "
          f"{args.speed_kmh:g} km/h, {args.seconds:g} s, seed {args.seed}, {damper}")
    print(f"{'strategy':20s} {'rms body acc':>13s} {'rms tyre dyn':>13s} {'DLC':>7s} "
          f"{'vs passive':>11s} {'switch/s':>9s}")
    for s, sm in rows:
        red = 100 * (1 - sm["rms_tyre_force_dynamic_n"] / base["rms_tyre_force_dynamic_n"])
        print(f"{s:20s} {sm['rms_body_acceleration_m_s2']:11.4f} m/s2 "
              f"{sm['rms_tyre_force_dynamic_n']:11.1f} N {sm['dlc']:7.4f} {red:10.2f}% "
              f"{sm['switches_per_s']:9.1f}")
    return 0


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def _years(value: str) -> list[int]:
    try:
        years = [int(v) for v in _csv(value)]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--years takes whole years separated by commas, e.g. 1,5,10; got {value!r}") from None
    if not years or any(y < 1 for y in years):
        raise argparse.ArgumentTypeError(f"--years must be whole years >= 1, got {value!r}")
    return years


def _positive(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {value!r}")
    return n


def _strategies(value: str) -> list[str]:
    from models.control import STRATEGIES

    names = _csv(value)
    bad = [n for n in names if n not in STRATEGIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown strategy {', '.join(bad) or value!r}; allowed: {', '.join(STRATEGIES)}")
    return names


def _run(args) -> int:
    """Assess a route end to end with the Prefect flow; then write its report."""
    from pipeline import assess

    # every argument and input is checked before Prefect is imported or a server starts
    if args.run_id is not None:
        from pipeline.datasets import check_name

        check_name("--run-id", args.run_id)
    if args.dask_address and args.runner != "dask":
        raise InputError(f"--dask-address {args.dask_address!r} needs --runner dask "
                         f"(got --runner {args.runner})")
    assess.prepare(args.route_dir, args.strategies, args.years, args.seeds)
    from flows import assess_flow

    run_id = assess_flow.run(args.route_dir, out_dir=args.out, strategies=args.strategies,
                             years=args.years, seeds=args.seeds, runner=args.runner,
                             dask_address=args.dask_address, workers=args.workers,
                             run_id=args.run_id, report=not args.no_report,
                             use_cache=not args.no_cache, checked=True)
    print(f"run {run_id}: datasets under {args.out}/datasets, report under {args.out}/reports")
    return 0


def _validate(args) -> int:
    """Check a route folder as `run` would: config, GTFS feed, SUMO network and stops, their
    agreement (served stops, stop order and direction, segment coverage, trips in bands), the
    background inputs, and a smoke run of the train alone in SUMO."""
    from pipeline import checks
    from pipeline.assess import prepare

    plan = prepare(args.route_dir)
    cfg = plan.config
    from pipeline import traffic

    geo = traffic.route_geometry(cfg.sumo)
    axles = cfg.vehicle.axle_loads_n()
    total = sum(load for _, load in axles)
    print(f"vehicle: {cfg.vehicle.describe()}, {cfg.vehicle.total_mass_kg():.0f} kg "
          f"(also SUMO's mass)")
    for name, load in axles:
        print(f"  {name:12s} {load / 1e3:8.2f} kN static")
    print(f"  {'sum':12s} {total / 1e3:8.2f} kN ({len(axles)} axles)")
    if cfg.structures:
        used = {s.pavement for s in cfg.segments if s.pavement}
        print("structures: " + ", ".join(
            f"{st.name} ({st.surface}, {len(st.layers)} layers"
            f"{'' if st.name in used else ', unused'})" for st in cfg.structures))
    print(f"network: {len(geo.route_edges)} route edges, {len(geo.stops)} bus stops, "
          f"{len(geo.signals)} signals, route length {geo.length_m:.1f} m; segments cover it")
    if args.no_smoke:
        print("smoke run: skipped (--no-smoke)")
    else:
        smoke = checks.check_simulation(plan)
        longest = max(smoke.signal_waits, key=lambda w: w.wait_s, default=None)
        wait = (f", longest signal wait {longest.wait_s:.0f} s at {longest.tls_id!r}"
                if longest else ", no signal wait")
        print(f"smoke run (the train alone, background {cfg.sumo.background!r} checked): "
              f"{smoke.trip_s:.0f} s over {smoke.length_m:.0f} m, {len(smoke.stops_served)} "
              f"stops served{wait}"
              + (f"; in {len(smoke.sections) + 1} sections, cut at {', '.join(smoke.sections)}"
                 if smoke.sections else ""))
    print(f"route {plan.route}: {len(plan.patterns)} service patterns, "
          f"{len(plan.traffic_jobs)} sample trips, {plan.parameters['annual_passes']} passes "
          f"in the first year, route length {geo.length_m:.0f} m: OK")
    return 0


def _init_route(args) -> int:
    """Map a GTFS line onto a SUMO network and write a route folder per direction."""
    from pipeline import onboard

    routes = onboard.init_route(args.out_dir, args.gtfs, args.route_id, args.net,
                                args.direction, name=args.name, segment_m=args.segment_m,
                                vehicles_per_hour=args.vehicles_per_hour,
                                overwrite=args.overwrite)
    print(onboard.summary_table(routes))
    print("next: `trackwear route-info <folder>` to place segments, then "
          "`trackwear validate <folder>`")
    return 0


def _route_info(args) -> int:
    """A route's edges, stops, signals and segments on its chainage."""
    from pipeline import onboard

    print(onboard.route_info(args.route_dir))
    return 0


def _serve(args) -> int:
    """Register one scheduled deployment per route and serve them (needs a Prefect server)."""
    from flows import assess_flow

    ids = assess_flow.serve(args.route_dirs, out_dir=args.out, register_only=args.register_only)
    for i in ids:
        print(i)
    return 0


def _tune(args) -> int:
    """Tune each damper law's parameters for a route: the Pareto front of the rms dynamic tyre
    load against the lead car's comfort, searched on a quarter-car surrogate driven by the
    route's own SUMO speeds and road, its knee and end points verified on the train model.
    Writes the `tuning` dataset, a [[control.laws]] snippet to paste into route.toml, and a
    PDF with the Pareto chart."""
    from pipeline import assess, tune

    if args.run_id is not None:
        from pipeline.datasets import check_name

        check_name("--run-id", args.run_id)
    run_id = args.run_id or "tune-" + assess.new_run_id()
    result = tune.tune(args.route_dir, args.out, budget_min=args.budget_min,
                       strategies=args.strategies, workers=args.workers, seed=args.seed,
                       max_patterns=args.patterns,
                       progress=lambda msg: print(msg, flush=True))
    paths = tune.write_outputs(args.out, result, run_id)
    t = result.timings
    print(f"tuning {run_id}: {t['evaluations']} evaluations, {t['train_runs']} train runs, "
          f"{t['total_s'] / 60:.1f} min; comfort objective {result.comfort_metric}")
    ag = result.agreement
    print(f"surrogate vs train at the default parameters: road rho "
          f"{ag['road']['spearman']:.2f}, comfort rho {ag['comfort']['spearman']:.2f}")
    s = result.summary
    print("beats passive on both (train, verified): "
          + (", ".join(s.get("beats_passive_train") or []) or "none"))
    for k, v in paths.items():
        print(f"  {k}: {v}")
    return 0


def _paper(args) -> int:
    """The paper's case beside its Tables 4, 6, 7 and 9."""
    from pipeline import paper

    paper.main(out_dir=args.out, seconds=args.seconds, seed=args.seed)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from models.control import STRATEGIES

    p = argparse.ArgumentParser(prog="trackwear", description=(
        "Pavement damage and ride comfort of guided rubber-tyred transit under semi-active "
        "suspension strategies."))
    p.add_argument("--version", action="version", version=_version())
    p.add_argument("--log-level", default="warning",
                   choices=("debug", "info", "warning", "error"),
                   help="log level of trackwear's own messages (default warning)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    from models.control import strategy_help

    r = sub.add_parser("run", help="assess a route end to end (Prefect flow), then report",
                       description=_run.__doc__ + "\n\nstrategies:\n" + strategy_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("route_dir", help="route folder holding route.toml")
    r.add_argument("--out", default="out", help="output folder for datasets and reports (default out)")
    r.add_argument("--strategies", type=_strategies, default=list(STRATEGIES),
                   help=f"comma-separated damper strategies (default all {len(STRATEGIES)}: "
                        + ",".join(STRATEGIES) + "); passive is always included")
    r.add_argument("--years", type=_years, default=None,
                   help="assessment horizons in years, e.g. 1,5,10 (default the route's)")
    r.add_argument("--seeds", type=_positive, default=None,
                   help="SUMO sample trips per service pattern (default the route's sumo.sample_trips)")
    r.add_argument("--runner", choices=("process", "dask"), default="process",
                   help="task runner: a local process pool (default) or Dask")
    r.add_argument("--dask-address", default=None,
                   help="address of an existing dask.distributed scheduler (with --runner dask); "
                        "without it a local cluster is started")
    r.add_argument("--workers", type=_positive, default=None,
                   help="worker processes (default 2)")
    r.add_argument("--run-id", default=None, help="run id (default: UTC time and a random suffix)")
    r.add_argument("--no-report", action="store_true", help="do not write the PDF report")
    r.add_argument("--no-cache", action="store_true", help="recompute cached simulations")
    r.set_defaults(func=_run)

    v = sub.add_parser("validate", help="check a route folder without simulating",
                       description=_validate.__doc__)
    v.add_argument("route_dir", help="route folder holding route.toml")
    v.add_argument("--no-smoke", action="store_true",
                   help="skip the SUMO checks (background inputs, smoke run of the train)")
    v.set_defaults(func=_validate)

    ir = sub.add_parser("init-route", help="a route folder from an agency's GTFS and a SUMO "
                        "network", description=_init_route.__doc__ + (
                            " With --direction both, OUT_DIR/direction_0 and OUT_DIR/"
                            "direction_1: each direction drives its own lane, so it is its own "
                            "route (wheel path, segments, stops)."))
    ir.add_argument("out_dir", help="folder to write (created)")
    ir.add_argument("--gtfs", required=True, help="the agency's feed (folder or .zip)")
    ir.add_argument("--route-id", required=True, help="GTFS route_id of the line")
    ir.add_argument("--net", required=True,
                    help="SUMO network with a geo-projection (.net.xml or .net.xml.gz)")
    ir.add_argument("--direction", choices=("0", "1", "both"), default="both",
                    help="GTFS direction_id to onboard (default both: one folder each)")
    ir.add_argument("--name", default=None, help="route name (default <route_id>-d<direction>)")
    ir.add_argument("--segment-m", type=float, default=500.0,
                    help="default segment length [m] (default 500)")
    ir.add_argument("--vehicles-per-hour", type=float, default=600.0,
                    help="placeholder background demand, car trips per hour over the network "
                         "(default 600)")
    ir.add_argument("--overwrite", action="store_true", help="replace an existing route.toml")
    ir.set_defaults(func=_init_route)

    ri = sub.add_parser("route-info", help="edges, stops, signals and segments by chainage",
                        description=_route_info.__doc__)
    ri.add_argument("route_dir", help="route folder holding route.toml")
    ri.set_defaults(func=_route_info)

    import reports

    reports.add_parser(sub)

    sv = sub.add_parser("serve", help="scheduled nightly deployments, one per route",
                        description=_serve.__doc__)
    sv.add_argument("route_dirs", nargs="+", help="route folders")
    sv.add_argument("--out", default="out", help="output folder of the scheduled runs")
    sv.add_argument("--register-only", action="store_true",
                    help="create the deployments on the server and exit instead of serving")
    sv.set_defaults(func=_serve)

    tu = sub.add_parser("tune", help="tune each damper law for a route (Pareto front)",
                        description=_tune.__doc__)
    tu.add_argument("route_dir", help="route folder holding route.toml")
    tu.add_argument("--out", default="out", help="output folder (default out)")
    tu.add_argument("--budget-min", type=float, default=10.0,
                    help="wall-time budget of the whole tuning [min] (default 10)")
    tu.add_argument("--strategies", type=_strategies, default=None,
                    help="laws to tune (default all); passive is always included")
    tu.add_argument("--workers", type=_positive, default=None,
                    help="worker processes (default 2)")
    tu.add_argument("--patterns", type=_positive, default=3,
                    help="the most travelled service patterns to drive (default 3)")
    tu.add_argument("--seed", type=int, default=0, help="seed of the search (default 0)")
    tu.add_argument("--run-id", default=None, help="run id (default tune-<UTC time>-<suffix>)")
    tu.set_defaults(func=_tune)

    pp = sub.add_parser("paper", help="the paper's case beside its Tables 4, 6, 7, 9",
                        description=_paper.__doc__)
    pp.add_argument("--out", default="out", help="folder for the Parquet tables (default out)")
    pp.add_argument("--seconds", type=float, default=120.0, help="simulated time [s]")
    pp.add_argument("--seed", type=int, default=1, help="road profile seed")
    pp.set_defaults(func=_paper)

    c = sub.add_parser("compare", help="quarter-car comparison of the eight strategies",
                       description=_compare.__doc__)
    c.add_argument("--road-class", default="B", help="ISO 8608 class A-H (default B)")
    c.add_argument("--speed-kmh", type=float, default=60.0, help="constant speed [km/h]")
    c.add_argument("--seconds", type=float, default=120.0, help="simulated time [s]")
    c.add_argument("--seed", type=int, default=1, help="road profile seed")
    c.add_argument("--lag-ms", type=float, default=0.0,
                   help="damper first-order lag [ms] (default 0: the paper's ideal damper; "
                        "routes use 10)")
    c.add_argument("--dwell-ms", type=float, default=0.0,
                   help="minimum dwell between switches [ms] (default 0; routes use 10)")
    c.set_defaults(func=_compare)
    return p


def _version() -> str:
    from pipeline.provenance import git_commit, package_version

    commit = git_commit()
    return f"trackwear {package_version()}" + (f" (git {commit})" if commit else "")


def log_file() -> Path:
    """Where tracebacks of unexpected errors go: $TRACKWEAR_LOG, else the user's state folder."""
    if os.environ.get("TRACKWEAR_LOG"):
        return Path(os.environ["TRACKWEAR_LOG"])
    state = Path(os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state")
    return state / "trackwear" / "trackwear.log"


def _log_traceback(command: str, exc: BaseException) -> Path | None:
    path = log_file()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a", encoding="utf-8") as f:
            import datetime as dt

            f.write(f"--- {dt.datetime.now(dt.UTC).isoformat()} trackwear {command}\n")
            f.write("".join(traceback.format_exception(exc)))
        return path
    except OSError:
        return None


def main(argv=None) -> int:
    """The ``trackwear`` command. Exit codes: 0 done, 2 bad input, 1 failed, 130 interrupted."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log_level.upper()),
                        format="%(levelname)s %(name)s: %(message)s")
    command = args.command

    def show(message, category, filename, lineno, file=None, line=None):  # one line per warning
        print(f"trackwear {command}: warning: {message}", file=sys.stderr)

    warnings.showwarning = show
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"trackwear {command}: interrupted", file=sys.stderr)
        return 130
    except InputError as exc:  # names the file, row or field
        print(f"trackwear {command}: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"trackwear {command}: failed: {exc}", file=sys.stderr)
        return 1
    except TrackwearError as exc:
        print(f"trackwear {command}: failed: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug, not bad input: one line here, the traceback in the log
        path = _log_traceback(command, exc)
        where = f" (traceback in {path})" if path else ""
        log.debug("traceback", exc_info=exc)
        print(f"trackwear {command}: internal error: {type(exc).__name__}: {exc}{where}",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
