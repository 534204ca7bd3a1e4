"""The time-optimal, time-optimal-robust and smooth slews (maneuvers/timeoptimal.py, smooth.py).

The independent truth for the time-optimal designs is a state propagation: each elastic mode
of the quasimodal model at Omega0 = 0 (Lambda_e, D_e, Psi_e: the structure the design is
made on) is stepped through the +-c segments by matrix exponentials, with no use of the
design's residual sums e^{p tau_k}.
"""
import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq, least_squares

from mjslew import maneuvers, scenario
from mjslew.maneuvers import timeoptimal as to
from mjslew.maneuvers.smooth import Smooth
from mjslew.model import beam, quasimodal
from mjslew.plants import LinearModel
from mjslew.plants.common import time_grid
from mjslew.run import run

ONE_MODE = ["model.n_modes=1", "compensator.n_modeled=1", "compensator.n_controlled=1",
            "compensator.disturbance_modes=[1]"]
NEW = ["time-optimal", "time-optimal-robust", "smooth"]


def _mode(c, k=1):
    """(Lambda, D, Psi) of elastic mode k of the paper spacecraft's quasimodal model, and the scenario."""
    s = scenario.load("paper-fig2", [f"maneuver.c={c}"])
    qm = quasimodal.from_scenario(s, n_modes=k)
    return float(qm.Lambda_e[k - 1, k - 1]), float(qm.D_e[k - 1, k - 1]), float(qm.Psi_e[k - 1]), s


def _propagate(lam, d, psi, c, t):
    """Mode state (q, q') at t[-1] after Omega0' = +c, -c, +c, ... between the times t (..., n + 2)."""
    A = np.array([[0.0, 1.0, 0.0], [-lam, -d, -psi], [0.0, 0.0, 0.0]])     # [q, q', Omega0']
    t = np.asarray(t, dtype=float)
    x = np.zeros(t.shape[:-1] + (3,))
    for j, dur in enumerate(np.moveaxis(np.diff(t, axis=-1), -1, 0)):
        x[..., 2] = c * (-1.0) ** j
        x = np.einsum("...ij,...j->...i", expm(A * dur[..., None, None]), x)
    return x[..., :2]


def _energy(lam, q):
    return lam * q[..., 0] ** 2 + q[..., 1] ** 2


def _three_switch(T, t1, theta, c):
    """[0, t1, t2, t3, T] of the +-c profile at rest with theta at T (rigid kinematics only).

    Rate zero: t3 = T/2 - t1 + t2; the angle c/2 (T^2 - 2a^2 + 2b^2 - 2(T - t3)^2) = theta with
    a = T - t1, b = T - t2 is then linear in b.
    """
    a = T - t1
    b = (T**2 - 2 * a**2 - 2 * (T / 2 - a) ** 2 - 2 * theta / c) / (4 * (T / 2 - a))
    t2 = T - b
    return np.stack([np.zeros_like(T), t1, t2, T / 2 - t1 + t2, T], axis=-1)


def _brute_force_three_switch(c, nT=60, nt=120):
    """Every zero-residual 3-switch profile of mode 1 found from a (T, t1) grid, fastest first."""
    lam, d, psi, s = _mode(c)
    th, w = s.maneuver.theta_f, math.sqrt(lam)
    Tbb = 2 * math.sqrt(th / c)
    E_bb = _energy(lam, _propagate(lam, d, psi, c, [0.0, Tbb / 2, Tbb]))
    Tg, fg = np.meshgrid(np.linspace(Tbb, Tbb + 2 * np.pi / w, nT), np.linspace(0, 1, nt + 2)[1:-1], indexing="ij")
    t1g = fg * Tg / 2                                        # t3 > t2 needs t1 < T/2
    pr = _three_switch(Tg, t1g, th, c)
    ok = np.all(np.diff(pr, axis=-1) > 0, axis=-1)
    E = np.where(ok, _energy(lam, _propagate(lam, d, psi, c, np.where(ok[..., None], pr, np.arange(5.0))))
                 / E_bb, np.inf)
    found = []
    for i in range(1, nT - 1):
        for j in range(1, nt - 1):
            if E[i, j] < 0.05 and E[i, j] <= E[i - 1:i + 2, j - 1:j + 2].min():       # grid local minimum
                def f(y):
                    return _propagate(lam, d, psi, c, _three_switch(y[0], y[1], th, c)) * [w, 1] / math.sqrt(E_bb)
                r = least_squares(f, [Tg[i, j], t1g[i, j]], xtol=1e-15, ftol=1e-15, gtol=1e-15)
                x = _three_switch(r.x[0], r.x[1], th, c)
                if np.max(np.abs(r.fun)) < 1e-9 and np.all(np.diff(x) > 0):
                    found.append(x)
    return sorted(found, key=lambda x: x[-1]), s


