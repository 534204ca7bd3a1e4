"""Reproduce the paper's Figs. 2-8 on every plant and tabulate its numerical claims.

``mjslew figures --out DIR`` (and ``scripts/reproduce_paper.py``) call :func:`reproduce`.
It writes PNGs for Figs. 2-8 and ``DIR/claims.md``: each claim of the paper next to what
mjslew measures on the linear quasimodal model and on MuJoCo, with the factor between them
and, where a claim is missed by more than 2x, the physical effect and the run that shows it;
then a table of alternatives for the choices the paper leaves open (which are stable, on
which plant).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from mjslew import scenario as scn
from mjslew.io import write_json, write_text
from mjslew.maneuvers import BangBang
from mjslew.units import m_to_ft

__all__ = ["reproduce", "CLAIMS"]

# (figure, scenario, claim in ft at t_h, text)
CLAIMS = [
    ("Fig. 3", "paper-fig3", 0.8e-6, "error < 0.8e-6 ft as t -> t_h (8th-order model and controller, p = m/2 = 4, alpha = 3)"),
    ("Fig. 6", "paper-fig6", 0.008, "error < 0.008 ft as t -> t_h (14th-order model, 8th-order controlled, p = 4 at iL/4, alpha = 5)"),
    ("Fig. 7", "paper-fig7", 0.017, "error < 0.017 ft as t -> t_h (p = 1 at L/2, alpha = 2)"),
]

# alternatives for the open choices: (label, scenario, overrides, note)
ALTERNATIVES = [
    ("Fig. 3, f_E of every controlled mode", "paper-fig3", ["compensator.disturbance_modes=[1,2,3,4]"],
     "the paper's 2-D f_E leaves modes 3-4 of -Omega0' Psi unestimated"),
    ("Fig. 6, 4 sensor pairs collocated with the actuators", "paper-fig6",
     ["sensors.positions=[0.25,0.5,0.75,1.0]"], "the paper's Fig. 3 layout (m/2 = p)"),
    ("Fig. 6, 4 collocated pairs, alpha = 2", "paper-fig6",
     ["sensors.positions=[0.25,0.5,0.75,1.0]", "compensator.alpha=2"], "smaller gains"),
    ("Fig. 6, f_E of modes 1-4", "paper-fig6", ["compensator.disturbance_modes=[1,2,3,4]"], ""),
    ("Fig. 6, 16-mode linear plant", "paper-fig6", ["model.n_modes=16", "model.n_elements=48"],
     "more residual modes in the linear plant"),
    ("Fig. 7, n_O = 0 (as Fig. 6)", "paper-fig7", ["compensator.n_observed=0"], "no observed-uncontrolled modes"),
    ("Fig. 7, MuJoCo timestep 28.8 us", "paper-fig7", ["mujoco.timestep=0.0000288"],
     "4x finer sampling than the 48-link default: the divergence is not a sampling effect"),
    ("Fig. 7, 16 sensor pairs", "paper-fig7",
     ["sensors.positions=[0.0625,0.125,0.1875,0.25,0.3125,0.375,0.4375,0.5,0.5625,0.625,0.6875,0.75,0.8125,0.875,0.9375,1.0]"],
     "dense sensors, as our Fig. 6"),
    ("Fig. 8, 3 modes, 16 sensor pairs", "paper-fig8",
     ["sensors.positions=[0.0625,0.125,0.1875,0.25,0.3125,0.375,0.4375,0.5,0.5625,0.625,0.6875,0.75,0.8125,0.875,0.9375,1.0]"],
     "dense sensors"),
]


# the MuJoCo ladder behind each closed-loop claim's discretisation error: the old default 16,
# the scenarios' own 48 links, and finer (96 links: ~1 min; 128 links took 3-11 min on 2 loaded cores)
CLAIM_LADDER = (16, 32, 48, 64, 96)
# the alternatives get the two-level estimate from their 48 links and 64 (order 2 assumed)
ALT_LADDER = (48, 64)
# the metrics whose discretisation error the claims quote
LADDER_METRICS = (("tip_at_t1_ft", "tip at t_1 [ft]"), ("tip_at_tf_ft", "tip at t_f [ft]"),
                  ("max_abs_tip_ft", "max tip [ft]"), ("residual_tip_rms_m", "residual RMS [m]"))


def _ladder(name, overrides, levels):
    """The MuJoCo convergence table of one claim (:mod:`mjslew.analysis.convergence`), or
    None when its design fails (the claim's row says so already)."""
    from mjslew.analysis import convergence as cv
    from mjslew.control.compensator import DesignConditionError
    s = scn.load(name, list(overrides))
    try:
        return cv.table(cv.ladder(s, "mujoco", levels, force=True), default_N=s.mujoco.links)
    except DesignConditionError:
        return None


def _disc(tb, metric) -> str:
    """'±x.x %' of a metric at the default resolution against the extrapolation, or why not."""
    if tb is None:
        return "not laddered"
    if tb["failures"]:
        div = ", ".join(f"{n} ({t:.3g} s)" for n, (_, t) in tb["failures"].items())
        fine = [n for n in tb["levels"] if n not in tb["failures"]]
        return f"diverges at every level: N = {div}" if not fine else \
            f"NOT CONVERGED: diverges at N = {div}, finishes at N = {', '.join(map(str, fine))}"
    r = tb["metrics"].get(metric)
    if r is None or not np.isfinite(r["default_error"]):
        return "—"
    return f"{100 * r['default_error']:+.1f} %"


# the plants of a claim: the design on its own model ("linear", the paper's 7 modes) and on
# the structure (the MuJoCo chain; the linear plant with the truncated modes' static
# flexibility, "linear_rf"; the Exudyn FE beam where installed)
CLAIM_PLANTS = ("linear", "mujoco", "linear_rf", "fe")
PLANT_LABEL = {"linear": "linear (design model)", "mujoco": "MuJoCo (48 links)",
               "linear_rf": "linear + residual flexibility", "fe": "FE (Exudyn ANCF)"}


def _fe_available() -> bool:
    """Whether the FE plant's optional Exudyn is installed (:func:`mjslew.plants.fe.require_exudyn`)."""
    from mjslew.errors import ScenarioError
    from mjslew.plants.fe import require_exudyn
    try:
        require_exudyn()
        return True
    except ScenarioError:
        return False


def _fly(name, overrides=(), *, plants=("linear", "mujoco")):
    """Run a scenario on each plant separately so one plant's failure does not hide the other.

    ``"linear_rf"`` is the linear plant with ``model.residual_flexibility = true``; ``"fe"`` is
    skipped when Exudyn is not installed.
    """
    from mjslew.control.compensator import DesignConditionError
    from mjslew.run import run
    from mjslew.errors import SimulationError
    s = scn.load(name, list(overrides))
    out = {"scenario": s, "trajs": {}, "summary": {}, "errors": {}}
    for p in plants:
        if p == "fe" and not _fe_available():
            continue
        try:
            if p == "linear_rf":
                r = run(scn.load(name, list(overrides) + ["model.residual_flexibility=true"]), ("linear",))
                r.trajectories[p], r.summary[p] = r.trajectories["linear"], r.summary["linear"]
            else:
                r = run(s, (p,))
            out["trajs"][p] = r.trajectories[p]
            out["summary"][p] = r.summary[p]
        except DesignConditionError as e:
            out["errors"]["design"] = e
            break
        except SimulationError as e:
            out["errors"][p] = e
    if "mujoco" in out["trajs"] and "linear" in out["trajs"]:
        from mjslew.analysis.compare import tip_nrmse
        out["summary"]["tip_nrmse"] = tip_nrmse(out["trajs"]["mujoco"], out["trajs"]["linear"])
    return out


def _th_key(summary):
    """The summary key of the tip error as t -> t_h (t_1 or t_f, whichever is larger)."""
    return "tip_at_t1_ft" if abs(summary["tip_at_t1_ft"]) >= abs(summary["tip_at_tf_ft"]) else "tip_at_tf_ft"


def _tip_th(summary):
    """Tip error as t -> t_h: the larger of |tip| at t_1 and t_f [ft]."""
    return max(abs(summary["tip_at_t1_ft"]), abs(summary["tip_at_tf_ft"]))


def _fmt_ft(x):
    return "—" if x is None else f"{x:.3g} ft"


def _status(name, res, p):
    if "design" in res["errors"]:
        return "design fails: " + res["errors"]["design"].headline
    if p in res["errors"]:
        return "unstable: " + str(res["errors"][p])
    return None


def reproduce(out_dir, *, quiet: bool = False, alternatives: bool = True, alpha_search: bool = True,
              label=None, converge: bool = True, fe: bool = True) -> dict:
    """Fly Figs. 2-8, write their PNGs, ``claims.md`` and ``claims.json`` into ``out_dir``.

    ``label`` is the folder name shown in the last progress line (the CLI writes into a
    temporary folder that is renamed to ``label`` at the end).  ``converge`` flies each
    closed-loop claim's MuJoCo ladder (:data:`CLAIM_LADDER`, ~10 min; the alternatives
    :data:`ALT_LADDER`) for the discretisation errors the tables quote; ``fe`` flies the
    Exudyn FE beam too where it is installed.  Returns the raw results.
    """
    from mjslew.analysis import plots
    from mjslew.analysis.figures import riccati_figures
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    log = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    results = {}
    # Fig. 2: open loop
    for fig, name in (("fig2", "paper-fig2"), ("fig3", "paper-fig3"), ("fig6", "paper-fig6"),
                      ("fig7", "paper-fig7"), ("fig8", "paper-fig8")):
        log(f"{fig}: flying {name} on every plant")
        plants = CLAIM_PLANTS if fig != "fig2" else ("linear", "mujoco", "fe")
        res = _fly(name, plants=tuple(p for p in plants if fe or p != "fe"))
        results[fig] = res
        s = res["scenario"]
        man = BangBang.from_scenario(s)
        if res["trajs"]:
            title = f"{fig.replace('fig', 'Fig. ')} ({name})" + "".join(
                f" - {p} {e.headline if p == 'design' else e.what}" for p, e in res["errors"].items())
            if fig == "fig8":
                plots.save(plots.tip_angle_plot(res["trajs"], t1=man.t1, tf=man.tf, title=title), out / f"{fig}_tip_angle.png")
            else:
                plots.save(plots.tip_plot(res["trajs"], t1=man.t1, tf=man.tf, title=title), out / f"{fig}_tip.png")
    log("figs 4, 5: eq. (62) Riccati demo")
    demo = scn.load("riccati-demo").riccati_demo
    ric = riccati_figures(demo, out)
    stc = {}
    if alpha_search:
        from mjslew.control.stability import optimal_alpha
        for fig, name, over in (("fig6", "paper-fig6", []), ("fig7", "paper-fig7", []),
                                ("fig6-4pairs", "paper-fig6", ["sensors.positions=[0.25,0.5,0.75,1.0]"])):
            for start in ("paper", "continue"):
                log(f"{fig}: supremum-time-constant alpha search (observer start: {start})")
                r = optimal_alpha(scn.load(name, over), observer_start=start)
                stc[(fig, start)] = r
    ladders = {}
    if converge:
        for fig in ("fig3", "fig6", "fig7", "fig8"):
            name = results[fig]["scenario"].name
            log(f"{fig}: MuJoCo ladder {', '.join(map(str, CLAIM_LADDER))} links (discretisation error)")
            tb = _ladder(name, (), CLAIM_LADDER)
            if tb is not None:
                ladders[fig] = tb
    alts = []
    if alternatives:
        for alt, name, over, note in ALTERNATIVES:
            log(f"alternative: {alt}")
            res = _fly(name, over, plants=("linear", "mujoco", "fe") if fe else ("linear", "mujoco"))
            if converge and "design" not in res["errors"]:
                tb = _ladder(name, over, ALT_LADDER)
                if tb is not None:
                    res["ladder"] = tb
            alts.append((alt, name, over, note, res))
    from mjslew.control.compensator import design, zero_order_tip
    zero = {}
    for fig in ("fig3", "fig6", "fig7"):
        d = design(results[fig]["scenario"])
        zero[fig] = (m_to_ft(abs(zero_order_tip(d))), m_to_ft(abs(zero_order_tip(d, accommodation=False))))
    text = _claims_markdown(results, ric, stc, alts, zero, ladders)
    write_text(out / "claims.md", text)
    write_json(out / "claims.json", _claims_json(results, ric, stc, alts, ladders))
    log(f"wrote {label or out}/claims.md ({time.perf_counter() - t_start:.0f} s)")
    return {"results": results, "riccati": ric, "stc": stc, "alternatives": alts, "ladders": ladders}


def _claims_markdown(results, ric, stc, alts, zero, ladders=None) -> str:
    ladders = ladders or {}
    L = []
    L.append("# The paper's numerical claims, measured by mjslew\n")
    L.append("Tip error 'as t -> t_h' is the larger of |tip| at the ends of the two half-intervals "
             "(t_1 and t_f). Our parameters are reconstructed (r, rho, EI, maneuver time), so equality "
             "is not expected; a claim is met when within a factor of 2.\n")
    L.append("Columns: the design on its own model (the paper's 7-mode linear plant), then on the "
             "structure: the MuJoCo chain at the scenarios' 48 links (its discretisation error against "
             "the link ladder below), the linear plant with the truncated modes' static flexibility "
             "(`model.residual_flexibility`), and the independent Exudyn FE beam, flown alone at its accuracy "
             "step (0.471 ms: coarser than the chain's, so its sampled loop is not the chain's; an FE 'Newton "
             "did not converge' in a high-gain loop is that loop diverging - fly `--set fe.timestep=` the "
             "chain's step to compare like for like).\n")
    L.append("| claim | paper | linear (design model) | MuJoCo (48 links) | linear + residual flexibility | FE (Exudyn ANCF) | met (x2)? | why not |")
    L.append("|---|---|---|---|---|---|---|---|")
    why = {
        "Fig. 3": ("With the paper's 2-D f_E the components of -Omega0' Psi for modes 3-4 are not estimated "
                   "and leave a quasi-static error near 1e-3 ft on the 4-mode linear plant; estimating all "
                   "four (alternatives) brings it down by an order of magnitude. On the structure there is no "
                   "'without the residual effect': the truncated modes' static flexibility under the point "
                   "torques is seen by the collocated sensors (0.08 ft on the converged chain, and on the "
                   "linear plant with residual flexibility)."),
        "Fig. 6": ("The design model settles at the quasi-static residual of the K_D accommodation (~0.02 ft): "
                   "K_D (eq. 60) minimises the slope norm at the 7 L_y stations, not the tip, and with p = 4 "
                   "the 7-mode disturbance response cannot be nulled (insensitive to alpha, R, Q and sensors: "
                   "alternatives). On the structure the truncated modes' static slope at the 16 sensors biases "
                   "the observer and the residual is ~0.025 ft: the converged chain, the FE beam and the "
                   "linear plant with residual flexibility agree."),
        "Fig. 7": ("L/2 lies near slope nodes of modes 2 and 4 of the reconstructed beam: max abs(K_C) reaches 2e4 "
                   "N m per unit state. On the linear model the loop is stable; on the structure those gains "
                   "excite the unmodeled modes and the loop diverges (MuJoCo at every link count, 0.22-0.42 s; "
                   "FE too) - also with a 4x smaller timestep (alternatives), so it is spillover, not sampling."),
    }
    for fig, name, claim, text in CLAIMS:
        key = {"Fig. 3": "fig3", "Fig. 6": "fig6", "Fig. 7": "fig7"}[fig]
        res = results[key]
        z_acc, z_none = zero[key]
        pred = (f" The design's own zero-order steady state (eq. 51 with the designed K_D) predicts "
                f"{z_acc:.3g} ft at the tip for this beam (K_D = 0: {z_none:.3g} ft).")
        cells, met = [], []
        for p in CLAIM_PLANTS:
            st = _status(name, res, p)
            if st:
                cells.append(st)
                met.append(False)
            elif p not in res["summary"]:
                cells.append("not flown (pip install 'mjslew[fe]')" if p == "fe" else "—")
                met.append(False)
            else:
                v = _tip_th(res["summary"][p])
                disc = "" if p != "mujoco" or key not in ladders else \
                    f"; discretisation {_disc(ladders[key], _th_key(res['summary'][p]))}"
                cells.append(f"{v:.3g} ft ({v / claim:.3g}x{disc})")
                met.append(v <= 2 * claim)
        ok = " / ".join("yes" if m else "no" for m in met[:2])
        L.append(f"| {fig}: {text} | < {claim:g} ft | " + " | ".join(cells) + f" | {ok} (lin / MuJoCo) | "
                 f"{'' if all(met[:2]) else why[fig] + pred} |")
    # Fig. 8
    r8 = results["fig8"]
    cells = []
    for p in CLAIM_PLANTS:
        st = _status("paper-fig8", r8, p)
        if st:
            cells.append(st)
        elif p not in r8["trajs"]:
            cells.append("—")
        else:
            tr = r8["trajs"][p]
            cells.append(f"max abs(tip angle - theta0) = {np.degrees(np.max(np.abs(tr.tip_angle - tr.theta0))):.3g} deg "
                         f"({100 * np.max(np.abs(tr.tip_angle - tr.theta0)) / np.pi:.2g} % of the 180 deg scale)")
    L.append(f"| Fig. 8: tip angle for p = 3, alpha = 3: deviations from the ideal on-off maneuver invisible at "
             f"the graph's resolution | invisible | " + " | ".join(cells) + " | yes if below ~1 % of full scale | |")
    # optimal alpha
    for fig, a_paper in (("fig6", 5), ("fig6-4pairs", 5), ("fig7", 2)):
        cells = []
        for start in ("paper", "continue"):
            r = stc.get((fig, start))
            if r is None:
                cells.append("not searched")
            elif r.alpha_opt is None:
                reasons = {w.split(":")[0] for _, p_, w in r.table if p_ is None}
                cells.append(f"undefined for alpha = 1..12 ({'; '.join(sorted(reasons))[:160]})")
            else:
                cells.append(f"alpha* = {r.alpha_opt:.3g} (pi = {r.pi_opt:.3g} s)")
        label = "Fig. 6 with 4 collocated sensor pairs" if fig == "fig6-4pairs" else fig.replace("fig", "Fig. ")
        L.append(f"| {label}: optimal alpha from the supremum time constant (beta = 3 alpha) | "
                 f"{a_paper} | observer restarted at P_bar_0 on each half (paper): {cells[0]} | "
                 f"P carried across t_1: {cells[1]} | | | design-only | eq. (78) assumes distinct eigenvalues and (81) "
                 f"must hold at every t; where it does not, pi is undefined, not a number |")
    L.append("")
    L.append("## Figs. 4 and 5 (eq. 62 Riccati demo)\n")
    L.append("| alpha | Fig. 5 max deviation, S(t_f) = S_bar_0 | Fig. 4 deviation, S(t_f) = 0.85 S_bar_0 (end-condition-free part) |")
    L.append("|---|---|---|")
    f4 = {a: (d, t) for a, d, t in ric["fig4"]}
    for a, d, _ in ric["fig5"]:
        d4, t4 = f4.get(a, (None, None))
        L.append(f"| {a:g} | {100 * d:.3g} % | " + ("no such part" if d4 is None else f"{100 * d4:.3g} % (t <= {t4:.3g} s)") + " |")
    L.append("\nPaper: < 5 % at alpha = 4 and < 0.5 % at alpha = 12, falling with alpha.\n")
    # per-plant details
    L.append("## Closed-loop runs (summary.json numbers)\n")
    L.append("MuJoCo rows: the scenarios' 48-link chain; under each number its discretisation error "
             "against the Richardson value of the ladder in the next section.\n")
    L.append("| scenario | plant | tip at t_1 | tip at t_f | max tip | residual RMS after t_f | peak beam torque | tip NRMSE |")
    L.append("|---|---|---|---|---|---|---|---|")
    for fig in ("fig3", "fig6", "fig7", "fig8"):
        res = results[fig]
        name = res["scenario"].name
        for p in CLAIM_PLANTS:
            st = _status(name, res, p)
            if st:
                L.append(f"| {name} | {p} | {st} | | | | | |")
                continue
            if p not in res["summary"]:
                continue
            m = res["summary"][p]
            pk = max(v for k, v in m["peak_torque"].items() if k.startswith("Te_"))
            nr = res["summary"].get("tip_nrmse") if p in ("linear", "mujoco") else None
            tb = ladders.get(fig) if p == "mujoco" else None
            d = {k: "" if tb is None else f" ({_disc(tb, k)})" for k, _ in LADDER_METRICS}
            L.append(f"| {name} | {p} | {m['tip_at_t1_ft']:.3g} ft{d['tip_at_t1_ft']} | "
                     f"{m['tip_at_tf_ft']:.3g} ft{d['tip_at_tf_ft']} | "
                     f"{m['max_abs_tip_ft']:.3g} ft{d['max_abs_tip_ft']} | "
                     f"{m['residual_tip_rms_m']:.3g} m{d['residual_tip_rms_m']} | {pk:.3g} N m | "
                     f"{'' if nr is None else f'{100 * nr:.3g} %'} |")
    if ladders:
        L.append("\n## Convergence of the MuJoCo truth in links (`mjslew converge SCENARIO`)\n")
        L.append("Each closed-loop claim flown at " + ", ".join(map(str, CLAIM_LADDER)) + " links (automatic "
                 "timestep, 0.6 x the explicit limit of the stiffest chain mode). Extrapolated: Richardson "
                 "through the three finest levels with the observed order, or the two finest with order 2 "
                 "(the chain's static and modal convergence order) where the three are not monotone. "
                 "The scenarios' default is 48 links: the smallest count whose every closed-loop claim is "
                 "within 5 % of the extrapolation (16 links, the default before, was up to 26 % off on the "
                 "tip and 3x on fig3's residual RMS).\n")
        L.append("| scenario | metric | " + " | ".join(f"{n} links" for n in CLAIM_LADDER)
                 + " | extrapolated | order | error at 48 | error at 16 |")
        L.append("|---|---|" + "---|" * (len(CLAIM_LADDER) + 4))
        for fig, tb in ladders.items():
            name = results[fig]["scenario"].name
            if tb["failures"]:
                fl = ", ".join(f"{n}: {t:.4g} s" for n, (_, t) in tb["failures"].items())
                L.append(f"| {name} | divergence time | " + " | ".join(
                    f"{tb['failures'][n][1]:.4g} s" if n in tb["failures"] else "stable" for n in CLAIM_LADDER)
                    + f" | — | — | {tb['verdict']} | |")
                continue
            for k, lab in LADDER_METRICS:
                r = tb["metrics"][k]
                e16 = r["errors"][list(CLAIM_LADDER).index(16)] if 16 in CLAIM_LADDER else float("nan")
                order = f"{r['order']:.2g}" + (" (assumed)" if r["order_assumed"] else "")
                L.append(f"| {name} | {lab} | " + " | ".join(f"{v:.4g}" for v in r["values"])
                         + f" | {r['extrapolated']:.4g} | {order} | {100 * r['default_error']:+.1f} % | {100 * e16:+.1f} % |")
    if alts:
        L.append("\n## Alternatives for the choices the paper leaves open\n")
        L.append("MuJoCo: the 48-link chain; its discretisation error from the 48- and 64-link flights "
                 "(two-level Richardson, order 2 assumed).\n")
        L.append("| alternative | linear: tip error at t_h | MuJoCo: tip error at t_h | FE: tip error at t_h | tip NRMSE | note |")
        L.append("|---|---|---|---|---|---|")
        for label, name, over, note, res in alts:
            cells = []
            for p in ("linear", "mujoco"):
                st = _status(name, res, p)
                if p == "mujoco" and "ladder" in res and st is None:
                    cells.append(f"{_tip_th(res['summary'][p]):.3g} ft (discretisation "
                                 f"{_disc(res['ladder'], _th_key(res['summary'][p]))})")
                elif p == "mujoco" and "ladder" in res:
                    cells.append(f"{st}; ladder: {_disc(res['ladder'], 'tip_at_tf_ft')}")
                else:
                    cells.append(st if st else f"{_tip_th(res['summary'][p]):.3g} ft")
            st = _status(name, res, "fe")
            cells.append(st if st else (f"{_tip_th(res['summary']['fe']):.3g} ft" if "fe" in res["summary"] else "—"))
            nr = res["summary"].get("tip_nrmse")
            L.append(f"| {label} (`{' '.join('--set ' + o for o in over)}`) | {cells[0]} | {cells[1]} | {cells[2]} | "
                     f"{'—' if nr is None else f'{100 * nr:.3g} %'} | {note} |")
    return "\n".join(L) + "\n"


def _claims_json(results, ric, stc, alts, ladders=None) -> dict:
    out = {"figures": {}, "riccati": {"fig4": ric["fig4"], "fig5": ric["fig5"]}, "alpha_search": {}, "alternatives": [],
           "ladders": ladders or {}}
    for fig, res in results.items():
        out["figures"][fig] = {"scenario": res["scenario"].name, "summary": res["summary"],
                               "errors": {k: str(v) for k, v in res["errors"].items()}}
    for (fig, start), r in stc.items():
        out["alpha_search"][f"{fig}/{start}"] = {"alpha_opt": r.alpha_opt, "pi_opt": r.pi_opt}
    for label, name, over, note, res in alts:
        out["alternatives"].append({"label": label, "scenario": name, "overrides": over,
                                    "summary": res["summary"], "ladder": res.get("ladder"),
                                    "errors": {k: str(v) for k, v in res["errors"].items()}})
    return out
