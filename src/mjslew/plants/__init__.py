"""The plants behind one interface: the quasimodal LTV model, the MuJoCo chain and the
Exudyn finite-element beam (``fe``, optional: ``pip install 'mjslew[fe]'``).

All implement :class:`Plant`: ``fly(maneuver, grid, controller=None, ...)`` returns a
:class:`mjslew.trajectory.Trajectory` on the same time grid, with the same measurement layout
(:class:`mjslew.plants.layout.MeasurementLayout`) fed to the same controller.  ``PLANTS`` maps
the names ``run(..., plants=...)`` takes to their builders, so a plant variant is one more
entry.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from mjslew.plants.common import TimeGrid, time_grid

__all__ = ["Plant", "LinearModel", "MujocoChain", "FEBeam", "PLANTS", "TimeGrid", "time_grid"]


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
        tr = linear.simulate(linear.LinearPlant(self.qm, maneuver, res), grid, scenario=s.name, I_C=s.inertia_cm,
                             d=s.cm_offset, progress=progress, controller=controller,
                             compiled=controller is None or bool(compiled), keep_state=keep_qpos)
        return tr, None


class MujocoChain:
    """The MuJoCo truth plant of a scenario (:mod:`mjslew.model.mjcf`, :mod:`mjslew.plants.mujoco`)."""
    name = "mujoco"

    def __init__(self, scenario, chain):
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
