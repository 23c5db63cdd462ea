"""How ftsmc_pin compiles its laws: numba, cached on disk, keyed by the compiled source.

Every control law, the observer, the paper's building blocks and the simulator's kernels are
written once, as numba functions decorated with :func:`jit` (or :func:`ufunc` for the
element-wise building blocks). The Python classes call them, and so does the simulator.

numba's own cache checks only the timestamp of the file that holds a function, not of the
files it calls: a cached simulator kernel would keep running an old control law after the
law's file was edited. So the cache lives in a folder named after a hash of every package
file that holds compiled code (and of the numba and NumPy versions): an edit anywhere in them
selects a fresh folder and everything recompiles once (a few seconds). The folder is
``$FTSMC_PIN_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ftsmc_pin/numba`` (by default
``~/.cache/ftsmc_pin/numba``), with one sub-folder per hash.

A controller defined outside the package (a user's compiled law) is cached by numba beside
its own file, as usual; it is called by the simulator from Python, never compiled into the
package's kernels, so an edit to it always takes effect.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numba
import numpy as np

_PACKAGE = Path(__file__).resolve().parent
_MARKERS = (b"@jit", b"@ufunc")  # a file with one of these holds compiled code

F = TypeVar("F", bound=Callable[..., Any])


def _fingerprint() -> str:
    """sha256 over every package source file that holds compiled code, and the versions."""
    digest = hashlib.sha256()
    digest.update(f"numba {numba.__version__} numpy {np.__version__}".encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        text = path.read_bytes()
        if any(marker in text for marker in _MARKERS):
            digest.update(str(path.relative_to(_PACKAGE)).encode())
            digest.update(text)
    return digest.hexdigest()[:16]


def _cache_root() -> Path:
    env = os.environ.get("FTSMC_PIN_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "ftsmc_pin" / "numba"


#: Hash of the compiled source (see the module docstring).
FINGERPRINT = _fingerprint()
#: Where the compiled code of this version of the source is cached.
CACHE_DIR = _cache_root() / FINGERPRINT


class _PackageCache:
    """Point numba's cache at :data:`CACHE_DIR` while a package function is decorated (numba
    reads ``config.CACHE_DIR`` when it sets up a function's cache, not later)."""

    def __enter__(self) -> None:
        self._old = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(CACHE_DIR)

    def __exit__(self, *exc: object) -> None:
        numba.config.CACHE_DIR = self._old


def jit(fn: F) -> F:
    """Compile ``fn`` with numba in nopython mode, cached (no ``fastmath``: IEEE arithmetic;
    ``error_model="numpy"``: x/0 gives ±inf or NaN as in NumPy, never an exception)."""
    with _PackageCache():
        return numba.njit(cache=True, error_model="numpy")(fn)  # type: ignore[return-value]


def ufunc(fn: F) -> F:
    """A NumPy ufunc compiled from a scalar function of floats (numba ``vectorize``, compiled
    lazily for the types it meets): it broadcasts over arrays when called from Python and is
    an ordinary scalar function inside compiled code."""
    with _PackageCache():
        compiled = numba.vectorize(cache=True)(fn)
    return compiled  # type: ignore[return-value]


class CompileTimer:
    """Wall time spent in the first calls of compiled functions (compiling or loading)."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def first_call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Call ``fn(*args)``; if it had no compiled version for these types yet, add the
        time to :attr:`seconds`."""
        before = len(getattr(fn, "signatures", ()))
        start = time.perf_counter()
        out = fn(*args)
        if len(getattr(fn, "signatures", ())) > before:
            self.seconds += time.perf_counter() - start
        return out
