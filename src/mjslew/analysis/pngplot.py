"""Line plots written straight to PNG with Pillow: the two plots every run leaves (tip, hub).

A fresh ``mjslew run`` spent ~0.6 s of its ~2.7 s in matplotlib (import ~0.4 s, two figures
drawn twice each for ``bbox_inches="tight"``); these plots need only lines, a grid, ticks,
a legend and text, which Pillow draws in ~50 ms with its import.  The figures of the paper
(:mod:`mjslew.analysis.plots`, matplotlib) are unchanged.

Drawing is done at ``SUPERSAMPLE`` times the output size and reduced (box filter), which
anti-aliases lines and text.  Sizes are given as matplotlib's: inches at ``DPI``, line
widths and font sizes in points.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjslew.io import atomic_path
from mjslew.units import m_to_ft

__all__ = ["Series", "Panel", "write_png", "tip_png", "hub_png", "nice_ticks"]

DPI = 120
SUPERSAMPLE = 3
COLORS = {"linear": (31, 119, 180), "mujoco": (214, 39, 40)}       # matplotlib tab:blue, tab:red
STYLE = {"linear": "--", "mujoco": "-"}
_GRID = (231, 231, 231)           # matplotlib's grid (#b0b0b0) at alpha 0.3 over white
_MARK = (153, 153, 153)           # "0.6" gray
_DASH = {"--": (3.7, 1.6), ":": (1.0, 1.65)}          # matplotlib's dash patterns [x line width]


@dataclass
class Series:
    """One polyline: ``x``, ``y`` (same length; non-finite values break the line)."""
    x: np.ndarray
    y: np.ndarray
    color: tuple = (0, 0, 0)
    style: str = "-"              # "-", "--" or ":"
    width_pt: float = 1.0
    label: str = ""


@dataclass
class Panel:
    """One axes: its series, y label, vertical marks ``(x, base, subscript)``, legend or not."""
    series: list
    ylabel: str = ""
    marks: list = field(default_factory=list)
    legend: bool = False
    title: str = ""


def _px(pt: float) -> float:
    """Points -> pixels of the supersampled canvas."""
    return pt * DPI / 72.0 * SUPERSAMPLE


@functools.lru_cache(maxsize=None)
def _font(size_pt: float):
    from PIL import ImageFont
    size = max(1, int(round(_px(size_pt))))
    spec = importlib.util.find_spec("matplotlib")     # DejaVu Sans, as matplotlib (not imported)
    if spec is not None and spec.origin:
        ttf = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if ttf.exists():
            return ImageFont.truetype(str(ttf), size)
    return ImageFont.load_default(size)


def nice_ticks(lo: float, hi: float, target: int = 6) -> np.ndarray:
    """Tick positions in [lo, hi] at a step of 1, 2, 2.5 or 5 times a power of ten, about
    ``target`` of them (matplotlib's MaxNLocator idea)."""
    span = hi - lo
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw * (1 - 1e-9))
    first = math.ceil(lo / step - 1e-9) * step
    n = int(math.floor((hi - first) / step + 1e-9)) + 1
    return first + step * np.arange(max(n, 0))


def _fmt(ticks: np.ndarray) -> list:
    step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0
    dec = 0
    while dec < 12 and abs(round(step * 10 ** dec) - step * 10 ** dec) > 1e-6 * 10 ** dec * abs(step):
        dec += 1
    out = []
    for v in ticks:
        s = f"{0.0 if abs(v) < 1e-12 * abs(step) else v:.{dec}f}"
        out.append(s.replace("-", "\u2212"))
    return out


def _limits(vals: list) -> tuple:
    v = np.concatenate([np.asarray(a, float).ravel() for a in vals])
    v = v[np.isfinite(v)]
    if v.size == 0:
        return -1.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    if hi - lo <= 1e-300 + 1e-12 * max(abs(lo), abs(hi)):
        d = 0.05 * abs(lo) if lo != 0 else 1.0
        return lo - d, hi + d
    m = 0.05 * (hi - lo)                              # matplotlib's default axes margin
    return lo - m, hi + m


