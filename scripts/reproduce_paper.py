"""Reproduce the paper's Figs. 2-8 on both plants and write claims.md (thin wrapper).

    python scripts/reproduce_paper.py --out OUT_DIR [--no-alternatives] [--no-search]
    python scripts/reproduce_paper.py --out OUT_DIR --only-riccati      # Figs. 4 and 5 only

Same as ``mjslew figures``; the work lives in :mod:`mjslew.analysis.reproduce` (Figs. 2, 3, 6-8,
claims table, alternatives, alpha search) and :mod:`mjslew.analysis.figures` (Figs. 4, 5: the eq. 62
Riccati demo, measured by ``riccati.demo_deviation_table``; Fig. 4 only where S(t) no longer
depends on the end condition, see ``riccati.demo_independent_until``).
"""
import argparse
import sys

from mjslew.analysis import figures
from mjslew import scenario
from mjslew.analysis.reproduce import reproduce


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--only-riccati", action="store_true", help="only Figs. 4 and 5")
    p.add_argument("--no-alternatives", action="store_true")
    p.add_argument("--no-search", action="store_true")
    args = p.parse_args(argv)
    if not args.only_riccati:
        reproduce(args.out, alternatives=not args.no_alternatives, alpha_search=not args.no_search)
        return 0
    res = figures.riccati_figures(scenario.load("riccati-demo").riccati_demo, args.out)
    print("Fig. 5, S(t_f) = S_bar_0: max deviation (paper: < 5 % at alpha = 4, < 0.5 % at alpha = 12)")
    for a, dev, _ in res["fig5"]:
        print(f"  alpha = {a:5g}: {100 * dev:7.3f} %")
    print("Fig. 4, S(t_f) = 0.85 S_bar_0: max deviation where S(t) no longer depends on the end condition")
    for a, dev, t_max in res["fig4"]:
        print(f"  alpha = {a:5g}: " + ("no such part of the interval" if dev is None
                                       else f"{100 * dev:7.3f} %  (t <= {t_max:.3g} s)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
