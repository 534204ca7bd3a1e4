"""The paper's compensator step, compiled once, and its native MuJoCo control callback.

:func:`step_y` is the compensator (observer eq. 31 by Heun, control eq. 40, rigid-body
control) from the measurement vector; it is the only implementation:
:meth:`mjslew.control.runtime.Runtime.step` calls it from Python (the linear plant, the
Python ``mjcb_control``), :func:`kernel` calls it after the shared
:func:`mjslew.plants.kernels.measure_into` inside a numba ``cfunc(void(mjModel*, mjData*))``
handed to ``mujoco.set_mjcb_control`` (a plain Python callback costs tens of microseconds of
interpreter time per step).  All offsets and scratch sizes come from :func:`pack` and
:func:`work_size`.

How it finds its data: the callback is called with the ``mjData*`` it serves, and looks it
up in a table of ``MAX_SLOTS`` rows keyed by that pointer; each row holds the addresses of
the arrays of one controller (sensor data, controls, gain schedule, observer state,
feedforward, the maneuver's theta0/Omega0 per step, the recording buffer).  So several
MjData (several models, or the threads of ``mujoco.rollout``) can be served at once, and
nothing address-dependent is compiled in: the table's address is an external symbol
(:func:`mjslew.plants.kernels.global_table`) resolved when the code is loaded, so the
kernels and the callback itself are cached on disk (``cache=True``).  Time comes from
the model's ``clock`` sensor; the commanded motion is read from per-step tables filled by
the maneuver, so any :class:`mjslew.maneuvers.Maneuver` works here.

``tests/test_closedloop.py`` checks that the Python callback and the native one give the
same trajectory to round-off (the plumbing: measurement tables, recording, resets); the
physics of the step is checked against independent assemblies of plant and observer.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FastController", "MAX_SLOTS", "pack", "step_y", "kernel", "work_size", "store_previous_gains"]

from numba import carray, cfunc, njit, types

from mjslew.plants.kernels import (MAX_SLOTS, S_M2, addr_of, claim_row, find_row, global_table,
                                   measure_into, ptr_of, record_row)


# One row per served MjData: [mjData* key, F addr, F len, I addr, I len, sensordata addr, len,
# ctrl addr, len, history addr, rows, cols, decim, qpos addr, nq, qvel addr, nv]; key 0 = free.
(S_KEY, S_F, S_NF, S_I, S_NI, S_SD, S_NSD, S_CTRL, S_NCTRL, S_H, S_HROWS, S_HCOLS, S_DECIM,
 S_QPOS, S_NQ, S_QVEL, S_NV) = range(17)
_NTAB = 17
_TABLE, _table_addr = global_table("mjslew_fastcb_table", _NTAB)

# integer header of I (offsets of float arrays inside F follow at _IO)
(I_NT, I_P, I_NC, I_NO, I_NF, I_NE, I_M, I_M2, I_K, I_NFF, I_ACC, I_RIG, I_HOLD, I_CLOCK,
 I_OIP, I_OIR, I_OACT, I_FRESET, I_OS, I_OCER) = range(20)
_IO = 20
# ("PE", "PEb": the observer Riccati solution P(t) and P_bar_0 (K_E = -P C_E^T / 2 is applied as
# P (-C_E^T y / 2), "CEh" = -C_E / 2); "AEE", "AEEb": the observer's closed matrix
# (A_EE + K_E C_E)^T; see pack)
F_NAMES = ("t", "KC", "PE", "AEE", "Kt", "KD", "KCb", "PEb", "AEEb", "Ktb", "Kr", "BE", "CEh", "E3",
           "eta", "yprev", "uprev", "state", "ff", "scal", "work", "th0", "om0")
# slot in I of each float array's offset inside F (numba reads module-level ints as constants)
O_T = _IO + 0
O_KC = _IO + 1
O_PE = _IO + 2
O_AEE = _IO + 3
O_KT = _IO + 4
O_KD = _IO + 5
O_KCB = _IO + 6
O_PEB = _IO + 7
O_AEEB = _IO + 8
O_KTB = _IO + 9
O_KR = _IO + 10
O_BE = _IO + 11
O_CEH = _IO + 12
O_E3 = _IO + 13
O_ETA = _IO + 14
O_YPREV = _IO + 15
O_UPREV = _IO + 16
O_STATE = _IO + 17
O_FF = _IO + 18
O_SCAL = _IO + 19
O_WORK = _IO + 20
O_TH0 = _IO + 21
O_OM0 = _IO + 22
# scal = [dt, e1, e2, t0, t1, tf]
SC_DT, SC_E1, SC_E2, SC_T0, SC_T1, SC_TF = range(6)

# Indices into F are cast to unsigned: numba then emits no negative-index wrap-around
# (a compare and select per access that blocks LLVM from combining neighbouring loads);
# every offset here is >= 0 by construction (pack), and the arithmetic is unchanged.
_u = np.uint64


@njit(cache=True)
def work_size(m: int, p: int, n_C: int, n_E: int) -> int:
    """Scratch floats of :func:`step_y` and :func:`kernel`, in the order of :func:`_scratch`
    (:func:`pack` adds two slots after them: the gain-schedule index of the last call and
    which of the two M^T, K_E y_m buffers holds the previous step's):
    the callback's y (6 + m) and u (3 + p), then K_C, K_t, b, g0, g1, pred, u_e, two M^T
    and two K_E y_m (this step's and the previous one's, alternating), P(t) (n_E x n_E, for
    :func:`_lerp_mv`) and -C_E^T y_m / 2 (n_E)."""
    return ((6 + m) + (3 + p) + p * n_C + 8 + 4 * n_E + p + 2 * n_E * n_E + 2 * n_E
            + n_E * n_E + n_E)


@njit(cache=True)
def _lerp_at(F, dst, src, k, w, n, use_bar, bar):
    """F[dst:dst + n] = the schedule entry ``src`` (n per grid point) at interval k, weight w
    ((1 - w) lo + w hi), or the constant entry at ``bar`` when ``use_bar``.

    Offsets into F instead of slices: a view of F costs a reference-count increment and
    decrement when F is a NumPy array (the linear loop)."""
    if use_bar:
        for i in range(n):
            F[_u(dst + i)] = F[_u(bar + i)]
    else:
        a = src + k * n
        b = a + n
        v = 1.0 - w
        for i in range(n):
            F[_u(dst + i)] = v * F[_u(a + i)] + w * F[_u(b + i)]


@njit(cache=True, inline="always")
def _mv4(F, At, n_out, x, out, i, lo, hi):
    """Rows i .. i + 3 of :func:`_mv_acc` over columns lo .. hi - 1, in four registers."""
    a0, a1, a2, a3 = F[_u(out + i)], F[_u(out + i + 1)], F[_u(out + i + 2)], F[_u(out + i + 3)]
    q = At + lo * n_out + i
    for j in range(lo, hi):
        e = F[_u(x + j)]
        a0 += F[_u(q)] * e
        a1 += F[_u(q + 1)] * e
        a2 += F[_u(q + 2)] * e
        a3 += F[_u(q + 3)] * e
        q += n_out
    F[_u(out + i)] = a0
    F[_u(out + i + 1)] = a1
    F[_u(out + i + 2)] = a2
    F[_u(out + i + 3)] = a3


@njit(cache=True, inline="always")
def _mv1(F, At, n_out, x, out, i, lo, hi):
    """Row i of :func:`_mv_acc` over columns lo .. hi - 1."""
    a0 = F[_u(out + i)]
    q = At + lo * n_out + i
    for j in range(lo, hi):
        a0 += F[_u(q)] * F[_u(x + j)]
        q += n_out
    F[_u(out + i)] = a0


@njit(cache=True)
def _mv_acc(F, At, n_out, n_in, x, out):
    """F[out + i] += sum_j A[i, j] F[x + j] for A stored transposed at F[At] (n_in x n_out).

    Each sum starts from the value in ``out`` and adds the terms in index order j = 0, 1, ...
    (no reassociation: deterministic to the last bit); four rows at a time in registers."""
    i = 0
    while i + 4 <= n_out:
        _mv4(F, At, n_out, x, out, i, 0, n_in)
        i += 4
    while i < n_out:
        _mv1(F, At, n_out, x, out, i, 0, n_in)
        i += 1


@njit(cache=True)
def _mv_acc_rows(F, At, n_out, n_in, x, out, I, rng):
    """:func:`_mv_acc` over each output's nonzero columns only: ``I[rng + 2 i]``, ``I[rng + 2 i
    + 1]`` bound the j with A[i, j] != 0 (C_E's block structure: an angle row sees only the
    position states, a rate row only the rates, no row the disturbance states; 128 of the 320
    entries of paper-fig6).  Skipped terms are exact zeros, so for finite x the sums are
    those of :func:`_mv_acc`, bit for bit; four rows at a time over the union of their ranges."""
    i = 0
    while i + 4 <= n_out:
        lo = min(min(I[rng + 2 * i], I[rng + 2 * i + 2]), min(I[rng + 2 * i + 4], I[rng + 2 * i + 6]))
        hi = max(max(I[rng + 2 * i + 1], I[rng + 2 * i + 3]), max(I[rng + 2 * i + 5], I[rng + 2 * i + 7]))
        _mv4(F, At, n_out, x, out, i, lo, hi)
        i += 4
    while i < n_out:
        _mv1(F, At, n_out, x, out, i, I[rng + 2 * i], I[rng + 2 * i + 1])
        i += 1


@njit(cache=True)
def _lerp_mv(F, src, k, w, n_out, n_in, use_bar, bar, x, out, tmp):
    """F[out:out + n_out] = A(t) x for the schedule of A^T (n_in x n_out per grid point) at
    ``src``, A interpolated at grid interval k with weight w (into the scratch F[tmp:tmp +
    n_in n_out], then :func:`_mv_acc`; the same rounding as interpolating each entry on the
    fly), x at F[x]; the constant entry at ``bar`` when ``use_bar``.  Every sum from 0.0 in
    index order j = 0, 1, ..."""
    for i in range(n_out):
        F[_u(out + i)] = 0.0
    if use_bar:
        _mv_acc(F, bar, n_out, n_in, x, out)
        return
    _lerp_at(F, tmp, src, k, w, n_out * n_in, False, 0)
    _mv_acc(F, tmp, n_out, n_in, x, out)


@njit(cache=True)
def _gains(F, I, t, kc, ym, ky, mm, kt, tmp, hint):
    """Fill F[kc] = K_C, F[ky] = K_E y_m (y_m at F[ym]), F[mm] = M^T = (A_EE + K_E C_E)^T and
    F[kt] = K_t at t (the gains interpolated linearly in the schedule); return the
    half-interval index (or -1 outside the maneuver).  ``tmp``: scratch for P(t) and
    -C_E^T y_m / 2; ``hint``: the slot of the last call's grid index."""
    sc = I[O_SCAL]
    t0, t1, tf = F[_u(sc + SC_T0)], F[_u(sc + SC_T1)], F[_u(sc + SC_TF)]
    nt = I[I_NT]
    p, nC, nE, m = I[I_P], I[I_NC], I[I_NE], I[I_M]
    inside = t0 <= t < tf
    k, w = 0, 0.0
    if inside:
        ot = I[O_T]
        # k = searchsorted(t_grid, t, side="right") - 1: the last grid point <= t, i.e. the k
        # with t_grid[k] <= t < t_grid[k + 1] (unique: the grid is non-decreasing).  The
        # previous call's k (stored after the work area) and the next two are tried first
        # (time advances a step at a time), else a binary search: the same k either way.
        k = -1
        k0 = int(F[_u(hint)])
        for c in range(k0, k0 + 3):
            if 0 <= c <= nt - 2 and F[_u(ot + c)] <= t < F[_u(ot + c + 1)]:
                k = c
                break
        if k < 0:
            lo, hi = 0, nt
            while lo < hi:
                mid = (lo + hi) // 2
                if F[_u(ot + mid)] <= t:
                    lo = mid + 1
                else:
                    hi = mid
            k = lo - 1
            if k < 0:
                k = 0
            if k > nt - 2:
                k = nt - 2
        F[_u(hint)] = k
        w = (t - F[_u(ot + k)]) / (F[_u(ot + k + 1)] - F[_u(ot + k)])
        w = min(max(w, 0.0), 1.0)
    _lerp_at(F, kc, I[O_KC], k, w, p * nC, not inside, I[O_KCB])
    # K_E(t) y_m = P(t) c, c = -C_E^T y_m / 2 (eq. 36): C_E is constant, so y_m is reduced to
    # n_E numbers first and only the n_E x n_E P(t) is interpolated (K_E(t) has n_E x m
    # entries: at m = 32 its table streamed 2.5 kB from memory every step, P's 0.8 kB)
    c = tmp + nE * nE
    for i in range(nE):
        F[_u(c + i)] = 0.0
    _mv_acc_rows(F, I[O_CEH], nE, m, ym, c, I, I[I_OCER])
    _lerp_mv(F, I[O_PE], k, w, nE, nE, not inside, I[O_PEB], c, ky, tmp)
    _lerp_at(F, mm, I[O_AEE], k, w, nE * nE, not inside, I[O_AEEB])
    _lerp_at(F, kt, I[O_KT], k, w, 8, not inside, I[O_KTB])
    if not inside:
        return -1
    return 0 if t < t1 else 1


