"""The compiled linear plant (mjslew.plants.linear_kernels) against the NumPy reference path,
against an independent integration of eqs. (3a)-(3c), and its convergence order across switches."""
import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from mjslew import maneuvers, scenario
from mjslew.control.runtime import Runtime
from mjslew.errors import SimulationError
from mjslew.model import quasimodal
from mjslew.plants import linear as lin
from mjslew.plants.common import TimeGrid, time_grid

DT = 0.00104                   # the scenarios' MuJoCo timestep [s]

# Compiled vs NumPy: the same RK4 stages and pieces, summed in another order (dense BLAS
# mat-vec vs the block form), so per step they differ by ~1e-16 of the state; over ~1e4 steps of
# a lightly damped (open loop) or stable (closed loop) system that stays below ~1e-13 (measured
# 3e-16 open loop, 1.4e-15 closed loop).  1e-10 of each signal's scale leaves room for other
# CPUs and BLAS builds and is still 1e5 below any change of the physics.
PATH_RTOL = 1e-10


def _setup(name, *extra):
    s = scenario.load(name, list(extra))
    man = maneuvers.from_scenario(s)
    return s, man, quasimodal.from_scenario(s)


def _close(a, b, rtol, what):
    scale = np.abs(b).max()
    assert scale > 0, what
    err = np.abs(a - b).max()
    assert err <= rtol * scale, f"{what}: {err:.3g} > {rtol:g} x {scale:.3g}"


class _Progress:
    def __init__(self):
        self.t = []

    def update(self, t):
        self.t.append(t)


@pytest.mark.parametrize("kind", ["bang-bang", "zvd"])
def test_open_loop_compiled_equals_numpy(kind):
    s, man, qm = _setup("paper-fig2", f'maneuver.kind="{kind}"')
    g = time_grid(man.tf + s.maneuver.post_s, DT)
    plant = lin.LinearPlant(qm, man)
    # every switch of the maneuver is a breakpoint (ZVD: 9 of them), none on the grid
    assert plant.table is not None and len(plant.table[0]) == len(set(man.switch_times))
    pr = _Progress()
    a = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, progress=pr)
    b = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, compiled=False)
    assert a.meta["compiled"] and not b.meta["compiled"]
    for f in ("tip", "tip_angle", "v_hub", "hub", "controls"):
        _close(getattr(a, f), getattr(b, f), PATH_RTOL, f)
    assert pr.t[-1] == pytest.approx(g.t[-1])          # progress reaches the end of the run


FLAGS_OFF = dict(accommodation=False, rigid=False, hold_compensation=False, disturbance_reset=False)


@pytest.mark.parametrize("flags", [{}, FLAGS_OFF])
def test_closed_loop_compiled_equals_python(fig6_design, flags):
    # the paper-fig6 compensator: fastcb.step_y called inside the numba loop vs Runtime.step
    # from the NumPy loop; the same state sequence, so also the same observer estimates
    s, man, qm = _setup("paper-fig6")
    g = time_grid(man.tf + s.maneuver.post_s, DT)
    plant = lin.LinearPlant(qm, man)
    a = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset,
                     controller=Runtime(fig6_design, dt=g.dt, **flags))
    rt = Runtime(fig6_design, dt=g.dt, **flags)
    b = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, controller=rt, compiled=False)
    assert a.meta["compiled"] and not b.meta["compiled"]
    for f in ("tip", "v_hub", "controls", "sensors", "tip_est", "f_est"):
        _close(getattr(a, f), getattr(b, f), PATH_RTOL, f)
    # the loop really closed: the beam torques act (peak measured 179 N m)
    assert np.abs(a.controls[:, 3:]).max() > 10.0


@njit(cache=True)
def _pd_step(t, y, u, P):
    # u[T3] = -kp dtheta - kd dtheta', u[T2] = -kd2 dy'  (touches the translational channel too)
    u[2] = -P[0] * y[2] - P[1] * y[5]
    u[1] = -P[2] * y[4]


