"""Vehicle (hub + appendages) model against closed forms, beam.py's solvers and a second method."""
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


def _paper_vehicle(paper):
    return V.Vehicle.from_scenario_beam(paper)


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
