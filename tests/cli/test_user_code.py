"""A user's controller that fails is one line naming it, the method, the plant and the time.

Every case is a real controller file written to tmp_path and a real ``mjslew run`` process
(16-link chain, 0.3 s after the slew): the exit code (5, ``EXIT["user_code"]``), stderr a
single line without a traceback, and the run folder holding what finished before the failure.
A numerical failure of a flight (divergence) is exit 3 with the other plant's results and the
trajectory up to it.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from mjslew.errors import EXIT
from mjslew.trajectory import Trajectory

CLI = [sys.executable, "-m", "mjslew.cli"]
FAST = ["--set", "mujoco.links=16", "--set", "maneuver.post_s=0.3"]

# A controller whose one method misbehaves, chosen by params.fault; it flies normally otherwise.
# ``after`` [s] delays the fault so the first plant can finish on some cases.
USER_FILE = '''
import numpy as np


class Faulty:
    def __init__(self, s, ctx):
        self.fault = s.controller.params["fault"]
        self.after = s.controller.params.get("after", -1.0)
        self.plant = s.controller.params.get("plant", "")
        self.n = ctx.inputs.size
        self.flights = 0
        if self.fault == "init":
            raise ValueError("bad gains")

    def reset(self):
        self.flights += 1
        if self.fault == "reset":
            raise RuntimeError("cannot reset")

    def _on(self, t):
        return t >= self.after and (not self.plant or self.flights == (1 if self.plant == "linear" else 2))

    def step(self, t, y):
        u = np.zeros(self.n)
        if not self._on(t):
            return u
        f = self.fault
        if f == "raise":
            raise ZeroDivisionError("division by zero")
        if f == "short":
            return np.zeros(self.n - 1)
        if f == "none":
            return None
        if f == "complex":
            return u + 1e-3j
        if f == "nan":
            u[2] = float("nan")
            return u
        if f == "str":
            return ["a"] * self.n
        if f == "2d":
            return u.reshape(1, -1)
        if f == "exit":
            raise SystemExit(7)
        if f == "kbd":
            raise KeyboardInterrupt
        if f == "slow":
            import os
            import time
            if not os.path.exists("in_step"):  # tells the test the flight has started (cwd)
                open("in_step", "w").close()
            time.sleep(0.002)                  # a slow Python controller: ~10 s on the linear plant
        return u

    def estimates(self):
        if self.fault == "est_raise":
            raise KeyError("tip_est")
        if self.fault == "est_list":
            return [1, 2]
        if self.fault == "est_complex":
            return {"tip_est": 1j}
        return {"tip_est": 0.0}

    def summary(self):
        if self.fault == "sum_raise":
            raise AttributeError("no summary")
        if self.fault == "sum_obj":
            return {"gain": object()}
        if self.fault == "sum_complex":
            return {"gain": 1 + 2j}
        return {"flights": self.flights}
'''


def _scenario(tmp_path, fault, **params):
    f = tmp_path / "faulty.py"
    f.write_text(USER_FILE)
    extra = "".join(f", {k} = {v!r}" if not isinstance(v, str) else f', {k} = "{v}"' for k, v in params.items())
    toml = tmp_path / "s.toml"
    toml.write_text(f'extends = "paper-fig2"\n[controller]\nkind = "{f}:Faulty"\n'
                    f'params = {{ fault = "{fault}"{extra} }}\n')
    return toml


def _run(argv, cwd):
    r = subprocess.run(CLI + argv, capture_output=True, text=True, cwd=cwd, timeout=300)
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr, r.stderr
    return r.returncode, lines


# (fault, method the line names, words it must contain)
CASES = [
    ("init", "__init__", ["ValueError", "bad gains"]),
    ("reset", "reset", ["RuntimeError", "cannot reset", "on linear"]),
    ("raise", "step", ["ZeroDivisionError", "faulty.py:"]),
    ("short", "step", ["has shape (", "expected ("]),
    ("none", "step", ["is None"]),
    ("complex", "step", ["complex"]),
    ("nan", "step", ["not finite", "element 2"]),
    ("str", "step", ["dtype <U1"]),
    ("2d", "step", ["has shape (1, "]),
    ("exit", "step", ["SystemExit(7)"]),
    ("kbd", "step", ["KeyboardInterrupt"]),
    ("est_raise", "estimates", ["KeyError"]),
    ("est_list", "estimates", ["returned list, expected a dict"]),
    ("est_complex", "estimates", ["complex"]),
    ("sum_raise", "summary", ["AttributeError"]),
    ("sum_obj", "summary", ["JSON"]),
    ("sum_complex", "summary", ["JSON"]),
]


@pytest.mark.parametrize("fault,method,needles", CASES, ids=[c[0] for c in CASES])
def test_failing_user_controller_is_one_line_exit_5(tmp_path, fault, method, needles):
    toml = _scenario(tmp_path, fault)
    rc, err = _run(["run", str(toml), "--out", str(tmp_path / "o"), "--quiet", *FAST], tmp_path)
    assert rc == EXIT["user_code"] == 5, err
    assert len(err) == 1 and err[0].startswith("mjslew: error: Faulty."), err
    assert f"Faulty.{method}" in err[0], err
    for n in needles:
        assert n in err[0], (n, err[0])
    if method in ("step", "estimates"):
        assert " at t = " in err[0] and "on linear" in err[0], err       # plant and simulation time


def test_failure_on_mujoco_keeps_the_linear_results(tmp_path):
    # the controller raises on its second flight (MuJoCo) 0.5 s into it: the linear plant finished
    toml = _scenario(tmp_path, "raise", after=0.5, plant="mujoco")
    out = tmp_path / "o"
    rc, err = _run(["run", str(toml), "--out", str(out), "--quiet", *FAST], tmp_path)
    assert rc == 5 and len(err) == 1, err
    assert "on mujoco at t = 0.5" in err[0] and "finished linear" in err[0], err
    sm = json.loads((out / "summary.json").read_text())
    assert "linear" in sm and "mujoco" not in sm
    assert "Faulty.step on mujoco" in sm["failures"]["mujoco"]["what"] and sm["failures"]["mujoco"]["t_s"] >= 0.5
    lin = Trajectory.load(out / "trajectory_linear.npz")
    assert lin.t[-1] > 5.0                                  # the whole linear flight
    mj = Trajectory.load(out / "trajectory_mujoco.npz")     # MuJoCo up to the failure
    assert 0.4 < mj.t[-1] < 0.5 + 1e-9 and np.all(np.isfinite(mj.tip))
    assert "Faulty.step" in mj.meta["failed"]
    assert (out / "effort.png").exists() and "effort.png" in json.loads((out / "manifest.json").read_text())["files"]


def test_user_keyboard_interrupt_in_process_is_not_an_interrupt(tmp_path):
    # raised by the user's code, KeyboardInterrupt is that code's error, not "interrupted" (130)
    toml = _scenario(tmp_path, "kbd")
    rc, err = _run(["run", str(toml), "--out", str(tmp_path / "o"), "--quiet", *FAST], tmp_path)
    assert rc == 5 and "interrupted" not in err[0]


def test_divergence_is_exit_3_with_the_other_plant_and_the_trajectory_up_to_it(tmp_path):
    # beam.EI = 5: the open-loop linear model's tip passes 2 L (its peak would be ~9 L), MuJoCo
    # flies on; the linear trajectory is kept up to the sample before the bound
    out = tmp_path / "o"
    rc, err = _run(["run", "paper-fig2", "--set", "beam.EI=5", "--out", str(out), "--quiet", *FAST], tmp_path)
    assert rc == EXIT["simulation"] == 3, err
    assert len(err) == 1 and "simulation failed on linear" in err[0] and "diverged" in err[0], err
    assert " at t = " in err[0] and "finished mujoco" in err[0] and "partial linear up to" in err[0], err
    sm = json.loads((out / "summary.json").read_text())
    assert "mujoco" in sm and "linear" not in sm
    t_fail = sm["failures"]["linear"]["t_s"]
    lin = Trajectory.load(out / "trajectory_linear.npz")
    L = 7.3152                                              # 24 ft
    assert np.max(np.abs(lin.tip)) <= 2 * L                # what is kept is inside the bound
    assert lin.t[-1] < t_fail <= lin.t[-1] + 0.005 + 1e-9   # the last kept sample is just before it
    assert Trajectory.load(out / "trajectory_mujoco.npz").t[-1] > 5.0


def test_require_key_checked_before_the_simulation(tmp_path):
    # an unknown key is refused before any work; a key of the controller's own summary is
    # checked after the run; _ft twins of every length metric exist
    import time
    t0 = time.perf_counter()
    rc, err = _run(["run", "paper-fig2", "--set", "mujoco.timestep=1e-7", "--force", "--out", str(tmp_path / "o"),
                    "--require", "mujoco.no_such_key < 1"], tmp_path)
    assert rc == 2 and "no summary key 'mujoco.no_such_key'" in err[0], err
    assert time.perf_counter() - t0 < 20            # 5e7 steps at 1e-7 s would take an hour: not flown
    assert not (tmp_path / "o").exists()
    rc, err = _run(["run", "paper-fig2", "--plant", "linear", "--out", str(tmp_path / "o"), "--quiet", *FAST,
                    "--require", "linear.residual_tip_rms_ft < 1e3", "--require", "linear.tip_at_th_m[1] < 1e3",
                    "--require", "linear.observer_tip_error_at_tf_ft < 1"], tmp_path)
    assert rc == 2 and "observer_tip_error_at_tf_ft" in err[0], err   # open loop: no observer


def test_meaningless_loop_delay_is_refused_before_work(tmp_path):
    toml = _scenario(tmp_path, "ok")
    rc, err = _run(["run", str(toml), "--set", "loop.delay_steps=10000", "--out", str(tmp_path / "o"), "--quiet",
                    *FAST], tmp_path)
    assert rc == 2 and len(err) == 1 and "loop.delay_steps = 10000" in err[0], err
    assert not (tmp_path / "o").exists()


def test_real_ctrl_c_during_user_code_is_an_interrupt(tmp_path):
    # a real SIGINT arriving while the user's step runs is the user's Ctrl-C (130), not the
    # controller's error: the runner tells the two apart
    import os
    import signal
    import time
    toml = _scenario(tmp_path, "slow")
    p = subprocess.Popen(CLI + ["run", str(toml), "--out", str(tmp_path / "o"), "--quiet", *FAST], cwd=tmp_path,
                         stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()                            # wait until the user's step runs (any load)
    while not (tmp_path / "in_step").exists() and time.monotonic() - t0 < 300 and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None and (tmp_path / "in_step").exists()
    os.kill(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT["interrupted"] == 130, err
    assert err.strip().splitlines() == ["mjslew: interrupted"], err
    assert not (tmp_path / "o").exists()


def test_saturation_without_beam_actuators_is_refused(tmp_path):
    toml = _scenario(tmp_path, "ok")
    rc, err = _run(["run", str(toml), "--set", "loop.beam_torque_limit=1.0", "--out", str(tmp_path / "o"),
                    "--quiet", *FAST], tmp_path)
    assert rc == 2 and len(err) == 1 and "loop.beam_torque_limit = 1.0" in err[0] and "no actuators" in err[0], err


def test_compiled_step_numba_cannot_compile_is_one_line(tmp_path):
    # compiled_step must be a numba-compilable function; a plain Python one that numba cannot
    # type is the user's error, named, in one line (not numba's 30-line report)
    f = tmp_path / "bad.py"
    f.write_text("import numpy as np\n"
                 "def _step(t, y, u, P):\n    u[2] = -P[0] * y[2]\n    return {'x': 1}\n"
                 "class BadCompiled:\n    compiled_step = staticmethod(lambda t, y, u, P: {'x': object()})\n"
                 "    def __init__(self, s, ctx):\n        self.n = ctx.inputs.size\n"
                 "    def reset(self):\n        pass\n"
                 "    def step(self, t, y):\n        return np.zeros(self.n)\n"
                 "    def compiled_params(self):\n        return np.array([1.0])\n")
    toml = tmp_path / "s.toml"
    toml.write_text(f'extends = "paper-fig2"\n[controller]\nkind = "{f}:BadCompiled"\ncompiled = true\n')
    rc, err = _run(["run", str(toml), "--out", str(tmp_path / "o"), "--quiet", *FAST], tmp_path)
    assert rc == 5 and len(err) == 1, err
    assert "BadCompiled.compiled_step on linear" in err[0] and "failed to compile or run" in err[0], err
