r"""``controller.kind = "lqg"``: time-invariant sampled-data LQG on the non-rotating model.

The baseline the paper improves on: what a practitioner would fly without Secs. V-VI.  The
design freezes the quasimodal model at Omega0 = Omega0' = 0 (A0, Bu, Cy of
:class:`mjslew.plants.linear.LinearPlant`), has no disturbance states and no K_D (the
kinematic disturbance -Omega0' Psi_e of eq. 3c, which carries the slew's commanded torque,
is ignored), and is discretised exactly at the physics step ``ctx.dt``:

* **Regulator** on the ``compensator.n_controlled`` modes z_C = [v_C; v_C'] with the beam
  torques T_e: the ZOH discretisation (A_d, B_d) = (e^{A dt}, int_0^dt e^{A s} ds B) of
  (A_CC(0), B_C) (eqs. 11a-12a at Omega0 = 0), the exact sampled cost of
  int (z^T Q z + u^T R u) e^{2 alpha t} dt with a zero-order-held u (Van Loan: Q_d, N_d,
  R_d), solved by the discrete ARE on (rho A_d, rho B_d), rho = e^{alpha dt}; so every
  closed-loop pole lies inside |z| < e^{-alpha dt} (the discrete form of the prescribed
  degree of stability alpha of eq. 15).  With the defaults q = ``compensator.q_weight``,
  r = ``compensator.r_weight``, alpha = ``compensator.alpha`` the gain tends to the paper's
  quasi-constant K_bar_C (eq. 68a) as dt -> 0: the same regulator, frozen.
* **Steady Kalman filter** on the modeled order (``compensator.n_modeled`` modes, 2N states,
  z_e = [v_e; v_e']) from the beam measurements relative to the hub, y_m = [C_e* v_e;
  C_e* v_e'] (eqs. 3g, 8), with white modal-acceleration process noise (PSD ``qn``) and
  white sensor noise (PSDs ``rn`` on angles, ``rn_rate`` on rates), discretised exactly
  (Van Loan for Q_d; R_d = R / dt).  The filter knows every input it commands: the
  elastic rows of Bu (E_e* T_e + E2 T2 + E3 T_r), ZOH-discretised.
* **Current estimator** (not predictor): at step k, x_bar = A_d x_hat + B_d u_{k-1},
  x_hat = x_bar + M (y_m,k - C x_bar) with M = P C^T (C P C^T + R_d)^-1 (P the a-priori
  steady covariance), then u_k = K x_hat.  A predictor form would add a step of delay
  (it destabilises the paper's own design at 1 ms, see :mod:`mjslew.control.runtime`).
* **Rigid body**: the paper's rigid-body perturbation LQR, time-invariant part (its
  Omega0 = 0 algebraic gains K_t_bar, K_r; :func:`mjslew.control.compensator.rigid_lqr`):
  [T1, T2] = K_t_bar [v_t; v_t'], T_r = K_r [v3; v3'] with v3 from the hub angle minus the
  estimated elastic part E3^T v_hat, T3 = T_r - sum T_e.  At Omega0 = 0 the rigid motion
  does not depend on the elastic states (A0 is block triangular), so the rigid loop
  separates; the elastic filter takes T2 and T_r as known inputs.

``controller.params`` (all optional, SI):

=================  ========================  ==================================================
key                default                   meaning
=================  ========================  ==================================================
``q``              compensator.q_weight      state weight Q = q I on z_C [1 per (kg^1/2 m)^2 s]
``r``              compensator.r_weight      control weight R = r I on T_e [1 per N^2 m^2 s]
``alpha``          compensator.alpha         prescribed degree of stability [1/s], >= 0
``qn``             1e-4                      PSD of modal-acceleration noise [kg m^2 s^-3]
``rn``             1e-10                     PSD of each beam-angle sensor's noise [rad^2 s]
``rn_rate``        1e-6                      PSD of each beam-rate sensor's noise [rad^2 s^-1]
``n_estimated``    compensator.n_modeled     modes in the filter (n_controlled .. n_modeled)
=================  ========================  ==================================================

The noise defaults (sigma 3.2e-4 rad and 0.032 rad/s per sample at 1 ms) put the filter's
slowest pole near -17 1/s on ``paper-fig6``, the speed of the paper's observer there
(beta = 15).  ``controller.rigid = false`` drops the rigid-body loop; the paper-only flags
(accommodation, hold compensation, disturbance reset) do not apply.

No ``"lqr"`` kind (full state feedback): :meth:`Controller.step` receives the measurements
only, and the MuJoCo chain has no modal state to feed back without a projection of its
joint state onto the FE modes inside the plant.

The step is one ``@njit`` function (:func:`lqg_step`), called from :meth:`LQG.step` on the
linear plant and the Python ``mjcb_control``, and natively inside MuJoCo through
:mod:`mjslew.plants.kernels` when ``controller.compiled`` is true.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numba import njit

from mjslew.controllers.base import register
from mjslew.errors import DesignConditionError, ScenarioError

__all__ = ["LQGDesign", "LQG", "design_lqg", "zoh", "van_loan", "lqg_step", "DEFAULTS"]

DEFAULTS = {"qn": 1.0e-4, "rn": 1.0e-10, "rn_rate": 1.0e-6}
_KEYS = ("q", "r", "alpha", "qn", "rn", "rn_rate", "n_estimated")


def zoh(A: np.ndarray, B: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation: (e^{A dt}, int_0^dt e^{A s} ds B).

    Parameters
    ----------
    A : (n, n) continuous state matrix [1/s]; B : (n, m) input matrix; dt : step [s].

    Returns
    -------
    (A_d, B_d) : (n, n) dimensionless, (n, m) in B's units times [s].
    """
    n, m = B.shape
    E = np.zeros((n + m, n + m))
    E[:n, :n], E[:n, n:] = A, B
    F = sla.expm(E * dt)
    return F[:n, :n], F[:n, n:]


