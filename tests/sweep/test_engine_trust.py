"""Trust in the sweep engine (issue 18): no stale row reused, failures up front in one line,
rows that are errors give a non-zero exit, writes checked before work, no process left behind.

Every test here runs real processes (a spawned pool, real sockets, a real SIGKILL) on the
16-link chain with short runs; nothing the engine relies on is mocked.
"""

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from mjslew.cli import main
from mjslew.errors import EXIT
from mjslew.sweep import compare, engine, spec
from mjslew.sweep.results import ResultsFile

FT = 0.3048

ONE = """
base = "paper-fig6"
plants = {plants}
[set]
"maneuver.post_s" = 0.3
"mujoco.links" = 16
[axes]
"compensator.alpha" = {alphas}
"""

# a user controller: zero perturbation inputs (what controller.kind = "none" does), from a file
ZERO = '''
import numpy as np

class Zero:
    def __init__(self, scenario, ctx):
        self.n = ctx.inputs.size
        self.gain = scenario.controller.params.get("gain", 0.0)

    def reset(self):
        pass

    def step(self, t, y):
        return np.zeros(self.n)


class Boom(Zero):
    def step(self, t, y):
        raise RuntimeError("boom")
'''


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# -- 1. a row is reused only for the same work ------------------------------------------------

def test_changing_plants_reruns_the_point_and_flies_mujoco(tmp_path, capsys, monkeypatch):
    f = tmp_path / "s.toml"
    _write(f, ONE.format(plants='["linear"]', alphas="[3.0]"))
    out = tmp_path / "o"
    a = engine.run_sweep(spec.load(str(f)), out, executor=engine.ProcessPool(1), quiet=True, report=False)
    assert a.ran == 1 and a.rows[0]["status"] == "ok"
    assert "mujoco.tip_at_tf_ft" not in a.rows[0]
    capsys.readouterr()
    _write(f, ONE.format(plants='["linear", "mujoco"]', alphas="[3.0]"))     # same sweep, one more plant
    sp = spec.load(str(f))
    b = engine.run_sweep(sp, out, executor=engine.ProcessPool(1), quiet=True, report=False)
    line = _one_line(capsys.readouterr().err)
    assert b.ran == 1 and b.rerun == 1 and b.skipped == 0, line
    assert "1 finished point(s) rerun" in line and "plants linear -> linear+mujoco" in line
    row = b.rows[0]
    # MuJoCo flew: its own metrics and wall time are in the row (the stale row had none)
    assert row["mujoco.tip_at_tf_ft"] is not None and row["mujoco.wall_s"] > 0.0
    assert len(ResultsFile(out / "results.jsonl").rows()) == 2          # the old row kept, the new one wins
    # the same work again: nothing to do; each other part of the key reruns it
    assert engine.plan(sp, out)[1] == []
    assert len(engine.plan(sp, out, keep_trajectories=True)[1]) == 1
    assert len(engine.plan(sp, out, diagnostics=False)[1]) == 1
    import mjslew
    monkeypatch.setattr(mjslew, "__version__", mjslew.__version__ + ".post1")
    assert len(engine.plan(sp, out)[1]) == 1

    # -- 9. every length metric of the row in metres and in feet, the same value
    for k, v in row.items():
        if k.endswith("_m") and k[:-2] + "_ft" in row and v is not None:
            # 1e-12: one division by the exact 0.3048 each way, nothing else between them
            assert row[k[:-2] + "_ft"] == pytest.approx(v / FT, rel=1e-12), k
    for p in ("linear", "mujoco"):
        for b_ in ("max_abs_tip", "tip_at_tf", "tip_at_t1", "residual_tip_rms"):
            assert f"{p}.{b_}_m" in row and f"{p}.{b_}_ft" in row


def test_metric_accepts_both_units(tmp_path):
    for i, m in enumerate(("mujoco.residual_tip_rms_ft", "mujoco.residual_tip_rms_m", "linear.max_abs_tip_m",
                           "mujoco.observer_tip_error_at_tf_ft")):
        body = f'base = "paper-fig6"\nmetric = "{m}"\n[axes]\n"compensator.alpha" = [2.0]\n'
        assert spec.load(_write(tmp_path / f"m{i}.toml", body)).metric == m


