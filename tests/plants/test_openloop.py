"""Open-loop slews: maneuver closed forms, conservation laws, linear vs MuJoCo, CLI outputs."""
import dataclasses
import json
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from mjslew.model import mjcf
from mjslew.model import quasimodal
from mjslew import scenario
from mjslew.cli import main
from mjslew.analysis.compare import tip_nrmse
from mjslew.maneuvers import BangBang
from mjslew.run import run
from mjslew.errors import SimulationError
from mjslew.plants import linear as lin
from mjslew.plants import mujoco as mjsim
from mjslew.plants.common import time_grid
from mjslew.trajectory import Trajectory


def test_bang_bang_closed_forms():
    b = BangBang(theta_f=np.pi, c=0.5)
    assert b.duration == pytest.approx(2 * np.sqrt(np.pi / 0.5), rel=1e-15)   # theta_f = c tf^2 / 4
    t = np.linspace(0, b.tf, 2001)
    assert b.angle(b.tf) == pytest.approx(np.pi, rel=1e-14)
    assert b.rate(b.t1 - 1e-12) == pytest.approx(0.5 * b.t1, rel=1e-9)
    # rate is the derivative of angle, accel that of rate (central differences, O(h^2) ~ 1e-10)
    h = 1e-5
    tt = t[(t > 2 * h) & (t < b.tf - 2 * h) & (np.abs(t - b.t1) > 2 * h)]
    assert np.allclose((b.angle(tt + h) - b.angle(tt - h)) / (2 * h), b.rate(tt), atol=1e-8)
    assert np.allclose((b.rate(tt + h) - b.rate(tt - h)) / (2 * h), b.accel(tt), atol=1e-8)
    neg = BangBang(theta_f=-np.pi, c=0.5)
    assert neg.angle(neg.tf) == pytest.approx(-np.pi)
    assert neg.scalars(1.0) == (-0.5, -0.5)


