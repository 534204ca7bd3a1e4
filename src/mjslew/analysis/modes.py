"""The numbers of ``mjslew modes``: paper table, continuum FEM and MuJoCo chain side by side."""

from __future__ import annotations

from mjslew import scenario as scn

__all__ = ["modes_report", "free_decay"]


def modes_report(s: scn.Scenario, links: int | None = None) -> dict:
    """Frequencies [Hz] of paper, continuum and chain, slope MAC, mass [kg] and inertia [kg m^2]."""
    from mjslew.model import beam
    from mjslew.model import mjcf
    if s.is_vehicle:
        return _vehicle_report(s, links)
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


def _vehicle_report(s, links):
    """:func:`modes_report` of a vehicle (``[[appendages]]``): the coupled free-free modes of the
    continuum (:func:`mjslew.model.vehicle.modes`) against the vehicle chain's; no paper column,
    no slope MAC (a one-beam measure)."""
    from mjslew.model import mjcf
    from mjslew.model import vehicle as V
    N = s.model.n_modes
    ms = V.modes(s.vehicle, N, s.model.n_elements)
    ch = mjcf.build(s, links=links)
    M, I, _ = mjcf.rigid_properties(ch.model)
    return {
        "scenario": s.name,
        "paper_hz": [],
        "continuum_hz": ms.hz[:N].tolist(),
        "mujoco_hz": ch.frequencies_hz[:N].tolist(),
        "links": ch.links if hasattr(ch, "links") else (links or s.mujoco.links),
        "rule": getattr(ch, "rule", s.mujoco.rule),
        "timestep_s": ch.timestep,
        "stiffest_chain_mode_hz": float(ch.frequencies_hz.max()),
        "slope_mac": [float("nan")] * N,
        "total_mass_kg": M,
        "inertia_cm_kg_m2": I,
        "scenario_total_mass_kg": s.total_mass,
        "scenario_inertia_cm_kg_m2": s.inertia_cm,
        "appendages": [a.name for a in s.vehicle.appendages],
    }


def free_decay(chain, modes=range(7), *, periods: float = 6.0, amplitude: float = 1e-4) -> list:
    """Damping ratio and frequency of each chain mode measured by free decay under the chain's
    own integrator and timestep (the numerical damping of a cheaper step, against the
    scenario's zeta).

    Each mode k starts alone (q = amplitude Phi_k, rest), is stepped for ``periods`` of its
    period with the chain's modal damping (``mujoco.physics``: the passive callback or the
    tendons), and its modal coordinate eta_k = Phi_k^T M q is fitted: the decay rate sigma
    from a least-squares line through ln|eta| at the successive extrema, the frequency from
    their spacing; zeta = sigma / sqrt(sigma^2 + omega_d^2).

    Parameters
    ----------
    chain : mjslew.model.mjcf.Chain
    modes : iterable of int
        0-based elastic mode indices (0 = mode 1).
    periods : float
        Periods of each mode simulated (at least 3 extrema are needed).
    amplitude : float
        Modal amplitude [sqrt(kg) m] (mass-normalised): small, so the response is linear.

    Returns
    -------
    list of dict
        Per mode: ``mode`` (1-based), ``f_chain_hz`` (the chain's own frequency [Hz]),
        ``f_measured_hz``, ``zeta_measured``, ``steps_per_period`` (NaN frequency and zeta,
        and ``unstable: True``, where MuJoCo flagged the step as unstable).
    """
    import mujoco
    import numpy as np
    from mjslew.model import mjcf
    from mjslew.plants.mujoco import physics
    cm = mjcf.chain_modes(chain.model)
    m = chain.sim_model
    h = m.opt.timestep
    out = []
    for k in modes:
        w = float(cm.omega[k])
        phi = cm.Phi[:, k]
        proj = phi @ cm.M                              # eta_k = Phi_k^T M q, formed once per mode
        n = int(np.ceil(periods * 2 * np.pi / w / h))
        d = mujoco.MjData(m)
        d.qpos[:] = amplitude * phi
        eta = np.empty(n)
        with physics(chain, d):
            for i in range(n):
                eta[i] = proj @ d.qpos
                mujoco.mj_step(m, d)
        row = {"mode": k + 1, "f_chain_hz": w / (2 * np.pi), "f_measured_hz": float("nan"),
               "zeta_measured": float("nan"), "steps_per_period": 2 * np.pi / w / h}
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number or not np.all(np.isfinite(eta)):
            out.append({**row, "unstable": True})
            continue
        # successive extrema of eta (sign changes of its difference), parabola-refined
        de = np.diff(eta)
        idx = np.flatnonzero(np.sign(de[1:]) != np.sign(de[:-1])) + 1
        idx = idx[(idx > 0) & (idx < n - 1)]
        if idx.size < 3:
            out.append(row)
            continue
        tpk, apk = [], []
        for i in idx:
            y0, y1, y2 = eta[i - 1], eta[i], eta[i + 1]
            den = y0 - 2 * y1 + y2
            off = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            tpk.append((i + off) * h)
            apk.append(abs(y1 - 0.25 * (y0 - y2) * off))
        tpk, apk = np.array(tpk), np.array(apk)
        sigma = -np.polyfit(tpk, np.log(apk), 1)[0]
        wd = np.pi / np.mean(np.diff(tpk))
        out.append({**row, "f_measured_hz": wd / (2 * np.pi), "zeta_measured": float(sigma / np.hypot(sigma, wd))})
    return out
