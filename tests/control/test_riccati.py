"""Finite-time Riccati DEs against closed forms and algebraic solutions; Figs. 4/5 numbers."""
import control
import numpy as np
import pytest

from mjslew.control import compensator
from mjslew.control import riccati
from mjslew import scenario

# Both integrator paths (scipy's solve_ivp and the compiled DOP853) are checked: METHODS.
METHODS = ["compiled", "scipy"]
# DOP853 runs at rtol = 1e-9; over a horizon of a few time constants the global error
# stays within ~10x that, so closed forms are checked at 1e-7 (100x margin, still 4 orders
# below anything a gain would notice).
RTOL_CLOSED_FORM = 1e-7
# Converged finite-time solutions vs an ARE: integrator error (1e-9) plus the remaining
# end-condition transient exp(-2 sigma T) < 1e-12 for the horizons used.
RTOL_ARE = 1e-6


def _scalar_roots(a, k, q):
    """Roots s- < 0 < s+ of k s^2 - 2 a s - q = 0 and gamma = sqrt(a^2 + k q)."""
    g = np.sqrt(a * a + k * q)
    return (a - g) / k, (a + g) / k, g


def _scalar_closed_form(x0, a, k, q, u):
    """Solution of dx/du = -(k x^2 - 2 a x - q) with x(0) = x0: the tanh/coth family."""
    sm, sp, g = _scalar_roots(a, k, q)
    rho = (x0 - sp) / (x0 - sm) * np.exp(-2.0 * g * u)
    return (sp - sm * rho) / (1.0 - rho)


@pytest.mark.parametrize("a, b, q, r, alpha, S_h", [
    (-0.3, 1.0, 1.0, 1.0, 0.0, 0.0),
    (0.5, 2.0, 3.0, 0.5, 1.5, 4.0),
    (-2.0, 0.1, 10.0, 2.0, 3.0, 0.2),
])
@pytest.mark.parametrize("method", METHODS)
def test_scalar_control_rde_matches_closed_form(a, b, q, r, alpha, S_h, method):
    # dS/dt = -q - 2 (a + alpha) S + (b^2 / r) S^2 backward from S(T) = S_h
    T = 2.0
    t = np.linspace(0.0, T, 41)
    sol = riccati.solve_control_rde([[a]], [[b]], [[q]], [[r]], t_i=0.0, t_h=T, S_h=np.array([[S_h]]),
                                    alpha=alpha, t_eval=t, method=method)
    exact = _scalar_closed_form(S_h, a + alpha, b * b / r, q, T - t)
    assert sol.X[:, 0, 0] == pytest.approx(exact, rel=RTOL_CLOSED_FORM)


@pytest.mark.parametrize("method", METHODS)
def test_scalar_control_rde_coth_form(method):
    # S(T) = 0: S(t) = q / (gamma coth(gamma (T - t)) - a*), the textbook coth solution
    a, q, T, alpha = 0.4, 2.0, 1.5, 0.7
    t = np.linspace(0.0, T - 0.05, 30)
    sol = riccati.solve_control_rde([[a]], [[1.0]], [[q]], [[1.0]], t_i=0.0, t_h=T, S_h=np.zeros((1, 1)),
                                    alpha=alpha, t_eval=np.append(t, T), method=method)
    g = np.sqrt((a + alpha) ** 2 + q)
    exact = q / (g / np.tanh(g * (T - t)) - (a + alpha))
    assert sol.X[:-1, 0, 0] == pytest.approx(exact, rel=RTOL_CLOSED_FORM)


@pytest.mark.parametrize("a, c, qe, beta, P0", [
    (-0.3, 1.0, 1.0, 0.0, 0.5),
    (0.2, 3.0, 2.0, 2.0, 5.0),
])
@pytest.mark.parametrize("method", METHODS)
def test_scalar_filter_rde_matches_closed_form(a, c, qe, beta, P0, method):
    # dP/dt = 2 (a + beta) P - c^2 P^2 + q_E forward from P(0) = P0 (R_E = 1)
    T = 2.0
    t = np.linspace(0.0, T, 41)
    sol = riccati.solve_filter_rde([[a]], [[c]], [[qe]], t_i=0.0, t_h=T, P_i=np.array([[P0]]), beta=beta,
                                   t_eval=t, method=method)
    exact = _scalar_closed_form(P0, a + beta, c * c, qe, t)
    assert sol.X[:, 0, 0] == pytest.approx(exact, rel=RTOL_CLOSED_FORM)


@pytest.fixture(scope="module")
def fig3_model():
    return compensator.reduced_model(scenario.load("paper-fig3"))


