"""Tests of the route report (reports/): content against the Parquet values, rendering,
byte-identical rebuilds, failed runs, errors and the pure helpers.

The report is built from a synthetic run (tests/report_fixtures.py) written with
pipeline.datasets.write_run; the expected numbers are recomputed here from the Parquet files
with plain pandas / numpy loops, independently of reports.route_data.
"""

from __future__ import annotations

import io
import json
import math
import re
import shutil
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

LEAD_T7 = ("car1.axle1.right", "car1.axle1.left", "car1.axle2.right", "car1.axle2.left")


# --- fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A succeeded run, its report, and the report's text per page."""
    out = tmp_path_factory.mktemp("out")
    rf.write_fixture_run(out)
    path = rr.build_report(out, rf.ROUTE)
    data = path.read_bytes()
    reader = pypdf.PdfReader(io.BytesIO(data))
    pages = [_flat(p.extract_text()) for p in reader.pages]
    return {"out": out, "path": path, "bytes": data, "reader": reader, "pages": pages,
            "text": "\n".join(pages), "summary": rr.summarise(out, rf.ROUTE)}


@pytest.fixture(scope="module")
def ranked(tmp_path_factory):
    """A succeeded run whose headline results are all inside calibration: a ranking exists."""
    out = tmp_path_factory.mktemp("ranked")
    rf.write_fixture_run(out, mepdg_invalid=())
    path = rr.build_report(out, rf.ROUTE)
    pages = [_flat(p.extract_text()) for p in pypdf.PdfReader(path).pages]
    return {"out": out, "path": path, "pages": pages, "text": "\n".join(pages),
            "summary": rr.summarise(out, rf.ROUTE)}


def _flat(text: str | None) -> str:
    """Extracted text with every run of white space (line breaks too) as one space."""
    return " ".join((text or "").split())


def _parquet(out: Path, name: str, run_id: str = rf.RUN_ID) -> pd.DataFrame:
    files = sorted((out / "datasets" / name / f"route={rf.ROUTE}" / f"run_id={run_id}")
                   .glob("*.parquet"))
    assert files, f"no Parquet files for {name}"
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)


def _page_with(pages: list[str], heading: str) -> str:
    """Text of the page holding ``heading`` and the page after (a table may run on)."""
    for i, t in enumerate(pages):
        if heading in t:
            return t + "\n" + (pages[i + 1] if i + 1 < len(pages) else "")
    raise AssertionError(f"{heading!r} not found in the report")


def _weighted_pattern_mean(df: pd.DataFrame, value: str) -> float:
    """Mean over seeds within each pattern, then trips-per-year weighted over patterns."""
    num = den = 0.0
    for pat, g in df.groupby("pattern"):
        w = rf.PATTERN_TRIPS_PER_YEAR[pat]
        num += w * g[value].mean()
        den += w
    return num / den


def _paper_rows(out: Path) -> pd.DataFrame:
    dmg = _parquet(out, "damage")
    return dmg[(dmg["damage_model"] == "paper") & (dmg["wander_sd_m"] == 0.0)].reset_index(
        drop=True)


def _headline_ranking(out: Path) -> dict:
    """Strategy -> (route value or None if invalid, spread max-min) at the longest horizon."""
    rk = _parquet(out, "rankings")
    rk = rk[(rk["damage_model"] == "mepdg") & (rk["wander_sd_m"] == 0.0)
            & (rk["horizon_years"] == max(rf.YEARS))]
    out_ = {}
    for s, g in rk.groupby("strategy"):
        a = g[g["seed"] == -1].iloc[0]
        seeds = g[g["seed"] >= 0]["route_value"]
        out_[s] = (float(a["route_value"]) if a["valid"] else None,
                   float(seeds.max() - seeds.min()))
    return out_


