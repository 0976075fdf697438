"""The GTFS reader at agency scale (issue 15): the vectorised reader keeps today's outcome.

* Every transitfeed peer feed gives the outcome recorded in ``tests/data/peer_gtfs_outcomes.json``
  before the reader was vectorised: ok, warnings (same texts) or the same FeedError (same
  message naming file, row, field), and for feeds that read, the same tables and the same
  trips per date over the feed's calendar span.
* A generated feed (``bench/gtfs.py``, a few thousand rows) reads to the same tables and trip
  counts as a plain reference computation with the ``csv`` module, and a planted bad row is
  reported by its row number.

Timing is not tested here: ``bench/gtfs.py`` measures it.

Regenerate the golden file (only when an outcome is meant to change)::

    .venv/bin/python -m tests.test_gtfs_scale --write
"""

from __future__ import annotations

import csv
import hashlib
import importlib.util
import json
import sys
import warnings
from datetime import date
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pytest

from pipeline import gtfs
from pipeline import timetable as tt

from .conftest import PEER_GTFS, REPO

GOLDEN = Path(__file__).resolve().parent / "data" / "peer_gtfs_outcomes.json"
PEER_FEEDS = sorted(p.name for p in PEER_GTFS.iterdir() if p.name not in ("LICENSE", "README.md")) \
    if PEER_GTFS.is_dir() else []
needs_peer = pytest.mark.skipif(not PEER_GTFS.is_dir(),
                                reason="transitfeed test feeds not available")
TABLES = ("agency", "stops", "routes", "trips", "stop_times", "calendar", "calendar_dates",
          "frequencies")


# ---------------------------------------------------------------------------------------------
# Outcome of a feed, as recorded in the golden file


def _value(v) -> str:
    return "NA" if v is None or v is pd.NA or (not isinstance(v, str) and pd.isna(v)) else repr(v)


def frame_digest(df: pd.DataFrame) -> dict:
    """Columns, dtypes, shape and a hash of the contents in row order (values as Python reprs)."""
    h = hashlib.sha256()
    for c in df.columns:
        h.update(f"\x1e{c}\x1d".encode())
        h.update("\x1f".join(_value(v) for v in df[c].astype(object)).encode())
    return {"columns": [str(c) for c in df.columns], "dtypes": [str(t) for t in df.dtypes],
            "shape": list(df.shape),
            "range_index": bool(df.index.equals(pd.RangeIndex(len(df)))),
            "sha256": h.hexdigest()}


def _span(feed: gtfs.Feed) -> tuple[date, date] | None:
    """First and last date named by calendar.txt and calendar_dates.txt."""
    days = list(feed.calendar["start_date"]) + list(feed.calendar["end_date"]) \
        + list(feed.calendar_dates["date"])
    if not days:
        return None
    return min(days).date(), max(days).date()


def _norm(text: str) -> str:
    return text.replace(str(PEER_GTFS), "<PEER_GTFS>")


