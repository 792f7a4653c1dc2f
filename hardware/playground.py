"""Aseba Playground as a test peer: world files with taped lines, a headless process, and its D-Bus truth.

Aseba Playground (Debian package ``aseba``) simulates Thymio II robots with Enki and serves each robot's
Aseba VM on a TCP port, speaking the real protocol (docs/reference.md, "Aseba protocol"). This module

* renders a tape layout into the playground's ground texture (PNG; the texture is stretched over the
  world's ``w x h`` cm and its top row is the largest y),
* writes the ``.playground`` world XML from ``assets/playground/world.playground.template``,
* starts the playground headless (``QT_QPA_PLATFORM=offscreen``) on a private D-Bus session bus of its
  own (a ``dbus-daemon`` this module starts, so the bus address is known), on free TCP ports,
* reads and sets true robot poses through the playground's D-Bus interface: service
  ``ch.epfl.mobots.AsebaPlayground``, object ``/world``, interface ``ch.epfl.mobots.EnkiWorld`` with
  ``PhysicalObjectsByType(s) -> as`` and ``PhysicalObject(s) -> o``; the returned object has properties
  ``x``, ``y`` (cm) and ``angle`` (rad) on ``ch.epfl.mobots.EnkiPhysicalObject`` (aseba
  ``targets/playground/PlaygroundDBusAdaptors.cpp``).

D-Bus is spoken with ``jeepney`` (pure Python), imported only here.
"""

from __future__ import annotations

import logging
import os
import selectors
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from opencsi.core.paths import asset
from opencsi.errors import BackendError, DependencyNotInstalled, RobotError
from opencsi.hardware.tcp_ports import free_tcp_port, port_bindable, port_listening, tcp_sockets
from opencsi.parts.robot import Pose2D
from opencsi.twin.floor import tape_coverage  # the twin's rasteriser: one for both floors

log = logging.getLogger(__name__)

PLAYGROUND_BIN = "asebaplayground"
DBUS_DAEMON_BIN = "dbus-daemon"
SERVICE = "ch.epfl.mobots.AsebaPlayground"
WORLD_PATH = "/world"
WORLD_IFACE = "ch.epfl.mobots.EnkiWorld"
OBJECT_IFACE = "ch.epfl.mobots.EnkiPhysicalObject"
TEMPLATE = asset("playground/world.playground.template")
#: the playground's class name of a Thymio (Enki object type string contains it)
THYMIO_TYPE = "Thymio2"


def playground_missing_reason() -> str | None:
    """Why the playground cannot run here (``None`` when it can): the tests print this when skipping."""
    for tool, pkg in ((PLAYGROUND_BIN, "aseba"), (DBUS_DAEMON_BIN, "dbus")):
        if shutil.which(tool) is None:
            return f"{tool} not found: install the Debian package {pkg!r} (.ci/system-deps does)"
    try:
        import jeepney  # noqa: F401 - optional (the playground extra): only whether it is there
    except ImportError:
        return "the Python package jeepney is missing: pip install 'opencsi-twin[playground]' (or jeepney)"
    return None


# ------------------------------------------------------------------------------------------ world


def tape_texture(
    lines: Sequence[Sequence[tuple[float, float]]],
    *,
    world_w_m: float,
    world_h_m: float,
    tape_width_m: float,
    pixel_m: float = 0.002,
    floor_level: int = 255,
    tape_level: int = 0,
) -> np.ndarray:
    """The ground texture of a floor with black tape polylines, as an image (top row = largest y).

    Args:
        lines: polylines ``[(x_m, y_m), ...]`` in world metres (origin at the world's lower-left corner).
        world_w_m, world_h_m: world size; the texture covers it exactly.
        tape_width_m: tape width.
        pixel_m: texture pixel size (2 mm: the ground sensor sees a ~2 cm patch, docs/reference.md §2).

    Returns:
        ``uint8 [rows, cols, 3]`` RGB image, light floor ``floor_level``, tape ``tape_level``,
        antialiased over one pixel at the tape edges.
    """
    cols = max(1, int(round(world_w_m / pixel_m)))
    rows = max(1, int(round(world_h_m / pixel_m)))
    px_w, px_h = world_w_m / cols, world_h_m / rows
    # pixel coordinates, top row = largest y (an image); pixel centres at whole numbers
    lines_px = [
        np.column_stack([p[:, 0] / px_w - 0.5, (world_h_m - p[:, 1]) / px_h - 0.5])
        for p in (np.asarray(line, dtype=float).reshape(-1, 2) for line in lines)
    ]
    coverage = tape_coverage(lines_px, (rows, cols), tape_width_m / 2 / max(px_w, px_h))
    gray = floor_level + (tape_level - floor_level) * coverage
    img = np.repeat(np.round(gray).astype(np.uint8)[:, :, None], 3, axis=2)
    return img


