"""The per-run PNG plots drawn with Pillow (mjslew.analysis.pngplot)."""
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from mjslew.analysis import pngplot


@pytest.mark.parametrize("lo,hi", [(0.0, 10.0), (-0.071, 0.026), (-1e-7, 3e-7), (179.9, 180.3), (-5.0, -4.0)])
def test_nice_ticks_cover_the_range_at_a_round_step(lo, hi):
    t = pngplot.nice_ticks(lo, hi)
    assert 3 <= len(t) <= 11
    assert t[0] >= lo - 1e-12 * abs(hi - lo) and t[-1] <= hi + 1e-12 * abs(hi - lo)
    step = np.diff(t)
    assert np.allclose(step, step[0], rtol=1e-9)
    mant = step[0] / 10 ** np.floor(np.log10(step[0]))
    assert min(abs(mant - m) for m in (1, 2, 5, 10)) < 1e-9
    # fewer than two steps are left uncovered at either end
    assert t[0] - lo < 2 * step[0] and hi - t[-1] < 2 * step[0]


def _trajs(nan=False):
    t = np.linspace(0.0, 10.0, 1001)
    tip = 0.01 * np.sin(t)
    if nan:
        tip[500:] = np.nan                            # a run that failed half way
    mk = lambda k: SimpleNamespace(t=t, tip=k * tip, theta0=0.1 * t**2,  # noqa: E731
                                   hub=np.c_[t, t, 0.1 * t**2 + 1e-3 * k * np.sin(t)])
    return {"linear": mk(1.0), "mujoco": mk(1.2)}


def test_tip_and_hub_pngs_have_the_figure_size_and_both_plants(tmp_path):
    pngplot.tip_png(tmp_path / "tip.png", _trajs(), t1=2.5, tf=5.0, title="x")
    pngplot.hub_png(tmp_path / "hub.png", _trajs(), t1=2.5, tf=5.0, title="x")
    for name, size in (("tip.png", (840, 432)), ("hub.png", (840, 600))):
        im = np.asarray(Image.open(tmp_path / name).convert("RGB")).astype(int)
        assert im.shape[:2] == size[::-1]
        for rgb in pngplot.COLORS.values():           # each plant's line is drawn in its colour
            assert np.any(np.abs(im - np.array(rgb)).sum(axis=2) < 30), (name, rgb)


def test_a_line_is_drawn_where_its_data_are(tmp_path):
    # one horizontal series at y = 1 over [0, 1] and one at y = 0: the red line's rows lie
    # above the blue line's (image rows grow downwards), about 90 % of the panel apart
    x = np.linspace(0.0, 1.0, 50)
    s = [pngplot.Series(x, np.ones_like(x), (255, 0, 0)), pngplot.Series(x, np.zeros_like(x), (0, 0, 255))]
    pngplot.write_png(tmp_path / "p.png", [pngplot.Panel(s)], size_in=(4.0, 3.0))
    im = np.asarray(Image.open(tmp_path / "p.png").convert("RGB")).astype(int)
    red = np.flatnonzero(((im[..., 0] > 200) & (im[..., 1] < 60) & (im[..., 2] < 60)).any(axis=1))
    blue = np.flatnonzero(((im[..., 2] > 200) & (im[..., 0] < 60) & (im[..., 1] < 60)).any(axis=1))
    assert red.size and blue.size and red.max() < blue.min()


def test_non_finite_samples_break_the_line_without_failing(tmp_path):
    pngplot.tip_png(tmp_path / "tip.png", _trajs(nan=True), t1=2.5, tf=5.0)
    assert Image.open(tmp_path / "tip.png").size == (840, 432)
