"""Your own slew: maneuver.kind = "table" (a CSV of Omega0') and FILE.py:Name / module:Name classes.

Truth: the closed forms of the built-in bang-bang (eq. 10) - a table of its three rows must fly
both plants identically, to round-off - and exact integrals of piecewise polynomials.
"""
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mjslew import maneuvers, scenario
from mjslew.errors import EXIT, ScenarioError, UserCodeError
from mjslew.maneuvers import table as tablemod
from mjslew.maneuvers.table import write_table

SHORT = ["maneuver.post_s=0.5", "model.n_modes=3", "compensator.n_modeled=3", "compensator.n_controlled=2"]


def _bb_table(tmp_path, s=None, name="bb.csv"):
    bb = maneuvers.from_scenario(s or scenario.load("paper"))
    p = tmp_path / name
    write_table(p, bb.switch_times, [bb.c, -bb.c, 0.0])
    return bb, p


def _scenario_file(tmp_path, body, name="mine.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


# ----------------------------------------------------------------------------------------------
# the table: exact integration, validation
# ----------------------------------------------------------------------------------------------

def test_bang_bang_table_equals_the_closed_form_to_round_off(tmp_path, monkeypatch):
    bb, _ = _bb_table(tmp_path)
    sub = tmp_path / "sub"
    sub.mkdir()
    _bb_table(sub)
    p = _scenario_file(sub, 'extends = "paper"\n[maneuver]\nkind = "table"\nfile = "bb.csv"\n')
    monkeypatch.chdir(tmp_path)              # the file is found next to the scenario, not in the cwd
    s = scenario.load(str(p))
    assert s.maneuver.file == str((sub / "bb.csv").resolve())
    man = maneuvers.from_scenario(s)
    assert man.switch_times == bb.switch_times and man.piecewise_constant_accel
    t = np.linspace(-1.0, bb.tf + 2.0, 200001)
    # round-off of the cumulative sums: a few ulps of theta_f = pi and of c t_f
    assert np.max(np.abs(man.angle(t) - bb.angle(t))) < 1e-14 * math.pi * 10
    assert np.max(np.abs(man.rate(t) - bb.rate(t))) < 1e-14 * bb.c * bb.tf * 10
    assert np.array_equal(man.accel(t), bb.accel(t))
    assert man.theta_f == pytest.approx(math.pi, rel=1e-15 * 4)
    # theta_f is what the table integrates to; c and duration follow from it
    assert s.maneuver.angle_deg == pytest.approx(180.0, rel=1e-15 * 4)
    assert s.maneuver.accel == bb.c and s.maneuver.duration == bb.duration
    for tt in list(bb.switch_times) + [0.3, 3.1]:
        assert man.scalars(tt) == pytest.approx(bb.scalars(tt), rel=1e-14, abs=1e-15)


def test_linear_interpolation_integrates_exactly(tmp_path):
    # a triangle pulse up, a triangle down: Omega0' = a t / T1 on [0, T1), then the mirror
    # image; closed forms: Omega0(T1) = a T1 / 2, theta0(T1) = a T1^2 / 6 (int of a t^2 / (2 T1))
    a, T1 = 0.4, 2.0
    p = tmp_path / "tri.csv"
    p.write_text(f"accel,t\n0,0\n{a},{T1}\n0,{2 * T1}\n{-a},{3 * T1}\n0,{4 * T1}\n")   # columns either order
    tab = tablemod.read_table(str(p), "linear")
    assert not tab.piecewise_constant_accel
    assert tab.rate(T1) == pytest.approx(a * T1 / 2, rel=1e-15 * 4)
    # theta at 2 T1: rising half a T1^2/6 + (a T1/2) T1 + falling half (a T1^2/2 - a T1^2/6)
    assert tab.angle(2 * T1) == pytest.approx(a * T1**2, rel=1e-15 * 8)
    assert tab.theta_f == pytest.approx(2 * a * T1**2, rel=1e-15 * 8)
    assert tab.end_rate == pytest.approx(0.0, abs=1e-15)
    # rate is the integral of accel (fine trapezoid: error h^2 ~ 1e-10 of the peak)
    t = np.linspace(0, 4 * T1, 40001)
    acc = tab.accel(t)
    rate = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(t))])
    assert np.max(np.abs(rate - tab.rate(t))) < 1e-8 * tab.peak_rate
    w, acc1 = tab.scalars(0.5 * T1)
    assert (w, acc1) == pytest.approx((a * T1 / 8, a / 2), rel=1e-14)
    # the peak rate of a linear table is inside a piece: Omega0' = 0 at 2 T1 (a breakpoint) here
    assert tab.peak_rate == pytest.approx(a * T1, rel=1e-14)


