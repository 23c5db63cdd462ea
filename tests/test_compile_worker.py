"""A cold start compiles the simulator's kernel in a worker process while this process compiles
the law (ftsmc_pin._warm.warm_up). The run is the same as with everything compiled here, the
kernel really comes from the worker, a failing worker costs time only, and an error or an
interrupt in this process's share stops the worker."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import ftsmc_pin
from ftsmc_pin import _jit, _warm

PACKAGE = Path(ftsmc_pin.__file__).resolve().parent
SCENARIO = PACKAGE.parent / "examples" / "scenarios" / "paper_example2.toml"
KERNEL = "ftsmc_pin.simulate.kernel.advance"

RUN = """
import json
from ftsmc_pin import _jit, _warm
{patch}
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
prep = prepare(load_scenario({scenario!r}), controllers=["computed_torque"], duration=0.05)
res = run_prepared(prep, "computed_torque")
own = [_jit.qualified_name(d) for d in _jit.REGISTRY if d._ftsmc_cache.misses]
print(json.dumps({{"tau": res.tau.tolist(), "compiled": _jit.compiled_here(), "own": own}}))
"""

# The worker is handed arguments of a type the kernel cannot take: it fails to compile.
BROKEN_WORKER = """
_start = _warm._start_worker
_warm._start_worker = lambda jobs: _start([(fn, tuple("x" for _ in args)) for fn, args in jobs])
"""


def _run(cache: Path, patch: str = "") -> dict:
    env = {**os.environ, "FTSMC_PIN_CACHE_DIR": str(cache)}
    env.pop(_warm.WORKER_ENV, None)
    code = RUN.format(patch=patch, scenario=str(SCENARIO))
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
        timeout=900,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_worker_compiles_the_kernel_and_the_run_is_the_same(tmp_path: Path) -> None:
    """Fresh caches: (1) with the worker, the kernel is compiled (compiled_here) but not by
    this process, which compiled the law; (2) the same cache again compiles nothing; (3) with
    a worker that fails, this process compiles the kernel itself and the torques are those of
    (1) to the last bit (one compiled code, whichever process compiled it)."""
    if not _warm._worker_allowed():
        pytest.skip("a compile worker needs a second core")
    first = _run(tmp_path / "cache")
    assert KERNEL in first["compiled"], first["compiled"]
    assert KERNEL not in first["own"], first["own"]
    assert "ftsmc_pin.controllers.computed_torque.computed_torque_step" in first["own"]

    again = _run(tmp_path / "cache")
    assert again["compiled"] == []
    assert again["tau"] == first["tau"]

    alone = _run(tmp_path / "other", BROKEN_WORKER)
    assert KERNEL in alone["own"], alone["own"]
    assert np.isfinite(alone["tau"]).all()
    assert alone["tau"] == first["tau"]


def _named() -> None:
    """A module-level function that fake compiled functions stand for."""


class _Fake:
    """What warm_up reads of a compiled function: not cached, compiles by signature."""

    def __init__(self, tmp_path: Path, error: BaseException | None = None) -> None:
        self._ftsmc_py_func = _named
        self._ftsmc_cache = types.SimpleNamespace(index_path=lambda: tmp_path / "absent.nbi")
        self.signatures: list[tuple] = []
        self.error = error

    def compile(self, signature: tuple) -> None:
        if self.error is not None:
            raise self.error
        self.signatures.append(signature)


@pytest.mark.parametrize("error", [RuntimeError("typing failed"), KeyboardInterrupt()])
def test_an_error_in_this_process_stops_the_worker(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: BaseException
) -> None:
    """The worker's group is not wanted any more when this process's share fails: the error
    reaches the caller and the worker is killed, not left compiling."""
    started: list[subprocess.Popen] = []

    def start(jobs: list) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        started.append(proc)
        return proc

    monkeypatch.setattr(_warm, "_start_worker", start)
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: True)
    groups = [[(_Fake(tmp_path), (1.0,))], [(_Fake(tmp_path, error), (1.0,))]]
    with pytest.raises(type(error)):
        _warm.warm_up(groups, _warm.CompileTimer())
    assert len(started) == 1
    assert started[0].poll() is not None, "the worker still runs"


def test_a_finished_worker_is_noted_and_its_group_loaded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After this process's share, warm_up waits for the worker, notes what it reports as
    compiled, and compiles (in a real run: loads from the cache) the worker's group here."""
    report = "import pickle, sys; sys.stdout.buffer.write(pickle.dumps(['pkg.kernel']))"

    def start(jobs: list) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-c", report], stdout=subprocess.PIPE)

    monkeypatch.setattr(_warm, "_start_worker", start)
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: True)
    monkeypatch.setattr(_jit, "_WORKER_COMPILED", [])
    kernel, law = _Fake(tmp_path), _Fake(tmp_path)
    timer = _warm.CompileTimer()
    _warm.warm_up([[(kernel, (1.0,))], [(law, (2,))]], timer)
    assert kernel.signatures and law.signatures
    assert "pkg.kernel" in _jit.compiled_here()
    assert timer.seconds > 0.0