def feed_outcome(path: Path) -> dict:
    """Outcome of :func:`pipeline.gtfs.read_feed` on one feed, and for a feed that reads the
    digest of its tables and of :func:`pipeline.timetable.trips_per_date` over its calendar
    span; the peer folder's path is replaced by ``<PEER_GTFS>``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            feed = gtfs.read_feed(path)
        except gtfs.FeedError as exc:
            return {"kind": "FeedError", "message": _norm(str(exc)),
                    "problems": [_norm(p) for p in exc.problems],
                    "warnings": [_norm(w) for w in exc.warnings]}
    emitted = [_norm(str(w.message)) for w in caught if issubclass(w.category, gtfs.FeedWarning)]
    out = {"kind": "warning" if feed.warnings else "ok",
           "warnings": [_norm(w) for w in feed.warnings], "emitted": emitted,
           "tables": {t: frame_digest(getattr(feed, t)) for t in TABLES}}
    span = _span(feed)
    if span is not None:
        tpd = tt.trips_per_date(feed, span[0], span[1])
        out["trips_per_date"] = {"span": [str(span[0]), str(span[1])],
                                 "total": int(tpd["trips"].sum()), **frame_digest(tpd)}
    return out


def peer_outcomes() -> dict[str, dict]:
    return {name: feed_outcome(PEER_GTFS / name) for name in PEER_FEEDS}


@needs_peer
def test_golden_covers_every_peer_feed():
    assert sorted(json.loads(GOLDEN.read_text(encoding="utf-8"))) == PEER_FEEDS


@needs_peer
@pytest.mark.parametrize("name", PEER_FEEDS)
def test_peer_feed_outcome_unchanged(name):
    want = json.loads(GOLDEN.read_text(encoding="utf-8"))[name]
    got = feed_outcome(PEER_GTFS / name)
    assert got["kind"] == want["kind"]
    if want["kind"] == "FeedError":
        assert got["message"] == want["message"]
    assert got == want


# ---------------------------------------------------------------------------------------------
# The two CSV paths: pyarrow and the csv module give the same table, warnings and errors


def _load_bench():
    spec = importlib.util.spec_from_file_location("bench_gtfs", REPO / "bench" / "gtfs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


bench = _load_bench()


def _parsed(name: str, data: bytes, force_csv: bool, monkeypatch) -> tuple:
    """(path taken, table as plain values, errors, warnings) of gtfs._parse_csv."""
    taken = []
    real = gtfs._arrow_records

    def spy(*args):
        got = None if force_csv else real(*args)
        taken.append("csv" if got is None else "arrow")
        return got

    with monkeypatch.context() as m:
        m.setattr(gtfs, "_arrow_records", spy)
        report = gtfs._Report(name)
        tab = gtfs._parse_csv(name, data, report)
    table = None if tab is None else (
        tab.header, tab.empty_file, tab.rows.tolist(),
        {c: tab.col(c).tolist() for c in tab.columns})
    return taken[0], table, report.errors, report.warnings


H = "stop_id,stop_name,stop_lat,stop_lon"
CSV_CASES = {
    "plain": f"{H}\nS1,One,1,2\nS2,Two,3,4\n",
    "no final line end": f"{H}\nS1,One,1,2\nS2,Two,3,4",
    "crlf": f"{H}\r\nS1,One,1,2\r\nS2,Two,3,4\r\n",
    "cr": f"{H}\rS1,One,1,2\rS2,Two,3,4\r",
    "mixed line ends": f"{H}\r\nS1,One,1,2\nS2,Two,3,4\rS3,x,5,6\r\n",
    "trailing blank lines": f"{H}\nS1,One,1,2\n\n\r\n\n",
    "interior blank lines": f"{H}\nS1,One,1,2\n\nS2,Two,3,4\r\n\r\nS3,x,5,6\n",
    "blank-looking rows": f"{H}\nS1,One,1,2\n   \n,,,\n , ,\t,\nS2,Two,3,4\n,,,,,\n",
    "short rows": f"{H}\nS1,One\nS2,Two,3,4\nS3\n",
    "long rows": f"{H}\nS1,One,1,2,,\nS2,Two,3,4, \nS3,x,5,6,7\nS4,y,7,8,,z\n",
    "quotes": f'{H}\n"S1","One, two",1,2\nS2,"say ""hi""",3,4\nS3,a"b,5,6\n"S4"x,"",7,8\n',
    "ragged quoted rows": f'{H}\n"S1","a,b"\n"S2","x ""y""",1,2,""\n"S3",  ,1,2, "z"\n',
    "quoted header": '"stop_id","stop_name","stop_lat","stop_lon"\n"S1","One","1","2"\n',
    "whitespace": f"{H}\n S1 ,One\t,1,2\nS2,\u00a0Two\u3000,3,4\nS3,x\x1c,5, 6\n",
    "header checks": "stop_id, stop_name ,stop_lat,stop_lon,stop_id,,Stop_Code,zone\nS1,a,1,2,S9,,c,z\n",
    "header only": f"{H}\n",
    "header only, no line end": H,
    "one column": "stop_id\nS1\n  \n\nS2\n",
    "quoted line break (csv path)": f'{H}\nS1,"One\nline",1,2\nS2,Two,3,4\n',
    "quote open at the end (csv path)": f'{H}\nS1,One,1,"2\n\n',
    "ragged row, quote open at the end (csv path)": f'{H}\nS1,One,1,2\nS2,"Two\n',
    "blank first line (csv path)": f"\n{H}\nS1,One,1,2\n",
    "empty": "",
    "field over csv's limit (csv path)": f"{H}\nS1,{'x' * 140_000},1,2\n",
}


@pytest.mark.parametrize("case", list(CSV_CASES))
def test_csv_paths_agree(case, monkeypatch):
    data = CSV_CASES[case].encode("utf-8")
    fast = _parsed("stops.txt", data, False, monkeypatch)
    slow = _parsed("stops.txt", data, True, monkeypatch)
    assert fast[1:] == slow[1:]
    expect_csv = "(csv path)" in case or case == "empty"
    assert fast[0] == ("csv" if expect_csv else "arrow")


