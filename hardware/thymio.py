"""The real Thymio II as a :class:`~opencsi.parts.robot.Robot`, over USB serial or any Aseba TCP endpoint.

``url = "serial:///dev/ttyACM0"`` (a robot on USB or its Wireless dongle) or ``"socket://HOST:PORT"``
(a robot in Aseba Playground, behind ``asebaswitch``, ...). Driver options ride in the URL's query, so
that swapping the twin for the real rig stays one config value, for example
``socket://localhost:33333?truth=playground&reconnect_s=2``:

=================  =======  ==========================================================================
option             default  meaning
=================  =======  ==========================================================================
``timeout_s``      0.5      per request; the playground answers within one 30 ms tick, USB in ~5 ms
``tries``          2        attempts per read (GetVariables is idempotent) before the timeout error
``watchdog_s``     1.0      the host silent this long → motors stopped (by the robot and by the driver)
``reconnect_s``    20       how long to try re-opening a lost link (ModemManager may hold a replugged
                            ttyACM for 10–20 s, docs/reference.md, "Aseba protocol") before the call raises
``program``        1        load the lease program into the VM (0: only the host-side watchdog)
``node``           (first)  Aseba node id when several share the link
``truth``          (none)   ``playground``: ``truth()`` / ``place()`` through the playground's D-Bus
                            interface on ``$DBUS_SESSION_BUS_ADDRESS``
``robot``          0        which Thymio of the playground (D-Bus order) ``truth`` refers to
=================  =======  ==========================================================================

What the driver does on the robot (docs/reference.md, "Thymio II"):

* both motor targets go in **one** ``SetVariables`` (two messages start the wheels ~100 ms apart);
* offsets come from the node's description, by name (the firmware and the playground differ);
* a small **lease program** is loaded into the Aseba VM (bytecode assembled here, see
  :func:`lease_program`): on every ``motor`` event (100 Hz) it counts a lease down, sets both targets to
  0 when it runs out, and emits the measured speeds; on every ``prox`` event (10 Hz) it emits
  ``prox.ground.delta``. Readings thus arrive at the robot's own rates and a control loop needs no round
  trip (the driver polls with GetVariables when the pushed values go stale). The driver renews the lease
  from a guard thread only while the host keeps calling the robot: if the host process hangs, dies, or
  the cable is pulled, the **robot** stops itself within ``watchdog_s``. The guard also stops the motors
  from the host side when the control loop goes silent;
* motors are stopped on ``close()``, on any request error, and before a reconnect resumes;
* a lost link (read/write error, end of stream) is re-opened on the next call for up to ``reconnect_s``
  (re-discovering the node, reloading the program); if it cannot be, the call raises
  :class:`~opencsi.errors.RobotError`, which the survey treats as a stop it can resume from.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import dataclass, fields
from urllib.parse import parse_qsl, urlsplit

from opencsi.config import Config
from opencsi.errors import ConfigError, RobotError, RobotTimeout
from opencsi.hardware.aseba import AsebaLink, AsebaNode, Frame, Msg, NodeDescription, encode_words
from opencsi.hardware.playground import PlaygroundTruth
from opencsi.parts.clock import BuildContext, Clock
from opencsi.parts.robot import Pose2D, Robot

log = logging.getLogger(__name__)

#: the firmware's ``motor`` event runs at 100 Hz (firmware motor.c, docs/reference.md, "Thymio II")
MOTOR_EVENT_HZ = 100.0
#: the ``prox`` event (and so ``prox.ground.delta``) refreshes at 10 Hz (Thymio API, docs/reference.md §2)
PROX_EVENT_HZ = 10.0
#: user event ids the lease program emits ``prox.ground.delta`` and ``motor.*.speed`` with
GROUND_EVENT_ID = 0
SPEEDS_EVENT_ID = 1
#: a pushed ground reading older than this is stale; then the driver polls (3 missed prox events)
GROUND_STALE_S = 3.0 / PROX_EVENT_HZ
#: pushed speeds older than this are stale: 3 playground ticks of 30 ms (the real robot pushes every 10 ms)
SPEEDS_STALE_S = 0.1

# Aseba bytecode (aseba common/consts.h: AsebaBytecodeId, AsebaBinaryOperator)
_BC_STOP, _BC_SMALL_IMM, _BC_LOAD, _BC_STORE = 0x0, 0x1, 0x3, 0x4
_BC_BINARY, _BC_COND_BRANCH, _BC_EMIT = 0x8, 0xA, 0xB
_OP_SUB, _OP_EQUAL, _OP_BIGGER_THAN = 3, 10, 12


@dataclass(frozen=True)
class ThymioOptions:
    """Driver options, parsed from the robot URL's query (see the module docstring)."""

    timeout_s: float = 0.5
    tries: int = 2
    watchdog_s: float = 1.0
    reconnect_s: float = 20.0
    keepalive_s: float = 0.5
    program: int = 1
    node: int = -1
    truth: str = ""
    robot: int = 0


