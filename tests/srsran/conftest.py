"""Fixtures of the tests that need srsRAN 4G built with the CSI patch (``opencsi srsran build``).

Every test here carries the ``srsran`` marker. The ones that need the build are opt-in: they run when
asked for (``make test-srsran``, i.e. ``pytest -m srsran``, or ``OPENCSI_SRSRAN=1``) and a build of this
checkout's patch is found (``$OPENCSI_SRSRAN_BUILD`` or the cache,
``opencsi.hardware.srsran.build.find_build``); otherwise they skip with the reason saying how to run them.
They are not part of a plain ``make test``: the real srsenb and srsue pace each other over ZeroMQ below
real time on 2 cores, and a run beside other heavy work can flag subcarriers (seen once here at load 12).
The ZeroMQ cell runs at ``$OPENCSI_SRSRAN_PRB`` resource
blocks (default :data:`ZMQ_PRB`, what 2 shared cores keep up with: docs/real-rig.md).
"""

from __future__ import annotations

import os

import pytest

from tests.repo import REPO_ROOT

#: the ZeroMQ cell's bandwidth in the tests: 15 PRB (3 MHz). Over ZeroMQ srsenb and srsue pace each
#: other, so no bandwidth is lost, only slowed: measured on 2 cores shared at load 9, 6 PRB ran at 0.27 x
#: real time and 15 PRB at 0.61 x; 25 PRB did not reach its first estimate within 20 s (docs/real-rig.md)
ZMQ_PRB = int(os.environ.get("OPENCSI_SRSRAN_PRB", "15"))


@pytest.fixture(autouse=True)
def this_checkout_on_pythonpath(monkeypatch):
    """Programs the tests start (the stand-in srsue) run this checkout's code."""
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    )


@pytest.fixture(scope="session")
def srsran_build(request):
    """The patched build, or a skip that says how to make one."""
    from opencsi.hardware.srsran.build import HOW_TO_BUILD, find_build

    asked = "srsran" in (request.config.getoption("markexpr") or "") or os.environ.get("OPENCSI_SRSRAN")
    if not asked:
        pytest.skip(
            "the real srsRAN tests are opt-in: make test-srsran (pytest -m srsran) or OPENCSI_SRSRAN=1"
        )
    build = find_build()
    if build is None:
        pytest.skip(f"no srsRAN build of this patch: {HOW_TO_BUILD}")
    return build


def checkout_env() -> dict[str, str]:
    """The environment with this checkout first on PYTHONPATH (for programs a module fixture starts)."""
    path = os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    return {**os.environ, "PYTHONPATH": path}


def zmq_ue_command() -> list[str]:
    """The rehearsal's "srsue": a fresh srsenb and the patched srsue per start (``opencsi.hardware.srsran.
    zmq_ue``: an srsenb over ZeroMQ serves only the first UE that connects)."""
    import sys

    return [sys.executable, "-m", "opencsi.hardware.srsran.zmq_ue", "--prb", str(ZMQ_PRB)]


@pytest.fixture(scope="module")
def zmq_cell(srsran_build, tmp_path_factory):
    """srsenb over ZeroMQ at :data:`ZMQ_PRB` resource blocks, stopped after the module's tests."""
    from opencsi.hardware.srsran.zmq import ZmqCell

    cell = ZmqCell(srsran_build, tmp_path_factory.mktemp("enb"), n_prb=ZMQ_PRB).start()
    yield cell
    cell.stop()


@pytest.fixture(scope="session")
def fftw_wisdom(srsran_build, tmp_path_factory):
    """srsRAN's FFTW plans saved once (``~/.srsran_fftwisdom``), so that srsue reaches its first estimate in
    seconds. srsRAN plans with FFTW_MEASURE (20-80 s on a busy machine) and saves the plans only on a clean
    exit, which srsue over ZeroMQ never makes; on the file radio it exits cleanly (docs/real-rig.md)."""
    import signal
    import subprocess
    import time
    from pathlib import Path

    wisdom = Path.home() / ".srsran_fftwisdom"
    if wisdom.is_file() and wisdom.stat().st_size > 20_000:
        return wisdom
    d = tmp_path_factory.mktemp("wisdom")
    (d / "zeros.bin").write_bytes(bytes(16_000_000))
    ue_conf = srsran_build.root / "src" / "srsue" / "ue.conf.example"
    cmd = [
        str(srsran_build.binary("srsue")),
        str(ue_conf),
        "--rf.device_name=file",
        "--rf.device_args=rx_file=zeros.bin,tx_file=/dev/null,base_srate=1.92e6",
        "--log.filename=ue.log",
        "--phy.nof_phy_threads=1",
    ]
    with open(d / "out.log", "wb") as log:
        p = subprocess.Popen(cmd, cwd=d, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and b"Attaching UE" not in (d / "out.log").read_bytes():
            time.sleep(0.2)
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return wisdom
