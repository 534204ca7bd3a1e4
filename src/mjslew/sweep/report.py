"""Maps of a sweep: heatmaps over two axes (curves over one), status marked, stability drawn.

``write_report(spec, rows, out)`` writes ``out/report.md`` and PNGs beside it:

* two swept keys (grid): per plant a heatmap of the metric (log colour), cells whose run did
  not finish ``ok`` hatched and labelled (``div`` diverged, ``dsg`` design failed, ``err``),
  cells the truth-plant linearisation predicts unstable (``spectral_radius_post`` > 1) framed in
  red — the stability boundary — and a panel of the plant agreement (tip NRMSE);
* one swept key: the metric against it per plant, with the spectral radius on a second axis;
* otherwise (random, zip, more axes): the metric against each numeric swept key, as scatter,
  one colour per method (the swept keys whose values are not numbers: ``controller.kind``, a
  compound axis's label) and one marker per plant;
* a random sweep (a Monte Carlo): per method and plant the median, the quartiles and the
  range of the metric over the points that finished ok, as a table and as ``spread.png``
  (boxes, legends naming the methods).

Map cells are labelled with the value (two significant digits, the shorter of ``0.0071`` and
``7.1e-3``) at the largest font up to 8 pt that fits the cell, or not at all below 5 pt; the
y tick labels are drawn on the first panel only and the layout is constrained, so colour bars
and labels do not collide.  The markdown carries the status counts, the best points, and every
disagreement between the predicted stability and what the run did (a finding, not an error).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["write_report", "default_metric", "load_rows", "method_stats"]

_TAG = {"diverged": "div", "design_failed": "dsg", "error": "err"}


def default_metric(sp) -> str:
    """The colour of the maps: the spec's ``metric``, else the residual tip RMS on the truth plant."""
    if sp.metric:
        return sp.metric
    return ("mujoco" if "mujoco" in sp.plants else "linear") + ".residual_tip_rms_ft"


def _label(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_label(x) for x in v) + "]" if len(v) <= 5 else f"[{len(v)} values]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _num(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else float("nan")


def _plants_metric(metric: str, plants) -> list:
    """``mujoco.X`` -> [(plant, 'plant.X')] for every plant when the metric is per plant."""
    head, _, tail = metric.partition(".")
    if head in ("linear", "mujoco") and tail:
        return [(p, f"{p}.{tail}") for p in plants]
    return [("", metric)]


def load_rows(out) -> list:
    """Rows of the current points of the sweep in ``out`` (its ``sweep.toml`` and ``results.jsonl``)."""
    from mjslew.sweep import spec as specmod
    from mjslew.sweep.results import ResultsFile
    out = Path(out)
    sp = specmod.load(str(out / "sweep.toml")) if (out / "sweep.toml").exists() else None
    if sp is None:
        from mjslew.errors import OutputError
        raise OutputError(f"DIR {str(out)!r}: no sweep.toml; not a sweep folder")
    latest = ResultsFile(out / "results.jsonl").latest()
    pts = specmod.points(sp)
    return sp, [latest[p.hash] | {"point": p.index, **p.values} for p in pts if p.hash in latest]


def _cell_status(r, plant: str) -> str:
    """A row's status as seen on one plant's panel: a divergence of the other plant is not this one's."""
    st = r.get("status", "ok")
    if st == "diverged" and plant in ("linear", "mujoco") and r.get("failed_plant") not in (None, plant):
        return "ok"
    return st


