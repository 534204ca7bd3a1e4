r"""Reduced-order compensator of Sharony & Meirovitch, Secs. IV-VI: K_C(t), K_E(t), K_D.

Pipeline (:func:`design`):

1. :class:`ReducedModel` - the modeled elastic system (N = ``compensator.n_modeled`` modes)
   partitioned as z_e = [z_C | z_O | z_R] (eqs. 11-12) and the observer's state
   eta_E = [z_C | z_O | f_E] (eqs. 24-30).  Every matrix here is in *partition order*
   (controlled, observed, residual; each block [positions; rates]).
2. On each half-interval tau = [t_i, t_h) of the bang-bang slew (Sec. V):
   the controller Riccati DE (19) backward from S(t_h) = S1_scale S_bar_0 and
   K_C(t) = -R^-1 B_C^T S(t) (18b); the observer Riccati DE (37a) forward from
   P(t_i) = P_bar_0 and K_E(t) = -1/2 P(t) C_E^T (36); the rigid-body perturbation LQR
   of eqs. (3a)-(3b).
3. Disturbance accommodation (Sec. VI): F_0, Gamma and K_D of eqs. (45)-(60), with the
   existence conditions (52), (58) and (61) checked (:class:`DesignConditionError`).
4. A :class:`GainSchedule` of stacked arrays on a uniform grid (``compensator.grid_dt``)
   for cheap per-step evaluation (np.searchsorted + linear interpolation); after t_f the
   algebraic gains (Omega0 = 0) apply and u_D is off.

Conventions: u_C = K_C z_hat_C, u_D = K_D f_hat_E (eq. 40); the observer is
eta_hat' = A_EE eta_hat + B_E (u_C + u_D) + K_E (y_hat_m - y_m) (eq. 31); the rigid-body
controls are [T1, T2] = K_t(t) [v_t; v_t'] and T_r = K_r [v3; v3'].
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Optional

import numpy as np

from mjslew.model import quasimodal
from mjslew.maneuvers import BangBang
from mjslew.control.riccati import (RateMatrix, RiccatiSolution, control_are, filter_are,
                                    solve_control_rde, solve_filter_rde, gain_grid)
from mjslew.errors import DesignConditionError, ScenarioError

__all__ = [
    "DesignConditionError", "ReducedModel", "reduced_model", "F_matrix", "closed_loop_matrix",
    "Accommodation", "accommodation", "L_y_matrix", "rigid_translation_A", "RigidLQR", "rigid_lqr",
    "HalfInterval",
    "GainSchedule",
    "Design", "design", "bench_design",
]


# Numerical thresholds of the design checks
RANK_RTOL = 1e-7          # L_y's smallest singular value below this x its largest: cond(W) = (1/ratio)^2
                          # > 1e14, W = L_y^T L_y singular to double precision and K_D of eq. (60)
                          # set by round-off (two-arrays with L_y on one array only: 2.2e-10, issue 19;
                          # the paper's stations on its beam: 1.9e-3)
GAMMA_COND_MAX = 1e14     # cond(Gamma) above this: Gamma is singular to double precision (eq. 57)


# --------------------------------------------------------------------------------------
# 1. the partitioned modeled system, eqs. (11)-(12), (24)-(30), (44)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ReducedModel:
    """The modeled elastic system in partition order z = [z_C | z_O | z_R].

    Shapes: n_M = 2N, n_E = n_C + n_O + n_W/2, p actuators, m = 2 x sensor pairs.
    """
    qm: quasimodal.Quasimodal
    part: quasimodal.Partition
    disturbance_modes: tuple      # 1-based modes whose -Omega0' Psi_bar component is in f_E
    A0: np.ndarray                # (n_M, n_M) A(Omega0 = 0), eq. (5a), partition order
    A2: np.ndarray                # (n_M, n_M) A = A0 + Omega0^2 A2
    B: np.ndarray                 # (n_M, p) eq. (5b)
    R: np.ndarray                 # (n_M,) eq. (6a), [0; Psi_bar_e]
    C: np.ndarray                 # (m, n_M) eq. (9)
    H_E: np.ndarray               # (n_C + n_O, n_W/2) eq. (25b), zeros and ones
    L_y: np.ndarray               # (n_y, n_M) eq. (44), slopes and slope rates

    @property
    def n_C(self) -> int:
        """n_C: dimension of the controlled state z_C (twice the controlled modes), eq. (11)."""
        return self.part.n_C

    @property
    def n_O(self) -> int:
        """n_O: dimension of the observed-but-uncontrolled state z_O (twice its modes), eq. (11)."""
        return self.part.n_O

    @property
    def n_R(self) -> int:
        """n_R = n_M - n_C - n_O: dimension of the residual state z_R, eq. (11)."""
        return self.part.n_R

    @property
    def n_M(self) -> int:
        """n_M = 2N: order of the modeled system z_e = [v_e; v_e'] (Sec. IV)."""
        return 2 * self.qm.N

    @property
    def n_f(self) -> int:
        """n_W / 2: dimension of f_E."""
        return self.H_E.shape[1]

    @property
    def n_E(self) -> int:
        """n_E = n_C + n_O + n_W/2: dimension of the observer state eta_E = [z_C; z_O; f_E], eq. (27)."""
        return self.n_C + self.n_O + self.n_f

    @property
    def p(self) -> int:
        """p: number of beam actuators (columns of B, eq. 5b)."""
        return self.B.shape[1]

    @property
    def m(self) -> int:
        """m: number of beam measurements, 2 per sensor pair (angle and rate; rows of C, eq. 9)."""
        return self.C.shape[0]

    # -- blocks ---------------------------------------------------------------------
    def _s(self, i: str) -> slice:
        return self.part.slices[i]

    def A(self, Omega0: float) -> np.ndarray:
        """Eq. (11a)/(12): A(t) in partition order."""
        return self.A0 + Omega0**2 * self.A2

    def A_CC(self, Omega0: float) -> np.ndarray:
        """Eq. (12a): the controlled block."""
        c = self._s("C")
        return self.A0[c, c] + Omega0**2 * self.A2[c, c]

    @property
    def B_C(self) -> np.ndarray:
        """Eq. (11a): the z_C rows of B  (n_C, p) [kg^-1/2 m^-1]; zero on the position rows."""
        return self.B[self._s("C")]

    @property
    def B_O(self) -> np.ndarray:
        """Eq. (11a): the z_O rows of B  (n_O, p) [kg^-1/2 m^-1]; zero on the position rows."""
        return self.B[self._s("O")]

    @property
    def B_R(self) -> np.ndarray:
        """Eq. (11a): the z_R rows of B  (n_R, p) [kg^-1/2 m^-1]; zero on the position rows."""
        return self.B[self._s("R")]

    @property
    def B_U(self) -> np.ndarray:
        """Eq. (43): B_U = [B_O; B_R]."""
        return self.B[self.n_C:]

    @property
    def B_E(self) -> np.ndarray:
        """Eq. (28): B_E = [B_C; B_O; 0]."""
        return np.vstack([self.B[: self.n_C + self.n_O], np.zeros((self.n_f, self.p))])

    @property
    def I_E_star(self) -> np.ndarray:
        """Eq. (28): I_E* = [0; 0; I_E]  (n_E, n_W/2)."""
        return np.vstack([np.zeros((self.n_C + self.n_O, self.n_f)), np.eye(self.n_f)])

    @property
    def H_F(self) -> np.ndarray:
        """Eq. (46): H_F = [H_E; 0]  (n_M, n_W/2)."""
        return np.vstack([self.H_E, np.zeros((self.n_R, self.n_f))])

    @property
    def C_E(self) -> np.ndarray:
        """Eq. (30): C_E = [C_C | C_O | 0]  (m, n_E)."""
        return np.hstack([self.C[:, : self.n_C + self.n_O], np.zeros((self.m, self.n_f))])

    @property
    def C_R(self) -> np.ndarray:
        """Eq. (30): C_R  (m, n_R)."""
        return self.C[:, self._s("R")]

    def A_EE(self, Omega0: float) -> np.ndarray:
        """Eq. (28): A_EE = [[A_CC, A_CO, H_E_C], [A_OC, A_OO, H_E_O], [0, 0, 0]]  (n_E, n_E)."""
        k = self.n_C + self.n_O
        out = np.zeros((self.n_E, self.n_E))
        out[:k, :k] = self.A0[:k, :k] + Omega0**2 * self.A2[:k, :k]
        out[:k, k:] = self.H_E
        return out

    def A_ER(self, Omega0: float) -> np.ndarray:
        """Eq. (28): A_ER = [A_CR; A_OR; 0]  (n_E, n_R)."""
        k = self.n_C + self.n_O
        out = np.zeros((self.n_E, self.n_R))
        out[:k] = self.A0[:k, k:] + Omega0**2 * self.A2[:k, k:]
        return out

    def f_E(self, Omega0_dot: float) -> np.ndarray:
        """Eqs. (24)-(25): the estimated part of -Omega0' Psi_bar (constant on a half-interval)."""
        k = self.n_C + self.n_O
        return self.H_E.T @ (-Omega0_dot * self.R[:k])

    @property
    def W(self) -> np.ndarray:
        """Eq. (59): W = L_y^T L_y  (n_M, n_M)."""
        return self.L_y.T @ self.L_y


def L_y_matrix(qm: quasimodal.Quasimodal, positions_s) -> np.ndarray:
    """Eq. (44) in z_e order: L_y = blockdiag(S, S), S_jk = w_k'(y_j) (slopes, then slope rates).

    ``positions_s`` are arc lengths [m].  Shape (2 n_y, 2N).
    """
    S = qm.modes.slope(np.asarray(positions_s, dtype=float))
    Z = np.zeros_like(S)
    return np.block([[S, Z], [Z, S]])


def reduced_model(scenario, qm: Optional[quasimodal.Quasimodal] = None) -> ReducedModel:
    """Build the :class:`ReducedModel` of a scenario (``compensator.n_modeled`` modes)."""
    c = scenario.compensator
    if not scenario.actuators.positions:
        raise ScenarioError("actuators.positions = []: the compensator design needs at least one beam actuator")
    if not scenario.sensors.positions:
        raise ScenarioError("sensors.positions = []: the compensator design needs at least one beam sensor pair")
    if qm is None:
        qm = quasimodal.from_scenario(scenario, n_modes=c.n_modeled)
    N = qm.N
    n_C, n_O = 2 * c.n_controlled, 2 * c.n_observed
    part = qm.partition(n_C, n_O)
    perm = part.perm
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))        # inv[z_e index] = partition index

    def P2(M):
        return M[np.ix_(perm, perm)]

    # Eq. (25b): H_E puts f_E into the velocity rows of the disturbance modes
    H_E = np.zeros((n_C + n_O, len(c.disturbance_modes)))
    for j, k in enumerate(c.disturbance_modes):
        H_E[inv[N + k - 1], j] = 1.0

    # Eq. (44): L_y from slopes at the given stations; W = L_y^T L_y must be > 0
    if len(c.Ly_positions) < N:
        raise ScenarioError(
            f"compensator.Ly_positions = {list(c.Ly_positions)!r}: {len(c.Ly_positions)} slope stations "
            f"for {N} modeled modes make W = L_y^T L_y singular; give at least {N} distinct positions")
    L_y = L_y_matrix(qm, np.asarray(c.Ly_positions) * scenario.beam.length)[:, perm]
    sv = np.linalg.svd(L_y, compute_uv=False)
    if sv[-1] <= RANK_RTOL * sv[0]:
        cond_W = (sv[0] / sv[-1]) ** 2 if sv[-1] > 0 else np.inf
        raise ScenarioError(
            f"compensator.Ly_positions = {list(c.Ly_positions)!r}: the slopes at these stations do not "
            f"span the {N} modeled modes (W = L_y^T L_y singular, cond = {cond_W:.3g}); choose distinct, "
            f"non-nodal positions")
    return ReducedModel(
        qm=qm, part=part, disturbance_modes=tuple(c.disturbance_modes),
        A0=P2(qm.A0), A2=P2(qm.A2), B=qm.B[perm], R=qm.R[perm], C=qm.C[:, perm],
        H_E=H_E, L_y=L_y)


