"""Modal damping of the MuJoCo chain measured by free decay (:func:`mjslew.analysis.modes.free_decay`).

Independent truth: the scenario's zeta (modal damping C_bb = Phi^-T diag(2 zeta w) Phi^-1 is
exact on every chain mode) and the known dissipation of an implicit-Euler-type step.
Tolerances: 3 % of zeta for the explicit step - semi-implicit Euler adds no damping to an
undamped oscillator, and the fit over 3 periods of 6-point-refined extrema is good to ~0.5 %;
the discrete integrator's numerical damping ~ h w / 2 is far outside that band on mode 7
(h w = 0.22 at the 16-link step), so the check can tell the two apart.
"""

from __future__ import annotations

import pytest

from mjslew import scenario as scn
from mjslew.analysis.modes import free_decay
from mjslew.model import mjcf
from mjslew.run import truth_chain


def test_explicit_chain_decays_at_the_scenario_zeta():
    s = scn.load("paper", ["mujoco.links=16"])
    for r in free_decay(mjcf.build(s), range(7), periods=3):
        assert r["zeta_measured"] == pytest.approx(s.beam.zeta, rel=0.03), r
        assert r["f_measured_hz"] == pytest.approx(r["f_chain_hz"], rel=5e-3), r   # Euler's period error


def test_truth_zeta_scale_reaches_the_chain():
    """[truth] zeta_scale = 2 (model error for robustness studies): the truth chain decays at 2 zeta."""
    s = scn.load("paper", ["mujoco.links=16", "truth.zeta_scale=2.0"])
    for r in free_decay(truth_chain(s), range(4), periods=3):
        assert r["zeta_measured"] == pytest.approx(2 * s.beam.zeta, rel=0.03), r


def test_discrete_integrator_dissipates_high_modes():
    s = scn.load("paper", ["mujoco.links=16", "mujoco.integrator=discrete", "mujoco.timestep=0.00104"])
    r = free_decay(mjcf.build(s), [0, 6], periods=3)
    assert r[0]["zeta_measured"] == pytest.approx(s.beam.zeta, rel=0.15)        # h w = 0.002: little
    assert r[1]["zeta_measured"] > 5 * s.beam.zeta                              # h w / 2 ~ 0.11 on top
