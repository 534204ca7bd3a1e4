"""Scenario loading that loses nothing and refuses what makes a run meaningless (issue 18).

The c / tf layering rule, a BOM, the type of name / description, FILE.py:Name resolved relative
to the scenario file (in this process and in another one with another working directory), a
dict that extends a built-in, and the static loop checks (a delay as long as the run, a
saturation limit that zeroes every command).
"""
import math
import pickle
import subprocess
import sys
import textwrap

import pytest

from mjslew import scenario
from mjslew.errors import ScenarioError


def _write(p, text, bom=False):
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + textwrap.dedent(text).encode())
    return p


# ----------------------------------------------------------------------------------------------
# c and tf: give exactly one
# ----------------------------------------------------------------------------------------------

def test_both_c_and_tf_in_a_file_is_the_give_exactly_one_error(tmp_path):
    p = _write(tmp_path / "both.toml", 'extends = "paper"\n[maneuver]\nc = 0.3\ntf = 8.0\n')
    with pytest.raises(ScenarioError) as e:
        scenario.load(str(p))
    msg = str(e.value)
    assert msg.startswith("maneuver.c = 0.3") and "maneuver.tf = 8.0" in msg and "give exactly one" in msg
    assert "\n" not in msg and str(p) in msg


def test_one_in_the_file_and_one_by_set_is_the_error_naming_both(tmp_path):
    p = _write(tmp_path / "one.toml", 'extends = "paper"\n[maneuver]\ntf = 8.0\n')
    assert scenario.load(str(p)).maneuver.duration == 8.0          # tf replaces the inherited c
    with pytest.raises(ScenarioError, match=r"maneuver.c = 0.3 \(--set\), maneuver.tf = 8.0 \(.*one.toml\)"):
        scenario.load(str(p), ["maneuver.c=0.3"])
    # setting the other to 0 is how to switch
    s = scenario.load(str(p), ["maneuver.c=0.3", "maneuver.tf=0"])
    assert s.maneuver.accel == 0.3 and s.maneuver.duration == pytest.approx(2 * math.sqrt(math.pi / 0.3))
    # both by --set on a built-in: the user gave both
    with pytest.raises(ScenarioError, match="give exactly one"):
        scenario.load("paper", ["maneuver.c=0.3", "maneuver.tf=8"])
    # and in a dict
    with pytest.raises(ScenarioError, match=r"the scenario dict"):
        scenario.load({"extends": "paper", "maneuver": {"c": 0.3, "tf": 8.0}})


def test_an_explicit_key_replaces_the_inherited_alternative(tmp_path):
    # paper.toml gives c = 0.5: a tf in the file or by --set replaces it (not an error)
    p = _write(tmp_path / "tf.toml", 'extends = "paper"\n[maneuver]\ntf = 7.5\n')
    assert scenario.load(str(p)).maneuver.c == 0.0
    s = scenario.load("paper", ["maneuver.tf=7.5"])
    assert s.maneuver.c == 0.0 and s.maneuver.duration == 7.5
    # a later --set of the same key wins
    assert scenario.load(str(p), ["maneuver.tf=9"]).maneuver.duration == 9.0
    # a tool's replace= layer replaces even the user's own alternative
    s = scenario.load(str(p), replace=["maneuver.c=0.2"])
    assert s.maneuver.tf == 0.0 and s.maneuver.accel == 0.2
    # c = 0 next to tf is "derive c": allowed
    p0 = _write(tmp_path / "zero.toml", 'extends = "paper"\n[maneuver]\nc = 0.0\ntf = 7.5\n')
    assert scenario.load(str(p0)).maneuver.duration == 7.5
    # c and tf elsewhere (a controller's params) are not the maneuver's alternatives
    s = scenario.load("paper-fig6", ["controller.params={ c = 1.0, tf = 2.0 }"])
    assert s.controller.params == {"c": 1.0, "tf": 2.0}


# ----------------------------------------------------------------------------------------------
# BOM, name, description
# ----------------------------------------------------------------------------------------------

def test_a_bom_is_accepted(tmp_path):
    text = 'extends = "paper"\nname = "bom"\n[beam]\nEI = 250.0\n'
    a = scenario.load(str(_write(tmp_path / "a.toml", text, bom=True)))
    b = scenario.load(str(_write(tmp_path / "b.toml", text)))
    assert a == b and a.beam.EI == 250.0


