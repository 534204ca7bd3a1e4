"""Stability margins (mjslew.analysis.margins) against hand-derived results, python-control,
exact closed-loop eigenvalues, and flights with a measurement delay.

The paper-fig6 checks use the 16-link chain (``mujoco.links=16``, dt = 1.04 ms: ~0.3 s a
flight) instead of the 48-link default (dt = 0.115 ms, ~9 s a design) to keep the file fast;
the margins of the 48-link loop are in docs/margins.md.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from mjslew import scenario as scn
from mjslew.analysis import margins as mg

K_TEXT = 2.0                      # L(s) = k / (s (s + 1) (s + 2)), k = 2


def _textbook(w):
    s = 1j * np.asarray(w)
    return K_TEXT / (s * (s + 1) * (s + 2))


def _hand_textbook():
    """Hand results for k / (s (s+1) (s+2)).

    Phase crossover: -90 - atan w - atan(w/2) = -180  <=>  w^2 / 2 = 1, w = sqrt 2, where
    |L| = k / (sqrt2 sqrt3 sqrt6) = k / 6, so GM = 6 / k.  Gain crossover: w^2 (w^2 + 1)
    (w^2 + 4) = k^2, PM = 90 - atan w - atan(w / 2), delay margin PM / w.
    """
    wc = brentq(lambda w: w**2 * (w**2 + 1) * (w**2 + 4) - K_TEXT**2, 1e-3, 10.0, xtol=1e-14)
    pm = 90.0 - math.degrees(math.atan(wc) + math.atan(wc / 2))
    return dict(gm_db=20 * math.log10(6 / K_TEXT), wpc=math.sqrt(2), pm=pm, wgc=wc,
                delay=math.radians(pm) / wc)


def test_siso_textbook_continuous_against_hand_and_python_control():
    w = np.geomspace(1e-3, 1e3, 4000)
    m = mg.siso_margins(_textbook, w, dt=0.0)
    h = _hand_textbook()
    # refined by brentq on the exact response: agreement to 1e-8 relative is what brentq's
    # tolerances give; 1e-6 leaves room for the log grid's bracket
    assert m.gain_db == pytest.approx(h["gm_db"], rel=1e-6)
    assert m.gain_hz * 2 * math.pi == pytest.approx(h["wpc"], rel=1e-6)
    assert m.phase_deg == pytest.approx(h["pm"], rel=1e-6)
    assert m.phase_hz * 2 * math.pi == pytest.approx(h["wgc"], rel=1e-6)
    assert m.delay_s == pytest.approx(h["delay"], rel=1e-6)
    L = control.tf([K_TEXT], [1, 3, 2, 0])
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    assert m.gain_db == pytest.approx(20 * math.log10(gm), rel=1e-6)
    assert m.phase_deg == pytest.approx(pm, rel=1e-6)
    # the disk margin: python-control's SISO disk_margins on the same grid (it takes the grid
    # maximum; ours is refined between grid points, so it may only be smaller, by < 1e-4)
    dm, dgm, dpm = control.disk_margins(L, w, skew=0.0)
    assert m.disk == pytest.approx(dm, rel=1e-4) and m.disk <= dm * (1 + 1e-12)
    assert m.disk_gain_db == pytest.approx(dgm, rel=1e-3)
    assert m.disk_phase_deg == pytest.approx(dpm, rel=1e-3)


def _siso_loop(P, K, dt):
    """A SampledLoop of a SISO discrete plant P (control.StateSpace) under static u = K y."""
    return mg.SampledLoop(plant="test", time="post", t=0.0, dt=dt, A=P.A, B=P.B, C=P.C,
                          F=np.zeros((1, 1)), G=np.zeros((1, 1)), H=np.zeros((1, 1)), J=np.array([[K]]),
                          inputs=("u",), outputs=("y",))


def test_discrete_loop_against_python_control_and_eigenvalues():
    dt = 0.05
    Pd = control.sample_system(control.ss(control.tf([1.0], [1, 3, 2, 0])), dt, method="zoh")
    loop = _siso_loop(Pd, -K_TEXT, dt)               # u = -k y: negative feedback, L = k P
    m = mg.loop_margins(loop, outputs=False)
    assert m.stable
    c = m.inputs[0]
    gm, pm, _, wpc, wgc, _ = control.stability_margins(K_TEXT * Pd)
    assert c.gain_db == pytest.approx(20 * math.log10(gm), rel=1e-5)
    assert c.phase_deg == pytest.approx(pm, rel=1e-5)
    assert c.phase_hz * 2 * math.pi == pytest.approx(wgc, rel=1e-5)
    # the common gain (closed-loop eigenvalues) is the same margin for one channel
    assert m.input_all.gain_db == pytest.approx(c.gain_db, abs=2e-4)
    # the ZOH costs phase: less margin than the continuous loop (hand: 1e-4 relative or more)
    h = _hand_textbook()
    assert c.phase_deg < h["pm"] and c.gain_db < h["gm_db"]
    w = mg.frequency_grid(loop)
    dm, _, _ = control.disk_margins(K_TEXT * Pd, w, skew=0.0)
    assert c.disk == pytest.approx(dm, rel=1e-4)
    # the delay margin in steps: floor(tau) steps of delay stable, ceil(tau) unstable
    d = c.delay_steps
    assert mg.delay_loop(loop, math.floor(d)).radius() < 1.0 < mg.delay_loop(loop, math.ceil(d)).radius()


A_DOYLE = 10.0


def _doyle(dt):
    """Doyle's spinning body, P = [[s - a^2, a (s + 1)], [-a (s + 1), s - a^2]] / (s^2 + a^2), K = I."""
    a = A_DOYLE
    A = np.array([[0.0, a], [-a, 0.0]])
    B = np.eye(2)
    C = np.array([[1.0, a], [-a, 1.0]])
    Pd = control.sample_system(control.ss(A, B, C, np.zeros((2, 2))), dt, method="zoh")
    return mg.SampledLoop(plant="doyle", time="post", t=0.0, dt=dt, A=Pd.A, B=Pd.B, C=Pd.C,
                          F=np.zeros((1, 1)), G=np.zeros((1, 2)), H=np.zeros((2, 1)), J=-np.eye(2),
                          inputs=("u1", "u2"), outputs=("y1", "y2")), Pd


