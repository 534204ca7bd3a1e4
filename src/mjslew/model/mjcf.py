"""MJCF truth plant built with ``mujoco.MjSpec`` from a scenario's physical parameters.

Structure (names are the public interface; nothing downstream uses integer indices):

* ``hub`` body on slides ``hub_x``, ``hub_y`` and hinge ``hub_theta`` (no gravity, no
  contacts), placed so the undeformed system's mass centre is at the world origin.
  Sites ``hub`` (hub centre) and ``cm`` (the mass-centre point, fixed to the hub).
* ``beam_root``: the root half-segment [0, l/2], welded to the hub.
* ``link_1 .. link_n``: rigid links with hinges ``joint_i`` (springs) at the segment centres
  s_i = (i - 1/2) l, l = L / n; the last link is the tip half-segment.  Each link carries
  its true mass rho * length and thin-rod inertia.
* Sites ``act_i``, ``sen_i`` at the scenario's device locations and ``tip`` at s = L.
* Actuators ``T1``, ``T2`` (forces along the hub axes at ``cm``), ``T3`` (hub torque),
  ``Te_i`` (pure torques at ``act_i``, gear 0 0 0 0 0 1).
* Sensors ``hub_{x,y,theta}_{pos,vel}``, ``cm_pos``/``cm_vel`` (world frame),
  ``tip_pos_hub`` (tip position in the hub frame: its y is the elastic tip deflection),
  absolute section angle/rate ``sen_i_ang``/``sen_i_rate``, ``tip_ang``/``tip_rate``, and
  ``clock`` (the simulation time, so a compiled control callback can read it).
  An absolute angle sensor is a fixed tendon summing ``hub_theta`` and the hinges inboard
  of the site: exact for the planar chain, and continuous through +-pi (no unwrapping).
* Modal damping: a dense damping matrix C_bb on the hinge coordinates such that every
  elastic mode of the chain gets 2 zeta omega_k (rigid modes get none); it acts on relative
  (hinge) coordinates only, so it is independent of the hub's orientation.  Two exact forms:

  - ``tendons``: C_bb = L D L^T (unit lower-triangular L) as n rank-one fixed-tendon dampers
    ``damp_j`` (tendon j wraps hinges j..n with coefficients L[j:, j], damping D_j):
    n(n+1)/2 wraps instead of n^2 for the eigen-decomposition.  MuJoCo applies it itself:
    explicitly under semi-implicit Euler (checked: the step equals v + h qacc(v) to the
    last bit), implicitly under ``implicitfast``/``implicit``.
  - ``passive``: the model carries no damping elements; the drivers add -C_bb q_b' in
    ``mjcb_passive`` (the compiled :data:`mjslew.plants.kernels.passive_callback`).  Under
    Euler that is the same explicit force as the tendons' (same trajectory to round-off)
    for well under half the step cost (raw mj_step 2.6-2.8x faster at 16 links with the
    angle tendons gone too, ``scripts/bench.py``); it is the default there.

Two compiled models per chain: ``Chain.model`` is the complete, standalone one (tendon
dampers, angle tendons and their sensors: what :func:`to_xml` writes, usable outside
mjslew without any callback); ``Chain.sim_model`` is what mjslew's drivers step - no angle
tendons (:func:`mjslew.plants.kernels.measure_into` sums the joint state, which is exact)
and, under Euler, no damping tendons either (``Chain.damping_form == "passive"``).

Stiffness rules: ``plain`` (k = EI / l at every hinge; converges at second order) and
``calibrated`` (the plain stiffnesses times exp(x_i), the minimum-norm correction found by
Newton's method so the chain's first N elastic frequencies equal the continuum model's to
~1e-12; any link count in ``LINKS_RANGE``).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from mjslew.model.beam import HubBeam, modes as continuum_modes
from mjslew.errors import CalibrationError, ScenarioError
from mjslew.scenario import LINKS_RANGE

__all__ = ["Chain", "ChainModes", "CalibrationError", "build", "chain_modes", "calibrate",
           "elastic_eig", "to_xml", "scene_xml", "dof_names", "LINKS_RANGE", "DAMPING_FORMS",
           "clear_cache"]

# how the modal damping is applied (see the module docstring)
DAMPING_FORMS = ("passive", "tendons")


@dataclass(frozen=True)
class Chain:
    """A compiled truth plant plus what was derived while building it.

    ``model`` is the complete standalone model (damping tendons, angle tendons and sensors;
    ``spec`` is its MjSpec, what :func:`to_xml` writes); ``sim_model`` the one the drivers
    step (no angle tendons; no damping elements when ``damping_form == "passive"``, where
    the driver applies ``damping_matrix`` in ``mjcb_passive``).  Both are this chain's own
    copies: :func:`build` hands out fresh ones on every call, even from its cache.
    """
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    hb: HubBeam
    links: int
    rule: str
    hinge_s: np.ndarray         # (n,) arc length of each hinge [m]
    stiffness: np.ndarray       # (n,) hinge stiffnesses [N m/rad]
    plain_stiffness: np.ndarray  # (n,) EI / l
    damping_matrix: np.ndarray  # (n, n) C_bb on hinge rates [N m s/rad]
    frequencies_hz: np.ndarray  # (n,) chain elastic frequencies [Hz], ascending
    target_hz: np.ndarray       # (N,) continuum frequencies the calibration matched
    timestep: float
    act_names: tuple = ()
    sen_names: tuple = ()
    info: dict = field(default_factory=dict)
    sim_model: mujoco.MjModel = None    # what the drivers step (see the class docstring)
    damping_form: str = "tendons"       # "passive" | "tendons" (DAMPING_FORMS)


@dataclass(frozen=True)
class ChainModes:
    omega: np.ndarray   # (n,) elastic [rad/s]
    Phi: np.ndarray     # (nv, n) mass-normalised, in MuJoCo dof order
    M: np.ndarray       # (nv, nv)
    K: np.ndarray       # (nv, nv)


def dof_names(n: int) -> list[str]:
    """Joint names of an ``n``-link chain in MuJoCo dof order.

    Parameters
    ----------
    n : int
        Number of moving beam links (``mujoco.links``).

    Returns
    -------
    list of str
        ``["hub_x", "hub_y", "hub_theta", "joint_1", ..., "joint_n"]`` (3 + n names): two hub
        slides [m], the hub hinge [rad] and the beam hinges [rad].
    """
    return ["hub_x", "hub_y", "hub_theta"] + [f"joint_{i}" for i in range(1, n + 1)]


def _segments(L: float, n: int):
    """Hinge arc lengths and the [start, end) of root, link_1..link_n."""
    ell = L / n
    hinge = (np.arange(1, n + 1) - 0.5) * ell
    starts = np.concatenate([[0.0], hinge])
    ends = np.concatenate([hinge, [L]])
    return ell, hinge, starts, ends


def _body_of(s: float, starts, ends) -> int:
    """Index into [root, link_1, ..] of the body holding arc length s (tip -> last link)."""
    for k in range(len(starts)):
        if starts[k] <= s < ends[k]:
            return k
    return len(starts) - 1


def _make_spec(hb: HubBeam, n: int, k: np.ndarray, *, act_s=(), sen_s=(), dt=1e-3,
               integrator="implicitfast", damping=None, name="spacecraft", angle_sensors=True,
               factor="ldl"):
    """The chain's MjSpec; ``damping`` (n, n) as tendon dampers (``factor`` "ldl" or "eigh",
    the eigen form of v0.2), ``angle_sensors``: the ``*_angle`` tendons and their sensors."""
    ell, hinge, starts, ends = _segments(hb.L, n)
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = float(dt)
    spec.option.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE}[integrator]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    vis_r = 0.01 * hb.L
    hub = spec.worldbody.add_body(name="hub", pos=[-hb.d, 0.0, 0.0], mass=hb.m_h,
                                  inertia=[hb.I_h / 2, hb.I_h / 2, hb.I_h], ipos=[0, 0, 0])
    hub.add_joint(name="hub_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    hub.add_joint(name="hub_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    hub.add_joint(name="hub_theta", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    hub.add_geom(name="hub_disk", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                 size=[max(hb.r, 2 * vis_r), 0.5 * vis_r, 0], rgba=[0.55, 0.6, 0.7, 1])
    hub.add_site(name="hub", pos=[0, 0, 0])
    hub.add_site(name="cm", pos=[hb.d, 0, 0])

    def rod(body, length, mass):
        # thin rod along local x: axial inertia kept small but positive (triangle inequality holds)
        I = mass * length**2 / 12.0
        body.mass = mass
        body.ipos = [length / 2, 0, 0]
        body.inertia = [1e-3 * I, I, I]
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[vis_r, 0, 0],
                      fromto=[0, 0, 0, length, 0, 0], rgba=[0.85, 0.55, 0.2, 1])

    bodies = []
    root = hub.add_body(name="beam_root", pos=[hb.r, 0, 0])
    rod(root, ends[0] - starts[0], hb.rho * (ends[0] - starts[0]))
    bodies.append(root)
    parent = root
    for i in range(1, n + 1):
        length = ends[i] - starts[i]
        b = parent.add_body(name=f"link_{i}", pos=[starts[i] - starts[i - 1], 0, 0])
        b.add_joint(name=f"joint_{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                    stiffness=[float(k[i - 1]), 0, 0])
        rod(b, length, hb.rho * length)
        bodies.append(b)
        parent = b

    def add_site(sname, s):
        kb = _body_of(s, starts, ends)
        bodies[kb].add_site(name=sname, pos=[s - starts[kb], 0, 0])
        return kb

    def angle_tendon(tname, kb):
        if not angle_sensors:
            return
        t = spec.add_tendon(name=tname)
        t.wrap_joint("hub_theta", 1.0)
        for i in range(1, kb + 1):
            t.wrap_joint(f"joint_{i}", 1.0)

    act_names, sen_names = [], []
    for i, s in enumerate(act_s, start=1):
        add_site(f"act_{i}", s)
        act_names.append(f"Te_{i}")
    for i, s in enumerate(sen_s, start=1):
        angle_tendon(f"sen_{i}_angle", add_site(f"sen_{i}", s))
        sen_names.append(f"sen_{i}")
    angle_tendon("tip_angle", add_site("tip", hb.L))

    if damping is not None:
        lam, V = _rank_one_dampers(damping, factor)
        for j in range(n):
            if lam[j] <= 1e-12 * max(lam.max(), 1e-300):
                continue
            t = spec.add_tendon(name=f"damp_{j + 1}")
            t.damping = [float(lam[j]), 0, 0]
            for i in range(n):
                if V[i, j] != 0.0:
                    t.wrap_joint(f"joint_{i + 1}", float(V[i, j]))

    add_rigid_devices(spec, len(act_s))
    S = mujoco.mjtSensor
    J, T_, SITE = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(name="clock", type=S.mjSENS_CLOCK)          # d.time, for compiled callbacks
    for sn in (sen_names + ["tip"]) if angle_sensors else ():
        tn = f"{sn}_angle"
        spec.add_sensor(name=f"{sn}_ang", type=S.mjSENS_TENDONPOS, objtype=T_, objname=tn)
        spec.add_sensor(name=f"{sn}_rate", type=S.mjSENS_TENDONVEL, objtype=T_, objname=tn)
    return spec, hinge, tuple(act_names), tuple(sen_names)


def _rank_one_dampers(C: np.ndarray, factor: str = "ldl"):
    """C = V diag(lam) V^T as n rank-one dampers: (lam (n,), V (n, n)).

    "ldl": V unit lower-triangular (C = L D L^T from the Cholesky factor G = L diag(sqrt D)),
    so damper j involves hinges j..n only; unique, no sign choice.  C is positive definite
    for zeta > 0 (every elastic mode damped); a zero C (zeta = 0) gives no dampers.
    "eigh": eigenvectors (dense), each signed so its largest component is positive (an
    eigenvector's sign is arbitrary and differs between LAPACK builds).
    """
    C = 0.5 * (C + C.T)
    n = C.shape[0]
    if factor == "ldl":
        if not np.any(C):
            return np.zeros(n), np.eye(n)
        G = np.linalg.cholesky(C)
        g = np.diag(G).copy()
        return g * g, G / g
    if factor == "eigh":
        lam, V = np.linalg.eigh(C)
        big = np.argmax(np.abs(V), axis=0)
        return lam, V * np.where(V[big, np.arange(n)] < 0.0, -1.0, 1.0)
    raise ValueError(f"factor = {factor!r}: must be 'ldl' or 'eigh'")


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile, turning MuJoCo's compiler error into a one-line scenario error."""
    try:
        return spec.compile()
    except ValueError as e:
        text = str(e).strip().splitlines()[0] if str(e).strip() else "compile error"
        raise ScenarioError(f"beam/hub parameters: MuJoCo cannot compile the chain ({text})") from None


def elastic_eig(M: np.ndarray, k: np.ndarray, n_modes: int | None = None):
    """Elastic modes of the free chain: K = diag(0, 0, 0, k), mass matrix M (MuJoCo dof order).

    The three rigid dofs carry no stiffness, so they are condensed out exactly: for an
    elastic mode the rigid rows give M_rr q_r + M_rb q_b = 0 (zero linear and angular
    momentum), leaving the hinge problem diag(k) q_b = omega^2 M_c q_b with the Schur
    complement M_c = M_bb - M_br M_rr^-1 M_rb.  That problem is solved as the standard
    symmetric one k^-1/2 M_c k^-1/2 w = omega^-2 w.  Solving the full (nv x nv) pencil
    instead loses digits as cond(M) grows like n^4 (the hub is ~10^6 x heavier than an
    outboard link's lever inertia at 32 links): the frequency error floor is ~1e-11 at 32
    links and ~1e-7 at 400 against ~1e-14 here.

    Parameters
    ----------
    M : (3 + n, 3 + n) mass matrix [kg, kg m, kg m^2] with dofs hub_x, hub_y, hub_theta, joint_1..n.
    k : (n,) hinge stiffnesses [N m/rad], all > 0.
    n_modes : how many of the lowest modes to return (default all n).

    Returns
    -------
    omega2 : (n_modes,) squared elastic frequencies [rad^2/s^2], ascending.
    Phi : (3 + n, n_modes) mode shapes, mass-normalised (Phi^T M Phi = I).
    """
    n = len(k)
    m = n if n_modes is None else n_modes
    Mrr, Mrb, Mbb = M[:3, :3], M[:3, 3:], M[3:, 3:]
    R = np.linalg.solve(Mrr, Mrb)                    # q_r = -R q_b
    Mc = Mbb - Mrb.T @ R
    sk = np.sqrt(np.asarray(k, dtype=float))
    A = Mc / np.outer(sk, sk)
    mu, W = np.linalg.eigh(0.5 * (A + A.T))          # ascending mu = 1/omega^2
    mu, W = mu[::-1][:m], W[:, ::-1][:, :m]
    Vb = W / sk[:, None]
    Phi = np.vstack([-R @ Vb, Vb])
    Phi = Phi / np.sqrt(np.einsum("ij,ik,kj->j", Phi, M, Phi))
    return 1.0 / mu, Phi


def chain_modes(model: mujoco.MjModel) -> ChainModes:
    """Elastic modes of the chain linearised about rest, from MuJoCo's own M and stiffness."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    nv = model.nv
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)
    K = np.zeros((nv, nv))
    for j in range(model.njnt):
        K[model.jnt_dofadr[j], model.jnt_dofadr[j]] = model.jnt_stiffness[j]
    lam, V = elastic_eig(M, np.diag(K)[3:])
    V = V * np.sign(V[3:].sum(axis=0) + 1e-300)    # sign: positive tip angle
    return ChainModes(omega=np.sqrt(np.maximum(lam, 0.0)), Phi=V, M=M, K=K)


def _mass_matrix(hb: HubBeam, n: int) -> np.ndarray:
    spec, *_ = _make_spec(hb, n, np.ones(n), angle_sensors=False)
    return chain_modes(_compile(spec)).M


# Calibration stops when every frequency matches to CAL_TOL in log(omega^2) (relative
# omega^2 error), which the condensed solver reaches at any link count in 2..400 (measured
# floor 1e-14..3e-13).  If round-off keeps it above that for max_iter iterations but below
# CAL_ACCEPT (5e-10 relative in omega: invisible in any printed or tested frequency), the
# result is accepted and the residual recorded in Chain.info.
CAL_TOL = 1e-12
CAL_ACCEPT = 1e-9




def calibrate(hb: HubBeam, n: int, target_omega: np.ndarray, *, tol=CAL_TOL, accept=CAL_ACCEPT,
              max_iter=40):
    """Hinge stiffnesses k_i = (EI/l) exp(x_i) so the chain's first N frequencies equal the target.

    Newton's method on x with the minimum-norm step (n hinges > N frequencies), using the
    exact eigenvalue sensitivity d(omega_k^2)/d k_i = phi_{k,i}^2 (K is diagonal in the
    hinge coordinates and the modes are mass-normalised).  The minimum-norm step keeps the
    stiffnesses as close to the plain rule EI/l as the N conditions allow; the exponential
    keeps them positive.

    Parameters
    ----------
    hb : the continuum hub-beam (SI).
    n : number of links (hinges).
    target_omega : (N,) target elastic frequencies [rad/s], N < n.
    tol, accept : max |log(omega_k^2 / target_k^2)| to stop at / to accept after max_iter.

    Returns
    -------
    k : (n,) hinge stiffnesses [N m/rad]; info : iterations and the final max log residual.

    Raises
    ------
    CalibrationError : one line naming ``mujoco.links`` when the residual stays above ``accept``.
    """
    ell, hinge, *_ = _segments(hb.L, n)
    k0 = np.full(n, hb.EI / ell)
    N = len(target_omega)
    M = _mass_matrix(hb, n)
    target = np.asarray(target_omega, dtype=float) ** 2
    x = np.zeros(n)
    best = (np.inf, None, 0)
    for it in range(max_iter):
        k = k0 * np.exp(x)
        lam, V = elastic_eig(M, k, N)
        res = np.log(target / lam)
        r = float(np.max(np.abs(res)))
        if not np.isfinite(r):
            break
        if r < best[0]:
            best = (r, k, it)
        if r < tol:
            break
        Vb = V[3:]
        Jac = (Vb**2).T * k / lam[:, None]          # d log(omega_k^2) / d x_i, (N, n)
        x = x + np.linalg.pinv(Jac) @ res
    r, k, it = best
    if not r < accept:
        raise CalibrationError(
            f"mujoco.links = {n}: the calibrated rule did not match the first {N} continuum "
            f"frequencies (max log residual {r:.2e} > {accept:g}); use mujoco.rule = 'plain' "
            f"or another link count in {LINKS_RANGE[0]}..{LINKS_RANGE[1]}")
    return k, {"iterations": it, "max_log_residual": r}


def modal_damping_matrix(cm: ChainModes, zeta: float) -> np.ndarray:
    """C_bb on hinge rates with Phi_e^T C Phi_e = diag(2 zeta omega) and C Phi_rigid = 0."""
    Pb = cm.Phi[3:]                                  # (n, n) hinge components of elastic modes
    Pinv = np.linalg.inv(Pb)
    C = Pinv.T @ np.diag(2.0 * zeta * cm.omega) @ Pinv
    return 0.5 * (C + C.T)


# build() results by their inputs (LRU): a sweep that varies only the controller reuses the
# calibrated chain.  Entries are never handed out: every call gets copies (see _copy_chain).
_CACHE: "OrderedDict[tuple, Chain]" = OrderedDict()
CACHE_SIZE = 16


_CAL_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()


def clear_cache() -> None:
    """Forget every chain and calibration cached by :func:`build`."""
    _CACHE.clear()
    _CAL_CACHE.clear()


def _calibrated(hb: HubBeam, n: int, target: np.ndarray):
    """:func:`calibrate`, cached by its inputs (structure, link count, target frequencies), so
    chains that differ only in devices, damping or timestep share one calibration."""
    key = (hb, n, tuple(np.asarray(target, dtype=float)))
    hit = _CAL_CACHE.get(key)
    if hit is None:
        hit = calibrate(hb, n, target)
        _CAL_CACHE[key] = hit
        while len(_CAL_CACHE) > CACHE_SIZE:
            _CAL_CACHE.popitem(last=False)
    else:
        _CAL_CACHE.move_to_end(key)
    return hit[0].copy(), dict(hit[1])


def _copy_chain(ch: Chain, name: str) -> Chain:
    """A chain whose mutable parts (spec, both models, arrays, info) are its own; its spec
    (what :func:`to_xml` writes) carries the model name ``name``."""
    import copy
    spec = ch.spec.copy()
    spec.modelname = name
    return replace(ch, spec=spec, model=copy.copy(ch.model),
                   sim_model=ch.model if ch.sim_model is None else copy.copy(ch.sim_model),
                   hinge_s=ch.hinge_s.copy(), stiffness=ch.stiffness.copy(),
                   plain_stiffness=ch.plain_stiffness.copy(), damping_matrix=ch.damping_matrix.copy(),
                   frequencies_hz=ch.frequencies_hz.copy(), target_hz=ch.target_hz.copy(),
                   info=copy.deepcopy(ch.info))


def add_rigid_devices(spec, n_act: int) -> None:
    """The actuators and hub sensors every chain has, in this order: motors T1, T2 (forces [N]
    at the mass-centre site ``cm``), T3 (torque [N m] on the hub) and Te_1..Te_n_act (torques at
    sites ``act_i``); sensors hub_x/y/theta position and velocity, ``cm`` position and linear
    velocity, and the ``tip`` site's position in the hub frame."""
    def site_motor(aname, site, gear):
        spec.add_actuator(name=aname, trntype=mujoco.mjtTrn.mjTRN_SITE, target=site, gear=gear)
    site_motor("T1", "cm", [1, 0, 0, 0, 0, 0])
    site_motor("T2", "cm", [0, 1, 0, 0, 0, 0])
    site_motor("T3", "hub", [0, 0, 0, 0, 0, 1])
    for i in range(1, n_act + 1):
        site_motor(f"Te_{i}", f"act_{i}", [0, 0, 0, 0, 0, 1])
    S = mujoco.mjtSensor
    J, SITE = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE
    for jn in ("hub_x", "hub_y", "hub_theta"):
        spec.add_sensor(name=f"{jn}_pos", type=S.mjSENS_JOINTPOS, objtype=J, objname=jn)
        spec.add_sensor(name=f"{jn}_vel", type=S.mjSENS_JOINTVEL, objtype=J, objname=jn)
    spec.add_sensor(name="cm_pos", type=S.mjSENS_FRAMEPOS, objtype=SITE, objname="cm")
    spec.add_sensor(name="cm_vel", type=S.mjSENS_FRAMELINVEL, objtype=SITE, objname="cm")
    spec.add_sensor(name="tip_pos_hub", type=S.mjSENS_FRAMEPOS, objtype=SITE, objname="tip",
                    reftype=SITE, refname="hub")


def build(scenario, *, links: int | None = None, rule: str | None = None,
          timestep: float | None = None, with_damping: bool = True,
          damping_form: str | None = None, tendon_factor: str = "ldl") -> Chain:
    """Build and compile the truth plant of a scenario (overrides for convergence studies).

    Parameters
    ----------
    scenario : mjslew.scenario.Scenario
    links, rule, timestep : overrides of ``mujoco.links``, ``mujoco.rule``, ``mujoco.timestep`` [s].
    with_damping : False builds the undamped chain.
    damping_form : "passive" (default under ``mujoco.integrator = "euler"``) or "tendons"
        (default, and the only form, under the implicit integrators, whose implicit damping
        needs it inside the model).
    tendon_factor : "ldl" (default) or "eigh" (the dense eigen form of v0.2, for comparisons).

    Returns
    -------
    Chain
        Fresh copies on every call: the calibration is cached by its inputs (the structure,
        link count, rule, modal targets, damping, devices, timestep, integrator), so a
        repeated call costs a few copies, and mutating one chain's model never reaches another.
    """
    if getattr(scenario, "is_vehicle", False):    # [[appendages]]: one chain per appendage
        from mjslew.model import vehicle as V
        mj = scenario.mujoco
        return V.build_chain(scenario.vehicle, links=links or mj.links, rule=rule or mj.rule,
                             n_modes=scenario.model.n_modes, n_el=scenario.model.n_elements,
                             act=scenario.stations("actuators"), sen=scenario.stations("sensors"),
                             timestep=mj.timestep if timestep is None else timestep,
                             integrator=mj.integrator, with_damping=with_damping, damping_form=damping_form)
    integ = scenario.mujoco.integrator
    form = damping_form or ("passive" if integ == "euler" else "tendons")
    if form not in DAMPING_FORMS:
        raise ValueError(f"damping_form = {form!r}: must be one of {', '.join(DAMPING_FORMS)}")
    if form == "passive" and integ != "euler":
        raise ValueError(f"damping_form = 'passive' needs mujoco.integrator = 'euler' (got {integ!r}): "
                         "an implicit integrator must see the damping inside the model")
    key = (HubBeam.from_scenario(scenario), links or scenario.mujoco.links, rule or scenario.mujoco.rule,
           timestep, with_damping, form, tendon_factor, scenario.beam.zeta,
           scenario.model.n_modes, scenario.model.n_elements, scenario.mujoco.timestep, integ,
           tuple(scenario.actuators.positions), tuple(scenario.sensors.positions))
    ch = _CACHE.get(key)
    if ch is None:
        ch = _build(scenario, links=links, rule=rule, timestep=timestep, with_damping=with_damping,
                    form=form, factor=tendon_factor)
        _CACHE[key] = ch
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return _copy_chain(ch, _model_name(scenario))


def _model_name(scenario) -> str:
    """The MJCF model name of a scenario's chain (not part of the cache key: sweep points
    named apart share one compiled chain)."""
    return f"mjslew_{scenario.name}"


def _build(scenario, *, links, rule, timestep, with_damping, form, factor) -> Chain:
    hb = HubBeam.from_scenario(scenario)
    n = links or scenario.mujoco.links
    rule = rule or scenario.mujoco.rule
    ell = hb.L / n
    target = continuum_modes(hb, scenario.model.n_modes, scenario.model.n_elements).omega
    info = {}
    if rule == "plain":
        k = np.full(n, hb.EI / ell)
    elif rule == "calibrated":
        k, info = _calibrated(hb, n, target)
    else:
        raise ValueError(f"mujoco.rule = {rule!r}: must be 'calibrated' or 'plain'")
    L = hb.L
    act_s = [p * L for p in scenario.actuators.positions]
    sen_s = [p * L for p in scenario.sensors.positions]
    spec, hinge, an, sn = _make_spec(hb, n, k, act_s=act_s, sen_s=sen_s, angle_sensors=False)
    cm = chain_modes(_compile(spec))
    C = modal_damping_matrix(cm, scenario.beam.zeta) if with_damping else None
    dt = timestep if timestep is not None else scenario.mujoco.timestep
    if not dt:
        dt = auto_timestep(cm.omega.max(), scenario.beam.zeta if with_damping else 0.0)
    common = dict(act_s=act_s, sen_s=sen_s, dt=dt, integrator=scenario.mujoco.integrator,
                  name=_model_name(scenario), factor=factor)
    spec, hinge, an, sn = _make_spec(hb, n, k, damping=C, **common)
    model = _compile(spec)
    sim_spec, *_ = _make_spec(hb, n, k, damping=C if form == "tendons" else None,
                              angle_sensors=False, **common)
    return Chain(spec=spec, model=model, hb=hb, links=n, rule=rule, hinge_s=hinge,
                 stiffness=k, plain_stiffness=np.full(n, hb.EI / ell),
                 damping_matrix=C if C is not None else np.zeros((n, n)),
                 frequencies_hz=cm.omega / (2 * np.pi), target_hz=target / (2 * np.pi),
                 timestep=dt, act_names=an, sen_names=sn, info=info,
                 sim_model=_compile(sim_spec), damping_form=form)


# The automatic step is also capped at AUTO_DT_MAX (the default output interval) so a very
# flexible beam, whose stiffest mode is slow, still gets its slew and its output resolved.
AUTO_DT_MAX = 0.005


def auto_timestep(omega_max: float, zeta: float = 0.0) -> float:
    """Automatic physics step [s]: 0.6 x the undamped explicit (semi-implicit Euler) stability
    limit 2/omega_max [rad/s], at most AUTO_DT_MAX, rounded down to 3 significant digits.

    With modal damping zeta (applied explicitly by the tendon dampers) the limit shrinks to
    2 (sqrt(1 + zeta^2) - zeta) / omega_max (Jury test of x'' + 2 zeta w x' + w^2 x = 0 under
    the scheme); the step is also kept below 0.9 x that, which binds only for zeta > ~0.4.
    """
    damped = 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta) / omega_max
    dt = min(0.6 * 2.0 / omega_max, 0.9 * damped, AUTO_DT_MAX)
    e = np.floor(np.log10(dt))
    return float(np.floor(dt / 10**(e - 2)) * 10**(e - 2))


