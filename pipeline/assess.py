"""The assessment of one route, as plain stages over files and frames (no Prefect here).

    route.toml -> timetable patterns and passes -> SUMO trajectories
               -> vehicle simulation per (pattern, strategy, seed) on the route's fixed road
               -> per segment, per wheel load statistics -> damage per segment, strategy, horizon
               -> comfort and spectra per pattern and strategy

:func:`assess` runs them in order with any ``map``-like executor; ``flows/`` wraps the same
stages in Prefect tasks.

Conventions (each is documented where it is computed):

* The road of a route is fixed: generated from ``[road].seed`` with each segment's ISO 8608 class
  (or read from ``[road].profile_csv``), so every pass of the same train meets the same spots.
* Per-segment wheel loads are rms over *distance* (samples weighted by the distance travelled),
  so a train standing at a stop does not dilute the rms of the segment it stands on.
* Damage: every axle of every pass is a load repetition. For each segment, each axle and each
  service pattern a load block (passes, sigma_v) is formed with eq 7, P_s = the axle's static
  load and P_d = the sum of its two wheels' rms dynamic loads (the paper's Table 9 convention,
  section 5.3), and the blocks are accumulated by strain hardening (equivalent passes).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from models import comfort as comfort_model
from models import pavement
from models import road as road_model
from models.control import STRATEGIES, strategy_code
from models.errors import InputError
from pipeline.config import RouteConfig, Segment, SumoConfig

ROAD_LEAD_M = 60.0
"""Road generated before chainage 0 [m]: the train's rear wheels start ~30 m behind its front."""

ROAD_TAIL_M = 60.0
"""Road generated after the last segment [m]."""

CROSSFADE_M = 5.0
"""Length over which the roughness scale changes between segments of different class [m]."""

SPECTRUM_BAND_HZ = (0.45, 22.4)
"""1/3-octave bands of the spectra dataset (0.5 to 20 Hz centres), covering the paper's Fig. 17."""

EXPOSURE_S = 8 * 3600.0
"""Exposure time of eVDV (eq 2) [s]: 8 h, the paper's."""


# --- road ----------------------------------------------------------------------------------

def route_road(cfg: RouteConfig, track_m: float = 2.65):
    """Left and right wheel-track profiles of the route, fixed by its seed (or measured).

    Generated: one two-track profile with unit G_d(n0) from ``[road].seed``, scaled per segment
    by sqrt(G_d(n0) of its ISO 8608 class) with a linear cross-fade of :data:`CROSSFADE_M` at
    class changes. Chainage runs from -:data:`ROAD_LEAD_M` to the route end +
    :data:`ROAD_TAIL_M`; the lead and tail use the first and last segment's class.

    Measured: ``profile_csv`` with columns chainage_m, left_m, right_m [m].
    """
    road = cfg.road
    if road.profile_csv is not None:
        return read_profile_csv(road.profile_csv)
    return _generated_road(road, cfg.length_m, float(track_m), tuple(cfg.segments))


@functools.lru_cache(maxsize=2)
def _generated_road(road, length_m: float, track_m: float, segments: tuple[Segment, ...]):
    """:func:`route_road`'s generated profiles, kept per process: every vehicle run of a
    route rolls the same road, and synthesising an 18 km pair costs about 0.15 s (a run's 4 %).
    The arrays are read-only (shared by the runs)."""
    length = length_m + ROAD_LEAD_M + ROAD_TAIL_M
    left, right = road_model.two_tracks(length, road.dx_m, "A", seed=road.seed, track_m=track_m,
                                        gd0=1.0)
    x = left.chainage - ROAD_LEAD_M
    scale = roughness_scale(x, segments)
    mk = road_model.RoadProfile
    out = (mk(chainage=x, elevation=left.elevation * scale, road_class=None, seed=road.seed,
              n_min=left.n_min, n_max=left.n_max),
           mk(chainage=x, elevation=right.elevation * scale, road_class=None, seed=road.seed,
              n_min=left.n_min, n_max=left.n_max))
    for prof in out:
        prof.chainage.setflags(write=False)
        prof.elevation.setflags(write=False)
    return out


def roughness_scale(x: np.ndarray, segments: Sequence[Segment]) -> np.ndarray:
    """sqrt(G_d(n0)) of each chainage's segment class [m^1.5], cross-faded at class changes."""
    edges = [s.chainage_start_m for s in segments] + [segments[-1].chainage_end_m]
    amp = np.array([math.sqrt(road_model.ISO8608_GD0[s.road_class]) for s in segments])
    # piecewise-constant with linear ramps of CROSSFADE_M centred on each boundary
    xp, fp = [x[0] - 1.0], [amp[0]]
    for i in range(1, len(segments)):
        b = edges[i]
        xp += [b - CROSSFADE_M / 2, b + CROSSFADE_M / 2]
        fp += [amp[i - 1], amp[i]]
    xp.append(x[-1] + 1.0)
    fp.append(amp[-1])
    return np.interp(x, xp, fp)


def read_profile_csv(path):
    """A measured two-track profile: CSV with columns chainage_m, left_m, right_m [m]."""
    df = pd.read_csv(path)
    need = ["chainage_m", "left_m", "right_m"]
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; required {need}, "
                         f"found {list(df.columns)}")
    for c in need:
        bad = ~np.isfinite(pd.to_numeric(df[c], errors="coerce").to_numpy())
        if bad.any():
            row = int(np.argmax(bad)) + 2  # header is line 1
            raise InputError(f"{path}: line {row}: field '{c}' is {df[c].iloc[row - 2]!r}; "
                             "expected a number [m]")
    left = road_model.RoadProfile.from_arrays(df["chainage_m"], df["left_m"])
    right = road_model.RoadProfile.from_arrays(df["chainage_m"], df["right_m"])
    return left, right


# --- per-segment wheel loads -----------------------------------------------------------------

