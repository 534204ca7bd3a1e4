"""A hub with several appendages: description, continuum modes, quasimodal matrices, MuJoCo chain.

Geometry (hub frame, origin at the hub centre O_h): a rigid hub of mass m_h and inertia I_h
about O_h; appendage a leaves the hub radially at angle alpha_a from the point r_a e_a,
e_a = (cos alpha_a, sin alpha_a), with in-plane normal n_a = J e_a = (-sin alpha_a, cos alpha_a).
Along its arc length s in [0, L_a] it is a chain of uniform Euler-Bernoulli segments
(length, rho, EI), clamped to the hub at the root, carrying at s = L_a a tip body of mass
m_t (its mass centre at the tip point) and inertia J_t about the tip point.

Coordinates q = [X, Y, theta | w-dofs of appendage 1 | appendage 2 | ...]: hub-centre
translation, hub rotation and each appendage's deflection w_a(s) along n_a relative to the
hub frame.  First-order displacement of a point of appendage a (inextensible: its axial
motion is the hub's):

    eps1 = (X, Y) + [theta (r_a + s) + w_a(s)] n_a                                     (V1)

The derivation of every matrix is in ``docs/vehicle.md``; the paper's one-beam spacecraft
is the vehicle ``Vehicle.from_beam(...)``, whose matrices equal :mod:`mjslew.model.beam`'s and
:mod:`mjslew.model.quasimodal`'s to round-off (tested).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from mjslew.errors import ScenarioError

__all__ = ["Segment", "Appendage", "HubBody", "Vehicle", "MassProperties", "mass_properties",
           "NAME_CHARS", "validate", "VehicleFE", "VehicleModes", "assemble", "modes", "rigid_modes",
           "segment_dynamic_stiffness", "dynamic_stiffness", "count_below", "exact_frequencies",
           "tension", "centrifugal_load", "euler_stiffness", "centrifugal_matrices", "modal_zeta", "build", "quasimodal", "residual", "device",
           "VehicleChain", "build_chain", "calibrate_chain", "chain_frequencies", "chain_xml"]

# appendage names address devices ("px:0.25") and --set keys (appendages.px.tip_mass)
NAME_CHARS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-"


# --------------------------------------------------------------------------------------
# Description
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Segment:
    """One uniform Euler-Bernoulli section of an appendage (SI)."""
    length: float            # l   [m]      section length
    rho: float               # rho [kg/m]   mass per unit length
    EI: float                # EI  [N m^2]  bending stiffness


@dataclass(frozen=True)
class HubBody:
    """The rigid hub (SI)."""
    radius: float            # r   [m]      hub radius (default root offset of every appendage)
    mass: float              # m_h [kg]     hub mass
    inertia: float           # I_h [kg m^2] about the hub centre O_h


@dataclass(frozen=True)
class Appendage:
    """One appendage clamped radially to the hub (SI; angle in degrees as the scenario gives it)."""
    name: str                        # unique; addresses devices ("px:0.25") and outputs
    angle_deg: float                 # alpha_a [deg]  root direction in the hub frame
    radius: float                    # r_a [m]        root offset from the hub centre
    segments: tuple                  # (Segment, ...) from root to tip
    zeta: float = 0.01               # zeta_a [-]     modal damping (strain-energy weighted, docs/vehicle.md)
    tip_mass: float = 0.0            # m_t [kg]       at the tip point
    tip_inertia: float = 0.0         # J_t [kg m^2]   about the tip point

    @property
    def length(self) -> float:
        """L_a: total arc length [m]."""
        return float(sum(g.length for g in self.segments))

    @property
    def breaks(self) -> np.ndarray:
        """(n_seg + 1,) arc lengths of the segment ends [m], from 0 to L_a."""
        return np.concatenate([[0.0], np.cumsum([g.length for g in self.segments])])

    @property
    def beam_mass(self) -> float:
        """sum rho l over the segments [kg] (without the tip body)."""
        return float(sum(g.rho * g.length for g in self.segments))

    @property
    def mass(self) -> float:
        """m_a: beam plus tip mass [kg]."""
        return self.beam_mass + self.tip_mass

    @property
    def direction(self) -> np.ndarray:
        """e_a (2,): unit root direction in the hub frame (exact at multiples of 90 deg)."""
        return _unit(self.angle_deg)

    @property
    def normal(self) -> np.ndarray:
        """n_a = J e_a (2,): the direction of positive deflection w_a."""
        e = self.direction
        return np.array([-e[1], e[0]])

    def segment_at(self, s: float) -> int:
        """Index of the segment holding arc length s [m] (the tip belongs to the last)."""
        b = self.breaks
        return int(min(np.searchsorted(b, s, side="right") - 1, len(self.segments) - 1))


def _unit(angle_deg: float) -> np.ndarray:
    q, rem = divmod(float(angle_deg), 90.0)
    if rem == 0.0:                              # exact axes: no 1e-16 cross-talk at 90/180/270
        return np.array([(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][int(q) % 4])
    a = math.radians(angle_deg)
    return np.array([math.cos(a), math.sin(a)])


@dataclass(frozen=True)
class Vehicle:
    """A hub and its appendages: the whole structure both plants fly."""
    hub: HubBody
    appendages: tuple                # (Appendage, ...), at least one

    def __post_init__(self):
        validate(self)

    @property
    def n_app(self) -> int:
        """Number of appendages."""
        return len(self.appendages)

    def index(self, name: str) -> int:
        """Index of the appendage called ``name``; ScenarioError naming the known ones."""
        for i, a in enumerate(self.appendages):
            if a.name == name:
                return i
        raise ScenarioError(f"appendage {name!r}: no such appendage (have: "
                            f"{', '.join(a.name for a in self.appendages)})")

    @classmethod
    def from_beam(cls, radius: float, mass: float, inertia: float, length: float, rho: float,
                  EI: float, zeta: float = 0.01, *, name: str = "beam") -> "Vehicle":
        """The paper's shorthand: one uniform appendage at angle 0, rooted at the hub rim.

        Parameters
        ----------
        radius, mass, inertia : hub radius r [m], mass m_h [kg], inertia I_h about O_h [kg m^2].
        length, rho, EI : beam length L [m], mass per length [kg/m], stiffness [N m^2].
        zeta : modal damping of every elastic mode [-].
        name : the appendage's name (``"beam"``).

        Returns
        -------
        Vehicle
        """
        return cls(HubBody(float(radius), float(mass), float(inertia)),
                   (Appendage(name, 0.0, float(radius), (Segment(float(length), float(rho), float(EI)),),
                              zeta=float(zeta)),))

    @classmethod
    def from_scenario_beam(cls, s) -> "Vehicle":
        """:meth:`from_beam` of a scenario's ``[hub]`` and ``[beam]`` tables."""
        return cls.from_beam(s.hub.radius, s.hub.mass, s.hub.inertia, s.beam.length, s.beam.rho,
                             s.beam.EI, s.beam.zeta)

    @classmethod
    def from_dict(cls, hub: dict, appendages: list) -> "Vehicle":
        """A vehicle from the scenario's ``[hub]`` table and ``[[appendages]]`` array of tables.

        Parameters
        ----------
        hub : dict
            ``radius`` [m], ``mass`` [kg], ``inertia`` [kg m^2] about the hub centre.
        appendages : list of dict
            Each: ``name``, ``angle_deg`` [deg], optional ``radius`` [m] (default hub radius),
            ``zeta`` (default 0.01), ``tip_mass`` [kg] and ``tip_inertia`` [kg m^2] (default 0),
            and either ``segments = [{length, rho, EI}, ...]`` or ``length``, ``rho``, ``EI``.

        Returns
        -------
        Vehicle

        Raises
        ------
        ScenarioError
            One line naming the first bad key (``hub.mass``, ``appendages.px.tip_mass``,
            ``appendages.px.segments[2].EI``, ``appendages[3].name``, ...).
        """
        if not isinstance(hub, dict):
            raise ScenarioError(f"hub = {hub!r}: must be a table")
        _keys("hub", hub, ("radius", "mass", "inertia"), required=("radius", "mass", "inertia"))
        hb = HubBody(*(_num(f"hub.{k}", hub[k]) for k in ("radius", "mass", "inertia")))
        if not isinstance(appendages, (list, tuple)) or not appendages:
            raise ScenarioError(f"appendages = {appendages!r}: must be a non-empty array of tables "
                                "([[appendages]])")
        apps, seen = [], set()
        for i, d in enumerate(appendages, start=1):
            if not isinstance(d, dict):
                raise ScenarioError(f"appendages[{i}] = {d!r}: must be a table")
            name = d.get("name")
            if not isinstance(name, str) or not name or any(ch not in NAME_CHARS for ch in name):
                raise ScenarioError(f"appendages[{i}].name = {name!r}: must be a non-empty string of "
                                    "letters, digits, '_' or '-'")
            if name in seen:
                raise ScenarioError(f"appendages[{i}].name = {name!r}: repeated (names must be unique)")
            seen.add(name)
            p = f"appendages.{name}"
            _keys(p, d, ("name", "angle_deg", "radius", "zeta", "tip_mass", "tip_inertia", "segments",
                         "length", "rho", "EI"), required=("angle_deg",))
            uni = [k for k in ("length", "rho", "EI") if k in d]
            if "segments" in d:
                if uni:
                    raise ScenarioError(f"{p}.{uni[0]}: give either segments or length/rho/EI, not both")
                segs = d["segments"]
                if not isinstance(segs, (list, tuple)) or not segs:
                    raise ScenarioError(f"{p}.segments = {segs!r}: must be a non-empty array of "
                                        "{ length, rho, EI } tables")
                seg_list = []
                for j, g in enumerate(segs, start=1):
                    q = f"{p}.segments[{j}]"
                    if not isinstance(g, dict):
                        raise ScenarioError(f"{q} = {g!r}: must be a table {{ length, rho, EI }}")
                    _keys(q, g, ("length", "rho", "EI"), required=("length", "rho", "EI"))
                    seg_list.append(Segment(*(_num(f"{q}.{k}", g[k]) for k in ("length", "rho", "EI"))))
            else:
                if len(uni) < 3:
                    missing = [k for k in ("length", "rho", "EI") if k not in d][0]
                    raise ScenarioError(f"{p}.{missing}: missing (give segments or length, rho and EI)")
                seg_list = [Segment(*(_num(f"{p}.{k}", d[k]) for k in ("length", "rho", "EI")))]
            apps.append(Appendage(
                name=name, angle_deg=_num(f"{p}.angle_deg", d["angle_deg"]),
                radius=_num(f"{p}.radius", d.get("radius", hb.radius)), segments=tuple(seg_list),
                zeta=_num(f"{p}.zeta", d.get("zeta", 0.01)),
                tip_mass=_num(f"{p}.tip_mass", d.get("tip_mass", 0.0)),
                tip_inertia=_num(f"{p}.tip_inertia", d.get("tip_inertia", 0.0))))
        return cls(hb, tuple(apps))