@njit(cache=True)
def _scratch(I):
    """Offsets in F of the scratch arrays of :func:`step_y` (the order of :func:`work_size`):
    the callback's y and u, K_C, K_t, b, g0, g1, pred, u_e, the two M^T buffers, the two
    K_E y_m buffers, P(t) and -C_E^T y_m / 2, the schedule-index hint and the buffer parity."""
    p, nC, nE, m = I[I_P], I[I_NC], I[I_NE], I[I_M]
    yf = I[O_WORK]
    uu = yf + 6 + m
    kc = uu + 3 + p
    kt = kc + p * nC
    b = kt + 8
    g0 = b + nE
    g1 = g0 + nE
    pred = g1 + nE
    ue = pred + nE
    mbuf = ue + p
    kybuf = mbuf + 2 * nE * nE
    tmp = kybuf + 2 * nE
    hint = tmp + nE * nE + nE
    return yf, uu, kc, kt, b, g0, g1, pred, ue, mbuf, kybuf, tmp, hint, hint + 1


@njit(cache=True)
def step_y(t, y, u, F, I):
    """The compensator step (observer eq. 31 by Heun, control eq. 40, rigid-body control).

    ``y`` [MeasurementLayout] at time t [s] in, ``u`` = [T1, T2, T3, T_e] [N, N, N m, N m]
    perturbation inputs out; the observer state and the previous step live in ``F``.
    This one function is the compensator for both plants and both callback paths.
    Every array is addressed by its offset in F (no views: see :func:`_lerp_at`).
    """
    p, nC, nO, nf, nE, m2, kk = I[I_P], I[I_NC], I[I_NO], I[I_NF], I[I_NE], I[I_M2], I[I_K]
    sc = I[O_SCAL]
    dt, e1, e2, t1, tf = F[_u(sc + SC_DT)], F[_u(sc + SC_E1)], F[_u(sc + SC_E2)], F[_u(sc + SC_T1)], F[_u(sc + SC_TF)]
    dx, dy, dth, ddx, ddy, dthr = y[0], y[1], y[2], y[3], y[4], y[5]
    yf, uu, kc, kt, b, g0, g1, pred, ue, mbuf, kybuf, tmp, hint, par = _scratch(I)
    # this step's M^T and K_E y_m go to one buffer of each pair, the previous step's are in
    # the other (the roles alternate: nothing is copied)
    nn = nE * nE
    P = int(F[_u(par)])
    mm, mp = mbuf + (1 - P) * nn, mbuf + P * nn
    ky, kyp = kybuf + (1 - P) * nE, kybuf + P * nE
    # beam measurements relative to the hub, eq. (3g), straight into yprev (remembered for
    # the next step: step_y itself does not read it back, store_previous_gains does)
    ym = I[O_YPREV]
    for j in range(m2):
        F[_u(ym + j)] = y[6 + j] - dth
        F[_u(ym + m2 + j)] = y[6 + m2 + j] - dthr
    oeta, oup, ost = I[O_ETA], I[O_UPREV], I[O_STATE]
    obe = I[O_BE]
    has_prev = F[_u(ost)] > 0.5
    half = _gains(F, I, t, kc, ym, ky, mm, kt, tmp, hint)
    # observer, eq. (31): Heun from the previous step with y at both ends, as
    # g(eta, t, y) = M(t) eta + b - K_E(t) y,  M = A_EE + K_E C_E (tabulated per grid point;
    # C_E is constant, so interpolating M equals A_EE + K_E C_E of the interpolated gains)
    if has_prev:
        tprev = F[_u(ost + 1)]
        hh = t - tprev
        for i in range(nE):
            acc = 0.0
            for j in range(p):
                acc += F[_u(obe + i * p + j)] * F[_u(oup + j)]
            F[_u(b + i)] = acc
        for i in range(nE):
            F[_u(g0 + i)] = F[_u(b + i)] - F[_u(kyp + i)]
        _mv_acc(F, mp, nE, nE, oeta, g0)
        for i in range(nE):
            F[_u(pred + i)] = F[_u(oeta + i)] + hh * F[_u(g0 + i)]
        for i in range(nE):
            F[_u(g1 + i)] = F[_u(b + i)] - F[_u(ky + i)]
        _mv_acc(F, mm, nE, nE, pred, g1)
        for i in range(nE):
            F[_u(oeta + i)] = F[_u(oeta + i)] + 0.5 * hh * (F[_u(g0 + i)] + F[_u(g1 + i)])
        if I[I_FRESET]:
            if tprev < t1 <= t:
                for i in range(nC + nO, nE):
                    F[_u(oeta + i)] = -F[_u(oeta + i)]
            if tprev < tf <= t:
                for i in range(nC + nO, nE):
                    F[_u(oeta + i)] = 0.0
    # hold compensation: project the estimate to the step midpoint (into pred)
    if I[I_HOLD] and has_prev:
        for i in range(nE):
            F[_u(g0 + i)] = F[_u(b + i)] - F[_u(ky + i)]
        _mv_acc(F, mm, nE, nE, oeta, g0)
        for i in range(nE):
            F[_u(pred + i)] = F[_u(oeta + i)] + 0.5 * dt * F[_u(g0 + i)]
    else:
        for i in range(nE):
            F[_u(pred + i)] = F[_u(oeta + i)]
    # control, eq. (40)
    okd = I[O_KD]
    acc_on = I[I_ACC] and half >= 0
    sum_ue = 0.0
    for i in range(p):
        acc = 0.0
        for j in range(nC):
            acc += F[_u(kc + i * nC + j)] * F[_u(pred + j)]
        if acc_on:
            for j in range(nf):
                acc += F[_u(okd + half * p * nf + i * nf + j)] * F[_u(pred + nC + nO + j)]
        F[_u(ue + i)] = acc
        sum_ue += acc
    T1, T2 = 0.0, 0.0
    if I[I_RIG]:
        x0, x1, x2, x3 = dx / e1, dy / e1, ddx / e1, ddy / e1
        T1 = F[_u(kt)] * x0 + F[_u(kt + 1)] * x1 + F[_u(kt + 2)] * x2 + F[_u(kt + 3)] * x3
        T2 = F[_u(kt + 4)] * x0 + F[_u(kt + 5)] * x1 + F[_u(kt + 6)] * x2 + F[_u(kt + 7)] * x3
        oe3, oip, oir = I[O_E3], I[I_OIP], I[I_OIR]
        s1, s2 = 0.0, 0.0
        for j in range(kk):
            s1 += F[_u(oe3 + j)] * F[_u(pred + I[oip + j])]
            s2 += F[_u(oe3 + j)] * F[_u(pred + I[oir + j])]
        v3, v3d = (dth - s1) / e2, (dthr - s2) / e2
        okr = I[O_KR]
        Tr = F[_u(okr)] * v3 + F[_u(okr + 1)] * v3d
        T3 = Tr - sum_ue
    else:
        T3 = -sum_ue
    u[0] = T1
    u[1] = T2
    u[2] = T3
    for i in range(p):
        u[3 + i] = F[_u(ue + i)]
    # remember (t, u_e) for the next step; this step's M^T, K_E y_m become the previous ones
    for i in range(p):
        F[_u(oup + i)] = F[_u(ue + i)]
    F[_u(par)] = 1 - P
    F[_u(ost)] = 1.0
    F[_u(ost + 1)] = t