def segment_wheel_loads(wheel_chainage: np.ndarray, tyre_force_dynamic: np.ndarray,
                        wheel_names: Sequence[str], static_wheel_load: np.ndarray,
                        segments: Sequence[Segment]) -> pd.DataFrame:
    """Rms and max dynamic tyre force of each wheel over each segment.

    Parameters
    ----------
    wheel_chainage : ndarray, wheels x samples
        Chainage of each wheel's contact point [m], non-decreasing in time.
    tyre_force_dynamic : ndarray, wheels x samples
        Dynamic tyre force [N].
    wheel_names : sequence of str
    static_wheel_load : ndarray
        Static load per wheel [N].
    segments : sequence of Segment

    Returns
    -------
    DataFrame
        segment_id, wheel, static_load_kn, rms_dynamic_load_kn, max_dynamic_load_kn, dlc.
        Segments a wheel did not cover are left out.

    Notes
    -----
    The rms is over distance: sample i weighs the distance the wheel moves in that sample, so
    standing time does not count and each metre of road counts once per pass.
    """
    wc = np.asarray(wheel_chainage, dtype=float)
    f = np.asarray(tyre_force_dynamic, dtype=float)
    if wc.shape != f.shape or wc.shape[0] != len(wheel_names):
        raise ValueError(f"wheel_chainage {wc.shape} and tyre_force_dynamic {f.shape} must both "
                         f"be wheels ({len(wheel_names)}) x samples")
    if np.any(np.diff(wc, axis=1) < 0):
        raise ValueError("wheel_chainage must not decrease in time")
    ds = np.diff(wc, axis=1, append=wc[:, -1:])
    ds = np.clip(ds, 0.0, None)
    starts = np.array([s.chainage_start_m for s in segments])
    ends = np.array([s.chainage_end_m for s in segments])
    nw, ns = len(wheel_names), len(segments)
    dist = np.zeros((nw, ns))
    f2 = np.zeros((nw, ns))
    fmax = np.full((nw, ns), -np.inf)
    for w in range(nw):
        # chainage never decreases, so each segment is one slice of the samples
        lo = np.searchsorted(wc[w], starts, side="left")
        hi = np.searchsorted(wc[w], ends, side="left")
        for k, (i0, i1) in enumerate(zip(lo, hi)):
            d = ds[w, i0:i1]
            dist[w, k] = d.sum()
            fw = f[w, i0:i1]
            # np.sum, not np.dot: BLAS may sum in another order in another process, and a
            # re-run must give identical bytes
            f2[w, k] = np.sum(fw * fw * d)
            if np.any(d > 0):
                fmax[w, k] = np.max(fw[d > 0])
    return segment_wheel_loads_from_sums(dist, f2, fmax, wheel_names, static_wheel_load,
                                         segments)


def segment_wheel_loads_from_sums(distance_m: np.ndarray, force2_distance_n2_m: np.ndarray,
                                  max_force_n: np.ndarray, wheel_names: Sequence[str],
                                  static_wheel_load: np.ndarray,
                                  segments: Sequence[Segment]) -> pd.DataFrame:
    """The rows of :func:`segment_wheel_loads` from each wheel's per-segment sums of ds and
    F^2 ds and its largest F (wheels x segments; formed from the stored series, or by the
    train kernel in its loop, :class:`models.train.LoadSums`, ``segment_*``)."""
    rows = []
    for w, name in enumerate(wheel_names):
        static = float(static_wheel_load[w])
        for k, s in enumerate(segments):
            dist = float(distance_m[w, k])
            if dist <= 0.5 * s.length_m:
                continue  # the wheel did not run over most of this segment
            rms = math.sqrt(float(force2_distance_n2_m[w, k]) / dist)
            mx = float(max_force_n[w, k])
            rows.append((s.id, name, static / 1e3, rms / 1e3, mx / 1e3, rms / static))
    return pd.DataFrame(rows, columns=["segment_id", "wheel", "static_load_kn",
                                       "rms_dynamic_load_kn", "max_dynamic_load_kn", "dlc"])


# --- comfort and spectra ----------------------------------------------------------------------

def comfort_rows(floor_acceleration: np.ndarray, fs_hz: float, point_names: Sequence[str],
                 exposure_s: float = EXPOSURE_S) -> pd.DataFrame:
    """Comfort measures per floor point (models.comfort.comfort_summary, Wk, 0.45-14 Hz)."""
    rows = []
    for p, name in enumerate(point_names):
        cs = comfort_model.comfort_summary(np.asarray(floor_acceleration[p]), fs_hz, "Wk",
                                           exposure_s=exposure_s, band=(0.45, 14.0))
        rows.append((name, cs.a_w, cs.evdv, cs.vdv, cs.crest_factor, cs.l_aw_db,
                     "; ".join(cs.reactions)))
    return pd.DataFrame(rows, columns=["point", "a_w_m_s2", "evdv", "vdv", "crest_factor",
                                       "l_aw_db", "reaction"])


def spectra_rows(floor_acceleration: np.ndarray, fs_hz: float,
                 point_names: Sequence[str]) -> pd.DataFrame:
    """Unweighted 1/3-octave band rms of the floor acceleration per point (paper Fig. 17)."""
    centres, _, _ = comfort_model.third_octave_bands(*SPECTRUM_BAND_HZ)
    rms = comfort_model.band_rms(np.asarray(floor_acceleration), fs_hz, centres)
    rows = []
    for p, name in enumerate(point_names):
        for c, v in zip(centres, rms[p]):
            rows.append((name, float(c), float(v)))
    return pd.DataFrame(rows, columns=["point", "band_center_hz", "band_rms_m_s2"])


SPECTRA_KEYS = ("pattern", "strategy", "point", "band_center_hz")
"""What a row of the run's ``spectra`` dataset is per: its trips (seeds) are pooled."""


def spectra_over_trips(spectra: pd.DataFrame) -> pd.DataFrame:
    """Pool the per-trip band rms over the trips: ``sqrt(mean(rms**2))`` per pattern,
    strategy, point and band (the rms of the trips' signals taken together, equal lengths).

    Groups are in order of first appearance, one row each; rows with a missing key are
    dropped (as ``groupby``). Each group's squares are summed in its row order, one position
    of every group at a time, so for groups of up to 7 trips the values equal
    ``np.sqrt(np.mean(np.square(v)))`` bit for bit (numpy sums fewer than 8 values in order;
    beyond, its pairwise sum may differ in the last bit). That per-group ``apply`` took 4.2 s
    for the demo's 9 180 groups.
    """
    keys = list(SPECTRA_KEYS)
    codes = spectra.groupby(keys, sort=False).ngroup().to_numpy()
    rows = np.flatnonzero(codes >= 0)
    rows = rows[np.argsort(codes[rows], kind="stable")]
    grouped = codes[rows]
    if rows.size == 0:
        return spectra.loc[[], [*keys, "band_rms_m_s2"]].reset_index(drop=True)
    starts = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]])
    squares = np.square(spectra["band_rms_m_s2"].to_numpy(dtype=float)[rows])
    counts = np.diff(np.r_[starts, rows.size])
    total = squares[starts]
    for j in range(1, int(counts.max())):
        more = np.flatnonzero(counts > j)
        total[more] += squares[starts[more] + j]
    out = spectra[keys].iloc[rows[starts]].reset_index(drop=True)
    out["band_rms_m_s2"] = np.sqrt(total / counts)
    return out