def _heatmap(ax, rows, key, kx, ky, xs, ys, title, log=True, limits=None, plant=""):
    """Draw one panel; returns the image and the cell labels to place once the layout is
    fixed (:func:`_place_labels`: their font depends on the cell size)."""
    import matplotlib.colors as mcolors
    Z = np.full((len(ys), len(xs)), np.nan)
    status = {}
    rho = np.full_like(Z, np.nan)
    for r in rows:
        i, j = ys.index(json.dumps(r.get(ky))), xs.index(json.dumps(r.get(kx)))
        Z[i, j] = _num(r.get(key))
        status[(i, j)] = _cell_status(r, plant)
        rho[i, j] = _num(r.get("spectral_radius_post"))
    good = Z[np.isfinite(Z) & (Z > 0)]
    lo, hi = limits if limits is not None else ((good.min(), good.max()) if good.size else (1.0, 1.0))
    norm = mcolors.LogNorm(vmin=lo, vmax=max(hi, lo * 1.0001)) if log and good.size else None
    im = ax.imshow(np.where(np.isfinite(Z) & ((Z > 0) | (not log)), Z, np.nan), origin="lower",
                   aspect="auto", cmap="viridis", norm=norm)
    labels = []
    for (i, j), st in status.items():
        if st != "ok":
            ax.add_patch(_hatch(j, i))
            labels.append((j, i, _TAG.get(st, st[:3]), "k", "bold"))
        elif np.isfinite(Z[i, j]):
            light = norm is not None and norm(Z[i, j]) > 0.6           # dark text on the yellow end
            labels.append((j, i, _short(Z[i, j]), "k" if light else "w", "normal"))
        if np.isfinite(rho[i, j]) and rho[i, j] > 1.0:
            ax.add_patch(_frame(j, i))
    # at most MAX_TICKS tick labels per axis (every k-th value on a finer grid): they must not overlap
    sx, sy = math.ceil(len(xs) / MAX_TICKS[0]), math.ceil(len(ys) / MAX_TICKS[1])
    ax.set_xticks(range(0, len(xs), sx), [_label(json.loads(x)) for x in xs[::sx]], rotation=30, ha="right",
                  fontsize=7)
    ax.set_yticks(range(0, len(ys), sy), [_label(json.loads(y)) for y in ys[::sy]], fontsize=7)
    ax.set_xlabel(kx)
    ax.set_title(title, fontsize=9)
    return im, labels


MAX_TICKS = (14, 24)      # tick labels on the x (rotated) and y axis of a map panel


LABEL_PT = (5.0, 8.0)     # cell labels: smallest legible and largest font [pt]; below the smallest, none


def _short(v: float) -> str:
    """The shortest two-significant-digit form of a cell value: ``0.017``, ``1.1``, ``7.1e-4``."""
    a = f"{v:.2g}"
    m, _, e = f"{v:.1e}".partition("e")
    b = f"{m.rstrip('0').rstrip('.')}e{int(e)}"
    return a if len(a) <= len(b) else b


def _place_labels(fig, ax, labels, shape) -> float:
    """Write the cell labels at the largest font in :data:`LABEL_PT` at which the widest one
    fits its cell (measured with the figure's renderer, 10 % margin); none when even the
    smallest does not fit.  Returns the font size used [pt] (0: labels skipped)."""
    if not labels:
        return 0.0
    fig.canvas.draw()                                        # fixes the layout (and the cell size)
    ny, nx = shape
    bb = ax.get_window_extent()
    cell_w, cell_h = 0.9 * bb.width / nx, 0.9 * bb.height / ny   # [px]
    px_per_pt = fig.dpi / 72.0
    size = min(LABEL_PT[1], cell_h / px_per_pt / 1.3)        # a line is ~1.3 font sizes high
    texts = []
    for x, y, s, color, weight in labels:
        texts.append(ax.text(x, y, s, ha="center", va="center", color=color, fontweight=weight,
                             fontsize=size, clip_on=True))
    renderer = fig.canvas.get_renderer()
    widest = max(tx.get_window_extent(renderer).width for tx in texts)
    if widest > cell_w:
        size *= cell_w / widest                              # text width scales with the font size
    if size < LABEL_PT[0]:
        for tx in texts:
            tx.remove()
        return 0.0
    for tx in texts:
        tx.set_fontsize(size)
    return size


def _hatch(x, y):
    from matplotlib.patches import Rectangle
    return Rectangle((x - 0.5, y - 0.5), 1, 1, fill=True, facecolor="0.85", hatch="///", edgecolor="0.4",
                     linewidth=0)


def _frame(x, y):
    from matplotlib.patches import Rectangle
    return Rectangle((x - 0.47, y - 0.47), 0.94, 0.94, fill=False, edgecolor="red", linewidth=2.0)


def _uniq(rows, key) -> list:
    out = []
    for r in rows:
        v = json.dumps(r.get(key))
        if v not in out:
            out.append(v)
    return out


