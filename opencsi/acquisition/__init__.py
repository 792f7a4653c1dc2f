"""Acquisition: the line follower, odometry, start-up calibration and the resumable survey loop.

Modules: :mod:`~opencsi.acquisition.follower` (pure: readings -> wheel targets; lost-line watch),
:mod:`~opencsi.acquisition.odometry`, :mod:`~opencsi.acquisition.calibration`,
:mod:`~opencsi.acquisition.survey` and :mod:`~opencsi.acquisition.generate` (a synthetic map straight from
the channel twin, no robot). All of it talks to the rig through the Robot/Radio/Clock seams only; it
stands on the registry (to build a rig), formats, config and the core, never on localization, the
experiments or a command.
"""
