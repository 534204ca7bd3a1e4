"""A user's controller that raises a BaseException subclass (neither Exception nor SystemExit /
KeyboardInterrupt) is still the user's error: one line naming class, method, plant and time,
exit 5 (found by the stop-22 bad-input hunt: it printed a traceback)."""

import subprocess
import sys

CTL = '''
import numpy as np
class Boom(BaseException):
    pass
class BaseExcStep:
    def __init__(self, scenario, ctx):
        self.n = ctx.inputs.size
    def reset(self):
        pass
    def step(self, t, y):
        if t > 0.01:
            raise Boom("custom base exception")
        return np.zeros(self.n)
'''


def test_base_exception_from_user_step_is_one_line_exit_5(tmp_path):
    (tmp_path / "c.py").write_text(CTL)
    (tmp_path / "s.toml").write_text('extends = "paper"\n[controller]\nkind = "c.py:BaseExcStep"\n'
                                     '[maneuver]\npost_s = 0.2\n')
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "run", str(tmp_path / "s.toml"), "--plant", "linear",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 5 and len(lines) == 1, r.stderr
    assert "BaseExcStep.step on linear at t = " in lines[0] and "raised Boom" in lines[0]
