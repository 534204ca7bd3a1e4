"""Shared pieces of both simulators: the time grid and failure reporting."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjslew.errors import SimulationError

__all__ = ["SimulationError", "TimeGrid", "time_grid"]


@dataclass(frozen=True)
class TimeGrid:
    dt: float          # physics step [s]
    n_steps: int       # total steps
    decim: int         # steps between recorded samples

    @property
    def n_samples(self) -> int:
        """Number of recorded samples, t = 0 included: n_steps // decim + 1."""
        return self.n_steps // self.decim + 1

    @property
    def t(self) -> np.ndarray:
        """(n_samples,) sample times [s], every decim dt from 0."""
        return np.arange(self.n_samples) * self.decim * self.dt


def time_grid(duration: float, dt: float, output_dt: float = 0.005) -> TimeGrid:
    """Steps of ``dt`` covering ``duration``; samples every ~``output_dt`` (a whole number of steps)."""
    decim = max(1, int(round(output_dt / dt)))
    n_samples = int(np.ceil(duration / (decim * dt) - 1e-9))
    return TimeGrid(dt=dt, n_steps=n_samples * decim, decim=decim)
