"""What a run leaves in its folder: trajectories (.npz), summary.json, tip/hub plots."""

from __future__ import annotations

import os
import signal

__all__ = ["write_run_outputs"]


def write_run_outputs(res, out):
    """Trajectories, summary.json and PNG plots of a run; every file written atomically."""
    from mjslew.analysis import pngplot               # Pillow, not matplotlib: ~50 ms, not ~0.6 s
    from mjslew.io import write_json
    from mjslew.maneuvers import from_scenario
    out.mkdir(parents=True, exist_ok=True)
    man = from_scenario(res.scenario)                 # the slew actually flown (any maneuver.kind)
    t1 = getattr(man, "t1", None)
    for name, tr in res.trajectories.items():
        tr.save(out / f"trajectory_{name}.npz")
        _fault_injection("write")
    m = res.scenario.maneuver
    title = f"{res.scenario.name}: {m.angle_deg:g} deg {m.kind} slew, c = {m.accel:.3g} rad/s^2"
    pngplot.tip_png(out / "tip.png", res.trajectories, t1=t1, tf=man.tf, title=title)
    pngplot.hub_png(out / "hub.png", res.trajectories, t1=t1, tf=man.tf, title=title)
    write_json(out / "summary.json", {"scenario": res.scenario.name, "t1_s": t1, "tf_s": man.tf,
                                      **res.summary})


def _fault_injection(where: str) -> None:
    """Test hook: ``MJSLEW_FAULT=kill@write`` (or ``term@write``) kills this process here."""
    spec = os.environ.get("MJSLEW_FAULT", "")
    if spec in (f"kill@{where}", f"term@{where}"):
        os.kill(os.getpid(), signal.SIGKILL if spec.startswith("kill") else signal.SIGTERM)
