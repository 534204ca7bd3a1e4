"""Speed, as ratios measured in one run (never asserted in tests).

    python scripts/bench.py [SCENARIO]

* MuJoCo open loop (mjslew's driver: feedforward, sensor reads, failure checks) steps/s
  over the raw ``mj_step(m, d, n)`` C loop of the same model;
* linear LTV model (compiled, :mod:`mjslew.plants.linear_kernels`): open loop steps/s over the
  raw ``mj_step`` rate of the same scenario's MuJoCo model (target >= 20x), and the paper-fig6
  closed loop over the MuJoCo closed loop with the compiled callback (target >= 5x);
* closed loop (the compensator in ``mjcb_control``, scenario paper-fig6): compiled (numba)
  callback and readable Python callback, steps/s over the raw C loop of the *same* model;
* compensator design time (both half-intervals, both Riccati DEs, K_D), compiled and scipy
  integrator, over the wall time of the same scenario's MuJoCo closed-loop run;
* affordability of a converged truth (``python scripts/bench.py affordability``, also at the
  end of a full run): the wall per simulated second of the paper-fig6 closed loop on the old
  16-link default, the 48-link default that meets the 5 % criterion, 64 links, MuJoCo's
  ``discrete`` (implicit in stiffness) and ``implicitfast`` at larger steps, and the FE plant,
  each with its numerical damping of modes 1-7 from free decay against the scenario's zeta.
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


def raw_steps_per_s(model, n, torque=0.0):
    """Raw ``mj_step(m, d, n)`` rate [steps/s] of an MjModel, or of a Chain's stepped model
    (``sim_model`` with its physics: the compiled passive damping under Euler).

    ``torque`` [N m] on T3 keeps the chain moving: a step of the chain at rest is ~12 %
    cheaper than one in motion (measured; the trigonometry of zero angles), so a ratio
    against a resting raw loop understates a driver that flies a slew.
    """
    if isinstance(model, mjcf.Chain):
        chain = model
        d = mujoco.MjData(chain.sim_model)
        with mjsim.physics(chain, d):
            return _raw(chain.sim_model, d, n, torque)
    return _raw(model, mujoco.MjData(model), n, torque)


def _raw(model, d, n, torque=0.0):
    d.ctrl[model.actuator("T3").id] = torque
    mujoco.mj_step(model, d, 100)
    t = time.perf_counter()
    mujoco.mj_step(model, d, n)
    return n / (time.perf_counter() - t)


def legacy_chain(s):
    """v0.2's truth-plant step for comparisons: the complete model stepped as is (16 dense
    eigen-decomposition tendon dampers, the angle tendons and their 32 sensors)."""
    import dataclasses
    ch = mjcf.build(s, damping_form="tendons", tendon_factor="eigh")
    return dataclasses.replace(ch, sim_model=ch.model)


def main(name="paper"):
    truth_open_loop(name)
    linear_open_loop(name)
    linear_closed_loop()


def truth_open_loop(name="paper", reps=5):
    """MuJoCo open loop: mjslew's driver (compiled recorder, chunked failure checks) over the
    raw mj_step C loop of the same stepped model under the slew's hub torque I_C c,
    interleaved, best of ``reps``."""
    s = scenario.load(name)
    man = BangBang.from_scenario(s)
    chain = mjcf.build(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep)
    mjsim.simulate(chain, man, grid, scenario=s.name, I_C=s.inertia_cm)      # load the callbacks
    raw, ol = [], []
    for _ in range(reps):
        raw.append(raw_steps_per_s(chain, grid.n_steps, torque=s.inertia_cm * man.c))
        ol.append(mjsim.simulate(chain, man, grid, scenario=s.name, I_C=s.inertia_cm).meta["steps_per_s"])
    raw_b, ol_b = max(raw), max(ol)
    sim_s = grid.t[-1]
    print(f"scenario {s.name}: {chain.links} links, dt = {chain.timestep:.3g} s, {grid.n_steps} steps "
          f"({sim_s:.2f} s simulated), damping {chain.damping_form}, best of {reps}")
    print(f"  raw mj_step C loop           {raw_b:10.0f} steps/s   {raw_b * chain.timestep:6.1f}x real time")
    print(f"  mjslew open loop (MuJoCo)    {ol_b:10.0f} steps/s   {ol_b * chain.timestep:6.1f}x real time")
    print(f"  ratio open-loop / raw        {ol_b / raw_b:10.3f}   (target >= 0.9)")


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
    for _ in range(5):                       # interleaved, so load changes hit both alike
        tr = mjsim.simulate_closed(chain, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                                   I_C=s.inertia_cm, compiled=True)
        mj.append(tr.meta["steps_per_s"])
        tr = lin.simulate(plant, grid, controller=Runtime(des, dt=grid.dt), **kw)
        fast.append(grid.n_steps / tr.meta["wall_s"])
    tr = lin.simulate(plant, grid, controller=Runtime(des, dt=grid.dt), compiled=False, **kw)
    py = grid.n_steps / tr.meta["wall_s"]
    mj_b, fast_b = max(mj), max(fast)
    print(f"linear plant, closed loop, scenario {s.name} (observer order {des.model.n_E}, best of 5):")
    print(f"  MuJoCo, compiled callback    {mj_b:10.0f} steps/s   {mj_b * chain.timestep:6.1f}x real time")
    print(f"  linear, compiled loop        {fast_b:10.0f} steps/s   {fast_b * chain.timestep:6.1f}x real time")
    print(f"  ratio linear / MuJoCo        {fast_b / mj_b:10.1f}   (target >= 5)")
    print(f"  linear, NumPy + Runtime.step {py:10.0f} steps/s   ratio compiled / Python {fast_b / py:.0f}")


def closed_loop(name="paper-fig6", reps=25):
    """MuJoCo closed loop (compiled callback): today's step (passive damping, joint-state
    angles) against v0.2's (tendon dampers and angle tendons, :func:`legacy_chain`) and
    against the raw rate of its own model; all interleaved, best of ``reps`` (25 draws, ~10 s:
    on this VM a best-of-9 closed/raw ratio scatters 0.78-0.87 from run to run)."""
    from mjslew.control import compensator
    from mjslew.control.runtime import Runtime
    s = scenario.load(name)
    man = BangBang.from_scenario(s)
    new, old = mjcf.build(s), legacy_chain(s)
    grid = time_grid(man.tf + s.maneuver.post_s, new.timestep)
    des = compensator.design(s)

    def fly(ch, compiled=True):
        return mjsim.simulate_closed(ch, man, grid, Runtime(des, dt=grid.dt), scenario=s.name,
                                     I_C=s.inertia_cm, compiled=compiled).meta["steps_per_s"]
    fly(new), fly(old)                                                        # compile / warm up
    r = {k: [] for k in ("raw_new", "raw_old", "new", "old")}
    for _ in range(reps):                    # interleaved, so load changes hit all alike
        r["raw_new"].append(raw_steps_per_s(new, grid.n_steps, torque=s.inertia_cm * man.c))
        r["new"].append(fly(new))
        r["raw_old"].append(raw_steps_per_s(old, grid.n_steps, torque=s.inertia_cm * man.c))
        r["old"].append(fly(old))
    py = fly(new, compiled=False)
    b = {k: max(v) for k, v in r.items()}
    print(f"closed loop, scenario {s.name} ({len(s.actuators.positions)} actuators, "
          f"{len(s.sensors.positions)} sensor pairs, observer order {des.model.n_E}), best of {reps}:")
    for k, label in (("raw_new", "raw mj_step, passive damping"), ("new", "compiled callback, passive"),
                     ("raw_old", "raw mj_step, v0.2 tendons"), ("old", "compiled callback, v0.2")):
        print(f"  {label:30s} {b[k]:10.0f} steps/s   {b[k] * new.timestep:6.1f}x real time")
    print(f"  ratio closed loop new / v0.2   {b['new'] / b['old']:8.2f}   (target >= 2)")
    print(f"  ratio closed loop / raw (new)  {b['new'] / b['raw_new']:8.3f}   (target >= 0.85)")
    print(f"  ratio raw new / raw v0.2       {b['raw_new'] / b['raw_old']:8.2f}")
    print(f"  Python callback                {py:10.0f} steps/s   ratio to raw {py / b['raw_new']:.3f}")


def design(name="paper-fig6", reps=9):
    """Design wall time (warm: plant model cached; and with the FE/quasimodal build) over the
    wall time of one MuJoCo closed-loop run of the same scenario, interleaved, best of ``reps``
    (this VM's speed swings by up to 2x within seconds: best-of needs several draws)."""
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
    for _ in range(reps):                             # interleaved, so load changes hit all alike
        cl.append(loop())
        warm.append(timed())
        cold_model.append(rebuilt())
        ref.append(timed(integrator="scipy"))
    cl_b, w_b = min(cl), min(warm)
    print(f"design, scenario {s.name} (observer order {des.model.n_E}), best of {reps}:")
    print(f"  MuJoCo closed loop (compiled) {cl_b:9.3f} s wall")
    print(f"  design                        {w_b:9.3f} s   ratio design / closed loop {w_b / cl_b:6.3f}"
          f"   (target <= 0.25)")
    print(f"  design + FE modes, quasimodal {min(cold_model):9.3f} s   ratio {min(cold_model) / cl_b:6.3f}")
    print(f"  design, scipy solve_ivp path  {min(ref):9.3f} s   ratio {min(ref) / cl_b:6.3f}"
          f"   compiled speed-up {min(ref) / w_b:5.1f}x")


def end_to_end(reps=5):
    """Fresh processes: the CLI's commands that do not simulate, and ``mjslew run paper-fig6``
    on both plants (numba cache warm; best of ``reps``); then runs per minute per core from
    the CPU time of warm in-process runs (caches filled: the sweep's steady state)."""
    import os
    import subprocess
    import tempfile
    from mjslew.run import run
    env = dict(os.environ)
    env.pop("OPENBLAS_NUM_THREADS", None)               # the CLI pins BLAS itself

    def wall(args):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mjslew.cli", *args], check=True, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t
    print("fresh process wall time (best of %d):" % reps)
    for args in (["scenarios"], ["--help"], ["show", "paper-fig6"]):
        print(f"  mjslew {' '.join(args):26s} {min(wall(args) for _ in range(reps)):8.3f} s   (target <= 0.5)")
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("paper-fig6", "paper-fig2"):
            cmd = ["run", name, "--plant", "both", "--out", os.path.join(tmp, name), "--quiet"]
            wall(cmd)                                                          # numba cache warm
            print(f"  mjslew {' '.join(cmd[:4]):26s} {min(wall(cmd) for _ in range(reps)):8.3f} s"
                  + ("   (target <= 1.5)" if name == "paper-fig6" else ""))
    print("warm in-process runs, CPU time (best of %d):" % reps)
    for name in ("paper-fig6", "paper-fig2"):
        s = scenario.load(name)
        run(s)
        cpu = []
        for _ in range(reps):
            t = time.process_time()
            run(s)
            cpu.append(time.process_time() - t)
        print(f"  run({name!r}), both plants    {min(cpu):8.3f} s CPU   {60 / min(cpu):6.0f} runs/min/core")


def affordability(name="paper-fig6", periods=3.0):
    """The converged-truth cost table: wall per simulated second of the closed loop and the
    free-decay damping ratio of chain modes 1-7 (scenario zeta = 0.01) per resolution and
    integrator (:func:`mjslew.analysis.modes.free_decay`); the FE plant's closed loop when
    Exudyn is installed.  One run of each (the differences are 10-1000x)."""
    from mjslew.analysis.modes import free_decay
    from mjslew.errors import SimulationError
    from mjslew.run import run
    cases = [(16, "euler", 0.0, "old default"), (48, "euler", 0.0, "default: 5 % criterion"),
             (64, "euler", 0.0, ""), (48, "discrete", 0.00104, "16-link step"),
             (48, "discrete", 0.00026, ""), (48, "implicitfast", 0.00026, "above the explicit limit")]
    print(f"affordability, scenario {name} closed loop (wall per simulated second; zeta from free decay "
          f"of modes 1-7, scenario zeta {scenario.load(name).beam.zeta:g}):")
    print(f"  {'truth':34s} {'dt [s]':>9s} {'wall/sim s':>10s} {'x 16-link':>9s}  zeta modes 1..7")
    base = None
    for links, integ, dt, note in cases:
        s = scenario.load(name, [f"mujoco.links={links}", f"mujoco.integrator={integ}", f"mujoco.timestep={dt}"])
        t0 = time.perf_counter()
        try:
            r = run(s, plants=("mujoco",), force=True)
            per = r.summary["mujoco"]["wall_s"] / r.summary["mujoco"]["sim_time_s"]
            cost = f"{per:10.4f}"
        except SimulationError as e:
            per, cost = float("nan"), f"{'diverged':>10s}"
            note = f"{note}; {e.what[:40]} at {e.t:.3g} s"
        base = per if base is None else base
        ch = mjcf.build(s)
        try:
            z = " ".join(f"{x['zeta_measured']:.4f}" for x in free_decay(ch, range(7), periods=periods))
        except Exception as e:                                         # an unstable step has no decay
            z = f"unstable ({type(e).__name__})"
        label = f"{links} links, {integ}" + (f" ({note})" if note else "")
        print(f"  {label:34s} {ch.timestep:9.3g} {cost} {per / base:9.1f}  {z}   [{time.perf_counter() - t0:.0f} s]")
    try:
        import exudyn  # noqa: F401
    except ImportError:
        print("  FE plant: not measured (pip install 'mjslew[fe]')")
        return
    s = scenario.load(name)
    try:
        r = run(s, plants=("fe",), force=True)
        m = r.summary["fe"]
        per = m["wall_s"] / m["sim_time_s"]
        from mjslew.run import _grid_step
        dt = _grid_step(s, r.chain, ("fe",))
        print(f"  {'FE (Exudyn ANCF), default rule':34s} {dt:9.3g} {per:10.4f} {per / base:9.1f}")
    except SimulationError as e:
        print(f"  FE (Exudyn ANCF): failed: {e}")


if __name__ == "__main__":
    if sys.argv[1:] == ["affordability"]:
        affordability()
        sys.exit(0)
    main(*sys.argv[1:])
    closed_loop()
    design()
    end_to_end()
    from bench_sweep import sweep_bench
    sweep_bench()
    affordability()
