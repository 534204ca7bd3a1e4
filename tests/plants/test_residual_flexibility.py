"""The linear plant's residual-flexibility (static, mode-acceleration) correction.

Independent truths:
* static: Euler-Bernoulli closed forms of the inertia-relieved hub-beam under each input
  (a unit torque at an actuator, a hub torque, a force at the mass centre), free hub and a
  (nearly) clamped hub, for the slopes at all sensor stations and the tip deflection;
* closed loop: the paper-fig6 tip of a many-mode plant (same compensator, 7 modelled modes);
* off: the paper's matrices and outputs bit for bit.
"""
import numpy as np
import pytest
from numpy.polynomial import Polynomial as Poly

from mjslew import maneuvers, scenario
from mjslew.model import quasimodal
from mjslew.model.beam import HubBeam, modes
from mjslew.plants import linear as lin

# Static closed form vs the corrected 7-mode plant: the Hermite-cubic FE static solution is
# nodally exact for Euler-Bernoulli and interpolates the (at most quintic) exact deflection
# inside an element, so with 40 elements the slopes at the L/16 sensors (mid-element points)
# agree to ~1e-9 of the collocated slope (measured 2e-10 free hub); the nearly clamped hub
# (I_h, m_h x 1e8) leaves an inertia relief of 1e-8.  1e-6 is far below the 5.7 % the
# uncorrected 7-mode plant misses and below a 1 % mutation of the correction.
STATIC_RTOL = 1e-6
# The uncorrected 7-mode plant misses the slope collocated with each actuator (free hub,
# measured 6.7 %, 3.0 %, 2.1 %, 6.2 % at y = L/4 .. L; 1.5 % / 0.8 % at worst with 30 / 60
# modes): at least UNCORRECTED_MIN_DEFICIT everywhere and UNCORRECTED_MAX_DEFICIT at worst.
UNCORRECTED_MIN_DEFICIT = 0.015
UNCORRECTED_MAX_DEFICIT = 0.05


def _qm(hb, N=7, n_el=40, act=(0.25, 0.5, 0.75, 1.0), sen=tuple(np.arange(1, 17) / 16), zeta=0.0):
    L = hb.L
    return quasimodal.build(modes(hb, N, n_el), zeta=zeta, act_s=np.array(act) * L, sen_s=np.array(sen) * L)


def _plant(qm, residual: bool):
    man = maneuvers.BangBang.from_scenario(scenario.load("paper-fig6"))
    return lin.LinearPlant(qm, man, qm.residual() if residual else None)


def _static(plant, u):
    """Static outputs under the held input u (Omega0 = 0): relative slopes at the sensors [rad]
    and the tip deflection [m].  Retained modes v_e = Lambda_e^-1 (B_u u)_e, plus the plant's
    residual D_y u (rigid coordinates zero: they cancel in the relative slopes)."""
    x = np.zeros(plant.n)
    x[plant.ie] = (plant.Bu @ u)[plant.ide] / plant.lam
    y = plant.measure(x, u_prev=u, accel=0.0)
    lay = plant.layout
    rel = y[lay.sen_ang] - y[lay.hub_pos.start + lay.THETA]
    tip = x @ plant.tip_row + plant.tip_D @ u
    return rel, tip


def _closed_form(hb, s_eval, kind, a=None):
    """Inertia-relieved Euler-Bernoulli static response to a unit input: slopes w'(s) [rad]
    at s_eval and tip w(L) [m], relative to the hub.

    The free body accelerates rigidly (alpha = T / I_C about C for a torque, a = F / M for a
    force through C); in the hub frame the beam is a root-clamped cantilever under the d'Alembert
    load q(x) = -rho (alpha (r + x - d) + a) and the point torque; EI w'' = M(sigma), the
    moment of the loads outboard of sigma."""
    L, rho, EI, r, d = hb.L, hb.rho, hb.EI, hb.r, hb.d
    alpha = 1.0 / hb.I_cm if kind in ("beam_torque", "hub_torque") else 0.0
    acc = 1.0 / hb.M if kind == "force" else 0.0
    sg = Poly([0.0, 1.0])
    Lm = L - sg
    # int_sigma^L q(x) (x - sigma) dx with q = -rho (alpha (r - d + x) + acc)
    Mq = -rho * (alpha * ((r - d + sg) * Lm**2 / 2 + Lm**3 / 3) + acc * Lm**2 / 2)
    Iq = Mq.integ()                      # int_0^s M_q, zero at s = 0

    def slope(s):
        s = np.asarray(s, dtype=float)
        out = (Iq(s) - Iq(0.0)) / EI
        if kind == "beam_torque":
            out = out + np.minimum(s, a) / EI
        return out
    # tip: int_0^L w'(s) ds
    tip = ((Iq.integ()(L) - Iq.integ()(0.0)) - Iq(0.0) * L) / EI
    if kind == "beam_torque":
        tip += (a * a / 2 + a * (L - a)) / EI
    return slope(s_eval), tip