def _expected(out: Path) -> dict:
    dmg = _paper_rows(out)
    cf = _parquet(out, "comfort")
    wl = _parquet(out, "wheel_loads")
    strategies = [s for s in rd.STRATEGIES if s in set(dmg["strategy"])]
    worst = {}
    for (s, h), g in dmg.groupby(["strategy", "horizon_years"]):
        r = g.loc[g["delta_p_mm"].idxmax()]
        worst[(s, int(h))] = (float(r["delta_p_mm"]), r["segment_id"], int(r["passes"]))
    a_w, evdv = {}, {}
    for s in strategies:
        lead = cf[(cf["strategy"] == s) & cf["point"].str.startswith("car1.")]
        pts = [_weighted_pattern_mean(g, "a_w_m_s2") for _, g in lead.groupby("point")]
        a_w[s] = float(np.mean(pts))
        evdv[s] = float(np.mean([_weighted_pattern_mean(g, "evdv")
                                 for _, g in lead.groupby("point")]))
    lengths = dmg.groupby("segment_id").first()
    lengths = (lengths["chainage_end_m"] - lengths["chainage_start_m"]).to_dict()
    t7 = {}
    for s in strategies:
        for wheel in LEAD_T7:
            ms = den = 0.0
            for seg, g in wl[(wl["strategy"] == s) & (wl["wheel"] == wheel)].groupby("segment_id"):
                rms = _weighted_pattern_mean(g, "rms_dynamic_load_kn")
                ms += lengths[seg] * rms ** 2
                den += lengths[seg]
            t7[(s, wheel)] = 1000.0 * math.sqrt(ms / den)
    H = max(h for _, h in worst)
    rk = _headline_ranking(out)
    valid = [s for s in strategies if rk[s][0] is not None]
    road = min(valid, key=lambda s: (rk[s][0], strategies.index(s))) if valid else None
    comfort = min(strategies, key=lambda s: (a_w[s], strategies.index(s)))
    road_rank = pd.Series({s: rk[s][0] for s in valid}, dtype=float).rank(method="min")
    comf_rank = pd.Series(a_w).rank(method="min")
    mean_rank = (road_rank + comf_rank) / 2
    both = min(valid, key=lambda s: (mean_rank[s], road_rank[s], strategies.index(s))) \
        if valid else None
    return {"strategies": strategies, "worst": worst, "a_w": a_w, "evdv": evdv, "t7": t7,
            "H": H, "recommended": {"road": road, "comfort": comfort, "both": both},
            "damage": dmg}


def _pct(x: float, ref: float) -> float:
    return 100.0 * (1.0 - x / ref)


# --- content -------------------------------------------------------------------------------

def test_every_section_is_in_the_text(run):
    text = run["text"]
    for heading in rr.SECTIONS:
        assert heading in text, heading
    for heading in ("Table 4:", "Table 6:", "Table 7:", "Table 9:", "Table 9b:", "Table 10:",
                    "Table H1:", "Table H2:", "Table H3:", "Table H4:", "Sensitivity",
                    "Figure 1:", "Figure 2:", "Figure 3:", "Figure 4:", "Figure 5:", "Figure 6:",
                    "Hot spots along the route", "The paper's eqs 5-8",
                    "Recommended", "Aggregation", "Models and their sources",
                    "Validity limits", "Flagged segments", "Input hashes", "Parameters"):
        assert heading in text, heading
    # the physics notes' limits (section 5) are stated
    for phrase in ("not traceable to a primary source", "JTG", "Theyse", "20-150 kPa",
                   "1-21 mm", "lateral wander", "Standing at a stop", "master curve"):
        assert phrase in text, phrase
    # provenance: every input hash and the run's parameters
    for file, sha in rf.INPUT_HASHES.items():
        assert file in text and sha in text
    assert "deformation_exponent" in text and "0.813" in text
    # the dampers of the run and each strategy's switching rate (issue 14)
    assert "first-order lag 10 ms, minimum dwell between switches 10 ms" in text
    assert "Passive 0;" in text.replace("\n", " ")
    # the aggregation rule is printed
    assert "weighted by trips per year" in text
    assert "sqrt(sum L_s rms_s^2 / sum L_s)" in text


