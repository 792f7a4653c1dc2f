"""The survey loop: follow each taped line, stop every ``step_m`` of odometric distance, record, save.

Uses only the :class:`~opencsi.parts.robot.Robot`, :class:`~opencsi.parts.radio.Radio` and
:class:`~opencsi.parts.clock.Clock` seams, and the clock for all timing, so it runs unchanged in the twin
and on a real Thymio.

Per line: the robot is placed at the line's start (``place_prompt`` is called first: on a real floor it
asks the operator and waits; in the twin ``Robot.place`` teleports), the odometry starts from the line's
first point and heading, and stop ``k`` comes when the point between the ground sensors has come
``k * step_m`` along the tape by odometry. A stop's position is the line's first point plus odometry along
it: the robot's pose on the tape's tractrix at that arc length (:class:`LineTrack`), and from it the
recorded point (``[survey] record_point``: the antenna by default, where the radio measures), in cm.
The line ends when the tape is gone near the line's nominal length or the odometry has covered it;
the tape gone earlier is a lost line (:class:`~opencsi.errors.SurveyError`). Each stop's log in the
manifest says whether the sensors still saw the tape there (``on_tape``): odometry that runs short puts
the last stops of a long line past the tape's end (on the paper's 5 m lines in the twin: the last ~5).

Resume: the stops of a survey are a fixed plan (line by line, ``k`` = 0, 1, ...) with ids from 0.
``locations.json`` is the commit point; on resume every line with a missing stop is driven again from its
start, and only the stops not yet committed are recorded. (In the twin, placing the robot starts a
deterministic episode, so the re-driven stops fall where they fell before.)
"""

from __future__ import annotations

import dataclasses
import logging
import math
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.acquisition.calibration import calibrate_for
from opencsi.acquisition.follower import Calibration, LineWatch, watch
from opencsi.acquisition.guard import GuardedFollower
from opencsi.acquisition.odometry import Odometry
from opencsi.config import Config, config_to_dict
from opencsi.errors import SurveyError
from opencsi.formats.radiomap import RadioMapFolder
from opencsi.parts.clock import Clock
from opencsi.parts.radio import Radio
from opencsi.parts.robot import Pose2D, Robot
from opencsi.registry import build_follower

log = logging.getLogger(__name__)

#: called before each placement: (what, line index, pose) -> None; on a real floor it asks and waits
PlacePrompt = Callable[[str, int, Pose2D], None]
#: called after each committed stop: (location id, stops planned in all)
OnStop = Callable[[int, int], None]


@dataclasses.dataclass(frozen=True)
class PlannedLine:
    """One line of the plan: its polyline ``[n, 2]`` (m), length, start pose, and its stops' ids."""

    index: int
    points: np.ndarray
    length_m: float
    start: Pose2D
    first_id: int
    n_stops: int
    track: LineTrack


#: a start pose's heading is the chord over this much of the line where the first segment is shorter
HEADING_CHORD_M = 0.02


def line_start_pose(points: np.ndarray, sensor_x_m: float, along_m: float = 0.0) -> Pose2D:
    """The axle pose that puts the point between the ground sensors ``along_m`` down the line, heading
    along it: down the first segment where that is at least ``along_m`` and :data:`HEADING_CHORD_M` long
    (every polyline floor's first segment), else at the arc length ``along_m`` along the polyline,
    heading along the chord over :data:`HEADING_CHORD_M` there (a traced line's short segments)."""
    pts = np.asarray(points, dtype=float)
    p0, p1 = pts[0], pts[1]
    d = p1 - p0
    first = float(np.linalg.norm(d))
    if along_m <= first and first >= HEADING_CHORD_M:
        yaw = math.atan2(d[1], d[0])
        u = d / first
        c = p0 + along_m * u
    else:
        s0 = max(along_m - 0.5 * HEADING_CHORD_M, 0.0)
        a = np.array(polyline_point(pts, s0))
        b = np.array(polyline_point(pts, s0 + HEADING_CHORD_M))
        u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
        yaw = math.atan2(u[1], u[0])
        c = np.array(polyline_point(pts, along_m))
    return Pose2D(float(c[0] - sensor_x_m * u[0]), float(c[1] - sensor_x_m * u[1]), yaw)


def polyline_point(points: np.ndarray, s_m: float) -> tuple[float, float]:
    """The point at arc length ``s_m`` along a polyline ``[n, 2]`` (extended straight beyond both ends)."""
    pts = np.asarray(points, dtype=np.float64)
    seg = np.diff(pts, axis=0)
    lens = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lens)])
    i = int(np.clip(np.searchsorted(cum, s_m, side="right") - 1, 0, len(seg) - 1))
    u = seg[i] / lens[i]
    q = pts[i] + (s_m - cum[i]) * u
    return float(q[0]), float(q[1])


