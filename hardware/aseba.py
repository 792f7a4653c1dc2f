"""The Aseba protocol, spoken over anything pyserial's ``serial_for_url`` opens.

Addresses (REFERENCE.md §2, DESIGN.md "The seams"):

``serial:///dev/ttyACM0``
    a Thymio II on USB (CDC-ACM, 115200 8N1, DTR asserted, opened exclusively, input flushed);
    ``serial://`` is this project's scheme: the path after it goes to pyserial as a device name.
``socket://localhost:33333``
    any Aseba TCP endpoint: a robot in Aseba Playground, ``asebaswitch``, or a Thymio behind a
    Wireless dongle's TCP bridge.
``loop://``
    pyserial's loopback, for tests of the framing.

Wire format (aseba ``common/msg/msg.cpp``, REFERENCE.md §2): every frame is a 6-byte little-endian header
``uint16 payload_length, uint16 source, uint16 type`` followed by ``payload_length`` bytes.  Payload fields
are 16-bit little-endian words, except strings (one length byte, then UTF-8 bytes, not padded), which
appear only in the node description.  Variable values are signed 16-bit.  There is no checksum and no sync
word, so :class:`FrameDecoder` re-synchronises on plausibility: a header is accepted only if its type is
one a node sends, its length fits that type and the Aseba maximum, and (for ``Variables``) the offsets lie
inside the node's memory; otherwise one byte is dropped and the scan goes on.  A partial frame that stops
growing for longer than a whole frame takes on the wire is dropped too (a torn frame after a replug).

Request/answer: ``GetVariables [dest, offset, count]`` is answered by ``Variables [offset, values...]``;
``SetVariables [dest, offset, values...]`` has no answer.  Every request here has a timeout whose error
names the variable.  A zero-length frame of type ``0xFFFF`` (``ASEBA_MESSAGE_INVALID``, dropped by the
VM) is sent as a keep-alive when the link has been quiet, because an unplugged USB cable or a closed
socket is only noticed on a write.
"""

from __future__ import annotations

import enum
import logging
import struct
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from opencsi.errors import RobotError, RobotTimeout

log = logging.getLogger(__name__)

#: Aseba protocol version spoken here (aseba ``common/consts.h``: ``ASEBA_PROTOCOL_VERSION 5``)
PROTOCOL_VERSION = 5
#: oldest node protocol version this client accepts (``ASEBA_MIN_TARGET_PROTOCOL_VERSION 4``)
MIN_PROTOCOL_VERSION = 4
#: bytes of the frame header: length, source, type (uint16 each)
HEADER_BYTES = 6
#: largest payload in bytes (``ASEBA_MAX_EVENT_ARG_SIZE`` = 258 words x 2, aseba ``common/consts.h``)
MAX_PAYLOAD_BYTES = 516
#: source id the host uses (``ASEBA_DEST_DEBUG``: the IDE / debugger end of the bus)
HOST_SOURCE = 0
#: USB serial settings of the Thymio II (REFERENCE.md §2)
THYMIO_BAUDRATE = 115200


class Msg(enum.IntEnum):
    """Aseba system message types (aseba ``common/consts.h``, ``AsebaSystemMessagesTypes``)."""

    DESCRIPTION = 0x9000
    NAMED_VARIABLE_DESCRIPTION = 0x9001
    LOCAL_EVENT_DESCRIPTION = 0x9002
    NATIVE_FUNCTION_DESCRIPTION = 0x9003
    DISCONNECTED = 0x9004
    VARIABLES = 0x9005
    ARRAY_ACCESS_OUT_OF_BOUNDS = 0x9006
    DIVISION_BY_ZERO = 0x9007
    EVENT_EXECUTION_KILLED = 0x9008
    NODE_SPECIFIC_ERROR = 0x9009
    EXECUTION_STATE_CHANGED = 0x900A
    BREAKPOINT_SET_RESULT = 0x900B
    NODE_PRESENT = 0x900C

    GET_DESCRIPTION = 0xA000
    SET_BYTECODE = 0xA001
    RESET = 0xA002
    RUN = 0xA003
    PAUSE = 0xA004
    STEP = 0xA005
    STOP = 0xA006
    GET_EXECUTION_STATE = 0xA007
    BREAKPOINT_SET = 0xA008
    BREAKPOINT_CLEAR = 0xA009
    BREAKPOINT_CLEAR_ALL = 0xA00A
    GET_VARIABLES = 0xA00B
    SET_VARIABLES = 0xA00C
    WRITE_BYTECODE = 0xA00D
    REBOOT = 0xA00E
    SUSPEND_TO_RAM = 0xA00F
    GET_NODE_DESCRIPTION = 0xA010
    LIST_NODES = 0xA011

    INVALID = 0xFFFF  # the keep-alive: a zero-length frame of this type is dropped by every node


