"""No import cycles among the project's modules (static: the import statements of every file).

An edge a -> b is an import of b (or of a name from b) in a. Module-level imports are what runs
when a module is imported: a cycle there can fail with a partially initialised module depending
on who imports first. Imports inside functions (the lazy imports of optional or heavy parts)
cannot fail that way, but a cycle through them still ties two modules together; both graphs are
checked. A package's __init__ importing its own submodules (its re-exports) is not a cycle.
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("vista", "vista_kernels", "experiments")


def module_files() -> dict[str, pathlib.Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _target(name: str, modules: dict) -> str | None:
    """The project module `name` refers to (itself, or the package holding a name imported from it)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph(lazy: bool) -> dict[str, set[str]]:
    """module -> project modules it imports (module level only, or every import when `lazy`)."""
    modules = module_files()
    graph = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        nodes = ast.walk(tree) if lazy else ast.iter_child_nodes(tree)
        is_package = path.name == "__init__.py"
        for node in nodes:
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = name if is_package else name.rpartition(".")[0]
                    for _ in range(node.level - 1):
                        anchor = anchor.rpartition(".")[0]
                    base = f"{anchor}.{base}" if base else anchor
                targets = [f"{base}.{alias.name}" for alias in node.names] or [base]
            for target in targets:
                found = _target(target, modules)
                if found is None or found == name:
                    continue
                if is_package and found.startswith(name + "."):
                    continue  # a package re-exporting its submodules
                graph[name].add(found)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return out


def test_no_module_level_import_cycles():
    assert cycles(import_graph(lazy=False)) == []


def test_no_import_cycles_through_lazy_imports():
    assert cycles(import_graph(lazy=True)) == []


def test_the_check_sees_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
