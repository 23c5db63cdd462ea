"""Writing many figures at once: each figure is built and written in a worker process.

Matplotlib is not thread-safe, so the figures of a run are shared among forked worker
processes (one per core that the machine's load leaves free; ``FTSMC_PIN_PLOT_WORKERS`` to
choose; 0 or 1 writes them here, one after the other). A forked worker inherits the results
it plots, so nothing large is copied between processes; each worker returns the path of the
PNG it wrote. Where ``fork`` is not available, or no core is spare, the figures are written
in this process.

A worker ignores SIGINT (the parent, which receives it too, stops the workers and keeps what
it wrote) and dies on SIGTERM. A figure that fails in a worker is built again in this process,
so that its error is raised here, as it would be without workers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ..pool import fork_pool, worker_count, worker_init


@dataclass(frozen=True)
class FigureJob:
    """One PNG to write: ``build()`` makes the figure, ``write(fig, path)`` writes it."""

    build: Callable[[], Figure]
    path: Path
    write: Callable[[Figure, Path], Path]

    def run(self) -> Path:
        """Build the figure and write it; returns the path written."""
        return self.write(self.build(), self.path)


#: The jobs of the batch being written: set before the workers fork, read by them.
_JOBS: list[FigureJob] = []


def _worker_run(index: int) -> tuple[int, str | None]:  # pragma: no cover  (in a worker)
    try:
        return index, str(_JOBS[index].run())
    except Exception:  # raised again in the parent, where the job is run once more
        return index, None


class FigureBatch:
    """Figures being written by worker processes: start with the jobs, then `wait`.

    The calling process is free meanwhile (it writes the animation). Used as a context
    manager, the workers are stopped on leaving, whatever happened.
    """

    def __init__(self, jobs: Sequence[FigureJob], workers: int | None = None) -> None:
        self.jobs = list(jobs)
        count = worker_count(len(self.jobs)) if workers is None else workers
        self._pool: Any = None
        self._pending: Any = None
        if count >= 2:
            _JOBS[:] = self.jobs
            self._pool = fork_pool(count, worker_init)
            self._pending = self._pool.map_async(_worker_run, range(len(self.jobs)), chunksize=1)

    def wait(self) -> list[Path]:
        """The paths written, in the jobs' order (figures the workers could not write are
        written here; an error is raised here)."""
        if self._pool is None:
            return [job.run() for job in self.jobs]
        try:
            done = dict(self._pending.get())
        finally:
            self.close()
        return [
            Path(done[i]) if done.get(i) is not None else job.run()
            for i, job in enumerate(self.jobs)
        ]

    def close(self) -> None:
        """Stop the workers (a batch that was not waited for is abandoned)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None
        _JOBS.clear()

    def __enter__(self) -> FigureBatch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
