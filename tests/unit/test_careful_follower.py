"""The careful reference follower: it keeps the follower contract and passes, on each of three noise
seeds, the suite floors the PID follower fails (the sharp corner, strong ambient infrared light) and the
gap its lost-line recovery must not turn away from."""

import pytest

from opencsi.testing import check_follower
from opencsi.workbench.suite import judge, load_suite, run_tasks

CAREFUL = "opencsi.acquisition.careful:CarefulFollower"
FLOORS = {f.name: f for f in load_suite()}


def tasks(spec, names, seeds):
    return [
        {"config": None, "floor_config": str(FLOORS[n].path), "follower": spec, "params": None}
        | {"label": spec, "floor": n, "seed": s, "out": None, "video": None}
        for n in names
        for s in seeds
    ]


def test_the_careful_follower_keeps_the_follower_contract():
    check_follower(CAREFUL)


@pytest.mark.parametrize("floor", ["corner-90", "ambient-ir", "gap-2cm"])
def test_the_careful_follower_passes_on_every_seed_where_pid_leaves_the_line(floor):
    for r in run_tasks(tasks(CAREFUL, [floor], [0, 1, 2])):
        ok, why = judge(r["summary"], FLOORS[floor].criteria)
        assert ok, (r["seed"], why)
    if floor != "gap-2cm":  # what the floor is for: the plain follower fails it
        (r,) = run_tasks(tasks("pid", [floor], [0]))
        assert not judge(r["summary"], FLOORS[floor].criteria)[0]
        assert r["lines"][0]["ended"].startswith("left the line")