# --------------------------------------------------------------------------------------
# closed-loop matrices, eqs. (41)-(42) and (45)-(46)
# --------------------------------------------------------------------------------------

def F_matrix(model: ReducedModel, *, Omega0: float, K_C: np.ndarray, K_E: np.ndarray) -> np.ndarray:
    r"""Eqs. (45)-(46): F(t) on the state [z_e; e] (z_e in partition order, e = [e_C; e_O; e_f]).

    .. math::

        F_{11} = A + B K_C [I\ 0],\quad F_{12} = [-B K_C \mid 0 \mid H_F],\quad
        F_{21} = [0 \mid \tilde A_{EU}],\quad F_{22} = \tilde A_{EE} = A_{EE} + K_E C_E

    with \tilde A_EU = [0 | A_ER + K_E C_R], *including* the f-row K_Ef C_R (the paper's
    eq. 42 prints only the C and O rows, but the f-row of the error equation (33) carries it).
    """
    n_M, n_E, n_C, n_O = model.n_M, model.n_E, model.n_C, model.n_O
    B = model.B
    BK = B @ K_C
    F = np.zeros((n_M + n_E, n_M + n_E))
    F[:n_M, :n_M] = model.A(Omega0)
    F[:n_M, :n_C] += BK
    F[:n_M, n_M:n_M + n_C] = -BK
    F[:n_M, n_M + n_C + n_O:] = model.H_F
    F[n_M:, n_C + n_O:n_M] = model.A_ER(Omega0) + K_E @ model.C_R
    F[n_M:, n_M:] = model.A_EE(Omega0) + K_E @ model.C_E
    return F


