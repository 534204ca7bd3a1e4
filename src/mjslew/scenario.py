"""Scenarios: frozen parameter dataclasses, TOML loading, validation, overrides.

A scenario is the single input of every run: a run is a pure function of it.
Built-in scenarios live in ``mjslew/scenarios/*.toml``; a user's TOML file may be
given by path instead of a name.  Overrides use dotted keys whose values are TOML
literals, e.g. ``beam.EI=300``, ``actuators.positions=[0.5]``.

Every number inside is SI (m, kg, s, N, rad) unless the key's name says otherwise
(``angle_deg``, ``*_hz``).  Validation lives in one place, :func:`validate`, and every
error names the key, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Optional, get_args, get_origin, get_type_hints

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import tomli_w

__all__ = [
    "ScenarioError", "Hub", "Beam", "Maneuver", "MujocoSettings", "ModelSettings", "FESettings",
    "Placement", "Reference", "Compensator", "Controller", "RiccatiDemo", "Truth", "Loop", "Scenario",
    "builtin_names", "load", "parse_override", "validate", "code_path", "data_path", "user_files",
]


from mjslew.errors import ScenarioError  # noqa: E402  (re-exported: the scenario's own error)


@dataclass(frozen=True)
class Hub:
    radius: float            # r   [m]      hub radius; the beam is clamped radially at the rim
    mass: float              # m_h [kg]     hub mass
    inertia: float           # I_h [kg m^2] hub moment of inertia about its own centre


@dataclass(frozen=True)
class Beam:
    length: float            # L   [m]      uniform Euler-Bernoulli beam
    rho: float               # rho [kg/m]   mass per unit length
    EI: float                # EI  [N m^2]  bending stiffness
    zeta: float = 0.01       # zeta [-]     modal damping factor on every elastic mode


# A field whose metadata has OMIT_DEFAULT is left out of Scenario.to_dict() while it holds its
# default (keys added later: `mjslew show` output and the sweep's scenario hash stay as before).
OMIT_DEFAULT = {"omit_default": True}


@dataclass(frozen=True)
class Maneuver:
    """The commanded slew (``[maneuver]``).  ``kind`` names it:

    * a built-in (:mod:`mjslew.maneuvers`): ``bang-bang`` (eq. 10), ``zv`` / ``zvd`` / ``ei``,
      ``time-optimal`` / ``time-optimal-robust``, ``smooth``;
    * ``"table"``: Omega0'(t) from a CSV file ``file`` with columns ``t`` [s] and ``accel``
      [rad/s^2] (:mod:`mjslew.maneuvers.table`); ``interpolation`` = ``"constant"`` (each row's
      value up to the next row; the last row's accel must be 0) or ``"linear"``.  The slew angle is
      what the table integrates to: ``angle_deg`` may be left out, and if given must agree with it
      to :data:`mjslew.maneuvers.table.ANGLE_RTOL`; ``c`` and ``tf`` are not used (leave them out);
    * ``"path/to/file.py:Name"``, ``"package.module:Name"`` or a name published in the
      entry-point group ``mjslew.maneuvers``: the user's own class with the
      :class:`mjslew.maneuvers.Maneuver` protocol (:mod:`mjslew.maneuvers.user`), built by its
      ``from_scenario(s)`` and checked to be rest-to-rest when the run starts.  ``params`` is a free
      table for its own settings.

    Relative paths (``file``, a ``FILE.py`` kind) are resolved against the directory of the
    scenario file that names them (the working directory for ``--set`` and for a dict) when the
    scenario is loaded, so the resolved scenario holds absolute paths.

    ``c`` and ``tf`` are alternatives: give exactly one (> 0).  One given in a scenario file (or by
    ``--set``) replaces the other *inherited* through ``extends`` or from a built-in, but both given
    by the user (in the file, by ``--set``, or one in each) is an error.
    """
    kind: str = "bang-bang"          # registered maneuver (mjslew.maneuvers); "bang-bang" is eq. (10)
    angle_deg: float = 180.0         # theta_f [deg]  slew angle
    c: float = 0.0                   # c  [rad/s^2]   bang-bang hub acceleration (eq. 10); 0 -> from tf
    tf: float = 0.0                  # t_f [s]        maneuver time; 0 -> from c
    post_s: float = 5.0              # [s]            post-maneuver period simulated after t_f
    shaper_modes: tuple[int, ...] = (1,)   # elastic modes (1-based) zv, zvd, ei, time-optimal(-robust) are designed on
    ei_tolerance: float = 0.05       # [-]            vibration tolerance V of the EI shaper
    file: str = field(default="", metadata=OMIT_DEFAULT)              # kind "table": CSV of t [s], accel [rad/s^2]
    interpolation: str = field(default="constant", metadata=OMIT_DEFAULT)   # kind "table": "constant" | "linear"
    params: dict = field(default_factory=dict, metadata=OMIT_DEFAULT)  # free table for a user maneuver

    @property
    def theta_f(self) -> float:
        """Slew angle [rad]."""
        return math.radians(self.angle_deg)

    def _table(self):
        from mjslew.maneuvers.table import read_table
        return read_table(self.file, self.interpolation)

    @property
    def accel(self) -> float:
        """c [rad/s^2], derived from t_f when only t_f is given (theta_f = c t_f^2 / 4); for
        ``kind = "table"`` the table's peak |Omega0'|."""
        if self.kind == "table":
            return self._table().c
        return self.c if self.c > 0 else 4.0 * abs(self.theta_f) / self.tf**2

    @property
    def duration(self) -> float:
        """t_f [s], derived from c when only c is given; for ``kind = "table"`` the table's
        last time minus its first."""
        if self.kind == "table":
            return self._table().duration
        return self.tf if self.tf > 0 else 2.0 * math.sqrt(abs(self.theta_f) / self.c)


@dataclass(frozen=True)
class MujocoSettings:
    links: int = 16                  # moving rigid links of the beam chain
    timestep: float = 0.0            # dt [s]; 0 -> 0.6 x explicit stability limit of stiffest chain mode
    rule: str = "calibrated"         # "calibrated" (stiffnesses fitted to continuum) | "plain" (k = EI/l)
    integrator: str = "euler"        # MuJoCo integrator: euler | implicitfast | implicit | discrete


@dataclass(frozen=True)
class FESettings:
    elements: int = 0                # ANCF elements of the Exudyn FE plant ("fe"); 0 -> automatic (mjslew.plants.fe)
    timestep: float = 0.0            # [s] step of a run that flies fe without mujoco; 0 -> 0.1 / omega_N (mjslew.plants.fe)


@dataclass(frozen=True)
class ModelSettings:
    n_modes: int = 7                 # N  elastic modes of the quasimodal model
    n_elements: int = 40             # Hermite-cubic finite elements for the continuum eigen-solution
    residual_flexibility: bool = False  # linear PLANT only: + static response of the truncated FE modes


class DeviceAddress:
    """Schema marker of a device position: a bare y/L (a number: the first appendage) or
    ``"NAME:y"`` (appendage NAME of ``[[appendages]]``, y = s / L_a in (0, 1])."""


@dataclass(frozen=True)
class Placement:
    positions: tuple[DeviceAddress, ...] = ()  # y/L of each device along the beam, in (0, 1]; or "NAME:y"


@dataclass(frozen=True)
class Reference:
    """Published numbers the scenario is meant to reproduce (for display only)."""
    source: str = ""
    frequencies_hz: tuple[float, ...] = ()   # elastic natural frequencies [Hz]
    total_mass: float = 0.0                  # [kg]
    inertia_cm: float = 0.0                  # [kg m^2] about the system mass centre


@dataclass(frozen=True)
class Compensator:
    """Design parameters of the reduced-order compensator (Secs. V-VII)."""
    alpha: float = 3.0                       # alpha [1/s] convergence factor, controller (eq. 15)
    beta: float = 0.0                        # beta [1/s] convergence factor, observer (eq. 34); 0 -> 3 alpha
    n_modeled: int = 7                       # N   elastic modes in the modeled system (n_M = 2N)
    n_controlled: int = 4                    # n_C/2 controlled elastic modes
    n_observed: int = 0                      # n_O/2 observed-but-uncontrolled elastic modes
    disturbance_modes: tuple[int, ...] = (1, 2)   # modes (1-based) whose -dOmega0 Psi component is in f_E
    Ly_positions: tuple[float, ...] = (1.0, 0.85, 0.75, 0.65, 0.55, 0.35, 0.25)  # y/L of L_y slopes (eq. 44)
    q_weight: float = 1.0                    # Q = q I (eq. 14)
    r_weight: float = 1.0                    # R = r I (eq. 14)
    qe_weight: float = 1.0                   # Q_E = qe I (eq. 37a)
    rigid_alpha: float = 2.0                 # [1/s] convergence factor of the rigid-body perturbation LQR
    rigid_q: float = 1.0                     # state weight of the rigid-body LQR
    rigid_r: float = 1.0e-4                  # control weight of the rigid-body LQR
    grid_dt: float = 1.0e-3                  # [s] spacing of the precomputed gain schedule
    S1_scale: float = 1.0                    # S(t_h) = S1_scale * S_bar_0 (eq. 19; Fig. 4 uses 0.85)
    observer_start: str = "paper"            # P at the 2nd half-interval: "paper" (P_bar_0) | "continue" (P(t_1-))


@dataclass(frozen=True)
class RiccatiDemo:
    """The paper's extreme 2nd-order case, eq. (62): phi(t) = phi0 t^2 on [0, t_end)."""
    omega1: float = 0.2                      # [rad/s]
    K22: float = 1.0                         # [-]
    zeta: float = 0.01                       # [-]
    phi0: float = 0.25                       # [rad^2/s^4]  phi(t) = phi0 t^2
    t_end: float = 2.5                       # [s]
    alphas: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0, 8.0, 12.0)   # values plotted in Figs. 4/5


