"""Physics checks against independent truth: closed forms, conservation laws, MuJoCo kinematics,
and an independent assembly of the closed loop.

Each tolerance is named with the measured value it covers (measured x margin) and why it
is that size; none compares the code's output with a number copied from that output.
"""
import control
import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjslew.control import compensator
from mjslew.model import mjcf
from mjslew.model import quasimodal
from mjslew import scenario
from mjslew.control.runtime import Runtime
from mjslew.maneuvers import BangBang
from mjslew.plants import linear as lin
from mjslew.plants import mujoco as mjsim

J2 = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(th):
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s], [s, c]])


@pytest.fixture(scope="module")
def fig6():
    # the 16-link chain's grid (1.04 ms): the sampled-loop convergence below is measured from it
    s = scenario.load("paper-fig6", ["mujoco.links=16"])
    return s, quasimodal.from_scenario(s), BangBang.from_scenario(s), mjcf.build(s)


# ------------------------------------------------------------------ translational channels
# RK4 on the 4-state translational block is exact to round-off between the switches; in the
# steps straddling t_1 and t_f the plant sees Omega0' on one side of the jump at some RK
# stages, an O(dt c |x|) velocity error per switch: measured 2.1e-4 of the peak (worst state
# component) at dt = 0.25 ms. Tolerance 5e-4 (2.4x) is still 12x below what e1 = 1/sqrt(m_hub)
# instead of 1/sqrt(M) changes (M / m_hub - 1 = 0.6 %), 1000x below a Coriolis factor 1.
TRANSLATION_RTOL = 5e-4
DT_TRANSLATION = 2.5e-4


def test_translational_channels_are_a_point_mass_seen_from_the_rotating_frame(fig6):
    """Eq. (3a) and the dx, dx' outputs against Newton in the inertial frame: the mass centre is
    a point mass M pushed by the hub-axis forces [T1, T2] rotated by theta0(t); seen from the
    commanded frame, r_rot = R(theta0)^T r, r_rot' = R^T r' - Omega0 J R^T r, and the plant's
    translational state is v_t = sqrt(M) r_rot (M from the scenario, not from qm.e1)."""
    s, qm, man, _ = fig6
    plant = lin.LinearPlant(qm, man)
    M = s.total_mass
    F = np.array([20.0, -15.0])
    dt, T = DT_TRANSLATION, man.tf + 0.5
    n = int(round(T / dt))
    u = np.zeros(3 + plant.p)
    u[:2] = F
    x = np.zeros(plant.n)
    ts, ys, xs = [], [], []
    for k in range(n + 1):
        if k % 200 == 0:
            ts.append(k * dt)
            ys.append(plant.measure(x)[[0, 3]])          # dx, dx' (dy carries E2 v_e as well)
            xs.append(x[:4].copy())
        x = plant.step(k * dt, x, u, dt)
    ys, xs = np.array(ys), np.array(xs)
    sol = solve_ivp(lambda t, z: np.concatenate([z[2:], _rot(float(man.angle(t))) @ F / M]),
                    (0, T), np.zeros(4), rtol=1e-12, atol=1e-14, t_eval=ts, max_step=0.01)
    ref = []
    for t, z in zip(ts, sol.y.T):
        R, W = _rot(float(man.angle(t))), float(man.rate(t))
        p = R.T @ z[:2]
        ref.append(np.concatenate([p, R.T @ z[2:] - W * J2 @ p]))
    ref = np.array(ref)
    scale = np.abs(ref).max(axis=0)
    assert scale[0] > 0.1 and scale[1] > 0.1                  # it did move (m)
    err_y = np.abs(ys - ref[:, [0, 2]]).max(axis=0) / scale[[0, 2]]
    assert np.all(err_y < TRANSLATION_RTOL), err_y
    err_x = np.abs(xs - np.sqrt(M) * ref).max(axis=0) / (np.sqrt(M) * scale)
    assert np.all(err_x < TRANSLATION_RTOL), err_x