class _PD:
    """A controller with a compiled form (the generic path of mjslew.plants.kernels)."""
    compiled_step = staticmethod(_pd_step)

    def __init__(self, kp=50.0, kd=500.0, kd2=5.0):
        self.P = np.array([kp, kd, kd2])

    def reset(self):
        pass

    def step(self, t, y):
        u = np.zeros(3)
        u[2] = -self.P[0] * y[2] - self.P[1] * y[5]
        u[1] = -self.P[2] * y[4]
        return u

    def compiled_params(self):
        return self.P.copy()


def test_generic_compiled_controller_equals_python():
    s, man, qm = _setup("paper-fig2", "maneuver.post_s=1.0")
    g = time_grid(man.tf + s.maneuver.post_s, DT)
    plant = lin.LinearPlant(qm, man)
    a = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, controller=_PD())
    b = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, controller=_PD(), compiled=False)
    assert a.meta["compiled"] and not b.meta["compiled"]
    for f in ("tip", "v_hub", "controls"):
        _close(getattr(a, f), getattr(b, f), PATH_RTOL, f)
    assert np.abs(a.controls[:, 1]).max() > 0                # the T2 channel was driven


class _Smooth:
    """A cycloidal rest-to-rest slew: Omega0' = a sin(2 pi t / T), not piecewise constant."""
    kind = "test-cycloid"
    theta_f, t0, T = 1.0, 0.0, 4.0
    tf = duration = T
    switch_times = (0.0, 4.0)

    def accel(self, t):
        t = np.asarray(t, dtype=float)
        a = 2 * np.pi * self.theta_f / self.T ** 2
        return np.where((t >= 0) & (t < self.T), a * np.sin(2 * np.pi * t / self.T), 0.0)

    def rate(self, t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.T)
        return self.theta_f / self.T * (1 - np.cos(2 * np.pi * t / self.T))

    def angle(self, t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.T)
        return self.theta_f * (t / self.T - np.sin(2 * np.pi * t / self.T) / (2 * np.pi))

    def scalars(self, t):
        return float(self.rate(t)), float(self.accel(t))


class _OverridesStep(Runtime):
    def step(self, t, y):
        return super().step(t, y)


