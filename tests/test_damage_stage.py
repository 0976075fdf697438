"""The damage stage (issue 12): loads along the wheel paths, blocks, conventions, hot spots,
intervention years."""

from __future__ import annotations

import math
import weakref

import numpy as np
import pandas as pd
import pytest

from models import pavement
from pipeline import damage
from pipeline.assess import damage_frame
from pipeline.config import Segment


def test_path_loads_are_distance_weighted_cell_means():
    # one wheel at 10 m/s over 0..20 m, 100 Hz; force 1000 N + a 500 N step on [7, 8) m
    t = np.arange(0, 2.0, 0.01)
    x = 10.0 * t
    fd = np.where((x >= 7.0) & (x < 8.0), 500.0, 0.0)
    moving = damage.path_loads(x[None], fd[None], np.array([1000.0]), np.full(len(t), 10.0),
                               ["car1.axle1.left"], length_m=20.0, dx_m=1.0)
    # the train stands for 50 samples at 12.3 m: no distance, no weight
    x = np.concatenate([x[:124], np.full(50, x[123]), x[124:]])
    fd = np.concatenate([fd[:124], np.full(50, fd[123]), fd[124:]])
    v = np.concatenate([np.full(124, 10.0), np.zeros(50), np.full(len(t) - 124, 10.0)])
    pl = damage.path_loads(x[None], fd[None], np.array([1000.0]), v, ["car1.axle1.left"],
                           length_m=20.0, dx_m=1.0)
    np.testing.assert_array_equal(pl.force_n, moving.force_n)
    assert pl.n_cells == 20 and pl.chainage_m()[7] == 7.0
    assert pl.force_n[0, 7] == pytest.approx(1500.0)
    assert pl.force_n[0, 6] == pytest.approx(1000.0) and pl.force_n[0, 12] == pytest.approx(1000.0)
    assert pl.speed_m_s[0, 3] == pytest.approx(10.0)
    short = damage.path_loads(x[None] * 0.5, fd[None], np.array([1000.0]), v, ["w.left"], 20.0, 1.0)
    assert not short.covered[0, 15] and short.force_n[0, 15] == 1000.0  # not reached: static


def test_blocks_split_each_patterns_passes_over_its_trips():
    pl = damage.PathLoads(0.0, 1.0, ("car1.axle1.left", "car1.axle1.right"),
                          np.ones((2, 3), np.float32), np.ones((2, 3), np.float32),
                          np.ones((2, 3), bool))
    yearly = pd.DataFrame({"pattern": ["a", "a", "b", "b"], "horizon_years": [1, 2, 1, 2],
                           "passes": [100.0, 200.0, 30.0, 60.0]})
    cases = [("a", 0, pl), ("a", 1, pl), ("b", 0, pl)]
    b = damage.blocks_for(cases, "left", yearly)
    assert b.pattern == ("a", "a", "b") and b.axle == ("car1.axle1",) * 3
    np.testing.assert_allclose(b.repetitions, [[50, 50, 30], [100, 100, 60]])
    one = damage.blocks_for(cases, "left", yearly, seeds=[1])
    np.testing.assert_allclose(one.repetitions, [[100], [200]])


def test_year_reaching_follows_a_power_law_between_horizons():
    # v = 4 y^0.5 at horizons 1, 5, 10: 10 mm is reached at y = (10 / 4)^2 = 6.25
    years = [1, 5, 10]
    v = [4.0 * y ** 0.5 for y in years]
    assert damage.year_reaching(years, v, 10.0) == pytest.approx(6.25)
    assert damage.year_reaching(years, v, 3.0) == pytest.approx(0.5625)  # before the first
    assert math.isnan(damage.year_reaching(years, v, 20.0))
    assert damage.year_reaching([10], [20.0], 10.0) == pytest.approx(5.0)  # linear from 0


def test_esal_counts_the_fourth_power_at_each_location():
    loads = np.array([[80e3, 160e3]])  # one block, two locations: 1 and 16 ESAL per pass
    assert damage.esal(loads, np.array([10.0])) == pytest.approx(10 * (1 + 16) / 2)


