"""A short, resumable drive along one tape line with stops: the HIL tests' own small survey.

It does what the original host loop did (docs/reference.md §1): every ``period_s`` read ``prox.ground.delta``,
steer with a P controller around a base speed, integrate the commanded wheel speeds for odometry, and
stop every ``step_m`` to record (with the rig's radio when it has one). Progress goes to a JSON state
file after every stop, so a run that fails (a robot link lost) can be resumed without losing or repeating
a stop. Only the :class:`~opencsi.parts.rig.Rig` seams are used, so it runs unchanged on the twin and on Aseba
Playground.

Run: ``python -m tests.hil.drive_along_tape CONFIG.toml STATE.json --stops 5``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from opencsi.errors import OpenCSIError
from opencsi.parts.rig import Rig

log = logging.getLogger(__name__)


@dataclass
class DriveState:
    """What a resumed run needs: the stops done (id, odometric distance, true pose if known)."""

    stops: list[dict] = field(default_factory=list)
    distance_m: float = 0.0
    failures: list[str] = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> DriveState:
        return cls(**json.loads(path.read_text())) if path.exists() else cls()

    def save(self, path: Path) -> None:
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(asdict(self), indent=1))
        tmp.replace(path)


def calibrate(rig: Rig, samples: int = 5) -> tuple[float, float]:
    """Black and white levels: the tape under the sensors now (black) vs the floor (a running max).

    The firmware rescales ``prox.ground.delta`` on the fly, so levels are measured, never fixed
    (docs/reference.md §2). Here the robot starts on the tape; white is taken as 9x the black level capped at
    the sensor's 1023 until a brighter reading raises it.
    """
    readings = []
    for _ in range(samples):
        g = rig.robot.ground()
        readings.append((g.left + g.right) / 2)
        rig.clock.sleep(0.1)
    black = min(readings)
    return black, min(1023.0, max(9 * black, 600.0))


def drive(
    rig: Rig,
    state_path: Path,
    *,
    n_stops: int,
    step_m: float = 0.02,
    speed: int = 100,
    gain: float = 80.0,
    speed_m_s_per_unit: float = 0.332e-3,
    period_s: float = 0.01,
    subframes: int = 0,
    record_dir: Path | None = None,
    on_stop=None,
) -> DriveState:
    """Drive until ``n_stops`` stops exist in the state file; return the state.

    A :class:`~opencsi.errors.OpenCSIError` (link lost, radio failed) is recorded in the state, the motors
    are stopped if they still can be, and the error is re-raised: run again to resume.
    """
    state = DriveState.load(state_path)
    black, white = calibrate(rig) if not state.stops else (state.stops[-1]["black"], state.stops[-1]["white"])
    next_stop_m = (len(state.stops)) * step_m
    dist = state.distance_m
    try:
        if not state.stops:
            _stop_here(rig, state, state_path, dist, black, white, subframes, record_dir, on_stop)
            next_stop_m += step_m
        t_last = rig.clock.now()
        while len(state.stops) < n_stops:
            g = rig.robot.ground()
            white = max(white, g.left, g.right)
            # both sensors straddle the tape; the darker side is the side the tape is on
            err = (g.right - g.left) / max(1.0, white)
            left, right = speed - gain * err, speed + gain * err
            # odometry: the wheel speeds commanded since the last step, over the time that really passed
            v_m_s = (rig.robot.targets[0] + rig.robot.targets[1]) / 2 * speed_m_s_per_unit
            rig.robot.set_targets(left, right)
            rig.clock.sleep(period_s)
            now = rig.clock.now()
            # a link outage the driver rode out: the robot stopped itself after its lease (coast_s)
            coast_s = rig.robot.coast_s if rig.robot.coast_s is not None else float("inf")
            dist += v_m_s * min(now - t_last, coast_s)
            t_last = now
            if dist >= next_stop_m:
                rig.robot.stop()
                state.distance_m = dist
                _stop_here(rig, state, state_path, dist, black, white, subframes, record_dir, on_stop)
                next_stop_m += step_m
                t_last = rig.clock.now()
    except OpenCSIError as exc:
        state.failures.append(f"{type(exc).__name__}: {exc}")
        state.save(state_path)
        try:
            rig.robot.stop()
        except OpenCSIError:
            pass
        raise
    rig.robot.stop()
    return state


def _stop_here(rig, state, state_path, dist, black, white, subframes, record_dir, on_stop) -> None:
    stop_id = len(state.stops)
    rig.clock.sleep(0.1)  # let the robot come to rest
    truth = rig.robot.truth()
    if subframes and rig.radio is not None and record_dir is not None:
        rig.radio.record(subframes, record_dir / f"stop_{stop_id}")
    state.stops.append(
        {
            "id": stop_id,
            "distance_m": dist,
            "black": black,
            "white": white,
            "true_pose": None if truth is None else [truth.x_m, truth.y_m, truth.yaw_rad],
        }
    )
    state.distance_m = dist
    state.save(state_path)
    log.info("stop %d at %.3f m%s", stop_id, dist, "" if truth is None else f", true {truth}")
    if on_stop is not None:
        on_stop(stop_id)


def spacing_m(state: DriveState) -> list[float]:
    """Distances between consecutive stops' true positions."""
    poses = [s["true_pose"] for s in state.stops]
    return [math.dist(a[:2], b[:2]) for a, b in zip(poses, poses[1:], strict=False)]


def main(argv: list[str] | None = None) -> int:
    from opencsi.config import load_config
    from opencsi.registry import make_rig

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("state")
    p.add_argument("--stops", type=int, default=5)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    config = load_config(args.config)
    with make_rig(config) as rig:
        drive(
            rig, Path(args.state), n_stops=args.stops, step_m=config.survey.step_m, speed=config.survey.speed
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
