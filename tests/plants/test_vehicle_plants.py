"""Both plants and the controllers on a vehicle ([hub] + [[appendages]]), 16 links per appendage.

Truths used: the one-beam code path (beam.py / quasimodal.py / mjcf.py, an independent
implementation) for a one-appendage vehicle; the MuJoCo chain (a second, nonlinear method)
for the linear model of two-appendage vehicles; the compiled measure_into kernel for the
NumPy measurement of sensors on any appendage; the mirror symmetry of two-arrays.
"""

import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.controllers import PlantContext, make as make_controller
from mjslew.errors import DesignConditionError, ScenarioError
from mjslew.plants import FEBeam, LinearModel, MujocoChain, tip_metrics, truth_chain
from mjslew.plants.common import time_grid
from mjslew.plants.layout import InputLayout, MeasurementLayout


def fly(s, controller=False, post=None):
    ch = truth_chain(s)
    man = maneuvers.from_scenario(s)
    grid = time_grid(man.tf + (s.maneuver.post_s if post is None else post), ch.timestep)
    ctl = None
    if controller:
        ctx = PlantContext(scenario=s, maneuver=man, dt=grid.dt, layout=MeasurementLayout(len(s.sensors.positions)),
                           inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
        ctl = make_controller(s, ctx)
    lin, _ = LinearModel(s, ch).fly(man, grid, controller=ctl, compiled=True)
    mj, _ = MujocoChain(s, ch).fly(man, grid, controller=ctl, compiled=True)
    return man, lin, mj


def nrmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2)))


def paper_as_vehicle(base="paper", sets=()):
    p = scenario.load("paper")
    b = p.beam
    d = {"extends": base, "name": "paper-as-vehicle", "hub": {"radius": p.hub.radius, "mass": p.hub.mass,
                                                              "inertia": p.hub.inertia},
         "appendages": [{"name": "beam", "angle_deg": 0.0, "length": b.length, "rho": b.rho, "EI": b.EI,
                         "zeta": b.zeta}]}
    return scenario.load(d, list(sets))


def test_one_appendage_vehicle_flies_like_the_one_beam_path():
    sets = ["maneuver.c=0.2", "maneuver.post_s=2.0"]
    s1 = scenario.load("paper", sets)
    sv = paper_as_vehicle(sets=sets)
    assert sv.is_vehicle and sv.total_mass == pytest.approx(s1.total_mass, rel=1e-14)
    _, l1, m1 = fly(s1)
    _, lv, mv = fly(sv)
    # the vehicle's quasimodal matrices equal the one-beam ones to ~1e-10 (its own, more accurate
    # eigen-solution; docs/vehicle.md), its calibrated chain the mjcf chain to ~1e-10 in frequency:
    # 1e-6 of the peak tip leaves a margin of 1e4 over that and catches any factor or sign slip
    for a, b in ((l1, lv), (m1, mv)):
        peak = np.abs(a.tip).max()
        assert np.abs(a.tip - b.tip).max() < 1e-6 * peak
        assert np.abs(a.v_hub - b.v_hub).max() < 1e-6 * np.abs(a.v_hub).max() + 1e-12
    assert np.allclose(mv.meta["tips_m"]["beam"], mv.tip, rtol=0, atol=0)
    assert np.allclose(lv.meta["tips_m"]["beam"], lv.tip, rtol=0, atol=0)


def test_gentle_slew_linear_vs_mujoco_on_two_unequal_appendages():
    # asymmetric: stepped px with tip body, uniform mx, the mass centre off the hub centre
    s = scenario.load("asymmetric", ["maneuver.c=0.05", "maneuver.post_s=3.0"])
    assert abs(s.cm[0]) > 0.005
    _, lin, mj = fly(s)
    L = {a.name: a.length for a in s.appendages}
    tm = tip_metrics({"linear": lin, "mujoco": mj}, s)
    for name in ("px", "mx"):
        peak = tm["mujoco"][f"max_abs_tip_{name}_m"]
        assert 0.002 < peak / L[name] < 0.02                   # a gentle slew: both tips bend, < 2 % L
        # measured 0.2 % at c = 0.2; the bar: the 16-link chain's own discretisation (~0.2 %,
        # docs/vehicle.md) plus the linear model's O((w/L)^2) geometric error, well under 1 %
        assert tm[f"tip_{name}_nrmse"] < 0.01, (name, tm[f"tip_{name}_nrmse"])
    # the first appendage is Trajectory.tip on both plants
    assert np.array_equal(np.asarray(mj.meta["tips_m"]["px"]), mj.tip)
    # the hub-centre track (linear: mass-centre point minus R(dtheta) c; MuJoCo: the slide joints,
    # which start at 0 where the linear hub starts at -c): the displacement from the start agrees
    dl, dm = lin.hub[:, :2] - lin.hub[0, :2], mj.hub[:, :2] - mj.hub[0, :2]
    assert np.abs(dl).max() > 0.5 * abs(s.cm[0])            # turning about C moves the hub by ~|c|
    assert np.abs(dl - dm).max() < 0.01 * np.abs(dm).max()


