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

__all__ = ["propagate", "open_loop", "paper_closed_loop", "generic_closed_loop"]

# A switch closer than this fraction of dt to the end of a step is not split off (the NumPy
# reference's rule: a piece of 1e-12 dt would only add round-off).
CUT_EPS = 1e-12


@njit(cache=True)
def _deriv(x, W, Wd, bu, N, lam, dmp, K22, r, out):
    """out = dx/dt of eqs. (3a)-(3c) at Omega0 = W [rad/s], Omega0' = Wd [rad/s^2], input term bu."""
    W2 = W * W
    v0, v1, w0, w1 = x[0], x[1], x[2], x[3]
    # Eq. (3a): -2 W P v_t' - Wd P v_t + W^2 v_t, with P v = (-v[1], v[0])
    out[0] = w0 + bu[0]
    out[1] = w1 + bu[1]
    out[2] = 2.0 * W * w1 + Wd * v1 + W2 * v0 + bu[2]
    out[3] = -2.0 * W * w0 - Wd * v0 + W2 * v1 + bu[3]
    # Eq. (3b)
    out[4] = x[5] + bu[4]
    out[5] = bu[5]
    # Eq. (3c): r = -Psi_e multiplies Omega0'
    ie, ide = 6, 6 + N
    for j in range(N):
        acc = 0.0
        for k in range(N):
            acc += K22[j, k] * x[ie + k]
        out[ie + j] = x[ide + j] + bu[ie + j]
        out[ide + j] = (-lam[j] * x[ie + j] - dmp[j] * x[ide + j] + W2 * acc + Wd * r[j]
                        + bu[ide + j])


