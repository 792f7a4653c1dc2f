"""Localization: the methods that turn CSI features into positions, and how they are trained.

The seam (:mod:`~opencsi.localization.seam`: ``Snapshots``, building and running a method with a time
budget), the features as models see them (:mod:`~opencsi.localization.data`: z-scoring, torch datasets),
the paper's CNN and our networks (:mod:`~opencsi.localization.models`, :mod:`~opencsi.localization.train`),
the built-in methods (:mod:`~opencsi.localization.methods`, :mod:`~opencsi.localization.baselines`,
:mod:`~opencsi.localization.literature`), metrics and a synthetic map for tests
(:mod:`~opencsi.localization.synthetic`). It stands on formats, the registry and the core; splits and
experiments stand on it. torch is imported only where a network is built.
"""
