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

import math
from dataclasses import dataclass, field

import numpy as np

from mjslew.errors import ScenarioError

__all__ = ["Segment", "Appendage", "HubBody", "Vehicle", "MassProperties", "mass_properties",
           "NAME_CHARS"]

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
