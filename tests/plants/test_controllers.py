"""Extension points: a new controller is one registered factory or one user file.

The trivial hub-angle PD below is registered by this test only; it flies both plants through
the same `mjslew run` path as the paper's compensator, with no edit to plants or runner.
"""
import numpy as np
import pytest
from numba import njit

from mjslew import controllers
from mjslew import scenario
from mjslew.cli import main
from mjslew.run import run


@njit(cache=True)
def _pd_step(t, y, u, P):
    # the compiled form of _HubPD.step: u[T3] = -kp y[theta] - kd y[theta_rate]
    u[2] = -P[0] * y[2] - P[1] * y[5]


@controllers.register("test-hub-pd")
class _HubPD:
    compiled_step = staticmethod(_pd_step)

    def __init__(self, s, ctx):
        self.kp, self.kd = s.controller.params.get("kp", 50.0), s.controller.params.get("kd", 500.0)
        self.y, self.u = ctx.layout, ctx.inputs
        self.calls = 0
        assert (self.u.T3, self.y.theta, self.y.theta_rate) == (2, 2, 5)   # what _pd_step hard-codes

    def reset(self):
        self.calls = 0

    def step(self, t, y):
        self.calls += 1
        u = np.zeros(self.u.size)
        u[self.u.T3] = -self.kp * y[self.y.theta] - self.kd * y[self.y.theta_rate]
        return u

    def compiled_params(self):
        return np.array([self.kp, self.kd])


def _with(kind, *extra):
    return scenario.load("paper-fig2", [f'controller.kind="{kind}"', "maneuver.post_s=1.0", *extra])


def test_none_controller_equals_the_open_loop_slew():
    # zero perturbation inputs through the closed-loop machinery (per-step callback, the
    # maneuver's per-step tables) must reproduce the open-loop feedforward run: same physics
    # step by step, so to round-off of the different summation of the feedforward impulse
    open_ = run(scenario.load("paper-fig2", ["maneuver.post_s=1.0"]))
    closed = run(_with("none"))
    for p in ("linear", "mujoco"):
        a, b = open_.trajectories[p], closed.trajectories[p]
        assert np.max(np.abs(a.tip - b.tip)) < 1e-9 * np.abs(a.tip).max(), p
        assert np.max(np.abs(a.controls - b.controls)) < 1e-9 * np.abs(a.controls).max(), p


def test_registered_pd_compiled_equals_python_on_mujoco():
    # the same law through the generic native callback (mjslew.plants.kernels) and through
    # the Python mjcb_control: identical arithmetic, so identical to round-off
    a = run(_with("test-hub-pd", "controller.compiled=false"), ("mujoco",)).trajectories["mujoco"]
    b = run(_with("test-hub-pd", "controller.compiled=true"), ("mujoco",)).trajectories["mujoco"]
    assert not a.meta["compiled_callback"] and b.meta["compiled_callback"]
    assert np.max(np.abs(a.controls - b.controls)) < 1e-12 * np.abs(a.controls).max()
    assert np.max(np.abs(a.tip - b.tip)) < 1e-12 * np.abs(a.tip).max()
    # and the Python path's controls are really the PD's (not the open loop's)
    assert np.abs(a.controls[:, 2] - run(scenario.load("paper-fig2", ["maneuver.post_s=1.0"]),
                                         ("mujoco",)).trajectories["mujoco"].controls[:, 2]).max() > 1.0


def test_two_compiled_controllers_serve_two_mjdata_at_once():
    # the native callback finds its state through the mjData pointer: two MjData of one model,
    # with different gains, installed at once and stepped in alternation
    import mujoco
    from mjslew.controllers import PlantContext
    from mjslew.maneuvers import from_scenario
    from mjslew.model import mjcf
    from mjslew.plants.kernels import CompiledController
    from mjslew.plants.layout import InputLayout, MeasurementLayout
    from mjslew.plants.mujoco import SensorMap, feedforward, measurement
    s0 = _with("test-hub-pd")
    ch = mjcf.build(s0)
    m, dt, n = ch.model, ch.model.opt.timestep, 200
    man = from_scenario(s0)
    tt = np.arange(n + 1) * dt
    ff = feedforward(man, s0.inertia_cm, n + 1, dt)
    sm = SensorMap(m, ())
    gains = ((50.0, 500.0), (5.0, 50.0))
    runs = []
    for kp, kd in gains:
        s = _with("test-hub-pd", f"controller.params.kp={kp}", f"controller.params.kd={kd}")
        ctx = PlantContext(scenario=s, maneuver=man, dt=dt, layout=MeasurementLayout(0),
                           inputs=InputLayout(0), I_C=s.inertia_cm)
        d = mujoco.MjData(m)
        fc = CompiledController(_HubPD(s, ctx), model=m, data=d, sensor_map=sm,
                                act_ids=[m.actuator(a).id for a in ("T1", "T2", "T3")], ff=ff,
                                theta0=man.angle(tt), omega0=man.rate(tt))
        runs.append((d, fc, fc.install_pointer()))
    start = []
    try:
        mujoco.set_mjcb_control(runs[0][2])          # one callback serves both MjData
        for i in range(100):
            for d, _, _ in runs:
                if i == 99:
                    start.append(mujoco.MjData(m))   # the state at the start of the last step
                    start[-1].qpos[:], start[-1].qvel[:] = d.qpos, d.qvel
                mujoco.mj_step(m, d)
    finally:
        mujoco.set_mjcb_control(None)
        for _, fc, _ in runs:
            fc.release()
    # after mj_step the sensors describe the start of the last step, where the callback ran
    # (the joint state has moved on: the measurement is formed from the saved start state)
    k = 99
    for (d, _, _), (kp, kd), d0 in zip(runs, gains, start):
        d0.sensordata[:] = d.sensordata
        y = measurement(sm, d0, man.angle(k * dt), man.rate(k * dt))
        want = -kp * y[2] - kd * y[5] + ff[k]
        assert d.ctrl[2] == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert runs[0][0].ctrl[2] != runs[1][0].ctrl[2]