def van_loan(M: np.ndarray, W: np.ndarray, dt: float) -> np.ndarray:
    """int_0^dt e^{M^T s} W e^{M s} ds by one matrix exponential (Van Loan 1978).

    Parameters
    ----------
    M : (k, k) [1/s]; W : (k, k) symmetric weight (any units); dt : [s].

    Returns
    -------
    (k, k) symmetric, W's units times [s].
    """
    k = M.shape[0]
    H = np.zeros((2 * k, 2 * k))
    H[:k, :k], H[:k, k:], H[k:, k:] = -M.T, W, M
    F = sla.expm(H * dt)
    X = F[k:, k:].T @ F[:k, k:]
    return 0.5 * (X + X.T)


@dataclass(frozen=True, eq=False)
class LQGDesign:
    """All matrices of the time-invariant LQG (z_e order [v_e; v_e'] of the N estimated modes)."""
    dt: float                  # [s] the physics step it is discretised at
    alpha: float               # [1/s]
    q: float
    r: float
    qn: float                  # [kg m^2 s^-3]
    rn: float                  # [rad^2 s]
    rn_rate: float             # [rad^2 / s]
    N: int                     # estimated modes
    n_ctrl: int                # controlled modes (the first n_ctrl)
    p: int
    A: np.ndarray              # (2N, 2N) eq. (5a) at Omega0 = 0 [1/s, 1/s^2]
    B: np.ndarray              # (2N, 3 + p) elastic rows of Bu (all inputs) [kg^-1/2 m^-1 ...]
    C: np.ndarray              # (m, 2N) eq. (9): y_m = C z_e [rad, rad/s per modal unit]
    Ad: np.ndarray             # (2N, 2N) ZOH of A
    Bd: np.ndarray             # (2N, 3 + p) ZOH of B
    # regulator on z_C
    Ad_C: np.ndarray           # (n_C, n_C)
    Bd_C: np.ndarray           # (n_C, p)
    Qd: np.ndarray             # (n_C, n_C) exact sampled cost
    Nd: np.ndarray             # (n_C, p)
    Rd: np.ndarray             # (p, p)
    S: np.ndarray              # (n_C, n_C) discrete ARE on (rho Ad_C, rho Bd_C)
    K_C: np.ndarray            # (p, n_C): T_e = K_C z_C_hat [N m per modal unit]
    K: np.ndarray              # (p, 2N): K_C in z_e order, zeros on the uncontrolled modes
    # filter
    G: np.ndarray              # (2N, N) [0; I] modal-acceleration noise input
    Qw: np.ndarray             # (2N, 2N) discrete process-noise covariance
    Rv: np.ndarray             # (m, m) discrete measurement-noise covariance
    P: np.ndarray              # (2N, 2N) a-priori steady covariance (discrete ARE)
    M: np.ndarray              # (2N, m) current-estimator gain
    # rigid body (the paper's, Omega0 = 0)
    K_t: np.ndarray            # (2, 4) [T1, T2] = K_t [v_t; v_t']
    K_r: np.ndarray            # (1, 2) T_r = K_r [v3; v3']
    e1: float                  # [kg^-1/2]
    e2: float                  # [kg^-1/2 m^-1]
    E3: np.ndarray             # (N,) hub rotation per unit v_e
    tip_w: np.ndarray          # (N,) tip deflection per unit v_e [m]
    wall_s: float

    @property
    def L(self) -> np.ndarray:
        """(2N, m) predictor-form gain A_d M (python-control ``dlqe``'s L)."""
        return self.Ad @ self.M

    @property
    def regulator_poles(self) -> np.ndarray:
        """Eigenvalues of Ad_C + Bd_C K_C (discrete, dimensionless)."""
        return np.linalg.eigvals(self.Ad_C + self.Bd_C @ self.K_C)

    @property
    def estimator_poles(self) -> np.ndarray:
        """Eigenvalues of (I - M C) A_d, the current estimator's error dynamics (discrete)."""
        n = self.Ad.shape[0]
        return np.linalg.eigvals((np.eye(n) - self.M @ self.C) @ self.Ad)

    def summary(self) -> dict:
        """Plain numbers for ``summary.json["controller"]`` (poles as continuous-equivalent rates [1/s])."""
        def slowest(z):
            return float(np.max(np.log(np.abs(z))) / self.dt)
        return {"kind": "lqg", "estimator": "current", "dt": self.dt, "alpha": self.alpha,
                "q": self.q, "r": self.r, "qn": self.qn, "rn": self.rn, "rn_rate": self.rn_rate,
                "n_estimated": self.N, "n_controlled": self.n_ctrl,
                "regulator_slowest_rate": slowest(self.regulator_poles),
                "estimator_slowest_rate": slowest(self.estimator_poles),
                "max_abs_K_C": float(np.max(np.abs(self.K_C))), "design_wall_s": self.wall_s}


