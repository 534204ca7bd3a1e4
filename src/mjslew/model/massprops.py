"""Rigid-body mass properties of the undeformed hub-beam: the one place they are computed."""

from __future__ import annotations

__all__ = ["mass_properties"]


def mass_properties(r: float, m_h: float, I_h: float, L: float, rho: float) -> tuple:
    """(M [kg], d [m], I_C [kg m^2]) of a hub with a radial beam clamped at its rim.

    M = m_h + rho L; d = rho L (r + L/2) / M is the mass centre's distance from the hub
    centre along the beam; I_C = I_h + rho ((r + L)^3 - r^3) / 3 - M d^2 about the mass
    centre (the beam as a line mass: its own cross-section inertia is neglected).
    """
    m_b = rho * L
    M = m_h + m_b
    d = m_b * (r + 0.5 * L) / M
    I_O = I_h + rho * ((r + L) ** 3 - r**3) / 3.0
    return M, d, I_O - M * d * d
