"""A run is a pure function of its scenario: plant x controller x maneuver -> trajectories, summary."""

from __future__ import annotations

from dataclasses import dataclass

from mjslew import budget, maneuvers
from mjslew.analysis.compare import summary
from mjslew.controllers import loop as loop_effects
from mjslew.errors import ScenarioError, SimulationError, UserCodeError
from mjslew.controllers import PlantContext, make as make_controller, resolve as resolve_controller
from mjslew.controllers.base import Guarded, noting_interrupts
from mjslew.model import mjcf
from mjslew.plants import PLANTS as PLANT_TYPES
from mjslew.plants.common import time_grid
from mjslew.plants.layout import InputLayout, MeasurementLayout
from mjslew.progress import Progress, phase

__all__ = ["RunResult", "run", "truth_chain", "PLANTS", "DEFAULT_PLANTS"]

PLANTS = tuple(PLANT_TYPES)              # ("linear", "mujoco", "fe"): every plant, in flight order
DEFAULT_PLANTS = ("linear", "mujoco")    # what run() flies unless told (fe is optional: mjslew[fe])


# A plant whose |tip| exceeds this many beam lengths has diverged (the MuJoCo plant's rule,
# mjslew.plants.mujoco.DIVERGED_TIP_OVER_L); run() applies it to the open-loop linear model too.
DIVERGED_TIP_OVER_L = 2.0


@dataclass(frozen=True)
class RunResult:
    """What :func:`run` returns (or, on a failure, attaches to the error as ``e.result``).

    Attributes
    ----------
    scenario : mjslew.scenario.Scenario
    trajectories : dict
        Plant name -> :class:`mjslew.trajectory.Trajectory` of every plant that finished
        (SI units, time on axis 0; see :mod:`mjslew.trajectory`).
    summary : dict
        The numbers of summary.json (:func:`mjslew.analysis.compare.summary`), plus
        ``"design"`` / ``"controller"`` (the controller's ``summary()``) and ``"failures"``
        (plant -> ``{"what", "t_s"}``, ``t_s`` in s) when a plant failed.  Per plant: every
        length in both metres (``*_m``) and feet (``*_ft``), times in s (``sim_time_s``,
        ``wall_s``), the linear model's validity (``linear_tip_max_over_L`` [-],
        ``linear_valid``, ``linear_valid_limit_over_L`` [-]).
    chain : mjslew.model.mjcf.Chain
        The MuJoCo chain flown (with the ``[truth]`` scales applied).
    qpos, qvel : np.ndarray or None
        MuJoCo joint positions [m, rad] and velocities [m/s, rad/s] per sample
        (``keep_qpos``); slides first, then hub rotation, then the links' hinges.
    design : object or None
        The compensator design of a ``controller.kind = "paper"`` scenario.
    controller : object or None
        The controller that flew the plants (closed loop).
    failures : dict
        Plant name -> :class:`~mjslew.errors.SimulationError` of the plants that failed
        numerically (``failures="record"``): ``.t`` the start of the failing step [s],
        ``.what`` what failed.
    partial : dict
        Plant name -> Trajectory up to the failure of a plant that did not finish (its
        samples before the failing step; missing when none finished).
    """
    scenario: object
    trajectories: dict          # plant name -> Trajectory
    summary: dict
    chain: object
    qpos: object = None         # MuJoCo joint positions per sample (when asked for)
    design: object = None       # compensator Design of a closed-loop scenario
    controller: object = None   # the Controller that flew the plants (closed loop)
    failures: dict = None       # plant name -> SimulationError, when run(..., failures="record")
    qvel: object = None         # MuJoCo joint velocities per sample (with keep_qpos)
    partial: dict = None        # plant name -> Trajectory up to its failure


