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
from mjslew.run import run
from mjslew.errors import SimulationError
from mjslew.plants import linear as lin
from mjslew.plants import mujoco as mjsim
from mjslew.plants.common import time_grid
from mjslew.units import FT

FIG6 = "paper-fig6"


@pytest.fixture(scope="module")
def fig6():
    s = scenario.load(FIG6)
    return s, run(s)


def test_fig6_flies_on_mujoco_and_agrees_with_linear(fig6):
    """Fig. 6 claim: tip error < 0.008 ft as t -> t_h. Our reconstructed beam settles at the
    quasi-static residual of the K_D accommodation, 0.019-0.020 ft on both plants (2.4x the
    claim; README / claims.md say why). Asserted: the measured value with a 10 % margin, the
    residual vibration after the slew, and plant agreement (issue target NRMSE <= 5 %)."""
    s, res = fig6
    sm = res.summary
    man = BangBang.from_scenario(s)
    for plant in ("linear", "mujoco"):
        assert abs(sm[plant]["tip_at_tf_m"]) < 0.022 * FT
        assert abs(sm[plant]["tip_at_t1_m"]) < 0.022 * FT
        assert sm[plant]["residual_tip_rms_m"] < 0.01 * FT
    assert sm["tip_nrmse"] <= 0.05
    # the slew still happens: hub at 180 deg at t_f within 0.1 deg
    mj = res.trajectories["mujoco"]
    assert abs(np.degrees(mj.hub[mj.at(man.tf), 2]) - 180.0) < 0.1
    # versus the uncontrolled slew (Fig. 2: ~11.5 ft peak), the peak falls by ~two orders
    assert sm["mujoco"]["max_abs_tip_ft"] < 0.5


def test_observer_tracks_the_tip_on_the_linear_plant(fig6):
    s, res = fig6
    tr = res.trajectories["linear"]
    man = BangBang.from_scenario(s)
    post = tr.t > man.tf + 1.0
    # after the slew the estimate follows the actual tip to a fraction of a millimetre
    assert np.max(np.abs(tr.tip_est[post] - tr.tip[post])) < 5e-4


def _short(name=FIG6, duration=None):
    s = scenario.load(name, ["maneuver.post_s=0.3"])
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


def test_figures_command_writes_every_figure_and_the_claims_table(tmp_path):
    from mjslew.cli import main
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--no-alternatives", "--no-search", "--quiet"]) == 0
    for f in ("fig2_tip.png", "fig3_tip.png", "fig4_riccati_deviation.png", "fig5_riccati_deviation.png",
              "fig6_tip.png", "fig7_tip.png", "fig8_tip_angle.png", "claims.md", "claims.json"):
        assert (out / f).stat().st_size > 0, f
    text = (out / "claims.md").read_text()
    for claim in ("Fig. 3", "Fig. 6", "Fig. 7", "Fig. 8", "0.008 ft", "0.017 ft"):
        assert claim in text
