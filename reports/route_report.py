"""The route report: one PDF per run that answers an asset manager's questions.

``build_report(OUT, route, run_id=None)`` reads the run's Parquet datasets (never simulates) and
writes ``OUT/reports/<route>/<run_id>.pdf``:

1. cover and a one-page summary: route, run, date, package version; the recommended strategy
   per criterion (road, comfort, both); worst-segment delta_p per horizon and strategy with the
   reduction against passive; the comfort reaction per strategy;
2. tables in the paper's layout: Table 4 (eVDV), Table 6 (ride comfort), Table 7 (tyre dynamic
   load per wheel), Table 9 (permanent deformation by horizon), plus delta_p per segment;
3. figures: delta_p against years; delta_p along the chainage with the 10 and 20 mm rut
   intervention levels and the year each segment reaches them; rms dynamic load per wheel; the
   floor acceleration spectrum (paper Fig. 17); the SUMO speed profile per service pattern;
4. methods, assumptions and validity limits; 5. provenance (input hashes, parameters, versions).

A run whose status is not ``succeeded`` gets a cover and a "Run failed" page with its error and
no results (never numbers of an earlier run). The aggregation rules are those of
:mod:`reports.route_data` and are printed in section 4.

Determinism: reportlab in invariant mode with the document dates set from the run's
``finished_at`` (never the build time), TrueType fonts (DejaVu Sans, shipped with matplotlib)
embedded as subsets, figures rendered by :mod:`reports.figures` under fixed rcParams, and the
PDF assembled in memory, then written to a temporary file in the target folder and moved into
place with ``os.replace``. The same datasets give the same bytes.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import sys
import tempfile
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from xml.sax.saxutils import escape

import matplotlib
import numpy as np
import pandas as pd
import reportlab
from reportlab import rl_config
from reportlab.lib import colors
from reportlab.lib.enums import TA_CENTER, TA_RIGHT
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle
from reportlab.lib.units import mm
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.pdfgen.canvas import Canvas
from reportlab.platypus import (
    BaseDocTemplate,
    CondPageBreak,
    Frame,
    Image,
    KeepTogether,
    NextPageTemplate,
    PageBreak,
    PageTemplate,
    Paragraph,
    Spacer,
    Table,
    TableStyle,
)

from pipeline import datasets
from reports import figures
from reports import route_data as rd

__all__ = ["RouteSummary", "add_parser", "build_report", "main", "report_path", "summarise"]

FONT = "TW-DejaVuSans"
FONT_BOLD = "TW-DejaVuSans-Bold"
FONT_MONO = "TW-DejaVuSansMono"
_FONT_FILES = {FONT: "DejaVuSans.ttf", FONT_BOLD: "DejaVuSans-Bold.ttf",
               FONT_MONO: "DejaVuSansMono.ttf"}

PAGE = A4
MARGIN_X = 22 * mm
MARGIN_TOP = 20 * mm
MARGIN_BOTTOM = 18 * mm
TEXT_WIDTH = PAGE[0] - 2 * MARGIN_X

SEGMENTS_PER_TABLE = 6
"""Segment columns per intervention-year table (a longer route gets several tables)."""

SECTIONS = ("1 Summary", "2 Tables", "3 Figures", "4 Methods, assumptions and validity limits",
            "5 Provenance")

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
    ("Permanent deformation", "eqs 5-8: sigma_v = A r^m (P_s + P_d)^n h^-2 x 1000 kPa (P in kN), "
     "delta_p = 18e-6 N^0.813 (exp(B sigma_v) - 1) mm; several load levels (axles, patterns) "
     "accumulated by strain hardening (equivalent passes, as in MEPDG)."),
    ("Control laws", "paper eqs 32-45 (SH, GH, ADD, SH-ADD, GH-ADD, mixed SH-GH, improved "
     "SH-GH-ADD), sampled at 1 kHz with the command held between samples; see models/control.py "
     "for where the paper's print and physics differ."),
)


# --- summary -------------------------------------------------------------------------------

@dataclass(frozen=True)
class RouteSummary:
    """The numbers on the report's summary page (and its cover), for the CLI and the tests.

    Dictionaries are keyed by strategy name (``"passive"``, ...), then by horizon [years] or
    rut level [mm]. Reductions are 100 (1 - x / x_passive) [%] (positive: better than passive).
    For a run that did not succeed only the run fields are filled; the rest are empty.
    """

    route: str
    run_id: str
    status: str
    route_title: str
    started_at: str | None
    finished_at: str | None
    package_version: str
    error: str
    strategies: tuple[str, ...] = ()
    horizons: tuple[int, ...] = ()
    recommended: dict | None = None           # criterion -> strategy
    recommendation_basis: dict | None = None  # road [mm], comfort [m/s^2], both [mean rank]
    delta_p_mm: dict | None = None            # strategy -> horizon -> worst-segment delta_p
    delta_p_reduction_pct: dict | None = None  # strategy -> horizon -> % vs passive
    worst_segment: dict | None = None         # strategy -> horizon -> segment id
    a_w_m_s2: dict | None = None              # strategy -> lead-car floor a_w
    a_w_reduction_pct: dict | None = None
    seat_a_w_m_s2: dict | None = None
    l_aw_db: dict | None = None
    reactions: dict | None = None             # strategy -> tuple of Table 1 reactions
    first_reach: dict | None = None           # strategy -> level -> (segment, year) or None
    flagged_segments: tuple[str, ...] = ()

    @property
    def succeeded(self) -> bool:
        return self.status == "succeeded"

    def as_dict(self) -> dict:
        """JSON-friendly copy (keys as strings)."""
        def conv(v):
            if isinstance(v, dict):
                return {str(k): conv(x) for k, x in v.items()}
            if isinstance(v, tuple):
                return [conv(x) for x in v]
            return v
        return {k: conv(v) for k, v in asdict(self).items()}


def _iso(ts: pd.Timestamp | None) -> str | None:
    return None if ts is None else ts.strftime("%Y-%m-%dT%H:%M:%SZ")


def _summary(info: rd.RunInfo, data: rd.RouteData | None) -> RouteSummary:
    base = dict(route=info.route, run_id=info.run_id, status=info.status,
                route_title=info.route_title, started_at=_iso(info.started_at),
                finished_at=_iso(info.finished_at), package_version=info.package_version,
                error=info.error)
    if data is None:
        return RouteSummary(**base)
    S = data.strategies
    H = data.longest
    w = data.worst.set_index(["strategy", "horizon_years"])
    cf = data.comfort.set_index("strategy")
    rk = data.ranks.set_index("strategy")
    first = {}
    for s in S:
        first[s] = {}
        for level in rd.RUT_LEVELS_MM:
            hits = [i for i in data.interventions if i.strategy == s and i.level_mm == level
                    and i.within_horizon]
            hits.sort(key=lambda i: (i.year, i.segment_id))
            first[s][level] = (hits[0].segment_id, hits[0].year) if hits else None
    flagged = data.damage.loc[~data.damage["valid"].astype(bool), "segment_id"]
    order = list(data.segments["segment_id"])
    rec = data.recommended
    return RouteSummary(
        **base,
        strategies=tuple(S), horizons=tuple(data.horizons), recommended=dict(rec),
        recommendation_basis={
            "road": float(w.loc[(rec["road"], H), "delta_p_mm"]),
            "comfort": float(cf.loc[rec["comfort"], "a_w_m_s2"]),
            "both": float(rk.loc[rec["both"], "mean_rank"])},
        delta_p_mm={s: {h: float(w.loc[(s, h), "delta_p_mm"]) for h in data.horizons} for s in S},
        delta_p_reduction_pct={s: {h: float(w.loc[(s, h), "reduction_pct"])
                                   for h in data.horizons} for s in S},
        worst_segment={s: {h: str(w.loc[(s, h), "segment_id"]) for h in data.horizons}
                       for s in S},
        a_w_m_s2={s: float(cf.loc[s, "a_w_m_s2"]) for s in S},
        a_w_reduction_pct={s: float(cf.loc[s, "a_w_reduction_pct"]) for s in S},
        seat_a_w_m_s2={s: float(cf.loc[s, "seat_a_w"]) for s in S},
        l_aw_db={s: float(cf.loc[s, "l_aw_db"]) for s in S},
        reactions={s: tuple(cf.loc[s, "reactions"]) for s in S},
        first_reach=first,
        flagged_segments=tuple(x for x in order if x in set(flagged)),
    )


def _load(out_dir, route: str, run_id: str | None):
    datasets.check_name("route", route)
    if run_id is not None:
        datasets.check_name("run_id", run_id)
    info = rd.resolve_run(out_dir, route, run_id)
    data = rd.load_route_data(out_dir, info) if info.succeeded else None
    return info, data


def summarise(out_dir, route: str, run_id: str | None = None) -> RouteSummary:
    """The numbers the report's summary shows, for ``route`` / ``run_id`` (None: latest).

    Raises
    ------
    ValueError
        If the route or run does not exist (the message lists the available ones), or a
        succeeded run lacks a required dataset.
    """
    info, data = _load(out_dir, route, run_id)
    return _summary(info, data)


# --- formatting ----------------------------------------------------------------------------

def _clean(x: float) -> float:
    return 0.0 if abs(x) < 5e-13 else x


def f_mm(x: float) -> str:
    """Deformation [mm], 2 decimals (paper Table 9)."""
    return f"{_clean(x):.2f}"


def f_pct(x: float, reference: bool = False) -> str:
    """Reduction against passive [%], 2 decimals; '-' for the reference or when undefined."""
    if reference or x is None or not math.isfinite(x):
        return "-"
    v = round(x, 2)
    return f"{0.0 if v == 0 else v:.2f}%"


def f_aw(x: float) -> str:
    """Acceleration [m/s^2], 3 decimals (paper Tables 4, 6)."""
    return f"{x:.3f}"


def f_evdv(x: float) -> str:
    return f"{x:.2f}"


def f_db(x: float) -> str:
    return f"{x:.3f}"


def f_n(x: float) -> str:
    """Force [N], 2 decimals (paper Table 7)."""
    return f"{x:.2f}"


def f_passes(n) -> str:
    return f"{int(round(float(n))):,}"


# --- fonts, styles, canvas -----------------------------------------------------------------

def _register_fonts() -> None:
    from reportlab.lib.fonts import addMapping

    ttf_dir = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name, file in _FONT_FILES.items():
        if name in pdfmetrics.getRegisteredFontNames():
            continue
        path = ttf_dir / file
        if not path.exists():
            raise FileNotFoundError(f"font {file} not found in matplotlib's {ttf_dir}")
        pdfmetrics.registerFont(TTFont(name, str(path)))
    addMapping(FONT, 0, 0, FONT)
    addMapping(FONT, 1, 0, FONT_BOLD)
    addMapping(FONT, 0, 1, FONT)
    addMapping(FONT, 1, 1, FONT_BOLD)


def _styles() -> dict[str, ParagraphStyle]:
    base = ParagraphStyle("body", fontName=FONT, fontSize=9, leading=12, spaceAfter=4)
    return {
        "body": base,
        "small": ParagraphStyle("small", parent=base, fontSize=7.5, leading=9.5, spaceAfter=2),
        "cell": ParagraphStyle("cell", parent=base, fontSize=7.2, leading=8.6, spaceAfter=0),
        "cellb": ParagraphStyle("cellb", parent=base, fontName=FONT_BOLD, fontSize=7.2,
                                leading=8.6, spaceAfter=0),
        "cellbr": ParagraphStyle("cellbr", parent=base, fontName=FONT_BOLD, fontSize=7.2,
                                 leading=8.6, spaceAfter=0, alignment=TA_RIGHT),
        "cellhr": ParagraphStyle("cellhr", parent=base, fontName=FONT_BOLD, fontSize=6.4,
                                 leading=7.6, spaceAfter=0, alignment=TA_RIGHT),
        "cellh": ParagraphStyle("cellh", parent=base, fontName=FONT_BOLD, fontSize=6.4,
                                leading=7.6, spaceAfter=0),
        "mono": ParagraphStyle("mono", parent=base, fontName=FONT_MONO, fontSize=6.8,
                               leading=8.4, spaceAfter=0),
        "monobig": ParagraphStyle("monobig", parent=base, fontName=FONT_MONO, fontSize=8.5,
                                  leading=11, spaceAfter=0),
        "h1": ParagraphStyle("h1", parent=base, fontName=FONT_BOLD, fontSize=15, leading=19,
                             spaceBefore=2, spaceAfter=8),
        "h2": ParagraphStyle("h2", parent=base, fontName=FONT_BOLD, fontSize=11, leading=14,
                             spaceBefore=8, spaceAfter=4),
        "caption": ParagraphStyle("caption", parent=base, fontSize=8, leading=10,
                                  spaceBefore=2, spaceAfter=8),
        "title": ParagraphStyle("title", parent=base, fontName=FONT_BOLD, fontSize=24,
                                leading=30, alignment=TA_CENTER, spaceAfter=10),
        "subtitle": ParagraphStyle("subtitle", parent=base, fontSize=13, leading=17,
                                   alignment=TA_CENTER, spaceAfter=6),
        "banner": ParagraphStyle("banner", parent=base, fontName=FONT_BOLD, fontSize=16,
                                 leading=21, alignment=TA_CENTER,
                                 textColor=colors.HexColor("#B22222"), spaceBefore=10,
                                 spaceAfter=10),
    }


_EPOCH_2000 = pd.Timestamp("2000-01-01T00:00:00Z")


def _pdf_date(ts: pd.Timestamp | None) -> str:
    ts = ts if ts is not None else _EPOCH_2000
    return ts.strftime("D:%Y%m%d%H%M%S+00'00'")


class _Canvas(Canvas):
    """Canvas that numbers pages "page i of n", draws the running header and fixes the dates."""

    def __init__(self, *args, header: str = "", pdf_date: str = "", **kwargs):
        super().__init__(*args, **kwargs)
        self._pages: list[dict] = []
        self._header = header
        self.setDateFormatter(lambda *_: pdf_date)

    def showPage(self):
        self._pages.append(dict(self.__dict__))
        self._startPage()

    def save(self):
        n = len(self._pages)
        for i, state in enumerate(self._pages, start=1):
            self.__dict__.update(state)
            self._decorate(i, n)
            Canvas.showPage(self)
        Canvas.save(self)

    def _decorate(self, page: int, pages: int) -> None:
        w, h = self._pagesize
        self.saveState()
        self.setFont(FONT, 7)
        self.setFillColor(colors.HexColor("#555555"))
        self.setStrokeColor(colors.HexColor("#BBBBBB"))
        self.setLineWidth(0.4)
        if page > 1:
            self.drawString(MARGIN_X, h - 12 * mm, self._header)
            self.line(MARGIN_X, h - 13.2 * mm, w - MARGIN_X, h - 13.2 * mm)
        self.line(MARGIN_X, 12.5 * mm, w - MARGIN_X, 12.5 * mm)
        self.drawString(MARGIN_X, 9 * mm, "trackwear route report")
        self.drawRightString(w - MARGIN_X, 9 * mm, f"page {page} of {pages}")
        self.restoreState()


class _Doc(BaseDocTemplate):
    """Adds a PDF outline entry for every h1 / h2 heading."""

    def afterFlowable(self, flowable):
        if isinstance(flowable, Paragraph) and flowable.style.name in ("h1", "h2"):
            text = flowable.getPlainText()
            key = f"h{len(self._keys)}"
            self._keys.append(key)
            self.canv.bookmarkPage(key)
            self.canv.addOutlineEntry(text, key, level=0 if flowable.style.name == "h1" else 1,
                                      closed=False)


@contextlib.contextmanager
def _invariant(epoch: int):
    """reportlab's invariant mode with its time stamp (dates, document id) at ``epoch`` [s].

    reportlab reads SOURCE_DATE_EPOCH for that time stamp; it is set for the build and
    restored afterwards, so a caller's own value cannot change the report's bytes.
    """
    old = rl_config.invariant
    old_env = os.environ.get("SOURCE_DATE_EPOCH")
    rl_config.invariant = 1
    os.environ["SOURCE_DATE_EPOCH"] = str(int(epoch))
    try:
        yield
    finally:
        rl_config.invariant = old
        if old_env is None:
            os.environ.pop("SOURCE_DATE_EPOCH", None)
        else:
            os.environ["SOURCE_DATE_EPOCH"] = old_env


# --- flowables -----------------------------------------------------------------------------

class _Builder:
    """Assembles the flowables of one report."""

    def __init__(self, info: rd.RunInfo, data: rd.RouteData | None, summary: RouteSummary,
                 horizon: int | None):
        self.info = info
        self.data = data
        self.summary = summary
        self.st = _styles()
        self.horizon = horizon
        self.story: list = []
        self._fig = 0
        self._tab = 0

    # helpers
    def p(self, text: str, style: str = "body"):
        self.story.append(Paragraph(text, self.st[style]))

    def h1(self, text: str):
        self.story.append(Paragraph(escape(text), self.st["h1"]))

    def h2(self, text: str):
        self.story.append(CondPageBreak(60 * mm))
        self.story.append(Paragraph(escape(text), self.st["h2"]))

    def cell(self, text, bold: bool = False):
        return Paragraph(escape(str(text)), self.st["cellb" if bold else "cell"])

    def table(self, rows, widths, header_rows: int = 1, align_right_from: int | None = 1,
              extra=(), zebra: bool = True, left_cols=()):
        if align_right_from is not None:  # header cells over right-aligned columns align right
            right = {"cellb": "cellbr", "cellh": "cellhr"}
            for r in range(header_rows):
                for c in range(align_right_from, len(rows[r])):
                    cell = rows[r][c]
                    if c in left_cols:
                        continue
                    if isinstance(cell, Paragraph) and cell.style.name in right:
                        rows[r][c] = Paragraph(cell.text, self.st[right[cell.style.name]])
                    elif isinstance(cell, Paragraph) and cell.style.name.startswith("cellh-"):
                        rows[r][c] = Paragraph(cell.text, ParagraphStyle(
                            cell.style.name + "r", parent=cell.style, alignment=TA_RIGHT))
        t = Table(rows, colWidths=widths, repeatRows=header_rows, hAlign="LEFT")
        style = [
            ("FONTNAME", (0, 0), (-1, -1), FONT),
            ("FONTSIZE", (0, 0), (-1, -1), 7.2),
            ("LEADING", (0, 0), (-1, -1), 8.6),
            ("LINEABOVE", (0, 0), (-1, 0), 0.6, colors.black),
            ("LINEBELOW", (0, -1), (-1, -1), 0.6, colors.black),
            ("VALIGN", (0, 0), (-1, -1), "MIDDLE"),
            ("TOPPADDING", (0, 0), (-1, -1), 1.6),
            ("BOTTOMPADDING", (0, 0), (-1, -1), 1.6),
            ("LEFTPADDING", (0, 0), (-1, -1), 3),
            ("RIGHTPADDING", (0, 0), (-1, -1), 3),
        ]
        if header_rows:
            style += [
                ("FONTNAME", (0, 0), (-1, header_rows - 1), FONT_BOLD),
                ("BACKGROUND", (0, 0), (-1, header_rows - 1), colors.HexColor("#E4E8EE")),
                ("LINEBELOW", (0, header_rows - 1), (-1, header_rows - 1), 0.6, colors.black)]
        if align_right_from is not None:
            style.append(("ALIGN", (align_right_from, header_rows), (-1, -1), "RIGHT"))
            style += [("ALIGN", (c, header_rows), (c, -1), "LEFT") for c in left_cols]
        if zebra:
            for r in range(header_rows, len(rows)):
                if (r - header_rows) % 2 == 1:
                    style.append(("BACKGROUND", (0, r), (-1, r), colors.HexColor("#F5F6F8")))
        style.extend(extra)
        t.setStyle(TableStyle(style))
        return t

    def head_cell(self, strategy: str, width: float):
        """Header cell of a strategy column ``width`` [pt] wide: the label broken between
        words, in a font small enough (down to 5.5 pt) for its longest word."""
        words = rd.label(strategy).split(" ")
        widest = max(pdfmetrics.stringWidth(w, FONT_BOLD, 1.0) for w in words)
        size = max(5.5, min(6.4, (width - 7.0) / widest))
        style = ParagraphStyle(f"cellh-{size:.2f}", parent=self.st["cellh"], fontSize=size,
                               leading=size * 1.2)
        return Paragraph("<br/>".join(escape(w) for w in words), style)

    def numbered_table(self, title: str, table, note: str | None = None, number: str = ""):
        head = f"Table {number}: {title}"
        parts = [Paragraph(escape(head), self.st["h2"]), table]
        if note:
            parts.append(Paragraph(note, self.st["small"]))
        parts.append(Spacer(1, 4 * mm))
        self.story.append(CondPageBreak(45 * mm))
        self.story.append(KeepTogether(parts) if len(table._cellvalues) < 30 else parts[0])
        if len(table._cellvalues) >= 30:
            self.story.extend(parts[1:])

    def figure(self, png_size, caption: str):
        png, (w_in, h_in) = png_size
        self._fig += 1
        width = TEXT_WIDTH
        height = width * h_in / w_in
        img = Image(io.BytesIO(png), width=width, height=height)
        self.story.append(KeepTogether([
            img, Paragraph(f"<b>Figure {self._fig}:</b> {caption}", self.st["caption"])]))

    # pages
    def cover(self):
        i = self.info
        self.story.append(Spacer(1, 28 * mm))
        self.p("Pavement damage and ride comfort", "title")
        self.p("Route report", "subtitle")
        self.p(escape(i.route_title), "subtitle")
        if not i.succeeded:
            word = "RUN FAILED" if i.status == "failed" else f"RUN NOT COMPLETE ({i.status})"
            self.p(escape(word + ": this report shows no results"), "banner")
        self.story.append(Spacer(1, 10 * mm))
        rows = [["Route", i.route], ["Run", i.run_id], ["Status", i.status],
                ["Run started (UTC)", _human(i.started_at)],
                ["Run finished (UTC)", _human(i.finished_at)],
                ["Package version", i.package_version or "(not recorded)"]]
        if self.data is not None:
            rows += [["Strategies", ", ".join(rd.label(s) for s in self.data.strategies)],
                     ["Horizons", ", ".join(f"{h} years" for h in self.data.horizons)]]
        rows = [[self.cell(a, True), self.cell(b)] for a, b in rows]
        self.story.append(self.table(rows, [42 * mm, TEXT_WIDTH - 42 * mm], header_rows=0,
                                     align_right_from=None, zebra=False,
                                     extra=[("LINEBELOW", (0, 0), (-1, -1), 0.25,
                                             colors.HexColor("#BBBBBB"))]))
        self.story.append(Spacer(1, 10 * mm))
        if self.data is not None:
            self.p("<b>Contents</b>")
            for s in SECTIONS:
                self.p(escape(s), "small")
        self.story.append(Spacer(1, 8 * mm))
        self.p("Built from the run's Parquet datasets only (nothing is simulated for the "
               "report); the same datasets give the same file.", "small")
        self.story.append(NextPageTemplate("body"))
        self.story.append(PageBreak())

    def failed(self):
        i = self.info
        title = "Run failed" if i.status == "failed" else f"Run not complete (status {i.status})"
        self.h1(title)
        self.p(f"Run <b>{escape(i.run_id)}</b> of route <b>{escape(i.route)}</b> has status "
               f"<b>{escape(i.status)}</b>. This report therefore shows no results: no "
               "deformation, comfort or load figures are carried over from earlier runs.")
        self.h2("Error")
        err = i.error or "(no error message was recorded)"
        self.story.append(Paragraph(escape(err).replace("\n", "<br/>"), self.st["monobig"]))
        self.story.append(Spacer(1, 6 * mm))
        self.p("Fix the cause and re-run the assessment; the report of the next succeeded run "
               "replaces this one as the route's latest.")
        self.story.append(Spacer(1, 4 * mm))
        self.provenance(heading="Provenance of the failed run", level="h2")

    def summary_page(self):
        d, s = self.data, self.summary
        H = d.longest
        self.h1(SECTIONS[0])
        self.p(f"Route <b>{escape(d.info.route_title)}</b> ({escape(d.info.route)}), run "
               f"<b>{escape(d.info.run_id)}</b>, finished {_human(d.info.finished_at)} UTC, "
               f"trackwear {escape(d.info.package_version)}. Deformation is the route's worst "
               f"segment; comfort is the lead car; 'vs passive' is the reduction "
               f"100 (1 - x / passive), positive = better than passive.")
        rec = s.recommended
        rk = d.ranks.set_index("strategy")
        road_red = s.delta_p_reduction_pct[rec["road"]][H]
        comf_red = s.a_w_reduction_pct[rec["comfort"]]
        rows = [["Criterion", "Recommended strategy", "Basis"],
                ["Road", rd.label(rec["road"]),
                 f"worst-segment delta_p at {H} years {f_mm(s.recommendation_basis['road'])} mm "
                 f"({f_pct(road_red, rec['road'] == 'passive')} vs passive)"],
                ["Comfort", rd.label(rec["comfort"]),
                 f"lead-car floor a_w {f_aw(s.recommendation_basis['comfort'])} m/s² "
                 f"({f_pct(comf_red, rec['comfort'] == 'passive')} vs passive)"],
                ["Both", rd.label(rec["both"]),
                 f"mean rank {s.recommendation_basis['both']:g} (road rank "
                 f"{rk.loc[rec['both'], 'road_rank']:g}, comfort rank "
                 f"{rk.loc[rec['both'], 'comfort_rank']:g} of {len(rk)})"]]
        rows = [[self.cell(c, r == 0 or j == 1) for j, c in enumerate(row)]
                for r, row in enumerate(rows)]
        self.story.append(self.table(rows, [20 * mm, 36 * mm, TEXT_WIDTH - 56 * mm],
                                     align_right_from=None, zebra=False))
        self.p("Rule: road = least worst-segment delta_p at the longest horizon; comfort = least "
               "lead-car floor a_w; both = best mean of the two ranks (ties: better road rank, "
               "then strategy order).", "small")
        self.story.append(Spacer(1, 2 * mm))
        head = ["Strategy"] + [f"delta_p {h} y [mm] (vs passive)" for h in d.horizons]
        rows = [[self.cell(c, True) for c in head]]
        for st in d.strategies:
            ref = st == "passive"
            rows.append([rd.label(st)] + [
                f"{f_mm(s.delta_p_mm[st][h])} ({_vs(s.delta_p_reduction_pct[st][h], ref)})"
                for h in d.horizons])
        nh = len(d.horizons)
        self.p("<b>Permanent deformation of the worst segment</b>")
        self.story.append(self.table(rows, [40 * mm] + [(TEXT_WIDTH - 40 * mm) / nh] * nh))
        self.story.append(Spacer(1, 3 * mm))
        self.p("<b>Passenger comfort, lead car</b>")
        rows = [[self.cell(c, True) for c in ("Strategy", "Floor a_w [m/s²] (vs passive)",
                                              "Seat a_w [m/s²]", "L_aw [dB]",
                                              "Comfort reaction (Table 1)")]]
        for st in d.strategies:
            rows.append([rd.label(st),
                         f"{f_aw(s.a_w_m_s2[st])} ({_vs(s.a_w_reduction_pct[st], st == 'passive')})",
                         f_aw(s.seat_a_w_m_s2[st]), f_db(s.l_aw_db[st]),
                         self.cell("; ".join(s.reactions[st]))])
        self.story.append(self.table(rows, [40 * mm, 36 * mm, 22 * mm, 20 * mm,
                                            TEXT_WIDTH - 118 * mm],
                                     left_cols=(4,)))
        self.story.append(Spacer(1, 3 * mm))
        self.p("<b>Rut intervention levels</b>")
        n_seg = len(d.segments)
        for st in dict.fromkeys([rec["road"], "passive"]):
            if st not in d.strategies:
                continue
            parts = []
            for level in rd.RUT_LEVELS_MM:
                hits = [i for i in d.interventions if i.strategy == st and i.level_mm == level
                        and i.within_horizon]
                first = s.first_reach[st][level]
                if first:
                    parts.append(f"{len(hits)} of {n_seg} segments reach {level:g} mm within "
                                 f"{H} years (first {first[0]}, year {first[1]:.1f})")
                else:
                    parts.append(f"no segment reaches {level:g} mm within {H} years")
            self.p(f"Under {escape(rd.label(st))}: " + "; ".join(parts) + ".", "small")
        if s.flagged_segments:
            bad = int((~d.damage["valid"].astype(bool)).sum())
            self.p(f"<b>Validity:</b> {bad} of {len(d.damage)} segment results (segment x "
                   f"strategy x horizon) lie outside the deformation law's calibrated range, on "
                   f"segments {', '.join(s.flagged_segments)}: see section 4.", "small")
        self.story.append(PageBreak())

    def tables(self):
        d = self.data
        self.h1(SECTIONS[1])
        cf = d.comfort
        # Table 4
        rows = [[self.cell(c, True) for c in ("Control strategy", "a_w [m/s²]",
                                              "eVDV [m/s^1.75]", "a_w vs passive",
                                              "Crest factor (max)")]]
        for r in cf.itertuples():
            rows.append([rd.label(r.strategy), f_aw(r.a_w_m_s2), f_evdv(r.evdv),
                         f_pct(r.a_w_reduction_pct, r.strategy == "passive"),
                         f"{r.crest_max:.2f}"])
        w = TEXT_WIDTH
        self.numbered_table(
            "Estimated vibration dose value, lead car floor (paper Table 4 layout)",
            self.table(rows, [0.34 * w, 0.15 * w, 0.17 * w, 0.17 * w, 0.17 * w]),
            note="a_w: Wk-weighted rms floor acceleration from the 1/3-octave bands 0.45-14 Hz "
                 "(eq 3); eVDV = 1.4 a_w T^(1/4), T = 8 h (eq 2). eVDV is the right dose "
                 "measure while the crest factor stays below 9 (ISO 2631-1, 6.2.1).",
            number="4")
        # Table 6
        rows = [[self.cell(c, True) for c in ("Control strategy",
                                              "Weighted rms acceleration of the seat [m/s²]",
                                              "L_aw [dB]", "Seat a_w vs passive",
                                              "Comfort reaction")]]
        for r in cf.itertuples():
            rows.append([rd.label(r.strategy), f_aw(r.seat_a_w), f_db(r.l_aw_db),
                         f_pct(r.seat_reduction_pct, r.strategy == "passive"),
                         self.cell("; ".join(r.reactions))])
        self.numbered_table(
            "Ride comfort evaluation, lead car (paper Table 6 layout)",
            self.table(rows, [0.27 * w, 0.2 * w, 0.13 * w, 0.15 * w, 0.25 * w],
                       left_cols=(4,)),
            note="Seat = floor / 1.4 (paper section 2.2); L_aw = 20 log10(a_seat / 1e-6) (eq 4); "
                 "reactions of Table 1 (ISO 2631-1 Annex C; the bands overlap).", number="6")
        # Table 7
        names = [("car1.axle1.right", "Right front tyre"), ("car1.axle1.left", "Left front tyre"),
                 ("car1.axle2.right", "Right rear tyre"), ("car1.axle2.left", "Left rear tyre")]
        t7 = d.table7.set_index(["strategy", "wheel"])
        rows = [[self.cell(c, True) for c in ["Control strategy"] +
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
        self.numbered_table(
            "Root mean square tyre dynamic load, lead car (paper Table 7 layout)",
            self.table(rows, [0.24 * w] + [0.19 * w] * 4),
            note="Route rms over all segments, sqrt of the length-weighted mean of the segments' "
                 "mean squares; in brackets the reduction against passive, 100 (1 - x / passive). "
                 "Front = axle 1, rear = axle 2 of car 1.", number="7")
        # Table 9
        rows = [[self.cell(c, True) for c in ("Year / (passes)", "Control strategy",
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
        self.numbered_table(
            "Pavement permanent deformation, worst segment of the route (paper Table 9 layout)",
            self.table(rows, [0.22 * w, 0.27 * w, 0.13 * w, 0.2 * w, 0.18 * w],
                       align_right_from=3, extra=extra, zebra=False),
            note="eq 8 with strain hardening over axles and service patterns; passes are train "
                 "passes over the horizon.", number="9")
        # per segment
        S = d.strategies
        dmg = d.damage.set_index(["segment_id", "horizon_years", "strategy"])
        fixed = 15.5 * mm + 16 * mm + 10 * mm
        col = (w - fixed) / len(S)
        rows = [[self.cell(c, True) for c in ["Segment", "Chainage [m]", "Year"]] +
                [self.head_cell(s, col) for s in S]]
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
        self.numbered_table(
            "Permanent deformation per segment and horizon [mm]",
            self.table(rows, [15.5 * mm, 16 * mm, 10 * mm] + [col] * len(S),
                       align_right_from=2, extra=extra, zebra=False),
            note="* outside the deformation law's calibrated range (stress 20-150 kPa, "
                 "deformation 1-21 mm): an extrapolation, see section 4.", number="9b")
        self.story.append(PageBreak())

    def figures(self):
        d = self.data
        H = self.horizon or d.longest
        road = d.recommended["road"]
        self.h1(SECTIONS[2])
        self.figure(figures.render(figures.deformation_years, d),
                    "Permanent deformation of the route's worst segment against years in "
                    "service, per strategy: delta_p(N) = delta_p(N_H) (N / N_H)^b from the "
                    f"longest horizon H = {d.longest} years (b = {d.exponent:g}, "
                    f"{f_passes(d.annual_passes)} first-year passes, growth "
                    f"{100 * d.annual_growth:g} %/year); markers are the dataset's horizons; "
                    "lines at the 10 mm and 20 mm rut intervention levels.")
        if len(d.segments) <= figures.MAX_ANNOTATED_SEGMENTS:
            where = (f"Above each segment: the year it reaches each level under "
                     f"{escape(rd.label(road))} (the road recommendation); '~' marks a year "
                     "beyond the run's horizons. Table 10 gives the years for every strategy.")
        else:
            where = "Table 10 gives the year each segment reaches each level, per strategy."
        self.figure(figures.render(figures.deformation_chainage, d, H, road),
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
            rows = [[self.cell("Strategy", True)] + [self.cell(x, True) for x in segs]]
            for st in d.strategies:
                row = [rd.label(st)]
                for x in segs:
                    a = iv.get((st, x, rd.RUT_LEVELS_MM[0]))
                    b = iv.get((st, x, rd.RUT_LEVELS_MM[1]))
                    row.append(f"{_year_cell(a)} / {_year_cell(b)}")
                rows.append(row)
            part = "" if len(chunks) == 1 else f" ({segs[0]}-{segs[-1]})"
            last = n == len(chunks) - 1
            self.numbered_table(
                "Year each segment reaches the 10 mm / 20 mm rut intervention levels" + part,
                self.table(rows, [36 * mm] + [(w - 36 * mm) / SEGMENTS_PER_TABLE] * len(segs)),
                note=(f"Years in service (from the start date {start}), 10 mm / 20 mm, from the "
                      f"longest horizon ({d.longest} years) by the N^b growth of Figure 1; '~' "
                      f"marks a year beyond that horizon (extrapolated); 'never' = never within "
                      f"{rd.MAX_YEARS} years.") if last else None, number="10")
        self.figure(figures.render(figures.wheel_loads, d),
                    "Route rms dynamic tyre load of every wheel (car, axle, L/R), per strategy: "
                    "sqrt of the length-weighted mean of the segments' mean squares.")
        if not d.spectra.empty:
            self.figure(figures.render(figures.spectra, d),
                        "Unweighted 1/3-octave band rms of the lead car's floor acceleration per "
                        "strategy at the front and rear aisle (the paper's Fig. 17; paper test: "
                        "peaks at 1.76 Hz front and 2.16 Hz rear).")
        else:
            self.p("The run has no spectra rows: the floor acceleration spectrum is not shown.")
        if not d.trajectories.empty:
            self.figure(figures.render(figures.speed_profiles, d),
                        "Train speed along the route per service pattern from the SUMO sample "
                        "trips that drive the vehicle simulation.")
        else:
            self.p("The run has no trajectories rows: the speed profile is not shown.")
        self.story.append(PageBreak())

    def methods(self):
        d = self.data
        self.h1(SECTIONS[3])
        self.h2("Aggregation")
        for rule in d.rules():
            self.p("• " + escape(rule), "small")
        self.h2("Models and their sources")
        rows = [[self.cell("Quantity", True), self.cell("Model, source and range", True)]]
        rows += [[self.cell(a, True), self.cell(b)] for a, b in MODEL_SOURCES]
        self.story.append(self.table(rows, [32 * mm, TEXT_WIDTH - 32 * mm],
                                     align_right_from=None))
        self.story.append(Spacer(1, 2 * mm))
        pav = d.info.parameters.get("pavement") or {}
        if pav:
            self.p("<b>Pavement coefficients of this run</b> (run parameters): " + escape(
                ", ".join(f"{k} = {_short(v)}" for k, v in pav.items())), "small")
        self.h2("Validity limits")
        for lim in VALIDITY_LIMITS:
            self.p("• " + escape(lim), "small")
        crest = d.comfort[d.comfort["crest_max"] > 9.0]
        if not crest.empty:
            self.p("• Crest factor above 9 for " + escape(", ".join(
                rd.label(s) for s in crest["strategy"])) + ": eVDV understates the dose; use "
                "the VDV of the comfort dataset.", "small")
        for note in d.notes:
            self.p("• " + escape(note), "small")
        self.h2("Flagged segments")
        bad = d.damage[~d.damage["valid"].astype(bool)]
        if bad.empty:
            self.p("No segment result lies outside the deformation law's calibrated range.",
                   "small")
        else:
            rows = [[self.cell(c, True) for c in ("Segment", "Chainage [m]",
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
            self.story.append(self.table(rows, [18 * mm, 24 * mm, 30 * mm, 28 * mm, 30 * mm,
                                                TEXT_WIDTH - 130 * mm]))
            self.p("A result is flagged when a load block's stress or the deformation lies "
                   "outside the calibrated range (the damage dataset's 'valid' column).",
                   "small")
        self.story.append(PageBreak())

    def provenance(self, heading: str | None = None, level: str = "h1"):
        i = self.info
        (self.h1 if level == "h1" else self.h2)(heading or SECTIONS[4])
        rows = [["Route", i.route], ["Run id", i.run_id], ["Status", i.status],
                ["Started (UTC)", _human(i.started_at)], ["Finished (UTC)", _human(i.finished_at)],
                ["trackwear of the run", i.package_version or "(not recorded)"],
                ["Report built with", _versions()]]
        rows = [[self.cell(a, True), self.cell(b)] for a, b in rows]
        self.story.append(self.table(rows, [40 * mm, TEXT_WIDTH - 40 * mm], header_rows=0,
                                     align_right_from=None, zebra=False))
        self.h2("Input hashes (sha256)")
        if i.input_hashes:
            rows = [[self.cell("Input file", True), self.cell("sha256", True)]]
            for k in sorted(i.input_hashes):
                rows.append([self.cell(k), Paragraph(escape(str(i.input_hashes[k])),
                                                     self.st["mono"])])
            self.story.append(self.table(rows, [TEXT_WIDTH - 98 * mm, 98 * mm],
                                         align_right_from=None))
        else:
            self.p("The run recorded no input hashes.", "small")
        self.h2("Parameters")
        if i.parameters:
            rows = [[self.cell("Parameter", True), self.cell("Value (JSON)", True)]]
            for k in sorted(i.parameters):
                v = json.dumps(i.parameters[k], sort_keys=True, separators=(", ", ": "))
                rows.append([self.cell(k), Paragraph(escape(v), self.st["mono"])])
            self.story.append(self.table(rows, [38 * mm, TEXT_WIDTH - 38 * mm],
                                         align_right_from=None))
        else:
            self.p("The run recorded no parameters.", "small")
        if self.data is not None:
            self.h2("Datasets read")
            rows = [[self.cell(c, True) for c in ("Dataset", "Rows", "Partition")]]
            for name in rd.REQUIRED_DATASETS + rd.OPTIONAL_DATASETS:
                part = f"datasets/{name}/route={i.route}/run_id={i.run_id}"
                rows.append([name, str(self.data.row_counts.get(name, 0)), self.cell(part)])
            self.story.append(self.table(rows, [28 * mm, 18 * mm, TEXT_WIDTH - 46 * mm],
                                         left_cols=(2,)))


def _vs(x: float, reference: bool) -> str:
    return "ref." if reference else f_pct(x)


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


def _human(ts: pd.Timestamp | None) -> str:
    return "(not recorded)" if ts is None else ts.strftime("%Y-%m-%d %H:%M:%S")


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


def render_pdf(info: rd.RunInfo, data: rd.RouteData | None, horizon: int | None = None) -> bytes:
    """The report's PDF bytes for a decoded run (``data`` None for a run that did not succeed)."""
    _register_fonts()
    summary = _summary(info, data)
    b = _Builder(info, data, summary, horizon)
    b.cover()
    if data is None:
        b.failed()
    else:
        b.summary_page()
        b.tables()
        b.figures()
        b.methods()
        b.provenance()
    buf = io.BytesIO()
    title = f"trackwear route report: {info.route}, run {info.run_id}"
    stamp = info.finished_at if info.finished_at is not None else _EPOCH_2000
    with _invariant(int(stamp.timestamp())):
        doc = _Doc(buf, pagesize=PAGE, leftMargin=MARGIN_X, rightMargin=MARGIN_X,
                   topMargin=MARGIN_TOP, bottomMargin=MARGIN_BOTTOM, title=title,
                   author="trackwear", subject=f"Pavement damage and ride comfort of route "
                   f"{info.route_title} ({info.status})",
                   creator=f"trackwear {info.package_version}".strip(),
                   producer=f"ReportLab {reportlab.Version}",
                   keywords="pavement, rutting, ride comfort, semi-active suspension",
                   invariant=1, pageCompression=1, initialFontName=FONT, initialFontSize=9,
                   lang="en")
        doc._keys = []
        frame = Frame(MARGIN_X, MARGIN_BOTTOM, TEXT_WIDTH, PAGE[1] - MARGIN_TOP - MARGIN_BOTTOM,
                      id="body", leftPadding=0, rightPadding=0, topPadding=0, bottomPadding=0)
        doc.addPageTemplates([PageTemplate(id="cover", frames=[frame]),
                              PageTemplate(id="body", frames=[frame])])
        header = f"{info.route_title} ({info.route}) - run {info.run_id}"

        def maker(*args, **kwargs):
            return _Canvas(*args, header=header, pdf_date=_pdf_date(info.finished_at), **kwargs)

        doc.build(b.story, canvasmaker=maker)
    return buf.getvalue()


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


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
    info, data = _load(out_dir, route, run_id)
    if data is not None and horizon is not None and int(horizon) not in data.horizons:
        raise ValueError(f"horizon must be one of the run's horizons {data.horizons} [years]; "
                         f"got {horizon!r}")
    pdf = render_pdf(info, data, None if horizon is None else int(horizon))
    path = report_path(out_dir, info.route, info.run_id)
    _write_atomic(path, pdf)
    return path


# --- command line --------------------------------------------------------------------------

def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``report`` sub-command to a CLI (same as :func:`reports.add_parser`)."""
    import reports

    return reports.add_parser(subparsers)


def run_cli(args) -> int:
    """Build the report for parsed ``args`` and print its path and headline."""
    path = build_report(args.out, args.route, args.run_id, horizon=args.horizon)
    s = summarise(args.out, args.route, Path(path).stem)
    print(f"report: {path} ({path.stat().st_size / 1024:.0f} KiB)")
    if s.succeeded:
        rec = s.recommended
        print(f"recommended: road {rec['road']}, comfort {rec['comfort']}, both {rec['both']}")
    else:
        print(f"run {s.run_id} has status {s.status}: the report shows the error, no results")
    return 0


def main(argv=None) -> int:
    """``python -m reports.route_report OUT --route NAME [--run RUN_ID]``."""
    import reports

    p = argparse.ArgumentParser(prog="trackwear report", description="Write a route report.")
    reports.add_arguments(p)
    args = p.parse_args(argv)
    try:
        return run_cli(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"trackwear report: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
