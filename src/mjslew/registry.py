"""A name -> implementation table filled by the modules of one package (maneuvers, controllers).

Each module of the package registers its kinds with a decorator; the table imports every
module of the package the first time a kind is not found in the module of its own name, so
adding a kind is adding one file.
"""

from __future__ import annotations

import importlib
import pkgutil

__all__ = ["Registry"]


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