#: payload length in bytes each fixed-size node-to-host message must have (aseba ``msg.cpp``)
_FIXED_NODE_PAYLOAD: dict[int, int] = {
    Msg.DISCONNECTED: 0,
    Msg.ARRAY_ACCESS_OUT_OF_BOUNDS: 6,
    Msg.DIVISION_BY_ZERO: 2,
    Msg.EVENT_EXECUTION_KILLED: 2,
    Msg.EXECUTION_STATE_CHANGED: 4,
    Msg.BREAKPOINT_SET_RESULT: 4,
    Msg.NODE_PRESENT: 2,
}
#: smallest payload of the variable-size node-to-host messages (an empty string is its length byte)
_MIN_NODE_PAYLOAD: dict[int, int] = {
    Msg.DESCRIPTION: 1 + 7 * 2,
    Msg.NAMED_VARIABLE_DESCRIPTION: 2 + 1,
    Msg.LOCAL_EVENT_DESCRIPTION: 1 + 1,
    Msg.NATIVE_FUNCTION_DESCRIPTION: 1 + 1 + 2,
    Msg.NODE_SPECIFIC_ERROR: 2 + 1,
    Msg.VARIABLES: 2,
}
NODE_MESSAGE_TYPES = frozenset(_FIXED_NODE_PAYLOAD) | frozenset(_MIN_NODE_PAYLOAD)
HOST_MESSAGE_TYPES = frozenset(int(m) for m in Msg if 0xA000 <= m <= 0xA011)
#: user events have ids below the system range; nodes emit them with a payload of whole words
USER_EVENT_MAX_TYPE = 0x7FFF


@dataclass(frozen=True)
class Frame:
    """One Aseba message: ``source`` node id, ``type`` (a :class:`Msg` or a user event id), raw payload."""

    source: int
    type: int
    payload: bytes

    def words(self, start_byte: int = 0, *, signed: bool = True) -> list[int]:
        """The payload from ``start_byte`` on as 16-bit little-endian words (int16 when ``signed``)."""
        body = self.payload[start_byte:]
        n = len(body) // 2
        return list(struct.unpack_from(f"<{n}{'h' if signed else 'H'}", body))


def encode_words(values: Iterable[int]) -> bytes:
    """Pack integers as little-endian 16-bit words; -32768..65535 accepted (int16 values, uint16 ids)."""
    vals = [int(v) for v in values]
    for v in vals:
        if not -32768 <= v <= 65535:
            raise ValueError(f"{v} does not fit a 16-bit Aseba word")
    return struct.pack(f"<{len(vals)}H", *(v & 0xFFFF for v in vals))


