"""The route report's numbers: computed once from a run's datasets, frozen, read by every section.

:func:`load_run` resolves the run and decodes its datasets (:mod:`reports.route_data`);
:func:`compute_summary` turns them into a :class:`RouteSummary` (the summary page's and the
cover's numbers, also printed by the CLI and checked by the tests); :class:`ReportContext`
carries the run, its data, the summary and the chosen horizon to the report's sections
(:mod:`reports.route_report`), which lay them out and never compute a result of their own.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import pandas as pd

from pipeline import datasets
from reports import route_data as rd

__all__ = ["ReportContext", "RouteSummary", "compute_summary", "load_run", "summarise"]


@dataclass(frozen=True)
class RouteSummary:
    """The numbers on the report's summary page (and its cover), for the CLI and the tests.

    Dictionaries are keyed by strategy name (``"passive"``, ...), then by horizon [years] or
    intervention level. Reductions are 100 (1 - x / x_passive) [%] (positive: better than
    passive). The road recommendation, the route values, the ranking and the first intervention
    years are the headline model's and come only from results inside its calibration (None where
    a result is outside it; ``recommended["road"]`` None with ``no_recommendation`` the reason);
    ``delta_p_mm``, ``worst_segment`` and ``flagged_segments`` are the paper's model (Table 9).
    ``seed_bands`` holds P50 and P95 over the sample trips (seeds) of the headline figures:
    figure (``route_value``, ``a_w_m_s2``, ``seat_a_w_m_s2``, ``l_aw_db``, ``evdv``,
    ``rms_n:<wheel>`` for the Table 7 tyres) -> strategy -> ``{"p50", "p95", "n_seeds"}``, or
    None where there is no per-seed value (a route value outside calibration);
    :mod:`reports.uncertainty` gives the percentile rule.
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
    recommended: dict | None = None           # criterion -> strategy or None
    recommendation_basis: dict | None = None  # road [unit], comfort [m/s^2], both [mean rank]
    no_recommendation: str = ""               # why there is no road recommendation, else ""
    headline_model: str = ""
    headline_distress: str = ""
    headline_unit: str = ""
    route_value: dict | None = None           # strategy -> horizon -> value or None (invalid)
    ranking: tuple[str, ...] = ()             # valid strategies, best first
    outside_calibration: tuple[str, ...] = ()  # strategies whose route value is invalid
    effect_pct: dict | None = None            # strategy -> % vs passive (None: not valid)
    spread: dict | None = None                # strategy -> max - min over seeds (None: n/a)
    indistinguishable: dict | None = None     # strategy -> strategies within the spread
    delta_p_mm: dict | None = None            # paper: strategy -> horizon -> worst-segment
    delta_p_reduction_pct: dict | None = None  # strategy -> horizon -> % vs passive
    worst_segment: dict | None = None         # strategy -> horizon -> segment id
    a_w_m_s2: dict | None = None              # strategy -> lead-car floor a_w
    a_w_reduction_pct: dict | None = None
    seat_a_w_m_s2: dict | None = None
    l_aw_db: dict | None = None
    reactions: dict | None = None             # strategy -> tuple of Table 1 reactions
    first_reach: dict | None = None           # headline: strategy -> level -> (seg, year)
    flagged_segments: tuple[str, ...] = ()
    seed_bands: dict | None = None            # figure -> strategy -> {p50, p95, n_seeds}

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


def compute_summary(info: rd.RunInfo, data: rd.RouteData | None) -> RouteSummary:
    """The summary of a decoded run (``data`` None for a run that did not succeed)."""
    base = dict(route=info.route, run_id=info.run_id, status=info.status,
                route_title=info.route_title, started_at=_iso(info.started_at),
                finished_at=_iso(info.finished_at), package_version=info.package_version,
                error=info.error)
    if data is None:
        return RouteSummary(**base)
    S = data.strategies
    w = data.worst.set_index(["strategy", "horizon_years"])
    cf = data.comfort.set_index("strategy")
    rk = data.ranks.set_index("strategy")
    hd = data.headline
    iv = hd.interventions
    first = {}
    for s in S:
        first[s] = {}
        mine = iv[iv["strategy"] == s]
        for level, g in mine.groupby("level", sort=True):
            hits = g[g["valid"].astype(bool) & g["year"].notna()].sort_values(
                ["year", "segment_id"], kind="stable")
            first[s][float(level)] = ((str(hits["segment_id"].iloc[0]),
                                       float(hits["year"].iloc[0])) if len(hits) else None)
    rv = {}
    for r in hd.route_values.itertuples():
        rv.setdefault(r.strategy, {})[int(r.horizon_years)] = (
            float(r.route_value) if bool(r.valid) else None)
    flagged = data.damage.loc[~data.damage["valid"].astype(bool), "segment_id"]
    order = list(data.segments["segment_id"])
    rec = data.recommended
    best = hd.ranked(rec["road"]) if rec["road"] else None
    return RouteSummary(
        **base,
        strategies=tuple(S), horizons=tuple(data.horizons), recommended=dict(rec),
        recommendation_basis={
            "road": best.route_value if best else None,
            "comfort": float(cf.loc[rec["comfort"], "a_w_m_s2"]),
            "both": float(rk.loc[rec["both"], "mean_rank"]) if rec["both"] else None},
        no_recommendation=hd.no_recommendation, headline_model=hd.model,
        headline_distress=hd.distress, headline_unit=hd.unit, route_value=rv,
        ranking=tuple(r.strategy for r in hd.ranking if r.valid),
        outside_calibration=tuple(r.strategy for r in hd.ranking if not r.valid),
        effect_pct={r.strategy: r.effect_pct for r in hd.ranking},
        spread={r.strategy: r.spread for r in hd.ranking},
        indistinguishable={r.strategy: r.indistinguishable_from for r in hd.ranking},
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
        seed_bands={f: {st: (dict(b) if b else None) for st, b in per.items()}
                    for f, per in data.seed_bands.items()},
    )


def load_run(out_dir, route: str, run_id: str | None = None,
             ) -> tuple[rd.RunInfo, rd.RouteData | None]:
    """The run (None: the latest by finished_at) and its data (None unless it succeeded)."""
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
    info, data = load_run(out_dir, route, run_id)
    return compute_summary(info, data)



@dataclass(frozen=True)
class ReportContext:
    """What the report's sections read: the run, its data, its summary, the figure horizon."""

    info: rd.RunInfo
    data: rd.RouteData | None
    summary: RouteSummary
    horizon: int | None = None
    """Horizon [years] of the per-segment chainage figure; None: the longest."""

    @classmethod
    def of(cls, info: rd.RunInfo, data: rd.RouteData | None,
           horizon: int | None = None) -> ReportContext:
        """The context of a decoded run, its summary computed once."""
        return cls(info, data, compute_summary(info, data), horizon)
