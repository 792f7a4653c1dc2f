"""Executors for sweeps of many tasks: a local process pool (default) or Ray.

One module for every sweep: the experiments' (split, seed, method) tasks, synthetic maps
(``opencsi generate``) and the follower workbench's (follower, floor) tasks. Both executors run the same
module-level function on the same JSON task dicts, with one torch thread per worker, so they return the
same results. Ray is the optional ``distributed`` extra
(``pip install 'opencsi-twin[distributed]'``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

from opencsi.errors import DependencyNotInstalled

log = logging.getLogger(__name__)

ResultCallback = Callable[[dict[str, Any], dict[str, Any]], None]
#: a task whose worker died or whose executor failed it (a pool broken by a killed worker, Ray's
#: ``WorkerCrashedError``): task, exception -> the result to record for it (an error result)
CrashCallback = Callable[[dict[str, Any], BaseException], dict[str, Any]]


def _crashed(on_crash: CrashCallback | None, task: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    if on_crash is None:
        raise exc
    log.error("a worker failed its task: %s: %s", type(exc).__name__, exc)
    return on_crash(task, exc)


#: a task runner: JSON-able task dict -> JSON-able result dict (a module-level function, so it pickles)
TaskFn = Callable[[dict[str, Any]], dict[str, Any]]


def init_worker() -> None:
    """Process-pool initializer: one torch thread per worker (the pool supplies the parallelism)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    # optional or heavy (ray, torch): only the executor or worker that uses it loads it
    import torch

    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def run_local(
    tasks: Sequence[dict[str, Any]],
    workers: int | None = None,
    on_result: ResultCallback | None = None,
    *,
    fn: TaskFn,
    mp_context: Any = None,
    initializer: Any = None,
    on_crash: CrashCallback | None = None,
) -> list[dict[str, Any]]:
    """Run tasks in a process pool (``spawn`` start, one torch thread per worker, unless ``mp_context`` and
    ``initializer`` say otherwise). ``workers=1`` runs them in this process, one after another. Results
    come back in task order; ``on_result(task, result)`` is called as each finishes; a task whose worker
    died (the pool broke) gets ``on_crash(task, exc)`` as its result (without one, the error is raised)."""
    workers = workers or default_workers()
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    if workers == 1 or len(tasks) <= 1:
        for i, t in enumerate(tasks):
            results[i] = fn(t)
            if on_result:
                on_result(t, results[i])
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)),
        mp_context=mp_context or get_context("spawn"),
        initializer=initializer or init_worker,
    ) as pool:
        futs = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        for f in as_completed(futs):
            i = futs[f]
            try:
                results[i] = f.result()
            except Exception as exc:  # BrokenProcessPool: a worker was killed, the pool fails the rest
                results[i] = _crashed(on_crash, tasks[i], exc)
            if on_result:
                on_result(tasks[i], results[i])
    return results  # type: ignore[return-value]


def _ray_task(fn: TaskFn, task: dict[str, Any]) -> dict[str, Any]:
    init_worker()
    return fn(task)


@contextlib.contextmanager
def ray_session(address: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """Ray, initialised for the block if it is not already (a cluster at ``address``, or a local instance
    of ``workers`` CPUs) and shut down after it; yields the ``ray`` module. A caller that runs several
    batches (``opencsi follow tune``) holds one session over all of them: a local Ray takes seconds to
    start."""
    try:
        # optional or heavy (ray, torch): only the executor or worker that uses it loads it
        import ray
    except ImportError as exc:
        raise DependencyNotInstalled(
            "--executor ray needs Ray: pip install 'opencsi-twin[distributed]' (or pip install ray)"
        ) from exc
    started = not ray.is_initialized()
    if started:
        # the workers import from where this process imports (a checkout run by pytest is on sys.path only)
        pythonpath = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
        env = {"env_vars": {"PYTHONPATH": pythonpath, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}}
        kw: dict[str, Any] = {"runtime_env": env, "include_dashboard": False, "log_to_driver": False}
        if address is None:
            kw["num_cpus"] = workers or default_workers()
        ray.init(address=address, **kw)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def run_ray(
    tasks: Sequence[dict[str, Any]],
    address: str | None = None,
    workers: int | None = None,
    on_result: ResultCallback | None = None,
    *,
    fn: TaskFn,
    on_crash: CrashCallback | None = None,
) -> list[dict[str, Any]]:
    """Run tasks on a Ray cluster (``address``) or a local Ray instance (``address=None``, ``workers``
    CPUs), one CPU per task (in the caller's :func:`ray_session` if one is open). The feature file's path
    must be readable on every node."""
    with ray_session(address, workers) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        refs = {remote.remote(fn, t): i for i, t in enumerate(tasks)}
        results: list[dict[str, Any] | None] = [None] * len(tasks)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                i = refs[r]
                try:
                    results[i] = ray.get(r)
                except Exception as exc:  # ray.exceptions.WorkerCrashedError, RayTaskError
                    results[i] = _crashed(on_crash, tasks[i], exc)
                if on_result:
                    on_result(tasks[i], results[i])
        return results  # type: ignore[return-value]


def run_sweep(
    tasks: Sequence[dict[str, Any]],
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    on_result: ResultCallback | None = None,
    *,
    fn: TaskFn,
    on_crash: CrashCallback | None = None,
) -> list[dict[str, Any]]:
    """Run ``fn`` over tasks with the chosen executor (``local`` or ``ray``); ``on_crash`` as
    :func:`run_local` takes it."""
    if executor == "local":
        return run_local(tasks, workers, on_result, fn=fn, on_crash=on_crash)
    if executor == "ray":
        return run_ray(tasks, address, workers, on_result, fn=fn, on_crash=on_crash)
    raise ValueError(f"unknown executor {executor!r}; known: local, ray")
