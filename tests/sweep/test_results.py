"""The sweep's durable record (``results.jsonl``): the latest row wins, each row is on disk when
``append`` returns, and a failed write leaves the file as it was.

Durability is observed in the kernel, not in a mock: after ``append`` returns, the file's
page-cache pages must be clean (``/proc/kpageflags`` KPF_DIRTY of the pages ``pagemap``
maps), which only an ``fsync`` achieves within the kernel's 30-600 s writeback delay; a control
file written without ``fsync`` must show dirty pages, else the check is skipped (not root, or a
file system without a page cache such as tmpfs).  A SIGKILL test cannot catch a dropped fsync
(the kernel keeps a killed process's written pages); it catches a row buffered in the process.
"""
import errno
import json
import mmap
import os
import signal
import struct
import subprocess
import sys

import pytest

from mjslew.errors import WriteError
from mjslew.sweep.results import ResultsFile, write_table


# -- latest row wins ------------------------------------------------------------------------

def test_latest_row_wins_in_file_order(tmp_path):
    f = ResultsFile(tmp_path / "results.jsonl")
    f.append({"hash": "a", "status": "error", "x": 1.0})
    f.append({"hash": "b", "status": "ok", "x": 5.0})
    f.append({"hash": "a", "status": "ok", "x": 2.0})
    f.append({"hash": "b", "status": "diverged", "x": 6.0})
    again = ResultsFile(tmp_path / "results.jsonl")
    assert [r["x"] for r in again.rows()] == [1.0, 5.0, 2.0, 6.0]          # all kept, in order
    assert {h: (r["status"], r["x"]) for h, r in again.latest().items()} == {"a": ("ok", 2.0),
                                                                            "b": ("diverged", 6.0)}


SMALL = """
base = "paper-fig6"
plants = ["linear"]
mode = "grid"
[set]
"maneuver.post_s" = 0.2
"mujoco.links" = 16
[axes]
"compensator.alpha" = [5.0]
"""


def test_resume_and_report_read_the_latest_row(tmp_path):
    from mjslew.sweep import engine, spec
    from mjslew.sweep.report import load_rows
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    sp = spec.load(str(p))
    out = tmp_path / "o"
    first = engine.run_sweep(sp, out, executor=engine.ProcessPool(1), quiet=True, diagnostics=False)
    assert first.ran == 1
    res = ResultsFile(out / "results.jsonl")
    (row,) = res.rows()
    assert row["status"] == "ok"
    # a later row for the same point (same work): resume keeps it, the report reads it
    res.append(row | {"linear.tip_at_tf_ft": 123.0})
    again = engine.run_sweep(sp, out, executor=engine.ProcessPool(1), quiet=True, diagnostics=False)
    assert again.ran == 0 and again.skipped == 1
    _, rows = load_rows(out)
    assert [r["linear.tip_at_tf_ft"] for r in rows] == [123.0]
    # a later error row for it: it is what resume sees (rerun only with retry_failed)
    res.append(row | {"status": "error", "message": "injected"})
    assert engine.run_sweep(sp, out, executor=engine.ProcessPool(1), quiet=True, diagnostics=False).ran == 0
    retry = engine.run_sweep(sp, out, executor=engine.ProcessPool(1), quiet=True, diagnostics=False,
                             retry_failed=True)
    assert retry.ran == 1
    latest = ResultsFile(out / "results.jsonl").latest()
    assert [r["status"] for r in latest.values()] == ["ok"]
    assert len(ResultsFile(out / "results.jsonl").rows()) == 4


# -- durability -------------------------------------------------------------------------------

CHILD = r"""
import sys
from mjslew.sweep.results import ResultsFile
f = ResultsFile(sys.argv[1])
i = 0
while True:
    f.append({"hash": f"h{i}", "status": "ok", "i": i, "pad": "x" * (i % 97)})
    print(i, flush=True)          # reported written: append has returned
    i += 1
"""


def test_every_row_reported_written_survives_sigkill(tmp_path):
    path = tmp_path / "results.jsonl"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    reported = -1
    for line in child.stdout:
        reported = int(line)
        if reported >= 200:
            break
    child.send_signal(signal.SIGKILL)                   # mid-stream: it keeps appending until killed
    child.wait()
    rows = ResultsFile(path).rows()                     # a torn last row, if any, is cut off
    idx = [r["i"] for r in rows]
    assert idx == list(range(len(idx))) and len(idx) >= reported + 1, (reported, idx[-3:])


PAGE = os.sysconf("SC_PAGE_SIZE")
KPF_DIRTY = 4                                           # linux/kernel-page-flags.h


