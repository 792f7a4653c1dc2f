"""Running a localizer: how a method is named on the command line and run with a time budget.

The interface itself is :mod:`opencsi.parts.localizer` (its declaration, :class:`Snapshots` and
:class:`~opencsi.parts.localizer.TrainConfig`). A localizer is any class with

- ``fit(train, validation)``: learn from two :class:`Snapshots` with positions (``validation`` is for
  early stopping and picking hyper-parameters; it holds locations that are in neither train nor test);
- ``predict(features) -> [N, 2]``: positions in metres (float, finite) of the :class:`Snapshots` it is
  given, which carry no positions.

Optional: ``deterministic = True`` (a class attribute: the same answer for every seed, so a run fits it
once per split), ``chosen_`` (dict: the hyper-parameters it picked) and ``history_`` (dict: a network's
training history) are recorded with the result; ``checkpoint()`` returning ``(torch module, config)``
saves a network beside it. Its constructor's keyword parameters come from ``--model-param NAME.key=value``
or a ``[localizer.NAME]`` table; two are supplied by the project when the constructor takes them:
``seed`` (int, the task's seed) and ``train`` (a :class:`~opencsi.localization.train.TrainConfig` with the
experiment's learning rate, epochs, patience and device).

A localizer is named like every part (:mod:`opencsi.parts.plugins`): a built-in short name (``paper-cnn``), an
installed plugin (entry-point group ``opencsi.localizers``), ``package.module:Name`` or
``path/to/file.py:Name``; :func:`opencsi.registry.make_localizer` builds it, as every part is built.
:func:`run_localizer` fits and predicts with a time budget and checks the output;
a localizer that breaks the contract raises :class:`LocalizerError` naming it.
"""

from __future__ import annotations

import signal
import threading
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core.door import loads_toml, read_text
from opencsi.errors import OpenCSIError
from opencsi.parts import plugins
from opencsi.parts.localizer import LocalizerError, Snapshots


def resolve_spec(spec: str, base_dir: Path | str | None = None) -> str:
    """A spec that loads the same object from any working directory and in a fresh process: a file spec
    with its path made absolute (a sweep's spawned workers load it again from the spec)."""
    if not plugins.is_path_spec(spec) or plugins.target_of("localizer", spec) != spec:
        return spec
    file, _, attr = spec.rpartition(":")
    p = Path(file)
    if not p.is_absolute():
        cands = [*([Path(base_dir) / p] if base_dir else []), Path.cwd() / p]
        p = next((c for c in cands if c.is_file()), cands[-1])
    return f"{p.resolve()}:{attr}"


class _OverBudget(BaseException):
    """Raised inside fit/predict by the budget alarm (a BaseException: a localizer's ``except Exception``
    does not swallow it)."""


def check_predictions(name: str, pred: Any, n: int) -> np.ndarray:
    """``pred`` as float64 ``[n, 2]`` or a :class:`LocalizerError` naming the method and what is wrong."""
    try:
        a = np.asarray(pred, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LocalizerError(
            f"method {name!r}: predict returned {type(pred).__name__}, not numbers ({exc})"
        ) from None
    if a.shape != (n, 2):
        raise LocalizerError(
            f"method {name!r}: predict returned shape {a.shape}, expected ({n}, 2) positions in metres"
        )
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        raise LocalizerError(
            f"method {name!r}: predict returned {int(bad.sum())} of {n} rows with NaN or inf "
            f"(first at row {int(np.flatnonzero(bad)[0])})"
        )
    return a


@dataclass
class Fitted:
    """What :func:`run_localizer` returns: predictions float64 ``[N, 2]`` m, the localizer, and times."""

    pred_m: np.ndarray
    localizer: Any
    fit_s: float
    predict_s: float


def run_localizer(
    loc: Any,
    name: str,
    train: Snapshots,
    validation: Snapshots,
    query: Snapshots,
    budget_s: float | None = None,
) -> Fitted:
    """Fit on ``train``/``validation`` and predict ``query`` (positions stripped), within ``budget_s``
    seconds of wall time for both together (``None``: no budget).

    In the main thread the budget is an alarm that stops the method when it runs out; elsewhere (a
    thread) it is checked when the method returns. Raises :class:`LocalizerError` naming the method for
    an overrun, a wrong shape, NaN or inf.
    """
    query = Snapshots(query.features, query.location_id, query.snapshot_id, None, query.meta)
    alarm = budget_s is not None and threading.current_thread() is threading.main_thread()
    old = None
    if alarm:

        def _ring(signum, frame):  # pragma: no cover - timing
            raise _OverBudget

        old = signal.signal(signal.SIGALRM, _ring)
        signal.setitimer(signal.ITIMER_REAL, max(float(budget_s), 1e-3))
    t0 = time.perf_counter()
    stage = "fit"
    try:
        loc.fit(train, validation)
        t1 = time.perf_counter()
        stage = "predict"
        pred = loc.predict(query)
        t2 = time.perf_counter()
    except _OverBudget:
        raise LocalizerError(
            f"method {name!r}: over its time budget of {budget_s:g} s (stopped in {stage} after "
            f"{time.perf_counter() - t0:.1f} s)"
        ) from None
    except OpenCSIError:
        raise
    except Exception as exc:
        raise LocalizerError(f"method {name!r}: {stage} raised {type(exc).__name__}: {exc}") from exc
    finally:
        if alarm:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, old)
    if budget_s is not None and t2 - t0 > budget_s:
        raise LocalizerError(
            f"method {name!r}: fit + predict took {t2 - t0:.1f} s, over its time budget of {budget_s:g} s"
        )
    return Fitted(check_predictions(name, pred, len(query)), loc, t1 - t0, t2 - t1)


