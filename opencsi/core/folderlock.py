"""One run per output folder: an ``fcntl`` lock held for the run, naming its pid and command.

Every command that writes a folder (``--out`` of ``survey``, ``experiment``, ``benchmark``, ``follow``,
``plot``, ``demo``) holds :func:`folder_lock` on it from before its first write until it exits; a second
run into the same folder finds the lock taken and stops at once with :class:`FolderBusy` (exit 2), naming
the pid and the command line of the run that holds it. The lock is ``flock`` on ``<folder>/.opencsi.lock``:
the kernel releases it when the holder ends, however it ends (SIGKILL included), so a stale lock file
never blocks a later run; the file itself stays (its text is only a note of the last holder).

The lock is re-entrant within a process: a command that holds it can call library functions that take it
again (``run_benchmark`` locks its folder for callers of the Python API).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import inspect
import os
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from opencsi.errors import OpenCSIError

__all__ = ["LOCK_NAME", "FolderBusy", "folder_lock", "locks_folder"]

#: the lock file's name inside the locked folder
LOCK_NAME = ".opencsi.lock"

_held: dict[str, list[int]] = {}  # resolved folder -> [fd, depth, created the folder (0/1)]
_guard = threading.Lock()


class FolderBusy(OpenCSIError):
    """An output folder another run is writing (the message names its pid and command)."""


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 4096).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text.replace("\n", ": ", 1) if text else "a process that left no note"


def _acquire(folder: Path, command: str) -> int:
    if folder.exists() and not folder.is_dir():
        raise FolderBusy(f"{folder}: is a file, not a folder; give the path of a folder to write")
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        who = _holder(fd)
        os.close(fd)
        raise FolderBusy(
            f"{folder}: another run is writing this folder (pid {who}); wait for it to end, or give "
            "another output folder"
        ) from None
    except OSError:
        os.close(fd)
        raise
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    os.write(fd, f"{os.getpid()}\n{command}\n".encode())
    return fd


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, command: str | None = None) -> Iterator[Path]:
    """Hold the run lock of ``folder`` (created if missing) for the block; ``command`` is the note a second
    run shows (default: this process's command line).

    Raises:
        FolderBusy: another process holds it.
    """
    path = Path(folder)
    key = str(path.resolve())
    with _guard:
        if key in _held:
            _held[key][1] += 1
        else:
            note = command if command is not None else " ".join(["opencsi", *sys.argv[1:]])
            created = not path.exists()
            _held[key] = [_acquire(path, note), 1, int(created)]
    try:
        yield path
    finally:
        with _guard:
            entry = _held[key]
            entry[1] -= 1
            if entry[1] == 0:
                del _held[key]
                with contextlib.suppress(OSError):
                    os.ftruncate(entry[0], 0)
                if entry[2]:
                    _drop_if_only_lock(path)
                os.close(entry[0])  # closing the descriptor releases the flock


def _drop_if_only_lock(folder: Path) -> None:
    """Remove a folder this run created and left holding nothing but its lock (a run refused before its
    first write leaves no trace)."""
    with contextlib.suppress(OSError):
        if [p.name for p in folder.iterdir()] == [LOCK_NAME]:
            (folder / LOCK_NAME).unlink()
            folder.rmdir()


def locks_folder(arg: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorate a library function that writes the folder named by its argument ``arg``: it runs holding
    :func:`folder_lock` on it (re-entrant, so a command that holds the lock already goes straight on)."""

    def wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def locked(*args: Any, **kwargs: Any) -> Any:
            folder = sig.bind(*args, **kwargs).arguments[arg]
            with folder_lock(folder):
                return fn(*args, **kwargs)

        return locked

    return wrap
