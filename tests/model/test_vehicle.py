"""Vehicle (hub + appendages) model against closed forms, beam.py's solvers and a second method."""
import dataclasses
import math

import numpy as np
import pytest

from mjslew.errors import ScenarioError
from mjslew.model import beam, massprops
from mjslew.model import vehicle as V


def _two_arrays(tip_mass=0.6, tip_inertia=0.01):
    """The issue's example: two unequal, stepped/uniform appendages with tip bodies."""
    return V.Vehicle.from_dict(
        {"radius": 0.5, "mass": 50.0, "inertia": 6.0},
        [{"name": "px", "angle_deg": 0.0, "zeta": 0.01, "tip_mass": tip_mass, "tip_inertia": tip_inertia,
          "segments": [{"length": 1.0, "rho": 1.2, "EI": 150.0}, {"length": 1.5, "rho": 0.8, "EI": 90.0}]},
         {"name": "mx", "angle_deg": 180.0, "length": 2.0, "rho": 1.0, "EI": 120.0, "tip_mass": 0.3}])


@pytest.fixture(scope="module")
def paper():
    """The paper's [hub] and [beam] tables read straight from its TOML (independent of scenario.py)."""
    import tomllib
    from importlib import resources
    from types import SimpleNamespace as NS
    d = tomllib.loads(resources.files("mjslew.scenarios").joinpath("paper.toml").read_text())
    return NS(hub=NS(**d["hub"]), beam=NS(**d["beam"]))


def _paper_vehicle(paper):
    return V.Vehicle.from_scenario_beam(paper)


def _hubbeam(paper):
    return beam.HubBeam(r=paper.hub.radius, m_h=paper.hub.mass, I_h=paper.hub.inertia,
                        L=paper.beam.length, rho=paper.beam.rho, EI=paper.beam.EI)


# ---------------------------------------------------------------- item 1: description
def test_from_dict_reads_segments_uniform_and_defaults():
    v = _two_arrays()
    px, mx = v.appendages
    assert px.length == 2.5 and len(px.segments) == 2 and px.segments[1].EI == 90.0
    assert mx.segments == (V.Segment(2.0, 1.0, 120.0),)
    assert mx.radius == 0.5 and mx.zeta == 0.01 and mx.tip_inertia == 0.0   # defaults
    assert np.array_equal(mx.direction, [-1.0, 0.0]) and np.array_equal(mx.normal, [0.0, -1.0])
    assert v.index("mx") == 1
    with pytest.raises(ScenarioError, match="appendage 'zz': no such appendage"):
        v.index("zz")


@pytest.mark.parametrize("hub, apps, message", [
    ({"radius": 0.5, "mass": -1.0, "inertia": 1.0}, None, r"^hub\.mass = -1\.0: must be a finite number > 0$"),
    ({"radius": 0.5, "mass": 1.0, "inertia": 9.0}, None, r"^hub\.inertia = 9\.0: unsatisfiable"),
    ({"radius": 0.5, "mass": 1.0}, None, r"^hub\.inertia: missing"),
    (None, [], r"^appendages = \[\]: must be a non-empty array"),
    (None, [{"angle_deg": 0, "length": 1, "rho": 1, "EI": 1}], r"^appendages\[1\]\.name = None"),
    (None, [{"name": "a:b", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1}], r"^appendages\[1\]\.name = 'a:b'"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1}] * 2, r"^appendages\[2\]\.name = 'a': repeated"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1, "tipmass": 1}], r"^appendages\.a\.tipmass: unknown key"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1}], r"^appendages\.a\.EI: missing"),
    (None, [{"name": "a", "length": 1, "rho": 1, "EI": 1}], r"^appendages\.a\.angle_deg: missing"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1, "tip_mass": -0.1}], r"^appendages\.a\.tip_mass = -0\.1: must be"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1, "tip_inertia": float("nan")}], r"^appendages\.a\.tip_inertia = nan"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1, "zeta": 1.0}], r"^appendages\.a\.zeta = 1\.0: must lie in \[0, 1\)$"),
    (None, [{"name": "a", "angle_deg": 400, "length": 1, "rho": 1, "EI": 1}], r"^appendages\.a\.angle_deg = 400\.0"),
    (None, [{"name": "a", "angle_deg": 0, "radius": -1, "length": 1, "rho": 1, "EI": 1}], r"^appendages\.a\.radius = -1\.0"),
    (None, [{"name": "a", "angle_deg": 0, "length": "1", "rho": 1, "EI": 1}], r"^appendages\.a\.length = '1': must be a number$"),
    (None, [{"name": "a", "angle_deg": True, "length": 1, "rho": 1, "EI": 1}], r"^appendages\.a\.angle_deg = True: must be a number$"),
    (None, [{"name": "a", "angle_deg": 0, "length": 1, "segments": [{"length": 1, "rho": 1, "EI": 1}]}], r"^appendages\.a\.length: give either segments"),
    (None, [{"name": "a", "angle_deg": 0, "segments": []}], r"^appendages\.a\.segments = \[\]: must be a non-empty"),
    (None, [{"name": "a", "angle_deg": 0, "segments": [{"length": 1, "rho": 1, "EI": 1}, {"length": 1, "rho": 1, "EI": 0}]}],
     r"^appendages\.a\.segments\[2\]\.EI = 0\.0: must be a finite number > 0$"),
    (None, [{"name": "a", "angle_deg": 0, "segments": [{"length": 1, "rho": 1}]}], r"^appendages\.a\.segments\[1\]\.EI: missing"),
    (None, [{"name": "a", "angle_deg": 0, "segments": [3]}], r"^appendages\.a\.segments\[1\] = 3: must be a table"),
])
def test_bad_input_is_one_line_naming_the_key(hub, apps, message):
    hub = hub or {"radius": 0.5, "mass": 50.0, "inertia": 6.0}
    apps = [{"name": "a", "angle_deg": 0, "length": 1, "rho": 1, "EI": 1}] if apps is None else apps
    with pytest.raises(ScenarioError, match=message) as e:
        V.Vehicle.from_dict(hub, apps)
    assert "\n" not in str(e.value)