def parse_robot_url(url: str) -> tuple[str, ThymioOptions]:
    """Split ``url`` into the transport URL for pyserial and the driver's :class:`ThymioOptions`."""
    parts = urlsplit(url)
    if parts.scheme not in ("serial", "socket", "loop", "rfc2217"):
        raise ConfigError(f"robot.url: {url!r} is not a Thymio URL (serial://PATH or socket://HOST:PORT)")
    known = {f.name: f.type for f in fields(ThymioOptions)}
    values: dict[str, object] = {}
    for key, raw in parse_qsl(parts.query, keep_blank_values=True):
        if key not in known:
            raise ConfigError(f"robot.url: unknown option {key!r} in {url!r}; known: {', '.join(known)}")
        kind = known[key]
        try:
            values[key] = float(raw) if kind == "float" else int(raw) if kind == "int" else raw
        except ValueError:
            raise ConfigError(f"robot.url: option {key}={raw!r} in {url!r} is not a {kind}") from None
    opts = ThymioOptions(**values)  # type: ignore[arg-type]
    if opts.truth not in ("", "playground"):
        raise ConfigError(f"robot.url: truth={opts.truth!r}: only 'playground' is known")
    if opts.timeout_s <= 0 or opts.watchdog_s <= 0 or opts.reconnect_s < 0 or opts.tries < 1:
        raise ConfigError(f"robot.url: {url!r}: timeout_s, watchdog_s > 0, reconnect_s >= 0, tries >= 1")
    transport = f"{parts.scheme}://{parts.netloc}{parts.path}"
    return transport, opts


def lease_program(desc: NodeDescription) -> tuple[list[int], int]:
    """Assemble the lease program for a node; returns ``(bytecode words, lease variable offset)``.

    Equivalent Aseba script (``lease`` is the first user variable, after the named ones)::

        onevent motor                      # 100 Hz
            if lease > 0 then
                lease = lease - 1
                if lease == 0 then
                    motor.left.target = 0
                    motor.right.target = 0
                end
            end
            emit speeds motor.left.speed       # user event 1, 2 words (left, right)
        onevent prox                       # 10 Hz
            emit ground prox.ground.delta  # user event 0, 2 words

    Layout (aseba vm.c): word 0 is the event vector size ``1 + 2·n``, then ``(event id, address)`` pairs;
    local event ``i`` of the description has id ``0xFFFE - i``. A conditional branch pops two values and
    jumps by the next word when the comparison is false.
    """
    try:
        motor_ev = 0xFFFE - desc.local_events.index("motor")
        prox_ev = 0xFFFE - desc.local_events.index("prox")
    except ValueError:
        raise RobotError(
            f"node {desc.node_id} ({desc.name!r}) has no 'motor'/'prox' events; is it a Thymio II?"
        ) from None
    lease = sum(v.size for v in desc.variables.values())  # the first free (user) variable
    left = desc.variable("motor.left.target").offset
    right = desc.variable("motor.right.target").offset
    ground = desc.variable("prox.ground.delta")
    speeds_at, _ = desc.span(["motor.left.speed", "motor.right.speed"])
    if max(lease, left, right, ground.offset) >= 0x1000 or lease >= desc.variables_size:
        raise RobotError(f"node {desc.node_id}: variables beyond the 12-bit address range of LOAD/STORE")

    motor = _motor_handler(lease, left, right, speeds_at)
    prox = [_op(_BC_EMIT, GROUND_EVENT_ID), ground.offset, ground.size, _op(_BC_STOP)]
    vector_size = 1 + 2 * 2
    motor_at = vector_size
    prox_at = motor_at + len(motor)
    code = [vector_size, motor_ev, motor_at, prox_ev, prox_at, *motor, *prox]
    if len(code) > desc.bytecode_size:
        raise RobotError(f"node {desc.node_id}: the lease program needs {len(code)} words of bytecode")
    return code, lease


