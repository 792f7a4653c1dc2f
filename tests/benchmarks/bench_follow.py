"""Benchmark of the line-follower workbench (``opencsi follow``): suite speed, parallel scaling, video cost.

Figures, each beside its anchor measured in the same run (medians of ``--repeats``):

- the floor suite (every floor of ``assets/floors/suite/``) on one worker, in this process, as
  ``opencsi follow --suite`` runs it: aggregate simulated seconds per wall second (target >= 150 x real
  time). "x real time" counts all the simulated time the run drives, each floor's start-up calibration
  (the sweep a real robot makes before its lines) and the lines: a real Thymio would take that long for
  the same job. The lines' time alone is printed beside it, and the rate per CPU second of this
  process (the machine may be shared); beside those, the physics alone: the same number of PyBullet
  steps of the Thymio driving, as simulated seconds per wall second (the ceiling the host loop eats
  into), and the share of the suite's wall time spent in PyBullet's ``stepSimulation`` itself (one more
  run, the step timed);
- the suite's rate on one worker (the calibrations and the lines) over bare PyBullet stepping of the same
  Thymio (its body with both wheels at a constant speed, ``stepSimulation`` alone in the loop: no
  follower, no sensors, no motor model, no bookkeeping), each suite run paired with bare runs straight
  before and after it in this process, the median of the pairs' ratios (printed; its former target of
  0.8 is retired: the ceiling measured with no Python between the steps is 0.83-0.89, and the suite
  already runs at about 200 x real time on one core; trajectories and the follower contract come first);
- the same suite on 2 workers (``opencsi follow --suite --workers 2``: this process and a fork of it,
  started afresh for every run as a user's command does, worker start-up included): its aggregate rate
  over one worker's (target >= 1.8), the median of each repeat's pair (the 2-worker run straight after
  its 1-worker run: this machine's speed drifts over minutes, a pair's two runs share their minute);
- both for two workloads a user runs: the suite with ``pid`` alone, and with ``pid`` and ``original``
  side by side (``--follower pid --follower original``, the comparison the workbench is for);
- one floor with ``--video`` at 320 x 240, 10 frames per simulated second, against the same floor without:
  the wall-time ratio (target <= 3 x), for the raster renderer (the default) and PyBullet's TinyRenderer.

Run: ``python -m tests.benchmarks.bench_follow [--repeats 5] [--quick]`` (under the heavy-run lock on a
shared machine; on a loaded machine the 2-worker ratio says little: both workers need a core each).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

from opencsi.workbench.suite import follow_task, load_suite, run_tasks

try:
    from opencsi.twin.world import release_clients
except ImportError:  # a version that keeps no clients (the benchmark runs against older code too)

    def release_clients() -> None:
        pass


try:
    from opencsi.twin.floor import clear_render_cache
except ImportError:  # a version that renders every floor afresh

    def clear_render_cache() -> None:
        pass


try:
    from opencsi.workbench.drive import clear_calibrations
except ImportError:  # a version that sweeps before every floor

    def clear_calibrations() -> None:
        pass


#: targets of the workbench's speed issue
RATE_TARGET = 150.0
SCALING_TARGET = 1.8
VIDEO_TARGET = 3.0
#: the suite's rate on one worker over bare PyBullet stepping of the same Thymio (:func:`bare_rate`) is
#: printed, no longer held to a target (the 0.8 it had is retired: see the module)


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished worker processes."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def suite_rate(
    workers: int, floors, followers: tuple[str, ...]
) -> tuple[float, float, float, float, float, float, float]:
    """(simulated s of the lines, wall s, rate per wall s, rate per CPU s, cores used = CPU s / wall s,
    rate per wall s with the calibrations' simulated time, simulated s of the calibrations) of the suite
    on ``workers`` (the CPU of this process and its workers)."""
    tasks = [
        {"config": None, "floor_config": str(f.path), "follower": fl, "floor": f.name}
        for fl in followers
        for f in floors
    ]
    release_clients()  # as a fresh `opencsi follow` process: no PyBullet client kept from the last run,
    clear_render_cache()  # no floor rendered by it, no calibration made by it
    clear_calibrations()
    t0, c0 = time.perf_counter(), _cpu_s()
    res = run_tasks(tasks, workers=workers)
    wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    sim = sum(r["sim_s"] for r in res)
    # the calibrations simulated (one a process reused is not simulated again: not counted)
    cal = sum(r.get("calibration_s", 0.0) for r in res if not r.get("calibration_reused"))
    return sim, wall, sim / wall, sim / cpu, cpu / wall, (sim + cal) / wall, cal


def step_share(floors, followers: tuple[str, ...]) -> tuple[float, float]:
    """(share of the suite's wall time inside PyBullet's ``stepSimulation``, microseconds a step) on one
    worker: every world's step function timed (a perf_counter call on each side of it)."""
    from opencsi.twin import world as twin_world

    spent = [0.0, 0]
    init = twin_world.PyBulletWorld.__init__

    def timed_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        step, clock = self._step, time.perf_counter

        def timed_step():
            t = clock()
            step()
            spent[0] += clock() - t
            spent[1] += 1

        self._step = timed_step

    twin_world.PyBulletWorld.__init__ = timed_init
    try:
        _, wall, *_ = suite_rate(1, floors, followers)
    finally:
        twin_world.PyBulletWorld.__init__ = init
    return spent[0] / wall, spent[0] / max(spent[1], 1) * 1e6


def physics_rate(floor, steps: int) -> float:
    """Simulated seconds per wall second of ``steps`` bare PyBullet steps of the Thymio driving on ``floor``
    (its motor model and world loop, no host: the ceiling of a follow run)."""
    import dataclasses

    from opencsi.config import load_config
    from opencsi.registry import make_rig
    from opencsi.workbench.drive import driving_config

    config = load_config(None, environ={})
    config = dataclasses.replace(config, floor=load_config(str(floor.path), environ={}).floor)
    rig = make_rig(driving_config(config))
    try:
        rig.robot.set_targets(100, 104)
        dt = rig.world.time_step_s
        t0 = time.perf_counter()
        for _ in range(steps):
            rig.world.advance(dt)
        return steps * dt / (time.perf_counter() - t0)
    finally:
        rig.close()


def bare_rate(floor, steps: int) -> float:
    """Simulated seconds per wall second of ``steps`` bare PyBullet steps of the same Thymio: its body on
    ``floor``'s world, both wheels held at the follower's base speed by PyBullet's velocity motors (set
    once), and ``stepSimulation`` alone in the loop: no follower, no sensors, no motor model, no
    bookkeeping (the anchor of the suite's ratio)."""
    import dataclasses

    from opencsi.config import load_config
    from opencsi.registry import make_rig
    from opencsi.twin.robot import WHEEL_RADIUS_M
    from opencsi.workbench.drive import driving_config

    config = load_config(None, environ={})
    config = dataclasses.replace(config, floor=load_config(str(floor.path), environ={}).floor)
    rig = make_rig(driving_config(config))
    try:
        body, p = rig.robot.body, rig.world.p
        # the follower's base speed ([survey] speed) at the twin's true scale: PyBullet's step costs more
        # the faster the body moves (about 24 us at 33 mm/s, 58 us at 100 mm/s on the shared machine)
        speed_rad_s = config.survey.speed * rig.robot.speed_scale_mm_s_per_unit / 1000.0 / WHEEL_RADIUS_M
        for j in body.wheel_joints:
            p.setJointMotorControl2(
                body.body_id, j, p.VELOCITY_CONTROL, targetVelocity=speed_rad_s, force=body.max_torque_nm
            )
        step = p.stepSimulation
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        return steps * rig.world.time_step_s / (time.perf_counter() - t0)
    finally:
        rig.close()


def video_cost(floor, renderer: str | None) -> float:
    with tempfile.TemporaryDirectory() as out:
        task = {
            "config": None,
            "floor_config": str(floor.path),
            "follower": "pid",
            "floor": floor.name,
            "out": out if renderer else None,
            "video": {"width": 320, "height": 240, "fps": 10.0, "renderer": renderer} if renderer else None,
        }
        t0 = time.perf_counter()
        follow_task(task)
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one repeat, four floors, pid only")
    ap.add_argument("--no-video", action="store_true", help="skip the video figures")
    args = ap.parse_args(argv)
    floors = load_suite()
    reps = 1 if args.quick else args.repeats
    workloads: list[tuple[str, ...]] = [("pid",)] if args.quick else [("pid",), ("pid", "original")]
    if args.quick:
        floors = floors[:4]
    follow_task({"config": None, "floor_config": str(floors[0].path), "follower": "pid"})  # warm imports
    for followers in workloads:
        one, two, phys, bare = [], [], [], []
        for _ in range(reps):
            # a pair: bare steps on each side of the suite run (the machine's speed drifts within a minute)
            before = bare_rate(floors[0], 5000)
            one.append(suite_rate(1, floors, followers))
            bare.append(2.0 / (1.0 / before + 1.0 / bare_rate(floors[0], 5000)))  # their joint rate
            two.append(suite_rate(2, floors, followers))
            phys.append(physics_rate(floors[0], 3000))
        r1 = statistics.median(r[2] for r in one)  # the lines alone
        c1 = statistics.median(r[3] for r in one)  # the lines' simulated s per CPU s
        k1 = statistics.median(r[5] for r in one)  # x real time: the calibrations and the lines
        k2 = statistics.median(r[5] for r in two)
        pair = statistics.median(b[5] / a[5] for a, b in zip(one, two, strict=True))
        rp = statistics.median(phys)
        share, step_us = step_share(floors, followers)
        what = f"suite ({len(floors)} floors, {' + '.join(followers)})"
        print(
            f"{what}: 1 worker {k1:.0f} x real time = {k1 / RATE_TARGET:.2f} x the {RATE_TARGET:.0f} target "
            f"(sim {one[0][6]:.0f} s of calibrations and {one[0][0]:.0f} s of lines in "
            f"{statistics.median(r[1] for r in one):.2f} s wall); the lines alone {r1:.0f} x = "
            f"{r1 / RATE_TARGET:.2f} x the target ({c1:.0f} x per CPU second); physics alone {rp:.0f} x, "
            f"the lines at {r1 / rp:.2f} of it; stepSimulation {share * 100:.0f} % of the wall time "
            f"({step_us:.0f} us a step)"
        )
        ratio = statistics.median(a[5] / b for a, b in zip(one, bare, strict=True))
        ratio_lines = statistics.median(a[2] / b for a, b in zip(one, bare, strict=True))
        print(
            f"{what}: 1 worker at {ratio:.2f} of bare PyBullet stepping of the same Thymio "
            f"({statistics.median(bare):.0f} x real time: stepSimulation alone, wheels at the base "
            f"speed, no follower, sensors, motor model or bookkeeping; no target), the "
            f"median of {reps} pairs (the suite run between two bare runs, in this process); the lines "
            f"alone at {ratio_lines:.2f}; with no host work between the steps (stepSimulation "
            f"{share * 100:.0f} % of the wall time) it would be about {ratio / share:.2f}"
        )
        c2 = statistics.median(r[3] for r in two)
        n1, n2 = statistics.median(r[4] for r in one), statistics.median(r[4] for r in two)
        print(
            f"{what} on 2 workers: {k2:.0f} x real time = {pair:.2f} x one worker's, the median of "
            f"{reps} back-to-back pairs (target >= {SCALING_TARGET}; "
            f"{statistics.median(r[1] for r in two):.2f} s wall); it got "
            f"{n2:.2f} cores (one worker {n1:.2f})"
            f" and spent {c1 / c2:.2f} x one worker's CPU per simulated second (a loaded machine lends no"
            " second core: then the ratio says little)"
        )
    if args.no_video:
        return 0
    floor = next(f for f in floors if f.name == "tape-19mm") if not args.quick else floors[1]
    base, raster, tiny = [], [], []
    for _ in range(reps):
        base.append(video_cost(floor, None))
        raster.append(video_cost(floor, "raster"))
        tiny.append(video_cost(floor, "tinyrenderer"))
    b = statistics.median(base)
    mr, mt = statistics.median(raster), statistics.median(tiny)
    print(
        f"--video 320x240 at 10 fps on {floor.name}: without {b:.2f} s wall; raster "
        f"{mr:.2f} s = {mr / b:.2f} x; TinyRenderer {mt:.2f} s = {mt / b:.2f} x "
        f"(target <= {VIDEO_TARGET:g} x)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
