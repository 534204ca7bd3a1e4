"""The MuJoCo truth plant under the maneuver feedforward (and, optionally, a controller).

The commanded torque of the rigid slew, I_C Omega0'(t), is applied at the hub as the exact
impulse per step (the step average of Omega0', so the bang-bang switch inside a step costs
nothing).  The drivers step ``chain.sim_model``; modal damping is either inside it (tendon
dampers) or, under semi-implicit Euler, added by the compiled ``mjcb_passive`` of
:mod:`mjslew.plants.kernels` for the MjData they serve (:func:`physics`).

Every run is recorded by its control callback (open loop: the compiled feedforward
recorder :data:`mjslew.plants.kernels.openloop_callback`; closed loop: the controller's
compiled step, or the Python callback), which stores [sensordata | ctrl | controller record
| qpos | qvel] of the state at the start of every ``decim``-th step; ``mj_step(m, d, n)``
runs chunks of steps in C between checks.
After each chunk a MuJoCo warning, a non-finite state or a divergence (|tip| > 2 L) stops
the run with the time it happened: the start of the step in which MuJoCo warned (its clock
restarts at 0 when it resets a bad state, so the time is reconstructed from it), or the
first recorded sample past the divergence bound.  Section angles and rates are sums of the
hub and hinge coordinates (:func:`mjslew.plants.kernels.measure_into`; exact, no tendons).
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import replace

import mujoco
import numpy as np

from mjslew.plants.layout import MeasurementLayout
from mjslew.model.mjcf import Chain
from mjslew.trajectory import Trajectory
from mjslew.errors import UserCodeError
from mjslew.plants.common import SimulationError, TimeGrid

__all__ = ["SensorMap", "VehicleSensorMap", "sensor_map", "simulate", "simulate_closed", "feedforward", "measurement", "physics",
           "control_callback", "mujoco_warnings", "stack_estimates"]

# Compiled runs step mj_step(m, d, chunk) between failure checks and progress updates:
# ~0.25 s of physics, at most 20000 steps (under a second of wall even at 400 links).
CHUNK_S = 0.25
CHUNK_MAX_STEPS = 20_000
CHUNK_WALL_S = 1.0          # and at most ~1 s of wall time, so progress never sticks on slow models
# A tip farther than this many beam lengths from the undeformed line means divergence.
DIVERGED_TIP_OVER_L = 2.0


class SensorMap:
    """Where each measured quantity is: sensor slices of ``d.sensordata`` (hub joints, the
    mass-centre point, tip deflection, clock) and, for the section angles, the hub hinge's
    address and the number of beam hinges inboard of each section (resolved once)."""

    def __init__(self, m: mujoco.MjModel, sen_names):
        def one(name, k=0):
            return int(m.sensor(name).adr[0]) + k
        self.hub = np.array([one("hub_x_pos"), one("hub_y_pos"), one("hub_theta_pos")])
        self.hub_rate = np.array([one("hub_x_vel"), one("hub_y_vel"), one("hub_theta_vel")])
        self.cm = np.array([one("cm_pos", 0), one("cm_pos", 1)])
        self.cm_vel = np.array([one("cm_vel", 0), one("cm_vel", 1)])
        self.tip = one("tip_pos_hub", 1)
        self.clock = one("clock")
        j = m.joint("hub_theta")
        self.hub_q = int(j.qposadr[0])
        if int(j.dofadr[0]) != self.hub_q:
            raise ValueError("SensorMap: hub_theta's qpos and dof addresses differ (not an mjslew chain)")
        self.sen_count = np.array([self._inboard(m, s) for s in sen_names], dtype=np.int64)
        self.tip_count = self._inboard(m, "tip")
        # the index array S of mjslew.plants.kernels.measure_into (layout: kernels.S_*)
        self.index = np.concatenate([[self.cm[0], self.cm[1], self.cm_vel[0], self.cm_vel[1], self.hub_q,
                                      len(self.sen_count)], self.sen_count]).astype(np.int64)

    def _inboard(self, m, site: str) -> int:
        """Beam hinges between the hub and ``site``; they must be the dofs right after hub_theta."""
        hub = m.body("hub").id
        b = int(m.site(site).bodyid[0])
        dofs = []
        while b != hub:
            if b == 0:
                raise ValueError(f"SensorMap: site {site!r} is not on the hub's beam")
            for jid in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if m.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE or m.jnt_qposadr[jid] != m.jnt_dofadr[jid]:
                    raise ValueError(f"SensorMap: joint {jid} inboard of {site!r} is not a plain hinge")
                dofs.append(int(m.jnt_dofadr[jid]))
            b = int(m.body_parentid[b])
        if sorted(dofs) != list(range(self.hub_q + 1, self.hub_q + 1 + len(dofs))):
            raise ValueError(f"SensorMap: the hinges inboard of {site!r} do not follow hub_theta")
        return len(dofs)

    def angles(self, Q: np.ndarray, counts=None) -> np.ndarray:
        """Absolute section angles (T, m/2) [rad] from joint positions Q (T, nq) (or rates from
        velocities): hub_theta plus the inboard hinges, summed in the order measure_into uses."""
        counts = self.sen_count if counts is None else np.asarray(counts)
        n = int(max(counts.max(initial=0), self.tip_count)) + 1
        cum = np.cumsum(np.asarray(Q)[:, self.hub_q:self.hub_q + n], axis=1)
        return cum[:, counts]

    def tip_angles(self, Q: np.ndarray) -> np.ndarray:
        """Absolute tip-section angle (T,) [rad] from joint positions (or its rate from velocities)."""
        return self.angles(Q, [self.tip_count])[:, 0]


class VehicleSensorMap(SensorMap):
    """:class:`SensorMap` of a vehicle chain (:func:`mjslew.model.vehicle.build_chain`).

    A section of appendage a is hub_theta plus a's hinges inboard of it; they follow
    hub_theta only on the first appendage.  ``sen_dofs`` lists each sensor's hinge dofs;
    ``kernel_ok`` says whether every sensor is on the first appendage (then the compiled
    :func:`mjslew.plants.kernels.measure_into` applies, with the same prefix counts);
    otherwise :func:`measurement` computes y in NumPy and the closed loop runs the Python
    callback.  ``tips``: per appendage (name, x column, y column, n_a) of ``{A}_tip_pos_hub``.
    """

    def __init__(self, m: mujoco.MjModel, sen_names, vehicle):
        self.vehicle = vehicle
        self.sen_dofs = [self._dofs(m, s) for s in sen_names]
        hq = int(m.joint("hub_theta").qposadr[0])
        self.kernel_ok = all(d == list(range(hq + 1, hq + 1 + len(d))) for d in self.sen_dofs)
        super().__init__(m, list(sen_names) if self.kernel_ok else [])
        if not self.kernel_ok:                  # the counts the base class could not resolve
            self.sen_count = np.array([len(d) for d in self.sen_dofs], dtype=np.int64)
        self.tips = []
        for app in vehicle.appendages:
            adr = int(m.sensor(f"{app.name}_tip_pos_hub").adr[0])
            self.tips.append((app.name, adr, adr + 1, np.asarray(app.normal, dtype=float)))
        # the divergence check reads one column: the hub-frame component of the first tip
        # along which its deflection lies (exact at 0/180 deg; the larger component otherwise)
        nx, ny = self.tips[0][3]
        self.tip = self.tips[0][2] if abs(ny) >= abs(nx) else self.tips[0][1]

    @staticmethod
    def _dofs(m, site: str) -> list:
        """Hinge dofs between the hub and ``site``, root first."""
        hub = m.body("hub").id
        b = int(m.site(site).bodyid[0])
        dofs = []
        while b != hub:
            for jid in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                dofs.append(int(m.jnt_dofadr[jid]))
            b = int(m.body_parentid[b])
        return sorted(dofs)

    def angles(self, Q: np.ndarray, counts=None) -> np.ndarray:
        """Absolute section angles (T, m/2) [rad] at the sensors (or rates from velocities)."""
        if counts is not None or self.kernel_ok:
            return super().angles(Q, counts)
        Q = np.asarray(Q)
        h = Q[:, self.hub_q]
        return np.column_stack([h + Q[:, d].sum(axis=1) for d in self.sen_dofs]) if self.sen_dofs \
            else np.zeros((len(Q), 0))

    def tip_deflections(self, S: np.ndarray) -> np.ndarray:
        """(T, n_app) tip deflection of every appendage along its normal n_a in the hub frame [m]."""
        return np.column_stack([S[:, cx] * n[0] + S[:, cy] * n[1] for _, cx, cy, n in self.tips])


def sensor_map(chain) -> SensorMap:
    """The :class:`SensorMap` of a chain (a :class:`VehicleSensorMap` for a vehicle chain)."""
    m = chain.sim_model
    if _is_vehicle(chain):
        return VehicleSensorMap(m, chain.sen_names, chain.vehicle)
    return SensorMap(m, chain.sen_names)


def _is_vehicle(chain) -> bool:
    return hasattr(chain, "hinge_app")


def _length(chain) -> float:
    """The length [m] of the divergence bound: the beam's, or a vehicle's first appendage's."""
    return chain.vehicle.appendages[0].length if _is_vehicle(chain) else chain.hb.L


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


