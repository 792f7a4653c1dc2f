"""A small Aseba node in Python, served over TCP, with fault injection: the driver's sparring partner.

It answers ListNodes, GetNodeDescription, GetVariables and SetVariables like a Thymio II, reports measured
motor speeds equal to the targets (Enki does the same, reference.md §2), and lets a test break the link on
purpose: garbage before replies, replies torn in two with a pause, requests left unanswered, the
connection dropped.  Like Aseba Playground it serves one client per port and a newcomer replaces the
previous client.

Its variable layout follows the real Thymio firmware's order (``buttons._raw``, ``_vbat``, ``_imot``
between the public variables), which differs from the playground's: a driver that hard-codes offsets
fails against one of the two, a driver that resolves names from the description works with both.

(``asebadummynode`` from the Debian package would be the obvious peer, but it crashes on a description
request, docs/reference.md, "Aseba Playground".)
"""

from __future__ import annotations

import logging
import socket
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from opencsi.core.lifecycle import Closeable
from opencsi.hardware.aseba.protocol import (
    PROTOCOL_VERSION,
    Frame,
    FrameDecoder,
    Msg,
    encode_frame,
    encode_string,
    encode_words,
    plausible_host_frame,
)

log = logging.getLogger(__name__)

#: (name, size in words) in the firmware's order; the real firmware has more, these are the ones in use
FIRMWARE_LIKE_VARIABLES: tuple[tuple[str, int], ...] = (
    ("_id", 1),
    ("event.source", 1),
    ("event.args", 32),
    ("_fwversion", 2),
    ("_productId", 1),
    ("buttons._raw", 5),
    ("button.backward", 1),
    ("button.left", 1),
    ("button.center", 1),
    ("button.forward", 1),
    ("button.right", 1),
    ("buttons._mean", 5),
    ("buttons._noise", 5),
    ("prox.horizontal", 7),
    ("prox.comm.rx", 1),
    ("prox.comm.tx", 1),
    ("prox.ground.ambiant", 2),
    ("prox.ground.reflected", 2),
    ("prox.ground.delta", 2),
    ("motor.left.target", 1),
    ("motor.right.target", 1),
    ("_vbat", 2),
    ("_imot", 2),
    ("motor.left.speed", 1),
    ("motor.right.speed", 1),
    ("motor.left.pwm", 1),
    ("motor.right.pwm", 1),
    ("acc", 3),
    ("temperature", 1),
)
#: a few of the firmware's local events (names only matter here)
LOCAL_EVENTS: tuple[tuple[str, str], ...] = (
    ("button.backward", "Backward button status changed"),
    ("prox", "Proximity values updated"),
    ("motor", "Motor timer"),
)
#: user variable space after the named variables (the real firmware has a few hundred words)
USER_VARIABLE_WORDS = 400


@dataclass
class Faults:
    """What the peer does wrong, set by a test while the peer runs."""

    #: bytes written before each reply (then cleared unless ``garbage_every_reply``)
    garbage: bytes = b""
    garbage_every_reply: bool = False
    #: split every reply in two writes this far apart (a torn frame on the wire)
    tear_pause_s: float = 0.0
    #: GetVariables at these offsets are never answered
    mute_offsets: set[int] = field(default_factory=set)
    #: every reply is delayed by this long
    delay_s: float = 0.0


