"""Continuum hub-beam model against closed forms and an independent exact solver."""
import numpy as np
import pytest

from mjslew.model import beam


@pytest.fixture(scope="module")
def hb(paper):
    return beam.HubBeam.from_scenario(paper)


def test_fem_matches_exact_transcendental_solution(hb):
    # Issue target: the 7 elastic frequencies within 0.01 % of the exact solution.
    exact = beam.exact_frequencies(hb, 7)
    fem = beam.modes(hb, 7, 40).omega
    assert np.max(np.abs(fem / exact - 1)) < 1e-4


def test_fem_converges_at_fourth_order(hb):
    # Hermite cubics: eigenvalue error O(h^4); observed order from 10 -> 20 -> 40 elements.
    exact = beam.exact_frequencies(hb, 7)
    errs = [abs(beam.modes(hb, 7, n).omega[6] / exact[6] - 1) for n in (10, 20, 40)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.5) & (orders < 4.5)), orders


def test_exact_solver_reduces_to_cantilever_closed_form():
    # An immovable hub (mass, inertia -> infinity) clamps the beam: beta L = 1.87510, 4.69409, 7.85476
    # (roots of cos x cosh x = -1). Residual hub mobility ~ m_beam / m_hub = 1e-10.
    hb = beam.HubBeam(r=0.5, m_h=1e10, I_h=1e10, L=2.0, rho=1.0, EI=3.0)
    w = beam.exact_frequencies(hb, 3)
    bl = np.sqrt(w / np.sqrt(hb.EI / hb.rho)) * hb.L
    assert bl == pytest.approx([1.8751040687, 4.6940911330, 7.8547574382], rel=1e-7)


def test_paper_frequency_table_reproduced(paper, hb):
    # Reconstructed parameters reproduce the paper's table within 0.15 % (its rounding).
    hz = beam.modes(hb, 7, 40).hz
    assert np.max(np.abs(hz / np.array(paper.reference.frequencies_hz) - 1)) < 1.5e-3


def test_modes_mass_normalised_orthogonal_and_rigid(hb):
    ms = beam.modes(hb, 7, 40)
    Phi = np.hstack([ms.Phi_rigid, ms.Phi])
    assert np.allclose(Phi.T @ ms.fe.M @ Phi, np.eye(10), atol=1e-12)
    # round-off relative to the largest eigenvalue
    assert np.allclose(ms.Phi.T @ ms.fe.K @ ms.Phi, np.diag(ms.omega**2), atol=1e-10 * ms.omega.max() ** 2)
    assert np.allclose(ms.fe.K @ ms.Phi_rigid, 0.0, atol=1e-12 * np.abs(ms.fe.K).max())      # rigid modes strain-free
    # rotation mode about the mass centre has inertia I_C
    assert ms.Phi_rigid[2, 2] == pytest.approx(1 / np.sqrt(hb.I_cm), rel=1e-12)


def test_mode_shape_slope_is_derivative_of_displacement(hb):
    ms = beam.modes(hb, 7, 40)
    s = np.linspace(0.1, hb.L - 0.1, 17)
    h = 1e-6
    fd = (ms.w(s + h) - ms.w(s - h)) / (2 * h)
    assert np.allclose(fd, ms.slope(s), rtol=1e-6, atol=1e-8)


def test_modes_are_cached_by_their_inputs_and_read_only(paper):
    hb = beam.HubBeam.from_scenario(paper)
    a, b = beam.modes(hb, 7, 40), beam.modes(beam.HubBeam.from_scenario(paper), 7, 40)
    assert a is b                                   # equal frozen inputs -> the same solution
    assert beam.modes(hb, 6, 40) is not a
    with pytest.raises(ValueError):
        a.Phi[0, 0] = 1.0                           # shared: nobody may write into it
