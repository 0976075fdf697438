"""The route report: one PDF per run that answers an asset manager's questions.

``build_report(OUT, route, run_id=None)`` reads the run's Parquet datasets (never simulates) and
writes ``OUT/reports/<route>/<run_id>.pdf``:

1. cover and a one-page summary: route, run, date, package version; the recommended strategy
   per criterion (road, comfort, both) from the headline damage model's valid results only
   ("no recommendation: all results outside calibration" when none is valid); the route value
   per horizon and strategy; comfort; intervention levels; the sensitivity line;
2. the headline damage model (``parameters["damage"]["headline"]``, e.g. MEPDG): per segment its
   structure and the mean, 95th-percentile and worst location of its headline distress for
   passive and the best strategy (Table H1); the hot spots along the chainage (figure); the
   intervention years (Table H2, "outside calibration" instead of a year for invalid results);
   the ranking with the effect beside the seed-to-seed spread (Table H3); P50 and P95 over the
   sample trips of every headline figure (Tables H3b and H3c, :mod:`reports.uncertainty`);
   guided beside human-driven wander (Table H4); the sensitivity line;
3. comfort and tyre load tables in the paper's layout: Tables 4, 6 and 7;
4. figures: rms dynamic load per wheel; the floor acceleration spectrum (paper Fig. 17); the
   SUMO speed profile per service pattern;
5. the paper's own model (eqs 5-8) with its validity flags: Table 9, the deformation per
   segment, its growth with years, along the chainage and its intervention years (Table 10);
6. methods, assumptions and validity limits; 7. provenance (input hashes, parameters, versions).

A run whose status is not ``succeeded`` gets a cover and a "Run failed" page with its error and
no results (never numbers of an earlier run). The aggregation rules are those of
:mod:`reports.route_data` and :mod:`reports.headline` and are printed in section 6.

Determinism: reportlab in invariant mode with the document dates set from the run's
``finished_at`` (never the build time), TrueType fonts (DejaVu Sans, shipped with matplotlib)
embedded as subsets, figures rendered by :mod:`reports.figures` under fixed rcParams, and the
PDF assembled in memory, then written with :func:`pipeline.atomic.atomic_write` (a temporary
file in the target folder moved into place). The same datasets give the same bytes.

Modules: :mod:`reports.summary` computes the numbers once (a frozen :class:`RouteSummary` in a
:class:`ReportContext`); this module holds what the report says, one function per section
taking that context; :mod:`reports.layout` holds page, fonts, styles, number formats and the
table and figure helpers; :mod:`reports.figures` draws the figures. The ``report`` command is
:func:`reports.add_parser`.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from importlib import metadata
from pathlib import Path
from xml.sax.saxutils import escape

import matplotlib
import numpy as np
import pandas as pd
import reportlab
from reportlab.lib import colors
from reportlab.lib.units import mm
from reportlab.platypus import (
    Frame,
    NextPageTemplate,
    PageBreak,
    PageTemplate,
    Paragraph,
    Spacer,
)

from models.errors import InputError
from pipeline import datasets
from pipeline.atomic import atomic_write
from pipeline.damage import COARSE_STRIDE
from reports import figures, uncertainty
from reports import headline as hl
from reports import route_data as rd
from reports.layout import (
    EPOCH_2000,
    FONT,
    MARGIN_BOTTOM,
    MARGIN_TOP,
    MARGIN_X,
    PAGE,
    TEXT_WIDTH,
    OutlinedDoc,
    PageCanvas,
    Story,
    f_aw,
    f_db,
    f_evdv,
    f_mm,
    f_n,
    f_passes,
    f_pct,
    f_time,
    f_value,
    invariant,
    pdf_date,
    register_fonts,
)
from reports.summary import ReportContext, RouteSummary, load_run, summarise

__all__ = ["SECTIONS", "RouteSummary", "build_report", "f_aw", "f_db", "f_evdv", "f_mm", "f_n",
           "f_passes", "f_pct", "main", "render_pdf", "report_path", "summarise"]

SEGMENTS_PER_TABLE = 6
"""Segment columns per intervention-year table (a longer route gets several tables)."""

TYRES = tuple(zip(rd.TABLE7_WHEELS, ("Right front tyre", "Left front tyre", "Right rear tyre",
                                     "Left rear tyre")))
"""The Table 7 tyres and their printed names."""

COMFORT_BANDS = (("a_w_m_s2", "Floor a_w [m/s²]", f_aw), ("seat_a_w_m_s2", "Seat a_w [m/s²]", f_aw),
                 ("l_aw_db", "L_aw [dB]", f_db), ("evdv", "eVDV [m/s^1.75]", f_evdv))
"""The comfort figures of the P50 / P95 table: (seed_bands key, header, format)."""

SECTIONS = ("1 Summary", "2 Headline damage model", "3 Comfort and tyre load tables",
            "4 Figures", "5 The paper's model (eqs 5-8)",
            "6 Methods, assumptions and validity limits", "7 Provenance")

VALIDITY_LIMITS = (
    "The pavement coefficients (A, m, n, r, h, B, 18e-6 and the exponent 0.813 of eqs 5-8) are "
    "the seed paper's and are not traceable to a primary source here; every coefficient is "
    "configurable and is recorded with the results (section 5).",
    "Eq 6 is a concrete-slab stress regression (Chinese concrete pavement design practice, JTG "
    "D40 family), while the exponential deformation law of eq 5 (after Theyse, South African "
    "heavy vehicle simulator data) expects a vertical compressive stress on a granular layer or "
    "subgrade: the two are combined as in the paper, not as either source intends.",
    "The deformation law is calibrated for stresses of roughly 20-150 kPa and deformations of "
    "1-21 mm; results outside are extrapolations and are flagged below and marked * in the "
    "per-segment table.",
    "Standing at a stop (a static load held for the dwell time) is outside every damage model "
    "of this report: they count moving axle passes; the rut at stops is therefore "
    "underestimated.",
    "Asphalt stiffness depends on loading speed and temperature (the MEPDG sigmoidal "
    "dynamic-modulus master curve, Witczak): slow traffic near stops sees a lower modulus and "
    "ruts more; the paper's eqs 5-8 have no speed or temperature at all.",
    "A guided vehicle has no lateral wander: every pass loads the same wheel path (human-driven "
    "heavy vehicles wander with a standard deviation of 0.14-0.43 m, VTI 892A), which "
    "concentrates the damage compared with ordinary traffic.",
    "Intervention years beyond the run's longest horizon extrapolate the N^b growth with the "
    "recorded traffic growth; they assume the same service mix and pavement, and no maintenance.",
)

MODEL_SOURCES = (
    ("Ride comfort", "ISO 2631-1:1997 Wk weighting, a_w from 1/3-octave bands 0.45-14 Hz (eq 3), "
     "eVDV = 1.4 a_w T^(1/4) with T = 8 h (eq 2); VDV (eq 1) when the crest factor exceeds 9. "
     "Seat = floor / 1.4; L_aw = 20 log10(a_seat / 1e-6 m/s²) (eq 4); reactions of Table 1 "
     "(ISO 2631-1 Annex C, overlapping bands). Valid for vertical whole-body vibration of seated "
     "passengers, 0.5-80 Hz."),
    ("Tyre dynamic load", "Vehicle model (paper Table 2 lead car) on the route's ISO 8608 road "
     "profile (fixed seed per route), speeds from SUMO; rms over each segment's distance; "
     "dynamic load coefficient measured on real vehicles: 0.1-0.3."),
    ("Headline: MEPDG", "AASHTO Pavement ME (NCHRP 1-37A / 1-40D) distress functions on "
     "layered-elastic strains: asphalt, granular and subgrade rut summed to total rut "
     "(flexible segments); JPCP fatigue damage and slab cracking (concrete segments, no rut); "
     "strain hardening across load levels. Valid inside the model's calibration; rows outside "
     "it are shown as 'outside calibration' with the run's reason."),
    ("Paper's model", "eqs 5-8: sigma_v = A r^m (P_s + P_d)^n h^-2 x 1000 kPa (P in kN), "
     "delta_p = 18e-6 N^0.813 (exp(B sigma_v) - 1) mm; several load levels (axles, patterns) "
     "accumulated by strain hardening (equivalent passes, as in MEPDG)."),
    ("Control laws", "paper eqs 32-45 (SH, GH, ADD, SH-ADD, GH-ADD, mixed SH-GH, improved "
     "SH-GH-ADD), sampled at 1 kHz with the command held between samples; see models/control.py "
     "for where the paper's print and physics differ."),
)



# --- sections ------------------------------------------------------------------------------

def cover_page(doc: Story, r: ReportContext) -> None:
    """Cover: route, run, status (a banner if it did not succeed), contents."""
    i = r.info
    doc.story.append(Spacer(1, 28 * mm))
    doc.p("Pavement damage and ride comfort", "title")
    doc.p("Route report", "subtitle")
    doc.p(escape(i.route_title), "subtitle")
    if not i.succeeded:
        word = "RUN FAILED" if i.status == "failed" else f"RUN NOT COMPLETE ({i.status})"
        doc.p(escape(word + ": this report shows no results"), "banner")
    doc.story.append(Spacer(1, 10 * mm))
    rows = [["Route", i.route], ["Run", i.run_id], ["Status", i.status],
            ["Run started (UTC)", f_time(i.started_at)],
            ["Run finished (UTC)", f_time(i.finished_at)],
            ["Package version", i.package_version or "(not recorded)"]]
    if r.data is not None:
        rows += [["Strategies", ", ".join(rd.label(s) for s in r.data.strategies)],
                 ["Horizons", ", ".join(f"{h} years" for h in r.data.horizons)]]
    rows = [[doc.cell(a, True), doc.cell(b)] for a, b in rows]
    doc.story.append(doc.table(rows, [42 * mm, TEXT_WIDTH - 42 * mm], header_rows=0,
                                 align_right_from=None, zebra=False,
                                 extra=[("LINEBELOW", (0, 0), (-1, -1), 0.25,
                                         colors.HexColor("#BBBBBB"))]))
    doc.story.append(Spacer(1, 10 * mm))
    if r.data is not None:
        doc.p("<b>Contents</b>")
        for s in SECTIONS:
            doc.p(escape(s), "small")
    doc.story.append(Spacer(1, 8 * mm))
    doc.p("Built from the run's Parquet datasets only (nothing is simulated for the "
           "report); the same datasets give the same file.", "small")
    doc.story.append(NextPageTemplate("body"))
    doc.story.append(PageBreak())


def failure_page(doc: Story, r: ReportContext) -> None:
    """The page of a run that did not succeed: its error and provenance, no results."""
    i = r.info
    title = "Run failed" if i.status == "failed" else f"Run not complete (status {i.status})"
    doc.h1(title)
    doc.p(f"Run <b>{escape(i.run_id)}</b> of route <b>{escape(i.route)}</b> has status "
           f"<b>{escape(i.status)}</b>. This report therefore shows no results: no "
           "deformation, comfort or load figures are carried over from earlier runs.")
    doc.h2("Error")
    err = i.error or "(no error message was recorded)"
    doc.story.append(Paragraph(escape(err).replace("\n", "<br/>"), doc.st["monobig"]))
    doc.story.append(Spacer(1, 6 * mm))
    doc.p("Fix the cause and re-run the assessment; the report of the next succeeded run "
           "replaces this one as the route's latest.")
    doc.story.append(Spacer(1, 4 * mm))
    provenance_section(doc, r, heading="Provenance of the failed run", level="h2")


def summary_section(doc: Story, r: ReportContext) -> None:
    """Section 1: recommendations, the headline model's route values, comfort, intervention
    levels, sensitivity."""
    d, s = r.data, r.summary
    hd = d.headline
    H = hd.horizon
    doc.h1(SECTIONS[0])
    doc.p(f"Route <b>{escape(d.info.route_title)}</b> ({escape(d.info.route)}), run "
          f"<b>{escape(d.info.run_id)}</b>, finished {f_time(d.info.finished_at)} UTC, "
          f"trackwear {escape(d.info.package_version)}. The road results are those of the "
          f"headline damage model, <b>{escape(hl.model_label(hd.model))}</b>: the route value "
          f"is the worst segment's {_distress(hd)} location at "
          f"{H} years, guided (wander {hd.wander_sd_m:g} m), and only results inside the "
          "model's calibration are used. Comfort is the lead car; 'vs passive' is the "
          "reduction 100 (1 - x / passive), positive = better than passive.")
    rec = s.recommended
    rk = d.ranks.set_index("strategy")
    comf_red = s.a_w_reduction_pct[rec["comfort"]]
    if rec["road"]:
        best = hd.ranked(rec["road"])
        at = (f"{hd.ranking_horizon} years" if hd.ranking_horizon == H else
              f"{hd.ranking_horizon} years (the longest horizon inside calibration)")
        road = [rd.label(rec["road"]), f"route {_distress(hd)} at {at} "
                f"{f_value(best.route_value, hd.unit)} {hd.unit} "
                f"({_vs(best.effect_pct, rec['road'] == 'passive')} vs passive; "
                f"{_spread_text(hd, best)}){_same_text(best)}"]
    else:
        road = ["none", s.no_recommendation]
    rows = [["Criterion", "Recommended strategy", "Basis"],
            ["Road", *road],
            ["Comfort", rd.label(rec["comfort"]),
             f"lead-car floor a_w {f_aw(s.recommendation_basis['comfort'])} m/s² "
             f"({f_pct(comf_red, rec['comfort'] == 'passive')} vs passive)"]]
    if rec["both"]:
        rows.append(["Both", rd.label(rec["both"]),
                     f"mean rank {s.recommendation_basis['both']:g} (road rank "
                     f"{rk.loc[rec['both'], 'road_rank']:g} of {len(s.ranking)} valid, comfort "
                     f"rank {rk.loc[rec['both'], 'comfort_rank']:g} of {len(rk)})"])
    else:
        rows.append(["Both", "none", s.no_recommendation])
    rows = [[doc.cell(c, i == 0 or j == 1) for j, c in enumerate(row)]
            for i, row in enumerate(rows)]
    doc.story.append(doc.table(rows, [20 * mm, 36 * mm, TEXT_WIDTH - 56 * mm],
                               align_right_from=None, zebra=False))
    doc.p("Rule: road = first in the headline model's ranking of valid route values (never "
          "from results outside calibration); comfort = least lead-car floor a_w; both = best "
          "mean of the two ranks over the strategies with a valid road rank.", "small")
    doc.story.append(Spacer(1, 2 * mm))
    head = ["Strategy"] + [f"route {_distress(hd)} {h} y [{hd.unit}] (vs passive)"
                           for h in hd.horizons]
    rows = [[doc.cell(c, True) for c in head]]
    for st in d.strategies:
        vals = s.route_value.get(st, {})
        ref = (s.route_value.get("passive") or {})
        cells = []
        for h in hd.horizons:
            v = vals.get(h)
            if v is None:
                cells.append(hl.OUTSIDE)
            else:
                p = ref.get(h)
                red = 100.0 * (1.0 - v / p) if p else None
                cells.append(f"{f_value(v, hd.unit)} ({_vs(red, st == 'passive')})")
        rows.append([rd.label(st)] + cells)
    nh = len(hd.horizons)
    doc.p(f"<b>Headline model ({escape(hl.model_label(hd.model))}): route value per "
          "horizon</b>")
    doc.story.append(doc.table(rows, [40 * mm] + [(TEXT_WIDTH - 40 * mm) / nh] * nh))
    doc.story.append(Spacer(1, 3 * mm))
    doc.p("<b>Passenger comfort, lead car</b>")
    rows = [[doc.cell(c, True) for c in ("Strategy", "Floor a_w [m/s²] (vs passive)",
                                         "Seat a_w [m/s²]", "L_aw [dB]",
                                         "Comfort reaction (Table 1)")]]
    for st in d.strategies:
        rows.append([rd.label(st),
                     f"{f_aw(s.a_w_m_s2[st])} ({_vs(s.a_w_reduction_pct[st], st == 'passive')})",
                     f_aw(s.seat_a_w_m_s2[st]), f_db(s.l_aw_db[st]),
                     doc.cell("; ".join(s.reactions[st]))])
    doc.story.append(doc.table(rows, [40 * mm, 36 * mm, 22 * mm, 20 * mm,
                                      TEXT_WIDTH - 118 * mm],
                               left_cols=(4,)))
    n = uncertainty.n_seeds(s.seed_bands or {})
    doc.p((f"Uncertainty: P50 and P95 over the {n} sample trips of the route value, comfort and "
           "tyre loads in Tables H3b and H3c (section 2)." if n >= 2 else
           "Uncertainty: 1 sample trip, so no band over trips is estimable (Tables H3b and "
           "H3c give the single trip's values; run with more seeds for P50 and P95)." if n == 1
           else "Uncertainty: the run's datasets hold no per-trip values (Tables H3b and H3c)."),
          "small")
    doc.story.append(Spacer(1, 3 * mm))
    doc.p("<b>Intervention levels (headline model, 95th-percentile location)</b>")
    iv = hd.interventions
    for st in dict.fromkeys([rec["road"], "passive"]):
        if st not in d.strategies:
            continue
        mine = iv[iv["strategy"] == st]
        parts = []
        for (level, unit), g in mine.groupby(["level", "unit"], sort=True):
            ok = g[g["valid"].astype(bool)]
            hit = ok[ok["year"].notna()]
            first = s.first_reach[st].get(float(level))
            text = (f"{len(hit)} of {len(ok)} segments inside calibration reach "
                    f"{level:g} {unit} within {H} years")
            text += (f" (first {first[0]}, year {first[1]:.1f})" if first else "")
            parts.append(text)
        bad = sorted(set(mine.loc[~mine["valid"].astype(bool), "segment_id"]))
        if bad:
            parts.append(f"{hl.OUTSIDE}: {', '.join(bad)}")
        doc.p(f"Under {escape(rd.label(st))}: " + "; ".join(parts) + ".", "small")
    doc.p("<b>Sensitivity:</b> " + escape(_sensitivity_text(hd)), "small")
    bad = hd.rows[~hd.rows["valid"].astype(bool)]
    if not bad.empty:
        segs = [x for x in d.segments["segment_id"] if x in set(bad["segment_id"])]
        doc.p(f"<b>Validity:</b> {len(bad)} of {len(hd.rows)} headline results (segment x "
              f"strategy x horizon) lie outside the model's calibration, on segments "
              f"{', '.join(segs)}: they are shown as '{hl.OUTSIDE}', never as numbers (section "
              "6).", "small")
    doc.story.append(PageBreak())


def headline_section(doc: Story, r: ReportContext) -> None:
    """Section 2: the headline model per segment, hot spots, intervention years, ranking,
    wander comparison and sensitivity."""
    d = r.data
    hd = d.headline
    H = hd.horizon
    best = hd.best
    doc.h1(SECTIONS[1])
    doc.p(f"Model <b>{escape(hl.model_label(hd.model))}</b> ({escape(hd.model)}), the run's "
          f"headline; guided wander {hd.wander_sd_m:g} m. Per segment its headline distress: "
          "mean over the segment's locations along both wheel paths, the 95th-percentile "
          "location and the worst location (chainage, wheel path L/R), for passive and "
          + (f"the best strategy of the ranking, <b>{escape(rd.label(best))}</b>."
             if best else f"no best strategy ({escape(hd.no_recommendation)})."))
    strategies = [x for x in dict.fromkeys(["passive", best]) if x]
    w = TEXT_WIDTH
    fixed = [14 * mm, 24 * mm, 17 * mm, 9 * mm]
    per = (w - sum(fixed)) / len(strategies)
    cols = [0.25 * per, 0.25 * per, 0.5 * per]
    head = ["Segment", "Structure", "Distress [unit]", "Year"]
    for st in strategies:
        name = "Passive" if st == "passive" else "Best"
        head += [f"{name} mean", f"{name} p95", f"{name} worst at chainage, path"]
    rows = [[doc.cell(c, True) for c in head]]
    by = hd.rows.set_index(["segment_id", "horizon_years", "strategy"])
    extra = []
    for seg in hd.segments.itertuples():
        first = len(rows)
        for k, h in enumerate(hd.horizons):
            row = [seg.segment_id if k == 0 else "",
                   doc.cell(seg.structure) if k == 0 else "",
                   doc.cell(f"{hl.distress_label(seg.distress)} [{seg.unit}]") if k == 0
                   else "", str(h)]
            for st in strategies:
                key = (seg.segment_id, h, st)
                if key not in by.index:
                    row += ["n/a", "", ""]
                    continue
                x = by.loc[key]
                if not bool(x["valid"]):
                    row += [doc.cell(hl.OUTSIDE), "-", "-"]
                    continue
                row += [f_value(x["value"], x["unit"]), f_value(x["delta_p_p95_mm"], x["unit"]),
                        doc.cell(f"{f_value(x['delta_p_max_mm'], x['unit'])} at "
                                 f"{x['hotspot_chainage_m']:.0f} m "
                                 f"{str(x['hotspot_wheel_path'])[:1].upper()}")]
            rows.append(row)
        extra += [("LINEABOVE", (0, first), (-1, first), 0.4, colors.black),
                  ("VALIGN", (0, first), (2, len(rows) - 1), "TOP")]
    note = (f"Values in the segment's unit; '{hl.OUTSIDE}': the result lies outside the "
            "model's calibration (reason in section 6) and is not shown as a number.")
    if best:
        note += f" Best = {escape(rd.label(best))} (Table H3)."
    doc.numbered_table(
        f"Headline distress per segment and horizon, {hl.model_label(hd.model)}",
        doc.table(rows, fixed + cols * len(strategies), align_right_from=3,
                  extra=extra, zebra=False), note=note, number="H1")
    if not hd.hotspots.empty:
        doc.figure(figures.render(figures.hotspots, d, strategies),
                   f"Hot spots along the route: the headline distress per "
                   f"{_resolution(d)} location of both wheel paths (L solid, R dotted) at {H} "
                   f"years, guided, for {escape(' and '.join(rd.label(x) for x in strategies))}"
                   ", with the intervention levels as lines; segments outside calibration are "
                   "hatched and not drawn.")
    else:
        doc.p("The run has no hotspots rows: the hot-spot figure is not shown.", "small")
    _intervention_table(doc, hd, strategies)
    _ranking_table(doc, hd)
    _band_tables(doc, r)
    _wander_table(doc, d)
    doc.p("<b>Sensitivity</b> (passive): " + escape(_sensitivity_text(hd)), "small")
    doc.story.append(PageBreak())


def _intervention_table(doc: Story, hd, strategies) -> None:
    iv = hd.interventions.set_index(["segment_id", "level", "strategy"])
    rows = [[doc.cell(c, True) for c in ["Segment", "Structure", "Level"]
             + [rd.label(x) for x in strategies]]]
    for seg in hd.segments.itertuples():
        for level in hd.levels.get(seg.unit, ()):
            row = [seg.segment_id, doc.cell(seg.structure), f"{level:g} {seg.unit}"]
            for st in strategies:
                key = (seg.segment_id, level, st)
                row.append(doc.cell(_year_text(iv.loc[key], hd.horizon)
                                    if key in iv.index else "n/a"))
            rows.append(row)
    w = TEXT_WIDTH
    fixed = [16 * mm, 30 * mm, 16 * mm]
    doc.numbered_table(
        "First year the segment's 95th-percentile location reaches each intervention level",
        doc.table(rows, fixed + [(w - sum(fixed)) / len(strategies)] * len(strategies),
                  align_right_from=None),
        note=f"Years in service, guided, from the interventions dataset; '{hl.OUTSIDE}' when "
             f"the result is outside the model's calibration (never a year); 'not reached "
             f"within {hd.horizon} years' when it stays below the level. Rut levels 10-20 mm: "
             "SAPEM / Austroads warning and intervention band; slab cracking: Pavement ME "
             "limit.", number="H2")


def _ranking_table(doc: Story, hd) -> None:
    u = hd.unit
    rows = [[doc.cell(c, True) for c in ("Rank", "Strategy", f"Route value [{u}]",
                                         "vs passive", f"Seed spread max-min [{u}]",
                                         f"Seed SD [{u}]", "Indistinguishable from")]]
    for x in hd.ranking:
        if not x.valid:
            rows.append(["-", rd.label(x.strategy), doc.cell(hl.OUTSIDE), "-", "-", "-",
                         doc.cell("not ranked")])
            continue
        rows.append([str(x.rank), rd.label(x.strategy), f_value(x.route_value, u),
                     _vs(x.effect_pct, x.strategy == "passive"),
                     f_value(x.spread, u) if x.spread is not None else "n/a",
                     f_value(x.sd, u) if x.sd is not None else "n/a",
                     doc.cell(", ".join(rd.label(o) for o in x.indistinguishable_from)
                              or "-")])
    w = TEXT_WIDTH
    widths = [10 * mm, 34 * mm, 20 * mm, 18 * mm, 22 * mm, 16 * mm]
    doc.numbered_table(
        f"Strategy ranking, headline model, route {_distress(hd)} at {hd.ranking_horizon} years"
        + ("" if hd.ranking_horizon == hd.horizon else
           f" (the longest horizon inside calibration; {hd.horizon} years is outside)"),
        doc.table(rows, widths + [w - sum(widths)], left_cols=(6,)),
        note=f"Route value: the worst segment's 95th-percentile location, all seeds (rankings "
             f"dataset, seed -1), guided. vs passive: 100 (1 - x / passive). "
             f"{escape(hd.spread_note)}" + (
                 "; two strategies closer than the larger of their spreads are "
                 "indistinguishable." if hd.n_seeds >= 2 else ".")
             + f" A strategy whose route value is outside calibration is listed as "
               f"'{hl.OUTSIDE}' and not ranked.", number="H3")
    if hd.best:
        b = hd.ranked(hd.best)
        at = ("" if hd.ranking_horizon == hd.horizon else
              f" at {hd.ranking_horizon} years (results at {hd.horizon} years are outside "
              f"calibration)")
        text = (f"<b>Recommendation (road){at}:</b> {escape(rd.label(hd.best))}, "
                f"{f_value(b.route_value, u)} {u} ({_vs(b.effect_pct, hd.best == 'passive')} "
                f"vs passive; {escape(_spread_text(hd, b))}){escape(_same_text(b))}.")
    else:
        text = f"<b>Recommendation (road):</b> {escape(hd.no_recommendation)}."
    doc.p(text)


def _band_tables(doc: Story, r: ReportContext) -> None:
    """Tables H3b and H3c: P50 and P95 over the sample trips of the headline figures."""
    d, bands = r.data, r.summary.seed_bands or {}
    hd = d.headline

    def outside(key, st):
        x = hd.ranked(st)
        return key == "route_value" and (x is None or not x.valid)

    figs = [("route_value", f"Route value [{hd.unit}]",
             lambda x: f_value(x, hd.unit))] + list(COMFORT_BANDS)
    _band_table(doc, "headline route value and comfort, lead car", "H3b", figs, d.strategies,
                bands, outside,
                note="Per-trip values: each figure computed from sample trip k alone (trip k of "
                     "every service pattern) by the rule of its headline number (Tables H3, 4 "
                     "and 6; section 6). {rule} Route value: rankings dataset, seed >= 0, inside "
                     f"calibration, at {hd.ranking_horizon} years; '{hl.OUTSIDE}': the "
                     "strategy's route value is outside calibration and has no band."
                     + (" The pipeline computes the per-trip route values on one location "
                        f"cell in {COARSE_STRIDE} (the all-trips value of Table H3 on every "
                        "cell), so the band's level can sit slightly apart from Table "
                        "H3's value; its width is the trip-to-trip spread."
                        if hd.n_seeds >= 2 else "")
                     + " The paper's model (Table 9) has no per-trip values in the datasets (its "
                     "damage rows pool the trips), so no band is given for it.{mixed}")
    _band_table(doc, "rms tyre dynamic load, lead car [N]", "H3c",
                [(rd.tyre_figure(w), name, f_n) for w, name in TYRES], d.strategies, bands,
                lambda key, st: False,
                note="Route rms of each Table 7 tyre (sqrt of the length-weighted mean of the "
                     "segments' mean squares) from each sample trip alone. {rule}{mixed}")


def _band_rule(n: int) -> str:
    """How the P50 / P95 of ``n`` trips are computed, for a table note."""
    if n < 1:
        return "The run's datasets hold no per-trip values of these figures."
    if n < 2:
        return ("From one sample trip the band is not estimable: the table gives that trip's "
                "value (run with more seeds, e.g. --seeds 3, for P50 and P95).")
    k = 0.95 * (n - 1) - (n - 2)  # position of P95 between the two largest values
    return ("P50 and P95 of the per-trip values by numpy's default linear interpolation"
            + (f"; with {n} trips P95 lies {100 * k:.0f} % of the way from the second-largest "
               "to the largest trip: an interpolation near the maximum, not a tail estimate"
               if n <= 21 else "") + ".")


def _band_table(doc: Story, what: str, number: str, figures, strategies, bands: dict, outside,
                note: str) -> None:
    """P50 / P95 cells (a single value per figure from one trip), a row per strategy.

    ``figures`` are (seed_bands key, header, format); ``outside(key, strategy)`` marks a cell
    outside calibration (never a number); ``note`` may hold ``{rule}`` and ``{mixed}``.
    """
    mine = {key: bands.get(key, {}) for key, _, _ in figures}
    n = uncertainty.n_seeds(mine)
    counts = [(header, max((b["n_seeds"] for b in mine[key].values() if b), default=0))
              for key, header, _ in figures]
    mixed = ("" if len({c for _, c in counts if c}) <= 1 else
             " Sample trips behind each figure: " + ", ".join(
                 f"{h} {c}" for h, c in counts if c) + ".")
    sub = 2 if n >= 2 else 1
    head = [doc.cell("Strategy", True)]
    second = [""]
    extra = []
    for k, (_, header, _) in enumerate(figures):
        head += [doc.cell(header, True)] + [""] * (sub - 1)
        if sub == 2:
            second += [doc.cell("P50", True), doc.cell("P95", True)]
            extra.append(("SPAN", (1 + 2 * k, 0), (2 + 2 * k, 0)))
    rows = [head, second] if sub == 2 else [head]
    if sub == 2:
        extra.append(("SPAN", (0, 0), (0, 1)))
    for st in strategies:
        row = [doc.cell(rd.label(st))]
        for key, _, fmt in figures:
            b = mine[key].get(st)
            if outside(key, st):  # one cell over P50 and P95: never a number
                if sub == 2:
                    extra.append(("SPAN", (len(row), len(rows)), (len(row) + 1, len(rows))))
                row += [doc.cell(hl.OUTSIDE)] + [""] * (sub - 1)
            elif b is None:
                row += ["n/a"] * sub
            elif sub == 1:
                row.append(fmt(b["p50"]))
            else:
                row += [fmt(b["p50"]), fmt(b["p95"]) if b["n_seeds"] >= 2 else "n/a"]
        rows.append(row)
    cols = sub * len(figures)
    widths = [30 * mm] + [(TEXT_WIDTH - 30 * mm) / cols] * cols
    over = (f"P50 and P95 over the {n} sample trips" if n >= 2 else
            "The single sample trip (P50 and P95 not estimable from one seed)" if n == 1 else
            "No per-trip values (P50 and P95 not estimable)")
    doc.numbered_table(f"{over}: {what}",
                       doc.table(rows, widths, header_rows=len(rows) - len(strategies),
                                 extra=extra),
                       note=escape(note.format(rule=_band_rule(n), mixed=mixed)),
                       number=number)


def _wander_table(doc: Story, d) -> None:
    hd = d.headline
    wd = hd.wander
    if hd.compare_wander_sd_m is None:
        doc.p("The run has no wander comparison ([damage] compare_wander_sd_m = 0).", "small")
        return
    if wd.empty:
        doc.p("Wander comparison: no segment's headline rut is inside the model's calibration "
              "at both wanders at any horizon, so no figure is given.", "small")
        return
    c = hd.compare_wander_sd_m
    rows = [[doc.cell(x, True) for x in (
        "Strategy", f"Guided, wander {hd.wander_sd_m:g} m [mm]",
        f"Human-driven, wander {c:g} m [mm]", "Cost of guidance (guided vs human-driven)",
        "Reduction vs passive, guided", "Share of the guidance cost given back")]]
    for x in wd.itertuples():
        ref = x.strategy == "passive"
        rows.append([rd.label(x.strategy), f_value(x.guided, "mm"), f_value(x.compare, "mm"),
                     f"+{x.cost_pct:.1f}%" if x.cost_pct >= 0 else f"{x.cost_pct:.1f}%",
                     _vs(x.reduction_pct, ref),
                     "-" if ref or not np.isfinite(x.recovered_pct)
                     else f"{x.recovered_pct:.0f}%"])
    excl = (f" Segments left out (outside calibration at either wander, or not a rut): "
            f"{', '.join(hd.wander_excluded)}." if hd.wander_excluded else "")
    w = TEXT_WIDTH
    doc.numbered_table(
        f"What the virtual track costs: guided beside human-driven wander ({c:g} m), "
        f"headline model, {hd.wander_horizon or hd.horizon} years"
        + ("" if hd.wander_horizon in (0, hd.horizon) else
           f" (the longest horizon inside calibration; {hd.horizon} years is outside)"),
        doc.table(rows, [40 * mm] + [(w - 40 * mm) / 5] * 5),
        note="Route value: the worst segment's 95th-percentile rut location over the segments "
             "inside calibration at both wanders. Cost of guidance: 100 (guided / human-driven "
             "- 1). Given back: (passive guided - strategy guided) / (passive guided - passive "
             "human-driven). Human-driven heavy vehicles wander 0.14-0.43 m (VTI 892A); "
             "Pavement ME's default is 0.254 m." + excl, number="H4")


def tables_section(doc: Story, r: ReportContext) -> None:
    """Section 3: paper Tables 4, 6 and 7 (comfort and tyre dynamic load)."""
    d = r.data
    doc.h1(SECTIONS[2])
    cf = d.comfort
    # Table 4
    rows = [[doc.cell(c, True) for c in ("Control strategy", "a_w [m/s²]",
                                          "eVDV [m/s^1.75]", "a_w vs passive",
                                          "Crest factor (max)")]]
    for r in cf.itertuples():
        rows.append([rd.label(r.strategy), f_aw(r.a_w_m_s2), f_evdv(r.evdv),
                     f_pct(r.a_w_reduction_pct, r.strategy == "passive"),
                     f"{r.crest_max:.2f}"])
    w = TEXT_WIDTH
    doc.numbered_table(
        "Estimated vibration dose value, lead car floor (paper Table 4 layout)",
        doc.table(rows, [0.34 * w, 0.15 * w, 0.17 * w, 0.17 * w, 0.17 * w]),
        note="a_w: Wk-weighted rms floor acceleration from the 1/3-octave bands 0.45-14 Hz "
             "(eq 3); eVDV = 1.4 a_w T^(1/4), T = 8 h (eq 2). eVDV is the right dose "
             "measure while the crest factor stays below 9 (ISO 2631-1, 6.2.1).",
        number="4")
    # Table 6
    rows = [[doc.cell(c, True) for c in ("Control strategy",
                                          "Weighted rms acceleration of the seat [m/s²]",
                                          "L_aw [dB]", "Seat a_w vs passive",
                                          "Comfort reaction")]]
    for r in cf.itertuples():
        rows.append([rd.label(r.strategy), f_aw(r.seat_a_w), f_db(r.l_aw_db),
                     f_pct(r.seat_reduction_pct, r.strategy == "passive"),
                     doc.cell("; ".join(r.reactions))])
    doc.numbered_table(
        "Ride comfort evaluation, lead car (paper Table 6 layout)",
        doc.table(rows, [0.27 * w, 0.2 * w, 0.13 * w, 0.15 * w, 0.25 * w],
                   left_cols=(4,)),
        note="Seat = floor / 1.4 (paper section 2.2); L_aw = 20 log10(a_seat / 1e-6) (eq 4); "
             "reactions of Table 1 (ISO 2631-1 Annex C; the bands overlap).", number="6")
    # Table 7
    names = [("car1.axle1.right", "Right front tyre"), ("car1.axle1.left", "Left front tyre"),
             ("car1.axle2.right", "Right rear tyre"), ("car1.axle2.left", "Left rear tyre")]
    t7 = d.table7.set_index(["strategy", "wheel"])
    rows = [[doc.cell(c, True) for c in ["Control strategy"] +
             [f"Dynamic load of {n.lower()} [N]" for _, n in names]]]
    for st in d.strategies:
        row = [rd.label(st)]
        for wheel, _ in names:
            if (st, wheel) in t7.index:
                x = t7.loc[(st, wheel)]
                row.append(f_n(x["rms_n"]) if st == "passive" else
                           f"{f_n(x['rms_n'])} ({f_pct(x['reduction_pct'])})")
            else:
                row.append("n/a")
        rows.append(row)
    doc.numbered_table(
        "Root mean square tyre dynamic load, lead car (paper Table 7 layout)",
        doc.table(rows, [0.24 * w] + [0.19 * w] * 4),
        note="Route rms over all segments, sqrt of the length-weighted mean of the segments' "
             "mean squares; in brackets the reduction against passive, 100 (1 - x / passive). "
             "Front = axle 1, rear = axle 2 of car 1.", number="7")
    doc.story.append(PageBreak())


def figures_section(doc: Story, r: ReportContext) -> None:
    """Section 4: tyre loads per wheel, floor spectra, speed profiles."""
    d = r.data
    doc.h1(SECTIONS[3])
    doc.figure(figures.render(figures.wheel_loads, d),
                "Route rms dynamic tyre load of every wheel (car, axle, L/R), per strategy: "
                "sqrt of the length-weighted mean of the segments' mean squares.")
    if not d.spectra.empty:
        doc.figure(figures.render(figures.spectra, d),
                    "Unweighted 1/3-octave band rms of the lead car's floor acceleration per "
                    "strategy at the front and rear aisle (the paper's Fig. 17; paper test: "
                    "peaks at 1.76 Hz front and 2.16 Hz rear).")
    else:
        doc.p("The run has no spectra rows: the floor acceleration spectrum is not shown.")
    if not d.trajectories.empty:
        doc.figure(figures.render(figures.speed_profiles, d),
                    "Train speed along the route per service pattern from the SUMO sample "
                    "trips that drive the vehicle simulation.")
    else:
        doc.p("The run has no trajectories rows: the speed profile is not shown.")
    doc.story.append(PageBreak())


def paper_section(doc: Story, r: ReportContext) -> None:
    """Section 5: the paper's own model (eqs 5-8) with its validity flags: Table 9, the
    deformation per segment, its growth with years, along the chainage and its intervention
    years."""
    d = r.data
    H = r.horizon or d.longest
    road = d.recommended["road"] or "passive"
    w = TEXT_WIDTH
    doc.h1(SECTIONS[4])
    bad = int((~d.damage["valid"].astype(bool)).sum())
    doc.p("The seed paper's permanent-deformation model, eqs 5-8 (damage_model 'paper'), kept "
          "for comparison with the paper's Table 9; it is not the headline and recommends "
          f"nothing. {bad} of {len(d.damage)} of its results lie outside its calibrated range "
          "(marked *; section 6).")
    # Table 9
    rows = [[doc.cell(c, True) for c in ("Year / (passes)", "Control strategy",
                                          "Worst segment", "Permanent deformation [mm]",
                                          "Reduction vs passive")]]
    extra = []
    for h in d.horizons:
        sub = d.worst[d.worst["horizon_years"] == h]
        first = len(rows)
        for k, r in enumerate(sub.itertuples()):
            rows.append([f"{h} year{'s' if h != 1 else ''} / {f_passes(r.passes)}" if k == 0
                         else "", rd.label(r.strategy), r.segment_id, f_mm(r.delta_p_mm),
                         f_pct(r.reduction_pct, r.strategy == "passive")])
        extra += [("SPAN", (0, first), (0, len(rows) - 1)),
                  ("VALIGN", (0, first), (0, len(rows) - 1), "TOP"),
                  ("LINEABOVE", (0, first), (-1, first), 0.4, colors.black)]
    doc.numbered_table(
        "The paper's eqs 5-8: pavement permanent deformation, worst segment of the route "
        "(paper Table 9 layout)",
        doc.table(rows, [0.22 * w, 0.27 * w, 0.13 * w, 0.2 * w, 0.18 * w],
                   align_right_from=3, extra=extra, zebra=False),
        note="eq 8 with strain hardening over axles and service patterns; passes are train "
             "passes over the horizon.", number="9")
    # per segment
    S = d.strategies
    dmg = d.damage.set_index(["segment_id", "horizon_years", "strategy"])
    fixed = 15.5 * mm + 16 * mm + 10 * mm
    col = (w - fixed) / len(S)
    rows = [[doc.cell(c, True) for c in ["Segment", "Chainage [m]", "Year"]] +
            [doc.head_cell(rd.label(s), col) for s in S]]
    extra = []
    for seg in d.segments.itertuples():
        first = len(rows)
        for k, h in enumerate(d.horizons):
            row = [seg.segment_id if k == 0 else "",
                   f"{seg.chainage_start_m:.0f}-{seg.chainage_end_m:.0f}" if k == 0 else "",
                   str(h)]
            for st in S:
                key = (seg.segment_id, h, st)
                if key in dmg.index:
                    r = dmg.loc[key]
                    row.append(f_mm(r["delta_p_mm"]) + ("" if bool(r["valid"]) else "*"))
                else:
                    row.append("n/a")
            rows.append(row)
        extra += [("LINEABOVE", (0, first), (-1, first), 0.4, colors.black),
                  ("VALIGN", (0, first), (1, len(rows) - 1), "TOP")]
    doc.numbered_table(
        "The paper's eqs 5-8: permanent deformation per segment and horizon [mm]",
        doc.table(rows, [15.5 * mm, 16 * mm, 10 * mm] + [col] * len(S),
                   align_right_from=2, extra=extra, zebra=False),
        note="* outside the deformation law's calibrated range (stress 20-150 kPa, "
             "deformation 1-21 mm): an extrapolation, see section 6.", number="9b")
    doc.figure(figures.render(figures.deformation_years, d),
                "The paper's eqs 5-8: permanent deformation of the route's worst segment against "
                "years in "
                "service, per strategy: delta_p(N) = delta_p(N_H) (N / N_H)^b from the "
                f"longest horizon H = {d.longest} years (b = {d.exponent:g}, "
                f"{f_passes(d.annual_passes)} first-year passes, growth "
                f"{100 * d.annual_growth:g} %/year); markers are the dataset's horizons; "
                "lines at the 10 mm and 20 mm rut intervention levels.")
    if len(d.segments) <= figures.MAX_ANNOTATED_SEGMENTS:
        where = (f"Above each segment: the year it reaches each level under "
                 f"{escape(rd.label(road))} (the road recommendation, else passive); '~' marks a year "
                 "beyond the run's horizons. Table 10 gives the years for every strategy.")
    else:
        where = "Table 10 gives the year each segment reaches each level, per strategy."
    doc.figure(figures.render(figures.deformation_chainage, d, H, road),
                f"delta_p per segment along the chainage at {H} years, bars per strategy, "
                f"with the 10 mm and 20 mm intervention levels. {where}")
    # intervention table: strategies x segments, at most SEGMENTS_PER_TABLE columns each
    iv = {(i.strategy, i.segment_id, i.level_mm): i for i in d.interventions}
    all_segs = list(d.segments["segment_id"])
    chunks = [all_segs[k:k + SEGMENTS_PER_TABLE]
              for k in range(0, len(all_segs), SEGMENTS_PER_TABLE)]
    w = TEXT_WIDTH
    start = escape(str(d.info.parameters.get("start_date", "(not recorded)")))
    for n, segs in enumerate(chunks):
        rows = [[doc.cell("Strategy", True)] + [doc.cell(x, True) for x in segs]]
        for st in d.strategies:
            row = [rd.label(st)]
            for x in segs:
                a = iv.get((st, x, rd.RUT_LEVELS_MM[0]))
                b = iv.get((st, x, rd.RUT_LEVELS_MM[1]))
                row.append(f"{_year_cell(a)} / {_year_cell(b)}")
            rows.append(row)
        part = "" if len(chunks) == 1 else f" ({segs[0]}-{segs[-1]})"
        last = n == len(chunks) - 1
        doc.numbered_table(
            "The paper's eqs 5-8: year each segment reaches the 10 mm / 20 mm rut levels" + part,
            doc.table(rows, [36 * mm] + [(w - 36 * mm) / SEGMENTS_PER_TABLE] * len(segs)),
            note=(f"Years in service (from the start date {start}), 10 mm / 20 mm, from the "
                  f"longest horizon ({d.longest} years) by the N^b growth of Figure 1; '~' "
                  f"marks a year beyond that horizon (extrapolated); 'never' = never within "
                  f"{rd.MAX_YEARS} years.") if last else None, number="10")
    doc.story.append(PageBreak())


LAW_PARAMETER_HEADS = (("c_passive", "c / c0"), ("c_min", "c_min"), ("c_max", "c_max"),
                       ("b1", "b1"), ("b2", "b2"), ("u", "u"), ("gain", "G"))


def _law_parameter_cell(key: str, x) -> str:
    if x is None:
        return ""
    if key == "u":
        return f"{x:.2f}"
    if key in ("b1", "b2"):
        return f"{x:.1f}"
    return f"{x:,.0f}"


def _law_parameter_table(doc: Story, d, lawp: dict) -> None:
    """The parameters each strategy's law ran with (tuned, or the vehicle's and controller's)."""
    rows = [[doc.cell(c, True) for c in ("Strategy", "Source") + tuple(
        h for _, h in LAW_PARAMETER_HEADS)]]
    for s in d.strategies:
        v = lawp.get(s)
        if not v:
            continue
        rows.append([doc.cell(rd.label(s)), "tuned" if v.get("tuned") else "defaults"]
                    + [_law_parameter_cell(k, v.get(k)) for k, _ in LAW_PARAMETER_HEADS])
    doc.p("<b>Law parameters of this run</b>: damping c (clipped hybrid: base c0), c_min, c_max "
          "and gain G in N s/m, crossover frequencies b1, b2 in rad/s (the lead car's; each car "
          "uses its own unless tuned), sky-hook weight u. 'tuned': from the route's "
          "[[control.laws]] (written by trackwear tune); blank: the law does not read it.",
          "small")
    w = (TEXT_WIDTH - 50 * mm) / len(LAW_PARAMETER_HEADS)
    doc.story.append(doc.table(rows, [32 * mm, 18 * mm] + [w] * len(LAW_PARAMETER_HEADS)))
    doc.story.append(Spacer(1, 2 * mm))