def test_arrow_strips_what_str_strip_strips():
    """pyarrow's utf8_trim_whitespace removes exactly the characters str.strip removes, which
    are gtfs._PY_WHITESPACE."""
    chars = [chr(i) for i in range(0x110000) if not 0xD800 <= i <= 0xDFFF]
    assert "".join(c for c in chars if c.isspace()) == gtfs._PY_WHITESPACE
    probe = pa.array(["x" + c for c in chars] + [c + "x" for c in chars])
    trimmed = pc.utf8_length(pc.utf8_trim_whitespace(probe)).to_numpy()
    want = np.array([1 if c.isspace() else 2 for c in chars] * 2)
    assert (trimmed == want).all()
    assert gtfs._arrow_strips_like_python()


# ---------------------------------------------------------------------------------------------
# A generated agency feed (bench/gtfs.py) against a plain reference


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _secs(t: str) -> float:
    if not t:
        return np.nan
    h, m, s = (int(x) for x in t.split(":"))
    return float(h * 3600 + m * 60 + s)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    root = tmp_path_factory.mktemp("generated-feed")
    counts = bench.make_feed(root, routes=6, trips=240, stops_per_trip=12, seed=3,
                             frequencies=2)
    return root, counts


@pytest.fixture(params=["one block", "4 kB blocks"])
def blocks(request, monkeypatch):
    """pyarrow's default block size (1 MiB), or 4 kB so that every column has many chunks."""
    if request.param != "one block":
        real = pacsv.ReadOptions
        monkeypatch.setattr(pacsv, "ReadOptions", lambda **kw: real(block_size=4096, **kw))
    return request.param


def test_generated_feed_matches_reference(generated, blocks, monkeypatch):
    root, counts = generated
    used = []
    real = gtfs._parse_text
    monkeypatch.setattr(gtfs, "_parse_text", lambda *a: used.append(a[0]) or real(*a))
    with warnings.catch_warnings():
        warnings.simplefilter("error", gtfs.FeedWarning)
        feed = gtfs.read_feed(root)
    assert used == []  # every file went through pyarrow
    assert counts["stop_times.txt"] > 2000 and len(feed.stop_times) == counts["stop_times.txt"]
    ref = sorted(_rows(root / "stop_times.txt"), key=lambda r: (r["trip_id"],
                                                                int(r["stop_sequence"])))
    st = feed.stop_times
    assert list(st.columns) == ["trip_id", "stop_id", "stop_sequence", "arrival_s",
                                "departure_s"]
    assert st["trip_id"].tolist() == [r["trip_id"] for r in ref]
    assert st["stop_id"].tolist() == [r["stop_id"] for r in ref]
    assert st["stop_sequence"].tolist() == [int(r["stop_sequence"]) for r in ref]
    np.testing.assert_array_equal(st["arrival_s"], [_secs(r["arrival_time"]) for r in ref])
    np.testing.assert_array_equal(st["departure_s"], [_secs(r["departure_time"]) for r in ref])
    trips = _rows(root / "trips.txt")
    assert feed.trips["trip_id"].tolist() == [r["trip_id"] for r in trips]
    assert feed.trips["direction_id"].tolist() == [int(r["direction_id"]) for r in trips]
    assert feed.stops["stop_lat"].tolist() == [float(r["stop_lat"]) for r in
                                               _rows(root / "stops.txt")]
    assert len(feed.frequencies) == 2

    got = tt.trips_per_date(feed, *bench.YEAR)
    want = bench.reference_trips_per_date(root, date.fromisoformat(bench.YEAR[0]),
                                          date.fromisoformat(bench.YEAR[1]))
    got_d = {(d.strftime("%Y%m%d"), r, None if pd.isna(k) else int(k)): int(n)
             for d, r, k, n in got.itertuples(index=False)}
    assert got_d == want
    assert sum(want.values()) > 10_000


def _plant(root: Path, tmp: Path, edit) -> Path:
    """A copy of the generated feed with stop_times.txt's lines changed by ``edit``."""
    out = tmp / "planted"
    out.mkdir()
    for f in root.iterdir():
        (out / f.name).write_bytes(f.read_bytes())
    lines = (out / "stop_times.txt").read_text(encoding="utf-8").split("\n")
    (out / "stop_times.txt").write_text(edit(lines), encoding="utf-8")
    return out


