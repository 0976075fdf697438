"""A realistic synthetic run written with :func:`pipeline.datasets.write_run`, for report tests.

The numbers follow the paper's scale (Tables 4, 6, 7, 9) without simulating anything: 6 segments
S01-S06 of 700 m, 3 cars x 2 axles x 2 wheels, 3 cars x 2 floor points, 2 service patterns, the
strategies of models.control.STRATEGIES, 2 sample trips and the horizons 1, 5, 10 years with 2 %
annual growth (a strategy without its own factors below gets the fixture's default ones).

* Wheel loads: passive lead-car rms dynamic loads of Table 7 (about 6.1 kN front, 4.2 kN rear),
  scaled per strategy by the ratios of Table 7, per segment by its road class, per pattern and
  per trip by a few per cent of seeded noise.
* Damage: eqs 6-8 with the paper's coefficients per segment (slab thickness varies), P_s the
  static axle load and P_d the mean over the lead car's axles of the sum of the two wheels' rms
  (the Table 9 convention). ``valid`` here flags only deformations outside 1-21 mm, so that both
  flag values occur (the paper's own stresses, ~300 kPa, are all outside 20-150 kPa).
* Comfort: passive lead-car floor a_w of Table 4 (0.197 m/s^2 front aisle), scaled per strategy
  by the ratios of Table 4; eVDV by eq 2 over 8 h, L_aw by eq 4.
* Spectra: 1/3-octave band rms with the floor peaks of Table 3 (1.76 Hz front, 2.16 Hz rear).
* Trajectories: stop-to-stop kinematics with 6 stops and one signal stop in the peak.
* Layered damage models (``mepdg`` headline, ``paper-layered``): per location along both wheel
  paths (:data:`CELL_M` cells) a deterministic profile (a braking hot spot, a ripple, the right
  path a little worse) scaled to plausible Pavement ME ruts (13-17 mm at 10 years on the
  0.15-0.25 m asphalt structures, 30-40 mm on the thin one); the damage rows are the segment
  mean, 95th percentile and worst location of those very values, so ``hotspots``, ``damage``,
  ``interventions``, ``rankings`` and ``sensitivity`` agree. S04 is a concrete slab (mepdg:
  fatigue damage and cracking, no rut); the mepdg rows of :data:`MEPDG_INVALID` (S05 by
  default) are outside calibration (absurd ruts that must never reach a number in the report);
  rankings per sample trip (seeds 0..2) and for all seeds (-1); guided (0 m) and human-driven
  (0.25 m) wander for mepdg.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from models.comfort import comfort_reactions
from models.control import STRATEGIES
from pipeline import datasets

ROUTE = "demo"
RUN_ID = "20270101T013000Z-a1b2"
FINISHED_AT = "2027-01-01T01:42:17Z"
PATTERNS = ("weekday.am_peak", "weekend.midday")
PATTERN_TRIPS_PER_YEAR = {"weekday.am_peak": 2088.0, "weekend.midday": 1456.0}
SEEDS = 2
YEARS = (1, 5, 10)
ANNUAL_PASSES = 105120
ANNUAL_GROWTH = 0.02
EXPONENT = 0.813
STATIC_AXLE_KN = 98.85

SEED_IDS = (0, 1, 2)
"""Sample trips of the rankings (seed -1: all of them)."""
CELL_M = 10.0
"""Resolution of the fixture's hot-spot locations [m] (the run parameters' resolution_m)."""
WANDERS = (0.0, 0.25)
"""Guided and human-driven lateral wander [m] (mepdg rows)."""
RUT_LEVELS = (10.0, 20.0)
CRACKING_LEVEL = 15.0
STRUCTURES = {"S01": "ac150-gb250", "S02": "ac150-gb250", "S03": "ac80-gb200-sg40",
              "S04": "jpcp250-cb150", "S05": "ac40-gb150-sg25", "S06": "ac250-gb300"}
"""Structure name ([[structures]] name) per segment."""
CONCRETE = ("S04",)
MEPDG_INVALID = ("S05",)
INVALID_NOTE = ("outside calibration: asphalt 0.04 m thinner than the NCHRP 1-37A calibration "
                "sections (>= 0.076 m); subgrade modulus 25 MPa below their range")
# passive mepdg total rut, segment mean at 10 years [mm]; concrete: fatigue damage [-]
MEPDG_10Y = {"S01": 13.1, "S02": 13.6, "S03": 31.0, "S04": 0.36, "S05": 365.64, "S06": 9.4}
MEPDG_10Y_VALID = {"S05": 16.2}
"""The passive 10-year rut of an :data:`MEPDG_INVALID` segment when it is made valid."""
WANDER_FACTOR = 0.78
"""Rut (and fatigue) with 0.25 m wander relative to guided (the load spread across the lane)."""
SEED_NOISE = (-0.006, 0.011, -0.005)
"""Relative route-value deviation of the sample trips 0..2 (zero mean)."""

# id, start, end, road class, slab thickness h [m]
SEGMENTS = (
    ("S01", 0.0, 700.0, "B", 0.52),
    ("S02", 700.0, 1400.0, "B", 0.52),
    ("S03", 1400.0, 2100.0, "C", 0.50),
    ("S04", 2100.0, 2800.0, "A", 0.60),
    ("S05", 2800.0, 3500.0, "B", 0.50),
    ("S06", 3500.0, 4200.0, "B", 0.64),
)
ROAD_FACTOR = {"A": 0.55, "B": 1.0, "C": 1.45}
# passive rms dynamic wheel load [kN] by (car, axle, side)
PASSIVE_WHEEL_KN = {
    (1, 1, "left"): 5.98638, (1, 1, "right"): 6.13037,
    (1, 2, "left"): 4.28677, (1, 2, "right"): 4.21219,
    (2, 1, "left"): 4.71, (2, 1, "right"): 4.76,
    (2, 2, "left"): 4.55, (2, 2, "right"): 4.60,
    (3, 1, "left"): 4.98, (3, 1, "right"): 5.05,
    (3, 2, "left"): 5.31, (3, 2, "right"): 5.26,
}
STATIC_WHEEL_KN = {1: 49.425, 2: 44.1, 3: 48.6}


class _Factors(dict):
    """Factors per strategy; a strategy not listed (a law added to models.control later) gets
    ``default``, so the fixture follows :data:`models.control.STRATEGIES`."""

    def __init__(self, default, factors):
        super().__init__(factors)
        self.default = default

    def __missing__(self, strategy):
        return self.default


# strategy factor on (front axle, rear axle) loads, from Table 7 ratios (others plausible)
LOAD_FACTOR = _Factors((0.83, 0.93), {
    "passive": (1.0, 1.0), "sh": (0.905, 0.972), "gh": (0.861, 0.988), "add": (0.931, 0.966),
    "sh-add": (0.8465, 0.9425), "gh-add": (0.8702, 1.0088), "mixed-sh-gh": (0.8168, 0.9331),
    "improved-sh-gh-add": (0.7616, 0.8295),
})
# strategy factor on floor a_w, from Table 4 ratios (others plausible)
COMFORT_FACTOR = _Factors(0.86, {
    "passive": 1.0, "sh": 0.873, "gh": 1.018, "add": 0.902, "sh-add": 0.8477,
    "gh-add": 0.9391, "mixed-sh-gh": 0.8782, "improved-sh-gh-add": 0.8376,
})
PASSIVE_FLOOR_AW = {(1, "front"): 0.197, (1, "rear"): 0.172, (2, "front"): 0.151,
                    (2, "rear"): 0.158, (3, "front"): 0.181, (3, "rear"): 0.193}
PATTERN_FACTOR = {"weekday.am_peak": 0.93, "weekend.midday": 1.06}
PAVEMENT = {"a": 0.0018, "m": 0.49, "n": 0.881, "r_m": 0.5, "h_m": 0.52, "b": 0.01,
            "k_deformation": 18e-6, "n_exponent": EXPONENT,
            "stress_range_kpa": [20.0, 150.0], "deformation_range_mm": [1.0, 21.0],
            "cbr_class": "80"}


def horizon_passes(years: int, annual: float = ANNUAL_PASSES, g: float = ANNUAL_GROWTH) -> int:
    return int(round(annual * sum((1 + g) ** k for k in range(years))))


def parameters(strategies=STRATEGIES) -> dict:
    return {
        "route": ROUTE, "route_title": "Demo virtual-rail line (6 stops, 4.2 km)",
        "strategies": list(strategies), "years": list(YEARS), "seeds": SEEDS,
        "start_date": "2027-01-01", "annual_growth": ANNUAL_GROWTH,
        "annual_passes": ANNUAL_PASSES, "deformation_exponent": EXPONENT, "exposure_s": 28800.0,
        "pavement": PAVEMENT, "pattern_trips_per_year": PATTERN_TRIPS_PER_YEAR,
        "segments": [{"id": s, "chainage_start_m": a, "chainage_end_m": b, "road_class": c,
                      "slab_thickness_m": h, "stiffness_radius_m": 0.5, "b": 0.01,
                      "cbr_class": "80", "structure": "", "pavement": STRUCTURES[s]}
                     for s, a, b, c, h in SEGMENTS],
        "road_seed": 20270101, "dt_s": 0.001,
        "damage": {"models": ["mepdg", "paper-layered", "paper"], "headline": "mepdg",
                   "rut_levels_mm": list(RUT_LEVELS), "cracking_level_pct": CRACKING_LEVEL,
                   "resolution_m": CELL_M, "wander_sd_m": 0.0,
                   "compare_wander_sd_m": WANDERS[1]},
        "control": {"damper_time_constant_s": 0.01, "min_dwell_s": 0.01, "sample_rate_hz": 1000.0},
    }


INPUT_HASHES = {
    "data/routes/demo/route.toml": "3f1d0c5a9e2b7c4d8a6f1e0b9c3d2a4f5e6b7c8d9e0f1a2b3c4d5e6f7a8b9c0d",
    "data/routes/demo/gtfs/trips.txt": "9a8b7c6d5e4f30211f2e3d4c5b6a79880f1e2d3c4b5a69788796a5b4c3d2e1f0",
    "data/routes/demo/sumo/demo.edg.xml": "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef",
}


def _wheels():
    return [(c, a, side) for c in (1, 2, 3) for a in (1, 2) for side in ("left", "right")]


def _wheel_loads(rng, strategies) -> pd.DataFrame:
    rows = []
    for pat in PATTERNS:
        for strat in strategies:
            for seed in range(SEEDS):
                for sid, _, _, road, _ in SEGMENTS:
                    for c, a, side in _wheels():
                        f = LOAD_FACTOR[strat][0 if a == 1 else 1]
                        rms = (PASSIVE_WHEEL_KN[(c, a, side)] * f * ROAD_FACTOR[road]
                               * PATTERN_FACTOR[pat] * (1 + 0.03 * rng.standard_normal()))
                        static = STATIC_WHEEL_KN[c]
                        rows.append((pat, strat, seed, sid, f"car{c}.axle{a}.{side}", static,
                                     rms, rms * (3.1 + 0.3 * rng.random()), rms / static))
    return pd.DataFrame(rows, columns=["pattern", "strategy", "seed", "segment_id", "wheel",
                                       "static_load_kn", "rms_dynamic_load_kn",
                                       "max_dynamic_load_kn", "dlc"])


def _paper_damage(wl: pd.DataFrame, strategies) -> pd.DataFrame:
    lead = wl[wl["wheel"].str.startswith("car1.")].copy()
    lead["axle"] = lead["wheel"].str.split(".").str[1]
    per_wheel = lead.groupby(["strategy", "segment_id", "axle", "wheel"])["rms_dynamic_load_kn"].mean()
    per_axle = per_wheel.groupby(["strategy", "segment_id", "axle"]).sum()
    p_d = per_axle.groupby(["strategy", "segment_id"]).mean()
    rows = []
    for sid, start, end, _, h in SEGMENTS:
        for strat in strategies:
            pd_kn = float(p_d[(strat, sid)])
            sigma = (PAVEMENT["a"] * PAVEMENT["r_m"] ** PAVEMENT["m"]
                     * (STATIC_AXLE_KN + pd_kn) ** PAVEMENT["n"] / h ** 2 * 1000.0)
            for y in YEARS:
                n = horizon_passes(y)
                dp = 18e-6 * n ** EXPONENT * math.expm1(PAVEMENT["b"] * sigma)
                rows.append((strat, sid, start, end, y, n, STATIC_AXLE_KN, pd_kn, sigma, dp,
                             bool(1.0 <= dp <= 21.0)))
    df = pd.DataFrame(rows, columns=["strategy", "segment_id", "chainage_start_m",
                                     "chainage_end_m", "horizon_years", "passes",
                                     "static_load_kn", "dynamic_load_kn", "sigma_v_kpa",
                                     "delta_p_mm", "valid"])
    ref = df[df.strategy == "passive"].set_index(["segment_id", "horizon_years"])["delta_p_mm"]
    base = [ref[(s, y)] for s, y in zip(df.segment_id, df.horizon_years)]
    df["reduction_vs_passive_pct"] = 100.0 * (1.0 - df["delta_p_mm"] / np.asarray(base))
    return df


# --- layered models: locations along the wheel paths ---------------------------------------

def _growth(years, horizon: int, power: float) -> float:
    """(N(years) / N(horizon))^power with N the continuous cumulative passes (2 % growth)."""
    def n(y):
        return ANNUAL_PASSES * ((1 + ANNUAL_GROWTH) ** y - 1) / ANNUAL_GROWTH
    return (n(years) / n(horizon)) ** power


def _rut_factor(strat: str) -> float:
    """Segment-mean rut of a strategy relative to passive (from its dynamic-load factors)."""
    front, rear = LOAD_FACTOR[strat]
    return 1.0 - 0.10 * (1.0 - front) - 0.05 * (1.0 - rear)


def _shape(sid: str, strat: str, wander: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell chainages and the left / right profiles of a segment, mean 1 over both paths."""
    k = [x[0] for x in SEGMENTS].index(sid)
    _, a, b, _, _ = SEGMENTS[k]
    x = np.arange(a, b, CELL_M)
    spike = 0.6 * LOAD_FACTOR[strat][0] ** 3 * (0.5 if wander > 0 else 1.0)
    base = (1.0 + spike * np.exp(-(((x + CELL_M / 2) - (a + 0.85 * (b - a))) / 25.0) ** 2)
            + 0.06 * np.sin(2 * np.pi * x / 53.0 + k))
    left, right = 0.95 * base, 1.05 * base
    m = np.concatenate([left, right]).mean()
    return x, left / m, right / m