def _runs(mask: np.ndarray):
    """(start, stop) index pairs of the True runs of ``mask``."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))


def _polyline(draw, px, py, color, width, style):
    ok = np.isfinite(px) & np.isfinite(py)
    w = max(1, int(round(width)))
    for a, b in _runs(ok):
        x, y = px[a:b], py[a:b]
        if style in _DASH:
            on, off = (f * width for f in _DASH[style])
            s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
            fine = np.arange(0.0, s[-1], max(off / 3.0, 0.5)) if s[-1] > 0 else np.zeros(1)
            fine = np.sort(np.concatenate((fine, s)))  # densified so dashes start and end nearly on time
            x, y = np.interp(fine, s, x), np.interp(fine, s, y)
            seg_on = (0.5 * (fine[1:] + fine[:-1])) % (on + off) < on
            for c, d in _runs(seg_on):
                draw.line(list(zip(x[c:d + 1].tolist(), y[c:d + 1].tolist())), fill=color, width=w)
        elif len(x) > 1:
            draw.line(list(zip(x.tolist(), y.tolist())), fill=color, width=w)


def _text_w(draw, s, font) -> float:
    return draw.textlength(s, font=font)


def write_png(path, panels: list, *, size_in=(7.0, 3.6), xlabel: str = "t [s]") -> None:
    """Draw ``panels`` stacked (shared x axis, x label under the last) and write a PNG
    atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination PNG.
    panels : list of Panel
        Top to bottom; the first panel's ``title`` is the figure's title.
    size_in : (float, float)
        Figure size [in] at ``DPI`` pixels per inch.
    xlabel : str
        Label of the shared x axis (under the bottom panel).
    """
    from PIL import Image, ImageDraw
    S = SUPERSAMPLE
    W, H = int(size_in[0] * DPI) * S, int(size_in[1] * DPI) * S
    img = Image.new("RGB", (W, H), "white")
    draw = ImageDraw.Draw(img)
    f_tick, f_lab, f_title, f_leg = _font(10), _font(10), _font(10), _font(8)
    f_sub = _font(6)
    xlim = _limits([s.x for p in panels for s in p.series])
    xt = nice_ticks(*xlim)
    tick_len, pad = _px(3.5), _px(3.5)
    line_h = f_tick.getbbox("0123456789")[3]
    ylims = [_limits([s.y for s in p.series]) for p in panels]
    yts = [nice_ticks(*yl) for yl in ylims]
    ylabs = [_fmt(t) for t in yts]
    widest = max((_text_w(draw, s, f_tick) for lab in ylabs for s in lab), default=0.0)
    left = _px(6) + line_h + pad + widest + pad + tick_len
    right = W - _px(14)
    top = _px(8) + (line_h + _px(8) if panels[0].title else 0) + line_h      # title, marks' labels
    bottom = H - (_px(6) + line_h + pad + line_h + pad + tick_len)
    gap = _px(10) + line_h if len(panels) > 1 else 0.0
    ph = (bottom - top - gap * (len(panels) - 1)) / len(panels)
    X = lambda v: left + (np.asarray(v, float) - xlim[0]) / (xlim[1] - xlim[0]) * (right - left)  # noqa: E731
    if panels[0].title:
        draw.text(((left + right) / 2, _px(6)), panels[0].title, font=f_title, fill="black", anchor="mt")
    for k, (p, yl, yt, lab) in enumerate(zip(panels, ylims, yts, ylabs)):
        t0 = top + k * (ph + gap)
        t1 = t0 + ph
        Y = lambda v, yl=yl, t0=t0, t1=t1: t1 - (np.asarray(v, float) - yl[0]) / (yl[1] - yl[0]) * (t1 - t0)  # noqa: E731
        lw_axes = max(1, int(round(_px(0.8))))
        for v in xt:                                   # grid
            draw.line([(float(X(v)), t0), (float(X(v)), t1)], fill=_GRID, width=lw_axes)
        for v in yt:
            draw.line([(left, float(Y(v))), (right, float(Y(v)))], fill=_GRID, width=lw_axes)
        for xm, base, sub in p.marks:                  # switch times, dotted, labelled above
            if xm is None or not (xlim[0] <= xm <= xlim[1]):
                continue
            xx = float(X(xm))
            _polyline(draw, np.array([xx, xx]), np.array([t0, t1]), _MARK, _px(0.8), ":")
            wb, ws = _text_w(draw, base, f_leg), _text_w(draw, sub, f_sub)
            x0 = xx - (wb + ws) / 2
            draw.text((x0, t0 - _px(3)), base, font=f_leg, fill="black", anchor="ls")
            draw.text((x0 + wb, t0 - _px(3) + _px(2)), sub, font=f_sub, fill="black", anchor="ls")
        for s in p.series:
            _polyline(draw, X(s.x), Y(s.y), s.color, _px(s.width_pt), s.style)
        draw.rectangle([left, t0, right, t1], outline="black", width=lw_axes)
        for v, txt in zip(yt, lab):                    # y ticks
            yy = float(Y(v))
            draw.line([(left - tick_len, yy), (left, yy)], fill="black", width=lw_axes)
            draw.text((left - tick_len - pad, yy), txt, font=f_tick, fill="black", anchor="rm")
        for v in xt:                                   # x ticks (labels under the last panel)
            xx = float(X(v))
            draw.line([(xx, t1), (xx, t1 + tick_len)], fill="black", width=lw_axes)
        if k == len(panels) - 1:
            for v, txt in zip(xt, _fmt(xt)):
                draw.text((float(X(v)), t1 + tick_len + pad), txt, font=f_tick, fill="black", anchor="mt")
            draw.text(((left + right) / 2, t1 + tick_len + 2 * pad + line_h), xlabel, font=f_lab,
                      fill="black", anchor="mt")
        if p.ylabel:                                   # rotated y label
            tw = int(_text_w(draw, p.ylabel, f_lab)) + 4
            lab_img = Image.new("L", (tw, int(line_h * 1.5)), 0)
            ImageDraw.Draw(lab_img).text((2, 0), p.ylabel, font=f_lab, fill=255)
            lab_img = lab_img.rotate(90, expand=True)
            img.paste((0, 0, 0), (int(_px(6)), int((t0 + t1 - lab_img.height) / 2)), lab_img)
        if p.legend:
            _legend(draw, p.series, X, Y, (left, t0, right, t1), f_leg)
    with atomic_path(path, suffix=".png") as tmp:
        _save_png(tmp, np.asarray(img.reduce(S)))


def _save_png(path, rgb: np.ndarray) -> None:
    """An 8-bit RGB PNG of an (H, W, 3) uint8 array (PNG spec: IHDR, one zlib IDAT with
    filter 0 rows, IEND).  Pillow's own writer would first import its JPEG, GIF, BMP and PPM
    plugins (~25 ms in a fresh process)."""
    import struct
    import zlib
    h, w, _ = rgb.shape
    raw = np.empty((h, 1 + 3 * w), dtype=np.uint8)
    raw[:, 0] = 0                                     # filter type 0 (None) on every row
    raw[:, 1:] = rgb.reshape(h, 3 * w)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw.tobytes(), 3)) + chunk(b"IEND", b""))


def _legend(draw, series, X, Y, box, font):
    """Legend in the axes corner that hides the fewest data points (matplotlib's "best")."""
    items = [s for s in series if s.label]
    if not items:
        return
    left, t0, right, t1 = box
    row = _px(8) * 1.4
    sample = _px(8) * 2.0
    w = sample + _px(4) + max(draw.textlength(s.label, font=font) for s in items) + 2 * _px(4)
    h = row * len(items) + _px(4)
    m = _px(5)
    corners = [(right - m - w, t0 + m), (left + m, t0 + m), (left + m, t1 - m - h), (right - m - w, t1 - m - h)]
    pts = [(X(s.x), Y(s.y)) for s in series]

    def hidden(c):
        x0, y0 = c
        return sum(int(np.count_nonzero((px >= x0) & (px <= x0 + w) & (py >= y0) & (py <= y0 + h)))
                   for px, py in pts)
    x0, y0 = min(corners, key=hidden)
    draw.rounded_rectangle([x0, y0, x0 + w, y0 + h], radius=_px(2), fill="white", outline=(204, 204, 204),
                           width=max(1, int(round(_px(0.8)))))
    for i, s in enumerate(items):
        yy = y0 + _px(2) + row * (i + 0.5)
        xs = x0 + _px(4)
        _polyline(draw, np.array([xs, xs + sample]), np.array([yy, yy]), s.color, _px(s.width_pt), s.style)
        draw.text((xs + sample + _px(4), yy), s.label, font=font, fill="black", anchor="lm")


def tip_png(path, trajs: dict, *, t1, tf, title: str = "") -> None:
    """tip.png: tip displacement [ft] of every plant on one axis (the paper's Figs. 2, 3, 6, 7)."""
    series = [Series(tr.t, m_to_ft(tr.tip), COLORS.get(n, (0, 0, 0)), STYLE.get(n, "-"), 1.2, n)
              for n, tr in trajs.items()]
    write_png(path, [Panel(series, "tip displacement [ft]", _marks(t1, tf), legend=True, title=title)],
              size_in=(7.0, 3.6))


def hub_png(path, trajs: dict, *, t1, tf, title: str = "") -> None:
    """hub.png: hub angle [deg] against the commanded slew (top) and its deviation (bottom)."""
    ref = next(iter(trajs.values()))
    cmd = Series(ref.t, np.degrees(ref.theta0), (204, 204, 204), "-", 3.0, "commanded")  # 0.5 gray, alpha 0.4
    top = [cmd] + [Series(tr.t, np.degrees(tr.hub[:, 2]), COLORS.get(n, (0, 0, 0)), STYLE.get(n, "-"), 1.0, n)
                   for n, tr in trajs.items()]
    dev = [Series(tr.t, np.degrees(tr.hub[:, 2] - tr.theta0), COLORS.get(n, (0, 0, 0)), STYLE.get(n, "-"), 1.0)
           for n, tr in trajs.items()]
    write_png(path, [Panel(top, "hub angle [deg]", _marks(t1, tf), legend=True, title=title),
                     Panel(dev, "hub angle \u2212 \u03b8\u2080 [deg]", _marks(t1, tf))], size_in=(7.0, 5.0))


def _marks(t1, tf):
    return [(t1, "t", "1"), (tf, "t", "f")]
