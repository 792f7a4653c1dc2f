"""Parts are classes, checked before they are called: a spec that names a function (``os:system``), a
module, an instance or a class without the seam's methods is refused naming the spec and what it is, and
``config check`` builds no part (a constructor with a side effect leaves no trace)."""

from __future__ import annotations

import pytest

from opencsi import registry
from opencsi.parts.plugins import PluginError

from .conftest import assert_clean_error, run_cli

SIDE_EFFECT = '''
from pathlib import Path

class Loud:
    """A follower whose constructor writes a file: config check must not build it."""

    def __init__(self, mark: str = "MARK", gain: float = 1.0):
        Path(mark).write_text("built")

    def reset(self, calibration):
        pass

    def step(self, reading):
        return 100, 100


class NoStep:
    def reset(self, calibration):
        pass


class BadStep:
    def reset(self, calibration):
        pass

    def step(self):
        return 100, 100


INSTANCE = Loud.__new__(Loud)
'''


def test_a_follower_spec_naming_os_system_runs_nothing_under_config_check(tmp_path):
    (tmp_path / "c.toml").write_text('[follower]\nkind = "os:system"\ncommand = "touch MARK"\n')
    out = run_cli("config", "check", "c.toml", cwd=tmp_path)
    assert_clean_error(out, "follower.kind", "'os:system'", "not a class")
    assert not (tmp_path / "MARK").exists()


def test_a_channel_model_naming_os_system_is_refused_by_config_check_and_generate(tmp_path):
    (tmp_path / "c.toml").write_text('[channel]\nmodel = "os:system"\ncommand = "touch MARK"\n')
    assert_clean_error(run_cli("config", "check", "c.toml", cwd=tmp_path), "channel.model", "not a class")
    out = run_cli("generate", "--config", "c.toml", "--out", "g.h5", "--subframes", "1", cwd=tmp_path)
    assert_clean_error(out, "channel.model", "not a class")
    assert not (tmp_path / "MARK").exists()


def test_a_localizer_naming_os_system_runs_nothing_in_experiment(tmp_path, features_file):
    out = run_cli(
        "experiment", "random-tp", "--features", features_file, "--out", "o", "--scale", "smoke",
        "--model", "x=os:system", "--model-param", 'x.command="touch MARK"', cwd=tmp_path,
    )  # fmt: skip
    assert_clean_error(out, "'os:system'", "not a class")
    assert not (tmp_path / "MARK").exists()


def test_config_check_does_not_build_a_follower_whose_constructor_has_side_effects(tmp_path):
    (tmp_path / "loud.py").write_text(SIDE_EFFECT)
    (tmp_path / "c.toml").write_text('[follower]\nkind = "loud.py:Loud"\nmark = "MARK"\n')
    out = run_cli("config", "check", "c.toml", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert not (tmp_path / "MARK").exists()


def test_a_plugin_parameter_of_the_wrong_type_is_refused_by_config_check(tmp_path):
    (tmp_path / "c.toml").write_text('[follower]\nkind = "original"\ngain = "high"\n')
    assert_clean_error(run_cli("config", "check", "c.toml", cwd=tmp_path), "follower.gain", "expected float")
    (tmp_path / "loud.py").write_text(SIDE_EFFECT)
    (tmp_path / "d.toml").write_text('[follower]\nkind = "loud.py:Loud"\ngain = [1]\n')
    assert_clean_error(run_cli("config", "check", "d.toml", cwd=tmp_path), "follower.gain", "expected float")
    assert not (tmp_path / "MARK").exists()


@pytest.mark.parametrize(
    ("attr", "needle"),
    [
        ("NoStep", "has no method step()"),
        ("BadStep", "cannot be called as (self, reading)"),
        ("INSTANCE", "a Loud object, not a class"),
    ],
)
def test_a_follower_that_is_not_a_follower_class_is_named_for_what_it_is(tmp_path, attr, needle):
    (tmp_path / "loud.py").write_text(SIDE_EFFECT)
    with pytest.raises(PluginError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        registry.load_class("follower", f"{tmp_path / 'loud.py'}:{attr}")


def test_a_localizer_spec_naming_a_module_function_is_refused_before_it_is_called():
    from opencsi.registry import make_localizer

    with pytest.raises(PluginError, match="the function .*shutil.rmtree.*not a class"):
        make_localizer("shutil:rmtree", {"path": "/nonexistent"})
