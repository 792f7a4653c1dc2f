"""SrsueRadio against a stand-in srsue process: start, follow ce.txt, SIGINT, retries, timeouts, files."""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from opencsi.config import Config, RadioConfig
from opencsi.errors import ConfigError, RadioError
from opencsi.formats.srsfiles import CE_RECORD_BYTES, encode_ce
from opencsi.hardware.srsue import CeProgress, SrsueRadio
from opencsi.parts.clock import WallClock

#: the channel twin's stand-in srsue (twin/srsue.py), as the driver runs srsue
STANDIN = ("-m", "opencsi.twin.srsue")
pytestmark = pytest.mark.hil


def radio_config(tmp_path: Path, standin: str = "", **kw) -> RadioConfig:
    conf = tmp_path / "ue.conf"
    conf.write_text("[rf]\ndevice_name = uhd\n[twin]\nfaults = false\nblock_subframes = 10\n" + standin)
    base = dict(
        kind="srsue",
        srsue_command=(sys.executable, *STANDIN),
        ue_conf=str(conf),
        timeout_s=5.0,
        tries=3,
        stop_grace_s=2.0,
        subcarriers=400,
    )
    base.update(kw)
    return RadioConfig(**base)


def ce_records(path: Path) -> np.ndarray:
    data = path.read_bytes()
    f32 = np.frombuffer(data[: len(data) - len(data) % CE_RECORD_BYTES], dtype="<f4")
    return f32.reshape(-1, 11)


def test_a_recording_stops_once_ce_txt_holds_the_requested_subframes(tmp_path) -> None:
    radio = SrsueRadio(radio_config(tmp_path, "rate_hz = 1000\n"), clock=WallClock())
    t0 = time.monotonic()
    rec = radio.record(200, tmp_path / "stop0")
    took_s = time.monotonic() - t0
    rec_ce = ce_records(rec.ce_path)
    n_subframes = len(np.unique(rec_ce[:, 0]))
    assert 200 <= n_subframes < 200 + 150, f"{n_subframes} subframes handed over for 200 asked"
    assert (rec_ce[:, 10] == 123.0).all() and rec.else_path.stat().st_size % (21 * 4) == 0
    assert rec.info_path.stat().st_size > 0
    # it stopped once the subframes were there, at the stand-in's 1000 per second (not a timeout's 10 s):
    # judged by what the stand-in wrote, at least the 200 asked for, in at least their 0.2 s
    assert took_s >= 0.2 and len(radio.tries_used) == 1 and radio.tries_used[0].ok
    assert sorted(p.name for p in (tmp_path / "stop0").iterdir()) == ["ce.txt", "else.txt", "info.txt"]


def test_a_byte_threshold_stops_it_as_the_original_rig_did(tmp_path) -> None:
    cfg = radio_config(tmp_path, "rate_hz = 2000\n", threshold_bytes=50 * 400 * CE_RECORD_BYTES)
    rec = SrsueRadio(cfg, clock=WallClock()).record(1, tmp_path / "stop")
    assert rec.ce_path.stat().st_size >= cfg.threshold_bytes


def test_failed_starts_are_retried_and_each_try_is_logged(tmp_path) -> None:
    radio = SrsueRadio(radio_config(tmp_path, "fail_first = 2\n"), clock=WallClock())
    rec = radio.record(20, tmp_path / "stop")
    assert [t.ok for t in radio.tries_used] == [False, False, True]
    assert "exited with 1" in radio.tries_used[0].reason
    assert "no SDR found" in (radio.tries_used[0].work_dir / "srsue.log").read_text()
    assert rec.ce_path.is_file()


def test_a_silent_srsue_times_out_on_every_try_and_the_error_says_so(tmp_path) -> None:
    cfg = radio_config(tmp_path, "silent = true\n", timeout_s=0.4, tries=2)
    radio = SrsueRadio(cfg, clock=WallClock())
    t0 = time.monotonic()
    with pytest.raises(RadioError, match=r"in 2 tries.*timeout: 0 of 10 subframes"):
        radio.record(10, tmp_path / "stop")
    # two tries, each waited out its 0.4 s timeout (a lower bound: a busy machine may take longer)
    assert time.monotonic() - t0 >= 0.8
    assert [t.ok for t in radio.tries_used] == [False, False]


