"""The Maneuver protocol and the registry of ``maneuver.kind`` (documented in :mod:`mjslew.maneuvers`)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from mjslew.registry import Registry

__all__ = ["Maneuver", "register", "kinds", "from_scenario"]

_REGISTRY = Registry("maneuver", "mjslew.maneuvers")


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
        _REGISTRY.register(kind, cls)
        cls.kind = kind
        return cls
    return deco


def kinds() -> list:
    """Registered maneuver kinds."""
    return _REGISTRY.kinds()


def from_scenario(s) -> Maneuver:
    """The maneuver of a scenario (``maneuver.kind``)."""
    from mjslew.scenario import ScenarioError
    cls = _REGISTRY.get(s.maneuver.kind)
    if cls is None:
        raise ScenarioError(f"maneuver.kind = {s.maneuver.kind!r}: must be one of {', '.join(kinds())}")
    return cls.from_scenario(s)

