"""What a run leaves in its folder: trajectories (.npz), summary.json, tip/hub plots."""

from __future__ import annotations

import os
import signal

__all__ = ["write_run_outputs"]


def write_run_outputs(res, out):
    """Trajectories, summary.json and PNG plots of a run; every file written atomically."""
    from mjslew.analysis import plots
    from mjslew.io import write_json
    from mjslew.maneuvers import BangBang
    out.mkdir(parents=True, exist_ok=True)
    man = BangBang.from_scenario(res.scenario)
    for name, tr in res.trajectories.items():
        tr.save(out / f"trajectory_{name}.npz")
        _fault_injection("write")
    title = f"{res.scenario.name}: {res.scenario.maneuver.angle_deg:g} deg slew, c = {man.c:.3g} rad/s^2"
    plots.save(plots.tip_plot(res.trajectories, t1=man.t1, tf=man.tf, title=title), out / "tip.png")
    plots.save(plots.hub_plot(res.trajectories, t1=man.t1, tf=man.tf, title=title), out / "hub.png")
    write_json(out / "summary.json", {"scenario": res.scenario.name, "t1_s": man.t1, "tf_s": man.tf,
                                      **res.summary})


def _fault_injection(where: str) -> None:
    """Test hook: ``MJSLEW_FAULT=kill@write`` (or ``term@write``) kills this process here."""
    spec = os.environ.get("MJSLEW_FAULT", "")
    if spec in (f"kill@{where}", f"term@{where}"):
        os.kill(os.getpid(), signal.SIGKILL if spec.startswith("kill") else signal.SIGTERM)