def test_two_arrays_closed_loop_on_both_plants():
    # without accommodation (the built-in flies with it): the loop whose plants agree to 3 %
    s = scenario.load("two-arrays-closed", ["maneuver.post_s=3.0", "controller.accommodation=false"])
    man, lin, mj = fly(s, controller=True)
    _, lin0, mj0 = fly(scenario.load("two-arrays", ["maneuver.post_s=3.0"]))
    for tr, tr0 in ((lin, lin0), (mj, mj0)):
        after, after0 = tr.t > man.tf, tr0.t > man.tf
        for name in ("px", "mx"):
            w, w0 = np.asarray(tr.meta["tips_m"][name]), np.asarray(tr0.meta["tips_m"][name])
            # the loop takes out most of the residual vibration (measured 6 % of open loop)
            assert np.sqrt(np.mean(w[after] ** 2)) < 0.15 * np.sqrt(np.mean(w0[after0] ** 2))
        # mirror symmetry of vehicle and devices: the arrays move alike (a sign slip on the
        # second appendage's devices or tip breaks it); 1e-6 of the peak, far above round-off
        px, mx = (np.asarray(tr.meta["tips_m"][k]) for k in ("px", "mx"))
        assert np.abs(px - mx).max() < 1e-6 * np.abs(px).max()
    assert mj.meta["compiled_fallback"].startswith("sensors beyond the first appendage")
    # the plants agree (measured 3.2 %: the linear model's geometric error at 3 % L)
    assert nrmse(mj.tip, lin.tip) < 0.06


def test_vehicle_measurement_equals_the_compiled_kernel():
    import mujoco
    from mjslew.plants import mujoco as M
    from mjslew.plants.kernels import measure_into
    s = scenario.load("two-arrays-closed", ['sensors.positions=["px:0.3", "px:1.0", "px:0.6"]'])
    ch = truth_chain(s)
    m = ch.sim_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    d.qpos[:] = 0.05 * rng.standard_normal(m.nq)
    d.qvel[:] = 0.05 * rng.standard_normal(m.nv)
    mujoco.mj_forward(m, d)
    sm = M.sensor_map(ch)
    assert sm.kernel_ok
    y_k = np.empty(sm.index[5] * 2 + 6)
    measure_into(d.sensordata, d.qpos, d.qvel, sm.index, 0.3, 0.2, y_k)
    y_n = M._measure_vehicle(sm, d, 0.3, 0.2, np.empty_like(y_k))
    assert np.allclose(y_n, y_k, rtol=0, atol=1e-14)
    # sensors on the second appendage: the same formula on its own hinges, against MuJoCo's site frame
    s2 = scenario.load("two-arrays-closed", ['sensors.positions=["mx:1.0"]'])
    ch2 = truth_chain(s2)
    d2 = mujoco.MjData(ch2.sim_model)
    d2.qpos[:] = 0.05 * rng.standard_normal(ch2.sim_model.nq)
    mujoco.mj_forward(ch2.sim_model, d2)
    sm2 = M.sensor_map(ch2)
    assert not sm2.kernel_ok
    y = M.measurement(sm2, d2, 0.0, 0.0)
    R = d2.site("sen_1").xmat.reshape(3, 3)
    ang = np.arctan2(R[1, 0], R[0, 0]) - np.pi           # the site's x axis points along mx (180 deg)
    assert np.angle(np.exp(1j * (y[6] - ang))) == pytest.approx(0.0, abs=1e-12)


def test_design_condition_fails_with_devices_on_one_array():
    s = scenario.load("two-arrays-closed", ['actuators.positions=["px:0.5", "px:1.0"]',
                                           'sensors.positions=["px:0.25", "px:0.5", "px:0.75", "px:1.0"]'])
    ch = truth_chain(s)
    man = maneuvers.from_scenario(s)
    ctx = PlantContext(scenario=s, maneuver=man, dt=ch.timestep, layout=MeasurementLayout(4),
                       inputs=InputLayout(2), I_C=s.inertia_cm)
    with pytest.raises(DesignConditionError) as e:
        make_controller(s, ctx)
    assert e.value.condition == "52" and "\n" not in str(e.value)


def test_lqg_and_none_on_a_vehicle():
    # sensors on the first appendage (the compiled callbacks), actuators on both
    s = scenario.load("asymmetric-closed", ["controller.kind=lqg", "maneuver.post_s=1.0",
                                            'sensors.positions=["px:0.25", "px:0.5", "px:0.75", "px:1.0"]'])
    man, lin, mj = fly(s, controller=True)
    assert np.isfinite(lin.tip).all() and np.isfinite(mj.tip).all()
    assert mj.meta["compiled_callback"]
    assert nrmse(mj.tip, lin.tip) < 0.05                   # both plants, one LQG (measured below)
    s = scenario.load("asymmetric-closed", ["controller.kind=none", "maneuver.post_s=1.0"])
    _, lin_n, mj_n = fly(s, controller=True)
    _, lin_o, _ = fly(scenario.load("asymmetric", ["maneuver.post_s=1.0"]))
    assert np.allclose(lin_n.tip, lin_o.tip, rtol=0, atol=1e-12 * np.abs(lin_o.tip).max())


def test_vehicle_refusals_are_one_line():
    s = scenario.load("two-arrays")
    with pytest.raises(ScenarioError, match="plant = 'fe': the Exudyn plant flies the one-beam"):
        FEBeam(s)
    with pytest.raises(ScenarioError, match="mujoco.integrator = 'discrete': a vehicle chain"):
        truth_chain(scenario.load("two-arrays", ["mujoco.integrator=discrete"]))
