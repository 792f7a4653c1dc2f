"""A Sionna RT map through the whole chain: ``opencsi generate`` with ``[channel] model = "sionna-rt"``,
``opencsi preprocess`` and a smoke random-TP experiment (the CI-sized form of the paper-layout run on
Sionna RT; the README's "Paper scale" gives the paper-size figures).

Sized for CI on 2 cores: 2 lines of 1 m at 2 cm steps (102 locations, the least a smoke random-TP split
takes), specular reflections up to order 2 and 20,000 rays per Dot. Skips, with the reason, where Sionna RT
or an LLVM library for Dr.Jit's CPU backend is missing (``pip install 'opencsi-twin[sionna]'``; Debian
``libllvm19``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from opencsi.commands.cli import main

CONFIG = """\
[channel]
model = "sionna-rt"
max_reflection_order = 2
samples_per_src = 20000
reduced_crs = false

[survey]
step_m = 0.02
subframes_per_stop = 6

[[floor.lines]]
points = [[1.0, 1.0], [2.0, 1.0]]

[[floor.lines]]
points = [[1.0, 1.5], [2.0, 1.5]]
"""


@pytest.mark.slow
def test_a_sionna_map_goes_through_preprocessing_and_a_smoke_random_tp(tmp_path):
    from opencsi.formats.store import RadioMapStore
    from opencsi.twin.channel.sionna_rt import probe

    why = probe()
    if why is not None:
        pytest.skip(f"Sionna RT cannot run on this machine: {why}")
    cfg = tmp_path / "sionna.toml"
    cfg.write_text(CONFIG, encoding="utf-8")
    store, features, out = tmp_path / "map.h5", tmp_path / "features.h5", tmp_path / "rtp"
    assert main(["generate", "--config", str(cfg), "--out", str(store), "--workers", "1"]) == 0
    with RadioMapStore.open(store) as s:
        assert len(s.locations()) == 102 and len(s) == 102 * 6
        assert s.provenance["config"]["channel"]["model"] == "sionna-rt"
        assert np.isfinite(s.read().amplitude).all()
    assert main(["preprocess", str(store), "--out", str(features), "--no-progress"]) == 0
    argv = ["experiment", "random-tp", "--features", str(features), "--out", str(out), "--scale", "smoke"]
    argv += ["--model", "centroid", "--model", "knn", "--workers", "1", "--no-plots", "--no-checkpoints"]
    assert main(argv) == 0
    methods = json.loads((out / "summary.json").read_text(encoding="utf-8"))["groups"]["all"]["methods"]
    assert {"centroid", "knn"} <= set(methods)
    # neighbouring stops 2 cm apart on a ray-traced map: the fingerprints place a test stop near its line
    assert methods["knn"]["median_m"] < methods["centroid"]["median_m"]
