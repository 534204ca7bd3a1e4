"""Spillover diagnostics (mjslew.analysis.spillover) against independent truth.

* energy: MuJoCo's own kinetic + potential energy of a free vibration (mjENBL_ENERGY) and the
  matrix form 1/2 q'^T M q' + 1/2 q^T K q against the sum of modal energies (Parseval);
* rates: the exact backward difference against MuJoCo's qvel, for every allowed integrator;
* spillover indices: a hand-computed two-mode case, MuJoCo's actuator moments and tendon
  coefficients against the hand formula of a planar chain, a sensor at a residual mode's
  slope node;
* linearisation: the open-loop eigenvalues of mjd_transitionFD against the integrator's own
  modal recurrence and against exp(lambda dt);
* closed loop: the linear prediction against MuJoCo flown by the compensator, step by step;
  paper-fig6 predicted stable, paper-fig7 (diverges on MuJoCo at 0.2257 s: docs/claims.md,
  tests/plants/test_claims.py) predicted unstable.
"""
import math

import mujoco
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from mjslew import maneuvers, scenario
from mjslew.analysis import spillover as sp
from mjslew.control.compensator import design
from mjslew.control.runtime import Runtime
from mjslew.model import mjcf
from mjslew.plants.mujoco import SensorMap, measurement


@pytest.fixture(scope="module")
def fig6_chain():
    s = scenario.load("paper-fig6")
    return s, mjcf.build(s)


@pytest.fixture(scope="module")
def fig7_design():
    return design(scenario.load("paper-fig7"))


# --------------------------------------------------------------------------------------------
# energy
# --------------------------------------------------------------------------------------------

def test_modal_energies_sum_to_mujocos_own_energy_of_a_free_vibration():
    """All modes: sum E_i = MuJoCo's kinetic + spring energy (independent: MuJoCo's mj_energy*)."""
    s = scenario.load("paper")
    ch = mjcf.build(s, with_damping=False)
    m = ch.model
    m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    sm = sp.spillover_modes(ch, s.model.n_modes)
    d = mujoco.MjData(m)
    # hinge angles of 1e-4 rad, at rest: zero momentum, which the free chain keeps; the rest
    # modes then describe the motion to O(a^2) (geometric nonlinearity: measured relative
    # error 3.8e-7 at a = 1e-4, 1.6e-5 at 1e-3, 1.8e-3 at 1e-2 - it scales as a^2)
    d.qpos[3:] = 1e-4 * np.random.default_rng(0).standard_normal(m.nv - 3)
    # 2e-6: 5x the measured O(a^2) error; a factor 2 on either energy term is 10^5 x larger
    REL = 2e-6
    M, K = sm.M, sm.K
    for _ in range(60):                    # 60 x 5 steps = 0.31 s: every mode swaps T and V
        mujoco.mj_forward(m, d)
        E = sp.modal_energy(sm, d.qpos[None], d.qvel[None])[0]
        e_mj = float(d.energy.sum())
        e_mat = 0.5 * d.qvel @ M @ d.qvel + 0.5 * d.qpos @ K @ d.qpos
        assert E.sum() == pytest.approx(e_mj, rel=REL)
        assert E.sum() == pytest.approx(e_mat, rel=REL)
        mujoco.mj_step(m, d, 5)
    # the vibration is spread over the modes (not a test that one mode could pass)
    assert np.count_nonzero(E > 1e-3 * E.max()) >= 8


def test_a_pure_mode_lands_in_that_mode_only(fig6_chain):
    _, ch = fig6_chain
    sm = sp.spillover_modes(ch, 7)
    j, a, b = 9, 2e-3, -0.3                      # residual mode 10, amplitude [kg^1/2 m], rate
    E = sp.modal_energy(sm, a * sm.Phi[:, j][None], b * sm.Phi[:, j][None])[0]
    # closed form 1/2 (b^2 + omega^2 a^2); others zero to round-off of the 16 x 16 solve
    assert E[j] == pytest.approx(0.5 * (b * b + (sm.omega[j] * a) ** 2), rel=1e-12)
    assert np.delete(E, j).max() < 1e-20 * E[j] + 1e-30
    peak, post, _ = sp.energy_fractions(np.array([0.0, 1.0, 2.0]), np.vstack([E, E, E]), 7, tf=0.5)
    assert peak == pytest.approx(1.0) and post == pytest.approx(1.0)


