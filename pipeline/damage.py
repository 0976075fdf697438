"""Damage stage: loads along each wheel path -> distress per location, segment and horizon.

A guided train puts its wheels on the same strip on every pass and its dynamic loads peak at the
same spots (the route's road is fixed), so damage is resolved along each wheel path at
``[damage] resolution_m`` (1 m by default) instead of averaged over a segment:

1. :func:`path_loads` (in each vehicle run): each wheel's tyre force (static + dynamic) and the
   train's speed, averaged over each resolution cell as the wheel crosses it (weighted by the
   distance travelled, so standing at a stop adds nothing: standing loads are outside the
   models, and the report says so);
2. :func:`route_damage` (once per run): per strategy, distress model and wheel path, one load
   block per (service pattern, sample trip, axle) with its wheel load at every location; every
   axle of every pass is one repetition, split evenly over the sample trips; accumulated by the
   model's own rule (:func:`models.route_damage.location_damage`); per segment the mean, the
   95th-percentile location and the worst location with its chainage.

The paper's own model keeps its segment rows (:func:`pipeline.assess.damage_frame`: eq 7 on
each axle's static load plus its wheels' rms dynamic loads, one repetition per axle pass).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["PathLoadStore", "PathLoads", "StoredPathLoads", "loaded", "path_loads"]


@dataclass(frozen=True)
class PathLoads:
    """Each wheel's mean tyre force and speed over each resolution cell of the route.

    Attributes
    ----------
    x0_m, dx_m : float
        Start chainage and length of the cells [m]; cell k is [x0 + k dx, x0 + (k + 1) dx).
    wheel_names : tuple of str
    force_n : ndarray, wheels x cells, float32
        Mean tyre force (static + dynamic, >= 0) over the cell [N].
    speed_m_s : ndarray, rows x cells, float32
        Mean speed while the wheel crossed the cell [m/s]: one row per wheel, or with
        ``speed_row`` one per distinct row.
    covered : ndarray of bool, rows x cells
        Whether the wheel crossed the cell in the run (uncovered cells hold the static load and
        the nearest covered speed); rows as ``speed_m_s``.
    speed_row : tuple of int, optional
        Each wheel's row of ``speed_m_s`` and ``covered``; None: row w is wheel w. The two
        wheels of an axle share their chainage, so they cross every cell at the same time and
        speed: :func:`path_loads_from_sums` keeps such identical rows once (an 18 km run's path
        loads take 1.40 MB instead of 1.94 MB). Read a wheel's row with :meth:`wheel_speed`,
        :meth:`wheel_covered`, or every wheel's with :meth:`speeds`, :meth:`coverage`.
    """

    x0_m: float
    dx_m: float
    wheel_names: tuple[str, ...]
    force_n: np.ndarray
    speed_m_s: np.ndarray
    covered: np.ndarray
    speed_row: tuple[int, ...] | None = None

    def __post_init__(self):
        nw, nc = np.shape(self.force_n)
        if len(self.wheel_names) != nw:
            raise ValueError(f"{len(self.wheel_names)} wheel names for {nw} force rows")
        rows = nw if self.speed_row is None else np.shape(self.speed_m_s)[0]
        if self.speed_row is not None and (len(self.speed_row) != nw
                                           or sorted(set(self.speed_row)) != list(range(rows))):
            raise ValueError(f"speed_row {self.speed_row} must give each of the {nw} wheels one "
                             f"of the {rows} speed rows, using each")
        for name in ("speed_m_s", "covered"):
            if np.shape(getattr(self, name)) != (rows, nc):
                raise ValueError(f"{name} has shape {np.shape(getattr(self, name))}, expected "
                                 f"({rows}, {nc})")

    def _rows(self):
        """Each wheel's row of ``speed_m_s`` and ``covered`` (an index)."""
        return slice(None) if self.speed_row is None else list(self.speed_row)

    def wheel_speed(self, w: int) -> np.ndarray:
        """Wheel ``w``'s speed over the cells [m/s] (a view)."""
        return self.speed_m_s[w if self.speed_row is None else self.speed_row[w]]

    def wheel_covered(self, w: int) -> np.ndarray:
        """Whether wheel ``w`` crossed each cell (a view)."""
        return self.covered[w if self.speed_row is None else self.speed_row[w]]

    def speeds(self) -> np.ndarray:
        """Every wheel's speed, wheels x cells [m/s]."""
        return self.speed_m_s[self._rows()]

    def coverage(self) -> np.ndarray:
        """Every wheel's coverage, wheels x cells."""
        return self.covered[self._rows()]

    @property
    def n_cells(self) -> int:
        return int(self.force_n.shape[1])

    def chainage_m(self) -> np.ndarray:
        """Start chainage of every cell [m]."""
        return self.x0_m + self.dx_m * np.arange(self.n_cells)


@dataclass(frozen=True)
class StoredPathLoads:
    """A vehicle run's :class:`PathLoads` in a file of a :class:`PathLoadStore`
    (:meth:`PathLoadStore.put`): what a process that only passes the runs on holds instead of
    the arrays.

    The flow's vehicle tasks return their runs' path loads this way and its damage parts read
    them (:func:`loaded`): an 18 km run's path loads are 1.4 MB, 0.67 GB for the target case's
    480 runs, which the flow's process would otherwise hold (and Prefect pickle once more for
    each damage part it submits). Holds the metadata the damage stage reads without the
    arrays (:attr:`wheel_names`, :attr:`n_cells`, :meth:`chainage_m`).

    Attributes
    ----------
    name : str
        The ``.npz`` file's path inside the store's folder (relative: the process that reads
        it finds the folder by its own ``$TRACKWEAR_CACHE``, so a shared cache may be mounted
        at different paths).
    x0_m, dx_m : float
        As :class:`PathLoads`.
    wheel_names : tuple of str
    n_cells : int
    nbytes : int
        The file's size: a file of another size is not this run's (:meth:`available`).
    """

    name: str
    x0_m: float
    dx_m: float
    wheel_names: tuple[str, ...]
    n_cells: int
    nbytes: int

    def chainage_m(self) -> np.ndarray:
        """Start chainage of every cell [m]."""
        return self.x0_m + self.dx_m * np.arange(self.n_cells)

    def path(self, store: PathLoadStore | None = None):
        """The file, in ``store`` (default: this process's :class:`PathLoadStore`)."""
        return (store or PathLoadStore()).root / self.name

    def available(self, store: PathLoadStore | None = None) -> bool:
        """Whether the file is there, complete."""
        import os

        try:
            return os.path.getsize(self.path(store)) == self.nbytes
        except OSError:
            return False

    def load(self, store: PathLoadStore | None = None) -> PathLoads:
        """The path loads, read from the file.

        Raises
        ------
        FileNotFoundError
            The file is missing or not this run's (the folder was cleared during the run).
        """
        path = self.path(store)
        if not self.available(store):
            raise FileNotFoundError(
                f"path loads of a vehicle run missing or incomplete: {path} (expected "
                f"{self.nbytes} bytes); was the cache folder ($TRACKWEAR_CACHE) cleared while "
                f"the run was using it? Run again.")
        with np.load(path, allow_pickle=False) as z:
            rows = tuple(int(r) for r in z["speed_row"])
            return PathLoads(float(z["x0_m"]), float(z["dx_m"]),
                             tuple(str(n) for n in z["wheel_names"]), z["force_n"],
                             z["speed_m_s"], z["covered"], rows if rows else None)


