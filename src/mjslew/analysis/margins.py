r"""Stability margins of the sampled closed loop on the design model, the linear plant and the
MuJoCo truth (issue 20).

The loop is the one :mod:`mjslew.analysis.spillover` predicts the spectral radius of: per
physics step dt,

    plant        x_{k+1} = A x_k + B u_k,            y_k = C x_k
    compensator  w_{k+1} = F w_k + G y_k,            u_k = H w_k + J y_k      (w_k = z_{k-1})

with (F, G, H, J) the compensator's exact per-step maps
(:func:`mjslew.analysis.spillover.compensator_maps`) and (A, B, C) one of three plants:

* ``design_model`` - the quasimodal model of ``compensator.n_modeled`` modes the compensator
  was designed on (nominal parameters, no residual flexibility);
* ``linear`` - the linear plant as ``mjslew run`` flies it: ``model.n_modes`` modes, with the
  residual-flexibility feedthrough when ``model.residual_flexibility`` (then y_k gets
  D_y u_{k-1}, a state u_{k-1} is added);
* ``mujoco`` - the chain linearised by ``mjd_transitionFD`` with the control callback detached
  (:func:`mjslew.analysis.spillover.truth_maps`, ``[truth]`` scales applied).

Both linear plants are probed exactly through their own RK4 step (:meth:`LinearPlant.step`,
linear in (x, u) at a given time; the maneuver's affine load is subtracted).  A
``loop.delay_steps`` = d measurement delay is a shift register of d y-vectors on the plant's
output; the other ``[loop]`` effects (noise, roll-off, hold, saturation, modal filter) are
not part of the loop here (:attr:`LoopSet.notes` says so when they are set).  The Exudyn FE
plant has no per-step linearisation in mjslew (its implicit ANCF step is not exposed as a map;
finite-differencing it would cost a Newton solve per state per probe), so it has no margins.

Convention (negative feedback, as python-control): the loop broken at the plant input is
L_i(z) = -K(z) P(z) (nu x nu), at the output L_o(z) = -P(z) K(z) (ny x ny), with
P(z) = C (zI - A)^-1 B, K(z) = H (zI - F)^-1 G + J, z = exp(j w dt).  Then

* **loop-at-a-time** (one channel broken, the others closed): l_i = 1 / [(I + L)^-1]_ii - 1.
  Gain margin [dB] -20 log10 |l_i| at a phase crossover (l_i real negative; the crossover
  nearest 0 dB is reported, negative: a gain *decrease* destabilises), phase margin [deg]
  angle(l_i) + 180 at a gain crossover |l_i| = 1 (the smallest in magnitude), delay margin
  tau = min over gain crossovers of ((angle(l_i) + pi) mod 2 pi) / w [s] and tau / dt
  [physics steps], and the symmetric (skew 0) disk margin
  alpha = 1 / max_w |S_ii - 1/2|,  S_ii = 1 / (1 + l_i)  (Seiler, Packard & Gahinet 2020;
  ``control.disk_margins(skew=0)`` computes the same for a SISO loop) with its gain
  equivalent +- 20 log10((1 + alpha/2) / (1 - alpha/2)) [dB] and phase equivalent
  2 atan(alpha/2) [deg].
* **all channels at once**: a common gain k on every compensator output (exact, by bisection
  on the closed-loop spectral radius of the loop with u scaled by k), a common phase and a
  common delay from the characteristic loci (eigenvalues of L(e^{j w dt}) crossing the unit
  circle; exact for a delay common to all channels, e.g. ``loop.delay_steps``), and the disk
  margin from the unstructured bound 1 / max_w sigma_max(S - I/2) (python-control's MIMO
  ``disk_margins`` needs slycot's mu routine AB13MD, absent here; the unstructured bound is a
  lower bound of that margin, so it is conservative).  Common gain, phase and delay are the
  same whether the loop is broken at the input or the output (a scalar commutes with K and P).

Crossings are located on a dense grid (log-spaced to the Nyquist frequency pi/dt, plus
points around every lightly damped pole of the plant and the compensator) and refined by
``scipy.optimize.brentq`` on the exact response.  Frequencies are reported in Hz.  A closed
loop with spectral radius >= 1 has no margins: it is reported unstable, with its growth rate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PLANTS", "TIMES", "SampledLoop", "Margin", "LoopMargins", "LoopSet", "linear_maps",
           "scenario_loops", "frequency_grid", "Response", "siso_margins", "common_gain_margin",
           "loop_margins", "analyse", "margin_metrics", "METRIC_KEYS", "markdown", "sigma_plot",
           "nyquist_plot", "delay_loop", "growth_rate", "measured_growth", "to_json"]

PLANTS = ("design_model", "linear", "mujoco")
TIMES = ("post", "t0", "t1")
# Metric keys of margin_metrics, per plant (prefix "<plant>.")
METRIC_KEYS = ("margin_delay_s", "margin_delay_steps", "margin_disk", "margin_gain_db", "margin_phase_deg",
               "margin_freq_hz", "margin_spectral_radius")

# Frequency grid: log-spaced points from W_LO [rad/s] to pi/dt, and POLE_PTS points within
# +-POLE_SPAN half-power widths of each lightly damped pole (a zeta = 0.01 resonance is
# 2 zeta w wide; 3000 log points alone space 0.6 % apart, coarser than that peak).
W_LO = 1e-2
N_LOG = 3000
POLE_PTS, POLE_SPAN = 14, 4.0           # an even count: no point exactly on an undamped pole
# The modal (eigenvector) evaluation of P and K is checked against a direct solve at a few
# frequencies; above this relative error (a near-defective A: the rigid modes are double
# integrators at z = 1) the direct solve is used everywhere.
MODAL_RTOL = 1e-7
# Common-gain search: up to GAIN_SPAN_DB either way in GAIN_STEP_DB steps, then bisection to
# GAIN_TOL_DB (the reported dB digits).
GAIN_SPAN_DB, GAIN_STEP_DB, GAIN_TOL_DB = 60.0, 2.0, 1e-4


# --------------------------------------------------------------------------------------------
# the loops
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class SampledLoop:
    """One sampled loop: plant (A, B, C) and compensator (F, G, H, J) per step dt [s].

    ``A`` (nx, nx), ``B`` (nx, nu) [per N, N m], ``C`` (ny, nx); ``F`` (nw, nw), ``G`` (nw, ny),
    ``H`` (nu, nw), ``J`` (nu, ny); the compensator is u = K(z) y (positive feedback; the
    margins use L = -K P).  ``plant``: its name, ``time``: ``"post"``, ``"t0"``, ``"t1"`` or
    ``"t=<s>"``, ``t`` [s] the frozen time, ``inputs`` / ``outputs``: channel names.
    """
    plant: str
    time: str
    t: float
    dt: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    J: np.ndarray
    inputs: tuple
    outputs: tuple

    def closed_loop(self, k=1.0) -> np.ndarray:
        """The closed-loop step matrix on (x_k, w_k) with the compensator's output scaled by k.

        k: a scalar or (nu,) per channel (complex allowed: a phase rotation)."""
        k = np.broadcast_to(np.asarray(k), (self.B.shape[1],))
        Bk = self.B * k
        return np.block([[self.A + Bk @ self.J @ self.C, Bk @ self.H], [self.G @ self.C, self.F]])

    def radius(self, k=1.0) -> float:
        """Spectral radius of :meth:`closed_loop` (dimensionless; < 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop(k)))))


