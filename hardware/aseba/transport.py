"""Opening the byte stream an Aseba link runs over: pyserial's ``serial_for_url`` for ``socket://`` and
``loop://``, a locked, DTR-asserted 115200 8N1 port for a Thymio on USB, with errors that say the fix."""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable

from opencsi.errors import RobotError

log = logging.getLogger(__name__)

#: USB serial settings of the Thymio II (docs/reference.md, "Aseba protocol")
THYMIO_BAUDRATE = 115200


def open_port(url: str, *, baudrate: int = THYMIO_BAUDRATE, exclusive: bool = True, timeout_s: float = 0.02):
    """Open ``url`` with pyserial: ``serial://PATH`` (a device), ``socket://``, ``loop://``, or a bare path.

    For a device: 115200 8N1, DTR asserted (the Thymio firmware only talks while DTR is set), an exclusive
    lock (``flock`` through pyserial, then ``TIOCEXCL``), and the input buffer flushed, dropping whatever
    a previous program left half-read.  Failures raise :class:`RobotError` naming the port and the usual
    causes, with the fix.
    """
    import serial  # pyserial: imported here so that ``import opencsi.hardware.aseba`` stays light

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

    try:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    except OSError as exc:  # pragma: no cover
        log.debug("TCP_NODELAY not set on %s: %s", port.portstr, exc)


def _quickack_setter(port) -> Callable[[], None] | None:
    """On a Linux TCP link, a function that makes the next ACKs immediate (``TCP_QUICKACK``, which the
    kernel clears again by itself, so it is re-armed after every read). A peer that does not set
    TCP_NODELAY (Aseba Playground) otherwise holds its next reply until our delayed ACK: round trips of
    0.08 ms turned into 60 ms in some rounds of tests/benchmarks/bench_aseba.py."""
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
        # POSIX only: a missing module is handled below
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
