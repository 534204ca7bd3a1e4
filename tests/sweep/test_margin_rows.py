"""A sweep row with diagnostics carries the post-maneuver stability margins of each plant.

The row's margins come from :mod:`mjslew.analysis.margins` (frequency responses of the sampled
loop); its ``spectral_radius_post`` from :mod:`mjslew.analysis.spillover` (eigenvalues of the
same loop's one-step map, built separately). The two must agree, and the margins must say the
loop is stable exactly when that radius is below 1.
"""

import pytest

from mjslew import scenario
from mjslew.sweep.worker import run_point, metric_keys


@pytest.fixture(scope="module")
def row():
    s = scenario.load("paper-fig6", ["mujoco.links=16", "maneuver.post_s=0.5"])
    return run_point({"scenario": s, "plants": ("linear", "mujoco"), "diagnostics": True, "index": 0,
                      "values": {}, "hash": "test"})


def test_row_has_margins_for_every_plant(row):
    assert row["status"] == "ok", row
    assert "margins_error" not in row, row.get("margins_error")
    for p in ("design_model", "linear", "mujoco"):
        for k in ("margin_delay_s", "margin_disk", "margin_gain_db", "margin_phase_deg", "margin_freq_hz"):
            assert f"{p}.{k}" in row and f"{p}.{k}" in metric_keys(("linear", "mujoco"))
        assert row[f"{p}.margin_delay_s"] > 0 and 0 < row[f"{p}.margin_disk"] <= 2


def test_margin_radius_equals_the_spillover_radius(row):
    # two constructions of the post-maneuver MuJoCo loop: their radii agree to what the
    # finite-difference linearisation leaves after being done twice the same way (1e-9)
    assert row["mujoco.margin_spectral_radius"] == pytest.approx(row["spectral_radius_post"], abs=1e-9)
    assert (row["mujoco.margin_spectral_radius"] < 1) == bool(row["predicted_stable_post"])


def test_open_loop_row_with_diagnostics_is_ok_without_margins():
    # no compensator, no margins: the row is a finding like any other, not an error
    s = scenario.load("paper", ["maneuver.post_s=0.3", "maneuver.tf=4.0"])
    r = run_point({"scenario": s, "plants": ("linear", "mujoco"), "diagnostics": True, "index": 0,
                   "values": {}, "hash": "test"})
    assert r["status"] == "ok", r["message"]
    assert not any(k.endswith("margin_delay_s") for k in r) and "margins_error" not in r


def test_sweep_axes_reach_appendage_keys(tmp_path):
    # a sweep over appendages.NAME.key: each point's scenario carries the swept value, and a
    # heavier tip mass on one array lowers the vehicle's first coupled frequency (Rayleigh)
    from mjslew.sweep import spec
    f = tmp_path / "s.toml"
    f.write_text('base = "two-arrays"\nplants = ["linear"]\n[axes]\n"appendages.px.tip_mass" = [0.5, 2.0]\n'
                 '"appendages.mx.angle_deg" = [170.0]\n')
    pts = list(spec.points(spec.load(str(f))))
    assert [p.scenario.vehicle.appendages[0].tip_mass for p in pts] == [0.5, 2.0]
    assert all(p.scenario.vehicle.appendages[1].angle_deg == 170.0 for p in pts)
    from mjslew.model import vehicle as V
    w = [V.modes(p.scenario.vehicle, 3).hz for p in pts]
    assert w[1][0] < w[0][0]
    bad = tmp_path / "b.toml"
    bad.write_text('base = "two-arrays"\nplants = ["linear"]\n[axes]\n"appendages.nope.tip_mass" = [0.5]\n')
    with pytest.raises(Exception, match="no appendage 'nope'"):
        list(spec.points(spec.load(str(bad))))
