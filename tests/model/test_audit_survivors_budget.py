"""Survivors of the issue-18 blind mutation audit: the cost estimates made before a run.

Truth: the linear program the time-optimal design actually solves (its constraint rows,
counted from :func:`mjslew.maneuvers.timeoptimal._cells`), and the simulated time of a run,
t_f + post_s, counted by hand.
"""
import math

import pytest

from mjslew import budget, scenario
from mjslew.errors import ResourceError
from mjslew.maneuvers import timeoptimal


def test_robust_design_estimate_scales_with_the_rows_of_its_linear_program():
    # audit B2: the robust design has 2 more conditions per mode (the d/d omega residual);
    # the estimate's row count must be the LP's, so robust / plain = (rows_r / rows_p)^exp
    s_p = scenario.load("paper", ["maneuver.kind=time-optimal", "maneuver.shaper_modes=[1, 2]"])
    s_r = scenario.load("paper", ["maneuver.kind=time-optimal-robust", "maneuver.shaper_modes=[1, 2]"])
    omegas, zeta = (1.0, 4.0), 0.0
    rows_p = len(timeoptimal._cells(5.0, 50, omegas, zeta, False)[0])
    rows_r = len(timeoptimal._cells(5.0, 50, omegas, zeta, True)[0])
    assert (rows_p, rows_r) == (5, 9)                     # 1 rate row + 2 (4 robust) per mode
    ratio = budget.maneuver_design_s(s_r) / budget.maneuver_design_s(s_p)
    assert ratio == pytest.approx((rows_r / rows_p) ** budget.TO_DESIGN_EXPONENT, rel=1e-12)


def test_run_estimate_counts_the_post_maneuver_time():
    # audit B3: a run simulates t_f + post_s; a huge post_s is refused before any work
    s = scenario.load("paper", ["maneuver.post_s=30"])
    dt = 1e-3
    est = budget.estimate_run(s, dt, ("linear", "mujoco"), n_dofs=20, n_sensor_data=10, n_controls=5)
    assert est.duration == pytest.approx(s.maneuver.duration + 30.0, rel=1e-12)
    assert est.steps == math.ceil((s.maneuver.duration + 30.0) / dt)
    s = scenario.load("paper", ["maneuver.post_s=1e6"])
    est = budget.estimate_run(s, dt, ("linear", "mujoco"), n_dofs=20, n_sensor_data=10, n_controls=5)
    with pytest.raises(ResourceError, match="maneuver.post_s"):
        budget.check_run(s, est)
