"""A real LTE cell on loopback: the patched srsRAN ``srsenb`` over ZeroMQ, for the real ``srsue`` to camp on.

srsRAN's ZeroMQ radio (``--rf.device_name=zmq``) replaces the SDR by sockets: the eNodeB binds its transmit
stream and connects to the UE's, the UE the other way round, both at the sample rate of the cell's
bandwidth (:data:`SAMPLE_RATE_HZ`, srsRAN's ``srsran_sampling_freq_hz`` with standard LTE rates). No EPC
is started: without an MME the UE never attaches, but its PHY finds the cell, decodes the MIB and estimates
every downlink subframe, which is all the CSI needs. Over ZeroMQ each transmit port is its own stream with
no channel between them, so the cell has one port (a UE antenna sees one port's stream only).

:class:`ZmqCell` writes the configuration files (srsRAN's own examples from the build's source, overridden
on the command line), starts ``srsenb`` in its own folder with its log there, gives the ``srsue`` command
line (:meth:`ZmqCell.ue_command`) for ``[radio] srsue_command``, and stops the eNodeB.
"""

from __future__ import annotations

import logging
import shutil
import signal
import subprocess
import time
from pathlib import Path

from opencsi.errors import RadioError
from opencsi.hardware.srsran.build import Build
from opencsi.hardware.tcp_ports import free_tcp_port

log = logging.getLogger(__name__)

#: srsRAN's sample rate for each LTE bandwidth (lib/src/phy/common/phy_common.c, srsran_sampling_freq_hz:
#: 1.92 MHz x the FFT size / 128)
SAMPLE_RATE_HZ = {6: 1.92e6, 15: 3.84e6, 25: 5.76e6, 50: 11.52e6, 75: 15.36e6, 100: 23.04e6}
#: the example configuration's carrier (srsenb/rr.conf.example and srsue/ue.conf.example: band 7)
DL_EARFCN = 3350
#: the example cell's physical cell id (srsenb/rr.conf.example)
PCI = 1


class ZmqCell:
    """srsenb over ZeroMQ on 127.0.0.1, started by :meth:`start` (or ``with``) and stopped by :meth:`stop`.

    Args:
        build: the patched build (:func:`opencsi.hardware.srsran.build.find_build`).
        run_dir: folder for the configuration files and the eNodeB's log.
        n_prb: the cell's bandwidth in resource blocks (6, 15, 25, 50, 75, 100).
    """

    def __init__(self, build: Build, run_dir: Path, n_prb: int = 25) -> None:
        if n_prb not in SAMPLE_RATE_HZ:
            raise ValueError(f"n_prb must be one of {sorted(SAMPLE_RATE_HZ)}, got {n_prb}")
        self.build = build
        self.run_dir = Path(run_dir)
        self.n_prb = n_prb
        self.enb_tx_port = free_tcp_port()
        self.ue_tx_port = free_tcp_port()
        while self.ue_tx_port == self.enb_tx_port:
            self.ue_tx_port = free_tcp_port()
        self.proc: subprocess.Popen | None = None

    @property
    def srate_hz(self) -> float:
        return SAMPLE_RATE_HZ[self.n_prb]

    def _write_configs(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        src = self.build.root / "src"
        for name in ("enb.conf", "sib.conf", "rr.conf", "rb.conf"):
            shutil.copy(src / "srsenb" / f"{name}.example", self.run_dir / name)
        shutil.copy(src / "srsue" / "ue.conf.example", self.run_dir / "ue.conf")
        if self.n_prb == 6:
            # srsenb's own advice: the example's PRACH (offset 4, 6 PRB wide) does not fit into 6 PRB
            sib = self.run_dir / "sib.conf"
            sib.write_text(sib.read_text().replace("prach_freq_offset = 4;", "prach_freq_offset = 0;"))

    def enb_command(self) -> list[str]:
        args = (
            f"tx_port=tcp://127.0.0.1:{self.enb_tx_port},rx_port=tcp://127.0.0.1:{self.ue_tx_port},"
            f"id=enb,base_srate={self.srate_hz:.0f}"
        )
        d = self.run_dir
        return [
            str(self.build.binary("srsenb")),
            str(d / "enb.conf"),
            f"--enb.n_prb={self.n_prb}",
            "--enb.nof_ports=1",
            f"--enb_files.sib_config={d / 'sib.conf'}",
            f"--enb_files.rr_config={d / 'rr.conf'}",
            f"--enb_files.rb_config={d / 'rb.conf'}",
            "--rf.device_name=zmq",
            f"--rf.device_args={args}",
            f"--log.filename={d / 'enb.log'}",
            "--log.all_level=warning",
            "--expert.nof_phy_threads=1",
        ]

    def ue_command(self) -> list[str]:
        """The srsue command line for ``[radio] srsue_command``: ``{ue_conf}`` stands for ``ue.conf``."""
        args = (
            f"tx_port=tcp://127.0.0.1:{self.ue_tx_port},rx_port=tcp://127.0.0.1:{self.enb_tx_port},"
            f"id=ue,base_srate={self.srate_hz:.0f}"
        )
        return [
            str(self.build.binary("srsue")),
            "{ue_conf}",
            "--rf.device_name=zmq",
            f"--rf.device_args={args}",
            f"--rat.eutra.dl_earfcn={DL_EARFCN}",
            "--log.filename=ue.log",
            "--log.all_level=warning",
            "--phy.nof_phy_threads=1",
        ]

    @property
    def ue_conf(self) -> Path:
        return self.run_dir / "ue.conf"

    def start(self, *, new_session: bool = True) -> ZmqCell:
        """Write the configuration and start srsenb; raise :class:`RadioError` if it exits at once.

        ``new_session=False`` keeps srsenb in the caller's process group (a signal to the group reaches
        it: :mod:`.zmq_ue`)."""
        self._write_configs()
        logf = open(self.run_dir / "srsenb.out", "wb")  # noqa: SIM115 - the child holds it; closed in stop
        self._logf = logf
        self.proc = subprocess.Popen(
            self.enb_command(),
            cwd=self.run_dir,
            stdout=logf,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=new_session,
        )
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                tail = (self.run_dir / "srsenb.out").read_text(errors="replace").splitlines()[-5:]
                raise RadioError(f"srsenb exited with {self.proc.returncode}: " + " | ".join(tail))
            time.sleep(0.1)
        log.info(
            "srsenb (%d PRB, ZeroMQ ports %d/%d) running in %s",
            self.n_prb,
            self.enb_tx_port,
            self.ue_tx_port,
            self.run_dir,
        )
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGINT, then SIGKILL after ``grace_s``."""
        if self.proc is not None and self.proc.poll() is None:
            try:
                self.proc.send_signal(signal.SIGINT)
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        if getattr(self, "_logf", None) is not None:
            self._logf.close()
            self._logf = None

    def __enter__(self) -> ZmqCell:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
