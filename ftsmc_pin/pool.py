"""Many runs on one `concurrent.futures.Executor`: what the sweep, the campaign and the
tuner share.

* `local_pool`: this machine's process pool, whose workers leave Ctrl-C and SIGTERM to the
  driver (`worker_init`);
* `drain`: submit tasks with a bounded number in flight and keep each result as it arrives,
  so memory stays flat in the number of tasks, on a local pool or a Dask cluster's executor
  alike;
* `stop_pool`: stop a local pool now, without waiting for the runs in flight (an interrupted
  command runs them again when it resumes);
* `run_tasks`: all of a command's tasks, in this process, on a local pool it starts (and
  stops on an interrupt or an error) or on the executor given; the tasks may be made as the
  results arrive (the tuner asks its next trial once one is told);
* `spare_cores`, `worker_count`: how many processes may write a run's figures beside it, from
  the machine's load;
* `add_executor_arguments`, `dask_executor`: a command's choice between local processes
  (``--workers W``) and a Dask cluster (``--scheduler tcp://host:port``), and the executor of
  that cluster.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ._warm import WORKER_ENV
from .errors import UsageError

#: How long connecting to a Dask scheduler may take [s].
CONNECT_TIMEOUT_S = 30.0

#: Tasks kept in flight per worker by default (the next one is ready when one ends).
TASKS_PER_WORKER = 2

#: Environment variable: the number of worker processes that write figures (0 or 1: none).
WORKERS_ENV = "FTSMC_PIN_PLOT_WORKERS"


#: The kernel's load figures: the 1-minute load average, and the tasks running right now.
LOADAVG_FILE = "/proc/loadavg"


def _running_elsewhere() -> float:
    """How many cores the machine's other work occupies: the smaller of the 1-minute load
    average and the tasks running at this instant (``/proc/loadavg``), this process's own
    core left out. The average alone lags by a minute: right after a run (of this package's
    own figure workers, say) it still counts that run's processes, which have ended."""
    try:
        average = os.getloadavg()[0]
    except OSError:  # no load average on this system
        return 0.0
    try:
        with open(LOADAVG_FILE, encoding="ascii") as f:
            running = float(f.read().split()[3].split("/")[0])  # includes this process
    except (OSError, ValueError, IndexError):
        running = average
    return max(0.0, min(average, running) - 1.0)


def spare_cores() -> int:
    """Cores this process may use that the machine's other work leaves free: the cores, less
    the other work's (`_running_elsewhere`), at least 1."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    return max(1, min(cores, int(round(cores - _running_elsewhere()))))


def worker_count(n_jobs: int) -> int:
    """Worker processes for ``n_jobs`` figures: ``FTSMC_PIN_PLOT_WORKERS`` if set, else the
    spare cores ([`spare_cores`][ftsmc_pin.pool.spare_cores]); never more than the
    jobs; 0 means none (write here: with one spare core, workers would only add work)."""
    text = os.environ.get(WORKERS_ENV, "").strip()
    if text:
        try:
            wanted = int(text)
        except ValueError:
            wanted = 1
    else:
        wanted = spare_cores()
    if "fork" not in multiprocessing.get_all_start_methods():
        wanted = 1
    wanted = min(wanted, n_jobs)
    return wanted if wanted >= 2 else 0


def worker_init() -> None:
    """Initializer of a local pool's workers: Ctrl-C (sent to the whole process group) is
    handled by the driver, which stops the workers itself (SIGTERM ends a worker at once,
    whatever handler it inherited from the driver); a worker prints no traceback. The pool
    already runs one process per core, so a worker compiles on its own, without a compile
    worker (`ftsmc_pin._warm.warm_up`).

    A forked worker also freezes the objects it inherited (`gc.freeze`): they belong to the
    driver, and without it every full collection of the worker's garbage collector walks
    them all (the driver's imports: numba, Pinocchio, SciPy) and writes to each, which
    copies their memory pages. A worker that makes many small objects, as matplotlib does
    for a figure, pays for that at every full collection (docs/speed.md has the measure)."""
    gc.freeze()
    os.environ[WORKER_ENV] = "0"
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # blocked by fork_pool


#: The signals that stop a command (held back by the CLI's guard) or a pool's worker.
STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


def fork_pool(workers: int, initializer: Callable[[], None]) -> Any:
    """A ``multiprocessing`` pool of ``workers`` forked processes, each set up by
    ``initializer``, which must call `worker_init` first.

    The stop signals are blocked while the workers fork (and in the pool's threads, which
    fork the replacements of workers that end), and `worker_init` unblocks them once it has
    set their handlers: a worker never runs with the handler it inherited. Inherited, the
    CLI's guard holds SIGTERM back inside a critical section (or only records it once
    silenced), so a pool stopped right after it started (an error, Ctrl-C) sent SIGTERM to a
    worker that kept it and then waited for a task forever, and the pool's ``join`` with it.
    A signal to this process meanwhile is delivered when the pool is made."""
    context = multiprocessing.get_context("fork")
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        return context.Pool(workers, initializer=initializer)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def local_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes on this machine, set up by `worker_init`."""
    return ProcessPoolExecutor(max_workers=workers, initializer=worker_init)


