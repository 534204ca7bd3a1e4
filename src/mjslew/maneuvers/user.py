"""Your own slew: ``maneuver.kind = "FILE.py:Name"``, ``"module:Name"`` or an entry point.

The kind names a class (or any callable with a ``from_scenario``) found

* in a Python file of yours, ``"path/to/my_slew.py:MySlew"`` (a relative path in a scenario file
  is resolved against that file's directory when the scenario is loaded; by ``--set``, against
  the working directory);
* in an installed module, ``"package.module:MySlew"``;
* under a name published in the entry-point group ``mjslew.maneuvers``
  (``[project.entry-points."mjslew.maneuvers"] my-slew = "package.module:MySlew"``).

It is built by ``Name.from_scenario(s)`` (``s.maneuver.params`` is a free table for its own
settings; ``s.maneuver.angle_deg``, ``.c`` / ``.tf`` are there too) and must have the
:class:`mjslew.maneuvers.Maneuver` protocol::

    class MySlew:
        piecewise_constant_accel = True          # optional: Omega0' constant between switch_times
        @classmethod
        def from_scenario(cls, s): ...
        theta_f: float; t0: float                # [rad], [s]
        tf: float; duration: float               # [s]
        switch_times: tuple                      # [s], ascending, t0 first and tf last
        def angle(self, t): ...                  # theta0(t) [rad], t an array
        def rate(self, t): ...                   # Omega0(t) [rad/s]
        def accel(self, t): ...                  # Omega0'(t) [rad/s^2], right-continuous
        def scalars(self, t): ...                # (Omega0, Omega0') at one float t

:func:`build` checks it once, before any work, on a grid of :data:`SAMPLES` points plus every
switch time: finite numbers of the right shape; 0 <= t0 < tf and duration = tf - t0;
switch times strictly ascending from t0 to tf; rest to rest (Omega0 = 0 at t0 and just before
tf to :data:`REST_RTOL` of its peak, zero outside [t0, tf); theta0 = 0 at t0 and theta_f from
tf on, to :data:`ANGLE_RTOL`); ``rate`` the integral of ``accel`` and ``angle`` of ``rate``
(midpoint rule on the grid, to :data:`INTEGRAL_RTOL`: this also catches a jump of Omega0' that is
not a switch time, which the linear plant needs to stay switch-exact); ``scalars`` equal to
``rate``/``accel`` (at the switch times too); and, if it says ``piecewise_constant_accel``, that
it is (:func:`mjslew.plants.linear.accel_table`).  The plants then fly a :class:`Checked` copy:
the checked numbers frozen, every call guarded so that an exception or an unusable return value
is one line naming the class, the method and the time (:class:`mjslew.errors.UserCodeError`,
exit code 5).
"""

from __future__ import annotations

import math

import numpy as np

from mjslew.errors import ScenarioError, UserCodeError
from mjslew.maneuvers.base import ENTRY_POINT_GROUP

__all__ = ["build", "resolve", "check", "is_user_kind", "Checked", "SAMPLES", "REST_RTOL", "ANGLE_RTOL",
           "INTEGRAL_RTOL"]

SAMPLES = 20001          # grid points over [t0, tf] (plus the switch times) of the check
# Rest at the ends: |Omega0| <= REST_RTOL x max |Omega0| at t0 and at tf - 1e-7 (tf - t0) (a
# bang-bang has 2e-7 there; a slew that does not stop has a percent or more).
REST_RTOL = 1e-6
ANGLE_RTOL = 1e-6        # theta0(t0) = 0 and theta0(tf) = theta_f, relative to |theta_f|
# rate vs the midpoint integral of accel (and angle vs rate), relative to the peak: exact for a
# piecewise-constant Omega0' whose jumps are switch times; a smooth one is off by ~(pi h / T)^2
# ~ 1e-7 at this grid; a jump missing from switch_times by ~(jump / c) / SAMPLES ~ 5e-5.
INTEGRAL_RTOL = 1e-5
SCALARS_RTOL = 1e-9      # scalars(t) vs (rate(t), accel(t)), relative to the peaks (round-off)

from mjslew.errors import Terminated as _Terminated  # noqa: E402
_PASS = (GeneratorExit, _Terminated)


def is_user_kind(kind: str) -> bool:
    """True for a ``FILE.py:Name`` / ``module:Name`` form or a published entry-point name."""
    from mjslew.registry import entry_points
    return ":" in kind or kind in entry_points(ENTRY_POINT_GROUP)


