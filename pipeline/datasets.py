"""Atomic, hive-partitioned Parquet datasets of a run.

Layout: ``OUT/datasets/<name>/route=<route>/run_id=<run_id>/part-0.parquet``.

Each partition of a run is written complete into a hidden temporary folder beside its final
place (:func:`pipeline.atomic.atomic_dir`, same filesystem); only when every partition of the
run is written are they moved into place, each with one ``os.replace`` of its folder. A previous
partition of the same route and run id is moved aside first and deleted only after the new one
is in place. A failure while writing therefore leaves no partial partition in ``datasets/``.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Mapping
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from models.errors import InputError
from pipeline import schemas
from pipeline.atomic import atomic_dir

NAME_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_name(kind: str, value: str) -> str:
    """Validate a route name or run id before it becomes a path part.

    Allowed: letters, digits, ``-`` and ``_``, 1 to 64 characters.
    """
    if not isinstance(value, str) or not NAME_RE.match(value):
        raise InputError(f"{kind} must be 1-64 letters, digits, '-' or '_' "
                         f"(it becomes a folder name); got {value!r}")
    return value


def _columns(name: str, frame: pd.DataFrame) -> list[str]:
    """The dataset's columns, in order; missing or extra columns in ``frame`` are errors."""
    want = [f.name for f in schemas.schema(name)]
    missing = [c for c in want if c not in frame.columns]
    extra = [c for c in frame.columns if c not in want]
    if missing or extra:
        raise ValueError(f"dataset {name!r}: columns do not match its schema; missing {missing}, "
                         f"unexpected {extra}; required {want}")
    return want


def to_table(name: str, frame: pd.DataFrame) -> pa.Table:
    """Convert ``frame`` to the dataset's explicit schema; missing or extra columns are errors."""
    return pa.Table.from_pandas(frame[_columns(name, frame)], schema=schemas.schema(name),
                                preserve_index=False)


ROW_GROUP_ROWS = 262_144
"""A frame longer than this is converted to Arrow and written this many rows at a time (one
Parquet row group each): an 18 km route's ``hotspots`` (1.7 M rows) then never exist as a
whole Arrow table beside the frame."""


def _write_parquet(name: str, frame: pd.DataFrame, path: Path) -> None:
    if len(frame) <= ROW_GROUP_ROWS:
        pq.write_table(to_table(name, frame), path)
        return
    with pq.ParquetWriter(path, schemas.schema(name)) as writer:
        for start in range(0, len(frame), ROW_GROUP_ROWS):
            writer.write_table(to_table(name, frame.iloc[start:start + ROW_GROUP_ROWS]))


def partition_dir(out_dir: Path, name: str, route: str, run_id: str) -> Path:
    return Path(out_dir) / "datasets" / name / f"route={route}" / f"run_id={run_id}"


def write_run(out_dir, route: str, run_id: str, frames: Mapping[str, pd.DataFrame]) -> list[Path]:
    """Write the datasets of one run atomically; returns the partition directories.

    Parameters
    ----------
    out_dir : path
        Output root ``OUT``.
    route, run_id : str
        Partition keys, validated by :func:`check_name`.
    frames : mapping name -> DataFrame
        One frame per dataset, with exactly the columns of :mod:`pipeline.schemas`.
    """
    out_dir = Path(out_dir)
    check_name("route", route)
    check_name("run_id", run_id)
    for name, df in frames.items():  # every frame's columns checked before anything is written
        _columns(name, df)
    dirs = [partition_dir(out_dir, name, route, run_id) for name in frames]
    made = {p for d in dirs for p in (d.parent, *d.parent.parents) if not p.exists()}
    try:
        # one table at a time, all written before any is moved into place; a frame whose
        # values do not convert to its schema fails here and nothing is placed
        with contextlib.ExitStack() as stack:
            for (name, df), d in zip(frames.items(), dirs):
                tmp = stack.enter_context(atomic_dir(d))
                _write_parquet(name, df, tmp / "part-0.parquet")
    except BaseException:
        for p in sorted(made, key=lambda p: len(p.parts), reverse=True):  # folders made here
            with contextlib.suppress(OSError):
                p.rmdir()
        raise
    return dirs


def read(out_dir, name: str, route: str | None = None, run_id: str | None = None,
         where=None) -> pd.DataFrame:
    """Read dataset ``name`` (optionally one route and run) into a DataFrame.

    ``where``, a :mod:`pyarrow.dataset` expression (e.g. ``ds.field("horizon_years") == 10``),
    keeps only the rows it is true for, as they are read: a run's ``hotspots`` on a long route
    have millions of rows, of which a report needs one model at one horizon. The partition keys
    come back as string columns ``route`` and ``run_id``.
    """
    root = Path(out_dir) / "datasets" / name
    sch = schemas.schema(name)
    if not root.exists():
        return pd.DataFrame({f.name: pd.Series(dtype=object) for f in sch})
    part = ds.partitioning(schemas.partitioning_schema(), flavor="hive")
    full = pa.schema(list(sch) + list(schemas.partitioning_schema()), metadata=sch.metadata)
    dataset = ds.dataset(root, format="parquet", partitioning=part, schema=full,
                         exclude_invalid_files=True)
    flt = None
    if route is not None:
        flt = ds.field("route") == route
    if run_id is not None:
        f2 = ds.field("run_id") == run_id
        flt = f2 if flt is None else flt & f2
    if where is not None:
        flt = where if flt is None else flt & where
    return dataset.to_table(filter=flt).to_pandas()
