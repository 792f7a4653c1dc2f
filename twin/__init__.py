"""Simulated backends: the PyBullet world, the Thymio twin, the floor, the LTE channel twin."""
