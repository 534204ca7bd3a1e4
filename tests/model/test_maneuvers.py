"""Maneuvers through the protocol: the bang-bang of eq. (10) and the input-shaped slews."""
import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.maneuvers.shaped import convolve, shaper
from mjslew.run import run


def _residual(A, t, w, z):
    """Residual vibration of a damped mode after the impulse train (Singer & Seering's V)."""
    wd = w * np.sqrt(1 - z * z)
    return abs(np.sum(A * np.exp(z * w * t) * np.exp(1j * wd * t))) / np.sum(A * np.exp(z * w * t))


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_shaper_closed_forms(kind):
    w, z = 2.0, 0.01
    A, t = shaper(kind, w, z, ei_tolerance=0.05)
    assert A.sum() == pytest.approx(1.0, abs=1e-15) and np.all(A > 0)
    V = _residual(A, t, w, z)
    if kind == "ei":
        # the undamped EI amplitudes leave exactly V at the design frequency when zeta = 0
        A0, t0 = shaper("ei", w, 0.0, 0.05)
        assert _residual(A0, t0, w, 0.0) == pytest.approx(0.05, rel=1e-12)
        assert V < 0.06
        # ...and the residual falls on both sides (the EI hump: zeros near +-14 %), which is what
        # widens its insensitivity; 10 % off: 0.0243 (amplitudes with V's sign flipped: 0.0732)
        for f in (0.9, 1.1):
            assert _residual(A0, t0, f * w, 0.0) == pytest.approx(0.0243, abs=1e-3)
    else:
        assert V < 1e-14                                          # zero vibration at the design mode
    if kind == "zvd":                                             # ...and zero derivative: 1 % off -> ~1e-4
        assert _residual(A, t, 1.01 * w, z) < 3e-4 < _residual(*shaper("zv", w, z), 1.01 * w, z)


def test_convolved_shaper_cancels_both_modes():
    A, t = convolve(shaper("zv", 2.0, 0.01), shaper("zv", 11.0, 0.01))
    assert len(A) == 4 and A.sum() == pytest.approx(1.0)
    assert _residual(A, t, 2.0, 0.01) < 1e-14 and _residual(A, t, 11.0, 0.01) < 1e-14


@pytest.mark.parametrize("kind", ["bang-bang", "zv", "zvd", "ei"])
def test_same_slew_same_peak_torque(kind):
    s = scenario.load("paper-fig2", [f"maneuver.kind={kind}", "maneuver.shaper_modes=[1,2]"])
    man = maneuvers.from_scenario(s)
    assert isinstance(man, maneuvers.Maneuver)
    t = np.linspace(-1.0, man.tf + 1.0, 200001)
    assert man.angle(man.tf) == pytest.approx(np.pi, rel=1e-12)
    assert np.max(np.abs(man.accel(t))) <= s.maneuver.accel * (1 + 1e-12)     # the torque budget I_C c
    # rate is the integral of accel, angle the integral of rate (trapezoid, dt = 6e-5 s)
    dt = t[1] - t[0]
    rate = np.concatenate([[0.0], np.cumsum(0.5 * (man.accel(t)[1:] + man.accel(t)[:-1])) * dt])
    assert np.max(np.abs(rate - man.rate(t))) < 1e-3 * np.max(np.abs(man.rate(t)))
    # switch times: where accel jumps
    for ts in man.switch_times:
        a, b = man.scalars(ts - 1e-9)[1], man.scalars(ts + 1e-9)[1]
        assert a != b
    assert man.scalars(0.3 * man.tf) == pytest.approx((float(man.rate(0.3 * man.tf)),
                                                       float(man.accel(0.3 * man.tf))))


