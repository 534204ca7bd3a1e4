"""Links vs frequency error vs stable timestep vs speed, for models/README.md.

    python scripts/convergence_table.py [SCENARIO]
"""
import sys
import time

import mujoco
import numpy as np

from mjslew.model import beam
from mjslew.model import mjcf
from mjslew import scenario


def raw_rtf(model, seconds=3.0):
    d = mujoco.MjData(model)
    n = int(seconds / model.opt.timestep)
    mujoco.mj_step(model, d, 200)
    t = time.perf_counter()
    mujoco.mj_step(model, d, n)
    return n * model.opt.timestep / (time.perf_counter() - t)


def main(name="paper"):
    s = scenario.load(name)
    ms = beam.modes(beam.HubBeam.from_scenario(s), s.model.n_modes, s.model.n_elements)
    print("| links | plain: max err modes 1-7 | calibrated: max err | calibrated: min slope MAC (mode) "
          "| stiffest mode | dt (0.6 x 2/omega_max) | raw real-time factor (with damping) |")
    print("|---|---|---|---|---|---|---|")
    for n in (8, 12, 16, 20, 24, 32):
        p = mjcf.build(s, links=n, rule="plain")
        c = mjcf.build(s, links=n, rule="calibrated")
        ep = np.max(np.abs(p.frequencies_hz[:7] / p.target_hz - 1))
        ec = np.max(np.abs(c.frequencies_hz[:7] / c.target_hz - 1))
        mac = mjcf.slope_mac(c, ms)
        print(f"| {n} | {100 * ep:.2f} % | {100 * ec:.1e} % | {mac.min():.4f} ({np.argmin(mac) + 1}); "
              f"modes 1-3 >= {mac[:3].min():.4f} | {c.frequencies_hz.max():.0f} Hz | {c.timestep:.3g} s "
              f"| {raw_rtf(c.model):.0f} |")


if __name__ == "__main__":
    main(*sys.argv[1:])