_PASSIVE_LOCK = threading.Lock()
_PASSIVE_USERS = [0]           # simulations inside physics() (the callback stays while > 0)


@contextmanager
def physics(chain: Chain, d: mujoco.MjData):
    """Complete the physics of ``chain.sim_model`` for the MjData ``d`` while inside.

    With ``chain.damping_form == "passive"`` the modal damping -C_bb q_b' (``damping_matrix``
    [N m s/rad] on the hinge rates) is added in ``mjcb_passive`` by the compiled
    :data:`mjslew.plants.kernels.passive_callback`, which serves ``d`` (found through its
    mjData pointer) and nothing else.  The callback is process-global: it is installed while
    any simulation is inside this context and removed when the last one leaves (also on an
    exception).  With ``"tendons"`` the damping is in the model and this does nothing.
    Everything that steps ``sim_model`` (the drivers, ``mjd_transitionFD``, ``rollout`` with
    this ``d``) must run inside it.
    """
    if chain.damping_form != "passive":
        yield d
        return
    from mjslew.plants import kernels as K
    m = chain.sim_model
    C = np.ascontiguousarray(chain.damping_matrix, dtype=np.float64)
    first = f"{chain.vehicle.appendages[0].name}_joint_1" if _is_vehicle(chain) else "joint_1"
    dof0 = int(m.joint(first).dofadr[0])
    if C.shape != (m.nv - dof0, m.nv - dof0):
        raise ValueError(f"damping matrix {C.shape} does not fit the {m.nv - dof0} hinge dofs")
    slot = K.claim_row(K.PASSIVE_TABLE, d._address, [d.qvel.ctypes.data, d.qfrc_passive.ctypes.data,
                                                     C.ctypes.data, C.shape[0], dof0])
    with _PASSIVE_LOCK:
        _PASSIVE_USERS[0] += 1
        mujoco.set_mjcb_passive(K.passive_callback.ctypes)
    try:
        yield d
    finally:
        with _PASSIVE_LOCK:
            _PASSIVE_USERS[0] -= 1
            if _PASSIVE_USERS[0] == 0:
                mujoco.set_mjcb_passive(None)
        K.PASSIVE_TABLE[slot, :] = 0
        del C


