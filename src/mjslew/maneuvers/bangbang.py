"""Zero-order maneuver: the minimum-time bang-bang slew of eq. (10).

    Omega0'(t) = +c on [t0, t1),  -c on [t1, tf];   t1 = (t0 + tf) / 2
    Omega0(t)  = c (t - t0)  on [t0, t1),  -c (t - tf) on [t1, tf]          (10b)
    theta_f    = c (tf - t0)^2 / 4

Beyond tf the commanded motion is at rest at theta_f. Negative slew angles flip the sign of
c. The commanded torque of the rigid slew is I_C Omega0'(t) about the mass centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjslew.maneuvers.base import register

__all__ = ["BangBang"]


@register("bang-bang")
@dataclass(frozen=True)
class BangBang:
    """The minimum-time rest-to-rest slew of eq. (10) (``maneuver.kind = "bang-bang"``)."""
    theta_f: float          # slew angle [rad] (sign gives direction)
    c: float                # |Omega0'| [rad/s^2]
    t0: float = 0.0         # start [s]

    piecewise_constant_accel = True     # Omega0' is constant between switch_times

    @classmethod
    def from_scenario(cls, s) -> "BangBang":
        """From ``maneuver.angle_deg`` and ``maneuver.c`` (or ``maneuver.tf``)."""
        return cls(theta_f=s.maneuver.theta_f, c=s.maneuver.accel)

    @property
    def duration(self) -> float:
        """t_f - t_0 = 2 sqrt(|theta_f| / c) [s]."""
        return 2.0 * np.sqrt(abs(self.theta_f) / self.c)

    @property
    def switch_times(self) -> tuple:
        """(t_0, t_1, t_f) [s]: where Omega0' jumps."""
        return (self.t0, self.t1, self.tf)

    @property
    def t1(self) -> float:
        """Switching time (end of the first half-interval)."""
        return self.t0 + 0.5 * self.duration

    @property
    def tf(self) -> float:
        """End of the slew [s]."""
        return self.t0 + self.duration

    @property
    def sign(self) -> float:
        """+1 or -1: the direction of the slew."""
        return 1.0 if self.theta_f >= 0 else -1.0

    @property
    def half_intervals(self):
        """The paper's control/estimation intervals tau = [t_i, t_h) (Sec. V)."""
        return [(self.t0, self.t1), (self.t1, self.tf)]

    def scalars(self, t: float):
        """(Omega0, Omega0') at one time, as plain floats (fast path for per-step loops)."""
        if t < self.t0 or t >= self.tf:
            return 0.0, 0.0
        if t < self.t1:
            return self.sign * self.c * (t - self.t0), self.sign * self.c
        return -self.sign * self.c * (t - self.tf), -self.sign * self.c

    def accel(self, t):
        """Omega0'(t) [rad/s^2], eq. (10a); zero outside [t0, tf)."""
        t = np.asarray(t, dtype=float)
        a = np.where(t < self.t1, self.c, -self.c) * self.sign
        return np.where((t >= self.t0) & (t < self.tf), a, 0.0)

    def rate(self, t):
        """Omega0(t) [rad/s], eq. (10b)."""
        t = np.asarray(t, dtype=float)
        up = self.c * (t - self.t0)
        down = -self.c * (t - self.tf)
        w = np.where(t < self.t1, up, down)
        return self.sign * np.where((t >= self.t0) & (t < self.tf), w, 0.0)

    def angle(self, t):
        """theta0(t) [rad]."""
        t = np.asarray(t, dtype=float)
        tau = np.clip(t - self.t0, 0.0, self.duration)
        h = 0.5 * self.duration
        up = 0.5 * self.c * tau**2
        down = 0.5 * self.c * h**2 + self.c * h * (tau - h) - 0.5 * self.c * (tau - h) ** 2
        return self.sign * np.where(tau < h, up, down)
