"""Acquisition: the line follower, odometry, start-up calibration and the resumable survey loop.

Modules: :mod:`~opencsi.acquisition.follower` (pure: readings -> wheel targets; lost-line watch),
:mod:`~opencsi.acquisition.odometry`, :mod:`~opencsi.acquisition.calibration`,
:mod:`~opencsi.acquisition.survey`. All of it talks to the rig through the Robot/Radio/Clock seams only.
"""