def test_no_compiled_form_falls_back_to_the_reference_and_says_why(fig6_design):
    s, man, qm = _setup("paper-fig6", "maneuver.post_s=0.05")
    kw = dict(scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
    smooth = lin.LinearPlant(qm, _Smooth())
    assert smooth.table is None and "not constant between its switch times" in smooth.compiled_reason
    tr = lin.simulate(smooth, time_grid(4.2, DT), **kw)
    assert not tr.meta["compiled"] and "test-cycloid" in tr.meta["compiled_fallback"]
    plant = lin.LinearPlant(qm, man)
    tr = lin.simulate(plant, TimeGrid(dt=DT, n_steps=50, decim=5), controller=_OverridesStep(fig6_design, dt=DT), **kw)
    assert not tr.meta["compiled"] and "overrides Runtime.step" in tr.meta["compiled_fallback"]


@pytest.mark.parametrize("kind", ["bang-bang", "zvd", "ei"])
def test_acceleration_table_reproduces_the_maneuver(kind):
    # the table's piecewise-linear Omega0 and piecewise-constant Omega0' against the maneuver's
    # own closed forms at random times (including outside the slew); both are exact, so the
    # tolerance is the round-off of the cumulative formulas (1e-12 of the peak rate)
    s, man, qm = _setup("paper-fig2", f'maneuver.kind="{kind}"')
    (tb, Wb, acc), why = lin.accel_table(man)
    assert why is None
    t = np.random.default_rng(1).uniform(-1.0, man.tf + 1.0, 2000)
    j = np.searchsorted(tb, t, side="right")
    ta = np.where(j == 0, tb[0], tb[np.maximum(j - 1, 0)])
    Wa = np.where(j == 0, Wb[0], Wb[np.maximum(j - 1, 0)])
    W = Wa + acc[j] * (t - ta)
    peak = np.abs(man.rate(np.linspace(0, man.tf, 2001))).max()
    assert np.abs(W - man.rate(t)).max() < 1e-12 * peak
    assert np.abs(acc[j] - man.accel(t)).max() < 1e-12 * man.c


def _paper_rhs(qm, man, u):
    """dx/dt of eqs. (3a)-(3c), written from the equations with the quasimodal matrices
    (dense Lambda_e, D_e), sharing nothing with mjslew.plants.linear*; u = [T1, T2, T3, T_e] held."""
    N = qm.N
    J = np.array([[0.0, -1.0], [1.0, 0.0]])                  # the paper's P
    T1, T2, T3, Te = u[0], u[1], u[2], u[3:]
    Tr = T3 + Te.sum()

    def rhs(t, x):
        W, Wd = man.scalars(t)
        vt, vtd, v3d = x[0:2], x[2:4], x[5]
        v, vd = x[6:6 + N], x[6 + N:]
        vtdd = -2 * W * J @ vtd - (Wd * J - W * W * np.eye(2)) @ vt + qm.e1 * np.array([T1, T2])   # (3a)
        v3dd = qm.e2 * Tr                                                                          # (3b)
        vdd = (-qm.D_e @ vd - (qm.Lambda_e - W * W * qm.K22) @ v + qm.E_e_star @ Te + T2 * qm.E2
               + Tr * qm.E3 - Wd * qm.Psi_e)                                                       # (3c)
        return np.concatenate([vtd, vtdd, [v3d, v3dd], vd, vdd])
    return rhs


# RK4 at 0.26 ms on paper-fig6 (omega_max dt = 0.055) against DOP853 at rtol 1e-12: the RK4
# phase error of the fastest mode dominates, measured 9e-10 of the v_e scale (5e-13 on v_t,
# 7e-13 on v3) on both paths; 1e-7 leaves room for other CPUs, while a sign flip of the
# Coriolis term 2 Omega0 P v_t' changes v_t by 0.8 of its scale over these 3.4 s.
INDEPENDENT_RTOL = 1e-7


@pytest.mark.parametrize("compiled", [True, False])
def test_rk4_step_against_an_independent_integration_of_eqs_3(compiled):
    # from a random state (the rigid translation moving, so the Coriolis and Omega0' P terms
    # of (3a) act) with random held inputs, across the switch t_1 and into the coast after t_f
    s, man, qm = _setup("paper-fig6")
    plant = lin.LinearPlant(qm, man)
    rng = np.random.default_rng(7)
    x0 = rng.normal(size=plant.n) * np.r_[np.full(6, 0.1), np.full(2 * qm.N, 1e-3)]
    u = rng.normal(size=3 + plant.p) * np.r_[1.0, 1.0, 5.0, np.ones(plant.p)]
    t0, dt, n = man.tf - 3.0, DT / 4, 13000                    # t_1 - 0.5 s to t_f + 0.38 s
    t_end = t0 + n * dt
    x = plant.propagate(t0, x0, u, dt, n, compiled=compiled)
    rhs = _paper_rhs(qm, man, u)
    edges = [t0] + [w for w in man.switch_times if t0 < w < t_end] + [t_end]
    assert len(edges) == 4                                   # t_1 and t_f inside
    X = x0.copy()
    for a, b in zip(edges[:-1], edges[1:]):
        X = solve_ivp(rhs, (a, b), X, method="DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
    for blk, sl in (("v_t", slice(0, 4)), ("v3", slice(4, 6)), ("v_e", slice(6, plant.n))):
        _close(x[sl], X[sl], INDEPENDENT_RTOL, blk)


@pytest.mark.parametrize("kind, T", [("bang-bang", 5.4), ("zvd", 8.6)])
def test_compiled_rk4_is_fourth_order_across_every_switch(kind, T):
    # every switch lies strictly inside a step at every dt below, so an unsplit step would
    # drop the method to first order there (measured 0.5x and 3.9x per halving without the
    # split); split, the tip error falls 2^4 = 16x per halving (measured 14.7-15.5x).
    # 3 modes: omega_max dt <= 0.13 at the coarsest dt, inside RK4's asymptotic range
    s, man, qm = _setup("paper-fig2", f'maneuver.kind="{kind}"', "model.n_modes=3",
                        "compensator.n_modeled=3", "compensator.n_controlled=3")
    plant = lin.LinearPlant(qm, man)
    ns = (1350, 2700, 5400, 43200)
    sw = np.array([w for w in man.switch_times if 0 < w < T])
    for n in ns:
        frac = (sw / (T / n)) % 1.0
        assert np.all((frac > 0.02) & (frac < 0.98)), (n, frac)     # off-grid by >= 2 % of dt
    tips = []
    for n in ns:                                                   # reference: the finest dt
        g = TimeGrid(dt=T / n, n_steps=n, decim=n)
        tr = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset)
        assert tr.meta["compiled"]
        tips.append(tr.tip[-1])
    e = np.abs(np.array(tips[:3]) - tips[3])
    ratios = e[:-1] / e[1:]
    assert np.all((ratios > 12) & (ratios < 20)), ratios


def test_reference_rk4_is_fourth_order_on_a_smooth_slew():
    # Omega0' varies inside every step (a cycloid): RK4 samples it at each stage, so the tip
    # error falls 2^4 = 16x per halving (measured 16.2x, 16.4x at dt = 8.3, 4.2 ms); holding
    # it at the step's midpoint, as this path once did, makes it 4.0x (second order).  Below
    # dt ~ 1 ms the error reaches a ~2e-11 m floor, so the halvings stop at 2.1 ms.
    s, _, qm = _setup("paper-fig2", "model.n_modes=3", "compensator.n_modeled=3", "compensator.n_controlled=3")
    plant = lin.LinearPlant(qm, _Smooth())
    assert plant.table is None                                      # the NumPy reference path
    T = 5.0
    tips = []
    for n in (600, 1200, 2400, 38400):                  # the tip at the same 51 times each
        g = TimeGrid(dt=T / n, n_steps=n, decim=n // 50)
        tips.append(lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset).tip)
    e = np.array([np.abs(tp - tips[3]).max() for tp in tips[:3]])   # worst over the slew: no
    ratios = e[:-1] / e[1:]                                         # cancellation at one time
    assert np.all((ratios > 12) & (ratios < 20)), ratios


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
def test_non_finite_state_is_reported_with_its_time(fig6_design):
    # gains x 1e4: the sampled loop diverges; both paths stop at the same sample and name it
    import dataclasses
    s, man, qm = _setup("paper-fig6")
    g = time_grid(1.0, DT)
    bad = dataclasses.replace(fig6_design, schedule=dataclasses.replace(
        fig6_design.schedule, K_C_stack=fig6_design.schedule.K_C_stack * 1e4))
    plant = lin.LinearPlant(qm, man)
    times = []
    for compiled in (True, False):
        with pytest.raises(SimulationError, match="non-finite state") as e:
            lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset,
                         controller=Runtime(bad, dt=DT), compiled=compiled)
        times.append(e.value.t)
    assert times[0] == times[1] and 0 < times[0] < 1.0


