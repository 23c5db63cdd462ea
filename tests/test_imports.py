"""The package's import graph has no circle: every ``import`` and ``from ... import`` of every
module, the deferred ones inside functions included, read from the source with ``ast``."""

from __future__ import annotations

import ast
from pathlib import Path

import ftsmc_pin

ROOT = Path(ftsmc_pin.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package (a package is its
    ``__init__``)."""
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in its source). An import of a
    module's own parent package is left out: a submodule is always loaded with its parents."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = package[: len(package) - node.level + 1] if node.level else []
                module = ".".join(base + ([node.module] if node.module else []))
                targets.add(module)
                targets.update(f"{module}.{alias.name}" for alias in node.names)
        graph[name] = {
            t for t in targets if t in modules and t != name and not name.startswith(t + ".")
        }
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_reader_finds_a_circle():
    """The checker itself: a made-up two-module circle and a three-module one are found, a
    chain is not."""
    assert circles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_sees_deferred_imports():
    """An import inside a function counts: scenario/file's check of the controller types reads
    the registry, and the registry imports neither the reader nor the builders."""
    graph = import_graph()
    assert "ftsmc_pin.scenario.registry" in graph["ftsmc_pin.scenario.file"]
    assert "ftsmc_pin.scenario.file" in graph["ftsmc_pin.scenario.build"]
    assert not graph["ftsmc_pin.scenario.registry"] & {
        "ftsmc_pin.scenario.file",
        "ftsmc_pin.scenario.build",
        "ftsmc_pin.scenario",
    }


def test_no_import_circle_in_the_package():
    """No module imports, directly or through others, a module that imports it back."""
    found = circles(import_graph())
    assert found == [], "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def test_loading_the_package_leaves_the_slow_scipy_modules_and_mujoco_out():
    """What a run imports before it simulates (the CLI, the runner, the scenario, references,
    bounds, robot defaults), and loading a URDF robot, leave SciPy's interpolate and
    integrate and MuJoCo out: each takes a good part of a second to load, and only a CSV
    reference, a task-space path, a settling-time integral or an MJCF model (or the MuJoCo
    plant) needs one; those import it where they use it."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import ftsmc_pin.cli, ftsmc_pin.runner, ftsmc_pin.scenario, ftsmc_pin.reference\n"
        "import ftsmc_pin.bounds, ftsmc_pin.defaults\n"
        "from ftsmc_pin.robot import load_robot\n"
        "load_robot('ur5')\n"
        "slow = ('scipy.interpolate', 'scipy.integrate', 'mujoco')\n"
        "print(sorted(m for m in slow if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
