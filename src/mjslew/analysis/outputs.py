"""What a run leaves in its folder: trajectories (.npz), summary.json, tip/hub/effort plots."""

from __future__ import annotations

import os
import signal

__all__ = ["write_run_outputs", "effort_png", "run_title"]


def write_run_outputs(res, out):
    """Trajectories, summary.json and PNG plots of a run; every file written atomically.

    ``out`` is the temporary run folder of :func:`mjslew.io.output_dir` (its manifest lists
    every file written here).  Files:

    * ``trajectory_<plant>.npz``: every plant that finished, and the trajectory up to the
      failure of one that did not (``RunResult.partial``; its ``meta["failed"]`` says why);
    * ``summary.json``: :attr:`RunResult.summary` (``"failures"`` names the failed plants);
    * ``tip.png`` (tip displacement [ft]), ``hub.png`` (hub angle [deg]) and ``effort.png``
      (hub torque and beam torques [N m] against t), every plant on one axis; the titles
      name the scenario, the maneuver and the controller.
    """
    from mjslew.analysis import pngplot               # Pillow, not matplotlib: ~50 ms, not ~0.6 s
    from mjslew.io import write_json
    from mjslew.maneuvers import from_scenario
    out.mkdir(parents=True, exist_ok=True)
    man = from_scenario(res.scenario)                 # the slew actually flown (any maneuver.kind)
    t1 = getattr(man, "t1", None)
    drawn = {**(res.partial or {}), **res.trajectories}
    drawn = {p: drawn[p] for p in ("linear", "mujoco", "fe") if p in drawn} | \
        {p: tr for p, tr in drawn.items() if p not in ("linear", "mujoco", "fe")}
    for name, tr in drawn.items():
        tr.save(out / f"trajectory_{name}.npz")
        _fault_injection("write")
    title = run_title(res.scenario, man)
    if drawn:
        pngplot.tip_png(out / "tip.png", drawn, t1=t1, tf=man.tf, title=title)
        pngplot.hub_png(out / "hub.png", drawn, t1=t1, tf=man.tf, title=title)
        effort_png(out / "effort.png", drawn, t1=t1, tf=man.tf, title=title)
    write_json(out / "summary.json", {"scenario": res.scenario.name, "t1_s": t1, "tf_s": man.tf,
                                      **res.summary})


def run_title(s, man) -> str:
    """A plot title naming the scenario, the maneuver (kind, angle, peak acceleration, t_f) and the controller."""
    m = s.maneuver
    kind = getattr(man, "kind", None) or m.kind
    c = getattr(man, "c", None)
    acc = f", c = {c:.3g} rad/s\u00b2" if isinstance(c, (int, float)) else ""
    if s.controller is None:
        ctl = "open loop"
    else:
        k = s.controller.kind
        ctl = f"controller {k.rpartition(':')[2] if ':' in k else k}"
    return f"{s.name}: {m.angle_deg:g}\u00b0 {kind} slew{acc}, t_f = {man.tf:.4g} s; {ctl}"


# beam actuators' colours (matplotlib's tab10 after blue and red); plants by line style
_ACT_COLORS = ((44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75), (227, 119, 194),
               (127, 127, 127), (188, 189, 34), (23, 190, 207))
_PLANT_STYLE = {"linear": "--", "mujoco": "-", "fe": ":"}


def effort_png(path, trajs: dict, *, t1, tf, title: str = "") -> None:
    """effort.png: the control effort of every plant against t [s].

    Top: the hub torque T3 [N m] (the feedforward I_C Omega0' plus the controller's
    perturbation, as applied); bottom, when the beam has actuators: each beam torque T_e,i
    [N m] (one colour per actuator, one line style per plant: linear dashed, MuJoCo solid,
    FE dotted).
    """
    from mjslew.analysis import pngplot as pp
    hub = [pp.Series(tr.t, tr.controls[:, 2], pp.COLORS.get(n, (0, 0, 0)), _PLANT_STYLE.get(n, "-"), 1.0, n)
           for n, tr in trajs.items()]
    marks = [(t1, "t", "1"), (tf, "t", "f")]
    panels = [pp.Panel(hub, "hub torque T\u2083 [N m]", marks, legend=True, title=title)]
    beam = []
    for n, tr in trajs.items():
        for j in range(tr.controls.shape[1] - 3):
            beam.append(pp.Series(tr.t, tr.controls[:, 3 + j], _ACT_COLORS[j % len(_ACT_COLORS)],
                                  _PLANT_STYLE.get(n, "-"), 1.0, f"{n} T_e{j + 1}"))
    if beam:
        panels.append(pp.Panel(beam, "beam torques T_e [N m]", marks, legend=len(beam) <= 8))
    pp.write_png(path, panels, size_in=(7.0, 5.0 if beam else 3.6))


def _fault_injection(where: str) -> None:
    """Test hook: ``MJSLEW_FAULT=kill@write`` (or ``term@write``) kills this process here."""
    spec = os.environ.get("MJSLEW_FAULT", "")
    if spec in (f"kill@{where}", f"term@{where}"):
        os.kill(os.getpid(), signal.SIGKILL if spec.startswith("kill") else signal.SIGTERM)
