"""The localizer seam: a localization method learns positions from CSI features and predicts them.

What it must do: ``fit(train, validation)`` on two sets of snapshots with positions, then
``predict(features) -> [N, 2]`` float positions in metres (finite) for snapshots without them. Each set is
a :class:`opencsi.localization.seam.Snapshots`: ``features`` float32 ``[N, 2, 39, 4]`` (the paper's
amplitude and sanitised phase, 39 points, 4 ports), ``location_id`` and ``snapshot_id`` ``[N]``, and on the
training and validation sets ``position_m`` ``[N, 2]`` metres. The validation set's locations are in
neither train nor test (for early stopping and hyper-parameters). Who calls it:
:func:`opencsi.localization.seam.run_localizer` in ``opencsi experiment`` and ``opencsi benchmark``, built
from ``--model`` by :func:`opencsi.localization.seam.make_localizer` with ``seed`` and ``train`` given
where the constructor takes them. Its checker: :func:`opencsi.testing.check_localizer`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Localizer(Protocol):
    """A localization method (see the module's doc); any class with these two methods is one."""

    def fit(self, train: Any, validation: Any) -> Any:
        """Learn from the training snapshots (positions known), stopping early on the validation ones."""

    def predict(self, features: Any) -> Any:
        """``[N, 2]`` float positions in metres for snapshots without positions."""