def _num(key, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{key} = {v!r}: must be a number")
    return float(v)


def _keys(prefix, d, allowed, required=()):
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"{prefix}.{k}: unknown key (allowed here: {', '.join(allowed)})")
    for k in required:
        if k not in d:
            raise ScenarioError(f"{prefix}.{k}: missing (required)")


def _pos(key, v):
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError(f"{key} = {v!r}: must be a finite number > 0")


def _nonneg(key, v):
    if not (math.isfinite(v) and v >= 0):
        raise ScenarioError(f"{key} = {v!r}: must be a finite number >= 0")


MAX_APPENDAGES = 16          # appendages a vehicle may have (the coupled FE eigen-solution's cost)


def validate(v: Vehicle) -> Vehicle:
    """Check every value of a vehicle; raise :class:`ScenarioError` naming the first bad key.

    Parameters
    ----------
    v : Vehicle

    Returns
    -------
    Vehicle
        ``v`` itself.
    """
    h = v.hub
    _nonneg("hub.radius", h.radius)
    _pos("hub.mass", h.mass)
    _pos("hub.inertia", h.inertia)
    # A hub whose mass lies within radius r cannot have more inertia than a ring, m r^2.
    if h.radius > 0 and h.inertia > h.mass * h.radius**2 * (1 + 1e-12):
        raise ScenarioError(
            f"hub.inertia = {h.inertia!r}: unsatisfiable for a hub of mass {h.mass!r} kg "
            f"within radius {h.radius!r} m (must be <= m r^2 = {h.mass * h.radius**2:.6g})")
    if not v.appendages:
        raise ScenarioError("appendages = []: needs at least one appendage")
    if len(v.appendages) > MAX_APPENDAGES:
        raise ScenarioError(f"appendages: {len(v.appendages)} given, at most {MAX_APPENDAGES} (the coupled "
                            "free-free eigen-solution grows with the cube of all appendages' elements: "
                            f"{len(v.appendages)} x 40 elements took over 20 s here)")
    names = set()
    for a in v.appendages:
        p = f"appendages.{a.name}"
        if a.name in names:
            raise ScenarioError(f"{p}.name = {a.name!r}: repeated (names must be unique)")
        names.add(a.name)
        if not math.isfinite(a.angle_deg) or abs(a.angle_deg) > 360.0:
            raise ScenarioError(f"{p}.angle_deg = {a.angle_deg!r}: must lie in [-360, 360]")
        _nonneg(f"{p}.radius", a.radius)
        if not (0 <= a.zeta < 1):
            raise ScenarioError(f"{p}.zeta = {a.zeta!r}: must lie in [0, 1)")
        _nonneg(f"{p}.tip_mass", a.tip_mass)
        _nonneg(f"{p}.tip_inertia", a.tip_inertia)
        if not a.segments:
            raise ScenarioError(f"{p}.segments = []: needs at least one segment")
        for j, g in enumerate(a.segments, start=1):
            q = f"{p}.segments[{j}]" if len(a.segments) > 1 else p
            _pos(f"{q}.length", g.length)
            _pos(f"{q}.rho", g.rho)
            _pos(f"{q}.EI", g.EI)
    return v


# --------------------------------------------------------------------------------------
# Mass properties: the one place they are computed (both plants and the model use this)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MassProperties:
    """Rigid-body properties of the undeformed vehicle (hub frame, SI)."""
    M: float                 # total mass [kg]
    c: np.ndarray            # (2,) mass centre C from the hub centre O_h [m]
    I_O: float               # inertia about O_h [kg m^2]
    I_C: float               # inertia about C [kg m^2]

    @property
    def d(self) -> float:
        """|c|: distance of the mass centre from the hub centre [m]."""
        return float(np.hypot(*self.c))


def mass_properties(v: Vehicle) -> MassProperties:
    """Total mass, mass centre and inertias of the undeformed vehicle.

    Each appendage is a line mass (its cross-section inertia neglected, as in
    :func:`mjslew.model.massprops.mass_properties`, which this equals for one beam) plus its
    tip body: m_a = sum rho l + m_t, first moment
    S_a = sum rho [(r_a + s)^2 / 2] + m_t (r_a + L_a) along e_a, second moment
    sum rho [(r_a + s)^3 / 3] + m_t (r_a + L_a)^2 + J_t about O_h.

    Parameters
    ----------
    v : Vehicle

    Returns
    -------
    MassProperties
        M [kg], c (2,) [m], I_O and I_C = I_O - M |c|^2 [kg m^2].
    """
    M = v.hub.mass
    S = np.zeros(2)
    I_O = v.hub.inertia
    for a in v.appendages:
        b = a.breaks
        x0, x1 = a.radius + b[:-1], a.radius + b[1:]
        rho = np.array([g.rho for g in a.segments])
        tip = a.radius + a.length
        M += float(np.sum(rho * (x1 - x0))) + a.tip_mass
        S += (float(np.sum(rho * (x1**2 - x0**2))) / 2.0 + a.tip_mass * tip) * a.direction
        I_O += float(np.sum(rho * (x1**3 - x0**3))) / 3.0 + a.tip_mass * tip**2 + a.tip_inertia
    c = S / M
    return MassProperties(M=M, c=c, I_O=I_O, I_C=I_O - M * float(c @ c))


# --------------------------------------------------------------------------------------
# Continuum model, method 1: Hermite-cubic finite elements (what the quasimodal model uses)
# --------------------------------------------------------------------------------------

IX, IY, ITH = 0, 1, 2   # hub dofs


def _hermite(xi, h):
    from mjslew.model.beam import hermite
    return hermite(xi, h)


@dataclass(frozen=True)
class VehicleFE:
    """Consistent-mass FE model of the free-free vehicle in the coordinates of (V1).

    Appendage a has elements on every segment (nodes at the segment ends) and dofs
    (w, w') at its non-root nodes, in ``slice(offset[a], offset[a] + 2 n_el[a])``.
    """
    vehicle: Vehicle
    nodes: tuple             # per appendage: (n_el_a + 1,) node arc lengths [m]
    offset: tuple            # per appendage: index of its first dof
    el_seg: tuple            # per appendage: (n_el_a,) segment index of each element
    M: np.ndarray            # (n, n) consistent mass matrix
    K: np.ndarray            # (n, n) bending stiffness (zero on the hub dofs)
    n_el_arg: int = 40       # elements per appendage asked of assemble()

    @property
    def n(self) -> int:
        """Number of coordinates: 3 hub dofs plus 2 per non-root node."""
        return self.M.shape[0]

    def n_el(self, a: int) -> int:
        """Number of elements of appendage a."""
        return len(self.nodes[a]) - 1

    def element_dofs(self, a: int, e: int) -> np.ndarray:
        """Global indices of (w_a, w'_a, w_b, w'_b) of element e of appendage a (-1: root)."""
        o = self.offset[a]
        left = [-1, -1] if e == 0 else [o + 2 * (e - 1), o + 2 * (e - 1) + 1]
        return np.array(left + [o + 2 * e, o + 2 * e + 1])

    def locate(self, a: int, s):
        """Element indices and local xi in [0, 1] of arc lengths s [m] on appendage a."""
        nd = self.nodes[a]
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, nd[-1])
        e = np.clip(np.searchsorted(nd, s, side="right") - 1, 0, len(nd) - 2)
        return e, (s - nd[e]) / (nd[e + 1] - nd[e])

    def shape_rows(self, a: int, s, deriv: int = 0) -> np.ndarray:
        """Rows R (len(s), n) with R @ q = w_a^(deriv)(s): deflection relative to the hub."""
        e, xi = self.locate(a, s)
        nd = self.nodes[a]
        out = np.zeros((len(e), self.n))
        for i, (ei, x) in enumerate(zip(e, xi)):
            Ni = _hermite([x], nd[ei + 1] - nd[ei])[deriv][0]
            for dof, val in zip(self.element_dofs(a, ei), Ni):
                if dof >= 0:
                    out[i, dof] += val
        return out

    def normal_rows(self, a: int, s) -> np.ndarray:
        """Rows with R @ q = theta (r_a + s) + w_a(s): the displacement along n_a less the hub's."""
        R = self.shape_rows(a, s)
        R[:, ITH] += self.vehicle.appendages[a].radius + np.atleast_1d(np.asarray(s, dtype=float))
        return R

    def point_rows(self, a: int, s) -> tuple:
        """(P_x, P_y), each (len(s), n): eps1 = (P_x q, P_y q) of (V1) at stations s of appendage a."""
        Rn = self.normal_rows(a, s)
        nx, ny = self.vehicle.appendages[a].normal
        Px, Py = nx * Rn, ny * Rn
        Px[:, IX] += 1.0
        Py[:, IY] += 1.0
        return Px, Py

    def angle_rows(self, a: int, s) -> np.ndarray:
        """Rows with R @ q = theta + w_a'(s): the section's rotation [rad]."""
        R = self.shape_rows(a, s, 1)
        R[:, ITH] += 1.0
        return R

    def quad_points(self, a: int, n_gauss: int = 6):
        """Gauss points of appendage a: (s (k,), weight x length (k,), rho (k,), element (k,))."""
        from mjslew.model.beam import gauss
        xg, wg = gauss(n_gauss)
        nd = self.nodes[a]
        h = np.diff(nd)
        s = (nd[:-1, None] + xg[None, :] * h[:, None]).ravel()
        w = (wg[None, :] * h[:, None]).ravel()
        rho = np.repeat([self.vehicle.appendages[a].segments[g].rho for g in self.el_seg[a]], len(xg))
        return s, w, rho, np.repeat(np.arange(len(h)), len(xg))