def closed_loop_matrix(model: ReducedModel, *, Omega0: float, K_C: np.ndarray, K_E: np.ndarray,
                       K_D: np.ndarray) -> np.ndarray:
    r"""Eqs. (41)-(42): the homogeneous closed-loop matrix \tilde A(t) on eta_A = [z_C; e; z_U].

    Dimension n_A = n_M + n_C + n_O + n_W/2.  The e-columns of the z_U rows are
    \tilde A_UE = -[B_U K_C | 0 | B_U K_D] (the same sign as \tilde A_CE; eq. 42 prints it
    without the minus, which eqs. 27, 31 and 40 do not support), and \tilde A_EU includes
    the f-row K_Ef C_R.
    """
    n_M, n_E, n_C, n_O = model.n_M, model.n_E, model.n_C, model.n_O
    A = model.A(Omega0)
    B = model.B
    n_A = n_M + n_E
    ze, e, zu = slice(0, n_C), slice(n_C, n_C + n_E), slice(n_C + n_E, n_A)
    At = np.zeros((n_A, n_A))
    # rows z_C and z_U: plant under u_C = K_C (z_C - e_C), u_D = K_D (f_E - e_f)
    rows = np.r_[ze, zu]
    plant = np.zeros((n_M, n_A))
    plant[:, ze] = A[:, :n_C] + B @ K_C
    plant[:, zu] = A[:, n_C:]
    plant[:, n_C:n_C + n_C] = -B @ K_C                  # e_C columns
    plant[:, n_C + n_C + n_O:n_C + n_E] = -B @ K_D      # e_f columns
    At[rows] = plant
    # rows e, eq. (33)
    At[e, e] = model.A_EE(Omega0) + K_E @ model.C_E
    At[e, n_C + n_E + n_O:] = model.A_ER(Omega0) + K_E @ model.C_R
    return At


# --------------------------------------------------------------------------------------
# 3. disturbance accommodation, eqs. (44)-(61)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Accommodation:
    """F_0, Gamma and the disturbance-accommodation gain K_D of Sec. VI (partition order)."""
    F0: np.ndarray            # (n_A, n_A) eq. (49), F with Omega0 = 0, K_bar_C, K_bar_E
    F_C_bar: np.ndarray       # (n_M, n_M) eq. (55)
    F_12_bar: np.ndarray      # (n_M, n_E)
    F_21_bar: np.ndarray      # (n_E, n_M)
    F_E_bar: np.ndarray       # (n_E, n_E) eq. (71)
    Gamma: np.ndarray         # (n_M, n_M) eq. (57), Schur complement
    L_y: np.ndarray           # (n_y, n_M)
    W: np.ndarray             # (n_M, n_M) L_y^T L_y
    B: np.ndarray             # (n_M, p)
    H_F: np.ndarray           # (n_M, n_W/2)
    K_D: np.ndarray           # (p, n_W/2) eq. (60)
    max_re_F0: float          # condition (52): < 0
    max_re_F_E: float         # condition (58): < 0
    min_eig_61: float         # condition (61): > 0 (smallest eigenvalue of B^T G^-T W G^-1 B)

    def y_f0(self, f_E_bar: np.ndarray, K_D: Optional[np.ndarray] = None) -> np.ndarray:
        """Eq. (56): y_bar_f0 = -L_y Gamma^-1 (H_F + B K_D) f_bar_E."""
        K_D = self.K_D if K_D is None else K_D
        return -self.L_y @ np.linalg.solve(self.Gamma, (self.H_F + self.B @ K_D) @ f_E_bar)

    def J_D(self, f_E_bar: np.ndarray, K_D: Optional[np.ndarray] = None) -> float:
        """Eq. (53): J_bar_D = ||y_bar_f0||^2."""
        y = self.y_f0(f_E_bar, K_D)
        return float(y @ y)

    def gradient_59(self, f_E_bar: np.ndarray, u_D: np.ndarray) -> np.ndarray:
        """Eq. (59): B^T Gamma^-T W Gamma^-1 (H_F f_bar_E + B u_D) (zero at the optimum)."""
        G = np.linalg.solve(self.Gamma, self.B)
        return G.T @ self.W @ np.linalg.solve(self.Gamma, self.H_F @ f_E_bar + self.B @ u_D)


def accommodation(model: ReducedModel, *, K_C_bar: np.ndarray, K_E_bar: np.ndarray,
                  context: str = "") -> Accommodation:
    """F_0, Gamma, K_D of eqs. (49)-(61), checking conditions (58), (52), (57) and (61).

    Raises
    ------
    DesignConditionError
        Naming the failing condition; ``context`` is appended to the message.
    """
    n_M = model.n_M
    # Eq. (49): the constant part of F(t)
    F0 = F_matrix(model, Omega0=0.0, K_C=K_C_bar, K_E=K_E_bar)
    # Eq. (55)
    F_C, F_12, F_21, F_E = F0[:n_M, :n_M], F0[:n_M, n_M:], F0[n_M:, :n_M], F0[n_M:, n_M:]
    sfx = f" ({context})" if context else ""
    # Eq. (58)
    max_re_FE = float(np.max(np.linalg.eigvals(F_E).real))
    if not max_re_FE < 0:
        raise DesignConditionError(
            "58", f"condition (58) fails: F_bar_E has an eigenvalue with Re = {max_re_FE:.4g} >= 0; "
                  f"the observer is not stabilizing{sfx}")
    # Eq. (52)
    max_re_F0 = float(np.max(np.linalg.eigvals(F0).real))
    if not max_re_F0 < 0:
        raise DesignConditionError(
            "52", f"condition (52) fails: F_0 has an eigenvalue with Re = {max_re_F0:.4g} >= 0 "
                  f"(spillover destabilizes the modeled system; change compensator.alpha, n_observed "
                  f"or the device positions){sfx}")
    # Eq. (57) (misprinted "Gamma = F_C = -..."): the Schur complement of F_bar_E in F_0
    Gamma = F_C - F_12 @ np.linalg.solve(F_E, F_21)
    if np.linalg.cond(Gamma) > GAMMA_COND_MAX:
        raise DesignConditionError("57", f"condition (57) fails: Gamma is singular "
                                         f"(cond = {np.linalg.cond(Gamma):.3g}){sfx}")
    W = model.W
    B, H_F = model.B, model.H_F
    GB = np.linalg.solve(Gamma, B)
    GH = np.linalg.solve(Gamma, H_F)
    M61 = GB.T @ W @ GB
    M61 = 0.5 * (M61 + M61.T)
    ev = np.linalg.eigvalsh(M61)
    # Eq. (61): a relative threshold, since M61 scales with |Gamma^-1|^2
    if not ev[0] > 1e-12 * max(ev[-1], 1e-300):
        raise DesignConditionError(
            "61", f"condition (61) fails: B^T Gamma^-T W Gamma^-1 B is not positive definite "
                  f"(smallest eigenvalue {ev[0]:.3g}, largest {ev[-1]:.3g}); the actuators "
                  f"(actuators.positions) must give a full-rank B{sfx}")
    # Eq. (60)
    K_D = -np.linalg.solve(M61, GB.T @ W @ GH)
    return Accommodation(F0=F0, F_C_bar=F_C, F_12_bar=F_12, F_21_bar=F_21, F_E_bar=F_E, Gamma=Gamma,
                         L_y=model.L_y, W=W, B=B, H_F=H_F, K_D=K_D, max_re_F0=max_re_F0,
                         max_re_F_E=max_re_FE, min_eig_61=float(ev[0]))


