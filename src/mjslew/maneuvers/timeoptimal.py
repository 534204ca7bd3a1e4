"""Time-optimal rest-to-rest slews of the flexible spacecraft (Singh, Kabamba & McClamroch 1989).

``maneuver.kind = "time-optimal"`` is the shortest slew of the rigid angle theta_f with
|Omega0'| <= c (the bang-bang's c: the same peak hub torque I_C c) that leaves the elastic
modes ``maneuver.shaper_modes`` at rest at t_f; ``"time-optimal-robust"`` also zeroes the
derivative of the residual with respect to each mode's frequency (the analogue of ZVD).  As
for the shapers, the modes are the continuum model's (the non-rotating structure, damping
beam.zeta): the slew's centrifugal stiffening is not in the design.

The command is bang-bang, Omega0' = +-c, with switches t_1 < ... < t_n inside (0, T).  Write
it as steps: Omega0' = sum_k Da_k H(t - t_k) over t_0 = 0, t_1..t_n, t_{n+1} = T with
Da = c [1, -2, 2, ..., -2, 1] (the slew starts with +c).  A mode q'' + 2 zeta omega q'
+ omega^2 q = -Psi Omega0' responds to each step with e^{p (t - t_k)} at its poles p = omega
(-zeta +- i sqrt(1 - zeta^2)), so, with tau_k = T - t_k, the conditions at T are

    rigid angle   sum_k Da_k tau_k^2 / 2 = theta_f
    rigid rate    sum_k Da_k tau_k       = 0
    zero residual sum_k Da_k e^{p tau_k} = 0                    (real and imaginary part)
    robust        sum_k Da_k tau_k e^{p tau_k} = 0              (d/d omega of the residual)

2 + 2m equations for m modes (2 + 4m robust), so n = 2m + 1 switches (4m + 1) and T.  These
equations have many solutions; the minimum-time one is found first on a grid: for a fixed T
the largest angle reachable with |Omega0'| <= c under the (linear) rest and residual
conditions is a linear program, feasible T are those with that angle >= theta_f, so
bisection on T gives the minimum time up to the grid, and the LP optimum is bang-bang.  Its
switches (fractional cells split) seed a Levenberg-Marquardt solve of the exact equations
above on the damped modes, which must converge to round-off, keep 0 < t_1 < ... < t_n < T
and stay within a few cells of the LP's T; otherwise the design is refused with a
ScenarioError.  The undamped one-mode case has a closed-form check (an antisymmetric
profile, one root in T), in tests/model/test_maneuvers_timeoptimal.py.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from mjslew.maneuvers.base import register

__all__ = ["TimeOptimal", "TimeOptimalRobust", "conditions", "max_angle", "minimum_time", "design"]

# LP grid: cells per period of the fastest designed mode (the LP optimum resolves a pulse to a
# cell, and the Newton solve starts within a cell of the answer), bounded for LP size.
_CELLS_PER_PERIOD = 50
_MIN_CELLS, _MAX_CELLS = 1000, 40000
_NEWTON_TOL = 1e-10          # max |residual| of the scaled conditions at convergence (round-off ~1e-13)
# Design cost model (TimeOptimal.estimate_cost): ~COST_COEFF x cells^2 x conditions^1.35 s, fitted
# on ten designs (the paper's beam, modes 1..3 to 1..7, both variants: 0.17 s to 100 s) on the
# 2-core development machine; within a factor 2 of each.  The LP bisection dominates.
COST_COEFF = 5.3e-9
COST_CELL_EXP, COST_ROW_EXP = 2.0, 1.35


def _poles(omegas, zeta) -> np.ndarray:
    """Upper poles p = omega (-zeta + i sqrt(1 - zeta^2)) [1/s] of the designed modes."""
    return np.asarray(omegas, dtype=float) * complex(-zeta, math.sqrt(1.0 - zeta * zeta))


def _jumps(n: int) -> np.ndarray:
    """Da / c for n switches: [1, -2, 2, ..., -+2, +-1] (the slew starts at +c and ends at rest)."""
    return np.concatenate([[1.0], 2.0 * (-1.0) ** np.arange(1, n + 1), [-(-1.0) ** n]])


def conditions(x, *, theta: float, c: float, omegas, zeta: float, robust: bool):
    """The end conditions at T of a +-c profile and their Jacobian.

    Parameters
    ----------
    x : array_like
        (n + 1,) the switch times t_1..t_n [s] then T [s] (n odd).
    theta, c : float
        |theta_f| [rad] and c [rad/s^2].
    omegas, zeta
        Designed modes' frequencies [rad/s] and damping [-].
    robust : bool
        Add the zero-derivative conditions.

    Returns
    -------
    F, J : np.ndarray
        (2 + 2m [+ 2m],) dimensionless residuals [angle / theta_f - 1, rate / (c T_r),
        Re/Im of the residual sum over c (and of the derivative sum over c T_r) per mode]
        with T_r = 2 sqrt(theta / c) the rigid bang-bang time; J their (., n + 1) Jacobian.
    """
    x = np.asarray(x, dtype=float)
    n = len(x) - 1
    T = x[-1]
    tau = T - np.concatenate([[0.0], x[:-1], [T]])          # tau_k = T - t_k, k = 0..n+1
    da = _jumps(n)                                          # Da_k / c
    Tr = 2.0 * math.sqrt(theta / c)
    F, J = [], []

    def add(f, fp):
        # sum_k Da_k f(tau_k): d/dt_k = -Da_k f'(tau_k); d/dT = sum_{k <= n} Da_k f'(tau_k)
        g = da * fp
        F.append(np.sum(da * f))
        J.append(np.concatenate([-g[1:-1], [np.sum(g[:-1])]]))

    add(0.5 * c * tau**2 / theta, c * tau / theta)
    F[-1] -= 1.0
    add(tau / Tr, np.full_like(tau, 1.0 / Tr))
    for p in _poles(omegas, zeta):
        e = np.exp(p * tau)
        pairs = [(e, p * e)]
        if robust:
            pairs.append((tau * e / Tr, (1.0 + p * tau) * e / Tr))
        for f, fp in pairs:
            add(f.real, fp.real)
            add(f.imag, fp.imag)
    return np.array(F), np.array(J)


def _cells(T: float, n_cells: int, omegas, zeta: float, robust: bool):
    """Per-cell integrals of the linear conditions for a piecewise-constant Omega0' on n_cells."""
    edges = np.linspace(0.0, T, n_cells + 1)
    ta, tb = T - edges[:-1], T - edges[1:]                  # tau at each cell's start and end
    rows = [ta - tb]                                        # rate: int dt
    for p in _poles(omegas, zeta):
        # int e^{p tau} dt over the cell, and int tau e^{p tau} dt = [e^{p tau}(tau/p - 1/p^2)]
        I = (np.exp(p * ta) - np.exp(p * tb)) / p
        rows += [I.real, I.imag]
        if robust:
            G = lambda s: np.exp(p * s) * (s / p - 1.0 / p**2)  # noqa: E731
            I2 = G(ta) - G(tb)
            rows += [I2.real, I2.imag]
    A = np.array(rows)
    A /= np.max(np.abs(A), axis=1, keepdims=True)
    return A, 0.5 * (ta**2 - tb**2), edges                  # angle: int tau dt per unit Omega0'


