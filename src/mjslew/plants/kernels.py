"""Compiled pieces shared by every native MuJoCo control callback (numba).

* :func:`measure_into` - the measurement of :class:`mjslew.plants.layout.MeasurementLayout`
  from MuJoCo's sensor data; :func:`mjslew.plants.mujoco.measurement` (the Python callback)
  calls it too, so the formula exists once.
* :func:`compiled_callback` - a ``cfunc(void(mjModel*, mjData*))`` around a controller's own
  ``@njit`` step ``step(t, y, u, P)``; it finds its arrays through the ``mjData*`` it is called
  with (a table of :data:`MAX_SLOTS` rows keyed by that pointer), so several MjData can be
  served at once.
* :class:`CompiledController` - what the MuJoCo driver installs for such a controller.

A controller opts in by having ``compiled_step`` (an ``@njit`` function writing the
perturbation inputs u (3 + p) from the measurements y at time t [s], with ``P`` a float64
array of its parameters and state that it may update in place) and ``compiled_params()``
(that array).  Its Python ``step`` must compute the same thing: both paths are tested.
"""

from __future__ import annotations

import numpy as np
from numba import carray, cfunc, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["measure_into", "compiled_callback", "CompiledController", "MAX_SLOTS",
           "ptr_of", "addr_of", "find_row", "claim_row"]

MAX_SLOTS = 64


