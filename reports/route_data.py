"""What a route report shows, computed from a run's Parquet datasets only (no simulation).

Every aggregation rule used by the report lives here, once, and :data:`AGGREGATION_RULES` holds
the sentences the report prints about them:

* Comfort (paper Tables 4 and 6) is the lead car's (``car1``) floor points. A value is averaged
  over the sample trips (``seed``) of a pattern, then over the patterns, weighted by their trips
  per year when the run's parameters carry them (``pattern_trips_per_year`` or
  ``pattern_weights``: pattern -> weight), else with equal weights; then over the lead car's
  points. The seat a_w is the floor a_w / 1.4 and L_aw is eq 4 of that seat a_w (not a mean of
  decibels); the Table 1 reactions are those of the seat a_w.
* Tyre dynamic load per wheel (Table 7): the segment rms is averaged over seeds and patterns as
  above; the route value is sqrt(sum_s L_s rms_s^2 / sum_s L_s), L_s the segment length; in N.
* The headline damage model (``parameters["damage"]["headline"]``, default mepdg) and its
  ranking, intervention years, wander comparison and sensitivity: :mod:`reports.headline`.
* The paper's own model (damage rows with ``damage_model == "paper"``, guided), Table 9: the
  route's worst segment (largest delta_p) per strategy and
  horizon; the reduction against passive compares the two worst segments (which may differ).
* P50 and P95 over the sample trips (:mod:`reports.uncertainty`, :func:`seed_bands`): each
  headline figure (the headline route value, the lead car's floor and seat a_w, L_aw, eVDV and
  the Table 7 tyres' rms dynamic load) computed by the rule above from one seed's rows, then
  numpy's linear percentiles over the seeds; the paper's Table 9 has no per-seed values.
* Growth of delta_p with years: for a fixed mix of load levels eq 8 with strain hardening gives
  delta_p(N) = delta_p(N_H) (N / N_H)^b, b the deformation exponent; N(y) = P sum_{k<y} (1+g)^k
  (linear within a year), anchored at the longest horizon H of the run.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from models.comfort import FLOOR_TO_SEAT, comfort_reactions
from models.control import LAWS, STRATEGIES
from models.errors import InputError
from pipeline import datasets
from reports import headline as hl
from reports import uncertainty as unc

LEAD_CAR = "car1"
"""The car whose floor points and wheels the paper's Tables 4, 6 and 7 describe."""

TABLE7_WHEELS = (f"{LEAD_CAR}.axle1.right", f"{LEAD_CAR}.axle1.left",
                 f"{LEAD_CAR}.axle2.right", f"{LEAD_CAR}.axle2.left")
"""The lead car's four tyres of the paper's Table 7: right and left front, right and left rear."""

SEED_FIGURES = ("route_value", "a_w_m_s2", "seat_a_w_m_s2", "l_aw_db", "evdv")
"""The headline figures with a P50 / P95 band besides the tyres' (:func:`tyre_figure`): the
headline model's route value [its unit], the lead car's floor and seat a_w [m/s^2], L_aw [dB]
and eVDV [m/s^1.75]."""

RUT_LEVELS_MM = (10.0, 20.0)
"""Rut intervention levels drawn and solved for [mm]."""

MAX_YEARS = 50
"""Years beyond which an intervention level counts as never reached."""

LABELS = {law.name: law.label for law in LAWS}
"""Printed names of the strategies (:data:`models.control.LAWS` labels)."""

REQUIRED_DATASETS = ("damage", "wheel_loads", "comfort")
OPTIONAL_DATASETS = ("spectra", "trajectories", "traffic", *hl.DATASETS)

