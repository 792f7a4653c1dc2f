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

A follower's own time: each ``step`` call's wall time is measured (:class:`StepRules`); by default it is
reported only and the simulated world waits for the follower (the run stays deterministic); in the
real-loop mode a call over its budget holds the previous targets for the periods it overran, as the
robot's loop would; a call over the hard limit is a :class:`~opencsi.errors.FollowerError`. Ctrl-C ends
the line as it stands (``interrupted``) and the floor with it.

Times are line time: the trajectory's ``t_s``, a follower error's ``t = ...`` and ``duration_s`` count
from the line's start (the robot placed, the follower reset), not from the rig's start (the start-up
calibration before line 0 is not in them).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import time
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

log = logging.getLogger(__name__)

#: the sensor point this far from the tape's centreline has left the line (a Thymio's half width)
LOST_M = 0.06
#: the longest one follower call may take (s) before the run stops it: 500 control periods of 10 ms; a
#: follower that slow would leave the tape long before it answered on the robot
STEP_LIMIT_S = 5.0
#: a call this many budgets long is warned of as it happens (a loaded machine delays the odd call of any
#: follower a few budgets: 16 ms of 10 for pid on two shared cores)
SLOW_WARN_BUDGETS = 10.0
#: a start-up calibration whose tape contrast ``(white - black) / white`` is under this on a sensor is
#: warned of: black tape on white gives 0.88 on a real Thymio and 0.85-1.00 on the twin's floors
#: (docs/reference.md §2; :data:`opencsi.acquisition.calibration.MIN_TAPE_CONTRAST` refuses under 0.5), so
#: under 0.7 a follower tuned on black tape sees a line a fifth fainter than it expects or worse
LOW_CONTRAST = 0.7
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
    #: why the line ended, in words ("reached the line's end", "left the line: ...")
    ended: str = ""
    #: each follower call's wall time (s), ``[k]``
    step_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    #: calls over the step budget in the real-loop mode (each held the previous targets while it ran)
    late_steps: int = 0
    #: Ctrl-C ended the line
    interrupted: bool = False

    def metrics(self) -> dict[str, Any]:
        out: dict[str, Any] = {"line": self.name or str(self.line)}
        for k in METRICS:
            v = getattr(self, k)
            out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
        out["ended"] = self.ended
        if self.late_steps:
            out["late_steps"] = self.late_steps
        if self.interrupted:
            out["interrupted"] = True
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


@dataclasses.dataclass(frozen=True)
class StepRules:
    """How a follower's own time counts (each ``step`` call's wall time, measured by ``timer``).

    ``budget_s``: what one call may take (None: the control period, ``[survey] loop_period_s``); a call
    over it is counted (``over_budget``). ``real_loop``: the robot's loop, which waits for its follower: a
    call that took ``d`` holds the previous wheel targets for the ``ceil(d / period) - 1`` steps it overran
    (the follower is not asked meanwhile) and its answer lands after them; off (the default), the
    simulated world waits for the follower and stays deterministic. ``limit_s``: a call longer than this
    is a :class:`~opencsi.errors.FollowerError` (checked as the call returns). ``timer``: seconds
    (``time.perf_counter``; a test injects the durations).
    """

    budget_s: float | None = None
    real_loop: bool = False
    limit_s: float = STEP_LIMIT_S
    timer: Callable[[], float] = time.perf_counter


@dataclasses.dataclass
class _Line:
    """One line's loop state: the run's bookkeeping between :func:`drive_line`'s steps."""

    rows: list = dataclasses.field(default_factory=list)
    step_s: list = dataclasses.field(default_factory=list)
    completed: bool = False
    left_line: bool = False
    lost: int = 0
    was_gone: bool = False
    lwatch: LineWatch = dataclasses.field(default_factory=LineWatch)
    along: float = 0.0
    cross: float = 0.0
    truth: Any = None
    hold: int = 0
    pending: tuple[int, int] | None = None
    late: int = 0
    warned: bool = False


