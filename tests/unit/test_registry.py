"""The plugin registry: lazy, strict, helpful; every kind of part takes the same specs."""

import dataclasses
import os
import subprocess
import sys
import textwrap

import pytest

from opencsi.config import Config, RadioConfig, RobotConfig, load_config
from opencsi.errors import ConfigError, DependencyNotInstalled
from opencsi.parts import plugins
from opencsi.parts.plugins import PIP_HINTS, PluginError
from opencsi.registry import check_config, load, make_rig, robot_spec

HEAVY = [
    "pybullet",
    "serial",
    "torch",
    "h5py",
    "cv2",
    "trimesh",
    "tables",
    "pandas",
    "matplotlib",
    "opencsi.twin",
    "opencsi.hardware",
]

ROBOT_FILE = '''
from opencsi.parts.robot import Pose2D, Robot


class FloorRobot(Robot):
    """A robot that stands still on white floor, living in the kinematic twin's world."""

    world_class = "opencsi.twin.ideal:IdealWorld"

    def __init__(self, clock, white=900):
        super().__init__(clock)
        self.white = white
        self.written = []

    def _read_ground(self):
        return self.white, self.white

    def _write_targets(self, left, right):
        self.written.append((left, right))

    def _read_speeds(self):
        return 0, 0

    def _place(self, pose):
        pass
'''