def loaded(pl: PathLoads | StoredPathLoads) -> PathLoads:
    """``pl`` itself, or a :class:`StoredPathLoads` read from its file."""
    return pl.load() if isinstance(pl, StoredPathLoads) else pl


def path_loads(wheel_chainage: np.ndarray, tyre_force_dynamic: np.ndarray,
               static_wheel_load: np.ndarray, speed_m_s: np.ndarray,
               wheel_names: Sequence[str], length_m: float, dx_m: float) -> PathLoads:
    """Mean tyre force and speed of each wheel over cells of ``dx_m`` along [0, length_m).

    Parameters
    ----------
    wheel_chainage : ndarray, wheels x samples
        Chainage of each wheel's contact point [m], non-decreasing in time.
    tyre_force_dynamic : ndarray, wheels x samples
        Dynamic tyre force [N] (total minus static).
    static_wheel_load : ndarray, wheels
        Static load per wheel [N].
    speed_m_s : ndarray, samples
        Train speed [m/s].
    wheel_names : sequence of str
    length_m : float
        Route length [m].
    dx_m : float
        Cell length [m].

    Notes
    -----
    Each sample weighs the distance its wheel moves in it, so the mean is a mean over road
    length; a wheel standing still contributes nothing.
    """
    wc = np.asarray(wheel_chainage, dtype=float)
    fd = np.asarray(tyre_force_dynamic, dtype=float)
    static = np.asarray(static_wheel_load, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    n_cells = int(math.ceil(length_m / dx_m - 1e-9))
    nw = wc.shape[0]
    dist = np.zeros((nw, n_cells))
    fsum = np.zeros((nw, n_cells))
    ssum = np.zeros((nw, n_cells))
    for w in range(nw):
        ds = np.clip(np.diff(wc[w], append=wc[w, -1]), 0.0, None)
        idx = np.floor(wc[w] / dx_m).astype(np.int64)
        ok = (idx >= 0) & (idx < n_cells) & (ds > 0)
        dist[w] = np.bincount(idx[ok], weights=ds[ok], minlength=n_cells)
        fsum[w] = np.bincount(idx[ok], weights=ds[ok] * (static[w] + fd[w, ok]),
                              minlength=n_cells)
        ssum[w] = np.bincount(idx[ok], weights=ds[ok] * v[ok], minlength=n_cells)
    return path_loads_from_sums(dist, fsum, ssum, static, wheel_names, dx_m)


def path_loads_from_sums(distance_m: np.ndarray, force_distance_n_m: np.ndarray,
                         speed_distance_m2_s: np.ndarray, static_wheel_load: np.ndarray,
                         wheel_names: Sequence[str], dx_m: float) -> PathLoads:
    """:class:`PathLoads` from each wheel's per-cell sums of ds, ds F_total and ds v.

    The sums are those :func:`path_loads` forms from the stored series, or the train kernel
    forms in its loop (:class:`models.train.LoadSums`, ``cell_*``); wheels x cells each.
    """
    dist = np.asarray(distance_m, dtype=float)
    static = np.asarray(static_wheel_load, dtype=float)
    nw, n_cells = dist.shape
    force = np.empty((nw, n_cells), dtype=np.float32)
    speed = np.empty((nw, n_cells), dtype=np.float32)
    covered = np.zeros((nw, n_cells), dtype=bool)
    for w in range(nw):
        d = dist[w]
        f = force_distance_n_m[w]
        s = speed_distance_m2_s[w]
        have = d > 0
        covered[w] = have
        force[w] = np.where(have, f / np.where(have, d, 1.0), static[w])
        if have.any():
            centres = np.flatnonzero(have)
            sp = s[have] / d[have]
            speed[w] = np.interp(np.arange(n_cells), centres, sp)
        else:
            speed[w] = 0.0
    np.clip(force, 0.0, None, out=force)
    # wheels with the very same speeds and coverage, bit for bit (an axle's two), share one row
    seen: dict[bytes, int] = {}
    row = [seen.setdefault(speed[w].tobytes() + covered[w].tobytes(), len(seen))
           for w in range(nw)]
    uniq = [row.index(r) for r in range(len(seen))]  # each row's first wheel
    if len(uniq) == nw:
        return PathLoads(0.0, float(dx_m), tuple(wheel_names), force, speed, covered)
    return PathLoads(0.0, float(dx_m), tuple(wheel_names), force, speed[uniq], covered[uniq],
                     speed_row=tuple(row))


def segment_stats(values: np.ndarray, chainage: np.ndarray, start_m: float,
                  end_m: float) -> tuple[float, float, float, float]:
    """(mean, 95th percentile, max, chainage of the max) of ``values`` over [start, end)."""
    sel = (chainage >= start_m - 1e-9) & (chainage < end_m - 1e-9)
    v = values[sel]
    if v.size == 0 or not np.isfinite(v).any():
        return (math.nan, math.nan, math.nan, math.nan)
    k = int(np.nanargmax(v))
    return (float(np.nanmean(v)), float(np.nanpercentile(v, 95)), float(v[k]),
            float(chainage[sel][k]))


def year_reaching(years: Sequence[float], values: Sequence[float], level: float) -> float:
    """First year at which a growing distress reaches ``level``, from its values at horizons.

    Between two horizons the distress is taken as a power law of time through both values
    (rut grows about as N^0.5 in the MEPDG laws, so linear interpolation would be late);
    before the first horizon, the power law of the first two horizons through the first value
    (linear from zero if there is one horizon). NaN if the level is not reached by the last.
    """
    y = np.asarray(years, dtype=float)
    v = np.asarray(values, dtype=float)
    if not np.isfinite(v).all() or v.size == 0 or v[-1] < level:
        return math.nan
    k = int(np.flatnonzero(v >= level)[0])
    if k == 0:
        b = 1.0
        if v.size > 1 and v[0] > 0 and v[1] > v[0]:
            b = math.log(v[1] / v[0]) / math.log(y[1] / y[0])
        return float(y[0] * (level / v[0]) ** (1.0 / b)) if v[0] > 0 else 0.0
    v0, v1, y0, y1 = v[k - 1], v[k], y[k - 1], y[k]
    if v0 <= 0:
        return float(y0 + (y1 - y0) * (level - v0) / (v1 - v0))
    b = math.log(v1 / v0) / math.log(y1 / y0)
    return float(y0 * (level / v0) ** (1.0 / b))


# --- the damage stage ---------------------------------------------------------------------------

SIDES = ("left", "right")

DAMAGE_COLUMNS = ("strategy", "segment_id", "chainage_start_m", "chainage_end_m",
                  "horizon_years", "passes", "static_load_kn", "dynamic_load_kn", "sigma_v_kpa",
                  "delta_p_mm", "reduction_vs_passive_pct", "valid", "damage_model", "distress",
                  "value", "unit", "delta_p_p95_mm", "delta_p_max_mm", "hotspot_chainage_m",
                  "hotspot_wheel_path", "axle_passes", "esal", "wander_sd_m", "validity_note")

RUT_DISTRESSES = ("total_rut", "delta_granular", "permanent_deformation")
"""Headline distresses measured against the rut intervention levels."""

STANDARD_AXLE_N = 80_000.0
"""Standard axle of the ESAL count [N] (80 kN single axle, AASHTO)."""


@dataclass(frozen=True)
class Blocks:
    """The load blocks of one strategy on one wheel path: one per (pattern, seed, axle)."""

    pattern: tuple[str, ...]
    seed: tuple[int, ...]
    axle: tuple[str, ...]
    wheel_load_n: np.ndarray      # blocks x cells (the path loads' float32)
    speed_m_s: np.ndarray         # blocks x cells (float32)
    repetitions: np.ndarray       # horizons x blocks: axle passes within each horizon
    rows: np.ndarray | None = None  # these blocks' rows of the arrays (shared); None: all
    first_cell: int = 0             # the route's cell in the arrays' first column

    def loads(self, sel) -> np.ndarray:
        """The wheel loads on the cells ``sel`` (indices) [N], float64 (exact: the models
        compute in float64; the blocks keep the path loads' float32, half the memory of a
        damage part)."""
        return self._take(self.wheel_load_n, sel).astype(np.float64)

    def speeds(self, sel) -> np.ndarray:
        """The speeds on the cells ``sel`` (indices) [m/s], float64."""
        return self._take(self.speed_m_s, sel).astype(np.float64)

    def _take(self, a: np.ndarray, sel) -> np.ndarray:
        sel = np.asarray(sel)
        if sel.dtype.kind not in "iu":
            raise TypeError(f"cells must be given as indices, got an array of {sel.dtype}")
        if self.first_cell:
            sel = sel - self.first_cell
        if sel.size and (sel.min() < 0 or sel.max() >= a.shape[1]):
            raise IndexError(f"cells {sel.min() + self.first_cell}..{sel.max() + self.first_cell}"
                             f" asked of blocks that hold cells {self.first_cell}.."
                             f"{self.first_cell + a.shape[1] - 1}")
        return a[:, sel] if self.rows is None else a[np.ix_(self.rows, sel)]


def _axle(wheel: str) -> str:
    return wheel.rsplit(".", 1)[0]


def blocks_for(cases: Sequence[tuple[str, int, PathLoads]], side: str,
               pattern_passes: pd.DataFrame, seeds: Sequence[int] | None = None) -> Blocks:
    """Load blocks of one wheel path from the vehicle runs of one strategy.

    ``cases`` are (pattern, seed, PathLoads); ``pattern_passes`` has pattern, horizon_years
    and passes (train passes of the pattern within the horizon). Each pattern's passes are split evenly over its sample trips
    (each trip is an equally likely realisation of the pattern); ``seeds`` keeps only those
    trips, each then carrying all of its pattern's passes.
    """
    chosen = [c for c in cases if seeds is None or c[1] in seeds]
    return _filled_blocks(chosen, (side,), pattern_passes)[side]


def _filled_blocks(runs: Sequence[tuple[str, int, PathLoads | StoredPathLoads]],
                   sides: Sequence[str], pattern_passes: pd.DataFrame,
                   window: tuple[int, int] | None = None) -> dict[str, Blocks]:
    """The blocks of ``sides`` from ``runs`` (pattern, seed, path loads or their file), one
    per (run, axle) in run order: arrays sized from the runs' wheel names, then filled run by
    run, so that only one run's path loads are read at a time. ``window`` (first cell, end
    cell): only those cells; default all."""
    cells = {pl.n_cells if isinstance(pl, StoredPathLoads) else np.shape(pl.force_n)[1]
             for _, _, pl in runs}
    if len(cells) > 1:
        raise ValueError(f"the runs' path loads have different cell counts {sorted(cells)}")
    n_all = cells.pop() if cells else 0
    lo, hi = (0, n_all) if window is None else (int(window[0]), int(window[1]))
    if not 0 <= lo <= hi <= n_all:
        raise ValueError(f"window {window} is not within the runs' {n_all} cells")
    n = hi - lo
    rows = {side: [(k, w) for k, (_, _, pl) in enumerate(runs)
                   for w, name in enumerate(pl.wheel_names) if name.endswith("." + side)]
            for side in sides}
    loads = {side: np.empty((len(r), n), dtype=np.float32) for side, r in rows.items()}
    speeds = {side: np.empty((len(r), n), dtype=np.float32) for side, r in rows.items()}
    at = dict.fromkeys(sides, 0)
    for _, _, stored in runs:
        pl = loaded(stored)
        for side in sides:
            for w, name in enumerate(pl.wheel_names):
                if name.endswith("." + side):
                    loads[side][at[side]] = pl.force_n[w, lo:hi]
                    speeds[side][at[side]] = pl.wheel_speed(w)[lo:hi]
                    at[side] += 1
        del pl
    out = {}
    for side, r in rows.items():
        pats = tuple(runs[k][0] for k, _ in r)
        out[side] = Blocks(pats, tuple(int(runs[k][1]) for k, _ in r),
                           tuple(_axle(runs[k][2].wheel_names[w]) for k, w in r),
                           loads[side], speeds[side],
                           _repetitions([p for p, _, _ in runs], pats, pattern_passes),
                           first_cell=lo)
    return out


def _repetitions(trip_patterns: Sequence[str], block_patterns: Sequence[str],
                 pattern_passes: pd.DataFrame) -> np.ndarray:
    """Horizons x blocks: each block's axle passes within each horizon, its pattern's passes
    split evenly over that pattern's trips (``trip_patterns``: each trip's pattern)."""
    years = sorted(pattern_passes["horizon_years"].unique())
    pp = pattern_passes.set_index(["pattern", "horizon_years"])["passes"]
    n_trips: dict[str, int] = {}
    for pattern in trip_patterns:
        n_trips[pattern] = n_trips.get(pattern, 0) + 1
    return np.asarray([[float(pp.get((p, y), 0.0)) / n_trips[p] for y in years]
                       for p in block_patterns], dtype=float).T


def blocks_of_seeds(blocks: Blocks, seeds: Sequence[int], pattern_passes: pd.DataFrame) -> Blocks:
    """The blocks of the sample trips ``seeds`` only, each trip carrying all of its pattern's
    passes: what :func:`blocks_for` gives with ``seeds``, taken from the blocks of every trip
    (so the path loads need not be kept for it), the same numbers."""
    keep = [i for i, s in enumerate(blocks.seed) if s in seeds]
    trips = dict.fromkeys((blocks.pattern[i], blocks.seed[i]) for i in keep)
    pats = tuple(blocks.pattern[i] for i in keep)
    # the same arrays, these rows: a damage part's peak was this copy (18 km, 60 runs: 69 MB)
    rows = np.asarray(keep, dtype=np.intp) if blocks.rows is None else blocks.rows[keep]
    return Blocks(pats, tuple(blocks.seed[i] for i in keep), tuple(blocks.axle[i] for i in keep),
                  blocks.wheel_load_n, blocks.speed_m_s,
                  _repetitions([p for p, _ in trips], pats, pattern_passes), rows,
                  blocks.first_cell)


@dataclass(frozen=True)
class Evaluated:
    """One model on one wheel path and segment: yearly values per distress over its cells."""

    model: str
    headline: str
    values: dict            # distress -> ndarray years x cells
    units: dict             # distress -> unit
    valid: dict             # distress -> bool ndarray years x cells
    notes: dict             # distress -> validity note


def evaluate(model: str, structure, paper_model, blocks: Blocks, sel: np.ndarray, vehicle,
             wander_sd_m: float, load_factor: float = 1.0) -> Evaluated:
    """The distress model on the cells ``sel`` of one wheel path (adapter to models)."""
    from models import route_damage

    res = route_damage.location_damage(
        model, structure, blocks.loads(sel) * load_factor, blocks.repetitions,
        pressure_pa=vehicle.tyre_pressure_pa, layout=vehicle.tyre_layout,
        dual_spacing_m=vehicle.dual_spacing_m, speed_m_s=blocks.speeds(sel),
        wander_sd_m=wander_sd_m, coefficients=paper_model if model == "paper" else None)
    d = res.distresses
    return Evaluated(model, res.headline, {k: v.values for k, v in d.items()},
                     {k: v.unit for k, v in d.items()}, {k: v.valid for k, v in d.items()},
                     {k: v.validity_note for k, v in d.items()})


def _worse_path(ev_by_side: dict[str, Evaluated], distress: str) -> tuple[np.ndarray, np.ndarray,
                                                                          np.ndarray]:
    """Location-wise the worse wheel path: (values years x cells, side index, valid)."""
    stack = np.stack([ev_by_side[s].values[distress] for s in SIDES])
    side = np.argmax(np.nan_to_num(stack, nan=-np.inf), axis=0)
    vals = np.take_along_axis(stack, side[None], axis=0)[0]
    valid = np.logical_and.reduce([ev_by_side[s].valid[distress] for s in SIDES])
    return vals, side, valid


PARTS = ("damage", "hotspots", "interventions", "rankings", "sensitivity", "paper_locations",
         "esal")
"""What a part of the damage stage returns: lists of row dicts, except ``hotspots``, a list of
column chunks (:class:`ColumnChunks`), one per strategy, model and wander."""


def cache_root():
    """trackwear's cache folder: ``$TRACKWEAR_CACHE``, else ``~/.cache/trackwear``."""
    import os
    from pathlib import Path

    return Path(os.environ.get("TRACKWEAR_CACHE") or Path.home() / ".cache" / "trackwear")


class PathLoadStore:
    """Vehicle runs' path loads as files under a folder, by the cache key of the simulation
    that made them.

    Default folder ``$TRACKWEAR_CACHE/path_loads``. A cached simulation's result holds its
    runs' :class:`StoredPathLoads`, so the files live as long as that cache entry:
    :meth:`prune` removes those older than the cache's expiry.
    """

    def __init__(self, root=None):
        from pathlib import Path

        self.root = Path(root) if root is not None else cache_root() / "path_loads"

    def put(self, key: str, i: int, pl: PathLoads) -> StoredPathLoads:
        """Write run ``i`` of the simulation with cache key ``key`` (``.npz``, atomically: a
        crash leaves no partial file); returns its :class:`StoredPathLoads`."""
        import os

        from pipeline.atomic import atomic_write

        name = f"{key[:2]}/{key}-{i}.npz"
        with atomic_write(self.root / name, suffix=".npz") as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, x0_m=np.float64(pl.x0_m), dx_m=np.float64(pl.dx_m),
                         wheel_names=np.asarray(pl.wheel_names, dtype=str), force_n=pl.force_n,
                         speed_m_s=pl.speed_m_s, covered=pl.covered,
                         speed_row=np.asarray(pl.speed_row or (), dtype=np.int64))
            nbytes = os.path.getsize(tmp)
        return StoredPathLoads(name, float(pl.x0_m), float(pl.dx_m), tuple(pl.wheel_names),
                               pl.n_cells, nbytes)

    def prune(self, max_age_s: float) -> int:
        """Remove the files not written for ``max_age_s`` seconds; returns how many."""
        import time

        cutoff, n = time.time() - max_age_s, 0
        for f in self.root.glob("*/*.npz"):
            try:
                if f.stat().st_mtime < cutoff:
                    f.unlink()
                    n += 1
            except OSError:  # removed meanwhile by another run
                pass
        return n


