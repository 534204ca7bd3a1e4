"""Per-process costs: what the CLI loads for commands that do not simulate, and BLAS pinning.

(The import time itself is a bench number, scripts/bench.py; here only what is imported.)
"""
import json
import os
import subprocess
import sys
from pathlib import Path


SRC = str(Path(__file__).resolve().parents[2] / "src")
HEAVY = ("mujoco", "numba", "scipy", "matplotlib", "llvmlite")
BLAS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _python(code: str, **env_set):
    env = {k: v for k, v in os.environ.items() if k not in BLAS}
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.update(env_set)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_cli_commands_that_do_not_simulate_load_no_heavy_module():
    code = ("import sys, json, contextlib, io\n"
            "import mjslew.cli as c\n"
            "after_import = [m for m in %r if m in sys.modules]\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    c.main(['scenarios']); c.main(['show', 'paper-fig6', '--set', 'beam.EI=300'])\n"
            "    try:\n"
            "        c.main(['--help'])\n"
            "    except SystemExit:\n"
            "        pass\n"
            "print(json.dumps([after_import, [m for m in %r if m in sys.modules]]))" % (HEAVY, HEAVY))
    after_import, after_commands = _python(code)
    assert after_import == [] and after_commands == []


def test_cli_import_pins_blas_unless_the_user_chose():
    code = "import os, json, sys; import mjslew.cli; print(json.dumps({v: os.environ.get(v) for v in %r}))" % (BLAS,)
    assert _python(code) == {v: "1" for v in BLAS}
    # a user's choice (any one of them) is left as it is, and nothing else is set
    assert _python(code, OMP_NUM_THREADS="3") == {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": "3",
                                                  "MKL_NUM_THREADS": None}


def test_pin_blas_reports_what_it_could_do():
    code = ("import json\nfrom mjslew.threads import pin_blas\nfirst = pin_blas()\n"
            "import numpy\nsecond = pin_blas()\nprint(json.dumps([first, second]))")
    first, second = _python(code)
    assert first == "env" and second == "user"       # the first call set the variables
    code = "import json, numpy\nfrom mjslew.threads import pin_blas\nprint(json.dumps(pin_blas()))"
    assert _python(code) in ("threadpoolctl", "late")  # numpy already loaded