def test_one_group_or_no_second_core_means_no_worker(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker only pays when two groups are missing and a second core is there to run it."""
    monkeypatch.setattr(_warm, "_start_worker", lambda jobs: pytest.fail("a worker started"))
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: True)
    only = _Fake(tmp_path)
    _warm.warm_up([[(only, (1.0,))], []], _warm.CompileTimer())
    assert only.signatures
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: False)
    _warm.warm_up([[(_Fake(tmp_path), (1.0,))], [(_Fake(tmp_path), (1.0,))]], _warm.CompileTimer())
    monkeypatch.undo()
    monkeypatch.setenv(_warm.WORKER_ENV, "0")
    assert not _warm._worker_allowed(), f"{_warm.WORKER_ENV}=0 does not turn the worker off"


def test_a_worker_that_hangs_is_killed_and_its_share_compiled_here(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker that does not finish in time is killed; this process compiles its group."""
    started: list[subprocess.Popen] = []

    def start(jobs: list) -> subprocess.Popen:
        code = "import time; time.sleep(60)"
        started.append(subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE))
        return started[-1]

    monkeypatch.setattr(_warm, "_start_worker", start)
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: True)
    monkeypatch.setattr(_warm, "WORKER_TIMEOUT", 0.5)
    kernel, law = _Fake(tmp_path), _Fake(tmp_path)
    _warm.warm_up([[(kernel, (1.0,))], [(law, (2,))]], _warm.CompileTimer())
    assert kernel.signatures and law.signatures
    assert started[0].poll() is not None, "the hung worker still runs"


def test_no_worker_without_a_python_interpreter(monkeypatch: pytest.MonkeyPatch) -> None:
    """Embedded in another program (sys.executable is not Python), no worker is started."""
    monkeypatch.delenv(_warm.WORKER_ENV, raising=False)
    monkeypatch.setattr(sys, "executable", "/usr/bin/some-host-program")
    assert not _warm._worker_allowed()


def test_the_processes_of_a_sweep_pool_start_no_worker(monkeypatch: pytest.MonkeyPatch) -> None:
    """A local pool (sweeps, campaigns, tuning) already runs one process per core: its
    processes compile alone."""
    from ftsmc_pin import pool

    monkeypatch.setattr(pool.signal, "signal", lambda *args: None)
    monkeypatch.delenv(_warm.WORKER_ENV, raising=False)
    pool.worker_init()  # the pool's initializer
    assert not _warm._worker_allowed()


def test_a_later_runs_law_that_fails_to_compile_does_not_stop_this_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The laws handed to ahead() are compiled early for speed only: an error in one of them
    is left for its own run to meet, with its own controller's name."""
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: False)
    kernel, law = _Fake(tmp_path), _Fake(tmp_path)
    later = _Fake(tmp_path, RuntimeError("a typing error in the second controller's law"))
    with _warm.ahead([(later, (1.0,))]):
        _warm.warm_up([[(kernel, (1.0,))], [(law, (2,))]], _warm.CompileTimer())
    assert kernel.signatures and law.signatures
    broken = _Fake(tmp_path, RuntimeError("a typing error in this run's law"))
    with pytest.raises(RuntimeError, match="this run"):
        _warm.warm_up([[(kernel, (1.0,))], [(broken, (2,))]], _warm.CompileTimer())


def _kernel_named() -> None:
    """Another module-level function, so that a fake kernel and a fake law have other names."""


class _FakeKernel(_Fake):
    def __init__(self, tmp_path: Path) -> None:
        super().__init__(tmp_path)
        self._ftsmc_py_func = _kernel_named


def test_a_worker_started_ahead_is_the_one_the_warm_up_waits_for(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """compile_soon starts one worker for a group (a second call for the same functions starts
    none); the warm-up whose group has exactly those functions starts no other worker, waits
    for that one and loads its group, and the list of workers started ahead is empty again."""
    report = "import pickle, sys; sys.stdout.buffer.write(pickle.dumps(['pkg.kernel']))"
    started: list[subprocess.Popen] = []

    def start(jobs: list) -> subprocess.Popen:
        started.append(subprocess.Popen([sys.executable, "-c", report], stdout=subprocess.PIPE))
        return started[-1]

    monkeypatch.setattr(_warm, "_start_worker", start)
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: True)
    monkeypatch.setattr(_jit, "_WORKER_COMPILED", [])
    monkeypatch.setattr(_warm, "_SOON", [])
    kernel, law = _FakeKernel(tmp_path), _Fake(tmp_path)
    _warm.compile_soon([(kernel, (1.0,))])
    _warm.compile_soon([(kernel, (1.0,))])
    assert len(started) == 1
    _warm.warm_up([[(kernel, (1.0,))], [(law, (2,))]], _warm.CompileTimer())
    assert len(started) == 1, "the warm-up started a second worker"
    assert kernel.signatures and law.signatures
    assert "pkg.kernel" in _jit.compiled_here()
    assert _warm._SOON == []


