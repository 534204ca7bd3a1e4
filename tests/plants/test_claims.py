"""The committed claims table (docs/claims.md) is what the code computes now.

Every refactor must keep the published numbers: the closed-loop rows of docs/claims.md are
parsed and the runs regenerated here.  Tolerance: the table prints 3 significant digits, so a
number is reproduced when it agrees to half a unit in its 3rd digit (5e-3 relative) - far
above the round-off between machines (~1e-12), far below any physics change worth a claim.
The Fig. 7 MuJoCo divergence must happen at the printed time to its printed 4 decimals.
"""
import re
from pathlib import Path

import pytest

from mjslew import scenario
from mjslew.errors import SimulationError
from mjslew.run import run

CLAIMS = Path(__file__).resolve().parents[2] / "docs" / "claims.md"
PRINT_RTOL = 5e-3


def _rows():
    rows = {}
    for line in CLAIMS.read_text().splitlines():
        m = re.match(r"\| (paper-fig\d) \| (linear|mujoco) \| (.*)", line)
        if m:
            rows[(m.group(1), m.group(2))] = [c.strip() for c in m.group(3).split("|")]
    return rows


def _ft(cell):
    """'0.0249 ft (-1.8 %)' -> 0.0249: the number; MuJoCo cells carry their discretisation error."""
    return float(cell.split()[0])


@pytest.fixture(scope="module")
def rows():
    r = _rows()
    assert len(r) == 8, "the closed-loop table of docs/claims.md changed shape"
    return r


@pytest.mark.parametrize("name", ["paper-fig3", "paper-fig6", "paper-fig8"])
def test_closed_loop_rows_are_reproduced(rows, name, fig6_run):
    res = fig6_run[1] if name == "paper-fig6" else run(scenario.load(name))
    for plant in ("linear", "mujoco"):
        cells = rows[(name, plant)]
        sm = res.summary[plant]
        for cell, key in zip(cells[:3], ("tip_at_t1_ft", "tip_at_tf_ft", "max_abs_tip_ft")):
            assert sm[key] == pytest.approx(_ft(cell), rel=PRINT_RTOL), (name, plant, key)
        nrmse = float(cells[5].rstrip(" %")) / 100
        assert res.summary["tip_nrmse"] == pytest.approx(nrmse, rel=PRINT_RTOL * 2)   # 2-3 digits printed


def test_fig7_diverges_on_mujoco_at_the_published_time(rows):
    cell = rows[("paper-fig7", "mujoco")][0]
    t_pub = float(re.search(r"at t = ([0-9.]+) s", cell).group(1))
    with pytest.raises(SimulationError) as e:
        run(scenario.load("paper-fig7"), ("mujoco",))
    assert e.value.t == pytest.approx(t_pub, abs=5e-5)
    lin = run(scenario.load("paper-fig7"), ("linear",)).summary["linear"]
    assert lin["tip_at_tf_ft"] == pytest.approx(_ft(rows[("paper-fig7", "linear")][1]), rel=PRINT_RTOL)
