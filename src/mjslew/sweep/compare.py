"""``mjslew compare``: the paper's compensator next to what a practitioner would fly instead.

Every method flies the same spacecraft, the same slew angle and the same peak commanded hub
acceleration c (so the same feedforward hub-torque budget I_C c; closed-loop methods add
their perturbation torques, which the table reports) on both plants:

* open loop: the unshaped bang-bang (eq. 10), ZV / ZVD / EI shapers on mode 1, ZVD on modes
  1-2 (Singer & Seering 1990), the time-optimal flexible bang-bang and its robust variant
  (Singh, Kabamba & McClamroch 1989), a smooth (versine) command — each when its maneuver kind
  is registered;
* closed loop on the bang-bang: a time-invariant LQG on the non-rotating model
  (``controller.kind = "lqg"``) and the paper's compensator (``"paper"``).

``--set`` overrides apply to every method; a ``[loop]`` table (noise, delay, sampling, ...)
acts on the closed-loop methods, and a ``[truth]`` table is the truth plant the band is taken
around.

The robustness band flies each method again on a truth plant with beam.EI scaled by
1 -+ ``band`` (the design keeps the nominal model) and reports the range of the MuJoCo
residual tip RMS.  The points run through the sweep engine (process pool or Dask), so rows
are durable and a rerun resumes; ``DIR/compare.md`` and ``DIR/compare.png`` are the result.
"""

from __future__ import annotations

import math
from pathlib import Path

from mjslew.errors import ScenarioError

__all__ = ["METHODS", "OWN", "available_methods", "own_method", "points", "run_compare", "write_compare"]

# name -> (maneuver overrides, controller kind or None for open loop)
METHODS = {
    "bang-bang": ({"kind": "bang-bang"}, None),
    "ZV": ({"kind": "zv", "shaper_modes": [1]}, None),
    "ZVD": ({"kind": "zvd", "shaper_modes": [1]}, None),
    "EI": ({"kind": "ei", "shaper_modes": [1]}, None),
    "ZVD modes 1-2": ({"kind": "zvd", "shaper_modes": [1, 2]}, None),
    "time-optimal": ({"kind": "time-optimal", "shaper_modes": [1]}, None),
    "time-optimal robust": ({"kind": "time-optimal-robust", "shaper_modes": [1]}, None),
    "smooth": ({"kind": "smooth"}, None),
    "LQG (non-rotating)": ({"kind": "bang-bang"}, "lqg"),
    "paper compensator": ({"kind": "bang-bang"}, "paper"),
}


def available_methods() -> list:
    """The methods whose maneuver kind and controller kind are registered in this install."""
    from mjslew.controllers import kinds as controller_kinds
    from mjslew.maneuvers import kinds as maneuver_kinds
    mk, ck = set(maneuver_kinds()), set(controller_kinds())
    return [n for n, (m, c) in METHODS.items() if m["kind"] in mk and (c is None or c in ck)]


OWN = "scenario controller"         # --methods name of the scenario's own controller
_BASELINE_KINDS = {c for _, c in METHODS.values() if c is not None} | {"none"}


def own_method(s):
    """The method name of scenario ``s``'s own controller (``"Name (scenario)"``), or None.

    A scenario whose ``[controller]`` is not one of the baselines' kinds (``paper``, ``lqg``,
    ``none``) - a user's ``FILE.py:Name``, a ``module:Name`` or a plug-in - brings its own
    method to the comparison: flown as the scenario gives it (its maneuver, its ``[loop]``).
    """
    if s.controller is None or s.controller.kind in _BASELINE_KINDS:
        return None
    kind = s.controller.kind
    return f"{kind.rpartition(':')[2] or kind} (scenario)"


def _baseline_controller(base_ctl, kind: str):
    """The ``[controller]`` table of a closed-loop baseline ``kind`` from the scenario's.

    The paper compensator's switches (accommodation, rigid, ...) carry over; ``params`` (a
    controller's own free-form settings) only to the same kind: a user controller's params
    mean nothing to the LQG or the paper's compensator.
    """
    import dataclasses
    return dataclasses.replace(base_ctl, kind=kind, params=dict(base_ctl.params) if base_ctl.kind == kind else {})


