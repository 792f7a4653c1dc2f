"""Drive every line of a floor with one follower, no radio, and measure how well it follows.

Per line the robot is placed at the line's start (the survey's placement), the odometry starts there and
the follower is reset with the start-up calibration (made once per floor on line 0, as the survey does).
Every ``[survey] loop_period_s`` the loop reads the speeds and the sensors, asks the follower and sets the
targets (behind the guard of :mod:`opencsi.acquisition.guard`). A line ends when

- the point between the sensors has passed the line's end (by the truth where the world knows it, else by
  odometry), or the tape is gone near the end: ``completed``;
- the sensor point is more than ``LOST_M`` from the tape (truth): the follower left the line;
- the time runs out (the line at a quarter of the base speed).

A *lost-line event* is the tape gone (both sensors white for ``[survey] off_tape_m`` of travel, the
survey's watch) before the line's end; the run goes on, so a follower that finds the tape again is
scored on the rest.

Along-track and cross-track have one definition, here, for ``follow``, the suite, the metrics and the
Gym reward (:class:`Projector`, :func:`on_line`): the point between the ground sensors is projected onto
the line's centreline (from the twin's truth); *along* is the arc length of its nearest point (beyond
either end, along the end segment extended: negative before the start, more than the length after the
end), *cross* its signed distance (+ left of the tape). A sample is scored (counts in the cross-track RMS
and max, and in the Gym reward's cross-track term) while ``0 <= along <= length``.

Times are line time: the trajectory's ``t_s``, a follower error's ``t = ...`` and ``duration_s`` count
from the line's start (the robot placed, the follower reset), not from the rig's start (the start-up
calibration before line 0 is not in them).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.acquisition.calibration import calibrate_for
from opencsi.acquisition.follower import Calibration, LineWatch, watch
from opencsi.acquisition.guard import GuardedFollower
from opencsi.acquisition.odometry import Odometry
from opencsi.acquisition.survey import TapeOdometry, line_start_pose
from opencsi.config import Config
from opencsi.errors import FollowerError
from opencsi.parts.clock import WorldClock
from opencsi.parts.rig import Rig
from opencsi.parts.robot import Pose2D

#: the sensor point this far from the tape's centreline has left the line (a Thymio's half width)
LOST_M = 0.06
#: trajectory columns (one row per loop step)
COLUMNS = (
    "t_s",
    "true_x_m",
    "true_y_m",
    "true_yaw_rad",
    "odo_x_m",
    "odo_y_m",
    "odo_yaw_rad",
    "ground_left",
    "ground_right",
    "target_left",
    "target_right",
    "along_m",
    "cross_track_m",
)
#: the metrics of one line, in metrics.json's order
METRICS = (
    "completed",
    "cross_track_rms_m",
    "cross_track_max_m",
    "lost_line_events",
    "distance_m",
    "duration_s",
    "odometry_end_error_m",
)

#: called every loop step with (rig, line index, the row just recorded); a video or GUI hooks in here
OnStep = Callable[[Rig, int, tuple[float, ...]], None]
#: the start-up calibrations of repeatable rigs (:attr:`opencsi.parts.robot.Robot.repeatable`: a seeded twin)
#: this process keeps, least recently used first out: a workbench run drives each floor once per
#: follower and a tuning run once per trial, and on a fresh twin rig the sweep before the lines is the
#: same every time (the suite sweeps 70 s of its 460 s simulated on one follower)
CALIBRATIONS_KEPT = 64
_CALIBRATIONS: OrderedDict[Any, tuple[Calibration, float]] = OrderedDict()


def on_line(along_m, length_m: float):
    """Whether samples at arc lengths ``along_m`` (a float or an array, m) are scored: ``0 <= along <=
    length`` (the module's one definition)."""
    return (along_m >= 0.0) & (along_m <= length_m)


def scored_cross_track(trajectory: np.ndarray, length_m: float) -> np.ndarray:
    """``|cross-track|`` (m) of a trajectory's scored samples (:func:`on_line`), NaNs (no truth) left
    out: ``[k]`` float64."""
    if not len(trajectory):
        return np.zeros(0)
    ct = np.abs(trajectory[on_line(trajectory[:, 11], length_m), 12])
    return ct[np.isfinite(ct)]


class Projector:
    """Nearest point of a polyline to points that move along it: arc length and signed distance (+ left).

    Searches a window of segments around the last answer (a follower moves a few mm a step), so a point
    near a crossing of the line with itself is matched to the stretch it is on.
    """

    def __init__(self, points: np.ndarray) -> None:
        pts = np.asarray(points, dtype=np.float64)
        ab = np.diff(pts, axis=0)
        lens = np.linalg.norm(ab, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(lens)])
        # plain floats: a handful of segments a step costs less in Python than in numpy
        self.segs = [
            (float(a[0]), float(a[1]), float(d[0]), float(d[1]), float(n), float(c), float(n) * float(n))
            for a, d, n, c in zip(pts[:-1], ab, lens, cum[:-1], strict=True)
        ]
        self.length_m = float(cum[-1])
        self.i = 0

    def project(self, x: float, y: float) -> tuple[float, float]:
        """``(arc length, signed distance)`` of the point ``(x, y)`` (m); beyond either end, along the
        end segment extended."""
        segs = self.segs
        last = len(segs) - 1
        here = self.i
        best_d2, bi, btc, bcross = math.inf, 0, 0.0, 0.0
        for i in range(here - 2 if here > 2 else 0, here + 6 if here + 6 <= last else last + 1):
            ax, ay, dx, dy, _, _, ln2 = segs[i]
            px, py = x - ax, y - ay
            t = (px * dx + py * dy) / ln2
            if t < 0.0:
                tc = t if i == 0 else 0.0
            elif t > 1.0:
                tc = t if i == last else 1.0
            else:
                tc = t
            ex, ey = px - tc * dx, py - tc * dy
            d2 = ex * ex + ey * ey
            if d2 < best_d2:
                best_d2, bi, btc, bcross = d2, i, tc, dx * py - dy * px
        self.i = bi
        seg = segs[bi]
        return seg[5] + btc * seg[4], math.copysign(math.sqrt(best_d2), bcross)