def _numeric_axis(key: str, xs: list):
    """Numeric positions of an axis's values, and its label: numbers as they are; layouts
    (lists of equal length) that differ in one element only by that element (``key[i]``)."""
    vals = [json.loads(x) for x in xs]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return [float(v) for v in vals], key
    if all(isinstance(v, list) for v in vals) and len({len(v) for v in vals}) == 1 and vals[0]:
        varying = [i for i in range(len(vals[0])) if len({json.dumps(v[i]) for v in vals}) > 1]
        if len(varying) == 1 and all(isinstance(v[varying[0]], (int, float)) for v in vals):
            i = varying[0]
            return [float(v[i]) for v in vals], f"{key}[{i}]"
    return None, key


def _map_figure(sp, rows, metric):
    """The heatmaps of a two-key grid: per plant the metric (one log colour scale for both),
    then the plant agreement.  Returns the figure and, per panel, the cell-label font size
    used [pt] (0: the cells were too small for labels)."""
    import matplotlib.pyplot as plt
    kx, ky = list(sp.keys)[:2]
    xs, ys = _uniq(rows, kx), _uniq(rows, ky)
    pm = _plants_metric(metric, sp.plants)
    panels = pm + ([("agreement", "tip_nrmse")] if len(sp.plants) == 2 else [])
    # cells of at least ~0.45 in where the figure stays printable; the y tick labels only
    # on the first panel (shared axis), so no colour bar sits next to another panel's labels
    w = min(6.5, max(3.6, 0.45 * len(xs) + 1.6))       # [in] per panel
    h = min(8.0, max(3.6, 0.4 * len(ys) + 2.0))
    fig, axes = plt.subplots(1, len(panels), figsize=(w * len(panels) + 1.5, h), squeeze=False,
                             sharey=True, layout="constrained")
    shared = [v for _, key in pm for v in (_num(r.get(key)) for r in rows) if v > 0]
    limits = (min(shared), max(shared)) if shared else None       # one colour scale for both plants
    placed = []
    for n, (ax, (plant, key)) in enumerate(zip(axes[0], panels)):
        title = (f"{plant}: {key.split('.', 1)[-1]}" if plant not in ("", "agreement")
                 else ("plant agreement: tip NRMSE" if plant == "agreement" else key))
        im, labels = _heatmap(ax, rows, key, kx, ky, xs, ys, title,
                              limits=limits if plant != "agreement" else None, plant=plant)
        if n == 0:
            ax.set_ylabel(ky)
        else:
            ax.tick_params(axis="y", labelleft=False)
        cb = fig.colorbar(im, ax=ax, shrink=0.9, pad=0.02)
        cb.ax.tick_params(labelsize=7)
        placed.append((ax, labels))
    fig.suptitle(f"sweep {sp.name}: hatched = run not ok, red frame = linearised truth plant "
                 "unstable after t_f", fontsize=9)
    sizes = [_place_labels(fig, ax, labels, (len(ys), len(xs))) for ax, labels in placed]
    return fig, sizes


