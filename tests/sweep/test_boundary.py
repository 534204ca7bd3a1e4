"""The boundary finder (mjslew.sweep.boundary) against a dense grid of the same prediction,
its resumable rows, and the CLI's refusals.

Built-in sweep alpha-layout restricted to its iL/4 layout on the 16-link chain
(``mujoco.links = 16``: ~0.05-0.3 s a prediction once the designs are cached, ~0.3 s a
flight) instead of the 48-link default, to keep the file fast.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mjslew.sweep import boundary as bd
from mjslew.sweep import spec as specmod

KEY = "compensator.alpha"
TOL = 0.1                         # [1/s] on alpha: the stated tolerance of the search


@pytest.fixture(scope="module")
def sweep16():
    sp = specmod.load("alpha-layout")
    axes = tuple((k, v if k == KEY else v[:1]) for k, v in sp.axes)         # iL/4 only
    return dataclasses.replace(sp, axes=axes, fixed=tuple(sp.fixed) + (("mujoco.links", 16),))


@pytest.fixture(scope="module")
def found(sweep16, tmp_path_factory):
    out = tmp_path_factory.mktemp("b") / "out"
    return out, bd.find_boundaries(sweep16, KEY, out, tol=TOL, workers=0, fly=True)


def _dense(sweep16, lo, hi, criterion):
    """The first value of a dense grid (spacing TOL / 2) between lo and hi where the prediction is unstable."""
    axes = dict(sweep16.axes)
    combo = {k: v[0] for k, v in sweep16.axes if k != KEY}
    grid = np.arange(lo, hi + 1e-9, TOL / 2)
    for v in grid:
        p = bd._point(sweep16, KEY, float(v), combo, ())
        r = bd.predict({"scenario": p.scenario, "plants": ("mujoco",)})
        if r[f"rho.mujoco.{criterion}"] >= 1.0:
            return float(v), len(grid)
    return None, len(grid)


def test_boundary_matches_dense_grid_with_fewer_runs(sweep16, found):
    out, res = found
    rows = {(r["plant"], r["criterion"]): r for r in res["rows"]}
    # the linear plant holds over the whole axis (measured: radius 0.9957-0.9983)
    assert rows[("linear", "post")]["verdict"] == "stable throughout"
    for crit in ("post", "slew"):
        r = rows[("mujoco", crit)]
        assert r["verdict"] == "crossing" and r["direction"] == "stable->unstable"
        assert r["hi"] - r["lo"] <= TOL * (1 + 1e-9)
        # the dense grid over the sweep's bracketing values (8, 12) finds the first unstable
        # value inside the finder's bracket (to the dense grid's own spacing TOL / 2)
        v, n_dense = _dense(sweep16, 8.0, 12.0, crit)
        assert r["lo"] - TOL / 2 - 1e-9 <= v <= r["hi"] + TOL / 2 + 1e-9, (crit, v, r["lo"], r["hi"])
    # runs: the finder's predictions + flights against a dense flight grid over the range at TOL
    runs = res["predictions"] + res["flights"]
    assert res["dense_grid_equivalent"] >= 5 * runs, (runs, res["dense_grid_equivalent"])


def test_flights_confirm_post_boundary_and_flag_disagreement(found):
    """After t_f the post criterion is exact; the flight at its stable end diverges anyway
    (the frozen t0+ loop is unstable at alpha ~ 10.3: measured radius 1.016), and the row says
    so.  The slew criterion is conservative: both its ends fly without divergence."""
    _, res = found
    rows = {(r["plant"], r["criterion"]): r for r in res["rows"]}
    post, slew = rows[("mujoco", "post")], rows[("mujoco", "slew")]
    assert post["unstable_flight"] == "diverged"
    assert slew["stable_flight"] == "ok" and slew["stable_growth_per_s"] < 0
    assert slew["crossing"] < post["crossing"]
    # ln amplification of the frozen loops over the slew: 0 where both are stable, > 0 beyond
    assert slew["ln_amp_lo"] == 0.0 and slew["ln_amp_hi"] > 0.0
    for r in (post, slew):
        assert (r["confirmed"] is False) == ("DISAGREE" in r["note"])


def test_rows_durable_and_resumed(sweep16, found):
    out, res = found
    lines = (out / "boundary.jsonl").read_text().splitlines()
    assert len(lines) == res["predictions"] + res["flights"]
    assert all(json.loads(x)["hash"].startswith(("pred:", "fly:")) for x in lines)
    again = bd.find_boundaries(sweep16, KEY, out, tol=TOL, workers=0, fly=True)
    assert again["predictions"] == 0 and again["flights"] == 0          # every row reused
    assert [r["crossing"] for r in again["rows"]] == [r["crossing"] for r in res["rows"]]
    assert {"boundary.md", "boundary.json", "boundary.png", "boundary.jsonl"} <= {p.name for p in out.iterdir()}


def test_cli_refuses_bad_axis_and_tol(tmp_path, capsys):
    from mjslew.cli import main
    out = tmp_path / "o"
    assert main(["boundary", "alpha-layout", "--axis", "nope.key", "--out", str(out)]) == 2
    assert "--axis" in capsys.readouterr().err
    assert main(["boundary", "alpha-layout", "--axis", "actuators.positions", "--out", str(out)]) == 2
    assert "numeric" in capsys.readouterr().err
    assert main(["boundary", "alpha-layout", "--axis", KEY, "--tol", "-1", "--out", str(out)]) == 2
    assert "--tol" in capsys.readouterr().err
    assert not out.exists()


def test_killed_search_resumes_from_its_rows(sweep16, found, tmp_path):
    """A search killed mid-way (half its rows kept, the last one torn) recomputes only the
    missing rows and ends with the same brackets."""
    import shutil
    out, res = found
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    for name in ("boundary.md", "boundary.json", "boundary.png"):
        (cut / name).unlink()
    lines = (cut / "boundary.jsonl").read_text().splitlines(keepends=True)
    keep = len(lines) // 2
    (cut / "boundary.jsonl").write_text("".join(lines[:keep]) + lines[keep][: len(lines[keep]) // 2])
    again = bd.find_boundaries(sweep16, KEY, cut, tol=TOL, workers=0, fly=True)
    assert again["predictions"] + again["flights"] == len(lines) - keep
    assert [(r["lo"], r["hi"]) for r in again["rows"]] == [(r["lo"], r["hi"]) for r in res["rows"]]


def test_flights_on_a_dask_local_cluster_match_the_inline_ones(sweep16, found, tmp_path):
    """The bracket ends flown on a real Dask LocalCluster give the same rows as in-process
    flights: same crossings (the predictions do not depend on where flights run) and the same
    flight statuses and growth rates (bitwise: same inputs, same outputs)."""
    from mjslew.sweep.engine import DaskCluster
    _, res = found
    ex = DaskCluster(local=1)
    ex.connect()
    res2 = bd.find_boundaries(sweep16, KEY, tmp_path / "d", tol=TOL, workers=0, fly=True, executor=ex)
    key = lambda r: (r["plant"], r["criterion"])
    a, b = sorted(res["rows"], key=key), sorted(res2["rows"], key=key)
    assert [r["crossing"] for r in a] == [r["crossing"] for r in b]
    for ra, rb in zip(a, b):
        for k in ("stable_flight", "unstable_flight", "stable_growth_per_s", "confirmed"):
            assert ra.get(k) == rb.get(k) or (ra.get(k) != ra.get(k) and rb.get(k) != rb.get(k)), k
