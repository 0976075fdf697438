"""Benchmark the GTFS reader at agency scale: ``read_feed`` + a year of ``trips_per_date``
against ``pyarrow.csv`` and ``pandas.read_csv`` reading the same files (issue 15).

Run: ``.venv/bin/python bench/gtfs.py [--routes 200] [--trips 100000] [--stops-per-trip 30]
[--out DIR] [--repeat 1]``.

A seeded generator writes a synthetic agency feed (agency, stops, routes, trips, stop_times,
calendar, calendar_dates; default 200 routes, 100 000 trips, 3 million stop_times rows, about
110 MB) to a temporary folder (or ``--out``). Each measurement then runs in a fresh subprocess
of the same interpreter, so its peak resident memory (``ru_maxrss``) is its own:

* ``pyarrow.csv`` (all columns as text, and with type inference) of every file of the feed,
* ``pandas.read_csv(dtype=str)`` of stop_times.txt,
* ``pipeline.gtfs.read_feed`` + ``pipeline.timetable.trips_per_date`` over 2027 (365 dates).

The table gives wall time [s], the ratio to the faster ``pyarrow.csv`` reading, and the peak
RSS [MB] of the subprocess (VmHWM; with the RSS after its imports, interpreter and libraries).
Target (issue 15): read_feed + a year within 20x of pyarrow.csv, peak RSS under 1 GB.

:func:`make_feed` is also used by ``tests/test_gtfs_scale.py`` with a few thousand rows.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from datetime import date, timedelta
from pathlib import Path

# run as a script, this file's folder comes first on sys.path and bench/pipeline.py would
# shadow the ``pipeline`` package
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

import numpy as np  # noqa: E402

YEAR = ("2027-01-01", "2027-12-31")
"""The service year of the generated feed (calendar.txt) and of the trips_per_date window."""
FILES = ("agency.txt", "stops.txt", "routes.txt", "trips.txt", "stop_times.txt", "calendar.txt",
         "calendar_dates.txt")
_HOLIDAYS = ("20270101", "20270326", "20270329", "20270501", "20270506", "20270517",
             "20271003", "20271225", "20271226")


def _hms_table(max_s: int) -> np.ndarray:
    """'HH:MM:SS' for every second 0..max_s, and '' at index max_s + 1 (untimed stops)."""
    s = np.arange(max_s + 1)
    h, m, sec = s // 3600, s // 60 % 60, s % 60
    out = np.char.add(np.char.add(np.char.add(np.char.zfill(h.astype(str), 2), ":"),
                                  np.char.add(np.char.zfill(m.astype(str), 2), ":")),
                      np.char.zfill(sec.astype(str), 2))
    return np.append(out, "")


def _write(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write a CSV of text columns (no value needs quoting) with pyarrow, LF line ends."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    table = pa.table({k: pa.array(np.asarray(v).astype(str)) for k, v in columns.items()})
    with open(path, "wb") as fh:
        fh.write((",".join(columns) + "\n").encode())
        pacsv.write_csv(table, fh, pacsv.WriteOptions(include_header=False, quoting_style="none"))


def make_feed(out: str | Path, routes: int = 200, trips: int = 100_000,
              stops_per_trip: int = 30, seed: int = 0, untimed_share: float = 0.1,
              frequencies: int = 0) -> dict[str, int]:
    """Write a synthetic agency feed to the folder ``out``; return its row counts per file.

    Parameters
    ----------
    out : str or Path
        Folder (created if needed).
    routes : int
        Routes; each has a fixed stop pattern of ``stops_per_trip +- 1/3`` stops (direction 1
        runs it backwards) drawn from a shared pool of ``routes * stops_per_trip / 2`` stops.
    trips : int
        Trips, spread evenly over the routes, on service WD (Monday-Friday, 70 %), SA or SU;
        first departures 04:30-25:00, in random order in the files.
    stops_per_trip : int
        Mean stops per trip (stop_times rows = trips x about this).
    seed : int
        Seed of the generator; the same arguments write the same bytes.
    untimed_share : float
        Share of the intermediate stops without arrival/departure times (timepoint 0).
    frequencies : int
        Trips of route 0 turned into frequency templates (frequencies.txt written when > 0).

    Returns
    -------
    dict
        File name -> data rows.
    """
    rng = np.random.default_rng(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n_pool = max(2, routes * stops_per_trip // 2)
    lo, hi = max(2, stops_per_trip * 2 // 3), max(3, stops_per_trip * 4 // 3)
    lengths = rng.integers(lo, hi + 1, routes)
    patterns = [rng.choice(n_pool, size=min(int(n), n_pool), replace=False) for n in lengths]
    hop = [rng.integers(60, 241, len(p)) for p in patterns]   # run time to the stop [s]
    dwell = [rng.integers(0, 41, len(p)) for p in patterns]   # dwell at the stop [s]
    counts: dict[str, int] = {}

    _write(out / "agency.txt", {"agency_id": ["A"], "agency_name": ["Synthetic Transit"],
                                "agency_url": ["https://example.org"],
                                "agency_timezone": ["Europe/Berlin"], "agency_lang": ["de"]})
    sid = np.char.add("S", np.char.zfill(np.arange(n_pool).astype(str), 5))
    _write(out / "stops.txt", {
        "stop_id": sid, "stop_name": np.char.add("Stop ", np.arange(n_pool).astype(str)),
        "stop_lat": np.round(52.3 + rng.random(n_pool) * 0.4, 6),
        "stop_lon": np.round(13.1 + rng.random(n_pool) * 0.6, 6),
        "location_type": np.zeros(n_pool, dtype=int)})
    rid = np.char.add("R", np.char.zfill(np.arange(routes).astype(str), 3))
    _write(out / "routes.txt", {"route_id": rid, "agency_id": np.full(routes, "A"),
                                "route_short_name": np.char.add("L", np.arange(routes).astype(str)),
                                "route_long_name": np.char.add("Line ", rid),
                                "route_type": np.full(routes, 3)})
    counts.update({"agency.txt": 1, "stops.txt": n_pool, "routes.txt": routes})

    route_of = np.sort(np.arange(trips) % routes)
    k = np.arange(trips) - np.searchsorted(route_of, route_of)  # index within the route
    trip_id = np.char.add(np.char.add(rid[route_of], "-"), np.char.zfill(k.astype(str), 5))
    direction = k % 2
    service = rng.choice(np.array(["WD", "SA", "SU"]), size=trips, p=[0.7, 0.15, 0.15])
    start = rng.integers(4 * 3600 + 1800, 25 * 3600, trips)
    order = rng.permutation(trips)  # trips in random order in the files
    _write(out / "trips.txt", {"route_id": rid[route_of][order], "service_id": service[order],
                               "trip_id": trip_id[order], "direction_id": direction[order],
                               "trip_headsign": np.char.add("To ", rid[route_of][order])})
    counts["trips.txt"] = trips

    n_stops = lengths[route_of[order]]
    total = int(n_stops.sum())
    row_trip = np.repeat(order, n_stops)
    seq = np.arange(total) - np.repeat(np.cumsum(n_stops) - n_stops, n_stops)  # 0-based
    stop = np.empty(total, dtype=np.int64)
    arr = np.empty(total, dtype=np.int64)
    dep = np.empty(total, dtype=np.int64)
    ends = np.cumsum(n_stops)
    for r in range(routes):
        mine = route_of[row_trip] == r
        if not mine.any():
            continue
        s = seq[mine]
        back = direction[row_trip[mine]] == 1
        for flag in (False, True):
            sel = back == flag
            pat, h, d = patterns[r], hop[r], dwell[r].copy()
            if flag:
                pat, h, d = pat[::-1], h[::-1], d[::-1]
            d[[0, -1]] = 0
            off = np.concatenate([[0], np.cumsum(h[1:] + d[:-1])])  # arrival offsets [s]
            i, at = s[sel], np.flatnonzero(mine)[sel]
            stop[at] = pat[i]
            arr[at] = start[row_trip[at]] + off[i]
            dep[at] = arr[at] + d[i]
    first = np.zeros(total, dtype=bool)
    first[ends - n_stops] = True
    last = np.zeros(total, dtype=bool)
    last[ends - 1] = True
    untimed = (rng.random(total) < untimed_share) & ~first & ~last
    table = _hms_table(int(max(dep.max(), arr.max())))
    blank = len(table) - 1
    _write(out / "stop_times.txt", {
        "trip_id": trip_id[row_trip],
        "arrival_time": table[np.where(untimed, blank, arr)],
        "departure_time": table[np.where(untimed, blank, dep)],
        "stop_id": sid[stop], "stop_sequence": seq + 1,
        "timepoint": np.where(untimed, 0, 1)})
    counts["stop_times.txt"] = total

    y0, y1 = (date.fromisoformat(d) for d in YEAR)
    _write(out / "calendar.txt", {
        "service_id": ["WD", "SA", "SU"], "monday": [1, 0, 0], "tuesday": [1, 0, 0],
        "wednesday": [1, 0, 0], "thursday": [1, 0, 0], "friday": [1, 0, 0],
        "saturday": [0, 1, 0], "sunday": [0, 0, 1],
        "start_date": [y0.strftime("%Y%m%d")] * 3, "end_date": [y1.strftime("%Y%m%d")] * 3})
    cd_sid, cd_date, cd_type = [], [], []
    for day in _HOLIDAYS:
        wd = date(int(day[:4]), int(day[4:6]), int(day[6:])).weekday()
        if wd < 5:
            cd_sid += ["WD", "SU"]
            cd_date += [day, day]
            cd_type += [2, 1]
    _write(out / "calendar_dates.txt", {"service_id": cd_sid, "date": cd_date,
                                        "exception_type": cd_type})
    counts.update({"calendar.txt": 3, "calendar_dates.txt": len(cd_sid)})
    if frequencies > 0:
        templ = trip_id[route_of == 0][:frequencies]
        n = len(templ)
        _write(out / "frequencies.txt", {
            "trip_id": templ, "start_time": table[np.full(n, 6 * 3600) + 600 * np.arange(n)],
            "end_time": table[np.full(n, 9 * 3600) + 600 * np.arange(n)],
            "headway_secs": np.full(n, 900), "exact_times": np.arange(n) % 2})
        counts["frequencies.txt"] = n
    return counts


def reference_trips_per_date(out: str | Path, start: date, end: date) -> dict:
    """(date, route_id, direction_id) -> trips of a generated feed, by the GTFS calendar rules,
    counted with plain Python from the files (a check of ``trips_per_date``)."""
    import csv

    def rows(name):
        p = Path(out) / name
        if not p.exists():
            return []
        with open(p, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))

    wk = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")
    cal = {r["service_id"]: r for r in rows("calendar.txt")}
    exc = {(r["service_id"], r["date"]): r["exception_type"] for r in rows("calendar_dates.txt")}
    timed = {r["trip_id"] for r in rows("stop_times.txt")}
    freq: dict[str, int] = {}
    for r in rows("frequencies.txt"):
        a = [int(x) for x in r["start_time"].split(":")]
        b = [int(x) for x in r["end_time"].split(":")]
        s0, s1 = a[0] * 3600 + a[1] * 60 + a[2], b[0] * 3600 + b[1] * 60 + b[2]
        freq[r["trip_id"]] = freq.get(r["trip_id"], 0) + -(-(s1 - s0) // int(r["headway_secs"]))
    trips = rows("trips.txt")
    out_counts: dict = {}
    day = start
    while day <= end:
        ds = day.strftime("%Y%m%d")
        running = set()
        for s in {t["service_id"] for t in trips}:
            c = cal.get(s)
            on = bool(c) and c["start_date"] <= ds <= c["end_date"] and c[wk[day.weekday()]] == "1"
            if (s, ds) in exc:
                on = exc[(s, ds)] == "1"
            if on:
                running.add(s)
        for t in trips:
            key = (ds, t["route_id"], int(t["direction_id"]) if t["direction_id"] else None)
            out_counts.setdefault(key, 0)
            if t["service_id"] in running and t["trip_id"] in timed:
                out_counts[key] += freq.get(t["trip_id"], 1)
        day += timedelta(days=1)
    return out_counts


# ---------------------------------------------------------------------------------------------
# Measurements, each in a fresh subprocess


def _peak_rss_mb() -> float:
    """Peak resident memory of this process [MB]: VmHWM on Linux (``ru_maxrss`` would include
    the parent's memory at the fork, as it survives exec), else ``ru_maxrss``."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024 / (1024 if sys.platform == "darwin" else 1)


def _measure(kind: str, feed: str) -> dict:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    if kind == "read_feed":
        import warnings

        from pipeline import timetable as tt
    else:
        import pandas as pd
    rss0 = _peak_rss_mb()
    files = [Path(feed) / f for f in FILES if (Path(feed) / f).exists()]
    res: dict = {}
    t0 = time.perf_counter()
    if kind in ("pyarrow_text", "pyarrow_infer"):
        rows = 0
        for f in files:
            if kind == "pyarrow_text":
                with open(f, encoding="utf-8") as fh:
                    header = fh.readline().rstrip("\r\n").split(",")
                conv = pacsv.ConvertOptions(column_types={c: pa.string() for c in header},
                                            strings_can_be_null=False)
            else:
                conv = pacsv.ConvertOptions()
            rows += pacsv.read_csv(f, convert_options=conv).num_rows
        res["rows"] = rows
    elif kind == "pandas":
        res["rows"] = len(pd.read_csv(Path(feed) / "stop_times.txt", dtype=str))
    elif kind == "read_feed":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f = tt.read_feed(feed)
        res["read_feed_s"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        tpd = tt.trips_per_date(f, *YEAR)
        res["trips_per_date_s"] = time.perf_counter() - t1
        res["rows"] = len(f.stop_times)
        res["trips_in_year"] = int(tpd["trips"].sum())
        res["warnings"] = len(f.warnings)
    else:
        raise SystemExit(f"unknown measurement {kind!r}")
    res["wall_s"] = time.perf_counter() - t0
    res["rss_imports_mb"] = rss0
    res["peak_rss_mb"] = _peak_rss_mb()
    return res


def _run(kind: str, feed: str) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(_HERE).parent)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                     if p]))
    p = subprocess.run([sys.executable, os.path.abspath(__file__), "--measure", kind,
                        "--out", feed], capture_output=True, text=True, env=env)
    if p.returncode:
        raise SystemExit(f"measurement {kind} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--routes", type=int, default=200)
    ap.add_argument("--trips", type=int, default=100_000)
    ap.add_argument("--stops-per-trip", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="folder of the feed (kept); default: a temporary folder")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each measurement (best kept)")
    ap.add_argument("--only", help="comma-separated measurements to run (default: all): "
                    "pyarrow_text, pyarrow_infer, pandas, read_feed")
    ap.add_argument("--keep", action="store_true", help="reuse the feed in --out if it exists")
    ap.add_argument("--measure", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.measure:
        print(json.dumps(_measure(args.measure, args.out)))
        return
    kinds = ("pyarrow_text", "pyarrow_infer", "pandas", "read_feed")
    if args.only:
        chosen = [k.strip() for k in args.only.split(",")]
        bad = [k for k in chosen if k not in kinds]
        if bad:
            ap.error(f"--only: unknown measurement {bad[0]!r}; choose from {', '.join(kinds)}")
        kinds = tuple(k for k in kinds if k in chosen or k == "pyarrow_text")
    with tempfile.TemporaryDirectory(prefix="gtfs-bench-") as tmp:
        feed = args.out or tmp
        t0 = time.perf_counter()
        if args.keep and args.out and (Path(feed) / "stop_times.txt").exists():
            counts = {f: sum(1 for _ in open(Path(feed) / f, "rb")) - 1 for f in FILES}
            made = "reused"
        else:
            counts = make_feed(feed, args.routes, args.trips, args.stops_per_trip, args.seed)
            made = f"written in {time.perf_counter() - t0:.1f} s to"
        size = sum((Path(feed) / f).stat().st_size for f in counts)
        print(f"feed: {counts['routes.txt']} routes, {counts['trips.txt']} trips, "
              f"{counts['stop_times.txt']} stop_times rows, {size / 1e6:.0f} MB "
              f"(stop_times.txt {(Path(feed) / 'stop_times.txt').stat().st_size / 1e6:.0f} MB); "
              f"{made} {feed}")
        best: dict[str, dict] = {}
        for _ in range(args.repeat):
            for kind in kinds:
                r = _run(kind, feed)
                if kind not in best or r["wall_s"] < best[kind]["wall_s"]:
                    best[kind] = r
        ref = min(best[k]["wall_s"] for k in ("pyarrow_text", "pyarrow_infer") if k in best)
        labels = {"pyarrow_text": "pyarrow.csv, all files, text columns",
                  "pyarrow_infer": "pyarrow.csv, all files, inferred types",
                  "pandas": "pandas.read_csv(dtype=str), stop_times",
                  "read_feed": "read_feed + trips_per_date (365 days)"}
        print(f"\n{'measurement':<44} {'wall [s]':>9} {'x pyarrow':>10} {'peak RSS [MB]':>14} "
              f"{'after imports [MB]':>19}")
        for kind in kinds:
            r = best[kind]
            print(f"{labels[kind]:<44} {r['wall_s']:>9.2f} {r['wall_s'] / ref:>10.1f} "
                  f"{r['peak_rss_mb']:>14.0f} {r['rss_imports_mb']:>19.0f}")
        if "read_feed" in best:
            r = best["read_feed"]
            print(f"{'  of which read_feed':<44} {r['read_feed_s']:>9.2f}")
            print(f"{'  of which trips_per_date':<44} {r['trips_per_date_s']:>9.2f}")
            ok = r["wall_s"] <= 20 * ref and r["peak_rss_mb"] < 1024
            print(f"\ntrips in the year: {r['trips_in_year']}; warnings: {r['warnings']}; "
                  f"target: <= 20x pyarrow ({20 * ref:.1f} s) and < 1024 MB peak RSS: "
                  + ("met" if ok else "NOT met"))


if __name__ == "__main__":
    main()
