"""``mjslew run``: one scenario on one, two or all three plants, outputs in one folder, ``--require``."""

from __future__ import annotations

import sys
import time

from mjslew.analysis.outputs import write_run_outputs
from mjslew.cli.common import add_force, add_scenario_args, command_line, load, run_or_fail

# maneuver kinds of mjslew's own without a single switch time t_1 (no tip_at_t1 / tip_at_th keys)
_NO_T1_KINDS = ("zv", "zvd", "ei", "time-optimal", "time-optimal-robust", "smooth")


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
        1 if a ``--require`` check fails, else 0.  A malformed check or a key the summary
        will not have is refused before the simulation (exit 2, nothing written).

    Raises
    ------
    SimulationError
        A plant failed numerically (exit 3): the folder holds the plants that finished, the
        trajectory of the failed one up to the failure and ``summary["failures"]``.
    UserCodeError
        The user's controller failed (exit 5): the folder holds the plants that finished
        before it (nothing when it failed before any flight).
    """
    from mjslew import require
    from mjslew import run as runmod
    from mjslew.errors import SimulationError, UserCodeError
    from mjslew.io import output_dir
    reqs = [require.parse(r) for r in (args.require or [])]      # malformed: exit 2 before any work
    s = load(args)
    plants = {"both": runmod.DEFAULT_PLANTS, "all": runmod.PLANTS}.get(args.plant, (args.plant,))
    if reqs:
        _check_requirements(reqs, s, plants)                     # an unknown key: exit 2 before any work
    t0 = time.perf_counter()
    err = None
    with output_dir(args.out, command=command_line(args), quiet=args.quiet) as tmp:
        try:
            res = runmod.run(s, plants, quiet=args.quiet, force=args.force, failures="record")
        except (SimulationError, UserCodeError) as e:
            r = getattr(e, "result", None)
            if r is None or not (r.trajectories or r.partial):  # nothing flown yet: nothing to keep
                raise
            res, err = r, e
        if err is None and res.failures:
            err = next(iter(res.failures.values()))
            if not (res.trajectories or res.partial):      # nothing flown to keep: nothing written
                raise _failure_line(err, res, None)
        if err is None:
            for r in reqs:
                r.lookup(res.summary)             # a key the controller's summary lacks: exit 2, nothing written
        write_run_outputs(res, tmp)
    if err is not None:
        raise _failure_line(err, res, args.out)
    if not args.quiet:
        _warn_validity(res.summary)
        _print_summary(res.summary, total_wall=time.perf_counter() - t0)
        print(f"wrote {args.out}/summary.json, trajectories and plots")
    failed = require.evaluate(reqs, res.summary)
    for line in failed:
        print(line, file=sys.stderr)
    if reqs and not args.quiet and not failed:
        print(f"all {len(reqs)} requirement(s) hold")
    return 1 if failed else 0


def _check_requirements(reqs, s, plants) -> None:
    """Refuse a ``--require`` whose key this run's summary will not have, before it runs."""
    from mjslew import require
    from mjslew.analysis.compare import summary_skeleton
    closed = s.controller is not None
    sk = summary_skeleton(plants, n_actuators=len(s.actuators.positions),
                          t1=s.maneuver.kind not in _NO_T1_KINDS, estimates=closed, L=s.length)
    if s.is_vehicle:                                  # every appendage's tip keys (run.py adds them)
        names = [a.name for a in s.vehicle.appendages]
        for p in plants:
            for a in names:
                for k in (f"max_abs_tip_{a}", f"residual_tip_{a}_rms"):
                    sk[p][k + "_m"] = sk[p][k + "_ft"] = 0.0
        if "linear" in plants and "mujoco" in plants:
            for a in names:
                sk[f"tip_{a}_nrmse"] = 0.0
    require.check_keys(reqs, sk, deferred=("design", "controller") if closed else ())


def _failure_line(err, res, out):
    """The one-line error of a run that failed part-way, saying what was written to ``out``."""
    from mjslew.errors import SimulationError, UserCodeError
    kept = ", ".join(sorted(res.trajectories)) or "no plant"
    part = ", ".join(f"{p} up to t = {tr.t[-1]:.4g} s" for p, tr in sorted((res.partial or {}).items()))
    wrote = f"wrote {out}: finished {kept}" + (f"; partial {part}" if part else "") if out is not None \
        else "nothing written"
    if isinstance(err, UserCodeError):
        e = UserCodeError(err.owner, err.method, f"{err.what} ({wrote})", plant=err.plant, t=err.t)
        return e
    plant = next((p for p, f in (res.failures or {}).items() if f is err), "")
    others = [f"{p} at t = {f.t:.4f} s" for p, f in (res.failures or {}).items() if f is not err]
    also = f" (also failed: {', '.join(others)})" if others else ""
    e = SimulationError(f"simulation failed on {plant}: {err.what}", err.t)
    e.args = (f"{e}{also}; {wrote}",)
    return e


def _warn_validity(sm) -> None:
    """One stderr line when the linear model's tip leaves its small-deflection validity."""
    if sm.get("linear_valid") is False:
        print(f"mjslew: warning: the linear model's peak |tip| is {sm['linear_tip_max_over_L']:.3g} L, beyond its "
              f"small-deflection validity ({sm['linear_valid_limit_over_L']:g} L; summary linear_valid = false): "
              "geometric nonlinearity is not in it (docs/paper.md, validity map)", file=sys.stderr)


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
    q = sub.add_parser("run", help="simulate a scenario on the linear model and/or MuJoCo",
                       epilog="exit codes: 0 ok, 1 a --require failed, 2 bad input (nothing written), "
                              "3 a flight failed numerically (the plants that finished and the trajectory "
                              "up to the failure are written), 4 an output could not be written, 5 your "
                              "controller failed (what finished before it is written)")
    add_scenario_args(q)
    q.add_argument("--plant", choices=("linear", "mujoco", "fe", "both", "all"), default="both",
                   help="which plant(s) to fly: both = linear and MuJoCo, all = linear, MuJoCo and the "
                        "Exudyn FE beam (fe needs pip install 'mjslew[fe]') (default: both)")
    q.add_argument("--out", required=True,
                   help="output directory: new, empty, or an earlier run's (replaced whole)")
    q.add_argument("--quiet", action="store_true", help="no progress or summary output")
    q.add_argument("--require", action="append", metavar="EXPR",
                   help='a check on the summary, e.g. "mujoco.residual_tip_rms_ft < 0.03" (repeatable; '
                        "every length metric in _m and _ft; the key is checked before the run; exit 1 if "
                        "one fails)")
    add_force(q)
    q.set_defaults(func=cmd_run)
    return q
