"""The third truth plant: an independent finite-element hub-beam in Exudyn (plant ``"fe"``).

Model (SI).  A free rigid hub (``ObjectRigidBody2D``: mass m_h, inertia I_h about its
centre, on x, y and rotation) carries a planar ANCF cable (``ObjectANCFCable2D``, nodes
``NodePoint2DSlope1`` with coordinates [x, y, x', y'] per node) of length L, mass per length
rho and bending stiffness EI, clamped at the hub rim: an ``ObjectJointGeneric`` between a
rigid marker on the hub at (r, 0) and a rigid marker on the first element at its root
constrains the root position (x, y) and the root tangent direction (rotation about z), so
position and slope of the first node follow the hub (the root's axial stretch is free).  The
undeformed structure lies on the hub's x axis with the hub centre at (-d, 0), d = m_b (r +
L/2) / M, so the system mass centre starts at the world origin exactly as the MuJoCo chain's
(:mod:`mjslew.model.mjcf`).

Axial stiffness (the ANCF cable is extensible; the paper's beam is not).  EA is chosen so
that the lowest axial mode of the clamped-free rod, (pi / 2) sqrt(EA / rho) / L, lies
:data:`AXIAL_OVER_BAND` = 10 times above the highest frequency of the band, the
``model.n_modes``-th continuum elastic frequency (:func:`axial_stiffness`; paper spacecraft:
EA = 3.9e7 N, first axial mode 338 Hz against 33.8 Hz).  The stretch under the slew's
centrifugal tension (~20 N) is then ~5e-7, negligible against the bending.  EA is not made
larger because ANCF coordinates are absolute: the Newton residual's round-off floor is
~eps EA (r + L) / h and grows with EA (:func:`newton_abs_tol`); at 100 x the band it reaches
~1e-5 N and the Newton iteration stalls on it.

Elements.  ``[fe] elements = 0`` (automatic) takes :func:`auto_elements`:
``max(8, 2 model.n_modes + 2)`` equal elements (16 for seven modes).  Measured ladder on the
paper spacecraft (relative frequency errors against the exact continuum,
:func:`mjslew.model.beam.exact_frequencies`, by :func:`frequency_errors`): at 16 elements
modes 1-4 are within 1.6e-4 and mode 7 within 1.7e-3 (8 elements: 2.2e-3 and 2.0e-2; 32:
9.6e-6 and 1.1e-4; Hermite cubics converge at 4th order), so the rule meets
:data:`FREQ_TOL` = 2e-3 on every modelled mode up to ``model.n_modes`` = 8 (measured 1.9e-3; at
9 and 10 modes the highest is 2.06e-3 and 2.2e-3: give ``fe.elements`` there); the 180 deg open-loop slew's tip at t_1 and
t_f changes by 0.3 % and 0.14 % from 16 to 24 elements (12 -> 16: 0.8 %, 0.5 %).

Integrator.  Exudyn's implicit generalised-alpha with spectral radius 1 (alpha_m = alpha_f =
1/2, beta = 1/4, gamma = 1/2: the trapezoidal rule, no numerical dissipation), fixed step =
the run's grid dt (the MuJoCo chain's timestep when MuJoCo flies too, else the FE accuracy
step :func:`auto_timestep`: :func:`mjslew.run._grid_step`), no
adaptive step.  Conventions matched to :mod:`mjslew.plants.mujoco`:

* A ``PreStepUserFunction`` runs once before every step k (Exudyn passes the step's end time
  t_k + dt; the state it sees is the state at t_k).  It records sample k // decim when k is
  a multiple of decim, measures y_k (the state at the start of step k) and calls the
  controller's Python ``step(t_k, y_k)`` (never a compiled callback).
* The commands are held over [t_k, t_k + dt) (zero-order hold): the loads are set once per
  step.  The trapezoidal rule averages the accelerations at both ends of a step, and the
  start-of-step acceleration it carries over was computed with the previous step's loads; so
  the pre-step hook also corrects that acceleration by P Delta F (P: the constrained inverse
  mass, Delta F: the change of the generalised load at the current state), which makes the
  impulse of step k exactly dt times the held load, as MuJoCo's semi-implicit Euler step.
* The maneuver feedforward on the hub torque is I_C times the step average of Omega0'
  (:func:`mjslew.plants.mujoco.feedforward`), zero at the last sample in closed loop.
* The last sample (t = n_steps dt) is measured after the last step, and in closed loop the
  controller is called once more for it (MuJoCo's final ``mj_step1``), so the recorded
  controls of every sample are the commands computed from that sample's measurement.

Loads.  Hub torque T3 + feedforward (``LoadTorqueVector`` on the hub), hub forces T1, T2
along the hub axes at the mass-centre point (``LoadForceVector``, body fixed, on a marker at
(d, 0) in the hub frame), and point torques T_e at the actuator stations
(``scenario.actuators.positions`` x L) on the beam (``LoadTorqueVector`` on rigid markers of
the elements, i.e. work-conjugate to the tangent angle).

Modal damping.  Exudyn's material damping is stiffness proportional only, so it is not used.
Instead, with the FE model linearised at the undeformed state (Exudyn's own mass, stiffness
and constraint Jacobian), the elastic modes Phi of the free structure are computed (the
axial and transverse coordinates decouple exactly there, so two eigenproblems) and mapped to
the beam coordinates relative to the hub frame, z = R^T (p - P) (node positions) and R^T r'
(slopes); C on z is the unique matrix with Z^T C Z = diag(c_j) (Z = the modes' z components
on the free coordinates), c_j = 2 zeta omega_j on every bending mode and 0 on the axial ones
(a linear damper on the hub-frame x coordinates would resist the beam's foreshortening at
large deflection; the axial modes sit 10 x above the band and are left undamped).  The
generalised damping force is -B(q)^T C B(q) v, with B = dz/dq the exact relative-velocity
map (zero for any rigid motion).  It enters Exudyn as the damping matrix of an
``ObjectGenericODE2`` on all nodes, updated before every step with B at the predicted
mid-step configuration: implicit (stable for every mode, however stiff) and, over a step,
free of damping on rigid rotation to second order in dt.  Free decay of modes 1-4 measures
zeta within 1 % (tests/plants/test_fe.py).

Measurements (:class:`mjslew.plants.layout.MeasurementLayout`): mass-centre point in the
commanded frame and its rate, hub angle and rate minus the command, and at each sensor
station the absolute tangent angle of the beam, hub angle + atan2 of the slope vector in the
hub frame, minus theta0, and its rate (r'_x r'_y' - r'_y r'_x') / |r'|^2 minus Omega0.
Tip deflection: the y coordinate of the tip in the hub frame (as MuJoCo's ``tip_pos_hub``).

Failures: a Newton step that does not converge, a non-finite state or a tip beyond 2 L raise
:class:`mjslew.errors.SimulationError` with the start time of the failing step (a state
found bad at the start of step k is reported at t_k).

Exudyn is imported lazily (never at ``import mjslew``); without it :func:`require_exudyn`
raises a one-line :class:`mjslew.errors.ScenarioError` naming ``pip install 'mjslew[fe]'``.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from mjslew.errors import ScenarioError, SimulationError
from mjslew.plants.layout import MeasurementLayout
from mjslew.trajectory import Trajectory

__all__ = ["FEHubBeam", "build", "simulate", "require_exudyn", "auto_elements", "axial_stiffness",
           "frequency_errors", "INSTALL_HINT", "AXIAL_OVER_BAND", "FREQ_TOL"]

INSTALL_HINT = "pip install 'mjslew[fe]'"
AXIAL_OVER_BAND = 10.0        # lowest axial frequency / highest band frequency (EA rule)
FREQ_TOL = 2e-3               # relative error of the modelled frequencies the automatic count meets
DIVERGED_TIP_OVER_L = 2.0     # |tip| beyond this many beam lengths: diverged (MuJoCo's rule)
NEWTON_REL_TOL = 1e-8        # Newton: relative tolerance of the implicit step's residual
NEWTON_FLOOR_FACTOR = 100.0   # absolute tolerance = this x the residual's round-off floor
NEWTON_MAX_IT = 25
PROGRESS_EVERY_S = 0.25       # simulated seconds between progress updates


def require_exudyn():
    """Import and return the ``exudyn`` module, or raise a one-line ScenarioError saying how
    to install it (``pip install 'mjslew[fe]'``)."""
    try:
        import exudyn
    except ImportError:
        raise ScenarioError(f"plant = 'fe': needs Exudyn, which is not installed ({INSTALL_HINT})") from None
    return exudyn


def resolved_elements(s) -> int:
    """The element count a run of scenario ``s`` uses [-]: ``fe.elements``, or :func:`auto_elements`."""
    return s.fe.elements or auto_elements(s.model.n_modes)


# accuracy, not stability, sets the FE step: the trapezoidal (generalised-alpha, rho_inf = 1)
# period error of a mode is (h w)^2 / 12, 0.08 % at h w = 0.1 for the highest modelled mode.
# (At h w = 0.2, 0.94 ms, the paper-fig6 closed loop stopped with a Newton failure at 0.018 s;
# at 0.5 and 0.26 ms its tip at t_1 / t_f agree to 1e-5 ft.)
FE_STEP_H_OMEGA = 0.1


def auto_timestep(omega_band: float) -> float:
    """Automatic FE step [s] of a run without MuJoCo: ``FE_STEP_H_OMEGA / omega_band``
    (omega_band [rad/s]: the highest modelled continuum mode), at most 5 ms, rounded down to
    3 significant digits (0.471 ms for the paper's 7 modes)."""
    import math
    dt = min(FE_STEP_H_OMEGA / omega_band, 0.005)
    e = math.floor(math.log10(dt))
    return math.floor(dt / 10 ** (e - 2)) * 10 ** (e - 2)


def auto_elements(n_modes: int) -> int:
    """Automatic element count [-]: ``max(8, 2 n_modes + 2)`` (16 for the paper's 7 modes)."""
    return max(8, 2 * int(n_modes) + 2)


def axial_stiffness(hb, omega_band: float) -> float:
    """EA [N] putting the clamped-free rod's first axial mode (pi/2) sqrt(EA/rho)/L at
    ``AXIAL_OVER_BAND`` x ``omega_band`` [rad/s] (the highest band frequency)."""
    omega_ax = AXIAL_OVER_BAND * omega_band
    return hb.rho * (2.0 * hb.L * omega_ax / math.pi) ** 2


@contextmanager
def _quiet(exu):
    """Exudyn's console output off while inside (its solvers print status lines)."""
    cfg = getattr(exu, "config", None)
    if cfg is not None and hasattr(cfg, "printToConsole"):
        prev = cfg.printToConsole
        cfg.printToConsole = False
        try:
            yield
        finally:
            cfg.printToConsole = prev
    else:                                         # older Exudyn
        exu.SetWriteToConsole(False)
        try:
            yield
        finally:
            exu.SetWriteToConsole(True)


def _rot(th):
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s], [s, c]])


