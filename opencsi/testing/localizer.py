"""``check_localizer``: the localizer contract of :mod:`opencsi.localization.seam`, exercised on a small
synthetic radio map (:func:`opencsi.localization.synthetic.synthetic_feature_set`).

::

    from opencsi.testing import check_localizer
    check_localizer("my_localizer.py:MyLocalizer")      # a spec, a class or a built instance
"""

from __future__ import annotations

from typing import Any

import numpy as np

from opencsi.errors import OpenCSIError
from opencsi.localization.seam import check_predictions, run_localizer
from opencsi.parts.localizer import LocalizerError, Snapshots, TrainConfig
from opencsi.registry import make, make_localizer
from opencsi.testing import ContractError, door


def _small_map(seed: int):
    from opencsi.localization.synthetic import synthetic_feature_set

    return synthetic_feature_set(n_lines=3, n_points=30, step_m=0.02, snapshots=4, seed=seed)


def _split(fs, seed: int):

    locs = fs.locations()
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(locs))
    n_test = max(2, len(locs) // 10)
    test_ids, val_ids, train_ids = (
        locs.ids[order[:n_test]],
        locs.ids[order[n_test : 2 * n_test]],
        locs.ids[order[2 * n_test :]],
    )
    rows = [np.flatnonzero(np.isin(fs.location_id, ids)) for ids in (train_ids, val_ids, test_ids)]
    tr, va = Snapshots.of(fs, rows[0]), Snapshots.of(fs, rows[1])
    te = Snapshots.of(fs, rows[2], labelled=False)
    return tr, va, te, fs.position_m[rows[2]]


def check_localizer(
    localizer: Any,
    *,
    params: dict[str, Any] | None = None,
    seed: int = 0,
    train: Any = None,
    budget_s: float | None = 120.0,
    name: str | None = None,
) -> dict[str, Any]:
    """Check a localizer against the seam's contract; raise :class:`ContractError` naming what broke.

    Args:
        localizer: a spec (``"knn"``, ``"pkg.mod:Name"``, ``"file.py:Name"``), a class, or a factory; a
            built instance is checked as given (it is fitted twice).
        params: constructor parameters (checked against its signature, as a run does).
        train: the :class:`~opencsi.localization.train.TrainConfig` handed to a localizer that takes one
            (default: 3 epochs, so a network's check takes seconds).
        budget_s: fit + predict must finish within this (``None``: no limit).

    Checks: it builds from its parameters; ``fit(train, validation)`` accepts snapshots with positions;
    ``predict`` on snapshots without positions returns float ``[N, 2]``, finite, for N of the query and
    for a single snapshot; it does not write into the arrays it is given; a localizer that declares
    ``deterministic = True`` gives the same predictions after a second fit. Returns what it measured
    (``median_error_m`` on the small map, ``fit_s``, ``predict_s``).
    """
    cfg = train or TrainConfig(lr=1e-3, batch_size=64, max_epochs=3, patience=2)
    label = name or (localizer if isinstance(localizer, str) else getattr(localizer, "__name__", None))
    label = label or type(localizer).__name__

    def build() -> Any:
        def make_one(spec: str | type) -> Any:
            if isinstance(spec, str):
                return make_localizer(spec, params, seed=seed, train=cfg, name=label)
            return make("localizer", spec, params, where=f"localizer.{label}", seed=seed, train=cfg)

        return door.build("localizer", "check_localizer", localizer, make_one)

    loc = build()
    fs = _small_map(seed)
    tr, va, te, true_m = _split(fs, seed)
    out = _check_fit_predict(loc, label, tr, va, te, budget_s)
    _check_single(loc, label, te)
    if getattr(loc, "deterministic", False):
        again = run_localizer(build() if isinstance(localizer, str | type) else loc, label, tr, va, te)
        if not np.allclose(again.pred_m, out.pred_m):
            raise ContractError(
                f"localizer {label!r}: declares deterministic = True but a second fit predicts "
                f"differently (max {np.abs(again.pred_m - out.pred_m).max():.3g} m)"
            )
    err = np.linalg.norm(out.pred_m - true_m, axis=1)
    return {"median_error_m": float(np.median(err)), "fit_s": out.fit_s, "predict_s": out.predict_s}


def _check_fit_predict(loc: Any, label: str, tr: Any, va: Any, te: Any, budget_s: float | None) -> Any:
    """Fit and predict within the budget (the seam's own checks of the output), writing into nothing."""
    given = (tr.features, tr.position_m, va.features, te.features)
    copies = [a.copy() for a in given]
    try:
        out = run_localizer(loc, label, tr, va, te, budget_s=budget_s)
    except OpenCSIError as exc:
        raise ContractError(f"localizer {label!r}: {exc}") from exc
    names = ("training features", "training positions", "validation features", "query features")
    for a, b, what in zip(copies, given, names, strict=True):
        if not np.array_equal(a, b):
            raise ContractError(f"localizer {label!r}: fit/predict wrote into the {what} it was given")
    return out


def _check_single(loc: Any, label: str, te: Any) -> None:
    """A query of one snapshot gives one finite position."""
    one = Snapshots(te.features[:1], te.location_id[:1], te.snapshot_id[:1])
    try:
        p1 = loc.predict(one)
    except Exception as exc:
        raise ContractError(f"localizer {label!r}: predict of a single snapshot raised {exc!r}") from exc
    try:
        check_predictions(label, p1, 1)
    except LocalizerError as exc:
        raise ContractError(f"localizer {label!r}: a single snapshot: {exc}") from exc
