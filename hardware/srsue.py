"""The real SDR as a :class:`~opencsi.parts.radio.Radio`: run the modified srsLTE UE, stop it, collect
its files.

What the original rig did per stop (docs/reference.md §1): start ``srsue ue.conf``, wait until ``ce.txt``
exceeds 20 MB (about 1.1 s of subframes), stop it with SIGINT, give up after a 30 s timeout and 10 tries;
a ``ping`` to the UE address keeps the link up. This class does the same with every number in
``[radio]`` of the config (``srsue_command``, ``ue_conf``, ``threshold_bytes``, ``timeout_s``, ``tries``,
``stop_grace_s``, ``keepalive_command``), and can stop on the requested number of subframes instead of a
byte count: it follows ``ce.txt`` as it grows and counts distinct subframes (TTI changes between
STOP-terminated records, so torn records from the PHY threads do not fool it).

Each try runs in a fresh working folder (srsue writes its three files in its working directory); the
command's output goes to ``srsue.log`` there. On success the three files are moved to the stop's folder;
a failed try's folder is kept for inspection, with its reason logged.

Tests point ``srsue_command`` at the stand-in program ``python -m opencsi.twin.srsue`` (the channel twin's
CSI on disk as srsue writes it, with a real UE's failures on request); nothing here knows the difference.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from opencsi.config import Config, RadioConfig
from opencsi.errors import ConfigError, RadioError
from opencsi.formats.srsfiles import CE_RECORD_FLOATS, CE_STOP, TTI_MODULO
from opencsi.parts.clock import BuildContext, Clock
from opencsi.parts.radio import Radio

log = logging.getLogger(__name__)

FILES = ("ce.txt", "else.txt", "info.txt")
#: how often the growing ce.txt is looked at
POLL_S = 0.02


class CeProgress:
    """Counts the subframes in a growing ``ce.txt`` by reading only what was appended since last time.

    A record is 11 little-endian float32 ``TTI, SC_ID, A0, P0, ..., P3, STOP`` with ``STOP = 123.0``. A
    record counts only when its STOP directly follows another STOP (or the file start), its TTI is an
    integer in ``0..10239`` and its SC_ID an integer in ``0..1199``: records torn by the PHY threads, and
    a real 123.0 inside a record (TTI 123, subcarrier 123), then never count. The subframe count is the
    number of distinct TTIs seen, so it can only lag the truth, never run ahead of it (at most 10240
    subframes, one TTI period; use ``threshold_bytes`` beyond that).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self._carry = b""
        self._ttis: set[int] = set()
        self._at_start = True

    @property
    def subframes(self) -> int:
        return len(self._ttis)

    @property
    def size_bytes(self) -> int:
        try:
            return self.path.stat().st_size
        except FileNotFoundError:
            return 0

    def update(self) -> int:
        """Read the new bytes; return the subframe count so far."""
        try:
            with open(self.path, "rb") as f:
                f.seek(self.offset)
                new = f.read()
        except FileNotFoundError:
            return self.subframes
        self.offset += len(new)
        data = self._carry + new
        usable = len(data) - len(data) % 4
        f32 = np.frombuffer(data[:usable], dtype="<f4")
        n = CE_RECORD_FLOATS
        is_stop = f32 == CE_STOP
        stops = np.flatnonzero(is_stop)
        # the candidate record's first float is n-1 before its STOP; the float before that must be a STOP
        first = stops - (n - 1)
        ok = first >= 0
        prev = first - 1
        chained = np.zeros(stops.shape, dtype=bool)
        chained[ok & (prev >= 0)] = is_stop[prev[ok & (prev >= 0)]]
        if self._at_start:
            chained |= first == 0
        ok &= chained
        if ok.any():
            tti = f32[first[ok]]
            sc = f32[first[ok] + 1]
            good = (tti >= 0) & (tti < TTI_MODULO) & (tti == np.round(tti))
            good &= (sc >= 0) & (sc < 1200) & (sc == np.round(sc))
            self._ttis.update(int(t) for t in np.unique(tti[good]))
        if stops.size:
            keep_from = int(stops[-1]) * 4  # keep the last STOP: the next record chains to it
            self._at_start = False
        else:
            keep_from = max(0, usable - n * 4)
            self._at_start = self._at_start and keep_from == 0
        self._carry = data[keep_from:]
        return self.subframes


@dataclass(frozen=True)
class TryResult:
    ok: bool
    reason: str
    work_dir: Path