def test_paper_and_run_give_the_same_damage_for_the_same_convention():
    """pipeline.paper's route convention and the run's damage_frame on the same loads."""
    from pipeline import paper

    seg = Segment("S", 0.0, 100.0, 0.52, 0.5, 0.01, "80", "B")
    static_w = {"car1.axle1": 61.5, "car1.axle2": 62.0}  # kN per wheel
    rms_w = {"car1.axle1": 2.8, "car1.axle2": 2.3}
    rows = [dict(pattern="p", strategy="passive", seed=0, segment_id="S",
                 wheel=f"{a}.{side}", static_load_kn=static_w[a], rms_dynamic_load_kn=rms_w[a],
                 max_dynamic_load_kn=0.0, dlc=0.0)
            for a in static_w for side in ("left", "right")]
    passes = pd.DataFrame({"pattern": ["p"], "horizon_years": [1], "passes": [105_120.0]})
    run = damage_frame([seg], pd.DataFrame(rows), passes, ["passive"])
    model = pavement.PavementModel.from_paper()
    want = paper.axle_convention_mm(105_120, [2 * v for v in static_w.values()],
                                    [2 * v for v in rms_w.values()], model)
    assert run["delta_p_mm"].iloc[0] == pytest.approx(want, rel=1e-12)
    # the paper's own convention (one repetition per pass, mean axle) is smaller
    one = pavement.deformation_from_load_mm(105_120, np.mean([123.0, 124.0]),
                                            np.mean([5.6, 4.6]), model)
    assert one < want


def test_an_invalid_result_never_yields_an_intervention_year(monkeypatch):
    """Outside calibration: the intervention row has no year and says so."""
    cells = 10
    years = [1, 3]

    def fake(model, structure, paper_model, blocks, sel, vehicle, wander, load_factor=1.0):
        n = len(sel)
        yearly = np.array([[5.0], [25.0]]) * np.ones((2, n))
        valid = np.ones((2, n), bool)
        if model == "paper-layered":
            valid[1:] = False
        name = "total_rut" if model == "mepdg" else "delta_granular"
        return damage.Evaluated(model, name, {name: yearly}, {name: "mm"}, {name: valid},
                                {name: "outside the law's 20-150 kPa"})

    monkeypatch.setattr(damage, "evaluate", fake)
    plan = _plan(cells, years, models=("mepdg", "paper-layered"))
    cases = [_case(cells, s) for s in ("passive", "sh")]
    out = damage.route_damage(plan, cases)
    iv = out["interventions"]
    ok = iv[(iv.damage_model == "mepdg") & (iv.level == 10.0)]
    b = math.log(25 / 5) / math.log(3)
    assert ok["year"].tolist() == pytest.approx([2 ** (1 / b)] * 2) and ok["valid"].all()
    bad = iv[iv.damage_model == "paper-layered"]
    assert bad["year"].isna().all() and not bad["valid"].any()
    assert bad["note"].str.startswith("outside calibration").all()
    rk = out["rankings"]
    pl = rk[rk.damage_model == "paper-layered"].set_index(["strategy", "horizon_years"])
    assert pl["valid"].to_dict() == {("passive", 1): True, ("passive", 3): False,
                                     ("sh", 1): True, ("sh", 3): False}


def _plan(cells, years, models):
    from types import SimpleNamespace

    from pipeline.config import DamageConfig

    seg = Segment("S1", 0.0, float(cells), 0.52, 0.5, 0.01, "80", "B", pavement="x")
    vehicle = SimpleNamespace(tyre_pressure_pa=850e3, tyre_layout="single", dual_spacing_m=None,
                              axle_loads_n=lambda: (("car1.axle1", 120e3),))
    cfg = SimpleNamespace(segments=(seg,), vehicle=vehicle, structure_of=lambda s: None,
                          damage=DamageConfig(models=models, headline="mepdg",
                                              compare_wander_sd_m=0.0))
    yearly = pd.DataFrame({"pattern": "p", "horizon_years": years,
                           "passes": [1000.0 * y for y in years]})
    return SimpleNamespace(config=cfg, strategies=("passive", "sh"), years=(1, 3),
                           pattern_passes=yearly)


def _case(cells, strategy):
    pl = damage.PathLoads(0.0, 1.0, ("car1.axle1.left", "car1.axle1.right"),
                          np.full((2, cells), 60e3, np.float32),
                          np.full((2, cells), 10.0, np.float32), np.ones((2, cells), bool))
    return {"tag": {"pattern": "p", "strategy": strategy, "seed": 0}, "path_loads": pl}