def _summary_of(x, left, right) -> tuple[float, float, float, float, str]:
    both = np.concatenate([left, right])
    i = int(np.argmax(both))
    path = "left" if i < len(left) else "right"
    return (float(both.mean()), float(np.percentile(both, 95)), float(both.max()),
            float(x[i % len(left)]), path)


def _profiles(strategies, paper: pd.DataFrame, invalid) -> list[dict]:
    """Every (model, distress, strategy, segment, horizon, wander) with its two wheel paths."""
    out = []
    pp = {(r.strategy, r.segment_id, r.horizon_years): r for r in paper.itertuples()}
    H = max(YEARS)
    for sid, *_ in SEGMENTS:
        concrete = sid in CONCRETE
        for strat in strategies:
            for y in YEARS:
                for wander in WANDERS:
                    x, left, right = _shape(sid, strat, wander)
                    wf = WANDER_FACTOR if wander > 0 else 1.0
                    ok = sid not in invalid
                    if concrete:
                        fd = MEPDG_10Y[sid] * _rut_factor(strat) ** 4 * wf * _growth(y, H, 1.0)
                        fl, fr = fd * left, fd * right
                        out.append(dict(model="mepdg", distress="fatigue_damage", unit="-",
                                        strategy=strat, segment_id=sid, horizon=y,
                                        wander=wander, x=x, left=fl, right=fr, valid=ok))
                        out.append(dict(model="mepdg", distress="cracking", unit="%",
                                        strategy=strat, segment_id=sid, horizon=y,
                                        wander=wander, x=x, left=100 / (1 + fl ** -1.98),
                                        right=100 / (1 + fr ** -1.98), valid=ok,
                                        headline=True))
                    else:
                        r10 = MEPDG_10Y[sid] if not ok else MEPDG_10Y_VALID.get(
                            sid, MEPDG_10Y[sid])
                        rut = r10 * _rut_factor(strat) * wf * _growth(y, H, 0.3)
                        out.append(dict(model="mepdg", distress="total_rut", unit="mm",
                                        strategy=strat, segment_id=sid, horizon=y,
                                        wander=wander, x=x, left=rut * left, right=rut * right,
                                        valid=ok, headline=True, rut=True))
                        for part, share in (("asphalt_rut", 0.45), ("granular_rut", 0.2),
                                            ("subgrade_rut", 0.35)):
                            out.append(dict(model="mepdg", distress=part, unit="mm",
                                            strategy=strat, segment_id=sid, horizon=y,
                                            wander=wander, x=x, left=share * rut * left,
                                            right=share * rut * right, valid=ok))
                    if wander > 0:
                        continue
                    gran = (2.2 if concrete else 0.5 * min(MEPDG_10Y[sid], 33.0)) * (
                        _rut_factor(strat) * _growth(y, H, 0.25))
                    out.append(dict(model="paper-layered", distress="delta_granular", unit="mm",
                                    strategy=strat, segment_id=sid, horizon=y, wander=0.0, x=x,
                                    left=gran * left, right=gran * right, valid=True,
                                    headline=True, rut=True))
                    out.append(dict(model="paper-layered", distress="delta_subgrade", unit="mm",
                                    strategy=strat, segment_id=sid, horizon=y, wander=0.0, x=x,
                                    left=0.6 * gran * left, right=0.6 * gran * right,
                                    valid=True))
                    dp = float(pp[(strat, sid, y)].delta_p_mm)
                    out.append(dict(model="paper", distress="permanent_deformation", unit="mm",
                                    strategy=strat, segment_id=sid, horizon=y, wander=0.0, x=x,
                                    left=dp * left, right=dp * right,
                                    valid=bool(pp[(strat, sid, y)].valid), headline=True,
                                    rut=True))
    return out


