"""``opencsi config check`` is the run's check: for configs drawn around the bad inputs of the
robustness cases (zero-length and far-away lines, NaN and absurd coordinates, a raster over budget,
rooms with 1-3 Dots or an unknown key, a follower that is not one, a parameter of the wrong type), the
check accepts a config exactly when a short survey of it (one line, 3 stops, 1 subframe each) runs to the
end. Drawn deterministically (``derandomize``), so a failure reproduces."""

from __future__ import annotations

import math
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opencsi.commands.cli import main

ROOM = """
[box]
min_m = [-2.0, -2.0, 0.0]
max_m = [4.0, 4.0, 3.0]
[materials]
x_min = "concrete"
x_max = "concrete"
y_min = "concrete"
y_max = "concrete"
z_min = "concrete"
z_max = "concrete"
[survey_area]
min_m = [0.0, 0.0]
max_m = [2.0, 2.0]
"""
DOT = "[[dots]]\nposition_m = [{x}, 1.0, 2.9]\n"


def _num(x: float) -> str:
    return "nan" if math.isnan(x) else repr(x)


VALID = {
    "start": (1.0, 1.0),
    "dx": 0.1,
    "margin_m": 0.3,
    "dots": 2,
    "room_extra": "",
    "follower": ("pid", {}),
}
#: one bad value per key, each a case of the robustness suite
FAULTS = {
    "start": [(30.0, 1.0), (1e300, 1.0), (math.nan, 1.0), (3.99, 1.0)],
    "dx": [0.0],
    "margin_m": [10.0, 0.0],
    "dots": [1, 3],
    "room_extra": ['colour = "red"\n'],
    "follower": [("original", {"gain": '"high"'}), ("os:system", {"command": '"touch MARK"'})],
}
#: good values other than the base ones
GOOD = {"start": [(0.5, 0.2)], "follower": [("original", {"gain": 1.5})], "margin_m": [0.05]}


@st.composite
def configs(draw) -> dict:
    """The valid base config with up to two keys changed, each to a good or a bad value (a third of the
    draws change none, so the runs that must succeed are drawn as often as the faults)."""
    d = dict(VALID)
    n = draw(st.sampled_from([0, 1, 1, 2]))
    for k in draw(st.lists(st.sampled_from(sorted(FAULTS)), min_size=n, max_size=n, unique=True)):
        d[k] = draw(st.sampled_from(FAULTS[k] + GOOD.get(k, [])))
    return d


def _write(d: dict, folder) -> str:
    dots = "".join(DOT.format(x=1.0 + 0.5 * i) for i in range(d["dots"]))
    (folder / "room.toml").write_text(d["room_extra"] + ROOM + dots)
    (x, y), dx = d["start"], d["dx"]
    kind, params = d["follower"]
    follower = f'[follower]\nkind = "{kind}"\n' + "".join(f"{k} = {v}\n" for k, v in params.items())
    text = (
        f"[floor]\nmargin_m = {d['margin_m']}\n"
        "[survey]\nstep_m = 0.05\nsubframes_per_stop = 1\n"
        '[channel]\nroom = "room.toml"\n'
        f"{follower}"
        f"[[floor.lines]]\npoints = [[{_num(x)}, {_num(y)}], [{_num(x + dx)}, {_num(y)}]]\n"
    )
    path = folder / "c.toml"
    path.write_text(text)
    return str(path)


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(d=configs())
def test_config_check_accepts_exactly_what_a_short_survey_accepts(d, tmp_path_factory):
    folder = tmp_path_factory.mktemp("cfg")
    path = _write(d, folder)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        checked = main(["config", "check", path]) == 0
        argv = ["survey", "--config", path, "--out", str(folder / "map"), "--no-progress", "--no-plot"]
        ran = main(argv) == 0
    finally:
        os.chdir(cwd)
    OUTCOMES.add((checked, ran))
    verdict = f"config check {'accepted' if checked else 'refused'}, the survey {'ran' if ran else 'failed'}"
    assert checked == ran, f"{verdict}: {d}"
    assert not (folder / "MARK").exists()


OUTCOMES: set[tuple[bool, bool]] = set()


def test_the_property_saw_configs_accepted_and_refused():
    """(Runs after the property test in file order: the draws covered both outcomes.)"""
    if not OUTCOMES:
        import pytest

        pytest.skip("the property test did not run in this session")
    assert OUTCOMES == {(True, True), (False, False)}
