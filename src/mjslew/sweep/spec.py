"""Sweep files: a base scenario, the plants, and axes over dotted scenario keys.

A sweep is a TOML file (or a built-in name, ``mjslew sweeps``)::

    base = "paper-fig6"              # built-in scenario name or a scenario TOML path
    plants = ["linear", "mujoco"]          # or any of "linear", "mujoco", "fe"
    mode = "grid"                    # grid | zip | random
    [set]                            # optional: fixed overrides applied to every point
    "maneuver.post_s" = 2.0
    [axes]
    "compensator.alpha" = [2.0, 3.0, 5.0, 8.0]
    "actuators.positions" = [[0.25, 0.5, 0.75, 1.0], [0.2, 0.45, 0.7, 0.95]]
    [random]                         # only for mode = "random"
    n = 200
    seed = 1
    ranges = { "beam.EI" = [270.0, 330.0] }

An axis whose values are tables is a *compound* axis: each value sets several keys at once
and the row carries its ``label`` (e.g. ``method = [{label = "ZVD", "maneuver.kind" = "zvd",
"controller.kind" = "none"}, {label = "paper", "controller.kind" = "paper"}]``).

``grid`` is the full product of the axes (the first axis varies slowest), ``zip`` pairs the
i-th values of equal-length axes, ``random`` draws ``n`` points uniformly in the ranges with
``numpy.random.default_rng(seed)`` (the axes, if any, are then cycled through as in ``zip``).
Every point is resolved to a validated :class:`~mjslew.scenario.Scenario` before any work
starts, so a bad key, type or value is one line naming the axis and the value.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from mjslew import scenario as scn
from mjslew.errors import ScenarioError

__all__ = ["SweepSpec", "Point", "builtin_names", "load", "points", "scenario_hash", "user_files", "MODES",
           "MAX_POINTS"]

MODES = ("grid", "zip", "random")
MAX_POINTS = 20_000           # resolving is ~1.3 ms a point: beyond this, split the sweep
RESERVED = ("point", "hash", "status", "message", "failed_plant", "t_fail", "condition", "wall_s", "host",
            "tf_s", "worker_peak_rss_MiB", "diagnostics_error")       # row fields an axis cannot be named
SWEEP_PLANTS = ("linear", "mujoco", "fe")      # fe: the optional Exudyn plant (pip install 'mjslew[fe]')
_TOP_KEYS = {"base", "plants", "mode", "set", "axes", "random", "description", "metric", "name"}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    Attributes
    ----------
    name : str
        The built-in's name or the file's stem (titles of the report).
    base : str
        Built-in scenario name or scenario TOML path every point starts from.
    plants : tuple of str
        Plants flown at every point (``"linear"``, ``"mujoco"``, ``"fe"``).
    mode : str
        ``"grid"``, ``"zip"`` or ``"random"``.
    axes : tuple of (str, tuple)
        Dotted scenario key and its values, in file order.
    fixed : tuple of (str, value)
        Overrides applied to every point (the ``[set]`` table).
    n, seed : int
        Random mode: number of draws and the seed of ``numpy.random.default_rng``.
    ranges : tuple of (str, (lo, hi))
        Random mode: uniform ranges per dotted key.
    metric : str
        The row key the report colours its maps by (default per plant tip residual RMS).
    description : str
        One line for ``mjslew sweeps``.
    source : str
        The TOML text the spec was read from (copied into the sweep folder).
    """
    name: str
    base: str
    plants: tuple
    mode: str
    axes: tuple
    fixed: tuple = ()
    n: int = 0
    seed: int = 0
    ranges: tuple = ()
    metric: str = ""
    description: str = ""
    source: str = ""

    def to_toml(self) -> str:
        """The spec as a self-contained sweep file (name and resolved base path included)."""
        import tomli_w
        d = {"name": self.name, "description": self.description, "base": self.base,
             "plants": list(self.plants), "mode": self.mode}
        if self.metric:
            d["metric"] = self.metric
        if self.fixed:
            d["set"] = {k: _thaw(v) for k, v in self.fixed}
        if self.axes:
            d["axes"] = {k: [_thaw(x) for x in v] for k, v in self.axes}
        if self.mode == "random":
            d["random"] = {"n": self.n, "seed": self.seed, "ranges": {k: list(r) for k, r in self.ranges}}
        return tomli_w.dumps(d)

    @property
    def keys(self) -> tuple:
        """The swept dotted keys: the axes, then the random ranges."""
        return tuple(k for k, _ in self.axes) + tuple(k for k, _ in self.ranges)


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index, swept values, resolved scenario and that scenario's hash."""
    index: int
    values: dict
    scenario: object
    hash: str