def to_xml(chain: Chain) -> str:
    """The MJCF XML text of a built chain (what ``mjslew model`` writes).

    Parameters
    ----------
    chain : Chain
        From :func:`build`.

    Returns
    -------
    str
        ``chain.spec.to_xml()``: a self-contained model (SI units) that MuJoCo loads as is.
    """
    return chain.spec.to_xml()


def scene_xml(model_file: str) -> str:
    """A scene (lights, top-down camera, floor-free) that includes the generated spacecraft."""
    return f"""<mujoco model="mjslew scene">
  <include file="{model_file}"/>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.12 0.14 0.2" rgb2="0 0 0" width="64" height="64"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 30" dir="0 0 -1" directional="true"/>
    <camera name="top" pos="0 0 22" xyaxes="1 0 0 0 1 0" fovy="45"/>
  </worldbody>
</mujoco>
"""


def slope_mac(chain: Chain, ms) -> np.ndarray:
    """MAC between chain link angles and continuum secant slopes over each link, per mode.

    The chain's link i is rigid, so its angle relative to the hub (sum of inboard hinge
    angles) is compared with the continuum's mean slope over the same segment,
    (w(end) - w(start)) / length.
    """
    cm = chain_modes(chain.model)
    n = chain.links
    _, _, starts, ends = _segments(chain.hb.L, n)
    ang = np.cumsum(cm.Phi[3:], axis=0)                      # (n, modes): link_1..link_n angles
    secant = (ms.w(ends[1:]) - ms.w(starts[1:])) / (ends[1:] - starts[1:])[:, None]
    N = min(ms.N, ang.shape[1])
    a, b = ang[:, :N], secant[:, :N]
    return (np.sum(a * b, axis=0) ** 2) / (np.sum(a * a, axis=0) * np.sum(b * b, axis=0))


def rigid_properties(model: mujoco.MjModel):
    """Total mass and planar inertia about the mass centre of a compiled model at rest."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    m = model.body_mass[1:]
    x = data.xipos[1:]
    M = m.sum()
    c = (m[:, None] * x).sum(axis=0) / M
    Izz = 0.0
    for b in range(1, model.nbody):
        R = data.ximat[b].reshape(3, 3)
        Izz += (R @ np.diag(model.body_inertia[b]) @ R.T)[2, 2]
        Izz += model.body_mass[b] * np.sum((data.xipos[b, :2] - c[:2]) ** 2)
    return float(M), float(Izz), c
