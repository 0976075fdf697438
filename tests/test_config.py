"""route.toml: one schema, unknown keys refused with the nearest key, [vehicle] honoured, the
generated reference is current, and the CLI's exit codes (issue 10)."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from models.errors import InputError
from pipeline import config
from pipeline.config import ConfigError, load_route

from .conftest import DEMO, REPO

TREKWEAR = Path(sys.executable).with_name("trackwear")


def route_with(tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    text = toml.read_text()
    assert old in text, old
    toml.write_text(text.replace(old, new, count))
    return route


def validate(route: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(TREKWEAR), "validate", str(route)], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("old, new, message", [
    ("dx_m = 0.05", "dx_mm = 0.05",
     r"unknown key 'road\.dx_mm': did you mean dx_m\?"),
    ("[schedule]", "[schedul]",
     r"unknown table \[schedul\]: did you mean schedule\?"),
    ('road_class = "A"', 'road_clas = "A"',
     r"unknown key 'segments\[3\]\.road_clas': did you mean road_class\?"),
    ('preset = "paper"', 'preset = "bogus"',
     r"field 'vehicle\.preset': allowed values paper; got 'bogus'"),
])
def test_validate_names_the_wrong_key_and_exits_2(tmp_path, old, new, message):
    import re

    r = validate(route_with(tmp_path, old, new))
    assert r.returncode == 2, r.stderr
    assert re.search(message, r.stderr), r.stderr
    assert "route.toml" in r.stderr and "Traceback" not in r.stderr


def test_valid_demo_validates_and_prints_the_vehicle():
    r = validate(DEMO)
    assert r.returncode == 0, r.stderr
    assert "route demo: 10 service patterns" in r.stdout and r.stdout.rstrip().endswith("OK")


def test_errors_are_input_errors_naming_key_path(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_route(route_with(tmp_path, "step_length_s = 0.5", 'step_length_s = "fast"'))
    assert isinstance(err.value, InputError) and isinstance(err.value, ValueError)
    assert "field 'sumo.step_length_s': must be a number, got 'fast'" in str(err.value)


def test_bounds_and_cross_references(tmp_path):
    with pytest.raises(ConfigError, match=r"field 'timetable\.annual_growth': must be > -0\.5 and "
                                          r"< 1 1/year, got 1\.5"):
        load_route(route_with(tmp_path / "a", "annual_growth = 0.0", "annual_growth = 1.5"))
    with pytest.raises(ConfigError, match=r"sumo\.demand\[0\]\.band': allowed values early, "
                                          r"am_peak"):
        load_route(route_with(tmp_path / "b", 'band = "early"', 'band = "dawn"'))
    with pytest.raises(ConfigError, match=r"'monday' is already in day type 'weekday'"):
        load_route(route_with(tmp_path / "c", 'weekdays = ["saturday", "sunday"]',
                              'weekdays = ["saturday", "sunday", "monday"]'))


def test_typed_parts_and_defaults():
    cfg = load_route(DEMO)
    assert cfg.timetable.route_id == "ART1" and cfg.timetable.horizons_years == (1, 5, 10)
    assert [b.name for b in cfg.timetable.time_bands][:2] == ["early", "am_peak"]
    assert cfg.timetable.time_bands[0].start_s == 6 * 3600
    assert cfg.sumo.train.mass_kg == pytest.approx(75_622.0) and cfg.sumo.sample_trips == 3
    assert cfg.sumo.vehicles_per_hour("weekday", "am_peak") == 1400
    assert cfg.road.seed == 20270101 and cfg.road.profile_csv is None
    assert cfg.vehicle.preset == "paper" and cfg.vehicle.overrides == ()
    assert cfg.schedule.cron == "30 1 * * *"
    assert cfg.segments[2].b == pytest.approx(0.017) and cfg.segments[2].road_class == "C"
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.road.seed = 1


def test_vehicle_section_is_honoured(tmp_path):
    from models.train import TrainParams

    route = route_with(tmp_path, 'preset = "paper"', 'preset = "paper"\nk_tyre = 2310000.0')
    cfg = load_route(route)
    params = cfg.vehicle.train_params()
    assert params.k_tyre == 2_310_000.0
    assert params.cars == TrainParams.from_paper().cars
    assert "k_tyre=2.31e+06" in cfg.vehicle.describe()
    bad = route_with(tmp_path / "x", 'preset = "paper"', 'preset = "paper"\nc_min = 40000.0')
    with pytest.raises(ConfigError, match=r"field 'vehicle': .*c_min .* must not exceed c_max"):
        load_route(bad)


def test_every_key_has_type_doc_and_the_reference_is_current():
    keys = config.schema_keys()
    assert "sumo.train.mass_kg" in keys and "segments.road_class" in keys
    for path, key in keys.items():
        assert key.doc, path
    doc = (REPO / "docs" / "route_toml.md").read_text()
    assert doc == config.reference_markdown(), (
        "docs/route_toml.md is stale; regenerate it (see its first lines)")


def test_demo_uses_only_schema_keys():
    import tomllib

    raw = tomllib.loads((DEMO / "route.toml").read_text())
    keys = config.schema_keys()

    def walk(table, prefix):
        for k, v in table.items():
            path = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(v, path)
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    walk(item, path)
            else:
                assert path in keys, path

    walk(raw, "")


# --- the CLI ------------------------------------------------------------------------------

def _cli(args: list[str], env=None) -> subprocess.CompletedProcess:
    code = ("import sys\nfrom flows.cli import main\nrc = main(sys.argv[1:])\n"
            "print('prefect-imported' if 'prefect' in sys.modules else 'no-prefect')\n"
            "sys.exit(rc)")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=120, cwd=REPO, env=env)


def test_bad_run_id_exits_2_before_prefect(tmp_path):
    r = _cli(["run", str(DEMO), "--out", str(tmp_path), "--run-id", "../x"])
    assert r.returncode == 2, r.stderr
    assert "--run-id must be 1-64 letters" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout.strip() == "no-prefect"
    assert not any(tmp_path.iterdir())


def test_bad_route_exits_2_before_prefect(tmp_path):
    route = route_with(tmp_path, "dx_m = 0.05", "dx_mm = 0.05")
    r = _cli(["run", str(route), "--out", str(tmp_path / "out")])
    assert r.returncode == 2 and "did you mean dx_m?" in r.stderr
    assert r.stdout.strip() == "no-prefect" and not (tmp_path / "out").exists()


def test_version_and_log_level():
    r = _cli(["--version"])
    assert r.returncode == 0 and r.stdout.startswith("trackwear 0.")
    r = _cli(["--log-level", "loud", "validate", str(DEMO)])
    assert r.returncode == 2 and "invalid choice: 'loud'" in r.stderr


def test_unexpected_error_is_one_line_and_logged(tmp_path, monkeypatch):
    import os

    from flows import cli

    def boom(args):
        raise ZeroDivisionError("a bug")

    log = tmp_path / "trackwear.log"
    monkeypatch.setitem(os.environ, "TRACKWEAR_LOG", str(log))
    parser = cli.build_parser()
    args = parser.parse_args(["validate", str(DEMO)])
    monkeypatch.setattr(cli, "build_parser", lambda: _Fixed(parser, args, boom))
    rc = cli.main(["validate", str(DEMO)])
    assert rc == 1
    assert "Traceback" in log.read_text() and "ZeroDivisionError: a bug" in log.read_text()


def test_numpy_value_error_is_not_bad_input(monkeypatch, capsys):
    from flows import cli

    def numpy_bug(args):
        import numpy as np

        np.reshape(np.arange(3), (2, 2))  # ValueError from numpy: a bug, exit 1 not 2

    parser = cli.build_parser()
    args = parser.parse_args(["validate", str(DEMO)])
    monkeypatch.setattr(cli, "build_parser", lambda: _Fixed(parser, args, numpy_bug))
    monkeypatch.setenv("TRACKWEAR_LOG", "/dev/null")
    assert cli.main(["validate", str(DEMO)]) == 1
    err = capsys.readouterr().err
    assert "internal error: ValueError" in err and len(err.strip().splitlines()) == 1


def test_ctrl_c_exits_130(monkeypatch, capsys):
    from flows import cli

    def interrupted(args):
        raise KeyboardInterrupt

    parser = cli.build_parser()
    args = parser.parse_args(["validate", str(DEMO)])
    monkeypatch.setattr(cli, "build_parser", lambda: _Fixed(parser, args, interrupted))
    assert cli.main(["validate", str(DEMO)]) == 130
    assert "interrupted" in capsys.readouterr().err


class _Fixed:
    """A parser stand-in that returns fixed arguments with another handler."""

    def __init__(self, parser, args, func):
        self.parser, self.args = parser, args
        self.args.func = func

    def parse_args(self, argv=None):
        return self.args


def test_structures_are_data_and_segments_refer_to_them():
    cfg = load_route(DEMO)
    st = cfg.structure_of(cfg.segments[0])
    assert st.name == "arterial_ac"
    assert [ly.material for ly in st.layers] == ["asphalt", "granular", "subgrade"]
    assert st.layers[-1].thickness_m is None and st.to_layered().thickness_m == (0.18, 0.30)
    assert cfg.structure_of(cfg.segments[4]).surface == "rigid"
    assert cfg.structure_of(cfg.segments[2]).layers[-1].modulus_pa == 3.5e7
    # the paper's fields stay valid on the same segment
    assert cfg.segments[0].slab_thickness_m == 0.52 and cfg.segments[0].b == 0.01
    assert cfg.damage.headline == "mepdg" and cfg.damage.rut_levels_mm == (10.0, 20.0)


@pytest.mark.parametrize("old, new, message", [
    ('pavement = "bus_lane_jpcp"', 'pavement = "bus_lane"',
     r"segments\[4\]\.pavement': allowed values \(the \[\[structures\]\] names\) arterial_ac, "),
    ("moisture_content_pct = 22.0", "",
     r"structures\[1\]\.layers\[2\]'.*moisture_content_pct"),
    ("modulus_pa = 3.5e7", "modulus_pa = -3.5e7",
     r"structures\[1\]\.layers\[2\]\.modulus_pa': must be > 0 Pa"),
    ("poisson = 0.15", "poisson = 0.5",
     r"structures\[2\]\.layers\[0\]\.poisson': must be > 0 and < 0\.5"),
    ("thickness_m = 0.30\n", "", r"structures\[0\]\.layers\[1\]\.thickness_m': is missing"),
    ('material = "granular"', 'material = "gravel"', r"allowed values asphalt, concrete"),
    ("modulus_of_rupture_pa = 4.5e6", "",
     r"structures\[2\]\.layers\[0\]'.*modulus_of_rupture_pa"),
    ('headline = "mepdg"', 'headline = "aashto"', r"damage\.headline': allowed values mepdg"),
    ('models = ["mepdg", "paper-layered", "paper"]', 'models = ["paper-layered", "paper"]',
     r"damage\.headline': must be one of damage\.models"),
    ('pavement = "arterial_ac"\n', "",
     r"segments\[0\]\.pavement': is required by damage\.models mepdg, paper-layered"),
])
def test_bad_structures_and_damage_name_the_key(tmp_path, old, new, message):
    route = route_with(tmp_path, old, new)
    with pytest.raises(ConfigError, match=message):
        load_route(route)


def test_paper_only_routes_need_no_structures(tmp_path):
    import re

    route = tmp_path / "r"
    shutil.copytree(DEMO, route)
    toml = route / "route.toml"
    text = re.sub(r'pavement = "[a-z_]+"\n', "", toml.read_text())
    text = text.replace('models = ["mepdg", "paper-layered", "paper"]', 'models = ["paper"]')
    toml.write_text(text.replace('headline = "mepdg"', 'headline = "paper"'))
    cfg = load_route(route)
    assert cfg.damage.models == ("paper",) and cfg.structure_of(cfg.segments[0]) is None


def test_one_vehicle_definition_feeds_sumo_and_the_pavement(tmp_path):
    cfg = load_route(DEMO)
    axles = cfg.vehicle.axle_loads_n()
    total = sum(v for _, v in axles)
    assert len(axles) == 6
    assert cfg.sumo.train.mass_kg == pytest.approx(cfg.vehicle.total_mass_kg())
    assert total == pytest.approx(cfg.vehicle.total_mass_kg() * 9.81, rel=1e-9)
    blocks = cfg.vehicle.load_blocks(repetitions=100)
    assert [b.axle_load_kn for b in blocks] == pytest.approx([v / 1e3 for _, v in axles])
    assert all(b.pressure_pa == 850e3 and b.layout == "single" for b in blocks)
    r = validate(DEMO)
    assert f"sum {total / 1e3:11.2f} kN (6 axles)" in " ".join(r.stdout.split(" ")) or \
        f"{total / 1e3:.2f} kN (6 axles)" in r.stdout
    bad = route_with(tmp_path, "# mass_kg follows", "mass_kg = 51000 # ")
    with pytest.raises(ConfigError, match=r"sumo\.train\.mass_kg': is 51000 kg but the \[vehicle\]"):
        load_route(bad)
    dual = route_with(tmp_path / "d", 'preset = "paper"', 'preset = "paper"\ntyre_layout = "dual"')
    with pytest.raises(ConfigError, match=r"vehicle\.dual_spacing_m': is required"):
        load_route(dual)