class FolderStore:
    """Layered responses of the damage tables as ``.npy`` files under a folder.

    Default folder ``$TRACKWEAR_CACHE/responses`` (``~/.cache/trackwear/responses``). Files
    are written complete and renamed into place, so a crashed run leaves no partial file; a
    file that cannot be read counts as absent.
    """

    def __init__(self, root=None):
        from pathlib import Path

        self.root = Path(root) if root is not None else cache_root() / "responses"

    def _path(self, key: str):
        return self.root / key[:2] / f"{key}.npy"

    def get(self, key: str):
        try:
            return np.load(self._path(key), allow_pickle=False)
        except (OSError, ValueError):
            return None

    def put(self, key: str, value: np.ndarray) -> None:
        from pipeline.atomic import atomic_write

        path = self._path(key)
        try:
            with atomic_write(path, suffix=".npy") as tmp:
                with open(tmp, "wb") as f:
                    np.save(f, np.asarray(value), allow_pickle=False)
        except OSError:
            pass  # a cache: a full or read-only disk only costs the recomputation


def use_folder_store() -> None:
    """Keep the damage tables' layered responses on disk (:class:`FolderStore`)."""
    from models import route_damage

    if route_damage.node_store() is None:
        route_damage.use_node_store(FolderStore())


def _context(plan, cases: Sequence[dict]) -> _Context:
    use_folder_store()
    pl = cases[0]["path_loads"]
    ctx = _Context(plan, pl.chainage_m())
    ctx.n_axles = len({_axle(n) for n in pl.wheel_names})
    return ctx