@dataclasses.dataclass
class LineRun:
    """One follower over one line: its metrics, its trajectory ``[n, len(COLUMNS)]``, and the error that
    stopped it (a follower that broke its contract), if any."""

    line: int
    name: str
    completed: bool
    cross_track_rms_m: float
    cross_track_max_m: float
    lost_line_events: int
    distance_m: float
    duration_s: float
    odometry_end_error_m: float
    trajectory: np.ndarray
    error: str | None = None
    #: the line's length along its centreline (m): the end of the scored stretch (:func:`on_line`)
    length_m: float = math.inf

    def metrics(self) -> dict[str, Any]:
        out: dict[str, Any] = {"line": self.name or str(self.line)}
        for k in METRICS:
            v = getattr(self, k)
            out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
        if self.error:
            out["error"] = self.error
        return out


#: called before each placement: (what, line index, pose); on a real floor it asks the operator and waits
PlacePrompt = Callable[[str, int, Pose2D], None]


def calibrate(rig: Rig, config: Config, place_prompt: PlacePrompt | None = None) -> Calibration:
    """The survey's start-up calibration: on line 0's tape 10 cm in, a sweep of ±``calibration_sweep_deg``."""
    pts = np.asarray(config.floor.lines[0].points, dtype=np.float64)
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    pose = line_start_pose(pts, config.robot.ground_sensor_x_m, min(0.1, 0.5 * length))
    if place_prompt is not None:
        place_prompt("calibration", 0, pose)
    rig.robot.place(pose)
    cal, _ = calibrate_for(rig.robot, rig.clock, config)
    return cal


def calibration_key(rig: Rig, config: Config) -> Any | None:
    """What a fresh rig's start-up calibration is a function of, or None where it is not a function of
    anything kept (a robot that is not :attr:`~opencsi.parts.robot.Robot.repeatable`: real, or real time)."""
    robot = rig.robot
    if not robot.repeatable:
        return None
    world_params = getattr(rig.world, "params", None)  # a twin's parameter table (twin.toml)
    return (
        type(robot).__module__,
        type(robot).__qualname__,
        config.seed,
        config.robot,
        config.floor,
        config.survey,
        json.dumps(world_params, sort_keys=True, default=repr),
    )


def clear_calibrations() -> None:
    """Forget the calibrations :func:`drive_floor` kept (a benchmark starts each run as a fresh process
    would)."""
    _CALIBRATIONS.clear()