def test_energy_fractions_by_hand():
    t = np.arange(5.0)
    E = np.array([[0, 0], [2, 1], [4, 0], [1, 1], [1, 3]], dtype=float)   # [modeled, residual]
    peak, post, peak_J = sp.energy_fractions(t, E, 1, tf=2.0)
    assert peak == 3 / 4                       # max E_R = 3 over max E = 4
    assert post == pytest.approx(2 / 3)        # trapezoids over t = 3, 4: (1+3)/2 / ((2+4)/2)
    assert peak_J == 3.0
    nan_post = sp.energy_fractions(t, E, 1, tf=10.0)[1]
    assert math.isnan(nan_post)


@pytest.mark.parametrize("integrator", ["euler", "implicitfast", "implicit"])
def test_rates_from_per_step_positions_are_exact(integrator):
    s = scenario.load("paper-fig6", [f"mujoco.integrator='{integrator}'"])
    ch = mjcf.build(s)
    m = ch.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    Q, V = [d.qpos.copy()], [d.qvel.copy()]
    for _ in range(300):
        d.ctrl[:] = rng.standard_normal(m.nu)
        mujoco.mj_step(m, d)
        Q.append(d.qpos.copy())
        V.append(d.qvel.copy())
    Q, V = np.array(Q), np.array(V)
    v, how = sp.qvel_from_qpos(Q, m.opt.timestep, m.opt.timestep)
    assert how == "exact"
    # round-off of q_{k+1} - q_k: a few eps |q| / dt
    assert np.abs(v - V).max() <= 64 * np.finfo(float).eps * np.abs(Q).max() / m.opt.timestep
    assert np.abs(V).max() > 1e-3                # it moved
    _, how = sp.qvel_from_qpos(Q[::5], 5 * m.opt.timestep, m.opt.timestep)
    assert how == "differenced"


# --------------------------------------------------------------------------------------------
# spillover indices
# --------------------------------------------------------------------------------------------

def test_indices_of_a_hand_computed_two_mode_case():
    Phi, B, C, w = np.eye(2), np.array([[3.0], [4.0]]), np.array([[1.0, 2.0]]), np.array([1.0, 2.0])
    assert sp.spillover_index(Phi, B, 1) == pytest.approx(4 / 3)
    assert sp.observation_index(Phi, C, 1) == pytest.approx(2.0)
    # C_R B_R / w_R^2 = 2 * 4 / 4 = 2 against C_M B_M / w_M^2 = 1 * 3 / 1 = 3
    assert sp.residual_flexibility(Phi, w, B, C, 1) == pytest.approx(2 / 3)
    assert sp.spillover_index(Phi, B, 2) == 0.0          # no residual modes


def _link_of(chain, s):
    """Number of hinges inboard of arc length s: the link holding s (planar chain)."""
    return int(np.count_nonzero(chain.hinge_s <= s + 1e-12))


def test_mujoco_wiring_of_actuators_and_sensors_is_the_planar_chain_formula(fig6_chain):
    s, ch = fig6_chain
    L = ch.hb.L
    B = sp.actuator_columns(ch)
    for i, a in enumerate(s.actuators.positions):
        k = _link_of(ch, a * L)
        want = np.zeros(ch.model.nv)
        want[2] = 1.0                               # a torque on link k turns hub_theta ...
        want[3:3 + k] = 1.0                         # ... and every hinge inboard of it
        assert np.array_equal(B[:, i], want), a
    C = sp.sensor_rows(ch)
    Cabs = sp.sensor_rows(ch, relative=False)
    for r, p in enumerate(s.sensors.positions):
        k = _link_of(ch, p * L)
        want = np.zeros(ch.model.nv)
        want[3:3 + k] = 1.0
        assert np.array_equal(C[r], want), p
        want[2] = 1.0
        assert np.array_equal(Cabs[r], want), p


