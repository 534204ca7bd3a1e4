"""The truth-plant step: modal damping without tendons under Euler, measurements from the joint
state, the compiled open-loop recorder, the passive callback's lifetime, the chain cache."""
import dataclasses

import mujoco
import numpy as np
import pytest

from mjslew import scenario
from mjslew.control.runtime import Runtime
from mjslew.maneuvers import BangBang
from mjslew.model import mjcf
from mjslew.plants import kernels
from mjslew.plants import mujoco as mjsim
from mjslew.plants.common import time_grid


def _legacy(s):
    """v0.2's stepped model: the complete one (16 eigen-decomposition tendon dampers, angle
    tendons and their sensors), flown by today's drivers."""
    ch = mjcf.build(s, damping_form="tendons", tendon_factor="eigh")
    return dataclasses.replace(ch, sim_model=ch.model)


def _max_rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# The passive callback and the tendon dampers apply the same explicit force -C_bb q_b' (MuJoCo
# applies tendon damping explicitly under Euler), summed in a different order: the
# trajectories differ by round-off only. Measured: 2e-15 (fig2 open loop, tip) and 7e-13
# (fig6 closed loop, tip; 8e-12 on the sensor rates), relative to the channel's peak.
# Tolerance 1e-9 leaves a 100x margin on the worst channel; a 1 % change of C_bb moves the
# fig2 tip by ~1e-4 of its peak (checked below), 1e5 x the tolerance.
FORM_RTOL = 1e-9
CHANNELS = ("tip", "tip_angle", "sensors", "hub", "hub_rate", "v_hub", "controls")


def _fly_open(s, ch):
    man = BangBang.from_scenario(s)
    g = time_grid(man.tf + s.maneuver.post_s, ch.timestep)
    return mjsim.simulate(ch, man, g, scenario=s.name, I_C=s.inertia_cm)


def test_passive_damping_flies_the_tendon_trajectory_open_loop():
    s = scenario.load("paper-fig2", ["sensors.positions=[0.3, 0.6, 1.0]"])
    new = mjcf.build(s)
    assert new.damping_form == "passive" and new.sim_model.ntendon == 0
    a = _fly_open(s, new)
    for old in (_legacy(s), mjcf.build(s, damping_form="tendons")):
        b = _fly_open(s, old)
        for k in CHANNELS:
            assert _max_rel(getattr(a, k), getattr(b, k)) < FORM_RTOL, k
    # the comparison can fail: 1 % more damping is visible far above the tolerance
    s2 = dataclasses.replace(s, beam=dataclasses.replace(s.beam, zeta=s.beam.zeta * 1.01))
    assert _max_rel(_fly_open(s2, mjcf.build(s2)).tip, a.tip) > 1e4 * FORM_RTOL


def test_passive_damping_flies_the_tendon_trajectory_closed_loop(fig6_design):
    s = scenario.load("paper-fig6", ["mujoco.links=16"])       # the chain whose tolerances were measured
    man = BangBang.from_scenario(s)
    out = []
    for ch in (mjcf.build(s), _legacy(s)):
        g = time_grid(man.tf + s.maneuver.post_s, ch.timestep)
        out.append(mjsim.simulate_closed(ch, man, g, Runtime(fig6_design, dt=g.dt), scenario=s.name,
                                         I_C=s.inertia_cm, compiled=True))
    a, b = out
    assert a.meta["damping_form"] == "passive" and b.meta["damping_form"] == "tendons"
    for k in CHANNELS + ("tip_est",):
        assert _max_rel(getattr(a, k), getattr(b, k)) < FORM_RTOL, k


def test_joint_state_angles_equal_the_tendon_sensors():
    # the complete model has both: angle tendons with their sensors, and the joint state that
    # measure_into / SensorMap.angles sum in the tendon's own order (hub, then joint_1, ...)
    s = scenario.load("paper-fig6", ["mujoco.links=16"])       # the chain whose tolerances were measured
    ch = mjcf.build(s)
    m = ch.model
    d = mujoco.MjData(m)
    sm = mjsim.SensorMap(m, ch.sen_names)
    rng = np.random.default_rng(5)
    eps = np.finfo(float).eps
    for trial in range(20):
        d.qpos[:] = rng.uniform(-0.3, 0.3, m.nq)
        d.qpos[2] = rng.uniform(-9.0, 9.0)                # hub angle well past +-pi: no wrapping
        d.qvel[:] = rng.uniform(-2.0, 2.0, m.nv)
        mujoco.mj_forward(m, d)
        Q, V = d.qpos[None, :], d.qvel[None, :]
        ten_a = np.array([d.sensordata[m.sensor(f"{n}_ang").adr[0]] for n in ch.sen_names])
        ten_r = np.array([d.sensordata[m.sensor(f"{n}_rate").adr[0]] for n in ch.sen_names])
        # round-off of a sum of <= n + 1 terms: (n + 1) eps sum |terms|
        bound_a = (ch.links + 1) * eps * np.abs(d.qpos[2:]).sum()
        bound_r = (ch.links + 1) * eps * np.abs(d.qvel[2:]).sum()
        assert np.max(np.abs(sm.angles(Q)[0] - ten_a)) <= bound_a
        assert np.max(np.abs(sm.angles(V)[0] - ten_r)) <= bound_r
        assert abs(sm.tip_angles(Q)[0] - d.sensordata[m.sensor("tip_ang").adr[0]]) <= bound_a
        assert abs(sm.tip_angles(V)[0] - d.sensordata[m.sensor("tip_rate").adr[0]]) <= bound_r
        th0, W = rng.uniform(-4, 4), rng.uniform(-1, 1)
        y = mjsim.measurement(sm, d, th0, W)
        m2 = len(ch.sen_names)
        assert np.max(np.abs(y[6:6 + m2] - (ten_a - th0))) <= bound_a + 4 * eps * abs(th0)
        assert np.max(np.abs(y[6 + m2:] - (ten_r - W))) <= bound_r + 4 * eps * abs(W)
        assert y[2] == d.sensordata[m.sensor("hub_theta_pos").adr[0]] - th0
        assert y[5] == d.sensordata[m.sensor("hub_theta_vel").adr[0]] - W
    # what the sums cover: sensor j sits on link k_j, so it sums k_j hinges; the tip all n
    assert sm.tip_count == ch.links and list(sm.sen_count) == sorted(sm.sen_count)
    assert sm.sen_count[0] == 1 and sm.sen_count[-1] == ch.links


