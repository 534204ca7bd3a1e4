"""The MuJoCo truth plant under the maneuver feedforward (and, optionally, a controller).

The commanded torque of the rigid slew, I_C Omega0'(t), is applied at the hub as the exact
impulse per step (the step average of Omega0', so the bang-bang switch inside a step costs
nothing). Modal damping is part of the model (tendon dampers, :mod:`mjslew.model.mjcf`).

Open loop, Python touches the physics only at recorded samples: ``mj_step(m, d, n)`` runs
the steps between them in C, and each sample is read between ``mj_step1`` and ``mj_step2``
so the sensors describe the state at exactly the sample time. Any MuJoCo warning, a
non-finite state or a divergence (|tip| > 2 L) stops the run with the time it happened.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import replace

import mujoco
import numpy as np

from mjslew.plants.layout import MeasurementLayout
from mjslew.model.mjcf import Chain
from mjslew.trajectory import Trajectory
from mjslew.plants.common import SimulationError, TimeGrid

__all__ = ["SensorMap", "simulate", "feedforward"]

# The compiled closed loop runs mj_step(m, d, chunk) between failure checks and progress
# updates: ~0.25 s of physics, at most 20000 steps (under a second of wall even at 400 links).
CHUNK_S = 0.25
CHUNK_MAX_STEPS = 20_000
# A tip farther than this many beam lengths from the undeformed line means divergence.
DIVERGED_TIP_OVER_L = 2.0


class SensorMap:
    """Named sensor slices into ``d.sensordata`` (resolved once, used every sample)."""

    def __init__(self, m: mujoco.MjModel, sen_names):
        def adr(name):
            s = m.sensor(name)
            return int(s.adr[0]), int(s.dim[0])

        def one(name, k=0):
            a, _ = adr(name)
            return a + k
        self.hub = np.array([one("hub_x_pos"), one("hub_y_pos"), one("hub_theta_pos")])
        self.hub_rate = np.array([one("hub_x_vel"), one("hub_y_vel"), one("hub_theta_vel")])
        self.cm = np.array([one("cm_pos", 0), one("cm_pos", 1)])
        self.cm_vel = np.array([one("cm_vel", 0), one("cm_vel", 1)])
        self.tip = one("tip_pos_hub", 1)
        self.tip_ang, self.tip_rate = one("tip_ang"), one("tip_rate")
        self.sen_ang = np.array([one(f"{s}_ang") for s in sen_names], dtype=int)
        self.sen_rate = np.array([one(f"{s}_rate") for s in sen_names], dtype=int)
        # the index array S of mjslew.plants.kernels.measure_into (layout: kernels.S_*)
        self.index = np.concatenate([[self.cm[0], self.cm[1], self.cm_vel[0], self.cm_vel[1], self.hub[2],
                                      self.hub_rate[2], len(self.sen_ang)], self.sen_ang,
                                     self.sen_rate]).astype(np.int64)


def feedforward(man, I_C: float, n_steps: int, dt: float) -> np.ndarray:
    """Hub torque per step: I_C times the step average of Omega0' (exact angular impulse)."""
    t = np.arange(n_steps) * dt
    return I_C * (man.rate(t + dt) - man.rate(t)) / dt


_WARNINGS: list = []          # MuJoCo's warning texts of the current run (see mujoco_warnings)


@contextmanager
def mujoco_warnings():
    """Capture MuJoCo's warning texts instead of printing them / writing MUJOCO_LOG.TXT.

    The handler is process-global, so the previous one is restored in ``finally``. The
    per-type counters in ``d.warning`` still count, and are what the drivers check.
    """
    prev = mujoco.get_mju_user_warning()
    _WARNINGS.clear()
    mujoco.set_mju_user_warning(_WARNINGS.append)
    try:
        yield _WARNINGS
    finally:
        mujoco.set_mju_user_warning(prev)


def _what(name: str) -> str:
    """Warning name plus MuJoCo's own text, when it was captured."""
    return f"{name} ({_WARNINGS[0].strip()})" if _WARNINGS else name


def _failure_time(d, t_expected: float, dt: float) -> float:
    """Start time of the failing step. On a bad acceleration MuJoCo resets the state and its
    clock to 0 and carries on, so after a run of steps that should have ended at t_expected,
    d.time counts the steps taken since the reset: the failing step started t_expected - d.time."""
    if d.time < t_expected - 0.5 * dt:
        return t_expected - d.time
    return d.time


