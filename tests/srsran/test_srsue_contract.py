"""One contract for the real patched srsue (over ZeroMQ, on srsenb) and the stand-in
``python -m opencsi.twin.srsue``: the same checks on both, so the stand-in the CI runs is held to what the
real program does.

Each case starts the program as ``hardware/srsue.py`` does (its own folder, its own session, stdin
closed), follows ``ce.txt`` with the driver's :class:`~opencsi.hardware.srsue.CeProgress`, stops it with
SIGINT and checks: startup (it names the cell it found, as srsue's ``search.cc`` prints it, and info.txt
agrees), output (the three files parse without a lost byte, every subframe's subcarriers 0..4 N_PRB - 1,
the ports the cell lacks written as zeros), signals (SIGINT: exit 0 within the driver's grace, the files
cut on record boundaries) and file growth (``ce.txt`` grows while it runs, at a subframe rate measured
against real time).
"""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from opencsi.formats.srsfiles import assemble_csi, parse_ce, parse_else, parse_info
from opencsi.hardware.srsue import CeProgress
from tests.srsran.conftest import checkout_env, zmq_ue_command

pytestmark = pytest.mark.srsran

#: subframes a case waits for before SIGINT
N_SUBFRAMES = 300
#: the grace after SIGINT the driver is given here ([radio] stop_grace_s): srsue's forced exit after 5 s
#: and the rehearsal's srsenb stop after it
GRACE_S = 10.0
FOUND = re.compile(r"Found Cell:\s+Mode=FDD, PCI=(\d+), PRB=(\d+), Ports=(\d+)")


@dataclasses.dataclass
class UeRun:
    returncode: int
    stdout: str
    work: Path
    #: (wall s since start, ce.txt bytes) sampled while it ran
    growth: list[tuple[float, int]]
    #: wall seconds from the first ce.txt byte to the N_SUBFRAMES-th subframe
    record_s: float
    stop_s: float


def run_ue(cmd: list[str], work: Path, timeout_s: float = 120.0) -> UeRun:
    """Start ``cmd`` in ``work`` as the driver does; SIGINT once ``ce.txt`` holds N_SUBFRAMES subframes."""
    work.mkdir(parents=True, exist_ok=True)
    log = open(work / "srsue.log", "wb")  # noqa: SIM115 - closed below
    t0 = time.monotonic()
    proc = subprocess.Popen(
        cmd,
        cwd=work,
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
        env=checkout_env(),
    )
    progress, growth, first = CeProgress(work / "ce.txt"), [], None
    try:
        while progress.update() < N_SUBFRAMES:
            size = progress.size_bytes
            growth.append((time.monotonic() - t0, size))
            if size and first is None:
                first = time.monotonic()
            assert proc.poll() is None, f"{cmd[0]} exited with {proc.returncode} before recording"
            assert time.monotonic() - t0 < timeout_s, f"{progress.subframes} subframes in {timeout_s} s"
            time.sleep(0.02)
        record_s = time.monotonic() - (first or t0)
        t_int = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        rc = proc.wait(timeout=GRACE_S)
        stop_s = time.monotonic() - t_int
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
    return UeRun(rc, (work / "srsue.log").read_text(errors="replace"), work, growth, record_s, stop_s)


@pytest.fixture(scope="module", params=["stand-in", "srsue"])
def ue(request, tmp_path_factory) -> tuple[str, UeRun]:
    tmp_path = tmp_path_factory.mktemp(request.param)
    if request.param == "stand-in":
        conf = tmp_path / "ue.conf"
        conf.write_text("[rf]\ndevice_name = uhd\n[twin]\nfaults = false\nattach_s = 0.2\n")
        cmd = [sys.executable, "-m", "opencsi.twin.srsue", str(conf)]
    else:
        request.getfixturevalue("fftw_wisdom")
        cmd = zmq_ue_command()
    return request.param, run_ue(cmd, tmp_path / "work")


def test_startup_names_the_cell_that_info_txt_records(ue) -> None:
    name, run = ue
    m = FOUND.search(run.stdout)
    assert m, f"{name}: no 'Found Cell' line in its output:\n{run.stdout[-800:]}"
    pci, prb, ports = (int(g) for g in m.groups())
    info = parse_info(run.work / "info.txt").values
    assert (info[:, 0] == pci).all() and (info[:, 1] == prb).all() and (info[:, 2] == ports).all(), info[:3]
    assert (info[:, 3] == 1).all(), f"{name}: one receive antenna"


