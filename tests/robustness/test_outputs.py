"""Inputs are never outputs: every command refuses an output that is, or lies inside, one of its inputs
(the same path, another spelling of it, a hard link), before any work; the input's checksum is unchanged."""

from __future__ import annotations

import os

import pytest

from opencsi.commands.outputs import OutputOnInputError, check_outputs

from .conftest import assert_clean_error, run_cli, tree_digest


def test_preprocess_onto_its_own_store_is_refused_and_the_store_unchanged(map_and_store):
    _, store = map_and_store
    before = tree_digest(store)
    out = run_cli("preprocess", store, "--out", store, "--no-progress")
    assert_clean_error(out, "--out", "is the input", str(store))
    assert tree_digest(store) == before


def test_export_onto_its_own_source_is_refused(map_and_store):
    _, store = map_and_store
    before = tree_digest(store)
    out = run_cli("export", store, "--format", "release", "--out", store)
    assert_clean_error(out, "is the input")
    assert tree_digest(store) == before


def test_convert_into_a_file_of_its_own_map_folder_is_refused(map_and_store):
    folder, _ = map_and_store
    before = tree_digest(folder)
    ce = next((folder / "ce").iterdir())
    out = run_cli("convert", folder, "--out", ce, "--no-progress")
    assert_clean_error(out, "lies inside the input")
    assert tree_digest(folder) == before


def test_an_output_that_is_a_hard_link_of_the_input_is_refused(map_and_store, tmp_path):
    _, store = map_and_store
    link = tmp_path / "link.h5"
    os.link(store, link)
    before = tree_digest(store)
    assert_clean_error(run_cli("preprocess", store, "--out", link, "--no-progress"), "is the input")
    assert tree_digest(store) == before


def test_an_output_spelled_through_a_symlink_and_dots_is_refused(map_and_store, tmp_path):
    _, store = map_and_store
    (tmp_path / "alias").symlink_to(tmp_path, target_is_directory=True)
    spelled = tmp_path / "alias" / "map" / ".." / store.name
    assert_clean_error(run_cli("preprocess", store, "--out", spelled, "--no-progress"), "is the input")


def test_experiment_onto_its_features_file_is_refused(features_file):
    before = tree_digest(features_file)
    out = run_cli("experiment", "random-tp", "--features", features_file, "--out", features_file)
    assert_clean_error(out, "is the input --features")
    assert tree_digest(features_file) == before


def test_benchmark_onto_a_named_map_is_refused(features_file):
    out = run_cli("benchmark", "--map", f"m={features_file}", "--out", features_file)
    assert_clean_error(out, "is the input --map")


@pytest.mark.parametrize("out_rel", ["x.h5", "sub/x.h5"])
def test_an_output_beside_or_below_a_file_input_is_allowed(tmp_path, out_rel):
    (tmp_path / "in.h5").write_bytes(b"x")
    check_outputs({"--out": [tmp_path / out_rel]}, {"STORE": [tmp_path / "in.h5"]})


def test_a_missing_input_or_a_builtin_name_is_not_compared(tmp_path):
    check_outputs({"--out": [tmp_path / "sim"]}, {"--config": [tmp_path / "nope.toml"]})
    with pytest.raises(OutputOnInputError):
        (tmp_path / "d").mkdir()
        check_outputs({"--out": [tmp_path / "d" / "deep" / "x"]}, {"MAP_DIR": [tmp_path / "d"]})
