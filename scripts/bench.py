"""Speed, as ratios measured in one run (never asserted in tests).

    python scripts/bench.py [SCENARIO]

* MuJoCo open loop (mjslew's driver: feedforward, sensor reads, failure checks) steps/s
  over the raw ``mj_step(m, d, n)`` C loop of the same model;
* linear LTV model (compiled, :mod:`mjslew.plants.linear_kernels`): open loop steps/s over the
  raw ``mj_step`` rate of the same scenario's MuJoCo model (target >= 20x), and the paper-fig6
  closed loop over the MuJoCo closed loop with the compiled callback (target >= 5x);
* closed loop (the compensator in ``mjcb_control``, scenario paper-fig6): compiled (numba)
  callback and readable Python callback, steps/s over the raw C loop of the *same* model;
* compensator design time (both half-intervals, both Riccati DEs, K_D).
"""
import sys
import time

import mujoco

from mjslew.model import mjcf
from mjslew.model import quasimodal
from mjslew import maneuvers, scenario
from mjslew.maneuvers import BangBang
from mjslew.plants import linear as lin
from mjslew.plants import mujoco as mjsim
from mjslew.plants.common import time_grid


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
    sim_s = grid.t[-1]
    print(f"scenario {s.name}: {chain.links} links, dt = {chain.timestep:.3g} s, {grid.n_steps} steps "
          f"({sim_s:.2f} s simulated), best of 3")
    print(f"  raw mj_step C loop           {raw_b:10.0f} steps/s   {raw_b * chain.timestep:6.1f}x real time")
    print(f"  mjslew open loop (MuJoCo)    {ol_b:10.0f} steps/s   {ol_b * chain.timestep:6.1f}x real time")
    print(f"  ratio open-loop / raw        {ol_b / raw_b:10.3f}")
    linear_open_loop(name)
    linear_closed_loop()


def linear_open_loop(name="paper"):
    """Compiled linear plant, open loop, over the raw mj_step rate of the scenario's own model."""
    s = scenario.load(name)
    man = maneuvers.from_scenario(s)
    chain = mjcf.build(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep)
    plant = lin.LinearPlant(quasimodal.from_scenario(s), man)
    kw = dict(scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    lin.simulate(plant, grid, **kw)                                       # compile / warm up
    raw, fast = [], []
    for _ in range(5):                       # interleaved, so load changes hit both alike
        raw.append(raw_steps_per_s(chain.model, grid.n_steps))
        fast.append(grid.n_steps / lin.simulate(plant, grid, **kw).meta["wall_s"])
    ref = grid.n_steps / lin.simulate(plant, grid, compiled=False, **kw).meta["wall_s"]
    raw_b, fast_b = max(raw), max(fast)
    print(f"linear plant, open loop, scenario {s.name} (N = {plant.N}, {grid.n_steps} steps, best of 5):")
    print(f"  raw mj_step C loop           {raw_b:10.0f} steps/s   {raw_b * chain.timestep:6.1f}x real time")
    print(f"  linear, compiled             {fast_b:10.0f} steps/s   {fast_b * chain.timestep:6.1f}x real time")
    print(f"  ratio linear / raw mj_step   {fast_b / raw_b:10.1f}   (target >= 20)")
    print(f"  linear, NumPy reference      {ref:10.0f} steps/s   ratio compiled / NumPy {fast_b / ref:.0f}")


def linear_closed_loop(name="paper-fig6"):
    """Compiled linear closed loop (fastcb.step_y inside the numba loop) over the MuJoCo closed loop."""
    from mjslew.control import compensator
    from mjslew.control.runtime import Runtime
    s = scenario.load(name)
    man = BangBang.from_scenario(s)
    chain = mjcf.build(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep)
    des = compensator.design(s)
    plant = lin.LinearPlant(quasimodal.from_scenario(s), man)
    kw = dict(scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    lin.simulate(plant, grid, controller=Runtime(des, dt=grid.dt), **kw)  # compile / warm up
    mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                          I_C=s.inertia_cm, compiled=True)
    mj, fast = [], []
    for _ in range(3):                       # interleaved, so load changes hit both alike
        tr = mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                                   I_C=s.inertia_cm, compiled=True)
        mj.append(tr.meta["steps_per_s"])
        tr = lin.simulate(plant, grid, controller=Runtime(des, dt=grid.dt), **kw)
        fast.append(grid.n_steps / tr.meta["wall_s"])
    tr = lin.simulate(plant, grid, controller=Runtime(des, dt=grid.dt), compiled=False, **kw)
    py = grid.n_steps / tr.meta["wall_s"]
    mj_b, fast_b = max(mj), max(fast)
    print(f"linear plant, closed loop, scenario {s.name} (observer order {des.model.n_E}, best of 3):")
    print(f"  MuJoCo, compiled callback    {mj_b:10.0f} steps/s   {mj_b * chain.timestep:6.1f}x real time")
    print(f"  linear, compiled loop        {fast_b:10.0f} steps/s   {fast_b * chain.timestep:6.1f}x real time")
    print(f"  ratio linear / MuJoCo        {fast_b / mj_b:10.1f}   (target >= 5)")
    print(f"  linear, NumPy + Runtime.step {py:10.0f} steps/s   ratio compiled / Python {fast_b / py:.0f}")


def closed_loop(name="paper-fig6"):
    from mjslew.control import compensator
    from mjslew.control.runtime import Runtime
    s = scenario.load(name)
    man = BangBang.from_scenario(s)
    chain = mjcf.build(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep)
    des = compensator.design(s)
    mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                          I_C=s.inertia_cm, compiled=True)                  # compile / warm up
    raw, fast = [], []
    for _ in range(3):                       # interleaved, so load changes hit both alike
        raw.append(raw_steps_per_s(chain.model, grid.n_steps))
        tr = mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                                   I_C=s.inertia_cm, compiled=True)
        fast.append(tr.meta["steps_per_s"])
    tr = mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name, I_C=s.inertia_cm)
    py = tr.meta["steps_per_s"]
    raw_b, fast_b = max(raw), max(fast)
    print(f"closed loop, scenario {s.name} ({len(s.actuators.positions)} actuators, "
          f"{len(s.sensors.positions)} sensor pairs, observer order {des.model.n_E}):")
    print(f"  raw mj_step C loop           {raw_b:10.0f} steps/s   {raw_b * chain.timestep:6.1f}x real time")
    print(f"  compiled callback            {fast_b:10.0f} steps/s   {fast_b * chain.timestep:6.1f}x real time")
    print(f"  ratio compiled / raw         {fast_b / raw_b:10.3f}   (target >= 0.8)")
    print(f"  Python callback              {py:10.0f} steps/s   {py * chain.timestep:6.1f}x real time"
          f"   ratio {py / raw_b:.3f}")
    print(f"  design (paper-fig6)          {compensator.bench_design('paper-fig6'):10.3f} s (best of 3)")


if __name__ == "__main__":
    main(*sys.argv[1:])
    closed_loop()