class SrsueRadio(Radio):
    """Records with the modified srsLTE UE as configured in ``[radio]`` (see the module docstring)."""

    #: srsue writes what the cell sends until it is stopped: a recording holds n subframes or more
    realtime = True

    def __init__(self, cfg: RadioConfig, *, clock: Clock, base_dir: Path | None = None) -> None:
        super().__init__(clock)
        if not cfg.srsue_command:
            raise ConfigError("radio.srsue_command: empty; give the srsue binary (and its arguments)")
        if cfg.ue_conf and not Path(cfg.ue_conf).is_file():
            raise ConfigError(f"radio.ue_conf: {cfg.ue_conf} does not exist; give the path of your ue.conf")
        if shutil.which(cfg.srsue_command[0]) is None and not Path(cfg.srsue_command[0]).is_file():
            raise ConfigError(
                f"radio.srsue_command: {cfg.srsue_command[0]!r} not found on PATH; build the modified srsLTE "
                f"(docs/real-rig.md) and give its full path"
            )
        if cfg.tries < 1 or cfg.timeout_s <= 0 or cfg.threshold_bytes < 0 or cfg.subcarriers < 1:
            raise ConfigError("radio: tries >= 1, timeout_s > 0, threshold_bytes >= 0, subcarriers >= 1")
        self.cfg = cfg
        self.base_dir = Path(cfg.work_dir) if cfg.work_dir else base_dir
        self.tries_used: list[TryResult] = []

    @classmethod
    def from_config(cls, config: Config, ctx: BuildContext) -> SrsueRadio:
        return cls(config.radio, clock=ctx.clock)

    def command(self) -> list[str]:
        """The command line of one try: ``srsue_command`` with the ue.conf path appended or substituted."""
        cmd = list(self.cfg.srsue_command)
        conf = str(Path(self.cfg.ue_conf).resolve()) if self.cfg.ue_conf else ""
        if any("{ue_conf}" in a for a in cmd):
            return [a.replace("{ue_conf}", conf) for a in cmd]
        return cmd + ([conf] if conf else [])

    def _record(self, n_subframes: int, out_dir: Path, recording_id: int | None) -> None:
        if not self.cfg.threshold_bytes and n_subframes > TTI_MODULO:
            raise ValueError(f"subframes are counted up to {TTI_MODULO}; set radio.threshold_bytes instead")
        reasons = []
        for attempt in range(1, self.cfg.tries + 1):
            # beside the stop's folder, so that a failed try's folder and log outlive a scratch stop folder
            base = self.base_dir if self.base_dir is not None else out_dir.parent
            work = base / f".srsue-{out_dir.name}-try{attempt}"
            if work.exists():
                shutil.rmtree(work)
            work.mkdir(parents=True)
            result = self._try(n_subframes, work)
            self.tries_used.append(result)
            if result.ok:
                for name in FILES:
                    os.replace(work / name, out_dir / name)
                shutil.rmtree(work, ignore_errors=True)
                if attempt > 1:
                    log.warning("recorded %s on try %d of %d", out_dir, attempt, self.cfg.tries)
                return
            reasons.append(f"try {attempt}: {result.reason}")
            log.warning(
                "srsue try %d/%d for %s failed: %s (kept %s)",
                attempt,
                self.cfg.tries,
                out_dir,
                result.reason,
                work,
            )
        raise RadioError(
            f"srsue did not record {n_subframes} subframes into {out_dir} in {self.cfg.tries} tries "
            f"(timeout_s={self.cfg.timeout_s:g}): "
            + "; ".join(reasons[-3:])
            + ". Check the SDR (uhd_find_devices), the cell, and ue.conf; logs in the .srsue-* folders."
        )

    def _done(self, progress: CeProgress, n_subframes: int) -> bool:
        if self.cfg.threshold_bytes:
            return progress.size_bytes >= self.cfg.threshold_bytes
        return progress.update() >= n_subframes

    def _try(self, n_subframes: int, work: Path) -> TryResult:
        cmd = self.command()
        logf = open(work / "srsue.log", "wb")  # noqa: SIM115 - closed below
        keep = None
        try:
            try:
                proc = subprocess.Popen(
                    cmd,
                    cwd=work,
                    stdout=logf,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    start_new_session=True,
                )
            except OSError as exc:
                return TryResult(False, f"cannot start {cmd[0]}: {exc}", work)
            if self.cfg.keepalive_command:
                try:
                    keep = subprocess.Popen(
                        list(self.cfg.keepalive_command),
                        cwd=work,
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                        start_new_session=True,
                    )
                except OSError as exc:
                    log.warning("keep-alive command %s did not start: %s", self.cfg.keepalive_command, exc)
            progress = CeProgress(work / "ce.txt")
            deadline = time.monotonic() + self.cfg.timeout_s
            reason = ""
            while True:
                if self._done(progress, n_subframes):
                    break
                if proc.poll() is not None and not self._done(progress, n_subframes):
                    reason = f"srsue exited with {proc.returncode} after {progress.size_bytes} B of ce.txt"
                    break
                if time.monotonic() > deadline:
                    reason = (
                        f"timeout: {progress.subframes} of {n_subframes} subframes "
                        f"({progress.size_bytes} B of ce.txt) after {self.cfg.timeout_s:g} s"
                    )
                    break
                time.sleep(POLL_S)
            stopped_ok = _stop(proc, self.cfg.stop_grace_s)
            if reason:
                return TryResult(False, reason, work)
            if not stopped_ok:
                log.warning(
                    "srsue ignored SIGINT for %g s and was killed; its files may be cut short",
                    self.cfg.stop_grace_s,
                )
            missing = [n for n in FILES if not (work / n).is_file()]
            if missing:
                return TryResult(False, f"srsue wrote no {', '.join(missing)}", work)
            return TryResult(True, "", work)
        finally:
            if keep is not None:
                _stop(keep, 1.0, sig=signal.SIGTERM)
            logf.close()


def _stop(proc: subprocess.Popen, grace_s: float, sig: int = signal.SIGINT) -> bool:
    """Send ``sig`` to the process group; SIGKILL after ``grace_s``. True if it exited by itself."""
    if proc.poll() is not None:
        return True
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        return True
    try:
        proc.wait(timeout=grace_s)
        return True
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=5)
        return False
