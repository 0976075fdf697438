"""Tuning each damper law for a route: the Pareto front of road load against comfort.

``trackwear tune ROUTE_DIR`` (:func:`tune`) searches every law's own parameters
(:attr:`models.control.Law.parameters`: the commanded range c_min..c_max inside the damper's
physical range, the crossover frequencies b1 and b2, the weight u and gain G, the base damping of
``clipped-hybrid``, the passive damping of ``passive``) for the trade-off between

* the road objective: the rms dynamic tyre load [N] over the distance driven (the same quantity
  as the ``wheel_loads`` dataset's ``rms_dynamic_load_kn``), the trip-weighted mean over the
  route's service patterns, and
* the comfort objective: the lead car's Wk-weighted vertical acceleration a_w [m/s^2]
  (ISO 2631-1), or its vibration dose value VDV [m/s^1.75] when the passive crest factor exceeds
  9 (ISO 2631-1, 6.2.1; paper section 2.1), trip-weighted over the patterns likewise.

Both are minimised. The search runs on a surrogate (:class:`Surrogate`): the lead car's front
quarter car (:meth:`models.train.TrainParams.quarter_car`) driven over the route's own left
wheel track at the front wheel's chainage along each pattern's SUMO trip (one sample trip per
pattern), with the route's damper as built (``[control]`` lag, dwell and rate). Each law is
sampled by a Latin hypercube (:class:`scipy.stats.qmc.LatinHypercube`, seeded) in its parameter
box, then refined locally around its non-dominated points by Gaussian steps of shrinking size;
the front (:func:`non_dominated`) of all points, of every law and passive, is the answer. The
front's knee and its two end points, of every law and of all laws together, and every law at
its default parameters, are then run on the full train model (:func:`models.train.simulate`):
the train's objectives are the mean over all twelve wheels of the rms dynamic tyre load and the
mean over the lead car's floor points of a_w (or VDV).

The knee is the front point nearest the ideal point after scaling each objective to [0, 1] over
the front (compromise programming, Zeleny 1973); with one point it is that point.

Outputs (:func:`write_outputs`): the ``tuning`` dataset (``OUT/datasets/tuning/route=<route>/
run_id=<id>``, one row per evaluated point), ``OUT/tuning/<route>/<id>/control_laws.toml`` (the
``[[control.laws]]`` snippet of each law's knee, for pasting into ``route.toml``) and a PDF with
the Pareto chart, ``OUT/reports/<route>/<id>.pdf``. Every file is written atomically.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from models.control import (
    LAW_PARAMETERS,
    REFERENCE,
    STRATEGIES,
    ControllerOptions,
    LawParams,
    law,
)
from models.errors import InputError

__all__ = ["Surrogate", "TuneCase", "TuneResult", "bounds", "decode", "knee",
           "non_dominated", "train_objectives", "tune", "write_outputs"]

DT_S = 1e-3
"""Integration step of surrogate and train [s] (as the route runs)."""

COMFORT_EVERY = 5
"""Comfort is computed from every 5th step (200 Hz), as the route runs."""

THRESHOLD_RANGE = (0.25, 4.0)
"""Search range of b1 and b2 as multiples of the car's own 2 pi w4 and 2 pi w1."""

GAIN_RANGE = (0.0, 2.0)
"""Search range of the gain G as multiples of the damper's physical c_max."""


# --- the Pareto filter ---------------------------------------------------------------------

def non_dominated(f) -> np.ndarray:
    """Mask of the non-dominated rows of ``f`` (n points x m objectives, all minimised).

    A point is dominated when another point is no worse in every objective and better in at
    least one. Equal points do not dominate each other (both stay). NaN rows are dominated.
    """
    f = np.asarray(f, dtype=float)
    if f.ndim != 2:
        raise ValueError(f"objectives must be a 2-D array (points x objectives), got shape "
                         f"{f.shape}")
    ok = np.isfinite(f).all(axis=1)
    keep = ok.copy()
    for i in np.flatnonzero(ok):
        others = f[ok]
        le = (others <= f[i]).all(axis=1)
        lt = (others < f[i]).any(axis=1)
        if (le & lt).any():
            keep[i] = False
    return keep


def knee(f) -> int:
    """Index (into ``f``'s rows) of the knee of a front: nearest the ideal point once each
    objective is scaled to [0, 1] over the rows given (compromise programming)."""
    f = np.asarray(f, dtype=float)
    if f.ndim != 2 or not len(f):
        raise ValueError("knee needs a non-empty 2-D array of objectives")
    lo, hi = f.min(axis=0), f.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    d = np.sqrt((((f - lo) / span) ** 2).sum(axis=1))
    return int(np.argmin(d))


# --- the parameter box of each law ----------------------------------------------------------