# --- damage ------------------------------------------------------------------------------------

def axle_of(wheel: str) -> str:
    """'car1.axle2.left' -> 'car1.axle2'."""
    return wheel.rsplit(".", 1)[0]


def segment_model(seg: Segment, base: pavement.PavementModel | None = None):
    """The pavement coefficients of a segment: the paper's regression with its h, r and B."""
    base = base or pavement.PavementModel.from_paper()
    return dataclasses.replace(base, h_m=seg.slab_thickness_m, r_m=seg.stiffness_radius_m,
                               b=seg.b, cbr_class=seg.cbr_class)


def damage_frame(segments: Sequence[Segment], wheel_loads: pd.DataFrame,
                 pattern_passes: pd.DataFrame, strategies: Sequence[str],
                 base_model: pavement.PavementModel | None = None) -> pd.DataFrame:
    """Permanent deformation per segment, strategy and horizon.

    Parameters
    ----------
    segments : sequence of Segment
    wheel_loads : DataFrame
        Rows of :func:`segment_wheel_loads` with ``pattern``, ``strategy`` and ``seed`` columns.
    pattern_passes : DataFrame
        pattern, horizon_years, passes: train passes of each pattern within each horizon.
    strategies : sequence of str
        In output order; "passive" is the reference of ``reduction_vs_passive_pct``.

    Returns
    -------
    DataFrame with the columns of the ``damage`` dataset.

    Notes
    -----
    For each (segment, strategy) and each (pattern, axle), P_d is the mean over seeds of the
    sum of the axle's two wheels' rms dynamic loads and P_s its static load [kN]; sigma_v by
    eq 7 with the segment's h and r; the blocks (passes of the pattern, sigma_v) of all axles and
    patterns are accumulated by strain hardening (``models.pavement.accumulate_deformation_mm``).
    The ``static_load_kn``, ``dynamic_load_kn`` and ``sigma_v_kpa`` columns are those of the
    governing block (highest stress); ``passes`` are train passes; ``valid`` is False when any
    block or the result is outside the deformation law's calibrated range.
    """
    wl = wheel_loads.copy()
    wl["axle"] = wl["wheel"].map(axle_of)
    per_wheel = (wl.groupby(["strategy", "segment_id", "pattern", "wheel", "axle"], sort=False)
                 [["static_load_kn", "rms_dynamic_load_kn"]].mean().reset_index())
    per_axle = (per_wheel.groupby(["strategy", "segment_id", "pattern", "axle"], sort=False)
                [["static_load_kn", "rms_dynamic_load_kn"]].sum().reset_index())
    horizons = sorted(pattern_passes["horizon_years"].unique())
    pp = pattern_passes.set_index(["pattern", "horizon_years"])["passes"]
    total = pattern_passes.groupby("horizon_years")["passes"].sum()
    rows = []
    for seg in segments:
        model = segment_model(seg, base_model)
        for strat in strategies:
            sub = per_axle[(per_axle.segment_id == seg.id) & (per_axle.strategy == strat)]
            if sub.empty:
                continue
            stress = pavement.axle_stress_kpa(
                (sub.static_load_kn + sub.rms_dynamic_load_kn).to_numpy(), model)
            gov = int(np.argmax(stress))
            for h in horizons:
                blocks = [(float(pp.get((pat, h), 0.0)), float(s))
                          for pat, s in zip(sub.pattern, stress)]
                res = pavement.accumulate_deformation_mm(blocks, model)
                rows.append((strat, seg.id, seg.chainage_start_m, seg.chainage_end_m, int(h),
                             int(round(total[h])), float(sub.static_load_kn.iloc[gov]),
                             float(sub.rms_dynamic_load_kn.iloc[gov]), float(stress[gov]),
                             res.delta_p_mm, bool(res.valid)))
    df = pd.DataFrame(rows, columns=["strategy", "segment_id", "chainage_start_m",
                                     "chainage_end_m", "horizon_years", "passes",
                                     "static_load_kn", "dynamic_load_kn", "sigma_v_kpa",
                                     "delta_p_mm", "valid"])
    ref = df[df.strategy == "passive"].set_index(["segment_id", "horizon_years"])["delta_p_mm"]
    key = list(zip(df.segment_id, df.horizon_years))
    base = np.array([ref.get(k, np.nan) for k in key])
    from pipeline.damage import reduction_pct

    df["reduction_vs_passive_pct"] = reduction_pct(df["delta_p_mm"].to_numpy(), base)
    return df[["strategy", "segment_id", "chainage_start_m", "chainage_end_m", "horizon_years",
               "passes", "static_load_kn", "dynamic_load_kn", "sigma_v_kpa", "delta_p_mm",
               "reduction_vs_passive_pct", "valid"]]


def check_strategies(strategies: Iterable[str]) -> tuple[str, ...]:
    """Validate strategy names (order kept, duplicates dropped); passive is always included."""
    out = []
    for s in strategies:
        strategy_code(s)
        key = s.strip().lower()
        if key not in out:
            out.append(key)
    if "passive" not in out:
        out.insert(0, "passive")
    return tuple(out)


# --- orchestration stages ------------------------------------------------------------------

def package_version() -> str:
    """Installed trackwear version (part of every cache key and run record)."""
    from pipeline import provenance

    return provenance.package_version()