def test_a_sensor_at_a_residual_slope_node_sees_less_of_it():
    """8 links, 7 modeled modes: mode 8 is the only residual one; a single sensor on the link
    where mode 8's hub-relative angle is smallest sees less of it than one where it is largest,
    and the index equals the hand value |angle_8| / ||angles_1..7|| on that link."""
    base = scenario.load("paper", ["mujoco.links=8", "model.n_modes=7"])
    ch = mjcf.build(base)
    sm = sp.spillover_modes(ch, 7)
    ang = np.cumsum(sm.Phi_b, axis=0)             # (links, modes): link i angle, relative to the hub
    mids = (np.r_[ch.hinge_s[1:], ch.hb.L] + ch.hinge_s) / 2 / ch.hb.L
    node, anti = int(np.argmin(np.abs(ang[:, 7]))), int(np.argmax(np.abs(ang[:, 7])))
    idx = {}
    for link in (node, anti):
        s = scenario.load("paper", ["mujoco.links=8", "model.n_modes=7", f"sensors.positions=[{mids[link]}]"])
        c = mjcf.build(s)
        cm = sp.spillover_modes(c, 7)
        idx[link] = sp.observation_index(cm.Phi, sp.sensor_rows(c), 7)
        hand = abs(ang[link, 7]) / np.linalg.norm(ang[link, :7])
        # same chain geometry and stiffness (calibration is deterministic); 1e-9 covers the
        # eigenvector round-off of two separate builds
        assert idx[link] == pytest.approx(hand, rel=1e-9)
    assert idx[node] < 0.5 * idx[anti]


# --------------------------------------------------------------------------------------------
# linearisation and closed loop
# --------------------------------------------------------------------------------------------

def test_open_loop_eigenvalues_are_the_chain_modes_under_the_integrator(fig6_chain):
    s, ch = fig6_chain
    m = ch.model
    sm = sp.spillover_modes(ch, 7)
    A, *_ = sp.linearise_truth(ch, np.zeros(m.nq), np.zeros(m.nv), np.zeros(m.nu))
    ev = np.linalg.eigvals(A)
    h, z, w = m.opt.timestep, s.beam.zeta, sm.omega
    # semi-implicit Euler with the (explicit) tendon dampers, per mode x'' + 2 zeta w x' + w^2 x = 0:
    # v+ = v + h(-w^2 x - 2 zeta w v), x+ = x + h v+  ->  z^2 - (2 - 2 zeta w h - w^2 h^2) z + (1 - 2 zeta w h)
    scheme = np.concatenate([np.roots([1.0, -(2 - 2 * z * wi * h - (wi * h) ** 2), 1 - 2 * z * wi * h])
                             for wi in w] + [np.ones(6)])     # 3 rigid dofs: double root at 1 each
    cost = np.abs(scheme[:, None] - ev[None, :])
    r, c = linear_sum_assignment(cost)
    err = cost[r, c]
    # elastic: centred FD of one step, measured <= 4.4e-12; rigid: a Jordan block splits FD
    # error delta into sqrt(delta) (measured 0 here), so 1e-5
    assert err[:-6].max() < 1e-9
    assert err[-6:].max() < 1e-5
    # and against exp(lambda h) of the damped modes where the step resolves them (w h < 0.1):
    # a first-order scheme's one-step error, bounded by (w h)^2 / 2
    lam = -z * w + 1j * w * np.sqrt(1 - z * z)
    for wi, li in zip(w, lam):
        if wi * h < 0.1:
            for target in (np.exp(li * h), np.exp(np.conj(li) * h)):
                assert np.min(np.abs(ev - target)) < 0.5 * (wi * h) ** 2
    # the mutation check this test is for: a factor 2 on the stiffness moves mode 1 by 1e-3
    assert np.min(np.abs(ev - np.exp(lam[0] * math.sqrt(2) * h))) > 100 * 0.5 * (w[0] * h) ** 2