# --------------------------------------------------------------------------------------
# 2. per half-interval: controller, observer, rigid-body LQR
# --------------------------------------------------------------------------------------

_PSKEW = np.array([[0.0, -1.0], [1.0, 0.0]])     # P of eq. (3a)


def rigid_translation_A(Omega0: float, Omega0_dot: float) -> np.ndarray:
    """Eq. (3a) in state form on [v_t; v_t']: [[0, I], [-(Omega0' P - Omega0^2 I), -2 Omega0 P]]."""
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -(Omega0_dot * _PSKEW - Omega0**2 * np.eye(2))
    A[2:, 2:] = -2.0 * Omega0 * _PSKEW
    return A


@dataclass(frozen=True, eq=False)
class RigidLQR:
    """Rigid-body perturbation control (Sec. II): [T1, T2] = K_t [v_t; v_t'], T_r = K_r [v3; v3']."""
    alpha: float              # rigid_alpha [1/s]
    B_t: np.ndarray           # (4, 2) [0; e1 I]
    B_r: np.ndarray           # (2, 1) [0; e2]
    S_t_bar: np.ndarray       # (4, 4) algebraic solution at Omega0 = 0
    K_t_bar: np.ndarray       # (2, 4)
    S_r: np.ndarray           # (2, 2) eq. (3b) is time-invariant: finite-time = algebraic
    K_r: np.ndarray           # (1, 2)


def rigid_lqr(qm, c) -> RigidLQR:
    """The rigid-body LQR of the eq. (3a)/(3b) motion at Omega0 = 0 (also the LQG baseline's).

    Parameters
    ----------
    qm : mjslew.model.quasimodal.Quasimodal
        Gives e1, e2 (eqs. 1a, 1b).
    c : mjslew.scenario.Compensator
        Gives rigid_q, rigid_r, rigid_alpha [1/s].

    Returns
    -------
    RigidLQR
        It depends on those five numbers only, so a sweep over the elastic compensator (alpha,
        beta, weights, devices) reuses it (cached, arrays read-only).
    """
    return _rigid_lqr_cached(float(qm.e1), float(qm.e2), float(c.rigid_q), float(c.rigid_r),
                             float(c.rigid_alpha))


@functools.lru_cache(maxsize=64)
def _rigid_lqr_cached(e1: float, e2: float, rigid_q: float, rigid_r: float, rigid_alpha: float) -> RigidLQR:
    c = SimpleNamespace(rigid_q=rigid_q, rigid_r=rigid_r, rigid_alpha=rigid_alpha)
    B_t = np.vstack([np.zeros((2, 2)), e1 * np.eye(2)])
    B_r = np.array([[0.0], [e2]])
    Q_t, R_t = c.rigid_q * np.eye(4), c.rigid_r * np.eye(2)
    A_r = np.array([[0.0, 1.0], [0.0, 0.0]])      # eq. (3b)
    try:
        S_t = control_are(rigid_translation_A(0.0, 0.0), B_t, Q_t, R_t, alpha=c.rigid_alpha)
        S_r = control_are(A_r, B_r, c.rigid_q * np.eye(2), c.rigid_r * np.eye(1), alpha=c.rigid_alpha)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise ScenarioError(f"compensator.rigid_q = {c.rigid_q!r}, compensator.rigid_r = {c.rigid_r!r}: "
                            f"the rigid-body Riccati equation has no finite solution ({e})") from None
    out = RigidLQR(alpha=c.rigid_alpha, B_t=B_t, B_r=B_r, S_t_bar=S_t, K_t_bar=-B_t.T @ S_t / c.rigid_r,
                   S_r=S_r, K_r=-B_r.T @ S_r / c.rigid_r)
    for a in (out.B_t, out.B_r, out.S_t_bar, out.K_t_bar, out.S_r, out.K_r):
        a.setflags(write=False)                       # shared by every design that hits the cache
    return out


def _lerp_index(t_grid: np.ndarray, t: float):
    """(segment k, weight w in [0, 1]) of t [s] on an ascending grid: the one interpolation rule
    (``searchsorted(side="right") - 1``, clamped) that the compiled ``_gains`` mirrors."""
    k = int(np.searchsorted(t_grid, t, side="right")) - 1
    k = min(max(k, 0), len(t_grid) - 2)
    w = (t - t_grid[k]) / (t_grid[k + 1] - t_grid[k])
    return k, min(max(w, 0.0), 1.0)