def points(source: str, overrides=(), methods=None, band: float = 0.1) -> list:
    """Resolved points: every method at nominal truth and, with ``band`` > 0, at EI x (1 -+ band).

    A scenario with its own controller (:func:`own_method`) adds that method (by default, or
    when ``methods`` names it, or :data:`OWN`); the baselines get none of its ``params``.

    Raises
    ------
    ScenarioError
        An unknown method, a band outside [0, 0.5], or a scenario that does not validate.
    """
    from mjslew import scenario as scn
    from mjslew.sweep.spec import Point, scenario_hash
    methods_given = methods is not None
    if not (0.0 <= band <= 0.5):
        raise ScenarioError(f"--band = {band!r}: must lie in [0, 0.5] (a relative error of beam.EI)")
    base = scn.load(source, list(overrides))
    own = own_method(base)
    if own is not None and methods_given:
        wanted = [m for m in methods if m in (own, OWN)]
        methods = [m for m in methods if m not in (own, OWN)]
    for m in (methods if methods is not None else []):
        if m not in METHODS:
            raise ScenarioError(f"--methods {m!r}: unknown; known: {', '.join(METHODS)}"
                                + (f", {OWN!r} (the scenario's controller)" if own is not None else ""))
    avail = available_methods()
    methods = list(methods) if methods else ([] if own is not None and methods_given else avail)
    for m in methods:
        if m not in avail:
            raise ScenarioError(f"--methods {m!r}: its maneuver or controller kind is not registered here")
    if own is not None and (not methods_given or wanted):
        methods.append(own)
    if not methods:
        raise ScenarioError("--methods: names no method")
    if own is not None and own in methods:              # the user's code found before any work (as a sweep's)
        from mjslew.controllers import resolve
        try:
            resolve(base.controller.kind)
        except ScenarioError as err:
            raise ScenarioError(f"compare method {own!r}: {err}") from None
    base_ctl = base.controller or scn.Controller()      # the closed-loop methods' table
    scales = [1.0] + ([1.0 - band, 1.0 + band] if band > 0 else [])
    import dataclasses
    out = []
    for m in methods:
        if m == own:                                    # the scenario as given: its controller, maneuver, loop
            man_over, ctl_table, loop = {}, base.controller, base.loop
        else:
            man_over, ctl = METHODS[m]
            ctl_table = None if ctl is None else _baseline_controller(base_ctl, ctl)
            loop = None if ctl is None else base.loop                     # [loop] acts on closed loops only
        for e in scales:
            man = dataclasses.replace(base.maneuver, **{k: tuple(v) if isinstance(v, list) else v
                                                        for k, v in man_over.items()})
            truth = base.truth or scn.Truth()
            truth = dataclasses.replace(truth, EI_scale=truth.EI_scale * e)      # the band on top of any [truth]
            s = base.replace(maneuver=man, name=f"compare-{m}", controller=ctl_table,
                             truth=None if truth == scn.Truth() else truth, loop=loop)
            try:
                s = scn.validate(s)
            except ScenarioError as err:
                raise ScenarioError(f"compare method {m!r}: {err}") from None
            out.append(Point(index=len(out), values={"method": m, "truth.EI_scale": e}, scenario=s,
                             hash=scenario_hash(s)))
    return out


def run_compare(source: str, out, *, overrides=(), methods=None, band: float = 0.1, executor=None,
                quiet: bool = False, plants=("linear", "mujoco")):
    """Fly every method on both plants into ``out`` and write ``compare.md`` / ``compare.png``.

    Returns the :class:`mjslew.sweep.engine.Outcome` (its ``report_path`` is compare.md).
    """
    from mjslew.sweep import engine
    pts = points(source, overrides, methods, band)
    text = (f'# mjslew compare {source} ' + " ".join(f"--set {o}" for o in overrides) + "\n"
            + f'scenario = "{source}"\nband = {band}\nmethods = [' + ", ".join(f'"{p.values["method"]}"'
                                                                           for p in pts if p.values["truth.EI_scale"] == 1.0) + "]\n")
    return engine.execute(pts, out, plants=plants, label=f"compare {source}", files={"compare.toml": text},
                          executor=executor, quiet=quiet, diagnostics=False,
                          finish=lambda rows, d: write_compare(pts, rows, d, plants=plants, band=band,
                                                               source=source, overrides=overrides))


