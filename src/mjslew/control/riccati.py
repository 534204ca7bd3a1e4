r"""Finite-time Riccati differential equations with convergence factors, eqs. (14)-(19), (37), (62)-(66).

python-control and scipy solve only *algebraic* Riccati equations; the time-varying ones
of the paper are integrated here by DOP853 on the ``n (n + 1) / 2`` independent entries of
the symmetric solution, either by :func:`scipy.integrate.solve_ivp` (``method="scipy"``,
the reference) or by the compiled transcription of the same integrator in
:mod:`mjslew.control.dop853` (``method="compiled"``, the default wherever A(t) is constant
or a :class:`RateMatrix`, which every design DE is).  Same tableau, same step control,
same ``rtol``/``atol``: the two differ by round-off (tests/control/test_design_fast.py).

Controller (backward from the end condition, eq. 19)

.. math::

    \dot S = -Q - S A^* - A^{*T} S + S B R^{-1} B^T S,  \quad S(t_h) = S_1,
    \quad A^*(t) = A(t) + \alpha I                                        (17)

Observer (forward from the initial condition, eq. 37a)

.. math::

    \dot P = (A + \beta I) P + P (A + \beta I)^T - P C^T R_E^{-1} C P + Q_E,
    \quad P(t_i) = P_0

(the paper has R_E = I).  The algebraic solutions with the same convergence factors
(:func:`control_are`, :func:`filter_are`) are the end/initial conditions the paper uses
(eqs. 63-66, 72) and the references the time-varying solutions are measured against.

The extreme second-order case of eq. (62) (Figs. 4 and 5) is :func:`demo_solution`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import scipy.linalg

from mjslew.errors import DesignConditionError

__all__ = [
    "RateMatrix", "METHODS", "RiccatiSolution", "gain_grid", "control_are", "filter_are",
    "solve_control_rde", "solve_filter_rde", "relative_deviation",
    "demo_A_star", "demo_B", "demo_solution", "demo_independent_until", "demo_deviation_table",
]

RTOL = 1e-9     # solve_ivp relative tolerance (the brief: ~1e-9)
METHODS = ("auto", "compiled", "scipy")   # integrator choice of the *_rde functions

MatrixFunction = Callable[[float], np.ndarray]


@dataclass(frozen=True, eq=False)
class RateMatrix:
    r"""A(t) quadratic in a slew rate that is affine in t: the form of every design DE.

    .. math:: A(t) = A_0 + \Omega A_1 + \Omega^2 A_2, \qquad \Omega = \dot\Omega_0 (t - t_z)

    On a half-interval of the bang-bang slew Omega0(t) is affine (eq. 10b); A_CC and A_EE
    are A0 + Omega0^2 A2 (eqs. 12a, 28), the rigid translation matrix of eq. (3a) has an
    Omega0 term as well.  Callable (t [s] -> (n, n)), so the scipy path uses the same object.

    Attributes
    ----------
    A0, A1, A2 : (n, n) [1/s^2 and 1/s blocks; per rad/s; per (rad/s)^2]
    Omega0_dot : slope of Omega [rad/s^2]
    t_z : time at which Omega = 0 [s]
    """
    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    Omega0_dot: float = 0.0
    t_z: float = 0.0

    @classmethod
    def constant(cls, A) -> "RateMatrix":
        """A time-invariant A (A1 = A2 = 0)."""
        A = np.asarray(A, dtype=float)
        return cls(A, np.zeros_like(A), np.zeros_like(A))

    def __call__(self, t: float) -> np.ndarray:
        """A(t)  (n, n)."""
        Om = self.Omega0_dot * (t - self.t_z)
        return self.A0 + Om * self.A1 + Om * Om * self.A2


# --------------------------------------------------------------------------------------
# symmetric-matrix packing: the ODE state is the upper triangle, row by row
# --------------------------------------------------------------------------------------

class _SymPacker:
    """vech / unvech for n x n symmetric matrices by index arrays (no Python loops)."""

    def __init__(self, n: int):
        self.n = n
        self.iu = np.triu_indices(n)
        full = np.empty((n, n), dtype=int)
        full[self.iu] = np.arange(len(self.iu[0]))
        full.T[self.iu] = np.arange(len(self.iu[0]))
        self.full = full                       # full[i, j] = position of X_ij in the packed vector

    def pack(self, X: np.ndarray) -> np.ndarray:
        return X[self.iu]

    def unpack(self, y: np.ndarray) -> np.ndarray:
        """(m,) -> (n, n), or (m, k) -> (k, n, n)."""
        if y.ndim == 1:
            return y[self.full]
        return np.moveaxis(y[self.full], -1, 0)


class RiccatiSolution:
    """A Riccati DE solution sampled on a time grid.

    Attributes
    ----------
    t : (n_t,) increasing sample times [s]
    X : (n_t, n, n) symmetric solution S(t) or P(t) at ``t``.  From the compiled
        integrator it is unpacked on first use; :meth:`times` forms the gains from the
        packed upper triangles either way (one arithmetic, whether X was unpacked or not)
    X_bar : (n, n) the algebraic solution it is compared with (S_bar_0 or P_bar_0)
    nfev : right-hand-side evaluations used by the integrator
    """

    def __init__(self, t: np.ndarray, X_bar: np.ndarray, nfev: int, *, X: Optional[np.ndarray] = None,
                 packed: Optional[np.ndarray] = None, reverse: bool = False):
        if (X is None) == (packed is None):
            raise ValueError("RiccatiSolution needs exactly one of X and packed")
        if packed is None:                  # one arithmetic for products either way (times)
            packed, reverse = X[(slice(None),) + np.triu_indices(X.shape[1])], False
        self.t, self.X_bar, self.nfev = t, X_bar, nfev
        self._X, self._packed, self._reverse = X, np.ascontiguousarray(packed), bool(reverse)

    @property
    def n(self) -> int:
        """Order of the solution matrix."""
        return len(self.X_bar)

    @property
    def X(self) -> np.ndarray:
        """(n_t, n, n) S(t_k) or P(t_k), symmetric; unpacked from the integrator's rows on first use."""
        if self._X is None:
            from mjslew.control import dop853
            self._X = dop853.unpack(self._packed, self.n, self._reverse)   # C-contiguous (n_t, n, n)
        return self._X

    def unpack_into(self, out: np.ndarray) -> np.ndarray:
        """Write X (n_t, n, n) into ``out`` (C-contiguous) without keeping a copy; returns ``out``."""
        if out.shape != (len(self.t), self.n, self.n) or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous of shape {(len(self.t), self.n, self.n)}")
        if self._X is not None:
            out[...] = self._X
            return out
        from mjslew.control import dop853
        return dop853.unpack_into(self._packed, self.n, self._reverse, out)

    def times(self, G: np.ndarray, *, out: Optional[np.ndarray] = None, transpose: bool = False) -> np.ndarray:
        """``G X(t_k)`` for every sample, or ``X(t_k) G^T`` with ``transpose`` (X is symmetric).

        Parameters
        ----------
        G : (r, n)
        out : (n_t, r, n) (or (n_t, n, r) with ``transpose``) C-contiguous array to write, else new

        Returns
        -------
        np.ndarray
            ``out``.  Eq. (18b) is ``S.times(-B^T / r)``, eq. (36) ``P.times(-C_E / 2, transpose=True)``.
        """
        G = np.ascontiguousarray(G, dtype=np.float64)
        r, n = G.shape
        shape = (len(self.t), n, r) if transpose else (len(self.t), r, n)
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape:
            raise ValueError(f"out has shape {out.shape}, expected {shape}")
        from mjslew.control import dop853
        if out.flags.c_contiguous:
            return dop853.packed_product(self._packed, n, self._reverse, G, transpose, out)
        out[...] = dop853.packed_product(self._packed, n, self._reverse, G, transpose, np.empty(shape))
        return out

    def deviation(self) -> np.ndarray:
        """(n_t,) worst scaled entry of X(t) - X_bar (see :func:`relative_deviation`)."""
        return relative_deviation(self.X, self.X_bar)

    def max_deviation(self, *, t_min: float = -np.inf, t_max: float = np.inf) -> Optional[float]:
        """Largest :meth:`deviation` over ``t_min <= t <= t_max``; None if no sample lies there."""
        sel = (self.t >= t_min) & (self.t <= t_max)
        if not np.any(sel):
            return None
        return float(np.max(relative_deviation(self.X[sel], self.X_bar)))


