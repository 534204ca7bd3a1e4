"""Sweep throughput: runs per minute at 1 and 2 workers, process pool and Dask (one run).

    python scripts/bench_sweep.py [POINTS]

A small paper-fig6 sweep (alpha varied, post_s = 1 s, both plants, diagnostics on) is run
four times into fresh folders: process pool with 1 and 2 workers, Dask LocalCluster with 1 and
2 workers.  Printed: wall, runs/min, the 1 -> 2 worker ratio per executor (2 cores: ideal 2),
and the peak resident memory per worker.  Worker start-up (spawn, imports, numba cache load)
is inside the wall, as it is for a user.
"""
import sys
import tempfile
import time
from pathlib import Path

from mjslew.sweep import engine, spec


def _spec(tmp: Path, n: int):
    alphas = ", ".join(f"{2.0 + 0.5 * i:.1f}" for i in range(n))
    p = tmp / "bench.toml"
    p.write_text(f'base = "paper-fig6"\nplants = ["linear", "mujoco"]\n[set]\n"maneuver.post_s" = 1.0\n'
                 f'[axes]\n"compensator.alpha" = [{alphas}]\n')
    return spec.load(str(p))


def sweep_bench(n: int = 8) -> dict:
    """Runs/min for each executor and worker count; returns the table it prints."""
    out = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sp = _spec(tmp, n)
        for label, ex in (("pool-1", engine.ProcessPool(1)), ("pool-2", engine.ProcessPool(2)),
                          ("dask-1", engine.DaskCluster(local=1)), ("dask-2", engine.DaskCluster(local=2))):
            t = time.perf_counter()
            o = engine.run_sweep(sp, tmp / label, executor=ex, quiet=True, report=False)
            wall = time.perf_counter() - t
            rss = max((r.get("worker_peak_rss_MiB") or 0.0) for r in o.rows)
            out[label] = (wall, 60.0 * o.ran / wall, rss)
    print(f"sweep throughput ({n} points of paper-fig6, post_s = 1 s, both plants, diagnostics on):")
    for label, (wall, rpm, rss) in out.items():
        print(f"  {label:8s} wall {wall:6.1f} s   {rpm:6.1f} runs/min   peak RSS/worker {rss:6.0f} MiB")
    for ex in ("pool", "dask"):
        print(f"  {ex}: 2 workers / 1 worker = {out[ex + '-2'][1] / out[ex + '-1'][1]:.2f} (ideal 2 on 2 idle cores)")
    return out


if __name__ == "__main__":
    sweep_bench(int(sys.argv[1]) if len(sys.argv) > 1 else 8)