def truth_chain(s):
    """The MuJoCo chain of scenario ``s``: nominal, or with the ``[truth]`` scales applied.

    A perturbed chain (model error for robustness studies) is built from the scaled beam.EI,
    beam.rho, beam.zeta and hub.inertia on the *nominal* chain's timestep, so both plants and
    the design share one time grid; everything else (design, feedforward, linear model) keeps
    the nominal parameters.
    """
    import dataclasses
    if s.is_vehicle:                                  # [[appendages]]: the vehicle chain
        from mjslew.plants import truth_chain as vehicle_chain
        return vehicle_chain(s)
    nominal = mjcf.build(s)
    tr = s.truth
    if tr is None or all(getattr(tr, k) == 1.0 for k in ("EI_scale", "rho_scale", "zeta_scale",
                                                         "hub_inertia_scale")):
        return nominal
    beam = dataclasses.replace(s.beam, EI=s.beam.EI * tr.EI_scale, rho=s.beam.rho * tr.rho_scale,
                               zeta=s.beam.zeta * tr.zeta_scale)
    hub = dataclasses.replace(s.hub, inertia=s.hub.inertia * tr.hub_inertia_scale)
    mj = dataclasses.replace(s.mujoco, timestep=nominal.timestep)
    return mjcf.build(s.replace(beam=beam, hub=hub, mujoco=mj, truth=None))


def _grid_step(s, chain, plants) -> float:
    """The shared physics step [s]: the MuJoCo chain's (stability-limited) step whenever MuJoCo
    flies or no FE plant does; without MuJoCo, the FE plant's accuracy step (``fe.timestep``,
    or :func:`mjslew.plants.fe.auto_timestep` of the highest modelled mode)."""
    if "mujoco" in plants or "fe" not in plants:
        return chain.timestep
    return float(s.fe.timestep) if s.fe.timestep else _fe_accuracy_step(chain)


def _fe_accuracy_step(chain) -> float:
    """The FE plant's automatic step [s] for the highest modelled mode (the chain's targets)."""
    import math
    from mjslew.plants.fe import auto_timestep
    return auto_timestep(2 * math.pi * float(chain.target_hz.max()))


