"""Survivors of the issue-18 blind mutation audit: the FE beam's axial-stiffness rule.

Truth: the first axial mode of a clamped-free uniform rod computed here by an independent
finite-element eigenproblem (400 linear bar elements, consistent mass), not by the formula.
"""
import numpy as np
import pytest
from scipy.linalg import eigh

from mjslew import scenario
from mjslew.model.beam import HubBeam
from mjslew.plants import fe


def _first_axial_mode(EA, rho, L, n=400):
    h = L / n
    K = np.zeros((n + 1, n + 1))
    M = np.zeros((n + 1, n + 1))
    for e in range(n):
        i = slice(e, e + 2)
        K[i, i] += EA / h * np.array([[1.0, -1.0], [-1.0, 1.0]])
        M[i, i] += rho * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    w2 = eigh(K[1:, 1:], M[1:, 1:], eigvals_only=True, subset_by_index=[0, 0])[0]   # node 0 clamped
    return float(np.sqrt(w2))


@pytest.mark.parametrize("omega_band", [50.0, 400.0])
def test_axial_stiffness_puts_the_first_axial_mode_at_the_stated_multiple(omega_band):
    # audit X1: EA such that the rod's lowest axial frequency is AXIAL_OVER_BAND (10) x the band
    hb = HubBeam.from_scenario(scenario.load("paper"))
    EA = fe.axial_stiffness(hb, omega_band)
    w1 = _first_axial_mode(EA, hb.rho, hb.L)
    # linear elements overestimate the first mode by ~(pi h / 2 L)^2 / 12 ~ 1.3e-6 at n = 400
    assert fe.AXIAL_OVER_BAND == 10.0
    assert w1 == pytest.approx(10.0 * omega_band, rel=1e-5)


@pytest.mark.parametrize("n_modes", [3, 7])
def test_automatic_element_count_resolves_every_modelled_mode(n_modes):
    # audit X2: the rule max(8, 2 n_modes + 2) is there to put every modelled bending mode
    # within FREQ_TOL = 2e-3 of the exact continuum (the transcendental equation); n_modes + 2
    # elements leave mode 7 ~2e-2 off. (At n_modes = 10 the rule's 22 elements give 2.2e-3 on
    # mode 10: the documented claim holds for the paper's 7 modes, not for every count.)
    pytest.importorskip("exudyn")
    sets = [] if n_modes == 7 else [f"model.n_modes={n_modes}", f"compensator.n_modeled={n_modes}",
                                    "compensator.n_controlled=2"]
    s = scenario.load("paper", sets)
    err = fe.frequency_errors(s, fe.auto_elements(n_modes), n_modes)
    assert np.max(np.abs(err)) <= 2e-3, err
