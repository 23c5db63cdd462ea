"""Compiling before a run: the compile worker of a cold start, and the warm-up of each run.

A run compiles (or loads from the cache) its compiled functions before it starts
([`warm_up`][ftsmc_pin._warm.warm_up]): the kernel's entry points, the law, the streamed
metrics, each for the types of the run's own arguments. On a cold cache with a second core, a
worker process compiles the kernel while this process compiles the laws; the run command
starts that worker first thing ([`compile_soon`][ftsmc_pin._warm.compile_soon]). The
compiled functions, their keys and their cache are [`ftsmc_pin._jit`][ftsmc_pin._jit];
docs/compile-cache.md measures both.
"""

from __future__ import annotations

import atexit
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numba
import numpy as np

from ._jit import CACHE_DIR, compiled_here, is_cached, note_compiled_elsewhere, python_function
from ._jit import qualified_name as _name

_PACKAGE = Path(__file__).resolve().parent


#: Set to ``0`` to compile everything in the calling process (no compile worker).
WORKER_ENV = "FTSMC_PIN_COMPILE_WORKER"

#: How long `warm_up` waits for a worker before it kills it and compiles its share itself.
WORKER_TIMEOUT = 600.0

#: A call to make once, for its compiled version: (compiled function, arguments).
Job = tuple[Callable[..., Any], tuple[Any, ...]]


def _missing(jobs: list[Job]) -> bool:
    return any(not is_cached(fn) for fn, _ in jobs)


def _worker_allowed() -> bool:
    if os.environ.get(WORKER_ENV, "1").strip() == "0":
        return False
    if not Path(sys.executable or "-").name.lower().startswith("python"):
        return False  # embedded in another program: no interpreter to start
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return cores >= 2


def _start_worker(jobs: list[Job]) -> Any:
    """A process that compiles ``jobs`` into the cache folder (None if it cannot be started).
    It imports this very package (its folder is put first on its path) and checks it did."""
    import pickle
    import subprocess

    try:
        wanted = [
            (python_function(fn).__module__, python_function(fn).__qualname__, _signature(args))
            for fn, args in jobs
        ]
        payload = pickle.dumps((str(_PACKAGE), wanted))
    except Exception:  # an argument numba cannot type here: compile in this process instead
        return None
    env = {**os.environ, "FTSMC_PIN_CACHE_DIR": str(CACHE_DIR), WORKER_ENV: "0"}
    code = "from ftsmc_pin._warm import _worker_main; _worker_main()"
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, env=env, cwd=str(_PACKAGE.parent),
        )  # fmt: skip
        proc.stdin.write(payload)  # type: ignore[union-attr]
        proc.stdin.close()  # type: ignore[union-attr]
    except OSError:
        return None
    proc.stdin = None  # written and closed: communicate() reads stdout only
    return proc


def _worker_main() -> None:  # pragma: no cover  (runs in the worker process)
    """The compile worker: read (package folder, jobs) from stdin, compile each job into the
    cache folder, print what it compiled (a pickled list of names) on stdout."""
    import importlib
    import pickle

    package, wanted = pickle.loads(sys.stdin.buffer.read())
    if str(_PACKAGE) != package:  # another copy of the package: its keys would differ
        sys.exit(3)
    for module, qualname, signature in wanted:
        fn: Any = importlib.import_module(module)
        for part in qualname.split("."):
            fn = getattr(fn, part)
        fn.compile(signature)
    sys.stdout.buffer.write(pickle.dumps(compiled_here()))