def test_from_beam_is_the_paper_beam(paper):
    v = _paper_vehicle(paper)
    (a,) = v.appendages
    assert (a.angle_deg, a.radius, a.length, a.tip_mass) == (0.0, paper.hub.radius, paper.beam.length, 0.0)
    assert a.zeta == paper.beam.zeta


def test_mass_properties_equal_massprops_for_one_beam(paper):
    # Two formulas for the same integrals: equal to round-off (1e-13 relative).
    v = _paper_vehicle(paper)
    M, d, I_C = massprops.mass_properties(paper.hub.radius, paper.hub.mass, paper.hub.inertia,
                                          paper.beam.length, paper.beam.rho)
    mp = V.mass_properties(v)
    assert mp.M == pytest.approx(M, rel=1e-13) and mp.c[1] == 0.0
    assert mp.c[0] == pytest.approx(d, rel=1e-13) and mp.I_C == pytest.approx(I_C, rel=1e-13)


def test_mass_properties_of_two_arrays_by_quadrature():
    # Independent: brute-force midpoint quadrature of the line masses plus the tip bodies.
    v = _two_arrays()
    M, S, I_O = v.hub.mass, np.zeros(2), v.hub.inertia
    for a in v.appendages:
        for g, s0 in zip(a.segments, a.breaks):
            n = 20000
            x = a.radius + s0 + (np.arange(n) + 0.5) * g.length / n
            dm = g.rho * g.length / n
            M += dm * n
            S += dm * x.sum() * a.direction
            I_O += dm * np.sum(x**2)
        tip = a.radius + a.length
        M += a.tip_mass
        S += a.tip_mass * tip * a.direction
        I_O += a.tip_mass * tip**2 + a.tip_inertia
    mp = V.mass_properties(v)
    c = S / M
    # midpoint rule error ~ (l/n)^2 / 24 relative: 1e-9 is far above it, far below any physics slip
    assert mp.M == pytest.approx(M, rel=1e-12)
    assert np.allclose(mp.c, c, rtol=1e-9, atol=1e-12)
    assert mp.I_C == pytest.approx(I_O - M * c @ c, rel=1e-9)
    assert mp.c[0] > 0      # px is heavier and longer: the mass centre leans toward it


# ---------------------------------------------------------------- item 2: continuum model
BIG = 1e12      # a hub this heavy is a clamp to 1e-12 relative in frequency (m_beam / m_hub)


def _clamped(app_kwargs, segments):
    """One appendage on an immovable hub of zero radius: a clamped-free beam."""
    return V.Vehicle(V.HubBody(0.0, BIG, BIG), (V.Appendage("a", 0.0, 0.0, tuple(segments), **app_kwargs),))


def _roots(f, n, hi=40.0):
    import scipy.optimize
    grid = np.linspace(0.05, hi, 40000)
    vals = np.array([f(x) for x in grid])
    out = [scipy.optimize.brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
           for i in range(len(grid) - 1) if np.sign(vals[i]) != np.sign(vals[i + 1])]
    return np.array(out[:n])


def test_exact_solver_equals_beam_exact_solver_on_the_paper_beam(paper):
    # Two exact methods (Wittrick-Williams count vs beam.py's 6x6 determinant): 1e-12 is
    # round-off of two root finders, 1e-9 the brief's bar.
    ours = V.exact_frequencies(_paper_vehicle(paper), 7)
    theirs = beam.exact_frequencies(_hubbeam(paper), 7)
    assert np.max(np.abs(ours / theirs - 1)) < 1e-12


def test_fe_model_equals_beam_fe_on_the_paper_beam(paper):
    v, hb = _paper_vehicle(paper), _hubbeam(paper)
    ours, theirs = V.modes(v, 7, 40), beam.modes(hb, 7, 40)
    # same element matrices, assembled in another order: round-off relative to the largest entry
    for A, B in ((ours.fe.M, theirs.fe.M), (ours.fe.K, theirs.fe.K)):
        assert np.max(np.abs(A - B)) < 1e-13 * np.max(np.abs(B))
    # beam.py's stiffness-form eigh carries eps * omega_max^2 / omega_1^2 = 1.6e-9 on mode 1
    # (measured against 25-digit arithmetic; ours, in compliance form, 2e-11): 5e-9 covers it
    assert np.max(np.abs(ours.omega / theirs.omega - 1)) < 5e-9
    assert np.max(np.abs(ours.Phi - theirs.Phi)) < 1e-7 * np.max(np.abs(theirs.Phi))
    assert np.max(np.abs(ours.Phi_rigid - theirs.Phi_rigid)) < 1e-13 * np.max(np.abs(theirs.Phi_rigid))


@pytest.mark.parametrize("mt, Jt", [(0.0, 0.0), (0.7, 0.0), (0.7, 0.05)])
def test_clamped_free_with_tip_body_closed_form(mt, Jt):
    # Cantilever with tip mass mu = m_t/(rho L) and tip inertia j = J_t/(rho L^3), lambda = beta L:
    # 1 + cos ch + mu l (cos sh - sin ch) - j l^3 (ch sin + sh cos) + mu j l^4 (1 - cos ch) = 0
    L, rho, EI = 2.0, 1.1, 130.0
    mu, j = mt / (rho * L), Jt / (rho * L**3)
    def f(lam):
        c, s, ch, sh = math.cos(lam), math.sin(lam), math.cosh(lam), math.sinh(lam)
        return 1 + c * ch + mu * lam * (c * sh - s * ch) - j * lam**3 * (ch * s + sh * c) + mu * j * lam**4 * (1 - c * ch)
    truth = _roots(f, 5) ** 2 / L**2 * math.sqrt(EI / rho)
    v = _clamped({"tip_mass": mt, "tip_inertia": Jt}, [V.Segment(L, rho, EI)])
    assert np.max(np.abs(V.exact_frequencies(v, 5) / truth - 1)) < 1e-10     # BIG hub: 1e-12
    # FE, 40 elements: discretisation error <= 1.1e-5 on mode 5 (h^4), far below any modelling slip
    assert np.max(np.abs(V.modes(v, 5, 40).omega / truth - 1)) < 3e-5