# Eigenvalues of MuJoCo's own one-step map (mjd_transitionFD, centred differences at rest)
# against the closed form of semi-implicit Euler for each chain mode with damping zeta:
#   mu^2 - (2 - h^2 w^2 - 2 zeta w h) mu + (1 - 2 zeta w h) = 0,  |mu|^2 = 1 - 2 zeta w h.
# Measured: |mu - closed form| 4e-12, zeta recovered to 4e-11 relative (both forms).
# Tolerances 1e-9 and 1e-6: finite differences of step 1e-6 carry ~1e-10 round-off; a 1 %
# error in C_bb is 1e-2 in zeta, a missing damping 100 %.
MU_ATOL = 1e-9
ZETA_RTOL = 1e-6


def _step_eigenvalues(ch):
    m = ch.sim_model
    d = mujoco.MjData(m)
    A = np.zeros((2 * m.nv, 2 * m.nv))
    with mjsim.physics(ch, d):
        mujoco.mj_forward(m, d)
        mujoco.mjd_transitionFD(m, d, 1e-6, True, A, None, None, None)
    return np.linalg.eigvals(A)


@pytest.mark.parametrize("form", mjcf.DAMPING_FORMS)
def test_each_chain_mode_gets_its_zeta_in_the_step(paper, form):
    ch = mjcf.build(paper, damping_form=form)
    mu = _step_eigenvalues(ch)
    omega = mjcf.chain_modes(ch.model).omega
    h, z = ch.timestep, paper.beam.zeta
    zeta = []
    for w in omega:
        for p in np.roots([1.0, -(2 - h * h * w * w - 2 * z * w * h), 1 - 2 * z * w * h]):
            assert np.min(np.abs(mu - p)) < MU_ATOL, (w, p)
        j = np.argmin(np.abs(mu - p))
        zeta.append((1 - abs(mu[j]) ** 2) / (2 * w * h))
    assert np.max(np.abs(np.array(zeta) / z - 1)) < ZETA_RTOL
    # the undamped chain's step conserves |mu| = 1: the damping above is the modal one only
    mu0 = _step_eigenvalues(mjcf.build(paper, damping_form=form, with_damping=False))
    assert np.max(np.abs(np.abs(mu0) - 1)) < MU_ATOL


def test_open_loop_recorder_equals_stepping_by_hand():
    # the compiled recorder (feedforward and history rows inside mjcb_control, mj_step in
    # chunks) against the plainest loop: mj_step1, read, set the control, mj_step2. Same
    # MuJoCo arithmetic: equal to the last bit is expected, 1e-14 relative allowed.
    s = scenario.load("paper-fig2", ["maneuver.post_s=1.0", "sensors.positions=[0.5, 1.0]"])
    ch = mjcf.build(s)
    man = BangBang.from_scenario(s)
    g = time_grid(man.tf + s.maneuver.post_s, ch.timestep)
    tr, Q = mjsim.simulate(ch, man, g, scenario=s.name, I_C=s.inertia_cm, keep_qpos=True)
    m = ch.sim_model
    d = mujoco.MjData(m)
    sm = mjsim.SensorMap(m, ch.sen_names)
    ff = mjsim.feedforward(man, s.inertia_cm, g.n_steps + 1, g.dt)
    a3 = m.actuator("T3").id
    tip, qs, ang, ctl = [], [], [], []
    with mjsim.physics(ch, d):
        for k in range(g.n_steps + 1):
            mujoco.mj_step1(m, d)
            d.ctrl[a3] = ff[k]
            if k % g.decim == 0:
                tip.append(d.sensordata[sm.tip])
                qs.append(d.qpos.copy())
                ang.append(sm.angles(d.qvel[None, :])[0])
                ctl.append(d.ctrl[a3])
            if k < g.n_steps:
                mujoco.mj_step2(m, d)
    for got, want in ((tr.tip, tip), (Q, qs), (tr.sensors[:, :, 1], ang), (tr.controls[:, 2], ctl)):
        assert _max_rel(got, np.array(want)) < 1e-14
    assert tr.meta["steps"] == g.n_steps and len(tr.t) == g.n_samples