def _mesh(app: Appendage, n_el: int):
    """Nodes with the segment ends among them: segment j gets max(1, round(n_el l_j / L)) elements."""
    nodes, el_seg = [0.0], []
    b = app.breaks
    for j, g in enumerate(app.segments):
        k = max(1, int(round(n_el * g.length / app.length)))
        nodes += list(b[j] + g.length * np.arange(1, k + 1) / k)
        el_seg += [j] * k
    nodes = np.array(nodes)
    nodes[-1] = b[-1]
    return nodes, np.array(el_seg)


def assemble(v: Vehicle, n_el: int = 40) -> VehicleFE:
    """Consistent-mass Hermite-cubic FE model of the free-free vehicle.

    Parameters
    ----------
    v : Vehicle
    n_el : int
        Elements per appendage (distributed over its segments by length, at least one each).

    Returns
    -------
    VehicleFE
        M = int |eps1|^2 dm over hub, appendages and tip bodies (tip rotary inertia on
        theta + w'(L)); K = sum int EI w''^2 ds.
    """
    if n_el < 1:
        raise ValueError(f"n_el = {n_el}: must be >= 1")
    nodes, offs, segs = [], [], []
    o = 3
    for a in v.appendages:
        nd, es = _mesh(a, n_el)
        nodes.append(nd)
        segs.append(es)
        offs.append(o)
        o += 2 * (len(nd) - 1)
    n = o
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    fe = VehicleFE(v, tuple(nodes), tuple(offs), tuple(segs), M, K, int(n_el))
    M[IX, IX] += v.hub.mass
    M[IY, IY] += v.hub.mass
    M[ITH, ITH] += v.hub.inertia
    from mjslew.model.beam import gauss
    xg, wg = gauss(6)
    for ia, a in enumerate(v.appendages):
        s, w, rho, _ = fe.quad_points(ia)
        Px, Py = fe.point_rows(ia, s)
        M += (Px.T * (rho * w)) @ Px + (Py.T * (rho * w)) @ Py
        L = a.length
        Px, Py = fe.point_rows(ia, [L])
        M += a.tip_mass * (Px.T @ Px + Py.T @ Py)
        r = fe.angle_rows(ia, [L])
        M += a.tip_inertia * (r.T @ r)
        nd = nodes[ia]
        for e in range(len(nd) - 1):
            h = nd[e + 1] - nd[e]
            ddN = _hermite(xg, h)[2]
            ke = a.segments[segs[ia][e]].EI * (ddN.T * wg) @ ddN * h
            dofs = fe.element_dofs(ia, e)
            keep = dofs >= 0
            K[np.ix_(dofs[keep], dofs[keep])] += ke[np.ix_(keep, keep)]
    return fe


@dataclass(frozen=True)
class VehicleModes:
    """Mass-normalised modes of the nonmaneuvering vehicle (the FE model's).

    ``Phi_rigid`` (n, 3): x, y translation, rotation about the mass centre C.
    ``Phi`` (n, N): elastic modes by frequency; each signed so that the largest tip
    deflection (first appendage on a tie within 1e-6) is positive.
    """
    fe: VehicleFE
    omega: np.ndarray        # (N,) elastic natural frequencies [rad/s]
    Phi: np.ndarray          # (n, N) Phi^T M Phi = I
    Phi_rigid: np.ndarray    # (n, 3)
    mass: MassProperties

    @property
    def hz(self) -> np.ndarray:
        """(N,) elastic natural frequencies [Hz]."""
        return self.omega / (2 * np.pi)

    @property
    def N(self) -> int:
        """Number of elastic modes."""
        return len(self.omega)

    @property
    def psi(self) -> np.ndarray:
        """(N,) hub rotation in each elastic mode [rad kg^-1/2] (the paper's E_3)."""
        return self.Phi[ITH]

    def w(self, a: int, s) -> np.ndarray:
        """(len(s), N) deflection of appendage a relative to the hub frame [m kg^-1/2]."""
        return self.fe.shape_rows(a, s, 0) @ self.Phi

    def slope(self, a: int, s) -> np.ndarray:
        """(len(s), N) slope w_a'(s) relative to the hub frame [rad kg^-1/2]."""
        return self.fe.shape_rows(a, s, 1) @ self.Phi

    def truncate(self, N: int) -> "VehicleModes":
        """The first ``N`` elastic modes (same FE model and rigid modes)."""
        return VehicleModes(self.fe, self.omega[:N], self.Phi[:, :N], self.Phi_rigid, self.mass)

    def strain_energy_fractions(self) -> np.ndarray:
        """(n_app, N) share of each mode's strain energy 1/2 phi^T K phi held by each appendage."""
        fe = self.fe
        out = np.zeros((fe.vehicle.n_app, self.N))
        for a in range(fe.vehicle.n_app):
            sl = slice(fe.offset[a], fe.offset[a] + 2 * fe.n_el(a))
            P = self.Phi[sl]
            out[a] = np.einsum("ij,ik,kj->j", P, fe.K[sl, sl], P)
        return out / out.sum(axis=0)


def rigid_modes(fe: VehicleFE, mp: MassProperties) -> np.ndarray:
    """(n, 3) rigid modes: x, y translation and rotation about C, each with phi^T M phi = 1.

    A rotation theta about C moves the hub centre by theta J (O_h - C) = theta (c_y, -c_x).
    """
    R = np.zeros((fe.n, 3))
    R[IX, 0] = R[IY, 1] = 1.0 / np.sqrt(mp.M)
    R[IX, 2], R[IY, 2], R[ITH, 2] = mp.c[1], -mp.c[0], 1.0
    R[:, 2] /= np.sqrt(R[:, 2] @ fe.M @ R[:, 2])
    return R


def modes(v: Vehicle, n_modes: int = 7, n_el: int = 40) -> VehicleModes:
    """Free-free eigen-solution of the FE model: three rigid modes and ``n_modes`` elastic ones.

    The hub dofs carry no stiffness, so they are condensed out exactly (an elastic mode has
    zero linear and angular momentum: M_rr q_r + M_rw q_w = 0), leaving
    K_ww q_w = omega^2 (M_ww - M_wr M_rr^-1 M_rw) q_w with no zero eigenvalues to drop.

    Parameters
    ----------
    v : Vehicle
    n_modes : int
        Elastic modes to return.
    n_el : int
        Elements per appendage.

    Returns
    -------
    VehicleModes
    """
    import scipy.linalg
    fe = assemble(v, n_el)
    mp = mass_properties(v)
    M, K = fe.M, fe.K
    Mrr, Mrw, Mww = M[:3, :3], M[:3, 3:], M[3:, 3:]
    Rq = np.linalg.solve(Mrr, Mrw)
    Mc = Mww - Mrw.T @ Rq
    if n_modes > fe.n - 3:
        raise ValueError(f"n_el = {n_el} gives only {fe.n - 3} elastic modes; need {n_modes}")
    # compliance form: with K_ww = L L^T, L^-1 M_c L^-T y = omega^-2 y; the low modes are its
    # largest eigenvalues, accurate to round-off relative to the largest (the stiffness form
    # loses ~eps omega_max^2 / omega_1^2 on the first mode: 1.6e-9 for the paper's 40 elements)
    Lk = np.linalg.cholesky(K[3:, 3:])
    A = scipy.linalg.solve_triangular(Lk, scipy.linalg.solve_triangular(Lk, Mc, lower=True).T, lower=True)
    m = fe.n - 3
    mu, Y = scipy.linalg.eigh(0.5 * (A + A.T), subset_by_index=[m - n_modes, m - 1])
    mu, Y = mu[::-1], Y[:, ::-1]
    lam = 1.0 / mu
    W = scipy.linalg.solve_triangular(Lk.T, Y, lower=False)
    Phi = np.vstack([-Rq @ W, W])
    Phi /= np.sqrt(np.einsum("ij,ik,kj->j", Phi, M, Phi))
    tips = np.array([fe.shape_rows(a, [app.length])[0] @ Phi for a, app in enumerate(v.appendages)])
    big = np.abs(tips).max(axis=0)
    first = np.argmax(np.abs(tips) >= (1 - 1e-6) * big, axis=0)
    Phi *= np.where(tips[first, np.arange(n_modes)] < 0, -1.0, 1.0)
    return VehicleModes(fe=fe, omega=np.sqrt(np.maximum(lam, 0.0)), Phi=Phi,
                        Phi_rigid=rigid_modes(fe, mp), mass=mp)


