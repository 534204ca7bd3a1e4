"""The paper's disturbance accommodation (Sec. VI, K_D of eq. 60) on vehicles (issue 19).

The bug these tests pin: the vehicle design took the L_y slope stations of eq. (44) on the
first appendage only.  On two-arrays the 7 modes' slopes on px alone span them only to 2e-10
(cond W = 8.8e17), so J_D of eq. (53) was blind to the other array: the K_D it gave held px's
tip by bending mx's, |K_D| = 418, and the frozen-time closed loop had a pole at Re = +3.46 1/s
(asymmetric: +175 1/s), while F_0 of condition (52) stayed stable; the linear flight diverged
at 0.86 s.  Now each y/L of ``compensator.Ly_positions`` is a station on every appendage.

Truths used: the frozen-time closed loop assembled here in plant coordinates [z_e; eta_hat]
from the vehicle's quasimodal model and eq. (31) (not the design's error coordinates, eqs.
41/45); its steady state under the true, full disturbance -Omega0' Psi_bar_e; the mirror
symmetry of two-arrays (symmetric devices: both arrays must respond alike); the linear plant's
flight (a second method: the sampled, compiled loop with the rigid body).
"""

import dataclasses

import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.control.compensator import design
from mjslew.controllers import PlantContext, make as make_controller
from mjslew.controllers.paper import vehicle_design_inputs
from mjslew.errors import ScenarioError
from mjslew.plants import LinearModel, truth_chain
from mjslew.plants.common import time_grid
from mjslew.plants.layout import InputLayout, MeasurementLayout


def _design(name, sets=()):
    s = scenario.load(name, list(sets))
    s1, qm = vehicle_design_inputs(s)
    return s, qm, design(s1, qm=qm)


def frozen_loop(qm, d, accommodation=True):
    """The loop at Omega0 = 0 with the algebraic gains, state [z_e (mode order); eta_hat]:
    z_e' = A z_e + B u,  eta' = A_EE eta + B_E u + K_E (C_E eta - C z_e),
    u = K_C eta_C + K_D eta_f (eqs. 5, 31, 40), from the plant's own matrices."""
    m = d.model
    n_C, n_O, n_E, n_M = m.n_C, m.n_O, m.n_E, 2 * qm.N
    K_D = d.K_D if accommodation else np.zeros_like(d.K_D)
    U = np.zeros((m.p, n_E))                      # u = U eta
    U[:, :n_C] = d.K_C_bar
    U[:, n_C + n_O:] = K_D
    A = np.zeros((n_M + n_E, n_M + n_E))
    A[:n_M, :n_M] = qm.A0
    A[:n_M, n_M:] = qm.B @ U
    A[n_M:, :n_M] = -d.K_E_bar @ qm.C
    A[n_M:, n_M:] = m.A_EE(0.0) + d.K_E_bar @ m.C_E + m.B_E @ U
    return A


def steady_tips(qm, d, accommodation=True):
    """Tip deflection [m] of every appendage in the steady state of the frozen loop under the
    true first-half-interval load -Omega0' Psi_bar_e on all modeled modes (eq. 3c)."""
    A = frozen_loop(qm, d, accommodation)
    b = np.zeros(len(A))
    b[qm.N:2 * qm.N] = -d.intervals[0].Omega0_dot * qm.Psi_e
    x = -np.linalg.solve(A, b)
    return qm.tips_w @ x[:qm.N]


@pytest.mark.parametrize("name,modes", [("two-arrays-closed", "[1, 2]"), ("two-arrays-closed", "[2, 4]"),
                                        ("asymmetric-closed", "[1, 2]"), ("asymmetric-closed", "[1, 3]")])
def test_accommodated_loop_is_stable_on_vehicles(name, modes):
    s, qm, d = _design(name, [f"compensator.disturbance_modes={modes}"])
    # measured max Re: -1.31 / -1.66 (two-arrays [1,2] / [2,4]), -2.11 / -2.33 (asymmetric);
    # with the stations on px only +3.46 / +175.  0.5 1/s keeps a margin to the unstable side
    # that any factor or sign slip in K_D or in the loop crosses
    ev = np.linalg.eigvals(frozen_loop(qm, d))
    assert ev.real.max() < -0.5
    # the loop built here is the design's eq. (41) in other coordinates: the same spectrum
    # (to 1e-8 of the largest |eigenvalue|, round-off of two 37 x 37 eigen-solutions)
    ev_d = np.linalg.eigvals(d.A_tilde_0)
    assert np.sort_complex(ev) == pytest.approx(np.sort_complex(ev_d), abs=1e-8 * np.abs(ev).max())


