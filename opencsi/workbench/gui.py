"""``opencsi follow --gui``: the followers on PyBullet's GUI, in real time (one after another).

Needs a display (``DISPLAY`` or ``WAYLAND_DISPLAY``; under ``xvfb-run`` too); without one it is a clear
error, not a crash. The run is the same as without the GUI (the same world, steps and seeds), paced to
the wall clock (``--gui-speed`` times real time), with the camera following the robot. Metrics are
printed; ``--gui`` writes no files (run without it to score). One follower on one floor a run: PyBullet opens
its GUI once a process (a second connection hangs).

The window (:class:`GuiView`) shows the scene alone: PyBullet's side panes (its parameter sliders and the
camera's RGB, depth and segmentation previews) are off; the tape's centrelines are drawn on the floor, the
two ground sensors' spots follow the robot, and a line of text over the robot gives the follower, the
floor's line, the line's time and the cross-track error. Keys: **space** pauses and resumes, **n** (while
paused) runs one loop step, **c** re-centres the camera on the robot each step (on by default: off lets
the mouse move the camera).
"""

from __future__ import annotations

import math
import os
from typing import Any

from opencsi.errors import ConfigError

#: key codes (PyBullet's getKeyboardEvents: ASCII for printable keys)
KEY_PAUSE, KEY_STEP, KEY_CAMERA = ord(" "), ord("n"), ord("c")
#: the overlay (spots, text) is redrawn at most this often (s of wall time): debug items cost a round trip
REDRAW_S = 1.0 / 30.0
#: the centreline is drawn in at most this many segments a line (the GUI draws each as one debug line)
MAX_SEGMENTS = 400
#: the text's colour: a saturated orange reads over the black tape and the white floor alike (black text
#: vanished over the tape; PyBullet's debug text has no background)
TEXT_RGB = (0.95, 0.35, 0.0)


def x_server_answers(display: str, timeout_s: float = 1.0) -> bool:
    """Whether the X server ``display`` names (``[host]:N[.screen]``) accepts a connection: its Unix
    socket ``/tmp/.X11-unix/XN`` (or the abstract one of that name) for a local display, TCP port
    ``6000 + N`` on ``host`` otherwise. PyBullet's GUI exits the process where none does, so it is asked
    first."""
    import socket

    host, _, rest = display.rpartition(":")
    try:
        number = int(rest.split(".")[0])
    except ValueError:
        return False
    if host in ("", "unix") or host.startswith("/"):
        path = host if host.startswith("/") else f"/tmp/.X11-unix/X{number}"
        for address in (path, "\0" + path):
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
                sock.settimeout(timeout_s)
                try:
                    sock.connect(address)
                    return True
                except OSError:
                    continue
        return False
    try:
        with socket.create_connection((host, 6000 + number), timeout=timeout_s):
            return True
    except OSError:
        return False


def display_missing_reason(probe: bool = True) -> str | None:
    """Why there is no GUI here, or ``None`` where a display exists (``probe``: the X server asked too,
    :func:`x_server_answers`)."""
    if os.environ.get("WAYLAND_DISPLAY"):
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return "--gui needs a display (DISPLAY is not set: no X server here); use --video for a headless film"
    if probe and not x_server_answers(display):
        return (
            f"--gui needs a display: DISPLAY={display} names no X server that answers; start one (or run "
            "under xvfb-run), or use --video for a headless film"
        )
    return None