def _error(path: Path) -> str:
    with pytest.raises(gtfs.FeedError) as exc:
        gtfs.read_feed(path)
    return exc.value.problems[0]


def _cells(line: str) -> list[str]:
    return line.split(",")


@pytest.mark.parametrize("how", ["lf", "crlf", "blank lines before", "ragged row before",
                                 "quoted fields"])
def test_planted_bad_time_is_reported_by_row(generated, blocks, tmp_path, how):
    root, counts = generated
    k = 1 + counts["stop_times.txt"] * 2 // 3  # line index (0 = header) of the planted row

    def edit(lines):
        c = _cells(lines[k])
        c[1] = "25:61:00"
        lines[k] = ",".join(c)
        if how == "crlf":
            return "\r\n".join(lines)
        if how == "blank lines before":
            lines[10:10] = ["", "   ", ",,,,,"]
        if how == "ragged row before":
            lines[20] = ",".join(_cells(lines[20])[:-1])  # a missing last cell: a warning
        if how == "quoted fields":
            lines = [",".join(f'"{v}"' for v in _cells(x)) if x else x for x in lines]
        return "\n".join(lines)

    row = k + 1 + (3 if how == "blank lines before" else 0)
    assert _error(_plant(root, tmp_path, edit)) == (
        f"stop_times.txt row {row}: field 'arrival_time' is '25:61:00'; expected HH:MM:SS")


@pytest.mark.parametrize("kind", ["stop_id", "duplicate", "backwards", "extra cell"])
def test_planted_bad_rows_name_row_and_field(generated, blocks, tmp_path, kind):
    root, counts = generated
    lines0 = (root / "stop_times.txt").read_text(encoding="utf-8").split("\n")
    k = counts["stop_times.txt"] - 5  # a row of the same trip as the row before it
    while _cells(lines0[k - 1])[0] != _cells(lines0[k])[0]:
        k -= 1
    trip, _, _, _, seq, _ = _cells(lines0[k])

    def edit(lines):
        c = _cells(lines[k])
        if kind == "stop_id":
            c[3] = "NOWHERE"
        elif kind == "duplicate":
            c[4] = _cells(lines[k - 1])[4]
        elif kind == "backwards":
            c[1] = c[2] = "00:00:01"
        else:
            c.append("surplus")
        lines[k] = ",".join(c)
        return "\n".join(lines)

    msg = _error(_plant(root, tmp_path, edit))
    row = k + 1
    if kind == "stop_id":
        assert msg == (f"stop_times.txt row {row}: field 'stop_id' is 'NOWHERE'; expected an id "
                       "defined in stops.txt (stop_id)")
    elif kind == "duplicate":
        prev_seq = _cells(lines0[k - 1])[4]
        assert msg == (f"stop_times.txt row {row}: trip_id '{trip}', stop_sequence '{prev_seq}' "
                       f"already appears at row {row - 1}; (trip_id, stop_sequence) must be "
                       "unique")
    elif kind == "backwards":
        assert msg.startswith(f"stop_times.txt row {row}: trip '{trip}' arrives at "
                              f"stop_sequence {seq} at '00:00:01', before it left the previous "
                              "timed stop")
    else:
        assert msg == (f"stop_times.txt row {row}: 7 cells but the header has 6 columns "
                       "(extra cell 'surplus')")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python -m tests.test_gtfs_scale --write")
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(peer_outcomes(), indent=1, sort_keys=True) + "\n",
                      encoding="utf-8")
    print(f"wrote {GOLDEN.relative_to(REPO)} ({len(PEER_FEEDS)} feeds)")


@needs_peer
def test_stop_sequence_beyond_64_bits_is_a_feed_error(tmp_path):
    """It used to escape as a bare ValueError from the integer conversion."""
    import shutil

    feed = tmp_path / "feed"
    shutil.copytree(PEER_GTFS / "good_feed", feed)
    path = feed / "stop_times.txt"
    lines = path.read_text().splitlines()
    i = lines[0].split(",").index("stop_sequence")
    row = lines[3].split(",")
    row[i] = "99999999999999999999"
    lines[3] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(gtfs.FeedError, match=r"stop_times.txt row 4: field 'stop_sequence' is "
                       r"'99999999999999999999'; expected a non-negative integer up to "
                       r"9223372036854775807"):
        gtfs.read_feed(feed)
