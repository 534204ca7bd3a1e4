"""``controller.kind = "paper"``: the reduced-order compensator of Secs. V-VII.

The design (:func:`mjslew.control.compensator.design`: Riccati DEs with alpha and beta, observer with
disturbance states, K_D, rigid-body LQR, gain schedule) is made once; the per-step law is
:class:`mjslew.control.runtime.Runtime` on every plant (its step is the compiled
:func:`mjslew.control.fastcb.step_y`), natively inside MuJoCo when ``controller.compiled`` is true.
"""

from __future__ import annotations

from mjslew.scenario import ScenarioError
from mjslew.controllers.base import register


@register("paper")
def paper_compensator(scenario, ctx):
    """Design the scenario's compensator; return its :class:`mjslew.control.runtime.Runtime`."""
    from mjslew.control.compensator import design
    from mjslew.control.runtime import Runtime
    from mjslew.maneuvers import BangBang
    if not isinstance(ctx.maneuver, BangBang):
        raise ScenarioError(f"controller.kind = 'paper' with maneuver.kind = {scenario.maneuver.kind!r}: "
                            "the compensator is designed for the bang-bang slew of eq. (10)")
    k = scenario.controller
    if getattr(scenario, "is_vehicle", False):
        s1, qm = vehicle_design_inputs(scenario)
        return Runtime(design(s1, qm=qm), dt=ctx.dt, accommodation=k.accommodation, rigid=k.rigid,
                       hold_compensation=k.hold_compensation, disturbance_reset=k.disturbance_reset)
    return Runtime(design(scenario), dt=ctx.dt, accommodation=k.accommodation, rigid=k.rigid,
                   hold_compensation=k.hold_compensation, disturbance_reset=k.disturbance_reset)


class _FirstAppendageModes:
    """A vehicle's :class:`mjslew.model.vehicle.VehicleModes` seen as a one-beam ModeSet for the
    L_y stations of eq. (44): ``slope(s)`` / ``w(s)`` on the first appendage; the rest delegated."""

    def __init__(self, ms):
        self._ms = ms

    def slope(self, s):
        """(len(s), N) slope of the first appendage at arc lengths s [m] [rad kg^-1/2]."""
        return self._ms.slope(0, s)

    def w(self, s):
        """(len(s), N) deflection of the first appendage at arc lengths s [m] [m kg^-1/2]."""
        return self._ms.w(0, s)

    def __getattr__(self, name):
        return getattr(self._ms, name)


def vehicle_design_inputs(scenario):
    """(scenario, model) for :func:`mjslew.control.compensator.design` of a vehicle scenario.

    The model is the vehicle's quasimodal model with ``compensator.n_modeled`` modes and the
    devices at their addresses (:func:`mjslew.plants.vehicle_quasimodal`).  The design reads
    ``compensator.Ly_positions`` as y/L on the first appendage (``beam.length`` = its length L_1
    in the returned scenario, which nothing else reads).  A non-collinear vehicle's Coriolis
    coupling G_ee is not in the design model (eq. (5a) as printed); the plants fly it.

    Returns
    -------
    (Scenario, VehicleQuasimodal)
    """
    import dataclasses
    from mjslew.plants import vehicle_quasimodal
    from mjslew.scenario import Beam
    qm = vehicle_quasimodal(scenario, scenario.compensator.n_modeled)
    qm = dataclasses.replace(qm, modes=_FirstAppendageModes(qm.modes))
    a0 = scenario.vehicle.appendages[0]
    s1 = scenario.replace(beam=Beam(length=a0.length, rho=a0.beam_mass / a0.length, EI=a0.segments[0].EI,
                                    zeta=a0.zeta))
    return s1, qm
