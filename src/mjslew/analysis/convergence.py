"""Discretisation convergence of the truth plant: fly a resolution ladder, fit the observed
order, extrapolate every summary metric (Richardson) and state the error of a resolution.

A truth-plant number is a finding only when it is known how far it is from converged.  The
MuJoCo chain is refined in links (``mujoco.links``), the FE plant in elements
(``fe.elements``); everything else (scenario, design, timestep rule) stays as it is.  With
h = 1/N, a metric behaves as f(N) = f_inf + C h^p in the asymptotic range.

* :func:`richardson` fits f_inf and p through the three finest levels (any ratios), or, with
  two levels or when the three are not in the asymptotic range (differences of changing
  sign, or an order outside ``ORDER_RANGE``), extrapolates the two finest with the assumed
  order (:data:`ASSUMED_ORDER`: 2 for the chain, whose hinge discretisation is second order -
  ``tests/model/test_mjcf.py`` - and 4 for the cubic-Hermite FE beam), and says so.
* :func:`ladder` runs the levels (a level whose flight fails numerically is kept, with its
  error and time: a verdict that changes along the ladder is reported, not extrapolated).
* :func:`table` turns it into one row per metric: the value per level, the extrapolated
  value, the observed order and the relative error of each level (and of the scenario's
  default resolution) against the extrapolation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Extrapolation", "richardson", "Level", "ladder", "table", "scalar_metrics",
           "RESOLUTION_KEYS", "DEFAULT_LADDER", "ORDER_RANGE", "ASSUMED_ORDER"]

# the scenario key refined for each truth plant
RESOLUTION_KEYS = {"mujoco": "mujoco.links", "fe": "fe.elements"}
# default ladders: doublings (a level costs ~N^3.5-4 on the explicit chain: 128 links ~10x 64)
DEFAULT_LADDER = {"mujoco": (16, 32, 64, 128), "fe": (8, 16, 32, 64)}
# an observed order outside this range means the levels are not in the asymptotic range
ORDER_RANGE = (0.5, 6.0)
# the chain: second order (hinge discretisation; static slopes and frequencies measured x1/4 per
# doubling, and the closed-loop ladder of paper-fig6 ~x1/4); the FE beam: fourth (Hermite
# cubics: frequencies measured ~x1/16 per doubling, plants/fe.py)
ASSUMED_ORDER = {"mujoco": 2.0, "fe": 4.0}

# summary entries that are not physics (or not smooth in the resolution) are not extrapolated
_SKIP = ("wall_s", "sim_time_s", "steps_per_s", "real_time_factor", "settling_time_s")


@dataclass(frozen=True)
class Extrapolation:
    """Richardson extrapolation of one metric.

    ``value``: the extrapolated f_inf (NaN when it cannot be formed); ``order``: the observed
    order p (or the assumed one when ``assumed``); ``note``: why the order was assumed or why
    there is no value; ``uncertainty``: |f_finest - f_inf|, the error left at the finest level.
    """
    value: float
    order: float
    assumed: bool
    note: str = ""
    uncertainty: float = float("nan")

    def error_of(self, f: float) -> float:
        """Relative error (f - f_inf) / |f_inf| of a level's value f (dimensionless); NaN without f_inf."""
        if not np.isfinite(self.value) or self.value == 0.0 or not np.isfinite(f):
            return float("nan")
        return (f - self.value) / abs(self.value)


def _two_level(h, f, p: float, note: str) -> Extrapolation:
    """f_inf from the two finest levels with the order p assumed."""
    (h2, h3), (f2, f3) = h[-2:], f[-2:]
    r = (h2 / h3) ** p
    val = f3 + (f3 - f2) / (r - 1.0)
    return Extrapolation(value=val, order=p, assumed=True, note=note, uncertainty=float(abs(f3 - val)))


