"""The core: what every layer above stands on.

- :mod:`~opencsi.core.lifecycle`: ``close()`` once, use after close raises, ``with`` closes;
- :mod:`~opencsi.core.thymio`: the Thymio II's geometry, read once from ``assets/thymio/twin.toml``;
- :mod:`~opencsi.core.paths`: the package's data files and built-in names;
- :mod:`~opencsi.core.progress`: the one progress bar; :mod:`~opencsi.core.executors`: the process pool
  and Ray, for every sweep;
- :mod:`~opencsi.core.stats`: the one statistics layer (resampling units, paired block bootstrap,
  Wilcoxon, Holm, partial-order ranks, pass counts over seeds) under every ranking and pass/fail.

The seams and their part tables are one layer up, in :mod:`opencsi.parts`.

The bottom layer: it imports only ``opencsi.errors``, ``opencsi._version`` and the standard library and
third-party packages that ``import opencsi`` may load (no pybullet, serial, torch or h5py at import).
"""
