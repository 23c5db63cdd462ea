"""The package data: the shipped robots and scenarios, read through `importlib.resources`.

In the repository, ``ftsmc_pin/data/robots`` and ``ftsmc_pin/data/scenarios`` are relative
symlinks to the top-level ``robots/`` and ``examples/scenarios/`` (the folders users look in
and edit); setuptools copies the files they point to into the wheel. So an editable install
reads the top-level folders themselves, and an installed wheel reads its own copy of them.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: Package-data folder -> the repository's top-level folder it is a symlink to.
_TOP_LEVEL = {"robots": ("robots",), "scenarios": ("examples", "scenarios")}


def data_dir(name: str) -> Path:
    """The package-data folder ``name`` (``"robots"`` or ``"scenarios"``) as a file-system path
    with its symlinks resolved.

    Pinocchio's URDF parser and the mesh lookup need real paths, so the package must be
    installed as files (pip's wheels always are), not imported from a zip archive.
    """
    resource = Path(str(files("ftsmc_pin").joinpath("data", name)))
    if not resource.is_dir():
        # A checkout where git wrote the symlinks as small text files (Windows without
        # core.symlinks): read the repository's top-level folder itself.
        top = Path(__file__).resolve().parents[1].joinpath(*_TOP_LEVEL[name])
        if top.is_dir():
            return top
    # Resolved: in a checkout, paths in messages name robots/ and examples/scenarios/.
    return resource.resolve()


def shipped_robots_dir() -> Path:
    """Folder of the robots shipped with the package (the top-level ``robots/``)."""
    return data_dir("robots")


def shipped_scenarios_dir() -> Path:
    """Folder of the scenarios shipped with the package (``examples/scenarios/``)."""
    return data_dir("scenarios")
