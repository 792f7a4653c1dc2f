"""The files of the project: the modified srsLTE's ``ce``/``else``/``info`` records
(:mod:`~opencsi.formats.srsfiles`), the original tool's radio-map folder (:mod:`~opencsi.formats.radiomap`),
the HDF5 radio-map store (:mod:`~opencsi.formats.store`, written by :mod:`~opencsi.formats.convert`), the
features file (:mod:`~opencsi.formats.features`), the published OpenCSI ``data.h5``
(:mod:`~opencsi.formats.release`) and a map's distinct locations (:mod:`~opencsi.parts.locations`).

Schemas are in docs/formats.md. It stands on :mod:`opencsi.core`, :mod:`opencsi.config` and
:mod:`opencsi.errors` only; the backends, preprocessing, localization and everything above read and write
through it.
"""
