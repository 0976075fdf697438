"""The ``trackwear`` command line.

Prefect is imported only by the sub-commands that orchestrate (``run``, ``serve``), so
``validate``, ``report``, ``paper`` and ``compare`` start fast.
"""

from __future__ import annotations

import argparse
import sys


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
        r = quarter_car.simulate_on_profile(car, s, prof, speed, 1e-3, duration_s=args.seconds)
        sm = r.summary(skip_s=2.0)
        if base is None:
            base = sm
        rows.append((s, sm))
    print(f"Quarter car (paper lead car / 4), ISO 8608 class {args.road_class}, "
          f"{args.speed_kmh:g} km/h, {args.seconds:g} s, seed {args.seed}")
    print(f"{'strategy':20s} {'rms body acc':>13s} {'rms tyre dyn':>13s} {'DLC':>7s} "
          f"{'vs passive':>11s} {'switch/s':>9s}")
    for s, sm in rows:
        red = 100 * (1 - sm["rms_tyre_force_dynamic_n"] / base["rms_tyre_force_dynamic_n"])
        print(f"{s:20s} {sm['rms_body_acceleration_m_s2']:11.4f} m/s2 "
              f"{sm['rms_tyre_force_dynamic_n']:11.1f} N {sm['dlc']:7.4f} {red:10.2f}% "
              f"{sm['switches_per_s']:9.1f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="trackwear", description=(
        "Pavement damage and ride comfort of guided rubber-tyred transit under semi-active "
        "suspension strategies."))
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("compare", help="quarter-car comparison of the eight strategies")
    c.add_argument("--road-class", default="B", help="ISO 8608 class A-H (default B)")
    c.add_argument("--speed-kmh", type=float, default=60.0, help="constant speed [km/h]")
    c.add_argument("--seconds", type=float, default=120.0, help="simulated time [s]")
    c.add_argument("--seed", type=int, default=1, help="road profile seed")
    c.set_defaults(func=_compare)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"trackwear {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
