"""Scenarios with [hub] + [[appendages]]: loading, extends, --set, device addresses, bad input.

Every new key has a bad-input test here: the error is one ScenarioError line naming the key
(``appendages.NAME.KEY`` / ``appendages.NAME.segments[I].KEY``), the value and what is allowed,
and ``mjslew show`` turns it into exit code 2 with no traceback.
"""

import copy
import subprocess
import sys

import numpy as np
import pytest

from mjslew import scenario
from mjslew.errors import EXIT, ScenarioError
from mjslew.model import vehicle as V

HUB = {"radius": 0.5, "mass": 50.0, "inertia": 6.0}
PX = {"name": "px", "angle_deg": 0.0, "length": 2.0, "rho": 1.0, "EI": 100.0, "tip_mass": 0.5}
MX = {"name": "mx", "angle_deg": 180.0, "tip_inertia": 0.01,
      "segments": [{"length": 1.0, "rho": 1.2, "EI": 150.0}, {"length": 1.5, "rho": 0.8, "EI": 90.0}]}


def vdict(**over):
    d = {"extends": "paper", "name": "v", "hub": dict(HUB), "appendages": [copy.deepcopy(PX), copy.deepcopy(MX)]}
    d.update(over)
    return d


def test_appendages_replace_the_inherited_beam_and_keep_the_rest():
    s = scenario.load(vdict())
    assert s.beam is None and s.is_vehicle and [a.name for a in s.appendages] == ["px", "mx"]
    assert s.maneuver == scenario.load("paper").maneuver                   # the paper's other settings
    # mass properties from the one source (model.vehicle), checked against a hand sum
    m = 50.0 + 2.0 * 1.0 + 0.5 + 1.0 * 1.2 + 1.5 * 0.8
    assert s.total_mass == pytest.approx(m, rel=1e-14)
    first = 1.0 * ((0.5 + 2.0) ** 2 - 0.5**2) / 2 + 0.5 * 2.5 \
        - (1.2 * (1.5**2 - 0.5**2) / 2 + 0.8 * (3.0**2 - 1.5**2) / 2)
    assert s.cm == pytest.approx([first / m, 0.0], rel=1e-13, abs=1e-15)
    assert s.cm_offset == pytest.approx(abs(first / m), rel=1e-13)
    mp = V.mass_properties(s.vehicle)
    assert s.inertia_cm == mp.I_C


def test_one_beam_vehicle_is_the_shorthand():
    s = scenario.load("paper")
    v = s.vehicle
    assert v == V.Vehicle.from_scenario_beam(s) and not s.is_vehicle
    mp = V.mass_properties(v)
    # the vehicle's mass properties equal massprops' (the shorthand's source) to round-off
    assert mp.M == pytest.approx(s.total_mass, rel=1e-14) and mp.I_C == pytest.approx(s.inertia_cm, rel=1e-13)


def test_round_trip_through_toml(tmp_path):
    s = scenario.load(vdict())
    p = tmp_path / "v.toml"
    p.write_text(s.to_toml())
    s2 = scenario.load(str(p))
    assert s2.appendages == s.appendages and s2.hub == s.hub and s2.beam is None