def _canonical(obj, base: Path):
    """A JSON-ready copy of a config part: dataclasses as dicts, paths relative to ``base``."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _canonical(getattr(obj, f.name), base) for f in dataclasses.fields(obj)}
    if isinstance(obj, Path):
        try:
            return obj.relative_to(base).as_posix()
        except ValueError:
            return str(obj)
    if isinstance(obj, dict):
        return {str(k): _canonical(v, base) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_canonical(v, base) for v in obj]
    if isinstance(obj, float | int | str | bool) or obj is None:
        return obj
    return str(obj)


def _sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def stage_hashes(cfg: RouteConfig) -> dict[str, dict[str, str]]:
    """Fingerprints of what each simulation stage reads, for its cache key.

    ``traffic``: the ``[sumo]`` section as loaded and the contents of its network and demand
    files (a trip's pattern, demand, dwells and seed are in its job). ``vehicle``: the trip's
    (traffic), plus ``[vehicle]``, ``[road]`` (and a measured profile's contents),
    ``[control]``, the segments' bounds and road classes (they scale the road's roughness and
    bound the wheel-load rows) and the damage stage's wheel-path resolution (the vehicle run
    averages its loads over it). Pavement structures, damage models, timetable horizons and
    anything else only the damage stage or the report reads are not in either, so a change
    there recomputes no simulation.
    """
    base = cfg.route_dir
    files = {}
    for p in cfg.sumo.files():
        files[_canonical(p, base)] = hashlib.sha256(p.read_bytes()).hexdigest()
    traffic = {**files, "[sumo]": _sha(_canonical(cfg.sumo, base))}
    vehicle = dict(traffic)
    if cfg.road.profile_csv is not None:
        p = cfg.road.profile_csv
        vehicle[_canonical(p, base)] = hashlib.sha256(p.read_bytes()).hexdigest()
    vehicle.update({
        "[vehicle]": _sha(_canonical(cfg.vehicle, base)),
        "[road]": _sha(_canonical(cfg.road, base)),
        "[control]": _sha(_canonical(cfg.control, base)),
        "[[segments]]": _sha([[s.id, s.chainage_start_m, s.chainage_end_m, s.road_class]
                              for s in cfg.segments]),
        "damage.resolution_m": repr(float(cfg.damage.resolution_m)),
    })
    return {"traffic": traffic, "vehicle": vehicle}


def provenance_key(task_name: str, input_hashes: dict, *parts) -> str:
    """Cache key of a simulation task: the inputs, the code's hash, the version, the arguments
    (:func:`pipeline.provenance.cache_key`)."""
    from pipeline import provenance

    return provenance.cache_key(task_name, input_hashes, *parts)


def trip_seed(route: str, pattern: str, trip: int) -> int:
    """Deterministic seed of sample trip ``trip`` of a pattern (stable across runs and hosts)."""
    h = hashlib.sha256(f"{route}|{pattern}|{trip}".encode()).digest()
    return int.from_bytes(h[:4], "little") % (2**31 - 1)


@dataclass(frozen=True)
class Plan:
    """What a run of one route will compute: its typed configuration, patterns, passes, jobs."""

    config: RouteConfig
    strategies: tuple[str, ...]
    years: tuple[int, ...]
    seeds: int
    patterns: pd.DataFrame          # one row per service pattern
    pattern_passes: pd.DataFrame    # pattern, horizon_years, passes
    traffic_jobs: tuple[dict, ...]  # pattern, day_type, band, vehicles_per_hour, dwell_s, trip, seed
    input_hashes: dict
    parameters: dict
    stage_hashes: dict = dataclasses.field(default_factory=dict)
    """``{"traffic": {...}, "vehicle": {...}}``: what each simulation stage reads
    (:func:`stage_hashes`), the inputs of its cache key."""

    @property
    def route(self) -> str:
        return self.config.name

    @property
    def route_dir(self) -> str:
        return str(self.config.route_dir)



def prepare(route_dir, strategies: Sequence[str] = STRATEGIES, years: Sequence[int] | None = None,
            seeds: int | None = None) -> Plan:
    """Read and check the route, its timetable and its passes; list the simulation jobs.

    Every check ``run`` depends on happens here, before anything is fanned out or written.

    Parameters
    ----------
    route_dir : path
        Folder with ``route.toml``.
    strategies : sequence of str
        Damper strategies (passive is always added as the reference).
    years : sequence of int, optional
        Horizons [years]; default the route's ``timetable.horizons_years``.
    seeds : int, optional
        Sample trips per pattern; default the route's ``sumo.sample_trips``.
    """
    from pipeline import checks, timetable, traffic
    from pipeline.config import load_route

    cfg = load_route(route_dir)
    tt = cfg.timetable
    # the traffic stage's own checks of [sumo] (route edges and stops on the built network),
    # here so that a bad value stops the run before any task is fanned out
    geometry = traffic.route_geometry(cfg.sumo)
    strategies = check_strategies(strategies)
    years = tuple(int(y) for y in (years or tt.horizons_years))
    if any(y < 1 for y in years):
        raise InputError(f"years must be whole years >= 1, got {years!r}")
    seeds = int(cfg.sumo.sample_trips if seeds is None else seeds)
    if seeds < 1:
        raise InputError(f"seeds must be >= 1, got {seeds!r}")
    feed = timetable.read_feed(tt.gtfs)
    patterns = timetable.service_patterns(feed, tt.route_id, tt.direction_id, tt.start_date,
                                          tt.day_types, tt.time_bands)
    dwells = timetable.pattern_dwells(feed, tt.route_id, tt.direction_id, tt.start_date,
                                      tt.day_types, tt.time_bands)
    passes = timetable.passes_by_horizon(feed, tt.route_id, tt.direction_id, tt.start_date,
                                         horizons_years=years, annual_growth=tt.annual_growth,
                                         day_types=tt.day_types, time_bands=tt.time_bands)
    pattern_passes = passes[passes["pattern"] != "all"][["pattern", "horizon_years", "passes"]]
    patterns = patterns[patterns["trips_per_year"] > 0].reset_index(drop=True)
    # the parts against each other: trips in bands, stops on the route in order, segments
    checks.check_time_bands(cfg, *timetable.unassigned(
        feed, tt.route_id, tt.direction_id, tt.start_date, tt.day_types, tt.time_bands,
        years=max(years)))
    names = dict(zip(feed.stops["stop_id"].astype(str), feed.stops["stop_name"].astype(str))) \
        if "stop_name" in feed.stops else {}
    checks.check_served_stops(cfg, geometry, dwells, names)
    checks.check_stop_order(cfg, geometry, dwells)
    checks.check_segments(cfg, geometry)
    demand = {(d.day_type, d.band): d.vehicles_per_hour or 0.0 for d in cfg.sumo.demand}
    jobs = []
    for row in patterns.itertuples():
        d = dwells[dwells["pattern"] == row.pattern]
        dwell = {str(k): float(v) for k, v in zip(d["stop_id"], d["dwell_s"])}
        vph = demand.get((row.day_type, row.band))
        if vph is None:
            have = ", ".join(f"{a}/{b}" for a, b in demand) or "none"
            raise InputError(f"{cfg.path}: field 'sumo.demand': no [[sumo.demand]] entry for "
                             f"day_type {row.day_type!r}, band {row.band!r} (pattern "
                             f"{row.pattern} has trips; entries: {have})")
        for k in range(seeds):
            jobs.append(dict(pattern=row.pattern, day_type=row.day_type, band=row.band,
                             vehicles_per_hour=float(vph), dwell_s=dwell, trip=k,
                             seed=trip_seed(cfg.name, row.pattern, k)))
    annual = passes[(passes["pattern"] == "all") & (passes["horizon_years"] == 1)]
    annual_passes = int(annual["passes"].iloc[0]) if len(annual) else int(
        pattern_passes[pattern_passes.horizon_years == min(years)]["passes"].sum() / min(years))
    base = pavement.PavementModel.from_paper()
    parameters = {
        "route": cfg.name, "route_title": cfg.title, "strategies": list(strategies),
        "years": list(years), "seeds": seeds, "start_date": tt.start_date.isoformat(),
        "annual_growth": tt.annual_growth, "annual_passes": annual_passes,
        "pattern_trips_per_year": {str(r.pattern): float(r.trips_per_year)
                                   for r in patterns.itertuples()},
        "deformation_exponent": base.n_exponent, "exposure_s": EXPOSURE_S,
        "pavement": {k: v for k, v in dataclasses.asdict(base).items()
                     if isinstance(v, (int, float, str, tuple, list)) or v is None},
        "segments": [dataclasses.asdict(s) for s in cfg.segments],
        "road_seed": cfg.road.seed, "road_dx_m": cfg.road.dx_m, "dt_s": VEHICLE_DT_S,
        "integrator": VEHICLE_INTEGRATOR,
        "hold_at_rest": _hold_at_rest(),
        "vehicle": f"models.train.TrainParams, {cfg.vehicle.describe()}",
        "damage": dataclasses.asdict(cfg.damage),
        "control": dataclasses.asdict(cfg.control),
        "law_parameters": law_parameters(cfg, strategies),
        "structures": {st.name: [dataclasses.asdict(ly) for ly in st.layers]
                       for st in cfg.structures},
        "axle_loads_kn": {name: round(load / 1e3, 3) for name, load in cfg.vehicle.axle_loads_n()},
        "package_version": package_version(),
    }
    return Plan(config=cfg, strategies=strategies, years=years, seeds=seeds, patterns=patterns,
                pattern_passes=pattern_passes, traffic_jobs=tuple(jobs),
                input_hashes=cfg.input_hashes(),
                parameters=json.loads(json.dumps(parameters, default=str)),
                stage_hashes=stage_hashes(cfg))


def law_defaults(params, controller) -> dict[str, float]:
    """Every law parameter's untuned value (:data:`models.control.LAW_PARAMETERS` -> value):
    the train's dampings, the lead car's b1 and b2, the controller's u and gain."""
    from models.control import LAW_PARAMETERS
    from models.vehicle import switching_thresholds

    b1, b2 = switching_thresholds(params.quarter_car(0))
    gain = params.c_max if controller.mixed_gain is None else controller.mixed_gain
    return dict(zip(LAW_PARAMETERS, (params.c_passive, params.c_min, params.c_max, b1, b2,
                                     controller.mixed_weight, gain)))