@dataclass(frozen=True, eq=False)
class HalfInterval:
    """Gains on one control/estimation interval tau = [t_i, t_h) (Sec. V)."""
    t_i: float
    t_h: float
    Omega0_dot: float           # +-c on this interval, eq. (10a)
    t: np.ndarray               # (n_t,) grid from t_i to t_h
    Omega0: np.ndarray          # (n_t,) eq. (10b) on the grid
    S: RiccatiSolution          # controller, eq. (19)
    P: RiccatiSolution          # observer, eq. (37a)
    K_C: np.ndarray             # (n_t, p, n_C) eq. (18b)
    C_E: np.ndarray             # (m, n_E) eq. (30), for K_E
    S_t: RiccatiSolution        # rigid translation
    K_t: np.ndarray             # (n_t, 2, 4)
    f_E_bar: np.ndarray         # (n_W/2,) the estimated disturbance -Omega0' Psi_bar components
    accommodation: Accommodation
    K_D: np.ndarray             # (p, n_W/2) eq. (60)

    @functools.cached_property
    def K_E(self) -> np.ndarray:
        """(n_t, n_E, m) eq. (36), K_E = -P C_E^T / 2 with the printed factor 1/2 (formed on
        first use: the compiled step builds its tables from P directly, :func:`observer_tables`)."""
        return self.P.times(-0.5 * self.C_E, transpose=True)

    @property
    def max_riccati_deviation(self) -> float:
        """Worst entry of S(t) vs S_bar_0 over the interval (Figs. 4/5 measure; on the diagonal
        |S_ii / S_bar_0ii - 1|, see :func:`mjslew.control.riccati.relative_deviation`)."""
        return float(np.max(self.S.deviation()))

    @property
    def max_observer_deviation(self) -> float:
        """Worst entry of P(t) vs P_bar_0 over the interval (same measure)."""
        return float(np.max(self.P.deviation()))

    def K_C_at(self, t: float) -> np.ndarray:
        """Controller gain K_C(t) of eq. (18b), linearly interpolated on this interval's grid.

        Parameters
        ----------
        t : float
            Time [s]; values outside [t_i, t_h] give the gain at the nearer end.

        Returns
        -------
        np.ndarray
            (p, n_C): beam torques [N m] per unit z_hat_C (modal units).
        """
        k, w = _lerp_index(self.t, t)
        return (1 - w) * self.K_C[k] + w * self.K_C[k + 1]

    def K_E_at(self, t: float) -> np.ndarray:
        """Observer gain K_E(t) of eq. (36), linearly interpolated on this interval's grid.

        Parameters
        ----------
        t : float
            Time [s]; values outside [t_i, t_h] give the gain at the nearer end.

        Returns
        -------
        np.ndarray
            (n_E, m): multiplies the output error y_hat_m - y_m [rad, rad/s] in eq. (31).
        """
        k, w = _lerp_index(self.t, t)
        return (1 - w) * self.K_E[k] + w * self.K_E[k + 1]

    def Omega0_at(self, t: float) -> float:
        """Commanded slew rate Omega0(t) [rad/s] of eq. (10b), interpolated on this interval's grid.

        Parameters
        ----------
        t : float
            Time [s]; values outside [t_i, t_h] give the rate at the nearer end.

        Returns
        -------
        float
            Omega0 [rad/s].
        """
        k, w = _lerp_index(self.t, t)
        return float((1 - w) * self.Omega0[k] + w * self.Omega0[k + 1])


def _half_interval(model: ReducedModel, c, bb: BangBang, t_i: float, t_h: float, *, alpha, beta,
                   S_bar0, P_bar0, P_start, rigid: RigidLQR, acc: Accommodation,
                   integrator: str = "auto", out=None) -> HalfInterval:
    """Gains of one half-interval; ``out`` = (K_C, K_t) arrays to write them into (views of
    the schedule's stacks, so the design copies no stack), else new arrays.  K_E = -P C_E^T / 2
    (eq. 36) is formed where it is used (:attr:`HalfInterval.K_E`, :func:`observer_tables`)."""
    t = gain_grid(t_i, t_h, c.grid_dt)
    n_t = len(t)
    if out is None:
        out = (np.empty((n_t, model.p, model.n_C)), np.empty((n_t, 2, 4)))
    K_C, K_t = out
    Omega0_dot = float(bb.accel(0.5 * (t_i + t_h)))
    # Eq. (10b) on this interval: Omega0 = Omega0_dot (t - t_zero), affine
    t_zero = bb.t0 if Omega0_dot * bb.sign > 0 else bb.tf       # where Omega0 = 0 on this line
    n_C = model.n_C
    Q, R = c.q_weight * np.eye(n_C), c.r_weight * np.eye(model.p)
    Q_E = c.qe_weight * np.eye(model.n_E)
    c0, c2 = model.A0[:n_C, :n_C], model.A2[:n_C, :n_C]
    # Eq. (19) backward from S(t_h) = S1_scale S_bar_0; A*_CC = A_CC + alpha I inside the solver
    A_CC = RateMatrix(c0, np.zeros_like(c0), c2, Omega0_dot, t_zero)          # eq. (12a)
    S = solve_control_rde(A_CC, model.B_C, Q, R, t_i=t_i, t_h=t_h,
                          S_h=c.S1_scale * S_bar0, alpha=alpha, t_eval=t, S_bar=S_bar0, method=integrator)
    # Eq. (18b)
    S.times(-(model.B_C.T / c.r_weight), out=K_C)               # (n_t, p, n_C)
    # Eq. (37a) forward from P(t_i) = P_start (P_bar_0 unless the observer continues across t_1)
    e0, e2 = model.A_EE(0.0), model.A_EE(1.0) - model.A_EE(0.0)
    A_EE = RateMatrix(e0, np.zeros_like(e0), e2, Omega0_dot, t_zero)          # eq. (28)
    P = solve_filter_rde(A_EE, model.C_E, Q_E, t_i=t_i, t_h=t_h,
                         P_i=P_start, beta=beta, t_eval=t, P_bar=P_bar0, method=integrator)
    # Eq. (3a): finite-time LQR for v_t, end condition the algebraic solution.
    # rigid_translation_A is affine in Omega0' and quadratic in Omega0: split into the three terms
    r0 = rigid_translation_A(0.0, Omega0_dot)
    r_p, r_m = rigid_translation_A(1.0, Omega0_dot), rigid_translation_A(-1.0, Omega0_dot)
    A_t = RateMatrix(r0, 0.5 * (r_p - r_m), 0.5 * (r_p + r_m) - r0, Omega0_dot, t_zero)
    S_t = solve_control_rde(A_t, rigid.B_t,
                            c.rigid_q * np.eye(4), c.rigid_r * np.eye(2), t_i=t_i, t_h=t_h,
                            S_h=rigid.S_t_bar, alpha=rigid.alpha, t_eval=t, method=integrator)
    S_t.times(-(rigid.B_t.T / c.rigid_r), out=K_t)
    return HalfInterval(t_i=t_i, t_h=t_h, Omega0_dot=Omega0_dot, t=t, Omega0=np.asarray(bb.rate(t), dtype=float),
                        S=S, P=P, K_C=K_C, C_E=model.C_E, S_t=S_t, K_t=K_t, f_E_bar=model.f_E(Omega0_dot),
                        accommodation=acc, K_D=acc.K_D)


