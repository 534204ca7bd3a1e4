"""The package's shape: no import cycles, a docstring on every public entry point, a curated API."""
import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

import mjslew

SRC = Path(mjslew.__file__).parent


def _modules():
    return sorted(m.name for m in pkgutil.walk_packages(mjslew.__path__, "mjslew.")
                  if not m.name.endswith("__main__"))


def _module_file(name):
    rel = name.split(".")[1:]
    p = SRC.joinpath(*rel)
    return p / "__init__.py" if p.is_dir() else p.with_suffix(".py")


def _top_level_imports(name):
    """mjslew modules imported at module level (not inside functions: those are lazy on purpose)."""
    tree = ast.parse(_module_file(name).read_text())
    pkg = name if _module_file(name).name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module is not None or isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            if base.startswith("mjslew"):
                for a in node.names:
                    cand = f"{base}.{a.name}"
                    out.add(cand if _is_module(cand) else base)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("mjslew")}
    return {m for m in out if m != name}


def _is_module(name):
    rel = name.split(".")[1:]
    p = SRC.joinpath(*rel)
    return p.is_dir() or p.with_suffix(".py").exists()


def test_import_graph_has_no_cycles():
    graph = {m: _top_level_imports(m) for m in _modules()}
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in graph.get(m, ()):
            if state.get(n) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = "done"
    for m in graph:
        if m not in state:
            visit(m)


def _public(mod):
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n in vars(mod) if not n.startswith("_")]
    for n in names:
        obj = getattr(mod, n)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and getattr(obj, "__module__", "") == mod.__name__:
            yield n, obj
            if inspect.isclass(obj):
                for m, f in vars(obj).items():
                    if not m.startswith("_") and (inspect.isfunction(f) or isinstance(f, (property, classmethod))):
                        yield f"{n}.{m}", f


@pytest.mark.parametrize("name", _modules())
def test_every_public_entry_point_has_a_docstring(name):
    mod = importlib.import_module(name)
    assert (mod.__doc__ or "").strip(), f"module {name} has no docstring"
    missing = []
    for qual, obj in _public(mod):
        doc = obj.__doc__ if isinstance(obj, property) else inspect.getdoc(getattr(obj, "__func__", obj))
        if not (doc or "").strip():
            missing.append(qual)
    assert not missing, f"{name}: no docstring on {', '.join(missing)}"


def test_curated_api():
    for n in mjslew.__all__:
        assert getattr(mjslew, n) is not None
    assert mjslew.__version__.count(".") == 2
