"""The headline damage model's part of the route report, computed from Parquet only.

The run's ``parameters["damage"]["headline"]`` names the model the report leads with (default
``mepdg``; a run without layered models falls back to ``paper``). Every number here comes from
the run's ``damage``, ``hotspots``, ``interventions``, ``rankings`` and ``sensitivity`` rows of
that model and the guided wander (``wander_sd_m`` of the parameters, 0 m), and only from rows
inside the model's calibration (``valid``):

* per segment the headline distress (:data:`HEADLINE_DISTRESS`: total rut on flexible
  segments, slab cracking where the model gives no rut), mean, 95th-percentile and worst
  location, for passive and the best strategy; an invalid row is printed "outside
  calibration", never a number;
* the ranking (``rankings``, seed -1, longest horizon): invalid route values are listed, never
  ranked; the effect is 100 (1 - x / passive) [%]; the seed-to-seed spread is max - min (and the
  standard deviation) of the per-seed route values (seed >= 0); two strategies whose difference
  is smaller than the larger of their spreads are indistinguishable; the per-seed route values
  themselves (``seed_values``) give the P50 / P95 band (:mod:`reports.uncertainty`);
* the recommendation is the first-ranked valid strategy, or none ("no recommendation: all
  results outside calibration");
* wander: the route value (worst segment's 95th percentile, rut segments valid at both
  wanders) guided beside the comparison wander;
* sensitivity: the passive route value of each case against the base case.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["DATASETS", "HEADLINE_DISTRESS", "HeadlineData", "RankedStrategy",
           "distress_label", "headline_model", "load_headline", "model_label"]

DATASETS = ("hotspots", "interventions", "rankings", "sensitivity")
"""The datasets of the layered damage models (optional: older runs have only ``damage``)."""

HEADLINE_DISTRESS = {
    "mepdg": ("total_rut", "cracking", "fatigue_damage"),
    "paper-layered": ("delta_granular",),
    "paper": ("permanent_deformation",),
}
"""A model's headline distress per segment: the first of these the segment's rows have."""

MODEL_LABELS = {
    "mepdg": "MEPDG (AASHTO Pavement ME)",
    "paper-layered": "paper's eq 5 on layered-elastic stresses",
    "paper": "the paper's eqs 5-8",
}

DISTRESS_LABELS = {
    "total_rut": "total rut", "asphalt_rut": "asphalt rut", "granular_rut": "granular rut",
    "subgrade_rut": "subgrade rut", "fatigue_damage": "slab fatigue damage",
    "cracking": "slab cracking", "delta_granular": "granular-layer deformation",
    "delta_subgrade": "subgrade deformation", "permanent_deformation": "permanent deformation",
}

NO_RECOMMENDATION = "no recommendation: all results outside calibration"
OUTSIDE = "outside calibration"

SENSITIVITY_LABELS = {
    "base": "base", "axle_load_-10pct": "axle load -10 %", "axle_load_+10pct": "axle load +10 %",
    "subgrade_modulus_-25pct": "subgrade modulus -25 %",
    "subgrade_modulus_+25pct": "subgrade modulus +25 %",
}


def model_label(model: str) -> str:
    return MODEL_LABELS.get(model, model)


ROUTE_DISTRESSES = ("total_rut", "delta_granular", "permanent_deformation")
"""Route values rank by the first of these a model has (rut before concrete fatigue)."""


def _route_distress(df: pd.DataFrame) -> pd.DataFrame:
    if df.empty or "distress" not in df:
        return df
    have = set(df["distress"])
    for d in ROUTE_DISTRESSES:
        if d in have:
            return df[df["distress"] == d]
    return df[df["distress"] == sorted(have)[0]]


def distress_label(distress: str) -> str:
    return DISTRESS_LABELS.get(distress, distress)


def headline_model(parameters: Mapping, damage: pd.DataFrame) -> str:
    """The run's headline model: ``parameters["damage"]["headline"]`` when it has rows, else
    ``mepdg``, else ``paper`` (a run of the paper's model only)."""
    have = set(damage["damage_model"]) if "damage_model" in damage else {"paper"}
    want = (parameters.get("damage") or {}).get("headline") or "mepdg"
    for m in (want, "mepdg", "paper"):
        if m in have:
            return m
    return sorted(have)[0]


@dataclass(frozen=True)
class RankedStrategy:
    """One strategy in the headline ranking.

    ``route_value`` is None when the route value is outside calibration (then ``rank`` is None);
    ``spread`` is max - min of the per-seed route values (None from fewer than 2 seeds).
    """

    strategy: str
    route_value: float | None
    unit: str
    rank: int | None
    effect_pct: float | None
    spread: float | None
    sd: float | None
    n_seeds: int
    indistinguishable_from: tuple[str, ...]

    @property
    def valid(self) -> bool:
        return self.route_value is not None


@dataclass
class HeadlineData:
    """The headline model's tables, figure input, ranking and recommendation of one run."""

    model: str
    distress: str                 # the route's headline distress (rankings), e.g. total_rut
    unit: str
    horizon: int                  # longest horizon [years]
    horizons: list[int]
    wander_sd_m: float            # guided wander [m]
    compare_wander_sd_m: float | None
    segments: pd.DataFrame        # segment_id, chainage_*, structure, distress, unit
    rows: pd.DataFrame            # headline damage rows, guided: one per strategy x seg x horizon
    hotspots: pd.DataFrame        # headline, longest horizon, guided
    interventions: pd.DataFrame   # headline, guided
    ranking: list[RankedStrategy]
    best: str | None
    n_seeds: int
    route_values: pd.DataFrame    # strategy, horizon_years, route_value, unit, valid (seed -1)
    wander: pd.DataFrame          # strategy, guided, compare, cost_pct, reduction_pct, recovered
    wander_excluded: list[str]
    wander_horizon: int           # the horizon of the wander comparison
    ranking_horizon: int          # the horizon of the ranking (longest inside calibration)
    sensitivity: pd.DataFrame     # case, label, route_value, unit, valid, change_pct
    levels: dict                  # unit -> intervention levels
    seed_values: pd.DataFrame | None = None  # ranking horizon, seed >= 0: strategy, seed,
    # route_value, valid (the per-seed route values behind the spread and the P50 / P95 band)

    @property
    def no_recommendation(self) -> str:
        """"" when a strategy is recommended, else the reason printed in its place."""
        return "" if self.best is not None else NO_RECOMMENDATION

    @property
    def spread_note(self) -> str:
        if self.n_seeds < 2:
            return f"spread not estimable from {self.n_seeds} seed"
        return (f"seed-to-seed spread: max - min of the route values of {self.n_seeds} sample "
                "trips")

    def ranked(self, strategy: str) -> RankedStrategy | None:
        return next((r for r in self.ranking if r.strategy == strategy), None)


def _seg_distress(rows: pd.DataFrame, model: str) -> dict[str, str]:
    """Segment -> the model's headline distress on it."""
    prefs = HEADLINE_DISTRESS.get(model, ())
    out = {}
    for sid, g in rows.groupby("segment_id", sort=False):
        have = set(g["distress"])
        out[sid] = next((d for d in prefs if d in have), sorted(have)[0])
    return out


def _structures(parameters: Mapping) -> dict[str, str]:
    out = {}
    for s in parameters.get("segments") or []:
        if isinstance(s, Mapping) and "id" in s:
            out[str(s["id"])] = str(s.get("pavement") or s.get("structure") or "")
    return out


def _near(a: pd.Series, value: float) -> pd.Series:
    return np.isclose(a.astype(float), value, rtol=0.0, atol=1e-9)


def load_headline(frames: Mapping[str, pd.DataFrame], parameters: Mapping,
                  strategies: Sequence[str], segments: pd.DataFrame) -> HeadlineData:
    """The headline model's part of a run from its frames (``damage`` and :data:`DATASETS`)."""
    dmg = frames["damage"]
    model = headline_model(parameters, dmg)
    dcfg = parameters.get("damage") or {}
    guided = float(dcfg.get("wander_sd_m", 0.0) or 0.0)
    compare = dcfg.get("compare_wander_sd_m")
    compare = float(compare) if compare else None
    mine = dmg[dmg["damage_model"] == model]
    per_seg = _seg_distress(mine, model)
    mine = mine[mine["distress"] == mine["segment_id"].map(per_seg)]
    horizons = sorted(int(h) for h in mine["horizon_years"].unique())
    H = horizons[-1]
    pos = {s: i for i, s in enumerate(strategies)}

    structures = _structures(parameters)
    seg = segments[["segment_id", "chainage_start_m", "chainage_end_m"]].copy()
    seg["structure"] = [structures.get(s, "") or "(not recorded)" for s in seg["segment_id"]]
    seg["distress"] = seg["segment_id"].map(per_seg)
    units = mine.groupby("segment_id")["unit"].first()
    seg["unit"] = seg["segment_id"].map(units)

    rows = mine[_near(mine["wander_sd_m"], guided)].copy()
    rows["_o"] = rows["strategy"].map(pos)
    rows = (rows.sort_values(["_o", "chainage_start_m", "horizon_years"], kind="stable")
            .drop(columns="_o").reset_index(drop=True))

    hs = frames["hotspots"]
    hs = hs[(hs["damage_model"] == model) & (hs["horizon_years"] == H)
            & _near(hs["wander_sd_m"], guided)]
    hs = hs.sort_values(["strategy", "wheel_path", "chainage_m"], kind="stable")

    iv = frames["interventions"]
    iv = iv[(iv["damage_model"] == model) & _near(iv["wander_sd_m"], guided)].reset_index(
        drop=True)
    levels = {"mm": tuple(float(x) for x in dcfg.get("rut_levels_mm", (10.0, 20.0))),
              "%": (float(dcfg.get("cracking_level_pct", 15.0)),)}
    for unit, g in iv.groupby("unit"):
        levels.setdefault(unit, tuple(sorted(float(x) for x in g["level"].unique())))

    # ranking: seed -1 at the longest horizon, guided; spread from the seeds
    rk = frames["rankings"]
    rk = rk[(rk["damage_model"] == model) & _near(rk["wander_sd_m"], guided)]
    # a route with flexible and concrete segments has a rut and a fatigue route value: the
    # ranking is by the rut (the concrete segments' fatigue is shown per segment)
    rk = _route_distress(rk)
    distress = str(rk["distress"].iloc[0]) if len(rk) else (
        next(iter(per_seg.values())) if per_seg else "")
    unit = str(rk["unit"].iloc[0]) if len(rk) else "mm"
    allseeds = rk[rk["seed"] < 0].copy()
    allseeds["_o"] = allseeds["strategy"].map(pos)
    route_values = (allseeds.sort_values(["_o", "horizon_years"], kind="stable")
                    [["strategy", "horizon_years", "route_value", "unit", "valid"]]
                    .reset_index(drop=True))
    # rank at the longest horizon at which some strategy's route value is inside calibration
    rank_h = H
    for h in sorted({int(x) for x in rk["horizon_years"]}, reverse=True):
        if h <= H and rk[(rk["horizon_years"] == h) & (rk["seed"] < 0)]["valid"].astype(bool).any():
            rank_h = h
            break
    at_h = rk[rk["horizon_years"] == rank_h]
    ranking = _rank(at_h, [s for s in strategies if s in set(at_h["strategy"])], unit)
    seeds = at_h.loc[at_h["seed"] >= 0, "seed"].unique()
    best = next((r.strategy for r in ranking if r.rank == 1), None)

    wander, excluded, wander_h = _wander(mine, strategies, guided, compare, H)
    sens = frames["sensitivity"]
    sens = _route_distress(sens[sens["damage_model"] == model]).copy()
    order = {c: i for i, c in enumerate(SENSITIVITY_LABELS)}
    sens["_o"] = sens["case"].map(order).fillna(len(order))
    sens = sens.sort_values(["_o", "case"], kind="stable").drop(columns="_o")
    sens["label"] = [SENSITIVITY_LABELS.get(c, c) for c in sens["case"]]
    base = sens[(sens["case"] == "base") & sens["valid"].astype(bool)]
    ref = float(base["route_value"].iloc[0]) if len(base) else math.nan
    sens["change_pct"] = 100.0 * (sens["route_value"] / ref - 1.0)
    return HeadlineData(
        model=model, distress=distress, unit=unit, horizon=H, horizons=horizons,
        wander_sd_m=guided, compare_wander_sd_m=compare, segments=seg, rows=rows, hotspots=hs,
        interventions=iv, ranking=ranking, best=best, n_seeds=len(seeds),
        route_values=route_values, wander=wander, wander_excluded=excluded,
        wander_horizon=wander_h, ranking_horizon=rank_h,
        sensitivity=sens.reset_index(drop=True), levels=levels,
        seed_values=at_h.loc[at_h["seed"] >= 0, ["strategy", "seed", "route_value", "valid"]]
        .sort_values(["strategy", "seed"], kind="stable").reset_index(drop=True))


def _rank(at_h: pd.DataFrame, strategies: Sequence[str], unit: str) -> list[RankedStrategy]:
    """The ranking of the strategies' seed -1 route values; invalid ones listed unranked."""
    info = {}
    for s in strategies:
        g = at_h[at_h["strategy"] == s]
        allr = g[g["seed"] < 0]
        ok = bool(len(allr)) and bool(allr["valid"].iloc[0]) and math.isfinite(
            float(allr["route_value"].iloc[0]))
        per = g[(g["seed"] >= 0) & g["valid"].astype(bool)]["route_value"].to_numpy(float)
        n = int((g["seed"] >= 0).sum())
        spread = float(per.max() - per.min()) if ok and per.size >= 2 else None
        sd = float(np.std(per, ddof=1)) if ok and per.size >= 2 else None
        info[s] = (float(allr["route_value"].iloc[0]) if ok else None, spread, sd, n)
    valid = sorted((s for s in strategies if info[s][0] is not None),
                   key=lambda s: (info[s][0], list(strategies).index(s)))
    passive = info.get("passive", (None,))[0]
    out = []
    for s in valid + [s for s in strategies if info[s][0] is None]:
        v, spread, sd, n = info[s]
        same = ()
        if v is not None and spread is not None:
            same = tuple(o for o in valid if o != s and info[o][1] is not None
                         and abs(info[o][0] - v) < max(spread, info[o][1]))
        effect = (100.0 * (1.0 - v / passive) if v is not None and passive else None)
        out.append(RankedStrategy(s, v, unit, valid.index(s) + 1 if v is not None else None,
                                  effect, spread, sd, n, same))
    return out


def _wander(rows: pd.DataFrame, strategies, guided: float, compare: float | None, H: int):
    """Route value guided beside the comparison wander at the longest horizon <= H where some
    rut segment is inside calibration at both wanders: (table, segments left out, horizon)."""
    cols = ["strategy", "guided", "compare", "unit", "cost_pct", "reduction_pct",
            "recovered_pct"]
    if compare is None:
        return pd.DataFrame(columns=cols), [], H
    for h in sorted({int(x) for x in rows["horizon_years"] if int(x) <= H}, reverse=True):
        df, excluded = _wander_at(rows, strategies, guided, compare, h)
        if not df.empty:
            return df, excluded, h
    return _wander_at(rows, strategies, guided, compare, H) + (H,)


def _wander_at(rows: pd.DataFrame, strategies, guided: float, compare: float, H: int):
    cols = ["strategy", "guided", "compare", "unit", "cost_pct", "reduction_pct",
            "recovered_pct"]
    at = rows[(rows["horizon_years"] == H) & (rows["unit"] == "mm")]
    g = at[_near(at["wander_sd_m"], guided)]
    c = at[_near(at["wander_sd_m"], compare)]
    if c.empty:
        return pd.DataFrame(columns=cols), []
    segs = list(dict.fromkeys(rows["segment_id"]))
    ok = [s for s in segs
          if not g[g["segment_id"] == s].empty and not c[c["segment_id"] == s].empty
          and g.loc[g["segment_id"] == s, "valid"].all()
          and c.loc[c["segment_id"] == s, "valid"].all()]
    excluded = [s for s in segs if s not in ok]
    if not ok:
        return pd.DataFrame(columns=cols), excluded
    out = []
    for s in strategies:
        gv = g[(g["strategy"] == s) & g["segment_id"].isin(ok)]["delta_p_p95_mm"]
        cv = c[(c["strategy"] == s) & c["segment_id"].isin(ok)]["delta_p_p95_mm"]
        if gv.empty or cv.empty:
            continue
        out.append({"strategy": s, "guided": float(gv.max()), "compare": float(cv.max()),
                    "unit": "mm"})
    df = pd.DataFrame(out, columns=cols[:4])
    df["cost_pct"] = 100.0 * (df["guided"] / df["compare"] - 1.0)
    ref = df[df["strategy"] == "passive"]
    if ref.empty:
        df["reduction_pct"] = np.nan
        df["recovered_pct"] = np.nan
    else:
        pg, pc = float(ref["guided"].iloc[0]), float(ref["compare"].iloc[0])
        df["reduction_pct"] = 100.0 * (1.0 - df["guided"] / pg)
        df["recovered_pct"] = (100.0 * (pg - df["guided"]) / (pg - pc) if pg != pc
                               else np.nan)
    return df.reset_index(drop=True), excluded