@njit(cache=True)
def _rk4_piece(t, h, x, bu, ta, Wa, a, N, lam, dmp, K22, r, wk):
    """One RK4 step of length h [s] from t on a segment where Omega0 = Wa + a (t - ta)."""
    n = x.shape[0]
    k1, k2, k3, k4, xt = wk[0], wk[1], wk[2], wk[3], wk[4]
    W0 = Wa + a * (t - ta)
    Wm = Wa + a * (t + 0.5 * h - ta)
    W1 = Wa + a * (t + h - ta)
    _deriv(x, W0, a, bu, N, lam, dmp, K22, r, k1)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k1[i]
    _deriv(xt, Wm, a, bu, N, lam, dmp, K22, r, k2)
    for i in range(n):
        xt[i] = x[i] + 0.5 * h * k2[i]
    _deriv(xt, Wm, a, bu, N, lam, dmp, K22, r, k3)
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    _deriv(xt, W1, a, bu, N, lam, dmp, K22, r, k4)
    c = h / 6.0
    for i in range(n):
        x[i] = x[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def _step(t, dt, x, bu, tb, Wb, acc, N, lam, dmp, K22, r, wk):
    """x <- x(t + dt) in place: RK4 split at every breakpoint tb inside (t, t + dt - CUT_EPS dt)."""
    K = tb.shape[0]
    j = 0
    while j < K and tb[j] <= t:          # first breakpoint after t; a piece in segment j
        j += 1
    t_end = t + dt
    lim = t_end - CUT_EPS * dt
    a = t
    while True:
        b = tb[j] if (j < K and tb[j] < lim) else t_end
        if j == 0:
            ta, Wa = tb[0], Wb[0]
        else:
            ta, Wa = tb[j - 1], Wb[j - 1]
        _rk4_piece(a, b - a, x, bu, ta, Wa, acc[j], N, lam, dmp, K22, r, wk)
        if b == t_end:
            break
        a = b
        j += 1


@njit(cache=True)
def _finite(x) -> bool:
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def _spmv(ptr, idx, val, x, out):
    """out = A x for A in compressed-row form (ptr, idx, val): C_y and B_u are mostly zeros."""
    for i in range(ptr.shape[0] - 1):
        s = 0.0
        for q in range(ptr[i], ptr[i + 1]):
            s += val[q] * x[idx[q]]
        out[i] = s


@njit(cache=True)
def propagate(t, dt, n, x, bu, tb, Wb, acc, N, lam, dmp, K22, r):
    """``n`` steps of dt [s] from t [s] with the input term ``bu`` held; x (6 + 2N,) updated in place."""
    wk = np.empty((5, x.shape[0]))
    for i in range(n):
        _step(t + i * dt, dt, x, bu, tb, Wb, acc, N, lam, dmp, K22, r, wk)


@njit(cache=True)
def open_loop(i0, i1, n_steps, dt, decim, x, X, tb, Wb, acc, N, lam, dmp, K22, r):
    """Steps i0 <= i < i1 of the open loop (u = 0): X[i // decim] = x at t = i dt every decim steps.

    x (6 + 2N,) is advanced in place.  Returns -1, or the first sample index whose state is
    not finite (the run stops there).
    """
    wk = np.empty((5, x.shape[0]))
    bu = np.zeros(x.shape[0])
    for i in range(i0, i1):
        t = i * dt
        if i % decim == 0:
            k = i // decim
            X[k, :] = x
            if not _finite(x):
                return k
        if i == n_steps:
            break
        _step(t, dt, x, bu, tb, Wb, acc, N, lam, dmp, K22, r, wk)
    return -1


@njit(cache=True)
def paper_closed_loop(i0, i1, n_steps, dt, decim, x, X, U, E, Cy, Bu, F, I, tb, Wb, acc, N, lam, dmp,
                      K22, r):
    """Steps i0 <= i < i1 under the paper's compensator (:func:`mjslew.control.fastcb.step_y`).

    Each step: y = C_y x at t = i dt, u = step_y(t, y) with the runtime's tables F, I (its
    observer state advances in F, as with ``Runtime.step``), then RK4 with u held.  Cy and Bu
    are (ptr, idx, val) compressed rows of :attr:`LinearPlant.Cy`, :attr:`LinearPlant.Bu`.  Every
    decim steps X, U and E (the observer state eta, (n_E,)) are recorded.  Returns -1 or
    the first sample index whose state is not finite.
    """
    n = x.shape[0]
    wk = np.empty((5, n))
    y = np.empty(Cy[0].shape[0] - 1)
    u = np.empty(U.shape[1])
    bu = np.empty(n)
    oeta, nE = I[O_ETA], I[I_NE]
    for i in range(i0, i1):
        t = i * dt
        _spmv(Cy[0], Cy[1], Cy[2], x, y)
        u[:] = 0.0
        step_y(t, y, u, F, I)
        if i % decim == 0:
            k = i // decim
            X[k, :] = x
            U[k, :] = u
            for q in range(nE):
                E[k, q] = F[oeta + q]
            if not _finite(x):
                return k
        if i == n_steps:
            break
        _spmv(Bu[0], Bu[1], Bu[2], u, bu)
        _step(t, dt, x, bu, tb, Wb, acc, N, lam, dmp, K22, r, wk)
    return -1


_GENERIC: dict = {}


def generic_closed_loop(step):
    """The closed loop around a controller's ``compiled_step(t, y, u, P)`` (compiled once per step).

    Returns ``run(i0, i1, n_steps, dt, decim, x, X, U, P, Cy, Bu, tb, Wb, acc, N, lam, dmp,
    K22, r) -> int`` with the contract of :func:`paper_closed_loop` (no estimates recorded:
    as for the generic MuJoCo callback).  u is zeroed before each call of ``step``.
    """
    if step in _GENERIC:
        return _GENERIC[step]

    @njit
    def run(i0, i1, n_steps, dt, decim, x, X, U, P, Cy, Bu, tb, Wb, acc, N, lam, dmp, K22, r):
        n = x.shape[0]
        wk = np.empty((5, n))
        y = np.empty(Cy[0].shape[0] - 1)
        u = np.empty(U.shape[1])
        bu = np.empty(n)
        for i in range(i0, i1):
            t = i * dt
            _spmv(Cy[0], Cy[1], Cy[2], x, y)
            u[:] = 0.0
            step(t, y, u, P)
            if i % decim == 0:
                k = i // decim
                X[k, :] = x
                U[k, :] = u
                if not _finite(x):
                    return k
            if i == n_steps:
                break
            _spmv(Bu[0], Bu[1], Bu[2], u, bu)
            _step(t, dt, x, bu, tb, Wb, acc, N, lam, dmp, K22, r, wk)
        return -1

    _GENERIC[step] = run
    return run


def _drop_stale_cache() -> None:
    """Delete this module's cached ``paper_closed_loop`` when ``control/fastcb.py`` is newer.

    numba invalidates a cached function only when its own file changes; the closed loop
    links :func:`mjslew.control.fastcb.step_y` from another file (as fastcb's ``kernel``
    links ``measure_into``), so after an edit there the cache would keep the old compensator.
    """
    import os
    from pathlib import Path

    from mjslew.control import fastcb as _f
    if os.environ.get("NUMBA_CACHE_DIR"):
        return                                  # a separate cache dir: the caller manages it
    try:
        dep = Path(_f.__file__).stat().st_mtime
        for f in (Path(__file__).parent / "__pycache__").glob("linear_kernels.paper_closed_loop-*.nb[ci]"):
            if f.stat().st_mtime < dep:
                f.unlink()
    except OSError:
        pass                                    # read-only install: nothing stale to drop


_drop_stale_cache()