def test_equal_segments_equal_a_uniform_beam():
    hub = {"radius": 0.4, "mass": 30.0, "inertia": 2.0}
    uni = V.Vehicle.from_dict(hub, [{"name": "a", "angle_deg": 30.0, "length": 3.0, "rho": 0.9, "EI": 80.0,
                                     "tip_mass": 0.2, "tip_inertia": 0.003}])
    seg = V.Vehicle.from_dict(hub, [{"name": "a", "angle_deg": 30.0, "tip_mass": 0.2, "tip_inertia": 0.003,
                                     "segments": [{"length": 1.0, "rho": 0.9, "EI": 80.0}] * 3}])
    assert np.max(np.abs(V.exact_frequencies(seg, 7) / V.exact_frequencies(uni, 7) - 1)) < 1e-12
    # 30 elements: 10 per segment, the same nodes: the FE models agree to round-off
    a, b = V.modes(uni, 7, 30), V.modes(seg, 7, 30)
    assert np.max(np.abs(a.omega / b.omega - 1)) < 1e-11


def _symmetric(tip=0.4, J=0.02):
    app = {"segments": [{"length": 1.2, "rho": 1.0, "EI": 110.0}, {"length": 0.8, "rho": 0.6, "EI": 60.0}],
           "tip_mass": tip, "tip_inertia": J, "radius": 0.5}
    return V.Vehicle.from_dict({"radius": 0.5, "mass": 20.0, "inertia": 2.0},
                               [dict(app, name="px", angle_deg=0.0), dict(app, name="mx", angle_deg=180.0)])


def test_symmetric_pair_splits_into_two_half_problems():
    # Two equal appendages at 0 and 180 deg (mass centre at the hub centre).  Modes with equal
    # deflections w_px = w_mx (point-symmetric) move the hub in rotation only: each half sees
    # a hub of inertia I_h / 2 whose translation is locked.  Opposite deflections move the hub
    # in y only: each half sees a hub of mass m_h / 2 whose rotation is locked.
    v = _symmetric()
    a = v.appendages[0]
    rot = V.Vehicle(V.HubBody(0.0, BIG, v.hub.inertia / 2), (a,))
    tra = V.Vehicle(V.HubBody(0.0, v.hub.mass / 2, BIG), (a,))
    union = np.sort(np.concatenate([V.exact_frequencies(rot, 6), V.exact_frequencies(tra, 6)]))[:6]
    assert np.max(np.abs(V.exact_frequencies(v, 6) / union - 1)) < 1e-10
    fe = V.modes(v, 6, 40)
    assert np.max(np.abs(fe.omega / union - 1)) < 1e-5                       # FE discretisation
    # the same split for uniform appendages against beam.py's independent exact solver
    u = V.Vehicle.from_dict({"radius": 0.5, "mass": 20.0, "inertia": 2.0},
                            [{"name": n, "angle_deg": ang, "length": 2.0, "rho": 1.0, "EI": 110.0}
                             for n, ang in (("px", 0.0), ("mx", 180.0))])
    half = np.sort(np.concatenate([
        beam.exact_frequencies(beam.HubBeam(0.5, BIG, 1.0, 2.0, 1.0, 110.0), 5),
        beam.exact_frequencies(beam.HubBeam(0.5, 10.0, BIG, 2.0, 1.0, 110.0), 5)]))[:5]
    assert np.max(np.abs(V.exact_frequencies(u, 5) / half - 1)) < 1e-10


def test_four_arms_have_hub_stationary_cantilever_modes():
    # Four equal uniform arms at 90 deg: the pattern (+1, -1, +1, -1) leaves the hub at rest,
    # so every clamped-free frequency (1 + cos cosh = 0) is a mode; the x/y translation
    # families are repeated.  The Wittrick-Williams count finds both (a determinant in the
    # hub dofs has a pole there, not a root).
    L, rho, EI = 1.5, 0.8, 50.0
    v = V.Vehicle.from_dict({"radius": 0.3, "mass": 10.0, "inertia": 0.4},
                            [{"name": f"a{k}", "angle_deg": 90.0 * k, "length": L, "rho": rho, "EI": EI}
                             for k in range(4)])
    w = V.exact_frequencies(v, 12)
    cant = _roots(lambda x: 1 + math.cos(x) * math.cosh(x), 2) ** 2 / L**2 * math.sqrt(EI / rho)
    for c in cant:
        assert np.min(np.abs(w / c - 1)) < 1e-10
    gaps = np.diff(w) / w[1:]
    assert np.sum(gaps < 1e-10) >= 2                     # repeated pairs (x and y translation)
    fe = V.modes(v, 12, 24)
    assert np.max(np.abs(fe.omega / w - 1)) < 1e-4


def test_fe_converges_at_fourth_order_on_a_stepped_vehicle():
    # Hermite cubics: frequency error ~ h^4.  Stepped, tip bodies, mass centre off the hub.
    v = _two_arrays()
    exact = V.exact_frequencies(v, 3)
    e = [np.abs(V.modes(v, 3, n).omega / exact - 1) for n in (4, 8, 16)]
    order = np.log2(e[1] / e[2])
    assert np.all((order > 3.6) & (order < 4.4)), order


def test_modes_orthonormal_momentum_free_and_rigid_modes_exact():
    ms = V.modes(_two_arrays(), 7, 20)
    M, K = ms.fe.M, ms.fe.K
    P = np.hstack([ms.Phi_rigid, ms.Phi])
    assert np.allclose(P.T @ M @ P, np.eye(10), atol=1e-10)
    assert np.allclose(ms.Phi.T @ K @ ms.Phi, np.diag(ms.omega**2), rtol=1e-10, atol=1e-8)
    assert np.allclose(K @ ms.Phi_rigid, 0.0, atol=1e-12)            # rigid: no strain
    # the rotation mode is about the mass centre: its hub-centre motion is theta J (O_h - C)
    mp = ms.mass
    R = ms.Phi_rigid[:, 2] / ms.Phi_rigid[2, 2]
    assert np.allclose(R[:2], [mp.c[1], -mp.c[0]], atol=1e-15)
    # its kinetic energy is I_C (rigid rotation about C)
    assert R @ M @ R == pytest.approx(mp.I_C, rel=1e-12)
    assert (M[0, 0], M[1, 1]) == pytest.approx((mp.M, mp.M), rel=1e-13)
    frac = ms.strain_energy_fractions()
    assert np.allclose(frac.sum(axis=0), 1.0) and np.all(frac >= 0)


