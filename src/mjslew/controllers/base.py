"""The Controller protocol, PlantContext and the registry of ``controller.kind`` (see :mod:`mjslew.controllers`)."""

from __future__ import annotations

import importlib
import importlib.util
import json
import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from mjslew.errors import MjslewError, Terminated, UserCodeError
from mjslew.plants.layout import InputLayout, MeasurementLayout
from mjslew.registry import Registry
from mjslew.scenario import ScenarioError

__all__ = ["Controller", "PlantContext", "register", "kinds", "resolve", "make", "ENTRY_POINT_GROUP",
           "Guarded", "noting_interrupts", "compiled_user_code"]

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
    """What a controller may know about the plants it will fly (identical for every plant).

    Attributes
    ----------
    scenario : mjslew.scenario.Scenario
        The scenario (``scenario.controller.params``: the controller's own settings).
    maneuver : mjslew.maneuvers.Maneuver
        The commanded slew: ``angle(t)`` theta_0 [rad], ``rate(t)`` Omega_0 [rad/s],
        ``accel(t)`` Omega_0' [rad/s^2], ``scalars(t)`` -> (Omega_0, Omega_0'), ``tf`` [s].
    dt : float
        The period [s] at which ``step`` is called: the physics step, or ``k dt`` under
        ``loop.sample_hz`` (sampled-data control).
    layout : MeasurementLayout
        Named slices of the measurement y (:mod:`mjslew.plants.layout`; SI units).
    inputs : InputLayout
        Named slots of the command u = [T1, T2, T3, T_e ...] [N, N, N m, N m].
    I_C : float
        Vehicle inertia about the mass centre [kg m^2] (the feedforward is I_C Omega_0').
    """
    scenario: Any
    maneuver: Any                       # mjslew.maneuvers.Maneuver
    dt: float                           # physics step [s]
    layout: MeasurementLayout
    inputs: InputLayout
    I_C: float                          # inertia about the mass centre [kg m^2]

    @cached_property
    def linear_plant(self):
        """The quasimodal LTV model of eqs. (3a)-(3c) the plants share (:class:`mjslew.plants.linear.LinearPlant`).

        Its state, inputs and outputs, in the paper's notation (mass-normalised modal
        coordinates; N = ``model.n_modes`` elastic modes, p beam actuators, m/2 sensor pairs):

        * ``x`` (6 + 2N,) = [v_t (2), v_t' (2), v3, v3', v_e (N), v_e' (N)] [kg^1/2 m, kg^1/2 m/s]:
          rigid translation v_t = (v1, v2), rigid rotation v3, elastic v_e;
        * ``A0, A1, A2, A3`` (n, n): the frozen-time dynamics
          A(t) = A0 + Omega_0(t) A1 + Omega_0(t)^2 A2 + Omega_0'(t) A3 - A0 holds the
          kinematics, Lambda_e (stiffness) and D_e (damping); A1 the rotating-frame
          (Coriolis) term -2 Omega_0 P of eq. (3a); A2 the centrifugal Omega_0^2 I of (3a) and
          Omega_0^2 K_22 of (3c) (stiffening minus softening, K_bar's elastic block); A3 the
          Euler term -Omega_0' P of (3a);
        * ``r`` (n,): the maneuver's load per unit Omega_0' (-Psi_e in v_e'', eq. 3c):
          x' = A(t) x + Bu u + Omega_0'(t) r;
        * ``Bu`` (n, 3 + p): the input matrix of u = [T1, T2, T3, T_e] [N, N, N m, N m] (e1 on
          v_t'', e2 on v3'' through T_r = T3 + sum T_e, E2, E3 and E_e* on v_e'');
        * ``Cy`` (6 + m, n): y = Cy x, the measurements in ``ctx.layout`` order, eq. (1)
          (e1, E2 in the mass-centre point; e2, E3 in the hub angle; e2, C_e at the sensors);
        * ``tip_row`` (n,): tip displacement [m] = tip_row @ x (sum w_j(L) v_j);
        * ``qm``: the :class:`mjslew.model.quasimodal.Quasimodal` (Lambda_e, D_e, K22, Psi_e,
          E_e_star, C_e, omega [rad/s], ...) the matrices are built from.

        ``propagate(t, x, u, dt)`` steps it (RK4, split at the switch times) and
        ``measure(x)`` gives y.  It is the *nominal* model: the ``[truth]`` scales perturb only
        the MuJoCo chain.
        """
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
        except (Exception, SystemExit, KeyboardInterrupt) as e:  # noqa: BLE001 - the user's code
            if isinstance(e, KeyboardInterrupt) and _SIGINT.is_set():
                raise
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
    """Build the scenario's controller and check that it has the protocol's methods.

    A controller that is not mjslew's own (a user file, module, entry point or a kind
    registered outside the package) is returned inside :class:`Guarded`, which turns its
    failures into one-line :class:`~mjslew.errors.UserCodeError` (exit code 5); so does a
    failing constructor (``method = "__init__"``).
    """
    factory = resolve(scenario.controller.kind)
    owner = getattr(factory, "__name__", type(factory).__name__)
    if _is_ours(factory):
        ctl = factory(scenario, ctx)
    else:
        ctl = _guarded_call(owner, "__init__", lambda: factory(scenario, ctx), "", None)
    for meth in ("reset", "step"):
        if not callable(getattr(ctl, meth, None)):
            raise ScenarioError(f"controller.kind = {scenario.controller.kind!r}: the controller has no "
                                f"{meth}() method (see mjslew.controllers.Controller)")
    if _is_ours(type(ctl)):
        return ctl
    return Guarded(ctl, ctx.inputs.size)


