r"""Finite-time stability of the modeled closed loop: the supremum time constant, eqs. (75)-(83).

For the homogeneous closed loop eta_A' = A_tilde(t) eta_A (eq. 75), with U_a(t) the
instantaneous eigenvectors of A_tilde(t) (columns of unit 2-norm) and Lambda_a(t) its
eigenvalues, the Lyapunov function V = eta_A^T B_a eta_A, B_a = (U_a U_a^H)^-1 (eqs. 77-78),
equals |xi|^2 with xi = U_a^-1 eta_A, and

.. math::

    \dot V = \xi^H C_a \xi, \qquad C_a(t) = 2\,\mathrm{Re}\,\Lambda_a + U_a^H \dot B_a U_a   (80)

C_a is Hermitian, so if all its eigenvalues are negative (81), |xi(t)| <= |xi(t_i)|
exp(-(t - t_i) / pi) with the supremum time constant

.. math:: \pi = 2 / \min_t |\lambda_m[C_a(t)]|                                        (82)

lambda_m being the eigenvalue closest to zero.  For a constant A_tilde, B_a' = 0 and
pi = 1 / min |Re lambda(A_tilde)|.  pi is *undefined* (None, with the reason) when (81)
fails at some t or when eigenvalues of A_tilde(t) collide (U_a near-singular).

B_a' is a central difference in t.  B_a itself does not depend on the order or the phases
of the unit eigenvectors (U D D^H U^H = U U^H for unitary diagonal D, and permutations
cancel likewise), so the difference is well defined whatever order LAPACK returns; the
eigenvectors at t +- h are still matched to those at t (assignment on |u_i^H u_j|, phase
aligned) because a match that is ambiguous or poor is how a collision shows up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

__all__ = [
    "unit_eigen", "match_eigenvectors", "C_a_matrix", "STC", "supremum_time_constant_of",
    "supremum_time_constant", "condition_76", "AlphaSearch", "optimal_alpha",
]

COND_MAX = 1e8          # cond(U_a) above this: eigenvalues (nearly) collide, pi undefined
MIN_OVERLAP = 0.9       # |u_i(t)^H u_i(t +- h)| below this: eigenvectors not continuous at step h


def unit_eigen(A: np.ndarray):
    """Eigenvalues and unit-2-norm eigenvectors of A (columns)."""
    lam, U = np.linalg.eig(A)
    U = U / np.linalg.norm(U, axis=0)
    return lam, U


def match_eigenvectors(U_ref: np.ndarray, U: np.ndarray):
    """Reorder and re-phase the columns of U to follow those of U_ref.

    Returns
    -------
    order : (n,) column order, U[:, order] matches U_ref column by column
    U_matched : U[:, order] with each column's phase aligned (u_ref^H u real positive)
    min_overlap : smallest |u_ref_i^H u_i| of the matching (1 = identical directions)
    """
    O = np.abs(U_ref.conj().T @ U)
    from scipy.optimize import linear_sum_assignment
    rows, cols = linear_sum_assignment(-O)
    order = cols[np.argsort(rows)]
    Um = U[:, order]
    ip = np.einsum("ij,ij->j", U_ref.conj(), Um)
    Um = Um * np.exp(-1j * np.angle(ip))
    return order, Um, float(np.min(np.abs(ip)))


def C_a_matrix(A_of_t: Callable[[float], np.ndarray], t: float, h: float):
    """Eq. (80) at time t by a central difference of B_a over [t - h, t + h].

    Returns
    -------
    C_a : (n, n) Hermitian
    lam : (n,) eigenvalues of A_tilde(t)
    info : dict with ``cond_U`` (condition number of U_a(t)), ``min_overlap`` (eigenvector
        continuity over +-h) and ``min_gap`` (smallest eigenvalue separation at t)
    """
    lam, U = unit_eigen(A_of_t(t))
    _, Um, ov_m = match_eigenvectors(U, unit_eigen(A_of_t(t - h))[1])
    _, Up, ov_p = match_eigenvectors(U, unit_eigen(A_of_t(t + h))[1])
    # Eq. (78)
    B_m = np.linalg.inv(Um @ Um.conj().T)
    B_p = np.linalg.inv(Up @ Up.conj().T)
    B_dot = (B_p - B_m) / (2.0 * h)
    # Eq. (80)
    C = np.diag(2.0 * lam.real) + U.conj().T @ B_dot @ U
    C = 0.5 * (C + C.conj().T)
    d = np.abs(lam[:, None] - lam[None, :])
    np.fill_diagonal(d, np.inf)
    return C, lam, {"cond_U": float(np.linalg.cond(U)), "min_overlap": min(ov_m, ov_p),
                    "min_gap": float(d.min()) if len(lam) > 1 else np.inf}


@dataclass(frozen=True, eq=False)
class STC:
    """Result of the supremum-time-constant evaluation (eqs. 80-82)."""
    pi: Optional[float]             # eq. (82) [s]; None when undefined
    reason: str                     # why pi is undefined ("" when defined)
    t: np.ndarray                   # (n_s,) sample times
    lambda_m: np.ndarray            # (n_s,) eigenvalue of C_a(t) closest to zero (nan if not computed)
    lambda_max: np.ndarray          # (n_s,) largest eigenvalue of C_a(t): (81) needs < 0
    cond_U: np.ndarray              # (n_s,) condition number of U_a(t)
    condition_81: Optional[bool]    # (81) at every sample; None if a collision stopped the scan first
    per_interval: tuple = ()        # pi of each half-interval (None where undefined)
    condition_76: Optional[bool] = None
    max_re_A_tilde_0: Optional[float] = None
    alpha: Optional[float] = None
    beta: Optional[float] = None


def supremum_time_constant_of(A_of_t: Callable[[float], np.ndarray], t_samples: Sequence[float], *,
                              h: float, cond_max: float = COND_MAX, min_overlap: float = MIN_OVERLAP) -> STC:
    """Eqs. (80)-(82) for an arbitrary matrix function sampled at ``t_samples``.

    ``A_of_t`` must be defined on [min(t) - h, max(t) + h].
    """
    ts = np.asarray(t_samples, dtype=float)
    n = len(ts)
    lam_m = np.full(n, np.nan)
    lam_max = np.full(n, np.nan)
    conds = np.full(n, np.nan)
    collision, fail81 = "", ""
    for k, t in enumerate(ts):
        C, lam, info = C_a_matrix(A_of_t, t, h)
        conds[k] = info["cond_U"]
        if info["cond_U"] > cond_max:
            collision = collision or (f"eigenvalues of A_tilde collide at t = {t:.4g} s (cond U_a = "
                                      f"{info['cond_U']:.3g}, closest pair {info['min_gap']:.3g} apart): "
                                      f"U_a is near-singular")
            continue
        if info["min_overlap"] < min_overlap:
            collision = collision or (f"eigenvectors of A_tilde are not continuous at t = {t:.4g} s over "
                                      f"h = {h:.3g} s (overlap {info['min_overlap']:.3f}; closest eigenvalue "
                                      f"pair {info['min_gap']:.3g} apart): near-collision")
            continue
        ev = np.linalg.eigvalsh(C)
        lam_max[k] = ev[-1]
        lam_m[k] = ev[np.argmin(np.abs(ev))]
        if not ev[-1] < 0:
            fail81 = fail81 or (f"condition (81) fails at t = {t:.4g} s: C_a has eigenvalue {ev[-1]:.4g} >= 0 "
                                f"(closest eigenvalue pair of A_tilde {info['min_gap']:.3g} apart)")
    # a collision is reported first: where U_a is singular, C_a means nothing
    reason = collision or fail81
    ok = reason == ""
    pi = float(2.0 / np.min(np.abs(lam_m))) if ok else None
    c81 = bool(np.all(lam_max[np.isfinite(lam_max)] < 0)) if np.any(np.isfinite(lam_max)) else None
    if c81 and not ok:
        c81 = None                  # held where evaluated, but a collision hid some samples
    return STC(pi=pi, reason=reason, t=ts, lambda_m=lam_m, lambda_max=lam_max, cond_U=conds, condition_81=c81)


def condition_76(design) -> tuple[bool, float]:
    """Condition (76): Re lambda(A_tilde_0) < 0.  Returns (holds, max Re lambda)."""
    mx = float(np.max(np.linalg.eigvals(design.A_tilde_0).real))
    return mx < 0, mx


def supremum_time_constant(design, *, n_samples: int = 200, h: Optional[float] = None) -> STC:
    """pi of a compensator design over the maneuver (eq. 82), with condition (76).

    Each half-interval is sampled at ``n_samples`` interior times (A_tilde jumps at t_1,
    where the Riccati solutions restart, so no difference straddles it); pi is the largest
    of the two intervals' values, i.e. the supremum over the whole maneuver.

    Parameters
    ----------
    design : mjslew.control.compensator.Design
    n_samples : samples per half-interval
    h : central-difference step [s]; default the gain grid spacing
    """
    h = float(design.schedule.t[1] - design.schedule.t[0]) if h is None else h
    ok76, mx76 = condition_76(design)
    pis, ts, lm, lx, cu, c81 = [], [], [], [], [], []
    reason = ""
    for i, hv in enumerate(design.intervals):
        t = np.linspace(hv.t_i + 2 * h, hv.t_h - 2 * h, n_samples)
        r = supremum_time_constant_of(lambda s, i=i: design.A_tilde(s, interval=i), t, h=h)
        pis.append(r.pi)
        ts.append(r.t); lm.append(r.lambda_m); lx.append(r.lambda_max); cu.append(r.cond_U)
        c81.append(r.condition_81)
        if r.pi is None and not reason:
            reason = f"interval {i + 1}: {r.reason}"
    ok = all(p is not None for p in pis)
    cond81 = False if False in c81 else (None if None in c81 else True)
    return STC(pi=max(pis) if ok else None, reason=reason, t=np.concatenate(ts), lambda_m=np.concatenate(lm),
               lambda_max=np.concatenate(lx), cond_U=np.concatenate(cu), condition_81=cond81,
               per_interval=tuple(pis), condition_76=ok76, max_re_A_tilde_0=mx76,
               alpha=design.alpha, beta=design.beta)


@dataclass(frozen=True, eq=False)
class AlphaSearch:
    """alpha* minimising pi(alpha, beta = 3 alpha) (eq. 83)."""
    alpha_opt: Optional[float]
    pi_opt: Optional[float]
    table: tuple = ()               # ((alpha, pi or None, reason), ...) every evaluation, sorted
    stc_opt: Optional[STC] = None


def _pi_at(scenario, alpha, qm, n_samples, observer_start):
    from mjslew.control.compensator import DesignConditionError, design
    try:
        d = design(scenario, alpha=alpha, beta=3.0 * alpha, qm=qm, observer_start=observer_start)
    except DesignConditionError as e:
        return None, str(e), None
    r = supremum_time_constant(d, n_samples=n_samples)
    return r.pi, r.reason, r


def optimal_alpha(scenario, *, alphas: Optional[Sequence[float]] = None, refine: bool = True,
                  n_samples: int = 60, xatol: float = 0.05, observer_start: Optional[str] = None,
                  progress=None) -> AlphaSearch:
    """Eq. (83) along beta = 3 alpha: a grid, then a bounded scalar search around the best point.

    Where pi is undefined (a condition fails, or eigenvalues collide) the point is skipped;
    if it is undefined everywhere, ``alpha_opt`` is None and ``table`` says why at each alpha.

    Parameters
    ----------
    scenario : mjslew.scenario.Scenario
    alphas : the grid (default 1, 2, ..., 12 1/s)
    refine : bounded scalar search between the grid neighbours of the best grid point
    n_samples : STC samples per half-interval
    xatol : alpha tolerance of the refinement [1/s]
    observer_start : passed to :func:`mjslew.control.compensator.design`
    progress : optional callable ``progress(n_done, alpha, pi)`` after each design evaluated
    """
    from mjslew.model import quasimodal
    alphas = np.arange(1.0, 12.01, 1.0) if alphas is None else np.asarray(alphas, dtype=float)
    qm = quasimodal.from_scenario(scenario, n_modes=scenario.compensator.n_modeled)
    rows = {}
    stcs = {}

    def ev(a):
        a = float(a)
        if a not in rows:
            pi, why, r = _pi_at(scenario, a, qm, n_samples, observer_start)
            rows[a] = (a, pi, why)
            stcs[a] = r
            if progress is not None:
                progress(len(rows), a, pi)
        return rows[a][1]

    for a in alphas:
        ev(a)
    good = [(p, a) for a, (_, p, _) in rows.items() if p is not None]
    if not good:
        return AlphaSearch(alpha_opt=None, pi_opt=None, table=tuple(sorted(rows.values())))
    _, a_best = min(good)
    if refine and len(alphas) > 1:
        srt = np.sort(alphas)
        k = int(np.searchsorted(srt, a_best))
        lo, hi = srt[max(k - 1, 0)], srt[min(k + 1, len(srt) - 1)]
        if hi > lo:
            from scipy.optimize import minimize_scalar
            big = 10.0 * max(p for p, _ in good)
            minimize_scalar(lambda a: ev(a) if ev(a) is not None else big, bounds=(lo, hi),
                            method="bounded", options={"xatol": xatol})
    good = [(p, a) for a, (_, p, _) in rows.items() if p is not None]
    p_best, a_best = min(good)
    return AlphaSearch(alpha_opt=a_best, pi_opt=p_best, table=tuple(sorted(rows.values())), stc_opt=stcs[a_best])
