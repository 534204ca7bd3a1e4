"""Single-point mutation audit of the test suite: does the suite notice a physics bug?

    python scripts/mutation_audit.py scripts/mutation_lists/after.py --out audit.json [--only aQ1,aR3]

A mutation list is a Python file defining

    MUTATIONS = [(id, description, [(file under src/mjslew, old text, new text), ...]), ...]

Several edits in one mutation put the *same* bug in more than one place (e.g. the Python
controller and its compiled twin, ``controller.py`` + ``fastcb.py``). Each ``old`` text must
occur exactly once in its file, otherwise the mutation is reported as invalid and skipped.

The tree (without .git) is copied once to a scratch directory; for each mutation the edits
are applied there, ``python -m pytest -x -q`` runs with ``PYTHONPATH`` pointing at the copy,
"caught" means a non-zero exit, and the files are restored. The worktree is never touched.

Import isolation: an editable install of mjslew elsewhere (a ``.pth`` path entry) would win
over the copy as soon as that other tree has ``src/mjslew/__init__.py`` (a regular package
beats a namespace portion), so a ``sitecustomize`` in the scratch directory removes every
sys.path entry that holds another ``mjslew`` package, and the driver checks before starting
that ``mjslew`` resolves to the copy. Run one audit at a time with OPENBLAS_NUM_THREADS=1.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SITECUSTOMIZE = '''\
import os, sys
_keep = os.environ.get("MJSLEW_AUDIT_SRC", "")
def _other_mjslew(p):
    return p != _keep and os.path.isdir(os.path.join(p, "mjslew"))
sys.path[:] = [p for p in sys.path if not _other_mjslew(p)]
'''


def load(path):
    spec = importlib.util.spec_from_file_location("mutation_list", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.MUTATIONS


def run_one(work: Path, env: dict, edits, timeout: float, tests=()):
    originals = {}
    for f, old, new in edits:
        p = work / "src" / "mjslew" / f
        cur = p.read_text()
        originals.setdefault(p, cur)
        if cur.count(old) != 1:
            for q, txt in originals.items():
                q.write_text(txt)
            return None, f"invalid: {cur.count(old)} matches of {old!r} in {f}"
        p.write_text(cur.replace(old, new))
    # a fresh numba cache per mutation: numba invalidates a cached function only when its own
    # file changes, so a kernel that calls a mutated function in another file (fastcb.kernel ->
    # plants.kernels.measure_into) would otherwise keep the unmutated copy
    cache = tempfile.mkdtemp(prefix="numba-cache-")
    try:
        r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                           cwd=work, env=dict(env, NUMBA_CACHE_DIR=cache), capture_output=True, text=True,
                           timeout=timeout)
        lines = r.stdout.strip().splitlines()
        failed = [ln for ln in lines if ln.startswith(("FAILED", "ERROR"))]
        return r.returncode != 0, (failed[0] if failed else lines[-1] if lines else r.stderr[-300:])
    except subprocess.TimeoutExpired:
        return True, "timeout"
    finally:
        shutil.rmtree(cache, ignore_errors=True)
        for q, txt in originals.items():
            q.write_text(txt)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mutations", help="Python file defining MUTATIONS")
    ap.add_argument("--out", default="mutation_audit.json")
    ap.add_argument("--only", default="", help="comma-separated mutation ids")
    ap.add_argument("--root", default=str(ROOT), help="tree to audit (default: this repository)")
    ap.add_argument("--timeout", type=float, default=600.0, help="per-mutation pytest timeout [s]")
    ap.add_argument("--first", default="", help="comma-separated test files to run first (same suite, "
                    "only the order changes: with -x a caught mutation then stops sooner)")
    a = ap.parse_args(argv)
    only = set(filter(None, a.only.split(",")))
    scratch = Path(tempfile.mkdtemp(prefix="mjslew-mutation-"))
    work = scratch / "tree"
    shutil.copytree(a.root, work, ignore=shutil.ignore_patterns(".git", "__pycache__", "*.egg-info", "out"))
    site = scratch / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    src = str(work / "src")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([src, str(site)]), MJSLEW_AUDIT_SRC=src,
               OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"))
    where = subprocess.run([sys.executable, "-c", "import mjslew.model.mjcf as m; print(m.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True).stdout.strip()
    if not where.startswith(src):
        print(f"mjslew resolves to {where!r}, not to the copy under audit; stopping", file=sys.stderr)
        return 2
    first = [f for f in a.first.split(",") if f]
    tests = first + sorted(str(p.relative_to(work)) for p in (work / "tests").rglob("test_*.py")
                           if str(p.relative_to(work)) not in first) if first else []
    results = []
    try:
        for mid, desc, edits in load(a.mutations):
            if only and mid not in only:
                continue
            t = time.perf_counter()
            caught, how = run_one(work, env, edits, a.timeout, tests)
            res = {"id": mid, "description": desc, "caught": caught, "by": how,
                   "seconds": round(time.perf_counter() - t, 1)}
            results.append(res)
            print(f"{mid:6s} {'invalid' if caught is None else 'caught ' if caught else 'ESCAPED'}  {desc}  [{how[:100]}]",
                  flush=True)
            Path(a.out).write_text(json.dumps(results, indent=1))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    valid = [r for r in results if r["caught"] is not None]
    n = sum(r["caught"] for r in valid)
    print(f"caught {n}/{len(valid)} = {100.0 * n / max(len(valid), 1):.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