def relative_deviation(X: np.ndarray, X_bar: np.ndarray) -> np.ndarray:
    r"""Worst entry of the deviation of X from X_bar, scaled entry by entry (Figs. 4-5).

    .. math:: \max_{ij} |X_{ij} - \bar X_{ij}| / \sqrt{\bar X_{ii} \bar X_{jj}}

    On the diagonal this is exactly |X_ii / X_bar_ii - 1|, the paper's S_11 / S_bar_011
    measure.  Off the diagonal the plain ratio X_ij / X_bar_ij - 1 is meaningless where
    X_bar_ij is (nearly) zero - in the 8 x 8 controller Riccati matrix some off-diagonal
    entries are 1e-3 of their row/column scale, and their ratio swamps the measure - so
    off-diagonal deviations are taken relative to the correlation scale
    sqrt(X_bar_ii X_bar_jj) instead, which is never smaller than |X_bar_ij| (X_bar > 0).
    For the eq. (62) case the diagonal entry S_11 is the worst, as in the paper.

    Parameters
    ----------
    X : (n_t, n, n) or (n, n)
    X_bar : (n, n) symmetric positive definite

    Returns
    -------
    (n_t,) array (or a float for a single matrix)
    """
    X = np.asarray(X, dtype=float)
    single = X.ndim == 2
    X = X[None] if single else X
    d = np.sqrt(np.abs(np.diag(X_bar)))
    dev = (np.abs(X - X_bar[None]) / np.outer(d, d)[None]).reshape(len(X), -1).max(axis=1)
    return float(dev[0]) if single else dev