# --------------------------------------------------------------------------------------
# Continuum model, method 2: exact dynamic stiffness with the Wittrick-Williams count
# --------------------------------------------------------------------------------------

def _basis(beta: float, h: float):
    """Values and first three derivatives at x = 0 and x = h of four solutions of
    u'''' = beta^4 u on [0, h]: (D0, Dh), each (4 derivatives, 4 functions).

    beta h >= 1: e^{-beta x}, e^{beta (x - h)}, cos, sin (bounded, well conditioned).
    beta h < 1: the Krylov functions S, T/b, U/b^2, V/b^3 (series of positive terms; they
    tend to 1, x, x^2/2, x^3/6 as beta -> 0, so nothing cancels at low frequency).
    """
    mu = beta * h
    if mu >= 1.0:
        e = math.exp(-mu)
        c, sn = math.cos(mu), math.sin(mu)
        def at(xi_is_h):
            e1, e2 = (e, 1.0) if xi_is_h else (1.0, e)
            cc, ss = (c, sn) if xi_is_h else (1.0, 0.0)
            trig = [(cc, ss), (-ss, cc), (-cc, -ss), (ss, -cc)]
            return np.array([[(-beta) ** k * e1, beta**k * e2, beta**k * trig[k][0], beta**k * trig[k][1]]
                             for k in range(4)])
        return at(False), at(True)
    # f_j(x) = sum_k beta^{4k} x^{4k+j} / (4k+j)!,  f_j' = f_{j-1} (j >= 1), f_0' = beta^4 f_3
    b4 = beta**4
    def f(j, x):
        tot, k = 0.0, 0
        while True:
            term = b4**k * x ** (4 * k + j) / math.factorial(4 * k + j)
            tot += term
            if k > 2 and abs(term) <= 1e-18 * abs(tot):
                return tot
            k += 1
    def at(x):
        vals = np.array([f(j, x) for j in range(4)])
        rows = [vals]
        for _ in range(3):
            v = rows[-1]
            rows.append(np.array([b4 * v[3], v[0], v[1], v[2]]))
        return np.array(rows)
    return at(0.0), at(h)


def segment_dynamic_stiffness(EI: float, rho: float, h: float, omega: float) -> np.ndarray:
    """Exact 4x4 dynamic stiffness of a uniform Euler-Bernoulli segment.

    Nodal forces f = D(omega) d for end dofs d = (u(0), u'(0), u(h), u'(h)), with
    f = (EI u'''(0), -EI u''(0), -EI u'''(h), EI u''(h)) (the work-conjugate end loads of
    int EI u'' du'' - omega^2 int rho u du).  At omega = 0 it is the static stiffness
    EI / h^3 [[12, 6h, -12, 6h], ...].

    Parameters
    ----------
    EI : bending stiffness [N m^2]; rho : mass per length [kg/m]; h : length [m];
    omega : circular frequency [rad/s].

    Returns
    -------
    (4, 4) ndarray, symmetric [N/m, N, N m].
    """
    beta = (rho * omega**2 / EI) ** 0.25
    D0, Dh = _basis(beta, h)
    A = np.array([D0[0], D0[1], Dh[0], Dh[1]])
    B = EI * np.array([D0[3], -D0[2], -Dh[3], Dh[2]])
    D = np.linalg.solve(A.T, B.T).T                  # B A^-1
    return 0.5 * (D + D.T)