def test_response_store_gives_the_same_numbers_and_is_used(tmp_path, monkeypatch):
    from models import route_damage as rd
    from models.structures import Layer, PavementStructure

    st = PavementStructure("t", (Layer("asphalt", 0.15, 3e9, 0.35, temperature_c=25.0),
                                 Layer("granular", 0.25, 2.5e8, 0.35, moisture_content_pct=5.0),
                                 Layer("subgrade", None, 6e7, 0.4, moisture_content_pct=15.0)))
    loads = np.array([[55e3, 62e3, 70e3]])
    reps = np.array([[1e5], [1e6]])
    old = rd.node_store()
    try:
        rd.use_node_store(None)
        rd.clear_response_cache()
        plain = rd.location_damage("mepdg", st, loads, reps, pressure_pa=850e3)
        store = damage.FolderStore(tmp_path / "r")
        rd.use_node_store(store)
        rd.clear_response_cache()
        first = rd.location_damage("mepdg", st, loads, reps, pressure_pa=850e3)
        files = list((tmp_path / "r").rglob("*.npy"))
        assert files and not list((tmp_path / "r").rglob("*.tmp*"))
        rd.clear_response_cache()
        monkeypatch.setattr(rd, "_node_response", lambda *a: pytest.fail("not from the store"))
        again = rd.location_damage("mepdg", st, loads, reps, pressure_pa=850e3)
    finally:
        rd.use_node_store(old)
        rd.clear_response_cache()
    np.testing.assert_array_equal(first.values, plain.values)
    np.testing.assert_array_equal(again.values, plain.values)


def _real_plan(cells, models=("mepdg",), compare=0.0):
    """The demo's vehicle and its arterial_ac structure on one segment of ``cells`` metres."""
    import dataclasses
    from types import SimpleNamespace

    from pipeline.config import load_route

    from .conftest import DEMO

    cfg = load_route(DEMO)
    seg = dataclasses.replace(cfg.segments[0], chainage_end_m=float(cells))
    c = SimpleNamespace(segments=(seg,), vehicle=cfg.vehicle, structure_of=cfg.structure_of,
                        damage=dataclasses.replace(cfg.damage, models=models,
                                                   compare_wander_sd_m=compare))
    passes = pd.DataFrame({"pattern": "p", "horizon_years": [1, 10],
                           "passes": [50_000.0, 500_000.0]})
    return SimpleNamespace(config=c, strategies=("passive",), years=(1, 10),
                           pattern_passes=passes)


def _uniform_case(cells, force, peak_at=None):
    f = np.full((2, cells), force, np.float32)
    if peak_at is not None:
        f[:, peak_at] *= 1.3
    pl = damage.PathLoads(0.0, 1.0, ("car1.axle1.left", "car1.axle1.right"), f,
                          np.full((2, cells), 15.0, np.float32), np.ones((2, cells), bool))
    wl = pd.DataFrame([dict(pattern="p", strategy="passive", seed=0, segment_id="S01",
                            wheel=w, static_load_kn=force / 1e3, rms_dynamic_load_kn=0.0,
                            max_dynamic_load_kn=0.0, dlc=0.0) for w in pl.wheel_names])
    return {"tag": {"pattern": "p", "strategy": "passive", "seed": 0}, "path_loads": pl,
            "wheel_loads": wl}


def test_uniform_loads_give_the_single_location_result():
    from models import distress

    plan = _real_plan(40)
    out = damage.route_damage(plan, [_uniform_case(40, 62e3)])
    d = out["damage"]
    row = d[(d.distress == "total_rut") & (d.horizon_years == 10)].iloc[0]
    assert row["value"] == pytest.approx(row["delta_p_p95_mm"]) == pytest.approx(row["delta_p_max_mm"])
    st = plan.config.structure_of(plan.config.segments[0])
    block = distress.LoadBlock(62e3, 850e3, 500_000.0)
    want = distress.evaluate("mepdg", st, [block])
    assert row["value"] == pytest.approx(1000.0 * want.values["total_rut_m"], rel=2e-2)
    assert row["axle_passes"] == 500_000 and row["passes"] == 500_000  # one axle here


