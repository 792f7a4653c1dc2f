"""The smaller cases: a resumed survey records the positions of an uninterrupted one bit for bit, and
the files a survey writes take the process's umask."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import stat

from opencsi.commands.cli import main
from opencsi.config import RadioConfig, dumps_toml, load_config
from opencsi.core.paths import asset

#: the test-only radio of the resume test in tests/e2e (it records the true pose: fast)
RADIO = "tests.pose_radio:PoseRadio"


def _config(tmp_path):
    config = load_config(asset("floors/small.toml"))
    path = tmp_path / "small.toml"
    path.write_text(dumps_toml(dataclasses.replace(config, radio=RadioConfig(kind=RADIO))))
    return path


def _survey(config, out, *extra) -> int:
    return main(["survey", "--config", str(config), "--out", str(out), "--no-progress", "--no-plot", *extra])


def test_a_resumed_survey_records_the_positions_of_an_uninterrupted_one_bit_for_bit(tmp_path):
    config = _config(tmp_path)
    full, part = tmp_path / "full", tmp_path / "part"
    assert _survey(config, full) == 0
    shutil.copytree(full, part)
    # the state a survey killed on line 1 leaves: its last stops not committed, the manifest not complete
    locs = json.loads((part / "locations.json").read_text())
    cut = [k for k in locs if int(k) >= 20]
    for k in cut:
        del locs[k]
        for kind in ("ce", "else", "info"):
            for f in (part / kind).glob(f"{kind}_{k}_*"):
                f.unlink()
    (part / "locations.json").write_text(json.dumps(locs))
    m = json.loads((part / "manifest.json").read_text())
    m.pop("complete", None)
    m["stops"] = {k: v for k, v in m["stops"].items() if int(k) < 20}
    (part / "manifest.json").write_text(json.dumps(m))
    assert _survey(config, part, "--resume") == 0
    lf, lp = (json.loads((d / "locations.json").read_text()) for d in (full, part))
    assert lp == lf  # exactly: no tolerance
    mf, mp = (json.loads((d / "manifest.json").read_text()) for d in (full, part))
    for i in lf:
        assert mp["stops"][i]["odometry_pose"] == mf["stops"][i]["odometry_pose"], i


def test_the_files_a_survey_writes_take_the_process_umask(tmp_path):
    config = _config(tmp_path)
    old = os.umask(0o022)
    try:
        assert _survey(config, tmp_path / "m") == 0
    finally:
        os.umask(old)
    for name in ("locations.json", "manifest.json"):
        mode = stat.S_IMODE((tmp_path / "m" / name).stat().st_mode)
        assert mode == 0o644, f"{name}: {oct(mode)}"
