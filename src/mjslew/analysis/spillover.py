"""Spillover diagnostics of one run on the truth plant: residual-mode energy, spillover
indices and the predicted stability of the sampled closed loop (issue 10).

Everything is taken from the MuJoCo chain itself (:mod:`mjslew.model.mjcf`), never from the
quasimodal model the compensator was designed on:

* **Modes.** The chain's mass-normalised elastic modes Phi (nv x n, MuJoCo dof order), from
  MuJoCo's mass matrix and the hinge stiffnesses with the three rigid dofs condensed
  (zero linear and angular momentum) by :func:`mjslew.model.mjcf.elastic_eig`.  *Modeled*
  modes are the first N: N = ``compensator.n_modeled`` for the paper's compensator (the
  order of the model it was designed on), else ``model.n_modes`` (the linear plant's
  order).  *Residual* modes are the chain's modes N+1..links: exactly what the linear
  plant lacks, so residual energy is what the plants' disagreement is made of.
* **Residual energy.** The beam's hinge angles q_b (relative to the hub: the elastic state
  in the hub frame) and rates, projected as eta = Phi_b^-1 q_b (Phi_b: the hinge rows of
  Phi, square and invertible); modal energy E_i = 1/2 (eta_i'^2 + omega_i^2 eta_i^2) [J].
  Summed over all modes this is 1/2 q_b'^T M_c q_b' + 1/2 q_b^T K_b q_b, M_c the mass matrix
  condensed on the hinges: the elastic energy of the free chain at zero momentum.
* **Spillover indices.** B: generalized-force columns of the beam actuators (MuJoCo's own
  actuator moments); C: the beam-angle sensors' rows (from the fixed tendons' coefficients),
  hub-relative as the observer uses them (eq. 3g).  Control spillover
  ||Phi_R^T B||_F / ||Phi_M^T B||_F, observation spillover ||C Phi_R||_F / ||C Phi_M||_F
  (Frobenius norms: every mode-actuator and sensor-mode pair counts, independent of the
  order of actuators, sensors and modes within each set).  Also the residual flexibility
  ||C Phi_R W_R^-2 Phi_R^T B|| / ||C Phi_M W_M^-2 Phi_M^T B|| (W = diag(omega)): the static
  sensor-to-actuator flexibility of the residual modes relative to the modeled ones, which
  converges as the chain is refined (the plain indices grow with the link count, since a
  point torque excites high modes as much as low ones).
* **Predicted stability.** The physics step of the truth plant linearised by
  ``mujoco.mjd_transitionFD`` (control callback detached), delta x_{k+1} = A delta x_k +
  B delta u_k, the measurement y_k = C_y delta x_k (sensor Jacobian of the same call composed
  with the exact, affine :func:`mjslew.plants.kernels.measure_into`), and the compensator's
  step at frozen time as the linear maps  z_k = F z_{k-1} + G y_k,  u_k = H z_{k-1} + J y_k
  (z = [eta_hat, y_m of the previous step, u_e of the previous step], probed exactly with
  unit vectors through the compiled step).  Closed loop
      [x_{k+1}]   [A + B J C_y   B H] [x_k    ]
      [z_k    ] = [  G C_y        F ] [z_{k-1}]
  and its spectral radius.  After t_f both parts are time invariant (rest at theta_f, the
  compensator's constant gains), so ``spectral_radius_post`` is exact for small motions.
  At t_1 (and t_0+) the frozen-time plant is linearised about the *rigid* commanded motion
  (beam straight, hub at theta0(t) turning at Omega0(t) about the mass centre, the slew's
  feedforward torque applied), and expressed in the commanded (rotating) frame — the frame
  of the measurement — so that the frozen map does not depend on theta0; the beam's
  quasi-static deflection at t_1 is not part of the linearisation point (as in the
  quasimodal model, eqs. 3, which linearises about the rigid motion).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from mjslew.model import mjcf

__all__ = ["SpilloverModes", "spillover_modes", "modeled_order", "modal_coordinates", "modal_energy",
           "energy_fractions", "qvel_from_qpos", "actuator_columns", "sensor_rows", "spillover_index",
           "observation_index", "residual_flexibility", "rigid_nominal", "linearise_truth",
           "measurement_jacobian", "rotating_frame", "truth_maps", "compensator_maps", "closed_loop_matrix",
           "predicted_stability", "stability", "diagnostics", "scenario_diagnostics", "ROW_KEYS"]

# the row keys of diagnostics(), always all present (NaN where not applicable)
ROW_KEYS = ("n_modeled_modes", "n_residual_modes", "residual_energy_peak_frac", "residual_energy_post_frac",
            "residual_energy_peak_J", "residual_energy_qvel", "control_spillover", "observation_spillover",
            "residual_flexibility", "control_spillover_est", "observation_spillover_est",
            "spectral_radius_post", "spectral_radius_t1", "spectral_radius_t0",
            "growth_rate_post_per_s", "growth_rate_t1_per_s", "growth_rate_t0_per_s",
            "predicted_stable_post", "diagnostics_wall_s")

# Finite-difference step of mjd_transitionFD (centred), on an O(1) state (rad, m).  Measured
# on paper-fig6: the closed-loop radius moves by < 2e-10 between 1e-5 and 1e-7, and the
# propagated closed loop follows MuJoCo flown by the compensator to 4e-6 over 500 steps
# (1e-4: truncation, 9e-5; 1e-8: round-off, 6e-5).
FD_EPS = 1e-6


# --------------------------------------------------------------------------------------------
# modes
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SpilloverModes:
    """The chain's elastic modes split into modeled and residual ones.

    ``omega`` (n,) [rad/s] ascending; ``Phi`` (nv, n) mass-normalised (Phi^T M Phi = I) in MuJoCo
    dof order (hub_x [m], hub_y [m], hub_theta [rad], joint_1..n [rad] per unit modal
    coordinate [kg^1/2 m]); ``M`` (nv, nv) the mass matrix at rest [kg, kg m, kg m^2];
    ``K`` (nv, nv) the stiffness [N m/rad]; ``n_modeled`` N: modes 0..N-1 are modeled.
    """
    omega: np.ndarray
    Phi: np.ndarray
    M: np.ndarray
    K: np.ndarray
    n_modeled: int

    @property
    def n_residual(self) -> int:
        """Number of residual (unmodeled) chain modes, links - N (0 when N >= links)."""
        return max(0, len(self.omega) - self.n_modeled)

    @property
    def Phi_b(self) -> np.ndarray:
        """(n, n) hinge rows of Phi [rad per unit modal coordinate]: hub-relative shapes."""
        return self.Phi[3:]


def _one_beam_only(s, what: str) -> None:
    """Refuse (one line, exit 2) a diagnostic that is not written for ``[[appendages]]`` yet."""
    if getattr(s, "is_vehicle", False):
        from mjslew.errors import ScenarioError
        raise ScenarioError(f"{what}: not available for a vehicle with [[appendages]] yet (the truth "
                            "linearisation about the commanded slew is written for one beam); fly it "
                            "with mjslew run")



def modeled_order(s) -> int:
    """N, the number of modeled elastic modes of scenario ``s``.

    ``compensator.n_modeled`` when the loop is closed by the paper's compensator (the order
    of its design model), else ``model.n_modes`` (the quasimodal linear plant's order).
    """
    if s.controller is not None and s.controller.kind == "paper":
        return int(s.compensator.n_modeled)
    return int(s.model.n_modes)


def spillover_modes(chain, n_modeled: int) -> SpilloverModes:
    """The chain's modes (:func:`mjslew.model.mjcf.chain_modes`) with the first ``n_modeled`` modeled.

    Parameters
    ----------
    chain : mjslew.model.mjcf.Chain
    n_modeled : N >= 0, the modeled elastic modes (see :func:`modeled_order`).
    """
    cm = mjcf.chain_modes(chain.model)
    return SpilloverModes(omega=cm.omega, Phi=cm.Phi, M=cm.M, K=cm.K,
                          n_modeled=int(min(max(n_modeled, 0), len(cm.omega))))


# --------------------------------------------------------------------------------------------
# 1. residual-mode energy
# --------------------------------------------------------------------------------------------

def modal_coordinates(sm: SpilloverModes, qpos: np.ndarray, qvel: np.ndarray):
    """Modal coordinates of the hub-frame elastic state: eta = Phi_b^-1 q_b, eta' = Phi_b^-1 q_b'.

    Parameters
    ----------
    sm : the chain's modes.
    qpos, qvel : (T, nv) joint positions [m, rad] and velocities [m/s, rad/s] (MuJoCo dof
        order; this chain has nq = nv).  Only the hinge angles and rates (columns 3..) enter:
        they are the beam's configuration relative to the hub.

    Returns
    -------
    eta, eta_dot : (T, n) [kg^1/2 m] and [kg^1/2 m/s].
    """
    qb = np.atleast_2d(np.asarray(qpos, dtype=float))[:, 3:]
    vb = np.atleast_2d(np.asarray(qvel, dtype=float))[:, 3:]
    sol = np.linalg.solve(sm.Phi_b, np.vstack([qb, vb]).T).T
    return sol[:len(qb)], sol[len(qb):]


def modal_energy(sm: SpilloverModes, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(T, n) energy of each elastic mode, 1/2 (eta_i'^2 + omega_i^2 eta_i^2) [J].

    For mass-normalised modes the sum over all modes equals 1/2 q_b'^T M_c q_b' +
    1/2 q_b^T K_b q_b (the chain's elastic energy at zero momentum; Parseval).
    """
    eta, deta = modal_coordinates(sm, qpos, qvel)
    return 0.5 * (deta**2 + (sm.omega * eta) ** 2)


def energy_fractions(t: np.ndarray, E: np.ndarray, n_modeled: int, tf: float):
    """Peak and post-maneuver residual energy fractions of a modal-energy history.

    Parameters
    ----------
    t : (T,) sample times [s].
    E : (T, n) modal energies [J] (:func:`modal_energy`).
    n_modeled : N; modes N.. are residual.
    tf : end of the maneuver [s].

    Returns
    -------
    peak_frac : max_t E_R(t) / max_t E(t): the residual modes' peak energy as a fraction of
        the peak elastic energy (NaN if the beam never deforms).
    post_frac : int_{t > tf} E_R dt / int_{t > tf} E dt, the time-averaged residual
        fraction after the maneuver (NaN without samples after tf or without energy there).
    peak_J : max_t E_R(t) [J].
    """
    E = np.asarray(E, dtype=float)
    Etot, ER = E.sum(axis=1), E[:, n_modeled:].sum(axis=1)
    peak = float(ER.max() / Etot.max()) if Etot.size and Etot.max() > 0 else float("nan")
    post = np.asarray(t) > tf + 1e-12
    if post.sum() >= 2 and Etot[post].sum() > 0:
        # uniform samples: the ratio of trapezoid integrals is the ratio of sums to O(1/T)
        post_frac = float(np.trapezoid(ER[post], t[post]) / np.trapezoid(Etot[post], t[post]))
    else:
        post_frac = float("nan")
    return peak, post_frac, float(ER.max()) if ER.size else float("nan")


def qvel_from_qpos(qpos: np.ndarray, sample_dt: float, physics_dt: float):
    """Joint velocities from joint positions sampled every ``sample_dt`` [s].

    * Sampled at every physics step (``sample_dt == physics_dt``): exact.  Every MuJoCo
      integrator the scenarios allow (euler, implicitfast, implicit) ends a step with
      qpos_{k+1} = qpos_k + dt qvel_{k+1} for hinge and slide joints, so the backward
      difference *is* the velocity of the state at sample k (to round-off, ~1e-16 |q| / dt);
      sample 0 is the rest state (qvel = 0).
    * Coarser samples: central differences (one-sided at the ends).  A mode at omega is seen
      with its rate scaled by sin(omega h) / (omega h), h = sample_dt (1.6 % low at
      omega h = 0.31, i.e. 10 Hz at h = 5 ms); modes above the Nyquist frequency 1/(2h) are
      aliased and their kinetic energy is wrong.  Use only as a fallback.

    Returns
    -------
    qvel : (T, nv) [m/s, rad/s]; how : ``"exact"`` or ``"differenced"``.
    """
    q = np.asarray(qpos, dtype=float)
    if abs(sample_dt - physics_dt) <= 1e-9 * physics_dt:
        v = np.zeros_like(q)
        v[1:] = np.diff(q, axis=0) / physics_dt
        return v, "exact"
    return np.gradient(q, sample_dt, axis=0), "differenced"


# --------------------------------------------------------------------------------------------
# 2. spillover indices
# --------------------------------------------------------------------------------------------

def actuator_columns(chain, names=None) -> np.ndarray:
    """(nv, p) generalized forces of unit beam actuator commands [N m / N m], from MuJoCo's moments.

    ``names``: actuator names (default the beam actuators ``Te_i``).  A pure torque at a site
    on link k gives 1 on ``hub_theta`` and on ``joint_1..k`` (the planar chain's axes are
    parallel); the moments are taken at rest and are the same in every configuration.
    """
    m = chain.model
    names = tuple(chain.act_names) if names is None else tuple(names)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    moment = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return moment[[m.actuator(n).id for n in names]].T.copy()


def sensor_rows(chain, *, relative: bool = True) -> np.ndarray:
    """(m/2, nv) beam-angle sensors as rows on the joint coordinates [rad/rad], from the tendons.

    Each sensor is a fixed tendon ``sen_i_angle`` (coefficients on ``hub_theta`` and the
    inboard hinges); its row holds those coefficients.  ``relative`` (default) drops the
    ``hub_theta`` column: the section angle relative to the hub, which is what the observer
    uses (eq. 3g, y_m = sensor - hub angle).  The rate sensors have the same rows.
    """
    m = chain.model
    C = np.zeros((len(chain.sen_names), m.nv))
    for r, sn in enumerate(chain.sen_names):
        tid = m.tendon(f"{sn}_angle").id
        adr, num = m.tendon_adr[tid], m.tendon_num[tid]
        for w in range(adr, adr + num):
            j = m.wrap_objid[w]
            C[r, m.jnt_dofadr[j]] += m.wrap_prm[w]
    if relative:
        C[:, m.joint("hub_theta").dofadr[0]] = 0.0
    return C


def _ratio(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if a.size == 0:
        return 0.0
    return float(na / nb) if nb > 0 else float("inf") if na > 0 else float("nan")


def spillover_index(Phi: np.ndarray, B: np.ndarray, n_modeled: int) -> float:
    """Control spillover ||Phi_R^T B||_F / ||Phi_M^T B||_F (dimensionless).

    ``Phi`` (nv, n) mass-normalised modes, ``B`` (nv, p) input columns; modes 0..N-1
    modeled (M), the rest residual (R).  0 without residual modes; inf if the actuators
    reach no modeled mode.
    """
    P = Phi.T @ B
    return _ratio(P[n_modeled:], P[:n_modeled])


def observation_index(Phi: np.ndarray, C: np.ndarray, n_modeled: int) -> float:
    """Observation spillover ||C Phi_R||_F / ||C Phi_M||_F (dimensionless), as :func:`spillover_index`."""
    P = C @ Phi
    return _ratio(P[:, n_modeled:], P[:, :n_modeled])


def residual_flexibility(Phi: np.ndarray, omega: np.ndarray, B: np.ndarray, C: np.ndarray,
                         n_modeled: int) -> float:
    """||C Phi_R W_R^-2 Phi_R^T B||_F / ||C Phi_M W_M^-2 Phi_M^T B||_F (dimensionless).

    The static flexibility [rad / N m] from the actuators' torques to the sensors' angles
    carried by the residual modes, relative to that of the modeled modes (W = diag(omega)
    [rad/s]): the quasi-static sensor reading the observer cannot explain.
    """
    CP, PB = C @ Phi, Phi.T @ B
    w2 = np.asarray(omega, dtype=float) ** 2
    N = n_modeled
    GR = (CP[:, N:] / w2[N:]) @ PB[N:]
    GM = (CP[:, :N] / w2[:N]) @ PB[:N]
    return _ratio(GR, GM)


# --------------------------------------------------------------------------------------------
# 3. predicted stability
# --------------------------------------------------------------------------------------------

def rigid_nominal(chain, theta0: float, Omega0: float):
    """(qpos, qvel) of the rigid commanded motion: beam straight, hub at theta0 [rad] turning at
    Omega0 [rad/s] about the system mass centre (the world origin), which stays at rest.

    The hub centre sits at R(theta0) (-d, 0) [m] (d: hub centre to mass centre), so the slides
    read d (1 - cos theta0), -d sin theta0 and move at d sin(theta0) Omega0, -d cos(theta0) Omega0.
    """
    m = chain.model
    d = chain.hb.d
    q = np.zeros(m.nq)
    v = np.zeros(m.nv)
    c, s = math.cos(theta0), math.sin(theta0)
    ix, iy, ith = (m.joint(n).qposadr[0] for n in ("hub_x", "hub_y", "hub_theta"))
    vx, vy, vth = (m.joint(n).dofadr[0] for n in ("hub_x", "hub_y", "hub_theta"))
    q[ix], q[iy], q[ith] = d * (1.0 - c), -d * s, theta0
    v[vx], v[vy], v[vth] = d * s * Omega0, -d * c * Omega0, Omega0
    return q, v


def linearise_truth(chain, qpos, qvel, ctrl, *, eps: float = FD_EPS):
    """One physics step of the truth plant linearised at (qpos, qvel, ctrl) by ``mjd_transitionFD``.

    delta x_{k+1} = A delta x_k + B delta ctrl_k, delta s_k = C delta x_k (+ D delta ctrl_k),
    x = [qpos tangent (nv); qvel (nv)], s the sensor data of the state x_k (MuJoCo evaluates
    its sensors at the start of the step).  The process-global control callback is detached
    for the call (``mj_step`` would fire it) and restored in ``finally``.

    Returns
    -------
    A (2nv, 2nv), B (2nv, nu) [per unit ctrl: N, N m], C (nsensordata, 2nv), D (nsensordata, nu).
    """
    m = chain.model
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    d.qvel[:] = qvel
    d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)
    nx = 2 * m.nv + m.na
    A, B = np.zeros((nx, nx)), np.zeros((nx, m.nu))
    C, D = np.zeros((m.nsensordata, nx)), np.zeros((m.nsensordata, m.nu))
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        mujoco.mjd_transitionFD(m, d, eps, True, A, B, C, D)
    finally:
        mujoco.set_mjcb_control(prev)
    return A, B, C, D


def measurement_jacobian(chain, theta0: float, Omega0: float) -> np.ndarray:
    """(ny, nsensordata + nq + nv) the linear part of the measurement of :func:`mjslew.plants.kernels.measure_into`.

    The measurement reads the sensor data (mass-centre point) and the joint state (hub and
    section angles and rates are sums of joint coordinates), so its argument is the stacked
    [sensordata; qpos; qvel].  For a given commanded angle theta0 [rad] and rate Omega0
    [rad/s] it is affine in that vector (rotations by theta0 and the Omega0 J r term), so
    y(e_i) - y(0) gives its columns exactly.  With MuJoCo's sensor Jacobian Cs (nsensordata,
    2 nv) of a chain (nq = nv), ``L @ vstack([Cs, I])`` is the measurement of the state.
    """
    from mjslew.plants.kernels import measure_into
    from mjslew.plants.layout import MeasurementLayout
    from mjslew.plants.mujoco import SensorMap
    m = chain.model
    S = SensorMap(m, chain.sen_names).index
    ny = MeasurementLayout(len(chain.sen_names)).size
    nsd, nq, nv = m.nsensordata, m.nq, m.nv
    v = np.zeros(nsd + nq + nv)
    y0, y = np.empty(ny), np.empty(ny)

    def meas(out):
        measure_into(v[:nsd], v[nsd:nsd + nq], v[nsd + nq:], S, float(theta0), float(Omega0), out)
    meas(y0)
    L = np.zeros((ny, v.size))
    for i in range(v.size):
        v[i] = 1.0
        meas(y)
        v[i] = 0.0
        L[:, i] = y - y0
    return L


def rotating_frame(chain, theta0: float, Omega0: float) -> np.ndarray:
    """(2nv, 2nv) T with delta x = T xi: world-frame perturbations from commanded-frame ones.

    Only the hub slides change: delta p = R(theta0) p_r, delta p' = R(theta0) (v_r + Omega0 J p_r)
    with J = [[0, -1], [1, 0]] (the inverse of the measurement's  p_r = R^T delta p,
    v_r = R^T delta p' - Omega0 J R^T delta p); angles and hinge rates are frame independent.
    """
    m = chain.model
    nv = m.nv
    T = np.eye(2 * nv)
    c, s = math.cos(theta0), math.sin(theta0)
    R = np.array([[c, -s], [s, c]])
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    i = [m.joint("hub_x").dofadr[0], m.joint("hub_y").dofadr[0]]
    iv = [nv + k for k in i]
    T[np.ix_(i, i)] = R
    T[np.ix_(iv, iv)] = R
    T[np.ix_(iv, i)] = Omega0 * R @ J
    return T


def compensator_maps(controller, t_prev: float, t: float):
    """The compensator's step from t_prev to t [s] as linear maps, probed exactly.

    z = [eta_hat (n_E); y_m of the previous step (m); u_e of the previous step (p)] (what
    :meth:`mjslew.control.runtime.Runtime.previous_step` holds), y the measurement at t:
        z_new = F z + G y,     u = H z + J y.
    The step (:func:`mjslew.control.fastcb.step_y`) is linear in (z, y) at given times with
    constant-sign switching logic, so its response to unit vectors gives the matrices exactly
    (to round-off).  Times must not straddle a switch of the disturbance reset (t_prev < t_1
    <= t or t_prev < t_f <= t), where the map has a discrete jump.  ``controller``: a
    :class:`mjslew.control.runtime.Runtime` (it is copied; the original is untouched), or any
    object with ``linear_maps(t_prev, t) -> (F, G, H, J)``.
    """
    if callable(getattr(controller, "linear_maps", None)):
        return controller.linear_maps(t_prev, t)
    rt = copy.copy(controller)
    rt.F = controller.F.copy()          # the step's state and scratch live in F
    nE, m, p = rt.n_E, rt.m, rt.p
    ny = rt.layout.size
    nz = nE + m + p

    def step(z, y):
        rt.eta = z[:nE]
        rt.previous_step = (t_prev, z[nE:nE + m], z[nE + m:])
        u = rt.step(t, y)
        _, ym, ue = rt.previous_step
        return np.concatenate([rt.eta, ym, ue]), u

    nu = 3 + p
    F, G = np.zeros((nz, nz)), np.zeros((nz, ny))
    H, J = np.zeros((nu, nz)), np.zeros((nu, ny))
    e = np.zeros(nz)
    y0 = np.zeros(ny)
    for j in range(nz):
        e[j] = 1.0
        F[:, j], H[:, j] = step(e, y0)
        e[j] = 0.0
    z0 = np.zeros(nz)
    for j in range(ny):
        y0[j] = 1.0
        G[:, j], J[:, j] = step(z0, y0)
        y0[j] = 0.0
    return F, G, H, J


def closed_loop_matrix(A, Bu, Cy, F, G, H, J) -> np.ndarray:
    """The sampled closed loop [[A + Bu J Cy, Bu H], [G Cy, F]] on (x_k, z_{k-1}).

    ``Bu`` (nx, 3 + p): the plant's columns of the compensator's inputs [T1, T2, T3, T_e];
    ``Cy`` (ny, nx): the measurement of the state at the start of the step.
    """
    return np.block([[A + Bu @ J @ Cy, Bu @ H], [G @ Cy, F]])


def _radius(Mcl) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(Mcl))))