def _ask(state: _Line, g, follower: GuardedFollower, set_targets, rules: StepRules, period_s: float) -> None:
    """One step of the follower, timed; in the real-loop mode a late answer waits out its overrun."""
    if state.hold:
        state.hold -= 1
        if not state.hold and state.pending is not None:
            set_targets(*state.pending)
            state.pending = None
        return
    t0 = rules.timer()
    value = follower.step(g)
    took = rules.timer() - t0
    name = follower.name
    state.step_s.append(took)
    budget = period_s if rules.budget_s is None else rules.budget_s
    if took > rules.limit_s:
        raise FollowerError(
            f"follower {name!r} took {took:.2f} s for step {follower.steps} (t = {g.t_s - follower.t0_s:.2f} "
            f"s), over the {rules.limit_s:g} s a call may take (--step-limit-s); the robot's loop runs every "
            f"{period_s * 1000:g} ms"
        )
    if took > SLOW_WARN_BUDGETS * budget and not state.warned:  # not the odd late call of a loaded machine
        state.warned = True
        log.warning(
            "follower %r took %.3f s for one step, %.0f times its %.3f s budget: the robot would get it late "
            "(--real-loop scores it so)",
            name,
            took,
            took / budget,
            budget,
        )
    if rules.real_loop and took > budget:
        state.late += 1
        state.hold = max(math.ceil(took / period_s) - 1, 0)
        if state.hold:
            state.pending = value
            return
    set_targets(*value)


def _start_line(rig: Rig, config: Config, index: int, place_prompt: PlacePrompt | None):
    """Place the robot at line ``index``'s start: its projector and the odometry started there."""
    line = config.floor.lines[index]
    pts = np.asarray(line.points, dtype=np.float64)
    r = config.robot
    start = line_start_pose(pts, r.ground_sensor_x_m)
    if place_prompt is not None:
        place_prompt("line start", index, start)
    rig.robot.place(start)
    odo0 = Odometry(start, r.speed_mm_s_per_unit, r.wheel_base_m, max_hold_s=rig.robot.coast_s)
    odo0.update(rig.robot.speeds())
    return line, Projector(pts), TapeOdometry(odo0, r.ground_sensor_x_m)


def drive_line(
    rig: Rig,
    config: Config,
    follower: GuardedFollower,
    calibration: Calibration,
    index: int,
    on_step: OnStep | None = None,
    place_prompt: PlacePrompt | None = None,
    rules: StepRules | None = None,
) -> LineRun:
    """Drive line ``index`` of the config's floor with ``follower`` (see the module's rules; its own time
    counted by ``rules``). Ctrl-C ends the line as it stands (``interrupted``)."""
    line, proj, odo = _start_line(rig, config, index, place_prompt)
    s, robot, clock = config.survey, rig.robot, rig.clock
    rules = rules or StepRules()
    t0 = clock.now()
    follower.reset(calibration, t0_s=t0)  # its errors give line time, as the trajectory's t_s
    v_m_s = max(abs(s.speed), 1) * config.robot.speed_mm_s_per_unit / 1000.0
    t_limit = t0 + 4.0 * (proj.length_m + 0.2) / v_m_s
    state, error, interrupted = _Line(truth=robot.truth()), None, False
    try:
        _loop(rig, config, follower, calibration, index, proj, odo, state, t0, t_limit, on_step, rules)
    except FollowerError as exc:
        error = str(exc)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        robot.stop()
    return _line_run(index, line.name, proj.length_m, odo, state, error, interrupted, clock.now() - t0)


