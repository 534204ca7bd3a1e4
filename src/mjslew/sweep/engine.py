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

import json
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
from mjslew.sweep.worker import die_with_parent, run_point, worker_env

__all__ = ["ProcessPool", "DaskCluster", "Outcome", "plan", "run_sweep", "execute", "work", "work_key", "preflight",
           "probe_scheduler", "check_worker_count", "SWEEP_FILES"]

SWEEP_FILES = ("sweep.toml", "compare.toml", "results.jsonl")


class ProcessPool:
    """Local process pool of ``workers`` spawned processes, BLAS pinned to one thread each.

    Default: one per core, at most as many as :data:`MEMORY_FRACTION` of the memory holds at
    :data:`WORKER_RSS_MIB` each; a count given is checked by :func:`check_worker_count`.
    Every worker ends with the sweep, even a SIGKILL-ed one (:func:`~mjslew.sweep.worker.die_with_parent`).
    """

    def __init__(self, workers: int | None = None):
        if workers is None:                      # one per core, as many as the memory holds
            fit = int(MEMORY_FRACTION * _physical_memory_mib() // WORKER_RSS_MIB)
            self.workers = max(1, min(os.cpu_count() or 1, fit))
        else:
            self.workers = int(workers)
            if self.workers < 1:
                raise ScenarioError(f"--workers = {workers!r}: must be >= 1")
            check_worker_count(self.workers, "--workers")
        self.name = f"process pool, {self.workers} worker(s)"

    def connect(self) -> None:
        """Nothing to connect to (the pool starts with the first point)."""

    def close(self) -> None:
        """Nothing to close before :meth:`map` (it shuts its pool down itself)."""

    def map(self, tasks):
        """Yield rows as points finish (any order)."""
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed
        env = worker_env()
        saved = {k: os.environ.get(k) for k in env}
        os.environ.update(env)                  # spawned children inherit it before numpy loads
        ex = ProcessPoolExecutor(max_workers=min(self.workers, max(len(tasks), 1)),
                                 mp_context=mp.get_context("spawn"), initializer=die_with_parent,
                                 initargs=(os.getpid(),))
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


# [MiB] resident memory of one sweep worker: peak 240-250 MiB (ru_maxrss) measured for an
# alpha-layout point (48 links) and a paper-fig6 one (16 links), diagnostics on; issue 18's hunt
# saw ~340 MB per left-over worker; 350 covers both
WORKER_RSS_MIB = 350.0
MEMORY_FRACTION = 0.8         # workers may claim at most this fraction of physical memory


def _physical_memory_mib() -> float:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20
    except (ValueError, OSError, AttributeError):    # pragma: no cover - non-POSIX
        return float("inf")


def check_worker_count(n: int, opt: str, *, quiet: bool = False) -> None:
    """Refuse ``n`` workers whose memory exceeds this machine's; warn above the core count.

    Each worker is a process of about :data:`WORKER_RSS_MIB` MiB (Python, numpy, scipy,
    MuJoCo, numba and one point's arrays); ``n`` of them over :data:`MEMORY_FRACTION` of the
    physical memory is refused (:class:`ScenarioError`, exit 2).  More workers than cores is
    allowed (a one-line warning on stderr): they only share the cores, each point slower.
    """
    cores = os.cpu_count() or 1
    mem = _physical_memory_mib()
    need = n * WORKER_RSS_MIB
    if need > MEMORY_FRACTION * mem:
        raise ScenarioError(f"{opt} = {n}: {n} workers need about {need / 1024:.3g} GiB "
                            f"(~{WORKER_RSS_MIB:.0f} MiB each), over {MEMORY_FRACTION:.0%} of this machine's "
                            f"{mem / 1024:.3g} GiB; use at most {max(1, int(MEMORY_FRACTION * mem // WORKER_RSS_MIB))}")
    if n > cores and not quiet:
        print(f"{opt} = {n}: more workers than the {cores} cores here (they share them; ~{WORKER_RSS_MIB:.0f} MiB "
              f"each, {need / 1024:.3g} GiB in all)", file=sys.stderr)


PROBE_TIMEOUT_S = 5.0         # [s] connect + handshake wait of the scheduler probe


def probe_scheduler(address: str, timeout: float | None = None) -> None:
    """Check that ``address`` (``tcp://HOST:PORT``) answers like a Dask scheduler, within ``timeout`` s
    (default :data:`PROBE_TIMEOUT_S`) for the connection and again for its handshake.

    A Dask server writes its handshake as soon as it accepts a connection: an 8-byte length
    and a frame header of a few small frames.  Anything else fails here in one line
    (:class:`ScenarioError`): no answer to connect (timeout, refused, unknown host), an
    accepted connection that sends nothing (an HTTP server waits for a request), or a greeting
    that is not a Dask frame (an SSH banner's first 8 bytes read as a length would ask Dask to
    allocate exbibytes).  Only ``tcp://`` (or no scheme) is probed; ``tls://`` and others go to
    Dask as they are.  Plain blocking sockets in this thread: Ctrl-C interrupts them.
    """
    import socket
    import struct
    timeout = PROBE_TIMEOUT_S if timeout is None else float(timeout)
    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        return
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    where = f"--scheduler {address!r}"
    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout)
    except socket.timeout:
        raise ScenarioError(f"{where}: no answer within {timeout:g} s (is the scheduler running, "
                            "the port open?)") from None
    except OSError as e:
        raise ScenarioError(f"{where}: cannot connect ({e.strerror or e})") from None
    try:
        sock.settimeout(timeout)
        got = b""
        try:
            while len(got) < 16:
                chunk = sock.recv(16 - len(got))
                if not chunk:
                    break
                got += chunk
        except socket.timeout:
            pass
        except OSError as e:
            raise ScenarioError(f"{where}: connection failed ({e.strerror or e})") from None
        if len(got) == 16:
            total, nframes = struct.unpack("<QQ", got)
            if 16 <= total <= 2**20 and 1 <= nframes <= 64:
                return                                   # a Dask frame header: the rest is Dask's
        if got:
            sock.settimeout(0.2)                         # the rest of a banner's line, to show it
            try:
                got += sock.recv(64)
            except OSError:
                pass
    finally:
        sock.close()
    if not got:
        raise ScenarioError(f"{where}: accepted the connection but sent no Dask handshake within "
                            f"{timeout:g} s; not a Dask scheduler (a web server?)")
    shown = got.decode("ascii", "replace").splitlines()[0][:40] if got else ""
    raise ScenarioError(f"{where}: not a Dask scheduler (it greeted with {shown!r})")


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
            port = int(address.rpartition(":")[2])
            if not 1 <= port <= 65535:
                raise ScenarioError(f"--scheduler {address!r}: port {port} must lie in 1-65535")
        if local is not None:
            check_worker_count(int(local), "--dask-local")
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
            probe_scheduler(self.address)            # one line within seconds if it is not Dask
            try:
                return Client(self.address, timeout="10s"), None
            except Exception as e:                       # noqa: BLE001 - Dask's own text, in one line
                raise ScenarioError(f"--scheduler {self.address!r}: cannot connect ({type(e).__name__}: {e})"
                                    .splitlines()[0]) from None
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

    def close(self) -> None:
        """Close a client (and cluster) that :meth:`connect` opened and :meth:`map` did not use."""
        if self._open is not None:
            (client, cluster), self._open = self._open, None
            with _interrupt_after():
                try:
                    client.close()
                finally:
                    if cluster is not None:
                        cluster.close()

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
    """What a sweep invocation did: counts, rows of the current points, the files written.

    Attributes
    ----------
    total, skipped, ran : int
        Points of the sweep; points not run now (finished for the same work, duplicates,
        beyond ``limit``); points run now.
    not_ok, errors : int
        Rows of the current points whose status is not ``ok``; of those, the ``error`` rows
        (a failure of the input or the code, not a finding such as ``diverged``).
    rerun : int
        Finished points run again because their row was computed for other work (:func:`work`).
    first_error : str
        ``"point N: message"`` of the first error row, or ``""``.
    rows : list of dict
        The latest row of every current point.
    wall_s : float
        Wall time of the points run now [s]; ``runs_per_min`` [1/min] from it.
    table_path, report_path : Path or None
        ``results.parquet`` (or ``.csv``) and the report, when written.
    """
    total: int
    skipped: int
    ran: int
    not_ok: int
    rows: list
    wall_s: float
    runs_per_min: float
    table_path: Path | None = None
    report_path: Path | None = None
    errors: int = 0            # rows whose status is "error" (a failure, not a finding)
    rerun: int = 0             # finished points rerun because their row was computed for other work
    first_error: str = ""      # "point N: message" of the first error row


