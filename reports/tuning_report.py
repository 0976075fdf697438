"""The tuning report of ``trackwear tune``: the Pareto chart of all laws and passive.

:func:`tuning_section` lays out one tuning run (a :class:`pipeline.tune.TuneResult` or its
``tuning`` dataset rows) into a :class:`reports.layout.Story`: the chart of every evaluated
setting (road objective against comfort objective, surrogate), each law's front, the points
verified on the train model, the table of each law's knee with both models' values, whether
any setting beats passive on both objectives, and the surrogate-versus-train agreement.
:func:`render_pdf` makes the standalone PDF that ``tune`` writes.
"""

from __future__ import annotations

import io
import math
from xml.sax.saxutils import escape

import numpy as np
import pandas as pd

from pipeline.tune import has_role
from reports import figures
from reports import route_data as rd

__all__ = ["pareto_figure", "render_pdf", "tuning_section"]


def _metric_label(metric: str) -> str:
    return "VDV [m/s^1.75]" if metric == "VDV" else "a_w [m/s²]"


def pareto_figure(frame: pd.DataFrame):
    """Figure: every setting's surrogate objectives, each law's front, the train-verified."""
    from matplotlib.lines import Line2D

    laws = rd.order_strategies(frame["law"].unique())
    fig, axes = figures._figure(4.6, 1, 2)
    ax, bx = axes[0]
    metric = str(frame["comfort_metric"].iloc[0])
    ref = frame[(frame["law"] == "passive") & (frame["source"] == "default")]
    for s in laws:
        g = frame[frame["law"] == s]
        st = figures.style(s, laws)
        ax.scatter(g["road_surrogate_n"], g["comfort_surrogate"], s=4, color=st["color"],
                   alpha=0.25, linewidths=0)
        f = g[~g["dominated_in_law"]].sort_values("road_surrogate_n")
        ax.plot(f["road_surrogate_n"], f["comfort_surrogate"], color=st["color"],
                linestyle=st["linestyle"], marker=st["marker"], markersize=2.5,
                label=rd.label(s))
        v = g[g["verified"]]
        bx.scatter(v["road_train_n"], v["comfort_train"], s=14, color=st["color"],
                   marker=st["marker"])
    front = frame[~frame["dominated"]].sort_values("road_surrogate_n")
    ax.plot(front["road_surrogate_n"], front["comfort_surrogate"], color="#F0E442",
            linewidth=4.0, alpha=0.8, zorder=0)
    for a, (x, y) in ((ax, ("road_surrogate_n", "comfort_surrogate")),
                      (bx, ("road_train_n", "comfort_train"))):
        if len(ref) and np.isfinite(ref[x].iloc[0]):
            a.axvline(float(ref[x].iloc[0]), color="black", linewidth=0.6, linestyle=":")
            a.axhline(float(ref[y].iloc[0]), color="black", linewidth=0.6, linestyle=":")
        a.set_xlabel("rms dynamic tyre load [N]")
        a.set_ylabel(_metric_label(metric))
    ax.set_title("Surrogate (lead car's front quarter car)")
    bx.set_title("Train model (verified points)")
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="#F0E442", linewidth=4.0, alpha=0.8))
    labels.append("front of all laws")
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=6.5)
    fig.subplots_adjust(left=0.09, right=0.98, top=0.93, bottom=0.24, wspace=0.28)
    return fig


def _fmt(x, digits: int = 1) -> str:
    return "n/a" if x is None or not math.isfinite(float(x)) else f"{float(x):,.{digits}f}"


def _params_text(row) -> str:
    from models.control import law

    out = []
    for p in law(row["law"]).parameters:
        v = float(row[p])
        out.append(f"{p} {v:.2f}" if p == "u" else f"{p} {v:.3g}")
    return ", ".join(out)