@intrinsic
def ptr_of(typingctx, addr):
    """int64 address -> void* (inside compiled code)."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)
    return sig, codegen


@intrinsic
def addr_of(typingctx, ptr):
    """void* -> int64 address (inside compiled code)."""
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], cgutils.intp_t)
    return sig, codegen


@njit(cache=True)
def find_row(tab, key) -> int:
    """Row of ``tab`` whose column 0 is ``key`` (an mjData address), or -1: not ours."""
    for r in range(tab.shape[0]):
        if tab[r, 0] == key:
            return r
    return -1


def claim_row(table: np.ndarray, key: int, values) -> int:
    """Fill a row of a callback table for the MjData at address ``key`` (its own row if it has
    one, else a free one); column 0 (the key) is written last, so a half-filled row never matches."""
    rows = np.flatnonzero(table[:, 0] == key)
    if len(rows) == 0:
        rows = np.flatnonzero(table[:, 0] == 0)
        if len(rows) == 0:
            raise RuntimeError(f"more than {table.shape[0]} MjData served by compiled controllers at once")
    r = int(rows[0])
    table[r, 1:] = values
    table[r, 0] = key
    return r


# S (int64): [cm_x, cm_y, cm_vx, cm_vy, hub_theta, hub_theta_rate, m2, sen_ang (m2), sen_rate (m2)],
# indices into d.sensordata (built by mjslew.plants.mujoco.SensorMap.index)
S_CM0, S_CM1, S_CMV0, S_CMV1, S_HTH, S_HTHR, S_M2, S_SEN = range(8)


@njit(cache=True)
def measure_into(sd, S, th0, W, y):
    """y = perturbed measurements (MeasurementLayout order) from sensor data ``sd``.

    th0 [rad], W [rad/s]: commanded angle and rate.  Mass-centre point and its rate in the
    commanded frame (R^T r, R^T v - W J R^T r) [m, m/s]; hub angle and rate minus the command;
    section angles minus th0 [rad] and rates minus W [rad/s].

    Editing this function: numba's disk cache of :func:`mjslew.control.fastcb.kernel` (another
    file) does not notice; delete ``src/mjslew/control/__pycache__/fastcb.*.nb[ci]`` or set a
    fresh ``NUMBA_CACHE_DIR``.
    """
    cs, sn = np.cos(th0), np.sin(th0)
    px, py = sd[S[S_CM0]], sd[S[S_CM1]]
    vx, vy = sd[S[S_CMV0]], sd[S[S_CMV1]]
    dx, dy = cs * px + sn * py, -sn * px + cs * py
    y[0] = dx
    y[1] = dy
    y[2] = sd[S[S_HTH]] - th0
    y[3] = cs * vx + sn * vy + W * dy
    y[4] = -sn * vx + cs * vy - W * dx
    y[5] = sd[S[S_HTHR]] - W
    m2 = S[S_M2]
    for j in range(m2):
        y[6 + j] = sd[S[S_SEN + j]] - th0
        y[6 + m2 + j] = sd[S[S_SEN + m2 + j]] - W


# generic table row: [key, G addr, G len, S addr, S len, P addr, P len, sd addr, sd len, ctrl addr,
#                     ctrl len, H addr, rows, cols, decim, qpos addr, nq, acts addr]
(T_KEY, T_G, T_NG, T_S, T_NS, T_P, T_NP, T_SD, T_NSD, T_CTRL, T_NCTRL, T_H, T_HROWS, T_HCOLS, T_DECIM,
 T_QPOS, T_NQ, T_ACTS) = range(18)
_NT = 18
_GTABLE = np.zeros((MAX_SLOTS, _NT), dtype=np.int64)
_GTABLE_ADDR = int(_GTABLE.ctypes.data)
# G (float64): [dt, n_steps+1, clock index, first-reset time, t_prev, y (ny), u (nu), th0 (n), om0 (n), ff (n)]
G_DT, G_N, G_CLOCK, G_RESET, G_TPREV, G_HDR = range(6)
_CALLBACKS: dict = {}


def compiled_callback(step):
    """The native callback around ``step(t, y, u, P)`` (compiled once per step function)."""
    if step in _CALLBACKS:
        return _CALLBACKS[step]

    @cfunc(types.void(types.voidptr, types.voidptr), nopython=True)
    def _cb(m_ptr, d_ptr):
        tab = carray(ptr_of(_GTABLE_ADDR), (MAX_SLOTS, _NT), np.int64)
        row = find_row(tab, addr_of(d_ptr))
        if row < 0:
            return                                 # not ours: leave the controls alone
        G = carray(ptr_of(tab[row, T_G]), (tab[row, T_NG],), np.float64)
        S = carray(ptr_of(tab[row, T_S]), (tab[row, T_NS],), np.int64)
        P = carray(ptr_of(tab[row, T_P]), (tab[row, T_NP],), np.float64)
        sd = carray(ptr_of(tab[row, T_SD]), (tab[row, T_NSD],), np.float64)
        ctrl = carray(ptr_of(tab[row, T_CTRL]), (tab[row, T_NCTRL],), np.float64)
        nu = tab[row, T_NCTRL]
        acts = carray(ptr_of(tab[row, T_ACTS]), (nu,), np.int64)
        dt, n = G[G_DT], int(G[G_N])
        t = sd[int(G[G_CLOCK])]
        if G[G_TPREV] >= 0.0 and t < G[G_TPREV] - 0.5 * dt and G[G_RESET] < 0.0:
            G[G_RESET] = G[G_TPREV]                # MuJoCo reset the state in the previous step
        G[G_TPREV] = t
        k = int(np.floor(t / dt + 0.5))
        if k > n - 1:
            k = n - 1
        ny = 6 + 2 * S[S_M2]
        y = G[G_HDR:G_HDR + ny]
        u = G[G_HDR + ny:G_HDR + ny + nu]
        oth = G_HDR + ny + nu
        measure_into(sd, S, G[oth + k], G[oth + n + k], y)
        for i in range(nu):
            u[i] = 0.0
        step(t, y, u, P)
        for i in range(nu):
            ctrl[acts[i]] = u[i]
        ctrl[acts[2]] += G[oth + 2 * n + k]       # the maneuver's feedforward on T3
        if tab[row, T_HROWS] > 0:
            decim = tab[row, T_DECIM]
            if k % decim == 0 and k // decim < tab[row, T_HROWS]:
                H = carray(ptr_of(tab[row, T_H]), (tab[row, T_HROWS], tab[row, T_HCOLS]), np.float64)
                qpos = carray(ptr_of(tab[row, T_QPOS]), (tab[row, T_NQ],), np.float64)
                r_ = k // decim
                c = 0
                for i in range(sd.shape[0]):
                    H[r_, c] = sd[i]
                    c += 1
                for i in range(ctrl.shape[0]):
                    H[r_, c] = ctrl[i]
                    c += 1
                for i in range(qpos.shape[0]):
                    H[r_, c] = qpos[i]
                    c += 1
    _CALLBACKS[step] = _cb
    return _cb


class CompiledController:
    """Installs a controller's ``compiled_step`` as the native callback of one MjData.

    Same driver interface as :class:`mjslew.control.fastcb.FastController`: ``n_record``,
    ``install_pointer``, ``release``, ``failure_time``, ``estimates_from_history``.
    """

    n_record = 0

    def __init__(self, controller, *, model, data, sensor_map, act_ids, ff, theta0, omega0):
        self.cb = compiled_callback(controller.compiled_step)
        self.P = np.ascontiguousarray(controller.compiled_params(), dtype=np.float64)
        self.S = sensor_map.index
        nu = len(act_ids)
        ny = 6 + 2 * len(sensor_map.sen_ang)
        n = len(ff)
        self.G = np.concatenate([[model.opt.timestep, n, model.sensor("clock").adr[0], -1.0, -1.0],
                                 np.zeros(ny + nu), theta0, omega0, ff]).astype(np.float64)
        self.acts = np.asarray(act_ids, dtype=np.int64)
        self.data = data
        self._slot = None
        self._keep = None

    def install_pointer(self, history=None, decim: int = 1):
        """Serve this MjData from the compiled callback; returns the ctypes callback."""
        d = self.data
        H = history if history is not None else np.zeros((0, 1))
        self._keep = (H,)
        self._slot = claim_row(_GTABLE, d._address, [
            self.G.ctypes.data, self.G.size, self.S.ctypes.data, self.S.size,
            self.P.ctypes.data, self.P.size, d.sensordata.ctypes.data, d.sensordata.size,
            d.ctrl.ctypes.data, len(self.acts), H.ctypes.data, H.shape[0], H.shape[1], decim,
            d.qpos.ctypes.data, d.qpos.size, self.acts.ctypes.data])
        return self.cb.ctypes

    def release(self) -> None:
        """Stop serving this MjData."""
        if self._slot is not None:
            _GTABLE[self._slot, :] = 0
            self._slot = None

    @property
    def failure_time(self):
        """Start of the step in which MuJoCo first reset the state [s] (None if it never did)."""
        t = self.G[G_RESET]
        return None if t < 0 else float(t)

    def estimates_from_history(self, rec) -> dict:
        """No estimates are recorded for a generic compiled controller."""
        return {}
