"""Tests of models.route_damage: the tables against direct layered responses, the per-location
accumulation against the single-location distress models (independent code paths), load
peaks, wander, speed through the master curve, and validity flags."""

import math

import numpy as np
import pytest

from models import distress, layered, pavement
from models import route_damage as rd
from models.errors import InputError
from models.structures import Layer, PavementStructure, tyre_loads

Q = 850e3
FLEX = PavementStructure(
    "flex",
    (
        Layer("asphalt", 0.18, 3000e6, 0.35, temperature_c=25.0),
        Layer("granular", 0.30, 250e6, 0.35, moisture_content_pct=5.0),
        Layer("subgrade", None, 60e6, 0.45, moisture_content_pct=15.0),
    ),
)
RIGID = PavementStructure(
    "rigid",
    (
        Layer("concrete", 0.25, 30e9, 0.15, modulus_of_rupture_pa=4.5e6),
        Layer("granular", 0.20, 250e6, 0.35, moisture_content_pct=5.0),
        Layer("subgrade", None, 60e6, 0.45, moisture_content_pct=15.0),
    ),
)
LOADS = (55e3, 62e3, 70e3)
REPS = np.array([[1e5, 2e5, 5e4], [5e5, 1e6, 2.5e5]])  # two horizons, three blocks
N_LOC = 4


def uniform():
    return np.repeat(np.array(LOADS)[:, None], N_LOC, axis=1)


@pytest.mark.parametrize("quantity", ["mepdg-flexible", "paper-layered"])
def test_table_interpolation_matches_direct_response(quantity):
    # loads between lattice nodes and an asphalt modulus factor between nodes; direct
    # layered.response at the same points is the reference. Tolerance 1 % of the largest
    # magnitude over the offsets at that depth (0.1 % below the asphalt), leaving out the top
    # 50 mm of asphalt within 30 mm of the tyre edge, where the strain has a kink in the load
    # (the edge passes over the point) and the cubic in log P cannot follow it.
    factors = rd._lattice(0.55, 1.0, 2**0.25)
    nodes = rd._lattice(45e3, 85e3, 2**0.25)
    tab = rd.response_table(FLEX, quantity, pressure_pa=Q, loads_n=nodes, modulus_factors=factors)
    loads = np.array([48e3, 62e3, 79e3])
    factor = 0.63
    js = list(range(0, 17, 2))
    got = tab.interpolate(tab.prepare(loads, np.full(3, factor)), js)
    st = PavementStructure("scaled", (Layer("asphalt", 0.18, 3000e6 * factor, 0.35,
                                            temperature_c=25.0),) + FLEX.layers[1:])
    z = np.array(tab.depths_m)
    for k, p in enumerate(loads):
        pts = np.array([[tab.offsets_m[j], 0.0, zz] for j in js for zz in z])
        res = layered.response(st.to_layered(), tyre_loads(p, Q), pts)
        ref = (res.epsilon_z if quantity == "mepdg-flexible" else res.sigma_z).reshape(len(js), -1)
        err = np.abs(got[:, k] - ref) / np.max(np.abs(ref), axis=0)
        a = math.sqrt(p / (math.pi * Q))
        edge = (np.abs(tab.offsets_m[js][:, None] - a) < 0.03) & (z[None, :] < 0.05)
        assert np.max(err[~edge]) < 0.01
        assert np.max(err[:, z > 0.18]) < 1e-3


def run(model, structure, **kw):
    return rd.location_damage(model, structure, uniform(), REPS, pressure_pa=Q, **kw)


def blocks(h):
    return [distress.LoadBlock(p, Q, float(n)) for p, n in zip(LOADS, REPS[h])]


@pytest.mark.parametrize(
    "model, structure, pairs",
    [
        ("mepdg", FLEX, {"total_rut": "total_rut_m", "asphalt_rut": "asphalt_rut_m",
                         "granular_rut": "granular_rut_m", "subgrade_rut": "subgrade_rut_m"}),
        ("mepdg", RIGID, {"fatigue_damage": "fatigue_damage", "cracking": "cracking_pct"}),
        ("paper-layered", FLEX, {"delta_granular": "delta_granular_m",
                                 "delta_subgrade": "delta_subgrade_m"}),
        ("paper", None, {"permanent_deformation": "delta_p_m"}),
        ("esal", None, {"esal": "esal"}),
    ],
)
def test_uniform_loads_equal_single_location_distress(model, structure, pairs):
    # distress.evaluate computes one layered response per block and accumulates in Python
    # loops: an independent path. Tolerance: 0.1 % (ruts, stresses; the interpolation error at
    # the tyre centre is ~1e-5) and 0.5 % for JPCP damage, whose N_f has an elasticity of ~22
    # to the slab stress.
    r = run(model, structure)
    for h in range(2):
        ref = distress.evaluate(model, structure, blocks(h)).values
        for name, ref_name in pairs.items():
            got = r[name].values[h]
            scale = 1000.0 if r[name].unit == "mm" and ref_name.endswith("_m") else 1.0
            tol = 5e-3 if model == "mepdg" and structure is RIGID else 1e-3
            np.testing.assert_allclose(got, ref[ref_name] * scale, rtol=tol)
            assert np.ptp(got) == 0.0  # identical loads give identical locations