# ---------------------------------------------------------------- item 3: quasimodal model
YS = [0.25, 0.5, 0.75, 1.0]


def _asymmetric():
    """Two unequal stepped appendages at 0 and 120 deg with tip bodies: C off both hub axes."""
    return V.Vehicle.from_dict(
        {"radius": 0.5, "mass": 40.0, "inertia": 4.0},
        [{"name": "px", "angle_deg": 0.0, "zeta": 0.02, "tip_mass": 0.6, "tip_inertia": 0.01,
          "segments": [{"length": 1.0, "rho": 1.2, "EI": 150.0}, {"length": 1.5, "rho": 0.8, "EI": 90.0}]},
         {"name": "q2", "angle_deg": 120.0, "radius": 0.45, "zeta": 0.005, "length": 1.6, "rho": 1.0,
          "EI": 120.0, "tip_mass": 0.3}])


def test_quasimodal_reproduces_the_paper_matrices(paper):
    from mjslew.model import quasimodal as Q
    hb, v = _hubbeam(paper), _paper_vehicle(paper)
    L = hb.L
    ms0 = beam.modes(hb, 7, 40)
    q0 = Q.build(ms0, zeta=paper.beam.zeta, act_s=[y * L for y in YS], sen_s=[y * L for y in YS])
    dev = [(0, y * L) for y in YS]
    vm = V.modes(v, 7, 40)
    fields = ["Lambda", "D_bar", "G_bar", "K_bar", "Psi_bar", "E_bar", "C_bar", "E_e_star", "C_e_star",
              "tip_w", "tip_slope", "e1", "e2"]
    # (a) the formulas alone, on beam.py's own modes: round-off (measured <= 6e-16 of the largest entry)
    same = V.build(V.VehicleModes(vm.fe, ms0.omega, ms0.Phi, ms0.Phi_rigid, vm.mass), act=dev, sen=dev)
    # (b) the whole path on our eigen-solution: beam.py's mode 1 carries 1.6e-9 (see above);
    #     measured <= 7e-11 of the largest entry
    own = V.build(vm, act=dev, sen=dev)
    for qm, tol in ((same, 1e-14), (own, 1e-9)):
        for f in fields:
            a, b = np.asarray(getattr(qm, f)), np.asarray(getattr(q0, f))
            assert np.max(np.abs(a - b)) <= tol * np.max(np.abs(b)), f
    assert np.array_equal(own.zeta, np.full(7, paper.beam.zeta))
    # the truncated model is the first N modes
    t = own.truncate(3)
    assert t.N == 3 and np.allclose(t.K22, own.K22[:3, :3], rtol=0, atol=1e-12)


def test_quasimodal_structure_for_an_asymmetric_vehicle():
    v = _asymmetric()
    mp = V.mass_properties(v)
    assert abs(mp.c[0]) > 0.05 and abs(mp.c[1]) > 0.05      # mass centre off both hub axes
    qm = V.quasimodal(v, 7, 24, ((0, 1.25), (1, 1.6)), ((0, 2.5), (1, 0.8)))
    # eq. (2a): the translational block [[0, -1], [1, 0]]; no translation-elastic coupling
    # (elastic modes carry no linear momentum)
    G = qm.G_bar
    assert np.allclose(G[:2, :2], [[0, -1], [1, 0]], atol=1e-12)
    assert np.max(np.abs(G[:2, 2:])) < 1e-12 and np.max(np.abs(G[2:, :2])) < 1e-12
    # Non-collinear appendages: elastic modes move the hub in x and y, and the Coriolis
    # coupling int eps1_i . J eps1_j dm reduces (zero momentum: int u_n n_a dm = -M t) to
    # G_ij = M (X_i Y_j - Y_i X_j), t = (X, Y) the hub translation in each mode.  Not zero here.
    X, Y = qm.modes.Phi[0], qm.modes.Phi[1]
    closed = mp.M * (np.outer(X, Y) - np.outer(Y, X))
    assert np.allclose(qm.G_ee, closed, rtol=1e-10, atol=1e-13)
    assert np.max(np.abs(closed)) > 1e-3
    # collinear appendages (0 and 180 deg): the hub's x motion is rigid, so G_ee = 0 (the paper's case)
    sym = V.quasimodal(_symmetric(), 6, 16)
    assert np.max(np.abs(sym.G_ee)) < 1e-12 and sym.collinear and not qm.collinear
    # K_bar = diag(1, 1, 0) + K_22, no rigid-elastic coupling
    K = qm.K_bar
    assert np.allclose(K[:3, :3], np.diag([1, 1, 0]), atol=1e-10)
    assert np.max(np.abs(K[:3, 3:])) < 1e-9 and np.allclose(K, K.T, atol=1e-12)
    # orthogonality to the rigid rotation about C: Psi_bar_e = -I_C psi, Psi_bar_rigid = 0
    assert np.allclose(qm.Psi_e, -mp.I_C * qm.E3, rtol=1e-9, atol=1e-12)
    assert np.allclose(qm.Psi_bar[:3], 0.0, atol=1e-9)
    # rigid rows of E_bar: unit force at C moves the mass centre by 1/M; unit torque by 1/I_C
    assert np.allclose(qm.E_bar[:3, :3], np.diag([qm.e1, qm.e1, qm.e2]), atol=1e-12)
    assert np.allclose(qm.E_e_star[:, 1], qm.modes.slope(1, [1.6])[0], atol=1e-13)