@pytest.mark.parametrize("line, needle", [
    ("name = 3", "name = 3: must be a string"),
    ("name = [1, 2]", "name = [1, 2]: must be a string"),
    ('name = ""', "name = '': must be a non-empty single line"),
    ('name = "two\\nlines"', "name = 'two\\nlines': must be a non-empty single line"),
    ("description = 3.5", "description = 3.5: must be a string"),
    ("description = { a = 1 }", "description = {'a': 1}: must be a string"),
])
def test_name_and_description_are_type_checked(tmp_path, line, needle):
    p = _write(tmp_path / "n.toml", f'extends = "paper"\n{line}\n')
    with pytest.raises(ScenarioError) as e:
        scenario.load(str(p))
    assert str(e.value).startswith(needle) and "\n" not in str(e.value), str(e.value)


# ----------------------------------------------------------------------------------------------
# FILE.py:Name relative to the scenario file; a dict may extend
# ----------------------------------------------------------------------------------------------

CONTROLLER = '''
import numpy as np

class Zero:
    def __init__(self, n):
        self.n = n
    def reset(self):
        pass
    def step(self, t, y):
        return np.zeros(self.n)

def make(scenario, ctx):
    return Zero(ctx.inputs.size if hasattr(ctx.inputs, "size") else 3 + len(scenario.actuators.positions))
'''


