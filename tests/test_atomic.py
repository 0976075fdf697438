"""Tests of pipeline.atomic: complete after success, untouched and no temporary after an error."""

from __future__ import annotations

import os
import stat

import pytest

from pipeline.atomic import atomic_dir, atomic_write


class Boom(Exception):
    pass


def test_atomic_write_complete_after_success(tmp_path):
    target = tmp_path / "sub" / "table.bin"  # the folder is created
    data = os.urandom(1 << 20)
    with atomic_write(target) as tmp:
        assert tmp.parent == target.parent and tmp != target
        assert not target.exists()  # nothing at the final path while writing
        tmp.write_bytes(data)
    assert target.read_bytes() == data
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert [p.name for p in target.parent.iterdir()] == ["table.bin"]
    with atomic_write(target, suffix=".net.xml") as tmp:  # replaces an existing file
        assert tmp.name.endswith(".net.xml")
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert [p.name for p in target.parent.iterdir()] == ["table.bin"]


@pytest.mark.parametrize("exc", [Boom, KeyboardInterrupt])
def test_atomic_write_error_keeps_the_old_file_and_no_temporary(tmp_path, exc):
    target = tmp_path / "report.pdf"
    target.write_bytes(b"old content")
    with pytest.raises(exc):
        with atomic_write(target) as tmp:
            tmp.write_bytes(b"half of the new")
            raise exc()
    assert target.read_bytes() == b"old content"
    assert [p.name for p in tmp_path.iterdir()] == ["report.pdf"]
    with pytest.raises(Boom):  # no old file: none appears
        with atomic_write(tmp_path / "new.pdf") as tmp:
            tmp.write_bytes(b"x")
            raise Boom()
    assert [p.name for p in tmp_path.iterdir()] == ["report.pdf"]


def test_atomic_dir_replaces_a_folder_or_leaves_it(tmp_path):
    target = tmp_path / "run_id=r1"
    with atomic_dir(target) as tmp:
        (tmp / "part-0.parquet").write_bytes(b"one")
        assert not target.exists()
    assert (target / "part-0.parquet").read_bytes() == b"one"
    with pytest.raises(Boom):
        with atomic_dir(target) as tmp:
            (tmp / "part-0.parquet").write_bytes(b"two, half")
            raise Boom()
    assert (target / "part-0.parquet").read_bytes() == b"one"
    assert [p.name for p in tmp_path.iterdir()] == ["run_id=r1"]
    with atomic_dir(target) as tmp:
        (tmp / "part-0.parquet").write_bytes(b"two")
    assert [p.name for p in target.iterdir()] == ["part-0.parquet"]
    assert (target / "part-0.parquet").read_bytes() == b"two"
    assert [p.name for p in tmp_path.iterdir()] == ["run_id=r1"]


def test_datasets_write_run_places_all_partitions_or_none(tmp_path, monkeypatch):
    import pandas as pd
    import pyarrow.parquet as pq

    from pipeline import datasets, schemas

    def empty(name):
        return pd.DataFrame({f.name: pd.Series([], dtype=f.type.to_pandas_dtype())
                             for f in schemas.schema(name)})

    frames = {n: empty(n) for n in ("comfort", "damage")}
    real = pq.write_table
    calls = []

    def failing(table, where, *a, **k):
        calls.append(where)
        if len(calls) == 2:
            raise Boom()
        return real(table, where, *a, **k)

    monkeypatch.setattr(pq, "write_table", failing)
    with pytest.raises(Boom):
        datasets.write_run(tmp_path, "demo", "r1", frames)
    left = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert left == [] and not any(p.name.startswith("run_id=") for p in tmp_path.rglob("*"))
    monkeypatch.setattr(pq, "write_table", real)
    placed = datasets.write_run(tmp_path, "demo", "r1", frames)
    assert all((p / "part-0.parquet").is_file() for p in placed)
    assert list(tmp_path.rglob(".*")) == []  # no temporary or moved-aside folder


def _hotspots(n: int):
    import numpy as np
    import pandas as pd

    return pd.DataFrame({
        "strategy": np.where(np.arange(n) % 2, "passive", "sh"), "damage_model": "layered",
        "distress": "total_rut", "horizon_years": np.full(n, 10, dtype=np.int32),
        "wander_sd_m": 0.0, "wheel_path": "left", "segment_id": "S1",
        "chainage_m": np.arange(n) * 0.5, "value": np.linspace(0.0, 9.0, n), "unit": "mm",
        "valid": np.arange(n) % 3 > 0})


def test_long_frames_are_written_in_row_groups_and_read_back_whole(tmp_path, monkeypatch):
    import pandas as pd
    import pyarrow.parquet as pq

    from pipeline import datasets

    monkeypatch.setattr(datasets, "ROW_GROUP_ROWS", 4)
    frame = _hotspots(10)
    (part,) = datasets.write_run(tmp_path, "demo", "r1", {"hotspots": frame})
    meta = pq.ParquetFile(part / "part-0.parquet").metadata
    assert (meta.num_row_groups, meta.num_rows) == (3, 10)  # 4 + 4 + 2 rows
    back = datasets.read(tmp_path, "hotspots", route="demo", run_id="r1")
    pd.testing.assert_frame_equal(back.drop(columns=["route", "run_id"]), frame)
    assert pq.read_schema(part / "part-0.parquet").equals(
        datasets.schemas.schema("hotspots"), check_metadata=False)


def test_a_value_that_does_not_convert_in_a_later_row_group_leaves_nothing(tmp_path,
                                                                          monkeypatch):
    from pipeline import datasets

    monkeypatch.setattr(datasets, "ROW_GROUP_ROWS", 4)
    bad = _hotspots(10).astype({"value": object})
    bad.loc[9, "value"] = "nine"  # in the third row group
    out = tmp_path / "out"
    with pytest.raises((TypeError, ValueError)):
        datasets.write_run(out, "demo", "r1", {"comfort": _empty("comfort"), "hotspots": bad})
    assert not out.exists()  # no partition, no temporary, no folder made for them
    (out / "datasets").mkdir(parents=True)
    with pytest.raises((TypeError, ValueError)):
        datasets.write_run(out, "demo", "r1", {"comfort": _empty("comfort"), "hotspots": bad})
    assert list(out.rglob("*")) == [out / "datasets"]  # what was there stays


def _empty(name):
    import pandas as pd

    from pipeline import schemas

    return pd.DataFrame({f.name: pd.Series([], dtype=f.type.to_pandas_dtype())
                         for f in schemas.schema(name)})