def _j0_clamped(mu: float) -> int:
    """Clamped-clamped eigenvalues of a segment below mu = beta h (Wittrick-Williams):
    i - (1 - (-1)^i sgn(1 - cosh mu cos mu)) / 2, i = floor(mu / pi); the sign evaluated
    as sgn(e^-mu - cos mu (1 + e^-2mu) / 2), which does not overflow."""
    i = int(mu // math.pi)
    g = math.exp(-mu) - math.cos(mu) * 0.5 * (1.0 + math.exp(-2.0 * mu))
    sg = 0.0 if g == 0.0 else math.copysign(1.0, g)
    return int(round(i - 0.5 * (1.0 - (-1) ** i * sg)))


def dynamic_stiffness(v: Vehicle, omega: float):
    """Exact dynamic stiffness of the whole vehicle at omega and its clamped-segment count.

    Nodes: the hub (X, Y, theta) and (u, u') of the total transverse displacement
    u = (X, Y).n_a + theta (r_a + s) + w_a at every segment end but the roots, which are
    slaved to the hub (u = (X, Y).n_a + r_a theta, u' = theta).  Lumped: -omega^2 times the
    hub's mass and inertia, each appendage's whole mass m_a on its axial motion (X, Y).e_a
    (inextensible), and the tip bodies (m_t on u(L), J_t on u'(L)).

    Parameters
    ----------
    v : Vehicle
    omega : circular frequency [rad/s]

    Returns
    -------
    Z : (n, n) ndarray
        Dynamic stiffness; Z(omega) x = 0 at a natural frequency.
    J0 : int
        Sum over segments of their clamped-clamped natural frequencies below omega.
    """
    n = 3 + 2 * sum(len(a.segments) for a in v.appendages)
    Z = np.zeros((n, n))
    w2 = omega * omega
    Z[IX, IX] = Z[IY, IY] = -w2 * v.hub.mass
    Z[ITH, ITH] = -w2 * v.hub.inertia
    J0 = 0
    o = 3
    for a in v.appendages:
        e, nrm = a.direction, a.normal
        Z[:2, :2] -= w2 * a.mass * np.outer(e, e)
        T_root = np.zeros((2, n))
        T_root[0, :2] = nrm
        T_root[0, ITH] = a.radius
        T_root[1, ITH] = 1.0
        left = T_root
        for g in a.segments:
            right = np.zeros((2, n))
            right[0, o], right[1, o + 1] = 1.0, 1.0
            T = np.vstack([left, right])              # (4, n): element dofs from global
            Z += T.T @ segment_dynamic_stiffness(g.EI, g.rho, g.length, omega) @ T
            J0 += _j0_clamped((g.rho * w2 / g.EI) ** 0.25 * g.length)
            left = right
            o += 2
        Z[o - 2, o - 2] -= w2 * a.tip_mass
        Z[o - 1, o - 1] -= w2 * a.tip_inertia
    return Z, J0


def count_below(v: Vehicle, omega: float) -> int:
    """Wittrick-Williams: number of natural frequencies (rigid modes included) below omega.

    J(omega) = J0 + s{Z(omega)}, s the number of negative eigenvalues of the exact dynamic
    stiffness; the three rigid modes (at 0) count for any omega > 0.
    """
    import scipy.linalg
    Z, J0 = dynamic_stiffness(v, omega)
    # Sylvester: the inertia of Z is that of D in Z = L D L^T (Bunch-Kaufman, 1x1 / 2x2 blocks);
    # unlike eigvalsh it stays exact for a graded Z (a hub 1e12 x heavier than a segment)
    _, D, _ = scipy.linalg.ldl(Z, lower=True)
    neg, i, n = 0, 0, len(D)
    while i < n:
        if i + 1 < n and D[i + 1, i] != 0.0:
            neg += int(np.sum(np.linalg.eigvalsh(D[i:i + 2, i:i + 2]) < 0.0))
            i += 2
        else:
            neg += int(D[i, i] < 0.0)
            i += 1
    return J0 + neg


def exact_frequencies(v: Vehicle, n_modes: int = 7, *, rtol: float = 1e-14) -> np.ndarray:
    """First ``n_modes`` elastic natural frequencies [rad/s], exact for Euler-Bernoulli segments.

    Bisection on the Wittrick-Williams count (:func:`count_below`): no root is missed, a
    repeated frequency comes out repeated (e.g. four identical appendages), and the hub
    may stand still in a mode (where a determinant has a pole, not a root).

    Parameters
    ----------
    v : Vehicle
    n_modes : int
        How many elastic frequencies.
    rtol : float
        Relative width of the final bracket.

    Returns
    -------
    (n_modes,) ndarray [rad/s], ascending.
    """
    # a bracket: the lowest clamped-segment frequency scale, doubled until enough modes lie below
    hi = 0.1 * min((g.EI / g.rho) ** 0.5 / a.length**2 for a in v.appendages for g in a.segments)
    while count_below(v, hi) < 3 + n_modes:
        hi *= 2.0
    out = []
    for k in range(1, n_modes + 1):
        a, b = 0.0, hi
        while b - a > rtol * b:
            m = 0.5 * (a + b)
            if count_below(v, m) >= 3 + k:
                b = m
            else:
                a = m
        out.append(0.5 * (a + b))
    return np.array(out)


# --------------------------------------------------------------------------------------
# Quasimodal model of a vehicle: eqs. (1)-(4) of the paper, derivation in docs/vehicle.md
# --------------------------------------------------------------------------------------

def _X0(v: Vehicle, mp: MassProperties, a: int, s):
    """X0_a(s) = (r_a + s) - c.e_a: distance along e_a of station s from the mass centre [m]."""
    app = v.appendages[a]
    return app.radius + np.asarray(s, dtype=float) - float(mp.c @ app.direction)


def tension(v: Vehicle, a: int, s, mp: MassProperties | None = None):
    """Centrifugal tension per unit Omega^2 of appendage a spinning about the mass centre C.

    T_a(s) = int_s^L rho X0_a ds' + m_t X0_a(L_a)  [N s^2 = kg m]: the beam outboard of s
    and the tip body, each pulled outward by its distance from C (negative: compression,
    where the appendage root lies on the far side of C).

    Parameters
    ----------
    v : Vehicle; a : appendage index; s : arc lengths [m]; mp : its mass properties (computed if None).

    Returns
    -------
    ndarray like s [kg m].
    """
    mp = mass_properties(v) if mp is None else mp
    app = v.appendages[a]
    s = np.atleast_1d(np.asarray(s, dtype=float))
    b = app.breaks
    x0 = app.radius - float(mp.c @ app.direction)
    out = np.full(s.shape, app.tip_mass * (x0 + app.length))
    for j, g in enumerate(app.segments):
        lo = np.clip(s, b[j], b[j + 1])          # the part of segment j outboard of s
        out += g.rho * ((x0 * (b[j + 1] - lo)) + 0.5 * (b[j + 1] ** 2 - lo**2))
    return out


def centrifugal_load(ms: VehicleModes) -> np.ndarray:
    """(n,) Psi_c with Psi_c . q = int rho0 . eps1(q) dm: the first-order part of 1/2 int |rho|^2.

    In the rotating frame it is a load Omega0^2 Psi_c on the structure (the centrifugal
    force's component across each appendage, -Omega0^2 (c . n_a) per unit mass, where the
    appendage's line misses the mass centre C).  It vanishes on the rigid modes, and on the
    elastic ones when every appendage points through C (the paper's beam, collinear pairs).
    """
    fe, v, mp = ms.fe, ms.fe.vehicle, ms.mass
    c = mp.c
    Psi = np.zeros(fe.n)
    Psi[IX] -= v.hub.mass * c[0]                 # hub: int ((X, Y) + theta J p) . (p - c) dm
    Psi[IY] -= v.hub.mass * c[1]
    for ia, app in enumerate(v.appendages):
        s, wq, rho, _ = fe.quad_points(ia)
        ss = np.concatenate([s, [app.length]])
        dm = np.concatenate([rho * wq, [app.tip_mass]])
        Px, Py = fe.point_rows(ia, ss)
        p0 = (app.radius + ss)[:, None] * app.direction[None, :] - c[None, :]
        Psi += Px.T @ (dm * p0[:, 0]) + Py.T @ (dm * p0[:, 1])
    return Psi


def euler_stiffness(ms: VehicleModes) -> np.ndarray:
    """(n, n) K_E with q^T K_E q = 2 int eps2(q) . J rho0 dm: the Euler force's geometric stiffness.

    In the rotating frame the Euler force -Omega0' J rho pulls along appendage a by
    -Omega0' (n_a . c) per unit mass wherever its line misses the mass centre C; from the
    term Omega0 int eps2' . J rho0 dm of the kinetic energy the equations gain
    + Omega0' K_E q (docs/vehicle.md, (V8)):

        q^T K_E q = -sum_a (n_a . c) [2 theta int w_a dm + int m_a^out(s) w_a'(s)^2 ds]

    with m_a^out(s) the appendage mass outboard of s (tip body included).  Zero for
    collinear appendages through C (the paper's beam), where n_a . c = 0.
    """
    fe, v, mp = ms.fe, ms.fe.vehicle, ms.mass
    n = fe.n
    KE = np.zeros((n, n))
    eth = np.zeros(n)
    eth[ITH] = 1.0
    for ia, app in enumerate(v.appendages):
        nc = float(app.normal @ mp.c)
        if nc == 0.0:
            continue
        s, wq, rho, _ = fe.quad_points(ia)
        ss = np.concatenate([s, [app.length]])
        dm = np.concatenate([rho * wq, [app.tip_mass]])
        mw = fe.shape_rows(ia, ss).T @ dm                     # int w_a dm
        KE -= nc * (np.outer(eth, mw) + np.outer(mw, eth))
        dW = fe.shape_rows(ia, s, 1)
        b = app.breaks
        m_out = np.full(s.shape, app.tip_mass)
        for j, g in enumerate(app.segments):
            m_out += g.rho * (b[j + 1] - np.clip(s, b[j], b[j + 1]))
        KE -= nc * ((dW.T * (m_out * wq)) @ dW)
    return KE


def centrifugal_matrices(ms: VehicleModes):
    """FE-coordinate matrices G, K_c and the inertial load Psi_in of eq. (Q2) for a vehicle.

    G = int (P_y P_x^T - P_x P_y^T) dm (skew; a rigid tip body adds nothing),
    q^T K_c q = -2 int rho0 . eps2 dm
              = (I_C - sum J_t) theta^2 + sum_a [2 theta int X0_a w_a dm + int T_a w_a'^2 ds
                + J_t (theta + w_a'(L))^2],
    Psi_in . q = int eps1 . J rho0 dm (tip bodies: + J_t (theta + w_a'(L))).

    Parameters
    ----------
    ms : VehicleModes

    Returns
    -------
    G : (n, n); Kc : (n, n); Psi_in : (n,)
    """
    fe, v, mp = ms.fe, ms.fe.vehicle, ms.mass
    n = fe.n
    c = mp.c
    G = np.zeros((n, n))
    Kc = np.zeros((n, n))
    Psi = np.zeros(n)
    eth = np.zeros(n)
    eth[ITH] = 1.0
    # hub: int p dm = 0 about its own centre
    G[IY, IX] += v.hub.mass
    G[IX, IY] -= v.hub.mass
    Psi[IX] += v.hub.mass * c[1]
    Psi[IY] -= v.hub.mass * c[0]
    Psi[ITH] += v.hub.inertia
    Kc[ITH, ITH] += mp.I_C - sum(a.tip_inertia for a in v.appendages)
    for ia, app in enumerate(v.appendages):
        s, wq, rho, _ = fe.quad_points(ia)
        L = app.length
        # stations: the Gauss points with dm = rho w, and the tip point with dm = m_t
        ss = np.concatenate([s, [L]])
        dm = np.concatenate([rho * wq, [app.tip_mass]])
        Px, Py = fe.point_rows(ia, ss)
        G += (Py.T * dm) @ Px - (Px.T * dm) @ Py
        p0 = (app.radius + ss)[:, None] * app.direction[None, :] - c[None, :]      # rho0 (k, 2)
        Jr = np.column_stack([-p0[:, 1], p0[:, 0]])                                  # J rho0
        Psi += Px.T @ (dm * Jr[:, 0]) + Py.T @ (dm * Jr[:, 1])
        W = fe.shape_rows(ia, ss)                                                    # w_a rows
        x0 = _X0(v, mp, ia, ss)
        cross = W.T @ (dm * x0)
        Kc += np.outer(eth, cross) + np.outer(cross, eth)
        dW = fe.shape_rows(ia, s, 1)
        Kc += (dW.T * (tension(v, ia, s, mp) * wq)) @ dW
        r = fe.angle_rows(ia, [L])[0]
        Kc += app.tip_inertia * np.outer(r, r)
        Psi += app.tip_inertia * r
    return G, Kc, Psi


def _collinear(v: Vehicle) -> bool:
    e0 = v.appendages[0].direction
    return all(abs(e0[0] * a.direction[1] - e0[1] * a.direction[0]) < 1e-12 for a in v.appendages)


def modal_zeta(ms: VehicleModes) -> np.ndarray:
    """(N,) damping factor of each elastic mode: sum_a zeta_a x (strain-energy share of a).

    One appendage, or all with the same zeta: every mode gets that zeta exactly.
    """
    z = np.array([a.zeta for a in ms.fe.vehicle.appendages])
    return z @ ms.strain_energy_fractions()


def _quasimodal_cls():
    from mjslew.model.quasimodal import Quasimodal

    @dataclass(frozen=True)
    class VehicleQuasimodal(Quasimodal):
        """:class:`mjslew.model.quasimodal.Quasimodal` of a vehicle (same fields and methods).

        ``modes`` is a :class:`VehicleModes`; ``zeta`` is (N,), one factor per mode
        (:func:`modal_zeta`); devices sit at ``act_s`` / ``sen_s`` [m] on the appendages
        ``act_app`` / ``sen_app`` (indices); ``tip_w``/``tip_slope`` are the first
        appendage's, ``tips_w``/``tips_slope`` (n_app, N) every appendage's.
        """
        Psi_c_bar: np.ndarray = None     # (3+N,) centrifugal load Phi^T Psi_c: + Omega0^2 Psi_c_bar (V7)
        K_E_bar: np.ndarray = None       # (3+N, 3+N) Euler-force stiffness Phi^T K_E Phi: + Omega0' K_E_bar v (V8)
        act_app: np.ndarray = None       # (p,) appendage index of each actuator
        sen_app: np.ndarray = None       # (m/2,) appendage index of each sensor pair
        tips_w: np.ndarray = None        # (n_app, N) tip deflection w_a(L_a) per unit v_j
        tips_slope: np.ndarray = None    # (n_app, N) tip slope w_a'(L_a)
        n_el: int = 40                   # elements per appendage of the FE model

        @property
        def G_ee(self) -> np.ndarray:
            """(N, N) elastic block of G_bar, eq. (2a): M (X_i Y_j - Y_i X_j) (docs/vehicle.md).

            Zero when every appendage lies on one line through the hub centre (the paper's
            case, where eq. (5a) holds as printed); otherwise the elastic modes couple through
            the Coriolis term 2 Omega0 G_ee v' and the Omega0' G_ee v term (:meth:`A_full`).
            """
            return self.G_bar[3:, 3:]

        @property
        def Psi_c_e(self) -> np.ndarray:
            """(N,) elastic part of the centrifugal load: eq. (3c) gains + Omega0^2 Psi_c_e (V7).

            Zero when every appendage points through the mass centre (the paper's case).
            """
            return self.Psi_c_bar[3:]

        @property
        def collinear(self) -> bool:
            """Every appendage on one line through the hub centre (angles equal mod 180 deg)."""
            return _collinear(self.modes.fe.vehicle)

        def A_full(self, Omega0, dOmega0=0.0) -> np.ndarray:
            """Eq. (5a) with the Coriolis and Euler-force terms kept:
            [[0, I], [-Lambda_e - Omega0' (G_ee + K_E,ee) + Omega0^2 K_22, -D_e - 2 Omega0 G_ee]]
            (2N x 2N).  Equals :meth:`A` for collinear appendages (G_ee = K_E = 0); the load
            R then also gains Omega0^2 Psi_c_e (:attr:`Psi_c_e`)."""
            A = self.A(Omega0)
            N = self.N
            A[N:, :N] -= dOmega0 * (self.G_ee + self.K_E_bar[3:, 3:])
            A[N:, N:] -= 2.0 * Omega0 * self.G_ee
            return A

        def truncate(self, N: int):
            """The same vehicle and devices with only the first N elastic modes."""
            return build(self.modes.truncate(N), act=tuple(zip(self.act_app, self.act_s)),
                         sen=tuple(zip(self.sen_app, self.sen_s)))

        def residual(self, n_modes: int | None = None):
            """The truncated modes above N (see :func:`mjslew.model.quasimodal.residual`)."""
            return residual(self, n_modes)

    return VehicleQuasimodal


_VQ = None


def _VQcls():
    global _VQ
    if _VQ is None:
        _VQ = _quasimodal_cls()
    return _VQ


def build(ms: VehicleModes, *, act=(), sen=()):
    """Assemble eqs. (1)-(4) for a vehicle from its free-free modes and device stations.

    Parameters
    ----------
    ms : VehicleModes
    act, sen : sequences of (appendage index, arc length s [m]) for the torque actuators
        T_i and the angle/rate sensor pairs.

    Returns
    -------
    VehicleQuasimodal
        Lambda, D_bar (2 zeta_j omega_j, zeta_j from :func:`modal_zeta`), G_bar, K_bar,
        Psi_bar, E_bar, C_bar and the derived blocks, as for the one-beam model.
    """
    fe, v, mp = ms.fe, ms.fe.vehicle, ms.mass
    act = [(int(a), float(s)) for a, s in act]
    sen = [(int(a), float(s)) for a, s in sen]
    n = fe.n
    Phi = np.hstack([ms.Phi_rigid, ms.Phi])           # (n, 3+N)
    G, Kc, Psi_in = centrifugal_matrices(ms)
    e_th = np.zeros(n)
    e_th[ITH] = 1.0
    zeta = modal_zeta(ms)
    Lambda = np.diag(np.concatenate([np.zeros(3), ms.omega**2]))              # eq. (1a)
    D_bar = np.diag(np.concatenate([np.zeros(3), 2.0 * zeta * ms.omega]))     # eq. (1a)
    G_bar = Phi.T @ G @ Phi                                                   # eq. (2a)
    K_bar = Phi.T @ (fe.M - Kc) @ Phi                                         # eq. (2a)
    Psi_bar = Phi.T @ Psi_in - mp.I_C * (Phi.T @ e_th)                        # eq. (1a)
    # eq. (2b): T1, T2 forces along the hub axes at the mass-centre point c (hub-fixed),
    # which moves by (X, Y) + theta J c; T3 a hub torque; T_i pure torques on sections
    fx = np.zeros(n); fx[IX] = 1.0; fx[ITH] = -mp.c[1]
    fy = np.zeros(n); fy[IY] = 1.0; fy[ITH] = mp.c[0]
    act_rows = [fe.angle_rows(a, [s])[0] for a, s in act]
    sen_rows = [fe.angle_rows(a, [s])[0] for a, s in sen]
    E_bar = Phi.T @ np.column_stack([fx, fy, e_th] + act_rows)
    C_bar = np.vstack([fx, fy, e_th] + sen_rows) @ Phi
    E2, E3 = E_bar[3:, 1], E_bar[3:, 2]
    E_e, C_e = E_bar[3:, 3:], C_bar[3:, 3:]
    tips_w = np.array([ms.w(a, [app.length])[0] for a, app in enumerate(v.appendages)])
    tips_slope = np.array([ms.slope(a, [app.length])[0] for a, app in enumerate(v.appendages)])
    return _VQcls()(
        modes=ms, zeta=zeta, act_s=np.array([s for _, s in act]), sen_s=np.array([s for _, s in sen]),
        e1=1.0 / np.sqrt(mp.M), e2=1.0 / np.sqrt(mp.I_C),
        Lambda=Lambda, D_bar=D_bar, G_bar=G_bar, K_bar=K_bar, Psi_bar=Psi_bar,
        E_bar=E_bar, C_bar=C_bar, E2=E2, E3=E3, E_e=E_e, C_e=C_e,
        E_e_star=E_e - np.outer(E3, np.ones(len(act))),      # eq. (4)
        C_e_star=C_e - np.outer(np.ones(len(sen)), E3),      # eq. (4)
        tip_w=tips_w[0], tip_slope=tips_slope[0],
        act_app=np.array([a for a, _ in act], dtype=int), sen_app=np.array([a for a, _ in sen], dtype=int),
        tips_w=tips_w, tips_slope=tips_slope, n_el=_n_el_of(fe),
        Psi_c_bar=Phi.T @ centrifugal_load(ms), K_E_bar=Phi.T @ euler_stiffness(ms) @ Phi)


def _n_el_of(fe: VehicleFE) -> int:
    """The n_el that :func:`assemble` was called with (stored on the FE model)."""
    return fe.n_el_arg


def _freeze(obj):
    import dataclasses
    for f in dataclasses.fields(obj):
        val = getattr(obj, f.name)
        if isinstance(val, np.ndarray):
            val.setflags(write=False)
    return obj


@functools.lru_cache(maxsize=32)
def quasimodal(v: Vehicle, n_modes: int = 7, n_el: int = 40, act: tuple = (), sen: tuple = ()):
    """Quasimodal model of a vehicle, cached by its inputs (arrays read-only, shared).

    Parameters
    ----------
    v : Vehicle
    n_modes : number of elastic modes N.
    n_el : elements per appendage of the FE model.
    act, sen : tuples of (appendage index, s [m]) (see :func:`device`).

    Returns
    -------
    VehicleQuasimodal
    """
    qm = build(_modes_cached(v, int(n_modes), int(n_el)), act=act, sen=sen)
    return _freeze(qm)


@functools.lru_cache(maxsize=8)
def _modes_cached(v: Vehicle, n_modes: int, n_el: int) -> VehicleModes:
    ms = modes(v, n_modes, n_el)
    for a in (ms.omega, ms.Phi, ms.Phi_rigid, ms.fe.M, ms.fe.K):
        a.setflags(write=False)
    return ms


def residual(qm, n_modes: int | None = None):
    """The elastic modes N+1..N+K that a vehicle's quasimodal model truncates (same devices).

    As :func:`mjslew.model.quasimodal.residual`: K defaults to all the FE model has.

    Returns
    -------
    mjslew.model.quasimodal.Residual
    """
    from mjslew.model.quasimodal import Residual
    fe = qm.modes.fe
    n_all = fe.n - 3
    K = n_all - qm.N if n_modes is None else int(n_modes)
    if not (1 <= K <= n_all - qm.N):
        raise ValueError(f"residual n_modes = {n_modes!r}: must lie in 1..{n_all - qm.N}")
    full = build(modes(fe.vehicle, n_all, _n_el_of(fe)), act=tuple(zip(qm.act_app, qm.act_s)),
                 sen=tuple(zip(qm.sen_app, qm.sen_s)))
    if not np.allclose(full.omega[:qm.N], qm.omega, rtol=1e-9, atol=0.0):
        raise ValueError("residual: the model's modes are not the first N of its FE model's eigen-solution")
    k = slice(qm.N, qm.N + K)
    return _freeze(Residual(N=qm.N, omega=full.omega[k].copy(), E_bar=full.E_bar[3:][k].copy(),
                            E2=full.E2[k].copy(), E3=full.E3[k].copy(), E_e_star=full.E_e_star[k].copy(),
                            C_e=full.C_e[:, k].copy(), Psi_e=full.Psi_e[k].copy(),
                            tip_w=full.tip_w[k].copy(), tip_slope=full.tip_slope[k].copy()))


def device(v: Vehicle, key: str, spec) -> tuple:
    """(appendage index, s [m]) of one device address: ``"px:0.25"`` or a bare y/L (first appendage).

    Parameters
    ----------
    v : Vehicle
    key : the scenario key it came from (for the error), e.g. ``"actuators.positions"``.
    spec : str ``"NAME:y"`` or a number y, with y = s / L_a in (0, 1].

    Returns
    -------
    (int, float)

    Raises
    ------
    ScenarioError
        One line naming ``key``, the value and what is allowed.
    """
    if isinstance(spec, str):
        name, sep, y = spec.partition(":")
        if not sep:
            raise ScenarioError(f"{key} = {spec!r}: must be 'NAME:y' (NAME one of "
                                f"{', '.join(a.name for a in v.appendages)}) or a bare y/L")
        try:
            a = v.index(name)
        except ScenarioError:
            raise ScenarioError(f"{key} = {spec!r}: no appendage {name!r} (have: "
                                f"{', '.join(x.name for x in v.appendages)})") from None
        try:
            yv = float(y)
        except ValueError:
            raise ScenarioError(f"{key} = {spec!r}: y/L after ':' must be a number in (0, 1]") from None
    elif isinstance(spec, (int, float)) and not isinstance(spec, bool):
        a, yv = 0, float(spec)
    else:
        raise ScenarioError(f"{key} = {spec!r}: must be 'NAME:y' or a bare y/L")
    if not (0.0 < yv <= 1.0):
        raise ScenarioError(f"{key} = {spec!r}: y/L must lie in (0, 1]")
    return a, yv * v.appendages[a].length


# --------------------------------------------------------------------------------------
# MuJoCo chain of a vehicle: a calibrated chain per appendage (the truth plant)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class VehicleChain:
    """A compiled vehicle chain plus what was derived while building it.

    Names: bodies ``hub``, ``{A}_root``, ``{A}_link_i``; joints ``hub_x``, ``hub_y``,
    ``hub_theta``, ``{A}_joint_i``; sites ``hub``, ``cm``, ``{A}_tip`` (and ``tip``, the
    first appendage's), ``act_i``, ``sen_i``; actuators ``T1``, ``T2`` (forces along the hub
    axes at ``cm``), ``T3`` (hub torque), ``Te_i``; sensors as :mod:`mjslew.model.mjcf`'s,
    with ``{A}_tip_pos_hub`` / ``{A}_tip_ang`` / ``{A}_tip_rate`` per appendage (``tip_pos_hub``:
    the first's).  Hinges are in appendage order: appendage a's are dofs
    ``3 + offset[a] .. 3 + offset[a] + links - 1``.
    """
    spec: object                # mujoco.MjSpec (complete standalone model)
    model: object               # mujoco.MjModel compiled from spec
    vehicle: Vehicle
    links: int                  # links per appendage
    rule: str                   # "calibrated" | "plain"
    hinge_app: np.ndarray       # (n,) appendage index of each hinge
    hinge_s: np.ndarray         # (n,) arc length of each hinge on its appendage [m]
    stiffness: np.ndarray       # (n,) hinge stiffnesses [N m/rad]
    plain_stiffness: np.ndarray  # (n,) 1 / int_link ds / EI
    damping_matrix: np.ndarray  # (n, n) C_bb on hinge rates [N m s/rad]
    zeta_modes: np.ndarray      # (n,) damping factor given to each chain mode
    frequencies_hz: np.ndarray  # (n,) chain elastic frequencies [Hz]
    target_hz: np.ndarray       # (N,) continuum frequencies the calibration matched [Hz]
    timestep: float
    act: tuple = ()             # ((appendage, s), ...) of Te_1..
    sen: tuple = ()             # ((appendage, s), ...) of sen_1..
    act_names: tuple = ()
    sen_names: tuple = ()
    info: dict = field(default_factory=dict)
    sim_model: object = None    # the model the drivers step (no angle tendons; see mjcf.Chain)
    damping_form: str = "tendons"

    def hinge_dofs(self, a: int) -> np.ndarray:
        """MuJoCo dof indices of appendage a's hinges, root to tip."""
        return 3 + np.flatnonzero(self.hinge_app == a)


def _link_inertia(app: Appendage, s0: float, s1: float, with_tip: bool):
    """Mass [kg], mass-centre offset from s0 [m] and inertia about it [kg m^2] of the piece
    [s0, s1] of a stepped line mass, plus the tip body at s1 when ``with_tip``."""
    b = app.breaks
    m = S1 = S2 = 0.0
    for j, g in enumerate(app.segments):
        lo, hi = max(s0, b[j]), min(s1, b[j + 1])
        if hi > lo:
            x0, x1 = lo - s0, hi - s0
            m += g.rho * (x1 - x0)
            S1 += g.rho * (x1**2 - x0**2) / 2.0
            S2 += g.rho * (x1**3 - x0**3) / 3.0
    J = 0.0
    if with_tip:
        m += app.tip_mass
        S1 += app.tip_mass * (s1 - s0)
        S2 += app.tip_mass * (s1 - s0) ** 2
        J = app.tip_inertia
    xc = S1 / m
    return m, xc, S2 - m * xc * xc + J


def _plain_k(app: Appendage, s0: float, s1: float) -> float:
    """Series stiffness of the window [s0, s1]: 1 / int ds / EI [N m/rad] (EI / l if uniform)."""
    b = app.breaks
    c = 0.0
    for j, g in enumerate(app.segments):
        lo, hi = max(s0, b[j]), min(s1, b[j + 1])
        if hi > lo:
            c += (hi - lo) / g.EI
    return 1.0 / c


def _chain_spec(v: Vehicle, n: int, k: np.ndarray, *, act=(), sen=(), dt=1e-3, integrator="euler",
                damping=None, name="vehicle", angle_sensors=True):
    import mujoco
    from mjslew.model.mjcf import _body_of, _rank_one_dampers
    mp = mass_properties(v)
    Lmax = max(a.length for a in v.appendages)
    vis_r = 0.01 * Lmax
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = float(dt)
    spec.option.integrator = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                              "euler": mujoco.mjtIntegrator.mjINT_EULER,
                              "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                              "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT}[integrator]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    h = v.hub
    hub = spec.worldbody.add_body(name="hub", pos=[-mp.c[0], -mp.c[1], 0.0], mass=h.mass,
                                  inertia=[h.inertia / 2, h.inertia / 2, h.inertia], ipos=[0, 0, 0])
    hub.add_joint(name="hub_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    hub.add_joint(name="hub_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    hub.add_joint(name="hub_theta", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    hub.add_geom(name="hub_disk", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                 size=[max(h.radius, 2 * vis_r), 0.5 * vis_r, 0], rgba=[0.55, 0.6, 0.7, 1])
    hub.add_site(name="hub", pos=[0, 0, 0])
    hub.add_site(name="cm", pos=[mp.c[0], mp.c[1], 0])
    per_app = []                                   # (bodies, starts, ends, hinge names) per appendage
    for ia, app in enumerate(v.appendages):
        A = app.name
        ell = app.length / n
        hinge = (np.arange(1, n + 1) - 0.5) * ell
        starts = np.concatenate([[0.0], hinge])
        ends = np.concatenate([hinge, [app.length]])
        half = 0.5 * math.radians(app.angle_deg)
        e = app.direction
        root = hub.add_body(name=f"{A}_root", pos=[app.radius * e[0], app.radius * e[1], 0],
                            quat=[math.cos(half), 0, 0, math.sin(half)])
        bodies, joints = [root], []
        for i in range(n + 1):
            b = root if i == 0 else bodies[-1].add_body(name=f"{A}_link_{i}", pos=[starts[i] - starts[i - 1], 0, 0])
            if i > 0:
                jn = f"{A}_joint_{i}"
                b.add_joint(name=jn, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                            stiffness=[float(k[ia * n + i - 1]), 0, 0])
                joints.append(jn)
                bodies.append(b)
            m, xc, I = _link_inertia(app, starts[i], ends[i], with_tip=(i == n))
            b.mass = m
            b.ipos = [xc, 0, 0]
            b.inertia = [1e-3 * I, I, I]
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[vis_r, 0, 0],
                       fromto=[0, 0, 0, ends[i] - starts[i], 0, 0], rgba=[0.85, 0.55, 0.2, 1])
        if app.tip_mass > 0:
            bodies[-1].add_geom(name=f"{A}_tipmass", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[3 * vis_r, 0, 0],
                                pos=[app.length - starts[-1], 0, 0], rgba=[0.3, 0.7, 0.9, 1])
        per_app.append((bodies, starts, ends, joints))

    def add_site(sname, a, s):
        bodies, starts, ends, _ = per_app[a]
        kb = _body_of(s, starts, ends)
        bodies[kb].add_site(name=sname, pos=[s - starts[kb], 0, 0])
        return kb

    def angle_tendon(tname, a, kb):
        if not angle_sensors:
            return
        t = spec.add_tendon(name=tname)
        t.wrap_joint("hub_theta", 1.0)
        for jn in per_app[a][3][:kb]:
            t.wrap_joint(jn, 1.0)

    act_names, sen_names = [], []
    for i, (a, s) in enumerate(act, start=1):
        add_site(f"act_{i}", a, s)
        act_names.append(f"Te_{i}")
    for i, (a, s) in enumerate(sen, start=1):
        angle_tendon(f"sen_{i}_angle", a, add_site(f"sen_{i}", a, s))
        sen_names.append(f"sen_{i}")
    for ia, app in enumerate(v.appendages):
        kb = add_site(f"{app.name}_tip", ia, app.length)
        angle_tendon(f"{app.name}_tip_angle", ia, kb)
        if ia == 0:
            add_site("tip", ia, app.length)
            angle_tendon("tip_angle", ia, kb)
    hinge_names = [jn for p in per_app for jn in p[3]]
    if damping is not None:
        lam, Vd = _rank_one_dampers(damping, "ldl")
        for j in range(len(hinge_names)):
            if lam[j] <= 1e-12 * max(lam.max(), 1e-300):
                continue
            t = spec.add_tendon(name=f"damp_{j + 1}")
            t.damping = [float(lam[j]), 0, 0]
            for i, jn in enumerate(hinge_names):
                if Vd[i, j] != 0.0:
                    t.wrap_joint(jn, float(Vd[i, j]))

    from mjslew.model.mjcf import add_rigid_devices
    add_rigid_devices(spec, len(act))               # T1-T3, Te_i; hub, cm and tip sensors (as mjcf)
    S = mujoco.mjtSensor
    J, T_, SITE = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_SITE
    for app in v.appendages:
        spec.add_sensor(name=f"{app.name}_tip_pos_hub", type=S.mjSENS_FRAMEPOS, objtype=SITE,
                        objname=f"{app.name}_tip", reftype=SITE, refname="hub")
    spec.add_sensor(name="clock", type=S.mjSENS_CLOCK)
    if angle_sensors:
        for sn in sen_names + ["tip"] + [f"{a.name}_tip" for a in v.appendages]:
            spec.add_sensor(name=f"{sn}_ang", type=S.mjSENS_TENDONPOS, objtype=T_, objname=f"{sn}_angle")
            spec.add_sensor(name=f"{sn}_rate", type=S.mjSENS_TENDONVEL, objtype=T_, objname=f"{sn}_angle")
    return spec, tuple(act_names), tuple(sen_names)


def chain_frequencies(model, n_modes: int | None = None):
    """Elastic modes of a compiled chain about rest from MuJoCo's own mass matrix.

    Returns
    -------
    omega : (n_modes,) [rad/s]; Phi : (nv, n_modes) mass-normalised; M : (nv, nv); k : (nv - 3,)
    """
    import mujoco
    from mjslew.model.mjcf import elastic_eig
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    k = np.array([model.jnt_stiffness[j] for j in range(model.njnt)])[3:]
    lam, Phi = elastic_eig(M, k, n_modes)
    return np.sqrt(np.maximum(lam, 0.0)), Phi, M, k


def calibrate_chain(v: Vehicle, n: int, target_omega, *, tol=1e-12, accept=1e-9, max_iter=40):
    """Hinge stiffnesses k = k_plain exp(x) so the vehicle chain's first N frequencies are the target.

    As :func:`mjslew.model.mjcf.calibrate` (minimum-norm Newton step with the exact
    sensitivity d omega_k^2 / d k_i = phi_{k,i}^2), over the hinges of every appendage.

    Returns
    -------
    k : (n_app n,) [N m/rad]; info : dict (iterations, max log residual).

    Raises
    ------
    CalibrationError
        One line naming ``mujoco.links`` when the residual stays above ``accept``.
    """
    from mjslew.errors import CalibrationError
    from mjslew.model.mjcf import elastic_eig
    k0 = _plain_stiffness(v, n)
    spec, *_ = _chain_spec(v, n, k0, angle_sensors=False)
    M = chain_frequencies(_compile_chain(spec))[2]
    target = np.asarray(target_omega, dtype=float) ** 2
    N = len(target)
    x = np.zeros(len(k0))
    best = (np.inf, k0, 0)
    for it in range(max_iter):
        k = k0 * np.exp(x)
        lam, Vm = elastic_eig(M, k, N)
        res = np.log(target / lam)
        r = float(np.max(np.abs(res)))
        if not np.isfinite(r):
            break
        if r < best[0]:
            best = (r, k, it)
        if r < tol:
            break
        Jac = (Vm[3:] ** 2).T * k / lam[:, None]
        x = x + np.linalg.pinv(Jac) @ res
    r, k, it = best
    if not r < accept:
        raise CalibrationError(f"mujoco.links = {n}: the calibrated rule did not match the first {N} "
                               f"coupled frequencies of the vehicle (max log residual {r:.2e} > {accept:g}); "
                               "use mujoco.rule = 'plain' or another link count")
    return k, {"iterations": it, "max_log_residual": r}


def _plain_stiffness(v: Vehicle, n: int) -> np.ndarray:
    out = []
    for app in v.appendages:
        ell = app.length / n
        out += [_plain_k(app, (i - 1) * ell, i * ell) for i in range(1, n + 1)]
    return np.array(out)


def _compile_chain(spec):
    try:
        return spec.compile()
    except ValueError as e:
        text = str(e).strip().splitlines()[0] if str(e).strip() else "compile error"
        raise ScenarioError(f"hub/appendages parameters: MuJoCo cannot compile the chain ({text})") from None


def build_chain(v: Vehicle, *, links: int = 16, rule: str = "calibrated", n_modes: int = 7, n_el: int = 40,
                act=(), sen=(), timestep: float = 0.0, integrator: str = "euler", with_damping: bool = True,
                damping_form: str | None = None, name: str = "mjslew_vehicle") -> VehicleChain:
    """Build and compile the MuJoCo truth plant of a vehicle: a chain of ``links`` rigid links
    per appendage on a free planar hub, the undeformed mass centre at the world origin.

    Each link carries the exact mass, mass centre and inertia of its piece of the stepped
    appendage (the last also the tip body); hinges sit at the link-segment centres
    (i - 1/2) L_a / links.  ``plain``: k_i = 1 / int ds/EI over the link-length window
    around hinge i (EI / l when uniform); ``calibrated``: those times exp(x_i), matching the
    first ``n_modes`` coupled frequencies of the continuum FE model (``n_el`` elements per
    appendage) to ~1e-12.  Modal damping: each chain mode k gets 2 zeta_k omega_k, zeta_k the
    continuum's :func:`modal_zeta` for the calibrated modes and the chain's own
    strain-energy-weighted value above them; applied as in :mod:`mjslew.model.mjcf`.

    Parameters
    ----------
    v : Vehicle
    links : links per appendage (2..400).
    rule : "calibrated" or "plain".
    n_modes, n_el : the continuum model the calibration matches.
    act, sen : ((appendage index, s [m]), ...) of the actuators ``Te_i`` and sensor pairs ``sen_i``.
    timestep : physics step [s]; 0 for :func:`mjslew.model.mjcf.auto_timestep`.
    integrator : "euler" (default), "implicitfast", "implicit" or "rk4".
    with_damping : False builds the undamped chain.
    damping_form : "passive" (default under Euler: the driver applies C_bb) or "tendons".
    name : the MJCF model name.

    Returns
    -------
    VehicleChain
    """
    from mjslew.model.mjcf import auto_timestep
    if rule not in ("calibrated", "plain"):
        raise ScenarioError(f"mujoco.rule = {rule!r}: must be 'calibrated' or 'plain'")
    form = damping_form or ("passive" if integrator == "euler" else "tendons")
    act = tuple((int(a), float(s)) for a, s in act)
    sen = tuple((int(a), float(s)) for a, s in sen)
    n = int(links)
    cont = _modes_cached(v, int(n_modes), int(n_el))
    target = cont.omega
    info = {}
    kp = _plain_stiffness(v, n)
    k = kp if rule == "plain" else None
    if k is None:
        k, info = calibrate_chain(v, n, target)
    spec, an, sn = _chain_spec(v, n, k, act=act, sen=sen, angle_sensors=False)
    omega, Phi, M, _ = chain_frequencies(_compile_chain(spec))
    # per-mode damping factors: the continuum's for the calibrated modes, the chain's own above
    hinge_app = np.repeat(np.arange(v.n_app), n)
    E = np.array([np.sum(k[hinge_app == a, None] * Phi[3:][hinge_app == a] ** 2, axis=0)
                  for a in range(v.n_app)])
    zeta = np.array([a.zeta for a in v.appendages]) @ (E / E.sum(axis=0))
    Nc = min(len(target), len(omega))
    if rule == "calibrated":
        zeta[:Nc] = modal_zeta(cont)[:Nc]
    C = None
    if with_damping and np.any(zeta > 0):
        Pinv = np.linalg.inv(Phi[3:])
        C = Pinv.T @ np.diag(2.0 * zeta * omega) @ Pinv
        C = 0.5 * (C + C.T)
    dt = timestep or auto_timestep(omega.max(), float(zeta.max()) if with_damping else 0.0)
    common = dict(act=act, sen=sen, dt=dt, integrator=integrator, name=name)
    spec, an, sn = _chain_spec(v, n, k, damping=C, **common)
    model = _compile_chain(spec)
    sim_spec, *_ = _chain_spec(v, n, k, damping=C if form == "tendons" else None, angle_sensors=False, **common)
    hinge_s = np.concatenate([(np.arange(1, n + 1) - 0.5) * a.length / n for a in v.appendages])
    return VehicleChain(spec=spec, model=model, vehicle=v, links=n, rule=rule, hinge_app=hinge_app,
                        hinge_s=hinge_s, stiffness=k, plain_stiffness=kp,
                        damping_matrix=C if C is not None else np.zeros((len(k), len(k))),
                        zeta_modes=zeta, frequencies_hz=omega / (2 * np.pi), target_hz=target / (2 * np.pi),
                        timestep=dt, act=act, sen=sen, act_names=an, sen_names=sn, info=info,
                        sim_model=_compile_chain(sim_spec), damping_form=form)


def chain_xml(chain: VehicleChain) -> str:
    """The standalone MJCF text of a vehicle chain (tendon dampers, angle tendons, sensors)."""
    return chain.spec.to_xml()
