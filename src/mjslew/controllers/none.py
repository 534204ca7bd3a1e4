"""``controller.kind = "none"``: zero perturbation inputs (the open-loop slew, closed-loop path)."""

from __future__ import annotations

import numpy as np

from mjslew.controllers.base import register


@register("none")
class NoControl:
    """Commands nothing beyond the maneuver's feedforward; a baseline and a check of the loop."""

    def __init__(self, scenario, ctx):
        self.n = ctx.inputs.size

    def reset(self) -> None:
        """Nothing to forget."""

    def step(self, t: float, y: np.ndarray) -> np.ndarray:
        """u = 0 [N, N, N m, N m ...]."""
        return np.zeros(self.n)
