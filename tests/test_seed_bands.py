"""Tests of the P50 / P95 bands over the sample trips (issue 14, reports.uncertainty).

The runs are the report fixtures (tests/report_fixtures.py) with their comfort and wheel_loads
rewritten to three sample trips whose values are known; the expected per-seed figures are
recomputed here with plain loops over the Parquet rows (the report's rules: mean over the trips
of a pattern, trips-per-year weights over the patterns, mean over the lead car's floor points;
the length-weighted route rms of a tyre), then numpy's percentiles over the seeds.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pypdf
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import report_fixtures as rf  # noqa: E402

from pipeline import datasets  # noqa: E402
from reports import route_data as rd  # noqa: E402
from reports import route_report as rr  # noqa: E402
from reports import uncertainty  # noqa: E402

TRIPS = 3
TRIP_FACTOR = (0.94, 1.0, 1.13)
"""Scale of trip k's comfort and tyre-load values against the fixture's trip 0."""


def _three_trips(frame: pd.DataFrame, column: str) -> pd.DataFrame:
    """The fixture's trip-0 rows as trips 0..2, ``column`` scaled per trip and pattern."""
    base = frame[frame["seed"] == 0]
    out = []
    for k in range(TRIPS):
        g = base.copy()
        g["seed"] = k
        wobble = g["pattern"].map({p: 1.0 + 0.02 * (i + 1) * (k - 1)
                                   for i, p in enumerate(rf.PATTERNS)})
        g[column] = g[column] * TRIP_FACTOR[k] * wobble
        out.append(g)
    return pd.concat(out, ignore_index=True)


def _write(out: Path, *, trips: int = TRIPS, mepdg_invalid=()) -> dict[str, pd.DataFrame]:
    frames = rf.write_fixture_run(out, mepdg_invalid=mepdg_invalid)
    cf = _three_trips(frames["comfort"], "a_w_m_s2")
    cf["evdv"] = 1.4 * cf["a_w_m_s2"] * 28800.0 ** 0.25
    wl = _three_trips(frames["wheel_loads"], "rms_dynamic_load_kn")
    rk = frames["rankings"]
    new = {"comfort": cf[cf["seed"] < trips], "wheel_loads": wl[wl["seed"] < trips],
           "rankings": rk[rk["seed"] < trips]}
    datasets.write_run(out, rf.ROUTE, rf.RUN_ID, new)
    return {**frames, **new}


def _pattern_mean(rows: pd.DataFrame, value: str) -> float:
    num = den = 0.0
    for pat, g in rows.groupby("pattern"):
        w = rf.PATTERN_TRIPS_PER_YEAR[pat]
        num += w * g[value].mean()
        den += w
    return num / den


def _expected_per_seed(frames: dict[str, pd.DataFrame]) -> dict[str, dict[str, list[float]]]:
    """figure -> strategy -> per-seed values, by loops over the frames written."""
    cf, wl, rk = frames["comfort"], frames["wheel_loads"], frames["rankings"]
    lengths = {s: b - a for s, a, b, _, _ in rf.SEGMENTS}
    out: dict[str, dict[str, list[float]]] = {}
    for s in sorted(set(cf["strategy"])):
        for k in sorted(set(cf["seed"])):
            lead = cf[(cf["strategy"] == s) & (cf["seed"] == k)
                      & cf["point"].str.startswith("car1.")]
            a_w = float(np.mean([_pattern_mean(g, "a_w_m_s2") for _, g in lead.groupby("point")]))
            evdv = float(np.mean([_pattern_mean(g, "evdv") for _, g in lead.groupby("point")]))
            for fig, v in (("a_w_m_s2", a_w), ("seat_a_w_m_s2", a_w / 1.4),
                           ("l_aw_db", 20 * math.log10(a_w / 1.4 / 1e-6)), ("evdv", evdv)):
                out.setdefault(fig, {}).setdefault(s, []).append(v)
            for wheel in rd.TABLE7_WHEELS:
                ms = den = 0.0
                mine = wl[(wl["strategy"] == s) & (wl["seed"] == k) & (wl["wheel"] == wheel)]
                for seg, g in mine.groupby("segment_id"):
                    ms += lengths[seg] * _pattern_mean(g, "rms_dynamic_load_kn") ** 2
                    den += lengths[seg]
                out.setdefault(rd.tyre_figure(wheel), {}).setdefault(s, []).append(
                    1000.0 * math.sqrt(ms / den))
    at = rk[(rk["damage_model"] == "mepdg") & (rk["wander_sd_m"] == 0.0)
            & (rk["horizon_years"] == max(rf.YEARS)) & (rk["distress"] == "total_rut")
            & (rk["seed"] >= 0) & rk["valid"]]
    for s, g in at.groupby("strategy"):
        out.setdefault("route_value", {})[s] = list(g.sort_values("seed")["route_value"])
    return out


def _flat_pages(path: Path) -> list[str]:
    return [" ".join((p.extract_text() or "").split()) for p in pypdf.PdfReader(path).pages]