def _inputs(p):
    """(label, kind, actuator arc-length fraction, unit input vector) for every loading input."""
    out = [("T2", "force", None, 1), ("T3", "hub_torque", None, 2)]
    out += [(f"T_e{i}", "beam_torque", (i + 1) / 4, 3 + i) for i in range(p)]
    rows = []
    for label, kind, a, col in out:
        u = np.zeros(3 + p)
        u[col] = 1.0
        rows.append((label, kind, a, u))
    return rows


@pytest.mark.parametrize("hub", ["free", "clamped"])
def test_static_slopes_and_tip_match_euler_bernoulli(hub):
    hb = HubBeam.from_scenario(scenario.load("paper-fig6"))
    if hub == "clamped":                        # an immovable hub: alpha -> 0 (relief 1e-8)
        hb = HubBeam(r=hb.r, m_h=hb.m_h * 1e8, I_h=hb.I_h * 1e8, L=hb.L, rho=hb.rho, EI=hb.EI)
    qm = _qm(hb)
    cor, unc = _plant(qm, True), _plant(qm, False)
    s_sen = qm.sen_s
    deficits = []
    for label, kind, a, u in _inputs(cor.p):
        exact, tip_exact = _closed_form(hb, s_sen, kind, None if a is None else a * hb.L)
        scale = np.abs(exact).max()
        rel_c, tip_c = _static(cor, u)
        err = np.abs(rel_c - exact).max()
        assert err <= STATIC_RTOL * scale, f"{hub} hub, {label}: slopes off by {err / scale:.2e} of {scale:.3g}"
        assert abs(tip_c - tip_exact) <= STATIC_RTOL * abs(tip_exact), f"{hub} hub, {label}: tip {tip_c} vs {tip_exact}"
        if kind == "beam_torque":               # the cause: uncorrected, low next to the actuator
            j = int(np.argmin(np.abs(s_sen - a * hb.L)))
            rel_u, _ = _static(unc, u)
            deficits.append(1.0 - rel_u[j] / exact[j])
    assert min(deficits) >= UNCORRECTED_MIN_DEFICIT, f"{hub} hub: uncorrected collocated deficits {deficits}"
    assert max(deficits) >= UNCORRECTED_MAX_DEFICIT, f"{hub} hub: uncorrected collocated deficits {deficits}"


def test_maneuver_load_is_the_hub_torque_of_the_rigid_slew():
    """-Omega0' Psi_e = I_C Omega0' E3 (Psi_e = -I_C psi): the maneuver's static outputs per unit
    Omega0' are those of a hub torque I_C [N m], exactly (same modal load, rounding apart)."""
    s = scenario.load("paper-fig6")
    qm = quasimodal.from_scenario(s)
    p = _plant(qm, True)
    I_C = s.inertia_cm
    assert np.allclose(p.dy, I_C * p.Dy[:, 2], rtol=1e-12, atol=1e-15 * np.abs(p.dy).max())
    assert np.isclose(p.tip_d, I_C * p.tip_D[2], rtol=1e-12)
    assert np.abs(p.dy).max() > 0


def test_off_is_the_paper_bit_for_bit():
    """Option off (the default): the paper's matrices, C_y, B_u and outputs, untouched."""
    s = scenario.load("paper-fig6")
    assert s.model.residual_flexibility is False
    qm = quasimodal.from_scenario(s)
    before = {k: np.array(getattr(qm, k)) for k in ("Lambda", "D_bar", "G_bar", "K_bar", "Psi_bar", "E_bar", "C_bar")}
    res = qm.residual()                                     # building the residual changes nothing
    fresh = _qm(HubBeam.from_scenario(s), 7, s.model.n_elements, s.actuators.positions, s.sensors.positions,
                s.beam.zeta)
    for k, v in before.items():
        assert np.array_equal(getattr(qm, k), v), k
        assert np.array_equal(getattr(fresh, k), v), k
    assert res.N == 7 and res.K == 2 * s.model.n_elements - 7
    man = maneuvers.from_scenario(s)
    off, on = lin.LinearPlant(qm, man), lin.LinearPlant(qm, man, res)
    for k in ("A0", "A1", "A2", "A3", "Bu", "Cy", "tip_row", "tip_ang_row", "r"):
        assert np.array_equal(getattr(off, k), getattr(on, k)), k
    assert not off.Dy.any() and not off.dy.any() and not off.tip_D.any() and off.tip_d == 0.0
    x = np.random.default_rng(0).normal(size=off.n)
    assert np.array_equal(off.measure(x, np.ones(3 + off.p), 1.0), off.Cy @ x)


# --------------------------------------------------------------------------------------
# Closed loop (paper-fig6, the compensator exactly as designed: 7 modelled modes)
# --------------------------------------------------------------------------------------

# Reference: the *uncorrected* plant with every mode of a 16-element FE model (32 modes,
# 8-32 dynamic), whose static compliance the corrected 7-mode plant of the same FE model
# carries as D_y: the two differ only by the dynamics of modes 8-32 (measured 0.03 % at t_1-,
# 0.005 % at t_f-).  CLOSED_RTOL = 0.2 % is ~100x below the uncorrected 7-mode plant's gap
# (23 %) and below a 10 % change of the correction (which moves the tip by ~3 %).
CLOSED_RTOL = 2e-3
# dt of the 32-link chain: sampling 3.9 kHz, above twice the 16-element model's top mode
# (1.24 kHz), so no mode aliases through the sampled compensator (at the default 1.04 ms,
# plants with modes above ~750 Hz go unstable in closed loop: measured).
DT_FINE = 0.000259
# Compiled vs NumPy path with the correction: as tests/plants/test_linear_compiled.py
# (the same stages summed in another order; measured ~1e-15).
PATH_RTOL = 1e-10