@pytest.mark.parametrize("text, needle", [
    ("time,accel\n0,1\n1,0\n", "line 1 (header)"),
    ("t,accel,x\n0,1,2\n1,0,0\n", "line 1 (header)"),
    ("t,accel\n0,1\n1,-1\n1,0\n", "row 3 (line 4): t = 1.0 s is not after"),
    ("t,accel\n0,1\n0.5,nan\n2,0\n", "row 2 (line 3): accel = 'nan'"),
    ("t,accel\n0,1\n0.5,abc\n2,0\n", "row 2 (line 3): accel = 'abc' is not a number"),
    ("t,accel\n0,1\n# comment\n0.5\n2,0\n", "row 2 (line 4): 1 values"),
    ("t,accel\n0,1\n1,-1\n2,0.5\n", "row 3 (line 4, t = 2.0 s): accel = 0.5"),
    ("t,accel\n0,1\n1,-0.5\n2,0\n", "row 3 (line 4, t = 2.0 s): the table ends at Omega0 = 0.5"),
    ("t,accel\n-1,1\n1,-1\n3,0\n", "row 1 (line 2): t = -1.0 s"),
    ("t,accel\n0,1\n", "1 row(s)"),
    ("", "empty"),
    ("t,accel\n0,0\n1,0\n", "integrates to theta_f = 0"),
])
def test_bad_tables_are_one_line_naming_the_row(tmp_path, text, needle):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ScenarioError) as e:
        scenario.load("paper", ["maneuver.kind=table", f"maneuver.file={p}"])
    msg = str(e.value)
    assert msg.startswith("maneuver.file") and "\n" not in msg and needle in msg, msg


def test_table_rest_tolerance_is_the_stated_one(tmp_path):
    # ends at Omega0 = eps x peak: accepted just below REST_RTOL, refused just above
    for f, ok in ((0.5, True), (2.0, False)):
        d = f * tablemod.REST_RTOL
        p = tmp_path / f"r{f}.csv"
        p.write_text(f"t,accel\n0,1\n1,-1\n{2 - d!r},0\n")
        if ok:
            tablemod.read_table(str(p))
        else:
            with pytest.raises(ScenarioError, match="not at rest"):
                tablemod.read_table(str(p))


def test_table_key_rules(tmp_path, monkeypatch):
    _, p = _bb_table(tmp_path)
    monkeypatch.chdir(tmp_path)
    base = ["maneuver.kind=table", "maneuver.file=bb.csv"]
    s = scenario.load("paper", base)                         # inherited c and angle dropped
    assert s.maneuver.c == 0 and s.maneuver.file == str(p.resolve())
    # an angle that agrees is kept; one that does not is refused with the table's
    assert scenario.load("paper", base + ["maneuver.angle_deg=180.0000001"]).maneuver.angle_deg == 180.0000001
    with pytest.raises(ScenarioError, match=r"maneuver.angle_deg = 90.0: the table .* integrates to 180 deg"):
        scenario.load("paper", base + ["maneuver.angle_deg=90"])
    with pytest.raises(ScenarioError, match=r"^maneuver.c = 0.3: not used by maneuver.kind = 'table'"):
        scenario.load("paper", base + ["maneuver.c=0.3"])
    for over, needle in ((["maneuver.kind=table"], "needs a CSV file"),
                         (["maneuver.kind=table", "maneuver.file=nope.csv"], "no such file"),
                         (["maneuver.kind=table", f"maneuver.file={tmp_path}"], "is a directory"),
                         (base + ["maneuver.interpolation=cubic"], "maneuver.interpolation = 'cubic'"),
                         (["maneuver.file=bb.csv"], "read only by maneuver.kind = 'table'")):
        with pytest.raises(ScenarioError, match=needle):
            scenario.load("paper", over)
    # show round-trips a table scenario (absolute path, the table's angle)
    assert scenario.load(s.to_dict()) == s
    # the new keys stay out of to_dict() at their defaults (show output, sweep hashes unchanged)
    assert set(scenario.load("paper").to_dict()["maneuver"]) == {"kind", "angle_deg", "c", "tf", "post_s",
                                                                  "shaper_modes", "ei_tolerance"}


