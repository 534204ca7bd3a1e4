"""The compiled design path: DOP853 in numba vs scipy's solve_ivp, algebraic limits, caches.

The compiled integrator (:mod:`mjslew.control.dop853`) transcribes scipy's DOP853 step,
error norm, step control, initial step and dense output; so the two paths are compared
here on every Riccati DE of the paper-fig6 design, and the compiled one alone against
independent truth (closed forms and ``scipy.linalg.solve_continuous_are``; more closed
forms in test_riccati.py, parametrized over both methods).
"""
import dataclasses

import numpy as np
import pytest
import scipy.linalg

from mjslew.control import compensator as cp
from mjslew.control import dop853
from mjslew.control import riccati
from mjslew.errors import DesignConditionError
from mjslew.model import quasimodal
from mjslew import scenario

# Compiled vs scipy.  Both run DOP853 at rtol = 1e-9 with the same atol; each one's global
# error against the true solution stays within ~10 rtol over these horizons (see
# test_riccati.py), so two correct implementations of *any* 8th-order method agree to
# 2 x 10 rtol = 2e-8 of the solution's scale.  (The same algorithm gives ~1e-13: the step
# sequences coincide and only round-off differs, but a step accepted on one CPU and
# rejected on another by round-off would move it to ~rtol, so that is not asserted.)
RTOL_PATHS = 2e-8
# Same step control: right-hand-side counts agree; a borderline step decided differently
# by round-off shifts the count by a few steps out of ~150-300, far below the 10 % that a
# different safety factor, error exponent or error norm moves it.
NFEV_REL = 0.02
# Converged finite-time solution vs the ARE: integrator error (~10 rtol) plus the remaining
# end-condition transient exp(-2 sigma T) < 1e-12 for the horizons used (as test_riccati.py).
RTOL_ARE = 1e-6


def _scaled_diff(X, Y):
    return float(np.max(np.abs(X - Y)) / np.max(np.abs(Y)))


@pytest.fixture(scope="module")
def fig6_pair():
    s = scenario.load("paper-fig6")
    return cp.design(s, integrator="compiled"), cp.design(s, integrator="scipy")


@pytest.mark.parametrize("which", ["S", "P", "S_t"])
def test_compiled_design_des_match_scipy(fig6_pair, which):
    # eq. (19) controller, eq. (37a) observer, eq. (3a) rigid translation, both half-intervals
    fast, ref = fig6_pair
    for hf, hr in zip(fast.intervals, ref.intervals):
        a, b = getattr(hf, which), getattr(hr, which)
        assert np.array_equal(a.t, b.t)
        assert _scaled_diff(a.X, b.X) < RTOL_PATHS
        assert abs(a.nfev - b.nfev) <= NFEV_REL * b.nfev


def test_compiled_design_gains_match_scipy(fig6_pair):
    # what the loop uses: the gain schedule and K_D (eq. 60)
    fast, ref = fig6_pair
    for name in ("K_C_stack", "K_E_stack", "K_t_stack", "A_EE_stack"):
        assert _scaled_diff(getattr(fast.schedule, name), getattr(ref.schedule, name)) < RTOL_PATHS, name
    assert np.allclose(fast.K_D, ref.K_D, rtol=1e-12, atol=0.0)    # algebraic: no integrator inside
    assert fast.max_riccati_deviation == pytest.approx(ref.max_riccati_deviation, rel=RTOL_PATHS * 1e3)


def test_observer_continue_start_matches_scipy():
    # "continue": P(t_1-) of the first interval starts the second - the end value carries over
    s = scenario.load("paper-fig6")
    fast = cp.design(s, observer_start="continue", integrator="compiled")
    ref = cp.design(s, observer_start="continue", integrator="scipy")
    for hf, hr in zip(fast.intervals, ref.intervals):
        assert _scaled_diff(hf.P.X, hr.P.X) < RTOL_PATHS
    assert np.array_equal(fast.intervals[1].P.X[0], fast.intervals[0].P.X[-1])