def truth_maps(chain, maneuver, t: float, *, I_C: float):
    """The truth plant's physics step from t to t + dt [s], linearised, in the commanded frame.

    Linearised about the rigid commanded motion at t (:func:`rigid_nominal`, feedforward
    I_C Omega0'(t) [N m] on T3) by :func:`linearise_truth`, then expressed in the commanded
    frame, xi = T^-1 delta x (:func:`rotating_frame` at t and at t + dt):
        xi_{k+1} = A_r xi_k + B_r u_k,   y_k = C_y xi_k,
        A_r = T(t + dt)^-1 A T(t),  B_r = T(t + dt)^-1 B,  C_y = L_s(t) C_s T(t),
    u = [T1, T2, T3, T_e] (the compensator's inputs) and y the measurement
    (:func:`measurement_jacobian`).  For a uniformly turning nominal these do not depend on
    theta0.  ``I_C``: inertia about the mass centre [kg m^2].

    Returns
    -------
    A_r (2nv, 2nv), B_r (2nv, 3 + p) [per N, N m], C_y (ny, 2nv).
    """
    m = chain.model
    dt = m.opt.timestep
    th0, W = float(maneuver.angle(t)), float(maneuver.rate(t))
    th1, W1 = float(maneuver.angle(t + dt)), float(maneuver.rate(t + dt))
    q, v = rigid_nominal(chain, th0, W)
    acts = [m.actuator(n).id for n in ("T1", "T2", "T3") + tuple(chain.act_names)]
    ctrl = np.zeros(m.nu)
    ctrl[acts[2]] = I_C * float(maneuver.accel(t))
    A, B, Cs, _ = linearise_truth(chain, q, v, ctrl)
    T0, T1 = rotating_frame(chain, th0, W), rotating_frame(chain, th1, W1)
    T1inv = np.linalg.inv(T1)
    Cx = np.vstack([Cs, np.eye(2 * m.nv)])          # [sensordata; qpos; qvel] of the state
    return T1inv @ A @ T0, T1inv @ B[:, acts], measurement_jacobian(chain, th0, W) @ Cx @ T0