def _wanders(dmg_cfg) -> list[float]:
    w = [dmg_cfg.wander_sd_m]
    if dmg_cfg.compare_wander_sd_m > 0 and dmg_cfg.compare_wander_sd_m != dmg_cfg.wander_sd_m:
        w.append(dmg_cfg.compare_wander_sd_m)
    return w


def strategy_blocks(cases: Sequence[dict], strategy: str, pattern_passes: pd.DataFrame,
                    window: tuple[int, int] | None = None) -> dict[str, Blocks]:
    """Both wheel paths' load blocks of one strategy's vehicle runs (in the order of
    ``cases``), the runs' path loads read one at a time.

    The blocks :func:`blocks_for` gives for those runs, both sides in one pass over the files,
    so a damage part holds the blocks and one run's path loads instead of the blocks and every
    run's (18 km, 60 runs: 85 MB less). The block order is the loading sequence of
    order-dependent models (strain hardening), so it is kept. ``window`` (first cell, end
    cell): the blocks of those cells only (:attr:`Blocks.first_cell`); default all cells.
    """
    return _filled_blocks(_strategy_runs(cases, strategy), SIDES, pattern_passes, window)


def _strategy_runs(cases: Sequence[dict], strategy: str) -> list[tuple[str, int, object]]:
    """(pattern, seed, path loads) of the strategy's vehicle runs, in the order of ``cases``."""
    runs = [(c["tag"]["pattern"], int(c["tag"]["seed"]), c["path_loads"])
            for c in cases if c["tag"]["strategy"] == strategy]
    if not runs:
        raise ValueError(f"no vehicle runs of strategy {strategy!r}")
    return runs


