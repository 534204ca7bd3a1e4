"""A user's controllers for mjslew, kept outside the package.

Fly one on both plants and check it headless::

    mjslew run examples/hub_pd.toml --out out/pd --require "mujoco.residual_tip_rms_m < 0.6"

where ``examples/hub_pd.toml`` says ``controller.kind = "examples/my_designs.py:HubPD"``.
"""
import numpy as np


class HubPD:
    """PD on the hub-angle error plus rate feedback at beam sensors collocated with actuators.

    ``controller.params``: ``kp`` [N m/rad], ``kd`` [N m s/rad] on the hub, ``kv``
    [N m s/rad] on each beam actuator (its sensor's rate relative to the hub).
    """

    def __init__(self, scenario, ctx):
        p = scenario.controller.params
        self.kp, self.kd, self.kv = p.get("kp", 20.0), p.get("kd", 200.0), p.get("kv", 1.0)
        self.y, self.u = ctx.layout, ctx.inputs               # named slices, no offsets
        act, sen = scenario.actuators.positions, scenario.sensors.positions
        self.pair = [sen.index(a) for a in act if a in sen]   # collocated sensor of each actuator

    def reset(self):
        pass                                                  # no state

    def step(self, t, y):
        u = np.zeros(self.u.size)
        u[self.u.T3] = -self.kp * y[self.y.theta] - self.kd * y[self.y.theta_rate]
        rates = y[self.y.sen_rate] - y[self.y.theta_rate]     # beam section rates relative to the hub
        for i, j in enumerate(self.pair):
            u[self.u.beam.start + i] = -self.kv * rates[j]
        return u
