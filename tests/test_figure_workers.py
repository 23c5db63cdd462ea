"""ftsmc-pin run's figure workers: forked before the simulation, they write the figures, and
the run's own process never imports matplotlib; the files are those written without them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from ftsmc_pin.pool import WORKERS_ENV, spare_cores, worker_count

_RUN = textwrap.dedent(
    """
    import json, sys
    from ftsmc_pin.runner import run_and_write
    from ftsmc_pin.scenario import load_scenario, prepare
    prep = prepare(load_scenario("paper_example2"), duration=0.5)
    out = run_and_write(prep, sys.argv[1], html=False, progress=False)
    print(json.dumps({
        "matplotlib": any(m == "matplotlib" or m.startswith("matplotlib.") for m in sys.modules),
        "files": sorted(p.name for p in out.files),
    }))
    """
)


def _run(folder, workers: int) -> dict:
    env = {**os.environ, WORKERS_ENV: str(workers)}
    done = subprocess.run(
        [sys.executable, "-c", _RUN, str(folder)],
        env=env, capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_workers_write_the_figures_the_run_would_write_itself(tmp_path):
    """With two workers the run's process does not import matplotlib, and it writes the same
    PNG files, byte for byte, as a run without workers (which imports it)."""
    with_workers = _run(tmp_path / "workers", 2)
    alone = _run(tmp_path / "alone", 0)
    assert with_workers["matplotlib"] is False and alone["matplotlib"] is True
    assert with_workers["files"] == alone["files"]
    pngs = [name for name in alone["files"] if name.endswith(".png")]
    assert len(pngs) >= 8
    for name in pngs:
        mine, theirs = tmp_path / "workers" / name, tmp_path / "alone" / name
        assert mine.read_bytes() == theirs.read_bytes(), name
    assert not list((tmp_path / "workers").glob(".*"))  # no staging folder or plan left


def test_worker_count_follows_the_environment_and_the_jobs(monkeypatch):
    """FTSMC_PIN_PLOT_WORKERS decides when set (0 or 1: none, as one worker would only add a
    process); never more workers than figures; unset, the spare cores decide."""
    monkeypatch.setenv(WORKERS_ENV, "3")
    assert worker_count(9) == 3 and worker_count(2) == 2
    monkeypatch.setenv(WORKERS_ENV, "1")
    assert worker_count(9) == 0
    monkeypatch.setenv(WORKERS_ENV, "0")
    assert worker_count(9) == 0
    monkeypatch.delenv(WORKERS_ENV)
    spare = spare_cores()
    assert 1 <= spare <= len(os.sched_getaffinity(0))
    assert worker_count(9) == (min(spare, 9) if spare >= 2 else 0)


def test_workers_started_before_the_scenario_is_prepared_write_the_figures(tmp_path, monkeypatch):
    """start_figure_workers forks the workers before prepare; run_and_write then has them
    write the figures (the same PNG files, byte for byte, as without workers) and leaves
    them open for the caller to close."""
    from ftsmc_pin.runner import run_and_write, start_figure_workers
    from ftsmc_pin.scenario import load_scenario, prepare

    monkeypatch.setenv(WORKERS_ENV, "2")
    with start_figure_workers() as workers:
        assert workers.workers
        prep = prepare(load_scenario("paper_example2"), duration=0.2)
        early = run_and_write(prep, tmp_path / "early", html=False, progress=False,
                              figure_workers=workers)  # fmt: skip
        assert workers.workers  # still open: the caller's
    monkeypatch.setenv(WORKERS_ENV, "0")
    alone = run_and_write(prep, tmp_path / "alone", html=False, progress=False)
    names = sorted(p.name for p in early.files)
    assert names == sorted(p.name for p in alone.files)
    pngs = [n for n in names if n.endswith(".png")]
    assert len(pngs) >= 8
    for name in pngs:
        assert (tmp_path / "early" / name).read_bytes() == (tmp_path / "alone" / name).read_bytes()


def test_the_first_result_s_own_figures_are_planned_while_the_others_run(tmp_path, monkeypatch):
    """With workers, run_and_write plans the first controller's own figures (disturbance,
    torque) as soon as its result exists, then every figure once all runs are done, leaving
    those to the first plan; the folder gets each figure once (the files themselves are those
    of a run without workers: test above)."""
    from ftsmc_pin.figure_workers import FigurePool
    from ftsmc_pin.runner import run_and_write
    from ftsmc_pin.scenario import load_scenario, prepare

    plans = []
    original = FigurePool.plan

    def recording_plan(self, folder, **kwargs):
        planned = original(self, folder, **kwargs)
        plans.append((kwargs, planned))
        return planned

    monkeypatch.setattr(FigurePool, "plan", recording_plan)
    monkeypatch.setenv(WORKERS_ENV, "2")
    prep = prepare(load_scenario("paper_example2"), duration=0.2)
    out = run_and_write(prep, tmp_path / "run", html=False, progress=False)
    (early, first), (full, _) = plans
    assert early["parts"] == "own" and [r.controller for r in early["results"]] == ["ftsmc"]
    assert full.get("parts", "all") == "all" and full["after"] is first and first.dispatched
    assert [r.controller for r in full["results"]] == ["ftsmc", "boukattaya"]
    names = [p.name for p in out.files if p.suffix == ".png"]
    assert len(names) == len(set(names)) >= 8
    assert {"disturbance_ftsmc.png", "torque_ftsmc.png", "torque_boukattaya.png"} <= set(names)


def _signal_state() -> tuple[bool, bool]:
    """In a worker: whether SIGTERM is blocked, whether its handler is the default one."""
    import signal

    blocked = signal.SIGTERM in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    return blocked, signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_a_forked_worker_never_keeps_the_guard_it_inherited():
    """A figure worker is forked inside the CLI's guard and a critical section (where the
    guard holds SIGTERM back): it runs with SIGTERM unblocked and at its default action, so
    stopping the pool ends it. And a pool stopped right after it started, ten times over,
    ends each time (it used to hang when SIGTERM reached a worker before its initializer)."""
    import subprocess
    import sys

    from ftsmc_pin.outputs import SignalGuard, critical
    from ftsmc_pin.pool import fork_pool, worker_init

    with SignalGuard(), critical():
        pool = fork_pool(2, worker_init)
        try:
            states = [pool.apply(_signal_state) for _ in range(2)]
        finally:
            pool.terminate()
            pool.join()
    assert states == [(False, True), (False, True)]
    code = (
        "from ftsmc_pin.outputs import SignalGuard, critical\n"
        "from ftsmc_pin.pool import fork_pool, worker_init\n"
        "with SignalGuard(), critical():\n"
        "    for _ in range(10):\n"
        "        pool = fork_pool(2, worker_init)\n"
        "        pool.terminate()\n"
        "        pool.join()\n"
        "print('stopped')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "stopped", done.stderr


def _frozen_objects() -> int:
    """In a worker: how many objects its garbage collector leaves alone (`gc.freeze`)."""
    import gc

    return gc.get_freeze_count()


def test_a_forked_worker_freezes_what_it_inherited():
    """A pool worker's garbage collector never walks the objects it inherited from the driver
    (they are many: numba, Pinocchio, SciPy); a figure worker freezes matplotlib's too, once
    warmed up."""
    import gc

    from ftsmc_pin.figure_workers import FigurePool
    from ftsmc_pin.pool import fork_pool, worker_init

    alive = len(gc.get_objects())
    pool = fork_pool(2, worker_init)
    try:
        frozen = pool.apply(_frozen_objects)
    finally:
        pool.terminate()
        pool.join()
    assert frozen >= alive // 2
    os.environ[WORKERS_ENV] = "2"
    try:
        with FigurePool() as figures:
            warmed = figures._pool.apply(_frozen_objects)
    finally:
        del os.environ[WORKERS_ENV]
    assert warmed > frozen  # matplotlib's modules and caches too


def _hold_until(path: str) -> None:
    """In a worker: wait until the file ``path`` exists (at most a minute)."""
    import time
    from pathlib import Path

    deadline = time.monotonic() + 60.0
    while not Path(path).exists() and time.monotonic() < deadline:
        time.sleep(0.02)


def test_planning_figures_does_not_wait_for_a_free_worker(tmp_path, monkeypatch):
    """`FigurePool.plan` hands the plan to the workers and returns at once, even while every
    worker is busy (the run's process goes on with the next run and the animation); its
    figures are written once a worker is free, and `wait` returns them."""
    import threading

    from ftsmc_pin.figure_workers import FigurePool
    from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

    prep = prepare(load_scenario("paper_example2"), duration=0.2)
    res = run_prepared(prep, "ftsmc")
    monkeypatch.setenv(WORKERS_ENV, "2")
    release = tmp_path / "release"
    with FigurePool() as pool:
        held = [pool._pool.apply_async(_hold_until, (str(release),)) for _ in range(2)]
        planned = {}
        thread = threading.Thread(
            target=lambda: planned.update(p=pool.plan(tmp_path, results=[res], parts="shared"))
        )
        thread.start()
        thread.join(timeout=20.0)
        returned_while_busy = not thread.is_alive()
        release.touch()
        thread.join(timeout=60.0)
        for h in held:
            h.get(timeout=60.0)
        written = planned["p"].wait()
    assert returned_while_busy
    assert written and all(path.is_file() for path in written)


@pytest.mark.parametrize(
    ("average", "running", "spare"),
    [
        (2.4, 1, 2),  # the average still counts a run that has ended: nothing runs now
        (0.2, 3, 2),  # a burst of tasks this instant, on an otherwise idle minute
        (2.4, 3, 1),  # two other tasks, for a minute and now: one core left (never 0)
        (1.6, 2, 1),  # one other task: one core left
    ],
)
def test_spare_cores_count_only_the_work_that_is_still_running(
    tmp_path, monkeypatch, average, running, spare
):
    """On a 2-core machine, the cores other work occupies are the smaller of the 1-minute
    load average and the tasks running now (this process's own core left out)."""
    import ftsmc_pin.pool as pool

    loadavg = tmp_path / "loadavg"
    loadavg.write_text(f"{average} 1.0 1.0 {running}/200 12345\n")
    monkeypatch.setattr(pool, "LOADAVG_FILE", str(loadavg))
    monkeypatch.setattr(pool.os, "getloadavg", lambda: (average, 1.0, 1.0))
    monkeypatch.setattr(pool.os, "sched_getaffinity", lambda pid: {0, 1})
    assert spare_cores() == spare