# -- 8. FILE.py:Name in a sweep file is beside the sweep file; 1. its content is in the key --

def test_user_controller_file_is_resolved_beside_the_sweep_file_and_keyed_by_content(tmp_path, monkeypatch):
    cfg = tmp_path / "cfg"
    ctl = cfg / "ctl.py"
    _write(ctl, ZERO)
    f = _write(cfg / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]").replace(
        '"mujoco.links" = 16', '"mujoco.links" = 16\n"controller.kind" = "ctl.py:Zero"'))
    elsewhere = tmp_path / "run-here"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)                        # ctl.py is not in the working directory
    sp = spec.load(f)
    pts = spec.points(sp)
    assert pts[0].scenario.controller.kind == f"{ctl.resolve()}:Zero"   # absolute, what workers get
    assert f"{ctl.resolve()}:Zero" in sp.to_toml()                       # and DIR/sweep.toml
    table = spec.load(_write(cfg / "t.toml", 'base = "paper-fig6"\n[set]\n"maneuver.file" = "accel.csv"\n'
                                             '[axes]\n"compensator.alpha" = [2.0]\n'))
    assert dict(table.fixed)["maneuver.file"] == str((cfg / "accel.csv").resolve())   # a data file, too
    out = tmp_path / "o"
    o = engine.run_sweep(sp, out, executor=engine.ProcessPool(1), quiet=True, report=False)
    assert o.rows[0]["status"] == "ok", o.rows[0]["message"]            # the worker found and flew it
    assert engine.plan(sp, out)[1] == []
    ctl.write_text(ZERO + "\n# edited\n")                                # the user edits the controller
    todo = engine.plan(sp, out)[1]
    assert [p.hash for p in todo] == [pts[0].hash]
    r = ResultsFile(out / "results.jsonl").latest()[pts[0].hash]
    assert "ctl.py changed" in engine._why(r["work"], engine.work(pts[0], sp.plants))


# -- 2. a sweep whose every point is refused fails up front -------------------------------------