def _param(params: dict, key: str, default: float, *, positive: bool) -> float:
    v = params.get(key, default)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (
        v > 0 if positive else v >= 0)
    if not ok:
        raise ScenarioError(f"controller.params.{key} = {v!r}: must be a finite number "
                            f"{'> 0' if positive else '>= 0'}")
    return float(v)


def design_lqg(scenario, dt: float, *, maneuver=None, qm=None) -> LQGDesign:
    """The time-invariant LQG of a scenario at the physics step ``dt`` [s] (see the module docstring).

    ``qm``: a quasimodal model with at least ``n_estimated`` modes (built when None).

    Raises
    ------
    mjslew.scenario.ScenarioError
        For a bad ``controller.params`` entry or missing devices; :class:`DesignConditionError`
        when a discrete Riccati equation has no stabilising solution.
    """
    from mjslew.control.compensator import rigid_lqr
    from mjslew.model import quasimodal
    from mjslew.plants.linear import LinearPlant
    t_start = time.perf_counter()
    c = scenario.compensator
    params = dict(scenario.controller.params) if scenario.controller is not None else {}
    unknown = sorted(set(params) - set(_KEYS))
    if unknown:
        raise ScenarioError(f"controller.params.{unknown[0]}: not a key of controller.kind = 'lqg' "
                            f"(allowed: {', '.join(_KEYS)})")
    if not scenario.actuators.positions:
        raise ScenarioError("actuators.positions = []: the LQG needs at least one beam actuator")
    if not scenario.sensors.positions:
        raise ScenarioError("sensors.positions = []: the LQG needs at least one beam sensor pair")
    q = _param(params, "q", c.q_weight, positive=True)
    r = _param(params, "r", c.r_weight, positive=True)
    alpha = _param(params, "alpha", c.alpha, positive=False)
    qn = _param(params, "qn", DEFAULTS["qn"], positive=True)
    rn = _param(params, "rn", DEFAULTS["rn"], positive=True)
    rn_rate = _param(params, "rn_rate", DEFAULTS["rn_rate"], positive=True)
    N = params.get("n_estimated", c.n_modeled)
    nc = c.n_controlled
    if not (isinstance(N, int) and not isinstance(N, bool) and nc <= N <= c.n_modeled):
        raise ScenarioError(f"controller.params.n_estimated = {N!r}: must be an integer from "
                            f"compensator.n_controlled = {nc} to compensator.n_modeled = {c.n_modeled}")
    if qm is None or qm.N < N:
        qm = quasimodal.from_scenario(scenario, n_modes=N)
    elif qm.N > N:
        qm = qm.truncate(N)
    if maneuver is None:
        from mjslew import maneuvers
        maneuver = maneuvers.from_scenario(scenario)
    lp = LinearPlant(qm, maneuver)            # A0, Bu, Cy at Omega0 = 0 (its A1..A3 are not used)
    p, m2 = lp.p, lp.m2
    el = slice(6, 6 + 2 * N)
    A = lp.A0[el, el]
    B = lp.Bu[el]
    C = qm.C                                  # y_m = [C_e* v_e; C_e* v_e'] (eq. 9)
    Ad, Bd = zoh(A, B, dt)
    # -- regulator on z_C (z_e order: positions 0..nc-1, rates N..N+nc-1) --------------
    # B_C from B = [0; E_e*] (eq. 5b): T3 = T_r - sum T_e keeps T_r, so a beam torque acts on the
    # modes through E_e* only (the T_e columns of Bu, E_e = E_e* + E3, assume T3 fixed instead)
    ic = np.r_[0:nc, N:N + nc]
    A_C, B_C = A[np.ix_(ic, ic)], qm.B[ic]
    nC = 2 * nc
    Ad_C, Bd_C = zoh(A_C, B_C, dt)
    MC = np.zeros((nC + p, nC + p))
    MC[:nC, :nC], MC[:nC, nC:] = A_C, B_C
    Wc = sla.block_diag(q * np.eye(nC), r * np.eye(p))
    X = van_loan(MC, Wc, dt)                   # exact cost of one held step
    Qd, Nd, Rd = X[:nC, :nC], X[:nC, nC:], X[nC:, nC:]
    rho = math.exp(alpha * dt)
    try:
        S = sla.solve_discrete_are(rho * Ad_C, rho * Bd_C, Qd, Rd, s=Nd)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise DesignConditionError("controllability", f"LQG regulator: no stabilising discrete Riccati "
                                   f"solution ({e}); check actuators.positions, controller.params") from None
    Ab, Bb = rho * Ad_C, rho * Bd_C
    K_C = -np.linalg.solve(Rd + Bb.T @ S @ Bb, Bb.T @ S @ Ab + Nd.T)
    K = np.zeros((p, 2 * N))
    K[:, ic] = K_C
    # -- steady Kalman filter on the 2N modeled states --------------------------------
    G = np.vstack([np.zeros((N, N)), np.eye(N)])
    Qw = van_loan(A.T, qn * G @ G.T, dt)       # int e^{A s} G W G^T e^{A^T s} ds
    Rv = np.diag(np.r_[np.full(m2, rn), np.full(m2, rn_rate)]) / dt
    try:
        P = sla.solve_discrete_are(Ad.T, C.T, Qw, Rv)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise DesignConditionError("observability", f"LQG filter: no stabilising discrete Riccati "
                                   f"solution ({e}); check sensors.positions, controller.params") from None
    P = 0.5 * (P + P.T)
    Mg = np.linalg.solve(C @ P @ C.T + Rv, C @ P).T        # P C^T (C P C^T + R)^-1
    rig = rigid_lqr(qm, c)
    d = LQGDesign(dt=dt, alpha=alpha, q=q, r=r, qn=qn, rn=rn, rn_rate=rn_rate, N=N, n_ctrl=nc, p=p,
                  A=A, B=B, C=C, Ad=Ad, Bd=Bd, Ad_C=Ad_C, Bd_C=Bd_C, Qd=Qd, Nd=Nd, Rd=Rd, S=S, K_C=K_C,
                  K=K, G=G, Qw=Qw, Rv=Rv, P=P, M=Mg, K_t=rig.K_t_bar, K_r=rig.K_r, e1=qm.e1, e2=qm.e2,
                  E3=qm.E3[:N].copy(), tip_w=qm.tip_w[:N].copy(), wall_s=0.0)
    for what, z in (("regulator", d.regulator_poles), ("estimator", d.estimator_poles)):
        if not np.max(np.abs(z)) < 1.0:
            raise DesignConditionError(what, f"LQG {what}: a discrete pole at |z| = {np.max(np.abs(z)):.6g} "
                                       f">= 1; check controller.params")
    object.__setattr__(d, "wall_s", time.perf_counter() - t_start)
    return d


