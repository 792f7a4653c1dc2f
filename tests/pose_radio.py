"""A test-only radio: valid srsLTE files whose values encode the true pose the robot recorded at.

``ce.txt``: every record's amplitudes are ``(x_m, y_m, yaw_rad, 1) + OFFSET`` (ports 0..3; amplitudes are
magnitudes, so the offset keeps them positive), phases 0; ``else.txt`` / ``info.txt``: valid rows with the
TTI. Lets the survey tests check that each stop's files belong to that stop (:func:`decode_pose`).
Advances the clock by one millisecond per subframe, like a real recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from opencsi.formats.srsfiles import (
    CE_RECORD_FLOATS,
    ELSE_RECORD_FLOATS,
    INFO_RECORD_FLOATS,
    encode_ce,
    encode_else,
    encode_info,
)
from opencsi.parts.clock import BuildContext, Clock
from opencsi.parts.radio import Radio
from opencsi.parts.robot import Robot

N_SUBCARRIERS = 12
#: added to (x_m, y_m, yaw_rad, 1) so that every amplitude is positive
OFFSET = 100.0
SUBFRAME_S = 0.001


class PoseRadio(Radio):
    """Records the robot's true pose (``robot.truth()``) as CSI amplitudes."""

    def __init__(self, clock: Clock, robot: Robot) -> None:
        super().__init__(clock)
        self.robot = robot

    @classmethod
    def from_config(cls, config, ctx: BuildContext) -> PoseRadio:
        return cls(ctx.clock, ctx.robot)

    def _record(self, n_subframes: int, out_dir: Path, recording_id: int | None) -> None:
        pose = self.robot.truth()
        amp = np.array([pose.x_m, pose.y_m, pose.yaw_rad, 1.0]) + OFFSET
        csi = np.broadcast_to(amp[None, :, None], (n_subframes, 4, N_SUBCARRIERS)).astype(np.complex128)
        tti = np.arange(n_subframes) % 10240
        (out_dir / "ce.txt").write_bytes(encode_ce(tti, csi))
        m = np.zeros((n_subframes, ELSE_RECORD_FLOATS), dtype=np.float32)
        m[:, 0] = tti
        m[:, 2] = 30.0
        (out_dir / "else.txt").write_bytes(encode_else(m))
        info = np.zeros((n_subframes, INFO_RECORD_FLOATS), dtype=np.float32)
        info[:] = (1, 100, 4, 1, 0)
        info[:, 4] = tti
        (out_dir / "info.txt").write_bytes(encode_info(info))
        self.clock.sleep(n_subframes * SUBFRAME_S)


def decode_pose(ce_path: Path) -> np.ndarray:
    """The pose a :class:`PoseRadio` file encodes: ``[3]`` float64 (x_m, y_m, yaw_rad)."""
    rec = np.frombuffer(Path(ce_path).read_bytes(), dtype="<f4").reshape(-1, CE_RECORD_FLOATS)
    return rec[0, [2, 4, 6]].astype(np.float64) - OFFSET
