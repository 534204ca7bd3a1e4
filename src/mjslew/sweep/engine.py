"""Run a sweep: resolve every point, skip the finished ones, execute the rest, record each row.

Executors (no home-made scheduler):

* ``ProcessPool`` — :class:`concurrent.futures.ProcessPoolExecutor` with ``spawn`` workers
  (default; ``workers`` = cores);
* ``DaskCluster`` — :class:`dask.distributed.Client` on a running scheduler (``--scheduler
  tcp://host:8786``) or on a :class:`~dask.distributed.LocalCluster` of N one-thread worker
  processes (``--dask-local N``).

Either way a worker only runs :func:`mjslew.sweep.worker.run_point` and returns the row; the
client (this process) appends it to ``DIR/results.jsonl`` as it arrives, so machines need no
shared disk and a killed sweep keeps every row that finished.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mjslew.errors import OutputError, ScenarioError
from mjslew.sweep import spec as specmod
from mjslew.sweep.results import ResultsFile, write_table
from mjslew.sweep.worker import run_point, worker_env

__all__ = ["ProcessPool", "DaskCluster", "Outcome", "plan", "run_sweep", "execute", "SWEEP_FILES"]

SWEEP_FILES = ("sweep.toml", "compare.toml", "results.jsonl")


class ProcessPool:
    """Local process pool of ``workers`` spawned processes, BLAS pinned to one thread each."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise ScenarioError(f"--workers = {workers!r}: must be >= 1")
        self.name = f"process pool, {self.workers} worker(s)"

    def connect(self) -> None:
        """Nothing to connect to (the pool starts with the first point)."""

    def map(self, tasks):
        """Yield rows as points finish (any order)."""
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed
        env = worker_env()
        saved = {k: os.environ.get(k) for k in env}
        os.environ.update(env)                  # spawned children inherit it before numpy loads
        ex = ProcessPoolExecutor(max_workers=min(self.workers, max(len(tasks), 1)),
                                 mp_context=mp.get_context("spawn"))
        try:
            from concurrent.futures.process import BrokenProcessPool
            with workers_ignore_sigint():        # the pool spawns its processes on submit
                futs = {ex.submit(run_point, t): t for t in tasks}
            for f in as_completed(futs):
                try:
                    row = f.result()
                except BrokenProcessPool:
                    raise OutputError("sweep: a worker process died (killed, or out of memory); the rows "
                                      "finished before it are in results.jsonl: run the same command to "
                                      "resume") from None
                yield row
        finally:
            procs = list(getattr(ex, "_processes", {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:                      # interrupted: do not wait for running points
                if p.is_alive():
                    p.terminate()
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


class DaskCluster:
    """Dask distributed: a scheduler ``address`` or a ``LocalCluster`` of ``local`` workers."""

    def __init__(self, address: str | None = None, local: int | None = None):
        if (address is None) == (local is None):
            raise ValueError("give exactly one of address, local")
        if local is not None and int(local) < 1:
            raise ScenarioError(f"--dask-local = {local!r}: must be >= 1 worker")
        if address is not None:
            import re
            if not re.fullmatch(r"((tcp|tls|ucx|inproc)://)?[A-Za-z0-9_.\-\[\]:]+:\d+", address or ""):
                raise ScenarioError(f"--scheduler {address!r}: not a Dask scheduler address; expected "
                                    "tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786)")
        self.address, self.local = address, local
        self.name = f"Dask scheduler {address}" if address else f"Dask LocalCluster, {local} worker(s)"
        self._open = None

    def connect(self) -> None:
        """Open the client (and the LocalCluster) now, so a bad address fails before any output."""
        if self._open is None:
            self._open = self._client()

    def _client(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ScenarioError("Dask executor: dask.distributed is not installed "
                                "(pip install 'mjslew[dist]')") from None
        import logging
        if self.address is not None:
            try:
                return Client(self.address, timeout="10s"), None
            except (OSError, TimeoutError, ValueError) as e:
                raise ScenarioError(f"--scheduler {self.address!r}: cannot connect ({e})".splitlines()[0]) from None
        try:
            # workers' own logs: CRITICAL only (a failed point is a row with its message; an
            # interrupt closes the scheduler under live workers, whose heartbeats then log errors)
            with workers_ignore_sigint():        # Dask's worker processes
                cluster = LocalCluster(n_workers=int(self.local), threads_per_worker=1, processes=True,
                                       dashboard_address=None, env=worker_env(), silence_logs=logging.CRITICAL)
            return Client(cluster), cluster
        except BaseException:
            _abandon_local_clusters()       # Ctrl-C / SIGTERM while the workers or the client started
            raise

    def map(self, tasks):
        """Yield rows as points finish (any order); a task that raised becomes an error row."""
        from dask.distributed import as_completed
        self.connect()
        (client, cluster), self._open = self._open, None
        futs = []
        try:
            futs = client.map(run_point, tasks, pure=False)
            owner = {f.key: t for f, t in zip(futs, tasks)}
            for f in as_completed(futs):
                if f.status == "error":
                    t = owner[f.key]
                    exc = f.exception()
                    yield {"point": t["index"], **t["values"], "hash": t["hash"], "status": "error",
                           "message": f"worker: {type(exc).__name__}: {exc}", "wall_s": None}
                else:
                    yield f.result()
        finally:
            with _interrupt_after():                 # a Ctrl-C here must not cut the shutdown short
                try:
                    if futs:
                        client.cancel(futs)
                    client.close()
                finally:
                    if cluster is not None:
                        cluster.close()


@contextmanager
def _interrupt_after():
    """Hold a Ctrl-C that arrives inside the block and raise it (KeyboardInterrupt) at its end.

    Closing a Dask client and cluster takes ~1 s; interrupted inside, the shutdown either
    waits out its 10 s timeout or the KeyboardInterrupt lands in a weakref callback, where
    Python prints "Exception ignored" and drops it (the sweep then exits 0).  Main thread
    only; elsewhere the block runs as is.
    """
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hit = []
    old = signal.signal(signal.SIGINT, lambda *_: hit.append(1))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if hit:
        raise KeyboardInterrupt


@contextmanager
def workers_ignore_sigint():
    """SIGINT ignored process-wide while worker processes are started, so they inherit SIG_IGN.

    A terminal's Ctrl-C goes to the whole process group; a worker that took it would print
    its own KeyboardInterrupt traceback (a spawned child is often still importing ``site``).
    An ignored signal stays ignored across ``exec`` (a blocked one does not: the spawn resets
    the mask), and Python then installs no KeyboardInterrupt handler in the worker, so only
    this process is interrupted, and it stops the workers (the pool terminates them, Dask
    closes its cluster).  The cost: a Ctrl-C while workers start is dropped (the pool: a few
    ms; a Dask LocalCluster: ~1 s).  Only in the main thread (signal dispositions cannot be
    changed elsewhere).
    """
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _abandon_local_clusters() -> None:
    """Close, quietly, the Dask clusters of this process that an interrupt left half started.

    A LocalCluster interrupted in its constructor stays registered for Dask's own exit hook,
    which then fails on the workers still in their initial state and prints a traceback
    after ``mjslew: interrupted``; closing them here (errors suppressed) and unregistering
    them leaves only the one line.  The process is on its way out, so the loggers that would
    report the half-started workers' failed tasks ("Task exception was never retrieved",
    "Nanny failed to start") are silenced too.
    """
    import logging
    try:
        from distributed.deploy.spec import SpecCluster
    except ImportError:                                  # pragma: no cover - dask is present here
        return
    for name in ("asyncio", "distributed", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    for cluster in list(SpecCluster._instances):
        try:
            cluster.close(timeout=5)
        except BaseException:  # noqa: BLE001 - half-started: whatever it raises, it is going away
            pass
        SpecCluster._instances.discard(cluster)


@dataclass
class Outcome:
    """What a sweep invocation did: counts, rows of the current points, the files written."""
    total: int
    skipped: int
    ran: int
    not_ok: int
    rows: list
    wall_s: float
    runs_per_min: float
    table_path: Path | None = None
    report_path: Path | None = None


def plan(sp, out, *, retry_failed: bool = False, quiet: bool = True):
    """Points of ``sp`` and which of them still need running given ``out/results.jsonl``.

    Returns
    -------
    (points, todo, latest)
        Every :class:`~mjslew.sweep.spec.Point`; the points to run (one per distinct scenario
        hash, finished ones skipped, non-ok ones rerun with ``retry_failed``); hash -> last row.
    """
    pts = specmod.points(sp, progress=None if quiet else _validation_progress)
    return (pts, *_todo(pts, out, retry_failed))


def _todo(pts, out, retry_failed, repair=False):
    path = Path(out) / "results.jsonl"
    latest = ResultsFile(path, repair=repair).latest() if path.exists() else {}
    todo, seen = [], set()
    for p in pts:
        if p.hash in seen:
            continue
        seen.add(p.hash)
        r = latest.get(p.hash)
        if r is None or (retry_failed and r.get("status") != "ok"):
            todo.append(p)
    return todo, latest


def check_out(out, files=None) -> None:
    """Refuse an output folder that is a file, holds other things, or holds another kind of sweep.

    ``files`` (name -> text) are the spec files the sweep will write: a folder holding a
    ``compare.toml`` is not a sweep's and the reverse, and a ``sweep.toml`` of a sweep with
    another name is another sweep (rows are keyed by scenario, so mixing them would be silent).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {str(out)!r}: is a file, not a directory")
    if not out.is_dir():
        return
    names = {p.name for p in out.iterdir()}
    if names and not (names & set(SWEEP_FILES)):
        raise OutputError(f"--out {str(out)!r}: holds other files and no sweep; a sweep folder "
                          "holds sweep.toml and results.jsonl (choose a new or empty folder)")
    mine = set(files or ())
    other = (names & {"sweep.toml", "compare.toml"}) - mine
    if mine and other:
        raise OutputError(f"--out {str(out)!r}: holds a {'compare' if 'compare.toml' in other else 'sweep'} "
                          f"({sorted(other)[0]}), not this one; choose another folder")
    if "sweep.toml" in mine and "sweep.toml" in names:
        from mjslew.sweep.spec import tomllib
        try:
            old = tomllib.loads((out / "sweep.toml").read_text()).get("name")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            old = None
        new = tomllib.loads(files["sweep.toml"]).get("name")
        if old is not None and old != new:
            raise OutputError(f"--out {str(out)!r}: holds sweep {old!r}, not {new!r}; choose another folder "
                              "(a sweep folder holds one sweep; extending its axes keeps the name)")


class _Progress:
    def __init__(self, total, before, quiet, every_s=5.0, label="sweep"):
        self.total, self.before, self.quiet, self.every_s, self.label = total, before, quiet, every_s, label
        self.done = self.bad = 0
        self.t0 = time.perf_counter()
        self.last = -1e300

    def rate(self):
        el = time.perf_counter() - self.t0
        return 60.0 * self.done / el if el > 0 else float("nan")

    def update(self, row, force=False):
        self.done += row is not None
        self.bad += row is not None and row.get("status") != "ok"
        now = time.perf_counter()
        if self.quiet or (not force and now - self.last < self.every_s and self.done < self.total) \
                or getattr(self, "_shown", None) == self.done:
            return
        self.last, self._shown = now, self.done
        from mjslew.progress import format_s
        rem = (self.total - self.done) / (self.rate() / 60.0) if self.done else float("nan")
        extra = f" (+{self.before} done before)" if self.before else ""
        print(f"{self.label}: {self.done}/{self.total} points{extra}, {self.bad} not ok, "
              f"{self.rate():.1f} runs/min, elapsed {format_s(now - self.t0)}, ETA {format_s(rem)}",
              file=sys.stderr, flush=True)


def run_sweep(sp, out, *, executor=None, retry_failed: bool = False, limit: int | None = None,
              quiet: bool = False, keep_trajectories: bool = False, diagnostics: bool = True,
              report: bool = True, force: bool = False) -> Outcome:
    """Run the unfinished points of sweep ``sp`` into folder ``out``.

    Parameters
    ----------
    sp : SweepSpec
        From :func:`mjslew.sweep.spec.load`.
    out : str or os.PathLike
        Sweep folder: ``sweep.toml`` (the spec, self-contained), ``results.jsonl`` (a row per
        finished point, appended durably), ``results.parquet`` (or ``.csv``) and the report at
        the end, ``trajectories/point-NNNN.npz`` with ``keep_trajectories``.
    executor : ProcessPool or DaskCluster, optional
        Default: a process pool with one worker per core.
    retry_failed : bool
        Rerun points whose last row is not ``ok``.
    limit : int, optional
        Run at most this many points now (the rest on the next invocation).
    diagnostics : bool
        Spillover diagnostics (:mod:`mjslew.analysis.spillover`) in each MuJoCo row.

    Returns
    -------
    Outcome
    """
    pts = specmod.points(sp, progress=None if quiet else _validation_progress)   # every point first

    def finish(rows, out_dir):
        if report and rows:
            from mjslew.sweep.report import write_report
            return write_report(sp, rows, out_dir)
        return None
    return execute(pts, out, plants=sp.plants, label=f"sweep {sp.name}", files={"sweep.toml": sp.to_toml()},
                   executor=executor, retry_failed=retry_failed, limit=limit, quiet=quiet,
                   keep_trajectories=keep_trajectories, diagnostics=diagnostics, finish=finish, force=force)


def _validation_progress(done: int, total: int) -> None:
    """A line on stderr while a large sweep's points are resolved and validated (~0.4 ms each)."""
    print(f"validating sweep points: {done}/{total}", file=sys.stderr, flush=True)


def execute(pts, out, *, plants, label: str, files: dict, executor=None, retry_failed: bool = False,
            limit: int | None = None, quiet: bool = False, keep_trajectories: bool = False,
            diagnostics: bool = True, finish=None, force: bool = False) -> Outcome:
    """Run resolved points into ``out``: skip finished ones, append each row as it arrives.

    Parameters
    ----------
    pts : list of Point
        Resolved points (:class:`mjslew.sweep.spec.Point`: index, values, scenario, hash).
    plants : tuple of str
        Plants flown at every point.
    label : str
        Name in the progress lines.
    files : dict
        File name -> text written into ``out`` first (the spec that regenerates the points).
    finish : callable, optional
        ``finish(rows, out) -> Path``: writes the report while the folder is still locked.

    Returns
    -------
    Outcome
    """
    out = Path(out)
    if limit is not None and limit < 1:
        raise ScenarioError(f"--limit = {limit}: must be >= 1")
    check_out(out, files)
    from mjslew.io import _check_parent_writable, _locked, write_text
    _check_parent_writable(out, "--out")
    executor = executor or ProcessPool()
    with _locked(out, "--out"):
        store = ResultsFile(out / "results.jsonl") if (out / "results.jsonl").exists() else None
        if store is not None and store.dropped and not quiet:
            print(f"{label}: dropped a torn last line ({store.dropped} bytes) of {store.path}", file=sys.stderr)
        todo, latest = _todo(pts, out, retry_failed)    # a malformed results.jsonl fails here, before any work
        if limit is not None:
            todo = todo[:limit]
        if todo:
            executor.connect()                        # a bad scheduler fails before anything is written
        out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            write_text(out / name, text)
        store = ResultsFile(out / "results.jsonl")
        distinct = len({p.hash for p in pts})
        running = {p.hash for p in todo}
        before = sum(1 for h in {p.hash for p in pts} if h in latest and h not in running)
        if not quiet:
            print(f"{label}: {len(pts)} points ({distinct} distinct scenarios), "
                  f"{len(todo)} to run on {executor.name}", file=sys.stderr)
        prog = _Progress(len(todo), before, quiet, label=label.split()[0])
        tasks = [dict(index=p.index, values=p.values, hash=p.hash, scenario=p.scenario, plants=tuple(plants),
                      diagnostics=diagnostics, keep=keep_trajectories, force=force) for p in todo]
        t0 = time.perf_counter()
        if tasks:
            for row in executor.map(tasks):
                arrays = row.pop("_arrays", None)
                if arrays is not None:
                    _write_npz(out / "trajectories" / f"point-{row['point']:04d}.npz", arrays)
                store.append(row)
                latest[row["hash"]] = row
                prog.update(row)
            prog.update(None, force=True)
        wall = time.perf_counter() - t0
        rows = [latest[p.hash] | {"point": p.index, **p.values} for p in pts if p.hash in latest]
        table_path = write_table(rows, out) if rows else None
        report_path = finish(rows, out) if finish is not None else None
    n_bad = sum(1 for r in rows if r.get("status") != "ok")
    return Outcome(total=len(pts), skipped=len(pts) - len(todo), ran=len(todo), not_ok=n_bad, rows=rows,
                   wall_s=wall, runs_per_min=60.0 * len(todo) / wall if wall > 0 and todo else float("nan"),
                   table_path=table_path, report_path=report_path)


def _write_npz(path: Path, arrays: dict) -> None:
    import numpy as np
    from mjslew.io import atomic_path
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)
