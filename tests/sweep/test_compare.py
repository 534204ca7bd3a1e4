"""``mjslew compare``: methods on both plants, the band, the table, bad input."""

import pytest

from mjslew.cli import main
from mjslew.sweep import compare, engine


def test_compare_table_band_and_resume(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", "paper-fig6", "--set", "maneuver.post_s=1", "--set", "mujoco.links=16", "--methods", "bang-bang,paper compensator",
            "--band", "0.1", "--out", str(out), "--workers", "2", "--quiet"]
    assert main(args) == 0
    md = (out / "compare.md").read_text()
    assert (out / "compare.png").stat().st_size > 10_000
    rows = {(r["method"], r["truth.EI_scale"]): r for r in
            engine.ResultsFile(out / "results.jsonl").rows()}
    assert set(rows) == {(m, e) for m in ("bang-bang", "paper compensator") for e in (0.9, 1.0, 1.1)}
    bb, pc = rows[("bang-bang", 1.0)], rows[("paper compensator", 1.0)]
    for p in ("linear", "mujoco"):
        # at the paper's c = 0.5 rad/s^2 the unshaped slew leaves ~2.5 ft of residual tip RMS and
        # the compensator ~0.005 ft (README); a factor 10 is a margin no tuning noise can cross
        assert pc[f"{p}.residual_tip_rms_ft"] * 10 < bb[f"{p}.residual_tip_rms_ft"]
        assert bb[f"{p}.peak_beam_torque_Nm"] == 0.0          # open loop: no beam torque at all
    # the band moved the truth plant only: the nominal linear plant is the same in all three
    assert rows[("bang-bang", 0.9)]["linear.tip_at_tf_ft"] == bb["linear.tip_at_tf_ft"]
    assert rows[("bang-bang", 0.9)]["mujoco.tip_at_tf_ft"] != bb["mujoco.tip_at_tf_ft"]
    assert "| paper compensator | mujoco |" in md and "–" in md
    assert main(args) == 0                                      # resumed: nothing recomputed
    assert len(engine.ResultsFile(out / "results.jsonl").rows()) == 6


def test_compare_bad_input(tmp_path, capsys):
    for extra, needle in ((["--methods", "PID"], "--methods 'PID'"), (["--band", "0.9"], "--band")):
        assert main(["compare", "paper-fig6", "--out", str(tmp_path / "x"), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err
    assert not (tmp_path / "x").exists()
    with pytest.raises(Exception):
        compare.points("paper-fig6", ["compensator.alpha=-1"])


def test_compare_refuses_a_scenario_controller_it_cannot_load_before_work(tmp_path, capsys):
    (tmp_path / "ctl.py").write_text("class X:\n    pass\n")
    for kind, needle in (("nothere.py:X", "no such file"), ("ctl.py:Y", "has no 'Y'")):
        scen = tmp_path / "s.toml"
        scen.write_text(f'extends = "paper-fig6"\n[controller]\nkind = "{kind}"\n')
        out = tmp_path / "o"
        assert main(["compare", str(scen), "--out", str(out), "--band", "0"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "(scenario)" in err and needle in err, err
        assert not out.exists()