def predicted_stability(chain, controller, maneuver, t: float, *, I_C: float) -> float:
    """Spectral radius of the sampled closed loop frozen at time t [s] (dimensionless).

    The plant's step from t to t + dt (:func:`truth_maps`) closed by the compensator's step
    from t to t + dt (:func:`compensator_maps`) as in :func:`closed_loop_matrix`.  For
    t > t_f this is the exact small-motion stability of the loop at rest.
    """
    dt = chain.model.opt.timestep
    Ar, Br, Cy = truth_maps(chain, maneuver, t, I_C=I_C)
    F, G, H, J = compensator_maps(controller, t, t + dt)
    return _radius(closed_loop_matrix(Ar, Br, Cy, F, G, H, J))


def stability(chain, controller, maneuver, *, I_C: float) -> dict:
    """``spectral_radius_post`` (after t_f), ``spectral_radius_t1`` (frozen just after the switch
    t_1), ``spectral_radius_t0`` (just after the start) and the growth rates ln(rho) / dt [1/s].

    NaN when the controller is not linear-probeable (neither a Runtime nor ``linear_maps``)
    or the maneuver has no t_1.
    """
    out = {k: float("nan") for k in ("spectral_radius_post", "spectral_radius_t1", "spectral_radius_t0",
                                     "growth_rate_post_per_s", "growth_rate_t1_per_s", "growth_rate_t0_per_s")}
    if controller is None or not (callable(getattr(controller, "linear_maps", None))
                                  or hasattr(controller, "previous_step")):
        return out
    dt = chain.model.opt.timestep
    times = {"post": maneuver.tf + dt, "t0": maneuver.t0 + dt}
    if getattr(maneuver, "t1", None) is not None:
        times["t1"] = maneuver.t1
    for key, t in times.items():
        rho = predicted_stability(chain, controller, maneuver, t, I_C=I_C)
        out[f"spectral_radius_{key}"] = rho
        out[f"growth_rate_{key}_per_s"] = math.log(rho) / dt if rho > 0 else float("-inf")
    return out