def _page_with(pages: list[str], heading: str) -> str:
    for i, t in enumerate(pages):
        if heading in t:
            return t + " " + (pages[i + 1] if i + 1 < len(pages) else "")
    raise AssertionError(f"{heading!r} not found in the report")


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    """A run of three sample trips, all headline results inside calibration, and its report."""
    out = tmp_path_factory.mktemp("three")
    frames = _write(out)
    path = rr.build_report(out, rf.ROUTE)
    return {"out": out, "frames": frames, "summary": rr.summarise(out, rf.ROUTE),
            "pages": _flat_pages(path)}


# --- the nightly default -------------------------------------------------------------------

def test_nightly_default_is_three_seeds(tmp_path):
    import re
    import shutil

    from conftest import DEMO

    from pipeline import config

    assert config.SCHEMA.item("sumo").item("sample_trips").default == 3
    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    text, n = re.subn(r"(?m)^sample_trips = .*\n", "", toml.read_text())
    assert n == 1
    toml.write_text(text)
    cfg = config.load_route(route)
    assert cfg.sumo.sample_trips == 3  # a route that does not say gets 3 sample trips


# --- the percentile rule -------------------------------------------------------------------

def test_band_is_numpys_linear_percentile():
    x = [2.0, 7.0, 3.0]
    b = uncertainty.band(x)
    assert b == {"p50": float(np.percentile(x, 50)), "p95": float(np.percentile(x, 95)),
                 "n_seeds": 3}
    # linear interpolation: with 3 values P95 lies 90 % of the way from the middle to the max
    assert b["p50"] == 3.0 and b["p95"] == pytest.approx(3.0 + 0.9 * (7.0 - 3.0), abs=1e-12)
    rng = np.random.default_rng(3)
    for n in (2, 5, 10):
        v = rng.normal(10.0, 2.0, n)
        b = uncertainty.band(v)
        assert b["n_seeds"] == n
        assert b["p50"] == pytest.approx(np.percentile(v, 50, method="linear"), rel=1e-15)
        assert b["p95"] == pytest.approx(np.percentile(v, 95, method="linear"), rel=1e-15)
    # one value: both percentiles are it; a seed without a result is left out; none: None
    assert uncertainty.band([4.5]) == {"p50": 4.5, "p95": 4.5, "n_seeds": 1}
    assert uncertainty.band([1.0, float("nan"), 3.0])["n_seeds"] == 2
    assert uncertainty.band([]) is None and uncertainty.band([float("nan")]) is None


def test_per_seed_needs_a_seed_column():
    df = pd.DataFrame({"strategy": ["passive"], "x": [1.0]})
    with pytest.raises(ValueError, match="need a 'seed' column"):
        uncertainty.per_seed(df, lambda g: g, ["x"])
    df["seed"] = 0
    with pytest.raises(ValueError, match=r"returned no columns \['y'\]"):
        uncertainty.per_seed(df, lambda g: g, ["y"])
    assert uncertainty.per_seed(df.assign(seed=[1]), lambda g: g, ["x"]) == {
        "x": {"passive": [1.0]}}


# --- the run's bands -----------------------------------------------------------------------

def test_bands_equal_numpy_percentiles_of_the_per_seed_values(three):
    s = three["summary"]
    exp = _expected_per_seed(three["frames"])
    figures = list(rd.SEED_FIGURES) + [rd.tyre_figure(w) for w in rd.TABLE7_WHEELS]
    assert list(s.seed_bands) == figures
    for fig in figures:
        assert list(s.seed_bands[fig]) == list(s.strategies), fig
        for st in s.strategies:
            v = exp[fig][st]
            got = s.seed_bands[fig][st]
            assert got["n_seeds"] == len(v) == TRIPS, (fig, st)
            assert got["p50"] == pytest.approx(np.percentile(v, 50), rel=1e-12), (fig, st)
            assert got["p95"] == pytest.approx(np.percentile(v, 95), rel=1e-12), (fig, st)
            assert got["p50"] < got["p95"], (fig, st)  # the trips differ
    # the per-seed rule is the headline's: a_w is linear in the rows, so the headline a_w is
    # the mean of the per-seed values
    for st in s.strategies:
        assert s.a_w_m_s2[st] == pytest.approx(np.mean(exp["a_w_m_s2"][st]), rel=1e-12)


def test_report_has_the_band_tables(three):
    s, pages = three["summary"], three["pages"]
    h3b = _page_with(pages, "Table H3b:")
    assert f"Table H3b: P50 and P95 over the {TRIPS} sample trips" in h3b
    assert "with 3 trips P95 lies 90 % of the way from the second-largest to the largest" in h3b
    assert "The paper's model (Table 9) has no per-trip values" in h3b
    b = s.seed_bands
    for st in s.strategies:
        cells = [rr.f_value(b["route_value"][st]["p50"], "mm"),
                 rr.f_value(b["route_value"][st]["p95"], "mm")]
        for fig, fmt in (("a_w_m_s2", rr.f_aw), ("seat_a_w_m_s2", rr.f_aw),
                         ("l_aw_db", rr.f_db), ("evdv", rr.f_evdv)):
            cells += [fmt(b[fig][st]["p50"]), fmt(b[fig][st]["p95"])]
        assert f"{rd.label(st)} " + " ".join(cells) in h3b, st
    h3c = _page_with(pages, "Table H3c:")
    assert f"Table H3c: P50 and P95 over the {TRIPS} sample trips: rms tyre dynamic load" in h3c
    for st in s.strategies:
        cells = [rr.f_n(b[rd.tyre_figure(w)][st][p]) for w in rd.TABLE7_WHEELS
                 for p in ("p50", "p95")]
        assert f"{rd.label(st)} " + " ".join(cells) in h3c, st
    summary = _page_with(pages, "1 Summary")
    assert f"P50 and P95 over the {TRIPS} sample trips of the route value" in summary
    # the rule is printed with the aggregation rules
    assert "numpy's default linear interpolation" in " ".join(pages)
    # the ranking's spread and 'indistinguishable' are unchanged by the bands
    assert "Indistinguishable from" in _page_with(pages, "Table H3:")