@dataclass(frozen=True)
class Box:
    """Search range of one parameter: [low, high], searched on a log scale if ``log``."""

    low: float
    high: float
    log: bool = False

    def value(self, x: float) -> float:
        if self.log:
            return float(math.exp(math.log(self.low) + x * (math.log(self.high)
                                                            - math.log(self.low))))
        return float(self.low + x * (self.high - self.low))


def bounds(strategy: str, c_min: float, c_max: float, b1: float, b2: float) -> dict[str, Box]:
    """The search box of ``strategy``'s parameters (:attr:`models.control.Law.parameters`).

    Dampings inside the physical range [c_min, c_max] (log scale); b1, b2 over
    :data:`THRESHOLD_RANGE` times the car's own (log); u over [0, 1]; G over :data:`GAIN_RANGE`
    times c_max.
    """
    if not (0 < c_min < c_max):
        raise InputError(f"the damper's physical range must satisfy 0 < c_min < c_max to be "
                         f"searched; got {c_min!r}..{c_max!r} N s/m")
    damping = Box(c_min, c_max, True)
    boxes = {"c_passive": damping, "c_min": damping, "c_max": damping,
             "b1": Box(THRESHOLD_RANGE[0] * b1, THRESHOLD_RANGE[1] * b1, True),
             "b2": Box(THRESHOLD_RANGE[0] * b2, THRESHOLD_RANGE[1] * b2, True),
             "u": Box(0.0, 1.0), "gain": Box(GAIN_RANGE[0] * c_max, GAIN_RANGE[1] * c_max)}
    return {p: boxes[p] for p in law(strategy).parameters}


def decode(strategy: str, x, box: dict[str, Box]) -> LawParams:
    """The :class:`LawParams` of a point ``x`` of the unit cube (one coordinate per parameter
    of the law, in :attr:`Law.parameters` order). c_min and c_max are sorted."""
    names = law(strategy).parameters
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    values = {p: box[p].value(float(v)) for p, v in zip(names, x)}
    if "c_min" in values and "c_max" in values and values["c_min"] > values["c_max"]:
        values["c_min"], values["c_max"] = values["c_max"], values["c_min"]
    return LawParams(**values)


# --- the surrogate ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TuneCase:
    """One service pattern's sample trip: its trajectory frame and its trips per year."""

    pattern: str
    trips_per_year: float
    trajectory: pd.DataFrame = field(repr=False)


def _comfort(acc: np.ndarray, fs: float, metric: str) -> tuple[float, float]:
    """(a_w or VDV, crest factor) of an acceleration record (Wk weighting)."""
    from models import comfort

    aw_t = comfort.weighted_signal(acc, fs, "Wk")
    a_w = float(np.sqrt(np.mean(aw_t ** 2)))
    crest = float(comfort.crest_factor(aw_t))
    return (float(comfort.vdv(aw_t, fs)) if metric == "VDV" else a_w), crest


def _distance_rms(force: np.ndarray, speed: np.ndarray) -> float:
    """rms of ``force`` over the distance driven (weights: speed); 0 if the train never moved."""
    w = np.clip(speed, 0.0, None)
    total = float(w.sum())
    if total <= 0:
        return 0.0
    return float(np.sqrt(np.sum(force ** 2 * w) / total))