def floor_texture(floor, *, world_w_m: float, world_h_m: float, pixel_m: float = 0.002) -> np.ndarray:
    """The ground texture of any twin floor (:class:`opencsi.twin.floor.Floor`: polylines or a painted
    image), as an image covering the world exactly (top row = largest y): each texture pixel is the
    floor raster's reflectance at its centre (bilinear; white off the raster), so Aseba Playground's
    robot sees the floor the twin's sensors see.

    Returns:
        ``uint8 [rows, cols, 3]`` RGB image.
    """
    cols = max(1, int(round(world_w_m / pixel_m)))
    rows = max(1, int(round(world_h_m / pixel_m)))
    px_w, px_h = world_w_m / cols, world_h_m / rows
    x = (np.arange(cols) + 0.5) * px_w
    y = world_h_m - (np.arange(rows) + 0.5) * px_h
    grey = np.empty((rows, cols))
    for i0 in range(0, rows, 256):  # a band of rows at a time: the lookup's temporaries stay small
        yy, xx = np.meshgrid(y[i0 : i0 + 256], x, indexing="ij")
        grey[i0 : i0 + 256] = floor.reflectance(xx, yy)
    img = np.round(255.0 * np.clip(grey, 0.0, 1.0)).astype(np.uint8)
    return np.repeat(img[:, :, None], 3, axis=2)


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB ``uint8`` image as PNG (OpenCV, BGR order on disk)."""
    import cv2  # heavy (OpenCV): only a playground with a ground texture pays for it

    if not cv2.imwrite(str(path), rgb[:, :, ::-1]):
        raise BackendError(f"could not write the ground texture {path}")


@dataclass(frozen=True)
class PlaygroundRobot:
    """One Thymio in the world: pose (metres, radians), TCP port, name."""

    pose: Pose2D
    port: int
    name: str = "thymio"


def write_world(
    path: Path,
    *,
    world_w_m: float,
    world_h_m: float,
    texture: Path | None,
    robots: Sequence[PlaygroundRobot],
    template: Path = TEMPLATE,
) -> Path:
    """Write a ``.playground`` world: its size, ground texture and robots (cm and rad in the file)."""
    robot_lines = "\n".join(
        f'  <robot type="thymio2" x="{r.pose.x_m * 100:.3f}" y="{r.pose.y_m * 100:.3f}" '
        f'angle="{r.pose.yaw_rad:.6f}" port="{r.port}" name={quoteattr(r.name)}/>'
        for r in robots
    )
    # the playground resolves groundTexture relative to the world file's folder (aseba playground.cpp)
    if texture is not None and Path(texture).parent.resolve() != path.parent.resolve():
        raise ValueError(f"the ground texture {texture} must sit beside the world file {path}")
    tex = f" groundTexture={quoteattr(Path(texture).name)}" if texture is not None else ""
    text = template.read_text(encoding="utf-8").format(
        w_cm=f"{world_w_m * 100:.3f}", h_cm=f"{world_h_m * 100:.3f}", ground_texture=tex, robots=robot_lines
    )
    path.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------------ D-Bus


class PlaygroundDBus:
    """The playground's D-Bus world interface on a given bus address (a jeepney blocking connection)."""

    def __init__(self, bus_address: str, *, timeout_s: float = 2.0) -> None:
        try:
            # optional (the playground extra): imported where the D-Bus is spoken
            from jeepney.io.blocking import open_dbus_connection
        except ImportError as exc:  # pragma: no cover - jeepney is a test dependency
            raise DependencyNotInstalled(
                "the playground's D-Bus needs jeepney: pip install 'opencsi-twin[playground]' (or jeepney)"
            ) from exc
        self.bus_address = bus_address
        self.timeout_s = timeout_s
        self._conn = open_dbus_connection(bus=bus_address)
        self._paths: dict[str, str] = {}

    def _call(self, path: str, iface: str, method: str, sig: str = "", args: tuple = ()):
        # jeepney is optional (the playground extra): imported where the D-Bus is spoken
        from jeepney import DBusAddress, new_method_call
        from jeepney.low_level import MessageType

        addr = DBusAddress(path, bus_name=SERVICE, interface=iface)
        msg = new_method_call(addr, method, sig, args) if sig else new_method_call(addr, method)
        try:
            reply = self._conn.send_and_get_reply(msg, timeout=self.timeout_s)
        except (TimeoutError, OSError, ConnectionError) as exc:
            raise RobotError(f"no answer from the playground's D-Bus {iface}.{method}: {exc}") from exc
        if reply.header.message_type == MessageType.error:
            raise RobotError(f"playground D-Bus {iface}.{method} failed: {reply.body}")
        return reply.body

    def bus_names(self) -> list[str]:
        """The names on the bus (``ListNames``); the unique ``:1.N`` ones are connections."""
        from jeepney import DBusAddress, new_method_call  # optional, as in _call

        addr = DBusAddress(
            "/org/freedesktop/DBus", bus_name="org.freedesktop.DBus", interface="org.freedesktop.DBus"
        )
        try:
            reply = self._conn.send_and_get_reply(new_method_call(addr, "ListNames"), timeout=self.timeout_s)
        except (TimeoutError, OSError, ConnectionError) as exc:
            raise RobotError(f"no answer from the D-Bus daemon at {self.bus_address}: {exc}") from exc
        return list(reply.body[0])

    def has_service(self) -> bool:
        return SERVICE in self.bus_names()

    def thymios(self) -> list[str]:
        """Object ids (pointer strings) of the Thymios in the world, in the playground's order."""
        return list(self._call(WORLD_PATH, WORLD_IFACE, "PhysicalObjectsByType", "s", (THYMIO_TYPE,))[0])

    def _object_path(self, object_id: str) -> str:
        if object_id not in self._paths:
            reply = self._call(WORLD_PATH, WORLD_IFACE, "PhysicalObject", "s", (object_id,))
            self._paths[object_id] = reply[0]
        return self._paths[object_id]

    def get(self, object_id: str, prop: str) -> float:
        path = self._object_path(object_id)
        ((sig, value),) = self._call(
            path, "org.freedesktop.DBus.Properties", "Get", "ss", (OBJECT_IFACE, prop)
        )
        return float(value)

    def set(self, object_id: str, prop: str, value: float) -> None:
        path = self._object_path(object_id)
        self._call(path, "org.freedesktop.DBus.Properties", "Set", "ssv", (OBJECT_IFACE, prop, ("d", value)))

    def pose(self, object_id: str) -> Pose2D:
        """True pose of a robot: metres and radians (the playground works in cm)."""
        return Pose2D(
            self.get(object_id, "x") / 100.0, self.get(object_id, "y") / 100.0, self.get(object_id, "angle")
        )

    def place(self, object_id: str, pose: Pose2D) -> None:
        """Teleport a robot to ``pose`` (metres, radians)."""
        self.set(object_id, "x", pose.x_m * 100.0)
        self.set(object_id, "y", pose.y_m * 100.0)
        self.set(object_id, "angle", pose.yaw_rad)

    def close(self) -> None:
        try:
            self._conn.close()
        except Exception:  # noqa: BLE001
            pass


