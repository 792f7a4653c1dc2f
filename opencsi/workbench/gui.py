"""``opencsi follow --gui``: the followers on PyBullet's GUI, in real time (one after another).

Needs a display (``DISPLAY`` or ``WAYLAND_DISPLAY``); without one it is a clear error, not a crash. The
run is the same as without the GUI (the same world, steps and seeds), paced to the wall clock, with the
camera following the robot. Metrics are printed; ``--gui`` writes no files (run without it to score).
"""

from __future__ import annotations

import math
import os
from typing import Any

from opencsi.errors import ConfigError


def display_missing_reason() -> str | None:
    """Why there is no GUI here, or ``None`` where a display exists."""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return "--gui needs a display (DISPLAY is not set: no X server here); use --video for a headless film"


def run_gui(config, followers, floors, args) -> int:
    import dataclasses

    from opencsi.core.rig import Pose2D, Rig, WallClock, WorldClock
    from opencsi.registry import build_follower, robot_spec
    from opencsi.workbench.drive import drive_floor, summarize
    from opencsi.workbench.suite import lay_floor

    reason = display_missing_reason()
    if reason:
        raise ConfigError(reason)
    if robot_spec(config) != "pybullet":
        raise ConfigError('--gui shows the PyBullet twin: use [robot] url = "sim://"')
    from opencsi.twin.floor import Floor
    from opencsi.twin.robot import PyBulletRobot
    from opencsi.twin.world import PyBulletWorld

    for label, spec, params in followers:
        for fname, fc, _ in floors:
            cfg = config if fc is None else dataclasses.replace(lay_floor(args.config, fc), seed=config.seed)
            world = PyBulletWorld(Floor.from_config(cfg.floor), seed=cfg.seed, texture=True, gui=True)
            clock = WorldClock(world)
            first = cfg.floor.lines[0].points[0]
            rig = Rig(
                robot=PyBulletRobot(clock, world, Pose2D(first[0], first[1], 0.0)),
                radio=None,
                clock=clock,
                world=world,
            )
            wall = WallClock()
            t_wall0 = wall.now()

            def pace(
                rig: Any, index: int, row: tuple[float, ...], wall=wall, t_wall0: float = t_wall0
            ) -> None:
                x, y = row[1], row[2]
                if math.isfinite(x):
                    rig.world.p.resetDebugVisualizerCamera(0.5, 0.0, -60.0, [x, y, 0.0])
                ahead = row[0] - (wall.now() - t_wall0)
                if ahead > 0:
                    wall.sleep(ahead)  # the GUI shows the run in real time

            with rig:
                runs = drive_floor(cfg, build_follower(cfg, spec, params), label, on_step=pace, rig=rig)
            s = summarize(runs)
            print(
                f"{label} on {fname}: completed {s['lines_completed']} / {s['lines']}, cross-track RMS "
                f"{1000 * (s['cross_track_rms_m'] or math.nan):.1f} mm"
            )
    return 0