def gain_grid(t_i: float, t_h: float, dt: float) -> np.ndarray:
    """Uniform grid from t_i to t_h inclusive with spacing at most ``dt``."""
    n = max(1, int(np.ceil((t_h - t_i) / dt - 1e-9)))
    return np.linspace(t_i, t_h, n + 1)


def _as_function(A) -> MatrixFunction:
    if callable(A):
        return A
    A = np.asarray(A, dtype=float)
    return lambda t: A


# --------------------------------------------------------------------------------------
# algebraic Riccati equations
# --------------------------------------------------------------------------------------

def control_are(A, B, Q, R, *, alpha: float = 0.0) -> np.ndarray:
    r"""Algebraic solution S_bar of eq. (19) with A* = A + alpha I (eqs. 63, 68a).

    .. math:: 0 = -Q - \bar S A^* - A^{*T} \bar S + \bar S B R^{-1} B^T \bar S

    Raises
    ------
    numpy.linalg.LinAlgError
        If (A + alpha I, B) is not stabilizable (scipy's solver fails).
    """
    A = np.asarray(A, dtype=float)
    As = A + alpha * np.eye(len(A))
    S = scipy.linalg.solve_continuous_are(As, B, Q, R)
    return 0.5 * (S + S.T)


def filter_are(A, C, Q_E, *, beta: float = 0.0, R_E=None) -> np.ndarray:
    r"""Algebraic solution P_bar_0 of eq. (72), the dual of :func:`control_are`.

    .. math:: 0 = (\bar A + \beta I)\bar P + \bar P (\bar A + \beta I)^T
                  - \bar P C^T R_E^{-1} C \bar P + Q_E
    """
    A = np.asarray(A, dtype=float)
    C = np.asarray(C, dtype=float)
    R_E = np.eye(len(C)) if R_E is None else R_E
    As = A + beta * np.eye(len(A))
    P = scipy.linalg.solve_continuous_are(As.T, C.T, Q_E, R_E)
    return 0.5 * (P + P.T)


# --------------------------------------------------------------------------------------
# differential Riccati equations
# --------------------------------------------------------------------------------------

def _scale(*mats) -> float:
    """Magnitude for the absolute tolerance: the largest entry of the given matrices."""
    return max(float(np.max(np.abs(M))) for M in mats if M is not None and np.size(M)) or 1.0


