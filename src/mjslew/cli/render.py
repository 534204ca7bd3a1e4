"""``mjslew render``: offscreen H.264 video of a run (MuJoCo beam, linear ghost, live tip plot).

A vehicle (``[[appendages]]``) is drawn whole: every appendage's chain and tip body, the
linear model's ghost of each, and every appendage's tip in the HUD and the plot; ``--magnify
auto`` looks at the largest tip relative to its own appendage's length.

One scenario: ``mjslew render SCENARIO [--set K=V] --out F.mp4``.  Two side by side:
``mjslew render --compare A B --out F.mp4`` where A and B are each one shell word,
``"NAME_OR_TOML [KEY=VALUE ...]"`` (whitespace-separated overrides of that side only, shell
quoting inside for values with spaces); ``--set`` applies to both sides, and a side's own
overrides win over it.  For example::

    mjslew render --compare paper-fig2 "paper-fig2 maneuver.kind=zvd" --out shaped.mp4

Before anything is simulated the render is estimated (frames = floor(duration x fps) + 1, raw
bytes, wall time) and refused with that estimate above 108000 frames, one hour of estimated
rendering, or a video that cannot fit in the free disk space (``--force`` lifts these).  The
video is written to a temporary, checked (ffmpeg's status, read back, frame count) and only
then renamed over ``--out``: a failed write (exit code 4) keeps the previous video.
"""

from __future__ import annotations

from mjslew.errors import MjslewError
from mjslew.cli.common import UserError, run_or_fail

COMPARE_SYNTAX = "NAME_OR_TOML [KEY=VALUE ...] in one quoted word"


def parse_magnify(text: str):
    """``--magnify``: ``"auto"`` or a factor in (0, 1e4]; returns "auto" or the float."""
    import math
    t = str(text).strip()
    if t.lower() == "auto":
        return "auto"
    try:
        v = float(t)
    except ValueError:
        v = None
    if v is None or not (math.isfinite(v) and 0 < v <= 1e4):
        raise UserError(f"--magnify {text}: must be 'auto' or a finite number in (0, 1e4]")
    return v


def parse_compare(text: str) -> tuple[str, list[str]]:
    """One ``--compare`` side ``"NAME_OR_TOML [KEY=VALUE ...]"`` -> (source, overrides)."""
    import shlex
    try:
        words = shlex.split(text)
    except ValueError as e:
        raise UserError(f"--compare {text!r}: {e} (expected {COMPARE_SYNTAX})") from None
    if not words:
        raise UserError(f"--compare {text!r}: empty; expected {COMPARE_SYNTAX}")
    src, rest = words[0], words[1:]
    if "=" in src:
        raise UserError(f"--compare {text!r}: starts with {src!r}, not a scenario name or TOML path "
                        f"(expected {COMPARE_SYNTAX})")
    for w in rest:
        key = w.split("=", 1)[0]
        if "=" not in w or not key.strip():
            raise UserError(f"--compare {text!r}: {w!r} is not KEY=VALUE (expected {COMPARE_SYNTAX})")
    return src, rest


def _label(name: str, s) -> str:
    ctl = s.controller.kind if s.controller is not None else "open loop"
    return f"{name}  [{s.maneuver.kind}, {ctl}]"


def _sides(args):
    """[(label, scenario, duration [s])] for the one scenario or the two --compare sides, all
    loaded and checked; the duration is the run's t_f + maneuver.post_s."""
    from mjslew import maneuvers, scenario as scn
    from mjslew.controllers import resolve as resolve_controller
    sets = list(args.set or [])
    if args.compare is None:
        if args.scenario is None:
            raise UserError("render: give a SCENARIO or --compare A B")
        items = [(args.scenario, args.scenario, [])]
    else:
        if args.scenario is not None:
            raise UserError(f"render: give either SCENARIO ({args.scenario!r}) or --compare A B, not both "
                            "(--set applies to both sides)")
        items = [(text, *parse_compare(text)) for text in args.compare]
    out = []
    for text, src, own in items:
        try:
            s = scn.load(src, sets + own)
            man = maneuvers.from_scenario(s)             # a maneuver that cannot be built fails here
            if s.controller is not None:
                resolve_controller(s.controller.kind)    # an unknown controller fails here
        except scn.ScenarioError as e:
            if args.compare is None:
                raise
            side = "A" if text == args.compare[0] else "B"
            blame = f" (with --set {' '.join(sets)})" if sets and not own else ""
            raise UserError(f"--compare {text!r} (side {side}){blame}: {e}") from None
        if args.fe and getattr(s, "is_vehicle", False):
            where = "" if args.compare is None else f"--compare {text!r}: "
            raise UserError(f"{where}--fe: the Exudyn plant flies the one-beam [beam] shorthand, not a vehicle "
                            "with [[appendages]]; render it without --fe")
        out.append((text, s, float(man.tf) + float(s.maneuver.post_s)))
    return out


