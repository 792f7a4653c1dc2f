"""``opencsi follow --gui`` on PyBullet's GUI under a virtual X server (``xvfb-run``, Debian ``xvfb``):
the centreline, the sensor spots and the text drawn, the pause and step keys; one follower on one floor."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

SCRIPT = textwrap.dedent(
    """
    import pybullet
    from opencsi.commands.cli import main
    from opencsi.config import load_config
    from opencsi.parts.clock import WallClock
    from opencsi.twin.floor import Floor
    from opencsi.twin.world import PyBulletWorld
    from opencsi.workbench.gui import KEY_PAUSE, KEY_STEP, GuiView

    cfg = load_config("floor.toml")
    world = PyBulletWorld(Floor.from_config(cfg.floor), seed=0, gui=True)
    lines = [ln.points for ln in cfg.floor.lines]
    view = GuiView(world, lines, ((0.072, 0.0115), (0.072, -0.0115)), "pid", ["short"], WallClock())
    assert view.line_items and min(view.line_items) >= 0, view.line_items
    row = (1.5, 0.6, 0.5, 0.0, 0, 0, 0, 500, 500, 100, 100, 0.1, 0.0042)
    view.draw(0, row, force=True)
    assert view.spots_item >= 0 and view.text_item >= 0
    assert view.text(0, row) == "pid  short  t = 1.50 s  cross-track +4.2 mm"
    view.keys({KEY_PAUSE: pybullet.KEY_WAS_TRIGGERED})
    assert view.paused and view.text(0, row).endswith("[paused]")
    view.keys({KEY_STEP: pybullet.KEY_WAS_TRIGGERED})
    assert view._step_once
    view.keys({KEY_PAUSE: pybullet.KEY_WAS_TRIGGERED})
    assert not view.paused
    world.close()
    print("GUI OK")
    """
)
FLOOR = """
[robot]
url = "sim://"

[[floor.lines]]
name = "short"
points = [[0.5, 0.5], [0.65, 0.5], [0.75, 0.55]]
"""


def test_the_gui_draws_its_overlay_and_takes_its_keys_under_xvfb(tmp_path):
    if shutil.which("xvfb-run") is None:
        reason = "xvfb-run is missing (Debian package xvfb)"
        print(f"SKIP GUI: {reason}")
        pytest.skip(reason)
    (tmp_path / "floor.toml").write_text(FLOOR)
    (tmp_path / "gui.py").write_text(SCRIPT)
    # (a whole --gui run is left out: PyBullet's GUI on a software renderer steps slower than real time)
    # this checkout's code in the child too (it runs in tmp_path)
    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    for script, words in (("gui.py", "GUI OK"),):
        r = subprocess.run(
            ["xvfb-run", "-a", sys.executable, script],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )
        assert r.returncode == 0 and words in r.stdout, r.stdout[-3000:] + r.stderr[-3000:]


def test_the_gui_shows_one_follower_on_one_floor(tmp_path, monkeypatch, capsys):
    from opencsi.commands.cli import main

    monkeypatch.setenv("DISPLAY", ":99")  # refused before it connects
    (tmp_path / "floor.toml").write_text(FLOOR)
    args = ["follow", "--config", str(tmp_path / "floor.toml"), "--out", str(tmp_path / "o"), "--gui"]
    assert main([*args, "--follower", "pid", "--follower", "original"]) == 2
    assert "one follower on one floor" in capsys.readouterr().err