def _failure_time(d, dt: float, t_reset) -> float:
    """Start time [s] of the step in which MuJoCo first warned.

    On a bad state MuJoCo resets the state and its clock to 0 and carries on, and the
    warning counters restart with the reset, so neither the clock nor the counters after a
    chunk tell when it happened (they describe the last reset).  The callback records
    ``t_reset``, the time of its last call before the first reset: the failing step itself
    when the bad acceleration was found in its forward pass (mj_checkAcc), the step before
    when a bad position/velocity was found at the start of the next one (mj_checkPos/Vel).
    MuJoCo's own first warning text says ``Time = %.4f`` (the failing step's start), which
    picks between those two exact candidates (they are a step apart, dt > 1e-4 here);
    without the text the warning type decides.  No reset (a warning that does not reset):
    the text's time on the step grid, else the clock.
    """
    import re
    hit = re.search(r"Time = ([-+0-9.eE]+)", _WARNINGS[0]) if _WARNINGS else None
    t_text = float(hit.group(1).rstrip(".")) if hit else None
    if t_reset is not None:
        cands = (t_reset, t_reset + dt)
        if t_text is not None:
            return min(cands, key=lambda c: abs(c - t_text))
        n = d.warning.number
        W = mujoco.mjtWarning
        pos_vel = n[int(W.mjWARN_BADQPOS)] or n[int(W.mjWARN_BADQVEL)]
        return cands[1] if pos_vel and not n[int(W.mjWARN_BADQACC)] else cands[0]
    if t_text is not None:
        return float(np.floor(t_text / dt + 0.5) * dt)
    return float(d.time)