AGGREGATION_RULES = (
    "Comfort (Tables 4 and 6) is taken at the lead car's (car1) floor points: each value is "
    "averaged over the sample trips of a service pattern, then over the patterns ({weighting}), "
    "then over the lead car's floor points. Seat a_w = floor a_w / 1.4 (paper section 2.2); "
    "L_aw is eq 4 of the aggregated seat a_w; the comfort reactions (Table 1) are those of the "
    "aggregated seat a_w. The crest factor column is the largest of any trip.",
    "Tyre dynamic load (Table 7) is the lead car's four wheels. Each segment's rms is averaged "
    "over trips and patterns as above; the route value is sqrt(sum L_s rms_s^2 / sum L_s) over "
    "the segments (L_s the segment length), in N; the percentage is 100 (1 - x / passive).",
    "The headline model's route value is the worst segment's 95th-percentile location of its "
    "headline distress at the longest horizon (rankings dataset, all seeds); only results "
    "inside the model's calibration are ranked, shown as numbers or turned into intervention "
    "years; the seed-to-seed spread is max - min of the per-seed route values; two strategies "
    "closer than the larger of their spreads are indistinguishable.",
    "The paper's model: permanent deformation (Table 9) is the route's worst segment (largest delta_p) per strategy "
    "and horizon, with 100 (1 - delta_p / delta_p passive) against passive's worst segment; the "
    "per-segment table gives every segment.",
    "delta_p between and beyond the horizons: for a fixed mix of load levels eq 8 with strain "
    "hardening gives delta_p(N) = delta_p(N_H) (N / N_H)^b with b = {b:g}; cumulative passes "
    "N(y) = P sum_(k<y) (1+g)^k, linear within a year, with P = {p:,} first-year passes and "
    "g = {g:g}; anchored at the longest horizon H = {h} years. Intervention years are solved "
    "from this; a level not reached within {max_years} years is reported as never.",
    "P50 and P95 over the sample trips: each headline figure is also computed from sample trip "
    "k alone (trip k of every service pattern, the datasets' seed column) by the same rule as "
    "its headline number; P50 and P95 are numpy percentiles of those per-trip values with "
    "numpy's default linear interpolation (the p-th percentile of K sorted values lies at "
    "position p/100 (K - 1)). With 3 trips P95 lies 90 % of the way from the middle to the "
    "largest value: an interpolation near the maximum, not a tail estimate; from one trip the "
    "band is not estimable and the single value is shown. The headline route value per trip "
    "is the rankings dataset's (seed >= 0, inside calibration, ranking horizon). The paper's "
    "model (Table 9) has no per-trip values in the datasets (its damage rows pool the trips), "
    "so it has no band.",
    "Recommendation: road = first in the headline model's ranking (valid route values only; none "
    "when every route value is outside calibration); comfort = least lead-car floor a_w; both = "
    "best mean of the two ranks over the strategies with a valid road rank (ties: better road "
    "rank, then the strategy order).",
)


def label(strategy: str) -> str:
    """Printed name of a strategy (the name itself when unknown)."""
    return LABELS.get(strategy, strategy)


def order_strategies(names) -> list[str]:
    """Strategies in the order of :data:`models.control.STRATEGIES`, unknown ones after, sorted."""
    names = list(dict.fromkeys(str(n) for n in names))
    known = [s for s in STRATEGIES if s in names]
    return known + sorted(n for n in names if n not in STRATEGIES)


# --- passes and the growth of delta_p ------------------------------------------------------

def cumulative_passes(years: float | np.ndarray, annual_passes: float,
                      annual_growth: float = 0.0) -> float | np.ndarray:
    """Cumulative passes after ``years``: N(y) = P sum_{k<y} (1 + g)^k, linear within a year.

    Parameters
    ----------
    years : float or array_like
        Time since the start of service [year], >= 0.
    annual_passes : float
        Passes in the first year P [-].
    annual_growth : float
        Annual growth g [-], > -1; year k carries P (1 + g)^k passes.

    Returns
    -------
    float or numpy.ndarray
        Cumulative passes [-]; whole years give the paper's Table 8 for g = 0.
    """
    y = np.asarray(years, dtype=float)
    g = float(annual_growth)
    whole = np.floor(y)
    if g == 0.0:
        out = annual_passes * y
    else:
        q = 1.0 + g
        out = annual_passes * ((q ** whole - 1.0) / g + (y - whole) * q ** whole)
    return float(out) if out.ndim == 0 else out


def years_for_passes(passes: float, annual_passes: float, annual_growth: float = 0.0,
                     max_years: float = MAX_YEARS) -> float | None:
    """Inverse of :func:`cumulative_passes`: the year the cumulative passes reach ``passes``.

    Returns None when they do not within ``max_years``.
    """
    if not (passes >= 0 and math.isfinite(passes)) or annual_passes <= 0:
        return None
    q = 1.0 + float(annual_growth)
    done = 0.0
    for k in range(int(math.ceil(max_years))):
        this_year = annual_passes * q ** k
        if done + this_year >= passes:
            y = k + (passes - done) / this_year
            return y if y <= max_years else None
        done += this_year
    return None


