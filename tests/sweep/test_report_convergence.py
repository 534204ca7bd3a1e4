"""The sweep report's convergence section (an axis mujoco.links): Richardson per combination
of the other axes, against a closed form f = f_inf + C / N^2 (fitted exactly: 1e-9)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from mjslew.sweep.report import _convergence_section


def _rows(alpha, f_inf, status=lambda n: "ok"):
    return [{"point": i, "mujoco.links": n, "compensator.alpha": alpha, "status": status(n),
             "mujoco.residual_tip_rms_ft": f_inf + 0.3 / n**2} for i, n in enumerate((16, 32, 64))]


def test_section_extrapolates_each_group_and_flags_changed_verdicts():
    sp = SimpleNamespace(keys=["mujoco.links", "compensator.alpha"])
    rows = _rows(5.0, 0.004) + _rows(12.0, 0.01, status=lambda n: "diverged" if n == 32 else "ok")
    text = "\n".join(_convergence_section(sp, rows, "mujoco.residual_tip_rms_ft"))
    line5 = next(ln for ln in text.splitlines() if ln.startswith("| 5 |"))
    cells = [c.strip() for c in line5.strip("|").split("|")]
    assert float(cells[4]) == pytest.approx(0.004, rel=1e-3)        # printed to 4 digits
    assert cells[5] == "2" and cells[6] == "ok"
    line12 = next(ln for ln in text.splitlines() if ln.startswith("| 12 |"))
    assert "changes under refinement" in line12 and "32: diverged" in line12


def test_no_section_without_a_resolution_axis():
    sp = SimpleNamespace(keys=["compensator.alpha"])
    assert _convergence_section(sp, _rows(5.0, 0.004), "mujoco.residual_tip_rms_ft") == []
