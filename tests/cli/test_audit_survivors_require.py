"""Survivors of the issue-18 blind mutation audit: ``--require`` and the summary's validity keys.

Truth: requirements evaluated by hand on small summaries; the summary of a synthetic
three-sample trajectory whose peak tip, units and ratio to L are known exactly.
"""
import numpy as np
import pytest

from mjslew import require
from mjslew.analysis.compare import summary, summary_skeleton
from mjslew.errors import RequirementError
from mjslew.trajectory import Trajectory

FT = 0.3048          # [m] the international foot, exactly


def _failed(expr, sm):
    return require.evaluate([require.parse(expr)], sm)


def test_a_list_key_must_hold_for_every_element():
    # audit Q1: "A list-valued key must hold for every element"
    sm = {"mujoco": {"tip_at_th_ft": [0.01, 0.05]}}
    assert _failed("mujoco.tip_at_th_ft < 0.03", sm)          # 0.05 breaks it
    assert not _failed("mujoco.tip_at_th_ft < 0.06", sm)
    assert not _failed("mujoco.tip_at_th_ft[0] < 0.03", sm)


def test_abs_applies_to_the_wrapped_key_only():
    # audit Q2: abs(-0.5) = 0.5 is not < 0.1; -0.5 is
    sm = {"linear": {"tip_at_tf_ft": -0.5}}
    assert _failed("abs(linear.tip_at_tf_ft) < 0.1", sm)
    assert not _failed("linear.tip_at_tf_ft < 0.1", sm)
    assert not _failed("abs(linear.tip_at_tf_ft) <= 0.5", sm)


@pytest.mark.parametrize("idx, ok", [(0, True), (1, True), (-1, True), (-2, True), (2, False), (-3, False)])
def test_an_index_outside_the_list_is_one_line(idx, ok):
    # audit Q3: a two-element list has indices -2..1; others are a RequirementError, not IndexError
    sm = {"mujoco": {"tip_at_th_ft": [0.01, 0.02]}}
    r = require.parse(f"mujoco.tip_at_th_ft[{idx}] < 1")
    if ok:
        assert r.holds(sm)[0]
    else:
        with pytest.raises(RequirementError, match=r"has no element"):
            r.holds(sm)


def test_unknown_keys_are_refused_against_the_skeleton_before_the_run():
    # audit Q4: check_keys refuses a key the run's summary will not have (and defers design.*)
    sk = summary_skeleton(("linear", "mujoco"), n_actuators=2, t1=True, estimates=False, L=7.3152)
    require.check_keys([require.parse("mujoco.max_abs_tip_ft < 1")], sk)
    with pytest.raises(RequirementError, match="no summary key 'mujoco.no_such_metric'"):
        require.check_keys([require.parse("mujoco.no_such_metric < 1")], sk)
    require.check_keys([require.parse("design.alpha > 0")], sk, deferred=("design",))


def test_a_missing_value_never_satisfies():
    # audit Q5: None in summary.json is a NaN metric (e.g. a run that never settled)
    sm = {"mujoco": {"settling_time_s": None}}
    assert _failed("mujoco.settling_time_s < 5", sm)
    assert _failed("mujoco.settling_time_s > -5", sm)


def _traj(plant, tip):
    t = np.array([0.0, 0.5, 1.0])
    z = np.zeros((3, 3))
    return Trajectory(plant=plant, scenario="", t=t, hub=z, hub_rate=z, v_hub=z, tip=np.asarray(tip, float),
                      tip_angle=np.zeros(3), sensors=np.zeros((3, 1, 2)), controls=np.zeros((3, 5)),
                      theta0=np.zeros(3), tip_est=None, meta={"wall_s": 1.0})


@pytest.mark.parametrize("peak_m, valid", [(0.5, True), (1.2, False), (2.0, False)])
def test_linear_validity_ratio_and_flag(peak_m, valid):
    # audit C3/C4: linear_tip_max_over_L = peak |tip| [m] / L [m]; valid at <= 0.2 (the
    # documented limit: ~1 % cubic error), here L = 4 m: 0.125 (valid), 0.3 and 0.5 (not)
    L = 4.0
    sm = summary({"linear": _traj("linear", [0.0, -peak_m, 0.1])}, tf=0.5, L=L)
    assert sm["linear_tip_max_over_L"] == pytest.approx(peak_m / L, rel=1e-15)
    assert sm["linear_valid_limit_over_L"] == 0.2
    assert sm["linear_valid"] is valid


def test_ft_twins_are_the_metre_values_over_the_foot():
    # audit C1/W1: max_abs_tip 0.3048 m is exactly 1 ft; tip_at_tf the sample at tf = 0.5 s
    sm = summary({"mujoco": _traj("mujoco", [0.0, FT, -2 * FT])}, tf=0.5, t1=0.25)
    m = sm["mujoco"]
    assert m["max_abs_tip_m"] == pytest.approx(2 * FT, rel=1e-15)
    assert m["max_abs_tip_ft"] == pytest.approx(2.0, rel=1e-12)
    assert m["tip_at_tf_ft"] == pytest.approx(1.0, rel=1e-12)
    assert m["residual_tip_rms_ft"] == pytest.approx(np.sqrt((1 + 4) / 2), rel=1e-12)


def test_skeleton_of_a_bang_bang_run_has_the_t1_keys():
    # audit C5: a single-switch maneuver's summary has tip_at_t1_* and both t_h values
    real = summary({"mujoco": _traj("mujoco", [0.0, 0.1, 0.2])}, tf=0.5, t1=0.25)
    sk = summary_skeleton(("mujoco",), n_actuators=2, t1=True, estimates=False)
    for k in ("tip_at_t1_m", "tip_at_t1_ft", "tip_at_th_ft"):
        assert k in real["mujoco"] and k in sk["mujoco"], k
    require.check_keys([require.parse("mujoco.tip_at_th_ft[1] < 1")], sk)
    sk0 = summary_skeleton(("mujoco",), n_actuators=2, t1=False, estimates=False)
    assert "tip_at_t1_ft" not in sk0["mujoco"]
