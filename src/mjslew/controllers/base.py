"""The Controller protocol, PlantContext and the registry of ``controller.kind`` (see :mod:`mjslew.controllers`)."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from mjslew.plants.layout import InputLayout, MeasurementLayout
from mjslew.registry import Registry
from mjslew.scenario import ScenarioError

__all__ = ["Controller", "PlantContext", "register", "kinds", "resolve", "make", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "mjslew.controllers"
_REGISTRY = Registry("controller", "mjslew.controllers")


@runtime_checkable
class Controller(Protocol):
    """A per-step controller.  ``step`` is called once per physics step on each plant."""

    def reset(self) -> None:
        """Forget all state (called before each plant's run)."""

    def step(self, t: float, y: np.ndarray) -> np.ndarray:
        """Commands for [t, t + dt) from the measurements at t.

        Parameters
        ----------
        t : time [s] (a multiple of the physics step).
        y : measurements, laid out by ``ctx.layout`` (:class:`mjslew.plants.layout.MeasurementLayout`).

        Returns
        -------
        u : (3 + p,) [T1 N, T2 N, T3 N m, T_e N m ...], perturbation inputs (``ctx.inputs``);
            the maneuver's feedforward torque is added by the plant.
        """


@dataclass(frozen=True)
class PlantContext:
    """What a controller may know about the plants it will fly (identical for both)."""
    scenario: Any
    maneuver: Any                       # mjslew.maneuvers.Maneuver
    dt: float                           # physics step [s]
    layout: MeasurementLayout
    inputs: InputLayout
    I_C: float                          # inertia about the mass centre [kg m^2]

    @cached_property
    def linear_plant(self):
        """The quasimodal LTV model (:class:`mjslew.plants.linear.LinearPlant`): A0..A3, Bu, Cy."""
        from mjslew.model import quasimodal
        from mjslew.plants.linear import LinearPlant
        return LinearPlant(quasimodal.from_scenario(self.scenario), self.maneuver)


def register(kind: str):
    """Decorator: make ``factory(scenario, ctx)`` the controller of ``controller.kind = kind``."""
    def deco(factory):
        return _REGISTRY.register(kind, factory)
    return deco


def _entry_points() -> dict:
    from importlib.metadata import entry_points
    try:
        eps = entry_points(group=ENTRY_POINT_GROUP)
    except TypeError:  # pragma: no cover - Python 3.9 API
        eps = entry_points().get(ENTRY_POINT_GROUP, [])
    return {ep.name: ep for ep in eps}


def kinds() -> list:
    """Built-in controller kinds and those published under ``mjslew.controllers``."""
    return sorted(set(_REGISTRY.kinds()) | set(_entry_points()))


def _load_attr(kind: str) -> Callable:
    src, _, name = kind.rpartition(":")
    if not src or not name.isidentifier():
        raise ScenarioError(f"controller.kind = {kind!r}: expected FILE.py:Name or module:Name")
    if src.endswith(".py"):
        path = Path(src)
        if not path.is_file():
            raise ScenarioError(f"controller.kind = {kind!r}: no such file {src!r}")
        mod_name = f"mjslew_user_{abs(hash(str(path.resolve())))}"
        spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as e:  # noqa: BLE001 - the user's code: report, don't crash
            sys.modules.pop(mod_name, None)
            raise ScenarioError(f"controller.kind = {kind!r}: importing {src!r} failed "
                                f"({type(e).__name__}: {e})") from None
    else:
        try:
            module = importlib.import_module(src)
        except ImportError as e:
            raise ScenarioError(f"controller.kind = {kind!r}: cannot import {src!r} ({e})") from None
    try:
        return getattr(module, name)
    except AttributeError:
        raise ScenarioError(f"controller.kind = {kind!r}: {src!r} has no {name!r}") from None


def resolve(kind: str) -> Callable:
    """The factory named by ``controller.kind`` (see the module docstring for the forms)."""
    factory = _REGISTRY.get(kind)
    if factory is not None:
        return factory
    if ":" in kind:
        return _load_attr(kind)
    eps = _entry_points()
    if kind in eps:
        return eps[kind].load()
    raise ScenarioError(f"controller.kind = {kind!r}: not a registered controller ({', '.join(kinds())}), "
                        "a FILE.py:Name or a module:Name")


def make(scenario, ctx: PlantContext) -> Controller:
    """Build the scenario's controller and check that it has the protocol's methods."""
    factory = resolve(scenario.controller.kind)
    ctl = factory(scenario, ctx)
    for meth in ("reset", "step"):
        if not callable(getattr(ctl, meth, None)):
            raise ScenarioError(f"controller.kind = {scenario.controller.kind!r}: the controller has no "
                                f"{meth}() method (see mjslew.controllers.Controller)")
    return ctl