def test_one_seed_gives_the_single_value_and_no_band(tmp_path):
    _write(tmp_path, trips=1)
    s = rr.summarise(tmp_path, rf.ROUTE)
    for fig, per in s.seed_bands.items():
        for st, b in per.items():
            assert b["n_seeds"] == 1 and b["p50"] == b["p95"], (fig, st)
    for st in s.strategies:  # one trip: the headline figures are that trip's values
        assert s.seed_bands["a_w_m_s2"][st]["p50"] == pytest.approx(s.a_w_m_s2[st], rel=1e-12)
        assert s.seed_bands["l_aw_db"][st]["p50"] == pytest.approx(s.l_aw_db[st], rel=1e-12)
    pages = _flat_pages(rr.build_report(tmp_path, rf.ROUTE))
    h3b = _page_with(pages, "Table H3b:")
    assert "Table H3b: The single sample trip (P50 and P95 not estimable from one seed)" in h3b
    assert "From one sample trip the band is not estimable" in h3b
    table = h3b.split("lead car Strategy", 1)[1].split("Per-trip values", 1)[0]
    assert "P50" not in table and "P95" not in table  # one value per figure
    st = s.strategies[0]
    b = s.seed_bands
    row = " ".join([rr.f_value(b["route_value"][st]["p50"], "mm"), rr.f_aw(b["a_w_m_s2"][st]["p50"]),
                    rr.f_aw(b["seat_a_w_m_s2"][st]["p50"]), rr.f_db(b["l_aw_db"][st]["p50"]),
                    rr.f_evdv(b["evdv"][st]["p50"])])
    assert f"{rd.label(st)} {row}" in h3b
    assert "1 sample trip, so no band over trips is estimable" in _page_with(pages, "1 Summary")


def test_route_value_outside_calibration_has_no_band(tmp_path):
    frames = _write(tmp_path, mepdg_invalid=rf.MEPDG_INVALID)
    s = rr.summarise(tmp_path, rf.ROUTE)
    assert set(s.outside_calibration) == set(s.strategies)
    assert all(b is None for b in s.seed_bands["route_value"].values())
    assert all(b is not None for b in s.seed_bands["a_w_m_s2"].values())
    pages = _flat_pages(rr.build_report(tmp_path, rf.ROUTE))
    h3b = _page_with(pages, "Table H3b:")
    st = s.strategies[0]
    assert f"{rd.label(st)} outside calibration {rr.f_aw(s.seed_bands['a_w_m_s2'][st]['p50'])}" \
        in h3b
    # no per-seed route value of a result outside calibration reaches the table
    rk = frames["rankings"]
    per_seed = rk.loc[(rk["damage_model"] == "mepdg") & (rk["seed"] >= 0), "route_value"]
    table = h3b.split("Table H3b:", 1)[1].split("Per-trip values", 1)[0]
    assert len(per_seed) and not any(rr.f_value(v, "mm") in table for v in per_seed)


def test_a_seed_outside_calibration_is_left_out_of_the_band(tmp_path):
    frames = _write(tmp_path)
    rk = frames["rankings"].copy()
    st = "passive"
    at = ((rk["strategy"] == st) & (rk["damage_model"] == "mepdg") & (rk["seed"] == 1)
          & (rk["horizon_years"] == max(rf.YEARS)) & (rk["wander_sd_m"] == 0.0))
    assert at.sum() == 1
    rk.loc[at, "route_value"] = 999.0  # an absurd trip, outside calibration
    rk.loc[at, "valid"] = False
    datasets.write_run(tmp_path, rf.ROUTE, rf.RUN_ID, {"rankings": rk})
    s = rr.summarise(tmp_path, rf.ROUTE)
    keep = rk[(rk["strategy"] == st) & (rk["damage_model"] == "mepdg") & (rk["seed"] >= 0)
              & (rk["horizon_years"] == max(rf.YEARS)) & (rk["wander_sd_m"] == 0.0)
              & (rk["distress"] == "total_rut") & rk["valid"]]["route_value"]
    assert len(keep) == TRIPS - 1
    assert s.seed_bands["route_value"][st] == {"p50": float(np.percentile(keep, 50)),
                                               "p95": float(np.percentile(keep, 95)),
                                               "n_seeds": TRIPS - 1}

