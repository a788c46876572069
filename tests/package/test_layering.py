"""The package's import graph: no cycle between modules or between layers, and the layers in order.

Every `import` and `from ... import` in the sources counts, at module level or inside a function.
Layers, bottom up: the shared modules (ifpc.conventions, ifpc.manifest, ifpc.bundled, ifpc.templates), derive,
runtime, sim, verify, and the command line (ifpc.cli) on top. A module may import its own layer
or one below, never one above.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
# import name -> source folder, as pyproject.toml maps them
ROOTS = {"ifpc": REPO / "core", "ifpc.derive": REPO / "derive", "ifpc.runtime": REPO / "runtime",
         "ifpc.sim": REPO / "sim", "ifpc.verify": REPO / "verify", "ifpc.templates": REPO / "templates"}
LAYERS = [("ifpc.conventions", "ifpc.manifest", "ifpc.bundled", "ifpc.templates"), ("ifpc.derive",), ("ifpc.runtime",),
          ("ifpc.sim",), ("ifpc.verify",), ("ifpc.cli",)]


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, root in ROOTS.items():
        for path in sorted(root.rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join((pkg, *parts))] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The ifpc modules that `name` imports, resolved to modules of MODULES."""
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" for a in node.names] + [mod]
        for t in targets:
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t != name and t.startswith("ifpc"):
                found.add(t)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    for i, group in enumerate(LAYERS):
        if any(module == g or module.startswith(g + ".") for g in group):
            return i
    return -1   # the bare `ifpc` package


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of a directed graph as a list of nodes, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_graph_is_read():
    # the check below must see real edges, or it could not fail
    assert "ifpc.derive.codegen" in GRAPH["ifpc.derive.pipeline"]
    assert "ifpc.derive.pipeline" in GRAPH["ifpc.cli"]
    assert len(MODULES) > 30


def test_no_module_cycle():
    assert _cycle(GRAPH) is None, " -> ".join(_cycle(GRAPH))


def test_no_package_cycle():
    def pkg(m):
        parts = m.split(".")
        return ".".join(parts[:2]) if len(parts) > 1 else m
    graph: dict[str, set[str]] = {}
    for m, deps in GRAPH.items():
        graph.setdefault(pkg(m), set()).update(pkg(d) for d in deps if pkg(d) != pkg(m))
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _layer(m) >= 0))
def test_imports_go_down(module):
    up = sorted(d for d in GRAPH[module] if _layer(d) > _layer(module))
    assert not up, f"{module} (layer {LAYERS[_layer(module)][0]}) imports a layer above it: {', '.join(up)}"


def test_cycle_detector_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