def _check_chunk(m, d, H, sm, nsd, L, t_reset=None, where="", rows=slice(None)):
    """After a chunk of compiled steps: report a warning, NaN or divergence with its time
    (:func:`_failure_time`); a divergence without a reset is found in the recorded history
    (the first sample past the bound) among ``rows``, the samples recorded since the last
    check (earlier ones were checked then, and without a reset they are not rewritten)."""
    counts = d.warning.number
    bad = bool(counts.any()) or t_reset is not None or not np.isfinite(d.qvel.sum() + d.qpos.sum())
    if bad:
        what = f"MuJoCo warning {mujoco.mjtWarning(int(np.flatnonzero(counts)[0])).name}" if counts.any() \
            else "MuJoCo: non-finite state"
        raise SimulationError(_what(f"{what}{where}"), _failure_time(d, m.opt.timestep, t_reset))
    part = H[rows]
    clock = part[:, sm.clock]
    rec = ~np.isnan(clock)
    diverged = rec & ~(np.abs(part[:, sm.tip]) <= DIVERGED_TIP_OVER_L * L)
    if diverged.any():
        raise SimulationError(f"MuJoCo{where}: diverged (|tip| > 2 L)",
                              float(clock[np.flatnonzero(diverged)[0]]))


def _chunk_steps(grid: TimeGrid) -> int:
    """Steps per chunk between checks: a whole number of samples, ~CHUNK_S of physics."""
    return grid.decim * max(1, min(int(round(CHUNK_S / (grid.decim * grid.dt))),
                                   CHUNK_MAX_STEPS // grid.decim))


def _run_chunks(m, d, grid, H, sm, L, progress, reset_time, where, state=None):
    """mj_step in chunks with a check after each, then mj_step1 for the last sample.

    After steps 0 .. done - 1 the callback has recorded the samples up to (done - 1) // decim;
    each check looks at the rows recorded since the previous one (and one before, to spare
    an off-by-one).  ``state`` (a dict, optional) receives ``checked`` (rows verified so far)
    and ``backup`` (a copy of the first rows once verified: a MuJoCo reset inside a chunk
    replays from t = 0 and overwrites at most one chunk of rows from the start), for
    :func:`_partial_rows`."""
    chunk = _chunk_steps(grid)
    state = {} if state is None else state
    nb = min(H.shape[0], chunk // grid.decim + 2)
    backup = state["backup"] = np.full((nb, H.shape[1]), np.nan)
    state["checked"] = 0
    # the first chunk is one sample; later ones are sized from the measured step cost to
    # ~CHUNK_WALL_S of wall time (a 200-link chain at ~9 ms a step: a 20 000-step chunk would
    # keep progress silent for 3 min).  Chunks only split mj_step calls: same trajectory.
    size = grid.decim
    done, checked = 0, 0
    while done < grid.n_steps:
        n = min(size, grid.n_steps - done)
        t_wall = time.perf_counter()
        mujoco.mj_step(m, d, n)
        per_step = (time.perf_counter() - t_wall) / n
        done += n
        fit = int(CHUNK_WALL_S / max(per_step, 1e-9)) // grid.decim * grid.decim
        size = max(grid.decim, min(chunk, fit))
        hi = (done - 1) // grid.decim + 1
        _check_chunk(m, d, H, sm, m.nsensordata, L, reset_time(), where, slice(max(checked - 1, 0), hi))
        if checked < nb:
            backup[checked:min(hi, nb)] = H[checked:min(hi, nb)]
        checked = state["checked"] = hi
        if progress is not None:
            progress.update(d.time)
    mujoco.mj_step1(m, d)                     # the last sample: the callback records it
    _check_chunk(m, d, H, sm, m.nsensordata, L, reset_time(), where, slice(max(checked - 1, 0), None))


def _partial_rows(H, sm, L, state, reset_t) -> int:
    """Rows of the history ``H`` that hold the flight before its failure (restored in place
    from ``state["backup"]`` when MuJoCo reset the state and replayed from t = 0).

    After a reset: the rows verified before the failing chunk (the failure is at most one
    chunk, <= CHUNK_S of physics, later).  Otherwise: the rows up to the first one not
    recorded, not finite or past the divergence bound (|tip| > 2 L)."""
    checked = int(state.get("checked", 0))
    if reset_t is not None:
        b = state.get("backup")
        if b is not None:
            k = min(len(b), checked)
            H[:k] = b[:k]
        return checked
    ok = np.all(np.isfinite(H), axis=1) & (np.abs(H[:, sm.tip]) <= DIVERGED_TIP_OVER_L * L)
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else H.shape[0]


def _attach_partial(e, chain, man, grid, H, sm, state, reset_t, *, scenario, wall, nsd, nu, nq, nv,
                    extra_meta=None, n_rec=0):
    """Give the failure ``e`` the trajectory up to it (``e.partial``), when any sample finished."""
    try:
        n = _partial_rows(H, sm, _length(chain), state, reset_t)
        if n < 2:                       # a single sample (t = 0) tells nothing
            return
        Hp = H[:n]
        S, U = Hp[:, :nsd], Hp[:, nsd:nsd + nu]
        Q, V = Hp[:, nsd + nu + n_rec:nsd + nu + n_rec + nq], Hp[:, nsd + nu + n_rec + nq:]
        meta = {**(extra_meta or {}), "failed": str(e), "failed_at_s": getattr(e, "t", None)}
        e.partial = _trajectory(chain, man, grid, S, U, Q, V, sm, scenario=scenario, wall=wall,
                                extra_meta=meta, n=n)
    except Exception:  # noqa: BLE001 - the partial record is a courtesy; the failure is what matters
        pass


def simulate(chain: Chain, man, grid: TimeGrid, *, scenario: str, I_C: float,
             progress=None, keep_qpos: bool = False):
    """Open-loop run of the truth plant under the maneuver feedforward.

    The compiled recorder (:data:`mjslew.plants.kernels.openloop_callback`) sets the
    feedforward each step and records every sample; Python only checks between chunks.
    Returns the :class:`Trajectory`, or ``(trajectory, qpos)`` with ``keep_qpos`` (the joint
    positions at every sample, for rendering).
    """
    from mjslew.plants import kernels as K
    m = chain.sim_model
    if abs(m.opt.timestep - grid.dt) > 1e-15:
        raise ValueError(f"time grid dt {grid.dt} differs from the model's {m.opt.timestep}")
    d = mujoco.MjData(m)
    sm = sensor_map(chain)
    ff = feedforward(man, I_C, grid.n_steps + 1, grid.dt)
    G = np.concatenate([[grid.dt, len(ff), sm.clock, -1.0, -1.0], ff]).astype(np.float64)
    nsd, nu, nq, nv = m.nsensordata, m.nu, m.nq, m.nv
    H = np.full((grid.n_samples, nsd + nu + nq + nv), np.nan)
    L = _length(chain)
    slot = K.claim_row(K.OPENLOOP_TABLE, d._address, [
        G.ctypes.data, G.size, d.sensordata.ctypes.data, nsd, d.ctrl.ctypes.data, nu,
        d.qpos.ctypes.data, nq, d.qvel.ctypes.data, nv, H.ctypes.data, H.shape[0], H.shape[1],
        grid.decim, m.actuator("T3").id])

    def reset_time():
        return None if G[K.G_RESET] < 0 else float(G[K.G_RESET])
    wall = time.perf_counter()
    state = {}
    try:
        with physics(chain, d), control_callback(K.openloop_callback.ctypes), mujoco_warnings():
            _run_chunks(m, d, grid, H, sm, L, progress, reset_time, "", state)
    except SimulationError as e:
        _attach_partial(e, chain, man, grid, H, sm, state, reset_time(), scenario=scenario,
                        wall=time.perf_counter() - wall, nsd=nsd, nu=nu, nq=nq, nv=nv)
        raise
    finally:
        K.OPENLOOP_TABLE[slot, :] = 0
    wall = time.perf_counter() - wall
    S, U = H[:, :nsd], H[:, nsd:nsd + nu]
    Q, V = H[:, nsd + nu:nsd + nu + nq], H[:, nsd + nu + nq:]
    traj = _trajectory(chain, man, grid, S, U, Q, V, sm, scenario=scenario, wall=wall)
    return (replace(traj, qvel=V.copy()), Q) if keep_qpos else traj


def _trajectory(chain, man, grid, S, U, Q, V, sm, *, scenario, wall, extra_meta=None, n=None):
    t = grid.t if n is None else grid.t[:n]
    theta0 = man.angle(t)
    c, s = np.cos(theta0), np.sin(theta0)
    cm = S[:, sm.cm]
    # mass-centre point and its velocity in the commanded (rotating) frame
    dx, dy = c * cm[:, 0] + s * cm[:, 1], -s * cm[:, 0] + c * cm[:, 1]
    hub = S[:, sm.hub].copy()
    # the slides measure the hub's displacement; the hub centre in the world frame starts at
    # the hub body's position (-c: the undeformed mass centre is the world origin), as the
    # linear plant's and the FE beam's hub columns do
    hub[:, :2] += chain.model.body("hub").pos[:2]
    v_hub = np.column_stack([dx, dy, hub[:, 2] - theta0])
    sensors = np.stack([sm.angles(Q), sm.angles(V)], axis=2)
    meta = {"dt": grid.dt, "steps": grid.n_steps, "wall_s": wall,
            "steps_per_s": grid.n_steps / wall if wall > 0 else float("nan"),
            "links": chain.links, "rule": chain.rule, "damping_form": chain.damping_form}
    meta.update(extra_meta or {})
    tip = S[:, sm.tip]
    if isinstance(sm, VehicleSensorMap):       # every appendage's tip along its normal n_a
        W = sm.tip_deflections(S)
        tip = W[:, 0].copy()
        meta["tips_m"] = {name: W[:, i].tolist() for i, (name, *_) in enumerate(sm.tips)}
    return Trajectory(plant="mujoco", scenario=scenario, t=t, hub=hub, hub_rate=S[:, sm.hub_rate],
                      v_hub=v_hub, tip=tip, tip_angle=sm.tip_angles(Q), sensors=sensors,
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


def measurement(sm: SensorMap, d: mujoco.MjData, theta0: float, Omega0: float) -> np.ndarray:
    """Perturbed measurements of the state of ``d``, laid out by :class:`mjslew.plants.layout.MeasurementLayout`.

    theta0 [rad] and Omega0 [rad/s] are the commanded angle and rate at the sample time; the
    sensors and joint state of ``d`` must describe the same instant (after ``mj_step1``, or
    inside the control callback).  The formula is the compiled
    :func:`mjslew.plants.kernels.measure_into`, shared with every native callback.
    """
    from mjslew.plants.kernels import measure_into
    y = np.empty(MeasurementLayout(len(sm.sen_count)).size)
    if isinstance(sm, VehicleSensorMap) and not sm.kernel_ok:
        return _measure_vehicle(sm, d, float(theta0), float(Omega0), y)
    measure_into(d.sensordata, d.qpos, d.qvel, sm.index, float(theta0), float(Omega0), y)
    return y


def _measure_vehicle(sm: VehicleSensorMap, d, th0: float, W: float, y: np.ndarray) -> np.ndarray:
    """:func:`mjslew.plants.kernels.measure_into` for sensors on any appendage (NumPy): the
    same rigid entries, each section angle hub_theta + its appendage's inboard hinges."""
    cs, sn = np.cos(th0), np.sin(th0)
    sd, q, v = d.sensordata, d.qpos, d.qvel
    px, py = sd[sm.cm[0]], sd[sm.cm[1]]
    vx, vy = sd[sm.cm_vel[0]], sd[sm.cm_vel[1]]
    dx, dy = cs * px + sn * py, -sn * px + cs * py
    h = sm.hub_q
    y[0], y[1], y[2] = dx, dy, q[h] - th0
    y[3] = cs * vx + sn * vy + W * dy
    y[4] = -sn * vx + cs * vy - W * dx
    y[5] = v[h] - W
    m2 = len(sm.sen_dofs)
    for j, dofs in enumerate(sm.sen_dofs):
        y[6 + j] = q[h] + q[dofs].sum() - th0
        y[6 + m2 + j] = v[h] + v[dofs].sum() - W
    return y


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
    m = chain.sim_model
    if abs(m.opt.timestep - grid.dt) > 1e-15:
        raise ValueError(f"time steps differ: model {m.opt.timestep}, grid {grid.dt}")
    d = mujoco.MjData(m)
    sm = sensor_map(chain)
    ff = feedforward(man, I_C, grid.n_steps + 1, grid.dt)
    ff[-1] = 0.0
    t_steps = np.arange(grid.n_steps + 1) * grid.dt
    theta0 = np.asarray(man.angle(t_steps), dtype=float)   # commanded motion at every step
    omega0 = np.asarray(man.rate(t_steps), dtype=float)
    acts = np.array([m.actuator(n).id for n in ("T1", "T2", "T3") + tuple(chain.act_names)])
    dt = grid.dt
    controller.reset()
    native = callable(getattr(controller, "compiled_mujoco", None))
    generic = callable(getattr(controller, "compiled_step", None)) and callable(
        getattr(controller, "compiled_params", None))
    compiled = bool(compiled) and (native or generic)
    vehicle_python = isinstance(sm, VehicleSensorMap) and not sm.kernel_ok
    if vehicle_python:                         # sensors beyond the first appendage: no compiled measure_into
        compiled = False
    has_est = callable(getattr(controller, "estimates", None))
    ns = grid.n_samples
    nsd, nu, nq, nv = m.nsensordata, m.nu, m.nq, m.nv
    L = _length(chain)
    where = " (closed loop, compiled callback)" if compiled else " (closed loop)"
    est = {}
    if compiled:
        from mjslew.controllers.base import compiled_user_code
        if native:
            with compiled_user_code(controller, "compiled_mujoco", plant="mujoco"):
                fc = controller.compiled_mujoco(model=m, data=d, sensor_map=sm, act_ids=acts, ff=ff,
                                                theta0=theta0, omega0=omega0)
        else:
            from mjslew.plants.kernels import CompiledController
            with compiled_user_code(controller, "compiled_step", plant="mujoco"):
                fc = CompiledController(controller, model=m, data=d, sensor_map=sm, act_ids=acts, ff=ff,
                                        theta0=theta0, omega0=omega0)
        nE = fc.n_record
        H = np.full((ns, nsd + nu + nE + nq + nv), np.nan)
        wall = time.perf_counter()
        state = {}
        try:
            cb = fc.install_pointer(H, grid.decim)
            with physics(chain, d), control_callback(cb), mujoco_warnings():
                _run_chunks(m, d, grid, H, sm, L, progress, lambda: fc.failure_time, where, state)
        except SimulationError as e:
            _attach_partial(e, chain, man, grid, H, sm, state, fc.failure_time, scenario=scenario,
                            wall=time.perf_counter() - wall, nsd=nsd, nu=nu, nq=nq, nv=nv, n_rec=nE,
                            extra_meta={"closed_loop": True, "compiled_callback": True})
            raise
        finally:
            fc.release()
        est = fc.estimates_from_history(H[:, nsd + nu:nsd + nu + nE])
    else:
        H = np.full((ns, nsd + nu + nq + nv), np.nan)
        rows = [None] * ns
        failure = []
        last = [-1.0, None]                    # (t_prev, first reset time) as in the compiled path

        def py_callback(m_, d_):
            try:
                t = d_.time
                if last[0] >= 0 and t < last[0] - 0.5 * dt and last[1] is None:
                    last[1] = last[0]          # MuJoCo reset the state in the previous step
                last[0] = t
                k = min(int(np.floor(t / dt + 0.5)), len(ff) - 1)
                y = measurement(sm, d_, theta0[k], omega0[k])
                u = np.array(controller.step(t, y), dtype=float)
                u[2] += ff[k]
                d_.ctrl[acts] = u
                if k % grid.decim == 0 and k // grid.decim < ns:
                    r = k // grid.decim
                    H[r] = np.concatenate([d_.sensordata, d_.ctrl, d_.qpos, d_.qvel])
                    if has_est:
                        rows[r] = controller.estimates()
            except Exception as e:  # noqa: BLE001 - re-raised by the driver
                failure.append(e)
                raise
        wall = time.perf_counter()
        state = {}
        try:
            with physics(chain, d), control_callback(py_callback), mujoco_warnings():
                _run_chunks(m, d, grid, H, sm, L, progress, lambda: last[1], where, state)
        except Exception as e:
            err = failure[0] if failure else e
            if isinstance(err, (SimulationError, UserCodeError)):
                _attach_partial(err, chain, man, grid, H, sm, state, last[1], scenario=scenario,
                                wall=time.perf_counter() - wall, nsd=nsd, nu=nu, nq=nq, nv=nv,
                                extra_meta={"closed_loop": True, "compiled_callback": False})
            if failure:
                raise failure[0] from None
            raise
        est = stack_estimates([r for r in rows if r is not None]) if has_est and all(
            r is not None for r in rows) else {}
    wall = time.perf_counter() - wall
    S, U = H[:, :nsd], H[:, nsd:nsd + nu]
    Q, V = H[:, -(nq + nv):-nv], H[:, -nv:]
    extra = {"closed_loop": True, "compiled_callback": bool(compiled)}
    if vehicle_python:
        extra["compiled_fallback"] = "sensors beyond the first appendage (NumPy measurement, Python callback)"
    traj = _trajectory(chain, man, grid, S, U, Q, V, sm, scenario=scenario, wall=wall, extra_meta=extra)
    traj = replace(traj, tip_est=est.get("tip_est"), f_est=est.get("f_est"),
                   qvel=V.copy() if keep_qpos else None)
    return (traj, Q) if keep_qpos else traj


def stack_estimates(rows: list) -> dict:
    """Per-sample ``estimates()`` dicts -> arrays for the recorded keys (``tip_est``, ``f_est``)."""
    out = {}
    if rows:
        for key in ("tip_est", "f_est"):
            if key in rows[0]:
                out[key] = np.array([np.asarray(r[key], dtype=float) for r in rows])
    return out