def test_table_flies_both_plants_like_the_bang_bang_to_round_off(tmp_path):
    from mjslew.run import run
    s_bb = scenario.load("paper", SHORT)
    _, p = _bb_table(tmp_path, s_bb)
    s_tab = scenario.load("paper", SHORT + ["maneuver.kind=table", f"maneuver.file={p}"])
    r_bb = run(s_bb, ("linear", "mujoco"))
    r_tab = run(s_tab, ("linear", "mujoco"))
    for plant in ("linear", "mujoco"):
        a, b = r_bb.trajectories[plant], r_tab.trajectories[plant]
        assert a.meta["dt"] == b.meta["dt"]
        scale = float(np.max(np.abs(a.tip)))
        assert scale > 1e-3                                        # a real deflection to compare
        # round-off: rate formulas differ by an ulp of c t_f (2e-16 rel); 1e-10 of the peak tip
        # leaves room for its growth over ~2000 steps, and a one-step shift of a switch is 1e-2
        assert np.max(np.abs(a.tip - b.tip)) < 1e-10 * scale, plant
        assert np.max(np.abs(a.controls - b.controls)) < 1e-10 * np.max(np.abs(a.controls)), plant
        assert np.max(np.abs(a.theta0 - b.theta0)) < 1e-13, plant
    assert r_tab.trajectories["linear"].meta.get("compiled_fallback") is None


# ----------------------------------------------------------------------------------------------
# FILE.py:Name, module:Name
# ----------------------------------------------------------------------------------------------

USER = '''
import math
import numpy as np

class Versine:
    """A rest-to-rest slew: Omega0' = s c sin(2 pi t / T) on [0, T)."""
    piecewise_constant_accel = False

    def __init__(self, theta_f, T):
        self.theta_f, self.t0, self.tf, self.duration = theta_f, 0.0, T, T
        self.switch_times = (0.0, T)
        self.c = 2 * math.pi * theta_f / T**2

    @classmethod
    def from_scenario(cls, s):
        return cls(s.maneuver.theta_f, float(s.maneuver.params.get("T", 6.0)))

    def _on(self, t):
        return (t >= self.t0) & (t < self.tf)

    def accel(self, t):
        t = np.asarray(t, dtype=float)
        return np.where(self._on(t), self.c * np.sin(2 * np.pi * t / self.tf), 0.0)

    def rate(self, t):
        t = np.asarray(t, dtype=float)
        k = 2 * np.pi / self.tf
        return np.where(self._on(t), self.c / k * (1 - np.cos(k * t)), 0.0)

    def angle(self, t):
        t = np.asarray(t, dtype=float)
        k = 2 * np.pi / self.tf
        th = self.c / k * (t - np.sin(k * t) / k)
        return np.where(t >= self.tf, self.theta_f, np.where(t < 0, 0.0, th))

    def scalars(self, t):
        return float(self.rate(t)), float(self.accel(t))
'''


def _user_file(tmp_path, body=USER, name="slews.py"):
    p = tmp_path / name
    p.write_text(body)
    return p


def test_user_maneuver_from_a_file_next_to_the_scenario(tmp_path, monkeypatch):
    d = tmp_path / "proj"
    d.mkdir()
    _user_file(d)
    sc = _scenario_file(d, 'extends = "paper"\n[maneuver]\nkind = "slews.py:Versine"\nparams = { T = 8.0 }\n')
    monkeypatch.chdir(tmp_path)
    s = scenario.load(str(sc))
    assert s.maneuver.kind == f"{(d / 'slews.py').resolve()}:Versine"
    man = maneuvers.from_scenario(s)
    assert man.tf == 8.0 and man.theta_f == pytest.approx(math.pi)
    assert man.angle(8.0) == pytest.approx(math.pi) and man.rate(8.0) == 0.0
    assert isinstance(man, maneuvers.Maneuver)
    # the same by --set, relative to the working directory
    monkeypatch.chdir(d)
    s2 = scenario.load("paper", ["maneuver.kind=slews.py:Versine"])
    assert s2.maneuver.kind == s.maneuver.kind
    # and as module:Name
    monkeypatch.syspath_prepend(str(d))
    s3 = scenario.load("paper", ["maneuver.kind=slews:Versine"])
    assert maneuvers.from_scenario(s3).tf == 6.0