class GuiView:
    """What ``--gui`` draws over the PyBullet scene, and its keys (see the module).

    Args:
        world: a :class:`~opencsi.twin.world.PyBulletWorld` connected with ``gui=True``.
        lines: the floor's centrelines, ``[[x_m, y_m], ...]`` each.
        sensor_offsets_m: the ground sensors' positions in the robot frame, ``((x, y_left), (x, y_right))``.
        label: the follower's name for the text.
        line_names: each line's name for the text.
        wall: a clock with ``now()`` and ``sleep(s)`` (the wall clock).
    """

    def __init__(self, world, lines, sensor_offsets_m, label: str, line_names, wall) -> None:
        self.world = world
        self.p = world.p
        self.sensor_offsets_m = sensor_offsets_m
        self.label = label
        self.line_names = list(line_names)
        self.wall = wall
        self.paused = False
        self.follow_camera = True
        self._step_once = False
        self._last_draw = -math.inf
        p = self.p
        import pybullet

        for flag in (
            pybullet.COV_ENABLE_GUI,
            pybullet.COV_ENABLE_RGB_BUFFER_PREVIEW,
            pybullet.COV_ENABLE_DEPTH_BUFFER_PREVIEW,
            pybullet.COV_ENABLE_SEGMENTATION_MARK_PREVIEW,
        ):
            p.configureDebugVisualizer(flag, 0)
        #: the centrelines' debug items
        self.line_items: list[int] = []
        for pts in lines:
            step = max(1, math.ceil((len(pts) - 1) / MAX_SEGMENTS))
            keep = list(pts[::step])
            if keep[-1] != pts[-1]:
                keep.append(pts[-1])
            for a, b in zip(keep[:-1], keep[1:], strict=True):
                self.line_items.append(
                    p.addUserDebugLine([a[0], a[1], 0.0015], [b[0], b[1], 0.0015], [0.1, 0.8, 0.2], 2.0)
                )
        self.spots_item = -1
        self.text_item = -1

    def _sensor_points(self, x: float, y: float, yaw: float) -> list[list[float]]:
        c, s = math.cos(yaw), math.sin(yaw)
        return [[x + fx * c - fy * s, y + fx * s + fy * c, 0.002] for fx, fy in self.sensor_offsets_m]

    def text(self, index: int, row: tuple[float, ...]) -> str:
        """The overlay's text for a trajectory row (``drive.COLUMNS``)."""
        name = self.line_names[index] if index < len(self.line_names) else str(index)
        cross = row[12]
        ct = f"{1000 * cross:+.1f} mm" if math.isfinite(cross) else "-"
        paused = "  [paused]" if self.paused else ""
        return f"{self.label}  {name}  t = {row[0]:.2f} s  cross-track {ct}{paused}"

    def draw(self, index: int, row: tuple[float, ...], force: bool = False) -> None:
        """Redraw the sensor spots and the text (at most every :data:`REDRAW_S` unless ``force``)."""
        now = self.wall.now()
        if not force and now - self._last_draw < REDRAW_S:
            return
        self._last_draw = now
        x, y, yaw = row[1], row[2], row[3]
        if not math.isfinite(x):
            return
        p = self.p
        pts = self._sensor_points(x, y, yaw)
        self.spots_item = p.addUserDebugPoints(
            pts, [[1.0, 0.1, 0.1]] * len(pts), 8.0, replaceItemUniqueId=self.spots_item
        )
        self.text_item = p.addUserDebugText(
            self.text(index, row), [x, y, 0.09], TEXT_RGB, 1.1, replaceItemUniqueId=self.text_item
        )
        if self.follow_camera:
            p.resetDebugVisualizerCamera(0.5, 0.0, -60.0, [x, y, 0.0])

    def keys(self, events: dict[int, int]) -> None:
        """Act on PyBullet keyboard events ``{key: state}`` (keys pressed since the last poll)."""
        import pybullet

        for key, state in events.items():
            if not state & pybullet.KEY_WAS_TRIGGERED:
                continue
            if key == KEY_PAUSE:
                self.paused = not self.paused
            elif key == KEY_STEP and self.paused:
                self._step_once = True
            elif key == KEY_CAMERA:
                self.follow_camera = not self.follow_camera

    def hold(self, index: int, row: tuple[float, ...]) -> float:
        """Poll the keys; while paused, wait (redrawing) until resumed or one step is asked for. Returns
        the wall seconds spent paused (the pacing leaves them out)."""
        self.keys(self.p.getKeyboardEvents())
        if not self.paused:
            return 0.0
        t0 = self.wall.now()
        self.draw(index, row, force=True)
        while self.paused and not self._step_once:
            self.wall.sleep(0.02)
            self.keys(self.p.getKeyboardEvents())
        self._step_once = False
        self.draw(index, row, force=True)
        return self.wall.now() - t0


def run_gui(config, followers, floors, args) -> int:
    import dataclasses

    from opencsi.parts.clock import WallClock, WorldClock
    from opencsi.parts.rig import Rig
    from opencsi.parts.robot import Pose2D
    from opencsi.registry import build_follower, robot_spec
    from opencsi.workbench.drive import drive_floor, summarize
    from opencsi.workbench.suite import lay_floor

    reason = display_missing_reason(probe=False)
    if reason:
        raise ConfigError(reason)
    if robot_spec(config) != "pybullet":
        raise ConfigError('--gui shows the PyBullet twin: use [robot] url = "sim://"')
    if len(followers) * len(floors) != 1:
        raise ConfigError(
            f"--gui shows one follower on one floor (got {len(followers)} followers x {len(floors)} floors): "
            "PyBullet's GUI opens once a process; pick them with --follower and --floor"
        )
    reason = display_missing_reason()  # the X server asked once the arguments hold
    if reason:
        raise ConfigError(reason)
    speed = float(getattr(args, "gui_speed", 1.0) or 1.0)
    if not speed > 0:
        raise ConfigError(f"--gui-speed must be > 0, got {speed}")
    from opencsi.core.thymio import GEOMETRY
    from opencsi.twin.floor import Floor
    from opencsi.twin.robot import PyBulletRobot
    from opencsi.twin.world import PyBulletWorld

    sx, sy = config.robot.ground_sensor_x_m, GEOMETRY.ground_sensor_y_m
    sensors = ((sx, sy), (sx, -sy))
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
            view = GuiView(
                world,
                [ln.points for ln in cfg.floor.lines],
                sensors,
                label,
                [ln.name or str(i) for i, ln in enumerate(cfg.floor.lines)],
                wall,
            )
            pacing: dict[str, Any] = {"t_wall0": wall.now(), "line": None}

            def pace(rig: Any, index: int, row: tuple[float, ...], view=view, pacing=pacing) -> None:
                if pacing["line"] != index:  # a line's time starts at its start: pace from there
                    pacing["line"], pacing["t_wall0"] = index, view.wall.now() - row[0] / speed
                view.draw(index, row)
                pacing["t_wall0"] += view.hold(index, row)
                ahead = row[0] / speed - (view.wall.now() - pacing["t_wall0"])
                if ahead > 0:
                    view.wall.sleep(ahead)  # the GUI shows the run at --gui-speed times real time

            with rig:
                runs = drive_floor(cfg, build_follower(cfg, spec, params), label, on_step=pace, rig=rig)
            s = summarize(runs)
            print(
                f"{label} on {fname}: completed {s['lines_completed']} / {s['lines']}, cross-track RMS "
                f"{1000 * (s['cross_track_rms_m'] or math.nan):.1f} mm"
            )
    return 0
