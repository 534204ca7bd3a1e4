"""The sweep report as a reader sees it: Monte-Carlo tables give per-method median, IQR and
range (checked against quartiles worked out by hand), the spread plot's legends name the
methods, map cells carry labels only where they fit, and no colour bar collides with a panel.

Rows are synthetic (the report's input is rows; the physics of the numbers is not what is
tested here) and go through the report's own functions, figures drawn with Agg."""

from __future__ import annotations

import itertools
import re
from types import SimpleNamespace

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from mjslew.sweep import report  # noqa: E402

PRINTED = 1e-3      # report.md prints 4 significant digits: a relative error below 5e-4


def _spec(mode, keys, name="t"):
    return SimpleNamespace(name=name, description="", base="paper-fig6", plants=("linear", "mujoco"),
                           mode=mode, keys=tuple(keys), metric="")


def _monte_carlo_rows():
    """paper: k = 1..9 -> linear 1e-3 k ft, mujoco 2e-3 k; lqg: k = 1..10, its 10th row diverged on
    MuJoCo with a (stale) MuJoCo number that must not count."""
    rows = []
    for k in range(1, 10):
        rows.append({"controller.kind": "paper", "truth.EI_scale": 0.9 + 0.02 * k, "status": "ok",
                     "linear.residual_tip_rms_ft": 1e-3 * k, "mujoco.residual_tip_rms_ft": 2e-3 * k})
    for k in range(1, 11):
        bad = k == 10
        rows.append({"controller.kind": "lqg", "truth.EI_scale": 0.9 + 0.02 * k,
                     "status": "diverged" if bad else "ok", "failed_plant": "mujoco" if bad else None,
                     "linear.residual_tip_rms_ft": 0.1 * k, "mujoco.residual_tip_rms_ft": 50.0 if bad else 0.2 * k})
    return [r | {"point": i} for i, r in enumerate(rows)]


def _table(md: str) -> dict:
    """The per-method table of report.md: (method, plant) -> the row's cells."""
    sec = md.split("## Per-method spread", 1)[1].split("\n## ", 1)[0]
    out = {}
    for ln in sec.splitlines():
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0] not in ("method", "---"):
            out[(cells[0], cells[1])] = cells[2:]
    return out


def _pair(cell: str) -> tuple:
    a, b = cell.split("–")
    return float(a), float(b)


def test_monte_carlo_report_gives_median_iqr_and_range_per_method(tmp_path):
    sp = _spec("random", ["controller.kind", "truth.EI_scale"])
    report.write_report(sp, _monte_carlo_rows(), tmp_path)
    md = (tmp_path / "report.md").read_text()
    tab = _table(md)
    # quartiles by hand (linear interpolation at (n - 1) p): of 1..9 -> 3, 5, 7; of 1..10 ->
    # 3.25, 5.5, 7.75
    expect = {("paper", "linear"): ("9 / 9", 5e-3, (3e-3, 7e-3), (1e-3, 9e-3)),
              ("paper", "mujoco"): ("9 / 9", 10e-3, (6e-3, 14e-3), (2e-3, 18e-3)),
              ("lqg", "linear"): ("10 / 10", 0.55, (0.325, 0.775), (0.1, 1.0)),
              ("lqg", "mujoco"): ("9 / 10", 1.0, (0.6, 1.4), (0.2, 1.8))}     # the diverged row left out
    assert set(tab) == set(expect)
    for key, (n, med, iqr, rng) in expect.items():
        ok, c_med, c_iqr, c_rng = tab[key]
        assert ok == n, key
        assert float(c_med) == pytest.approx(med, rel=PRINTED), key
        assert _pair(c_iqr) == pytest.approx(iqr, rel=PRINTED), key
        assert _pair(c_rng) == pytest.approx(rng, rel=PRINTED), key
    assert (tmp_path / "spread.png").stat().st_size > 0 and "![spread](spread.png)" in md