def richardson(N, f, *, assumed_order: float = 2.0) -> Extrapolation:
    """Extrapolate a metric f(N) measured at resolutions N (ascending) to N -> infinity.

    Parameters
    ----------
    N : sequence of int
        Resolutions (links or elements), strictly ascending; h = 1/N.
    f : sequence of float
        The metric at each resolution (any unit; the result is in the same unit).
    assumed_order : float
        The order used when it cannot be observed (two levels, or not asymptotic).

    Returns
    -------
    Extrapolation
        With three or more levels the order p is solved from the three finest,
        (f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p) (Brent's method; exact for equal
        ratios: p = ln((f1 - f2)/(f2 - f3)) / ln r), and f_inf = f3 + (f3 - f2)/((h2/h3)^p - 1).
    """
    N = np.asarray(N, dtype=float)
    f = np.asarray(f, dtype=float)
    if N.size != f.size or N.size < 2:
        return Extrapolation(float("nan"), float("nan"), True, "needs at least two levels")
    if np.any(np.diff(N) <= 0):
        raise ValueError(f"resolutions {N.tolist()}: must be strictly ascending")
    if not np.all(np.isfinite(f)):
        return Extrapolation(float("nan"), float("nan"), True, "not finite at every level")
    h = 1.0 / N
    if N.size == 2:
        return _two_level(h, f, assumed_order, f"two levels: order {assumed_order:g} assumed")
    (h1, h2, h3), (f1, f2, f3) = h[-3:], f[-3:]
    d12, d23 = f1 - f2, f2 - f3
    if d23 == 0.0 and d12 == 0.0:
        return Extrapolation(float(f3), float("inf"), False, "identical at the three finest levels", 0.0)
    scale = max(abs(f1), abs(f2), abs(f3))
    if abs(d23) <= 1e-12 * scale or d12 * d23 <= 0.0:
        return _two_level(h, f, assumed_order,
                          f"not monotone over the three finest levels: order {assumed_order:g} assumed")
    target = d12 / d23

    def g(p):
        return (h1**p - h2**p) / (h2**p - h3**p) - target
    lo, hi = ORDER_RANGE
    if g(lo) * g(hi) > 0.0:                    # g rises with p: the order lies outside the range
        where = f"below {lo:g}" if g(lo) > 0.0 else f"above {hi:g}"
        return _two_level(h, f, assumed_order,
                          f"observed order {where}: not asymptotic, order {assumed_order:g} assumed")
    from scipy.optimize import brentq
    p = float(brentq(g, lo, hi, xtol=1e-14, rtol=1e-14))   # g is monotone in p for h1 > h2 > h3
    val = f3 + (f3 - f2) / ((h2 / h3) ** p - 1.0)
    return Extrapolation(value=float(val), order=float(p), assumed=False, uncertainty=float(abs(f3 - val)))


