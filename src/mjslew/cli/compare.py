"""``mjslew compare``: baselines and the paper's compensator on both plants, one table and a figure."""

from __future__ import annotations


def cmd_compare(args):
    """Fly every method (or ``--methods``) on both plants and write ``DIR/compare.md`` (``mjslew compare``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``out``, ``methods`` (comma list or None: all registered),
        ``band`` (relative EI error of the robustness band, 0: off), executor options, ``quiet``.

    Returns
    -------
    int
        0 when every row is ok or a finding (a method that diverges, a design that fails);
        6 (``mjslew.errors.EXIT["rows"]``) when some row is an error (its message is in the table).
    """
    from mjslew.cli.common import UserError
    from mjslew.cli.sweep import _executor, rows_exit
    from mjslew.sweep import compare
    if args.list:
        for m in compare.METHODS:
            print(f"{m:22s} {'available' if m in compare.available_methods() else 'not registered here'}")
        if args.scenario:                          # the scenario's own controller is a method too
            from mjslew import scenario as scn
            own = compare.own_method(scn.load(args.scenario, args.set or []))
            if own is not None:
                print(f"{own:22s} available (the scenario's own controller)")
        return 0
    if not args.out:
        raise UserError("compare: --out DIR is required")
    methods = None
    if args.methods is not None:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        if not methods:
            raise UserError(f"--methods {args.methods!r}: empty; give a comma list of methods (see --list)")
    compare.points(args.scenario, args.set or [], methods, args.band)        # every point checked first
    o = compare.run_compare(args.scenario, args.out, overrides=args.set or [], methods=methods, band=args.band,
                            executor=_executor(args), quiet=args.quiet)
    if not args.quiet:
        print(f"compare: {o.total} runs ({o.ran} now, {o.skipped} done before, {o.not_ok} not ok); "
              f"wrote {args.out}/compare.md, compare.png, results.jsonl")
    return rows_exit("compare", o)


def add_parser(sub):
    """Add ``compare`` to an argparse subparsers object."""
    from mjslew.cli.common import add_scenario_args
    import argparse
    import textwrap

    from mjslew.cli.sweep import EXIT_EPILOG
    q = sub.add_parser("compare", help="baselines vs the paper's compensator on both plants (table + figure)",
                       description=textwrap.fill("Fly every method (open-loop shapers, LQG, the paper's "
                                                 "compensator and the "
                                   "scenario's own controller, if it has one) on both plants; rows are durable "
                                   "and a rerun resumes.", 79),
                       epilog=EXIT_EPILOG.replace("sweep file", "scenario").replace("mid-sweep", "midway"),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_args(q)
    q.add_argument("--out", help="folder for compare.md, compare.png and the rows (resumable)")
    q.add_argument("--methods", help="comma-separated subset (see --list)")
    q.add_argument("--list", action="store_true", help="list the methods and exit")
    q.add_argument("--band", type=float, default=0.1,
                   help="robustness band: truth beam.EI x (1 -+ BAND), 0 to skip (default 0.1)")
    q.add_argument("--workers", type=int, help="local process pool size (default: one per core)")
    q.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address")
    q.add_argument("--dask-local", type=int, metavar="N", help="Dask LocalCluster with N workers")
    q.add_argument("--quiet", action="store_true", help="no progress output")
    q.set_defaults(func=cmd_compare)
    return q
