"""The linear model says when it is outside its validity; the summary speaks metres and feet.

* ``linear_valid`` / ``linear_tip_max_over_L``: the flag must agree with what it claims, the
  linear model's error against the MuJoCo chain (the independent truth): inside 0.2 L the
  tip NRMSE is ~1 % or less, outside it grows like (peak / L)^2.
* The open-loop linear plant diverges (exit 3) when its tip passes 2 L: the failure time and
  the kept trajectory are checked against the same plant flown directly, without run().
* Every ``_m`` metric has its ``_ft`` twin (and back), and ``residual_tip_rms_ft`` is the
  RMS of the recorded tip after t_f, in feet, computed here from the trajectory.
* The summary's keys are known before the run (``summary_skeleton``): equal to a real run's.
* A shaped slew's command table is built in one vectorised pass (ZVD on modes 1-7 took
  ~4 min, now well under a second) and equals a per-segment reference; work that would take
  hours is refused before it starts, naming the estimate.
"""
import math
import subprocess
import sys

import numpy as np
import pytest

from mjslew import budget, maneuvers, scenario
from mjslew.analysis.compare import LINEAR_VALID_TIP_OVER_L, summary_skeleton
from mjslew.errors import SimulationError
from mjslew.plants import LinearModel, time_grid
from mjslew.plants.linear import accel_table
from mjslew.run import run
from mjslew.units import FT

FAST = ["mujoco.links=16", "maneuver.post_s=0.3"]


def _s(*extra):
    return scenario.load("paper-fig2", [*FAST, *extra])


@pytest.mark.parametrize("c,valid", [(0.1, True), (0.5, False)])
def test_linear_valid_flag_agrees_with_the_error_against_mujoco(c, valid):
    s = _s(f"maneuver.c={c}")
    sm = run(s).summary
    L = s.beam.length
    assert sm["linear_tip_max_over_L"] == pytest.approx(sm["linear"]["max_abs_tip_m"] / L, rel=1e-12)
    assert sm["linear_valid"] is valid and sm["linear_valid_limit_over_L"] == LINEAR_VALID_TIP_OVER_L
    # The claim behind the limit (docs/paper.md validity map): inside it the model is within
    # ~1 % of MuJoCo (measured 0.45 % at c = 0.1, 0.117 L), outside it several times worse
    # (6.3 % at c = 0.5, 0.52 L).  The bound 1.5 % sits between with a factor ~3 to each side.
    assert (sm["tip_nrmse"] < 0.015) is valid, sm["tip_nrmse"]


def test_open_loop_linear_divergence_is_reported_with_its_time():
    s = _s("beam.EI=5")
    L = s.beam.length
    # the same plant flown directly, with no bound: its first sample past 2 L is the failure
    man = maneuvers.from_scenario(s)
    from mjslew.run import truth_chain
    chain = truth_chain(s)
    grid = time_grid(man.tf + s.maneuver.post_s, chain.timestep, 0.005)
    free, _ = LinearModel(s).fly(man, grid)
    k = int(np.flatnonzero(np.abs(free.tip) > 2 * L)[0])
    assert k > 0                                              # it starts inside the bound
    with pytest.raises(SimulationError) as ei:
        run(s, ("linear",))
    e = ei.value
    assert e.t == free.t[k] and "diverged" in e.what
    part = e.partial
    assert len(part.t) == k and np.array_equal(part.tip, free.tip[:k])
    res = run(s, failures="record")                           # MuJoCo flies on
    assert set(res.trajectories) == {"mujoco"} and res.summary["failures"]["linear"]["t_s"] == free.t[k]
    assert len(res.partial["linear"].t) == k


def test_every_length_metric_in_m_and_ft():
    s = _s()
    res = run(s)
    for plant in ("linear", "mujoco"):
        m = res.summary[plant]
        for key, v in m.items():
            if key.endswith("_m"):
                twin = m[key[:-2] + "_ft"]
                if isinstance(v, list):
                    assert twin == pytest.approx([x / FT for x in v], rel=1e-12)
                else:
                    assert twin == pytest.approx(v / FT, rel=1e-12), key
            if key.endswith("_ft"):
                assert key[:-3] + "_m" in m, key
        tr = res.trajectories[plant]
        post = tr.t >= res.summary.get("tf_s", maneuvers.from_scenario(s).tf) - 1e-12
        rms_ft = math.sqrt(np.mean((tr.tip[post] / 0.3048) ** 2))   # ft by the definition, 0.3048 m
        assert m["residual_tip_rms_ft"] == pytest.approx(rms_ft, rel=1e-12)


@pytest.mark.parametrize("plants", [("linear",), ("linear", "mujoco")])
def test_summary_keys_known_before_the_run(plants):
    s = _s()
    res = run(s, plants)

    def paths(d, pre=""):
        return {p for k, v in d.items() for p in ([pre + k] + (sorted(paths(v, pre + k + ".")) if isinstance(v, dict)
                                                                else []))}
    sk = summary_skeleton(plants, n_actuators=len(s.actuators.positions), t1=True, estimates=False, L=s.beam.length)
    assert paths(sk) == paths(res.summary)