@njit(cache=True)
def store_previous_gains(F, I, t):
    """Set the 'previous step' terms :func:`step_y` starts its Heun step from to their values
    at t [s]: M = A_EE + K_E C_E and K_E y_m of the stored previous measurement (``yprev``:
    set it first)."""
    yf, uu, kc, kt, b, g0, g1, pred, ue, mbuf, kybuf, tmp, hint, par = _scratch(I)
    nE = I[I_NE]
    P = int(F[_u(par)])
    _gains(F, I, t, kc, I[O_YPREV], kybuf + P * nE, mbuf + P * nE * nE, kt, tmp, hint)


def _drop_stale_kernel_cache() -> None:
    """Delete this module's cached functions when ``plants/kernels.py`` is newer than them.

    ``kernel`` and ``_callback`` call :mod:`mjslew.plants.kernels` (measure_into,
    record_row, the table intrinsics) from another file, which numba's cache does not track
    (:func:`mjslew.plants.kernels.drop_stale_cache`).
    """
    from mjslew.plants import kernels as _k
    _k.drop_stale_cache(__file__, "fastcb.", [_k.__file__])


_drop_stale_kernel_cache()


@njit(cache=True)
def kernel(sd, qpos, qvel, ctrl, F, I):
    """One MuJoCo control step: measurement from sensor data and joint state, :func:`step_y`,
    the controls; returns the step index k = t / dt of the clock (unclamped: the callback
    records a history row when k is a sample)."""
    m, p = I[I_M], I[I_P]
    dt = F[_u(I[O_SCAL] + SC_DT)]
    t = sd[I[I_CLOCK]]
    ost = I[O_STATE]
    if F[_u(ost)] > 0.5 and t < F[_u(ost + 1)] - 0.5 * dt and F[_u(ost + 2)] < 0.0:
        # MuJoCo reset the state (bad acceleration in the step that started at t_prev)
        F[_u(ost + 2)] = F[_u(ost + 1)]
    # commanded motion at this step, from the maneuver's per-step tables
    k = int(np.floor(t / dt + 0.5))
    kff = k
    if kff > I[I_NFF] - 1:
        kff = I[I_NFF] - 1
    th0 = F[_u(I[O_TH0] + kff)]
    W = F[_u(I[O_OM0] + kff)]
    wk = I[O_WORK]
    yf = F[wk: wk + 6 + m]                         # (the first two scratch arrays: _scratch)
    u = F[wk + 6 + m: wk + 6 + m + 3 + p]
    os_ = I[I_OS]
    measure_into(sd, qpos, qvel, I[os_:os_ + 6 + I[os_ + S_M2]], th0, W, yf)
    step_y(t, yf, u, F, I)
    oact = I[I_OACT]
    for i in range(3 + p):
        ctrl[I[oact + i]] = u[i]
    ctrl[I[oact + 2]] += F[_u(I[O_FF] + kff)]
    return k