class AsebaPeer(Closeable):
    """A Thymio-like Aseba node listening on ``127.0.0.1:port`` (``port=0``: a free port).

    Use as a context manager. ``url`` is the ``socket://`` address for
    :class:`opencsi.hardware.aseba.AsebaLink`.
    ``frames`` records every frame received (for asserting what the driver sent).
    """

    def __init__(
        self,
        *,
        node_id: int = 1,
        name: str = "thymio-II",
        variables: Sequence[tuple[str, int]] = FIRMWARE_LIKE_VARIABLES,
        port: int = 0,
        ground_delta: tuple[int, int] = (900, 880),
    ) -> None:
        self.node_id = node_id
        self.name = name
        self.layout: dict[str, tuple[int, int]] = {}
        offset = 0
        for var_name, size in variables:
            self.layout[var_name] = (offset, size)
            offset += size
        self.variables_size = offset + USER_VARIABLE_WORDS
        self.memory = [0] * self.variables_size
        self.faults = Faults()
        self.frames: list[Frame] = []
        self.lock = threading.Lock()
        self._server = socket.create_server(("127.0.0.1", port))
        self._server.settimeout(0.05)
        self.port = self._server.getsockname()[1]
        self._client: socket.socket | None = None
        self._closing = False
        self.connections = 0
        self.write("prox.ground.delta", ground_delta)
        self.write("_productId", [8])  # Thymio II product id (aseba common/productids.h)
        self._thread = threading.Thread(target=self._serve, name=f"aseba-peer:{self.port}", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    # ------------------------------------------------------------------------------------ memory
    def read(self, name: str) -> list[int]:
        offset, size = self.layout[name]
        with self.lock:
            return self.memory[offset : offset + size]

    def write(self, name: str, values: Sequence[int]) -> None:
        offset, size = self.layout[name]
        if len(values) != size:
            raise ValueError(f"{name} has {size} words")
        with self.lock:
            self.memory[offset : offset + size] = [int(v) for v in values]

    def set_variable_frames(self) -> list[Frame]:
        """The SetVariables frames received so far."""
        return [f for f in self.frames if f.type == Msg.SET_VARIABLES]

    # ------------------------------------------------------------------------------------ serving
    def _serve(self) -> None:
        while not self._closing:
            try:
                conn, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            old, self._client = self._client, conn
            if old is not None:
                _close_quietly(old)  # like the playground: the newcomer replaces the old client
            self.connections += 1
            threading.Thread(target=self._session, args=(conn,), daemon=True).start()

    def _session(self, conn: socket.socket) -> None:
        decoder = FrameDecoder(plausible=plausible_host_frame)
        conn.settimeout(0.05)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        while not self._closing and self._client is conn:
            try:
                data = conn.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            if hasattr(socket, "TCP_QUICKACK"):
                # acknowledge at once, like a microcontroller's TCP bridge: a client without TCP_NODELAY
                # (asebamedulla) would otherwise wait ~40 ms for the delayed ACK before its next frame
                try:
                    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)
                except OSError:  # the test dropped the link under us: the session is over
                    break
            for frame in decoder.feed(data):
                self.frames.append(frame)
                try:
                    self._handle(conn, frame)
                except OSError:
                    break
        _close_quietly(conn)

    def _reply(self, conn: socket.socket, msg_type: int, payload: bytes) -> None:
        data = encode_frame(msg_type, payload, source=self.node_id)
        f = self.faults
        if f.delay_s:
            time.sleep(f.delay_s)
        if f.garbage:
            conn.sendall(f.garbage)
            if not f.garbage_every_reply:
                f.garbage = b""
        if f.tear_pause_s:
            cut = min(len(data) - 1, 3)
            conn.sendall(data[:cut])
            time.sleep(f.tear_pause_s)
            conn.sendall(data[cut:])
        else:
            conn.sendall(data)

    def _handle(self, conn: socket.socket, frame: Frame) -> None:
        t = frame.type
        if t == Msg.LIST_NODES or t == Msg.GET_DESCRIPTION:
            self._reply(conn, Msg.NODE_PRESENT, encode_words([PROTOCOL_VERSION]))
        elif t == Msg.GET_NODE_DESCRIPTION:
            dest = frame.words(signed=False)[0]
            if dest == self.node_id:
                self._describe(conn)
        elif t == Msg.GET_VARIABLES:
            dest, offset, count = frame.words(signed=False)[:3]
            if dest != self.node_id or offset in self.faults.mute_offsets:
                return
            if offset + count > self.variables_size:
                return
            with self.lock:
                values = self.memory[offset : offset + count]
            self._reply(conn, Msg.VARIABLES, encode_words([offset, *values]))
        elif t == Msg.SET_VARIABLES:
            words = frame.words(signed=False)
            dest, offset, values = (
                words[0],
                words[1],
                [struct.unpack("<h", struct.pack("<H", w))[0] for w in words[2:]],
            )
            if dest != self.node_id or offset + len(values) > self.variables_size:
                return
            with self.lock:
                self.memory[offset : offset + len(values)] = values
                self._motors_follow_targets()

    def _motors_follow_targets(self) -> None:
        # measured speed = target, as Enki reports it (docs/reference.md, "Thymio II")
        for side in ("left", "right"):
            t_off, _ = self.layout[f"motor.{side}.target"]
            s_off, _ = self.layout[f"motor.{side}.speed"]
            self.memory[s_off] = max(-500, min(500, self.memory[t_off]))

    def _describe(self, conn: socket.socket) -> None:
        header = encode_string(self.name) + encode_words(
            [PROTOCOL_VERSION, 1534, 32, self.variables_size, len(self.layout), len(LOCAL_EVENTS), 1]
        )
        self._reply(conn, Msg.DESCRIPTION, header)
        for var_name, (_, size) in self.layout.items():
            self._reply(conn, Msg.NAMED_VARIABLE_DESCRIPTION, encode_words([size]) + encode_string(var_name))
        for ev, doc in LOCAL_EVENTS:
            self._reply(conn, Msg.LOCAL_EVENT_DESCRIPTION, encode_string(ev) + encode_string(doc))
        native = (
            encode_string("math.fill")
            + encode_string("fills dest with constant value")
            + encode_words([2])
            + encode_words([-1])
            + encode_string("dest")
            + encode_words([1])
            + encode_string("value")
        )
        self._reply(conn, Msg.NATIVE_FUNCTION_DESCRIPTION, native)

    # ------------------------------------------------------------------------------------ faults
    def drop_client(self) -> None:
        """Close the current client's connection (the cable pulled, the simulator gone)."""
        client, self._client = self._client, None
        if client is not None:
            _close_quietly(client)

    def _close(self) -> None:
        self._closing = True
        self.drop_client()
        _close_quietly(self._server)
        self._thread.join(timeout=1.0)


