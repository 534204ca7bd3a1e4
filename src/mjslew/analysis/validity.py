"""The linear model's validity map: tip NRMSE (MuJoCo vs linear) and peak/L against c."""

from __future__ import annotations

from mjslew import scenario as scn

__all__ = ["validity_map"]


def validity_map(source, overrides=(), cs=(0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5), *, force: bool = False,
                 on_row=None) -> list:
    """Fly scenario ``source`` (+ ``overrides``) on both plants at each hub acceleration c [rad/s^2].

    Every scenario is loaded (validated) before the first run.  Returns one row per c: t_f [s],
    tip NRMSE [-], peak |tip| on each plant [m] and MuJoCo's peak over the beam length [-];
    ``on_row(row, scenario)`` is called as each finishes.
    """
    from mjslew.run import run
    scs = [scn.load(source, list(overrides), replace=[f"maneuver.c={c}"]) for c in cs]
    rows = []
    for c, sc in zip(cs, scs):
        sm = run(sc, quiet=True, force=force).summary
        rows.append({"c": c, "tf_s": sc.maneuver.duration, "tip_nrmse": sm["tip_nrmse"],
                     "linear_max_abs_tip_m": sm["linear"]["max_abs_tip_m"],
                     "mujoco_max_abs_tip_m": sm["mujoco"]["max_abs_tip_m"],
                     "peak_over_L": sm["mujoco"]["max_abs_tip_m"] / sc.length})
        if on_row is not None:
            on_row(rows[-1], sc)
    return rows
