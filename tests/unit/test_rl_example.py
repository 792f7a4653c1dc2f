"""docs/line-follower.md's reinforcement-learning example, run as written (fewer steps, one process): PPO
on SB3's own vector env learns to finish the default bent floor, and the saved policy is a follower."""

import json
import re
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytestmark = pytest.mark.slow

DOC = Path(__file__).resolve().parents[2] / "docs" / "line-follower.md"


def rl_example() -> str:
    """The docs' training block: the python block that calls ``model.learn``."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    (block,) = [b for b in blocks if "model.learn(STEPS)" in b]
    return block


def test_the_docs_rl_example_learns_to_finish_the_bend_and_the_policy_drives_as_a_follower(
    tmp_path, monkeypatch, capsys
):
    import torch

    torch.set_num_threads(1)
    code = rl_example()
    assert "STEPS = 20_000" in code and "SubprocVecEnv" in code
    code = code.replace("STEPS = 20_000", "STEPS = 4_096").replace("SubprocVecEnv", "DummyVecEnv")
    monkeypatch.chdir(tmp_path)
    scope: dict = {"__name__": "__main__"}  # as `python train.py` runs it
    exec(compile(code, str(DOC), "exec"), scope)
    before, after = scope["before"], scope["after"]
    print(f"mean return {before:.1f} -> {after:.1f}")
    assert after > before + 50 and after > 60  # the bend is 91 cm (measured: -63 -> 80)
    assert (tmp_path / "policy.zip").is_file()

    from opencsi.commands.cli import main

    out = tmp_path / "out"
    rc = main(
        ["follow", "--floor", "bend-20cm", "--follower", "policy.zip", "--out", str(out), "--no-progress"]
    )
    assert rc == 0
    (line,) = json.loads((out / "metrics.json").read_text())["followers"]["policy"]["lines"]
    assert line["completed"] and line["cross_track_max_m"] < 0.06


def test_a_policy_file_that_is_missing_or_observes_more_than_the_readings_is_a_clear_error(tmp_path):
    import gymnasium
    from stable_baselines3 import PPO

    import opencsi.workbench.gym  # noqa: F401
    from opencsi.errors import ConfigError
    from opencsi.workbench.policy import PolicyFollower

    with pytest.raises(ConfigError, match="no such policy file"):
        PolicyFollower(str(tmp_path / "none.zip"))
    env = gymnasium.make("opencsi/LineFollow-v0", robot_url="sim://ideal", measured_speeds=True)
    PPO("MlpPolicy", env, seed=0, n_steps=64, batch_size=32).save(tmp_path / "speeds.zip")
    env.close()
    with pytest.raises(ConfigError, match=r"observes \(4,\), not the two ground readings"):
        PolicyFollower(str(tmp_path / "speeds.zip"))
