"""Issue-19 audit survivors in the vehicle model (:mod:`mjslew.model.vehicle`).

Truths used here are computed by a route that does not share the code under test:
strain energy by quadrature of EI w''^2 along each appendage (not the assembled K).
"""
import numpy as np

from mjslew.model import vehicle as V


def _unequal():
    """Two unequal appendages (one stepped), different zetas, C off the hub centre."""
    return V.Vehicle.from_dict({"radius": 0.4, "mass": 20.0, "inertia": 1.5}, [
        {"name": "px", "angle_deg": 0.0, "zeta": 0.02, "tip_mass": 0.4, "tip_inertia": 0.01,
         "segments": [{"length": 1.0, "rho": 1.0, "EI": 60.0}, {"length": 1.2, "rho": 0.5, "EI": 20.0}]},
        {"name": "q2", "angle_deg": 135.0, "zeta": 0.005, "length": 1.6, "rho": 0.7, "EI": 30.0,
         "tip_mass": 0.2}])


def _strain_energy_by_quadrature(ms, a, j, n_gauss=3):
    """1/2 int EI w_a''^2 ds of mode j, Gauss-Legendre per element (w'' is linear on a
    Hermite element, so 3 points are exact), EI from the segment holding each point."""
    fe = ms.fe
    app = fe.vehicle.appendages[a]
    x, w = np.polynomial.legendre.leggauss(n_gauss)
    nd = fe.nodes[a]
    tot = 0.0
    for e in range(len(nd) - 1):
        h = nd[e + 1] - nd[e]
        s = nd[e] + 0.5 * (x + 1) * h
        ddw = fe.shape_rows(a, s, 2) @ ms.Phi[:, j]
        EI = np.array([app.segments[app.segment_at(si)].EI for si in s])
        tot += 0.5 * np.sum(0.5 * h * w * EI * ddw**2)
    return tot


def test_modal_damping_weights_each_appendage_by_its_strain_energy():
    # docs/vehicle.md: zeta_j = sum_a zeta_a (strain energy of mode j in appendage a) / (its total)
    v = _unequal()
    ms = V.modes(v, 6, 24)
    E = np.array([[_strain_energy_by_quadrature(ms, a, j) for j in range(ms.N)] for a in range(v.n_app)])
    # mass-normalised modes: the total strain energy is omega^2 / 2 (the quadrature is exact
    # for the FE shapes, so only round-off remains: 1e-9)
    assert np.allclose(E.sum(axis=0), 0.5 * ms.omega**2, rtol=1e-9)
    share = E / E.sum(axis=0)
    assert np.ptp(share[0]) > 0.3               # the modes do split unevenly between the appendages
    want = 0.02 * share[0] + 0.005 * share[1]
    # round-off of two routes to the same energies: 1e-9 relative; a kinetic-energy weighting
    # instead differs by > 1e-2 relative on this vehicle
    assert np.allclose(V.modal_zeta(ms), want, rtol=1e-9, atol=0)
    assert np.allclose(np.diag(V.build(ms).D_e), 2 * want * ms.omega, rtol=1e-9, atol=0)