NGRID = 1501
_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def test_centrifugal_stiffness_is_the_second_variation_of_exact_kinematics():
    # q^T (M - K_c) q is the second-order part of int |rho|^2 dm (the centrifugal potential
    # 1/2 Omega^2 int |rho|^2).  Truth: the exact positions of the inextensible appendages,
    # rho = (X, Y) - c + R(theta) [(r + int cos w') e_a + (int sin w') n_a], and the rigid hub
    # and tip bodies, integrated on a fine grid; second central difference in the amplitude.
    v = _asymmetric()
    ms = V.modes(v, 3, 12)
    fe, mp = ms.fe, ms.mass
    G, Kc, _ = V.centrifugal_matrices(ms)
    rng = np.random.default_rng(7)
    q = rng.standard_normal(fe.n) * 0.05
    grids = []                                    # per appendage: stations, rho, w'(s) of q
    for a, app in enumerate(v.appendages):        # a grid per segment: rho is smooth on each
        s = np.concatenate([np.linspace(b0, b1, NGRID) for b0, b1 in zip(app.breaks[:-1], app.breaks[1:])])
        rho = np.concatenate([np.full(NGRID, g.rho) for g in app.segments])
        grids.append((s, rho, fe.shape_rows(a, s, 1) @ q))
    def F(eps, which=0):
        # which = 0: int |rho|^2 dm;  1: int rho . J rho0 dm (rho0: the same point undeformed)
        X, Y, th = eps * q[:3]
        R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        t = np.array([X, Y]) - mp.c
        tot = v.hub.inertia + v.hub.mass * t @ t if which == 0 else \
            v.hub.mass * t @ (_J @ -mp.c) + v.hub.inertia * math.sin(th)
        for app, (s, rho, dw) in zip(v.appendages, grids):
            phi = eps * dw
            h = np.diff(s)
            ax = app.radius + np.concatenate([[0], np.cumsum(0.5 * h * (np.cos(phi[1:]) + np.cos(phi[:-1])))])
            tr = np.concatenate([[0], np.cumsum(0.5 * h * (np.sin(phi[1:]) + np.sin(phi[:-1])))])
            pos = t[None, :] + (np.outer(ax, app.direction) + np.outer(tr, app.normal)) @ R.T
            pos0 = -mp.c[None, :] + np.outer(app.radius + s, app.direction)
            f = np.sum(pos**2, axis=1) if which == 0 else np.sum(pos * (pos0 @ _J.T), axis=1)
            # rho is constant between breaks; a zero-length step at each break carries no weight
            tot += np.sum(0.5 * h * (rho[1:] * f[1:] + rho[:-1] * f[:-1]) * (h > 0))
            if which == 0:
                tot += app.tip_mass * pos[-1] @ pos[-1] + app.tip_inertia
            else:                        # the tip body's own spin adds J_t sin(phi): no 2nd order
                tot += app.tip_mass * pos[-1] @ (_J @ pos0[-1]) + app.tip_inertia * math.sin(th + phi[-1])
        return tot
    e = 1e-2
    def second_variation(which):
        d2 = [(F(k * e, which) - 2 * F(0.0, which) + F(-k * e, which)) / (k * e) ** 2 for k in (1, 2)]
        return (4 * d2[0] - d2[1]) / 3                   # Richardson: O(e^4)
    second = second_variation(0)
    ours = q @ (fe.M - Kc) @ q * 2
    # the Euler-force stiffness (V8): q^T K_E q = 2 int eps2 . J rho0 dm, the second variation of
    # int rho . J rho0 dm; nonzero here (both appendages miss C).  The trapezoid error of this
    # small quantity is 1.6e-4 relative at 1500 intervals (4.6x less at 3000: h^2, to ours)
    KE = V.euler_stiffness(ms)
    assert second_variation(1) == pytest.approx(q @ KE @ q, rel=5e-4)
    assert abs(q @ KE @ q) > 1e-4 * abs(ours)           # 1.6e-4 of the centrifugal sum here
    # trapezoid error (1500 intervals per segment) ~1e-7 relative; a factor-2 or sign slip
    # in any tension, tip or cross term is >= 1e-3 of this sum
    assert second == pytest.approx(ours, rel=2e-6)
    # and the pieces matter: without the tip loads in the tension the sum moves by > 1e-4
    ms0 = V.modes(V.Vehicle(v.hub, tuple(dataclasses.replace(a, tip_mass=0.0) for a in v.appendages)), 3, 12)
    assert abs(q @ (fe.M - V.centrifugal_matrices(ms0)[1]) @ q * 2 - ours) > 1e-4 * abs(ours)
    assert np.allclose(G, -G.T)


def test_southwell_coefficient_with_a_tip_mass():
    # Immovable hub of zero radius (C at the root), cantilever with tip mass m_t: in the
    # rotating frame omega^2 = omega_0^2 + (K_s - 1) Omega^2 to first order, with
    # K_s = int T w'^2 / (int rho w^2 + m_t w(L)^2), T = rho (L^2 - s^2) / 2 + m_t L, from the
    # closed-form mode shape w = ch - cos - sg (sh - sin), sg = (ch + cos) / (sh + sin) at the
    # root of the tip-mass frequency equation (independent of the FE model).
    from scipy.integrate import quad
    L, rho, EI, mt = 1.0, 1.0, 1.0, 0.5
    mu = mt / (rho * L)
    b = _roots(lambda x: 1 + math.cos(x) * math.cosh(x) + mu * x * (math.cos(x) * math.sinh(x)
                                                                   - math.sin(x) * math.cosh(x)), 1)[0]
    sg = (math.cosh(b) + math.cos(b)) / (math.sinh(b) + math.sin(b))
    w = lambda x: math.cosh(b * x) - math.cos(b * x) - sg * (math.sinh(b * x) - math.sin(b * x))
    dw = lambda x: b * (math.sinh(b * x) + math.sin(b * x) - sg * (math.cosh(b * x) - math.cos(b * x)))
    K_s = (quad(lambda x: (0.5 * rho * (1 - x * x) + mt) * dw(x) ** 2, 0, 1, epsabs=1e-14)[0]
           / (quad(lambda x: rho * w(x) ** 2, 0, 1, epsabs=1e-14)[0] + mt * w(1.0) ** 2))
    v = _clamped({"tip_mass": mt}, [V.Segment(L, rho, EI)])
    qm = V.build(V.modes(v, 3, 40))
    # 40 Hermite elements: FE error ~1e-9; hub mobility 1e-12
    assert -qm.K22[0, 0] == pytest.approx(K_s - 1.0, rel=1e-6)
    # the tension carries the tip's load m_t X0(L) at the tip and the whole appendage's at the root
    assert V.tension(v, 0, [0.0, 1.0]) == pytest.approx([0.5 * rho * L**2 + mt * L, mt * L], rel=1e-9)


