"""Supremum time constant (eqs. 75-83) against closed forms and simulated decay."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjslew import scenario
from mjslew.control import stability as st


def _rot(th):
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s], [s, c]])


def _xi_norm(A_of_t, t, eta):
    """|xi| = |U_a^-1 eta| with unit eigenvectors: sqrt(V) of eq. (77)."""
    _, U = st.unit_eigen(A_of_t(t))
    return float(np.linalg.norm(np.linalg.solve(U, eta)))


def test_time_invariant_pi_is_inverse_slowest_rate():
    rng = np.random.default_rng(1)
    T = rng.standard_normal((5, 5))
    A = T @ np.diag([-0.7, -1.3, -2.0, -3.1, -4.4]) @ np.linalg.inv(T)
    r = st.supremum_time_constant_of(lambda t: A, np.linspace(0, 1, 5), h=1e-3)
    # B_a' = 0: C_a = 2 Re Lambda exactly; 1e-9 covers the eigen-decomposition round-off
    assert r.pi == pytest.approx(1 / 0.7, rel=1e-9)
    assert r.condition_81 and r.reason == ""


@pytest.fixture(scope="module")
def rotating():
    # A(t) = R(w t) A_c R(w t)^T: non-normal A_c, eigenvectors turning at w rad/s
    A_c = np.array([[-2.0, 3.0], [0.0, -3.0]])
    w = 0.8
    return lambda t: _rot(w * t) @ A_c @ _rot(w * t).T


def test_eq_80_is_the_derivative_of_V_along_trajectories(rotating):
    # V = eta^T B_a eta = |xi|^2; along eta' = A(t) eta, dV/dt = xi^H C_a xi (eqs. 79-80)
    sol = solve_ivp(lambda t, x: rotating(t) @ x, (0, 2), [1.0, -0.5], rtol=1e-12, atol=1e-14,
                    dense_output=True)
    for t in (0.3, 1.1, 1.7):
        dt = 1e-4
        V = [_xi_norm(rotating, s, sol.sol(s)) ** 2 for s in (t - dt, t + dt)]
        dV = (V[1] - V[0]) / (2 * dt)
        C, lam, _ = st.C_a_matrix(rotating, t, 1e-4)
        _, U = st.unit_eigen(rotating(t))
        xi = np.linalg.solve(U, sol.sol(t))
        # both sides are O(h^2) central differences: h = 1e-4 on rates O(1) -> ~1e-7
        assert dV == pytest.approx(float(np.real(xi.conj() @ C @ xi)), rel=1e-5)


def test_time_varying_envelope_decays_at_least_as_fast_as_exp_minus_t_over_pi(rotating):
    t = np.linspace(0.0, 5.0, 251)
    r = st.supremum_time_constant_of(rotating, t, h=1e-4)
    assert r.pi is not None
    rng = np.random.default_rng(2)
    for _ in range(5):
        x0 = rng.standard_normal(2)
        sol = solve_ivp(lambda s, x: rotating(s) @ x, (0, 5), x0, t_eval=t, rtol=1e-11, atol=1e-14)
        xi = np.array([_xi_norm(rotating, s, sol.y[:, k]) for k, s in enumerate(t)])
        bound = xi[0] * np.exp(-t / r.pi)
        # the bound is exact (V' <= lambda_max V); 1e-6 absorbs integration error only
        assert np.all(xi <= bound * (1 + 1e-6))
    # and the eta envelope itself decays (pi is a time constant, not just a bound on xi)
    assert np.linalg.norm(sol.y[:, -1]) < np.linalg.norm(x0) * 10 * np.exp(-5.0 / r.pi)


def test_collision_makes_pi_undefined():
    # A(t) = [[-1, 1], [(t - 1/2)^2, -1]]: eigenvalues -1 +- |t - 1/2| meet (defective) at t = 1/2
    A = lambda t: np.array([[-1.0, 1.0], [(t - 0.5) ** 2, -1.0]])
    r = st.supremum_time_constant_of(A, np.linspace(0.0, 1.0, 11), h=1e-3)
    assert r.pi is None and ("collide" in r.reason or "near-collision" in r.reason)


def test_condition_81_failure_makes_pi_undefined():
    # strongly non-normal and turning fast: V grows at times although Re lambda < 0
    A_c = np.array([[-1.0, 50.0], [0.0, -1.5]])
    A = lambda t: _rot(5.0 * t) @ A_c @ _rot(5.0 * t).T
    r = st.supremum_time_constant_of(A, np.linspace(0.0, 1.0, 21), h=1e-4)
    assert r.pi is None and r.reason.startswith("condition (81)") and r.condition_81 is False


@pytest.fixture(scope="module")
def fig6(fig6_design):
    return fig6_design


@pytest.mark.slow
def test_design_first_half_interval_decays_within_pi(fig6):
    h = fig6.intervals[0]
    A = lambda t: fig6.A_tilde(t, interval=0)
    dt = fig6.schedule.t[1] - fig6.schedule.t[0]
    ts = np.linspace(h.t_i + 2 * dt, h.t_h - 2 * dt, 200)
    r = st.supremum_time_constant_of(A, ts, h=dt)
    assert r.pi is not None and r.condition_81
    rng = np.random.default_rng(3)
    t_eval = np.linspace(ts[0], ts[-1], 120)
    for _ in range(2):
        x0 = rng.standard_normal(len(fig6.A_tilde_0))
        sol = solve_ivp(lambda s, x: A(s) @ x, (ts[0], ts[-1]), x0, t_eval=t_eval, method="DOP853",
                        rtol=1e-8, atol=1e-12)
        xi = np.array([_xi_norm(A, s, sol.y[:, k]) for k, s in enumerate(t_eval)])
        bound = xi[0] * np.exp(-(t_eval - t_eval[0]) / r.pi)
        # C_a is sampled at 200 times; between samples lambda_max may be a little less
        # negative, so allow 2 % on the bound (the observed margin is far larger)
        assert np.all(xi <= 1.02 * bound)


def test_design_stc_is_never_a_number_when_undefined(fig6):
    r = st.supremum_time_constant(fig6, n_samples=40)
    assert (r.pi is None) == bool(r.reason)
    assert r.condition_76 and r.max_re_A_tilde_0 < 0          # condition (76)
    assert len(r.per_interval) == 2 and r.per_interval[0] is not None


def test_optimal_alpha_is_the_grid_minimum():
    s = scenario.load("paper-fig6")
    res = st.optimal_alpha(s, alphas=[4.0, 5.0, 6.0], refine=False, n_samples=40, observer_start="continue")
    defined = [(p, a) for a, p, _ in res.table if p is not None]
    assert res.alpha_opt == min(defined)[1] and res.pi_opt == min(defined)[0]
    # along the paper's P(t_i) = P_bar_0 every point may be undefined: then alpha* is None, with reasons
    res = st.optimal_alpha(s, alphas=[5.0], refine=False, n_samples=40)
    assert res.alpha_opt is not None or all(why for _, p, why in res.table)