# --------------------------------------------------------------------------------------------
# 4. the sweep row
# --------------------------------------------------------------------------------------------

def _static(s, chain, controller, maneuver) -> dict:
    N = modeled_order(s)
    sm = spillover_modes(chain, N)
    row = {"n_modeled_modes": sm.n_modeled, "n_residual_modes": sm.n_residual}
    B, C = actuator_columns(chain), sensor_rows(chain)
    nan = float("nan")
    row["control_spillover"] = spillover_index(sm.Phi, B, sm.n_modeled) if B.size else nan
    row["observation_spillover"] = observation_index(sm.Phi, C, sm.n_modeled) if C.size else nan
    row["residual_flexibility"] = residual_flexibility(sm.Phi, sm.omega, B, C, sm.n_modeled) \
        if B.size and C.size else nan
    # Balas' split: the compensator's estimated (controlled + observed) modes against all others
    k = None
    if s.controller is not None and s.controller.kind == "paper":
        k = min(s.compensator.n_controlled + s.compensator.n_observed, len(sm.omega))
    row["control_spillover_est"] = spillover_index(sm.Phi, B, k) if k and B.size else nan
    row["observation_spillover_est"] = observation_index(sm.Phi, C, k) if k and C.size else nan
    st = stability(chain, controller, maneuver, I_C=s.inertia_cm)
    row.update(st)
    rho = st["spectral_radius_post"]
    row["predicted_stable_post"] = bool(rho < 1.0) if np.isfinite(rho) else None
    return row, sm