def _design(c, robust, modes=(1,), zeta=None, omega_scale=1.0):
    s = scenario.load("paper-fig2", [f"maneuver.c={c}"])
    ms = beam.modes(beam.HubBeam.from_scenario(s), max(modes), s.model.n_elements)
    om = tuple(omega_scale * float(ms.omega[k - 1]) for k in modes)
    return to.design(abs(s.maneuver.theta_f), c, om, s.beam.zeta if zeta is None else zeta, robust)


def test_conditions_jacobian_matches_finite_differences():
    x = np.array([1.3, 2.0, 2.9, 3.4, 4.6, 5.7])
    kw = dict(theta=math.pi, c=0.5, omegas=(2.0, 11.3), zeta=0.01, robust=True)
    F, J = to.conditions(x, **kw)
    assert F.shape == (2 + 4 * 2,) and J.shape == (10, 6)
    h = 1e-6
    Jn = np.array([(to.conditions(x + h * e, **kw)[0] - to.conditions(x - h * e, **kw)[0]) / (2 * h)
                   for e in np.eye(6)]).T
    # central differences: error ~ h^2 f''' ~ 1e-12 * omega^3 ~ 1e-9
    assert np.max(np.abs(J - Jn)) < 1e-7


def test_undamped_one_mode_matches_the_antisymmetric_closed_form():
    # zeta = 0: the optimum is antisymmetric, t = [t1, h, 2h - t1] with T = 2h; the angle gives
    # h - t1 = sqrt(h^2/2 - theta/(2c)) and zero residual cos(w h) + 1 - 2 cos(w (h - t1)) = 0,
    # whose first root above the rigid h = sqrt(theta/c) is the minimum time
    c, th = 0.02, math.pi
    w = float(beam.modes(beam.HubBeam.from_scenario(scenario.load("paper-fig2")), 1, 40).omega[0])
    d = lambda h: math.sqrt(max(h * h / 2 - th / (2 * c), 0.0))           # noqa: E731
    f = lambda h: math.cos(w * h) + 1 - 2 * math.cos(w * d(h))            # noqa: E731
    hs = np.linspace(math.sqrt(th / c) + 1e-9, math.sqrt(th / c) + math.pi / w, 20001)
    i = next(k for k in range(len(hs) - 1) if f(hs[k]) * f(hs[k + 1]) <= 0)
    h = brentq(f, hs[i], hs[i + 1], xtol=1e-14)
    sw, T = _design(c, False, zeta=0.0)
    # the design's T and switches against the closed form: the Newton solve is at round-off
    # (1e-10 in the scaled conditions), i.e. ~1e-9 s here
    assert T == pytest.approx(2 * h, abs=1e-8)
    assert np.allclose(sw, [h - d(h), h, h + d(h)], atol=1e-7)


@pytest.mark.slow
@pytest.mark.parametrize("c", [0.5, 0.05])
def test_time_optimal_against_brute_force_residual_minimisation(c):
    # the (T, t1) grid with each cell's mode-1 residual by matrix exponentials, every local
    # minimum polished to zero residual: the fastest profile found is the design's
    found, s = _brute_force_three_switch(c)
    sw, T = _design(c, False)
    assert len(sw) == 3
    # both are roots polished to round-off (1e-9 relative): 1e-6 s is far below the ~0.1 s gap
    # to the next solution found
    assert found[0][-1] == pytest.approx(T, abs=1e-6)
    assert np.allclose(found[0][1:-1], sw, atol=1e-6)


