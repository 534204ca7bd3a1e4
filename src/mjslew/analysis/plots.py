"""Matplotlib figures (Agg canvas; files only, never a window).

Figures are made as ``matplotlib.figure.Figure`` on an Agg canvas, not through pyplot: no
global figure manager, no backend selection, and matplotlib is imported only when a figure
is drawn (the per-run tip/hub plots use :mod:`mjslew.analysis.pngplot` instead).
"""

from __future__ import annotations

import numpy as np

from mjslew.io import atomic_path
from mjslew.units import m_to_ft

__all__ = ["tip_plot", "hub_plot", "effort_plot", "tip_angle_plot", "validity_plot", "save"]

COLORS = {"linear": "tab:blue", "mujoco": "tab:red", "fe": "tab:green", "linear_rf": "tab:purple"}
STYLE = {"linear": "--", "mujoco": "-", "fe": ":", "linear_rf": "-."}


def _subplots(nrows=1, *, figsize, sharex=False):
    """A Figure on its own Agg canvas and its axes (pyplot.subplots without pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, 1, sharex=sharex)


def save(fig, path) -> None:
    """Write a figure as PNG (120 dpi) atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        Destination file; written in PNG format whatever its suffix.
    """
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")


def _marks(ax, t1, tf):
    for t, lab in ((t1, "$t_1$"), (tf, "$t_f$")):
        if t is None:                                 # a maneuver without a single switch t_1
            continue
        ax.axvline(t, color="0.6", lw=0.8, ls=":")
        ax.text(t, 1.0, lab, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8)


def tip_plot(trajs: dict, *, t1: float, tf: float, title: str = ""):
    """Tip displacement [ft] of every plant on one axis (the paper's Figs. 2, 3, 6, 7)."""
    fig, ax = _subplots(figsize=(7, 3.6))
    for name, tr in trajs.items():
        ax.plot(tr.t, m_to_ft(tr.tip), STYLE.get(name, "-"), color=COLORS.get(name), lw=1.2, label=name)
    _marks(ax, t1, tf)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tip displacement [ft]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def effort_plot(trajs: dict, *, t1: float, tf: float, title: str = ""):
    """Control effort against t [s]: the hub torque T3 [N m] (feedforward plus perturbation, as
    applied) and, when the beam has actuators, each beam torque T_e,i [N m] (one colour per
    actuator, the plant's line style).  The matplotlib twin of the run folder's effort.png
    (:func:`mjslew.analysis.outputs.effort_png`)."""
    n_beam = max((tr.controls.shape[1] - 3 for tr in trajs.values()), default=0)
    fig, axes = _subplots(2 if n_beam else 1, figsize=(7, 5 if n_beam else 3.6), sharex=True)
    axes = list(np.atleast_1d(axes))
    for name, tr in trajs.items():
        axes[0].plot(tr.t, tr.controls[:, 2], STYLE.get(name, "-"), color=COLORS.get(name), lw=1, label=name)
        for j in range(tr.controls.shape[1] - 3):
            axes[-1].plot(tr.t, tr.controls[:, 3 + j], STYLE.get(name, "-"), color=f"C{(j + 2) % 10}", lw=1,
                          label=f"{name} $T_{{e{j + 1}}}$")
    axes[0].set_ylabel("hub torque $T_3$ [N m]")
    if n_beam:
        axes[-1].set_ylabel("beam torques $T_e$ [N m]")
    for a in axes:
        _marks(a, t1, tf)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title, fontsize=10)
    return fig


def _angle_panels(trajs: dict, angle, *, t1, tf, label, ideal_label, title):
    """Top: an angle against the commanded slew; bottom: its deviation from it."""
    fig, (a1, a2) = _subplots(2, figsize=(7, 5), sharex=True)
    any_tr = next(iter(trajs.values()))
    a1.plot(any_tr.t, np.degrees(any_tr.theta0), color="0.5", lw=3, alpha=0.4, label=ideal_label)
    for name, tr in trajs.items():
        a1.plot(tr.t, np.degrees(angle(tr)), STYLE.get(name, "-"), color=COLORS.get(name), lw=1, label=name)
        a2.plot(tr.t, np.degrees(angle(tr) - tr.theta0), STYLE.get(name, "-"), color=COLORS.get(name), lw=1)
    for a in (a1, a2):
        _marks(a, t1, tf)
        a.grid(alpha=0.3)
    a1.set_ylabel(f"{label} [deg]")
    a2.set_ylabel(rf"{label} $-\ \theta_0$ [deg]")
    a2.set_xlabel("t [s]")
    a1.legend(fontsize=8)
    a1.set_title(title, fontsize=10)
    return fig


def hub_plot(trajs: dict, *, t1: float, tf: float, title: str = ""):
    """Hub angle and its deviation from the commanded slew."""
    return _angle_panels(trajs, lambda tr: tr.hub[:, 2], t1=t1, tf=tf, label="hub angle",
                         ideal_label="commanded", title=title)


def tip_angle_plot(trajs: dict, *, t1: float, tf: float, title: str = ""):
    """Fig. 8: total angular displacement of the tip section against the ideal on-off maneuver."""
    return _angle_panels(trajs, lambda tr: tr.tip_angle, t1=t1, tf=tf, label="tip angle",
                         ideal_label="ideal on-off maneuver", title=title)


def validity_plot(rows: list, *, L: float, targets=((0.02, 0.01), (0.1, 0.02))):
    """tip NRMSE and peak deflection / L against c (linear-model validity map)."""
    c = np.array([r["c"] for r in rows])
    e = np.array([r["tip_nrmse"] for r in rows])
    pk = np.array([r["mujoco_max_abs_tip_m"] for r in rows]) / L
    pl = np.array([r["linear_max_abs_tip_m"] for r in rows]) / L
    fig, (a1, a2) = _subplots(2, figsize=(6.5, 6), sharex=True)
    a1.loglog(c, 100 * e, "o-", color="k")
    for tc, tv in targets:
        a1.plot([tc], [100 * tv], "v", color="tab:green", ms=9, label=f"target at c = {tc}")
    a1.set_ylabel("tip NRMSE, MuJoCo vs linear [%]")
    a1.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8)
    a2.loglog(c, pk, "o-", color=COLORS["mujoco"], label="MuJoCo")
    a2.loglog(c, pl, "s--", color=COLORS["linear"], label="linear")
    a2.set_xlabel(r"hub angular acceleration c [rad/s$^2$] (180$^\circ$ slew)")
    a2.set_ylabel("peak |tip| / L")
    a2.grid(alpha=0.3, which="both")
    a2.legend(fontsize=8)
    a1.set_title("Validity of the quasimodal linear model", fontsize=10)
    return fig