def test_modal_damping_is_strain_energy_weighted():
    v = _asymmetric()
    ms = V.modes(v, 7, 16)
    z = V.modal_zeta(ms)
    f = ms.strain_energy_fractions()
    assert np.allclose(z, 0.02 * f[0] + 0.005 * f[1], rtol=1e-14)
    assert np.all((z >= 0.005 - 1e-15) & (z <= 0.02 + 1e-15))
    qm = V.build(ms)
    assert np.allclose(np.diag(qm.D_e), 2 * z * ms.omega, rtol=1e-14)
    # equal zetas: every mode gets exactly that zeta
    sym = V.modal_zeta(V.modes(_symmetric(), 6, 16))
    assert np.allclose(sym, 0.01, rtol=1e-13)


def test_device_addresses():
    v = _asymmetric()
    assert V.device(v, "sensors.positions", "q2:0.5") == (1, 0.8)
    assert V.device(v, "sensors.positions", 0.4) == (0, 1.0)
    for bad, msg in [("zz:0.5", r"no appendage 'zz' \(have: px, q2\)"), ("px:0", r"y/L must lie in \(0, 1\]"),
                     ("px:x", r"must be a number"), ("px", r"must be 'NAME:y'"), (True, r"must be 'NAME:y'"),
                     (1.5, r"y/L must lie")]:
        with pytest.raises(ScenarioError, match=r"^actuators\.positions = .*" + msg):
            V.device(v, "actuators.positions", bad)


def test_residual_modes_complete_the_static_compliance():
    # Every FE elastic mode's static response, sum_k tip_w_k E3_k / omega_k^2, is the tip
    # deflection of the free vehicle under a unit hub torque with the rigid acceleration
    # relieved: K_ww w = f - M_w a_rigid.  Solve that directly as the truth.
    v = _asymmetric()
    qm = V.quasimodal(v, 5, 8, (), ())
    res = qm.residual()
    assert res.K == qm.modes.fe.n - 3 - 5 and res.omega[0] > qm.omega[-1]
    total = (np.sum(qm.tip_w * qm.E3 / qm.omega**2) + np.sum(res.tip_w * res.E3 / res.omega**2))
    fe = qm.modes.fe
    R = np.hstack([qm.modes.Phi_rigid])
    f = np.zeros(fe.n); f[2] = 1.0
    relieved = f - fe.M @ R @ (R.T @ f)                    # inertia relief: subtract rigid acceleration
    x = np.zeros(fe.n)
    x[3:] = np.linalg.solve(fe.K[3:, 3:], relieved[3:])
    x -= R @ (R.T @ fe.M @ x)                             # the elastic part (M-orthogonal to rigid)
    tip = fe.shape_rows(0, [v.appendages[0].length])[0] @ x
    assert total == pytest.approx(tip, rel=1e-9)


# ---------------------------------------------------------------- item 4: MuJoCo chain
@pytest.fixture(scope="module")
def chain2():
    """The two-appendage vehicle with tip bodies, 16 links per appendage, devices on both."""
    return V.build_chain(_two_arrays(), links=16, act=((0, 1.0), (1, 0.8)), sen=((0, 2.5), (1, 1.0)))


def test_one_beam_chain_equals_the_mjcf_chain(paper):
    # Same geometry as mjslew.model.mjcf's chain: MuJoCo's own mass matrices agree to round-off.
    import mujoco
    from mjslew.model import mjcf
    hb, v = _hubbeam(paper), _paper_vehicle(paper)
    k = np.full(16, hb.EI / (hb.L / 16))
    spec, *_ = mjcf._make_spec(hb, 16, k, angle_sensors=False)
    ours = V.build_chain(v, links=16, rule="plain", with_damping=False)
    Ma = mjcf.chain_modes(spec.compile()).M
    Mb = V.chain_frequencies(ours.model)[2]
    assert np.max(np.abs(Ma - Mb)) < 1e-12 * np.max(np.abs(Ma))
    assert np.allclose(ours.stiffness, k, rtol=1e-15)


def test_chain_rigid_properties_equal_mass_properties(chain2):
    from mjslew.model.mjcf import rigid_properties
    M, Izz, c = rigid_properties(chain2.model)
    mp = V.mass_properties(chain2.vehicle)
    # exact link integrals (piecewise rho, tip body folded into the last link): round-off
    assert M == pytest.approx(mp.M, rel=1e-13) and Izz == pytest.approx(mp.I_C, rel=1e-12)
    assert np.allclose(c[:2], 0.0, atol=1e-13)          # mass centre at the world origin


def test_plain_chain_converges_at_second_order_to_the_exact_frequencies():
    # Truth: the exact solver; the uncalibrated chain (k = 1 / int ds/EI) converges at h^2.
    # This checks the chain's masses, inertias and geometry, which calibration would hide.
    # Link counts that put px's step (s = 1.0 of 2.5 m) on a link boundary: measured order
    # 2.000-2.002 (counts that split a link at the step converge too, but unevenly).
    v = _asymmetric()
    ex = V.exact_frequencies(v, 3)
    e = [np.abs(V.build_chain(v, links=n, rule="plain", with_damping=False).frequencies_hz[:3]
                * 2 * np.pi / ex - 1) for n in (10, 20, 40)]
    order = np.log2(np.array(e[:2]) / np.array(e[1:]))
    assert np.all((order > 1.95) & (order < 2.05)), order


def test_calibrated_chain_matches_the_coupled_continuum(chain2):
    # Issue bar: the modelled (calibrated) modes within 0.3 % of the continuum at 16 links.
    ex = V.exact_frequencies(chain2.vehicle, 7)
    w = chain2.frequencies_hz[:7] * 2 * np.pi
    assert np.max(np.abs(w / (chain2.target_hz * 2 * np.pi) - 1)) < 1e-10     # calibration residual
    assert np.max(np.abs(w / ex - 1)) < 3e-3
    assert np.max(np.abs(w / ex - 1)) < 1e-5            # in fact: the 40-element FE target's error