def max_angle(T: float, *, c: float, omegas, zeta: float, robust: bool, n_cells: int):
    """The largest rest-to-rest angle [rad] in time T [s] with |Omega0'| <= c and the modes at rest.

    Returns (angle [rad], Omega0' per cell [rad/s^2] (n_cells,), cell edges [s] (n_cells + 1,)).
    A linear program (HiGHS) over a piecewise-constant Omega0'.
    """
    from scipy.optimize import linprog
    A, ang, edges = _cells(T, n_cells, omegas, zeta, robust)
    r = linprog(-ang, A_eq=A, b_eq=np.zeros(len(A)), bounds=[(-c, c)] * n_cells, method="highs")
    if r.status != 0:
        return -math.inf, None, edges
    return -r.fun, r.x, edges


def minimum_time(*, theta: float, c: float, omegas, zeta: float, robust: bool, tol: float = 1e-6):
    """Bisection on T [s] of :func:`max_angle` >= theta: (T, Omega0' per cell, cell edges)."""
    Tr = 2.0 * math.sqrt(theta / c)
    P1 = 2.0 * math.pi / min(omegas)
    lo, hi = Tr, Tr + P1

    def n_cells(T):
        return int(min(_MAX_CELLS, max(_MIN_CELLS, _CELLS_PER_PERIOD * T * max(omegas) / (2 * math.pi))))

    def ok(T):
        return max_angle(T, c=c, omegas=omegas, zeta=zeta, robust=robust, n_cells=n_cells(T))[0] >= theta

    for _ in range(20):
        if ok(hi):
            break
        lo, hi = hi, hi + P1
    else:
        return None
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    ang, u, edges = max_angle(hi, c=c, omegas=omegas, zeta=zeta, robust=robust, n_cells=n_cells(hi))
    return hi, u, edges


