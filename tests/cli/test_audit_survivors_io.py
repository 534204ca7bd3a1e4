"""Survivors of the issue-18 blind mutation audit: what mjslew's atomic writes leave on disk.

Truth: the permissions a plain ``open(path, "w")`` / ``os.mkdir`` give under the same umask
(a temporary renamed into place must not leave mkstemp's private 0600 behind).
"""
import os
import stat

import pytest

from mjslew import io


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def _mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


def test_atomic_file_has_the_mode_of_a_plain_write(tmp_path, umask_022):
    # audit I6: a report/summary written via a temporary is readable like any file the user writes
    control = tmp_path / "control.txt"
    with open(control, "w") as f:
        f.write("x")
    io.write_text(tmp_path / "report.md", "hello\n")
    io.write_json(tmp_path / "summary.json", {"a": 1})
    with io.output_file(tmp_path / "table.csv") as tmp:
        tmp.write_text("a,b\n")
    for name in ("report.md", "summary.json", "table.csv"):
        assert _mode(tmp_path / name) == _mode(control) == 0o644, name


def test_run_folder_has_the_mode_of_a_plain_mkdir(tmp_path, umask_022):
    control = tmp_path / "control"
    os.mkdir(control)
    with io.output_dir(tmp_path / "run", command="test") as d:
        (d / "a.txt").write_text("1")
    assert _mode(tmp_path / "run") == _mode(control) == 0o755
    assert (tmp_path / "run" / "a.txt").read_text() == "1"
