"""docs/new_route.md, run as written (issue 13): a route on SUMO's own OSM network of
Berlin-Adlershof, built by ``init-route`` from the tutorial's feed, validates and runs end to end
(two strategies, one seed), prints what the page shows, and counts the passes an independent
count of the feed gives."""

from __future__ import annotations

import csv
import datetime as dt
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from pipeline import datasets

from .conftest import REPO

DOC = REPO / "docs" / "new_route.md"
FEED = REPO / "data" / "feeds" / "adlershof"


def steps() -> list[tuple[str, list[str]]]:
    """(command, expected stdout lines) of every ``$ `` line in the page's console blocks."""
    out = []
    for block in re.findall(r"```console\n(.*?)```", DOC.read_text(), re.S):
        for line in block.rstrip("\n").split("\n"):
            if line.startswith("$ "):
                out.append((line[2:], []))
            else:
                out[-1][1].append(line)
    return out


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory, prefect_server):
    """Run the page's commands in order, in one shell, from a folder laid out like the
    repository root (its .venv and data); returns (folder, [(command, expected, got)])."""
    root = tmp_path_factory.mktemp("tutorial")
    (root / ".venv").symlink_to(Path(sys.executable).parents[1])
    (root / "data").symlink_to(REPO / "data")
    script = ["set -u"]
    for i, (cmd, _) in enumerate(steps()):
        script += [f"echo '@@@ {i}'", cmd, "rc=$?", "if [ $rc != 0 ]; then echo \"@@@ failed $rc\"; "
                   "exit $rc; fi"]
    proc = subprocess.run(["bash", "-c", "\n".join(script)], cwd=root, capture_output=True,
                          text=True, timeout=900, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    got = re.split(r"^@@@ \d+\n", proc.stdout, flags=re.M)[1:]
    return root, [(c, e, g.rstrip("\n").split("\n") if g.strip() else [])
                  for (c, e), g in zip(steps(), got)]


def test_the_page_has_the_steps():
    cmds = [c for c, _ in steps()]
    assert any("init-route" in c and "--net" in c for c in cmds)
    assert [c.split()[1] for c in cmds if c.startswith(".venv/bin/trackwear")] == [
        "init-route", "route-info", "validate", "run"]


def test_every_command_prints_what_the_page_shows(tutorial):
    _, results = tutorial
    for cmd, expected, got in results:
        assert got == expected, f"{cmd}\n--- page\n" + "\n".join(expected) + "\n--- got\n" + \
            "\n".join(got)


def independent_passes(years: int) -> int:
    """Runs of route A1 direction 0 on 365 x years dates from 2027-01-01, counted from the CSV
    files with the GTFS rules only (calendar, calendar_dates, frequencies end-exclusive)."""
    def rows(name):
        with open(FEED / name, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))

    days = ["monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday"]
    cal = {r["service_id"]: r for r in rows("calendar.txt")}
    exc = {(r["service_id"], r["date"]): r["exception_type"] for r in rows("calendar_dates.txt")}
    trips = [t for t in rows("trips.txt") if t["route_id"] == "A1" and t["direction_id"] == "0"]

    def secs(hms):
        h, m, s = map(int, hms.split(":"))
        return 3600 * h + 60 * m + s

    per_trip = {}
    for f in rows("frequencies.txt"):
        n = math.ceil((secs(f["end_time"]) - secs(f["start_time"])) / int(f["headway_secs"]))
        per_trip[f["trip_id"]] = per_trip.get(f["trip_id"], 0) + n
    total = 0
    start = dt.date(2027, 1, 1)
    for k in range(365 * years):
        d = start + dt.timedelta(days=k)
        key = d.strftime("%Y%m%d")
        for t in trips:
            c = cal.get(t["service_id"])
            on = bool(c) and c[days[d.weekday()]] == "1" and c["start_date"] <= key <= c["end_date"]
            e = exc.get((t["service_id"], key))
            on = (on or e == "1") and e != "2"
            if on:
                total += per_trip.get(t["trip_id"], 1)
    return total


def test_run_on_the_real_network_counts_the_feeds_passes(tutorial):
    root, _ = tutorial
    out = root / "out"
    runs = datasets.read(out, "runs", route="A1-d0")
    assert list(runs["status"]) == ["succeeded"]
    damage = datasets.read(out, "damage", route="A1-d0", run_id="tutorial")
    assert set(damage["strategy"]) == {"passive", "improved-sh-gh-add"}
    by_horizon = damage.groupby("horizon_years")["passes"].agg(["min", "max"])
    for years in (1, 10):
        n = independent_passes(years)
        assert by_horizon.loc[years, "min"] == by_horizon.loc[years, "max"] == n, (years, n)
    assert independent_passes(1) == 5877
    traj = datasets.read(out, "trajectories", route="A1-d0", run_id="tutorial")
    assert traj["pattern"].nunique() == 3 and traj.groupby("pattern")["trip"].nunique().max() == 1
    assert (out / "reports" / "A1-d0" / "tutorial.pdf").stat().st_size > 50_000
    mepdg = damage[(damage["damage_model"] == "mepdg") & (damage["distress"] == "total_rut")
                   & (damage["wander_sd_m"] == 0)]
    assert mepdg["valid"].all() and pd.notna(mepdg["value"]).all()