def scalar_metrics(m: dict, prefix: str = "") -> dict:
    """The finite scalar entries of one plant's summary metrics, flattened ("peak_torque.T3").

    Lists (``tip_at_th_*``) are dropped (their parts are separate keys), and so are the
    entries in ``_SKIP`` (wall time, speed, and the settling time, which jumps by a sample).
    """
    out = {}
    for k, v in m.items():
        key = prefix + k
        if k in _SKIP:
            continue
        if isinstance(v, dict):
            out.update(scalar_metrics(v, key + "."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out[key] = float(v)
    return out


@dataclass
class Level:
    """One rung of the ladder: resolution N, the plant's scalar metrics, or its failure."""
    N: int
    metrics: dict = field(default_factory=dict)
    failure: str = ""            # the SimulationError's message, "" when the flight finished
    failure_time_s: float = float("nan")
    wall_s: float = float("nan")
    timestep_s: float = float("nan")


def ladder(s, plant: str = "mujoco", levels=None, *, force: bool = False, progress=None) -> list:
    """Fly scenario ``s`` on ``plant`` at each resolution of ``levels`` (its scenario key
    :data:`RESOLUTION_KEYS`, default :data:`DEFAULT_LADDER`).

    Parameters
    ----------
    s : mjslew.scenario.Scenario
    plant : str
        ``"mujoco"`` (links) or ``"fe"`` (elements).
    levels : sequence of int, optional
        Ascending resolutions.
    force : bool
        Lift the soft resource limits of each run (:mod:`mjslew.budget`).
    progress : callable, optional
        ``progress(i, n, N, level)`` after each level (the CLI prints a line).

    Returns
    -------
    list of Level
        A level whose flight fails numerically keeps its message and time; other errors
        (bad input, resource limits) propagate.
    """
    import time
    from mjslew.errors import SimulationError
    from mjslew.run import _grid_step, run
    from mjslew import scenario as scn
    key = RESOLUTION_KEYS[plant]
    levels = tuple(DEFAULT_LADDER[plant] if levels is None else levels)
    out = []
    for i, N in enumerate(levels):
        sN = scn.load(s.to_dict(), [f"{key}={int(N)}"])       # validated like --set
        t0 = time.perf_counter()
        res = run(sN, plants=(plant,), force=force, failures="record")
        lv = Level(N=int(N), wall_s=time.perf_counter() - t0,
                   timestep_s=float(_grid_step(sN, res.chain, (plant,))))
        if plant in res.failures:
            e = res.failures[plant]
            lv.failure, lv.failure_time_s = str(e), float(getattr(e, "t", float("nan")))
        else:
            lv.metrics = scalar_metrics(res.summary[plant])
        out.append(lv)
        if progress is not None:
            progress(i, len(levels), N, lv)
    return out


def table(levels: list, *, default_N: int | None = None, plant: str = "mujoco") -> dict:
    """One row per metric of a flown ladder: values, extrapolation, order, errors.

    Parameters
    ----------
    levels : list of Level
        From :func:`ladder`, ascending in N.
    default_N : int, optional
        The scenario's own resolution; its relative error is reported as ``default_error``
        (measured when it is on the ladder, else NaN).
    plant : str
        Selects the assumed order (:data:`ASSUMED_ORDER`).

    Returns
    -------
    dict
        ``{"levels": [N...], "failures": {N: (message, t)}, "verdict": str,
        "metrics": {name: {"values": [...], "extrapolated", "order", "order_assumed", "note",
        "uncertainty", "errors": [...], "default_error"}}}``; a metric is extrapolated over
        the levels that finished only when every level finished (else ``note`` says why).
    """
    Ns = [lv.N for lv in levels]
    failures = {lv.N: (lv.failure, lv.failure_time_s) for lv in levels if lv.failure}
    ok = [lv for lv in levels if not lv.failure]
    if not failures:
        verdict = "every level finished"
    elif not ok:
        verdict = "every level failed"
    else:
        verdict = ("the verdict changes under refinement: failed at N = "
                   + ", ".join(str(n) for n in failures) + "; finished at N = "
                   + ", ".join(str(lv.N) for lv in ok))
    names = sorted(set().union(*(lv.metrics for lv in ok))) if ok else []
    rows = {}
    p0 = ASSUMED_ORDER.get(plant, 2.0)
    for name in names:
        vals = [lv.metrics.get(name, float("nan")) if not lv.failure else float("nan") for lv in levels]
        if failures:
            ex = Extrapolation(float("nan"), float("nan"), True, "a level failed: not extrapolated")
        else:
            ex = richardson(Ns, vals, assumed_order=p0)
        errs = [ex.error_of(v) for v in vals]
        d_err = errs[Ns.index(default_N)] if default_N in Ns else float("nan")
        rows[name] = {"values": vals, "extrapolated": ex.value, "order": ex.order,
                      "order_assumed": ex.assumed, "note": ex.note, "uncertainty": ex.uncertainty,
                      "errors": errs, "default_error": d_err}
    return {"levels": Ns, "failures": failures, "verdict": verdict, "metrics": rows,
            "timesteps_s": [lv.timestep_s for lv in levels], "walls_s": [lv.wall_s for lv in levels]}


# the metrics a report leads with (the rest follow alphabetically)
HEADLINE = ("tip_at_t1_ft", "tip_at_tf_ft", "max_abs_tip_ft", "residual_tip_rms_m",
            "observer_tip_error_at_tf_m", "control_energy_beam_N2m2s", "peak_torque.T3")


def _fmt(x: float, pct: bool = False) -> str:
    if not np.isfinite(x):
        return "—"
    return f"{100 * x:+.2f} %" if pct else f"{x:.5g}"


def markdown(tb: dict, *, scenario: str, plant: str, default_N: int, metrics=None) -> str:
    """The ladder as a Markdown report: one row per metric, values per level, the
    extrapolated value, the order and the default resolution's relative error.

    Parameters
    ----------
    tb : dict
        From :func:`table`.
    scenario, plant : str
        For the heading.
    default_N : int
        The scenario's own resolution (links or elements).
    metrics : sequence of str, optional
        Rows to show (default: :data:`HEADLINE` first, then every other metric).
    """
    unit = "links" if plant == "mujoco" else "elements"
    Ns = tb["levels"]
    names = list(metrics) if metrics else \
        [m for m in HEADLINE if m in tb["metrics"]] + sorted(m for m in tb["metrics"] if m not in HEADLINE)
    lines = [f"# Convergence of {scenario} on the {plant} plant ({unit})", "",
             f"Levels: {', '.join(map(str, Ns))} {unit}; physics steps "
             + ", ".join(f"{dt:.3g}" for dt in tb["timesteps_s"]) + " s; wall "
             + ", ".join(f"{w:.1f}" for w in tb["walls_s"]) + " s. " + tb["verdict"] + ".", "",
             "Extrapolated: Richardson through the three finest levels with the observed order "
             "(or the two finest with the assumed order, as noted). Error: (value - extrapolated) / "
             f"|extrapolated|; the scenario's default is {default_N} {unit}.", ""]
    for N, (msg, t) in tb["failures"].items():
        lines.append(f"* N = {N}: failed at t = {t:.4f} s ({msg})")
    if tb["failures"]:
        lines.append("")
    hdr = "| metric | " + " | ".join(f"N = {N}" for N in Ns) + \
        " | extrapolated | order | error at default | note |"
    lines += [hdr, "|" + "---|" * (len(Ns) + 5)]
    for name in names:
        r = tb["metrics"][name]
        order = _fmt(r["order"]) + (" (assumed)" if r["order_assumed"] and np.isfinite(r["order"]) else "")
        lines.append(f"| {name} | " + " | ".join(_fmt(v) for v in r["values"]) +
                     f" | {_fmt(r['extrapolated'])} | {order} | {_fmt(r['default_error'], pct=True)} | {r['note']} |")
    return "\n".join(lines) + "\n"


def plot(tb: dict, path, *, scenario: str, plant: str, metrics=("tip_at_t1_ft", "tip_at_tf_ft")) -> None:
    """Each metric against h^p (h = 1/N, p its order) with the extrapolated value at h = 0:
    a converged ladder is a straight line into the extrapolation.

    Parameters
    ----------
    tb : dict
        From :func:`table`.
    path : str or os.PathLike
        PNG file (written atomically).
    metrics : sequence of str
        Up to four metrics, one panel each (those absent are skipped).
    """
    from mjslew.analysis.plots import _subplots, save
    names = [m for m in metrics if m in tb["metrics"]][:4]
    if not names:
        return
    fig, axes = _subplots(len(names), figsize=(6.0, 2.6 * len(names)))
    axes = np.atleast_1d(axes)
    N = np.asarray(tb["levels"], float)
    for ax, name in zip(axes, names):
        r = tb["metrics"][name]
        p = r["order"] if np.isfinite(r["order"]) and np.isfinite(r["extrapolated"]) else 2.0
        x = (1.0 / N) ** p
        ax.plot(x, r["values"], "o-", color="tab:red", label=f"{plant}, levels {', '.join(str(int(n)) for n in N)}")
        if np.isfinite(r["extrapolated"]):
            ax.plot([0.0, x[-1]], [r["extrapolated"], r["values"][-1]], ":", color="k")
            ax.plot([0.0], [r["extrapolated"]], "k*", ms=10, label=f"extrapolated {r['extrapolated']:.4g}")
        ax.set_xlabel(f"(1/N)^{p:.2g}")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_title(f"{scenario}: convergence in {'links' if plant == 'mujoco' else 'elements'}")
    save(fig, path)
