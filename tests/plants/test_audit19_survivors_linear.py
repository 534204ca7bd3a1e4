"""Issue-19 audit survivors in the linear plant's non-collinear terms (:mod:`mjslew.plants.linear`).

Truth: a second integration of the vehicle's elastic equations as
:meth:`mjslew.model.vehicle.VehicleQuasimodal.A_full` states them (docs/vehicle.md),

    v'' = [-Lambda_e - W' (G_ee + K_E,ee) + W^2 K_22] v + [-D_e - 2 W G_ee] v' - W' Psi_e + W^2 Psi_c_e,

by scipy's DOP853 at rtol 1e-10 piecewise between the switch times, against the plant's own
RK4 loop (open loop: the elastic rows see no rigid perturbation state).
"""
import numpy as np

from mjslew import maneuvers, scenario
from mjslew.run import run


def _dop853_tips(qm, man, t_eval):
    from scipy.integrate import solve_ivp
    N = qm.N
    def f(t, z):
        W, dW = float(man.rate(t)), float(man.accel(t))
        return qm.A_full(W, dW) @ z + np.concatenate([np.zeros(N), -dW * qm.Psi_e + W * W * qm.Psi_c_e])
    edges = sorted(set([0.0] + [float(x) for x in man.switch_times] + [float(t_eval[-1])]))
    z, out = np.zeros(2 * N), []
    for a, b in zip(edges[:-1], edges[1:]):
        te = t_eval[(t_eval >= a - 1e-12) & (t_eval < b - 1e-12)]
        sol = solve_ivp(f, (a, b), z, t_eval=np.append(te, b), rtol=1e-10, atol=1e-14, method="DOP853")
        out.append(sol.y[:, :-1].T)
        z = sol.y[:, -1]
    Z = np.vstack(out + [z[None]])[: len(t_eval)]
    return Z[:, :N] @ qm.tips_w.T


def test_linear_plant_flies_the_rotating_frame_terms_of_a_non_collinear_vehicle():
    s = scenario.load("two-arrays", ["appendages.mx.angle_deg=120.0", "maneuver.c=0.4", "maneuver.post_s=1.0"])
    res = run(s, ("linear",))
    tr = res.trajectories["linear"]
    from mjslew.plants import vehicle_quasimodal
    qm = vehicle_quasimodal(s)
    assert not qm.collinear and np.max(np.abs(qm.G_ee)) > 1e-3
    want = _dop853_tips(qm, maneuvers.from_scenario(s), np.asarray(tr.t))
    for i, a in enumerate(("px", "mx")):
        got = np.asarray(tr.meta["tips_m"][a])
        err = np.sqrt(np.mean((got - want[:, i]) ** 2)) / np.sqrt(np.mean(want[:, i] ** 2))
        # RK4 at the run's step against DOP853 at 1e-10: measured 4.3e-10 (both tips); 1e-7 bar.
        # The Coriolis term is small here (halving 2 W G_ee moves the tips by 8.8e-5 of their rms),
        # so only a tight bar sees it; sign errors in K_E or Psi_c move them by far more
        assert err < 1e-7, (a, err)