class Surrogate:
    """The lead car's front quarter car on the route: fast objectives for the search.

    Parameters
    ----------
    cfg : pipeline.config.RouteConfig
    cases : sequence of TuneCase
    controller : models.control.ControllerOptions, optional
        Default: the route's ``[control]``.
    """

    def __init__(self, cfg, cases: Sequence[TuneCase], controller: ControllerOptions | None = None):
        from models import train
        from pipeline.assess import route_road

        if not cases:
            raise InputError("tuning needs at least one sample trip (the route has no service "
                             "pattern with trips)")
        params = cfg.vehicle.train_params()
        self.params = params
        self.car = params.quarter_car(0)
        self.controller = controller or cfg.control.options()
        left, _ = route_road(cfg, track_m=params.track_m)
        offset = float(params.wheel_offset_m[0])  # the lead car's front axle behind the nose
        w = np.array([c.trips_per_year for c in cases], dtype=float)
        self.weights = w / w.sum() if w.sum() > 0 else np.full(len(cases), 1.0 / len(cases))
        self.patterns = tuple(c.pattern for c in cases)
        self.roads, self.speeds, self.outs = [], [], []
        for c in cases:
            tr = train.Trajectory.from_frame(c.trajectory, DT_S)
            x = tr.chainage - offset
            self.roads.append(np.ascontiguousarray(np.interp(x, left.chainage, left.elevation)))
            self.speeds.append(tr.speed.copy())
            self.outs.append(np.empty((8, x.size)))
        self.steps = int(sum(r.size for r in self.roads))
        _, crest = self._run("passive", None, "a_w")
        self.crest_factor = crest
        self.comfort_metric = "VDV" if crest > 9.0 else "a_w"

    def _run(self, strategy: str, law_params: LawParams | None, metric: str):
        from models import quarter_car as qc
        from models.control import strategy_code
        from models.vehicle import switching_thresholds
        from pipeline.assess import fft_length

        car, ctrl = self.car, self.controller
        b1, b2 = switching_thresholds(car)
        gain = car.c_max if ctrl.mixed_gain is None else float(ctrl.mixed_gain)
        c_p, c_lo, c_hi, b1, b2, u, gain = (law_params or LawParams()).resolve(
            car.c_passive, car.c_min, car.c_max, b1, b2, ctrl.mixed_weight, gain)
        code = strategy_code(strategy)
        hold, dwell = ctrl.hold_steps(DT_S), ctrl.dwell_steps(DT_S)
        road_vals, comfort_vals, crests, switches, seconds = [], [], [], 0, 0.0
        for road, speed, out in zip(self.roads, self.speeds, self.outs):
            sw, _ = qc._integrate(code, road, DT_S, car.m_sprung, car.m_unsprung,
                                  car.k_suspension, car.k_tyre, c_p, c_lo, c_hi, b1, b2, u,
                                  gain, hold, ctrl.damper_time_constant_s, out, dwell)
            road_vals.append(_distance_rms(out[6], speed))
            acc = out[4, ::COMFORT_EVERY]
            value, crest = _comfort(acc[:fft_length(acc.size)], 1.0 / (DT_S * COMFORT_EVERY),
                                    metric)
            comfort_vals.append(value)
            crests.append(crest)
            switches += int(sw)
            seconds += road.size * DT_S
        return ((float(np.dot(self.weights, road_vals)), float(np.dot(self.weights, comfort_vals)),
                 switches / seconds if seconds else 0.0), max(crests))

    def evaluate(self, strategy: str, law_params: LawParams | None = None
                 ) -> tuple[float, float, float]:
        """(road [N], comfort [m/s^2 or m/s^1.75], switches per second) of one setting."""
        return self._run(strategy, law_params, self.comfort_metric)[0]


def train_objectives(cfg, cases: Sequence[TuneCase], strategy: str,
                     law_params: LawParams | None, comfort_metric: str,
                     controller: ControllerOptions | None = None) -> tuple[float, float, float]:
    """The full train model's (road [N], comfort, switches per second) of one setting.

    Road: mean over the twelve wheels of the rms dynamic tyre load over the distance driven;
    comfort: mean over the lead car's floor points of a_w (or VDV); both trip-weighted over the
    cases as the surrogate's.
    """
    from models import train
    from pipeline.assess import (
        OUTPUT_EVERY,
        VEHICLE_HOLD_AT_REST,
        VEHICLE_INTEGRATOR,
        fft_length,
        route_road,
    )

    params = cfg.vehicle.train_params()
    left, right = route_road(cfg, track_m=params.track_m)
    ctrl = controller or cfg.control.options()
    w = np.array([c.trips_per_year for c in cases], dtype=float)
    w = w / w.sum() if w.sum() > 0 else np.full(len(cases), 1.0 / len(cases))
    road, comfort_v, sw, seconds = [], [], 0, 0.0
    lead = params.cars[0].name + "."
    for c in cases:
        tr = train.Trajectory.from_frame(c.trajectory, DT_S)
        res = train.simulate(params, strategy, left, right, tr, DT_S, output_every=OUTPUT_EVERY,
                             controller=ctrl, law_params=law_params,
                             integrator=VEHICLE_INTEGRATOR, hold_at_rest=VEHICLE_HOLD_AT_REST)
        road.append(float(np.mean([_distance_rms(f, res.speed)
                                   for f in res.tyre_force_dynamic])))
        idx = [i for i, n in enumerate(res.floor_point_names) if n.startswith(lead)]
        fs = 1.0 / (DT_S * OUTPUT_EVERY)
        n = fft_length(res.floor_acceleration.shape[1])
        comfort_v.append(float(np.mean([_comfort(res.floor_acceleration[i, :n], fs,
                                                 comfort_metric)[0] for i in idx])))
        sw += res.switches_total
        seconds += tr.t.size * DT_S
    return float(np.dot(w, road)), float(np.dot(w, comfort_v)), sw / seconds if seconds else 0.0


# --- the search ----------------------------------------------------------------------------

_WORKER: dict = {}


