"""`opencsi generate`: a radio map from the channel twin on the survey grid, streamed into a store."""

import dataclasses

import numpy as np
import pytest

from opencsi.acquisition.generate import generate_map, survey_grid
from opencsi.commands.cli import main
from opencsi.config import Config, FloorConfig, LineConfig, SurveyConfig
from opencsi.formats.store import RadioMapStore


def small_config(**survey) -> Config:
    floor = FloorConfig(
        lines=(LineConfig(points=((1.0, 1.0), (1.1, 1.0))), LineConfig(points=((1.0, 1.5), (1.0, 1.55))))
    )
    return Config(
        floor=floor, survey=dataclasses.replace(SurveyConfig(step_m=0.01, subframes_per_stop=4), **survey)
    )


def test_the_grid_is_the_survey_plan_every_step_along_each_line_from_its_first_point():
    g = survey_grid(small_config())
    assert g.location_id.tolist() == list(range(11 + 6))
    assert np.allclose(g.position_m[:11, 0], np.arange(11) * 0.01 + 1.0) and np.all(
        g.position_m[:11, 1] == 1.0
    )
    assert np.allclose(g.position_m[11:, 1], np.arange(6) * 0.01 + 1.5)
    assert g.line.tolist() == [0] * 11 + [1] * 6


def test_a_generated_map_holds_every_location_with_its_subframes_and_true_positions(tmp_path):
    cfg = small_config()
    summary = generate_map(cfg, tmp_path / "m.h5", progress=False, chunk_locations=5)
    with RadioMapStore.open(tmp_path / "m.h5") as store:
        locs = store.locations()
        assert len(store) == 17 * 4 == summary["subframes"]
        assert np.array_equal(locs.id, np.arange(17))
        snaps = store.read()
        assert np.allclose(snaps.position_m, snaps.true_position_m)
        assert np.all(np.isfinite(snaps.amplitude)) and snaps.amplitude.shape[1] == 4
        assert store.provenance["seed"] == cfg.channel.seed and "code_version" in store.provenance


def test_the_same_seed_gives_the_same_map_and_another_seed_another_one(tmp_path):
    cfg = small_config()
    a = generate_map(cfg, tmp_path / "a.h5", seed=3, progress=False, chunk_locations=3)
    b = generate_map(cfg, tmp_path / "b.h5", seed=3, progress=False, chunk_locations=7)
    c = generate_map(cfg, tmp_path / "c.h5", seed=4, progress=False)
    with (
        RadioMapStore.open(a["path"]) as sa,
        RadioMapStore.open(b["path"]) as sb,
        RadioMapStore.open(c["path"]) as sc,
    ):
        assert np.array_equal(sa.read().amplitude, sb.read().amplitude)  # chunking changes nothing
        assert not np.array_equal(sa.read().amplitude, sc.read().amplitude)


@pytest.mark.slow
def test_the_cli_generates_several_maps_with_the_process_pool(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[survey]\nsubframes_per_stop = 2\n[[floor.lines]]\npoints = [[1.0, 1.0], [1.03, 1.0]]\n")
    assert (
        main(
            [
                "generate",
                "--config",
                str(cfg),
                "--seeds",
                "2",
                "--out",
                str(tmp_path / "maps"),
                "--workers",
                "2",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in (tmp_path / "maps").glob("*.h5")) == ["c-seed0.h5", "c-seed1.h5"]