def law_parameters(cfg: RouteConfig, strategies: Sequence[str]) -> dict[str, dict]:
    """Per strategy, the values of the parameters its law reads in this route's runs.

    ``{strategy: {"tuned": bool, parameter: value, ...}}``; b1 and b2 are the lead car's
    (each car uses its own unless tuned), u and gain the controller's unless tuned.
    """
    from models.control import law

    defaults = law_defaults(cfg.vehicle.train_params(), cfg.control.options())
    out = {}
    for s in strategies:
        lp = cfg.control.law_params(s)
        values = dict(defaults)
        if lp is not None:
            values.update(lp.given())
        out[s] = {"tuned": lp is not None, **{k: float(values[k]) for k in law(s).parameters}}
    return out


def run_traffic(sumo: SumoConfig, job: dict, cache_dir=None) -> pd.DataFrame:
    """One SUMO sample trip of a pattern (its own process): the trajectories rows."""
    from pipeline import traffic

    df = traffic.simulate_trip(sumo, job["pattern"], job["day_type"], job["band"],
                               job["vehicles_per_hour"], job["dwell_s"], job["seed"],
                               cache_dir=cache_dir)
    out = pd.DataFrame({
        "pattern": job["pattern"], "trip": int(job["trip"]),
        "time_s": df["time_s"].to_numpy(float), "chainage_m": df["chainage_m"].to_numpy(float),
        "speed_m_s": df["speed_m_s"].to_numpy(float),
        "accel_m_s2": df["accel_m_s2"].to_numpy(float)})
    state = df.attrs["traffic_state"]
    out.attrs["traffic"] = {
        "pattern": job["pattern"], "trip": int(job["trip"]), "seed": int(job["seed"]),
        "vehicles_per_hour": float(job["vehicles_per_hour"]),
        "trip_s": float(df["time_s"].iloc[-1]),
        "signal_wait_s": float(sum(w["wait_s"] for w in df.attrs["signal_waits"])),
        **state}
    return out


def traffic_rows(trajectories: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The ``traffic`` dataset: one row per SUMO sample trip, from what :func:`run_traffic`
    kept of the trip's traffic (its frame's ``attrs["traffic"]``)."""
    from pipeline import schemas

    cols = [c for c, *_ in schemas.COLUMNS["traffic"]]
    rows = [t.attrs["traffic"] for t in trajectories if "traffic" in t.attrs]
    df = pd.DataFrame(rows, columns=cols)
    df["saturated"] = df["saturated"].astype("boolean")
    return df.sort_values(["pattern", "trip"], kind="stable").reset_index(drop=True)


VEHICLE_DT_S = 1e-3
"""Integration step of the vehicle model [s] (1 kHz, the controller rate)."""

OUTPUT_EVERY = 5
"""Vehicle outputs are kept every 5th step (200 Hz): enough for comfort bands to 22 Hz."""

VEHICLE_INTEGRATOR = "ab2"
"""The train's integrator on a route: the two-step Adams-Bashforth rule, one right-hand side a
step (the one the sensors read anyway) instead of the midpoint rule's two or RK4's four. At
1 kHz the train's fastest mode has |lambda dt| < 0.03, deep inside the rule's stable region.
Against RK4 at 0.5 ms its rms tyre loads and floor accelerations are within 0.6-2e-4 for
passive and the continuous laws (the midpoint rule: 1-2e-4, RK4 at 1 ms: 0.4-0.7e-4) and within
0.03-0.5 % for the switching laws, as close as RK4's and the midpoint rule's own at 1 ms (a
switch instant moves by a step); 300 s on class B at 60 km/h, ``bench/train.py``. The midpoint rule ("rk2") was the route's
integrator before."""


def _hold_at_rest() -> dict | None:
    """The run parameters' record of :data:`VEHICLE_HOLD_AT_REST`: its tolerances."""
    if not VEHICLE_HOLD_AT_REST:
        return None
    from models.train import REST_ACCELERATION, REST_VELOCITY

    return {"velocity": REST_VELOCITY, "acceleration": REST_ACCELERATION}


