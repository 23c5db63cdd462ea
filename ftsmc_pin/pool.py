"""Many runs on one `concurrent.futures.Executor`: what the sweep, the campaign and the
tuner share.

* `local_pool`: this machine's process pool, whose workers leave Ctrl-C and SIGTERM to the
  driver (`worker_init`);
* `drain`: submit tasks with a bounded number in flight and keep each result as it arrives,
  so memory stays flat in the number of tasks, on a local pool or a Dask cluster's executor
  alike;
* `stop_pool`: stop a local pool now, without waiting for the runs in flight (an interrupted
  command runs them again when it resumes).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from typing import Any

from ._jit import WORKER_ENV


def worker_init() -> None:
    """Initializer of a local pool's workers: Ctrl-C (sent to the whole process group) is
    handled by the driver, which stops the workers itself (SIGTERM ends a worker at once,
    whatever handler it inherited from the driver); a worker prints no traceback. The pool
    already runs one process per core, so a worker compiles on its own, without a compile
    worker (`ftsmc_pin._jit.warm_up`)."""
    os.environ[WORKER_ENV] = "0"
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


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
    the shutdown is done)."""
    pool.shutdown(wait=False, cancel_futures=True)
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5.0)