def methods_section(doc: Story, r: ReportContext) -> None:
    """Section 6: aggregation rules, model sources, validity limits, flagged segments."""
    d = r.data
    doc.h1(SECTIONS[5])
    doc.h2("Aggregation")
    for rule in d.rules():
        doc.p("• " + escape(rule), "small")
    doc.h2("Models and their sources")
    rows = [[doc.cell("Quantity", True), doc.cell("Model, source and range", True)]]
    rows += [[doc.cell(a, True), doc.cell(b)] for a, b in MODEL_SOURCES]
    doc.story.append(doc.table(rows, [32 * mm, TEXT_WIDTH - 32 * mm],
                                 align_right_from=None))
    doc.story.append(Spacer(1, 2 * mm))
    pav = d.info.parameters.get("pavement") or {}
    if pav:
        doc.p("<b>Pavement coefficients of this run</b> (run parameters): " + escape(
            ", ".join(f"{k} = {_short(v)}" for k, v in pav.items())), "small")
    ctl = d.info.parameters.get("control")
    if ctl:
        lag_ms = 1e3 * float(ctl.get("damper_time_constant_s", 0.0))
        dwell_ms = 1e3 * float(ctl.get("min_dwell_s", 0.0))
        rates = "; ".join(f"{rd.label(c.strategy)} {c.switches_per_s:.0f}"
                          for c in d.comfort.itertuples() if np.isfinite(c.switches_per_s))
        doc.p(f"<b>Dampers of this run</b> (route [control]): first-order lag {lag_ms:.0f} ms, "
              f"minimum dwell between switches {dwell_ms:.0f} ms, controller "
              f"{float(ctl.get('sample_rate_hz', 1000.0)):.0f} Hz; damping between the "
              f"vehicle's c_min and c_max. Command switches per second (all dampers of the "
              f"train): " + escape(rates or "not recorded") + ".", "small")
    lawp = d.info.parameters.get("law_parameters") or {}
    if lawp:
        _law_parameter_table(doc, d, lawp)
    doc.h2("Validity limits")
    for lim in VALIDITY_LIMITS:
        doc.p("• " + escape(lim), "small")
    crest = d.comfort[d.comfort["crest_max"] > 9.0]
    if not crest.empty:
        doc.p("• Crest factor above 9 for " + escape(", ".join(
            rd.label(s) for s in crest["strategy"])) + ": eVDV understates the dose; use "
            "the VDV of the comfort dataset.", "small")
    for note in d.notes:
        doc.p("• " + escape(note), "small")
    doc.h2("Flagged segments")
    hd = d.headline
    hbad = hd.rows[~hd.rows["valid"].astype(bool)]
    if hbad.empty:
        doc.p(f"Headline model ({escape(hl.model_label(hd.model))}): every result lies inside "
              "its calibration.", "small")
    else:
        rows = [[doc.cell(c, True) for c in ("Segment", "Structure", "Results outside",
                                             "Reason (the run's validity note)")]]
        for seg in hd.segments.itertuples():
            b = hbad[hbad["segment_id"] == seg.segment_id]
            if b.empty:
                continue
            total = int((hd.rows["segment_id"] == seg.segment_id).sum())
            notes = "; ".join(dict.fromkeys(str(x) for x in b["validity_note"] if x)) or (
                "(no reason recorded)")
            rows.append([seg.segment_id, doc.cell(seg.structure), f"{len(b)} of {total}",
                         doc.cell(notes)])
        doc.p(f"<b>Headline model ({escape(hl.model_label(hd.model))})</b>: results outside "
              f"its calibration, shown as '{hl.OUTSIDE}' and never ranked, turned into "
              "intervention years or recommended.", "small")
        doc.story.append(doc.table(rows, [16 * mm, 30 * mm, 24 * mm, TEXT_WIDTH - 70 * mm],
                                   align_right_from=None))
        doc.story.append(Spacer(1, 2 * mm))
    doc.p("<b>The paper's model (eqs 5-8)</b>:", "small")
    bad = d.damage[~d.damage["valid"].astype(bool)]
    if bad.empty:
        doc.p("No segment result lies outside the deformation law's calibrated range.",
               "small")
    else:
        rows = [[doc.cell(c, True) for c in ("Segment", "Chainage [m]",
                                              "Results outside range",
                                              "Horizons [years]", "sigma_v [kPa]",
                                              "delta_p [mm]")]]
        for seg in d.segments.itertuples():
            b = bad[bad["segment_id"] == seg.segment_id]
            if b.empty:
                continue
            total = int((d.damage["segment_id"] == seg.segment_id).sum())
            rows.append([seg.segment_id,
                         f"{seg.chainage_start_m:.0f}-{seg.chainage_end_m:.0f}",
                         f"{len(b)} of {total}",
                         ", ".join(str(h) for h in sorted(b["horizon_years"].unique())),
                         f"{b['sigma_v_kpa'].min():.1f}-{b['sigma_v_kpa'].max():.1f}",
                         f"{b['delta_p_mm'].min():.2f}-{b['delta_p_mm'].max():.2f}"])
        doc.story.append(doc.table(rows, [18 * mm, 24 * mm, 30 * mm, 28 * mm, 30 * mm,
                                            TEXT_WIDTH - 130 * mm]))
        doc.p("A result is flagged when a load block's stress or the deformation lies "
               "outside the calibrated range (the damage dataset's 'valid' column).",
               "small")
    doc.story.append(PageBreak())