def _random_spd(rng, n):
    X = rng.standard_normal((n, n))
    return X @ X.T + n * np.eye(n)


@pytest.mark.parametrize("n, seed", [(3, 0), (6, 1)])
def test_compiled_control_rde_converges_to_solve_continuous_are(n, seed):
    # time-invariant A: S(t) backward from S(T) = 0 -> the ARE of A + alpha I (independent oracle)
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, 2))
    Q, R = _random_spd(rng, n), _random_spd(rng, 2)
    alpha = 1.0
    S_are = scipy.linalg.solve_continuous_are(A + alpha * np.eye(n), B, Q, R)
    # closed-loop decay rate of S - S_are: 2 min|Re lambda(A* - B R^-1 B^T S_are)|
    rate = 2.0 * np.min(np.abs(np.linalg.eigvals(A + alpha * np.eye(n) - B @ np.linalg.solve(R, B.T @ S_are)).real))
    T = 30.0 / rate                                   # exp(-30) ~ 1e-13
    sol = riccati.solve_control_rde(A, B, Q, R, t_i=0.0, t_h=T, S_h=np.zeros((n, n)), alpha=alpha,
                                    t_eval=np.array([0.0, T]), method="compiled")
    assert _scaled_diff(sol.X[0], S_are) < RTOL_ARE
    assert np.array_equal(sol.X[-1], np.zeros((n, n)))      # the end condition, sampled exactly


def test_compiled_filter_rde_converges_to_solve_continuous_are():
    # the observer DE (37a) forward from P(0) = I -> the dual ARE, R_E = 2 I (not the paper's I)
    rng = np.random.default_rng(3)
    n, m = 5, 3
    A = rng.standard_normal((n, n))
    C = rng.standard_normal((m, n))
    Q_E, R_E, beta = _random_spd(rng, n), 2.0 * np.eye(m), 0.5
    P_are = scipy.linalg.solve_continuous_are((A + beta * np.eye(n)).T, C.T, Q_E, R_E)
    Acl = A + beta * np.eye(n) - P_are @ C.T @ np.linalg.solve(R_E, C)
    T = 30.0 / (2.0 * np.min(np.abs(np.linalg.eigvals(Acl).real)))
    sol = riccati.solve_filter_rde(A, C, Q_E, t_i=0.0, t_h=T, P_i=np.eye(n), beta=beta, R_E=R_E,
                                   t_eval=np.linspace(0.0, T, 5), method="compiled")
    assert _scaled_diff(sol.X[-1], P_are) < RTOL_ARE
    assert np.array_equal(sol.X[0], np.eye(n))


def test_rate_matrix_time_variation_matches_scipy():
    # A1 and A2 both nonzero, the observer (transposed) form, backward and forward: the
    # compiled RHS must build G(t) = G0 + Omega G1 + Omega^2 G2 exactly as the callable does
    rng = np.random.default_rng(7)
    n = 4
    A = riccati.RateMatrix(rng.standard_normal((n, n)), rng.standard_normal((n, n)),
                           0.3 * rng.standard_normal((n, n)), Omega0_dot=1.7, t_z=0.4)
    C = rng.standard_normal((2, n))
    t = np.linspace(0.0, 2.0, 81)
    kw = dict(t_i=0.0, t_h=2.0, P_i=np.eye(n), beta=0.7, t_eval=t)
    f = riccati.solve_filter_rde(A, C, np.eye(n), method="compiled", **kw)
    r = riccati.solve_filter_rde(A, C, np.eye(n), method="scipy", **kw)
    assert _scaled_diff(f.X, r.X) < RTOL_PATHS
    B = rng.standard_normal((n, 2))
    kw = dict(t_i=0.0, t_h=2.0, S_h=np.eye(n), alpha=0.7, t_eval=t)
    f = riccati.solve_control_rde(A, B, np.eye(n), np.eye(2), method="compiled", **kw)
    r = riccati.solve_control_rde(A, B, np.eye(n), np.eye(2), method="scipy", **kw)
    assert _scaled_diff(f.X, r.X) < RTOL_PATHS
    # a general callable has no compiled form
    with pytest.raises(ValueError, match="RateMatrix"):
        riccati.solve_control_rde(lambda s: A(s), B, np.eye(n), np.eye(2), method="compiled", **kw)


