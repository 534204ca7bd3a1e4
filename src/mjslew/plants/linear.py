"""The quasimodal linear time-varying model, eqs. (3a)-(3c), stepped at the physics dt.

State x = [v_t (2), v_t' (2), v3, v3', v_e (N), v_e' (N)]:

    v_t'' = -2 Omega0 P v_t' - (Omega0' P - Omega0^2 I) v_t + e1 [T1, T2]            (3a)
    v3''  = e2 T_r                                                                    (3b)
    v_e'' = -D_e v_e' - (Lambda_e - Omega0^2 K_22) v_e
            + E_e* T_e + T2 E2 + T_r E3 - Omega0' Psi_e                               (3c)

with T_r = T3 + sum T_i (T3: the hub torque *perturbation*, Sec. II). The commanded torque
I_C Omega0' of the rigid slew is inside -Omega0' Psi_e (see :mod:`mjslew.model.quasimodal`).
Inputs are held over each step (zero-order hold, as MuJoCo does) and the state advances by
classical RK4 — at omega_max dt ~ 0.2 its phase error is ~1e-5 per period — split exactly at
the maneuver's switch times so the jumps of Omega0' keep it fourth order.

Measurements (same layout as the MuJoCo plant, :class:`mjslew.plants.layout.MeasurementLayout`):
    [dx, dy, dtheta, dx', dy', dtheta', beam angles - theta0 (m/2), beam rates - Omega0 (m/2)]
with (dx, dy) the mass-centre point in the commanded frame and dtheta the hub-angle error.
"""

from __future__ import annotations

import time

import numpy as np

from mjslew.plants.layout import MeasurementLayout
from mjslew.model.quasimodal import Quasimodal
from mjslew.trajectory import Trajectory
from mjslew.plants.common import SimulationError, TimeGrid

__all__ = ["LinearPlant", "simulate"]

P2 = np.array([[0.0, -1.0], [1.0, 0.0]])


class LinearPlant:
    """Eqs. (3a)-(3c) for a quasimodal model and a bang-bang slew."""

    def __init__(self, qm: Quasimodal, man):
        self.qm, self.man = qm, man
        self.switch_times = tuple(float(s) for s in man.switch_times)
        N = qm.N
        self.N = N
        self.n = 6 + 2 * N
        n = self.n
        ie, ide = slice(6, 6 + N), slice(6 + N, 6 + 2 * N)
        self.ie, self.ide = ie, ide
        # A(t) = A0 + Omega0 A1 + Omega0' A3 + Omega0^2 A2
        A0 = np.zeros((n, n)); A1 = np.zeros((n, n)); A2 = np.zeros((n, n)); A3 = np.zeros((n, n))
        A0[0:2, 2:4] = np.eye(2)
        A0[4, 5] = 1.0
        A1[2:4, 2:4] = -2.0 * P2
        A3[2:4, 0:2] = -P2
        A2[2:4, 0:2] = np.eye(2)
        A0[ie, ide] = np.eye(N)
        A0[ide, ie] = -qm.Lambda_e
        A0[ide, ide] = -qm.D_e
        A2[ide, ie] = qm.K22
        self.A0, self.A1, self.A2, self.A3 = A0, A1, A2, A3
        p = qm.E_e_star.shape[1]
        self.p = p
        # u = [T1, T2, T3 (perturbation), T_e (p)];  T_r = T3 + sum T_e
        Bu = np.zeros((n, 3 + p))
        Bu[2, 0] = qm.e1
        Bu[3, 1] = qm.e1
        Tr = np.zeros(3 + p); Tr[2] = 1.0; Tr[3:] = 1.0
        Bu[5] = qm.e2 * Tr
        Bu[ide] = np.outer(qm.E3, Tr) + np.outer(qm.E2, np.eye(3 + p)[1])
        Bu[ide, 3:] += qm.E_e_star
        self.Bu = Bu
        self.r = np.zeros(n)
        self.r[ide] = -qm.Psi_e                     # multiplied by Omega0'
        # outputs
        m2 = len(qm.sen_s)
        self.m2 = m2
        lay = MeasurementLayout(m2)
        self.layout = lay
        X, Y, TH = lay.X, lay.Y, lay.THETA
        P, R = lay.hub_pos.start, lay.hub_rate.start
        Cy = np.zeros((lay.size, n))
        Cy[P + X, 0] = qm.e1                                      # mass-centre point, eq. (1a)
        Cy[P + Y, 1] = qm.e1; Cy[P + Y, ie] = qm.E2
        Cy[P + TH, 4] = qm.e2; Cy[P + TH, ie] = qm.E3             # hub angle, eq. (1b)
        Cy[R + X, 2] = qm.e1
        Cy[R + Y, 3] = qm.e1; Cy[R + Y, ide] = qm.E2
        Cy[R + TH, 5] = qm.e2; Cy[R + TH, ide] = qm.E3
        for j in range(m2):
            a, r = lay.sen_ang.start + j, lay.sen_rate.start + j
            Cy[a, 4] = qm.e2; Cy[a, ie] = qm.C_e[j]
            Cy[r, 5] = qm.e2; Cy[r, ide] = qm.C_e[j]
        self.Cy = Cy
        self.tip_row = np.zeros(n); self.tip_row[ie] = qm.tip_w
        self.tip_ang_row = np.zeros(n); self.tip_ang_row[4] = qm.e2; self.tip_ang_row[ie] = qm.E3 + qm.tip_slope

    def step(self, t, x, u, dt) -> np.ndarray:
        """One step of classical RK4 from t to t + dt [s] with u held, split exactly at switches.

        Omega0' jumps at the maneuver's switch times, which in general fall inside a step: RK4
        across the jump drops to first order there (tip off by ~1e-4 relative at 1 ms).  So
        the step is split at every switch time inside (t, t + dt), and each piece is an RK4
        step on which Omega0' is constant (its value at the piece's midpoint) and Omega0 is
        evaluated where RK4 asks (it is continuous).  Fourth order holds across the switch.
        """
        bu = self.Bu @ u
        t_end = t + dt
        cuts = [s for s in self.switch_times if t < s < t_end - 1e-12 * dt]
        a = t
        for b in cuts + [t_end]:
            x = self._rk4(a, b - a, x, bu)
            a = b
        return x

    def _rk4(self, t, h, x, bu):
        Wd = float(self.man.scalars(t + 0.5 * h)[1])        # constant on this piece
        A0, b0 = self._stage(t, Wd)
        Am, bm = self._stage(t + 0.5 * h, Wd)
        A1, b1 = self._stage(t + h, Wd)
        k1 = A0 @ x + b0 + bu
        k2 = Am @ (x + 0.5 * h * k1) + bm + bu
        k3 = Am @ (x + 0.5 * h * k2) + bm + bu
        k4 = A1 @ (x + h * k3) + b1 + bu
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    def _stage(self, t, Wd):
        W = self.man.scalars(t)[0]
        return self.A0 + W * self.A1 + Wd * self.A3 + (W * W) * self.A2, Wd * self.r

    def measure(self, x) -> np.ndarray:
        """The measurement vector of a state.

        Parameters
        ----------
        x : np.ndarray
            (6 + 2N,) state [v_t, v_t', v3, v3', v_e, v_e'] (mass-normalised modal coordinates
            [kg^1/2 m] and their rates [kg^1/2 m/s]).

        Returns
        -------
        np.ndarray
            (6 + m,) y = C_y x in the :class:`~mjslew.plants.layout.MeasurementLayout` order,
            SI units ([m], [rad], [m/s], [rad/s]).
        """
        return self.Cy @ x


