"""Compiled pieces shared by every native MuJoCo callback (numba).

* :func:`measure_into` - the measurement of :class:`mjslew.plants.layout.MeasurementLayout`
  from MuJoCo's sensor data and the joint state (section angles and rates are sums of the
  hub and inboard hinge coordinates); :func:`mjslew.plants.mujoco.measurement` (the Python
  callback) calls it too, so the formula exists once.
* :data:`passive_callback` - ``cfunc(void(mjModel*, mjData*))`` for ``mjcb_passive``: the
  dense modal damping -C_bb q_b' of a chain whose model carries none (semi-implicit Euler).
* :data:`openloop_callback` - ``mjcb_control`` of the open-loop recorder: the maneuver's
  feedforward on T3 and a history row every ``decim`` steps.
* :func:`compiled_callback` - a ``cfunc`` around a controller's own ``@njit`` step
  ``step(t, y, u, P)``.
* :class:`CompiledController` - what the MuJoCo driver installs for such a controller.

Every callback finds its arrays through the ``mjData*`` it is called with: a table of
:data:`MAX_SLOTS` rows keyed by that pointer (:func:`claim_row`, :func:`find_row`), so
several MjData (several models, several threads) can be served at once.  A table's address
is not compiled in: :func:`global_table` registers it with LLVM under a fixed symbol name
when this module is imported, and the compiled code reads it through that symbol, so the
callbacks are cached on disk (``cache=True``) like any other kernel.

A controller opts in by having ``compiled_step`` (an ``@njit`` function writing the
perturbation inputs u (3 + p) from the measurements y at time t [s], with ``P`` a float64
array of its parameters and state that it may update in place) and ``compiled_params()``
(that array).  Its Python ``step`` must compute the same thing: both paths are tested.
"""

from __future__ import annotations

import numpy as np
from llvmlite import binding as _llvm, ir as _ir
from numba import carray, cfunc, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["measure_into", "record_row", "compiled_callback", "CompiledController", "MAX_SLOTS",
           "ptr_of", "addr_of", "find_row", "claim_row", "global_table", "passive_callback",
           "openloop_callback", "drop_stale_cache", "PASSIVE_TABLE", "OPENLOOP_TABLE", "S_CM0", "S_HQ", "S_M2", "S_SEN"]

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


def global_table(symbol: str, cols: int):
    """A (MAX_SLOTS, cols) int64 callback table and an intrinsic returning its address.

    The address is registered with LLVM as the external symbol ``symbol`` (once per process,
    at import), and the intrinsic emits a reference to that symbol rather than a constant:
    code cached on disk by one process finds the table of the next.

    Parameters
    ----------
    symbol : str
        Process-wide unique symbol name.
    cols : int
        Columns per row (column 0 is the mjData* key, 0 = free).

    Returns
    -------
    (table, address_intrinsic) : the numpy table (keep it alive for the process) and a
    numba intrinsic ``f() -> int64`` usable inside ``@njit``/``cfunc`` code.
    """
    table = np.zeros((MAX_SLOTS, cols), dtype=np.int64)
    _llvm.add_symbol(symbol, table.ctypes.data)

    @intrinsic
    def address(typingctx):
        sig = types.int64()

        def codegen(context, builder, signature, args):
            mod = builder.module
            gv = mod.globals.get(symbol)
            if gv is None:
                gv = _ir.GlobalVariable(mod, _ir.IntType(8), symbol)
                gv.linkage = "external"
            return builder.ptrtoint(gv, _ir.IntType(64))
        return sig, codegen
    return table, address