def test_code_paths_resolve_relative_to_the_scenario_file(tmp_path, monkeypatch):
    proj = tmp_path / "proj"
    (proj / "ctl").mkdir(parents=True)
    (proj / "ctl" / "mine.py").write_text(CONTROLLER)
    p = _write(proj / "s.toml", 'extends = "paper-fig6"\n[controller]\nkind = "ctl/mine.py:make"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s = scenario.load(str(p))
    assert s.controller.kind == f"{(proj / 'ctl' / 'mine.py').resolve()}:make"
    from mjslew.controllers import resolve
    assert callable(resolve(s.controller.kind))
    # the same relative path by --set is from the working directory: not found there
    with pytest.raises(ScenarioError):
        resolve(scenario.load("paper-fig6", ["controller.kind=ctl/mine.py:make"]).controller.kind)
    # an absolute path and module:Name are left alone
    assert scenario.load(str(p), [f"controller.kind={proj}/ctl/mine.py:make"]).controller.kind \
        == f"{proj}/ctl/mine.py:make"
    assert scenario.load(str(p), ["controller.kind=pkg.mod:make"]).controller.kind == "pkg.mod:make"


def test_a_worker_in_another_directory_resolves_the_same_files(tmp_path):
    # the resolved scenario travels to a worker (pickled, as a process pool sends it) whose
    # working directory is elsewhere; the maneuver file and table are found there
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "accel.csv").write_text("t,accel\n0,0.5\n2.5066282746310002,-0.5\n5.0132565492620005,0\n")
    p = _write(proj / "s.toml", 'extends = "paper"\n[maneuver]\nkind = "table"\nfile = "accel.csv"\n')
    s = scenario.load(str(p))
    blob = tmp_path / "s.pkl"
    blob.write_bytes(pickle.dumps(s))
    other = tmp_path / "other"
    other.mkdir()
    code = ("import pickle, sys; from mjslew import maneuvers; "
            f"s = pickle.load(open({str(blob)!r}, 'rb')); m = maneuvers.from_scenario(s); "
            "print(repr(m.theta_f), m.tf)")
    r = subprocess.run([sys.executable, "-c", code], cwd=other, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    theta, tf = r.stdout.split()
    assert float(theta) == pytest.approx(math.pi, rel=1e-12) and float(tf) == 5.0132565492620005


def test_a_dict_may_extend_a_builtin():
    s = scenario.load({"extends": "paper", "name": "d", "beam": {"EI": 250.0}})
    paper = scenario.load("paper")
    assert s.beam.EI == 250.0 and s.beam.rho == paper.beam.rho and s.maneuver == paper.maneuver
    with pytest.raises(ScenarioError, match="extends = 'nope'"):
        scenario.load({"extends": "nope"})


def test_set_bare_words_may_be_paths():
    assert scenario.parse_override("maneuver.kind=my_slew.py:Slew") == (["maneuver", "kind"], "my_slew.py:Slew")
    with pytest.raises(ScenarioError, match="not a TOML literal"):
        scenario.parse_override("beam.EI=3 4")


# ----------------------------------------------------------------------------------------------
# static loop checks
# ----------------------------------------------------------------------------------------------

def test_a_loop_delay_as_long_as_the_run_is_refused():
    # paper-fig6: bang-bang t_f = 2 sqrt(pi / c); run = t_f + post_s; at dt = 1 ms
    base = ["mujoco.timestep=0.001", "maneuver.post_s=1.0"]
    s = scenario.load("paper-fig6", base)
    run_s = s.maneuver.duration + 1.0
    n = math.ceil(run_s / 0.001)
    with pytest.raises(ScenarioError) as e:
        scenario.load("paper-fig6", base + [f"loop.delay_steps={n}"])
    assert str(e.value).startswith(f"loop.delay_steps = {n}") and "never see a measurement" in str(e.value)
    scenario.load("paper-fig6", base + [f"loop.delay_steps={n - 2}"])       # shorter than the run: flies
    # with the automatic timestep the run length in steps is not known here: left to the run
    scenario.load("paper-fig6", ["maneuver.post_s=1.0", "loop.delay_steps=9000"])


def test_a_saturation_limit_that_zeroes_every_command_is_refused():
    s = scenario.load("paper-fig6")
    scale = s.inertia_cm * s.maneuver.accel            # the slew's own torque I_C c [N m]
    lim = scenario.SATURATION_MIN_FRACTION * scale
    with pytest.raises(ScenarioError, match=r"^loop.beam_torque_limit = .*clips every beam command"):
        scenario.load("paper-fig6", [f"loop.beam_torque_limit={0.5 * lim!r}"])
    assert scenario.load("paper-fig6", [f"loop.beam_torque_limit={2 * lim!r}"]).loop.beam_torque_limit == 2 * lim
    for bad in ("-1.0", "nan", "inf"):
        with pytest.raises(ScenarioError, match="loop.beam_torque_limit"):
            scenario.load("paper-fig6", [f"loop.beam_torque_limit={bad}"])
    assert scenario.load("paper-fig6", ["loop.beam_torque_limit=0"]).loop.beam_torque_limit == 0.0   # 0: none


def test_truth_scale_ranges_are_the_stated_ones():
    lo, hi = scenario.TRUTH_SCALE
    assert (lo, hi) == (0.5, 2.0)        # the README states this range
    for key in ("EI_scale", "rho_scale", "hub_inertia_scale"):
        scenario.load("paper", [f"truth.{key}={lo}"])
        scenario.load("paper", [f"truth.{key}={hi}"])
        for bad in (lo * 0.99, hi * 1.01):
            with pytest.raises(ScenarioError, match=f"truth.{key}"):
                scenario.load("paper", [f"truth.{key}={bad}"])
    # zeta_scale: >= 0 with beam.zeta x scale < 1 (paper: zeta = 0.01 -> scale < 100)
    scenario.load("paper", ["truth.zeta_scale=0"])
    scenario.load("paper", ["truth.zeta_scale=99"])
    for bad in ("-0.1", "100"):
        with pytest.raises(ScenarioError, match="truth.zeta_scale"):
            scenario.load("paper", [f"truth.zeta_scale={bad}"])


def test_user_files_lists_what_a_run_reads(tmp_path):
    (tmp_path / "ctl.py").write_text(CONTROLLER)
    (tmp_path / "accel.csv").write_text("t,accel\n0,0.5\n2.5066282746310002,-0.5\n5.0132565492620005,0\n")
    p = _write(tmp_path / "s.toml", '''
        extends = "paper-fig6"
        [controller]
        kind = "ctl.py:make"
        [maneuver]
        kind = "table"
        file = "accel.csv"
        ''')
    s = scenario.load(str(p))
    assert scenario.user_files(s) == (str((tmp_path / "ctl.py").resolve()), str((tmp_path / "accel.csv").resolve()))
    assert scenario.user_files(scenario.load("paper-fig6")) == ()
