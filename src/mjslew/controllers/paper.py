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
    return Runtime(design(scenario), dt=ctx.dt, accommodation=k.accommodation, rigid=k.rigid,
                   hold_compensation=k.hold_compensation, disturbance_reset=k.disturbance_reset)