def _check(m, d, L, where="", *, t_expected=None):
    """Raise on any MuJoCo warning or a non-finite state (cheap enough to call every sample)."""
    t_exp = d.time if t_expected is None else t_expected
    if not np.isfinite(d.qvel.sum() + d.qpos.sum()):
        raise SimulationError("MuJoCo: non-finite state", _failure_time(d, t_exp, m.opt.timestep))
    counts = d.warning.number
    if counts.any():
        i = int(np.flatnonzero(counts)[0])
        raise SimulationError(_what(f"MuJoCo warning {mujoco.mjtWarning(i).name}{where}"),
                              _failure_time(d, t_exp, m.opt.timestep))


def simulate(chain: Chain, man, grid: TimeGrid, *, scenario: str, I_C: float,
             progress=None, keep_qpos: bool = False):
    """Open-loop run of the truth plant under the maneuver feedforward.

    Returns the :class:`Trajectory`, or ``(trajectory, qpos)`` with ``keep_qpos`` (the joint
    positions at every sample, for rendering).
    """
    m = chain.model
    if abs(m.opt.timestep - grid.dt) > 1e-15:
        raise ValueError(f"time grid dt {grid.dt} differs from the model's {m.opt.timestep}")
    d = mujoco.MjData(m)
    sm = SensorMap(m, chain.sen_names)
    a_T3 = m.actuator("T3").id
    ff = feedforward(man, I_C, grid.n_steps, grid.dt)
    ns, nu = grid.n_samples, m.nu
    S = np.zeros((ns, len(d.sensordata)))
    U = np.zeros((ns, nu))
    Q = np.zeros((ns, m.nq))
    L = chain.hb.L
    wall = time.perf_counter()
    with mujoco_warnings():
        _open_loop_steps(m, d, grid, sm, ff, a_T3, S, U, Q, L, progress)
    wall = time.perf_counter() - wall
    traj = _trajectory(chain, man, grid, S, U, sm, scenario=scenario, wall=wall)
    return (traj, Q) if keep_qpos else traj


def _open_loop_steps(m, d, grid, sm, ff, a_T3, S, U, Q, L, progress):
    """Fill S, U, Q sample by sample; the steps between samples run in C."""
    step = 0
    for k in range(grid.n_samples):
        mujoco.mj_step1(m, d)                    # sensors (pos, vel) at t = step * dt
        S[k] = d.sensordata
        Q[k] = d.qpos
        if abs(S[k, sm.tip]) > DIVERGED_TIP_OVER_L * L:
            raise SimulationError("MuJoCo: diverged (|tip| > 2 L)", d.time)
        if step >= grid.n_steps:
            U[k] = d.ctrl
            break
        d.ctrl[a_T3] = ff[step]
        U[k] = d.ctrl
        mujoco.mj_step2(m, d)
        step += 1
        end = step + grid.decim - 1
        while step < end:                        # runs of constant feedforward, in C
            run = step + 1
            while run < end and ff[run] == ff[step]:
                run += 1
            d.ctrl[a_T3] = ff[step]
            mujoco.mj_step(m, d, run - step)
            step = run
        _check(m, d, L, t_expected=step * grid.dt)
        if progress is not None:
            progress.update(d.time)


def _trajectory(chain, man, grid, S, U, sm, *, scenario, wall, extra_meta=None):
    t = grid.t
    theta0 = man.angle(t)
    c, s = np.cos(theta0), np.sin(theta0)
    cm = S[:, sm.cm]
    # mass-centre point and its velocity in the commanded (rotating) frame
    dx, dy = c * cm[:, 0] + s * cm[:, 1], -s * cm[:, 0] + c * cm[:, 1]
    hub = S[:, sm.hub]
    v_hub = np.column_stack([dx, dy, hub[:, 2] - theta0])
    sensors = np.stack([S[:, sm.sen_ang], S[:, sm.sen_rate]], axis=2)
    meta = {"dt": grid.dt, "steps": grid.n_steps, "wall_s": wall,
            "steps_per_s": grid.n_steps / wall if wall > 0 else float("nan"),
            "links": chain.links, "rule": chain.rule}
    meta.update(extra_meta or {})
    return Trajectory(plant="mujoco", scenario=scenario, t=t, hub=hub, hub_rate=S[:, sm.hub_rate],
                      v_hub=v_hub, tip=S[:, sm.tip], tip_angle=S[:, sm.tip_ang], sensors=sensors,
                      controls=U, theta0=theta0, meta=meta)


