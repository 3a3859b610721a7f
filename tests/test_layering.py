"""The package's layers, read from the source with ``ast``: data flows one way.

    robots < checks, schema < model < plant < control < task < sim < metrics, plots, report, viewer < experiments < cli

A lower layer never imports a higher one at module level. Function-level (lazy) imports of a higher
layer are allowed only where documented: ``exosmc.sim.result.Result.metrics`` and ``.plot``.
Controllers never see the plant: nothing in ``exosmc.control`` imports ``exosmc.plant``, lazily or not.
No module imports itself through a chain of modules of its own layer (no import cycle inside a
layer), counting function-level imports too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import exosmc

PACKAGE_DIR = Path(exosmc.__file__).resolve().parent

#: Layer rank of each top-level part of the package (lower number = lower layer).
LAYERS = {
    "robots": 0,
    "jit": 0, "simd": 0, "elementary": 0, "libm": 0, "blas": 0, "interrupts": 0, "packing": 0, "checks": 1, "plugins": 1, "schema": 1, "files": 1, "failures": 0,
    "cgen": 1,
    "model": 2,
    "plant": 3,
    "control": 4,
    "task": 5,
    "sim": 6,
    "metrics": 7, "plots": 7, "report": 7, "viewer": 7,
    "experiments": 8,
    "cli": 9,
}

#: The documented lazy upward imports: (importing module, function, imported module).
ALLOWED_LAZY = {
    ("exosmc.sim.result", "metrics", "exosmc.metrics"),
    ("exosmc.sim.result", "plot", "exosmc.plots"),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _layer(module: str) -> int | None:
    """Layer of a module of the package; None for the package root (the public facade)."""
    parts = module.split(".")
    if parts[0] != "exosmc":
        raise ValueError(module)
    if len(parts) == 1:
        return None
    return LAYERS[parts[1]]


def _resolve(node: ast.ImportFrom, importer: str, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imported(node, importer: str, is_package: bool) -> list[str]:
    """Modules of the package an import statement imports (``from exosmc import plant`` -> exosmc.plant)."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        module = _resolve(node, importer, is_package)
        names = []
        for alias in node.names:
            candidate = f"{module}.{alias.name}"
            names.append(candidate if candidate in MODULES else module)
    return [n for n in names if n == "exosmc" or n.startswith("exosmc.")]


def _imports(module: str):
    """(imported module, enclosing function or None, line) for every import in ``module``."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    found = []

    def visit(node, function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for name in _imported(child, module, is_package):
                    found.append((name, function, child.lineno))
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, getattr(child, "name", "<lambda>") if function is None else function)
            else:
                visit(child, function)

    visit(tree, None)
    return found


def _root_layer() -> int:
    """The package root re-exports parts of the package: importing it costs its highest import."""
    return max(_layer(name) for name, function, _ in _imports("exosmc") if function is None and name != "exosmc")


def _effective_layer(name: str) -> int:
    layer = _layer(name)
    return _root_layer() if layer is None else layer


def test_every_module_is_parsed_and_belongs_to_a_layer():
    assert len(MODULES) > 30
    for module in MODULES:
        if module != "exosmc":
            assert module.split(".")[1] in LAYERS, f"{module} is in no layer; add it to LAYERS"


def test_the_package_root_re_exports_only_layers_below_metrics():
    # ``import exosmc`` stays light (no matplotlib, no experiments) and safe for lower layers' users.
    assert _root_layer() <= LAYERS["sim"]


def test_module_level_imports_respect_the_layer_order():
    violations = []
    for module in MODULES:
        if module == "exosmc":
            continue
        own = _layer(module)
        for name, function, line in _imports(module):
            if function is None and _effective_layer(name) > own:
                violations.append(f"{MODULES[module].relative_to(PACKAGE_DIR.parent)}:{line}: {module} imports {name}")
    assert not violations, "lower layer imports a higher one at module level:\n" + "\n".join(violations)


def test_lazy_upward_imports_only_where_documented():
    found, undocumented = set(), []
    for module in MODULES:
        if module == "exosmc":
            continue
        own = _layer(module)
        for name, function, line in _imports(module):
            if function is not None and _effective_layer(name) > own:
                key = (module, function, name)
                found.add(key)
                if key not in ALLOWED_LAZY:
                    undocumented.append(f"{MODULES[module].relative_to(PACKAGE_DIR.parent)}:{line}: "
                                        f"{module}.{function}() imports {name}")
    assert not undocumented, "undocumented lazy import of a higher layer:\n" + "\n".join(undocumented)
    # The documented ones exist (the test would be vacuous if the parsing missed function bodies).
    assert found == ALLOWED_LAZY


def test_controllers_never_import_the_plant():
    offenders = [f"{module}:{line} imports {name}" + (f" (in {function}())" if function else "")
                 for module in MODULES if module == "exosmc.control" or module.startswith("exosmc.control.")
                 for name, function, line in _imports(module)
                 if name == "exosmc.plant" or name.startswith("exosmc.plant.") or name == "exosmc"]
    assert not offenders, "exosmc.control must not see the plant:\n" + "\n".join(offenders)


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports, at module level or inside functions."""
    return {module: {name for name, _, _ in _imports(module) if name in MODULES and name != module}
            for module in MODULES}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module, or with a self-edge (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_inside_a_layer():
    graph = import_graph()
    same_layer = {m: {n for n in targets if _layer(n) == _layer(m)} for m, targets in graph.items() if m != "exosmc"}
    found = cycles(same_layer)
    assert not found, "import cycles inside a layer:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_no_import_cycle_at_all():
    # across layers too (the documented lazy imports of Result go up without coming back)
    graph = {m: t for m, t in import_graph().items() if m != "exosmc"}
    assert not cycles({m: {n for n in t if n != "exosmc"} for m, t in graph.items()})


def test_the_cycle_finder_finds_cycles():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"a"}}) == [["a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("source, expected", [
    ("from exosmc.plant import make_plant", ["exosmc.plant"]),
    ("from exosmc import plant", ["exosmc.plant"]),
    ("from exosmc import __version__", ["exosmc"]),
    ("import exosmc.sim.loop as loop", ["exosmc.sim.loop"]),
    ("from . import gains", ["exosmc.control.gains"]),
    ("from ..plant import Plant", ["exosmc.plant"]),
    ("import numpy as np", []),
])
def test_import_resolution_of_this_checker(source, expected):
    node = ast.parse(source).body[0]
    assert _imported(node, "exosmc.control.smc", is_package=False) == expected


#: Functions of sim/ allowed more than 12 parameters: the public entry point (its keywords are the
#: API) and the law slot's adapter (the law kernel's documented signature, 13, plus self).
WIDE = {("exosmc.sim.loop", "simulate"), ("exosmc.sim.adapters", "__call__")}


def test_no_function_of_the_loop_takes_more_than_12_parameters():
    wide = []
    for module, path in MODULES.items():
        if not module.startswith("exosmc.sim"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                count = len(node.args.posonlyargs) + len(node.args.args) + len(node.args.kwonlyargs)
                if count > 12 and (module, node.name) not in WIDE:
                    wide.append(f"{module}.{node.name}: {count}")
    assert wide == []
