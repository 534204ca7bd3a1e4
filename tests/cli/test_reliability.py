"""Bad inputs, resource limits, output folders, signals: what a user can cause gets one line.

Every refusal here must happen before heavy work, so the whole table runs in seconds: the
resource-limit cases are estimated, not attempted.
"""
import fcntl
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mjslew import budget
from mjslew.model import mjcf
from mjslew import scenario
from mjslew.cli import main

CLI = [sys.executable, "-m", "mjslew.cli"]


def _one_line_error(capsys, argv, *needles):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, (argv, err)
    assert len(err) == 1 and err[0].startswith("mjslew: error: "), err
    for n in needles:
        assert n in err[0], (n, err[0])
    return err[0]


# (argv, words the one-line message must contain).  The scenario keys named are the ones
# that cause the refusal, and a soft limit offers --force.
BAD = [
    (["run", "paper-fig2", "--set", "maneuver.tf=1e-6", "--plant", "mujoco"], ["maneuver.tf", ">= 10 steps"]),
    (["run", "paper-fig2", "--set", "maneuver.tf=1e-6", "--plant", "both"], ["maneuver.tf"]),
    (["run", "paper-fig2", "--set", "maneuver.post_s=1e7", "--plant", "mujoco"], ["maneuver.post_s", "--force"]),
    (["run", "paper-fig2", "--set", "mujoco.timestep=1e-9", "--plant", "mujoco"], ["mujoco.timestep", "--force"]),
    (["run", "paper-fig6", "--set", "compensator.grid_dt=1e-7", "--plant", "linear"],
     ["compensator.grid_dt", "--force"]),
    (["run", "paper-fig2", "--set", "beam.EI=1e12", "--plant", "mujoco"], ["automatic", "beam.EI", "--force"]),
    (["design", "paper-fig6", "--set", "compensator.grid_dt=1e-8", "--no-search"], ["compensator.grid_dt"]),
    (["render", "paper-fig2", "--magnify", "nan"], ["--magnify"]),
    (["render", "paper-fig2", "--fps", "nan"], ["--fps"]),
    (["render", "paper-fig2", "--magnify", "inf"], ["--magnify"]),
    (["run", "paper-fig2", "--set", "mujoco.links=401"], ["mujoco.links", "2..400"]),
    (["validity", "paper", "--c", "0.1,nan"], ["--c"]),
]


@pytest.mark.parametrize("argv,needles", BAD, ids=[" ".join(a[:4]) for a, _ in BAD])
def test_bad_input_is_one_line_before_work(tmp_path, capsys, argv, needles):
    out = tmp_path / ("v.mp4" if argv[0] == "render" else "out")
    argv = argv + ([] if argv[0] == "design" else ["--out", str(out)])
    t0 = time.perf_counter()
    _one_line_error(capsys, argv, *needles)
    assert time.perf_counter() - t0 < 30             # estimated, never attempted
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []   # no partial output, no temporaries


def test_wall_time_estimate_refuses_a_dense_200_link_plain_chain(tmp_path, capsys):
    # the stepped model (200 links, compiled passive damping) ~0.5 ms a step x 3e7 steps
    # (dt = 6.6 us): ~4 h measured here; the limit is 1 h, so a machine would have to be
    # 4x faster for this case to run
    _one_line_error(capsys, ["run", "paper-fig2", "--set", "mujoco.links=200", "--set", "mujoco.rule=plain",
                             "--set", "maneuver.post_s=200", "--plant", "mujoco", "--out", str(tmp_path / "o")],
                    "mujoco.links = 200", "--force")


def test_estimate_counts_steps_and_memory():
    s = scenario.load("paper-fig2", ["maneuver.post_s=1e7"])
    est = budget.estimate_run(s, 1e-3, ("linear", "mujoco"), n_dofs=19, n_sensor_data=40, n_controls=7)
    # closed form: ceil((t_f + post_s) / dt) steps, one sample per 5 steps
    assert est.steps == int(np.ceil((s.maneuver.duration + 1e7) / 1e-3))
    assert est.samples == est.steps // 5 + 1
    assert est.bytes > 2 * est.steps * 8             # at least the per-step feedforward per plant
    with pytest.raises(budget.ResourceError, match="maneuver.post_s"):
        budget.check_run(s, est)


