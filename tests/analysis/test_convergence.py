"""Convergence ladders (``mjslew converge``): Richardson against closed forms, and a real chain.

Tolerances:
* synthetic sequences f = f_inf + C h^p are fitted exactly by construction: 1e-9 relative
  (the bisection on p stops at ~1e-15; what is left is round-off of f1 - f2 at ~1e-16).
* the plain-stiffness chain's 4th frequency converges at second order (models/README.md:
  error x1/4 per doubling): the observed order within 0.05 of 2 at 16/32/64 links (measured
  1.98: the O(h^4) remainder), and the extrapolated value within 5e-5 of the exact
  transcendental frequency (the 16-link error is 0.7 %, so this passes only if the
  extrapolation removes 99 % of it).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mjslew.analysis import convergence as cv


@pytest.mark.parametrize("N,p", [((16, 32, 64), 2.0), ((10, 15, 25, 40), 1.5), ((8, 12, 20), 3.0)])
def test_richardson_recovers_limit_and_order(N, p):
    f = [0.7 - 4.0 / n**p for n in N]
    ex = cv.richardson(N, f)
    assert not ex.assumed
    assert ex.order == pytest.approx(p, rel=1e-9)
    assert ex.value == pytest.approx(0.7, rel=1e-9)
    assert ex.error_of(f[0]) == pytest.approx((f[0] - 0.7) / 0.7, rel=1e-9)


def test_two_levels_and_non_monotone_use_the_assumed_order():
    ex = cv.richardson([16, 32], [1 + 1 / 256, 1 + 1 / 1024], assumed_order=2.0)
    assert ex.assumed and ex.value == pytest.approx(1.0, rel=1e-12) and "two levels" in ex.note
    ex = cv.richardson([16, 32, 64], [1.0, 1.2, 1.1], assumed_order=2.0)     # oscillating
    assert ex.assumed and "not monotone" in ex.note
    assert ex.value == pytest.approx(1.1 + (1.1 - 1.2) / 3.0)
    ex = cv.richardson([16, 32, 64], [1.0, 1.5, 1.9])                     # order << 0.5
    assert ex.assumed and "below" in ex.note
    with pytest.raises(ValueError, match="ascending"):
        cv.richardson([32, 16, 64], [1, 2, 3])


def test_a_failed_level_stops_the_extrapolation_and_says_the_verdict_changed():
    lv = [cv.Level(16, {"tip_at_tf_ft": 0.019}), cv.Level(32, failure="diverged", failure_time_s=0.41),
          cv.Level(64, {"tip_at_tf_ft": 0.025})]
    tb = cv.table(lv, default_N=16)
    assert "changes under refinement" in tb["verdict"] and tb["failures"] == {32: ("diverged", 0.41)}
    r = tb["metrics"]["tip_at_tf_ft"]
    assert np.isnan(r["extrapolated"]) and "failed" in r["note"]


def test_scalar_metrics_flatten_and_skip_wall_times():
    m = {"tip_at_tf_ft": 0.1, "wall_s": 3.0, "peak_torque": {"T3": 2.0}, "tip_at_th_ft": [1, 2],
         "settling_time_s": 4.0, "x": float("nan")}
    assert cv.scalar_metrics(m) == {"tip_at_tf_ft": 0.1, "peak_torque.T3": 2.0}


def test_plain_chain_frequency_ladder_is_second_order():
    """Independent truth: the exact (transcendental) first elastic frequency of the hub-beam
    and the plain rule's known second order."""
    from mjslew import scenario as scn
    from mjslew.model import mjcf
    from mjslew.model.beam import HubBeam, exact_frequencies
    s = scn.load("paper", ["mujoco.rule=plain"])
    N = (16, 32, 64)
    f4 = [mjcf.build(s, links=n).frequencies_hz[3] for n in N]
    exact = exact_frequencies(HubBeam.from_scenario(s), 4)[3] / (2 * np.pi)
    ex = cv.richardson(N, f4)
    assert ex.order == pytest.approx(2.0, abs=0.05) and not ex.assumed
    assert abs(f4[0] / exact - 1) > 5e-3                    # the 16-link error is real (0.7 %)
    assert ex.value == pytest.approx(exact, rel=5e-5)      # and 99 % of it is extrapolated away


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mjslew.cli", *args], capture_output=True, text=True,
                          timeout=300, **kw)


@pytest.mark.parametrize("levels", ["16,8", "16", "a,b", "0,4"])
def test_bad_levels_are_one_line(levels, tmp_path):
    r = _cli("converge", "paper", "--levels", levels, "--out", str(tmp_path / "c"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--levels" in r.stderr
    assert not (tmp_path / "c").exists()


def test_a_level_outside_the_links_range_is_refused_before_any_flight(tmp_path):
    r = _cli("converge", "paper", "--levels", "16,500", "--out", str(tmp_path / "c"))
    assert r.returncode == 2 and "mujoco.links" in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.slow
def test_converge_cli_open_loop_ladder(tmp_path):
    """A gentle open-loop slew (18 deg, 1 s after t_f) on 8/16/32 plain-rule links: the report
    appears whole, and the tip converges (monotone, order near 2: the plain rule's)."""
    out = tmp_path / "conv"
    r = _cli("converge", "paper", "--set", "maneuver.angle_deg=18", "--set", "maneuver.post_s=1",
             "--set", "mujoco.rule=plain", "--levels", "8,16,32", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["converge.json", "converge.md", "convergence.png",
                                                    "manifest.json"]
    js = json.loads((out / "converge.json").read_text())
    assert js["levels"] == [8, 16, 32] and js["default"] == 16
    row = js["metrics"]["max_abs_tip_m"]
    assert row["order"] == pytest.approx(2.0, abs=0.5) and not row["order_assumed"]
    assert abs(row["default_error"]) < 0.02                 # 16 links: open loop within 2 %
