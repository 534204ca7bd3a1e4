"""A smooth rest-to-rest slew: a versine acceleration pulse per half (``maneuver.kind = "smooth"``).

With h the half-duration and tau = t - t0 (sign s of theta_f; zero outside [t0, tf)):

    Omega0'(t) = +s c sin^2(pi tau / h) = s (c/2) (1 - cos(2 pi tau / h))      on [0, h)
    Omega0'(t) = -s c sin^2(pi (tau - h) / h)                                 on [h, 2h)

Peak |Omega0'| is c at the middle of each half (the bang-bang's c: the same peak hub torque
I_C c); Omega0' and the jerk (at most pi c / h) are continuous everywhere, so the command
has no steps to excite the structure with.  Each half covers theta_f / 2 with
Omega0(h) = c h / 2, so theta_f = c h^2 / 2, h = sqrt(2 |theta_f| / c) and
t_f - t_0 = 2 sqrt(2 |theta_f| / c), sqrt(2) times the bang-bang's.  A versine rather than a
jerk-limited trapezoid: it needs no jerk limit (one key fewer) and its jerk is continuous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjslew.maneuvers.base import register

__all__ = ["Smooth"]


@register("smooth")
@dataclass(frozen=True)
class Smooth:
    """The versine rest-to-rest slew (``maneuver.kind = "smooth"``)."""
    theta_f: float          # slew angle [rad] (sign gives direction)
    c: float                # peak |Omega0'| [rad/s^2]
    t0: float = 0.0         # start [s]

    piecewise_constant_accel = False     # Omega0' varies inside each segment

    @classmethod
    def from_scenario(cls, s) -> "Smooth":
        """From ``maneuver.angle_deg`` and ``maneuver.c`` (or ``maneuver.tf``, through c = 4 theta_f / t_f^2)."""
        return cls(theta_f=s.maneuver.theta_f, c=float(s.maneuver.accel))

    @property
    def sign(self) -> float:
        """+1 or -1: the direction of the slew."""
        return 1.0 if self.theta_f >= 0 else -1.0

    @property
    def h(self) -> float:
        """Half-duration sqrt(2 |theta_f| / c) [s]."""
        return math.sqrt(2.0 * abs(self.theta_f) / self.c)

    @property
    def duration(self) -> float:
        """t_f - t_0 = 2 sqrt(2 |theta_f| / c) [s]."""
        return 2.0 * self.h

    @property
    def tf(self) -> float:
        """End of the slew [s]."""
        return self.t0 + self.duration

    @property
    def switch_times(self) -> tuple:
        """(t_0, t_0 + h, t_f) [s]: the ends of the two pulses (Omega0' is continuous there)."""
        return (self.t0, self.t0 + self.h, self.tf)

    def _parts(self, t):
        t = np.asarray(t, dtype=float)
        tau = np.clip(t - self.t0, 0.0, self.duration)
        second = tau >= self.h
        sig = np.where(second, tau - self.h, tau)                # time into the current pulse [s]
        return t, tau, second, sig, 2.0 * np.pi / self.h

    def accel(self, t):
        """Omega0'(t) [rad/s^2]; zero outside [t0, tf)."""
        t, _, second, sig, k = self._parts(t)
        a = 0.5 * self.c * (1.0 - np.cos(k * sig)) * np.where(second, -1.0, 1.0)
        return self.sign * np.where((t >= self.t0) & (t < self.tf), a, 0.0)

    def rate(self, t):
        """Omega0(t) [rad/s]: c/2 (sig - sin(k sig)/k) up, then down from c h / 2; zero outside."""
        t, _, second, sig, k = self._parts(t)
        ramp = 0.5 * self.c * (sig - np.sin(k * sig) / k)
        w = np.where(second, 0.5 * self.c * self.h - ramp, ramp)
        return self.sign * np.where((t >= self.t0) & (t < self.tf), w, 0.0)

    def angle(self, t):
        """theta0(t) [rad]: 0 before t0, theta_f from tf on."""
        t, _, second, sig, k = self._parts(t)
        up = 0.5 * self.c * (0.5 * sig**2 + (np.cos(k * sig) - 1.0) / k**2)
        h = self.h
        th = np.where(second, 0.25 * self.c * h * h + 0.5 * self.c * h * sig - up, up)
        th = np.where(t >= self.tf, abs(self.theta_f), np.where(t < self.t0, 0.0, th))
        return self.sign * th

    def scalars(self, t: float):
        """(Omega0, Omega0') at one time, as plain floats."""
        if t < self.t0 or t >= self.tf:
            return 0.0, 0.0
        h = self.h
        sig = t - self.t0
        second = sig >= h
        if second:
            sig -= h
        k = 2.0 * math.pi / h
        a = 0.5 * self.c * (1.0 - math.cos(k * sig))
        ramp = 0.5 * self.c * (sig - math.sin(k * sig) / k)
        if second:
            return self.sign * (0.5 * self.c * h - ramp), -self.sign * a
        return self.sign * ramp, self.sign * a
