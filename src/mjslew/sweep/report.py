"""Maps of a sweep: heatmaps over two axes (curves over one), status marked, stability drawn.

``write_report(spec, rows, out)`` writes ``out/report.md`` and PNGs beside it:

* two swept keys (grid): per plant a heatmap of the metric (log colour), cells whose run did
  not finish ``ok`` hatched and labelled (``div`` diverged, ``dsg`` design failed, ``err``),
  cells the truth-plant linearisation predicts unstable (``spectral_radius_post`` > 1) framed in
  red — the stability boundary — and a panel of the plant agreement (tip NRMSE);
* one swept key: the metric against it per plant, with the spectral radius on a second axis;
* otherwise (random, zip, more axes): the metric against each swept key, as scatter.

The markdown carries the status counts, the best points, and every disagreement between the
predicted stability and what the run did (a finding, not an error).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["write_report", "default_metric", "load_rows"]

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
    for (i, j), st in status.items():
        if st != "ok":
            ax.add_patch(_hatch(j, i))
            ax.text(j, i, _TAG.get(st, st[:3]), ha="center", va="center", color="k", fontsize=8,
                    fontweight="bold")
        elif np.isfinite(Z[i, j]):
            light = norm is not None and norm(Z[i, j]) > 0.6           # dark text on the yellow end
            ax.text(j, i, f"{Z[i, j]:.2g}", ha="center", va="center", color="k" if light else "w", fontsize=7)
        if np.isfinite(rho[i, j]) and rho[i, j] > 1.0:
            ax.add_patch(_frame(j, i))
    ax.set_xticks(range(len(xs)), [_label(json.loads(x)) for x in xs], rotation=30, ha="right", fontsize=7)
    ax.set_yticks(range(len(ys)), [_label(json.loads(y)) for y in ys], fontsize=7)
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(title, fontsize=9)
    return im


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
        panels = pm + ([("agreement", "tip_nrmse")] if len(sp.plants) == 2 else [])
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), squeeze=False)
        shared = [v for _, key in pm for v in (_num(r.get(key)) for r in rows) if v > 0]
        limits = (min(shared), max(shared)) if shared else None       # one colour scale for both plants
        for ax, (plant, key) in zip(axes[0], panels):
            title = (f"{plant}: {key.split('.', 1)[-1]}" if plant not in ("", "agreement")
                     else ("plant agreement: tip NRMSE" if plant == "agreement" else key))
            im = _heatmap(ax, rows, key, kx, ky, xs, ys, title,
                          limits=limits if plant != "agreement" else None, plant=plant)
            fig.colorbar(im, ax=ax, shrink=0.85)
        fig.suptitle(f"sweep {sp.name}: hatched = run not ok, red frame = linearised truth plant "
                     "unstable after t_f", fontsize=9)
        fig.tight_layout()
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
        for k in keys:
            vals = [r.get(k) for r in rows]
            if not all(isinstance(v, (int, float)) for v in vals):
                continue
            fig, ax = plt.subplots(figsize=(5.6, 3.8))
            for plant, key in pm:
                ok = [r for r in rows if r.get("status") == "ok"]
                ax.semilogy([r[k] for r in ok], [_num(r.get(key)) for r in ok], "o", ms=3, label=plant or key)
            bad = [r for r in rows if r.get("status") != "ok"]
            if bad:
                y0 = min((_num(r.get(pm[0][1])) for r in rows if r.get("status") == "ok"), default=1.0)
                ax.plot([r[k] for r in bad], [y0] * len(bad), "rx", label="not ok")
            ax.set_xlabel(k)
            ax.set_ylabel(metric.split(".", 1)[-1])
            ax.legend(fontsize=8)
            fig.tight_layout()
            files.append(_save(fig, out / f"scatter-{k.replace('.', '_')}.png"))
    return files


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
    ok = [r for r in rows if r.get("status") == "ok" and isinstance(r.get(metric), (int, float))]
    ok.sort(key=lambda r: r[metric])
    cols = keys + [metric] + [c for c in ("tip_nrmse", "spectral_radius_post", "spectral_radius_t1",
                                          "residual_energy_post_frac") if any(c in r for r in rows)]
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