@pytest.mark.slow
def test_long_slew_time_optimal_has_notches_and_beats_every_three_switch_profile():
    # at c = 0.02 the slew spans 12.6 mode-1 periods and the minimum time needs two short
    # notch pulses (5 switches): faster than any zero-residual 3-switch profile the brute force finds
    found, s = _brute_force_three_switch(0.02)
    sw, T = _design(0.02, False)
    lam, d, psi, _ = _mode(0.02)
    assert len(sw) == 5 and T < found[0][-1]
    # ...and it does leave mode 1 at rest (propagated, relative to the bang-bang's energy)
    Tbb = 2 * math.sqrt(math.pi / 0.02)
    rel = _energy(lam, _propagate(lam, d, psi, 0.02, [0.0, *sw, T])) / \
        _energy(lam, _propagate(lam, d, psi, 0.02, [0.0, Tbb / 2, Tbb]))
    assert rel < 1e-20                         # round-off of the exponentials: ~1e-28 measured


@pytest.mark.parametrize("robust", [False, True])
def test_designs_zero_both_modes_and_the_robust_derivative(robust):
    # paper c = 0.5, modes 1 and 2: 5 switches (9 robust), each mode left at rest (propagated)
    c = 0.5
    sw, T = _design(c, robust, modes=(1, 2))
    assert len(sw) == (9 if robust else 5)
    Tbb = 2 * math.sqrt(math.pi / c)
    for k in (1, 2):
        lam, d, psi, _ = _mode(c, k)
        E_bb = _energy(lam, _propagate(lam, d, psi, c, [0.0, Tbb / 2, Tbb]))
        assert _energy(lam, _propagate(lam, d, psi, c, [0.0, *sw, T])) / E_bb < 1e-20
    # the frequency derivative: eps off the design frequency (damping ratio kept) the residual
    # energy grows as eps^4 for the robust design, eps^2 without (measured: exponents 4.00 and
    # 2.00; energies at eps = 1e-3: 6.4e-10 and 7.1e-5 of the bang-bang's)
    lam, d, psi, _ = _mode(c, 1)
    sw1, T1 = _design(c, robust)
    E_bb = _energy(lam, _propagate(lam, d, psi, c, [0.0, Tbb / 2, Tbb]))

    def off(eps):
        return max(_energy(lam * f**2, _propagate(lam * f**2, d * f, psi, c, [0.0, *sw1, T1])) / E_bb
                   for f in (1 - eps, 1 + eps))
    slope = math.log10(off(1e-2) / off(1e-3))
    assert slope == pytest.approx(4.0 if robust else 2.0, abs=0.1)


def test_robust_variant_is_less_sensitive_at_ten_percent():
    # paper c = 0.5 (1.6 mode-1 periods); design frequency 10 % off the structure's: residual
    # amplitude relative to the bang-bang's, measured robust 0.30 / 0.21, plain 1.02 / 0.66
    c = 0.5
    lam, d, psi, _ = _mode(c)
    Tbb = 2 * math.sqrt(math.pi / c)
    E_bb = _energy(lam, _propagate(lam, d, psi, c, [0.0, Tbb / 2, Tbb]))
    for f in (0.9, 1.1):
        plain, robust = (math.sqrt(_energy(lam, _propagate(lam, d, psi, c, [0.0, *sw, T])) / E_bb)
                         for sw, T in (_design(c, False, omega_scale=f), _design(c, True, omega_scale=f)))
        assert robust < 0.5 * plain, (f, robust, plain)


@pytest.mark.parametrize("c", [0.02, 0.5])
def test_slew_times_order(c):
    s = {k: maneuvers.from_scenario(scenario.load("paper-fig2", [f"maneuver.kind={k}", f"maneuver.c={c}"]))
         for k in ("bang-bang", "zv", "zvd", "time-optimal", "time-optimal-robust", "smooth")}
    T = {k: m.duration for k, m in s.items()}
    assert T["bang-bang"] < T["time-optimal"] < T["time-optimal-robust"] < T["zvd"]
    assert T["time-optimal"] < T["zv"] < T["zvd"]
    assert T["smooth"] == pytest.approx(math.sqrt(2) * T["bang-bang"], rel=1e-14)


