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

Kinds: ``bang-bang`` (eq. 10), ``zv`` / ``zvd`` / ``ei`` (input-shaped, :mod:`.shaped`),
``time-optimal`` / ``time-optimal-robust`` (bang-bang with switch times solved for the modes,
:mod:`.timeoptimal`) and ``smooth`` (versine acceleration, :mod:`.smooth`), all with peak
|Omega0'| = c; ``table`` (Omega0'(t) from a CSV file, :mod:`.table`).  Each class also says
``piecewise_constant_accel``: True when Omega0' is constant between ``switch_times`` (every kind
but ``smooth`` and a ``linear`` table), which a plant that integrates each piece with Omega0'
held may rely on; read it with ``getattr(man, "piecewise_constant_accel", False)`` so that a
maneuver that does not say is treated as the general case.

Your own slew without editing the package (:mod:`.user`): ``maneuver.kind =
"path/to/file.py:Name"``, ``"package.module:Name"`` or a name published in the entry-point group
``mjslew.maneuvers`` (:data:`ENTRY_POINT_GROUP`), naming a class with the protocol and a
``from_scenario(s)`` classmethod; ``maneuver.params`` is a free table for its settings.  It is
checked when built: rest-to-rest (Omega0 = 0 at t0 and tf, theta0 from 0 to theta_f), switch
times ascending from t0 to tf, ``rate`` the integral of ``accel`` and ``angle`` of ``rate``,
``scalars`` equal to them; any failure is one line naming the class
(:class:`mjslew.errors.UserCodeError`).

Cost: :func:`estimate_cost` (s) is the estimated wall time [s] of building a scenario's maneuver,
from the class's own ``estimate_cost`` classmethod (the time-optimal designs have one), for a
caller that says or refuses long work first (a shaper on many modes is tabulated and cheap; the
time-optimal designs grow as cells^2: robust on modes 1-7 of the paper's beam ~100 s).
"""

from mjslew.maneuvers.base import (Maneuver, register, kinds, builtin_kinds, from_scenario, estimate_cost,
                                   ENTRY_POINT_GROUP)
from mjslew.maneuvers.bangbang import BangBang
from mjslew.maneuvers.shaped import Shaped
from mjslew.maneuvers.timeoptimal import TimeOptimal, TimeOptimalRobust
from mjslew.maneuvers.smooth import Smooth
from mjslew.maneuvers.table import Table

__all__ = ["Maneuver", "register", "kinds", "builtin_kinds", "from_scenario", "estimate_cost",
           "ENTRY_POINT_GROUP", "BangBang", "Shaped", "TimeOptimal", "TimeOptimalRobust", "Smooth", "Table"]
