"""Survivors of the issue-18 blind mutation audit: the maneuver table and the user-maneuver checks.

Truth: integrals of piecewise-linear Omega0' done here independently (dense trapezoid
quadrature of ``np.interp``), a table's end rate added up by hand, and a bang-bang whose jump
is known to be missing from its switch times.
"""
import math

import numpy as np
import pytest

from mjslew.errors import ScenarioError, UserCodeError
from mjslew.maneuvers import table as tablemod
from mjslew.maneuvers.user import check


def _cumtrapz(f, t):
    return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])


def test_linear_table_angle_is_the_double_integral_of_its_accel(tmp_path):
    # audit T1: theta0 of a linearly interpolated table (the s h^3 / 6 term)
    times, accels = [0.0, 1.0, 2.5, 3.0, 4.0], [0.0, 1.2, -0.4, -1.0, 0.0]
    # rest at the end: the trapezoids of Omega0' sum to zero
    w_end = sum(0.5 * (accels[i] + accels[i + 1]) * (times[i + 1] - times[i]) for i in range(4))
    accels[-2] -= 2 * w_end / ((times[-1] - times[-2]) + (times[-2] - times[-3]))
    p = tmp_path / "lin.csv"
    tablemod.write_table(p, times, accels)
    tab = tablemod.read_table(str(p), "linear")
    t = np.linspace(0.0, 4.0, 400_001)
    a = np.interp(t, times, accels)
    w = _cumtrapz(a, t)
    th = _cumtrapz(w, t)
    # trapezoid error of a piecewise cubic on h = 1e-5 s: ~1e-10 rad; 1e-8 leaves margin, the
    # mutant's error (s h^3 / 6 -> / 3) is ~1e-2 rad
    tol = 1e-8
    assert abs(tab.theta_f - th[-1]) < tol
    probe = np.array([0.3, 1.0, 1.7, 2.9, 3.5])
    idx = np.rint(probe / 1e-5).astype(int)
    assert np.max(np.abs(tab.angle(probe) - th[idx])) < tol
    assert np.max(np.abs(tab.rate(probe) - w[idx])) < tol


@pytest.mark.parametrize("end_fraction, ok", [(1e-2, False), (1e-4, False), (1e-8, True)])
def test_table_that_does_not_stop_is_refused_at_the_documented_tolerance(tmp_path, end_fraction, ok):
    # audit T4: the rest rule is |Omega0(t_n)| <= 1e-6 x peak (the documented REST_RTOL), a
    # fixed number here, not the module's constant: a table left at 1 % of its peak rate moves on
    d = end_fraction                     # accel 1 for 1 s (peak rate 1 rad/s), then -(1 - d) for 1 s
    p = tmp_path / "t.csv"
    p.write_text(f"t,accel\n0,1\n1,{-(1 - d)!r}\n2,0\n")
    end_rate = 1.0 - (1.0 - d)           # by hand [rad/s]
    assert math.isclose(end_rate, d, rel_tol=1e-6)
    if ok:
        tablemod.read_table(str(p))
    else:
        with pytest.raises(ScenarioError, match="not at rest"):
            tablemod.read_table(str(p))


class _Asymmetric:
    """Bang-bang c on [0, t1), -c/2 on [t1, tf) with t1 = tf / 3 - a jump at t1 that the
    maneuver does NOT list in switch_times (only t0 and tf)."""

    piecewise_constant_accel = False

    def __init__(self, c=0.01, tf=6.0, listed=False):
        self.c, self.tf, self.t0 = c, tf, 0.0
        self.t1 = tf / 3.0
        self.duration = tf
        self.theta_f = 0.5 * c * self.t1 ** 2 + c * self.t1 * (tf - self.t1) - 0.25 * c * (tf - self.t1) ** 2
        self.switch_times = (0.0, self.t1, tf) if listed else (0.0, tf)

    def accel(self, t):
        t = np.asarray(t, dtype=float)
        return np.where((t >= 0) & (t < self.t1), self.c, np.where((t >= self.t1) & (t < self.tf), -0.5 * self.c, 0.0))

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        up = self.c * np.clip(t, 0, self.t1)
        down = -0.5 * self.c * np.clip(t - self.t1, 0, self.tf - self.t1)
        return np.where((t >= 0) & (t < self.tf), up + down, 0.0)

    def angle(self, t):
        t = np.asarray(t, dtype=float)
        a = np.clip(t, 0, self.t1)
        b = np.clip(t - self.t1, 0, self.tf - self.t1)
        th = 0.5 * self.c * a ** 2 + self.c * self.t1 * b - 0.25 * self.c * b ** 2
        return np.where(t >= self.tf, self.theta_f, np.where(t < 0, 0.0, th))

    def scalars(self, t):
        return float(self.rate(np.array([t]))[0]), float(self.accel(np.array([t]))[0])


