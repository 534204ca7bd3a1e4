"""Every error mjslew raises on purpose, with its facts as fields.

* :class:`MjslewError` - the base; the CLI turns every subclass into one line on stderr.
* :class:`ScenarioError` - a user mistake in a scenario, an option or a path (exit code 2):
  the message names the key, the value and what is allowed.  Subclasses:
  :class:`DesignConditionError` (``condition``: which of the paper's conditions failed),
  :class:`ResourceError` (a run over a limit), :class:`CalibrationError` (the chain cannot be
  calibrated at this link count), :class:`RequirementError` (a bad ``--require``),
  :class:`OutputError` (an unusable output path).
* :class:`SimulationError` - numerical failure of a plant (``t``: start of the failing step
  [s]; ``what``: what failed, with MuJoCo's own text when it gave one).
* :class:`GLError` - the OpenGL backend cannot render here (how to fix it in the message).
"""

from __future__ import annotations

__all__ = ["MjslewError", "ScenarioError", "DesignConditionError", "ResourceError", "CalibrationError",
           "RequirementError", "OutputError", "SimulationError", "GLError"]


class MjslewError(Exception):
    """Base of mjslew's own errors."""


class ScenarioError(MjslewError, ValueError):
    """A user mistake: one line naming key, value and what is allowed (exit code 2)."""


class DesignConditionError(ScenarioError):
    """A design condition of the paper fails for the scenario's choices.

    ``condition`` names it: ``"52"`` (F_0 stable), ``"58"`` (F_bar_E stable), ``"57"``
    (Gamma nonsingular), ``"61"`` (B^T Gamma^-T W Gamma^-1 B > 0), ``"controllability"``
    or ``"observability"`` (no stabilizing algebraic Riccati solution).
    """

    def __init__(self, condition: str, message: str):
        super().__init__(message)
        self.condition = condition

    @property
    def headline(self) -> str:
        """``"condition (52) fails"`` / ``"controllability fails"``: the condition, no numbers."""
        c = self.condition
        return f"condition ({c}) fails" if c.isdigit() else f"{c} fails"


class ResourceError(ScenarioError):
    """A run whose estimated cost exceeds a limit (``--force`` may lift it)."""


class CalibrationError(ScenarioError):
    """The calibrated rule could not match the continuum frequencies at this link count."""


class RequirementError(ScenarioError):
    """A ``--require`` expression that cannot be evaluated (malformed, unknown key)."""


class OutputError(ScenarioError):
    """An output path that cannot be used (one line naming the option and the path)."""


class SimulationError(MjslewError, RuntimeError):
    """Numerical failure (NaN, MuJoCo warning, divergence) at time ``t`` [s]."""

    def __init__(self, what: str, t: float):
        super().__init__(f"{what} at t = {t:.4f} s")
        self.what = what
        self.t = t


class GLError(MjslewError, RuntimeError):
    """The OpenGL backend cannot render here (one line that says how to fix it)."""
