"""The law a researcher edits is the law that runs, and only what an edit reaches recompiles:
each compiled function is cached under a key made of its own code and the keys of the
compiled functions it calls (ftsmc_pin._jit)."""

from __future__ import annotations

import importlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import ftsmc_pin
from ftsmc_pin import _jit

PACKAGE = Path(ftsmc_pin.__file__).resolve().parent

RUN = """
import json
from ftsmc_pin import _jit
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
prep = prepare(load_scenario({scenario!r}), controllers=["li_cai", "yang_yang", "computed_torque"],
               duration=0.05, log_every=2)
tau = {{name: run_prepared(prep, name).tau[:, 0].tolist() for name in prep.controllers}}
print(json.dumps({{"tau": tau, "compiled": _jit.compiled_here()}}))
"""


def _run(root: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "FTSMC_PIN_CACHE_DIR": str(cache)}
    code = RUN.format(
        scenario=str(PACKAGE.parent / "examples" / "scenarios" / "paper_example1.toml")
    )
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
        cwd=str(root), timeout=900,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def _edit(path: Path, old: str, new: str) -> str:
    text = path.read_text(encoding="utf-8")
    assert old in text, f"the term to edit is not in {path.name} any more"
    path.write_text(text.replace(old, new), encoding="utf-8")
    return text


def _in(compiled: list[str], module: str) -> list[str]:
    return [name for name in compiled if name.startswith(f"ftsmc_pin.{module}.")]


@pytest.mark.slow
def test_an_edit_recompiles_what_it_reaches_and_only_that(tmp_path: Path) -> None:
    """From a copy of the package with one cache folder (runs that log every second period, so
    that the streamed metrics are compiled too): (1) the first run compiles everything;
    (2) an edit of Li & Cai's reaching law (k' → 3k') recompiles Li & Cai's law and Yang &
    Yang's (which calls that reaching law from the other file), not the kernel, the streamed
    metrics or computed torque, and changes those two torques only; (3) an edit of sig in
    functions.py recompiles sig and the laws that call it, still not the kernel, and changes
    their torques; (4) with both edits undone nothing compiles and the first torques come
    back (the old versions are still in the cache)."""
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "ftsmc_pin", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(root, cache)
    assert _in(first["compiled"], "simulate.kernel") and _in(first["compiled"], "streaming")

    law = root / "ftsmc_pin" / "controllers" / "li_cai.py"
    law_text = _edit(law, "+ k * math.tanh(0.5 * rho * s)", "+ 3.0 * k * math.tanh(0.5 * rho * s)")
    second = _run(root, cache)
    steps = {
        "ftsmc_pin.controllers.li_cai.li_cai_step",
        "ftsmc_pin.controllers.yang_yang.yang_yang_step",
    }
    assert steps <= set(second["compiled"])
    reached = ("ftsmc_pin.controllers.li_cai.", "ftsmc_pin.controllers.yang_yang.")
    assert all(n.startswith(reached) for n in second["compiled"]), second["compiled"]
    assert second["tau"]["li_cai"][1:] != first["tau"]["li_cai"][1:]
    assert second["tau"]["yang_yang"][1:] != first["tau"]["yang_yang"][1:]
    assert second["tau"]["computed_torque"] == first["tau"]["computed_torque"]

    blocks = root / "ftsmc_pin" / "functions.py"
    blocks_text = _edit(
        blocks, "return abs(x) ** a * sign(x)", "return 2.0 * abs(x) ** a * sign(x)"
    )
    third = _run(root, cache)
    compiled = set(third["compiled"])
    assert "ftsmc_pin.functions.sig" in compiled
    assert "ftsmc_pin.controllers.li_cai.li_cai_step" in compiled
    assert "ftsmc_pin.controllers.yang_yang.yang_yang_step" in compiled
    assert not _in(third["compiled"], "simulate.kernel") and not _in(third["compiled"], "streaming")
    assert "ftsmc_pin.functions.sign" not in compiled  # sig's callee did not change
    assert third["tau"]["li_cai"] != second["tau"]["li_cai"]
    assert third["tau"]["yang_yang"] != second["tau"]["yang_yang"]

    law.write_text(law_text, encoding="utf-8")
    blocks.write_text(blocks_text, encoding="utf-8")
    fourth = _run(root, cache)
    assert fourth["compiled"] == []
    assert fourth["tau"] == first["tau"]


def _module(folder: Path, name: str, source: str):
    (folder / f"{name}.py").write_text(textwrap.dedent(source), encoding="utf-8")
    sys.modules.pop(name, None)
    importlib.invalidate_caches()
    return importlib.import_module(name)