# ------------------------------------------------------------------------------------------
# closed loop: the compensator as a per-step control callback
# ------------------------------------------------------------------------------------------


@contextmanager
def control_callback(fn):
    """Install ``fn`` as MuJoCo's process-global ``mjcb_control``; always removed on exit."""
    mujoco.set_mjcb_control(fn)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)


def measurement(sm: SensorMap, sd: np.ndarray, theta0: float, Omega0: float) -> np.ndarray:
    """Perturbed measurements from sensor data, laid out by :class:`mjslew.plants.layout.MeasurementLayout`.

    theta0 [rad] and Omega0 [rad/s] are the commanded angle and rate at the sample time.  The
    formula is the compiled :func:`mjslew.plants.kernels.measure_into`, shared with every
    native callback.
    """
    from mjslew.plants.kernels import measure_into
    y = np.empty(MeasurementLayout(len(sm.sen_ang)).size)
    measure_into(np.ascontiguousarray(sd, dtype=np.float64), sm.index, float(theta0), float(Omega0), y)
    return y


def _check_chunk(m, d, H, sm, nsd, L, t_expected, dt, decim, t_reset=None):
    """After a chunk of compiled steps: report a warning, NaN or divergence with its time.

    A bad acceleration makes MuJoCo reset the state and its clock and carry on (overwriting
    early history rows), so its time comes from the clock (:func:`_failure_time`); a
    divergence without a reset is found in the recorded history.
    """
    bad = bool(d.warning.number.any()) or not np.isfinite(d.qvel.sum() + d.qpos.sum())
    if bad:
        counts = d.warning.number
        what = f"MuJoCo warning {mujoco.mjtWarning(int(np.flatnonzero(counts)[0])).name}" if counts.any() \
            else "MuJoCo: non-finite state"
        t_fail = t_reset if t_reset is not None else _failure_time(d, t_expected, dt)
        raise SimulationError(_what(f"{what} (closed loop, compiled callback)"), t_fail)
    rows = H[:, :nsd]
    clock = rows[:, m.sensor("clock").adr[0]]
    rec = ~np.isnan(clock)
    diverged = rec & ~(np.abs(rows[:, sm.tip]) <= DIVERGED_TIP_OVER_L * L)
    if diverged.any():
        raise SimulationError("MuJoCo closed loop: diverged (|tip| > 2 L)",
                              float(clock[np.flatnonzero(diverged)[0]]))


