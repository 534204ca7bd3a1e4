"""A run is a pure function of its scenario: build both models, simulate, compare."""

from __future__ import annotations

from dataclasses import dataclass

from . import budget, mjcf, quasimodal
from .compare import summary
from .maneuver import BangBang
from .progress import Progress, phase
from .simulate import linear as lin
from .simulate import mujoco as mjsim
from .simulate.common import time_grid

__all__ = ["RunResult", "run", "PLANTS"]

PLANTS = ("linear", "mujoco")


@dataclass(frozen=True)
class RunResult:
    scenario: object
    trajectories: dict          # plant name -> Trajectory
    summary: dict
    chain: object
    qpos: object = None         # MuJoCo joint positions per sample (when asked for)
    design: object = None       # compensator Design of a closed-loop scenario


def run(s, plants=PLANTS, *, quiet: bool = True, keep_qpos: bool = False,
        output_dt: float = 0.005, force: bool = False) -> RunResult:
    """Simulate scenario ``s`` on the requested plants, on one shared time grid.

    Before any simulation or design the cost is estimated (:mod:`mjslew.budget`) and a run
    over a limit is refused with :class:`mjslew.budget.ResourceError`; ``force`` lifts the
    soft limits (steps, gain-schedule points, memory up to most of the machine).
    """
    for p in plants:
        if p not in PLANTS:
            raise ValueError(f"plant = {p!r}: must be one of {', '.join(PLANTS)}")
    man = BangBang.from_scenario(s)
    chain = mjcf.build(s)
    m = chain.model
    est = budget.estimate_run(s, chain.timestep, plants, n_dofs=m.nq, n_sensor_data=m.nsensordata,
                              n_controls=m.nu, keep_qpos=keep_qpos, output_dt=output_dt)
    budget.check_run(s, est, force=force, stiffest_hz=float(chain.frequencies_hz.max()))
    if "mujoco" in plants:
        budget.check_wall(s, est, budget.measure_step_s(m), force=force, quiet=quiet)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep, output_dt)
    I_C = s.inertia_cm
    trajs, qpos = {}, None
    design = None
    if s.controller is not None:
        from .compensator import design as make_design
        with phase("design", "compensator gains (Riccati DEs, observer, K_D)", quiet=quiet):
            design = make_design(s)
        if "mujoco" in plants and s.controller.compiled:
            with phase("mujoco", "compiling the control callback (numba; cached on disk afterwards)",
                       quiet=quiet):
                from . import fastcb  # noqa: F401 - compiles (or loads) the kernels once per process

    def runtime():
        from .controller import Runtime
        k = s.controller
        return Runtime(design, dt=grid.dt, accommodation=k.accommodation, rigid=k.rigid,
                       hold_compensation=k.hold_compensation, disturbance_reset=k.disturbance_reset)
    if "linear" in plants:
        qm = quasimodal.from_scenario(s)
        plant = lin.LinearPlant(qm, man)
        pr = Progress("linear", grid.t[-1], quiet=quiet)
        trajs["linear"] = lin.simulate(plant, grid, scenario=s.name, I_C=I_C, d=s.cm_offset, progress=pr,
                                       controller=runtime() if design is not None else None)
        pr.close()
    if "mujoco" in plants:
        pr = Progress("mujoco", grid.t[-1], quiet=quiet)
        if design is None:
            res = mjsim.simulate(chain, man, grid, scenario=s.name, I_C=I_C, progress=pr, keep_qpos=keep_qpos)
        else:
            res = mjsim.simulate_closed(chain, man, grid, runtime(), scenario=s.name, I_C=I_C, progress=pr,
                                        keep_qpos=keep_qpos, compiled=s.controller.compiled)
        pr.close()
        trajs["mujoco"], qpos = res if keep_qpos else (res, None)
    sm = summary(trajs, tf=man.tf, t1=man.t1)
    if design is not None:
        sm["design"] = {"alpha": design.alpha, "beta": design.beta, "design_wall_s": design.design_wall_s}
    return RunResult(scenario=s, trajectories=trajs, summary=sm, chain=chain, qpos=qpos, design=design)