def test_user_maneuver_flies_both_plants(tmp_path):
    from mjslew.run import run
    p = _user_file(tmp_path)
    s = scenario.load("paper", SHORT + [f"maneuver.kind={p}:Versine", "maneuver.params={ T = 8.0 }"])
    r = run(s, ("linear", "mujoco"))
    # the commanded angle is the user's closed form on both plants
    for plant in ("linear", "mujoco"):
        tr = r.trajectories[plant]
        assert tr.theta0[-1] == pytest.approx(math.pi, rel=1e-12)
    assert r.summary["tip_nrmse"] < 0.05


_BROKEN = {
    # what the mutation does to USER -> what the one-line error must say
    "not rest-to-rest": (("(1 - np.cos(k * t))", "(1 - np.cos(0.5 * k * t))"), "Versine.rate"),
    "never reaches theta_f": (("th = self.c / k * (t - np.sin(k * t) / k)",
                               "th = 0.9 * self.c / k * (t - np.sin(k * t) / k)"), "Versine.angle"),
    "rate is not the integral": (("self.c / k * (1 - np.cos(k * t))", "2 * self.c / k * (1 - np.cos(k * t))"),
                                 "Versine.rate"),
    "switch times descending": (("self.switch_times = (0.0, T)", "self.switch_times = (T, 0.0)"),
                                "Versine.switch_times"),
    "wrong shape": (("return np.where(self._on(t), self.c * np.sin(2 * np.pi * t / self.tf), 0.0)",
                     "return 1.0"), "Versine.accel"),
    "complex": (("return np.where(self._on(t), self.c * np.sin(2 * np.pi * t / self.tf), 0.0)",
                 "return np.where(self._on(t), self.c * np.sin(2 * np.pi * t / self.tf), 0.0) + 0j"),
                "Versine.accel: returned dtype complex"),
    "scalars disagree": (("return float(self.rate(t)), float(self.accel(t))",
                          "return float(self.rate(t)), -float(self.accel(t))"), "Versine.scalars"),
    "scalars None": (("return float(self.rate(t)), float(self.accel(t))", "return None"), "Versine.scalars"),
    "raises": (("return cls(s.maneuver.theta_f", "raise RuntimeError('boom'); return cls(s.maneuver.theta_f"),
               "Versine.from_scenario: RuntimeError: boom"),
    "SystemExit": (("return cls(s.maneuver.theta_f", "raise SystemExit(3); return cls(s.maneuver.theta_f"),
                   "Versine.from_scenario: SystemExit"),
    "import fails": (("import math", "import math\nraise ImportError('no numpy\\nhere')"),
                     ".py.import: ImportError: no numpy here"),        # the user's newline joined
    "NaN": (("return np.where(t >= self.tf, self.theta_f,", "return np.where(t >= self.tf, np.nan,"),
            "Versine.angle at t = 6.0000 s: returned nan"),
    "claims piecewise constant": (("piecewise_constant_accel = False", "piecewise_constant_accel = True"),
                                  "Versine.piecewise_constant_accel: is True, but"),
}


@pytest.mark.parametrize("case", list(_BROKEN))
def test_broken_user_maneuvers_are_one_line_naming_the_class(tmp_path, case):
    (old, new), needle = _BROKEN[case]
    assert old in USER
    p = _user_file(tmp_path, USER.replace(old, new), name=f"s_{abs(hash(case))}.py")
    s = scenario.load("paper", [f"maneuver.kind={p}:Versine"])
    with pytest.raises(UserCodeError) as e:
        maneuvers.from_scenario(s)
    msg = str(e.value)
    assert "\n" not in msg and needle in msg, msg


