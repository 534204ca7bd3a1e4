"""The frozen-time linearisation of the sampled closed loop (``spectral_radius_t0/_t1/_post``,
:mod:`mjslew.analysis.spillover`) against an independent one (issue 18, the audit's survivors).

Independent: the one-step map of the *whole* sampled loop is differenced here as one
nonlinear function of the commanded-frame perturbation, with nothing of
:func:`spillover.rigid_nominal`, :func:`spillover.rotating_frame`,
:func:`spillover.measurement_jacobian` or :func:`spillover.truth_maps`:

* the nominal is the rigid commanded motion built from MuJoCo's own mass centre
  (``subtree_com`` of the world) and hub position, turned about that centre;
* the commanded frame is p = R(theta0(t)) p_r, with the transport velocity
  v = R v_r + (dR/dt) p_r, dR/dt differenced in *time* from the maneuver's angle (so the
  sign of the transport term is not written anywhere here);
* one physics step is MuJoCo's ``mj_step`` under ctrl = feedforward + u, the feedforward
  the plant's own step average I_C (Omega0(t + dt) - Omega0(t)) / dt; u from the
  compensator's own ``Runtime.step`` (state set from z), y from the plant's measurement;
* central differences of that composite map, eigenvalues by numpy.

The mutants this file is for: the sign of the rotating-frame transport term, the sign of
the feedforward at the linearisation point and the post-maneuver probe time.  The radius is
(provably, to 1e-14) blind to the transport sign: a consistently wrong frame is a near
similarity (T1'^-1 A T0' = (T1'^-1 T1) M (T0^-1 T0'), the two factors inverse to O(dt^2)),
so the frozen maps themselves are compared too.  Measured on paper-fig6 at 16 links:
radii agree to 4e-11; the transport mutant moves C_y by 2.5 (of 1) at t_1 and A_r by 2e-6
relative; the feedforward mutant flips the feedforward's part of A_r (5e-6 absolute); the
probe at t_f - dt moves the post radius by 4e-4.
"""
import math

import mujoco
import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.analysis import spillover as sp
from mjslew.control.compensator import design
from mjslew.control.runtime import Runtime
from mjslew.model import mjcf
from mjslew.plants.mujoco import SensorMap, measurement

EPS = 1e-6      # central-difference step on O(1) coordinates (rad, m, gains): truncation ~1e-12
H_FRAME = 1e-5  # time step of dR/dt: one-sided 3-point, exact on a bang-bang arc (theta0''' = 0)


@pytest.fixture(scope="module")
def loop16():
    s = scenario.load("paper-fig6", ["mujoco.links=16"])
    ch = mjcf.build(s)
    man = maneuvers.from_scenario(s)
    return s, ch, man, design(s)


def _R(th):
    c, s_ = math.cos(th), math.sin(th)
    return np.array([[c, -s_], [s_, c]])


