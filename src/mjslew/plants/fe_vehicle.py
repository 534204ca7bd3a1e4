"""An independent check of the vehicle chain: the whole vehicle as geometrically exact ANCF cables in Exudyn.

Model (SI, undamped: the check is at zeta = 0).  A free rigid hub (``ObjectRigidBody2D``,
mass m_h, inertia I_h, centre at -c so the system mass centre starts at the origin, as the
MuJoCo chain's); per appendage ``elements`` planar ANCF cables (``ObjectANCFCable2D``, nodes
``NodePoint2DSlope1``) along e_a from the root r_a e_a, each segment meshed on its own (nodes
on the steps) with its rho and EI; the root clamped to the hub by an ``ObjectJointGeneric``
on x, y and the rotation about z (the hub-side joint frame turned by alpha_a so both frames
start aligned); a tip body of mass m_t: an ``ObjectRigidBody2D`` with inertia J_t clamped
to the last element's end the same way, or, for J_t = 0, an ``ObjectMassPoint2D`` pinned to
it (``RevoluteJoint2D``).  Axial stiffness EA as :func:`mjslew.plants.fe.axial_stiffness`
(the first axial mode 10 x above the highest modelled bending mode).  Loads: the slew's
feedforward hub torque I_C Omega0'(t) (``LoadTorqueVector`` with a user function).

Integrator: Exudyn's generalised-alpha with spectral radius 1 (the trapezoidal rule), fixed
step.  The trapezoidal rule averages the load at both ends of a step; at a switch time the
user function returns the mean of the two sides, so the torque's impulse over the two steps
around a switch is exact (at t_0 it returns the new value: nothing precedes it).

The MuJoCo side (:func:`fly_chain`) steps a :func:`mjslew.model.vehicle.build_chain` chain
under semi-implicit Euler with the step-average torque I_C (Omega0(t + h) - Omega0(t)) / h
(the drivers' :func:`mjslew.plants.mujoco.feedforward`).  Both return the tip deflection of
every appendage along its normal n_a in the hub frame at the same sample times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjslew.model import vehicle as V

__all__ = ["TipHistory", "fly_ancf", "fly_chain", "nrmse"]


@dataclass(frozen=True)
class TipHistory:
    """Tip trajectories of one flight (time on the first axis)."""
    t: np.ndarray            # (T,) sample times [s]
    tip: np.ndarray          # (T, n_app) tip deflection along n_a in the hub frame [m]
    tip_axial: np.ndarray    # (T, n_app) tip position along e_a in the hub frame [m]
    hub: np.ndarray          # (T,) hub angle [rad]
    meta: dict


def _torque(man, I_C: float):
    """Hub torque I_C Omega0'(t) [N m] with the mean of both sides at interior switch times."""
    sw = [float(x) for x in man.switch_times]
    t0 = sw[0]

    def f(t):
        for ts in sw[1:]:
            if abs(t - ts) < 1e-9:
                return 0.5 * I_C * (float(man.accel(ts - 1e-7)) + float(man.accel(ts + 1e-7)))
        if abs(t - t0) < 1e-9:
            return I_C * float(man.accel(t0 + 1e-7))
        return I_C * float(man.accel(t))
    return f


