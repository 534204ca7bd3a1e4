"""``mjslew modes``: elastic frequencies of the paper table, the continuum FEM and the chain."""

from __future__ import annotations

import argparse
import textwrap

import json

from mjslew import scenario as scn
from mjslew.analysis.modes import modes_report
from mjslew.cli.common import add_scenario_args
from mjslew.io import to_jsonable

def cmd_modes(args):
    """Print the elastic frequencies [Hz]: paper, continuum FEM, MuJoCo chain (``mjslew modes``).

    Also the chain's frequency errors [%], slope MAC (dimensionless), total mass [kg] and
    inertia about the mass centre [kg m^2].

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``json`` (one JSON object instead of the table), ``links``
        (None, or an override of ``mujoco.links``).
    """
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


def add_parser(sub):
    """Add ``modes`` to an argparse subparsers object."""
    q = sub.add_parser("modes", help="elastic frequencies: paper, continuum FEM, MuJoCo chain",
                       description="The elastic frequencies of a scenario's spacecraft: the paper's table, "
                                   "the continuum FEM and the MuJoCo chain, with their errors and the slope MAC.",
                       epilog="examples:\n  mjslew modes paper\n  mjslew modes paper --links 48 --json", formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    add_scenario_args(q)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.add_argument("--links", type=int, default=None, help="override mujoco.links")
    q.set_defaults(func=cmd_modes)
    return q
