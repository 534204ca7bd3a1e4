"""Compensator of Secs. IV-VI: partition, gains, K_D, conditions, schedule, rigid LQR, CLI."""
import argparse
import json

import control
import numpy as np
import pytest
import scipy.linalg

from mjslew.control import compensator as cp
from mjslew.cli import design as design_cli
from mjslew import scenario
from mjslew.scenario import ScenarioError

# Linear-algebra identities on matrices with entries up to ~1e3 and condition numbers up
# to ~1e8 (Gamma, the K_D normal matrix) hold to ~1e-16 x cond; 1e-7 leaves a wide margin.
RTOL_ALGEBRA = 1e-7


@pytest.fixture(scope="module")
def fig6(fig6_design):
    return fig6_design


@pytest.fixture(scope="module")
def fig3():
    return cp.design(scenario.load("paper-fig3"))


# ----------------------------------------------------------------------------- partition
def test_partition_matrices_follow_eqs_11_to_30():
    s = scenario.load("paper-fig6", ["compensator.n_observed=1", "compensator.disturbance_modes=[1, 5]"])
    m = cp.reduced_model(s)
    qm = m.qm
    part = qm.partition(m.n_C, m.n_O)
    Om = 0.9
    blocks = part.A_blocks(Om)
    A_EE = m.A_EE(Om)
    k = m.n_C + m.n_O
    # eq. (28): upper-left blocks of A_EE are A_CC, A_CO, A_OC, A_OO; last rows zero
    assert np.allclose(A_EE[:m.n_C, :m.n_C], blocks["CC"])
    assert np.allclose(A_EE[:m.n_C, m.n_C:k], blocks["CO"])
    assert np.allclose(A_EE[m.n_C:k, :m.n_C], blocks["OC"])
    assert np.allclose(A_EE[k:], 0.0)
    assert np.allclose(m.A_ER(Om)[:m.n_C], blocks["CR"]) and np.allclose(m.A_ER(Om)[k:], 0.0)
    assert np.allclose(m.A_CC(Om), blocks["CC"])
    # eq. (25b): f_E enters the velocity rows of mode 1 (controlled) and mode 5 (observed)
    H = A_EE[:k, k:]
    assert np.array_equal(H, m.H_E)
    assert H[m.n_C // 2 + 0, 0] == 1.0                  # z_C = [v1..v4, v1'..v4']
    assert H[m.n_C + 1, 1] == 1.0                       # z_O = [v5, v5']
    assert H.sum() == 2.0
    # eqs. (28), (30): B_E, C_E, C_R from the quasimodal model
    assert np.allclose(m.B_C, part.rows(qm.B, "C"))
    assert np.allclose(m.C_E[:, :m.n_C], part.C_part("C")) and np.allclose(m.C_E[:, k:], 0.0)
    assert np.allclose(m.C_R, part.C_part("R"))
    assert np.allclose(m.B_E[k:], 0.0)
    # eq. (24): f_E is -Omega0' Psi_bar of modes 1 and 5
    assert np.allclose(m.f_E(0.5), -0.5 * qm.Psi_e[[0, 4]])


def test_L_y_is_blockdiag_of_slopes(fig6):
    s = scenario.load("paper-fig6")
    qm = fig6.model.qm
    y = np.array(s.compensator.Ly_positions) * s.beam.length
    Ly = cp.L_y_matrix(qm, y)
    S = qm.modes.slope(y)
    assert np.allclose(Ly[:7, :7], S) and np.allclose(Ly[7:, 7:], S)
    assert np.allclose(Ly[:7, 7:], 0.0) and np.allclose(Ly[7:, :7], 0.0)
    # the model stores it in partition order
    assert np.allclose(fig6.model.L_y, Ly[:, fig6.model.part.perm])


# ----------------------------------------------------------------------------- gains
def test_gains_are_the_printed_formulas(fig6):
    c = scenario.load("paper-fig6").compensator
    for h in fig6.intervals:
        assert np.allclose(h.K_C, -np.einsum("ij,tjk->tik", fig6.B_C.T / c.r_weight, h.S.X))     # (18b)
        assert np.allclose(h.K_E, -0.5 * np.einsum("tij,jk->tik", h.P.X, fig6.C_E.T))          # (36)
        assert np.allclose(h.S.X[-1], c.S1_scale * fig6.S_bar0, rtol=1e-12)                  # (19)
        assert np.allclose(h.P.X[0], fig6.P_bar0, rtol=1e-12)                                  # (37a)
    assert fig6.beta == 3 * fig6.alpha == 15.0


def test_algebraic_solutions_are_the_alpha_beta_AREs(fig6):
    m = fig6.model
    _, S, _ = control.lqr(m.A_CC(0.0) + fig6.alpha * np.eye(m.n_C), m.B_C, np.eye(m.n_C), np.eye(m.p))
    assert np.allclose(fig6.S_bar0, S, rtol=1e-9, atol=1e-9 * np.abs(S).max())
    L, P, _ = control.lqe(m.A_EE(0.0) + fig6.beta * np.eye(m.n_E), np.eye(m.n_E), m.C_E, np.eye(m.n_E),
                          np.eye(m.m))
    assert np.allclose(fig6.P_bar0, P, rtol=1e-8, atol=1e-8 * np.abs(P).max())
    assert np.allclose(fig6.K_E_bar, -0.5 * L, rtol=1e-8, atol=1e-8 * np.abs(L).max())


def test_quasi_constant_gains(fig6):
    # eqs. (65)-(66): with S(t_h) = S_bar_0 and alpha = 5 the controller solution stays close
    assert fig6.max_riccati_deviation < 0.1
    # and eq. (74): Re lambda(F_bar_E + beta I) < 0
    assert fig6.intervals[0].accommodation.max_re_F_E < -fig6.beta


# ----------------------------------------------------------------------------- Sec. VI
def test_gamma_inverse_is_block_of_F0_inverse(fig6):
    acc = fig6.intervals[0].accommodation
    n_M = fig6.model.n_M
    G_inv = np.linalg.inv(acc.Gamma)
    F_inv_11 = np.linalg.inv(acc.F0)[:n_M, :n_M]
    assert np.allclose(G_inv, F_inv_11, rtol=RTOL_ALGEBRA, atol=RTOL_ALGEBRA * np.abs(G_inv).max())


def test_K_D_first_order_condition_and_optimality(fig6):
    rng = np.random.default_rng(0)
    for h in fig6.intervals:
        acc, f = h.accommodation, h.f_E_bar
        # eq. (59) at u_D = K_D f_E: zero to round-off, relative to its two terms
        g = acc.gradient_59(f, h.K_D @ f)
        scale = np.linalg.norm(acc.gradient_59(f, np.zeros(fig6.model.p)))
        assert np.linalg.norm(g) < RTOL_ALGEBRA * scale
        # eq. (53): no perturbation of K_D does better
        J = acc.J_D(f)
        assert J < acc.J_D(f, np.zeros_like(h.K_D))
        for eps in (1e-3, 1e-2, 1e-1):
            for _ in range(20):
                dK = rng.standard_normal(h.K_D.shape) * eps * np.abs(h.K_D).max()
                assert acc.J_D(f, h.K_D + dK) >= J * (1 - 1e-12)
    # K_D is the same formula on both halves; f_E flips sign with Omega0'
    a, b = fig6.intervals
    assert np.allclose(a.K_D, b.K_D) and np.allclose(a.f_E_bar, -b.f_E_bar)


def test_steady_disturbance_response_matches_eq_56(fig6):
    # integrate x' = F_0 x + [H_F + B K_D; 0] f from 0 by the exact (Van Loan) exponential,
    # independent of the Schur complement: [L_y | 0] x(T) -> y_bar_f0 of eq. (56)
    acc, f = fig6.intervals[0].accommodation, fig6.intervals[0].f_E_bar
    n = len(acc.F0)
    g = np.concatenate([(acc.H_F + acc.B @ acc.K_D) @ f, np.zeros(n - fig6.model.n_M)])
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = acc.F0, g
    T = 40.0 / abs(acc.max_re_F0)                       # e^-40: the transient is gone
    x = scipy.linalg.expm(M * T)[:n, n]
    y = acc.L_y @ x[:fig6.model.n_M]
    assert np.allclose(y, acc.y_f0(f), rtol=1e-6, atol=1e-9 * np.abs(y).max())


def test_closed_loop_matrix_matches_direct_plant_and_observer(fig6):
    # eq. (41)-(42) against a direct assembly in [z_e; eta_hat] with f_E = 0:
    # z' = A z + B (K_C eta_hat_C + K_D eta_hat_f), eta_hat' = A_EE eta_hat + B_E u + K_E (C_E eta_hat - C z)
    m = fig6.model
    h = fig6.intervals[0]
    t = 1.3
    Om, K_C, K_E, K_D = h.Omega0_at(t), h.K_C_at(t), h.K_E_at(t), h.K_D
    n_M, n_E, n_C, n_O = m.n_M, m.n_E, m.n_C, m.n_O
    Ksel = np.zeros((m.p, n_E))
    Ksel[:, :n_C] = K_C
    Ksel[:, n_C + n_O:] = K_D
    M = np.block([[m.A(Om), m.B @ Ksel],
                  [-K_E @ m.C, m.A_EE(Om) + m.B_E @ Ksel + K_E @ m.C_E]])
    # e = eta_E - eta_hat with eta_E = [z_C; z_O; 0]
    T = np.zeros((n_M + n_E, n_M + n_E))
    T[:n_C, :n_C] = np.eye(n_C)                                          # z_C
    T[n_C:n_C + n_C + n_O, :n_C + n_O] = np.eye(n_C + n_O)               # e_C, e_O
    T[n_C:n_C + n_E, n_M:] -= np.eye(n_E)                                # - eta_hat
    T[n_C + n_E:, n_C:n_M] = np.eye(n_M - n_C)                           # z_U
    At = fig6.A_tilde(t, interval=0)
    assert np.allclose(At, T @ M @ np.linalg.inv(T), rtol=1e-9, atol=1e-9 * np.abs(At).max())


def test_separation_without_residual_modes(fig3):
    # n_R = n_O = 0: A_tilde_0 is block triangular, eig = eig(A_CC + B_C K_C) U eig(F_bar_E)
    m = fig3.model
    ev = np.sort_complex(np.linalg.eigvals(fig3.A_tilde_0))
    ref = np.sort_complex(np.concatenate([np.linalg.eigvals(m.A_CC(0.0) + m.B_C @ fig3.K_C_bar),
                                          np.linalg.eigvals(fig3.intervals[0].accommodation.F_E_bar)]))
    assert np.allclose(ev, ref, rtol=1e-8, atol=1e-8)


# ----------------------------------------------------------------------------- conditions
def test_condition_52_fails_for_single_actuator_without_observed_modes():
    s = scenario.load("paper-fig7", ["compensator.n_observed=0"])
    with pytest.raises(cp.DesignConditionError, match=r"condition \(52\)") as e:
        cp.design(s)
    assert e.value.condition == "52"
    assert isinstance(e.value, ScenarioError)


def test_condition_58_fails_without_an_observer(fig3):
    with pytest.raises(cp.DesignConditionError, match=r"condition \(58\)") as e:
        cp.accommodation(fig3.model, K_C_bar=fig3.K_C_bar, K_E_bar=np.zeros_like(fig3.K_E_bar))
    assert e.value.condition == "58"


def test_condition_61_fails_for_rank_deficient_B():
    # two actuators at the same station: B has rank p - 1
    s = scenario.load("paper-fig3", ["actuators.positions=[0.25, 0.25, 0.75, 1.0]"])
    with pytest.raises(cp.DesignConditionError, match=r"condition \(61\)") as e:
        cp.design(s)
    assert e.value.condition == "61"


def test_too_few_slope_stations_is_a_scenario_error():
    s = scenario.load("paper-fig3", ["compensator.Ly_positions=[1.0, 0.5, 0.25]"])
    with pytest.raises(ScenarioError, match="compensator.Ly_positions"):
        cp.design(s)


# ----------------------------------------------------------------------------- schedule
def test_schedule_interpolates_and_switches(fig6):
    sc = fig6.schedule
    a, b = fig6.intervals
    t0, t1, tf = sc.t_switch
    # at grid nodes the schedule returns the stored values
    k = 17
    assert np.array_equal(sc.K_C(a.t[k]), a.K_C[k])
    assert np.array_equal(sc.K_E(b.t[k]), b.K_E[k])
    # between nodes: linear interpolation
    tm = 0.5 * (a.t[k] + a.t[k + 1])
    assert np.allclose(sc.K_C(tm), 0.5 * (a.K_C[k] + a.K_C[k + 1]))
    assert np.allclose(sc.K_t(tm), 0.5 * (a.K_t[k] + a.K_t[k + 1]))
    assert np.allclose(sc.A_EE(tm), fig6.model.A_EE(float(fig6.maneuver.rate(tm))), atol=1e-6)
    # the switch: just before t1 the end of interval 1, at t1 the start of interval 2
    assert np.allclose(sc.K_E(t1 - 1e-12), a.K_E[-1], rtol=1e-6)
    assert np.array_equal(sc.K_E(t1), b.K_E[0])
    assert sc.interval(t1 - 1e-9) == 0 and sc.interval(t1) == 1
    # after t_f: algebraic gains, no accommodation
    assert np.array_equal(sc.K_C(tf + 0.1), fig6.K_C_bar)
    assert np.array_equal(sc.K_E(tf), fig6.K_E_bar)
    assert not np.any(sc.K_D(tf + 1.0)) and np.array_equal(sc.K_D(1.0), a.K_D)
    # raw stacks for compiled callbacks
    assert sc.K_C_stack.shape == (len(sc.t), fig6.model.p, fig6.model.n_C)
    assert sc.K_E_stack.shape == (len(sc.t), fig6.model.n_E, fig6.model.m)
    assert np.all(np.diff(sc.t) >= 0)


# ----------------------------------------------------------------------------- rigid body
def test_rigid_body_lqr(fig6):
    r = fig6.rigid
    c = scenario.load("paper-fig6").compensator
    A_r = np.array([[0.0, 1.0], [0.0, 0.0]]) + c.rigid_alpha * np.eye(2)
    K, _, _ = control.lqr(A_r, r.B_r, c.rigid_q * np.eye(2), c.rigid_r * np.eye(1))
    assert np.allclose(r.K_r, -K, rtol=1e-8)
    A_t = cp.rigid_translation_A(0.0, 0.0) + c.rigid_alpha * np.eye(4)
    K, _, _ = control.lqr(A_t, r.B_t, c.rigid_q * np.eye(4), c.rigid_r * np.eye(2))
    assert np.allclose(r.K_t_bar, -K, rtol=1e-8)
    # finite-time: ends at the algebraic gain at each t_h
    for h in fig6.intervals:
        assert np.allclose(h.K_t[-1], r.K_t_bar, rtol=1e-10)
    # eq. (3a): the Coriolis / centrifugal terms
    A = cp.rigid_translation_A(2.0, 0.5)
    assert np.allclose(A[2:, :2], [[4.0, 0.5], [-0.5, 4.0]]) and np.allclose(A[2:, 2:], [[0, 4.0], [-4.0, 0]])


def test_bench_design_is_fast():
    dt = cp.bench_design("paper-fig6", repeat=1)
    assert 0 < dt < 5.0      # target is well under 1 s; generous for a loaded CI machine


# ----------------------------------------------------------------------------- CLI
def _cli(argv):
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command", required=True)
    design_cli.add_parser(sub)
    args = p.parse_args(argv)
    args.func(args)


def test_design_cli_json(capsys):
    _cli(["design", "paper-fig6", "--json", "--no-search"])
    rep = json.loads(capsys.readouterr().out)
    for key in ("alpha", "beta", "stc_s", "alpha_opt", "max_riccati_deviation", "design_wall_s"):
        assert key in rep
    assert rep["alpha"] == 5.0 and rep["beta"] == 15.0
    assert rep["stc_s"] is None or rep["stc_s"] > 0
    assert rep["stc_s"] is not None or rep["stc_reason"]


def test_design_cli_riccati_demo(capsys):
    _cli(["design", "riccati-demo", "--json", "--set", "compensator.alpha=12"])
    rep = json.loads(capsys.readouterr().out)
    assert rep["case"] == "eq. (62)" and rep["max_riccati_deviation"] < 0.005


def test_design_cli_user_mistakes_are_scenario_errors(capsys):
    with pytest.raises(ScenarioError, match="compensator.alpha"):
        _cli(["design", "paper-fig6", "--set", "compensator.alpha=-1"])
    with pytest.raises(cp.DesignConditionError):
        _cli(["design", "paper-fig7", "--set", "compensator.n_observed=0", "--no-search"])


def test_zero_order_prediction_matches_the_simulated_fig6_residual():
    # eq. (51): the designed K_D leaves ~0.019 ft at the tip; the closed-loop runs settle there
    # (tests/test_closedloop.py); accommodation cuts the unaccommodated 0.22 ft by ~10x.
    from mjslew.control import compensator
    from mjslew import scenario
    from mjslew.units import FT
    d = compensator.design(scenario.load("paper-fig6"))
    with_kd, without = abs(compensator.zero_order_tip(d)), abs(compensator.zero_order_tip(d, accommodation=False))
    assert 0.015 * FT < with_kd < 0.022 * FT
    assert without > 8 * with_kd
