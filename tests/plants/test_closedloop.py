"""The compensator in the loop, on the linear model and on MuJoCo."""
import mujoco
import numpy as np
import pytest

from mjslew.control import compensator
from mjslew.model import mjcf
from mjslew.model import quasimodal
from mjslew import scenario
from mjslew.control.runtime import Runtime
from mjslew.maneuvers import BangBang
from mjslew.errors import SimulationError
from mjslew.plants import linear as lin
from mjslew.plants import mujoco as mjsim
from mjslew.plants.common import time_grid
from mjslew.units import FT

FIG6 = "paper-fig6"


@pytest.fixture(scope="module")
def fig6(fig6_run):
    return fig6_run


def test_fig6_flies_on_mujoco_and_agrees_with_linear(fig6):
    """Fig. 6 claim: tip error < 0.008 ft as t -> t_h. The design model (7-mode linear plant)
    settles at the quasi-static residual of the K_D accommodation, 0.0197 ft; the structure
    (the 48-link chain, within 3 % of its converged value: docs/claims.md) at 0.0249 / 0.0246
    ft, because the truncated modes' static slope at the sensors biases the observer.
    Asserted: the design model below 0.022 ft (measured + 10 %); the chain within 10 % of its
    measured value on both sides (a 16-link chain, 0.019 ft, or a chain without the residual
    flexibility fails); the residual vibration after the slew; the plants 10-25 % apart in
    tip NRMSE (measured 17.1 %), and the linear plant WITH residual flexibility within 5 % of
    the chain at t_1 and t_f (measured 2.8 %, 2.9 %) - two independent models of the
    structure agreeing on what the design model misses."""
    from mjslew.run import run
    s, res = fig6
    sm = res.summary
    man = BangBang.from_scenario(s)
    for k in ("tip_at_tf_m", "tip_at_t1_m"):
        assert abs(sm["linear"][k]) < 0.022 * FT, k
        assert 0.0224 * FT < abs(sm["mujoco"][k]) < 0.0274 * FT, k
    for plant in ("linear", "mujoco"):
        assert sm[plant]["residual_tip_rms_m"] < 0.01 * FT
    assert 0.10 < sm["tip_nrmse"] < 0.25
    rf = run(scenario.load(FIG6, ["model.residual_flexibility=true"]), ("linear",)).summary["linear"]
    for k in ("tip_at_tf_m", "tip_at_t1_m"):
        assert rf[k] == pytest.approx(sm["mujoco"][k], rel=0.05), k
    # the slew still happens: hub at 180 deg at t_f (measured -0.011 deg on both plants;
    # bound 0.04 deg)
    for plant in ("linear", "mujoco"):
        tr = res.trajectories[plant]
        assert abs(np.degrees(tr.hub[tr.at(man.tf), 2]) - 180.0) < 0.04, plant
    # the rigid-body loops hold the mass-centre point: on MuJoCo it is disturbed only by the
    # geometric nonlinearity; measured max |dx|, |dy| = 0.9e-5, 4.6e-5 m at 48 links (1.3e-5,
    # 4.2e-5 at 16; dy includes the elastic E2 part), hub-angle error 5.2e-4 rad; bounds >= 2.2x
    mj = res.trajectories["mujoco"]
    assert np.abs(mj.v_hub[:, 0]).max() < 3.5e-5 and np.abs(mj.v_hub[:, 1]).max() < 1.05e-4
    assert np.abs(mj.v_hub[:, 2]).max() < 1.3e-3
    # versus the uncontrolled slew (Fig. 2: ~11.5 ft peak), the peak falls by ~two orders.
    # Peaks inside each half-interval, not only the values at t_1 and t_f: measured (ft)
    # first half 0.0699 linear / 0.0782 MuJoCo (48 links), second half (t_1, t_f) 0.0259 /
    # 0.0270. Bounds are the measured values + 15 % (first half) and + 25 % (second half,
    # where the disturbance-estimate reset acts: a reset at the wrong switch doubles this peak).
    PEAK_FT = {"linear": (0.080, 0.032), "mujoco": (0.090, 0.034)}
    for plant in ("linear", "mujoco"):
        tr = res.trajectories[plant]
        first, second = tr.t < man.t1, (tr.t > man.t1) & (tr.t < man.tf)
        assert np.abs(tr.tip[first]).max() / FT < PEAK_FT[plant][0], plant
        assert np.abs(tr.tip[second]).max() / FT < PEAK_FT[plant][1], plant
        assert sm[plant]["max_abs_tip_ft"] < PEAK_FT[plant][0]


