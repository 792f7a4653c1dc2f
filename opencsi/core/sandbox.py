"""A user's plug-in runs where its exit, crash or hang cannot end or freeze the tool.

:func:`run_isolated` calls a module-level function in a fresh worker process (forked from a clean
``forkserver``, or ``spawn``ed: nothing of the caller's threads or locks is inherited) and waits for its
answer with a time limit. Whatever the plug-in does there ends as a :class:`PluginFailure` naming the
plug-in (its kind and spec) and what happened, one line, and the caller goes on with its other tasks:

==========================  ===========================================================================
``sys.exit(n)``             ``called sys.exit(n)``
``os._exit(n)``             ``ended its process (os._exit(n)) without an answer``
a signal (segfault, abort)  ``crashed: killed by SIGSEGV``
no answer in time           ``gave no answer within its time limit of T s``: the worker is killed
an exception                re-raised in the caller as it was (the caller's own error handling applies)
==========================  ===========================================================================

The time limit starts when the plug-in's own code starts (the function calls :func:`plugin_starts` after
loading its data; before that call the generous :data:`SETUP_LIMIT_S` applies) and is the run's
``--budget-s`` plus :func:`grace_s`, or :data:`DEFAULT_LIMIT_S` when no budget is given. The same code
runs inside a local pool worker or a Ray worker, so a plug-in cannot take a pool or a Ray worker down
with it either.
"""

from __future__ import annotations

import logging
import multiprocessing
import signal
import time
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection, wait
from typing import Any

from opencsi.errors import OpenCSIError

log = logging.getLogger(__name__)

__all__ = [
    "DEFAULT_LIMIT_S",
    "SETUP_LIMIT_S",
    "PluginFailure",
    "grace_s",
    "limit_for",
    "plugin_starts",
    "run_isolated",
]

#: a plug-in's time limit when the run gives no ``--budget-s``: two hours (a choice, not a measurement:
#: long enough for a network trained at ``--scale paper`` on a CPU, short enough that a hung plug-in
#: does not hold a sweep overnight); ``--budget-s`` sets it per run
DEFAULT_LIMIT_S = 7200.0
#: the most a worker may take to start and load its data before the plug-in's own code begins
SETUP_LIMIT_S = 600.0

_conn: Connection | None = None  # in a worker: the pipe to the caller


class PluginFailure(OpenCSIError):
    """A plug-in ended its worker (exit, crash, signal) or gave no answer in time; names the plug-in."""


def grace_s(budget_s: float) -> float:
    """Seconds past the budget before the worker is killed: the budget's own alarm stops a method that
    lets it (a clean "over its time budget" error); the kill is for one that blocks or ignores it."""
    return max(2.0, 0.1 * budget_s)


def limit_for(budget_s: float | None) -> float:
    """The time limit of a plug-in's call: ``budget_s`` plus :func:`grace_s`, or :data:`DEFAULT_LIMIT_S`."""
    return DEFAULT_LIMIT_S if budget_s is None else float(budget_s) + grace_s(float(budget_s))


def plugin_starts() -> None:
    """Tell the caller that the plug-in's own code begins now (its time limit starts); nothing outside a
    worker of :func:`run_isolated`."""
    if _conn is not None:
        _conn.send(("start", None))


def _worker(conn: Connection, fn: Callable[[Any], Any], arg: Any) -> None:
    global _conn
    _conn = conn
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller handles Ctrl-C and ends the worker
    try:
        conn.send(("ok", fn(arg)))
    except SystemExit as exc:
        conn.send(("exit", exc.code))
    except BaseException as exc:  # noqa: BLE001 - every exception goes back to the caller
        try:
            conn.send(("raise", exc))
        except Exception:  # an exception that does not pickle: its type and text
            conn.send(("raise", OpenCSIError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def _ended(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"crashed: killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"crashed: killed by signal {-code}"
    return f"ended its process (os._exit({code})) without an answer"


def _wait(proc: Any, conn: Connection, label: str, limit_s: float) -> tuple[str, Any]:
    """The worker's answer, its exit, or a PluginFailure for a worker that gives none in time."""
    deadline = time.monotonic() + SETUP_LIMIT_S
    limit_now = SETUP_LIMIT_S
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise PluginFailure(f"{label}: gave no answer within its time limit of {limit_now:g} s; stopped")
        ready = wait([conn, proc.sentinel], timeout=left)
        if conn in ready:
            try:
                kind, value = conn.recv()
            except EOFError:
                kind, value = "gone", None
            if kind == "start":
                deadline, limit_now = time.monotonic() + limit_s, limit_s
                continue
            return kind, value
        if proc.sentinel in ready and not conn.poll():
            return "gone", None


def _context(preload: Sequence[str]) -> Any:
    """``forkserver`` where the platform has it (a clean server process, started once per process with
    ``preload`` imported, forks each worker in milliseconds), else ``spawn``."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    if preload:
        ctx.set_forkserver_preload(list(preload))  # read when the server starts, once per process
    return ctx


def run_isolated(
    fn: Callable[[Any], Any],
    arg: Any,
    *,
    label: str,
    limit_s: float | None = None,
    preload: Sequence[str] = (),
) -> Any:
    """``fn(arg)`` in a worker process; its return value (both must pickle: ``fn`` a module-level
    function). ``label`` names the plug-in in every failure (``"localizer plug-in 'mine'
    (my.py:Mine)"``); ``limit_s`` is the time limit from :func:`plugin_starts` on (default
    :data:`DEFAULT_LIMIT_S`); ``preload`` names modules the workers' server imports once (the heavy
    ones ``fn`` needs), so that each worker starts without importing them again.

    Raises:
        PluginFailure: the plug-in exited, crashed or gave no answer in time.
        Exception: what ``fn`` raised, as it was.
    """
    ctx = _context(preload)
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(child, fn, arg), name=f"opencsi-plugin {label}")
    proc.start()
    child.close()
    try:
        kind, value = _wait(proc, parent, label, DEFAULT_LIMIT_S if limit_s is None else limit_s)
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        parent.close()
    if kind == "ok":
        return value
    if kind == "raise":
        raise value
    if kind == "exit":
        raise PluginFailure(f"{label}: called sys.exit({value!r}); a plug-in must return or raise, not exit")
    raise PluginFailure(f"{label}: {_ended(proc.exitcode)}")