def polyline_project(points: np.ndarray, xy: tuple[float, float]) -> tuple[float, float]:
    """Arc length of the nearest polyline point to ``xy``, and the distance to it (metres)."""
    pts = np.asarray(points, dtype=np.float64)
    a, b = pts[:-1], pts[1:]
    ab = b - a
    lens = np.linalg.norm(ab, axis=1)
    p = np.asarray(xy, dtype=np.float64)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(lens**2, 1e-30), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    i = int(np.argmin(d))
    return float(np.concatenate([[0.0], np.cumsum(lens)])[i] + t[i] * lens[i]), float(d[i])


@dataclasses.dataclass(frozen=True)
class LineTrack:
    """Where the robot stands when the point between its sensors is at arc length ``s`` of a line.

    A robot that follows the tape keeps that point on it; its axle midpoint trails ``sensor_x_m`` behind
    along the tractrix of the tape (the axle moves only along the heading, which points from the axle to
    the sensor point). Integrated once per line at ``ds_m`` steps, the tape extended straight past both
    ends.

    Attributes:
        s_m: ``[n]`` arc lengths of the sensor point.
        axle_m: ``[n, 2]`` the axle midpoint there.
        yaw_rad: ``[n]`` the heading there (unwrapped).
    """

    s_m: np.ndarray
    axle_m: np.ndarray
    yaw_rad: np.ndarray

    @classmethod
    def build(
        cls, points: np.ndarray, sensor_x_m: float, ds_m: float = 0.001, extend_m: float = 0.5
    ) -> LineTrack:
        pts = np.asarray(points, dtype=np.float64)
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        s = np.arange(0.0, length + extend_m + ds_m / 2, ds_m)
        p = np.array([polyline_point(pts, float(v)) for v in s])
        axle = np.empty_like(p)
        d0 = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
        axle[0] = p[0] - sensor_x_m * d0
        for i in range(1, len(s)):
            u = p[i - 1] - axle[i - 1]
            u /= np.linalg.norm(u)
            axle[i] = axle[i - 1] + u * float(np.dot(u, p[i] - p[i - 1]))
            # keep the axle exactly sensor_x_m behind (the discrete step drifts by O(ds^2))
            v = p[i] - axle[i]
            axle[i] = p[i] - sensor_x_m * v / np.linalg.norm(v)
        d = p - axle
        return cls(s, axle, np.unwrap(np.arctan2(d[:, 1], d[:, 0])))

    def pose(self, s_m: float) -> Pose2D:
        """The robot's pose (axle midpoint, heading) with its sensor point at arc length ``s_m``."""
        s = min(max(s_m, float(self.s_m[0])), float(self.s_m[-1]))
        return Pose2D(
            float(np.interp(s, self.s_m, self.axle_m[:, 0])),
            float(np.interp(s, self.s_m, self.axle_m[:, 1])),
            float(np.interp(s, self.s_m, self.yaw_rad)),
        )


class TapeOdometry:
    """Odometry plus the distance the point between the ground sensors has come along the tape.

    That point follows the tape, so its forward travel is the arc length along the line; stops come every
    ``step_m`` of it and a stop's position is the line's point at that arc length (the first point plus
    odometry along the line, docs/reference.md §1). Forward travel only: the component of the point's motion
    along the robot's heading, so that standing still or turning on the spot adds nothing.
    """

    def __init__(self, odo: Odometry, sensor_x_m: float) -> None:
        self.odo = odo
        self.sensor_x_m = sensor_x_m
        self.along_m = 0.0
        self._pt = odo.pose.offset(sensor_x_m)

    def update(self, speeds) -> None:
        p = self.odo.update(speeds)
        # the sensor point (Pose2D.offset(sensor_x_m), its arithmetic) and its forward travel, one cos/sin
        c, s = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
        f = self.sensor_x_m
        pt = (p.x_m + c * f, p.y_m + s * f)
        self.along_m += (pt[0] - self._pt[0]) * c + (pt[1] - self._pt[1]) * s
        self._pt = pt


