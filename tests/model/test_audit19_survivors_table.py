"""Issue-19 audit survivor T1: a ``maneuver.kind = "table"`` slew with ``interpolation = "linear"``.

Truth: the rows themselves.  Omega0' is their linear interpolation (``np.interp``); Omega0 its
integral by the trapezoid rule on a grid holding every row (exact for a piecewise-linear
integrand) and theta0 the integral of that piecewise-quadratic rate by Simpson's rule on each
grid interval (exact for a quadratic) - a route that shares nothing with the table's closed
forms.
"""
import numpy as np
import pytest

from mjslew.maneuvers.table import read_table, write_table


def test_linear_table_angle_and_rate_are_the_integrals_of_its_rows(tmp_path):
    times = [0.0, 0.7, 1.9, 2.4, 3.6, 4.0]
    accels = [0.0, 0.8, -0.3, -0.9, 0.25, 0.0]
    # choose the 4th accel so the table ends at rest: int = sum h (a_i + a_{i+1}) / 2 = 0
    h = np.diff(times)
    a = np.array(accels)
    rest = -np.sum(h * (a[:-1] + a[1:]) / 2)
    a[4] += 2 * rest / (h[3] + h[4])
    p = tmp_path / "lin.csv"
    write_table(p, times, a)
    tab = read_table(str(p), "linear")
    # the grid: 400 intervals per row interval, rows included
    t = np.unique(np.concatenate([np.linspace(t0, t1, 401) for t0, t1 in zip(times[:-1], times[1:])]))
    mid = 0.5 * (t[1:] + t[:-1])
    acc = np.interp(t, times, a)
    acc_mid = np.interp(mid, times, a)
    dt = np.diff(t)
    rate = np.concatenate([[0.0], np.cumsum(dt * (acc[:-1] + acc[1:]) / 2)])
    rate_mid = rate[:-1] + 0.5 * dt * (acc[:-1] + acc_mid) / 2
    ang = np.concatenate([[0.0], np.cumsum(dt / 6 * (rate[:-1] + 4 * rate_mid + rate[1:]))])
    assert abs(rate[-1]) < 1e-12                       # rest-to-rest by construction
    # round-off of cumulative sums over 2000 intervals: 1e-12 of the peaks
    assert np.allclose(tab.accel(t[:-1]), acc[:-1], rtol=0, atol=1e-12)
    assert np.allclose(tab.rate(t[:-1]), rate[:-1], rtol=0, atol=1e-12 * np.max(np.abs(rate)))
    assert np.allclose(tab.angle(t), ang, rtol=0, atol=1e-12 * np.max(np.abs(ang)))
    assert tab.theta_f == pytest.approx(ang[-1], rel=1e-12)
    for ti in (0.35, 1.0, 2.0, 3.0, 3.9):               # scalars() as rate/accel
        w, dw = tab.scalars(ti)
        assert w == pytest.approx(float(tab.rate(ti)), rel=1e-13) and dw == pytest.approx(float(tab.accel(ti)), rel=1e-13)