def _fly(s, args):
    """Both plants of one scenario: (RunResult, linear trajectory or None, ghost or None)."""
    import sys
    from mjslew import run as runmod
    from mjslew.analysis.render import ghost_from_linear
    from mjslew.model import quasimodal
    plants = (("mujoco",) if args.no_ghost else ("linear", "mujoco")) + (("fe",) if args.fe else ())
    res = run_or_fail(runmod.run, s, plants, quiet=args.quiet, keep_qpos=True, force=args.force,
                      failures="record")
    if "fe" in (res.failures or {}):
        print(f"mjslew: warning: {s.name}: FE plant failed ({res.failures['fe']}); not drawn", file=sys.stderr)
    if "mujoco" in (res.failures or {}):
        e = res.failures["mujoco"]              # a numerical failure is exit 3, not bad input
        raise e if isinstance(e, MjslewError) else UserError(f"simulation failed: {e}")
    lin = res.trajectories.get("linear")
    if "linear" in (res.failures or {}):
        print(f"mjslew: warning: {s.name}: linear model failed ({res.failures['linear']}); "
              "no ghost", file=sys.stderr)
    ghost = None
    if lin is not None and getattr(s, "is_vehicle", False):       # one ghost per appendage
        from mjslew.analysis.render import ghost_from_vehicle
        from mjslew.plants import vehicle_quasimodal
        ghost = ghost_from_vehicle(lin, vehicle_quasimodal(s).modes)
    elif lin is not None:
        ghost = ghost_from_linear(lin, quasimodal.from_scenario(s).modes, s.hub.radius)
    return res, lin, ghost


def _peaks(s, res, lin):
    """(peak |tip| / L [-], peak |tip| [m]) of a run: the one beam's, or the largest over a
    vehicle's appendages (each relative to its own length L_a), both plants."""
    from mjslew.analysis.render import peak_tip
    mj = res.trajectories["mujoco"]
    if not getattr(s, "is_vehicle", False):
        p = peak_tip(mj, lin)
        return p / s.length, p
    import numpy as np
    ratio = peak = 0.0
    for app in s.vehicle.appendages:
        for tr in (mj, lin):
            w = None if tr is None else (tr.meta.get("tips_m") or {}).get(app.name)
            if w is not None and len(w):
                p = float(np.max(np.abs(w)))
                ratio, peak = max(ratio, p / app.length), max(peak, p)
    return ratio, peak


def _fe_of(res, s):
    """The FE trajectory and its drawable beam, or (None, None)."""
    from mjslew.analysis.render import ghost_from_fe
    tr = res.trajectories.get("fe")
    return (None, None) if tr is None else (tr, ghost_from_fe(tr, s.hub.radius))