def test_registered_pd_flies_both_plants_with_its_law_applied_exactly():
    s = _with("test-hub-pd", "controller.compiled=false")
    res = run(s)
    ol = run(scenario.load("paper-fig2", ["maneuver.post_s=1.0"]))
    for p in ("linear", "mujoco"):
        tr = res.trajectories[p]
        # the recorded hub torque minus the (identical) open-loop feedforward is the PD's output,
        # which must equal -kp e - kd e' of the recorded hub-angle error and rate: this pins the
        # measurement layout (angle vs rate, hub vs beam slots) and the input slot T3 on each plant
        u_pd = tr.controls[:, 2] - ol.trajectories[p].controls[:, 2]
        e = tr.v_hub[:, 2]
        ed = tr.hub_rate[:, 2] - _rate(s, tr.t)
        want = -50.0 * e - 500.0 * ed
        assert np.max(np.abs(u_pd - want)) < 1e-8 * np.abs(want).max(), p
        assert np.abs(want).max() > 1.0                 # it did act (N m)
        assert np.allclose(tr.controls[:, :2], 0.0) and np.allclose(tr.controls[:, 3:], 0.0)
    # one instance flew both plants, reset before each: calls = the steps of the last plant
    assert res.controller.calls == res.trajectories["mujoco"].meta["steps"] + 1
    # the plants agree under this controller too (measured 6 %; fig2 open loop is 6.6 %)
    assert res.summary["tip_nrmse"] < 0.1


def _rate(s, t):
    from mjslew import maneuvers
    return maneuvers.from_scenario(s).rate(t)


USER_FILE = '''
import numpy as np

class RateDamper:
    """Hub PD from controller.params."""
    def __init__(self, scenario, ctx):
        self.k = scenario.controller.params
        self.y, self.u = ctx.layout, ctx.inputs

    def reset(self):
        pass

    def step(self, t, y):
        u = np.zeros(self.u.size)
        u[self.u.T3] = -self.k["kp"] * y[self.y.theta] - self.k["kd"] * y[self.y.theta_rate]
        return u
'''


def test_user_file_controller_and_require(tmp_path, capsys):
    f = tmp_path / "my_designs.py"
    f.write_text(USER_FILE)
    toml = tmp_path / "mine.toml"
    toml.write_text(f'extends = "paper-fig2"\n[maneuver]\npost_s = 1.0\n[controller]\n'
                    f'kind = "{f}:RateDamper"\nparams = {{ kp = 50.0, kd = 500.0 }}\n')
    out = tmp_path / "o"
    # holds: exit 0
    assert main(["run", str(toml), "--out", str(out), "--quiet",
                 "--require", "mujoco.max_abs_tip_ft < 100", "--require", "tip_nrmse <= 0.15"]) == 0
    # fails: exit 1 and the failed requirement printed with its value
    assert main(["run", str(toml), "--out", str(out), "--quiet",
                 "--require", "abs(mujoco.tip_at_tf_ft) < 1e-6"]) == 1
    err = capsys.readouterr().err
    assert "requirement failed: abs(mujoco.tip_at_tf_ft) < 1e-6 (value" in err
    assert (out / "summary.json").exists()          # the outputs are still written


@pytest.mark.parametrize("expr,needle", [
    ("tip <", "expected KEY OP NUMBER"),
    ("mujoco.max_abs_tip_ft == 1", "expected KEY OP NUMBER"),
    ("mujoco.max_abs_tip_ft < nan", "finite"),
    ("abs(mujoco.max_abs_tip_ft < 1", "expected KEY OP NUMBER"),
])
def test_bad_requirement_is_exit_2_before_work(tmp_path, capsys, expr, needle):
    assert main(["run", "paper-fig2", "--out", str(tmp_path / "o"), "--require", expr]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not (tmp_path / "o").exists()


def test_unknown_requirement_key_is_exit_2_and_writes_nothing(tmp_path, capsys):
    assert main(["run", "paper-fig2", "--plant", "linear", "--set", "maneuver.post_s=0.5",
                 "--out", str(tmp_path / "o"), "--require", "linear.nope < 1"]) == 2
    assert "no summary key 'linear.nope'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind,needle", [
    ("no-such-controller", "not a registered controller"),
    ("/nonexistent/x.py:Foo", "no such file"),
    ("json:NoSuchThing", "has no 'NoSuchThing'"),
    ("no_such_module_xyz:Foo", "cannot import"),
])
def test_bad_controller_kind_is_one_line(tmp_path, capsys, kind, needle):
    assert main(["run", "paper-fig2", "--set", f'controller.kind="{kind}"', "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_example_controller_in_the_repository(tmp_path, monkeypatch):
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)
    assert main(["run", "examples/hub_pd.toml", "--set", "maneuver.post_s=1.0", "--out", str(tmp_path / "o"),
                 "--quiet", "--require", "mujoco.max_abs_tip_ft < 12"]) == 0