@cfunc(types.void(types.voidptr, types.voidptr), nopython=True, cache=True)
def _callback(m_ptr, d_ptr):
    tab = carray(ptr_of(_table_addr()), (MAX_SLOTS, _NTAB), np.int64)
    row = find_row(tab, addr_of(d_ptr))
    if row < 0:
        return                               # not ours: leave the controls alone
    F = carray(ptr_of(tab[row, S_F]), (tab[row, S_NF],), np.float64)
    I = carray(ptr_of(tab[row, S_I]), (tab[row, S_NI],), np.int64)
    sd = carray(ptr_of(tab[row, S_SD]), (tab[row, S_NSD],), np.float64)
    ctrl = carray(ptr_of(tab[row, S_CTRL]), (tab[row, S_NCTRL],), np.float64)
    qpos = carray(ptr_of(tab[row, S_QPOS]), (tab[row, S_NQ],), np.float64)
    qvel = carray(ptr_of(tab[row, S_QVEL]), (tab[row, S_NV],), np.float64)
    k = kernel(sd, qpos, qvel, ctrl, F, I)
    # every decim-th step: the history row [sensordata | ctrl | eta | qpos | qvel]
    decim, rows = tab[row, S_DECIM], tab[row, S_HROWS]
    if rows > 0 and k % decim == 0 and k // decim < rows:
        H = carray(ptr_of(tab[row, S_H]), (rows, tab[row, S_HCOLS]), np.float64)
        oeta = I[O_ETA]
        record_row(H, k // decim, sd, ctrl, F[oeta:oeta + I[I_NE]], qpos, qvel)


def pack(rt, *, ff, theta0, omega0, act_ids, sensor_idx, clock: int):
    """The float (F) and int (I) tables of a runtime: gains, state, scratch, per-step tables.

    Every offset lives in I (slots ``O_*`` for the float arrays of ``F_NAMES``, ``I_*`` for
    sizes, flags and index arrays), so the compiled code and the Python side read one layout.
    ``ff``, ``theta0``, ``omega0`` [N m, rad, rad/s] have one entry per physics step.
    Returns (F, I, offsets of the F arrays).
    """
    s = rt.sched
    if not (len(theta0) == len(omega0) == len(ff)):
        raise ValueError("theta0, omega0 and ff must have one entry per physics step")
    # The observer's matrices per grid point, P(t) and the closed matrix M^T = (A_EE + K_E C_E)^T
    # (slots "PE", "AEE"; transposed so _mv_acc runs over contiguous memory; P is symmetric),
    # are formed straight into F from the Riccati solution (GainSchedule.observer_tables);
    # every other matrix is copied row-major as given
    n_t = len(s.t)
    tables = {"PE": (n_t, rt.n_E, rt.n_E), "AEE": (n_t, rt.n_E, rt.n_E)}
    arrays = {
        "t": s.t, "KC": s.K_C_stack, "Kt": s.K_t_stack,
        "KD": s.K_D_stack, "KCb": s.K_C_bar, "PEb": s.P_bar, "AEEb": s.A_EE_bar.T - 0.5 * (s.C_E.T @ s.C_E) @ s.P_bar,
        "Ktb": s.K_t_bar,
        "Kr": s.K_r.reshape(-1), "BE": s.B_E, "CEh": -0.5 * s.C_E, "E3": rt.E3,
        "eta": np.zeros(rt.n_E), "yprev": np.zeros(rt.m), "uprev": np.zeros(rt.p),
        "state": np.array([0.0, 0.0, -1.0]),          # [has_prev, t_prev, first reset time]
        "ff": ff,
        "scal": np.array([rt.dt, rt.e1, rt.e2, s.t_switch[0], s.t_switch[1], s.t_switch[2]]),
        "work": np.zeros(work_size(rt.m, rt.p, rt.n_C, rt.n_E) + 2),
        "th0": theta0, "om0": omega0,
    }
    offs, pos = {}, 0
    for name in F_NAMES:
        offs[name] = pos
        pos += int(np.prod(tables[name])) if name in tables else np.size(arrays[name])
    F = np.empty(pos)
    for name in F_NAMES:
        if name not in tables:
            a = np.asarray(arrays[name], dtype=np.float64).reshape(-1)
            F[offs[name]:offs[name] + a.size] = a
    view = {k: F[offs[k]:offs[k] + int(np.prod(sh))].reshape(sh) for k, sh in tables.items()}
    s.observer_tables(view["PE"], view["AEE"])
    head = np.zeros(_IO + len(F_NAMES), dtype=np.int64)
    head[[I_NT, I_P, I_NC, I_NO, I_NF, I_NE, I_M, I_M2, I_K, I_NFF]] = [
        len(s.t), rt.p, rt.n_C, rt.n_O, rt.n_f, rt.n_E, rt.m, rt.m2, rt.n_est, len(ff)]
    head[[I_ACC, I_RIG, I_HOLD, I_FRESET]] = [int(rt.accommodation), int(rt.rigid), int(rt.hold_compensation),
                                              int(rt.disturbance_reset)]
    head[I_CLOCK] = int(clock)
    for i, name in enumerate(F_NAMES):
        head[_IO + i] = offs[name]
    # the nonzero column range of each row of -C_E^T / 2 (for _mv_acc_rows); an empty row: (m, 0)
    A = -0.5 * s.C_E.T
    ranges = np.tile(np.array([A.shape[1], 0], dtype=np.int64), (A.shape[0], 1))
    for i, row in enumerate(A):
        nz = np.flatnonzero(row)
        if len(nz):
            ranges[i] = nz[0], nz[-1] + 1
    tail = [rt.ipos, rt.irate, np.asarray(act_ids), np.asarray(sensor_idx), ranges.reshape(-1)]
    pos = len(head)
    for slot, arr in zip((I_OIP, I_OIR, I_OACT, I_OS, I_OCER), tail):
        head[slot] = pos
        pos += len(arr)
    I = np.concatenate([head] + [np.asarray(a, dtype=np.int64) for a in tail])
    return F, I, offs


class FastController:
    """A runtime's compensator as the compiled callback of one MjData (its own F, I tables).

    ``theta0``/``omega0`` [rad, rad/s] are the maneuver's commanded angle and rate at every
    physics step k dt (the length of ``ff``).  Same reporting API as the runtime.
    """

    def __init__(self, runtime, *, model, data, sensor_map, act_ids, ff, theta0, omega0):
        self.rt = runtime
        self.F, self.I, self.offs = pack(runtime, ff=ff, theta0=theta0, omega0=omega0, act_ids=act_ids,
                                         sensor_idx=sensor_map.index,
                                         clock=model.sensor("clock").adr[0])
        self.data = data
        self._slot = None
        self.reset()

    @property
    def n_record(self) -> int:
        """Columns of controller state recorded per sample (the observer state eta)."""
        return self.rt.n_E

    def reset(self):
        """Observer state to zero; no previous step; no recorded failure time."""
        o = self.offs
        self.F[o["eta"]:o["eta"] + self.rt.n_E] = 0.0
        self.F[o["state"]:o["state"] + 3] = [0.0, 0.0, -1.0]

    def install_pointer(self, history=None, decim: int = 1):
        """Serve this controller's MjData from the compiled callback; returns the ctypes callback.

        ``history`` (rows, nsensordata + nu + n_E + nq + nv) receives a row every ``decim`` steps.
        Call :meth:`release` when done (the driver does, in ``finally``).
        """
        d = self.data
        H = history if history is not None else np.zeros((0, 1))
        self._history = H                         # keep alive while installed
        self._slot = claim_row(_TABLE, d._address, [
            self.F.ctypes.data, self.F.size, self.I.ctypes.data, self.I.size,
            d.sensordata.ctypes.data, d.sensordata.size, d.ctrl.ctypes.data, d.ctrl.size,
            H.ctypes.data, H.shape[0], H.shape[1], decim, d.qpos.ctypes.data, d.qpos.size,
            d.qvel.ctypes.data, d.qvel.size])
        return _callback.ctypes

    def release(self) -> None:
        """Stop serving this MjData (its table row is freed)."""
        if self._slot is not None:
            _TABLE[self._slot, :] = 0
            self._slot = None

    @property
    def failure_time(self):
        """Start of the step in which MuJoCo first reset the state (None if it never did)."""
        t = self.F[self.offs["state"] + 2]
        return None if t < 0 else float(t)

    @property
    def eta(self):
        """(n_E,) observer state [z_C_hat; z_O_hat; f_E_hat] of eq. (31): a live view, not a copy."""
        o = self.offs["eta"]
        return self.F[o:o + self.rt.n_E]

    def estimates_from_history(self, rec: np.ndarray) -> dict:
        """``tip_est`` [m] and ``f_est`` per sample from the recorded eta columns (samples, n_E)."""
        return {"tip_est": rec[:, self.rt.ipos] @ self.rt.tip_w,
                "f_est": rec[:, self.rt.n_C + self.rt.n_O:]}

    def tip_estimate(self) -> float:
        """Tip deflection implied by the estimated modes [m]."""
        return float(self.rt.tip_w @ self.eta[self.rt.ipos])

    def f_estimate(self) -> np.ndarray:
        """The disturbance estimate f_E_hat  (n_W/2,) [kg^1/2 m/s^2], a copy."""
        return self.eta[self.rt.n_C + self.rt.n_O:].copy()
