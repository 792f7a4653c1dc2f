"""The paper's preprocessing (reference.md §1.3, "Data processing"), vectorized over batches of measurements.

Steps, in order, each a function ``step(batch, cfg) -> batch`` over a :class:`Batch` of ``n`` measurements
(amplitude and phase ``[n, 4, S]``), each switchable and configurable in :class:`PipelineConfig`:

1. ``every_third``     keep every 3rd subcarrier (1200 -> 400; the rest are interpolated by the UE).
2. ``repair``          repair corrupted subcarriers (NaN/inf, negative amplitude) by interpolation along
                       the subcarriers; a measurement with more than ``repair_max_fraction`` of a port's
                       subcarriers corrupted is dropped.
3. ``drop_reduced``    drop measurements where only a few subcarriers are valid (the "80 of 1200" mode:
                       a subcarrier is valid when its port-0 amplitude is above ``valid_rel`` x the
                       measurement's largest); fewer than ``min_valid_fraction`` valid -> dropped.
4. ``unwrap``          unwrap the phase along the subcarriers.
5. ``linear_fit``      fit a line to port 0's phase and subtract it from all four ports.
6. ``drop_jumps``      drop measurements with a phase jump > ``max_jump_rad`` (2 rad) between adjacent
                       subcarriers on any port.
7. ``moving_average``  moving average over ``ma_window`` (11) subcarriers of amplitude and phase ('valid'
                       part only: 400 -> 390 points).
8. ``subsample``       keep every ``keep_every`` (10th) point -> 39 per port.

The output is ``features [N, 2, 39, 4]`` (channel 0 amplitude, 1 phase) with positions and ids, and a
:class:`DropReport` of what each step dropped. Data already at 39 points (the published release) skips the
steps that do not apply (every one except ``repair``) and says so in the report.

The package's parts, each importable from here: :mod:`.batch` (:class:`Batch`), :mod:`.steps` (the step
functions, registered once in pipeline order with :func:`~opencsi.preprocessing.steps.step`, and
:class:`PipelineConfig`, which names them), :mod:`.fused` (steps 4-8 as matrix products),
:mod:`.pipeline` (:func:`run_batch`, :class:`DropReport`) and :mod:`.run` (:func:`preprocess_store`: a
store in, a features file out).

It stands on :mod:`opencsi.formats` (stores in, features out) and :mod:`opencsi.core`; nothing of
localization, experiments or the commands.
"""

from opencsi.preprocessing.batch import N_PORTS, OUT_POINTS, TWO_PI, Batch
from opencsi.preprocessing.pipeline import DropReport, run_batch, to_features
from opencsi.preprocessing.run import BATCH_ROWS, preprocess_store
from opencsi.preprocessing.steps import (
    PAPER,
    STEP_NAMES,
    STEPS,
    PipelineConfig,
    drop_jumps,
    drop_reduced,
    every_third,
    linear_fit,
    moving_average,
    repair,
    step,
    subsample,
    unwrap,
)

__all__ = [
    "BATCH_ROWS",
    "N_PORTS",
    "OUT_POINTS",
    "PAPER",
    "STEPS",
    "STEP_NAMES",
    "TWO_PI",
    "Batch",
    "DropReport",
    "PipelineConfig",
    "drop_jumps",
    "drop_reduced",
    "every_third",
    "linear_fit",
    "moving_average",
    "preprocess_store",
    "repair",
    "run_batch",
    "step",
    "subsample",
    "to_features",
    "unwrap",
]