def _op(code: int, arg: int = 0) -> int:
    """One bytecode word: the opcode in the top 4 bits, a 12-bit argument below."""
    return (code << 12) | (arg & 0x0FFF)


def _motor_handler(lease: int, left: int, right: int, speeds_at: int) -> list[int]:
    """The ``motor`` event's bytecode: count the lease down, stop the wheels at 0, emit the speeds."""
    return [
        _op(_BC_LOAD, lease),
        _op(_BC_SMALL_IMM, 0),
        _op(_BC_COND_BRANCH, _OP_BIGGER_THAN),
        14,
        _op(_BC_LOAD, lease),
        _op(_BC_SMALL_IMM, 1),
        _op(_BC_BINARY, _OP_SUB),
        _op(_BC_STORE, lease),
        _op(_BC_LOAD, lease),
        _op(_BC_SMALL_IMM, 0),
        _op(_BC_COND_BRANCH, _OP_EQUAL),
        6,
        _op(_BC_SMALL_IMM, 0),
        _op(_BC_STORE, left),
        _op(_BC_SMALL_IMM, 0),
        _op(_BC_STORE, right),
        # both branches above land here: the measured speeds go out on every motor event
        _op(_BC_EMIT, SPEEDS_EVENT_ID),
        speeds_at,
        2,
        _op(_BC_STOP),
    ]