def test_the_key_follows_callees_and_constants_not_neighbours(tmp_path: Path, monkeypatch) -> None:
    """The key of f changes with the source of a compiled callee in another file (compiled by
    ftsmc_pin._jit or by numba.njit) and with a module constant f reads; it does not change
    when another function of f's file or a comment changes. (Keys only: nothing compiles.)"""
    monkeypatch.syspath_prepend(str(tmp_path))
    callee = """
        import numba
        from ftsmc_pin._jit import jit
        @jit
        def g(x):
            return {body}
        @numba.njit
        def plain(x):
            return {plain}
    """
    caller = """
        import math
        import keydep_b
        from ftsmc_pin._jit import jit
        from keydep_b import g
        SCALE = {scale}
        @jit
        def f(x):
            # {comment}
            return g(x) * SCALE + math.pi + keydep_b.g(x) + keydep_b.plain(x)
        @jit
        def neighbour(x):
            return {other}
    """

    def key(body: str, scale: str, other: str, plain: str = "x", comment: str = "") -> str:
        _jit._KEYS.clear()
        _module(tmp_path, "keydep_b", callee.format(body=body, plain=plain))
        a = _module(tmp_path, "keydep_a", caller.format(scale=scale, other=other, comment=comment))
        return _jit.function_key(a.f)

    base = key("x + 1.0", "2.0", "x")
    assert key("x + 1.0", "2.0", "x") == base  # deterministic
    assert key("x + 2.0", "2.0", "x") != base  # a callee in another file changed
    assert key("x + 1.0", "3.0", "x") != base  # a constant it reads changed
    assert key("x + 1.0", "2.0", "-x") == base  # only a neighbour changed
    assert key("x + 1.0", "2.0", "x", comment="a remark") == base  # only a comment changed
    assert key("x + 1.0", "2.0", "x", plain="2 * x") != base  # a plain numba callee changed


def test_the_key_follows_the_values_of_a_named_option(tmp_path: Path, monkeypatch) -> None:
    """A law that compares with an IntEnum member (a named option) is recompiled when the
    members' values change: numba freezes them into the code like any constant."""
    monkeypatch.syspath_prepend(str(tmp_path))
    source = """
        from enum import IntEnum
        from ftsmc_pin._jit import jit
        class Law(IntEnum):
            EQ30 = {eq30}
            EQ22 = {eq22}
        @jit
        def f(code):
            return 1.0 if code == Law.EQ22 else 0.0
    """

    def key(eq30: int, eq22: int) -> str:
        _jit._KEYS.clear()
        return _jit.function_key(
            _module(tmp_path, "keydep_enum", source.format(eq30=eq30, eq22=eq22)).f
        )

    base = key(0, 1)
    assert key(0, 1) == base
    assert key(1, 0) != base


def test_every_compiled_function_of_the_package_has_a_key() -> None:
    """Each function the package compiles is registered with a key (importing the package's
    compiled modules registers them), and the simulator's kernel depends on no law and not on
    the streamed metrics."""
    import ftsmc_pin.controllers.ftsmc
    from ftsmc_pin.simulate import kernel

    names = {
        f"{d._ftsmc_py_func.__module__}.{d._ftsmc_py_func.__qualname__}" for d in _jit.REGISTRY
    }
    for name in (
        "functions.psi",
        "observer.fvecdo_step",
        "controllers.ftsmc.ftsmc_step",
        "simulate.kernel.advance",
        "streaming.stream_period",
        "friction.add_friction",
    ):
        assert f"ftsmc_pin.{name}" in names  # fmt: skip
    for disp in _jit.REGISTRY:
        assert len(_jit.function_key(disp)) == 20
    kernel_deps = _jit.callees(kernel.advance)
    assert "ftsmc_pin.streaming.stream_period" not in kernel_deps
    assert not [n for n in kernel_deps if ".controllers." in n and "base" not in n], kernel_deps
    assert "ftsmc_pin.functions.sig" in _jit.callees(ftsmc_pin.controllers.ftsmc.ftsmc_step)


def test_a_function_numba_cannot_cache_warns_instead_of_failing() -> None:
    """numba reports a function it cannot cache (lifted code, dynamic globals: at NUMBA_OPT=0
    for example) with a warning that names the function's file, read from the cache locator:
    the keyed locator must provide that file, or the run stops with an AttributeError."""
    import warnings
    from types import SimpleNamespace

    from numba.core.errors import NumbaWarning

    from ftsmc_pin import _jit
    from ftsmc_pin.functions import backward_euler_start

    impl = _jit._KeyedImpl(backward_euler_start.py_func, "0" * 20)
    cres = SimpleNamespace(
        lifted=(),
        library=SimpleNamespace(has_dynamic_globals=True),
        fndesc=SimpleNamespace(qualname="backward_euler_start"),
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert impl.check_cachable(cres) is False
    assert any(
        issubclass(w.category, NumbaWarning) and w.filename.endswith("functions.py") for w in caught
    )
