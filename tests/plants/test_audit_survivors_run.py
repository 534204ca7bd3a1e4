"""Survivors of the issue-18 blind mutation audit: a diverging linear flight and what it keeps.

Truth: the documented rule (a linear tip beyond 2 L, which no inextensible beam reaches, is a
divergence) checked sample by sample on the kept trajectory, and the failure time against the
sample grid.
"""
import numpy as np

from mjslew import scenario
from mjslew.run import run


def test_a_diverged_linear_flight_keeps_exactly_the_samples_before_the_failure():
    # audit U2/U3: beam.EI = 5 drives the open-loop linear tip past 2 L (issue 18: 61 ft on a
    # 24 ft beam); the partial trajectory ends at the last sample inside 2 L, the failure is
    # at the next sample, and the diverged plant is not among the finished ones
    s = scenario.load("paper", ["beam.EI=5", "maneuver.post_s=0"])
    L = s.beam.length
    res = run(s, ("linear",), failures="record")
    assert "linear" not in res.trajectories and "linear" in res.failures
    err, part = res.failures["linear"], res.partial["linear"]
    assert np.all(np.abs(part.tip) <= 2.0 * L)
    assert np.max(np.abs(part.tip)) > 1.5 * L                      # it was on its way out
    dt = float(part.t[1] - part.t[0])
    assert abs(err.t - (float(part.t[-1]) + dt)) < 1e-9            # the failing sample is the next one
    assert res.summary["failures"]["linear"]["t_s"] == err.t
