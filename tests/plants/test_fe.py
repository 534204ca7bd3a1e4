"""The Exudyn finite-element plant (``fe``): agreement with MuJoCo and the linear model, its
modal damping, its closed loop against a replay of the controller, the missing-extra message.

Real Exudyn, no mocks.  Tolerances are named, with why they have their size.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("exudyn")

from mjslew.analysis.compare import tip_nrmse                      # noqa: E402
from mjslew.plants import fe                                       # noqa: E402
from mjslew.plants.common import time_grid                         # noqa: E402
from mjslew.scenario import ScenarioError, load                    # noqa: E402

# FE vs MuJoCo on a 10 deg open-loop slew at zeta = 0: two converged truth plants of the same
# continuum (16 calibrated links, 16 ANCF elements) differ by their own discretisations only;
# measured 0.12 %, so 1 % leaves room for either resolution rule without hiding a physics bug
# (a wrong clamp, load or mass-centre offset shows as tens of %).
FE_VS_MUJOCO_NRMSE = 0.01
# FE vs the quasimodal linear model: the linear model's own error on this slew is ~1.3 %
# (MuJoCo vs linear, measured), FE vs linear measured 1.4 %; 3 % is that plus margin.
FE_VS_LINEAR_NRMSE = 0.03
# Free decay: the brief's 5 % on each measured damping ratio (the estimator below is good to
# ~0.1 % on a clean exponential; the trapezoidal rule adds no numerical damping).
ZETA_REL_TOL = 0.05
# Replay: the same controller fed the same measurements must return the same commands; the
# FE run and the replay execute identical floating-point operations, so round-off only.
REPLAY_ATOL = 1e-12


def _gentle(extra=()):
    return load("paper-fig2", ["maneuver.angle_deg=10", "maneuver.post_s=2", "beam.zeta=0", *extra])


@pytest.mark.slow
def test_gentle_open_loop_slew_agrees_with_mujoco_and_linear():
    from mjslew.run import run
    s = _gentle()
    res = run(s, plants=("linear", "mujoco", "fe"))
    tr = res.trajectories
    assert tr["fe"].plant == "fe" and np.isfinite(tr["fe"].tip).all()
    assert np.allclose(tr["fe"].t, tr["mujoco"].t)
    e_mj = tip_nrmse(tr["mujoco"], tr["fe"])
    e_lin = tip_nrmse(tr["fe"], tr["linear"])
    assert e_mj < FE_VS_MUJOCO_NRMSE, e_mj
    assert e_lin < FE_VS_LINEAR_NRMSE, e_lin
    # the summary carries the FE metrics and both FE pair NRMSEs
    sm = res.summary
    assert "fe" in sm and sm["fe_tip_nrmse"] == pytest.approx(e_lin)
    assert sm["fe_mujoco_tip_nrmse"] == pytest.approx(e_mj)
    meta = tr["fe"].meta
    assert meta["elements"] == fe.auto_elements(s.model.n_modes) and meta["EA"] > 0
    assert meta["step"] == pytest.approx(res.chain.timestep)


def _decay_zeta(t, x):
    """Damping ratio from the successive positive peaks of a free decay (parabolic peak
    interpolation; log decrement delta = 2 pi zeta / sqrt(1 - zeta^2))."""
    i = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0)) + 1
    amps, times = [], []
    for k in i:
        a, b, c = x[k - 1], x[k], x[k + 1]
        den = a - 2 * b + c
        off = 0.5 * (a - c) / den if den != 0 else 0.0
        amps.append(b - 0.25 * (a - c) * off)
        times.append(t[k] + off * (t[1] - t[0]))
    amps, times = np.array(amps), np.array(times)
    slope = np.polyfit(times, np.log(amps), 1)[0]              # -zeta omega
    period = np.mean(np.diff(times))
    delta = -slope * period
    return delta / np.sqrt(4 * np.pi**2 + delta**2)


@pytest.mark.parametrize("mode", [1, 2, 3, 4])
def test_modal_damping_by_free_decay(mode):
    s = load("paper-fig2")                                    # beam.zeta = 0.01 (the paper's)
    m = fe.build(s)
    omega = m.omega[~m.info["axial"]][mode - 1]
    j = np.flatnonzero(~m.info["axial"])[mode - 1]
    phi = m.Phi[:, j]
    tip_y = m.node_index()[-1, 1]
    q0 = 1e-3 * phi / phi[tip_y]                              # 1 mm at the tip: linear regime
    period = 2 * np.pi / omega
    dt = period / 200.0                                       # 200 steps a period
    grid = time_grid(4.0 * period, dt, output_dt=dt)
    tr = fe.simulate(m, None, grid, initial=(q0, np.zeros(m.n)))
    zeta = _decay_zeta(tr.t, tr.tip)
    assert zeta == pytest.approx(s.beam.zeta, rel=ZETA_REL_TOL), (mode, zeta)


class _Recorder:
    """A controller that records what the plant fed it and what it returned."""

    def __init__(self, ctl):
        self.ctl, self.log = ctl, []

    def reset(self):
        self.ctl.reset()
        self.log.clear()

    def step(self, t, y):
        u = np.array(self.ctl.step(t, y), dtype=float)
        self.log.append((t, np.array(y, dtype=float), u.copy()))
        return u


@pytest.mark.slow
def test_closed_loop_matches_a_replay_of_the_controller():
    from mjslew import maneuvers
    from mjslew.controllers import PlantContext, make as make_controller
    from mjslew.model import mjcf
    from mjslew.plants.layout import InputLayout, MeasurementLayout
    s = load("paper-fig6", ["controller.kind=lqg", "maneuver.angle_deg=10", "maneuver.post_s=0.3"])
    man = maneuvers.from_scenario(s)
    dt = mjcf.build(s).timestep
    ctx = PlantContext(scenario=s, maneuver=man, dt=dt, layout=MeasurementLayout(len(s.sensors.positions)),
                       inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
    rec = _Recorder(make_controller(s, ctx))
    grid = time_grid(man.tf + s.maneuver.post_s, dt, output_dt=0.005)
    tr = fe.simulate(fe.build(s), man, grid, controller=rec, scenario=s.name, I_C=s.inertia_cm)
    assert len(rec.log) == grid.n_steps + 1                  # every step, plus the last sample
    assert np.abs(tr.tip).max() > 0
    # the plant applied what the controller returned (plus the feedforward on T3)
    from mjslew.plants.mujoco import feedforward
    ff = feedforward(man, s.inertia_cm, grid.n_steps + 1, dt)
    ff[-1] = 0.0
    for r in range(grid.n_samples):
        k = r * grid.decim
        u = rec.log[k][2].copy()
        u[2] += ff[k]
        np.testing.assert_allclose(tr.controls[r], u, rtol=0, atol=REPLAY_ATOL)
    # a fresh controller fed the recorded measurements returns the same commands
    fresh = make_controller(s, ctx)
    fresh.reset()
    for t, y, u in rec.log:
        np.testing.assert_allclose(np.asarray(fresh.step(t, y), dtype=float), u, rtol=0, atol=REPLAY_ATOL)
    assert [t for t, _, _ in rec.log] == pytest.approx(np.arange(grid.n_steps + 1) * dt, abs=1e-12)


def test_missing_extra_is_one_line_and_exit_2(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        sys.modules["exudyn"] = None            # exudyn made unimportable
        from mjslew.cli import main
        sys.exit(main(["run", "paper-fig2", "--plant", "fe", "--out", {str(tmp_path / "out")!r}]))
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert "pip install 'mjslew[fe]'" in lines[0]
    assert "Traceback" not in p.stderr


def test_fe_elements_key_is_validated():
    from mjslew.errors import ScenarioError
    assert load("paper-fig2").fe.elements == 0
    assert load("paper-fig2", ["fe.elements=12"]).fe.elements == 12
    with pytest.raises(ScenarioError, match=r"fe\.elements = 1: must be 0 \(automatic\) or lie in"):
        load("paper-fig2", ["fe.elements=1"])


class _Wild:
    """A destabilising 'controller': a large beam torque at the tip that grows every step."""

    def __init__(self, p):
        self.p, self.k = p, 0

    def reset(self):
        self.k = 0

    def step(self, t, y):
        self.k += 1
        u = np.zeros(3 + self.p)
        u[-1] = 50.0 * self.k                                 # [N m] at the tip station
        return u


@pytest.mark.slow
def test_numerical_failure_raises_simulation_error_with_time():
    from mjslew import maneuvers
    from mjslew.errors import SimulationError
    s = load("paper-fig6", ["maneuver.angle_deg=10"])
    s = s.replace(controller=None)
    man = maneuvers.from_scenario(s)
    dt = 1.04e-3
    grid = time_grid(0.5, dt, output_dt=0.005)
    with pytest.raises(SimulationError) as e:
        fe.simulate(fe.build(s, 8), man, grid, controller=_Wild(len(s.actuators.positions)), I_C=s.inertia_cm)
    assert 0.0 <= e.value.t < 0.5
    assert "FE (Exudyn)" in str(e.value)


def test_a_run_without_mujoco_steps_at_the_fe_accuracy_step():
    """Without MuJoCo the shared grid is the FE plant's accuracy step (h = 0.1 / omega_N:
    trapezoidal period error (h w)^2 / 12 = 0.08 % on the highest modelled mode), not the
    chain's stability-limited one; fe.timestep overrides it; with MuJoCo it is the chain's."""
    import math
    from mjslew.model import mjcf
    from mjslew.run import _grid_step
    s = load("paper-fig6")
    ch = mjcf.build(s)
    w_n = 2 * math.pi * ch.target_hz.max()
    h = _grid_step(s, ch, ("linear", "fe"))
    assert h <= fe.FE_STEP_H_OMEGA / w_n and h > 0.99 * fe.FE_STEP_H_OMEGA / w_n   # 3 digits, rounded down
    assert h > 4 * ch.timestep                                                      # 0.471 vs 0.115 ms
    assert _grid_step(s, ch, ("linear", "mujoco", "fe")) == ch.timestep
    assert _grid_step(load("paper-fig6", ["fe.timestep=0.0003"]), ch, ("fe",)) == 0.0003
    with pytest.raises(ScenarioError, match="fe.timestep"):
        load("paper-fig6", ["fe.timestep=-1"])


def test_truth_scales_are_refused_for_the_fe_plant():
    """[truth] perturbs the MuJoCo chain only: an FE run under it would silently fly the
    nominal beam, so it is one line instead."""
    from mjslew.run import run
    with pytest.raises(ScenarioError, match=r"plant = 'fe'.*\[truth\]"):
        run(load("paper-fig2", ["truth.EI_scale=1.1"]), plants=("fe",))


def test_recorded_nodes_draw_the_beam_the_tip_metric_measures():
    """keep_qpos records every node in the hub frame (what `mjslew render --fe` draws): the
    last node's lateral position is the trajectory's tip deflection (to round-off: the same
    coordinates, rotated the same way), the root node sits at the hub radius, and the drawn
    points are the hub centre plus those node vectors at magnification 1 (1e-12 m)."""
    from mjslew.analysis.render import ghost_from_fe
    from mjslew.run import run
    s = load("paper-fig2", ["maneuver.angle_deg=10", "maneuver.post_s=0.2"])
    tr = run(s, plants=("fe",), keep_qpos=True).trajectories["fe"]
    assert tr.state.shape == (len(tr.t), fe.resolved_elements(s) + 1, 2)
    assert np.allclose(tr.state[:, -1, 1], tr.tip, rtol=0, atol=1e-12)
    assert np.allclose(tr.state[:, 0], [s.hub.radius, 0.0], atol=1e-9)          # the clamp
    g = ghost_from_fe(tr, s.hub.radius)
    i = len(tr.t) // 2
    x, y, th = tr.hub[i]
    c, sn = np.cos(th), np.sin(th)
    a, w = tr.state[i, :, 0], tr.state[i, :, 1]
    assert np.allclose(g.points(i), np.column_stack([x + c * a - sn * w, y + sn * a + c * w]), atol=1e-12)