def deformation_at_years(delta_p_h: float, passes_h: float, years, annual_passes: float,
                         annual_growth: float, exponent: float):
    """delta_p(y) = delta_p(N_H) (N(y) / N_H)^b [mm] (eq 8 with strain hardening, fixed mix)."""
    n = cumulative_passes(years, annual_passes, annual_growth)
    return delta_p_h * np.power(np.asarray(n, dtype=float) / passes_h, exponent)


def years_to_level(level_mm: float, delta_p_h: float, passes_h: float, annual_passes: float,
                   annual_growth: float, exponent: float,
                   max_years: float = MAX_YEARS) -> float | None:
    """Year at which delta_p reaches ``level_mm`` [year], or None if not within ``max_years``."""
    if not (delta_p_h > 0 and passes_h > 0 and math.isfinite(delta_p_h)):
        return None
    needed = passes_h * (level_mm / delta_p_h) ** (1.0 / exponent)
    return years_for_passes(needed, annual_passes, annual_growth, max_years)


# --- the run -------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunInfo:
    """The ``runs`` row of one run, decoded."""

    route: str
    run_id: str
    status: str
    started_at: pd.Timestamp | None
    finished_at: pd.Timestamp | None
    package_version: str
    input_hashes: dict
    parameters: dict
    error: str

    @property
    def succeeded(self) -> bool:
        return self.status == "succeeded"

    @property
    def route_title(self) -> str:
        return str(self.parameters.get("route_title") or self.route)


def _ts(value) -> pd.Timestamp | None:
    if value is None or (not isinstance(value, str) and pd.isna(value)):
        return None
    ts = pd.Timestamp(value)
    return ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")


def _json(text, what: str, run_id: str) -> dict:
    if text is None or (not isinstance(text, str) and pd.isna(text)) or text == "":
        return {}
    try:
        out = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"run {run_id!r}: field {what!r} of the runs dataset is not JSON "
                         f"({exc})") from None
    if not isinstance(out, dict):
        raise InputError(f"run {run_id!r}: field {what!r} must be a JSON object, got "
                         f"{type(out).__name__}")
    return out


def list_runs(out_dir) -> pd.DataFrame:
    """All runs of ``OUT/datasets/runs``: route, run_id, status, started_at, finished_at."""
    df = datasets.read(out_dir, "runs")
    if "route" not in df.columns:
        df = df.assign(route=pd.Series(dtype=object), run_id=pd.Series(dtype=object))
    return df


def resolve_run(out_dir, route: str, run_id: str | None = None) -> RunInfo:
    """The runs row of ``route`` / ``run_id`` (None: the latest by finished_at).

    Raises
    ------
    ValueError
        If the route or the run does not exist; the message lists the available ones.
    """
    runs = list_runs(out_dir)
    root = Path(out_dir) / "datasets" / "runs"
    if runs.empty:
        raise InputError(f"route {route!r}: no runs recorded under {root}; available routes: "
                         "(none)")
    if route not in set(runs["route"]):
        avail = ", ".join(sorted(set(runs["route"])))
        raise InputError(f"route {route!r} has no runs under {root}; available routes: {avail}")
    mine = runs[runs["route"] == route].copy()
    mine["_finished"] = pd.to_datetime(mine["finished_at"], utc=True)
    mine["_started"] = pd.to_datetime(mine["started_at"], utc=True)
    if run_id is None:
        mine = mine.sort_values(["_finished", "_started", "run_id"], na_position="first",
                                kind="stable")
        row = mine.iloc[-1]
    else:
        hit = mine[mine["run_id"] == run_id]
        if hit.empty:
            avail = ", ".join(sorted(mine["run_id"]))
            raise InputError(f"run {run_id!r} not found for route {route!r} under {root}; "
                             f"available runs: {avail}")
        row = hit.iloc[-1]
    rid = str(row["run_id"])
    error = row.get("error")
    return RunInfo(
        route=route, run_id=rid, status=str(row["status"]),
        started_at=_ts(row["started_at"]), finished_at=_ts(row["finished_at"]),
        package_version=str(row["package_version"] or ""),
        input_hashes=_json(row["input_hashes"], "input_hashes", rid),
        parameters=_json(row["parameters"], "parameters", rid),
        error="" if error is None or (not isinstance(error, str) and pd.isna(error))
        else str(error),
    )


# --- aggregation ---------------------------------------------------------------------------

