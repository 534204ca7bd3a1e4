"""Structure and closed-form checks of the quasimodal matrices, eqs. (1)-(12)."""
import numpy as np
import pytest

from mjslew.model import beam
from mjslew.model import quasimodal
from mjslew import scenario


@pytest.fixture(scope="module")
def qm():
    s = scenario.load("paper", ["actuators.positions=[0.25, 0.5, 0.75, 1.0]",
                                "sensors.positions=[0.25, 0.5, 0.75, 1.0]"])
    return quasimodal.from_scenario(s)


def test_coriolis_matrix_has_the_paper_structure(qm):
    # eq. (2a): only the translational block [[0, -1], [1, 0]] is nonzero
    G = qm.G_bar
    assert np.allclose(G[:2, :2], [[0, -1], [1, 0]], atol=1e-12)
    G2 = G.copy(); G2[:2, :2] = 0
    assert np.max(np.abs(G2)) < 1e-12


def test_centrifugal_matrix_rigid_block(qm):
    # eq. (2a): K_bar = diag(1, 1, 0 | K_22), no rigid-elastic coupling
    K = qm.K_bar
    assert np.allclose(K[:3, :3], np.diag([1, 1, 0]), atol=1e-12)
    assert np.max(np.abs(K[:3, 3:])) < 1e-10
    assert np.allclose(K, K.T, atol=1e-12)


def test_orthogonality_identities(qm):
    # Orthogonality to the rigid rotation mode gives Psi_bar_e = -I_C psi and
    # K_22 = I + I_C psi psi^T - Phi_e^T K_geo Phi_e (docstring of quasimodal).
    I_C = qm.modes.fe.hb.I_cm
    assert np.allclose(qm.Psi_e, -I_C * qm.E3, rtol=1e-9)
    assert np.allclose(qm.Psi_bar[:3], 0.0, atol=1e-9)


def test_starred_matrices_are_relative_slopes(qm):
    # eq. (4): E_e* = E_e - E3 1^T and C_e* = C_e - 1 E3^T are the beam slopes relative to the hub
    s = qm.act_s
    assert np.allclose(qm.E_e_star, qm.modes.slope(s).T, atol=1e-12)
    assert np.allclose(qm.C_e_star, qm.modes.slope(qm.sen_s), atol=1e-12)
    assert qm.e2 == pytest.approx(1 / np.sqrt(qm.modes.fe.hb.I_cm))


def test_southwell_coefficient_of_clamped_rotating_beam():
    # Immovable hub of zero radius: in-plane bending in a rotating frame has
    # omega^2 = omega_0^2 + (K_s - 1) Omega^2, with the Southwell coefficient
    # K_s = int T w'^2 / int rho w^2, T = rho (L^2 - s^2) / 2, evaluated here from the
    # closed-form cantilever mode shape (independent of the FE model): K_s = 1.19334.
    from scipy.integrate import quad
    b = 1.8751040687
    sg = (np.cosh(b) + np.cos(b)) / (np.sinh(b) + np.sin(b))
    w = lambda x: np.cosh(b * x) - np.cos(b * x) - sg * (np.sinh(b * x) - np.sin(b * x))
    dw = lambda x: b * (np.sinh(b * x) + np.sin(b * x) - sg * (np.cosh(b * x) - np.cos(b * x)))
    K_s = quad(lambda x: 0.5 * (1 - x * x) * dw(x) ** 2, 0, 1)[0] / quad(lambda x: w(x) ** 2, 0, 1)[0]
    hb = beam.HubBeam(r=0.0, m_h=1e9, I_h=1e9, L=1.0, rho=1.0, EI=1.0)
    qm = quasimodal.build(beam.modes(hb, 3, 40), zeta=0.0)
    # 40 Hermite elements: FE error ~1e-9; hub mobility ~1e-9
    assert -qm.K22[0, 0] == pytest.approx(K_s - 1.0, rel=1e-6)


def test_state_form_and_partition(qm):
    N = qm.N
    A = qm.A(0.7)
    assert np.allclose(A, qm.A0 + 0.49 * qm.A2)
    assert np.allclose(A[N:, :N], -qm.Lambda_e + 0.49 * qm.K22)
    part = qm.partition(4, 2)
    blocks = part.A_blocks(0.7)
    # eq. (12a): diagonal blocks have [0, I; -Lambda + Omega^2 K, -D]
    assert np.allclose(blocks["CC"][:2, 2:], np.eye(2))
    assert np.allclose(blocks["CC"][2:, :2], -qm.Lambda_e[:2, :2] + 0.49 * qm.K22[:2, :2])
    # eq. (12b): off-diagonal blocks are Omega^2 [0 0; K_ij 0]
    assert np.allclose(blocks["CR"][2:, :N - 3], 0.49 * qm.K22[:2, 3:])
    assert np.allclose(blocks["CR"][:2], 0) and np.allclose(blocks["CR"][:, N - 3:], 0)
    # reassembling the blocks in permuted order gives back A
    P = np.block([[blocks[i + j] for j in "COR"] for i in "COR"])
    inv = np.argsort(part.perm)
    assert np.allclose(P[np.ix_(inv, inv)], A)
    with pytest.raises(ValueError):
        qm.partition(3, 2)