class ThymioRobot(Robot):
    """A Thymio II reached through Aseba; see the module docstring for the URL and its options.

    Args:
        url: ``serial://PATH`` or ``socket://HOST:PORT``, optionally with driver options in the query.
        clock: the rig's clock (readings are stamped with it; a real robot needs a wall clock).
        truth: an object with ``pose() -> Pose2D`` and ``place(Pose2D)`` (for example
            :class:`opencsi.hardware.playground.PlaygroundTruth`); overrides ``truth=`` in the URL.
    """

    def __init__(self, url: str, *, clock: Clock, truth=None) -> None:
        super().__init__(clock)
        self.url = url
        self.transport, self.options = parse_robot_url(url)
        self._lock = threading.RLock()
        self._link: AsebaLink | None = None
        self._node: AsebaNode | None = None
        self._lease_offset: int | None = None
        self._lease_ticks = max(1, int(round(self.options.watchdog_s * MOTOR_EVENT_HZ)))
        self._ground: tuple[int, int] | None = None
        self._ground_at_s = -1e9
        self._speeds: tuple[int, int] | None = None
        self._speeds_at_s = -1e9
        #: readings the lease program pushed, by kind (for tests and logs)
        self.pushed = {"ground": 0, "speeds": 0}
        self._last_call_s = time.monotonic()
        self._host_stopped = False
        self._moving = False
        self.reconnects = 0
        self._closing = False
        self.watchdog_stops = 0
        self._stop_guard = threading.Event()
        self._truth_src = truth
        if truth is None and self.options.truth == "playground":
            bus = os.environ.get("DBUS_SESSION_BUS_ADDRESS")
            if not bus:
                raise ConfigError(
                    f"robot.url: {url!r} asks for truth=playground but DBUS_SESSION_BUS_ADDRESS is not set; "
                    f"run the playground and this program on the same D-Bus session"
                )
            self._truth_src = PlaygroundTruth(bus, self.options.robot)
        try:
            self._connect()
        except BaseException:
            self._close_truth()
            raise
        self._guard = threading.Thread(
            target=self._guard_loop, name=f"thymio-guard {self.transport}", daemon=True
        )
        self._guard.start()

    @classmethod
    def check_config(cls, config: Config) -> None:
        """What building the robot checks first: the URL's driver options (no connection is made)."""
        try:
            parse_robot_url(config.robot.url)
        except ConfigError as exc:
            raise ConfigError(f"{config.source or '<config>'}: {exc}") from None

    @classmethod
    def from_config(cls, config: Config, ctx: BuildContext) -> ThymioRobot:
        """The robot of ``config.robot.url`` on the wall clock."""
        return cls(config.robot.url, clock=ctx.clock)

    # -------------------------------------------------------------------------------- connection
    def _connect(self) -> None:
        opts = self.options
        link = AsebaLink(self.transport, timeout_s=opts.timeout_s, keepalive_s=opts.keepalive_s)
        try:
            node = AsebaNode(
                link, None if opts.node < 0 else opts.node, timeout_s=opts.timeout_s, tries=opts.tries
            )
            for name in ("prox.ground.delta", "motor.left.target", "motor.left.speed"):
                node.description.variable(name)
            node.description.span(["motor.left.target", "motor.right.target"])
            node.description.span(["motor.left.speed", "motor.right.speed"])
            link.decoder.user_events = frozenset({GROUND_EVENT_ID, SPEEDS_EVENT_ID})
            link.add_listener(self._on_frame)
            node.set(["motor.left.target", "motor.right.target"], [0, 0])
            self._lease_offset = None
            if opts.program:
                code, lease = lease_program(node.description)
                link.send(Msg.SET_BYTECODE, encode_words([node.node_id, 0, *code]))
                link.set_variables(node.node_id, lease, [self._lease_ticks])
                link.send(Msg.RUN, encode_words([node.node_id]))
                self._lease_offset = lease
        except BaseException:
            link.close()
            raise
        self._link, self._node = link, node
        log.info(
            "Thymio %r (node %d) on %s: %d named variables, lease program %s",
            node.description.name,
            node.node_id,
            self.transport,
            len(node.description.variables),
            "loaded" if self._lease_offset is not None else "off",
        )

    def _on_frame(self, frame: Frame) -> None:
        if self._node is None or frame.source != self._node.node_id:
            return
        words = frame.words()
        if len(words) < 2:
            return
        if frame.type == GROUND_EVENT_ID:
            self._ground = (words[0], words[1])
            self._ground_at_s = time.monotonic()
            self.pushed["ground"] += 1
        elif frame.type == SPEEDS_EVENT_ID:
            self._speeds = (words[0], words[1])
            self._speeds_at_s = time.monotonic()
            self.pushed["speeds"] += 1

    def _reconnect(self, cause: BaseException | None) -> None:
        """Re-open a lost link for up to ``reconnect_s``; raise :class:`RobotError` if it stays down."""
        old = self._link
        self._link = self._node = None
        if old is not None:
            old.close()
        deadline = time.monotonic() + self.options.reconnect_s
        last: BaseException | None = cause
        attempt = 0
        while True:
            attempt += 1
            try:
                self._connect()
                self.reconnects += 1
                log.warning(
                    "Thymio link %s re-established after %d attempt(s); motors stopped",
                    self.transport,
                    attempt,
                )
                return
            except RobotError as exc:
                last = exc
            if time.monotonic() >= deadline:
                break
            self._stop_guard.wait(min(0.5, max(0.05, deadline - time.monotonic())))
        raise RobotError(
            f"the Thymio at {self.transport} is unreachable: link lost ({cause}) and not back within "
            f"reconnect_s={self.options.reconnect_s:g} s (last try: {last}). The motors are stopped by the "
            f"robot's lease within watchdog_s={self.options.watchdog_s:g} s. Check the cable / dongle / "
            f"simulator, then resume the survey."
        ) from last

    def _io(self, what: str, fn):
        """Run one request with the lifecycle of a lost link: reconnect, stop on error, report."""
        with self._lock:
            self._last_call_s = time.monotonic()
            self._host_stopped = False
            if self._link is None or self._link.lost is not None:
                cause = self._link.lost if self._link is not None else None
                if self._closing:
                    raise RobotError(f"link to {self.transport} is down ({cause}); not reconnecting to close")
                self._reconnect(cause)
            try:
                return fn()
            except RobotTimeout:
                self._try_stop(f"{what} timed out")
                raise
            except RobotError as exc:
                if self._link is not None and self._link.lost is None:
                    self._try_stop(f"{what} failed")
                    raise
                # the link died under this call: reconnect (which stops the motors) and retry once
                if self._closing:
                    raise
                self._reconnect(exc)
                return fn()

    def _try_stop(self, why: str) -> None:
        node = self._node
        if node is None:
            return
        try:
            node.set(["motor.left.target", "motor.right.target"], [0, 0])
            self._moving = False
            log.warning("motors stopped: %s", why)
        except RobotError as exc:
            log.error("could not stop the motors after '%s': %s", why, exc)

    # -------------------------------------------------------------------------------- guard thread
    def _guard_loop(self) -> None:
        """Renew the robot's lease while the host talks; stop the motors when it goes silent."""
        period_s = self.options.watchdog_s / 4
        while not self._stop_guard.wait(period_s):
            link, node = self._link, self._node
            if link is None or node is None or link.lost is not None or self._closed:
                continue
            silent_s = time.monotonic() - self._last_call_s
            try:
                if silent_s < self.options.watchdog_s:
                    if self._lease_offset is not None:
                        link.set_variables(node.node_id, self._lease_offset, [self._lease_ticks])
                elif self._moving and not self._host_stopped:
                    with self._lock:
                        node.set(["motor.left.target", "motor.right.target"], [0, 0])
                        self._host_stopped = True
                        self._moving = False
                        self.watchdog_stops += 1
                    log.warning(
                        "the host has not called the Thymio for %.2f s (watchdog_s=%g): motors stopped",
                        silent_s,
                        self.options.watchdog_s,
                    )
            except RobotError as exc:
                log.debug("guard: %s", exc)

    # -------------------------------------------------------------------------------- Robot hooks
    def _read_ground(self) -> tuple[int, int]:
        pushed, age_s = self._ground, time.monotonic() - self._ground_at_s
        with self._lock:
            self._last_call_s = time.monotonic()
        if (
            pushed is not None
            and age_s < GROUND_STALE_S
            and self._link is not None
            and self._link.lost is None
        ):
            return pushed
        values = self._io("reading prox.ground.delta", lambda: self._node.get("prox.ground.delta"))
        return values[0], values[1]

    def _write_targets(self, left: int, right: int) -> None:
        def write():
            self._node.set(["motor.left.target", "motor.right.target"], [left, right])
            self._moving = bool(left or right)

        self._io("setting motor.left/right.target", write)

    def _read_speeds(self) -> tuple[int, int]:
        pushed, age_s = self._speeds, time.monotonic() - self._speeds_at_s
        with self._lock:
            self._last_call_s = time.monotonic()
        if (
            pushed is not None
            and age_s < SPEEDS_STALE_S
            and self._link is not None
            and self._link.lost is None
        ):
            return pushed
        values = self._io(
            "reading motor.left/right.speed", lambda: self._node.get("motor.left.speed", "motor.right.speed")
        )
        return values[0], values[1]

    @property
    def coast_s(self) -> float | None:
        """With the lease program the robot stops itself ``watchdog_s`` after the host's last word; without
        it, a robot whose cable is pulled drives on until the link is back (no bound)."""
        return self.options.watchdog_s if self.options.program else None

    def _truth(self) -> Pose2D | None:
        self._last_call_s = time.monotonic()
        return self._truth_src.pose() if self._truth_src is not None else None

    def _place(self, pose: Pose2D) -> None:
        if self._truth_src is None:
            log.info("place(%s): on a real floor the operator places the robot", pose)
            return
        self._truth_src.place(pose)
        self._ground = None  # the pushed reading is from before the move

    def _close_truth(self) -> None:
        if self._truth_src is not None and hasattr(self._truth_src, "close"):
            self._truth_src.close()

    def close(self) -> None:
        """Stop the motors (the base class does, through the link), stop the lease, close the link."""
        if self._closed:
            return
        self._closing = True
        if self._link is not None and self._link.lost is not None:
            log.warning(
                "closing the Thymio with its link down (%s); the robot's lease stops the motors",
                self._link.lost,
            )
        super().close()

    def _close(self) -> None:
        self._stop_guard.set()
        if self._guard.is_alive():
            self._guard.join(timeout=2.0)
        link, node = self._link, self._node
        if link is not None and node is not None and link.lost is None:
            try:
                if self._lease_offset is not None:
                    link.set_variables(node.node_id, self._lease_offset, [0])
                link.send(Msg.STOP, encode_words([node.node_id]))
            except RobotError as exc:
                log.warning("could not stop the lease program: %s", exc)
        if link is not None:
            link.close()
        self._link = self._node = None
        self._close_truth()
