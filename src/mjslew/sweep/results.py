"""The sweep's durable record: ``results.jsonl``, one row per finished point.

Each row is one line of JSON, appended and ``fsync``-ed as the point finishes, so a killed
sweep loses only the points that were still running.  A torn last line (the process died in
the middle of a write) is detected on the next open — it does not end in a newline or does
not parse — and cut off before anything new is appended.  A point is identified by the hash
of its resolved scenario; when a point appears more than once (``--retry-failed``), the last
row wins.

Every write failure (disk full, file-size limit, read-only file system, a directory at the
path) is a :class:`~mjslew.errors.WriteError` naming the file and the OS's reason (exit code
4); an append that fails leaves the file as it was before it (a partial row is cut off).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["ResultsFile", "table", "write_table"]


class ResultsFile:
    """Append-only JSON-lines store of sweep rows.

    Parameters
    ----------
    path : str or os.PathLike
        ``DIR/results.jsonl``; created when missing.
    """

    def __init__(self, path, *, repair: bool = True):
        self.path = Path(path)
        self.dropped = self._repair() if repair else 0

    def _repair(self) -> int:
        """Cut off a torn last line (and end a complete one with its newline); returns the bytes dropped."""
        if not self.path.exists():
            return 0
        try:
            data = self.path.read_bytes()
        except OSError as e:                                 # e.g. a directory where the file goes
            raise _write_error(self.path, e) from None
        good = _torn_tail(data)
        if good < len(data) or (data and not data.endswith(b"\n")):
            try:
                with open(self.path, "r+b") as f:
                    f.truncate(good)
                    if good and not data[:good].endswith(b"\n"):
                        f.seek(good)
                        f.write(b"\n")                    # a whole row that lost only its newline
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as e:
                raise _write_error(self.path, e) from None
        return len(data) - good

    def rows(self) -> list:
        """Every stored row, in the order written.

        A line that is not a JSON object with a string ``hash`` and ``status`` is an error
        (:class:`~mjslew.errors.OutputError`, one line naming the line), except a torn last
        line (:func:`_torn_tail`): without ``repair`` it is skipped here and cut off by the next
        writer.
        """
        from mjslew.errors import OutputError
        if not self.path.exists():
            return []
        if not self.path.is_file():
            raise OutputError(f"{self.path}: is not a file")
        data = self.path.read_bytes()
        out = []
        for i, raw in enumerate(data[:_torn_tail(data)].split(b"\n"), 1):
            if not raw.strip():
                continue
            row = _parse(raw)
            if not (isinstance(row, dict) and isinstance(row.get("hash"), str)
                    and isinstance(row.get("status"), str)):
                raise OutputError(f"{self.path}: line {i} is not a sweep row (a JSON object with "
                                  "'hash' and 'status'); was the file edited by hand? (only a torn last "
                                  "line is repaired)")
            out.append(row)
        return out

    def latest(self) -> dict:
        """Hash -> the last row written for it."""
        return {r["hash"]: r for r in self.rows() if "hash" in r}

    def append(self, row: dict) -> None:
        """Append one row and make it durable before returning: written whole (``os.write``
        until every byte is out, no buffer in this process) and ``fsync``-ed.

        Raises
        ------
        ValueError
            A non-finite float in ``row`` (JSON has no NaN; rows use None).
        mjslew.errors.WriteError
            The row could not be written (the OS's reason); the file is cut back to its
            length before the call, so no partial row stays behind.
        """
        data = (json.dumps(row, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        except OSError as e:
            raise _write_error(self.path, e) from None
        try:
            start = os.lseek(fd, 0, os.SEEK_END)
            try:
                view = memoryview(data)
                while view:
                    n = os.write(fd, view)
                    view = view[n:]
                os.fsync(fd)
            except OSError as e:
                try:
                    os.ftruncate(fd, start)          # no partial row for the next reader to trip on
                    os.fsync(fd)
                except OSError:
                    pass
                raise _write_error(self.path, e) from None
        finally:
            os.close(fd)

    def check_writable(self, need_bytes: int = 1 << 16) -> None:
        """Refuse, before any point is computed, a results file that cannot take rows.

        Opens it for appending (creating it when missing, writing nothing) and checks that
        its file system has ``need_bytes`` [bytes] free (a row is ~1-3 kB).

        Raises
        ------
        mjslew.errors.WriteError
            A directory at the path, no permission, a read-only file system, too little space.
        """
        import errno
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            try:
                st = os.fstatvfs(fd)
            finally:
                os.close(fd)
        except OSError as e:
            raise _write_error(self.path, e) from None
        free = st.f_bavail * st.f_frsize
        if free < need_bytes:
            raise _write_error(self.path, OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} "
                                                                f"({free} bytes free)"))


def _write_error(path, e):
    from mjslew.io import write_error
    return write_error(path, e)


def _parse(raw: bytes):
    """A line's JSON value, or None when it is not JSON (or not UTF-8)."""
    try:
        return json.loads(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError):
        return None


def _torn_tail(data: bytes) -> int:
    """Where the intact part of a results file ends: before its last non-empty line when that
    line does not parse (a write cut short by a kill), else at the end."""
    body = data.rstrip(b"\n")
    start = body.rfind(b"\n") + 1
    if body[start:].strip() and _parse(body[start:]) is None:
        return start
    return len(data)


def table(rows: list) -> dict:
    """Column-oriented view of rows: key -> list (missing keys are None), columns in first-seen order."""
    cols = []
    seen = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return {k: [r.get(k) for r in rows] for k in cols}


def write_table(rows: list, out_dir) -> Path:
    """Write ``results.parquet`` (pyarrow) or, without pyarrow, ``results.csv``; atomic.

    List-valued columns (layouts) stay lists in Parquet and are JSON text in CSV.
    Returns the path written.  A write failure is a :class:`~mjslew.errors.WriteError`
    naming that path (the previous table is kept).
    """
    from mjslew.io import atomic_path
    out_dir = Path(out_dir)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pa = None
    if pa is not None:
        cols = table(rows)
        arrays = {}
        for k, v in cols.items():
            try:
                arrays[k] = pa.array(v)
            except (pa.ArrowInvalid, pa.ArrowTypeError):      # mixed types: keep as JSON text
                arrays[k] = pa.array([None if x is None else json.dumps(x) for x in v])
        path = out_dir / "results.parquet"
        with atomic_path(path) as tmp:
            try:
                pq.write_table(pa.table(arrays), tmp)
            except OSError as e:                            # Arrow's IO errors carry no errno
                raise _write_error(path, e) from None
        return path
    import csv
    cols = table(rows)
    path = out_dir / "results.csv"
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(list(cols))
            for i in range(len(rows)):
                w.writerow(["" if cols[k][i] is None else
                            (json.dumps(cols[k][i]) if isinstance(cols[k][i], (list, dict)) else cols[k][i])
                            for k in cols])
    return path