class _Independent:
    """The sampled loop's one-step map from t to t + dt, differenced whole (module docstring)."""

    def __init__(self, ch, man, t, I_C):
        m = self.m = ch.model
        self.man, self.t, self.dt, self.nv = man, t, m.opt.timestep, m.nv
        self.d = mujoco.MjData(m)
        self.ix, self.iy, self.ith = (m.joint(n).dofadr[0] for n in ("hub_x", "hub_y", "hub_theta"))
        mujoco.mj_forward(m, self.d)                       # straight chain at rest, theta = 0
        self.c = self.d.subtree_com[0, :2].copy()          # the system mass centre (world)
        self.h0 = self.d.xpos[m.body("hub").id, :2].copy()
        self.sm = SensorMap(m, ch.sen_names)
        self.acts = [m.actuator(n).id for n in ("T1", "T2", "T3") + tuple(ch.act_names)]
        # the plant's feedforward over this step (mjslew.plants.mujoco.feedforward's definition)
        self.tau = I_C * (float(man.rate(t + self.dt)) - float(man.rate(t))) / self.dt

    def nominal(self, tt):
        """Rigid motion: every point turned by theta0(tt) about the mass centre, rate Omega0(tt)."""
        th, W = float(self.man.angle(tt)), float(self.man.rate(tt))
        q, v = np.zeros(self.m.nq), np.zeros(self.nv)
        h = self.c + _R(th) @ (self.h0 - self.c)
        q[[self.ix, self.iy]] = h - self.h0
        q[self.ith] = th
        v[[self.ix, self.iy]] = W * np.array([-(h - self.c)[1], (h - self.c)[0]])   # Omega x r
        v[self.ith] = W
        return q, v

    def frame(self, tt):
        """R(theta0(tt)) and its time derivative, differenced forward in time."""
        h = H_FRAME
        Rs = [_R(float(self.man.angle(tt + k * h))) for k in range(3)]
        return Rs[0], (-3 * Rs[0] + 4 * Rs[1] - Rs[2]) / (2 * h)

    def _state(self, xi, tt):
        q, v = self.nominal(tt)
        R, Rd = self.frame(tt)
        nv, i = self.nv, [self.ix, self.iy]
        dq, dv = xi[:nv].copy(), xi[nv:].copy()
        pr, vr = xi[i], xi[[nv + k for k in i]]
        dq[i], dv[i] = R @ pr, R @ vr + Rd @ pr
        return q + dq, v + dv

    def _xi(self, qpos, qvel, tt):
        q, v = self.nominal(tt)
        R, Rd = self.frame(tt)
        i = [self.ix, self.iy]
        dq, dv = qpos - q, qvel - v
        pr = np.linalg.solve(R, dq[i])
        dq[i], dv[i] = pr, np.linalg.solve(R, dv[i] - Rd @ pr)
        return np.concatenate([dq, dv])

    def step(self, xi, u):
        """(xi at t + dt, y at t) for the state xi at t under the perturbation input u."""
        m, d, t = self.m, self.d, self.t
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:] = self._state(xi, t)
        d.time = t
        mujoco.mj_forward(m, d)
        y = measurement(self.sm, d, float(self.man.angle(t)), float(self.man.rate(t)))
        if u is None:
            return None, y
        d.ctrl[:] = 0.0
        d.ctrl[self.acts] = u
        d.ctrl[self.acts[2]] += self.tau
        mujoco.mj_step(m, d)
        return self._xi(d.qpos, d.qvel, t + self.dt), y

    def jacobian(self, f, n):
        cols = []
        e = np.zeros(n)
        prev = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)          # mj_step must not fire a run's callback
        try:
            for j in range(n):
                e[j] = EPS
                a = f(e)
                e[j] = -EPS
                b = f(e)
                e[j] = 0.0
                cols.append((a - b) / (2 * EPS))
        finally:
            mujoco.set_mjcb_control(prev)
        return np.array(cols).T

    def plant_maps(self):
        """A_r, B_r, C_y of xi_{k+1} = A_r xi_k + B_r u_k, y_k = C_y xi_k."""
        nv2, nu = 2 * self.nv, len(self.acts)
        X = self.jacobian(lambda w: self.step(w[:nv2], w[nv2:])[0], nv2 + nu)
        Y = self.jacobian(lambda w: self.step(w, None)[1], nv2)
        return X[:, :nv2], X[:, nv2:], Y

    def closed_loop(self, rt):
        """The loop on (xi_k, z_{k-1}), the compensator's step t -> t + dt as spillover defines
        it (compensator_maps(rt, t, t + dt)), run through Runtime.step itself."""
        nE, mm, p = rt.n_E, rt.m, rt.p
        nv2, nz = 2 * self.nv, rt.n_E + rt.m + rt.p

        def f(w):
            xi, z = w[:nv2], w[nv2:]
            _, y = self.step(xi, None)
            rt.eta = z[:nE]
            rt.previous_step = (self.t, z[nE:nE + mm], z[nE + mm:])
            u = np.asarray(rt.step(self.t + self.dt, y), dtype=float)
            _, ym, ue = rt.previous_step
            xi1, _ = self.step(xi, u)
            return np.concatenate([xi1, rt.eta, ym, ue])
        return self.jacobian(f, nv2 + nz)


