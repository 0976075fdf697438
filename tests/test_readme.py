"""The README's DuckDB and pandas examples run against real runs and see the latest only."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from models.errors import InputError
from pipeline import assess, datasets

from .conftest import REPO
from .test_flow import small_route

README = (REPO / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Under one folder: an older succeeded run, the latest succeeded run (a weak subgrade
    under every arterial_ac segment, so the route's worst rut differs), and a newer failed run,
    all of route 'demo'."""
    base = tmp_path_factory.mktemp("readme")
    route = small_route(base / "route", name="demo")
    out = base / "out"
    old, _ = assess.assess(route, out, strategies=["passive", "sh"], seeds=1, run_id="old")
    toml = route / "route.toml"
    toml.write_text(toml.read_text().replace('pavement = "arterial_ac"',
                                             'pavement = "arterial_ac_weak_subgrade"'))
    new, _ = assess.assess(route, out, strategies=["passive", "sh"], seeds=1, run_id="new")
    (route / "gtfs" / "trips.txt").write_text("route_id\n")  # a broken feed: a failed run
    with pytest.raises(InputError):
        assess.assess(route, out, strategies=["passive"], seeds=1, run_id="broken")
    return base, out


def test_readme_has_the_examples():
    assert len(blocks("sql")) == 2 and len(blocks("python")) == 1


def test_sql_examples_read_the_latest_succeeded_run(runs, monkeypatch):
    duckdb = pytest.importorskip("duckdb")
    base, out = runs
    monkeypatch.chdir(base)
    statuses = datasets.read(out, "runs").set_index("run_id")["status"].to_dict()
    assert statuses == {"old": "succeeded", "new": "succeeded", "broken": "failed"}
    worst_sql, loads_sql = blocks("sql")

    got = duckdb.sql(worst_sql).df()
    def headline(df):
        return df[(df.horizon_years == 10) & (df.damage_model == "mepdg")
                  & (df.distress == "total_rut") & (df.wander_sd_m == 0)]

    dmg = headline(datasets.read(out, "damage", route="demo", run_id="new"))
    want = dmg.groupby("strategy")["delta_p_p95_mm"].max().sort_values()
    assert got["strategy"].tolist() == want.index.tolist()
    assert got["worst_p95_mm"].to_numpy() == pytest.approx(want.to_numpy(), rel=1e-12)
    assert got["all_valid"].tolist() == [bool(dmg[dmg.strategy == s]["valid"].all())
                                         for s in want.index]
    old = headline(datasets.read(out, "damage", route="demo", run_id="old"))
    assert old["delta_p_p95_mm"].max() != pytest.approx(want.max())

    got = duckdb.sql(loads_sql).df()
    wl = datasets.read(out, "wheel_loads", route="demo", run_id="new")
    wl = wl[wl.wheel.str.startswith("car1.axle1.")]
    assert len(got) == wl.groupby(["segment_id", "strategy"]).ngroups
    want = wl.groupby(["segment_id", "strategy"])["rms_dynamic_load_kn"].mean()
    for row in got.itertuples():
        assert row.rms_kn == pytest.approx(want[(row.segment_id, row.strategy)], rel=1e-12)


def test_python_example_reads_the_latest_succeeded_run(runs, monkeypatch):
    base, out = runs
    monkeypatch.chdir(base)
    scope: dict = {}
    exec(blocks("python")[0], scope)
    assert scope["latest"] == "new"
    comfort = scope["comfort"]
    assert set(comfort["run_id"].astype(str)) == {"new"}
    want = datasets.read(out, "comfort", route="demo", run_id="new")
    assert len(comfort) == len(want) > 0
    assert isinstance(scope["runs"], pd.DataFrame) and len(scope["runs"]) == 3
