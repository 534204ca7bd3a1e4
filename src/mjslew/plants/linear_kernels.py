"""The quasimodal LTV model, eqs. (3a)-(3c), as compiled (numba) RK4 loops.

The same integrator as :meth:`mjslew.plants.linear.LinearPlant.step` (the NumPy reference):
classical RK4 at the physics dt with the inputs held, each step split exactly at every
breakpoint of the commanded acceleration inside it, Omega0' constant on each piece (its
segment's value) and Omega0 exact where RK4 asks (piecewise linear).  The right-hand side
uses the block structure of the model instead of a dense A(t):

    v_t''  = -2 Omega0 P v_t' - (Omega0' P - Omega0^2 I) v_t + b_t         (3a), P = [[0,-1],[1,0]]
    v3''   = b_3                                                          (3b)
    v_e''  = -D_e v_e' - (Lambda_e - Omega0^2 K_22) v_e - Omega0' Psi_e + b_e    (3c)

with Lambda_e = diag(omega^2) and D_e = diag(2 zeta omega) as vectors and K_22 dense (N x N);
b = B_u u is the held input term (:attr:`LinearPlant.Bu`).

The commanded motion is a table of breakpoints (:func:`mjslew.plants.linear.accel_table`):
times tb (K,), Omega0 at them Wb (K,), and the constant Omega0' of the K + 1 segments acc,
acc[j] on [tb[j-1], tb[j]) (tb[-1] = -inf, tb[K] = +inf).  That is exact for every maneuver
whose acceleration is piecewise constant (bang-bang, the shaped slews).

The closed loop calls :func:`mjslew.control.fastcb.step_y` (the paper's compensator: the
very function the native MuJoCo callback calls) from inside the loop; any other compiled
controller (``compiled_step(t, y, u, P)``, :mod:`mjslew.plants.kernels`) runs through
:func:`generic_closed_loop`, compiled once per step function.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mjslew.control.fastcb import I_NE, O_ETA, step_y

__all__ = ["tables", "propagate", "open_loop", "paper_closed_loop", "generic_closed_loop"]

# A switch closer than this fraction of dt to the end of a step is not split off (the NumPy
# reference's rule: a piece of 1e-12 dt would only add round-off).
CUT_EPS = 1e-12
# "Just before t": t - ACCEL_LEFT_EPS max(|t|, 1 s) (mjslew.plants.linear.ACCEL_LEFT_EPS).
ACCEL_LEFT_EPS = 1e-9


# Work array Z (6, n): row 0 the state x, rows 1-4 the RK4 slopes k1..k4, row 5 the stage
# point.  One 2-D array and the packed tables below keep the calls cheap: every array argument
# of a compiled call costs reference counting, measured ~2x on the whole step with separate arrays.
ZX, ZK1, ZK2, ZK3, ZK4, ZT = range(6)


@njit(cache=True)
def _deriv(Z, src, W, Wd, bu, N, M, dst):
    """Z[dst] = dx/dt of eqs. (3a)-(3c) at Z[src], Omega0 = W [rad/s], Omega0' = Wd [rad/s^2].

    M (N, N + 3) = [K_22 | diag Lambda_e | diag D_e | -Psi_e]; bu (n,) the held input term."""
    W2 = W * W
    v0, v1, w0, w1 = Z[src, 0], Z[src, 1], Z[src, 2], Z[src, 3]
    # Eq. (3a): -2 W P v_t' - Wd P v_t + W^2 v_t, with P v = (-v[1], v[0])
    Z[dst, 0] = w0 + bu[0]
    Z[dst, 1] = w1 + bu[1]
    Z[dst, 2] = 2.0 * W * w1 + Wd * v1 + W2 * v0 + bu[2]
    Z[dst, 3] = -2.0 * W * w0 - Wd * v0 + W2 * v1 + bu[3]
    # Eq. (3b)
    Z[dst, 4] = Z[src, 5] + bu[4]
    Z[dst, 5] = bu[5]
    # Eq. (3c): -D_e v_e' - (Lambda_e - W^2 K_22) v_e - Wd Psi_e
    ie, ide = 6, 6 + N
    for j in range(N):
        acc = 0.0
        for k in range(N):
            acc += M[j, k] * Z[src, ie + k]
        Z[dst, ie + j] = Z[src, ide + j] + bu[ie + j]
        Z[dst, ide + j] = (-M[j, N] * Z[src, ie + j] - M[j, N + 1] * Z[src, ide + j] + W2 * acc
                           + Wd * M[j, N + 2] + bu[ide + j])


@njit(cache=True)
def _rk4_piece(t, h, Z, bu, ta, Wa, a, N, M):
    """One RK4 step of Z[0] of length h [s] from t, on a segment where Omega0 = Wa + a (t - ta)."""
    n = Z.shape[1]
    W0 = Wa + a * (t - ta)
    Wm = Wa + a * (t + 0.5 * h - ta)
    W1 = Wa + a * (t + h - ta)
    hh = 0.5 * h
    _deriv(Z, ZX, W0, a, bu, N, M, ZK1)
    for i in range(n):
        Z[ZT, i] = Z[ZX, i] + hh * Z[ZK1, i]
    _deriv(Z, ZT, Wm, a, bu, N, M, ZK2)
    for i in range(n):
        Z[ZT, i] = Z[ZX, i] + hh * Z[ZK2, i]
    _deriv(Z, ZT, Wm, a, bu, N, M, ZK3)
    for i in range(n):
        Z[ZT, i] = Z[ZX, i] + h * Z[ZK3, i]
    _deriv(Z, ZT, W1, a, bu, N, M, ZK4)
    c = h / 6.0
    for i in range(n):
        Z[ZX, i] = Z[ZX, i] + c * (Z[ZK1, i] + 2.0 * Z[ZK2, i] + 2.0 * Z[ZK3, i] + Z[ZK4, i])


@njit(cache=True)
def _step(t, dt, Z, bu, T, N, M):
    """Z[0] <- x(t + dt): RK4 split at every breakpoint inside (t, t + dt - CUT_EPS dt).

    T (3, K + 1) = [tb, pad; Wb, pad; acc] (:func:`tables`)."""
    K = T.shape[1] - 1
    j = 0
    while j < K and T[0, j] <= t:          # first breakpoint after t: the piece is in segment j
        j += 1
    t_end = t + dt
    lim = t_end - CUT_EPS * dt
    a = t
    while True:
        b = T[0, j] if (j < K and T[0, j] < lim) else t_end
        q = 0 if j == 0 else j - 1         # the segment's anchor breakpoint
        _rk4_piece(a, b - a, Z, bu, T[0, q], T[1, q], T[2, j], N, M)
        if b == t_end:
            break
        a = b
        j += 1


@njit(cache=True)
def _substeps(t, dt, nsub, Z, bu, T, N, M):
    """Z[0] <- x(t + dt) in ``nsub`` equal RK4 steps (:func:`_step`) of dt / nsub [s] with bu held.

    nsub = 1 is :func:`_step` itself (t + 0 h = t, dt / 1 = dt exactly)."""
    h = dt / nsub
    for q in range(nsub):
        _step(t + q * h, h, Z, bu, T, N, M)


def tables(plant) -> tuple:
    """(T, M) of a :class:`mjslew.plants.linear.LinearPlant` with an acceleration table.

    T (3, K + 1): breakpoints tb [s] and Omega0 there [rad/s] (last column unused), and the
    segments' Omega0' [rad/s^2]; M (N, N + 3) = [K_22 | diag Lambda_e [1/s^2] | diag D_e [1/s] |
    -Psi_e [kg^1/2 m]]."""
    tb, Wb, acc = plant.table
    K, N = len(tb), plant.N
    T = np.zeros((3, K + 1))
    T[0, :K], T[1, :K], T[2, :] = tb, Wb, acc
    M = np.zeros((N, N + 3))
    M[:, :N], M[:, N], M[:, N + 1], M[:, N + 2] = plant.K22, plant.lam, plant.dmp, plant.r_e
    return T, M


@njit(cache=True)
def accel_before(t, T):
    """Omega0' [rad/s^2] just before t [s] from the breakpoint table T (:func:`tables`): the
    segment of t - ACCEL_LEFT_EPS max(|t|, 1) (the NumPy ``LinearPlant.accel_before``)."""
    K = T.shape[1] - 1
    tl = t - ACCEL_LEFT_EPS * max(abs(t), 1.0)
    j = 0
    while j < K and T[0, j] <= tl:
        j += 1
    return T[2, j]


@njit(cache=True)
def _add_residual(t, y, up, R, dres, T):
    """y += D_y u_prev + d_y Omega0'(t-): the truncated modes' static outputs (R = D_y in
    compressed rows (ptr, idx, val), dres = d_y; :meth:`mjslew.plants.linear.LinearPlant._residual`)."""
    a = accel_before(t, T)
    ptr, idx, val = R
    for i in range(ptr.shape[0] - 1):
        s = dres[i] * a
        for q in range(ptr[i], ptr[i + 1]):
            s += val[q] * up[idx[q]]
        y[i] += s


@njit(cache=True)
def _finite(x) -> bool:
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def _spmv(ptr, idx, val, x, out):
    """out = A x for A in compressed-row form (ptr, idx, val): C_y and B_u are mostly zeros.

    (Indices cast to unsigned: they are >= 0, and numba then skips its negative-index fix-up.)"""
    for i in range(ptr.shape[0] - 1):
        s = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            uq = np.uint64(q)
            s += val[uq] * x[np.uint64(idx[uq])]
        out[i] = s


@njit(cache=True)
def _spmv_row(ptr, idx, val, Z, r, out):
    """out = A Z[r] (:func:`_spmv` on a row of Z, without a view of it: a view of a NumPy
    array costs a reference-count increment and decrement per call)."""
    for i in range(ptr.shape[0] - 1):
        s = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            uq = np.uint64(q)
            s += val[uq] * Z[r, np.uint64(idx[uq])]
        out[i] = s


@njit(cache=True)
def propagate(t, dt, n_steps, x, bu, T, N, M):
    """``n_steps`` steps of dt [s] from t [s] with the input term ``bu`` held; x (6 + 2N,) updated in place."""
    Z = np.zeros((6, x.shape[0]))
    Z[ZX, :] = x
    for i in range(n_steps):
        _step(t + i * dt, dt, Z, bu, T, N, M)
    x[:] = Z[ZX]


@njit(cache=True)
def open_loop(i0, i1, n_steps, dt, decim, Z, X, T, N, M, nsub):
    """Steps i0 <= i < i1 of the open loop (u = 0): X[i // decim] = x at t = i dt every decim steps.

    Each step is ``nsub`` RK4 substeps (:func:`_substeps`).
    The state Z[0] is advanced in place.  Returns -1, or the first sample index whose state
    is not finite (the run stops there).
    """
    bu = np.zeros(Z.shape[1])
    for i in range(i0, i1):
        t = i * dt
        if i % decim == 0:
            k = i // decim
            X[k, :] = Z[ZX]
            if not _finite(Z[ZX]):
                return k
        if i == n_steps:
            break
        _substeps(t, dt, nsub, Z, bu, T, N, M)
    return -1


@njit(cache=True)
def paper_closed_loop(i0, i1, n_steps, dt, decim, Z, X, U, E, Cy, Bu, F, I, T, N, M, res, R, dres, UP, nsub):
    """Steps i0 <= i < i1 under the paper's compensator (:func:`mjslew.control.fastcb.step_y`).

    Each step: y = C_y x at t = i dt, u = step_y(t, y) with the runtime's tables F, I (its
    observer state advances in F, as with ``Runtime.step``), then RK4 with u held.  Cy and Bu
    are (ptr, idx, val) compressed rows of :attr:`LinearPlant.Cy`, :attr:`LinearPlant.Bu`.
    Every decim steps X, U and E (the observer state eta, (n_E,)) are recorded.  Returns -1 or
    the first sample index whose state is not finite.

    ``res`` != 0 adds the residual-flexibility outputs to y (:func:`_add_residual`, R = D_y
    in compressed rows, dres = d_y) from the input of the previous step, UP[0] on entry (the
    input held before step i0: zero at i0 = 0, carried between chunks); UP[k + 1] records the
    input held before sample k (UP has one row more than X).  ``res`` = 0 leaves y = C_y x.
    The plant advances in ``nsub`` RK4 substeps per step (:func:`_substeps`), u held.
    """
    y = np.empty(Cy[0].shape[0] - 1)
    u = np.empty(U.shape[1])
    up = np.empty(U.shape[1])
    bu = np.empty(Z.shape[1])
    oeta, nE = I[O_ETA], I[I_NE]
    for q in range(up.shape[0]):
        up[q] = UP[0, q]
    for i in range(i0, i1):
        t = i * dt
        _spmv_row(Cy[0], Cy[1], Cy[2], Z, ZX, y)
        if res != 0:
            _add_residual(t, y, up, R, dres, T)
        for q in range(u.shape[0]):
            u[q] = 0.0
        step_y(t, y, u, F, I)
        if i % decim == 0:
            k = i // decim
            X[k, :] = Z[ZX]
            U[k, :] = u
            UP[k + 1, :] = up
            for q in range(nE):
                E[k, q] = F[oeta + q]
            if not _finite(Z[ZX]):
                return k
        if i == n_steps:
            break
        for q in range(up.shape[0]):
            up[q] = u[q]
        _spmv(Bu[0], Bu[1], Bu[2], u, bu)
        _substeps(t, dt, nsub, Z, bu, T, N, M)
    for q in range(up.shape[0]):
        UP[0, q] = up[q]
    return -1


_GENERIC: dict = {}


def generic_closed_loop(step):
    """The closed loop around a controller's ``compiled_step(t, y, u, P)`` (compiled once per step).

    Returns ``run(i0, i1, n_steps, dt, decim, Z, X, U, P, Cy, Bu, T, N, M, res, R, dres, UP, nsub) -> int``
    with the contract of :func:`paper_closed_loop` (no estimates recorded: as for the generic
    MuJoCo callback; the same residual-flexibility outputs).  u is zeroed before each call of
    ``step``.
    """
    if step in _GENERIC:
        return _GENERIC[step]

    @njit
    def run(i0, i1, n_steps, dt, decim, Z, X, U, P, Cy, Bu, T, N, M, res, R, dres, UP, nsub):
        y = np.empty(Cy[0].shape[0] - 1)
        u = np.empty(U.shape[1])
        up = UP[0].copy()
        bu = np.empty(Z.shape[1])
        for i in range(i0, i1):
            t = i * dt
            _spmv(Cy[0], Cy[1], Cy[2], Z[ZX], y)
            if res != 0:
                _add_residual(t, y, up, R, dres, T)
            u[:] = 0.0
            step(t, y, u, P)
            if i % decim == 0:
                k = i // decim
                X[k, :] = Z[ZX]
                U[k, :] = u
                UP[k + 1, :] = up
                if not _finite(Z[ZX]):
                    return k
            if i == n_steps:
                break
            up[:] = u
            _spmv(Bu[0], Bu[1], Bu[2], u, bu)
            _substeps(t, dt, nsub, Z, bu, T, N, M)
        UP[0, :] = up
        return -1

    _GENERIC[step] = run
    return run


def _drop_stale_cache() -> None:
    """Delete this module's cached ``paper_closed_loop`` when ``control/fastcb.py`` is newer.

    The closed loop links :func:`mjslew.control.fastcb.step_y` from another file, which
    numba's cache does not track: without this, an edit there would leave the old
    compensator in the loop (in ``__pycache__`` and in ``NUMBA_CACHE_DIR`` alike:
    :func:`mjslew.plants.kernels.drop_stale_cache`).
    """
    from mjslew.control import fastcb as _f
    from mjslew.plants.kernels import drop_stale_cache
    drop_stale_cache(__file__, "linear_kernels.paper_closed_loop-", [_f.__file__])


_drop_stale_cache()
