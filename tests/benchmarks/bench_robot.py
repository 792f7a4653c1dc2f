"""Benchmark of the PyBullet Thymio twin: real-time factor, odometry error, follower tracking error.

``python -m tests.benchmarks.bench_robot [--quick] [--repeats N]``. Each figure is printed beside its
anchor, as a ratio, with medians over the repeats (different seeds):

- real-time factor while driving and following a straight 5 m tape (simulated / wall seconds, and / this
  process's CPU seconds, since the 2-core machine is shared), against the issue's 100x target; and the
  physics steps spent while the robot stands still recording (should be 0);
- odometry error at the end of a 5 m line (a survey with a stop every 0.5 m): the recorded position of the
  last stop against the true one, beside the paper's 25 cm (5 %) and the real robot's 1.2-2 %;
- tracking error of the follower: the true point between the sensors against the tape's centreline, every
  10 ms, on straight tape (target <= 1 cm) and on the 30 cm-radius bend of assets/floors/curve.toml
  (target <= 2 cm).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from opencsi.acquisition.calibration import sweep_calibration
from opencsi.acquisition.follower import FollowerParams, FollowerState, follow
from opencsi.acquisition.survey import Survey, line_start_pose, polyline_project
from opencsi.config import Config, FloorConfig, LineConfig, SurveyConfig, load_config
from opencsi.core.paths import asset
from opencsi.parts.clock import BuildContext, WorldClock

#: targets from the issue
RTF_TARGET = 100.0
STRAIGHT_TRACK_TARGET_M = 0.01
BEND_TRACK_TARGET_M = 0.02
#: the paper's odometry check: at most 25 cm over 5 m (docs/reference.md §1); the real robot's 1.2-2 % (§2)
PAPER_ODO_M, PAPER_ODO_PCT = 0.25, 5.0
REAL_ODO_PCT = (1.2, 2.0)


def _rig(config: Config):
    from opencsi.twin.robot import PyBulletRobot
    from opencsi.twin.world import PyBulletWorld

    world = PyBulletWorld.from_config(config)
    clock = WorldClock(world)
    robot = PyBulletRobot.from_config(config, BuildContext(clock=clock, world=world))
    return world, clock, robot


def follow_line(
    config: Config, length_m: float | None = None, measure: bool = True
) -> dict[str, float | np.ndarray]:
    """Calibrate, then follow line 0 of ``config`` to its end without stopping.

    Returns wall and simulated seconds of the following, and (``measure``) the true tracking error every
    loop period (``[n]`` m) with the arc length where it was taken (``[n]`` m). Without ``measure`` the loop
    is the survey's own (odometry, sensors, follower), so its wall time is the real-time factor's.
    """
    world, clock, robot = _rig(config)
    try:
        s, r = config.survey, config.robot
        pts = np.asarray(config.floor.lines[0].points, dtype=np.float64)
        line_len = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        length_m = line_len if length_m is None else min(length_m, line_len)
        robot.place(line_start_pose(pts, r.ground_sensor_x_m, 0.1))
        cal, _ = sweep_calibration(
            robot,
            clock,
            speed_mm_s_per_unit=r.speed_mm_s_per_unit,
            wheel_base_m=r.wheel_base_m,
            sweep_deg=s.calibration_sweep_deg,
            turn_speed=s.calibration_turn_speed,
        )
        robot.place(line_start_pose(pts, r.ground_sensor_x_m))
        params = FollowerParams(s.speed, s.kp, s.ki, s.kd, s.max_turn)
        st = FollowerState()
        err, along = [], []
        from opencsi.acquisition.odometry import Odometry

        odo = Odometry(robot.truth(), r.speed_mm_s_per_unit, r.wheel_base_m)
        steps0 = world.physics_steps
        t_sim0, t0, c0 = clock.now(), time.perf_counter(), time.process_time()
        while True:
            clock.sleep(s.loop_period_s)
            odo.update(robot.speeds())
            g = robot.ground()
            targets, st = follow(g, cal, st, params)
            robot.set_targets(*targets)
            if measure:
                a, d = polyline_project(pts, robot.truth().offset(r.ground_sensor_x_m))
                err.append(d)
                along.append(a)
                if a >= length_m - 0.02:
                    break
            elif odo.distance_m >= length_m - 0.1:
                break
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        sim = clock.now() - t_sim0
        robot.stop()
        clock.sleep(1.0)
        steps_before_idle = world.physics_steps
        clock.sleep(10.0)  # standing still, as while recording
        idle_steps = world.physics_steps - steps_before_idle
        return {
            "wall_s": wall,
            "cpu_s": cpu,
            "sim_s": sim,
            "err_m": np.asarray(err),
            "along_m": np.asarray(along),
            "steps": world.physics_steps - steps0,
            "idle_steps": idle_steps,
        }
    finally:
        robot.close()
        world.close()


def odometry_end_error(length_m: float, seed: int, step_m: float) -> tuple[float, float]:
    """Survey a straight line of ``length_m``; the last stop's recorded vs true position (m, % of length)."""
    from tests.pose_radio import PoseRadio

    cfg = Config(
        seed=seed,
        floor=FloorConfig(lines=(LineConfig(points=((0.3, 0.5), (0.3 + length_m, 0.5))),)),
        survey=SurveyConfig(step_m=step_m, subframes_per_stop=1),
    )
    world, clock, robot = _rig(cfg)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            res = Survey(robot, PoseRadio(clock, robot), clock, cfg, Path(tmp) / "map").run()
        err = res.line_end_error_m[0]
        return err, 100.0 * err / length_m
    finally:
        robot.close()
        world.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (a smoke test)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    repeats = 1 if args.quick else args.repeats
    line_m = 0.4 if args.quick else 5.0

    # ---- real-time factor and straight tracking
    rtf, rtf_cpu, straight_max, straight_rms, idle = [], [], [], [], []
    for seed in range(repeats):
        cfg = Config(
            seed=seed, floor=FloorConfig(lines=(LineConfig(points=((0.3, 0.5), (0.3 + line_m, 0.5))),))
        )
        r = follow_line(cfg, measure=False)
        rtf.append(r["sim_s"] / r["wall_s"])
        rtf_cpu.append(r["sim_s"] / r["cpu_s"])
        idle.append(r["idle_steps"])
        r = follow_line(cfg)
        settled = r["err_m"][r["along_m"] > 0.1]  # after the first 10 cm (start-up transient)
        straight_max.append(float(settled.max()))
        straight_rms.append(float(np.sqrt(np.mean(settled**2))))
    print(
        f"real-time factor, driving and following: median {np.median(rtf):.0f}x by wall clock, "
        f"{np.median(rtf_cpu):.0f}x by this process's CPU time (the machine is shared), over {repeats} runs "
        f"= {np.median(rtf) / RTF_TARGET:.2f} / {np.median(rtf_cpu) / RTF_TARGET:.2f} x the "
        f"{RTF_TARGET:.0f}x target"
    )
    print(f"physics steps while standing still 10 s: {int(np.median(idle))} (0 = no steps burnt)")
    print(
        f"tracking error on straight tape: max {100 * np.median(straight_max):.2f} cm, "
        f"rms {100 * np.median(straight_rms):.2f} cm "
        f"= {np.median(straight_max) / STRAIGHT_TRACK_TARGET_M:.2f}"
        f" x the {100 * STRAIGHT_TRACK_TARGET_M:.0f} cm target"
    )

    # ---- the 30 cm-radius bend
    curve = load_config(asset("floors/curve.toml"))
    bend = (0.4, 0.4 + 0.5 * math.pi * 0.3)  # arc-length range of the bend on this floor
    bend_max = []
    import dataclasses

    for seed in range(repeats):
        r = follow_line(dataclasses.replace(curve, seed=seed), length_m=0.8 if args.quick else None)
        sel = (r["along_m"] >= bend[0]) & (r["along_m"] <= bend[1])
        bend_max.append(float(r["err_m"][sel].max()) if sel.any() else float("nan"))
    print(
        f"tracking error on the 30 cm-radius bend: max {100 * np.median(bend_max):.2f} cm "
        f"= {np.median(bend_max) / BEND_TRACK_TARGET_M:.2f} x the {100 * BEND_TRACK_TARGET_M:.0f} cm target"
    )

    # ---- odometry at the end of a 5 m line
    errs = [odometry_end_error(line_m, seed, step_m=0.1 if args.quick else 0.5) for seed in range(repeats)]
    e_m = float(np.median([e for e, _ in errs]))
    e_pct = float(np.median([p for _, p in errs]))
    print(
        f"odometry error at the end of a {line_m:.1f} m line: median {100 * e_m:.1f} cm ({e_pct:.2f} %) "
        f"= {e_m / (PAPER_ODO_M * line_m / 5.0):.2f} x the paper's {PAPER_ODO_PCT:.0f} % "
        f"({100 * PAPER_ODO_M * line_m / 5.0:.0f} cm); = {e_pct / REAL_ODO_PCT[0]:.2f} x the real robot's "
        f"{REAL_ODO_PCT[0]} % and {e_pct / REAL_ODO_PCT[1]:.2f} x its {REAL_ODO_PCT[1]} %"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
