"""Plain pipeline stages on small frames (issue 6): config, road, wheel loads, damage, writer."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from models import pavement
from pipeline import assess, datasets
from pipeline.config import ConfigError, Segment, load_route

from .conftest import DEMO

SEGS = (Segment("S1", 0.0, 100.0, 0.52, 0.5, 0.01, "80", "B"),
        Segment("S2", 100.0, 200.0, 0.52, 0.5, 0.017, "45", "D"))


def test_roughness_scale_steps_between_classes():
    x = np.linspace(-10, 210, 2201)
    s = assess.roughness_scale(x, SEGS)
    assert s[x < 90] == pytest.approx(np.sqrt(64e-6))
    assert s[x > 110] == pytest.approx(np.sqrt(1024e-6))
    assert np.all(np.diff(s) >= 0)


def test_segment_wheel_loads_rms_over_distance():
    t = np.arange(0, 40, 0.01)
    # the wheel runs 0-50 m in 5 s, stands 20 s at 50 m (a stop), then runs 50-200 m in 15 s
    x = np.interp(t, [0, 5, 25, 40], [0, 50, 50, 200])
    f = np.where(x < 100, 1000.0, 3000.0) * np.sign(np.sin(2 * np.pi * t))
    f[(t > 5.01) & (t < 24.99)] = 9e4  # standing: must not count
    wl = assess.segment_wheel_loads(x[None, :], f[None, :], ["car1.axle1.left"],
                                    np.array([60e3]), SEGS)
    assert list(wl.segment_id) == ["S1", "S2"]
    assert wl.rms_dynamic_load_kn.to_numpy() == pytest.approx([1.0, 3.0], rel=0.02)
    assert wl.dlc.iloc[0] == pytest.approx(1.0 / 60.0, rel=0.02)


def _wheel_loads(rms_scale):
    rows = []
    for strat, k in (("passive", 1.0), ("sh", rms_scale)):
        for seg in ("S1", "S2"):
            for axle in ("car1.axle1", "car1.axle2"):
                for side in ("left", "right"):
                    rows.append(dict(pattern="weekday.day", strategy=strat, seed=0,
                                     segment_id=seg, wheel=f"{axle}.{side}", static_load_kn=49.4,
                                     rms_dynamic_load_kn=2.5 * k, max_dynamic_load_kn=8.0,
                                     dlc=2.5 * k / 49.4))
    return pd.DataFrame(rows)


PASSES = pd.DataFrame({"pattern": ["weekday.day"] * 2, "horizon_years": [1, 10],
                       "passes": [105120, 1051200]})


def test_damage_matches_eq8_for_one_axle_level():
    dmg = assess.damage_frame(SEGS, _wheel_loads(0.8), PASSES, ["passive", "sh"])
    row = dmg[(dmg.strategy == "passive") & (dmg.segment_id == "S1") & (dmg.horizon_years == 1)]
    model = assess.segment_model(SEGS[0])
    # two identical axles: two blocks of N passes at one stress = one block of 2N (strain hardening)
    expected = pavement.deformation_from_load_mm(2 * 105120, 98.8, 5.0, model)
    assert row.delta_p_mm.iloc[0] == pytest.approx(expected, rel=1e-9)
    assert row.sigma_v_kpa.iloc[0] == pytest.approx(pavement.axle_stress_kpa(103.8, model))


def test_reduction_is_nan_where_the_passive_train_ruts_nothing():
    """A horizon without passes has no passive rut: its reduction is NaN (not 0/0's warning or
    a -inf), the other horizons' reductions as before."""
    import warnings

    passes = pd.DataFrame({"pattern": ["weekday.day"] * 2, "horizon_years": [1, 10],
                           "passes": [0, 1051200]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dmg = assess.damage_frame(SEGS, _wheel_loads(0.8), passes, ["passive", "sh"])
    one = dmg[dmg.horizon_years == 1]
    assert (one.delta_p_mm == 0).all() and one.reduction_vs_passive_pct.isna().all()
    ten = dmg[(dmg.horizon_years == 10) & (dmg.strategy == "sh")]
    assert (ten.reduction_vs_passive_pct > 0).all()


def test_damage_decreases_with_dynamic_load_and_reduction_column():
    dmg = assess.damage_frame(SEGS, _wheel_loads(0.8), PASSES, ["passive", "sh"])
    p = dmg[dmg.strategy == "passive"].set_index(["segment_id", "horizon_years"]).delta_p_mm
    s = dmg[dmg.strategy == "sh"].set_index(["segment_id", "horizon_years"]).delta_p_mm
    assert (s < p).all()
    red = dmg[dmg.strategy == "sh"].reduction_vs_passive_pct.to_numpy()
    np.testing.assert_allclose(red, 100 * (1 - s.to_numpy() / p.to_numpy()))
    assert (dmg[dmg.strategy == "passive"].reduction_vs_passive_pct == 0).all()
    # the weaker subgrade (B = 0.017) ruts more under the same load
    assert p.loc[("S2", 10)] > p.loc[("S1", 10)]


def test_writer_is_atomic_and_validates(tmp_path):
    bad = pd.DataFrame({"strategy": ["passive"]})
    with pytest.raises(ValueError, match="missing"):
        datasets.write_run(tmp_path, "demo", "r1", {"damage": bad})
    assert not (tmp_path / "datasets").exists()
    with pytest.raises(ValueError, match="route must be"):
        datasets.write_run(tmp_path, "../evil", "r1", {})
    with pytest.raises(ValueError, match="run_id must be"):
        datasets.write_run(tmp_path, "demo", "a/b", {})


def test_config_errors_name_file_and_field(tmp_path):
    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    text = toml.read_text()
    toml.write_text(text.replace('cbr_class = "45"', 'cbr_class = "55"', 1))
    with pytest.raises(ConfigError, match=r"route\.toml: field 'segments\[2\]\.cbr_class'.*80, 45"):
        load_route(route)
    toml.write_text(text.replace('road_class = "C"', 'road_class = "Q"', 1))
    with pytest.raises(ConfigError, match=r"segments\[2\]\.road_class.*A, B, C"):
        load_route(route)
    toml.write_text(text.replace('name = "demo"', 'name = "../x"', 1))
    with pytest.raises(ConfigError, match=r"route\.name"):
        load_route(route)
    toml.write_text(text.replace("chainage_start_m = 700", "chainage_start_m = 650", 1))
    with pytest.raises(ConfigError, match=r"segments\[1\]\.chainage_start_m"):
        load_route(route)
    toml.write_text("[route\nname=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_route(route)


def test_prepare_stops_on_a_bad_train_limit_before_any_simulation(tmp_path):
    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    toml.write_text(toml.read_text().replace("accel_m_s2 = 1.0 ", "accel_m_s2 = -1.0", 1))
    with pytest.raises(ValueError, match=r"route\.toml: field 'sumo\.train\.accel_m_s2': must be > 0 m/s\^2, got -1\.0"):
        assess.prepare(route)


def test_measured_profile_csv(tmp_path):
    x = np.arange(-60.0, 4260.0, 0.05)
    pd.DataFrame({"chainage_m": x, "left_m": 1e-3 * np.sin(x), "right_m": 2e-3 * np.cos(x)}
                 ).to_csv(tmp_path / "profile.csv", index=False)
    left, right = assess.read_profile_csv(tmp_path / "profile.csv")
    assert left.chainage[0] == pytest.approx(-60.0) and left.dx == pytest.approx(0.05)
    np.testing.assert_allclose(right.elevation, 2e-3 * np.cos(right.chainage), atol=1e-12)
    bad = pd.read_csv(tmp_path / "profile.csv")
    bad["right_m"] = bad["right_m"].astype(object)
    bad.loc[7, "right_m"] = "x"
    bad.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ValueError, match=r"bad\.csv: line 9: field 'right_m'"):
        assess.read_profile_csv(tmp_path / "bad.csv")
    bad.drop(columns=["left_m"]).to_csv(tmp_path / "bad2.csv", index=False)
    with pytest.raises(ValueError, match=r"missing column\(s\) \['left_m'\]"):
        assess.read_profile_csv(tmp_path / "bad2.csv")


def test_route_road_is_fixed_by_seed_and_follows_segment_classes():
    cfg = load_route(DEMO)
    a_left, a_right = assess.route_road(cfg)
    b_left, _ = assess.route_road(cfg)
    np.testing.assert_array_equal(a_left.elevation, b_left.elevation)
    assert a_left.chainage[0] == pytest.approx(-assess.ROAD_LEAD_M)
    assert a_left.chainage[-1] >= cfg.length_m + assess.ROAD_TAIL_M - 1
    x = a_left.chainage

    def rms(seg):
        sel = (x >= seg.chainage_start_m + 10) & (x < seg.chainage_end_m - 10)
        return np.sqrt(np.mean(a_left.elevation[sel] ** 2))

    by_id = {s.id: s for s in cfg.segments}
    # class C (S03) is rougher than class B (S01), which is rougher than class A (S04)
    assert rms(by_id["S03"]) > rms(by_id["S01"]) > rms(by_id["S04"])


def test_route_road_is_kept_per_process_read_only_and_equal_to_a_fresh_synthesis():
    """Every vehicle run of a route rolls one road: the generated pair is synthesised once
    per process; its arrays are read-only so that no run can change another's road, and they
    equal a fresh synthesis; another track width or class layout is another road."""
    import dataclasses

    cfg = load_route(DEMO)
    left, right = assess.route_road(cfg)
    again, _ = assess.route_road(cfg)
    assert again is left
    with pytest.raises(ValueError, match="read-only"):
        left.elevation[0] = 1.0
    fresh_l, fresh_r = assess._generated_road.__wrapped__(cfg.road, cfg.length_m, 2.65,
                                                          tuple(cfg.segments))
    np.testing.assert_array_equal(fresh_l.elevation, left.elevation)
    np.testing.assert_array_equal(fresh_r.elevation, right.elevation)
    wide, _ = assess.route_road(cfg, track_m=2.9)
    assert wide is not left
    smooth = dataclasses.replace(cfg, segments=tuple(dataclasses.replace(s, road_class="A")
                                                     for s in cfg.segments))
    assert not np.array_equal(assess.route_road(smooth)[0].elevation, left.elevation)


def test_simulate_all_bundled_gives_the_per_trip_order():
    """One traffic call per pattern and one vehicle call per (day type, strategy) over its
    trips (the flow's task size) return the trajectories and cases in the same order as one
    call per trip and per (trip, strategy), with the jobs of a pattern interleaved."""
    import types

    day = {"a": "weekday", "b": "weekend", "c": "weekday"}
    jobs = [{"pattern": p, "trip": k, "day_type": day[p]} for k in range(3) for p in "abc"]
    plan = types.SimpleNamespace(traffic_jobs=jobs, strategies=["s1", "s2"])
    traffic = lambda job: f"{job['pattern']}{job['trip']}"  # noqa: E731
    _, per_trip = assess.simulate_all(plan, traffic, lambda p, s, k, t: (p, s, k, t))
    calls = []

    def bundle(d, s, js, bundles):
        runs = tuple((j["pattern"], j["trip"]) for j in js)
        calls.append((d, s, runs))
        flat = [t for b in bundles for t in b]
        return [(p, s, k, t) for (p, k), t in zip(runs, flat)]

    t_calls = []

    def traffic_bundle(p, js):
        t_calls.append((p, tuple(j["trip"] for j in js)))
        return [traffic(j) for j in js]

    trajs, bundled = assess.simulate_all(plan, traffic_bundle, bundle, bundled=True)
    assert bundled == per_trip
    assert trajs == [traffic(j) for j in jobs]
    assert t_calls == [("a", (0, 1, 2)), ("b", (0, 1, 2)), ("c", (0, 1, 2))]
    weekday = (("a", 0), ("a", 1), ("a", 2), ("c", 0), ("c", 1), ("c", 2))
    weekend = (("b", 0), ("b", 1), ("b", 2))
    assert calls == [("weekday", "s1", weekday), ("weekday", "s2", weekday),
                     ("weekend", "s1", weekend), ("weekend", "s2", weekend)]
    # one call per trip for all strategies (the plain runner's lanes): the same order
    trip_calls = []

    def trip(p, ss, k, t):
        trip_calls.append((p, ss, k))
        return [(p, s, k, t) for s in ss]

    trajs, per_trip_lanes = assess.simulate_all(plan, traffic, trip, per_trip=True)
    assert per_trip_lanes == per_trip
    assert trip_calls == [(j["pattern"], ("s1", "s2"), j["trip"]) for j in jobs]
    with pytest.raises(RuntimeError, match="for 2 strategies returned 1"):
        assess.simulate_all(plan, traffic, lambda p, ss, k, t: [(p, ss[0], k, t)],
                            per_trip=True)


def _spectra_reference(sp: pd.DataFrame) -> pd.DataFrame:
    """The per-group ``apply`` that ``finish`` used before ``spectra_over_trips``."""
    return (sp.groupby(list(assess.SPECTRA_KEYS), sort=False)["band_rms_m_s2"]
            .apply(lambda v: float(np.sqrt(np.mean(np.square(v))))).reset_index())


def _trip_spectra(sizes, rng) -> pd.DataFrame:
    """Rows of groups of the given sizes (trips), groups interleaved as trips append them."""
    rows = []
    for g, n in enumerate(sizes):
        for k in range(n):
            rows.append((("weekday.am", "weekend.pm")[g % 2], ("passive", "proposed")[g // 2 % 2],
                         f"car{g % 3 + 1}.floor", 0.5 * 1.25 ** (g // 12), k,
                         float(rng.lognormal(-3.0, 1.0))))
    sp = pd.DataFrame(rows, columns=["pattern", "strategy", "point", "band_center_hz",
                                     "seed", "band_rms_m_s2"])
    return sp.sample(frac=1.0, random_state=3).sort_values("seed", kind="stable") \
        .reset_index(drop=True)


def test_spectra_over_trips_equals_the_per_group_rms_bit_for_bit():
    rng = np.random.default_rng(5)
    sp = _trip_spectra([1 + g % 7 for g in range(60)], rng)
    got = assess.spectra_over_trips(sp)
    pd.testing.assert_frame_equal(got, _spectra_reference(sp), check_exact=True)
    # one row per group, in order of first appearance, pooled as rms over the trips
    first = sp.drop_duplicates(list(assess.SPECTRA_KEYS))
    assert got[list(assess.SPECTRA_KEYS)].equals(
        first[list(assess.SPECTRA_KEYS)].reset_index(drop=True))
    g = sp[(sp.pattern == got.pattern[0]) & (sp.strategy == got.strategy[0])
           & (sp.point == got.point[0]) & (sp.band_center_hz == got.band_center_hz[0])]
    assert got.band_rms_m_s2[0] == pytest.approx(np.sqrt(np.mean(g.band_rms_m_s2 ** 2)))


def test_spectra_over_trips_of_many_trips_and_missing_keys():
    rng = np.random.default_rng(6)
    sp = _trip_spectra([9, 40, 1, 12], rng)
    sp.loc[5, "point"] = None  # a row with no key is not pooled (as groupby drops it)
    got = assess.spectra_over_trips(sp)
    ref = _spectra_reference(sp)
    assert len(got) == 4 and got.band_rms_m_s2.notna().all()
    pd.testing.assert_frame_equal(got.drop(columns="band_rms_m_s2"),
                                  ref.drop(columns="band_rms_m_s2"))
    # beyond 7 trips numpy's pairwise sum may round differently: a few ulps of the sum
    np.testing.assert_allclose(got.band_rms_m_s2, ref.band_rms_m_s2, rtol=1e-15, atol=0)
    empty = assess.spectra_over_trips(sp.iloc[:0])
    assert empty.empty and list(empty.columns) == [*assess.SPECTRA_KEYS, "band_rms_m_s2"]
