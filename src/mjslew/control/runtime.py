"""The compensator in the loop: one step of observer, control law and rigid-body control.

Every physics step k, with the plant's measurements y_k of the state at t_k (MuJoCo: the
sensors evaluated in ``mj_step1``, before the control callback), the runtime

1. forms the perturbed measurements (sensor minus commanded motion): the beam angles and
   rates relative to the hub's, y_m = [C_e* v_e; C_e* v_e'] (eqs. 3g, 8);
2. advances the observer, eq. (31), from t_{k-1} to t_k (a *current* estimator: the estimate
   used for u_k already contains y_k), by Heun's second-order method with the input u_{k-1}
   held (what the plant saw) and the measurement taken at both ends of the step:
       g(eta, t, y) = (A_EE + K_E C_E)(t) eta + B_E u_{k-1} - K_E(t) y
       eta_k = eta + dt/2 [g(eta, t_{k-1}, y_{k-1}) + g(eta + dt g(...), t_k, y_k)];
   a predictor form (estimate from y_{k-1} only) adds a full step of delay, which at 1 ms is
   enough to destabilise the lightly damped spillover pole of the paper's Fig. 6 design;
3. computes  u_C = K_C(t_k) z_C_hat,  u_D = K_D f_E_hat  (u_D only during the maneuver),
   T_e = u_C + u_D (eq. 40); the rigid-body controls [T1, T2] = K_t(t) [v_t; v_t'],
   T_r = K_r [v3; v3'] with v3 corrected by the estimated elastic part E3^T v_hat;
   T3 = T_r - sum T_i (Sec. II).

The disturbance -Omega0' Psi_bar is unknown in size but its switch times are those of the
known command (eq. 10a): with ``disturbance_reset`` the estimate f_E_hat changes sign at t_1
and is zeroed at t_f, instead of being re-learnt through the observer (the paper leaves this
open; without it the stale estimate drives a transient after t_f).

Measurement layout (both plants): y = [dx, dy, dtheta, dx', dy', dtheta', angles - theta0 (m/2),
rates - Omega0 (m/2)], (dx, dy) the mass-centre point in the commanded frame.
The same object closes the loop on the linear model and, through :mod:`mjslew.plants.mujoco`,
on MuJoCo.  The arithmetic exists once, as the compiled :func:`mjslew.control.fastcb.step_y`:
:meth:`Runtime.step` calls it from Python, the native MuJoCo callback from C.
"""

from __future__ import annotations

import numpy as np

from mjslew.control.fastcb import pack, step_y, store_previous_gains
from mjslew.plants.layout import MeasurementLayout

__all__ = ["Runtime"]