@pytest.fixture(scope="module")
def fig6_loop():
    """(scenario, maneuver, controller factory(dt)) of paper-fig6."""
    from mjslew.controllers import PlantContext, make as make_controller
    from mjslew.plants.layout import InputLayout, MeasurementLayout
    s = scenario.load("paper-fig6")
    man = maneuvers.from_scenario(s)

    def controller(dt):
        ctx = PlantContext(scenario=s, maneuver=man, dt=dt, layout=MeasurementLayout(len(s.sensors.positions)),
                           inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
        return make_controller(s, ctx)
    return s, man, controller


def _left(tr, t):
    """Tip [m] at the last sample at or before t: Omega0' jumps at t_1 and t_f, and so does
    the quasi-static part, while dynamic modes take a half period to follow."""
    return tr.tip[max(0, int(np.searchsorted(tr.t, t + 1e-12, side="right")) - 1)]


@pytest.mark.slow
def test_closed_loop_tip_corrected_7_modes_matches_all_modes(fig6_loop):
    from mjslew.plants.common import time_grid
    s, man, controller = fig6_loop
    ctl = controller(DT_FINE)
    grid = time_grid(man.tf + s.maneuver.post_s, DT_FINE, 0.005)
    hb = HubBeam.from_scenario(s)
    tips = {}
    for label, N, res in (("corrected 7", 7, True), ("uncorrected 7", 7, False), ("all 32", 32, False)):
        qm = _qm(hb, N, 16, s.actuators.positions, s.sensors.positions, s.beam.zeta)
        plant = lin.LinearPlant(qm, man, qm.residual() if res else None)
        n_sub = max(1, int(np.ceil(qm.omega.max() * DT_FINE / 0.5)))      # omega h <= 0.5
        tr = lin.simulate(plant, grid, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, controller=ctl,
                          substeps=n_sub)
        tips[label] = np.array([_left(tr, man.t1), _left(tr, man.tf)])
    ref = tips["all 32"]
    err_c = np.abs(tips["corrected 7"] - ref) / np.abs(ref)
    err_u = np.abs(tips["uncorrected 7"] - ref) / np.abs(ref)
    assert np.all(err_c <= CLOSED_RTOL), f"corrected 7 modes vs all 32: {err_c} ({tips})"
    assert np.all(err_u > 10 * CLOSED_RTOL), f"uncorrected 7 modes should miss: {err_u} ({tips})"


@pytest.mark.slow
@pytest.mark.parametrize("loop", ["open", "closed"])
def test_compiled_and_numpy_paths_agree_with_the_correction(fig6_loop, loop):
    """Both paths of :func:`linear.simulate` with the correction, default dt; and ``run``'s
    plant (LinearModel with model.residual_flexibility = true) is that plant."""
    from mjslew.plants import LinearModel
    from mjslew.plants.common import time_grid
    s0, man, controller = fig6_loop
    s = scenario.load("paper-fig6", ["model.residual_flexibility=true"])
    dt = 0.00104
    grid = time_grid(man.tf + 0.5, dt, 0.005)
    ctl = controller(dt) if loop == "closed" else None
    qm = quasimodal.from_scenario(s)
    kw = dict(scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, controller=ctl)
    a = lin.simulate(lin.LinearPlant(qm, man, qm.residual()), grid, compiled=True, **kw)
    b = lin.simulate(lin.LinearPlant(qm, man, qm.residual()), grid, compiled=False, **kw)
    off = lin.simulate(lin.LinearPlant(qm, man), grid, compiled=True, **kw)
    assert a.meta["compiled"] and not b.meta["compiled"] and a.meta["residual_modes"] == 73
    for what in ("tip", "tip_angle", "sensors", "v_hub"):
        x, y = getattr(a, what), getattr(b, what)
        scale = np.abs(y).max()
        assert np.abs(x - y).max() <= PATH_RTOL * scale, what
    if loop == "closed":        # the correction is there and sizeable: the tip moves by > 10 %
        assert np.abs(a.tip - off.tip).max() > 0.1 * np.abs(off.tip).max()
    else:                       # open loop, u = 0: only the maneuver's static tip, tip_d Omega0'(t-)
        p = lin.LinearPlant(qm, man, qm.residual())
        want = np.array([p.tip_d * p.accel_before(t) for t in a.t])
        assert np.abs(want).max() > 0
        assert np.abs((a.tip - off.tip) - want).max() <= 1e-9 * np.abs(want).max()
    via_run, _ = LinearModel(s).fly(man, grid, controller=ctl, compiled=True)
    assert via_run.meta["residual_modes"] == 73 and np.array_equal(via_run.tip, a.tip)