def test_summary_numbers_equal_the_parquet_values(run):
    exp = _expected(run["out"])
    s = run["summary"]
    assert s.status == "succeeded" and s.run_id == rf.RUN_ID and s.route == rf.ROUTE
    assert s.package_version == "0.1.0" and s.finished_at == "2027-01-01T01:42:17Z"
    assert s.recommended == exp["recommended"]
    assert list(s.strategies) == exp["strategies"] and list(s.horizons) == list(rf.YEARS)
    for (st, h), (dp, seg, _) in exp["worst"].items():
        assert s.delta_p_mm[st][h] == pytest.approx(dp, rel=1e-12)
        assert s.worst_segment[st][h] == seg
        ref = exp["worst"][("passive", h)][0]
        assert s.delta_p_reduction_pct[st][h] == pytest.approx(_pct(dp, ref), abs=1e-9)
    for st in exp["strategies"]:
        assert s.a_w_m_s2[st] == pytest.approx(exp["a_w"][st], rel=1e-12)
        assert s.seat_a_w_m_s2[st] == pytest.approx(exp["a_w"][st] / 1.4, rel=1e-12)
        assert s.l_aw_db[st] == pytest.approx(20 * math.log10(exp["a_w"][st] / 1.4e-6),
                                              rel=1e-12)
    assert s.flagged_segments == tuple(sorted(set(
        exp["damage"].loc[~exp["damage"]["valid"], "segment_id"])))

    page = _page_with(run["pages"], "1 Summary")
    assert exp["recommended"]["road"] is None and exp["recommended"]["both"] is None
    assert page.count("no recommendation: all results outside calibration") == 2
    assert rd.label(exp["recommended"]["comfort"]) in page
    for st in exp["strategies"]:
        red = "ref." if st == "passive" else rr.f_pct(_pct(exp["a_w"][st], exp["a_w"]["passive"]))
        assert f"{rr.f_aw(exp['a_w'][st])} ({red})" in page
        assert rr.f_db(20 * math.log10(exp["a_w"][st] / 1.4e-6)) in page
        assert "; ".join(s.reactions[st]) in page
    # the paper's rows are in their own section, not the summary
    page5 = _page_with(run["pages"], "kept for comparison with the paper's Table 9")
    assert "not the headline and recommends nothing" in page5 and "Table 9:" in page5


def test_table_numbers_equal_the_parquet_values(run):
    exp = _expected(run["out"])
    pages = run["pages"]
    t4 = _page_with(pages, "Table 4:")
    t6 = _page_with(pages, "Table 6:")
    t7 = _page_with(pages, "Table 7:")
    t9 = _page_with(pages, "Table 9:")
    t9b = _page_with(pages, "Table 9b:")
    for st in exp["strategies"]:
        a = exp["a_w"][st]
        assert rr.f_aw(a) in t4 and rr.f_evdv(exp["evdv"][st]) in t4
        assert rr.f_aw(a / 1.4) in t6 and rr.f_db(20 * math.log10(a / 1.4e-6)) in t6
        for wheel in LEAD_T7:
            n = exp["t7"][(st, wheel)]
            cell = rr.f_n(n) if st == "passive" else (
                f"{rr.f_n(n)} ({rr.f_pct(_pct(n, exp['t7'][('passive', wheel)]))})")
            assert cell in t7, (st, wheel, cell)
        for h in rf.YEARS:
            dp, seg, passes = exp["worst"][(st, h)]
            assert rr.f_mm(dp) in t9
            assert f"{h} year{'s' if h != 1 else ''} / {passes:,}" in t9
    # every per-segment value, with * on the flagged ones
    for r in exp["damage"].itertuples():
        assert rr.f_mm(r.delta_p_mm) + ("" if r.valid else "*") in t9b, r
    # Table 7 reproduces the paper's layout: the lead car's four tyres
    for name in ("right front", "left front", "right rear", "left rear"):
        assert f"Dynamic load of {name} tyre" in t7


def test_intervention_years_follow_the_n_power_law(run):
    out = run["out"]
    dmg = _paper_rows(out)
    H = max(rf.YEARS)
    info = rd.resolve_run(out, rf.ROUTE)
    data = rd.load_route_data(out, info)
    by = {(i.strategy, i.segment_id, i.level_mm): i for i in data.interventions}
    for r in dmg[dmg["horizon_years"] == H].itertuples():
        for level in rd.RUT_LEVELS_MM:
            it = by[(r.strategy, r.segment_id, level)]
            assert it.year is not None  # the fixture reaches both levels within 50 years
            # delta_p(N(y)) = delta_p(N_H) (N(y) / N_H)^b reaches the level at that year
            n = rd.cumulative_passes(it.year, rf.ANNUAL_PASSES, rf.ANNUAL_GROWTH)
            assert r.delta_p_mm * (n / r.passes) ** rf.EXPONENT == pytest.approx(level, rel=1e-9)
            assert it.within_horizon == (it.year <= H)
    # the curve through the longest horizon meets the dataset's shorter horizons (fixed mix)
    for r in dmg[dmg["horizon_years"] == 1].itertuples():
        at_h = dmg[(dmg.strategy == r.strategy) & (dmg.segment_id == r.segment_id)
                   & (dmg.horizon_years == H)].iloc[0]
        dp1 = rd.deformation_at_years(at_h.delta_p_mm, at_h.passes, 1.0, rf.ANNUAL_PASSES,
                                      rf.ANNUAL_GROWTH, rf.EXPONENT)
        assert float(dp1) == pytest.approx(r.delta_p_mm, rel=1e-5)  # passes are whole numbers
    t10 = _page_with(run["pages"], "Table 10:")
    some = by[("passive", "S01", 10.0)]
    assert f"{some.year:.1f} /" in t10