def run(s, plants=DEFAULT_PLANTS, *, quiet: bool = True, keep_qpos: bool = False,
        output_dt: float = 0.005, force: bool = False, failures: str = "raise") -> RunResult:
    """Simulate scenario ``s`` on the requested plants, on one shared time grid (its step:
    :func:`_grid_step`; the controller is designed for it).

    Before any simulation or design the cost is estimated (:mod:`mjslew.budget`) and a run
    over a limit is refused with :class:`mjslew.budget.ResourceError`; ``force`` lifts the
    soft limits (steps, gain-schedule points, memory up to most of the machine).

    The maneuver's own work (a time-optimal design, a shaped slew on many modes) is estimated
    before it is built (:func:`mjslew.budget.check_maneuver`) and announced when long.

    ``failures="record"`` keeps going when a plant fails numerically: its
    :class:`~mjslew.errors.SimulationError` (with the time of the failing step) is stored in
    ``RunResult.failures``, the trajectory up to it in ``RunResult.partial``, and the summary
    holds the plants that finished plus ``"failures"`` (a sweep row then says which plant
    diverged and when, with the other plant's metrics intact).  With ``"raise"`` the error is
    raised with ``e.result`` (a RunResult of what finished) and ``e.partial``.  The linear
    model diverges like the chain when its |tip| passes ``DIVERGED_TIP_OVER_L`` L.

    A user's controller that fails raises :class:`~mjslew.errors.UserCodeError` (through
    :class:`mjslew.controllers.base.Guarded`) in either mode, with ``e.result`` holding the
    plants that finished before it (None when it failed in its constructor).
    """
    if failures not in ("raise", "record"):
        raise ValueError(f"failures = {failures!r}: must be 'raise' or 'record'")
    for p in plants:
        if p not in PLANTS:
            raise ValueError(f"plant = {p!r}: must be one of {', '.join(PLANTS)}")
    if "fe" in plants:
        from mjslew.plants.fe import require_exudyn
        require_exudyn()                                # the optional extra: one line, before any work
        if s.is_vehicle:
            from mjslew.errors import ScenarioError
            raise ScenarioError("plant = 'fe': the Exudyn plant flies the one-beam [beam] shorthand; a vehicle "
                                "with [[appendages]] is checked against ANCF by mjslew.plants.fe_vehicle")
        tr = s.truth
        if tr is not None and any(getattr(tr, k) != 1.0 for k in ("EI_scale", "rho_scale", "zeta_scale",
                                                                  "hub_inertia_scale")):
            from mjslew.errors import ScenarioError
            raise ScenarioError("plant = 'fe': the [truth] scales perturb the MuJoCo chain only; "
                                "fly the FE beam without them (or perturb beam.* itself)")
    budget.check_maneuver(s, force=force, quiet=quiet)   # a design or a shaper that takes long: before it
    man = maneuvers.from_scenario(s)
    ctl_kind = s.controller.kind if s.controller is not None else None
    if ctl_kind is not None:
        resolve_controller(ctl_kind)                    # a bad kind or file fails before any work
    chain = truth_chain(s)
    m = chain.model
    dt = _grid_step(s, chain, plants)
    if "fe" in plants and "mujoco" in plants and not quiet:
        import sys
        h_fe = _fe_accuracy_step(chain)
        if dt > h_fe:
            sys.stderr.write(f"fe: the shared step {dt:.3g} s (the chain's) is above the FE accuracy step "
                             f"{h_fe:.3g} s; fly fe alone or with more links for its own step\n")
    est = budget.estimate_run(s, dt, plants, n_dofs=m.nq, n_sensor_data=m.nsensordata,
                              n_controls=m.nu, keep_qpos=keep_qpos, output_dt=output_dt,
                              slew_s=man.duration)
    budget.check_run(s, est, force=force, stiffest_hz=float(chain.frequencies_hz.max()))
    if "mujoco" in plants:
        budget.check_wall(s, est, budget.measure_step_s(m, chain=chain), force=force, quiet=quiet)
    if "fe" in plants:
        from mjslew.plants.fe import auto_elements
        budget.check_wall_fe(s, est, s.fe.elements or auto_elements(s.model.n_modes), force=force, quiet=quiet)
    grid = time_grid(man.tf + s.maneuver.post_s, dt, output_dt)
    if s.controller is not None:
        _check_loop(s, grid)
    elif "fe" in plants:
        budget.check_maneuver_steps(s, man, est, plants, python_linear=False, force=force, quiet=quiet)
    I_C = s.inertia_cm
    L = s.length
    trajs, qpos, partial = {}, None, {}
    ctl = guard = None
    failed = {}

    def result(user_error=None):
        """What finished so far, as a RunResult (also what a failure carries as ``e.result``);
        ``user_error``: ``(plant, UserCodeError)`` recorded in the summary's ``"failures"``."""
        sm = summary(trajs, tf=man.tf, t1=getattr(man, "t1", None), L=L)
        if s.is_vehicle:                              # every appendage's tip
            from mjslew.plants import tip_metrics
            from mjslew.units import FT
            for k, v in tip_metrics(trajs, s).items():
                if isinstance(v, dict):                   # per plant, metres and their feet twins
                    v = {**v, **{kk[:-2] + "_ft": vv / FT for kk, vv in v.items() if kk.endswith("_m")}}
                    sm.setdefault(k, {}).update(v)
                else:
                    sm[k] = v
        fails = {p: {"what": e.what, "t_s": e.t} for p, e in failed.items()}
        if user_error is not None:
            p, e = user_error
            fails[p or "controller"] = {"what": str(e), "t_s": e.t}
        if fails:
            sm["failures"] = fails
        mj = trajs.get("mujoco")
        return RunResult(scenario=s, trajectories=trajs, summary=sm, chain=chain, qpos=qpos,
                         qvel=getattr(mj, "qvel", None), design=getattr(ctl, "design", None),
                         controller=ctl, failures=failed, partial=partial)

    with noting_interrupts():
        if s.controller is not None:
            loop_effects.check_rate(s.loop, grid.dt, grid.t[-1])
            k = loop_effects.sample_steps(s.loop, grid.dt)          # sampled-data: designed for k dt
            ctx = PlantContext(scenario=s, maneuver=man, dt=k * grid.dt,
                               layout=MeasurementLayout(len(s.sensors.positions)),
                               inputs=InputLayout(len(s.actuators.positions)), I_C=I_C)
            what = f"controller {s.controller.kind!r}: design and its compiled step (numba, cached on disk)"
            with phase("design", what, quiet=quiet):
                ctl = make_controller(s, ctx)
            guard = ctl if isinstance(ctl, Guarded) else None
            if loop_effects.active(s.loop):
                ctl = loop_effects.LoopEffects(ctl, s.loop, ctx.layout, ctx.inputs, grid.dt,
                                               Cy=ctx.linear_plant.Cy if s.loop.modal_filter_modes else None)
            compiled_form = bool(s.controller.compiled) and callable(getattr(ctl, "compiled_step", None)) \
                and callable(getattr(ctl, "compiled_params", None))
            budget.check_maneuver_steps(s, man, est, plants, python_linear=not compiled_form, force=force,
                                        quiet=quiet)
        for name in (p for p in PLANTS if p in plants):      # always linear first, then MuJoCo, then FE
            plant = PLANT_TYPES[name](s, chain)
            if guard is not None:
                guard.plant = name
            pr = Progress(name, grid.t[-1], quiet=quiet)
            try:
                trajs[name], q = plant.fly(man, grid, controller=ctl, progress=pr, keep_qpos=keep_qpos,
                                           compiled=bool(s.controller is not None and s.controller.compiled))
                if name == "linear":                      # open loop too: |tip| > 2 L is no answer
                    _check_linear_bounded(trajs, L)
            except (SimulationError, UserCodeError) as e:
                trajs.pop(name, None)
                if getattr(e, "partial", None) is not None:
                    partial[name] = e.partial
                if isinstance(e, UserCodeError):
                    e.result = result((name, e))
                    raise
                failed[name] = e
                if failures == "raise":
                    e.result = result()
                    raise
                continue
            finally:
                pr.close()
            qpos = q if q is not None else qpos
        res = result()
        if guard is not None:
            guard.plant, guard.t = "", None                   # summary() is of the whole run
        if ctl is not None and callable(getattr(ctl, "summary", None)):
            try:
                res.summary["design" if s.controller.kind == "paper" else "controller"] = ctl.summary()
            except UserCodeError as e:
                e.result = result(("controller", e))
                raise
    return res


