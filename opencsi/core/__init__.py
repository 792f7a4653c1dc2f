"""The core: the seams and what every layer above stands on.

- the seams, one module each, each saying what a part must do, in which units, who calls it and its
  checker: :mod:`~opencsi.core.rig` (``Robot``, ``Radio``, ``Clock``, their value types, ``Rig``),
  :mod:`~opencsi.core.follower`, :mod:`~opencsi.core.localizer`, :mod:`~opencsi.core.channel`,
  :mod:`~opencsi.core.split`;
- :mod:`~opencsi.core.parts`: the part-name tables (every kind, its entry-point group, its built-ins);
- :mod:`~opencsi.core.lifecycle`: ``close()`` once, use after close raises, ``with`` closes;
- :mod:`~opencsi.core.plugins`: part specs (built-in names, ``module:Name``, ``file.py:Name``, entry
  points) resolved lazily;
- :mod:`~opencsi.core.thymio`: the Thymio II's geometry, read once from ``assets/thymio/twin.toml``;
- :mod:`~opencsi.core.paths`: the package's data files and built-in names;
- :mod:`~opencsi.core.progress`: the one progress bar; :mod:`~opencsi.core.executors`: the process pool
  and Ray, for every sweep;
- :mod:`~opencsi.core.stats`: the one statistics layer (resampling units, paired block bootstrap,
  Wilcoxon, Holm, partial-order ranks, pass counts over seeds) under every ranking and pass/fail.

The bottom layer: it imports only ``opencsi.errors``, ``opencsi._version`` and the standard library and
third-party packages that ``import opencsi`` may load (no pybullet, serial, torch or h5py at import).
"""
