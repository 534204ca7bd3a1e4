"""Maneuvers: the commanded rigid-body slew theta0(t), Omega0(t), Omega0'(t).

A maneuver is any object with the :class:`Maneuver` protocol.  Each module of this package
registers its kinds with :func:`register`; the scenario key ``maneuver.kind`` picks one
(default ``"bang-bang"``, the paper's eq. 10).  Adding a maneuver is one new file here::

    from mjslew.maneuvers import register

    @register("my-slew")
    class MySlew:
        @classmethod
        def from_scenario(cls, s): ...
        # theta_f, t0, tf, duration, switch_times, angle(t), rate(t), accel(t), scalars(t)

Both plants use only the protocol: the feedforward torque is I_C times the step average of
Omega0' (from ``rate``), the measurements are taken relative to ``angle`` and ``rate``, and
the linear plant splits nothing at ``switch_times`` yet (see the speed issue).
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Protocol, runtime_checkable

__all__ = ["Maneuver", "register", "kinds", "from_scenario"]

_REGISTRY: dict = {}
_DISCOVERED = False


@runtime_checkable
class Maneuver(Protocol):
    """The commanded slew.  Times in s, angles in rad; arrays broadcast over ``t``."""
    theta_f: float          # slew angle [rad]
    t0: float               # start [s]

    @property
    def tf(self) -> float:
        """End of the slew [s]; the command is at rest at theta_f afterwards."""

    @property
    def duration(self) -> float:
        """tf - t0 [s]."""

    @property
    def switch_times(self) -> tuple:
        """Times [s] where Omega0' jumps (t0 and tf included), ascending."""

    def angle(self, t):
        """theta0(t) [rad]."""

    def rate(self, t):
        """Omega0(t) [rad/s]."""

    def accel(self, t):
        """Omega0'(t) [rad/s^2] (right-continuous at the switches)."""

    def scalars(self, t: float) -> tuple:
        """(Omega0, Omega0') at one time as plain floats."""


def register(kind: str):
    """Class decorator: make ``cls`` the maneuver of ``maneuver.kind = kind``."""
    def deco(cls):
        if kind in _REGISTRY and _REGISTRY[kind] is not cls:
            raise ValueError(f"maneuver kind {kind!r} registered twice")
        _REGISTRY[kind] = cls
        cls.kind = kind
        return cls
    return deco


def _discover() -> None:
    global _DISCOVERED
    if not _DISCOVERED:
        import mjslew.maneuvers as package
        for info in pkgutil.iter_modules(package.__path__):
            if info.name != "base":
                importlib.import_module(f"mjslew.maneuvers.{info.name}")
        _DISCOVERED = True


def kinds() -> list:
    """Registered maneuver kinds."""
    _discover()
    return sorted(_REGISTRY)


def from_scenario(s) -> Maneuver:
    """The maneuver of a scenario (``maneuver.kind``)."""
    from mjslew.scenario import ScenarioError
    _discover()
    kind = s.maneuver.kind
    if kind not in _REGISTRY:
        raise ScenarioError(f"maneuver.kind = {kind!r}: must be one of {', '.join(kinds())}")
    return _REGISTRY[kind].from_scenario(s)

