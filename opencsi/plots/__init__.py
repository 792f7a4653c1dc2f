"""Figures (matplotlib) and the static report pages (:mod:`~opencsi.plots.pages`: report.md and a
self-contained report.html): CSI and rooms (:mod:`~opencsi.plots.csi`), the preprocessing pipeline, a
survey, localization errors.

It stands on formats, preprocessing, the backends' channel twin and the registry; the experiments, the
workbench and the demo draw with it. matplotlib is imported only when a figure is drawn.
"""