@pytest.mark.parametrize("kind", NEW)
@pytest.mark.parametrize("angle", [180.0, -40.0])
def test_rest_to_rest_same_peak_accel(kind, angle):
    c = 0.5
    s = scenario.load("paper-fig2", [f"maneuver.kind={kind}", f"maneuver.c={c}", f"maneuver.angle_deg={angle}"])
    man = maneuvers.from_scenario(s)
    assert isinstance(man, maneuvers.Maneuver) and man.kind == kind
    th = math.radians(angle)
    eps = 1e-9 * man.duration
    # rigid end conditions from the segments' own formulas just before t_f: round-off
    assert float(man.angle(man.tf - eps)) == pytest.approx(th, abs=1e-12)
    assert abs(float(man.rate(man.tf - eps))) < 1e-12 + c * eps
    assert man.scalars(man.tf) == (0.0, 0.0) and float(man.angle(man.tf + 1.0)) == th
    t = np.linspace(-0.5, man.tf + 0.5, 400001)
    a = man.accel(t)
    # the torque budget I_C c (the smooth peak is sampled within 1e-5 s: rel error ~1e-10)
    assert np.max(np.abs(a)) == pytest.approx(c, rel=1e-8)
    # rate and angle are the integrals of accel and rate (trapezoid, dt = 1.6e-5 s: error ~ c dt)
    dt = t[1] - t[0]
    W = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1])) * dt])
    assert np.max(np.abs(W - man.rate(t))) < 5 * c * dt
    w = man.rate(t)
    th_num = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1])) * dt])
    assert np.max(np.abs(th_num - man.angle(t))) < 5 * c * dt * man.duration
    for tt in np.linspace(0.0, man.tf, 37)[1:-1]:
        assert man.scalars(tt) == pytest.approx((float(man.rate(tt)), float(man.accel(tt))), rel=1e-12, abs=1e-15)


def test_smooth_accel_is_continuous_with_bounded_jerk():
    man = Smooth(theta_f=math.pi, c=0.02)
    h = man.h
    assert man.duration == pytest.approx(2 * math.sqrt(2 * math.pi / 0.02), rel=1e-15)
    assert float(man.accel(h / 2)) == pytest.approx(0.02, rel=1e-15)          # the peak, c
    t = np.linspace(-1.0, man.tf + 1.0, 2_000_001)
    jerk = np.diff(man.accel(t)) / (t[1] - t[0])
    # |jerk| <= pi c / h everywhere, also across t0, the mid switch and tf (a step would give c/dt)
    assert np.max(np.abs(jerk)) < math.pi * 0.02 / h * (1 + 1e-6)
    for ts in man.switch_times:
        assert abs(float(man.accel(ts - 1e-9)) - float(man.accel(ts))) < 1e-12


@pytest.mark.parametrize("kind", ["bang-bang", "zv", "zvd", "ei"] + NEW)
def test_piecewise_constant_accel_flag_tells_the_truth(kind):
    man = maneuvers.from_scenario(scenario.load("paper-fig2", [f"maneuver.kind={kind}", "maneuver.c=0.5"]))
    sw = np.array(man.switch_times)
    rng = np.random.default_rng(3)
    spread = 0.0
    for a, b in zip(sw[:-1], sw[1:]):
        vals = man.accel(a + (b - a) * rng.uniform(0.0, 1.0, 50))
        spread = max(spread, float(np.ptp(vals)))
    assert man.piecewise_constant_accel == (kind != "smooth")
    assert (spread == 0.0) == man.piecewise_constant_accel


def _residual_rms(man, s, post=10.0):
    tr, _ = LinearModel(s).fly(man, time_grid(man.tf + post, 0.002))
    return float(np.sqrt(np.mean(tr.tip[tr.t >= man.tf] ** 2)))


@pytest.mark.slow
def test_residual_vibration_on_the_linear_plant():
    # one elastic mode, slow slew (c = 0.005), open loop through run(): the residual tip RMS
    # after t_f relative to the bang-bang's.  Measured time-optimal 6.4 %, robust 1.1 %, smooth
    # 4.1 %: the rotating structure is stiffened by Omega0^2 K_22, which the design (made on the
    # structure at rest) leaves out and to which a slew spread over 25 periods is sensitive
    over = ["maneuver.c=0.005", "maneuver.post_s=10"] + ONE_MODE
    res = {k: run(scenario.load("paper-fig2", over + [f"maneuver.kind={k}"]), ("linear",))
           .summary["linear"]["residual_tip_rms_m"] for k in ["bang-bang"] + NEW}
    rel = {k: v / res["bang-bang"] for k, v in res.items()}
    assert rel["time-optimal"] < 0.1 and rel["time-optimal-robust"] < 0.03 and rel["smooth"] < 0.08, rel
    # the imperfection is the stiffening: at 4x the acceleration it is larger (measured 22 %)
    s = scenario.load("paper-fig2", ["maneuver.kind=time-optimal", "maneuver.c=0.02"] + ONE_MODE)
    bb = scenario.load("paper-fig2", ["maneuver.c=0.02"] + ONE_MODE)
    rel_fast = _residual_rms(maneuvers.from_scenario(s), s) / _residual_rms(maneuvers.from_scenario(bb), bb)
    assert rel_fast > 2 * rel["time-optimal"], (rel_fast, rel)


