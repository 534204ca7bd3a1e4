"""The numbers of ``mjslew modes``: paper table, continuum FEM and MuJoCo chain side by side."""

from __future__ import annotations

from mjslew import scenario as scn

__all__ = ["modes_report"]


def modes_report(s: scn.Scenario, links: int | None = None) -> dict:
    """Frequencies [Hz] of paper, continuum and chain, slope MAC, mass [kg] and inertia [kg m^2]."""
    from mjslew.model import beam
    from mjslew.model import mjcf
    hb = beam.HubBeam.from_scenario(s)
    ms = beam.modes(hb, s.model.n_modes, s.model.n_elements)
    ch = mjcf.build(s, links=links)
    M, I, _ = mjcf.rigid_properties(ch.model)
    N = s.model.n_modes
    return {
        "scenario": s.name,
        "paper_hz": list(s.reference.frequencies_hz),
        "continuum_hz": ms.hz.tolist(),
        "mujoco_hz": ch.frequencies_hz[:N].tolist(),
        "links": ch.links,
        "rule": ch.rule,
        "timestep_s": ch.timestep,
        "stiffest_chain_mode_hz": float(ch.frequencies_hz.max()),
        "slope_mac": mjcf.slope_mac(ch, ms).tolist(),
        "total_mass_kg": M,
        "inertia_cm_kg_m2": I,
        "scenario_total_mass_kg": s.total_mass,
        "scenario_inertia_cm_kg_m2": s.inertia_cm,
    }
