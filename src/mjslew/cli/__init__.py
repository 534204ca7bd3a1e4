"""Command-line interface: thin wrappers over the package (``mjslew --help``)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

import numpy as np

from mjslew import scenario as scn
from mjslew.io import to_jsonable, write_text

__all__ = ["main"]


class UserError(Exception):
    """A mistake in what the user asked for: reported in one line, exit code 2."""


def _load(args) -> scn.Scenario:
    return scn.load(args.scenario, args.set or [])


def _add_scenario_args(p):
    p.add_argument("scenario", help="built-in scenario name (see `mjslew scenarios`) or path to a TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario value, TOML literal (repeatable), e.g. --set beam.EI=300")


# ----------------------------------------------------------------------------------------
def cmd_scenarios(args):
    for name in scn.builtin_names():
        s = scn.load(name)
        print(f"{name:16s} {s.description}")


def cmd_show(args):
    sys.stdout.write(_load(args).to_toml())


def modes_report(s: scn.Scenario, links: int | None = None) -> dict:
    from mjslew.model import beam
    from mjslew.model import mjcf
    hb = beam.HubBeam.from_scenario(s)
    ms = beam.modes(hb, s.model.n_modes, s.model.n_elements)
    ch = mjcf.build(s, links=links)
    M, I, _ = mjcf.rigid_properties(ch.model)
    N = s.model.n_modes
    return {
        "scenario": s.name,
        "paper_hz": list(s.reference.frequencies_hz),
        "continuum_hz": ms.hz.tolist(),
        "mujoco_hz": ch.frequencies_hz[:N].tolist(),
        "links": ch.links,
        "rule": ch.rule,
        "timestep_s": ch.timestep,
        "stiffest_chain_mode_hz": float(ch.frequencies_hz.max()),
        "slope_mac": mjcf.slope_mac(ch, ms).tolist(),
        "total_mass_kg": M,
        "inertia_cm_kg_m2": I,
        "scenario_total_mass_kg": s.total_mass,
        "scenario_inertia_cm_kg_m2": s.inertia_cm,
    }


def cmd_modes(args):
    extra = [] if args.links is None else [f"mujoco.links={args.links}"]
    s = scn.load(args.scenario, (args.set or []) + extra)          # --links is validated like the key
    rep = modes_report(s)
    if args.json:
        print(json.dumps(to_jsonable(rep)))
        return
    paper = rep["paper_hz"]
    print(f"{s.name}: elastic modes, {rep['links']}-link chain ({rep['rule']} rule), "
          f"dt = {rep['timestep_s']:.3g} s, stiffest chain mode {rep['stiffest_chain_mode_hz']:.0f} Hz")
    hdr = f"{'mode':>4} {'paper Hz':>9} {'continuum Hz':>13} {'MuJoCo Hz':>10} {'chain err %':>11} {'paper err %':>11} {'slope MAC':>9}"
    print(hdr)
    for k, (c, m, mac) in enumerate(zip(rep["continuum_hz"], rep["mujoco_hz"], rep["slope_mac"])):
        p = paper[k] if k < len(paper) else float("nan")
        print(f"{k + 1:>4} {p:>9.3f} {c:>13.5f} {m:>10.5f} {100 * (m / c - 1):>11.4f} "
              f"{100 * (c / p - 1):>11.3f} {mac:>9.5f}")
    print(f"total mass {rep['total_mass_kg']:.6f} kg (scenario {rep['scenario_total_mass_kg']:.6f}), "
          f"inertia about mass centre {rep['inertia_cm_kg_m2']:.6f} kg m^2 (scenario {rep['scenario_inertia_cm_kg_m2']:.6f})")


def cmd_model(args):
    import os
    from pathlib import Path

    from mjslew.model import mjcf
    from mjslew.io import output_file
    s = _load(args)
    if args.scene is not None and Path(args.scene).resolve() == Path(args.output).resolve():
        raise UserError(f"--scene {args.scene!r}: must differ from -o")
    # both paths are checked and locked before either file is written
    with output_file(args.output, "-o") as tmp_model:
        if args.scene:
            with output_file(args.scene, "--scene") as tmp_scene:
                ch = mjcf.build(s)
                rel = os.path.relpath(Path(args.output).resolve(), Path(args.scene).resolve().parent)
                tmp_scene.write_text(mjcf.scene_xml(rel))
                tmp_model.write_text(mjcf.to_xml(ch))
        else:
            tmp_model.write_text(mjcf.to_xml(mjcf.build(s)))
    print(f"wrote {args.output}" + (f" and {args.scene}" if args.scene else ""))


def _command_line(args) -> str:
    return "mjslew " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("mjslew") \
        else f"mjslew {args.command}"


def cmd_run(args):
    from mjslew import require
    from mjslew import run as runmod
    from mjslew.io import output_dir
    reqs = [require.parse(r) for r in (args.require or [])]      # malformed: exit 2 before any work
    s = _load(args)
    plants = runmod.PLANTS if args.plant == "both" else (args.plant,)
    t0 = time.perf_counter()
    with output_dir(args.out, command=_command_line(args), quiet=args.quiet) as tmp:
        res = _run_or_fail(runmod.run, s, plants, quiet=args.quiet, force=args.force)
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


def _run_or_fail(fn, *a, **k):
    from mjslew.plants.common import SimulationError
    try:
        return fn(*a, **k)
    except SimulationError as e:
        raise UserError(f"simulation failed: {e}") from None


def write_run_outputs(res, out):
    """Trajectories, summary.json and PNG plots of a run; every file written atomically."""
    from mjslew.analysis import plots
    from mjslew.io import write_json
    from mjslew.maneuvers import BangBang
    out.mkdir(parents=True, exist_ok=True)
    man = BangBang.from_scenario(res.scenario)
    for name, tr in res.trajectories.items():
        tr.save(out / f"trajectory_{name}.npz")
        _fault_injection("write")
    title = f"{res.scenario.name}: {res.scenario.maneuver.angle_deg:g} deg slew, c = {man.c:.3g} rad/s^2"
    plots.save(plots.tip_plot(res.trajectories, t1=man.t1, tf=man.tf, title=title), out / "tip.png")
    plots.save(plots.hub_plot(res.trajectories, t1=man.t1, tf=man.tf, title=title), out / "hub.png")
    write_json(out / "summary.json", {"scenario": res.scenario.name, "t1_s": man.t1, "tf_s": man.tf,
                                      **res.summary})


def _fault_injection(where: str) -> None:
    """Test hook: ``MJSLEW_FAULT=kill@write`` (or ``term@write``) kills this process here."""
    import os
    spec = os.environ.get("MJSLEW_FAULT", "")
    if spec in (f"kill@{where}", f"term@{where}"):
        os.kill(os.getpid(), signal.SIGKILL if spec.startswith("kill") else signal.SIGTERM)


def _print_summary(sm, total_wall=None):
    from mjslew.units import m_to_ft
    for name in ("linear", "mujoco"):
        if name in sm:
            m = sm[name]
            extra = f", {m['steps_per_s']:.0f} steps/s ({m['real_time_factor']:.1f}x real time)" \
                if "steps_per_s" in m else ""
            print(f"{name:>7}: max |tip| {m['max_abs_tip_ft']:.4g} ft, tip at t_f {m['tip_at_tf_ft']:.4g} ft, "
                  f"residual RMS {m_to_ft(m['residual_tip_rms_m']):.3g} ft, simulation wall {m['wall_s']:.2f} s"
                  f"{extra}")
    if "tip_nrmse" in sm:
        print(f"tip NRMSE (MuJoCo vs linear): {100 * sm['tip_nrmse']:.3f} %")
    if total_wall is not None:
        d = sm.get("design", {}).get("design_wall_s")
        print(f"total wall {total_wall:.2f} s (model build, " + (f"design {d:.2f} s, " if d else "")
              + "compilation, simulation, output)")


def cmd_render(args):
    import math

    from mjslew.analysis.render import ensure_gl_backend
    if not (math.isfinite(args.fps) and 0 < args.fps <= 240):
        raise UserError(f"--fps {args.fps}: must lie in (0, 240]")
    for key, v in (("--width", args.width), ("--height", args.height)):
        if v < 16 or v > 4096 or v % 2:
            raise UserError(f"{key} {v}: must be an even number of pixels in 16..4096")
    if not (math.isfinite(args.magnify) and 0 < args.magnify <= 1e4):
        raise UserError(f"--magnify {args.magnify}: must be a finite number in (0, 1e4]")
    if not str(args.out).endswith(".mp4"):
        raise UserError(f"--out {args.out!r}: must end in .mp4")
    ensure_gl_backend()
    s = _load(args)
    from mjslew import run as runmod
    from mjslew.io import output_file
    from mjslew.analysis.render import check_gl, render_run, write_frames
    check_gl(args.width, args.height)               # fail on the GL backend before simulating
    with output_file(args.out) as tmp:
        res = _run_or_fail(runmod.run, s, ("mujoco",), quiet=args.quiet, keep_qpos=True, force=args.force)
        frames = render_run(res.chain, res.trajectories["mujoco"], res.qpos, fps=args.fps,
                            width=args.width, height=args.height, magnify=args.magnify, quiet=args.quiet)
        n = write_frames(frames, tmp, fps=args.fps)
    if not args.quiet:
        print(f"wrote {args.out}: {n} frames, {args.width}x{args.height} at {args.fps:g} fps")


def cmd_validity(args):
    import math

    from mjslew.analysis import plots
    from mjslew import run as runmod
    from mjslew.io import output_dir, write_json
    s = _load(args)
    try:
        cs = [float(x) for x in args.c.split(",")]
    except ValueError:
        raise UserError(f"--c {args.c!r}: must be comma-separated numbers") from None
    if not cs or any(not (c > 0 and math.isfinite(c)) for c in cs):
        raise UserError(f"--c {args.c!r}: every value must be a finite number > 0")
    scs = [scn.load(args.scenario, (args.set or []) + [f"maneuver.c={c}"]) for c in cs]
    with output_dir(args.out, command=_command_line(args), quiet=args.quiet) as tmp:
        rows = []
        for c, sc in zip(cs, scs):
            res = _run_or_fail(runmod.run, sc, quiet=True, force=args.force)
            sm = res.summary
            rows.append({"c": c, "tf_s": sc.maneuver.duration, "tip_nrmse": sm["tip_nrmse"],
                         "linear_max_abs_tip_m": sm["linear"]["max_abs_tip_m"],
                         "mujoco_max_abs_tip_m": sm["mujoco"]["max_abs_tip_m"],
                         "peak_over_L": sm["mujoco"]["max_abs_tip_m"] / sc.beam.length})
            if not args.quiet:
                r = rows[-1]
                print(f"c = {c:<7g} t_f = {r['tf_s']:6.2f} s  tip NRMSE {100 * r['tip_nrmse']:7.3f} %  "
                      f"peak/L MuJoCo {r['peak_over_L']:.4f}, linear {r['linear_max_abs_tip_m'] / sc.beam.length:.4f}",
                      flush=True)
        write_json(tmp / "validity.json", {"scenario": s.name, "rows": rows})
        plots.save(plots.validity_plot(rows, L=s.beam.length), tmp / "validity.png")
    if not args.quiet:
        print(f"wrote {args.out}/validity.json and validity.png")


def cmd_figures(args):
    from mjslew.io import output_dir
    from mjslew.analysis.reproduce import reproduce
    with output_dir(args.out, command=_command_line(args), quiet=args.quiet) as tmp:
        reproduce(tmp, quiet=args.quiet, alternatives=not args.no_alternatives,
                  alpha_search=not args.no_search, label=args.out)


def _add_force(q):
    q.add_argument("--force", action="store_true",
                   help="run even when the estimated steps, gain-schedule points or wall time exceed "
                        "the limits (memory stays capped at 80%% of this machine's)")


# ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from mjslew import __version__
    p = argparse.ArgumentParser(prog="mjslew", description=__doc__)
    p.add_argument("--version", action="version", version=f"mjslew {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    q = sub.add_parser("scenarios", help="list the built-in scenarios")
    q.set_defaults(func=cmd_scenarios)

    q = sub.add_parser("show", help="print a scenario as resolved TOML")
    _add_scenario_args(q)
    q.set_defaults(func=cmd_show)

    q = sub.add_parser("modes", help="elastic frequencies: paper, continuum FEM, MuJoCo chain")
    _add_scenario_args(q)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.add_argument("--links", type=int, default=None, help="override mujoco.links")
    q.set_defaults(func=cmd_modes)

    q = sub.add_parser("model", help="write the generated MJCF of a scenario")
    _add_scenario_args(q)
    q.add_argument("-o", "--output", required=True, help="output .xml")
    q.add_argument("--scene", default=None, help="also write a scene .xml (lights, camera) including it")
    q.set_defaults(func=cmd_model)

    q = sub.add_parser("run", help="simulate a scenario on the linear model and/or MuJoCo")
    _add_scenario_args(q)
    q.add_argument("--plant", choices=("linear", "mujoco", "both"), default="both",
                   help="which plant(s) to fly (default: both)")
    q.add_argument("--out", required=True,
                   help="output directory: new, empty, or an earlier run's (replaced whole)")
    q.add_argument("--quiet", action="store_true", help="no progress or summary output")
    q.add_argument("--require", action="append", metavar="EXPR",
                   help='a check on the summary, e.g. "mujoco.tip_at_tf_ft < 0.03" (repeatable; '
                        "exit 1 if one fails)")
    _add_force(q)
    q.set_defaults(func=cmd_run)

    q = sub.add_parser("render", help="offscreen H.264 video of the MuJoCo run")
    _add_scenario_args(q)
    q.add_argument("--out", required=True, help="output .mp4")
    q.add_argument("--fps", type=float, default=30.0)
    q.add_argument("--width", type=int, default=640)
    q.add_argument("--height", type=int, default=480)
    q.add_argument("--magnify", type=float, default=1.0, help="render-only magnification of the deflection")
    q.add_argument("--quiet", action="store_true")
    _add_force(q)
    q.set_defaults(func=cmd_render)

    q = sub.add_parser("validity", help="linear-model validity map: tip NRMSE and peak/L against c")
    _add_scenario_args(q)
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument("--c", default="0.005,0.01,0.02,0.05,0.1,0.2,0.5",
                   help="comma-separated hub accelerations [rad/s^2]")
    q.add_argument("--quiet", action="store_true")
    _add_force(q)
    q.set_defaults(func=cmd_validity)

    q = sub.add_parser("figures", help="reproduce the paper's Figs. 2-8 on both plants and write claims.md")
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument("--no-alternatives", action="store_true", help="skip the table of alternative choices")
    q.add_argument("--no-search", action="store_true", help="skip the supremum-time-constant alpha searches")
    q.add_argument("--quiet", action="store_true")
    q.set_defaults(func=cmd_figures)

    from mjslew.cli import design as design_cli
    design_cli.add_parser(sub)
    return p


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so output folders are cleaned up like on Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    """Entry point of the ``mjslew`` command; returns the exit code (2: user error)."""
    from mjslew.io import OutputError
    from mjslew.analysis.render import GLError
    import warnings
    parser = build_parser()
    args = parser.parse_args(argv)
    prev = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:                   # not the main thread (embedded use): leave it alone
        prev = None
    try:
        with warnings.catch_warnings():
            # numpy's overflow/invalid-value warnings are multi-line noise here: numerical
            # failure is detected by the simulators' own checks, reported in one line with its time
            warnings.simplefilter("ignore", RuntimeWarning)
            rc = args.func(args)
        sys.stdout.flush()
    except (scn.ScenarioError, UserError, OutputError, GLError) as e:
        print(f"mjslew: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjslew: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("mjslew: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:
        # the reader went away (`mjslew scenarios | head -1`): stop quietly, like a C tool on SIGPIPE
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    finally:
        if prev is not None:
            signal.signal(signal.SIGTERM, prev)
    return rc or 0