def linear_maps(plant, t: float, dt: float):
    """The linear plant's RK4 step from t to t + dt [s] as exact maps (A, B) and its output C.

    :meth:`mjslew.plants.linear.LinearPlant.step` is affine in (x, u) at given times (the
    maneuver's load -Omega0' Psi_e is the constant part), so unit probes minus the response to
    (0, 0) give the matrices to round-off.  With residual flexibility the output is
    y_k = C_y x_k + D_y u_{k-1}: the state is extended by u_{k-1}.

    Returns
    -------
    A (n, n), B (n, 3 + p), C (ny, n); n = 6 + 2N (+ 3 + p with residual flexibility).
    """
    n, nu = plant.n, 3 + plant.p
    x0 = plant.step(t, np.zeros(n), np.zeros(nu), dt)
    A = np.empty((n, n))
    B = np.empty((n, nu))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        A[:, i] = plant.step(t, e, np.zeros(nu), dt) - x0
    for j in range(nu):
        e = np.zeros(nu)
        e[j] = 1.0
        B[:, j] = plant.step(t, np.zeros(n), e, dt) - x0
    C = plant.Cy
    if plant.residual is not None and np.any(plant.Dy):
        A = np.block([[A, np.zeros((n, nu))], [np.zeros((nu, n + nu))]])
        B = np.vstack([B, np.eye(nu)])
        C = np.hstack([C, plant.Dy])
    return A, B, C


def delay_loop(loop: SampledLoop, d: int) -> SampledLoop:
    """``loop`` with a measurement delay of d physics steps (the compensator sees y_{k-d}).

    A shift register of d output vectors on the plant: exactly what
    :class:`mjslew.controllers.loop.LoopEffects` does with ``loop.delay_steps`` = d.
    """
    if d <= 0:
        return loop
    A, B, C = loop.A, loop.B, loop.C
    nx, ny = A.shape[0], C.shape[0]
    n = nx + d * ny
    Ad = np.zeros((n, n))
    Ad[:nx, :nx] = A
    Ad[nx:nx + ny, :nx] = C
    for i in range(1, d):
        Ad[nx + i * ny:nx + (i + 1) * ny, nx + (i - 1) * ny:nx + i * ny] = np.eye(ny)
    Bd = np.vstack([B, np.zeros((d * ny, B.shape[1]))])
    Cd = np.zeros((ny, n))
    Cd[:, nx + (d - 1) * ny:] = np.eye(ny)
    return SampledLoop(plant=loop.plant, time=loop.time, t=loop.t, dt=loop.dt, A=Ad, B=Bd, C=Cd, F=loop.F,
                       G=loop.G, H=loop.H, J=loop.J, inputs=loop.inputs, outputs=loop.outputs)


@dataclass(frozen=True, eq=False)
class LoopSet:
    """The loops of one scenario: ``loops`` (plant, time) -> :class:`SampledLoop`, ``notes``."""
    scenario: str
    loops: dict
    notes: tuple
    times: dict                 # time key -> t [s]
    dt: float


def _names(s):
    from mjslew.plants.layout import MeasurementLayout
    p, m2 = len(s.actuators.positions), len(s.sensors.positions)
    ins = ("T1", "T2", "T3") + tuple(f"Te_{i + 1}" for i in range(p))
    lay = MeasurementLayout(m2)
    outs = ["dx", "dy", "dtheta", "dx'", "dy'", "dtheta'"]
    outs += [f"ang_{j + 1}" for j in range(m2)] + [f"rate_{j + 1}" for j in range(m2)]
    assert len(outs) == lay.size
    return ins, tuple(outs)


