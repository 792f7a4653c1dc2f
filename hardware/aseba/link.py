"""The Aseba link: a reader thread over one port (:class:`AsebaLink`: requests with timeouts naming the
variable, keep-alive, loss detection) and a node's variables by name (:class:`AsebaNode`)."""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from opencsi.errors import RobotError, RobotTimeout
from opencsi.hardware.aseba.protocol import (
    MIN_PROTOCOL_VERSION,
    PROTOCOL_VERSION,
    Frame,
    FrameDecoder,
    Msg,
    NodeDescription,
    _DescriptionBuilder,
    _variables_in_range,
    encode_frame,
    encode_words,
)
from opencsi.hardware.aseba.transport import THYMIO_BAUDRATE, _quickack_setter, open_port

log = logging.getLogger(__name__)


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
        clock: the keep-alive's clock (monotonic seconds): when nothing was written for ``keepalive_s``
            of it, the next wake of the reader thread sends one (a test drives it by hand).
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
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        self.timeout_s = timeout_s
        self.keepalive_s = keepalive_s
        self._clock = clock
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
        self._last_write_s = clock()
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
                self._last_write_s = self._clock()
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
                        hint = (
                            " (closed by the peer: the simulator or bridge exited, or another client "
                            "took this robot's port; Aseba Playground serves one client per port)"
                        )
                    self._lose(RobotError(f"link to {self.url} lost: {exc}{hint}"))
                return
            now = time.monotonic()
            for frame in self.decoder.feed(data, now):
                self._dispatch(frame)
            self.stats.dropped_bytes = self.decoder.dropped_bytes
            self.stats.resyncs = self.decoder.resyncs
            if self.keepalive_s > 0 and self._clock() - self._last_write_s > self.keepalive_s:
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
            elif frame.type in (
                Msg.ARRAY_ACCESS_OUT_OF_BOUNDS,
                Msg.DIVISION_BY_ZERO,
                Msg.EVENT_EXECUTION_KILLED,
                Msg.NODE_SPECIFIC_ERROR,
            ):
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
            self._wait(
                lambda: builder.complete,
                timeout_s or max(self.timeout_s, 3.0),
                f"GetNodeDescription of node {node_id}",
            )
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
        what = (
            f"GetVariables {name!r} (node {node_id}, offset {offset}, {count} words)"
            if name
            else (f"GetVariables (node {node_id}, offset {offset}, {count} words)")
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

    def __init__(
        self, link: AsebaLink, node_id: int | None = None, *, timeout_s: float | None = None, tries: int = 2
    ) -> None:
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
        words = self.link.get_variables(
            self.node_id, offset, count, name="+".join(names), timeout_s=self.timeout_s, tries=self.tries
        )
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
