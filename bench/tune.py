"""Benchmark ``trackwear tune``: wall time, evaluations, and the surrogate-vs-train agreement.

Run: ``.venv/bin/python bench/tune.py [--route data/routes/demo] [--budget-min 10]``.

Runs the command as a user would (``trackwear tune ROUTE --budget-min N`` in a fresh output
folder, so SUMO's trips are not cached), times it from outside, and prints from the run's
``summary.json``: each phase's seconds, the number of surrogate evaluations and train runs, the
cost of one evaluation on each model, Spearman's rho and the share of pairs ordered alike of the
laws' rankings at their default parameters (surrogate against train), and which laws have a
setting better than passive on both objectives on each model.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--route", default="data/routes/demo")
    ap.add_argument("--budget-min", type=float, default=10.0)
    ap.add_argument("--patterns", type=int, default=3)
    args = ap.parse_args(argv)
    exe = Path(sys.executable).with_name("trackwear")
    with tempfile.TemporaryDirectory(prefix="bench-tune-") as out:
        t0 = time.perf_counter()
        subprocess.run([str(exe), "tune", args.route, "--out", out, "--budget-min",
                        str(args.budget_min), "--patterns", str(args.patterns)], check=True)
        wall = time.perf_counter() - t0
        summary = next(Path(out, "tuning").rglob("summary.json"))
        s = json.loads(summary.read_text())
        import pandas as pd

        rows = pd.read_parquet(next(Path(out, "datasets", "tuning").rglob("*.parquet")))
    t, ag, v = s["timings"], s["agreement"], s["summary"]
    print(f"\ntrackwear tune {args.route} --budget-min {args.budget_min:g} on "
          f"{os.cpu_count()} cores: {wall:.0f} s wall ({wall / 60:.1f} min)")
    print(f"  patterns driven: {', '.join(t['patterns'])}; {t['steps_per_eval']} steps per "
          "evaluation")
    print(f"  phases [s]: SUMO {t['sumo_s']:.0f}, defaults {t['defaults_s']:.0f}, search "
          f"{t['search_s']:.0f}, verification {t['verify_s']:.0f}")
    print(f"  evaluations: {t['evaluations']} on the surrogate ({t['surrogate_eval_s']:.2f} s "
          f"each), {t['train_runs']} on the train ({t['train_eval_s']:.1f} s each, per worker)")
    print(f"  comfort objective: {s['comfort_metric']} (passive crest factor "
          f"{s['crest_factor']:.1f})")
    for k in ("road", "comfort"):
        a = ag[k]
        print(f"  agreement at the defaults, {k}: Spearman rho {a['spearman']:.3f}, pairs "
              f"alike {100 * a['pairs_alike']:.0f} % of {a['pairs']}")
    print(f"  better than passive on both: surrogate {v.get('beats_passive_surrogate')}, "
          f"train (verified points) {v.get('beats_passive_train')}")
    ref = rows[(rows["law"] == "passive") & (rows["source"] == "default")].iloc[0]
    print("  train model, each law's knee against passive at its default (negative: better):")
    for law, g in rows.groupby("law", sort=False):
        k = g[g["role"].fillna("").str.split(";").apply(lambda r: "knee" in r)
              & g["verified"]]
        d = g[g["source"] == "default"]
        for label, r in (("default", d), ("knee", k)):
            if r.empty:
                continue
            r = r.iloc[0]
            print(f"    {law:20s} {label:8s} road {100 * (r.road_train_n / ref.road_train_n - 1):+6.1f} %"
                  f"  comfort {100 * (r.comfort_train / ref.comfort_train - 1):+6.1f} %"
                  f"  switches {r.switches_train_per_s:6.0f}/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