def encode_frame(msg_type: int, payload: bytes = b"", *, source: int = HOST_SOURCE) -> bytes:
    """One frame as bytes: header (payload length, source, type) then ``payload``."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"Aseba payload of {len(payload)} B exceeds the maximum {MAX_PAYLOAD_BYTES} B")
    return struct.pack("<HHH", len(payload), source & 0xFFFF, msg_type & 0xFFFF) + payload


def encode_string(text: str) -> bytes:
    """An Aseba string: one length byte, then the UTF-8 bytes (at most 255)."""
    raw = text.encode("utf-8")
    if len(raw) > 255:
        raise ValueError(f"Aseba strings hold at most 255 bytes, {text[:20]!r}... has {len(raw)}")
    return bytes([len(raw)]) + raw


def decode_string(payload: bytes, pos: int) -> tuple[str, int]:
    """Read an Aseba string at byte ``pos``; returns the text and the position after it."""
    if pos >= len(payload):
        raise ValueError("string length byte past the end of the payload")
    n = payload[pos]
    end = pos + 1 + n
    if end > len(payload):
        raise ValueError(f"string of {n} B runs past the end of the payload")
    return payload[pos + 1 : end].decode("utf-8", errors="replace"), end


def plausible_node_frame(length: int, msg_type: int, user_events: frozenset[int] = frozenset()) -> bool:
    """Whether a header could start a frame sent by an Aseba node (the re-synchronisation test).

    User events (ids below 0x8000) are accepted only when listed in ``user_events``: the ids a program
    on the node is known to emit. Accepting any id would let most garbage pass as an event.
    """
    if length > MAX_PAYLOAD_BYTES:
        return False
    if msg_type in _FIXED_NODE_PAYLOAD:
        return length == _FIXED_NODE_PAYLOAD[msg_type]
    if msg_type in _MIN_NODE_PAYLOAD:
        if msg_type == Msg.VARIABLES and length % 2:
            return False
        return length >= _MIN_NODE_PAYLOAD[msg_type]
    if msg_type in user_events:
        return length % 2 == 0
    return False


def plausible_host_frame(length: int, msg_type: int) -> bool:
    """Whether a header could start a frame sent by a host (used by :mod:`hardware.aseba_peer`)."""
    if length > MAX_PAYLOAD_BYTES or length % 2:
        return False
    if msg_type == Msg.INVALID:
        return length == 0
    return msg_type in HOST_MESSAGE_TYPES or msg_type <= USER_EVENT_MAX_TYPE


class FrameDecoder:
    """Turns a byte stream into :class:`Frame` objects, re-synchronising after garbage or torn frames.

    Args:
        plausible: ``(payload_length, type) -> bool`` test of a header (default: node-to-host frames,
            with the user events in ``user_events``).
        validate: optional ``Frame -> bool`` test of a complete frame (for example, offsets in range);
            a rejected frame is treated as garbage: one byte is dropped and the scan restarts after it.
        sources: if given, the only source ids accepted (the node ids found by ListNodes).
        stale_s: a partial frame that has not grown for this long is garbage.  Default 0.1 s: a whole
            522-byte frame takes 45 ms at 115200 baud (10 bits per byte).
    """

    def __init__(
        self,
        *,
        plausible: Callable[[int, int], bool] | None = None,
        validate: Callable[[Frame], bool] | None = None,
        sources: Iterable[int] | None = None,
        user_events: Iterable[int] = (),
        stale_s: float = 0.1,
    ) -> None:
        self._buf = bytearray()
        #: user event ids accepted from nodes (see :func:`plausible_node_frame`)
        self.user_events: frozenset[int] = frozenset(user_events)
        self._plausible = plausible or (lambda n, t: plausible_node_frame(n, t, self.user_events))
        self._validate = validate
        self.sources: frozenset[int] | None = frozenset(sources) if sources is not None else None
        self.stale_s = stale_s
        self._last_growth_s: float | None = None
        #: bytes thrown away while re-synchronising (garbage, torn frames, rejected frames)
        self.dropped_bytes = 0
        #: times the decoder lost sync (each run of dropped bytes counts once)
        self.resyncs = 0
        self._in_garbage = False

    def set_validator(self, validate: Callable[[Frame], bool] | None) -> None:
        """Replace the complete-frame test (the link installs one once the node description is known)."""
        self._validate = validate

    def _header_ok(self, length: int, source: int, msg_type: int) -> bool:
        if self.sources is not None and source not in self.sources:
            return False
        return self._plausible(length, msg_type)

    def _drop(self, n: int) -> None:
        del self._buf[:n]
        self.dropped_bytes += n
        if not self._in_garbage:
            self.resyncs += 1
            self._in_garbage = True

    def feed(self, data: bytes, now_s: float | None = None) -> list[Frame]:
        """Add received bytes; return every complete frame now available, in order.

        ``now_s`` (monotonic seconds) enables the stale-partial-frame rule; without it, only
        plausibility drives re-synchronisation.
        """
        if data:
            self._buf.extend(data)
            self._last_growth_s = now_s
        out: list[Frame] = []
        while len(self._buf) >= HEADER_BYTES:
            length, source, msg_type = struct.unpack_from("<HHH", self._buf)
            if not self._header_ok(length, source, msg_type):
                self._drop(1)
                continue
            end = HEADER_BYTES + length
            if len(self._buf) < end:
                break
            frame = Frame(source, msg_type, bytes(self._buf[HEADER_BYTES:end]))
            if self._validate is not None and not self._validate(frame):
                self._drop(1)
                continue
            del self._buf[:end]
            self._in_garbage = False
            out.append(frame)
        if (
            not data
            and now_s is not None
            and self._buf
            and self._last_growth_s is not None
            and now_s - self._last_growth_s > self.stale_s
        ):
            # a torn frame: its announced length never arrived; drop a byte and rescan the rest
            self._drop(1)
            self._last_growth_s = now_s
            out.extend(self.feed(b"", None))
        return out

    @property
    def pending_bytes(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)


@dataclass(frozen=True)
class Variable:
    """A named variable of a node: its word ``offset`` in the node's memory and ``size`` in words."""

    name: str
    offset: int
    size: int


