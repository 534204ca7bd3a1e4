"""``mjslew scenarios`` and ``mjslew show``."""

from __future__ import annotations

import argparse
import textwrap

import sys

from mjslew import scenario as scn
from mjslew.cli.common import add_scenario_args, load

def cmd_scenarios(args):
    """Print each built-in scenario's name and description (``mjslew scenarios``).

    Parameters
    ----------
    args : argparse.Namespace
        Unused.
    """
    for name in scn.builtin_names():
        s = scn.load(name)
        print(f"{name:16s} {s.description}")


def cmd_show(args):
    """Print a scenario, ``--set`` overrides applied, as TOML (``mjslew show``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``.
    """
    sys.stdout.write(load(args).to_toml())


def add_parser(sub):
    """Add ``scenarios``, ``show`` to an argparse subparsers object."""
    q = sub.add_parser("scenarios", help="list the built-in scenarios",
                       description="List the built-in scenarios with their descriptions.",
                       epilog="examples:\n  mjslew scenarios\n  mjslew show paper-fig6", formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    q.set_defaults(func=cmd_scenarios)
    q = sub.add_parser("show", help="print a scenario as resolved TOML",
                       description="Print a scenario (a built-in name or a TOML file) as TOML, with its "
                                   "'extends' and --set overrides resolved and validated.",
                       epilog="examples:\n  mjslew show paper-fig6 --set compensator.alpha=4\n"
                              "  mjslew show paper-fig6 > my.toml   # a starting point of your own\n"
                              "every key: docs/scenario-reference.md", formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    add_scenario_args(q)
    q.set_defaults(func=cmd_show)
    return q
