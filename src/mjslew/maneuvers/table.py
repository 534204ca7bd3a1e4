"""A slew from a table of hub acceleration (``maneuver.kind = "table"``).

``maneuver.file`` is a CSV file (relative paths: from the scenario file's directory) with a
header row naming the columns ``t`` [s] and ``accel`` [rad/s^2] (either order), then one row per
breakpoint t_0 < t_1 < ... < t_n (``#`` comment lines and blank lines are skipped)::

    t,accel
    0.0,0.5
    2.5066282746310002,-0.5
    5.0132565492620005,0.0

``maneuver.interpolation`` says what Omega0' is between rows:

* ``"constant"`` (default): a_i on [t_i, t_{i+1}); the last row only ends the table, so its
  accel must be 0 (the command is at rest from t_n on);
* ``"linear"``: a_i + (a_{i+1} - a_i) (t - t_i) / h_i; Omega0' jumps from 0 to a_0 at t_0 and from
  a_n to 0 at t_n.

Each piece is integrated exactly (closed form), with h = t - t_i and s_i the piece's slope
(0 for ``constant``)::

    Omega0'(t) = a_i + s_i h
    Omega0(t)  = W_i + a_i h + s_i h^2 / 2,                 W_0 = 0
    theta0(t)  = th_i + W_i h + a_i h^2 / 2 + s_i h^3 / 6,  th_0 = 0

and outside [t_0, t_n) the command is at rest (0 before, theta_f = th_n after).  The slew
angle theta_f is what the table integrates to; the table must end at rest, |W_n| <=
:data:`REST_RTOL` x max |Omega0| (a table printed with ~7 significant digits is; to reproduce
a closed-form slew to round-off, print its times with ``repr``).  Every row is a switch time
(``switch_times``), so the linear plant's RK4 step is split at every jump of Omega0' and at
every kink; ``piecewise_constant_accel`` is True for ``constant`` (the compiled linear plant
and the MuJoCo feedforward then integrate each piece exactly) and False for ``linear``.

Every problem with the file is one line naming the file and the row (:func:`read_table`):
a missing or unreadable file, a bad header, a row that is not two finite numbers, times not
increasing, more than :data:`MAX_ROWS` rows, a table that does not end at rest or integrates to
no angle.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjslew.errors import ScenarioError
from mjslew.maneuvers.base import register

__all__ = ["Table", "read_table", "REST_RTOL", "ANGLE_RTOL", "MAX_ROWS", "INTERPOLATIONS"]

# The end-of-table rest condition: |Omega0(t_n)| <= REST_RTOL x max |Omega0|.  A table whose
# times and accelerations carry ~7 significant digits ends within ~1e-7 of rest; a table that
# does not stop leaves a rate jump at t_n, a percent or more of the peak.
REST_RTOL = 1e-6
# maneuver.angle_deg, when given with a table, must equal the table's integral to this
# (relative): the same digits as REST_RTOL.
ANGLE_RTOL = 1e-6
MAX_ROWS = 100_000            # rows of a table (each is a switch time of the linear plant's step)
INTERPOLATIONS = ("constant", "linear")
ANGLE_MAX_DEG = 3600.0        # |theta_f| limit, as maneuver.angle_deg's


def _fail(path: str, what: str) -> ScenarioError:
    return ScenarioError(f"maneuver.file = {path!r}: {what}")


def read_table(path: str, interpolation: str = "constant") -> "Table":
    """The :class:`Table` of a CSV file, cached per file content version (path, mtime, size).

    Parameters
    ----------
    path : str
        The CSV file (absolute, as a loaded scenario holds it; relative: from the working directory).
    interpolation : str
        ``"constant"`` or ``"linear"`` (see the module docstring).

    Raises
    ------
    ScenarioError
        One line naming ``maneuver.file``, the row (and its line in the file) and what is wrong.
    """
    if not isinstance(path, str) or not path:
        raise _fail(path, "maneuver.kind = 'table' needs a CSV file with columns t [s], accel [rad/s^2]")
    if interpolation not in INTERPOLATIONS:
        raise ScenarioError(f"maneuver.interpolation = {interpolation!r}: must be one of "
                            f"{', '.join(INTERPOLATIONS)}")
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise _fail(path, "no such file") from None
    except OSError as e:
        raise _fail(path, f"cannot read ({e.strerror or e})") from None
    if p.is_dir():
        raise _fail(path, "is a directory, expected a CSV file")
    return _read(str(p), interpolation, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=32)
def _read(path: str, interpolation: str, mtime_ns: int, size: int) -> "Table":
    if size > 64 * MAX_ROWS:
        raise _fail(path, f"{size} bytes: larger than a table of {MAX_ROWS} rows can be")
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise _fail(path, f"not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start})") from None
    except OSError as e:
        raise _fail(path, f"cannot read ({e.strerror or e})") from None
    header = None
    ts, accs, lines = [], [], []
    for lineno, raw in enumerate(io.StringIO(text), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        if header is None:
            if sorted(c.lower() for c in cells) != ["accel", "t"]:
                raise _fail(path, f"line {lineno} (header): expected the columns t, accel (t [s], accel "
                                  f"[rad/s^2]), got {', '.join(cells)!r}")
            header = [c.lower() for c in cells]
            it, ia = header.index("t"), header.index("accel")
            continue
        row = len(ts) + 1
        where = f"row {row} (line {lineno})"
        if len(cells) != 2:
            raise _fail(path, f"{where}: {len(cells)} values, expected 2 (t, accel)")
        vals = {}
        for name, i in (("t", it), ("accel", ia)):
            try:
                v = float(cells[i])
            except ValueError:
                raise _fail(path, f"{where}: {name} = {cells[i]!r} is not a number") from None
            if not math.isfinite(v):
                raise _fail(path, f"{where}: {name} = {cells[i]!r}: must be a finite number")
            vals[name] = v
        if ts and not vals["t"] > ts[-1]:
            raise _fail(path, f"{where}: t = {vals['t']!r} s is not after the previous row's t = {ts[-1]!r} s "
                              "(times must increase)")
        if not ts and vals["t"] < 0:
            raise _fail(path, f"{where}: t = {vals['t']!r} s: the table starts at t >= 0 (the run starts at 0)")
        if len(ts) >= MAX_ROWS:
            raise _fail(path, f"{where}: more than {MAX_ROWS} rows")
        ts.append(vals["t"])
        accs.append(vals["accel"])
        lines.append(lineno)
    if header is None:
        raise _fail(path, "empty: expected a header row t, accel and at least two rows")
    if len(ts) < 2:
        raise _fail(path, f"{len(ts)} row(s): needs at least two (a start and an end time)")
    last = f"row {len(ts)} (line {lines[-1]}, t = {ts[-1]!r} s)"
    if interpolation == "constant" and accs[-1] != 0.0:
        raise _fail(path, f"{last}: accel = {accs[-1]!r}: with interpolation = 'constant' the last row ends "
                          "the table and holds from then on, so it must be 0 (at rest)")
    tab = Table(times=tuple(ts), accels=tuple(accs), linear=interpolation == "linear", file=path)
    deg = math.degrees(tab.theta_f)
    if not (0.0 < abs(deg) <= ANGLE_MAX_DEG):
        raise _fail(path, f"the table integrates to theta_f = {deg:.6g} deg: the slew angle must be nonzero, "
                          f"|angle| <= {ANGLE_MAX_DEG:g} deg")
    W_end, W_peak = tab.end_rate, tab.peak_rate
    if not abs(W_end) <= REST_RTOL * W_peak:
        raise _fail(path, f"{last}: the table ends at Omega0 = {W_end:.6g} rad/s, not at rest (|Omega0| must be "
                          f"<= {REST_RTOL:g} x its peak {W_peak:.6g} rad/s; the accelerations must integrate "
                          "to zero rate)")
    return tab


@register("table")
@dataclass(frozen=True, eq=False)
class Table:
    """Omega0'(t) given at breakpoints, integrated exactly (see the module docstring)."""
    times: tuple                    # t_0 < ... < t_n [s]
    accels: tuple                   # a_0..a_n [rad/s^2] (the last 0 for "constant")
    linear: bool = False            # interpolation "linear" (else piecewise constant)
    file: str = ""                  # the CSV file it came from (for messages)
    _b: np.ndarray = field(init=False, repr=False)      # breakpoints [s]
    _a: np.ndarray = field(init=False, repr=False)      # Omega0' at each piece's start [rad/s^2]
    _s: np.ndarray = field(init=False, repr=False)      # slope of Omega0' per piece [rad/s^3]
    _w: np.ndarray = field(init=False, repr=False)      # Omega0 at each breakpoint [rad/s]
    _th: np.ndarray = field(init=False, repr=False)     # theta0 at each breakpoint [rad]

    def __post_init__(self):
        b = np.asarray(self.times, dtype=float)
        a = np.asarray(self.accels, dtype=float)
        h = np.diff(b)
        s = np.diff(a) / h if self.linear else np.zeros(len(h))
        a0 = a[:-1]
        w = np.concatenate([[0.0], np.cumsum(a0 * h + 0.5 * s * h * h)])
        th = np.concatenate([[0.0], np.cumsum(w[:-1] * h + 0.5 * a0 * h * h + s * h ** 3 / 6.0)])
        for k, v in (("_b", b), ("_a", a0), ("_s", s), ("_w", w), ("_th", th)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)

    @classmethod
    def from_scenario(cls, s) -> "Table":
        """From ``maneuver.file`` and ``maneuver.interpolation`` (:func:`read_table`)."""
        return read_table(s.maneuver.file, s.maneuver.interpolation)

    @property
    def piecewise_constant_accel(self) -> bool:
        """True for ``interpolation = "constant"``: Omega0' constant between switch_times."""
        return not self.linear

    @property
    def theta_f(self) -> float:
        """Slew angle [rad]: the table's integral."""
        return float(self._th[-1])

    @property
    def t0(self) -> float:
        """Start [s]: the first row's t."""
        return float(self._b[0])

    @property
    def tf(self) -> float:
        """End [s]: the last row's t."""
        return float(self._b[-1])

    @property
    def duration(self) -> float:
        """t_f - t_0 [s]."""
        return self.tf - self.t0

    @property
    def c(self) -> float:
        """Peak |Omega0'| [rad/s^2] (at a row, for either interpolation)."""
        return float(np.max(np.abs(self.accels)))

    @property
    def end_rate(self) -> float:
        """Omega0 the table integrates to at t_n [rad/s] (0 for a rest-to-rest table, to REST_RTOL)."""
        return float(self._w[-1])

    @property
    def peak_rate(self) -> float:
        """max |Omega0| [rad/s] (at the breakpoints and, for ``linear``, at the zeros of Omega0' inside)."""
        peak = float(np.max(np.abs(self._w)))
        if self.linear:
            with np.errstate(divide="ignore", invalid="ignore"):
                hz = -self._a / self._s                            # Omega0' = 0 inside a piece
            ok = np.isfinite(hz) & (hz > 0) & (hz < np.diff(self._b))
            if ok.any():
                w = self._w[:-1] + self._a * hz + 0.5 * self._s * hz * hz
                peak = max(peak, float(np.max(np.abs(w[ok]))))
        return peak

    @property
    def switch_times(self) -> tuple:
        """Every row's t [s], ascending: where Omega0' jumps (``constant``) or kinks (``linear``)."""
        return tuple(float(t) for t in self._b)

    def _seg(self, t):
        t = np.asarray(t, dtype=float)
        j = np.clip(np.searchsorted(self._b, t, side="right") - 1, 0, len(self._a) - 1)
        return t, j, t - self._b[j], (t >= self._b[0]) & (t < self._b[-1])

    def accel(self, t):
        """Omega0'(t) [rad/s^2], right-continuous at the rows; zero outside [t_0, t_n)."""
        t, j, d, on = self._seg(t)
        return np.where(on, self._a[j] + self._s[j] * d, 0.0)

    def rate(self, t):
        """Omega0(t) [rad/s]; zero outside [t_0, t_n)."""
        t, j, d, on = self._seg(t)
        return np.where(on, self._w[j] + self._a[j] * d + 0.5 * self._s[j] * d * d, 0.0)

    def angle(self, t):
        """theta0(t) [rad]: 0 before t_0, theta_f from t_n on."""
        t, j, d, on = self._seg(t)
        th = self._th[j] + self._w[j] * d + 0.5 * self._a[j] * d * d + self._s[j] * d ** 3 / 6.0
        return np.where(on, th, np.where(t >= self._b[-1], self.theta_f, 0.0))

    def scalars(self, t: float):
        """(Omega0, Omega0') at one time, as plain floats."""
        if t < self._b[0] or t >= self._b[-1]:
            return 0.0, 0.0
        j = int(np.searchsorted(self._b, t, side="right")) - 1
        d = t - float(self._b[j])
        a, s = float(self._a[j]), float(self._s[j])
        return float(self._w[j]) + a * d + 0.5 * s * d * d, a + s * d


def write_table(path, times, accels) -> None:
    """Write a table file (header ``t,accel``; values with ``repr``, so it reads back bit for bit)."""
    with open(path, "w", newline="") as f:
        f.write("t,accel\n")
        for t, a in zip(times, accels):
            f.write(f"{float(t)!r},{float(a)!r}\n")
        f.flush()
        os.fsync(f.fileno())
