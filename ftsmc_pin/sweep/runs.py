"""Running a sweep: one record of metrics per run, through any Executor, with every finished
run kept on an interrupt; its CSV and its summary."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence, Sized
from concurrent.futures import Executor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import MemoryBudgetError, SweepError, SweepInterrupted
from ..outputs import (
    atomic_write_text,
    format_bytes,
    make_output_dir,
    memory_budget,
    strict_json,
)
from ..pool import run_tasks
from ..scenario import Scenario, check_memory, prepare, run_prepared
from .states import InitialState, _validate_state

#: Most runs (initial states × controllers) one sweep accepts: its records stay in memory.
MAX_SWEEP_RUNS = 1_000_000

#: Bytes one record takes in memory (a dataclass of floats and two tuples), per joint extra.
_RECORD_BYTES, _RECORD_BYTES_PER_JOINT = 1200, 80

#: Files of a sweep folder: settings, and one JSON line per finished run.
CONFIG_NAME, JOURNAL_NAME = "sweep-config.json", "runs.jsonl"


@dataclass(frozen=True)
class SweepRecord:
    """The metrics of one run of a sweep (no trajectory).

    Attributes:
        controller: controller name.
        index: index of the initial state in the sweep.
        q0, v0: initial state [rad], [rad/s].
        initial_error: ‖(Ξ1(0), Ξ2(0))‖₂, the size of the initial tracking error.
        initial_position_error: max_j |Ξ1_j(0)| [rad].
        settling_time_s: first time after which max |Ξ1| stays below the band [s]; NaN if never,
            or too late in the run to tell (see ``settling_inconclusive_s``).
        rms_error_rad: steady-state RMS error over t ≥ T/2 [rad] (NaN if not completed).
        max_torque_nm: max |τ| [N·m].
        status: completed / diverged / interrupted.
        assumption1_violations: samples with |h(x)| < b, when monitored (else -1).
        settling_inconclusive_s: the instant the error entered the band for good when that
            was in the last `MIN_DWELL_FRACTION` of the run, too late
            to count as settled [s]; NaN otherwise.
    """

    controller: str
    index: int
    q0: tuple[float, ...]
    v0: tuple[float, ...]
    initial_error: float
    initial_position_error: float
    settling_time_s: float
    rms_error_rad: float
    max_torque_nm: float
    status: str
    assumption1_violations: int
    settling_inconclusive_s: float = math.nan


#: The prepared scenario of this worker process (one at a time: memory stays flat).
_CACHE: dict[str, object] = {}


def _run_one(task: tuple[Scenario, str, int, InitialState, float, float]) -> SweepRecord:
    """Run one (controller, initial state) of a sweep; module level so it pickles."""
    from ..metrics import compute_metrics

    scenario, controller, index, state, band, observer_band = task
    key = repr(scenario) + controller
    prep = _CACHE.get(key)
    if prep is None:
        prep = prepare(scenario, controllers=[controller])
        _CACHE.clear()  # one scenario at a time per worker: memory stays flat
        _CACHE[key] = prep
    q0 = np.asarray(state.q, dtype=float)
    v0 = np.asarray(state.v, dtype=float)
    res = run_prepared(prep, controller, q0=q0, v0=v0)
    if res.status == "interrupted":  # Ctrl-C stops the sweep, it is not a non-convergence
        raise KeyboardInterrupt
    m = compute_metrics(res, band=band, observer_band=observer_band)
    e1 = res.q[0] - res.q_des[0]
    e2 = res.v[0] - res.v_des[0]
    return SweepRecord(
        controller=controller,
        index=index,
        q0=tuple(state.q),
        v0=tuple(state.v),
        initial_error=float(np.sqrt(np.sum(e1**2) + np.sum(e2**2))),
        initial_position_error=float(np.max(np.abs(e1))),
        settling_time_s=math.nan if m.settling_time_s is None else m.settling_time_s,
        rms_error_rad=math.nan if m.rms_error_rad is None else m.rms_error_rad,
        max_torque_nm=math.nan if m.max_torque_nm is None else m.max_torque_nm,
        status=m.status,
        assumption1_violations=-1 if m.assumption1_violations is None else m.assumption1_violations,
        settling_inconclusive_s=(
            math.nan if m.settling_inconclusive_s is None else m.settling_inconclusive_s
        ),
    )


def check_sweep_size(runs: int, nv: int, budget: int | None = None) -> None:
    """Refuse, before anything runs, a sweep too large to hold its records.

    Args:
        runs: initial states × controllers.
        nv: number of joints.
        budget: bytes available (default `memory_budget`).

    Raises:
        SweepError: more than `MAX_SWEEP_RUNS` runs.
        MemoryBudgetError: the records would not fit in memory.
    """
    if runs > MAX_SWEEP_RUNS:
        raise SweepError(
            f"a sweep of {runs} runs is too large: at most {MAX_SWEEP_RUNS} runs per sweep "
            f"(each takes a fraction of a second to seconds and its record stays in memory); "
            f"lower --n, or split it into several sweeps with different --seed"
        )
    need = runs * (_RECORD_BYTES + _RECORD_BYTES_PER_JOINT * nv)
    budget = memory_budget() if budget is None else budget
    if need > budget:
        raise MemoryBudgetError(
            f"the records of {runs} runs need {format_bytes(need)} but only "
            f"{format_bytes(budget)} of memory is available: lower --n"
        )


def _count(states: Iterable[InitialState], count: int | None) -> int | None:
    if count is not None:
        return count
    return len(states) if isinstance(states, Sized) else None


def run_sweep(
    scenario: Scenario,
    states: Iterable[InitialState],
    controllers: Sequence[str] | None = None,
    executor: Executor | None = None,
    workers: int | None = None,
    *,
    count: int | None = None,
    done: Collection[tuple[str, int]] = (),
    on_record: Callable[[SweepRecord], None] | None = None,
) -> list[SweepRecord]:
    """Run every controller from every initial state.

    States are consumed lazily (a generator of any length keeps memory flat) and at most a
    few runs per worker are in flight. Each record is handed to ``on_record`` as soon as its
    run ends (the CLI appends it to the sweep's journal), so an interruption loses no finished
    run.

    Args:
        scenario: the scenario (its own initial state is ignored).
        states: the initial states (a sequence or an iterator).
        controllers: controller names; None = the scenario's.
        executor: where to run; None = a process pool of ``workers`` processes (1 = in process).
        workers: number of processes of the default pool (default: number of CPUs; never more
            than the number of runs).
        count: number of states when ``states`` is an iterator (for the upfront size check).
        done: (controller, state index) pairs already run (``--resume``): skipped.
        on_record: called with each record when its run ends.

    Returns:
        The records of the runs made here, in a deterministic order (controller, then state
        index), whatever the executor.

    Raises:
        SweepError: no state, a malformed state, a bad worker count, too many runs.
        SweepInterrupted: Ctrl-C or SIGTERM; it holds the records of the runs finished.
    """
    if workers is not None and (
        isinstance(workers, bool) or int(workers) != workers or workers < 1
    ):
        raise SweepError(f"workers must be an integer >= 1 (or None for all CPUs), got {workers!r}")
    prep = prepare(scenario, controllers=list(controllers) if controllers else None)
    names = list(prep.controllers)
    nv = prep.system.model.nv
    n_states = _count(states, count)
    if n_states is not None:
        check_sweep_size(n_states * len(names), nv)
    done = set(done)
    band, observer_band = scenario.band, scenario.observer_band

    def tasks() -> Iterator[tuple[Scenario, str, int, InitialState, float, float]]:
        empty = True
        for i, st in enumerate(states):
            empty = False
            _validate_state(i, st, nv)
            for name in names:
                if (name, i) not in done:
                    yield (prep.scenario, name, i, st, band, observer_band)
        if empty:
            raise SweepError("the sweep has no initial state: give n >= 1 or a non-empty grid")

    order = {name: k for k, name in enumerate(names)}
    records: list[SweepRecord] = []

    def keep(record: SweepRecord) -> None:
        if on_record is not None:
            on_record(record)
        records.append(record)

    def ordered() -> list[SweepRecord]:
        return sorted(records, key=lambda r: (order[r.controller], r.index))

    try:
        run_tasks(
            _run_one,
            tasks,
            keep,
            executor=executor,
            workers=workers,
            count=None if n_states is None else n_states * len(names) - len(done),
            before_pool=lambda w: check_memory(prep.options, nv, prep.scenario.log_every, runs=w),
        )
    except KeyboardInterrupt as exc:
        raise SweepInterrupted(ordered()) from exc
    return ordered()


def write_records(records: Sequence[SweepRecord], out: Path) -> list[Path]:
    """Write ``sweep.csv`` and ``sweep.json`` into ``out`` (atomically); returns the paths."""
    out = make_output_dir(out)
    rows = [asdict(r) for r in records]
    fieldnames = [f for f in SweepRecord.__dataclass_fields__]
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=fieldnames)
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {k: (" ".join(map(str, v)) if isinstance(v, tuple) else v) for k, v in row.items()}
        )
    csv_path = atomic_write_text(out / "sweep.csv", text.getvalue())
    json_path = atomic_write_text(out / "sweep.json", strict_json(rows, indent=1))
    return [csv_path, json_path]


def summarize(records: Sequence[SweepRecord]) -> dict[str, dict[str, float]]:
    """Per controller: runs, converged runs, runs whose settling was inconclusive (in the band
    only over the end of the run), settling time median / max, and the correlation of settling
    time with log(initial error) over the converged runs."""
    out: dict[str, dict[str, float]] = {}
    for name in dict.fromkeys(r.controller for r in records):
        rs = [r for r in records if r.controller == name]
        ok = [r for r in rs if math.isfinite(r.settling_time_s)]
        ts = np.array([r.settling_time_s for r in ok])
        es = np.array([r.initial_error for r in ok])
        corr = (
            float(np.corrcoef(np.log(es), ts)[0, 1])
            if len(ok) > 2 and np.std(ts) > 0 and np.std(es) > 0
            else math.nan
        )
        out[name] = {
            "runs": len(rs),
            "converged": len(ok),
            "inconclusive": sum(math.isfinite(r.settling_inconclusive_s) for r in rs),
            "settling_median_s": float(np.median(ts)) if len(ok) else math.nan,
            "settling_max_s": float(np.max(ts)) if len(ok) else math.nan,
            "corr_settling_log_error": corr,
        }
    return out
