"""Sweeps: spec validation, point resolution, executors, durable rows, resume, report.

Identical-row checks compare exactly: both executors run the same code on the same machine with
BLAS pinned to one thread in every worker, so any difference is nondeterminism (a bug), not
round-off.  Wall times and the worker's host:pid are excluded (they are measurements).
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mjslew.cli import main
from mjslew.sweep import engine, spec
from mjslew.sweep.results import ResultsFile

# the engine's mechanics are checked on the 16-link chain (9x fewer steps than the 48-link
# closed-loop default; the physics of the rows is not what these tests are about)
SMALL = """
base = "paper-fig6"
plants = ["linear", "mujoco"]
mode = "grid"
[set]
"maneuver.post_s" = 0.3
"mujoco.links" = 16
[axes]
"compensator.alpha" = [3.0, 5.0]
"""

# paper-fig7 diverges on MuJoCo (at 0.23 s on 16 links, docs/claims.md); with n_O = 0 its
# design fails condition (52).  Both are rows with their status, never a crash of the sweep.
FAILING = """
base = "paper-fig7"
plants = ["linear", "mujoco"]
mode = "zip"
[set]
"maneuver.post_s" = 0.2
"mujoco.links" = 16
[axes]
"compensator.n_observed" = [3, 0]
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _strip(rows):
    return {r["hash"]: {k: v for k, v in r.items()
                        if not k.endswith("wall_s") and k not in ("host", "worker_peak_rss_MiB")} for r in rows}


# -- spec: bad files are one line, exit 2, before any work ------------------------------------