def _switches_of_cells(u, edges, c) -> list:
    """Switch times [s] of a cell profile: runs of +-c, a fractional cell split into its two parts."""
    dt = edges[1] - edges[0]
    runs = []                                       # [sign, length]
    prev = 1.0
    for v in np.clip(u / c, -1.0, 1.0):
        plus, minus = (1.0, dt * (1 + v) / 2), (-1.0, dt * (1 - v) / 2)
        for sg, ln in ((plus, minus) if prev > 0 else (minus, plus)):
            if ln <= 1e-9 * dt:
                continue
            if runs and runs[-1][0] == sg:
                runs[-1][1] += ln
            else:
                runs.append([sg, ln])
            prev = sg
    # drop slivers (LP round-off) by merging them into their neighbours
    while True:
        i = next((k for k, r in enumerate(runs) if r[1] < 1e-6 * dt and 0 < k < len(runs) - 1), None)
        if i is None:
            break
        runs[i - 1][1] += runs[i][1] + runs[i + 1][1]
        del runs[i:i + 2]
    if runs[0][0] < 0:
        return None
    return list(np.cumsum([r[1] for r in runs])[:-1])


def _refine(sw, T0, kw):
    """The exact switch times from the grid's: a root (square system) or min T on the conditions."""
    from scipy.optimize import least_squares, minimize
    x0 = np.array(list(sw) + [T0])
    m = len(kw["omegas"])
    if len(x0) == 2 + (4 if kw["robust"] else 2) * m:       # as many unknowns as conditions
        sol = least_squares(lambda x: conditions(x, **kw)[0], x0, jac=lambda x: conditions(x, **kw)[1],
                            method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200 * len(x0))
        return sol.x
    # more switches than conditions (notch pulses of a long slew): minimise T subject to them
    n = len(x0)
    D = np.eye(n) - np.eye(n, k=-1)                          # D x = [t_1, t_2 - t_1, ..., T - t_n]
    cons = [{"type": "eq", "fun": lambda x: conditions(x, **kw)[0], "jac": lambda x: conditions(x, **kw)[1]},
            {"type": "ineq", "fun": lambda x: D @ x, "jac": lambda x: D}]
    sol = minimize(lambda x: x[-1], x0, jac=lambda x: np.eye(n)[-1], method="SLSQP", constraints=cons,
                   options={"ftol": 1e-15, "maxiter": 1000})
    x = sol.x
    # a pulse that closed up is two switches fewer: drop it and solve again
    g = np.diff(np.concatenate([[0.0], x]))
    k = next((i for i in range(1, n - 1) if g[i] < 1e-7), None)
    if k is not None:
        return _refine(np.delete(x[:-1], [k - 1, k]), x[-1], kw)
    return x