def plan(config: Config) -> list[PlannedLine]:
    """The survey's fixed plan: stops at ``k * step_m`` for ``k = 0 .. floor(length / step)`` per line."""
    step = config.survey.step_m
    if not step > 0:
        raise SurveyError(f"{config.source or '<config>'}: survey.step_m must be > 0, got {step}")
    out, next_id = [], 0
    for i, line in enumerate(config.floor.lines):
        pts = np.asarray(line.points, dtype=np.float64)
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        n = int(math.floor(length / step + 1e-9)) + 1
        out.append(
            PlannedLine(
                i,
                pts,
                length,
                line_start_pose(pts, config.robot.ground_sensor_x_m),
                next_id,
                n,
                LineTrack.build(pts, config.robot.ground_sensor_x_m),
            )
        )
        next_id += n
    return out


def _pose_list(p: Pose2D | None) -> list[float] | None:
    return None if p is None else [p.x_m, p.y_m, p.yaw_rad]


@dataclasses.dataclass
class SurveyResult:
    """What a survey did: committed stop ids (this run), and per-stop logs (all re-driven stops)."""

    recorded: list[int]
    stops: dict[int, dict[str, Any]]
    calibration: Calibration
    line_end_error_m: dict[int, float]


class Survey:
    """One survey into a radio map folder.

    Args:
        robot, radio, clock: the rig's seams.
        config: the run's configuration (its ``[floor]`` lines are the plan, ``[survey]`` the loop).
        out_dir: the radio map folder (created; or, with ``resume``, opened).
        resume: go on with an existing folder from its last complete stop.
        place_prompt: called before each placement (see :data:`PlacePrompt`); default: nothing.
        on_stop: called after each committed stop (progress bars).
        code_version: written to the manifest.
        follower: the line follower (``reset(calibration)``, ``step(reading) -> (left, right)``); default:
            the one ``[follower]`` configures (:func:`opencsi.registry.build_follower`). Reset at each
            line's start; a follower that breaks its contract stops the robot with a
            :class:`~opencsi.errors.FollowerError` (the stops so far are in the manifest).
    """

    def __init__(
        self,
        robot: Robot,
        radio: Radio,
        clock: Clock,
        config: Config,
        out_dir: Path | str,
        *,
        resume: bool = False,
        place_prompt: PlacePrompt | None = None,
        on_stop: OnStop | None = None,
        code_version: str = "",
        follower: Any = None,
    ) -> None:
        if radio is None:
            raise SurveyError(
                f"{config.source or '<config>'}: radio.kind: a survey records CSI at every stop and needs a "
                "radio; kind = 'none' makes a rig for driving only"
            )
        self.robot, self.radio, self.clock, self.config = robot, radio, clock, config
        self.out_dir = Path(out_dir)
        self.plan = plan(config)
        self.n_planned = sum(line.n_stops for line in self.plan)
        self.place_prompt = place_prompt or (lambda what, i, pose: None)
        self.on_stop = on_stop or (lambda i, n: None)
        self.follower = GuardedFollower(
            build_follower(config) if follower is None else follower, config.follower.kind
        )
        if resume:
            self.folder = RadioMapFolder.open(self.out_dir)
            m = self.folder.manifest()
            if m.get("config") is not None and m["config"] != config_to_dict(config):
                raise SurveyError(
                    f"{self.out_dir}: the manifest's config differs from this run's; resume with "
                    "the same config file or survey into a new folder"
                )
        else:
            self.folder = RadioMapFolder.create(
                self.out_dir,
                {
                    "kind": "opencsi-survey",
                    "config": config_to_dict(config),
                    "seed": config.seed,
                    "code_version": code_version,
                    "position_point": self._point_name(),
                    "planned_stops": self.n_planned,
                    "stops": {},
                    "complete": False,
                },
            )
        self.scratch = self.out_dir / ".recording"

    # -------------------------------------------------------------------------------------- helpers

    def _place(self, what: str, line: int, pose: Pose2D) -> None:
        self.place_prompt(what, line, pose)
        self.robot.place(pose)

    def _sensor_point(self, p: Pose2D) -> tuple[float, float]:
        return p.offset(self.config.robot.ground_sensor_x_m)

    def _recorded_offset_m(self) -> tuple[float, float]:
        """(forward, left) of the recorded point on the robot, from the axle midpoint."""
        if self.config.survey.record_point == "sensors":
            return (self.config.robot.ground_sensor_x_m, 0.0)
        fwd, left, _ = self.config.channel.antenna_offset_m
        return (float(fwd), float(left))

    def _point_name(self) -> str:
        fwd, left = self._recorded_offset_m()
        what = "the antenna" if self.config.survey.record_point == "antenna" else "between the ground sensors"
        return f"{what}: {fwd:.4f} m ahead of and {left:.4f} m left of the axle midpoint"

    def _odometry(self, start: Pose2D) -> Odometry:
        r = self.config.robot
        odo = Odometry(start, r.speed_mm_s_per_unit, r.wheel_base_m, max_hold_s=self.robot.coast_s)
        odo.update(self.robot.speeds())
        return odo

    def calibrate(self) -> Calibration:
        """Place the robot on line 0's tape, sweep, return the levels (also written to the manifest)."""
        line = self.plan[0]
        along = min(0.1, 0.5 * line.length_m)
        self._place(
            "calibration", 0, line_start_pose(line.points, self.config.robot.ground_sensor_x_m, along)
        )
        where = f"{self.config.source or '<config>'}: calibration on line {line.index}"
        cal, samples = calibrate_for(self.robot, self.clock, self.config, where=where)
        log.info("calibration: white %s black %s from %d readings", cal.white, cal.black, len(samples))
        return cal

    # ------------------------------------------------------------------------------------------ run

    def run(self) -> SurveyResult:
        """Survey every line with a missing stop; returns what was done. The motors are stopped at the end."""
        done = set(self.folder.locations())
        todo = [
            line
            for line in self.plan
            if any(i not in done for i in range(line.first_id, line.first_id + line.n_stops))
        ]
        stops: dict[int, dict[str, Any]] = {}
        recorded: list[int] = []
        end_err: dict[int, float] = {}
        cal = None
        try:
            if todo:
                cal = self.calibrate()
                self.folder.update_manifest(
                    {
                        "calibration": {
                            "white": list(cal.white),
                            "black": list(cal.black),
                            "centred": list(cal.centred),
                        }
                    }
                )
            for line in todo:
                try:
                    err = self._survey_line(line, cal, done, stops, recorded)
                except SurveyError:
                    self._write_logs(stops)
                    raise
                end_err[line.index] = err
                self._write_logs(stops)
        finally:
            self.robot.stop()
            shutil.rmtree(self.scratch, ignore_errors=True)
        if len(self.folder.locations()) == self.n_planned:
            self.folder.update_manifest({"complete": True})
        return SurveyResult(recorded, stops, cal, end_err)

    def _write_logs(self, stops: dict[int, dict[str, Any]]) -> None:
        m = self.folder.manifest()
        logged = dict(m.get("stops", {}))
        logged.update({str(k): v for k, v in stops.items()})
        self.folder.update_manifest({"stops": dict(sorted(logged.items(), key=lambda kv: int(kv[0])))})

    def _settle(self, odo: TapeOdometry) -> None:
        t_end = self.clock.now() + self.config.survey.settle_s
        while self.clock.now() < t_end - 1e-9:
            self.clock.sleep(self.config.survey.loop_period_s)
            odo.update(self.robot.speeds())

    def _survey_line(
        self,
        line: PlannedLine,
        cal: Calibration,
        done: set[int],
        stops: dict[int, dict[str, Any]],
        recorded: list[int],
    ) -> float:
        """Follow one line, recording at every planned stop; the odometry error at its last stop (m)."""
        s = self.config.survey
        self._place("line start", line.index, line.start)
        first = line.points[0]
        d = line.points[1] - first
        odo = TapeOdometry(
            self._odometry(Pose2D(float(line.start.x_m), float(line.start.y_m), math.atan2(d[1], d[0]))),
            self.config.robot.ground_sensor_x_m,
        )
        lwatch = LineWatch()
        t_start = self.clock.now()
        self.follower.reset(cal, t0_s=t_start)  # its errors give the line's time
        k = 0
        # generous time limit: the line at a quarter of the base speed, plus every stop's dwell
        v_m_s = max(s.speed, 1) * self.config.robot.speed_mm_s_per_unit / 1000.0
        t_limit = t_start + 4.0 * (line.length_m + 0.2) / v_m_s + line.n_stops * (s.settle_s + 60.0)
        while True:
            if k < line.n_stops and odo.along_m >= k * s.step_m - 1e-9:
                self.robot.stop()
                self._settle(odo)
                self._stop(line, k, odo, done, stops, recorded, cal)
                k += 1
                if k >= line.n_stops and line.length_m - odo.along_m < s.step_m:
                    break
                continue
            if odo.along_m > line.length_m + s.end_tolerance_m:
                break
            gone, lwatch = self._follow_step(line, cal, odo, lwatch, k)
            if gone:
                break
            if self.clock.now() > t_limit:
                self.robot.stop()
                raise SurveyError(
                    f"line {line.index}: no progress within {t_limit - t_start:.0f} s "
                    f"({odo.along_m:.3f} m of {line.length_m:.3f} m); check the robot, resume"
                )
        self.robot.stop()
        if k < line.n_stops:
            raise SurveyError(
                f"line {line.index} ended after {k} of {line.n_stops} stops at "
                f"{odo.along_m:.3f} m odometric of {line.length_m:.3f} m: the tape is shorter "
                "than the config says; fix [[floor.lines]] and resume"
            )
        return _line_end_error_m(stops.get(line.first_id + line.n_stops - 1, {}))

    def _follow_step(
        self, line: PlannedLine, cal: Calibration, odo: TapeOdometry, lwatch: LineWatch, k: int
    ) -> tuple[bool, LineWatch]:
        """One control period along the line: whether the tape ended (a loss short of its end raises)."""
        s = self.config.survey
        self.clock.sleep(s.loop_period_s)
        odo.update(self.robot.speeds())
        g = self.robot.ground()
        gone, lwatch = watch(cal.sees_no_tape(g), odo.along_m, lwatch, s.off_tape_m)
        if gone:
            if odo.along_m < line.length_m - s.end_tolerance_m:
                self.robot.stop()
                raise SurveyError(
                    f"lost the tape of line {line.index} after {odo.along_m:.3f} m of "
                    f"{line.length_m:.3f} m (stop {k} of {line.n_stops}); put the robot back on the line "
                    f"and resume with --resume"
                )
            return True, lwatch
        try:
            targets = self.follower.step(g)
        except SurveyError:
            self.robot.stop()
            raise
        self.robot.set_targets(*targets)
        return False, lwatch

    def _stop(
        self,
        line: PlannedLine,
        k: int,
        odo: TapeOdometry,
        done: set[int],
        stops: dict[int, dict[str, Any]],
        recorded: list[int],
        cal: Calibration,
    ) -> None:
        loc_id = line.first_id + k
        fwd, left = self._recorded_offset_m()
        # the line's first point plus odometry along it: the robot's pose when its sensor point has come
        # that far along the tape, and the recorded point on the robot from there
        x_m, y_m = line.track.pose(odo.along_m).offset(fwd, left)
        truth = self.robot.truth()
        ground = self.robot.ground()
        # both sensors white at a stop: the robot stands past the tape's end (the odometry runs short)
        on_tape = not cal.sees_no_tape(ground)
        entry: dict[str, Any] = {
            "line": line.index,
            "k": k,
            "along_m": odo.along_m,
            "odometry_m": odo.odo.distance_m,
            "odometry_pose": _pose_list(odo.odo.pose),
            # reading gaps on this line so far (link outages), each held only Robot.coast_s: a stop after
            # one rests on that estimate
            "odometry_gaps_s": [round(g, 3) for _, g in odo.odo.gaps],
            "position_cm": [100.0 * x_m, 100.0 * y_m],
            "true_pose": _pose_list(truth),
            "true_position_cm": None,
            "true_along_m": None,
            "true_off_tape_m": None,
            "t_s": self.clock.now(),
            "ground": [ground.left, ground.right],
            "on_tape": on_tape,
        }
        if truth is not None:
            t_along, t_off = polyline_project(line.points, self._sensor_point(truth))
            tp = truth.offset(fwd, left)
            entry.update(
                true_position_cm=[100.0 * tp[0], 100.0 * tp[1]], true_along_m=t_along, true_off_tape_m=t_off
            )
        stops[loc_id] = entry
        if loc_id in done:
            return
        rec = self.radio.record(self.config.survey.subframes_per_stop, self.scratch, recording_id=loc_id)
        self.folder.add_location(
            loc_id, (100.0 * x_m, 100.0 * y_m), rec.ce_path, rec.else_path, rec.info_path
        )
        done.add(loc_id)
        recorded.append(loc_id)
        if len(recorded) % 50 == 0:
            self._write_logs(stops)
        self.on_stop(loc_id, self.n_planned)


def _line_end_error_m(last: dict[str, Any]) -> float:
    """The odometry error (m) at a line's last stop record; NaN without the true position."""
    return (
        float("nan")
        if last.get("true_position_cm") is None
        else float(math.hypot(*np.subtract(last["position_cm"], last["true_position_cm"])) / 100.0)
    )


def operator_prompt(what: str, line: int, pose) -> None:
    """Ask the operator to put the robot down (a real floor) and wait for Enter."""
    print(
        f"\nPlace the robot for the {what} of line {line}: axle midpoint at x = {pose.x_m:.3f} m, "
        f"y = {pose.y_m:.3f} m, heading {pose.yaw_rad:.3f} rad (along the tape, sensors on its start). "
        "Press Enter when it stands there.",
        file=sys.stderr,
        flush=True,
    )
    sys.stdin.readline()