def _check_loop(s, grid) -> None:
    """Refuse ``[loop]`` settings that make this run meaningless (exit code 2, before any work).

    * a delay of ``loop.delay_steps`` physics steps as long as the run: the controller would
      act on nothing but the zeros before the first measurement arrives;
    * a ``loop.beam_torque_limit`` on a beam without actuators: nothing to saturate, the run
      would be the unsaturated one under another name.

    (``loop.beam_torque_limit = 0`` means no limit; a negative one is refused by the scenario.)
    """
    lp = s.loop
    if lp is None:
        return
    if lp.beam_torque_limit > 0 and not len(s.actuators.positions):
        raise ScenarioError(f"loop.beam_torque_limit = {lp.beam_torque_limit!r}: the beam has no actuators "
                            "(actuators.positions = []), so nothing would be saturated; add actuators or "
                            "drop the limit")
    run_s = float(grid.t[-1])
    if lp.delay_steps and lp.delay_steps * grid.dt >= run_s:
        raise ScenarioError(f"loop.delay_steps = {lp.delay_steps}: a delay of {lp.delay_steps * grid.dt:.4g} s "
                            f"(dt = {grid.dt:.4g} s) is as long as the {run_s:.4g} s run; the controller would "
                            "never see a measurement (must be < "
                            f"{max(0, int(run_s / grid.dt + 1e-9) - 1)} steps)")


def _check_linear_bounded(trajs: dict, L: float) -> None:
    """The open-loop linear model diverged when its |tip| exceeds ``DIVERGED_TIP_OVER_L`` L [m]
    (the MuJoCo plant's rule): a :class:`SimulationError` at the first such sample, carrying
    the trajectory before it as ``partial``."""
    import numpy as np
    tr = trajs["linear"]
    bad = np.flatnonzero(~(np.abs(tr.tip) <= DIVERGED_TIP_OVER_L * L))
    if bad.size:
        e = SimulationError(f"linear model: diverged (|tip| > {DIVERGED_TIP_OVER_L:g} L = "
                            f"{DIVERGED_TIP_OVER_L * L:.4g} m, which no inextensible beam reaches: far outside "
                            "the model's small-deflection validity)", float(tr.t[bad[0]]))
        if bad[0] > 1:
            e.partial = _head(tr, int(bad[0]), failed=str(e), failed_at_s=e.t)
        raise e


def _head(tr, n: int, **meta):
    """The first ``n`` samples of a Trajectory (every per-sample array cut), ``meta`` added."""
    import dataclasses
    from mjslew.trajectory import _ARRAYS, _OPTIONAL
    cut = {k: getattr(tr, k)[:n] for k in _ARRAYS + _OPTIONAL if getattr(tr, k) is not None}
    return dataclasses.replace(tr, meta={**tr.meta, **meta}, **cut)
