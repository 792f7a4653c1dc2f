"""The twin's radio: records what the modified srsLTE UE would write at the antenna's true pose.

:class:`SimRadio` asks the robot of the shared world for its true pose, adds the antenna's offset on the
robot (``[channel] antenna_offset_m``: forward, left, height), lets the channel twin estimate
``n_subframes`` subframes there and writes ``ce.txt``, ``else.txt`` and ``info.txt`` byte for byte in the
modified srsLTE's format, faults included. Recording takes ``n_subframes`` ms of the rig's clock (in a twin
the clock advances the world; the robot stands still while it records).
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from opencsi.config import ChannelConfig, Config
from opencsi.errors import RadioError
from opencsi.parts.clock import BuildContext, Clock
from opencsi.parts.radio import Radio
from opencsi.parts.robot import Pose2D, Robot
from opencsi.twin.channel.lte import SUBFRAME_S
from opencsi.twin.channel.twin import ChannelTwin

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class RecordingTruth:
    """What the twin knows about one recording and a real radio could not.

    Attributes:
        index: the recording's number (it seeds its noise and faults).
        pose: the robot's true pose, or None when the antenna position was set directly.
        antenna_m: ``[3]`` true antenna position in metres.
        tti: ``[T]`` TTIs written.
        reduced: ``[T]`` bool, subframes with the reduced-CRS fault.
        torn: indices of the subframes whose records were torn in the files.
    """

    index: int
    pose: Pose2D | None
    antenna_m: np.ndarray
    tti: np.ndarray
    reduced: np.ndarray
    torn: np.ndarray


class SimRadio(Radio):
    """The channel twin as a :class:`~opencsi.parts.radio.Radio`.

    Args:
        clock: the rig's clock (recording sleeps ``n_subframes`` ms on it).
        channel: the ``[channel]`` section.
        robot: the robot whose true pose places the antenna; None to place it with :meth:`set_position`.
        seed: overrides ``channel.seed``.
        model: the channel model (``make_rig`` passes the one ``channel.model`` names; default: the
            built-in image-source model, see :class:`~opencsi.twin.channel.twin.ChannelTwin`).
    """

    USES_CHANNEL = True

    def __init__(
        self,
        clock: Clock,
        channel: ChannelConfig,
        *,
        robot: Robot | None = None,
        seed: int | None = None,
        model=None,
    ) -> None:
        super().__init__(clock)
        self.channel_config = channel
        self.robot = robot
        self.twin = ChannelTwin(channel, seed, model=model)
        self._position_m: np.ndarray | None = None
        self._count = 0
        #: one :class:`RecordingTruth` per recording, in order
        self.history: list[RecordingTruth] = []

    @classmethod
    def from_config(cls, config: Config, ctx: BuildContext) -> SimRadio:
        return cls(ctx.clock, config.channel, robot=ctx.robot, model=ctx.channel)

    @property
    def last(self) -> RecordingTruth | None:
        return self.history[-1] if self.history else None

    def set_position(self, x_m: float, y_m: float, z_m: float | None = None) -> None:
        """Put the antenna at a fixed point (used when there is no robot)."""
        z = self.channel_config.antenna_offset_m[2] if z_m is None else z_m
        self._position_m = np.array([x_m, y_m, z], dtype=np.float64)

    def antenna_position(self) -> tuple[np.ndarray, Pose2D | None]:
        """``([3] antenna position in metres, the robot's true pose or None)``."""
        if self.robot is not None:
            pose = self.robot.truth()
            if pose is None:
                raise RadioError(
                    "SimRadio needs the robot's true pose but the robot has none (a real robot?); "
                    "use radio kind 'srsue' with real hardware"
                )
            fwd, left, height = self.channel_config.antenna_offset_m
            x, y = pose.offset(fwd, left)
            return np.array([x, y, height]), pose
        if self._position_m is None:
            raise RadioError("SimRadio has no robot and no position: call set_position(x_m, y_m) first")
        return self._position_m.copy(), None

    def _record(self, n_subframes: int, out_dir: Path, recording_id: int | None) -> None:
        pos, pose = self.antenna_position()
        index = self._count if recording_id is None else recording_id
        try:
            chunk = self.twin.simulate(pos[None], np.array([index]), n_subframes)
        except ValueError as exc:
            raise RadioError(f"cannot record at {pos.tolist()}: {exc}") from None
        torn = self.twin.write_files(chunk, 0, out_dir / "ce.txt", out_dir / "else.txt", out_dir / "info.txt")
        self.history.append(
            RecordingTruth(
                index=index,
                pose=pose,
                antenna_m=pos,
                tti=chunk.tti[0],
                reduced=chunk.reduced[0],
                torn=torn,
            )
        )
        log.debug("recording %d at %s: %d subframes, %d torn", index, pos, n_subframes, len(torn))
        self._count += 1
        self.clock.sleep(n_subframes * SUBFRAME_S)
