"""Atomic file output: results appear whole or not at all, and nothing of the user's is lost.

* Every temporary mjslew creates is named ``.mjslew-tmp-PID-NAME.XXXXXXXX`` (:data:`TMP_PREFIX`,
  the writer's process id, the target's name): a write that is killed leaves one behind, and the
  next write into that folder removes it (:func:`remove_stale_temporaries`: only that pattern,
  only when its process is gone and it is older than the current process).
* A failure to write (disk full, file-size limit, read-only file system, a directory where a
  file goes) is a :class:`~mjslew.errors.WriteError` naming the target path and the OS's reason
  (exit code 4); the target keeps what it had and no temporary is left.
* A run folder (:func:`output_dir`) is replaced only when every file in it is one that
  mjslew's own ``manifest.json`` lists with the size and SHA-256 it had when mjslew wrote it;
  anything else (the user's own ``fig1_my_paper.png``, a file edited since, a folder without
  a manifest) is refused with one line naming the folder and the file, before any work.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from mjslew.errors import MjslewError, OutputError, WriteError

__all__ = ["atomic_path", "write_text", "write_json", "to_jsonable", "output_dir", "output_file",
           "OutputError", "WriteError", "MANIFEST", "TMP_PREFIX", "remove_stale_temporaries",
           "write_error", "file_digest"]

TMP_PREFIX = ".mjslew-tmp-"          # every temporary file or folder mjslew writes starts so
_TMP_RE = re.compile(r"^\.mjslew-tmp-(\d+)-")
_PROCESS_START = time.time()         # (import time of this module: at or after the process start)
_swept: set = set()                  # folders already cleaned of stale temporaries by this process

# errno values that can only mean "this output could not be written"
_WRITE_ERRNOS = {errno.ENOSPC, errno.EFBIG, errno.EROFS, getattr(errno, "EDQUOT", errno.ENOSPC)}


def write_error(path, e: BaseException) -> WriteError:
    """The :class:`~mjslew.errors.WriteError` for OS error ``e`` met writing ``path`` (the OS's reason)."""
    if isinstance(e, WriteError):
        return e
    reason = getattr(e, "strerror", None) or (str(e).strip().splitlines() or [type(e).__name__])[0]
    return WriteError(path, reason)


def _within(name, root) -> bool:
    if not name:
        return False
    try:
        name, root = os.path.abspath(os.fsdecode(name)), os.path.abspath(os.fsdecode(root))
    except (TypeError, ValueError):
        return False
    return name == root or name.startswith(root + os.sep)


def _is_write_error(e: BaseException, tmp) -> bool:
    """``e`` is an OS error of writing the temporary ``tmp`` (a file or a folder)."""
    if not isinstance(e, OSError) or isinstance(e, MjslewError):
        return False
    return e.errno in _WRITE_ERRNOS or _within(e.filename, tmp) or _within(getattr(e, "filename2", None), tmp)


def _tmp_prefix(path: Path) -> str:
    return f"{TMP_PREFIX}{os.getpid()}-{path.name[:80]}."


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine (a zombie does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:                       # EPERM: someone else's process
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


def _remove(entry) -> bool:
    import shutil
    try:
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path)
        else:
            os.unlink(entry.path)
        return True
    except OSError:
        return False


def remove_stale_temporaries(folder) -> list:
    """Remove the temporaries that killed mjslew processes left in ``folder``; returns their names.

    Only entries named ``.mjslew-tmp-PID-...`` (:data:`TMP_PREFIX`) whose process ``PID`` no
    longer runs on this machine and that were last modified before the current process started
    are removed; anything else is left alone.  Done once per folder and process (a write calls
    it before creating its own temporary).  A folder shared between machines may keep another
    machine's temporaries of dead processes only if their PID runs here.
    """
    key = os.path.abspath(os.fspath(folder))
    if key in _swept:
        return []
    _swept.add(key)
    gone = []
    try:
        it = os.scandir(key)
    except OSError:
        return gone
    me = os.getpid()
    with it:
        for e in it:
            m = _TMP_RE.match(e.name)
            if not m or int(m.group(1)) == me or _alive(int(m.group(1))):
                continue
            try:
                if e.stat(follow_symlinks=False).st_mtime >= _PROCESS_START:
                    continue
            except OSError:
                continue
            if _remove(e):
                gone.append(e.name)
    return gone


@contextmanager
def atomic_path(path, suffix=""):
    """Yield a temporary path beside ``path``; on success rename it over ``path``, else delete it.

    The temporary is ``.mjslew-tmp-PID-NAME.XXXXXXXX`` + ``suffix`` (default: the suffix of
    ``path``); stale temporaries of killed processes in that folder are removed first
    (:func:`remove_stale_temporaries`).  An OS error of writing the temporary or of the rename
    (disk full, file too large, read-only file system, a directory at ``path``) becomes a
    :class:`~mjslew.errors.WriteError` naming ``path``; ``path`` keeps what it had.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(path.parent)
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(path), suffix=suffix or path.suffix, dir=path.parent)
        os.close(fd)
    except OSError as e:
        raise write_error(path, e) from None
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())           # mkstemp creates 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if _is_write_error(e, tmp) or (isinstance(e, OSError) and not isinstance(e, MjslewError)
                                       and _within(e.filename, path)):
            raise write_error(path, e) from None
        raise


def write_text(path, text: str) -> None:
    """Write a text file atomically (via :func:`atomic_path`; missing parent folders are created).

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; replaced whole, or left untouched if writing fails.
    text : str
        The content.

    Raises
    ------
    mjslew.errors.WriteError
        The file could not be written (the OS's reason); ``path`` is unchanged.
    """
    with atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            f.write(text)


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
MANIFEST_FORMAT = 2             # 2: "verify" holds each file's size [bytes] and SHA-256


def file_digest(path) -> tuple:
    """``(size [bytes], SHA-256 hex digest)`` of a file's content."""
    h = hashlib.sha256()
    n = 0
    with open(path, "rb") as f:
        while True:
            b = f.read(1 << 20)
            if not b:
                break
            h.update(b)
            n += len(b)
    return n, h.hexdigest()


def _tree(folder: Path) -> list:
    """Relative paths (``/``-separated) of every non-folder entry under ``folder``, sorted;
    symbolic links are entries (never followed)."""
    out = []
    for root, dirs, files in os.walk(folder):
        rel = os.path.relpath(root, folder)
        for name in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            out.append(name if rel == "." else f"{rel}/{name}".replace(os.sep, "/"))
        dirs[:] = [d for d in dirs if not os.path.islink(os.path.join(root, d))]
    return sorted(out)


def _manifest_of(folder: Path, command: str) -> dict:
    files = [f for f in _tree(folder) if f != MANIFEST]
    verify = {}
    for f in files:
        size, sha = file_digest(folder / f)
        verify[f] = {"size": size, "sha256": sha}
    return {"format": MANIFEST_FORMAT, "command": command, "files": files, "verify": verify}


def _unverified(path: Path) -> tuple:
    """``(file, why)`` of the first entry of folder ``path`` that is not verified as written by
    mjslew (listed in its manifest with the same size and SHA-256), or ``None`` when all are."""
    entries = [e for e in _tree(path) if e != MANIFEST]
    if not (path / MANIFEST).is_file() or (path / MANIFEST).is_symlink():
        return (entries or [MANIFEST])[0], "cannot be verified (the folder has no mjslew manifest.json)"
    try:
        man = json.loads((path / MANIFEST).read_text(encoding="utf-8"))
        verify = man.get("verify")
        if not isinstance(verify, dict):
            raise ValueError
    except (OSError, ValueError, AttributeError, UnicodeDecodeError):
        return MANIFEST, "is not an mjslew manifest with each file's size and SHA-256 (or of mjslew < 0.3)"
    for e in entries:
        rec = verify.get(e)
        if os.path.islink(path / e) or not os.path.isfile(path / e):
            return e, "is not a regular file mjslew wrote"
        if not isinstance(rec, dict):
            return e, "is not listed in its manifest.json"
        try:
            if os.path.getsize(path / e) != rec.get("size"):
                return e, "has changed since mjslew wrote it (its size differs from manifest.json)"
        except OSError as x:
            return e, f"cannot be read ({x.strerror})"
    for e in entries:
        try:
            if file_digest(path / e)[1] != verify[e].get("sha256"):
                return e, "has changed since mjslew wrote it (its SHA-256 differs from manifest.json)"
        except OSError as x:
            return e, f"cannot be read ({x.strerror})"
    return None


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
        fd, probe = tempfile.mkstemp(prefix=_tmp_prefix(path) + "probe-", dir=path.parent)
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


def _clean_orphans(path: Path) -> list:
    """Remove temporaries that killed writers of ``path`` left beside it; returns their names.

    Called with the lock of ``path`` held, so no live mjslew writes ``path``: a temporary of
    this target (``.mjslew-tmp-PID-NAME.*``) whose process is gone is stale.  Also the exact
    temporary names of mjslew < 0.3 (``.NAME.XXXXXXXX.SUFFIX``, ``.NAME.tmp-XXXXXXXX``,
    ``.NAME.old-XXXXXXXX``, ``.NAME.probe-XXXXXXXX``), whose writers took the same lock.
    """
    mine = re.compile(r"^\.mjslew-tmp-(\d+)-" + re.escape(path.name[:80]) + r"\.")
    legacy = re.compile(r"^\." + re.escape(path.name) + r"\.(?:(?:tmp|old|probe)-)?[a-z0-9_]{8}"
                        + re.escape(path.suffix) + "$|^\\." + re.escape(path.name)
                        + r"\.(?:tmp|old|probe)-[a-z0-9_]{8}$")
    gone = []
    try:
        it = os.scandir(path.parent)
    except OSError:
        return gone
    with it:
        for e in it:
            m = mine.match(e.name)
            if m:
                if int(m.group(1)) == os.getpid() or _alive(int(m.group(1))):
                    continue
            elif not legacy.match(e.name):
                continue
            if _remove(e):
                gone.append(e.name)
    return gone


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    import ctypes
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextmanager
def output_dir(path, opt: str = "--out", *, command: str = "", quiet: bool = True):
    """A run folder that appears whole or not at all, and never replaces what is not mjslew's.

    Checked before any work: the path is usable and writable, no other mjslew process writes
    there (a lock beside it), and it is new, empty, or holds exactly one earlier mjslew run:
    every file in it is listed in its ``manifest.json`` with the size and SHA-256 it had when
    mjslew wrote it.  Such a run is replaced (a folder holds one run); anything else is
    refused with one line naming the folder and the first file that is not verified
    (:class:`~mjslew.errors.OutputError`, exit code 2), and nothing is touched.  Temporaries
    left by killed runs are removed.  The body writes into a temporary sibling folder
    (``.mjslew-tmp-PID-NAME.*``); on success ``manifest.json`` (each file's size and SHA-256)
    is added and the folder is swapped into place in one rename; on any error or interrupt it
    is deleted and ``path`` keeps what it had.  An OS error writing it (disk full, file too
    large, ...) is a :class:`~mjslew.errors.WriteError` naming the file (exit code 4).

    Parameters
    ----------
    path : str or os.PathLike
        The run folder.
    opt : str
        The option that named it (for messages).
    command : str
        The command line, recorded in the manifest.
    quiet : bool
        Do not say on stderr that a previous run was replaced.
    """
    import shutil
    path = Path(path).absolute()                 # fixed now: user code may chdir during the run
    try:
        if path.name in ("", ".", "..") or path.is_symlink():
            path = path.resolve()                # a symlinked folder: the run replaces its target
    except OSError as e:                         # a name too long, a loop of links, ...
        raise OutputError(f"{opt} {str(path)!r}: unusable path ({e.strerror or e})") from None
    _check_parent_writable(path, opt)
    with _locked(path, opt):
        _clean_orphans(path)
        replacing = _previous_run(path, opt)
        remove_stale_temporaries(path.parent)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=_tmp_prefix(path), dir=path.parent))
        except OSError as e:
            raise write_error(path, e) from None
        try:
            yield tmp
            man = _manifest_of(tmp, command)
            with open(tmp / MANIFEST, "w", encoding="utf-8") as f:
                f.write(json.dumps(man, indent=2) + "\n")
            os.chmod(tmp, 0o777 & ~_umask())
            if replacing:
                if not _exchange(tmp, path):
                    old = Path(tempfile.mkdtemp(prefix=_tmp_prefix(path), dir=path.parent))
                    os.replace(path, old / "run")
                    os.replace(tmp, path)
                    tmp = old
                shutil.rmtree(tmp, ignore_errors=True)          # now the previous run
                if not quiet:
                    import sys
                    sys.stderr.write(f"replaced the previous run in {path}\n")
            else:
                if path.exists():
                    path.rmdir()                    # empty (checked above)
                os.replace(tmp, path)
        except BaseException as e:
            shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(e, WriteError) and _within(e.path, tmp):
                raise WriteError(path / os.path.relpath(e.path, tmp), e.reason) from None
            if _is_write_error(e, tmp):
                where = e.filename if _within(e.filename, tmp) else None
                raise write_error(path / os.path.relpath(where, tmp) if where else path, e) from None
            raise