def test_standalone_xml_loads_steps_and_carries_the_modal_damping(chain2):
    import mujoco
    m = mujoco.MjModel.from_xml_string(V.chain_xml(chain2))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(int(1.0 / m.opt.timestep)):
        d.ctrl[:] = rng.uniform(-0.5, 0.5, m.nu)
        mujoco.mj_step(m, d)
    assert np.all(d.warning.number == 0) and np.all(np.isfinite(d.qpos))
    # the XML prints 6 significant digits: the reloaded chain's frequencies move by <= 1.1e-6
    assert np.allclose(V.chain_frequencies(m)[0], chain2.frequencies_hz * 2 * np.pi, rtol=5e-6)
    # the tendon dampers: qfrc_passive = -C qdot at rest; Phi_e^T C Phi_e = diag(2 zeta omega)
    for model, tol in ((chain2.model, 1e-9), (m, 1e-4)):     # compiled spec; 6-digit XML
        omega, Phi, *_ = V.chain_frequencies(model)
        d = mujoco.MjData(model)
        C = np.zeros((model.nv, model.nv))
        for j in range(model.nv):
            d.qvel[:] = 0.0
            d.qvel[j] = 1.0
            mujoco.mj_forward(model, d)
            C[:, j] = -d.qfrc_passive
        D = Phi.T @ C @ Phi
        assert np.allclose(np.diag(D), 2 * chain2.zeta_modes * omega, rtol=tol)
        assert np.max(np.abs(D - np.diag(np.diag(D)))) < tol * np.max(np.diag(D))
        assert np.max(np.abs(C[:3])) < tol * np.max(np.abs(C))      # no damping on the rigid dofs
    # mode 1..7 get the continuum's strain-energy-weighted zeta (both appendages have 0.01)
    assert np.allclose(chain2.zeta_modes, 0.01)


def test_sites_sit_at_their_stations(chain2):
    import mujoco
    m = chain2.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    v = chain2.vehicle
    c = V.mass_properties(v).c
    for sname, (a, s) in zip(["act_1", "act_2", "sen_1", "sen_2"], chain2.act + chain2.sen):
        app = v.appendages[a]
        assert np.allclose(d.site(sname).xpos[:2], -c + (app.radius + s) * app.direction, atol=1e-14)
    for app in v.appendages:
        assert np.allclose(d.sensor(f"{app.name}_tip_pos_hub").data[:2], (app.radius + app.length) * app.direction,
                           atol=1e-14)
    assert np.allclose(d.site("cm").xpos, 0.0, atol=1e-14)
    # sensors on the second appendage read hub angle + its own inboard hinges only
    d.qpos[:] = 0.0
    d.qpos[chain2.hinge_dofs(1)] = 0.01
    d.qpos[chain2.hinge_dofs(0)] = 0.5
    mujoco.mj_forward(m, d)
    kb = int(np.sum(chain2.hinge_s[chain2.hinge_app == 1] < 1.0))
    assert d.sensor("sen_2_ang").data[0] == pytest.approx(0.01 * kb, rel=1e-12)


def test_chain_modal_damping_follows_the_appendages_zetas():
    v = _asymmetric()                                    # zeta 0.02 on px, 0.005 on q2
    ch = V.build_chain(v, links=16)
    cont = V.modes(v, 7, 40)
    assert np.allclose(ch.zeta_modes[:7], V.modal_zeta(cont), rtol=1e-14)
    assert np.all((ch.zeta_modes >= 0.005 - 1e-15) & (ch.zeta_modes <= 0.02 + 1e-15))
    assert np.ptp(ch.zeta_modes) > 0.005                 # the appendages' modes really differ


# ---------------------------------------------------------------- item 5: against Exudyn ANCF
def _ancf_vehicle():
    """Two unequal appendages (one stepped) with tip bodies, light hub, undamped."""
    return V.Vehicle.from_dict({"radius": 0.3, "mass": 10.0, "inertia": 0.4}, [
        {"name": "px", "angle_deg": 0.0, "zeta": 0.0, "tip_mass": 0.5, "tip_inertia": 0.01,
         "segments": [{"length": 1.0, "rho": 0.6, "EI": 14.0}, {"length": 1.0, "rho": 0.4, "EI": 8.0}]},
        {"name": "mx", "angle_deg": 180.0, "zeta": 0.0, "length": 1.5, "rho": 0.5, "EI": 6.0, "tip_mass": 0.3}])


HUB_DIFF = {3.6: 1e-2, 10.0: 5e-4}      # measured 5.2e-3 and 2.2e-4 rad


@pytest.mark.slow
@pytest.mark.parametrize("tf, bar, min_tip_over_L", [(3.6, 0.015, 0.20), (10.0, 0.003, 0.0)])
def test_chain_tips_match_converged_ancf(tf, bar, min_tip_over_L):
    # 180 deg bang-bang slew, zeta = 0; truth: the same vehicle as geometrically exact ANCF
    # cables in Exudyn, 16 elements per appendage, 1 ms.  Measured (tf = 3.6 s, tip 47 % of
    # L): the 16-link chain is 0.15 / 0.17 % NRMSE off ANCF-32/0.5 ms; ANCF-16/1 ms is
    # 0.016 % off it.  Gentle (tf = 10 s, tip 8 % of L): 0.18 / 0.20 %; ANCF-16/1 ms 0.027 %.
    pytest.importorskip("exudyn")
    from mjslew.maneuvers.bangbang import BangBang
    from mjslew.plants import fe_vehicle as F
    v = _ancf_vehicle()
    man = BangBang(theta_f=math.pi, c=4 * math.pi / tf**2)
    T = tf + 2.0
    ch = V.build_chain(v, links=16, with_damping=False)
    ch = V.build_chain(v, links=16, with_damping=False, timestep=0.01 / math.ceil(0.01 / ch.timestep))
    mj = F.fly_chain(ch, man, t_end=T, sample_dt=0.01)
    fe = F.fly_ancf(v, man, t_end=T, dt=0.001, sample_dt=0.01, elements=16)
    L = np.array([a.length for a in v.appendages])
    assert np.all(np.abs(fe.tip).max(axis=0) / L > min_tip_over_L)
    err = F.nrmse(mj, fe)
    assert np.all(err < bar), err
    # the hub angles agree too (the slew turns them by pi): the difference stays at the
    # tips' relative level (HUB_DIFF: twice the measured)
    assert np.max(np.abs(mj.hub - fe.hub)) < HUB_DIFF[tf] and abs(fe.hub[int(tf / 0.01)] - math.pi) < 0.5


