"""A name -> implementation table filled by the modules of one package (maneuvers, controllers).

Each module of the package registers its kinds with a decorator; the table imports every
module of the package the first time a kind is not found in the module of its own name, so
adding a kind is adding one file.

Also the loaders of a user's own kind (shared by ``maneuver.kind``; ``controller.kind`` has its
own copy in :mod:`mjslew.controllers.base`): :func:`load_attr` for ``FILE.py:Name`` and
``module:Name``, :func:`entry_points` for a published entry-point group.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path

__all__ = ["Registry", "load_attr", "entry_points"]

from mjslew.errors import Terminated as _Terminated  # noqa: E402
_PASS = (GeneratorExit, _Terminated)


class Registry:
    """Kinds of one role (``what``: "maneuver" or "controller"), discovered from ``package``."""

    def __init__(self, what: str, package: str):
        self.what, self.package = what, package
        self._table: dict = {}
        self._discovered = False

    def register(self, kind: str, obj):
        """Make ``obj`` the implementation of ``kind``; registering another under it is an error."""
        if kind in self._table and self._table[kind] is not obj:
            raise ValueError(f"{self.what} kind {kind!r} registered twice")
        self._table[kind] = obj
        return obj

    def _discover(self) -> None:
        if not self._discovered:
            self._discovered = True
            pkg = importlib.import_module(self.package)
            for info in pkgutil.iter_modules(pkg.__path__):
                if info.name != "base":
                    importlib.import_module(f"{self.package}.{info.name}")

    def get(self, kind: str):
        """The implementation of ``kind``, or None.

        A kind that lives in the module of its own name (``"lqg"`` in ``lqg.py``, ``"bang-bang"``
        in ``bangbang.py``) is found by importing that module alone, so a run loads only the
        kinds it uses; anything else imports the whole package once.
        """
        if kind not in self._table and not self._discovered and isinstance(kind, str):
            name = kind.replace("-", "").replace(" ", "")
            if name.isidentifier() and name != "base":
                try:
                    importlib.import_module(f"{self.package}.{name}")
                except ModuleNotFoundError as e:
                    if e.name != f"{self.package}.{name}":
                        raise
        if kind not in self._table:
            self._discover()
        return self._table.get(kind)

    def kinds(self) -> list:
        """The registered kinds, sorted."""
        self._discover()
        return sorted(self._table)


def _one_line(e: BaseException) -> str:
    """An exception's message on one line (the user's messages may span several)."""
    return " ".join(str(e).split()) or "(no message)"


def entry_points(group: str) -> dict:
    """{name: EntryPoint} published under ``group`` by installed distributions."""
    return dict(_entry_points(group))


@functools.lru_cache(maxsize=None)
def _entry_points(group: str) -> tuple:
    from importlib.metadata import entry_points as eps
    try:
        found = eps(group=group)
    except TypeError:  # pragma: no cover - Python 3.9 API
        found = eps().get(group, [])
    return tuple((ep.name, ep) for ep in found)


@functools.lru_cache(maxsize=64)
def _exec_file(path: str, mtime_ns: int, size: int):
    """The module of a user's Python file, executed once per content version (path, mtime, size)."""
    mod_name = f"mjslew_user_{abs(hash((path, mtime_ns, size)))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(mod_name, None)
        raise
    return module


def load_attr(kind: str, key: str):
    """The object named by ``kind`` = ``"FILE.py:Name"`` or ``"package.module:Name"``.

    Parameters
    ----------
    kind : str
        ``FILE.py:Name`` (a relative file from the working directory; scenario files make theirs
        absolute when loaded) or ``module:Name`` (an importable module).
    key : str
        The scenario key that named it (``"maneuver.kind"``), for the messages.

    Raises
    ------
    ScenarioError
        A malformed kind, a missing file, a module that cannot be imported, no such name.
    UserCodeError
        The user's file raised while it was executed (also ``SystemExit`` / ``KeyboardInterrupt``).
    """
    from mjslew.errors import ScenarioError, UserCodeError
    src, _, name = kind.rpartition(":")
    if not src or not name.isidentifier():
        raise ScenarioError(f"{key} = {kind!r}: expected FILE.py:Name or module:Name")
    if src.endswith(".py"):
        path = Path(src)
        if not path.is_file():
            raise ScenarioError(f"{key} = {kind!r}: no such file {src!r}")
        st = path.stat()
        try:
            module = _exec_file(str(path.resolve()), st.st_mtime_ns, st.st_size)
        except BaseException as e:  # noqa: BLE001 (GeneratorExit aside: none here) - the user's code
            if isinstance(e, _PASS):                # a SIGTERM of the run, not the user's code
                raise
            raise UserCodeError(path.name, "import", f"{type(e).__name__}: {_one_line(e)}") from None
    else:
        try:
            module = importlib.import_module(src)
        except ImportError as e:
            raise ScenarioError(f"{key} = {kind!r}: cannot import {src!r} ({e})") from None
        except BaseException as e:  # noqa: BLE001 (GeneratorExit aside: none here) - the user's module raised
            if isinstance(e, _PASS):                # a SIGTERM of the run, not the user's code
                raise
            raise UserCodeError(src, "import", f"{type(e).__name__}: {_one_line(e)}") from None
    try:
        return getattr(module, name)
    except AttributeError:
        raise ScenarioError(f"{key} = {kind!r}: {src!r} has no {name!r}") from None
