"""Speed, as ratios measured in one run (never asserted in tests).

    python scripts/bench.py [SCENARIO]

* MuJoCo open loop (mjslew's driver: feedforward, sensor reads, failure checks) steps/s
  over the raw ``mj_step(m, d, n)`` C loop of the same model;
* linear LTV model real-time factor;
* closed loop (the compensator in ``mjcb_control``, scenario paper-fig6): compiled (numba)
  callback and readable Python callback, steps/s over the raw C loop of the *same* model;
* compensator design time (both half-intervals, both Riccati DEs, K_D), compiled and scipy
  integrator, over the wall time of the same scenario's MuJoCo closed-loop run.
"""
import sys
import time

import mujoco

from mjslew.model import mjcf
from mjslew.model import quasimodal
from mjslew import scenario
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


def design(name="paper-fig6"):
    """Design wall time (warm: plant model cached; and with the FE/quasimodal build) over the
    wall time of one MuJoCo closed-loop run of the same scenario, interleaved, best of 3."""
    from mjslew.control import compensator
    from mjslew.control.runtime import Runtime
    from mjslew.model import beam
    s = scenario.load(name)
    man = BangBang.from_scenario(s)
    chain = mjcf.build(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep)
    des = compensator.design(s)                       # loads the compiled integrator

    def loop():
        t = time.perf_counter()
        mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                              I_C=s.inertia_cm, compiled=True)
        return time.perf_counter() - t

    def timed(**kw):
        t = time.perf_counter()
        compensator.design(s, **kw)
        return time.perf_counter() - t

    def rebuilt():
        quasimodal._from_inputs.cache_clear()
        beam._modes_cached.cache_clear()
        return timed()

    loop()                                            # warm-up
    warm, cold_model, ref, cl = [], [], [], []
    for _ in range(3):                                # interleaved, so load changes hit all alike
        cl.append(loop())
        warm.append(timed())
        cold_model.append(rebuilt())
        ref.append(timed(integrator="scipy"))
    cl_b, w_b = min(cl), min(warm)
    print(f"design, scenario {s.name} (observer order {des.model.n_E}), best of 3:")
    print(f"  MuJoCo closed loop (compiled) {cl_b:9.3f} s wall")
    print(f"  design                        {w_b:9.3f} s   ratio design / closed loop {w_b / cl_b:6.3f}"
          f"   (target <= 0.25)")
    print(f"  design + FE modes, quasimodal {min(cold_model):9.3f} s   ratio {min(cold_model) / cl_b:6.3f}")
    print(f"  design, scipy solve_ivp path  {min(ref):9.3f} s   ratio {min(ref) / cl_b:6.3f}"
          f"   compiled speed-up {min(ref) / w_b:5.1f}x")


if __name__ == "__main__":
    main(*sys.argv[1:])
    closed_loop()
    design()