# --- rendering, size, fonts, determinism ---------------------------------------------------

def test_every_page_renders_not_blank(run):
    import pypdfium2 as pdfium  # a test dependency (pyproject [test]); pdftoppm is not installed
    pdf = pdfium.PdfDocument(run["bytes"])
    try:
        assert len(pdf) == len(run["pages"]) >= 8
        for i in range(len(pdf)):
            img = np.asarray(pdf[i].render(scale=0.6).to_pil().convert("L"), dtype=float)
            ink = (img < 160).mean()
            assert img.std() > 5.0 and ink > 0.004, f"page {i + 1} looks blank (ink {ink:.4f})"
    finally:
        pdf.close()


def test_size_fonts_and_metadata(run):
    assert len(run["bytes"]) < 5 * 1024 * 1024
    reader = run["reader"]
    seen = set()
    for page in reader.pages:
        fonts = page.get("/Resources", {}).get("/Font", {})
        for ref in fonts.values():
            font = ref.get_object()
            name = str(font.get("/BaseFont"))
            seen.add(name)
            desc = font.get("/FontDescriptor")
            assert desc is not None, f"font {name} has no descriptor (a standard 14 font?)"
            desc = desc.get_object()
            assert any(k in desc for k in ("/FontFile", "/FontFile2", "/FontFile3")), \
                f"font {name} is not embedded"
    assert seen and all("DejaVu" in n for n in seen), seen
    meta = reader.metadata
    assert meta["/CreationDate"] == "D:20270101014217+00'00'"
    assert meta["/ModDate"] == "D:20270101014217+00'00'"
    assert rf.RUN_ID in meta["/Title"]
    assert len(reader.outline) >= 5  # bookmarks for the sections