def test_every_point_refused_is_refused_up_front_and_some_refused_is_exit_6(tmp_path, capsys):
    # post_s = 1e5 s on the 16-link chain's ~1e-4 s step: ~1e9 steps, over budget.MAX_STEPS = 5e7
    refused = ONE.format(plants='["linear"]', alphas="[3.0, 5.0]").replace('"maneuver.post_s" = 0.3',
                                                                            '"maneuver.post_s" = 1e5')
    out = tmp_path / "o"
    t0 = time.perf_counter()
    rc = main(["sweep", _write(tmp_path / "r.toml", refused), "--out", str(out), "--workers", "1"])
    line = _one_line(capsys.readouterr().err)
    assert rc == EXIT["input"] and "every point to run (2) is refused" in line and "physics steps" in line
    assert time.perf_counter() - t0 < 30 and not out.exists()          # nothing computed, nothing written
    # one point runnable, one refused: the sweep runs, and the refused row makes the exit 6
    mixed = ONE.format(plants='["linear"]', alphas="[3.0]").replace(
        '[axes]\n"compensator.alpha" = [3.0]', '[axes]\n"maneuver.post_s" = [0.3, 1e5]').replace(
        '"maneuver.post_s" = 0.3\n', '')
    rc = main(["sweep", _write(tmp_path / "m.toml", mixed), "--out", str(out), "--workers", "1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT["rows"] == 6, err
    assert "1 of 2 rows are errors" in _one_line(err)
    rows = {r["maneuver.post_s"]: r for r in ResultsFile(out / "results.jsonl").rows()}
    assert rows[0.3]["status"] == "ok" and rows[1e5]["status"] == "error"


# -- 3. rows that are errors: exit 6; a divergence is a finding, exit 0 -----------------------

def test_error_rows_exit_6_and_findings_exit_0(tmp_path, capsys):
    _write(tmp_path / "ctl.py", ZERO)
    boom = ONE.format(plants='["linear"]', alphas="[3.0]").replace(
        '"mujoco.links" = 16', '"mujoco.links" = 16\n"controller.kind" = "ctl.py:Boom"')
    rc = main(["sweep", _write(tmp_path / "b.toml", boom), "--out", str(tmp_path / "b"), "--workers", "1",
               "--quiet"])
    line = _one_line(capsys.readouterr().err)
    assert rc == 6 and "boom" in line
    # paper-fig7 diverges on MuJoCo (docs/claims.md): a finding, not an error
    fig7 = ('base = "paper-fig7"\nplants = ["linear", "mujoco"]\n[set]\n"maneuver.post_s" = 0.2\n'
            '"mujoco.links" = 16\n[axes]\n"compensator.n_observed" = [3]\n')
    rc = main(["sweep", _write(tmp_path / "f7.toml", fig7), "--out", str(tmp_path / "f7"), "--workers", "1",
               "--quiet", "--no-diagnostics"])
    assert rc == 0
    assert ResultsFile(tmp_path / "f7" / "results.jsonl").rows()[0]["status"] == "diverged"


# -- 7. compare: the scenario's own controller is a method; its params stay out of the baselines

def test_compare_flies_the_scenarios_controller_and_keeps_its_params_from_the_baselines(tmp_path, capsys):
    _write(tmp_path / "ctl.py", ZERO)
    text = ('extends = "paper-fig6"\n[mujoco]\nlinks = 16\n[maneuver]\npost_s = 0.3\n'
            '[controller]\nkind = "ctl.py:{cls}"\nparams = {{ gain = 2.0 }}\n')
    scen = _write(tmp_path / "mine.toml", text.format(cls="Zero").replace("ctl.py", str(tmp_path / "ctl.py")))
    pts = {p.values["method"]: p.scenario for p in compare.points(scen, band=0.0)}
    assert "Zero (scenario)" in pts
    assert pts["Zero (scenario)"].controller.params == {"gain": 2.0}
    assert pts["LQG (non-rotating)"].controller.params == {}
    assert pts["paper compensator"].controller.params == {}
    assert pts["bang-bang"].controller is None
    # the LQG flies (its own params check refused the user's "gain" before) next to the user's
    o = compare.run_compare(scen, tmp_path / "cmp", methods=["LQG (non-rotating)", compare.OWN], band=0.0,
                            executor=engine.ProcessPool(2), quiet=True, plants=("linear",))
    rows = {r["method"]: r for r in o.rows}
    assert set(rows) == {"LQG (non-rotating)", "Zero (scenario)"}
    assert all(r["status"] == "ok" for r in rows.values()), rows
    assert o.errors == 0
    assert "| Zero (scenario) | linear |" in (tmp_path / "cmp" / "compare.md").read_text()
    # a scenario controller that raises: the comparison finishes and exits 6, one line
    boom = _write(tmp_path / "boom.toml", text.format(cls="Boom").replace("ctl.py", str(tmp_path / "ctl.py")))
    rc = main(["compare", boom, "--methods", "scenario controller", "--band", "0", "--out", str(tmp_path / "b"),
               "--workers", "1", "--quiet"])
    line = _one_line(capsys.readouterr().err)
    assert rc == 6 and "boom" in line, line


# -- 4. a point that cannot be recorded is not computed ---------------------------------------

def test_unwritable_results_fail_before_the_first_point(tmp_path, capsys):
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    out = tmp_path / "o"
    (out / "results.jsonl").mkdir(parents=True)          # a directory where the rows go
    t0 = time.perf_counter()
    assert main(["sweep", f, "--out", str(out), "--workers", "1"]) == EXIT["write"] == 4
    line = _one_line(capsys.readouterr().err)
    assert "results.jsonl" in line and "directory" in line
    assert time.perf_counter() - t0 < 10 and sorted(p.name for p in out.iterdir()) == ["results.jsonl"]
    # --keep-trajectories with a file where the trajectories folder goes: refused before work
    out2 = tmp_path / "o2"
    out2.mkdir()
    (out2 / "results.jsonl").write_text("")              # a sweep folder (an earlier start of this sweep)
    (out2 / "trajectories").write_text("mine")
    assert main(["sweep", f, "--out", str(out2), "--workers", "1", "--keep-trajectories"]) == 4
    assert "trajectories" in _one_line(capsys.readouterr().err)
    assert (out2 / "results.jsonl").read_text() == "" and (out2 / "trajectories").read_text() == "mine"


def test_a_file_size_limit_fails_before_the_first_point(tmp_path):
    """``ulimit -f`` at the size results.jsonl already has: the next row could not be appended."""
    import resource
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    out = tmp_path / "o"
    out.mkdir()
    (out / "results.jsonl").write_text('{"hash": "0000000000000000", "status": "ok", "pad": "' + "x" * 4000 + '"}\n')
    limit = (out / "results.jsonl").stat().st_size

    def lim():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    p = subprocess.run([sys.executable, "-m", "mjslew.cli", "sweep", f, "--out", str(out), "--workers", "1"],
                       preexec_fn=lim, capture_output=True, text=True, timeout=120)
    assert p.returncode == 4, p.stderr
    line = _one_line(p.stderr)
    assert "results.jsonl" in line and "File too large" in line
    assert (out / "results.jsonl").stat().st_size == limit


def test_a_write_failure_mid_sweep_stops_it_at_once(tmp_path):
    """A real sweep process whose results.jsonl turns into a directory after the first row."""
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear", "mujoco"]',
                                                 alphas="[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]"))
    out = tmp_path / "o"
    res = out / "results.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "mjslew.cli", "sweep", f, "--out", str(out), "--workers", "1",
                             "--quiet", "--no-diagnostics"], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.time() + 180
        while time.time() < deadline and not (res.is_file() and res.read_text().count("\n") >= 1):
            time.sleep(0.02)
        os.replace(res, out / "rows-so-far.jsonl")
        res.mkdir()
        t_swap = time.perf_counter()
        _, err = proc.communicate(timeout=120)
        stopped_s = time.perf_counter() - t_swap
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 4, err
    assert "results.jsonl" in _one_line(err)
    kept = ResultsFile(out / "rows-so-far.jsonl").rows()
    # stopped at the first row it could not write: the 8 points were not all computed (each is
    # ~1 s here; 8 s would be the whole sweep) and the rows written before are intact
    assert 1 <= len(kept) < 8 and stopped_s < 8.0
    assert not (out / "results.parquet").exists()