def provenance_section(doc: Story, r: ReportContext, heading: str | None = None,
                       level: str = "h1") -> None:
    """Section 5 (or part of the failure page): run, versions, input hashes, parameters."""
    i = r.info
    (doc.h1 if level == "h1" else doc.h2)(heading or SECTIONS[6])
    rows = [["Route", i.route], ["Run id", i.run_id], ["Status", i.status],
            ["Started (UTC)", f_time(i.started_at)], ["Finished (UTC)", f_time(i.finished_at)],
            ["trackwear of the run", i.package_version or "(not recorded)"],
            ["Report built with", _versions()]]
    rows = [[doc.cell(a, True), doc.cell(b)] for a, b in rows]
    doc.story.append(doc.table(rows, [40 * mm, TEXT_WIDTH - 40 * mm], header_rows=0,
                                 align_right_from=None, zebra=False))
    doc.h2("Input hashes (sha256)")
    if i.input_hashes:
        rows = [[doc.cell("Input file", True), doc.cell("sha256", True)]]
        for k in sorted(i.input_hashes):
            rows.append([doc.cell(k), Paragraph(escape(str(i.input_hashes[k])),
                                                 doc.st["mono"])])
        doc.story.append(doc.table(rows, [TEXT_WIDTH - 98 * mm, 98 * mm],
                                     align_right_from=None))
    else:
        doc.p("The run recorded no input hashes.", "small")
    doc.h2("Parameters")
    if i.parameters:
        rows = [[doc.cell("Parameter", True), doc.cell("Value (JSON)", True)]]
        for k, v in _parameter_rows(i.parameters):
            rows.append([doc.cell(k), Paragraph(escape(v), doc.st["mono"])])
        doc.story.append(doc.table(rows, [38 * mm, TEXT_WIDTH - 38 * mm],
                                     align_right_from=None))
    else:
        doc.p("The run recorded no parameters.", "small")
    if r.data is not None:
        doc.h2("Datasets read")
        rows = [[doc.cell(c, True) for c in ("Dataset", "Rows", "Partition")]]
        for name in rd.REQUIRED_DATASETS + rd.OPTIONAL_DATASETS:
            part = f"datasets/{name}/route={i.route}/run_id={i.run_id}"
            rows.append([name, str(r.data.row_counts.get(name, 0)), doc.cell(part)])
        doc.story.append(doc.table(rows, [28 * mm, 18 * mm, TEXT_WIDTH - 46 * mm],
                                     left_cols=(2,)))


