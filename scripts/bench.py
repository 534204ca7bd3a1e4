"""Speed, as ratios measured in one run (never asserted in tests).

    python scripts/bench.py [SCENARIO]

* MuJoCo open loop (mjslew's driver: feedforward, sensor reads, failure checks) steps/s
  over the raw ``mj_step(m, d, n)`` C loop of the same model;
* linear LTV model real-time factor.
"""
import sys
import time

import mujoco

from mjslew import mjcf, quasimodal, scenario
from mjslew.maneuver import BangBang
from mjslew.simulate import linear as lin
from mjslew.simulate import mujoco as mjsim
from mjslew.simulate.common import time_grid


def raw_steps_per_s(model, n):
    d = mujoco.MjData(model)
    mujoco.mj_step(model, d, 100)
    t = time.perf_counter()
    mujoco.mj_step(model, d, n)
    return n / (time.perf_counter() - t)


def main(name="paper"):
    s = scenario.load(name)
    man = BangBang.from_scenario(s)
    chain = mjcf.build(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep)
    raw = [raw_steps_per_s(chain.model, grid.n_steps) for _ in range(3)]
    ol = []
    for _ in range(3):
        tr = mjsim.simulate(chain, man, grid, scenario=s.name, I_C=s.inertia_cm)
        ol.append(tr.meta["steps_per_s"])
    raw_b, ol_b = max(raw), max(ol)
    plant = lin.LinearPlant(quasimodal.from_scenario(s), man)
    t = time.perf_counter()
    lin.simulate(plant, grid, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    lin_wall = time.perf_counter() - t
    sim_s = grid.t[-1]
    print(f"scenario {s.name}: {chain.links} links, dt = {chain.timestep:.3g} s, {grid.n_steps} steps "
          f"({sim_s:.2f} s simulated), best of 3")
    print(f"  raw mj_step C loop           {raw_b:10.0f} steps/s   {raw_b * chain.timestep:6.1f}x real time")
    print(f"  mjslew open loop (MuJoCo)    {ol_b:10.0f} steps/s   {ol_b * chain.timestep:6.1f}x real time")
    print(f"  ratio open-loop / raw        {ol_b / raw_b:10.3f}")
    print(f"  linear LTV model (RK4 @ dt)  {grid.n_steps / lin_wall:10.0f} steps/s   {sim_s / lin_wall:6.1f}x real time")


if __name__ == "__main__":
    main(*sys.argv[1:])
