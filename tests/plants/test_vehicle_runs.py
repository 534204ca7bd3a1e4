"""`run` on a vehicle with appendages: every appendage's tip in the summary, both plants.

Independent truths: a vehicle symmetric under a half turn about the hub centre flown through a
pure hub torque keeps that symmetry, so both arrays' tips are equal on every plant (MuJoCo to
the chain's round-off: its two chains are built link by link in the same order); a gentle slew
keeps the nonlinear chain and the linear model together (geometric nonlinearity scales with
the deflection squared).
"""

import numpy as np
import pytest

from mjslew import scenario
from mjslew.run import run
from mjslew.units import FT


@pytest.fixture(scope="module")
def arrays():
    s = scenario.load("two-arrays", ["maneuver.post_s=1.0"])
    return s, run(s, ("linear", "mujoco"))


def test_every_appendage_tip_is_in_the_summary_in_m_and_ft(arrays):
    s, res = arrays
    for p in ("linear", "mujoco"):
        sm = res.summary[p]
        for a in ("px", "mx"):
            assert sm[f"max_abs_tip_{a}_ft"] == pytest.approx(sm[f"max_abs_tip_{a}_m"] / FT, rel=1e-12)
            tips = res.trajectories[p].meta["tips_m"]
            assert sm[f"max_abs_tip_{a}_m"] == pytest.approx(np.max(np.abs(tips[a])), rel=1e-12)
        # the first appendage's tip is the run's tip
        assert sm["max_abs_tip_m"] == pytest.approx(sm["max_abs_tip_px_m"], rel=1e-12)
    assert s.length == 3.0 and 0.0 < res.summary["linear_tip_max_over_L"] < 0.2


def test_symmetric_arrays_deflect_alike(arrays):
    _, res = arrays
    for p, tol in (("linear", 1e-9), ("mujoco", 1e-6)):     # MuJoCo: separate chains' round-off
        tips = res.trajectories[p].meta["tips_m"]
        a, b = np.asarray(tips["px"]), np.asarray(tips["mx"])
        assert np.max(np.abs(a - b)) <= tol * np.max(np.abs(a)), p


def test_gentle_slew_plants_agree_on_every_appendage():
    # c = 0.05 rad/s^2 on the asymmetric vehicle: ~1-2 % of L of deflection, where the linear
    # model's neglected terms (order (w/L)^2) are far below 1 %
    s = scenario.load("asymmetric", ["maneuver.c=0.05", "maneuver.post_s=1.0"])
    res = run(s, ("linear", "mujoco"))
    for a in ("px", "mx"):
        assert res.summary[f"tip_{a}_nrmse"] < 0.01, (a, res.summary[f"tip_{a}_nrmse"])


def test_non_collinear_arrays_linear_model_keeps_the_rotating_frame_terms():
    # arrays at 0 and 120 deg: the elastic modes gain the Coriolis coupling G_ee, the Euler-force
    # stiffness K_E and the centrifugal load Psi_c (docs/vehicle.md). On a gentle slew (1.6 % of
    # L) the chain and the linear model agree to 0.12 % per tip with them and 2.8 % without
    # (measured); 0.5 % sits between, above the 16-link chain's own error.
    s = scenario.load("two-arrays", ["appendages.mx.angle_deg=120.0", "maneuver.c=0.05", "maneuver.post_s=2.0"])
    res = run(s, ("linear", "mujoco"))
    for a in ("px", "mx"):
        assert res.summary[f"tip_{a}_nrmse"] < 0.005, (a, res.summary[f"tip_{a}_nrmse"])


def test_modes_of_a_vehicle_and_the_one_line_refusals(tmp_path):
    # mjslew modes: the vehicle chain's mass properties measured by MuJoCo equal the
    # scenario's (from model.vehicle), and the chain's calibrated modes its continuum's
    import subprocess
    import sys
    from mjslew.analysis.modes import modes_report
    s = scenario.load("asymmetric")
    rep = modes_report(s)
    assert rep["total_mass_kg"] == pytest.approx(s.total_mass, rel=1e-9)
    assert rep["inertia_cm_kg_m2"] == pytest.approx(s.inertia_cm, rel=1e-9)
    assert np.allclose(rep["mujoco_hz"], rep["continuum_hz"], rtol=3e-3)    # the 0.3 % bar
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "margins", "two-arrays-closed", "--out",
                        str(tmp_path / "m")], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "[[appendages]]" in r.stderr
    assert not (tmp_path / "m").exists()


def test_the_describe_your_spacecraft_example_flies(tmp_path):
    # the page's complete example is a working scenario (the docs cannot drift from the code)
    import re
    from pathlib import Path
    page = Path(__file__).resolve().parents[2] / "docs" / "describe-your-spacecraft.md"
    toml = re.findall(r"```toml\n(.*?)```", page.read_text(), re.S)[0]
    (tmp_path / "mine.toml").write_text(toml)
    s = scenario.load(str(tmp_path / "mine.toml"))
    assert s.is_vehicle and [a.name for a in s.vehicle.appendages] == ["px", "mx"]
    assert s.stations("actuators")[2] == (1, 2.0)            # "mx:1.0": appendage 2, s = L_mx
    res = run(s, ("linear",))
    assert res.summary["linear_valid"] and res.summary["linear"]["max_abs_tip_px_m"] > 0


def test_loop_keys_act_on_a_vehicle_loop():
    # [loop] effects wrap any controller: one step of measurement delay on the vehicle's
    # linear loop changes the flight (delayed by one physics step, the loop reacts later)
    # but keeps it bounded and mirror-symmetric; a seeded sensor noise is reproducible
    base = ["maneuver.post_s=0.5"]
    a = run(scenario.load("two-arrays-closed", base), ("linear",)).trajectories["linear"]
    b = run(scenario.load("two-arrays-closed", base + ["loop.delay_steps=1"]), ("linear",)).trajectories["linear"]
    pa, pb = np.asarray(a.meta["tips_m"]["px"]), np.asarray(b.meta["tips_m"]["px"])
    assert np.isfinite(pb).all() and 0 < np.max(np.abs(pb - pa)) < 0.5 * np.max(np.abs(pa))
    assert np.allclose(b.meta["tips_m"]["px"], b.meta["tips_m"]["mx"], rtol=0, atol=1e-9 * np.max(np.abs(pb)))
    n = ["loop.noise_angle=1e-5", "loop.seed=7"]
    c1 = run(scenario.load("two-arrays-closed", base + n), ("linear",)).trajectories["linear"]
    c2 = run(scenario.load("two-arrays-closed", base + n), ("linear",)).trajectories["linear"]
    assert c1.equals(c2) and not np.array_equal(np.asarray(c1.tip), np.asarray(a.tip))


@pytest.mark.parametrize("name", ["paper", "asymmetric"])
def test_both_plants_report_the_hub_centre_in_the_world_frame(name):
    # the undeformed mass centre sits at the world origin, so the hub centre starts at -c on
    # every plant (MuJoCo's slides measure a displacement from the hub body's position)
    s = scenario.load(name, ["maneuver.post_s=0.2"] + (["maneuver.tf=4.0"] if name == "paper" else []))
    res = run(s, ("linear", "mujoco"))
    c = np.asarray(s.cm, dtype=float)
    for p in ("linear", "mujoco"):
        assert np.allclose(res.trajectories[p].hub[0, :2], -c, rtol=0, atol=1e-9), p
