"""GetVariables round trip and control-loop rate: this driver's socket transport beside asebamedulla's D-Bus.

The original rig talked to the Thymio through ``asebamedulla`` (Debian ``aseba``) and D-Bus: every
10 ms loop read ``prox.ground.delta`` with ``GetVariable`` and wrote ``motor.left.target`` and
``motor.right.target`` with two ``SetVariable`` calls (reference.md §1, §2.1). This benchmark measures, in
the same run and against the same Aseba node:

* the GetVariables round trip: direct over ``socket://`` (opencsi.hardware.aseba) vs ``GetVariable`` through
  asebamedulla on a private D-Bus session bus (jeepney client);
* the control-loop rate with no sleep: read ground + write both targets, direct (one GetVariables, one
  SetVariables) vs through medulla (one GetVariable, two SetVariable, as the original did); plus the
  ThymioRobot loop (ground pushed by the robot at 10 Hz, one SetVariables per iteration).

Two nodes: the in-process :class:`opencsi.hardware.aseba_peer.AsebaPeer` (Python threads in this process, so
its
figures move with the machine's load) and a Thymio in a headless Aseba Playground (a separate process; it
answers GetVariables at once, its physics steps every 30 ms). The two paths take turns, three rounds each;
figures are medians; ratios are socket over medulla (higher is better for rates, lower for times).

What the figures show here: over TCP, medulla's Set, Set, Get sequence stalls on Nagle's algorithm
against the peer's delayed ACK (~60 ms per loop against the playground), and a single GetVariable waits
behind it whenever medulla has unacknowledged bytes out (its round trip is then ~26 ms instead of 0.15 ms:
the per-round figures show which); this driver sets TCP_NODELAY.
On USB serial, as the original rig ran, there is no Nagle; that path needs a robot to measure.

Run: ``python -m tests.benchmarks.bench_aseba [--n 200] [--loop-s 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack

log = logging.getLogger(__name__)

MEDULLA_SERVICE = "ch.epfl.mobots.Aseba"
MEDULLA_IFACE = "ch.epfl.mobots.AsebaNetwork"


def timed(fn: Callable[[], object], n: int) -> list[float]:
    """``n`` wall-clock durations of ``fn()`` in seconds."""
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def loop_rate_hz(step: Callable[[], object], seconds: float) -> float:
    """Iterations per second of ``step`` run back to back for ``seconds``."""
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step()
        n += 1
    return n / (time.perf_counter() - t0)


class Medulla:
    """asebamedulla connected to one Aseba TCP endpoint, on a private D-Bus session bus."""

    def __init__(self, target_port: int, *, start_timeout_s: float = 10.0) -> None:
        from jeepney import DBusAddress
        from jeepney.io.blocking import open_dbus_connection

        from opencsi.hardware.playground import free_tcp_port

        self.dbus = subprocess.Popen(
            ["dbus-daemon", "--session", "--nofork", "--print-address=1"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
        )
        self.bus = self.dbus.stdout.readline().strip()
        env = dict(os.environ, DBUS_SESSION_BUS_ADDRESS=self.bus)
        # -p: medulla would also bind 33333 (docs/reference.md, "Aseba Playground")
        self.proc = subprocess.Popen(
            ["asebamedulla", "-p", str(free_tcp_port()), f"tcp:127.0.0.1;{target_port}"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.conn = open_dbus_connection(bus=self.bus)
        self.addr = DBusAddress("/", bus_name=MEDULLA_SERVICE, interface=MEDULLA_IFACE)
        deadline = time.monotonic() + start_timeout_s
        while time.monotonic() < deadline:
            reply = self._call("GetNodesList")
            if reply is not None and reply[0]:
                self.node = reply[0][0]
                return
            time.sleep(0.1)
        self.close()
        raise RuntimeError("asebamedulla did not list the node in time")

    def _call(self, method: str, sig: str = "", args: tuple = ()):
        from jeepney import new_method_call
        from jeepney.low_level import MessageType

        msg = new_method_call(self.addr, method, sig, args) if sig else new_method_call(self.addr, method)
        reply = self.conn.send_and_get_reply(msg, timeout=2.0)
        return None if reply.header.message_type == MessageType.error else reply.body

    def get(self, name: str) -> list[int]:
        body = self._call("GetVariable", "ss", (self.node, name))
        if body is None:
            raise RuntimeError(f"GetVariable {name} failed")
        return list(body[0])

    def set(self, name: str, values: list[int]) -> None:
        """SetVariable is a no-reply method in medulla: send it without waiting, as a client would."""
        from jeepney import MessageFlag, new_method_call

        msg = new_method_call(self.addr, "SetVariable", "ssan", (self.node, name, values))
        msg.header.flags |= MessageFlag.no_reply_expected
        self.conn.send(msg)

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass
        for p in (self.proc, self.dbus):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(timeout=5)
        if self.dbus.stdout:
            self.dbus.stdout.close()


def _socket_round(url: str, n: int, loop_s: float) -> dict[str, float]:
    from opencsi.hardware.aseba import AsebaLink, AsebaNode
    from opencsi.hardware.thymio import ThymioRobot
    from opencsi.parts.clock import WallClock

    res: dict[str, float] = {}
    link = AsebaLink(url, timeout_s=1.0)
    try:
        node = AsebaNode(link)
        targets = ["motor.left.target", "motor.right.target"]
        res["socket_rtt_ms"] = statistics.median(timed(lambda: node.get("prox.ground.delta"), n)) * 1e3

        def direct_step() -> None:
            node.get("prox.ground.delta")
            node.set(targets, [0, 0])

        res["socket_loop_hz"] = loop_rate_hz(direct_step, loop_s)
    finally:
        link.close()
    robot = ThymioRobot(url + "?watchdog_s=5", clock=WallClock())
    try:

        def robot_step() -> None:
            robot.ground()
            robot.set_targets(0, 0)

        robot.ground()
        res["robot_loop_hz"] = loop_rate_hz(robot_step, loop_s)
    finally:
        robot.close()
    return res


def _medulla_round(port: int, n: int, loop_s: float) -> dict[str, float]:
    res: dict[str, float] = {}
    med = Medulla(port)
    try:
        med.get("prox.ground.delta")
        res["medulla_rtt_ms"] = statistics.median(timed(lambda: med.get("prox.ground.delta"), n)) * 1e3

        def medulla_step() -> None:
            med.get("prox.ground.delta")
            med.set("motor.left.target", [0])
            med.set("motor.right.target", [0])

        res["medulla_loop_hz"] = loop_rate_hz(medulla_step, loop_s)
    finally:
        med.close()
    # the playground notices a closed client lazily; a client connecting at once can be dropped with it
    time.sleep(0.5)
    return res


def measure(name: str, port: int, n: int, loop_s: float, with_medulla: bool, rounds: int = 3) -> dict:
    """All figures for one node on ``127.0.0.1:port``: medians over ``rounds`` alternating rounds.

    The two paths take turns (the node serves one TCP client at a time, like the playground), so that a
    change of machine load during the run hits both alike.
    """
    per_round: list[dict[str, float]] = []
    for _ in range(rounds):
        r = _socket_round(f"socket://127.0.0.1:{port}", n, loop_s)
        if with_medulla:
            r.update(_medulla_round(port, n, loop_s))
        per_round.append(r)
    out = {k: statistics.median(r[k] for r in per_round) for k in per_round[0]}
    for k in ("socket_rtt_ms", "medulla_rtt_ms"):
        if k in per_round[0]:
            out[k + "_rounds"] = [r[k] for r in per_round]  # type: ignore[assignment]
    return out


def report(name: str, res: dict) -> list[str]:
    lines = [f"[{name}]"]
    rounds = ", ".join(
        f"{k.split('_')[0]} " + "/".join(f"{v:.3g}" for v in res[k + "_rounds"])
        for k in ("socket_rtt_ms", "medulla_rtt_ms")
        if k + "_rounds" in res
    )
    lines.append(f"  GetVariables round trip, median: socket {res['socket_rtt_ms']:.3f} ms")
    if "medulla_rtt_ms" in res:
        lines[-1] += (
            f"  |  asebamedulla D-Bus {res['medulla_rtt_ms']:.3f} ms"
            f"  |  socket/medulla = {res['socket_rtt_ms'] / res['medulla_rtt_ms']:.3g}"
        )
    if rounds:
        lines.append(f"  round trips per round (ms): {rounds}")
    lines.append(
        f"  control loop, back to back (read ground + set both targets): socket "
        f"{res['socket_loop_hz']:.0f} Hz"
    )
    if "medulla_loop_hz" in res:
        lines[-1] += (
            f"  |  asebamedulla D-Bus {res['medulla_loop_hz']:.0f} Hz"
            f"  |  socket/medulla = {res['socket_loop_hz'] / res['medulla_loop_hz']:.3g}"
        )
    lines.append(
        f"  ThymioRobot loop (ground pushed by the robot, no round trip; host-bound): "
        f"{res['robot_loop_hz']:.0f} Hz"
    )
    if "medulla_loop_hz" in res:
        lines[-1] += f"  |  ThymioRobot/medulla = {res['robot_loop_hz'] / res['medulla_loop_hz']:.1f}"
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=200, help="round trips per figure")
    p.add_argument("--loop-s", type=float, default=2.0, help="seconds per loop-rate figure")
    p.add_argument("--quick", action="store_true", help="tiny sizes, the in-process peer only (smoke test)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    n, loop_s = (5, 0.2) if args.quick else (args.n, args.loop_s)
    rounds = 1 if args.quick else 3
    with_medulla = shutil.which("asebamedulla") is not None and shutil.which("dbus-daemon") is not None
    if not with_medulla:
        print("asebamedulla or dbus-daemon missing (Debian aseba, dbus): socket figures only")
    from opencsi.hardware.aseba_peer import AsebaPeer
    from opencsi.hardware.playground import Playground, PlaygroundRobot, playground_missing_reason
    from opencsi.parts.robot import Pose2D

    out: list[str] = [
        f"bench_aseba: n={n} round trips, {loop_s:g} s per loop rate, medians of {rounds} "
        f"alternating rounds; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    ]
    with ExitStack() as stack:
        peer = stack.enter_context(AsebaPeer())
        out += report(
            "in-process Aseba peer (transport cost)",
            measure("peer", peer.port, n, loop_s, with_medulla, rounds),
        )
        reason = playground_missing_reason()
        if args.quick:
            pass
        elif reason:
            out.append(f"[Aseba Playground] skipped: {reason}")
        else:
            pg = stack.enter_context(Playground([PlaygroundRobot(Pose2D(1.0, 1.0, 0.0), 0)]))
            out += report(
                "Thymio in Aseba Playground",
                measure("playground", pg.robots[0].port, n, loop_s, with_medulla, rounds),
            )
    print("\n".join(out))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
