"""Progress reporting on stderr: simulation progress with ETA, and named phases.

Nothing is printed for work that finishes within ``delay`` seconds, so short runs and the
test suite stay silent.  On a terminal a bar is redrawn in place; otherwise (CI logs, pipes)
a line is printed every 10 % or every ``every_s`` seconds, whichever comes first, so long
work never looks stuck.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

__all__ = ["Progress", "phase", "format_s"]


def format_s(s: float) -> str:
    """A duration [s] as '12.3 s', '4.5 min' or '1.2 h'."""
    if not s == s or s == float("inf"):
        return "?"
    if s < 90:
        return f"{s:.1f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


class Progress:
    """``p = Progress("mujoco", total_s); p.update(t); p.close()``; silent when ``quiet``.

    ``total`` and ``done`` are in the caller's unit (simulated seconds for the plants, frames
    for video); the line shows the fraction, the elapsed wall time and the remaining time
    extrapolated from the rate so far.
    """

    def __init__(self, label: str, total: float, *, quiet: bool = False, delay: float = 1.0,
                 every_s: float = 10.0, unit: str = "s"):
        self.label, self.total, self.quiet, self.delay = label, max(total, 1e-12), quiet, delay
        self.every_s, self.unit = every_s, unit
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last_decile, self.last_print = -1, -1e300
        self.shown = False

    def update(self, done: float) -> None:
        """Report progress (nothing if quiet, or before ``delay`` s of wall time have passed).

        Parameters
        ----------
        done : float
            Work done so far, in the unit of ``total`` (simulated [s] or frames); the shown
            fraction is clipped to [0, 1].
        """
        if self.quiet:
            return
        now = time.perf_counter()
        el = now - self.t0
        if el < self.delay:
            return
        frac = min(max(done / self.total, 0.0), 1.0)
        eta = el * (1 - frac) / frac if frac > 0 else float("inf")
        u = f" {self.unit}" if self.unit == "s" else ""
        what = f"{done:.2f}/{self.total:.2f}{u}" if self.unit == "s" else f"{done:.0f}/{self.total:.0f} {self.unit}"
        if self.tty:
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\r{self.label:>8} [{bar:<30}] {100 * frac:5.1f}%  {what}  "
                             f"{format_s(el)} elapsed, {format_s(eta)} left   ")
            sys.stderr.flush()
            self.shown = True
        else:
            dec = int(10 * frac)
            if dec > self.last_decile or now - self.last_print >= self.every_s:
                self.last_decile, self.last_print = dec, now
                sys.stderr.write(f"{self.label}: {100 * frac:.0f}% ({what}, {format_s(el)} elapsed, "
                                 f"{format_s(eta)} left)\n")
                sys.stderr.flush()

    def close(self) -> None:
        """End the redrawn terminal bar with a newline (only if one was drawn)."""
        if self.shown and self.tty and not self.quiet:
            sys.stderr.write("\n")
            self.shown = False


@contextmanager
def phase(label: str, what: str, *, quiet: bool = False, delay: float = 1.0):
    """Announce a phase of unknown length (design, compilation) if it outlasts ``delay`` s.

    ``with phase("design", "compensator gains (Riccati DEs)"): ...`` prints
    ``design: compensator gains (Riccati DEs)...`` after ``delay`` seconds, and
    ``design: done in 12.3 s`` at the end if the first line was printed.
    """
    if quiet:
        yield
        return
    t0 = time.perf_counter()
    said = threading.Event()

    def announce():
        said.set()
        sys.stderr.write(f"{label}: {what}...\n")
        sys.stderr.flush()
    timer = threading.Timer(delay, announce)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        if said.is_set():
            sys.stderr.write(f"{label}: done in {format_s(time.perf_counter() - t0)}\n")
            sys.stderr.flush()
