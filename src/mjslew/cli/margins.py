"""``mjslew margins``: gain, phase, delay and disk margins of the sampled loop on three plants."""

from __future__ import annotations

import sys

from mjslew.cli.common import UserError, add_scenario_args, command_line, load


def _times(text: str) -> tuple:
    """``"post,t1,2.5"`` -> ("post", "t1", "2.5"); one line naming the option on anything else."""
    out = []
    for x in (v.strip() for v in text.split(",")):
        if x in ("post", "t0", "t1"):
            out.append(x)
            continue
        try:
            v = float(x)
        except ValueError:
            raise UserError(f"--times {text!r}: {x!r} is not post, t0, t1 or a time in s") from None
        if not v >= 0.0:
            raise UserError(f"--times {text!r}: {x!r} must be a time >= 0 s")
        out.append(x)
    if not out:
        raise UserError(f"--times {text!r}: give at least one of post, t0, t1 or a time in s")
    return tuple(dict.fromkeys(out))


def cmd_margins(args):
    """Margins of ``args.scenario``'s loop on the design model, the linear plant and MuJoCo.

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``out`` (folder: margins.md, margins.json, sigma.png,
        nyquist.png, written whole), ``times`` (comma list of post, t0, t1 or times [s];
        default post,t0,t1), ``json``, ``quiet``.

    Returns
    -------
    int
        0 (an unstable loop is a finding, reported in the table).
    """
    import json
    from mjslew import maneuvers
    from mjslew.analysis import margins as mg
    from mjslew.io import output_dir, to_jsonable, write_json
    s = load(args)
    times = _times(args.times) if args.times else ("post", "t0", "t1")
    if s.controller is None:
        raise UserError(f"scenario {s.name!r}: open loop (no [controller]); margins need a closed loop")
    from mjslew.analysis.spillover import _one_beam_only
    _one_beam_only(s, "margins")                     # before any work or output
    man = maneuvers.from_scenario(s)
    end = man.tf + s.maneuver.post_s
    for x in times:
        if x not in ("post", "t0", "t1") and float(x) > end:
            raise UserError(f"--times: {x} s is after the run's end ({end:.4g} s)")
        if x == "t1" and getattr(man, "t1", None) is None:
            raise UserError("--times t1: this maneuver has no switch t_1; use post, t0 or a time in s")

    def work():
        if not args.quiet:
            print(f"{s.name}: loops at {', '.join(times)} on {', '.join(mg.PLANTS)}", file=sys.stderr)
        ls = mg.scenario_loops(s, times=times)
        res = {}
        for k, lp in ls.loops.items():
            res[k] = mg.loop_margins(lp)
            if not args.quiet:
                m = res[k]
                what = "unstable" if not m.stable else f"delay margin {m.input_all.delay_steps:.3g} steps"
                print(f"  {k[0]} {k[1]}: radius {m.radius:.8f}, {what} ({m.wall_s:.1f} s)", file=sys.stderr)
        return ls, res

    tkey = "post" if "post" in times else None
    if args.out:
        with output_dir(args.out, command=command_line(args), quiet=args.quiet) as tmp:
            ls, res = work()
            tkey = tkey or next(iter(ls.times))
            md = mg.markdown(ls, res)
            (tmp / "margins.md").write_text(md)
            write_json(tmp / "margins.json", _clean(to_jsonable(mg.to_json(ls, res))))
            mg.sigma_plot(res, tmp / "sigma.png", time_key=tkey, title=f"{s.name}: loop at the plant input, {tkey}")
            mg.nyquist_plot(res, tmp / "nyquist.png", time_key=tkey,
                            title=f"{s.name}: limiting input channel, {tkey}")
    else:
        ls, res = work()
        md = mg.markdown(ls, res)
    if args.json:
        print(json.dumps(_clean(to_jsonable(mg.to_json(ls, res)))))
    elif not args.quiet:
        print(md, end="")
        if args.out:
            print(f"wrote {args.out}/margins.md, margins.json, sigma.png, nyquist.png")
    return 0


def _clean(x):
    """NaN and inf as None / "inf" strings (JSON has neither)."""
    import math
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def add_parser(sub):
    """Add ``margins`` to an argparse subparsers object."""
    q = sub.add_parser("margins", help="gain, phase, delay and disk margins of the sampled loop on the design "
                                       "model, the linear plant and the linearised MuJoCo chain")
    add_scenario_args(q)
    q.add_argument("--out", help="folder for margins.md, margins.json, sigma.png and nyquist.png")
    q.add_argument("--times", metavar="T,T,...",
                   help="loops at post (after t_f), t0 (t_0+), t1 (the switch) or times in s (default: post,t0,t1)")
    q.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    q.set_defaults(func=cmd_margins)
    return q