def tuning_section(doc, frame: pd.DataFrame, summary: dict, agreement: dict,
                   timings: dict | None = None, heading: str = "Damper tuning") -> None:
    """Lay out one tuning run into ``doc`` (see the module docstring)."""
    from reportlab.lib.units import mm

    from reports.layout import TEXT_WIDTH

    metric = str(frame["comfort_metric"].iloc[0])
    unit = "m/s^1.75" if metric == "VDV" else "m/s²"
    doc.h1(heading)
    n = len(frame)
    ver = int(frame["verified"].sum())
    doc.p(f"Each law's own parameters were searched for the trade-off between the road "
          f"(rms dynamic tyre load over the distance driven) and the lead car's comfort "
          f"({escape(metric)}), both minimised: {n} settings on the surrogate (the lead car's "
          f"front quarter car over the route's road at the route's SUMO speeds, with the "
          f"route's damper lag and dwell), {ver} of them also on the full train model (every "
          f"law's default, knee and end points). Dotted lines: passive at its default.")
    doc.figure(figures.render(pareto_figure, frame),
               "Pareto chart. Left: every setting on the surrogate (dots), each law's front "
               "(lines) and the front of all laws (yellow band). Right: the verified points on "
               "the train model.")
    beat_s = summary.get("beats_passive_surrogate") or []
    beat_t = summary.get("beats_passive_train") or []
    verdict = ("On the surrogate, " + (", ".join(rd.label(s) for s in beat_s)
                                       if beat_s else "no law") +
               " has a setting better than passive on both objectives. On the train model, "
               + (", ".join(rd.label(s) for s in beat_t) if beat_t else "none of the verified "
                  "settings") + (" beats passive on both." if beat_t else
                                  " beats passive on both."))
    doc.p("<b>" + escape(verdict) + "</b>")
    rows = [[doc.cell(c, True) for c in ("Law", "Knee parameters", "Road surr. [N]",
                                         f"Comfort surr. [{unit}]", "Road train [N]",
                                         f"Comfort train [{unit}]")]]
    for s in rd.order_strategies(frame["law"].unique()):
        g = frame[frame["law"] == s]
        for label, sel in (("default", g["source"] == "default"),
                           ("knee", has_role(g["role"], "knee"))):
            r = g[sel]
            if r.empty:
                continue
            r = r.iloc[0]
            rows.append([doc.cell(f"{rd.label(s)} ({label})"), doc.cell(_params_text(r)),
                         _fmt(r["road_surrogate_n"]), _fmt(r["comfort_surrogate"], 4),
                         _fmt(r["road_train_n"]), _fmt(r["comfort_train"], 4)])
    doc.story.append(doc.table(rows, [34 * mm, TEXT_WIDTH - 126 * mm] + [23 * mm] * 4))
    road, comfort = agreement.get("road", {}), agreement.get("comfort", {})
    doc.p(f"Surrogate against train at every law's default parameters "
          f"({len(agreement.get('strategies', []))} laws): road ranking Spearman rho "
          f"{_fmt(road.get('spearman'), 2)}, pairs ordered alike "
          f"{_fmt(100 * road.get('pairs_alike', math.nan), 0)} %; comfort ranking rho "
          f"{_fmt(comfort.get('spearman'), 2)}, pairs alike "
          f"{_fmt(100 * comfort.get('pairs_alike', math.nan), 0)} %. The snippet "
          f"control_laws.toml beside the dataset holds each law's knee as [[control.laws]].",
          "small")
    if timings:
        doc.p(f"Search: {timings.get('evaluations', n)} evaluations, "
              f"{_fmt(timings.get('surrogate_eval_s'), 2)} s per surrogate evaluation, "
              f"{timings.get('train_runs', ver)} train runs, total "
              f"{_fmt(timings.get('total_s', math.nan) / 60.0, 1)} min on "
              f"{timings.get('workers', 1)} worker(s).", "small")


def render_pdf(result, run_id: str) -> bytes:
    """The standalone tuning PDF of a :class:`pipeline.tune.TuneResult`."""
    import reportlab
    from reportlab.platypus import Frame, PageTemplate

    from reports.layout import (
        MARGIN_BOTTOM,
        MARGIN_TOP,
        MARGIN_X,
        PAGE,
        TEXT_WIDTH,
        OutlinedDoc,
        PageCanvas,
        Story,
        invariant,
        register_fonts,
    )

    register_fonts()
    doc = Story()
    tuning_section(doc, result.points, result.summary, result.agreement, result.timings,
                   heading=f"Damper tuning: route {result.route}, run {run_id}")
    buf = io.BytesIO()
    with invariant(946684800):
        pdf = OutlinedDoc(buf, pagesize=PAGE, leftMargin=MARGIN_X, rightMargin=MARGIN_X,
                          topMargin=MARGIN_TOP, bottomMargin=MARGIN_BOTTOM,
                          title=f"trackwear tuning: {result.route}, run {run_id}",
                          author="trackwear", creator="trackwear tune",
                          producer=f"ReportLab {reportlab.Version}", invariant=1,
                          pageCompression=1)
        pdf._keys = []
        frame = Frame(MARGIN_X, MARGIN_BOTTOM, TEXT_WIDTH, PAGE[1] - MARGIN_TOP - MARGIN_BOTTOM,
                      id="body", leftPadding=0, rightPadding=0, topPadding=0, bottomPadding=0)
        pdf.addPageTemplates([PageTemplate(id="body", frames=[frame])])

        def maker(*args, **kwargs):
            return PageCanvas(*args, header=f"tuning {result.route} - {run_id}", pdf_date="",
                              **kwargs)

        pdf.build(doc.story, canvasmaker=maker)
    return buf.getvalue()