def _damage(paper: pd.DataFrame, profiles: list[dict]) -> pd.DataFrame:
    """The damage rows of every model: the paper's rows (today's) and the layered models'."""
    seg = {s[0]: s for s in SEGMENTS}
    pp = {(r.strategy, r.segment_id, r.horizon_years): r._asdict()
          for r in paper.itertuples()}
    rows = []
    headline_rut = {(q["model"], q["strategy"], q["segment_id"], q["horizon"], q["wander"]):
                    float(np.concatenate([q["left"], q["right"]]).mean()) for q in profiles
                    if q.get("rut")}
    for pr in profiles:
        mean, p95, worst, at, path = _summary_of(pr["x"], pr["left"], pr["right"])
        sid, strat, y = pr["segment_id"], pr["strategy"], pr["horizon"]
        base = pp[(strat, sid, y)]
        if pr["model"] == "paper":
            mean = float(base["delta_p_mm"])  # eq 8 on the segment's rms loads, as today
        passes = int(base["passes"])
        load = float(base["static_load_kn"] + base["dynamic_load_kn"])
        dlc = float(base["dynamic_load_kn"]) / float(base["static_load_kn"])
        # delta_p_mm: the model's headline rut (segment mean), NaN on the concrete slab
        rut_mean = headline_rut.get((pr["model"], strat, sid, y, pr["wander"]), float("nan"))
        note = "" if pr["valid"] else (INVALID_NOTE if pr["model"] == "mepdg" else
                                       "outside calibration: deformation outside 1-21 mm")
        rows.append(dict(
            strategy=strat, segment_id=sid, chainage_start_m=seg[sid][1],
            chainage_end_m=seg[sid][2], horizon_years=y, passes=passes,
            static_load_kn=float(base["static_load_kn"]),
            dynamic_load_kn=float(base["dynamic_load_kn"]),
            sigma_v_kpa=float(base["sigma_v_kpa"]), delta_p_mm=rut_mean,
            reduction_vs_passive_pct=np.nan, valid=bool(pr["valid"]),
            damage_model=pr["model"], distress=pr["distress"], value=mean, unit=pr["unit"],
            delta_p_p95_mm=p95, delta_p_max_mm=worst, hotspot_chainage_m=at,
            hotspot_wheel_path=path, axle_passes=6 * passes,
            esal=6 * passes * (load / 80.0) ** 4 * (1 + 6 * dlc ** 2 + 3 * dlc ** 4),
            wander_sd_m=pr["wander"], validity_note=note))
    df = pd.DataFrame(rows)
    keys = ["damage_model", "distress", "segment_id", "horizon_years", "wander_sd_m"]
    ref = df[df["strategy"] == "passive"][keys + ["value"]].rename(columns={"value": "_ref"})
    df = df.merge(ref, on=keys, how="left")
    df["reduction_vs_passive_pct"] = 100.0 * (1.0 - df["value"] / df["_ref"])
    return df.drop(columns="_ref")