@dataclass(frozen=True)
class NodeDescription:
    """What a node says about itself (``Description`` and the messages that follow it)."""

    node_id: int
    name: str
    protocol_version: int
    bytecode_size: int
    stack_size: int
    variables_size: int
    variables: dict[str, Variable] = field(default_factory=dict)
    local_events: tuple[str, ...] = ()
    native_functions: tuple[str, ...] = ()

    def variable(self, name: str) -> Variable:
        """The variable called ``name``; the error lists a few known names."""
        try:
            return self.variables[name]
        except KeyError:
            known = ", ".join(sorted(self.variables)[:12])
            raise RobotError(
                f"node {self.node_id} ({self.name!r}) has no variable {name!r}; it has {known}, ..."
            ) from None

    def span(self, names: Sequence[str]) -> tuple[int, int]:
        """``(offset, count)`` of one contiguous block covering ``names``, which must be adjacent."""
        vs = sorted((self.variable(n) for n in names), key=lambda v: v.offset)
        for a, b in zip(vs, vs[1:], strict=False):
            if a.offset + a.size != b.offset:
                raise RobotError(
                    f"variables {a.name!r} and {b.name!r} are not adjacent on node {self.node_id} "
                    f"(offsets {a.offset}+{a.size} and {b.offset}); they cannot go in one message"
                )
        return vs[0].offset, sum(v.size for v in vs)


class _DescriptionBuilder:
    """Collects ``Description`` + one message per variable, event and native function."""

    def __init__(self, node_id: int) -> None:
        self.node_id = node_id
        self.header: tuple[str, int, int, int, int, int, int, int] | None = None
        self.variables: dict[str, Variable] = {}
        self.next_offset = 0
        self.events: list[str] = []
        self.natives: list[str] = []
        self.done = threading.Event()

    def add(self, frame: Frame) -> None:
        p = frame.payload
        if frame.type == Msg.DESCRIPTION:
            name, pos = decode_string(p, 0)
            vals = struct.unpack_from("<7H", p, pos)
            self.header = (name, *vals)  # type: ignore[assignment]
            self.variables.clear()
            self.events.clear()
            self.natives.clear()
            self.next_offset = 0
        elif self.header is None:
            return
        elif frame.type == Msg.NAMED_VARIABLE_DESCRIPTION:
            (size,) = struct.unpack_from("<H", p, 0)
            name, _ = decode_string(p, 2)
            # offsets are the running sum of sizes, in the order the node sends them (aseba msg.cpp)
            self.variables[name] = Variable(name, self.next_offset, size)
            self.next_offset += size
        elif frame.type == Msg.LOCAL_EVENT_DESCRIPTION:
            self.events.append(decode_string(p, 0)[0])
        elif frame.type == Msg.NATIVE_FUNCTION_DESCRIPTION:
            self.natives.append(decode_string(p, 0)[0])
        if self.header is not None:
            _, _, _, _, _, n_var, n_ev, n_nat = self.header
            if len(self.variables) >= n_var and len(self.events) >= n_ev and len(self.natives) >= n_nat:
                self.done.set()

    def result(self) -> NodeDescription:
        assert self.header is not None
        name, proto, bc, stack, var_size, _, _, _ = self.header
        return NodeDescription(
            self.node_id, name, proto, bc, stack, var_size, dict(self.variables),
            tuple(self.events), tuple(self.natives),
        )


@dataclass
class LinkStats:
    """Counters of one :class:`AsebaLink` (for logs, tests and the benchmark)."""

    frames_in: int = 0
    frames_out: int = 0
    keepalives: int = 0
    timeouts: int = 0
    retries: int = 0
    dropped_bytes: int = 0
    resyncs: int = 0


