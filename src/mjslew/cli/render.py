"""``mjslew render``: offscreen H.264 video of the MuJoCo run."""

from __future__ import annotations

from mjslew.cli.common import UserError, add_force, add_scenario_args, load, run_or_fail

def cmd_render(args):
    """Fly the scenario on MuJoCo and write an offscreen H.264 video (``mjslew render``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``out`` (must end in .mp4), ``fps`` (frames per second, in
        (0, 240]), ``width``, ``height`` (even pixel counts in 16..4096), ``magnify``
        (render-only deflection magnification, dimensionless, in (0, 1e4]), ``quiet``, ``force``.

    Raises
    ------
    mjslew.cli.common.UserError
        For an invalid option (the options are all checked before anything is simulated).
    """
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
    s = load(args)
    from mjslew import run as runmod
    from mjslew.io import output_file
    from mjslew.analysis.render import check_gl, render_run, write_frames
    check_gl(args.width, args.height)               # fail on the GL backend before simulating
    with output_file(args.out) as tmp:
        res = run_or_fail(runmod.run, s, ("mujoco",), quiet=args.quiet, keep_qpos=True, force=args.force)
        frames = render_run(res.chain, res.trajectories["mujoco"], res.qpos, fps=args.fps,
                            width=args.width, height=args.height, magnify=args.magnify, quiet=args.quiet)
        n = write_frames(frames, tmp, fps=args.fps)
    if not args.quiet:
        print(f"wrote {args.out}: {n} frames, {args.width}x{args.height} at {args.fps:g} fps")


def add_parser(sub):
    """Add ``render`` to an argparse subparsers object."""
    q = sub.add_parser("render", help="offscreen H.264 video of the MuJoCo run")
    add_scenario_args(q)
    q.add_argument("--out", required=True, help="output .mp4")
    q.add_argument("--fps", type=float, default=30.0)
    q.add_argument("--width", type=int, default=640)
    q.add_argument("--height", type=int, default=480)
    q.add_argument("--magnify", type=float, default=1.0, help="render-only magnification of the deflection")
    q.add_argument("--quiet", action="store_true")
    add_force(q)
    q.set_defaults(func=cmd_render)
    return q
