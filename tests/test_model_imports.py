"""No module of `railgrip_core/model/` imports one that imports it back, directly or around a circle.

Every import counts, at the top of a module, inside a function or under TYPE_CHECKING, read from the source with
`ast` (so nothing is imported to find them).  The contact-law registry names its laws by import path
(`contact.register(name, ".module:Class")`), which is no import of the contract by the laws' modules.
"""

from __future__ import annotations

import ast

from conftest import REPO

MODEL = REPO / "railgrip_core" / "model"


def imports_within(package_dir) -> dict[str, set[str]]:
    """module -> the modules of the same package it imports (relative imports at level 1)."""
    names = {p.stem for p in package_dir.glob("*.py")}
    graph: dict[str, set[str]] = {}
    for path in package_dir.glob("*.py"):
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    found.add(node.module.split(".")[0])
                else:
                    found.update(a.name for a in node.names)
        graph[path.stem] = (found & names) - {path.stem}
    return graph


def circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle (its modules in order), or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state and (found := visit(n)):
                return found
        state[m] = 2
        path.pop()
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_the_finder_sees_a_circle():
    assert circle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert circle({"a": {"b"}, "b": set()}) is None


def test_model_has_no_import_circle():
    graph = imports_within(MODEL)
    assert {"contact", "lewandowski", "polach", "plant", "solver", "vehicle"} <= set(graph)
    assert {"contact", "params", "solver", "vehicle", "stick_loop"} <= graph["lewandowski"]  # lazy imports too
    assert circle(graph) is None, f"import circle in railgrip_core/model: {' -> '.join(circle(graph))}"
    assert graph["contact"] == set(), "the contract imports no law"
