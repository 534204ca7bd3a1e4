"""The numbers behind ``mjslew design``: compensator gains, Riccati deviations, K_D, pi, alpha*.

Scenarios with a ``[riccati_demo]`` table report the second-order case of eq. (62) (Figs. 4/5).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from mjslew import scenario as scn

__all__ = ["design_report", "demo_report"]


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