@dataclass(frozen=True)
class Controller:
    """Presence of this table closes the loop."""
    kind: str = "paper"                      # registered controller, FILE.py:Name or module:Name (mjslew.controllers)
    accommodation: bool = True               # disturbance accommodation u_D during the maneuver
    rigid: bool = True                       # rigid-body perturbation control T1, T2, T_r
    compiled: bool = True                    # MuJoCo: numba control callback (False: readable Python one)
    hold_compensation: bool = True           # evaluate u_k on the estimate at t_k + dt/2 (ZOH delay)
    disturbance_reset: bool = True           # f_E_hat -> -f_E_hat at t_1, -> 0 at t_f (known switch times)
    params: dict = field(default_factory=dict)   # free table for a user controller's own settings


@dataclass(frozen=True)
class Truth:
    """Model error: the truth plant (MuJoCo chain) built from scaled parameters (robustness).

    The design, the feedforward and the linear model keep the nominal values; only the MuJoCo
    chain is built from beam.EI x EI_scale, beam.rho x rho_scale, beam.zeta x zeta_scale and
    hub.inertia x hub_inertia_scale, on the nominal chain's timestep.
    """
    EI_scale: float = 1.0                    # [-]
    rho_scale: float = 1.0                   # [-]
    zeta_scale: float = 1.0                  # [-]
    hub_inertia_scale: float = 1.0           # [-]


@dataclass(frozen=True)
class Loop:
    """What lies between the plant and the controller (robustness studies); defaults: ideal.

    Sensor noise is white, per channel group, seeded; the delay holds the measurement back by
    whole physics steps; the roll-off low-pass filters the beam sensor channels; the controller
    may run at a lower rate than the physics with a zero-order hold; beam torques saturate.
    """
    noise_angle: float = 0.0                 # [rad]   sigma on hub-angle and beam-angle channels
    noise_rate: float = 0.0                  # [rad/s] sigma on hub-rate and beam-rate channels
    noise_position: float = 0.0              # [m]     sigma on the mass-centre position channels
    noise_velocity: float = 0.0              # [m/s]   sigma on the mass-centre velocity channels
    seed: int = 0                            # seed of the noise (numpy default_rng)
    delay_steps: int = 0                     # measurement delay [physics steps]
    rolloff_hz: float = 0.0                  # [Hz] low-pass corner on the beam sensor channels; 0: none
    rolloff_order: int = 1                   # 1 or 2 (2: critically damped pair)
    sample_hz: float = 0.0                   # [Hz] controller rate with zero-order hold; 0: every physics step
    beam_torque_limit: float = 0.0           # [N m] |T_e| limit per beam actuator; 0: none
    modal_filter_modes: int = 0              # fit beam sensor channels on rigid + this many modes' shapes; 0: off


