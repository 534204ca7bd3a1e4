"""Simulators producing :class:`mjslew.trajectory.Trajectory`: linear LTV model and MuJoCo."""

from mjslew.plants.common import SimulationError, time_grid  # noqa: F401
