"""Hardware-in-the-loop fixtures: a headless Aseba Playground per test, skipped (with the reason printed)
only where ``asebaplayground``/``dbus-daemon``/``jeepney`` are missing."""

from __future__ import annotations

import math
import os
import statistics

import pytest

from opencsi.parts.robot import Pose2D
from tests.repo import REPO_ROOT

#: the contract floor's tape (tests/contract/robot_contract.py), inside a 3 m x 2 m world
TAPE = ((0.5, 1.0), (2.5, 1.0))
#: a pose on the tape's start, heading along it (axle on the centreline)
TAPE_START = Pose2D(0.6, 1.0, 0.0)


@pytest.fixture(autouse=True)
def this_checkout_on_pythonpath(monkeypatch):
    """Programs the tests start (the stand-in ``python -m opencsi.twin.srsue``) run this checkout's code,
    whatever an installed copy points at."""
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    )


@pytest.fixture
def playground_factory(tmp_path):
    """Start playgrounds on free ports: ``factory(pose=..., port=0)``; all are closed after the test."""
    from opencsi.hardware.playground import Playground, PlaygroundRobot, playground_missing_reason

    reason = playground_missing_reason()
    if reason:
        print(f"SKIP hardware-in-the-loop: {reason}")
        pytest.skip(reason)
    started = []

    def factory(pose: Pose2D = TAPE_START, port: int = 0, tape_width_m: float = 0.019) -> Playground:
        pg = Playground(
            [PlaygroundRobot(pose, port)],
            lines=[TAPE],
            tape_width_m=tape_width_m,
            workdir=tmp_path / f"pg{len(started)}",
        )
        started.append(pg)
        return pg

    yield factory
    for pg in started:
        pg.close()


@pytest.fixture
def playground(playground_factory):
    return playground_factory()


def yaw_close(a: float, b: float, tol_rad: float) -> bool:
    return abs(math.remainder(a - b, math.tau)) < tol_rad


def check_true_gaps(gaps: list[float], step_m: float) -> None:
    """True stop spacing. The playground falls behind real time when the CPU is busy (its speed per unit
    measured 0.309-0.328 mm/s against Enki's 0.332 at load 3, less at load 7), while the odometry runs on the
    wall clock, so true gaps run short by a load-dependent factor: the median is held to 25 %, and every gap
    to half..1.5 steps, which a skipped (2 steps) or repeated (0) stop fails."""
    assert statistics.median(gaps) == pytest.approx(step_m, rel=0.25), gaps
    assert all(0.5 * step_m < g < 1.5 * step_m for g in gaps), gaps
