"""Issue-19 audit survivors U1/U2: the user-maneuver check (:func:`mjslew.maneuvers.user.check`).

Truth: the issue's definition of a flyable user slew - rest to rest (Omega0 = 0 at t0 and at
tf) with switch times ascending from t0 to tf.  Each maneuver below is exact in every other
respect (rate the integral of accel, angle of rate, zero outside the slew), so only the rule
under test can refuse it; the unbroken twin passes.
"""
import math

import numpy as np
import pytest

from mjslew.errors import UserCodeError
from mjslew.maneuvers.user import check


class _BangBang:
    """theta_f = c tf^2 / 4: +c on [0, tf/2), -c on [tf/2, tf), at rest outside (closed forms)."""
    piecewise_constant_accel = False

    def __init__(self, c=0.2, tf=4.0, switch_times=None):
        self.c, self.t0, self.tf, self.duration = c, 0.0, tf, tf
        self.theta_f = c * tf * tf / 4
        self.switch_times = (0.0, tf / 2, tf) if switch_times is None else switch_times

    def accel(self, t):
        t = np.asarray(t, dtype=float)
        return np.where((t >= 0) & (t < self.tf / 2), self.c, np.where((t >= self.tf / 2) & (t < self.tf), -self.c, 0.0))

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        h = self.tf / 2
        return np.where((t >= 0) & (t < h), self.c * t, np.where((t >= h) & (t < self.tf), self.c * (self.tf - t), 0.0))

    def angle(self, t):
        t = np.asarray(t, dtype=float)
        h, c = self.tf / 2, self.c
        up = 0.5 * c * t * t
        down = self.theta_f - 0.5 * c * (self.tf - t) ** 2
        return np.where(t < 0, 0.0, np.where(t < h, up, np.where(t < self.tf, down, self.theta_f)))

    def scalars(self, t):
        return float(self.rate(t)), float(self.accel(t))


class _NeverStops:
    """Constant acceleration c over [0, tf): the rate is c tf just before tf (not at rest);
    rate, angle and the outside values are otherwise exact."""
    piecewise_constant_accel = True

    def __init__(self, c=0.2, tf=4.0):
        self.c, self.t0, self.tf, self.duration = c, 0.0, tf, tf
        self.theta_f = 0.5 * c * tf * tf
        self.switch_times = (0.0, tf)

    def _on(self, t):
        return (t >= 0) & (t < self.tf)

    def accel(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(self._on(t), self.c, 0.0)

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(self._on(t), self.c * t, 0.0)

    def angle(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(t < 0, 0.0, np.where(t < self.tf, 0.5 * self.c * t * t, self.theta_f))

    def scalars(self, t):
        return float(self.rate(t)), float(self.accel(t))


def test_the_unbroken_bang_bang_passes():
    out = check(_BangBang(), owner="_BangBang")
    assert out.switch_times == (0.0, 2.0, 4.0) and out.theta_f == pytest.approx(0.8, rel=1e-15)


def test_a_slew_that_does_not_stop_at_tf_is_refused():
    m = _NeverStops()
    assert math.isclose(float(m.rate(m.tf - 1e-6)), m.c * m.tf, rel_tol=1e-6)     # moving at tf-
    with pytest.raises(UserCodeError, match="just before tf"):
        check(m, owner="_NeverStops")


def test_switch_times_that_do_not_end_at_tf_are_refused():
    with pytest.raises(UserCodeError, match="switch_times"):
        check(_BangBang(switch_times=(0.0, 2.0)), owner="_BangBang")