VEHICLE_HOLD_AT_REST = True
"""A route's train holds its state while it stands at rest (``models.train.simulate(...,
hold_at_rest=True)``): a trip stands about a third of its time, and integrating a state at rest
costs as much as one in motion. Passive: results change by about 1e-7 (relative); switching
laws: by as much as a road 1e-12 m higher changes them (1-3 % per cell and segment, 1e-4 in rms
floor acceleration: their switch decisions on round-off velocities decide the rest), and their
switch counts no longer include the chatter at rest (valves switching on velocities of 1e-16
m/s, a quarter of all switches of an 18 km trip)."""


def run_vehicle(cfg: RouteConfig, pattern: str, strategy: str, trip: int,
                trajectory: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Simulate the train with one strategy over one sample trip; reduce to dataset rows.

    Returns frames for the ``wheel_loads``, ``comfort`` and ``spectra`` datasets (with
    pattern, strategy and seed columns; ``seed`` is the sample-trip number), and under
    ``path_loads`` each wheel's load and speed along the route
    (:class:`pipeline.damage.PathLoads`) for the damage stage.
    """
    from models import train

    params, left, right, traj, grid = _vehicle_inputs(cfg, trajectory)
    res = train.simulate(params, strategy, left, right, traj, VEHICLE_DT_S,
                         output_every=OUTPUT_EVERY, controller=cfg.control.options(),
                         law_params=cfg.control.law_params(strategy), load_grid=grid,
                         series=False, integrator=VEHICLE_INTEGRATOR,
                         hold_at_rest=VEHICLE_HOLD_AT_REST)
    return _vehicle_case(cfg, pattern, strategy, trip, res)


def run_vehicles(cfg: RouteConfig, pattern: str, strategies: Sequence[str], trip: int,
                 trajectory: pd.DataFrame) -> list[dict[str, pd.DataFrame]]:
    """:func:`run_vehicle` of each of ``strategies`` over one sample trip, in one pass.

    The runs are lanes of one kernel (:func:`models.train.simulate_lanes`): the same results,
    to the bit, in about 0.6 of the time of one run after another.
    """
    from models import train

    params, left, right, traj, grid = _vehicle_inputs(cfg, trajectory)
    results = train.simulate_lanes(
        params, strategies, left, right, traj, VEHICLE_DT_S, output_every=OUTPUT_EVERY,
        controller=cfg.control.options(),
        law_params=[cfg.control.law_params(s) for s in strategies], load_grid=grid,
        hold_at_rest=VEHICLE_HOLD_AT_REST)
    cases = []
    for s in strategies:  # each run reduced and dropped in turn
        cases.append(_vehicle_case(cfg, pattern, s, trip, results.pop(0)))
    return cases


def _vehicle_inputs(cfg: RouteConfig, trajectory: pd.DataFrame):
    """(train parameters, left and right road, trajectory, load grid) of a route's run."""
    from models import train

    params = cfg.vehicle.train_params()
    left, right = route_road(cfg, track_m=params.track_m)
    # the kernel evaluates the trajectory at each step from SUMO's samples, sums the loads over
    # the damage cells and segments in its loop and keeps only the floor accelerations: memory
    # grows with those samples, not with the steps
    traj = train.KnotTrajectory.from_frame(trajectory, VEHICLE_DT_S)
    grid = train.LoadGrid(length_m=cfg.length_m, cell_m=cfg.damage.resolution_m,
                          segments=tuple((s.chainage_start_m, s.chainage_end_m)
                                         for s in cfg.segments))
    return params, left, right, traj, grid


def _vehicle_case(cfg: RouteConfig, pattern: str, strategy: str, trip: int,
                  res) -> dict[str, pd.DataFrame]:
    """A run's dataset rows and path loads (:func:`run_vehicle`) from its TrainResult."""
    fs = 1.0 / (VEHICLE_DT_S * OUTPUT_EVERY)
    ls = res.load_sums
    wl = segment_wheel_loads_from_sums(ls.segment_distance_m, ls.segment_force2_distance_n2_m,
                                       ls.segment_max_force_n, res.wheel_names,
                                       res.static_wheel_load, cfg.segments)
    floor = res.floor_acceleration[:, :fft_length(res.floor_acceleration.shape[1])]
    cf = comfort_rows(floor, fs, res.floor_point_names)
    cf["switches_per_s"] = res.switches_per_second  # the whole train's dampers, this trip
    sp = spectra_rows(floor, fs, res.floor_point_names)
    tag = dict(pattern=pattern, strategy=strategy, seed=int(trip))
    from pipeline.damage import path_loads_from_sums

    paths = path_loads_from_sums(ls.cell_distance_m, ls.cell_force_distance_n_m,
                                 ls.cell_speed_distance_m2_s, res.static_wheel_load,
                                 res.wheel_names, cfg.damage.resolution_m)
    return {"wheel_loads": _front(wl, tag), "comfort": _front(cf, tag),
            "spectra": _front(sp, {"pattern": pattern, "strategy": strategy, "seed": int(trip)}),
            "path_loads": paths, "tag": tag}


def fft_length(n: int) -> int:
    """The largest m <= n whose prime factors are 2, 3, 5 or 7.

    Comfort weighting and band rms work on the FFT of the whole record; a record length with a
    large prime factor makes that FFT some 20 times slower. The comfort record of a trip is its
    first ``fft_length(n)`` samples: this drops under 0.3 % of a 10-minute trip (at most about
    2 s at 200 Hz), at its end.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    for m in range(n, 0, -1):
        k = m
        for p in (2, 3, 5, 7):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
    return 1  # pragma: no cover


def _front(df: pd.DataFrame, tag: dict) -> pd.DataFrame:
    for i, (k, v) in enumerate(tag.items()):
        df.insert(i, k, v)
    return df


def simulate_all(plan: Plan, traffic_call: Callable, vehicle_call: Callable,
                 gather: Callable[[list, list], tuple[list, list]] | None = None, *,
                 bundled: bool = False, per_trip: bool = False) -> tuple[list, list]:
    """The fan-out of a run, written once: every SUMO trip, then every (trip, strategy).

    Parameters
    ----------
    plan : Plan
    traffic_call : callable ``(job) -> trajectory or a future of it``; ``bundled``:
        ``(pattern, jobs) -> trajectories`` (a list in the order of ``jobs``, or a future of
        it), once per pattern
    vehicle_call : callable ``(pattern, strategy, trip, trajectory or its future) -> case``;
        ``bundled``: ``(day_type, strategy, jobs, trajectories) -> cases``, once per day type
        and strategy, where ``jobs`` are the traffic jobs of the day type's sample trips, a
        pattern's together, and ``trajectories`` holds what ``traffic_call`` returned for each
        of its patterns (in the order of ``jobs``); it returns the cases in the order of
        ``jobs`` (a list, or a future of it)
    gather : callable ``(trajectories, cases) -> (trajectories, cases)``, optional
        Turns what the calls returned into values (e.g. waits on futures); default: they are
        values already. ``bundled``: both lists hold the calls' lists, and they are the only
        references kept here to what the calls returned (``gather`` may drop each future
        from its list as it takes the value).
    bundled : bool
        Fewer, larger calls, for an executor with a fixed cost per task (Prefect): one traffic
        call per pattern over its sample trips, one vehicle call per day type and strategy over
        all of the day type's trips, instead of one per trip. A new strategy still runs only
        its own calls.
    per_trip : bool
        Without ``bundled``: one vehicle call per sample trip for all of the plan's
        strategies, ``vehicle_call(pattern, strategies, trip, trajectory or its future) ->
        cases`` (a list in the order of ``strategies``, or a future of it; e.g.
        :func:`run_vehicles`, the strategies in the lanes of one kernel); ``gather`` gets
        those lists.

    Returns
    -------
    (trajectories, cases) in the order of ``plan.traffic_jobs`` x ``plan.strategies``, either
    way.
    """
    if not bundled:
        trajs = [traffic_call(job) for job in plan.traffic_jobs]
        # per_trip: one call per trip for all the strategies (a tuple), else one per strategy
        each = [tuple(plan.strategies)] if per_trip else plan.strategies
        cases = [vehicle_call(job["pattern"], s, job["trip"], t)
                 for job, t in zip(plan.traffic_jobs, trajs) for s in each]
        trajs, cases = gather(trajs, cases) if gather is not None else (trajs, cases)
        if not per_trip:
            return trajs, cases
        ns = len(plan.strategies)
        for trip_cases in cases:
            if len(trip_cases) != ns:
                raise RuntimeError(f"a vehicle call for {ns} strategies returned "
                                   f"{len(trip_cases)} cases")
        return trajs, [case for trip_cases in cases for case in trip_cases]
    by_pattern: dict[str, list[int]] = {}
    for i, job in enumerate(plan.traffic_jobs):
        by_pattern.setdefault(job["pattern"], []).append(i)
    t_calls = {pattern: traffic_call(pattern, [plan.traffic_jobs[i] for i in idx])
               for pattern, idx in by_pattern.items()}
    by_day: dict[str, list[str]] = {}
    for pattern, idx in by_pattern.items():
        by_day.setdefault(plan.traffic_jobs[idx[0]]["day_type"], []).append(pattern)
    calls, bundles = [], []
    for day, patterns in by_day.items():
        idx = [i for p in patterns for i in by_pattern[p]]
        jobs = [plan.traffic_jobs[i] for i in idx]
        for s in plan.strategies:
            calls.append((idx, s))
            bundles.append(vehicle_call(day, s, jobs, [t_calls[p] for p in patterns]))
    # the lists given to gather hold the only references to what the calls returned here, so
    # a gather that drops each future as it takes its value frees it (its pickled result)
    t_bundles = list(t_calls.values())
    del t_calls
    t_bundles, bundles = gather(t_bundles, bundles) if gather is not None \
        else (t_bundles, bundles)
    trajs: list = [None] * len(plan.traffic_jobs)
    for idx, t_bundle in zip(by_pattern.values(), t_bundles):
        if len(t_bundle) != len(idx):
            raise RuntimeError(f"a traffic call for {len(idx)} trips returned {len(t_bundle)}")
        for i, traj in zip(idx, t_bundle):
            trajs[i] = traj
    ns = len(plan.strategies)
    pos = {s: k for k, s in enumerate(plan.strategies)}
    cases: list = [None] * (len(plan.traffic_jobs) * ns)
    for (idx, s), bundle in zip(calls, bundles):
        if len(bundle) != len(idx):
            raise RuntimeError(f"a vehicle call for {len(idx)} trips returned {len(bundle)} cases")
        for i, case in zip(idx, bundle):
            cases[i * ns + pos[s]] = case
    return trajs, cases


def damage_all(plan: Plan, cases: Sequence[dict], call: Callable | None = None,
               gather: Callable[[list], list] | None = None, *,
               release: bool = False) -> dict[str, pd.DataFrame]:
    """The damage stage (:func:`pipeline.damage.route_damage`): ``call(kind, plan, strategy,
    cases)`` runs or submits :func:`damage_part`, ``gather`` resolves what it returned;
    ``release`` frees each case's path loads once the stage is done with them (the cases then
    serve :func:`finish` only)."""
    from pipeline import damage

    return damage.route_damage(plan, cases, call, gather, release=release)


def damage_part(kind: str, plan: Plan, strategy: str, cases: Sequence[dict]) -> dict:
    """One part of the damage stage (:func:`pipeline.damage.part`)."""
    from pipeline import damage

    return damage.part(kind, plan, strategy, cases)


def finish(plan: Plan, trajectories: Sequence[pd.DataFrame],
           cases: Sequence[dict[str, pd.DataFrame]],
           damage_frames: dict[str, pd.DataFrame] | None = None) -> dict[str, pd.DataFrame]:
    """Assemble the run's datasets from the stage results (pure; no I/O).

    ``damage_frames`` are :func:`damage_all`'s (computed here, in one process, when None).
    """
    cfg = plan.config
    traj = pd.concat(trajectories, ignore_index=True) if trajectories else pd.DataFrame()
    wl = pd.concat([c["wheel_loads"] for c in cases], ignore_index=True)
    cf = pd.concat([c["comfort"] for c in cases], ignore_index=True)
    sp = spectra_over_trips(pd.concat([c["spectra"] for c in cases], ignore_index=True))
    dm = damage_frames if damage_frames is not None else damage_all(plan, cases)
    parts = [dm["damage"]] + ([dm["paper"]] if "paper" in cfg.damage.models else [])
    dmg = pd.concat([p for p in parts if not p.empty], ignore_index=True)
    extra = {k: dm[k] for k in ("hotspots", "interventions", "rankings", "sensitivity")}
    order = {s: i for i, s in enumerate(plan.strategies)}
    models = {m: i for i, m in enumerate(cfg.damage.models)}
    for df in (wl, cf, sp, dmg, *extra.values()):
        df.sort_values(by=[c for c in ("strategy", "damage_model", "wander_sd_m", "case",
                                       "pattern", "seed", "segment_id", "wheel", "point",
                                       "band_center_hz", "distress", "horizon_years", "level",
                                       "wheel_path", "chainage_m")
                           if c in df.columns],
                       key=lambda col: col.map(order) if col.name == "strategy" else (
                           col.map(models) if col.name == "damage_model" else col),
                       inplace=True, kind="stable")
        df.reset_index(drop=True, inplace=True)
    return {"trajectories": traj.sort_values(["pattern", "trip", "time_s"], kind="stable")
            .reset_index(drop=True), "traffic": traffic_rows(trajectories),
            "wheel_loads": wl, "comfort": cf, "spectra": sp, "damage": dmg, **extra}


def new_run_id(now=None) -> str:
    """A run id from the UTC time, e.g. 20261213T013000Z-3f2a (letters, digits, '-')."""
    import datetime as _dt
    import uuid

    now = now or _dt.datetime.now(_dt.UTC)
    return now.strftime("%Y%m%dT%H%M%SZ") + "-" + uuid.uuid4().hex[:4]


def runs_row(plan_or_route, status: str, started_at, finished_at, error: str = "",
             input_hashes: dict | None = None, parameters: dict | None = None) -> pd.DataFrame:
    """The ``runs`` dataset row of a run (with the code's source hash and git commit)."""
    from pipeline import provenance

    if isinstance(plan_or_route, Plan):
        input_hashes = plan_or_route.input_hashes if input_hashes is None else input_hashes
        parameters = plan_or_route.parameters if parameters is None else parameters
    return pd.DataFrame({
        "status": [status], "started_at": [pd.Timestamp(started_at)],
        "finished_at": [pd.Timestamp(finished_at)], "package_version": [package_version()],
        "source_hash": [provenance.source_hash()],
        "git_commit": [provenance.git_commit() or ""],
        "input_hashes": [json.dumps(input_hashes or {}, sort_keys=True)],
        "parameters": [json.dumps(parameters or {}, sort_keys=True)],
        "error": [error]})


def write_outputs(out_dir, plan: Plan, frames: dict[str, pd.DataFrame], run_id: str,
                  started_at, finished_at) -> None:
    """Write all datasets of a succeeded run atomically, the runs row last."""
    from pipeline import datasets

    datasets.write_run(out_dir, plan.route, run_id, frames)
    datasets.write_run(out_dir, plan.route, run_id,
                       {"runs": runs_row(plan, "succeeded", started_at, finished_at)})


def record_failure(out_dir, route: str, run_id: str, started_at, finished_at, error: str,
                   plan: Plan | None = None) -> None:
    """Write only the ``runs`` row of a failed run (no other partition is touched)."""
    from pipeline import datasets

    row = runs_row(plan if plan is not None else route, "failed", started_at, finished_at,
                   error=error)
    datasets.write_run(out_dir, route, run_id, {"runs": row})


class RunRecorder:
    """Records a run's failure once, for every way of running it (plain or Prefect).

    Use as a context manager around the run; set :attr:`plan` once it is known. On any
    exception a ``failed`` runs row is written (only that partition) with the error, then
    ``on_failure(route)`` is called (the flow writes a failure report there), and the
    exception propagates.
    """

    def __init__(self, out_dir, route_dir, run_id: str, started_at,
                 on_failure: Callable[[str], None] | None = None):
        self.out_dir, self.route_dir, self.run_id = out_dir, route_dir, run_id
        self.started_at, self.on_failure = started_at, on_failure
        self.plan: Plan | None = None

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        import datetime as _dt

        if exc is None:
            return False
        route = self.plan.route if self.plan is not None else _route_name_or(self.route_dir)
        if route is not None:
            record_failure(self.out_dir, route, self.run_id, self.started_at,
                           _dt.datetime.now(_dt.UTC), f"{type(exc).__name__}: {exc}", self.plan)
            if self.on_failure is not None:
                self.on_failure(route)
        return False


def assess(route_dir, out_dir, strategies: Sequence[str] = STRATEGIES,
           years: Sequence[int] | None = None, seeds: int | None = None,
           run_id: str | None = None, executor=None, cache_dir=None) -> tuple[str, Plan]:
    """Assess a route end to end without Prefect; returns (run_id, plan).

    ``executor`` (a :class:`concurrent.futures.Executor`, optional) runs the simulations;
    without one they run here, one after the other: each SUMO trip, then each trip's
    strategies together (:func:`run_vehicles`, the flow's ``simulate-lanes``). A failure
    records a ``failed`` runs row and re-raises; no dataset partition is written.
    """
    import datetime as _dt
    import functools

    from pipeline import datasets

    started = _dt.datetime.now(_dt.UTC)
    run_id = datasets.check_name("run_id", run_id or new_run_id(started))
    if executor is None:
        def call(fn, *args):
            return fn(*args)

        def value(x):
            return x
    else:
        call = executor.submit

        def value(fut):
            return fut.result()

    with RunRecorder(out_dir, route_dir, run_id, started) as rec:
        plan = rec.plan = prepare(route_dir, strategies, years, seeds)
        run_t = functools.partial(run_traffic, plan.config.sumo, cache_dir=cache_dir)
        # a trip's strategies together, in the lanes of one kernel (run_vehicles)
        run_v = functools.partial(run_vehicles, plan.config)
        trajs, cases = simulate_all(
            plan, lambda job: call(run_t, job),
            lambda p, ss, k, t: call(run_v, p, ss, k, value(t)),
            lambda ts, cs: ([value(t) for t in ts], [value(c) for c in cs]), per_trip=True)
        dmg = damage_all(plan, cases, lambda *a: call(damage_part, *a),
                         lambda xs: [value(x) for x in xs], release=True)
        frames = finish(plan, trajs, cases, dmg)
        write_outputs(out_dir, plan, frames, run_id, started, _dt.datetime.now(_dt.UTC))
        return run_id, plan


def _route_name_or(route_dir) -> str | None:
    try:
        from pipeline.config import load_route

        return load_route(route_dir).name
    except Exception:
        return None