def _finish_worker(proc: Any) -> None:
    """Wait for the worker and note what it compiled; a worker that failed, or did not finish
    within `WORKER_TIMEOUT`, is ignored (this process then compiles what is missing, and
    meets any error itself)."""
    import pickle
    import subprocess

    try:
        out, _ = proc.communicate(timeout=WORKER_TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return
    except BaseException:  # interrupted while waiting
        proc.kill()
        proc.wait()
        raise
    if proc.returncode == 0:
        try:
            note_compiled_elsewhere(pickle.loads(out))
        except Exception:
            pass


#: The numba types of arguments already typed in this process, by `_arg_key`.
_TYPED: dict[tuple[Any, ...], tuple[Any, ...]] = {}


def _arg_key(a: Any) -> Any:
    """What numba's type of ``a`` depends on, cheaply (None: not known here): an array's
    dtype, dimensions, memory order, writeability and alignment; a tuple's items; a NumPy
    scalar's type and dtype; a Python number's or bool's type."""
    if isinstance(a, np.ndarray):
        f = a.flags
        return (a.dtype, a.dtype.isalignedstruct, a.ndim, f.c_contiguous, f.f_contiguous,
                f.writeable, f.aligned)  # fmt: skip
    if isinstance(a, tuple):
        items = tuple(_arg_key(x) for x in a)
        return None if None in items else ("tuple", items)
    if isinstance(a, np.generic):  # a record's type depends on its dtype
        return (type(a), a.dtype, a.dtype.isalignedstruct)
    if isinstance(a, (bool, float)) or (isinstance(a, int) and abs(a) < 2**62):
        return type(a)
    return None


def _signature(args: tuple[Any, ...]) -> tuple[Any, ...]:
    """The numba types of ``args`` (``numba.typeof`` of each, remembered by `_arg_key`: a
    run's warm-up types the same kinds of arguments every time)."""
    key = tuple(_arg_key(a) for a in args)
    if None in key:
        return tuple(numba.typeof(a) for a in args)
    sig = _TYPED.get(key)
    if sig is None:
        sig = _TYPED[key] = tuple(numba.typeof(a) for a in args)
    return sig


def _importable(fn: Any) -> bool:
    py = python_function(fn)
    return py is not None and py.__module__ != "__main__" and "<locals>" not in py.__qualname__


#: Jobs of runs to come, compiled by the next `warm_up` along with its own (see
#: `ahead`).
_AHEAD: list[Job] = []


@contextmanager
def ahead(jobs: list[Job]) -> Iterator[None]:
    """Within this block, the first `warm_up` also compiles ``jobs`` (the laws of the
    runs that follow, say), so that they too are compiled while a worker compiles the kernel."""
    _AHEAD[:] = jobs
    try:
        yield
    finally:
        _AHEAD.clear()


#: Compile workers started ahead of the `warm_up` that needs them (`compile_soon`), each with
#: the names of the functions it compiles.
_SOON: list[tuple[frozenset[str], Any]] = []


def _names(jobs: list[Job]) -> frozenset[str]:
    return frozenset(_name(fn) for fn, _ in jobs)


def _kill_soon() -> None:
    """At exit: end the workers started ahead that no `warm_up` took (a command that failed
    before its first run)."""
    while _SOON:
        _, proc = _SOON.pop()
        proc.kill()
        proc.wait()


def compile_soon(jobs: list[Job]) -> None:
    """Start a compile worker for ``jobs`` now, while this process still prepares what it will
    run, if the cache lacks one of them, a worker is allowed (`warm_up`) and none runs for
    them yet. The next `warm_up` with a group of exactly these functions waits for this
    worker instead of starting one; a worker that no `warm_up` takes is ended at exit."""
    names = _names(jobs)
    if any(started == names for started, _ in _SOON):
        return
    if not (_missing(jobs) and all(_importable(fn) for fn, _ in jobs) and _worker_allowed()):
        return
    proc = _start_worker(jobs)
    if proc is not None:
        if not _SOON:
            atexit.register(_kill_soon)
        _SOON.append((names, proc))


def _started_for(groups: list[list[Job]]) -> tuple[list[Job] | None, Any]:
    """The group of ``groups`` that a worker started by `compile_soon` compiles, and that
    worker (taken from the list), or (None, None)."""
    for entry in _SOON:
        for group in groups:
            if group and _names(group) == entry[0]:
                _SOON.remove(entry)
                return group, entry[1]
    return None, None


def warm_up(groups: list[list[Job]], timer: CompileTimer) -> None:
    """Compile, or load from the cache, the version of each job's function for the types of
    its arguments (nothing is called), adding the time to ``timer`` if anything was missing.

    ``groups`` are independent (a function of one never calls a function of another that the
    cache lacks): the kernel's, the law's, the streamed metrics'; the jobs given to `ahead`
    form more groups. When two groups have a function the cache lacks and the machine has a
    second core, a worker process compiles the first of them into the cache (or the worker
    `compile_soon` started for one of them goes on) while this process compiles the others,
    then this process loads it from the cache: a cold start takes about the time of the
    larger part instead of the sum. ``FTSMC_PIN_COMPILE_WORKER=0`` turns the worker off.
    """
    later = [[job] for job in _AHEAD]  # a later run meets its law's errors itself
    _AHEAD.clear()
    groups = [group for group in groups if group] + later
    jobs = [job for group in groups for job in group]
    if all(_signature(args) in fn.signatures for fn, args in jobs):
        return  # each compiled or loaded by this process already (its later runs)
    before = sum(len(fn.signatures) for fn, _ in jobs)
    start = time.perf_counter()
    theirs, proc = _started_for(groups)  # a worker started ahead (compile_soon)
    if proc is None:
        missing = [g for g in groups if _missing(g) and all(_importable(fn) for fn, _ in g)]
        if missing and any(_missing(g) for g in groups if g is not missing[0]):
            if _worker_allowed():
                theirs, proc = missing[0], _start_worker(missing[0])
    try:
        for group in groups:
            if proc is None or group is not theirs:
                _compile(group, optional=any(group is g for g in later))
    except BaseException:  # an error or an interrupt here: the worker's work is not wanted
        if proc is not None:
            proc.kill()
            proc.wait()
        raise
    if proc is not None:
        _finish_worker(proc)
        # Loaded from the cache (compiled here if the worker failed).
        _compile(theirs, optional=any(theirs is g for g in later))
    if sum(len(fn.signatures) for fn, _ in jobs) > before:
        timer.seconds += time.perf_counter() - start


def _compile(group: list[Job], optional: bool) -> None:
    """Compile (or load) each job of ``group``; an ``optional`` group's errors are ignored."""
    try:
        for fn, args in group:
            fn.compile(_signature(args))
    except Exception:
        if not optional:
            raise


class CompileTimer:
    """Wall time a run spent compiling, or loading from the cache, what it calls
    (`warm_up`)."""

    def __init__(self) -> None:
        self.seconds = 0.0
