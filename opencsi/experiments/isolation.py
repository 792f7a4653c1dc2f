"""A split protocol plug-in, called where it can do no harm and checked at the seam.

A built-in protocol is called in this process. A user's (``my_split.py:Half``, ``package.module:Name``,
an entry point) is called in a worker of :func:`opencsi.core.sandbox.run_isolated`: its ``sys.exit``,
crash or hang is its failure, one line naming it. Whatever a protocol returns is checked before a
task is planned on it (:func:`check_splits`): a list of :class:`~opencsi.experiments.splits.Split`, each
of the map's own integer location ids, train and test not empty (disjointness is the ``Split``'s own
check), every learning rate finite and positive. Every failure is a :class:`SplitPluginError` naming
the protocol and what it did.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from opencsi.core.sandbox import limit_for, run_isolated
from opencsi.errors import OpenCSIError

__all__ = ["PLUGIN_PRELOAD", "SplitPluginError", "check_splits", "protocol_splits"]

#: what the experiments' plug-in workers need, imported once by the workers' server (the first
#: sandboxed call of a process starts it; :func:`opencsi.core.sandbox.run_isolated`)
PLUGIN_PRELOAD = (
    "opencsi.registry",
    "opencsi.experiments.splits",
    "opencsi.experiments.tasks",
    "opencsi.localization.train",
)


class SplitPluginError(OpenCSIError):
    """A split protocol that raised, exited, crashed, hung or returned something that is not splits."""


def _called(protocol: Any, label: str, locs: Any, scale: Any, sha: str) -> list[tuple[Any, Any]]:
    """``(split, lr)`` of every split the protocol returns, its exceptions as a SplitPluginError."""
    try:
        got = protocol.splits(locs, scale, sha=sha)
    except OpenCSIError:
        raise
    except Exception as exc:
        raise SplitPluginError(f"{label}: splits() raised {type(exc).__name__}: {exc}") from None
    if not isinstance(got, (list, tuple)):
        raise SplitPluginError(f"{label}: splits() returned {type(got).__name__}, not a list of Split")
    out = []
    for s in got:
        try:
            lr = protocol.lr(s)
        except Exception as exc:
            raise SplitPluginError(f"{label}: lr() raised {type(exc).__name__}: {exc}") from None
        out.append((s, lr))
    return out


def _in_worker(job: tuple[str, Any, Any, str, str]) -> list[tuple[Any, Any]]:
    """The worker's side: build the protocol from its spec and call it."""
    from opencsi.registry import make_split

    text, locs, scale, sha, label = job
    protocol = make_split(text)
    from opencsi.core.sandbox import plugin_starts

    plugin_starts()
    return _called(protocol, label, locs, scale, sha)


def check_splits(label: str, got: list[tuple[Any, Any]], locs: Any) -> None:
    """Raise :class:`SplitPluginError` unless every ``(split, lr)`` is a Split of the map's location ids
    (``locs.ids``), with train and test not empty, and a finite positive learning rate."""
    from opencsi.experiments.splits import Split

    names = set()
    for s, lr in got:
        if not isinstance(s, Split):
            raise SplitPluginError(f"{label}: splits() returned a {type(s).__name__}, not a Split")
        for part in ("train", "val", "test"):
            stray = np.setdiff1d(getattr(s, part), locs.ids)
            if stray.size:
                raise SplitPluginError(
                    f"{label}: split {s.name!r}: {part} holds {stray.size} id(s) that are not locations "
                    f"of the map, e.g. {int(stray[0])}"
                )
        if not (s.train.size and s.test.size):
            empty = "train" if not s.train.size else "test"
            raise SplitPluginError(f"{label}: split {s.name!r} has an empty {empty} set")
        if s.name in names:
            raise SplitPluginError(f"{label}: two splits are named {s.name!r}")
        names.add(s.name)
        if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not np.isfinite(lr) or lr <= 0:
            raise SplitPluginError(f"{label}: lr({s.name!r}) = {lr!r}, not a finite positive number")


def protocol_splits(
    protocol: Any,
    locs: Any,
    scale: Any,
    sha: str = "",
    *,
    spec: str | None = None,
    budget_s: float | None = None,
) -> list[tuple[Any, float]]:
    """The checked ``(split, lr)`` pairs of a protocol on a map. ``spec`` (``NAME[:ARG]``) is how the run
    named it: a plug-in's spec is called in a worker with the time limit of ``budget_s``
    (:func:`opencsi.core.sandbox.limit_for`); a built-in, or a protocol given without its spec, here."""
    from opencsi.core.sandbox import PluginFailure
    from opencsi.parts import plugins
    from opencsi.registry import split_spec

    label = f"split {protocol.label!r}"
    if spec is not None and not plugins.is_builtin("split", split_spec(spec)[0]):
        label = f"split plug-in {protocol.label!r} ({spec})"
        try:
            job = (spec, locs, scale, sha, label)
            got = run_isolated(
                _in_worker, job, label=label, limit_s=limit_for(budget_s), preload=PLUGIN_PRELOAD
            )
        except PluginFailure as exc:
            raise SplitPluginError(str(exc)) from None
    else:
        got = _called(protocol, label, locs, scale, sha)
    if type(protocol).__module__ != "opencsi.experiments.splits":  # the built-ins are tested as they are
        check_splits(label, got, locs)
    return [(s, float(lr)) for s, lr in got]