def test_eq5_strain_hardening_in_closed_form_equals_the_block_by_block_rule():
    """The route models accumulate eq 5 over the blocks in its closed form
    (route_damage._eq5_rate); pavement.accumulate_deformation_mm steps through the blocks
    (equivalent passes, then eq 5): the same deformation to round-off, for blocks of
    different loads at each location, a zero-pass block and a horizon without passes.
    paper-layered against the single-location model's own block-by-block accumulation, at
    the tables' interpolation tolerance."""
    rng = np.random.default_rng(3)
    p = rng.uniform(45e3, 80e3, (5, 6))
    reps = np.array([[1e5, 0.0, 3e4, 2e5, 7e4], [0.0] * 5, [1e6, 5e5, 0.0, 2e6, 9e5]])
    model = pavement.PavementModel.from_paper()
    got = rd.location_damage("paper", None, p, reps, pressure_pa=Q)["permanent_deformation"]
    for k in range(p.shape[1]):
        stress = pavement.axle_stress_kpa(2.0 * p[:, k] / 1000.0, model)
        for h in range(reps.shape[0]):
            want = pavement.accumulate_deformation_mm(zip(reps[h], stress), model).delta_p_mm
            assert got.values[h, k] == pytest.approx(want, rel=1e-12, abs=0.0)
    assert np.all(got.values[1] == 0.0)
    pl = rd.location_damage("paper-layered", FLEX, p[:3, :2], reps[[0, 2], :3], pressure_pa=Q)
    for k in range(2):
        for h, hr in enumerate((0, 2)):
            ref = distress.evaluate("paper-layered", FLEX, [
                distress.LoadBlock(p[b, k], Q, float(reps[hr, b])) for b in range(3)]).values
            for name in ("delta_granular", "delta_subgrade"):
                assert pl[name].values[h, k] == pytest.approx(1000.0 * ref[name + "_m"],
                                                             rel=1e-3)


def test_result_api_units_and_headline():
    r = run("mepdg", FLEX)
    assert r.model == "mepdg" and r.headline == "total_rut"
    assert {k: v.unit for k, v in r.distresses.items()} == {
        "total_rut": "mm", "asphalt_rut": "mm", "granular_rut": "mm", "subgrade_rut": "mm"}
    assert r.values.shape == (2, N_LOC) and r["total_rut"].valid.dtype == bool
    with pytest.raises(ValueError):
        r.values[0, 0] = 1.0
    rig = run("mepdg", RIGID)
    assert rig.headline == "fatigue_damage" and rig["cracking"].unit == "%"
    assert run("paper-layered", FLEX).headline == "delta_granular"
    assert run("paper", None).headline == "permanent_deformation"


@pytest.mark.parametrize("model, structure", [("mepdg", FLEX), ("mepdg", RIGID),
                                              ("paper-layered", FLEX), ("paper", None)])
def test_load_peak_gives_largest_damage_there(model, structure):
    p = uniform()
    p[:, 2] *= 1.15
    r = rd.location_damage(model, structure, p, REPS, pressure_pa=Q)
    v = r.values
    assert np.all(np.argmax(v, axis=1) == 2)
    assert np.all(v[:, 2] > v[:, 0])
    np.testing.assert_array_equal(v[:, 0], v[:, 1])


@pytest.mark.parametrize("structure", [FLEX, RIGID])
def test_wander_lowers_the_peak_and_zero_wander_is_guided(structure):
    guided = run("mepdg", structure)
    tiny = run("mepdg", structure, wander_sd_m=1e-9)  # the wander code path, weight 1 at 0
    for name in guided.distresses:
        np.testing.assert_array_equal(tiny[name].values, guided[name].values)
    w1 = run("mepdg", structure, wander_sd_m=0.15)
    w2 = run("mepdg", structure, wander_sd_m=0.30)
    assert np.all(w1.values < guided.values)
    assert np.all(w2.values < w1.values)


