"""Experiments: splits by location, the paper's experiments and honest ones, sweeps and their executors.

The names below are light constants (the CLI offers them as choices without importing numpy or torch).
"""

#: the experiments ``opencsi experiment`` runs
EXPERIMENTS = ("random-tp", "holes", "spacing", "line-out", "buffer")
#: every localization method (see :mod:`opencsi.localization.methods`)
ALL_METHODS = (
    "centroid",
    "random-input",
    "paper-cnn",
    "knn",
    "inv-cnn",
    "inv-mlp",
    "large-scale",
    "gated-knn",
    "knn-cnn",
)
