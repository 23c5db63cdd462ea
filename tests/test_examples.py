"""Tests of the example scripts (examples/*.py): each main() runs headless on a short horizon
and writes the files its header promises; the custom robot's meshes are closed solids."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load_example(relative: str) -> ModuleType:
    """Import an example script by its path (examples/ is not a package)."""
    path = EXAMPLES / relative
    spec = importlib.util.spec_from_file_location(f"example_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def assert_run_files(out: Path, written: list[Path], controllers: list[str]) -> dict:
    """Each controller's .npz, metrics.json and animation.html exist and are listed."""
    expected = [out / f"{c}.npz" for c in controllers] + [out / "metrics.json"]
    expected.append(out / "animation.html")
    for path in expected:
        assert path.is_file(), path
        assert path in written
    assert all(p.is_file() for p in written)
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(controllers) <= set(metrics)
    return metrics


def test_paper_example2_writes_results_figures_and_animation(tmp_path):
    """Example 2, 1 s: ftsmc/boukattaya .npz, metrics, the tracking figure, animation.html."""
    written = load_example("paper_example2.py").main(["--duration", "1", "--out", str(tmp_path)])
    metrics = assert_run_files(tmp_path, written, ["ftsmc", "boukattaya"])
    assert (tmp_path / "tracking_position.png") in written
    assert all(m["status"] == "completed" for m in metrics.values())


def test_paper_example1_runs_four_controllers_and_the_three_initial_values(tmp_path):
    """Example 1, 1 s: four controllers, ftsmc@IV1..IV3, and the IV figure (Fig. 7)."""
    module = load_example("paper_example1.py")
    written = module.main(["--duration", "1", "--out", str(tmp_path)])
    runs = ["ftsmc", "li_cai", "yang_yang", "ve_standin", "ftsmc@IV1", "ftsmc@IV2", "ftsmc@IV3"]
    assert_run_files(tmp_path, written, runs)
    assert any(p.name.startswith("ic_error_position") for p in written)
    html = (tmp_path / "animation.html").read_text()
    assert "ftsmc_pin: pendulum" in html


@pytest.mark.parametrize("script", ["ur5_tracking.py", "panda_tracking.py"])
def test_robot_tracking_example_writes_ftsmc_run_and_animation(script, tmp_path):
    """UR5 / Panda, 0.3 s, FTSMC only: its .npz, metrics and a < 12 MB animation.html."""
    written = load_example(script).main(["--duration", "0.3", "--out", str(tmp_path), "--no-plots"])
    assert_run_files(tmp_path, written, ["ftsmc"])
    assert (tmp_path / "animation.html").stat().st_size < 12e6  # measured 3.8 / 6.1 MB


def test_my_robot_example_loads_package_meshes_and_tracks(tmp_path, capsys):
    """The custom URDF's package:// STL meshes resolve; the FTSMC run and its files exist."""
    written = load_example("my_robot_tracking.py").main(
        ["--duration", "0.5", "--out", str(tmp_path)]
    )
    assert "my_robot: joints base_yaw, shoulder, elbow" in capsys.readouterr().out
    metrics = assert_run_files(tmp_path, written, ["ftsmc"])
    assert metrics["ftsmc"]["status"] == "completed"


def stl_triangles(path: Path) -> np.ndarray:
    """(N, 3, 3) vertices [m] of an ASCII STL file."""
    vertices = [
        [float(x) for x in line.split()[1:]]
        for line in path.read_text().splitlines()
        if line.strip().startswith("vertex")
    ]
    return np.array(vertices).reshape(-1, 3, 3)


def enclosed_volume(triangles: np.ndarray) -> float:
    """Σ det(a, b, c) / 6 over the triangles: the volume of a closed, outward-oriented mesh."""
    return float(np.linalg.det(triangles).sum() / 6.0)


def test_my_robot_meshes_are_the_generator_output_and_closed_solids(tmp_path, monkeypatch):
    """make_meshes.py rewrites the committed STLs byte for byte; their volumes are exact."""
    module = load_example("my_robot/make_meshes.py")
    committed = module.MESH_DIR
    monkeypatch.setattr(module, "MESH_DIR", tmp_path)
    for path in module.main():
        assert path.read_bytes() == (committed / path.name).read_bytes(), path.name
    # volume by the divergence theorem: equals the solid's only if closed and outward
    n = 24
    cylinder = 0.5 * n * 0.08**2 * math.sin(2 * math.pi / n) * 0.1  # the 24-gon prism
    # rtol 1e-5: the cylinder's vertices are printed with 6 significant digits (relative
    # error up to 5e-6 per coordinate, so on the volume)
    base = enclosed_volume(stl_triangles(committed / "base.stl"))
    np.testing.assert_allclose(base, cylinder, rtol=1e-5)
    for name, size in (("upper_arm.stl", (0.35, 0.06, 0.06)), ("forearm.stl", (0.3, 0.04, 0.04))):
        np.testing.assert_allclose(
            enclosed_volume(stl_triangles(committed / name)), np.prod(size), rtol=1e-9
        )  # rtol 1e-9: box corners (0.35, 0.03, ...) print exactly; only float sums round
