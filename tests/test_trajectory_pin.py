"""The closed-loop trajectory of ``paper_example2`` is pinned: speed work must not change it.

tests/data/paper_example2_pinned.npz holds q, v, τ, D̂a and D_a of the full 20 s run of the
FTSMC and of Boukattaya's controller, every ``STEP``-th sample plus the last one, written by
the code before the inner loop was optimized (issue 7). Regenerate it only on purpose:

    /work/venv/bin/python tests/test_trajectory_pin.py --regenerate

The closed loop is sensitive: a change of one unit in the last place of q(0) moves τ by up to
1.7e-7 N·m during the FTSMC's transient (|τ| up to 485 N·m), so equality within 1e-12 asks in
practice for the same floating-point operations in the same order. The file is therefore
platform-bound too (libm's sin, BLAS kernels): on another machine regenerate it there from a
trusted revision before using it to check an optimization.

Both simulation loops are held to it: the NumPy loop of ``simulate.py`` (``backend="numpy"``)
and the default ``"auto"``, where the FTSMC runs in the compiled loop of ``ftsmc_pin.fastloop``.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

PINNED = Path(__file__).resolve().parent / "data" / "paper_example2_pinned.npz"
CONTROLLERS = ("ftsmc", "boukattaya")
SIGNALS = ("q", "v", "tau", "d_hat", "d_true")
STEP = 20  # keep every 20th sample (20 ms): the file stays small, a drift anywhere propagates
DURATION = 20.0  # [s] the scenario's full length (FTSMC ≈ 1.5 s, Boukattaya ≈ 1.5 s)
# Absolute tolerance on every signal (rad, rad/s, N·m, rad/s²): the optimization contract of
# issue 7; reassociating a sum already breaks it (see the module docstring).
TOL = 1e-12


def _indices(n: int) -> np.ndarray:
    """Kept sample indices: every STEP-th and the last."""
    return np.unique(np.append(np.arange(0, n, STEP), n - 1))


def _runs(backend: str = "numpy") -> dict[str, object]:
    prep = prepare(load_scenario("paper_example2"), duration=DURATION)
    prep = dataclasses.replace(prep, options=dataclasses.replace(prep.options, backend=backend))
    return {name: run_prepared(prep, name) for name in CONTROLLERS}


def _pinned_arrays(runs: dict[str, object]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, res in runs.items():
        idx = _indices(len(res.t))
        out[f"{name}/index"] = idx
        for signal in SIGNALS:
            out[f"{name}/{signal}"] = np.asarray(getattr(res, signal))[idx]
    return out


def regenerate(path: Path = PINNED) -> Path:
    """Run both controllers and write the pinned samples to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **_pinned_arrays(_runs()))
    return path


@pytest.fixture(scope="module", params=["auto", "numpy"])
def runs(request):
    """The runs of both loops (the FTSMC's "auto" run is the compiled loop's)."""
    out = _runs(request.param)
    if request.param == "auto":
        assert out["ftsmc"].meta["backend"] == "compiled", "the compiled loop did not run"
    return out


@pytest.fixture(scope="module")
def pinned():
    if not PINNED.is_file():
        pytest.fail(f"{PINNED} is missing: run `python {__file__} --regenerate`")
    with np.load(PINNED) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_run_completes_with_the_pinned_length(runs, pinned, name):
    """The 20 s run completes and has as many samples as when it was pinned (20001)."""
    res = runs[name]
    assert res.status == "completed", res.message
    assert pinned[f"{name}/index"][-1] == len(res.t) - 1


@pytest.mark.parametrize("signal", SIGNALS)
@pytest.mark.parametrize("name", CONTROLLERS)
def test_trajectory_equals_the_pinned_one(runs, pinned, name, signal):
    """q, v, τ, D̂a and D_a equal the pinned samples within 1e-12 (absolute) over all 20 s."""
    res = runs[name]
    idx = pinned[f"{name}/index"]
    got = np.asarray(getattr(res, signal))[idx]
    want = pinned[f"{name}/{signal}"]
    assert got.shape == want.shape
    # NaN where the controller has no such signal (Boukattaya: D̂a) must stay NaN.
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    both = ~np.isnan(want)
    err = np.abs(got[both] - want[both])
    worst = float(err.max()) if err.size else 0.0
    assert worst <= TOL, f"{name} {signal}: max |Δ| = {worst:.3g} > {TOL:g}"


if __name__ == "__main__":
    if "--regenerate" in sys.argv[1:]:
        print(f"wrote {regenerate()}")
    else:
        print(__doc__)