def pattern_weights(parameters: Mapping) -> dict[str, float] | None:
    """Pattern -> weight (trips per year) from the run parameters, or None (equal weights)."""
    for key in ("pattern_trips_per_year", "pattern_weights"):
        w = parameters.get(key)
        if isinstance(w, Mapping) and w:
            return {str(k): float(v) for k, v in w.items()}
    return None


def pattern_mean(df: pd.DataFrame, by: Sequence[str], columns: Sequence[str],
                 weights: Mapping[str, float] | None) -> pd.DataFrame:
    """Mean over seeds (and any other rows) within each pattern, then over patterns.

    ``weights`` maps pattern -> weight (renormalised over the patterns present in each group);
    None gives equal weights. Returns one row per ``by`` group.
    """
    by = list(by)
    columns = list(columns)
    per = df.groupby(by + ["pattern"], sort=False)[columns].mean().reset_index()
    if weights is None:
        per["_w"] = 1.0
    else:
        missing = sorted(set(per["pattern"]) - set(weights))
        if missing:
            raise InputError(f"pattern weights of the run have no entry for patterns {missing}; "
                             f"weighted patterns: {sorted(weights)}")
        per["_w"] = per["pattern"].map(weights).astype(float)
    for c in columns:
        per[c] = per[c] * per["_w"]
    tot = per.groupby(by, sort=False)[columns + ["_w"]].sum()
    out = tot[columns].div(tot["_w"], axis=0)
    return out.reset_index()


def _car_of(name: str) -> str:
    return str(name).split(".", 1)[0]