def _hotspots(profiles: list[dict]) -> pd.DataFrame:
    keep = [pr for pr in profiles if pr.get("headline")]
    n = [2 * len(pr["x"]) for pr in keep]

    def rep(key):
        return np.repeat(np.array([pr[key] for pr in keep], dtype=object), n)

    return pd.DataFrame({
        "strategy": rep("strategy"), "damage_model": rep("model"), "distress": rep("distress"),
        "horizon_years": np.repeat([pr["horizon"] for pr in keep], n),
        "wander_sd_m": np.repeat([pr["wander"] for pr in keep], n),
        "wheel_path": np.concatenate([["left"] * len(pr["x"]) + ["right"] * len(pr["x"])
                                      for pr in keep]),
        "segment_id": rep("segment_id"),
        "chainage_m": np.concatenate([np.concatenate([pr["x"], pr["x"]]) for pr in keep]),
        "value": np.concatenate([np.concatenate([pr["left"], pr["right"]]) for pr in keep]),
        "unit": rep("unit"), "valid": np.repeat([bool(pr["valid"]) for pr in keep], n)})


def _year_reaching(p95_h: float, level: float, distress: str) -> float:
    """First year the 95th-percentile location reaches ``level`` (NaN beyond the horizon)."""
    H = max(YEARS)

    def at(y):
        if distress == "cracking":  # p95 of cracking = cracking of the p95 fatigue damage
            fd_h = (100.0 / p95_h - 1.0) ** (-1 / 1.98)
            fd = fd_h * _growth(y, H, 1.0)
            return 100.0 / (1.0 + fd ** -1.98)
        return p95_h * _growth(y, H, 0.3)

    if p95_h < level:
        return float("nan")
    lo, hi = 1e-9, float(H)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if at(mid) < level else (lo, mid)
    return 0.5 * (lo + hi)


