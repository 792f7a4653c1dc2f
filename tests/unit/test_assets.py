"""Assets and built-in names: one lookup through importlib.resources, the same from a checkout or a zip."""

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from opencsi.commands.cli import main
from opencsi.config import load_config
from opencsi.core.paths import asset, asset_root, builtin_names, origin, resolve
from opencsi.errors import ConfigError
from tests.repo import REPO_ROOT


def test_every_asset_the_code_names_is_found_by_name():
    for name in (
        "thymio/thymio.urdf",
        "thymio/twin.toml",
        "thymio/meshes/body.obj",
        "rooms/default/room.toml",
        "playground/world.playground.template",
        "configs/sim.toml",
        "floors/paper.toml",
    ):
        assert asset(name).is_file(), name
    assert asset("floors").is_dir()


def test_an_unknown_asset_is_an_error_that_names_it():
    with pytest.raises(FileNotFoundError, match="thymio/nope.urdf"):
        asset("thymio/nope.urdf")


def test_the_package_reaches_the_repository_assets_folder_through_its_link():
    # the checkout keeps assets/ at the top; opencsi/assets is a link to it, so both are one folder
    assert (REPO_ROOT / "opencsi" / "assets").is_symlink()
    assert asset_root().resolve() == (REPO_ROOT / "assets").resolve()


def test_built_in_names_resolve_to_the_packaged_files_and_paths_stay_paths(tmp_path):
    assert resolve("config", "sim") == asset("configs/sim.toml")
    assert resolve("floor", "paper") == asset("floors/paper.toml")
    assert resolve("room", "default") == asset("rooms/default/room.toml")
    assert resolve("floor", tmp_path / "mine.toml") == tmp_path / "mine.toml"
    assert resolve("config", "sub/sim") == Path("sub/sim")  # a separator makes it a path
    assert {"sim", "paper", "hardware"} <= set(builtin_names("config"))
    assert {"paper", "small", "demo", "curve"} <= set(builtin_names("floor"))


def test_an_unknown_built_in_name_is_an_error_that_lists_the_built_ins():
    with pytest.raises(ConfigError, match=r"floor 'papr': not a built-in floor \(built-in: ambient-ir,") as e:
        resolve("floor", "papr")
    assert "curve, demo," in str(e.value) and "s-bend" in str(e.value)  # the suite's floors too


def test_every_built_in_floor_is_reached_by_its_name_suite_floors_included():
    assert resolve("floor", "s-bend") == asset("floors/suite/s-bend.toml")
    assert "suite" not in builtin_names("floor")  # the suite's index is not a floor
    for name in builtin_names("floor"):
        assert resolve("floor", name).is_file()


def test_a_floor_replaces_the_configs_tape_and_its_survey_keys_win():
    base = load_config("paper", environ={})
    cfg = load_config("paper", floor="small", environ={})
    small = load_config(asset("floors/small.toml"), environ={})
    assert cfg.floor == small.floor and cfg.floor != base.floor
    assert cfg.survey.step_m == 0.05 and cfg.survey.subframes_per_stop == 10  # the floor's
    assert cfg.survey.speed == base.survey.speed  # the config's, which the floor does not set
    assert cfg.source == str(asset("configs/paper.toml"))
    assert cfg.floor_source == str(asset("floors/small.toml"))


def test_a_floor_file_with_other_tables_is_an_error_that_names_the_file_and_table(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[floor]\ntape_width_m = 0.019\n\n[radio]\nkind = "none"\n')
    with pytest.raises(ConfigError, match=r"bad\.toml: a floor file holds only .*; found radio"):
        load_config(None, floor=bad, environ={})


def test_a_wrong_key_in_a_floor_names_both_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[floor]\ntape_width = 0.019\n")
    with pytest.raises(ConfigError, match=r"sim\.toml \+ .*bad\.toml: floor\.tape_width"):
        load_config("sim", floor=bad, environ={})


def test_origin_tells_a_built_in_from_a_user_file(tmp_path):
    assert origin(asset("floors/paper.toml")).startswith('built-in floor "paper" (')
    assert origin(asset("thymio/twin.toml")).startswith('built-in asset "thymio/twin.toml" (')
    assert origin(tmp_path / "x.toml") == f"file {tmp_path / 'x.toml'}"


def test_config_show_says_where_the_config_floor_room_and_robot_files_came_from(tmp_path, capsys):
    room = tmp_path / "room.toml"
    room.write_text(asset("rooms/default/room.toml").read_text())
    conf = tmp_path / "c.toml"
    conf.write_text(f'[channel]\nroom = "{room}"\n')
    assert main(["config", "show", str(conf), "--floor", "small"]) == 0
    head = [line for line in capsys.readouterr().out.splitlines() if line.startswith("# ")]
    assert head[0] == f"# config:       file {conf}"
    assert head[1].startswith('# floor:        built-in floor "small" (')
    assert head[2] == f"# room:         file {room}"
    assert head[3].startswith('# robot body:   built-in asset "thymio/thymio.urdf" (')


def test_the_cli_takes_built_in_names_and_an_unknown_one_exits_2(capsys):
    assert main(["config", "check", "paper"]) == 0
    assert main(["config", "check", "nope"]) == 2
    assert "config 'nope': not a built-in config" in capsys.readouterr().err


def test_no_run_time_code_looks_for_a_repository_root():
    pattern = re.compile(r"parents\[1\]|REPO_ROOT")
    files = [p for top in ("opencsi", "twin", "hardware") for p in sorted((REPO_ROOT / top).rglob("*.py"))]
    hits = [
        f"{p}:{i}"
        for p in files
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if pattern.search(line)
    ]
    assert hits == []


def test_from_a_zip_the_assets_are_real_files_and_the_version_is_the_packages(tmp_path):
    """zipimport: importlib.resources gives zip entries; PyBullet needs files, so they are copied out once."""
    archive = tmp_path / "opencsi.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for folder, dirs, names in os.walk(REPO_ROOT / "opencsi", followlinks=True):  # into the assets link
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            for name in names:
                p = Path(folder) / name
                z.write(p, p.relative_to(REPO_ROOT).as_posix())
    probe = (
        "import opencsi, opencsi.core.paths as P\n"
        "from opencsi.config import load_config\n"
        "assert '.zip' in opencsi.__file__, opencsi.__file__\n"
        "u = P.asset('thymio/thymio.urdf')\n"
        "assert u.is_file() and (u.parent / 'meshes' / 'body.obj').is_file()\n"
        "assert load_config('paper', floor='small').survey.step_m == 0.05\n"
        "print(opencsi.code_version())\n"
    )
    code = f"import sys; sys.path.insert(0, {str(archive)!r})\n" + probe
    out = subprocess.run(
        [sys.executable, "-I", "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == opencsi_version()


def opencsi_version() -> str:
    import opencsi

    return opencsi.__version__
