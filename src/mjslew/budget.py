"""Resource estimates made before any heavy work: steps, samples, memory.

A run is refused with one line (:class:`ResourceError`, exit code 2) when its estimate
exceeds a limit, naming the scenario key that drives it and the ``--force`` override. The
estimate is cheap: it needs only the scenario and the compiled chain (which fixes dt).

Limits (per run):

* ``MAX_STEPS`` physics steps per plant: 5e7 is ~25 min of the 16-link MuJoCo chain at
  ~30 us a step; the paper slews take ~1e4.
* ``MAX_WALL_S`` of estimated wall time of the MuJoCo chain (its measured step cost) and of the
  FE plant (:func:`fe_step_s`, a fitted cost per step by element count): one hour.
* ``MAX_BYTES`` of estimated memory (trajectory arrays, per-step feedforward, the gain
  schedule): 4 GiB, a sixth of this project's 24 GiB machines.  ``--force`` lifts it up to
  ``FORCE_MEMORY_FRACTION`` of the machine's physical memory, never beyond.
* ``MAX_GRID_POINTS`` of the compensator's gain schedule (t_f / compensator.grid_dt):
  1e6, 200x the paper's 5e3.
* ``MAX_WALL_S`` also bounds the maneuver's own work, estimated before it is built
  (:func:`check_maneuver`): the time-optimal design's linear programs and refinement, and a
  shaped slew's impulse sums (a shaper on k modes has 2^k (ZV) or 3^k (ZVD, EI) impulses, and
  every evaluation of the command sums all of them).  Work estimated over
  ``ANNOUNCE_WALL_S`` is announced on stderr before it starts.
* ``MIN_STEPS_PER_HALF``: each half of the bang-bang (t_1 - t_0, t_f - t_1) spans at least
  10 physics steps, else the slew is not resolved (a t_f shorter than dt would run with
  the hub never rotating).  Not overridable: such a run has no meaning.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from mjslew.errors import ResourceError, ScenarioError

__all__ = ["ResourceError", "Estimate", "estimate_run", "check_run", "check_resolution",
           "measure_step_s", "check_wall", "check_wall_fe", "fe_step_s", "check_design", "MAX_WALL_S",
           "maneuver_design_s", "shaper_terms", "check_maneuver", "check_maneuver_steps",
           "MAX_STEPS", "MAX_BYTES", "MAX_GRID_POINTS", "MIN_STEPS_PER_HALF"]

MAX_STEPS = 50_000_000
MAX_BYTES = 4 * 2**30
DEVICES_NAMED = 64            # above this many sensors or actuators a memory refusal names them first
MAX_GRID_POINTS = 1_000_000
MIN_STEPS_PER_HALF = 10
FORCE_MEMORY_FRACTION = 0.8
MAX_WALL_S = 3600.0             # estimated MuJoCo wall time (measured step cost x steps)
ANNOUNCE_WALL_S = 30.0          # runs estimated longer than this say so before they start
# A flight's step costs more than the bare step measure_step_s times from rest: the
# recording, the compiled callback and a moving chain; measured 1.2-1.4x on 200- and 400-link
# chains (euler and implicitfast), so the estimate is scaled by the upper end
FLIGHT_STEP_FACTOR = 1.4
_REF_DURATION_S = 10.0          # a typical run's simulated time, for naming the driving key
_REF_DT_S = 1e-3                # a typical physics step




@dataclass(frozen=True)
class Estimate:
    """What a run will need, per plant unless said otherwise."""
    dt: float                   # physics step [s]
    duration: float             # simulated time t_f + post_s [s]
    steps: int                  # physics steps per plant
    samples: int                # recorded samples per plant
    grid_points: int            # gain-schedule points of the compensator (0 open loop)
    bytes: int                  # estimated peak memory of the whole run [B]


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return float("inf")


def _duration_key(s) -> tuple[str, float]:
    m = s.maneuver
    if m.post_s > m.duration:
        return "maneuver.post_s", m.post_s
    return ("maneuver.tf", m.tf) if m.tf > 0 else ("maneuver.c", m.c)


def _dt_key(s, dt: float, stiffest_hz: float | None) -> tuple[str, str]:
    if s.mujoco.timestep > 0:
        return "mujoco.timestep", f"{s.mujoco.timestep:g}"
    why = f" from the stiffest chain mode, {stiffest_hz:.3g} Hz" if stiffest_hz else ""
    return "mujoco.timestep", (f"0 (automatic: {dt:.3g} s{why}; set by beam.EI, beam.rho, "
                               f"mujoco.links, or give mujoco.timestep)")


def check_resolution(s, dt: float) -> None:
    """Refuse a maneuver whose halves span fewer than ``MIN_STEPS_PER_HALF`` steps of dt."""
    tf = s.maneuver.duration
    n_half = 0.5 * tf / dt
    if n_half < MIN_STEPS_PER_HALF:
        key, val = ("maneuver.tf", s.maneuver.tf) if s.maneuver.tf > 0 else ("maneuver.c", s.maneuver.c)
        raise ScenarioError(
            f"{key} = {val:g}: the slew lasts t_f = {tf:.3g} s, {n_half:.3g} physics steps of "
            f"dt = {dt:.3g} s per half; each half needs >= {MIN_STEPS_PER_HALF} steps "
            f"(lengthen the slew or lower mujoco.timestep)")


def estimate_run(s, dt: float, plants, *, n_dofs: int, n_sensor_data: int, n_controls: int,
                 keep_qpos: bool = False, output_dt: float = 0.005, slew_s: float | None = None) -> Estimate:
    """Steps, samples and memory of :func:`mjslew.run.run` before it starts.

    Memory per plant: the per-step feedforward (a float and ~4 temporaries of it), and per
    sample the sensor data, controls, joint positions and the Trajectory's fields, ~3 copies
    each (recording buffer, trajectory, summary slices).  The gain schedule stores per point
    the Riccati solutions and the stacked gains, ~4 copies (solver output, stacks, views
    made contiguous).  ``slew_s`` [s] is the maneuver's own duration when it is not the
    bang-bang's (shaped, time-optimal and smooth slews last longer).
    """
    duration = (s.maneuver.duration if slew_s is None else slew_s) + s.maneuver.post_s
    steps = int(math.ceil(duration / dt))
    decim = max(1, int(round(output_dt / dt)))
    samples = steps // decim + 1
    n_sen = len(s.sensors.positions)
    per_sample = 8 * 3 * (n_sensor_data + n_controls + (n_dofs if keep_qpos else 0) + 16 + 2 * n_sen)
    per_step = 8 * 5
    nbytes = len(plants) * (steps * per_step + samples * per_sample)
    grid = 0
    if s.controller is not None and s.controller.kind == "paper":   # only the paper's design has a schedule
        c = s.compensator
        grid = int(math.ceil(s.maneuver.duration / c.grid_dt)) + 2
        n_c = 2 * c.n_controlled
        n_e = n_c + 2 * c.n_observed + len(c.disturbance_modes)
        p, m = len(s.actuators.positions), 2 * n_sen
        per_point = 8 * 4 * (n_c * n_c + 2 * n_e * n_e + p * n_c + n_e * m + 16 + 8)
        nbytes += grid * per_point
    return Estimate(dt=dt, duration=duration, steps=steps, samples=samples, grid_points=grid,
                    bytes=int(nbytes))


def check_design(s, *, force: bool = False) -> int:
    """Refuse a compensator design whose gain schedule exceeds ``MAX_GRID_POINTS``; returns the count."""
    n = int(math.ceil(s.maneuver.duration / s.compensator.grid_dt)) + 2
    if n > MAX_GRID_POINTS and not force:
        raise ResourceError(
            f"compensator.grid_dt = {s.compensator.grid_dt:g}: the gain schedule would have "
            f"{n:.3g} points over t_f = {s.maneuver.duration:.3g} s (limit "
            f"{MAX_GRID_POINTS:.0e}; raise grid_dt or pass --force)")
    return n


def check_run(s, est: Estimate, *, force: bool = False, stiffest_hz: float | None = None) -> None:
    """Raise :class:`ResourceError` when ``est`` exceeds a limit (``force`` lifts the soft ones)."""
    check_resolution(s, est.dt)
    if s.controller is not None and s.controller.kind == "paper":
        check_design(s, force=force)
    if est.steps > MAX_STEPS and not force:
        dkey, dval = _duration_key(s)
        tkey, tval = _dt_key(s, est.dt, stiffest_hz)
        by_time = math.log(est.duration / _REF_DURATION_S)
        by_dt = math.log(_REF_DT_S / est.dt)
        head = f"{dkey} = {dval:g}" if by_time >= by_dt else f"{tkey} = {tval}"
        raise ResourceError(
            f"{head}: the run needs {est.steps:.3g} physics steps per plant "
            f"({est.duration:.4g} s simulated at dt = {est.dt:.3g} s; limit {MAX_STEPS:.0e}); "
            f"shorten it, or pass --force to run anyway")
    limit = MAX_BYTES if not force else FORCE_MEMORY_FRACTION * _physical_memory()
    if est.bytes > limit:
        dkey, dval = _duration_key(s)
        head = f"{dkey} = {dval:g}"
        if s.controller is not None and est.grid_points * 1.0 > est.steps:
            head = f"compensator.grid_dt = {s.compensator.grid_dt:g}"
        n_sen, n_act = len(s.sensors.positions), len(s.actuators.positions)
        if max(n_sen, n_act) > DEVICES_NAMED:         # wide samples: the device count is the cause
            head = (f"sensors.positions ({n_sen} entries)" if n_sen >= n_act
                    else f"actuators.positions ({n_act} entries)") + f" with {head}"
        what = "of this machine's memory" if force else "limit"
        raise ResourceError(
            f"{head}: the run would need about {est.bytes / 2**30:.3g} GiB of memory "
            f"({est.steps:.3g} steps, {est.samples:.3g} samples per plant; {limit / 2**30:.3g} GiB "
            f"{what})" + ("" if force else "; pass --force to raise the limit"))


def measure_step_s(model, n: int = 30, *, chain=None) -> float:
    """Wall time of one bare ``mj_step`` [s], median of ``n`` steps from rest.

    ``chain`` (a :class:`mjslew.model.mjcf.Chain`): time what the drivers step, its
    ``sim_model`` with its physics completed (:func:`mjslew.plants.mujoco.physics`: the
    compiled passive damping under Euler) - ``model`` is then ignored.  The complete model
    (its damping as dense tendons) costs up to ~7x more per step on a 200-link chain.
    The control callback is detached while measuring (it is process-global).  The closed
    loop costs more per step than this (the compensator), so the estimate is a lower bound.
    """
    import contextlib
    import time

    import mujoco
    if chain is not None:
        from mjslew.plants.mujoco import physics
        model = chain.sim_model
    d = mujoco.MjData(model)
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        with physics(chain, d) if chain is not None else contextlib.nullcontext():
            ts = []
            for _ in range(n):
                t0 = time.perf_counter()
                mujoco.mj_step(model, d)
                ts.append(time.perf_counter() - t0)
    finally:
        mujoco.set_mjcb_control(prev)
    ts.sort()
    return ts[len(ts) // 2]


# The FE plant (mjslew.plants.fe) steps Exudyn once per physics step with a Python pre-step
# hook; its cost per step, measured on this project's 2-core machines under load (16
# elements: ~2 ms, 64: ~16 ms; the dense Newton matrix grows with the element count):
FE_STEP_BASE_S = 0.8e-3         # [s] per step: the Python hook and the solver's fixed part
FE_STEP_AT_16_S = 1.2e-3        # [s] per step added at 16 elements, scaling as (elements / 16)^2


def fe_step_s(elements: int) -> float:
    """Estimated wall time of one FE plant step [s] at ``elements`` ANCF elements."""
    return FE_STEP_BASE_S + FE_STEP_AT_16_S * (elements / 16.0) ** 2


def check_wall_fe(s, est: Estimate, elements: int, *, force: bool = False, quiet: bool = True) -> float:
    """Refuse an FE run estimated over ``MAX_WALL_S`` (``force`` lifts it); announce long ones.

    ``elements`` is the resolved element count (``fe.elements``, or the automatic rule).
    Returns the estimate [s].
    """
    step_s = fe_step_s(elements)
    return _wall_limit(
        s, est, step_s, force=force, quiet=quiet, label="fe", step_text=f"~{1e3 * step_s:.3g} ms",
        refusal=lambda dkey, dval, wall, step_text: (
            f"fe.elements = {s.fe.elements} ({elements} elements), {dkey} = {dval:g}: the FE run would take "
            f"about {wall} ({est.steps:.3g} steps at {step_text} each; limit {{limit}}); shorten it, lower "
            "fe.elements, or pass --force to run anyway"))


def _wall_limit(s, est: Estimate, step_s: float, *, force, quiet, label, step_text, refusal) -> float:
    """Estimated wall = steps x step_s [s]: refused over ``MAX_WALL_S`` unless ``force`` (the
    message from ``refusal(duration key, value, wall, step text)`` with ``{limit}`` filled
    in), announced on stderr over ``ANNOUNCE_WALL_S`` unless ``quiet``."""
    import sys

    from mjslew.progress import format_s
    wall = est.steps * step_s
    if wall > MAX_WALL_S and not force:
        dkey, dval = _duration_key(s)
        raise ResourceError(refusal(dkey, dval, format_s(wall), step_text).replace("{limit}", format_s(MAX_WALL_S)))
    if wall > ANNOUNCE_WALL_S and not quiet:
        sys.stderr.write(f"{label}: {est.steps:.3g} steps of dt = {est.dt:.3g} s at {step_text} "
                         f"each: about {format_s(wall)}\n")
    return wall


def check_wall(s, est: Estimate, step_s: float, *, force: bool = False, quiet: bool = True) -> float:
    """Refuse a MuJoCo run estimated over ``MAX_WALL_S`` (``force`` lifts it); announce long ones.

    The limit depends on this machine's speed by nature (it is a measured step cost, scaled by
    :data:`FLIGHT_STEP_FACTOR`); the machine-independent limits are in :func:`check_run`.
    Returns the estimate [s].
    """
    step_s = FLIGHT_STEP_FACTOR * step_s
    return _wall_limit(
        s, est, step_s, force=force, quiet=quiet, label="mujoco", step_text=f"{1e6 * step_s:.3g} us",
        refusal=lambda dkey, dval, wall, step_text: (
            f"mujoco.links = {s.mujoco.links} ({s.mujoco.rule} rule, dt = {est.dt:.3g} s), {dkey} = {dval:g}: "
            f"the MuJoCo run would take about {wall} here ({est.steps:.3g} steps at {step_text} each; "
            "limit {limit}); shorten it, or pass --force to run anyway"))


# ------------------------------------------------------------------------------------------
# the maneuver's own work: the time-optimal design, a shaped slew's impulse sums
# ------------------------------------------------------------------------------------------

# The time-optimal design (mjslew.maneuvers.timeoptimal) bisects the slew time with a linear
# program over n_cells piecewise-constant cells and one row per condition (1 + 2 m, robust
# 1 + 4 m for m modes), then refines the switch times.  Its wall time, measured on this
# project's 2-core machines (paper spacecraft, modes 1..m, one thread):
#   plain  m = 4, 5, 6, 7: 1.6, 2.9, 4.1, 6.8 s;  robust m = 4, 5, 6: 2.2, 4.8, 13.3 s,
# fits TO_DESIGN_S_AT_1E5 * (W / 1e5)^TO_DESIGN_EXPONENT in W = n_cells x rows within a factor
# ~2 (the refinement grows faster than the programs with the switch count, hence > 1).
TO_DESIGN_S_AT_1E5 = 6.0        # [s] at W = 1e5 cell-rows
TO_DESIGN_EXPONENT = 1.4
# A shaped slew's command is a Python sum over its impulses: per impulse and evaluated time
# ~SHAPED_TERM_ELEMENT_S inside numpy arrays, ~SHAPED_TERM_CALL_S per scalar call (the NumPy
# reference linear plant, the FE plant and the Python paths call it several times a step).
SHAPED_TERM_ELEMENT_S = 5e-9    # [s] per impulse per array element (measured 3-5 ns)
SHAPED_TERM_CALL_S = 1.5e-6     # [s] per impulse per scalars(t) call (measured ~1.2 us)
ANNOUNCE_MANEUVER_S = 5.0       # a maneuver's work estimated longer than this says so


def shaper_terms(s) -> int:
    """Impulses of a shaped slew (``maneuver.kind`` zv, zvd, ei) on ``maneuver.shaper_modes``; 1 otherwise."""
    m = s.maneuver
    per = {"zv": 2, "zvd": 3, "ei": 3}.get(m.kind)
    return per ** len(tuple(m.shaper_modes)) if per else 1


def maneuver_design_s(s) -> float:
    """Estimated wall time [s] of the time-optimal design of ``s`` (0 for other maneuvers).

    From the cell and condition counts of :mod:`mjslew.maneuvers.timeoptimal` (its
    ``_CELLS_PER_PERIOD``, ``_MIN_CELLS``, ``_MAX_CELLS``) at the rigid slew time plus half a
    mode-1 period, and the fit ``TO_DESIGN_S_AT_1E5 (W / 1e5)^TO_DESIGN_EXPONENT``.
    """
    m = s.maneuver
    if m.kind not in ("time-optimal", "time-optimal-robust"):
        return 0.0
    from mjslew.maneuvers import timeoptimal as to
    from mjslew.model import beam
    modes = tuple(m.shaper_modes)
    ms = beam.modes(beam.HubBeam.from_scenario(s), max(modes), s.model.n_elements)
    w = [float(ms.omega[k - 1]) for k in modes]
    T = 2.0 * math.sqrt(abs(m.theta_f) / float(m.accel)) + math.pi / min(w)
    cells = min(to._MAX_CELLS, max(to._MIN_CELLS, to._CELLS_PER_PERIOD * T * max(w) / (2 * math.pi)))
    rows = 1 + (4 if m.kind == "time-optimal-robust" else 2) * len(modes)
    return TO_DESIGN_S_AT_1E5 * (cells * rows / 1e5) ** TO_DESIGN_EXPONENT


def _modes_text(s) -> str:
    modes = list(s.maneuver.shaper_modes)
    return f"{modes[0]}-{modes[-1]}" if modes == list(range(modes[0], modes[-1] + 1)) and len(modes) > 2 \
        else ", ".join(str(k) for k in modes)


def _maneuver_limit(s, what: str, wall: float, *, force: bool, quiet: bool, fix: str) -> None:
    import sys

    from mjslew.progress import format_s
    if wall > MAX_WALL_S and not force:
        raise ResourceError(f"maneuver.shaper_modes = {list(s.maneuver.shaper_modes)} "
                            f"(maneuver.kind = {s.maneuver.kind!r}): {what} would take about {format_s(wall)} "
                            f"(limit {format_s(MAX_WALL_S)}); {fix}, or pass --force to run anyway")
    if wall > ANNOUNCE_MANEUVER_S and not quiet:
        sys.stderr.write(f"maneuver: {what}: about {format_s(wall)} (estimated)\n")


def check_maneuver(s, *, force: bool = False, quiet: bool = True) -> float:
    """Estimate the maneuver's own work before it is built: refuse it over ``MAX_WALL_S``
    (``force`` lifts it), announce it on stderr over ``ANNOUNCE_MANEUVER_S`` unless ``quiet``.

    The time-optimal design (:func:`maneuver_design_s`) and, for a shaped slew, the
    piecewise-constant table of its command (every impulse at every segment's sample points:
    ~15 n^2 term evaluations for n impulses).  Returns the estimate [s].
    """
    m = s.maneuver
    if m.kind in ("time-optimal", "time-optimal-robust"):
        wall = maneuver_design_s(s)
        _maneuver_limit(s, f"the {m.kind} design on modes {_modes_text(s)}", wall, force=force, quiet=quiet,
                        fix="design on fewer modes")
        return wall
    n = shaper_terms(s)
    if n > 1:
        wall = SHAPED_TERM_ELEMENT_S * n * 15.0 * (3 * n + 2) * 2
        _maneuver_limit(s, f"the {m.kind.upper()} shaper on modes {_modes_text(s)} ({n} impulses): its "
                        "command table", wall, force=force, quiet=quiet, fix="shape fewer modes")
        return wall
    return 0.0


def check_maneuver_steps(s, man, est: Estimate, plants, *, python_linear: bool = True, force: bool = False,
                         quiet: bool = True) -> float:
    """The shaped command evaluated at every step of a Python-path flight: its estimated cost [s].

    The NumPy reference linear plant (a closed loop without a compiled form, or through the
    ``[loop]`` wrapper; ``python_linear``) calls ``scalars(t)`` 3 times a step, the FE plant
    once or more; each call sums every impulse.  Refused over ``MAX_WALL_S`` (``force`` lifts it), announced over
    ``ANNOUNCE_MANEUVER_S``.
    """
    n = len(getattr(man, "amplitudes", ()))
    if n <= 1:
        return 0.0
    calls = 3.0 * ("linear" in plants and python_linear) + 2.0 * ("fe" in plants)
    wall = est.steps * calls * n * SHAPED_TERM_CALL_S
    _maneuver_limit(s, f"the {s.maneuver.kind.upper()} command ({n} impulses) at each of {est.steps:.3g} steps "
                    "of the Python-path plants", wall, force=force, quiet=quiet, fix="shape fewer modes")
    return wall
