"""``extends`` may name another TOML file, relative to the file that extends it: chains merge
in order (the nearer file wins), the c/tf rule treats everything extended as inherited, user
files in each resolve beside it, and a cycle, a missing file or a non-TOML name is one line."""

import pytest

from mjslew import scenario
from mjslew.errors import ScenarioError


def _w(p, text):
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return str(p)


def test_a_chain_of_files_merges_in_order(tmp_path):
    _w(tmp_path / "a.toml", 'extends = "paper"\n[maneuver]\npost_s = 0.3\nc = 0.4\n')
    b = _w(tmp_path / "sub" / "b.toml", 'extends = "../a.toml"\n[maneuver]\ntf = 8.0\n')
    s = scenario.load(b)
    paper = scenario.load("paper")
    assert s.maneuver.post_s == 0.3                      # from a.toml
    assert s.maneuver.duration == pytest.approx(8.0)     # b's tf replaces the inherited c
    assert s.beam == paper.beam and s.name == "b"


def test_a_user_file_in_an_extended_file_resolves_beside_that_file(tmp_path):
    _w(tmp_path / "lib" / "ctl.py", "import numpy as np\nclass Z:\n    def __init__(self, s, ctx):\n"
       "        self.n = ctx.inputs.size\n    def reset(self):\n        pass\n"
       "    def step(self, t, y):\n        return np.zeros(self.n)\n")
    _w(tmp_path / "lib" / "base.toml", 'extends = "paper"\n[controller]\nkind = "ctl.py:Z"\n')
    top = _w(tmp_path / "top.toml", 'extends = "lib/base.toml"\n')
    s = scenario.load(top)
    assert s.controller.kind == f"{tmp_path / 'lib' / 'ctl.py'}:Z"


@pytest.mark.parametrize("files,top,match", [
    ({"c.toml": 'extends = "c.toml"\n'}, "c.toml", "a cycle"),
    ({"d1.toml": 'extends = "d2.toml"\n', "d2.toml": 'extends = "d1.toml"\n'}, "d1.toml", "a cycle"),
    ({"e.toml": 'extends = "nope.toml"\n'}, "e.toml", "no such file"),
    ({"f.toml": 'extends = "notes.txt"\n'}, "f.toml", "or a TOML file"),
    ({"g.toml": "extends = 3\n"}, "g.toml", "must name a built-in scenario"),
])
def test_bad_extends_is_one_line(tmp_path, files, top, match):
    for n, t in files.items():
        _w(tmp_path / n, t)
    with pytest.raises(ScenarioError, match=match) as e:
        scenario.load(str(tmp_path / top))
    assert "\n" not in str(e.value)


def test_a_dict_extends_a_file_relative_to_the_working_directory(tmp_path, monkeypatch):
    _w(tmp_path / "a.toml", 'extends = "paper"\n[maneuver]\npost_s = 0.25\n')
    monkeypatch.chdir(tmp_path)
    s = scenario.load({"extends": "a.toml", "name": "d"})
    assert s.maneuver.post_s == 0.25 and s.name == "d"


def test_too_many_appendages_is_refused_before_the_model_is_built(tmp_path):
    # 40 appendages x 40 elements: the coupled eigen-solution alone took > 20 s (hunt: silent)
    import time
    text = 'extends = "asymmetric"\n' + "".join(
        f'[[appendages]]\nname = "a{i}"\nangle_deg = {i * 9.0}\nlength = 1.0\nrho = 1.0\nEI = 100.0\n'
        for i in range(40))
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError, match="appendages: 40 given, at most 16"):
        scenario.load(_w(tmp_path / "many.toml", text))
    assert time.perf_counter() - t0 < 30       # refused in validation, not after building anything
