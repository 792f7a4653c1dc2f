"""Splits by location, the paper's and the spatially honest ones, with content hashes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from opencsi.experiments import splits as S
from opencsi.localization.synthetic import grid_positions
from opencsi.parts.locations import Locations, assign_lines


@pytest.fixture(scope="module")
def paper_grid() -> Locations:
    """The paper's layout: 8 lines 50 cm apart, 500 stops 1 cm apart (4000 locations)."""
    pos = grid_positions(8, 500, 0.01, 0.5)
    return Locations.from_rows(np.arange(len(pos)), pos)


def _disjoint_cover(sp: S.Split, n: int | None = None) -> None:
    sets = [set(sp.train.tolist()), set(sp.val.tolist()), set(sp.test.tolist())]
    assert not (sets[0] & sets[1] or sets[0] & sets[2] or sets[1] & sets[2])
    if n is not None:
        assert sum(map(len, sets)) == n


def test_lines_are_found_from_y_even_with_odometry_scatter():
    rng = np.random.default_rng(0)
    y = np.repeat([0.5, 1.0, 1.5], 50) + rng.normal(0, 0.01, 150)
    assert np.array_equal(np.unique(assign_lines(y)), [0, 1, 2])
    assert np.all(assign_lines(y)[:50] == 0)


def test_random_tp_is_90_percent_train_and_the_rest_halved(paper_grid):
    sp = S.random_tp(paper_grid, 0)
    _disjoint_cover(sp, 4000)
    assert len(sp.train) == 3600 and len(sp.val) == 200 and len(sp.test) == 200
    assert S.random_tp(paper_grid, 1).hash != sp.hash
    assert S.random_tp(paper_grid, 0).hash == sp.hash


def test_a_hole_holds_the_51_stops_of_a_50_cm_square(paper_grid):
    for i in range(3):
        sp = S.hole(paper_grid, i)
        _disjoint_cover(sp, 4000)
        assert len(sp.test) == 51
        pos = paper_grid.position_m[np.isin(paper_grid.ids, sp.test)]
        assert np.ptp(pos[:, 0]) == pytest.approx(0.5) and np.ptp(pos[:, 1]) == 0
    assert len({S.hole(paper_grid, i).hash for i in range(3)}) == 3


def test_spacing_puts_reference_points_every_s_and_test_points_in_between(paper_grid):
    sp = S.spacing(paper_grid, 0.10, 0)
    _disjoint_cover(sp, 4000)
    x_rp = np.sort(paper_grid.position_m[np.isin(paper_grid.ids, sp.train)][:, 0])
    assert np.allclose(np.unique(np.round(np.diff(np.unique(x_rp)), 6)), 0.10)
    assert len(sp.train) == 8 * 50
    assert abs(len(sp.val) - len(sp.test)) <= 1
    assert S.spacing_dispositions(0.02, 0.01) == 2 and S.spacing_dispositions(0.05, 0.01) == 3
    shifted = S.spacing(paper_grid, 0.10, 1)
    assert not np.intersect1d(shifted.train, sp.train).size
    with pytest.raises(ValueError, match="under two grid steps"):
        S.spacing(paper_grid, 0.01, 0)


def test_leave_one_line_out_tests_exactly_one_line_and_validates_on_a_neighbour(paper_grid):
    sp = S.line_out(paper_grid, 3)
    _disjoint_cover(sp, 4000)
    t = np.isin(paper_grid.ids, sp.test)
    v = np.isin(paper_grid.ids, sp.val)
    assert set(paper_grid.line[t]) == {3} and t.sum() == 500
    assert set(paper_grid.line[v]) == {4}
    assert set(paper_grid.line[np.isin(paper_grid.ids, sp.train)]).isdisjoint({3, 4})
    assert set(paper_grid.line[np.isin(paper_grid.ids, S.line_out(paper_grid, 7).val)]) == {6}


@pytest.mark.parametrize("b", [0.0, 0.05, 0.25, 0.5])
def test_buffer_keeps_no_training_location_within_b_of_a_test_location(paper_grid, b):
    sp = S.buffer(paper_grid, b, 0)
    _disjoint_cover(sp)
    test = paper_grid.position_m[np.isin(paper_grid.ids, sp.test)]
    train = paper_grid.position_m[np.isin(paper_grid.ids, sp.train)]
    d = np.linalg.norm(train[:, None, :] - test[None, :, :], axis=-1).min(axis=1)
    assert d.min() > b
    assert np.array_equal(sp.test, S.buffer(paper_grid, 0.0, 0).test)  # the same test set for every b


def test_splits_never_separate_the_snapshots_of_a_location(paper_grid):
    loc_rows = np.repeat(paper_grid.ids, 3)
    sp = S.random_tp(paper_grid, 2)
    tr, va, te = sp.rows(loc_rows)
    assert len(tr) + len(va) + len(te) == len(loc_rows)
    assert not set(loc_rows[tr]) & set(loc_rows[te])


def test_a_saved_split_loads_back_and_a_tampered_one_is_refused(paper_grid, tmp_path):
    sp = S.random_tp(paper_grid, 0, sha="abc")
    p = sp.save(tmp_path)
    back = S.Split.load(p)
    assert back.hash == sp.hash and np.array_equal(back.test, sp.test)
    d = json.loads(p.read_text())
    d["test"] = d["test"][1:] + [d["train"][0]]
    d["train"] = d["train"][1:]
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="does not match"):
        S.Split.load(p)


def test_a_split_with_overlapping_sets_is_refused():
    with pytest.raises(ValueError, match="share locations"):
        S.Split("x", "x", "all", 0, {}, np.array([1, 2]), np.array([3]), np.array([2]))
