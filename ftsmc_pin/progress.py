"""Progress reports for the command line: bars that tell time, and a line per output written.

Built on ``tqdm``. A `Reporter` is enabled only when its stream is a terminal and it
is not told to be quiet (``--quiet``), so logs, pipes, notebooks and tests see nothing of it:

- `Reporter.run_bar` — one bar per simulated controller, fed by the ``(k, n)`` progress
  callback of [`ftsmc_pin.simulate.simulate`][ftsmc_pin.simulate.simulate]: percentage, elapsed
  time, ETA and the rate
  in control steps per second;
- `Reporter.sweep_bar` — runs done out of the total with elapsed time, ETA, rate and the
  failures so far (diverged runs, runs that did not settle);
- `Reporter.writing` — a context manager that prints ``writing <what> ... <s> s`` around
  an output being written (figures and ``animation.html`` take seconds);
- `Reporter.compiling` — a line ``numba: compiling ... 4.5 s`` whose elapsed time counts
  up while numba compiles (nothing else moves meanwhile), ended by ``compiled in 6.2 s``.
"""

from __future__ import annotations

import math
import shutil
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TextIO

from tqdm import tqdm

#: Bar layout of a simulated run: ``ftsmc  42%|####   | [elapsed 00:01, ETA 00:02, 9.1kstep/s]``.
RUN_FORMAT = (
    "  {desc:<18}{percentage:3.0f}%|{bar:24}| [elapsed {elapsed}, ETA {remaining}, {rate_fmt}]"
)

#: Bar layout of a sweep: runs done / total, elapsed, ETA, rate, then the failures so far.
SWEEP_FORMAT = (
    "  {desc} {n_fmt}/{total_fmt} runs |{bar:24}| [elapsed {elapsed}, ETA {remaining}, "
    "{rate_fmt}]{postfix}"
)


def _size() -> tuple[int, int]:
    """Terminal (columns, rows) [characters]; (100, 24) where the terminal reports 0 (a fresh
    pseudo-terminal does, and tqdm then hides every bar as below the screen)."""
    size = shutil.get_terminal_size((100, 24))
    return size.columns or 100, size.lines or 24


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a file
        return False


