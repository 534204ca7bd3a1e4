r"""Quasimodal equations of the maneuvering spacecraft, eqs. (1)-(12) of Sharony & Meirovitch.

Derivation (full version with numbered equations in ``docs/quasimodal.md``)
--------------------------------------------------------------------------
The reference frame rotates with the commanded angle theta_0(t) about the system mass
centre C (the origin).  A material point has rotating-frame position rho = rho_0 + u,
u = eps1(q) + eps2(q) with eps1 linear and eps2 quadratic in the generalized coordinates
q = [X, Y, theta, w] (see :mod:`mjslew.model.beam`).  The kinetic energy is

    T = 1/2 int |u' + Omega J rho|^2 dm
      = 1/2 int |u'|^2 dm + Omega int u'.J rho dm + 1/2 Omega^2 int |rho|^2 dm     (Q1)

and V = 1/2 int EI w''^2 ds.  Lagrange's equations, linearised in q, give

    M q'' + 2 Omega G q' + [K + Omega' G - Omega^2 (M - K_c)] q = F - Omega' Psi_in   (Q2)

    G     : q1^T G q2  = int eps1(q1) . J eps1(q2) dm                 (Coriolis, skew)
    Psi_in: Psi_in.q   = int eps1(q) . J rho_0 dm                      (inertial load)
    K_c   : q^T K_c q  = -2 int rho_0 . eps2(q) dm                     (second-order part of
            = I_C theta^2 + 2 theta int rho X0 w ds + int T(s) w'^2 ds   the centrifugal term)

where X0(s) = r + s - d is the distance of beam station s from the mass centre C (not from
the hub centre: the frame spins about C) and T(s) = int_s^L rho X0 ds is the centrifugal
tension.  The three pieces of K_c come from the second-order displacement of the hub
rotation (-theta^2 p / 2, which makes K_bar_33 = 0), its product with the deflection
(-theta w e_x) and the beam's foreshortening (-1/2 int w'^2 e_x).  The rotating-frame
softening Omega^2 M acts on the whole first-order displacement eps1, i.e. on the hub's
motion in each elastic mode as well as on w.

With q = Phi v over the free-free modes (Phi^T M Phi = I, Phi^T K Phi = Lambda):

    K_bar = Phi^T (M - K_c) Phi,  G_bar = Phi^T G Phi,
    Psi_bar = Phi^T Psi_in - I_C Phi^T e_theta,                                      (Q3)

the last term being the commanded hub torque I_C Omega0' of the rigid slew, which the
paper counts as part of the zero-order maneuver.  For the elastic modes, orthogonality to
the rigid rotation mode makes Phi_e^T Psi_in = 0, so Psi_bar_e = -I_C psi (psi: hub rotation
in each mode) and K_bar_22 = I + I_C psi psi^T - Phi_e^T K_geo Phi_e.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from mjslew.model.beam import IX, IY, ITH, HubBeam, ModeSet

__all__ = ["Quasimodal", "Partition", "Residual", "build", "centrifugal_matrices", "residual"]


def centrifugal_matrices(ms: ModeSet):
    """FE-coordinate matrices G, K_c and the inertial load vector Psi_in of eq. (Q2)."""
    fe, hb = ms.fe, ms.fe.hb
    n = fe.n
    d = hb.d

    def X0(s):
        return hb.r + s - d

    def T(s):  # int_s^L rho X0 ds
        return hb.rho * ((hb.r - d) * (hb.L - s) + 0.5 * (hb.L**2 - s**2))

    def w_only(row):
        w = row.copy()
        w[IY] = 0.0
        w[ITH] = 0.0
        return w

    # y-momentum row m_y: m_y @ q = int eps1_y dm  (hub: m_h Y, since int p dm_hub = 0)
    m_y = fe.quad(lambda s, row, drow: hb.rho * row)
    m_y[IY] += hb.m_h
    e_X = np.zeros(n)
    e_X[IX] = 1.0
    # int eps1(q1).J eps1(q2) dm = -X1 (m_y.q2) + (m_y.q1) X2
    G = -np.outer(e_X, m_y) + np.outer(m_y, e_X)
    # K_c
    Kc = fe.quad(lambda s, row, drow: hb.rho * X0(s) * (np.outer(np.eye(n)[ITH], w_only(row))
                                                        + np.outer(w_only(row), np.eye(n)[ITH]))
                 + T(s) * np.outer(drow, drow))
    Kc[ITH, ITH] += hb.I_cm
    # Psi_in: beam int rho u_y X0 ds; hub I_h theta - d m_h Y
    Psi_in = fe.quad(lambda s, row, drow: hb.rho * X0(s) * row)
    Psi_in[ITH] += hb.I_h
    Psi_in[IY] += -d * hb.m_h
    return G, Kc, Psi_in


@dataclass(frozen=True)
class Quasimodal:
    """All matrices of eqs. (1)-(9) for N elastic modes, p beam actuators, m/2 beam sensors.

    Modal coordinates v = [v1, v2 | v3 | v_e (N)]. Beam devices sit at arc lengths
    ``act_s`` (actuators) and ``sen_s`` (sensor pairs).
    """
    modes: ModeSet
    zeta: float
    act_s: np.ndarray        # (p,) actuator arc lengths [m]
    sen_s: np.ndarray        # (m/2,) sensor arc lengths [m]
    e1: float                # 1/sqrt(M_total)            eq. (2b)
    e2: float                # 1/sqrt(I_C)                eq. (2b)
    Lambda: np.ndarray       # (3+N, 3+N) diag(0,0,0,omega^2)            eq. (1a)
    D_bar: np.ndarray        # (3+N, 3+N) diag(0,0,0,2 zeta omega)      eq. (1a)
    G_bar: np.ndarray        # (3+N, 3+N) Coriolis matrix               eq. (2a)
    K_bar: np.ndarray        # (3+N, 3+N) centrifugal matrix            eq. (2a)
    Psi_bar: np.ndarray      # (3+N,) inertial load of Omega0'          eq. (1a)
    E_bar: np.ndarray        # (3+N, 3+p) inputs [T1, T2, T3, T_e]      eq. (2b)
    C_bar: np.ndarray        # (3+m/2, 3+N) displacement outputs        eq. (2b)
    E2: np.ndarray           # (N,) elastic part of the T2 column (= its sensor row)
    E3: np.ndarray           # (N,) elastic part of the T3 column: hub rotation psi_j
    E_e: np.ndarray          # (N, p) beam torque participation psi_j + w_j'(y_i)
    C_e: np.ndarray          # (m/2, N) beam angle sensors psi_j + w_j'(y_i)
    E_e_star: np.ndarray     # (N, p) eq. (4): E_e - E3 1^T  = w_j'(y_i)
    C_e_star: np.ndarray     # (m/2, N) eq. (4): C_e - 1 E3^T = w_j'(y_i)
    tip_w: np.ndarray        # (N,) tip deflection w_j(L) per unit v_j
    tip_slope: np.ndarray    # (N,) tip slope w_j'(L)

    @property
    def N(self) -> int:
        """N: number of elastic modes in the model."""
        return self.modes.N

    @property
    def omega(self) -> np.ndarray:
        """(N,) elastic natural frequencies omega_j [rad/s] of the nonmaneuvering structure."""
        return self.modes.omega

    @property
    def Lambda_e(self) -> np.ndarray:
        """(N, N) elastic block of Lambda, eq. (1a): diag(omega_j^2) [1/s^2]."""
        return self.Lambda[3:, 3:]

    @property
    def D_e(self) -> np.ndarray:
        """(N, N) elastic block of D_bar, eq. (1a): diag(2 zeta omega_j) [1/s]."""
        return self.D_bar[3:, 3:]

    @property
    def K22(self) -> np.ndarray:
        """(N, N) elastic block K_bar_22 of the centrifugal matrix, eq. (2a), dimensionless (times Omega0^2)."""
        return self.K_bar[3:, 3:]

    @property
    def Psi_e(self) -> np.ndarray:
        """(N,) elastic part Psi_bar_e = -I_C psi of the inertial load, eqs. (1a)/(3c) [kg^1/2 m]."""
        return self.Psi_bar[3:]

    # -- state form of the elastic motion, eqs. (5)-(9) -----------------------------
    def A(self, Omega0) -> np.ndarray:
        """Eq. (5a): A(t) = [[0, I], [-Lambda_e + Omega0^2 K_22, -D_e]]  (2N x 2N)."""
        N = self.N
        A = np.zeros((2 * N, 2 * N))
        A[:N, N:] = np.eye(N)
        A[N:, :N] = -self.Lambda_e + Omega0**2 * self.K22
        A[N:, N:] = -self.D_e
        return A

    @property
    def A0(self) -> np.ndarray:
        """Eq. (5a) at Omega0 = 0: [[0, I], [-Lambda_e, -D_e]]  (2N x 2N), z_e order [v_e; v_e']."""
        return self.A(0.0)

    @property
    def A2(self) -> np.ndarray:
        """d A / d(Omega0^2): A(t) = A0 + Omega0(t)^2 A2."""
        return self.A(1.0) - self.A(0.0)

    @property
    def B(self) -> np.ndarray:
        """Eq. (5b): B = [0; E_e*]  (2N x p)."""
        return np.vstack([np.zeros_like(self.E_e_star), self.E_e_star])

    @property
    def R(self) -> np.ndarray:
        """Eq. (6a): R = [0; Psi_bar_e]  (2N,)."""
        return np.concatenate([np.zeros(self.N), self.Psi_e])

    @property
    def B_rigid(self) -> np.ndarray:
        """Eq. (6b): d(t) = B_rigid @ [T2, T_r]  with columns [0; E2], [0; E3]  (2N x 2)."""
        z = np.zeros(self.N)
        return np.column_stack([np.concatenate([z, self.E2]), np.concatenate([z, self.E3])])

    @property
    def C(self) -> np.ndarray:
        """Eq. (9): C = [[C_e*, 0], [0, C_e*]]  (m x 2N)."""
        Z = np.zeros_like(self.C_e_star)
        return np.block([[self.C_e_star, Z], [Z, self.C_e_star]])

    def truncate(self, N: int) -> "Quasimodal":
        """The same spacecraft and devices with only the first N elastic modes."""
        return build(self.modes.truncate(N), zeta=self.zeta, act_s=self.act_s, sen_s=self.sen_s)

    def residual(self, n_modes: int | None = None) -> "Residual":
        """The truncated modes above N of this model, for a static residual-flexibility correction.

        See :func:`residual` (``n_modes``: how many truncated modes, default all the FE model has).
        """
        return residual(self, n_modes)

    def partition(self, n_C: int, n_O: int) -> "Partition":
        """The C/O/R partition of eqs. (11)-(12) of this model.

        Parameters
        ----------
        n_C : int
            Dimension of z_C (twice the number of controlled modes): even, >= 2.
        n_O : int
            Dimension of z_O (twice the number of observed, uncontrolled modes): even, >= 0,
            with n_C + n_O <= 2N.

        Returns
        -------
        Partition

        Raises
        ------
        ValueError
            If n_C or n_O is odd or out of range.
        """
        return Partition(self, n_C, n_O)


class Partition:
    """C/O/R partition of eqs. (11)-(12): z_e = [z_C | z_O | z_R], each [positions; rates].

    ``n_C`` and ``n_O`` are state dimensions (twice the number of modes), as in the paper.
    """

    def __init__(self, qm: Quasimodal, n_C: int, n_O: int):
        N = qm.N
        if n_C % 2 or n_O % 2 or n_C < 2 or n_O < 0 or n_C + n_O > 2 * N:
            raise ValueError(f"n_C = {n_C}, n_O = {n_O}: must be even, n_C >= 2, n_C + n_O <= n_M = {2 * N}")
        self.qm, self.n_C, self.n_O, self.n_R = qm, n_C, n_O, 2 * N - n_C - n_O
        groups = [range(0, n_C // 2), range(n_C // 2, (n_C + n_O) // 2), range((n_C + n_O) // 2, N)]
        idx = []
        for g in groups:
            idx += list(g) + [N + j for j in g]
        self.perm = np.array(idx, dtype=int)          # z_part = z_e[perm]
        self.slices = {"C": slice(0, n_C), "O": slice(n_C, n_C + n_O), "R": slice(n_C + n_O, 2 * N)}

    def permute(self, M: np.ndarray, rows: bool = True, cols: bool = True) -> np.ndarray:
        """Reorder an array from z_e order [v_e; v_e'] to partition order [z_C | z_O | z_R].

        Parameters
        ----------
        M : np.ndarray
            1-D or 2-D array; each permuted axis has length 2N and follows z_e (units unchanged).
        rows, cols : bool
            Which axes to permute; ``cols`` is ignored for a 1-D ``M``.

        Returns
        -------
        np.ndarray
            A permuted copy of ``M`` (``M`` itself if neither axis is permuted).
        """
        M = M[self.perm] if rows else M
        return M[:, self.perm] if cols and M.ndim == 2 else M

    def block(self, M: np.ndarray, i: str, j: str) -> np.ndarray:
        """Block (i, j) of a 2N x 2N matrix given in z_e ordering, e.g. block(A, 'C', 'R')."""
        P = self.permute(M)
        return P[self.slices[i], self.slices[j]]

    def A_blocks(self, Omega0):
        """Eq. (12): the 3 x 3 block partition of A(t) as a dict {'CC': ..., 'CO': ...}."""
        A = self.qm.A(Omega0)
        return {i + j: self.block(A, i, j) for i in "COR" for j in "COR"}

    def rows(self, v: np.ndarray, i: str) -> np.ndarray:
        """Rows of a 2N-row array (B, R) belonging to part i."""
        return v[self.perm][self.slices[i]]

    def C_part(self, i: str) -> np.ndarray:
        """Eq. (11b): columns of C belonging to part i."""
        return self.qm.C[:, self.perm][:, self.slices[i]]


def build(ms: ModeSet, *, zeta: float, act_s=(), sen_s=()) -> Quasimodal:
    """Assemble eqs. (1)-(4) from a free-free mode set and device locations (arc lengths)."""
    fe, hb = ms.fe, ms.fe.hb
    act_s = np.asarray(act_s, dtype=float).reshape(-1)
    sen_s = np.asarray(sen_s, dtype=float).reshape(-1)
    n = fe.n
    Phi = np.hstack([ms.Phi_rigid, ms.Phi])           # (n, 3+N)
    G, Kc, Psi_in = centrifugal_matrices(ms)
    e_th = np.zeros(n)
    e_th[ITH] = 1.0
    Lambda = np.diag(np.concatenate([np.zeros(3), ms.omega**2]))
    D_bar = np.diag(np.concatenate([np.zeros(3), 2.0 * zeta * ms.omega]))
    G_bar = Phi.T @ G @ Phi
    K_bar = Phi.T @ (fe.M - Kc) @ Phi
    Psi_bar = Phi.T @ Psi_in - hb.I_cm * (Phi.T @ e_th)
    # generalized-force vectors (FE coordinates) of each input, eq. (2b)
    fx = np.zeros(n); fx[IX] = 1.0                       # T1: x force at the mass-centre site
    fy = np.zeros(n); fy[IY] = 1.0; fy[ITH] = hb.d       # T2: y force at the mass-centre site
    slope_rows = fe.shape_rows(act_s, 1) if len(act_s) else np.zeros((0, n))
    F = np.column_stack([fx, fy, e_th] + [e_th + row for row in slope_rows])
    E_bar = Phi.T @ F
    sen_rows = fe.shape_rows(sen_s, 1) if len(sen_s) else np.zeros((0, n))
    # displacement outputs: x, y of the mass-centre site, hub angle, beam section angles
    C_bar = np.vstack([fx, fy, e_th] + [e_th + row for row in sen_rows]) @ Phi
    E2, E3 = E_bar[3:, 1], E_bar[3:, 2]
    E_e = E_bar[3:, 3:]
    C_e = C_bar[3:, 3:]
    return Quasimodal(
        modes=ms, zeta=zeta, act_s=act_s, sen_s=sen_s,
        e1=1.0 / np.sqrt(hb.M), e2=1.0 / np.sqrt(hb.I_cm),
        Lambda=Lambda, D_bar=D_bar, G_bar=G_bar, K_bar=K_bar, Psi_bar=Psi_bar,
        E_bar=E_bar, C_bar=C_bar, E2=E2, E3=E3, E_e=E_e, C_e=C_e,
        E_e_star=E_e - np.outer(E3, np.ones(len(act_s))),      # eq. (4)
        C_e_star=C_e - np.outer(np.ones(len(sen_s)), E3),      # eq. (4)
        tip_w=ms.w([hb.L])[0], tip_slope=ms.slope([hb.L])[0],
    )


@dataclass(frozen=True)
class Residual:
    """The elastic modes N+1..N+K that a quasimodal model of N modes truncates (same devices).

    Their rows of the paper's matrices, for the static (mode-acceleration) correction of the
    outputs: a truncated mode k driven by the modal load f_k(t) = E_k u - Omega0' Psi_k
    responds, well below its frequency, as v_k = f_k / omega_k^2 (eq. 3c with v_k'' = v_k' = 0
    and Omega0^2 K_22 << Lambda_e), and adds C_k v_k to every displacement output.  The sum
    over *all* K = 2 n_el - N remaining FE modes is the FE model's inertia-relieved static
    compliance minus the retained modes' part (``docs/quasimodal.md``, residual flexibility).
    """
    N: int                   # number of retained modes (those of the model it completes)
    omega: np.ndarray        # (K,) truncated modes' natural frequencies [rad/s]
    E_bar: np.ndarray        # (K, 3+p) their rows of E_bar, eq. (2b) [kg^-1/2 per N or N m]
    E2: np.ndarray           # (K,) T2 column (= its sensor row), eq. (2b)
    E3: np.ndarray           # (K,) hub rotation psi_k (T3 column), eq. (2b)
    E_e_star: np.ndarray     # (K, p) eq. (4): w_k'(y_i)
    C_e: np.ndarray          # (m/2, K) beam angle sensors psi_k + w_k'(y_j), eq. (2b)
    Psi_e: np.ndarray        # (K,) inertial load Psi_bar_e = -I_C psi_k, eqs. (1a)/(3c)
    tip_w: np.ndarray        # (K,) tip deflection w_k(L) per unit v_k [m kg^-1/2]
    tip_slope: np.ndarray    # (K,) tip slope w_k'(L) per unit v_k [rad kg^-1/2]

    @property
    def K(self) -> int:
        """Number of truncated modes summed."""
        return len(self.omega)

    @property
    def compliance(self) -> np.ndarray:
        """(K,) 1 / omega_k^2 [s^2]: the static response v_k of a truncated mode per unit modal load."""
        return 1.0 / self.omega**2


def residual(qm: Quasimodal, n_modes: int | None = None) -> Residual:
    """The truncated modes of ``qm`` (modes N+1..N+K of the same FE model and devices).

    Parameters
    ----------
    qm : Quasimodal
        The model whose truncation is to be completed (its FE model, zeta and devices).
    n_modes : int, optional
        K, how many truncated modes to keep; default (None) all the FE model has,
        2 n_el - N, whose static sum is the FE model's exact inertia-relieved compliance
        less the retained modes' part.

    Returns
    -------
    Residual

    Raises
    ------
    ValueError
        If ``n_modes`` is < 1 or more than the FE model has, or the retained modes of the
        full eigen-solution are not those of ``qm`` (a model not built by :func:`build` from
        :func:`mjslew.model.beam.modes`).
    """
    fe = qm.modes.fe
    n_all = 2 * fe.n_el
    K = n_all - qm.N if n_modes is None else int(n_modes)
    if not (1 <= K <= n_all - qm.N):
        raise ValueError(f"residual n_modes = {n_modes!r}: must lie in 1..{n_all - qm.N} "
                         f"(2 n_el - N with n_el = {fe.n_el}, N = {qm.N})")
    res = _residual_from_inputs(fe.hb, qm.N, K, fe.n_el, float(qm.zeta), tuple(map(float, qm.act_s)),
                                tuple(map(float, qm.sen_s)))
    full_omega = _from_inputs(fe.hb, n_all, fe.n_el, float(qm.zeta), tuple(map(float, qm.act_s)),
                              tuple(map(float, qm.sen_s))).omega
    if not np.allclose(full_omega[:qm.N], qm.omega, rtol=1e-12, atol=0.0):
        raise ValueError("residual: the model's modes are not the first N of its FE model's eigen-solution")
    return res


@functools.lru_cache(maxsize=32)
def _residual_from_inputs(hb: HubBeam, N: int, K: int, n_el: int, zeta: float, act_s: tuple,
                          sen_s: tuple) -> Residual:
    full = _from_inputs(hb, 2 * n_el, n_el, zeta, act_s, sen_s)
    k = slice(N, N + K)
    res = Residual(N=N, omega=full.omega[k].copy(), E_bar=full.E_bar[3:][k].copy(), E2=full.E2[k].copy(),
                   E3=full.E3[k].copy(), E_e_star=full.E_e_star[k].copy(), C_e=full.C_e[:, k].copy(),
                   Psi_e=full.Psi_e[k].copy(), tip_w=full.tip_w[k].copy(), tip_slope=full.tip_slope[k].copy())
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return res


def from_scenario(s, *, n_modes: int | None = None) -> Quasimodal:
    """Quasimodal model of a scenario's spacecraft and devices.

    Cached by exactly the inputs it depends on - the hub-beam (``hub``, ``beam`` tables but
    ``beam.zeta``), ``n_modes`` (default ``model.n_modes``), ``model.n_elements``,
    ``beam.zeta`` and the device arc lengths - so a sweep over the controller
    (``compensator.*``, ``controller.*``) or the maneuver reuses one model.  Every array of
    the returned (shared) :class:`Quasimodal` is read-only; the derived matrices (``A0``,
    ``B``, ``C``, ...) are fresh copies.

    Parameters
    ----------
    s : mjslew.scenario.Scenario
    n_modes : number of elastic modes N (default ``s.model.n_modes``)

    Returns
    -------
    Quasimodal
    """
    if getattr(s, "is_vehicle", False):           # [[appendages]]: the vehicle's model (docs/vehicle.md)
        from mjslew.model import vehicle as V
        return V.quasimodal(s.vehicle, int(n_modes or s.model.n_modes), int(s.model.n_elements),
                            act=s.stations("actuators"), sen=s.stations("sensors"))
    hb = HubBeam.from_scenario(s)
    L = s.beam.length
    act_s = tuple(float(y) * L for y in s.actuators.positions)     # arc lengths [m]
    sen_s = tuple(float(y) * L for y in s.sensors.positions)
    return _from_inputs(hb, int(n_modes or s.model.n_modes), int(s.model.n_elements), float(s.beam.zeta),
                        act_s, sen_s)


@functools.lru_cache(maxsize=32)        # a Quasimodal is small; its ModeSet is shared via beam.modes
def _from_inputs(hb: HubBeam, n_modes: int, n_el: int, zeta: float, act_s: tuple, sen_s: tuple) -> Quasimodal:
    from mjslew.model.beam import modes
    qm = build(modes(hb, n_modes, n_el), zeta=zeta, act_s=np.array(act_s), sen_s=np.array(sen_s))
    for f in dataclasses.fields(qm):
        v = getattr(qm, f.name)
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return qm


__all__.append("from_scenario")