def _plot_maps(sp, rows, out: Path, metric: str) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = list(sp.keys)
    pm = _plants_metric(metric, sp.plants)
    files = []
    if sp.mode == "grid" and len(keys) == 2:
        kx, ky = keys[0], keys[1]
        xs, ys = _uniq(rows, kx), _uniq(rows, ky)
        fig, _ = _map_figure(sp, rows, metric)
        files.append(_save(fig, out / "map.png"))
        curves = _curves(sp, rows, kx, ky, xs, ys, pm, metric, out)
        if curves is not None:
            files.append(curves)
    elif len(keys) == 1:
        k = keys[0]
        xs = _uniq(rows, k)
        nums, xlabel = _numeric_axis(k, xs)
        numeric = nums is not None
        div = [r for r in rows if r.get("status") == "diverged" and r.get("t_fail") is not None]
        if div:
            fig, (ax, axd) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True,
                                          gridspec_kw={"height_ratios": [2, 1]})
        else:
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
        pos = {x: (nums[i] if numeric else i) for i, x in enumerate(xs)}
        for plant, key in pm:
            pts = sorted((pos[json.dumps(r.get(k))], _num(r.get(key)), r.get("status")) for r in rows)
            X = [p[0] for p in pts]
            ax.semilogy(X, [p[1] for p in pts], "o-", label=plant or key)
            for x_, y_, st in pts:
                if st != "ok":
                    ax.axvline(x_, color="r", alpha=0.25, lw=2)
                    ax.annotate(_TAG.get(st, st), (x_, ax.get_ylim()[1]), ha="center", va="top", fontsize=8,
                                color="r")
        rho = sorted((pos[json.dumps(r.get(k))], _num(r.get("spectral_radius_post"))) for r in rows)
        if any(np.isfinite(v) for _, v in rho):
            ax2 = ax.twinx()
            ax2.plot([p[0] for p in rho], [p[1] for p in rho], "k--", lw=1, label="spectral radius (post)")
            ax2.axhline(1.0, color="red", lw=0.8)
            ax2.set_ylabel("spectral radius, linearised truth loop")
            ax2.legend(loc="lower right", fontsize=7)
        if not numeric:
            ax.set_xticks(range(len(xs)), [_label(json.loads(x)) for x in xs], rotation=30, ha="right", fontsize=7)
        if div:
            pts = sorted((pos[json.dumps(r.get(k))], r["t_fail"], r.get("failed_plant") or "?") for r in div)
            axd.plot([p[0] for p in pts], [p[1] for p in pts], "rv", label="diverged: time of failure")
            axd.set_ylabel("t of divergence [s]")
            axd.set_ylim(bottom=0)
            axd.legend(fontsize=7)
            axd.set_xlabel(xlabel)
        else:
            ax.set_xlabel(xlabel)
        ax.set_ylabel(metric.split(".", 1)[-1])
        ax.legend(fontsize=8, loc="upper left")
        ax.set_title(f"sweep {sp.name}", fontsize=9)
        fig.tight_layout()
        files.append(_save(fig, out / "curve.png"))
    else:
        mkeys = _method_keys(sp, rows)
        methods = _uniq_methods(rows, mkeys)
        marker = {"linear": "^", "mujoco": "o", "fe": "s"}
        for k in keys:
            if k in mkeys or not all(_isnum(r.get(k)) for r in rows):
                continue
            fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
            for mi, m in enumerate(methods):
                for plant, key in pm:
                    ok = [r for r in rows if _method_of(r, mkeys) == m and _cell_status(r, plant) == "ok"]
                    ax.semilogy([r[k] for r in ok], [_num(r.get(key)) for r in ok], marker.get(plant, "o"),
                                ms=4, color=f"C{mi}", mfc="none" if plant == "linear" else f"C{mi}",
                                label=f"{m} ({plant or key})" if mkeys else (plant or key))
            bad = [r for r in rows if r.get("status") != "ok"]
            if bad:
                y0 = min((_num(r.get(pm[0][1])) for r in rows if r.get("status") == "ok"), default=1.0)
                ax.plot([r[k] for r in bad], [y0] * len(bad), "rx", label="not ok")
            ax.set_xlabel(k)
            ax.set_ylabel(metric.split(".", 1)[-1])
            ax.set_title(f"sweep {sp.name}: {metric.split('.', 1)[-1]} vs {k}", fontsize=9)
            ax.legend(fontsize=7, ncol=2 if len(methods) * len(pm) > 4 else 1)
            files.append(_save(fig, out / f"scatter-{k.replace('.', '_')}.png"))
        if sp.mode == "random":
            files.append(_spread_plot(sp, rows, pm, metric, mkeys, methods, out))
    return files


# -- Monte Carlo: per-method distributions ------------------------------------------------------