def _resolve_times(man, dt, times):
    """Time keys -> frozen times [s]: post = t_f + dt, t0 = t_0 + dt, t1 = t_1, or a number."""
    out = {}
    for key in times:
        if key == "post":
            out["post"] = man.tf + dt
        elif key == "t0":
            out["t0"] = man.t0 + dt
        elif key == "t1":
            if getattr(man, "t1", None) is None:
                from mjslew.errors import ScenarioError
                raise ScenarioError("--times t1: this maneuver has no switch t_1; use post, t0 or a time in s")
            out["t1"] = float(man.t1)
        else:
            out[f"t={float(key):g}"] = float(key)
    return out


def scenario_loops(s, *, times=("post",), plants=PLANTS, chain=None, controller=None) -> LoopSet:
    """The sampled loops of scenario ``s`` at the given times on the given plants.

    Parameters
    ----------
    s : mjslew.scenario.Scenario
        Closed loop (``controller`` set) by a linear-probeable controller (the paper's
        compensator, the LQG).
    times : iterable of ``"post"``, ``"t0"``, ``"t1"`` or times [s].
    plants : subset of :data:`PLANTS`.
    chain, controller : the truth chain and the controller, if already built (a sweep
        worker's ``res.chain``, ``res.controller``; a :class:`LoopEffects` wrapper is unwrapped
        and its delay kept).

    Raises
    ------
    ScenarioError
        Open loop, or a controller whose step cannot be probed as a linear map.
    """
    from mjslew.analysis.spillover import _one_beam_only
    _one_beam_only(s, "margins")
    from mjslew import maneuvers
    from mjslew.analysis import spillover as sp
    from mjslew.controllers import PlantContext, make as make_controller
    from mjslew.controllers import loop as loop_effects
    from mjslew.errors import ScenarioError
    from mjslew.model import quasimodal
    from mjslew.plants.layout import InputLayout, MeasurementLayout
    from mjslew.plants.linear import LinearPlant
    from mjslew.run import truth_chain
    if s.controller is None:
        raise ScenarioError(f"scenario {s.name!r}: open loop (no [controller]); margins need a closed loop")
    man = maneuvers.from_scenario(s)
    chain = chain if chain is not None else truth_chain(s)
    dt = chain.timestep
    notes = []
    lp_s = s.loop
    if loop_effects.sample_steps(lp_s, dt) != 1:
        raise ScenarioError(f"loop.sample_hz = {s.loop.sample_hz}: a held, slower compensator is not a "
                            "per-step map; margins need the compensator at every physics step")
    if controller is None:
        ctx = PlantContext(scenario=s, maneuver=man, dt=dt, layout=MeasurementLayout(len(s.sensors.positions)),
                           inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
        controller = make_controller(s, ctx)
    ctl = getattr(controller, "inner", controller)
    if not (callable(getattr(ctl, "linear_maps", None)) or hasattr(ctl, "previous_step")):
        raise ScenarioError(f"controller.kind = {s.controller.kind!r}: its step is not a linear map mjslew can "
                            "probe (the paper's compensator and the LQG are); no margins")
    d = int(lp_s.delay_steps) if lp_s is not None else 0
    other = [k for k in ("noise_angle", "noise_rate", "noise_position", "noise_velocity", "rolloff_hz",
                         "beam_torque_limit", "modal_filter_modes") if lp_s is not None and getattr(lp_s, k)]
    if other:
        notes.append(f"[loop] {', '.join(other)} set but not part of these linear loops")
    if d:
        notes.append(f"loop.delay_steps = {d}: the measurement delay is in every loop")
    tt = _resolve_times(man, dt, times)
    ins, outs = _names(s)
    lin = {}
    if "design_model" in plants:
        qm = quasimodal.from_scenario(s, n_modes=int(s.compensator.n_modeled))
        lin["design_model"] = LinearPlant(qm, man)
    if "linear" in plants:
        qm = quasimodal.from_scenario(s)
        lin["linear"] = LinearPlant(qm, man, qm.residual() if s.model.residual_flexibility else None)
    if ("design_model" in plants and "linear" in plants and int(s.compensator.n_modeled) == int(s.model.n_modes)
            and not s.model.residual_flexibility):
        notes.append(f"design_model = linear here (both {s.model.n_modes} modes, no residual flexibility)")
    notes.append("fe: no margins (the Exudyn plant has no per-step linearisation in mjslew)")
    loops = {}
    for key, t in tt.items():
        F, G, H, J = sp.compensator_maps(ctl, t, t + dt)
        for name in plants:
            if name == "mujoco":
                A, B, C = sp.truth_maps(chain, man, t, I_C=s.inertia_cm)
            else:
                A, B, C = linear_maps(lin[name], t, dt)
            lp = SampledLoop(plant=name, time=key, t=t, dt=dt, A=A, B=B, C=C, F=F, G=G, H=H, J=J,
                             inputs=ins, outputs=outs)
            loops[(name, key)] = delay_loop(lp, d)
    return LoopSet(scenario=s.name, loops=loops, notes=tuple(notes), times=tt, dt=dt)


# --------------------------------------------------------------------------------------------
# frequency response
# --------------------------------------------------------------------------------------------

class _Modal:
    """G(z) = C (zI - A)^-1 B + D evaluated in modal form, or by direct solves if that is inaccurate."""

    def __init__(self, A, B, C, D=None):
        self.A, self.B, self.C = A, B, C
        self.D = np.zeros((C.shape[0], B.shape[1])) if D is None else D
        self.lam, V = np.linalg.eig(A)
        try:
            self.Bm = np.linalg.solve(V, B)
            self.Cm = C @ V
            zs = np.exp(1j * np.array([0.013, 0.31, 1.7, 2.9]))
            err = max(np.linalg.norm(self._modal(np.array([z]))[0] - self._direct(z)) /
                      max(np.linalg.norm(self._direct(z)), 1e-300) for z in zs)
            self.modal = bool(err < MODAL_RTOL)
        except np.linalg.LinAlgError:
            self.modal = False

    def _direct(self, z):
        n = self.A.shape[0]
        return self.C @ np.linalg.solve(z * np.eye(n) - self.A, self.B) + self.D

    def _modal(self, z):
        r = 1.0 / (z[:, None] - self.lam[None, :])
        return np.einsum("ik,fk,kj->fij", self.Cm, r, self.Bm, optimize=True) + self.D

    def __call__(self, z) -> np.ndarray:
        """(nf, ny, nu) at the points z (nf,)."""
        z = np.atleast_1d(np.asarray(z, dtype=complex))
        if self.modal:
            out = np.empty((len(z), self.C.shape[0], self.B.shape[1]), dtype=complex)
            step = max(1, int(4e6 // max(self.lam.size * self.C.shape[0] * self.B.shape[1], 1)))
            for i in range(0, len(z), step):
                out[i:i + step] = self._modal(z[i:i + step])
            return out
        return np.array([self._direct(zz) for zz in z])


class Response:
    """Frequency responses of a :class:`SampledLoop`: P, K, L = -K P (input), -P K (output).

    Evaluate at angular frequencies w [rad/s] (z = exp(j w dt)).
    """

    def __init__(self, loop: SampledLoop):
        self.loop = loop
        self.P = _Modal(loop.A, loop.B, loop.C)
        self.K = _Modal(loop.F, loop.G, loop.H, loop.J)

    def z(self, w):
        """z = exp(j w dt) on the unit circle at angular frequencies ``w`` [rad/s]."""
        return np.exp(1j * np.asarray(w, dtype=float) * self.loop.dt)

    def L_in(self, w) -> np.ndarray:
        """(nf, nu, nu) the loop broken at the plant input, -K P."""
        z = self.z(np.atleast_1d(w))
        return -np.einsum("fij,fjk->fik", self.K(z), self.P(z))

    def L_out(self, w) -> np.ndarray:
        """(nf, ny, ny) the loop broken at the plant output, -P K."""
        z = self.z(np.atleast_1d(w))
        return -np.einsum("fij,fjk->fik", self.P(z), self.K(z))


def _sens(L):
    n = L.shape[-1]
    return np.linalg.inv(np.eye(n)[None] + L)


def frequency_grid(loop: SampledLoop, n_log: int = N_LOG) -> np.ndarray:
    """Angular frequencies [rad/s]: log-spaced W_LO .. pi/dt plus points around lightly damped poles.

    Around each pole z_p of the plant and the compensator (s_p = ln z_p / dt with
    w_p = |Im s_p|, sigma_p = |Re s_p|), POLE_PTS points in w_p +- POLE_SPAN max(sigma_p,
    1e-4 w_p), so no resonance peak falls between grid points.
    """
    wN = math.pi / loop.dt
    w = [np.geomspace(W_LO, wN, n_log)]
    for M in (loop.A, loop.F):
        lam = np.linalg.eigvals(M)
        lam = lam[(np.abs(lam) > 1e-6) & (lam.imag > 0)]
        s = np.log(lam) / loop.dt
        for sp in s:
            wp, sg = abs(sp.imag), max(abs(sp.real), 1e-4 * abs(sp.imag))
            w.append(wp + POLE_SPAN * sg * np.linspace(-1, 1, POLE_PTS))
    w = np.concatenate(w)
    return np.unique(w[(w >= W_LO) & (w <= wN)])


# --------------------------------------------------------------------------------------------
# margins
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Margin:
    """Margins of one loop break (NaN / inf where no crossing; frequencies in Hz).

    ``where``: ``"input T1"``, ``"input all"``, ``"output all"``, ``"output ang_3"``, ...
    ``gain_db`` [dB] (negative: a gain decrease destabilises), ``phase_deg`` [deg],
    ``delay_s`` [s] and ``delay_steps`` [physics steps], ``disk`` alpha (dimensionless),
    ``disk_gain_db`` [dB] (+- this), ``disk_phase_deg`` [deg]; each with its ``*_hz``.
    """
    where: str
    gain_db: float = float("inf")
    gain_hz: float = float("nan")
    phase_deg: float = float("inf")
    phase_hz: float = float("nan")
    delay_s: float = float("inf")
    delay_steps: float = float("inf")
    delay_hz: float = float("nan")
    disk: float = float("nan")
    disk_gain_db: float = float("nan")
    disk_phase_deg: float = float("nan")
    disk_hz: float = float("nan")
    how: str = ""


def _disk_equivalents(alpha: float):
    """Symmetric disk margin alpha -> (gain [dB], phase [deg]) it guarantees (skew 0)."""
    g = (1 + alpha / 2) / (1 - alpha / 2) if alpha < 2 else float("inf")
    return (20 * math.log10(g) if math.isfinite(g) else float("inf"),
            math.degrees(2 * math.atan(alpha / 2)))


def _roots(f, w, vals):
    """Refined roots of f(w) (scalar real) where vals (f on the grid w) changes sign."""
    from scipy.optimize import brentq
    out = []
    sgn = np.sign(vals)
    for i in np.flatnonzero(sgn[:-1] * sgn[1:] < 0):
        try:
            out.append(brentq(f, w[i], w[i + 1], xtol=1e-12 * w[i + 1], rtol=1e-12))
        except ValueError:
            out.append(0.5 * (w[i] + w[i + 1]))
    return out


def siso_margins(ev, w, *, dt: float, where: str = "", l=None) -> Margin:
    """Gain, phase, delay and disk margins of a SISO loop l(w) (negative feedback).

    Parameters
    ----------
    ev : callable, w (nf,) [rad/s] -> l (nf,) complex: the exact loop response.
    w : (nf,) the grid [rad/s], ascending.
    dt : the step [s] (delay in steps; 0 for a continuous-time loop).
    l : ev(w) if already computed.
    """
    l = ev(w) if l is None else l
    two_pi = 2 * math.pi
    kw = dict(where=where)
    # gain crossovers |l| = 1: phase margin and delay margin
    wc = _roots(lambda x: abs(ev(np.array([x]))[0]) - 1.0, w, np.abs(l) - 1.0)
    if wc:
        lc = ev(np.array(wc))
        ph = np.angle(lc) + math.pi                         # phase above -180 deg
        pm = (ph + math.pi) % two_pi - math.pi              # in (-pi, pi]
        i = int(np.argmin(np.abs(pm)))
        lag = ph % two_pi                                   # lag that reaches -180 deg
        tau = lag / np.asarray(wc)
        j = int(np.argmin(tau))
        kw.update(phase_deg=math.degrees(pm[i]), phase_hz=wc[i] / two_pi, delay_s=float(tau[j]),
                  delay_steps=float(tau[j] / dt) if dt else float("nan"), delay_hz=wc[j] / two_pi)
    # phase crossovers: l real negative
    wp = [x for x in _roots(lambda x: ev(np.array([x]))[0].imag, w, l.imag)]
    for end in (0, -1):                                     # w -> 0 or Nyquist: l may be real there
        if l[end].real < 0 and abs(l[end].imag) <= 1e-9 * abs(l[end]):
            wp.append(w[end])
    if wp:
        lp = ev(np.array(wp))
        ok = lp.real < 0
        if ok.any():
            gm = -20 * np.log10(np.abs(lp[ok]))
            i = int(np.argmin(np.abs(gm)))
            kw.update(gain_db=float(gm[i]), gain_hz=float(np.asarray(wp)[ok][i]) / two_pi)
    # symmetric disk margin: alpha = 1 / max |S - 1/2|
    a = np.abs(1.0 / (1.0 + l) - 0.5)
    i = int(np.argmax(a))
    wd, amax = w[i], a[i]
    if 0 < i < len(w) - 1:
        from scipy.optimize import minimize_scalar
        r = minimize_scalar(lambda x: -abs(1.0 / (1.0 + ev(np.array([x]))[0]) - 0.5),
                            bounds=(w[i - 1], w[i + 1]), method="bounded", options={"xatol": 1e-10 * w[i]})
        if -r.fun > amax:
            wd, amax = float(r.x), -float(r.fun)
    alpha = 1.0 / amax
    g, p = _disk_equivalents(alpha)
    kw.update(disk=float(alpha), disk_gain_db=g, disk_phase_deg=p, disk_hz=float(wd) / two_pi,
              how="loop-at-a-time")
    return Margin(**kw)


def common_gain_margin(loop: SampledLoop):
    """The common gain margin [dB] (all compensator outputs scaled by one k), exact.

    The smallest |20 log10 k| at which the closed loop's spectral radius reaches 1, searched
    on k > 1 and k < 1 up to :data:`GAIN_SPAN_DB` and bisected to :data:`GAIN_TOL_DB`; and
    the frequency [Hz] of the eigenvalue on the unit circle there (angle / (2 pi dt)).
    Returns (gain_db, hz); (inf, nan) when none within the span.
    """
    best = (float("inf"), float("nan"))
    for sign in (1.0, -1.0):
        prev = 0.0
        for db in np.arange(GAIN_STEP_DB, GAIN_SPAN_DB + 1e-9, GAIN_STEP_DB):
            if loop.radius(10 ** (sign * db / 20)) >= 1.0:
                lo, hi = prev, db
                while hi - lo > GAIN_TOL_DB:
                    mid = 0.5 * (lo + hi)
                    if loop.radius(10 ** (sign * mid / 20)) >= 1.0:
                        hi = mid
                    else:
                        lo = mid
                lam = np.linalg.eigvals(loop.closed_loop(10 ** (sign * hi / 20)))
                z = lam[np.argmax(np.abs(lam))]
                if hi < abs(best[0]):
                    best = (sign * hi, abs(np.angle(z)) / (2 * math.pi * loop.dt))
                break
            prev = db
    return best


def _loci_crossings(Lfun, w, Lgrid):
    """Gain crossovers of the characteristic loci: (w, lambda) where an eigenvalue of L(w) has |lambda| = 1."""
    def count(L):
        return int(np.sum(np.abs(np.linalg.eigvals(L)) > 1.0))
    cnt = np.sum(np.abs(np.linalg.eigvals(Lgrid)) > 1.0, axis=1)
    out = []
    for i in np.flatnonzero(np.diff(cnt) != 0):
        lo, hi, clo = w[i], w[i + 1], cnt[i]
        for _ in range(50):
            if hi - lo <= 1e-11 * hi:
                break
            mid = 0.5 * (lo + hi)
            if count(Lfun(np.array([mid]))[0]) == clo:
                lo = mid
            else:
                hi = mid
        x = 0.5 * (lo + hi)
        lam = np.linalg.eigvals(Lfun(np.array([x]))[0])
        out.append((x, lam[np.argmin(np.abs(np.abs(lam) - 1.0))]))
    return out


def _common_margin(resp, loop, w, Lin, Lout) -> tuple:
    """'input all' and 'output all' margins (see the module docstring)."""
    two_pi = 2 * math.pi
    gdb, ghz = common_gain_margin(loop)
    kw = dict(gain_db=gdb, gain_hz=ghz)
    cr = _loci_crossings(resp.L_in, w, Lin)
    if cr:
        wc = np.array([c[0] for c in cr])
        ph = np.angle(np.array([c[1] for c in cr])) + math.pi
        pm = (ph + math.pi) % two_pi - math.pi
        i = int(np.argmin(np.abs(pm)))
        tau = (ph % two_pi) / wc
        j = int(np.argmin(tau))
        kw.update(phase_deg=math.degrees(pm[i]), phase_hz=wc[i] / two_pi, delay_s=float(tau[j]),
                  delay_steps=float(tau[j] / loop.dt), delay_hz=wc[j] / two_pi)
    out = []
    for where, L in (("input all", Lin), ("output all", Lout)):
        S = _sens(L)
        n = L.shape[-1]
        smax = np.linalg.svd(S - 0.5 * np.eye(n)[None], compute_uv=False)[:, 0]
        i = int(np.argmax(smax))
        alpha = 1.0 / smax[i]
        g, p = _disk_equivalents(alpha)
        out.append(Margin(where=where, **kw, disk=float(alpha), disk_gain_db=g, disk_phase_deg=p,
                          disk_hz=w[i] / two_pi, how="common gain/phase/delay; disk: unstructured sigma bound"))
    return out[0], out[1]


@dataclass(frozen=True, eq=False)
class LoopMargins:
    """Margins of one :class:`SampledLoop` (``stable`` False: ``margins`` empty, say so)."""
    plant: str
    time: str
    t: float
    dt: float
    radius: float
    stable: bool
    growth_per_s: float                      # ln(radius) / dt [1/s]
    inputs: list = field(default_factory=list)      # Margin per input channel (loop-at-a-time)
    input_all: Margin | None = None
    output_all: Margin | None = None
    output_worst: Margin | None = None       # the output channel with the smallest disk margin
    limiting: str = ""                       # the input channel with the smallest disk margin
    w: np.ndarray | None = None              # the grid [rad/s]
    sv_L: np.ndarray | None = None           # (nf, nu) singular values of L_in
    sv_S: np.ndarray | None = None           # (nf, nu) singular values of S_in
    l_limiting: np.ndarray | None = None     # (nf,) loop-at-a-time response of the limiting channel
    l_inputs: np.ndarray | None = None       # (nf, nu) loop-at-a-time responses of every input channel
    wall_s: float = 0.0


def growth_rate(radius: float, dt: float) -> float:
    """ln(rho) / dt [1/s]: the closed loop's slowest decay (negative) or fastest growth."""
    return math.log(radius) / dt if radius > 0 else float("-inf")


def measured_growth(t, x, t_start: float, t_end: float, *, window: float) -> float:
    """Growth rate [1/s] of a flown signal: the slope of ln(max |x| per window) over [t_start, t_end].

    Parameters
    ----------
    t : (T,) sample times [s]; x : (T,) the signal (a tip deflection [m], a high-passed one, ...).
    window : envelope window [s], at least one period of the oscillation that dominates.
    Compared with :func:`growth_rate` of the loop's spectral radius: a growing mode grows
    at ln(rho) / dt once it dominates the envelope.
    """
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    edges = np.arange(t_start, t_end - window + 1e-12, window)
    env = np.array([np.max(np.abs(x[(t >= a) & (t < a + window)])) for a in edges])
    return float(np.polyfit(edges + 0.5 * window, np.log(env), 1)[0])


def loop_margins(loop: SampledLoop, *, outputs: bool = True, curves: bool = True, n_log: int = N_LOG) -> LoopMargins:
    """Every margin of one loop (module docstring); an unstable loop gets none.

    ``outputs``: also the output loop-at-a-time channels and the output disk margin;
    ``curves``: keep the singular values and the limiting channel's response for plots.
    """
    t0 = time.perf_counter()
    rho = loop.radius()
    base = dict(plant=loop.plant, time=loop.time, t=loop.t, dt=loop.dt, radius=rho,
                growth_per_s=growth_rate(rho, loop.dt))
    resp = Response(loop)
    w = frequency_grid(loop, n_log)
    Lin = resp.L_in(w)
    if rho >= 1.0:
        sv = np.linalg.svd(Lin, compute_uv=False) if curves else None
        svs = np.linalg.svd(_sens(Lin), compute_uv=False) if curves else None
        return LoopMargins(**base, stable=False, w=w if curves else None, sv_L=sv, sv_S=svs,
                           wall_s=time.perf_counter() - t0)
    Sin = _sens(Lin)
    chans = []
    for i, name in enumerate(loop.inputs):
        def ev(x, i=i):
            S = _sens(resp.L_in(x))
            return 1.0 / S[:, i, i] - 1.0
        chans.append(siso_margins(ev, w, dt=loop.dt, where=f"input {name}", l=1.0 / Sin[:, i, i] - 1.0))
    lim = int(np.argmin([c.disk for c in chans]))
    if outputs:
        Lout = resp.L_out(w)
        a_all, o_all = _common_margin(resp, loop, w, Lin, Lout)
        Sout = _sens(Lout)
        # the output channel with the smallest disk margin (1 / max |S_jj - 1/2|), then its margins
        dj = np.max(np.abs(np.einsum("fjj->fj", Sout) - 0.5), axis=0)
        j = int(np.argmax(dj))

        def evo(x, j=j):
            return 1.0 / _sens(resp.L_out(x))[:, j, j] - 1.0
        o_worst = siso_margins(evo, w, dt=loop.dt, where=f"output {loop.outputs[j]}", l=1.0 / Sout[:, j, j] - 1.0)
    else:
        a_all, _ = _common_margin(resp, loop, w, Lin, Lin)
        o_all = o_worst = None
    out = LoopMargins(**base, stable=True, inputs=chans, input_all=a_all, output_all=o_all, output_worst=o_worst,
                      limiting=loop.inputs[lim], w=w if curves else None,
                      sv_L=np.linalg.svd(Lin, compute_uv=False) if curves else None,
                      sv_S=np.linalg.svd(Sin, compute_uv=False) if curves else None,
                      l_limiting=(1.0 / Sin[:, lim, lim] - 1.0) if curves else None,
                      l_inputs=(1.0 / np.einsum("fii->fi", Sin) - 1.0) if curves else None,
                      wall_s=time.perf_counter() - t0)
    return out


def analyse(s, *, times=("post",), plants=PLANTS, chain=None, controller=None, outputs=True, curves=True):
    """:func:`scenario_loops` then :func:`loop_margins` of each: (LoopSet, {(plant, time): LoopMargins})."""
    ls = scenario_loops(s, times=times, plants=plants, chain=chain, controller=controller)
    return ls, {k: loop_margins(lp, outputs=outputs, curves=curves) for k, lp in ls.loops.items()}


def margin_metrics(scenario, *, chain=None, controller=None, plants=PLANTS) -> dict:
    """Margin columns of a sweep row: the post-maneuver loop on each plant.

    Per plant (``"<plant>.<key>"``, keys :data:`METRIC_KEYS`): ``margin_delay_s`` and
    ``margin_delay_steps`` (a delay common to every channel [s], [physics steps]),
    ``margin_disk`` (the smallest input-channel disk margin alpha), ``margin_gain_db`` and
    ``margin_phase_deg`` (the smallest input-channel loop-at-a-time margins, by magnitude),
    ``margin_freq_hz`` (where the limiting disk margin is set [Hz]) and
    ``margin_spectral_radius``.  An unstable loop: radius only, the margins None.  JSON-ready
    (None for NaN / inf).  ``chain``, ``controller``: reuse a run's (``res.chain``,
    ``res.controller``) to skip a second design.
    """
    ls = scenario_loops(scenario, times=("post",), plants=plants, chain=chain, controller=controller)
    row = {}

    def fin(x):
        return float(x) if x is not None and math.isfinite(x) else None
    for (name, _), lp in ls.loops.items():
        m = loop_margins(lp, outputs=False, curves=False, n_log=1500)
        r = {k: None for k in METRIC_KEYS}
        r["margin_spectral_radius"] = fin(m.radius)
        if m.stable:
            lim = min(m.inputs, key=lambda c: c.disk)
            r.update(margin_delay_s=fin(m.input_all.delay_s), margin_delay_steps=fin(m.input_all.delay_steps),
                     margin_disk=fin(lim.disk), margin_freq_hz=fin(lim.disk_hz),
                     margin_gain_db=fin(min((c.gain_db for c in m.inputs), key=abs)),
                     margin_phase_deg=fin(min((c.phase_deg for c in m.inputs), key=abs)))
        row.update({f"{name}.{k}": v for k, v in r.items()})
    return row


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------

def _f(x, fmt=".3g"):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "none"
    return format(x, fmt)


def _row(m: Margin) -> str:
    return (f"| {m.where} | {_f(m.gain_db, '.2f')} @ {_f(m.gain_hz)} | {_f(m.phase_deg, '.1f')} @ {_f(m.phase_hz)} "
            f"| {_f(m.delay_s * 1e3 if math.isfinite(m.delay_s) else m.delay_s, '.4g')} ms = "
            f"{_f(m.delay_steps, '.3g')} steps @ {_f(m.delay_hz)} | {_f(m.disk, '.3f')} "
            f"(+-{_f(m.disk_gain_db, '.2f')} dB, {_f(m.disk_phase_deg, '.1f')} deg) @ {_f(m.disk_hz)} |")


def markdown(ls: LoopSet, res: dict) -> str:
    """margins.md: one table per (plant, time) loop, then the notes."""
    out = [f"# Stability margins: {ls.scenario}", "",
           f"Physics step dt = {ls.dt * 1e3:.4g} ms (delay margins in these steps); frequencies in Hz; "
           "gain margin: the phase crossover nearest 0 dB (negative: a gain decrease destabilises); "
           "disk margin alpha symmetric (skew 0) with its guaranteed gain and phase. "
           "Loop-at-a-time rows break one channel with the others closed; 'input all' is a common gain "
           "(exact, closed-loop eigenvalues), common phase and common delay (characteristic loci) on every "
           "channel, and the unstructured disk bound 1/max sigma(S - I/2).", ""]
    summary = ["| plant | time | t [s] | spectral radius | growth [1/s] | delay margin [ms / steps] | "
               "smallest disk margin (channel) | gain margin [dB] | phase margin [deg] |",
               "|---|---|---|---|---|---|---|---|---|"]
    for (name, key), m in res.items():
        if not m.stable:
            summary.append(f"| {name} | {key} | {m.t:.4g} | {m.radius:.8f} | {m.growth_per_s:.4g} | "
                           "**unstable** | - | - | - |")
            continue
        lim = min(m.inputs, key=lambda c: c.disk)
        summary.append(f"| {name} | {key} | {m.t:.4g} | {m.radius:.8f} | {m.growth_per_s:.4g} | "
                       f"{_f(m.input_all.delay_s * 1e3, '.4g')} / {_f(m.input_all.delay_steps, '.3g')} | "
                       f"{_f(lim.disk, '.3f')} ({lim.where.split()[-1]}, {_f(lim.disk_hz)} Hz) | "
                       f"{_f(min((c.gain_db for c in m.inputs), key=abs), '.2f')} | "
                       f"{_f(min((c.phase_deg for c in m.inputs), key=abs), '.1f')} |")
    out += ["## Summary", ""] + summary + [""]
    for (name, key), m in res.items():
        out += [f"## {name}, {key} (t = {m.t:.4g} s)", ""]
        if not m.stable:
            out += [f"Unstable: spectral radius {m.radius:.8f} (growth {m.growth_per_s:.4g} 1/s); no margins.", ""]
            continue
        out += ["| break | gain margin dB @ Hz | phase margin deg @ Hz | delay margin @ Hz | disk margin @ Hz |",
                "|---|---|---|---|---|"]
        out += [_row(c) for c in m.inputs] + [_row(m.input_all)]
        if m.output_all is not None:
            out += [_row(m.output_all), _row(m.output_worst)]
        out += ["", f"Limiting input channel (smallest disk margin): {m.limiting}.", ""]
    if ls.notes:
        out += ["## Notes", ""] + [f"* {n}" for n in ls.notes] + [""]
    return "\n".join(out)


COLORS = {"design_model": "tab:green", "linear": "tab:blue", "mujoco": "tab:red"}


def sigma_plot(res: dict, path, *, time_key: str = "post", title: str = "") -> None:
    """Singular values of L_in and S_in vs frequency, every plant on one figure (PNG)."""
    from mjslew.analysis.plots import _subplots, save
    fig, (a1, a2) = _subplots(2, figsize=(8, 7), sharex=True)
    for (name, key), m in res.items():
        if key != time_key or m.w is None:
            continue
        hz = m.w / (2 * math.pi)
        c = COLORS.get(name, "k")
        for ax, sv in ((a1, m.sv_L), (a2, m.sv_S)):
            ax.loglog(hz, sv[:, 0], color=c, lw=1.0, label=f"{name} (max)" + ("" if m.stable else ", unstable"))
            ax.loglog(hz, sv[:, -1], color=c, lw=0.6, ls=":", label=f"{name} (min)")
    a1.axhline(1.0, color="k", lw=0.5)
    a1.set_ylabel(r"$\sigma(L_i)$, $L_i = -KP$")
    a2.set_ylabel(r"$\sigma(S_i)$, $S_i = (I + L_i)^{-1}$")
    a2.set_xlabel("frequency [Hz]")
    a1.legend(fontsize=7, ncol=3)
    a1.set_title(title or f"loop broken at the plant input, {time_key}")
    for ax in (a1, a2):
        ax.grid(True, which="both", lw=0.3)
    save(fig, path)


def nyquist_plot(res: dict, path, *, time_key: str = "post", title: str = "") -> None:
    """Nyquist view near -1 of one input channel (loop-at-a-time) on every plant (PNG).

    The channel: the limiting one (smallest disk margin) of the MuJoCo loop, else of the first
    stable loop; positive frequencies only."""
    from mjslew.analysis.plots import _subplots, save
    fig, ax = _subplots(1, figsize=(6.5, 6))
    th = np.linspace(0, 2 * math.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.7", lw=0.6)
    ax.plot([-1], [0], "k+", ms=12)
    stable = [(n, m) for (n, k), m in res.items() if k == time_key and m.l_inputs is not None]
    ref = dict(stable).get("mujoco") or (stable[0][1] if stable else None)
    ch = ref.limiting if ref is not None else ""
    for name, m in stable:
        names = [c.where.split(" ", 1)[1] for c in m.inputs]
        l = m.l_inputs[:, names.index(ch)]
        ax.plot(l.real, l.imag, color=COLORS.get(name, "k"), lw=0.9, label=f"{name}: input {ch}"
                + (" (limiting)" if m.limiting == ch else ""))
    ax.set_xlim(-3, 2)
    ax.set_ylim(-2.5, 2.5)
    ax.set_aspect("equal")
    ax.set_xlabel("Re l")
    ax.set_ylabel("Im l")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or f"Nyquist, input {ch} (the others closed), {time_key}")
    save(fig, path)


def to_json(ls: LoopSet, res: dict) -> dict:
    """The margins as a JSON-ready dict (curves left out)."""
    import dataclasses
    loops = []
    for (name, key), m in res.items():
        d = {"plant": name, "time": key, "t_s": m.t, "dt_s": m.dt, "spectral_radius": m.radius,
             "growth_per_s": m.growth_per_s, "stable": m.stable, "limiting_input": m.limiting or None,
             "inputs": [dataclasses.asdict(c) for c in m.inputs]}
        for k in ("input_all", "output_all", "output_worst"):
            v = getattr(m, k)
            d[k] = dataclasses.asdict(v) if v is not None else None
        loops.append(d)
    return {"scenario": ls.scenario, "dt_s": ls.dt, "times": ls.times, "notes": list(ls.notes), "loops": loops}
