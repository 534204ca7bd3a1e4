"""``mjslew design``: print the compensator design (:mod:`mjslew.control.report` computes it)."""

from __future__ import annotations

import argparse
import textwrap

import json

import numpy as np

from mjslew import scenario as scn
from mjslew.io import to_jsonable

from mjslew.cli.common import add_scenario_args
from mjslew.control.report import demo_report, design_report

__all__ = ["add_parser", "cmd_design"]


def add_parser(subparsers):
    """Add ``design SCENARIO [--set KEY=VALUE ...] [--json]`` to an argparse subparsers object."""
    q = subparsers.add_parser("design", help="compensator design: Riccati deviations, K_D, pi, alpha*",
                              description="Design the paper's compensator for a scenario without flying it: "
                                          "the Riccati DEs (19), (37a) on both half-intervals, K_D (60), the "
                                          "conditions (52), (58), (61), the supremum time constant pi and alpha* "
                                          "(eqs. 78-83).",
                              epilog="examples:\n  mjslew design paper-fig6\n"
                                     "  mjslew design paper-fig6 --set compensator.alpha=8 --no-search --json",
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    q.description = textwrap.fill(q.description, 88)   # the epilog keeps its lines
    add_scenario_args(q)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.add_argument("--no-search", action="store_true", help="skip the alpha* search (eq. 83)")
    q.add_argument("--observer-start", choices=("paper", "continue"), default=None,
                   help="P(t_i) = P_bar_0 on both half-intervals (paper, the default), "
                        "or carry P(t_1-) into the second")
    q.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    q.add_argument("--force", action="store_true",
                   help="design even when the gain schedule exceeds the point limit")
    q.set_defaults(func=cmd_design)
    return q






def _pct(x):
    return "n/a" if x is None else f"{100 * x:.3g} %"


def _print_demo(rep: dict) -> None:
    print(f"{rep['scenario']}: eq. (62) second-order case, Q = R = 1")
    print(f"alpha = {rep['alpha']:g} 1/s, S(t_f) = {rep['S1_scale']:g} S_bar_0: max deviation of S(t) "
          f"from S_bar_0 {_pct(rep['max_riccati_deviation'])}")
    print("Fig. 5, S(t_f) = S_bar_0 (paper: < 5 % at alpha = 4, < 0.5 % at alpha = 12):")
    for r in rep["fig5"]:
        print(f"  alpha = {r['alpha']:5g}  max deviation {_pct(r['max_deviation'])}")
    print("Fig. 4, S(t_f) = 0.85 S_bar_0, over the part independent of the end condition:")
    for r in rep["fig4"]:
        w = "none" if r["window_end_s"] is None else f"t <= {r['window_end_s']:.3g} s"
        print(f"  alpha = {r['alpha']:5g}  max deviation {_pct(r['max_deviation'])}  ({w})")
    print(f"wall time {rep['design_wall_s']:.3f} s")


def _print_design(rep: dict) -> None:
    print(f"{rep['scenario']}: alpha = {rep['alpha']:g} 1/s, beta = {rep['beta']:g} 1/s "
          f"(observer start: {rep['observer_start']})")
    print(f"n_M = {rep['n_M']}, n_C = {rep['n_C']}, n_O = {rep['n_O']}, n_W/2 = {rep['n_W_half']} "
          f"(modes {rep['disturbance_modes']}), p = {rep['p']}, m = {rep['m']}")
    print("deviation from the algebraic solution (worst entry, scaled by sqrt(X_ii X_jj)):")
    for k, (a, b) in enumerate(zip(rep["riccati_deviation_per_interval"], rep["observer_deviation_per_interval"])):
        print(f"  half-interval {k + 1}: controller S(t) {_pct(a)}, observer P(t) {_pct(b)}")
    print(f"|K_C_bar| <= {rep['K_C_bar_max_abs']:.4g}, |K_E_bar| <= {rep['K_E_bar_max_abs']:.4g}")
    for k, (K, f) in enumerate(zip(rep["K_D"], rep["f_E_bar"])):
        print(f"K_D (half-interval {k + 1}, f_E = {np.array2string(np.asarray(f), precision=4)}):")
        for row in np.atleast_2d(K):
            print("   " + " ".join(f"{v:11.5g}" for v in row))
    print(f"conditions: (52) max Re F_0 = {rep['max_re_F0']:.4g}, (58) max Re F_E = {rep['max_re_F_E_bar']:.4g}, "
          f"(61) min eig = {rep['condition_61_min_eig']:.4g}, (76) max Re A_tilde_0 = {rep['max_re_A_tilde_0']:.4g}"
          f" -> {'holds' if rep['condition_76'] else 'FAILS'}")
    if rep["stc_s"] is None:
        per = ", ".join("undefined" if p is None else f"{p:.4g} s" for p in rep["stc_per_interval"])
        print(f"supremum time constant pi: undefined ({rep['stc_reason']}); per half-interval: {per}")
    else:
        print(f"supremum time constant pi = {rep['stc_s']:.4g} s (condition (81) holds)")
    if rep["alpha_search"]:
        if rep["alpha_opt"] is None:
            print("alpha*: pi is undefined at every alpha searched")
        else:
            print(f"alpha* = {rep['alpha_opt']:.4g} 1/s (beta = 3 alpha), pi = {rep['pi_opt']:.4g} s")
    print(f"design wall time {rep['design_wall_s']:.3f} s")


def cmd_design(args) -> None:
    """Print the compensator design of a scenario (``mjslew design``).

    A scenario with a ``riccati_demo`` table gets the eq. (62) Riccati demonstration
    (Figs. 4/5) instead.

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario``, ``set``, ``json`` (one JSON object instead of text), ``no_search`` (skip
        the alpha* search of eq. 83), ``observer_start``, ``quiet``, ``force``.
    """
    s = scn.load(args.scenario, args.set or [])
    if s.riccati_demo is not None:
        rep = demo_report(s)
        printer = _print_demo
    else:
        rep = design_report(s, search=not args.no_search, observer_start=args.observer_start,
                            quiet=args.json or args.quiet, force=args.force)
        printer = _print_design
    if args.json:
        print(json.dumps(to_jsonable(rep)))
    else:
        printer(rep)
