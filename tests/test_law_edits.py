"""An edit of the law's source, made as a user makes it, reaches both discretizations.

Each test copies the package to a temporary folder, edits its source text (docs/controller.md's
"Change the controller" section), and runs a short Example 2 (0.3 s of the two-link arm) in a
fresh interpreter on that copy, with the explicit and the implicit FTSMC. The torques are
compared with the unedited law (this process) or, for a new gain, with the same copy at the
gain's neutral value. Threshold: an unchanged law reproduces the torques to rounding (1e-9
N·m over 300 periods here); each edit below moves them by N·m, so 1e-3 N·m separates the two
by six orders of magnitude either way.

The copies share one path and one cache folder: the first copy compiles everything, and since
the cache is keyed per function, each later copy recompiles only the functions its edit
reaches (the law, its implicit solve and the controller's step), not the kernel.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ftsmc_pin
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

DURATION = 0.3  # [s]
CHANGED = 1e-3  # [N·m], see the module docstring
#: The end of the last gain's declaration (η's, with its range), which a new gain follows.
LAST_GAIN = "    ] = 2.0\n    reaching_law: ReachingLaw"

SCENARIO = """
name = "edit_check"
duration = {duration}
dt = 0.001
[system]
kind = "robot"
source = "two_link_arm"
perturbation = "default"
[disturbance]
type = "paper_eq50"
[reference]
type = "paper_eq51"
[initial]
q = [1.0, 0.2]
v = [0.0, 0.0]
[[controllers]]
type = "ftsmc"
name = "explicit"
preset = "example2"
theta1_hat0 = {hat0}
{sliding}
[[controllers]]
type = "ftsmc"
name = "implicit"
preset = "example2"
discretization = "implicit"
theta1_hat0 = {hat0}
{sliding}
"""

RUN = """
import json, sys
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
prep = prepare(load_scenario(sys.argv[1]))
print(json.dumps({n: run_prepared(prep, n).tau.tolist() for n in ("explicit", "implicit")}))
"""


def _scenario(tmp: Path, name: str, hat0: float = 0.0, sliding: str = "") -> Path:
    path = tmp / f"{name}.toml"
    table = f"[controllers.sliding]\n{sliding}" if sliding else ""
    path.write_text(SCENARIO.format(duration=DURATION, hat0=hat0, sliding=table))
    return path


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One folder for every copy and its compiled cache: each test puts its copy at the same
    path, so that a cache keyed per function reuses what an edit leaves unchanged."""
    return tmp_path_factory.mktemp("law_edits")


