"""Continuum hub-beam: free-free planar eigen-solution by Hermite-cubic finite elements.

Geometry (hub frame, x along the undeformed beam): a rigid hub of mass m_h, inertia I_h
about its centre O_h, radius r; a uniform Euler-Bernoulli beam clamped radially at the rim,
arc length s in [0, L] measured from the root (x = r + s).  The system mass centre lies on
the beam axis at distance d = m_b (r + L/2) / M from O_h.

First-order displacement field (rotating-frame coordinates q = [X, Y, theta, w-dofs]):

    hub point p:   eps1 = (X, Y) + theta J p                       J = [[0, -1], [1, 0]]
    beam point s:  eps1 = (X, Y + theta (r + s) + w(s))           w: deflection relative to hub

The beam is inextensible, so its axial displacement is the hub's X to first order; the
second-order foreshortening -1/2 int w'^2 is what carries centrifugal stiffening
(see :mod:`mjslew.model.quasimodal`).

Everything here is linear algebra on the nonmaneuvering structure: M, K, the three rigid
modes (x, y translation, rotation about the mass centre), the elastic modes with their
hub components (Y_j, psi_j) and their beam deflection w_j(s), w_j'(s) at any s.  An
independent exact solver (:func:`exact_frequencies`) solves the transcendental problem.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mjslew.model.massprops import mass_properties

__all__ = ["HubBeam", "FEModel", "ModeSet", "assemble", "modes", "exact_frequencies",
           "hermite", "gauss"]

IX, IY, ITH = 0, 1, 2   # hub dofs in the FE coordinate vector


@dataclass(frozen=True)
class HubBeam:
    """Physical parameters of the nonmaneuvering structure (SI)."""
    r: float        # hub radius [m]
    m_h: float      # hub mass [kg]
    I_h: float      # hub inertia about its centre [kg m^2]
    L: float        # beam length [m]
    rho: float      # beam mass per length [kg/m]
    EI: float       # bending stiffness [N m^2]

    @classmethod
    def from_scenario(cls, s) -> "HubBeam":
        """The hub-beam of a scenario's ``hub`` and ``beam`` tables.

        Parameters
        ----------
        s : mjslew.scenario.Scenario
            Uses hub radius [m], mass [kg], inertia [kg m^2] and beam length [m],
            rho [kg/m], EI [N m^2] (``beam.zeta`` is not part of the structure).

        Returns
        -------
        HubBeam
        """
        return cls(r=s.hub.radius, m_h=s.hub.mass, I_h=s.hub.inertia,
                   L=s.beam.length, rho=s.beam.rho, EI=s.beam.EI)

    @property
    def m_b(self) -> float:
        """Beam mass rho L [kg]."""
        return self.rho * self.L

    @property
    def M(self) -> float:
        """Total mass m_h + m_b [kg]."""
        return mass_properties(self.r, self.m_h, self.I_h, self.L, self.rho)[0]

    @property
    def d(self) -> float:
        """Offset of the system mass centre from the hub centre, along the beam axis [m]."""
        return mass_properties(self.r, self.m_h, self.I_h, self.L, self.rho)[1]

    @property
    def I_cm(self) -> float:
        """Inertia of the undeformed structure about the system mass centre [kg m^2]."""
        return mass_properties(self.r, self.m_h, self.I_h, self.L, self.rho)[2]


def gauss(n: int = 6):
    """Gauss-Legendre points and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def hermite(xi, h):
    """Hermite cubic shape functions and their s-derivatives on an element of length h.

    Returns (N, dN, ddN), each of shape (len(xi), 4), for dofs (w_a, w'_a, w_b, w'_b).
    """
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    N = np.stack([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, h * (-xi**2 + xi**3)], axis=1)
    dN = np.stack([(-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2,
                   (6 * xi - 6 * xi**2) / h, -2 * xi + 3 * xi**2], axis=1)
    ddN = np.stack([(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h,
                    (6 - 12 * xi) / h**2, (-2 + 6 * xi) / h], axis=1)
    return N, dN, ddN


@dataclass(frozen=True)
class FEModel:
    """Assembled FE matrices of the free-free hub-beam (coordinates [X, Y, theta, w1, w1', ...])."""
    hb: HubBeam
    n_el: int
    nodes: np.ndarray        # (n_el + 1,) node arc lengths s [m]
    M: np.ndarray            # (n, n) consistent mass matrix
    K: np.ndarray            # (n, n) bending stiffness

    @property
    def n(self) -> int:
        """Number of FE coordinates: 3 hub dofs plus (w, w') at each of the n_el non-root nodes."""
        return 3 + 2 * self.n_el

    def element_dofs(self, e: int) -> np.ndarray:
        """Global indices of (w_a, w'_a, w_b, w'_b) of element e; -1 marks the clamped root."""
        a = [-1, -1] if e == 0 else [3 + 2 * (e - 1), 4 + 2 * (e - 1)]
        return np.array(a + [3 + 2 * e, 4 + 2 * e])

    def locate(self, s):
        """Element index and local coordinate xi in [0, 1] of arc length(s) s."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.hb.L)
        h = self.hb.L / self.n_el
        e = np.minimum((s / h).astype(int), self.n_el - 1)
        return e, s / h - e

    def shape_rows(self, s, deriv: int = 0) -> np.ndarray:
        """Rows R (len(s), n) such that R @ q = w^(deriv)(s): deflection relative to the hub."""
        e, xi = self.locate(s)
        h = self.hb.L / self.n_el
        out = np.zeros((len(e), self.n))
        Ns = hermite(xi, h)[deriv]
        for i, (ei, Ni) in enumerate(zip(e, Ns)):
            for dof, val in zip(self.element_dofs(ei), Ni):
                if dof >= 0:
                    out[i, dof] += val
        return out

    def quad(self, integrand, n_gauss: int = 6) -> np.ndarray:
        """Assemble sum_e int_e integrand(s, n, dn, e) ds for element 'extended' row vectors.

        ``integrand(s, row, drow)`` receives the arc length of one quadrature point, the full
        row n(s) with n(s) @ q = u_y(s) = Y + theta (r + s) + w(s), and the row of w'(s); it
        returns an (n, n) or (n,) contribution already multiplied by nothing (weights applied here).
        """
        xg, wg = gauss(n_gauss)
        h = self.hb.L / self.n_el
        acc = None
        for e in range(self.n_el):
            dofs = self.element_dofs(e)
            N, dN, _ = hermite(xg, h)
            for k in range(len(xg)):
                s = (e + xg[k]) * h
                row = np.zeros(self.n)
                drow = np.zeros(self.n)
                row[IY] = 1.0
                row[ITH] = self.hb.r + s
                for dof, v, dv in zip(dofs, N[k], dN[k]):
                    if dof >= 0:
                        row[dof] += v
                        drow[dof] += dv
                c = integrand(s, row, drow) * (wg[k] * h)
                acc = c if acc is None else acc + c
        return acc


def assemble(hb: HubBeam, n_el: int = 40) -> FEModel:
    """Consistent-mass Hermite-cubic FE model of the free-free hub-beam."""
    if n_el < 1:
        raise ValueError(f"n_el = {n_el}: must be >= 1")
    n = 3 + 2 * n_el
    h = hb.L / n_el
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    M[IX, IX] = hb.M                       # inextensible beam: axial motion = hub X
    M[IY, IY] += hb.m_h
    M[ITH, ITH] += hb.I_h
    xg, wg = gauss(6)
    N, dN, ddN = hermite(xg, h)
    ke = hb.EI * (ddN.T * wg) @ ddN * h    # element bending stiffness (exact: cubic'' is linear)
    for e in range(n_el):
        dofs = FEModel(hb, n_el, None, None, None).element_dofs(e)
        # mass: rho int n n^T ds with n = [1 (Y), r + s (theta), N(xi)]
        s = (e + xg) * h
        rows = np.zeros((len(xg), n))
        rows[:, IY] = 1.0
        rows[:, ITH] = hb.r + s
        for j, dof in enumerate(dofs):
            if dof >= 0:
                rows[:, dof] += N[:, j]
        M += hb.rho * (rows.T * (wg * h)) @ rows
        for a, da in enumerate(dofs):
            for b, db in enumerate(dofs):
                if da >= 0 and db >= 0:
                    K[da, db] += ke[a, b]
    nodes = np.linspace(0.0, hb.L, n_el + 1)
    return FEModel(hb=hb, n_el=n_el, nodes=nodes, M=M, K=K)


@dataclass(frozen=True)
class ModeSet:
    """Mass-normalised modes of the nonmaneuvering structure.

    ``Phi_rigid`` (n, 3): x translation, y translation, rotation about the mass centre.
    ``Phi`` (n, N): elastic modes, sorted by frequency, sign fixed by w_j(L) > 0.
    """
    fe: FEModel
    omega: np.ndarray        # (N,) elastic natural frequencies [rad/s]
    Phi: np.ndarray          # (n, N) elastic mode vectors, Phi^T M Phi = I
    Phi_rigid: np.ndarray    # (n, 3) rigid mode vectors, mass-normalised

    @property
    def hz(self) -> np.ndarray:
        """(N,) elastic natural frequencies [Hz]."""
        return self.omega / (2 * np.pi)

    @property
    def N(self) -> int:
        """Number of elastic modes."""
        return len(self.omega)

    @property
    def Y(self) -> np.ndarray:
        """(N,) hub-centre transverse translation in each elastic mode [m]."""
        return self.Phi[IY]

    @property
    def psi(self) -> np.ndarray:
        """(N,) hub rotation in each elastic mode [rad] (the paper's E_3)."""
        return self.Phi[ITH]

    def w(self, s) -> np.ndarray:
        """(len(s), N) beam deflection relative to the hub frame [m]."""
        return self.fe.shape_rows(s, 0) @ self.Phi

    def slope(self, s) -> np.ndarray:
        """(len(s), N) beam slope w'(s) relative to the hub frame [rad]."""
        return self.fe.shape_rows(s, 1) @ self.Phi

    def truncate(self, N: int) -> "ModeSet":
        """The first ``N`` elastic modes (same FE model and rigid modes).

        Parameters
        ----------
        N : int
            Number of elastic modes to keep (all of them if N exceeds :attr:`N`).

        Returns
        -------
        ModeSet
        """
        return ModeSet(self.fe, self.omega[:N], self.Phi[:, :N], self.Phi_rigid)


def modes(hb: HubBeam, n_modes: int = 7, n_el: int = 40) -> ModeSet:
    """Free-free eigen-solution: three rigid modes (built exactly) and ``n_modes`` elastic ones.

    Cached by its inputs (``hb`` is a frozen dataclass): a sweep that varies only the
    controller or the devices reuses the eigen-solution.  The cached arrays are read-only.
    """
    return _modes_cached(hb, int(n_modes), int(n_el))


@functools.lru_cache(maxsize=8)            # <= 8 x 23 MB at the 400-element limit
def _modes_cached(hb: HubBeam, n_modes: int, n_el: int) -> ModeSet:
    ms = _modes(hb, n_modes, n_el)
    for a in (ms.omega, ms.Phi, ms.Phi_rigid, ms.fe.M, ms.fe.K):
        a.setflags(write=False)
    return ms


def _modes(hb: HubBeam, n_modes: int, n_el: int) -> ModeSet:
    fe = assemble(hb, n_el)
    n = fe.n
    # Rigid modes, written down rather than extracted from a degenerate eigenspace.
    R = np.zeros((n, 3))
    R[IX, 0] = 1.0 / np.sqrt(hb.M)
    R[IY, 1] = 1.0 / np.sqrt(hb.M)
    R[IY, 2], R[ITH, 2] = -hb.d, 1.0         # rotation about the mass centre (at x = d from O_h)
    R[:, 2] /= np.sqrt(R[:, 2] @ fe.M @ R[:, 2])
    # Elastic modes: X decouples (axial translation only), solve on [Y, theta, w...].
    sub = np.arange(1, n)
    lam, V = scipy.linalg.eigh(fe.K[np.ix_(sub, sub)], fe.M[np.ix_(sub, sub)])
    order = np.argsort(lam)
    lam, V = lam[order], V[:, order]
    # Two zero eigenvalues (y translation and rotation) come first.
    lam_e, V_e = lam[2:2 + n_modes], V[:, 2:2 + n_modes]
    if len(lam_e) < n_modes:
        raise ValueError(f"n_el = {n_el} gives only {len(lam_e)} elastic modes; need {n_modes}")
    Phi = np.zeros((n, n_modes))
    Phi[sub] = V_e
    Phi /= np.sqrt(np.einsum("ij,ik,kj->j", Phi, fe.M, Phi))
    tip = fe.shape_rows([hb.L]) @ Phi
    Phi *= np.sign(tip[0])
    return ModeSet(fe=fe, omega=np.sqrt(np.maximum(lam_e, 0.0)), Phi=Phi, Phi_rigid=R)


# --------------------------------------------------------------------------------------
# Independent exact solution (transcendental), for validation of the FE model
# --------------------------------------------------------------------------------------

def _exact_matrix(hb: HubBeam, beta: float) -> np.ndarray:
    """Scaled 6x6 boundary/balance matrix whose determinant vanishes at an eigenvalue.

    Total transverse displacement u(s) = Y + theta (r + s) + w(s) obeys EI u'''' = rho w^2 u,
    u = A e^{-b s} + B e^{b (s - L)} + C cos(b s) + D sin(b s),  b^4 = rho w^2 / EI.
    Unknowns [A, B, C, D, Y, theta / b]. Conditions: u(0) = Y + r theta, u'(0) = theta,
    u''(L) = u'''(L) = 0 (free tip); hub force and moment balance
        m_h w^2 Y = EI u'''(0),    I_h w^2 theta - r EI u'''(0) + EI u''(0) = 0,
    scaled by EI b^3 and EI b^2 so every entry is O(1).
    """
    b, L, r = beta, hb.L, hb.r
    eL = np.exp(-b * L)
    # k-th derivative / b^k of the four basis functions at s = 0 and s = L
    def basis(s_is_L: bool, k: int):
        e1 = eL if s_is_L else 1.0        # e^{-b s}
        e2 = 1.0 if s_is_L else eL        # e^{b (s - L)}
        c, sn = (np.cos(b * L), np.sin(b * L)) if s_is_L else (1.0, 0.0)
        trig = [(c, sn), (-sn, c), (-c, -sn), (sn, -c)][k]
        return np.array([(-1) ** k * e1, e2, trig[0], trig[1]])
    Mx = np.zeros((6, 6))
    Mx[0, :4] = basis(False, 0); Mx[0, 4] = -1.0; Mx[0, 5] = -r * b
    Mx[1, :4] = basis(False, 1); Mx[1, 5] = -1.0
    Mx[2, :4] = basis(True, 2)
    Mx[3, :4] = basis(True, 3)
    Mx[4, :4] = -basis(False, 3); Mx[4, 4] = hb.m_h * b / hb.rho
    Mx[5, :4] = -r * b * basis(False, 3) + basis(False, 2); Mx[5, 5] = hb.I_h * b**3 / hb.rho
    return Mx


def exact_frequencies(hb: HubBeam, n_modes: int = 7) -> np.ndarray:
    """First ``n_modes`` elastic natural frequencies [rad/s] from the transcendental equation."""
    def f(beta):
        return np.linalg.det(_exact_matrix(hb, beta))
    import scipy.optimize                             # the exact frequencies only (~0.2 s import)
    roots = []
    # roots in beta L are ~ spaced by pi; scan finely from a small positive value
    grid = np.linspace(1e-3, (n_modes + 3) * np.pi, 4000 * (n_modes + 3)) / hb.L
    vals = np.array([f(b) for b in grid])
    for i in range(len(grid) - 1):
        if np.sign(vals[i]) != np.sign(vals[i + 1]) and vals[i] != 0.0:
            roots.append(scipy.optimize.brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15))
            if len(roots) == n_modes:
                break
    beta = np.array(roots)
    return beta**2 * np.sqrt(hb.EI / hb.rho)
