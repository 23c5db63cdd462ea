"""A signal during a run inside a critical section ends the simulation cleanly, and one that
arrives between the end of the run and the writing of its result waits for the writing."""

from __future__ import annotations

import os
import signal

import pytest

from ftsmc_pin.outputs import SignalGuard, critical, stoppable
from ftsmc_pin.result import Result
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared


@pytest.fixture(scope="module")
def prep():
    return prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=1.0)


def test_a_signal_during_the_run_ends_it_interrupted_with_its_samples(prep) -> None:
    """SIGINT at t = 0.4 s, held by the section, stops the loop at its next progress call."""

    def progress(k: int, n: int) -> None:
        if k == 400:
            os.kill(os.getpid(), signal.SIGINT)

    with SignalGuard() as guard, critical():
        res = run_prepared(prep, "ftsmc", progress=stoppable(progress))
    assert res.status == "interrupted"
    assert 400 < res.n_samples <= 601  # the next progress call, 200 periods later
    assert guard.received == signal.SIGINT


def test_a_signal_after_the_run_waits_for_the_result_to_be_written(prep, tmp_path) -> None:
    """A signal received once the run has ended is raised only when the section ends: the
    result is written first and loads."""
    path = tmp_path / "ftsmc.npz"
    with pytest.raises(KeyboardInterrupt), SignalGuard(), critical():
        res = run_prepared(prep, "ftsmc", progress=stoppable(None))
        os.kill(os.getpid(), signal.SIGINT)  # delivered now, held by the section
        res.save(path)
    assert res.status == "completed"
    assert Result.load(path).n_samples == 1001