def test_an_srsue_that_ignores_sigint_is_killed_and_its_files_handed_over(tmp_path) -> None:
    cfg = radio_config(tmp_path, "ignore_sigint = true\n", stop_grace_s=0.3)
    rec = SrsueRadio(cfg, clock=WallClock()).record(30, tmp_path / "stop")
    assert len(np.unique(ce_records(rec.ce_path)[:, 0])) >= 25  # the tail may be lost with SIGKILL


def test_the_ue_conf_path_is_appended_or_substituted(tmp_path) -> None:
    cfg = radio_config(tmp_path)
    assert SrsueRadio(cfg, clock=WallClock()).command()[-1] == str(Path(cfg.ue_conf).resolve())
    cfg2 = dataclasses.replace(cfg, srsue_command=(sys.executable, *STANDIN, "{ue_conf}", "--x"))
    assert SrsueRadio(cfg2, clock=WallClock()).command()[-2:] == [str(Path(cfg.ue_conf).resolve()), "--x"]


def test_a_missing_binary_or_ue_conf_is_a_config_error_naming_it(tmp_path) -> None:
    with pytest.raises(ConfigError, match="srsue_nope.*not found"):
        SrsueRadio(radio_config(tmp_path, srsue_command=("srsue_nope",)), clock=WallClock())
    with pytest.raises(ConfigError, match="ue_conf.*does not exist"):
        SrsueRadio(radio_config(tmp_path, ue_conf=str(tmp_path / "nope.conf")), clock=WallClock())


def test_the_registry_builds_the_srsue_radio_from_config(tmp_path) -> None:
    from opencsi.parts.clock import BuildContext
    from opencsi.registry import load

    cfg = Config(radio=radio_config(tmp_path, "rate_hz = 1000\n", tries=2, timeout_s=4.0))
    clock = WallClock()
    radio = load("radio", "srsue").from_config(cfg, BuildContext(clock=clock))
    # the [radio] table's values reach the driver, and it records with them on the rig's clock
    assert radio.cfg == cfg.radio and radio.clock is clock
    assert radio.command() == [sys.executable, *STANDIN, str(Path(cfg.radio.ue_conf).resolve())]
    rec = radio.record(20, tmp_path / "stop")
    assert len(np.unique(ce_records(rec.ce_path)[:, 0])) >= 20 and len(radio.tries_used) == 1


def test_progress_counting_never_runs_ahead_on_torn_records_and_real_123s(tmp_path) -> None:
    rng = np.random.default_rng(3)
    ttis = np.array([121, 122, 123, 124, 125])
    h = rng.normal(size=(5, 4, 400)) + 1j * rng.normal(size=(5, 4, 400))
    data = bytearray(encode_ce(ttis, h))
    del data[44 * 401 + 8 : 44 * 401 + 20]  # tear one record of subframe 122 (12 bytes lost)
    path = tmp_path / "ce.txt"
    progress = CeProgress(path)
    with open(path, "wb") as f:
        for k in range(0, len(data), 4096):  # appended in 4 KiB chunks, counted as it grows
            f.write(data[k : k + 4096])
            f.flush()
            progress.update()
    assert progress.subframes == 5


def test_the_radio_runs_the_channel_twins_stand_in_srsue_and_the_parser_reads_what_it_handed_over(
    tmp_path, monkeypatch
) -> None:
    """The real driver against ``python -m opencsi.twin.srsue`` (the channel twin's CSI, faults included)."""
    import os

    from opencsi.formats.srsfiles import parse_ce
    from tests.repo import REPO_ROOT

    # srsue runs in a fresh folder: make the checkout importable there even without `pip install -e`
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    )

    conf = tmp_path / "ue.conf"
    conf.write_text("[rf]\ndevice_name = uhd\n[twin]\nx_m = 2.0\ny_m = 1.0\nattach_s = 0.1\n")
    cfg = RadioConfig(
        kind="srsue",
        srsue_command=(sys.executable, "-m", "opencsi.twin.srsue"),
        ue_conf=str(conf),
        timeout_s=20.0,
        tries=2,
        stop_grace_s=2.0,
        subcarriers=400,
    )
    rec = SrsueRadio(cfg, clock=WallClock()).record(100, tmp_path / "stop")
    parsed = parse_ce(rec.ce_path)
    assert len(np.unique(parsed.tti)) >= 100
    assert set(np.unique(parsed.sc)) == set(range(400))
    assert rec.else_path.stat().st_size > 0 and rec.info_path.stat().st_size > 0