def test_rigid_body_lqr_uses_the_physical_input_matrices(fig6, fig6_design):
    """K_t, K_r are the LQR gains of eqs. (3a)-(3b) with B = [0; I / sqrt(M)], [0; 1 / sqrt(I_C)]
    built here from the scenario's mass and inertia (control.lqr as the oracle)."""
    s, *_ = fig6
    d = fig6_design
    c = s.compensator
    a = c.rigid_alpha
    A_t = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]]) + a * np.eye(4)
    B_t = np.vstack([np.zeros((2, 2)), np.eye(2) / np.sqrt(s.total_mass)])
    K, _, _ = control.lqr(A_t, B_t, c.rigid_q * np.eye(4), c.rigid_r * np.eye(2))
    assert np.allclose(d.rigid.K_t_bar, -K, rtol=1e-8, atol=1e-10 * np.abs(K).max())
    A_r = np.array([[0.0, 1.0], [0.0, 0.0]]) + a * np.eye(2)
    B_r = np.array([[0.0], [1.0 / np.sqrt(s.inertia_cm)]])
    K, _, _ = control.lqr(A_r, B_r, c.rigid_q * np.eye(2), c.rigid_r * np.eye(1))
    assert np.allclose(d.rigid.K_r, -K, rtol=1e-8)


# ------------------------------------------------------------------ input / output columns
# The linear plant's input columns and output rows against MuJoCo's own chain: for each
# mass-normalised chain mode (mjcf.chain_modes, MuJoCo's M), the site Jacobians and tendon
# lengths give the y-displacement of the cm site (E2: the T2 column and the dy row), the hub
# rotation (E3), the rotation at each actuator site (E_e = psi + w'(y_i)), each sensor
# tendon (C_e), the tip deflection and the tip angle. Two discretisations of one beam, so
# the tolerances follow the measured differences (relative to the row's largest entry):
# * E2, E3, tip deflection, modes 1-3: measured <= 0.64 %; tolerance 1.5 % (2.3x);
# * tip angle, modes 1-2: measured 0.51 % (mode 3: 1.5 %); tolerance 1.5 %;
# * beam-station angles (E_e, C_e), mode 1: measured 0.24 % (modes 2-3 reach 2-8 %: a chain
#   link's rotation is the secant slope over the link, not the point slope); tolerance 1 %.
# What they must catch: the cm site moved to the hub centre changes E2 by 25 % (d psi / E2,
# mode 1), an angle without its hub part (E3) is off by 27 % in mode 1.
COLUMN_CHECKS = {"E2": (3, 0.015), "E3": (3, 0.015), "tip": (3, 0.015), "tip_angle": (2, 0.015),
                 "E_e": (1, 0.01), "C_e": (1, 0.01)}
N_CHECK = 3


@pytest.fixture(scope="module")
def chain_columns(fig6):
    s, qm, man, ch = fig6
    m = ch.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    cm = mjcf.chain_modes(m)
    Phi = cm.Phi[:, :N_CHECK]

    def site_jac(name):
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, m.site(name).id)
        return jp, jr

    # fixed tendons are linear in qpos (nq = nv here: slides and hinges only), so the length
    # at qpos = Phi_k from the rest state qpos = 0 is the tendon's angle in mode k
    dd = mujoco.MjData(m)

    def tendon_modes(name):
        out = []
        for k in range(Phi.shape[1]):
            dd.qpos[:] = Phi[:, k]
            mujoco.mj_kinematics(m, dd)
            mujoco.mj_tendon(m, dd)
            out.append(dd.ten_length[m.tendon(name).id])
        return np.array(out)

    jp_cm, _ = site_jac("cm")
    _, jr_hub = site_jac("hub")
    jp_tip, _ = site_jac("tip")
    jp_hub, _ = site_jac("hub")
    # tip deflection in the hub frame at rest: y_tip - y_hub - (x_tip - x_hub) theta_hub
    arm = d.site_xpos[m.site("tip").id][0] - d.site_xpos[m.site("hub").id][0]
    tip = (jp_tip[1] - jp_hub[1] - arm * jr_hub[2]) @ Phi
    sign = np.sign(tip * qm.tip_w[:N_CHECK])          # eigenvector signs are arbitrary
    out = {"E2": jp_cm[1] @ Phi * sign, "E3": jr_hub[2] @ Phi * sign, "tip": tip * sign,
           "tip_angle": tendon_modes("tip_angle") * sign}
    out["E_e"] = np.array([site_jac(f"act_{i + 1}")[1][2] @ Phi * sign for i in range(len(qm.act_s))])
    out["C_e"] = np.array([tendon_modes(f"sen_{j + 1}_angle") * sign for j in range(len(qm.sen_s))])
    return out


