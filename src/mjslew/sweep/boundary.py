"""Where along one numeric axis of a sweep a design stops being stable, per plant, with few runs.

For each combination of the sweep's *other* axes (a grid sweep), along the axis KEY:

1. **Bracket.** The predicted spectral radius (:mod:`mjslew.analysis.margins`: the
   compensator's exact per-step maps closed with the linear plant and with the linearised
   MuJoCo chain; a design and three linearisations, no flight) at every value the sweep lists
   for KEY, on two criteria, each searched on its own: ``post``, the post-maneuver loop
   (exact for small motions after t_f), and ``slew``, the larger of the loops frozen at t_0+
   and t_1 (a frozen-time estimate of the slew: on paper-fig6 at 16 links, alpha = 10.0-10.34
   is stable after t_f but diverges at 0.6 s during the slew, where the frozen t_0+ loop has
   radius 1.014-1.016; a frozen loop only slightly unstable for a few seconds need not grow
   visibly, so ``slew`` is the conservative one: its rows also give ln of the frozen loops'
   amplification over the slew at both ends, measured on that layout: alpha = 8.5 flies
   (ln amplification 6.2), 9.0 diverges (26)).  Adjacent values where the verdict flips (radius < 1 on one side, >= 1 on the other)
   bracket a crossing; the first such bracket (ascending KEY) is the one reported, and the
   number of flips is kept.  A design that fails (a condition of the paper) is neither side.
2. **Bisect** each bracket on the same prediction until it is at most ``tol`` wide: the
   crossing is stated as that interval (its midpoint the estimate), to ``tol`` on KEY.
3. **Confirm** by flying both ends of the final bracket on that plant (the sweep engine's
   process pool, :class:`mjslew.sweep.engine.ProcessPool`, and its worker
   :func:`mjslew.sweep.worker.run_point`): the stable end must finish without divergence with
   a decaying tip envelope after t_f, the unstable end must diverge or grow.  A flight that
   does otherwise is a disagreement, flagged in the row.

Predictions run on a :class:`concurrent.futures.ProcessPoolExecutor` of spawned workers with
BLAS pinned to one thread (:func:`mjslew.sweep.worker.worker_env`; the engine's pool only runs
flights), one evaluation per task, every unfinished combination's next evaluation in the same
round.  Every evaluation and every flight is a row appended (fsync) to
``DIR/boundary.jsonl`` (:class:`mjslew.sweep.results.ResultsFile`) as it finishes, keyed by
the scenario hash (``pred:<plants>:`` / ``fly:<plant>:`` prefixes); a rerun of the same command reuses
every stored row (latest wins), so a killed search resumes where it stopped.  The table
(``boundary.md``, ``boundary.json``) and the plot (``boundary.png``) are written at the end,
each atomically.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import sys
import time
from pathlib import Path

from mjslew.errors import ScenarioError

__all__ = ["BOUNDARY_PLANTS", "predict", "Search", "find_boundaries", "markdown", "plot", "flight_growth"]

BOUNDARY_PLANTS = ("linear", "mujoco")     # the plants with a predicted spectral radius
CRITERIA = ("post", "slew")                 # the post-maneuver loop; the frozen t0+ / t1 loops
MAX_BISECT = 40                             # bisection rounds at most (tol / range >= 1e-12)


def predict(task: dict) -> dict:
    """One prediction (runs on a worker): the spectral radius per plant.

    ``task``: ``scenario`` (resolved), ``plants``.  Returns a row: ``status`` ``"ok"`` with
    ``rho.<plant>.post``, ``.t0``, ``.t1`` (the post-maneuver loop and the loops frozen at
    t_0+ and t_1), ``rho.<plant>.slew``, the larger frozen one (dimensionless), and
    ``ln_amp.<plant>.slew``, ln of the frozen loops' amplification over the slew, the sum of
    max(0, ln rho_tk / dt) x (t_1 - t_0 for t0, t_f - t_1 for t1); or
    ``"design_failed"`` (``condition``), or ``"error"`` (``message``); ``wall_s``.
    """
    from mjslew.errors import DesignConditionError, MjslewError
    from mjslew.sweep.worker import _limit_threads
    _limit_threads()
    t0 = time.perf_counter()
    row = {"status": "ok", "message": ""}
    try:
        from mjslew.analysis import margins as mg
        from mjslew import maneuvers
        s = task["scenario"]
        times = ("post", "t0") + (("t1",) if getattr(maneuvers.from_scenario(s), "t1", None) is not None else ())
        ls = mg.scenario_loops(s, times=times, plants=tuple(task["plants"]))
        for (name, tk), lp in ls.loops.items():
            row[f"rho.{name}.{tk}"] = lp.radius()
        man = maneuvers.from_scenario(s)
        t1 = getattr(man, "t1", None)
        spans = {"t0": (t1 if t1 is not None else man.tf) - man.t0, "t1": man.tf - t1 if t1 is not None else 0.0}
        for name in task["plants"]:
            row[f"rho.{name}.slew"] = max(row[f"rho.{name}.{tk}"] for tk in times if tk != "post")
            # ln of the frozen loops' amplification over the slew: sum of max(0, ln rho / dt) x span
            row[f"ln_amp.{name}.slew"] = sum(max(0.0, math.log(row[f"rho.{name}.{tk}"]) / ls.dt) * spans[tk]
                                             for tk in times if tk != "post")
    except DesignConditionError as e:
        row.update(status="design_failed", condition=e.condition, message=str(e))
    except MjslewError as e:
        row.update(status="error", message=str(e))
    except Exception as e:                                   # noqa: BLE001 - a row, never a crash
        row.update(status="error", message=f"{type(e).__name__}: {e}")
    row["wall_s"] = time.perf_counter() - t0
    return row


def flight_growth(t, tip, tf: float) -> float:
    """Growth rate [1/s] of a flight's tip envelope after t_f (0.1 s windows, from t_f + 0.1 s).

    NaN when fewer than three windows fit.  A decaying loop gives a negative rate, a growing
    one a positive rate (near the boundary both are small: that is what the tolerance buys).
    """
    import numpy as np
    from mjslew.analysis.margins import measured_growth
    t = np.asarray(t)
    if t.size == 0 or t[-1] - (tf + 0.1) < 0.3:
        return float("nan")
    return measured_growth(t, tip, tf + 0.1, float(t[-1]), window=0.1)


@dataclasses.dataclass
class Search:
    """The state of one combination's search along KEY (``combo``: the other axes' values)."""
    combo: dict
    grid: list                                   # the sweep's values of KEY, ascending
    evals: dict = dataclasses.field(default_factory=dict)    # value -> prediction row
    brackets: dict = dataclasses.field(default_factory=dict)  # plant -> [lo, hi] (or None)
    done: dict = dataclasses.field(default_factory=dict)      # plant -> verdict text when settled
    flips: dict = dataclasses.field(default_factory=dict)     # plant -> number of flips on the grid

    def side(self, v, plant):
        """True (stable), False (unstable) or None (no verdict: design failed, error)."""
        r = self.evals.get(v)
        if r is None or r.get("status") != "ok" or r.get(f"rho.{plant}") is None:
            return None
        return bool(r[f"rho.{plant}"] < 1.0)        # plant: a target "<plant>.<criterion>"


def _point(sp, key, value, combo, overrides):
    """The resolved sweep point with KEY = value and the other axes at ``combo``."""
    from mjslew.sweep import spec as specmod
    axes = [(k, (combo[k],) if k in combo else v) for k, v in sp.axes if k != key]
    axes.append((key, (value,)))
    fixed = tuple(sp.fixed) + tuple(overrides)
    one = dataclasses.replace(sp, axes=tuple((k, v) for k, v in axes), mode="grid", fixed=fixed)
    return specmod.points(one)[0]


def _combos(sp, key):
    others = [(k, v) for k, v in sp.axes if k != key]
    if not others:
        return [{}]
    return [dict(zip([k for k, _ in others], c)) for c in itertools.product(*[v for _, v in others])]


def _check(sp, key, tol, overrides):
    if sp.mode != "grid":
        raise ScenarioError(f"sweep {sp.name!r}: mode = {sp.mode!r}; boundary needs a grid sweep (axes, no random draws)")
    keys = [k for k, _ in sp.axes]
    if key not in keys:
        raise ScenarioError(f"--axis {key!r}: not an axis of sweep {sp.name!r}; its axes: {', '.join(keys)}")
    vals = dict(sp.axes)[key]
    if len(vals) < 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals):
        raise ScenarioError(f"--axis {key!r}: needs at least two numeric values (has {list(vals)!r})")
    span = max(vals) - min(vals)
    if tol is not None and not (tol > 0 and math.isfinite(tol)):
        raise ScenarioError(f"--tol {tol!r}: must be a positive number (units of {key})")
    plants = [p for p in sp.plants if p in BOUNDARY_PLANTS]
    if not plants:
        raise ScenarioError(f"sweep {sp.name!r}: plants {list(sp.plants)!r}; boundary predicts linear and mujoco only")
    tol = span / 100.0 if tol is None else float(tol)
    return sorted(float(x) for x in set(vals)), plants, tol


class _Inline:
    """Runs predictions in this process (tests; ``workers = 0``)."""
    name = "this process"

    def map(self, fn, tasks):
        for t in tasks:
            yield t, fn(t)

    def close(self):
        pass


class _Pool:
    """Spawned worker processes for predictions, BLAS pinned to one thread each."""

    def __init__(self, workers):
        self.workers = workers
        self.name = f"process pool, {workers} worker(s)"
        self.ex = None

    def map(self, fn, tasks):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from mjslew.sweep.engine import workers_ignore_sigint
        from mjslew.sweep.worker import worker_env
        if self.ex is None:
            env = worker_env()
            saved = {k: os.environ.get(k) for k in env}
            os.environ.update(env)
            try:
                self.ex = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"))
                with workers_ignore_sigint():
                    futs = {self.ex.submit(fn, t): i for i, t in enumerate(tasks)}
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
        else:
            futs = {self.ex.submit(fn, t): i for i, t in enumerate(tasks)}
        for f in as_completed(futs):
            yield tasks[futs[f]], f.result()

    def close(self):
        if self.ex is not None:
            procs = list(getattr(self.ex, "_processes", {}).values())
            self.ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()


def find_boundaries(sp, key: str, out, *, tol: float | None = None, overrides=(), workers: int | None = None,
                    fly: bool = True, quiet: bool = True, force: bool = False, executor=None) -> dict:
    """Locate the stability boundary along ``key`` for every combination of the other axes.

    Parameters
    ----------
    sp : mjslew.sweep.spec.SweepSpec
        A grid sweep; ``key`` one of its numeric axes.
    out : folder for boundary.jsonl (rows, resumable), boundary.md, boundary.json, boundary.png.
    tol : bracket width to stop at [units of key]; default 1 % of the axis's range.
    overrides : extra ``(dotted key, value)`` pairs set on every point (like the sweep's [set]).
    workers : processes (default: cores); 0 runs the predictions and the flights in this process.
    fly : confirm the final brackets by flights.
    executor : where the flights run - a sweep executor (:class:`mjslew.sweep.engine.ProcessPool`
        or :class:`~mjslew.sweep.engine.DaskCluster`); default a process pool of ``workers``.
        The predictions always run here (a pool of ``workers``): each is a linearisation.

    Returns
    -------
    dict : ``key``, ``tol``, ``plants``, ``rows`` (one per combination x plant: ``lo``, ``hi``
        the final bracket [units of key], ``crossing`` its midpoint, ``direction``
        (``"stable->unstable"`` as key grows, or the reverse), ``flips`` on the sweep's grid,
        ``verdict`` (``"crossing"``, ``"stable throughout"``, ``"unstable throughout"``,
        ``"no verdict"``), the flights' statuses and growth rates [1/s], ``confirmed``
        (True / False / None) and ``note``), ``predictions`` and ``flights`` (counts).
    """
    from mjslew.io import _check_parent_writable, _locked
    from mjslew.sweep.results import ResultsFile
    grid, plants, tol = _check(sp, key, tol, overrides)
    targets = [f"{p}.{c}" for p in plants for c in CRITERIA]
    span = grid[-1] - grid[0]
    out = Path(out)
    if out.exists() and not out.is_dir():
        from mjslew.errors import OutputError
        raise OutputError(f"--out {str(out)!r}: is a file, not a directory")
    if out.is_dir() and any(out.iterdir()) and not (out / "boundary.jsonl").exists():
        from mjslew.errors import OutputError
        raise OutputError(f"--out {str(out)!r}: holds other files and no boundary.jsonl; choose a new or empty folder")
    combos = _combos(sp, key)
    # every point a search can start from is resolved (validated) before any work
    for c in combos:
        for v in grid:
            _point(sp, key, v, c, overrides)
    _check_parent_writable(out, "--out")
    searches = [Search(combo=c, grid=list(grid)) for c in combos]
    ex = _Inline() if workers == 0 else _Pool(int(workers or os.cpu_count() or 1))
    n_pred = n_fly = 0
    with _locked(out, "--out"):
        out.mkdir(parents=True, exist_ok=True)
        store = ResultsFile(out / "boundary.jsonl")
        latest = store.latest()

        def evaluate(requests):
            """requests: list of (search, value) -> fill search.evals, rows stored."""
            nonlocal n_pred
            tasks, owners = [], []
            for srch, v in requests:
                p = _point(sp, key, v, srch.combo, overrides)
                h = f"pred:{'+'.join(plants)}:{p.hash}"   # rows hold rho for these plants only
                if h in latest and latest[h].get("status") in ("ok", "design_failed"):
                    srch.evals[v] = latest[h]
                    continue
                tasks.append({"scenario": p.scenario, "plants": plants, "hash": h, "value": v})
                owners.append(srch)
            by_hash = {}
            for t, o in zip(tasks, owners):
                by_hash.setdefault(t["hash"], []).append(o)
            uniq = list({t["hash"]: t for t in tasks}.values())
            for t, row in ex.map(predict, [dict(scenario=t["scenario"], plants=t["plants"], hash=t["hash"],
                                                value=t["value"]) for t in uniq]):
                row = {"hash": t["hash"], "kind": "prediction", key: t["value"], **row}
                row.update({k: _plain(v) for k, v in by_hash[t["hash"]][0].combo.items()})
                store.append(_json_ready(row))
                latest[t["hash"]] = row
                n_pred += 1
                for o in by_hash[t["hash"]]:
                    o.evals[t["value"]] = row
                if not quiet:
                    rhos = ", ".join(f"{p_} {row.get(f'rho.{p_}', float('nan')):.6f}" for p_ in plants
                                     if row.get(f"rho.{p_}") is not None)
                    print(f"  predict {key} = {t['value']:.6g} {_combo_text(by_hash[t['hash']][0].combo)}: "
                          f"{rhos or row['status']}", file=sys.stderr, flush=True)

        try:
            # 1. the sweep's own values
            evaluate([(s_, v) for s_ in searches for v in grid])
            for s_ in searches:
                for p in targets:
                    sides = [(v, s_.side(v, p)) for v in grid]
                    known = [(v, sd) for v, sd in sides if sd is not None]
                    flips = [(a, b) for (a, sa), (b, sb) in zip(known, known[1:]) if sa != sb]
                    s_.flips[p] = len(flips)
                    if not known:
                        s_.done[p] = "no verdict"
                    elif not flips:
                        s_.done[p] = "stable throughout" if known[0][1] else "unstable throughout"
                    else:
                        s_.brackets[p] = [flips[0][0], flips[0][1]]
            # 2. bisection rounds: every open bracket's midpoint in one round
            for _ in range(MAX_BISECT):
                req = []
                for s_ in searches:
                    mids = set()
                    for p, (lo, hi) in s_.brackets.items():
                        if p not in s_.done and hi - lo > tol * (1 + 1e-9):
                            mids.add(0.5 * (lo + hi))
                    req += [(s_, m) for m in sorted(mids)]
                if not req:
                    break
                evaluate(req)
                for s_ in searches:
                    for p, (lo, hi) in list(s_.brackets.items()):
                        if p in s_.done or hi - lo <= tol * (1 + 1e-9):
                            continue
                        m = 0.5 * (lo + hi)
                        sm, slo = s_.side(m, p), s_.side(lo, p)
                        if sm is None:
                            s_.done[p] = f"no verdict at {key} = {m:.6g} ({s_.evals[m].get('status')})"
                        elif sm == slo:
                            s_.brackets[p] = [m, hi]
                        else:
                            s_.brackets[p] = [lo, m]
            # 3. flights at both ends of each final bracket
            flights = {}
            if fly:
                from mjslew.sweep.engine import ProcessPool
                tasks = []
                for i, s_ in enumerate(searches):
                    for tg, (lo, hi) in s_.brackets.items():
                        if tg in s_.done:
                            continue
                        p = tg.split(".")[0]
                        for v in (lo, hi):
                            pt = _point(sp, key, v, s_.combo, overrides)
                            h = f"fly:{p}:{pt.hash}"
                            if h in latest and latest[h].get("status") in ("ok", "diverged"):
                                flights[h] = latest[h]
                                continue
                            if any(x["hash"] == h for x in tasks):
                                continue
                            tasks.append(dict(index=len(tasks), values={key: v, **{k: _plain(x) for k, x in
                                                                                   s_.combo.items()}},
                                              hash=h, scenario=pt.scenario, plants=(p,), diagnostics=False,
                                              keep=True, force=force))
                if tasks:
                    if not quiet:
                        print(f"boundary: flying {len(tasks)} bracket end(s)", file=sys.stderr, flush=True)
                    if executor is not None:
                        rows = executor.map(tasks)
                    elif workers == 0:
                        from mjslew.sweep.worker import run_point
                        rows = (run_point(t) for t in tasks)
                    else:
                        rows = ProcessPool(min(int(workers or os.cpu_count() or 1), len(tasks))).map(tasks)
                    for row in rows:
                        arrays = row.pop("_arrays", None) or {}
                        p = row["hash"].split(":")[1]
                        tf = row.get("tf_s")
                        g = float("nan")
                        if f"{p}_t" in arrays and tf is not None:
                            g = flight_growth(arrays[f"{p}_t"], arrays[f"{p}_tip_m"], tf)
                        row.update(kind="flight", plant=p, growth_per_s=g)
                        store.append(_json_ready(row))
                        latest[row["hash"]] = row
                        flights[row["hash"]] = row
                        n_fly += 1
                        if not quiet:
                            print(f"  fly {p} {key} = {row[key]:.6g}: {row['status']}, tip growth {g:.3g} 1/s",
                                  file=sys.stderr, flush=True)
        finally:
            ex.close()
        table = _table(sp, key, tol, targets, searches, flights, overrides, fly)
        result = {"sweep": sp.name, "key": key, "tol": tol, "range": [grid[0], grid[-1]], "plants": plants,
                  "rows": table, "predictions": n_pred, "flights": n_fly,
                  "stored_rows": len(latest), "dense_grid_equivalent": len(combos) * (int(math.ceil(span / tol)) + 1)}
        from mjslew.io import to_jsonable, write_json, write_text
        write_json(out / "boundary.json", _json_ready(to_jsonable(result)))
        write_text(out / "boundary.md", markdown(result))
        plot(result, out / "boundary.png")
    return result


def _combo_text(combo):
    return "(" + ", ".join(f"{k} = {_plain(v)}" for k, v in combo.items()) + ")" if combo else ""


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return v.get("label") or {k: _plain(x) for k, x in v.items()}
    return v


def _json_ready(x):
    if isinstance(x, dict):
        return {k: _json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_ready(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _table(sp, key, tol, targets, searches, flights, overrides, fly):
    rows = []
    for s_ in searches:
        for p in targets:
            r = {**{k: _plain(v) for k, v in s_.combo.items()}, "plant": p.split(".")[0],
                 "criterion": p.split(".")[1], "flips": s_.flips.get(p, 0),
                 "lo": None, "hi": None, "crossing": None, "direction": None, "verdict": None,
                 "stable_end": None, "unstable_end": None, "stable_flight": None, "unstable_flight": None,
                 "stable_growth_per_s": None, "unstable_growth_per_s": None, "confirmed": None, "note": ""}
            if p in s_.done and p not in s_.brackets:
                r["verdict"] = s_.done[p]
                rows.append(r)
                continue
            if p in s_.done:
                r["verdict"] = s_.done[p]
            lo, hi = s_.brackets[p]
            st_lo = s_.side(lo, p)
            r.update(lo=lo, hi=hi, crossing=0.5 * (lo + hi), verdict=r["verdict"] or "crossing",
                     direction="stable->unstable" if st_lo else "unstable->stable",
                     stable_end=lo if st_lo else hi, unstable_end=hi if st_lo else lo,
                     rho_lo=s_.evals[lo].get(f"rho.{p}"), rho_hi=s_.evals[hi].get(f"rho.{p}"))
            if p.endswith(".slew"):
                q = p.replace(".slew", "")
                r.update(ln_amp_lo=s_.evals[lo].get(f"ln_amp.{q}.slew"), ln_amp_hi=s_.evals[hi].get(f"ln_amp.{q}.slew"))
            if s_.flips.get(p, 0) > 1:
                r["note"] = f"{s_.flips[p]} flips on the sweep's grid; the first is reported. "
            if fly and r["verdict"] == "crossing":
                fs, fu = (flights.get(f"fly:{p.split('.')[0]}:{_point(sp, key, v, s_.combo, overrides).hash}")
                          for v in (r["stable_end"], r["unstable_end"]))
                if fs is not None and fu is not None:
                    gs, gu = fs.get("growth_per_s"), fu.get("growth_per_s")
                    gs = float("nan") if gs is None else gs
                    gu = float("nan") if gu is None else gu
                    ok_s = fs["status"] == "ok" and not gs > 0
                    ok_u = fu["status"] == "diverged" or gu > 0
                    r.update(stable_flight=fs["status"], unstable_flight=fu["status"],
                             stable_growth_per_s=gs, unstable_growth_per_s=gu, confirmed=bool(ok_s and ok_u))
                    if not ok_s:
                        r["note"] += (f"DISAGREE: predicted stable at {key} = {r['stable_end']:.6g}, the flight "
                                      f"{fs['status']} (tip growth {gs:.3g} 1/s). ")
                    if not ok_u:
                        r["note"] += (f"DISAGREE: predicted unstable at {key} = {r['unstable_end']:.6g}, the flight "
                                      f"{fu['status']} with tip growth {gu:.3g} 1/s (near the boundary the "
                                      "predicted growth is small too). ")
            rows.append(r)
    return rows


def _fmt(x, f=".4g"):
    return "-" if x is None else format(x, f)


def markdown(res: dict) -> str:
    """boundary.md: the crossing per combination and plant, predicted and confirmed."""
    key = res["key"]
    other = [k for k in (res["rows"][0] if res["rows"] else {}) if k not in _ROW_FIELDS]
    head = other + ["plant", "criterion", f"{key} crossing (bracket)", "direction", "flips", "rho at ends",
                    "flights (stable / unstable end)", "tip growth [1/s]", "confirmed", "note"]
    out = [f"# Stability boundary along {key}: {res['sweep']}", "",
           f"Predicted spectral radius on two criteria, each searched alone: post (the post-maneuver loop, exact "
           f"for small motions) and slew (the larger of the loops frozen at t0+ and t1, a frozen-time estimate); "
           f"a design and three linearisations per point, bracketed on "
           f"the sweep's values {res['range'][0]:g}..{res['range'][1]:g} and bisected to a bracket of at most "
           f"{res['tol']:.4g} (the stated tolerance on {key}); both ends flown on that plant to confirm. "
           f"{res['predictions']} predictions and {res['flights']} flights in this invocation "
           f"(a dense grid at the tolerance: {res['dense_grid_equivalent']} flights).", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in res["rows"]:
        cells = [str(r.get(k)) for k in other] + [r["plant"], r["criterion"]]
        if r["lo"] is None:
            cells += [r["verdict"], "-", str(r["flips"]), "-", "-", "-", "-", r["note"]]
        else:
            cells += [f"{r['crossing']:.4g} ({r['lo']:.4g}, {r['hi']:.4g})", r["direction"], str(r["flips"]),
                      f"{_fmt(r.get('rho_lo'), '.6f')} / {_fmt(r.get('rho_hi'), '.6f')}"
                      + (f" (ln amplification over the slew {_fmt(r.get('ln_amp_lo'), '.3g')} / "
                         f"{_fmt(r.get('ln_amp_hi'), '.3g')})" if r["criterion"] == "slew" else ""),
                      f"{r['stable_flight'] or '-'} / {r['unstable_flight'] or '-'}",
                      f"{_fmt(r['stable_growth_per_s'], '.3g')} / {_fmt(r['unstable_growth_per_s'], '.3g')}",
                      {True: "yes", False: "**no**", None: "-"}[r["confirmed"]], r["note"]]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


_ROW_FIELDS = {"plant", "criterion", "flips", "lo", "hi", "crossing", "direction", "verdict", "stable_end", "unstable_end",
               "stable_flight", "unstable_flight", "stable_growth_per_s", "unstable_growth_per_s", "confirmed",
               "note", "rho_lo", "rho_hi", "ln_amp_lo", "ln_amp_hi"}


def plot(res: dict, path) -> None:
    """boundary.png: the crossing along KEY (error bar: the final bracket) over the other axes'
    combinations, one series per plant; combinations without a crossing marked at the axis ends."""
    import numpy as np
    from mjslew.analysis.plots import _subplots, save
    rows = res["rows"]
    other = [k for k in (rows[0] if rows else {}) if k not in _ROW_FIELDS]
    labels = []
    for r in rows:
        lab = ", ".join(str(r.get(k)) for k in other) or "all"
        if lab not in labels:
            labels.append(lab)
    fig, ax = _subplots(1, figsize=(max(6.0, 1.2 * len(labels) + 3), 4.5))
    colors = {"linear": "tab:blue", "mujoco": "tab:red"}
    lo_ax, hi_ax = res["range"]
    targets = list(dict.fromkeys((r["plant"], r["criterion"]) for r in rows))
    for j, (p, crit) in enumerate(targets):
        xs, ys, es, xn, yn = [], [], [], [], []
        for r in rows:
            if (r["plant"], r["criterion"]) != (p, crit):
                continue
            x = labels.index(", ".join(str(r.get(k)) for k in other) or "all") + (j - 0.5 * (len(targets) - 1)) * 0.12
            if r["crossing"] is not None:
                xs.append(x)
                ys.append(r["crossing"])
                es.append(0.5 * (r["hi"] - r["lo"]))
            else:
                xn.append(x)
                yn.append(hi_ax if r["verdict"] == "stable throughout" else lo_ax)
        for r in rows:                                   # the flights: + flew, x diverged
            if (r["plant"], r["criterion"]) != (p, crit) or r["crossing"] is None:
                continue
            x = labels.index(", ".join(str(r.get(k)) for k in other) or "all") + (j - 0.5 * (len(targets) - 1)) * 0.12
            for end, st in ((r["stable_end"], r["stable_flight"]), (r["unstable_end"], r["unstable_flight"])):
                if st is not None:
                    ax.plot([x + 0.04], [end], "x" if st == "diverged" else "+", color="k", ms=5)
        mk = "o" if crit == "post" else "s"
        if xs:
            ax.errorbar(xs, ys, yerr=es, fmt=mk, color=colors.get(p, "k"), capsize=3, label=f"{p}, {crit}: crossing")
        if xn:
            ax.plot(xn, yn, mk, color=colors.get(p, "k"), mfc="none", ls="none",
                    label=f"{p}, {crit}: no crossing (drawn at the end it holds to)")
    ax.set_xticks(np.arange(len(labels)))
    ax.set_xticklabels(labels, rotation=20, ha="right", fontsize=7)
    ax.set_ylabel(res["key"])
    ax.set_ylim(lo_ax - 0.05 * (hi_ax - lo_ax), hi_ax + 0.05 * (hi_ax - lo_ax))
    ax.grid(True, lw=0.3)
    ax.plot([], [], "k+", label="flight at a bracket end: flew")
    ax.plot([], [], "kx", label="flight at a bracket end: diverged")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"{res['sweep']}: stability boundary along {res['key']} (predicted, tol {res['tol']:.3g})")
    save(fig, path)
