"""``[loop]`` effects measured on real MuJoCo runs (issue 18, the audit's survivors).

The survivors: the steps-per-sample rounding, saturation applied to every input instead of
the beam torques only, and the hub-rate noise level.  Each is checked here on what a run
records (the actuator commands at every physics step, what the controller was shown) and
against numbers computed in the test, not taken from the code:

* hold: the beam command changes every round(T_s / h) physics steps (T_s = 1 / sample_hz,
  h the chain's step), on two rates that straddle a whole number of steps (9.6 h and
  10.4 h: round gives 10 for both, floor 9 / ceil 11), and the controller is told that
  period as ctx.dt;
* saturation: a controller that asks for more than the limit on every input gets the beam
  torques clipped to the limit and T1, T2, T3 (minus the plant's feedforward) untouched;
* noise: the noise the controller saw (y with noise minus y of the same run without; the
  controller returns zeros so the state does not depend on the noise) has, per channel
  group, the standard deviation of its key, within the chi-square spread of the sample.

The controller is a user file (``FILE.py:Name``) that records; it flies paper-fig6's
16-link chain open loop (plus the feedforward) for the slew and 0.1 s after.
"""
import math
import textwrap

import numpy as np
import pytest
from scipy.stats import chi2

from mjslew import maneuvers, scenario
from mjslew.model import mjcf
from mjslew.plants.layout import MeasurementLayout
from mjslew.plants.mujoco import feedforward
from mjslew.run import run

RECORDER = textwrap.dedent('''
    import numpy as np

    class Recorder:
        """Records (t, y) and returns params: hub = [T1, T2, T3], beam = T_e (sign alternating
        per actuator, magnitude growing by one per call when ramp is set)."""

        def __init__(self, scenario, ctx):
            self.inp, self.dt = ctx.inputs, ctx.dt
            p = scenario.controller.params
            self.hub = np.array(p.get("hub", [0.0, 0.0, 0.0]), dtype=float)
            self.beam, self.ramp = float(p.get("beam", 0.0)), bool(p.get("ramp", False))
            self.seen = []

        def reset(self):
            self.seen = []

        def step(self, t, y):
            self.seen.append((t, np.array(y, dtype=float)))
            u = np.zeros(self.inp.size)
            u[:3] = self.hub
            nb = self.inp.size - 3
            mag = self.beam * (len(self.seen) if self.ramp else 1.0)
            u[3:] = mag * (-1.0) ** np.arange(nb)
            return u
''')


@pytest.fixture(scope="module")
def recorder(tmp_path_factory):
    path = tmp_path_factory.mktemp("loopctl") / "recorder.py"
    path.write_text(RECORDER)
    return f"{path}:Recorder"


def _scenario(kind, *extra):
    return scenario.load("paper-fig6", ["mujoco.links=16", "maneuver.post_s=0.1",
                                        f"controller.kind='{kind}'", *extra])


def _fly(s):
    h = mjcf.build(s).timestep
    res = run(s, ("mujoco",), output_dt=h)           # a sample at every physics step
    tr = res.trajectories["mujoco"]
    assert np.allclose(np.diff(tr.t), h, rtol=1e-9)
    return res, tr, h


def _inner(res):
    c = res.controller
    return getattr(c, "inner", c)


@pytest.mark.parametrize("steps", [9.6, 10.4])
def test_the_hold_is_round_of_the_sample_period_in_physics_steps(recorder, steps):
    h = mjcf.build(_scenario(recorder)).timestep
    f = 1.0 / (steps * h)                              # T_s = steps x h
    k = int(round(steps))                              # the expected hold: 10 steps
    s = _scenario(recorder, f"loop.sample_hz={f!r}", "controller.params={beam=0.001, ramp=true}")
    res, tr, h = _fly(s)
    u = tr.controls[:, 3]                              # the first beam torque, +/- 0.001 n per call
    changes = np.flatnonzero(np.diff(u) != 0.0) + 1    # steps where a new command starts
    holds = np.diff(np.r_[0, changes, len(u)])
    # every hold is k steps (the last may be cut by the end of the run)
    assert np.all(holds[:-1] == k), np.unique(holds[:-1])
    assert 1 <= holds[-1] <= k
    inner = _inner(res)
    times = np.array([t for t, _ in inner.seen])
    assert len(times) == len(holds)
    # the controller runs at steps 0, k, 2k, ... (times to the round-off of i h)
    assert np.allclose(times, np.arange(len(times)) * k * h, rtol=0, atol=1e-9)
    # and was designed for that period
    assert inner.dt == pytest.approx(k * h, rel=1e-12)