PARAMETER_CELL_CHARS = 1200
"""Longest JSON text in one cell of the parameters table: a table cell cannot break across
pages, so a longer value (a long route's segments) is continued in the next rows."""


def _parameter_rows(parameters: dict) -> list[tuple[str, str]]:
    """(name, JSON text) rows of the parameters table: a list is one row per element
    (``segments[12]``), and text longer than :data:`PARAMETER_CELL_CHARS` goes on in rows
    named ``(cont.)``."""
    rows = []
    for k in sorted(parameters):
        v = parameters[k]
        items = ([(f"{k}[{j}]", x) for j, x in enumerate(v)]
                 if isinstance(v, list) and v and len(json.dumps(v)) > PARAMETER_CELL_CHARS
                 else [(k, v)])
        for name, x in items:
            text = json.dumps(x, sort_keys=True, separators=(", ", ": "))
            for j in range(0, max(len(text), 1), PARAMETER_CELL_CHARS):
                rows.append((name if j == 0 else f"{name} (cont.)",
                             text[j:j + PARAMETER_CELL_CHARS]))
    return rows


# --- prose helpers -------------------------------------------------------------------------

def _vs(x: float | None, reference: bool) -> str:
    return "ref." if reference else f_pct(x)


def _distress(hd) -> str:
    return f"95th-percentile {hl.distress_label(hd.distress)}"


