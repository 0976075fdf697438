"""The synthetic route generator of bench/scale.py: a short route passes validate's checks."""

from __future__ import annotations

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


@pytest.mark.slow
def test_validate_smoke_run(route):
    folder, _ = route
    out = subprocess.run([sys.executable, "-m", "flows.cli", "validate", str(folder)],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "stops served" in out.stdout and ": OK" in out.stdout
