"""The commands' one progress bar: the callbacks move it, it closes on errors, --no-progress hides it."""

from __future__ import annotations

import io

import pytest
from tqdm import tqdm

from opencsi.core.progress import Progress, progress_bar


def test_the_callbacks_move_the_bar_to_what_is_done():
    out = io.StringIO()
    bar = Progress(tqdm(unit="loc", desc="convert", file=out))
    bar.to(3, 10)
    assert (bar.bar.n, bar.bar.total) == (3, 10)
    bar.to(7, 10)
    bar.on_stop(7, 10)
    bar.advance(2)
    bar.bar.close()
    assert bar.bar.n == 10 and "convert" in out.getvalue() and "10/10" in out.getvalue()


def test_the_bar_is_closed_when_the_work_fails_and_hidden_when_asked(capsys):
    with pytest.raises(RuntimeError), progress_bar("survey", "stop", total=5, enabled=False) as bar:
        bar.advance()
        raise RuntimeError("robot lost")
    assert bar.bar.disable and capsys.readouterr().err == ""