def test_stale_cache_guard_checks_both_cache_places(tmp_path, monkeypatch):
    """kernels.drop_stale_cache deletes cached functions older than their cross-file callee,
    in __pycache__ beside the module and in NUMBA_CACHE_DIR (the latter was once skipped,
    and a stale compensator was loaded into the linear loop); newer entries and other
    functions' entries stay."""
    import os
    from numba.core.caching import _CacheLocator
    from mjslew.plants.kernels import drop_stale_cache
    mod = tmp_path / "pkg" / "mod.py"
    mod.parent.mkdir()
    mod.write_text("")
    dep = tmp_path / "dep.py"
    dep.write_text("")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "nbcache"))
    user = tmp_path / "nbcache" / _CacheLocator.get_suitable_cache_subpath(str(mod))
    local = mod.parent / "__pycache__"
    files = {}
    for d in (user, local):
        d.mkdir(parents=True)
        for name, age in (("mod.loop-10.py311.nbi", -100), ("mod.loop-10.py311.1.nbc", -100),
                          ("mod.loop-10.py311.2.nbc", +100), ("mod.other-3.py311.nbi", -100)):
            f = d / name
            f.write_text("")
            t = dep.stat().st_mtime + age               # older / newer than the callee's file
            os.utime(f, (t, t))
            files[f] = age > 0 or not name.startswith("mod.loop-")
    drop_stale_cache(str(mod), "mod.loop-", [str(dep)])
    assert {f: f.exists() for f in files} == files