# --------------------------------------------------------------------------------------
# 4. gain schedule
# --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class GainSchedule:
    """Stacked gains of both half-intervals for per-step evaluation (also from compiled code).

    K_C and K_t are stored per grid point; the observer is kept as its Riccati solution P(t)
    (``P_halves``, packed rows) and A_EE by its affine form in Omega0^2: K_E (eq. 36) and A_EE
    (eq. 28) stacks are formed on first use, and the compiled step's tables straight from P
    (:meth:`observer_tables`), so a design allocates no (n_t, n_E, m) array.

    ``t`` concatenates the two grids; t_1 appears twice (end of the first, start of the
    second), and ``np.searchsorted(t, t_now, side="right") - 1`` picks the segment, so
    interpolation never crosses the switch.  Outside [t_0, t_f) the algebraic gains
    (``*_bar``: Omega0 = 0) apply and K_D is zero (u_D only during the maneuver).
    """
    t: np.ndarray               # (n_t,)
    K_C_stack: np.ndarray       # (n_t, p, n_C)
    P_halves: tuple             # the two observer RiccatiSolutions P(t), eq. (37a), on t's halves
    Omega0: np.ndarray          # (n_t,) eq. (10b) at t
    A_EE_0: np.ndarray          # (n_E, n_E) A_EE(Omega0 = 0); A_EE = A_EE_0 + Omega0^2 A_EE_2 (eq. 28)
    A_EE_2: np.ndarray          # (n_E, n_E)
    K_t_stack: np.ndarray       # (n_t, 2, 4)
    K_D_stack: np.ndarray       # (2, p, n_W/2), one per half-interval
    t_switch: np.ndarray        # (3,) [t_0, t_1, t_f]
    K_C_bar: np.ndarray
    P_bar: np.ndarray           # (n_E, n_E) P_bar_0 of eq. (72)
    K_t_bar: np.ndarray
    K_r: np.ndarray             # (1, 2) constant
    B_E: np.ndarray             # (n_E, p) constant
    C_E: np.ndarray             # (m, n_E) constant

    # the observer's algebraic (Omega0 = 0) matrices, derived from the fields they depend on
    # (one source each: the compiled step's tables and these accessors cannot disagree)
    @functools.cached_property
    def K_E_bar(self) -> np.ndarray:
        """(n_E, m) eq. (70a): K_bar_E = -P_bar_0 C_E^T / 2."""
        return -0.5 * self.P_bar @ self.C_E.T

    @property
    def A_EE_bar(self) -> np.ndarray:
        """(n_E, n_E) eq. (28) at Omega0 = 0 (= ``A_EE_0``)."""
        return self.A_EE_0

    @functools.cached_property
    def K_E_stack(self) -> np.ndarray:
        """(n_t, n_E, m) eq. (36) at the grid points, -P C_E^T / 2 (formed on first use)."""
        return np.concatenate([P.times(-0.5 * self.C_E, transpose=True) for P in self.P_halves])

    @functools.cached_property
    def A_EE_stack(self) -> np.ndarray:
        """(n_t, n_E, n_E) eq. (28) at the grid points: A_EE depends on t only through Omega0^2."""
        return self.A_EE_0[None] + (self.Omega0**2)[:, None, None] * self.A_EE_2[None]

    def observer_tables(self, P_out: np.ndarray, M_T: np.ndarray) -> None:
        """Fill the compiled step's observer tables at the grid points straight from P(t):
        ``P_out[k] = P(t_k)`` (eq. 37a; the step applies K_E = -P C_E^T / 2 of eq. 36 as
        P (-C_E^T y / 2)) and ``M_T[k] = (A_EE + K_E C_E)(t_k)^T = A_EE(t_k)^T - (C_E^T C_E) P_k / 2``
        (P, C_E^T C_E symmetric), eqs. (28), (31), (36).

        Parameters
        ----------
        P_out : (n_t, n_E, n_E) C-contiguous array, written
        M_T : (n_t, n_E, n_E) C-contiguous array, written
        """
        k = 0
        for P in self.P_halves:
            n = len(P.t)
            P.unpack_into(P_out[k:k + n])
            k += n
        M_T[...] = self._closed_observer_T

    @functools.cached_property
    def _closed_observer_T(self) -> np.ndarray:
        """(n_t, n_E, n_E) (A_EE + K_E C_E)^T at the grid points, formed once per schedule
        (one design flies both plants: each flight's table copies it)."""
        CRC = self.C_E.T @ self.C_E
        M_T = np.concatenate([P.times(-0.5 * CRC) for P in self.P_halves])
        M_T += self.A_EE_0.T[None]
        M_T += (self.Omega0**2)[:, None, None] * self.A_EE_2.T[None]
        return M_T

    def _lerp(self, stack, bar, t):
        if not (self.t_switch[0] <= t < self.t_switch[2]):
            return bar
        k, w = _lerp_index(self.t, t)
        return (1.0 - w) * stack[k] + w * stack[k + 1]

    def K_C(self, t: float) -> np.ndarray:
        """Controller gain K_C(t) of eq. (18b); K_bar_C (eq. 68a) outside [t_0, t_f).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        np.ndarray
            (p, n_C): beam torques [N m] per unit z_hat_C (modal units).
        """
        return self._lerp(self.K_C_stack, self.K_C_bar, t)

    def K_E(self, t: float) -> np.ndarray:
        """Observer gain K_E(t) of eq. (36); K_bar_E (eq. 70a) outside [t_0, t_f).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        np.ndarray
            (n_E, m): multiplies the output error y_hat_m - y_m [rad, rad/s] in eq. (31).
        """
        return self._lerp(self.K_E_stack, self.K_E_bar, t)

    def A_EE(self, t: float) -> np.ndarray:
        """Observer matrix A_EE(t) of eq. (28) at Omega0(t); A_EE(Omega0 = 0) outside [t_0, t_f).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        np.ndarray
            (n_E, n_E), in partition order [z_C | z_O | f_E].
        """
        return self._lerp(self.A_EE_stack, self.A_EE_bar, t)

    def K_t(self, t: float) -> np.ndarray:
        """Rigid translation gain K_t(t) of the eq. (3a) LQR; its algebraic value outside [t_0, t_f).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        np.ndarray
            (2, 4): [T1, T2] [N] = K_t [v_t; v_t'] (modal units).
        """
        return self._lerp(self.K_t_stack, self.K_t_bar, t)

    def interval(self, t: float) -> int:
        """0 or 1 inside the maneuver, -1 outside."""
        if not (self.t_switch[0] <= t < self.t_switch[2]):
            return -1
        return 0 if t < self.t_switch[1] else 1

    def K_D(self, t: float) -> np.ndarray:
        """K_D of the half-interval containing t; zero outside the maneuver."""
        i = self.interval(t)
        return np.zeros_like(self.K_D_stack[0]) if i < 0 else self.K_D_stack[i]


# --------------------------------------------------------------------------------------
# the design
# --------------------------------------------------------------------------------------

def _model_matrix(name: str, doc: str) -> property:
    """A read-only property of :class:`Design` that returns ``self.model.<name>``."""
    return property(lambda self: getattr(self.model, name), doc=doc)