def test_same_run_gives_the_same_bytes_anywhere(run, tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1234567890")  # reportlab reads it; must not leak in
    again = rr.build_report(run["out"], rf.ROUTE, rf.RUN_ID)
    assert again == run["path"]
    assert again.read_bytes() == run["bytes"]
    # the same datasets under another root (and another working directory) give the same file
    other = tmp_path / "copy"
    shutil.copytree(run["out"] / "datasets", other / "datasets")
    p = rr.build_report(other, rf.ROUTE)
    assert p == other / "reports" / rf.ROUTE / f"{rf.RUN_ID}.pdf"
    assert p.read_bytes() == run["bytes"]
    leftovers = [f.name for f in p.parent.iterdir() if f.name != p.name]
    assert leftovers == []  # the temporary file was moved into place


def test_report_path_layout(run):
    assert run["path"] == run["out"] / "reports" / rf.ROUTE / f"{rf.RUN_ID}.pdf"


# --- failed runs, run selection, errors ----------------------------------------------------

def test_failed_latest_run_reports_the_failure_without_stale_numbers(tmp_path):
    rf.write_fixture_run(tmp_path)  # an earlier succeeded run stays in the datasets
    rf.write_failed_run(tmp_path, error="RuntimeError: SUMO: <netconvert> & co failed")
    path = rr.build_report(tmp_path, rf.ROUTE)  # latest by finished_at: the failed one
    assert path.name == "20270102T013000Z-c3d4.pdf"
    reader = pypdf.PdfReader(path)
    text = " ".join(_flat(p.extract_text()) for p in reader.pages)
    assert "Run failed" in text and "RUN FAILED" in text
    assert "RuntimeError: SUMO: <netconvert> & co failed" in text
    assert "shows no results" in text
    for absent in ("Table 4", "Table 9", "Figure 1", "Recommended", "1 Summary"):
        assert absent not in text, absent
    good = rr.summarise(tmp_path, rf.ROUTE, rf.RUN_ID)
    for st in good.strategies:
        for h in good.horizons:
            assert f"{rr.f_mm(good.delta_p_mm[st][h])} " not in text
    s = rr.summarise(tmp_path, rf.ROUTE)
    assert s.status == "failed" and not s.succeeded and s.delta_p_mm is None
    assert s.error.startswith("RuntimeError")
    # pages of the failed report render too
    import pypdfium2 as pdfium  # a test dependency (pyproject [test]); pdftoppm is not installed
    pdf = pdfium.PdfDocument(str(path))
    try:
        for i in range(len(pdf)):
            img = np.asarray(pdf[i].render(scale=0.5).to_pil().convert("L"), dtype=float)
            assert (img < 160).mean() > 0.002
    finally:
        pdf.close()
    # and twice gives the same bytes
    assert rr.build_report(tmp_path, rf.ROUTE).read_bytes() == path.read_bytes()
    # the succeeded run is still reported when asked for by id
    ok = rr.build_report(tmp_path, rf.ROUTE, rf.RUN_ID)
    assert "Table 9" in "".join(p.extract_text() for p in pypdf.PdfReader(ok).pages)


def test_unknown_route_or_run_names_the_available_ones(run, tmp_path):
    with pytest.raises(ValueError, match=r"route 'nowhere'.*available routes: demo"):
        rr.build_report(run["out"], "nowhere")
    with pytest.raises(ValueError, match=r"run 'r-missing' not found for route 'demo'.*"
                                         + re.escape(rf.RUN_ID)):
        rr.build_report(run["out"], rf.ROUTE, "r-missing")
    with pytest.raises(ValueError, match="available routes: \\(none\\)"):
        rr.summarise(tmp_path, rf.ROUTE)
    with pytest.raises(ValueError, match="route must be"):
        rr.build_report(run["out"], "../etc")
    with pytest.raises(ValueError, match=r"horizon must be one of the run's horizons \[1, 5, 10\]"):
        rr.build_report(run["out"], rf.ROUTE, horizon=7)


def test_succeeded_run_without_damage_is_an_error(tmp_path):
    frames = rf.write_fixture_run(tmp_path)
    from pipeline import datasets
    datasets.write_run(tmp_path, rf.ROUTE, rf.RUN_ID, {"damage": frames["damage"].iloc[0:0]})
    with pytest.raises(ValueError, match="marked succeeded but has no rows in datasets: damage"):
        rr.build_report(tmp_path, rf.ROUTE)


def test_cli_writes_the_report(run, capsys):
    assert rr.main([str(run["out"]), "--route", rf.ROUTE, "--run", rf.RUN_ID]) == 0
    out = capsys.readouterr().out
    assert str(run["path"]) in out and "recommended: road" in out
    assert run["path"].read_bytes() == run["bytes"]
    assert rr.main([str(run["out"]), "--route", "nowhere"]) == 2
    assert "available routes: demo" in capsys.readouterr().err


def test_report_command_is_defined_once(run, capsys):
    """reports.add_parser is the one definition: arguments, defaults and handler."""
    import argparse

    import reports

    parser = argparse.ArgumentParser(prog="trackwear")
    reports.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["report", str(run["out"]), "--route", rf.ROUTE])
    assert (args.out, args.route, args.run_id, args.horizon) == (str(run["out"]), rf.ROUTE,
                                                                  None, None)
    assert args.func is reports.run_report
    args = parser.parse_args(["report", str(run["out"]), "--route", rf.ROUTE, "--run",
                              rf.RUN_ID, "--horizon", "10"])
    assert args.func(args) == 0 and args.horizon == 10
    assert str(run["path"]) in capsys.readouterr().out
    with pytest.raises(SystemExit):
        parser.parse_args(["report", str(run["out"])])  # --route is required
    for gone in ("add_parser", "add_arguments", "run_cli"):
        assert not hasattr(rr, gone) and (gone == "add_parser" or not hasattr(reports, gone))