@dataclass(frozen=True)
class Scenario:
    """A whole scenario.  The structure is either ``beam`` (the paper's shorthand: one uniform
    appendage at angle 0) or ``appendages`` (``[[appendages]]``: a tuple of
    :class:`mjslew.model.vehicle.Appendage`, ``beam`` then None); :attr:`vehicle` is the
    :class:`mjslew.model.vehicle.Vehicle` of either."""
    name: str
    hub: Hub
    beam: Optional[Beam] = None
    description: str = ""
    maneuver: Maneuver = field(default_factory=Maneuver)
    mujoco: MujocoSettings = field(default_factory=MujocoSettings)
    model: ModelSettings = field(default_factory=ModelSettings)
    fe: FESettings = field(default_factory=FESettings)
    actuators: Placement = field(default_factory=Placement)
    sensors: Placement = field(default_factory=Placement)
    reference: Reference = field(default_factory=Reference)
    compensator: Compensator = field(default_factory=Compensator)
    controller: Optional[Controller] = None
    riccati_demo: Optional[RiccatiDemo] = None
    truth: Optional[Truth] = None
    loop: Optional[Loop] = None
    appendages: tuple = field(default=(), metadata=OMIT_DEFAULT)   # (vehicle.Appendage, ...) of [[appendages]]

    # -- the structure ---------------------------------------------------------
    @property
    def is_vehicle(self) -> bool:
        """True when the structure is given as ``[[appendages]]`` (not the ``[beam]`` shorthand)."""
        return bool(self.appendages)

    @property
    def vehicle(self):
        """The :class:`mjslew.model.vehicle.Vehicle` of the scenario: its ``[hub]`` and
        ``[[appendages]]``, or the one-beam shorthand (:meth:`Vehicle.from_scenario_beam`)."""
        return _vehicle_of(self.hub, self.beam, self.appendages)

    @property
    def length(self) -> float:
        """L [m]: the reference length of tip metrics - the beam's, or the first appendage's."""
        if self.appendages:
            return float(self.appendages[0].length)
        return float(self.beam.length)

    def stations(self, which: str) -> tuple:
        """((appendage index, s [m]), ...) of ``"actuators"`` or ``"sensors"`` (their
        ``positions``: ``"NAME:y"`` or a bare y/L on the first appendage)."""
        from mjslew.model import vehicle as V
        v = self.vehicle
        key = f"{which}.positions"
        return tuple(V.device(v, key, p) for p in getattr(self, which).positions)

    # -- derived rigid-body properties (SI) ---------------------------------
    @property
    def beam_mass(self) -> float:
        """m_b = rho L [kg]: mass of the beam (of every appendage's beam, tip bodies excluded)."""
        if self.appendages:
            return float(sum(a.beam_mass for a in self.appendages))
        return self.beam.rho * self.beam.length

    @property
    def total_mass(self) -> float:
        """M = m_h + m_b [kg]: mass of the whole spacecraft."""
        return self._mass_properties()[0]

    @property
    def cm_offset(self) -> float:
        """d [m]: distance from hub centre to the system mass centre, along the beam axis
        (a vehicle: |c|, see :attr:`cm`)."""
        return self._mass_properties()[1]

    @property
    def cm(self):
        """c (2,) [m]: the system mass centre from the hub centre in the hub frame ((d, 0) for one beam)."""
        import numpy as np
        if self.appendages:
            from mjslew.model.vehicle import mass_properties
            return np.array(mass_properties(self.vehicle).c, dtype=float)
        return np.array([self.cm_offset, 0.0])

    @property
    def inertia_cm(self) -> float:
        """I [kg m^2]: moment of inertia of the undeformed spacecraft about its mass centre."""
        return self._mass_properties()[2]

    def _mass_properties(self):
        if self.appendages:                      # one source for both plants: model.vehicle
            from mjslew.model.vehicle import mass_properties as vmp
            mp = vmp(self.vehicle)
            return mp.M, mp.d, mp.I_C
        from mjslew.model.massprops import mass_properties
        return mass_properties(self.hub.radius, self.hub.mass, self.hub.inertia, self.beam.length, self.beam.rho)

    def replace(self, **changes) -> "Scenario":
        """A copy with some top-level fields replaced (``dataclasses.replace``; not re-validated).

        Parameters
        ----------
        **changes
            Field name to new value, e.g. ``beam=Beam(...)`` or ``controller=None``.

        Returns
        -------
        Scenario
        """
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Nested plain dict of the scenario, one table per section (units as in the TOML files).

        Tuples become lists; absent optional tables (``None``) are left out.
        """
        return _to_dict(self)

    def to_toml(self) -> str:
        """The scenario as TOML text (:meth:`to_dict`, what ``mjslew show`` prints)."""
        return tomli_w.dumps(self.to_dict())


# --------------------------------------------------------------------------------------
# dict <-> dataclass, with unknown-key and type errors that name the key
# --------------------------------------------------------------------------------------

def _appendage_dict(a) -> dict:
    """The ``[[appendages]]`` table of a :class:`mjslew.model.vehicle.Appendage` (what loads back to it)."""
    d = {"name": a.name, "angle_deg": a.angle_deg, "radius": a.radius, "zeta": a.zeta,
         "tip_mass": a.tip_mass, "tip_inertia": a.tip_inertia}
    if len(a.segments) == 1:
        g = a.segments[0]
        d.update(length=g.length, rho=g.rho, EI=g.EI)
    else:
        d["segments"] = [{"length": g.length, "rho": g.rho, "EI": g.EI} for g in a.segments]
    return d


@functools.lru_cache(maxsize=64)
def _vehicle_of(hub, beam, appendages):
    """The Vehicle of a scenario's hub and beam or appendages (cached: all three are frozen)."""
    from mjslew.model import vehicle as V
    if appendages:
        return V.Vehicle(V.HubBody(hub.radius, hub.mass, hub.inertia), tuple(appendages))
    from types import SimpleNamespace
    return V.Vehicle.from_scenario_beam(SimpleNamespace(hub=hub, beam=beam))


def _to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is None:
            continue
        if isinstance(obj, Scenario) and f.name == "appendages":
            if v:
                out[f.name] = [_appendage_dict(a) for a in v]
            continue
        if f.metadata.get("omit_default"):
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
            if v == default:
                continue
        if dataclasses.is_dataclass(v):
            out[f.name] = _to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        elif isinstance(v, dict):
            out[f.name] = dict(v)
        else:
            out[f.name] = v
    return out


def _unwrap_optional(tp):
    if get_origin(tp) is Optional or (get_origin(tp) is not None and type(None) in get_args(tp)):
        args = [a for a in get_args(tp) if a is not type(None)]
        return args[0]
    return tp