def test_compensator_maps_are_exactly_its_step(fig6_design, fig6_chain):
    s, ch = fig6_chain
    dt = ch.timestep
    rt = Runtime(fig6_design, dt=dt)
    man = maneuvers.from_scenario(s)
    rng = np.random.default_rng(5)
    for t in (man.t1, man.tf + dt, 0.3):
        F, G, H, J = sp.compensator_maps(rt, t, t + dt)
        nE, m = rt.n_E, rt.m
        z, y = rng.standard_normal(F.shape[0]), rng.standard_normal(G.shape[1])
        rt.reset()
        rt.eta = z[:nE]
        rt.previous_step = (t, z[nE:nE + m], z[nE + m:])
        u = rt.step(t + dt, y)
        _, ym, ue = rt.previous_step
        z_new = np.concatenate([rt.eta, ym, ue])
        # linear (no affine part, no hidden state): agreement to the round-off of gains ~1e4
        scale_z = np.abs(F).sum(1) + np.abs(G).sum(1)
        scale_u = np.abs(H).sum(1) + np.abs(J).sum(1)
        assert np.all(np.abs(F @ z + G @ y - z_new) <= 1e-12 * scale_z + 1e-300)
        assert np.all(np.abs(H @ z + J @ y - u) <= 1e-12 * scale_u + 1e-300)
    # the probe works on a copy: the runtime's own state is what it was
    rt.reset()
    before = rt.F.copy()
    sp.compensator_maps(rt, man.tf + dt, man.tf + 2 * dt)
    assert np.array_equal(rt.F, before)


def test_closed_loop_prediction_equals_mujoco_flown_by_the_compensator(fig6_design, fig6_chain):
    """After t_f: the closed-loop matrix propagated 500 steps against MuJoCo + Runtime.step
    (the Python callback's sequence: sensors of the state, step, controls, integrate)."""
    s, ch = fig6_chain
    m = ch.model
    dt = m.opt.timestep
    man = maneuvers.from_scenario(s)
    rt = Runtime(fig6_design, dt=dt)
    t = man.tf + dt
    Ar, Br, Cy = sp.truth_maps(ch, man, t, I_C=s.inertia_cm)
    Mcl = sp.closed_loop_matrix(Ar, Br, Cy, *sp.compensator_maps(rt, t, t + dt))
    rng = np.random.default_rng(1)
    nv, nE, mm = m.nv, rt.n_E, rt.m
    xi0 = 1e-6 * rng.standard_normal(2 * nv)
    z0 = 1e-6 * rng.standard_normal(Mcl.shape[0] - 2 * nv)
    thf = float(man.angle(t))
    q0, v0 = sp.rigid_nominal(ch, thf, 0.0)
    T = sp.rotating_frame(ch, thf, 0.0)
    dx = T @ xi0
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.time = q0 + dx[:nv], v0 + dx[nv:], t
    rt.reset()
    rt.eta = z0[:nE]
    rt.previous_step = (t - dt, z0[nE:nE + mm], z0[nE + mm:])
    sm = SensorMap(m, ch.sen_names)
    acts = [m.actuator(n).id for n in ("T1", "T2", "T3") + tuple(ch.act_names)]
    w = np.concatenate([xi0, z0])
    worst = 0.0
    for _ in range(500):
        mujoco.mj_step1(m, d)
        d.ctrl[acts] = rt.step(d.time, measurement(sm, d, thf, 0.0))
        mujoco.mj_step2(m, d)
        w = Mcl @ w
        xi = np.linalg.solve(T, np.concatenate([d.qpos - q0, d.qvel - v0]))
        worst = max(worst, np.linalg.norm(xi - w[:2 * nv]) / np.linalg.norm(w[:2 * nv]))
    # measured 4.4e-6, independent of the amplitude (1e-8..1e-4): the FD error of A, amplified
    # by the loop gains; 1e-4. A one-step shift of the compensator (z_k for z_{k-1}) gives O(1).
    assert worst < 1e-4


