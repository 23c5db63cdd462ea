"""No import circle between the package's modules, deferred imports (inside functions) included.

The graph has an edge a -> b for every ``import`` or ``from ... import`` statement of module a,
at any depth of its code, that names module b of the package (``from . import x`` names the
submodule x, not the package). A cycle is a strongly connected component of more than one
module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import ftsmc_pin

ROOT = Path(ftsmc_pin.__file__).resolve().parent

#: Edges allowed for now, each with the reason it still exists.
ALLOWED = {
    # bounds.settling_time_report forwards to ftsmc_pin.settling until ftsmc_pin/cli.py (and the
    # tour notebook) import it from there; then the forwarder and this entry go.
    ("ftsmc_pin.bounds", "ftsmc_pin.settling"),
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports anywhere in its code."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package[: len(package) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
                targets = subs + ([base] if len(subs) < len(node.names) else [])
            else:
                continue
            for target in targets:
                while target and target not in mods:
                    target = target.rpartition(".")[0]
                if target and target != mod and (mod, target) not in ALLOWED:
                    graph[mod].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        comp.append(top)
                        if top == node:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))
    return found


def test_the_checker_finds_a_deferred_circle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


#: Circles known to be open, each reported to its modules' owners: the test fails on any
#: other, and reports these as expected failures until they are gone (then it passes).
KNOWN = [["ftsmc_pin.figure_workers", "ftsmc_pin.plots.parallel", "ftsmc_pin.plots.writers"]]


def test_the_package_has_no_import_circle() -> None:
    graph = import_graph()
    assert "ftsmc_pin.controllers.ftsmc" in graph["ftsmc_pin.settling"]  # the graph is real
    found = cycles(graph)
    assert [c for c in found if c not in KNOWN] == []
    if found:
        pytest.xfail(f"known import circle(s), still open: {found}")
