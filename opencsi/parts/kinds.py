"""The part-name tables: every kind of part that plugs in, its entry-point group and its built-ins.

Pure data, imported by :mod:`opencsi.parts.plugins` (which resolves specs against it) and by the config
parser (which decides from it which tables take extra keys, and which declared schema a built-in's keys
follow) without importing any backend. :mod:`opencsi.registry` builds the parts.

A built-in is ``name -> "module:Name"``, imported only when chosen. ``params`` names, for the built-ins
whose keyword parameters are declared as a :class:`~opencsi.config.schema.Table`, where that declaration
lives (a module of the config layer, so reading a config never imports the part itself).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from urllib.parse import urlsplit


@dataclasses.dataclass(frozen=True)
class PartTable:
    """One kind of part: its name, entry-point group, built-ins and what a part of it is (for messages)."""

    name: str
    group: str
    builtins: Mapping[str, str]
    what: str
    #: built-in name -> ``"module:Name"`` of its declared parameters (a config-layer Table dataclass)
    params: Mapping[str, str] = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    #: the seam's base class (``"module:Name"``, imported only when a spec is checked): a subclass is a
    #: part of this kind
    base: str = ""
    #: the methods a class that is not a subclass of ``base`` must have: name -> the positional
    #: parameters it is called with (after ``self``); ``None``: only subclasses of ``base`` serve
    methods: Mapping[str, tuple[str, ...]] | None = None
    #: keyword parameters the constructor must take (after ``self``), the project's own (``room``)
    init_takes: tuple[str, ...] = ()


def _table(
    name: str,
    builtins: dict[str, str],
    what: str,
    params: dict[str, str] | None = None,
    *,
    base: str = "",
    methods: dict[str, tuple[str, ...]] | None = None,
    init_takes: tuple[str, ...] = (),
) -> PartTable:
    return PartTable(
        name,
        f"opencsi.{name}s",
        MappingProxyType(builtins),
        what,
        MappingProxyType(params or {}),
        base,
        None if methods is None else MappingProxyType(methods),
        init_takes,
    )


#: kind name -> its table, in the order the docs list them
TABLES: Mapping[str, PartTable] = MappingProxyType(
    {
        "robot": _table(
            "robot",
            {
                "pybullet": "opencsi.twin.robot:PyBulletRobot",
                "ideal": "opencsi.twin.ideal:IdealRobot",
                "thymio": "opencsi.hardware.thymio:ThymioRobot",
            },
            "an opencsi.parts.rig.Robot subclass",
            base="opencsi.parts.rig:Robot",
        ),
        "radio": _table(
            "radio",
            {"sim": "opencsi.twin.radio:SimRadio", "srsue": "opencsi.hardware.srsue:SrsueRadio", "none": ""},
            "an opencsi.parts.rig.Radio subclass",
            base="opencsi.parts.rig:Radio",
        ),
        "follower": _table(
            "follower",
            {
                "pid": "opencsi.acquisition.follower:PidFollower",
                "original": "opencsi.acquisition.original:OriginalFollower",
            },
            "a class with reset(calibration) and step(reading) -> (left, right)",
            methods={"reset": ("calibration",), "step": ("reading",)},
        ),
        # the order is the order of method lists (CLI, reports, leaderboards)
        "localizer": _table(
            "localizer",
            {
                "centroid": "opencsi.localization.methods:Centroid",
                "random-input": "opencsi.localization.methods:RandomInput",
                "paper-cnn": "opencsi.localization.methods:PaperCNN",
                "knn": "opencsi.localization.methods:KNN",
                "inv-cnn": "opencsi.localization.methods:InvCNN",
                "inv-mlp": "opencsi.localization.methods:InvMLP",
                "large-scale": "opencsi.localization.methods:LargeScale",
                "gated-knn": "opencsi.localization.methods:GatedKNNLocalizer",
                "knn-cnn": "opencsi.localization.methods:KnnCNN",
                "horus": "opencsi.localization.literature:Horus",
                "confi": "opencsi.localization.literature:ConFi",
                "deepfi": "opencsi.localization.literature:DeepFi",
                "wknn": "opencsi.localization.literature:WeightedKNN",
                "gp": "opencsi.localization.literature:GaussianProcess",
            },
            "a class with fit(train, validation) and predict(features) -> [N, 2] metres",
            methods={"fit": ("train", "validation"), "predict": ("features",)},
        ),
        "channel": _table(
            "channel",
            {
                "image-source": "opencsi.twin.channel.model:ImageSourceModel",
                "sionna-rt": "opencsi.twin.channel.sionna_rt:SionnaRtModel",
            },
            "a channel model class: Name(room=..., channel=..., **params) with "
            "frequency_response(positions_m, f_offset_hz, times_s=None)",
            {
                "image-source": "opencsi.config.channels:ImageSourceParams",
                "sionna-rt": "opencsi.config.channels:SionnaRtParams",
            },
            methods={"frequency_response": ("positions_m", "f_offset_hz")},
            init_takes=("room", "channel"),
        ),
        # the order is the order of `opencsi experiment`'s list
        "split": _table(
            "split",
            {
                "random-tp": "opencsi.experiments.splits:RandomTP",
                "holes": "opencsi.experiments.splits:Holes",
                "spacing": "opencsi.experiments.splits:Spacing",
                "line-out": "opencsi.experiments.splits:LineOut",
                "buffer": "opencsi.experiments.splits:Buffer",
            },
            "an opencsi.parts.split.SplitProtocol subclass: splits(locations, scale, sha) -> [Split]",
            base="opencsi.parts.split:SplitProtocol",
        ),
    }
)

#: URL scheme -> built-in robot; ``sim://`` picks a twin by its host part (:data:`SIM_ROBOTS`). A scheme
#: not here names a robot (an installed plugin's, or one given to :func:`opencsi.parts.plugins.register`).
SCHEMES: Mapping[str, str] = MappingProxyType(
    {"serial": "thymio", "socket": "thymio", "loop": "thymio", "rfc2217": "thymio"}
)
#: ``sim://`` (PyBullet) and ``sim://ideal`` (kinematic)
SIM_ROBOTS: Mapping[str, str] = MappingProxyType({"": "pybullet", "pybullet": "pybullet", "ideal": "ideal"})


def is_builtin(kind_name: str, spec: str) -> bool:
    """Whether ``spec`` is one of the kind's built-in short names."""
    return spec in TABLES[kind_name].builtins


def robot_is_plugin(kind: str, url: str) -> bool:
    """Whether a ``[robot]`` table names a robot that is not built in (its extra keys are parameters)."""
    if kind:
        return not is_builtin("robot", kind)
    scheme = urlsplit(url).scheme
    return scheme not in SCHEMES and scheme != "sim"
