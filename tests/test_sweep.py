"""Tests of the fixed-time sweep (ftsmc_pin.sweep)."""

from __future__ import annotations

import math
from dataclasses import astuple

import numpy as np
import pytest

from ftsmc_pin.errors import SweepError
from ftsmc_pin.scenario import load_scenario
from ftsmc_pin.sweep import (
    InitialState,
    grid_initial_states,
    random_initial_states,
    run_sweep,
    summarize,
    uniform_initial_states,
    write_records,
)


@pytest.fixture(scope="module")
def short_pendulum():
    return load_scenario("paper_example1").with_duration(1.5)


@pytest.fixture(scope="module")
def states():
    return random_initial_states(
        np.array([0.0]), np.array([np.pi / 2]), n=3, seed=7, min_error=1e-2, max_error=0.5
    )


def key(records):
    return [tuple(np.nan_to_num(np.array(astuple(r)[4:9], dtype=float), nan=-1.0)) for r in records]


@pytest.fixture(scope="module")
def serial(short_pendulum, states):
    return run_sweep(short_pendulum, states, controllers=["ftsmc", "li_cai"], workers=1)


def test_random_states_are_seeded_and_log_spread():
    """Same seed, same states; error magnitudes span the requested decades."""
    a = random_initial_states(
        np.zeros(2), np.zeros(2), n=200, seed=3, min_error=1e-2, max_error=10.0
    )
    b = random_initial_states(
        np.zeros(2), np.zeros(2), n=200, seed=3, min_error=1e-2, max_error=10.0
    )
    assert a == b
    mags = np.array([np.linalg.norm(s.q) for s in a])
    assert mags.min() >= 1e-2 - 1e-12 and mags.max() <= 10.0 + 1e-12
    assert mags.min() < 0.03 and mags.max() > 3.0  # log-uniform over 3 decades


def test_records_hold_metrics_in_a_fixed_order(serial, states):
    """One record per (controller, state), ordered by controller then state; no trajectory."""
    assert [(r.controller, r.index) for r in serial] == [
        (c, i) for c in ("ftsmc", "li_cai") for i in range(len(states))
    ]
    for r in serial:
        assert r.initial_error > 0 and r.status == "completed"
        assert not hasattr(r, "q")


def test_two_workers_give_identical_records(short_pendulum, states, serial):
    """A process pool of 2 gives bit-identical metrics to the serial run."""
    parallel = run_sweep(short_pendulum, states, controllers=["ftsmc", "li_cai"], workers=2)
    assert key(parallel) == key(serial)


