"""``mjslew validity``: tip NRMSE and peak/L of the linear model against c."""

from __future__ import annotations

import argparse
import textwrap

from mjslew import scenario as scn
from mjslew.cli.common import UserError, add_force, add_scenario_args, command_line, load, run_or_fail


def cmd_validity(args):
    """Fly the scenario at each ``--c`` on both plants; write validity.json and validity.png."""
    import math

    from mjslew.analysis import plots
    from mjslew.analysis.validity import validity_map
    from mjslew.io import output_dir, write_json
    s = load(args)
    try:
        cs = [float(x) for x in args.c.split(",")]
    except ValueError:
        raise UserError(f"--c {args.c!r}: must be comma-separated numbers") from None
    if not cs or any(not (c > 0 and math.isfinite(c)) for c in cs):
        raise UserError(f"--c {args.c!r}: every value must be a finite number > 0")

    def say(r, sc):
        if not args.quiet:
            print(f"c = {r['c']:<7g} t_f = {r['tf_s']:6.2f} s  tip NRMSE {100 * r['tip_nrmse']:7.3f} %  "
                  f"peak/L MuJoCo {r['peak_over_L']:.4f}, linear {r['linear_max_abs_tip_m'] / sc.length:.4f}",
                  flush=True)
    for c in cs:                                   # every point validated before any work
        scn.load(args.scenario, args.set or [], replace=[f"maneuver.c={c}"])
    with output_dir(args.out, command=command_line(args), quiet=args.quiet) as tmp:
        rows = run_or_fail(validity_map, args.scenario, args.set or [], cs, force=args.force, on_row=say)
        write_json(tmp / "validity.json", {"scenario": s.name, "rows": rows})
        plots.save(plots.validity_plot(rows, L=s.length), tmp / "validity.png")
    if not args.quiet:
        print(f"wrote {args.out}/validity.json and validity.png")


def add_parser(sub):
    """Add ``validity`` to an argparse subparsers object."""
    q = sub.add_parser("validity", help="linear-model validity map: tip NRMSE and peak/L against c",
                       description="Fly the open-loop slew on both plants at several hub accelerations c and "
                                   "map where the linear model holds: tip NRMSE and peak tip / L per c.",
                       epilog="example:\n  mjslew validity paper --out out/validity --c 0.005,0.02,0.1,0.5", formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    add_scenario_args(q)
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument("--c", default="0.005,0.01,0.02,0.05,0.1,0.2,0.5",
                   help="comma-separated hub accelerations [rad/s^2]")
    q.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_force(q)
    q.set_defaults(func=cmd_validity)
    return q