def lead_comfort(cf: pd.DataFrame, weights: Mapping[str, float] | None,
                 ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The comfort rule (Tables 4 and 6) on the lead car's floor rows of the comfort dataset.

    Returns
    -------
    per_point : DataFrame
        strategy, point, a_w_m_s2, evdv: :func:`pattern_mean` over seeds and patterns.
    comfort : DataFrame
        strategy, a_w_m_s2, evdv (means over the points), seat_a_w = a_w / 1.4 [m/s^2] and
        l_aw_db (eq 4 of the seat a_w) [dB].
    """
    per_point = pattern_mean(cf, ["strategy", "point"], ["a_w_m_s2", "evdv"], weights)
    comfort = (per_point.groupby("strategy", sort=False)[["a_w_m_s2", "evdv"]].mean()
               .reset_index())
    comfort["seat_a_w"] = comfort["a_w_m_s2"] / FLOOR_TO_SEAT
    comfort["l_aw_db"] = 20.0 * np.log10(comfort["seat_a_w"] / 1e-6)
    return per_point, comfort


def route_rms(wl: pd.DataFrame, lengths: pd.Series,
              weights: Mapping[str, float] | None) -> pd.DataFrame:
    """The tyre-load rule (Table 7): strategy, wheel, rms_n [N].

    Each segment's rms is :func:`pattern_mean` over seeds and patterns; the route value is
    sqrt(sum_s L_s rms_s^2 / sum_s L_s) over the segments, ``lengths`` segment_id -> L_s [m].
    """
    per_seg = pattern_mean(wl, ["strategy", "wheel", "segment_id"], ["rms_dynamic_load_kn"],
                           weights)
    per_seg["_L"] = per_seg["segment_id"].map(lengths)
    per_seg["_ms"] = per_seg["rms_dynamic_load_kn"] ** 2 * per_seg["_L"]
    tot = per_seg.groupby(["strategy", "wheel"], sort=False)[["_ms", "_L"]].sum()
    return (np.sqrt(tot["_ms"] / tot["_L"]) * 1000.0).rename("rms_n").reset_index()


def tyre_figure(wheel: str) -> str:
    """The :func:`seed_bands` key of a tyre's rms dynamic load, ``rms_n:<wheel>``."""
    return f"rms_n:{wheel}"


def seed_bands(cf: pd.DataFrame, wl: pd.DataFrame, lengths: pd.Series,
               weights: Mapping[str, float] | None, head: hl.HeadlineData,
               strategies: Sequence[str]) -> dict[str, dict[str, dict | None]]:
    """P50 and P95 over the seeds of every headline figure (:mod:`reports.uncertainty`).

    Parameters
    ----------
    cf : DataFrame
        The comfort rows of the lead car's floor points (all seeds).
    wl : DataFrame
        The wheel_loads rows (all seeds).
    lengths : Series
        segment_id -> segment length [m].
    weights : mapping or None
        Pattern weights (:func:`pattern_weights`).
    head : HeadlineData
        The headline model; its ``seed_values`` are the per-seed route values.
    strategies : sequence of str
        The run's strategies, in report order.

    Returns
    -------
    dict
        figure -> strategy -> ``{"p50", "p95", "n_seeds"}`` or None, for the figures of
        :data:`SEED_FIGURES` and then ``tyre_figure(w)`` for w in :data:`TABLE7_WHEELS`. The
        route value of a strategy outside calibration (not ranked) is None, never a number;
        its per-seed values are only those inside calibration.
    """
    values: dict[str, dict[str, list[float] | None]] = {"route_value": {}}
    sv = head.seed_values
    for s in strategies:
        r = head.ranked(s)
        if r is None or not r.valid:
            values["route_value"][s] = None
        elif sv is None:
            values["route_value"][s] = []
        else:
            ok = sv[(sv["strategy"] == s) & sv["valid"].astype(bool)]
            values["route_value"][s] = ok.sort_values("seed")["route_value"].tolist()

    def comfort(rows):
        return lead_comfort(rows, weights)[1].rename(columns={"seat_a_w": "seat_a_w_m_s2"})

    values.update(unc.per_seed(cf, comfort, SEED_FIGURES[1:]))
    tyres = [tyre_figure(w) for w in TABLE7_WHEELS]

    def tyre(rows):
        w = route_rms(rows[rows["wheel"].isin(TABLE7_WHEELS)], lengths, weights)
        wide = w.pivot(index="strategy", columns="wheel", values="rms_n")
        return wide.reindex(columns=list(TABLE7_WHEELS)).rename(columns=tyre_figure).reset_index()

    values.update(unc.per_seed(wl, tyre, tyres))
    return unc.bands(values, strategies)


@dataclass(frozen=True)
class Intervention:
    """Year a segment reaches a rut level under a strategy: ``year`` None means not within
    :data:`MAX_YEARS`; ``within_horizon`` when year <= the longest horizon."""

    strategy: str
    segment_id: str
    level_mm: float
    year: float | None
    within_horizon: bool


@dataclass
class RouteData:
    """Everything a succeeded run's report shows, as frames and plain values."""

    info: RunInfo
    strategies: list[str]
    horizons: list[int]
    segments: pd.DataFrame       # segment_id, chainage_start_m, chainage_end_m, length_m
    comfort: pd.DataFrame        # strategy, a_w, evdv, crest_max, switches_per_s, seat_a_w, l_aw_db, reactions, red
    comfort_points: pd.DataFrame  # strategy, point, a_w (lead car, per point)
    wheels: pd.DataFrame         # strategy, wheel, rms_n (route), every wheel
    table7: pd.DataFrame         # strategy, wheel, rms_n, reduction_pct (lead car's 4 wheels)
    worst: pd.DataFrame          # paper: strategy, horizon_years, segment_id, passes, delta_p_mm
    damage: pd.DataFrame         # the paper's damage rows (damage_model paper, guided)
    interventions: list[Intervention]  # the paper's, by eq 8's N^b growth
    recommended: dict[str, str | None]
    ranks: pd.DataFrame          # strategy, road_value, road_rank, comfort_value, comfort_rank, mean
    spectra: pd.DataFrame        # strategy, point, band_center_hz, band_rms_m_s2 (lead car)
    trajectories: pd.DataFrame
    annual_passes: float
    annual_growth: float
    exponent: float
    weighting: str
    headline: hl.HeadlineData | None = None
    damage_all: pd.DataFrame | None = None  # every damage row of the run
    seed_bands: dict = field(default_factory=dict)  # figure -> strategy -> P50 / P95 band
    notes: list[str] = field(default_factory=list)
    row_counts: dict[str, int] = field(default_factory=dict)

    @property
    def longest(self) -> int:
        return max(self.horizons)

    def rules(self) -> list[str]:
        """The aggregation rules, filled in with this run's values."""
        return [r.format(weighting=self.weighting, b=self.exponent, p=int(round(self.annual_passes)),
                         g=self.annual_growth, h=self.longest, max_years=MAX_YEARS)
                for r in AGGREGATION_RULES]


def _vs_passive(df: pd.DataFrame, value: str, keys: Sequence[str] = ()) -> pd.Series:
    keys = list(keys)
    ref = df[df["strategy"] == "passive"]
    if ref.empty:
        return pd.Series(np.nan, index=df.index)
    if keys:
        base = df[keys].merge(ref[keys + [value]].rename(columns={value: "_ref"}), on=keys,
                              how="left")["_ref"].to_numpy()
    else:
        base = float(ref[value].iloc[0])
    return pd.Series(100.0 * (1.0 - df[value].to_numpy() / base), index=df.index)


def _need(frames: Mapping[str, pd.DataFrame], info: RunInfo) -> None:
    empty = [n for n in REQUIRED_DATASETS if frames[n].empty]
    if empty:
        raise InputError(f"run {info.run_id!r} of route {info.route!r} is marked succeeded but "
                         f"has no rows in datasets: {', '.join(empty)}")


def _headline_hotspots(out_dir, info: RunInfo, damage: pd.DataFrame) -> pd.DataFrame:
    """The run's ``hotspots`` rows of the headline model at its longest horizon, the only ones
    the report shows, filtered as they are read: on an 18 km route with two location models
    and three horizons the dataset has 1.7 million rows, of which the report needs a sixth."""
    import pyarrow.dataset as ds

    model = hl.headline_model(info.parameters, damage)
    years = damage.loc[damage["damage_model"] == model, "horizon_years"]
    if years.empty:  # load_headline says what is missing
        return datasets.read(out_dir, "hotspots", info.route, info.run_id)
    where = (ds.field("damage_model") == model) & (ds.field("horizon_years") == int(years.max()))
    return datasets.read(out_dir, "hotspots", info.route, info.run_id, where=where)


def load_route_data(out_dir, info: RunInfo) -> RouteData:
    """Read a succeeded run's datasets and compute every table and figure input."""
    frames = {n: datasets.read(out_dir, n, info.route, info.run_id)
              for n in REQUIRED_DATASETS + OPTIONAL_DATASETS if n != "hotspots"}
    _need(frames, info)
    params = info.parameters
    notes: list[str] = []
    weights = pattern_weights(params)
    weighting = ("weighted by trips per year from the run parameters" if weights
                 else "equal weights: the run records no trips per pattern")

    dmg_all = _with_models(frames["damage"])
    frames["hotspots"] = _headline_hotspots(out_dir, info, dmg_all)
    strategies = order_strategies(
        list(params.get("strategies") or []) + list(dmg_all["strategy"].unique()))
    strategies = [s for s in strategies if s in set(dmg_all["strategy"])]
    guided = float((params.get("damage") or {}).get("wander_sd_m", 0.0) or 0.0)
    dmg = dmg_all[(dmg_all["damage_model"] == "paper")
                  & np.isclose(dmg_all["wander_sd_m"].astype(float), guided)].copy()
    if dmg.empty:
        raise InputError(f"run {info.run_id!r}: the damage dataset has no rows of the paper's "
                         f"model (damage_model 'paper', wander_sd_m {guided:g}); models: "
                         f"{sorted(set(dmg_all['damage_model']))}")
    horizons = sorted(int(h) for h in dmg["horizon_years"].unique())
    H = horizons[-1]

    seg = (dmg_all.groupby("segment_id", sort=False)[["chainage_start_m", "chainage_end_m"]]
           .first().reset_index().sort_values(["chainage_start_m", "segment_id"], kind="stable")
           .reset_index(drop=True))
    seg["length_m"] = seg["chainage_end_m"] - seg["chainage_start_m"]

    # comfort (lead car floor points)
    cf = frames["comfort"]
    cf = cf[cf["point"].map(_car_of) == LEAD_CAR]
    if cf.empty:
        raise InputError(f"run {info.run_id!r}: the comfort dataset has no {LEAD_CAR} floor "
                         "points (names like car1.front_aisle)")
    per_point, comfort = lead_comfort(cf, weights)
    crest = cf.groupby("strategy", sort=False)["crest_factor"].max()
    comfort["crest_max"] = comfort["strategy"].map(crest)
    if "switches_per_s" in cf:  # runs before the column existed have none
        rate = cf.groupby("strategy", sort=False)["switches_per_s"].mean()
        comfort["switches_per_s"] = comfort["strategy"].map(rate)
    else:
        comfort["switches_per_s"] = np.nan
    comfort["reactions"] = [tuple(comfort_reactions(a)) for a in comfort["seat_a_w"]]
    comfort = _in_order(comfort, strategies)
    comfort["a_w_reduction_pct"] = _vs_passive(comfort, "a_w_m_s2")
    comfort["seat_reduction_pct"] = _vs_passive(comfort, "seat_a_w")
    per_point = _in_order(per_point, strategies, "point")

    # wheel loads
    wl = frames["wheel_loads"]
    lengths = seg.set_index("segment_id")["length_m"]
    unknown = sorted(set(wl["segment_id"]) - set(lengths.index))
    if unknown:
        raise InputError(f"run {info.run_id!r}: wheel_loads name segments {unknown} that the "
                         f"damage dataset does not have; segments: {list(lengths.index)}")
    wheels = _in_order(route_rms(wl, lengths, weights), strategies, "wheel", key=_wheel_key)
    table7 = wheels[wheels["wheel"].isin(TABLE7_WHEELS)].copy()
    table7["reduction_pct"] = _vs_passive(table7, "rms_n", ["wheel"])

    # damage
    dmg["_order"] = dmg["strategy"].map({s: i for i, s in enumerate(strategies)})
    dmg = dmg.sort_values(["_order", "horizon_years", "chainage_start_m"], kind="stable")
    idx = dmg.groupby(["strategy", "horizon_years"], sort=False)["delta_p_mm"].idxmax()
    worst = dmg.loc[idx, ["strategy", "horizon_years", "segment_id", "passes",
                          "delta_p_mm"]].reset_index(drop=True)
    worst["reduction_pct"] = _vs_passive(worst, "delta_p_mm", ["horizon_years"])
    dmg = dmg.drop(columns="_order").reset_index(drop=True)

    # growth of delta_p
    exponent = float(params.get("deformation_exponent", 0.813))
    growth = float(params.get("annual_growth", 0.0) or 0.0)
    at_h = dmg[dmg["horizon_years"] == H]
    passes_h = float(at_h["passes"].max())
    if params.get("annual_passes"):
        annual = float(params["annual_passes"])
        expect = cumulative_passes(H, annual, growth)
        if abs(expect - passes_h) > 0.01 * passes_h:
            notes.append(f"The damage dataset's passes at {H} years ({passes_h:,.0f}) differ from "
                         f"the parameters' annual passes and growth ({expect:,.0f}); the curves "
                         "are anchored at the dataset's passes.")
    else:
        annual = passes_h / cumulative_passes(H, 1.0, growth)
        notes.append(f"The run parameters give no annual_passes; P = {annual:,.0f} is taken "
                     f"from the damage dataset's passes at {H} years.")
    interventions = []
    for r in at_h.itertuples():
        for level in RUT_LEVELS_MM:
            y = years_to_level(level, r.delta_p_mm, r.passes, annual, growth, exponent)
            interventions.append(Intervention(r.strategy, r.segment_id, level, y,
                                              y is not None and y <= H + 1e-9))

    # the headline model; recommendation from its valid ranking only
    head = hl.load_headline({**frames, "damage": dmg_all}, params, strategies, seg)
    road = {r.strategy: r.route_value for r in head.ranking if r.valid}
    comf = comfort.set_index("strategy")["a_w_m_s2"]
    common = [s for s in strategies if s in comf.index]
    ranks = pd.DataFrame({"strategy": common,
                          "road_value": [road.get(s, np.nan) for s in common],
                          "comfort_value": [float(comf[s]) for s in common]})
    ranks["road_rank"] = ranks["road_value"].rank(method="min")  # NaN: outside calibration
    ranks["comfort_rank"] = ranks["comfort_value"].rank(method="min")
    ranks["mean_rank"] = (ranks["road_rank"] + ranks["comfort_rank"]) / 2.0
    ranks["_pos"] = range(len(ranks))

    def best(cols):
        ok = ranks.dropna(subset=cols[:1])
        return None if ok.empty else str(ok.sort_values(cols, kind="stable").iloc[0]["strategy"])

    recommended = {"road": head.best,
                   "comfort": best(["comfort_value", "_pos"]),
                   "both": best(["mean_rank", "road_rank", "_pos"])}
    ranks = ranks.drop(columns="_pos")
    bands = seed_bands(cf, wl, lengths, weights, head, strategies)

    # spectra and trajectories
    sp = frames["spectra"]
    sp = sp[sp["point"].map(_car_of) == LEAD_CAR].copy()
    if not sp.empty:
        sp["_ms"] = sp["band_rms_m_s2"] ** 2
        sp = pattern_mean(sp, ["strategy", "point", "band_center_hz"], ["_ms"], weights)
        sp["band_rms_m_s2"] = np.sqrt(sp["_ms"])
        sp = _in_order(sp.drop(columns="_ms"), strategies, "point", "band_center_hz")
    traj = frames["trajectories"].sort_values(["pattern", "trip", "time_s"], kind="stable")
    note = saturation_note(frames["traffic"])
    if note:
        notes.append(note)

    return RouteData(info=info, strategies=strategies, horizons=horizons, segments=seg,
                     comfort=comfort.reset_index(drop=True), comfort_points=per_point,
                     wheels=wheels, table7=table7.reset_index(drop=True), worst=worst,
                     damage=dmg, interventions=interventions, recommended=recommended,
                     ranks=ranks, spectra=sp.reset_index(drop=True),
                     trajectories=traj.reset_index(drop=True), annual_passes=annual,
                     annual_growth=growth, exponent=exponent, weighting=weighting,
                     headline=head, damage_all=dmg_all, seed_bands=bands, notes=notes,
                     row_counts={n: len(f) for n, f in frames.items()})


def saturation_note(traffic: pd.DataFrame) -> str:
    """The report's note on sample trips whose background traffic saturated the signals
    ahead of the train (the ``traffic`` dataset's ``saturated``), else ""."""
    if traffic.empty or "saturated" not in traffic:
        return ""
    sat = traffic[traffic["saturated"].fillna(False).astype(bool)]
    if sat.empty:
        return ""
    per = sat.groupby("pattern", sort=True).agg(
        trips=("trip", "size"), vph=("vehicles_per_hour", "first"),
        share=("cycle_failure_share", "mean"))
    listing = "; ".join(f"{p} ({int(r.trips)} of {int((traffic['pattern'] == p).sum())} trips, "
                        f"{r.vph:,.0f} veh/h, {100 * r.share:.0f} % of greens left a queue)"
                        for p, r in per.iterrows())
    return (f"The background traffic saturated the signals ahead of the train in {len(sat)} of "
            f"{len(traffic)} sample trips: {listing}. There the band's demand exceeds what the "
            f"signals pass, queues grow for as long as the simulation runs, and those trips' "
            f"speeds and stops (and the loads computed from them) depend on the simulated time "
            f"as well as on the demand; check the band's vehicles_per_hour against counts "
            f"(traffic dataset).")


def _with_models(dmg: pd.DataFrame) -> pd.DataFrame:
    """The damage rows with the model columns filled for a run written before the layered
    models (its rows are the paper's: permanent deformation, guided)."""
    dmg = dmg.copy()
    old = dmg["damage_model"].isna()
    if old.any():
        dmg.loc[old, "damage_model"] = "paper"
        dmg.loc[old, "distress"] = "permanent_deformation"
        dmg.loc[old, "unit"] = "mm"
        dmg.loc[old, "value"] = dmg.loc[old, "delta_p_mm"]
        dmg.loc[old, "wander_sd_m"] = 0.0
        dmg.loc[old, "validity_note"] = ""
    return dmg


def _wheel_key(name: str):
    parts = str(name).split(".")
    try:
        car = int(parts[0].removeprefix("car"))
        axle = int(parts[1].removeprefix("axle"))
    except (IndexError, ValueError):
        return (10**6, 0, 0, str(name))
    side = {"left": 0, "right": 1}.get(parts[2] if len(parts) > 2 else "", 2)
    return (car, axle, side, str(name))


def _in_order(df: pd.DataFrame, strategies: Sequence[str], *then: str, key=None) -> pd.DataFrame:
    """Rows in strategy order, then by the ``then`` columns (``key`` applied to the first)."""
    pos = {s: i for i, s in enumerate(strategies)}
    df = df[df["strategy"].isin(pos)].copy()
    df["_o"] = df["strategy"].map(pos)
    cols = ["_o"]
    if then:
        if key is not None:
            rank = {v: i for i, v in enumerate(sorted(df[then[0]].unique(), key=key))}
            df["_k"] = df[then[0]].map(rank)
            cols += ["_k", *then[1:]]
        else:
            cols += list(then)
    df = df.sort_values(cols, kind="stable").drop(columns=[c for c in ("_o", "_k") if c in df])
    return df.reset_index(drop=True)
