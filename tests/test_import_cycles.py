"""No import circle among the modules of ``ai_agent``, ``baselines`` and ``tilted_envs``.

A circle (``evaluate → runner → information_map → evaluate`` was one) works only as long as some of its
imports stay inside functions, and makes every module in it part of every other's import. The graph is read
from the source (``ast``): every ``import`` counts, at module level or inside a function, since a lazy
import closes a circle as soon as it runs. An edge goes from a module to each module it names; the implicit
import of a module's parent packages is not an edge (every package that re-exports its submodules would
close a circle with them).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = [ROOT / "packages" / name / "src" / name for name in ("tilted_envs", "ai_agent", "baselines")]


def modules(roots: list[Path]) -> dict[str, Path]:
    """Dotted module name → source file, of every ``.py`` under the package folders ``roots``."""
    found = {}
    for root in roots:
        for path in root.rglob("*.py"):
            parts = list(path.relative_to(root.parent).with_suffix("").parts)
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def import_graph(sources: dict[str, str]) -> dict[str, set[str]]:
    """Module → the modules of ``sources`` (name → source text) it imports. ``from a import b`` names the
    module ``a.b`` where it is one, else ``a``; relative imports are resolved against the module's package."""
    known = {n.removesuffix(".__init__") for n in sources}
    graph: dict[str, set[str]] = {}
    for name, text in sources.items():
        is_package = name.endswith("__init__")
        module = name.removesuffix(".__init__")
        package = module if is_package else module.rpartition(".")[0]
        edges: set[str] = set()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Import):
                edges.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*parts, base] if base else parts)
                edges.update(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names)
        graph[module] = {e for e in edges if e in known and e != module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The graph's import circles: its strongly connected components of more than one module (Tarjan's
    algorithm, iterative), each sorted, in a sorted list."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return sorted(found)


def sources_of(roots: list[Path]) -> dict[str, str]:
    """Module name (a package as ``<name>.__init__``) → its source text."""
    out = {}
    for name, path in modules(roots).items():
        out[f"{name}.__init__" if path.name == "__init__.py" else name] = path.read_text()
    return out


def test_the_packages_have_no_import_circle() -> None:
    graph = import_graph(sources_of(PACKAGES))
    assert len(graph) > 40  # the walk found the packages' modules
    assert "baselines.information_map" in graph["baselines.runner"]  # and their imports, in functions too
    assert cycles(graph) == []


@pytest.mark.parametrize(
    ("sources", "expected"),
    [
        # The circle this test was written against: each import inside a function.
        (
            {
                "pkg.__init__": "",
                "pkg.evaluate": "def f():\n    from pkg.runner import make\n",
                "pkg.runner": "def g():\n    from pkg.information_map import Recorder\n",
                "pkg.information_map": "def h():\n    from pkg.evaluate import read\n",
            },
            [["pkg.evaluate", "pkg.information_map", "pkg.runner"]],
        ),
        # Two modules, a relative import and a plain one.
        ({"pkg.__init__": "", "pkg.a": "from . import b\n", "pkg.b": "import pkg.a\n"}, [["pkg.a", "pkg.b"]]),
        # A package that imports its submodule, which imports a name of its package: a circle.
        ({"pkg.__init__": "from pkg.a import x\n", "pkg.a": "from pkg import y\n"}, [["pkg", "pkg.a"]]),
        # A chain is no circle, nor is a submodule's implicit import of its parent package.
        ({"pkg.__init__": "from pkg.a import x\n", "pkg.a": "from pkg.b import y\n", "pkg.b": ""}, []),
    ],
)
def test_a_circle_is_found(sources: dict[str, str], expected: list[list[str]]) -> None:
    assert cycles(import_graph(sources)) == expected
