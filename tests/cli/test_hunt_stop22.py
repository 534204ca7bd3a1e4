"""Failures of the stop-22 bad-input hunt (448 cases, 10 not clean), each a test with a real
process or a real run: one line, the documented exit code, outputs where the user asked."""

import subprocess
import sys

CLI = [sys.executable, "-m", "mjslew.cli"]


def _run(args, cwd):
    r = subprocess.run(CLI + args, capture_output=True, text=True, cwd=cwd)
    return r.returncode, r.stderr.strip().splitlines()


def test_python_dash_m_mjslew_is_the_command():
    r = subprocess.run([sys.executable, "-m", "mjslew", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("mjslew "), r.stderr


def test_empty_methods_list_is_refused(tmp_path):
    rc, err = _run(["compare", "paper-fig6", "--methods", "", "--out", str(tmp_path / "c")], tmp_path)
    assert rc == 2 and len(err) == 1 and "--methods" in err[0] and not (tmp_path / "c").exists()


def test_compare_list_names_the_scenarios_own_controller(tmp_path):
    (tmp_path / "c.py").write_text("import numpy as np\nclass Z:\n    def __init__(self, s, ctx):\n"
                                   "        self.n = ctx.inputs.size\n    def reset(self):\n        pass\n"
                                   "    def step(self, t, y):\n        return np.zeros(self.n)\n")
    (tmp_path / "s.toml").write_text('extends = "paper"\n[controller]\nkind = "c.py:Z"\n')
    r = subprocess.run(CLI + ["compare", str(tmp_path / "s.toml"), "--list"], capture_output=True, text=True)
    assert r.returncode == 0 and "Z (scenario)" in r.stdout


def test_out_name_too_long_is_one_line(tmp_path):
    rc, err = _run(["run", "paper", "--out", "x" * 300], tmp_path)
    assert rc == 2 and len(err) == 1 and "--out" in err[0] and "too long" in err[0]


def test_vehicle_tip_keys_are_require_keys(tmp_path):
    rc, err = _run(["run", "two-arrays", "--plant", "linear", "--set", "maneuver.post_s=0.2", "--out", "o",
                    "--quiet", "--require", "linear.max_abs_tip_px_ft < 100",
                    "--require", "linear.residual_tip_mx_rms_m < 10"], tmp_path)
    assert rc == 0, err
    rc, err = _run(["run", "two-arrays", "--plant", "linear", "--out", "o2", "--quiet",
                    "--require", "linear.max_abs_tip_zz_ft < 100"], tmp_path)
    assert rc == 2 and len(err) == 1 and not (tmp_path / "o2").exists()


def test_outputs_land_at_out_even_if_user_code_changes_directory(tmp_path):
    (tmp_path / "away").mkdir()
    (tmp_path / "c.py").write_text(
        "import os\nimport numpy as np\nclass Wander:\n    def __init__(self, s, ctx):\n"
        "        self.n = ctx.inputs.size\n    def reset(self):\n"
        f"        os.chdir({str(tmp_path / 'away')!r})\n"
        "    def step(self, t, y):\n        return np.zeros(self.n)\n")
    (tmp_path / "s.toml").write_text('extends = "paper"\n[controller]\nkind = "c.py:Wander"\n[maneuver]\npost_s = 0.2\n')
    rc, err = _run(["run", "s.toml", "--plant", "linear", "--out", "out", "--quiet"], tmp_path)
    assert rc == 0, err
    assert (tmp_path / "out" / "summary.json").exists()
    assert not any((tmp_path / "away").iterdir())             # nothing written where it wandered
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".mjslew-tmp-")]


def test_sigterm_while_user_code_runs_is_143_not_a_user_error(tmp_path):
    # SIGTERM is raised as an exception in the main thread; the guards around the user's code
    # (which turn its BaseExceptions into exit 5) must let it pass
    import os
    import signal
    import time
    (tmp_path / "c.py").write_text(
        "import os, time\nimport numpy as np\nclass Slow:\n    def __init__(self, s, ctx):\n"
        "        self.n = ctx.inputs.size\n    def reset(self):\n        pass\n"
        "    def step(self, t, y):\n        if not os.path.exists('in_step'):\n"
        "            open('in_step', 'w').close()\n        time.sleep(0.002)\n        return np.zeros(self.n)\n")
    (tmp_path / "s.toml").write_text('extends = "paper"\n[controller]\nkind = "c.py:Slow"\n')
    p = subprocess.Popen(CLI + ["run", "s.toml", "--plant", "linear", "--out", "o", "--quiet"], cwd=tmp_path,
                         stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (tmp_path / "in_step").exists() and time.monotonic() - t0 < 120 and p.poll() is None:
        time.sleep(0.05)
    assert p.poll() is None
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert "Traceback" not in err and not (tmp_path / "o").exists()
