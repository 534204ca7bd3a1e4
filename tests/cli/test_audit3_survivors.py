"""Tests for the survivors of the stop-22 second blind audit (k15, k24, k29), each against an
independent computation."""

import numpy as np
import pytest

from mjslew import scenario
from mjslew.errors import ScenarioError


def test_controlled_plus_observed_beyond_the_model_is_refused():
    # k15: n_C + n_O modes must be modelled; one more is one line naming the key (eq. 24's split)
    s = scenario.load("paper-fig6")
    n = s.compensator.n_modeled - s.compensator.n_controlled
    scenario.load("paper-fig6", [f"compensator.n_observed={n}"])         # exactly fills the model
    with pytest.raises(ScenarioError, match="compensator.n_observed"):
        scenario.load("paper-fig6", [f"compensator.n_observed={n + 1}"])


def test_row_gain_margin_is_the_smallest_channel_margin():
    # k24: the row's margin_gain_db is the loop-at-a-time gain margin of smallest |dB| over the
    # input channels, recomputed here from loop_margins on the same loop
    from mjslew.analysis import margins as mg
    s = scenario.load("paper-fig6", ["mujoco.links=16"])
    row = mg.margin_metrics(s, plants=("linear",))
    ls = mg.scenario_loops(s, times=("post",), plants=("linear",))
    (lp,) = ls.loops.values()
    m = mg.loop_margins(lp, outputs=False, curves=False, n_log=1500)
    finite = [c.gain_db for c in m.inputs if np.isfinite(c.gain_db)]
    assert len(finite) >= 2 and max(map(abs, finite)) > 1.5 * min(map(abs, finite))   # the choice matters
    assert row["linear.margin_gain_db"] == pytest.approx(min(finite, key=abs), rel=1e-9)


def test_mujoco_v_hub_is_the_mass_centre_point_in_the_commanded_frame():
    # k29: v_hub[:, :2] is the hub-fixed mass-centre point rotated into the commanded frame;
    # recomputed here from the recorded world hub position, the hub angle and the offset d
    from mjslew.run import run
    s = scenario.load("paper", ["maneuver.tf=4.0", "maneuver.post_s=0.2"])
    tr = run(s, ("mujoco",)).trajectories["mujoco"]
    x, y, th = tr.hub[:, 0], tr.hub[:, 1], tr.hub[:, 2]
    d = s.cm_offset
    px, py = x + d * np.cos(th), y + d * np.sin(th)          # the mass-centre point, world frame
    c, sn = np.cos(tr.theta0), np.sin(tr.theta0)
    dx, dy = c * px + sn * py, -sn * px + c * py
    scale = np.max(np.abs(dy))
    assert scale > 0
    # tolerance: 1e-6 of the signal (the sensor site is the same point; round-off only)
    assert np.max(np.abs(tr.v_hub[:, 1] - dy)) < 1e-6 * scale + 1e-12
    assert np.max(np.abs(tr.v_hub[:, 0] - dx)) < 1e-6 * max(np.max(np.abs(dx)), 1e-12) + 1e-12


def test_f_est_that_changes_length_is_one_line_exit_5(tmp_path):
    # k09: estimates()' f_est must keep one length over the flight (a recorded (T, n_f) array)
    import subprocess
    import sys
    (tmp_path / "c.py").write_text(
        "import numpy as np\nclass Grow:\n    def __init__(self, s, ctx):\n        self.n = ctx.inputs.size\n"
        "        self.k = 0\n    def reset(self):\n        self.k = 0\n"
        "    def step(self, t, y):\n        self.k += 1\n        return np.zeros(self.n)\n"
        "    def estimates(self):\n        return {'tip_est': 0.0, 'f_est': np.zeros(2 if self.k < 50 else 3)}\n")
    (tmp_path / "s.toml").write_text('extends = "paper"\n[controller]\nkind = "c.py:Grow"\n[maneuver]\npost_s = 0.2\n')
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "run", "s.toml", "--plant", "linear", "--out", "o"],
                       capture_output=True, text=True, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 5 and len(lines) == 1, r.stderr
    assert "Grow.estimates" in lines[0] and "f_est" in lines[0]


def test_summary_json_is_strict_json_with_nulls_for_non_finite_values(tmp_path):
    # k02: NaN / inf become null (documented in io.to_jsonable), so summary.json parses under a
    # strict reader; a run whose controller summary holds NaN and inf is the real case
    import json
    import subprocess
    import sys
    from mjslew.io import to_jsonable
    assert to_jsonable({"a": float("nan"), "b": [float("inf"), 1.0], "c": np.array([-np.inf])}) == \
        {"a": None, "b": [None, 1.0], "c": [None]}
    (tmp_path / "c.py").write_text(
        "import numpy as np\nclass Z:\n    def __init__(self, s, ctx):\n        self.n = ctx.inputs.size\n"
        "    def reset(self):\n        pass\n    def step(self, t, y):\n        return np.zeros(self.n)\n"
        "    def summary(self):\n        return {'gain': float('nan'), 'bound': float('inf')}\n")
    (tmp_path / "s.toml").write_text('extends = "paper"\n[controller]\nkind = "c.py:Z"\n[maneuver]\npost_s = 0.2\n')
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "run", "s.toml", "--plant", "linear", "--out", "o",
                        "--quiet"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr

    def strict(c):
        raise ValueError(f"non-standard JSON constant {c}")
    sm = json.loads((tmp_path / "o" / "summary.json").read_text(), parse_constant=strict)
    assert sm["controller"] == {"gain": None, "bound": None}


def test_diagnostics_is_part_of_a_rows_work_only_with_mujoco(tmp_path):
    # k04: spillover diagnostics need the truth plant; a linear-only row is the same work with
    # them on or off (toggling --no-diagnostics must not rerun it), a MuJoCo row is not
    from mjslew.sweep import engine, spec
    f = tmp_path / "s.toml"
    f.write_text('base = "paper"\nplants = ["linear"]\n[axes]\n"maneuver.post_s" = [0.2]\n')
    (p,) = list(spec.points(spec.load(str(f))))
    on, off = (engine.work_key(engine.work(p, ("linear",), diagnostics=d)) for d in (True, False))
    assert on == off
    on, off = (engine.work_key(engine.work(p, ("linear", "mujoco"), diagnostics=d)) for d in (True, False))
    assert on != off


def test_tip_metrics_are_against_the_first_appendages_length():
    # k16: a bare device y and every tip ratio refer to the first appendage (asymmetric: px is
    # 1.0 + 1.5 m of stepped segments, mx 2.0 m)
    s = scenario.load("asymmetric")
    assert [a.name for a in s.vehicle.appendages] == ["px", "mx"]
    assert s.length == pytest.approx(2.5) and s.vehicle.appendages[1].length == pytest.approx(2.0)
