"""Floors as data: a painted floor's image read as reflectance and traced into the lines a robot follows
(:mod:`~opencsi.floors.painted`).

It stands on :mod:`opencsi.errors` only, below the config parser that traces a painted floor's lines when
no lines are given.
"""