def test_finite_escape_is_reported_with_its_time():
    # dP/dt = -P^2 (a = 0, c = 1, q_E = 0) from P(0) = -10: P = -10 / (1 - 10 t) escapes at t = 0.1
    with pytest.raises(DesignConditionError, match=r"failed at t = 0\.1 s"):
        riccati.solve_filter_rde([[0.0]], [[1.0]], [[0.0]], t_i=0.0, t_h=1.0, P_i=np.array([[-10.0]]),
                                 method="compiled")


def test_integrator_counts_evaluations_as_scipy():
    # first derivative, initial-step probe, 12 per step tried, 3 per dense output
    G = np.array([[-1.0]])
    Z = np.zeros((1, 1))
    Y, nfev, status, t_end = dop853.integrate(G, Z, Z, np.array([[1.0]]), Z, 1.0, 0.0, 0.0, np.array([1.0]),
                                              0.0, 1.0, np.array([1.0]), 1e-9, 1e-12)
    assert status == dop853.STATUS_OK and t_end == 1.0
    assert (nfev - 2) % 12 == 3                       # one dense output, only at the last step
    # linear dX/dt = 1 - 2 X, X(0) = 1: X = (1 + e^-2t) / 2
    assert Y[0, 0] == pytest.approx(0.5 * (1.0 + np.exp(-2.0)), rel=1e-9)


# ----------------------------------------------------------------------------- caches
def test_quasimodal_cache_keyed_by_its_inputs():
    s = scenario.load("paper-fig6")
    a = quasimodal.from_scenario(s, n_modes=7)
    assert quasimodal.from_scenario(scenario.load("paper-fig6"), n_modes=7) is a
    # the controller, its weights and the maneuver are not inputs: same object
    for over in (["compensator.alpha=7.0"], ["compensator.q_weight=3.0"], ["maneuver.angle_deg=30.0"]):
        assert quasimodal.from_scenario(scenario.load("paper-fig6", over), n_modes=7) is a, over
    # the structure, the damping and the devices are
    stiff = quasimodal.from_scenario(scenario.load("paper-fig6", [f"beam.EI={2.0 * s.beam.EI!r}"]), n_modes=7)
    assert stiff is not a
    assert stiff.omega == pytest.approx(np.sqrt(2.0) * a.omega, rel=1e-12)   # omega ~ sqrt(EI)
    damped = quasimodal.from_scenario(scenario.load("paper-fig6", ["beam.zeta=0.02"]), n_modes=7)
    assert damped is not a and damped.modes is a.modes           # same FE solution, new D_bar
    assert not np.array_equal(damped.D_bar, a.D_bar)
    moved = quasimodal.from_scenario(scenario.load("paper-fig6", ["actuators.positions=[0.3, 0.5, 0.75, 1.0]"]),
                                     n_modes=7)
    assert moved is not a and not np.array_equal(moved.E_e_star, a.E_e_star)
    assert quasimodal.from_scenario(s, n_modes=6) is not a


def test_cached_model_cannot_be_corrupted():
    qm = quasimodal.from_scenario(scenario.load("paper-fig6"), n_modes=7)
    arrays = {f.name: getattr(qm, f.name) for f in dataclasses.fields(qm)
              if isinstance(getattr(qm, f.name), np.ndarray)}
    assert {"K_bar", "Lambda", "E_e_star", "C_e_star", "Psi_bar"} <= set(arrays)
    for name, a in arrays.items():
        with pytest.raises(ValueError):
            a.flat[0] = 1.0                           # read-only, so a caller cannot edit the cache
    with pytest.raises(ValueError):
        qm.modes.Phi[0, 0] = 1.0
    # derived matrices are fresh copies: editing one leaves the model as it was
    A0 = qm.A0
    A0[:] = 0.0
    assert np.any(qm.A0 != 0.0)


