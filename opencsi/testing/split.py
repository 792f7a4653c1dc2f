"""``check_split``: the split seam of :mod:`opencsi.parts.split`, exercised on two small maps (a grid of
lines at 1 cm and one at 5 cm, :func:`opencsi.localization.synthetic.synthetic_feature_set`).

::

    from opencsi.testing import check_split
    check_split("my_split.py:HalfRoom")      # a spec (NAME[:ARG]), a class or a built protocol
"""

from __future__ import annotations

from typing import Any

import numpy as np

from opencsi.experiments.isolation import SplitPluginError, check_splits
from opencsi.parts.split import Split
from opencsi.registry import make, make_split
from opencsi.testing import ContractError, door


def _maps() -> list[tuple[str, Any]]:
    from opencsi.localization.synthetic import synthetic_feature_set

    return [
        (
            f"{n_lines} lines x {n_points} stops at {step_m * 100:g} cm",
            synthetic_feature_set(
                n_lines=n_lines, n_points=n_points, step_m=step_m, snapshots=1, seed=0
            ).locations(),
        )
        for n_lines, n_points, step_m in ((5, 120, 0.01), (4, 30, 0.05))
    ]


def _build(split: str | type) -> Any:
    """A protocol from a spec (``NAME[:ARG]``) or a class (built with no argument)."""
    if isinstance(split, str):
        return make_split(split, where="check_split")
    return make("split", split, where="check_split")


def _protocol(split: Any) -> Any:
    return door.build("split", "check_split", split, _build)


def _rebuilt(split: Any, protocol: Any) -> Any:
    """A second protocol built the way the first was (a built one: its class with its argument)."""
    if isinstance(split, str | type):
        return _protocol(split)
    rebuilt = type(protocol)() if protocol.arg is None else type(protocol)(protocol.arg)
    if getattr(protocol, "name", "") and not type(protocol).name:
        rebuilt.name = protocol.name
    return rebuilt


def check_split(split: Any, *, scale: str = "smoke") -> dict[str, Any]:
    """Check a split protocol against the seam's contract; raise :class:`ContractError` naming what broke.

    On each small map, at ``scale`` (:data:`opencsi.experiments.runner.SCALES`), the protocol's splits must
    be :class:`~opencsi.experiments.splits.Split` s with non-empty train and test sets of the map's own
    location ids, disjoint (train, validation and test never share a location: the split is by location,
    never by snapshot), uniquely named, each with a finite positive learning rate; a second call and a
    freshly built protocol must give the same splits (same hashes: the splits depend only on the map, the
    scale and their dispositions, never on global random state), and a hash must survive a JSON round trip.
    Returns what it saw per map (split names and test counts).
    """
    from opencsi.experiments.runner import SCALES  # the experiments layer: only when a split is checked

    protocol = _protocol(split)
    label = getattr(protocol, "label", repr(protocol))
    sc = SCALES[scale]
    seen: dict[str, Any] = {}
    for what, locs in _maps():
        got = protocol.splits(locs, sc, sha="check")
        if not isinstance(got, list) or not all(isinstance(s, Split) for s in got):
            raise ContractError(
                f"check_split({label}): splits() on {what} returned {type(got).__name__}, "
                "not a list of opencsi.parts.split.Split"
            )
        if got:
            _check_splits(protocol, label, what, locs, got)
            _check_reproducible(split, protocol, label, what, locs, sc, got)
        seen[what] = [(s.name, int(s.test.size)) for s in got]
    if not any(seen.values()):
        raise ContractError(f"check_split({label}): no split on either small map ({', '.join(seen)})")
    return seen


def _check_splits(protocol: Any, label: str, what: str, locs: Any, got: list[Split]) -> None:
    """What the run checks at the seam (:func:`opencsi.experiments.isolation.check_splits`: the map's own
    ids, non-empty train and test, unique names, a positive lr), and a hash stable in a JSON round trip."""
    try:
        check_splits(f"check_split({label}) on {what}", [(s, protocol.lr(s)) for s in got], locs)
    except SplitPluginError as exc:
        raise ContractError(str(exc)) from None
    for s in got:
        if Split.from_json(s.to_json()).hash != s.hash:
            raise ContractError(f"check_split({label}): split {s.name}'s hash changes in a JSON round trip")


def _check_reproducible(
    split: Any, protocol: Any, label: str, what: str, locs: Any, sc: Any, got: list[Split]
) -> None:
    """A second call (after numpy's global state moved) and a fresh protocol give the same hashes."""
    state = np.random.get_state()  # noqa: NPY002 - the legacy global state is what is tested
    np.random.seed(12345)  # noqa: NPY002
    try:
        again = protocol.splits(locs, sc, sha="check")
    finally:
        np.random.set_state(state)  # noqa: NPY002
    fresh = _rebuilt(split, protocol).splits(locs, sc, sha="check")
    for other, how in ((again, "a second call"), (fresh, "a freshly built protocol")):
        if [s.hash for s in other] != [s.hash for s in got]:
            raise ContractError(
                f"check_split({label}): {how} on {what} gives other splits (hashes "
                f"{[s.hash for s in other]} != {[s.hash for s in got]}): draw only from "
                "generators seeded by the disposition"
            )