def drop_stale_cache(module_file: str, prefix: str, deps) -> None:
    """Delete numba's cached functions ``prefix*`` of ``module_file`` older than any file in ``deps``.

    numba invalidates a cached function only when its own file changes; a function that
    calls compiled code from another file keeps the old callee after an edit there (a git
    pull in an editable install).  Both cache places are checked: ``__pycache__`` beside
    the module and, when set, ``NUMBA_CACHE_DIR`` (numba's own sub-path for the module).
    """
    import os
    from pathlib import Path

    dirs = [Path(module_file).parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        try:
            from numba.core.caching import _CacheLocator
            dirs.append(Path(os.environ["NUMBA_CACHE_DIR"])
                        / _CacheLocator.get_suitable_cache_subpath(str(module_file)))
        except (ImportError, AttributeError):     # numba moved it: fall back to __pycache__ only
            pass
    try:
        dep = max(Path(f).stat().st_mtime for f in deps)
        for d in dirs:
            for f in d.glob(prefix + "*.nb[ci]"):
                if f.stat().st_mtime < dep:
                    f.unlink()
    except OSError:
        pass                                    # read-only install: nothing stale to drop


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
            raise RuntimeError(f"more than {table.shape[0]} MjData served by compiled callbacks at once")
    r = int(rows[0])
    table[r, 1:] = values
    table[r, 0] = key
    return r


# S (int64), indices built by mjslew.plants.mujoco.SensorMap.index:
# [cm_x, cm_y, cm_vx, cm_vy (into d.sensordata), hub_theta (qpos address = dof address),
#  m2, then per section the number of beam hinges inboard of it (m2)]
S_CM0, S_CM1, S_CMV0, S_CMV1, S_HQ, S_M2, S_SEN = range(7)


@njit(cache=True)
def measure_into(sd, qpos, qvel, S, th0, W, y):
    """y = perturbed measurements (MeasurementLayout order) from sensor data and joint state.

    th0 [rad], W [rad/s]: commanded angle and rate.  Mass-centre point and its rate in the
    commanded frame (R^T r, R^T v - W J R^T r) [m, m/s] from the ``cm_pos``/``cm_vel``
    sensors; hub angle and rate minus the command; absolute section angles minus th0 [rad]
    and rates minus W [rad/s], each the sum hub_theta + joint_1 + .. + joint_k over the k
    hinges inboard of the section (exact for the planar chain, no +-pi wrapping: what a
    fixed tendon with unit coefficients computes, in the same order).

    Editing this function: numba's disk cache of :mod:`mjslew.control.fastcb` (another file)
    does not notice by itself; fastcb drops its cached kernels when this file is newer.
    """
    cs, sn = np.cos(th0), np.sin(th0)
    px, py = sd[S[S_CM0]], sd[S[S_CM1]]
    vx, vy = sd[S[S_CMV0]], sd[S[S_CMV1]]
    dx, dy = cs * px + sn * py, -sn * px + cs * py
    h = S[S_HQ]
    y[0] = dx
    y[1] = dy
    y[2] = qpos[h] - th0
    y[3] = cs * vx + sn * vy + W * dy
    y[4] = -sn * vx + cs * vy - W * dx
    y[5] = qvel[h] - W
    m2 = S[S_M2]
    a, r, done = 0.0, 0.0, 0                       # running sums over terms h .. h + done - 1
    for j in range(m2):
        c = S[S_SEN + j] + 1
        if c < done:                               # sections out of order: start again
            a, r, done = 0.0, 0.0, 0
        for i in range(done, c):                   # (prefix sums: the same additions, in
            a += qpos[h + i]                       # the same order, as summing from 0)
            r += qvel[h + i]
        done = c
        y[6 + j] = a - th0
        y[6 + m2 + j] = r - W


@njit(cache=True)
def record_row(H, r, sd, ctrl, extra, qpos, qvel):
    """H[r] = [sensordata | ctrl | extra | qpos | qvel] (the recording layout of every driver)."""
    h = H[r]
    c = 0
    for i in range(sd.shape[0]):
        h[np.uint64(c + i)] = sd[i]
    c += sd.shape[0]
    for i in range(ctrl.shape[0]):
        h[np.uint64(c + i)] = ctrl[i]
    c += ctrl.shape[0]
    for i in range(extra.shape[0]):
        h[np.uint64(c + i)] = extra[i]
    c += extra.shape[0]
    for i in range(qpos.shape[0]):
        h[np.uint64(c + i)] = qpos[i]
    c += qpos.shape[0]
    for i in range(qvel.shape[0]):
        h[np.uint64(c + i)] = qvel[i]


# ------------------------------------------------------------------------------------------
# modal damping as a passive force (mjcb_passive)
# ------------------------------------------------------------------------------------------
# row: [key, qvel addr, qfrc_passive addr, C addr, n, first hinge dof]
P_KEY, P_QVEL, P_QFRC, P_C, P_N, P_DOF = range(6)
PASSIVE_TABLE, _passive_table_addr = global_table("mjslew_passive_table", 6)


@cfunc(types.void(types.voidptr, types.voidptr), nopython=True, cache=True)
def passive_callback(m_ptr, d_ptr):
    """``mjcb_passive``: qfrc_passive[b] -= C_bb qvel[b] for a served MjData (b: the hinge dofs).

    Added after MuJoCo's own passive forces, so under semi-implicit Euler it is applied
    exactly as a fixed-tendon damper is (explicitly, with the velocity at the start of the
    step); MjData not in :data:`PASSIVE_TABLE` are left alone.
    """
    tab = carray(ptr_of(_passive_table_addr()), (MAX_SLOTS, 6), np.int64)
    row = find_row(tab, addr_of(d_ptr))
    if row < 0:
        return
    n, b = tab[row, P_N], tab[row, P_DOF]
    qvel = carray(ptr_of(tab[row, P_QVEL]), (b + n,), np.float64)
    qfrc = carray(ptr_of(tab[row, P_QFRC]), (b + n,), np.float64)
    C = carray(ptr_of(tab[row, P_C]), (n * n,), np.float64)      # row-major C_bb
    for i in range(n):
        acc = 0.0
        r = i * n
        for j in range(n):                     # (unsigned indices: no wrap-around checks)
            acc += C[np.uint64(r + j)] * qvel[np.uint64(b + j)]
        qfrc[np.uint64(b + i)] -= acc


# ------------------------------------------------------------------------------------------
# open-loop recorder (mjcb_control)
# ------------------------------------------------------------------------------------------
# row: [key, G addr, G len, sd addr, nsd, ctrl addr, nu, qpos addr, nq, qvel addr, nv,
#       H addr, rows, cols, decim, T3 actuator id]
(O_KEY, O_G, O_NG, O_SD, O_NSD, O_CTRL, O_NU, O_QPOS, O_NQ, O_QVEL, O_NV, O_H, O_HROWS, O_HCOLS,
 O_DECIM, O_T3) = range(16)
OPENLOOP_TABLE, _openloop_table_addr = global_table("mjslew_openloop_table", 16)
# G (float64): [dt, n (per-step entries), clock index, first-reset time, t_prev, ff (n)]
G_DT, G_N, G_CLOCK, G_RESET, G_TPREV, G_HDR = range(6)


@njit(cache=True)
def _clock_step(G, t):
    """Step index k of time t (clamped to the tables); notes a reset of MuJoCo's clock."""
    dt = G[G_DT]
    if G[G_TPREV] >= 0.0 and t < G[G_TPREV] - 0.5 * dt and G[G_RESET] < 0.0:
        G[G_RESET] = G[G_TPREV]                    # MuJoCo reset the state in the previous step
    G[G_TPREV] = t
    k = int(np.floor(t / dt + 0.5))
    n = int(G[G_N])
    return k if k < n else n - 1


@cfunc(types.void(types.voidptr, types.voidptr), nopython=True, cache=True)
def openloop_callback(m_ptr, d_ptr):
    """``mjcb_control`` of the open-loop driver: ctrl[T3] = ff[k] and, every ``decim`` steps,
    the history row [sensordata | ctrl | qpos | qvel] of the state at the step's start."""
    tab = carray(ptr_of(_openloop_table_addr()), (MAX_SLOTS, 16), np.int64)
    row = find_row(tab, addr_of(d_ptr))
    if row < 0:
        return
    G = carray(ptr_of(tab[row, O_G]), (tab[row, O_NG],), np.float64)
    sd = carray(ptr_of(tab[row, O_SD]), (tab[row, O_NSD],), np.float64)
    ctrl = carray(ptr_of(tab[row, O_CTRL]), (tab[row, O_NU],), np.float64)
    traw = sd[int(G[G_CLOCK])]
    k = _clock_step(G, traw)
    ctrl[tab[row, O_T3]] = G[G_HDR + k]
    decim = tab[row, O_DECIM]
    kk = int(np.floor(traw / G[G_DT] + 0.5))
    if kk % decim == 0 and kk // decim < tab[row, O_HROWS]:
        H = carray(ptr_of(tab[row, O_H]), (tab[row, O_HROWS], tab[row, O_HCOLS]), np.float64)
        qpos = carray(ptr_of(tab[row, O_QPOS]), (tab[row, O_NQ],), np.float64)
        qvel = carray(ptr_of(tab[row, O_QVEL]), (tab[row, O_NV],), np.float64)
        record_row(H, kk // decim, sd, ctrl, qvel[:0], qpos, qvel)


# ------------------------------------------------------------------------------------------
# generic compiled controllers
# ------------------------------------------------------------------------------------------
# generic table row: [key, G addr, G len, S addr, S len, P addr, P len, sd addr, sd len, ctrl addr,
#                     ctrl len, H addr, rows, cols, decim, qpos addr, nq, acts addr, qvel addr, nv]
(T_KEY, T_G, T_NG, T_S, T_NS, T_P, T_NP, T_SD, T_NSD, T_CTRL, T_NCTRL, T_H, T_HROWS, T_HCOLS, T_DECIM,
 T_QPOS, T_NQ, T_ACTS, T_QVEL, T_NV) = range(20)
_NT = 20
_GTABLE, _gtable_addr = global_table("mjslew_generic_table", _NT)
# G (float64): [dt, n_steps+1, clock index, first-reset time, t_prev, y (ny), u (nu), th0 (n), om0 (n), ff (n)]
_CALLBACKS: dict = {}


def compiled_callback(step):
    """The native callback around ``step(t, y, u, P)`` (compiled once per step function and
    process: a controller's own step is a closure variable, which numba does not cache)."""
    if step in _CALLBACKS:
        return _CALLBACKS[step]

    @cfunc(types.void(types.voidptr, types.voidptr), nopython=True)
    def _cb(m_ptr, d_ptr):
        tab = carray(ptr_of(_gtable_addr()), (MAX_SLOTS, _NT), np.int64)
        row = find_row(tab, addr_of(d_ptr))
        if row < 0:
            return                                 # not ours: leave the controls alone
        G = carray(ptr_of(tab[row, T_G]), (tab[row, T_NG],), np.float64)
        S = carray(ptr_of(tab[row, T_S]), (tab[row, T_NS],), np.int64)
        P = carray(ptr_of(tab[row, T_P]), (tab[row, T_NP],), np.float64)
        sd = carray(ptr_of(tab[row, T_SD]), (tab[row, T_NSD],), np.float64)
        ctrl = carray(ptr_of(tab[row, T_CTRL]), (tab[row, T_NCTRL],), np.float64)
        qpos = carray(ptr_of(tab[row, T_QPOS]), (tab[row, T_NQ],), np.float64)
        qvel = carray(ptr_of(tab[row, T_QVEL]), (tab[row, T_NV],), np.float64)
        nu = tab[row, T_NCTRL]
        acts = carray(ptr_of(tab[row, T_ACTS]), (nu,), np.int64)
        n = int(G[G_N])
        t = sd[int(G[G_CLOCK])]
        k = _clock_step(G, t)
        ny = 6 + 2 * S[S_M2]
        y = G[G_HDR:G_HDR + ny]
        u = G[G_HDR + ny:G_HDR + ny + nu]
        oth = G_HDR + ny + nu
        measure_into(sd, qpos, qvel, S, G[oth + k], G[oth + n + k], y)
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
                record_row(H, k // decim, sd, ctrl, qvel[:0], qpos, qvel)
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
        ny = 6 + 2 * len(sensor_map.sen_count)
        n = len(ff)
        self.G = np.concatenate([[model.opt.timestep, n, model.sensor("clock").adr[0], -1.0, -1.0],
                                 np.zeros(ny + nu), theta0, omega0, ff]).astype(np.float64)
        self.acts = np.asarray(act_ids, dtype=np.int64)
        self.data = data
        self._slot = None
        self._keep = None

    def install_pointer(self, history=None, decim: int = 1):
        """Serve this MjData from the compiled callback; returns the ctypes callback.

        ``history`` (rows, nsensordata + nu + nq + nv) receives a row every ``decim`` steps.
        """
        d = self.data
        H = history if history is not None else np.zeros((0, 1))
        self._keep = (H,)
        self._slot = claim_row(_GTABLE, d._address, [
            self.G.ctypes.data, self.G.size, self.S.ctypes.data, self.S.size,
            self.P.ctypes.data, self.P.size, d.sensordata.ctypes.data, d.sensordata.size,
            d.ctrl.ctypes.data, len(self.acts), H.ctypes.data, H.shape[0], H.shape[1], decim,
            d.qpos.ctypes.data, d.qpos.size, self.acts.ctypes.data, d.qvel.ctypes.data, d.qvel.size])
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
