"""The ``[truth]`` zeta scale against the chain's measured decay (issue 18, the audit's survivors).

A mutant that drops ``truth.zeta_scale`` (the truth chain built with the nominal beam.zeta,
or the scale left out of the "any scale set?" test so a zeta-only perturbation returns the
nominal chain) left every test green.  Here the damping ratio is *measured* on the chain
MuJoCo steps, twice:

* log decrement of a single mode's free decay (:func:`mjslew.analysis.modes.free_decay`,
  the chain's own integrator and step) on :func:`mjslew.run.truth_chain`;
* end to end through :func:`mjslew.run.run`: the modal energy of the beam after t_f of an
  open-loop slew, E_k(t) ~ exp(-2 zeta_k omega_k t) (free chain, modal damping), fitted.

Both against beam.zeta x zeta_scale, and the ratio of two scales against the ratio of the
scales.
"""
import math

import mujoco
import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.analysis import spillover as sp
from mjslew.analysis.modes import free_decay
from mjslew.model import mjcf, quasimodal
from mjslew.run import run, truth_chain


@pytest.mark.parametrize("scale", [2.0, 0.5])
def test_zeta_scale_is_the_measured_free_decay_of_the_truth_chain(scale):
    s1 = scenario.load("paper")                                   # 16 links, zeta = 0.01
    ss = scenario.load("paper", [f"truth.zeta_scale={scale}"])
    z1 = [r["zeta_measured"] for r in free_decay(truth_chain(s1), modes=range(3))]
    zs = [r["zeta_measured"] for r in free_decay(truth_chain(ss), modes=range(3))]
    for k in range(3):
        # measured zeta within 3e-4 relative of beam.zeta x scale on modes 1-3 (the scheme's own
        # numerical damping and the extrema fit); 1 %.  Dropping the scale: 100 % (x2) or 50 %.
        assert zs[k] == pytest.approx(s1.beam.zeta * scale, rel=1e-2), k
        assert z1[k] == pytest.approx(s1.beam.zeta, rel=1e-2), k
        assert zs[k] / z1[k] == pytest.approx(scale, rel=1e-2), k


def _post_decay_zeta(s, modes=(0, 1)):
    """zeta of each mode fitted from the post-t_f modal energy of an open-loop run on MuJoCo."""
    res = run(s, ("mujoco",), keep_qpos=True, output_dt=0.005)
    tr = res.trajectories["mujoco"]
    man = maneuvers.from_scenario(s)
    sm = sp.spillover_modes(res.chain, 7)
    E = sp.modal_energy(sm, res.qpos, res.qvel)
    post = tr.t > man.tf + 0.2
    return [-np.polyfit(tr.t[post], np.log(E[post, k]), 1)[0] / (2 * sm.omega[k]) for k in modes]


def test_zeta_scale_is_the_measured_decay_of_a_run():
    """Through run(): the beam ringing after the open-loop bang-bang slew decays at
    2 zeta omega per mode, zeta = beam.zeta x truth.zeta_scale on the chain that flew."""
    base = ["maneuver.post_s=4.0"]
    z1 = _post_decay_zeta(scenario.load("paper", base))
    z2 = _post_decay_zeta(scenario.load("paper", base + ["truth.zeta_scale=2.0"]))
    for k, (a, b) in enumerate(zip(z1, z2)):
        # modes 1 (0.32 Hz) and 2 (1.8 Hz) over 3.8 s: the energy's ripple at 2 omega (of
        # relative size ~zeta) biases the fit by <= 0.3 % (measured); 3 %.  The mutant: 50 %.
        assert a == pytest.approx(0.01, rel=0.03), k
        assert b == pytest.approx(0.02, rel=0.03), k


# --------------------------------------------------------------------------------------------
# centrifugal tension: a light hub (mass centre far from the hub centre) spinning steadily
# --------------------------------------------------------------------------------------------

LIGHT_HUB = ["hub.mass=3.0", "hub.inertia=1.7", "mujoco.links=16"]   # m_h ~ beam mass, m_h r^2 / 2


def _R(th):
    c, s_ = math.cos(th), math.sin(th)
    return np.array([[c, -s_], [s_, c]])


