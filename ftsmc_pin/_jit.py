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

What it saves is measured in docs/compile-cache.md. The compile worker of a cold start is
[`ftsmc_pin._warm`][ftsmc_pin._warm].

The cache is one folder, ``$FTSMC_PIN_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/ftsmc_pin/numba`` (by default ``~/.cache/ftsmc_pin/numba``); each version of a
function has its own index file there (``<module>.<function>-<key>.py<version>.nbi``), so old
versions stay until the folder is deleted. A compiled law written outside the package with
this `jit` is cached the same way (its key has its absolute file path).
"""

from __future__ import annotations

import enum
import hashlib
import inspect
import marshal
import os
import sys
import types
from collections.abc import Callable, Iterator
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


#: What compile workers started by this process compiled (`note_compiled_elsewhere`).
_WORKER_COMPILED: list[str] = []


def note_compiled_elsewhere(names: list[str]) -> None:
    """Note the functions a compile worker of this process compiled
    ([`ftsmc_pin._warm`][ftsmc_pin._warm]), for `compiled_here`."""
    _WORKER_COMPILED.extend(names)


def compiled_here() -> list[str]:
    """Qualified names (``module.function``) of the registered functions that this process, or
    a compile worker it started (``_warm.warm_up``), compiled because the cache did not have
    them (rather than loaded)."""
    here = [qualified_name(d) for d in REGISTRY if d._ftsmc_cache.misses]
    return here + [name for name in _WORKER_COMPILED if name not in here]


def python_function(fn: Any) -> types.FunctionType | None:
    """The Python function a compiled function of `jit` or `ufunc` was made from (None for
    any other object)."""
    found = getattr(fn, "_ftsmc_py_func", None)
    return found if isinstance(found, types.FunctionType) else None


def qualified_name(fn: Any) -> str:
    """``module.function`` of a compiled function of `jit` or `ufunc`."""
    py = python_function(fn)
    if py is None:
        raise TypeError(f"{fn!r} was not compiled by ftsmc_pin._jit.jit or ufunc")
    return f"{py.__module__}.{py.__qualname__}"
