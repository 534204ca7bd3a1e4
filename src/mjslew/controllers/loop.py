"""What lies between the plant and the controller: noise, roll-off, delay, sampling, saturation.

The ``[loop]`` table of a scenario (:class:`mjslew.scenario.Loop`) wraps any controller in
:class:`LoopEffects`, applied on both plants alike, in this order at every physics step:

1. white sensor noise, per channel group (hub/beam angles, rates, mass-centre position and
   velocity), from ``numpy.random.default_rng(loop.seed)`` (restarted by ``reset``);
2. a roll-off low-pass on the beam sensor channels: a first-order lag at ``rolloff_hz``, or two
   in cascade (a critically damped pair) for ``rolloff_order = 2``, each exact for an input held
   over the step, y_f <- y_f + (1 - exp(-2 pi f dt)) (y - y_f);
3. a delay of ``delay_steps`` physics steps (the controller sees y(t - k dt); zeros before);
4. sampled-data control: the controller runs every ``k = round(1 / (sample_hz dt))`` steps,
   designed for that period (the run builds it with ``ctx.dt = k dt``), its u held meanwhile;
5. beam-torque saturation: each T_e clipped to +-``beam_torque_limit``;

and, with ``modal_filter_modes = n``, before everything the beam sensor angles (and rates)
are replaced by their least-squares fit on the rigid rotation and the first n elastic modes'
slope shapes (the sensor rows of the model's C_y, eq. 1), which removes what the other modes
put into a dense array (a modal filter; it needs more sensor pairs than n + 1).

The wrapper has no compiled form, so on MuJoCo the loop runs the Python callback (the paper's
compensator step inside it is still the compiled one).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LoopEffects", "sample_steps", "check_rate", "active"]


def active(lp) -> bool:
    """True when a ``[loop]`` table changes anything (an all-default table is the ideal loop)."""
    return lp is not None and any(getattr(lp, k) for k in (
        "noise_angle", "noise_rate", "noise_position", "noise_velocity", "delay_steps", "rolloff_hz",
        "sample_hz", "beam_torque_limit", "modal_filter_modes"))


def check_rate(lp, dt: float, duration: float) -> None:
    """Refuse a controller rate above the physics rate 1/dt [Hz] or below two samples per run.

    Raises :class:`~mjslew.errors.ScenarioError` naming ``loop.sample_hz`` and the range.
    """
    from mjslew.errors import ScenarioError
    if lp is None or not lp.sample_hz:
        return
    hi, lo = 1.0 / dt, 2.0 / duration
    if not (lo <= lp.sample_hz <= hi * (1 + 1e-9)):
        raise ScenarioError(f"loop.sample_hz = {lp.sample_hz!r}: must lie in [{lo:.3g}, {hi:.6g}] Hz (at most "
                            f"the physics rate 1/dt, dt = {dt:.4g} s; at least two samples in the "
                            f"{duration:.3g} s run; 0: every step)")
    k = sample_steps(lp, dt)
    eff = 1.0 / (k * dt)
    if abs(eff - lp.sample_hz) > 0.05 * lp.sample_hz:
        near = sorted({max(1, k - 1), k, k + 1})
        opts = " or ".join(f"{1.0 / (j * dt):.4g} Hz (every {j} step{'s' if j > 1 else ''})" for j in near)
        raise ScenarioError(f"loop.sample_hz = {lp.sample_hz!r}: the controller runs every whole number of "
                            f"physics steps (dt = {dt:.4g} s); the nearest rates are {opts}: choose one, or "
                            "set mujoco.timestep")


def sample_steps(lp, dt: float) -> int:
    """Physics steps per controller sample: round(1 / (sample_hz dt)), at least 1 (dt in s)."""
    if lp is None or not lp.sample_hz:
        return 1
    return max(1, int(round(1.0 / (lp.sample_hz * dt))))


class LoopEffects:
    """A controller seen through noise, roll-off, delay, sampling and saturation.

    Parameters
    ----------
    inner : Controller
        The controller (designed for the sample period ``k dt``).
    loop : mjslew.scenario.Loop
        The effects.
    layout, inputs : MeasurementLayout, InputLayout
        Named slices of y and u (:mod:`mjslew.plants.layout`).
    dt : float
        Physics step [s].
    Cy : np.ndarray, optional
        The model's measurement matrix (:attr:`mjslew.plants.linear.LinearPlant.Cy`), for
        ``modal_filter_modes``.
    """

    def __init__(self, inner, loop, layout, inputs, dt: float, Cy=None):
        self.inner, self.loop, self.dt = inner, loop, float(dt)
        self.P = None
        if loop.modal_filter_modes:
            if Cy is None:
                raise ValueError("modal_filter_modes needs the model's C_y")
            rows = np.arange(layout.size)[layout.sen_ang]
            cols = np.flatnonzero(np.any(Cy[rows] != 0.0, axis=0))     # v3, then v_e (modes 1..N)
            Cm = Cy[np.ix_(rows, cols[:1 + loop.modal_filter_modes])]
            self.P = Cm @ np.linalg.pinv(Cm)                          # orthogonal projector on span(C_M)
        self.k = sample_steps(loop, dt)
        n = layout.size
        sigma = np.zeros(n)
        P, R = layout.hub_pos.start, layout.hub_rate.start
        sigma[P + layout.X] = sigma[P + layout.Y] = loop.noise_position
        sigma[R + layout.X] = sigma[R + layout.Y] = loop.noise_velocity
        sigma[P + layout.THETA] = loop.noise_angle
        sigma[R + layout.THETA] = loop.noise_rate
        sigma[layout.sen_ang] = loop.noise_angle
        sigma[layout.sen_rate] = loop.noise_rate
        self.sigma = sigma
        self.beam_rows = np.r_[np.arange(n)[layout.sen_ang], np.arange(n)[layout.sen_rate]]
        self.a = 1.0 - math.exp(-2.0 * math.pi * loop.rolloff_hz * dt) if loop.rolloff_hz > 0 else 0.0
        self.beam_u = inputs.beam
        self.ang, self.rate = layout.sen_ang, layout.sen_rate
        self.n_y = n
        self.reset()

    def reset(self) -> None:
        """Restart the noise stream (same seed), the filters, the delay line and the hold."""
        self.inner.reset()
        self.rng = np.random.default_rng(self.loop.seed)
        self.f1 = np.zeros(len(self.beam_rows))
        self.f2 = np.zeros(len(self.beam_rows))
        self.line = [np.zeros(self.n_y) for _ in range(self.loop.delay_steps)]
        self.u = None
        self.i = 0

    def step(self, t: float, y: np.ndarray) -> np.ndarray:
        """u at physics time t [s] from the true measurement y (layout units: m, rad, m/s, rad/s)."""
        y = np.array(y, dtype=float)
        if self.P is not None:
            y[self.ang] = self.P @ y[self.ang]
            y[self.rate] = self.P @ y[self.rate]
        if self.sigma.any():
            y += self.sigma * self.rng.standard_normal(self.n_y)
        if self.a:
            b = y[self.beam_rows]
            self.f1 += self.a * (b - self.f1)
            if self.loop.rolloff_order == 2:
                self.f2 += self.a * (self.f1 - self.f2)
                y[self.beam_rows] = self.f2
            else:
                y[self.beam_rows] = self.f1
        if self.line:
            self.line.append(y)
            y = self.line.pop(0)
        if self.u is None or self.i % self.k == 0:
            u = np.array(self.inner.step(t, y), dtype=float)
            lim = self.loop.beam_torque_limit
            if lim > 0:
                u[self.beam_u] = np.clip(u[self.beam_u], -lim, lim)
            self.u = u
        self.i += 1
        return self.u

    def estimates(self) -> dict:
        """The inner controller's estimates (``tip_est`` [m], ``f_est``), if it has them."""
        f = getattr(self.inner, "estimates", None)
        return f() if callable(f) else {}

    def summary(self) -> dict:
        """The inner controller's summary plus the loop's settings (k: steps per sample)."""
        f = getattr(self.inner, "summary", None)
        out = dict(f()) if callable(f) else {}
        out["loop"] = {"steps_per_sample": self.k, "sample_period_s": self.k * self.dt}
        return out

    @property
    def design(self):
        """The inner controller's design (the paper's compensator), or None."""
        return getattr(self.inner, "design", None)
