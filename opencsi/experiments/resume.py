"""Resuming a sweep from its saved result files, none of which can stop it.

Each task of an experiment or a benchmark leaves one JSON result (written crash-safely,
:mod:`opencsi.core.atomic`). On a resume every saved result is read back and checked against its task
(:func:`check_result`: an object of the result schema, for this task, with finite errors); one that is
unreadable, empty, torn or of another schema (a file damaged by hand, a disk that failed, a version that
wrote another layout) is set aside as ``<name>.unreadable``, all of them named in one warning, and their
tasks run again. A report from the saved results alone names the tasks that have none.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from opencsi.core.atomic import UnreadableFile, read_json, set_aside

log = logging.getLogger(__name__)

#: keys every task result holds (:func:`opencsi.experiments.tasks.run_task`), and the per-location lists
#: of its ``test`` table, one entry per test location
RESULT_KEYS = ("task_id", "experiment", "split", "split_hash", "method", "seed", "features_sha256", "test")
TEST_KEYS = ("location_id", "true_m", "pred_mean_m", "error_m")


@dataclass
class Saved:
    """What a resume found: the results it keeps, the tasks still to run, the files it set aside and the
    tasks that have no result (when nothing is run: a report from the saved results)."""

    results: list[dict[str, Any]] = field(default_factory=list)
    todo: list[dict[str, Any]] = field(default_factory=list)
    set_aside: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)


def check_result(value: dict[str, Any], task: dict[str, Any], extra: Sequence[str] = ()) -> None:
    """Raise :class:`UnreadableFile` (the reason, without the path) unless ``value`` is ``task``'s result:
    the result keys (and ``extra``), the task's id, method and seed, and a ``test`` table of equal-length
    lists, its errors finite and not negative."""
    missing = [k for k in (*RESULT_KEYS, *extra) if k not in value]
    if missing:
        raise UnreadableFile(f"not a task result (no {', '.join(repr(k) for k in missing)})")
    for key in ("task_id", "method", "seed"):
        if value[key] != task.get(key):
            raise UnreadableFile(
                f"the result of another task ({key} {value[key]!r}, expected {task.get(key)!r})"
            )
    test = value["test"]
    if not isinstance(test, dict) or any(not isinstance(test.get(k), list) for k in TEST_KEYS):
        raise UnreadableFile(f"'test' is not a table of {', '.join(TEST_KEYS)}")
    lengths = {len(test[k]) for k in TEST_KEYS}
    if len(lengths) != 1 or not lengths.pop():
        raise UnreadableFile("'test' lists are empty or of unequal lengths")
    errors = test["error_m"]
    if not all(isinstance(e, (int, float)) and math.isfinite(e) and e >= 0 for e in errors):
        raise UnreadableFile("'test.error_m' holds a value that is not a finite distance")


def load_saved(
    tasks: Sequence[dict[str, Any]],
    path_of: Callable[[dict[str, Any]], Path],
    *,
    resume: bool = True,
    run: bool = True,
    extra: Sequence[str] = (),
) -> Saved:
    """Split ``tasks`` into saved results and tasks to run. ``resume=False`` runs every task; ``run=False``
    (a report from the saved results) runs none and lists in ``missing`` the tasks without a result. A
    damaged result is set aside (:func:`opencsi.core.atomic.set_aside`) and its task run again (or
    listed missing); one warning names every file set aside and why."""
    saved = Saved()
    notes = []
    for t in tasks:
        p = path_of(t)
        value = None
        if resume and p.exists():
            try:
                value = read_json(p, "result")
                check_result(value, t, extra)
            except UnreadableFile as exc:
                reason = str(exc).removeprefix(f"{p}: ")
                moved = set_aside(p)
                saved.set_aside.append(str(moved))
                notes.append(f"{p.name} ({reason})")
                value = None
        if value is not None:
            saved.results.append(value)
        elif run:
            saved.todo.append(t)
        else:
            saved.missing.append(t["task_id"])
    if notes:
        again = "run again" if run else "missing from this report"
        log.warning(
            "set aside %d unreadable result file(s) as <name>.unreadable, their tasks %s: %s",
            len(notes),
            again,
            "; ".join(notes),
        )
    if saved.missing:
        shown = ", ".join(saved.missing[:10]) + (" ..." if len(saved.missing) > 10 else "")
        log.warning(
            "report only: %d of %d tasks have no result yet: %s", len(saved.missing), len(tasks), shown
        )
    return saved
