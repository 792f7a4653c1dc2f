"""Every built-in split protocol passes ``check_split``, and the checker fails the protocols that break
the seam's contract."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.experiments.splits import RandomTP, Split
from opencsi.parts.kinds import TABLES
from opencsi.testing import ContractError, check_split


@pytest.mark.parametrize("name", [*TABLES["split"].builtins, "spacing:10", "buffer:5"])
def test_every_built_in_split_passes_check_split(name):
    seen = check_split(name)
    assert any(seen.values())


class _Unseeded(RandomTP):
    name = "unseeded"

    def splits(self, locs, scale, sha=""):
        order = np.random.permutation(len(locs))  # noqa: NPY002 - the fault under test
        n = len(locs) // 10
        return [
            Split(
                self.name,
                "u",
                "all",
                0,
                {},
                locs.ids[order[2 * n :]],
                locs.ids[order[n : 2 * n]],
                locs.ids[order[:n]],
            )
        ]


def test_the_checker_fails_a_protocol_that_draws_from_the_global_generator():
    with pytest.raises(ContractError, match="a second call .* gives other splits"):
        check_split(_Unseeded)


def test_a_split_cannot_share_locations_between_train_and_test():
    ids = np.arange(10)
    with pytest.raises(ValueError, match="share locations"):
        Split("x", "x", "all", 0, {}, ids, ids[:0], ids[:3])


def test_the_checker_refuses_what_is_not_a_protocol():
    with pytest.raises(ContractError, match="not an opencsi.parts.split.SplitProtocol subclass"):
        check_split(dict)
