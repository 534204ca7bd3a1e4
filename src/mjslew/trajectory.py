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
* ``tip_est``    (T,)    closed loop only: tip deflection implied by the observer's estimate [m]
* ``f_est``      (T, n_W/2) closed loop only: the observer's disturbance estimate f_E_hat
* ``qvel``       (T, nv) MuJoCo plant only, when asked for (``keep_qpos``): the joint velocities
                         at the samples [m/s, rad/s] (exact rates for the modal-energy diagnostics)
* ``state``      FE plant (keep_qpos): (T, nodes, 2) beam nodes in the hub frame, along the hub
                 axis from its centre and lateral [m]; linear plant (T, 6 + 2N), when asked for (``keep_state``): the quasimodal
                         state x = [v_t, v_t', v3, v3', v_e, v_e'] [kg^1/2 m, kg^1/2 m/s]
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Optional

import numpy as np

from mjslew.io import atomic_path

__all__ = ["Trajectory"]

_ARRAYS = ("t", "hub", "hub_rate", "v_hub", "tip", "tip_angle", "sensors", "controls", "theta0")
_OPTIONAL = ("tip_est", "f_est", "state", "qvel")


@dataclass(frozen=True)
class Trajectory:
    """One plant's flight, sampled on the run's output grid (T samples; time on axis 0).

    Every plant (``"linear"``, ``"mujoco"``, ``"fe"``) fills the same fields with the same
    definitions; SI units throughout (the summary converts lengths to ft at the boundary).

    Attributes
    ----------
    plant : str
        ``"linear"`` (the quasimodal LTV model), ``"mujoco"`` (the chain) or ``"fe"`` (Exudyn).
    scenario : str
        Name of the scenario that was flown.
    t : ndarray, shape (T,)
        Sample times [s], from 0 (the start of the slew).
    hub : ndarray, shape (T, 3)
        Hub-centre x, y [m] in the world frame and hub angle [rad].
    hub_rate : ndarray, shape (T, 3)
        Their rates [m/s, m/s, rad/s].
    v_hub : ndarray, shape (T, 3)
        Perturbation of the commanded rigid motion: the mass-centre point's x, y in the
        commanded frame [m] and hub angle minus theta_0 [rad] (the paper's e1 v1,
        e1 v2 + E2^T v_e, e2 v3 + E3^T v_e).
    tip : ndarray, shape (T,)
        Transverse tip displacement from the line of the undeformed beam, in the actual hub
        frame [m] (MuJoCo: the tip site relative to the hub site; linear: sum_j w_j(L) v_j).
    tip_angle : ndarray, shape (T,)
        Absolute angle of the tip section [rad].
    sensors : ndarray, shape (T, m/2, 2)
        Absolute section angle [rad] and rate [rad/s] at each beam sensor site.
    controls : ndarray, shape (T, 3 + p)
        Commands [T1, T2, T3, T_e1..T_ep]: forces along the hub axes at the mass-centre point
        [N], the hub torque including the maneuver's feedforward I_C Omega0' [N m], the beam
        actuators' point torques [N m].
    theta0 : ndarray, shape (T,)
        Commanded hub angle theta_0 [rad].
    meta : dict
        ``dt`` (physics step [s]), ``steps``, ``wall_s`` [s], ``steps_per_s``, and per plant
        e.g. ``links``, ``rule``, ``damping_form``; failure information when a flight failed.
    tip_est : ndarray, shape (T,), optional
        Closed loop: the tip deflection implied by the observer's estimate [m].
    f_est : ndarray, shape (T, n_W/2), optional
        Closed loop: the observer's disturbance estimate f_E_hat (the modal components of
        -Omega0' Psi_bar that are estimated) [kg^1/2 m/s^2].
    state : ndarray, optional
        FE plant with ``keep_qpos``: (T, nodes, 2) beam nodes in the hub frame, along the hub
        axis from its centre and lateral [m]; linear plant with ``keep_state``: (T, 6 + 2N),
        the quasimodal state x = [v_t, v_t', v3, v3', v_e, v_e'] [kg^1/2 m, kg^1/2 m/s].
    qvel : ndarray, shape (T, nv), optional
        MuJoCo plant with ``keep_qpos``: the joint velocities at the samples [m/s, rad/s].

    Raises
    ------
    ValueError
        If an array's first axis is not the length of ``t``.
    """

    plant: str                   # "linear" | "mujoco" | "fe"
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
    tip_est: Optional[np.ndarray] = None
    f_est: Optional[np.ndarray] = None
    state: Optional[np.ndarray] = None
    qvel: Optional[np.ndarray] = None

    def __post_init__(self):
        T = len(self.t)
        for name in _ARRAYS + _OPTIONAL:
            a = getattr(self, name)
            if a is not None and len(a) != T:
                raise ValueError(f"Trajectory.{name}: {len(a)} samples, expected {T} (time is axis 0)")

    @property
    def duration(self) -> float:
        """Time span t[-1] - t[0] of the samples [s] (0 when there are none)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def at(self, t: float) -> int:
        """Index of the sample nearest time ``t`` [s]."""
        return int(np.argmin(np.abs(self.t - t)))

    def before(self, t: float) -> int:
        """Index of the last sample at or before time t [s] (the left limit "as t -> t_h" of a
        half-interval [t_i, t_h): a sample just after a switch already sees the new command)."""
        return max(0, int(np.searchsorted(self.t, t + 1e-9, side="right")) - 1)

    def save(self, path) -> None:
        """Write an atomic ``.npz`` (a temporary, then renamed): the arrays plus ``plant``,
        ``scenario`` and ``meta`` (as JSON); read it back with :meth:`load`.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.npz`` file to write (replaced whole, or left untouched on failure).
        """
        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as f:
                opt = {k: getattr(self, k) for k in _OPTIONAL if getattr(self, k) is not None}
                np.savez(f, plant=self.plant, scenario=self.scenario,
                         meta=json.dumps(self.meta), **{k: getattr(self, k) for k in _ARRAYS}, **opt)

    @classmethod
    def load(cls, path) -> "Trajectory":
        """Read a trajectory written by :meth:`save`.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.npz`` file.

        Returns
        -------
        Trajectory
            Optional arrays (``tip_est``, ``f_est``, ``state``, ``qvel``) are None when the file lacks them.
        """
        with np.load(Path(path), allow_pickle=False) as z:
            kw = {k: z[k] for k in _ARRAYS + _OPTIONAL if k in z.files}
            return cls(plant=str(z["plant"]), scenario=str(z["scenario"]),
                       meta=json.loads(str(z["meta"])), **kw)

    def equals(self, other: "Trajectory", rtol=0.0, atol=0.0) -> bool:
        """Whether every array of two trajectories agrees (``plant``, ``scenario``, ``meta`` ignored).

        Parameters
        ----------
        other : Trajectory
        rtol : float
            Relative tolerance of :func:`numpy.allclose`, dimensionless.
        atol : float
            Absolute tolerance, in each array's own units; both 0 (default) means exactly
            equal (NaN never equals NaN).

        Returns
        -------
        bool
            True if all arrays have the same shapes and agree, and the optional ones are
            present in both or in neither.
        """
        def same(a, b):
            if a is None or b is None:
                return a is None and b is None
            return a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=atol)
        return all(same(getattr(self, k), getattr(other, k)) for k in _ARRAYS + _OPTIONAL)


assert {f.name for f in fields(Trajectory)} >= set(_ARRAYS)
