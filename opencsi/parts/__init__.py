"""The six kinds of part that plug in, each declared in one module of this package.

- :mod:`~opencsi.parts.rig`: the robot and the radio (``Robot``, ``Radio``), the ``Clock``, their value
  types (``GroundReading``, ``WheelSpeeds``, ``Pose2D``, ``Recording``, ``BuildContext``) and the ``Rig``;
- :mod:`~opencsi.parts.follower`: the line follower and its ``Calibration``;
- :mod:`~opencsi.parts.localizer`: the localization method, the ``Snapshots`` it learns from and the
  ``TrainConfig`` a network receives;
- :mod:`~opencsi.parts.channel`: the channel model;
- :mod:`~opencsi.parts.split`: the split protocol and the ``Split`` it returns, over the map's
  :class:`~opencsi.parts.locations.Locations`;
- :mod:`~opencsi.parts.kinds`: the part-name tables (every kind, its entry-point group, its built-ins);
- :mod:`~opencsi.parts.plugins`: part specs (built-in names, ``module:Name``, ``file.py:Name``, entry
  points) resolved lazily.

It stands on :mod:`opencsi.core` and :mod:`opencsi.errors` only, so every layer above (the config parser
included) may import a seam and its value types without importing a backend.
"""