def _edited_copy(shared: Path, edits: dict[str, tuple[str, str]]) -> Path:
    """The package copied under ``shared`` with each file's text ``old`` replaced by ``new``
    (files keep their times, but the edited ones)."""
    root = shared / "src"
    shutil.rmtree(root, ignore_errors=True)
    shutil.copytree(Path(ftsmc_pin.__file__).parent, root / "ftsmc_pin",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    for rel, (old, new) in edits.items():
        path = root / "ftsmc_pin" / rel
        text = path.read_text(encoding="utf-8")
        assert text.count(old) == 1, f"{rel}: the text to edit is not there once: {old!r}"
        path.write_text(text.replace(old, new), encoding="utf-8")
    return root


def _python(root: Path, code: str, *args: str) -> str:
    """The last line ``code`` prints, run on the copy at ``root`` (its cache beside it; the
    working folder is ``root``'s parent, so that nothing else named ftsmc_pin is imported)."""
    cache = root.parent / "cache"
    env = {**os.environ, "PYTHONPATH": str(root), "FTSMC_PIN_CACHE_DIR": str(cache)}
    proc = subprocess.run([sys.executable, "-c", code, *args], env=env, cwd=root.parent,
                          capture_output=True, text=True, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.splitlines()[-1]


def _run_copy(root: Path, *scenarios: Path) -> list[dict[str, np.ndarray]]:
    out = []
    for scenario in scenarios:
        torques = json.loads(_python(root, RUN, str(scenario)))
        out.append({k: np.array(v) for k, v in torques.items()})
    return out


def _here(scenario: Path) -> dict[str, np.ndarray]:
    prep = prepare(load_scenario(scenario))
    return {n: run_prepared(prep, n).tau for n in ("explicit", "implicit")}


#: The edits of the issue: (file, old text, new text, Θ̂1(0) [rad/s]).
EDITS = {
    "alpha5_term_tripled": (
        "controllers/ftsmc.py",
        "power * first + p.alpha5 * s + alpha6 * smooth",
        "power * first + 3.0 * p.alpha5 * s + alpha6 * smooth",
        0.0,
    ),
    "psi_doubled": (
        "functions.py",
        "return (1.0 + c1 - 1.0 / (1.0 + c2 * abs(s) ** c3)) * c4",
        "return 2.0 * (1.0 + c1 - 1.0 / (1.0 + c2 * abs(s) ** c3)) * c4",
        0.0,
    ),
    "observer_F_doubled": (
        "observer.py",
        "    return linear + variable_exponent + proportional + finite_time",
        "    return 2.0 * (linear + variable_exponent + proportional + finite_time)",
        5.0,  # Θ̃1(0) = −5 rad/s: F acts from the first period
    ),
}


@pytest.mark.slow  # a cold compile in a fresh copy of the package per edit
@pytest.mark.parametrize("edit", sorted(EDITS))
def test_an_edit_of_the_law_changes_both_discretizations(
    edit: str, tmp_path: Path, shared: Path
) -> None:
    """Tripling the α5 term of reaching_term, doubling ψ, doubling the observer's F: each
    changes the explicit and the implicit torques."""
    rel, old, new, hat0 = EDITS[edit]
    scenario = _scenario(tmp_path, edit, hat0=hat0)
    (edited,) = _run_copy(_edited_copy(shared, {rel: (old, new)}), scenario)
    unedited = _here(scenario)
    for name in ("explicit", "implicit"):
        change = float(np.max(np.abs(edited[name] - unedited[name])))
        assert change > CHANGED, f"{edit}: {name} torque moved by only {change:.3g} N·m"


@pytest.mark.slow  # a cold compile in a fresh copy of the package
def test_add_a_gain_as_the_readme_says(tmp_path: Path, shared: Path) -> None:
    """The recipe of docs/controller.md, literally: one field in SlidingParams, one use in
    reaching_term, set
    from a scenario file. Both discretizations change, and so do the bounds the gain enters
    (the reaching time of the law's own R, the implicit scheme's periods); the closed forms of
    the printed law (Eq. 23, 41) do not contain it."""
    root = _edited_copy(shared, {
        "params.py": (LAST_GAIN, LAST_GAIN.replace("\n", "\n    beta: Gain = 1.0\n", 1)),
        "controllers/ftsmc.py": ("first + p.alpha5 * s +", "first + p.beta * p.alpha5 * s +"),
    })  # fmt: skip
    neutral = _scenario(tmp_path, "beta1", sliding="beta = 1.0")
    doubled = _scenario(tmp_path, "beta2", sliding="beta = 2.0")
    one, two = _run_copy(root, neutral, doubled)
    unedited = _here(_scenario(tmp_path, "plain"))
    for name in ("explicit", "implicit"):
        assert np.max(np.abs(one[name] - unedited[name])) < 1e-9  # β = 1 is the printed law
        assert np.max(np.abs(two[name] - one[name])) > CHANGED, name
    code = """
import json
from ftsmc_pin import bounds
from ftsmc_pin.params import example2
from ftsmc_pin.controllers.ftsmc import reaching_settling_time
from ftsmc_pin.controllers.ftsmc import implicit_periods
observer, sliding = example2()
out = {}
for beta in (1.0, 2.0):
    sp = sliding.with_overrides(beta=beta)
    out[beta] = [reaching_settling_time(sp), bounds.t_reach_practical(sp),
                 implicit_periods(observer, sp, n=13)[0]]
print(json.dumps(out))
"""
    b = json.loads(_python(root, code))
    # ∫ds/R with R's linear term doubled: shorter (R grows in β at every s > 0)
    assert b["2.0"][0] < b["1.0"][0] * (1 - 1e-3)
    assert b["2.0"][2] < b["1.0"][2]  # fewer periods of the implicit map
    assert b["2.0"][1] == b["1.0"][1]  # the printed law's closed form has no β
