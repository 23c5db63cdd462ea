"""The shipped robots and scenarios are package data, identical to the top-level folders.

In the repository ``ftsmc_pin/data/robots`` and ``ftsmc_pin/data/scenarios`` are relative
symlinks to ``robots/`` and ``examples/scenarios/``; setuptools copies what they point to into
the wheel (``[tool.setuptools.package-data]``). ``.ci/run`` builds that wheel, installs it in a
fresh venv and runs ``ftsmc-pin run`` from an empty folder.
"""

from __future__ import annotations

import fnmatch
import os
import sys
from importlib.resources import files
from pathlib import Path

import pytest

import ftsmc_pin as fp
from ftsmc_pin.robot import default_robots_dirs
from ftsmc_pin.scenario import SCENARIO_DIR, resolve_scenario_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
#: package-data folder -> the top-level folder users look in.
FOLDERS = {"robots": ROOT / "robots", "scenarios": ROOT / "examples" / "scenarios"}


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (following symlinks), by its POSIX path relative to it."""
    out = {}
    for dirpath, _dirs, names in os.walk(folder, followlinks=True):
        for name in names:
            if name.endswith(".pyc") or "__pycache__" in dirpath:
                continue
            path = Path(dirpath, name)
            out[path.relative_to(folder).as_posix()] = path.read_bytes()
    return out


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_package_data_is_identical_to_the_top_level_folder(name):
    data = Path(str(files("ftsmc_pin").joinpath("data", name)))
    assert data.is_dir(), f"package data {data} missing (a checkout without symlinks?)"
    top, shipped = _tree(FOLDERS[name]), _tree(data)
    assert top, f"{FOLDERS[name]} is empty"
    assert sorted(shipped) == sorted(top)
    for rel, content in top.items():
        assert shipped[rel] == content, f"{name}/{rel} differs from the package data"


def test_package_data_globs_cover_every_shipped_file():
    """What pyproject.toml's package-data puts in the wheel is every file of the folders."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    globs = config["tool"]["setuptools"]["package-data"]["ftsmc_pin"]
    for name, folder in FOLDERS.items():
        for rel in _tree(folder):
            path = f"data/{name}/{rel}"
            # setuptools' "**" spans folders; fnmatch's "*" already does.
            assert any(fnmatch.fnmatch(path, g.replace("**/", "")) for g in globs), path


def test_lookups_use_the_package_data():
    data = Path(str(files("ftsmc_pin").joinpath("data")))
    assert SCENARIO_DIR == (data / "scenarios").resolve()
    assert default_robots_dirs()[-1] == (data / "robots").resolve()
    # In a checkout, what messages print is the folder users look in.
    assert SCENARIO_DIR == FOLDERS["scenarios"].resolve()


def test_shipped_scenarios_and_robots_are_found_from_another_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("FTSMC_PIN_ROBOTS", raising=False)
    for scenario in ("paper_example1", "paper_example2", "paper_example2_variants"):
        assert resolve_scenario_path(scenario).parent == SCENARIO_DIR
        # prepare() builds the plant, the model and every controller: whatever the scenario
        # refers to is found.
        assert fp.prepare(fp.load_scenario(scenario)).scenario.name == scenario
    robot = fp.load_robot("two_link_arm")
    assert robot.nv == 2


def test_relative_paths_of_a_scenario_resolve_from_its_top_level_folder():
    """In a checkout, a shipped scenario's real file is under examples/scenarios/, so a
    relative path written in it means what it means to the user reading that folder."""
    shipped = resolve_scenario_path("paper_example2")
    assert shipped.resolve().parent == FOLDERS["scenarios"].resolve()


def test_a_checkout_without_symlinks_reads_the_top_level_folders(tmp_path, monkeypatch):
    """Where git wrote the symlinks as text files, the lookups use robots/ and
    examples/scenarios/ of the checkout."""
    import ftsmc_pin._data as data

    package = tmp_path / "ftsmc_pin"
    (package / "data").mkdir(parents=True)
    (package / "data" / "robots").write_text("../../robots")  # what git writes then
    (tmp_path / "robots").mkdir()
    monkeypatch.setattr(data, "files", lambda _name: package)
    monkeypatch.setattr(data, "__file__", str(package / "_data.py"))
    assert data.shipped_robots_dir() == (tmp_path / "robots").resolve()
    # A real package-data folder (an installed wheel) is used as is.
    (package / "data" / "scenarios").mkdir()
    assert data.shipped_scenarios_dir() == (package / "data" / "scenarios").resolve()