def test_a_load_peak_is_the_segments_hot_spot():
    out = damage.route_damage(_real_plan(40), [_uniform_case(40, 62e3, peak_at=23)])
    d = out["damage"]
    row = d[(d.distress == "total_rut") & (d.horizon_years == 10)].iloc[0]
    assert row["hotspot_chainage_m"] == 23.0 and row["delta_p_max_mm"] > row["delta_p_p95_mm"]
    hs = out["hotspots"]
    hs = hs[(hs.horizon_years == 10) & (hs.wheel_path == "left")]
    assert hs.loc[hs["value"].idxmax(), "chainage_m"] == 23.0


def test_wander_lowers_and_spreads_the_peak():
    out = damage.route_damage(_real_plan(40, compare=0.25),
                              [_uniform_case(40, 62e3, peak_at=23)])
    d = out["damage"]
    d = d[(d.distress == "total_rut") & (d.horizon_years == 10)].set_index("wander_sd_m")
    assert d.loc[0.25, "delta_p_max_mm"] < d.loc[0.0, "delta_p_max_mm"]
    assert d.loc[0.25, "value"] < d.loc[0.0, "value"]


def test_hotspots_are_one_row_per_location_path_horizon_and_model_and_agree_with_damage():
    # two location models, a peak: the hot-spot columns (built as column chunks, not row
    # dicts) hold every location once, in the dataset's dtypes, and their worst location per
    # segment and horizon is the damage row's delta_p_max_mm at its hotspot chainage
    models = ("mepdg", "paper-layered")
    out = damage.route_damage(_real_plan(40, models=models), [_uniform_case(40, 62e3, peak_at=23)])
    hs, d = out["hotspots"], out["damage"]
    assert len(hs) == 40 * 2 * 2 * len(models)
    assert not hs.duplicated(["damage_model", "horizon_years", "wheel_path", "chainage_m"]).any()
    assert {c: hs[c].dtype for c in damage.HOTSPOT_DTYPES} == {
        c: np.dtype(t) for c, t in damage.HOTSPOT_DTYPES.items()}
    assert set(hs["chainage_m"]) == {float(i) for i in range(40)}
    for (model, y), g in hs.groupby(["damage_model", "horizon_years"]):
        row = d[(d.damage_model == model) & (d.horizon_years == y)
                & (d.distress == g["distress"].iloc[0])].iloc[0]
        worst = g.loc[g["value"].idxmax()]
        assert worst["value"] == pytest.approx(row["delta_p_max_mm"], rel=1e-12)
        assert worst["chainage_m"] == row["hotspot_chainage_m"] == 23.0
        assert set(g["unit"]) == {row["unit"]} and g["valid"].all() == row["valid"]


def test_column_chunks_repeat_scalars_and_refuse_missing_or_misshapen_columns():
    ch = damage.ColumnChunks({"s": object, "x": np.float64, "k": np.int32})
    ch.add(3, s="a", x=np.arange(3.0), k=7)
    ch.add(2, s="b", x=[5.0, 6.0], k=np.array([1, 2]))
    cols = ch.columns()
    assert list(cols["s"]) == ["a", "a", "a", "b", "b"] and cols["k"].dtype == np.int32
    assert list(cols["x"]) == [0.0, 1.0, 2.0, 5.0, 6.0] and list(cols["k"]) == [7, 7, 7, 1, 2]
    with pytest.raises(ValueError, match="differ"):
        ch.add(1, s="c", x=1.0)
    with pytest.raises(ValueError, match=r"column 'x' has shape \(2,\), expected \(3,\)"):
        ch.add(3, s="c", x=[1.0, 2.0], k=0)
    empty = damage.column_frame([], {"s": object, "x": np.float64})
    assert list(empty.columns) == ["s", "x"] and len(empty) == 0
    assert {len(v) for v in ch.columns().values()} == {5}  # a refused add adds nothing


