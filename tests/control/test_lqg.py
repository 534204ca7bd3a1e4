"""The time-invariant LQG baseline (``controller.kind = "lqg"``): gains against python-control,
the sampled closed loop at Omega0 = 0 from the matrices and against the RK4 plant, both plants
through ``mjslew run``, and the comparison with the paper's compensator on ``paper-fig6``."""
import json
import math

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from mjslew import scenario
from mjslew.cli import main
from mjslew.control.riccati import control_are
from mjslew.controllers import lqg
from mjslew.errors import ScenarioError
from mjslew.maneuvers import from_scenario as maneuver_of
from mjslew.model import mjcf, quasimodal
from mjslew.plants.linear import LinearPlant
from mjslew.run import run

# Two Riccati solvers (scipy's and python-control's, both LAPACK QZ) on matrices with
# condition numbers up to ~1e6 agree to ~1e-16 x cond; 1e-8 relative leaves two decades.
RTOL_RICCATI = 1e-8
# Van Loan's exponential against adaptive quadrature at epsrel 1e-12: both near round-off.
RTOL_QUAD = 1e-9


def _fig6(*extra):
    return scenario.load("paper-fig6", ['controller.kind="lqg"', *extra])


@pytest.fixture(scope="module")
def fig6_lqg():
    s = _fig6()
    dt = mjcf.build(s).timestep
    return s, lqg.design_lqg(s, dt)


# ------------------------------------------------------------------ discretisation pieces
def test_zoh_and_van_loan_against_python_control_and_quadrature(fig6_lqg):
    _, d = fig6_lqg
    dt = d.dt
    # the filter's input matrix is eq. (3c) with T_r = T3 + sum T_e: columns T1 0, T2 E2,
    # T3 E3, T_e E_e = E_e* + E3 (on the rate rows), from the quasimodal model directly
    qm = quasimodal.from_scenario(_fig6(), n_modes=d.N)
    want_B = np.vstack([np.zeros((d.N, 3 + d.p)),
                        np.column_stack([np.zeros(d.N), qm.E2, qm.E3, qm.E_e])])
    assert np.allclose(d.B, want_B, rtol=1e-12, atol=1e-15)
    # ZOH against python-control's c2d (the same exponential by another code path: round-off)
    sysd = control.c2d(control.ss(d.A, d.B, np.eye(len(d.A)), 0), dt, method="zoh")
    assert np.allclose(d.Ad, sysd.A, rtol=RTOL_QUAD, atol=1e-14)
    assert np.allclose(d.Bd, sysd.B, rtol=RTOL_QUAD, atol=1e-16)
    # process-noise covariance: int_0^dt e^{A s} G W G^T e^{A^T s} ds by quadrature
    W = d.qn * d.G @ d.G.T
    want, _ = scipy.integrate.quad_vec(lambda s: scipy.linalg.expm(d.A * s) @ W @ scipy.linalg.expm(d.A.T * s),
                                       0.0, dt, epsrel=1e-12)
    assert np.allclose(d.Qw, want, rtol=RTOL_QUAD, atol=1e-12 * np.abs(want).max())
    # the sampled LQR cost of one held step, [x; u]^T [[Qd, Nd], [Nd^T, Rd]] [x; u]
    nC, p = d.Ad_C.shape[0], d.p
    ic = np.r_[0:d.n_ctrl, d.N:d.N + d.n_ctrl]
    Mc = np.zeros((nC + p, nC + p))
    Mc[:nC, :nC] = d.A[np.ix_(ic, ic)]
    Mc[:nC, nC:] = _B_C(d)
    Wc = scipy.linalg.block_diag(d.q * np.eye(nC), d.r * np.eye(p))
    want, _ = scipy.integrate.quad_vec(lambda s: scipy.linalg.expm(Mc.T * s) @ Wc @ scipy.linalg.expm(Mc * s),
                                       0.0, dt, epsrel=1e-12)
    got = np.block([[d.Qd, d.Nd], [d.Nd.T, d.Rd]])
    assert np.allclose(got, want, rtol=RTOL_QUAD, atol=1e-12 * np.abs(want).max())


def _B_C(d):
    """B_C = [0; E_e*] of the controlled modes (eq. 5b), from the quasimodal model directly."""
    s = _fig6()
    qm = quasimodal.from_scenario(s, n_modes=d.N)
    return np.vstack([np.zeros((d.n_ctrl, d.p)), qm.E_e_star[:d.n_ctrl]])