def fly_ancf(v: V.Vehicle, man, *, t_end: float, dt: float, sample_dt: float, elements: int = 8,
             n_modes: int = 7) -> TipHistory:
    """Fly the vehicle as ANCF cables in Exudyn under the maneuver's feedforward torque.

    Parameters
    ----------
    v : Vehicle (its zetas are ignored: undamped).
    man : a maneuver (``accel(t)`` [rad/s^2], ``switch_times``).
    t_end : end time [s]; dt : step [s]; sample_dt : sample interval [s] (a multiple of dt).
    elements : ANCF elements per appendage (by length over its segments, at least one each).
    n_modes : modes of the band that sets EA.

    Returns
    -------
    TipHistory
    """
    from mjslew.plants.fe import (NEWTON_FLOOR_FACTOR, NEWTON_MAX_IT, NEWTON_REL_TOL, AXIAL_OVER_BAND,
                                  _quiet, require_exudyn)
    exu = require_exudyn()
    from exudyn import itemInterface as ii
    mp = V.mass_properties(v)
    omega_band = float(V.modes(v, n_modes, 40).omega[-1])
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    c = mp.c
    nH = mbs.AddNode(ii.NodeRigidBody2D(referenceCoordinates=[-c[0], -c[1], 0.0]))
    oH = mbs.AddObject(ii.ObjectRigidBody2D(mass=v.hub.mass, inertia=v.hub.inertia, nodeNumber=nH))
    tips, EAs, reach, hmin = [], [], 0.0, np.inf
    for app in v.appendages:
        e = app.direction
        EA = max(g.rho for g in app.segments) * (2.0 * app.length * AXIAL_OVER_BAND * omega_band / math.pi) ** 2
        EAs.append(EA)
        nodes_s, el_seg = V._mesh(app, elements)
        root = -c + app.radius * e
        nodes = [mbs.AddNode(ii.NodePoint2DSlope1(referenceCoordinates=[*(root + s * e), e[0], e[1]]))
                 for s in nodes_s]
        els = []
        for j in range(len(nodes_s) - 1):
            g = app.segments[el_seg[j]]
            h = nodes_s[j + 1] - nodes_s[j]
            hmin = min(hmin, h)
            els.append(mbs.AddObject(ii.ObjectANCFCable2D(length=h, massPerLength=g.rho, bendingStiffness=g.EI,
                                                          axialStiffness=EA, nodeNumbers=[nodes[j], nodes[j + 1]])))
        Ra = [[e[0], -e[1], 0.0], [e[1], e[0], 0.0], [0.0, 0.0, 1.0]]
        # the hub-side joint frame turned by alpha_a: both frames start aligned with e_a
        mRim = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=oH, localHT=exu.HT(
            rotation=Ra, translation=[*(app.radius * e), 0.0])))
        mRoot = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=els[0], localPosition=[0.0, 0.0, 0.0]))
        mbs.AddObject(ii.ObjectJointGeneric(markerNumbers=[mRim, mRoot], constrainedAxes=[1, 1, 0, 0, 0, 1]))
        h_last = nodes_s[-1] - nodes_s[-2]
        tip_pos = root + app.length * e
        if app.tip_mass > 0 and app.tip_inertia > 0:
            nT = mbs.AddNode(ii.NodeRigidBody2D(referenceCoordinates=[*tip_pos, math.radians(app.angle_deg)]))
            oT = mbs.AddObject(ii.ObjectRigidBody2D(mass=app.tip_mass, inertia=app.tip_inertia, nodeNumber=nT))
            mE = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=els[-1], localPosition=[h_last, 0.0, 0.0]))
            mT = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=oT, localPosition=[0.0, 0.0, 0.0]))
            mbs.AddObject(ii.ObjectJointGeneric(markerNumbers=[mE, mT], constrainedAxes=[1, 1, 0, 0, 0, 1]))
        elif app.tip_mass > 0:
            nT = mbs.AddNode(ii.NodePoint2D(referenceCoordinates=list(tip_pos)))
            oT = mbs.AddObject(ii.ObjectMassPoint2D(mass=app.tip_mass, nodeNumber=nT))
            mE = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=els[-1], localPosition=[h_last, 0.0, 0.0]))
            mT = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=oT, localPosition=[0.0, 0.0, 0.0]))
            mbs.AddObject(ii.RevoluteJoint2D(markerNumbers=[mE, mT]))
        tips.append(nodes[-1])
        reach = max(reach, app.radius + app.length + mp.d)
    mHub = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=oH, localPosition=[0.0, 0.0, 0.0]))
    tau = _torque(man, mp.I_C)
    mbs.AddLoad(ii.LoadTorqueVector(markerNumber=mHub, loadVector=[0.0, 0.0, 0.0],
                                    loadVectorUserFunction=lambda mbs_, t, load: [0.0, 0.0, tau(t)]))
    mbs.Assemble()
    n_steps = int(round(t_end / dt))
    decim = int(round(sample_dt / dt))
    if abs(decim * dt - sample_dt) > 1e-12 or abs(n_steps * dt - t_end) > 1e-9:
        raise ValueError(f"sample_dt = {sample_dt} and t_end = {t_end} must be multiples of dt = {dt}")
    rows = []
    iH = mbs.GetNodeODE2Index(nH)
    idx = [mbs.GetNodeODE2Index(nd) for nd in tips]
    ref = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference))
    st = {"k": 0}

    def record(q):
        qa = ref + q
        P, th = qa[iH:iH + 2], qa[iH + 2]
        R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        row = [th]
        for app, i in zip(v.appendages, idx):
            rel = R.T @ (qa[i:i + 2] - P)
            row += [rel @ app.normal, rel @ app.direction]
        rows.append(row)

    def pre_step(mbs_, t):
        k = int(round(t / dt)) - 1                     # Exudyn passes the step's end time
        if k % decim == 0:
            record(np.asarray(mbs_.systemData.GetODE2Coordinates()))
        st["k"] = k
        return True

    mbs.SetPreStepUserFunction(pre_step)
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps = n_steps
    ti.endTime = n_steps * dt
    ti.adaptiveStep = False
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = 1.0
    ti.generalizedAlpha.useNewmark = False
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.relativeTolerance = NEWTON_REL_TOL
    ti.newton.absoluteTolerance = NEWTON_FLOOR_FACTOR * np.finfo(float).eps * max(EAs) * reach / hmin
    ti.newton.maxIterations = NEWTON_MAX_IT
    ss.solution.file.write = False
    ss.show.statistics = False
    ss.show.computationTime = False
    solver = exu.MainSolverImplicitSecondOrder()
    with _quiet(exu):
        ok = solver.SolveSystem(mbs, ss)
    if not ok or st["k"] != n_steps - 1:
        from mjslew.errors import SimulationError
        raise SimulationError("FE vehicle (Exudyn): Newton did not converge", st["k"] * dt)
    record(np.asarray(mbs.systemData.GetODE2Coordinates()))
    a = np.array(rows)
    na = v.n_app
    return TipHistory(t=np.arange(len(a)) * sample_dt, tip=a[:, 1::2][:, :na], tip_axial=a[:, 2::2][:, :na],
                      hub=a[:, 0], meta={"dt": dt, "elements": elements, "EA": EAs, "steps": n_steps})


