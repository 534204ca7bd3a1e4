"""Survivors of the issue-18 blind mutation audit: the sweep's results file under failures.

Truth: the bytes on disk (file sizes, lines) after a real write failure (a file-size limit,
``ulimit -f``, in a child process), a real statvfs free-space figure, and a hand-made file.
"""
import json
import os
import subprocess
import sys
import textwrap

import pytest

from mjslew.errors import WriteError
from mjslew.sweep.results import ResultsFile


def test_a_row_that_hits_the_file_size_limit_leaves_the_file_as_it_was(tmp_path):
    # audit R3: the failed append is cut back to the file's length before it, byte for byte
    p = tmp_path / "results.jsonl"
    code = textwrap.dedent(f"""
        import resource, signal, sys, os
        from mjslew.sweep.results import ResultsFile
        from mjslew.errors import WriteError
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)          # EFBIG instead of a kill
        f = ResultsFile({str(p)!r})
        f.append({{"hash": "a", "status": "ok"}})
        size = os.path.getsize({str(p)!r})
        resource.setrlimit(resource.RLIMIT_FSIZE, (size + 100, resource.RLIM_INFINITY))
        try:
            f.append({{"hash": "b", "status": "ok", "pad": "x" * 1000}})
        except WriteError as e:
            print("WRITEERROR", size, os.path.getsize({str(p)!r}))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "WRITEERROR" in r.stdout, r.stdout + r.stderr
    _, before, after = r.stdout.split()
    assert int(after) == int(before)
    assert [row["hash"] for row in ResultsFile(p).rows()] == ["a"]


def test_a_last_row_that_lost_only_its_newline_is_kept_and_ended(tmp_path):
    # audit R5: a whole row without its newline is repaired by adding the newline, so the next
    # append starts a line of its own
    p = tmp_path / "results.jsonl"
    p.write_bytes(b'{"hash":"a","status":"ok"}\n{"hash":"b","status":"ok"}')
    f = ResultsFile(p)
    assert f.dropped == 0
    f.append({"hash": "c", "status": "ok"})
    lines = p.read_bytes().split(b"\n")
    assert lines[-1] == b"" and [json.loads(x)["hash"] for x in lines[:-1]] == ["a", "b", "c"]


def test_too_little_free_space_is_refused_before_any_point(tmp_path):
    # audit R6: check_writable compares the file system's free bytes (statvfs) with the need
    p = tmp_path / "results.jsonl"
    st = os.statvfs(tmp_path)
    free = st.f_bavail * st.f_frsize
    ResultsFile(p).check_writable(need_bytes=1)
    with pytest.raises(WriteError, match="bytes free"):
        ResultsFile(p).check_writable(need_bytes=free + (1 << 40))