def _dirty_pages(path) -> list:
    """KPF_DIRTY of each page-cache page of the file (mapped, faulted in, looked up by PFN)."""
    import numpy as np
    size = os.path.getsize(path)
    fd = os.open(path, os.O_RDONLY)
    try:
        m = mmap.mmap(fd, size, mmap.MAP_SHARED, mmap.PROT_READ)
    finally:
        os.close(fd)
    try:
        arr = np.frombuffer(m, dtype=np.uint8)
        int(arr[::PAGE].sum())                          # fault every page in
        base = arr.ctypes.data // PAGE
        out = []
        with open("/proc/self/pagemap", "rb") as pm, open("/proc/kpageflags", "rb") as kf:
            for i in range((size + PAGE - 1) // PAGE):
                pm.seek((base + i) * 8)
                e = struct.unpack("<Q", pm.read(8))[0]
                pfn = e & ((1 << 55) - 1)
                if not (e >> 63) or pfn == 0:
                    raise OSError("page frame numbers hidden")
                kf.seek(pfn * 8)
                out.append(bool(struct.unpack("<Q", kf.read(8))[0] >> KPF_DIRTY & 1))
        del arr
        return out
    finally:
        m.close()


def test_each_row_is_on_disk_when_append_returns(tmp_path):
    control = tmp_path / "control.jsonl"
    with open(control, "w") as f:                       # written, not fsync-ed: its pages stay dirty
        f.write('{"hash": "c", "status": "ok"}\n' * 300)
    try:
        seen = _dirty_pages(control)
    except OSError as e:
        pytest.skip(f"page flags not readable here ({e}); needs root")
    if not all(seen):
        pytest.skip("this file system does not keep written pages dirty (tmpfs?): fsync is not observable")
    f = ResultsFile(tmp_path / "results.jsonl")
    for i in range(40):                                 # ~3 pages, the last page rewritten by every row
        f.append({"hash": f"h{i}", "status": "ok", "pad": "y" * 300})
        assert not any(_dirty_pages(f.path)), f"row {i} is not on disk when append returns (no fsync)"
    assert _dirty_pages(control) and all(_dirty_pages(control))           # the control is still dirty


# -- write failures ---------------------------------------------------------------------------

APPEND_UNDER_LIMIT = r"""
import json, resource, sys
from mjslew.errors import WriteError
from mjslew.sweep.results import ResultsFile
f = ResultsFile(sys.argv[1])
lim = int(sys.argv[2])
resource.setrlimit(resource.RLIMIT_FSIZE, (lim, resource.RLIM_INFINITY))
try:
    f.append({"hash": "big", "status": "ok", "pad": "z" * 4000})
except WriteError as e:
    print(json.dumps({"path": e.path, "reason": e.reason}))
"""


def test_a_failed_append_leaves_the_file_as_it_was(tmp_path):
    path = tmp_path / "results.jsonl"
    f = ResultsFile(path)
    f.append({"hash": "a", "status": "ok"})
    before = path.read_bytes()
    # the limit falls inside the new row: the kernel writes part of it, then refuses (EFBIG);
    # Python ignores SIGXFSZ, so the child lives to report it
    r = subprocess.run([sys.executable, "-c", APPEND_UNDER_LIMIT, str(path), str(len(before) + 1000)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    err = json.loads(r.stdout)
    assert err == {"path": str(path), "reason": os.strerror(errno.EFBIG)}
    assert path.read_bytes() == before                  # the partial row was cut off
    f.append({"hash": "b", "status": "ok"})
    assert [x["hash"] for x in ResultsFile(path).rows()] == ["a", "b"]


def test_a_directory_where_the_results_file_goes(tmp_path):
    (tmp_path / "results.jsonl").mkdir()
    with pytest.raises(WriteError, match="results.jsonl: Is a directory"):
        ResultsFile(tmp_path / "results.jsonl")
    with pytest.raises(WriteError, match="results.jsonl: Is a directory"):
        ResultsFile(tmp_path / "results.jsonl", repair=False).append({"hash": "a", "status": "ok"})
    with pytest.raises(WriteError):
        ResultsFile(tmp_path / "results.jsonl", repair=False).check_writable()


@pytest.fixture
def full_disk(tmp_path):
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()}): needs root")
    yield d
    subprocess.run(["umount", "-l", str(d)], capture_output=True)


def test_full_disk_rows_and_tables(full_disk):
    path = full_disk / "results.jsonl"
    f = ResultsFile(path)
    rows = [{"hash": "a", "status": "ok", "x": 1.0}]
    f.append(rows[0])
    write_table(rows, full_disk)
    table_before = (full_disk / "results.parquet").read_bytes()
    fd = os.open(full_disk / "filler", os.O_WRONLY | os.O_CREAT)      # fill the disk
    try:
        while True:
            os.write(fd, b"\0" * 4096)
    except OSError as e:
        assert e.errno == errno.ENOSPC
    finally:
        os.close(fd)
    before = path.read_bytes()
    with pytest.raises(WriteError, match="No space left on device"):
        f.check_writable()
    with pytest.raises(WriteError, match="results.jsonl: No space left on device"):
        f.append({"hash": "b", "status": "ok", "pad": "p" * 8000})
    assert path.read_bytes() == before
    with pytest.raises(WriteError, match="results.parquet") as e:
        write_table(rows * 2000, full_disk)
    assert "No space left" in e.value.reason
    assert (full_disk / "results.parquet").read_bytes() == table_before
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler", "results.jsonl", "results.parquet"]