def _spinning_chain_frequencies(ch, W, eps=1e-6):
    """Small-oscillation frequencies [rad/s] of the MuJoCo chain about a steady spin at W [rad/s].

    The straight chain turning rigidly at W about its mass centre (MuJoCo's subtree_com: no
    torque needed, a relative equilibrium) is the nominal; one mj_step is differenced
    centrally in the frame turning with it (slides: p = R p_r, v = R (v_r + W J p_r)); the
    frequencies are |Im log(z)| / h of the step's eigenvalues z (undamped chain: |z| = 1).
    """
    m = ch.model
    nv, h = m.nv, m.opt.timestep
    d = mujoco.MjData(m)
    ix, iy, ith = (m.joint(n).dofadr[0] for n in ("hub_x", "hub_y", "hub_theta"))
    mujoco.mj_forward(m, d)
    c = d.subtree_com[0, :2].copy()
    h0 = d.xpos[m.body("hub").id, :2].copy()
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    i, iv = [ix, iy], [nv + ix, nv + iy]
    t = 0.3

    def nominal(tt):
        q, v = np.zeros(m.nq), np.zeros(nv)
        hh = c + _R(W * tt) @ (h0 - c)
        q[i], q[ith] = hh - h0, W * tt
        v[i], v[ith] = W * J @ (hh - c), W
        return q, v

    def step(xi):
        q, v = nominal(t)
        R0 = _R(W * t)
        dq, dv = xi[:nv].copy(), xi[nv:].copy()
        dq[i], dv[i] = R0 @ xi[i], R0 @ (xi[iv] + W * J @ xi[i])
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:], d.time = q + dq, v + dv, t
        mujoco.mj_step(m, d)
        q1, v1 = nominal(t + h)
        R1 = _R(W * (t + h))
        Dq, Dv = d.qpos - q1, d.qvel - v1
        pr = R1.T @ Dq[i]
        Dv[i] = R1.T @ Dv[i] - W * J @ pr
        Dq[i] = pr
        return np.concatenate([Dq, Dv])

    A = np.zeros((2 * nv, 2 * nv))
    e = np.zeros(2 * nv)
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        for j in range(2 * nv):
            e[j] = eps
            a = step(e)
            e[j] = -eps
            b = step(e)
            e[j] = 0.0
            A[:, j] = (a - b) / (2 * eps)
    finally:
        mujoco.set_mjcb_control(prev)
    return np.abs(np.log(np.linalg.eigvals(A).astype(complex)).imag) / h


def _quasimodal_frequencies(qm, W):
    """|Im| of the eigenvalues of eqs. (1) at constant Omega0 = W, unforced, undamped:
    v'' + 2 W G_bar v' + (Lambda - W^2 K_bar) v = 0 on all 3 + N coordinates."""
    n = 3 + qm.N
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-(qm.Lambda - W**2 * qm.K_bar), -2 * W * qm.G_bar]])
    return np.abs(np.linalg.eigvals(A).imag)


def _elastic(w, W):
    """Distinct elastic frequencies, ascending: without the rigid ones (0, and W for the
    translation of the mass centre seen from the turning frame)."""
    w = np.unique(np.round(np.sort(w), 7))
    keep = (w > 1e-3) & (np.abs(w - W) > 1e-2 * max(W, 1.0))
    return w[keep]