def builtin_names() -> list:
    """Names of the sweeps shipped with the package (``mjslew sweeps``)."""
    pkg = resources.files("mjslew") / "sweeps"
    return sorted(p.name[:-5] for p in pkg.iterdir() if p.name.endswith(".toml"))


def _read(source: str) -> tuple:
    if source in builtin_names():
        text = (resources.files("mjslew") / "sweeps" / f"{source}.toml").read_text()
        return source, text
    p = Path(source)
    if not p.is_file():
        raise ScenarioError(f"sweep = {source!r}: not a built-in sweep ({', '.join(builtin_names())}) "
                            "and not a TOML file")
    try:
        return p.stem, p.read_bytes().decode("utf-8-sig")       # a BOM (Windows editors) is not TOML
    except UnicodeDecodeError:
        raise ScenarioError(f"sweep = {source!r}: not UTF-8 text; TOML files must be UTF-8") from None
    except OSError as e:
        raise ScenarioError(f"sweep = {source!r}: cannot read ({e.strerror or e})") from None


def load(source: str) -> SweepSpec:
    """Read and check a sweep file or built-in name (structure only; :func:`points` resolves values).

    Raises
    ------
    ScenarioError
        One line naming the key, the value and what is allowed.
    """
    name, text = _read(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"sweep = {source!r}: invalid TOML ({e})") from None
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ScenarioError(f"sweep key {unknown[0]!r}: unknown; allowed: {', '.join(sorted(_TOP_KEYS))}")
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise ScenarioError(f"base = {base!r}: must name a built-in scenario or a scenario TOML path")
    if base not in scn.builtin_names():
        bp = Path(base)
        if not bp.is_absolute() and source not in builtin_names():
            bp = Path(source).resolve().parent / bp         # relative to the sweep file
        if not bp.is_file():
            raise ScenarioError(f"base = {base!r}: not a built-in scenario ({', '.join(scn.builtin_names())}) "
                                "and not a TOML file")
        base = str(bp)
    plants = data.get("plants", ["linear", "mujoco"])
    if isinstance(plants, str):
        plants = [plants]
    if (not isinstance(plants, list) or not plants
            or any(p not in SWEEP_PLANTS for p in plants) or len(set(plants)) != len(plants)):
        raise ScenarioError(f"plants = {plants!r}: must be a non-empty list of distinct 'linear', 'mujoco', 'fe'")
    mode = data.get("mode", "grid")
    if mode not in MODES:
        raise ScenarioError(f"mode = {mode!r}: must be one of {', '.join(MODES)}")
    axes = data.get("axes", {})
    if not isinstance(axes, dict):
        raise ScenarioError(f"axes = {axes!r}: must be a table of dotted key = [values]")
    for k, v in axes.items():
        if not isinstance(v, list):
            raise ScenarioError(f"axes.{k!r} = {v!r}: must be a list of values")
        if not v:
            raise ScenarioError(f"axes.{k!r}: empty axis; give at least one value")
        if all(isinstance(x, dict) for x in v):          # a compound axis: each value sets several keys
            if k in RESERVED or k.split(".")[0] in SWEEP_PLANTS + ("design",):
                raise ScenarioError(f"axes.{k!r}: a row field of that name exists; name the axis otherwise "
                                    f"(reserved: {', '.join(RESERVED)}, linear.*, mujoco.*, fe.*, design.*)")
            if "." in k:
                raise ScenarioError(f"axes.{k!r}: a compound axis (a list of tables) needs a plain name "
                                    "without dots, e.g. method = [{...}, {...}]")
            for x in v:
                if not x or set(x) == {"label"}:
                    raise ScenarioError(f"axes.{k!r}: every table needs at least one dotted scenario key")
                for kk, vv in x.items():
                    if kk == "label":
                        if not isinstance(vv, str) or not vv:
                            raise ScenarioError(f"axes.{k!r}: label = {vv!r} must be a non-empty string")
                    else:
                        _check_key(kk, f"axes.{k}")
            labels = [_compound_label(x) for x in v]
            if len(set(labels)) != len(labels):
                raise ScenarioError(f"axes.{k!r}: two values have the same label {labels!r}")
        else:
            if any(isinstance(x, dict) for x in v):
                raise ScenarioError(f"axes.{k!r}: mixes tables and plain values")
            _check_key(k, "axes")
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise ScenarioError(f"set = {fixed!r}: must be a table of dotted key = value")
    for k in fixed:
        _check_key(k, "set")
    here = None if source in builtin_names() else Path(source).resolve().parent
    fixed = {k: _user_file(k, v, here) for k, v in fixed.items()}
    axes = {k: [({kk: _user_file(kk, vv, here) for kk, vv in x.items()} if isinstance(x, dict)
                 else _user_file(k, x, here)) for x in v] for k, v in axes.items()}
    n = seed = 0
    ranges = {}
    rnd = data.get("random")
    if mode == "random":
        if not isinstance(rnd, dict):
            raise ScenarioError("random: mode = 'random' needs a [random] table with n, seed, ranges")
        bad = sorted(set(rnd) - {"n", "seed", "ranges"})
        if bad:
            raise ScenarioError(f"random.{bad[0]}: unknown; allowed: n, seed, ranges")
        n, seed = rnd.get("n"), rnd.get("seed")
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_POINTS:
            raise ScenarioError(f"random.n = {n!r}: must be an integer in [1, {MAX_POINTS}]")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise ScenarioError(f"random.seed = {seed!r}: must be a non-negative integer (every draw takes a seed)")
        ranges = rnd.get("ranges", {})
        if not isinstance(ranges, dict) or not ranges:
            raise ScenarioError(f"random.ranges = {ranges!r}: must be a non-empty table of key = [lo, hi]")
        for k, r in ranges.items():
            _check_key(k, "random.ranges")
            if (not isinstance(r, list) or len(r) != 2 or not all(_is_num(x) for x in r)
                    or not math.isfinite(r[0]) or not math.isfinite(r[1]) or not r[0] <= r[1]):
                raise ScenarioError(f"random.ranges.{k!r} = {r!r}: must be [lo, hi] with finite lo <= hi")
    elif rnd is not None:
        raise ScenarioError(f"random: only allowed with mode = 'random' (mode = {mode!r})")
    if mode != "random" and not axes:
        raise ScenarioError("axes: a grid or zip sweep needs at least one axis")
    _check_c_and_tf(fixed, axes, ranges)
    if mode == "zip":
        lens = {k: len(v) for k, v in axes.items()}
        if len(set(lens.values())) > 1:
            raise ScenarioError("axes: mode = 'zip' needs equal-length axes, got "
                                + ", ".join(f"{k}: {n_}" for k, n_ in lens.items()))
    seen = {}
    for where, keys in ([("axes", k) for k, v in axes.items() if not all(isinstance(x, dict) for x in v)]
                        + [(f"axes.{k}", kk) for k, v in axes.items() if all(isinstance(x, dict) for x in v)
                           for kk in {kk for x in v for kk in x if kk != "label"}]
                        + [("random.ranges", k) for k in ranges]
                        + [("set", k) for k in fixed]):
        if keys in seen:
            raise ScenarioError(f"{where}: {keys!r} is also set by {seen[keys]}; a key is swept (or set) one way")
        seen[keys] = where
    metric = data.get("metric", "")
    if not isinstance(metric, str):
        raise ScenarioError(f"metric = {metric!r}: must be a row key (string)")
    if metric:
        from mjslew.sweep.worker import metric_keys
        known = metric_keys(plants)
        if metric not in known:
            raise ScenarioError(f"metric = {metric!r}: not a row metric; one of {', '.join(sorted(known))}")
    desc = data.get("description", "")
    return SweepSpec(name=str(data.get("name", name)), base=base, plants=tuple(plants), mode=mode,
                     axes=tuple((k, tuple(_freeze(x) for x in v)) for k, v in axes.items()),
                     fixed=tuple((k, _freeze(v)) for k, v in fixed.items()),
                     n=int(n or 0), seed=int(seed or 0),
                     ranges=tuple((k, (float(r[0]), float(r[1]))) for k, r in ranges.items()),
                     metric=metric, description=str(desc), source=text)


