"""mjslew: MuJoCo-validated minimum-time slews of flexible spacecraft (Sharony & Meirovitch 1991).

Data flow, one subpackage per role::

    scenario (mjslew.scenario)                      one frozen, validated input
      -> plant models (mjslew.model)                continuum beam, quasimodal LTV matrices, MuJoCo chain
      -> maneuver (mjslew.maneuvers)                the commanded slew; "bang-bang" is eq. (10)
      -> controller (mjslew.controllers)            "paper" (mjslew.control: Riccati DEs, observer, K_D), "none", yours
      -> plants x controller x maneuver (mjslew.run, mjslew.plants)
      -> metrics, plots, video, claims (mjslew.analysis)

The curated API below is imported lazily (MuJoCo and numba are heavy), so ``import mjslew``
is cheap::

    import mjslew
    s = mjslew.load("paper-fig6", ["compensator.alpha=4"])
    res = mjslew.simulate(s)            # mjslew.run.run: both plants
    res.summary["mujoco"]["tip_at_tf_ft"]
"""

from __future__ import annotations

import importlib

__version__ = "0.2.0"

# public name -> (module, attribute)
_API = {
    "load": ("mjslew.scenario", "load"),
    "Scenario": ("mjslew.scenario", "Scenario"),
    "simulate": ("mjslew.run", "run"),         # (not "run": that is the module mjslew.run)
    "RunResult": ("mjslew.run", "RunResult"),
    "Trajectory": ("mjslew.trajectory", "Trajectory"),
    "Maneuver": ("mjslew.maneuvers", "Maneuver"),
    "BangBang": ("mjslew.maneuvers", "BangBang"),
    "register_maneuver": ("mjslew.maneuvers", "register"),
    "Controller": ("mjslew.controllers", "Controller"),
    "PlantContext": ("mjslew.controllers", "PlantContext"),
    "register_controller": ("mjslew.controllers", "register"),
    "MeasurementLayout": ("mjslew.plants.layout", "MeasurementLayout"),
    "InputLayout": ("mjslew.plants.layout", "InputLayout"),
    "design": ("mjslew.control.compensator", "design"),
    "MjslewError": ("mjslew.errors", "MjslewError"),
    "ScenarioError": ("mjslew.errors", "ScenarioError"),
    "SimulationError": ("mjslew.errors", "SimulationError"),
    "DesignConditionError": ("mjslew.errors", "DesignConditionError"),
}

__all__ = ["__version__", *_API]


def __getattr__(name):
    """Import an API name on first use (PEP 562)."""
    try:
        mod, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'mjslew' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(mod), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
