"""``scalars(t)`` of the maneuvers at their switch times (issue 18, the audit's survivors).

``scalars(t) -> (Omega0, Omega0')`` is the per-step path the plants use (the linear plant
evaluates it at t, t + h/2, t + h and just left of a switch); a mutant that made it
left-continuous at a switch, or wrong at t_0 / t_f, survived.  The truth here:

* the protocol: Omega0' right-continuous at every switch (the value just after it), equal to
  ``(rate(t), accel(t))``, the jump there as large as the design says;
* calculus: the accel integrates to the rate (adaptive quadrature with the switches as
  break points, from t_0 to t), the rate to the angle, and the slew ends at rest.

The time-optimal slews are also rebuilt with a start t_0 = 0.7 s and a negative angle, so
the offset and the sign enter.
"""
import dataclasses

import numpy as np
import pytest
from scipy.integrate import quad

from mjslew import maneuvers, scenario
from mjslew.maneuvers.timeoptimal import TimeOptimal

KINDS = {
    "bang-bang": [],
    "zv": [],
    "smooth": [],
    "time-optimal": ["maneuver.shaper_modes=[1, 2]"],
    "time-optimal-robust": ["maneuver.shaper_modes=[1]"],
}


def _maneuver(kind):
    return maneuvers.from_scenario(scenario.load("paper", [f"maneuver.kind='{kind}'", *KINDS[kind]]))


def _shifted_reversed(man):
    """The same time-optimal slew turned the other way and started at t_0 = 0.7 s."""
    return TimeOptimal(theta_f=-man.theta_f, c=man.c, switches=tuple(man.switches), T=man.T, t0=0.7)


# Found by this file: Shaped.switch_times rounded each switch to 15 decimals, which could put it
# one ulp *before* the jump (paper zv: 2.506628274631 for 2.5066282746310002), so accel() and
# scalars() at a reported switch returned the left value; fixed in mjslew/maneuvers/shaped.py.


def _cases(mark_zv=False):
    out = [(k, None) for k in KINDS]
    out += [("time-optimal", "shifted"), ("time-optimal-robust", "shifted")]
    return out


@pytest.fixture(scope="module")
def built():
    return {}


def _get(built, kind, variant):
    key = (kind, variant)
    if key not in built:
        m = _maneuver(kind)
        built[key] = _shifted_reversed(m) if variant == "shifted" else m
    return built[key]


@pytest.mark.parametrize("kind,variant", _cases(mark_zv=True))
def test_scalars_at_the_switches_are_the_right_limits(built, kind, variant):
    man = _get(built, kind, variant)
    T = man.tf - man.t0
    ts = man.switch_times
    assert ts[0] == man.t0 and ts[-1] == man.tf and np.all(np.diff(ts) > 0)
    d = 1e-9 * T            # well inside every segment (shortest: 0.06 s), far above round-off
    for t in ts:
        W, a = man.scalars(t)
        assert isinstance(W, float) and isinstance(a, float)
        # the array path at the same time
        assert W == pytest.approx(float(man.rate(t)), abs=1e-12) and a == float(man.accel(t)), t
        W_r, a_r = man.scalars(t + d)
        # right-continuous accel: the value just after the switch (a smooth slew: the same
        # value to O(d) jerk); the rate continuous (|Omega0'| d)
        assert a == pytest.approx(a_r, abs=1e-6 * max(abs(a_r), 1.0)), t
        assert W == pytest.approx(W_r, abs=2 * abs(a_r) * d + 1e-15), t
    # at t_f the slew is at rest: (0, 0), and it arrives there (rate just before t_f -> 0)
    assert man.scalars(man.tf) == (0.0, 0.0)
    assert abs(man.scalars(man.tf - d)[0]) < 2 * man.scalars(man.tf - d)[1].__abs__() * d + 1e-12
    # before t_0: rest
    assert man.scalars(man.t0 - d) == (0.0, 0.0)
    if kind in ("bang-bang", "time-optimal", "time-optimal-robust"):
        # bang-bang shapes: +-c on every segment, the sign flipping at each inner switch, and
        # starting towards theta_f (a left-continuous scalars() shows the previous segment's)
        c = abs(man.scalars(man.t0)[1])
        assert c > 0
        assert np.sign(man.scalars(man.t0)[1]) == np.sign(man.theta_f)
        for t in ts[1:-1]:
            before, at = man.scalars(t - d)[1], man.scalars(t)[1]
            assert at == pytest.approx(-before, rel=1e-12) and abs(at) == pytest.approx(c, rel=1e-12), t


@pytest.mark.parametrize("kind,variant", _cases())
def test_accel_integrates_to_rate_and_rate_to_angle(built, kind, variant):
    man = _get(built, kind, variant)
    ts = list(man.switch_times)
    T = man.tf - man.t0
    probe = sorted(set(ts[1:]) | set(man.t0 + T * np.array([0.137, 0.5, 0.731, 0.999])))
    acc = lambda t: man.scalars(t)[1]
    rate = lambda t: man.scalars(t)[0]
    for t in probe:
        pts = [p for p in ts if man.t0 < p < t]
        W, _ = quad(acc, man.t0, t, points=pts or None, limit=400, epsabs=1e-13, epsrel=1e-13)
        th, _ = quad(rate, man.t0, t, points=pts or None, limit=400, epsabs=1e-13, epsrel=1e-13)
        # quadrature of a piecewise polynomial split at its breaks: exact to ~1e-12 of the
        # rate (~1 rad/s) and angle (pi); 1e-9.  A left-continuous scalars() is wrong only at
        # the switches themselves (measure zero): the right-limit test above catches that,
        # this one an accel that does not belong to its rate (factor, offset, sign)
        if t < man.tf:
            assert man.scalars(t)[0] == pytest.approx(W, abs=1e-9), t
        else:
            assert abs(W) < 1e-9                                    # rest-to-rest
        assert float(man.angle(t)) == pytest.approx(th, abs=1e-9), t
    assert float(man.angle(man.tf)) == pytest.approx(man.theta_f, abs=1e-12)