def test_dask_executor_gives_identical_records(short_pendulum, states, serial):
    """Through a dask.distributed LocalCluster's executor the records are identical too."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        records = run_sweep(
            short_pendulum, states, controllers=["ftsmc", "li_cai"], executor=client.get_executor()
        )
    assert key(records) == key(serial)


def test_outputs_and_summary(serial, tmp_path):
    """CSV/JSON are written; the summary counts runs per controller."""
    paths = write_records(serial, tmp_path)
    assert all(p.stat().st_size > 0 for p in paths)
    lines = (tmp_path / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + len(serial)
    summary = summarize(serial)
    assert summary["ftsmc"]["runs"] == 3 and summary["li_cai"]["runs"] == 3


def test_empty_or_malformed_grids_fail_clearly(short_pendulum):
    """An empty set, a wrong-length state, a NaN state and bad ranges raise SweepError."""
    with pytest.raises(SweepError, match="no initial state"):
        run_sweep(short_pendulum, [], workers=1)
    with pytest.raises(SweepError, match="has 1 joints"):
        run_sweep(short_pendulum, [InitialState((0.0, 1.0), (0.0, 0.0))], workers=1)
    with pytest.raises(SweepError, match="not finite"):
        run_sweep(short_pendulum, [InitialState((math.nan,), (0.0,))], workers=1)
    with pytest.raises(SweepError, match="n must be >= 1"):
        random_initial_states(np.zeros(1), np.zeros(1), n=0)
    with pytest.raises(SweepError, match="min_error"):
        random_initial_states(np.zeros(1), np.zeros(1), n=3, min_error=1.0, max_error=0.1)
    with pytest.raises(SweepError, match="lower < upper"):
        uniform_initial_states([1.0], [0.0], n=3)
    with pytest.raises(SweepError, match="at least one"):
        grid_initial_states([], [[0.0]])


def test_bad_worker_counts_fail_clearly(short_pendulum, states):
    """workers must be an integer >= 1."""
    for workers in (0, -1, 1.5):
        with pytest.raises(SweepError, match="workers must be an integer"):
            run_sweep(short_pendulum, states, controllers=["li_cai"], workers=workers)


# ---------------------------------------------------------------------------------------------
# Issue 14: lazy states, per-run records, resume, size refusal


def test_lazy_states_equal_the_lists():
    """The generators give the same states as the list builders, one at a time."""
    from ftsmc_pin.sweep import iter_random_initial_states, iter_uniform_initial_states

    lazy = iter_random_initial_states(np.zeros(2), np.ones(2), n=50, seed=4)
    assert not isinstance(lazy, list)
    assert list(lazy) == random_initial_states(np.zeros(2), np.ones(2), n=50, seed=4)
    assert list(iter_uniform_initial_states([-1.0], [1.0], 20, seed=2)) == (
        uniform_initial_states([-1.0], [1.0], 20, seed=2)
    )
    with pytest.raises(SweepError, match="n must be >= 1"):
        iter_random_initial_states(np.zeros(1), np.zeros(1), n=0)  # checked at the call


def test_huge_lazy_sweep_is_refused_before_building_any_state(short_pendulum):
    """10^8 states: refused from the count, the generator is never advanced."""
    from ftsmc_pin.sweep import MAX_SWEEP_RUNS

    def never():
        raise AssertionError("a state was built")
        yield

    with pytest.raises(SweepError, match=f"at most {MAX_SWEEP_RUNS} runs"):
        run_sweep(short_pendulum, never(), controllers=["li_cai"], count=10**8, workers=1)


def test_each_run_is_reported_when_it_ends_and_done_runs_are_skipped(
    short_pendulum, states, serial
):
    """on_record sees every run as it ends; resuming with `done` runs only the others and
    together they give the serial records."""
    seen = []
    first = run_sweep(
        short_pendulum,
        iter(states[:2]),
        controllers=["ftsmc", "li_cai"],
        workers=2,
        count=2,
        on_record=seen.append,
    )
    assert sorted((r.controller, r.index) for r in seen) == sorted(
        (r.controller, r.index) for r in first
    )
    rest = run_sweep(
        short_pendulum,
        states,
        controllers=["ftsmc", "li_cai"],
        workers=1,
        done={(r.controller, r.index) for r in first},
    )
    assert len(rest) == 2
    merged = sorted([*first, *rest], key=lambda r: (r.controller != "ftsmc", r.index))
    assert key(merged) == key(serial)


def test_interrupt_keeps_the_finished_runs(short_pendulum, states):
    """Ctrl-C while the second run is reported (in process): SweepInterrupted holds the
    first; the second reached on_record (the CLI's journal) before the interrupt."""
    from ftsmc_pin.sweep import SweepInterrupted

    reported = []

    def stop_after_two(record):
        reported.append(record)
        if len(reported) == 2:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as info:
        run_sweep(short_pendulum, states, controllers=["li_cai"], workers=1,
                  on_record=stop_after_two)  # fmt: skip
    assert [r.index for r in info.value.records] == [0]
    assert len(reported) == 2  # the second was journaled: --resume will not redo it


def test_journal_is_strict_json_with_unsettled_runs(tmp_path):
    """runs.jsonl of a sweep whose runs do not settle (0.2 s): every line parses as strict JSON
    (no bare NaN tokens: parse_constant is never called), the unsettled times are null, and
    resuming reads them back as NaN."""
    import json

    from ftsmc_pin.cli import main
    from ftsmc_pin.sweep.command import run_journal

    out = tmp_path / "s"
    argv = ["sweep", "paper_example1", "--n", "2", "--controller", "li_cai", "--duration", "0.2",
            "--workers", "1", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0

    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    lines = (out / "runs.jsonl").read_text().splitlines()
    data = [json.loads(line, parse_constant=refuse) for line in lines]
    assert len(data) == 2 and all(d["settling_time_s"] is None for d in data)
    records = run_journal(out / "runs.jsonl").read()
    assert len(records) == 2 and all(math.isnan(r.settling_time_s) for r in records)
    assert all(math.isfinite(r.max_torque_nm) for r in records)


def test_journal_still_reads_lines_with_bare_nan(tmp_path):
    """A journal written by an older version (bare NaN) resumes."""
    from ftsmc_pin.sweep.command import run_journal

    line = (
        '{"controller": "ftsmc", "index": 0, "q0": [0.1], "v0": [0.0], "initial_error": 0.1, '
        '"initial_position_error": 0.1, "settling_time_s": NaN, "rms_error_rad": 0.01, '
        '"max_torque_nm": 3.0, "status": "completed", "assumption1_violations": -1}\n'
    )
    (tmp_path / "runs.jsonl").write_text(line)
    (record,) = run_journal(tmp_path / "runs.jsonl").read()
    assert math.isnan(record.settling_time_s) and record.q0 == (0.1,)
