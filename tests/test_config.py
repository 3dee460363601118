"""The config schema, its YAML loading, ``--set`` overrides and its one-line error messages."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from granfrac.config import Config, config_from_yaml_text, load_config
from granfrac.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _error(path: Path, overrides: tuple[str, ...] = ()) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path, list(overrides))
    message = str(info.value)
    assert "\n" not in message
    assert info.value.exit_code == 2
    return message


def test_a_file_with_only_a_name_takes_every_default(write_config):
    config = load_config(write_config("name: x\n"), [])
    assert config == Config(name="x")
    assert config.seed == 12345
    assert config.cohesion.sigma_r == 5e-3
    assert config.particles.shape == "pentagon"


def test_an_empty_name_is_the_file_stem(write_config):
    assert load_config(write_config("name:\n", name="tall_sample.yaml"), []).name == "tall_sample"


def test_to_yaml_round_trips_with_every_key_filled(write_config):
    config = load_config(write_config("name: x\ncohesion:\n  z_target: 4.5\n"), [])
    text = config.to_yaml()
    assert "hull_edge_factor: 1.5" in text and "z_target: 4.5" in text
    assert config_from_yaml_text(text) == config
    assert load_config(write_config(text, name="again.yaml"), []) == config


def test_exponents_without_a_dot_are_numbers(write_config):
    config = load_config(write_config("name: x\nloading:\n  velocity: 2e-5\n"), [])
    assert config.loading.velocity == 2e-5


def test_an_empty_group_takes_its_defaults(write_config):
    assert load_config(write_config("name: x\ncohesion:\n"), []).cohesion.E == 1.0


@pytest.mark.parametrize("text, expected", [
    ("cohesion:\n  sigmar: 0.01\n",
     "cohesion.sigmar: unknown key (did you mean cohesion.sigma_r?)"),
    ("cohesion:\n  mu_pp: 0.3\n", "cohesion.mu_pp: unknown key (did you mean contact.mu_pp?)"),
    ("cohesoin:\n  E: 1\n", "cohesoin: unknown key (did you mean cohesion?)"),
    ("particles:\n  n: many\n", "particles.n = 'many': expected an integer, n >= 1"),
    ("particles:\n  n: 10.5\n", "particles.n = 10.5: expected an integer, n >= 1"),
    ("cohesion:\n  nu: 0.5\n", "cohesion.nu = 0.5: expected a number, -1 < nu < 0.5"),
    ("cohesion:\n  E: -1.0\n", "cohesion.E = -1.0: expected a number, E > 0"),
    ("contact:\n  mu_pp: -0.1\n", "contact.mu_pp = -0.1: expected a number, mu_pp >= 0"),
    ("contact:\n  mu_pw: yes\n", "contact.mu_pw = True: expected a number, mu_pw >= 0"),
    ("particles:\n  shape: hexagon\n",
     "particles.shape = 'hexagon': expected one of 'pentagon', 'polygon', 'disc'"),
    ("particles:\n  orientation: sideways\n",
     "particles.orientation = 'sideways': expected a number or 'random'"),
    ("cohesion:\n  z_target: 0\n",
     "cohesion.z_target = 0: expected a number or null, z_target > 0"),
    ("solver:\n  theta: 0.3\n", "solver.theta = 0.3: expected a number, 0.5 <= theta <= 1"),
    ("solver:\n  local_level: -1\n",
     "solver.local_level = -1: expected a number, local_level >= 0"),
    ("solver:\n  criterion: energy\n",
     "solver.criterion = 'energy': expected one of 'impulse', 'velocity'"),
    ("time:\n  dt: .nan\n", "time.dt = nan: expected a number, dt > 0"),
    ("name: a/b\n", "name = 'a/b': expected a non-empty string without '/'"),
])
def test_a_refused_value_names_the_file_key_value_and_what_is_allowed(write_config, text,
                                                                         expected):
    path = write_config(text)
    assert _error(path).startswith(f"{path}: {expected}")


def test_a_group_given_a_value_lists_its_keys(write_config):
    path = write_config("box: 1.2\n")
    assert _error(path) == f"{path}: box = 1.2: expected a group of box keys (aspect_ratio)"


def test_several_problems_report_the_first_and_count_the_others(write_config):
    path = write_config("cohesion:\n  nu: 0.6\n  E: 0\n  sigmar: 1\n")
    assert _error(path) == (f"{path}: cohesion.E = 0: expected a number, E > 0 "
                            "(and 2 more problems)")


@pytest.mark.parametrize("text, expected", [
    ("- a\n- b\n", "expected a mapping of keys at the top level, found a list"),
    ("", "expected a mapping of keys at the top level, found nothing"),
    ("name: [x\n", "not valid YAML: line 2, column 1:"),
    ("seed: 1\nseed: 2\n", "not valid YAML: line 2, column 1: the key 'seed' is given twice"),
])
def test_a_file_that_is_not_a_mapping_of_keys_is_refused(write_config, text, expected):
    path = write_config(text)
    assert _error(path).startswith(f"{path}: {expected}")


def test_a_missing_file_is_named(tmp_path):
    path = tmp_path / "nowhere.yaml"
    assert _error(path) == f"{path}: no such config file"


def test_overrides_are_yaml_scalars_validated_with_the_file(write_config):
    config = load_config(write_config("name: x\ncohesion:\n  sigma_r: 0.02\n"),
                         ["cohesion.sigma_r=1e-2", "cohesion.z_target=null", "seed=7",
                          "particles.orientation=random", "name=other", "box.aspect_ratio=2"])
    assert config.cohesion.sigma_r == 0.01
    assert config.cohesion.z_target is None
    assert (config.seed, config.name) == (7, "other")
    assert config.particles.orientation == "random"
    assert config.box.aspect_ratio == 2.0


def test_an_override_creates_a_group_absent_from_the_file(write_config):
    config = load_config(write_config("name: x\n"), ["solver.tol=1e-6"])
    assert config.solver.tol == 1e-6


@pytest.mark.parametrize("override, expected", [
    ("cohesion.nu=0.7",
     "--set cohesion.nu=0.7: cohesion.nu = 0.7: expected a number, -1 < nu < 0.5"),
    ("cohesion.sigmar=1",
     "--set cohesion.sigmar=1: cohesion.sigmar: unknown key (did you mean cohesion.sigma_r?)"),
    ("cohesion.sigma_r", "--set cohesion.sigma_r: expected KEY.PATH=VALUE"),
    ("=3", "--set =3: expected KEY.PATH=VALUE"),
    ("cohesion..E=3", "--set cohesion..E=3: expected KEY.PATH=VALUE"),
    ("seed=[1, 2]", "--set seed=[1, 2]: the value must be a single number, word or null"),
    ("seed=[1", "--set seed=[1: the value is not valid YAML"),
    ("seed.x=1", "--set seed.x=1: seed is a value, not a group of keys"),
])
def test_a_bad_override_names_the_override(write_config, override, expected):
    assert _error(write_config("name: x\n"), (override,)).startswith(expected)


def test_a_problem_left_in_the_file_still_names_the_file_with_overrides(write_config):
    path = write_config("name: x\ncontact:\n  mu_pw: -1\n")
    assert _error(path, ("contact.mu_pp=0.2",)).startswith(f"{path}: contact.mu_pw = -1:")


def test_a_stored_config_is_validated_and_named(write_config):
    with pytest.raises(ConfigError, match=r"^pack.h5: time.dt = 0: expected a number, dt > 0$"):
        config_from_yaml_text("name: x\ntime:\n  dt: 0\n", source="pack.h5")


def test_a_config_is_immutable():
    config = Config(name="x")
    with pytest.raises(Exception, match="frozen"):
        config.seed = 3


@pytest.mark.parametrize("path", [p for p in sorted(CONFIGS.glob("*.yaml"))
                                  if not p.name.startswith("sweep_")], ids=lambda p: p.name)
def test_every_shipped_config_validates(path):
    config = load_config(path, [])
    assert config_from_yaml_text(config.to_yaml()) == config


@pytest.mark.parametrize("text, expected", [
    ("test: {kind: uniaxial, confining_stress: 1.0e-3}",
     "test.confining_stress = 0.001: a confining stress belongs to test.kind = 'biaxial', "
     "not 'uniaxial'"),
    ("test: {kind: brazilian, confining_stress: 1.0e-3}",
     "test.confining_stress = 0.001: a confining stress belongs to test.kind = 'biaxial', "
     "not 'brazilian'"),
    ("test: {kind: biaxial}", "test.kind = 'biaxial' needs test.confining_stress"),
    ("test: {kind: biaxial, confining_stress: 1.0e-3, diameter: 12}",
     "test.diameter = 12.0: a diameter belongs to"),
    ("test: {kind: biaxial, confining_stress: -1.0e-3}",
     "test.confining_stress = -0.001: expected a number or null, confining_stress > 0"),
    ("test: {kind: triaxial}", "test.kind = 'triaxial': expected one of 'uniaxial', "
                               "'brazilian', 'biaxial'"),
])
def test_the_test_keys_belong_to_their_kind(write_config, text, expected):
    with pytest.raises(ConfigError, match="cfg.yaml: " + re.escape(expected)):
        load_config(write_config(f"name: t\n{text}\n"))


def test_the_test_keys_default_to_the_uniaxial_test(write_config):
    test = load_config(write_config("name: t\n")).test
    assert (test.kind, test.confining_stress, test.diameter) == ("uniaxial", None, None)