def _interventions(dmg: pd.DataFrame) -> pd.DataFrame:
    H = max(YEARS)
    at_h = dmg[(dmg["damage_model"] == "mepdg") & (dmg["horizon_years"] == H)
               & dmg["distress"].isin(["total_rut", "cracking"])]
    rows = []
    for r in at_h.itertuples():
        levels = (CRACKING_LEVEL,) if r.distress == "cracking" else RUT_LEVELS
        for level in levels:
            if not r.valid:
                year, note = float("nan"), r.validity_note
            else:
                year = _year_reaching(r.delta_p_p95_mm, level, r.distress)
                note = f"not reached within {H} years" if math.isnan(year) else ""
            rows.append(dict(strategy=r.strategy, damage_model="mepdg", distress=r.distress,
                             segment_id=r.segment_id, wander_sd_m=r.wander_sd_m, level=level,
                             unit=r.unit, year=year, valid=bool(r.valid), note=note))
    return pd.DataFrame(rows)


def _rankings(dmg: pd.DataFrame, strategies) -> pd.DataFrame:
    rows = []
    for model, rut in (("mepdg", "total_rut"), ("paper-layered", "delta_granular"),
                       ("paper", "permanent_deformation")):
        sub = dmg[dmg["damage_model"] == model]
        headline = sub[sub["distress"].isin([rut, "cracking"])]
        for (strat, y, wander), g in headline.groupby(["strategy", "horizon_years",
                                                       "wander_sd_m"], sort=True):
            ruts = g[g["distress"] == rut]
            value = float(ruts["delta_p_p95_mm"].max())
            valid = bool(g["valid"].all())
            k = list(strategies).index(strat)
            for seed in (-1, *SEED_IDS):
                v = value if seed < 0 else value * (1 + SEED_NOISE[(seed + k) % len(SEED_IDS)])
                rows.append(dict(strategy=strat, damage_model=model, distress=rut,
                                 horizon_years=y, wander_sd_m=wander, seed=seed,
                                 route_value=v, unit="mm", valid=valid))
    return pd.DataFrame(rows)


