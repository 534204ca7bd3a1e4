"""Metrics of one trajectory and of the plant pairs (the numbers in summary.json)."""

from __future__ import annotations

import numpy as np

from mjslew.trajectory import Trajectory
from mjslew.units import m_to_ft

__all__ = ["metrics", "tip_nrmse", "summary", "summary_skeleton", "settling_time", "with_ft_twins",
           "SETTLE_TOL_M", "LINEAR_VALID_TIP_OVER_L"]

SETTLE_TOL_M = 0.01 * 0.3048     # [m] settling band of the tip: 0.01 ft (issue-12 comparisons)
# The quasimodal model keeps the deflection small (w << L).  Beyond this peak |tip| / L its
# geometric (cubic) error is no longer small: the validity map of docs/paper.md measures the
# tip NRMSE against MuJoCo at 0.53 % at 0.12 L, 1.2 % at 0.27 L and 6.6 % at 0.52 L (growing like
# (peak / L)^2), so 0.2 L keeps it near 1 %.  summary["linear_valid"] says which side a run is on.
LINEAR_VALID_TIP_OVER_L = 0.2


def settling_time(t, tip, tol: float = SETTLE_TOL_M) -> float:
    """First time [s] after which |tip| [m] stays within ``tol`` [m] to the end; NaN if it never does.

    The answer is a sample time: the sample after the last one outside the band (t[0] if
    the tip never leaves it).  A run whose last sample is outside has not settled (NaN).
    """
    out = np.flatnonzero(np.abs(np.asarray(tip)) >= tol)
    if out.size == 0:
        return float(t[0])
    if out[-1] == len(t) - 1:
        return float("nan")
    return float(t[out[-1] + 1])


def _rms(x) -> float:
    x = np.asarray(x)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def metrics(tr: Trajectory, *, tf: float, t1: float | None = None) -> dict:
    """Per-plant numbers: peak and residual tip motion, values at t_h, control effort.

    The values at t_1 and t_f are those of the last sample at or before each (the left limit
    of the half-interval, :meth:`~mjslew.trajectory.Trajectory.before`).
    """
    post = tr.t >= tf - 1e-12
    i_tf = tr.before(tf)
    out = {
        "max_abs_tip_m": float(np.max(np.abs(tr.tip))),
        "max_abs_tip_ft": float(m_to_ft(np.max(np.abs(tr.tip)))),
        "tip_at_tf_m": float(tr.tip[i_tf]),
        "tip_at_tf_ft": float(m_to_ft(tr.tip[i_tf])),
        "residual_tip_rms_m": _rms(tr.tip[post]),
        "settling_time_s": settling_time(tr.t, tr.tip),
        "sim_time_s": tr.duration,
        "wall_s": float(tr.meta.get("wall_s", float("nan"))),
    }
    if t1 is not None:
        i1 = tr.before(t1)
        out["tip_at_t1_m"] = float(tr.tip[i1])
        out["tip_at_t1_ft"] = float(m_to_ft(tr.tip[i1]))
        # the end of each half-interval tau = [t_i, t_h): t_h = t_1, then t_f
        out["tip_at_th_m"] = [out["tip_at_t1_m"], out["tip_at_tf_m"]]
        out["tip_at_th_ft"] = [out["tip_at_t1_ft"], out["tip_at_tf_ft"]]
    # control effort: peaks per actuator and energy int sum T^2 dt (beam actuators; hub separately)
    names = ["T1", "T2", "T3"] + [f"Te_{i}" for i in range(1, tr.controls.shape[1] - 2)]
    dt = float(tr.t[1] - tr.t[0]) if len(tr.t) > 1 else 0.0
    out["peak_torque"] = {n: float(np.max(np.abs(tr.controls[:, j]))) for j, n in enumerate(names)}
    out["control_energy_beam_N2m2s"] = float(np.sum(tr.controls[:, 3:] ** 2) * dt)
    out["control_energy_hub_N2m2s"] = float(np.sum(tr.controls[:, 2] ** 2) * dt)
    if tr.tip_est is not None:
        for label, th in (("t1", t1), ("tf", tf)):
            if th is not None:
                i = tr.before(th)
                out[f"observer_tip_error_at_{label}_m"] = float(abs(tr.tip_est[i] - tr.tip[i]))
    if "steps_per_s" in tr.meta:
        out["steps_per_s"] = float(tr.meta["steps_per_s"])
        out["real_time_factor"] = tr.duration / out["wall_s"] if out["wall_s"] > 0 else float("nan")
    return with_ft_twins(out)


def with_ft_twins(d: dict) -> dict:
    """``d`` with every length metric in both units: a ``<name>_ft`` beside each ``<name>_m``
    and a ``<name>_m`` beside each ``<name>_ft`` (lists element-wise), one namespace for
    summary.json, sweep rows and ``--require``.  Nested dicts are not touched."""
    from mjslew.units import FT
    out = dict(d)
    for k, v in d.items():
        for a, b, f in (("_m", "_ft", 1.0 / FT), ("_ft", "_m", FT)):
            if k.endswith(a) and not isinstance(v, dict):
                twin = k[:-len(a)] + b
                if twin not in out:
                    out[twin] = [None if x is None else float(x) * f for x in v] if isinstance(v, list) \
                        else (None if v is None else float(v) * f)
    return out