def fly_chain(chain: V.VehicleChain, man, *, t_end: float, sample_dt: float) -> TipHistory:
    """Fly a vehicle chain open loop (semi-implicit Euler, its own damping) under the slew's
    step-average feedforward torque on T3.

    Parameters
    ----------
    chain : VehicleChain (its ``sim_model`` is stepped; under ``damping_form = "passive"``
        the chain must be undamped, since no passive callback is installed here).
    man : maneuver; t_end : end time [s]; sample_dt : sample interval [s] (a multiple of the step).

    Returns
    -------
    TipHistory
    """
    import mujoco
    m = chain.sim_model
    if chain.damping_form == "passive" and np.any(chain.damping_matrix):
        raise ValueError("fly_chain: a damped chain in the passive form needs the driver's callback")
    dt = m.opt.timestep
    decim = int(round(sample_dt / dt))
    n_steps = int(round(t_end / dt))
    if abs(decim * dt - sample_dt) > 1e-12 or abs(n_steps * dt - t_end) > 1e-9:
        raise ValueError(f"sample_dt = {sample_dt} and t_end = {t_end} must be multiples of dt = {dt}")
    I_C = V.mass_properties(chain.vehicle).I_C
    t = np.arange(n_steps) * dt
    tau = I_C * (np.asarray(man.rate(t + dt)) - np.asarray(man.rate(t))) / dt
    d = mujoco.MjData(m)
    act = m.actuator("T3").id
    sens = [m.sensor(f"{a.name}_tip_pos_hub") for a in chain.vehicle.appendages]
    jth = m.joint("hub_theta").qposadr[0]
    rows = []

    def record():
        mujoco.mj_forward(m, d)
        row = [d.qpos[jth]]
        for a, s in zip(chain.vehicle.appendages, sens):
            p = d.sensordata[s.adr[0]:s.adr[0] + 2]
            row += [p @ a.normal, p @ a.direction]
        rows.append(row)

    for k in range(n_steps):
        if k % decim == 0:
            record()
        d.ctrl[act] = tau[k]
        mujoco.mj_step(m, d)
    record()
    a = np.array(rows)
    na = chain.vehicle.n_app
    return TipHistory(t=np.arange(len(a)) * sample_dt, tip=a[:, 1::2][:, :na], tip_axial=a[:, 2::2][:, :na],
                      hub=a[:, 0], meta={"dt": dt, "links": chain.links, "steps": n_steps})


def nrmse(test: TipHistory, ref: TipHistory) -> np.ndarray:
    """(n_app,) RMS(test - ref) / RMS(ref) of each appendage's tip deflection [-]
    (as :func:`mjslew.analysis.compare.tip_nrmse`; ``ref`` is the reference)."""
    if test.tip.shape != ref.tip.shape or not np.allclose(test.t, ref.t, atol=1e-9):
        raise ValueError("tip histories are on different time grids")
    return np.sqrt(np.mean((test.tip - ref.tip) ** 2, axis=0)) / np.sqrt(np.mean(ref.tip**2, axis=0))
