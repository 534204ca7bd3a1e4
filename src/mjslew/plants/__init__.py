"""The plants behind one interface: the quasimodal LTV model, the MuJoCo chain and the
Exudyn finite-element beam (``fe``, optional: ``pip install 'mjslew[fe]'``).

All implement :class:`Plant`: ``fly(maneuver, grid, controller=None, ...)`` returns a
:class:`mjslew.trajectory.Trajectory` on the same time grid, with the same measurement layout
(:class:`mjslew.plants.layout.MeasurementLayout`) fed to the same controller.  ``PLANTS`` maps
the names ``run(..., plants=...)`` takes to their builders, so a plant variant is one more
entry.

A scenario with ``[[appendages]]`` (``Scenario.is_vehicle``) flies its
:class:`mjslew.model.vehicle.Vehicle`: the linear plant is built from
:func:`mjslew.model.vehicle.quasimodal`, the MuJoCo plant flies the chain of
:func:`truth_chain` (:func:`mjslew.model.vehicle.build_chain`); the one-beam path is unchanged.
Every appendage's tip deflection is in ``Trajectory.meta["tips_m"]`` (name -> list [m]), the
first appendage's also in ``Trajectory.tip``; :func:`tip_metrics` gives the per-appendage
summary numbers.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from mjslew.plants.common import TimeGrid, time_grid

__all__ = ["Plant", "LinearModel", "MujocoChain", "FEBeam", "PLANTS", "TimeGrid", "time_grid",
           "truth_chain", "vehicle_quasimodal", "tip_metrics"]

# MuJoCo integrators the vehicle chain supports (mjslew.model.vehicle.build_chain)
VEHICLE_INTEGRATORS = ("euler", "implicitfast", "implicit")


def vehicle_quasimodal(s, n_modes=None):
    """The quasimodal model of a vehicle scenario (its devices at ``s.stations``), cached.

    Parameters
    ----------
    s : Scenario with ``[[appendages]]`` (or the one-beam shorthand, as a one-appendage vehicle).
    n_modes : elastic modes N (default ``model.n_modes``).

    Returns
    -------
    mjslew.model.vehicle.VehicleQuasimodal
    """
    from mjslew.model import vehicle as V
    return V.quasimodal(s.vehicle, int(n_modes or s.model.n_modes), int(s.model.n_elements),
                        act=s.stations("actuators"), sen=s.stations("sensors"))


def truth_chain(s):
    """The MuJoCo chain a scenario flies: :func:`mjslew.run.truth_chain` for the one-beam
    shorthand; for ``[[appendages]]`` the vehicle chain (:func:`mjslew.model.vehicle.build_chain`,
    ``mujoco.links`` per appendage), with the ``[truth]`` scales applied to every segment's EI
    and rho, every appendage's zeta and the hub inertia, on the nominal chain's timestep.

    Returns
    -------
    mjslew.model.mjcf.Chain or mjslew.model.vehicle.VehicleChain
    """
    if not getattr(s, "is_vehicle", False):
        from mjslew.run import truth_chain as one_beam
        return one_beam(s)
    import dataclasses
    from mjslew.errors import ScenarioError
    from mjslew.model import vehicle as V
    mj = s.mujoco
    if mj.integrator not in VEHICLE_INTEGRATORS:
        raise ScenarioError(f"mujoco.integrator = {mj.integrator!r}: a vehicle chain ([[appendages]]) flies "
                            f"{', '.join(VEHICLE_INTEGRATORS)}")
    kw = dict(links=mj.links, rule=mj.rule, n_modes=s.model.n_modes, n_el=s.model.n_elements,
              act=s.stations("actuators"), sen=s.stations("sensors"), integrator=mj.integrator)
    nominal = V.build_chain(s.vehicle, timestep=mj.timestep, **kw)
    tr = s.truth
    if tr is None or all(getattr(tr, k) == 1.0 for k in ("EI_scale", "rho_scale", "zeta_scale",
                                                         "hub_inertia_scale")):
        return nominal
    v = s.vehicle
    apps = tuple(dataclasses.replace(a, zeta=a.zeta * tr.zeta_scale, segments=tuple(
        V.Segment(g.length, g.rho * tr.rho_scale, g.EI * tr.EI_scale) for g in a.segments)) for a in v.appendages)
    hub = dataclasses.replace(v.hub, inertia=v.hub.inertia * tr.hub_inertia_scale)
    return V.build_chain(V.Vehicle(hub, apps), timestep=nominal.timestep, **kw)


def tip_metrics(trajs: dict, s) -> dict:
    """Per-appendage tip numbers of a vehicle run, for the summary.

    For each plant with ``meta["tips_m"]`` and each appendage NAME: ``max_abs_tip_NAME_m``
    (peak |tip| [m]) and ``residual_tip_NAME_rms_m`` (rms after t_f [m]); with both plants,
    ``tip_NAME_nrmse`` (MuJoCo vs linear, rms difference over the MuJoCo rms [-]).

    Parameters
    ----------
    trajs : plant name -> Trajectory; s : the Scenario flown.

    Returns
    -------
    dict
        ``{plant: {key: value}}`` plus the ``tip_NAME_nrmse`` keys at the top level.
    """
    import numpy as np
    from mjslew import maneuvers
    tf = maneuvers.from_scenario(s).tf
    out = {}
    for p, tr in trajs.items():
        tips = tr.meta.get("tips_m")
        if not tips:
            continue
        after = tr.t > tf + 1e-12
        d = out.setdefault(p, {})
        for name, w in tips.items():
            w = np.asarray(w)
            d[f"max_abs_tip_{name}_m"] = float(np.max(np.abs(w)))
            d[f"residual_tip_{name}_rms_m"] = float(np.sqrt(np.mean(w[after] ** 2))) if after.any() else 0.0
    if "linear" in trajs and "mujoco" in trajs:
        a, b = trajs["mujoco"].meta.get("tips_m") or {}, trajs["linear"].meta.get("tips_m") or {}
        for name in a:
            if name in b:
                x, y = np.asarray(a[name]), np.asarray(b[name])
                n = min(len(x), len(y))
                out[f"tip_{name}_nrmse"] = float(np.sqrt(np.mean((x[:n] - y[:n]) ** 2)) /
                                                 max(np.sqrt(np.mean(x[:n] ** 2)), 1e-300))
    return out


@runtime_checkable
class Plant(Protocol):
    """Flies a maneuver, optionally under a controller, on a time grid."""
    name: str

    def fly(self, maneuver, grid: TimeGrid, *, controller=None, compiled: bool = False,
            progress=None, keep_qpos: bool = False):
        """Returns ``(trajectory, qpos)``; qpos [MuJoCo joint positions per sample] or None."""


class LinearModel:
    """The quasimodal LTV model of a scenario (eqs. 3a-3c, :mod:`mjslew.plants.linear`)."""
    name = "linear"

    def __init__(self, scenario, chain=None):
        from mjslew.model import quasimodal
        self.scenario = scenario
        if getattr(scenario, "is_vehicle", False):
            self.qm = vehicle_quasimodal(scenario)
        else:
            self.qm = quasimodal.from_scenario(scenario)

    def fly(self, maneuver, grid, *, controller=None, compiled=False, progress=None, keep_qpos=False):
        """RK4 at the grid's dt, compiled (:mod:`mjslew.plants.linear_kernels`) where it can be.

        Open loop always runs the compiled loop; in closed loop ``compiled`` selects it (with
        the controller's compiled step inside), else the NumPy reference with the Python
        ``step``.  qpos is None; ``keep_qpos`` records the linear state instead, in
        ``Trajectory.state`` (the modal coordinates a render draws the model's beam from).
        A tip beyond 2 L (the MuJoCo plant's divergence rule) is checked by :func:`mjslew.run.run`,
        open and closed loop, which keeps the trajectory up to it and reports the time; this
        method returns whatever the linear model predicted.
        """
        from mjslew.plants import linear
        s = self.scenario
        res = self.qm.residual() if s.model.residual_flexibility else None     # truncated modes' static part
        d = s.cm if getattr(s, "is_vehicle", False) else s.cm_offset     # vehicle: the 2-vector c
        tr = linear.simulate(linear.LinearPlant(self.qm, maneuver, res), grid, scenario=s.name, I_C=s.inertia_cm,
                             d=d, progress=progress, controller=controller,
                             compiled=controller is None or bool(compiled), keep_state=keep_qpos)
        return tr, None


class MujocoChain:
    """The MuJoCo truth plant of a scenario (:mod:`mjslew.model.mjcf`, :mod:`mjslew.plants.mujoco`)."""
    name = "mujoco"

    def __init__(self, scenario, chain=None):
        if getattr(scenario, "is_vehicle", False):
            from mjslew.model.vehicle import VehicleChain
            if not isinstance(chain, VehicleChain):
                chain = truth_chain(scenario)            # run.truth_chain built the one-beam chain
        self.scenario, self.chain = scenario, chain

    def fly(self, maneuver, grid, *, controller=None, compiled=False, progress=None, keep_qpos=False):
        """Open loop (feedforward only) without a controller, else the controller in mjcb_control."""
        from mjslew.plants import mujoco as mjsim
        s = self.scenario
        if controller is None:
            res = mjsim.simulate(self.chain, maneuver, grid, scenario=s.name, I_C=s.inertia_cm,
                                 progress=progress, keep_qpos=keep_qpos)
        else:
            res = mjsim.simulate_closed(self.chain, maneuver, grid, controller, scenario=s.name,
                                        I_C=s.inertia_cm, progress=progress, keep_qpos=keep_qpos,
                                        compiled=compiled)
        return res if keep_qpos else (res, None)


class FEBeam:
    """The Exudyn finite-element truth plant of a scenario (:mod:`mjslew.plants.fe`).

    Needs the optional Exudyn (``pip install 'mjslew[fe]'``); without it the constructor
    raises a one-line :class:`~mjslew.errors.ScenarioError` saying so.
    """
    name = "fe"

    def __init__(self, scenario, chain=None):
        from mjslew.plants import fe
        if getattr(scenario, "is_vehicle", False):
            from mjslew.errors import ScenarioError
            raise ScenarioError("plant = 'fe': the Exudyn plant flies the one-beam [beam] shorthand; a vehicle "
                                "with [[appendages]] is checked against ANCF by mjslew.plants.fe_vehicle")
        fe.require_exudyn()
        self.scenario = scenario

    def fly(self, maneuver, grid, *, controller=None, compiled=False, progress=None, keep_qpos=False):
        """Build the FE model and fly it at the grid's dt; the controller's Python ``step``
        runs once per step (``compiled`` is ignored: there is no compiled FE callback).
        qpos is always None; ``keep_qpos`` records the nodes in the hub frame in
        ``Trajectory.state`` (what a render draws)."""
        from mjslew.plants import fe
        s = self.scenario
        model = fe.build(s, s.fe.elements)
        tr = fe.simulate(model, maneuver, grid, controller=controller, scenario=s.name, I_C=s.inertia_cm,
                         progress=progress, keep_state=keep_qpos)
        return tr, None


PLANTS = {"linear": LinearModel, "mujoco": MujocoChain, "fe": FEBeam}
