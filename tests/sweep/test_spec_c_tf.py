"""A sweep file that gives both maneuver.c and maneuver.tf is the scenario's "give exactly one"
error (found by the stop-22 hunt: [set] tf with a c axis silently flew c and dropped tf)."""

import pytest

from mjslew.errors import ScenarioError
from mjslew.sweep import spec


@pytest.mark.parametrize("body", [
    '[set]\n"maneuver.tf" = 6.0\n[axes]\n"maneuver.c" = [0.3, 0.5]\n',
    '[set]\n"maneuver.c" = 0.4\n[axes]\n"maneuver.tf" = [6.0]\n',
    '[axes]\n"maneuver.c" = [0.3]\n"maneuver.tf" = [6.0]\n',
    '[set]\n"maneuver.c" = 0.4\n[axes]\nm = [{ "maneuver.tf" = 6.0 }]\n',
])
def test_both_given_is_one_error(tmp_path, body):
    f = tmp_path / "s.toml"
    f.write_text('base = "paper"\nplants = ["linear"]\n' + body)
    with pytest.raises(ScenarioError, match="give exactly one of maneuver.c and maneuver.tf"):
        spec.load(str(f))


def test_one_switched_off_by_zero_sweeps_the_other(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('base = "paper"\nplants = ["linear"]\n[set]\n"maneuver.c" = 0\n[axes]\n"maneuver.tf" = [6.0, 7.0]\n')
    pts = list(spec.points(spec.load(str(f))))
    assert [round(p.scenario.maneuver.duration, 9) for p in pts] == [6.0, 7.0]
