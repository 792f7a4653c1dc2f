"""The Aseba wire protocol, pure: message types, frames, their encoding, the resynchronising decoder and
the node description (no I/O, no threads; see the package docstring for the wire format)."""

from __future__ import annotations

import enum
import struct
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from opencsi.errors import RobotError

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
    """Whether a header could start a frame sent by a host (used by :mod:`opencsi.hardware.aseba_peer`)."""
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
        #: every variable, event and native function the description announced has arrived
        self.complete = False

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
                self.complete = True

    def result(self) -> NodeDescription:
        assert self.header is not None
        name, proto, bc, stack, var_size, _, _, _ = self.header
        return NodeDescription(
            self.node_id,
            name,
            proto,
            bc,
            stack,
            var_size,
            dict(self.variables),
            tuple(self.events),
            tuple(self.natives),
        )


def _variables_in_range(frame: Frame, variables_size: int) -> bool:
    """A Variables frame whose offset and count fit the node's memory (garbage rarely does)."""
    if frame.type != Msg.VARIABLES:
        return True
    start = struct.unpack_from("<H", frame.payload)[0]
    n = (len(frame.payload) - 2) // 2
    return n >= 1 and start + n <= variables_size