class PlaygroundTruth:
    """The true pose of one robot in a running playground: what :class:`opencsi.hardware.thymio.ThymioRobot`
    reports as ``truth()`` and uses for ``place()`` there."""

    def __init__(self, bus_address: str, index: int = 0) -> None:
        self.dbus = PlaygroundDBus(bus_address)
        ids = self.dbus.thymios()
        if not ids:
            raise RobotError(f"the playground on D-Bus {bus_address} has no Thymio")
        if index >= len(ids):
            raise RobotError(f"the playground has {len(ids)} Thymio(s); robot index {index} does not exist")
        self.object_id = ids[index]

    def pose(self) -> Pose2D:
        return self.dbus.pose(self.object_id)

    def place(self, pose: Pose2D) -> None:
        self.dbus.place(self.object_id, pose)

    def close(self) -> None:
        self.dbus.close()


# ------------------------------------------------------------------------------------------ process


class PlaygroundStartFailed(BackendError):
    """One start of the playground that did not come up: why, and what it and its D-Bus daemon printed."""


def _read_line(stream, deadline: float) -> str:
    """One line from a child's pipe, or ``""`` if none came by ``deadline`` (monotonic s)."""
    with selectors.DefaultSelector() as sel:
        sel.register(stream, selectors.EVENT_READ)
        if not sel.select(max(0.0, deadline - time.monotonic())):
            return ""
    return stream.readline().strip()