def plan(sp, out, *, retry_failed: bool = False, quiet: bool = True, keep_trajectories: bool = False,
         diagnostics: bool = True):
    """Points of ``sp`` and which of them still need running given ``out/results.jsonl``.

    Returns
    -------
    (points, todo, latest)
        Every :class:`~mjslew.sweep.spec.Point`; the points to run (one per distinct scenario
        hash; finished ones skipped unless their row was computed for other work, see
        :func:`work`; non-ok ones rerun with ``retry_failed``); hash -> last row.
    """
    pts = specmod.points(sp, progress=None if quiet else _validation_progress)
    works = _works(pts, sp.plants, diagnostics, keep_trajectories)
    todo, latest, _ = _todo(pts, out, retry_failed, works=works)
    return pts, todo, latest


def work(point, plants, *, diagnostics: bool = True, keep_trajectories: bool = False, cache=None) -> dict:
    """What a row of ``point`` is computed for; a stored row is reused only if it matches.

    ``scenario`` (the hash of the full resolved scenario), ``plants``, ``diagnostics`` (on
    only where it does something: with MuJoCo), ``keep`` (``--keep-trajectories``), ``mjslew``
    (the version) and ``files`` (absolute path -> sha256 of every user controller or maneuver
    file, ``FILE.py:Name``, the point runs; ``cache`` reads each once).
    """
    from mjslew import __version__
    plants = list(plants)
    return {"scenario": point.hash, "plants": plants, "diagnostics": bool(diagnostics and "mujoco" in plants),
            "keep": bool(keep_trajectories), "mjslew": __version__,
            "files": specmod.user_files(point.scenario, cache)}