def test_feedforward_delivers_exact_impulse(paper):
    man = BangBang.from_scenario(paper)
    dt = 1.04e-3
    n = int(np.ceil(man.tf / dt)) + 10
    ff = mjsim.feedforward(man, paper.inertia_cm, n, dt)
    H = np.cumsum(ff) * dt
    k1 = int(man.t1 // dt) + 1
    assert H[-1] == pytest.approx(0.0, abs=1e-9)                          # ends at rest
    assert H[k1 - 1] == pytest.approx(paper.inertia_cm * man.rate(k1 * dt), rel=1e-12)


@pytest.fixture(scope="module")
def fig2():
    s = scenario.load("paper-fig2")
    return s, run(s)


def test_mujoco_conserves_momentum_under_pure_torque(fig2):
    """Angular momentum about the mass centre equals the applied impulse I_C Omega0(t); no
    net force, so the mass centre stays put. Semi-implicit Euler conserves both only to O(dt):
    measured 2.7e-5 of the peak momentum and 0.2 mm; tolerances 1e-4 and 1 mm."""
    s, _ = fig2
    ch = mjcf.build(s)
    m, d = ch.model, mujoco.MjData(ch.model)
    man = BangBang.from_scenario(s)
    dt = m.opt.timestep
    n = int(7.0 / dt)
    ff = mjsim.feedforward(man, s.inertia_cm, n, dt)
    a = m.actuator("T3").id
    peak = s.inertia_cm * man.rate(man.t1)
    for k in range(n):
        d.ctrl[a] = ff[k]
        mujoco.mj_step(m, d)
        if k % 400 == 0:
            mujoco.mj_forward(m, d)
            mujoco.mj_subtreeVel(m, d)
            assert abs(d.subtree_angmom[0][2] - s.inertia_cm * man.rate(d.time)) < 1e-4 * peak
            assert np.linalg.norm(d.subtree_com[0][:2]) < 1e-3


def test_fig2_both_plants(fig2):
    s, res = fig2
    sm = res.summary
    # the linear model predicts well over 10 ft on the 24 ft beam; MuJoCo (geometrically exact) less
    assert sm["linear"]["max_abs_tip_ft"] > 10.0
    assert 5.0 < sm["mujoco"]["max_abs_tip_ft"] < sm["linear"]["max_abs_tip_ft"]
    assert res.trajectories["mujoco"].t[-1] == pytest.approx(s.maneuver.duration + 5.0, abs=0.01)
    # the slew is accomplished: hub near 180 deg at t_f, off by the vibration only (measured
    # 1.29 deg: the beam's reaction on the hub; bound 2.5 deg, 2x)
    mj = res.trajectories["mujoco"]
    assert abs(np.degrees(mj.hub[mj.at(s.maneuver.duration), 2]) - 180.0) < 2.5


# Issue targets: tip NRMSE <= 1 % at c = 0.02 and <= 2 % at c = 0.1 rad/s^2 (180 deg).
# Measured 0.103 % and 0.514 % (README validity table). The targets alone would let a
# physics error of 5-10x the measured disagreement through, so the regression bound is the
# measured value x 2 (0.21 %, 1.03 %): the c = 0.02 floor is the chain's mode-shape error in
# modes 4-7, the c = 0.1 value the geometric nonlinearity (peak/L = 0.12); neither depends on
# the BLAS build beyond ~1e-9.
@pytest.mark.parametrize("c, target, measured", [(0.02, 0.01, 0.00103), (0.1, 0.02, 0.00514)])
def test_linear_model_validity_targets(c, target, measured):
    res = run(scenario.load("paper", [f"maneuver.c={c}"]))
    assert res.summary["tip_nrmse"] <= target, res.summary["tip_nrmse"]
    assert res.summary["tip_nrmse"] <= 2.0 * measured, res.summary["tip_nrmse"]


def test_centrifugal_term_decides_the_c01_case():
    # with K_bar left out the c = 0.1 error is several times the 2 % target (measured 8.9 %)
    s = scenario.load("paper", ["maneuver.c=0.1"])
    man = BangBang.from_scenario(s)
    ch = mjcf.build(s)
    g = time_grid(man.tf + s.maneuver.post_s, ch.timestep)
    mj = mjsim.simulate(ch, man, g, scenario=s.name, I_C=s.inertia_cm)
    qm = quasimodal.from_scenario(s)
    K = qm.K_bar.copy()
    K[3:, 3:] = 0.0
    no_K = lin.simulate(lin.LinearPlant(dataclasses.replace(qm, K_bar=K), man), g,
                        scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    assert tip_nrmse(mj, no_K) > 0.05


def test_modal_damping_free_decay():
    # initial deflection in chain mode 1, no input: the tip decays as exp(-zeta omega t);
    # fitted over 6 periods, the log-decrement gives zeta to ~1 % (other modes barely excited)
    s = scenario.load("paper")
    ch = mjcf.build(s)
    m, d = ch.model, mujoco.MjData(ch.model)
    cm = mjcf.chain_modes(m)
    d.qpos[:] = 0.01 * cm.Phi[:, 0]
    w = cm.omega[0]
    T = 2 * np.pi / w
    n = int(6 * T / m.opt.timestep)
    tip = np.empty(n)
    sid = m.sensor("tip_pos_hub").adr[0] + 1
    for k in range(n):
        mujoco.mj_step(m, d)
        tip[k] = d.sensordata[sid]
    t = (np.arange(n)) * m.opt.timestep
    # envelope: peaks of |tip|
    pk = [i for i in range(1, n - 1) if tip[i] > tip[i - 1] and tip[i] >= tip[i + 1]]
    slope = np.polyfit(t[pk], np.log(tip[pk]), 1)[0]
    assert -slope / w == pytest.approx(s.beam.zeta, rel=0.02)


def test_runs_are_reproducible_and_trajectories_roundtrip(tmp_path):
    s = scenario.load("paper", ["maneuver.post_s=0.5", "maneuver.tf=4.0"])   # peak 1.06 L: below the 2 L divergence rule
    a = run(s).trajectories
    b = run(s).trajectories
    for k in a:
        assert a[k].equals(b[k])                        # bitwise: same inputs, same outputs
        a[k].save(tmp_path / f"{k}.npz")
        back = Trajectory.load(tmp_path / f"{k}.npz")
        assert back.equals(a[k]) and back.plant == k and back.meta["dt"] == a[k].meta["dt"]


def test_cli_run_outputs(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "paper", "--set", "maneuver.tf=4", "--set", "maneuver.post_s=1",
                 "--out", str(out), "--quiet"]) == 0
    sm = json.loads((out / "summary.json").read_text())
    for plant in ("linear", "mujoco"):
        for k in ("max_abs_tip_m", "max_abs_tip_ft", "tip_at_tf_m", "residual_tip_rms_m", "sim_time_s", "wall_s"):
            assert k in sm[plant]
    assert "steps_per_s" in sm["mujoco"] and "tip_nrmse" in sm
    for f in ("trajectory_linear.npz", "trajectory_mujoco.npz", "tip.png", "hub.png"):
        assert (out / f).stat().st_size > 0


def test_divergence_reported_with_time_and_exit_3(tmp_path):
    # a timestep 5x the explicit stability limit blows the chain up; the run must say when
    s = scenario.load("paper", ["mujoco.timestep=0.008"])
    with pytest.raises(SimulationError) as e:
        run(s, plants=("mujoco",))
    assert "at t = " in str(e.value) and e.value.t > 0
    # the reported time is the start of the step in which MuJoCo first warned (found here by
    # single-stepping); MuJoCo resets its clock on that warning, so the driver reconstructs it
    ch = mjcf.build(s)
    m, d = ch.model, mujoco.MjData(ch.model)
    man = BangBang.from_scenario(s)
    ff = mjsim.feedforward(man, s.inertia_cm, 100000, m.opt.timestep)
    k = 0
    while not d.warning.number.any():
        t_step = d.time
        d.ctrl[m.actuator("T3").id] = ff[k]
        mujoco.mj_step(m, d)
        k += 1
    assert e.value.t == pytest.approx(t_step, abs=0.5 * m.opt.timestep)
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "run", "paper", "--plant", "mujoco",
                        "--set", "mujoco.timestep=0.008", "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 3 and "Traceback" not in r.stderr and "at t = " in r.stderr   # EXIT["simulation"]
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_render_short_clip_reads_back(tmp_path):
    import imageio.v3 as iio
    out = tmp_path / "clip.mp4"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "render", "paper", "--set", "maneuver.tf=1",
                        "--set", "maneuver.post_s=0", "--fps", "10", "--width", "160", "--height", "120",
                        "--magnify", "3", "--out", str(out), "--quiet"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape == (11, 120, 160, 3)                 # 1 s at 10 fps, both ends included
    assert frames[0].mean() > 1.0                            # not a black frame: hub and beam drawn
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5   # the spacecraft moved
    meta = iio.immeta(out)
    assert "h264" in str(meta.get("codec", "")).lower()


@pytest.mark.slow
def test_linear_rk4_is_fourth_order_across_the_switches():
    # the steps straddle t_1 and t_f (neither is on any grid below): with the step split at
    # the switches the error falls 16x per halving of dt; unsplit RK4 measured 0.5x and 3.9x
    from mjslew.model import quasimodal
    from mjslew.plants.common import TimeGrid
    # 3 modes: omega_max dt <= 0.13 at 4 ms, inside RK4's asymptotic range
    s = scenario.load("paper-fig2", ["maneuver.post_s=0.3", "model.n_modes=3", "compensator.n_modeled=3",
                                     "compensator.n_controlled=3"])
    man = BangBang.from_scenario(s)
    plant = lin.LinearPlant(quasimodal.from_scenario(s), man)
    T = 5.4                                         # t_1 = 2.5066 s, t_f = 5.0133 s: off-grid
    tips = []
    for n in (1350, 2700, 5400, 43200):             # dt = 4, 2, 1 ms; reference 0.125 ms
        g = TimeGrid(dt=T / n, n_steps=n, decim=n)
        tr = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
        tips.append(tr.tip[-1])
    e = np.abs(np.array(tips[:3]) - tips[3])
    ratios = e[:-1] / e[1:]
    assert np.all((ratios > 12) & (ratios < 20)), ratios          # 2^4 = 16; measured 14.7, 15.5
    assert e[2] < 3e-9 * abs(tips[3])          # measured 3.3e-10 at 1 ms (1.3e-4 without the split)
