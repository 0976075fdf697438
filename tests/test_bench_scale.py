"""The synthetic route generator of bench/scale.py: a short route passes validate's checks."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tests.synthetic import generator

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def route(tmp_path_factory):
    gen = generator()
    spec = gen.RouteSpec(2.0, day_types=2, bands=3, seed=7)
    return gen.generate(tmp_path_factory.mktemp("synthetic") / "r", spec), spec


def test_prepare_accepts_the_generated_route(route):
    from pipeline.assess import prepare

    folder, spec = route
    plan = prepare(folder, ("passive", "sh"), None, 2)
    assert len(plan.patterns) == spec.day_types * spec.bands == 6
    assert len(plan.traffic_jobs) == 6 * 2
    from pipeline import sumo_network

    geo = sumo_network.route_geometry(folder)
    assert len(geo.stops) == spec.n_stops
    assert len(geo.signals) == spec.n_signals
    assert abs(plan.config.segments[-1].chainage_end_m - geo.length_m) <= 1.0
    assert 1950 < geo.length_m < 2050


def test_same_seed_same_bytes(route, tmp_path):
    gen = generator()
    folder, spec = route
    again = gen.generate(tmp_path / "again", spec)
    for f in sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file()):
        assert (again / f).read_bytes() == (folder / f).read_bytes(), f
    other = gen.generate(tmp_path / "other", gen.RouteSpec(2.0, day_types=2, bands=3, seed=8))
    assert (other / "sumo" / "route.tll.xml").read_bytes() != \
        (folder / "sumo" / "route.tll.xml").read_bytes()


def test_demo_sections_are_kept(route):
    folder, _ = route
    demo = tomllib.loads((REPO / "data" / "routes" / "demo" / "route.toml").read_text())
    mine = tomllib.loads((folder / "route.toml").read_text())
    for key in ("vehicle", "road", "structures", "damage"):
        assert mine[key] == demo[key], key
    assert mine["sumo"]["train"] == demo["sumo"]["train"]
    assert mine["timetable"]["day_types"][0]["name"] == "weekday"


def test_sumo_step_changes_only_the_step_length(route, tmp_path):
    gen = generator()
    folder, spec = route
    demo = tomllib.loads((REPO / "data" / "routes" / "demo" / "route.toml").read_text())
    mine = tomllib.loads((folder / "route.toml").read_text())
    assert mine["sumo"]["step_length_s"] == demo["sumo"]["step_length_s"] == 0.5
    coarse = gen.generate(tmp_path / "coarse", dataclasses.replace(spec, sumo_step_s=1.0))
    theirs = tomllib.loads((coarse / "route.toml").read_text())
    assert theirs["sumo"].pop("step_length_s") == 1.0
    mine["sumo"].pop("step_length_s")
    assert theirs == mine
    for f in sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file()):
        if f.name != "route.toml":
            assert (coarse / f).read_bytes() == (folder / f).read_bytes(), f


@pytest.mark.slow
def test_validate_smoke_run(route):
    folder, _ = route
    out = subprocess.run([sys.executable, "-m", "flows.cli", "validate", str(folder)],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "stops served" in out.stdout and ": OK" in out.stdout


def test_flow_stage_peaks_attributes_each_sample_to_the_stage_that_ends_next():
    import importlib.util

    repo = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("bench_scale", repo / "bench" / "scale.py")
    scale = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scale)
    lines = [(10.0, "12:00:10.000 | INFO    | Task run 'traffic weekday.am trips [0]' - "
                    "Finished in state Completed()"),
             (20.0, "12:00:20.000 | INFO    | Task run 'simulate weekday passive (3 trips)' - "
                    "Finished in state Completed()"),
             (21.0, "INFO prefect.flow_runs: simulated 3 trips and 3 vehicle runs"),
             (30.0, "12:00:30.000 | INFO    | Task run 'damage guided passive' - Finished in "
                    "state Completed()"),
             (31.0, "INFO prefect.flow_runs: computed the damage stage"),
             (32.0, "INFO prefect.flow_runs: assembled 9 datasets"),
             (33.0, "INFO prefect.flow_runs: wrote the datasets of run r to out"),
             (36.0, "INFO prefect.flow_runs: report: out/reports/x.pdf"),
             (36.5, "INFO prefect: Stopping temporary server")]
    timeline = [(t, pss, {"flow": pss // 2, "workers": pss - pss // 2}) for t, pss in
                ((5.0, 100), (15.0, 300), (20.5, 250), (25.0, 500), (31.5, 400),
                 (32.5, 450), (34.0, 420), (37.0, 90))]
    got = scale.flow_stage_peaks(lines, timeline)
    assert list(got) == ["simulations", "damage", "assemble", "write", "report", "end"]
    assert {k: v["pss"] for k, v in got.items()} == {
        "simulations": 300, "damage": 500, "assemble": 400, "write": 450, "report": 420,
        "end": 90}
    assert got["damage"]["by_kind"] == {"flow": 250, "workers": 250}
    assert got["simulations"]["seconds"] == 15.5  # samples at 5, 15, 20.5: 0 + 10 + 5.5
    assert scale.flow_stage_peaks(lines, []) == {}