@pytest.mark.slow
def test_robust_variant_is_less_sensitive_on_the_linear_plant():
    # c = 0.005, one mode, design frequency 1 % off (the slew spans 25 periods: 1 % is ~1.6 rad
    # of phase by t_f); residual relative to the bang-bang's, measured plain 1.9 / 2.1,
    # robust 0.57 / 0.44
    s = scenario.load("paper-fig2", ["maneuver.c=0.005"] + ONE_MODE)
    bb = _residual_rms(maneuvers.from_scenario(s), s)
    for f in (0.99, 1.01):
        plain = _residual_rms(to.TimeOptimal(math.pi, 0.005, *_design(0.005, False, omega_scale=f)), s) / bb
        robust = _residual_rms(to.TimeOptimalRobust(math.pi, 0.005, *_design(0.005, True, omega_scale=f)), s) / bb
        assert robust < 0.5 * plain, (f, robust, plain)


@pytest.mark.slow
@pytest.mark.parametrize("kind", NEW)
def test_new_kinds_fly_both_plants_through_the_cli(kind, tmp_path):
    import json
    from mjslew.cli import main
    out = tmp_path / "o"
    over = [f"maneuver.kind={kind}", "maneuver.c=0.05", "maneuver.post_s=0.5"]
    assert main(["run", "paper-fig2", *[a for o in over for a in ("--set", o)],
                 "--plant", "both", "--out", str(out), "--quiet"]) == 0
    sm = json.loads((out / "summary.json").read_text())
    man = maneuvers.from_scenario(scenario.load("paper-fig2", over))
    # the run covers the slew's own t_f (summary.json's tf_s is the bang-bang's: analysis/outputs.py)
    t = np.load(out / "trajectory_mujoco.npz")["t"]
    assert man.tf + 0.5 - 0.005 <= t[-1] < man.tf + 0.5 + 0.01
    # MuJoCo and the linear model agree: measured 0.16 % (time-optimal), 0.06 % (smooth), the
    # bang-bang's 0.27 % (at c = 0.5 the linear model itself is off by 6 %: not the test here)
    assert sm["tip_nrmse"] < 0.01
    I_C = scenario.load("paper-fig2").inertia_cm
    for p in ("linear", "mujoco"):                               # the hub torque budget I_C c
        assert 0.9 * I_C * 0.05 < sm[p]["peak_torque"]["T3"] <= I_C * 0.05 * (1 + 1e-9), p


@pytest.mark.parametrize("kind", NEW)
def test_paper_compensator_refuses_the_new_kinds(kind, tmp_path, capsys):
    from mjslew.cli import main
    assert main(["run", "paper-fig6", "--set", f"maneuver.kind={kind}", "--out", str(tmp_path / "o")]) == 2
    assert "bang-bang slew of eq. (10)" in capsys.readouterr().err


def test_design_failures_are_one_line_scenario_errors(monkeypatch):
    kw = (math.pi, 0.5, (2.0,), 0.01, False, "time-optimal")
    good = to._refine
    for bad, needle in ((lambda sw, T, kw: np.array([*sw, T]) + [0.0, 0.0, 0.01, 0.0], "did not converge"),
                        (lambda sw, T, kw: good(sw, T, kw)[[1, 0, 2, 3]], "lost their order")):
        to.design.cache_clear()
        monkeypatch.setattr(to, "_refine", bad)
        with pytest.raises(scenario.ScenarioError, match=needle) as e:
            to.design(*kw)
        assert "maneuver.kind = 'time-optimal'" in str(e.value) and "\n" not in str(e.value)
    to.design.cache_clear()
