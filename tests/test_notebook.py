"""The tour notebook executes headless, cell by cell, and shows what it promises."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "examples" / "ftsmc_tour.ipynb"


def _notebook_kernel():
    """docs/_gen/notebook_kernel.py, the runner the site uses (a kernel on local IPC sockets)."""
    path = REPO / "docs" / "_gen" / "notebook_kernel.py"
    spec = importlib.util.spec_from_file_location("notebook_kernel", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_tour_notebook_executes_and_shows_table_figures_and_viewer(monkeypatch) -> None:
    """Every cell runs without error (a CellExecutionError fails the test); the outputs hold
    the metrics table of both controllers, three PNG figures and the meshcat page inline."""
    # the kernel is a subprocess: make it import the package under test
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")  # stored clean
    _notebook_kernel().execute(nb, NOTEBOOK.parent, timeout=300)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "ftsmc       completed" in text and "boukattaya  completed" in text
    assert "T_Obs, Eq. 13" in text
    pngs = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(pngs) == 3
    pages = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert len(pages) == 1 and pages[0].startswith("<iframe srcdoc=") and "ftsmc-time" in pages[0]