def _isnum(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _method_keys(sp, rows) -> list:
    """The swept keys that name a method rather than a number (``controller.kind``, a compound
    axis's label): a Monte Carlo's rows are grouped by them."""
    return [k for k in sp.keys if any(not _isnum(r.get(k)) for r in rows)]


def _method_of(r, mkeys) -> str:
    return " / ".join(_label(r.get(k)) for k in mkeys) if mkeys else "all points"


def _uniq_methods(rows, mkeys) -> list:
    out = []
    for r in rows:
        m = _method_of(r, mkeys)
        if m not in out:
            out.append(m)
    return out


def method_stats(sp, rows: list, metric: str) -> list:
    """Per method and plant: the distribution of the metric over the points that finished ok.

    Parameters
    ----------
    sp : SweepSpec
        The sweep (its swept keys and plants).
    rows : list of dict
        Its rows; a row counts for a plant when its status on that plant is ``ok`` and the
        metric is a finite number.
    metric : str
        The sweep's metric (``mujoco.X`` is taken per plant as ``linear.X``, ``mujoco.X``).

    Returns
    -------
    list of dict
        ``method``, ``plant``, ``n`` (points of the method), ``n_ok``, and over the ok points
        ``median``, ``q25``, ``q75`` (quartiles, :func:`numpy.percentile`'s linear
        interpolation), ``min``, ``max`` in the metric's unit (NaN when no point is ok).
    """
    mkeys = _method_keys(sp, rows)
    out = []
    for m in _uniq_methods(rows, mkeys):
        mine = [r for r in rows if _method_of(r, mkeys) == m]
        for plant, key in _plants_metric(metric, sp.plants):
            v = np.array([_num(r.get(key)) for r in mine if _cell_status(r, plant) == "ok"])
            v = v[np.isfinite(v)]
            q = np.percentile(v, [0, 25, 50, 75, 100]) if v.size else np.full(5, np.nan)
            out.append({"method": m, "plant": plant or key, "n": len(mine), "n_ok": int(v.size),
                        "min": float(q[0]), "q25": float(q[1]), "median": float(q[2]),
                        "q75": float(q[3]), "max": float(q[4])})
    return out


def _spread_plot(sp, rows, pm, metric, mkeys, methods, out: Path) -> Path:
    """Write ``spread.png`` (:func:`_spread_figure`)."""
    return _save(_spread_figure(sp, rows, pm, metric, mkeys, methods), out / "spread.png")


def _spread_figure(sp, rows, pm, metric, mkeys, methods):
    """One panel per plant: per method a box (quartiles, median line, whiskers min-max) over
    the points that finished ok, the points themselves beside it, a legend naming each method."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    fig, axes = plt.subplots(1, len(pm), figsize=(max(4.0, 1.1 * len(methods) + 2.2) * len(pm), 4.2),
                             squeeze=False, sharey=True, layout="constrained")
    rng = np.random.default_rng(0)                       # jitter of the points only (display)
    for ax, (plant, key) in zip(axes[0], pm):
        handles = []
        for mi, m in enumerate(methods):
            v = np.array([_num(r.get(key)) for r in rows
                          if _method_of(r, mkeys) == m and _cell_status(r, plant) == "ok"])
            v = v[np.isfinite(v) & (v > 0)]
            n_all = sum(1 for r in rows if _method_of(r, mkeys) == m)
            color = f"C{mi}"
            if v.size:
                ax.boxplot([v], positions=[mi], widths=0.5, whis=(0, 100), showfliers=False,
                           patch_artist=True, boxprops={"facecolor": color, "alpha": 0.35, "edgecolor": color},
                           medianprops={"color": "k"}, whiskerprops={"color": color}, capprops={"color": color})
                ax.plot(mi + 0.33 + 0.06 * rng.standard_normal(v.size), v, ".", ms=3, color=color)
            handles.append(Patch(facecolor=color, alpha=0.5, label=f"{m} ({v.size}/{n_all} ok)"))
        ax.set_yscale("log")
        ax.set_xticks(range(len(methods)), methods, rotation=20, ha="right", fontsize=8)
        ax.set_title(f"{plant or key}: {metric.split('.', 1)[-1]}", fontsize=9)
        ax.legend(handles=handles, fontsize=7, title="method", title_fontsize=7)
    axes[0][0].set_ylabel(metric.split(".", 1)[-1])
    fig.suptitle(f"sweep {sp.name}: box = quartiles, line = median, whiskers = min-max over the "
                 "points that finished ok", fontsize=9)
    return fig


def _stats_section(sp, rows, metric) -> list:
    """The markdown table of :func:`method_stats` (random sweeps: a Monte Carlo)."""
    stats = method_stats(sp, rows, metric)
    lines = [f"## Per-method spread of `{metric.split('.', 1)[-1]}` (over the points that finished ok)", "",
             "| method | plant | ok / points | median | IQR (25–75 %) | min–max |", "|---|---|---|---|---|---|"]
    for s in stats:
        lines.append(f"| {s['method']} | {s['plant']} | {s['n_ok']} / {s['n']} | {_fmt(s['median'])} | "
                     f"{_fmt(s['q25'])}–{_fmt(s['q75'])} | {_fmt(s['min'])}–{_fmt(s['max'])} |")
    return lines + [""]


def _curves(sp, rows, kx, ky, xs, ys, pm, metric, out: Path):
    """Degradation curves: the metric against the numeric axis, one line per value of the other
    (at most 8), solid for MuJoCo and dashed for the linear model; diverged points as red x."""
    import matplotlib.pyplot as plt
    nx, lx = _numeric_axis(kx, xs)
    ny, ly = _numeric_axis(ky, ys)
    if nx is not None and len(ys) <= 8:
        kn, kc, vals, cats, label = kx, ky, nx, ys, lx
    elif ny is not None and len(xs) <= 8:
        kn, kc, vals, cats, label = ky, kx, ny, xs, ly
    else:
        return None
    pos = dict(zip(xs if kn == kx else ys, vals))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for ci, c in enumerate(cats):
        color = f"C{ci}"
        sel = sorted((pos[json.dumps(r.get(kn))], r) for r in rows if json.dumps(r.get(kc)) == c)
        for plant, key in pm:
            pts = [(x, _num(r.get(key))) for x, r in sel]
            style = "-" if plant != "linear" else "--"
            ax.plot([p[0] for p in pts], [p[1] for p in pts], style, marker="o", ms=3, color=color,
                    label=f"{_label(json.loads(c))} ({plant or key})")
        bad = [x for x, r in sel if r.get("status") == "diverged"]
        if bad:
            ax.plot(bad, [ax.get_ylim()[1] if ax.get_ylim()[1] > 0 else 1.0] * len(bad), "x", color=color, ms=9, mew=2)
    ax.set_yscale("log")
    ax.set_xlabel(label)
    ax.set_ylabel(metric.split(".", 1)[-1])
    ax.set_title(f"sweep {sp.name}: {metric.split('.', 1)[-1]} vs {label} (x at the top: diverged)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return _save(fig, out / "curves.png")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    from mjslew.io import atomic_path
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "—"
    return _label(v)


def write_report(sp, rows: list, out) -> Path:
    """Write ``out/report.md`` and its PNGs for the sweep ``sp`` and its current ``rows``.

    Returns the path of ``report.md``.
    """
    from mjslew.io import write_text
    out = Path(out)
    metric = default_metric(sp)
    files = _plot_maps(sp, rows, out, metric) if rows else []
    counts = {}
    for r in rows:
        counts[r.get("status", "?")] = counts.get(r.get("status", "?"), 0) + 1
    keys = list(sp.keys)
    lines = [f"# Sweep `{sp.name}`", ""]
    if sp.description:
        lines += [sp.description, ""]
    lines += [f"Base scenario `{sp.base}`, plants {', '.join(sp.plants)}, mode {sp.mode}, "
              f"{len(rows)} points; swept: {', '.join(f'`{k}`' for k in keys)}.", "",
              "Status: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + ".", ""]
    for f in files:
        lines += [f"![{f.stem}]({f.name})", ""]
    if sp.mode == "random" and rows:
        lines += _stats_section(sp, rows, metric)
    ok = [r for r in rows if r.get("status") == "ok" and isinstance(r.get(metric), (int, float))]
    ok.sort(key=lambda r: r[metric])
    cols = keys + [metric] + [c for c in ("tip_nrmse", "spectral_radius_post", "spectral_radius_t1",
                                          "residual_energy_post_frac", "mujoco.margin_delay_steps",
                                          "mujoco.margin_disk", "linear.margin_delay_steps")
                              if c != metric and any(r.get(c) is not None for r in rows)]
    lines += [f"## Best points by `{metric}`", "", "| point | " + " | ".join(cols) + " |",
              "|---" * (len(cols) + 1) + "|"]
    for r in ok[:8]:
        lines.append(f"| {r['point']} | " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    lines.append("")
    findings = []
    for r in rows:
        rho = _num(r.get("spectral_radius_post"))
        rho_m = max(_num(r.get("spectral_radius_t0")), _num(r.get("spectral_radius_t1")))
        if not math.isfinite(rho):
            continue
        diverged = r.get("status") == "diverged" and r.get("failed_plant") in (None, "mujoco")
        t_fail, tf = _num(r.get("t_fail")), _num(r.get("tf_s"))
        during = diverged and math.isfinite(tf) and t_fail < tf
        if diverged and during:
            if rho_m <= 1.0:
                findings.append(f"- point {r['point']} ({_where(r, keys)}): diverged during the maneuver "
                                f"(t = {t_fail:.4g} s < t_f = {tf:.4g} s) although the frozen-time radius at "
                                f"t_0 and t_1 is {rho_m:.6f} < 1: the time variation itself destabilises it")
        elif diverged and rho <= 1.0:
            findings.append(f"- point {r['point']} ({_where(r, keys)}): predicted stable after t_f "
                            f"(ρ = {rho:.6f}) but diverged at t = {_fmt(r.get('t_fail'))} s")
        elif rho > 1.0 and not diverged:
            findings.append(f"- point {r['point']} ({_where(r, keys)}): predicted unstable after t_f "
                            f"(ρ = {rho:.6f}) but did not diverge within the simulated time")
    lines += ["## Predicted vs observed stability", ""]
    lines += findings or ["Every prediction of the linearised truth loop (spectral radius after t_f) "
                          "agrees with what the run did." if any("spectral_radius_post" in r for r in rows)
                          else "No spectral radius in these rows (open loop, or diagnostics off)."]
    lines.append("")
    lines += _convergence_section(sp, rows, metric)
    bad = [r for r in rows if r.get("status") != "ok"]
    if bad:
        lines += ["## Points that did not finish ok", "", "| point | where | status | detail |", "|---|---|---|---|"]
        for r in bad[:30]:
            detail = r.get("condition") or r.get("message", "")
            lines.append(f"| {r['point']} | {_where(r, keys)} | {r['status']} | {str(detail)[:120]} |")
        lines.append("")
    path = out / "report.md"
    write_text(path, "\n".join(lines))
    return path


def _convergence_section(sp, rows: list, metric: str) -> list:
    """Where a sweep refines the truth (an axis ``mujoco.links`` or ``fe.elements``): for each
    combination of the other axes, the metric per resolution, its Richardson extrapolation
    (:func:`mjslew.analysis.convergence.richardson`) and the relative error of each level, and
    whether the verdict (row status) changes under refinement.  Empty otherwise."""
    from mjslew.analysis.convergence import ASSUMED_ORDER, richardson
    keys = list(sp.keys)
    res_key = next((k for k in ("mujoco.links", "fe.elements") if k in keys), None)
    if res_key is None or len(_uniq(rows, res_key)) < 2:
        return []
    plant = "mujoco" if res_key == "mujoco.links" else "fe"
    col = _plants_metric(metric, [plant])[0][1]
    others = [k for k in keys if k != res_key]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(_label(r.get(k)) for k in others), []).append(r)
    Ns = sorted(json.loads(v) for v in _uniq(rows, res_key))
    out = [f"## Convergence in `{res_key}` (`{col}`)", "",
           "Richardson through the three finest levels (observed order), or the two finest with "
           f"order {ASSUMED_ORDER[plant]:g} where the three are not monotone; error = (value - "
           "extrapolated) / |extrapolated|.", "",
           "| " + " | ".join(others or ["point"]) + " | " + " | ".join(f"{res_key} = {n}" for n in Ns)
           + " | extrapolated | order | verdict |", "|---" * (len(others or [1]) + len(Ns) + 3) + "|"]
    for g, rs in groups.items():
        by_n = {r.get(res_key): r for r in rs}
        vals, stats = [], []
        for n in Ns:
            r = by_n.get(n)
            stats.append(None if r is None else r.get("status"))
            vals.append(_num(r.get(col)) if r is not None and r.get("status") == "ok" else float("nan"))
        done = [s for s in stats if s is not None]
        verdict = "changes under refinement: " + ", ".join(f"{n}: {s}" for n, s in zip(Ns, stats) if s) \
            if len(set(done)) > 1 else (done[0] if done else "—")
        fin = [(n, v) for n, v in zip(Ns, vals) if math.isfinite(v)]
        ex = richardson([n for n, _ in fin], [v for _, v in fin], assumed_order=ASSUMED_ORDER[plant]) \
            if len(fin) >= 2 and len(set(done)) == 1 else None
        cells = []
        for v in vals:
            e = ex.error_of(v) if ex is not None else float("nan")
            cells.append(_fmt(v) + (f" ({100 * e:+.1f} %)" if math.isfinite(e) else ""))
        order = "—" if ex is None or not math.isfinite(ex.order) else \
            f"{ex.order:.2g}" + (" (assumed)" if ex.assumed else "")
        out.append("| " + " | ".join(str(x) for x in (g or ("all",))) + " | " + " | ".join(cells)
                   + f" | {_fmt(ex.value) if ex is not None else '—'} | {order} | {verdict} |")
    return out + [""]


def _where(r, keys) -> str:
    return ", ".join(f"{k} = {_label(r.get(k))}" for k in keys)
