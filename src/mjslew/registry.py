"""A name -> implementation table filled by the modules of one package (maneuvers, controllers).

Each module of the package registers its kinds with a decorator; the table imports every
module of the package the first time it is read, so adding a kind is adding one file.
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
        """The implementation of ``kind``, or None."""
        self._discover()
        return self._table.get(kind)

    def kinds(self) -> list:
        """The registered kinds, sorted."""
        self._discover()
        return sorted(self._table)
