"""The fault machinery on its own: the crash-safe commit, the resume's checks, the folder lock and the
plug-in sandbox (the end-to-end cases are in tests/robustness/)."""

from __future__ import annotations

import json
import os
import re

import pytest

from opencsi.core import atomic, folderlock, sandbox
from opencsi.experiments.resume import check_result, load_saved


def test_a_commit_whose_check_fails_keeps_the_old_file_and_leaves_no_partial(tmp_path):
    p = tmp_path / "r.json"
    atomic.atomic_write_json(p, {"a": 1})

    def refuse(tmp):
        raise ValueError("cut short")

    with pytest.raises(atomic.UnreadableFile, match="does not read back .ValueError: cut short"):
        atomic.atomic_write_text(p, '{"a": 2}', check=refuse)
    assert json.loads(p.read_text()) == {"a": 1}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r.json"]


def test_an_exception_inside_atomic_open_leaves_the_target_untouched(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("old\n")
    with pytest.raises(RuntimeError):
        with atomic.atomic_open(p) as fh:
            fh.write("new, half")
            raise RuntimeError
    assert p.read_text() == "old\n" and not atomic.partial_path(p).exists()


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "empty"),
        ('{"a": ', "torn or not JSON"),
        ("[1]", "a JSON list, not an object"),
        (b"\xff", "not UTF-8"),
    ],
)
def test_read_json_says_why_a_file_is_unreadable(tmp_path, text, reason):
    p = tmp_path / "x.json"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(atomic.UnreadableFile, match=reason):
        atomic.read_json(p)


def test_set_aside_never_overwrites_an_earlier_one(tmp_path):
    for n in range(3):
        (tmp_path / "r.json").write_text(str(n))
        atomic.set_aside(tmp_path / "r.json")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["r.json.unreadable", "r.json.unreadable-2", "r.json.unreadable-3"]
    assert (tmp_path / "r.json.unreadable").read_text() == "0"


def _result(task_id="t1", method="knn", seed=0, **test):
    t = {
        "location_id": [1, 2],
        "true_m": [[0, 0], [1, 1]],
        "pred_mean_m": [[0, 0], [1, 1]],
        "error_m": [0.1, 0.2],
    }
    t.update(test)
    return {
        "task_id": task_id,
        "experiment": "x",
        "split": "s",
        "split_hash": "h",
        "method": method,
        "seed": seed,
        "features_sha256": "f",
        "test": t,
    }


@pytest.mark.parametrize(
    ("value", "reason"),
    [
        ({}, "not a task result"),
        (_result(task_id="other"), "the result of another task (task_id"),
        (_result(error_m=[0.1]), "unequal lengths"),
        (_result(error_m=[0.1, float("nan")]), "not a finite distance"),
        (_result(error_m=[0.1, -1.0]), "not a finite distance"),
    ],
)
def test_check_result_refuses_what_is_not_this_tasks_result(value, reason):
    with pytest.raises(atomic.UnreadableFile, match=re.escape(reason)):
        check_result(value, {"task_id": "t1", "method": "knn", "seed": 0})


def test_load_saved_keeps_good_results_sets_aside_bad_ones_and_lists_missing(tmp_path, caplog):
    tasks = [{"task_id": f"t{i}", "method": "knn", "seed": 0} for i in range(4)]
    for i in (0, 1):
        atomic.atomic_write_json(tmp_path / f"t{i}.json", _result(task_id=f"t{i}"))
    (tmp_path / "t2.json").write_text("{")
    saved = load_saved(tasks, lambda t: tmp_path / f"{t['task_id']}.json", run=False)
    assert [r["task_id"] for r in saved.results] == ["t0", "t1"]
    assert saved.missing == ["t2", "t3"] and saved.todo == []
    assert saved.set_aside == [str(tmp_path / "t2.json.unreadable")]
    assert caplog.text.count("set aside 1 unreadable result") == 1
    again = load_saved(tasks, lambda t: tmp_path / f"{t['task_id']}.json")
    assert [t["task_id"] for t in again.todo] == ["t2", "t3"]


def test_the_folder_lock_is_reentrant_and_a_refused_run_leaves_no_folder(tmp_path):
    out = tmp_path / "new"
    with folderlock.folder_lock(out, "first"):
        with folderlock.folder_lock(out):  # the same process: goes straight on
            assert (out / folderlock.LOCK_NAME).read_text() == f"{os.getpid()}\nfirst\n"
    assert not out.exists()  # it held nothing but the lock
    (tmp_path / "file").write_text("x")
    with pytest.raises(folderlock.FolderBusy, match="is a file, not a folder"):
        with folderlock.folder_lock(tmp_path / "file"):
            pass


def _double(x):
    return 2 * x


def _raise(x):
    raise KeyError(x)


def test_the_sandbox_returns_the_answer_and_reraises_an_exception():
    assert sandbox.run_isolated(_double, 21, label="t", limit_s=60) == 42
    with pytest.raises(KeyError, match="k"):
        sandbox.run_isolated(_raise, "k", label="t", limit_s=60)


def test_the_time_limit_is_the_budget_and_a_grace():
    assert sandbox.limit_for(None) == sandbox.DEFAULT_LIMIT_S
    assert sandbox.limit_for(10.0) == 12.0 and sandbox.limit_for(100.0) == 110.0