def _integrate(rhs, y0, t_span, t_eval, rtol, atol):
    from scipy.integrate import solve_ivp              # the reference path only (~0.3 s import)
    sol = solve_ivp(rhs, t_span, y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover - solve_ivp failure is a numerical bug, not a user error
        raise DesignConditionError("riccati", f"Riccati integration failed: {sol.message}")
    return sol


def _pick_method(A, method: str) -> str:
    """'compiled' or 'scipy' for the given A and requested method."""
    if method not in METHODS:
        raise ValueError(f"method = {method!r}: must be one of {METHODS}")
    structured = isinstance(A, RateMatrix) or not callable(A)
    if method == "compiled" and not structured:
        raise ValueError("method = 'compiled' needs A as an array or a RateMatrix, not a general callable")
    if method == "auto":
        return "compiled" if structured else "scipy"
    return method


def _check_t_eval(t_eval, t_i, t_h):
    if t_eval.ndim != 1 or np.any(t_eval < t_i) or np.any(t_eval > t_h) or np.any(np.diff(t_eval) <= 0):
        raise ValueError(f"t_eval must be increasing and inside [t_i, t_h] = [{t_i:g}, {t_h:g}]")


def _integrate_compiled(A: RateMatrix, shift: float, transpose: bool, Q, M, sigma, y0, t0, t_bound,
                        t_eval_dir, rtol, atol):
    """The compiled DOP853 (:mod:`mjslew.control.dop853`); returns (Y (n_eval, m), nfev)."""
    from mjslew.control import dop853
    n = len(Q)
    f64 = lambda X: np.ascontiguousarray(X, dtype=np.float64)   # noqa: E731
    G = [A.A0 + shift * np.eye(n), A.A1, A.A2]
    G = [f64(X.T if transpose else X) for X in G]
    Y, nfev, status, t_fail = dop853.integrate(
        G[0], G[1], G[2], f64(Q), f64(M), float(sigma), float(A.Omega0_dot), float(A.t_z), f64(y0),
        float(t0), float(t_bound), f64(t_eval_dir), float(rtol), float(atol))
    if status != dop853.STATUS_OK:
        raise DesignConditionError("riccati", f"Riccati integration failed at t = {t_fail:.6g} s: required "
                                              f"step size is less than spacing between numbers")
    return Y, int(nfev)


def solve_control_rde(A, B, Q, R, *, t_i: float, t_h: float, S_h: np.ndarray, alpha: float = 0.0,
                      t_eval: Optional[np.ndarray] = None, S_bar: Optional[np.ndarray] = None,
                      rtol: float = RTOL, method: str = "auto") -> RiccatiSolution:
    r"""Eq. (19): integrate the controller Riccati DE backward from S(t_h) = S_h.

    .. math:: \dot S = -Q - S A^* - A^{*T} S + S B R^{-1} B^T S, \quad A^* = A(t) + \alpha I

    Parameters
    ----------
    A : (n, n) array, :class:`RateMatrix`, or callable t -> (n, n)
        A(t) *without* the convergence factor (it is added here, eq. 17).
    B : (n, p); Q : (n, n) > 0; R : (p, p) > 0
    t_i, t_h : the interval tau = [t_i, t_h) [s]
    S_h : (n, n) end condition S_1
    alpha : convergence factor [1/s]
    t_eval : increasing sample times in [t_i, t_h]; default: 201 uniform samples
    S_bar : algebraic reference stored in the result; default ``S_h``
    rtol : integrator relative tolerance
    method : "scipy" (solve_ivp, the reference), "compiled" (:mod:`mjslew.control.dop853`,
        A must be an array or a RateMatrix) or "auto" (compiled where it applies)

    Returns
    -------
    RiccatiSolution
        ``X[k]`` = S(t_eval[k]).
    """
    method = _pick_method(A, method)
    A_struct = A if isinstance(A, RateMatrix) else (None if callable(A) else RateMatrix.constant(A))
    A = _as_function(A)
    B = np.asarray(B, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = len(Q)
    BRB = B @ np.linalg.solve(np.atleast_2d(R), B.T)
    aI = alpha * np.eye(n)
    pk = _SymPacker(n)

    # Eq. (19)
    def rhs(t, y):
        S = pk.unpack(y)
        SA = S @ (A(t) + aI)
        dS = -Q - SA - SA.T + S @ BRB @ S
        return pk.pack(dS)

    t_eval = np.linspace(t_i, t_h, 201) if t_eval is None else np.asarray(t_eval, dtype=float)
    _check_t_eval(t_eval, t_i, t_h)
    S_h = 0.5 * (S_h + S_h.T)
    atol = rtol * 1e-3 * _scale(S_h, S_bar, Q)
    if method == "compiled":
        Y, nfev = _integrate_compiled(A_struct, alpha, False, Q, BRB, -1.0, pk.pack(S_h), t_h, t_i,
                                      t_eval[::-1], rtol, atol)
        # rows in decreasing time: unpacked (reversed) on first use of .X
        return RiccatiSolution(t_eval, S_h if S_bar is None else S_bar, nfev, packed=Y, reverse=True)
    sol = _integrate(rhs, pk.pack(S_h), (t_h, t_i), t_eval[::-1], rtol, atol)
    return RiccatiSolution(t_eval, S_h if S_bar is None else S_bar, sol.nfev, X=pk.unpack(sol.y[:, ::-1]))


def solve_filter_rde(A, C, Q_E, *, t_i: float, t_h: float, P_i: np.ndarray, beta: float = 0.0,
                     R_E=None, t_eval: Optional[np.ndarray] = None, P_bar: Optional[np.ndarray] = None,
                     rtol: float = RTOL, method: str = "auto") -> RiccatiSolution:
    r"""Eq. (37a): integrate the observer Riccati DE forward from P(t_i) = P_i.

    .. math:: \dot P = (A + \beta I) P + P (A + \beta I)^T - P C^T R_E^{-1} C P + Q_E

    Parameters are as in :func:`solve_control_rde` with C : (m, n), Q_E : (n, n) > 0,
    R_E : (m, m) > 0 (default I, as in the paper) and beta the observer convergence factor.
    """
    method = _pick_method(A, method)
    A_struct = A if isinstance(A, RateMatrix) else (None if callable(A) else RateMatrix.constant(A))
    A = _as_function(A)
    C = np.asarray(C, dtype=float)
    Q_E = np.asarray(Q_E, dtype=float)
    n = len(Q_E)
    R_E = np.eye(len(C)) if R_E is None else np.atleast_2d(R_E)
    CRC = C.T @ np.linalg.solve(R_E, C)
    bI = beta * np.eye(n)
    pk = _SymPacker(n)

    # Eq. (37a)
    def rhs(t, y):
        P = pk.unpack(y)
        AP = (A(t) + bI) @ P
        dP = AP + AP.T - P @ CRC @ P + Q_E
        return pk.pack(dP)

    t_eval = np.linspace(t_i, t_h, 201) if t_eval is None else np.asarray(t_eval, dtype=float)
    _check_t_eval(t_eval, t_i, t_h)
    P_i = 0.5 * (P_i + P_i.T)
    atol = rtol * 1e-3 * _scale(P_i, P_bar, Q_E)
    if method == "compiled":
        # eq. (37a) as the shared form: G = (A + beta I)^T, so X G + G^T X = P A_b^T + A_b P
        Y, nfev = _integrate_compiled(A_struct, beta, True, Q_E, CRC, 1.0, pk.pack(P_i), t_i, t_h,
                                      t_eval, rtol, atol)
        return RiccatiSolution(t_eval, P_i if P_bar is None else P_bar, nfev, packed=Y)
    sol = _integrate(rhs, pk.pack(P_i), (t_i, t_h), t_eval, rtol, atol)
    return RiccatiSolution(t_eval, P_i if P_bar is None else P_bar, sol.nfev, X=pk.unpack(sol.y))


# --------------------------------------------------------------------------------------
# the extreme second-order case of eq. (62), Figs. 4 and 5
# --------------------------------------------------------------------------------------

def demo_A_star(demo, alpha: float) -> RateMatrix:
    r"""Eq. (62): A*(t) = [[alpha, 1], [-phi(t) K22 - Lambda, alpha - D]], phi = phi0 t^2.

    The convergence factor is already inside A*; the phi K22 term has the sign printed in
    eq. (62) (with K22 > 0 it stiffens the mode, growing to phi(t_end) K22 >> omega1^2).
    Returned as a :class:`RateMatrix` with Omega = t (Omega0_dot = 1, t_z = 0), so that
    A*(t) = A*_0 + t^2 A_2 and the compiled integrator applies.
    """
    Lam = demo.omega1**2
    D = 2.0 * demo.zeta * demo.omega1
    # Eq. (62)
    A0 = np.array([[alpha, 1.0], [-Lam, alpha - D]])
    A2 = np.array([[0.0, 0.0], [-demo.phi0 * demo.K22, 0.0]])
    return RateMatrix(A0, np.zeros((2, 2)), A2, Omega0_dot=1.0, t_z=0.0)


def demo_B() -> np.ndarray:
    """B_C = [0; 1] of the eq. (62) case."""
    return np.array([[0.0], [1.0]])


def demo_solution(demo, alpha: float, *, S1_scale: float = 1.0, n_samples: int = 501) -> RiccatiSolution:
    """S(t) of eq. (19) for the eq. (62) case on [0, t_end) with S(t_end) = S1_scale * S_bar_0.

    S_bar_0 is the algebraic solution for A*_0 = A*(phi = 0) (eq. 63); Q = R = I.
    """
    A = demo_A_star(demo, alpha)
    B, Q, R = demo_B(), np.eye(2), np.eye(1)
    # Eq. (63): S_bar_0 from A*_0 (alpha already inside A*, so alpha=0 here)
    S0 = control_are(A(0.0), B, Q, R)
    t = np.linspace(0.0, demo.t_end, n_samples)
    return solve_control_rde(A, B, Q, R, t_i=0.0, t_h=demo.t_end, S_h=S1_scale * S0, alpha=0.0,
                             t_eval=t, S_bar=S0)


def demo_independent_until(demo, alpha: float, *, S1_scale: float, tol: float = 1e-3,
                           reference: Optional[RiccatiSolution] = None,
                           solution: Optional[RiccatiSolution] = None) -> Optional[float]:
    r"""End of the part of [0, t_end) on which S(t) no longer depends on the end condition [s].

    Two solutions of eq. (19) that differ only in S(t_end) (``S1_scale * S_bar_0`` and
    ``S_bar_0``) approach each other backward in time.  The window is [0, t*] where
    t* is the last sample before which their worst entry-wise difference, relative to
    S_bar_0, stays below ``tol``.  ``tol = 1e-3`` is five times below the smallest
    deviation the paper reads off Fig. 5 (0.5 % at alpha = 12), so inside the window the
    end condition contributes at most a fifth of what is measured.  (A closed-loop time
    constant would be a poor proxy here: at large alpha A*_0 - B K_bar has a nearly
    repeated eigenvalue, so the end-condition transient is far from a pure exponential.)
    Returns None if the solutions never agree that well.
    """
    ref = demo_solution(demo, alpha, S1_scale=1.0) if reference is None else reference
    sol = demo_solution(demo, alpha, S1_scale=S1_scale) if solution is None else solution
    S0 = ref.X_bar
    d = np.sqrt(np.abs(np.diag(S0)))
    diff = np.abs(sol.X - ref.X) / np.outer(d, d)
    bad = diff.reshape(len(sol.t), -1).max(axis=1) > tol
    if bad[0]:
        return None
    k = int(np.argmax(bad)) - 1 if np.any(bad) else len(sol.t) - 1
    return float(sol.t[k])


def demo_deviation_table(demo, *, alphas=None, S1_scale: float = 1.0, tol: float = 1e-3) -> list[dict]:
    """Max deviation of S(t) from S_bar_0 at each alpha (Fig. 5 with S1_scale = 1, Fig. 4 otherwise).

    With ``S1_scale != 1`` (Fig. 4) the measure covers only the part of the interval that
    no longer depends on the end condition, t <= :func:`demo_independent_until` (None
    where no such part exists).

    Returns
    -------
    list of dict with keys ``alpha``, ``max_deviation``, ``t_max`` (end of the measured
    window), ``solution`` (the :class:`RiccatiSolution`).
    """
    alphas = demo.alphas if alphas is None else alphas
    rows = []
    for a in alphas:
        sol = demo_solution(demo, a, S1_scale=S1_scale)
        if S1_scale == 1.0:
            t_max = demo.t_end
        else:
            t_max = demo_independent_until(demo, a, S1_scale=S1_scale, tol=tol, solution=sol)
        dev = None if t_max is None else sol.max_deviation(t_max=t_max)
        rows.append({"alpha": float(a), "max_deviation": dev, "t_max": t_max, "solution": sol})
    return rows
