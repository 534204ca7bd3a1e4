"""Helpers shared by the subcommands: scenario arguments, one-line user errors."""

from __future__ import annotations

import sys

from mjslew import scenario as scn
from mjslew.errors import MjslewError, SimulationError

__all__ = ["UserError", "load", "add_scenario_args", "add_force", "command_line", "run_or_fail"]


class UserError(MjslewError):
    """A mistake in what the user asked for: reported in one line, exit code 2."""


def load(args) -> scn.Scenario:
    """The scenario named on the command line, with its ``--set`` overrides applied."""
    return scn.load(args.scenario, args.set or [])


def add_scenario_args(p):
    """The positional SCENARIO and the repeatable ``--set KEY=VALUE``."""
    p.add_argument("scenario", help="built-in scenario name (see `mjslew scenarios`) or path to a TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario value, TOML literal (repeatable), e.g. --set beam.EI=300")


def add_force(q):
    """``--force``: lift the soft resource limits of :mod:`mjslew.budget`."""
    q.add_argument("--force", action="store_true",
                   help="run even when the estimated steps, gain-schedule points or wall time exceed "
                        "the limits (memory stays capped at 80%% of this machine's)")


def command_line(args) -> str:
    """The command as typed (for the run folder's manifest)."""
    return "mjslew " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("mjslew") \
        else f"mjslew {args.command}"


def run_or_fail(fn, *a, **k):
    """Call ``fn``; a :class:`~mjslew.errors.SimulationError` is reported as ``simulation failed:
    ...`` in one line with exit code 3 (``EXIT["simulation"]``: not a bad input, which is 2)."""
    try:
        return fn(*a, **k)
    except SimulationError as e:
        raise SimulationError(f"simulation failed: {e.what}", e.t) from None
