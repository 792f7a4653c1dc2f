"""The seams' base classes own stamping, checks and lifecycle."""

import pytest

from opencsi.errors import LifecycleError, RadioError
from opencsi.parts.clock import Clock
from opencsi.parts.radio import Radio
from opencsi.parts.robot import Pose2D


class ManualClock(Clock):
    def __init__(self):
        self.t = 0.0

    def _now(self):
        return self.t

    def _sleep(self, dt_s):
        self.t += dt_s


class ForgetfulRadio(Radio):
    """Writes only ce.txt: the base class must notice."""

    def _record(self, n_subframes, out_dir, recording_id):
        (out_dir / "ce.txt").write_bytes(b"")


def test_clock_refuses_negative_and_non_finite_sleeps():
    c = ManualClock()
    c.sleep(0.5)
    assert c.now() == 0.5
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            c.sleep(bad)


def test_a_radio_that_does_not_write_all_three_files_is_reported(tmp_path):
    radio = ForgetfulRadio(ManualClock())
    with pytest.raises(RadioError, match="else.txt, info.txt"):
        radio.record(10, tmp_path)
    with pytest.raises(ValueError):
        radio.record(0, tmp_path)
    radio.close()
    radio.close()
    with pytest.raises(LifecycleError):
        radio.record(1, tmp_path)


def test_pose_offset_rotates_into_the_floor_frame():
    x, y = Pose2D(1.0, 2.0, 3.141592653589793 / 2).offset(0.1, 0.02)
    assert (x, y) == pytest.approx((0.98, 2.1))


def test_every_resource_holder_shares_one_lifecycle():
    from opencsi.core.lifecycle import Closeable
    from opencsi.formats.features import FeaturesFile
    from opencsi.formats.release import ReleaseReader
    from opencsi.formats.store import RadioMapStore
    from opencsi.hardware.aseba_peer import AsebaPeer, FaultProxy
    from opencsi.parts.clock import Clock
    from opencsi.parts.radio import Radio
    from opencsi.parts.rig import Rig
    from opencsi.parts.robot import Robot

    for cls in (Clock, Robot, Radio, Rig, RadioMapStore, FeaturesFile, ReleaseReader, AsebaPeer, FaultProxy):
        assert issubclass(cls, Closeable), cls
        assert "__enter__" not in vars(cls) and "__exit__" not in vars(cls), f"{cls.__name__} repeats it"
