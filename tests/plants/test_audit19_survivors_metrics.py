"""Issue-19 audit survivors: the per-appendage tip numbers of a vehicle run (:func:`mjslew.plants.tip_metrics`).

Truth: closed forms of tip histories given in full - the rms of a sinusoid over whole periods
after t_f is A / sqrt(2); a linear tip that is the MuJoCo tip times (1 + k) has NRMSE k
relative to the MuJoCo tip (the reference the docstring names).
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.plants import tip_metrics


def test_tip_metrics_closed_forms_after_tf_and_relative_to_mujoco():
    s = scenario.load("two-arrays")
    tf = maneuvers.from_scenario(s).tf
    f = 2.0                                    # Hz; 4 whole periods after t_f
    t = np.linspace(0.0, tf + 2.0, 200001)
    after = t > tf
    # during the slew the tips are large (10 x), after it a sinusoid of amplitude A
    A = {"px": 0.03, "mx": 0.05}
    def tip(a):
        return np.where(after, A[a] * np.sin(2 * math.pi * f * (t - tf)), 10 * A[a] * np.sin(math.pi * t / tf))
    mj = SimpleNamespace(t=t, meta={"tips_m": {a: tip(a) for a in A}})
    k = 0.1
    lin = SimpleNamespace(t=t, meta={"tips_m": {a: (1 + k) * tip(a) for a in A}})
    out = tip_metrics({"mujoco": mj, "linear": lin}, s)
    for a in A:
        # rms of a sampled sinusoid over 4 whole periods: A / sqrt(2) to the sampling's
        # end effects (1 extra sample of 40000): 1e-4 relative
        assert out["mujoco"][f"residual_tip_{a}_rms_m"] == pytest.approx(A[a] / math.sqrt(2), rel=1e-4)
        assert out["linear"][f"residual_tip_{a}_rms_m"] == pytest.approx((1 + k) * A[a] / math.sqrt(2), rel=1e-4)
        assert out["mujoco"][f"max_abs_tip_{a}_m"] == pytest.approx(10 * A[a], rel=1e-6)
        # rms(lin - mj) / rms(mj) = k exactly (round-off)
        assert out[f"tip_{a}_nrmse"] == pytest.approx(k, rel=1e-12)
