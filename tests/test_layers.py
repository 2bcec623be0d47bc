"""The import graph of ``src/codesign``, read with ``ast`` (nothing is imported): no circle
between modules, and every import between packages points down the layer order that
docs/architecture.md ("Layers") states.

Every ``import`` statement counts: at module level, under ``if TYPE_CHECKING:`` and
inside a function (a deferred import is still a dependency)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
ARCHITECTURE = REPO / "docs" / "architecture.md"

Edge = tuple[str, str, int]  # (importing module, imported module, line)


def modules(src: Path) -> dict[str, Path]:
    """Every module under ``src`` by dotted name (a package by its ``__init__``)."""
    found = {}
    for path in sorted(src.rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def imports(src: Path) -> list[Edge]:
    """Each import of one module of ``src`` by another (the nearest module it names)."""
    found = modules(src)
    edges = []
    for name, path in found.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                targets = [f"{base}.{alias.name}" for alias in node.names] or [base]
                targets = [t if t in found else base for t in targets]
            else:
                continue
            for target in targets:
                while target and target not in found:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    edges.append((name, target, node.lineno))
    return edges


def circles(edges: list[Edge]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    graph: dict[str, set[str]] = {}
    for a, b, _ in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while (w := stack.pop()) != v:
                component.append(w)
            if component:
                found.append(sorted([v, *component]))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def stated_layers(text: str) -> dict[str, int]:
    """Package -> layer number from the numbered list of the "## Layers" section."""
    section = text.split("\n## Layers\n", 1)[1].split("\n## ", 1)[0]
    layers = {}
    for line in section.splitlines():
        if m := re.match(r"(\d+)\. (.*)", line):
            for package in re.findall(r"`(codesign[\w.]*)`", m.group(2).split(":")[0]):
                layers[package] = int(m.group(1))
    return layers


def package_of(module: str) -> str:
    """``codesign.sim.rollout`` -> ``codesign.sim``; a top-level module is its own."""
    return ".".join(module.split(".")[:2])


def against_layers(edges: list[Edge], layers: dict[str, int], src: Path) -> list[str]:
    """One line per import of a package from its own or a higher layer."""
    wrong = []
    for a, b, line in edges:
        pa, pb = package_of(a), package_of(b)
        if pa != pb and layers[pb] >= layers[pa]:
            wrong.append(f"{modules(src)[a].relative_to(src)}:{line}: {a} imports {b} "
                         f"(layer {layers[pa]} may import only layers below it; {pb} is "
                         f"layer {layers[pb]})")
    return sorted(wrong)


def test_no_module_imports_another_in_a_circle() -> None:
    assert circles(imports(SRC)) == []


def test_every_package_sits_in_one_stated_layer() -> None:
    layers = stated_layers(ARCHITECTURE.read_text())
    packages = {package_of(m) for m in modules(SRC)} - {"codesign"}
    assert sorted(packages - set(layers)) == [], "packages missing from docs/architecture.md"
    assert sorted(set(layers) - packages) == [], "docs/architecture.md names no such package"


def test_imports_point_down_the_stated_layers() -> None:
    layers = stated_layers(ARCHITECTURE.read_text())
    layers["codesign"] = 0  # the root package's __init__ imports nothing
    assert against_layers(imports(SRC), layers, SRC) == []


@pytest.fixture
def tangled(tmp_path: Path) -> Path:
    """A package ``p`` whose ``a`` and ``b`` import each other (one deferred, one typed)."""
    (tmp_path / "p" / "low").mkdir(parents=True)
    (tmp_path / "p" / "__init__.py").write_text("")
    (tmp_path / "p" / "low" / "__init__.py").write_text("from p.a import X\n")
    (tmp_path / "p" / "a.py").write_text("def f():\n    from p import b\n")
    (tmp_path / "p" / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import f\n")
    return tmp_path


def test_the_walk_sees_deferred_and_typing_only_imports(tangled: Path) -> None:
    assert circles(imports(tangled)) == [["p.a", "p.b"]]
    wrong = against_layers(imports(tangled), {"p.low": 1, "p.a": 2, "p.b": 3}, tangled)
    assert wrong == ["p/a.py:2: p.a imports p.b (layer 2 may import only layers below it; "
                     "p.b is layer 3)",
                     "p/low/__init__.py:1: p.low imports p.a (layer 1 may import only layers "
                     "below it; p.a is layer 2)"]