def _tail(path: Path, n_chars: int = 4000) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        return f"({exc})"
    return text[-n_chars:].rstrip() or "(nothing)"


class Playground:
    """A headless Aseba Playground on its own D-Bus session bus, on free ports; a context manager.

    A start waits until the robot ports can be bound (a killed playground's ports are free once it is
    reaped, but a client socket elsewhere may hold one), then starts ``dbus-daemon`` and the playground
    and waits for the TCP ports and the D-Bus service with the Thymios. A try that does not come up in
    ``try_timeout_s`` (or exits) is stopped, its reason and output logged, and started again, up to
    ``start_tries`` times within ``start_timeout_s``. Each try's output stays in ``workdir``
    (``playground-N.log``, ``dbus-N.log``); :attr:`start_report` lists the tries.

    Args:
        robots: the robots; a ``port`` of 0 is replaced by a free port.
        world_w_m, world_h_m: world size (metres).
        lines, tape_width_m: tape polylines for the ground texture (none: a plain white floor).
        floor: a twin floor (:class:`opencsi.twin.floor.Floor`, a painted one included) whose reflectance
            is the ground texture (:func:`floor_texture`), instead of ``lines``.
        workdir: where the world file and texture go (default: a temporary folder removed on close).
        start_timeout_s: how long all tries together may take.
        try_timeout_s: how long one try may take to listen and appear on D-Bus.
        start_tries: how many tries.
    """

    def __init__(
        self,
        robots: Sequence[PlaygroundRobot],
        *,
        world_w_m: float = 3.0,
        world_h_m: float = 2.0,
        lines: Sequence[Sequence[tuple[float, float]]] = (),
        tape_width_m: float = 0.019,
        floor=None,
        workdir: Path | None = None,
        start_timeout_s: float = 15.0,
        try_timeout_s: float = 5.0,
        start_tries: int = 3,
    ) -> None:
        reason = playground_missing_reason()
        if reason:
            raise DependencyNotInstalled(reason)
        self._tmp = None if workdir is not None else tempfile.TemporaryDirectory(prefix="playground-")
        self.workdir = Path(workdir) if workdir is not None else Path(self._tmp.name)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.robots = [r if r.port else PlaygroundRobot(r.pose, free_tcp_port(), r.name) for r in robots]
        texture = None
        if floor is not None:
            texture = self.workdir / "ground.png"
            write_png(texture, floor_texture(floor, world_w_m=world_w_m, world_h_m=world_h_m))
        elif lines:
            texture = self.workdir / "ground.png"
            write_png(
                texture,
                tape_texture(lines, world_w_m=world_w_m, world_h_m=world_h_m, tape_width_m=tape_width_m),
            )
        self.world_file = write_world(
            self.workdir / "world.playground",
            world_w_m=world_w_m,
            world_h_m=world_h_m,
            texture=texture,
            robots=self.robots,
        )
        self._dbus_proc: subprocess.Popen | None = None
        self.proc: subprocess.Popen | None = None
        self.bus_address = ""
        self._dbus: PlaygroundDBus | None = None
        self._log = None
        self.log_path = self.workdir / "playground.log"
        #: one line per start try: its number, outcome and phase times
        self.start_report: list[str] = []
        try:
            self._start(start_timeout_s, try_timeout_s, start_tries)
        except BaseException:
            self.close()
            raise

    def _start(self, timeout_s: float, try_timeout_s: float, tries: int) -> None:
        deadline = time.monotonic() + timeout_s
        busy = [r.port for r in self.robots if port_listening(r.port)]
        if busy:
            # the playground does not fail on a taken port (it hangs without listening), so check first
            raise BackendError(f"TCP port(s) {busy} already in use; pick other robot ports")
        failures: list[PlaygroundStartFailed] = []
        for attempt in range(1, tries + 1):
            if time.monotonic() >= deadline:
                break
            try:
                self._wait_ports_bindable(deadline)
                self._start_once(attempt, min(try_timeout_s, deadline - time.monotonic()))
                return
            except PlaygroundStartFailed as exc:
                failures.append(exc)
                self.start_report.append(f"try {attempt}: {exc.args[0].splitlines()[0]}")
                log.warning(
                    "asebaplayground start try %d/%d failed (%s); stopping it%s",
                    attempt,
                    tries,
                    exc,
                    " and trying again" if attempt < tries else "",
                )
                self._stop_processes()
        raise BackendError(
            f"asebaplayground did not come up in {len(failures)} tries within {timeout_s:g} s: "
            + "; ".join(f.args[0].splitlines()[0] for f in failures)
            + (f"\nthe last try's output:\n{failures[-1].args[0].split(chr(10), 1)[-1]}" if failures else "")
        )

    def _wait_ports_bindable(self, deadline: float) -> None:
        """Wait until every robot port can be bound (what a killed playground, or another socket, held)."""
        t0 = time.monotonic()
        held = [r.port for r in self.robots if not port_bindable(r.port)]
        while held and time.monotonic() < deadline:
            time.sleep(0.05)
            held = [p for p in held if not port_bindable(p)]
        if held:
            raise BackendError(
                f"TCP port(s) {held} still held after {time.monotonic() - t0:.1f} s: "
                f"{ {p: tcp_sockets(p) for p in held} }"
            )
        if time.monotonic() - t0 > 0.05:
            log.info("robot port(s) bindable after %.2f s", time.monotonic() - t0)

    def _start_once(self, attempt: int, timeout_s: float) -> None:
        """One start try: the bus, the playground, its ports, its Thymios on D-Bus; PlaygroundStartFailed."""
        t0 = time.monotonic()
        deadline = t0 + timeout_s
        phases: list[str] = []
        dbus_log = self.workdir / f"dbus-{attempt}.log"
        play_log = self.workdir / f"playground-{attempt}.log"

        def failed(reason: str) -> PlaygroundStartFailed:
            return self._start_failed(attempt, reason, phases, play_log, dbus_log)

        self._start_bus(dbus_log, deadline)
        if not self.bus_address:
            raise failed(f"dbus-daemon printed no bus address in {timeout_s:.1f} s")
        phases.append(f"bus {time.monotonic() - t0:.2f} s")
        self._start_playground(play_log)
        self._wait_listening(deadline, timeout_s, failed)
        phases.append(f"ports {time.monotonic() - t0:.2f} s")
        self._wait_thymios(deadline, timeout_s, failed)
        phases.append(f"D-Bus {time.monotonic() - t0:.2f} s")
        self.start_report.append(f"try {attempt}: up ({', '.join(phases)})")
        log.info(
            "asebaplayground up on try %d: ports %s, D-Bus %s (%s)",
            attempt,
            [r.port for r in self.robots],
            self.bus_address,
            ", ".join(phases),
        )

    def _start_failed(
        self, attempt: int, reason: str, phases: list[str], play_log: Path, dbus_log: Path
    ) -> PlaygroundStartFailed:
        """The failure of a start try, with its phases, the processes' state and both programs' output."""
        alive = self.proc is not None and self.proc.poll() is None
        names = "?"
        if self._dbus is not None:
            try:
                names = ", ".join(self._dbus.bus_names())
            except Exception as exc:  # noqa: BLE001 - a diagnosis only
                names = f"({exc})"
        return PlaygroundStartFailed(
            f"try {attempt}: {reason} ({', '.join(phases) or 'no phase done'}; playground "
            f"{'alive' if alive else 'exited'}; bus names {names}; sockets "
            f"{ {r.port: tcp_sockets(r.port) for r in self.robots} })\n"
            f"asebaplayground output ({play_log}):\n{_tail(play_log)}\n"
            f"dbus-daemon output ({dbus_log}):\n{_tail(dbus_log)}"
        )

    def _start_bus(self, dbus_log: Path, deadline: float) -> None:
        """Start a session ``dbus-daemon`` and read its address into :attr:`bus_address` ("" if none)."""
        with open(dbus_log, "wb") as err:
            self._dbus_proc = subprocess.Popen(
                [DBUS_DAEMON_BIN, "--session", "--nofork", "--print-address=1"],
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
                start_new_session=True,
            )
        self.bus_address = _read_line(self._dbus_proc.stdout, deadline)

    def _start_playground(self, play_log: Path) -> None:
        """Start ``asebaplayground`` headless on the bus, its output to ``play_log``."""
        env = dict(os.environ, QT_QPA_PLATFORM="offscreen", DBUS_SESSION_BUS_ADDRESS=self.bus_address)
        env.setdefault("XDG_RUNTIME_DIR", str(self.workdir))
        self._log = open(play_log, "wb")  # noqa: SIM115 - closed in _stop_processes()
        self.log_path = play_log
        self.proc = subprocess.Popen(
            [PLAYGROUND_BIN, str(self.world_file)],
            cwd=self.workdir,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self._dbus = PlaygroundDBus(self.bus_address)

    def _wait_listening(
        self, deadline: float, timeout_s: float, failed: Callable[[str], PlaygroundStartFailed]
    ) -> None:
        """Wait until the playground listens on every robot port."""
        pending = {r.port for r in self.robots}
        while pending:
            if self.proc.poll() is not None:
                raise failed(f"asebaplayground exited with {self.proc.returncode}")
            if time.monotonic() >= deadline:
                raise failed(f"asebaplayground did not listen on {sorted(pending)} in {timeout_s:.1f} s")
            pending = {p for p in pending if not port_listening(p)}
            if pending:
                time.sleep(0.02)

    def _wait_thymios(
        self, deadline: float, timeout_s: float, failed: Callable[[str], PlaygroundStartFailed]
    ) -> None:
        """Wait until the playground's D-Bus service shows every robot."""
        world_error = ""
        while True:
            if self.proc.poll() is not None:
                raise failed(f"asebaplayground exited with {self.proc.returncode}")
            try:
                if self._dbus.has_service() and len(self._dbus.thymios()) >= len(self.robots):
                    return
            except RobotError as exc:  # the name is there but the world does not answer yet
                world_error = f" (last answer: {exc})"
            if time.monotonic() >= deadline:
                raise failed(
                    f"the playground's D-Bus service {SERVICE} with {len(self.robots)} Thymio(s) "
                    f"did not appear in {timeout_s:.1f} s{world_error}"
                )
            time.sleep(0.02)

    @property
    def dbus(self) -> PlaygroundDBus:
        if self._dbus is None:
            raise BackendError("the playground is not running")
        return self._dbus

    def url(self, index: int = 0) -> str:
        """``socket://`` URL of robot ``index``, with the query that gives the driver its D-Bus truth."""
        return f"socket://127.0.0.1:{self.robots[index].port}"

    def truth(self, index: int = 0) -> PlaygroundTruth:
        return PlaygroundTruth(self.bus_address, index)

    def pose(self, index: int = 0) -> Pose2D:
        return self.dbus.pose(self.dbus.thymios()[index])

    def place(self, pose: Pose2D, index: int = 0) -> None:
        self.dbus.place(self.dbus.thymios()[index], pose)

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def kill(self) -> None:
        """Kill the playground process at once (SIGKILL): the fault of a simulator, or robot, gone."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=5)

    def _stop_processes(self) -> None:
        """Stop the playground and its D-Bus daemon (SIGTERM, then SIGKILL) and reap them."""
        if self._dbus is not None:
            self._dbus.close()
            self._dbus = None
        for proc in (self.proc, self._dbus_proc):
            if proc is not None and proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                    proc.wait(timeout=3)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    try:
                        os.killpg(proc.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                    proc.wait(timeout=3)
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._dbus_proc is not None and self._dbus_proc.stdout is not None:
            self._dbus_proc.stdout.close()
        self.proc = self._dbus_proc = None

    def close(self) -> None:
        self._stop_processes()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> Playground:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