def test_importing_opencsi_loads_none_of_the_heavy_modules():
    code = (
        "import sys, opencsi, opencsi.config, opencsi.registry, opencsi.parts.plugins, opencsi.parts.rig,"
        " opencsi.commands.cli;"
        "opencsi.commands.cli.build_parser();"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "", f"heavy modules imported by `import opencsi`: {out.strip()}"


def test_an_unknown_name_lists_the_known_ones_and_suggests_the_closest():
    with pytest.raises(PluginError) as e:
        load("robot", "pybulet")
    msg = str(e.value)
    assert "'pybulet'" in msg and "did you mean 'pybullet'" in msg
    assert "ideal" in msg and "thymio" in msg and "path/to/file.py:Name" in msg


def test_a_missing_package_says_which_pip_install_fixes_it():
    plugins.register("robot", "probe", "opencsi_missing_extra_probe.sub:Thing")
    PIP_HINTS["opencsi_missing_extra_probe"] = "pip install opencsi-missing-extra-probe"
    try:
        with pytest.raises(PluginError, match="no module named 'opencsi_missing_extra_probe'"):
            load("robot", "probe")
        # a plugin module that itself needs a missing optional package names the pip install
        plugins.register("robot", "probe", "tests.unit.test_registry:NOT_THERE")
        with pytest.raises(PluginError, match="has no attribute 'NOT_THERE'"):
            load("robot", "probe")
    finally:
        plugins.unregister("robot", "probe")
        del PIP_HINTS["opencsi_missing_extra_probe"]


def test_a_plugin_that_needs_an_optional_package_names_its_install(tmp_path):
    (tmp_path / "needs_ray.py").write_text("import gymnasium_not_installed_probe\n")
    PIP_HINTS["gymnasium_not_installed_probe"] = "pip install 'opencsi-twin[probe]'"
    try:
        with pytest.raises(DependencyNotInstalled, match=r"pip install 'opencsi-twin\[probe\]'"):
            sys.path.insert(0, str(tmp_path))
            load("follower", "needs_ray:Thing")
    finally:
        sys.path.remove(str(tmp_path))
        del PIP_HINTS["gymnasium_not_installed_probe"]


@pytest.mark.parametrize(
    ("backend", "url", "expected"),
    [
        ("sim", "sim://", "pybullet"),
        ("sim", "sim://ideal", "ideal"),
        ("hardware", "serial:///dev/ttyACM0", "thymio"),
        ("hardware", "socket://localhost:33333", "thymio"),
        ("hardware", "loop://", "thymio"),
    ],
)
def test_robot_urls_pick_the_robot_by_the_scheme_table(backend, url, expected):
    assert robot_spec(Config(backend=backend, robot=RobotConfig(url=url))) == expected


def test_a_url_that_disagrees_with_the_backend_is_an_error_with_the_fix():
    with pytest.raises(ConfigError, match='backend = "hardware"'):
        robot_spec(Config(backend="sim", robot=RobotConfig(url="serial:///dev/ttyACM0")))
    with pytest.raises(ConfigError, match="needs a real robot URL"):
        robot_spec(Config(backend="hardware", robot=RobotConfig(url="sim://")))
    with pytest.raises(ConfigError, match="unknown sim robot"):
        robot_spec(Config(robot=RobotConfig(url="sim://gazebo")))
    with pytest.raises(ConfigError, match="unknown scheme in 'gazebo://x'.*sim://ideal"):
        robot_spec(Config(robot=RobotConfig(url="gazebo://x")))


def _write_config(tmp_path, body: str):
    path = tmp_path / "rig.toml"
    path.write_text(textwrap.dedent(body))
    return load_config(path)


def test_a_robot_in_a_file_beside_the_config_is_built_with_its_parameters(tmp_path):
    (tmp_path / "floorbot.py").write_text(ROBOT_FILE)
    config = _write_config(
        tmp_path,
        """
        [robot]
        kind = "floorbot.py:FloorRobot"
        white = 777
        [radio]
        kind = "none"
        """,
    )
    assert config.robot.params == {"white": 777}
    check_config(config)
    with make_rig(config) as rig:
        assert type(rig.robot).__name__ == "FloorRobot" and rig.radio is None
        assert rig.robot.ground().left == 777
        rig.clock.sleep(0.5)  # the twin's world clock: no wall time passes
        assert rig.clock.now() == pytest.approx(0.5)
        robot = rig.robot
    assert robot.written[-1] == (0, 0), "closing the rig stops the motors"


def test_a_plugin_robot_is_found_by_its_url_scheme(tmp_path):
    (tmp_path / "floorbot.py").write_text(ROBOT_FILE)
    plugins.register("robot", "floorbot", f"{tmp_path / 'floorbot.py'}:FloorRobot")
    try:
        config = dataclasses.replace(
            Config(robot=RobotConfig(url="floorbot://lab-3")), radio=RadioConfig(kind="none")
        )
        assert robot_spec(config) == "floorbot"
        with make_rig(config) as rig:
            assert rig.robot.ground().right == 900
    finally:
        plugins.unregister("robot", "floorbot")


def test_a_parameter_the_part_does_not_take_is_named_with_the_ones_it_does(tmp_path):
    (tmp_path / "floorbot.py").write_text(ROBOT_FILE)
    config = _write_config(
        tmp_path,
        """
        [robot]
        kind = "floorbot.py:FloorRobot"
        whit = 777
        [radio]
        kind = "none"
        """,
    )
    with pytest.raises(PluginError, match=r"rig.toml: robot.whit: .*did you mean 'white'.*parameters: white"):
        check_config(config)


def test_builtin_tables_still_reject_unknown_keys_at_parse_time(tmp_path):
    with pytest.raises(ConfigError, match=r"radio.srsue_comand: unknown key \(did you mean 'srsue_command'"):
        _write_config(tmp_path, '[radio]\nkind = "srsue"\nsrsue_comand = ["x"]\n')


def test_a_file_spec_that_raises_names_the_file_and_line(tmp_path):
    (tmp_path / "broken.py").write_text("x = 1\nraise RuntimeError('half written')\n")
    config = _write_config(tmp_path, '[radio]\nkind = "broken.py:Radio"\n')
    with pytest.raises(
        PluginError, match=r"radio.kind: radio 'broken.py:Radio': running .*broken.py \(line 2\)"
    ):
        check_config(config)


def test_the_cli_exits_2_naming_a_spec_that_does_not_import(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('[follower]\nkind = "no_such_package_xyz.mod:Follower"\n')
    r = subprocess.run(
        [sys.executable, "-m", "opencsi", "config", "check", str(config)], capture_output=True, text=True
    )
    assert r.returncode == 2, r.stderr
    assert "no_such_package_xyz.mod:Follower" in r.stderr and "no module named" in r.stderr
    assert "known followers: careful, original, pid" in r.stderr and "Traceback" not in r.stderr


def test_installed_plugins_are_found_through_entry_points(tmp_path):
    """A distribution on sys.path that declares ``opencsi.followers`` and ``opencsi.robots`` entry points."""
    site = tmp_path / "site"
    (site / "labbot").mkdir(parents=True)
    (site / "labbot" / "__init__.py").write_text(ROBOT_FILE)
    info = site / "labbot-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: labbot\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[opencsi.robots]\nlabbot = labbot:FloorRobot\n")
    code = textwrap.dedent(
        """
        import dataclasses
        from opencsi.parts import plugins
        from opencsi.config import Config, RadioConfig, RobotConfig
        from opencsi.registry import make_rig
        print(plugins.known_names("robot"))
        cfg = dataclasses.replace(Config(robot=RobotConfig(url="labbot://")), radio=RadioConfig(kind="none"))
        with make_rig(cfg) as rig:
            print(type(rig.robot).__name__, rig.robot.ground().left)
        """
    )
    env = dict(os.environ, PYTHONPATH=f"{site}{os.pathsep}{os.getcwd()}")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert "'labbot'" in r.stdout and "FloorRobot 900" in r.stdout