def _previous_run(path: Path, opt: str) -> bool:
    """True if ``path`` holds an earlier mjslew run, verified file by file (it is replaced);
    False if it is missing or empty; else refuse (:class:`OutputError` naming the file)."""
    if not path.exists():
        return False
    if not path.is_dir():
        raise OutputError(f"{opt} {str(path)!r}: exists and is not a directory")
    if not any(path.iterdir()):
        return False
    bad = _unverified(path)
    if bad is None:
        return True
    name, why = bad
    raise OutputError(f"{opt} {str(path)!r}: holds files that are not one mjslew run's: {name!r} {why}; "
                      "nothing was changed - choose a new or empty folder")


def _umask() -> int:
    u = os.umask(0)
    os.umask(u)
    return u


@contextmanager
def output_file(path, opt: str = "--out"):
    """A single output file written atomically, checked and locked before the work starts.

    Yields the temporary path to write; on success it is renamed over ``path``.  Temporaries
    that killed writers of ``path`` left beside it are removed first.  Write failures are
    :class:`~mjslew.errors.WriteError` (see :func:`atomic_path`).
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{opt} {str(path)!r}: is a directory, expected a file path")
    _check_parent_writable(path, opt, file_ok=True)
    with _locked(path, opt):
        _clean_orphans(path)
        with atomic_path(path) as tmp:
            yield tmp