def _user_file(key: str, value, here):
    """A user-file value (``controller.kind`` / ``maneuver.kind`` ``FILE.py:Name``, ``maneuver.file``)
    with a relative path made absolute from ``here``.

    A sweep file's user controller, maneuver or table is found beside the sweep file (as its
    ``base`` is), not beside wherever the command runs; the absolute path is what the
    points, ``DIR/sweep.toml`` and the workers carry.  ``here`` None (a built-in sweep): the
    working directory.  Same rules as a scenario file's (:func:`mjslew.scenario.code_path`,
    :func:`mjslew.scenario.data_path`); any other key or value is returned unchanged.
    """
    for table, k, fix in scn._PATH_KEYS:
        if key == f"{table}.{k}":
            return fix(value, here or Path.cwd())
    return value


def user_files(s, cache=None) -> dict:
    """The user files a resolved scenario runs: ``{absolute path: sha256 hex}``.

    The files of :func:`mjslew.scenario.user_files` (a ``FILE.py:Name`` controller or maneuver,
    a maneuver table); a file that cannot be read hashes as ``"missing"`` (the run then fails
    with its own message).  ``cache`` (a dict, path -> hex) reads each file once over many points.
    """
    out = {}
    cache = {} if cache is None else cache
    for path in scn.user_files(s):
        if path not in cache:
            try:
                cache[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
            except OSError:
                cache[path] = "missing"
        out[path] = cache[path]
    return out


def _is_num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _freeze(v):
    if isinstance(v, dict):
        return {k: _freeze(x) for k, x in v.items()}
    return tuple(_freeze(x) for x in v) if isinstance(v, list) else v


def _thaw(v):
    if isinstance(v, dict):
        return {k: _thaw(x) for k, x in v.items()}
    return [_thaw(x) for x in v] if isinstance(v, tuple) else v


def _compound_label(d: dict) -> str:
    """The row value of a compound axis's table: its ``label``, else ``key=value, ...``."""
    if "label" in d:
        return d["label"]
    return ", ".join(f"{k}={json.dumps(_thaw(v))}" for k, v in d.items())


def _check_c_and_tf(fixed: dict, axes: dict, ranges: dict) -> None:
    """``maneuver.c`` and ``maneuver.tf`` both given by the sweep file ([set], an axis, a compound
    axis or a random range) are the "give exactly one" error, as in a scenario; a [set] value
    of 0 for one of them switches it off (the other is then swept or set)."""
    where = {}
    for k in ("maneuver.c", "maneuver.tf"):
        if k in fixed and fixed[k] != 0:
            where[k] = f"[set] {k} = {fixed[k]!r}"
        elif k in axes:
            where[k] = f"axes.{k}"
        elif k in ranges:
            where[k] = f"random.ranges.{k}"
        else:
            for name, v in axes.items():
                if any(isinstance(x, dict) and k in x for x in v):
                    where[k] = f"axes.{name} (a table sets {k})"
                    break
    if len(where) == 2:
        raise ScenarioError(f"{where['maneuver.c']} and {where['maneuver.tf']}: give exactly one of "
                            "maneuver.c and maneuver.tf (the other is derived); set the other to 0 in [set] "
                            "to switch it off")


def _check_key(key: str, where: str) -> None:
    """A dotted key must name a scenario value (``controller.params.*`` is free-form)."""
    parts = key.split(".")
    if scn._is_appendage_path(parts):                    # appendages.NAME.key: checked on the scenario
        return
    cls = scn.Scenario
    for i, part in enumerate(parts):
        if cls is dict:                                  # controller.params.<anything>
            return
        names = [f.name for f in dataclasses.fields(cls)]
        if part not in names:
            raise ScenarioError(f"{where}.{key!r}: unknown scenario key {'.'.join(parts[:i + 1])!r}; "
                                f"allowed here: {', '.join(names)}")
        tp = scn._unwrap_optional(scn._hints(cls)[part])
        last = i == len(parts) - 1
        if dataclasses.is_dataclass(tp) or tp is dict:
            if last and tp is not dict:
                raise ScenarioError(f"{where}.{key!r}: is a table; sweep one of its keys ({key}.<key>); in TOML "
                                    f"quote a dotted key: \"{key}.<key>\" = ...")
            cls = tp
        elif not last:
            raise ScenarioError(f"{where}.{key!r}: {'.'.join(parts[:i + 1])!r} is a value, not a table")


def _set(data: dict, key: str, value) -> None:
    parts = key.split(".")
    if scn._is_appendage_path(parts):                    # appendages.NAME.key / .segments.I.key
        scn._set_appendage(data, parts, _thaw(value), "sweep")
        return
    cur = data
    for part in parts[:-1]:
        nxt = cur.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"{key}: {part!r} is not a table in the base scenario")
        cur = nxt
    scn._deep_merge(cur, {parts[-1]: _thaw(value)})