def test_the_unbroken_user_maneuver_passes_every_check(tmp_path):
    p = _user_file(tmp_path)
    man = maneuvers.from_scenario(scenario.load("paper", [f"maneuver.kind={p}:Versine"]))
    assert man.owner == "Versine" and man.switch_times == (0.0, 6.0)


@pytest.mark.parametrize("kind, needle", [
    ("nosuch.py:X", "no such file"),
    ("slews.py:Nope", "has no 'Nope'"),
    ("slews.py:", "expected FILE.py:Name"),
    ("no_such_module_xyz:X", "maneuver.kind = 'no_such_module_xyz:X'"),
    ("not-a-kind", "must be one of"),
])
def test_bad_user_kinds(tmp_path, monkeypatch, kind, needle):
    _user_file(tmp_path)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as e:
        s = scenario.load("paper", [f"maneuver.kind={kind}"])
        maneuvers.from_scenario(s)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_cli_user_maneuver_failure_is_exit_5_one_line(tmp_path):
    p = _user_file(tmp_path, USER.replace("(1 - np.cos(k * t))", "(1 - np.cos(0.5 * k * t))"))
    r = subprocess.run([sys.executable, "-m", "mjslew.cli", "run", "paper", "--set",
                        f"maneuver.kind={p}:Versine", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == EXIT["user_code"], r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr and "Versine.rate" in r.stderr
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------------------------
# the built-ins through the same protocol checks; the many-impulse shaper; cost estimates
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["bang-bang", "zv", "zvd", "ei", "time-optimal", "time-optimal-robust", "smooth"])
def test_every_builtin_passes_the_user_maneuver_checks(kind):
    # an independent check of each built-in: rest to rest, rate = int accel, angle = int rate,
    # scalars == (rate, accel) at every switch time (right-continuous) and inside, and the
    # piecewise-constant claim verified by the linear plant's accel_table
    from mjslew.maneuvers.user import check
    s = scenario.load("paper", [f"maneuver.kind={kind}", "maneuver.shaper_modes=[1,2]"])
    man = maneuvers.from_scenario(s)
    checked = check(man, owner=kind)
    assert checked.switch_times == tuple(float(x) for x in man.switch_times)


@pytest.mark.parametrize("kind", ["time-optimal", "time-optimal-robust"])
def test_time_optimal_scalars_at_a_switch_time_are_right_continuous(kind):
    s = scenario.load("paper", [f"maneuver.kind={kind}", "maneuver.shaper_modes=[1,2]"])
    man = maneuvers.from_scenario(s)
    c = man.c
    eps = 1e-9                                             # [s]: far above an ulp of t ~ 5 s (1e-15)
    interior = man.switch_times[1:-1]
    assert len(interior) >= 3
    for k, tk in enumerate(man.switch_times):
        w, a = man.scalars(tk)
        assert (w, a) == pytest.approx((float(man.rate(tk)), float(man.accel(tk))), rel=1e-13, abs=1e-15)
        assert a == float(man.accel(tk + eps))             # the value after the switch ...
        if tk in interior:
            assert a != float(man.accel(tk - eps))         # ... not the one before
            assert abs(a) == pytest.approx(c, rel=1e-12)
            # the rate is continuous through the switch (within c eps)
            assert abs(w - man.scalars(tk - eps)[0]) <= 1.01 * c * eps
    assert man.scalars(man.tf) == (0.0, 0.0)


def test_many_impulse_shaper_is_tabulated_equal_to_its_sums():
    from mjslew.maneuvers import shaped
    s = scenario.load("paper", ["maneuver.kind=zvd", "maneuver.shaper_modes=[1,2,3,4]"])
    man = maneuvers.from_scenario(s)
    assert len(man.amplitudes) == 81 > shaped.SUM_MAX_IMPULSES and man._tab is not None
    assert maneuvers.from_scenario(scenario.load("paper", ["maneuver.kind=zvd",
                                                           "maneuver.shaper_modes=[1,2]"]))._tab is None
    # away from the switch times (exactly at one, which impulses have switched is an ulp of t)
    sw = np.asarray(man.switch_times)
    t = np.random.default_rng(1).uniform(-0.5, man.tf + 0.5, 5000)
    t = t[np.min(np.abs(t[:, None] - sw[None, :]), axis=1) > 1e-9]
    for f, scale in (("angle", math.pi), ("rate", man.c * man.tf), ("accel", man.c)):
        tab = getattr(man, f)(t)
        ref = man._sum(getattr(man.base, f), t)
        assert np.max(np.abs(tab - ref)) < 1e-13 * scale, f     # a few ulps of the 81-term sums
    for tt in t[:50]:
        w, a = man.scalars(float(tt))
        assert w == pytest.approx(float(man._sum(man.base.rate, tt)), abs=1e-13 * man.c * man.tf)
        assert a == pytest.approx(float(man._sum(man.base.accel, tt)), abs=1e-13 * man.c)
    # the tabulated command still passes the protocol checks (rest to rest, integrals, scalars)
    from mjslew.maneuvers.user import check
    check(man, owner="zvd")


def test_cost_estimates_say_which_designs_are_long():
    from mjslew.maneuvers import estimate_cost
    def est(kind, m):
        return estimate_cost(scenario.load("paper", [f"maneuver.kind={kind}",
                                                     f"maneuver.shaper_modes={list(range(1, m + 1))}"]))
    assert est("bang-bang", 1) == 0.0 and est("smooth", 1) == 0.0          # closed forms
    # the model grows with the designed modes and the robust conditions
    for kind in ("time-optimal", "time-optimal-robust"):
        costs = [est(kind, m) for m in range(1, 8)]
        assert all(b > a for a, b in zip(costs, costs[1:])), costs
    assert est("time-optimal-robust", 7) > est("time-optimal", 7) > 5.0    # measured 100 s and 13 s
    assert est("time-optimal", 2) < 0.5                                     # measured 0.1 s
    # the many-mode shaper is tabulated, no longer long (measured: 0.3 s for ZVD on modes 1-7)
    assert est("zvd", 7) < 1.0


def test_linear_table_flies_both_plants_through_the_general_path(tmp_path):
    # a trapezoid-free "triangle" slew: Omega0' ramps 0 -> a -> 0 -> -a -> 0 over 4 T1; the
    # linear plant takes the sampled (not piecewise-constant) path and says so; both plants
    # command the table's angle, which is 2 a T1^2 (test_linear_interpolation_integrates_exactly)
    from mjslew.run import run
    a, T1 = 0.25, 1.5
    p = tmp_path / "tri.csv"
    p.write_text(f"t,accel\n0,0\n{T1},{a}\n{2 * T1},0\n{3 * T1},{-a}\n{4 * T1},0\n")
    s = scenario.load("paper", SHORT + ["maneuver.kind=table", f"maneuver.file={p}",
                                        "maneuver.interpolation=linear"])
    assert s.maneuver.angle_deg == pytest.approx(math.degrees(2 * a * T1**2), rel=1e-14)
    r = run(s, ("linear", "mujoco"))
    for plant in ("linear", "mujoco"):
        assert r.trajectories[plant].theta0[-1] == pytest.approx(2 * a * T1**2, rel=1e-12), plant
    assert "not constant between its switch times" in r.trajectories["linear"].meta["compiled_fallback"]
    assert r.summary["tip_nrmse"] < 0.05          # the plants agree on this gentle slew


def test_entry_point_maneuver_is_found_by_name(tmp_path, monkeypatch):
    # a real distribution on sys.path (dist-info with entry_points.txt), found by importlib.metadata
    from mjslew import registry
    _user_file(tmp_path, name="ep_slews.py")
    di = tmp_path / "ep_slews-0.1.dist-info"
    di.mkdir()
    (di / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-slews\nVersion: 0.1\n")
    (di / "entry_points.txt").write_text("[mjslew.maneuvers]\nmy-versine = ep_slews:Versine\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry._entry_points.cache_clear()
    try:
        assert "my-versine" in maneuvers.kinds()
        s = scenario.load("paper", ["maneuver.kind=my-versine", "maneuver.params={ T = 7.0 }"])
        man = maneuvers.from_scenario(s)
        assert man.owner == "Versine" and man.tf == 7.0
        with pytest.raises(ScenarioError, match="must be one of"):
            scenario.load("paper", ["maneuver.kind=my-versine-2"])
    finally:
        registry._entry_points.cache_clear()