def test_observer_tracks_the_tip_on_the_linear_plant(fig6):
    s, res = fig6
    tr = res.trajectories["linear"]
    man = BangBang.from_scenario(s)
    post = tr.t > man.tf + 1.0
    # after the slew the estimate follows the actual tip to a fraction of a millimetre
    assert np.max(np.abs(tr.tip_est[post] - tr.tip[post])) < 5e-4


def _short(name=FIG6, duration=None):
    s = scenario.load(name, ["maneuver.post_s=0.3", "mujoco.links=16"])     # the callbacks' arithmetic, not the truth's resolution
    des = compensator.design(s)
    man = BangBang.from_scenario(s)
    ch = mjcf.build(s)
    g = time_grid(duration or man.tf + s.maneuver.post_s, ch.timestep)
    return s, des, man, ch, g


FLAGS_OFF = dict(accommodation=False, rigid=False, hold_compensation=False, disturbance_reset=False)
_FLAG_NAMES = tuple(FLAGS_OFF)
# three more combinations of the four flags, drawn once with a fixed seed (not all 16: each
# case flies paper-fig6 twice)
_RNG = np.random.default_rng(8)
RANDOM_FLAGS = [dict(zip(_FLAG_NAMES, map(bool, _RNG.integers(0, 2, 4)))) for _ in range(3)]


@pytest.mark.parametrize("name, duration, flags", [
    (FIG6, None, {}),
    (FIG6, None, FLAGS_OFF),
    *[(FIG6, 2.0, f) for f in RANDOM_FLAGS],
    ("paper-fig7", 0.2, {}),          # n_O = 3, p = 1; flown before its MuJoCo loop diverges (0.23 s)
])
def test_compiled_callback_equals_python_callback(name, duration, flags):
    s, des, man, ch, g = _short(name, duration)
    a = mjsim.simulate_closed(ch, man, g, Runtime(des, dt=g.dt, **flags), scenario=s.name, I_C=s.inertia_cm)
    b = mjsim.simulate_closed(ch, man, g, Runtime(des, dt=g.dt, **flags), scenario=s.name, I_C=s.inertia_cm,
                              compiled=True)
    # same arithmetic in a different summation order: agreement to round-off
    scale = np.abs(a.controls).max()
    assert np.max(np.abs(a.controls - b.controls)) < 1e-9 * scale
    tip = np.abs(a.tip).max()
    assert np.max(np.abs(a.tip - b.tip)) < 1e-9 * tip
    assert np.max(np.abs(a.tip_est - b.tip_est)) < 1e-9 * tip


class _Boom(Runtime):
    def step(self, t, y):
        if t > 0.05:
            raise RuntimeError("controller failure")
        return super().step(t, y)


def test_callback_removed_after_a_run_that_raised():
    s, des, man, ch, g = _short()
    with pytest.raises(RuntimeError, match="controller failure"):
        mjsim.simulate_closed(ch, man, g, _Boom(des, dt=g.dt), scenario=s.name, I_C=s.inertia_cm)
    assert mujoco.get_mjcb_control() is None
    # the compiled path too: a diverging loop (gains x 1e4) raises with a time and cleans up
    import dataclasses
    times = []
    for compiled in (False, True):
        bad_design = dataclasses.replace(des, schedule=dataclasses.replace(
            des.schedule, K_C_stack=des.schedule.K_C_stack * 1e4))
        bad = Runtime(bad_design, dt=g.dt)
        with pytest.raises(SimulationError) as e:
            mjsim.simulate_closed(ch, man, g, bad, scenario=s.name, I_C=s.inertia_cm, compiled=compiled)
        assert "at t = " in str(e.value)
        assert mujoco.get_mjcb_control() is None
        times.append(e.value.t)
    # both paths name the same failing step (MuJoCo resets its clock: the time is reconstructed)
    assert times[0] == pytest.approx(times[1], abs=0.5 * g.dt) and 0 < times[0] < 0.05


