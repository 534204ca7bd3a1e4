"""Maneuvers: the commanded rigid-body slew theta0(t), Omega0(t), Omega0'(t).

A maneuver is any object with the :class:`Maneuver` protocol.  Each module of this package
registers its kinds with :func:`register`; the scenario key ``maneuver.kind`` picks one
(default ``"bang-bang"``, the paper's eq. 10).  Adding a maneuver is one new file here::

    from mjslew.maneuvers import register

    @register("my-slew")
    class MySlew:
        @classmethod
        def from_scenario(cls, s): ...
        # theta_f, t0, tf, duration, switch_times, angle(t), rate(t), accel(t), scalars(t)

Both plants use only the protocol: the feedforward torque is I_C times the step average of
Omega0' (from ``rate``), the measurements are taken relative to ``angle`` and ``rate``, and
the linear plant splits its RK4 step at every ``switch_times`` entry (compiled, it needs Omega0'
constant between them: :func:`mjslew.plants.linear.accel_table`).
"""

from mjslew.maneuvers.base import Maneuver, register, kinds, from_scenario
from mjslew.maneuvers.bangbang import BangBang

__all__ = ["Maneuver", "register", "kinds", "from_scenario", "BangBang"]
