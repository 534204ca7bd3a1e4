"""Minimal progress reporting on stderr for runs longer than a second."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``p = Progress("mujoco", total_s); p.update(t)``; prints nothing when ``quiet``.

    On a terminal it redraws one line; otherwise it prints a line per quarter, so CI logs
    stay short. Nothing is printed for runs that finish within ``delay`` seconds.
    """

    def __init__(self, label: str, total: float, *, quiet: bool = False, delay: float = 1.0):
        self.label, self.total, self.quiet, self.delay = label, max(total, 1e-12), quiet, delay
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last_q = -1
        self.shown = False

    def update(self, done: float) -> None:
        if self.quiet:
            return
        el = time.perf_counter() - self.t0
        if el < self.delay:
            return
        frac = min(done / self.total, 1.0)
        if self.tty:
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\r{self.label:>8} [{bar:<30}] {100 * frac:5.1f}%  t = {done:7.2f}/{self.total:.2f} s"
                             f"  {el:5.1f} s wall")
            sys.stderr.flush()
            self.shown = True
        else:
            q = int(4 * frac)
            if q > self.last_q:
                self.last_q = q
                sys.stderr.write(f"{self.label}: {100 * frac:.0f}% (t = {done:.2f} s, {el:.1f} s wall)\n")

    def close(self) -> None:
        if self.shown and self.tty and not self.quiet:
            sys.stderr.write("\n")