def test_control_reduces_residual_vibration_by_orders_of_magnitude():
    s = scenario.load(FIG6)
    man = BangBang.from_scenario(s)
    dt = mjcf.build(s).timestep
    g = time_grid(man.tf + 3.0, dt)
    qm = quasimodal.from_scenario(s)
    open_ = lin.simulate(lin.LinearPlant(qm, man), g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    closed = lin.simulate(lin.LinearPlant(qm, man), g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset,
                          controller=Runtime(compensator.design(s), dt=dt))
    post = g.t > man.tf
    rms = lambda x: np.sqrt(np.mean(x[post] ** 2))  # noqa: E731
    # more than two orders of magnitude (measured 560x: the quasi-static offset released at t_f)
    assert rms(closed.tip) < 5e-3 * rms(open_.tip)


@pytest.mark.slow
def test_figures_command_writes_every_figure_and_the_claims_table(tmp_path, fig6):
    import json
    from mjslew.cli import main
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--no-alternatives", "--no-search", "--no-converge", "--no-fe",
                 "--quiet"]) == 0
    for f in ("fig2_tip.png", "fig3_tip.png", "fig4_riccati_deviation.png", "fig5_riccati_deviation.png",
              "fig6_tip.png", "fig7_tip.png", "fig8_tip_angle.png", "claims.md", "claims.json"):
        assert (out / f).stat().st_size > 0, f
    text = (out / "claims.md").read_text()
    for claim in ("Fig. 3", "Fig. 6", "Fig. 7", "Fig. 8", "0.008 ft", "0.017 ft"):
        assert claim in text
    # the numbers, not only the strings. Fig. 6: the table's runs are the same deterministic
    # runs as the fig6 fixture (each plant flown separately), so every number agrees to
    # round-off (1e-9; wall-clock keys excluded)
    claims = json.loads((out / "claims.json").read_text())
    _, res = fig6
    got = claims["figures"]["fig6"]["summary"]
    for plant in ("linear", "mujoco"):
        for k, v in res.summary[plant].items():
            if k in ("wall_s", "steps_per_s", "real_time_factor"):
                continue
            if isinstance(v, dict):
                assert got[plant][k] == pytest.approx(v, rel=1e-9), k
            else:
                assert np.allclose(got[plant][k], v, rtol=1e-9, atol=0), (plant, k)
    assert got["tip_nrmse"] == pytest.approx(res.summary["tip_nrmse"], rel=1e-9)
    # the markdown quotes the JSON's Fig. 6 tip error at t_h (README: 0.0197 ft linear)
    th = max(abs(got["linear"]["tip_at_t1_ft"]), abs(got["linear"]["tip_at_tf_ft"]))
    assert f"{th:.3g} ft" in text
    # Figs. 4/5: the paper's claims on the eq. (62) demo (< 5 % at alpha = 4, < 0.5 % at
    # alpha = 12) and a deviation falling with alpha
    fig5 = {a: dev for a, dev, _ in claims["riccati"]["fig5"]}
    assert fig5[4.0] < 0.05 and fig5[12.0] < 0.005
    devs = [fig5[a] for a in sorted(fig5)]
    assert all(x > y for x, y in zip(devs, devs[1:]))
    # Fig. 2 (open loop): the linear model swings the tip further than the geometrically exact
    # chain (README: 12.51 ft vs 11.51 ft) and both plants end the slew near -1.53 ft
    f2 = claims["figures"]["fig2"]["summary"]
    assert 10.0 < f2["mujoco"]["max_abs_tip_ft"] < f2["linear"]["max_abs_tip_ft"] < 14.0
    assert f2["linear"]["tip_at_tf_ft"] == pytest.approx(f2["mujoco"]["tip_at_tf_ft"], rel=0.05)
    # Fig. 7: the MuJoCo loop diverges with a time (the claim table reports it, not a number)
    assert "at t = " in claims["figures"]["fig7"]["errors"]["mujoco"]