def test_output_parses_whole_with_4_nprb_subcarriers_and_zeros_for_absent_ports(ue) -> None:
    name, run = ue
    ce = parse_ce(run.work / "ce.txt")
    el = parse_else(run.work / "else.txt")
    info = parse_info(run.work / "info.txt")
    for rep in (ce.report, el.report, info.report):  # a cut last record only (the SIGINT case)
        assert len(rep.gaps) <= 1 and rep.trailing_bytes < 44, f"{name}: {rep.summary()}"
    prb, ports = int(info.values[0, 1]), int(info.values[0, 2])
    m = assemble_csi(ce)
    assert m.report.n_subcarriers == 4 * prb, f"{name}: {m.report.n_subcarriers} subcarriers for {prb} PRB"
    assert len(m) >= N_SUBFRAMES and not m.repaired.any()
    csi = m.csi()
    assert (np.abs(csi[:, :ports]) > 0).all(), f"{name}: a port the cell sends reads zero"
    assert (csi[:, ports:] == 0).all(), f"{name}: ports {ports}..3 the cell lacks are not zero"
    # the same subframes in the three files, but for each file's unwritten last stdio buffer (4 KiB: 1.5
    # subframes of ce.txt at 15 PRB, 48 of else.txt, 204 of info.txt) when srsue is killed
    sets = [set(el.tti.tolist()), set(info.tti.tolist()), set(m.tti.tolist())]
    common = set.intersection(*sets)
    assert all(len(x - common) <= 4096 // 20 + 1 for x in sets), f"{name}: the three files' TTIs differ"
    if run.returncode == 0:
        assert sets[0] == sets[1] == sets[2], f"{name}: the three files' TTIs differ"


def test_sigint_stops_it_within_the_grace_losing_at_most_the_last_stdio_buffer(ue) -> None:
    """SIGINT stops both within the driver's grace. The stand-in exits 0 with its files on record
    boundaries. The real srsue over ZeroMQ cannot shut its radio down (srsenb, paced by the UE's
    transmitter, stops sending; the receiver blocks), so srsRAN's handler kills it after 5 s
    (lib/src/support/signal_handler.cc: "Couldn't stop after 5s. Forcing exit."), and what the patch had
    not yet written from each file's stdio buffer (under 4 KiB) is lost: each file ends on a 4 KiB block,
    its last record possibly cut. Nothing before that is lost."""
    name, run = ue
    assert run.stop_s < GRACE_S, f"{name} took {run.stop_s:.1f} s to stop"
    sizes = {n: (run.work / n).stat().st_size for n in ("ce.txt", "else.txt", "info.txt")}
    if run.returncode == 0:  # a clean exit
        assert sizes["ce.txt"] % 44 == 0 and sizes["else.txt"] % 84 == 0 and sizes["info.txt"] % 20 == 0, (
            sizes
        )
        return
    assert name == "srsue" and run.returncode == 137 and "Forcing exit" in run.stdout, (
        f"{name} exited {run.returncode}:\n{run.stdout[-600:]}"
    )
    for n, rec in (("ce.txt", parse_ce), ("else.txt", parse_else), ("info.txt", parse_info)):
        r = rec(run.work / n).report
        tail = r.trailing_bytes + sum(int(length) for off, length in r.gaps if off + length >= sizes[n] - 3)
        assert tail == sum(int(length) for _, length in r.gaps) + r.trailing_bytes, (
            f"{n}: a gap before the end"
        )
        assert tail < 4096, f"{n}: {tail} bytes lost at the end"


def test_ce_txt_grows_while_it_runs_near_real_time(ue) -> None:
    name, run = ue
    sizes = [s for _, s in run.growth]
    assert sizes == sorted(sizes), f"{name}: ce.txt shrank"
    assert len(set(sizes)) > 3, f"{name}: ce.txt grew in fewer than 3 steps: {sorted(set(sizes))[:5]}"
    rate = N_SUBFRAMES / run.record_s
    print(f"{name}: {rate:.0f} subframes per second of wall time ({rate / 1000:.2f} x real time)")
    # over ZeroMQ srsenb and srsue pace each other; on 2 shared cores they may fall below real time
    assert rate > 100, f"{name}: {rate:.0f} subframes/s"