def test_release_frees_each_runs_path_loads_once_no_part_needs_them_and_changes_nothing():
    # passive, sh and gh; gh has the lowest loads, so the wander comparison (passive, the
    # proposed law when run, the best) takes passive and gh: sh's loads are freed after the
    # guided parts, every load before the frames are combined, and the frames are the same
    plan = _real_plan(40, compare=0.25)
    plan.strategies = ("passive", "sh", "gh")

    def cases():
        out = []
        for s, f in (("passive", 62e3), ("sh", 64e3), ("gh", 60e3)):
            c = _uniform_case(40, f, peak_at=23)
            c["tag"] = dict(c["tag"], strategy=s)
            c["wheel_loads"] = c["wheel_loads"].assign(strategy=s)
            out.append(c)
        return out

    seen = []

    def call(kind, plan_, strategy, cs):
        seen.append((kind, strategy, [c["path_loads"] is not None for c in all_cases]))
        return damage.part(kind, plan_, strategy, cs)

    all_cases = cases()
    got = damage.route_damage(plan, all_cases, call, release=True)
    assert [(k, s) for k, s, _ in seen] == [("guided", "passive"), ("guided", "sh"),
                                           ("guided", "gh"), ("wander", "passive"),
                                           ("wander", "gh")]
    assert seen[2][2] == [True, True, True]  # the guided parts see every run's loads
    assert seen[3][2] == seen[4][2] == [True, False, True]  # sh's freed before the wander parts
    assert all(c["path_loads"] is None for c in all_cases)
    kept = cases()
    want = damage.route_damage(plan, kept)
    assert all(c["path_loads"] is not None for c in kept)  # the default keeps them
    for name in want:
        pd.testing.assert_frame_equal(got[name], want[name])


def test_path_loads_keep_identical_speed_rows_once_and_read_the_same():
    cells = 30
    dist = np.ones((4, cells))
    dist[2:, 20:] = 0.0  # the second axle stops short of the end
    force = np.arange(4 * cells, dtype=float).reshape(4, cells) * 1e3
    speed = np.repeat(np.linspace(5.0, 12.0, cells)[None], 4, axis=0)
    speed[2:] *= 1.1
    names = ("a1.left", "a1.right", "a2.left", "a2.right")
    pl = damage.path_loads_from_sums(dist, force, speed * dist, np.full(4, 6e4), names, 1.0)
    assert pl.speed_row == (0, 0, 1, 1) and pl.speed_m_s.shape == (2, cells)
    for w in range(4):
        np.testing.assert_array_equal(pl.wheel_speed(w), pl.speeds()[w])
        np.testing.assert_array_equal(pl.wheel_covered(w), dist[w] > 0)
    np.testing.assert_allclose(pl.speeds()[:, :20], speed[:, :20], rtol=1e-6)
    assert not pl.coverage()[2:, 20:].any() and pl.force_n[3, 25] == np.float32(6e4)
    # rows that differ are all kept
    speed[1, 3] += 0.5
    every = damage.path_loads_from_sums(dist, force, speed * dist, np.full(4, 6e4), names, 1.0)
    assert every.speed_row == (0, 1, 2, 2) and every.speed_m_s.shape == (3, cells)
    np.testing.assert_allclose(every.wheel_speed(1)[3], speed[1, 3], rtol=1e-6)
    with pytest.raises(ValueError, match="speed_row"):
        damage.PathLoads(0.0, 1.0, names, pl.force_n, pl.speed_m_s, pl.covered, (0, 0, 1))
    with pytest.raises(ValueError, match=r"covered has shape \(4, 30\), expected \(2, 30\)"):
        damage.PathLoads(0.0, 1.0, names, pl.force_n, pl.speed_m_s, np.ones((4, cells), bool),
                         (0, 0, 1, 1))