def strategy_damage(plan, strategy: str, cases: Sequence[dict]) -> dict[str, list]:
    """One strategy's part of the damage stage (guided): every model's rows along both wheel
    paths, hot spots, intervention years, route values (all trips and per trip) and, for
    passive, the sensitivity cases. ``cases`` are that strategy's vehicle runs.

    The part goes along the route a window of segments at a time (:meth:`_Context.windows`),
    holding that window's load blocks only (:func:`strategy_blocks`): every evaluation of a
    segment reads the blocks of its own cells, so the rows are those of the blocks of the
    whole route, in the same order.
    """
    ctx = _context(plan, cases)
    dmg_cfg = plan.config.damage
    wander = _wanders(dmg_cfg)[0]
    seeds = sorted({seed for _, seed, _ in _strategy_runs(cases, strategy)})
    models = [_ModelRows(ctx, strategy, model, wander) for model in dmg_cfg.models]
    per_seed = ([(seed, _RouteValues(ctx, strategy, dmg_cfg.headline, wander, seed))
                 for seed in seeds] if len(seeds) > 1 else [])
    sens = _sensitivity(ctx, wander) if strategy == "passive" else []
    for segs, window in ctx.windows():
        blocks = one = None  # the last window's blocks go before this one's are read
        blocks = strategy_blocks(cases, strategy, plan.pattern_passes, window)
        one = {seed: {side: blocks_of_seeds(blocks[side], [seed], plan.pattern_passes)
                      for side in SIDES} for seed, _ in per_seed}
        for i in segs:
            for rows in models:
                rows.add(i, blocks)
            for seed, rv in per_seed:
                rv.add(i, one[seed])
            for _, rv in sens:
                rv.add(i, blocks)
    out: dict[str, list] = {k: [] for k in PARTS}
    for rows in models:
        rows.close(out)
    if per_seed:
        for _, rv in per_seed:
            out["rankings"] += rv.rows()
    else:  # one trip: its value is the all-trips value
        out["rankings"] += [dict(r, seed=seeds[0]) for r in out["rankings"]
                            if r["seed"] == -1 and r["damage_model"] == dmg_cfg.headline]
    out["sensitivity"] += _sensitivity_rows(ctx, sens)
    out["esal"] = [dict(strategy=k[0], segment_id=k[1], horizon_years=k[2], esal=v)
                   for k, v in ctx.esal.items()]
    return out


def wander_damage(plan, strategy: str, cases: Sequence[dict]) -> dict[str, list]:
    """The headline model for one strategy with human-driven wander (the comparison), at
    :data:`COARSE_STRIDE` cells, a window of segments at a time (as :func:`strategy_damage`)."""
    ctx = _context(plan, cases)
    dmg_cfg = plan.config.damage
    out: dict[str, list] = {k: [] for k in PARTS}
    wanders = _wanders(dmg_cfg)
    if len(wanders) < 2:
        return out
    rows = _ModelRows(ctx, strategy, dmg_cfg.headline, wanders[1], stride=COARSE_STRIDE)
    for segs, window in ctx.windows():
        blocks = None
        blocks = strategy_blocks(cases, strategy, plan.pattern_passes, window)
        for i in segs:
            rows.add(i, blocks)
    rows.close(out)
    return out


def wander_strategies(plan, parts: Sequence[dict]) -> list[str]:
    """Which strategies get the wander comparison, from the guided parts' rankings."""
    if len(_wanders(plan.config.damage)) < 2:
        return []
    rankings = [r for p in parts for r in p["rankings"]]
    return comparison_strategies(rankings, plan.strategies, plan.config.damage.headline,
                                 max(plan.years))


def combine(plan, parts: Sequence[dict], cases: Sequence[dict],
            n_axles: int | None = None) -> dict[str, pd.DataFrame]:
    """The damage stage's frames from its parts (and the paper model's segment rows from the
    cases' wheel loads; ``n_axles``, the train's axles, defaults to the cases' path loads')."""
    out = {k: [r for p in parts for r in p[k]] for k in PARTS}
    frames = {k: pd.DataFrame(v, columns=list(COLUMNS[k])) if k in COLUMNS else pd.DataFrame(v)
              for k, v in out.items() if k != "hotspots"}
    frames["hotspots"] = column_frame(out["hotspots"], HOTSPOT_DTYPES)
    frames["damage"] = with_reductions(frames["damage"])
    n_axles = _n_axles(cases) if n_axles is None else n_axles
    frames["paper"] = (paper_rows(plan, cases, frames["paper_locations"], frames["esal"],
                                  n_axles) if "paper" in plan.config.damage.models
                       else pd.DataFrame(columns=list(DAMAGE_COLUMNS)))
    return frames


def part(kind: str, plan, strategy: str, cases: Sequence[dict]) -> dict[str, list]:
    """One part of the damage stage for one strategy's vehicle runs: ``guided``
    (:func:`strategy_damage`) or ``wander`` (:func:`wander_damage`)."""
    if kind == "guided":
        return strategy_damage(plan, strategy, cases)
    if kind == "wander":
        return wander_damage(plan, strategy, cases)
    raise ValueError(f"kind must be 'guided' or 'wander', got {kind!r}")


def route_damage(plan, cases: Sequence[dict], call=None, gather=None, *,
                 release: bool = False) -> dict[str, pd.DataFrame]:
    """The damage stage's fan-out, written once: :func:`strategy_damage` for every strategy,
    then :func:`wander_damage` for :func:`wander_strategies`, then :func:`combine`.

    ``call(kind, plan, strategy, cases)`` runs :func:`part` (or submits it and returns a
    future; default: runs it here); ``gather(list)`` turns what the calls returned into parts.
    ``release``: each case's ``path_loads`` is set to None as soon as no part needs it any
    more (after the guided parts for a strategy without a wander part, else after the wander
    parts), before the frames are combined. A run's path loads are 2 MB on an 18 km route, 0.9
    GB for 480 runs: a caller that keeps the cases only for :func:`pipeline.assess.finish`
    (which reads no path loads) frees them this way.

    Returns
    -------
    dict of DataFrame
        ``damage`` rows of the location models, ``paper`` rows (the paper's segment model),
        ``hotspots``, ``interventions``, ``rankings``, ``sensitivity``.
    """
    call = call or part
    gather = gather or list
    by = {s: [c for c in cases if c["tag"]["strategy"] == s] for s in plan.strategies}
    n_axles = _n_axles(cases)
    parts = gather([call("guided", plan, s, by[s]) for s in plan.strategies if by[s]])
    wander = wander_strategies(plan, parts)
    if release:
        _release([c for s in plan.strategies if s not in wander for c in by[s]])
    parts += gather([call("wander", plan, s, by[s]) for s in wander])
    if release:
        _release(cases)
    return combine(plan, parts, cases, n_axles=n_axles)