def simulate_closed(chain: Chain, man, grid: TimeGrid, controller, *, scenario: str, I_C: float,
                    progress=None, keep_qpos: bool = False, compiled: bool = False):
    """Closed-loop run: ``controller`` (:class:`mjslew.controllers.Controller`) runs inside
    ``mjcb_control`` at every physics step.

    With ``compiled`` and a controller that offers ``compiled_mujoco`` (the paper's
    compensator: :mod:`mjslew.control.fastcb`) or ``compiled_step`` + ``compiled_params``
    (any controller: :mod:`mjslew.plants.kernels`), a native callback runs instead of the
    Python ``step``; both give the same trajectory to round-off.  Otherwise ``compiled`` is
    ignored and ``meta["compiled_callback"]`` says which ran.
    """
    m = chain.model
    if abs(m.opt.timestep - grid.dt) > 1e-15:
        raise ValueError(f"time steps differ: model {m.opt.timestep}, grid {grid.dt}")
    d = mujoco.MjData(m)
    sm = SensorMap(m, chain.sen_names)
    ff = feedforward(man, I_C, grid.n_steps + 1, grid.dt)
    ff[-1] = 0.0
    t_steps = np.arange(grid.n_steps + 1) * grid.dt
    theta0 = np.asarray(man.angle(t_steps), dtype=float)   # commanded motion at every step
    omega0 = np.asarray(man.rate(t_steps), dtype=float)
    acts = np.array([m.actuator(n).id for n in ("T1", "T2", "T3") + tuple(chain.act_names)])
    dt = grid.dt
    failure = []
    controller.reset()
    native = callable(getattr(controller, "compiled_mujoco", None))
    generic = callable(getattr(controller, "compiled_step", None)) and callable(
        getattr(controller, "compiled_params", None))
    compiled = bool(compiled) and (native or generic)
    has_est = callable(getattr(controller, "estimates", None))

    def step_index(t):
        return min(int(np.floor(t / dt + 0.5)), len(ff) - 1)

    def py_callback(m_, d_):
        try:
            t = d_.time
            k = step_index(t)
            y = measurement(sm, d_.sensordata, theta0[k], omega0[k])
            u = np.array(controller.step(t, y), dtype=float)
            u[2] += ff[k]
            d_.ctrl[acts] = u
        except Exception as e:  # noqa: BLE001 - re-raised by the driver after the step
            failure.append(e)
            raise

    ns = grid.n_samples
    nsd, nu, nq = len(d.sensordata), m.nu, m.nq
    L = chain.hb.L
    est = {}
    if compiled:
        if native:
            fc = controller.compiled_mujoco(model=m, data=d, sensor_map=sm, act_ids=acts, ff=ff,
                                            theta0=theta0, omega0=omega0)
        else:
            from mjslew.plants.kernels import CompiledController
            fc = CompiledController(controller, model=m, data=d, sensor_map=sm, act_ids=acts, ff=ff,
                                    theta0=theta0, omega0=omega0)
        nE = fc.n_record
        H = np.full((ns, nsd + nu + nE + nq), np.nan)
        chunk = grid.decim * max(1, min(int(round(CHUNK_S / (grid.decim * dt))),
                                        CHUNK_MAX_STEPS // grid.decim))
        wall = time.perf_counter()
        try:
            cb = fc.install_pointer(H, grid.decim)
            with control_callback(cb), mujoco_warnings():
                done = 0
                while done < grid.n_steps:
                    n = min(chunk, grid.n_steps - done)
                    mujoco.mj_step(m, d, n)
                    done += n
                    _check_chunk(m, d, H, sm, nsd, L, done * dt, dt, grid.decim, fc.failure_time)
                    if progress is not None:
                        progress.update(d.time)
                mujoco.mj_step1(m, d)               # the last sample: the callback records it
        finally:
            fc.release()
        S, U = H[:, :nsd], H[:, nsd:nsd + nu]
        est = fc.estimates_from_history(H[:, nsd + nu:nsd + nu + nE])
        Q = H[:, nsd + nu + nE:] if keep_qpos else None
        _check_chunk(m, d, H, sm, nsd, L, grid.n_steps * dt, dt, grid.decim, fc.failure_time)
    else:
        S = np.zeros((ns, nsd))
        U = np.zeros((ns, nu))
        Q = np.zeros((ns, nq)) if keep_qpos else None
        rows = []
        wall = time.perf_counter()
        with control_callback(py_callback), mujoco_warnings():
            for k in range(ns):
                mujoco.mj_step1(m, d)            # sensors at t, then the control callback
                if failure:
                    raise failure[0]
                S[k] = d.sensordata
                U[k] = d.ctrl
                if has_est:
                    rows.append(controller.estimates())
                if keep_qpos:
                    Q[k] = d.qpos
                if not abs(S[k, sm.tip]) <= DIVERGED_TIP_OVER_L * L:
                    raise SimulationError("MuJoCo closed loop: diverged (|tip| > 2 L)", d.time)
                if k == ns - 1:
                    break
                mujoco.mj_step2(m, d)
                if grid.decim > 1:
                    mujoco.mj_step(m, d, grid.decim - 1)
                if failure:
                    raise failure[0]
                _check(m, d, L, " (closed loop)", t_expected=(k + 1) * grid.decim * dt)
                if progress is not None:
                    progress.update(d.time)
        est = stack_estimates(rows)
    wall = time.perf_counter() - wall
    traj = _trajectory(chain, man, grid, S, U, sm, scenario=scenario, wall=wall,
                       extra_meta={"closed_loop": True, "compiled_callback": bool(compiled)})
    traj = replace(traj, tip_est=est.get("tip_est"), f_est=est.get("f_est"))
    return (traj, Q) if keep_qpos else traj


def stack_estimates(rows: list) -> dict:
    """Per-sample ``estimates()`` dicts -> arrays for the recorded keys (``tip_est``, ``f_est``)."""
    out = {}
    if rows:
        for key in ("tip_est", "f_est"):
            if key in rows[0]:
                out[key] = np.array([np.asarray(r[key], dtype=float) for r in rows])
    return out