_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _shape_d1(x, h):
    """d/dx of the four ANCF cable shape functions at local x in [0, h] (per metre)."""
    xi = x / h
    return np.array([(-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2,
                     (6 * xi - 6 * xi**2) / h, -2 * xi + 3 * xi**2])


def _locate(s, L, ne):
    """Element index and local coordinate [m] of arc length s [m] from the root."""
    h = L / ne
    e = min(int(s / h), ne - 1)
    return e, s - e * h


@dataclass
class FEHubBeam:
    """A built Exudyn hub-beam and what the driver needs about it (SI).

    ``omega`` (rad/s) and ``Phi`` (global ODE2 coordinates, mass-normalised) are the elastic
    modes of the linearised free structure; ``M``, ``K``, ``G`` Exudyn's mass, stiffness and
    clamp-constraint Jacobian at the undeformed state.
    """
    exu: object
    SC: object
    mbs: object
    hb: object
    elements: int
    EA: float
    zeta: float
    d: float
    nodes: list
    hub_node: int
    n: int                        # ODE2 coordinates
    q_ref: np.ndarray             # reference coordinates (absolute = q_ref + q)
    loads: dict                   # name -> load index
    damper: object                # ObjectGenericODE2 index or None (zeta = 0)
    act_s: np.ndarray             # actuator stations [m]
    sen_s: np.ndarray             # sensor stations [m]
    omega: np.ndarray = None
    Phi: np.ndarray = None
    M: np.ndarray = None
    K: np.ndarray = None
    G: np.ndarray = None
    C_z: np.ndarray = None        # damping on relative beam coordinates
    P0: np.ndarray = None         # constrained inverse mass at the reference
    info: dict = field(default_factory=dict)

    @property
    def L(self) -> float:
        """Beam length [m]."""
        return self.hb.L

    def node_index(self) -> np.ndarray:
        """(n_nodes, 4) global ODE2 indices of [x, y, x', y'] of every beam node, root first."""
        return np.array([[4 * j + 3 + i for i in range(4)] for j in range(len(self.nodes))])


def _element_rows(model: FEHubBeam, stations):
    """Per station: (8,) global indices of its element's coordinates and (4,) S'(x) weights."""
    ne, L = model.elements, model.L
    h = L / ne
    idx = np.zeros((len(stations), 8), dtype=np.int64)
    w = np.zeros((len(stations), 4))
    for i, s in enumerate(stations):
        e, x = _locate(float(s), L, ne)
        idx[i] = np.arange(3 + 4 * e, 3 + 4 * e + 8)
        w[i] = _shape_d1(x, h)
    return idx, w


def build(s, elements: int = 0, *, chain_hb=None) -> FEHubBeam:
    """Build the Exudyn model of scenario ``s`` (see the module docstring).

    Parameters
    ----------
    s : mjslew.scenario.Scenario
        Hub, beam (length [m], rho [kg/m], EI [N m^2], zeta [-]), device positions (y/L).
    elements : int
        Number of equal ANCF elements; 0 takes ``s.fe.elements`` and, if that is 0 too,
        :func:`auto_elements`.
    chain_hb : mjslew.model.beam.HubBeam, optional
        The structure to build (default: the scenario's own, ``HubBeam.from_scenario``).

    Returns
    -------
    FEHubBeam
    """
    exu = require_exudyn()
    from exudyn import itemInterface as ii
    from mjslew.model.beam import HubBeam, modes as continuum_modes
    hb = chain_hb if chain_hb is not None else HubBeam.from_scenario(s)
    ne = int(elements) or int(getattr(getattr(s, "fe", None), "elements", 0) or 0) or auto_elements(s.model.n_modes)
    omega_band = float(continuum_modes(hb, s.model.n_modes, s.model.n_elements).omega[-1])
    EA = axial_stiffness(hb, omega_band)
    d = hb.d
    h = hb.L / ne
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    nH = mbs.AddNode(ii.NodeRigidBody2D(referenceCoordinates=[-d, 0.0, 0.0]))
    oH = mbs.AddObject(ii.ObjectRigidBody2D(mass=hb.m_h, inertia=hb.I_h, nodeNumber=nH))
    x0 = -d + hb.r
    nodes = [mbs.AddNode(ii.NodePoint2DSlope1(referenceCoordinates=[x0 + j * h, 0.0, 1.0, 0.0]))
             for j in range(ne + 1)]
    els = [mbs.AddObject(ii.ObjectANCFCable2D(length=h, massPerLength=hb.rho, bendingStiffness=hb.EI,
                                              axialStiffness=EA, nodeNumbers=[nodes[j], nodes[j + 1]]))
           for j in range(ne)]
    mRim = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=oH, localPosition=[hb.r, 0.0, 0.0]))
    mRoot = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=els[0], localPosition=[0.0, 0.0, 0.0]))
    mbs.AddObject(ii.ObjectJointGeneric(markerNumbers=[mRim, mRoot], constrainedAxes=[1, 1, 0, 0, 0, 1]))
    mHub = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=oH, localPosition=[0.0, 0.0, 0.0]))
    mCm = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=oH, localPosition=[d, 0.0, 0.0]))
    loads = {"T3": mbs.AddLoad(ii.LoadTorqueVector(markerNumber=mHub, loadVector=[0.0, 0.0, 0.0])),
             "T12": mbs.AddLoad(ii.LoadForceVector(markerNumber=mCm, loadVector=[0.0, 0.0, 0.0], bodyFixed=True))}
    act_s = np.asarray(s.actuators.positions, dtype=float) * hb.L
    sen_s = np.asarray(s.sensors.positions, dtype=float) * hb.L
    te = []
    for sa in act_s:
        e, x = _locate(float(sa), hb.L, ne)
        m = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=els[e], localPosition=[x, 0.0, 0.0]))
        te.append(mbs.AddLoad(ii.LoadTorqueVector(markerNumber=m, loadVector=[0.0, 0.0, 0.0])))
    loads["Te"] = te
    n = 3 + 4 * (ne + 1)
    damper = None
    zeta = float(s.beam.zeta)
    if zeta > 0:
        damper = mbs.AddObject(ii.ObjectGenericODE2(nodeNumbers=[nH] + nodes, dampingMatrix=np.zeros((n, n))))
    mbs.Assemble()
    if mbs.systemData.ODE2Size() != n or mbs.GetNodeODE2Index(nH) != 0 or \
            any(mbs.GetNodeODE2Index(nd) != 3 + 4 * j for j, nd in enumerate(nodes)):
        raise RuntimeError("fe: unexpected Exudyn coordinate layout")
    q_ref = np.concatenate([[-d, 0.0, 0.0]] + [[x0 + j * h, 0.0, 1.0, 0.0] for j in range(ne + 1)])
    model = FEHubBeam(exu=exu, SC=SC, mbs=mbs, hb=hb, elements=ne, EA=EA, zeta=zeta, d=d, nodes=nodes,
                      hub_node=nH, n=n, q_ref=q_ref, loads=loads, damper=damper, act_s=act_s, sen_s=sen_s)
    _linearise(model)
    return model


