"""How ftsmc_pin compiles its laws: numba, cached on disk, each function under its own key.

Every control law, the observer, the paper's building blocks and the simulator's kernel are
written once, as numba functions decorated with `jit` (or `ufunc` for the
element-wise building blocks). The Python classes call them, and so does the simulator.

**The cache key of a compiled function** (`function_key`) is a hash of

* its own code (bytecode, constants and names, nested code included: not its comments or
  its position in the file), its file (relative to the package) and qualified name;
* the numba, NumPy and Python versions and the compile options;
* the keys of the compiled functions it calls: every name its code reads (globals, closure
  cells, attributes of a module it reads) that is a function compiled by `jit` or
  `ufunc` (or by numba's own decorators), recursively;
* the value of every other module-level constant its code reads (numba freezes a global
  number, string, tuple, array or ``IntEnum`` into the compiled code; an ``IntEnum`` counts by
  its members' names and values).

numba compiles a callee into each caller, so a caller must recompile when a callee changes,
and only then: numba's own cache looks at the timestamp of the caller's file alone (numba issue
#1833), so a cached caller would keep running an old callee from another file, and an edit
anywhere in a file invalidates every function of that file. With the key above (the design of
numba PR #8375 and issue #9316), an edit of ``controllers/ftsmc.py`` recompiles the FTSMC's law
and nothing else: the simulator's kernel does not call any law (the loop calls the law from
Python), so its key does not change. An edit of ``functions.py`` changes the key of every law
that calls the edited block, which then recompiles. The rule's limit: a value reached in
another way than a name of the function's code (an object's attribute read at run time, a
file) is not part of the key; compiled code in this package reads only its arguments.

What it saves, and the compile worker of a cold start (`warm_up`, `compile_soon`), are
measured in docs/compile-cache.md.

The cache is one folder, ``$FTSMC_PIN_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/ftsmc_pin/numba`` (by default ``~/.cache/ftsmc_pin/numba``); each version of a
function has its own index file there (``<module>.<function>-<key>.py<version>.nbi``), so old
versions stay until the folder is deleted. A compiled law written outside the package with
this `jit` is cached the same way (its key has its absolute file path).
"""

from __future__ import annotations

import atexit
import enum
import hashlib
import inspect
import marshal
import os
import sys
import time
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import numba
import numpy as np
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    IndexDataCacheFile,
    _Cache,
    _CacheLocator,
)
from numba.core.dispatcher import Dispatcher
from numba.np.ufunc.dufunc import DUFunc

_PACKAGE = Path(__file__).resolve().parent

F = TypeVar("F", bound=Callable[..., Any])

#: Options of every function compiled by `jit` (part of the key).
JIT_OPTIONS: dict[str, Any] = {"error_model": "numpy", "no_cfunc_wrapper": True}