def _spread_text(hd, x) -> str:
    if x.spread is None:
        return hd.spread_note if hd.n_seeds < 2 else "spread not estimable"
    return f"seed spread {f_value(x.spread, x.unit)} {x.unit} over {hd.n_seeds} seeds"


def _same_text(x) -> str:
    if not x.indistinguishable_from:
        return ""
    return ("; indistinguishable from " + ", ".join(rd.label(o) for o in x.indistinguishable_from)
            + " within the seed spread")


def _year_text(row, horizon: int) -> str:
    """An intervention year, 'outside calibration' (never a number) or 'not reached'."""
    if not bool(row["valid"]):
        return hl.OUTSIDE
    y = row["year"]
    if y is None or not np.isfinite(y):
        note = str(row["note"] or "")
        return note if note.startswith("not reached") else f"not reached within {horizon} years"
    return f"{y:.1f}"


def _resolution(d) -> str:
    res = (d.info.parameters.get("damage") or {}).get("resolution_m")
    return f"{float(res):g} m" if res else "resolution-cell"


def _sensitivity_text(hd) -> str:
    sens = hd.sensitivity
    if sens.empty:
        return "the run has no sensitivity rows."
    parts = []
    for x in sens.itertuples():
        if not bool(x.valid):
            parts.append(f"{x.label}: {hl.OUTSIDE}")
        elif x.case == "base":
            parts.append(f"{x.label} {f_value(x.route_value, x.unit)} {x.unit}")
        else:
            ch = "" if not np.isfinite(x.change_pct) else f" ({x.change_pct:+.1f}%)"
            parts.append(f"{x.label}: {f_value(x.route_value, x.unit)} {x.unit}{ch}")
    h = int(sens["horizon_years"].iloc[0])
    return (f"route {hl.distress_label(hd.distress)} (worst segment's 95th-percentile "
            f"location) at {h} years: " + "; ".join(parts) + ".")


