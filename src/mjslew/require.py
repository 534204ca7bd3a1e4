"""Headless validation: ``--require "mujoco.tip_at_tf_ft < 0.03"`` on any summary key.

An expression is ``KEY OP NUMBER`` with OP one of ``<``, ``<=``, ``>``, ``>=``; KEY is a
dotted path into ``summary.json`` (``mujoco.max_abs_tip_ft``, ``tip_nrmse``,
``design.alpha``), optionally indexed (``mujoco.tip_at_th_ft[1]``) and optionally wrapped in
``abs(...)``.  A list-valued key must hold for every element.  ``mjslew run`` exits 1 and
prints the failed requirements when one fails, 0 when all hold, 2 for a bad expression or
a key the summary does not have - checked before the simulation against the keys the run's
summary will have (:func:`check_keys`; the keys a controller's own ``summary()`` adds under
``design.`` / ``controller.`` are checked when it has run).  Every length metric is there in
metres and in feet (``residual_tip_rms_m`` and ``residual_tip_rms_ft``).
"""

from __future__ import annotations

import math
import operator
import re
from dataclasses import dataclass

from mjslew.errors import RequirementError

__all__ = ["Requirement", "parse", "evaluate", "check_keys", "RequirementError"]

_OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}
_EXPR = re.compile(r"^\s*(abs\(\s*)?([A-Za-z_][\w.]*)(\[\s*-?\d+\s*\])?(\s*\))?\s*(<=|>=|<|>)\s*(\S+)\s*$")




@dataclass(frozen=True)
class Requirement:
    text: str
    key: str
    index: int | None
    absolute: bool
    op: str
    value: float

    def lookup(self, summary: dict):
        """The summary's value(s) for this key [its own unit]."""
        cur = summary
        for part in self.key.split("."):
            if not isinstance(cur, dict) or part not in cur:
                have = ", ".join(sorted(k for k in (cur if isinstance(cur, dict) else {})))
                raise RequirementError(f"--require {self.text!r}: no summary key {self.key!r} "
                                       f"(at {part!r}; available: {have})")
            cur = cur[part]
        if self.index is not None:
            if not isinstance(cur, list) or not -len(cur) <= self.index < len(cur):
                raise RequirementError(f"--require {self.text!r}: {self.key!r} has no element [{self.index}]")
            cur = cur[self.index]
        vals = cur if isinstance(cur, list) else [cur]
        if not vals or any(isinstance(v, (dict, list, str, bool)) for v in vals):
            raise RequirementError(f"--require {self.text!r}: {self.key!r} is not a number or list of numbers")
        return [float("nan") if v is None else float(v) for v in vals]

    def holds(self, summary: dict) -> tuple[bool, list]:
        """(every value satisfies it, the values compared).  NaN never satisfies."""
        vals = self.lookup(summary)
        vals = [abs(v) for v in vals] if self.absolute else vals
        return all(_OPS[self.op](v, self.value) for v in vals), vals


def parse(text: str) -> Requirement:
    """``"abs(mujoco.tip_at_th_ft[1]) < 0.03"`` -> :class:`Requirement`; one-line error if malformed."""
    m = _EXPR.match(text)
    if not m or bool(m.group(1)) != bool(m.group(4)):
        raise RequirementError(f"--require {text!r}: expected KEY OP NUMBER with OP one of <, <=, >, >= "
                               "(e.g. \"mujoco.max_abs_tip_ft < 0.1\", \"abs(linear.tip_at_tf_ft) <= 0.03\")")
    try:
        value = float(m.group(6))
    except ValueError:
        raise RequirementError(f"--require {text!r}: {m.group(6)!r} is not a number") from None
    if not math.isfinite(value):
        raise RequirementError(f"--require {text!r}: the bound must be finite")
    idx = int(m.group(3).strip("[] ")) if m.group(3) else None
    return Requirement(text=text.strip(), key=m.group(2), index=idx, absolute=bool(m.group(1)),
                       op=m.group(5), value=value)


def check_keys(reqs, skeleton: dict, *, deferred=()) -> None:
    """Refuse (:class:`RequirementError`) a requirement whose key the summary will not have.

    Parameters
    ----------
    reqs : list of Requirement
    skeleton : dict
        A summary with the run's keys (:func:`mjslew.analysis.compare.summary_skeleton`).
    deferred : iterable of str
        Top-level keys filled by the controller after the run (``"design"``, ``"controller"``):
        requirements under them are checked then.
    """
    for r in reqs:
        if r.key.split(".")[0] in deferred:
            continue
        r.lookup(skeleton)


def evaluate(reqs, summary: dict) -> list:
    """The failed requirements as printable lines (empty: all hold)."""
    failed = []
    for r in reqs:
        ok, vals = r.holds(summary)
        if not ok:
            shown = ", ".join(f"{v:.6g}" for v in vals)
            failed.append(f"requirement failed: {r.text} (value {shown})")
    return failed