def _init_worker(cfg_path: str, cases: list[TuneCase]) -> None:
    from pipeline.config import load_route

    cfg = load_route(cfg_path)
    _WORKER["cfg"] = cfg
    _WORKER["cases"] = cases
    _WORKER["surrogate"] = Surrogate(cfg, cases)


def _ready(_: int) -> bool:
    time.sleep(0.2)  # hold the worker so that the next task starts another one
    return "surrogate" in _WORKER


def _surrogate_eval(strategy: str, values: dict) -> tuple[float, float, float]:
    return _WORKER["surrogate"].evaluate(strategy, LawParams(**values))


def _train_eval(strategy: str, values: dict, metric: str) -> tuple[float, float, float]:
    return train_objectives(_WORKER["cfg"], _WORKER["cases"], strategy, LawParams(**values),
                            metric)


@dataclass
class TuneResult:
    """One tuning run: every evaluated point, the snippet and the timings."""

    route: str
    points: pd.DataFrame                 # the tuning dataset's rows
    comfort_metric: str                  # "a_w" or "VDV"
    crest_factor: float                  # passive surrogate's
    snippet: str                         # [[control.laws]] of each law's knee
    agreement: dict                      # surrogate vs train at the default parameters
    timings: dict                        # seconds per phase, evaluations
    summary: dict = field(default_factory=dict)


