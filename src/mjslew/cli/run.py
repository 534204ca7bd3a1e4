"""``mjslew run``: one scenario on one, two or all three plants, outputs in one folder, ``--require``."""

from __future__ import annotations

import sys
import time

from mjslew.analysis.outputs import write_run_outputs
from mjslew.cli.common import add_force, add_scenario_args, command_line, load, run_or_fail

def cmd_run(args):
    """Fly a scenario on one or more plants and write one run folder (``mjslew run``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``plant`` (``"linear"``, ``"mujoco"``, ``"fe"``, ``"both"`` = linear and
        MuJoCo, or ``"all"``), ``out``
        (trajectories, summary.json and plots, written whole or not at all), ``require``
        (None or a list of checks on the summary), ``quiet``, ``force``.

    Returns
    -------
    int
        1 if a ``--require`` check fails, else 0.  A malformed check or an unknown summary
        key is an error raised before anything is written.
    """
    from mjslew import require
    from mjslew import run as runmod
    from mjslew.io import output_dir
    reqs = [require.parse(r) for r in (args.require or [])]      # malformed: exit 2 before any work
    s = load(args)
    plants = {"both": runmod.DEFAULT_PLANTS, "all": runmod.PLANTS}.get(args.plant, (args.plant,))
    t0 = time.perf_counter()
    with output_dir(args.out, command=command_line(args), quiet=args.quiet) as tmp:
        res = run_or_fail(runmod.run, s, plants, quiet=args.quiet, force=args.force)
        for r in reqs:
            r.lookup(res.summary)                 # an unknown key: exit 2, nothing written
        write_run_outputs(res, tmp)
    if not args.quiet:
        _print_summary(res.summary, total_wall=time.perf_counter() - t0)
        print(f"wrote {args.out}/summary.json, trajectories and plots")
    failed = require.evaluate(reqs, res.summary)
    for line in failed:
        print(line, file=sys.stderr)
    if reqs and not args.quiet and not failed:
        print(f"all {len(reqs)} requirement(s) hold")
    return 1 if failed else 0


def _print_summary(sm, total_wall=None):
    from mjslew.units import m_to_ft
    for name in ("linear", "mujoco", "fe"):
        if name in sm:
            m = sm[name]
            extra = f", {m['steps_per_s']:.0f} steps/s ({m['real_time_factor']:.1f}x real time)" \
                if "steps_per_s" in m else ""
            print(f"{name:>7}: max |tip| {m['max_abs_tip_ft']:.4g} ft, tip at t_f {m['tip_at_tf_ft']:.4g} ft, "
                  f"residual RMS {m_to_ft(m['residual_tip_rms_m']):.3g} ft, simulation wall {m['wall_s']:.2f} s"
                  f"{extra}")
    for key, label in (("tip_nrmse", "MuJoCo vs linear"), ("fe_tip_nrmse", "FE vs linear"),
                       ("fe_mujoco_tip_nrmse", "FE vs MuJoCo")):
        if key in sm:
            print(f"tip NRMSE ({label}): {100 * sm[key]:.3f} %")
    if total_wall is not None:
        d = sm.get("design", {}).get("design_wall_s")
        print(f"total wall {total_wall:.2f} s (model build, " + (f"design {d:.2f} s, " if d else "")
              + "compilation, simulation, output)")


def add_parser(sub):
    """Add ``run`` to an argparse subparsers object."""
    q = sub.add_parser("run", help="simulate a scenario on the linear model and/or MuJoCo")
    add_scenario_args(q)
    q.add_argument("--plant", choices=("linear", "mujoco", "fe", "both", "all"), default="both",
                   help="which plant(s) to fly: both = linear and MuJoCo, all = linear, MuJoCo and the "
                        "Exudyn FE beam (fe needs pip install 'mjslew[fe]') (default: both)")
    q.add_argument("--out", required=True,
                   help="output directory: new, empty, or an earlier run's (replaced whole)")
    q.add_argument("--quiet", action="store_true", help="no progress or summary output")
    q.add_argument("--require", action="append", metavar="EXPR",
                   help='a check on the summary, e.g. "mujoco.tip_at_tf_ft < 0.03" (repeatable; '
                        "exit 1 if one fails)")
    add_force(q)
    q.set_defaults(func=cmd_run)
    return q