def _close(a, b, what, key):
    n, tol = COLUMN_CHECKS[key]
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    scale = np.abs(b).max(axis=-1, keepdims=True)          # the row's largest entry, modes 1-3
    err = np.abs(a - b)[:, :n] / scale
    assert err.max() < tol, f"{what}: {err.max():.3g}"


def test_linear_plant_columns_and_rows_match_the_mujoco_chain(fig6, chain_columns):
    s, qm, man, _ = fig6
    pl = lin.LinearPlant(qm, man)
    ie, ide, k = pl.ie, pl.ide, slice(0, N_CHECK)
    ref = chain_columns
    # inputs: T2 column (E2), T3 column (E3), beam torque columns E_e (with T3 = -sum: T_r)
    _close(pl.Bu[ide, 1][k], ref["E2"], "T2 input column", "E2")
    _close(pl.Bu[ide, 2][k], ref["E3"], "T3 input column", "E3")
    for i in range(pl.p):
        _close(pl.Bu[ide, 3 + i][k], ref["E_e"][i], f"Te_{i + 1} input column", "E_e")
    # outputs: dy, dtheta, beam angles (positions and rates), tip deflection, tip angle
    _close(pl.Cy[1, ie][k], ref["E2"], "dy row", "E2")
    _close(pl.Cy[4, ide][k], ref["E2"], "dy' row", "E2")
    _close(pl.Cy[2, ie][k], ref["E3"], "dtheta row", "E3")
    _close(pl.Cy[5, ide][k], ref["E3"], "dtheta' row", "E3")
    for j in range(pl.m2):
        _close(pl.Cy[6 + j, ie][k], ref["C_e"][j], f"sensor {j + 1} angle row", "C_e")
        _close(pl.Cy[6 + pl.m2 + j, ide][k], ref["C_e"][j], f"sensor {j + 1} rate row", "C_e")
    _close(pl.tip_row[ie][k], ref["tip"], "tip row", "tip")
    _close(pl.tip_ang_row[ie][k], ref["tip_angle"], "tip angle row", "tip_angle")
    # rigid parts: dx = e1 v1, dy = e1 v2, dtheta = e2 v3, e1 = 1/sqrt(M), e2 = 1/sqrt(I_C),
    # and the rigid inputs e1 T1, e1 T2, e2 T_r (eqs. 3a, 3b)
    e1, e2 = 1 / np.sqrt(s.total_mass), 1 / np.sqrt(s.inertia_cm)
    for (r, c), want in {(0, 0): e1, (1, 1): e1, (2, 4): e2, (3, 2): e1, (4, 3): e1, (5, 5): e2}.items():
        assert pl.Cy[r, c] == pytest.approx(want, rel=1e-12), (r, c)
    for (r, c), want in {(2, 0): e1, (3, 1): e1, (5, 2): e2, (5, 3): e2}.items():
        assert pl.Bu[r, c] == pytest.approx(want, rel=1e-12), (r, c)


# ------------------------------------------------------------------ MuJoCo conservation laws
# Semi-implicit Euler keeps the momentum balance of the free chain to O(dt) of the impulse:
# measured 4.6e-7 (linear, the momentum Jacobian changes within a step) and 3.3e-9 (angular)
# relative to the applied impulse over 1 s. Tolerances 2e-6 and 2e-8 (4-6x); T2 acting at
# the hub centre instead of the mass centre adds d T2 = 0.4 N m about C (6 % of the
# angular impulse), a wrong gear sign 100-200 %.
MOMENTUM_RTOL = {"linear": 2e-6, "angular": 2e-8}