def test_design_sweep_reuses_the_plant_model():
    s = scenario.load("paper-fig6")
    d1 = cp.design(s)
    d2 = cp.design(scenario.load("paper-fig6", ["compensator.alpha=6.0"]))
    assert d1.model.qm is d2.model.qm
    assert not np.allclose(d1.K_C_bar, d2.K_C_bar)      # and the controller did change


def test_tableau_is_scipys_element_for_element():
    # dop853_tableau is written out so that a design does not import scipy.integrate; a
    # mistyped coefficient would still give a convergent but different method, so compare
    # exactly (parsed literals, no arithmetic: equality is the right test here)
    from scipy.integrate import DOP853
    from mjslew.control import dop853_tableau as T
    assert T.N_STAGES == DOP853.n_stages and T.ERROR_ESTIMATOR_ORDER == DOP853.error_estimator_order
    for name in ("A", "B", "C", "E3", "E5", "D", "A_EXTRA", "C_EXTRA"):
        ours, theirs = getattr(T, name), np.asarray(getattr(DOP853, name), dtype=float)
        assert ours.shape == theirs.shape and np.array_equal(ours, theirs), name


@pytest.mark.parametrize("n", [1, 3, 4, 5, 8, 10])
def test_blocked_rhs_equals_the_riccati_form(n):
    # the register-blocked right-hand side (blocks of 4 plus a remainder) against the form
    # sigma (Q + X G + G^T X - X M X) in NumPy, for sizes with and without a remainder;
    # 1e-12 of the scale: a few ulps of n-term sums (a wrong index or block edge is O(1))
    rng = np.random.default_rng(n)
    X = rng.normal(size=(n, n)); X = X + X.T
    G0, G1, G2 = (rng.normal(size=(n, n)) for _ in range(3))
    Q = rng.normal(size=(n, n)); Q = Q + Q.T
    M = rng.normal(size=(n, n)); M = M @ M.T
    om_dot, t_z, t, sigma = 0.7, 0.2, 1.3, -1.0
    iu = np.triu_indices(n)
    out = np.empty(len(iu[0]))
    scratch = [np.empty((n, n)) for _ in range(4)]
    dop853._rhs(t, X[iu], out, n, G0, G1, G2, Q, M, sigma, om_dot, t_z, *scratch)
    Om = om_dot * (t - t_z)
    G = G0 + Om * G1 + Om**2 * G2
    ref = sigma * (Q + X @ G + G.T @ X - X @ M @ X)
    assert np.max(np.abs(out - ref[iu])) < 1e-12 * np.max(np.abs(ref))


def test_unpack_restores_symmetric_matrices_in_either_order():
    rng = np.random.default_rng(0)
    n, k = 5, 7
    Xs = rng.normal(size=(k, n, n)); Xs = Xs + Xs.transpose(0, 2, 1)
    iu = np.triu_indices(n)
    Y = np.stack([X[iu] for X in Xs])
    assert np.array_equal(dop853.unpack(Y, n, False), Xs)          # a copy, no arithmetic
    assert np.array_equal(dop853.unpack(Y, n, True), Xs[::-1])
    assert dop853.unpack(Y, n, True).flags.c_contiguous


# ------------------------------------------------------------------ gains from packed rows
# G X_k summed in one fixed order (dop853.packed_product) against numpy's BLAS product of the
# unpacked X: the same n-term sums in different orders, so they agree to ~n eps of
# |G| |X|; entries here are up to ~1e3 with n <= 10, 1e-13 of the scale is ~100x that.
RTOL_PRODUCT = 1e-13