def _is_ours(obj) -> bool:
    """Whether a factory or class is defined inside the mjslew package (trusted, not wrapped)."""
    mod = getattr(obj, "__module__", "") or ""
    return mod == "mjslew" or mod.startswith("mjslew.")


# ------------------------------------------------------------------------------------------
# user code: every call checked, every failure one line naming class, method, plant and time
# ------------------------------------------------------------------------------------------

_SIGINT = threading.Event()       # set by noting_interrupts' handler: a real Ctrl-C, not user code


@contextmanager
def noting_interrupts():
    """While inside, a real SIGINT (Ctrl-C) is told apart from user code raising KeyboardInterrupt.

    The handler notes the signal, then raises KeyboardInterrupt as Python's default one does,
    so :class:`Guarded` lets a real interrupt through (exit 130) and reports a
    ``raise KeyboardInterrupt`` of the user's as that code's error (exit 5).  Only in the main
    thread with Python's default handler installed; elsewhere it does nothing.
    """
    _SIGINT.clear()
    prev = None
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        def _note(signum, frame):
            _SIGINT.set()
            raise KeyboardInterrupt
        prev = signal.signal(signal.SIGINT, _note)
    try:
        yield
    finally:
        if prev is not None:
            signal.signal(signal.SIGINT, prev)


def _guarded_call(owner: str, method: str, fn, plant: str, t):
    """``fn()``; any exception of the user's, ``SystemExit`` and a raised ``KeyboardInterrupt``
    included, becomes :class:`UserCodeError`.  mjslew's own errors and real signals pass."""
    try:
        return fn()
    except MjslewError:
        raise
    except KeyboardInterrupt as e:
        if _SIGINT.is_set():
            raise
        raise UserCodeError(owner, method, f"raised KeyboardInterrupt{_detail(e)}", plant=plant, t=t) from None
    except SystemExit as e:
        raise UserCodeError(owner, method, f"raised SystemExit({e.code!r})", plant=plant, t=t) from None
    except (GeneratorExit, Terminated):
        raise                                      # a SIGTERM of the run, not the user's code
    except BaseException as e:  # noqa: BLE001 - the user's code (a BaseException subclass too): one line
        raise UserCodeError(owner, method, f"raised {type(e).__name__}{_detail(e)}{_where(e)}",
                            plant=plant, t=t) from None


@contextmanager
def compiled_user_code(controller, method: str, *, plant: str = "", t=None):
    """Inside: a failure compiling or calling a user's compiled form (``compiled_step`` given
    to numba, ``compiled_mujoco``) becomes one :class:`UserCodeError` line (numba's multi-line
    typing report cut to its first line).  For a controller that is not :class:`Guarded`
    (mjslew's own) errors pass unchanged: they are mjslew's bugs, not the user's."""
    if not isinstance(controller, Guarded):
        yield
        return
    try:
        yield
    except MjslewError:
        raise
    except Exception as e:  # noqa: BLE001 - the user's compiled code: one line
        import re
        text = re.sub(r"\x1b\[[0-9;]*m", "", str(e))
        first = next((ln.strip() for ln in text.splitlines() if ln.strip()), "")
        raise UserCodeError(controller.owner, method, f"failed to compile or run ({type(e).__name__}: "
                            f"{first[:200]}){_where(e)}", plant=plant, t=t) from None


def _detail(e) -> str:
    text = str(e).strip().splitlines()
    return f": {text[0]}" if text else ""


def _where(e) -> str:
    """`` (file.py:line)``: the innermost frame of the traceback outside Python's and the
    installed packages' own files (the user's line that failed), or ``""``."""
    import os
    import sysconfig
    import mjslew
    lib = tuple(os.path.realpath(sysconfig.get_paths()[k]) + os.sep for k in ("stdlib", "purelib", "platlib"))
    lib += (os.path.dirname(os.path.realpath(mjslew.__file__)) + os.sep,)
    tb, hit = e.__traceback__, None
    while tb is not None:
        f = os.path.realpath(tb.tb_frame.f_code.co_filename)
        if not f.startswith(lib):
            hit = tb
        tb = tb.tb_next
    if hit is None:
        return ""
    return f" ({os.path.basename(hit.tb_frame.f_code.co_filename)}:{hit.tb_lineno})"