def test_non_utf8_scenario_file(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_bytes(b'name = "x\xff"\n')
    _one_line_error(capsys, ["show", str(p)], "not UTF-8", "0xff")


def test_out_below_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    _one_line_error(capsys, ["run", "paper-fig2", "--out", str(f / "sub")], "is a file")


def test_unwritable_out_refused_before_simulating(capsys):
    # /proc admits no new entries (even for root): the write probe fails at once
    for argv in (["run", "paper-fig2", "--out", "/proc/mjslew-x"],
                 ["validity", "paper", "--c", "0.5", "--out", "/proc/mjslew-v"],
                 ["figures", "--out", "/proc/mjslew-f"],
                 ["model", "paper", "-o", "/proc/mjslew-m.xml"]):
        t0 = time.perf_counter()
        _one_line_error(capsys, argv, "cannot write there")
        assert time.perf_counter() - t0 < 10


def test_model_not_written_when_scene_unwritable(tmp_path, capsys):
    m = tmp_path / "m.xml"
    _one_line_error(capsys, ["model", "paper", "-o", str(m), "--scene", "/proc/mjslew-s.xml"], "--scene")
    assert not m.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("gl,env_extra,needle", [
    ("bogus", {}, "not a MuJoCo GL backend"),
    ("glfw", {"DISPLAY": ""}, "needs a display"),
])
def test_gl_backend_problems_are_one_line(tmp_path, gl, env_extra, needle):
    env = {**os.environ, "MUJOCO_GL": gl, **env_extra}
    if not env_extra.get("DISPLAY", "x"):
        env.pop("DISPLAY", None)
    r = subprocess.run(CLI + ["render", "paper-fig2", "--out", str(tmp_path / "v.mp4")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "osmesa" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_broken_pipe_is_quiet():
    p = subprocess.Popen(CLI + ["scenarios"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()                                  # the reader is gone before anything is written
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert "Traceback" not in err and p.returncode == 141, err


def test_version_and_plant_default_in_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and "mjslew 0." in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "default: both" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------
# calibration at any link count
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("links", [30, 31, 32, 40, 200])
def test_calibration_converges_at_any_link_count(paper, links):
    # these counts failed the old absolute 1e-12 stop (eigen-solver floor ~eps cond(M) ~ n^4);
    # the condensed solver reaches ~1e-13 everywhere: asserted 1e-10, the accept level of
    # mjcf.CAL_ACCEPT with a 10x margin
    ch = mjcf.build(paper, links=links)
    assert np.max(np.abs(ch.frequencies_hz[:7] / ch.target_hz - 1)) < 1e-10
    assert ch.info["max_log_residual"] < mjcf.CAL_ACCEPT


def test_calibration_failure_is_one_line(paper):
    from mjslew.model.beam import HubBeam
    hb = HubBeam.from_scenario(paper)
    with pytest.raises(mjcf.CalibrationError, match="mujoco.links = 8"):
        # one evaluation, no Newton step: the plain rule misses by ~2e-2 in log(omega^2)
        mjcf.calibrate(hb, 8, mjcf.continuum_modes(hb, 7, 40).omega, max_iter=1)


# ------------------------------------------------------------------------------------------
# output folders
# ------------------------------------------------------------------------------------------

def _run_cli(argv, **kw):
    return subprocess.run(CLI + argv, capture_output=True, text=True, timeout=300, **kw)


def test_folder_holds_one_run_and_is_replaced_whole(tmp_path, capsys):
    d = tmp_path / "D"
    assert main(["run", "paper-fig2", "--plant", "both", "--out", str(d), "--quiet"]) == 0
    assert (d / "trajectory_linear.npz").exists()
    assert main(["run", "paper-fig2", "--plant", "mujoco", "--out", str(d), "--quiet"]) == 0
    names = sorted(p.name for p in d.iterdir())
    assert names == ["effort.png", "hub.png", "manifest.json", "summary.json", "tip.png",
                     "trajectory_mujoco.npz"]
    man = json.loads((d / "manifest.json").read_text())
    assert sorted(man["files"]) == [n for n in names if n != "manifest.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]      # no temporaries, no lock left


def test_folder_with_foreign_files_is_refused(tmp_path, capsys):
    d = tmp_path / "D"
    d.mkdir()
    (d / "thesis.tex").write_text("precious")
    _one_line_error(capsys, ["run", "paper-fig2", "--out", str(d)], "not one mjslew run", "thesis.tex")
    assert (d / "thesis.tex").read_text() == "precious"


def test_concurrent_writer_is_refused(tmp_path, capsys):
    d = tmp_path / "D"
    # hold the lock as a running mjslew would
    with open(tmp_path / ".D.lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        f.write("12345")
        f.flush()
        _one_line_error(capsys, ["run", "paper-fig2", "--out", str(d)], "another mjslew process")
    assert not d.exists()


def test_two_real_runs_into_one_folder(tmp_path):
    d = str(tmp_path / "D")
    a = subprocess.Popen(CLI + ["run", "paper-fig2", "--plant", "mujoco", "--out", d, "--quiet"],
                         stderr=subprocess.PIPE, text=True)
    lock = tmp_path / ".D.lock"
    t0 = time.perf_counter()
    while not lock.exists() and a.poll() is None and time.perf_counter() - t0 < 60:
        time.sleep(0.01)
    b = _run_cli(["run", "paper-fig2", "--plant", "mujoco", "--out", d, "--quiet"])
    a.wait(timeout=300)
    assert a.returncode == 0
    if b.returncode != 0:                             # b started while a held the lock
        assert b.returncode == 2 and "another mjslew process" in b.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]


@pytest.mark.slow
@pytest.mark.parametrize("how,rc", [("kill", -signal.SIGKILL), ("term", 143)])
def test_killed_during_write_leaves_nothing_half_done(tmp_path, how, rc):
    d = tmp_path / "D"
    assert main(["run", "paper-fig2", "--plant", "linear", "--out", str(d), "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    r = _run_cli(["run", "paper-fig2", "--plant", "both", "--out", str(d), "--quiet"],
                 env={**os.environ, "MJSLEW_FAULT": f"{how}@write"})
    assert r.returncode == rc, r.stderr
    assert "Traceback" not in r.stderr
    # the previous run is untouched: all of it, none of the new one
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    left = sorted(p.name for p in tmp_path.iterdir())
    if how == "term":
        assert left == ["D"]                          # SIGTERM cleans up like Ctrl-C
    else:
        assert any(n.startswith(".mjslew-tmp-") for n in left)   # SIGKILL cannot; the next run does
    assert main(["run", "paper-fig2", "--plant", "both", "--out", str(d), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]
    assert (d / "trajectory_linear.npz").exists() and (d / "trajectory_mujoco.npz").exists()


def test_render_leaves_no_temporaries_after_a_kill(tmp_path):
    # an orphaned temp from a killed render is removed by the next writer of that path
    orphan = tmp_path / ".v.mp4.abcd1234.mp4"
    orphan.write_bytes(b"\0" * 48)
    from mjslew.io import output_file
    with output_file(tmp_path / "v.mp4") as tmp:
        tmp.write_bytes(b"video")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


# found by a bad-input hunt: each was a traceback, a hang or a late error
HUNT = [
    (["design", "riccati-demo", "--set", "compensator.alpha=1e6"], ["compensator.alpha"]),
    (["design", "riccati-demo", "--set", "riccati_demo.t_end=nan"], ["riccati_demo.t_end"]),
    (["design", "riccati-demo", "--set", "riccati_demo.t_end=0"], ["riccati_demo.t_end"]),
    (["design", "riccati-demo", "--set", "riccati_demo.phi0=1e300"], ["riccati_demo.phi0"]),
    (["design", "riccati-demo", "--set", "riccati_demo.zeta=nan"], ["riccati_demo.zeta"]),
    (["design", "riccati-demo", "--set", "riccati_demo.alphas=[nan]"], ["riccati_demo.alphas"]),
    (["modes", "paper", "--set", "model.n_elements=100000"], ["model.n_elements"]),
    (["modes", "paper", "--set", "beam.rho=1e-12"], ["beam.rho"]),
    (["modes", "paper", "--set", "beam.length=1e-6"], ["beam.length"]),
    (["modes", "paper", "--set", "reference.frequencies_hz=[0,0]"], ["reference.frequencies_hz"]),
    (["design", "paper-fig6", "--no-search", "--set", "compensator.rigid_r=1e-300"], ["compensator.rigid_r"]),
    (["design", "paper-fig6", "--no-search", "--set", "compensator.q_weight=1e300"], ["compensator.q_weight"]),
]


@pytest.mark.parametrize("argv,needles", HUNT, ids=[" ".join(a[-1:]) for a, _ in HUNT])
def test_bad_input_hunt_cases(capsys, argv, needles):
    t0 = time.perf_counter()
    _one_line_error(capsys, argv, *needles)
    assert time.perf_counter() - t0 < 10


def test_heavy_damping_gets_a_stable_automatic_step(paper):
    # semi-implicit Euler with explicit damping is stable for w dt < 2 (sqrt(1 + z^2) - z):
    # at zeta = 0.9 that is 0.89, below the undamped rule's 1.2 (it diverged at t = 0.045 s)
    s = scenario.load("paper", ["beam.zeta=0.9"])
    ch = mjcf.build(s)
    w = 2 * np.pi * ch.frequencies_hz.max()
    assert w * ch.timestep < 2 * (np.sqrt(1 + 0.81) - 0.9)
    # and the light damping of the paper keeps the published step
    assert mjcf.build(paper).timestep == pytest.approx(0.00104, rel=1e-12)


def test_symlinked_out_writes_through(tmp_path):
    target = tmp_path / "r1"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    assert main(["run", "paper-fig2", "--plant", "linear", "--out", str(link), "--quiet"]) == 0
    assert link.is_symlink() and (target / "summary.json").exists()


def test_a_pre_manifest_run_folder_is_never_replaced(tmp_path, capsys):
    # mjslew < 0.2 wrote run folders without manifest.json; names alone cannot tell them from the
    # user's own files, so such a folder is refused (issue 18) and left as it was
    old = tmp_path / "old"
    old.mkdir()
    for n in ("summary.json", "tip.png", "hub.png", "trajectory_mujoco.npz"):
        (old / n).write_text("x")
    _one_line_error(capsys, ["run", "paper-fig2", "--plant", "linear", "--set", "maneuver.post_s=0.5",
                             "--out", str(old)], "manifest")
    assert sorted(p.name for p in old.iterdir()) == ["hub.png", "summary.json", "tip.png",
                                                      "trajectory_mujoco.npz"]
    assert all((old / n).read_text() == "x" for n in ("summary.json", "tip.png"))
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "summary.json").write_text("x")
    (mixed / "notes.txt").write_text("mine")
    _one_line_error(capsys, ["run", "paper-fig2", "--out", str(mixed)], "notes.txt")