def _fly_quasimodal(qm, man, T, sample_dt=0.01, with_Psi_c=True, with_K_E=True):
    """Integrate eq. (V3) in modal form, all 3 + N coordinates (zeta = 0 here):
    v'' + (D + 2 W G) v' + (Lambda + W' (G + K_E) - W^2 K_bar) v = -W' Psi_bar + W^2 Psi_c_bar,
    piecewise between the switch times (DOP853, rtol 1e-10); tips (T, n_app)."""
    from scipy.integrate import solve_ivp
    n = 3 + qm.N
    Pc = qm.Psi_c_bar if with_Psi_c else np.zeros(n)
    GK = qm.G_bar + (qm.K_E_bar if with_K_E else 0.0)
    def f(t, z):
        W, dW = float(man.rate(t)), float(man.accel(t))
        x, xd = z[:n], z[n:]
        return np.concatenate([xd, -(qm.D_bar + 2 * W * qm.G_bar) @ xd
                               - (qm.Lambda + dW * GK - W**2 * qm.K_bar) @ x - dW * qm.Psi_bar + W**2 * Pc])
    t_eval = np.arange(int(round(T / sample_dt)) + 1) * sample_dt
    edges = list(man.switch_times) + [T]
    z, out = np.zeros(2 * n), []
    for a, b in zip(edges[:-1], edges[1:]):
        te = t_eval[(t_eval >= a - 1e-9) & (t_eval < b - 1e-9)]
        sol = solve_ivp(f, (a, b), z, t_eval=np.append(te, b), rtol=1e-10, atol=1e-13, method="DOP853")
        out.append(sol.y[:, :-1].T)
        z = sol.y[:, -1]
    Z = np.vstack(out + [z[None]])
    return Z[:, 3:n] @ qm.tips_w.T


def test_centrifugal_load_where_an_appendage_misses_the_mass_centre():
    # An appendage whose line does not pass through C feels a transverse centrifugal load
    # -Omega^2 (c . n_a) per unit mass: the first-order part of 1/2 Omega^2 int |rho|^2,
    # Omega^2 Psi_c_bar in modal form.  Zero on the rigid modes; zero on the elastic ones for
    # collinear appendages (the paper's beam).
    sym = V.quasimodal(_symmetric(), 6, 16)
    assert np.max(np.abs(sym.Psi_c_bar)) < 1e-12
    qm = V.quasimodal(_asymmetric(), 7, 16)
    assert np.max(np.abs(qm.Psi_c_bar[:3])) < 1e-12 and np.max(np.abs(qm.Psi_c_e)) > 1e-2
    # its definition: the first variation of int |rho|^2 / 2 along each mode, from exact positions
    ms = qm.modes
    mp = ms.mass
    for j in (0, 3):
        q = ms.Phi[:, j]
        def half_sq(eps):
            v_h = ms.fe.vehicle.hub
            t = eps * q[:2] - mp.c
            th = eps * q[2]
            R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
            tot = v_h.inertia + v_h.mass * t @ t
            for a, app in enumerate(ms.fe.vehicle.appendages):
                s, wq, rho, _ = ms.fe.quad_points(a, 10)
                ss = np.concatenate([s, [app.length]])
                dm = np.concatenate([rho * wq, [app.tip_mass]])
                w = eps * (ms.fe.shape_rows(a, ss) @ q)       # first order is all a first variation needs
                pos = t + (np.outer(app.radius + ss, app.direction) + np.outer(w, app.normal)) @ R.T
                tot += np.sum(dm * np.sum(pos**2, axis=1))
            return 0.5 * tot
        e = 1e-4
        assert (half_sq(e) - half_sq(-e)) / (2 * e) == pytest.approx(qm.Psi_c_e[j], rel=1e-6)


@pytest.mark.slow
def test_quasimodal_model_flies_like_the_chain_on_a_gentle_slew():
    # Dynamic check of the whole generalised model against the 16-link chain (zeta = 0): the
    # non-collinear vehicle (0 / 120 deg, C off both hub axes) on a slow 180 deg slew (tips
    # 1-2 % of L, where the linear model holds).  Measured 0.12 / 0.14 % NRMSE; without the
    # centrifugal load Psi_c: 4.4 / 6.8 %.
    from mjslew.maneuvers.bangbang import BangBang
    from mjslew.plants import fe_vehicle as F
    v = V.Vehicle.from_dict({"radius": 0.3, "mass": 10.0, "inertia": 0.4}, [
        {"name": "px", "angle_deg": 0.0, "zeta": 0.0, "tip_mass": 0.5, "tip_inertia": 0.01,
         "segments": [{"length": 1.0, "rho": 0.6, "EI": 14.0}, {"length": 1.0, "rho": 0.4, "EI": 8.0}]},
        {"name": "q2", "angle_deg": 120.0, "zeta": 0.0, "length": 1.5, "rho": 0.5, "EI": 6.0, "tip_mass": 0.3}])
    tf = 20.0
    man = BangBang(theta_f=math.pi, c=4 * math.pi / tf**2)
    T = tf + 2.0
    ch = V.build_chain(v, links=16, with_damping=False)
    ch = V.build_chain(v, links=16, with_damping=False, timestep=0.01 / math.ceil(0.01 / ch.timestep))
    mj = F.fly_chain(ch, man, t_end=T, sample_dt=0.01)
    qm = V.quasimodal(v, 7, 40)
    def err(tips):
        return np.sqrt(np.mean((tips - mj.tip) ** 2, axis=0)) / np.sqrt(np.mean(mj.tip**2, axis=0))
    assert np.all(err(_fly_quasimodal(qm, man, T)) < 5e-3)
    assert np.all(err(_fly_quasimodal(qm, man, T, with_Psi_c=False)) > 3e-2)
