"""Linear-plant mode-count convergence of the paper-fig6 closed loop, and the residual correction.

    OPENBLAS_NUM_THREADS=1 python scripts/residual_flexibility_table.py [--quick]

The compensator is designed once, exactly as ``mjslew run paper-fig6`` designs it (7 modelled,
4 controlled modes, 40 elements); only the linear *plant* changes: N elastic modes on n_el
Hermite elements, with or without the static residual-flexibility correction of the truncated
modes (``model.residual_flexibility``, ``docs/quasimodal.md``).

Time step: that of the 128-link MuJoCo chain (dt = 16.2 us, ``--links 128``), the reference's.
At the 16-link chain's dt = 1.04 ms (sampling 962 Hz) plants of >= 35 modes go unstable in
closed loop (modes above ~750 Hz alias through the sampled compensator; measured), so a
mode-count study needs the small step.  The plant runs ``substeps`` RK4 steps per dt so that
omega_N dt / substeps <= 0.5 (the controller at dt, u held).

The tip is read at the last output sample at or before t_1 and t_f (the left limit): Omega0'
jumps there, and the quasi-static part of the truncated modes jumps with it while the true
(dynamic) modes take a half period to follow, so a sample just after a switch compares a
transient (``docs/quasimodal.md``).

Prints the markdown table of ``docs/quasimodal.md`` (tip deflection [ft]) with the elements,
substeps and wall time of each row.  ``--quick`` skips N = 100.  The scenario's own
n_modes <= 30 limit does not apply here: the plants are built directly.
"""
import math
import sys
import time

import numpy as np

from mjslew import maneuvers, scenario
from mjslew.controllers import PlantContext, make as make_controller
from mjslew.controllers import loop as loop_effects
from mjslew.model.beam import HubBeam, modes
from mjslew.model import quasimodal
from mjslew.plants import linear
from mjslew.plants.common import time_grid
from mjslew.plants.layout import InputLayout, MeasurementLayout
from mjslew.run import truth_chain
from mjslew.units import m_to_ft

OMEGA_H = 0.5            # omega_max x RK4 substep, every row
# (N, n_el, residual correction): elements 4 N (at least 40, at most the FE limit 400)
ROWS = [(7, 40, False), (15, 60, False), (30, 120, False), (45, 180, False), (60, 240, False),
        (100, 400, False), (7, 40, True), (7, 160, True), (15, 60, True), (30, 120, True), (60, 240, True)]


def before(tr, t: float) -> int:
    """Index of the last sample at or before t [s] (the left limit at a switch time)."""
    return max(0, int(np.searchsorted(tr.t, t + 1e-12, side="right")) - 1)


def setup(name: str = "paper-fig6", links: int | None = None):
    """(scenario, maneuver, grid, controller) as :func:`mjslew.run.run` builds them.

    ``links`` (default the scenario's) sets only the time step: that of the MuJoCo chain of
    so many links (``mujoco.timestep = 0``); the compensator's design does not depend on it."""
    s = scenario.load(name, [f"mujoco.links={links}"] if links else [])
    man = maneuvers.from_scenario(s)
    chain = truth_chain(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep, 0.005)
    k = loop_effects.sample_steps(s.loop, grid.dt)
    ctx = PlantContext(scenario=s, maneuver=man, dt=k * grid.dt, layout=MeasurementLayout(len(s.sensors.positions)),
                       inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
    ctl = make_controller(s, ctx)
    if loop_effects.active(s.loop):
        ctl = loop_effects.LoopEffects(ctl, s.loop, ctx.layout, ctx.inputs, grid.dt)
    return s, man, grid, ctl


def plant_model(s, N: int, n_el: int) -> quasimodal.Quasimodal:
    """The quasimodal model of scenario ``s``'s spacecraft and devices with N modes on n_el elements."""
    L = s.beam.length
    return quasimodal.build(modes(HubBeam.from_scenario(s), N, n_el), zeta=s.beam.zeta,
                            act_s=np.array(s.actuators.positions) * L, sen_s=np.array(s.sensors.positions) * L)


def fly(s, man, grid, ctl, N: int, n_el: int, corrected: bool, omega_h: float = OMEGA_H):
    """Closed-loop linear plant of N modes: (tip at t_1 [ft], tip at t_f [ft], substeps, wall [s])."""
    qm = plant_model(s, N, n_el)
    plant = linear.LinearPlant(qm, man, qm.residual() if corrected else None)
    n_sub = max(1, math.ceil(float(qm.omega.max()) * grid.dt / omega_h))
    w = time.perf_counter()
    tr = linear.simulate(plant, grid, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, controller=ctl,
                         substeps=n_sub)
    w = time.perf_counter() - w
    return float(m_to_ft(tr.tip[before(tr, man.t1)])), float(m_to_ft(tr.tip[before(tr, man.tf)])), n_sub, w


def main(argv) -> None:
    quick = "--quick" in argv
    links = int(argv[argv.index("--links") + 1]) if "--links" in argv else 128
    s, man, grid, ctl = setup(links=links)
    print(f"paper-fig6 closed loop, compensator as designed (7 modelled modes), dt = {grid.dt * 1e6:.1f} us "
          f"({links}-link chain), t_1 = {man.t1:.4f} s, t_f = {man.tf:.4f} s, tip at the last sample <= t\n")
    print("| plant N | n_el | residual (modes) | substeps | tip(t_1-) [ft] | tip(t_f-) [ft] | wall [s] |")
    print("|---:|---:|---|---:|---:|---:|---:|")
    for N, n_el, corr in ROWS:
        if quick and N == 100:
            continue
        t1, tf, n_sub, w = fly(s, man, grid, ctl, N, n_el, corr)
        res = f"yes ({2 * n_el - N})" if corr else "no"
        print(f"| {N} | {n_el} | {res} | {n_sub} | {t1:+.5f} | {tf:+.5f} | {w:.1f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