def test_stored_path_loads_read_back_the_same_and_give_the_same_damage(tmp_path, monkeypatch):
    """The flow's vehicle tasks keep each run's path loads in a file (PathLoadStore): they
    read back bit for bit (shared speed rows or not), the damage stage gives the same frames
    from the files as from the arrays, and a missing or truncated file is named."""
    store = damage.PathLoadStore(tmp_path / "pl")
    cells = 30
    dist = np.ones((4, cells))
    force = np.arange(4 * cells, dtype=float).reshape(4, cells) * 1e3 + 5e4
    speed = np.repeat(np.linspace(5.0, 12.0, cells)[None], 4, axis=0)
    names = ("a1.left", "a1.right", "a2.left", "a2.right")
    shared = damage.path_loads_from_sums(dist, force, speed * dist, np.full(4, 6e4), names, 1.0)
    own = _uniform_case(40, 62e3, peak_at=23)["path_loads"]
    assert shared.speed_row is not None and own.speed_row is None
    for i, pl in enumerate((shared, own)):
        ref = store.put("abcdef", i, pl)
        assert ref.name == f"ab/abcdef-{i}.npz" and ref.available(store)
        assert ref.wheel_names == pl.wheel_names and ref.n_cells == pl.n_cells
        np.testing.assert_array_equal(ref.chainage_m(), pl.chainage_m())
        back = ref.load(store)
        assert back.speed_row == pl.speed_row and back.wheel_names == pl.wheel_names
        assert (back.x0_m, back.dx_m) == (pl.x0_m, pl.dx_m)
        for f in ("force_n", "speed_m_s", "covered"):
            a, b = getattr(back, f), getattr(pl, f)
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
    assert not list((tmp_path / "pl").rglob(".*"))  # no temporary file left

    plan = _real_plan(40, compare=0.25)
    case = _uniform_case(40, 62e3, peak_at=23)
    want = damage.route_damage(plan, [case])
    monkeypatch.setenv("TRACKWEAR_CACHE", str(tmp_path))  # the stage reads $TRACKWEAR_CACHE's
    store = damage.PathLoadStore()
    ref = store.put("0123", 0, case["path_loads"])
    got = damage.route_damage(plan, [dict(case, path_loads=ref)])
    assert set(got) == set(want)
    for name in want:
        pd.testing.assert_frame_equal(got[name], want[name], check_exact=True)

    path = ref.path(store)
    path.write_bytes(path.read_bytes()[:-10])
    assert not ref.available(store)
    with pytest.raises(FileNotFoundError, match=r"0123-0\.npz .*TRACKWEAR_CACHE"):
        ref.load(store)
    path.unlink()
    assert not ref.available(store)


def test_path_load_store_defaults_to_the_cache_folder_and_prunes_old_files(tmp_path,
                                                                         monkeypatch):
    import os
    import time

    monkeypatch.setenv("TRACKWEAR_CACHE", str(tmp_path / "cache"))
    store = damage.PathLoadStore()
    assert store.root == tmp_path / "cache" / "path_loads"
    pl = _uniform_case(10, 60e3)["path_loads"]
    old, new = store.put("aa11", 0, pl), store.put("bb22", 0, pl)
    assert old.available() and new.available()  # the default store is the same folder
    t = time.time() - 10 * 86400
    os.utime(old.path(), (t, t))
    assert store.prune(5 * 86400) == 1
    assert not old.available() and new.available()
    assert damage.PathLoadStore(tmp_path / "none").prune(0) == 0  # no folder: nothing to do


def test_blocks_of_seeds_are_blocks_for_those_seeds():
    """The per-trip ranking takes its blocks from the all-trips blocks (the path loads are
    freed by then): the same blocks as built from the runs for those trips."""
    rng = np.random.default_rng(5)
    names = ("car1.axle1.left", "car1.axle1.right", "car1.axle2.left", "car1.axle2.right")
    sc = []
    for pattern, seeds in (("p", (0, 1, 2)), ("q", (0, 2))):
        for seed in seeds:
            f = rng.normal(6e4, 5e3, (4, 12)).astype(np.float32)
            v = rng.uniform(1, 15, (4, 12)).astype(np.float32)
            sc.append((pattern, seed, damage.PathLoads(0.0, 1.0, names, f, v,
                                                       np.ones((4, 12), bool))))
    passes = pd.DataFrame({"pattern": ["p", "p", "q", "q"], "horizon_years": [1, 10, 1, 10],
                           "passes": [3e4, 3e5, 1e4, 1.3e5]})
    for side in ("left", "right"):
        full = damage.blocks_for(sc, side, passes)
        assert full.wheel_load_n.dtype == np.float32 and full.wheel_load_n.shape == (10, 12)
        cells = [np.arange(12), np.array([3, 4, 5, 9]), np.arange(0, 12, 5)]
        for seeds in ([0], [1], [2], [0, 2]):
            want = damage.blocks_for(sc, side, passes, seeds=seeds)
            got = damage.blocks_of_seeds(full, seeds, passes)
            assert (got.pattern, got.seed, got.axle) == (want.pattern, want.seed, want.axle)
            np.testing.assert_array_equal(got.repetitions, want.repetitions)
            for sel in cells:
                np.testing.assert_array_equal(got.loads(sel), want.loads(sel))
                np.testing.assert_array_equal(got.speeds(sel), want.speeds(sel))
                assert got.loads(sel).dtype == np.float64
            # no copy of the loads: the all-trips arrays and these blocks' rows of them
            assert got.wheel_load_n is full.wheel_load_n and got.speed_m_s is full.speed_m_s
            twice = damage.blocks_of_seeds(got, seeds[:1], passes)  # a subset of a subset
            np.testing.assert_array_equal(
                twice.loads(cells[1]), damage.blocks_for(sc, side, passes, seeds[:1]).loads(cells[1]))
        one = damage.blocks_of_seeds(full, [1], passes)
        assert set(one.pattern) == {"p"} and one.repetitions[1, 0] == 3e5  # all p's passes