def _close_quietly(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    try:
        sock.close()
    except OSError:
        pass


class FaultProxy(Closeable):
    """A TCP proxy between a driver and a real Aseba endpoint (Aseba Playground) that breaks the link.

    Connect the driver to ``url``; bytes go through to ``upstream_port`` both ways. Set ``garbage`` to
    bytes that are slipped into the node-to-host stream every ``garbage_every`` forwarded chunks, or set
    ``blackhole`` to swallow everything the node sends (requests then get no answer).
    """

    def __init__(self, upstream_port: int, *, upstream_host: str = "127.0.0.1") -> None:
        self.upstream = (upstream_host, upstream_port)
        self.garbage = b""
        self.garbage_every = 1
        self.blackhole = False
        self.injected_bytes = 0
        self._server = socket.create_server(("127.0.0.1", 0))
        self._server.settimeout(0.05)
        self.port = self._server.getsockname()[1]
        self._closing = False
        self._socks: list[socket.socket] = []
        self._thread = threading.Thread(target=self._serve, name=f"aseba-proxy:{self.port}", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def _serve(self) -> None:
        while not self._closing:
            try:
                down, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                up = socket.create_connection(self.upstream, timeout=2.0)
            except OSError:
                _close_quietly(down)
                continue
            for sock in (down, up):  # forward small frames at once, as the endpoints would see them
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._socks += [down, up]
            threading.Thread(target=self._pump, args=(down, up, False), daemon=True).start()
            threading.Thread(target=self._pump, args=(up, down, True), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, from_node: bool) -> None:
        src.settimeout(0.05)
        chunks = 0
        while not self._closing:
            try:
                data = src.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            try:
                if from_node:
                    if self.blackhole:
                        continue
                    chunks += 1
                    if self.garbage and chunks % max(1, self.garbage_every) == 0:
                        dst.sendall(self.garbage)
                        self.injected_bytes += len(self.garbage)
                dst.sendall(data)
            except OSError:
                break
        _close_quietly(src)
        _close_quietly(dst)

    def _close(self) -> None:
        self._closing = True
        for s in self._socks:
            _close_quietly(s)
        _close_quietly(self._server)
        self._thread.join(timeout=1.0)