def _table_reference(man):
    """accel_table's check, one segment at a time (the form it had before it was vectorised)."""
    tb = np.unique(np.asarray(man.switch_times, dtype=float))
    span = max(float(tb[-1] - tb[0]), 1.0)
    edges = np.concatenate([[tb[0] - span], tb, [tb[-1] + 2.0 * span]])
    acc = np.asarray(man.accel(0.5 * (edges[:-1] + edges[1:])), dtype=float)
    Wb = np.asarray(man.rate(tb), dtype=float)
    worst = 0.0
    for j in range(len(acc)):
        ts = edges[j] + (edges[j + 1] - edges[j]) * np.array([1e-6, 0.25, 0.5, 0.75, 1 - 1e-6])
        ta, Wa = (tb[0], Wb[0]) if j == 0 else (tb[j - 1], Wb[j - 1])
        worst = max(worst, float(np.max(np.abs(man.rate(ts) - (Wa + acc[j] * (ts - ta))))))
    return tb, Wb, acc, worst


def test_shaped_table_is_vectorised_and_exact():
    import time
    s = _s('maneuver.kind="zvd"', "maneuver.shaper_modes=[1, 2, 3]")
    man = maneuvers.from_scenario(s)
    (tb, Wb, acc), why = accel_table(man)
    rtb, rWb, racc, worst = _table_reference(man)
    assert why is None and np.array_equal(tb, rtb) and np.array_equal(Wb, rWb) and np.array_equal(acc, racc)
    assert worst < 1e-12                                 # piecewise-linear Omega0 to round-off
    s7 = _s('maneuver.kind="zvd"', "maneuver.shaper_modes=[1, 2, 3, 4, 5, 6, 7]")
    man7 = maneuvers.from_scenario(s7)
    assert len(man7.amplitudes) == 3 ** 7
    t0 = time.perf_counter()
    tab, why = accel_table(man7)
    # per-segment: ~260 s (15 n^2 Python-level evaluations for n = 2187); vectorised ~0.4 s. The
    # bound is 60x the vectorised time, far below the old one on any machine.
    assert why is None and time.perf_counter() - t0 < 25


def test_work_that_would_take_hours_is_refused_naming_the_estimate(tmp_path):
    cmd = [sys.executable, "-m", "mjslew.cli", "run", "paper-fig2", "--set", 'maneuver.kind="zvd"',
           "--set", f"maneuver.shaper_modes={list(range(1, 13))}", "--set", "model.n_modes=12",
           "--out", str(tmp_path / "o")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert "531441 impulses" in err[0] and "would take about" in err[0] and "--force" in err[0]
    assert not (tmp_path / "o").exists()
    # the time-optimal-robust design on modes 1-7 (measured 35 s here) is announced, not silent
    s = scenario.load("paper-fig2", ['maneuver.kind="time-optimal-robust"', "maneuver.shaper_modes=[1,2,3,4,5,6,7]"])
    est = budget.maneuver_design_s(s)
    assert budget.ANNOUNCE_MANEUVER_S < est < budget.MAX_WALL_S
    # and more modes cost more (cells grow with the top frequency, rows with the count)
    s3 = scenario.load("paper-fig2", ['maneuver.kind="time-optimal-robust"', "maneuver.shaper_modes=[1,2,3]"])
    assert budget.maneuver_design_s(s3) < est / 10


def test_mujoco_failure_keeps_the_exact_trajectory_before_it():
    # A step just above the chain's explicit stability limit (1.04 ms automatic here; 1.72 ms
    # still flies) blows up during the slew; MuJoCo resets the state and replays inside the
    # failing chunk.  What is kept must be the flight itself: equal, sample for sample, to
    # the same chain flown over a grid that ends before the failure.
    from mjslew.plants import mujoco as mjsim
    from mjslew.plants.common import TimeGrid
    from mjslew.run import truth_chain
    s = _s("mujoco.timestep=0.00175")
    with pytest.raises(SimulationError) as ei:
        run(s, ("mujoco",))
    e = ei.value
    part = e.partial
    n = len(part.t)
    assert 2 <= n and part.t[-1] < e.t <= part.t[-1] + 0.3       # at most one chunk (0.25 s) before it
    chain = truth_chain(s)
    man = maneuvers.from_scenario(s)
    g = time_grid(man.tf + s.maneuver.post_s, chain.timestep, 0.005)
    short = TimeGrid(dt=g.dt, n_steps=(n - 1) * g.decim, decim=g.decim)
    ref = mjsim.simulate(chain, man, short, scenario=s.name, I_C=s.inertia_cm)
    assert np.array_equal(ref.t, part.t)
    assert np.array_equal(ref.tip, part.tip) and np.array_equal(ref.hub, part.hub)
    assert "diverged" in part.meta["failed"] or "mjWARN" in part.meta["failed"]


def test_plot_titles_name_the_maneuver_and_the_controller(tmp_path):
    from mjslew.analysis.outputs import run_title
    s = _s('maneuver.kind="zvd"', "maneuver.shaper_modes=[1]")
    man = maneuvers.from_scenario(s)
    t = run_title(s, man)
    assert "zvd slew" in t and "open loop" in t and f"t_f = {man.tf:.4g} s" in t
    s2 = scenario.load("paper-fig6", FAST)
    t2 = run_title(s2, maneuvers.from_scenario(s2))
    assert "bang-bang slew" in t2 and "controller paper" in t2 and "c = 0.5 rad/s" in t2
    s3 = _s(f'controller.kind="{tmp_path}/my.py:MyCtl"')
    assert run_title(s3, maneuvers.from_scenario(s3)).endswith("controller MyCtl")