def test_sections_read_one_frozen_summary(run):
    import dataclasses

    from reports import summary

    info, data = summary.load_run(run["out"], rf.ROUTE)
    ctx = summary.ReportContext.of(info, data)
    assert ctx.summary == run["summary"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctx.summary = None


def test_report_module_does_not_import_prefect():
    import subprocess

    code = ("import sys, reports.route_report; "
            "sys.exit(1 if any(m == 'prefect' or m.startswith('prefect.') for m in sys.modules)"
            " else 0)")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


# --- pure helpers --------------------------------------------------------------------------

def test_cumulative_passes_table8_and_growth():
    # paper Table 8: 288 a day, 365 days: 105 120 / 525 600 / 1 051 200
    assert rd.cumulative_passes(np.array([1, 5, 10]), 105120) == pytest.approx(
        [105120, 525600, 1051200])
    assert rd.cumulative_passes(2.5, 100.0, 0.1) == pytest.approx(100 + 110 + 0.5 * 121)
    for y in rf.YEARS:
        assert rd.cumulative_passes(y, rf.ANNUAL_PASSES, rf.ANNUAL_GROWTH) == pytest.approx(
            rf.horizon_passes(y), abs=0.5)
    for target in (50.0, 100.0, 255.0, 300.0):
        y = rd.years_for_passes(target, 100.0, 0.1)
        assert rd.cumulative_passes(y, 100.0, 0.1) == pytest.approx(target)
    assert rd.years_for_passes(0.0, 100.0) == 0.0
    assert rd.years_for_passes(1e9, 100.0) is None  # not within 50 years
    assert rd.years_for_passes(5000.0, 100.0, -0.5) is None  # shrinking traffic saturates


def test_years_to_level_cases():
    # paper Table 9 passive: 25.90 mm at 1 051 200 passes (10 years, no growth)
    y20 = rd.years_to_level(20.0, 25.90, 1051200, 105120, 0.0, 0.813)
    assert y20 == pytest.approx(10 * (20 / 25.9) ** (1 / 0.813))
    assert rd.years_to_level(10.0, 0.5, 1051200, 105120, 0.0, 0.813) is None  # > 50 years
    assert rd.years_to_level(10.0, 0.0, 1051200, 105120, 0.0, 0.813) is None
    assert rd.years_to_level(10.0, 3.98, 105120, 105120, 0.0, 0.813) == pytest.approx(
        (10 / 3.98) ** (1 / 0.813))


def test_pattern_mean_weights_and_fallback():
    df = pd.DataFrame({"strategy": ["a"] * 4, "pattern": ["p", "p", "q", "q"],
                       "x": [1.0, 3.0, 10.0, 10.0]})
    plain = rd.pattern_mean(df, ["strategy"], ["x"], None)
    assert plain["x"].iloc[0] == pytest.approx((2.0 + 10.0) / 2)
    weighted = rd.pattern_mean(df, ["strategy"], ["x"], {"p": 3.0, "q": 1.0})
    assert weighted["x"].iloc[0] == pytest.approx((3 * 2.0 + 10.0) / 4)
    with pytest.raises(ValueError, match=r"no entry for patterns \['q'\]"):
        rd.pattern_mean(df, ["strategy"], ["x"], {"p": 1.0})
    assert rd.pattern_weights({"pattern_trips_per_year": {"p": 2}}) == {"p": 2.0}
    assert rd.pattern_weights({}) is None


def test_formatting_has_no_negative_zero():
    assert rr.f_pct(-1e-9) == "0.00%"
    assert rr.f_pct(float("nan")) == "-"
    assert rr.f_pct(3.0, reference=True) == "-"
    assert rr.f_mm(-1e-15) == "0.00"


# --- the headline model --------------------------------------------------------------------

def _headline_rows(out: Path, wander: float = 0.0) -> pd.DataFrame:
    dmg = _parquet(out, "damage")
    dmg = dmg[(dmg["damage_model"] == "mepdg") & (dmg["wander_sd_m"] == wander)]
    return dmg[dmg["distress"] == dmg["segment_id"].map(
        lambda s: "cracking" if s in rf.CONCRETE else "total_rut")]


def test_headline_numbers_equal_the_parquet_values(ranked):
    out, s = ranked["out"], ranked["summary"]
    rk = _headline_ranking(out)
    strategies = [x for x in rd.STRATEGIES if x in rk]
    best = min(strategies, key=lambda x: (rk[x][0], strategies.index(x)))
    assert s.recommended["road"] == best and s.no_recommendation == ""
    assert s.recommendation_basis["road"] == pytest.approx(rk[best][0], rel=1e-12)
    assert s.ranking == tuple(sorted(strategies, key=lambda x: (rk[x][0], strategies.index(x))))
    h1 = _page_with(ranked["pages"], "Table H1:")
    H = max(rf.YEARS)
    for r in _headline_rows(out).itertuples():
        if r.strategy not in ("passive", best):
            continue
        assert r.valid
        worst = f"{rr.f_value(r.delta_p_max_mm, r.unit)} at {r.hotspot_chainage_m:.0f} m " \
                f"{r.hotspot_wheel_path[0].upper()}"
        for cell in (rr.f_value(r.value, r.unit), rr.f_value(r.delta_p_p95_mm, r.unit), worst):
            assert cell in h1, (r.segment_id, r.strategy, r.horizon_years, cell)
    for name in rf.STRUCTURES.values():
        assert name[:10] in h1
    h3 = _page_with(ranked["pages"], "Table H3:")
    for st in strategies:
        v, spread = rk[st]
        eff = "ref." if st == "passive" else rr.f_pct(_pct(v, rk["passive"][0]))
        assert f"{rd.label(st)} {rr.f_value(v, 'mm')} {eff} {rr.f_value(spread, 'mm')}" in h3, st
        assert s.spread[st] == pytest.approx(spread, rel=1e-12)
    assert f"Recommendation (road): {rd.label(best)}, {rr.f_value(rk[best][0], 'mm')} mm" in h3
    # sensitivity line
    sens = _parquet(out, "sensitivity")
    for r in sens.itertuples():
        assert f"{rr.f_value(r.route_value, r.unit)} {r.unit}" in ranked["text"], r.case
    # wander: guided beside 0.25 m, over the rut segments
    h4 = _page_with(ranked["pages"], "Table H4:")
    g, c = _headline_rows(out, 0.0), _headline_rows(out, 0.25)
    for st in ("passive", best):
        gv = g[(g.strategy == st) & (g.horizon_years == H) & (g.unit == "mm")]["delta_p_p95_mm"]
        cv = c[(c.strategy == st) & (c.horizon_years == H) & (c.unit == "mm")]["delta_p_p95_mm"]
        assert f"{rd.label(st)} {rr.f_value(gv.max(), 'mm')} {rr.f_value(cv.max(), 'mm')}" in h4
    # intervention years: every valid year printed with one decimal
    h2 = _page_with(ranked["pages"], "Table H2:")
    iv = _parquet(out, "interventions")
    iv = iv[(iv.wander_sd_m == 0.0) & iv.strategy.isin(["passive", best])]
    for r in iv.itertuples():
        assert r.valid
        assert (f"{r.year:.1f}" if np.isfinite(r.year) else f"not reached within {H} years") \
            in h2


def test_indistinguishable_when_within_the_spread(ranked):
    rk = _headline_ranking(ranked["out"])
    s = ranked["summary"]
    pairs = 0
    for a in rk:
        for b in rk:
            if a == b:
                continue
            within = abs(rk[a][0] - rk[b][0]) < max(rk[a][1], rk[b][1])
            assert (b in s.indistinguishable[a]) == within, (a, b)
            pairs += within
    assert pairs >= 2  # the fixture has strategies closer than their seed spread
    h3 = _page_with(ranked["pages"], "Table H3:")
    a = next(x for x in s.ranking if s.indistinguishable[x])
    assert rd.label(s.indistinguishable[a][0]) in h3


def test_invalid_results_say_outside_calibration_never_a_number(run):
    out, text = run["out"], run["text"]
    bad = _headline_rows(out)
    bad = bad[~bad["valid"]]
    assert set(bad["segment_id"]) == set(rf.MEPDG_INVALID) and len(bad)
    for r in bad.itertuples():
        for x in (r.value, r.delta_p_p95_mm, r.delta_p_max_mm):
            assert rr.f_value(x, r.unit) not in text, (r.segment_id, x)
    h1 = _page_with(run["pages"], "Table H1:")
    assert re.search(r"S05 ac40-gb150-sg[ 25]+ total rut \[mm\] 1 outside calibration - - 5 "
                     r"outside calibration - - 10 outside calibration - -", h1)
    h2 = _page_with(run["pages"], "Table H2:")
    iv = _parquet(out, "interventions")
    assert iv.loc[~iv["valid"], "year"].isna().all()
    for level in rf.RUT_LEVELS:
        assert f"S05 ac40-gb150-sg25 {level:g} mm outside calibration" in h2
    # every route value is invalid (one segment is): nothing ranked, nothing recommended
    s = run["summary"]
    assert s.recommended["road"] is None and s.ranking == ()
    assert set(s.outside_calibration) == set(s.strategies)
    assert "Recommendation (road): no recommendation: all results outside calibration" in text
    assert rf.INVALID_NOTE[:60] in text  # the reason, in the flagged segments


def test_ranking_never_uses_invalid_rows(tmp_path):
    from pipeline import datasets

    frames = rf.write_fixture_run(tmp_path, mepdg_invalid=())
    rk = frames["rankings"].copy()
    cheat = "gh"  # make it look best, but outside calibration
    mask = (rk.strategy == cheat) & (rk.damage_model == "mepdg")
    rk.loc[mask, "route_value"] = 0.01
    rk.loc[mask, "valid"] = False
    datasets.write_run(tmp_path, rf.ROUTE, rf.RUN_ID, {"rankings": rk})
    s = rr.summarise(tmp_path, rf.ROUTE)
    assert cheat not in s.ranking and cheat in s.outside_calibration
    assert s.recommended["road"] not in (None, cheat) and s.recommended["both"] != cheat
    assert s.route_value[cheat][max(rf.YEARS)] is None
    assert all(cheat not in v for v in s.indistinguishable.values())
    pages = [_flat(p.extract_text()) for p in pypdf.PdfReader(
        rr.build_report(tmp_path, rf.ROUTE)).pages]
    h3 = _page_with(pages, "Table H3:")
    assert f"- {rd.label(cheat)} outside calibration - - - not ranked" in h3
    assert "0.01" not in h3


def test_one_seed_spread_not_estimable(tmp_path):
    from pipeline import datasets

    frames = rf.write_fixture_run(tmp_path, mepdg_invalid=())
    rk = frames["rankings"]
    datasets.write_run(tmp_path, rf.ROUTE, rf.RUN_ID, {"rankings": rk[rk["seed"] <= 0]})
    info = rd.resolve_run(tmp_path, rf.ROUTE)
    hd = rd.load_route_data(tmp_path, info).headline
    assert hd.n_seeds == 1 and hd.spread_note == "spread not estimable from 1 seed"
    assert all(r.spread is None and r.indistinguishable_from == () for r in hd.ranking)
    assert hd.best is not None  # still ranked by value, the spread is unknown


def test_a_long_routes_parameters_break_across_pages(tmp_path):
    """An 18 km route has ~26 segments: its parameters (one JSON value per cell) were taller
    than a page, and reportlab cannot break a table cell (LayoutError). Long lists now take a
    row per element, long text continues in further rows."""
    params = rf.parameters()
    seg = params["segments"][0]
    params["segments"] = [dict(seg, id=f"S{i:02d}", chainage_start_m=700.0 * i,
                               chainage_end_m=700.0 * (i + 1), structure="x" * 120)
                          for i in range(60)]
    params["note"] = "y" * 5000  # one value longer than a cell may be
    frames = {"runs": rf.runs_frame("failed", "2027-01-02T01:30:00Z", "2027-01-02T01:31:05Z",
                                    error="RuntimeError: stopped", params=params)}
    datasets.write_run(tmp_path, rf.ROUTE, "long-run", frames)
    path = rr.build_report(tmp_path, rf.ROUTE, "long-run")
    text = " ".join(_flat(p.extract_text()) for p in pypdf.PdfReader(path).pages)
    assert "segments[0]" in text and "segments[59]" in text and "note (cont.)" in text
    rows = rr._parameter_rows(params)
    assert max(len(v) for _, v in rows) <= rr.PARAMETER_CELL_CHARS
    # nothing lost: the cells of a name join to its JSON
    assert "".join(v for k, v in rows if k.startswith("note")) == json.dumps("y" * 5000)


def test_report_reads_only_the_headline_models_hotspots_at_the_longest_horizon(run):
    # the report filters the (on long routes, millions of rows) hotspots dataset as it reads
    # it; what it keeps equals the full read filtered afterwards
    import pyarrow.dataset as pads

    out = run["out"]
    info = rd.resolve_run(out, rf.ROUTE)
    full = datasets.read(out, "hotspots", rf.ROUTE, info.run_id)
    model = rd.hl.headline_model(info.parameters, datasets.read(out, "damage", rf.ROUTE,
                                                                  info.run_id))
    H = max(rf.YEARS)
    assert set(full["horizon_years"]) != {H} and model in set(full["damage_model"])
    want = full[(full["damage_model"] == model) & (full["horizon_years"] == H)]
    got = rd._headline_hotspots(out, info, datasets.read(out, "damage", rf.ROUTE, info.run_id))
    assert len(got) == len(want) > 0
    pd.testing.assert_frame_equal(got.reset_index(drop=True), want.reset_index(drop=True))
    none = datasets.read(out, "hotspots", rf.ROUTE, info.run_id,
                         where=pads.field("horizon_years") == -1)
    assert list(none.columns) == list(full.columns) and none.empty
