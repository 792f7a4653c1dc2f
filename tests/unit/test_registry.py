"""The backend registry: lazy, strict, helpful."""

import subprocess
import sys

import pytest

from opencsi.config import Config, RobotConfig
from opencsi.errors import ConfigError, DependencyNotInstalled, UnknownBackendError
from opencsi.registry import PIP_HINTS, ROBOTS, load, robot_backend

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
    "twin",
    "hardware",
]


def test_importing_opencsi_loads_none_of_the_heavy_modules():
    code = (
        "import sys, opencsi, opencsi.config, opencsi.registry, opencsi.rig, opencsi.cli;"
        "opencsi.cli.build_parser();"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "", f"heavy modules imported by `import opencsi`: {out.strip()}"


def test_an_unknown_backend_lists_the_known_ones():
    with pytest.raises(UnknownBackendError) as e:
        load(ROBOTS, "gazebo", "robot")
    assert "gazebo" in str(e.value) and "ideal" in str(e.value) and "pybullet" in str(e.value)


def test_a_missing_package_says_which_pip_install_fixes_it():
    table = {"x": "opencsi_missing_extra_probe:Thing"}
    PIP_HINTS["opencsi_missing_extra_probe"] = "pip install opencsi-missing-extra-probe"
    try:
        with pytest.raises(DependencyNotInstalled, match="pip install opencsi-missing-extra-probe"):
            load(table, "x")
    finally:
        del PIP_HINTS["opencsi_missing_extra_probe"]


@pytest.mark.parametrize(
    ("backend", "url", "expected"),
    [
        ("sim", "sim://", "pybullet"),
        ("sim", "sim://ideal", "ideal"),
        ("hardware", "serial:///dev/ttyACM0", "thymio"),
        ("hardware", "socket://localhost:33333", "thymio"),
    ],
)
def test_robot_urls_pick_the_backend(backend, url, expected):
    assert robot_backend(Config(backend=backend, robot=RobotConfig(url=url))) == expected


def test_a_url_that_disagrees_with_the_backend_is_an_error_with_the_fix():
    with pytest.raises(ConfigError, match='backend = "hardware"'):
        robot_backend(Config(backend="sim", robot=RobotConfig(url="serial:///dev/ttyACM0")))
    with pytest.raises(ConfigError, match="needs a real robot URL"):
        robot_backend(Config(backend="hardware", robot=RobotConfig(url="sim://")))
    with pytest.raises(ConfigError, match="unknown sim robot"):
        robot_backend(Config(robot=RobotConfig(url="sim://gazebo")))
