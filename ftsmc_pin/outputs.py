"""Safe outputs: atomic files, a lock per output folder, safe names, signals and memory.

* [`atomic_write`][ftsmc_pin.outputs.atomic_write],
  [`atomic_write_text`][ftsmc_pin.outputs.atomic_write_text]: a file is written under a temporary
  name in
  its own folder, flushed to disk (``fsync``) and renamed into place (``os.replace``), so a
  reader sees the old file or the new one, never a partial one; on any error (disk full,
  Ctrl-C) the temporary file is removed.
* [`OutputLock`][ftsmc_pin.outputs.OutputLock]: an exclusive ``fcntl.flock`` on the output folder;
  a second process is
  refused with [`OutputInUse`][ftsmc_pin.errors.OutputInUse] naming the PID of
  the holder.
* [`safe_name`][ftsmc_pin.outputs.safe_name]: a name from a scenario file that becomes a file name
  is checked first.
* `SignalGuard`: SIGINT and SIGTERM become `KeyboardInterrupt` (SIGTERM as
  [`Terminated`][ftsmc_pin.errors.Terminated]), except inside `critical` sections (writing a result
  and its
  metrics), where they are held until the section ends.
* `memory_budget`, `format_bytes`: what a run may allocate.

What a long command keeps so that ``--resume`` finishes it (its journal and its settings) is
in `ftsmc_pin.resume`.
"""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from types import FrameType
from typing import BinaryIO

import numpy as np

from .errors import FtsmcError, OutputError, OutputInUse, Terminated, UnsafeName

#: Characters a name that becomes a file name may hold (and it starts with a letter or digit).
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,99}")

#: Environment variable capping the memory a run may plan for [bytes, or with K/M/G/T].
MEMORY_ENV_VAR = "FTSMC_PIN_MEMORY_BUDGET"


# --------------------------------------------------------------------------------------------
# Names


def safe_name(value: object, what: str) -> str:
    """``value`` if it is safe as a file name, else [`UnsafeName`][ftsmc_pin.errors.UnsafeName]
    saying why.

    A safe name is 1 to 100 characters among letters, digits, ``_ . + -``, starts with a
    letter or a digit (so never ``..``, a hidden file or an option) and holds no path separator.

    Args:
        value: the name (from a scenario file or the command line).
        what: what it names, for the message (e.g. ``"controller name"``).
    """
    if not isinstance(value, str):
        raise UnsafeName(f"{what} must be a string, got {value!r}")
    if NAME_PATTERN.fullmatch(value) and ".." not in value:
        return value
    if "/" in value or "\\" in value or os.path.isabs(value):
        why = "it holds a path separator or is a path"
    elif ".." in value:
        why = "it holds '..'"
    elif not value:
        why = "it is empty"
    elif len(value) > 100:
        why = "it is longer than 100 characters"
    else:
        why = "it holds characters other than letters, digits and _ . + - (or starts with one)"
    raise UnsafeName(
        f"{what} {value!r} cannot be used as a file name: {why}; use letters, digits and "
        "_ . + - only, starting with a letter or a digit (e.g. 'ftsmc_fast')"
    )


def sanitized(text: str) -> str:
    """``text`` with every character a [`safe_name`][ftsmc_pin.outputs.safe_name] refuses replaced
    by ``_``."""
    out = re.sub(r"[^A-Za-z0-9_.+-]", "_", text).replace("..", "_")
    out = out.lstrip("._+-") or "run"
    return out[:100]


# --------------------------------------------------------------------------------------------
# Atomic files


def output_error(exc: OSError, path: Path) -> OutputError:
    """An [`OutputError`][ftsmc_pin.errors.OutputError] saying what went wrong writing ``path`` and
    how to fix it."""
    if exc.errno == errno.ENOSPC or exc.errno == errno.EDQUOT:
        fix = "the disk is full: free some space or give an --out on another disk"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        fix = "the folder is not writable: give an --out you can write to"
    elif exc.errno in (errno.ENOTDIR, errno.EEXIST):
        fix = "a file is in the way of the folder: give another --out"
    else:
        fix = "give another --out"
    reason = exc.strerror or str(exc)
    return OutputError(f"cannot write {path}: {reason}; {fix}")