def _loop(rig, config, follower, calibration, index, proj, odo, state: _Line, t0, t_limit, on_step, rules):
    """The line's control loop, once per ``[survey] loop_period_s`` until the line ends."""
    s, robot, clock = config.survey, rig.robot, rig.clock
    period, sensor_x, off_tape_m = s.loop_period_s, config.robot.ground_sensor_x_m, s.off_tape_m
    now, sleep, speeds, ground, true_pose = clock.now, clock.sleep, robot.speeds, robot.ground, robot.truth
    if type(clock) is WorldClock and period > 0.0:
        # a twin's clock: its sleep is the world's advance behind two calls and checks of a period that
        # the config has checked already (> 0, finite) on a rig that is open throughout the line
        sleep = clock.world.advance
    # the tape test is a function of the reading's two values (the calibration is fixed for the line)
    no_tape_of: dict[tuple[int, int], bool] = {}
    end_m, length, nan = proj.length_m - s.end_tolerance_m, proj.length_m, math.nan
    while now() < t_limit:
        sleep(period)
        odo.update(speeds())
        g = ground()
        state.truth = truth = true_pose()
        if truth is not None:
            state.along, state.cross = proj.project(*truth.offset(sensor_x))
            tx, ty, tyaw = truth.x_m, truth.y_m, truth.yaw_rad
        else:
            state.along, state.cross, tx, ty, tyaw = odo.along_m, nan, nan, nan, nan
        key = (g.left, g.right)
        no_tape = no_tape_of.get(key)
        if no_tape is None:
            no_tape = no_tape_of[key] = calibration.sees_no_tape(g)
        gone = False  # what watch() answers on tape with nothing to remember
        if no_tape or state.lwatch.off_since_m is not None:
            gone, state.lwatch = watch(no_tape, odo.along_m, state.lwatch, off_tape_m)
        near_end = state.along >= end_m
        state.lost += gone and not state.was_gone and not near_end
        state.was_gone = gone
        state.left_line = truth is not None and abs(state.cross) > LOST_M
        if state.along >= length or (gone and near_end):
            state.completed = True
        elif not state.left_line:
            _ask(state, g, follower, robot.set_targets, rules, period)
        p = odo.odo.pose
        tl, tr = robot.targets
        row = (
            g.t_s - t0,
            tx,
            ty,
            tyaw,
            p.x_m,
            p.y_m,
            p.yaw_rad,
            g.left,
            g.right,
            tl,
            tr,
            state.along,
            state.cross,
        )
        state.rows.append(row)
        if on_step is not None:
            on_step(rig, index, row)
        if state.completed or state.left_line:
            return


def _ended(state: _Line, error: str | None, interrupted: bool, length_m: float) -> str:
    """Why a line ended, in words (metrics' ``ended``)."""
    if interrupted:
        return "interrupted (Ctrl-C)"
    if error:
        return "the follower broke its contract"
    if state.completed:
        return "reached the line's end"
    t = state.rows[-1][0] if state.rows else 0.0
    if state.left_line:
        return (
            f"left the line: {100 * abs(state.cross):.1f} cm off the tape at {max(state.along, 0.0):.2f} of "
            f"{length_m:.2f} m, t = {t:.1f} s"
        )
    return f"out of time at {max(state.along, 0.0):.2f} of {length_m:.2f} m, t = {t:.1f} s"


def _line_run(index, name, length, odo, state: _Line, error, interrupted, duration_s) -> LineRun:
    traj = np.asarray(state.rows, dtype=np.float64).reshape(-1, len(COLUMNS))
    ct = scored_cross_track(traj, length)
    if not len(ct):
        ct = np.array([math.nan])
    end_err, truth = math.nan, state.truth
    if truth is not None:
        end_err = math.hypot(odo.odo.pose.x_m - truth.x_m, odo.odo.pose.y_m - truth.y_m)
    return LineRun(
        index,
        name,
        state.completed and error is None and not interrupted,
        float(np.sqrt(np.mean(ct**2))),
        float(np.max(ct)),
        state.lost,
        float(min(max(state.along, 0.0), length)),
        float(duration_s),
        end_err,
        traj,
        error,
        length,
        ended=_ended(state, error, interrupted, length),
        step_s=np.asarray(state.step_s, dtype=np.float64),
        late_steps=state.late,
        interrupted=interrupted,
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
    timing: dict[str, Any] | None = None,
    rules: StepRules | None = None,
) -> list[LineRun]:
    """Drive the floor's lines (all, or ``lines``) with ``follower`` (a built part), on a fresh rig from
    ``config`` (radio none) or on ``rig``. A follower that breaks its contract ends that line's run with its
    error, and the floor's: the later lines are not driven (nor after Ctrl-C). On a floor without a true
    pose (a real Thymio) the operator is asked to place the robot (``place_prompt``, default: the survey's
    prompt). ``rules``: how the follower's own time counts (:class:`StepRules`).

    On a fresh repeatable rig (a twin, no placement prompt, no ``on_step`` hook watching) the start-up
    calibration made before for the same config is reused: its result is the same, and its simulated
    time passes with the robot at rest (no physics steps), so that the lines run exactly as after the
    sweep. ``timing``, if given, receives ``calibration_s``, the rig's clock time the start-up
    calibration took (the lines' times are their runs' ``duration_s``), ``calibration_reused`` and
    ``calibration`` (:func:`calibration_levels`)."""
    from opencsi.registry import make_rig

    own = rig is None
    rig = make_rig(driving_config(config)) if own else rig
    guarded = GuardedFollower(follower, name)
    out: list[LineRun] = []
    try:
        if place_prompt is None and rig.robot.truth() is None:
            from opencsi.acquisition.survey import operator_prompt as place_prompt
        fresh = own and place_prompt is None and on_step is None
        cal, cal_s, reused = _start_up_calibration(rig, config, place_prompt, fresh)
        if timing is not None:
            timing.update(calibration_s=cal_s, calibration_reused=reused, calibration=calibration_levels(cal))
        for i in range(len(config.floor.lines)) if lines is None else lines:
            run = drive_line(rig, config, guarded, cal, i, on_step, place_prompt, rules)
            out.append(run)
            if run.error or run.interrupted:
                break
    finally:
        if own:
            rig.close()
    return out