def open_port(url: str, *, baudrate: int = THYMIO_BAUDRATE, exclusive: bool = True, timeout_s: float = 0.02):
    """Open ``url`` with pyserial: ``serial://PATH`` (a device), ``socket://``, ``loop://``, or a bare path.

    For a device: 115200 8N1, DTR asserted (the Thymio firmware only talks while DTR is set), an exclusive
    lock (``flock`` through pyserial, then ``TIOCEXCL``), and the input buffer flushed, dropping whatever
    a previous program left half-read.  Failures raise :class:`RobotError` naming the port and the usual
    causes, with the fix.
    """
    import serial  # pyserial: imported here so that ``import hardware.aseba`` stays light

    is_device = url.startswith("serial://") or "://" not in url
    target = url[len("serial://") :] if url.startswith("serial://") else url
    try:
        if is_device:
            port = serial.Serial()
            port.port = target
            port.baudrate = baudrate
            port.bytesize, port.parity, port.stopbits = 8, "N", 1
            port.timeout = timeout_s
            port.write_timeout = 1.0
            port.dtr = True
            port.exclusive = exclusive
            port.open()
            if exclusive:
                _tiocexcl(port)
            port.reset_input_buffer()
        else:
            port = serial.serial_for_url(target, baudrate=baudrate, timeout=timeout_s, do_not_open=True)
            port.write_timeout = 1.0
            port.open()
            _tcp_nodelay(port)
            port.reset_input_buffer()
    except (serial.SerialException, OSError, ValueError) as exc:
        raise RobotError(_open_error_message(url, target, is_device, exc)) from exc
    return port


def _tcp_nodelay(port) -> None:
    """Send small frames at once on a TCP link: without TCP_NODELAY, a SetVariables followed by a
    GetVariables waits for the peer's delayed ACK (Nagle; ~40 ms on Linux), capping a control loop at ~25 Hz
    (measured with tests/benchmarks/bench_aseba.py). pyserial's socket:// does not set it."""
    sock = getattr(port, "_socket", None)
    if sock is None:
        return
    import socket

    try:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    except OSError as exc:  # pragma: no cover
        log.debug("TCP_NODELAY not set on %s: %s", port.portstr, exc)


def _quickack_setter(port) -> Callable[[], None] | None:
    """On a Linux TCP link, a function that makes the next ACKs immediate (``TCP_QUICKACK``, which the
    kernel clears again by itself, so it is re-armed after every read). A peer that does not set
    TCP_NODELAY (Aseba Playground) otherwise holds its next reply until our delayed ACK: round trips of
    0.08 ms turned into 60 ms in some rounds of tests/benchmarks/bench_aseba.py."""
    import socket

    sock = getattr(port, "_socket", None)
    flag = getattr(socket, "TCP_QUICKACK", None)
    if sock is None or flag is None:
        return None

    def arm() -> None:
        try:
            sock.setsockopt(socket.IPPROTO_TCP, flag, 1)
        except OSError:
            pass

    arm()
    return arm


def _tiocexcl(port) -> None:
    """Ask the kernel to refuse further opens of the tty (best effort; a pty or socket may refuse)."""
    try:
        import fcntl
        import termios

        fcntl.ioctl(port.fileno(), termios.TIOCEXCL)
    except (OSError, AttributeError, ImportError) as exc:  # pragma: no cover - platform dependent
        log.debug("TIOCEXCL not applied to %s: %s", port.port, exc)


def _open_error_message(url: str, target: str, is_device: bool, exc: BaseException) -> str:
    text = str(exc)
    if not is_device:
        return (
            f"cannot open the Aseba link {url}: {text}. Is the peer running and listening there "
            f"(for Aseba Playground: the robot's port= in the .playground file, 33333 + index by default)?"
        )
    if "lock" in text.lower() or "busy" in text.lower() or "Errno 16" in text:
        cause = (
            f"{target} is held by another program. Close Thymio Suite / Aseba Studio / asebamedulla, "
            f"find the holder with `fuser -v {target}`; right after plugging in, ModemManager may probe "
            f"a new ttyACM for 10-20 s: add the udev rule of docs/real-rig.md (ID_MM_DEVICE_IGNORE)."
        )
    elif "No such file" in text or "Errno 2" in text:
        cause = (
            f"{target} does not exist. Is the Thymio plugged in and switched on? `ls /dev/ttyACM*`; "
            f"`lsusb` should list 0617:000a (Thymio II) or 0617:000c (Wireless dongle)."
        )
    elif "Permission denied" in text or "Errno 13" in text:
        cause = (
            f"no permission on {target}. Join the dialout group (`sudo usermod -aG dialout $USER`, "
            f"then log in again) or install the udev rule from docs/real-rig.md."
        )
    else:
        cause = "see docs/real-rig.md, 'What to check first'."
    return f"cannot open the Thymio at {url}: {text}. {cause}"