# ------------------------------------------------------------------------------------------
# the step: one compiled function for both plants and both callback paths
# ------------------------------------------------------------------------------------------
# P = [header (H_LEN) | Ad | Bd | C | M | K | K_t (8) | K_r (2) | E3 | x_hat | u_prev | x_bar | y_m]
H_N2, H_N, H_P, H_M2, H_RIG, H_PREV, H_E1, H_E2 = range(8)
H_LEN = 8


@njit(cache=True)
def _offsets(P):
    n, N, p, m2 = int(P[H_N2]), int(P[H_N]), int(P[H_P]), int(P[H_M2])
    m, nu = 2 * m2, 3 + p
    o_ad = H_LEN
    o_bd = o_ad + n * n
    o_c = o_bd + n * nu
    o_m = o_c + m * n
    o_k = o_m + n * m
    o_kt = o_k + p * n
    o_kr = o_kt + 8
    o_e3 = o_kr + 2
    o_x = o_e3 + N
    o_u = o_x + n
    o_xb = o_u + nu
    o_ym = o_xb + n
    return o_ad, o_bd, o_c, o_m, o_k, o_kt, o_kr, o_e3, o_x, o_u, o_xb, o_ym, o_ym + m


@njit(cache=True)
def lqg_step(t, y, u, P):
    """One LQG step: current-estimator update with y at t [s], then u = [T1, T2, T3, T_e] [N, N, N m, N m].

    ``y`` in :class:`mjslew.plants.layout.MeasurementLayout` order; ``P`` (:meth:`LQG.compiled_params`)
    holds the matrices, the estimate x_hat and the previous input, updated in place.  Must be
    called once per physics step (the filter is discretised at that step).
    """
    n, N, p, m2 = int(P[H_N2]), int(P[H_N]), int(P[H_P]), int(P[H_M2])
    m, nu = 2 * m2, 3 + p
    o_ad, o_bd, o_c, o_m, o_k, o_kt, o_kr, o_e3, o_x, o_u, o_xb, o_ym, _ = _offsets(P)
    dth, dthr = y[2], y[5]
    for j in range(m2):                                   # beam measurements relative to the hub (3g)
        P[o_ym + j] = y[6 + j] - dth
        P[o_ym + m2 + j] = y[6 + m2 + j] - dthr
    # time update x_bar = Ad x_hat + Bd u_prev (x_bar = x_hat on the first step after a reset)
    for i in range(n):
        acc = P[o_x + i]
        if P[H_PREV] > 0.5:
            acc = 0.0
            for j in range(n):
                acc += P[o_ad + i * n + j] * P[o_x + j]
            for j in range(nu):
                acc += P[o_bd + i * nu + j] * P[o_u + j]
        P[o_xb + i] = acc
    # measurement update x_hat = x_bar + M (y_m - C x_bar)
    for i in range(n):
        P[o_x + i] = P[o_xb + i]
    for r in range(m):
        e = P[o_ym + r]
        for j in range(n):
            e -= P[o_c + r * n + j] * P[o_xb + j]
        for i in range(n):
            P[o_x + i] += P[o_m + i * m + r] * e
    # beam torques T_e = K x_hat
    sum_ue = 0.0
    for i in range(p):
        acc = 0.0
        for j in range(n):
            acc += P[o_k + i * n + j] * P[o_x + j]
        u[3 + i] = acc
        sum_ue += acc
    # rigid body: the paper's algebraic perturbation LQR
    if P[H_RIG] > 0.5:
        e1, e2 = P[H_E1], P[H_E2]
        x0, x1, x2, x3 = y[0] / e1, y[1] / e1, y[3] / e1, y[4] / e1
        u[0] = P[o_kt] * x0 + P[o_kt + 1] * x1 + P[o_kt + 2] * x2 + P[o_kt + 3] * x3
        u[1] = P[o_kt + 4] * x0 + P[o_kt + 5] * x1 + P[o_kt + 6] * x2 + P[o_kt + 7] * x3
        s1, s2 = 0.0, 0.0
        for j in range(N):
            s1 += P[o_e3 + j] * P[o_x + j]
            s2 += P[o_e3 + j] * P[o_x + N + j]
        Tr = P[o_kr] * (dth - s1) / e2 + P[o_kr + 1] * (dthr - s2) / e2
        u[2] = Tr - sum_ue
    else:
        u[0] = 0.0
        u[1] = 0.0
        u[2] = -sum_ue
    for j in range(nu):
        P[o_u + j] = u[j]
    P[H_PREV] = 1.0


