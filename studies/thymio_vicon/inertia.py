"""The URDF inertia flag against the Vicon runs: the PyBullet twin driven through each run's true wheel
motion (the wheel speeds of Vicon's pose increments, :func:`~studies.thymio_vicon.odometry.wheel_travel_m`,
as targets every 0.1 s), with PyBullet's inertia from the collision shapes (the default) and from the
URDF's tensors (``URDF_USE_INERTIA_FROM_FILE``), each path against Vicon's and the two against each
other. Where the flag moves the path far less than the twin's own distance from Vicon, the data cannot
choose it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studies.thymio_vicon.odometry import wheel_travel_m
from studies.thymio_vicon.recordings import RUNS, SAMPLE_PERIOD_S, default_data_dir, load_run


@dataclass(frozen=True)
class InertiaRow:
    run: str
    #: the twin's end position off Vicon's (m), inertia from the shapes and from the URDF
    end_off_vicon_m: tuple[float, float]
    #: the two twins' paths apart (m): at the end and at most; their end headings apart (deg)
    end_apart_m: float
    max_apart_m: float
    heading_apart_deg: float


def _drive(gt: np.ndarray, use_urdf_inertia: bool) -> np.ndarray:
    import opencsi.twin.robot as twin_robot
    from opencsi.config import Config, FloorConfig, LineConfig, RadioConfig, RobotConfig
    from opencsi.parts.robot import Pose2D
    from opencsi.registry import make_rig

    saved = twin_robot.USE_URDF_INERTIA
    twin_robot.USE_URDF_INERTIA = use_urdf_inertia
    try:
        x0, y0 = float(gt[:, 0].min()), float(gt[:, 1].min())
        x1, y1 = float(gt[:, 0].max()), float(gt[:, 1].max())
        floor = FloorConfig(lines=(LineConfig(points=((x0, y0), (x1 + 0.01, y1 + 0.01))),), margin_m=0.5)
        cfg = Config(robot=RobotConfig(url="sim://"), radio=RadioConfig(kind="none"), floor=floor)
        scale = cfg.robot.speed_mm_s_per_unit / 1000.0
        units = wheel_travel_m(gt) / SAMPLE_PERIOD_S / scale
        out = []
        with make_rig(cfg) as rig:
            rig.robot.place(Pose2D(float(gt[0, 0]), float(gt[0, 1]), float(gt[0, 2])))
            out.append(rig.robot.truth())
            for left, right in units:
                rig.robot.set_targets(int(round(left)), int(round(right)))
                rig.clock.sleep(SAMPLE_PERIOD_S)
                out.append(rig.robot.truth())
    finally:
        twin_robot.USE_URDF_INERTIA = saved
    track = np.array([[p.x_m, p.y_m, p.yaw_rad] for p in out])
    track[:, 2] = np.unwrap(track[:, 2])
    return track


def compare_inertia(data_dir: Path | None = None, runs: tuple[str, ...] = RUNS) -> list[InertiaRow]:
    """One :class:`InertiaRow` per run (see the module)."""
    data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
    rows = []
    for name in runs:
        gt = load_run(data_dir, name).gt
        a, b = _drive(gt, False), _drive(gt, True)
        apart = np.hypot(*(a[:, :2] - b[:, :2]).T)
        rows.append(
            InertiaRow(
                name,
                (float(np.hypot(*(a[-1, :2] - gt[-1, :2]))), float(np.hypot(*(b[-1, :2] - gt[-1, :2])))),
                float(apart[-1]),
                float(apart.max()),
                math.degrees(abs(a[-1, 2] - b[-1, 2])),
            )
        )
    return rows