def test_spread_and_scatter_legends_name_the_methods():
    sp = _spec("random", ["controller.kind", "truth.EI_scale"])
    rows = _monte_carlo_rows()
    mkeys = report._method_keys(sp, rows)
    assert mkeys == ["controller.kind"]                       # the numeric random key is not a method
    methods = report._uniq_methods(rows, mkeys)
    pm = report._plants_metric("mujoco.residual_tip_rms_ft", sp.plants)
    fig = report._spread_figure(sp, rows, pm, "mujoco.residual_tip_rms_ft", mkeys, methods)
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert legends == [["paper (9/9 ok)", "lqg (10/10 ok)"], ["paper (9/9 ok)", "lqg (9/10 ok)"]]
    # each box's median line sits at the table's median (the box is drawn from the same points)
    med_lines = [ln for ln in fig.axes[1].lines if ln.get_color() == "k"]
    assert [ln.get_ydata()[0] for ln in med_lines] == pytest.approx([10e-3, 1.0], rel=1e-12)
    matplotlib.pyplot.close(fig)


def _grid_rows(nx, ny, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for i, j in itertools.product(range(nx), range(ny)):
        v = float(10 ** rng.uniform(-3.5, 0))
        # layouts as the y axis: long tick labels, the ones that used to run into a colour bar
        rows.append({"point": len(rows), "compensator.alpha": 1.0 + i,
                     "actuators.positions": [round(0.1 + 0.01 * j, 3), 0.375, 0.625, 0.875],
                     "status": "ok" if (i + j) % 5 else "diverged", "failed_plant": "mujoco",
                     "linear.residual_tip_rms_ft": v, "mujoco.residual_tip_rms_ft": 1.3 * v, "tip_nrmse": v / 3})
    return rows


def _boxes_overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("nx, ny", [(6, 5), (40, 30)])
def test_map_labels_fit_their_cells_and_colour_bars_do_not_collide(nx, ny):
    sp = _spec("grid", ["compensator.alpha", "actuators.positions"])
    fig, sizes = report._map_figure(sp, _grid_rows(nx, ny), "mujoco.residual_tip_rms_ft")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    panels = fig.axes[:3]
    for ax, size in zip(panels, sizes):
        bb = ax.get_window_extent()
        cell_w, cell_h = bb.width / nx, bb.height / ny
        if nx * ny <= 30:
            assert report.LABEL_PT[0] <= size <= report.LABEL_PT[1]
            assert len(ax.texts) == nx * ny                          # every cell labelled
            for tx in ax.texts:
                e = tx.get_window_extent(renderer)
                assert e.width <= cell_w and e.height <= cell_h, tx.get_text()
        else:
            assert size == 0 and not ax.texts                        # 1200 cells: too small to label
        shown = [t for t in ax.get_xticklabels() if t.get_text()]
        assert len(shown) <= report.MAX_TICKS[0]
        ext = [t.get_window_extent(renderer) for t in shown]
        assert not any(_boxes_overlap(a, b) for a, b in zip(ext, ext[1:]))   # tick labels apart
    # panels and colour bars (each with its tick labels) never overlap one another
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    assert len(boxes) == 6
    for (i, a), (j, b) in itertools.combinations(enumerate(boxes), 2):
        assert not _boxes_overlap(a, b), (fig.axes[i].get_label(), fig.axes[j].get_label())
    matplotlib.pyplot.close(fig)


@pytest.mark.parametrize("v, text", [(0.00071, "7.1e-4"), (0.017, "0.017"), (1.1, "1.1"), (2.5e-5, "2.5e-5"),
                                     (0.001, "1e-3"), (123.0, "1.2e2")])
def test_cell_values_take_their_shortest_two_digit_form(v, text):
    assert report._short(v) == text
    assert float(text) == pytest.approx(v, rel=0.05)              # two significant digits
    assert re.fullmatch(r"[0-9.e-]+", text)