def diagnostics(res, *, qvel: np.ndarray | None = None) -> dict:
    """The spillover row of one run (flat keys :data:`ROW_KEYS`; NaN where not applicable).

    Parameters
    ----------
    res : :class:`mjslew.run.RunResult`.  The energy keys need the MuJoCo plant's joint
        positions (``run(..., keep_qpos=True)``) and, for exact rates, either ``res.qvel``,
        the ``qvel`` argument, or samples at every physics step (``output_dt`` = the
        timestep; :func:`qvel_from_qpos`).  Otherwise rates are differenced from the samples
        and ``residual_energy_qvel`` says ``"differenced"``.
    qvel : (T, nv) joint velocities [m/s, rad/s] at the MuJoCo samples, if recorded.

    Returns
    -------
    dict : ``n_modeled_modes`` N and ``n_residual_modes``; ``residual_energy_peak_frac``,
        ``residual_energy_post_frac`` (:func:`energy_fractions`), ``residual_energy_peak_J``
        [J], ``residual_energy_qvel`` (``"exact"``, ``"recorded"``, ``"differenced"`` or
        None); ``control_spillover``, ``observation_spillover``, ``residual_flexibility``
        and the ``*_est`` variants against the compensator's estimated modes (dimensionless);
        ``spectral_radius_post``, ``_t1``, ``_t0`` and the growth rates ln(rho)/dt [1/s];
        ``predicted_stable_post`` (bool, None if open loop); ``diagnostics_wall_s`` [s].
    """
    _one_beam_only(res.scenario, "spillover diagnostics")
    from mjslew import maneuvers
    wall = time.perf_counter()
    s = res.scenario
    man = maneuvers.from_scenario(s)
    row, sm = _static(s, res.chain, res.controller, man)
    row.update(residual_energy_peak_frac=float("nan"), residual_energy_post_frac=float("nan"),
               residual_energy_peak_J=float("nan"), residual_energy_qvel=None)
    tr = res.trajectories.get("mujoco")
    if tr is not None and res.qpos is not None and len(tr.t) == len(res.qpos):
        qv, how = qvel, "recorded"
        if qv is None and getattr(res, "qvel", None) is not None:
            qv = res.qvel
        if qv is None:
            qv, how = qvel_from_qpos(res.qpos, float(tr.t[1] - tr.t[0]), res.chain.timestep)
        E = modal_energy(sm, res.qpos, qv)
        peak, post, peak_J = energy_fractions(tr.t, E, sm.n_modeled, man.tf)
        row.update(residual_energy_peak_frac=peak, residual_energy_post_frac=post,
                   residual_energy_peak_J=peak_J, residual_energy_qvel=how)
    row["diagnostics_wall_s"] = time.perf_counter() - wall
    return {k: row[k] for k in ROW_KEYS}