SENSITIVITY = {"base": 1.0, "axle_load_-10pct": 0.84, "axle_load_+10pct": 1.18,
               "subgrade_modulus_-25pct": 1.15, "subgrade_modulus_+25pct": 0.9}
"""Passive headline route value of each case relative to the base case."""


def _sensitivity(rankings: pd.DataFrame) -> pd.DataFrame:
    H = max(YEARS)
    base = rankings[(rankings["damage_model"] == "mepdg") & (rankings["strategy"] == "passive")
                    & (rankings["horizon_years"] == H) & (rankings["wander_sd_m"] == 0.0)
                    & (rankings["seed"] == -1)].iloc[0]
    return pd.DataFrame([dict(case=c, strategy="passive", damage_model="mepdg",
                              distress="total_rut", horizon_years=H,
                              route_value=float(base["route_value"]) * f, unit="mm",
                              valid=bool(base["valid"])) for c, f in SENSITIVITY.items()])


def _comfort(rng, strategies) -> pd.DataFrame:
    rows = []
    for pat in PATTERNS:
        for strat in strategies:
            for seed in range(SEEDS):
                for (c, pos), base in PASSIVE_FLOOR_AW.items():
                    a_w = (base * COMFORT_FACTOR[strat] * PATTERN_FACTOR[pat]
                           * (1 + 0.04 * rng.standard_normal()))
                    seat = a_w / 1.4
                    rows.append((pat, strat, seed, f"car{c}.{pos}_aisle", a_w,
                                 1.4 * a_w * 28800.0 ** 0.25, 1.32 * a_w * 610.0 ** 0.25,
                                 3.2 + 0.5 * rng.random(), 20 * math.log10(seat / 1e-6),
                                 "; ".join(comfort_reactions(seat)),
                                 0.0 if strat == "passive" else 40.0 + seed))
    return pd.DataFrame(rows, columns=["pattern", "strategy", "seed", "point", "a_w_m_s2",
                                       "evdv", "vdv", "crest_factor", "l_aw_db", "reaction",
                                       "switches_per_s"])