@functools.lru_cache(maxsize=64)
def design(theta: float, c: float, omegas: tuple, zeta: float, robust: bool, kind: str = "time-optimal"):
    """Switch times (t_1..t_n) [s] and T [s] of the minimum-time slew (see the module docstring).

    ``theta`` = |theta_f| [rad], ``c`` [rad/s^2], ``omegas`` [rad/s], ``zeta`` [-].  Raises
    ScenarioError (naming ``maneuver.kind = kind``) when no solution is found or it fails its checks.
    """
    from mjslew.scenario import ScenarioError
    kw = dict(theta=theta, c=c, omegas=omegas, zeta=zeta, robust=robust)
    where = f"maneuver.kind = {kind!r} (modes at {', '.join(f'{w:.4g}' for w in omegas)} rad/s, c = {c:g})"
    lp = minimum_time(**kw)
    if lp is None:
        raise ScenarioError(f"{where}: no rest-to-rest slew within 20 mode-1 periods of the rigid one")
    T_lp, u, edges = lp
    sw = _switches_of_cells(u, edges, c)
    if sw is None:
        raise ScenarioError(f"{where}: the minimum-time profile starts with -c")
    x = _refine(sw, T_lp, kw)
    F = conditions(x, **kw)[0]
    gaps = np.diff(np.concatenate([[0.0], x]))
    cell = edges[1] - edges[0]
    if not np.all(gaps > 0):
        raise ScenarioError(f"{where}: the switch times lost their order 0 < t_1 < ... < T")
    if not np.max(np.abs(F)) < _NEWTON_TOL:
        raise ScenarioError(f"{where}: the switch-time equations did not converge (residual "
                            f"{np.max(np.abs(F)):.2g})")
    if abs(x[-1] - T_lp) > 3 * cell:
        raise ScenarioError(f"{where}: the switch-time equations converged to T = {x[-1]:.6g} s, "
                            f"not the minimum time {T_lp:.6g} s of the grid")
    return tuple(float(t) for t in x[:-1]), float(x[-1])


