"""The law a researcher edits is the law that runs: an edit to a law's file changes the next
run, though numba caches compiled code on disk."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import ftsmc_pin
from ftsmc_pin import _jit

PACKAGE = Path(ftsmc_pin.__file__).resolve().parent

RUN = """
import json
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
prep = prepare(load_scenario({scenario!r}), controllers=["li_cai"], duration=0.05)
res = run_prepared(prep, "li_cai")
print(json.dumps({{"tau": res.tau[:, 0].tolist(), "cache": res.meta.get("compile_seconds")}}))
"""


def _run(root: Path, cache: Path) -> list[float]:
    env = {**os.environ, "PYTHONPATH": str(root), "FTSMC_PIN_CACHE_DIR": str(cache)}
    code = RUN.format(
        scenario=str(PACKAGE.parent / "examples" / "scenarios" / "paper_example1.toml")
    )
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
        cwd=str(root), timeout=600,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])["tau"]


def test_an_edit_of_a_law_changes_the_next_run(tmp_path: Path) -> None:
    """Run Li & Cai's law from a copy of the package, edit one term of the law in that copy
    (k' → 3 k' in its smoothed switching term), run again with the same cache folder: the
    torque changes (the cache is keyed by the compiled source), and the unedited copy still
    gives the first torque."""
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "ftsmc_pin", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    before = _run(root, cache)
    law = root / "ftsmc_pin" / "controllers" / "li_cai.py"
    text = law.read_text(encoding="utf-8")
    edited = text.replace("+ k * math.tanh(0.5 * rho * s)", "+ 3.0 * k * math.tanh(0.5 * rho * s)")
    assert edited != text, "the term to edit is not in li_cai.py any more"
    law.write_text(edited, encoding="utf-8")
    after = _run(root, cache)
    assert before[0] != after[0]
    assert len(list(cache.iterdir())) == 2  # one folder per version of the compiled source
    law.write_text(text, encoding="utf-8")
    assert _run(root, cache) == before


def test_fingerprint_covers_every_file_with_compiled_code() -> None:
    """Every package file that defines compiled code enters the cache key."""
    marked = sorted(
        str(p.relative_to(PACKAGE))
        for p in PACKAGE.rglob("*.py")
        if "@jit" in p.read_text(encoding="utf-8") or "@ufunc" in p.read_text(encoding="utf-8")
    )
    for name in ("functions.py", "observer.py", "simulate/kernel.py", "streaming.py",
                 "controllers/ftsmc.py",
                 "controllers/boukattaya.py", "friction.py", "pendulum.py"):  # fmt: skip
        assert name in marked
    assert _jit.CACHE_DIR.name == _jit.FINGERPRINT
