"""``mjslew model``: write the generated MJCF (and a scene including it)."""

from __future__ import annotations

import argparse
import textwrap

from mjslew.cli.common import UserError, add_scenario_args, load

def cmd_model(args):
    """Write a scenario's generated MJCF, and optionally a scene including it (``mjslew model``).

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``output`` (the model .xml), ``scene`` (None, or a scene .xml
        that includes the model by relative path).

    Raises
    ------
    mjslew.cli.common.UserError
        If ``scene`` and ``output`` are the same file.
    """
    import os
    from pathlib import Path

    from mjslew.model import mjcf
    from mjslew.io import output_file
    s = load(args)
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


def add_parser(sub):
    """Add ``model`` to an argparse subparsers object."""
    q = sub.add_parser("model", help="write the generated MJCF of a scenario",
                       description="Write the MuJoCo model of a scenario's truth chain: a standalone MJCF "
                                   "(calibrated springs, modal damping as tendon dampers, sensors, actuators) "
                                   "usable in any MuJoCo without mjslew.",
                       epilog="example:\n  mjslew model paper -o out/paper_spacecraft.xml --scene out/scene.xml\n"
                              "models/paper_spacecraft.xml is the committed copy; models/README.md derives "
                              "its numbers", formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    add_scenario_args(q)
    q.add_argument("-o", "--output", required=True, help="output .xml")
    q.add_argument("--scene", default=None, help="also write a scene .xml (lights, camera) including it")
    q.set_defaults(func=cmd_model)
    return q