def work_key(w: dict) -> str:
    """SHA-256 (first 16 hex digits) of a :func:`work` record's canonical JSON."""
    import hashlib
    return hashlib.sha256(json.dumps(w, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def _works(pts, plants, diagnostics, keep) -> dict:
    cache = {}
    return {p.hash: work(p, plants, diagnostics=diagnostics, keep_trajectories=keep, cache=cache) for p in pts}


def _why(old, new) -> str:
    """What differs between the work a stored row was computed for and this sweep's (a few words)."""
    if isinstance(old, str):
        try:
            old = json.loads(old)
        except ValueError:
            old = None
    if not isinstance(old, dict):
        return "no record of its work (an older mjslew)"
    onoff = {True: "on", False: "off"}
    out = []
    if old.get("plants") != new["plants"]:
        out.append(f"plants {'+'.join(map(str, old.get('plants') or []))} -> {'+'.join(new['plants'])}")
    if old.get("diagnostics") != new["diagnostics"]:
        out.append(f"diagnostics {onoff.get(old.get('diagnostics'), '?')} -> {onoff[new['diagnostics']]}")
    if old.get("keep") != new["keep"]:
        out.append(f"--keep-trajectories {onoff.get(old.get('keep'), '?')} -> {onoff[new['keep']]}")
    if old.get("mjslew") != new["mjslew"]:
        out.append(f"mjslew {old.get('mjslew')} -> {new['mjslew']}")
    of, nf = old.get("files") or {}, new["files"]
    changed = sorted(Path(k).name for k in set(of) | set(nf) if of.get(k) != nf.get(k))
    if changed:
        out.append(f"{', '.join(changed)} changed")
    if old.get("scenario") != new["scenario"] and not out:
        out.append("scenario changed")
    return "; ".join(out) or "work record differs"


def _todo(pts, out, retry_failed, repair=False, works=None):
    """(points to run, hash -> latest row, hash -> why a finished row is stale)."""
    path = Path(out) / "results.jsonl"
    latest = ResultsFile(path, repair=repair).latest() if path.exists() else {}
    todo, seen, stale = [], set(), {}
    for p in pts:
        if p.hash in seen:
            continue
        seen.add(p.hash)
        r = latest.get(p.hash)
        if r is None or (retry_failed and r.get("status") != "ok"):
            todo.append(p)
        elif works is not None and r.get("work_key") != work_key(works[p.hash]):
            stale[p.hash] = _why(r.get("work"), works[p.hash])
            todo.append(p)
    return todo, latest, stale


def _stale_line(label: str, stale: dict) -> str:
    """One line: how many finished points are rerun, and why (most common reasons first)."""
    from collections import Counter
    why = Counter(stale.values()).most_common()
    return (f"{label}: {len(stale)} finished point(s) rerun, computed for other work: "
            + "; ".join(f"{w} ({n})" for w, n in why))


def preflight(pts, plants, *, force: bool = False, diagnostics: bool = True, label: str = "sweep") -> None:
    """Refuse a sweep whose every point the resource limits refuse, before any work or output.

    The points are checked in order with :func:`mjslew.sweep.worker.refusal` (the run's own
    limits on a lower-bound estimate) until one passes, so a runnable sweep pays for one
    check (~0.2-0.4 s: the chain of its first point).  A sweep with some runnable points runs;
    its refused points become error rows.

    Raises
    ------
    ResourceError
        Every point is refused: one line with the count and the first point's reason.
    """
    from mjslew.errors import ResourceError
    from mjslew.sweep.worker import refusal
    first = None
    for p in pts:
        why = refusal(p.scenario, plants, force=force, keep_qpos=diagnostics and "mujoco" in plants)
        if why is None:
            return
        first = first or (p, why)
    if first is not None:
        p, why = first
        where = ", ".join(f"{k} = {v}" for k, v in p.values.items())
        raise ResourceError(f"{label}: every point to run ({len(pts)}) is refused by the resource limits; "
                            f"point {p.index} ({where}): {why}")


ROW_ROOM_BYTES = 1 << 14       # [bytes] room a results file needs under a file-size limit (a row: 1-3 kB)


def _check_recordable(out: Path, keep: bool) -> None:
    """Fail (:class:`~mjslew.errors.WriteError`) before the first point if its row cannot be recorded.

    ``out/results.jsonl`` must be a regular file (or creatable) that opens for appending,
    the folder must have free space, the file be under this process's file-size limit
    (``ulimit -f``) by :data:`ROW_ROOM_BYTES`, and with ``keep`` the ``trajectories`` folder must be a folder.
    """
    from mjslew.errors import WriteError
    res = out / "results.jsonl"
    if res.exists() and not res.is_file():
        raise WriteError(res, "is a directory, not a file" if res.is_dir() else "is not a regular file")
    ResultsFile(res, repair=False).check_writable()          # opens for appending; free space
    try:
        import resource
        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if soft != resource.RLIM_INFINITY and res.stat().st_size + ROW_ROOM_BYTES > soft:
            raise WriteError(res, f"File too large (the file-size limit, ulimit -f, is {soft} bytes; the file "
                                  f"has {res.stat().st_size})")
    except ImportError:                                     # pragma: no cover - not POSIX
        pass
    traj = out / "trajectories"
    if keep and traj.exists() and not traj.is_dir():
        raise WriteError(traj, "is a file, not a directory")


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
    from mjslew.errors import WriteError
    from mjslew.io import _check_parent_writable, write_text
    _check_parent_writable(out, "--out")
    executor = executor or ProcessPool()
    with _lock(out):
        res_path = out / "results.jsonl"
        if res_path.exists() and not res_path.is_file():
            _check_recordable(out, keep_trajectories)             # one line, exit 4, before anything
        store = ResultsFile(res_path) if res_path.exists() else None
        if store is not None and store.dropped and not quiet:
            print(f"{label}: dropped a torn last line ({store.dropped} bytes) of {store.path}", file=sys.stderr)
        works = _works(pts, plants, diagnostics, keep_trajectories)
        todo, latest, stale = _todo(pts, out, retry_failed, works=works)   # a malformed results.jsonl fails here
        if limit is not None:
            todo = todo[:limit]
        stale = {h: w for h, w in stale.items() if h in {p.hash for p in todo}}
        if todo:
            preflight(todo, plants, force=force, diagnostics=diagnostics, label=label)
            executor.connect()                        # a bad scheduler fails before anything is written
        try:
            try:
                out.mkdir(parents=True, exist_ok=True)
                for name, text in files.items():
                    write_text(out / name, text)
            except WriteError:
                raise
            except OSError as e:
                raise WriteError(getattr(e, "filename", None) or out, e.strerror or str(e)) from None
            if todo:
                _check_recordable(out, keep_trajectories)         # before the first point, not after it
        except BaseException:
            getattr(executor, "close", lambda: None)()            # a Dask client opened above
            raise
        store = ResultsFile(res_path)
        distinct = len({p.hash for p in pts})
        running = {p.hash for p in todo}
        before = sum(1 for h in {p.hash for p in pts} if h in latest and h not in running)
        if not quiet:
            print(f"{label}: {len(pts)} points ({distinct} distinct scenarios), "
                  f"{len(todo)} to run on {executor.name}", file=sys.stderr)
        if stale:
            print(_stale_line(label.split()[0], stale), file=sys.stderr)
        prog = _Progress(len(todo), before, quiet, label=label.split()[0])
        tasks = [dict(index=p.index, values=p.values, hash=p.hash, scenario=p.scenario, plants=tuple(plants),
                      diagnostics=diagnostics, keep=keep_trajectories, force=force) for p in todo]
        t0 = time.perf_counter()
        if tasks:
            rows_in = executor.map(tasks)
            try:
                for row in rows_in:
                    arrays = row.pop("_arrays", None)
                    w = works[row["hash"]]
                    row["work"], row["work_key"] = json.dumps(w, sort_keys=True), work_key(w)   # text: any table format
                    if arrays is not None:
                        _write_npz(out / "trajectories" / f"point-{row['point']:04d}.npz", arrays)
                    try:
                        store.append(row)
                    except WriteError:
                        raise
                    except OSError as e:                # the sweep stops at once: no point it cannot record
                        raise WriteError(store.path, e.strerror or str(e)) from None
                    latest[row["hash"]] = row
                    prog.update(row)
            finally:
                close = getattr(rows_in, "close", None)
                if close is not None:
                    close()                             # stop the workers now, not when collected
            prog.update(None, force=True)
        wall = time.perf_counter() - t0
        rows = [latest[p.hash] | {"point": p.index, **p.values} for p in pts if p.hash in latest]
        table_path = write_table(rows, out) if rows else None
        report_path = finish(rows, out) if finish is not None else None
    n_bad = sum(1 for r in rows if r.get("status") != "ok")
    errs = [r for r in rows if r.get("status") == "error"]
    first = f"point {errs[0].get('point')}: {str(errs[0].get('message', ''))}".splitlines()[0] if errs else ""
    return Outcome(total=len(pts), skipped=len(pts) - len(todo), ran=len(todo), not_ok=n_bad, rows=rows,
                   wall_s=wall, runs_per_min=60.0 * len(todo) / wall if wall > 0 and todo else float("nan"),
                   table_path=table_path, report_path=report_path, errors=len(errs), rerun=len(stale),
                   first_error=first)


@contextmanager
def _lock(out: Path):
    """:func:`mjslew.io._locked` on ``out``; an OS error of taking it (a full disk writing the
    lock file's pid) is a :class:`~mjslew.errors.WriteError` naming the lock file, before any work."""
    from mjslew.errors import WriteError
    from mjslew.io import _locked
    cm = _locked(out, "--out")
    try:
        cm.__enter__()
    except WriteError:
        raise
    except OSError as e:
        raise WriteError(out.parent / f".{out.name}.lock", e.strerror or str(e)) from None
    try:
        yield
    except BaseException:
        if not cm.__exit__(*sys.exc_info()):
            raise
    else:
        cm.__exit__(None, None, None)


def _write_npz(path: Path, arrays: dict) -> None:
    """One point's trajectory arrays, atomically; an OS error is a :class:`~mjslew.errors.WriteError`."""
    import numpy as np
    from mjslew.errors import WriteError
    from mjslew.io import atomic_path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, **arrays)
    except WriteError:
        raise
    except OSError as e:
        raise WriteError(path, e.strerror or str(e)) from None