def test_mimo_doyle_loop_at_a_time_vs_simultaneous():
    """Hand: each loop broken alone is l_i = 1/s (GM inf, PM 90 deg at 1 rad/s, delay pi/2 s,
    disk alpha = 1 / max |s/(s+1) - 1/2| = 2); but diag(1 + e, 1 - e) destabilises at
    1 - (1 + a^2) e^2 = 0, e = 0.0995 (the characteristic polynomial s^2 + (k1 + k2) s +
    1 + e1 + e2 + e1 e2 (1 + a^2)), so the simultaneous disk margin is below ~0.1."""
    # the discretised loop tends to the continuous one as a dt -> 0 (measured: the crossover
    # 0.64 / 0.95 / 0.995 rad/s at dt = 1e-2 / 1e-3 / 1e-4 s); at 1e-4 the hand values hold to
    # 0.5 % in w and the delay, 0.01 deg in phase, 0.1 % in alpha
    dt = 1e-4
    loop, Pd = _doyle(dt)
    m = mg.loop_margins(loop)
    assert m.stable
    for c in m.inputs:
        assert c.phase_deg == pytest.approx(90.0, abs=0.01)
        assert c.phase_hz * 2 * math.pi == pytest.approx(1.0, rel=0.006)
        assert c.delay_s == pytest.approx(math.pi / 2, rel=0.006)
        assert c.disk == pytest.approx(2.0, rel=1e-3)
    assert m.input_all.gain_db > 40.0             # a common gain: stable for every k > 0 (hand)
    e = 1.0 / math.sqrt(1.0 + A_DOYLE**2)
    assert loop.radius(np.array([1 + 0.97 * e, 1 - 0.97 * e])) < 1.0 < loop.radius(np.array([1 + 1.03 * e, 1 - 1.03 * e]))
    assert m.input_all.disk < 0.1
    # the unstructured bound against python-control's own sensitivity of the same loop
    w = mg.frequency_grid(loop)
    S = control.feedback(control.ss([], [], [], np.eye(2), dt=dt), Pd)
    mag, ph, _ = S.frequency_response(w)
    Sjw = (mag * np.exp(1j * ph)).transpose(2, 0, 1)
    smax = np.linalg.svd(Sjw - 0.5 * np.eye(2)[None], compute_uv=False)[:, 0]
    assert m.input_all.disk == pytest.approx(1.0 / smax.max(), rel=1e-6)


@pytest.fixture(scope="module")
def fig6_16():
    s = scn.load("paper-fig6", ["mujoco.links=16"])
    ls = mg.scenario_loops(s, times=("post",), plants=("linear", "mujoco"))
    return s, ls, {k: mg.loop_margins(lp, outputs=False, curves=False) for k, lp in ls.loops.items()}