def test_a_worker_started_ahead_that_no_warm_up_takes_is_ended_at_exit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A command that fails before its first run leaves no compile worker behind: the exit
    hook ends it. A warm-up of other functions does not take it."""
    started: list[subprocess.Popen] = []

    def start(jobs: list) -> subprocess.Popen:
        started.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]))
        return started[-1]

    monkeypatch.setattr(_warm, "_start_worker", start)
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: False)  # no worker for the warm-up
    monkeypatch.setattr(_warm, "_SOON", [])
    _warm.compile_soon([(_FakeKernel(tmp_path), (1.0,))])
    assert started == [], "a worker started where none is allowed"
    monkeypatch.setattr(_warm, "_worker_allowed", lambda: True)
    _warm.compile_soon([(_FakeKernel(tmp_path), (1.0,))])
    law = _Fake(tmp_path)
    monkeypatch.setattr(_warm, "_start_worker", lambda jobs: pytest.fail("a worker started"))
    _warm.warm_up([[(law, (2,))]], _warm.CompileTimer())
    assert law.signatures and started[0].poll() is None
    _warm._kill_soon()
    assert started[0].poll() is not None, "the worker started ahead still runs"
    assert _warm._SOON == []


COLD = """
import json
from numba.core import types
from ftsmc_pin import _jit, _warm
from ftsmc_pin.simulate.loop import compile_kernel_soon
compile_kernel_soon()
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
prep = prepare(load_scenario({scenario!r}), duration=0.05)
taus = [run_prepared(prep, name).tau.tolist() for name in prep.controllers]
versions = {{}}
for d in _jit.REGISTRY:
    sigs = getattr(d, "signatures", ())  # a jit function's versions (a ufunc has its loops)
    versions[_jit.qualified_name(d)] = [str(s) for s in sigs]
literal = [n for n, sigs in versions.items() if len(sigs) > 1 or "Literal" in " ".join(sigs)]
own = [_jit.qualified_name(d) for d in _jit.REGISTRY if d._ftsmc_cache.misses]
print(json.dumps({{"taus": taus, "compiled": _jit.compiled_here(), "own": own,
                  "literal": literal}}))
"""


@pytest.mark.slow
def test_a_cold_start_compiles_the_kernel_ahead_once_per_function(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A cold start that calls compile_kernel_soon first (as the run command does): the kernel
    comes from that worker, this process compiles the laws, and every compiled function has
    one version, none for a literal argument (numba compiles one version per constant value
    passed to a callee: the kernel's rule is that no helper takes one). The torques equal a
    run that compiled everything in one process, to the last bit."""
    monkeypatch.delenv(_warm.WORKER_ENV, raising=False)  # as a user's shell has it
    if not _warm._worker_allowed():
        pytest.skip("a compile worker needs a second core")
    env = {**os.environ, "FTSMC_PIN_CACHE_DIR": str(tmp_path / "cache")}
    env.pop(_warm.WORKER_ENV, None)
    code = COLD.format(scenario=str(SCENARIO))
    run = [sys.executable, "-c", code]
    done = subprocess.run(run, env=env, capture_output=True, text=True, check=True, timeout=900)
    first = json.loads(done.stdout.strip().splitlines()[-1])
    assert KERNEL in first["compiled"] and KERNEL not in first["own"], first
    assert "ftsmc_pin.controllers.ftsmc.ftsmc_step" in first["own"], first["own"]
    assert first["literal"] == [], first["literal"]
    env = {**env, "FTSMC_PIN_CACHE_DIR": str(tmp_path / "alone"), _warm.WORKER_ENV: "0"}
    done = subprocess.run(run, env=env, capture_output=True, text=True, check=True, timeout=900)
    alone = json.loads(done.stdout.strip().splitlines()[-1])
    assert KERNEL in alone["own"] and alone["literal"] == [], alone
    assert alone["taus"] == first["taus"]


def test_the_remembered_argument_types_are_numbas_own() -> None:
    """warm_up remembers the numba types of the arguments it has typed (by dtype, dimensions,
    memory order, writeability, alignment): every kind of argument a run passes gets exactly
    numba.typeof's type, also when another argument of the same key was typed first, and
    arguments that differ in any of these get different types."""
    import numba

    record = np.zeros(1, dtype=[("a", "f8"), ("b", "f8", (2,))])
    readonly = np.zeros(3)
    readonly.flags.writeable = False
    wide = np.zeros((3, 4))
    cases = [
        np.zeros(3), np.zeros(5), np.zeros(3, dtype=np.int64), np.zeros(3, dtype=bool),
        readonly, wide, np.asfortranarray(wide), wide[:, ::2], np.zeros(3)[::2],
        record, record[0], (np.zeros(2), np.eye(2)), (np.zeros(2), np.zeros(2, np.int64)),
        1, 2, 1.5, True, False, np.float64(2.0), np.int32(3), 2**63,
    ]  # fmt: skip
    for first in (False, True):  # the second pass reads the remembered types
        for value in cases:
            assert _warm._signature((value,)) == (numba.typeof(value),), (first, value)
    kinds = {_warm._signature((value,)) for value in cases}
    assert len(kinds) == len({(numba.typeof(value),) for value in cases})