def drive_line(
    rig: Rig,
    config: Config,
    follower: GuardedFollower,
    calibration: Calibration,
    index: int,
    on_step: OnStep | None = None,
    place_prompt: PlacePrompt | None = None,
) -> LineRun:
    """Drive line ``index`` of the config's floor with ``follower`` (see the module's rules)."""
    line = config.floor.lines[index]
    pts = np.asarray(line.points, dtype=np.float64)
    proj = Projector(pts)
    length = proj.length_m
    s, r = config.survey, config.robot
    robot, clock = rig.robot, rig.clock
    start = line_start_pose(pts, r.ground_sensor_x_m)
    if place_prompt is not None:
        place_prompt("line start", index, start)
    robot.place(start)
    odo0 = Odometry(start, r.speed_mm_s_per_unit, r.wheel_base_m, max_hold_s=robot.coast_s)
    odo0.update(robot.speeds())
    odo = TapeOdometry(odo0, r.ground_sensor_x_m)
    t0 = clock.now()
    follower.reset(calibration, t0_s=t0)  # its errors give line time, as the trajectory's t_s
    lwatch, lost, was_gone = LineWatch(), 0, False
    v_m_s = max(abs(s.speed), 1) * r.speed_mm_s_per_unit / 1000.0
    t_limit = t0 + 4.0 * (length + 0.2) / v_m_s
    rows: list[tuple[float, ...]] = []
    completed, error = False, None
    truth = robot.truth()
    along = 0.0
    # the loop runs once per physics step: everything it calls is bound once here, and the tape test is
    # a function of the reading's two values (the calibration is fixed for the line)
    period, sensor_x, off_tape_m = s.loop_period_s, r.ground_sensor_x_m, s.off_tape_m
    now, sleep, speeds, ground, true_pose = clock.now, clock.sleep, robot.speeds, robot.ground, robot.truth
    if type(clock) is WorldClock and period > 0.0:
        # a twin's clock: its sleep is the world's advance behind two calls and checks of a period that
        # the config has checked already (> 0, finite) on a rig that is open throughout the line
        sleep = clock.world.advance
    odo_update, project, step, set_targets = odo.update, proj.project, follower.step, robot.set_targets
    append, sees_no_tape = rows.append, calibration.sees_no_tape
    no_tape_of: dict[tuple[int, int], bool] = {}
    end_m = length - s.end_tolerance_m
    nan = math.nan
    try:
        while now() < t_limit:
            sleep(period)
            odo_update(speeds())
            g = ground()
            truth = true_pose()
            if truth is not None:
                sx, sy = truth.offset(sensor_x)
                along, cross = project(sx, sy)
                tx, ty, tyaw = truth.x_m, truth.y_m, truth.yaw_rad
            else:
                along, cross = odo.along_m, nan
                tx = ty = tyaw = nan
            key = (g.left, g.right)
            no_tape = no_tape_of.get(key)
            if no_tape is None:
                no_tape = no_tape_of[key] = sees_no_tape(g)
            if no_tape or lwatch.off_since_m is not None:
                gone, lwatch = watch(no_tape, odo.along_m, lwatch, off_tape_m)
            else:
                gone = False  # what watch() answers: on tape, nothing to remember
            near_end = along >= end_m
            if gone and not was_gone and not near_end:
                lost += 1
            was_gone = gone
            left_line = truth is not None and abs(cross) > LOST_M
            if along >= length or (gone and near_end):
                completed = True
            elif not left_line:
                set_targets(*step(g))
            p = odo.odo.pose
            tl, tr = robot.targets
            row = (g.t_s - t0, tx, ty, tyaw, p.x_m, p.y_m, p.yaw_rad, g.left, g.right, tl, tr, along, cross)
            append(row)
            if on_step is not None:
                on_step(rig, index, row)
            if completed or left_line:
                break
    except FollowerError as exc:
        error = str(exc)
    finally:
        robot.stop()
    traj = np.asarray(rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    ct = scored_cross_track(traj, length)
    if not len(ct):
        ct = np.array([math.nan])
    end_err = math.nan
    if truth is not None:
        end_err = math.hypot(odo.odo.pose.x_m - truth.x_m, odo.odo.pose.y_m - truth.y_m)
    return LineRun(
        index,
        line.name,
        completed and error is None,
        float(np.sqrt(np.mean(ct**2))),
        float(np.max(ct)),
        lost,
        float(min(max(along, 0.0), length)),
        float(clock.now() - t0),
        end_err,
        traj,
        error,
        length,
    )


def driving_config(config: Config) -> Config:
    """The config with no radio (the workbench only drives)."""
    return dataclasses.replace(config, radio=dataclasses.replace(config.radio, kind="none"))


def drive_floor(
    config: Config,
    follower: Any,
    name: str,
    lines: list[int] | None = None,
    on_step: OnStep | None = None,
    rig: Rig | None = None,
    place_prompt: PlacePrompt | None = None,
    timing: dict[str, float] | None = None,
) -> list[LineRun]:
    """Drive the floor's lines (all, or ``lines``) with ``follower`` (a built part), on a fresh rig from
    ``config`` (radio none) or on ``rig``. A follower that breaks its contract ends that line's run with its
    error, and the floor's: the later lines are not driven. On a floor without a true pose (a real
    Thymio) the operator is asked to place the robot (``place_prompt``, default: the survey's prompt).

    On a fresh repeatable rig (a twin, no placement prompt, no ``on_step`` hook watching) the start-up
    calibration made before for the same config is reused: its result is the same, and its simulated
    time passes with the robot at rest (no physics steps), so that the lines run exactly as after the
    sweep. ``timing``, if given, receives ``calibration_s``, the rig's clock time the start-up
    calibration took (the lines' times are their runs' ``duration_s``), and ``calibration_reused``."""
    from opencsi.registry import make_rig

    own = rig is None
    rig = make_rig(driving_config(config)) if own else rig
    guarded = GuardedFollower(follower, name)
    out: list[LineRun] = []
    try:
        if place_prompt is None and rig.robot.truth() is None:
            from opencsi.acquisition.survey import operator_prompt as place_prompt
        key = calibration_key(rig, config) if own and place_prompt is None and on_step is None else None
        kept = _CALIBRATIONS.get(key) if key is not None else None
        t_cal = rig.clock.now()
        if kept is not None:
            _CALIBRATIONS.move_to_end(key)
            cal, cal_s = kept
            rig.clock.sleep(cal_s)  # the sweep's time passes: the lines start at the same clock time
        else:
            cal = calibrate(rig, config, place_prompt)
            cal_s = float(rig.clock.now() - t_cal)
            if key is not None:
                _CALIBRATIONS[key] = (cal, cal_s)
                while len(_CALIBRATIONS) > CALIBRATIONS_KEPT:
                    _CALIBRATIONS.popitem(last=False)
        if timing is not None:
            timing["calibration_s"] = cal_s
            timing["calibration_reused"] = kept is not None
        for i in range(len(config.floor.lines)) if lines is None else lines:
            run = drive_line(rig, config, guarded, cal, i, on_step, place_prompt)
            out.append(run)
            if run.error:
                break
    finally:
        if own:
            rig.close()
    return out


def summarize(runs: list[LineRun]) -> dict[str, Any]:
    """The lines' metrics aggregated: completed = all, RMS over all samples, max, sums, end error mean."""
    if not runs:
        return {}
    ct = np.concatenate([scored_cross_track(r.trajectory, r.length_m) for r in runs] or [np.zeros(0)])
    ends = [r.odometry_end_error_m for r in runs if math.isfinite(r.odometry_end_error_m)]
    out = {
        "completed": all(r.completed for r in runs),
        "lines_completed": sum(r.completed for r in runs),
        "lines": len(runs),
        "cross_track_rms_m": float(np.sqrt(np.mean(ct**2))) if len(ct) else None,
        "cross_track_max_m": float(np.max(ct)) if len(ct) else None,
        "lost_line_events": int(sum(r.lost_line_events for r in runs)),
        "distance_m": float(sum(r.distance_m for r in runs)),
        "duration_s": float(sum(r.duration_s for r in runs)),
        "odometry_end_error_m": float(np.mean(ends)) if ends else None,
    }
    errors = [r.error for r in runs if r.error]
    if errors:
        out["error"] = errors[0]
    return out


def write_trajectory(path: Path, run: LineRun) -> Path:
    """One line's trajectory as CSV (:data:`COLUMNS`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for row in run.trajectory:
            w.writerow([f"{v:.6g}" for v in row])
    return path


def safe_name(text: str) -> str:
    """A follower spec or line name as a file name part."""
    keep = [c if c.isalnum() or c in "-_." else "-" for c in text.split(":")[-1] if c]
    return "".join(keep).strip("-.") or "follower"