def test_dual_tyres_and_wander_weights():
    # probabilities sum to 1; a dual is evaluated under a tyre and between the tyres
    offsets = rd._offsets("dual", 0.34, 0.25)
    for e in (0.0, 0.17):
        w = rd._wander_weights(offsets, e, 0.25)
        assert sum(m for _, m in w) == pytest.approx(1.0, abs=1e-12)
    assert rd._wander_weights(offsets, 0.17, 0.0) == [(int(np.argmin(abs(offsets - 0.17))), 1.0)]
    r = rd.location_damage("mepdg", FLEX, uniform(), REPS, pressure_pa=Q, layout="dual",
                           dual_spacing_m=0.34)
    ref = distress.evaluate("mepdg", FLEX, [distress.LoadBlock(p, Q, float(n), "dual", 0.34)
                                            for p, n in zip(LOADS, REPS[1])])
    assert r.values[1, 0] == pytest.approx(1000 * ref.values["total_rut_m"], rel=1e-3)
    assert set(np.unique(r.lateral_position_m)) <= {0.0, 0.17}


def test_master_curve_defaults_and_reference_speed():
    mc = rd.MasterCurve()
    derived = rd.MasterCurve.from_witczak()
    for name in ("delta", "alpha", "beta", "gamma", "shift_c"):
        assert getattr(mc, name) == pytest.approx(getattr(derived, name), rel=1e-12)
    # 60 km/h: ratio exactly 1, so the layer's modulus_pa is the modulus there
    assert rd.modulus_ratio(mc, mc.reference_speed_m_s, 25.0, 0.9) == 1.0
    slow = rd.modulus_ratio(mc, np.array([2.0, 5.0, 10.0]), 25.0, 0.9)
    assert np.all(np.diff(slow) > 0) and np.all(slow < 1.0)
    # warmer asphalt softens more with loading time (shift): the ratio at 2 m/s is lower at 40 C
    assert rd.modulus_ratio(mc, 2.0, 40.0, 0.9) < rd.modulus_ratio(mc, 2.0, 10.0, 0.9)
    # |E*| at 25 C, 0.1 s from the Witczak equation by hand: log eta(77 F) from A-VTS
    t_r = 77.0 + 459.67
    log_eta = 10 ** (10.98 - 3.680 * math.log10(t_r)) - 2.0 - 6.0  # cP -> 1e6 P
    log_e_psi = (-1.249937 + 0.029232 * 6 - 0.001767 * 36 - 0.002841 * 40 - 0.058097 * 7
                 - 0.802208 * 11 / 18) + (3.871977 - 0.0021 * 40 + 0.003958 * 20
                 - 0.000017 * 400) / (1 + math.exp(-0.603313 - 0.313351 * math.log10(10.0)
                                                   - 0.393532 * log_eta))
    assert mc.modulus_pa(0.1, 25.0) == pytest.approx(10**log_e_psi * 1e5 * 6894.757, rel=1e-6)


def test_slow_speed_softens_asphalt_and_ruts_more():
    v = np.full(uniform().shape, 60 / 3.6)
    v[:, 1] = 3.0
    v[:, 2] = 0.2  # standing: clipped to MIN_SPEED_M_S (a lower bound there) and noted
    r = run("mepdg", FLEX, speed_m_s=v)
    ac = r["asphalt_rut"].values
    assert np.all(ac[:, 1] > 1.1 * ac[:, 0]) and np.all(ac[:, 2] > ac[:, 1])
    ref = run("mepdg", FLEX)  # no speed: the layer modulus; equal at the reference speed
    np.testing.assert_allclose(r["total_rut"].values[:, 0], ref["total_rut"].values[:, 0],
                               rtol=1e-6)
    at_floor = run("mepdg", FLEX, speed_m_s=np.where(v < 1.0, 1.0, v))
    np.testing.assert_array_equal(r["total_rut"].values, at_floor["total_rut"].values)
    assert "clipped" in r["total_rut"].validity_note and "lower bound" in r["total_rut"].validity_note