def test_channel_margins_match_closed_loop_eigenvalues(fig6_16):
    """Each input channel's gain and phase margin, applied to that channel alone, puts the exact
    closed loop on the unit circle: 0.1 % beyond it unstable, 0.1 % short of it stable."""
    _, ls, res = fig6_16
    for key, m in res.items():
        lp = ls.loops[key]
        assert m.stable
        for i, c in enumerate(m.inputs):
            if math.isfinite(c.gain_db):
                g = 10 ** (c.gain_db / 20)
                k_in, k_out = np.ones(len(lp.inputs)), np.ones(len(lp.inputs))
                k_in[i], k_out[i] = g ** 0.999, g ** 1.001
                assert lp.radius(k_in) < 1.0 < lp.radius(k_out), (key, c.where)
            if math.isfinite(c.phase_deg):
                k_in, k_out = np.ones(len(lp.inputs), complex), np.ones(len(lp.inputs), complex)
                k_in[i] = np.exp(-1j * math.radians(c.phase_deg) * 0.999)
                k_out[i] = np.exp(-1j * math.radians(c.phase_deg) * 1.001)
                assert lp.radius(k_in) < 1.0 < lp.radius(k_out), (key, c.where)


def _fly(d, plant, post_s):
    from mjslew.run import run
    s = scn.load("paper-fig6", ["mujoco.links=16", f"loop.delay_steps={d}", f"maneuver.post_s={post_s}"])
    r = run(s, (plant,), failures="record", output_dt=0.00104)
    assert not r.failures
    tr = r.trajectories[plant]
    return s, tr.t, tr.tip


def test_delay_margin_against_linear_flights(fig6_16):
    """Linear plant, 16 links: the delay margin is 1.3 steps; one step of measurement delay
    decays and two grow, at the rates ln(rho)/dt of the delayed loop (measured within 15 %:
    the envelope fit over ~1.5 s of a 35 Hz oscillation with slower modes beside it)."""
    s, ls, res = fig6_16
    tau = res[("linear", "post")].input_all.delay_steps
    assert 1.0 < tau < 2.0
    tf = 5.0132565
    # decaying: 4 s after t_f, fitted from t_f + 1 s (the faster modes gone); growing: 2 s
    # (at two steps the tip passes 2 L, the divergence rule, 2.2 s after t_f)
    for d, post, start in ((math.floor(tau), 4.0, 1.0), (math.ceil(tau), 2.0, 0.2)):
        pred = mg.growth_rate(mg.delay_loop(ls.loops[("linear", "post")], d).radius(), ls.dt)
        _, t, tip = _fly(d, "linear", post)
        meas = mg.measured_growth(t, tip, tf + start, t[-1], window=0.2)
        print(f"linear, delay {d} steps: growth measured {meas:.4f} 1/s, predicted {pred:.4f} 1/s")
        assert (meas < 0) == (d < tau) and (pred < 0) == (d < tau)
        assert meas == pytest.approx(pred, rel=0.15), (d, meas, pred)


def test_delay_margin_against_mujoco_flights(fig6_16):
    """MuJoCo, 16 links: the delay margin is 0.15 steps (set at ~200 Hz, a truth mode the model
    lacks).  Without delay the loop decays; one step grows, at the frozen t_0+ loop's rate
    (the growth starts during the slew) until a limit cycle near 0.05 m stops it (measured
    from 1e-4 to 1e-2 m of the high-passed tip: within 20 % of the prediction)."""
    s, ls, res = fig6_16
    tau = res[("mujoco", "post")].input_all.delay_steps
    assert 0.0 < tau < 1.0
    s1 = scn.load("paper-fig6", ["mujoco.links=16", "loop.delay_steps=1"])
    ls1 = mg.scenario_loops(s1, times=("t0",), plants=("mujoco",))
    pred = mg.growth_rate(ls1.loops[("mujoco", "t0")].radius(), ls.dt)
    assert pred > 0
    _, t, tip = _fly(1, "mujoco", 0.2)
    hp = tip - np.convolve(tip, np.ones(19) / 19, mode="same")     # above ~50 Hz
    env = np.array([np.max(np.abs(hp[i:i + 10])) for i in range(0, len(hp) - 10, 10)])
    te = t[0:len(hp) - 10:10] + 5 * (t[1] - t[0])
    a, b = np.flatnonzero(env > 1e-4)[0], np.flatnonzero(env > 1e-2)[0]
    meas = math.log(env[b] / env[a]) / (te[b] - te[a])
    print(f"mujoco, delay 1 step: growth measured {meas:.2f} 1/s, predicted (t0+) {pred:.2f} 1/s")
    assert meas == pytest.approx(pred, rel=0.2), (meas, pred)
    pred0 = res[("mujoco", "post")].growth_per_s
    _, t, tip = _fly(0, "mujoco", 1.5)
    meas0 = mg.measured_growth(t, tip, 5.0132565 + 0.2, t[-1], window=0.1)      # from t_f + 0.2 s
    assert meas0 < 0 and pred0 < 0


