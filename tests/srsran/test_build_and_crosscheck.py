"""The build's cache, the offline cross-check of srsRAN's estimator against lte.py, and
``[channel] estimator = "srsran"`` (the last also where no build exists: it says how to make one)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

from opencsi.config import ChannelConfig
from opencsi.errors import ConfigError
from opencsi.hardware.srsran import build as srsbuild
from opencsi.hardware.srsran import crosscheck as xc
from opencsi.hardware.srsran import xcheck_run as xr
from opencsi.twin.channel import lte
from opencsi.twin.channel.twin import ChannelTwin

pytestmark = pytest.mark.srsran


def test_a_second_build_with_the_same_tag_and_patch_does_nothing(srsran_build) -> None:
    source = Path(srsran_build.stamp["source"])
    if not source.is_dir():
        pytest.skip(f"the build's source folder {source} is gone")
    t0 = time.perf_counter()
    again, did_work = srsbuild.build(source)
    assert not did_work and again.root == srsran_build.root
    assert time.perf_counter() - t0 < 5.0
    assert again.root.name == f"{srsbuild.TAG}-{srsbuild.patch_hash()}"
    for name in ("srsue", "srsenb", *srsbuild.TOOLS):
        assert again.binary(name).is_file(), name


def test_a_source_that_is_not_the_tag_is_refused_naming_the_file(tmp_path) -> None:
    (tmp_path / "CMakeLists.txt").write_text("project(x)\n")
    (tmp_path / "lib/src/phy/ue").mkdir(parents=True)
    (tmp_path / "lib/src/phy/ue/ue_dl.c").write_text("int x;\n")
    with pytest.raises(srsbuild.SrsranBuildError, match=r"ue_dl.c is not release_23_11's"):
        srsbuild.check_source(tmp_path)


def test_srsran_sees_the_twins_4_port_cell_and_lte_py_is_within_srsrans_own_error(srsran_build, tmp_path):
    twin = ChannelTwin(ChannelConfig())
    s = xr.Settings(snrs_db=(float("inf"), 20.0), n_locations=1, n_subframes=80, cfo_ref_mask=0)
    res = xr.run(srsran_build, twin, tmp_path / "out", s, work=tmp_path)
    noiseless, noisy = res["rows"]
    assert noiseless["ports_in_mib"] == 4 and noiseless["n_subframes"] >= 60
    assert max(noiseless["srsran_vs_truth_db"]) < -25.0, noiseless["srsran_vs_truth_db"]
    for a, b in zip(noisy["model_vs_srsran_db"], noisy["srsran_vs_truth_db"], strict=True):
        assert a <= b + 0.5, (noisy["model_vs_srsran_db"], noisy["srsran_vs_truth_db"])
    # the noise models agree within 2.5 dB per port at 20 dB
    gap = np.subtract(noisy["lte_vs_truth_db"], noisy["srsran_vs_truth_db"])
    assert (np.abs(gap) < 2.5).all(), gap
    # the timing loop: srsRAN's jumps and lte.py's come in the same number
    assert abs(noisy["delay_jumps"] - noisy["delay_jumps_lte"]) <= 1
    assert noisy["sync_error_nan"]
    assert np.allclose(noisy["rsrp_rel_srsran_db"], noisy["rsrp_rel_lte_db"], atol=0.3)


def test_apply_channel_of_a_flat_unit_channel_returns_the_sum_of_the_ports(srsran_build, tmp_path):
    tx = xc.transmit(srsran_build, tmp_path, 2, pci=1)
    h = np.ones((4, 1200), complex)
    rx = xc.apply_channel(tx, h, np.zeros(2)).reshape(2, -1)
    np.testing.assert_allclose(rx, tx.sum(axis=1), atol=1e-4 * np.abs(tx).max())


def test_estimator_srsran_gives_a_chunk_like_the_models(srsran_build) -> None:
    cfg = dataclasses.replace(ChannelConfig(), estimator="srsran", srsran_cfo_ref_mask=0, reduced_crs=False)
    twin = ChannelTwin(cfg)
    pos = np.array([[2.2, 1.5], [2.8, 2.0]])
    ch = twin.simulate(pos, np.arange(2), 30)
    assert ch.csi.shape == (2, 30, 4, 400) and ch.metrics.shape == (2, 30, 21) and ch.info.shape == (2, 30, 5)
    assert (ch.info[..., 2] == 4).all() and (ch.info[..., 1] == 100).all()
    model = ChannelTwin(dataclasses.replace(cfg, estimator="model")).simulate(pos, np.arange(2), 30)
    assert model.csi.shape == ch.csi.shape
    port = twin.hardware.port_gain * np.exp(1j * twin.hardware.port_phase_rad)
    for i in range(2):
        # srsRAN's estimate is of the twin's channel at the location: small error after alignment
        truth = twin.pilot_channel(pos[i : i + 1])[0] * port[:, None]
        assert (xc.nmse_db(ch.csi[i], np.broadcast_to(truth, ch.csi[i].shape)) < -20).all()


def test_estimator_srsran_without_a_build_says_how_to_build(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("OPENCSI_SRSRAN_BUILD", str(tmp_path / "nothing"))
    twin = ChannelTwin(dataclasses.replace(ChannelConfig(), estimator="srsran"))
    with pytest.raises(ConfigError, match=r'estimator = "srsran".*opencsi srsran build --source'):
        twin.simulate(np.array([[2.5, 1.75]]), np.arange(1), 10)


def test_lte_timing_residual_starts_within_half_a_sample() -> None:
    r = lte.timing_residual(np.array([0.7, 0.7]) * lte.SAMPLE_PERIOD_S)
    assert abs(r[0]) <= lte.SAMPLE_PERIOD_S / 2