class RunBar:
    """A ``(k, n)`` progress callback that draws one tqdm bar [control steps].

    Args:
        label: the controller's name.
        stream: where the bar is drawn.
        enabled: draw it (a disabled bar only counts).
    """

    def __init__(
        self,
        label: str,
        stream: TextIO,
        enabled: bool,
        before_first: Callable[[], None] | None = None,
    ) -> None:
        self.label = label
        self._stream = stream
        self._enabled = enabled
        self._bar: tqdm | None = None
        self._finished = False  # a call after the last step must not draw a second bar
        self._before_first = before_first  # called once, at the first step (compiled by then)

    def __call__(self, k: int, n: int) -> None:
        if self._before_first is not None:
            first, self._before_first = self._before_first, None
            first()
        if not self._enabled or self._finished:
            return
        if self._bar is None:
            self._bar = tqdm(
                total=max(int(n), 1),
                desc=self.label,
                unit="step",
                unit_scale=True,
                file=self._stream,
                bar_format=RUN_FORMAT,
                ncols=_size()[0],
                nrows=_size()[1],
                leave=True,
            )
        self._bar.update(max(0, min(int(k), self._bar.total) - self._bar.n))
        if k >= n:
            self._finished = True
            self.close()

    def close(self) -> None:
        """End the bar (a run that stopped early leaves it where it stopped)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class SweepBar:
    """Counts the runs of a sweep as they finish and draws runs done / total with an ETA.

    Call it with each finished `SweepRecord` (anything with
    ``status`` and ``settling_time_s``); it counts as failures the runs that did not complete
    (``diverged``) and the completed ones that never settled (``settling_time_s`` NaN).

    Args:
        total: number of runs of the sweep.
        stream: where the bar is drawn.
        enabled: draw it (a disabled bar still counts).
    """

    def __init__(self, total: int, stream: TextIO, enabled: bool) -> None:
        self.total = int(total)
        self.done = 0
        self.diverged = 0
        self.unsettled = 0
        self._bar = (
            tqdm(
                total=self.total,
                desc="sweep",
                unit="run",
                mininterval=0.0,  # every finished run redraws: runs take far longer than a line
                miniters=1,
                file=stream,
                bar_format=SWEEP_FORMAT,
                ncols=_size()[0],
                nrows=_size()[1],
                leave=True,
            )
            if enabled
            else None
        )
        if self._bar is not None:
            self._bar.set_postfix_str(self._failures(), refresh=True)

    def _failures(self) -> str:
        return f" diverged {self.diverged}, not settled {self.unsettled}"

    def __call__(self, record: Any) -> None:
        self.done += 1
        if record.status != "completed":
            self.diverged += 1
        elif not math.isfinite(record.settling_time_s):
            self.unsettled += 1
        if self._bar is not None:
            self._bar.set_postfix_str(self._failures(), refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        """End the bar."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class CompileTicker:
    """A line that counts the seconds while numba compiles: ``numba: compiling ... 4.5 s``,
    redrawn in place every `INTERVAL` seconds by a thread that only writes it, then
    ``numba: compiled in 6.2 s`` when `stop` is called (at the first simulated step).

    Disabled (not a terminal, ``--quiet``) it writes nothing: the command line's own notice
    before the run and its compile time after it are the plain lines of a log.

    Args:
        stream: where the line is drawn.
        enabled: draw it.
    """

    #: Seconds between two redraws of the elapsed time.
    INTERVAL = 0.25

    def __init__(self, stream: TextIO, enabled: bool) -> None:
        self._stream = stream
        self._enabled = enabled
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._start = time.perf_counter()
        self._lock = threading.Lock()

    @property
    def elapsed(self) -> float:
        """Seconds since `start`."""
        return time.perf_counter() - self._start

    def _draw(self, text: str, end: str = "") -> None:
        with self._lock:
            self._stream.write(f"\r  numba: {text}\x1b[K{end}")
            self._stream.flush()

    def _tick(self) -> None:
        while not self._stop.wait(self.INTERVAL):
            self._draw(f"compiling ... {self.elapsed:.1f} s")

    def start(self) -> CompileTicker:
        """Start counting (and drawing, when enabled)."""
        self._start = time.perf_counter()
        if self._enabled and self._thread is None:
            self._draw("compiling ... 0.0 s")
            self._thread = threading.Thread(target=self._tick, name="compile-ticker", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the line, ending it with the time it took (once; later calls do nothing)."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join()
        self._thread = None
        self._draw(f"compiled in {self.elapsed:.1f} s", end="\n")


class Reporter:
    """Where progress goes, and whether it is shown at all.

    Args:
        quiet: show nothing (``--quiet``).
        stream: where to write (default stderr).
        enabled: force on or off; default: on when ``stream`` is a terminal and not quiet.
    """

    def __init__(
        self, quiet: bool = False, stream: TextIO | None = None, enabled: bool | None = None
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = (not quiet and _is_terminal(self.stream)) if enabled is None else enabled

    def run_bar(self, label: str, before_first: Callable[[], None] | None = None) -> RunBar:
        """A progress callback ``(k, n)`` for one simulated run, labelled ``label``;
        ``before_first`` is called once, before its first step is drawn."""
        return RunBar(label, self.stream, self.enabled, before_first)

    def compiling(self) -> CompileTicker:
        """A [`CompileTicker`][ftsmc_pin.progress.CompileTicker], not started."""
        return CompileTicker(self.stream, self.enabled)

    def sweep_bar(self, total: int) -> SweepBar:
        """A callback counting the ``total`` runs of a sweep as they finish."""
        return SweepBar(total, self.stream, self.enabled)

    @contextmanager
    def writing(self, what: str) -> Iterator[None]:
        """Print ``writing <what> ...`` before the block and its duration [s] after it."""
        if not self.enabled:
            yield
            return
        self.stream.write(f"  writing {what} ...")
        self.stream.flush()
        start = time.perf_counter()
        try:
            yield
        finally:
            self.stream.write(f" {time.perf_counter() - start:.1f} s\n")
            self.stream.flush()
