"""The [loop] and [truth] tables: noise, roll-off, delay, sampling, saturation, model error.

Oracles: closed forms (an exact-hold first-order lag's step response, the critically damped
pair's continuous response, whole-step delays and holds), the scaling law of the chain's
frequencies with EI, and seeded reproducibility.
"""

import math

import numpy as np
import pytest

from mjslew import scenario
from mjslew.controllers.loop import LoopEffects, sample_steps
from mjslew.plants.layout import InputLayout, MeasurementLayout
from mjslew.run import run, truth_chain


class Recorder:
    """Inner controller: records what it is shown, returns a fixed large beam torque."""

    def __init__(self, n_u, u_beam=50.0):
        self.seen, self.n_u, self.u_beam = [], n_u, u_beam

    def reset(self):
        self.seen = []

    def step(self, t, y):
        self.seen.append((t, np.array(y)))
        u = np.zeros(self.n_u)
        u[3:] = self.u_beam
        return u


def _wrap(**kw):
    lp = scenario.Loop(**kw)
    lay, inp = MeasurementLayout(4), InputLayout(2)
    rec = Recorder(inp.size)
    return LoopEffects(rec, lp, lay, inp, dt=1e-3), rec, lay


def test_delay_is_whole_steps_and_hold_runs_every_k():
    w, rec, lay = _wrap(delay_steps=3, sample_hz=250.0)           # k = 4 at dt = 1 ms
    assert w.k == 4 == sample_steps(w.loop, 1e-3)
    for i in range(20):
        w.step(i * 1e-3, np.full(lay.size, float(i + 1)))
    times = [t for t, _ in rec.seen]
    assert np.allclose(times, np.arange(0, 20, 4) * 1e-3)         # called at steps 0, 4, 8, ...
    shown = [y[0] for _, y in rec.seen]
    assert shown == [0.0, 2.0, 6.0, 10.0, 14.0]                   # y of step i - 3 (zeros before)


def test_saturation_clips_beam_torques_only():
    w, rec, lay = _wrap(beam_torque_limit=7.5)
    u = w.step(0.0, np.zeros(lay.size))
    assert np.all(u[3:] == 7.5) and np.all(u[:3] == 0.0)


@pytest.mark.parametrize("order", [1, 2])
def test_rolloff_step_response(order):
    f, dt = 20.0, 1e-3
    w, rec, lay = _wrap(rolloff_hz=f, rolloff_order=order)
    n = 200
    for i in range(n):
        w.step(i * dt, np.ones(lay.size))
    beam = np.array([y[lay.sen_ang][0] for _, y in rec.seen])
    hub = np.array([y[lay.theta] for _, y in rec.seen])
    assert np.all(hub == 1.0)                                      # hub channels are not filtered
    t = (np.arange(n) + 1) * dt                                    # the filter has seen i + 1 samples
    wc = 2 * math.pi * f
    if order == 1:
        # an input held over each step through a first-order lag: exactly 1 - exp(-wc t)
        assert np.allclose(beam, 1 - np.exp(-wc * t), rtol=0, atol=1e-12)
    else:
        # two exact-hold lags in cascade, the second fed the first's updated output: the error
        # e2 obeys e2_n = q e2_{n-1} + a q^n (q = 1 - a = exp(-wc dt)), so
        # y_n = 1 - (1 + n a) q^n, which tends to the continuous critically damped pair
        # 1 - (1 + wc t) exp(-wc t) as dt -> 0 (n a -> wc t)
        a = 1 - math.exp(-wc * dt)
        nn = np.arange(1, n + 1)
        assert np.allclose(beam, 1 - (1 + nn * a) * (1 - a) ** nn, rtol=0, atol=1e-12)
        cont = 1 - (1 + wc * t) * np.exp(-wc * t)
        assert np.max(np.abs(beam - cont)) < wc * dt / 2              # O(wc dt) from the continuous pair


def test_noise_seeded_and_sized():
    sig = 1e-3
    a, ra, lay = _wrap(noise_angle=sig, seed=4)
    b, rb, _ = _wrap(noise_angle=sig, seed=4)
    c, rc, _ = _wrap(noise_angle=sig, seed=5)
    for w in (a, b, c):
        for i in range(4000):
            w.step(i * 1e-3, np.zeros(lay.size))
    ya = np.array([y for _, y in ra.seen])
    yb = np.array([y for _, y in rb.seen])
    yc = np.array([y for _, y in rc.seen])
    assert np.array_equal(ya, yb) and not np.array_equal(ya, yc)
    ang = ya[:, lay.sen_ang].ravel()
    # 16000 samples: the sample std is within 3 % of sigma with overwhelming probability (4.5 sigma)
    assert abs(ang.std() / sig - 1) < 0.03
    assert np.all(ya[:, lay.sen_rate] == 0.0)                      # rates got no noise
    a.reset()
    assert np.array_equal(np.array([y for _, y in ra.seen]).shape, (0,)) or ra.seen == []


