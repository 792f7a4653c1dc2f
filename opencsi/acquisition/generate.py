"""Synthetic radio maps straight from the channel twin, on the survey grid, with no robot.

The grid is the survey's own plan (:func:`opencsi.acquisition.survey.plan`): every ``step_m`` along each
taped line from its first point, ids from 0 in line order, so a generated map and a surveyed map of the
same config share their locations. Each location gets ``subframes_per_stop`` subframes of CSI as the
modified srsLTE would report them (all impairments and the reduced-CRS fault; torn records are a property
of the files, not of the CSI, and do not occur here), streamed into one HDF5 store
(:mod:`opencsi.formats.store`) a chunk of locations at a time: memory is bounded by the chunk, not the map.

Many maps (rooms, seeds) are independent tasks for the sweep executors: a local process pool or Ray.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from opencsi._version import code_version
from opencsi.acquisition.survey import plan, polyline_point
from opencsi.config import Config, config_to_dict, load_config
from opencsi.formats.store import StoreWriter
from opencsi.registry import make_channel
from opencsi.twin.channel.twin import Chunk, generate_snapshots

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Grid:
    """The survey grid: ``[L]`` ids, ``[L, 2]`` positions (m) of the point between the ground sensors,
    ``[L]`` line index."""

    location_id: np.ndarray
    position_m: np.ndarray
    line: np.ndarray


def survey_grid(config: Config) -> Grid:
    """The stop positions a survey of ``config`` plans (ideal odometry: exactly ``k * step_m`` along)."""
    ids, pos, line = [], [], []
    for pl in plan(config):
        for k in range(pl.n_stops):
            ids.append(pl.first_id + k)
            pos.append(polyline_point(pl.points, k * config.survey.step_m))
            line.append(pl.index)
    return Grid(
        np.asarray(ids, np.int64), np.asarray(pos, np.float64).reshape(-1, 2), np.asarray(line, np.int64)
    )


def generate_map(
    config: Config,
    out_path: Path | str,
    *,
    seed: int | None = None,
    n_subframes: int | None = None,
    chunk_locations: int = 8,
    progress: bool = True,
) -> dict[str, Any]:
    """Generate the radio map of ``config`` into the store ``out_path``; return a summary.

    Args:
        seed: the channel seed (noise and impairments); default ``config.channel.seed``.
        n_subframes: subframes per location; default ``config.survey.subframes_per_stop``.
        chunk_locations: locations generated and written at a time.
    """
    seed = config.channel.seed if seed is None else int(seed)
    n_sf = config.survey.subframes_per_stop if n_subframes is None else int(n_subframes)
    grid = survey_grid(config)
    twin = make_channel(config, seed)
    provenance = _provenance(config, seed, n_sf)
    n_reduced = 0
    writer = None
    try:
        bar = tqdm(
            total=len(grid.location_id),
            unit="loc",
            desc=f"generate {Path(out_path).name}",
            disable=not progress,
        )
        for chunk in generate_snapshots(
            config.channel, grid.position_m, n_sf, seed, chunk_locations=chunk_locations, twin=twin
        ):
            if writer is None:
                writer = StoreWriter(
                    out_path,
                    n_subcarriers=chunk.csi.shape[-1],
                    provenance=provenance,
                    with_true_position=True,
                )
            n_reduced += _write_chunk(writer, grid, chunk)
            bar.update(len(chunk.location_index))
        bar.close()
        if writer is None:
            raise ValueError(f"{config.source or '<config>'}: the floor plans no locations")
        provenance["reduced_crs_subframes"] = n_reduced
        writer.set_provenance(provenance)
        path = writer.close()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    n_loc = len(grid.location_id)
    return {
        "path": str(path),
        "locations": n_loc,
        "subframes": n_loc * n_sf,
        "seed": seed,
        "reduced_crs_fraction": n_reduced / max(n_loc * n_sf, 1),
    }


def _provenance(config: Config, seed: int, n_sf: int) -> dict[str, Any]:
    """What a generated store records of how it was made: config, seed, subframes, code version."""
    return {
        "kind": "opencsi generate",
        "config": config_to_dict(config),
        "config_source": config.source,
        "seed": seed,
        "subframes_per_location": n_sf,
        "code_version": code_version(),
    }


def _write_chunk(writer: StoreWriter, grid: Grid, chunk: Chunk) -> int:
    """Write one chunk of generated locations; return how many of its subframes had reduced CRS."""
    n_reduced = 0
    for c, li in enumerate(chunk.location_index):
        csi = chunk.csi[c]
        pos = tuple(grid.position_m[li])
        reduced = int(chunk.reduced[c].sum())
        n_reduced += reduced
        writer.add_location(
            int(grid.location_id[li]),
            pos,
            np.abs(csi),
            np.angle(csi),
            tti=chunk.tti[c],
            else_values=chunk.metrics[c],
            info_values=chunk.info[c],
            true_position_m=pos,
            report={"generated": True, "reduced_crs_subframes": reduced},
        )
    return n_reduced


def with_room(config: Config, room: str | None) -> Config:
    """``config`` with ``[channel] room`` set to ``room`` and the room's own Dots (None: unchanged)."""
    if room is None:
        return config
    channel = dataclasses.replace(config.channel, room=str(room), dots=())
    return dataclasses.replace(config, channel=channel)


def run_generate_task(task: dict[str, Any]) -> dict[str, Any]:
    """One map as a sweep task: ``{"config": path or None, "out": path, "seed": int, "n_subframes": ...,
    "room": None or a room}``."""
    config = with_room(load_config(task.get("config"), backend="sim"), task.get("room"))
    return generate_map(
        config,
        task["out"],
        seed=task.get("seed"),
        n_subframes=task.get("n_subframes"),
        chunk_locations=task.get("chunk_locations", 8),
        progress=task.get("progress", False),
    )