@dataclass(frozen=True)
class TimeOptimal:
    """The time-optimal rest-to-rest slew (``maneuver.kind = "time-optimal"``)."""
    theta_f: float                  # slew angle [rad] (sign gives direction)
    c: float                        # |Omega0'| [rad/s^2]
    switches: tuple                 # t_1..t_n [s] after t0, ascending (n odd)
    T: float                        # duration t_f - t_0 [s]
    t0: float = 0.0                 # start [s]
    _b: np.ndarray = field(init=False, repr=False, compare=False)   # segment starts [s]
    _a: np.ndarray = field(init=False, repr=False, compare=False)   # Omega0' per segment [rad/s^2]
    _w: np.ndarray = field(init=False, repr=False, compare=False)   # Omega0 at segment starts [rad/s]
    _th: np.ndarray = field(init=False, repr=False, compare=False)  # theta0 at segment starts [rad]

    robust = False
    piecewise_constant_accel = True     # Omega0' is constant between switch_times

    def __post_init__(self):
        b = self.t0 + np.concatenate([[0.0], np.asarray(self.switches, dtype=float)])
        a = self.sign * self.c * (-1.0) ** np.arange(len(b))
        h = np.diff(np.concatenate([b, [self.tf]]))
        w = np.concatenate([[0.0], np.cumsum(a * h)[:-1]])
        th = np.concatenate([[0.0], np.cumsum(w * h + 0.5 * a * h * h)[:-1]])
        for k, v in (("_b", b), ("_a", a), ("_w", w), ("_th", th)):
            object.__setattr__(self, k, v)

    @classmethod
    def from_scenario(cls, s) -> "TimeOptimal":
        """From ``maneuver.angle_deg``, ``maneuver.c`` (or ``tf``) and the continuum modes ``maneuver.shaper_modes``."""
        from mjslew.model import beam
        m = s.maneuver
        modes = tuple(m.shaper_modes)
        ms = beam.modes(beam.HubBeam.from_scenario(s), max(modes), s.model.n_elements)
        omegas = tuple(float(ms.omega[k - 1]) for k in modes)
        sw, T = design(abs(m.theta_f), float(m.accel), omegas, float(s.beam.zeta), cls.robust, m.kind)
        return cls(theta_f=m.theta_f, c=float(m.accel), switches=sw, T=T)

    @classmethod
    def estimate_cost(cls, s) -> float:
        """Estimated wall time [s] of :meth:`from_scenario` (the design), before doing it.

        The LP grid of :func:`minimum_time` at T ~ T_r + P_1 / 4 (T_r the rigid bang-bang time,
        P_1 the slowest designed mode's period), with ``2 + 2m`` (robust ``2 + 4m``) conditions
        for m modes: :data:`COST_COEFF` x cells^2 x conditions^1.35 (fitted; within ~2x).
        Needs the modes' frequencies (the continuum eigen-solution, cached, ~10 ms).
        """
        from mjslew.model import beam
        m = s.maneuver
        modes = tuple(m.shaper_modes)
        ms = beam.modes(beam.HubBeam.from_scenario(s), max(modes), s.model.n_elements)
        omegas = [float(ms.omega[k - 1]) for k in modes]
        Tr = 2.0 * math.sqrt(abs(m.theta_f) / float(m.accel))
        T = Tr + 0.25 * 2.0 * math.pi / min(omegas)
        cells = min(_MAX_CELLS, max(_MIN_CELLS, _CELLS_PER_PERIOD * T * max(omegas) / (2 * math.pi)))
        rows = 1 + (4 if cls.robust else 2) * len(omegas)
        return COST_COEFF * cells ** COST_CELL_EXP * rows ** COST_ROW_EXP

    @property
    def sign(self) -> float:
        """+1 or -1: the direction of the slew."""
        return 1.0 if self.theta_f >= 0 else -1.0

    @property
    def duration(self) -> float:
        """t_f - t_0 [s]."""
        return self.T

    @property
    def tf(self) -> float:
        """End of the slew [s]."""
        return self.t0 + self.T

    @property
    def switch_times(self) -> tuple:
        """(t_0, t_1, ..., t_n, t_f) [s]: where Omega0' jumps."""
        return (self.t0,) + tuple(self.t0 + t for t in self.switches) + (self.tf,)

    def _seg(self, t):
        t = np.asarray(t, dtype=float)
        j = np.clip(np.searchsorted(self._b, t, side="right") - 1, 0, len(self._b) - 1)
        return t, j, t - self._b[j], (t >= self.t0) & (t < self.tf)

    def accel(self, t):
        """Omega0'(t) [rad/s^2]: +-c, right-continuous at the switches; zero outside [t0, tf)."""
        t, j, _, on = self._seg(t)
        return np.where(on, self._a[j], 0.0)

    def rate(self, t):
        """Omega0(t) [rad/s]."""
        t, j, d, on = self._seg(t)
        return np.where(on, self._w[j] + self._a[j] * d, 0.0)

    def angle(self, t):
        """theta0(t) [rad]: 0 before t0, theta_f from tf on."""
        t, j, d, on = self._seg(t)
        th = self._th[j] + self._w[j] * d + 0.5 * self._a[j] * d * d
        return np.where(on, th, np.where(t >= self.tf, self.theta_f, 0.0))

    def scalars(self, t: float):
        """(Omega0, Omega0') at one time, as plain floats."""
        if t < self.t0 or t >= self.tf:
            return 0.0, 0.0
        j = int(np.searchsorted(self._b, t, side="right")) - 1
        a = float(self._a[j])
        return float(self._w[j]) + a * (t - float(self._b[j])), a


@register("time-optimal-robust")
class TimeOptimalRobust(TimeOptimal):
    """The time-optimal slew with zero frequency derivative too (``maneuver.kind = "time-optimal-robust"``)."""
    robust = True


register("time-optimal")(TimeOptimal)
