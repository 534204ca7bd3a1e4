r"""A compiled (numba) DOP853 for the Riccati DEs of :mod:`mjslew.control.riccati`.

The design integrates eqs. (19), (37a) and the rigid-body LQR of eq. (3a) with
``scipy.integrate.solve_ivp(method="DOP853")``; about 10k right-hand-side calls from
Python made that most of the design time.  This module is the same integrator, compiled
with the right-hand side inside it:

* the same method: scipy's DOP853 step (Hairer's 8(5,3) pair), its error norm, step-size
  control (safety 0.9, factors 0.2-10, exponent -1/8), initial-step selection and the
  7th-order dense output at the requested times, with the coefficients taken from
  :class:`scipy.integrate.DOP853` itself - so the same ``rtol``/``atol`` give the same
  step sequence and results that differ from scipy's by round-off only;
* one right-hand side, the Riccati form shared by all three equations on the packed upper
  triangle (row by row, as ``riccati._SymPacker``)

.. math::

    \dot X = \sigma\,(Q + X G(t) + G(t)^T X - X M X),\qquad
    G(t) = G_0 + \Omega G_1 + \Omega^2 G_2,\quad \Omega = \dot\Omega_0 (t - t_z)

  controller (eq. 19): sigma = -1, G = A* = A + alpha I, M = B R^-1 B^T;
  observer (eq. 37a): sigma = +1, G = (A + beta I)^T, M = C^T R_E^-1 C.
  On a half-interval of the bang-bang slew Omega0(t) is affine in t (eq. 10b) and A(t)
  is polynomial in Omega0, so this covers every Riccati DE of the design exactly.

:func:`integrate` returns ``(Y, nfev, status, t_reached)``, solve_ivp's ``(y.T, nfev, status)``
and the time reached.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mjslew.control import dop853_tableau as _T

__all__ = ["integrate", "unpack", "unpack_into", "packed_product", "STATUS_OK", "STATUS_STEP_TOO_SMALL"]

STATUS_OK = 0
STATUS_STEP_TOO_SMALL = -1

# scipy's tableau, written out in dop853_tableau (module-level arrays are compiled in as constants)
_N_STAGES = _T.N_STAGES                                       # 12
_A = np.ascontiguousarray(_T.A, dtype=np.float64)             # (12, 12)
_B = np.ascontiguousarray(_T.B, dtype=np.float64)             # (12,)
_C = np.ascontiguousarray(_T.C, dtype=np.float64)             # (12,)
_E3 = np.ascontiguousarray(_T.E3, dtype=np.float64)           # (13,)
_E5 = np.ascontiguousarray(_T.E5, dtype=np.float64)           # (13,)
_D = np.ascontiguousarray(_T.D, dtype=np.float64)             # (4, 16) dense-output coefficients
_A_EXTRA = np.ascontiguousarray(_T.A_EXTRA, dtype=np.float64)  # (3, 16)
_C_EXTRA = np.ascontiguousarray(_T.C_EXTRA, dtype=np.float64)  # (3,)
_N_EXT = _D.shape[1]                                          # 16 stages with the dense extras
_ERR_EXP = -1.0 / (_T.ERROR_ESTIMATOR_ORDER + 1)              # -1/8
# scipy.integrate._ivp.rk: SAFETY, MIN_FACTOR, MAX_FACTOR
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0


@njit(cache=True)
def _rhs(t, y, out, n, G0, G1, G2, Q, M, sigma, om_dot, t_z, X, G, XG, XM):
    """Packed dX/dt of the Riccati form above at time t (scratch X, G, XG, XM are (n, n)).

    The products are register-blocked: four entries of a row at a time, each in its own
    accumulator (four independent add chains instead of one), so the loop is bound by
    throughput rather than by the latency of one serial sum.  Each entry still sums over l
    in increasing order from 0.0, so the result is that of plain dot products bit for bit.
    """
    Om = om_dot * (t - t_z)
    Om2 = Om * Om
    k = 0
    for i in range(n):
        for j in range(i, n):
            X[i, j] = y[k]
            X[j, i] = y[k]
            k += 1
    for i in range(n):
        for j in range(n):
            G[i, j] = G0[i, j] + Om * G1[i, j] + Om2 * G2[i, j]
    n4 = n - n % 4
    for i in range(n):
        for j in range(0, n4, 4):
            g0 = 0.0
            g1 = 0.0
            g2 = 0.0
            g3 = 0.0
            m0 = 0.0
            m1 = 0.0
            m2 = 0.0
            m3 = 0.0
            for l in range(n):
                x = X[i, l]
                g0 += x * G[l, j]
                g1 += x * G[l, j + 1]
                g2 += x * G[l, j + 2]
                g3 += x * G[l, j + 3]
                m0 += x * M[l, j]
                m1 += x * M[l, j + 1]
                m2 += x * M[l, j + 2]
                m3 += x * M[l, j + 3]
            XG[i, j] = g0
            XG[i, j + 1] = g1
            XG[i, j + 2] = g2
            XG[i, j + 3] = g3
            XM[i, j] = m0
            XM[i, j + 1] = m1
            XM[i, j + 2] = m2
            XM[i, j + 3] = m3
        for j in range(n4, n):
            a = 0.0
            b = 0.0
            for l in range(n):
                a += X[i, l] * G[l, j]
                b += X[i, l] * M[l, j]
            XG[i, j] = a
            XM[i, j] = b
    k = 0
    for i in range(n):
        # row i of (X M) X, j >= i; X is symmetric, so X[l, j] is read as X[j, l] (a row)
        j = i
        while j + 4 <= n:
            c0 = 0.0
            c1 = 0.0
            c2 = 0.0
            c3 = 0.0
            for l in range(n):
                x = XM[i, l]
                c0 += x * X[j, l]
                c1 += x * X[j + 1, l]
                c2 += x * X[j + 2, l]
                c3 += x * X[j + 3, l]
            out[k] = sigma * (Q[i, j] + XG[i, j] + XG[j, i] - c0)
            out[k + 1] = sigma * (Q[i, j + 1] + XG[i, j + 1] + XG[j + 1, i] - c1)
            out[k + 2] = sigma * (Q[i, j + 2] + XG[i, j + 2] + XG[j + 2, i] - c2)
            out[k + 3] = sigma * (Q[i, j + 3] + XG[i, j + 3] + XG[j + 3, i] - c3)
            k += 4
            j += 4
        while j < n:
            c = 0.0
            for l in range(n):
                c += XM[i, l] * X[j, l]
            out[k] = sigma * (Q[i, j] + XG[i, j] + XG[j, i] - c)
            k += 1
            j += 1


@njit(cache=True)
def _combine(K, a, s, y, h, out, acc):
    """out = y + (sum_{r < s} a[r] K[r]) h, r outer, i inner (independent, vectorisable); each
    component sums over r in increasing order from 0.0 and is scaled by h after, exactly as
    ``y[i] + h * sum(...)`` componentwise (the same bits as the scalar loop it replaces)."""
    m = y.shape[0]
    for i in range(m):
        acc[i] = 0.0
    for r in range(s):
        c = a[r]
        for i in range(m):
            acc[i] += K[r, i] * c
    for i in range(m):
        out[i] = y[i] + acc[i] * h


@njit(cache=True)
def _rms(v, scale):
    s = 0.0
    for i in range(v.shape[0]):
        r = v[i] / scale[i]
        s += r * r
    return np.sqrt(s / v.shape[0])


@njit(cache=True)
def integrate(G0, G1, G2, Q, M, sigma, om_dot, t_z, y0, t0, t_bound, t_eval, rtol, atol):
    """DOP853 from (t0, y0) to t_bound; the packed Riccati state at ``t_eval``.

    Parameters
    ----------
    G0, G1, G2 : (n, n) G(t) = G0 + Omega G1 + Omega^2 G2 [1/s, s^0, s]
    Q, M : (n, n) constant term and quadratic weight of the Riccati form
    sigma : +1.0 (forward, eq. 37a form) or -1.0 (backward, eq. 19 form)
    om_dot, t_z : Omega = om_dot (t - t_z) [rad/s^2, s]
    y0 : (n (n + 1) / 2,) packed initial value
    t0, t_bound : start and end time [s] (t_bound < t0 integrates backward)
    t_eval : (n_eval,) output times in the direction of integration, inside [t0, t_bound]
    rtol, atol : scipy's tolerances: local error below atol + rtol |y| per component

    Returns
    -------
    Y : (n_eval, n (n + 1) / 2) solution at t_eval
    nfev : right-hand-side evaluations (counted as scipy counts them)
    status : STATUS_OK, or STATUS_STEP_TOO_SMALL (Y filled up to the failure time with
        what was reached; the rest is nan) - scipy's "Required step size is less than
        spacing between numbers."
    t_reached : time of the last accepted step [s] (t_bound on success, the failure time otherwise)
    """
    n = Q.shape[0]
    m = y0.shape[0]
    n_eval = t_eval.shape[0]
    X = np.empty((n, n))
    G = np.empty((n, n))
    XG = np.empty((n, n))
    XM = np.empty((n, n))
    K = np.empty((_N_EXT, m))
    Y = np.full((n_eval, m), np.nan)
    y = y0.copy()
    y_new = np.empty(m)
    ys = np.empty(m)
    f = np.empty(m)
    f1 = np.empty(m)
    sc = np.empty(m)
    e5 = np.empty(m)
    F = np.empty((7, m))
    acc_v = np.empty(m)
    direction = 1.0 if t_bound >= t0 else -1.0
    nfev = 0
    _rhs(t0, y, f, n, G0, G1, G2, Q, M, sigma, om_dot, t_z, X, G, XG, XM)
    nfev += 1
    ptr = 0
    # t_eval == t0 (scipy takes it from the first step's dense output at x = 0: y0 exactly)
    interval = abs(t_bound - t0)
    if interval == 0.0:
        for p in range(n_eval):
            Y[p] = y
        return Y, nfev, STATUS_OK, t0

    # scipy.integrate._ivp.common.select_initial_step, order = 7, max_step = inf
    for i in range(m):
        sc[i] = atol + abs(y[i]) * rtol
    d0 = _rms(y, sc)
    d1 = _rms(f, sc)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(m):
        ys[i] = y[i] + h0 * direction * f[i]
    _rhs(t0 + h0 * direction, ys, f1, n, G0, G1, G2, Q, M, sigma, om_dot, t_z, X, G, XG, XM)
    nfev += 1
    for i in range(m):
        e5[i] = f1[i] - f[i]
    d2 = _rms(e5, sc) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    h_abs = min(100.0 * h0, h1, interval)

    t = t0
    while True:
        # -- one accepted step: scipy.integrate._ivp.rk.RungeKutta._step_impl --------------
        min_step = 10.0 * abs(np.nextafter(t, direction * np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                return Y, nfev, STATUS_STEP_TOO_SMALL, t
            h = h_abs * direction
            t_new = t + h
            if direction * (t_new - t_bound) > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            # rk_step
            for i in range(m):
                K[0, i] = f[i]
            for s in range(1, _N_STAGES):
                _combine(K, _A[s], s, y, h, ys, acc_v)
                _rhs(t + _C[s] * h, ys, K[s], n, G0, G1, G2, Q, M, sigma, om_dot, t_z, X, G, XG, XM)
                nfev += 1
            _combine(K, _B, _N_STAGES, y, h, y_new, acc_v)
            _rhs(t + h, y_new, K[_N_STAGES], n, G0, G1, G2, Q, M, sigma, om_dot, t_z, X, G, XG, XM)
            nfev += 1
            # DOP853._estimate_error_norm
            n5 = 0.0
            n3 = 0.0
            for i in range(m):
                sc[i] = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                a5 = 0.0
                a3 = 0.0
                for r in range(_N_STAGES + 1):
                    a5 += K[r, i] * _E5[r]
                    a3 += K[r, i] * _E3[r]
                a5 /= sc[i]
                a3 /= sc[i]
                n5 += a5 * a5
                n3 += a3 * a3
            if n5 == 0.0 and n3 == 0.0:
                err = 0.0
            else:
                err = abs(h) * n5 / np.sqrt((n5 + 0.01 * n3) * m)
            if err < 1.0:
                if err == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = _SAFETY * err ** _ERR_EXP
                    if not factor < _MAX_FACTOR:        # Python's min(MAX_FACTOR, x)
                        factor = _MAX_FACTOR
                if rejected and not factor < 1.0:
                    factor = 1.0
                h_abs *= factor
                accepted = True
            else:
                factor = _SAFETY * err ** _ERR_EXP
                if not factor > _MIN_FACTOR:            # Python's max(MIN_FACTOR, x), nan -> 0.2
                    factor = _MIN_FACTOR
                h_abs *= factor
                rejected = True
        t_old = t
        t = t_new
        # -- dense output at the t_eval inside (t_old, t]: DOP853._dense_output_impl ---------
        if ptr < n_eval and direction * (t_eval[ptr] - t) <= 0.0:
            for s in range(_N_STAGES + 1, _N_EXT):
                c_row = s - _N_STAGES - 1
                _combine(K, _A_EXTRA[c_row], s, y, h, ys, acc_v)
                _rhs(t_old + _C_EXTRA[c_row] * h, ys, K[s], n, G0, G1, G2, Q, M, sigma, om_dot, t_z,
                     X, G, XG, XM)
                nfev += 1
            for i in range(m):
                dy = y_new[i] - y[i]
                F[0, i] = dy
                F[1, i] = h * K[0, i] - dy
                F[2, i] = 2.0 * dy - h * (K[_N_STAGES, i] + K[0, i])
                for q in range(4):
                    acc = 0.0
                    for r in range(_N_EXT):
                        acc += _D[q, r] * K[r, i]
                    F[3 + q, i] = h * acc
            hd = t - t_old
            while ptr < n_eval and direction * (t_eval[ptr] - t) <= 0.0:
                x = (t_eval[ptr] - t_old) / hd
                for i in range(m):
                    v = 0.0
                    for q in range(7):          # reversed(F), alternately times x and (1 - x)
                        v += F[6 - q, i]
                        if q % 2 == 0:
                            v *= x
                        else:
                            v *= 1.0 - x
                    Y[ptr, i] = v + y[i]
                ptr += 1
        for i in range(m):
            y[i] = y_new[i]
            f[i] = K[_N_STAGES, i]
        if direction * (t - t_bound) >= 0.0:
            return Y, nfev, STATUS_OK, t


@njit(cache=True)
def packed_product(Y, n, reverse, G, transpose, out):
    """``out[p] = G X_p`` (``transpose``: ``(G X_p)^T = X_p G^T``) for every sample X_p of
    packed symmetric rows ``Y`` (as :func:`unpack` reads them), without unpacking the stack.

    G : (r, n) C-contiguous; out : (n_eval, r, n), or (n_eval, n, r) with ``transpose``.
    The gains of eqs. (18b) and (36) straight from the integrator's output: the design then
    allocates (and first touches, ~0.4 ms/MB here) no (n_eval, n, n) stack.  Summation order:
    over the inner index i ascending, one product at a time (no FMA contraction asked for).
    """
    n_eval = Y.shape[0]
    r = G.shape[0]
    X = np.empty((n, n))
    GT = np.ascontiguousarray(G.T)                     # (n, r)
    for p in range(n_eval):
        row = n_eval - 1 - p if reverse else p
        k = 0
        for i in range(n):
            for j in range(i, n):
                v = Y[row, k]
                X[i, j] = v
                X[j, i] = v
                k += 1
        o = out[p]
        if transpose:
            # out[p, j, a] = sum_i X[j, i] G[a, i]: the inner loop runs along a row of out
            for j in range(n):
                for a in range(r):
                    o[j, a] = 0.0
                for i in range(n):
                    x = X[j, i]
                    for a in range(r):
                        o[j, a] += x * GT[i, a]
        else:
            # out[p, a, j] = sum_i G[a, i] X[i, j]
            for a in range(r):
                for j in range(n):
                    o[a, j] = 0.0
                for i in range(n):
                    g = G[a, i]
                    for j in range(n):
                        o[a, j] += g * X[i, j]
    return out


@njit(cache=True)
def unpack(Y, n, reverse):
    """(n_eval, n (n + 1) / 2) packed upper triangles (row by row, as :func:`integrate` packs
    them) -> (n_eval, n, n) symmetric matrices, C-contiguous; ``reverse`` flips the sample
    order (a backward integration's output in increasing time)."""
    return unpack_into(Y, n, reverse, np.empty((Y.shape[0], n, n)))


@njit(cache=True)
def unpack_into(Y, n, reverse, X):
    """:func:`unpack` into a given (n_eval, n, n) array ``X``; returns X."""
    n_eval = Y.shape[0]
    for p in range(n_eval):
        row = n_eval - 1 - p if reverse else p
        k = 0
        for i in range(n):
            for j in range(i, n):
                v = Y[row, k]
                X[p, i, j] = v
                X[p, j, i] = v
                k += 1
    return X
