"""``mjslew sweep``, ``mjslew sweep report DIR`` and ``mjslew sweeps``."""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from mjslew.cli.common import UserError, add_force


def cmd_sweeps(args):
    """List the built-in sweeps with their descriptions and point counts (``mjslew sweeps``).

    Parameters
    ----------
    args : argparse.Namespace
        Unused.
    """
    from mjslew.sweep import spec
    for name in spec.builtin_names():
        sp = spec.load(name)
        print(f"{name:18s} {spec.count(sp):4d} points  {sp.description}")


def _executor(args):
    from mjslew.sweep import engine
    given = [o for o, v in (("--workers", args.workers), ("--scheduler", args.scheduler),
                            ("--dask-local", args.dask_local)) if v is not None]
    if len(given) > 1:
        raise UserError(f"{' and '.join(given)}: choose one executor")
    if args.scheduler is not None:
        return engine.DaskCluster(address=args.scheduler)
    if args.dask_local is not None:
        if args.dask_local < 1:
            raise UserError(f"--dask-local = {args.dask_local}: must be >= 1 worker")
        return engine.DaskCluster(local=args.dask_local)
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers = {args.workers}: must be >= 1")
    return engine.ProcessPool(args.workers)


def cmd_sweep(args):
    """Run a sweep, resume it, print its points, or write its report (``mjslew sweep``).

    Parameters
    ----------
    args : argparse.Namespace
        ``sweep`` (built-in name, TOML path, or ``report`` followed by ``dir``), ``out``,
        ``workers`` / ``scheduler`` / ``dask_local`` (executor), ``retry_failed``, ``limit``,
        ``dry_run``, ``keep_trajectories``, ``no_diagnostics``, ``quiet``, ``force`` (lift the
        soft resource limits at every point).

    Returns
    -------
    int
        0 when every row is ok or a finding (``diverged``, ``design_failed``); 6
        (``mjslew.errors.EXIT["rows"]``) when some row is an error (:func:`rows_exit`).
    """
    if args.sweep == "report":
        if not args.dir:
            raise UserError("sweep report: give the sweep folder, e.g. mjslew sweep report out/sweep")
        from mjslew.sweep.report import load_rows, write_report
        sp, rows = load_rows(args.dir)
        if not rows:
            raise UserError(f"sweep report {args.dir!r}: no finished points in results.jsonl")
        path = write_report(sp, rows, args.dir)
        print(f"wrote {path} ({len(rows)} points)")
        return 0
    if args.dir:
        raise UserError(f"sweep {args.sweep!r}: unexpected argument {args.dir!r} (use --out DIR)")
    from mjslew.sweep import engine, spec
    sp = spec.load(args.sweep)
    if args.limit is not None and args.limit < 1:
        raise UserError(f"--limit = {args.limit}: must be >= 1")
    if args.dry_run:
        if args.out:
            engine.check_out(Path(args.out), {"sweep.toml": sp.to_toml()})
        _executor(args)                                   # option errors even without running
        pts, todo, latest = engine.plan(sp, args.out or "/nonexistent-mjslew", retry_failed=args.retry_failed,
                                        quiet=args.quiet, keep_trajectories=args.keep_trajectories,
                                        diagnostics=not args.no_diagnostics)
        run = {p.hash for p in todo}
        for p in pts:
            state = ("to rerun" if p.hash in latest else "to run") if p.hash in run \
                else f"done ({latest[p.hash]['status']})" if p.hash in latest else "duplicate"
            vals = ", ".join(f"{k} = {v}" for k, v in p.values.items())
            print(f"{p.index:5d}  {p.hash}  {state:18s} {vals}")
        print(f"{len(pts)} points, {len(todo)} to run", file=sys.stderr)
        return 0
    if not args.out:
        raise UserError("sweep: --out DIR is required (the folder that holds results.jsonl)")
    ex = _executor(args)
    o = engine.run_sweep(sp, args.out, executor=ex, retry_failed=args.retry_failed, limit=args.limit,
                         quiet=args.quiet, keep_trajectories=args.keep_trajectories,
                         diagnostics=not args.no_diagnostics, force=args.force)
    if not args.quiet:
        rate = f", {o.runs_per_min:.1f} runs/min" if o.ran else ""
        print(f"sweep {sp.name}: {o.total} points, {o.ran} run now, {o.skipped} already done, "
              f"{o.not_ok} not ok{rate}; wrote {args.out}/results.jsonl"
              + (f", {o.table_path.name}" if o.table_path else "")
              + (f", {o.report_path.name}" if o.report_path else ""))
    return rows_exit(f"sweep {sp.name}", o)


def rows_exit(label: str, o) -> int:
    """Exit code of a finished sweep or comparison: 6 (``EXIT["rows"]``) when a row is an error.

    An error row (``status = "error"``: a refusal, a user controller that raised, a worker
    that died) is a failure of the tool or the input; ``diverged`` and ``design_failed`` are
    findings about the spacecraft and leave the exit code 0.  The error case prints one line
    on stderr with the count and the first error.
    """
    from mjslew.errors import EXIT
    if not o.errors:
        return EXIT["ok"]
    print(f"{label}: {o.errors} of {len(o.rows)} rows are errors (not findings), e.g. {o.first_error}"[:400],
          file=sys.stderr)
    return EXIT["rows"]


EXIT_EPILOG = """exit codes: 0 every row ok, diverged or design_failed (divergence is a finding); 2 bad input
(a sweep file, an option, a folder, a scheduler that is not Dask, every point over the resource
limits) - nothing computed; 4 an output cannot be written (checked before the first point; a
write that fails mid-sweep stops it, the rows before stay); 6 finished, but some rows are errors
(status "error": a refused point, a failing user controller); 130 interrupted, 143 terminated."""


def add_parser(sub):
    """Add ``sweep`` and ``sweeps`` to an argparse subparsers object."""
    q = sub.add_parser("sweep", help="run a sweep over scenario keys (or: sweep report DIR)",
                       description=textwrap.fill("Run every point of a sweep (built-in name or TOML file) on a process "
                                   "pool or Dask; rows go to DIR/results.jsonl as they finish, and a "
                                   "rerun skips finished points computed for the same work (scenario, plants, "
                                   "diagnostics, --keep-trajectories, mjslew version, user code files).  "
                                   "`mjslew sweep report DIR` redraws the maps.", 79, break_on_hyphens=False),
                       epilog=EXIT_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("sweep", help="built-in sweep (see `mjslew sweeps`), a sweep TOML file, or `report`")
    q.add_argument("dir", nargs="?", help="with `report`: the sweep folder")
    q.add_argument("--out", help="sweep folder (new, empty, or an earlier run of a sweep: resumed)")
    q.add_argument("--workers", type=int, help="local process pool size (default: one per core)")
    q.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    q.add_argument("--dask-local", type=int, metavar="N", help="Dask LocalCluster with N one-thread workers")
    q.add_argument("--retry-failed", action="store_true", help="rerun points whose last row is not ok")
    q.add_argument("--limit", type=int, metavar="K", help="run at most K points now")
    q.add_argument("--dry-run", action="store_true", help="print the resolved points and exit")
    q.add_argument("--keep-trajectories", action="store_true", help="an npz of the tip per point")
    q.add_argument("--no-diagnostics", action="store_true",
                   help="skip the spillover diagnostics of the truth plant (faster)")
    q.add_argument("--quiet", action="store_true", help="no progress output")
    add_force(q)
    q.set_defaults(func=cmd_sweep)
    r = sub.add_parser("sweeps", help="list the built-in sweeps")
    r.set_defaults(func=cmd_sweeps)
    return q
