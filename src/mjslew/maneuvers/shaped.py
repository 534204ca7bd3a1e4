"""Input-shaped slews: the bang-bang acceleration convolved with a ZV, ZVD or EI shaper.

``maneuver.kind = "zv" | "zvd" | "ei"`` shapes eq. (10)'s bang-bang command (same angle,
same peak acceleration c, so the same peak hub torque I_C c) with impulses designed on the
elastic modes ``maneuver.shaper_modes`` (default [1]; several modes are convolved, Singer &
Seering 1990).  The modes' frequencies and damping are the continuum model's (the
non-rotating structure: the slew's centrifugal stiffening is not in the design, which is
the point of testing it on both plants).

Shapers for frequency omega [rad/s] and damping zeta, K = exp(-zeta pi / sqrt(1 - zeta^2)),
half damped period T = pi / (omega sqrt(1 - zeta^2)):

* ZV:  A = [1, K] / (1 + K),                t = [0, T]
* ZVD: A = [1, 2K, K^2] / (1 + K)^2,        t = [0, T, 2T]
* EI:  A = [(1 + V)/4, (1 - V)/2, (1 + V)/4], t = [0, T, 2T]  (the undamped EI amplitudes with
  vibration tolerance V = ``maneuver.ei_tolerance``, on the damped period; exact for zeta = 0)

Each shaper's amplitudes are positive and sum to 1, so the shaped acceleration never exceeds c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjslew.maneuvers.bangbang import BangBang
from mjslew.maneuvers.base import register

__all__ = ["Shaped", "shaper", "convolve"]


def shaper(kind: str, omega: float, zeta: float, ei_tolerance: float = 0.05) -> tuple:
    """(amplitudes, times [s]) of one shaper for a mode of omega [rad/s] and damping zeta [-]."""
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    T = math.pi / wd
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    if kind == "zv":
        return np.array([1.0, K]) / (1.0 + K), np.array([0.0, T])
    if kind == "zvd":
        return np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2, np.array([0.0, T, 2.0 * T])
    if kind == "ei":
        V = ei_tolerance
        return np.array([(1 + V) / 4, (1 - V) / 2, (1 + V) / 4]), np.array([0.0, T, 2.0 * T])
    raise ValueError(f"unknown shaper {kind!r}")


def convolve(a: tuple, b: tuple) -> tuple:
    """The shaper whose impulses are every pair of ``a``'s and ``b``'s (amplitudes multiply, times add)."""
    A = np.outer(a[0], b[0]).ravel()
    t = np.add.outer(a[1], b[1]).ravel()
    order = np.argsort(t, kind="stable")
    return A[order], t[order]


@dataclass(frozen=True)
class Shaped:
    """sum_i A_i x_bb(t - t_i) for x = angle, rate, accel of the bang-bang ``base``."""
    base: BangBang
    amplitudes: tuple       # A_i [-], positive, summing to 1
    times: tuple            # t_i [s], ascending, t_0 = 0
    t0: float = 0.0

    piecewise_constant_accel = True     # Omega0' is constant between switch_times

    @classmethod
    def from_scenario(cls, s) -> "Shaped":
        """Shaper ``maneuver.kind`` on ``maneuver.shaper_modes`` of the scenario's continuum model."""
        from mjslew.model import beam
        m = s.maneuver
        modes = tuple(m.shaper_modes)
        ms = beam.modes(beam.HubBeam.from_scenario(s), max(modes), s.model.n_elements)
        sh = None
        for k in modes:
            one = shaper(m.kind, float(ms.omega[k - 1]), s.beam.zeta, m.ei_tolerance)
            sh = one if sh is None else convolve(sh, one)
        return cls(base=BangBang.from_scenario(s), amplitudes=tuple(sh[0]), times=tuple(sh[1]))

    @property
    def theta_f(self) -> float:
        """Slew angle [rad]."""
        return self.base.theta_f

    @property
    def c(self) -> float:
        """Peak |Omega0'| [rad/s^2] (the bang-bang's: the shaper's amplitudes sum to 1)."""
        return self.base.c

    @property
    def duration(self) -> float:
        """Bang-bang duration plus the shaper's length [s]."""
        return self.base.duration + self.times[-1]

    @property
    def tf(self) -> float:
        """End of the shaped slew [s]."""
        return self.t0 + self.duration

    @property
    def switch_times(self) -> tuple:
        """Every shifted switch of the bang-bang [s], ascending, duplicates merged."""
        ts = sorted({round(ti + sw, 15) for ti in self.times for sw in self.base.switch_times})
        return tuple(ts)

    def _sum(self, f, t):
        t = np.asarray(t, dtype=float)
        return sum(A * f(t - self.t0 - ti) for A, ti in zip(self.amplitudes, self.times))

    def angle(self, t):
        """theta0(t) [rad]."""
        return self._sum(self.base.angle, t)

    def rate(self, t):
        """Omega0(t) [rad/s]."""
        return self._sum(self.base.rate, t)

    def accel(self, t):
        """Omega0'(t) [rad/s^2]."""
        return self._sum(self.base.accel, t)

    def scalars(self, t: float) -> tuple:
        """(Omega0, Omega0') at one time as plain floats."""
        W = Wd = 0.0
        for A, ti in zip(self.amplitudes, self.times):
            w, wd = self.base.scalars(t - self.t0 - ti)
            W += A * w
            Wd += A * wd
        return W, Wd


for _kind in ("zv", "zvd", "ei"):
    register(_kind)(type(f"Shaped_{_kind}", (Shaped,), {"__doc__": f"The {_kind.upper()}-shaped bang-bang slew."}))
