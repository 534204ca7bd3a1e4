"""The one result type of every simulation, linear or MuJoCo.

Time is on the first axis of every array. Both plants fill the same fields with the same
definitions, so comparison and plotting never care where a trajectory came from:

* ``hub``        (T, 3)  hub-centre x, y [m] (world) and hub angle [rad]
* ``hub_rate``   (T, 3)  their rates
* ``v_hub``      (T, 3)  perturbations of the rigid-body motion: position of the mass-centre
                         point in the commanded frame (x, y) [m] and hub angle minus theta_0 [rad]
                         (the paper's e1 v1, e1 v2 + E2^T v_e, e2 v3 + E3^T v_e)
* ``tip``        (T,)    transverse tip displacement from the line of the undeformed beam,
                         in the actual hub frame [m] (the elastic part)
* ``tip_angle``  (T,)    absolute angle of the tip section [rad]
* ``sensors``    (T, m/2, 2) absolute angle [rad] and rate [rad/s] at each beam sensor site
* ``controls``   (T, 3 + p)  actuator commands [T1, T2, T3, T_e...] [N, N, N m, N m]
                         including the maneuver feedforward on T3
* ``theta0``     (T,)    commanded hub angle [rad]
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .io import atomic_path

__all__ = ["Trajectory"]

_ARRAYS = ("t", "hub", "hub_rate", "v_hub", "tip", "tip_angle", "sensors", "controls", "theta0")


@dataclass(frozen=True)
class Trajectory:
    plant: str                   # "linear" | "mujoco"
    scenario: str
    t: np.ndarray
    hub: np.ndarray
    hub_rate: np.ndarray
    v_hub: np.ndarray
    tip: np.ndarray
    tip_angle: np.ndarray
    sensors: np.ndarray
    controls: np.ndarray
    theta0: np.ndarray
    meta: dict = field(default_factory=dict)   # dt, wall_s, steps, failure info, ...

    def __post_init__(self):
        T = len(self.t)
        for name in _ARRAYS:
            a = getattr(self, name)
            if len(a) != T:
                raise ValueError(f"Trajectory.{name}: {len(a)} samples, expected {T} (time is axis 0)")

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def at(self, t: float) -> int:
        """Index of the sample nearest time t."""
        return int(np.argmin(np.abs(self.t - t)))

    def save(self, path) -> None:
        """Atomic ``.npz``: arrays plus plant, scenario and meta (as JSON)."""
        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, plant=self.plant, scenario=self.scenario,
                         meta=json.dumps(self.meta), **{k: getattr(self, k) for k in _ARRAYS})

    @classmethod
    def load(cls, path) -> "Trajectory":
        with np.load(Path(path), allow_pickle=False) as z:
            kw = {k: z[k] for k in _ARRAYS}
            return cls(plant=str(z["plant"]), scenario=str(z["scenario"]),
                       meta=json.loads(str(z["meta"])), **kw)

    def equals(self, other: "Trajectory", rtol=0.0, atol=0.0) -> bool:
        return all(np.allclose(getattr(self, k), getattr(other, k), rtol=rtol, atol=atol)
                   for k in _ARRAYS)


assert {f.name for f in fields(Trajectory)} >= set(_ARRAYS)