def test_saturation_clips_the_beam_torques_and_not_the_hub(recorder):
    lim = 5.0
    hub = [10.0, -10.0, 20.0]                          # every hub input beyond the limit too
    s = _scenario(recorder, f"loop.beam_torque_limit={lim}", f"controller.params={{hub={hub}, beam=50.0}}")
    res, tr, h = _fly(s)
    U = tr.controls
    n = len(tr.t)
    man = maneuvers.from_scenario(s)
    ff = feedforward(man, s.inertia_cm, n, h)          # the plant's hub torque of the slew, per step
    # beam: exactly +-lim (alternating sign per actuator as asked, 50 N m clipped)
    sign = (-1.0) ** np.arange(U.shape[1] - 3)
    assert np.array_equal(U[:, 3:], np.broadcast_to(lim * sign, U[:, 3:].shape))
    # hub: what was asked, not clipped (the feedforward on T3 is the plant's, up to 179 N m;
    # 1e-9 N m: the round-off of adding it)
    assert np.array_equal(U[:, 0], np.full(n, hub[0])) and np.array_equal(U[:, 1], np.full(n, hub[1]))
    assert np.abs(U[:, 2] - ff - hub[2]).max() < 1e-9


def test_noise_the_controller_sees_has_the_keys_standard_deviations(recorder):
    sig = {"noise_angle": 2e-4, "noise_rate": 3e-3, "noise_position": 5e-3, "noise_velocity": 7e-4}
    noisy = _scenario(recorder, "loop.seed=11", *(f"loop.{k}={v}" for k, v in sig.items()))
    clean = _scenario(recorder)
    ra, _, _ = _fly(noisy)
    rb, _, _ = _fly(clean)
    ya = np.array([y for _, y in _inner(ra).seen])
    yb = np.array([y for _, y in _inner(rb).seen])
    assert ya.shape == yb.shape
    noise = ya - yb                                    # the state is the same: u = 0 in both
    lay = MeasurementLayout(len(noisy.sensors.positions))
    P, R = lay.hub_pos.start, lay.hub_rate.start
    groups = {
        "hub rate": (noise[:, R + lay.THETA], sig["noise_rate"]),
        "hub angle": (noise[:, P + lay.THETA], sig["noise_angle"]),
        "beam rates": (noise[:, lay.sen_rate].ravel(), sig["noise_rate"]),
        "beam angles": (noise[:, lay.sen_ang].ravel(), sig["noise_angle"]),
        "position": (noise[:, [P + lay.X, P + lay.Y]].ravel(), sig["noise_position"]),
        "velocity": (noise[:, [R + lay.X, R + lay.Y]].ravel(), sig["noise_velocity"]),
    }
    for name, (e, sigma) in groups.items():
        n = e.size
        # (n - 1) s^2 / sigma^2 ~ chi2(n - 1) for white Gaussian noise of std sigma: the
        # central 1 - 1e-6 of that law (+-4.9 % of sigma on the 4918 hub-rate samples); a
        # wrong key (the groups' sigmas differ by >= 1.4x) or a missing one is far outside.
        # Measured (seed 11): std / sigma 0.999 .. 1.008
        lo, hi = chi2.ppf([0.5e-6, 1 - 0.5e-6], n - 1)
        stat = (n - 1) * e.var(ddof=1) / sigma**2
        assert lo < stat < hi, (name, math.sqrt(e.var(ddof=1)) / sigma)
        # zero mean: |mean| within 5 standard errors
        assert abs(e.mean()) < 5 * sigma / math.sqrt(n), name