def scenario_hash(s) -> str:
    """SHA-256 (first 16 hex digits) of a resolved scenario's canonical JSON (name and text aside)."""
    d = s.to_dict()
    for k in ("name", "description", "reference"):
        d.pop(k, None)
    # keys added since 0.4 hash as before they existed while they hold their defaults
    if d.get("fe") == {"elements": 0, "timestep": 0.0}:
        d.pop("fe")
    if d.get("model", {}).get("residual_flexibility") is False:
        d["model"].pop("residual_flexibility")
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _value_sets(spec: SweepSpec) -> list:
    keys = [k for k, _ in spec.axes]
    vals = [v for _, v in spec.axes]
    if spec.mode == "grid":
        combos = list(itertools.product(*vals))
    elif spec.mode == "zip":
        combos = list(zip(*vals))
    else:
        import numpy as np
        rng = np.random.default_rng(spec.seed)
        lo = np.array([r[0] for _, r in spec.ranges])
        hi = np.array([r[1] for _, r in spec.ranges])
        draws = lo + (hi - lo) * rng.random((spec.n, len(spec.ranges)))
        out = []
        for i in range(spec.n):
            d = {k: v[i % len(v)] for k, v in spec.axes}
            d.update({k: float(draws[i, j]) for j, (k, _) in enumerate(spec.ranges)})
            out.append(d)
        return out
    return [dict(zip(keys, c)) for c in combos]