class AsebaLink:
    """A connection to an Aseba network over one pyserial port, with a reader thread.

    The reader thread decodes frames, answers waiting requests, detects a lost link (a read or write
    error, or end of stream on a socket) and sends the keep-alive.  All public methods are thread-safe.

    Args:
        url: see the module docstring.
        timeout_s: default time to wait for each answer.
        keepalive_s: send a keep-alive frame when nothing was written for this long.
        exclusive: lock a serial device against other programs.
        on_lost: called once, from the reader thread, with the error when the link is lost.
    """

    def __init__(
        self,
        url: str,
        *,
        timeout_s: float = 1.0,
        keepalive_s: float = 0.5,
        exclusive: bool = True,
        baudrate: int = THYMIO_BAUDRATE,
        on_lost: Callable[[RobotError], None] | None = None,
    ) -> None:
        self.url = url
        self.timeout_s = timeout_s
        self.keepalive_s = keepalive_s
        self.stats = LinkStats()
        self._on_lost = on_lost
        self._port = open_port(url, baudrate=baudrate, exclusive=exclusive)
        self.decoder = FrameDecoder()
        self._cond = threading.Condition()
        self._write_lock = threading.Lock()
        self._variables: list[tuple[int, Frame]] = []  # recent (sequence number, Variables frame)
        self._var_seq = 0
        self._present: dict[int, int] = {}  # node id -> protocol version
        self._descriptions: dict[int, _DescriptionBuilder] = {}
        self._listeners: list[Callable[[Frame], None]] = []
        self._error: RobotError | None = None
        self._closing = False
        self._last_write_s = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=f"aseba-reader {url}", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------------------- state
    @property
    def lost(self) -> RobotError | None:
        """The error that ended the link, or ``None`` while it is up."""
        return self._error

    @property
    def is_open(self) -> bool:
        return not self._closing and self._error is None

    def add_listener(self, callback: Callable[[Frame], None]) -> None:
        """Call ``callback(frame)`` from the reader thread for every frame (events, errors, ...)."""
        self._listeners.append(callback)

    # ------------------------------------------------------------------------------------------ I/O
    def send(self, msg_type: int, payload: bytes = b"") -> None:
        """Write one frame; a write failure marks the link lost and raises :class:`RobotError`."""
        self._raise_if_lost()
        data = encode_frame(msg_type, payload)
        try:
            with self._write_lock:
                self._port.write(data)
                self._last_write_s = time.monotonic()
        except Exception as exc:  # noqa: BLE001 - pyserial raises SerialException, OSError, timeouts
            err = RobotError(f"link to {self.url} lost while writing: {exc}")
            self._lose(err)
            raise err from exc
        self.stats.frames_out += 1

    def _raise_if_lost(self) -> None:
        if self._error is not None:
            raise self._error
        if self._closing:
            raise RobotError(f"link to {self.url} is closed")

    def _run(self) -> None:
        port = self._port
        quickack = _quickack_setter(port)
        while not self._closing:
            try:
                data = port.read(max(1, port.in_waiting or 1))
                if data and port.in_waiting:
                    data += port.read(port.in_waiting)
                if data and quickack is not None:
                    quickack()
            except Exception as exc:  # noqa: BLE001 - SerialException 'socket disconnected', OSError
                if not self._closing:
                    hint = ""
                    if self.url.startswith("socket://"):
                        hint = (" (closed by the peer: the simulator or bridge exited, or another client "
                                "took this robot's port; Aseba Playground serves one client per port)")
                    self._lose(RobotError(f"link to {self.url} lost: {exc}{hint}"))
                return
            now = time.monotonic()
            for frame in self.decoder.feed(data, now):
                self._dispatch(frame)
            self.stats.dropped_bytes = self.decoder.dropped_bytes
            self.stats.resyncs = self.decoder.resyncs
            if self.keepalive_s > 0 and now - self._last_write_s > self.keepalive_s:
                try:
                    self.send(Msg.INVALID)
                    self.stats.keepalives += 1
                except RobotError:
                    return

    def _dispatch(self, frame: Frame) -> None:
        self.stats.frames_in += 1
        with self._cond:
            if frame.type == Msg.VARIABLES:
                self._var_seq += 1
                self._variables.append((self._var_seq, frame))
                del self._variables[:-32]
            elif frame.type == Msg.NODE_PRESENT:
                self._present[frame.source] = frame.words(signed=False)[0]
            elif frame.type in (
                Msg.DESCRIPTION,
                Msg.NAMED_VARIABLE_DESCRIPTION,
                Msg.LOCAL_EVENT_DESCRIPTION,
                Msg.NATIVE_FUNCTION_DESCRIPTION,
            ):
                builder = self._descriptions.get(frame.source)
                if builder is not None:
                    try:
                        builder.add(frame)
                    except (ValueError, struct.error) as exc:
                        log.warning("malformed description frame from node %d: %s", frame.source, exc)
            elif frame.type == Msg.DISCONNECTED:
                log.warning("node %d reports Disconnected", frame.source)
            elif frame.type in (Msg.ARRAY_ACCESS_OUT_OF_BOUNDS, Msg.DIVISION_BY_ZERO,
                                Msg.EVENT_EXECUTION_KILLED, Msg.NODE_SPECIFIC_ERROR):
                log.warning("node %d reports %s", frame.source, Msg(frame.type).name)
            self._cond.notify_all()
        for cb in self._listeners:
            try:
                cb(frame)
            except Exception:  # noqa: BLE001 - a listener must not kill the reader
                log.exception("Aseba frame listener failed")

    def _lose(self, err: RobotError) -> None:
        with self._cond:
            if self._error is not None:
                return
            self._error = err
            self._cond.notify_all()
        log.error("%s", err)
        if self._on_lost is not None:
            try:
                self._on_lost(err)
            except Exception:  # noqa: BLE001
                log.exception("on_lost callback failed")

    def _wait(self, predicate: Callable[[], object], timeout_s: float, what: str) -> object:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                result = predicate()
                if result:
                    return result
                self._raise_if_lost()
                left = deadline - time.monotonic()
                if left <= 0:
                    self.stats.timeouts += 1
                    raise RobotTimeout(
                        f"no answer from {self.url} to {what} within {timeout_s:.3g} s "
                        f"(link up, {self.decoder.dropped_bytes} B of garbage dropped so far); is the "
                        f"node busy or the connection dropping messages?"
                    )
                self._cond.wait(left)

    # ------------------------------------------------------------------------------------- requests
    def list_nodes(self, *, timeout_s: float | None = None, settle_s: float = 0.05) -> dict[int, int]:
        """Broadcast ListNodes; return ``{node_id: protocol_version}`` of the nodes that answered.

        Waits for the first NodePresent, then ``settle_s`` more for others on the same bus.
        """
        with self._cond:
            self._present.clear()
        self.send(Msg.LIST_NODES, encode_words([PROTOCOL_VERSION]))
        self._wait(lambda: dict(self._present), timeout_s or self.timeout_s, "ListNodes (NodePresent)")
        deadline = time.monotonic() + settle_s
        with self._cond:
            while (left := deadline - time.monotonic()) > 0:
                self._cond.wait(left)
            return dict(self._present)

    def describe(self, node_id: int, *, timeout_s: float | None = None) -> NodeDescription:
        """Ask ``node_id`` for its description; variable offsets are resolved by name from it."""
        builder = _DescriptionBuilder(node_id)
        with self._cond:
            self._descriptions[node_id] = builder
        try:
            self.send(Msg.GET_NODE_DESCRIPTION, encode_words([node_id, PROTOCOL_VERSION]))
            self._wait(builder.done.is_set, timeout_s or max(self.timeout_s, 3.0),
                       f"GetNodeDescription of node {node_id}")
        finally:
            with self._cond:
                self._descriptions.pop(node_id, None)
        desc = builder.result()
        if desc.protocol_version < MIN_PROTOCOL_VERSION:
            raise RobotError(
                f"node {node_id} ({desc.name!r}) speaks Aseba protocol {desc.protocol_version}; this driver "
                f"needs {MIN_PROTOCOL_VERSION} or later: update the Thymio firmware with Thymio Suite"
            )
        return desc

    def get_variables(
        self,
        node_id: int,
        offset: int,
        count: int,
        *,
        name: str | None = None,
        timeout_s: float | None = None,
        tries: int = 1,
    ) -> list[int]:
        """Read ``count`` int16 words at ``offset`` of ``node_id``.

        Retries ``tries - 1`` times after a timeout (GetVariables is idempotent); the last timeout raises
        :class:`RobotTimeout` naming ``name`` (or the offset).
        """
        what = f"GetVariables {name!r} (node {node_id}, offset {offset}, {count} words)" if name else (
            f"GetVariables (node {node_id}, offset {offset}, {count} words)"
        )
        t = timeout_s or self.timeout_s
        for attempt in range(max(1, tries)):
            with self._cond:
                after = self._var_seq

            def answer(after=after):
                # only Variables frames that arrived after this request was sent count
                for seq, f in self._variables:
                    if seq > after and f.source == node_id and len(f.payload) >= 2:
                        words = f.words()
                        if (words[0] & 0xFFFF) == offset and len(words) - 1 >= count:
                            return words[1 : 1 + count]
                return None

            self.send(Msg.GET_VARIABLES, encode_words([node_id, offset, count]))
            try:
                return list(self._wait(answer, t, what))  # type: ignore[arg-type]
            except RobotTimeout:
                if attempt + 1 >= max(1, tries):
                    raise
                self.stats.retries += 1
                log.warning("retrying %s after %.3g s without an answer", what, t)
        raise AssertionError("unreachable")

    def set_variables(self, node_id: int, offset: int, values: Sequence[int]) -> None:
        """Write int16 ``values`` at ``offset`` of ``node_id`` in one SetVariables (no answer)."""
        for v in values:
            if not -32768 <= int(v) <= 32767:
                raise ValueError(f"Aseba variables are int16; {v} is out of range")
        self.send(Msg.SET_VARIABLES, encode_words([node_id, offset, *values]))

    def close(self) -> None:
        """Stop the reader and close the port; safe to call twice."""
        if self._closing:
            return
        self._closing = True
        with self._cond:
            self._cond.notify_all()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=1.0)
        try:
            self._port.close()
        except Exception:  # noqa: BLE001
            pass