def test_mujoco_momentum_equals_the_applied_impulse(fig6):
    """Linear momentum of the free spacecraft = int R(theta_hub) [T1, T2] dt (forces along the
    hub axes); angular momentum about the mass centre = int (T3 + sum T_i + r x F) dt, r from
    the mass centre to the cm site (MuJoCo's own kinematics)."""
    s, qm, man, ch = fig6
    m = ch.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    ctrl = np.zeros(m.nu)
    ctrl[m.actuator("T1").id], ctrl[m.actuator("T2").id], ctrl[m.actuator("T3").id] = 20.0, -15.0, 8.0
    for name in ch.act_names:
        ctrl[m.actuator(name).id] = rng.uniform(-1.0, 1.0)
    P = np.zeros(2)
    H = 0.0
    cm_site = m.site("cm").id
    n = int(round(1.0 / m.opt.timestep))
    for _ in range(n):
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        Fw = _rot(d.qpos[2]) @ ctrl[[m.actuator("T1").id, m.actuator("T2").id]]
        r = d.site_xpos[cm_site][:2] - d.subtree_com[0][:2]
        tau = ctrl[m.actuator("T3").id] + sum(ctrl[m.actuator(a).id] for a in ch.act_names)
        P += m.opt.timestep * Fw
        H += m.opt.timestep * (tau + r[0] * Fw[1] - r[1] * Fw[0])
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    P_mj = s.total_mass * d.subtree_linvel[0][:2]
    H_mj = d.subtree_angmom[0][2]
    assert np.linalg.norm(P_mj - P) < MOMENTUM_RTOL["linear"] * np.linalg.norm(P)
    assert abs(H_mj - H) < MOMENTUM_RTOL["angular"] * abs(H)
    assert np.all(d.warning.number == 0)


# ------------------------------------------------------------------ MuJoCo measurements
# The rotating-frame identity d/dt (R(theta0)^T p) = R^T p' - Omega0 J R^T p holds for any
# frame motion, so the commanded frame here is an arbitrary smooth theta0(t) and the plant is
# driven by smooth (sin^2-ramped) forces and torques that leave the chain's high modes quiet.
# Central differences over 2 dt then err by dt^2 |third derivative| / 6: measured 2.8e-4 of
# each rate's peak (worst entry: a beam-sensor rate; dx' 2.4e-4). Tolerance 1e-3 (3.6x): the
# Coriolis term Omega0 J r in the rate of the cm point is 87 % (dx') and 35 % (dy') of the
# rate's peak here, and a rate without its Omega0 is off by 100 %.
RATE_RTOL = 1e-3


def test_mujoco_measured_rates_are_derivatives_of_the_measured_positions(fig6):
    """mjslew.plants.mujoco.measurement: every rate entry is the time derivative of its
    position entry (dx, dy in the commanded frame, dtheta, beam angles minus theta0)."""
    s, qm, man, ch = fig6
    m = ch.sim_model                                 # what the drivers step (no angle tendons)
    d = mujoco.MjData(m)
    sm = mjsim.SensorMap(m, ch.sen_names)
    dt = m.opt.timestep
    T = 4.0
    n = int(round(T / dt))
    th0 = lambda t: 0.8 * np.sin(1.3 * t)            # noqa: E731  an arbitrary smooth frame
    Om0 = lambda t: 1.04 * np.cos(1.3 * t)           # noqa: E731  its rate
    ids = [m.actuator(a).id for a in ("T1", "T2", "T3") + tuple(ch.act_names)]
    amp = np.array([6.0, 9.0, 60.0] + [0.5] * len(ch.act_names))
    Y = []
    with mjsim.physics(ch, d):
        for k in range(n):
            t = k * dt
            d.ctrl[ids] = amp * np.sin(np.pi * t / T) ** 2 * np.cos(0.9 * t + np.arange(len(ids)))
            mujoco.mj_step1(m, d)
            Y.append(mjsim.measurement(sm, d, float(th0(d.time)), float(Om0(d.time))))
            mujoco.mj_step2(m, d)
    Y = np.array(Y)
    m2 = len(ch.sen_names)
    pos = np.r_[0:3, 6:6 + m2]
    rate = np.r_[3:6, 6 + m2:6 + 2 * m2]
    dY = (Y[2:, pos] - Y[:-2, pos]) / (2 * dt)
    R = Y[1:-1, rate]
    err = np.abs(dY - R).max(axis=0) / np.abs(R).max(axis=0)
    assert err.max() < RATE_RTOL, err
    assert np.abs(Y[:, 0:2]).max() > 0.01          # the cm point did move (m)


