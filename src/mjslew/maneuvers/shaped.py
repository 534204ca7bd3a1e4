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

Evaluation: up to :data:`SUM_MAX_IMPULSES` impulses, ``angle`` / ``rate`` / ``accel`` / ``scalars``
are the sum over the impulses of the shifted bang-bang (cost per call proportional to the
impulses).  A shaper convolved over many modes has many (ZVD on modes 1-7: 3^7 = 2187 impulses,
6561 switch times), so above that the shaped command is tabulated once at construction: Omega0'
on every segment between switch times and Omega0, theta0 at every switch time, each from the
same sums (round-off equal to them, no accumulation), and every evaluation is a binary search
plus the segment's closed form.  :meth:`Shaped.estimate_cost` is the construction's cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjslew.maneuvers.bangbang import BangBang
from mjslew.maneuvers.base import register

__all__ = ["Shaped", "shaper", "convolve", "SUM_MAX_IMPULSES"]

# Impulses up to which the shaped command is evaluated as the sum over impulses (every built-in
# and docs/claims.md number: at most 9); above, tabulated once (module docstring).
SUM_MAX_IMPULSES = 32
# Measured cost of tabulating: ~COST_PER_PAIR s per (impulse, switch time) pair (three vector
# sums over the switch times per impulse; ZVD on modes 1-7, 2187 x 6561 pairs: ~0.3 s).
COST_PER_PAIR = 2e-8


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
    _tab: tuple = field(init=False, repr=False, compare=False)   # (b, a, W, th) or None (sums)

    piecewise_constant_accel = True     # Omega0' is constant between switch_times

    def __post_init__(self):
        object.__setattr__(self, "_tab", None)
        if len(self.amplitudes) <= SUM_MAX_IMPULSES:
            return
        b = np.asarray(self.switch_times, dtype=float)
        mid = 0.5 * (b[1:] + b[:-1])
        a = np.zeros(len(mid))
        W = np.zeros(len(b))
        th = np.zeros(len(b))
        for A, ti in zip(self.amplitudes, self.times):       # the same sums, once per impulse
            a += A * self.base.accel(mid - self.t0 - ti)
            W += A * self.base.rate(b - self.t0 - ti)
            th += A * self.base.angle(b - self.t0 - ti)
        for v in (b, a, W, th):
            v.setflags(write=False)
        object.__setattr__(self, "_tab", (b, a, W, th))

    @classmethod
    def estimate_cost(cls, s) -> float:
        """Estimated wall time [s] of :meth:`from_scenario` (the modes and, for many impulses, the
        table): :data:`COST_PER_PAIR` x impulses x switch times (at most 3 per impulse)."""
        m = s.maneuver
        per = 2 if m.kind == "zv" else 3
        n = per ** len(m.shaper_modes)
        return 0.01 + (COST_PER_PAIR * n * 3 * n if n > SUM_MAX_IMPULSES else 0.0)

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
        """Every shifted switch of the bang-bang [s], ascending, near-duplicates merged.

        Each is the first float at which the shifted bang-bang sees its jump (``accel`` is
        right-continuous, so at a reported switch it already has the new value); two within
        1e-12 relative are one switch, the later kept.
        """
        ts = []
        for ti in self.times:
            for sw in self.base.switch_times:
                t = self.t0 + ti + sw
                while (t - self.t0) - ti < sw:        # first float where the base sees the jump
                    t = float(np.nextafter(t, np.inf))
                ts.append(t)
        out = []
        for t in sorted(ts):
            if out and t - out[-1] <= 1e-12 * max(1.0, abs(t)):
                out[-1] = t
            else:
                out.append(t)
        return tuple(out)

    def _sum(self, f, t):
        t = np.asarray(t, dtype=float)
        return sum(A * f(t - self.t0 - ti) for A, ti in zip(self.amplitudes, self.times))

    def _table(self, what, t):
        b, a, W, th = self._tab
        t = np.asarray(t, dtype=float)
        j = np.clip(np.searchsorted(b, t, side="right") - 1, 0, len(a) - 1)
        d = t - b[j]
        on = (t >= b[0]) & (t < b[-1])
        if what == "accel":
            return np.where(on, a[j], 0.0)
        if what == "rate":
            return np.where(on, W[j] + a[j] * d, 0.0)
        inside = th[j] + W[j] * d + 0.5 * a[j] * d * d
        return np.where(on, inside, np.where(t >= b[-1], th[-1], th[0]))

    def angle(self, t):
        """theta0(t) [rad]."""
        if self._tab is not None:
            return self._table("angle", t)
        return self._sum(self.base.angle, t)

    def rate(self, t):
        """Omega0(t) [rad/s]."""
        if self._tab is not None:
            return self._table("rate", t)
        return self._sum(self.base.rate, t)

    def accel(self, t):
        """Omega0'(t) [rad/s^2]."""
        if self._tab is not None:
            return self._table("accel", t)
        return self._sum(self.base.accel, t)

    def scalars(self, t: float) -> tuple:
        """(Omega0, Omega0') at one time as plain floats."""
        if self._tab is not None:
            b, a, W, _ = self._tab
            if t < b[0] or t >= b[-1]:
                return 0.0, 0.0
            j = int(np.searchsorted(b, t, side="right")) - 1
            aj = float(a[j])
            return float(W[j]) + aj * (t - float(b[j])), aj
        W = Wd = 0.0
        for A, ti in zip(self.amplitudes, self.times):
            w, wd = self.base.scalars(t - self.t0 - ti)
            W += A * w
            Wd += A * wd
        return W, Wd


for _kind in ("zv", "zvd", "ei"):
    register(_kind)(type(f"Shaped_{_kind}", (Shaped,), {"__doc__": f"The {_kind.upper()}-shaped bang-bang slew."}))
