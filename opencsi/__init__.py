"""OpenCSI Twin: CSI-based indoor localization, reproducible without a lab.

`import opencsi` is light on purpose: it imports neither the twin (pybullet) nor the hardware drivers
(pyserial) nor torch nor h5py. Backends are imported by :mod:`opencsi.registry` when chosen.
"""

from opencsi import _moved
from opencsi._version import __version__, code_version

_moved.install()  # the import paths that moved in 0.2.0 still import, with a DeprecationWarning

__all__ = ["__version__", "code_version"]