def cmd_render(args):
    """Fly the scenario(s) on both plants and write an offscreen H.264 video (``mjslew render``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario`` or ``compare`` (two sides, see the module docstring), ``set``, ``out``
        (must end in .mp4), ``fps`` (frames per second, in (0, 240]), ``width``, ``height``
        (even pixel counts in 16..4096, per panel), ``magnify`` ("auto" or a render-only
        deflection factor in (0, 1e4], dimensionless), ``no_ghost``, ``quiet``, ``force``.

    The video is written to a temporary beside ``--out``, checked (ffmpeg's exit status, the
    container read back, the frame count) and renamed over ``--out`` only then: a full disk or
    a file-size limit leaves the previous video as it was (exit code 4, one line).

    Before anything is simulated the render is estimated (:func:`mjslew.analysis.render.estimate_render`:
    frames = floor(duration x fps) + 1, the raw RGB bytes piped to ffmpeg, the wall time from
    a measured cost per pixel) and refused (exit code 2, one line with the estimate) above
    :data:`~mjslew.analysis.render.MAX_RENDER_FRAMES` frames (one hour of video at 30 fps) or
    :data:`~mjslew.analysis.render.MAX_RENDER_S` of estimated wall time (one hour), or when
    the estimated video does not fit in the free space at ``--out``; ``--force`` lifts these.

    Raises
    ------
    mjslew.cli.common.UserError
        For an invalid option (the options and both scenarios are checked before anything is
        simulated).
    mjslew.errors.ResourceError
        The estimated render exceeds a limit (see above).
    mjslew.errors.WriteError
        The video could not be written or does not read back whole.
    """
    import math

    from mjslew.analysis.render import ensure_gl_backend
    if not (math.isfinite(args.fps) and 0 < args.fps <= 240):
        raise UserError(f"--fps {args.fps}: must lie in (0, 240]")
    for key, v in (("--width", args.width), ("--height", args.height)):
        if v < 16 or v > 4096 or v % 2:
            raise UserError(f"{key} {v}: must be an even number of pixels in 16..4096")
    magnify = parse_magnify(args.magnify)
    if not str(args.out).endswith(".mp4"):
        raise UserError(f"--out {args.out!r}: must end in .mp4")
    ensure_gl_backend()
    sides = _sides(args)
    from mjslew.io import output_file
    from mjslew.analysis import render as rd
    from mjslew.units import m_to_ft
    est = rd.estimate_render(max(d for _, _, d in sides), args.fps, args.width, args.height, len(sides))
    rd.check_render(est, args.out, force=args.force)  # an absurd video is refused before simulating
    rd.check_gl(args.width, args.height)            # fail on the GL backend before simulating
    with output_file(args.out) as tmp:
        flown = []
        for i, (label, s, _) in enumerate(sides):
            try:
                flown.append((label, s, *_fly(s, args)))
            except MjslewError as e:
                if args.compare is None:
                    raise
                raise UserError(f"--compare {label!r} (side {'AB'[i]}): {e}") from None
        # one factor and one tip axis for every panel: the largest peak (relative to its beam length)
        peaks = [_peaks(s, res, lin) for _, s, res, lin, _ in flown]
        ratio = max(r for r, _ in peaks)
        K = rd.auto_magnify(ratio, 1.0) if magnify == "auto" else magnify
        scale = max(p for _, p in peaks)
        panels = []
        try:
            for label, s, res, lin, ghost in flown:
                fe_tr, fe_ghost = _fe_of(res, s)
                panels.append(rd.Panel(res.chain, res.trajectories["mujoco"], res.qpos, width=args.width,
                                       height=args.height, magnify=K, ghost=ghost, linear=lin,
                                       label=_label(label, s), plot_scale=scale, fe=fe_tr, fe_ghost=fe_ghost))
        except BaseException:
            for p in panels:
                p.close()
            raise
        n = rd.write_frames(rd.compare_frames(panels, fps=args.fps, quiet=args.quiet), tmp, fps=args.fps,
                            name=args.out)
    if not args.quiet:
        how = "auto" if magnify == "auto" else "as given"
        if any(getattr(s, "is_vehicle", False) for _, s, *_ in flown):    # the peak and ratio may be two appendages'
            peak = (f"peak |tip| {m_to_ft(scale):.3g} ft; largest |tip|/L {100 * ratio:.4g} % "
                    "(each appendage over its own L)")
        else:
            peak = f"peak |tip| {m_to_ft(scale):.3g} ft = {100 * ratio:.4g} % of L"
        print(f"deflection x{K:g} ({how}; {peak}; "
              f"auto magnifies below {100 * rd.AUTO_THRESHOLD:g} % to ~{100 * rd.AUTO_TARGET:g} %)")
        print(f"wrote {args.out}: {n} frames, {args.width * len(panels)}x{args.height} at {args.fps:g} fps")


def add_parser(sub):
    """Add ``render`` to an argparse subparsers object."""
    import argparse
    q = sub.add_parser("render", help="offscreen H.264 video: MuJoCo beam, linear ghost, tip plot",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("scenario", nargs="?", default=None,
                   help="built-in scenario name (see `mjslew scenarios`) or path to a TOML file "
                        "(or use --compare A B)")
    q.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario value, TOML literal (repeatable; with --compare: both sides)")
    q.add_argument("--compare", nargs=2, metavar=("A", "B"), default=None,
                   help=f"two runs side by side, each {COMPARE_SYNTAX}, e.g. "
                        "--compare paper-fig2 \"paper-fig2 maneuver.kind=zvd\"")
    q.add_argument("--out", required=True, help="output .mp4")
    q.add_argument("--fps", type=float, default=30.0)
    q.add_argument("--width", type=int, default=640, help="pixels per panel")
    q.add_argument("--height", type=int, default=480)
    q.add_argument("--magnify", default="auto",
                   help="render-only deflection factor, or 'auto' (default): a peak tip below 2 %% of L "
                        "is magnified to ~10 %% of L (a 1-2-5 factor)")
    q.add_argument("--no-ghost", action="store_true",
                   help="MuJoCo only: do not fly the linear model (no ghost, no dashed curve)")
    q.add_argument("--fe", action="store_true",
                   help="also fly the Exudyn FE beam (pip install 'mjslew[fe]') and draw it as a green band, "
                        "with its tip in the HUD and the plot")
    q.add_argument("--quiet", action="store_true")
    q.add_argument("--force", action="store_true",
                   help="run even when the estimated steps or wall time exceed the run's limits, or the "
                        "render exceeds its own: 108000 frames (1 h of video at 30 fps), 1 h of estimated "
                        "rendering, or an estimated video larger than the free disk space at --out "
                        "(memory stays capped at 80%% of this machine's)")
    q.set_defaults(func=cmd_render)
    return q