def _linearise(model: FEHubBeam) -> None:
    """Exudyn's M, K and clamp Jacobian at the undeformed state; elastic modes; the damping
    matrix on relative coordinates; the constrained inverse mass P0."""
    import scipy.linalg
    exu, mbs, n = model.exu, model.mbs, model.n
    ss = exu.SimulationSettings()
    st = exu.MainSolverStatic()
    with _quiet(exu):
        st.InitializeSolver(mbs, ss)
        st.ComputeMassMatrix(mbs)
        M = np.array(st.GetSystemMassMatrix())
        st.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0)
        st.ComputeJacobianAE(mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0,
                             velocityLevel=False)
        Jac = np.array(st.GetSystemJacobian())
        st.FinalizeSolver(mbs, ss)
    K = Jac[:n, :n]
    K = 0.5 * (K + K.T)
    G = Jac[n:, :n]
    G = G[np.linalg.norm(G, axis=1) > 1e-12]                 # the 3 clamp rows (x, y, rotation)
    if G.shape[0] != 3:
        raise RuntimeError(f"fe: expected 3 clamp constraints, found {G.shape[0]}")
    # At the straight, unstressed reference the axial coordinates (hub x, node x and x')
    # decouple exactly from the transverse ones (hub y, rotation, node y and y'): two
    # eigenproblems, so the stiff axial modes cannot pollute the low bending ones.
    idx = model.node_index()
    ax = np.concatenate([[0], idx[:, 0], idx[:, 2]])
    tr = np.concatenate([[1, 2], idx[:, 1], idx[:, 3]])
    coupling = max(np.abs(M[np.ix_(ax, tr)]).max(), np.abs(K[np.ix_(ax, tr)]).max() / np.abs(K).max())
    mixed = (np.abs(G[:, ax]).sum(axis=1) > 0) & (np.abs(G[:, tr]).sum(axis=1) > 0)
    if coupling > 1e-9 or mixed.any():
        raise RuntimeError("fe: axial and transverse coordinates do not decouple at the reference")
    lams, vecs = [], []
    for sub, n_rigid in ((ax, 1), (tr, 2)):
        rows = np.abs(G[:, sub]).sum(axis=1) > 0
        Nsp = scipy.linalg.null_space(G[np.ix_(rows, sub)])
        lam, V = scipy.linalg.eigh(Nsp.T @ K[np.ix_(sub, sub)] @ Nsp, Nsp.T @ M[np.ix_(sub, sub)] @ Nsp)
        order = np.argsort(lam)
        for j in order[n_rigid:]:
            full = np.zeros(n)
            full[sub] = Nsp @ V[:, j]
            lams.append(lam[j])
            vecs.append(full)
    order = np.argsort(lams)
    omega = np.sqrt(np.maximum(np.asarray(lams)[order], 0.0))
    Phi = np.column_stack(vecs)[:, order]
    Phi /= np.sqrt(np.einsum("ij,ik,kj->j", Phi, M, Phi))
    model.info["axial"] = np.abs(Phi[ax]).sum(axis=0) > np.abs(Phi[tr]).sum(axis=0)
    Phi *= np.where(Phi[idx[-1, 1]] < 0, -1.0, 1.0)           # sign: tip y > 0 (axial: tip x)
    Phi *= np.where((Phi[idx[-1, 1]] == 0) & (Phi[idx[-1, 0]] < 0), -1.0, 1.0)
    model.M, model.K, model.G, model.omega, model.Phi = M, K, G, omega, Phi
    # relative coordinates z (hub frame, linearised at the reference): B0 = dz/dq
    B0 = _Kinematics(model).relative_map(model.q_ref)
    Z = B0 @ Phi
    fixed = np.array([0, 1, 3])                              # root x, y and slope y: clamped
    free = np.setdiff1d(np.arange(Z.shape[0]), fixed)
    if np.abs(Z[fixed]).max() > 1e-8 * max(1.0, np.abs(Z).max()):
        raise RuntimeError("fe: the clamp does not fix the root in the hub frame")
    Zf = Z[free]
    Zinv = np.linalg.inv(Zf)
    # bending modes only: the axial ones (coordinates x in the hub frame) carry the beam's
    # foreshortening at large deflection, which a linear damper on z must not resist
    c_modal = np.where(model.info["axial"], 0.0, 2.0 * model.zeta * omega)
    Cf = Zinv.T @ np.diag(c_modal) @ Zinv
    C = np.zeros((Z.shape[0], Z.shape[0]))
    C[np.ix_(free, free)] = 0.5 * (Cf + Cf.T)
    model.C_z = C
    Minv = np.linalg.inv(M)
    S = G @ Minv @ G.T
    model.P0 = Minv - Minv @ G.T @ np.linalg.solve(S, G @ Minv)