def _n_axles(cases: Sequence[dict]) -> int:
    return len({_axle(n) for n in cases[0]["path_loads"].wheel_names})


def _release(cases: Sequence[dict]) -> None:
    """Drop the cases' path loads and return the freed pages to the system
    (:func:`pipeline.memory.trim`: glibc would keep them in this process's heap)."""
    from pipeline import memory

    for c in cases:
        c["path_loads"] = None
    memory.trim()


def paper_rows(plan, cases, locations: pd.DataFrame, esal_rows: pd.DataFrame,
               n_axles: int) -> pd.DataFrame:
    """The paper model's segment rows (eqs 5-8 on each axle's static plus rms dynamic load,
    :func:`pipeline.assess.damage_frame`) in the damage dataset's layout."""
    from pipeline.assess import damage_frame

    wl = pd.concat([c["wheel_loads"] for c in cases], ignore_index=True)
    df = damage_frame(plan.config.segments, wl, plan.pattern_passes, plan.strategies)
    keys = ["strategy", "segment_id", "horizon_years"]
    if not locations.empty:
        df = df.merge(locations.rename(columns={"p95": "delta_p_p95_mm", "max": "delta_p_max_mm",
                                                "at": "hotspot_chainage_m",
                                                "side": "hotspot_wheel_path"}),
                      on=keys, how="left")
    else:
        for c in ("delta_p_p95_mm", "delta_p_max_mm", "hotspot_chainage_m"):
            df[c] = math.nan
        df["hotspot_wheel_path"] = ""
    df = df.merge(esal_rows, on=keys, how="left") if not esal_rows.empty else df.assign(esal=math.nan)
    df["damage_model"] = "paper"
    df["distress"] = "permanent_deformation"
    df["value"] = df["delta_p_mm"]
    df["unit"] = "mm"
    df["axle_passes"] = df["passes"].astype("int64") * n_axles
    df["wander_sd_m"] = plan.config.damage.wander_sd_m
    from models.pavement import LIMITATIONS

    df["validity_note"] = np.where(df["valid"], "", LIMITATIONS[2])
    df["hotspot_wheel_path"] = df["hotspot_wheel_path"].fillna("")
    return df[list(DAMAGE_COLUMNS)]


HOTSPOT_DTYPES = {"strategy": object, "damage_model": object, "distress": object,
                  "horizon_years": np.int32, "wander_sd_m": np.float64, "wheel_path": object,
                  "segment_id": object, "chainage_m": np.float64, "value": np.float64,
                  "unit": object, "valid": np.bool_}
"""The ``hotspots`` columns and their dtypes (the dataset's schema: ``pipeline.schemas``)."""


COLUMNS = {
    "damage": DAMAGE_COLUMNS,
    "hotspots": tuple(HOTSPOT_DTYPES),
    "interventions": ("strategy", "damage_model", "distress", "segment_id", "wander_sd_m",
                      "level", "unit", "year", "valid", "note"),
    "rankings": ("strategy", "damage_model", "distress", "horizon_years", "wander_sd_m", "seed",
                 "route_value", "unit", "valid"),
    "sensitivity": ("case", "strategy", "damage_model", "distress", "horizon_years",
                    "route_value", "unit", "valid"),
}


class ColumnChunks:
    """Rows gathered as column arrays, not one dict per row.

    A part of the damage stage has one ``hotspots`` row per location, wheel path, horizon and
    location model: 216 000 rows per strategy on an 18 km route at 1 m (18 000 cells x 2 wheel
    paths x 3 horizons x 2 models). Held as dicts in the process that gathers every strategy's
    part, they took 572 bytes a row (0.99 GB for eight strategies); as columns they take 82
    (0.14 GB), the strings shared within a chunk, and pickle to half the size.

    Parameters
    ----------
    dtypes : dict
        Column name -> numpy dtype, in the frame's column order.
    """

    def __init__(self, dtypes: dict):
        self.dtypes = dict(dtypes)
        self._parts: dict[str, list] = {c: [] for c in self.dtypes}

    def add(self, n: int, **values) -> None:
        """``n`` rows; each column's value is a scalar (repeated) or an array of length ``n``."""
        if set(values) != set(self.dtypes):
            raise ValueError(f"columns {sorted(values)} differ from {sorted(self.dtypes)}")
        arrays = {}
        for c, dt in self.dtypes.items():
            v = values[c]
            if np.ndim(v) == 0:
                a = np.empty(n, dtype=dt)
                a.fill(v)  # a string: one object shared by the rows (np.full would copy it)
            else:
                a = np.asarray(v, dtype=dt)
                if a.shape != (n,):
                    raise ValueError(f"column {c!r} has shape {a.shape}, expected ({n},)")
            arrays[c] = a
        for c, a in arrays.items():  # all or nothing: the columns stay the same length
            self._parts[c].append(a)

    def columns(self) -> dict[str, np.ndarray]:
        """Every column as one array."""
        return {c: (np.concatenate(v) if v else np.empty(0, dtype=self.dtypes[c]))
                for c, v in self._parts.items()}


def column_frame(chunks: Sequence[dict], dtypes: dict) -> pd.DataFrame:
    """One frame from :meth:`ColumnChunks.columns` chunks (an empty frame with the columns
    when there are none)."""
    # the concatenated columns are the frame's own: copy=False keeps pandas from copying them
    # into consolidated blocks (another 0.13 GB for an 18 km route's hotspots)
    return pd.DataFrame({c: (np.concatenate([ch[c] for ch in chunks]) if chunks
                             else np.empty(0, dtype=dt)) for c, dt in dtypes.items()},
                        copy=False)


WINDOW_CELLS = 4096
"""The cells of the segments a damage part evaluates together (:meth:`_Context.windows`; a
longer segment is one window): the part holds the load blocks of one window at a time. On an
18 km route at 1 m, a strategy's 60 runs as blocks of the whole route take 104 MB (float32
loads and speeds, 360 axle runs a wheel path, 18 000 cells); of a window, 24 MB at most."""

COARSE_STRIDE = 5
"""Every 5th cell (5 m at 1 m resolution) for the wander comparison, the per-seed ranking and
the sensitivity: they compare strategies and cases, not locate hot spots."""