def test_validity_flags_and_notes():
    guided = run("mepdg", FLEX)
    # zero wander is noted (the calibration sections had 254 mm), not invalid by itself
    assert guided["total_rut"].valid.all() and guided.values.max() < 25.4
    assert "254 mm" in guided["total_rut"].validity_note
    assert "zero wander" in guided["total_rut"].validity_note
    wander = run("mepdg", FLEX, wander_sd_m=0.25)
    assert wander["total_rut"].valid.all()  # well below 25.4 mm
    # thin asphalt on a weak subgrade: 18 mm after the first horizon (valid), 27 mm after the
    # second (beyond 25.4 mm: flagged)
    thin = PavementStructure("thin", (
        Layer("asphalt", 0.08, 3000e6, 0.35, temperature_c=25.0),
        Layer("granular", 0.20, 200e6, 0.35, moisture_content_pct=8.0),
        Layer("subgrade", None, 40e6, 0.45, moisture_content_pct=20.0)))
    r = rd.location_damage("mepdg", thin, uniform(), REPS, pressure_pa=Q, wander_sd_m=0.25)
    assert r.values[0, 0] < 25.4 < r.values[1, 0]
    assert r["total_rut"].valid[0].all() and not r["total_rut"].valid[1].any()
    paper = run("paper", None)
    assert not paper.distresses["permanent_deformation"].valid.any()  # ~280 kPa > 150 kPa
    assert "150" in paper["permanent_deformation"].validity_note
    pl = run("paper-layered", FLEX)["delta_subgrade"]
    assert not pl.valid[0].any() and pl.valid[1].all()  # 0.8 mm < 1 mm; 3.0 mm inside
    assert not run("mepdg", RIGID)["fatigue_damage"].valid.any()


def test_zero_loads_and_zero_repetitions_do_no_damage():
    p = uniform()
    p[:, 3] = 0.0
    r = rd.location_damage("mepdg", FLEX, p, np.vstack([REPS, np.zeros(3)]), pressure_pa=Q)
    assert np.all(r.values[:, 3] == 0.0) and np.all(r.values[2] == 0.0)


def test_paper_uses_twice_the_wheel_load():
    r = rd.location_damage("paper", None, np.array([[54.58e3]]), np.array([[1_051_200.0]]),
                           pressure_pa=Q)
    # paper Table 9: 98.85 + 10.31 kN axle, 1 051 200 passes -> 25.90 mm
    expected = pavement.deformation_from_load_mm(1_051_200, 109.16, 0.0,
                                                 pavement.PavementModel.from_paper())
    assert r.values[0, 0] == pytest.approx(expected, rel=1e-12)
    assert r.values[0, 0] == pytest.approx(25.90, abs=0.01)


def test_bad_inputs_name_the_parameter():
    with pytest.raises(InputError, match="model must be one of"):
        rd.location_damage("shell", FLEX, uniform(), REPS, pressure_pa=Q)
    with pytest.raises(InputError, match="repetitions"):
        rd.location_damage("mepdg", FLEX, uniform(), REPS.T, pressure_pa=Q)
    with pytest.raises(InputError, match="wheel_load_n"):
        rd.location_damage("mepdg", FLEX, -uniform(), REPS, pressure_pa=Q)
    with pytest.raises(InputError, match="speed_m_s"):
        rd.location_damage("mepdg", FLEX, uniform(), REPS, pressure_pa=Q, speed_m_s=np.ones(3))
    with pytest.raises(InputError, match="structure"):
        rd.location_damage("mepdg", None, uniform(), REPS, pressure_pa=Q)


TWO_AC = PavementStructure(
    "two asphalt layers",
    (
        Layer("asphalt", 0.05, 4000e6, 0.35, temperature_c=30.0),
        Layer("asphalt", 0.12, 2500e6, 0.35, temperature_c=22.0),
        Layer("granular", 0.25, 300e6, 0.35, moisture_content_pct=6.0),
        Layer("granular", 0.20, 150e6, 0.40, moisture_content_pct=9.0),
        Layer("subgrade", None, 45e6, 0.45, moisture_content_pct=18.0),
    ),
)


@pytest.mark.parametrize("structure", [FLEX, TWO_AC], ids=["flex", "two_ac"])
@pytest.mark.parametrize("kw", [
    {},
    {"wander_sd_m": 0.25},
    {"layout": "dual", "dual_spacing_m": 0.34},
    {"layout": "dual", "dual_spacing_m": 0.34, "wander_sd_m": 0.2},
    {"speed": True},
], ids=["guided", "wander", "dual", "dual_wander", "speeds"])
def test_compiled_mepdg_accumulation_equals_the_vectorised_form(structure, kw, monkeypatch):
    """The compiled block loop (location by location, asphalt hardening carried in equivalent
    passes) gives the vectorised numpy loop's ruts to round-off, on random loads with zero
    loads, zero repetitions, slow speeds and sign changes of the near-surface strain."""
    rng = np.random.default_rng(11)
    n_b, n_loc = 9, 37
    p = rng.uniform(5e3, 80e3, size=(n_b, n_loc))
    p[2, :5] = 0.0                      # a wheel off the ground
    reps = rng.uniform(0.0, 2e5, size=(3, n_b))
    reps[:, 4] = 0.0                    # a block no horizon has
    kw = dict(kw)
    if kw.pop("speed", False):
        kw["speed_m_s"] = rng.uniform(0.1, 20.0, size=(n_b, n_loc))
    args = ("mepdg", structure, p, reps)
    fast = rd.location_damage(*args, pressure_pa=Q, **kw)
    monkeypatch.setattr(rd, "_mepdg_accumulate", rd._mepdg_accumulate_vectorised)
    ref = rd.location_damage(*args, pressure_pa=Q, **kw)
    for name in ("total_rut", "asphalt_rut", "granular_rut", "subgrade_rut"):
        a, b = fast[name], ref[name]
        np.testing.assert_allclose(a.values, b.values, rtol=1e-11, atol=1e-13 * np.nanmax(
            np.abs(b.values)), equal_nan=True)
        np.testing.assert_array_equal(a.valid, b.valid)
        assert a.validity_note == b.validity_note
    np.testing.assert_array_equal(fast.lateral_position_m, ref.lateral_position_m)
    assert np.nanmax(ref["total_rut"].values) > 0