class _Kinematics:
    """Vectorised per-step formulas (relative map, loads, measurements) on absolute coordinates."""

    def __init__(self, model: FEHubBeam):
        self.m = model
        self.idx = model.node_index()
        nn = len(model.nodes)
        self.nn = nn
        self.pos = self.idx[:, :2].ravel()
        self.sl = self.idx[:, 2:].ravel()
        self.sen_idx, self.sen_w = _element_rows(model, model.sen_s)
        self.act_idx, self.act_w = _element_rows(model, model.act_s)
        # rotation on every 2-vector: hub xy, then each node's position and slope
        self.pairs = np.concatenate([[[0, 1]], self.idx.reshape(-1, 2)])
        self.px, self.py = self.pairs[:, 0].copy(), self.pairs[:, 1].copy()
        # the transverse relative coordinates the damping acts on: y of every node position
        # and slope in the hub frame, the clamped root's excepted (z rows 4j + 1, 4j + 3, j >= 1)
        idx = self.idx
        self.t_rows = np.sort(np.concatenate([4 * np.arange(1, nn) + 1, 4 * np.arange(1, nn) + 3]))
        n, nt = model.n, 2 * (nn - 1)
        rp = 2 * np.arange(nn - 1)                          # B_t rows: position y, slope y of node j
        rs = rp + 1
        j = np.arange(1, nn)
        self.bt_pos_flat = np.concatenate([rp * n + 0, rp * n + 1, rp * n + 2, rp * n + idx[j, 0], rp * n + idx[j, 1]])
        self.bt_sl_flat = np.concatenate([rs * n + 2, rs * n + idx[j, 2], rs * n + idx[j, 3]])
        self.bt = np.zeros((nt, n))
        self.j = j
        if model.C_z is not None:
            self.C_t = np.ascontiguousarray(model.C_z[np.ix_(self.t_rows, self.t_rows)])
            self.Kxx = np.kron(self.C_t, np.array([[1.0, 0.0], [0.0, 0.0]]))
            self.Kyy = np.kron(self.C_t, np.array([[0.0, 0.0], [0.0, 1.0]]))
            self.Kxy = np.kron(self.C_t, np.array([[0.0, 1.0], [1.0, 0.0]]))
            self.H = np.zeros((nt, 3))
            self.D = np.zeros((n, n))
            if idx[1, 0] != 7 or idx[-1, 3] != n - 1:
                raise RuntimeError("fe: unexpected node coordinate layout")
            rest = np.setdiff1d(np.arange(model.C_z.shape[0]), self.t_rows)
            if np.abs(model.C_z[rest]).max(initial=0.0) > 1e-12 * max(np.abs(model.C_z).max(), 1e-300):
                raise RuntimeError("fe: the modal damping reaches axial coordinates")

    def transverse_map(self, qa):
        """B_t (2 (n_nodes - 1), n): rates of the transverse relative coordinates, z_t' = B_t v,
        at absolute coordinates qa: y of R^T (p_j' - P' - Omega J (p_j - P)) and of
        R^T (r_j'' - Omega J r_j') for the non-root nodes (exact; zero for rigid motion)."""
        th = qa[2]
        c, s = math.cos(th), math.sin(th)
        j, idx = self.j, self.idx
        px, py = qa[idx[j, 0]] - qa[0], qa[idx[j, 1]] - qa[1]
        sx, sy = qa[idx[j, 2]], qa[idx[j, 3]]
        k = len(j)
        bt = self.bt
        bt.flat[self.bt_pos_flat] = np.concatenate([np.full(k, s), np.full(k, -c), -(c * px + s * py),
                                                    np.full(k, -s), np.full(k, c)])
        bt.flat[self.bt_sl_flat] = np.concatenate([-(c * sx + s * sy), np.full(k, -s), np.full(k, c)])
        return bt

    def damping(self, qa):
        """D (n, n) = B_t^T C_t B_t [N s/m, N m s]: the generalised damping matrix at qa.

        B_t = [H | N]: H (hub x, y, rotation) from :meth:`transverse_map`'s first columns and N,
        whose row of node pair (x, y) is (-sin th, cos th); so the node block is
        C_t (x) u u^T with u = (-sin th, cos th) (Kronecker), formed from three fixed
        Kronecker factors instead of a dense triple product.
        """
        th = qa[2]
        c, s = math.cos(th), math.sin(th)
        j, idx = self.j, self.idx
        px, py = qa[idx[j, 0]] - qa[0], qa[idx[j, 1]] - qa[1]
        H = self.H
        H[0::2, 0], H[0::2, 1] = s, -c
        H[0::2, 2] = -(c * px + s * py)
        H[1::2, 2] = -(c * qa[idx[j, 2]] + s * qa[idx[j, 3]])
        D = self.D
        HC = H.T @ self.C_t                                     # (3, nt)
        D[:3, :3] = HC @ H
        cross = np.empty((3, 2 * HC.shape[1]))
        cross[:, 0::2], cross[:, 1::2] = -s * HC, c * HC
        D[:3, 7:] = cross
        D[7:, :3] = cross.T
        D[7:, 7:] = (s * s) * self.Kxx + (c * c) * self.Kyy - (s * c) * self.Kxy
        return D

    def relative_map(self, qa):
        """B = dz/dq (4 n_nodes, n) at absolute coordinates qa: rates of every node's position
        and slope relative to the hub frame, R^T (p_j' - P' - Omega J (p_j - P)) and
        R^T (r_j'' - Omega J r_j'), rows [x, y, x', y'] per node (zero for rigid motion)."""
        m, nn, idx = self.m, self.nn, self.idx
        th = qa[2]
        c, s = math.cos(th), math.sin(th)
        RT = np.array([[c, s], [-s, c]])
        B = np.zeros((4 * nn, m.n))
        for j in range(nn):
            p = qa[idx[j, :2]] - qa[:2]
            sl = qa[idx[j, 2:]]
            r0 = 4 * j
            B[r0:r0 + 2, 0:2] = -RT
            B[r0:r0 + 2, 2] = -RT @ (_J @ p)
            B[r0:r0 + 2, idx[j, 0]:idx[j, 0] + 2] = RT
            B[r0 + 2:r0 + 4, 2] = -RT @ (_J @ sl)
            B[r0 + 2:r0 + 4, idx[j, 2]:idx[j, 2] + 2] = RT
        return B

    def rotate(self, th, vec, inverse=False):
        """Rotate every 2-vector of a global coordinate vector (hub x, y; each node's position
        and slope) by th (or -th) [rad]; the hub angle is unchanged."""
        c, s = math.cos(th), math.sin(th)
        if inverse:
            s = -s
        out = vec.copy()
        out[0], out[1] = c * vec[0] - s * vec[1], s * vec[0] + c * vec[1]
        V = vec[3:].reshape(-1, 2)
        out[3:] = (V @ np.array([[c, s], [-s, c]])).ravel()
        return out

    def slopes(self, qa, va, which="sen"):
        """Slope r' (k, 2) and its rate (k, 2) at the sensor or actuator stations."""
        idx, w = (self.sen_idx, self.sen_w) if which == "sen" else (self.act_idx, self.act_w)
        Q = qa[idx].reshape(-1, 4, 2)
        V = va[idx].reshape(-1, 4, 2)
        return np.einsum("ka,kai->ki", w, Q), np.einsum("ka,kai->ki", w, V)

    def load_matrix(self, qa):
        """Bu (n, 3 + p): generalised forces of unit [T1, T2, T3, T_e...] at absolute qa."""
        m = self.m
        th = qa[2]
        c, s = math.cos(th), math.sin(th)
        p = len(m.act_s)
        Bu = np.zeros((m.n, 3 + p))
        Bu[0, 0], Bu[1, 0] = c, s                  # T1 along the hub x axis at the cm point
        Bu[0, 1], Bu[1, 1], Bu[2, 1] = -s, c, m.d  # T2 along the hub y axis: moment d T2
        Bu[2, 2] = 1.0
        if p:
            r1, _ = self.slopes(qa, qa, "act")
            n2 = (r1 ** 2).sum(axis=1)
            for i in range(p):
                wi = self.act_w[i]
                gx = -r1[i, 1] / n2[i] * wi        # torque work on the tangent angle
                gy = r1[i, 0] / n2[i] * wi
                Bu[self.act_idx[i, 0::2], 3 + i] += gx
                Bu[self.act_idx[i, 1::2], 3 + i] += gy
        return Bu

    def load_increment(self, qa, du):
        """Generalised force [N, N m] of the command change du = [T1, T2, T3, T_e...] at qa
        (= load_matrix(qa) @ du, without forming the matrix)."""
        m = self.m
        th = qa[2]
        c, s = math.cos(th), math.sin(th)
        F = np.zeros(m.n)
        F[0] = c * du[0] - s * du[1]
        F[1] = s * du[0] + c * du[1]
        F[2] = m.d * du[1] + du[2]
        if len(m.act_s):
            r1, _ = self.slopes(qa, qa, "act")
            g = du[3:] / (r1 ** 2).sum(axis=1)
            np.add.at(F, self.act_idx[:, 0::2], (-r1[:, 1] * g)[:, None] * self.act_w)
            np.add.at(F, self.act_idx[:, 1::2], (r1[:, 0] * g)[:, None] * self.act_w)
        return F


