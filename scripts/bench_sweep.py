"""Sweep throughput: runs per minute at 1 and 2 workers, process pool and Dask (one run).

    python scripts/bench_sweep.py [POINTS]

A paper-fig6 sweep (alpha varied, both plants, diagnostics on, the scenario's own 5 s after
t_f) is executed four times: process pool with 1 and 2 workers, Dask LocalCluster with 1 and
2 workers.  Printed per executor: wall including worker start-up (spawn, imports, numba cache
load), the steady rate (rows after each worker's first, over the time they took: what a long
sweep sees), the 1 -> 2 worker ratio of the steady rate (2 cores: ideal 2), and the peak
resident memory per worker.
"""
import sys
import tempfile
import time
from pathlib import Path

from mjslew.sweep import engine, spec


def _points(tmp: Path, n: int):
    alphas = ", ".join(f"{2.0 + 6.0 * i / max(n - 1, 1):.3f}" for i in range(n))
    p = tmp / "bench.toml"
    p.write_text(f'base = "paper-fig6"\nplants = ["linear", "mujoco"]\n[axes]\n"compensator.alpha" = [{alphas}]\n')
    sp = spec.load(str(p))
    return sp, spec.points(sp)


def _measure(ex, pts, plants, workers):
    tasks = [dict(index=p.index, values=p.values, hash=p.hash, scenario=p.scenario, plants=plants,
                  diagnostics=True, keep=False) for p in pts]
    t0 = time.perf_counter()
    arrivals, rss = [], 0.0
    for row in ex.map(tasks):
        arrivals.append(time.perf_counter() - t0)
        rss = max(rss, row.get("worker_peak_rss_MiB") or 0.0)
        assert row["status"] == "ok", row
    wall = arrivals[-1]
    k = workers - 1                          # steady state: after every worker delivered a row
    steady = 60.0 * (len(arrivals) - 1 - k) / (arrivals[-1] - arrivals[k])
    return wall, 60.0 * len(arrivals) / wall, steady, rss


def sweep_bench(n: int = 40) -> dict:
    """Runs/min per executor and worker count; returns the table it prints."""
    out = {}
    with tempfile.TemporaryDirectory() as d:
        sp, pts = _points(Path(d), n)
        for label, ex, w in (("pool-1", engine.ProcessPool(1), 1), ("pool-2", engine.ProcessPool(2), 2),
                             ("dask-1", engine.DaskCluster(local=1), 1), ("dask-2", engine.DaskCluster(local=2), 2)):
            out[label] = _measure(ex, pts, sp.plants, w)
    print(f"sweep throughput ({n} points of paper-fig6, both plants, diagnostics on):")
    for label, (wall, rpm, steady, rss) in out.items():
        print(f"  {label:8s} wall {wall:6.1f} s ({rpm:6.1f} runs/min with start-up)   steady {steady:6.1f} runs/min"
              f"   peak RSS/worker {rss:5.0f} MiB")
    for ex in ("pool", "dask"):
        print(f"  {ex}: steady rate 2 workers / 1 worker = {out[ex + '-2'][2] / out[ex + '-1'][2]:.2f}"
              f"   (target >= 1.8 on an idle 2-core machine)")
    return out


if __name__ == "__main__":
    sweep_bench(int(sys.argv[1]) if len(sys.argv) > 1 else 40)
