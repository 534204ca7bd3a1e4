"""Command-line interface: thin wrappers over the package (``mjslew --help``)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from . import scenario as scn
from .io import to_jsonable, write_text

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
    from . import beam, mjcf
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
    s = _load(args)
    rep = modes_report(s, args.links)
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
    from . import mjcf
    from pathlib import Path
    s = _load(args)
    ch = mjcf.build(s)
    write_text(args.output, mjcf.to_xml(ch))
    if args.scene:
        rel = Path(args.output).resolve().relative_to(Path(args.scene).resolve().parent) \
            if Path(args.output).resolve().parent == Path(args.scene).resolve().parent else Path(args.output).resolve()
        write_text(args.scene, mjcf.scene_xml(str(rel)))
    print(f"wrote {args.output}" + (f" and {args.scene}" if args.scene else ""))


# ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjslew", description=__doc__)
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
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (scn.ScenarioError, UserError) as e:
        print(f"mjslew: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjslew: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
