"""Compiled twin of :meth:`mjslew.controller.Runtime.step` as a native MuJoCo control callback.

A plain Python ``mjcb_control`` costs tens of microseconds of interpreter time per physics
step, several times the physics of the 16-link plant. Here the same arithmetic runs as a
numba ``cfunc(void(mjModel*, mjData*))`` handed to ``mujoco.set_mjcb_control`` as a ctypes
function pointer.

How it finds its data: every array it needs (sensor data, controls, gain schedule, observer
state, feedforward) is registered by address in a module-level table whose own address is
a compile-time constant, so the function is compiled once per process and re-pointed per
run. Time comes from the model's ``clock`` sensor. Only one compiled controller can be
active at a time (MuJoCo's callback is process-global anyway).

The Python path stays the reference: ``tests/test_closedloop.py`` checks that both give the
same trajectory to round-off.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FastController", "available"]

try:  # numba is a runtime dependency, but keep the package importable without it
    from numba import carray, cfunc, njit, types
    from numba.core import cgutils
    from numba.extending import intrinsic
    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False


def available() -> bool:
    return _HAVE_NUMBA


# table slots: [F addr, F len, I addr, I len, sensordata addr, len, ctrl addr, len,
#               history addr, rows, cols, decim, qpos addr, nq]
_NTAB = 14
_TABLE = np.zeros(_NTAB, dtype=np.int64)
_TABLE_ADDR = int(_TABLE.ctypes.data)
_COMPILED = {}

# integer header of I (offsets of float arrays inside F follow at _IO)
(I_NT, I_P, I_NC, I_NO, I_NF, I_NE, I_M, I_M2, I_K, I_NFF, I_ACC, I_RIG, I_HOLD, I_CLOCK,
 I_CM0, I_CM1, I_CMV0, I_CMV1, I_HTH, I_HTHR, I_OSA, I_OSR, I_OIP, I_OIR, I_OACT, I_FRESET) = range(26)
_IO = 26
F_NAMES = ("t", "KC", "KE", "AEE", "Kt", "KD", "KCb", "KEb", "AEEb", "Ktb", "Kr", "BE", "CE", "E3",
           "eta", "yprev", "uprev", "state", "ff", "scal", "work")
FO = {n: _IO + i for i, n in enumerate(F_NAMES)}


if _HAVE_NUMBA:
    @intrinsic
    def _ptr(typingctx, addr):
        sig = types.voidptr(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], cgutils.voidptr_t)
        return sig, codegen

    @njit(cache=True)
    def _lerp_into(out, F, base, k, w, n, use_bar, bar):
        if use_bar:
            for i in range(n):
                out[i] = F[bar + i]
        else:
            a, b = base + k * n, base + (k + 1) * n
            for i in range(n):
                out[i] = (1.0 - w) * F[a + i] + w * F[b + i]

    @njit(cache=True)
    def _gains(F, I, t, KC, KE, AEE, Kt):
        """Fill KC, KE, AEE, Kt at t; return the half-interval index (or -1 outside the maneuver)."""
        sc = I[_IO + 19]
        t0, t1, tf = F[sc + 4], F[sc + 5], F[sc + 6]
        nt = I[I_NT]
        p, nC, nE, m = I[I_P], I[I_NC], I[I_NE], I[I_M]
        inside = t0 <= t < tf
        k, w = 0, 0.0
        if inside:
            ot = I[_IO + 0]
            lo, hi = 0, nt                       # searchsorted(t_grid, t, side="right") - 1
            while lo < hi:
                mid = (lo + hi) // 2
                if F[ot + mid] <= t:
                    lo = mid + 1
                else:
                    hi = mid
            k = lo - 1
            if k < 0:
                k = 0
            if k > nt - 2:
                k = nt - 2
            w = (t - F[ot + k]) / (F[ot + k + 1] - F[ot + k])
            w = min(max(w, 0.0), 1.0)
        _lerp_into(KC, F, I[_IO + 1], k, w, p * nC, not inside, I[_IO + 6])
        _lerp_into(KE, F, I[_IO + 2], k, w, nE * m, not inside, I[_IO + 7])
        _lerp_into(AEE, F, I[_IO + 3], k, w, nE * nE, not inside, I[_IO + 8])
        _lerp_into(Kt, F, I[_IO + 4], k, w, 8, not inside, I[_IO + 9])
        if not inside:
            return -1
        return 0 if t < t1 else 1

    @njit(cache=True)
    def _deriv(F, I, AEE, KE, eta, b, y, out, ce):
        """out = (A_EE + K_E C_E) eta + b - K_E y, as A_EE eta + K_E (C_E eta - y) + b."""
        nE, m = I[I_NE], I[I_M]
        oce = I[_IO + 12]
        for r in range(m):
            acc = -y[r]
            for j in range(nE):
                acc += F[oce + r * nE + j] * eta[j]
            ce[r] = acc
        for i in range(nE):
            acc = b[i]
            for j in range(nE):
                acc += AEE[i * nE + j] * eta[j]
            for r in range(m):
                acc += KE[i * m + r] * ce[r]
            out[i] = acc

    @njit(cache=True)
    def record(sd, ctrl, qpos, F, I, H, decim):
        """Every decim-th step (by the clock sensor), store [sensordata | ctrl | eta | qpos] in H."""
        dt = F[I[_IO + 19]]
        k = int(np.floor(sd[I[I_CLOCK]] / dt + 0.5))
        if k % decim != 0:
            return
        row = k // decim
        if row >= H.shape[0]:
            return
        c = 0
        for i in range(sd.shape[0]):
            H[row, c] = sd[i]
            c += 1
        for i in range(ctrl.shape[0]):
            H[row, c] = ctrl[i]
            c += 1
        oeta = I[_IO + 14]
        for i in range(I[I_NE]):
            H[row, c] = F[oeta + i]
            c += 1
        for i in range(qpos.shape[0]):
            H[row, c] = qpos[i]
            c += 1

    @njit(cache=True)
    def kernel(sd, ctrl, F, I):
        p, nC, nO, nf, nE, m, m2, kk = I[I_P], I[I_NC], I[I_NO], I[I_NF], I[I_NE], I[I_M], I[I_M2], I[I_K]
        sc = I[_IO + 19]
        dt, e1, e2, c, t0, t1, tf, sgn = (F[sc + 0], F[sc + 1], F[sc + 2], F[sc + 3], F[sc + 4],
                                          F[sc + 5], F[sc + 6], F[sc + 7])
        t = sd[I[I_CLOCK]]
        ost0 = I[_IO + 17]
        if F[ost0] > 0.5 and t < F[ost0 + 1] - 0.5 * dt and F[ost0 + 2] < 0.0:
            # MuJoCo reset the state (bad acceleration in the step that started at t_prev)
            F[ost0 + 2] = F[ost0 + 1]
        # commanded motion, eq. (10)
        D = tf - t0
        tau = min(max(t - t0, 0.0), D)
        h = 0.5 * D
        if tau < h:
            th0 = 0.5 * c * tau * tau
        else:
            th0 = 0.5 * c * h * h + c * h * (tau - h) - 0.5 * c * (tau - h) * (tau - h)
        th0 *= sgn
        if t < t0 or t >= tf:
            W = 0.0
        elif t < t1:
            W = sgn * c * (t - t0)
        else:
            W = -sgn * c * (t - tf)
        # measurements, as mjslew.simulate.mujoco.measurement
        cs, sn = np.cos(th0), np.sin(th0)
        px, py = sd[I[I_CM0]], sd[I[I_CM1]]
        vx, vy = sd[I[I_CMV0]], sd[I[I_CMV1]]
        dx, dy = cs * px + sn * py, -sn * px + cs * py
        ddx, ddy = cs * vx + sn * vy + W * dy, -sn * vx + cs * vy - W * dx
        dth = sd[I[I_HTH]] - th0
        dthr = sd[I[I_HTHR]] - W
        wk = I[_IO + 20]
        ym = F[wk: wk + m]
        osa, osr = I[I_OSA], I[I_OSR]
        for j in range(m2):
            ym[j] = (sd[I[osa + j]] - th0) - dth
            ym[m2 + j] = (sd[I[osr + j]] - W) - dthr
        # scratch
        base = wk + m
        KC = F[base: base + p * nC]; base += p * nC
        KE = F[base: base + nE * m]; base += nE * m
        AEE = F[base: base + nE * nE]; base += nE * nE
        Kt = F[base: base + 8]; base += 8
        b = F[base: base + nE]; base += nE
        g0 = F[base: base + nE]; base += nE
        g1 = F[base: base + nE]; base += nE
        pred = F[base: base + nE]; base += nE
        ue = F[base: base + p]; base += p
        ce = F[base: base + m]; base += m
        KEp = F[base: base + nE * m]; base += nE * m          # gains at the previous step
        AEEp = F[base: base + nE * nE]; base += nE * nE
        oeta, oyp, oup, ost = I[_IO + 14], I[_IO + 15], I[_IO + 16], I[_IO + 17]
        eta = F[oeta: oeta + nE]
        yprev = F[oyp: oyp + m]
        uprev = F[oup: oup + p]
        obe = I[_IO + 11]
        has_prev = F[ost] > 0.5
        # observer, eq. (31): Heun from the previous step with y at both ends
        if has_prev:
            tprev = F[ost + 1]
            hh = t - tprev
            for i in range(nE):
                acc = 0.0
                for j in range(p):
                    acc += F[obe + i * p + j] * uprev[j]
                b[i] = acc
            _deriv(F, I, AEEp, KEp, eta, b, yprev, g0, ce)
            for i in range(nE):
                pred[i] = eta[i] + hh * g0[i]
            half = _gains(F, I, t, KC, KE, AEE, Kt)
            _deriv(F, I, AEE, KE, pred, b, ym, g1, ce)
            for i in range(nE):
                eta[i] = eta[i] + 0.5 * hh * (g0[i] + g1[i])
            if I[I_FRESET]:
                if tprev < t1 <= t:
                    for i in range(nC + nO, nE):
                        eta[i] = -eta[i]
                if tprev < tf <= t:
                    for i in range(nC + nO, nE):
                        eta[i] = 0.0
        else:
            half = _gains(F, I, t, KC, KE, AEE, Kt)
        # hold compensation: project the estimate to the step midpoint (into pred)
        for i in range(nE):
            pred[i] = eta[i]
        if I[I_HOLD] and has_prev:
            _deriv(F, I, AEE, KE, eta, b, ym, g0, ce)
            for i in range(nE):
                pred[i] = eta[i] + 0.5 * dt * g0[i]
        # control, eq. (40)
        okd = I[_IO + 5]
        sum_ue = 0.0
        for i in range(p):
            acc = 0.0
            for j in range(nC):
                acc += KC[i * nC + j] * pred[j]
            if I[I_ACC] and half >= 0:
                for j in range(nf):
                    acc += F[okd + half * p * nf + i * nf + j] * pred[nC + nO + j]
            ue[i] = acc
            sum_ue += acc
        oact = I[I_OACT]
        T1, T2 = 0.0, 0.0
        if I[I_RIG]:
            x0, x1, x2, x3 = dx / e1, dy / e1, ddx / e1, ddy / e1
            T1 = Kt[0] * x0 + Kt[1] * x1 + Kt[2] * x2 + Kt[3] * x3
            T2 = Kt[4] * x0 + Kt[5] * x1 + Kt[6] * x2 + Kt[7] * x3
            oe3, oip, oir = I[_IO + 13], I[I_OIP], I[I_OIR]
            s1, s2 = 0.0, 0.0
            for j in range(kk):
                s1 += F[oe3 + j] * pred[I[oip + j]]
                s2 += F[oe3 + j] * pred[I[oir + j]]
            v3, v3d = (dth - s1) / e2, (dthr - s2) / e2
            okr = I[_IO + 10]
            Tr = F[okr] * v3 + F[okr + 1] * v3d
            T3 = Tr - sum_ue
        else:
            T3 = -sum_ue
        off = I[_IO + 18]
        kff = int(np.floor(t / dt + 0.5))
        if kff > I[I_NFF] - 1:
            kff = I[I_NFF] - 1
        ctrl[I[oact + 0]] = T1
        ctrl[I[oact + 1]] = T2
        ctrl[I[oact + 2]] = T3 + F[off + kff]
        for i in range(p):
            ctrl[I[oact + 3 + i]] = ue[i]
        # remember (t, y_m, u_e) for the next step
        for r in range(m):
            yprev[r] = ym[r]
        for i in range(p):
            uprev[i] = ue[i]
        for i in range(nE * m):
            KEp[i] = KE[i]
        for i in range(nE * nE):
            AEEp[i] = AEE[i]
        F[ost] = 1.0
        F[ost + 1] = t

    @cfunc(types.void(types.voidptr, types.voidptr), nopython=True)
    def _callback(m_ptr, d_ptr):
        tab = carray(_ptr(_TABLE_ADDR), (_NTAB,), np.int64)
        F = carray(_ptr(tab[0]), (tab[1],), np.float64)
        I = carray(_ptr(tab[2]), (tab[3],), np.int64)
        sd = carray(_ptr(tab[4]), (tab[5],), np.float64)
        ctrl = carray(_ptr(tab[6]), (tab[7],), np.float64)
        kernel(sd, ctrl, F, I)
        if tab[9] > 0:
            H = carray(_ptr(tab[8]), (tab[9], tab[10]), np.float64)
            qpos = carray(_ptr(tab[12]), (tab[13],), np.float64)
            record(sd, ctrl, qpos, F, I, H, tab[11])


class FastController:
    """Packs a :class:`mjslew.controller.Runtime`'s data for the compiled callback.

    Same reporting API as the runtime (``reset``, ``tip_estimate``, ``f_estimate``).
    """

    def __init__(self, runtime, *, model, data, sensor_map, act_ids, ff):
        if not _HAVE_NUMBA:  # pragma: no cover
            raise RuntimeError("numba is not installed: use the Python callback")
        rt = runtime
        s = rt.sched
        self.rt = rt
        arrays = {
            "t": s.t, "KC": s.K_C_stack, "KE": s.K_E_stack, "AEE": s.A_EE_stack, "Kt": s.K_t_stack,
            "KD": s.K_D_stack, "KCb": s.K_C_bar, "KEb": s.K_E_bar, "AEEb": s.A_EE_bar, "Ktb": s.K_t_bar,
            "Kr": s.K_r.reshape(-1), "BE": s.B_E, "CE": s.C_E, "E3": rt.E3,
            "eta": np.zeros(rt.n_E), "yprev": np.zeros(rt.m), "uprev": np.zeros(rt.p),
            "state": np.array([0.0, 0.0, -1.0]),          # [has_prev, t_prev, first reset time]
            "ff": ff,
            "scal": np.array([rt.dt, rt.e1, rt.e2, rt.design.maneuver.c, rt.design.maneuver.t0,
                              rt.design.maneuver.t1, rt.design.maneuver.tf, rt.design.maneuver.sign]),
            "work": np.zeros(2 * rt.m + rt.p * rt.n_C + 2 * rt.n_E * rt.m + 2 * rt.n_E * rt.n_E + 8
                             + 4 * rt.n_E + rt.p),
        }
        offs, chunks, pos = {}, [], 0
        for name in F_NAMES:
            a = np.ascontiguousarray(arrays[name], dtype=np.float64).reshape(-1)
            offs[name] = pos
            chunks.append(a)
            pos += a.size
        self.F = np.concatenate(chunks)
        self.offs = offs
        sm = sensor_map
        head = np.zeros(_IO + len(F_NAMES), dtype=np.int64)
        head[[I_NT, I_P, I_NC, I_NO, I_NF, I_NE, I_M, I_M2, I_K, I_NFF]] = [
            len(s.t), rt.p, rt.n_C, rt.n_O, rt.n_f, rt.n_E, rt.m, rt.m2, rt.n_est, len(ff)]
        head[[I_ACC, I_RIG, I_HOLD, I_FRESET]] = [int(rt.accommodation), int(rt.rigid), int(rt.hold_compensation),
                                                  int(rt.disturbance_reset)]
        head[I_CLOCK] = int(model.sensor("clock").adr[0])
        head[[I_CM0, I_CM1, I_CMV0, I_CMV1, I_HTH, I_HTHR]] = [sm.cm[0], sm.cm[1], sm.cm_vel[0], sm.cm_vel[1],
                                                               sm.hub[2], sm.hub_rate[2]]
        for i, name in enumerate(F_NAMES):
            head[_IO + i] = offs[name]
        tail = [sm.sen_ang, sm.sen_rate, rt.ipos, rt.irate, np.asarray(act_ids)]
        pos = len(head)
        for slot, arr in zip((I_OSA, I_OSR, I_OIP, I_OIR, I_OACT), tail):
            head[slot] = pos
            pos += len(arr)
        self.I = np.concatenate([head] + [np.asarray(a, dtype=np.int64) for a in tail])
        self.data = data
        self.reset()

    def reset(self):
        o = self.offs
        self.F[o["eta"]:o["eta"] + self.rt.n_E] = 0.0
        self.F[o["state"]:o["state"] + 3] = [0.0, 0.0, -1.0]

    def install_pointer(self, history=None, decim: int = 1):
        """Point the compiled callback at this controller's arrays; returns the ctypes callback.

        ``history`` (rows, nsensordata + nu + n_E + nq) receives a row every ``decim`` steps.
        """
        d = self.data
        H = history if history is not None else np.zeros((0, 1))
        self._history = H                         # keep alive while installed
        _TABLE[:] = [self.F.ctypes.data, self.F.size, self.I.ctypes.data, self.I.size,
                     d.sensordata.ctypes.data, d.sensordata.size, d.ctrl.ctypes.data, d.ctrl.size,
                     H.ctypes.data, H.shape[0], H.shape[1], decim, d.qpos.ctypes.data, d.qpos.size]
        return _callback.ctypes

    @property
    def failure_time(self):
        """Start of the step in which MuJoCo first reset the state (None if it never did)."""
        t = self.F[self.offs["state"] + 2]
        return None if t < 0 else float(t)

    @property
    def eta(self):
        o = self.offs["eta"]
        return self.F[o:o + self.rt.n_E]

    def tip_estimate(self) -> float:
        return float(self.rt.tip_w @ self.eta[self.rt.ipos])

    def f_estimate(self) -> np.ndarray:
        return self.eta[self.rt.n_C + self.rt.n_O:].copy()