# ------------------------------------------------------------------------------ choosing methods


@dataclass(frozen=True)
class MethodChoice:
    """One method of a run: the ``name`` its results go under, its ``spec`` and its ``params``."""

    name: str
    spec: str
    params: Mapping[str, Any] = field(default_factory=dict)


def parse_method(text: str, base_dir: Path | str | None = None) -> tuple[str, str]:
    """``NAME=SPEC`` or ``SPEC`` -> (name, spec with a file path made absolute). Without ``NAME=`` a
    ``module:Name`` or ``file.py:Name`` spec is named by its ``Name``, a short name by itself."""
    name, sep, spec = text.partition("=")
    if not sep:
        spec = text
        name = text.rpartition(":")[2] if ":" in text else text
    name, spec = name.strip(), spec.strip()
    if not name or not spec:
        raise plugins.PluginError(f"--model {text!r}: expected NAME=SPEC or SPEC")
    return name, resolve_spec(spec, base_dir)


def parse_param(text: str) -> tuple[str, str, Any]:
    """``NAME.key=value`` -> (name, key, value); the value is read as a TOML value (``3``, ``1e-3``,
    ``true``, ``[1, 3]``, ``"x"``) and taken as a plain string when it is not one."""

    left, sep, raw = text.partition("=")
    name, dot, key = left.strip().rpartition(".")
    if not sep or not dot or not name or not key:
        raise plugins.PluginError(
            f"--model-param {text!r}: expected NAME.key=value (e.g. knn.k_candidates=[1,3])"
        )
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return name, key, value


def localizer_tables(path: str | Path) -> dict[str, MethodChoice]:
    """The ``[localizer.NAME]`` tables of a TOML file: ``kind`` (optional) is the spec (default
    ``NAME``; a relative file path is taken from the file's folder), every other key a parameter."""
    path = Path(path)
    raw = loads_toml(read_text(path, "localizer table file"), path)
    tables = raw.get("localizer", {})
    if not isinstance(tables, dict):
        raise plugins.PluginError(f"{path}: localizer: expected tables [localizer.NAME]")
    out = {}
    for name, t in tables.items():
        if not isinstance(t, dict):
            raise plugins.PluginError(f"{path}: localizer.{name}: expected a table")
        params = {k: v for k, v in t.items() if k != "kind"}
        spec = resolve_spec(str(t.get("kind", name)), path.resolve().parent)
        out[name] = MethodChoice(name, spec, params)
    return out


def choose_methods(
    models: list[str] | tuple[str, ...],
    params: list[str] | tuple[str, ...] = (),
    config: str | Path | None = None,
) -> list[MethodChoice]:
    """The methods of a run from ``--model`` values, ``--model-param`` values and a ``[localizer.NAME]``
    config file; each spec is loaded and its parameters checked now, before anything runs."""
    tables = localizer_tables(config) if config else {}
    chosen: dict[str, MethodChoice] = {}
    for text in models:
        name, spec = parse_method(text)
        if name in tables and "=" not in text:
            chosen[name] = tables[name]
            continue
        if name in chosen and chosen[name].spec != spec:
            raise plugins.PluginError(
                f"--model {text!r}: the name {name!r} is taken by {chosen[name].spec!r}"
            )
        chosen[name] = MethodChoice(name, spec, dict(tables[name].params) if name in tables else {})
    for text in params:
        name, key, value = parse_param(text)
        if name not in chosen:
            raise plugins.PluginError(
                f"--model-param {text!r}: no method named {name!r} in this run ({', '.join(chosen)})"
            )
        chosen[name] = MethodChoice(name, chosen[name].spec, {**chosen[name].params, key: value})
    for c in chosen.values():
        check_method(c)
    return list(chosen.values())


def is_deterministic(spec: str) -> bool:
    """Whether a localizer says it gives the same answer for every seed (class attribute
    ``deterministic = True``): a run then trains it once per split, not once per seed."""
    return bool(getattr(plugins.load_class("localizer", spec), "deterministic", False))


def check_method(choice: MethodChoice) -> None:
    """Load a method's spec and check its parameters against its constructor (builds nothing)."""
    cls = plugins.load_class("localizer", choice.spec, where=f"method {choice.name}")
    given = plugins.kind("localizer").given
    plugins.check_params(cls, dict(choice.params), where=f"localizer.{choice.name}", reserved=given)
