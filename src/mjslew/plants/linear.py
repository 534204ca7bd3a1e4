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

Two implementations of the same integrator: the compiled loops of
:mod:`mjslew.plants.linear_kernels` (block structure, the default of :func:`simulate`) and
the NumPy reference :meth:`LinearPlant.step` (dense A(t) = A0 + Omega0 A1 + Omega0' A3 +
Omega0^2 A2, ``simulate(..., compiled=False)``); they agree to round-off.  The compiled
form needs the maneuver's Omega0' piecewise constant between its switch times
(:func:`accel_table`) and, in closed loop, a controller with a compiled step; otherwise the
reference runs and ``meta["compiled_fallback"]`` says why.

Options of the plant (not of the design model): ``residual`` adds the static response of the
truncated modes to the displacement outputs and the tip (``model.residual_flexibility``;
:meth:`LinearPlant._residual`, ``docs/quasimodal.md``), and ``simulate(..., substeps=n)`` runs
n RK4 steps per physics step (automatic only when omega_max dt > RK4_OMEGA_DT).
"""

from __future__ import annotations

import time

import numpy as np

from mjslew.plants.layout import MeasurementLayout
from mjslew.model.quasimodal import Quasimodal, Residual
from mjslew.trajectory import Trajectory
from mjslew.errors import UserCodeError
from mjslew.plants.common import SimulationError, TimeGrid

__all__ = ["LinearPlant", "simulate", "accel_table"]

P2 = np.array([[0.0, -1.0], [1.0, 0.0]])


# Piecewise-constant check of a maneuver (accel_table): Omega0' sampled inside each segment
# must equal its midpoint value to ACCEL_RTOL of the peak (the maneuvers' own formulas agree to
# ~1e-16; a smooth acceleration differs at first order), and Omega0 must equal the table's
# piecewise-linear value to RATE_RTOL of its scale (cumulative round-off of the formulas).
ACCEL_RTOL = 1e-12
RATE_RTOL = 1e-9
_FRACTIONS = (1e-6, 0.25, 0.5, 0.75, 1.0 - 1e-6)
# Automatic substeps (simulate, substeps=None): RK4 substeps of dt / n with omega_max dt / n <=
# this.  RK4 is stable for |omega h| < 2.83 on the imaginary axis; at 2 it already damps a mode by
# ~30 % per step, so plants whose stiffest mode is below it (the paper's 7 modes at the chain's dt:
# 0.22) keep one step, and many-mode plants (n_modes >= ~20 at 1 ms) get enough to stay stable.
RK4_OMEGA_DT = 2.0
# "Just before t" (LinearPlant.accel_before, the compiled _accel_before): t - eps max(|t|, 1 s).
ACCEL_LEFT_EPS = 1e-9


def accel_table(man):
    """Breakpoint table of a maneuver whose Omega0' is piecewise constant, or the reason it is not.

    Returns ``((tb, Wb, acc), None)`` with tb (K,) the switch times [s] (ascending, distinct),
    Wb (K,) Omega0 at them [rad/s] and acc (K + 1,) the constant Omega0' [rad/s^2] of each
    segment (acc[j] on [tb[j-1], tb[j]), open at both ends), so that on segment j
    Omega0(t) = Wb[j-1] + acc[j] (t - tb[j-1]) exactly (Wb[0], tb[0] for j = 0); or
    ``(None, reason)`` (one line) when the maneuver is not of that form.  Checked by sampling
    ``accel`` and ``rate`` inside every segment.
    """
    kind = getattr(man, "kind", type(man).__name__)
    tb = np.unique(np.asarray(man.switch_times, dtype=float))
    if tb.size == 0:
        return None, f"maneuver {kind!r}: no switch times, so no piecewise-constant acceleration table"
    span = max(float(tb[-1] - tb[0]), 1.0)
    edges = np.concatenate([[tb[0] - span], tb, [tb[-1] + 2.0 * span]])   # outer segments sampled too
    mids = 0.5 * (edges[:-1] + edges[1:])
    acc = np.asarray(man.accel(mids), dtype=float)
    Wb = np.asarray(man.rate(tb), dtype=float)
    a_scale = max(float(np.max(np.abs(acc))), 1e-300)
    w_scale = float(np.max(np.abs(Wb))) + a_scale * span
    # every segment's sample points in one call: a maneuver's accel/rate cost a Python loop over
    # its terms per call (a shaped slew on 7 modes has 3^7 impulses), not per segment
    fr = np.array(_FRACTIONS)
    lo, hi = edges[:-1], edges[1:]
    ts = (lo[:, None] + (hi - lo)[:, None] * fr[None, :])                      # (K + 1, 5)
    ta = np.concatenate([[tb[0]], tb])                                          # segment j's anchor
    Wa = np.concatenate([[Wb[0]], Wb])
    da = np.abs(np.asarray(man.accel(ts.ravel()), dtype=float).reshape(ts.shape) - acc[:, None])
    dw = np.abs(np.asarray(man.rate(ts.ravel()), dtype=float).reshape(ts.shape)
                - (Wa[:, None] + acc[:, None] * (ts - ta[:, None])))
    bad = np.argwhere((da > ACCEL_RTOL * a_scale) | (dw > RATE_RTOL * w_scale))
    if bad.size:
        t_bad = ts[bad[0][0], bad[0][1]]
        return None, (f"maneuver {kind!r}: Omega0' is not constant between its switch times "
                      f"(at t = {t_bad:.6g} s); the compiled plant needs a piecewise-constant "
                      "acceleration")
    return (tb, Wb, acc), None


class LinearPlant:
    """Eqs. (3a)-(3c) for a quasimodal model and a maneuver.

    ``table`` is the maneuver's acceleration table (:func:`accel_table`) the compiled loops
    need, or None with ``compiled_reason`` saying why (then only the NumPy :meth:`step` runs).

    ``residual`` (:class:`mjslew.model.quasimodal.Residual`, optional: ``model.residual_flexibility``)
    adds the static response of the truncated modes to the displacement outputs,
    y = C_y x + D_y u_prev + d_y Omega0'(t-) (:meth:`measure`; ``docs/quasimodal.md``).
    Without it D_y and d_y are zero and every output is the paper's C_y x, bit for bit.
    """

    def __init__(self, qm: Quasimodal, man, residual: Residual | None = None):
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
        # a vehicle whose appendages are not on one line: the Coriolis coupling of the elastic
        # modes, -2 Omega0 G_ee v_e' - Omega0' G_ee v_e (VehicleQuasimodal.A_full, docs/vehicle.md)
        # and the Euler-force stiffness -Omega0' K_E,ee; the centrifugal load + Omega0^2 Psi_c_e
        # enters the load below (all zero for appendages on one line)
        G_ee = None if getattr(qm, "collinear", True) else np.asarray(qm.G_ee, dtype=float)
        self.r2 = None
        if G_ee is not None:
            A1[ide, ide] = -2.0 * G_ee
            A3[ide, ie] = -(G_ee + np.asarray(qm.K_E_bar, dtype=float)[3:, 3:])
            self.r2 = np.zeros(n)
            self.r2[ide] = np.asarray(qm.Psi_c_e, dtype=float)      # multiplied by Omega0^2
        self.G_ee = G_ee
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
        # a vehicle: every appendage's tip deflection, tips = X @ tip_rows.T [m]
        tips_w = getattr(qm, "tips_w", None)
        self.tip_names = tuple(a.name for a in qm.modes.fe.vehicle.appendages) if tips_w is not None else ()
        self.tip_rows = None
        if tips_w is not None:
            self.tip_rows = np.zeros((len(tips_w), n))
            self.tip_rows[:, ie] = tips_w
        # the block form the compiled loops use: Lambda_e, D_e diagonal (eq. 1a), K_22 dense
        self.lam, self.dmp = np.diag(qm.Lambda_e).copy(), np.diag(qm.D_e).copy()
        self.K22 = np.ascontiguousarray(qm.K22, dtype=float)
        self.r_e = np.ascontiguousarray(-qm.Psi_e, dtype=float)
        self._residual(residual, Tr)
        self.table, self.compiled_reason = accel_table(man)
        if not (np.array_equal(qm.Lambda_e, np.diag(self.lam)) and np.array_equal(qm.D_e, np.diag(self.dmp))):
            self.table, self.compiled_reason = None, "Lambda_e or D_e is not diagonal"
        if G_ee is not None:
            self.table, self.compiled_reason = None, ("non-collinear appendages: the Coriolis coupling G_ee "
                                                      "has no compiled form")

    def _residual(self, res, Tr) -> None:
        """D_y, d_y (and the tip's) of the static residual-flexibility correction; zeros without one.

        Truncated mode k (K of them) under the held input u and the maneuver: modal load
        f_k = B_k u + r_k Omega0', with B_k built as the elastic rows of B_u (T_r through E3,
        T2 through E2, the beam torques through E_e*) and r_k = -Psi_k, eq. (3c); static
        response v_k = f_k / omega_k^2.  Displacement outputs get C_k v_k, with C_k the
        elastic columns of C_y's displacement rows (E2 in dy, E3 in dtheta, C_e in the beam
        angles), the tip w_k(L) and the tip angle psi_k + w_k'(L).  Rate outputs get nothing:
        between the zero-order-hold steps the static part is constant, so its derivative is
        zero there (an impulse at each step, which a sampled rate does not see).
        """
        n_u = 3 + self.p
        lay = self.layout
        self.residual = res
        self.Dy = np.zeros((lay.size, n_u))         # [m, rad per N, N m]
        self.dy = np.zeros(lay.size)                # [m, rad per rad/s^2]
        self.tip_D, self.tip_d = np.zeros(n_u), 0.0
        self.tip_ang_D, self.tip_ang_d = np.zeros(n_u), 0.0
        if res is None:
            return
        if res.C_e.shape[0] != self.m2 or res.E_e_star.shape[1] != self.p:
            raise ValueError(f"residual: {res.C_e.shape[0]} sensors and {res.E_e_star.shape[1]} actuators, "
                             f"the model has {self.m2} and {self.p}")
        Btr = np.outer(res.E3, Tr) + np.outer(res.E2, np.eye(n_u)[1])
        Btr[:, 3:] += res.E_e_star                  # (K, 3 + p) modal loads per input
        rtr = -res.Psi_e                            # (K,) modal load per unit Omega0'
        g = res.compliance                          # 1 / omega_k^2
        Ctr = np.zeros((lay.size, res.K))           # displacement rows only
        Ctr[lay.hub_pos.start + lay.Y] = res.E2
        Ctr[lay.hub_pos.start + lay.THETA] = res.E3
        Ctr[lay.sen_ang] = res.C_e
        self.Dy = Ctr @ (g[:, None] * Btr)
        self.dy = Ctr @ (g * rtr)
        self.tip_D, self.tip_d = res.tip_w @ (g[:, None] * Btr), float(res.tip_w @ (g * rtr))
        ang = res.E3 + res.tip_slope
        self.tip_ang_D, self.tip_ang_d = ang @ (g[:, None] * Btr), float(ang @ (g * rtr))

    def substeps_for(self, dt: float) -> int:
        """RK4 substeps per physics step dt [s] so that omega_max dt / n <= RK4_OMEGA_DT (at least 1)."""
        w = float(np.max(self.qm.omega)) if self.N else 0.0
        return max(1, int(np.ceil(w * dt / RK4_OMEGA_DT - 1e-12)))

    def accel_before(self, t) -> float:
        """Omega0' [rad/s^2] just before t [s]: the maneuver's load on the structure that the
        state at t has seen (the left limit at a switch time; 0 before the slew)."""
        return float(self.man.scalars(t - ACCEL_LEFT_EPS * max(abs(t), 1.0))[1])

    def step(self, t, x, u, dt) -> np.ndarray:
        """One step of classical RK4 from t to t + dt [s] with u held, split exactly at switches.

        Omega0' jumps at the maneuver's switch times, which in general fall inside a step: RK4
        across the jump drops to first order there (tip off by ~1e-4 relative at 1 ms).  So
        the step is split at every switch time inside (t, t + dt), and each piece is an RK4
        step with Omega0 and Omega0' evaluated where RK4 asks - Omega0' at the piece's two
        ends taken just inside it, so a jump at a switch is seen from this piece's side (for
        a piecewise-constant Omega0' every stage then has the piece's one value; a smooth one,
        e.g. ``maneuver.kind = "smooth"``, is sampled at each stage).  Fourth order holds
        across the switch and inside smooth pieces.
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
        eps = 1e-9 * h                                      # the ends, from inside the piece
        A0, b0 = self._stage(t, float(self.man.scalars(t + eps)[1]))
        Am, bm = self._stage(t + 0.5 * h, float(self.man.scalars(t + 0.5 * h)[1]))
        A1, b1 = self._stage(t + h, float(self.man.scalars(t + h - eps)[1]))
        k1 = A0 @ x + b0 + bu
        k2 = Am @ (x + 0.5 * h * k1) + bm + bu
        k3 = Am @ (x + 0.5 * h * k2) + bm + bu
        k4 = A1 @ (x + h * k3) + b1 + bu
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    def _stage(self, t, Wd):
        W = self.man.scalars(t)[0]
        b = Wd * self.r if self.r2 is None else Wd * self.r + (W * W) * self.r2
        return self.A0 + W * self.A1 + Wd * self.A3 + (W * W) * self.A2, b

    def propagate(self, t, x, u, dt, n_steps: int = 1, *, compiled: bool = True) -> np.ndarray:
        """``n_steps`` steps of dt [s] from t [s] with u = [T1, T2, T3, T_e] [N, N, N m, N m] held.

        The state after them, (6 + 2N,) (``x`` is not modified): the compiled kernel
        (:func:`mjslew.plants.linear_kernels.propagate`) or, with ``compiled=False`` or no
        acceleration table, :meth:`step` repeated.
        """
        x = np.array(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if compiled and self.table is not None:
            from mjslew.plants import linear_kernels as lk
            T, M = lk.tables(self)
            lk.propagate(float(t), float(dt), int(n_steps), x, self.Bu @ u, T, self.N, M)
            return x
        for i in range(n_steps):
            x = self.step(t + i * dt, x, u, dt)
        return x

    def measure(self, x, u_prev=None, accel: float = 0.0) -> np.ndarray:
        """The measurement vector of a state.

        Parameters
        ----------
        x : np.ndarray
            (6 + 2N,) state [v_t, v_t', v3, v3', v_e, v_e'] (mass-normalised modal coordinates
            [kg^1/2 m] and their rates [kg^1/2 m/s]).
        u_prev : np.ndarray, optional
            (3 + p,) the input [N, N, N m, N m ...] held over the step that ended at x (only
            with a residual-flexibility correction; default zero).
        accel : float
            Omega0' [rad/s^2] just before the time of x (:meth:`accel_before`; idem).

        Returns
        -------
        np.ndarray
            (6 + m,) y = C_y x (+ D_y u_prev + d_y Omega0' with a residual correction) in the
            :class:`~mjslew.plants.layout.MeasurementLayout` order, SI units ([m], [rad],
            [m/s], [rad/s]).
        """
        y = self.Cy @ x
        if self.residual is not None:
            if u_prev is not None:
                y = y + self.Dy @ np.asarray(u_prev, dtype=float)
            y = y + self.dy * accel
        return y


# The compiled loops run this many steps between progress reports (a whole number of samples).
CHUNK_STEPS = 20000


def simulate(plant: LinearPlant, grid: TimeGrid, *, scenario: str, I_C: float, d: float,
             controller=None, compiled: bool = True, progress=None, keep_state: bool = False,
             substeps: int | None = None) -> Trajectory:
    """Step the linear plant from rest over ``grid``.

    ``controller`` (:class:`mjslew.controllers.Controller`, optional) is reset, then its
    ``step(t, y)`` gives the perturbation inputs for every step from the measurements
    (layout :class:`mjslew.plants.layout.MeasurementLayout`); its ``estimates()`` (``tip_est`` [m],
    ``f_est``) are recorded at the samples, after the update with y(t).  ``I_C`` [kg m^2]
    gives the reported feedforward torque, ``d`` [m] the hub-centre to mass-centre distance
    along the beam (a vehicle: the (2,) mass centre c from the hub centre in the hub frame).

    ``compiled`` (default) runs the numba loops of :mod:`mjslew.plants.linear_kernels`: the
    open loop, or the closed loop with the controller's compiled step inside it (the paper's
    :class:`mjslew.control.runtime.Runtime` through :func:`mjslew.control.fastcb.step_y`, any
    other controller through its ``compiled_step``/``compiled_params``; such a generic
    controller's estimates are not recorded, as on MuJoCo).  Without a compiled form, or with
    ``compiled=False``, the NumPy reference loop runs; ``meta["compiled"]`` says which ran and
    ``meta["compiled_fallback"]`` why the reference ran when the compiled loop was asked for.
    A non-finite state raises :class:`SimulationError` with the time of the sample it shows in.
    ``keep_state`` records the state x at the samples (both loops keep it anyway) in
    ``Trajectory.state`` (T, 6 + 2N) [kg^1/2 m, kg^1/2 m/s]; then ``tip = state @ plant.tip_row``
    (plus, with a residual-flexibility correction, the truncated modes' static tip
    ``u_prev @ plant.tip_D + Omega0'(t-) plant.tip_d``, which is not a function of the state).
    With the correction every displacement output, the tip and the tip angle include the
    static response of the truncated modes to the input held over the step before each
    sample and to Omega0' just before it (:meth:`LinearPlant.measure`); the controller sees
    the same corrected measurements.  ``meta["residual_modes"]`` is K (0 without it).
    ``substeps``: RK4 substeps of dt / substeps per physics step (the controller still runs
    at dt, u held); default :meth:`LinearPlant.substeps_for` (1 unless the stiffest modelled
    mode would be near RK4's stability limit); ``meta["substeps"]`` says how many ran.
    """
    n_sub = plant.substeps_for(grid.dt) if substeps is None else int(substeps)
    if n_sub < 1:
        raise ValueError(f"substeps = {substeps!r}: must be >= 1")
    if controller is not None:
        controller.reset()
    kind, reason = _compiled_form(plant, controller) if compiled else (None, None)
    meta_extra = {"compiled": kind is not None}
    if reason is not None:
        meta_extra["compiled_fallback"] = reason
    try:
        if kind is None:
            X, U, UP, est, wall = _run_numpy(plant, grid, controller, progress, n_sub)
        else:
            X, U, UP, est, wall = _run_compiled(plant, grid, controller, kind, progress, n_sub)
    except (SimulationError, UserCodeError) as e:
        stopped = getattr(e, "_stopped", None)    # (X, U, UP, estimates, samples before the failure)
        if stopped is not None and stopped[-1] > 1:
            e.partial = _assemble(plant, grid, *stopped[:4], float("nan"), stopped[-1], scenario=scenario,
                                  I_C=I_C, d=d, controller=controller, n_sub=n_sub, keep_state=keep_state,
                                  meta_extra={**meta_extra, "failed": str(e), "failed_at_s": getattr(e, "t", None)})
        raise
    return _assemble(plant, grid, X, U, UP, est, wall, grid.n_samples, scenario=scenario, I_C=I_C, d=d,
                     controller=controller, n_sub=n_sub, keep_state=keep_state, meta_extra=meta_extra)


def _assemble(plant, grid, X, U, UP, est, wall, n, *, scenario, I_C, d, controller, n_sub, keep_state,
              meta_extra) -> Trajectory:
    """The Trajectory of the first ``n`` samples of a run's arrays (all of them, or those
    before a failure: then it is ``SimulationError.partial``)."""
    X, U, UP = X[:n], U[:n], UP[:n]
    TE, FE = est.get("tip_est"), est.get("f_est")
    TE = None if TE is None or len(TE) < n else TE[:n]
    FE = None if FE is None or len(FE) < n else FE[:n]
    man, dt = plant.man, grid.dt
    tt = grid.t[:n]
    theta0, Om0 = man.angle(tt), man.rate(tt)
    Y = X @ plant.Cy.T
    tip, tip_ang = X @ plant.tip_row, X @ plant.tip_ang_row
    if plant.residual is not None:            # the truncated modes' static part (LinearPlant._residual)
        AP = np.array([plant.accel_before(float(ti)) for ti in tt])
        Y = Y + UP @ plant.Dy.T + AP[:, None] * plant.dy
        tip = tip + UP @ plant.tip_D + AP * plant.tip_d
        tip_ang = tip_ang + UP @ plant.tip_ang_D + AP * plant.tip_ang_d
    dx, dy, dth = Y[:, 0], Y[:, 1], Y[:, 2]
    if np.ndim(d) == 0:
        # hub centre: mass-centre point minus R(dtheta)(d, 0), then into the world frame
        hx_r, hy_r = dx - d * np.cos(dth), dy - d * np.sin(dth)
    else:
        # a vehicle: minus R(dtheta) c, c the mass centre from the hub centre in the hub frame
        cx, cy = float(d[0]), float(d[1])
        hx_r = dx - (cx * np.cos(dth) - cy * np.sin(dth))
        hy_r = dy - (cx * np.sin(dth) + cy * np.cos(dth))
    c, s = np.cos(theta0), np.sin(theta0)
    hub = np.column_stack([c * hx_r - s * hy_r, s * hx_r + c * hy_r, theta0 + dth])
    hub_rate = np.gradient(hub, tt, axis=0) if n > 1 else np.zeros_like(hub)
    hub_rate[:, 2] = Om0 + Y[:, 5]
    m2 = plant.m2
    sensors = np.stack([theta0[:, None] + Y[:, 6:6 + m2], Om0[:, None] + Y[:, 6 + m2:]], axis=2)
    controls = U.copy()
    # report the actual hub torque: perturbation + commanded I_C Omega0' (exact step average)
    controls[:, 2] += I_C * _step_average_accel(man, tt, dt)
    return Trajectory(plant="linear", scenario=scenario, t=tt, hub=hub, hub_rate=hub_rate,
                      v_hub=Y[:, :3].copy(), tip=tip, tip_angle=theta0 + tip_ang,
                      sensors=sensors, controls=controls, theta0=theta0, tip_est=TE, f_est=FE,
                      state=X if keep_state else None,
                      meta={"dt": dt, "steps": grid.n_steps, "wall_s": wall, "N": plant.N,
                            "residual_modes": 0 if plant.residual is None else plant.residual.K,
                            "substeps": n_sub,
                            "closed_loop": controller is not None, **meta_extra,
                            **_tips_meta(plant, X)})


def _tips_meta(plant, X) -> dict:
    """``{"tips_m": {name: [m, ...]}}`` of a vehicle's plant (every appendage's tip), else ``{}``."""
    if plant.tip_rows is None:
        return {}
    T = X @ plant.tip_rows.T
    return {"tips_m": {name: T[:, i].tolist() for i, name in enumerate(plant.tip_names)}}


def _compiled_form(plant: LinearPlant, controller):
    """("open" | "paper" | "generic", None) or (None, why the NumPy reference must run)."""
    from mjslew.control.runtime import Runtime
    if plant.table is None:
        return None, plant.compiled_reason
    if controller is None:
        return "open", None
    if isinstance(controller, Runtime):
        if type(controller).step is not Runtime.step:
            return None, f"controller {type(controller).__name__} overrides Runtime.step (no compiled form of it)"
        return "paper", None
    if callable(getattr(controller, "compiled_step", None)) and callable(getattr(controller, "compiled_params", None)):
        return "generic", None
    return None, f"controller {type(controller).__name__} has no compiled step (compiled_step, compiled_params)"


def _run_numpy(plant: LinearPlant, grid: TimeGrid, controller, progress, n_sub: int = 1):
    """The NumPy reference loop: (X, U, U_prev, estimates, wall [s]).

    U_prev[k] is the input held over the step before sample k (zero at t = 0), for the
    residual-flexibility outputs."""
    from mjslew.plants.mujoco import stack_estimates
    dt = grid.dt
    x = np.zeros(plant.n)
    ns = grid.n_samples
    X = np.zeros((ns, plant.n))
    U = np.zeros((ns, 3 + plant.p))
    UP = np.zeros((ns, 3 + plant.p))
    u = np.zeros(3 + plant.p)
    res = plant.residual is not None
    est = controller is not None and callable(getattr(controller, "estimates", None))
    rows = []
    wall = time.perf_counter()
    k = 0
    try:
        for i in range(grid.n_steps + 1):
            t = i * dt
            u_prev = u
            if controller is not None:
                y = plant.measure(x, u_prev, plant.accel_before(t)) if res else plant.measure(x)
                u = np.array(controller.step(t, y), dtype=float)      # a copy: u_prev must not alias it
            if est and i % grid.decim == 0:           # estimate at t (after the update with y(t))
                rows.append(controller.estimates())
            if i % grid.decim == 0:
                X[k], U[k], UP[k] = x, u, u_prev
                k += 1
                if not np.all(np.isfinite(x)):
                    k -= 1                            # the samples before this one are what finished
                    raise SimulationError("linear model: non-finite state", t)
                if progress is not None:
                    progress.update(t)
            if i == grid.n_steps:
                break
            if n_sub == 1:
                x = plant.step(t, x, u, dt)
            else:
                h = dt / n_sub
                for q in range(n_sub):
                    x = plant.step(t + q * h, x, u, h)
    except (SimulationError, UserCodeError) as e:
        e._stopped = (X, U, UP, stack_estimates(rows[:k]) if len(rows) >= k else {}, k)
        raise
    wall = time.perf_counter() - wall
    return X, U, UP, stack_estimates(rows), wall


def _run_compiled(plant: LinearPlant, grid: TimeGrid, controller, kind: str, progress, n_sub: int = 1):
    """The compiled loop of ``kind`` ("open", "paper", "generic"), in chunks: (X, U, U_prev, estimates, wall [s])."""
    from mjslew.plants import linear_kernels as lk
    dt, decim, n_steps = grid.dt, grid.decim, grid.n_steps
    T, M = lk.tables(plant)
    tabs = (T, plant.N, M)
    Z = np.zeros((6, plant.n))                   # row 0: the state, from rest
    ns = grid.n_samples
    X = np.zeros((ns, plant.n))
    U = np.zeros((ns, 3 + plant.p))
    Cy, Bu = _csr(plant.Cy), _csr(plant.Bu)
    # residual flexibility: flag, D_y (compressed rows), d_y; UP[0] carries u_prev between chunks
    rargs = (int(plant.residual is not None), _csr(plant.Dy), np.ascontiguousarray(plant.dy))
    UP = np.zeros((ns + 1, 3 + plant.p))
    if kind == "paper":
        rt = controller
        E = np.zeros((ns, rt.n_E))

        def run(i0, i1):
            return lk.paper_closed_loop(i0, i1, n_steps, dt, decim, Z, X, U, E, Cy, Bu, rt.F, rt.I, *tabs,
                                        *rargs, UP, n_sub)
    elif kind == "generic":
        from mjslew.controllers.base import compiled_user_code
        with compiled_user_code(controller, "compiled_step", plant="linear"):
            fn = lk.generic_closed_loop(controller.compiled_step)
        P = np.ascontiguousarray(controller.compiled_params(), dtype=np.float64)

        def run(i0, i1):
            with compiled_user_code(controller, "compiled_step", plant="linear", t=i0 * dt):
                return fn(i0, i1, n_steps, dt, decim, Z, X, U, P, Cy, Bu, *tabs, *rargs, UP, n_sub)
    else:
        def run(i0, i1):
            return lk.open_loop(i0, i1, n_steps, dt, decim, Z, X, *tabs, n_sub)
    chunk = decim * max(1, CHUNK_STEPS // decim)
    wall = time.perf_counter()
    i0 = 0
    while i0 <= n_steps:
        i1 = min(i0 + chunk, n_steps + 1)
        bad = run(i0, i1)
        if bad >= 0:
            e = SimulationError("linear model: non-finite state", bad * decim * dt)
            e._stopped = (X, U, UP[1:], {}, int(bad))         # the samples before it finished
            raise e
        if progress is not None:
            progress.update((i1 - 1) // decim * decim * dt)
        i0 = i1
    wall = time.perf_counter() - wall
    est = {}
    if kind == "paper":
        est = {"tip_est": E[:, rt.ipos] @ rt.tip_w, "f_est": E[:, rt.n_C + rt.n_O:].copy()}
    return X, U, UP[1:], est, wall


def _csr(A: np.ndarray) -> tuple:
    """Compressed rows (ptr, idx, val) of a dense matrix: its exact nonzeros, row by row."""
    A = np.asarray(A, dtype=float)
    rows, cols = np.nonzero(A)
    ptr = np.zeros(A.shape[0] + 1, dtype=np.int64)
    np.add.at(ptr, rows + 1, 1)
    return np.cumsum(ptr), cols.astype(np.int64), np.ascontiguousarray(A[rows, cols])


def _step_average_accel(man, t, dt):
    """Mean of Omega0' over [t, t + dt): the exact impulse a zero-order hold must deliver."""
    return (man.rate(np.asarray(t) + dt) - man.rate(t)) / dt