def _lhs(d: int, n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    return qmc.LatinHypercube(d=d, seed=seed).random(n)


def _encode(strategy: str, lp: LawParams, box: dict[str, Box]) -> np.ndarray:
    out = []
    for p in law(strategy).parameters:
        b, v = box[p], getattr(lp, p)
        if b.log:
            out.append((math.log(v) - math.log(b.low)) / (math.log(b.high) - math.log(b.low)))
        else:
            out.append((v - b.low) / (b.high - b.low) if b.high > b.low else 0.0)
    return np.clip(np.array(out, dtype=float), 0.0, 1.0)


def rank_agreement(a: Sequence[float], b: Sequence[float]) -> dict:
    """Spearman's rho and the share of pairs ordered alike between two rankings."""
    from scipy.stats import spearmanr

    a, b = np.asarray(a, float), np.asarray(b, float)
    n = a.size
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    same = sum(1 for i, j in pairs if np.sign(a[i] - a[j]) == np.sign(b[i] - b[j]))
    rho = float(spearmanr(a, b).statistic) if n >= 3 else math.nan
    return {"spearman": rho, "pairs_alike": same / len(pairs) if pairs else math.nan,
            "pairs": len(pairs)}


def search(strategies: Sequence[str], evaluate: Callable, boxes: dict, n_per_law: dict,
           seed: int = 0, refine_share: float = 0.4, deadline: float | None = None,
           clock: Callable[[], float] = time.perf_counter, batches: int = 4) -> list[dict]:
    """Latin hypercube then local refinement per law; returns one dict per evaluated point.

    ``evaluate(jobs)`` takes a list of (strategy, values dict) and returns their objectives in
    order (so that a caller can evaluate in parallel). ``n_per_law``: evaluations per law.
    The hypercube is evaluated in ``batches`` batches (every law in each), then three rounds of
    refinement, and further rounds (smaller steps, at most :data:`MAX_ROUNDS`) while one more
    round, as long as the last, ends before ``deadline`` (a ``clock()`` value). No batch or
    round starts after the deadline, except the first batch, so that every law has points.
    """
    rng = np.random.default_rng(seed)
    points: list[dict] = []
    per_law = []
    for k, s in enumerate(strategies):
        d = len(law(s).parameters)
        n_lhs = max(2, int(round(n_per_law[s] * (1.0 - refine_share))))
        per_law.append([(s, decode(s, x, boxes[s]), "lhs")
                        for x in _lhs(d, n_lhs, seed + 101 * k)])
    for b in range(batches):
        if b and deadline is not None and clock() > deadline:
            break
        _evaluate_into(points, [j for jobs in per_law
                                for j in jobs[b * len(jobs) // batches:
                                              (b + 1) * len(jobs) // batches]], evaluate)
    # local refinement around each law's non-dominated points, step shrinking by half: three
    # rounds, and more (up to MAX_ROUNDS) while a round still fits before the deadline
    rounds = 3
    last = 0.0
    r = 0
    while r < MAX_ROUNDS:
        now = clock()
        if deadline is not None and now > deadline:
            break
        if r >= rounds and (deadline is None or now + last > deadline):
            break
        jobs = []
        sigma = 0.12 / 2 ** min(r, rounds - 1 + (r - rounds + 1) // 2)
        for s in strategies:
            n_ref = int(round(n_per_law[s] * refine_share / rounds))
            mine = [p for p in points if p["law"] == s]
            if n_ref < 1 or not mine:
                continue
            f = np.array([[p["road_surrogate_n"], p["comfort_surrogate"]] for p in mine])
            front = [mine[i] for i in np.flatnonzero(non_dominated(f))]
            for j in range(n_ref):
                base = front[j % len(front)]
                x = _encode(s, base["params"], boxes[s]) + rng.normal(0.0, sigma,
                                                                       len(law(s).parameters))
                jobs.append((s, decode(s, x, boxes[s]), f"refine{r + 1}"))
        _evaluate_into(points, jobs, evaluate)
        last = clock() - now
        r += 1
    return points


MAX_ROUNDS = 12
"""Most refinement rounds of :func:`search` (three always; more while the budget allows)."""


def _evaluate_into(points: list, jobs: list, evaluate: Callable) -> None:
    if not jobs:
        return
    res = evaluate([(s, lp.given()) for s, lp, _ in jobs])
    for (s, lp, src), (road, comfort_v, sw) in zip(jobs, res):
        points.append({"law": s, "params": lp, "source": src, "road_surrogate_n": road,
                       "comfort_surrogate": comfort_v, "switches_per_s": sw})


def _default_params(params, strategy: str, ctrl) -> LawParams:
    """The law's untuned parameters (:func:`pipeline.assess.law_defaults`)."""
    from pipeline.assess import law_defaults

    values = law_defaults(params, ctrl)
    return LawParams(**{p: values[p] for p in law(strategy).parameters})


MAX_PATTERNS = 3
"""Service patterns a tuning drives by default: the most travelled (trips per year)."""


def tune(route_dir, out_dir="out", *, budget_min: float = 10.0,
         strategies: Sequence[str] | None = None, workers: int | None = None, seed: int = 0,
         max_patterns: int = MAX_PATTERNS,
         progress: Callable[[str], None] | None = None) -> TuneResult:
    """Tune every law's parameters for the route (module docstring); returns the result.

    Parameters
    ----------
    route_dir : path
    out_dir : path
        Output root; SUMO trips are cached under ``OUT/cache/tune``.
    budget_min : float
        Wall-time budget [min] of the whole tuning (SUMO trips, search and verification); the
        number of surrogate evaluations follows from the measured cost of one. A budget too
        small for the defaults and the verification still runs those (and says so).
    strategies : sequence of str, optional
        Laws to tune (default all); passive is always included.
    workers : int, optional
        Processes (default: the machine's cores, at most 2).
    seed : int
        Seed of the Latin hypercube and the refinement steps.
    max_patterns : int
        The most travelled service patterns driven (one SUMO sample trip each), weighted by
        their trips per year; the others are left out of the objectives (default 3).
    """
    from models.vehicle import switching_thresholds
    from pipeline import assess

    say = progress or (lambda msg: None)
    if not (isinstance(budget_min, int | float) and math.isfinite(budget_min)
            and budget_min > 0):
        raise InputError(f"--budget-min must be a number of minutes > 0, got {budget_min!r}")
    if int(max_patterns) != max_patterns or max_patterns < 1:
        raise InputError(f"max_patterns must be a whole number >= 1, got {max_patterns!r}")
    strategies = tuple(dict.fromkeys(["passive", *(strategies or STRATEGIES)]))
    for s in strategies:
        law(s)
    t0 = time.perf_counter()
    plan = assess.prepare(route_dir, strategies, None, 1)
    cfg = plan.config
    workers = int(workers or min(2, os.cpu_count() or 1))
    cases = _cases(plan, Path(out_dir), workers, say, int(max_patterns))
    t_sumo = time.perf_counter() - t0
    params = cfg.vehicle.train_params()
    b1, b2 = switching_thresholds(params.quarter_car(0))
    boxes = {s: bounds(s, params.c_min, params.c_max, b1, b2) for s in strategies}
    ctrl = cfg.control.options()
    defaults = {s: _default_params(params, s, ctrl) for s in strategies}

    say(f"surrogate: the lead car's front quarter car over {len(cases)} pattern trip(s) "
        f"({', '.join(c.pattern for c in cases)})")
    t1 = time.perf_counter()
    sur = Surrogate(cfg, cases)
    t2 = time.perf_counter()
    sur.evaluate(strategies[-1])
    t_eval = max(time.perf_counter() - t2, 1e-3)
    t_build = t2 - t1
    with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                             initargs=(str(cfg.path), list(cases))) as pool:
        def evaluate(jobs):
            return list(pool.map(_surrogate_eval, [j[0] for j in jobs], [j[1] for j in jobs]))

        def on_train(rows_params):
            return list(pool.map(_train_eval, [r[0] for r in rows_params],
                                 [r[1] for r in rows_params],
                                 [sur.comfort_metric] * len(rows_params)))

        # 1. every law at its default parameters, on both models (the agreement)
        say(f"defaults: {len(strategies)} laws on the surrogate and the train model")
        list(pool.map(_ready, range(workers)))  # start the workers (their surrogates built)
        t3 = time.perf_counter()
        default_pts: list[dict] = []
        _evaluate_into(default_pts, [(s, defaults[s], "default") for s in strategies], evaluate)
        t_sur_phase = time.perf_counter() - t3
        # what one evaluation costs a worker while all workers run (memory bandwidth shared)
        t_eval = max(t_eval, t_sur_phase * workers / len(strategies))
        train_default = on_train([(s, defaults[s].given()) for s in strategies])
        t_train_one = (time.perf_counter() - t3 - t_sur_phase) * workers / len(strategies)
        for p, tr in zip(default_pts, train_default):
            p["road_train_n"], p["comfort_train"], p["switches_train_per_s"] = tr
        # 2. the budget: the search gets what the verification (3 points per law and 3 of
        # the front of all laws, on the train, with a margin) and the writing leave
        t4 = time.perf_counter()
        remaining = budget_min * 60.0 - (t4 - t0) - 10.0
        margin = 1.3
        verify_s = margin * (3 * len(strategies) + 3) * t_train_one / workers
        ends = remaining - verify_s > 0.2 * remaining
        if not ends:  # the budget is short: verify each law's knee and the front's 3 points
            verify_s = margin * (len(strategies) + 3) * t_train_one / workers
            say(f"budget: {remaining / 60:.1f} min left; verifying each law's knee only "
                f"(its end points too would need about {3 * verify_s / 60:.1f} min)")
        search_s = max(remaining - verify_s, 0.0)
        if search_s <= 0:
            say(f"budget: {budget_min:g} min is spent; the search runs one batch (at least 4 "
                "evaluations per parameter of each law) and overruns the budget")
        n_total = int(search_s * workers / t_eval)
        dims = {s: len(law(s).parameters) for s in strategies}
        share = sum(dims.values())
        n_per_law = {s: max(4 * dims[s], int(n_total * dims[s] / share)) for s in strategies}
        say(f"search: up to {sum(n_per_law.values())} surrogate evaluations of about "
            f"{t_eval:.2f} s on {workers} worker(s), until {search_s / 60:.1f} min have passed; "
            f"a train run of the {len(cases)} trip(s) takes about {t_train_one:.1f} s")
        points = search(strategies, evaluate, boxes, n_per_law, seed=seed,
                        deadline=t4 + search_s)
        t5 = time.perf_counter()
        frame = _frame(default_pts + points, sur.comfort_metric)
        # 3. verify knees and end points on the train
        todo = _to_verify(frame, ends)
        say(f"verify: {len(todo)} front points on the train model")
        tr = on_train([(frame.loc[i, "law"], _values(frame.loc[i])) for i in todo])
        for i, (road, comf, sw) in zip(todo, tr):
            frame.loc[i, ["road_train_n", "comfort_train", "switches_train_per_s"]] = (
                road, comf, sw)
            frame.loc[i, "verified"] = True
        t6 = time.perf_counter()
    agreement = agreement_of(frame)
    timings = {"sumo_s": t_sumo, "surrogate_build_s": t_build, "surrogate_eval_s": t_eval,
               "train_eval_s": t_train_one, "defaults_s": t4 - t3, "search_s": t5 - t4,
               "verify_s": t6 - t5, "total_s": time.perf_counter() - t0,
               "evaluations": int(len(frame)),
               "train_runs": int(frame["verified"].sum()), "workers": workers,
               "steps_per_eval": sur.steps, "patterns": [c.pattern for c in cases],
               "budget_min": float(budget_min)}
    result = TuneResult(route=cfg.name, points=frame, comfort_metric=sur.comfort_metric,
                        crest_factor=sur.crest_factor, snippet=snippet(frame, cfg.name),
                        agreement=agreement, timings=timings)
    result.summary = summarise(frame)
    return result


def _cases(plan, out_dir: Path, workers: int, say,
           max_patterns: int | None = None) -> list[TuneCase]:
    """Trip 0 of the ``max_patterns`` most travelled patterns (all if None), from SUMO (cached
    under ``OUT/cache/tune`` by the inputs' hashes and the trip's arguments)."""
    from pipeline import assess
    from pipeline.atomic import atomic_write

    cache = out_dir / "cache" / "tune"
    per_year = dict(zip(plan.patterns["pattern"], plan.patterns["trips_per_year"]))
    jobs = [j for j in plan.traffic_jobs if j["trip"] == 0]
    jobs = sorted(jobs, key=lambda j: -float(per_year.get(j["pattern"], 0.0)))[:max_patterns]
    keys = [assess.provenance_key("tune-traffic", plan.stage_hashes["traffic"], j["pattern"],
                                  j["seed"], j["vehicles_per_hour"],
                                  sorted(j["dwell_s"].items()))
            for j in jobs]
    frames: dict[int, pd.DataFrame] = {}
    missing = []
    for i, k in enumerate(keys):
        f = cache / f"{k}.parquet"
        if f.is_file():
            frames[i] = pd.read_parquet(f)
        else:
            missing.append(i)
    if missing:
        say(f"SUMO: {len(missing)} pattern trip(s) ({workers} worker(s))")
        import functools

        run = functools.partial(assess.run_traffic, plan.config.sumo)
        with ProcessPoolExecutor(max_workers=workers, max_tasks_per_child=1) as pool:
            for i, df in zip(missing, pool.map(run, [jobs[i] for i in missing])):
                frames[i] = df
                cache.mkdir(parents=True, exist_ok=True)
                with atomic_write(cache / f"{keys[i]}.parquet") as tmp:
                    df.to_parquet(tmp, index=False)
    return [TuneCase(j["pattern"], float(per_year.get(j["pattern"], 0.0)), frames[i])
            for i, j in enumerate(jobs)]


def _values(row) -> dict:
    return {p: float(row[p]) for p in law(row["law"]).parameters}


def _frame(points: list[dict], metric: str) -> pd.DataFrame:
    rows = []
    for k, p in enumerate(points):
        lp = p["params"]
        rows.append({"law": p["law"], "point": k, "source": p["source"],
                     **{f: (getattr(lp, f) if getattr(lp, f) is not None else math.nan)
                        for f in LAW_PARAMETERS},
                     "road_surrogate_n": p["road_surrogate_n"],
                     "comfort_surrogate": p["comfort_surrogate"],
                     "switches_surrogate_per_s": p["switches_per_s"],
                     "road_train_n": p.get("road_train_n", math.nan),
                     "comfort_train": p.get("comfort_train", math.nan),
                     "switches_train_per_s": p.get("switches_train_per_s", math.nan),
                     "comfort_metric": metric,
                     "verified": "road_train_n" in p})
    df = pd.DataFrame(rows)
    f = df[["road_surrogate_n", "comfort_surrogate"]].to_numpy(float)
    df["dominated"] = ~non_dominated(f)
    df["dominated_in_law"] = True
    df["role"] = ""
    for _s, g in df.groupby("law", sort=False):
        nd = non_dominated(g[["road_surrogate_n", "comfort_surrogate"]].to_numpy(float))
        df.loc[g.index, "dominated_in_law"] = ~nd
    return df


def _roles(front: pd.DataFrame) -> dict[int, list[str]]:
    """index -> roles (best_road, best_comfort, knee) of a front's points."""
    if front.empty:
        return {}
    f = front[["road_surrogate_n", "comfort_surrogate"]].to_numpy(float)
    out: dict[int, list[str]] = {}
    for i, role in ((int(np.argmin(f[:, 0])), "best_road"),
                    (int(np.argmin(f[:, 1])), "best_comfort"), (knee(f), "knee")):
        out.setdefault(front.index[i], []).append(role)
    return out


def has_role(roles: pd.Series, role: str) -> pd.Series:
    """Which rows' ``role`` (roles joined by ';') include ``role``."""
    return roles.fillna("").str.split(";").apply(lambda r: role in r)


def _to_verify(frame: pd.DataFrame, ends: bool = True) -> list[int]:
    """Rows to run on the train: each law's knee (and end points if ``ends``), and the knee
    and end points of the front of all laws.

    Sets ``role`` (roles joined by ';': knee, best_road, best_comfort of the law's front,
    front_* of the front of all laws)."""
    roles: dict[int, list[str]] = {}
    verify: dict[int, None] = {}
    for _s, g in frame.groupby("law", sort=False):
        for i, r in _roles(g[~g["dominated_in_law"]]).items():
            roles.setdefault(i, []).extend(r)
            if ends or "knee" in r:
                verify[i] = None
    for i, r in _roles(frame[~frame["dominated"]]).items():
        roles.setdefault(i, []).extend("front_" + x for x in r)
        verify[i] = None
    for i, r in roles.items():
        frame.loc[i, "role"] = ";".join(r)
    return [i for i in verify if not bool(frame.loc[i, "verified"])]


def agreement_of(frame: pd.DataFrame) -> dict:
    """Surrogate against train rankings of the laws at their default parameters."""
    d = frame[(frame["source"] == "default") & frame["verified"].astype(bool)]
    return {"road": rank_agreement(d["road_surrogate_n"], d["road_train_n"]),
            "comfort": rank_agreement(d["comfort_surrogate"], d["comfort_train"]),
            "strategies": list(d["law"])}


def latest(out_dir, route: str) -> tuple[str, pd.DataFrame] | None:
    """(run id, rows) of the route's latest tuning run in ``OUT/datasets/tuning``, or None."""
    from pipeline import datasets

    df = datasets.read(out_dir, "tuning", route)
    if df.empty:
        return None
    run_id = max(df["run_id"].astype(str))
    rows = df[df["run_id"] == run_id].drop(columns=["route", "run_id"])
    return run_id, rows.sort_values("point", kind="stable").reset_index(drop=True)


def summarise(frame: pd.DataFrame) -> dict:
    """Does any setting beat passive (its default) on both objectives, on which model?"""
    ref = frame[(frame["law"] == "passive") & (frame["source"] == "default")]
    if ref.empty:
        return {}
    r = ref.iloc[0]
    out = {"passive_road_surrogate_n": float(r["road_surrogate_n"]),
           "passive_comfort_surrogate": float(r["comfort_surrogate"]),
           "passive_road_train_n": float(r["road_train_n"]),
           "passive_comfort_train": float(r["comfort_train"])}
    both = frame[(frame["road_surrogate_n"] < r["road_surrogate_n"])
                 & (frame["comfort_surrogate"] < r["comfort_surrogate"])
                 & (frame["law"] != "passive")]
    out["beats_passive_surrogate"] = sorted(set(both["law"]))
    v = frame[frame["verified"] & (frame["road_train_n"] < r["road_train_n"])
              & (frame["comfort_train"] < r["comfort_train"]) & (frame["law"] != "passive")]
    out["beats_passive_train"] = sorted(set(v["law"]))
    return out


def snippet(frame: pd.DataFrame, route: str) -> str:
    """``[[control.laws]]`` of each law's knee (verified on the train), for ``route.toml``."""
    lines = [f"# Tuned damper law parameters for route {route!r} (trackwear tune): each law's",
             "# knee of its Pareto front (road: rms dynamic tyre load; comfort: lead-car "
             f"{frame['comfort_metric'].iloc[0]}).",
             "# Paste into route.toml; `trackwear run` then uses them for these strategies."]
    for s, g in frame.groupby("law", sort=False):
        k = g[has_role(g["role"], "knee")]
        if k.empty:
            continue
        row = k.iloc[0]
        lines.append("")
        lines.append(f"# {s}: surrogate road {row['road_surrogate_n']:.1f} N, comfort "
                     f"{row['comfort_surrogate']:.4f}; train road "
                     f"{row['road_train_n']:.1f} N, comfort {row['comfort_train']:.4f}")
        # the reference stays the vehicle's own passive damper unless the user says otherwise
        mark = "# " if s == REFERENCE else ""
        if mark:
            lines.append("# (passive is the reference every reduction is measured against: "
                         "its knee is left commented out)")
        lines.append(f"{mark}[[control.laws]]")
        lines.append(f'{mark}strategy = "{s}"')
        for p in law(s).parameters:
            v = float(row[p])
            lines.append(mark + (f"{p} = {v:.4f}" if p == "u" else f"{p} = {v:.6g}"))
    return "\n".join(lines) + "\n"


def write_outputs(out_dir, result: TuneResult, run_id: str) -> dict[str, Path]:
    """The tuning dataset, the snippet and the PDF of one tuning run (each atomically)."""
    from pipeline import datasets
    from pipeline.atomic import atomic_write

    datasets.check_name("run_id", run_id)
    out_dir = Path(out_dir)
    frame = result.points.copy()
    from pipeline.schemas import COLUMNS

    datasets.write_run(out_dir, result.route, run_id,
                       {"tuning": frame[[c for c, *_ in COLUMNS["tuning"]]]})
    folder = out_dir / "tuning" / result.route / run_id
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_write(folder / "control_laws.toml") as tmp:
        tmp.write_text(result.snippet, encoding="utf-8")
    with atomic_write(folder / "summary.json") as tmp:
        tmp.write_text(json.dumps(
            {"route": result.route, "run_id": run_id, "comfort_metric": result.comfort_metric,
             "crest_factor": result.crest_factor, "agreement": result.agreement,
             "timings": result.timings, "summary": result.summary}, indent=2, default=float),
            encoding="utf-8")
    from reports.tuning_report import render_pdf

    pdf = out_dir / "reports" / result.route / f"{run_id}.pdf"
    pdf.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(pdf) as tmp:
        tmp.write_bytes(render_pdf(result, run_id))
    return {"dataset": datasets.partition_dir(out_dir, "tuning", result.route, run_id),
            "snippet": folder / "control_laws.toml", "summary": folder / "summary.json",
            "report": pdf}