def _spectra(strategies) -> pd.DataFrame:
    bands = [10.0 ** (k / 10.0) for k in range(-3, 14)]  # 0.5 to 20 Hz centres
    rows = []
    for pat in PATTERNS:
        for strat in strategies:
            body = COMFORT_FACTOR[strat]
            hop = LOAD_FACTOR[strat][0]
            for (c, pos), base in PASSIVE_FLOOR_AW.items():
                peak = 1.76 if pos == "front" else 2.16
                amp = (0.25 if pos == "front" else 0.20) * base / 0.197 * PATTERN_FACTOR[pat]
                for f in bands:
                    v = (amp * body * math.exp(-0.5 * (math.log(f / peak) / 0.32) ** 2)
                         + 0.035 * hop * math.exp(-0.5 * (math.log(f / 10.5) / 0.25) ** 2)
                         + 0.004)
                    rows.append((pat, strat, f"car{c}.{pos}_aisle", f, v))
    return pd.DataFrame(rows, columns=["pattern", "strategy", "point", "band_center_hz",
                                       "band_rms_m_s2"])


def _trajectories(rng) -> pd.DataFrame:
    stops = [0.0, 700.0, 1500.0, 2300.0, 3200.0, 4200.0]
    rows = []
    dt = 1.0
    for pat in PATTERNS:
        v_max = 11.0 if pat.endswith("am_peak") else 13.5
        for trip in range(SEEDS):
            targets = list(stops[1:])
            if pat.endswith("am_peak") and trip == 0:
                targets.insert(1, 1120.0)  # a red signal
            t, x, v = 0.0, 0.0, 0.0
            v_cruise = v_max * (1 + 0.04 * rng.standard_normal())
            for target in targets:
                while target - x > 0.05:
                    a = 1.0
                    v_brake = math.sqrt(max(0.0, 2 * 1.1 * (target - x)))
                    v_new = min(v + a * dt, v_cruise, v_brake)
                    v_new = max(v_new, 0.3)
                    step = min(0.5 * (v + v_new) * dt, target - x)
                    acc = (v_new - v) / dt
                    t += dt
                    x += step
                    v = v_new if target - x > 0.05 else 0.0
                    rows.append((pat, trip, t, x, v, acc))
                for _ in range(int(20 + 10 * rng.random())):
                    t += dt
                    rows.append((pat, trip, t, x, 0.0, 0.0))
    return pd.DataFrame(rows, columns=["pattern", "trip", "time_s", "chainage_m", "speed_m_s",
                                       "accel_m_s2"])


