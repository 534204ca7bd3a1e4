"""``mjslew boundary``: where along one numeric sweep axis the design stops being stable, per plant."""

from __future__ import annotations


from mjslew.cli.common import UserError


def _overrides(items) -> tuple:
    """``--set KEY=VALUE`` (TOML literal) -> ((key, frozen value), ...); one line on a bad one."""
    from mjslew.sweep.spec import _check_key, _freeze, tomllib
    out = []
    for it in items or []:
        if "=" not in it:
            raise UserError(f"--set {it!r}: expected KEY=VALUE, e.g. --set mujoco.links=16")
        k, v = it.split("=", 1)
        k = k.strip()
        try:
            val = tomllib.loads(f"x = {v}")["x"]
        except tomllib.TOMLDecodeError:
            val = v                                   # a bare string
        _check_key(k, "--set")
        out.append((k, _freeze(val)))
    return tuple(out)


def cmd_boundary(args):
    """Bracket and bisect the predicted stability boundary along ``--axis``, fly its ends to confirm.

    Parameters
    ----------
    args : argparse.Namespace
        ``sweep`` (built-in name or file), ``axis`` (a numeric axis of it), ``tol`` [units of
        the axis; default 1 % of its range], ``set`` (extra overrides on every point), ``out``
        (folder: boundary.jsonl rows, resumable; boundary.md, boundary.json, boundary.png),
        ``workers``, ``no_fly``, ``force``, ``quiet``, ``json``.

    Returns
    -------
    int
        0; 6 when a confirming flight disagrees with the prediction.
    """
    import json
    from mjslew.errors import EXIT
    from mjslew.io import to_jsonable
    from mjslew.sweep import boundary as bd
    from mjslew.sweep import spec as specmod
    sp = specmod.load(args.sweep)
    if args.workers is not None and args.workers < 0:
        raise UserError(f"--workers = {args.workers}: must be >= 0 (0: in this process)")
    executor = None
    if args.scheduler is not None or args.dask_local is not None:
        from mjslew.sweep import engine
        if args.scheduler is not None and args.dask_local is not None:
            raise UserError("--scheduler and --dask-local: choose one executor for the flights")
        if args.scheduler is not None:
            executor = engine.DaskCluster(address=args.scheduler)
        else:
            executor = engine.DaskCluster(local=args.dask_local)
        executor.connect()                 # a bad or non-Dask address fails here, before any work
    res = bd.find_boundaries(sp, args.axis, args.out, tol=args.tol, overrides=_overrides(args.set),
                             workers=args.workers, fly=not args.no_fly, quiet=args.quiet, force=args.force,
                             executor=executor)
    if args.json:
        print(json.dumps(bd._json_ready(to_jsonable(res))))
    elif not args.quiet:
        print(bd.markdown(res), end="")
        print(f"wrote {args.out}/boundary.md, boundary.json, boundary.png (rows: boundary.jsonl)")
    bad = any(r.get("confirmed") is False for r in res["rows"])
    return EXIT["rows"] if bad else 0


def add_parser(sub):
    """Add ``boundary`` to an argparse subparsers object."""
    q = sub.add_parser("boundary", help="find where along one numeric sweep axis the loop turns unstable "
                                        "(predicted by linearisation, bisected, confirmed by flights)")
    q.add_argument("sweep", help="built-in sweep name (see `mjslew sweeps`) or a sweep TOML file (grid mode)")
    q.add_argument("--axis", required=True, metavar="KEY", help="the numeric axis to search along, e.g. compensator.alpha")
    q.add_argument("--tol", type=float, metavar="T", help="bracket width to stop at, in the axis's units "
                                                          "(default: 1%% of the axis's range)")
    q.add_argument("--out", required=True, help="folder for boundary.jsonl (rows; rerun to resume), boundary.md, "
                                                "boundary.json and boundary.png")
    q.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override on every point (TOML literal, repeatable), e.g. --set mujoco.links=16")
    q.add_argument("--workers", type=int, help="worker processes (default: cores; 0: in this process)")
    q.add_argument("--scheduler", metavar="ADDR", help="fly the bracket ends on a Dask scheduler (tcp://HOST:PORT)")
    q.add_argument("--dask-local", type=int, metavar="N", help="fly the bracket ends on a Dask LocalCluster of N workers")
    q.add_argument("--no-fly", action="store_true", help="predictions only, no confirming flights")
    q.add_argument("--force", action="store_true", help="lift the soft resource limits of the flights")
    q.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    q.set_defaults(func=cmd_boundary)
    return q
