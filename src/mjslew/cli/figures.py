"""``mjslew figures``: the paper's Figs. 2-8 on both plants and claims.md."""

from __future__ import annotations

import argparse
import textwrap

from mjslew.cli.common import command_line

def cmd_figures(args):
    """Reproduce the paper's Figs. 2-8 on both plants into one folder (``mjslew figures``).

    Parameters
    ----------
    args : argparse.Namespace
        ``out`` (the run folder: PNGs, ``claims.md``, ``claims.json``, written whole or not at
        all), ``no_alternatives``, ``no_search``, ``no_converge``, ``no_fe``, ``quiet``.
    """
    from mjslew.io import output_dir
    from mjslew.analysis.reproduce import reproduce
    with output_dir(args.out, command=command_line(args), quiet=args.quiet) as tmp:
        reproduce(tmp, quiet=args.quiet, alternatives=not args.no_alternatives,
                  alpha_search=not args.no_search, label=args.out, converge=not args.no_converge,
                  fe=not args.no_fe)


def add_parser(sub):
    """Add ``figures`` to an argparse subparsers object."""
    q = sub.add_parser("figures", help="reproduce the paper's Figs. 2-8 on both plants and write claims.md",
                       description="Reproduce the paper's Figs. 2-8 on its own model and on the structure "
                                   "(MuJoCo, FE, the linear plant with residual flexibility) and write "
                                   "claims.md: each claim, the numbers, met or not and why.",
                       epilog="examples:\n  mjslew figures --out out/figs --no-converge --no-fe   # the quick part\n"
                              "  mjslew figures --out out/figs   # with the link ladders and FE (~22 min on 2 cores)\n"
                              "the committed result: docs/claims.md and docs/figures/", formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument("--no-alternatives", action="store_true", help="skip the table of alternative choices")
    q.add_argument("--no-search", action="store_true", help="skip the supremum-time-constant alpha searches")
    q.add_argument("--no-converge", action="store_true",
                   help="skip the MuJoCo link ladders behind the discretisation errors (~10 min)")
    q.add_argument("--no-fe", action="store_true", help="skip the Exudyn FE flights (~1 min each)")
    q.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    q.set_defaults(func=cmd_figures)
    return q