@pytest.mark.parametrize("body, needle", [
    ('base = "paper-fig6"\n[axes]\n"beam.EJ" = [1.0]\n', "unknown scenario key 'beam.EJ'"),
    ('base = "paper-fig6"\n[axes]\n"compensator.alpha" = []\n', "empty axis"),
    ('base = "paper-fig6"\n[axes]\n"compensator.alpha" = ["five"]\n', "compensator.alpha"),
    ('base = "paper-fig6"\n[axes]\n"compensator.alpha" = 5.0\n', "must be a list"),
    ('base = "paper-fig6"\nmode = "zip"\n[axes]\n"compensator.alpha" = [1.0, 2.0]\n'
     '"beam.EI" = [300.0]\n', "equal-length"),
    ('base = "paper-fig6"\nmode = "random"\n[random]\nn = 3\nranges = { "beam.EI" = [1.0, 2.0] }\n', "seed"),
    ('base = "paper-fig6"\nmode = "random"\n[random]\nn = 3\nseed = 1\nranges = { "beam.EI" = [2.0, 1.0] }\n',
     "lo <= hi"),
    ('base = "nope"\n[axes]\n"compensator.alpha" = [1.0]\n', "base = 'nope'"),
    ('base = "paper-fig6"\naxis = 1\n[axes]\n"compensator.alpha" = [1.0]\n', "sweep key 'axis'"),
    ('base = "paper-fig6"\n[axes]\n"beam" = [1.0]\n', "is a table"),
    ('base = "paper-fig6"\n[axes]\n"compensator.alpha" = [1.0, -2.0]\n', "sweep point 1 (compensator.alpha = -2.0)"),
    ('base = "paper-fig6"\n[axes]\n"actuators.positions" = [[0.5], [1.5]]\n', "actuators.positions"),
    ('base = "paper-fig6"\n[axes]\nstatus = [{"compensator.alpha" = 2.0}]\n', "row field"),
    ('base = "paper-fig6"\n[axes]\nm = [{"compensator.alpha" = 2.0}]\n"compensator.alpha" = [3.0]\n',
     "also set by"),
    ('base = "paper-fig6"\n[axes]\n"controller.kind" = ["lqgg"]\n', "controller.kind"),
    ('base = "paper-fig6"\n[axes]\n"maneuver.kind" = ["zvd"]\n', "bang-bang slew"),
    ('base = "paper-fig6"\nmetric = "mujoco.bogus"\n[axes]\n"compensator.alpha" = [2.0]\n', "not a row metric"),
    ('base = "paper-fig6"\n[set]\nmaneuver.post_s = 1.0\n[axes]\n"compensator.alpha" = [2.0]\n',
     "quote a dotted key"),
])
def test_bad_sweep_file_is_one_line_exit_2_before_work(tmp_path, capsys, body, needle):
    out = tmp_path / "out"
    rc = main(["sweep", _write(tmp_path, body), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()                        # refused before the folder was made


def test_bad_executor_options_exit_2(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    for extra in (["--workers", "0"], ["--dask-local", "0"], ["--workers", "2", "--dask-local", "2"],
                  ["--limit", "0"], ["--scheduler", "foo"], ["--scheduler", ""], ["--scheduler", "http://h:9"],
                  ["--dry-run", "--workers", "0"]):
        assert main(["sweep", f, "--out", str(tmp_path / "o"), *extra]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    assert main(["sweep", f]) == 2                 # no --out
    assert "--out" in capsys.readouterr().err


def test_grid_zip_random_points(tmp_path):
    g = spec.load(_write(tmp_path, 'base = "paper-fig6"\n[axes]\n"compensator.alpha" = [1.0, 2.0, 3.0]\n'
                                   '"sensors.positions" = [[1.0], [0.5, 1.0]]\n'))
    pts = spec.points(g)
    assert [p.values["compensator.alpha"] for p in pts] == [1.0, 1.0, 2.0, 2.0, 3.0, 3.0]   # first axis slowest
    assert pts[1].scenario.sensors.positions == (0.5, 1.0)
    assert len({p.hash for p in pts}) == 6
    z = spec.load(_write(tmp_path, 'base = "paper-fig6"\nmode = "zip"\n[axes]\n"compensator.alpha" = [1.0, 2.0]\n'
                                   '"beam.EI" = [290.0, 310.0]\n'))
    assert [(p.scenario.compensator.alpha, p.scenario.beam.EI) for p in spec.points(z)] == [(1.0, 290.0), (2.0, 310.0)]
    text = ('base = "paper-fig6"\nmode = "random"\n[random]\nn = 50\nseed = {seed}\n'
            'ranges = {{ "beam.EI" = [270.0, 330.0], "beam.zeta" = [0.005, 0.02] }}\n')
    a = spec.points(spec.load(_write(tmp_path, text.format(seed=1), "a.toml")))
    b = spec.points(spec.load(_write(tmp_path, text.format(seed=1), "b.toml")))
    c = spec.points(spec.load(_write(tmp_path, text.format(seed=2), "c.toml")))
    ei = np.array([p.scenario.beam.EI for p in a])
    assert [p.hash for p in a] == [p.hash for p in b]           # same seed, same draws
    assert [p.hash for p in a] != [p.hash for p in c]
    assert ei.min() >= 270.0 and ei.max() <= 330.0 and ei.std() > 5.0
    # the hash ignores the point's name, so equal scenarios are one point
    assert spec.scenario_hash(a[0].scenario) == spec.scenario_hash(a[0].scenario.replace(name="other"))


def test_large_sweeps_report_validation_progress(tmp_path, monkeypatch):
    monkeypatch.setattr(spec, "PROGRESS_EVERY", 4)
    sp = spec.load(_write(tmp_path, 'base = "paper-fig6"\n[axes]\n"compensator.alpha" = [1.0, 2.0, 3.0, 4.0, 5.0]\n'
                                    '"compensator.beta" = [6.0, 7.0]\n'))
    seen = []
    pts = spec.points(sp, progress=lambda done, total: seen.append((done, total)))
    assert len(pts) == 10 and seen == [(4, 10), (8, 10)]


def test_every_builtin_sweep_resolves_and_round_trips(tmp_path):
    for name in spec.builtin_names():
        sp = spec.load(name)
        pts = spec.points(sp)
        assert len(pts) == spec.count(sp) >= 4, name
        assert sp.description
        copy = spec.load(_write(tmp_path, sp.to_toml(), f"{name}-copy.toml"))   # what DIR/sweep.toml holds
        assert copy.name == name and [p.hash for p in spec.points(copy)] == [p.hash for p in pts]


# -- results file ---------------------------------------------------------------------------

def test_torn_last_line_is_dropped(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text('{"hash": "a", "status": "ok"}\n{"hash": "b", "sta')
    f = ResultsFile(p)
    assert f.dropped == len('{"hash": "b", "sta')
    assert list(f.latest()) == ["a"]
    f.append({"hash": "c", "status": "ok", "x": 1.5})
    assert [r["hash"] for r in ResultsFile(p).rows()] == ["a", "c"]
    p.write_text('{"hash": "a", "status": "ok"}\n{"hash": "b", "x": }\n')   # complete, unparsable last line
    assert list(ResultsFile(p).latest()) == ["a"]
    with pytest.raises(ValueError):                             # JSON has no NaN: rows use None
        ResultsFile(p).append({"hash": "d", "x": float("nan")})


# -- executors, resume, failures ------------------------------------------------------------

def test_pool_and_dask_give_identical_rows_and_resume_skips(tmp_path):
    f = _write(tmp_path, SMALL)
    sp = spec.load(f)
    pool = engine.run_sweep(sp, tmp_path / "pool", executor=engine.ProcessPool(2), quiet=True)
    dask = engine.run_sweep(sp, tmp_path / "dask", executor=engine.DaskCluster(local=2), quiet=True)
    assert pool.ran == dask.ran == 2 and pool.not_ok == 0
    a = _strip(ResultsFile(tmp_path / "pool" / "results.jsonl").rows())
    b = _strip(ResultsFile(tmp_path / "dask" / "results.jsonl").rows())
    assert a == b
    row = next(iter(a.values()))
    assert row["spectral_radius_post"] < 1.0 and 0.0 < row["residual_energy_peak_frac"] < 1.0
    for key in ("compensator.alpha", "status", "mujoco.tip_at_tf_ft", "linear.tip_at_tf_ft", "tip_nrmse",
                "mujoco.peak_hub_torque_Nm", "mujoco.control_energy_beam_N2m2s"):
        assert key in row, key
    assert (tmp_path / "pool" / "results.parquet").exists() and (tmp_path / "pool" / "report.md").exists()
    # resume: nothing to do, rows untouched (same wall times: not recomputed)
    before = (tmp_path / "pool" / "results.jsonl").read_text()
    again = engine.run_sweep(sp, tmp_path / "pool", executor=engine.ProcessPool(1), quiet=True)
    assert again.ran == 0 and again.skipped == 2
    assert (tmp_path / "pool" / "results.jsonl").read_text() == before


def test_failures_are_rows_and_retry(tmp_path):
    sp = spec.load(_write(tmp_path, FAILING))
    o = engine.run_sweep(sp, tmp_path / "o", executor=engine.ProcessPool(2), quiet=True)
    rows = {r["compensator.n_observed"]: r for r in o.rows}
    div, dsg = rows[3], rows[0]
    assert div["status"] == "diverged" and div["failed_plant"] == "mujoco"
    # the time of the failing step: 0.2257 s in docs/claims.md; the band allows the chain's step
    # and damping form to move it, while a row that lost its time (None, 0, t_end) fails
    assert 0.1 < div["t_fail"] < 0.5
    assert "MuJoCo" in div["message"] and div["linear.tip_at_tf_ft"] is not None   # linear metrics kept
    # the linearised truth loop predicted it (analysis/spillover: rho = 1.067 for paper-fig7)
    assert div["spectral_radius_post"] > 1.0 and div["predicted_stable_post"] is False
    assert dsg["status"] == "design_failed" and "52" in dsg["condition"]
    assert o.not_ok == 2
    report = (tmp_path / "o" / "report.md").read_text()
    assert "diverged" in report and "design_failed" in report
    again = engine.run_sweep(sp, tmp_path / "o", executor=engine.ProcessPool(1), quiet=True)
    assert again.ran == 0
    retry = engine.run_sweep(sp, tmp_path / "o", executor=engine.ProcessPool(1), quiet=True, retry_failed=True,
                             limit=1)
    assert retry.ran == 1


def test_kill_9_mid_sweep_loses_nothing_finished(tmp_path):
    """A real SIGKILL of the sweep client while points run; the rerun completes the rest."""
    text = SMALL.replace('[3.0, 5.0]', '[2.0, 3.0, 4.0, 5.0, 6.0, 8.0]')
    f = _write(tmp_path, text)
    out = tmp_path / "o"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "mjslew.cli", "sweep", f, "--out", str(out), "--workers", "1",
                             "--quiet", "--no-diagnostics"], env=env, start_new_session=True)
    res = out / "results.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and (not res.exists() or res.read_text().count("\n") < 2):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = ResultsFile(res).latest()
    assert 2 <= len(done) < 6
    o = engine.run_sweep(spec.load(f), out, executor=engine.ProcessPool(2), quiet=True, diagnostics=False)
    assert o.ran == 6 - len(done) and o.skipped == len(done)
    final = ResultsFile(res).latest()
    assert len(final) == 6 and all(final[h] == done[h] for h in done)     # finished rows kept as they were


def test_cli_dry_run_report_and_sweeps(tmp_path, capsys):
    assert main(["sweeps"]) == 0
    listed = capsys.readouterr().out
    for name in ("alpha-layout", "sensor-density", "observer-order", "placement", "truth-order"):
        assert name in listed
    assert main(["sweep", "alpha-layout", "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 30 and all("to run" in line for line in out)
    assert main(["sweep", "report", str(tmp_path)]) == 2            # not a sweep folder
    assert "sweep.toml" in capsys.readouterr().err


def test_compound_axis_sets_several_keys_and_labels_rows(tmp_path):
    text = ('base = "paper-fig6"\n[axes]\nmethod = [{label = "paper", "controller.kind" = "paper"}, '
            '{label = "ZVD", "maneuver.kind" = "zvd", "controller.kind" = "none"}]\n"truth.EI_scale" = [0.9, 1.1]\n')
    pts = spec.points(spec.load(_write(tmp_path, text)))
    assert [p.values["method"] for p in pts] == ["paper", "paper", "ZVD", "ZVD"]
    z = pts[2].scenario
    assert z.maneuver.kind == "zvd" and z.controller.kind == "none" and z.truth.EI_scale == 0.9
    assert pts[0].scenario.maneuver.kind == "bang-bang"
    for bad, needle in (('method = [{label = "a"}]', "at least one dotted"),
                        ('"a.b" = [{"beam.EI" = 1.0}]', "plain name"),
                        ('method = [{"beam.EJ" = 1.0}]', "beam.EJ"),
                        ('method = [{"beam.EI" = 1.0}, 2.0]', "mixes")):
        with pytest.raises(spec.ScenarioError, match=needle):
            spec.load(_write(tmp_path, f'base = "paper-fig6"\n[axes]\n{bad}\n', "bad.toml"))


def test_monte_carlo_rows_identical_under_the_same_seed(tmp_path):
    text = ('base = "paper-fig6"\nplants = ["linear", "mujoco"]\nmode = "random"\n[set]\n"maneuver.post_s" = 0.3\n'
            '"mujoco.links" = 16\n[random]\nn = 2\nseed = 7\nranges = { "truth.EI_scale" = [0.9, 1.1], "truth.zeta_scale" = [0.5, 2.0] }\n')
    sp = spec.load(_write(tmp_path, text))
    a = engine.run_sweep(sp, tmp_path / "a", executor=engine.ProcessPool(2), quiet=True, report=False)
    b = engine.run_sweep(sp, tmp_path / "b", executor=engine.ProcessPool(2), quiet=True, report=False)
    assert a.ran == b.ran == 2
    assert _strip(a.rows) == _strip(b.rows)
    assert len({r["mujoco.tip_at_tf_ft"] for r in a.rows}) == 2          # the draws moved the truth plant


def test_keep_trajectories_writes_one_npz_per_point(tmp_path):
    text = SMALL.replace('plants = ["linear", "mujoco"]', 'plants = ["linear"]')
    sp = spec.load(_write(tmp_path, text))
    o = engine.run_sweep(sp, tmp_path / "o", executor=engine.ProcessPool(1), quiet=True, keep_trajectories=True)
    files = sorted((tmp_path / "o" / "trajectories").glob("point-*.npz"))
    assert [f.name for f in files] == ["point-0000.npz", "point-0001.npz"]
    for f, r in zip(files, sorted(o.rows, key=lambda r: r["point"])):
        z = np.load(f)
        assert z["linear_t"].shape == z["linear_tip_m"].shape
        # the row's tip at t_f is the stored trajectory's sample nearest t_f (ft)
        i = int(np.flatnonzero(z["linear_t"] <= r["tf_s"] + 1e-9)[-1])      # the last sample at or before t_f
        assert r["linear.tip_at_tf_ft"] == pytest.approx(z["linear_tip_m"][i] / 0.3048, rel=1e-12)


def test_malformed_results_and_other_folders_are_one_line(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    out = tmp_path / "o"
    out.mkdir()
    (out / "sweep.toml").write_text(spec.load(f).to_toml())
    for body in (b'{"hash": "a", "status": "ok"}\n5\n{"hash": "b", "status": "ok"}\n',
                 b'{"hash": "a"}\n{"hash": "b", "status": "ok"}\n', b'\xff\xfe\n{"hash": "b", "status": "ok"}\n'):
        (out / "results.jsonl").write_bytes(body)
        for args in (["sweep", f, "--out", str(out)], ["sweep", "report", str(out)]):
            assert main(args) == 2
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and "line " in err and "not a sweep row" in err, err
    # a dry run never repairs: the torn tail stays until a real run takes the lock
    torn = b'{"hash": "a", "status": "ok"}\n{"hash": "b", "st'
    (out / "results.jsonl").write_bytes(torn)
    assert main(["sweep", f, "--out", str(out), "--dry-run"]) == 0
    assert (out / "results.jsonl").read_bytes() == torn
    # another kind of sweep folder, or another sweep, is refused
    cmp_dir = tmp_path / "c"
    cmp_dir.mkdir()
    (cmp_dir / "compare.toml").write_text("x = 1\n")
    other = _write(tmp_path, SMALL, "other.toml")
    for args in (["sweep", f, "--out", str(cmp_dir)], ["sweep", other, "--out", str(out)]):
        assert main(args) == 2
        assert "choose another folder" in capsys.readouterr().err
    capsys.readouterr()


def test_interrupted_cluster_start_is_closed_and_unregistered():
    # what a Ctrl-C inside LocalCluster() leaves: a cluster registered for Dask's exit hook
    # (which would fail on half-started workers and print a traceback); the cleanup closes
    # and unregisters every one of them without raising
    from dask.distributed import LocalCluster
    from distributed.deploy.spec import SpecCluster
    import logging
    levels = {n: logging.getLogger(n).level for n in ("asyncio", "distributed", "tornado")}
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
    assert cluster in SpecCluster._instances
    try:
        engine._abandon_local_clusters()
    finally:
        for n, lv in levels.items():
            logging.getLogger(n).setLevel(lv)              # the cleanup silences them for the exit
    assert cluster not in SpecCluster._instances and cluster.status.name == "closed"


def _sig_bits(pid, field):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1], 16)
    raise AssertionError(field)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/PID/status")
def test_worker_processes_do_not_take_a_terminals_ctrl_c():
    # a terminal's Ctrl-C goes to the whole process group: workers started under the guard
    # ignore SIGINT for life (SIG_IGN survives exec; Python then installs no handler), so
    # only the command is interrupted and stops them, instead of every worker printing a
    # KeyboardInterrupt traceback; a worker started outside it takes the signal
    import multiprocessing as mp
    import signal as sg
    bit = 1 << (sg.SIGINT - 1)
    before = sg.getsignal(sg.SIGINT)
    with engine.workers_ignore_sigint():
        guarded = mp.get_context("spawn").Process(target=time.sleep, args=(30,))
        guarded.start()
    assert sg.getsignal(sg.SIGINT) is before                                # restored here
    plain = mp.get_context("spawn").Process(target=time.sleep, args=(30,))
    plain.start()
    try:
        time.sleep(1.0)                                   # both past interpreter start-up
        assert _sig_bits(guarded.pid, "SigIgn") & bit
        assert not _sig_bits(plain.pid, "SigIgn") & bit
    finally:
        for p in (guarded, plain):
            p.terminate()
            p.join()
