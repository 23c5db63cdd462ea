"""MkDocs hooks of the ftsmc_pin site: fill the generated blocks, render the tour notebook.

A page writes ``<!-- generated: NAME -->`` on a line of its own; the hook replaces it with
``reference.GENERATORS[NAME]()``, read from the code at build time. The notebook page is
``notebook.md``: the hook executes ``examples/ftsmc_tour.ipynb`` (nbclient, offline) and
renders its cells and outputs as Markdown (text, PNG figures, the inline animation).
"""

from __future__ import annotations

import base64
import html
import os
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(ROOT), str(HERE)]

import reference  # noqa: E402  (this folder, put on the path above)
from notebook_kernel import execute  # noqa: E402  (this folder too)

_MARKER = re.compile(r"^<!-- generated: (\w+) -->$", re.MULTILINE)
NOTEBOOK = ROOT / "examples" / "ftsmc_tour.ipynb"
_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def fill(markdown: str) -> str:
    """``markdown`` with every generated block filled in."""

    def one(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in reference.GENERATORS:
            raise KeyError(f"unknown generated block {name!r}; known: {list(reference.GENERATORS)}")
        return reference.GENERATORS[name]()

    return _MARKER.sub(one, markdown)


def notebook_markdown(nb) -> str:
    """An executed notebook as Markdown: markdown cells as they are, code cells as Python
    blocks, stream and text outputs as text blocks, PNG outputs as inline images, HTML
    outputs as raw HTML."""
    parts: list[str] = []
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            parts.append(cell.source)
            continue
        if cell.cell_type != "code":
            continue
        parts.append(
            f'```python title="In [{cell.get("execution_count") or " "}]"\n{cell.source}\n```'
        )
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if out.output_type == "stream":
                parts.append("```text\n" + _ANSI.sub("", out.text).rstrip() + "\n```")
            elif "image/png" in data:
                b64 = data["image/png"].replace("\n", "")
                base64.b64decode(b64, validate=True)  # a broken figure fails the build
                parts.append(f'<img alt="notebook figure" src="data:image/png;base64,{b64}">')
            elif "text/html" in data:
                parts.append('<div class="notebook-html">\n' + data["text/html"] + "\n</div>")
            elif "text/plain" in data:
                parts.append("```text\n" + html.unescape(data["text/plain"]).rstrip() + "\n```")
            elif out.output_type == "error":
                raise RuntimeError(f"notebook cell failed: {out.ename}: {out.evalue}")
    # the notebook links the repository's docs/ from examples/; the site holds them here
    return "\n\n".join(parts).replace("](../docs/", "](") + "\n"


_executed: dict[str, str] = {}


def render_notebook() -> str:
    """Execute the tour notebook headless and return it as Markdown (once per process).

    With ``FTSMC_PIN_DOCS_NOTEBOOK=skip`` (the tests' own build of the site, which does not
    look at this page) the page says it was not executed instead.
    """
    if os.environ.get("FTSMC_PIN_DOCS_NOTEBOOK") == "skip":
        return "*(This build skipped executing the notebook: FTSMC_PIN_DOCS_NOTEBOOK=skip.)*\n"
    if "md" not in _executed:
        import nbformat

        # the kernel is a subprocess: it imports this checkout's package
        path = os.environ.get("PYTHONPATH", "")
        os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), path]))

        nb = nbformat.read(NOTEBOOK, as_version=4)
        execute(nb, NOTEBOOK.parent)
        _executed["md"] = notebook_markdown(nb)
    return _executed["md"]


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 (MkDocs API)
    """MkDocs: fill the page's generated blocks; the notebook page gets the notebook."""
    if "<!-- generated: notebook -->" in markdown:
        markdown = markdown.replace("<!-- generated: notebook -->", render_notebook())
    return fill(markdown)
