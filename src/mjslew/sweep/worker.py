"""One sweep point on a worker: resolved scenario in, one flat JSON-ready row out.

:func:`run_point` never raises for anything a point can do: a numerical failure of a plant is
``status = "diverged"`` (which plant, when, and the simulator's text), a violated design
condition is ``status = "design_failed"`` (the condition), any other refusal or error is
``status = "error"`` (its message).  Only the client writes files; workers return rows, so a
sweep over several machines needs no shared disk.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time

__all__ = ["run_point", "row_metrics", "metric_keys", "refusal", "STATUSES", "worker_env", "die_with_parent"]

STATUSES = ("ok", "diverged", "design_failed", "error")
PARENT_POLL_S = 0.5          # [s] how often the watchdog thread looks for the parent's death


def worker_env() -> dict:
    """Environment for worker processes: BLAS on one thread unless the user chose a count.

    Small matrices (14-80 states) lose up to 100x to BLAS threading on few cores, and a sweep
    already uses every core with one point per worker (:mod:`mjslew.threads`).
    """
    from mjslew.threads import BLAS_VARS
    return {v: os.environ.get(v) or "1" for v in BLAS_VARS}


def die_with_parent(parent_pid: int) -> None:
    """Pool-worker initializer: this process exits when ``parent_pid`` (the sweep) dies.

    A SIGKILL of the sweep runs no clean-up, so its workers would live on re-parented (~340 MB
    each).  Two mechanisms, so either suffices:

    * Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through ctypes) - the kernel kills this
      process when the thread that created it ends (the sweep's main thread);
    * everywhere: a daemon thread that polls :func:`os.getppid` every :data:`PARENT_POLL_S`
      seconds and ends the process (``os._exit``) when the parent is no longer ``parent_pid``.

    A parent that died before either was in place is caught by the first check here.
    Workers hold nothing of the user's (only the client writes), so dying at once loses nothing.

    Parameters
    ----------
    parent_pid : int
        Process id of the sweep client that started the pool.
    """
    import threading
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal
            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):           # pragma: no cover - no prctl: the thread remains
            pass
    if os.getppid() != parent_pid:                 # died before the death signal was armed
        os._exit(1)

    def watch():
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)
    threading.Thread(target=watch, name="mjslew-parent-watchdog", daemon=True).start()


_PINNED = []


def _limit_threads() -> None:
    """Once per process: BLAS to one thread unless the user set a count (remote Dask workers)."""
    if not _PINNED:
        from mjslew.threads import pin_blas
        _PINNED.append(pin_blas())


def _finite(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None                                   # JSON has no NaN; None reads back as NaN in pandas
    return x


# length metrics of a plant's summary: every one is in the row in metres and in feet
_LENGTH_METRICS = ("max_abs_tip", "tip_at_tf", "tip_at_t1", "residual_tip_rms", "observer_tip_error_at_t1",
                   "observer_tip_error_at_tf")
_OTHER_METRICS = ("settling_time_s", "control_energy_beam_N2m2s", "control_energy_hub_N2m2s", "wall_s")
_PLANT_METRICS = (tuple(f"{b}_{u}" for b in _LENGTH_METRICS for u in ("m", "ft")) + _OTHER_METRICS
                  + ("peak_hub_torque_Nm", "peak_beam_torque_Nm"))


def metric_keys(plants) -> set:
    """Every numeric row column a report can colour by, for these plants (lengths in ``_m`` and ``_ft``)."""
    from mjslew.analysis.spillover import ROW_KEYS
    out = {f"{p}.{k}" for p in plants for k in _PLANT_METRICS} | {"wall_s", "tf_s", "design.alpha", "design.beta"}
    if len(plants) == 2:
        out.add("tip_nrmse")
    from mjslew.analysis.margins import METRIC_KEYS, PLANTS as MARGIN_PLANTS
    out |= {f"{p}.{k}" for p in MARGIN_PLANTS for k in METRIC_KEYS}
    return out | {k for k in ROW_KEYS if k not in ("residual_energy_qvel", "predicted_stable_post")}


def row_metrics(summary: dict, plants) -> dict:
    """Flatten a run summary into the row's metric columns (``"<plant>.<metric>"``).

    Every length is given twice, ``_m`` [m] and ``_ft`` [ft], whichever of the two the summary
    holds (the metre value when it has both); the rest keep their units in their names
    (``_s``, ``_N2m2s``, ``_Nm``).
    """
    from mjslew.units import FT
    out = {}
    for p in plants:
        m = summary.get(p)
        if m is None:
            continue
        for b in _LENGTH_METRICS:
            if f"{b}_m" in m:
                v = float(m[f"{b}_m"])
            elif f"{b}_ft" in m:
                v = float(m[f"{b}_ft"]) * FT
            else:
                continue
            out[f"{p}.{b}_m"] = _finite(v)
            out[f"{p}.{b}_ft"] = _finite(v / FT)
        for k in _OTHER_METRICS:
            if k in m:
                out[f"{p}.{k}"] = _finite(float(m[k]))
        pk = m.get("peak_torque", {})
        if pk:
            out[f"{p}.peak_hub_torque_Nm"] = _finite(float(pk.get("T3", float("nan"))))
            beam = [v for k, v in pk.items() if k.startswith("Te_")]
            out[f"{p}.peak_beam_torque_Nm"] = _finite(float(max(beam))) if beam else None
    if "tip_nrmse" in summary:
        out["tip_nrmse"] = _finite(float(summary["tip_nrmse"]))
    d = summary.get("design")
    if isinstance(d, dict):
        for k in ("alpha", "beta", "design_wall_s"):
            if isinstance(d.get(k), (int, float)):
                out[f"design.{k}"] = _finite(float(d[k]))
    return out


def _diagnostics(res) -> dict:
    """Spillover diagnostics of the truth plant (:mod:`mjslew.analysis.spillover`), JSON-ready.

    A run whose MuJoCo plant diverged still gets the run-independent keys (the predicted
    spectral radii, the spillover indices) from its chain and controller, so a row can show
    "predicted unstable, and it diverged".  A failure inside the diagnostics is recorded in
    ``diagnostics_error``; it never turns the row into an error.
    """
    from mjslew.analysis import spillover
    try:
        if "mujoco" in res.trajectories:
            d = spillover.diagnostics(res)
        else:
            d = spillover.scenario_diagnostics(res.scenario, chain=res.chain, controller=res.controller)
    except Exception as e:                        # noqa: BLE001 - diagnostics are extra columns
        return {"diagnostics_error": f"{type(e).__name__}: {e}"}
    return {k: (_finite(float(v)) if isinstance(v, (float, int)) and not isinstance(v, bool) else v)
            for k, v in d.items()}


def _peak_rss_mib():
    """Peak resident memory of this worker process so far [MiB] (None where unknown)."""
    try:
        import resource
    except ImportError:                              # pragma: no cover - not POSIX
        return None
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / (1024.0 * 1024.0) if sys.platform == "darwin" else kb / 1024.0


MAX_PLAUSIBLE_STEP_S = 0.1   # [s] no chain steps slower: below steps x this the wall limit cannot bite


def refusal(s, plants, *, force: bool = False, keep_qpos: bool = False):
    """Why the resource limits refuse to fly scenario ``s`` on ``plants``, or None.

    The checks of :func:`mjslew.run.run` before its design (:mod:`mjslew.budget`: the
    maneuver's own design or table, the slew's resolution, steps, memory, the gain schedule,
    the MuJoCo and FE wall times), on
    a lower-bound estimate: the bang-bang duration of the slew (shaped and time-optimal slews
    last longer; their design is not run here) and the MuJoCo step measured only when the
    step count could make the wall limit bite (over ``MAX_WALL_S / MAX_PLAUSIBLE_STEP_S``
    steps).  A refusal here is therefore also a refusal of the run.  Anything other than a
    refusal (a chain that does not calibrate, an error, a user's maneuver) returns None: the
    point's row reports it.

    Returns
    -------
    str or None
        The refusal's one-line message.
    """
    from mjslew import budget
    from mjslew.errors import ScenarioError
    try:
        from mjslew import maneuvers
        if s.maneuver.kind not in maneuvers.kinds():      # a user's maneuver: its duration is its own
            return None
        from mjslew.run import _grid_step, truth_chain
        chain = truth_chain(s)
        m = chain.model
        dt = _grid_step(s, chain, plants)
        est = budget.estimate_run(s, dt, plants, n_dofs=m.nq, n_sensor_data=m.nsensordata,
                                  n_controls=m.nu, keep_qpos=keep_qpos)
    except Exception:                                # noqa: BLE001 - not a refusal: the worker reports it
        return None
    try:
        check_maneuver = getattr(budget, "check_maneuver", None)     # the slew's own design/table cost
        if check_maneuver is not None:
            check_maneuver(s, force=force, quiet=True)
        budget.check_run(s, est, force=force, stiffest_hz=float(chain.frequencies_hz.max()))
        if "mujoco" in plants and est.steps * budget.FLIGHT_STEP_FACTOR * MAX_PLAUSIBLE_STEP_S > budget.MAX_WALL_S:
            budget.check_wall(s, est, budget.measure_step_s(m, chain=chain), force=force, quiet=True)
        if "fe" in plants:
            from mjslew.plants.fe import auto_elements
            budget.check_wall_fe(s, est, s.fe.elements or auto_elements(s.model.n_modes), force=force, quiet=True)
    except ScenarioError as e:
        return str(e)
    except Exception:                                # noqa: BLE001 - as above
        return None
    return None


def _margins(res) -> dict:
    """Stability margins of the post-maneuver loop per plant (:func:`mjslew.analysis.margins.margin_metrics`).

    Only for the paper's compensator (the margins need its exact per-step maps); a failure is
    recorded in ``margins_error`` and never turns the row into an error.
    """
    ctl = res.scenario.controller
    if ctl is None or ctl.kind != "paper" or res.controller is None:
        return {}
    try:
        from mjslew.analysis.margins import margin_metrics
        return margin_metrics(res.scenario, chain=res.chain, controller=res.controller)
    except Exception as e:                        # noqa: BLE001 - margins are extra columns
        return {"margins_error": f"{type(e).__name__}: {e}"}


def run_point(task: dict) -> dict:
    """Fly one point and return its row (plus ``"_arrays"`` when trajectories are kept).

    Parameters
    ----------
    task : dict
        ``index`` (int), ``values`` (swept dotted key -> value), ``hash`` (scenario hash),
        ``scenario`` (:class:`~mjslew.scenario.Scenario`), ``plants`` (tuple of plant names),
        ``diagnostics`` (bool: spillover diagnostics on the truth plant), ``force`` (bool: lift the
        soft resource limits, ``mjslew sweep --force``), ``keep`` (bool: return
        the sampled tip and time arrays for an npz written by the client).

    Returns
    -------
    dict
        The row: ``point``, the swept values under their dotted keys, ``hash``, ``status``
        (one of :data:`STATUSES`), ``message``, ``failed_plant`` and ``t_fail`` [s] (diverged),
        ``condition`` (design_failed), the metrics of :func:`row_metrics`, the spillover
        diagnostics, ``wall_s`` [s], ``host`` (host:pid) and ``worker_peak_rss_MiB``.
    """
    from mjslew.errors import DesignConditionError, MjslewError, SimulationError
    from mjslew.run import run
    _limit_threads()
    t0 = time.perf_counter()
    row = {"point": task["index"], **task["values"], "hash": task["hash"], "status": "ok",
           "message": "", "failed_plant": None, "t_fail": None, "condition": None}
    plants = tuple(task["plants"])
    arrays = None
    try:
        res = run(task["scenario"], plants, quiet=True, failures="record", force=bool(task.get("force")),
                  keep_qpos=bool(task.get("diagnostics", True)) and "mujoco" in plants)
        row.update(row_metrics(res.summary, plants))
        from mjslew import maneuvers
        row["tf_s"] = float(maneuvers.from_scenario(res.scenario).tf)
        if res.failures:
            name, err = next(iter(res.failures.items()))
            row.update(status="diverged", failed_plant=name, t_fail=float(err.t), message=str(err))
        if task.get("diagnostics", True) and "mujoco" in plants:
            row.update(_diagnostics(res))
            row.update(_margins(res))
        if task.get("keep"):
            arrays = {}
            for name, tr in res.trajectories.items():
                arrays[f"{name}_t"], arrays[f"{name}_tip_m"] = tr.t, tr.tip
    except DesignConditionError as e:
        row.update(status="design_failed", condition=e.condition, message=str(e))
    except SimulationError as e:                     # a failure outside the plants' own loop
        row.update(status="diverged", t_fail=float(e.t), message=str(e))
    except MjslewError as e:
        row.update(status="error", message=str(e))
    except Exception as e:                            # noqa: BLE001 - a sweep row, never a crash
        row.update(status="error", message=f"{type(e).__name__}: {e}")
    row["wall_s"] = time.perf_counter() - t0
    row["host"] = f"{socket.gethostname()}:{os.getpid()}"
    row["worker_peak_rss_MiB"] = _peak_rss_mib()
    if arrays is not None:
        row["_arrays"] = arrays
    return row