def _year_cell(it: rd.Intervention | None) -> str:
    if it is None or it.year is None:
        return "never"
    if it.within_horizon:
        return f"{it.year:.1f}"
    return f"~{it.year:.1f}"


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_short(x) for x in v) + ")"
    return str(v)


def _versions() -> str:
    def v(dist):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "?"
    return (f"trackwear {v('trackwear')}, reportlab {reportlab.Version}, matplotlib "
            f"{matplotlib.__version__}, pandas {pd.__version__}, numpy {np.__version__}, "
            f"pyarrow {v('pyarrow')}")


# --- build ---------------------------------------------------------------------------------

def report_path(out_dir, route: str, run_id: str) -> Path:
    """``OUT/reports/<route>/<run_id>.pdf``."""
    return Path(out_dir) / "reports" / datasets.check_name("route", route) / (
        datasets.check_name("run_id", run_id) + ".pdf")


def _tuning(doc: Story, r: ReportContext, run_id: str, rows: pd.DataFrame) -> None:
    """The route's latest tuning run: the Pareto chart and each law's knee (Parquet only)."""
    from pipeline import tune
    from reports.tuning_report import tuning_section

    tuning_section(doc, rows, tune.summarise(rows), tune.agreement_of(rows),
                   heading="Damper tuning")
    lawp = r.data.info.parameters.get("law_parameters") or {}
    tuned = [rd.label(s) for s, v in lawp.items() if v.get("tuned")]
    doc.p(f"From the route's latest tuning run {escape(run_id)} (tuning dataset). This "
          f"assessment run used tuned parameters for: "
          + (escape(", ".join(tuned)) if tuned else "no law (paste the snippet's "
             "[[control.laws]] into route.toml to use them)") + "; the methods list the "
          "values of every law.", "small")


