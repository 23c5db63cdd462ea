"""The Python examples of the README and of the guide pages run as written.

Every ```python block of README.md and of the guides under docs/ is run, each in a fresh
interpreter with an empty temporary folder as the working directory (so the files they write
land there); a block that two pages share runs once. Nothing in the blocks is substituted:
they run with the durations they print. The README stays a first visit (at most 250 lines),
and the architecture page's module table names every module.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The pages whose Python blocks are examples to run (the notebook page is generated, the
#: API page is docstrings).
GUIDES = ("README.md", "docs/getting-started.md", "docs/controller.md", "docs/robots.md")
ARCHITECTURE = ROOT / "docs" / "architecture.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```$", re.MULTILINE | re.DOTALL)


def python_blocks(text: str) -> list[str]:
    """The bodies of the ```python fenced blocks of a Markdown text, in order."""
    return [m.group(1) for m in _BLOCK.finditer(text)]


def test_python_blocks_are_found():
    text = "a\n```python\nx = 1\n```\n```bash\nls\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == ["x = 1\n", "y = 2\n"]
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) >= 2
    assert all("import ftsmc_pin as fp" in b for b in blocks[:2])


def guide_blocks() -> list[tuple[str, str]]:
    """(page, block) for every Python block of the guides, each distinct block once."""
    seen, out = set(), []
    for page in GUIDES:
        for block in python_blocks((ROOT / page).read_text(encoding="utf-8")):
            if block not in seen:
                seen.add(block)
                out.append((page, block))
    return out


def test_readme_is_a_first_visit():
    """The README has at most 250 lines and links into the site's pages that exist."""
    text = README.read_text(encoding="utf-8")
    assert text.count("\n") <= 250
    links = re.findall(r"\]\((docs/[^)#]+)", text)
    assert len(links) >= 8
    for link in links:
        assert (ROOT / link).is_file(), link


@pytest.mark.parametrize("index", range(len(guide_blocks())))
def test_readme_python_block_runs(index, tmp_path):
    page, code = guide_blocks()[index]
    # This checkout's package, whatever the interpreter has installed.
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": path},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"{page} block failed:\n{code}\n{proc.stderr}"
    assert proc.stdout.strip(), f"{page}: the examples print their result"


def test_layout_names_every_module_and_no_module_is_long_without_a_reason():
    """The architecture page's "Modules" table has a row for every module of the package (a
    package's modules as ``package/module``), names no module that does not exist, and no
    module is far over 500 lines unless its docstring says why."""
    import re

    import ftsmc_pin

    root = Path(ftsmc_pin.__file__).parent
    text = ARCHITECTURE.read_text(encoding="utf-8")
    layout = text.split("## Modules", 1)[1].split("\n## ", 1)[0]
    named = set()
    for row in layout.splitlines():
        if row.startswith("| `"):
            named |= set(re.findall(r"`([A-Za-z_/.*]+)`", row.split("|")[1]))
    modules = set()  # a package's __init__ only gathers its modules' names: not listed
    for path in root.rglob("*.py"):
        rel = path.relative_to(root).with_suffix("")
        if rel.name != "__init__" and rel.parts[0] != "data":
            modules.add("/".join(rel.parts))
    # a package's modules may be named together ("controllers/*")
    covered = {
        m for m in modules
        if m in named or any(n.endswith("/*") and m.startswith(n[:-1]) for n in named)
    }  # fmt: skip
    assert modules - covered == set(), sorted(modules - covered)
    stale = {n.rstrip("/") for n in named if not n.endswith("/*") and "." not in n} - modules
    packages = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_dir()}
    assert stale - packages == set(), sorted(stale - packages)
    for path in root.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not too_long(text), f"{path.relative_to(root)}: {text.count(chr(10))} lines"


#: A module may pass MAX_LINES only if its docstring has a line "Long module: <reason>".
MAX_LINES = 600
_REASON = re.compile(r"^\s*Long module: \S.{10,}$", re.MULTILINE)


def too_long(text: str) -> bool:
    """Whether a module's source is MAX_LINES or longer without a stated reason."""
    doc = text.split('"""')[1] if text.count('"""') >= 2 else ""
    return text.count("\n") >= MAX_LINES and not _REASON.search(doc)


def test_size_check_needs_an_explicit_reason():
    """A long module passes only with the marker, not with any docstring saying "lines"."""
    body = "x = 1\n" * MAX_LINES
    assert too_long('"""Split into lines later."""\n' + body)
    assert too_long('"""Long module:"""\n' + body)  # a marker without a reason
    assert not too_long('"""Long module: one state machine, split it and it slows."""\n' + body)
    assert not too_long('"""Short."""\n' + "x = 1\n" * (MAX_LINES - 2))
