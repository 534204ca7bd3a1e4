"""Figures of the compensator design (Agg backend; files only): the paper's Figs. 4 and 5."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjslew.io import atomic_path
from mjslew.control.riccati import demo_deviation_table

__all__ = ["worst_entry", "riccati_deviation_figure", "riccati_figures", "save_png"]


def worst_entry(sol, *, t_max: float = np.inf) -> tuple[int, int]:
    """(i, j) of the entry with the largest scaled deviation from X_bar up to ``t_max``."""
    sel = sol.t <= t_max
    d = np.sqrt(np.abs(np.diag(sol.X_bar)))
    dev = (np.abs(sol.X[sel] - sol.X_bar) / np.outer(d, d)).max(axis=0)
    i, j = np.unravel_index(int(np.argmax(dev)), dev.shape)
    return int(min(i, j)), int(max(i, j))


def riccati_deviation_figure(rows: list[dict], *, title: str = ""):
    """The worst entry of S(t) against t for each alpha, as a ratio to S_bar_0 (Figs. 4/5).

    Plotted is 1 + (S_ij(t) - S_bar_ij) / sqrt(S_bar_ii S_bar_jj): on the diagonal exactly
    the paper's S_11(t) / S_bar_011, off it the scaled deviation the measure uses
    (:func:`mjslew.control.riccati.relative_deviation`), so curve and quoted maximum agree.
    ``rows`` as returned by :func:`mjslew.control.riccati.demo_deviation_table`.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for r in rows:
        sol = r["solution"]
        i, j = worst_entry(sol, t_max=sol.t[-1] if r["t_max"] is None else r["t_max"])
        dev = r["max_deviation"]
        lab = rf"$\alpha$ = {r['alpha']:g}" + ("" if dev is None else f"  (max dev {100 * dev:.2g} %)")
        scale = np.sqrt(sol.X_bar[i, i] * sol.X_bar[j, j])
        ax.plot(sol.t, 1.0 + (sol.X[:, i, j] - sol.X_bar[i, j]) / scale, lw=1.2,
                label=lab + f", S$_{{{i + 1}{j + 1}}}$")
        if r["t_max"] is not None and r["t_max"] < sol.t[-1]:
            ax.axvline(r["t_max"], color=ax.lines[-1].get_color(), lw=0.6, ls=":")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$1 + (S_{ij}(t) - \bar S_{0,ij}) / \sqrt{\bar S_{0,ii} \bar S_{0,jj}}$")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def save_png(fig, path) -> None:
    """Write a figure atomically and close it."""
    import matplotlib.pyplot as plt
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def riccati_figures(demo, out_dir, *, alphas=None) -> dict:
    """Figs. 4 (S(t_f) = 0.85 S_bar_0) and 5 (S(t_f) = S_bar_0) as PNGs in ``out_dir``.

    Returns
    -------
    dict with ``fig4`` and ``fig5``: lists of (alpha, max deviation or None, end of the
    measured window) and ``files``: the paths written.
    """
    out = Path(out_dir)
    res, files = {}, []
    for key, scale, title in (
            ("fig4", 0.85, r"Fig. 4: $S(t_f) = 0.85\,\bar S_0$ (dotted: end of the end-condition-free part)"),
            ("fig5", 1.0, r"Fig. 5: $S(t_f) = \bar S_0$")):
        rows = demo_deviation_table(demo, alphas=alphas, S1_scale=scale)
        path = out / f"{key}_riccati_deviation.png"
        save_png(riccati_deviation_figure(rows, title=title), path)
        files.append(str(path))
        res[key] = [(r["alpha"], r["max_deviation"], r["t_max"]) for r in rows]
    res["files"] = files
    return res