def render_pdf(info: rd.RunInfo, data: rd.RouteData | None, horizon: int | None = None,
               tuning: tuple[str, pd.DataFrame] | None = None) -> bytes:
    """The report's PDF bytes for a decoded run (``data`` None for a run that did not succeed).

    ``tuning``: (run id, rows) of the route's latest ``trackwear tune`` run, laid out as the
    section "Damper tuning" (:func:`reports.tuning_report.tuning_section`) after the figures.
    """
    register_fonts()
    ctx = ReportContext.of(info, data, horizon)
    doc = Story()
    cover_page(doc, ctx)
    if data is None:
        failure_page(doc, ctx)
    else:
        for section in (summary_section, headline_section, tables_section, figures_section):
            section(doc, ctx)
        if tuning is not None:
            _tuning(doc, ctx, *tuning)
        for section in (paper_section, methods_section, provenance_section):
            section(doc, ctx)
    buf = io.BytesIO()
    title = f"trackwear route report: {info.route}, run {info.run_id}"
    stamp = info.finished_at if info.finished_at is not None else EPOCH_2000
    with invariant(int(stamp.timestamp())):
        pdf = OutlinedDoc(buf, pagesize=PAGE, leftMargin=MARGIN_X, rightMargin=MARGIN_X,
                   topMargin=MARGIN_TOP, bottomMargin=MARGIN_BOTTOM, title=title,
                   author="trackwear", subject=f"Pavement damage and ride comfort of route "
                   f"{info.route_title} ({info.status})",
                   creator=f"trackwear {info.package_version}".strip(),
                   producer=f"ReportLab {reportlab.Version}",
                   keywords="pavement, rutting, ride comfort, semi-active suspension",
                   invariant=1, pageCompression=1, initialFontName=FONT, initialFontSize=9,
                   lang="en")
        pdf._keys = []
        frame = Frame(MARGIN_X, MARGIN_BOTTOM, TEXT_WIDTH, PAGE[1] - MARGIN_TOP - MARGIN_BOTTOM,
                      id="body", leftPadding=0, rightPadding=0, topPadding=0, bottomPadding=0)
        pdf.addPageTemplates([PageTemplate(id="cover", frames=[frame]),
                              PageTemplate(id="body", frames=[frame])])
        header = f"{info.route_title} ({info.route}) - run {info.run_id}"

        def maker(*args, **kwargs):
            return PageCanvas(*args, header=header, pdf_date=pdf_date(info.finished_at), **kwargs)

        pdf.build(doc.story, canvasmaker=maker)
    return buf.getvalue()



