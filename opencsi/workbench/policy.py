"""A trained policy as a line follower: a Stable-Baselines3 model file (``policy.zip``) behind the follower
contract, so that ``opencsi follow --follower policy.zip`` scores it on a floor or the suite like any other.

The follower does what :class:`opencsi.workbench.gym.LineFollowEnv` does around a policy: its
observation is the two ground readings normalised by the start-up calibration
(:meth:`~opencsi.acquisition.follower.Calibration.normalise`, float32), its action is scaled to Thymio
units (×500 for a policy trained with normalised actions, the environment's default), clipped to ±500
and rounded. The environment asks the policy once per sensor update (10 Hz) and holds the action; so
does the follower: it asks on each new reading (a new time stamp) and returns the held targets in
between. Needs the ``rl`` extra (``pip install 'opencsi-twin[rl]'``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from opencsi.errors import ConfigError, DependencyNotInstalled
from opencsi.parts.robot import MOTOR_TARGET_LIMIT, GroundReading

#: the algorithms whose model files the follower loads by name (Stable-Baselines3's own)
ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")


def load_policy(path: str | Path, algorithm: str = "PPO") -> Any:
    """A Stable-Baselines3 model from its file, on the CPU.

    Raises:
        DependencyNotInstalled: no stable-baselines3 (the ``rl`` extra).
        ConfigError: no such file, an unknown algorithm, or a file that is not that algorithm's model.
    """
    try:
        import stable_baselines3
    except ImportError as exc:
        raise DependencyNotInstalled(
            "a policy follower needs Stable-Baselines3: pip install 'opencsi-twin[rl]'"
        ) from exc
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such policy file (a Stable-Baselines3 model.save() zip)")
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"algorithm {algorithm!r}: not one of {', '.join(ALGORITHMS)}")
    try:
        return getattr(stable_baselines3, algorithm).load(str(p), device="cpu")
    except Exception as exc:  # a zip of another algorithm, or not a model at all
        raise ConfigError(
            f"{p}: not a Stable-Baselines3 {algorithm} model: {type(exc).__name__}: {exc}"
        ) from None


class PolicyFollower:
    """A Stable-Baselines3 policy trained on ``opencsi/LineFollow-v0`` (two readings in) as a follower.

    Args:
        path: the model file (``model.save("policy.zip")``).
        algorithm: the Stable-Baselines3 class that saved it (``PPO``, ``A2C``, ``SAC``, ``TD3``, ``DDPG``).
        normalised_actions: the policy's actions are in [-1, 1] (the environment's default), scaled by 500.
    """

    def __init__(self, path: str, algorithm: str = "PPO", normalised_actions: bool = True) -> None:
        self.path = str(path)
        self.model = load_policy(path, algorithm)
        shape = tuple(getattr(self.model.observation_space, "shape", ()) or ())
        if shape != (2,):
            raise ConfigError(
                f"{path}: the policy observes {shape}, not the two ground readings (2,): a follower sees "
                "only the readings (train it with measured_speeds=False)"
            )
        self.scale = float(MOTOR_TARGET_LIMIT) if normalised_actions else 1.0
        self.cal = None
        self._t: float | None = None
        self._targets = (0, 0)

    def reset(self, calibration) -> None:
        self.cal = calibration
        self._t = None
        self._targets = (0, 0)

    def step(self, reading: GroundReading) -> tuple[int, int]:
        if self._t is None or reading.t_s != self._t:  # a new reading: ask the policy
            self._t = reading.t_s
            obs = np.asarray(self.cal.normalise(reading), dtype=np.float32)
            action, _ = self.model.predict(obs, deterministic=True)
            lim = MOTOR_TARGET_LIMIT
            left, right = (
                int(round(min(max(float(v) * self.scale, -lim), lim))) for v in np.ravel(action)[:2]
            )
            self._targets = (left, right)
        return self._targets