def scenario_diagnostics(s, *, chain=None, controller=None) -> dict:
    """The run-independent part of :func:`diagnostics` for a scenario that did not run (e.g. diverged).

    Builds the chain and the controller when not given (a compensator design: ~0.3 s for
    paper-fig6); the energy keys are NaN.  Same keys as :func:`diagnostics`.
    """
    _one_beam_only(s, "spillover diagnostics")
    from mjslew import maneuvers
    from mjslew.controllers import PlantContext, make as make_controller
    from mjslew.plants.layout import InputLayout, MeasurementLayout
    wall = time.perf_counter()
    man = maneuvers.from_scenario(s)
    chain = chain if chain is not None else mjcf.build(s)
    if controller is None and s.controller is not None:
        ctx = PlantContext(scenario=s, maneuver=man, dt=chain.timestep,
                           layout=MeasurementLayout(len(s.sensors.positions)),
                           inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
        controller = make_controller(s, ctx)
    row, _ = _static(s, chain, controller, man)
    row.update(residual_energy_peak_frac=float("nan"), residual_energy_post_frac=float("nan"),
               residual_energy_peak_J=float("nan"), residual_energy_qvel=None)
    row["diagnostics_wall_s"] = time.perf_counter() - wall
    return {k: row[k] for k in ROW_KEYS}