class Runtime:
    """Per-step compensator of a :class:`mjslew.control.compensator.Design` (a :class:`mjslew.controllers.Controller`).

    Parameters
    ----------
    design : the compensator design (gain schedule, reduced model).
    dt : physics step [s].
    accommodation, rigid, hold_compensation, disturbance_reset : the ``[controller]`` flags.
    """

    def __init__(self, design, *, accommodation: bool = True, rigid: bool = True, dt: float,
                 hold_compensation: bool = True, disturbance_reset: bool = True):
        self.design, self.dt = design, dt
        self.hold_compensation = hold_compensation
        self.disturbance_reset = disturbance_reset
        self.accommodation, self.rigid = accommodation, rigid
        m = design.model
        sch = design.schedule
        self.sched = sch
        self.n_C, self.n_O, self.n_f, self.p, self.m = m.n_C, m.n_O, m.n_f, m.p, m.m
        self.m2 = m.m // 2
        self.n_E = m.n_E
        qm = m.qm
        self.e1, self.e2 = qm.e1, qm.e2
        k = (self.n_C + self.n_O) // 2            # estimated modes, in mode order
        self.n_est = k
        nc2, no2 = self.n_C // 2, self.n_O // 2
        # indices of v_hat (positions) and v_hat' (rates) of modes 1..k inside eta (partition order)
        self.ipos = np.r_[0:nc2, self.n_C:self.n_C + no2]
        self.irate = np.r_[nc2:self.n_C, self.n_C + no2:self.n_C + self.n_O]
        self.E3 = qm.E3[:k].copy()
        self.tip_w = qm.tip_w[:k].copy()
        self.B_E, self.C_E = sch.B_E, sch.C_E
        self.layout = MeasurementLayout(self.m2)
        # the compiled step's tables (no MuJoCo parts: one dummy entry per per-step table)
        one = np.zeros(1)
        self.F, self.I, offs = pack(self, ff=one, theta0=one, omega0=one, act_ids=np.arange(3 + self.p),
                                    sensor_idx=np.zeros(6 + self.m2, dtype=np.int64), clock=0)
        self._offs = offs
        self._o_eta, self._o_state = offs["eta"], offs["state"]
        self.reset()

    def reset(self):
        """Observer state to zero; no previous step."""
        self.F[self._o_eta:self._o_eta + self.n_E] = 0.0
        self.F[self._o_state:self._o_state + 3] = [0.0, 0.0, -1.0]

    @property
    def eta(self) -> np.ndarray:
        """The observer state [z_C_hat; z_O_hat; f_E_hat] of eq. (31), a live view (n_E,)."""
        return self.F[self._o_eta:self._o_eta + self.n_E]

    @eta.setter
    def eta(self, value) -> None:
        self.F[self._o_eta:self._o_eta + self.n_E] = value

    @property
    def previous_step(self):
        """(t [s], y_m (m,), u_e (p,)) the observer update starts from next, or None after a reset.

        y_m are the beam measurements relative to the hub (eq. 3g) and u_e the beam torques
        [N m] of the previous step; assigning a tuple sets them (for one-step linearisations).
        """
        o = self._offs
        if self.F[self._o_state] < 0.5:
            return None
        return (float(self.F[self._o_state + 1]), self.F[o["yprev"]:o["yprev"] + self.m].copy(),
                self.F[o["uprev"]:o["uprev"] + self.p].copy())

    @previous_step.setter
    def previous_step(self, value) -> None:
        o = self._offs
        if value is None:
            self.F[self._o_state] = 0.0
            return
        t, y_m, u_e = value
        self.F[o["yprev"]:o["yprev"] + self.m] = y_m
        self.F[o["uprev"]:o["uprev"] + self.p] = u_e
        self.F[self._o_state] = 1.0
        self.F[self._o_state + 1] = t
        store_previous_gains(self.F, self.I, float(t))    # what step_y reuses for the Heun start

    def step(self, t: float, y: np.ndarray) -> np.ndarray:
        """Controls u = [T1, T2, T3 (perturbation), T_e (p)] [N, N, N m, N m] for [t, t + dt) from y at t.

        The arithmetic is the compiled :func:`mjslew.control.fastcb.step_y`, the same function
        the native MuJoCo callback calls: one implementation for both plants and both paths.
        """
        u = np.zeros(3 + self.p)
        step_y(float(t), np.ascontiguousarray(y, dtype=np.float64), u, self.F, self.I)
        return u

    # --- the rest of the Controller protocol (mjslew.controllers) ------------------------
    def estimates(self) -> dict:
        """``tip_est`` [m] implied by the estimated modes; ``f_est``, the disturbance estimate."""
        return {"tip_est": self.tip_estimate(), "f_est": self.f_estimate()}

    def summary(self) -> dict:
        """alpha, beta [1/s] and the design's wall time [s] (``summary.json["design"]``)."""
        d = self.design
        return {"alpha": d.alpha, "beta": d.beta, "design_wall_s": d.design_wall_s}

    def compiled_mujoco(self, *, model, data, sensor_map, act_ids, ff, theta0, omega0):
        """The compiled control callback of this runtime for one MjData (:mod:`mjslew.control.fastcb`)."""
        from mjslew.control.fastcb import FastController
        return FastController(self, model=model, data=data, sensor_map=sensor_map,
                              act_ids=act_ids, ff=ff, theta0=theta0, omega0=omega0)

    # --- estimates for reporting --------------------------------------------------------
    def tip_estimate(self) -> float:
        """Tip deflection implied by the estimated modes [m]."""
        return float(self.tip_w @ self.eta[self.ipos])

    def f_estimate(self) -> np.ndarray:
        """The disturbance estimate f_E_hat (n_W/2,)."""
        return self.eta[self.n_C + self.n_O:].copy()