def _start_up_calibration(
    rig: Rig, config: Config, place_prompt: PlacePrompt | None, fresh: bool
) -> tuple[Calibration, float, bool]:
    """The start-up calibration, its clock time and whether it was one kept from before (a ``fresh``
    repeatable rig: :func:`drive_floor`)."""
    key = calibration_key(rig, config) if fresh else None
    kept = _CALIBRATIONS.get(key) if key is not None else None
    if kept is not None:
        _CALIBRATIONS.move_to_end(key)
        cal, cal_s = kept
        rig.clock.sleep(cal_s)  # the sweep's time passes: the lines start at the same clock time
        return cal, cal_s, True
    t_cal = rig.clock.now()
    cal = calibrate(rig, config, place_prompt)
    cal_s = float(rig.clock.now() - t_cal)
    if key is not None:
        _CALIBRATIONS[key] = (cal, cal_s)
        while len(_CALIBRATIONS) > CALIBRATIONS_KEPT:
            _CALIBRATIONS.popitem(last=False)
    return cal, cal_s, False


def calibration_levels(cal: Calibration) -> dict[str, Any]:
    """A start-up calibration as data: per sensor ``[left, right]`` its ``white`` and ``black`` level
    (``prox.ground.delta``), the tape ``contrast`` ``(white - black) / white`` (the sweep's measure,
    :mod:`opencsi.acquisition.calibration`), the ``centred`` level, and ``low_contrast``: the sensors whose
    contrast is under :data:`LOW_CONTRAST`."""
    contrast = [(w - b) / w if w > 0 else 0.0 for w, b in zip(cal.white, cal.black, strict=True)]
    return {
        "white": [round(float(v), 1) for v in cal.white],
        "black": [round(float(v), 1) for v in cal.black],
        "contrast": [round(c, 3) for c in contrast],
        "centred": [round(float(v), 3) for v in cal.centred],
        "low_contrast": [
            side for side, c in zip(("left", "right"), contrast, strict=True) if c < LOW_CONTRAST
        ],
    }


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


def step_times(step_s: np.ndarray, budget_s: float) -> dict[str, Any]:
    """A follower's call times (s, ``[k]``) summed up: ``calls``, ``median_s``, ``p99_s``, ``max_s``, the
    ``budget_s`` and how many calls went ``over_budget``."""
    t = np.asarray(step_s, dtype=np.float64)
    if not t.size:
        return {
            "calls": 0,
            "median_s": None,
            "p99_s": None,
            "max_s": None,
            "budget_s": budget_s,
            "over_budget": 0,
        }
    return {
        "calls": int(t.size),
        "median_s": float(np.median(t)),
        "p99_s": float(np.percentile(t, 99)),
        "max_s": float(t.max()),
        "budget_s": float(budget_s),
        "over_budget": int((t > budget_s).sum()),
    }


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