class _Shifted:
    """The same maneuver turned by a constant angle: a uniformly rotated world."""

    def __init__(self, man, dtheta):
        self.man, self.dtheta = man, dtheta
        self.t0, self.tf, self.t1 = man.t0, man.tf, man.t1

    def angle(self, t):
        return self.man.angle(t) + self.dtheta

    def rate(self, t):
        return self.man.rate(t)

    def accel(self, t):
        return self.man.accel(t)


def test_frozen_plant_at_t1_is_frame_invariant(fig6_chain):
    """In the commanded frame the frozen plant does not depend on where the slew points."""
    s, ch = fig6_chain
    man = maneuvers.from_scenario(s)
    a = sp.truth_maps(ch, man, man.t1, I_C=s.inertia_cm)
    b = sp.truth_maps(ch, _Shifted(man, 1.0), man.t1, I_C=s.inertia_cm)
    for x, y in zip(a, b):
        # measured: A 1.8e-8 of max|A| = 1.2e3 (1e-11 relative), B 1e-10, C_y 2e-10 (FD round-off,
        # 1e-16 / 1e-6); 1e-7 relative to each matrix's scale
        assert np.abs(x - y).max() < 1e-7 * np.abs(x).max()
    # the mutation it guards against: without the frame change, the measurement of the
    # world-frame state turns with the slew (its slide columns change by O(1))
    th, W = float(man.angle(man.t1)), float(man.rate(man.t1))

    def world_Cy(dth):
        _, _, Cs, _ = sp.linearise_truth(ch, *sp.rigid_nominal(ch, th + dth, W), np.zeros(ch.model.nu))
        return sp.measurement_jacobian(ch, th + dth, W) @ np.vstack([Cs, np.eye(2 * ch.model.nv)])
    assert np.abs(world_Cy(0.0) - world_Cy(1.0)).max() > 0.1


def test_fig6_predicted_stable_and_fig7_unstable(fig6_design, fig7_design, fig6_chain):
    """paper-fig6 flies on MuJoCo (tests/plants/test_closedloop.py); paper-fig7 diverges
    (0.37 s on its 48-link chain, tests/plants/test_claims.py).  The predicted radii say the
    same, after t_f and frozen at t_0+ and t_1.  Radii are per physics step (0.115 ms at 48
    links), so the margins are stated as growth rates ln(rho)/dt, which do not depend on the
    step: fig6 -1.8 to -2.2 1/s, fig7 +26 to +61 1/s (at 16 links and 1.04 ms: +56 after t_f,
    the same physics), against an FD error of the radius below 1e-9 (< 1e-5 1/s)."""
    s6, ch6 = fig6_chain
    s7 = scenario.load("paper-fig7")
    ch7 = mjcf.build(s7)
    r6 = sp.stability(ch6, Runtime(fig6_design, dt=ch6.timestep), maneuvers.from_scenario(s6), I_C=s6.inertia_cm)
    r7 = sp.stability(ch7, Runtime(fig7_design, dt=ch7.timestep), maneuvers.from_scenario(s7), I_C=s7.inertia_cm)
    for k in ("post", "t1", "t0"):
        assert r6[f"spectral_radius_{k}"] < 1.0 and r6[f"growth_rate_{k}_per_s"] < -1.0, k
        assert r7[f"spectral_radius_{k}"] > 1.0 and r7[f"growth_rate_{k}_per_s"] > 10.0, k
    # growth at t_0+: ~60 1/s, which from round-off-sized seeds reaches MuJoCo's limits in a
    # fraction of a second (it diverged at 0.23 s); e-folding time below 0.05 s
    assert r7["growth_rate_t0_per_s"] > 20.0


def test_open_loop_has_no_loop_to_predict():
    s = scenario.load("paper-fig2")
    row = sp.scenario_diagnostics(s)
    assert set(row) == set(sp.ROW_KEYS)
    assert math.isnan(row["spectral_radius_post"]) and row["predicted_stable_post"] is None