@pytest.mark.slow
def test_shaped_slews_cancel_the_residual_vibration_on_the_linear_plant():
    # one elastic mode, a slow slew (c = 0.005: Omega0^2 detunes mode 1 by ~0.1 %): the residual
    # tip RMS after t_f relative to the unshaped slew; measured ZV 1.1 %, ZVD 0.03 %, EI 4.8 %
    # (EI keeps V = 5 % by design).  At c = 0.02 ZV leaves 15 %: centrifugal stiffening detunes
    # the shaper - the robustness that ZVD and EI buy.
    over = ["maneuver.c=0.005", "model.n_modes=1", "compensator.n_modeled=1", "compensator.n_controlled=1",
            "compensator.disturbance_modes=[1]", "maneuver.post_s=10"]
    res = {k: run(scenario.load("paper-fig2", over + [f"maneuver.kind={k}"]), ("linear",))
           .summary["linear"]["residual_tip_rms_m"] for k in ("bang-bang", "zv", "zvd", "ei")}
    rel = {k: v / res["bang-bang"] for k, v in res.items()}
    assert rel["zv"] < 0.03 and rel["zvd"] < 1e-3 and 0.02 < rel["ei"] < 0.08, rel


@pytest.mark.slow
def test_shaped_slew_on_both_plants_through_run():
    s = scenario.load("paper-fig2", ["maneuver.kind=zvd", "maneuver.c=0.05", "maneuver.post_s=2"])
    r = run(s)
    bb = run(scenario.load("paper-fig2", ["maneuver.c=0.05", "maneuver.post_s=2"]))
    for p in ("linear", "mujoco"):
        assert r.summary[p]["residual_tip_rms_m"] < 0.2 * bb.summary[p]["residual_tip_rms_m"], p
    assert r.summary["tip_nrmse"] < 0.01


def test_paper_compensator_refuses_a_shaped_slew(tmp_path, capsys):
    from mjslew.cli import main
    assert main(["run", "paper-fig6", "--set", "maneuver.kind=zv", "--out", str(tmp_path / "o")]) == 2
    assert "bang-bang slew of eq. (10)" in capsys.readouterr().err


@pytest.mark.parametrize("over,needle", [
    ("maneuver.kind=nope", "maneuver.kind"),
    ("maneuver.shaper_modes=[9]", "maneuver.shaper_modes"),
    ("maneuver.shaper_modes=[]", "maneuver.shaper_modes"),
    ("maneuver.ei_tolerance=1.5", "maneuver.ei_tolerance"),
])
def test_bad_maneuver_keys(over, needle):
    with pytest.raises(scenario.ScenarioError, match=needle.replace(".", r"\.")):
        scenario.load("paper-fig2", [over])


def test_zv_zvd_cancel_mode_1_to_1e6_when_the_slew_does_not_detune_it():
    """Issue 12's bar: ZV/ZVD residual vibration of mode 1 on the linear plant below 1e-6 of the
    unshaped.  The only frequency error left is the slew's own centrifugal stiffening,
    Omega0^2 K22 / omega^2 with Omega0_max^2 = c theta_f, so a 0.1 deg slew
    keeps it at ~1e-7 (measured ZV 1.0e-7, ZVD 5.2e-9); at 1 deg ZV leaves 3.0e-6 - the ratio
    grows with the slew angle, which is the detuning, not the shaper, at work."""
    def rel(angle):
        over = [f"maneuver.angle_deg={angle}", "maneuver.c=0.005", "model.n_modes=1", "compensator.n_modeled=1",
                "compensator.n_controlled=1", "compensator.disturbance_modes=[1]", "maneuver.post_s=10"]
        r = {k: run(scenario.load("paper-fig2", over + [f"maneuver.kind={k}"]), ("linear",))
             .summary["linear"]["residual_tip_rms_m"] for k in ("bang-bang", "zv", "zvd")}
        return {k: v / r["bang-bang"] for k, v in r.items()}
    small, large = rel(0.1), rel(1.0)
    assert small["zv"] < 1e-6 and small["zvd"] < 1e-6, small
    assert large["zv"] > 5 * small["zv"]