SOURCE_HASH = "5e" * 32
"""A fixed sha256 of the code (the runs dataset's source_hash)."""


def runs_frame(status: str, started_at: str, finished_at: str, error: str = "",
               params: dict | None = None, version: str = "0.1.0") -> pd.DataFrame:
    return pd.DataFrame({
        "status": [status], "started_at": [pd.Timestamp(started_at)],
        "finished_at": [pd.Timestamp(finished_at)], "package_version": [version],
        "input_hashes": [json.dumps(INPUT_HASHES, sort_keys=True)],
        "parameters": [json.dumps(params if params is not None else parameters(),
                                  sort_keys=True)],
        "error": [error], "source_hash": [SOURCE_HASH], "git_commit": [""]})


def write_fixture_run(out_dir, route: str = ROUTE, run_id: str = RUN_ID, *,
                      finished_at: str = FINISHED_AT, started_at: str = "2027-01-01T01:30:00Z",
                      strategies=STRATEGIES, seed: int = 7,
                      mepdg_invalid=MEPDG_INVALID) -> dict[str, pd.DataFrame]:
    """Write a succeeded run with all its datasets; returns the frames written.

    ``mepdg_invalid``: segments whose mepdg rows are outside calibration (then every route
    value is, too: a route value is valid only when every segment's result is).
    """
    rng = np.random.default_rng(seed)
    wl = _wheel_loads(rng, strategies)
    paper = _paper_damage(wl, strategies)
    profiles = _profiles(strategies, paper, tuple(mepdg_invalid))
    dmg = _damage(paper, profiles)
    ranks = _rankings(dmg, strategies)
    frames = {
        "trajectories": _trajectories(rng),
        "wheel_loads": wl,
        "comfort": _comfort(rng, strategies),
        "spectra": _spectra(strategies),
        "damage": dmg,
        "hotspots": _hotspots(profiles),
        "interventions": _interventions(dmg),
        "rankings": ranks,
        "sensitivity": _sensitivity(ranks),
        "runs": runs_frame("succeeded", started_at, finished_at,
                           params=parameters(strategies)),
    }
    datasets.write_run(out_dir, route, run_id, frames)
    return frames


def write_failed_run(out_dir, route: str = ROUTE, run_id: str = "20270102T013000Z-c3d4", *,
                     finished_at: str = "2027-01-02T01:31:05Z",
                     started_at: str = "2027-01-02T01:30:00Z",
                     error: str = "RuntimeError: SUMO: A network was not yet constructed."
                     ) -> dict[str, pd.DataFrame]:
    """Write only the runs row of a failed run (as pipeline.assess.record_failure does)."""
    frames = {"runs": runs_frame("failed", started_at, finished_at, error=error)}
    datasets.write_run(out_dir, route, run_id, frames)
    return frames