def test_diagnostics_row_of_a_short_closed_loop_run():
    from mjslew.run import run
    s = scenario.load("paper-fig6", ["maneuver.post_s=0.5"])
    ch_dt = mjcf.build(s).timestep
    res = run(s, ("mujoco",), keep_qpos=True, output_dt=ch_dt)
    row = sp.diagnostics(res)
    assert set(row) == set(sp.ROW_KEYS)
    # the run records MuJoCo's qvel at every sample; sampled every step, the rates rebuilt from
    # qpos (Euler: qpos_{k+1} = qpos_k + dt qvel_{k+1}) are the same numbers to round-off
    assert row["residual_energy_qvel"] == "recorded"
    rebuilt, how = sp.qvel_from_qpos(res.qpos, ch_dt, res.chain.timestep)
    assert how == "exact" and np.allclose(rebuilt, res.qvel, rtol=0, atol=1e-9 * np.abs(res.qvel).max())
    assert 0.0 < row["residual_energy_peak_frac"] < 1.0
    assert 0.0 < row["residual_energy_post_frac"] < 1.0
    assert row["n_modeled_modes"] == 7 and row["n_residual_modes"] == s.mujoco.links - 7
    assert row["predicted_stable_post"] is True
    # the row's stability part is the run-independent one
    again = sp.scenario_diagnostics(s, chain=res.chain, controller=res.controller)
    for k in ("spectral_radius_post", "spectral_radius_t1", "control_spillover", "observation_spillover"):
        assert row[k] == again[k]


def test_fig3_predicted_post_instability_is_what_mujoco_does():
    """paper-fig3 (4 modeled = 4 controlled modes, 12 residual) is predicted unstable after t_f
    by one pole pair: measured +1.69 1/s at 73.4 Hz.  Flown on MuJoCo 1.8 s past t_f, the beam
    torques grow at that frequency (measured 73.2-73.3 Hz, 1.48-1.56 1/s on the four
    actuators), before a large-amplitude limit cycle (~130 N m) takes over after ~7 s.
    On the 16-link chain: from 32 links on this loop is stable after t_f (docs/convergence.md),
    so the instability is the 16-link chain's, and what is checked here is the predictor
    against the flight of the same chain."""
    from mjslew.run import run
    s = scenario.load("paper-fig3", ["maneuver.post_s=1.8", "mujoco.links=16"])
    ch = mjcf.build(s)
    dt = ch.timestep
    man = maneuvers.from_scenario(s)
    rt = Runtime(design(s), dt=dt)
    t = man.tf + dt
    Mcl = sp.closed_loop_matrix(*sp.truth_maps(ch, man, t, I_C=s.inertia_cm), *sp.compensator_maps(rt, t, t + dt))
    ev = np.linalg.eigvals(Mcl)
    top = ev[np.argmax(np.abs(ev))]
    rate, hz = math.log(abs(top)) / dt, abs(np.angle(top)) / (2 * math.pi * dt)
    assert rate > 0.5
    tr = run(s, ("mujoco",), output_dt=dt).trajectories["mujoco"]
    win = (tr.t > 6.0) & (tr.t < 6.8)                      # growing, before the limit cycle
    starts = np.arange(5.8, 6.61, 0.2)
    for j in range(3, tr.controls.shape[1]):
        u = tr.controls[:, j]
        x = (u[win] - u[win].mean()) * np.hanning(win.sum())
        f = np.fft.rfftfreq(8 * len(x), dt)
        f_obs = f[np.argmax(np.abs(np.fft.rfft(x, 8 * len(x))))]
        # 0.8 s window: 1.25 Hz resolution, the Hann peak is located to a fraction of it; 1 Hz
        assert f_obs == pytest.approx(hz, abs=1.0), j
        env = [np.abs(u[(tr.t >= a) & (tr.t < a + 0.2)]).max() for a in starts]
        g_obs = np.polyfit(starts, np.log(env), 1)[0]
        # the window maxima still carry the decaying rest of the post-t_f transient, which
        # biases the fit low (measured 8-12 %); 25 %
        assert g_obs == pytest.approx(rate, rel=0.25), j