def test_strategy_blocks_read_the_runs_one_at_a_time_into_the_same_blocks(tmp_path,
                                                                         monkeypatch):
    """A damage part builds both wheel paths' blocks run by run from the path-load files: the
    blocks :func:`blocks_for` builds from the runs held together, and at most one run's path
    loads read at a time."""
    rng = np.random.default_rng(8)
    names = ("car1.axle1.left", "car1.axle1.right", "car1.axle2.left", "car1.axle2.right")
    monkeypatch.setenv("TRACKWEAR_CACHE", str(tmp_path))  # the stage reads $TRACKWEAR_CACHE's
    store = damage.PathLoadStore()
    sc, cases = [], []
    for i, (pattern, seed, strategy) in enumerate([("p", 0, "a"), ("p", 1, "a"), ("q", 0, "a"),
                                                   ("p", 0, "b"), ("q", 1, "a")]):
        f = rng.normal(6e4, 5e3, (4, 9)).astype(np.float32)
        v = rng.uniform(1, 15, (2, 9)).astype(np.float32)
        pl = damage.PathLoads(0.0, 1.0, names, f, v, np.ones((2, 9), bool), (0, 0, 1, 1))
        if strategy == "a":
            sc.append((pattern, seed, pl))
        cases.append({"tag": {"pattern": pattern, "strategy": strategy, "seed": seed},
                      "path_loads": store.put("k" * 8, i, pl)})
    passes = pd.DataFrame({"pattern": ["p", "q"], "horizon_years": [1, 1], "passes": [4e4, 1e4]})
    live, most = [0], [0]
    real = damage.StoredPathLoads.load

    def counting(self, store=None):
        live[0] += 1
        most[0] = max(most[0], live[0])
        out = real(self, store)
        weakref.finalize(out, lambda: live.__setitem__(0, live[0] - 1))
        return out

    monkeypatch.setattr(damage.StoredPathLoads, "load", counting)
    got = damage.strategy_blocks(cases, "a", passes)
    assert most[0] == 1 and live[0] == 0
    for side in ("left", "right"):
        want = damage.blocks_for(sc, side, passes)
        g = got[side]
        assert (g.pattern, g.seed, g.axle) == (want.pattern, want.seed, want.axle)
        for f in ("wheel_load_n", "speed_m_s", "repetitions"):
            np.testing.assert_array_equal(getattr(g, f), getattr(want, f))
        assert g.wheel_load_n.dtype == np.float32
    with pytest.raises(ValueError, match="no vehicle runs of strategy 'c'"):
        damage.strategy_blocks(cases, "c", passes)


def _windowed_plan():
    """The demo's vehicle and four of its structures (two asphalt, a weak subgrade, concrete)
    on four segments of 30 m, the last after a 10 m gap; two patterns, passive and sh."""
    import dataclasses
    from types import SimpleNamespace

    from pipeline.config import load_route

    from .conftest import DEMO

    cfg = load_route(DEMO)
    by_id = {s.id: s for s in cfg.segments}
    segs = tuple(dataclasses.replace(by_id[i], chainage_start_m=a, chainage_end_m=a + 30.0)
                 for i, a in (("S02", 0.0), ("S03", 30.0), ("S05", 60.0), ("S06", 100.0)))
    c = SimpleNamespace(segments=segs, vehicle=cfg.vehicle, structure_of=cfg.structure_of,
                        damage=cfg.damage)
    passes = pd.DataFrame({"pattern": ["p", "p", "q", "q"], "horizon_years": [1, 10, 1, 10],
                           "passes": [30_000.0, 300_000.0, 20_000.0, 200_000.0]})
    return SimpleNamespace(config=c, strategies=("passive", "sh"), years=(1, 10),
                           pattern_passes=passes)


