"""Atomic file output: results appear whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from mjslew.errors import OutputError

__all__ = ["atomic_path", "write_text", "write_json", "to_jsonable", "output_dir", "output_file",
           "OutputError", "MANIFEST"]


@contextmanager
def atomic_path(path, suffix=""):
    """Yield a temporary path beside ``path``; on success rename it over ``path``, else delete it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())           # mkstemp creates 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text(path, text: str) -> None:
    """Write a text file atomically (via :func:`atomic_path`; missing parent folders are created).

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; replaced whole, or left untouched if writing fails.
    text : str
        The content.
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def to_jsonable(x):
    """``x`` with its containers and numpy values converted, recursively, for :func:`json.dumps`.

    Parameters
    ----------
    x : object
        Dicts (keys become ``str``), lists and tuples (become lists), numpy arrays (nested
        lists), numpy scalars (Python ``float``/``int``/``bool``); anything else is returned as is.

    Returns
    -------
    object
        The converted value; non-finite floats (NaN, +-inf) become ``None`` (JSON ``null``).
    """
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if np.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON with a trailing newline, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file (see :func:`write_text`).
    obj : object
        Passed through :func:`to_jsonable` first, so numpy values are accepted and NaN/inf
        are written as ``null``.
    """
    write_text(path, json.dumps(to_jsonable(obj), indent=2, sort_keys=False) + "\n")


# --------------------------------------------------------------------------------------
# output folders: one run per folder, all files or none, one writer at a time
# --------------------------------------------------------------------------------------

MANIFEST = "manifest.json"      # written last inside every run folder: what the run wrote
# what run/validity/figures folders held before manifests: such a folder is replaced like a run
_LEGACY_RUN_FILES = ("summary.json", "trajectory_*.npz", "tip.png", "hub.png", "validity.json", "validity.png",
                     "claims.md", "claims.json", "fig*.png")


def _check_parent_writable(path: Path, opt: str, *, file_ok: bool = False) -> None:
    """Refuse before any work when ``path`` cannot be created or written.

    ``file_ok``: ``path`` itself may be an existing file (an output file to be replaced);
    otherwise only a directory or nothing may be there.
    """
    for anc in ([] if file_ok and path.is_file() else [path]) + list(path.parents):
        if anc.exists():
            if not anc.is_dir():
                raise OutputError(f"{opt} {str(path)!r}: {str(anc)!r} is a file, not a directory")
            break
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.probe-", dir=path.parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"{opt} {str(path)!r}: cannot write there ({e.strerror or e})") from None


@contextmanager
def _locked(path: Path, opt: str):
    """Hold an exclusive, non-blocking lock on ``.NAME.lock`` beside ``path`` for the body.

    The lock dies with the process (flock), so a killed run never blocks the next one; the
    file is removed on exit.  After locking, the file must still be the one at the path (a
    writer that just finished may have unlinked it): else lock again.
    """
    import fcntl
    lock_path = path.parent / f".{path.name}.lock"
    while True:
        f = open(lock_path, "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            who = f.read().strip()
            f.close()
            raise OutputError(f"{opt} {str(path)!r}: another mjslew process is writing there"
                              + (f" (pid {who})" if who else "") + "; wait for it or choose another path") from None
        try:
            same = os.fstat(f.fileno()).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        f.close()
    f.seek(0)
    f.truncate()
    f.write(str(os.getpid()))
    f.flush()
    try:
        yield
    finally:
        try:
            lock_path.unlink()
        except OSError:
            pass
        f.close()


def _clean_orphans(path: Path) -> list[str]:
    """Remove temporaries that a killed run left beside ``path`` (we hold the lock, so none is live)."""
    import shutil
    gone = []
    for p in path.parent.glob(f".{path.name}.*"):          # files: atomic_path temporaries
        if p.name == f".{path.name}.lock":
            continue
        if p.is_file():
            p.unlink(missing_ok=True)
        elif p.name.startswith((f".{path.name}.tmp-", f".{path.name}.old-")):
            shutil.rmtree(p, ignore_errors=True)
        else:
            continue
        gone.append(p.name)
    return gone


def _previous_run(path: Path, opt: str) -> bool:
    """True if ``path`` holds an earlier mjslew run (replaced); refuse a folder of other files."""
    if not path.exists():
        return False
    if not path.is_dir():
        raise OutputError(f"{opt} {str(path)!r}: exists and is not a directory")
    entries = sorted(p.name for p in path.iterdir())
    if not entries:
        return False
    if MANIFEST in entries:
        try:
            man = json.loads((path / MANIFEST).read_text())
            listed = set(man.get("files", [])) | {MANIFEST}
        except (OSError, ValueError, AttributeError):
            listed = set()
        foreign = [e for e in entries if e not in listed]
        if not foreign:
            return True
    else:
        # a run folder written before manifests existed (mjslew < 0.2): only its own file names
        import fnmatch
        foreign = [e for e in entries if not any(fnmatch.fnmatch(e, pat) for pat in _LEGACY_RUN_FILES)]
        if not foreign:
            return True
    shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
    raise OutputError(f"{opt} {str(path)!r}: holds files that are not one mjslew run's ({shown}); "
                      "choose a new or empty folder")


@contextmanager
def output_dir(path, opt: str = "--out", *, command: str = "", quiet: bool = True):
    """A run folder that appears whole or not at all.

    Checked before any work: the path is usable and writable, no other mjslew process writes
    there (a lock beside it), and it is new, empty, or holds exactly one earlier mjslew run
    (which is replaced: a folder holds one run).  Temporaries left by a killed run are
    removed.  The body writes into a temporary sibling folder; on success a ``manifest.json``
    listing the files is added and the folder is renamed into place; on any error or
    interrupt it is deleted and ``path`` keeps what it had.
    """
    import shutil
    path = Path(path)
    if path.name in ("", ".", "..") or path.is_symlink():
        path = path.resolve()                    # a symlinked folder: the run replaces its target
    _check_parent_writable(path, opt)
    with _locked(path, opt):
        _clean_orphans(path)
        replacing = _previous_run(path, opt)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
        try:
            yield tmp
            files = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
            (tmp / MANIFEST).write_text(json.dumps({"command": command, "files": files}, indent=2) + "\n")
            os.chmod(tmp, 0o777 & ~_umask())
            if replacing:
                old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
                os.replace(path, old / "run")
                os.replace(tmp, path)
                shutil.rmtree(old, ignore_errors=True)
                if not quiet:
                    import sys
                    sys.stderr.write(f"replaced the previous run in {path}\n")
            else:
                if path.exists():
                    path.rmdir()                    # empty (checked above)
                os.replace(tmp, path)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def _umask() -> int:
    u = os.umask(0)
    os.umask(u)
    return u


@contextmanager
def output_file(path, opt: str = "--out"):
    """A single output file written atomically, checked and locked before the work starts.

    Yields the temporary path to write; on success it is renamed over ``path``.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{opt} {str(path)!r}: is a directory, expected a file path")
    _check_parent_writable(path, opt, file_ok=True)
    with _locked(path, opt):
        _clean_orphans(path)
        with atomic_path(path) as tmp:
            yield tmp
