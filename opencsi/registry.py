"""The parts of a run, by name: every kind of part built the one way, :func:`make`; ``make_rig``.

Every kind (:data:`opencsi.parts.kinds.TABLES`: robot, radio, follower, localizer, channel, split) has
built-in short names (``name -> "module:Name"``, imported only when chosen) and takes the specs of
:mod:`opencsi.parts.plugins` (``package.module:Name``, ``path/to/file.py:Name``, installed plugins' entry
points). Robots are chosen by the ``[robot] url`` scheme through :data:`SCHEMES`, which a
plugin extends by registering a robot under the scheme's name; ``[robot] kind`` names a robot directly.

``make_rig(config)`` builds the world (in a twin), the clock, the robot and the radio, each through its
class's ``from_config(config, ctx)``. An unknown name is a :class:`~opencsi.parts.plugins.PluginError` listing
the known ones; a backend whose optional package is missing raises
:class:`~opencsi.errors.DependencyNotInstalled` naming the ``pip install`` that fixes it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from opencsi.config import Config
from opencsi.errors import ConfigError
from opencsi.parts import kinds, plugins
from opencsi.parts.clock import BuildContext, WallClock, WorldClock
from opencsi.parts.localizer import TrainConfig
from opencsi.parts.plugins import PIP_HINTS, PluginError
from opencsi.parts.radio import Radio
from opencsi.parts.rig import Rig
from opencsi.parts.robot import Robot

__all__ = [
    "PIP_HINTS",
    "SCHEMES",
    "build_follower",
    "check_config",
    "follower_class",
    "follower_params",
    "load",
    "load_class",
    "make",
    "make_channel",
    "make_channel_model",
    "make_localizer",
    "make_rig",
    "make_split",
    "PartChoice",
    "robot_spec",
]

#: the follower kind's declaration (its built-ins: the contract tests' list)
FOLLOWERS = plugins.kind("follower")
SCHEMES = kinds.SCHEMES
SIM_ROBOTS = kinds.SIM_ROBOTS
robot_is_plugin = kinds.robot_is_plugin


def load(kind_name: str, spec: str, *, base_dir: Path | str | None = None, where: str = "") -> Any:
    """The class (or factory) a spec names; see :func:`opencsi.parts.plugins.load`."""
    return plugins.load(kind_name, spec, base_dir=base_dir, where=where)


def make(
    kind_name: str,
    spec: str | type,
    params: Mapping[str, Any] | None = None,
    *,
    base_dir: Path | str | None = None,
    where: str = "",
    spec_where: str = "",
    **given: Any,
) -> Any:
    """Build a part of any kind: the one way every part is built.

    ``spec`` (a built-in name, ``package.module:Name``, ``path/to/file.py:Name``, an entry point, or the
    class itself) is resolved and its class checked to be a part of the kind before anything is called.
    A kind built by its base's ``from_config`` (robot, radio) gets ``given["config"]`` and
    ``given["ctx"]``; any other is called with ``params`` (checked against its constructor by name and
    annotated type) and each of ``given`` (``seed``, ``train``, ``room``, ``arg``, ...) that the
    constructor takes (a value of None is not passed: the constructor's default applies). The part is
    then checked to have the kind's methods.

    Args:
        kind_name: the kind (``"follower"``, ...; :data:`opencsi.parts.kinds.TABLES`).
        spec: what names the part, or its class.
        params: the keyword parameters from its config table.
        base_dir: where a relative file spec is taken from first (the config file's folder).
        where: the config table its parameters come from, for messages (``"sim.toml: follower"``).
        spec_where: the key that names the spec, for messages (default ``where``).
    """
    declared = plugins.kind(kind_name)
    where = where or kind_name
    spec_where = spec_where or where
    if isinstance(spec, type):
        cls = plugins.check_class(kind_name, spec, spec.__qualname__, where=spec_where)
        label = spec.__qualname__
    else:
        cls = load_class(kind_name, spec, base_dir=base_dir, where=spec_where)
        label = spec
    if declared.from_config:
        return cls.from_config(given["config"], given["ctx"])
    accepted, var_kw = plugins.parameters_of(cls)
    passed = {
        k: v
        for k, v in given.items()
        if v is not None and (k in declared.init_takes or k in accepted or var_kw)
    }
    part = plugins.construct(cls, dict(params or {}), where=where, **passed)
    for method in declared.methods or ():
        if not callable(getattr(part, method, None)):
            raise PluginError(f"{spec_where}: {label!r} has no {method}(); a {kind_name} is {declared.what}")
    return part


def _where(config: Config, key: str) -> str:
    return f"{config.source or '<config>'}: {key}"


def _base_dir(config: Config) -> Path | None:
    return Path(config.source).resolve().parent if config.source else None


def robot_spec(config: Config) -> str:
    """The robot spec a config asks for (a built-in name or a plugin's), with the URL checked against the
    config's ``backend`` for the built-in schemes."""
    url = config.robot.url
    if config.robot.kind:
        return config.robot.kind
    u = urlsplit(url)
    if u.scheme == "sim":
        where = (u.netloc + u.path).strip("/")
        if where not in SIM_ROBOTS:
            raise ConfigError(
                f"{_where(config, 'robot.url')}: unknown sim robot {url!r}; known: sim://, sim://ideal"
            )
        if config.backend != "sim":
            raise ConfigError(
                f"{_where(config, 'robot.url')}: backend {config.backend!r} needs a real robot URL "
                f"(serial:///dev/ttyACM0 or socket://HOST:PORT), got {url!r}"
            )
        return SIM_ROBOTS[where]
    if u.scheme in SCHEMES:
        if config.backend != "hardware":
            raise ConfigError(
                f"{_where(config, 'robot.url')}: {url!r} is a real robot; set backend = "
                f'"hardware" (or --backend hardware / OPENCSI_BACKEND=hardware)'
            )
        return SCHEMES[u.scheme]
    if u.scheme and u.scheme in plugins.known_names("robot"):
        return u.scheme
    known = ", ".join(
        ["sim://", "sim://ideal", *(f"{s}://" for s in SCHEMES)]
        + [f"{s}://" for s in plugins.known_names("robot") if s not in kinds.TABLES["robot"].builtins]
    )
    raise ConfigError(
        f"{_where(config, 'robot.url')}: unknown scheme in {url!r}; known: {known} "
        "(or name a robot with [robot] kind)"
    )


def load_class(kind_name: str, spec: str, *, base_dir: Path | str | None = None, where: str = "") -> type:
    """The class a spec names, checked to be a part of the kind before anything calls it; see
    :func:`opencsi.parts.plugins.load_class`."""
    return plugins.load_class(kind_name, spec, base_dir=base_dir, where=where)


def _robot_class(config: Config) -> type[Robot]:
    key = "robot.kind" if config.robot.kind else "robot.url"
    return load_class("robot", robot_spec(config), base_dir=_base_dir(config), where=_where(config, key))


def _radio_class(config: Config) -> type[Radio] | None:
    if config.radio.kind == "none":
        return None
    where = _where(config, "radio.kind")
    return load_class("radio", config.radio.kind, base_dir=_base_dir(config), where=where)


def _check_from_config_params(cls: type, base: type, params: dict, where: str) -> None:
    """A robot or radio built by the base class's ``from_config`` takes its table's extra keys as keyword
    parameters of its constructor: check them before anything starts. (A class with a ``from_config`` of
    its own checks what it reads itself.)"""
    if cls.from_config.__func__ is base.from_config.__func__:
        plugins.check_params(cls, params, where=where, reserved=cls.FROM_CONFIG_GIVES)


def follower_params(config: Config, kind: str | None = None, params: dict | None = None) -> dict[str, Any]:
    """The parameters a follower is built with: the ``[follower]`` table's other keys (or ``params``).

    The built-in ``pid`` takes the ``[survey]`` keys ``speed``, ``kp``, ``ki``, ``kd`` and ``max_turn`` (the
    first version's PID gains) as its ``base_speed``, ``kp``, ``ki``, ``kd`` and ``max_turn``; a key given
    in ``[follower]`` wins over its ``[survey]`` twin. Other followers take only their own table.
    """
    kind = config.follower.kind if kind is None else kind
    own = dict(config.follower.params if params is None else params)
    if kind == "pid":
        s = config.survey
        return {"base_speed": s.speed, "kp": s.kp, "ki": s.ki, "kd": s.kd, "max_turn": s.max_turn, **own}
    return own


def follower_class(config: Config, kind: str | None = None, params: dict | None = None) -> type:
    """The follower class a config (or ``kind``) names, its parameters' names and types checked against
    its constructor: everything :func:`build_follower` checks before it builds one, building nothing."""
    where = _where(config, "follower")
    spec = config.follower.kind if kind is None else kind
    cls = load_class("follower", spec, base_dir=_base_dir(config), where=f"{where}.kind")
    plugins.check_params(cls, follower_params(config, spec, params), where=where)
    return cls


def build_follower(config: Config, kind: str | None = None, params: dict | None = None) -> Any:
    """The configured line follower (or the one ``kind`` names), built with :func:`follower_params`."""
    where = _where(config, "follower")
    spec = config.follower.kind if kind is None else kind
    return make(
        "follower",
        spec,
        follower_params(config, spec, params),
        base_dir=_base_dir(config),
        where=where,
        spec_where=f"{where}.kind",
    )


def make_localizer(
    spec: str,
    params: Mapping[str, Any] | None = None,
    *,
    seed: int = 0,
    train: Any = None,
    name: str | None = None,
    base_dir: Path | str | None = None,
) -> Any:
    """Build a localizer (:mod:`opencsi.parts.localizer`): load its spec and check its class, check
    ``params`` against its constructor and pass ``seed`` and ``train`` (a
    :class:`~opencsi.parts.localizer.TrainConfig`; default one) where it takes them. Errors name the method
    (``name``, default the spec)."""
    name = name or spec
    return make(
        "localizer",
        spec,
        params,
        base_dir=base_dir,
        where=f"localizer.{name}",
        spec_where=f"method {name}",
        seed=int(seed),
        train=TrainConfig() if train is None else train,
    )


def make_channel_model(channel: Any, *, base_dir: Path | str | None = None, source: str = "") -> Any:
    """The channel model ``[channel] model`` names, built on the configured room as
    ``Model(room=..., channel=..., **params)`` (the table's extra keys are a plugin's parameters).

    Args:
        channel: the ``[channel]`` section (:class:`opencsi.config.ChannelConfig`).
        base_dir: where relative room and plugin paths are taken from first (the config file's folder).
        source: the config file, for messages.
    """
    from opencsi.twin.channel.twin import room_for_config

    where = f"{source or '<config>'}: channel"
    load_class("channel", channel.model, base_dir=base_dir, where=f"{where}.model")  # before the room
    room = room_for_config(channel, base_dir)
    model = make(
        "channel",
        channel.model,
        channel.params,
        base_dir=base_dir,
        where=where,
        spec_where=f"{where}.model",
        room=room,
        channel=channel,
    )
    if not hasattr(model, "room"):
        raise PluginError(
            f"{where}.model: {channel.model!r} has no room; a channel model is {plugins.kind('channel').what}"
        )
    return model


def make_channel(config: Config, seed: int | None = None) -> Any:
    """The channel twin of a config (:class:`opencsi.twin.channel.twin.ChannelTwin`) on the model its
    ``[channel]`` table names: what ``opencsi generate``, the CSI plots, the sim radio and the srsLTE
    stand-in use."""
    from opencsi.twin.channel.twin import ChannelTwin

    model = make_channel_model(config.channel, base_dir=_base_dir(config), source=config.source or "")
    return ChannelTwin(config.channel, seed, model=model)


@dataclasses.dataclass(frozen=True)
class PartChoice:
    """A part a config will build: its kind, the spec as the config names it, and the class it resolves
    to (``None`` for the radio ``none``)."""

    kind: str
    spec: str
    cls: type | None

    def describe(self) -> str:
        """``robot 'slipbot.py:SlipRobot' (SlipRobot)``, ``radio none``."""
        if self.cls is None:
            return f"{self.kind} {self.spec}"
        return (
            f"{self.kind} {self.spec!r} ({plugins.module_label(self.cls.__module__)}:{self.cls.__qualname__})"
        )


def check_config(config: Config) -> list[PartChoice]:
    """Everything a run checks about its parts before it starts them: the robot URL against the
    backend, every spec a class of its kind (:func:`opencsi.parts.plugins.check_class`), every table's
    parameters taken by its part, with values of the annotated types. Builds nothing; returns the parts
    a run would build, plug-ins included."""
    robot_cls = _robot_class(config)
    _check_from_config_params(robot_cls, Robot, dict(config.robot.params), _where(config, "robot"))
    _check_part(robot_cls, config)
    radio_cls = _radio_class(config)
    if radio_cls is not None:
        _check_from_config_params(radio_cls, Radio, dict(config.radio.params), _where(config, "radio"))
        _check_part(radio_cls, config)
    follower_cls = follower_class(config)
    where = _where(config, "channel.model")
    channel_cls = load_class("channel", config.channel.model, base_dir=_base_dir(config), where=where)
    plugins.check_params(
        channel_cls,
        dict(config.channel.params),
        where=_where(config, "channel"),
        reserved=("room", "channel"),
    )
    _check_room(config)
    return [
        PartChoice("robot", robot_spec(config), robot_cls),
        PartChoice("radio", config.radio.kind, radio_cls),
        PartChoice("follower", config.follower.kind, follower_cls),
        PartChoice("channel", config.channel.model, channel_cls),
    ]


def _check_part(cls: type, config: Config) -> None:
    """A part's own checks of the config it would be built from: its ``check_config(config)``
    classmethod, when it has one (e.g. the Thymio driver's URL options), run without building it."""
    check = getattr(cls, "check_config", None)
    if callable(check):
        check(config)


def _check_room(config: Config) -> None:
    """The built-in channel twin's room: the file exists and holds one Dot per ``channel.dots``
    position, each inside the room (what the twin checks when a run builds it); with the sim radio,
    every taped line inside the room (the run's channel model refuses a position outside it)."""
    import numpy as np

    from opencsi.twin.channel.twin import room_for_config

    try:
        room = room_for_config(config.channel, _base_dir(config))
    except ConfigError as exc:
        text = str(exc)
        key = "" if text.startswith("channel.") else "channel.room: "
        raise ConfigError(f"{_where(config, key + text)}") from None
    if config.radio.kind != "sim":
        return
    # the sim radio measures at the antenna, on the robot driving the lines: every line inside the room,
    # by the antenna's reach from the robot's reference point and the model's 1 cm
    reach_m = float(np.hypot(*config.channel.antenna_offset_m[:2])) + 0.01
    lo, hi = room.box_min_m[:2] + reach_m, room.box_max_m[:2] - reach_m
    for i, line in enumerate(config.floor.lines):
        p = np.asarray(line.points, dtype=np.float64)
        out = ~((p >= lo) & (p <= hi)).all(axis=1)
        if out.any():
            k = int(np.flatnonzero(out)[0])
            raise ConfigError(
                f"{_where(config, f'floor.lines[{i}].points[{k}]')}: {p[k].tolist()} is outside room "
                f"{room.name!r} ({room.source}): its floor is {room.box_min_m[:2].tolist()} .. "
                f"{room.box_max_m[:2].tolist()} m, less a margin of {reach_m:.2f} m for the antenna the sim "
                "radio measures at; move the line or choose a larger room"
            )


def make_rig(config: Config) -> Rig:
    """Build the rig a config describes: world and clock, robot, radio (none with ``kind = "none"``).
    Close it when done."""
    robot_cls = _robot_class(config)
    radio_cls = _radio_class(config)
    world = None
    if robot_cls.world_class:
        world = plugins.load_object(robot_cls.world_class).from_config(config)
        clock = WorldClock(world)
    else:
        clock = WallClock()
    robot = radio = None
    try:
        ctx = BuildContext(clock=clock, world=world, params=dict(config.robot.params))
        robot = make("robot", robot_cls, config=config, ctx=ctx)
        if radio_cls is not None:
            channel = None
            if radio_cls.USES_CHANNEL or "channel" in radio_cls.FROM_CONFIG_GIVES:
                channel = make_channel_model(
                    config.channel, base_dir=_base_dir(config), source=config.source or ""
                )
            ctx = dataclasses.replace(ctx, robot=robot, params=dict(config.radio.params), channel=channel)
            radio = make("radio", radio_cls, config=config, ctx=ctx)
    except BaseException:
        for part in (robot, world):
            if part is not None and hasattr(part, "close"):
                part.close()
        raise
    return Rig(robot=robot, radio=radio, clock=clock, world=world)


def split_spec(text: str) -> tuple[str, str | None]:
    """``NAME[:ARG]`` -> (the protocol's spec, its argument or None). A spec holding a colon of its own
    (``package.module:Name``, ``file.py:Name``) takes its argument after a second colon."""
    text = text.strip()
    head, sep, tail = text.partition(":")
    if not sep:
        return text, None
    if plugins.is_path_spec(text) or "." in head or "/" in head:  # module or file spec: NAME is "a:b"
        left, sep2, arg = text.partition(":")[2].partition(":")
        return f"{head}:{left}", (arg if sep2 else None)
    return head, tail


def make_split(text: str, *, base_dir: Path | str | None = None, where: str = "") -> Any:
    """The split protocol ``NAME[:ARG]`` names, built with its argument: a built-in (``random-tp``,
    ``holes``, ``spacing:CM``, ``line-out``, ``buffer:CM``), an installed plugin's, ``package.module:Name``
    or ``path/to/file.py:Name`` (each ``[:ARG]``). The class is checked to be a
    :class:`~opencsi.parts.split.SplitProtocol` before it is built."""
    spec, arg = split_spec(text)
    where = where or f"--split {text!r}"  # what names it in a message: the flag, or a caller's own
    cls = load_class("split", spec, base_dir=base_dir, where=where)
    try:
        protocol = make("split", cls, where=where, arg=arg)
    except PluginError as exc:
        cause = exc.__cause__
        if isinstance(cause, (TypeError, ValueError)) and not isinstance(cause, PluginError):
            raise PluginError(f"{where}: {cause}") from None  # the protocol's own words on its argument
        raise
    if not protocol.name:
        protocol.name = spec.rpartition(":")[2] or spec  # a plugin's short name, else its class name
    return protocol