def simulate(plant: LinearPlant, grid: TimeGrid, *, scenario: str, I_C: float, d: float,
             controller=None, progress=None) -> Trajectory:
    """Step the linear plant from rest over ``grid``.

    ``controller`` (:class:`mjslew.controllers.Controller`, optional) is reset, then its
    ``step(t, y)`` gives the perturbation inputs for every step from the measurements
    (layout :class:`mjslew.plants.layout.MeasurementLayout`); its ``estimates()`` (``tip_est`` [m],
    ``f_est``) are recorded at the samples, after the update with y(t).  ``I_C`` [kg m^2]
    gives the reported feedforward torque, ``d`` [m] the hub-centre to mass-centre distance.
    """
    from mjslew.plants.mujoco import stack_estimates
    man, dt = plant.man, grid.dt
    x = np.zeros(plant.n)
    ns = grid.n_samples
    X = np.zeros((ns, plant.n))
    U = np.zeros((ns, 3 + plant.p))
    u = np.zeros(3 + plant.p)
    if controller is not None:
        controller.reset()
    est = controller is not None and callable(getattr(controller, "estimates", None))
    rows = []
    wall = time.perf_counter()
    k = 0
    for i in range(grid.n_steps + 1):
        t = i * dt
        if controller is not None:
            u = np.asarray(controller.step(t, plant.measure(x)), dtype=float)
        if est and i % grid.decim == 0:           # estimate at t (after the update with y(t))
            rows.append(controller.estimates())
        if i % grid.decim == 0:
            X[k], U[k] = x, u
            k += 1
            if not np.all(np.isfinite(x)):
                raise SimulationError("linear model: non-finite state", t)
            if progress is not None:
                progress.update(t)
        if i == grid.n_steps:
            break
        x = plant.step(t, x, u, dt)
    wall = time.perf_counter() - wall
    ests = stack_estimates(rows)
    TE, FE = ests.get("tip_est"), ests.get("f_est")
    tt = grid.t
    theta0, Om0 = man.angle(tt), man.rate(tt)
    Y = X @ plant.Cy.T
    dx, dy, dth = Y[:, 0], Y[:, 1], Y[:, 2]
    # hub centre: mass-centre point minus R(dtheta)(d, 0), then into the world frame
    hx_r, hy_r = dx - d * np.cos(dth), dy - d * np.sin(dth)
    c, s = np.cos(theta0), np.sin(theta0)
    hub = np.column_stack([c * hx_r - s * hy_r, s * hx_r + c * hy_r, theta0 + dth])
    hub_rate = np.gradient(hub, tt, axis=0)
    hub_rate[:, 2] = Om0 + Y[:, 5]
    m2 = plant.m2
    sensors = np.stack([theta0[:, None] + Y[:, 6:6 + m2], Om0[:, None] + Y[:, 6 + m2:]], axis=2)
    controls = U.copy()
    # report the actual hub torque: perturbation + commanded I_C Omega0' (exact step average)
    controls[:, 2] += I_C * _step_average_accel(man, tt, dt)
    return Trajectory(plant="linear", scenario=scenario, t=tt, hub=hub, hub_rate=hub_rate,
                      v_hub=Y[:, :3].copy(), tip=X @ plant.tip_row, tip_angle=theta0 + X @ plant.tip_ang_row,
                      sensors=sensors, controls=controls, theta0=theta0, tip_est=TE, f_est=FE,
                      meta={"dt": dt, "steps": grid.n_steps, "wall_s": wall, "N": plant.N,
                            "closed_loop": controller is not None})


def _step_average_accel(man, t, dt):
    """Mean of Omega0' over [t, t + dt): the exact impulse a zero-order hold must deliver."""
    return (man.rate(np.asarray(t) + dt) - man.rate(t)) / dt
