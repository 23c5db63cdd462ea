"""ftsmc_pin.pool.run_tasks: the one start, feed, drain and stop of the campaign's, the sweep's
and the tuner's runs. What the tuner leans on: tasks made as results arrive (ask and tell), the
tasks not started cancelled on a stop, an error in a worker raised as it is, and a task
function of its own in this process."""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from _held_executor import HeldExecutor

from ftsmc_pin.pool import TASKS_PER_WORKER, run_tasks

#: The task a worker refuses (`_square_or_fail`).
BAD_TASK = 3

#: How long the slow task of `_quick_or_slow` sleeps [s]: far longer than stopping a pool.
SLOW_TASK_S = 30.0


def _ended(before: set, timeout: float = SLOW_TASK_S / 4) -> bool:
    """Whether every child process started since ``before`` has ended within ``timeout`` [s]
    (exited: a zombie not yet reaped counts as ended). The pool's own thread reaps the workers
    it shut down at the same time as `stop_pool` waits for them, so Python's view of a child
    (``active_children``) can still say alive for a moment after it has ended; the kernel's
    process table says what runs."""
    pids = {p.pid for p in multiprocessing.active_children()} - {p.pid for p in before}
    deadline = time.monotonic() + timeout
    while True:
        running = {pid for pid in pids if _running(pid)}
        if not running or time.monotonic() > deadline:
            return not running
        time.sleep(0.02)


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and has not exited (``/proc/PID/stat``'s state)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _square(x: int) -> int:
    return x * x


def _square_or_fail(x: int) -> int:
    if x == BAD_TASK:
        raise ValueError(f"task {x} refused in process {os.getpid()}")
    return x * x


def _quick_or_slow(x: int) -> int:
    if x > 0:
        time.sleep(SLOW_TASK_S)
    return x


def test_an_interrupt_stops_a_local_pool_without_waiting_for_its_running_tasks():
    """Ctrl-C raised as the first result arrives, while the other worker runs a task of
    SLOW_TASK_S: run_tasks raises it within half that time (it ends the running workers,
    `stop_pool`) and no worker is left."""
    before = set(multiprocessing.active_children())

    def keep(result):
        raise KeyboardInterrupt

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_tasks(_quick_or_slow, lambda: iter(range(4)), keep, workers=2, per_worker=1)
    assert time.monotonic() - start < SLOW_TASK_S / 2
    assert _ended(before)


def test_a_stop_raised_by_keep_cancels_the_tasks_not_started():
    """``keep`` raising (the tuner's stop, as a result arrives) ends run_tasks with that
    exception; on an executor given, every task submitted but not started is cancelled (none
    runs afterwards) and the iterator is read no further than the window."""
    workers = 2
    window = TASKS_PER_WORKER * workers
    pulled = []

    def tasks():
        k = 0
        while True:  # endless: only the window may be taken
            pulled.append(k)
            yield k
            k += 1

    def keep(result):
        raise KeyboardInterrupt

    executor = HeldExecutor(run_now=1)
    with pytest.raises(KeyboardInterrupt):
        run_tasks(_square, tasks, keep, executor=executor, workers=workers)
    assert pulled == list(range(window))
    assert len(executor.held) == executor.cancelled() == window - 1
    assert executor.release() == 0


def test_tasks_are_taken_as_results_are_kept():
    """The iterator gives its k-th task (beyond the first window) only once k − window + 1
    results have been kept: a lazy iterator can make the next task from the results (the
    tuner asks its next trial when one is told). The results are those of every task."""
    workers, count = 2, 11
    window = TASKS_PER_WORKER * workers
    kept: list[int] = []
    seen_at_pull: list[int] = []

    def tasks():
        for k in range(count):
            seen_at_pull.append(len(kept))
            yield k

    with ThreadPoolExecutor(workers) as pool:
        run_tasks(_square, tasks, kept.append, executor=pool, workers=workers)
    assert sorted(kept) == [k * k for k in range(count)]
    for k, seen in enumerate(seen_at_pull):
        assert seen >= max(0, k - window + 1), (k, seen)


def test_an_error_in_a_worker_is_raised_and_the_results_before_are_kept():
    """A task raising in a local pool's worker: run_tasks raises its exception, message
    included, stops the pool (no worker is left), and what ``keep`` received stays with the
    caller: with 2 tasks in flight, task 3 is submitted once 2 results are kept."""
    before = set(multiprocessing.active_children())
    kept: list[int] = []
    with pytest.raises(ValueError, match=f"task {BAD_TASK} refused in process"):
        run_tasks(_square_or_fail, lambda: iter(range(8)), kept.append, workers=2,
                  per_worker=1)  # fmt: skip
    assert len(kept) >= 2 and set(kept) <= {k * k for k in range(8) if k != BAD_TASK}
    assert _ended(before)


def test_fn_here_runs_in_this_process_and_fn_on_a_pool():
    """With one worker and no executor the tasks run here, in order, with ``fn_here`` (a
    closure, which would not pickle); on an executor ``fn`` runs, never ``fn_here``."""
    here: list[int] = []

    def local(x: int) -> int:
        here.append(x)
        return -x

    kept: list[int] = []
    run_tasks(_square, lambda: iter(range(5)), kept.append, workers=1, fn_here=local)
    assert kept == [0, -1, -2, -3, -4] and here == [0, 1, 2, 3, 4]
    kept.clear()
    here.clear()
    with ThreadPoolExecutor(2) as pool:
        run_tasks(_square, lambda: iter(range(5)), kept.append, executor=pool, workers=2,
                  fn_here=local)  # fmt: skip
    assert sorted(kept) == [0, 1, 4, 9, 16] and here == []
