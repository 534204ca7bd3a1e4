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
* :class:`WriteError` - an output could not be written (disk full, file too large,
  permission, a directory where a file goes): ``path`` and the OS's reason (exit code 4).
* :class:`UserCodeError` - a user's controller or maneuver raised or returned what cannot be
  used: ``owner`` (its class), ``method``, ``plant`` and ``t`` (exit code 5).

Exit codes of the ``mjslew`` command (:data:`EXIT`), one per kind of failure:

====  =====================================================================================
0     success
1     a ``--require`` check failed (the run itself finished and wrote its outputs)
2     bad input: a scenario key, an option, a path (nothing was computed or written)
3     a flight failed numerically (:class:`SimulationError`); what finished is written
4     an output could not be written (:class:`WriteError`)
5     a user's controller or maneuver failed (:class:`UserCodeError`)
6     a sweep or comparison finished, but some of its rows are errors (not findings)
130   interrupted (Ctrl-C); 143 terminated (SIGTERM)
====  =====================================================================================
"""

from __future__ import annotations

__all__ = ["MjslewError", "ScenarioError", "DesignConditionError", "ResourceError", "CalibrationError",
           "RequirementError", "OutputError", "SimulationError", "GLError", "WriteError",
           "UserCodeError", "Terminated", "EXIT"]

EXIT = {"ok": 0, "require": 1, "input": 2, "simulation": 3, "write": 4, "user_code": 5,
        "rows": 6, "interrupted": 130, "terminated": 143}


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


class WriteError(MjslewError, OSError):
    """An output that could not be written (exit code 4): ``path`` and ``reason`` (the OS's)."""

    def __init__(self, path, reason: str):
        super().__init__(f"cannot write {path}: {reason}")
        self.path = str(path)
        self.reason = reason


class UserCodeError(MjslewError, RuntimeError):
    """A user's controller or maneuver failed (exit code 5).

    ``owner``: its class name; ``method``: the method that failed (``"__call__"``,
    ``"reset"``, ``"estimates"``, ``"summary"``, ...); ``plant``: the plant it flew, or ``""``;
    ``t``: the simulation time [s], or ``None`` outside a flight; ``what``: what went wrong.
    """

    def __init__(self, owner: str, method: str, what: str, *, plant: str = "", t=None):
        where = f" on {plant}" if plant else ""
        when = f" at t = {t:.4f} s" if t is not None else ""
        super().__init__(f"{owner}.{method}{where}{when}: {what}")
        self.owner, self.method, self.what, self.plant, self.t = owner, method, what, plant, t


class Terminated(BaseException):
    """SIGTERM, raised in the main thread by the CLI so output folders are cleaned up like on
    Ctrl-C (exit code 143). Not an error of user code: the guards around it let it pass."""