def _cache_root() -> Path:
    env = os.environ.get("FTSMC_PIN_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "ftsmc_pin" / "numba"


#: Where the compiled code is cached (one folder for every version of every function).
CACHE_DIR = _cache_root()

#: Every function compiled through this module, in the order of decoration.
REGISTRY: list[Any] = []


# --------------------------------------------------------------------------------------------
# The key


def _py_func(obj: object) -> types.FunctionType | None:
    """The Python function of a compiled function (made by `jit`, `ufunc`, or
    numba's own decorators: their code enters a caller's key too), else None."""
    found = getattr(obj, "_ftsmc_py_func", None)
    if found is None and isinstance(obj, (Dispatcher, DUFunc)):
        found = getattr(getattr(obj, "_dispatcher", obj), "py_func", None)
    return found if isinstance(found, types.FunctionType) else None


def _code_names(code: types.CodeType) -> Iterator[str]:
    """Names the code (and the code nested in it) reads as globals or attributes."""
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _code_names(const)


def _constant_text(value: object) -> str | None:
    """A stable text of a value numba freezes into compiled code, None if it is not one."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return repr(value)
    if isinstance(value, np.dtype):
        return repr(value.descr)
    if isinstance(value, type) and issubclass(value, enum.Enum):  # a named option's values
        return repr([(m.name, m.value) for m in value])
    if isinstance(value, np.ndarray):
        return (
            f"array {value.dtype.str} {value.shape} "
            + hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
        )
    if isinstance(value, tuple):
        parts = [_constant_text(v) for v in value]
        return None if any(p is None for p in parts) else "(" + ",".join(parts) + ")"  # type: ignore[arg-type]
    return None


def _code_of(code: types.CodeType) -> bytes:
    """The code a function runs: bytecode, constants, names (nested code included), without
    its file or line positions, so a comment or an edit above the function does not count."""
    return marshal.dumps(_normalized(code))


def _normalized(code: types.CodeType) -> types.CodeType:
    consts = tuple(
        _normalized(c)
        if isinstance(c, types.CodeType)
        else tuple(sorted(c, key=repr))  # a set's order may change between processes
        if isinstance(c, frozenset)
        else c
        for c in code.co_consts
    )
    return code.replace(co_consts=consts, co_firstlineno=1, co_linetable=b"", co_filename="")


def _file_of(fn: types.FunctionType) -> str:
    path = Path(inspect.getfile(fn)).resolve()
    try:
        return "ftsmc_pin/" + path.relative_to(_PACKAGE).as_posix()
    except ValueError:
        return str(path)


def _references(py: types.FunctionType) -> list[tuple[str, object]]:
    """(name, value) of every global, closure cell and module attribute the code reads."""
    names = sorted(set(_code_names(py.__code__)))
    env = py.__globals__
    values: list[tuple[str, object]] = [(n, env[n]) for n in names if n in env]
    if py.__closure__:
        values += [
            (name, cell.cell_contents)
            for name, cell in zip(py.__code__.co_freevars, py.__closure__, strict=True)
        ]
    out = []
    for name, value in values:
        if isinstance(value, types.ModuleType):  # module.attribute: the attributes it reads
            out += [(f"{name}.{a}", getattr(value, a)) for a in names if hasattr(value, a)]
        else:
            out.append((name, value))
    return out


def callees(fn: object) -> set[str]:
    """Qualified names of every compiled function ``fn`` calls, directly or not."""
    seen: dict[int, str] = {}
    todo = [_py_func(fn)]
    while todo:
        py = todo.pop()
        for _, value in _references(py):  # type: ignore[arg-type]
            callee = _py_func(value)
            if callee is not None and id(callee) not in seen:
                seen[id(callee)] = f"{callee.__module__}.{callee.__qualname__}"
                todo.append(callee)
    return set(seen.values())


_KEYS: dict[int, str] = {}


def function_key(fn: object, _active: tuple[int, ...] = ()) -> str:
    """The cache key of a compiled function (see the module docstring), a hex string."""
    py = _py_func(fn) or fn
    if not isinstance(py, types.FunctionType):
        raise TypeError(f"{fn!r} is not a function compiled by ftsmc_pin._jit")
    ident = id(py)
    if ident in _KEYS:
        return _KEYS[ident]
    digest = hashlib.sha256()
    digest.update(
        f"numba {numba.__version__} numpy {np.__version__} python {sys.version_info[:2]} "
        f"{getattr(fn, '_ftsmc_kind', '?')} {sorted(JIT_OPTIONS.items())}\n".encode()
    )
    digest.update(f"{_file_of(py)}:{py.__qualname__}\n".encode())
    digest.update(_code_of(py.__code__))
    digest.update(repr(py.__defaults__).encode())
    for name, value in _references(py):
        callee = _py_func(value)
        if callee is not None:
            if id(callee) == ident or id(callee) in _active:  # recursion: the name suffices
                digest.update(f"{name} -> recursive {callee.__qualname__}\n".encode())
            else:
                digest.update(f"{name} -> {function_key(value, (*_active, ident))}\n".encode())
            continue
        text = _constant_text(value)
        if text is not None:
            digest.update(f"{name} = {text}\n".encode())
    key = digest.hexdigest()[:20]
    _KEYS[ident] = key
    return key


# --------------------------------------------------------------------------------------------
# numba's cache, with the key in the file name


class _KeyedLocator(_CacheLocator):
    """Cache files in `CACHE_DIR`, named and stamped by the function's key."""

    def __init__(self, py_func: types.FunctionType, key: str) -> None:
        self._key = key
        self._path = str(CACHE_DIR)
        self._py_file = inspect.getfile(py_func)  # where numba's "cannot cache" warning points

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> str:
        return self._key

    def get_disambiguator(self) -> str:
        return self._key

    @classmethod
    def from_function(cls, py_func, py_file):  # numba's interface; not used here
        return None


class _KeyedImpl(CompileResultCacheImpl):
    def __init__(self, py_func: types.FunctionType, key: str) -> None:  # as numba's, keyed
        self._lineno = py_func.__code__.co_firstlineno
        self._locator = _KeyedLocator(py_func, key)
        fullname = f"{Path(inspect.getfile(py_func)).stem}.{py_func.__qualname__}"
        self._filename_base = self.get_filename_base(fullname, getattr(sys, "abiflags", ""))


class _KeyedFunctionCache(FunctionCache):
    def __init__(self, py_func: types.FunctionType, key: str) -> None:  # as numba's, keyed
        self._name = repr(py_func)
        self._py_func = py_func
        self._impl = _KeyedImpl(py_func, key)
        self._cache_path = self._impl.locator.get_cache_path()
        self._cache_file = IndexDataCacheFile(
            cache_path=self._cache_path, filename_base=self._impl.filename_base, source_stamp=key
        )
        self.enable()


class _LazyCache(_Cache):
    """numba's cache of one function, set up at its first compile (the key needs every callee
    defined, which is not yet the case when the function is decorated)."""

    def __init__(self, owner: object, py_func: types.FunctionType) -> None:
        self._owner = owner
        self._py_func = py_func
        self._cache: FunctionCache | None = None
        self._enabled = True
        #: Versions compiled in this process because the cache did not have them.
        self.misses = 0

    def _real(self) -> FunctionCache:
        if self._cache is None:
            self._cache = _KeyedFunctionCache(self._py_func, function_key(self._owner))
            if not self._enabled:
                self._cache.disable()
        return self._cache

    @property
    def cache_path(self) -> str:
        return str(CACHE_DIR)

    def index_path(self) -> Path:
        """The index file of this version of the function (exists once it was cached)."""
        impl = self._real()._impl
        return Path(impl.locator.get_cache_path()) / f"{impl.filename_base}.nbi"

    def load_overload(self, sig, target_context):
        found = self._real().load_overload(sig, target_context)
        if found is None:
            self.misses += 1
        return found

    def save_overload(self, sig, data):
        self._real().save_overload(sig, data)

    def enable(self) -> None:
        self._enabled = True
        if self._cache is not None:
            self._cache.enable()

    def disable(self) -> None:
        self._enabled = False
        if self._cache is not None:
            self._cache.disable()

    def flush(self) -> None:
        if self._cache is not None:
            self._cache.flush()


def _register(dispatcher: Any, cache_holder: Any, attr: str, py_func: Any, kind: str) -> None:
    dispatcher._ftsmc_py_func = py_func
    dispatcher._ftsmc_kind = kind
    cache = _LazyCache(dispatcher, py_func)
    setattr(cache_holder, attr, cache)
    dispatcher._ftsmc_cache = cache
    REGISTRY.append(dispatcher)


def jit(fn: F) -> F:
    """Compile ``fn`` with numba in nopython mode, cached under its key (no ``fastmath``:
    IEEE arithmetic; ``error_model="numpy"``: x/0 gives ±inf or NaN as in NumPy, never an
    exception)."""
    dispatcher = numba.njit(**JIT_OPTIONS)(fn)
    _register(dispatcher, dispatcher, "_cache", fn, "jit")
    return dispatcher  # type: ignore[return-value]


def ufunc(fn: F) -> F:
    """A NumPy ufunc compiled from a scalar function of floats (numba ``vectorize``, compiled
    lazily for the types it meets), cached under its key: it broadcasts over arrays when called
    from Python and is an ordinary scalar function inside compiled code."""
    compiled = numba.vectorize()(fn)
    _register(compiled, compiled._dispatcher, "cache", fn, "ufunc")
    return compiled  # type: ignore[return-value]


def is_cached(fn: object) -> bool:
    """Whether this version of a compiled function has an entry in the cache folder."""
    cache = getattr(fn, "_ftsmc_cache", None)
    return cache is not None and cache.index_path().exists()


def compiled_here() -> list[str]:
    """Qualified names (``module.function``) of the registered functions that this process, or
    a compile worker it started (`warm_up`), compiled because the cache did not have them
    (rather than loaded)."""
    here = [_name(d) for d in REGISTRY if d._ftsmc_cache.misses]
    return here + [name for name in _WORKER_COMPILED if name not in here]


def _name(fn: Any) -> str:
    return f"{fn._ftsmc_py_func.__module__}.{fn._ftsmc_py_func.__qualname__}"


# --------------------------------------------------------------------------------------------
# Two groups at once: a compile worker


#: Set to ``0`` to compile everything in the calling process (no compile worker).
WORKER_ENV = "FTSMC_PIN_COMPILE_WORKER"

#: How long `warm_up` waits for a worker before it kills it and compiles its share itself.
WORKER_TIMEOUT = 600.0

#: What compile workers started by this process compiled (see `compiled_here`).
_WORKER_COMPILED: list[str] = []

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
            (fn._ftsmc_py_func.__module__, fn._ftsmc_py_func.__qualname__, _signature(args))
            for fn, args in jobs
        ]
        payload = pickle.dumps((str(_PACKAGE), wanted))
    except Exception:  # an argument numba cannot type here: compile in this process instead
        return None
    env = {**os.environ, "FTSMC_PIN_CACHE_DIR": str(CACHE_DIR), WORKER_ENV: "0"}
    code = "from ftsmc_pin._jit import _worker_main; _worker_main()"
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
            _WORKER_COMPILED.extend(pickle.loads(out))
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
    py = getattr(fn, "_ftsmc_py_func", None)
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
    cache lacks): the kernel's, then the law's; the jobs given to `ahead` form more
    groups. When two groups have a function the cache lacks and the machine has a second core,
    a worker process compiles the first of them into the cache while this process compiles the
    others, then this process loads it from the cache: a cold start takes about the time of
    the larger part instead of the sum (the worker's own start, about 1 s, runs meanwhile).
    ``FTSMC_PIN_COMPILE_WORKER=0`` turns the worker off.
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
    if proc is not None and theirs is not None:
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