def test_centrifugal_stiffening_of_a_light_hub_is_the_chains():
    """The quasimodal K_bar (tension measured about the system mass centre, eqs. Q2/Q3) against
    the MuJoCo chain's own frequencies about a steady spin.  A light hub puts the mass centre
    2.34 m from the hub centre, so where the tension is measured from matters (with the
    paper's heavy hub d = 0.028 m, and neither mutant shows).  Compared: the spin's shift of
    the squared frequencies, omega_k(W)^2 - omega_k(0)^2, for modes 1-3 at W = omega_1 / 2 (the
    shift is what K_bar makes; at W = 0 the chain is calibrated to the continuum)."""
    s = scenario.load("paper", LIGHT_HUB)
    ch = mjcf.build(s, with_damping=False)
    hb = ch.hb
    # the offset, from MuJoCo's own mass centre: hub centre to mass centre along the beam
    d_mj = mujoco.MjData(ch.model)
    mujoco.mj_forward(ch.model, d_mj)
    off = d_mj.subtree_com[0, :2] - d_mj.xpos[ch.model.body("hub").id, :2]
    assert off[0] == pytest.approx(hb.d, rel=1e-9) and abs(off[1]) < 1e-12 and hb.d > 2.0
    qm = quasimodal.from_scenario(s, n_modes=6)
    W = 0.5 * float(qm.omega[0])
    w0_c = _elastic(_spinning_chain_frequencies(ch, 0.0), 0.0)[:3]
    wW_c = _elastic(_spinning_chain_frequencies(ch, W), W)[:3]
    w0_q = _elastic(_quasimodal_frequencies(qm, 0.0), 0.0)[:3]
    wW_q = _elastic(_quasimodal_frequencies(qm, W), W)[:3]
    # at rest the chain is calibrated to the continuum modes: <= 6e-5 relative (measured)
    assert np.allclose(w0_c, w0_q, rtol=1e-3)
    shift_c, shift_q = wW_c**2 - w0_c**2, wW_q**2 - w0_q**2
    assert np.all(shift_c > 0.5 * W**2)                    # a real stiffening, not round-off
    # 16 rigid links carry the tension as point masses: the chain's shift is above the
    # continuum's by 0.55 %, 1.9 %, 3.3 % (modes 1-3, measured; a quarter of that with 32 links: O(1/n^2)); 6 %
    assert np.allclose(shift_q, shift_c, rtol=0.06), (shift_q / shift_c)


# --------------------------------------------------------------------------------------------
# the mass-centre site: T1, T2 push the vehicle through its mass centre
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("hub_theta", [0.0, 0.7])
def test_a_force_at_the_mass_centre_site_translates_without_rotating(hub_theta):
    """T1 and T2 (site motors at ``cm``) on the straight chain at rest, one physics step:
    MuJoCo's own momenta of the whole vehicle (``mj_subtreeVel`` of the world body) are the
    impulse F h along the force and *no* angular momentum about the mass centre; the same
    force at the hub centre gives F d h (d: hub centre to mass centre, 2.34 m with a light
    hub).  The beam does bend (the force acts on the hub body, the links follow through the
    hinge springs), so the rotation that must vanish is the vehicle's, not each joint's.
    The hub turned by 0.7 rad checks that the site and its axes move with the hub."""
    s = scenario.load("paper", LIGHT_HUB)
    ch = mjcf.build(s, with_damping=False)
    m = ch.model
    d = mujoco.MjData(m)
    F = 10.0                                                  # N
    R = _R(hub_theta)
    for name, axis in (("T1", 0), ("T2", 1)):
        mujoco.mj_resetData(m, d)
        d.qpos[m.joint("hub_theta").qposadr[0]] = hub_theta
        mujoco.mj_forward(m, d)
        q0 = d.qpos.copy()
        M = float(m.body_mass.sum())
        com0 = d.subtree_com[0, :2].copy()
        dist = float(np.linalg.norm(com0 - d.site_xpos[m.site("hub").id, :2]))
        assert dist > 2.0
        d.ctrl[m.actuator(name).id] = F
        prev = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)
        try:
            mujoco.mj_step(m, d)
        finally:
            mujoco.set_mjcb_control(prev)
        h = m.opt.timestep
        # momenta of the new velocities at the configuration they were computed at (the step
        # also moved q by h v+, which would mix in O(h v+) changes of the mass matrix)
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        p = M * d.subtree_linvel[0, :2]                       # linear momentum [N s]
        Lz = float(d.subtree_angmom[0, 2])                    # angular momentum about the mass centre [N m s]
        # the impulse, exactly: the step updates velocities by h M^-1 f (undamped, at rest, so
        # implicitfast has no derivative term), momenta are phi^T M v; round-off, 1e-9 relative
        assert np.allclose(p, F * h * R[:, axis], rtol=0, atol=1e-9 * F * h), name
        # no angular impulse about the mass centre: round-off of M v with rates ~0.07 rad/s
        # (measured < 1e-12 of F d h); 1e-6 of it.  At the hub centre it would be F d h
        assert abs(Lz) < 1e-6 * F * dist * h, (name, Lz, F * dist * h)