# ------------------------------------------------------------------ S1_scale
# Backward Riccati DE (19) integrated here by scipy (DOP853, rtol 1e-10) from
# S(t_h) = S1_scale S_bar_0 with A*_CC(t) = A_CC(Omega0(t)) + alpha I, Omega0 from the
# maneuver: measured difference 2e-10 of max |S| (both solvers at their tolerances);
# tolerance 1e-8 (50x). A design that ignores S1_scale = 0.85 is off by 15 % at t_h, one
# with Omega0(t) of the wrong half-interval by O(1) in the second half.
RICCATI_RTOL = 1e-8


@pytest.mark.parametrize("S1", [0.85])
def test_controller_riccati_solution_independent_integration(S1):
    s = scenario.load("paper-fig6", [f"compensator.S1_scale={S1}"])
    d = compensator.design(s)
    m, man = d.model, d.maneuver
    c = s.compensator
    n = m.n_C
    Q, Rinv = c.q_weight * np.eye(n), np.eye(m.p) / c.r_weight
    B = m.B_C
    for h in d.intervals:
        def rhs(t, x):
            S = x.reshape(n, n)
            A = m.A_CC(float(man.rate(t))) + d.alpha * np.eye(n)
            return (-Q - S @ A - A.T @ S + S @ B @ Rinv @ B.T @ S).ravel()
        ks = [len(h.t) - 1, len(h.t) // 2, 0]
        sol = solve_ivp(rhs, (h.t[-1], h.t[0]), (S1 * d.S_bar0).ravel(), method="DOP853", rtol=1e-10,
                        atol=1e-12 * np.abs(d.S_bar0).max(), t_eval=h.t[ks])
        scale = np.abs(d.S_bar0).max()
        for j, k in enumerate(ks):
            assert np.abs(h.S.X[k] - sol.y[:, j].reshape(n, n)).max() < RICCATI_RTOL * scale, (h.t_i, h.t[k])
        assert np.allclose(h.K_C[-1], -B.T @ (S1 * d.S_bar0) / c.r_weight, rtol=1e-9)


# ------------------------------------------------------------------ closed loop, independently
def _independent_rhs(s, qm, d):
    """Plant (eqs. 3a-3c, from the quasimodal matrices) + observer (31) + control law (40) +
    rigid-body LQR as one continuous-time LTV system: its right-hand side f(t, X).

    State [v_t, v_t', v3, v3', v_e, v_e', eta_hat]; eta_hat in the design's partition order.
    Written from the equations, sharing nothing with mjslew.plants.linear or
    mjslew.control.runtime except the designed gains."""
    man, m = d.maneuver, d.model
    N = qm.N
    nC, nO = m.n_C, m.n_O
    e1, e2 = 1 / np.sqrt(s.total_mass), 1 / np.sqrt(s.inertia_cm)
    Lam, D, K22 = qm.Lambda_e, qm.D_e, qm.K22
    Es, E2, E3, Ce = qm.E_e_star, qm.E2, qm.E3, qm.C_e_star
    k = (nC + nO) // 2
    perm = m.part.perm
    pos_idx = [int(np.flatnonzero(perm == j)[0]) for j in range(k)]           # v_j inside eta
    rate_idx = [int(np.flatnonzero(perm == N + j)[0]) for j in range(k)]
    sch = d.schedule
    C_E = m.C_E
    B_E = m.B_E

    def gains(t):
        i = sch.interval(t)
        if i < 0:
            return d.K_C_bar, d.K_E_bar, sch.K_t_bar, None
        h = d.intervals[i]
        kk, w = compensator._lerp_index(h.t, t)
        lerp = lambda a: (1 - w) * a[kk] + w * a[kk + 1]        # noqa: E731
        return h.K_C_at(t), h.K_E_at(t), lerp(h.K_t), h.K_D

    def rhs(t, X):
        W, Wd = man.scalars(t)
        vt, vtd, v3, v3d = X[0:2], X[2:4], X[4], X[5]
        v, vd = X[6:6 + N], X[6 + N:6 + 2 * N]
        eta = X[6 + 2 * N:]
        K_C, K_E, K_t, K_D = gains(t)
        y_m = np.concatenate([Ce @ v, Ce @ vd])                   # beam angles relative to the hub
        u_e = K_C @ eta[:nC] + (K_D @ eta[nC + nO:] if K_D is not None else 0.0)
        # rigid-body measurements as the sensors give them: the cm point includes E2 v_e,
        # the hub angle E3 v_e, of which the estimate removes the first k modes
        x_t = np.concatenate([vt + np.array([0.0, E2 @ v / e1]), vtd + np.array([0.0, E2 @ vd / e1])])
        T12 = K_t @ x_t
        v3m = v3 + (E3 @ v - E3[:k] @ eta[pos_idx]) / e2
        v3dm = v3d + (E3 @ vd - E3[:k] @ eta[rate_idx]) / e2
        T_r = float((sch.K_r @ np.array([v3m, v3dm]))[0])
        A_EE = m.A_EE(W)
        deta = A_EE @ eta + B_E @ u_e + K_E @ (C_E @ eta - y_m)
        vtdd = -2 * W * J2 @ vtd - (Wd * J2 - W * W * np.eye(2)) @ vt + e1 * T12
        v3dd = e2 * T_r
        vdd = -D @ vd - (Lam - W * W * K22) @ v + Es @ u_e + T12[1] * E2 + T_r * E3 - Wd * qm.Psi_e
        return np.concatenate([vtd, vtdd, [v3d, v3dd], vd, vdd, deta])
    return rhs


def _independent_closed_loop(s, qm, d, x0, t_eval):
    """:func:`_independent_rhs` integrated by scipy, with the disturbance-estimate reset at the
    known switch times (sign flip at t_1, zero at t_f)."""
    man, m = d.maneuver, d.model
    N = qm.N
    rhs = _independent_rhs(s, qm, d)
    f = slice(6 + 2 * N + m.n_C + m.n_O, 6 + 2 * N + m.n_E)
    edges = [0.0, man.t1, man.tf, t_eval[-1]]
    X = np.asarray(x0, dtype=float)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        te = t_eval[(t_eval >= a) & (t_eval < b)] if b < t_eval[-1] else t_eval[t_eval >= a]
        sol = solve_ivp(rhs, (a, b), X, method="DOP853", rtol=1e-9, atol=1e-12, t_eval=te, max_step=2e-3)
        out.append(sol.y.T)
        X = sol.y[:, -1].copy() if sol.t[-1] == b else solve_ivp(rhs, (sol.t[-1], b), sol.y[:, -1],
                                                                  method="DOP853", rtol=1e-9,
                                                                  atol=1e-12).y[:, -1].copy()
        if b == man.t1:
            X[f] = -X[f]
        elif b == man.tf:
            X[f] = 0.0
    return np.vstack(out)


def _fly_linear(s, qm, d, man, dt, decim, x0, T):
    """mjslew.plants.linear.LinearPlant + mjslew.control.runtime.Runtime, stepped as
    mjslew.plants.linear.simulate does (which has no initial-state argument)."""
    plant = lin.LinearPlant(qm, man)
    rt = Runtime(d, dt=dt)
    n = int(round(T / dt))
    X = []
    x = np.array(x0, dtype=float)
    for i in range(n + 1):
        t = i * dt
        u = rt.step(t, plant.measure(x))
        if i % decim == 0:
            X.append(np.concatenate([x, rt.eta]))
        if i == n:
            break
        x = plant.step(t, x, u, dt)
    return np.array(X)


@pytest.fixture(scope="module")
def closed_loops(fig6):
    """The linear closed loop of paper-fig6 at the MuJoCo timestep and at half of it, started
    with a 2 cm / 0.1 deg rigid-body offset so the translational and rigid-rotation loops act,
    and the independent continuous-time assembly, all sampled at the same times."""
    s, qm, man, ch = fig6
    d = compensator.design(s)
    dt = ch.timestep
    decim = 5
    T = round((man.tf + 1.0) / (decim * dt)) * decim * dt
    x0 = np.zeros(6 + 2 * qm.N)
    x0[0:2] = np.sqrt(s.total_mass) * np.array([0.02, -0.02])      # v_t = r / e1
    x0[4] = np.sqrt(s.inertia_cm) * np.radians(0.1)                # v3 = dtheta / e2
    runs = {f: _fly_linear(s, qm, d, man, dt / f, decim * f, x0, T) for f in (1, 2)}
    t_s = np.arange(len(runs[1])) * decim * dt
    ref = _independent_closed_loop(s, qm, d, np.concatenate([x0, np.zeros(d.model.n_E)]), t_s)
    return s, qm, man, t_s, runs, ref


# The sampled compensator (current estimator, Heun, hold projection, reset at the first step
# past a switch) converges to the continuous-time loop at first order in dt: measured errors
# at dt = 1.04 ms / 0.52 ms: tip 3.3 % / 1.4 % of its peak, tip inside (t_1, t_f) 9.0 % / 3.9 %
# of the peak there, rigid-body states 0.10-0.68 % / 0.05-0.35 % (ratios 2.0-2.3).
# Asserted: at dt/2 within ~2x of the measured (tip 3 %, inside 8 %, rigid 1 %), and the
# error ratio dt -> dt/2 between 1.6 and 3 (first order). A reset at the wrong switch, a wrong
# sign in the rigid-body correction or a T1/T2 mix-up are O(1) inconsistencies: the error
# stops converging; a missing factor 2 in the hold projection doubles the error constant.
CL_TIP_RTOL = 0.03
CL_INSIDE_RTOL = 0.08
CL_RIGID_RTOL = 0.01
CL_ORDER = (1.6, 3.0)


def _cl_errors(qm, man, t, X, ref):
    ie = slice(6, 6 + qm.N)
    tip, tip_ref = X[:, ie] @ qm.tip_w, ref[:, ie] @ qm.tip_w
    inside = (t > man.t1) & (t < man.tf)
    out = {"tip": np.abs(tip - tip_ref).max() / np.abs(tip_ref).max(),
           "inside": np.abs(tip - tip_ref)[inside].max() / np.abs(tip_ref[inside]).max()}
    for c, name in enumerate(("x", "y", "x'", "y'", "theta", "theta'")):
        out[name] = np.abs(X[:, c] - ref[:, c]).max() / np.abs(ref[:, c]).max()
    return out


@pytest.mark.slow
def test_linear_closed_loop_converges_to_the_independent_ltv_assembly(closed_loops):
    s, qm, man, t, runs, ref = closed_loops
    e1, e2 = _cl_errors(qm, man, t, runs[1], ref), _cl_errors(qm, man, t, runs[2], ref)
    assert e2["tip"] < CL_TIP_RTOL, e2
    assert e2["inside"] < CL_INSIDE_RTOL, e2
    for k in ("x", "y", "x'", "y'", "theta", "theta'"):
        assert e2[k] < CL_RIGID_RTOL, (k, e2)
    for k in e1:
        assert CL_ORDER[0] < e1[k] / e2[k] < CL_ORDER[1], (k, e1[k], e2[k])


# ------------------------------------------------------------------ sampled loop vs continuous
# After t_f the loop is time-invariant. Its continuous-time poles come from the independent
# assembly above (Jacobian of its right-hand side); the sampled loop's from the one-step map
# of mjslew's plant step + Runtime.step on the augmented state [x, eta, y_m(k-1), u_e(k-1)]
# (the runtime keeps the previous measurement and beam torques), built column by column:
# s = log(mu) / dt. The slowest pole is a lightly damped one near 218 rad/s. Measured:
# continuous -1.704 +- 218.148j, sampled (dt = 1.04 ms) -1.712 +- 218.163j s^-1, a difference
# of 0.008 s^-1 in the abscissa. Tolerance 0.05 s^-1 (6x): a full-step hold projection moves
# it by 0.67 s^-1, an explicit-Euler observer update by 0.89 s^-1, and no projection at all
# makes the sampled loop unstable (README).
SAMPLED_ABSCISSA_TOL = 0.05
SAMPLED_FREQ_TOL = 0.05        # rad/s, on the slowest pole's frequency (measured 0.015)


def _continuous_poles(s, qm, d, t):
    n = 6 + 2 * qm.N + d.model.n_E
    rhs = _independent_rhs(s, qm, d)
    J = np.column_stack([rhs(t, np.eye(n)[j]) for j in range(n)])
    return np.linalg.eigvals(J)


def _sampled_poles(s, qm, d, man, dt, t):
    plant = lin.LinearPlant(qm, man)
    rt = Runtime(d, dt=dt)
    n, nE, m, p = plant.n, d.model.n_E, d.model.m, d.model.p
    N_aug = n + nE + m + p

    def one_step(z):
        x, eta, y0, u0 = z[:n], z[n:n + nE], z[n + nE:n + nE + m], z[n + nE + m:]
        rt.eta = eta.copy()
        rt.previous_step = (t - dt, y0.copy(), u0.copy())
        u = rt.step(t, plant.measure(x))
        _, y_m, u_e = rt.previous_step
        return np.concatenate([plant.step(t, x, u, dt), rt.eta, y_m, u_e])
    M = np.column_stack([one_step(np.eye(N_aug)[j]) for j in range(N_aug)])
    mu = np.linalg.eigvals(M)
    mu = mu[np.abs(mu) > 1e-12]                 # the delay states contribute exact zeros
    return np.log(mu.astype(complex)) / dt


def test_sampled_loop_poles_after_the_slew_match_the_continuous_loop(fig6, fig6_design):
    s, qm, man, ch = fig6
    d = fig6_design
    t = man.tf + 1.0
    lam = _continuous_poles(s, qm, d, t)
    sp = _sampled_poles(s, qm, d, man, ch.timestep, t)
    c, q = lam[np.argmax(lam.real)], sp[np.argmax(sp.real)]
    assert c.real < 0 and q.real < 0
    assert abs(q.real - c.real) < SAMPLED_ABSCISSA_TOL, (c, q)
    assert abs(abs(q.imag) - abs(c.imag)) < SAMPLED_FREQ_TOL, (c, q)


LIN_RATE_RTOL = 1.5e-2


def test_linear_trajectory_reported_rates_are_derivatives_of_its_angles(fig6):
    """The linear plant's Trajectory (what summary.json, plots and comparisons read): hub and
    beam-sensor rates are the time derivatives of the reported angles. Open-loop paper slew
    recorded at every step; the perturbation (angle - theta0, rate - Omega0, theta0 in closed
    form) is compared, so the rigid slew cannot hide an error in the elastic part.
    Central differences at dt = 1.04 ms of signals with modes up to 212 rad/s: measured
    4.9e-3 of each perturbation rate's peak (worst: the sensor next to the root, where the
    perturbation is smallest; hub 4.6e-4). Tolerance LIN_RATE_RTOL = 1.5e-2 (3x): a sign
    error in a reported perturbation is 200 %, a missing theta0 or Omega0 far more."""
    s, qm, man, ch = fig6
    from mjslew.plants.common import time_grid
    g = time_grid(man.tf + 0.5, ch.timestep, output_dt=ch.timestep)
    tr = lin.simulate(lin.LinearPlant(qm, man), g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    t, dt = tr.t, g.dt
    th0, Om0 = man.angle(t), man.rate(t)
    ang = np.column_stack([tr.hub[:, 2] - th0, tr.sensors[:, :, 0] - th0[:, None]])
    rate = np.column_stack([tr.hub_rate[:, 2] - Om0, tr.sensors[:, :, 1] - Om0[:, None]])
    d_ang = (ang[2:] - ang[:-2]) / (2 * dt)
    err = np.abs(d_ang - rate[1:-1]).max(axis=0) / np.abs(rate).max(axis=0)
    assert err.max() < LIN_RATE_RTOL, err
    # absolute angles: the hub ends the slew at theta_f up to the open-loop vibration (1.3 deg)
    assert abs(tr.hub[-1, 2] - man.theta_f) < np.radians(2.5)