@dataclass(frozen=True, eq=False)
class Design:
    """Everything of Secs. V-VI for one scenario (partition order throughout)."""
    scenario_name: str
    model: ReducedModel
    maneuver: BangBang
    alpha: float
    beta: float
    observer_start: str         # "paper" | "continue" (see :func:`design`)
    S_bar0: np.ndarray          # (n_C, n_C) eq. (63): ARE of A_CC(0) + alpha I
    K_C_bar: np.ndarray         # (p, n_C) eq. (68a)
    P_bar0: np.ndarray          # (n_E, n_E) eq. (72)
    K_E_bar: np.ndarray         # (n_E, m) eq. (70a)
    rigid: RigidLQR
    intervals: tuple            # (HalfInterval, HalfInterval)
    schedule: GainSchedule
    design_wall_s: float

    # paper names for the constant matrices of the reduced model
    B_C = _model_matrix("B_C", "Eq. (11a): B_C  (n_C, p) [kg^-1/2 m^-1] (see :attr:`ReducedModel.B_C`).")
    B_E = _model_matrix("B_E", "Eq. (28): B_E = [B_C; B_O; 0]  (n_E, p) [kg^-1/2 m^-1].")
    C_E = _model_matrix("C_E", "Eq. (30): C_E = [C_C | C_O | 0]  (m, n_E) [kg^-1/2 m^-1].")
    C_R = _model_matrix("C_R", "Eq. (30): C_R  (m, n_R) [kg^-1/2 m^-1].")
    H_E = _model_matrix("H_E", "Eq. (25b): H_E  (n_C + n_O, n_W/2), zeros and ones, dimensionless.")
    I_E_star = _model_matrix("I_E_star", "Eq. (28): I_E* = [0; 0; I_E]  (n_E, n_W/2), dimensionless.")

    @property
    def K_D(self) -> np.ndarray:
        """Eq. (60) (the same on both half-intervals: F_0 has Omega0 = 0)."""
        return self.intervals[0].K_D

    @property
    def Gamma(self) -> np.ndarray:
        """Eq. (57): Gamma, the Schur complement of F_bar_E in F_0  (n_M, n_M) (same on both half-intervals)."""
        return self.intervals[0].accommodation.Gamma

    @property
    def F0(self) -> np.ndarray:
        """Eq. (49): F_0, F(t) of eq. (45) with Omega0 = 0, K_bar_C, K_bar_E  (n_A, n_A); condition (52), checked, makes it stable."""
        return self.intervals[0].accommodation.F0

    @property
    def max_riccati_deviation(self) -> float:
        """Worst deviation of the controller S(t) from S_bar_0 over both half-intervals, dimensionless (Figs. 4/5)."""
        return max(h.max_riccati_deviation for h in self.intervals)

    def K_C(self, t: float) -> np.ndarray:
        """Eq. (18b) at t (schedule interpolation; K_bar_C outside the maneuver)."""
        return self.schedule.K_C(t)

    def K_E(self, t: float) -> np.ndarray:
        """Eq. (36) at t (schedule interpolation; K_bar_E outside the maneuver)."""
        return self.schedule.K_E(t)

    def A_CC(self, t: float) -> np.ndarray:
        """Eq. (12a): A_CC (the matrix of eq. 13) at the commanded rate Omega0(t) of the maneuver.

        Parameters
        ----------
        t : float
            Time [s] (Omega0 = 0 outside the maneuver).

        Returns
        -------
        np.ndarray
            (n_C, n_C): [[0, I], [-Lambda_CC + Omega0^2 K_CC, -D_CC]], blocks in [1/s^2] and [1/s].
        """
        return self.model.A_CC(float(self.maneuver.rate(t)))

    def A_EE(self, t: float) -> np.ndarray:
        """Eq. (28): A_EE at the commanded rate Omega0(t) of the maneuver (exact, no interpolation).

        Parameters
        ----------
        t : float
            Time [s] (Omega0 = 0 outside the maneuver).

        Returns
        -------
        np.ndarray
            (n_E, n_E), in partition order [z_C | z_O | f_E].
        """
        return self.model.A_EE(float(self.maneuver.rate(t)))

    def A_tilde(self, t: float, interval: Optional[int] = None) -> np.ndarray:
        """Eq. (41): the closed-loop matrix at t with the interval's time-varying gains."""
        i = self.schedule.interval(t) if interval is None else interval
        if i < 0:
            return self.A_tilde_0
        h = self.intervals[i]
        return closed_loop_matrix(self.model, Omega0=h.Omega0_at(t), K_C=h.K_C_at(t), K_E=h.K_E_at(t),
                                  K_D=h.K_D)

    @property
    def A_tilde_0(self) -> np.ndarray:
        """The constant part of A_tilde(t): Omega0 = 0, K_bar_C, K_bar_E (condition 76)."""
        return closed_loop_matrix(self.model, Omega0=0.0, K_C=self.K_C_bar, K_E=self.K_E_bar, K_D=self.K_D)

    def summary(self) -> dict:
        """Plain numbers for reports and JSON."""
        return {
            "scenario": self.scenario_name,
            "alpha": self.alpha, "beta": self.beta, "observer_start": self.observer_start,
            "n_M": self.model.n_M, "n_C": self.model.n_C, "n_O": self.model.n_O,
            "n_W_half": self.model.n_f, "p": self.model.p, "m": self.model.m,
            "disturbance_modes": list(self.model.disturbance_modes),
            "max_riccati_deviation": self.max_riccati_deviation,
            "riccati_deviation_per_interval": [h.max_riccati_deviation for h in self.intervals],
            "observer_deviation_per_interval": [h.max_observer_deviation for h in self.intervals],
            "K_D": [h.K_D for h in self.intervals],
            "f_E_bar": [h.f_E_bar for h in self.intervals],
            "max_re_F0": self.intervals[0].accommodation.max_re_F0,
            "max_re_F_E_bar": self.intervals[0].accommodation.max_re_F_E,
            "max_re_A_tilde_0": float(np.max(np.linalg.eigvals(self.A_tilde_0).real)),
            "design_wall_s": self.design_wall_s,
        }


def _are_or_raise(fn, what: str, keys: str, *args, **kw):
    try:
        X = fn(*args, **kw)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise DesignConditionError(what, f"{what} fails: no stabilizing algebraic Riccati solution "
                                         f"({e}); check {keys}") from None
    if not np.all(np.isfinite(X)):
        raise DesignConditionError(what, f"{what} fails: algebraic Riccati solution not finite; check {keys}")
    return X