def tip_nrmse(mujoco: Trajectory, linear: Trajectory) -> float:
    """RMS(mujoco - linear) / RMS(mujoco) of the tip displacement over the whole run [-]
    (any two trajectories on one grid: the first is the reference)."""
    if len(mujoco.t) != len(linear.t) or not np.allclose(mujoco.t, linear.t, atol=1e-9):
        raise ValueError("trajectories are on different time grids")
    ref = _rms(mujoco.tip)
    if not ref > 0:
        return float("nan")                    # no tip motion at all: the ratio is undefined
    return _rms(mujoco.tip - linear.tip) / ref


def summary(trajs: dict, *, tf: float, t1: float | None = None, L: float | None = None) -> dict:
    """The numbers of summary.json: :func:`metrics` per plant, plus the tip NRMSEs of the pairs.

    Parameters
    ----------
    trajs : dict
        Plant name (``"linear"``, ``"mujoco"``, ``"fe"``) to :class:`~mjslew.trajectory.Trajectory`.
    tf : float
        End of the maneuver t_f [s].
    t1 : float, optional
        Switching time t_1 [s]; adds the values at t_1 (and at both t_h) when given.
    L : float, optional
        Beam length [m]; with a linear trajectory adds ``linear_tip_max_over_L`` (its peak
        |tip| / L), ``linear_valid`` (that ratio <= ``linear_valid_limit_over_L`` =
        :data:`LINEAR_VALID_TIP_OVER_L`: inside the small-deflection validity of the model).

    Returns
    -------
    dict
        ``{plant: metrics}``; ``"tip_nrmse"`` (dimensionless, :func:`tip_nrmse`: MuJoCo vs the
        linear model) when both ``"linear"`` and ``"mujoco"`` are present; with the FE plant
        also ``"fe_tip_nrmse"`` (FE vs linear, normalised by the FE tip) and
        ``"fe_mujoco_tip_nrmse"`` (FE vs MuJoCo, normalised by the MuJoCo tip) for the pairs present.
    """
    out = {name: metrics(tr, tf=tf, t1=t1) for name, tr in trajs.items()}
    if L is not None and "linear" in trajs:
        r = out["linear"]["max_abs_tip_m"] / L
        out["linear_tip_max_over_L"] = r
        out["linear_valid_limit_over_L"] = LINEAR_VALID_TIP_OVER_L
        out["linear_valid"] = bool(r <= LINEAR_VALID_TIP_OVER_L)
    if "linear" in trajs and "mujoco" in trajs:
        out["tip_nrmse"] = tip_nrmse(trajs["mujoco"], trajs["linear"])
    if "fe" in trajs and "linear" in trajs:
        out["fe_tip_nrmse"] = tip_nrmse(trajs["fe"], trajs["linear"])
    if "fe" in trajs and "mujoco" in trajs:
        out["fe_mujoco_tip_nrmse"] = tip_nrmse(trajs["mujoco"], trajs["fe"])
    return out


def summary_skeleton(plants, *, n_actuators: int, t1: bool, estimates: bool, L: float | None = None) -> dict:
    """The keys :func:`summary` will have for a run, before it runs (values meaningless).

    Made by calling :func:`summary` on three-sample stand-in trajectories of the given
    shapes, so it can never disagree with the real one.  Keys that depend on what a
    controller returns (``observer_tip_error_*`` when ``estimates``; its ``summary()``) are
    included when they may appear, so a ``--require`` on them is checked after the run too.

    Parameters
    ----------
    plants : iterable of str
        The plants the run flies (``"linear"``, ``"mujoco"``, ``"fe"``).
    n_actuators : int
        Beam actuators p (the ``peak_torque`` names ``Te_1 .. Te_p``).
    t1 : bool
        Whether the maneuver has a single switch time t_1 (the ``*_t1`` / ``tip_at_th`` keys).
    estimates : bool
        Whether a closed loop may record observer estimates.
    L : float, optional
        Beam length [m] (the ``linear_valid`` keys).
    """
    t = np.array([0.0, 0.5, 1.0])
    trajs = {}
    for p in plants:
        z = np.zeros((3, 3))
        tr = Trajectory(plant=p, scenario="", t=t, hub=z, hub_rate=z, v_hub=z, tip=np.ones(3),
                        tip_angle=np.zeros(3), sensors=np.zeros((3, 1, 2)), controls=np.zeros((3, 3 + n_actuators)),
                        theta0=np.zeros(3), tip_est=np.zeros(3) if estimates else None,
                        meta={"wall_s": 1.0, **({"steps_per_s": 1.0} if p in ("mujoco", "fe") else {})})
        trajs[p] = tr
    return summary(trajs, tf=0.5, t1=0.25 if t1 else None, L=L)
