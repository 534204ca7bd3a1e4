"""The Maneuver protocol and the registry of ``maneuver.kind`` (documented in :mod:`mjslew.maneuvers`)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from mjslew.registry import Registry

__all__ = ["Maneuver", "register", "kinds", "builtin_kinds", "from_scenario", "estimate_cost",
           "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "mjslew.maneuvers"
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


def builtin_kinds() -> list:
    """The maneuver kinds registered in this package, sorted."""
    return _REGISTRY.kinds()


def kinds() -> list:
    """Built-in maneuver kinds and those published in the entry-point group ``mjslew.maneuvers``."""
    from mjslew.registry import entry_points
    return sorted(set(_REGISTRY.kinds()) | set(entry_points(ENTRY_POINT_GROUP)))


def from_scenario(s) -> Maneuver:
    """The maneuver of a scenario (``maneuver.kind``).

    A built-in kind is built by its class's ``from_scenario``; a ``FILE.py:Name``,
    ``module:Name`` or entry-point kind by :func:`mjslew.maneuvers.user.build`, which checks the
    user's maneuver (rest-to-rest, ascending switch times, consistent methods) before returning it.
    """
    from mjslew.scenario import ScenarioError
    cls = _REGISTRY.get(s.maneuver.kind)
    if cls is None:
        from mjslew.maneuvers import user
        if user.is_user_kind(s.maneuver.kind):
            return user.build(s)
        raise ScenarioError(f"maneuver.kind = {s.maneuver.kind!r}: must be one of {', '.join(kinds())}, "
                            "a FILE.py:Name or a module:Name")
    return cls.from_scenario(s)


def estimate_cost(s) -> float:
    """Estimated wall time [s] of building the scenario's maneuver (:func:`from_scenario`), cheap.

    The hook for a caller (``mjslew.run``) that says or refuses long work before doing it: each
    maneuver class may define a classmethod ``estimate_cost(s) -> float`` (seconds on a ~3 GHz
    core, from a fitted model of its design); a class without one costs 0 (closed forms).  An
    unknown or user kind is 0 here (it is not imported to be estimated).
    """
    cls = _REGISTRY.get(s.maneuver.kind)
    est = getattr(cls, "estimate_cost", None)
    return float(est(s)) if callable(est) else 0.0