def _f(v, fmt="{:.3g}"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return fmt.format(v)


def write_compare(pts, rows, out, *, plants=("linear", "mujoco"), band=0.1, source="", overrides=()) -> Path:
    """``compare.md`` (one table, per method and plant) and ``compare.png``; returns the .md path."""
    from mjslew import maneuvers
    from mjslew.io import write_text
    out = Path(out)
    by = {(r["method"], r["truth.EI_scale"]): r for r in rows}
    methods = [p.values["method"] for p in pts if p.values["truth.EI_scale"] == 1.0]
    slew = {p.values["method"]: maneuvers.from_scenario(p.scenario).tf for p in pts
            if p.values["truth.EI_scale"] == 1.0}
    s0 = pts[0].scenario
    lines = ["# Baselines on both plants", "",
             f"Scenario `{source}`" + "".join(f" `--set {o}`" for o in overrides) + "; every method: slew angle "
             f"{s0.maneuver.angle_deg:g} deg, peak commanded hub acceleration c = {s0.maneuver.accel:.4g} rad/s^2 "
             f"(feedforward budget I_C c = {s0.inertia_cm * s0.maneuver.accel:.4g} N m). Settling: |tip| within "
             "0.01 ft to the end of the run (simulated to t_f + maneuver.post_s)."
             + (f" Band: MuJoCo residual RMS with beam.EI x (1 -+ {band:g}) on the truth plant only (the design "
                "keeps the nominal model)." if band else "")
             + (" The scenario's [loop] acts on the closed-loop methods."
                if any(p.scenario.loop is not None for p in pts) else ""), "",
             "| method | plant | slew time [s] | peak tip [ft] | tip at t_f [ft] | settling [s] | residual RMS [ft] "
             "| peak hub torque [N m] | peak beam torque [N m] | beam control energy [N² m² s] | band: residual RMS [ft] |",
             "|---" * 11 + "|"]
    for m in methods:
        r = by.get((m, 1.0))
        if r is None:
            continue
        for p in plants:
            if r.get("status") == "diverged" and r.get("failed_plant") == p:
                lines.append(f"| {m} | {p} | {slew[m]:.3g} | diverged at t = {_f(r.get('t_fail'))} s | | | | | | | |")
                continue
            if r.get("status") not in ("ok", "diverged"):
                lines.append(f"| {m} | {p} | {slew[m]:.3g} | {r.get('status')}: {str(r.get('message'))[:80]} | | | | | | | |")
                continue
            g = lambda k: r.get(f"{p}.{k}")  # noqa: E731
            bandtxt = ""
            if p == "mujoco" and band:
                vals, div = [], False
                for e in (1.0 - band, 1.0 + band):
                    rb = by.get((m, e))
                    if rb is None:
                        continue
                    if rb.get("failed_plant") == "mujoco":
                        div = True
                    elif rb.get("mujoco.residual_tip_rms_ft") is not None:
                        vals.append(rb["mujoco.residual_tip_rms_ft"])
                bandtxt = ("diverges" if div else "") + (f"{min(vals):.3g}–{max(vals):.3g}" if vals and not div else "")
            lines.append(f"| {m} | {p} | {slew[m]:.3g} | {_f(g('max_abs_tip_ft'))} | {_f(g('tip_at_tf_ft'))} | "
                         f"{_f(g('settling_time_s'))} | {_f(g('residual_tip_rms_ft'))} | {_f(g('peak_hub_torque_Nm'))} | "
                         f"{_f(g('peak_beam_torque_Nm'))} | {_f(g('control_energy_beam_N2m2s'))} | {bandtxt} |")
    lines += ["", "![compare](compare.png)", ""]
    _plot(methods, by, plants, slew, band, out / "compare.png")
    path = out / "compare.md"
    write_text(path, "\n".join(lines))
    return path


def _plot(methods, by, plants, slew, band, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from mjslew.io import atomic_path
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.45 * len(methods) + 1.8))
    y = np.arange(len(methods))
    h = 0.38
    for j, p in enumerate(plants):
        res = [by.get((m, 1.0), {}).get(f"{p}.residual_tip_rms_ft") for m in methods]
        st = [by.get((m, 1.0), {}).get(f"{p}.settling_time_s") for m in methods]
        res = [np.nan if v is None else v for v in res]
        st = [np.nan if v is None else v for v in st]
        axes[0].barh(y + (j - 0.5) * h, res, h, label=p, log=True)
        axes[1].barh(y + (j - 0.5) * h, st, h, label=p)
        if p == "mujoco" and band:
            lo, hi = [], []
            for m, v in zip(methods, res):
                vs = [by.get((m, e), {}).get("mujoco.residual_tip_rms_ft") for e in (1 - band, 1 + band)]
                vs = [x for x in vs if x is not None]
                lo.append(v - min(vs) if vs and v == v else 0)
                hi.append(max(vs) - v if vs and v == v else 0)
            axes[0].errorbar(res, y + 0.5 * h, xerr=[np.maximum(lo, 0), np.maximum(hi, 0)], fmt="none",
                             ecolor="k", capsize=3, label=f"EI ±{band:g} (MuJoCo)")
    axes[1].scatter([slew[m] for m in methods], y, marker="|", color="k", s=200, label="slew time t_f")
    for i, m in enumerate(methods):
        if all(by.get((m, 1.0), {}).get(f"{p}.settling_time_s") is None for p in plants):
            axes[1].text(slew[m], i, "  not settled within the run", va="center", fontsize=7)
    for ax, title in ((axes[0], "residual tip RMS after t_f [ft]"), (axes[1], "settling to 0.01 ft [s]")):
        ax.set_yticks(y, methods)
        ax.invert_yaxis()
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
