"""Rooms as data and from meshes: the library, mesh scenes, obstacles, bad input, `opencsi rooms`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from opencsi.config import ChannelConfig
from opencsi.errors import ConfigError
from opencsi.registry import make_channel_model
from opencsi.twin.channel.geometry import library_rooms, load_room, survey_grid
from opencsi.twin.channel.paths import delay_spread_s, k_factor_db
from opencsi.twin.channel.twin import ChannelTwin

LIBRARY = ("default", "cluttered-office", "corridor", "obstructed", "hall")


def _twin(room: str, **channel) -> ChannelTwin:
    cfg = dataclasses.replace(ChannelConfig(), room=room, **channel)
    return ChannelTwin(cfg, model=make_channel_model(cfg))


def test_the_library_has_the_five_rooms_each_with_a_readme_and_its_statistics():
    from opencsi.commands.rooms import STATS_FILE, room_hash
    from opencsi.twin.channel.geometry import ROOMS, room_path

    assert set(LIBRARY) <= set(library_rooms())
    for name in LIBRARY:
        readme = (ROOMS / name / "README.md").read_text(encoding="utf-8")
        assert "<!-- stats -->" in readme and "delay spread" in readme, name
        stats = (ROOMS / name / STATS_FILE).read_text(encoding="utf-8")
        assert room_hash(room_path(name)) in stats, f"{name}: statistics older than the room file"


@pytest.mark.parametrize("name", LIBRARY)
def test_every_room_holds_the_paper_grid_off_its_furniture_with_inh_like_delay_spread_and_k(name):
    twin = _twin(name)
    grid = survey_grid(twin.room)
    pts = np.c_[grid, np.full(len(grid), 0.15)]
    assert twin.room.contains(pts).all()
    assert not any(ob.contains(pts).any() for ob in twin.room.obstacles)
    rng = np.random.default_rng(3)
    paths = twin.paths(np.c_[rng.uniform(0.2, 4.8, 30), rng.uniform(0.2, 3.3, 30)])
    for port in range(4):
        # TR 38.901 Table 7.5-6 InH-Office: lgDS LOS mean -7.70 (20 ns), NLOS -7.41 (39 ns), sigma 0.16-0.19
        # (x 1.5 either way); a large hall goes beyond an office: up to 150 ns
        ds_ns = np.median(delay_spread_s(paths, port)) * 1e9
        assert 8.0 <= ds_ns <= (150.0 if name == "hall" else 80.0), (name, port, ds_ns)
        k = np.median(k_factor_db(paths, port))
        assert -10.0 <= k <= 15.0, (name, port, k)


def test_the_cluttered_office_loses_the_desks_penetration_loss_on_the_direct_path_under_a_desk():
    twin = _twin("cluttered-office")
    open_model = make_channel_model(dataclasses.replace(twin.cfg))
    open_model.blocking = False
    under = np.array([[0.8, 0.5, 0.15]])  # under the desk top at (0.8, 0.75, 0.735)
    p_block, p_open = twin.model.paths(under), open_model.paths(under)
    loss_db = 10 * np.log10(np.abs(p_open.gain[0, 0, 0]) ** 2 / np.abs(p_block.gain[0, 0, 0]) ** 2)
    assert loss_db == pytest.approx(4.85 + 0.12 * 2.1303, abs=1e-6)  # TR 38.901 wood, one desk top


def test_the_obstructed_room_puts_the_strip_behind_its_wall_out_of_sight_of_the_dots():
    twin = _twin("obstructed")
    open_model = make_channel_model(twin.cfg)
    open_model.blocking = False
    pos = np.array([[4.0, 3.5, 0.15], [4.0, 2.0, 0.15]])  # behind the wall, in the open
    p_block, p_open = twin.model.paths(pos), open_model.paths(pos)
    los = np.abs(p_open.gain[:, 0, 0]) ** 2 / np.abs(p_block.gain[:, 0, 0]) ** 2
    np.testing.assert_allclose(10 * np.log10(los), [5 + 4 * 2.1303, 0.0], atol=1e-6)  # TR 38.901 concrete
    k = k_factor_db(p_block, 0)
    assert k[0] < k[1] - 5.0


OBJ_WALLS = """\
o concrete_walls
v -1 -1 0
v 6 -1 0
v 6 5 0
v -1 5 0
v -1 -1 3
v 6 -1 3
v 6 5 3
v -1 5 3
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
o chipboard_floor
v -1 -1 0
v 6 -1 0
v 6 5 0
v -1 5 0
f 9 10 11 12
o ceiling_board
v -1 -1 3
v 6 -1 3
v 6 5 3
v -1 5 3
f 13 16 15 14
"""


def _box_obj(name: str, lo, hi, first: int) -> str:
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [
        (x0, y0, z0),
        (x1, y0, z0),
        (x1, y1, z0),
        (x0, y1, z0),
        (x0, y0, z1),
        (x1, y0, z1),
        (x1, y1, z1),
        (x0, y1, z1),
    ]
    faces = [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (2, 3, 7, 6), (3, 4, 8, 7), (4, 1, 5, 8)]
    lines = [f"o {name}"] + [f"v {a} {b} {c}" for a, b, c in v]
    lines += ["f " + " ".join(str(first + i - 1) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


ROOM_TAIL = """
[[dots]]
position_m = [2.0, 1.75, 2.95]
[[dots]]
position_m = [3.0, 1.75, 2.95]
[scatterers]
seed = 1
on_furniture = 0
on_walls = 20
[survey_area]
min_m = [0.0, 0.0]
max_m = [5.0, 3.5]
"""


def _mesh_room(tmp_path, obj: str, mesh_name: str = "scene.obj") -> str:
    (tmp_path / mesh_name).write_text(obj, encoding="utf-8")
    (tmp_path / "room.toml").write_text(f'mesh = "{mesh_name}"\n' + ROOM_TAIL, encoding="utf-8")
    return str(tmp_path / "room.toml")


def test_a_mesh_room_in_a_temporary_folder_equals_its_box_room_and_generates_a_map(tmp_path):
    from opencsi.acquisition.generate import generate_map
    from opencsi.config import Config, FloorConfig, LineConfig, SurveyConfig
    from opencsi.formats.store import RadioMapStore

    room_file = _mesh_room(
        tmp_path, OBJ_WALLS + _box_obj("metal_cabinet", (4.0, 3.8, 0.0), (5.0, 4.4, 2.0), 17)
    )
    mesh_room = load_room(room_file)
    assert mesh_room.materials == ("concrete",) * 4 + ("chipboard", "ceiling_board")
    assert [ob.material for ob in mesh_room.obstacles] == ["metal"]
    box = tmp_path / "box"
    box.mkdir()
    (box / "room.toml").write_text(
        '[box]\nmin_m = [-1, -1, 0]\nmax_m = [6, 5, 3]\n[materials]\nx_min = "concrete"\nx_max = "concrete"\n'
        'y_min = "concrete"\ny_max = "concrete"\nz_min = "chipboard"\nz_max = "ceiling_board"\n'
        '[[furniture]]\ncenter_m = [4.5, 4.1, 1.0]\nsize_m = [1.0, 0.6, 2.0]\nmaterial = "metal"\n'
        + ROOM_TAIL,
        encoding="utf-8",
    )
    pos = np.array([[1.0, 1.0], [4.5, 3.5], [0.2, 3.3]])
    a = _twin(room_file).pilot_channel(pos)
    b = _twin(str(box / "room.toml")).pilot_channel(pos)
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4 * np.abs(b).max())
    floor = FloorConfig(lines=(LineConfig(points=((1.0, 1.0), (1.05, 1.0))),))
    cfg = Config(
        floor=floor,
        survey=SurveyConfig(step_m=0.01, subframes_per_stop=3),
        channel=dataclasses.replace(ChannelConfig(), room=room_file),
    )
    out = generate_map(cfg, tmp_path / "map.h5", progress=False)
    with RadioMapStore.open(out["path"]) as store:
        assert len(store) == 6 * 3


def test_a_glb_scene_reads_as_its_obj_twin(tmp_path):
    import trimesh

    room_file = _mesh_room(tmp_path, OBJ_WALLS + _box_obj("wood_shelf", (0.0, 4.0, 0.0), (1.0, 4.5, 1.8), 17))
    scene = trimesh.load(str(tmp_path / "scene.obj"), force="scene", split_objects=True, group_material=False)
    scene.export(str(tmp_path / "scene.glb"))
    (tmp_path / "glb.toml").write_text('mesh = "scene.glb"\n' + ROOM_TAIL, encoding="utf-8")
    a, b = load_room(room_file), load_room(str(tmp_path / "glb.toml"))
    assert a.materials == b.materials and [o.material for o in a.obstacles] == [
        o.material for o in b.obstacles
    ]


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda t: t.replace('x_min = "metal"', 'x_min = "unobtainium"'),
            r"\[materials\] x_min.*unobtainium",
        ),
        (
            lambda t: t.replace('material = "metal"', 'material = "cheese"', 1),
            r"furniture\]\] #2 .*cabinet_north.*cheese",
        ),
        (
            lambda t: t.replace("position_m = [2.0, 1.75, 3.15]", "position_m = [2.0, 1.75, 3.5]"),
            r"dot 'dot_a'.*outside the room",
        ),
        (
            lambda t: t.replace("max_m = [5.0, 3.5]", "max_m = [5.0, 9.5]"),
            r"\[survey_area\].*outside the room's floor",
        ),
    ],
)
def test_a_bad_room_file_is_an_error_naming_the_file_and_the_item(tmp_path, edit, match):
    text = open(load_room("default").source, encoding="utf-8").read()
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(text), encoding="utf-8")
    with pytest.raises(ConfigError, match=match) as exc:
        load_room(str(bad))
    assert str(bad) in str(exc.value)


@pytest.mark.parametrize(
    ("obj", "match"),
    [
        ("", "no faces"),
        (OBJ_WALLS.replace("o concrete_walls", "o cheese_walls"), r"mesh 'cheese_walls'.*unknown material"),
        (
            OBJ_WALLS + "o wood_sheet\nv 1 1 1\nv 2 1 1\nv 2 2 1\nf 17 18 19\n",
            r"'wood_sheet' is not watertight",
        ),
        (OBJ_WALLS.split("o ceiling_board")[0], r"no face on the z_max side"),
    ],
)
def test_a_bad_mesh_scene_is_an_error_naming_the_file_and_the_mesh(tmp_path, obj, match):
    room_file = _mesh_room(tmp_path, obj)
    with pytest.raises(ConfigError, match=match) as exc:
        load_room(room_file)
    assert "room.toml" in str(exc.value) and "scene.obj" in str(exc.value)


def test_opencsi_rooms_lists_the_library_with_its_statistics_and_generate_room_rejects_a_bad_one(
    tmp_path, capsys
):
    from opencsi.commands.cli import main

    assert main(["rooms"]) == 0
    out = capsys.readouterr().out
    for name in LIBRARY:
        assert f"{name}:" in out
    assert "stale" not in out and "no statistics" not in out
    assert "delay spread" in out and "centroid baseline" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(open(load_room("default").source, encoding="utf-8").read().replace('"metal"', '"cheese"'))
    assert main(["generate", "--room", str(bad), "--out", str(tmp_path / "m.h5")]) == 2
    err = capsys.readouterr().err
    assert "cheese" in err and str(bad) in err and "Traceback" not in err


@pytest.mark.parametrize("name", LIBRARY)
def test_every_room_of_the_library_generates_a_map_with_opencsi_generate_room(tmp_path, name):
    from opencsi.commands.cli import main
    from opencsi.formats.store import RadioMapStore

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(
        "[floor]\nlines = [{points = [[1.0, 1.0], [1.03, 1.0]]}]\n[survey]\nstep_m = 0.01\n"
        "subframes_per_stop = 2\n",
        encoding="utf-8",
    )
    assert main(["generate", "--config", str(cfg), "--room", name, "--out", str(tmp_path / "m.h5")]) == 0
    with RadioMapStore.open(tmp_path / "m.h5") as store:
        assert len(store) == 4 * 2 and store.provenance["config"]["channel"]["room"] == name
        assert np.isfinite(store.read().amplitude).all()


# --- statistics by engine: stats.json keyed by engine, the README's engines side by side


def _fake_stats(engine: str, shift: float) -> dict:
    return {
        "room": "lab",
        "model": {"image-source": "ImageSourceModel", "sionna-rt": "SionnaRtModel"}[engine],
        "engine": engine,
        "positions": 200 if engine == "image-source" else 50,
        "per_patch": 12 if engine == "image-source" else 4,
        "delay_spread_ns": [18.0 + shift] * 4,
        "k_factor_db": [7.0 + shift] * 4,
        "fingerprint_rho": {"1": 0.93, "2": 0.77, "5": 0.1, "10": -0.1},
        "band_power_range_db": [5.0] * 4,
        "small_scale_sd_db": [1.0] * 4,
        "centroid_median_cm": 178.0,
        "room_hash": "0123",
        "code_version": "test",
    }


def test_a_stats_file_of_one_engine_reads_as_the_image_source_engines(tmp_path):
    import json

    from opencsi.commands.rooms import read_stats, write_stats

    old = tmp_path / "stats.json"
    flat = _fake_stats("image-source", 0.0)
    del flat["engine"]
    old.write_text(json.dumps(flat), encoding="utf-8")
    assert list(read_stats(old)) == ["image-source"]
    assert read_stats(old)["image-source"]["delay_spread_ns"] == flat["delay_spread_ns"]
    both = {"image-source": _fake_stats("image-source", 0.0), "sionna-rt": _fake_stats("sionna-rt", 1.0)}
    write_stats(old, "lab", both)
    assert read_stats(old) == both
    assert read_stats(tmp_path / "none.json") == {}


def test_the_readme_shows_two_engines_side_by_side_and_one_engine_per_port(tmp_path):
    from opencsi.commands.rooms import MARK_BEGIN, MARK_END, write_readme_stats

    readme = tmp_path / "README.md"
    readme.write_text(f"# Room\n\n{MARK_BEGIN}\nold\n{MARK_END}\n\nafter\n", encoding="utf-8")
    write_readme_stats(readme, {"image-source": _fake_stats("image-source", 0.0)})
    assert "| port | delay spread (ns)" in readme.read_text(encoding="utf-8")
    both = {"image-source": _fake_stats("image-source", 0.0), "sionna-rt": _fake_stats("sionna-rt", 1.0)}
    write_readme_stats(readme, both)
    text = readme.read_text(encoding="utf-8")
    assert "old" not in text and text.endswith("after\n") and text.count(MARK_BEGIN) == 1
    assert "| statistic | image-source | sionna-rt |" in text
    assert "| delay spread, ports 0-3 (ns) | 18.0 / 18.0 / 18.0 / 18.0 | 19.0 / 19.0 / 19.0 / 19.0 |" in text
    assert "--model sionna-rt`, 50 random positions, 4 points per patch" in text


def test_the_statistics_do_not_depend_on_the_batch_for_the_image_source_engine():
    from opencsi.twin.channel.stats import room_statistics

    twin = _twin("corridor", max_reflection_order=2)
    a = room_statistics(twin, n_positions=12, per_patch=2)
    b = room_statistics(twin, n_positions=12, per_patch=2, batch=5)
    assert a == b


def test_the_default_room_holds_both_engines_statistics_on_the_current_room():
    from opencsi.commands.rooms import STATS_FILE, read_stats, room_hash
    from opencsi.twin.channel.geometry import ROOMS, room_path

    by_engine = read_stats(ROOMS / "default" / STATS_FILE)
    assert list(by_engine) == ["image-source", "sionna-rt"]
    for stats in by_engine.values():
        assert stats["room_hash"] == room_hash(room_path("default"))
    assert "| statistic | image-source | sionna-rt |" in (ROOMS / "default" / "README.md").read_text("utf-8")


def test_a_position_no_path_reaches_is_left_out_of_the_statistics_and_counted():
    from opencsi.twin.channel.stats import format_engines, room_statistics

    twin = _twin("corridor", max_reflection_order=1)
    inner = twin.model

    class Shadowed:  # a model that gives nothing west of x = 1 m (as Sionna RT inside a solid obstacle)
        room, n_ports, fc_hz = inner.room, inner.n_ports, inner.fc_hz

        def frequency_response(self, positions_m, f_offset_hz, times_s=None):
            h = inner.frequency_response(positions_m, f_offset_hz, times_s)
            return np.where((positions_m[:, 0] < 1.0)[:, None, None], 0, h)

    twin.model = Shadowed()
    s = room_statistics(twin, n_positions=20, per_patch=3)
    assert s["positions_without_path"] > 0 and s["patch_points_without_path"] > 0
    for key in ("delay_spread_ns", "band_power_range_db", "small_scale_sd_db"):
        assert np.isfinite(s[key]).all(), key
    assert np.isfinite(list(s["fingerprint_rho"].values())).all()
    assert "points no path reaches" in format_engines({"a": s, "b": s})
