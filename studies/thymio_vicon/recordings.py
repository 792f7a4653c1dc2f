"""The Vicon recordings as arrays: five runs (true pose, odometry, ground sensors) and the printed map."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from opencsi.core.paths import asset

RUNS = ("forward_x_minus_slow_1", "forward_x_minus_slow_2", "forward_x_minus_slow_3", "random_1", "random_2")
#: the map: 150 x 150 px, 1 px = 1 cm, indexed map[x, y] (data README)
MAP_PX_M = 0.01
#: the raster the sensor model is evaluated on (1 mm, as in the twin)
RASTER_PX_M = 0.001
#: sample period of the recordings ("about 10 Hz", data README; the ``prox`` event rate)
SAMPLE_PERIOD_S = 0.1


def default_data_dir() -> Path:
    """``assets/thymio/vicon`` in the repository, or ``$OPENCSI_VICON`` (another copy of the same files)."""
    env = os.environ.get("OPENCSI_VICON")
    return Path(env) if env else asset("thymio/vicon")


@dataclass(frozen=True)
class Run:
    """One recording. Arrays have one row per sample (about 10 Hz).

    Attributes:
        name: folder name.
        gt: ``[n, 3]`` float64 Vicon pose (x_m, y_m, yaw_rad), yaw unwrapped.
        odom: ``[n, 3]`` float64 the robot's odometry (x_m, y_m, yaw_rad) in its own frame, yaw unwrapped.
        ground: ``[n, 2]`` float64 ``prox.ground.delta`` (left, right).
    """

    name: str
    gt: np.ndarray
    odom: np.ndarray
    ground: np.ndarray


def load_run(data_dir: Path, name: str) -> Run:
    """Read one run's five files."""
    d = Path(data_dir) / name
    gt = np.loadtxt(d / "gt.txt", dtype=np.float64)
    xy = np.loadtxt(d / "odom_pose.txt", dtype=np.float64)
    q = np.loadtxt(d / "odom_quaternion.txt", dtype=np.float64)
    theta = 2.0 * np.arcsin(np.clip(q[:, 0], -1, 1)) * np.sign(q[:, 1])
    left = np.loadtxt(d / "sensor_left.txt", dtype=np.float64)
    right = np.loadtxt(d / "sensor_right.txt", dtype=np.float64)
    gt = gt.copy()
    gt[:, 2] = np.unwrap(gt[:, 2])
    odom = np.column_stack([xy, np.unwrap(theta)])
    return Run(name, gt, odom, np.column_stack([left, right]))


def load_map_raster(data_dir: Path) -> np.ndarray:
    """The printed pattern as a 1 mm reflectance raster ``[1500, 1500]`` float32, rows along +y.

    The original code indexes ``map[int(x_cm), int(y_cm)]``, so the raster is the transposed image,
    each 1 cm pixel repeated 10 x 10.
    """
    from opencsi.floors.painted import read_reflectance  # a painted floor's reading: 8-bit, 255 = white

    grey = read_reflectance(Path(data_dir) / "map.png")
    rep = int(round(MAP_PX_M / RASTER_PX_M))
    return np.repeat(np.repeat(grey.T, rep, axis=0), rep, axis=1)