def drain(
    executor: Executor,
    fn: Callable[[Any], Any],
    tasks: Iterator[Any],
    window: int,
    keep: Callable[[Any], None],
) -> None:
    """Run ``fn`` on each of ``tasks`` through ``executor``, at most ``window`` in flight,
    and ``keep`` each result as it arrives (out of order). On any exception, Ctrl-C included,
    the tasks not started are cancelled (an external executor, such as Dask's, drops what it
    queued)."""
    pending: set[Future] = set()
    exhausted = False
    try:
        while True:
            while not exhausted and len(pending) < window:
                task = next(tasks, None)
                if task is None:
                    exhausted = True
                    break
                pending.add(executor.submit(fn, task))
            if not pending:
                return
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                keep(future.result())
    except BaseException:
        for future in pending:
            future.cancel()
        raise


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and stop the workers now. The standard library offers no public
    way to end a pool's running workers, so this reads the pool's process table (absent: only
    the shutdown is done), before the shutdown, which empties it."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5.0)


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Callable[[], Iterator[Any]],
    keep: Callable[[Any], None],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    count: int | None = None,
    per_worker: int = TASKS_PER_WORKER,
    before_pool: Callable[[int], None] | None = None,
    restarts: int = 0,
    fn_here: Callable[[Any], Any] | None = None,
) -> None:
    """Run ``fn`` on every task of ``tasks()`` and ``keep`` each result as it arrives.

    Where: on ``executor`` when one is given; else on a local pool of ``workers`` processes
    (`local_pool`; default: the CPUs, never more than ``count`` when the number of tasks is
    known), or in this process, in order, when that comes to one worker. At most
    ``per_worker`` tasks per worker are in flight (`drain`).

    The tasks are taken from the iterator only as they are submitted: at first as many as
    the window of tasks in flight holds, then one as each result has been kept, so a lazy
    iterator may make its next task from what ``keep`` received (the tuner's ask and tell).

    The local pool is this function's: it is shut down once every task has run, and stopped
    at once (`stop_pool`) on any exception, Ctrl-C included, which is then raised again; what
    ``keep`` received before stays with the caller. An exception raised by ``keep`` or by the
    iterator (a caller's stop request, say) stops the run the same way. On the executor
    given, the tasks not started are cancelled and the executor is left to its owner.

    Args:
        fn: the task function (module level, so that it pickles).
        tasks: makes the iterator of the tasks still to run; called once, and again after
            each restart (it must then skip what ``keep`` received).
        keep: receives each result.
        executor: where to run (e.g. Dask's ``Client.get_executor()``); None: see above.
        workers: processes of the local pool; with an executor, the workers it has (for
            the window of tasks in flight; default: the CPUs).
        count: the number of tasks, when known.
        per_worker: tasks in flight per worker.
        before_pool: called with the number of workers before a local pool starts (e.g. to
            refuse a pool the memory cannot hold).
        restarts: times a local pool whose worker died (`BrokenProcessPool`) is started
            again to run the tasks it lost, before the error is raised (a task that kills
            its worker every time must not loop forever).
        fn_here: the task function when the tasks run in this process (default: ``fn``);
            it need not pickle, e.g. ``fn`` asking the caller's stop flag between the steps
            of a task.
    """
    if executor is None:
        workers = workers or os.cpu_count() or 1
        if count is not None:
            workers = max(1, min(workers, count))
        if workers == 1:
            run = fn if fn_here is None else fn_here
            for task in tasks():
                keep(run(task))
            return
        if before_pool is not None:
            before_pool(workers)
    window = per_worker * (workers or os.cpu_count() or 1)
    if executor is not None:
        drain(executor, fn, tasks(), window, keep)
        return
    pool = local_pool(workers)
    try:
        restarted = 0
        while True:
            try:
                drain(pool, fn, tasks(), window, keep)
                break
            except BrokenProcessPool:
                # a worker died (killed, out of memory): the tasks it held run again on a
                # new pool; the finished ones are kept
                if restarted >= restarts:
                    raise
                restarted += 1
                stop_pool(pool)
                pool = local_pool(workers)
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def add_executor_arguments(parser: Any) -> None:
    """Add ``--workers W`` and ``--scheduler ADDRESS``, one or the other, to an argparse
    (sub)parser."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local processes (default: CPUs)")
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler (tcp://host:port); needs "
        "ftsmc_pin[campaign]",
    )


def dask_executor(address: str) -> tuple[Any, Any]:
    """(client, executor) of the Dask scheduler at ``address``. A scheduler runs whatever code
    a client sends it: the address is the user's explicit choice, never a default.

    Raises:
        UsageError: Dask is not installed, or the scheduler cannot be reached.
    """
    try:
        from distributed import Client
    except ImportError:
        raise UsageError(
            "--scheduler runs on a Dask cluster, which needs dask[distributed]: install it "
            "with pip install 'ftsmc_pin[campaign]' (or use --workers N, local processes)"
        ) from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(
            f"--scheduler {address}: cannot reach a Dask scheduler there ({exc}); start one "
            "with dask scheduler and give its tcp://host:port"
        ) from None
    return client, client.get_executor()
