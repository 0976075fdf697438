"""P50 and P95 over the sample trips (seeds) of the route report's headline figures.

A run simulates K sample trips per service pattern (``[sumo] sample_trips``, the CLI's
``--seeds``); trip k of every pattern is seed k (the ``seed`` column of ``comfort``,
``wheel_loads`` and ``rankings``). The per-seed value of a figure is the report's own rule for
that figure (:mod:`reports.route_data`, :mod:`reports.headline`) applied to the rows of seed k
only; its band is the 50th and the 95th percentile of those K values:

* percentiles by :func:`numpy.percentile` with its default method ``"linear"`` (Hyndman and
  Fan's type 7): the p-th percentile of the sorted values x_0 <= ... <= x_(K-1) lies at position
  p / 100 (K - 1), linear between its two neighbours. With K = 3, P50 is the middle value and
  P95 = x_1 + 0.9 (x_2 - x_1), close to the largest: an interpolation between the trips, not an
  estimate of a 95 % tail;
* one seed gives its single value (P50 = P95 = that value, ``n_seeds`` 1): the band is not
  estimable from one seed and the report says so.

A band is a plain dict ``{"p50": float, "p95": float, "n_seeds": int}`` (JSON-friendly, for
:class:`reports.summary.RouteSummary`); None where there is no per-seed value (a result outside
calibration, or a run that recorded none).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from models.errors import InputError

__all__ = ["METHOD", "PERCENTILES", "band", "bands", "n_seeds", "per_seed"]

PERCENTILES = (50.0, 95.0)
"""The percentiles of a band [%]."""

METHOD = "linear"
"""The :func:`numpy.percentile` method (numpy's default)."""


def band(values: Sequence[float]) -> dict | None:
    """P50 and P95 of per-seed values.

    Parameters
    ----------
    values : sequence of float
        One value per seed, in the figure's unit; non-finite values (a seed without a result)
        are left out and not counted.

    Returns
    -------
    dict or None
        ``{"p50": float, "p95": float, "n_seeds": int}`` by :func:`numpy.percentile` (method
        :data:`METHOD`); for one value both percentiles are that value; None without any
        finite value.
    """
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    p50, p95 = np.percentile(x, PERCENTILES, method=METHOD)
    return {"p50": float(p50), "p95": float(p95), "n_seeds": int(x.size)}


def per_seed(df: pd.DataFrame, reduce: Callable[[pd.DataFrame], pd.DataFrame],
             figures: Sequence[str], seed: str = "seed") -> dict[str, dict[str, list[float]]]:
    """The per-seed values of figures: ``reduce`` applied to each seed's rows alone.

    Parameters
    ----------
    df : DataFrame
        Rows of several seeds (column ``seed``) and strategies.
    reduce : callable
        The report's rule for the figures: rows -> one row per strategy with a ``strategy``
        column and the ``figures`` columns.
    figures : sequence of str
        Columns of ``reduce``'s result to collect.
    seed : str
        The seed column.

    Returns
    -------
    dict
        figure -> strategy -> values, one per seed that has rows of the strategy, in ascending
        seed order.

    Raises
    ------
    ValueError
        If ``df`` has no ``seed`` column or ``reduce`` does not return the figures.
    """
    if seed not in df.columns:
        raise InputError(f"per-seed values need a {seed!r} column; columns: {list(df.columns)}")
    out: dict[str, dict[str, list[float]]] = {f: {} for f in figures}
    for _, rows in df.groupby(seed, sort=True):
        got = reduce(rows)
        missing = [c for c in ("strategy", *figures) if c not in got.columns]
        if missing:
            raise InputError(f"the per-seed rule returned no columns {missing}; it returned "
                             f"{list(got.columns)}")
        for row in got.to_dict("records"):
            for f in figures:
                out[f].setdefault(str(row["strategy"]), []).append(float(row[f]))
    return out


def bands(values: Mapping[str, Mapping[str, Sequence[float] | None]],
          strategies: Sequence[str]) -> dict[str, dict[str, dict | None]]:
    """figure -> strategy -> :func:`band` of its per-seed values (None: no values).

    ``values`` maps figure -> strategy -> per-seed values, or None where the figure must not
    be given for the strategy (a result outside calibration); every strategy of ``strategies``
    gets an entry, in that order.
    """
    return {f: {s: (None if v.get(s) is None else band(v[s])) for s in strategies}
            for f, v in values.items()}


def n_seeds(seed_bands: Mapping[str, Mapping[str, dict | None]]) -> int:
    """The largest number of seeds behind any band (0 without a band)."""
    return max((b["n_seeds"] for per in seed_bands.values() for b in per.values() if b),
               default=0)