@pytest.mark.parametrize("method", METHODS)
def test_finite_time_control_gain_converges_to_lqr(fig3_model, method):
    # Omega0 = 0 and a long horizon: K_C(t_i) -> python-control's lqr for A_CC + alpha I
    m, alpha, T = fig3_model, 3.0, 8.0     # closed-loop rates >= alpha: exp(-2 alpha T) ~ 1e-21
    A, B = m.A_CC(0.0), m.B_C
    Q, R = np.eye(m.n_C), np.eye(m.p)
    sol = riccati.solve_control_rde(A, B, Q, R, t_i=0.0, t_h=T, S_h=np.zeros_like(Q), alpha=alpha,
                                    t_eval=np.array([0.0, T]), method=method)
    K_lqr, S_lqr, _ = control.lqr(A + alpha * np.eye(len(A)), B, Q, R)
    assert sol.X[0] == pytest.approx(S_lqr, rel=RTOL_ARE, abs=RTOL_ARE * np.abs(S_lqr).max())
    K_C = -np.linalg.solve(R, B.T @ sol.X[0])           # eq. (18b); python-control's u = -K x
    assert K_C == pytest.approx(-K_lqr, rel=RTOL_ARE, abs=RTOL_ARE * np.abs(K_lqr).max())
    S_bar = riccati.control_are(A, B, Q, R, alpha=alpha)
    assert S_bar == pytest.approx(S_lqr, rel=1e-9, abs=1e-9 * np.abs(S_lqr).max())


@pytest.mark.parametrize("method", METHODS)
def test_finite_time_observer_gain_converges_to_dual(fig3_model, method):
    # P(t) from any P(t_i) > 0 -> the Kalman-filter ARE of A_EE + beta I with R_E = I;
    # K_E = -1/2 P C^T (eq. 36), i.e. half of python-control's lqe gain L = P C^T R_E^-1
    m, beta, T = fig3_model, 9.0, 4.0
    A, C = m.A_EE(0.0), m.C_E
    Q_E = np.eye(m.n_E)
    sol = riccati.solve_filter_rde(A, C, Q_E, t_i=0.0, t_h=T, P_i=np.eye(m.n_E), beta=beta,
                                   t_eval=np.array([0.0, T]), method=method)
    L, P_lqe, _ = control.lqe(A + beta * np.eye(len(A)), np.eye(len(A)), C, Q_E, np.eye(len(C)))
    assert sol.X[-1] == pytest.approx(P_lqe, rel=RTOL_ARE, abs=RTOL_ARE * np.abs(P_lqe).max())
    K_E = -0.5 * sol.X[-1] @ C.T
    assert K_E == pytest.approx(-0.5 * L, rel=RTOL_ARE, abs=RTOL_ARE * np.abs(L).max())
    P_bar = riccati.filter_are(A, C, Q_E, beta=beta)
    assert P_bar == pytest.approx(P_lqe, rel=1e-8, abs=1e-8 * np.abs(P_lqe).max())


@pytest.mark.parametrize("method", METHODS)
def test_algebraic_end_condition_is_a_fixed_point_without_time_variation(method):
    # S(t_h) = S_bar and constant A*: S(t) = S_bar on the whole interval (eq. 65 with eps = 0)
    A = np.array([[0.0, 1.0], [-4.0, -0.1]])
    B = np.array([[0.0], [1.0]])
    S_bar = riccati.control_are(A, B, np.eye(2), np.eye(1), alpha=2.0)
    sol = riccati.solve_control_rde(A, B, np.eye(2), np.eye(1), t_i=0.0, t_h=3.0, S_h=S_bar, alpha=2.0,
                                    method=method)
    assert np.max(sol.deviation()) < 1e-8      # ARE residual ~1e-12 drives at most ~1e-9 drift


def test_relative_deviation_is_the_diagonal_ratio_on_the_diagonal():
    X_bar = np.array([[4.0, 0.01], [0.01, 1.0]])
    X = X_bar.copy()
    X[0, 0] *= 1.03
    assert riccati.relative_deviation(X, X_bar) == pytest.approx(0.03)
    # a 50 % change of a near-zero off-diagonal entry is measured on the correlation scale
    X = X_bar.copy()
    X[0, 1] = X[1, 0] = 0.015
    assert riccati.relative_deviation(X, X_bar) == pytest.approx(0.005 / 2.0)


@pytest.fixture(scope="module")
def demo():
    return scenario.load("riccati-demo").riccati_demo


def test_fig5_numbers(demo):
    # Fig. 5: S(t_f) = S_bar_0; "smaller than 5 % for alpha = 4 and smaller than 0.5 % for alpha = 12"
    rows = riccati.demo_deviation_table(demo, alphas=[2.0, 4.0, 8.0, 12.0], S1_scale=1.0)
    dev = [r["max_deviation"] for r in rows]
    assert dev[1] < 0.05
    assert dev[3] < 0.005
    assert all(a > b for a, b in zip(dev, dev[1:]))          # eps_3(alpha) decreases (eq. 65)


def test_fig4_deviation_falls_with_alpha(demo):
    # Fig. 4: S(t_f) = 0.85 S_bar_0; away from the end condition eps_1(alpha) decreases (eq. 63)
    rows = riccati.demo_deviation_table(demo, alphas=[2.0, 4.0, 8.0, 12.0], S1_scale=0.85)
    dev = [r["max_deviation"] for r in rows]
    ends = [r["t_max"] for r in rows]
    assert all(d is not None for d in dev)
    assert all(a > b for a, b in zip(dev, dev[1:]))
    assert all(a < b for a, b in zip(ends, ends[1:]))          # faster forgetting at larger alpha
    # the end jump of 15 % is excluded from the measure
    assert max(dev[1:]) < 0.15


def test_eq62_sign_is_stiffening(demo):
    A = riccati.demo_A_star(demo, 0.0)
    assert A(2.0)[1, 0] == pytest.approx(-demo.phi0 * 4.0 * demo.K22 - demo.omega1**2)