def test_the_compiled_block_loop_has_one_signature():
    """Every structure, layout, wander and speed, and warm(), use one compiled specialisation
    of the kernel (a second would cost each fresh worker another compile or cache load)."""
    rd.warm()
    p = np.full((2, 3), 5e4)
    rd.location_damage("mepdg", FLEX, p, np.ones((1, 2)), pressure_pa=Q)
    rd.location_damage("mepdg", TWO_AC, p, np.ones((1, 2)), pressure_pa=Q, wander_sd_m=0.2,
                       speed_m_s=np.full((2, 3), 5.0))
    rd.location_damage("mepdg", FLEX, p, np.ones((1, 2)), pressure_pa=Q, layout="dual",
                       dual_spacing_m=0.34)
    assert len(rd._mepdg_blocks.signatures) == 1


@pytest.mark.parametrize("model,structure,kw", [
    ("paper-layered", FLEX, {"wander_sd_m": 0.25, "speed": True}),
    ("paper-layered", TWO_AC, {"layout": "dual", "dual_spacing_m": 0.34}),
    ("mepdg", RIGID, {"wander_sd_m": 0.2}),
    ("mepdg", FLEX, {"wander_sd_m": 0.25, "vectorised": True}),
], ids=["paper_layered_wander", "paper_layered_dual", "jpcp", "mepdg_vectorised"])
def test_responses_in_chunks_of_blocks_equal_block_by_block(model, structure, kw, monkeypatch):
    """The block loop's responses are interpolated several blocks at a time
    (``_Context.block_chunks``): one block a chunk, chunks that split the blocks unevenly and
    all blocks in one chunk give the same distresses, bit for bit."""
    rng = np.random.default_rng(5)
    n_b, n_loc = 9, 23
    p = rng.uniform(5e3, 80e3, size=(n_b, n_loc))
    p[3, :4] = 0.0
    reps = rng.uniform(0.0, 2e5, size=(3, n_b))
    kw = dict(kw)
    if kw.pop("speed", False):
        kw["speed_m_s"] = rng.uniform(0.1, 20.0, size=(n_b, n_loc))
    if kw.pop("vectorised", False):
        monkeypatch.setattr(rd, "_mepdg_accumulate", rd._mepdg_accumulate_vectorised)

    sizes = []
    chunks = rd._Context.block_chunks

    def spy(self):
        for b0, b1, resp in chunks(self):
            sizes[-1].add(b1 - b0)
            yield b0, b1, resp

    monkeypatch.setattr(rd._Context, "block_chunks", spy)

    def run(chunk_values):
        monkeypatch.setattr(rd, "_CHUNK_VALUES", chunk_values)
        sizes.append(set())
        return rd.location_damage(model, structure, p, reps, pressure_pa=Q, **kw)

    one = run(1)
    others = [run(v) for v in (700, 3000, 9000, 16000, 30000, 1 << 30)]
    assert sizes[0] == {1} and sizes[-1] == {n_b}, sizes
    # some chunking splits the blocks into several chunks of several blocks
    assert any(any(1 < k < n_b for k in s_) for s_ in sizes[1:-1]), sizes
    for other in others:
        assert one.distresses.keys() == other.distresses.keys()
        for name in one.distresses:
            np.testing.assert_array_equal(one[name].values, other[name].values)
            np.testing.assert_array_equal(one[name].valid, other[name].valid)
        np.testing.assert_array_equal(one.lateral_position_m, other.lateral_position_m)
    assert np.nanmax(one[one.headline].values) > 0