def design(scenario, *, alpha: Optional[float] = None, beta: Optional[float] = None,
           qm: Optional[quasimodal.Quasimodal] = None, observer_start: Optional[str] = None,
           integrator: str = "auto") -> Design:
    """The full compensator of a scenario: both half-intervals, both Riccati DEs, K_D, rigid LQR.

    Parameters
    ----------
    scenario : mjslew.scenario.Scenario
    alpha, beta : override ``compensator.alpha`` / ``compensator.beta`` (beta 0 or None -> 3 alpha)
    qm : a prebuilt quasimodal model with ``compensator.n_modeled`` modes (saves the FE solve)
    observer_start : ``"paper"`` - P(t_i) = P_bar_0 on both half-intervals (eq. 37a as
        printed); ``"continue"`` - the second interval starts from P(t_1-) of the first.
        At t_1 the slew rate is at its peak, so restarting at the Omega0 = 0 solution
        causes a short, fast transient of K_E(t) at the start of the second interval.
        None: ``compensator.observer_start`` if the scenario has that key, else "paper".
    integrator : the Riccati DE integrator (DOP853 either way, same tolerances):
        "auto"/"compiled" - :mod:`mjslew.control.dop853`; "scipy" - ``solve_ivp``, the
        reference path (see :data:`mjslew.control.riccati.METHODS`)

    Raises
    ------
    mjslew.scenario.ScenarioError
        For impossible device or L_y choices; :class:`DesignConditionError` (a subclass)
        when a condition of the paper fails.
    """
    t_start = time.perf_counter()
    if not scenario.actuators.positions:
        raise ScenarioError("actuators.positions = []: the compensator needs at least one beam actuator")
    if not scenario.sensors.positions:
        raise ScenarioError("sensors.positions = []: the compensator needs at least one beam sensor pair")
    c = scenario.compensator
    alpha = c.alpha if alpha is None else float(alpha)
    beta = (c.beta if beta is None else float(beta)) or 3.0 * alpha
    if observer_start is None:
        observer_start = getattr(c, "observer_start", "paper")
    model = reduced_model(scenario, qm)
    bb = BangBang.from_scenario(scenario)
    n_C = model.n_C
    Q, R = c.q_weight * np.eye(n_C), c.r_weight * np.eye(model.p)
    Q_E = c.qe_weight * np.eye(model.n_E)
    # Eq. (63): S_bar_0, the ARE of A*_CC with Omega0 = 0
    S_bar0 = _are_or_raise(control_are, "controllability", "actuators.positions", model.A_CC(0.0),
                           model.B_C, Q, R, alpha=alpha)
    K_C_bar = -model.B_C.T @ S_bar0 / c.r_weight           # eq. (68a)
    # Eq. (72): P_bar_0
    P_bar0 = _are_or_raise(filter_are, "observability", "sensors.positions, compensator.disturbance_modes",
                           model.A_EE(0.0), model.C_E, Q_E, beta=beta)
    K_E_bar = -0.5 * P_bar0 @ model.C_E.T                   # eq. (70a)
    rigid = rigid_lqr(model.qm, c)
    # Sec. VI first: it depends only on the quasi-constant gains, and failing conditions
    # (52)/(58)/(61) should fail fast.  F_0 has Omega0 = 0, so Sec. VI is the same on both
    # half-intervals (only f_E changes sign with Omega0'): one Accommodation serves both.
    (t_a, _), (_, t_c) = bb.half_intervals
    acc = accommodation(model, K_C_bar=K_C_bar, K_E_bar=K_E_bar,
                        context=f"alpha = {alpha:g}, beta = {beta:g}, maneuver [{t_a:.4g}, {t_c:.4g})")
    if observer_start not in ("paper", "continue"):
        raise ScenarioError(f"compensator.observer_start = {observer_start!r}: must be 'paper' or 'continue'")
    # the schedule's stacks, filled in place by the half-intervals (t_1 is on both grids)
    n_ts = [len(gain_grid(t_i, t_h, c.grid_dt)) for t_i, t_h in bb.half_intervals]
    n_t = sum(n_ts)
    K_C_stack = np.empty((n_t, model.p, n_C))
    K_t_stack = np.empty((n_t, 2, 4))
    halves = []
    k0 = 0
    for (t_i, t_h), k in zip(bb.half_intervals, n_ts):
        # Eq. (37a): P(t_i) = P_bar_0 on each interval (the paper); "continue" carries P(t_1-)
        # of the first interval into the second instead (A_EE is continuous at t_1)
        P_start = P_bar0 if observer_start == "paper" or not halves else halves[-1].P.X[-1]
        sl = slice(k0, k0 + k)
        halves.append(_half_interval(model, c, bb, t_i, t_h, alpha=alpha, beta=beta, S_bar0=S_bar0,
                                     P_bar0=P_bar0, P_start=P_start, rigid=rigid, acc=acc,
                                     integrator=integrator, out=(K_C_stack[sl], K_t_stack[sl])))
        k0 += k
    halves = tuple(halves)
    # A_EE depends on t only through Omega0^2 (eq. 28): the schedule keeps the affine form
    e0, e2 = model.A_EE(0.0), model.A_EE(1.0) - model.A_EE(0.0)
    sched = GainSchedule(
        t=np.concatenate([h.t for h in halves]),
        K_C_stack=K_C_stack,
        P_halves=tuple(h.P for h in halves),
        Omega0=np.concatenate([h.Omega0 for h in halves]),
        A_EE_0=e0, A_EE_2=e2,
        K_t_stack=K_t_stack,
        K_D_stack=np.stack([h.K_D for h in halves]),
        t_switch=np.array([bb.t0, bb.t1, bb.tf]),
        K_C_bar=K_C_bar, P_bar=P_bar0, K_t_bar=rigid.K_t_bar, K_r=rigid.K_r,
        B_E=model.B_E, C_E=model.C_E)
    return Design(scenario_name=scenario.name, model=model, maneuver=bb, alpha=alpha, beta=beta,
                  observer_start=observer_start,
                  S_bar0=S_bar0, K_C_bar=K_C_bar, P_bar0=P_bar0, K_E_bar=K_E_bar, rigid=rigid,
                  intervals=halves, schedule=sched, design_wall_s=time.perf_counter() - t_start)


def zero_order_tip(d: "Design", *, accommodation: bool = True) -> float:
    """Steady tip deflection [m] that eq. (51) predicts on the first half-interval.

    The zero-order term of eq. (51) as t - t_i grows: [z_e; e] = -F_0^{-1} [(H_F + B K_D) f_E_bar; 0],
    i.e. what the designed K_D leaves of the estimated disturbance's response at the tip.
    ``accommodation=False`` sets K_D = 0 for comparison.
    """
    m = d.model
    h = d.intervals[0]
    F0 = h.accommodation.F0
    u = m.B @ (h.K_D @ h.f_E_bar) if accommodation else 0.0
    rhs = np.concatenate([m.H_F @ h.f_E_bar + u, np.zeros(F0.shape[0] - m.n_M)])
    z = -np.linalg.solve(F0, rhs)[: m.n_M]
    ze = z[np.argsort(m.part.perm)]                 # back to z_e = [v; v'] in mode order
    return float(m.qm.tip_w @ ze[: m.qm.N])


def bench_design(name: str = "paper-fig6", *, repeat: int = 3) -> float:
    """Best-of-``repeat`` wall time [s] of :func:`design` (model build excluded) for a scenario."""
    from mjslew import scenario as scn
    s = scn.load(name)
    qm = quasimodal.from_scenario(s, n_modes=s.compensator.n_modeled)
    best = np.inf
    for _ in range(repeat):
        best = min(best, design(s, qm=qm).design_wall_s)
    return float(best)