def build_report(out_dir, route: str, run_id: str | None = None, *,
                 horizon: int | None = None) -> Path:
    """Write the route report of a run and return its path.

    Parameters
    ----------
    out_dir : path
        Output root ``OUT`` holding ``datasets/``; the report goes to
        ``OUT/reports/<route>/<run_id>.pdf``.
    route : str
        Route name.
    run_id : str, optional
        Run id; None takes the route's latest run by ``finished_at`` (whatever its status: a
        failed latest run gets a failure report, never an older run's numbers).
    horizon : int, optional
        Horizon [years] of the per-segment chainage figure; default the longest.

    Raises
    ------
    ValueError
        If the route or run does not exist (listing the available ones), if ``horizon`` is not
        one of the run's horizons, or if a succeeded run lacks a required dataset.
    """
    info, data = load_run(out_dir, route, run_id)
    if data is not None and horizon is not None and int(horizon) not in data.horizons:
        raise InputError(f"horizon must be one of the run's horizons {data.horizons} [years]; "
                         f"got {horizon!r}")
    from pipeline import tune

    tuning = tune.latest(out_dir, info.route) if data is not None else None
    pdf = render_pdf(info, data, None if horizon is None else int(horizon), tuning)
    path = report_path(out_dir, info.route, info.run_id)
    with atomic_write(path) as tmp:
        tmp.write_bytes(pdf)
    return path


# --- command line --------------------------------------------------------------------------

def main(argv=None) -> int:
    """``python -m reports.route_report OUT --route NAME [--run RUN_ID] [--horizon YEARS]``.

    The arguments and the handler are those of the ``trackwear report`` command
    (:func:`reports.add_parser`); errors of the input print one line and exit 2.
    """
    import reports

    p = argparse.ArgumentParser(prog="trackwear")
    reports.add_parser(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["report", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"trackwear report: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
