"""``hardware/srsue.py`` driving the real patched srsue over ZeroMQ: a stop recorded, a stop whose cell
dies is retried with its log kept, and a short survey on the twin robot with ``[radio] kind = "srsue"``
converted into a store of the cell's subcarrier count."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from opencsi.config import Config, RadioConfig, dumps_toml, load_config
from opencsi.core.paths import asset
from opencsi.formats.srsfiles import assemble_csi, parse_ce, parse_info
from opencsi.hardware.srsue import SrsueRadio
from opencsi.parts.clock import WallClock
from tests.srsran.conftest import ZMQ_PRB, checkout_env, zmq_ue_command

pytestmark = [pytest.mark.srsran, pytest.mark.usefixtures("fftw_wisdom")]


def radio_config(**kw) -> RadioConfig:
    """The rehearsal's srsue (a fresh srsenb with it per start) as ``[radio]``."""
    base = dict(
        kind="srsue", srsue_command=tuple(zmq_ue_command()), timeout_s=60.0, tries=3, stop_grace_s=10.0
    )
    base.update(kw)
    return RadioConfig(**base)


def test_a_stop_records_the_requested_subframes_of_the_zmq_cell(srsran_build, tmp_path) -> None:
    radio = SrsueRadio(radio_config(), clock=WallClock())
    rec = radio.record(200, tmp_path / "stop0")
    m = assemble_csi(parse_ce(rec.ce_path))
    info = parse_info(rec.info_path).values
    assert len(m) >= 200 and m.report.n_subcarriers == 4 * ZMQ_PRB
    assert (info[:, 1] == ZMQ_PRB).all() and (info[:, 2] == 1).all()
    assert len(radio.tries_used) == 1 and radio.tries_used[0].ok


def test_a_stop_whose_cell_dies_is_retried_with_the_failed_try_kept(srsran_build, tmp_path) -> None:
    radio = SrsueRadio(radio_config(timeout_s=15.0), clock=WallClock())
    try1 = tmp_path / ".srsue-stop0-try1"

    def kill_mid_stop() -> None:
        # the first try's eNodeB dies once its UE is recording
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            ce, pid = try1 / "ce.txt", try1 / "enb" / "srsenb.pid"
            if ce.exists() and ce.stat().st_size > 0 and pid.exists():
                os.kill(int(pid.read_text()), signal.SIGKILL)
                return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_mid_stop)
    killer.start()
    rec = radio.record(600, tmp_path / "stop0")
    killer.join()
    assert rec.ce_path.stat().st_size > 0
    first = radio.tries_used[0]
    assert not first.ok and "timeout" in first.reason, first
    assert (first.work_dir / "srsue.log").stat().st_size > 0, "the failed try's log is kept"
    assert radio.tries_used[-1].ok
    print(f"tries: {[(t.ok, t.reason) for t in radio.tries_used]}")


def test_a_short_survey_on_the_twin_robot_with_the_real_srsue_converts_to_the_cells_subcarriers(
    srsran_build, tmp_path
) -> None:
    small = load_config(asset("floors/small.toml"))
    floor = dataclasses.replace(small.floor, lines=small.floor.lines[1:])  # the 0.5 m straight line
    config = dataclasses.replace(
        small,
        floor=floor,
        survey=dataclasses.replace(small.survey, step_m=0.1, subframes_per_stop=100),
        radio=radio_config(),
    )
    cfg = tmp_path / "survey.toml"
    cfg.write_text(dumps_toml(config))
    out, store = tmp_path / "map", tmp_path / "map.h5"
    t0 = time.monotonic()
    run = [
        sys.executable,
        "-m",
        "opencsi",
        "survey",
        "--config",
        str(cfg),
        "--out",
        str(out),
        "--no-progress",
        "--no-plot",
    ]
    r = subprocess.run(run, env=checkout_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-1500:] + r.stderr[-1500:]
    took_s = time.monotonic() - t0
    locations = json.loads((out / "locations.json").read_text())
    assert len(locations) >= 4, locations
    r = subprocess.run(
        [sys.executable, "-m", "opencsi", "convert", str(out), "--out", str(store)],
        env=checkout_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-1500:] + r.stderr[-1500:]
    assert f"{4 * ZMQ_PRB} subcarriers" in r.stdout, r.stdout
    print(f"survey of {len(locations)} stops with the real srsue in {took_s:.0f} s\n{r.stdout}")
    from opencsi.formats.store import RadioMapStore  # h5py only where a store is read

    with RadioMapStore.open(store) as s:
        csi = s.read(0, 10).csi()
    assert csi.shape[-1] == 4 * ZMQ_PRB and csi.shape[-2] == 4
    assert (csi[:, 1:] == 0).all() and (np.abs(csi[:, 0]) > 0).all(), "port 0 sent, ports 1-3 zero"


def test_config_accepts_the_real_command(srsran_build) -> None:
    Config(radio=radio_config())