def _pack(d: LQGDesign, rigid: bool) -> np.ndarray:
    n, m = 2 * d.N, d.C.shape[0]
    head = np.zeros(H_LEN)
    head[H_N2], head[H_N], head[H_P], head[H_M2] = n, d.N, d.p, m // 2
    head[H_RIG], head[H_E1], head[H_E2] = float(rigid), d.e1, d.e2
    return np.ascontiguousarray(np.concatenate([
        head, d.Ad.ravel(), d.Bd.ravel(), d.C.ravel(), d.M.ravel(), d.K.ravel(), d.K_t.ravel(),
        d.K_r.ravel(), d.E3, np.zeros(n), np.zeros(3 + d.p), np.zeros(n), np.zeros(m)]), dtype=np.float64)


class LQG:
    """The time-invariant LQG in the loop (a :class:`mjslew.controllers.Controller`).

    Parameters
    ----------
    design : :class:`LQGDesign` (discretised at the plants' physics step).
    rigid : close the rigid-body loop (``controller.rigid``).
    """

    compiled_step = staticmethod(lqg_step)

    def __init__(self, design: LQGDesign, *, rigid: bool = True):
        self.design = design
        self.P = _pack(design, rigid)
        offs = _offsets(self.P)
        n = 2 * design.N
        self._x = slice(offs[8], offs[8] + n)
        self._u = slice(offs[9], offs[9] + 3 + design.p)
        self.reset()

    def reset(self) -> None:
        """Estimate and previous input to zero; the next step has no time update."""
        self.P[self._x] = 0.0
        self.P[self._u] = 0.0
        self.P[H_PREV] = 0.0

    @property
    def x_hat(self) -> np.ndarray:
        """The current estimate z_e_hat = [v_hat; v_hat'] (2N,) [kg^1/2 m, kg^1/2 m/s], a copy."""
        return self.P[self._x].copy()

    def step(self, t: float, y: np.ndarray) -> np.ndarray:
        """Controls u = [T1, T2, T3 (perturbation), T_e (p)] [N, N, N m, N m] for [t, t + dt) from y at t."""
        u = np.zeros(3 + self.design.p)
        lqg_step(float(t), np.ascontiguousarray(y, dtype=np.float64), u, self.P)
        return u

    def compiled_params(self) -> np.ndarray:
        """The float64 array the compiled step reads and updates (this controller's own state)."""
        return self.P

    def estimates(self) -> dict:
        """``tip_est`` [m]: tip deflection implied by the estimated modes."""
        return {"tip_est": float(self.design.tip_w @ self.P[self._x][: self.design.N])}

    def summary(self) -> dict:
        """The design's numbers (:meth:`LQGDesign.summary`)."""
        return self.design.summary()


@register("lqg")
def lqg_controller(scenario, ctx):
    """Design the time-invariant LQG at ``ctx.dt``; return its :class:`LQG`."""
    qm = None
    if getattr(scenario, "is_vehicle", False):      # [[appendages]]: the vehicle's model, devices anywhere
        from mjslew.plants import vehicle_quasimodal
        qm = vehicle_quasimodal(scenario, scenario.compensator.n_modeled)
    d = design_lqg(scenario, ctx.dt, maneuver=ctx.maneuver, qm=qm)
    return LQG(d, rigid=scenario.controller.rigid)
