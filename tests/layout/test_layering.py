"""The packages' floors, checked on the source: every import of every module (at module level or
inside a function, ``import_module("...")`` with a literal too), resolved to our modules.

Floors: ``experiments`` (top: studies, methods, the command line, the registries) may import
``models``, ``scenes`` and the engine; ``models`` (observation sources) the engine and
``scenes``; ``scenes`` (scene scripts, world, renderer) nothing of ours; the engine
``g2tr_belief`` nothing of the other three. No cycle between packages, nor between modules.
"""

from __future__ import annotations

import ast
from collections.abc import Collection, Iterator
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("g2tr_belief", "models", "scenes", "experiments")
#: What each package may import of ours (itself always).
ALLOWED = {"g2tr_belief": set(), "scenes": set(), "models": {"g2tr_belief", "scenes"},
           "experiments": {"g2tr_belief", "models", "scenes"}}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _imports(name: str, path: Path, modules: Collection[str]) -> Iterator[tuple[str, int]]:
    """(imported module, line) for every import in the file; relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            for a in node.names:  # ``from pkg import submodule`` imports the submodule
                sub = f"{mod}.{a.name}"
                yield (sub if sub in modules else mod), node.lineno
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                   or (isinstance(node.func, ast.Name)
                       and node.func.id in ("import_module", "__import__")))):
            yield node.args[0].value, node.lineno


def _ours(target: str, modules: dict[str, Path]) -> str | None:
    """The module of ours that ``target`` names (the longest known prefix), or None."""
    parts = target.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in modules:
            return cand
    return None


def _graph() -> nx.DiGraph:
    modules = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(modules)
    for name, path in modules.items():
        for target, line in _imports(name, path, modules):
            dep = _ours(target, modules)
            if dep is not None and dep != name:
                g.add_edge(name, dep, line=line)
    return g


def test_the_walk_sees_the_imports_it_should() -> None:
    """The walker resolves relative, lazy and ``from pkg import module`` imports."""
    g = _graph()
    assert g.has_edge("g2tr_belief.belief", "g2tr_belief.observations")  # from .observations
    assert g.has_edge("experiments.cli", "experiments.registry")
    assert g.has_edge("experiments.cli", "scenes")  # lazy: inside a function
    assert g.has_edge("experiments.table1", "models.simulated")
    assert g.has_edge("g2tr_belief.belief", "g2tr_belief.checkpoint")  # from . import checkpoint
    assert not g.has_edge("g2tr_belief.belief", "g2tr_belief")  # ... which is not the package
    assert len(g) > 60


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_only_lower_floors(package: str) -> None:
    g = _graph()
    bad = [f"{a} -> {b} (line {g.edges[a, b]['line']})" for a, b in g.edges
           if a.split(".")[0] == package and b.split(".")[0] != package
           and b.split(".")[0] not in ALLOWED[package]]
    assert bad == [], f"{package} imports a floor it must not:\n" + "\n".join(bad)


def test_no_cycle_between_packages() -> None:
    g = _graph()
    pk = nx.DiGraph()
    pk.add_nodes_from(PACKAGES)
    pk.add_edges_from((a.split(".")[0], b.split(".")[0]) for a, b in g.edges
                      if a.split(".")[0] != b.split(".")[0])
    assert list(nx.simple_cycles(pk)) == []
    assert set(pk.edges) <= {(a, b) for a, allowed in ALLOWED.items() for b in allowed}


def test_no_import_cycle_between_modules() -> None:
    """No module imports another that imports it back, directly or round a loop, lazy imports
    inside functions included."""
    assert list(nx.simple_cycles(_graph())) == []