def test_a_jump_missing_from_switch_times_is_refused():
    # audit M1: the module promises that a jump of Omega0' that is not a switch time is caught
    # (off by ~(jump / c) / SAMPLES ~ 1e-4 of the peak here, the tolerance is 1e-5)
    check(_Asymmetric(listed=True), owner="Asym")          # the same slew, honest: accepted
    with pytest.raises(UserCodeError, match="not the integral"):
        check(_Asymmetric(listed=False), owner="Asym")


class _BangBang:
    """Piecewise-constant Omega0' = c on [0, t1), -c on [t1, tf) starting at rate w0 [rad/s]
    (t1 chosen so that Omega0(tf) = 0); exact integrals written out by hand."""

    piecewise_constant_accel = False

    def __init__(self, c=0.01, tf=6.0, w0=0.0):
        self.c, self.tf, self.t0, self.w0 = c, tf, 0.0, w0
        self.t1 = 0.5 * (tf - w0 / c)
        self.duration = tf
        self.switch_times = (0.0, self.t1, tf)
        self.theta_f = float(self._th(np.array([tf]))[0])

    def _th(self, t):
        a, b = np.minimum(t, self.t1), np.maximum(t - self.t1, 0.0)
        return self.w0 * a + 0.5 * self.c * a ** 2 + (self.w0 + self.c * self.t1) * b - 0.5 * self.c * b ** 2

    def accel(self, t):
        t = np.asarray(t, dtype=float)
        return np.where((t >= 0) & (t < self.t1), self.c, np.where((t >= self.t1) & (t < self.tf), -self.c, 0.0))

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        w = self.w0 + self.c * np.minimum(t, self.t1) - self.c * np.maximum(t - self.t1, 0.0)
        return np.where((t >= 0) & (t < self.tf), w, 0.0)

    def angle(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(t < 0, 0.0, np.where(t >= self.tf, self.theta_f, self._th(np.clip(t, 0, self.tf))))

    def scalars(self, t):
        return float(self.rate(np.array([t]))[0]), float(self.accel(np.array([t]))[0])


def test_a_slew_that_starts_moving_is_not_rest_to_rest():
    # audit M2: Omega0(t0) = 1 % of the peak (a rate jump from 0 at t0 that the integral checks
    # cannot see, they start from rate(t0)); the module's rule: rest at t0 to 1e-6 of the peak
    check(_BangBang(), owner="BB")                          # from rest: accepted
    with pytest.raises(UserCodeError, match=r"at t0: not at rest"):
        check(_BangBang(w0=0.01 * 0.01 * 3.0), owner="BB")   # c t1 ~ 0.03 rad/s peak; w0 = 1 % of it


class _LeftContinuous(_Asymmetric):
    """scalars() takes the left limit at the switch time t1 = tf / 3 (Omega0' = +c there, not
    -c / 2); t1 is off the check's uniform grid, so only a probe AT the switch time sees it."""

    def scalars(self, t):
        w = float(self.rate(np.array([t]))[0])
        a = self.c if 0 <= t <= self.t1 else (-0.5 * self.c if t < self.tf else 0.0)
        return w, a


def test_scalars_left_continuous_at_a_switch_time_is_refused():
    # audit M3: scalars() must equal accel() AT the switch times (right-continuous), where the
    # linear plant's split RK4 step evaluates it; this one differs only at t = t1 exactly
    m = _LeftContinuous(listed=True)
    assert m.scalars(m.t1)[1] == m.c and float(m.accel(np.array([m.t1]))[0]) == -0.5 * m.c
    with pytest.raises(UserCodeError, match="scalars"):
        check(m, owner="LC")
