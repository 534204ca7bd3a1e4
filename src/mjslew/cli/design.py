"""The ``mjslew design`` subcommand: compensator gains, Riccati deviations, K_D, pi and alpha*.

Wire it into :mod:`mjslew.cli` with ``design_cli.add_parser(sub)``.  Scenarios with a
``[riccati_demo]`` table report the second-order case of eq. (62) (Figs. 4/5) instead.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from mjslew import scenario as scn
from mjslew.io import to_jsonable

__all__ = ["add_parser", "cmd_design", "design_report", "demo_report"]


def add_parser(subparsers):
    """Add ``design SCENARIO [--set KEY=VALUE ...] [--json]`` to an argparse subparsers object."""
    from mjslew.cli import _add_scenario_args  # lazy: cli imports this module
    q = subparsers.add_parser("design", help="compensator design: Riccati deviations, K_D, pi, alpha*")
    _add_scenario_args(q)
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


def demo_report(s: scn.Scenario) -> dict:
    """The eq. (62) case: deviation of S(t) from S_bar_0 at each alpha (Figs. 4 and 5)."""
    from mjslew.control.riccati import demo_deviation_table
    t0 = time.perf_counter()
    c, demo = s.compensator, s.riccati_demo
    fig5 = demo_deviation_table(demo, S1_scale=1.0)
    fig4 = demo_deviation_table(demo, S1_scale=0.85)
    own = demo_deviation_table(demo, alphas=[c.alpha], S1_scale=c.S1_scale)[0]
    wall = time.perf_counter() - t0
    return {
        "scenario": s.name, "case": "eq. (62)", "alpha": c.alpha, "beta": None,
        "S1_scale": c.S1_scale,
        "max_riccati_deviation": own["max_deviation"], "deviation_window_end_s": own["t_max"],
        "fig5": [{"alpha": r["alpha"], "max_deviation": r["max_deviation"]} for r in fig5],
        "fig4": [{"alpha": r["alpha"], "max_deviation": r["max_deviation"], "window_end_s": r["t_max"]}
                 for r in fig4],
        "stc_s": None, "alpha_opt": None, "design_wall_s": wall,
    }


def design_report(s: scn.Scenario, *, search: bool = True, observer_start: str | None = None,
                  quiet: bool = True, force: bool = False) -> dict:
    """Design the compensator of ``s`` and collect the numbers ``mjslew design`` prints.

    ``search`` adds the alpha* search of eq. (83) (a dozen designs; progress on stderr
    unless ``quiet``).  The gain schedule's size is checked first (:func:`mjslew.budget.check_design`).
    """
    from mjslew import budget
    from mjslew.control import compensator
    from mjslew.model import quasimodal
    from mjslew.control import stability
    from mjslew.progress import phase
    budget.check_design(s, force=force)
    qm = quasimodal.from_scenario(s, n_modes=s.compensator.n_modeled)
    with phase("design", "compensator gains (Riccati DEs, observer, K_D)", quiet=quiet):
        d = compensator.design(s, qm=qm, observer_start=observer_start)
    stc = stability.supremum_time_constant(d)
    rep = d.summary()
    acc = d.intervals[0].accommodation
    rep.update({
        "stc_s": stc.pi, "stc_reason": stc.reason, "stc_per_interval": list(stc.per_interval),
        "condition_52": acc.max_re_F0 < 0, "condition_58": acc.max_re_F_E < 0,
        "condition_61_min_eig": acc.min_eig_61,
        "condition_76": stc.condition_76, "condition_81": stc.condition_81,
        "K_C_bar_max_abs": float(np.max(np.abs(d.K_C_bar))),
        "K_E_bar_max_abs": float(np.max(np.abs(d.K_E_bar))),
        "alpha_opt": None, "pi_opt": None, "alpha_search": [],
    })
    if search:
        t0 = time.perf_counter()

        def say(n, alpha, pi):
            if not quiet:
                p = "undefined" if pi is None else f"{pi:.4g} s"
                print(f"alpha* search: design {n} (alpha = {alpha:.4g} 1/s, pi = {p}), "
                      f"{time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        a = stability.optimal_alpha(s, observer_start=d.observer_start, progress=say)
        rep.update({"alpha_opt": a.alpha_opt, "pi_opt": a.pi_opt,
                    "alpha_search": [{"alpha": al, "stc_s": p, "reason": why} for al, p, why in a.table]})
    return rep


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
