import subprocess
import sys

import pytest

from mjslew import scenario
from mjslew.cli import main
from mjslew.units import FT, SLUG, SLUG_FT2


def test_every_builtin_loads():
    names = scenario.builtin_names()
    assert "paper" in names
    for n in names:
        s = scenario.load(n)
        assert s.name == n


def test_paper_rigid_properties_match_paper(paper):
    # the paper states 34.08 slug and 264 slug ft^2, rounded to 4 and 3 digits
    assert paper.total_mass / SLUG == pytest.approx(34.08, abs=0.005)
    assert paper.inertia_cm / SLUG_FT2 == pytest.approx(264.0, abs=0.5)
    assert paper.beam.length / FT == pytest.approx(24.0, rel=1e-12)
    assert paper.maneuver.duration == pytest.approx(2 * (3.141592653589793 / 0.5) ** 0.5, rel=1e-12)


def test_set_overrides_are_toml_literals(paper):
    s = scenario.load("paper", ["beam.EI=300", "mujoco.links=40", "actuators.positions=[0.5]"])
    assert s.beam.EI == 300.0 and s.mujoco.links == 40 and s.actuators.positions == (0.5,)
    # c and tf are alternatives: giving one clears the other
    s = scenario.load("paper", ["maneuver.tf=10"])
    assert s.maneuver.duration == 10.0 and s.maneuver.accel == pytest.approx(4 * 3.141592653589793 / 100)


def test_user_toml_file_extends_builtin(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('extends = "paper"\n[beam]\nEI = 250.0\n')
    s = scenario.load(str(p))
    assert s.name == "mine" and s.beam.EI == 250.0 and s.beam.rho == scenario.load("paper").beam.rho


@pytest.mark.parametrize("override, key", [
    ("beam.length=0", "beam.length"),
    ("beam.EI=-1", "beam.EI"),
    ("beam.rho=0", "beam.rho"),
    ("hub.mass=0", "hub.mass"),
    ("hub.inertia=1e6", "hub.inertia"),
    ("mujoco.links=1", "mujoco.links"),
    ("actuators.positions=[1.5]", "actuators.positions"),
    ("sensors.positions=[0.0]", "sensors.positions"),
    ("beam.stiffness=3", "beam.stiffness"),
    ("nosuch.key=3", "nosuch"),
    ("beam.EI=true", "beam.EI"),
    ("mujoco.integrator=rk4", "mujoco.integrator"),
    ("compensator.alpha=nan", "compensator.alpha"),
])
def test_bad_values_name_the_key(override, key):
    with pytest.raises(scenario.ScenarioError) as e:
        scenario.load("paper", [override])
    msg = str(e.value)
    assert msg.startswith(key) and "\n" not in msg


def test_cli_bad_input_exit_2_one_line_no_traceback():
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "modes", "paper", "--set", "beam.EI=-3"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    assert "beam.EI" in r.stderr and "-3" in r.stderr


def test_cli_unknown_scenario_exit_2(capsys):
    assert main(["show", "no-such-scenario"]) == 2
    assert "no-such-scenario" in capsys.readouterr().err


def test_show_roundtrips(paper, capsys):
    assert main(["show", "paper"]) == 0
    text = capsys.readouterr().out
    import tomllib
    again = scenario.load(tomllib.loads(text))
    assert again == paper


def test_cli_links_and_output_paths_are_validated(tmp_path, capsys):
    assert main(["modes", "paper", "--links", "1"]) == 2
    assert "mujoco.links" in capsys.readouterr().err
    assert main(["modes", "paper", "--links", "5"]) == 2      # calibrated rule needs links > 7 modes
    assert main(["model", "paper", "-o", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