def _coerce(key: str, value: Any, tp) -> Any:
    tp = _unwrap_optional(tp)
    if tp is DeviceAddress:
        if isinstance(value, str):
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{key} = {value!r}: must be a number y/L or a string 'NAME:y'")
        return float(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{key} = {value!r}: must be a number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not (isinstance(value, int) or
                                           (isinstance(value, float) and value.is_integer())):
            raise ScenarioError(f"{key} = {value!r}: must be an integer")
        return int(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{key} = {value!r}: must be true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{key} = {value!r}: must be a string")
        return value
    if tp is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{key} = {value!r}: must be a table, e.g. {{ kp = 1.0 }}")
        return dict(value)
    if get_origin(tp) is tuple:
        (elt,) = [a for a in get_args(tp) if a is not Ellipsis]
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{key} = {value!r}: must be a list, e.g. [0.5, 1.0]")
        return tuple(_coerce(f"{key}[{i}]", v, elt) for i, v in enumerate(value))
    raise TypeError(tp)  # pragma: no cover - schema error, not a user error


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    """``typing.get_type_hints`` of a schema dataclass, once per class (it evaluates every
    string annotation: ~0.1 ms a class, the bulk of resolving a 20 000-point sweep)."""
    return get_type_hints(cls)


@functools.lru_cache(maxsize=None)
def _schema(cls) -> tuple:
    """(fields, field names, {name: type with Optional unwrapped}) of a schema dataclass, once per class."""
    fields = dataclasses.fields(cls)
    hints = _hints(cls)
    return fields, frozenset(f.name for f in fields), {f.name: _unwrap_optional(hints[f.name]) for f in fields}


def _from_dict(cls, data: dict, prefix: str = ""):
    fields, names, types = _schema(cls)
    for k in data:
        if k not in names:
            allowed = ", ".join(sorted(names))
            raise ScenarioError(f"{prefix}{k}: unknown key (allowed here: {allowed})")
    kwargs = {}
    for f in fields:
        key = f"{prefix}{f.name}"
        if f.name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(f"{key}: missing (required)")
            continue
        tp = types[f.name]
        v = data[f.name]
        if cls is Scenario and f.name == "appendages":
            # [[appendages]]: built and checked by the vehicle model, keys named appendages.NAME.*
            from mjslew.model.vehicle import Vehicle
            hub = data.get("hub")
            kwargs[f.name] = Vehicle.from_dict(hub if isinstance(hub, dict) else {}, v).appendages
            continue
        if dataclasses.is_dataclass(tp):
            if not isinstance(v, dict):
                raise ScenarioError(f"{key} = {v!r}: must be a table")
            kwargs[f.name] = _from_dict(tp, v, key + ".")
        else:
            kwargs[f.name] = _coerce(key, v, tp)
    return cls(**kwargs)


# --------------------------------------------------------------------------------------
# validation: the one place where values are checked
# --------------------------------------------------------------------------------------

# RK4 is left out on purpose: MuJoCo calls the control callback at every RK stage (trial
# states, half steps), and mj_step1/mj_step2 fall back to Euler under it.
_INTEGRATORS = ("euler", "implicitfast", "implicit", "discrete")
_RULES = ("calibrated", "plain")
WEIGHT_RANGE = (1e-12, 1e12)   # LQR/filter weights: beyond this the Riccati solutions lose all digits
RATE_MAX = 1e3                 # [1/s] largest convergence factor alpha, beta, rigid_alpha
N_ELEMENTS_MAX = 400           # FEM elements (400 takes ~15 s; 40 is converged to 0.005 %)
TRUTH_SCALE = (0.5, 2.0)       # [truth] scales: beyond, the nominal timestep is near its explicit limit
LINKS_RANGE = (2, 400)      # beam links the truth plant supports (calibration is exact over all of it)
FE_ELEMENTS_RANGE = (2, 256)   # ANCF elements of the FE plant (0: automatic)
TABLE_INTERPOLATIONS = ("constant", "linear")   # maneuver.interpolation of kind "table"
# maneuvers designed on the one-beam modes (beam.zeta, model.beam): refused on [[appendages]] for now
VEHICLE_REFUSED_MANEUVERS = ("zv", "zvd", "ei", "time-optimal", "time-optimal-robust")
NAME_MAX = 200                 # characters of a scenario name (one line in every message and file)
# loop.beam_torque_limit below this fraction of the slew's own torque I_C c clips every beam
# command to (numerically) nothing: refused as a meaningless run rather than flown.
SATURATION_MIN_FRACTION = 1e-6


def _positive(key, v):
    if not (v > 0 and math.isfinite(v)):
        raise ScenarioError(f"{key} = {v!r}: must be a finite number > 0")


def _positions(key, ps, *, allow_empty=True):
    if not ps and not allow_empty:
        raise ScenarioError(f"{key} = []: needs at least one position")
    for p in ps:
        if not (0.0 < p <= 1.0):
            raise ScenarioError(f"{key} = {list(ps)!r}: every y/L must lie in (0, 1], got {p!r}")


def _validate_maneuver_kind(kind: str) -> bool:
    """Check the form of ``maneuver.kind``; True for a built-in (registered) kind.

    A ``FILE.py:Name`` must name an existing file; a ``module:Name`` or an entry point is only
    imported when the maneuver is built (:func:`mjslew.maneuvers.from_scenario`).
    """
    from mjslew.maneuvers import builtin_kinds, kinds as maneuver_kinds
    if kind in builtin_kinds():
        return True
    if ":" in kind:
        src, _, name = kind.rpartition(":")
        if not src or not name.isidentifier():
            raise ScenarioError(f"maneuver.kind = {kind!r}: expected FILE.py:Name or module:Name")
        if src.endswith(".py") and not Path(src).is_file():
            raise ScenarioError(f"maneuver.kind = {kind!r}: no such file {src!r}")
        return False
    if kind in maneuver_kinds():
        return False                                         # an entry point of mjslew.maneuvers
    raise ScenarioError(f"maneuver.kind = {kind!r}: must be one of {', '.join(maneuver_kinds())}, "
                        "a FILE.py:Name or a module:Name")


def _validate_table(m: "Maneuver") -> None:
    """``maneuver.kind = "table"``: the file reads (one line naming the row otherwise), c and tf
    are not given, and angle_deg agrees with what the table integrates to."""
    from mjslew.maneuvers.table import ANGLE_RTOL, read_table
    for key in ("c", "tf"):
        v = getattr(m, key)
        if v != 0:
            raise ScenarioError(f"maneuver.{key} = {v!r}: not used by maneuver.kind = 'table' (the table gives "
                                "Omega0'); leave it out")
    tab = read_table(m.file, m.interpolation)
    deg = math.degrees(tab.theta_f)
    if not abs(m.angle_deg - deg) <= ANGLE_RTOL * abs(deg):
        raise ScenarioError(f"maneuver.angle_deg = {m.angle_deg!r}: the table {m.file!r} integrates to "
                            f"{deg:.10g} deg (they must agree to {ANGLE_RTOL:g} relative; leave angle_deg out "
                            "to take the table's)")


def validate(s: Scenario) -> Scenario:
    """Check every value; raise :class:`ScenarioError` naming the first bad key."""
    if not (s.name.strip() and s.name.isprintable() and len(s.name) <= NAME_MAX):
        raise ScenarioError(f"name = {s.name[:NAME_MAX + 1]!r}: must be a non-empty single line of at most "
                            f"{NAME_MAX} printable characters")
    _positive("hub.radius", s.hub.radius) if s.hub.radius != 0 else None
    if s.hub.radius < 0:
        raise ScenarioError(f"hub.radius = {s.hub.radius!r}: must be >= 0")
    _positive("hub.mass", s.hub.mass)
    _positive("hub.inertia", s.hub.inertia)
    # A hub whose mass lies within radius r cannot have more inertia than a ring, m r^2.
    if s.hub.radius > 0 and s.hub.inertia > s.hub.mass * s.hub.radius**2 * (1 + 1e-12):
        raise ScenarioError(
            f"hub.inertia = {s.hub.inertia!r}: unsatisfiable for a hub of mass {s.hub.mass!r} kg "
            f"within radius {s.hub.radius!r} m (must be <= m r^2 = {s.hub.mass * s.hub.radius**2:.6g})")
    if s.appendages:
        if s.beam is not None:
            raise ScenarioError("beam: give either [beam] (the one-appendage shorthand) or [[appendages]], not both")
        s.vehicle                                            # noqa: B018 - validates every appendages.* key
    elif s.beam is None:
        raise ScenarioError("beam: missing (give a [beam] table, or [hub] with [[appendages]])")
    else:
        _positive("beam.length", s.beam.length)
        _positive("beam.rho", s.beam.rho)
        _positive("beam.EI", s.beam.EI)
        if not (0 <= s.beam.zeta < 1):
            raise ScenarioError(f"beam.zeta = {s.beam.zeta!r}: must lie in [0, 1)")
    m = s.maneuver
    if s.appendages and m.kind in VEHICLE_REFUSED_MANEUVERS:
        raise ScenarioError(f"maneuver.kind = {m.kind!r}: designed on the one-beam modes, not yet on a vehicle "
                            "with [[appendages]] (use bang-bang, smooth, table or your own maneuver)")
    builtin_kind = _validate_maneuver_kind(m.kind)
    if m.interpolation not in TABLE_INTERPOLATIONS:
        raise ScenarioError(f"maneuver.interpolation = {m.interpolation!r}: must be one of "
                            f"{', '.join(TABLE_INTERPOLATIONS)} (maneuver.kind = 'table')")
    if m.kind == "table":
        _validate_table(m)
    elif builtin_kind:
        if m.file:
            raise ScenarioError(f"maneuver.file = {m.file!r}: read only by maneuver.kind = 'table' "
                                f"(maneuver.kind = {m.kind!r}); leave it out")
        if m.interpolation != "constant":
            raise ScenarioError(f"maneuver.interpolation = {m.interpolation!r}: read only by maneuver.kind = "
                                f"'table' (maneuver.kind = {m.kind!r}); leave it out")
    if m.params and builtin_kind:
        raise ScenarioError(f"maneuver.params = {m.params!r}: read only by a user maneuver (FILE.py:Name, "
                            f"module:Name), not by maneuver.kind = {m.kind!r}; leave it out")
    if not (0 < abs(m.angle_deg) <= 3600):
        raise ScenarioError(f"maneuver.angle_deg = {m.angle_deg!r}: must be nonzero, |angle| <= 3600")
    if m.c < 0 or not math.isfinite(m.c):
        raise ScenarioError(f"maneuver.c = {m.c!r}: must be finite and > 0 (or 0 to derive it from maneuver.tf)")
    if m.tf < 0 or not math.isfinite(m.tf):
        raise ScenarioError(f"maneuver.tf = {m.tf!r}: must be finite and > 0 (or 0 to derive it from maneuver.c)")
    if m.kind != "table" and (m.c > 0) == (m.tf > 0):
        raise ScenarioError(f"maneuver.c = {m.c!r}, maneuver.tf = {m.tf!r}: give exactly one of them (> 0)")
    if not m.shaper_modes or any(not (1 <= k <= s.model.n_modes) for k in m.shaper_modes) \
            or len(set(m.shaper_modes)) != len(m.shaper_modes):
        raise ScenarioError(f"maneuver.shaper_modes = {list(m.shaper_modes)!r}: distinct modes in "
                            f"1..model.n_modes = {s.model.n_modes}, at least one")
    if not (0 < m.ei_tolerance < 1):
        raise ScenarioError(f"maneuver.ei_tolerance = {m.ei_tolerance!r}: must lie in (0, 1)")
    if m.post_s < 0 or not math.isfinite(m.post_s):
        raise ScenarioError(f"maneuver.post_s = {m.post_s!r}: must be finite and >= 0")
    if not (LINKS_RANGE[0] <= s.mujoco.links <= LINKS_RANGE[1]):
        raise ScenarioError(f"mujoco.links = {s.mujoco.links!r}: must lie in {LINKS_RANGE[0]}..{LINKS_RANGE[1]}")
    if s.mujoco.timestep < 0 or not math.isfinite(s.mujoco.timestep):
        raise ScenarioError(f"mujoco.timestep = {s.mujoco.timestep!r}: must be finite and > 0 (or 0 for automatic)")
    if s.mujoco.integrator not in _INTEGRATORS:
        raise ScenarioError(f"mujoco.integrator = {s.mujoco.integrator!r}: must be one of {', '.join(_INTEGRATORS)}")
    if s.mujoco.rule not in _RULES:
        raise ScenarioError(f"mujoco.rule = {s.mujoco.rule!r}: must be one of {', '.join(_RULES)}")
    if not (1 <= s.model.n_modes <= 30):
        raise ScenarioError(f"model.n_modes = {s.model.n_modes!r}: must lie in 1..30")
    if s.model.n_elements < max(4, 2 * s.model.n_modes):
        raise ScenarioError(f"model.n_elements = {s.model.n_elements!r}: must be >= max(4, 2 x model.n_modes)")
    if s.mujoco.rule == "calibrated" and s.mujoco.links < s.model.n_modes + 1:
        raise ScenarioError(f"mujoco.links = {s.mujoco.links!r}: the calibrated rule needs links > model.n_modes "
                            f"= {s.model.n_modes}")
    if s.fe.elements != 0 and not (FE_ELEMENTS_RANGE[0] <= s.fe.elements <= FE_ELEMENTS_RANGE[1]):
        raise ScenarioError(f"fe.elements = {s.fe.elements!r}: must be 0 (automatic) or lie in "
                            f"{FE_ELEMENTS_RANGE[0]}..{FE_ELEMENTS_RANGE[1]}")
    if not (math.isfinite(s.fe.timestep) and 0.0 <= s.fe.timestep <= 0.01):
        raise ScenarioError(f"fe.timestep = {s.fe.timestep!r}: must be 0 (automatic) or a step in (0, 0.01] s")
    for key in ("actuators", "sensors"):
        ps = getattr(s, key).positions
        if s.appendages:
            s.stations(key)                                  # each "NAME:y" / bare y/L, one line if bad
        else:
            for p in ps:
                if isinstance(p, str):
                    raise ScenarioError(f"{key}.positions = {list(ps)!r}: {p!r}: a 'NAME:y' address needs "
                                        "[[appendages]]; the one-beam [beam] takes bare y/L numbers")
            _positions(f"{key}.positions", ps)
    c = s.compensator
    if not (c.alpha >= 0 and math.isfinite(c.alpha)):
        raise ScenarioError(f"compensator.alpha = {c.alpha!r}: must be a finite number >= 0")
    if not (c.beta >= 0 and math.isfinite(c.beta)):
        raise ScenarioError(f"compensator.beta = {c.beta!r}: must be a finite number >= 0 (0 means 3 x alpha)")
    if not (1 <= c.n_modeled <= s.model.n_modes):
        raise ScenarioError(f"compensator.n_modeled = {c.n_modeled!r}: must lie in 1..model.n_modes = {s.model.n_modes}")
    if not (1 <= c.n_controlled <= c.n_modeled):
        raise ScenarioError(f"compensator.n_controlled = {c.n_controlled!r}: must lie in 1..compensator.n_modeled "
                            f"= {c.n_modeled}")
    if not (0 <= c.n_observed <= c.n_modeled - c.n_controlled):
        raise ScenarioError(f"compensator.n_observed = {c.n_observed!r}: must lie in 0..n_modeled - n_controlled "
                            f"= {c.n_modeled - c.n_controlled}")
    for k in c.disturbance_modes:
        if not (1 <= k <= c.n_controlled + c.n_observed):
            raise ScenarioError(f"compensator.disturbance_modes = {list(c.disturbance_modes)!r}: each must lie in "
                                f"1..n_controlled + n_observed = {c.n_controlled + c.n_observed}")
    if len(set(c.disturbance_modes)) != len(c.disturbance_modes):
        raise ScenarioError(f"compensator.disturbance_modes = {list(c.disturbance_modes)!r}: repeated mode")
    _positions("compensator.Ly_positions", c.Ly_positions, allow_empty=False)
    for key in ("q_weight", "r_weight", "qe_weight", "rigid_q", "rigid_r", "grid_dt", "S1_scale"):
        _positive(f"compensator.{key}", getattr(c, key))
    if not (c.rigid_alpha >= 0 and math.isfinite(c.rigid_alpha)):
        raise ScenarioError(f"compensator.rigid_alpha = {c.rigid_alpha!r}: must be a finite number >= 0")
    if c.observer_start not in ("paper", "continue"):
        raise ScenarioError(f"compensator.observer_start = {c.observer_start!r}: must be 'paper' or 'continue'")
    for key in ("q_weight", "r_weight", "qe_weight", "rigid_q", "rigid_r", "S1_scale"):
        v = getattr(c, key)
        if not (WEIGHT_RANGE[0] <= v <= WEIGHT_RANGE[1]):
            raise ScenarioError(f"compensator.{key} = {v!r}: must lie in [{WEIGHT_RANGE[0]:g}, {WEIGHT_RANGE[1]:g}]")
    for key in ("alpha", "beta", "rigid_alpha"):
        if getattr(c, key) > RATE_MAX:
            raise ScenarioError(f"compensator.{key} = {getattr(c, key)!r}: must be <= {RATE_MAX:g} 1/s "
                                "(faster convergence than the physics step can realise makes the DEs stiff)")
    if s.model.n_elements > N_ELEMENTS_MAX:
        raise ScenarioError(f"model.n_elements = {s.model.n_elements!r}: must be <= {N_ELEMENTS_MAX} "
                            "(the FEM converges at 4th order: 40 elements give 0.005 %)")
    for a in s.appendages:
        if a.length / s.mujoco.links < 1e-4 or a.beam_mass / s.mujoco.links < 1e-9:
            raise ScenarioError(f"appendages.{a.name}: length {a.length:g} m and beam mass {a.beam_mass:g} kg give "
                                f"links of {s.mujoco.links} shorter than 0.1 mm or lighter than 1e-9 kg "
                                "(MuJoCo cannot compile them)")
    if not s.appendages and (s.beam.length / s.mujoco.links < 1e-4 or s.beam_mass / s.mujoco.links < 1e-9):
        raise ScenarioError(f"beam.length = {s.beam.length!r}, beam.rho = {s.beam.rho!r}: a link of "
                            f"{s.mujoco.links} would be shorter than 0.1 mm or lighter than 1e-9 kg "
                            "(MuJoCo cannot compile it)")
    r = s.reference
    if any(not (f > 0 and math.isfinite(f)) for f in r.frequencies_hz):
        raise ScenarioError(f"reference.frequencies_hz = {list(r.frequencies_hz)!r}: every value must be a "
                            "finite number > 0 [Hz]")
    for key in ("total_mass", "inertia_cm"):
        v = getattr(r, key)
        if not (v >= 0 and math.isfinite(v)):
            raise ScenarioError(f"reference.{key} = {v!r}: must be a finite number >= 0 (0: not given)")
    if s.riccati_demo is not None:
        _validate_demo(s.riccati_demo)
    if s.truth is not None:
        for key in ("EI_scale", "rho_scale", "hub_inertia_scale"):
            v = getattr(s.truth, key)
            if not (TRUTH_SCALE[0] <= v <= TRUTH_SCALE[1]):
                raise ScenarioError(f"truth.{key} = {v!r}: must lie in [{TRUTH_SCALE[0]:g}, {TRUTH_SCALE[1]:g}] "
                                    "(a scale on the nominal value; the truth chain flies at the nominal "
                                    "timestep, whose stability margin is (1/0.6)^2 = 2.8 in stiffness/mass)")
        zetas = [(f"appendages.{a.name}.zeta", a.zeta) for a in s.appendages] or [("beam.zeta", s.beam.zeta)]
        for zkey, z in zetas:
            if not (0.0 <= s.truth.zeta_scale and z * s.truth.zeta_scale < 1.0):
                raise ScenarioError(f"truth.zeta_scale = {s.truth.zeta_scale!r}: must be >= 0 with "
                                    f"{zkey} x scale < 1 ({zkey} = {z!r})")
    if s.loop is not None:
        _validate_loop(s)
    if s.controller is not None and s.controller.kind == "paper" and m.kind != "bang-bang":
        raise ScenarioError(f"controller.kind = 'paper' with maneuver.kind = {m.kind!r}: "
                            "the compensator is designed for the bang-bang slew of eq. (10)")
    if s.controller is not None:
        if not s.controller.kind.strip():
            raise ScenarioError("controller.kind = '': must name a registered controller, FILE.py:Name "
                                "or module:Name (resolved when the run starts)")
    return s


def _validate_loop(s: "Scenario") -> None:
    lp = s.loop
    for key in ("noise_angle", "noise_rate", "noise_position", "noise_velocity", "rolloff_hz", "sample_hz",
                "beam_torque_limit"):
        v = getattr(lp, key)
        if not (v >= 0 and math.isfinite(v)):
            raise ScenarioError(f"loop.{key} = {v!r}: must be a finite number >= 0 (0: off)")
    if lp.seed < 0:
        raise ScenarioError(f"loop.seed = {lp.seed!r}: must be a non-negative integer")
    if not (0 <= lp.delay_steps <= 10_000):
        raise ScenarioError(f"loop.delay_steps = {lp.delay_steps!r}: must lie in 0..10000 physics steps")
    run_s = _known_run_length(s)
    dt = s.mujoco.timestep if s.fe.timestep == 0 else min(s.mujoco.timestep, s.fe.timestep)
    if lp.delay_steps and s.mujoco.timestep > 0 and run_s is not None and lp.delay_steps * dt >= run_s:
        raise ScenarioError(f"loop.delay_steps = {lp.delay_steps}: {lp.delay_steps * dt:.4g} s at mujoco.timestep "
                            f"= {dt:g} s, as long as the whole run ({run_s:.4g} s = t_f + maneuver.post_s): the "
                            "controller would never see a measurement")
    if lp.beam_torque_limit > 0 and s.controller is not None:
        scale = s.inertia_cm * abs(s.maneuver.accel)
        if lp.beam_torque_limit < SATURATION_MIN_FRACTION * scale:
            raise ScenarioError(f"loop.beam_torque_limit = {lp.beam_torque_limit!r}: below "
                                f"{SATURATION_MIN_FRACTION:g} x the slew's torque I_C c = {scale:.4g} N m, it "
                                "clips every beam command to nothing (0: no limit)")
    if lp.rolloff_order not in (1, 2):
        raise ScenarioError(f"loop.rolloff_order = {lp.rolloff_order!r}: must be 1 or 2")
    if not (0 <= lp.modal_filter_modes <= s.model.n_modes):
        raise ScenarioError(f"loop.modal_filter_modes = {lp.modal_filter_modes!r}: must lie in 0..model.n_modes "
                            f"= {s.model.n_modes} (0: off)")
    if lp.modal_filter_modes and len(s.sensors.positions) <= lp.modal_filter_modes + 1:
        raise ScenarioError(f"loop.modal_filter_modes = {lp.modal_filter_modes}: needs more sensor pairs than "
                            f"modes + 1 = {lp.modal_filter_modes + 1} (got {len(s.sensors.positions)}); with fewer "
                            "the fit keeps everything")
    if s.controller is None and any(getattr(lp, k) for k in ("noise_angle", "noise_rate", "noise_position",
                                                               "noise_velocity", "delay_steps", "rolloff_hz",
                                                               "sample_hz", "beam_torque_limit", "modal_filter_modes")):
        raise ScenarioError("loop: acts between plant and controller; add a [controller] table (closed loop)")


def _known_run_length(s: "Scenario"):
    """t_f + maneuver.post_s [s] when it follows from the scenario alone (bang-bang, smooth,
    table), else None (shaped, time-optimal and user slews are known only once built)."""
    m = s.maneuver
    if m.kind == "bang-bang":
        return m.duration + m.post_s
    if m.kind == "smooth":
        return math.sqrt(2.0) * m.duration + m.post_s       # h = sqrt(2 theta / c), t_f = 2 h
    if m.kind == "table":
        from mjslew.maneuvers.table import read_table
        return read_table(m.file, m.interpolation).tf + m.post_s
    return None


def _validate_demo(d: "RiccatiDemo") -> None:
    _positive("riccati_demo.omega1", d.omega1)
    if not math.isfinite(d.K22):
        raise ScenarioError(f"riccati_demo.K22 = {d.K22!r}: must be a finite number")
    if not (0 <= d.zeta < 1):
        raise ScenarioError(f"riccati_demo.zeta = {d.zeta!r}: must lie in [0, 1)")
    if not (0 <= d.phi0 <= 1e6):
        raise ScenarioError(f"riccati_demo.phi0 = {d.phi0!r}: must lie in [0, 1e6] rad^2/s^4")
    if not (0 < d.t_end <= 1e3):
        raise ScenarioError(f"riccati_demo.t_end = {d.t_end!r}: must lie in (0, 1000] s")
    if not d.alphas:
        raise ScenarioError("riccati_demo.alphas = []: needs at least one value")
    for a in d.alphas:
        if not (0 <= a <= RATE_MAX):
            raise ScenarioError(f"riccati_demo.alphas = {list(d.alphas)!r}: each must lie in [0, {RATE_MAX:g}] 1/s")


# --------------------------------------------------------------------------------------
# loading and overrides
# --------------------------------------------------------------------------------------

def builtin_names() -> list[str]:
    """Names of the scenarios shipped with the package."""
    pkg = resources.files("mjslew") / "scenarios"
    return sorted(p.name[:-5] for p in pkg.iterdir() if p.name.endswith(".toml"))


def _read_builtin(name: str) -> dict:
    pkg = resources.files("mjslew") / "scenarios" / f"{name}.toml"
    return tomllib.loads(pkg.read_text())


def _parse_toml_file(p: Path, source: str) -> dict:
    """The TOML table of a scenario file (UTF-8, a leading BOM allowed); one-line errors."""
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"scenario = {source!r}: not UTF-8 text (byte 0x{e.object[e.start]:02x} "
                            f"at offset {e.start}); TOML files must be UTF-8") from None
    except OSError as e:
        raise ScenarioError(f"scenario = {source!r}: cannot read ({e.strerror or e})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"scenario = {source!r}: invalid TOML ({e})") from None


def code_path(kind: Any, base_dir: Path) -> Any:
    """``kind`` with the file of a ``FILE.py:Name`` made absolute against ``base_dir``.

    Anything else (a registered kind, ``module:Name``, an absolute path, a non-string) is
    returned unchanged.  Used for ``controller.kind`` and ``maneuver.kind`` of a scenario file
    (``base_dir``: the file's directory), of ``--set`` and of a dict (the working directory),
    and by a sweep file for its own keys.
    """
    if not isinstance(kind, str):
        return kind
    src, sep, name = kind.rpartition(":")
    if not sep or not src.endswith(".py"):
        return kind
    p = Path(src).expanduser()
    return kind if p.is_absolute() else f"{(base_dir / p).resolve()}:{name}"


def data_path(value: Any, base_dir: Path) -> Any:
    """A data-file path (``maneuver.file``) made absolute against ``base_dir`` ("" and non-strings unchanged)."""
    if not isinstance(value, str) or not value:
        return value
    p = Path(value).expanduser()
    return value if p.is_absolute() else str((base_dir / p).resolve())


# (table, key, rewrite) of the keys that name a user file, resolved relative to where they are given
_PATH_KEYS = (("controller", "kind", code_path), ("maneuver", "kind", code_path),
              ("maneuver", "file", data_path))


def user_files(s: "Scenario") -> tuple:
    """The user's files a run of ``s`` reads, as absolute paths (existing or not).

    A ``FILE.py:Name`` ``controller.kind`` or ``maneuver.kind`` and a ``maneuver.file`` (kind
    ``"table"``), in that order.  Their content is part of what a run computes: a sweep that
    reuses rows keys them by it.
    """
    out = []
    kinds = [s.maneuver.kind] + ([s.controller.kind] if s.controller is not None else [])
    for kind in kinds[::-1]:
        src, sep, _ = kind.rpartition(":")
        if sep and src.endswith(".py"):
            out.append(str(Path(src).resolve()))
    if s.maneuver.kind == "table" and s.maneuver.file:
        out.append(str(Path(s.maneuver.file).resolve()))
    return tuple(out)


def _resolve_paths(data: dict, base_dir: Path) -> None:
    for table, key, fix in _PATH_KEYS:
        tab = data.get(table)
        if isinstance(tab, dict) and key in tab:
            tab[key] = fix(tab[key], base_dir)


def _layers(source, _seen: tuple = ()) -> tuple[dict, dict, str]:
    """(inherited, own, label) of a scenario source.

    ``inherited`` is what the source builds on (a built-in's whole table; a file's or dict's
    ``extends`` base, fully merged); ``own`` is what the user wrote in the file or dict itself,
    with its file paths made absolute; ``label`` names the source in messages.
    """
    if isinstance(source, dict):
        import copy
        own, base_dir, label = copy.deepcopy(source), Path.cwd(), "the scenario dict"
    elif not isinstance(source, (str, Path)):
        raise ScenarioError(f"scenario = {source!r}: must be a built-in name, a TOML path or a dict")
    elif str(source) in builtin_names():
        return _read_source(str(source)), {}, str(source)
    else:
        source = str(source)
        p = Path(source)
        if not (p.suffix == ".toml" or p.exists()):
            raise ScenarioError(f"scenario = {source!r}: not a built-in ({', '.join(builtin_names())}) "
                                "and not a TOML file")
        if p.is_dir():
            raise ScenarioError(f"scenario = {source!r}: is a directory, expected a TOML file")
        if not p.is_file():
            raise ScenarioError(f"scenario = {source!r}: no such file")
        own, base_dir, label = _parse_toml_file(p, source), p.resolve().parent, source
        own.setdefault("name", p.stem)
    _resolve_paths(own, base_dir)
    base = own.pop("extends", None)
    if base is None:
        return {}, own, label
    if isinstance(base, str) and base in builtin_names():
        return _read_source(base), own, label
    if not isinstance(base, str) or not base.endswith(".toml"):
        raise ScenarioError(f"extends = {base!r}: must name a built-in scenario ({', '.join(builtin_names())}) "
                            "or a TOML file (relative to the file that extends it)")
    f = (base_dir / base).resolve()
    here = (Path(source).resolve(),) if isinstance(source, (str, Path)) else ()
    if f in _seen or f in here:
        chain = " -> ".join(str(x.name) for x in (*_seen, *here, f))
        raise ScenarioError(f"extends = {base!r}: a cycle ({chain})")
    if not f.is_file():
        raise ScenarioError(f"extends = {base!r}: no such file {str(f)!r} (relative to {label})")
    if len(_seen) >= MAX_EXTENDS:
        raise ScenarioError(f"extends = {base!r}: more than {MAX_EXTENDS} files deep")
    inherited, parent_own, _ = _layers(str(f), (*_seen, *here))
    return _combine(inherited, parent_own), own, label


MAX_EXTENDS = 16     # files an extends chain may pass through


def _read_source(source: str) -> dict:
    """A built-in name, or a path to a TOML file. ``extends = "name"`` merges onto a base.

    Returns the merged plain table (what :func:`load` validates, before ``--set``); file paths
    in it are absolute (:func:`code_path`, :func:`data_path`).
    """
    if isinstance(source, str) and source in builtin_names():
        data = _read_builtin(source)
        data.setdefault("name", source)
        base = data.pop("extends", None)
        if base is None:
            return data
        inherited, own = _read_source(base), data
    else:
        inherited, own, _ = _layers(source)
    return _combine(inherited, own)


def _combine(inherited: dict, own: dict) -> dict:
    """``own`` merged onto ``inherited``: an own c or tf replaces the inherited other; for
    ``maneuver.kind = "table"`` the inherited c, tf and angle_deg are dropped and angle_deg is
    the table's unless the user gave it."""
    import copy
    data = copy.deepcopy(inherited)
    _deep_merge(data, copy.deepcopy(own))
    # the structure: own [[appendages]] replace an inherited [beam]; an own [beam] an inherited vehicle
    if "appendages" in own and "beam" not in own:
        data.pop("beam", None)
    elif "beam" in own and "appendages" not in own and "appendages" in inherited:
        b = own["beam"]
        if not (isinstance(b, dict) and all(k in b for k in ("length", "rho", "EI"))):
            raise ScenarioError(f"beam = {b!r}: the inherited scenario describes its structure with "
                                "[[appendages]]; set appendages.NAME.* (or give a whole [beam]: length, rho, EI)")
        data.pop("appendages", None)
    m, own_m = data.get("maneuver"), own.get("maneuver")
    own_m = own_m if isinstance(own_m, dict) else {}
    if isinstance(m, dict) and m.get("kind") == "table":
        for k in ("c", "tf", "angle_deg"):
            if k not in own_m:
                m.pop(k, None)
        if "angle_deg" not in m:
            from mjslew.maneuvers.table import read_table
            try:
                m["angle_deg"] = math.degrees(read_table(m.get("file", ""), m.get("interpolation", "constant"))
                                              .theta_f)
            except (ScenarioError, TypeError):
                pass                                     # validate() reports the table's problem
    return data


def _deep_merge(dst: dict, src: dict) -> None:
    """Merge ``src`` into ``dst`` (tables recursively).  c and tf are alternatives: a c (tf)
    merged into a table drops that table's tf (c) - the rule of an inherited value replaced."""
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _deep_merge(dst[k], v)
        else:
            dst[k] = v
        # c and tf are alternatives: giving one clears the other
        if k in ("c", "tf") and not isinstance(v, dict):
            dst.pop("tf" if k == "c" else "c", None)


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"beam.EI=300"`` -> (["beam", "EI"], 300.0). Values are TOML literals; a bare word (letters,
    digits and ``_-./:~``, e.g. ``zvd`` or ``my_slew.py:Slew``) is a string."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError(f"--set {text!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw and all(ch.isalnum() or ch in "_-./:~" for ch in raw):
            value = raw
        else:
            raise ScenarioError(f"--set {key}={raw}: value is not a TOML literal") from None
    return key.split("."), value


def _set_path(own: dict, inherited: dict, path: list, value, what: str) -> None:
    """Set ``path`` = ``value`` in ``own`` (creating tables), refusing to go through a value."""
    cur, inh = own, inherited
    for part in path[:-1]:
        inh = inh.get(part) if isinstance(inh, dict) else None
        if part not in cur and inh is not None and not isinstance(inh, dict):
            raise ScenarioError(f"{what} {'.'.join(path)}: {part!r} is not a table")
        nxt = cur.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"{what} {'.'.join(path)}: {part!r} is not a table")
        cur = nxt
    cur[path[-1]] = value


def _is_appendage_path(path: list) -> bool:
    """``appendages.NAME.key`` or ``appendages.NAME.segments.I.key`` (not the whole array)."""
    return len(path) >= 3 and path[0] == "appendages"


def _set_appendage(data: dict, path: list, value, what: str = "--set") -> None:
    """Set ``appendages.NAME.key`` / ``appendages.NAME.segments.I.key`` (I from 1) in the merged table."""
    key = ".".join(path)
    apps = data.get("appendages")
    if not isinstance(apps, list):
        raise ScenarioError(f"{what} {key}: the scenario has no [[appendages]] (the one-beam shorthand: "
                            "set beam.* instead)")
    name, rest = path[1], path[2:]
    hits = [a for a in apps if isinstance(a, dict) and a.get("name") == name]
    if not hits:
        have = ", ".join(str(a.get("name")) for a in apps if isinstance(a, dict))
        raise ScenarioError(f"{what} {key}: no appendage {name!r} (have: {have})")
    app = hits[0]
    if rest[0] == "segments" and len(rest) > 1:
        segs = app.get("segments")
        if len(rest) != 3:
            raise ScenarioError(f"{what} {key}: expected appendages.{name}.segments.I.KEY (I from 1)")
        if not isinstance(segs, list):
            raise ScenarioError(f"{what} {key}: appendage {name!r} is uniform (no segments); set "
                                f"appendages.{name}.{rest[2]}")
        try:
            i = int(rest[1])
        except ValueError:
            i = 0
        if not (1 <= i <= len(segs)) or str(i) != rest[1]:
            raise ScenarioError(f"{what} {key}: segment index {rest[1]!r} must be an integer in 1..{len(segs)}")
        if not isinstance(segs[i - 1], dict):
            raise ScenarioError(f"{what} {key}: appendages.{name}.segments[{i}] is not a table")
        segs[i - 1][rest[2]] = value
    elif len(rest) == 1:
        app[rest[0]] = value
    else:
        raise ScenarioError(f"{what} {key}: expected appendages.{name}.KEY or appendages.{name}.segments.I.KEY")


def _check_alternatives(own: dict, where: dict) -> None:
    """Both maneuver.c and maneuver.tf given (> 0) by the user: the "give exactly one" error."""
    m = own.get("maneuver")
    if not isinstance(m, dict):
        return
    c, tf = m.get("c"), m.get("tf")
    def given(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and v != 0
    if given(c) and given(tf):
        raise ScenarioError(f"maneuver.c = {c!r} ({where['c']}), maneuver.tf = {tf!r} ({where['tf']}): give "
                            "exactly one of them (> 0); the other is derived (set it to 0 to switch)")


def load(source: str | dict, overrides: list[str] | tuple[str, ...] = (), *,
         replace: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load a built-in scenario name, a TOML path or a dict, apply ``--set`` overrides, validate.

    Parameters
    ----------
    source : str or dict
        A built-in name (:func:`builtin_names`), a path to a TOML file, or a dict of the same
        tables.  A file or dict may ``extends = "<built-in>"``: its tables are merged onto the
        built-in's.  Relative paths in a file (``controller.kind`` / ``maneuver.kind`` of the form
        ``FILE.py:Name``, ``maneuver.file``) are resolved against the file's directory; in a dict
        and in ``overrides``, against the working directory.
    overrides : list of str
        ``dotted.key=value`` (TOML literal values, :func:`parse_override`): the user's own layer,
        together with the file or dict.
    replace : list of str
        Like ``overrides``, but applied last as a replacement of whatever came before (a tool that
        varies one key, e.g. ``maneuver.c``, over a user's scenario): ``maneuver.c`` given here
        drops a ``maneuver.tf`` of the user's, and vice versa.

    Layers and the ``c`` / ``tf`` rule: the built-in (or the ``extends`` base) is inherited; the
    file or dict and ``--set`` are the user's.  A ``c`` (``tf``) of the user's replaces an inherited
    ``tf`` (``c``); ``c`` and ``tf`` both > 0 in the user's layers (both in the file, or one in the
    file and one by ``--set``) is refused with one line naming where each came from.

    Returns
    -------
    Scenario
        Validated (:func:`validate`).

    Raises
    ------
    ScenarioError
        One line naming the key, the value and what is allowed.
    """
    inherited, own, label = _layers(source)
    where = {"c": label, "tf": label}
    cwd = Path.cwd()
    later = []                                  # appendages.NAME.*: set in the merged table
    for text in overrides:
        path, value = parse_override(text)
        if _is_appendage_path(path):
            later.append((path, value))
            continue
        for table, key, fix in _PATH_KEYS:
            if path == [table, key]:
                value = fix(value, cwd)
        _set_path(own, inherited, path, value, "--set")
        if path[0] == "maneuver" and len(path) == 2 and path[1] in where:
            where[path[1]] = "--set"
    _check_alternatives(own, where)
    data = _combine(inherited, own)
    for path, value in later:
        _set_appendage(data, path, value)
    for text in replace:
        path, value = parse_override(text)
        if _is_appendage_path(path):
            _set_appendage(data, path, value)
            continue
        for table, key, fix in _PATH_KEYS:
            if path == [table, key]:
                value = fix(value, cwd)
        cur = data
        for part in path[:-1]:
            nxt = cur.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ScenarioError(f"--set {'.'.join(path)}: {part!r} is not a table")
            cur = nxt
        _deep_merge(cur, {path[-1]: value})
    if "name" not in data:
        data["name"] = "unnamed"
    return validate(_from_dict(Scenario, data))