def comparison_strategies(rankings: list[dict], strategies: Sequence[str], headline: str,
                          horizon: int) -> list[str]:
    """Passive, the proposed law and the best valid strategy of the guided headline ranking."""
    from models.control import PROPOSED

    rows = [r for r in rankings if r["damage_model"] == headline and r["seed"] == -1
            and r["horizon_years"] == horizon and r["valid"] and r["distress"] in RUT_DISTRESSES]
    best = min(rows, key=lambda r: r["route_value"])["strategy"] if rows else None
    return [s for s in strategies if s in {"passive", PROPOSED, best}]


SENSITIVITY_CASES = (("base", 1.0, 1.0), ("axle_load_-10pct", 0.9, 1.0),
                     ("axle_load_+10pct", 1.1, 1.0), ("subgrade_modulus_-25pct", 1.0, 0.75),
                     ("subgrade_modulus_+25pct", 1.0, 1.25))
"""(case, axle-load factor, subgrade-modulus factor) of the sensitivity dataset."""


def _side_at(side_idx: np.ndarray, x: np.ndarray, at: float) -> str:
    if math.isnan(at):
        return ""
    return SIDES[int(side_idx[int(np.argmin(np.abs(x - at)))])]


def esal(axle_load_n: np.ndarray, repetitions: np.ndarray) -> float:
    """80 kN ESALs of a segment: the mean over its locations of sum_b n_b (P_b / 80 kN)^4.

    Taking the fourth power of the axle load at each location (static plus the dynamic load
    there) includes the dynamic road-stress factor of a spatially repeatable fleet (Cebon's
    weighted-stress criterion) instead of a mean factor.
    """
    per_loc = (repetitions[:, None] * (axle_load_n / STANDARD_AXLE_N) ** 4).sum(axis=0)
    return float(per_loc.mean())