# -- 5. a SIGKILL of the sweep leaves no process behind --------------------------------------

def test_sigkill_of_the_sweep_leaves_no_process_behind(tmp_path):
    psutil = pytest.importorskip("psutil")
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear", "mujoco"]',
                                                 alphas="[2.0, 3.0, 4.0, 5.0, 6.0, 7.0]"))
    proc = subprocess.Popen([sys.executable, "-m", "mjslew.cli", "sweep", f, "--out", str(tmp_path / "o"),
                             "--workers", "2", "--quiet"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parent = psutil.Process(proc.pid)
    try:
        deadline = time.time() + 120
        res = tmp_path / "o" / "results.jsonl"
        kids = []
        while time.time() < deadline:
            kids = parent.children(recursive=True)
            # two pool workers and the resource tracker, a first point finished (the workers are
            # past their start-up, the others of the 6 points are running)
            if len(kids) >= 3 and res.is_file() and res.read_text().count("\n") >= 1:
                break
            time.sleep(0.05)
        assert len(kids) >= 3, kids
        os.kill(proc.pid, signal.SIGKILL)                    # the parent only, not its group
        proc.wait()

        def alive(p):
            try:
                return p.status() != psutil.STATUS_ZOMBIE
            except psutil.NoSuchProcess:
                return False
        # PR_SET_PDEATHSIG acts at once; the watchdog polls every 0.5 s; the resource tracker
        # exits when the last worker closes its pipe: 5 s is ample for all of them
        deadline = time.time() + 5.0
        while time.time() < deadline and any(alive(k) for k in kids):
            time.sleep(0.1)
        assert not [k.pid for k in kids if alive(k)], [(k.pid, k.cmdline()) for k in kids if alive(k)]
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl, /proc")
def test_worker_death_signal_and_watchdog_each_end_an_orphan(tmp_path):
    """Each mechanism alone: the kernel's death signal is armed (read back with PR_GET_PDEATHSIG),
    and with it disarmed the watchdog thread still ends the orphan (its parent exits after 1 s)."""
    code = ("import ctypes, os, sys, time\n"
            "libc = ctypes.CDLL(None)\n"
            "pid = os.fork()\n"
            "if pid == 0:\n"
            "    from mjslew.sweep.worker import die_with_parent\n"
            "    die_with_parent(os.getppid())\n"
            "    sig = ctypes.c_int(-1)\n"
            "    libc.prctl(2, ctypes.byref(sig), 0, 0, 0)          # PR_GET_PDEATHSIG\n"
            "    libc.prctl(1, 0, 0, 0, 0)                          # disarm it: the watchdog alone\n"
            "    print(os.getpid(), sig.value, flush=True)\n"
            "    time.sleep(30)\n"
            "    sys.exit(0)\n"
            "time.sleep(1.0)\n"
            "os._exit(0)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    child, sig = map(int, p.stdout.readline().split())
    assert sig == signal.SIGKILL
    p.wait()
    deadline = time.time() + 3.0                   # 1 s parent life + the 0.5 s poll, and margin
    while time.time() < deadline and _running(child):
        time.sleep(0.05)
    alive = _running(child)
    if alive:
        os.kill(child, signal.SIGKILL)
    assert not alive


def _running(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


# -- 6. a scheduler address that is not Dask: one line, seconds; Ctrl-C works ----------------

class _Server:
    """A TCP server on localhost: sends ``greeting`` on accept (or nothing), holds the connection."""

    def __init__(self, greeting=b""):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.accepted = threading.Event()
        self.conns = []
        self.greeting = greeting
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.greeting:
                c.sendall(self.greeting)
            self.accepted.set()

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


def _http_server():
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
    srv = ThreadingHTTPServer(("127.0.0.1", 0), BaseHTTPRequestHandler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv


@pytest.mark.parametrize("kind", ["ssh", "http", "refused"])
def test_a_scheduler_that_is_not_dask_is_one_line_within_seconds(tmp_path, capsys, monkeypatch, kind):
    monkeypatch.setattr(engine, "PROBE_TIMEOUT_S", 1.5)      # the wait for a handshake; 5 s by default
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    if kind == "ssh":
        srv = _Server(b"SSH-2.0-OpenSSH_9.6p1 Ubuntu-3ubuntu13\r\n")
        port, needle = srv.port, "SSH-2.0-OpenSSH_9.6p1"
    elif kind == "http":
        srv = _http_server()
        port, needle = srv.server_address[1], "sent no Dask handshake"
    else:
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port, needle, srv = s.getsockname()[1], "cannot connect", None
        s.close()                                            # nothing listens there now
    try:
        t0 = time.perf_counter()
        rc = main(["sweep", f, "--out", str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{port}"])
        took = time.perf_counter() - t0
    finally:
        if srv is not None:
            (srv.shutdown() if kind == "http" else srv.close())
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and needle in line and f"127.0.0.1:{port}" in line, line
    assert took < 10.0                                       # the probe's 1.5 s plus validation
    assert not (tmp_path / "o").exists()


def test_the_probe_accepts_a_real_dask_scheduler():
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=None) as c:
        assert c.scheduler_address.startswith("tcp://")
        engine.probe_scheduler(c.scheduler_address)          # no exception: a Dask handshake came


def test_ctrl_c_interrupts_a_silent_scheduler(tmp_path):
    srv = _Server()                                          # accepts, never speaks
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    proc = subprocess.Popen([sys.executable, "-m", "mjslew.cli", "sweep", f, "--out", str(tmp_path / "o"),
                             "--scheduler", f"tcp://127.0.0.1:{srv.port}"], stderr=subprocess.PIPE, text=True)
    try:
        assert srv.accepted.wait(300)                        # a cold numba cache can take minutes
        time.sleep(0.2)
        t0 = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
        # the signal, not the probe's 5 s timeout, ended it: a timeout would be exit 2 with
        # "no handshake"; no wall-clock bound here (a loaded machine takes seconds to exit)
    finally:
        if proc.poll() is None:
            proc.kill()
        srv.close()
    assert proc.returncode == 130 and "interrupted" in _one_line(err)


def test_dask_local_over_memory_refused_over_cores_warned(tmp_path, capsys):
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    assert main(["sweep", f, "--out", str(tmp_path / "o"), "--dask-local", "100000"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--dask-local = 100000" in line and "MiB each" in line and "GiB" in line
    assert not (tmp_path / "o").exists()
    n = (os.cpu_count() or 1) + 1
    engine.check_worker_count(n, "--dask-local")
    line = _one_line(capsys.readouterr().err)
    assert f"--dask-local = {n}" in line and "more workers than" in line and "MiB each" in line


def test_an_unrecordable_sweep_closes_the_dask_client_it_opened(tmp_path):
    from dask.distributed import LocalCluster
    from mjslew.errors import WriteError
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    out = tmp_path / "o"
    out.mkdir()
    (out / "sweep.toml").write_text(spec.load(f).to_toml())
    (out / "trajectories").write_text("mine")            # found after the client is connected
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=None) as c:
        ex = engine.DaskCluster(address=c.scheduler_address)
        with pytest.raises(WriteError, match="trajectories"):
            engine.run_sweep(spec.load(f), out, executor=ex, quiet=True, keep_trajectories=True)
        assert ex._open is None                          # nothing left connected


def test_a_full_disk_fails_before_the_first_point(tmp_path, capsys):
    """A real 128 KiB tmpfs, filled: one line, exit 4, no point computed, the folder as it was."""
    import errno
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()}): needs root")
    try:
        f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
        out = d / "o"
        out.mkdir()
        (out / "sweep.toml").write_text(spec.load(f).to_toml())        # an earlier start of this sweep
        fd = os.open(d / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            while True:
                os.write(fd, b"\0" * 4096)
        except OSError as e:
            assert e.errno == errno.ENOSPC
        finally:
            os.close(fd)
        t0 = time.perf_counter()
        assert main(["sweep", f, "--out", str(out), "--workers", "1"]) == 4     # not even the lock's pid fits
        assert "No space left on device" in _one_line(capsys.readouterr().err)
        os.truncate(d / "filler", os.stat(d / "filler").st_size - 16384)        # room for the lock, not for rows
        assert main(["sweep", f, "--out", str(out), "--workers", "1"]) == 4
        line = _one_line(capsys.readouterr().err)
        assert "No space left on device" in line and str(out / "results.jsonl") in line, line
        assert time.perf_counter() - t0 < 10                          # refused, not flown
        assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) in (
            ["sweep.toml"], ["results.jsonl", "sweep.toml"])
        assert not (out / "results.jsonl").exists() or (out / "results.jsonl").stat().st_size == 0
    finally:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def test_an_output_folder_that_takes_no_new_file_fails_before_the_first_point(tmp_path, capsys):
    """``chattr +i`` on the sweep folder: the kernel refuses new entries (EPERM), even to root."""
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    out = tmp_path / "o"
    out.mkdir()
    (out / "results.jsonl").write_text("")
    r = subprocess.run(["chattr", "+i", str(out)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"chattr +i not possible here ({r.stderr.strip()})")
    try:
        t0 = time.perf_counter()
        assert main(["sweep", f, "--out", str(out), "--workers", "1"]) == 4
        line = _one_line(capsys.readouterr().err)
        assert str(out) in line and "not permitted" in line, line
        assert time.perf_counter() - t0 < 10
    finally:
        subprocess.run(["chattr", "-i", str(out)], capture_output=True)
    assert sorted(p.name for p in out.iterdir()) == ["results.jsonl"]
    assert (out / "results.jsonl").read_text() == ""


@pytest.mark.parametrize("addr, needle", [("tcp://127.0.0.1:99999", "port 99999 must lie in 1-65535"),
                                          ("tcp://127.0.0.1:0", "port 0 must"),
                                          ("tls://127.0.0.1:1", "cannot connect")])
def test_scheduler_addresses_that_cannot_work_are_one_line(tmp_path, capsys, addr, needle):
    f = _write(tmp_path / "s.toml", ONE.format(plants='["linear"]', alphas="[3.0]"))
    assert main(["sweep", f, "--out", str(tmp_path / "o"), "--scheduler", addr]) == 2
    assert needle in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()