def simulate(model: FEHubBeam, man, grid, *, controller=None, scenario: str = "", I_C: float = 0.0,
             progress=None, initial=None, keep_state: bool = False) -> Trajectory:
    """Fly the FE plant on ``grid`` under the maneuver's feedforward and, optionally, a controller.

    Parameters
    ----------
    model : FEHubBeam
        From :func:`build` (a model flies once: build a new one per flight).
    man : Maneuver or None
        The commanded slew (angle [rad], rate [rad/s] of t [s]); None: no command (theta0 = 0,
        no feedforward), e.g. for a free decay.
    grid : mjslew.plants.common.TimeGrid
        Step dt [s], number of steps, samples every ``decim`` steps.
    controller : Controller, optional
        Its Python ``step(t, y)`` is called once per step (module docstring).
    scenario : str
        Name stored in the trajectory.
    I_C : float
        Inertia about the mass centre [kg m^2] for the feedforward I_C Omega0'.
    progress : Progress, optional
        ``update(t)`` every ~0.25 s simulated.
    initial : tuple of arrays, optional
        (q0, v0): initial ODE2 displacements from the reference [m, -, rad] and velocities.
    keep_state : bool
        Also record every beam node's position in the hub frame, ``Trajectory.state``
        (samples, nodes, 2): distance along the hub axis from the hub centre [m] and lateral
        deflection [m] (what ``mjslew render`` draws).

    Returns
    -------
    Trajectory
        ``plant = "fe"``; ``meta`` has dt, steps, wall_s, steps_per_s, elements, EA, step.
    """
    from mjslew.plants.mujoco import feedforward
    exu, mbs = model.exu, model.mbs
    sd = mbs.systemData
    CT = exu.ConfigurationType
    dt, N, decim = grid.dt, grid.n_steps, grid.decim
    ns = grid.n_samples
    L = model.L
    kin = _Kinematics(model)
    lay = MeasurementLayout(len(model.sen_s))
    p = len(model.act_s)
    t_steps = np.arange(N + 1) * dt
    if man is not None:
        theta0 = np.asarray(man.angle(t_steps), dtype=float)
        omega0 = np.asarray(man.rate(t_steps), dtype=float)
        ff = feedforward(man, I_C, N + 1, dt)
    else:
        theta0 = omega0 = ff = np.zeros(N + 1)
    if controller is not None:
        ff = ff.copy()
        ff[-1] = 0.0
        controller.reset()
    # recorded samples
    hub = np.full((ns, 3), np.nan)
    hub_rate = np.full((ns, 3), np.nan)
    v_hub = np.full((ns, 3), np.nan)
    tip = np.full(ns, np.nan)
    tip_angle = np.full(ns, np.nan)
    sensors = np.full((ns, len(model.sen_s), 2), np.nan)
    controls = np.full((ns, 3 + p), np.nan)
    tip_est, f_est = [], []
    nodes_hub = np.full((ns, len(kin.idx), 2), np.nan) if keep_state else None
    has_est = controller is not None and callable(getattr(controller, "estimates", None))
    d = model.d
    st = {"u_prev": np.zeros(3 + p), "D_prev": None, "fail": None, "k": -1, "exc": None,
          "next_progress": PROGRESS_EVERY_S, "py_s": 0.0}
    tip_node = kin.idx[-1]

    def observe(k, qa, va):
        """Measurement y at step k, plus the recorded quantities."""
        th, W = qa[2], va[2]
        c, s = math.cos(th), math.sin(th)
        P, V = qa[:2], va[:2]
        cm = P + d * np.array([c, s])
        cmv = V + W * d * np.array([-s, c])
        c0, s0 = math.cos(theta0[k]), math.sin(theta0[k])
        dx, dy = c0 * cm[0] + s0 * cm[1], -s0 * cm[0] + c0 * cm[1]
        y = np.empty(lay.size)
        y[0], y[1], y[2] = dx, dy, th - theta0[k]
        y[3] = c0 * cmv[0] + s0 * cmv[1] + omega0[k] * dy
        y[4] = -s0 * cmv[0] + c0 * cmv[1] - omega0[k] * dx
        y[5] = W - omega0[k]
        r1, r1d = kin.slopes(qa, va, "sen")
        lx, ly = c * r1[:, 0] + s * r1[:, 1], -s * r1[:, 0] + c * r1[:, 1]
        ang = th + np.arctan2(ly, lx)
        rate = (r1[:, 0] * r1d[:, 1] - r1[:, 1] * r1d[:, 0]) / (r1 ** 2).sum(axis=1)
        y[lay.sen_ang] = ang - theta0[k]
        y[lay.sen_rate] = rate - omega0[k]
        pt = qa[tip_node[:2]] - P
        st_ = qa[tip_node[2:]]
        tipy = -s * pt[0] + c * pt[1]
        tipa = th + math.atan2(-s * st_[0] + c * st_[1], c * st_[0] + s * st_[1])
        return y, (P, th, V, W, dx, dy, tipy, tipa, ang, rate)

    def record(r, k, obs, u):
        P, th, V, W, dx, dy, tipy, tipa, ang, rate = obs
        hub[r] = (P[0], P[1], th)
        hub_rate[r] = (V[0], V[1], W)
        v_hub[r] = (dx, dy, th - theta0[k])
        tip[r], tip_angle[r] = tipy, tipa
        sensors[r, :, 0], sensors[r, :, 1] = ang, rate
        controls[r] = u
        if has_est:
            e = controller.estimates()
            if "tip_est" in e:
                tip_est.append(float(e["tip_est"]))
            if "f_est" in e:
                f_est.append(np.asarray(e["f_est"], dtype=float))

    def command(k, y):
        u = np.zeros(3 + p)
        if controller is not None:
            u[:] = np.asarray(controller.step(k * dt, y), dtype=float)
        u[2] += ff[k]
        return u

    def check(k, qa, va, tipy):
        if not (np.isfinite(qa).all() and np.isfinite(va).all()):
            raise SimulationError("FE (Exudyn): non-finite state", k * dt)
        if not abs(tipy) <= DIVERGED_TIP_OVER_L * L:
            raise SimulationError("FE (Exudyn): diverged (|tip| > 2 L)", k * dt)

    def sample(k):
        """The state at t_k: measured, checked, the command u_k formed and sample k recorded."""
        qa = model.q_ref + np.asarray(sd.GetODE2Coordinates())
        va = np.asarray(sd.GetODE2Coordinates_t())
        y, obs = observe(k, qa, va)
        check(k, qa, va, obs[6])
        u = command(k, y)
        if k % decim == 0:
            record(k // decim, k, obs, u)
            if nodes_hub is not None:                   # node positions in the hub frame
                th = qa[2]
                c, s_ = math.cos(th), math.sin(th)
                rel = qa[kin.idx[:, :2]] - qa[:2]
                nodes_hub[k // decim, :, 0] = c * rel[:, 0] + s_ * rel[:, 1]
                nodes_hub[k // decim, :, 1] = -s_ * rel[:, 0] + c * rel[:, 1]
        return qa, va, u

    def pre_step(mbs_, t):
        t_in = time.perf_counter()
        try:
            k = int(round(t / dt)) - 1
            st["k"] = k
            qa, va, u = sample(k)
            mbs_.SetLoadParameter(model.loads["T3"], "loadVector", [0.0, 0.0, float(u[2])])
            mbs_.SetLoadParameter(model.loads["T12"], "loadVector", [float(u[0]), float(u[1]), 0.0])
            for i, li in enumerate(model.loads["Te"]):
                mbs_.SetLoadParameter(li, "loadVector", [0.0, 0.0, float(u[3 + i])])
            dF = kin.load_increment(qa, u - st["u_prev"])
            st["u_prev"] = u
            if model.damper is not None:
                D = kin.damping(qa + 0.5 * dt * va)                     # predicted mid-step
                mbs_.SetObjectParameter(model.damper, "dampingMatrix", D)
                if st["D_prev"] is not None:
                    dF -= (D - st["D_prev"]) @ va
                else:
                    dF -= D @ va
                st["D_prev"] = D
            # zero-order hold: the carried start-of-step acceleration with this step's loads
            th = qa[2]
            da = kin.rotate(th, model.P0 @ kin.rotate(th, dF, inverse=True))
            a = np.asarray(sd.GetODE2Coordinates_tt()) + da
            sd.SetODE2Coordinates_tt(a, configuration=CT.StartOfStep)
            sd.SetODE2Coordinates_tt(a, configuration=CT.Current)
            if progress is not None and k * dt >= st["next_progress"]:
                progress.update(k * dt)
                st["next_progress"] += PROGRESS_EVERY_S
            st["py_s"] += time.perf_counter() - t_in
            return True
        except SimulationError as e:
            st["fail"] = e
            return False
        except Exception as e:  # noqa: BLE001 - re-raised after the solver returns
            st["exc"] = e
            return False

    mbs.SetPreStepUserFunction(pre_step)
    if initial is not None:
        q0, v0 = initial
        sd.SetODE2Coordinates(np.asarray(q0, dtype=float), configuration=CT.Initial)
        sd.SetODE2Coordinates_t(np.asarray(v0, dtype=float), configuration=CT.Initial)
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps = N
    ti.endTime = N * dt
    ti.adaptiveStep = False
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = 1.0
    ti.generalizedAlpha.useNewmark = False
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.relativeTolerance = NEWTON_REL_TOL
    ti.newton.absoluteTolerance = newton_abs_tol(model)
    ti.newton.maxIterations = NEWTON_MAX_IT
    ss.solution.file.write = False
    ss.show.statistics = False
    ss.show.computationTime = False
    solver = exu.MainSolverImplicitSecondOrder()
    wall = time.perf_counter()
    with _quiet(exu):
        ok = solver.SolveSystem(mbs, ss)
    wall = time.perf_counter() - wall
    it = solver.it
    newton = {"newton_steps": int(it.newtonStepsCount), "jacobians": int(it.newtonJacobiCount)}
    if st["exc"] is not None:
        raise st["exc"]
    if st["fail"] is not None:
        raise st["fail"]
    if not ok or st["k"] != N - 1:
        t_fail = max(st["k"], 0) * dt
        raise SimulationError("FE (Exudyn): Newton did not converge", t_fail)
    sample(N)
    if progress is not None:
        progress.update(N * dt)
    meta = {"dt": dt, "steps": N, "wall_s": wall, "steps_per_s": N / wall if wall > 0 else float("nan"),
            "elements": model.elements, "EA": model.EA, "step": dt,
            "integrator": "generalized-alpha, spectral radius 1", "zeta": model.zeta,
            "closed_loop": controller is not None, "python_s": st["py_s"], **newton}
    kw = {}
    if has_est and len(tip_est) == ns:
        kw["tip_est"] = np.array(tip_est)
    if has_est and len(f_est) == ns:
        kw["f_est"] = np.array(f_est)
    if nodes_hub is not None:
        kw["state"] = nodes_hub
    return Trajectory(plant="fe", scenario=scenario, t=grid.t, hub=hub, hub_rate=hub_rate, v_hub=v_hub,
                      tip=tip, tip_angle=tip_angle, sensors=sensors, controls=controls,
                      theta0=theta0[::decim][:ns], meta=meta, **kw)


def newton_abs_tol(model: FEHubBeam) -> float:
    """Absolute Newton tolerance [N]: NEWTON_FLOOR_FACTOR x the round-off floor of the residual.

    ANCF coordinates are absolute positions (|x| up to r + L + d), so the axial force of an
    element, EA (|r'| - 1), carries round-off ~ eps EA (r + L + d) / h [N]; no Newton
    iteration gets below that (measured floors: 1e-7 .. 6e-6 N on the paper spacecraft
    for EA from 5 to 50 x the band rule).  A residual force of this size changes a node's
    acceleration by ~1e-4 m/s^2 for one step, i.e. ~1e-11 m per step.
    """
    h = model.L / model.elements
    reach = model.hb.r + model.L + model.d
    return NEWTON_FLOOR_FACTOR * np.finfo(float).eps * model.EA * reach / h


def frequency_errors(s, elements: int, n_modes: int | None = None) -> np.ndarray:
    """Relative errors [-] of the FE model's first ``n_modes`` elastic (bending) frequencies
    against the exact continuum ones (:func:`mjslew.model.beam.exact_frequencies`)."""
    from mjslew.model.beam import HubBeam, exact_frequencies
    n_modes = int(n_modes or s.model.n_modes)
    m = build(s, elements)
    ex = exact_frequencies(HubBeam.from_scenario(s), n_modes)
    return m.omega[:n_modes] / ex - 1.0