def reduction_pct(value, base) -> np.ndarray:
    """100 (1 - value / base) [%], without numpy's warnings: NaN where both are 0 (no passive
    and no strategy distress, e.g. a horizon without passes) or the base is missing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return 100.0 * (1.0 - np.asarray(value, dtype=float) / np.asarray(base, dtype=float))


def with_reductions(df: pd.DataFrame) -> pd.DataFrame:
    """``reduction_vs_passive_pct`` of ``value`` against passive, same everything else."""
    if df.empty:
        return df
    keys = ["damage_model", "distress", "segment_id", "horizon_years", "wander_sd_m"]
    ref = df[df.strategy == "passive"].set_index(keys)["value"]
    base = np.array([ref.get(tuple(k), np.nan) for k in df[keys].itertuples(index=False)])
    df["reduction_vs_passive_pct"] = reduction_pct(df["value"].to_numpy(), base)
    return df


class _Context:
    """What every model evaluation of one run shares."""

    def __init__(self, plan, chain):
        from pipeline.assess import segment_model

        self.plan, self.cfg, self.chain = plan, plan.config, chain
        self.horizons = sorted(int(y) for y in plan.years)
        self.k = {y: i for i, y in enumerate(self.horizons)}
        self.total = plan.pattern_passes.groupby("horizon_years")["passes"].sum()
        self.n_axles = 0  # set from the vehicle runs' wheels (see _context)
        self.sel = [(chain >= s.chainage_start_m - 1e-9) & (chain < s.chainage_end_m - 1e-9)
                    for s in self.cfg.segments]
        self.paper_models = [segment_model(s) for s in self.cfg.segments]
        self.esal: dict[tuple[str, str, int], float] = {}

    def cells(self, i, stride=1):
        return np.flatnonzero(self.sel[i])[::stride]

    def evaluate(self, model, i, blocks, wander, load_factor=1.0, structure=None, stride=1):
        seg = self.cfg.segments[i]
        structure = structure if structure is not None else self.cfg.structure_of(seg)
        cells = self.cells(i, stride)
        return {side: evaluate(model, structure, self.paper_models[i], blocks[side],
                               cells, self.cfg.vehicle, wander, load_factor)
                for side in SIDES}

    def windows(self):
        """The segments in windows of at most :data:`WINDOW_CELLS` cells, each a run of
        consecutive segments (one at least, however long): (segment indices, (first cell,
        end cell)) per window. A damage part holds the load blocks of one window at a time."""
        groups, segs, lo, hi = [], [], None, None
        for i in range(len(self.cfg.segments)):
            c = self.cells(i)
            a, b = (int(c[0]), int(c[-1]) + 1) if c.size else (None, None)
            if segs and a is not None and lo is not None and (
                    max(hi, b) - min(lo, a) > WINDOW_CELLS):
                groups.append((segs, (lo, hi)))
                segs, lo, hi = [], None, None
            segs.append(i)
            if a is not None:
                lo, hi = (a, b) if lo is None else (min(lo, a), max(hi, b))
        if segs:
            groups.append((segs, (lo, hi) if lo is not None else (0, 0)))
        return groups


class _ModelRows:
    """One model's rows along both wheel paths (damage, hot spots, interventions, all-trips
    route values, the paper model's locations), gathered segment by segment (:meth:`add`)
    and handed over by :meth:`close` in the order of the segments."""

    def __init__(self, ctx: _Context, strat: str, model: str, wander: float, stride: int = 1):
        self.ctx, self.strat, self.model, self.wander, self.stride = (ctx, strat, model,
                                                                      wander, stride)
        self.out: dict[str, list] = {k: [] for k in PARTS}
        self.route: dict[tuple[str, int], list] = {}
        self.route_ok: dict[tuple[str, int], bool] = {}
        self.units: dict[str, str] = {}
        self.hot = ColumnChunks(HOTSPOT_DTYPES)

    def add(self, i: int, blocks: dict[str, Blocks]) -> None:
        """Segment ``i``'s rows, from ``blocks`` (both sides; holding the segment's cells)."""
        ctx, out, strat, model, wander = self.ctx, self.out, self.strat, self.model, self.wander
        route, route_ok, units = self.route, self.route_ok, self.units
        seg = ctx.cfg.segments[i]
        levels_rut = ctx.cfg.damage.rut_levels_mm
        reps = blocks[SIDES[0]].repetitions
        ev = ctx.evaluate(model, i, blocks, wander, stride=self.stride)
        e0 = ev[SIDES[0]]
        head, unit_head = e0.headline, e0.units[e0.headline]
        units[head] = unit_head
        cells = ctx.cells(i, self.stride)
        x = ctx.chain[cells]
        axle_load = sum(blocks[s].loads(cells) for s in SIDES)
        stats = {}
        for distress in e0.values:
            vals, side_idx, valid = _worse_path(ev, distress)
            stats[distress] = (vals, side_idx, valid)
        h_vals, h_side, h_valid = stats[head]
        for y in ctx.horizons:
            k = ctx.k[y]
            ok = bool(h_valid[k].all())
            h_mean = segment_stats(h_vals[k], x, seg.chainage_start_m, seg.chainage_end_m)
            route.setdefault((head, y), []).append(h_mean[1])
            route_ok[(head, y)] = route_ok.get((head, y), True) and ok
            seg_esal = esal(axle_load, reps[k])
            if self.stride == 1:
                ctx.esal[(strat, seg.id, y)] = seg_esal
            if model == "paper":
                out["paper_locations"].append(dict(
                    strategy=strat, segment_id=seg.id, horizon_years=y, p95=h_mean[1],
                    max=h_mean[2], at=h_mean[3], side=_side_at(h_side[k], x, h_mean[3])))
                continue
            rut = h_mean[0] if head in RUT_DISTRESSES else math.nan
            for distress, (vals, side_idx, valid) in stats.items():
                mean, p95, mx, at = segment_stats(vals[k], x, seg.chainage_start_m,
                                                  seg.chainage_end_m)
                okd = bool(valid[k].all())
                out["damage"].append(dict(
                    strategy=strat, segment_id=seg.id, chainage_start_m=seg.chainage_start_m,
                    chainage_end_m=seg.chainage_end_m, horizon_years=y,
                    passes=int(round(ctx.total[y])), static_load_kn=math.nan,
                    dynamic_load_kn=math.nan, sigma_v_kpa=math.nan, delta_p_mm=rut,
                    reduction_vs_passive_pct=math.nan, valid=okd, damage_model=model,
                    distress=distress, value=mean, unit=e0.units[distress],
                    delta_p_p95_mm=p95, delta_p_max_mm=mx, hotspot_chainage_m=at,
                    hotspot_wheel_path=_side_at(side_idx[k], x, at),
                    axle_passes=int(round(ctx.total[y])) * ctx.n_axles, esal=seg_esal,
                    wander_sd_m=float(wander),
                    validity_note="" if okd else e0.notes[distress]))
            for side in SIDES:
                e = ev[side]
                self.hot.add(len(x), strategy=strat, damage_model=model, distress=head,
                             horizon_years=y, wander_sd_m=float(wander), wheel_path=side,
                             segment_id=seg.id, chainage_m=x, value=e.values[head][k],
                             unit=unit_head, valid=e.valid[head][k])
        levels = (levels_rut if head in RUT_DISTRESSES else
                  ((ctx.cfg.damage.cracking_level_pct,) if head == "cracking" else ()))
        if head == "fatigue_damage" and "cracking" in stats:
            head_i, levels = "cracking", (ctx.cfg.damage.cracking_level_pct,)
        else:
            head_i = head
        i_vals, _, i_valid = stats[head_i]
        p95 = np.array([segment_stats(i_vals[k], x, seg.chainage_start_m,
                                      seg.chainage_end_m)[1]
                        for k in range(len(ctx.horizons))])
        for level in levels:
            yr = year_reaching(ctx.horizons, p95, level)
            # valid up to the first horizon at or after the year (all of them if not reached)
            upto = (len(ctx.horizons) if math.isnan(yr) else
                    1 + int(np.searchsorted(ctx.horizons, yr - 1e-9)))
            ok = bool(i_valid[:upto].all())
            if not ok:
                note = f"outside calibration: {e0.notes[head_i]}"
            elif math.isnan(yr):
                note = f"not reached within {ctx.horizons[-1]} years"
            else:
                note = ""
            out["interventions"].append(dict(
                strategy=strat, damage_model=model, distress=head_i, segment_id=seg.id,
                wander_sd_m=float(wander), level=float(level), unit=e0.units[head_i],
                year=yr if ok else math.nan, valid=ok, note=note))

    def close(self, out: dict[str, list]) -> None:
        """Append the rows to ``out`` (lists by :data:`PARTS`), the route values last."""
        for (head, y), vals in self.route.items():
            self.out["rankings"].append(dict(
                strategy=self.strat, damage_model=self.model, distress=head, horizon_years=y,
                wander_sd_m=float(self.wander), seed=-1, route_value=float(np.nanmax(vals)),
                unit=self.units[head], valid=self.route_ok[(head, y)]))
        if self.model != "paper":
            self.out["hotspots"].append(self.hot.columns())
        for k, rows in self.out.items():
            out[k] += rows


class _RouteValues:
    """Worst segment p95 of a model's headline distress (per distress: rut on flexible,
    fatigue on concrete segments) at every horizon, gathered segment by segment."""

    def __init__(self, ctx: _Context, strat: str, model: str, wander: float, seed: int,
                 load_factor: float = 1.0, subgrade_factor: float = 1.0,
                 stride: int = COARSE_STRIDE):
        self.ctx, self.strat, self.model, self.wander, self.seed = (ctx, strat, model, wander,
                                                                    seed)
        self.load_factor, self.subgrade_factor, self.stride = load_factor, subgrade_factor, stride
        self.route: dict[tuple[str, int], list] = {}
        self.ok: dict[tuple[str, int], bool] = {}
        self.units: dict[str, str] = {}

    def add(self, i: int, blocks: dict[str, Blocks]) -> None:
        ctx = self.ctx
        seg = ctx.cfg.segments[i]
        st = ctx.cfg.structure_of(seg)
        if st is not None and self.subgrade_factor != 1.0:
            st = _scaled_subgrade(st, self.subgrade_factor)
        ev = ctx.evaluate(self.model, i, blocks, self.wander, self.load_factor, structure=st,
                          stride=self.stride)
        head = ev[SIDES[0]].headline
        self.units[head] = ev[SIDES[0]].units[head]
        vals, _, valid = _worse_path(ev, head)
        x = ctx.chain[ctx.cells(i, self.stride)]
        for y in ctx.horizons:
            k = ctx.k[y]
            self.route.setdefault((head, y), []).append(
                segment_stats(vals[k], x, seg.chainage_start_m, seg.chainage_end_m)[1])
            self.ok[(head, y)] = self.ok.get((head, y), True) and bool(valid[k].all())

    def rows(self) -> list[dict]:
        return [dict(strategy=self.strat, damage_model=self.model, distress=head,
                     horizon_years=y, wander_sd_m=float(self.wander), seed=int(self.seed),
                     route_value=float(np.nanmax(v)), unit=self.units[head],
                     valid=self.ok[(head, y)])
                for (head, y), v in self.route.items()]


def _sensitivity(ctx: _Context, wander: float) -> list[tuple[str, _RouteValues]]:
    """The passive route values of the sensitivity cases (:data:`SENSITIVITY_CASES`)."""
    model = ctx.cfg.damage.headline
    return [(case, _RouteValues(ctx, "passive", model, wander, -1, lf, sf))
            for case, lf, sf in SENSITIVITY_CASES
            if not (sf != 1.0 and model == "paper")]  # the paper's model: no subgrade modulus


def _sensitivity_rows(ctx: _Context, cases: Sequence[tuple[str, _RouteValues]]) -> list[dict]:
    longest = max(ctx.horizons)
    return [dict(case=case, strategy="passive", damage_model=rv.model, distress=r["distress"],
                 horizon_years=longest, route_value=r["route_value"], unit=r["unit"],
                 valid=r["valid"])
            for case, rv in cases for r in rv.rows() if r["horizon_years"] == longest]


def _scaled_subgrade(structure, factor: float):
    import dataclasses

    layers = list(structure.layers)
    layers[-1] = dataclasses.replace(layers[-1], modulus_pa=layers[-1].modulus_pa * factor)
    return dataclasses.replace(structure, layers=tuple(layers))
