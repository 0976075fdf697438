"""Simulation caches are keyed on the code, not only the version (issue 10, part 7)."""

from __future__ import annotations

import shutil

import pytest

from pipeline import provenance

from .conftest import REPO


@pytest.fixture()
def code_copy(tmp_path, monkeypatch):
    """A copy of models/ and pipeline/ that provenance hashes instead of the real tree."""
    for pkg in provenance.HASHED_PACKAGES:
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(provenance, "ROOT", tmp_path)
    provenance.source_hash.cache_clear()
    yield tmp_path
    provenance.source_hash.cache_clear()


def _keys():
    from flows.assess_flow import traffic_key, vehicle_key

    hashes = {"route.toml": "ab" * 32}
    v = vehicle_key(None, {"input_hashes": hashes, "strategy": "passive",
                           "jobs": [{"pattern": "weekday_am_peak", "trip": 0, "seed": 1}]})
    t = traffic_key(None, {"input_hashes": hashes, "jobs": [{"pattern": "p", "seed": 1}]})
    return v, t


def test_a_model_change_invalidates_the_simulation_cache(code_copy):
    before = provenance.source_hash()
    keys_before = _keys()
    assert _keys() == keys_before  # deterministic
    train = code_copy / "models" / "train.py"
    text = train.read_text()
    assert "k_tyre: float = 1_155_000.0" in text
    train.write_text(text.replace("k_tyre: float = 1_155_000.0", "k_tyre: float = 2_310_000.0"))
    provenance.source_hash.cache_clear()
    assert provenance.source_hash() != before
    v, t = _keys()
    assert v != keys_before[0] and t != keys_before[1]


def test_source_hash_ignores_caches_but_sees_new_modules(code_copy):
    before = provenance.source_hash()
    (code_copy / "models" / "__pycache__").mkdir(exist_ok=True)
    (code_copy / "models" / "__pycache__" / "x.nbi").write_bytes(b"compiled")
    provenance.source_hash.cache_clear()
    assert provenance.source_hash() == before
    (code_copy / "pipeline" / "new_stage.py").write_text("X = 1\n")
    provenance.source_hash.cache_clear()
    assert provenance.source_hash() != before


def test_inputs_and_arguments_still_key_the_cache():
    a = provenance.cache_key("vehicle", {"route.toml": "1"}, "p", "passive", 0)
    assert a != provenance.cache_key("vehicle", {"route.toml": "2"}, "p", "passive", 0)
    assert a != provenance.cache_key("vehicle", {"route.toml": "1"}, "p", "sh", 0)
    assert a == provenance.cache_key("vehicle", {"route.toml": "1"}, "p", "passive", 0)


def test_runs_row_records_code_provenance():
    from pipeline import assess

    row = assess.runs_row("demo", "failed", "2027-01-01T00:00:00Z", "2027-01-01T00:00:01Z")
    assert row["source_hash"].iloc[0] == provenance.source_hash()
    commit = provenance.git_commit()
    assert row["git_commit"].iloc[0] == (commit or "")
    if (REPO / ".git").exists():
        assert commit and len(commit.split("+")[0]) == 40


# --- each stage is keyed on what it reads (issue 15, part 2) ---------------------------------

def _edited(tmp_path, name, old, new):
    from tests.conftest import DEMO

    dst = tmp_path / name
    shutil.copytree(DEMO, dst, ignore=shutil.ignore_patterns("out", "__pycache__"))
    toml = dst / "route.toml"
    text = toml.read_text()
    assert old in text, old
    toml.write_text(text.replace(old, new, 1))
    return dst


def _stage_keys(route):
    from flows.assess_flow import traffic_key, vehicle_key
    from pipeline import assess
    from pipeline.config import load_route

    h = assess.stage_hashes(load_route(route))
    job = {"pattern": "weekday.am_peak", "seed": 1, "trip": 0}
    return (traffic_key(None, {"input_hashes": h["traffic"], "jobs": [job]}),
            vehicle_key(None, {"input_hashes": h["vehicle"], "strategy": "passive",
                               "jobs": [job]}))


def test_a_pavement_change_recomputes_no_simulation_but_a_road_or_vehicle_change_does(tmp_path):
    from tests.conftest import DEMO

    base = _stage_keys(DEMO)
    same = {  # read only by the damage stage or the report
        "structure": ('pavement = "arterial_ac_weak_subgrade"', 'pavement = "arterial_ac"'),
        "models": ('models = ["mepdg", "paper-layered", "paper"]', 'models = ["mepdg"]'),
        "horizons": ("horizons_years = [1, 5, 10]", "horizons_years = [1, 10]"),
    }
    for name, (old, new) in same.items():
        assert _stage_keys(_edited(tmp_path, name, old, new)) == base, name
    road = _stage_keys(_edited(tmp_path, "road", "seed = 20270101", "seed = 20270102"))
    assert road[0] == base[0] and road[1] != base[1]  # SUMO's trip stays, the train reruns
    ctl = _stage_keys(_edited(tmp_path, "control", "[road]",
                              "[control]\ndamper_time_constant_s = 0.02\n\n[road]"))
    assert ctl[0] == base[0] and ctl[1] != base[1]
    sumo = _stage_keys(_edited(tmp_path, "sumo", "vehicles_per_hour = ", "vehicles_per_hour = 1"))
    assert sumo[0] != base[0] and sumo[1] != base[1]  # the trajectory changes, so the train
