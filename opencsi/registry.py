"""A lazy registry of backends: name -> ``"module:Class"``, imported only when chosen.

``make_rig(config)`` builds the world (in a twin), the clock, the robot and the radio from a config.
An unknown name is an :class:`~opencsi.errors.UnknownBackendError` listing the known ones; a backend whose
optional package is missing raises :class:`~opencsi.errors.DependencyNotInstalled` naming the
``pip install`` that fixes it.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from urllib.parse import urlsplit

from opencsi.config import Config
from opencsi.errors import BackendError, ConfigError, DependencyNotInstalled, UnknownBackendError
from opencsi.rig import Rig, WallClock, WorldClock

ROBOTS: dict[str, str] = {
    "pybullet": "twin.robot:PyBulletRobot",
    "ideal": "twin.ideal:IdealRobot",
    "thymio": "hardware.thymio:ThymioRobot",
}
RADIOS: dict[str, str] = {
    "sim": "twin.radio:SimRadio",
    "srsue": "hardware.srsue:SrsueRadio",
}
#: robots that live in a simulated world, and that world's class
WORLDS: dict[str, str] = {
    "pybullet": "twin.world:PyBulletWorld",
    "ideal": "twin.ideal:IdealWorld",
}
#: third-party top-level modules -> the pip install that provides them
PIP_HINTS: dict[str, str] = {
    "pybullet": "pip install pybullet",
    "serial": "pip install pyserial",
    "cv2": "pip install opencv-python-headless",
    "trimesh": "pip install trimesh",
    "torch": "pip install torch==2.13.0",
    "h5py": "pip install h5py",
    "tables": "pip install tables",
    "ray": "pip install 'opencsi-twin[distributed]'",
}
#: URL schemes of a sim robot (``sim://`` = PyBullet, ``sim://ideal`` = kinematic) and of a real one
SIM_ROBOTS = {"": "pybullet", "pybullet": "pybullet", "ideal": "ideal"}
HARDWARE_SCHEMES = ("serial", "socket", "loop", "rfc2217")


def load(table: Mapping[str, str], name: str, kind: str = "backend") -> type:
    """Import and return the class registered as ``name`` in ``table``."""
    try:
        target = table[name]
    except KeyError:
        raise UnknownBackendError(f"unknown {kind} {name!r}; known: {', '.join(sorted(table))}") from None
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        if top in PIP_HINTS:
            raise DependencyNotInstalled(
                f"the {kind} {name!r} needs the package {top!r}: {PIP_HINTS[top]}"
            ) from exc
        if exc.name and (module_name == exc.name or module_name.startswith(exc.name + ".")):
            raise BackendError(f"the {kind} {name!r} ({target}) is not built in this version") from exc
        raise
    try:
        return getattr(module, attr)
    except AttributeError:
        raise BackendError(f"the {kind} {name!r} ({target}) is not built in this version") from None


def robot_backend(config: Config) -> str:
    """The registry name of the robot a config asks for, checked against its ``backend``."""
    url = config.robot.url
    parts = urlsplit(url)
    if parts.scheme == "sim":
        where = (parts.netloc + parts.path).strip("/")
        if where not in SIM_ROBOTS:
            raise ConfigError(
                f"{config.source or '<config>'}: robot.url: unknown sim robot {url!r}; "
                f"known: sim://, sim://ideal"
            )
        name = SIM_ROBOTS[where]
        if config.backend != "sim":
            raise ConfigError(
                f"{config.source or '<config>'}: robot.url: backend {config.backend!r} needs a real "
                f"robot URL (serial:///dev/ttyACM0 or socket://HOST:PORT), got {url!r}"
            )
        return name
    if parts.scheme in HARDWARE_SCHEMES:
        if config.backend != "hardware":
            raise ConfigError(
                f"{config.source or '<config>'}: robot.url: {url!r} is a real robot; set backend = "
                f'"hardware" (or --backend hardware / OPENCSI_BACKEND=hardware)'
            )
        return "thymio"
    raise ConfigError(
        f"{config.source or '<config>'}: robot.url: unknown scheme in {url!r}; expected sim://, "
        f"sim://ideal, serial://PATH or socket://HOST:PORT"
    )


def make_rig(config: Config) -> Rig:
    """Build the rig a config describes: world and clock, robot, radio. Close it when done."""
    robot_name = robot_backend(config)
    robot_cls = load(ROBOTS, robot_name, "robot")
    radio_cls = load(RADIOS, config.radio.kind, "radio")
    world = None
    if robot_name in WORLDS:
        world = load(WORLDS, robot_name, "world").from_config(config)
        clock = WorldClock(world)
    else:
        clock = WallClock()
    robot = radio = None
    try:
        robot = robot_cls.from_config(config, clock=clock, world=world)
        radio = radio_cls.from_config(config, clock=clock, world=world, robot=robot)
    except BaseException:
        for part in (robot, world):
            if part is not None and hasattr(part, "close"):
                part.close()
        raise
    return Rig(robot=robot, radio=radio, clock=clock, world=world)
