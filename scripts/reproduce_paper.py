"""Reproduce the paper's figures that need no simulation yet: Figs. 4 and 5 (eq. 62 case).

    python scripts/reproduce_paper.py --out OUT_DIR [--scenario riccati-demo]

Writes ``fig4_riccati_deviation.png`` and ``fig5_riccati_deviation.png`` (S_ij(t) / S_bar_0ij
against t for the scenario's alphas) and prints the maximum deviation at each alpha.  The
measurement lives in :mod:`mjslew.riccati` (``demo_deviation_table``), the plotting in
:mod:`mjslew.figures`.  Fig. 4 (S(t_f) = 0.85 S_bar_0) is measured only where S(t) no
longer depends on the end condition (see ``riccati.demo_independent_until``).
"""
import argparse
import sys

from mjslew import figures, scenario


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="output directory for the PNGs")
    p.add_argument("--scenario", default="riccati-demo", help="scenario with a [riccati_demo] table")
    args = p.parse_args(argv)
    s = scenario.load(args.scenario)
    if s.riccati_demo is None:
        print(f"reproduce_paper: error: scenario {args.scenario!r} has no [riccati_demo] table", file=sys.stderr)
        return 2
    res = figures.riccati_figures(s.riccati_demo, args.out)
    print("Fig. 5, S(t_f) = S_bar_0: max deviation of S(t) from S_bar_0 "
          "(paper: < 5 % at alpha = 4, < 0.5 % at alpha = 12)")
    for a, dev, _ in res["fig5"]:
        print(f"  alpha = {a:5g}: {100 * dev:7.3f} %")
    print("Fig. 4, S(t_f) = 0.85 S_bar_0: max deviation where S(t) no longer depends on the end condition")
    for a, dev, t_max in res["fig4"]:
        txt = "no such part of the interval" if dev is None else f"{100 * dev:7.3f} %  (t <= {t_max:.3g} s)"
        print(f"  alpha = {a:5g}: {txt}")
    for f in res["files"]:
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