def _real_vector(a, what: str, n=None):
    """``a`` as a finite float vector (of length ``n`` when given), or the reason it is not."""
    if a is None:
        return None, f"{what} is None"
    try:
        arr = np.asarray(a)
    except Exception as e:  # noqa: BLE001 - ragged lists and the like
        return None, f"{what} is not an array ({type(e).__name__}: {_detail(e)[2:]})"
    if arr.dtype.kind == "c":
        return None, f"{what} is complex (dtype {arr.dtype}); the imaginary part would be dropped"
    if arr.dtype.kind not in "fiu":
        return None, f"{what} has dtype {arr.dtype} ({type(a).__name__}); expected real numbers"
    if n is not None and arr.shape != (n,):
        return None, f"{what} has shape {arr.shape}, expected ({n},)"
    if n is None and arr.ndim > 1:
        return None, f"{what} has shape {arr.shape}, expected a scalar or a vector"
    arr = arr.astype(float)                       # a copy: the caller may keep it
    if not np.isfinite(arr).all():
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        return None, f"{what} is not finite (element {int(bad[0])} = {arr.ravel()[bad[0]]!r})"
    return arr, None


class Guarded:
    """A user's controller seen through checks: every failure is one :class:`UserCodeError`.

    Each call of ``reset``, ``step``, ``estimates``, ``summary`` and ``compiled_params`` runs
    inside :func:`_guarded_call`; what comes back is checked before a plant uses it:

    * ``step(t, y)``: a real, finite vector of ``n_u`` = 3 + p numbers (not None, not complex,
      no other shape or dtype), returned as a new float array;
    * ``estimates()``: a dict; ``tip_est`` a finite real number [m], ``f_est`` a finite real
      vector of one length throughout (what the trajectory records);
    * ``summary()``: a dict that JSON can hold (summary.json);
    * ``compiled_params()``: a finite real vector.

    ``plant`` (set by the runner before each flight) and the time of the last ``step`` name
    where it failed.  Other attributes (``compiled_step``, ``compiled_mujoco``, ``design``...)
    are the wrapped controller's.
    """

    def __init__(self, inner, n_u: int):
        self.inner, self.n_u = inner, int(n_u)
        self.owner = type(inner).__name__
        self.plant = ""
        self.t = None
        self._n_f = None

    def _call(self, method: str, fn, *a):
        return _guarded_call(self.owner, method, lambda: fn(*a), self.plant, self.t)

    def _fail(self, method: str, what: str):
        raise UserCodeError(self.owner, method, what, plant=self.plant, t=self.t)

    def reset(self) -> None:
        """The wrapped ``reset()``; the clock of the error messages restarts."""
        self.t = None
        self._call("reset", self.inner.reset)

    def step(self, t: float, y: np.ndarray) -> np.ndarray:
        """The wrapped ``step(t, y)``, checked: (n_u,) finite floats [N, N, N m, N m ...]."""
        self.t = float(t)
        u, why = _real_vector(self._call("step", self.inner.step, t, y), "the command u", self.n_u)
        if why:
            self._fail("step", f"{why} (u: T1, T2, T3 and {self.n_u - 3} beam torques, ctx.inputs)")
        return u

    def __getattr__(self, name):
        if name == "inner":                      # not set yet (copy, pickle): no recursion
            raise AttributeError(name)
        attr = getattr(self.inner, name)          # AttributeError if the controller lacks it
        checks = {"estimates": self._estimates, "summary": self._summary,
                  "compiled_params": self._compiled_params}
        if name in checks and callable(attr):
            return lambda: checks[name](attr)
        return attr

    def _estimates(self, fn) -> dict:
        d = self._call("estimates", fn)
        if not isinstance(d, dict):
            self._fail("estimates", f"returned {type(d).__name__}, expected a dict (tip_est [m], f_est)")
        out = dict(d)
        if "tip_est" in d:
            v, why = _real_vector(d["tip_est"], "tip_est")
            if why or v.ndim != 0:
                self._fail("estimates", why or f"tip_est has shape {v.shape}, expected a number [m]")
            out["tip_est"] = float(v)
        if "f_est" in d:
            v, why = _real_vector(d["f_est"], "f_est")
            if why:
                self._fail("estimates", why)
            v = np.atleast_1d(v)
            if self._n_f is not None and v.shape != (self._n_f,):
                self._fail("estimates", f"f_est has shape {v.shape}, earlier ({self._n_f},)")
            self._n_f = v.shape[0]
            out["f_est"] = v
        return out

    def _summary(self, fn) -> dict:
        d = self._call("summary", fn)
        if not isinstance(d, dict):
            self._fail("summary", f"returned {type(d).__name__}, expected a dict (stored in summary.json)")
        from mjslew.io import to_jsonable
        try:
            json.dumps(to_jsonable(d), allow_nan=False)
        except (TypeError, ValueError) as e:
            self._fail("summary", f"returned what JSON cannot hold ({e})")
        return d

    def _compiled_params(self, fn):
        p, why = _real_vector(self._call("compiled_params", fn), "compiled_params()")
        if why:
            self._fail("compiled_params", why)
        return np.atleast_1d(p)