def test_callbacks_and_table_rows_released_after_runs_and_failures(fig6_design):
    s = scenario.load("paper-fig2", ["maneuver.post_s=0.2"])
    _fly_open(s, mjcf.build(s))
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    bad = scenario.load("paper", ["mujoco.timestep=0.008"])      # blows up within a second
    with pytest.raises(mjsim.SimulationError):
        _fly_open(bad, mjcf.build(bad))
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    for tab in (kernels.PASSIVE_TABLE, kernels.OPENLOOP_TABLE):
        assert not tab[:, 0].any()


def test_physics_context_serves_only_its_own_mjdata(paper):
    # two MjData of one passive model: only the one inside physics() is damped
    ch = mjcf.build(paper)
    m = ch.sim_model
    cm = mjcf.chain_modes(ch.model)
    served, other = mujoco.MjData(m), mujoco.MjData(m)
    with mjsim.physics(ch, served):
        for d in (served, other):
            d.qvel[:] = cm.Phi[:, 0]
            mujoco.mj_forward(m, d)
    want = -(ch.damping_matrix @ cm.Phi[3:, 0])                  # -C_bb q_b'
    assert np.allclose(served.qfrc_passive[3:], want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert np.max(np.abs(other.qfrc_passive)) == 0.0


def _count_calls(monkeypatch, name):
    """Wrap ``mjcf.<name>`` so every call is counted (the returned list grows by one each)."""
    calls, real = [], getattr(mjcf, name)
    monkeypatch.setattr(mjcf, name, lambda *a, **k: calls.append(1) or real(*a, **k))
    return calls


def test_build_cache_returns_independent_copies_and_skips_calibration(monkeypatch):
    mjcf.clear_cache()
    calls = _count_calls(monkeypatch, "calibrate")
    s = scenario.load("paper-fig6")
    a = mjcf.build(s)
    b = mjcf.build(s)
    c = mjcf.build(scenario.load("paper-fig6", ["compensator.alpha=4", "controller.compiled=false"]))
    d = mjcf.build(scenario.load("paper-fig6", ["sensors.positions=[0.5, 1.0]"]))   # new devices
    assert len(calls) == 1                       # one calibration for all four chains
    assert d.sim_model.nsensordata == a.sim_model.nsensordata and d.sen_names != a.sen_names
    # no shared mutable state: mutate every part of one chain, the next build is untouched
    a.model.opt.timestep = 1.0
    a.sim_model.opt.timestep = 1.0
    a.sim_model.jnt_stiffness[:] = 0.0
    a.damping_matrix[:] = 0.0
    a.stiffness[:] = 0.0
    a.info["iterations"] = -1
    e = mjcf.build(s)
    for x in (b, c, e):
        assert x.model is not a.model and x.sim_model is not a.sim_model
        assert x.sim_model.opt.timestep == x.timestep and x.model.opt.timestep == x.timestep
        assert np.all(x.sim_model.jnt_stiffness[3:] > 0) and np.any(x.damping_matrix)
        assert x.info["iterations"] >= 0
    # and a cached chain is the chain a fresh build makes
    mjcf.clear_cache()
    f = mjcf.build(s)
    assert len(calls) == 2
    for k in ("stiffness", "damping_matrix", "frequencies_hz"):
        assert np.array_equal(getattr(e, k), getattr(f, k)), k
    assert e.timestep == f.timestep and mjcf.to_xml(e) == mjcf.to_xml(f)


def test_sweep_points_named_apart_share_one_compiled_chain(monkeypatch):
    # a sweep names every point (<sweep>-0000, -0001, ...); varying only the controller must
    # not rebuild the plant (the name once was part of the cache key: every point compiled
    # its own chain, and a long sweep's worker grew by ~30 MiB a point past the cache size)
    mjcf.clear_cache()
    builds = _count_calls(monkeypatch, "_build")
    s = scenario.load("paper-fig6")
    chains = [mjcf.build(s.replace(name=f"sweep-{i:04d}")) for i in range(3)]
    chains.append(mjcf.build(scenario.load("paper-fig6", ["compensator.alpha=4"]).replace(name="sweep-0003")))
    assert len(builds) == 1
    for i, ch in enumerate(chains):
        assert f'<mujoco model="mjslew_sweep-{i:04d}">' in mjcf.to_xml(ch)      # each keeps its name
    mjcf.build(scenario.load("paper-fig6", ["beam.zeta=0.006"]))                # the physics differs
    assert len(builds) == 2


def test_passive_form_is_refused_under_implicit_integrators(paper):
    s = scenario.load("paper", ["mujoco.integrator=implicitfast"])
    assert mjcf.build(s).damping_form == "tendons"
    with pytest.raises(ValueError, match="implicit"):
        mjcf.build(s, damping_form="passive")
