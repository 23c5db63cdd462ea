"""Figure worker processes forked ahead of the figures, before a run reads its scenario.

Matplotlib is not thread-safe, so figures are written by forked worker processes: one per
core that the machine's load leaves free ([`spare_cores`][ftsmc_pin.pool.spare_cores];
``FTSMC_PIN_PLOT_WORKERS`` to choose, 0 or 1 for none). ``ftsmc-pin run`` forks them before
it reads the scenario and builds its models: they import matplotlib and warm up (fonts,
mathtext) on a spare core meanwhile, so that the run's own process need not import it (it
does for a task-space run's path figure, drawn there, and when there are no workers).
[`FigurePool.plan`][ftsmc_pin.figure_workers.FigurePool.plan] pickles the figures' arguments
once into the figures' folder and each worker writes a share of the PNGs, one at a time, as
it becomes free; a run plans its first controller's own figures as soon as that result
exists, while the other runs simulate, and the rest once they are done. A worker ignores
SIGINT (the parent, which receives it too, stops the workers and keeps what it wrote) and
dies on SIGTERM; a figure that fails in a worker is built again in the parent, where its
error is raised. This module does not import matplotlib.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Any

from .pool import fork_pool, worker_count, worker_init

# ---------------------------------------------------------------------------------------------
# Workers started ahead: forked before the scenario is prepared, they import matplotlib meanwhile
# ---------------------------------------------------------------------------------------------

#: The jobs of each figure plan a worker has read (plan file -> jobs), so that a worker builds
#: them once however many of their figures it writes.
_PLANS: dict[str, list[Any]] = {}


def _warm_worker() -> None:  # pragma: no cover  (runs in the worker processes)
    """Ignore SIGINT, then import matplotlib and draw a small figure (fonts, mathtext), so
    that the first real figure does not pay for them; what that made stays too, frozen for
    the garbage collector like what the worker inherited (see `worker_init`)."""
    worker_init()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .plots.style import _plain_ticks

    fig = Figure(figsize=(2, 1))
    ax = fig.add_subplot()
    ax.semilogy([0.0, 1.0], [1e-3, 1.0], label=r"$|\Xi_1|$")
    ax.set_ylabel(r"$\tau$ [N·m]")
    _plain_ticks(fig)
    FigureCanvasAgg(fig).draw()
    del fig, ax
    gc.collect()
    gc.freeze()


def _plan_jobs(plan: str) -> tuple[list[Any], frozenset[str]]:
    """The jobs of a plan file (the keyword arguments of
    [`figure_jobs`][ftsmc_pin.plots.writers.figure_jobs], pickled, with the file of the
    earlier plan it follows) and the names of the files that earlier plan writes (left to
    it)."""
    if plan not in _PLANS:
        import pickle

        from .plots.writers import figure_jobs

        with open(plan, "rb") as f:
            args, after = pickle.load(f)
        done = frozenset(job.path.name for job in _plan_jobs(after)[0]) if after else frozenset()
        _PLANS[plan] = (figure_jobs(**args), done)
    return _PLANS[plan]


def _plan_count(plan: str) -> int:  # pragma: no cover  (runs in a worker)
    """The number of figures of a plan; -1 if its jobs cannot be made (the parent then makes
    them itself, and raises the error)."""
    try:
        return len(_plan_jobs(plan)[0])
    except Exception:
        return -1


def _plan_run(task: tuple[str, int]) -> tuple[int, str | None]:  # pragma: no cover  (worker)
    plan, index = task
    try:
        jobs, skip = _plan_jobs(plan)
        job = jobs[index]
        return index, str(job.path if job.path.name in skip else job.run())
    except Exception:  # raised again in the parent, where the job is run once more
        return index, None


class FigurePool:
    """Worker processes forked early (before a run's simulation), which import matplotlib
    and warm up while the simulation runs on another core; later,
    [`plan`][ftsmc_pin.figure_workers.FigurePool.plan] has them write a run's figures.
    Without spare cores (see [`worker_count`][ftsmc_pin.pool.worker_count]) there
    are no workers and the figures are written in the calling process. Close it (or use it
    as a context manager).

    Args:
        expected_jobs: about how many figures will be asked for (caps the workers).
    """

    def __init__(self, expected_jobs: int = 8) -> None:
        count = worker_count(expected_jobs)
        self._pool: Any = None
        self._plans = 0
        if count >= 2:
            self._pool = fork_pool(count, _warm_worker)

    @property
    def workers(self) -> bool:
        """Whether there are worker processes."""
        return self._pool is not None

    def plan(
        self, folder: Path, *, after: PlannedFigures | None = None, **figure_args: Any
    ) -> PlannedFigures:
        """Start writing the figures [`figure_jobs`][ftsmc_pin.plots.writers.figure_jobs]
        makes of ``figure_args`` (its keyword arguments; ``out`` is set to ``folder``). The
        arguments are pickled once into ``folder`` for the workers.

        ``after``: an earlier plan of the same folder (its figures of the first result,
        written while the next runs simulated) whose files are the same as this plan's of
        the same names: this plan leaves those to it, and its `wait` waits for them too."""
        self._plans += 1
        args = {**figure_args, "out": Path(folder)}
        return PlannedFigures(self, Path(folder), args, after, self._plans)

    def close(self) -> None:
        """Stop the workers."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PlannedFigures:
    """The figures of one plan being written (see
    [`FigurePool.plan`][ftsmc_pin.figure_workers.FigurePool.plan]);
    [`wait`][ftsmc_pin.figure_workers.PlannedFigures.wait] for them."""

    #: Name of the pickled plan in the figures' folder (``{}``: the plan's number).
    PLAN_FILE = ".figure-plan-{}.pickle"

    def __init__(
        self,
        pool: FigurePool,
        folder: Path,
        figure_args: dict[str, Any],
        after: PlannedFigures | None = None,
        number: int = 1,
    ) -> None:
        self._args = figure_args
        self._after = after if after is not None and after.dispatched else None
        # The workers count the plan's figures (they import matplotlib; this process does
        # not), and the figures are queued from the pool's result thread as soon as that count
        # arrives: this process goes on meanwhile (the next run, the animation).
        self._counted: Any = None
        self._pending: Any = None
        self._written: list[Path] | None = None
        self._workers: Any = pool._pool
        self._plan: str | None = None
        if pool.workers:
            import pickle

            plan = folder / self.PLAN_FILE.format(number)
            earlier = self._after._plan if self._after is not None else None
            try:
                data = pickle.dumps((figure_args, earlier), protocol=pickle.HIGHEST_PROTOCOL)
            except (pickle.PicklingError, TypeError, AttributeError):
                return  # something the workers cannot receive: written here, by wait()
            plan.write_bytes(data)
            self._plan = str(plan)
            self._counted = self._workers.apply_async(
                _plan_count, (self._plan,), callback=self._queue_figures
            )

    def _queue_figures(self, count: int) -> None:
        """Queue the plan's ``count`` figures (called in the pool's result thread, before the
        count's result is set; -1: the workers cannot make them, and `wait` writes them)."""
        if count < 0:
            return
        tasks = [(self._plan, i) for i in range(count)]
        try:
            self._pending = self._workers.map_async(_plan_run, tasks, chunksize=1)
        except ValueError:  # the pool was closed meanwhile: written here, by wait()
            self._pending = None

    @property
    def dispatched(self) -> bool:
        """Whether this plan was handed to the workers (else `wait` writes it here)."""
        return self._counted is not None

    def wait(self) -> list[Path]:
        """The paths written, in the plan's order (a figure the workers could not write is
        written here, where its error is raised)."""
        if self._written is None:
            self._written = self._wait()
        return list(self._written)

    def _wait(self) -> list[Path]:
        if self._after is not None:
            self._after.wait()
        if self._counted is not None:
            self._counted.wait()  # its callback has queued the figures (or found none)
        if self._pending is None:
            from .plots.writers import figure_jobs

            return [job.run() for job in figure_jobs(**self._args)]
        done = dict(self._pending.get())
        missing = [i for i, path in done.items() if path is None]
        if missing:
            from .plots.writers import figure_jobs

            jobs = figure_jobs(**self._args)
            for i in missing:
                done[i] = str(jobs[i].run())
        return [Path(done[i]) for i in sorted(done)]