# ------------------------------------------------------------------ regulator
def test_regulator_gain_is_python_controls_dlqr_with_the_prescribed_stability(fig6_lqg):
    _, d = fig6_lqg
    rho = math.exp(d.alpha * d.dt)
    K, S, _ = control.dlqr(rho * d.Ad_C, rho * d.Bd_C, d.Qd, d.Rd, d.Nd)   # u = -K x
    assert np.allclose(d.K_C, -K, rtol=RTOL_RICCATI, atol=RTOL_RICCATI * np.abs(K).max())
    assert np.allclose(d.S, S, rtol=RTOL_RICCATI, atol=RTOL_RICCATI * np.abs(S).max())
    # every closed-loop pole inside |z| < e^{-alpha dt}, the discrete prescribed degree of stability
    assert np.max(np.abs(d.regulator_poles)) < math.exp(-d.alpha * d.dt)
    # B_C is [0; E_e*] (eq. 5b): T3 = T_r - sum T_e keeps the rigid torque (E_e = E_e* + E3 would not)
    ic = np.r_[0:d.n_ctrl, d.N:d.N + d.n_ctrl]
    assert np.allclose(d.Bd_C, lqg.zoh(d.A[np.ix_(ic, ic)], _B_C(d), d.dt)[1], rtol=1e-12, atol=0.0)


def test_regulator_gain_tends_to_the_papers_algebraic_gain_at_first_order_in_dt():
    # as dt -> 0 the exact sampled-data LQR tends to the continuous one, here the ARE of
    # A_CC(0) + alpha I with Q = q I, R = r I: the paper's K_bar_C (eq. 68a), solved independently
    s = _fig6()
    d0 = lqg.design_lqg(s, 1e-3)
    ic = np.r_[0:d0.n_ctrl, d0.N:d0.N + d0.n_ctrl]
    A_C, B_C = d0.A[np.ix_(ic, ic)], _B_C(d0)
    K_c, _, _ = control.lqr(A_C + d0.alpha * np.eye(len(A_C)), B_C, d0.q * np.eye(len(A_C)), d0.r * np.eye(d0.p))
    assert np.allclose(-B_C.T @ control_are(A_C, B_C, np.eye(len(A_C)), np.eye(d0.p), alpha=d0.alpha), -K_c,
                       rtol=RTOL_RICCATI, atol=1e-9 * np.abs(K_c).max())
    errs = [np.abs(lqg.design_lqg(s, dt).K_C + K_c).max() / np.abs(K_c).max() for dt in (1e-3, 5e-4, 2.5e-4)]
    # first order: halving dt halves the error (ratio 2 within 5 %, higher-order terms at
    # omega_4 dt <= 0.06 are below that); at 0.25 ms it is ~2 % (measured 2.2 %)
    assert 1.9 < errs[0] / errs[1] < 2.1 and 1.9 < errs[1] / errs[2] < 2.1, errs
    assert errs[2] < 0.03, errs


# ------------------------------------------------------------------ Kalman filter
def test_kalman_gain_is_python_controls_dlqe(fig6_lqg):
    _, d = fig6_lqg
    n = len(d.Ad)
    L, P, _ = control.dlqe(d.Ad, np.eye(n), d.C, d.Qw, d.Rv)
    assert np.allclose(d.L, L, rtol=RTOL_RICCATI, atol=RTOL_RICCATI * np.abs(L).max())
    assert np.allclose(d.P, P, rtol=RTOL_RICCATI, atol=RTOL_RICCATI * np.abs(P).max())
    P2 = scipy.linalg.solve_discrete_are(d.Ad.T, d.C.T, d.Qw, d.Rv)
    assert np.allclose(d.P, P2, rtol=RTOL_RICCATI, atol=RTOL_RICCATI * np.abs(P2).max())
    # the current gain M is the Kalman measurement update: posterior covariance (I - M C) P
    # is the minimum of tr over gains, stationary at M = P C^T (C P C^T + R)^-1
    S = d.C @ d.P @ d.C.T + d.Rv
    assert np.allclose(d.M @ S, d.P @ d.C.T, rtol=1e-9, atol=1e-9 * np.abs(d.P @ d.C.T).max())
    # the measurement noise is the sensor PSD over dt (angles rn, rates rn_rate)
    m2 = d.C.shape[0] // 2
    assert np.allclose(np.diag(d.Rv), np.r_[[d.rn] * m2, [d.rn_rate] * m2] / d.dt)
    assert np.max(np.abs(d.estimator_poles)) < 1.0


