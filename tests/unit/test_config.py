"""Config files: strict validation that names the file and key, backend precedence, defaults."""

import dataclasses

import pytest

from opencsi.config import Config, dumps_toml, load_config
from opencsi.core.paths import asset
from opencsi.errors import ConfigError


def write(tmp_path, text: str):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


def test_sim_toml_spells_out_exactly_the_dataclass_defaults():
    assert load_config(asset("configs/sim.toml"), environ={}) == Config()


def test_every_shipped_config_validates():
    paths = sorted(asset("configs").glob("*.toml"))
    assert {p.name for p in paths} >= {"sim.toml", "hardware.toml", "paper.toml"}, paths
    for path in paths:
        load_config(path, environ={})


def test_a_typo_in_a_key_names_the_file_the_key_and_the_known_keys(tmp_path):
    p = write(tmp_path, "[survey]\nstepm = 0.02\n")
    with pytest.raises(ConfigError) as e:
        load_config(p, environ={})
    msg = str(e.value)
    assert str(p) in msg and "survey.stepm" in msg and "step_m" in msg and "subframes_per_stop" in msg


def test_a_wrong_type_names_the_key_and_what_was_expected(tmp_path):
    p = write(tmp_path, '[survey]\nsubframes_per_stop = "many"\n')
    with pytest.raises(ConfigError, match=r"survey\.subframes_per_stop: expected an integer, got string"):
        load_config(p, environ={})


def test_a_missing_required_value_is_named(tmp_path):
    p = write(tmp_path, '[[floor.lines]]\nname = "x"\n')
    with pytest.raises(ConfigError, match=r"floor\.lines\[0\]\.points: missing required value"):
        load_config(p, environ={})


def test_a_line_needs_two_points(tmp_path):
    p = write(tmp_path, "[[floor.lines]]\npoints = [[0.0, 0.0]]\n")
    with pytest.raises(ConfigError, match=r"floor.lines\[0\].points: must be at least 2 items"):
        load_config(p, environ={})


def test_integers_are_accepted_where_numbers_are_expected_but_booleans_are_not(tmp_path):
    assert load_config(write(tmp_path, "[survey]\nstep_m = 1\n"), environ={}).survey.step_m == 1.0
    with pytest.raises(ConfigError, match="survey.step_m"):
        load_config(write(tmp_path, "[survey]\nstep_m = true\n"), environ={})


def test_invalid_toml_and_missing_files_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "[survey\n"), environ={})
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "absent.toml", environ={})


def test_backend_precedence_is_flag_then_environment_then_file_then_sim(tmp_path):
    p = write(tmp_path, 'backend = "hardware"\n')
    assert load_config(None, environ={}).backend == "sim"
    assert load_config(p, environ={}).backend == "hardware"
    assert load_config(p, environ={"OPENCSI_BACKEND": "sim"}).backend == "sim"
    assert load_config(p, backend="sim", environ={"OPENCSI_BACKEND": "hardware"}).backend == "sim"
    with pytest.raises(ConfigError, match="OPENCSI_BACKEND"):
        load_config(p, environ={"OPENCSI_BACKEND": "gazebo"})


def test_a_shown_config_reads_back_equal(tmp_path):
    base = load_config(asset("configs/sim.toml"), environ={})
    changed = dataclasses.replace(base, seed=7, survey=dataclasses.replace(base.survey, step_m=0.02))
    p = write(tmp_path, dumps_toml(changed))
    assert load_config(p, environ={}) == changed