def test_truth_scales_the_chain_not_the_model():
    s = scenario.load("paper-fig2")
    nominal = truth_chain(s)
    stiff = truth_chain(scenario.load("paper-fig2", ["truth.EI_scale=1.21"]))
    # K scales with EI and M does not: every elastic frequency by sqrt(1.21) = 1.1 (calibrated to
    # the scaled continuum, which scales exactly; calibration accepts 1e-9 relative)
    assert np.allclose(stiff.frequencies_hz / nominal.frequencies_hz, 1.1, rtol=1e-7)
    assert stiff.timestep == nominal.timestep                     # one grid for both plants
    heavy = truth_chain(scenario.load("paper-fig2", ["truth.hub_inertia_scale=2.0"]))
    assert not np.allclose(heavy.frequencies_hz, nominal.frequencies_hz, rtol=1e-6)


def test_loop_and_truth_runs_are_reproducible_and_bad_values_refused():
    ov = ["mujoco.links=16", "maneuver.post_s=0.3", "loop.noise_angle=1e-5", "loop.noise_rate=1e-4",
          "loop.seed=2", "truth.EI_scale=1.1"]
    a = run(scenario.load("paper-fig6", ov), ("linear",))
    b = run(scenario.load("paper-fig6", ov), ("linear",))
    c = run(scenario.load("paper-fig6", ov[:-2] + ["loop.seed=3"]), ("linear",))
    assert np.array_equal(a.trajectories["linear"].tip, b.trajectories["linear"].tip)
    assert not np.array_equal(a.trajectories["linear"].tip, c.trajectories["linear"].tip)
    for bad, key in (("loop.noise_angle=-1", "loop.noise_angle"), ("loop.rolloff_order=3", "loop.rolloff_order"),
                     ("truth.EI_scale=0", "truth.EI_scale"), ("loop.delay_steps=-1", "loop.delay_steps")):
        with pytest.raises(scenario.ScenarioError, match=key):
            scenario.load("paper-fig6", [bad])
    with pytest.raises(scenario.ScenarioError, match="controller"):
        scenario.load("paper-fig2", ["loop.noise_angle=1e-3"])      # open loop: nothing to disturb


def test_modal_filter_keeps_modeled_shapes_and_removes_the_rest():
    from mjslew.controllers import PlantContext
    from mjslew.maneuvers import from_scenario
    s = scenario.load("paper-fig6", ["loop.modal_filter_modes=7"])
    lay, inp = MeasurementLayout(len(s.sensors.positions)), InputLayout(len(s.actuators.positions))
    ctx = PlantContext(scenario=s, maneuver=from_scenario(s), dt=1e-3, layout=lay, inputs=inp, I_C=s.inertia_cm)
    Cy = ctx.linear_plant.Cy
    rec = Recorder(inp.size)
    w = LoopEffects(rec, s.loop, lay, inp, 1e-3, Cy=Cy)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(Cy.shape[1])
    y_model = Cy @ x                                   # what the 7-mode model can produce
    w.step(0.0, y_model)
    # a projector leaves its range alone: round-off of a 16 x 8 pinv (cond ~1e2), so 1e-10
    assert np.allclose(rec.seen[-1][1], y_model, rtol=0, atol=1e-10 * np.abs(y_model).max())
    # a residual pattern orthogonal to every modeled slope shape is removed entirely
    Cm = Cy[np.arange(lay.size)[lay.sen_ang]][:, np.any(Cy[np.arange(lay.size)[lay.sen_ang]] != 0, axis=0)]
    q, _ = np.linalg.qr(Cm, mode="complete")
    resid = q[:, Cm.shape[1]]                          # a unit vector orthogonal to span(C_M)
    y = y_model.copy()
    y[lay.sen_ang] += resid
    y[lay.sen_rate] += 2 * resid
    w.step(1e-3, y)
    assert np.allclose(rec.seen[-1][1], y_model, atol=1e-10)
    with pytest.raises(scenario.ScenarioError, match="modal_filter_modes"):
        scenario.load("paper-fig7", ["loop.modal_filter_modes=4"])     # 4 pairs <= 4 + 1


def test_linear_divergence_is_reported_with_its_time():
    """A 2-step delay destabilises the paper's loop on the linear model (robust-sampling sweep):
    the run must say so with a time, like MuJoCo's |tip| > 2 L rule, not report 100 ft of tip.
    On the 16-link chain's grid (1.04 ms a step: 2.1 ms of delay; at 48 links a step is 9x
    shorter and two of them do not destabilise the loop)."""
    from mjslew.errors import SimulationError
    s = scenario.load("paper-fig6", ["loop.delay_steps=2", "mujoco.links=16"])
    with pytest.raises(SimulationError, match=r"linear model: diverged \(\|tip\| > 2 L") as e:
        run(s, ("linear",))
    assert 0.0 < e.value.t <= s.maneuver.duration + s.maneuver.post_s
    res = run(s, ("linear",), failures="record")
    assert set(res.failures) == {"linear"} and res.failures["linear"].t == e.value.t
