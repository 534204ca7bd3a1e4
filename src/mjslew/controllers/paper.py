"""``controller.kind = "paper"``: the reduced-order compensator of Secs. V-VII.

The design (:func:`mjslew.control.compensator.design`: Riccati DEs with alpha and beta, observer with
disturbance states, K_D, rigid-body LQR, gain schedule) is made once; the per-step law is
:class:`mjslew.control.runtime.Runtime` on every plant (its step is the compiled
:func:`mjslew.control.fastcb.step_y`), natively inside MuJoCo when ``controller.compiled`` is true.
"""

from __future__ import annotations

import numpy as np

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


class _VehicleLyModes:
    """A vehicle's :class:`mjslew.model.vehicle.VehicleModes` seen as a one-beam ModeSet by the
    design: ``slope(s)`` gives the L_y stations of eq. (44) on *every* appendage; the rest is
    delegated (``w(s)``: the first appendage).

    The design asks for slopes at the arc lengths s = y L_1 (``compensator.Ly_positions`` times
    ``beam.length`` = L_1); each y is a station on every appendage a, at y L_a.  Stations on
    the first appendage only leave W = L_y^T L_y blind to what the others do: on two-arrays
    the 7 modes' slopes on px alone span them only to 2.2e-10 (cond W = 8.8e17), and the K_D of
    eq. (60) that "minimises" J_D there holds px's tip at 0.06 mm by bending mx's to 0.9 m,
    with |K_D| = 418 and a closed loop A_tilde_0 unstable at Re = +3.46 1/s (issue 19).
    """

    def __init__(self, ms, lengths):
        self._ms = ms
        self._L = tuple(float(x) for x in lengths)

    def slope(self, s):
        """(n_app len(s), N) slopes at y L_a on each appendage a (appendage-major), y = s / L_1
        [rad kg^-1/2]."""
        s = np.asarray(s, dtype=float)
        y = s / self._L[0]          # the first appendage at s itself (one appendage: unchanged)
        return np.vstack([self._ms.slope(0, s)] + [self._ms.slope(a, y * La) for a, La in
                                                   enumerate(self._L) if a > 0])

    def w(self, s):
        """(len(s), N) deflection of the first appendage at arc lengths s [m] [m kg^-1/2]."""
        return self._ms.w(0, s)

    def __getattr__(self, name):
        return getattr(self._ms, name)


def vehicle_design_inputs(scenario):
    """(scenario, model) for :func:`mjslew.control.compensator.design` of a vehicle scenario.

    The model is the vehicle's quasimodal model with ``compensator.n_modeled`` modes and the
    devices at their addresses (:func:`mjslew.plants.vehicle_quasimodal`).  Each of
    ``compensator.Ly_positions`` (y/L) is a slope station of eq. (44) on every appendage, at
    y L_a (:class:`_VehicleLyModes`; ``beam.length`` = the first appendage's length L_1 in the
    returned scenario, which nothing else reads), so J_D of eq. (53) weighs every appendage.
    A non-collinear vehicle's Coriolis coupling G_ee is not in the design model (eq. (5a) as
    printed); the plants fly it.

    Returns
    -------
    (Scenario, VehicleQuasimodal)
    """
    import dataclasses
    from mjslew.plants import vehicle_quasimodal
    from mjslew.scenario import Beam
    qm = vehicle_quasimodal(scenario, scenario.compensator.n_modeled)
    lengths = [a.length for a in scenario.vehicle.appendages]
    qm = dataclasses.replace(qm, modes=_VehicleLyModes(qm.modes, lengths))
    a0 = scenario.vehicle.appendages[0]
    s1 = scenario.replace(beam=Beam(length=a0.length, rho=a0.beam_mass / a0.length, EI=a0.segments[0].EI,
                                    zeta=a0.zeta))
    return s1, qm