def _rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_the_independent_nominal_is_the_commanded_rigid_motion(loop16):
    """Sanity of the reference itself: at zero perturbation the plant's measurement reads zero
    (mass centre at rest at the origin of the commanded frame, hub and sections on the
    command) at t_0+, t_1 and after t_f."""
    s, ch, man, _ = loop16
    dt = ch.timestep
    for t in (man.t0 + dt, man.t1, man.tf + dt):
        ind = _Independent(ch, man, t, s.inertia_cm)
        _, y = ind.step(np.zeros(2 * ch.model.nv), None)
        # round-off of positions ~1 m and rates ~1 rad/s
        assert np.abs(y).max() < 1e-12, t


def test_spectral_radii_equal_an_independent_linearisation_of_the_loop(loop16):
    """spectral_radius_t0/_t1/_post of spillover.stability against the independent loop's radius.
    post: the loop after t_f is time invariant, so its radius is that of any frozen time
    after t_f (here t_f + 25 dt); a probe before t_f (t_f - dt) is off by 4e-4."""
    s, ch, man, des = loop16
    dt = ch.timestep
    st = sp.stability(ch, Runtime(des, dt=dt), man, I_C=s.inertia_cm)
    for key, t in (("t0", man.t0 + dt), ("t1", man.t1), ("post", man.tf + 25 * dt)):
        M = _Independent(ch, man, t, s.inertia_cm).closed_loop(Runtime(des, dt=dt))
        # measured |difference| <= 4e-11 (two central differences of the same step, each ~1e-11
        # on entries up to 1.2e3); 1e-9 is 25x that and 4e5x below the t_f - dt probe's 4e-4
        assert abs(_rho(M) - st[f"spectral_radius_{key}"]) < 1e-9, key
        assert st[f"growth_rate_{key}_per_s"] == pytest.approx(math.log(st[f"spectral_radius_{key}"]) / dt)


def test_frozen_plant_maps_equal_an_independent_linearisation(loop16):
    """spillover.truth_maps (A_r, B_r, C_y in the commanded frame) at t_0+ and t_1 against the
    independent maps: this is what catches a wrong transport term (the radius is blind to it)."""
    s, ch, man, _ = loop16
    dt = ch.timestep
    for t in (man.t0 + dt, man.t1):
        mine = _Independent(ch, man, t, s.inertia_cm).plant_maps()
        code = sp.truth_maps(ch, man, t, I_C=s.inertia_cm)
        for name, a, b in zip(("A_r", "B_r", "C_y"), mine, code):
            # relative to each map's largest entry: measured <= 4e-12 (A_r, 1.2e3), 8e-11 (B_r),
            # 8e-11 (C_y); 2e-9 (25x).  The transport mutant: C_y off by 2.5, A_r by 2e-6 at t_1
            assert np.abs(a - b).max() < 2e-9 * np.abs(a).max(), (name, t)


def test_the_feedforward_part_of_the_frozen_plant(loop16):
    """The feedforward torque changes the linearisation (the mass matrix depends on the hinge
    angles, so d(M^-1 B u_ff)/dq != 0): that part of A_r, maps with I_C minus maps with
    I_C = 0 (no feedforward), against the same difference of the independent maps.  A
    feedforward of the wrong sign gives the negative of it (a relative error of 2)."""
    s, ch, man, _ = loop16
    dt = ch.timestep
    for t in (man.t0 + dt, man.t1):
        dA_mine = _Independent(ch, man, t, s.inertia_cm).plant_maps()[0] \
            - _Independent(ch, man, t, 0.0).plant_maps()[0]
        dA_code = sp.truth_maps(ch, man, t, I_C=s.inertia_cm)[0] - sp.truth_maps(ch, man, t, I_C=0.0)[0]
        scale = np.abs(dA_mine).max()
        # the part is 5e-6 (of entries 1.2e3): a real effect, 40x the FD noise of either map
        assert scale > 1e-6, t
        # FD noise of the four maps, measured <= 0.1 % of the part; 10 % (the mutant: 200 %)
        assert np.abs(dA_code - dA_mine).max() < 0.1 * scale, t