def count(spec: SweepSpec) -> int:
    """Number of points, without resolving them."""
    if spec.mode == "grid":
        return math.prod(len(v) for _, v in spec.axes)
    if spec.mode == "zip":
        return len(spec.axes[0][1])
    return spec.n


PROGRESS_EVERY = 5000        # points between validation progress lines (a 20 000-point sweep: ~8 s)


def points(spec: SweepSpec, *, progress=None) -> list:
    """Resolve every point to a validated scenario (all checked before any simulation).

    ``progress(done, total)`` is called every :data:`PROGRESS_EVERY` points (sweeps larger
    than that only).

    Raises
    ------
    ScenarioError
        One line naming the swept key(s) and value(s) of the first point that does not
        validate, and why.
    """
    n = count(spec)
    if n > MAX_POINTS:
        raise ScenarioError(f"axes: {n} points; at most {MAX_POINTS} per sweep (split it)")
    base = scn._read_source(spec.base)          # its own file paths are absolute, beside the base file
    out = []
    resolved = set()
    for i, vals in enumerate(_value_sets(spec)):
        if progress is not None and i and i % PROGRESS_EVERY == 0:
            progress(i, n)
        data = json.loads(json.dumps(base))              # deep copy of plain TOML data
        try:
            for k, v in spec.fixed:
                _set(data, k, v)
            for k, v in vals.items():
                if isinstance(v, dict):
                    for kk, vv in v.items():
                        if kk != "label":
                            _set(data, kk, vv)
                else:
                    _set(data, k, v)
            data["name"] = f"{spec.name}-{i:04d}"
            s = scn.validate(scn._from_dict(scn.Scenario, data))
        except ScenarioError as e:
            what = ", ".join(f"{k} = {_show(v)}" for k, v in vals.items())
            raise ScenarioError(f"sweep point {i} ({what}): {e}") from None
        if s.controller is not None and s.controller.kind not in resolved:
            from mjslew.controllers import resolve
            try:
                resolve(s.controller.kind)
            except ScenarioError as e:
                what = ", ".join(f"{k} = {_show(v)}" for k, v in vals.items())
                raise ScenarioError(f"sweep point {i} ({what}): {e}") from None
            resolved.add(s.controller.kind)
        out.append(Point(index=i, values={k: (_compound_label(v) if isinstance(v, dict) else _thaw(v))
                                          for k, v in vals.items()}, scenario=s,
                         hash=scenario_hash(s)))
    return out


def _show(v) -> str:
    return json.dumps(_thaw(v))
