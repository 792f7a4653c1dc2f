"""The split seam: a protocol that divides a map's locations into train, validation and test splits.

The built-in protocols (the paper's random TP, holes and spacing; line-out and buffer) and the
:class:`~opencsi.experiments.splits.Split` value they return live in :mod:`opencsi.experiments.splits`;
this module is only the protocol, so the registry can check a plugin's class without importing the
experiments.
"""

from __future__ import annotations

import abc
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from opencsi.core.atomic import atomic_write_json
from opencsi.parts.declaration import Declaration

#: the learning rate of the paper's networks on a split its protocol says nothing about: the paper's
#: random TP's (docs/reference.md §1.4)
SPLIT_DEFAULT_LR = 1e-2


class SplitProtocol(abc.ABC):
    """The split seam: a way of dividing a map's locations into train, validation and test.

    What it must do: :meth:`splits` returns the :class:`~opencsi.experiments.splits.Split` s of a map
    (one per disposition or group), location-disjoint, the same every time for the same map and scale
    (draw only from ``numpy.random.default_rng`` seeded by the disposition). Units: the positions of
    :class:`~opencsi.parts.locations.Locations`, metres.
    Who calls it: ``opencsi experiment NAME[:ARG]`` and ``opencsi benchmark --split NAME[:ARG]`` (through
    :func:`opencsi.registry.make_split`), once per map. Its checker: :func:`opencsi.testing.check_split`.

    A protocol is named like every part (a built-in short name, ``package.module:Name``,
    ``path/to/file.py:Name``, an entry point of the group ``opencsi.splits``); the text after the colon of
    ``NAME:ARG`` is its constructor's one argument (``spacing:50``: 50 cm). ``scale`` is the run's
    :class:`~opencsi.experiments.runner.Scale` (dispositions, seeds, snapshots, ...), for a protocol that
    sizes itself by it.
    """

    #: the protocol's name in results and reports (a plugin: its class name unless it sets one)
    name: ClassVar[str] = ""
    #: what ``NAME:ARG`` takes after the colon, for help and errors (``"a distance in cm"``); None: no
    #: argument. A benchmark cell is one value of it, so ``opencsi benchmark`` asks for it
    takes_arg: ClassVar[str | None] = None

    def __init__(self, arg: str | None = None) -> None:
        if arg is not None:
            raise ValueError(f"split {self.name!r} takes no value (got {arg!r})")
        self.arg = arg

    @property
    def label(self) -> str:
        """``NAME`` or ``NAME:ARG``, as the command line names it (leaderboard columns)."""
        return self.name if self.arg is None else f"{self.name}:{self.arg}"

    @abc.abstractmethod
    def splits(self, locs: Any, scale: Any, sha: str = "") -> list[Any]:
        """The splits of a map (empty, with a logged warning, when the map does not fit)."""

    def lr(self, split: Any) -> float:
        """The learning rate the paper's networks train with on ``split``: the paper's random TP's."""
        return SPLIT_DEFAULT_LR

    def seeds(self, scale: Any) -> int:
        """How many seeds a trained method runs on each split at ``scale``."""
        return int(scale.seeds)


def _location_ids(name: str, part: str, ids: Any) -> np.ndarray:
    """``ids`` as int64 location ids, or a ValueError for values that are not whole numbers (a float
    id such as 3.5 would otherwise be cut to 3 and name another location)."""
    a = np.asarray(ids)
    if a.size and a.dtype.kind not in "iu":
        whole = a.dtype.kind == "f" and bool(np.all(np.isfinite(a) & (a == np.round(a))))
        if not whole:
            raise ValueError(f"split {name}: {part} holds {a.dtype} values that are not location ids")
    return a.astype(np.int64).reshape(-1)


@dataclass(frozen=True)
class Split:
    """One split of a map's locations.

    Attributes:
        experiment: random-tp | holes | spacing | line-out | buffer.
        name: unique within the experiment, e.g. ``spacing-0.05m-d1``.
        group: the value the experiment varies (``"all"``, ``"hole-0"``, ``"0.05"``, ``"line-3"``, ...).
        disposition: index of the disposition within the group.
        params: what built it (JSON-serialisable).
        train, val, test: int64 location ids, sorted.
        features_sha256: the features file the ids refer to.
    """

    experiment: str
    name: str
    group: str
    disposition: int
    params: dict[str, Any]
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray
    features_sha256: str = ""
    hash: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for k in ("train", "val", "test"):
            object.__setattr__(self, k, np.sort(_location_ids(self.name, k, getattr(self, k))))
        if (
            np.intersect1d(self.train, self.test).size
            or np.intersect1d(self.train, self.val).size
            or np.intersect1d(self.val, self.test).size
        ):
            raise ValueError(f"split {self.name}: train, validation and test share locations")
        object.__setattr__(self, "hash", self.content_hash())

    def _content(self) -> dict[str, Any]:
        """Everything the hash covers: the split's identity and its location ids."""
        return {
            "experiment": self.experiment,
            "name": self.name,
            "group": self.group,
            "disposition": self.disposition,
            "params": self.params,
            "train": self.train.tolist(),
            "val": self.val.tolist(),
            "test": self.test.tolist(),
            "features_sha256": self.features_sha256,
        }

    def content_hash(self) -> str:
        """First 16 hex digits of SHA-256 over the canonical JSON of everything but the hash."""
        blob = json.dumps(self._content(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def to_json(self) -> dict[str, Any]:
        return {**self._content(), "hash": self.hash}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Split:
        s = cls(
            experiment=d["experiment"],
            name=d["name"],
            group=d["group"],
            disposition=int(d["disposition"]),
            params=d["params"],
            train=np.asarray(d["train"]),
            val=np.asarray(d["val"]),
            test=np.asarray(d["test"]),
            features_sha256=d.get("features_sha256", ""),
        )
        if d.get("hash") and d["hash"] != s.hash:
            raise ValueError(f"split {s.name}: stored hash {d['hash']} does not match its content ({s.hash})")
        return s

    def save(self, directory: str | os.PathLike) -> Path:
        p = Path(directory) / f"{self.name}.json"
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(p, self.to_json(), indent=None)
        return p

    @classmethod
    def load(cls, path: str | os.PathLike) -> Split:
        return cls.from_json(json.loads(Path(path).read_text()))

    def rows(self, location_id: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Snapshot row indices (int64) of train, validation and test in a feature set's ``location_id``."""
        loc = np.asarray(location_id)
        return tuple(np.flatnonzero(np.isin(loc, s)) for s in (self.train, self.val, self.test))


#: the split kind: chosen by ``opencsi experiment NAME[:ARG]`` and ``--split``, entry-point group
#: ``opencsi.splits``; the built-ins' order is the order of ``opencsi experiment``'s list
KIND = Declaration(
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
    checker="opencsi.testing.split:check_split",
    given=("arg",),
)
