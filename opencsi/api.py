"""A small Python API over the benchmark, for notebooks and scripts (docs/methods.md, "Statistics").

>>> from opencsi import api
>>> board = api.benchmark({"room": "features.h5"}, models=["knn"], out="runs/b")  # doctest: +SKIP
>>> board.to_pandas()                               # one row per (map, split, method)   # doctest: +SKIP
>>> board.errors()                                  # one row per (run, test location)   # doctest: +SKIP

Importing it loads no heavy module (the benchmark's own imports wait until it runs); pandas is needed
only by the ``to_pandas`` / ``errors`` methods.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from opencsi.errors import DependencyNotInstalled, FormatError
from opencsi.experiments import ALL_METHODS
from opencsi.experiments.benchmark import run_benchmark
from opencsi.experiments.leaderboard import LEADERBOARD_CSV, leaderboard_rows, load_leaderboard
from opencsi.localization.seam import MethodChoice, check_method, parse_method

__all__ = ["Leaderboard", "benchmark", "load"]


def _pandas():
    """The pandas module, or DependencyNotInstalled naming the method that needs it."""
    try:
        import pandas  # optional: only the DataFrame methods need it
    except ImportError:
        raise DependencyNotInstalled("Leaderboard.to_pandas needs pandas: pip install pandas") from None
    return pandas


@dataclass(frozen=True)
class Leaderboard:
    """A benchmark's leaderboard: ``board`` is ``leaderboard.json`` as a dict, ``out`` its folder (where
    ``errors.csv`` lies)."""

    board: dict[str, Any]
    out: Path | None = None

    @property
    def reference(self) -> str | None:
        """The method the Δ column compares against."""
        return self.board.get("reference")

    @property
    def warnings(self) -> list[str]:
        """Every warning of the board, each naming its map and split (from the paired tests; "did not
        learn"; "too few independent units to rank")."""
        return list(self.board.get("warnings") or [])

    def cell(self, map_name: str, split: str) -> dict[str, Any]:
        """One (map, split) cell: ``methods``, ``order``, ``pairs``, ``rankable``, ``unit``, ..."""
        try:
            return self.board["maps"][map_name]["splits"][split]
        except KeyError:
            known = [f"{m}/{s}" for m, mp in self.board["maps"].items() for s in mp["splits"]]
            raise KeyError(f"no cell {map_name}/{split}; the board has {', '.join(known)}") from None

    def rows(self) -> list[dict[str, Any]]:
        """One dict per (map, split, method): the columns of ``leaderboard.csv``."""
        return leaderboard_rows(self.board)

    def to_pandas(self):
        """:meth:`rows` as a pandas DataFrame (errors in metres, p-values, ranks, roles)."""
        return _pandas().DataFrame(self.rows(), columns=LEADERBOARD_CSV)

    def errors(self):
        """The per-location table (``errors.csv``) as a pandas DataFrame."""
        if self.out is None or not (self.out / "errors.csv").exists():
            raise FormatError(f"{self.out}: no errors.csv beside this leaderboard")
        return _pandas().read_csv(self.out / "errors.csv")


def benchmark(
    maps: Mapping[str, str | os.PathLike],
    *,
    out: str | os.PathLike,
    splits: Sequence[str] = ("random-tp",),
    models: Sequence[str] | None = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    scale: str = "smoke",
    seeds: int | None = None,
    reference: str | None = None,
    workers: int | None = None,
    plots: bool = False,
    **kwargs: Any,
) -> Leaderboard:
    """Run ``opencsi benchmark`` and return its :class:`Leaderboard`.

    Args:
        maps: ``name -> path`` of a features file or a radio map store.
        out: the output folder (results are reused from it on a rerun, as the CLI does).
        splits: ``random-tp``, ``holes``, ``spacing:CM``, ``line-out``, ``buffer:CM``.
        models: ``[NAME=]SPEC`` strings (built-ins, ``package.module:Name``, ``file.py:Name``); default
            the built-ins. The centroid joins in any case (the verdict's reference).
        params: ``name -> {parameter: value}`` for the methods' constructors.
        scale, seeds, reference, workers, plots: as the CLI's ``--scale``, ``--seeds``, ``--reference``,
            ``--workers``, and figures or not.
        kwargs: the rest of :func:`opencsi.experiments.benchmark.run_benchmark` (``max_epochs``,
            ``snapshots_per_location``, ``executor``, ...).
    """
    choices = []
    for text in models or ALL_METHODS:
        name, spec = parse_method(text)
        choices.append(MethodChoice(name, spec, dict((params or {}).get(name, {}))))
        check_method(choices[-1])
    board = run_benchmark(
        dict(maps),
        list(splits),
        choices,
        out,
        scale=scale,
        seeds=seeds,
        workers=workers,
        plots=plots,
        reference=reference,
        **kwargs,
    )
    return Leaderboard(board, Path(out))


def load(path: str | os.PathLike) -> Leaderboard:
    """The :class:`Leaderboard` in a benchmark's folder (or its ``leaderboard.json``)."""
    p = Path(path)
    p = p / "leaderboard.json" if p.is_dir() else p
    return Leaderboard(load_leaderboard(p), p.parent)
