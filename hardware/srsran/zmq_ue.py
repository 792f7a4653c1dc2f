"""The real patched srsue on its own ZeroMQ cell, as one program: ``python -m opencsi.hardware.srsran.zmq_ue
[ue.conf] [--prb N]``.

Over ZeroMQ an srsenb serves the first UE that connects only: srsRAN's ZeroMQ radio pairs request and
reply sockets (``lib/src/phy/rf/rf_zmq_imp_rx.c``), and once a UE is stopped mid-request the eNodeB's
receiver waits for a reply that never comes. The rig's driver starts srsue afresh for every stop, so for
the rehearsal this program is the "srsue" of ``[radio] srsue_command``: it starts a fresh srsenb
(:class:`~opencsi.hardware.srsran.zmq.ZmqCell`, in ``./enb/``, its pid in ``enb/srsenb.pid``), runs the
patched srsue in the working directory (where it writes ce.txt, else.txt and info.txt), passes SIGINT and
SIGTERM on to srsue, then stops the eNodeB, and exits with srsue's status. The ``ue.conf`` argument is
accepted and ignored (the cell's own ``ue.conf`` is used: the two must agree on ports and rates).
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from opencsi.hardware.srsran.build import HOW_TO_BUILD, find_build
from opencsi.hardware.srsran.zmq import ZmqCell

#: srsue kills itself 5 s after SIGINT when its radio cannot stop (lib/src/support/signal_handler.cc)
UE_STOP_S = 7.0


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    prb = 15
    if "--prb" in args:
        prb = int(args[args.index("--prb") + 1])
    build = find_build()
    if build is None:
        print(f"zmq_ue: no srsRAN build: {HOW_TO_BUILD}", flush=True)
        return 2
    # everything in this program's process group: the driver's SIGINT (and SIGKILL) reaches all three
    cell = ZmqCell(build, Path.cwd() / "enb", n_prb=prb).start(new_session=False)
    (cell.run_dir / "srsenb.pid").write_text(f"{cell.proc.pid}\n")
    cmd = [a.replace("{ue_conf}", str(cell.ue_conf)) for a in cell.ue_command()]
    ue = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)

    def forward(signum, frame):  # noqa: ARG001 - signal handler signature
        if ue.poll() is None:
            ue.send_signal(signal.SIGINT)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    try:
        rc = ue.wait()
    finally:
        if ue.poll() is None:
            try:
                ue.wait(timeout=UE_STOP_S)
            except subprocess.TimeoutExpired:
                ue.kill()
                ue.wait()
        cell.stop(grace_s=1.0)
    # srsue's own forced exit (SIGKILL) as a shell reports it
    return 128 + signal.SIGKILL if rc == -signal.SIGKILL else rc


if __name__ == "__main__":
    sys.exit(main())