def resolve(kind: str):
    """The object ``maneuver.kind`` names (not yet built or checked)."""
    from mjslew.registry import entry_points, load_attr
    if ":" in kind:
        return load_attr(kind, "maneuver.kind")
    eps = entry_points(ENTRY_POINT_GROUP)
    if kind in eps:
        try:
            return eps[kind].load()
        except BaseException as e:  # noqa: BLE001 (GeneratorExit aside: none here) - the user's package
            if isinstance(e, _PASS):                # a SIGTERM of the run, not the user's code
                raise
            raise UserCodeError(kind, "import", f"entry point {eps[kind].value!r}: "
                                                f"{type(e).__name__}: {_one_line(e)}") from None
    raise ScenarioError(f"maneuver.kind = {kind!r}: not a built-in maneuver, a FILE.py:Name, a module:Name "
                        f"or an entry point of {ENTRY_POINT_GROUP}")


def _one_line(e: BaseException) -> str:
    """An exception's message on one line (the user's messages may span several)."""
    return " ".join(str(e).split()) or "(no message)"


def _owner(obj) -> str:
    return getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None) or type(obj).__name__


def build(s) -> "Checked":
    """The user's maneuver of scenario ``s``, built and checked (:func:`check`).

    Raises
    ------
    ScenarioError
        The kind names nothing (no such file, module or name).
    UserCodeError
        Importing or building it raised, or it fails a check: one line naming the class and what.
    """
    obj = resolve(s.maneuver.kind)
    owner = _owner(obj)
    maker = getattr(obj, "from_scenario", None)
    if not callable(maker):
        raise UserCodeError(owner, "from_scenario", "missing: a maneuver class needs a classmethod "
                                                     "from_scenario(s) returning the maneuver")
    try:
        man = maker(s)
    except BaseException as e:  # noqa: BLE001 (GeneratorExit aside: none here) - the user's code
        if isinstance(e, _PASS):                # a SIGTERM of the run, not the user's code
            raise
        raise UserCodeError(owner, "from_scenario", f"{type(e).__name__}: {_one_line(e)}") from None
    if man is None:
        raise UserCodeError(owner, "from_scenario", "returned None, expected the maneuver")
    return check(man, owner=_owner(type(man)), kind=s.maneuver.kind)


def _call(owner, method, fn, *args, t=None):
    try:
        return fn(*args)
    except BaseException as e:  # noqa: BLE001 (GeneratorExit aside: none here) - the user's code
        if isinstance(e, _PASS):                # a SIGTERM of the run, not the user's code
            raise
        raise UserCodeError(owner, method, f"{type(e).__name__}: {_one_line(e)}", t=t) from None


def _number(owner, name, v) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise UserCodeError(owner, name, f"= {v!r}: must be a real number")
    v = float(v)
    if not math.isfinite(v):
        raise UserCodeError(owner, name, f"= {v!r}: must be finite")
    return v


def _attr(owner, man, name):
    try:
        return getattr(man, name)
    except AttributeError:
        raise UserCodeError(owner, name, "missing (see mjslew.maneuvers.Maneuver)") from None
    except BaseException as e:  # noqa: BLE001 (GeneratorExit aside: none here) - a property of the user's
        if isinstance(e, _PASS):                # a SIGTERM of the run, not the user's code
            raise
        raise UserCodeError(owner, name, f"{type(e).__name__}: {_one_line(e)}") from None


def _array(owner, method, fn, t: np.ndarray) -> np.ndarray:
    out = _call(owner, method, fn, t)
    try:
        a = np.asarray(out)
    except Exception as e:  # noqa: BLE001 - whatever the user returned
        raise UserCodeError(owner, method, f"returned {type(out).__name__} ({e})") from None
    if a.shape != t.shape:
        raise UserCodeError(owner, method, f"returned shape {a.shape} for {t.shape} times (t is an array; "
                                           "the methods must broadcast over it)")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)) \
            or np.issubdtype(a.dtype, np.bool_):
        raise UserCodeError(owner, method, f"returned dtype {a.dtype}, expected real numbers")
    a = a.astype(float)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise UserCodeError(owner, method, f"returned {float(a[bad[0]])!r}", t=float(t[bad[0]]))
    return a


def _pair(owner, out, t):
    try:
        w, a = out
        return _number(owner, "scalars", w), _number(owner, "scalars", a)
    except UserCodeError as e:
        raise UserCodeError(owner, "scalars", e.what, t=t) from None
    except (TypeError, ValueError):
        raise UserCodeError(owner, "scalars", f"returned {out!r}, expected (Omega0, Omega0')", t=t) from None