class AsebaNode:
    """One node on a link, addressed by variable names resolved from its description.

    Args:
        link: an open :class:`AsebaLink`.
        node_id: the node to talk to; ``None`` picks the only (or first) node ListNodes finds.
        timeout_s: per-request timeout.
        tries: attempts per read before the timeout error.
    """

    def __init__(self, link: AsebaLink, node_id: int | None = None, *, timeout_s: float | None = None,
                 tries: int = 2) -> None:
        self.link = link
        self.timeout_s = timeout_s or link.timeout_s
        self.tries = tries
        nodes = link.list_nodes(timeout_s=self.timeout_s)
        if node_id is None:
            node_id = min(nodes)
            if len(nodes) > 1:
                log.info("several Aseba nodes on %s (%s); using node %d", link.url, sorted(nodes), node_id)
        elif node_id not in nodes:
            raise RobotError(f"no Aseba node {node_id} on {link.url}; nodes present: {sorted(nodes)}")
        self.node_id = node_id
        self.description = link.describe(node_id, timeout_s=max(3.0, self.timeout_s))
        var_size = self.description.variables_size
        link.decoder.sources = frozenset(nodes)
        link.decoder.set_validator(lambda f: _variables_in_range(f, var_size))

    def get(self, *names: str) -> list[int]:
        """Read the named variables (adjacent in memory) in one GetVariables; values in name order."""
        offset, count = self.description.span(names)
        words = self.link.get_variables(self.node_id, offset, count, name="+".join(names),
                                        timeout_s=self.timeout_s, tries=self.tries)
        out: list[int] = []
        for n in names:
            v = self.description.variable(n)
            out.extend(words[v.offset - offset : v.offset - offset + v.size])
        return out

    def set(self, names: Sequence[str], values: Sequence[int]) -> None:
        """Write adjacent named variables in one SetVariables; ``values`` cover them in memory order."""
        offset, count = self.description.span(names)
        if len(values) != count:
            raise ValueError(f"{list(names)} take {count} words, got {len(values)} values")
        self.link.set_variables(self.node_id, offset, values)


def _variables_in_range(frame: Frame, variables_size: int) -> bool:
    """A Variables frame whose offset and count fit the node's memory (garbage rarely does)."""
    if frame.type != Msg.VARIABLES:
        return True
    start = struct.unpack_from("<H", frame.payload)[0]
    n = (len(frame.payload) - 2) // 2
    return n >= 1 and start + n <= variables_size