# ------------------------------------------------------------------ the step
def _reference_step(d, xh, up, has_prev, y):
    """The LQG step in plain NumPy from the design's matrices (the module docstring's equations)."""
    m2 = d.C.shape[0] // 2
    ym = np.r_[y[6:6 + m2] - y[2], y[6 + m2:6 + 2 * m2] - y[5]]
    xb = d.Ad @ xh + d.Bd @ up if has_prev else xh
    xh = xb + d.M @ (ym - d.C @ xb)
    ue = d.K @ xh
    T12 = d.K_t @ (np.r_[y[0], y[1], y[3], y[4]] / d.e1)
    v3 = (y[2] - d.E3 @ xh[:d.N]) / d.e2
    v3d = (y[5] - d.E3 @ xh[d.N:]) / d.e2
    Tr = float((d.K_r @ np.r_[v3, v3d])[0])
    return xh, np.r_[T12, Tr - ue.sum(), ue]


def test_compiled_step_is_the_numpy_reference(fig6_lqg):
    s, d = fig6_lqg
    ctl = lqg.LQG(d)
    rng = np.random.default_rng(7)
    ny = 6 + d.C.shape[0]
    xh, up = np.zeros(2 * d.N), np.zeros(3 + d.p)
    for k in range(20):
        y = rng.normal(scale=1e-2, size=ny)
        u = ctl.step(k * d.dt, y)
        xh, want = _reference_step(d, xh, up, k > 0, y)
        up = want
        # same arithmetic in another order: round-off of sums of ~50 terms, gains <= 1e5
        assert np.allclose(u, want, rtol=1e-10, atol=1e-10 * np.abs(want).max()), k
        assert np.allclose(ctl.x_hat, xh, rtol=1e-10, atol=1e-10 * np.abs(xh).max()), k
    ctl.reset()
    assert not ctl.x_hat.any()


# ------------------------------------------------------------------ closed loop at Omega0 = 0
def _closed_loop(d, lp):
    """Discrete closed loop on z_k = [x_k (plant), x_hat_{k-1}, u_{k-1}], from the matrices.

    Plant: the exact ZOH of (A0, Bu) of the linear plant (all its modes: spillover included).
    """
    n, nu, nx = 2 * d.N, 3 + d.p, lp.n
    m2 = d.C.shape[0] // 2
    Phi, Gam = lqg.zoh(lp.A0, lp.Bu, d.dt)
    ny = lp.Cy.shape[0]
    Sm = np.zeros((2 * m2, ny))                       # y_m = Sm y
    for j in range(m2):
        Sm[j, 6 + j], Sm[j, 2] = 1.0, -1.0
        Sm[m2 + j, 6 + m2 + j], Sm[m2 + j, 5] = 1.0, -1.0
    # x_hat_k = X1 [x_hat; u_prev] + X2 y_k
    IMC = np.eye(n) - d.M @ d.C
    X1 = IMC @ np.hstack([d.Ad, d.Bd])
    X2 = d.M @ Sm
    # u_k = Ux x_hat_k + Uy y_k
    Ux = np.zeros((nu, n)); Uy = np.zeros((nu, ny))
    Ux[3:] = d.K
    Uy[:2, [0, 1, 3, 4]] = d.K_t / d.e1
    Ux[2, :d.N] = -d.K_r[0, 0] * d.E3 / d.e2
    Ux[2, d.N:] = -d.K_r[0, 1] * d.E3 / d.e2
    Uy[2, 2], Uy[2, 5] = d.K_r[0, 0] / d.e2, d.K_r[0, 1] / d.e2
    Ux[2] -= d.K.sum(axis=0)
    # assemble
    C = lp.Cy
    Xh = np.hstack([X2 @ C, X1])                      # x_hat_k as a row block of z_k
    U = Ux @ Xh + np.hstack([Uy @ C, np.zeros((nu, n + nu))])
    A = np.zeros((nx + n + nu, nx + n + nu))
    A[:nx] = np.hstack([Phi, np.zeros((nx, n + nu))]) + Gam @ U
    A[nx:nx + n] = Xh
    A[nx + n:] = U
    return A