def atomic_write(path: str | Path, write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` atomically: ``write(f)`` fills a temporary file of the same folder,
    which is fsynced and renamed over ``path``. Returns ``path``.

    Raises:
        OutputError: the file cannot be written (disk full, read-only folder...); no partial
            file is left behind.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise output_error(exc, path) from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        with suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise output_error(exc, path) from None
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """[`atomic_write`][ftsmc_pin.outputs.atomic_write] of a UTF-8 text."""
    data = text.encode("utf-8")
    return atomic_write(path, lambda f: f.write(data))


def atomic_move(source: Path, target: Path) -> Path:
    """Move a finished file (written in a staging folder of the same disk) onto ``target``."""
    try:
        with open(source, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(source, target)
    except OSError as exc:
        raise output_error(exc, target) from None
    return target


@contextmanager
def staging(folder: Path) -> Iterator[Path]:
    """A temporary folder inside ``folder`` for files written by code that is not atomic
    (figures, animation): move each finished file with `atomic_move`; the folder and
    whatever is left in it are removed at the end. An ``OSError`` inside (disk full) becomes
    an [`OutputError`][ftsmc_pin.errors.OutputError]."""
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".staging-", dir=folder))
    except OSError as exc:
        raise output_error(exc, folder) from None
    try:
        yield tmp
    except OutputError:
        raise
    except OSError as exc:  # e.g. a figure that does not fit on the disk
        raise output_error(exc, Path(exc.filename) if exc.filename else folder) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    """Make a rename durable (best effort: some filesystems refuse to open folders)."""
    with suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


# --------------------------------------------------------------------------------------------
# Output folder


def make_output_dir(out: str | Path) -> Path:
    """Create the output folder ``out`` (and its parents); return it.

    Raises:
        OutputError: ``out`` is empty, names an existing file, or cannot be created.
    """
    text = os.fspath(out)
    if not text.strip():
        raise OutputError("--out is empty: give the output folder, e.g. --out runs/test")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise OutputError(
            f"--out {text!r} is an existing file, not a folder: give a folder name (it is "
            "created if missing)"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(exc, path) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write into {path}: the folder is not writable; give another --out"
        )
    return path


#: Attempts at an output folder's lock when the refused attempt finds no holder to name (it
#: released the lock between the attempt and the look-up of its PID).
LOCK_ATTEMPTS = 3


class OutputLock:
    """An exclusive lock on an output folder, held while a run or a sweep writes into it.

    It is an ``fcntl.flock`` on the folder itself: the kernel releases it when the last
    process holding it ends, however it ends, so a killed run leaves no stale lock (the worker
    processes it forked while holding it share it until they end, as they may still be
    writing into the folder), and no lock file is left in the folder. The holder's PID is
    read from ``/proc/locks`` for the message.

    Args:
        folder: the output folder (must exist).

    Raises:
        OutputInUse: another process holds the lock (its PID is in the message).
        OutputError: the folder cannot be opened.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self._fd: int | None = None

    def acquire(self) -> OutputLock:
        """Take the lock (non-blocking); see the class for the errors.

        A refused attempt whose holder is not found in ``/proc/locks`` is tried again (up
        to `LOCK_ATTEMPTS` attempts in all): the holder most likely released the lock in
        between, and the folder is free."""
        try:
            fd = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            raise output_error(exc, self.folder) from None
        try:
            for attempt in range(1, LOCK_ATTEMPTS + 1):
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except OSError as exc:
                    if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                        raise output_error(exc, self.folder) from None
                    pid = _lock_holder(fd)
                    if pid is not None or attempt == LOCK_ATTEMPTS:
                        raise OutputInUse(self.folder, pid) from None
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def release(self) -> None:
        """Release the lock (idempotent)."""
        if self._fd is not None:
            with suppress(OSError):
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _lock_holder(fd: int) -> int | None:
    """PID of the process holding a FLOCK on the file of ``fd`` (Linux ``/proc/locks``)."""
    st = os.fstat(fd)
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    try:
        with open("/proc/locks") as f:
            for line in f:
                parts = line.split()
                if "->" in parts:  # a waiter, not the holder
                    continue
                if len(parts) >= 6 and parts[1] == "FLOCK" and parts[5] == key:
                    pid = int(parts[4])
                    return pid if pid > 0 else None  # 0: the process has ended, or is not visible
    except (OSError, ValueError):
        pass
    return None


# --------------------------------------------------------------------------------------------
# Signals


class SignalGuard:
    """SIGINT → `KeyboardInterrupt`, SIGTERM → [`Terminated`][ftsmc_pin.errors.Terminated], both
    held back
    inside `critical` sections and raised when the outermost one ends.

    Install it once, in the main thread (the CLI does), with ``with SignalGuard():``; the
    previous handlers come back on exit, unless ``restore`` is False (the console script,
    which exits right after: a signal arriving then is recorded, not a traceback or a kill).
    `received` is the first signal number received (None if none), from which the CLI
    derives the exit status 128 + signal.
    """

    active: SignalGuard | None = None

    def __init__(self, restore: bool = True) -> None:
        self.restore = restore
        self.received: int | None = None
        self._depth = 0
        self._pending: int | None = None
        self._previous: dict[int, object] = {}
        self._silent = False

    def __enter__(self) -> SignalGuard:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        SignalGuard.active = self
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.restore:  # the process is exiting: a late signal is only recorded
            self.silence()
            return
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous.clear()
        if SignalGuard.active is self:
            SignalGuard.active = None

    @property
    def exit_status(self) -> int:
        """128 + the signal received (130 for SIGINT, 143 for SIGTERM), 130 if none."""
        return 128 + (self.received if self.received is not None else signal.SIGINT)

    def silence(self) -> None:
        """From now on only record signals (while the process reports and exits)."""
        self._silent = True

    @classmethod
    def silence_active(cls) -> None:
        """`silence` the installed guard, if any: an interrupted command calls it before it
        writes its partial outputs, which a second signal must not cut."""
        if cls.active is not None:
            cls.active.silence()

    @classmethod
    def interrupted_status(cls) -> int:
        """The exit status of an interrupted command: the installed guard's `exit_status`
        (143 after SIGTERM, 130 after Ctrl-C), 130 without a guard."""
        return cls.active.exit_status if cls.active is not None else 128 + signal.SIGINT

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.received is None:
            self.received = signum
        if self._silent:
            return
        if self._depth > 0:
            if self._pending is None:
                self._pending = signum
            return
        raise self._exception(signum)

    @staticmethod
    def _exception(signum: int) -> KeyboardInterrupt:
        if signum == signal.SIGTERM:
            return Terminated("terminated (SIGTERM)")
        return KeyboardInterrupt()

    def stop_if_pending(self) -> None:
        """Inside a critical section, raise a signal received meanwhile now, for a loop that
        ends cleanly on it (the simulator catches it and keeps its samples as
        'interrupted'): the signal is then handled and no longer pending, as when it arrives
        outside a section. `received` still tells the exit status."""
        if self._pending is not None and not self._silent:
            signum, self._pending = self._pending, None
            raise self._exception(signum)

    def enter(self) -> None:
        self._depth += 1

    def leave(self) -> None:
        self._depth -= 1
        if self._depth == 0 and self._pending is not None:
            signum, self._pending = self._pending, None
            raise self._exception(signum)


@contextmanager
def critical() -> Iterator[None]:
    """A section that SIGINT / SIGTERM cannot cut (writing a result and its metrics): a signal
    received inside is raised when the section ends. Without an installed
    `SignalGuard` this does nothing."""
    guard = SignalGuard.active
    if guard is None:
        yield
        return
    guard.enter()
    try:
        yield
    finally:
        guard.leave()


def stoppable(callback: Callable[[int, int], None] | None) -> Callable[[int, int], None]:
    """A simulator progress callback that also ends the run on a signal held back by the
    enclosing `critical` section (see `SignalGuard.stop_if_pending`)."""

    def progress(k: int, n: int) -> None:
        guard = SignalGuard.active
        if guard is not None:
            guard.stop_if_pending()
        if callback is not None:
            callback(k, n)

    return progress


def exit_status_of(exc: BaseException) -> int:
    """Exit status for an interruption: 143 for [`Terminated`][ftsmc_pin.errors.Terminated], else
    130."""
    return 128 + (signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)


# --------------------------------------------------------------------------------------------
# Memory


def parse_bytes(text: str) -> int:
    """``"512M"``, ``"2G"``, ``"1e9"`` → bytes (K/M/G/T are powers of 1024)."""
    match = re.fullmatch(r"\s*([0-9.eE+]+)\s*([KMGT]?)i?B?\s*", text, re.I)
    if not match:
        raise FtsmcError(f"{MEMORY_ENV_VAR} = {text!r} is not a size: write bytes or e.g. 512M, 2G")
    scale = 1024 ** " KMGT".index(match.group(2).upper() or " ")
    try:
        return int(float(match.group(1)) * scale)
    except ValueError:
        raise FtsmcError(f"{MEMORY_ENV_VAR} = {text!r} is not a size: e.g. 512M, 2G") from None


def memory_budget() -> int:
    """Bytes a run may plan to allocate: the available memory (``MemAvailable``), capped by
    the address-space limit and by ``$FTSMC_PIN_MEMORY_BUDGET`` when set."""
    candidates: list[int] = []
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    candidates.append(int(line.split()[1]) * 1024)
                    break
    except OSError:
        pass
    if not candidates:
        with suppress(ValueError, OSError, AttributeError):
            candidates.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    with suppress(ImportError, ValueError, OSError):
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            candidates.append(int(soft))
    env = os.environ.get(MEMORY_ENV_VAR)
    if env:
        candidates.append(parse_bytes(env))
    return min(candidates) if candidates else 1 << 62


def format_bytes(n: float) -> str:
    """``n`` bytes as ``"1.5 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def strict(obj: object) -> object:
    """A copy of ``obj`` (dicts, lists, tuples, NumPy scalars and arrays) that strict JSON
    accepts: every non-finite float (NaN, ±inf) becomes ``None``."""
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


def strict_json(obj: object, **kwargs) -> str:
    """``json.dumps`` of `strict` (``obj``) that refuses NaN (``allow_nan=False``): the
    text is standard JSON, readable by any parser. ``kwargs`` go to ``json.dumps``."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)
