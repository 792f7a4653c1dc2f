"""The Aseba protocol, spoken over anything pyserial's ``serial_for_url`` opens.

Addresses (docs/reference.md, "Aseba protocol"; docs/extending.md, "Robots by URL scheme"):

``serial:///dev/ttyACM0``
    a Thymio II on USB (CDC-ACM, 115200 8N1, DTR asserted, opened exclusively, input flushed);
    ``serial://`` is this project's scheme: the path after it goes to pyserial as a device name.
``socket://localhost:33333``
    any Aseba TCP endpoint: a robot in Aseba Playground, ``asebaswitch``, or a Thymio behind a
    Wireless dongle's TCP bridge.
``loop://``
    pyserial's loopback, for tests of the framing.

Wire format (aseba ``common/msg/msg.cpp``, reference.md §2.1): every frame is a 6-byte little-endian header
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

The package's parts (every name imports from ``opencsi.hardware.aseba`` as before, loaded on first use):

* :mod:`.protocol`: message types, frames, encoders, the resynchronising :class:`FrameDecoder`, the node
  description: pure, no I/O (what ``opencsi.hardware.aseba_peer``, the test peer, is built on);
* :mod:`.transport`: :func:`open_port` (pyserial, the USB port's settings and lock, errors with the fix);
* :mod:`.link`: :class:`AsebaLink` (reader thread, requests, keep-alive, loss) and :class:`AsebaNode`.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> the submodule that defines it (imported when the name is first used)
_EXPORTS = {
    **dict.fromkeys(
        (
            "HEADER_BYTES",
            "HOST_MESSAGE_TYPES",
            "HOST_SOURCE",
            "MAX_PAYLOAD_BYTES",
            "MIN_PROTOCOL_VERSION",
            "PROTOCOL_VERSION",
            "USER_EVENT_MAX_TYPE",
            "Frame",
            "FrameDecoder",
            "Msg",
            "NodeDescription",
            "Variable",
            "decode_string",
            "encode_frame",
            "encode_string",
            "encode_words",
            "plausible_host_frame",
            "plausible_node_frame",
        ),
        "protocol",
    ),
    **dict.fromkeys(("THYMIO_BAUDRATE", "open_port"), "transport"),
    **dict.fromkeys(("AsebaLink", "AsebaNode", "LinkStats"), "link"),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