def test_user_file_extends_paper_with_appendages(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('extends = "paper"\n[hub]\nradius = 0.5\nmass = 50.0\ninertia = 6.0\n'
                 '[[appendages]]\nname = "a"\nangle_deg = 0.0\nlength = 2.0\nrho = 1.0\nEI = 100.0\n')
    s = scenario.load(str(p))
    assert s.beam is None and s.appendages[0].radius == 0.5           # radius defaults to hub.radius


def test_set_reaches_appendage_keys_and_segments():
    s = scenario.load(vdict(), ["appendages.px.tip_mass=1.25", "appendages.mx.segments.2.EI=80",
                                "appendages.mx.angle_deg=170"])
    assert s.appendages[0].tip_mass == 1.25
    assert s.appendages[1].segments[1].EI == 80.0 and s.appendages[1].angle_deg == 170.0
    s = scenario.load(vdict(), replace=["appendages.px.EI=120"])
    assert s.appendages[0].segments[0].EI == 120.0


def test_device_addresses():
    s = scenario.load(vdict(actuators={"positions": ["px:0.5", "mx:1.0", 0.25]}))
    assert s.stations("actuators") == ((0, 1.0), (1, 2.5), (0, 0.5))
    assert scenario.load("paper", ["actuators.positions=[0.5]"]).stations("actuators") == ((0, 0.5 * 7.3152),)


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d["appendages"][0].pop("name"), "appendages[1].name = None"),
    (lambda d: d["appendages"][0].update(name="p x"), "appendages[1].name = 'p x'"),
    (lambda d: d["appendages"][1].update(name="px"), "appendages[2].name = 'px': repeated"),
    (lambda d: d["appendages"][0].pop("angle_deg"), "appendages.px.angle_deg: missing"),
    (lambda d: d["appendages"][0].update(angle_deg=400.0), "appendages.px.angle_deg = 400.0: must lie in [-360, 360]"),
    (lambda d: d["appendages"][0].update(angle_deg="east"), "appendages.px.angle_deg = 'east': must be a number"),
    (lambda d: d["appendages"][0].update(radius=-0.1), "appendages.px.radius = -0.1"),
    (lambda d: d["appendages"][0].update(zeta=1.0), "appendages.px.zeta = 1.0: must lie in [0, 1)"),
    (lambda d: d["appendages"][0].update(tip_mass=-1.0), "appendages.px.tip_mass = -1.0"),
    (lambda d: d["appendages"][0].update(tip_inertia=float("nan")), "appendages.px.tip_inertia = nan"),
    (lambda d: d["appendages"][0].update(EI=0.0), "appendages.px.EI = 0.0: must be a finite number > 0"),
    (lambda d: d["appendages"][0].update(length=-2.0), "appendages.px.length = -2.0"),
    (lambda d: d["appendages"][0].update(rho=float("inf")), "appendages.px.rho = inf"),
    (lambda d: d["appendages"][0].pop("rho"), "appendages.px.rho: missing"),
    (lambda d: d["appendages"][0].update(colour="red"), "appendages.px.colour: unknown key"),
    (lambda d: d["appendages"][1].update(length=2.0), "appendages.mx.length: give either segments"),
    (lambda d: d["appendages"][1].update(segments=[]), "appendages.mx.segments = []"),
    (lambda d: d["appendages"][1].update(segments=[1.0]), "appendages.mx.segments[1] = 1.0: must be a table"),
    (lambda d: d["appendages"][1]["segments"][1].pop("EI"), "appendages.mx.segments[2].EI: missing"),
    (lambda d: d["appendages"][1]["segments"][1].update(EI=-5.0), "appendages.mx.segments[2].EI = -5.0"),
    (lambda d: d["appendages"][1]["segments"][0].update(rho=0.0), "appendages.mx.segments[1].rho = 0.0"),
    (lambda d: d.update(appendages=[]), "appendages = []"),
    (lambda d: d.update(appendages={"name": "a"}), "appendages = {'name': 'a'}"),
    (lambda d: d.update(beam={"length": 1.0, "rho": 1.0, "EI": 1.0}), "beam: give either [beam]"),
    (lambda d: d["hub"].update(inertia=100.0), "hub.inertia = 100.0: unsatisfiable"),
    (lambda d: d.update(actuators={"positions": ["zz:0.5"]}), "actuators.positions = 'zz:0.5': no appendage 'zz'"),
    (lambda d: d.update(actuators={"positions": ["px:1.5"]}), "actuators.positions = 'px:1.5': y/L must lie in (0, 1]"),
    (lambda d: d.update(sensors={"positions": ["px"]}), "sensors.positions = 'px': must be 'NAME:y'"),
    (lambda d: d.update(sensors={"positions": ["px:half"]}), "sensors.positions = 'px:half'"),
    (lambda d: d.update(sensors={"positions": [0.0]}), "sensors.positions = 0.0: y/L must lie in (0, 1]"),
    (lambda d: d.update(sensors={"positions": [True]}), "sensors.positions[0] = True"),
    (lambda d: d.update(maneuver={"kind": "zvd"}), "maneuver.kind = 'zvd': designed on the one-beam modes"),
    (lambda d: d["appendages"][0].update(length=1e-5), "appendages.px: length"),
])
def test_bad_vehicle_keys_are_one_line(mutate, needle):
    d = vdict()
    mutate(d)
    with pytest.raises(ScenarioError) as e:
        scenario.load(d)
    msg = str(e.value)
    assert needle in msg and "\n" not in msg, msg


@pytest.mark.parametrize("override, needle", [
    ("appendages.zz.tip_mass=1", "--set appendages.zz.tip_mass: no appendage 'zz' (have: px, mx)"),
    ("appendages.mx.segments.3.EI=1", "segment index '3' must be an integer in 1..2"),
    ("appendages.mx.segments.x.EI=1", "segment index 'x'"),
    ("appendages.px.segments.1.EI=1", "appendage 'px' is uniform (no segments)"),
    ("appendages.mx.segments.1=1", "expected appendages.mx.segments.I.KEY"),
    ("appendages.px.tip_mass=-2", "appendages.px.tip_mass = -2.0"),
    ("appendages.px.tip_mass=heavy", "appendages.px.tip_mass = 'heavy': must be a number"),
    ("appendages.px.foo=1", "appendages.px.foo: unknown key"),
    ("beam.EI=300", "the inherited scenario describes its structure with [[appendages]]"),
])
def test_bad_set_on_appendages(override, needle, tmp_path):
    p = tmp_path / "v.toml"
    p.write_text(scenario.load(vdict()).to_toml())
    with pytest.raises(ScenarioError) as e:
        scenario.load("two-arrays" if override.startswith("beam") else str(p), [override])
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_set_appendages_on_one_beam_scenario_and_names_on_a_beam():
    with pytest.raises(ScenarioError, match=r"--set appendages.px.tip_mass: the scenario has no \[\[appendages\]\]"):
        scenario.load("paper", ["appendages.px.tip_mass=1"])
    with pytest.raises(ScenarioError, match=r"'NAME:y' address needs \[\[appendages\]\]"):
        scenario.load("paper", ['actuators.positions=["beam:0.5"]'])


def test_cli_bad_key_exit_2_one_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('extends = "paper"\n[hub]\nradius = 0.5\nmass = 50.0\ninertia = 6.0\n'
                 '[[appendages]]\nname = "a"\nangle_deg = 0.0\nlength = 2.0\nrho = 1.0\nEI = -1.0\n')
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "show", str(p)], capture_output=True, text=True)
    assert r.returncode == EXIT["input"] and r.stdout == ""
    assert r.stderr.strip().count("\n") == 0 and "appendages.a.EI = -1.0" in r.stderr


def test_builtin_vehicles_load():
    for n in ("two-arrays", "tip-payload", "asymmetric"):
        for name in (n, n + "-closed"):
            s = scenario.load(name)
            assert s.is_vehicle and s.beam is None
    a = scenario.load("asymmetric")
    assert np.hypot(*a.cm) > 0.01                      # the mass centre is off the hub centre