def _windowed_cases(plan, cells=130):
    rng = np.random.default_rng(11)
    names = ("car1.axle1.left", "car1.axle1.right", "car1.axle2.left", "car1.axle2.right")
    out = []
    for strategy, mean in (("passive", 62e3), ("sh", 60e3)):
        for pattern in ("p", "q"):
            for seed in range(3):
                f = rng.normal(mean, 6e3, (4, cells)).astype(np.float32)
                v = rng.uniform(1.0, 15.0, (2, cells)).astype(np.float32)
                pl = damage.PathLoads(0.0, 1.0, names, f, v, np.ones((2, cells), bool),
                                      (0, 0, 1, 1))
                wl = pd.DataFrame([dict(pattern=pattern, strategy=strategy, seed=seed,
                                        segment_id=s.id, wheel=w, static_load_kn=mean / 1e3,
                                        rms_dynamic_load_kn=2.0 + seed, max_dynamic_load_kn=9.0,
                                        dlc=0.05)
                                   for s in plan.config.segments for w in names])
                out.append({"tag": {"pattern": pattern, "strategy": strategy, "seed": seed},
                            "path_loads": pl, "wheel_loads": wl})
    return out


def test_a_part_evaluated_a_window_of_segments_at_a_time_gives_the_whole_routes_rows(
        monkeypatch):
    """A damage part holds the load blocks of a window of segments at a time
    (:data:`pipeline.damage.WINDOW_CELLS`): every frame of the stage (every model, the hot
    spots, the per-trip rankings, the sensitivity, the wander comparison) is the same to the
    bit as with the whole route's blocks at once, and the blocks hold only their window's
    cells."""
    plan = _windowed_plan()
    windows = []
    real = damage._filled_blocks

    def recording(runs, sides, passes, window=None):
        out = real(runs, sides, passes, window)
        b = out[sides[0]]
        windows.append((window, b.first_cell, b.wheel_load_n.shape[1]))
        return out

    monkeypatch.setattr(damage, "_filled_blocks", recording)
    got = {}
    for cells in (10**9, 70, 1):
        monkeypatch.setattr(damage, "WINDOW_CELLS", cells)
        windows.clear()
        got[cells] = damage.route_damage(plan, _windowed_cases(plan))
        # each part (2 guided, at least one wander) reads the same windows, in order
        expected = {10**9: [(0, 130)], 70: [(0, 60), (60, 130)],
                    1: [(0, 30), (30, 60), (60, 90), (100, 130)]}[cells]
        n_parts = len(windows) // len(expected)
        assert n_parts >= 3 and [w for w, _, _ in windows] == expected * n_parts
        assert all(w == (first, first + n) for w, first, n in windows)
    want = got[10**9]
    assert (want["damage"]["wander_sd_m"] > 0).any() and not want["sensitivity"].empty
    assert set(want["rankings"]["seed"]) == {-1, 0, 1, 2}
    for cells in (70, 1):
        for name in want:
            pd.testing.assert_frame_equal(got[cells][name], want[name], check_exact=True)


def test_blocks_refuse_cells_outside_their_window():
    names = ("car1.axle1.left", "car1.axle1.right")
    pl = damage.PathLoads(0.0, 1.0, names, np.arange(20, dtype=np.float32).reshape(2, 10),
                          np.ones((2, 10), np.float32), np.ones((2, 10), bool))
    passes = pd.DataFrame({"pattern": ["p"], "horizon_years": [1], "passes": [1e3]})
    b = damage._filled_blocks([("p", 0, pl)], ("left",), passes, (4, 7))["left"]
    assert b.first_cell == 4 and b.wheel_load_n.shape == (1, 3)
    np.testing.assert_array_equal(b.loads(np.array([4, 6])), [[4.0, 6.0]])
    for bad in ([3, 4], [6, 7]):
        with pytest.raises(IndexError, match="holds? cells 4..6"):
            b.loads(np.array(bad))
    with pytest.raises(TypeError, match="indices"):
        b.loads(np.ones(3, bool))
    with pytest.raises(ValueError, match=r"window \(8, 12\) is not within the runs' 10 cells"):
        damage._filled_blocks([("p", 0, pl)], ("left",), passes, (8, 12))