def test_margin_metrics_keys_and_values(fig6_16):
    s, _, res = fig6_16
    row = mg.margin_metrics(s, plants=("linear", "mujoco"))
    assert set(row) == {f"{p}.{k}" for p in ("linear", "mujoco") for k in mg.METRIC_KEYS}
    m = res[("mujoco", "post")]
    assert row["mujoco.margin_delay_steps"] == pytest.approx(m.input_all.delay_steps, rel=1e-3)
    assert row["mujoco.margin_spectral_radius"] == pytest.approx(m.radius, rel=1e-12)


def test_cli_margins_writes_folder_and_refuses_bad_times(tmp_path, capsys):
    from mjslew.cli import main
    out = tmp_path / "m"
    assert main(["margins", "paper-fig6", "--set", "mujoco.links=16", "--times", "nope", "--out", str(out)]) == 2
    assert not out.exists()
    assert "--times" in capsys.readouterr().err
    assert main(["margins", "paper-fig6", "--set", "mujoco.links=16", "--times", "post", "--out", str(out),
                 "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"margins.md", "margins.json", "sigma.png", "nyquist.png", "manifest.json"} <= names
    md = (out / "margins.md").read_text()
    assert "mujoco" in md and "design_model" in md


def test_delay_margin_against_linear_flights_fig3():
    """A second design, paper-fig3 (16 links; the linear plant: its MuJoCo post loop is
    unstable at 16 links, radius 1.0017, the documented limit cycle): the delay margin is 19.2
    steps; 20 steps grow at the predicted rate (measured 0.3678 vs 0.3673 1/s: 5 % allowed for
    the envelope fit), 19 decay (the fit sees faster modes too, so only the sign is checked)."""
    from mjslew import maneuvers
    from mjslew.run import run
    s = scn.load("paper-fig3", ["mujoco.links=16"])
    ls = mg.scenario_loops(s, times=("post",), plants=("linear",))
    m = mg.loop_margins(ls.loops[("linear", "post")], outputs=False, curves=False)
    tau = m.input_all.delay_steps
    assert 19.0 < tau < 20.0
    for d in (math.floor(tau), math.ceil(tau)):
        pred = mg.growth_rate(mg.delay_loop(ls.loops[("linear", "post")], d).radius(), ls.dt)
        s2 = scn.load("paper-fig3", ["mujoco.links=16", f"loop.delay_steps={d}", "maneuver.post_s=3.0"])
        r = run(s2, ("linear",), failures="record", output_dt=ls.dt)
        assert not r.failures
        tr = r.trajectories["linear"]
        meas = mg.measured_growth(tr.t, tr.tip, maneuvers.from_scenario(s2).tf + 1.0, tr.t[-1], window=0.2)
        assert (meas < 0) == (pred < 0) == (d < tau)
        if d > tau:
            assert meas == pytest.approx(pred, rel=0.05), (meas, pred)


def test_delay_margin_against_flights_fig8_both_plants():
    """A second design on MuJoCo, paper-fig8 (16 links): delay margins 0.36 steps (linear) and
    0.044 steps (MuJoCo), so the nominal loop (0 steps) decays - on MuJoCo at the predicted
    rate (measured -1.382 vs -1.392 1/s: the slowest mode dominates the tip there; 5 %) - and
    one step diverges on both plants (predicted growth 25 1/s and 208 1/s at t_0+; flown:
    the linear tip passes 2 L at 0.62 s, MuJoCo fails at 0.083 s)."""
    from mjslew import maneuvers
    from mjslew.run import run
    s = scn.load("paper-fig8", ["mujoco.links=16", "maneuver.post_s=2.0"])
    ls = mg.scenario_loops(s, times=("post",), plants=("linear", "mujoco"))
    res = {k: mg.loop_margins(lp, outputs=False, curves=False) for k, lp in ls.loops.items()}
    taus = {k[0]: m.input_all.delay_steps for k, m in res.items()}
    assert 0.0 < taus["mujoco"] < taus["linear"] < 1.0
    r = run(s, ("linear", "mujoco"), failures="record", output_dt=ls.dt)
    assert not r.failures
    tr = r.trajectories["mujoco"]
    meas = mg.measured_growth(tr.t, tr.tip, maneuvers.from_scenario(s).tf + 0.2, tr.t[-1], window=0.1)
    assert meas == pytest.approx(res[("mujoco", "post")].growth_per_s, rel=0.05)
    s1 = scn.load("paper-fig8", ["mujoco.links=16", "maneuver.post_s=2.0", "loop.delay_steps=1"])
    r1 = run(s1, ("linear", "mujoco"), failures="record")
    assert set(r1.failures) == {"linear", "mujoco"}
    assert r1.failures["mujoco"].t < r1.failures["linear"].t     # the faster predicted growth fails first