def check(man, *, owner: str, kind: str = "") -> "Checked":
    """Check a maneuver against the protocol and the rest-to-rest conditions (module docstring).

    Returns
    -------
    Checked
        The maneuver with its checked numbers frozen and its calls guarded.

    Raises
    ------
    UserCodeError
        One line naming ``owner`` and what failed.
    """
    for meth in ("angle", "rate", "accel", "scalars"):
        if not callable(_attr(owner, man, meth)):
            raise UserCodeError(owner, meth, "is not callable (see mjslew.maneuvers.Maneuver)")
    theta_f = _number(owner, "theta_f", _attr(owner, man, "theta_f"))
    t0 = _number(owner, "t0", _attr(owner, man, "t0"))
    tf = _number(owner, "tf", _attr(owner, man, "tf"))
    duration = _number(owner, "duration", _attr(owner, man, "duration"))
    if theta_f == 0 or abs(math.degrees(theta_f)) > 3600:
        raise UserCodeError(owner, "theta_f", f"= {theta_f!r} rad: must be nonzero, |theta_f| <= 3600 deg")
    if t0 < 0:
        raise UserCodeError(owner, "t0", f"= {t0!r} s: must be >= 0 (the run starts at 0)")
    if not tf > t0:
        raise UserCodeError(owner, "tf", f"= {tf!r} s: must be after t0 = {t0!r} s")
    eps = 1e-9 * max(1.0, tf)
    if abs(duration - (tf - t0)) > eps:
        raise UserCodeError(owner, "duration", f"= {duration!r} s: must be tf - t0 = {tf - t0!r} s")
    raw = _attr(owner, man, "switch_times")
    try:
        sw = tuple(_number(owner, "switch_times", v) for v in raw)
    except TypeError:
        raise UserCodeError(owner, "switch_times", f"= {raw!r}: must be a sequence of times [s]") from None
    if len(sw) < 2 or any(not b > a for a, b in zip(sw, sw[1:])):
        raise UserCodeError(owner, "switch_times", f"= {list(sw)[:8]!r}: must be strictly ascending, t0 and tf "
                                                   "included")
    if abs(sw[0] - t0) > eps or abs(sw[-1] - tf) > eps:
        raise UserCodeError(owner, "switch_times", f"run from {sw[0]!r} to {sw[-1]!r} s: must start at t0 = "
                                                   f"{t0!r} and end at tf = {tf!r} s")
    T = tf - t0
    grid = np.unique(np.concatenate([np.linspace(t0, tf, SAMPLES), np.asarray(sw)]))
    outside = np.array([t0 - 0.5 * T - 1.0, t0 - 1e-9 * T, tf, tf + 1e-9 * T, tf + 0.5 * T + 1.0])
    mids = 0.5 * (grid[1:] + grid[:-1])
    acc = _array(owner, "accel", man.accel, grid)
    rate = _array(owner, "rate", man.rate, grid)
    ang = _array(owner, "angle", man.angle, grid)
    acc_m = _array(owner, "accel", man.accel, mids)
    rate_m = _array(owner, "rate", man.rate, mids)
    peak_w = float(np.max(np.abs(rate)))
    peak_a = float(np.max(np.abs(acc)))
    if not peak_w > 0:
        raise UserCodeError(owner, "rate", "is zero over the whole slew")
    # rest to rest
    w_end = float(_array(owner, "rate", man.rate, np.array([tf - 1e-7 * T]))[0])
    for where, w in (("t0", rate[0]), ("just before tf", w_end)):
        if abs(w) > REST_RTOL * peak_w:
            raise UserCodeError(owner, "rate", f"= {w:.6g} rad/s at {where}: not at rest (|Omega0| must be <= "
                                               f"{REST_RTOL:g} x its peak {peak_w:.6g} rad/s)")
    for name, fn in (("rate", man.rate), ("accel", man.accel)):
        v = _array(owner, name, fn, outside)
        if np.any(v != 0.0):
            k = int(np.flatnonzero(v != 0.0)[0])
            raise UserCodeError(owner, name, f"= {v[k]:.6g} outside the slew: must be 0 before t0 and from tf on",
                                t=float(outside[k]))
    th_out = _array(owner, "angle", man.angle, outside)
    want = np.where(outside < t0, 0.0, theta_f)
    k = np.flatnonzero(np.abs(th_out - want) > ANGLE_RTOL * abs(theta_f))
    if k.size:
        raise UserCodeError(owner, "angle", f"= {th_out[k[0]]:.9g} rad outside the slew: must be 0 before t0 "
                                            f"and theta_f = {theta_f:.9g} from tf on", t=float(outside[k[0]]))
    if abs(ang[0]) > ANGLE_RTOL * abs(theta_f):
        raise UserCodeError(owner, "angle", f"= {ang[0]:.9g} rad at t0: must start at 0", t=t0)
    if abs(ang[-1] - theta_f) > ANGLE_RTOL * abs(theta_f):
        raise UserCodeError(owner, "angle", f"= {ang[-1]:.9g} rad at tf: does not reach theta_f = {theta_f:.9g} "
                                            f"rad (to {ANGLE_RTOL:g})", t=tf)
    # rate = int accel, angle = int rate (midpoint rule on the grid)
    h = np.diff(grid)
    for name, f, F, scale in (("rate", acc_m, rate, peak_w), ("angle", rate_m, ang, abs(theta_f))):
        integral = F[0] + np.concatenate([[0.0], np.cumsum(f * h)])
        err = np.abs(integral - F)
        k = int(np.argmax(err))
        if err[k] > INTEGRAL_RTOL * scale:
            of = "accel" if name == "rate" else "rate"
            raise UserCodeError(owner, name, f"is not the integral of {of}: off by {err[k]:.3g} "
                                             f"({err[k] / scale:.2g} of its peak; is every jump of Omega0' in "
                                             "switch_times?)", t=float(grid[k]))
    # scalars agrees with rate/accel (right-continuous at the switch times)
    probe = np.unique(np.concatenate([np.asarray(sw), mids[:: max(1, len(mids) // 200)]]))
    probe = probe[probe < tf]
    w_p = _array(owner, "rate", man.rate, probe)
    a_p = _array(owner, "accel", man.accel, probe)
    for i, t in enumerate(probe):
        w, a = _pair(owner, _call(owner, "scalars", man.scalars, float(t), t=float(t)), float(t))
        if abs(w - w_p[i]) > SCALARS_RTOL * peak_w or abs(a - a_p[i]) > SCALARS_RTOL * max(peak_a, 1e-300):
            raise UserCodeError(owner, "scalars", f"= ({w:.9g}, {a:.9g}), but rate, accel = ({w_p[i]:.9g}, "
                                                  f"{a_p[i]:.9g})", t=float(t))
    pwc = bool(getattr(man, "piecewise_constant_accel", False))
    out = Checked(man, owner=owner, kind=kind, theta_f=theta_f, t0=t0, tf=tf, switch_times=sw,
                  piecewise_constant_accel=pwc)
    if pwc:
        from mjslew.plants.linear import accel_table
        _, reason = accel_table(out)
        if reason:
            raise UserCodeError(owner, "piecewise_constant_accel", f"is True, but {reason}")
    return out


class Checked:
    """A checked user maneuver: its numbers frozen at the checked values, its calls guarded.

    ``angle`` / ``rate`` / ``accel`` / ``scalars`` call the user's; an exception or a return
    value that is not real numbers of the right shape becomes a one-line
    :class:`~mjslew.errors.UserCodeError` naming the class, the method and the time.  Other
    attributes are the user's object's.
    """

    def __init__(self, man, *, owner, kind, theta_f, t0, tf, switch_times, piecewise_constant_accel):
        self.inner, self.owner, self.kind = man, owner, kind
        self.theta_f, self.t0, self.tf = theta_f, t0, tf
        self.switch_times = switch_times
        self.piecewise_constant_accel = piecewise_constant_accel

    @property
    def duration(self) -> float:
        """tf - t0 [s]."""
        return self.tf - self.t0

    def _vec(self, method, t):
        fn = getattr(self.inner, method)
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim == 0:
            w = _call(self.owner, method, fn, t, t=float(t_arr))
            try:
                return np.asarray(_number(self.owner, method, np.asarray(w).item()))
            except (ValueError, AttributeError):
                raise UserCodeError(self.owner, method, f"returned {w!r} for one time, expected a number",
                                    t=float(t_arr)) from None
            except UserCodeError as e:
                raise UserCodeError(self.owner, method, e.what, t=float(t_arr)) from None
        return _array(self.owner, method, fn, t_arr)

    def angle(self, t):
        """theta0(t) [rad]."""
        return self._vec("angle", t)

    def rate(self, t):
        """Omega0(t) [rad/s]."""
        return self._vec("rate", t)

    def accel(self, t):
        """Omega0'(t) [rad/s^2]."""
        return self._vec("accel", t)

    def scalars(self, t: float):
        """(Omega0, Omega0') at one time, as plain floats."""
        return _pair(self.owner, _call(self.owner, "scalars", self.inner.scalars, t, t=t), t)

    def __getattr__(self, name):
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def __repr__(self) -> str:
        return f"Checked({self.inner!r})"