@pytest.fixture(scope="module")
def spill():
    # truth with 12 modes against a 7-mode design: modes 8-12 are spillover
    s = _fig6("model.n_modes=12")
    d = lqg.design_lqg(s, mjcf.build(s).timestep)
    lp = LinearPlant(quasimodal.from_scenario(s), maneuver_of(s))
    return s, d, lp


def test_sampled_closed_loop_at_rest_is_stable_with_spillover(spill):
    _, d, lp = spill
    rad = np.max(np.abs(np.linalg.eigvals(_closed_loop(d, lp))))
    assert rad < 1.0
    # the slowest pole is the first uncontrolled mode (5), whose decay the loop leaves at its
    # structural zeta omega_5 (closed form); the filter's coupling through T_r shifts it by
    # ~2e-4 relative (measured), so 1 % bounds it
    rate = math.log(rad) / d.dt
    qm = quasimodal.from_scenario(_fig6())
    want = -qm.zeta * qm.omega[d.n_ctrl]
    assert abs(rate - want) < 0.01 * abs(want), (rate, want)


def test_rk4_plant_under_the_step_follows_the_closed_loop_matrix_and_the_tip_decays(spill):
    # post-maneuver (Omega0 = 0): RK4 linear plant + the controller's own step against
    # z_{k+1} = A_cl z_k; a mode-1 and mode-8 (unmodeled) initial deflection
    s, d, lp = spill
    ctl = lqg.LQG(d)
    A = _closed_loop(d, lp)
    x = np.zeros(lp.n)
    x[lp.ie.start] = 0.1
    x[lp.ie.start + 7] = 0.01
    z = np.r_[x, np.zeros(A.shape[0] - lp.n)]
    t0 = lp.man.tf + 0.1
    n_steps = int(3.0 / d.dt)
    tip_sim, tip_mat = [], []
    for k in range(n_steps):
        u = ctl.step(t0 + k * d.dt, lp.measure(x))
        tip_sim.append(lp.tip_row @ x)
        tip_mat.append(lp.tip_row @ z[:lp.n])
        x = lp.step(t0 + k * d.dt, x, u, d.dt)
        z = A @ z
    tip_sim, tip_mat = np.array(tip_sim), np.array(tip_mat)
    # RK4 against the exponential: its phase error at omega_12 dt = 0.66 is ~(omega dt)^5 / 120
    # per step on the spillover modes, whose tip share is small; 1e-3 of the peak bounds the
    # difference over 3 s (measured 1.6e-4)
    assert np.max(np.abs(tip_sim - tip_mat)) < 1e-3 * np.abs(tip_mat).max()
    # decays: the last 0.5 s below 1 % of the peak (measured 0.12 %)
    peak = np.abs(tip_sim).max()
    assert np.abs(tip_sim[-int(0.5 / d.dt):]).max() < 0.01 * peak


def test_estimate_converges_to_the_modal_state_of_the_plant_it_was_designed_on():
    # truth = the design's 7 modes, no noise, Omega0 = 0: the current estimator is an exact
    # observer, so x_hat -> x (a wrong A_d, B_d column, C or M would leave a bias)
    s = _fig6()
    d = lqg.design_lqg(s, mjcf.build(s).timestep)
    lp = LinearPlant(quasimodal.from_scenario(s), maneuver_of(s))
    assert lp.N == d.N
    ctl = lqg.LQG(d)
    x = np.zeros(lp.n)
    x[lp.ie.start], x[lp.ie.start + 2], x[lp.ide.start + 1] = 0.1, 0.02, 0.5
    x[1], x[4] = 1e-3, 2e-3                           # rigid offsets: the rigid loop acts too
    t0 = lp.man.tf + 0.1
    for k in range(int(1.5 / d.dt)):
        xe = x[6:].copy()                             # the state the estimate of step k is of
        u = ctl.step(t0 + k * d.dt, lp.measure(x))
        x = lp.step(t0 + k * d.dt, x, u, d.dt)
    # the estimator's slowest rate is -17 1/s: after 1.5 s the initial error is e^-25; what is
    # left is RK4's error against the exact ZOH model (measured 1.0e-5 relative)
    assert np.linalg.norm(ctl.x_hat - xe) < 1e-4 * np.linalg.norm(xe)
    assert np.linalg.norm(xe) > 1e-3                  # not trivially zero


