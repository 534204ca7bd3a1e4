"""``mjslew converge``: fly the truth plant at a ladder of resolutions, extrapolate every metric."""

from __future__ import annotations

import sys

from mjslew.cli.common import UserError, add_force, add_scenario_args, command_line, load


def _levels(text: str) -> tuple:
    """``"16,32,64"`` -> (16, 32, 64); one line naming the option on anything else."""
    try:
        Ns = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--levels {text!r}: expected ascending integers, e.g. 16,32,64") from None
    if len(Ns) < 2 or any(b <= a for a, b in zip(Ns, Ns[1:])) or Ns[0] < 1:
        raise UserError(f"--levels {text!r}: needs at least two strictly ascending positive integers")
    return Ns


def cmd_converge(args):
    """Fly ``args.scenario`` at each resolution, print the table, write ``--out`` (``mjslew converge``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``plant`` (``"mujoco"``: links, ``"fe"``: elements), ``levels``
        (comma list or None: :data:`mjslew.analysis.convergence.DEFAULT_LADDER`), ``out``
        (optional folder: converge.md, converge.json, convergence.png, written whole),
        ``json``, ``quiet``, ``force``.

    Returns
    -------
    int
        0; a level that fails numerically is a row of the report (its time stated).
    """
    import json
    from mjslew import scenario as scn
    from mjslew.analysis import convergence as cv
    from mjslew.io import output_dir, to_jsonable, write_json
    s = load(args)
    plant = args.plant
    key = cv.RESOLUTION_KEYS[plant]
    Ns = _levels(args.levels) if args.levels else cv.DEFAULT_LADDER[plant]
    for N in Ns:                                 # every level validated before the first flight
        scn.load(s.to_dict(), [f"{key}={N}"])
    section, field = key.split(".")
    default_N = getattr(getattr(s, section, None), field, None)
    if plant == "fe":
        from mjslew.plants import fe                         # one line if the extra is missing
        default_N = fe.resolved_elements(s)                  # the automatic rule when fe.elements = 0
    if not args.quiet:
        print(f"{s.name}: {plant} at {key} = {', '.join(map(str, Ns))} (default {default_N})", file=sys.stderr)

    def progress(i, n, N, lv):
        if args.quiet:
            return
        what = f"failed: {lv.failure}" if lv.failure else \
            f"tip at t_f {lv.metrics.get('tip_at_tf_ft', float('nan')):.5g} ft"
        print(f"  [{i + 1}/{n}] {key} = {N}: {what} ({lv.wall_s:.1f} s wall)", file=sys.stderr, flush=True)

    def work():
        levels = cv.ladder(s, plant, Ns, force=args.force, progress=progress)
        return cv.table(levels, default_N=default_N, plant=plant)

    if args.out:
        with output_dir(args.out, command=command_line(args), quiet=args.quiet) as tmp:
            tb = work()
            md = cv.markdown(tb, scenario=s.name, plant=plant, default_N=default_N)
            (tmp / "converge.md").write_text(md)
            write_json(tmp / "converge.json", {"scenario": s.name, "plant": plant, "key": key,
                                               "default": default_N, **tb})
            cv.plot(tb, tmp / "convergence.png", scenario=s.name, plant=plant)
    else:
        tb = work()
        md = cv.markdown(tb, scenario=s.name, plant=plant, default_N=default_N)
    if args.json:
        print(json.dumps(to_jsonable({"scenario": s.name, "plant": plant, "key": key,
                                      "default": default_N, **tb})))
    elif not args.quiet:
        print(md, end="")
        if args.out:
            print(f"wrote {args.out}/converge.md, converge.json, convergence.png")
    return 0


def add_parser(sub):
    """Add ``converge`` to an argparse subparsers object."""
    q = sub.add_parser("converge", help="refine the truth plant (links / elements), extrapolate every "
                                        "metric, state each one's error at the default resolution")
    add_scenario_args(q)
    q.add_argument("--plant", choices=("mujoco", "fe"), default="mujoco",
                   help="mujoco: refine mujoco.links; fe: refine fe.elements (default: mujoco)")
    q.add_argument("--levels", "--links", "--elements", dest="levels", metavar="N,N,...",
                   help="ascending resolutions (default: mujoco 16,32,64,128; fe 8,16,32,64)")
    q.add_argument("--out", help="folder for converge.md, converge.json and convergence.png")
    q.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    add_force(q)
    q.set_defaults(func=cmd_converge)
    return q