def test_accommodation_reduces_both_arrays_alike():
    s, qm, d = _design("two-arrays-closed")
    off = steady_tips(qm, d, accommodation=False)
    on = steady_tips(qm, d)
    # mirror symmetry: symmetric arrays and devices respond alike (round-off: 1e-9 of the tip)
    assert off[0] == pytest.approx(off[1], rel=1e-9)
    assert on[0] == pytest.approx(on[1], rel=1e-9, abs=1e-9 * abs(off[0]))
    # measured 50.9 mm without K_D, 0.14 mm with it (px-only stations: 0.06 mm on px, 898 mm on
    # mx): accommodation must cut both tips by at least 20x
    assert np.all(np.abs(on) < np.abs(off) / 20)


def test_asymmetric_accommodation_reduces_every_tip():
    s, qm, d = _design("asymmetric-closed")
    off, on = steady_tips(qm, d, accommodation=False), steady_tips(qm, d)
    # measured 17.7 / 10.2 mm -> 0.08 / 0.08 mm (px-only stations: 0.4 mm on px, 3.96 m on mx)
    assert np.all(np.abs(on) < np.abs(off) / 20)


def test_stations_on_every_appendage_at_their_own_length():
    s, qm, d = _design("asymmetric-closed")
    ms = qm.modes._ms
    L = [a.length for a in s.vehicle.appendages]
    assert L[0] != L[1]                                    # unequal appendages: y L_a, not y L_1
    y = np.array(s.compensator.Ly_positions)
    S = np.vstack([ms.slope(0, y * L[0]), ms.slope(1, y * L[1])])
    Ly = np.block([[S, 0 * S], [0 * S, S]])[:, d.model.part.perm]
    # the same slopes, up to the ulp of y L_a = (y L_1 / L_1) L_a
    assert np.allclose(d.model.L_y, Ly, rtol=0, atol=1e-13 * np.abs(Ly).max())
    # one appendage: the first appendage's slopes at s itself, bit for bit
    s1, q1 = vehicle_design_inputs(scenario.load("tip-payload-closed"))
    sp = np.array(s1.compensator.Ly_positions) * s1.beam.length
    assert np.array_equal(q1.modes.slope(sp), q1.modes._ms.slope(0, sp))


class _FirstOnly:
    """The old stations: the first appendage's slopes only."""

    def __init__(self, ms):
        self._ms = ms

    def slope(self, s):
        return self._ms.slope(0, s)

    def __getattr__(self, name):
        return getattr(self._ms, name)


def test_singular_W_is_refused_in_one_line():
    s = scenario.load("two-arrays-closed")
    s1, qm = vehicle_design_inputs(s)
    qm_old = dataclasses.replace(qm, modes=_FirstOnly(qm.modes._ms))
    # stations on px only: L_y's singular values span 2.2e-10 (cond W = 8.8e17 > 1e14)
    with pytest.raises(ScenarioError, match=r"compensator.Ly_positions = .*W = L_y\^T L_y singular, cond = ") as e:
        design(s1, qm=qm_old)
    assert "\n" not in str(e.value)


def _fly_linear(s):
    ch = truth_chain(s)
    man = maneuvers.from_scenario(s)
    grid = time_grid(man.tf + s.maneuver.post_s, ch.timestep)
    ctx = PlantContext(scenario=s, maneuver=man, dt=grid.dt, layout=MeasurementLayout(len(s.sensors.positions)),
                       inputs=InputLayout(len(s.actuators.positions)), I_C=s.inertia_cm)
    tr, _ = LinearModel(s, ch).fly(man, grid, controller=make_controller(s, ctx), compiled=True)
    i_f = int(np.searchsorted(tr.t, man.tf))
    return {k: np.asarray(v) for k, v in tr.meta["tips_m"].items()}, i_f


def test_two_arrays_flies_with_accommodation_on_the_linear_plant():
    post = ["maneuver.post_s=1.0"]
    on, i_f = _fly_linear(scenario.load("two-arrays-closed", post + ["controller.accommodation=true"]))
    off, _ = _fly_linear(scenario.load("two-arrays-closed", post + ["controller.accommodation=false"]))
    for k in ("px", "mx"):
        assert np.isfinite(on[k]).all()
        # measured peak 34 mm (88 mm without), at t_f 3.7 mm (52.0 mm without); before the fix
        # the flight diverged (|tip| > 6 m at 0.86 s)
        assert np.abs(on[k]).max() < 0.5 * np.abs(off[k]).max()
        assert abs(on[k][i_f]) < 0.2 * abs(off[k][i_f])
    # mirror symmetry on the flight (the linear plant's round-off: 1e-9 of the peak)
    assert np.abs(on["px"] - on["mx"]).max() < 1e-9 * np.abs(on["px"]).max()