# ------------------------------------------------------------------ both plants, CLI
@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("lqg") / "run"
    rc = main(["run", "paper-fig6", "--set", 'controller.kind="lqg"', "--set", "maneuver.post_s=1",
               "--set", "mujoco.links=16",
               "--out", str(out), "--quiet"])
    assert rc == 0
    return json.loads((out / "summary.json").read_text())


def test_lqg_flies_both_plants_through_mjslew_run(cli_run):
    sm = cli_run
    assert sm["controller"]["kind"] == "lqg" and sm["controller"]["estimator"] == "current"
    for p in ("linear", "mujoco"):
        assert math.isfinite(sm[p]["tip_at_tf_m"])
    # the same law on both plants: they agree as closely as under the paper's compensator
    # (paper-fig6: NRMSE 4 %; measured for the LQG 0.7 %)
    assert sm["tip_nrmse"] < 0.05


def test_lqg_is_worse_than_the_paper_at_t_h_on_both_plants(cli_run, fig6_run):
    # the kinematic disturbance -Omega0' Psi is what the paper's K_D and f_E accommodate; the
    # LQG ignores it.  Measured on paper-fig6: |tip(t_1)|, |tip(t_f)| = 0.51, 0.52 ft (LQG)
    # against 0.020, 0.020 ft (paper) on both plants, a factor ~26; asserted: a factor 10.
    # The peak beam torques are within 10 % of each other (16 vs 17 N m): no extra budget.
    _, paper = fig6_run
    for p in ("linear", "mujoco"):
        a, b = cli_run[p], paper.summary[p]
        for key in ("tip_at_t1_m", "tip_at_tf_m"):
            assert abs(a[key]) > 10.0 * abs(b[key]), (p, key, a[key], b[key])
        te = [k for k in a["peak_torque"] if k.startswith("Te")]
        ra = max(a["peak_torque"][k] for k in te) / max(b["peak_torque"][k] for k in te)
        assert 0.8 < ra < 1.2, (p, ra)
    # the README's LQG numbers (its "Baseline" table), to 5 % (the margin other measured
    # closed-loop claims get; MuJoCo and the linear plant differ from each other by 1 %)
    readme = {"linear": (-0.510, 0.518, 16.1), "mujoco": (-0.506, 0.514, 16.0)}
    for p, (t1, tf, te_peak) in readme.items():
        a = cli_run[p]
        got = (a["tip_at_t1_ft"], a["tip_at_tf_ft"],
               max(v for k, v in a["peak_torque"].items() if k.startswith("Te")))
        assert np.allclose(got, (t1, tf, te_peak), rtol=0.05), (p, got)


def test_compiled_and_python_callbacks_give_the_same_mujoco_run():
    # the same @njit step behind the generic native callback and the Python mjcb_control
    extra = ("maneuver.angle_deg=10", "maneuver.post_s=0.2")
    a = run(_fig6(*extra, "controller.compiled=false"), ("mujoco",)).trajectories["mujoco"]
    b = run(_fig6(*extra, "controller.compiled=true"), ("mujoco",)).trajectories["mujoco"]
    assert not a.meta["compiled_callback"] and b.meta["compiled_callback"]
    # identical arithmetic: equal to round-off (1e-12 of the peak, as for the registered PD)
    assert np.max(np.abs(a.controls - b.controls)) < 1e-12 * np.abs(a.controls).max()
    assert np.max(np.abs(a.tip - b.tip)) < 1e-12 * np.abs(a.tip).max()
    assert np.abs(a.controls[:, 3:]).max() > 0.1           # the beam loop really acts [N m]


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("setting, field", [
    ("controller.params.qn=-1.0", "controller.params.qn"),
    ("controller.params.rn=0.0", "controller.params.rn"),
    ("controller.params.n_estimated=3", "controller.params.n_estimated"),
    ("controller.params.n_estimated=8", "controller.params.n_estimated"),
    ("controller.params.beta=3.0", "controller.params.beta"),
])
def test_bad_params_name_the_field(setting, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        lqg.design_lqg(_fig6(setting), 1e-3)
