"""One progress bar for the commands: tqdm on stderr, hidden when asked or when stderr is not a terminal,
always closed.

    with progress_bar("convert", "loc", enabled=not args.no_progress) as bar:
        convert_folder(..., progress=bar.to)      # a (done, total) callback
        survey.on_stop = bar.on_stop              # one step per call
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

from tqdm import tqdm

__all__ = ["Progress", "progress_bar"]


class Progress:
    """The callbacks long work reports through, over one tqdm bar."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def advance(self, n: int = 1) -> None:
        """``n`` more items done."""
        self.bar.update(n)

    def to(self, done: int, total: int) -> None:
        """``done`` of ``total`` items done (the ``progress(done, total)`` callback of the converters)."""
        self.bar.total = total
        self.bar.update(done - self.bar.n)

    def on_stop(self, index: int, n: int) -> None:
        """A survey's ``on_stop(index, n)``: one stop more."""
        self.bar.update(1)


@contextlib.contextmanager
def progress_bar(
    desc: str, unit: str, *, total: int | None = None, initial: int = 0, enabled: bool = True
) -> Iterator[Progress]:
    """A bar labelled ``desc`` counting ``unit``; ``enabled=False`` (``--no-progress``) hides it."""
    bar = tqdm(
        total=total, initial=initial, unit=unit, desc=desc, file=sys.stderr, disable=None if enabled else True
    )
    try:
        yield Progress(bar)
    finally:
        bar.close()