@pytest.mark.parametrize("transpose", [False, True])
def test_packed_products_equal_the_products_of_the_unpacked_solution(fig6_pair, transpose):
    fast, ref = fig6_pair
    for h, hr in zip(fast.intervals, ref.intervals):
        for sol in (h.S, h.P, hr.S, hr.P):          # compiled (packed rows) and scipy (full X)
            rng = np.random.default_rng(7)
            G = rng.standard_normal((5, sol.n))
            got = sol.times(G, transpose=transpose)
            X = sol.X
            want = np.einsum("ij,tjk->tki" if transpose else "ij,tjk->tik", G, X)
            assert got.shape == want.shape
            assert _scaled_diff(got, want) < RTOL_PRODUCT
            # the same bits whether or not X was unpacked first (one arithmetic)
            again = riccati.RiccatiSolution(sol.t, sol.X_bar, sol.nfev, X=X).times(G, transpose=transpose)
            assert np.array_equal(got, again)
            # a strided out array gets the same values
            out = np.empty((got.shape[0],) + got.shape[2:] + got.shape[1:2]).transpose(0, 2, 1)
            assert np.array_equal(sol.times(G, transpose=transpose, out=out), got)


def test_observer_tables_are_eqs_28_31_36_at_the_grid_points(fig6_pair):
    fast, _ = fig6_pair
    sc, m = fast.schedule, fast.model
    n_t = len(sc.t)
    P_tab, M_T = np.empty((n_t, m.n_E, m.n_E)), np.empty((n_t, m.n_E, m.n_E))
    sc.observer_tables(P_tab, M_T)
    P = np.concatenate([h.P.X for h in fast.intervals])
    assert np.array_equal(P_tab, P)                                     # eq. (37a) as solved
    K_E = -0.5 * P @ m.C_E.T                                            # eq. (36)
    A_EE = np.stack([m.A_EE(float(w)) for w in sc.Omega0])              # eq. (28), exact per sample
    assert _scaled_diff(sc.K_E_stack, K_E) < RTOL_PRODUCT
    assert np.allclose(sc.K_E_bar, -0.5 * sc.P_bar @ m.C_E.T, rtol=RTOL_PRODUCT)   # eq. (70a)
    assert _scaled_diff(np.transpose(M_T, (0, 2, 1)), A_EE + K_E @ m.C_E) < RTOL_PRODUCT   # eq. (31)
    assert _scaled_diff(sc.A_EE_stack, A_EE) < RTOL_PRODUCT
    # K_E at t_1 is the second interval's first sample (t_1 is on both grids)
    k1 = len(fast.intervals[0].t)
    assert np.array_equal(sc.K_E_stack[k1], fast.intervals[1].K_E[0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ranged_matvec_is_the_dense_one_bit_for_bit(seed):
    # the compensator step reduces y_m with -C_E^T / 2 over each row's nonzero columns only;
    # skipped terms are exact zeros, so the sums equal the dense ones exactly (finite x).
    # Rows with mixed, empty and full ranges, n_out not a multiple of the 4-row block.
    from mjslew.control import fastcb
    rng = np.random.default_rng(seed)
    n_out, n_in = 11, 29
    A = rng.standard_normal((n_out, n_in))
    for i in range(n_out):
        lo, hi = sorted(rng.integers(0, n_in + 1, 2))
        A[i, :lo] = 0.0
        A[i, hi:] = 0.0
    A[3] = 0.0                                                   # an empty row
    x = rng.standard_normal(n_in)
    ranges = []
    for row in A:
        nz = np.flatnonzero(row)
        ranges += [nz[0], nz[-1] + 1] if len(nz) else [n_in, 0]
    F = np.concatenate([np.ascontiguousarray(A.T).reshape(-1), x, np.zeros(n_out), np.zeros(n_out)])
    I = np.array(ranges, dtype=np.int64)
    at, xo, o1, o2 = 0, A.size, A.size + n_in, A.size + n_in + n_out
    fastcb._mv_acc(F, at, n_out, n_in, xo, o1)
    fastcb._mv_acc_rows(F, at, n_out, n_in, xo, o2, I, 0)
    assert np.array_equal(F[o1:o1 + n_out], F[o2:o2 + n_out])
    assert np.allclose(F[o2:o2 + n_out], A @ x, rtol=1e-13, atol=1e-13)
