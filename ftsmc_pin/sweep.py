"""The fixed-time study: settling time over many initial states.

A sweep runs one scenario from a grid or a seeded random set of initial states, for each
controller, through any :class:`concurrent.futures.Executor` (a process pool by default; Dask's
``Client.get_executor()`` or Ray's executor unchanged on a cluster). It keeps each run's
metrics, never its trajectories, so memory stays flat however many runs it holds.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence, Sized
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MemoryBudgetError, SweepError, SweepInterrupted
from .metrics import strict_json
from .outputs import (
    OutputLock,
    atomic_move,
    atomic_write_text,
    critical,
    format_bytes,
    make_output_dir,
    memory_budget,
    output_error,
    staging,
)
from .progress import Reporter
from .scenario import Scenario, check_memory, load_scenario, prepare, run_prepared

#: Most runs (initial states × controllers) one sweep accepts: its records stay in memory.
MAX_SWEEP_RUNS = 1_000_000

#: Bytes one record takes in memory (a dataclass of floats and two tuples), per joint extra.
_RECORD_BYTES, _RECORD_BYTES_PER_JOINT = 1200, 80

#: Files of a sweep folder: settings, and one JSON line per finished run.
CONFIG_NAME, JOURNAL_NAME = "sweep-config.json", "runs.jsonl"


@dataclass(frozen=True)
class InitialState:
    """One initial state of a sweep: q(0) [rad], q̇(0) [rad/s]."""

    q: tuple[float, ...]
    v: tuple[float, ...]


@dataclass(frozen=True)
class SweepRecord:
    """The metrics of one run of a sweep (no trajectory).

    Attributes:
        controller: controller name.
        index: index of the initial state in the sweep.
        q0, v0: initial state [rad], [rad/s].
        initial_error: ‖(Ξ1(0), Ξ2(0))‖₂, the size of the initial tracking error.
        initial_position_error: max_j |Ξ1_j(0)| [rad].
        settling_time_s: first time after which max |Ξ1| stays below the band [s]; NaN if never.
        rms_error_rad: steady-state RMS error over t ≥ T/2 [rad] (NaN if not completed).
        max_torque_nm: max |τ| [N·m].
        status: completed / diverged / interrupted.
        assumption1_violations: samples with |h(x)| < b, when monitored (else -1).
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


def _validate_state(i: int, st: InitialState, nv: int) -> InitialState:
    q = np.asarray(st.q, dtype=float)
    v = np.asarray(st.v, dtype=float)
    if q.shape != (nv,) or v.shape != (nv,):
        raise SweepError(
            f"initial state #{i} has q of {q.size} and v of {v.size} entries; the system "
            f"has {nv} joints"
        )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise SweepError(f"initial state #{i} is not finite: q = {st.q}, v = {st.v}")
    return st


def _check_random_args(n: int, min_error: float, max_error: float) -> None:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise SweepError(f"n must be >= 1, got {n}")
    if not (0 < min_error <= max_error) or not math.isfinite(max_error):
        raise SweepError(
            f"need 0 < min_error <= max_error < inf, got min_error={min_error}, "
            f"max_error={max_error}"
        )


def iter_random_initial_states(
    q_des0: np.ndarray,
    v_des0: np.ndarray,
    n: int,
    seed: int = 0,
    min_error: float = 1e-2,
    max_error: float = 10.0,
    velocity_ratio: float = 0.5,
) -> Iterator[InitialState]:
    """The states of :func:`random_initial_states`, one at a time (memory stays flat for
    any ``n``); the arguments are checked at the call, before the first state."""
    _check_random_args(n, min_error, max_error)
    return _random_states(q_des0, v_des0, int(n), seed, min_error, max_error, velocity_ratio)


def _random_states(
    q_des0: np.ndarray,
    v_des0: np.ndarray,
    n: int,
    seed: int,
    min_error: float,
    max_error: float,
    velocity_ratio: float,
) -> Iterator[InitialState]:
    rng = np.random.default_rng(seed)
    nv = len(q_des0)
    for _ in range(n):
        mags = np.exp(rng.uniform(np.log(min_error), np.log(max_error), 2))
        dq = rng.normal(size=nv)
        dv = rng.normal(size=nv)
        dq *= mags[0] / np.linalg.norm(dq)
        dv *= velocity_ratio * mags[1] / np.linalg.norm(dv)
        yield InitialState(tuple(q_des0 + dq), tuple(v_des0 + dv))


def random_initial_states(
    q_des0: np.ndarray,
    v_des0: np.ndarray,
    n: int,
    seed: int = 0,
    min_error: float = 1e-2,
    max_error: float = 10.0,
    velocity_ratio: float = 0.5,
) -> list[InitialState]:
    """Seeded random initial states whose error size is log-uniform in [min_error, max_error].

    The position error has a random direction and a log-uniform magnitude [rad]; the velocity
    error is ``velocity_ratio`` times a magnitude drawn the same way, in its own random direction.
    """
    return list(
        iter_random_initial_states(
            q_des0, v_des0, n, seed, min_error, max_error, velocity_ratio=velocity_ratio
        )
    )


def iter_uniform_initial_states(
    lower: Sequence[float], upper: Sequence[float], n: int, seed: int = 0
) -> Iterator[InitialState]:
    """The states of :func:`uniform_initial_states`, one at a time; arguments checked first."""
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise SweepError(f"n must be >= 1, got {n}")
    if lo.shape != hi.shape or np.any(~(hi > lo)) or not np.all(np.isfinite(lo + hi)):
        raise SweepError(f"need finite lower < upper of equal length, got {lower} and {upper}")
    return _uniform_states(lo, hi, int(n), seed)


def _uniform_states(lo: np.ndarray, hi: np.ndarray, n: int, seed: int) -> Iterator[InitialState]:
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield InitialState(tuple(rng.uniform(lo, hi)), tuple(np.zeros(lo.size)))


def uniform_initial_states(
    lower: Sequence[float], upper: Sequence[float], n: int, seed: int = 0
) -> list[InitialState]:
    """Seeded q(0) uniform in the box [lower, upper] [rad], q̇(0) = 0."""
    return list(iter_uniform_initial_states(lower, upper, n, seed))


def grid_initial_states(q_values: Sequence[Sequence[float]], v_values: Sequence[Sequence[float]]):
    """The Cartesian product of per-state q and v lists (each a list of full vectors)."""
    if not q_values or not v_values:
        raise SweepError("a grid needs at least one q and one v vector")
    return [
        InitialState(tuple(map(float, q)), tuple(map(float, v))) for q in q_values for v in v_values
    ]


_CACHE: dict[str, object] = {}


def _run_one(task: tuple[Scenario, str, int, InitialState, float, float]) -> SweepRecord:
    """Run one (controller, initial state) of a sweep; module level so it pickles."""
    from .metrics import compute_metrics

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
    )


def _ignore_sigint() -> None:
    """Initializer of the pool's workers: Ctrl-C (sent to the whole process group) is handled
    by the parent, which stops the workers itself (SIGTERM ends a worker at once, whatever
    handler it inherited from the parent); a worker prints no traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def check_sweep_size(runs: int, nv: int, budget: int | None = None) -> None:
    """Refuse, before anything runs, a sweep too large to hold its records.

    Args:
        runs: initial states × controllers.
        nv: number of joints.
        budget: bytes available (default :func:`~ftsmc_pin.outputs.memory_budget`).

    Raises:
        SweepError: more than :data:`MAX_SWEEP_RUNS` runs.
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

    remaining = None if n_states is None else n_states * len(names) - len(done)
    pool: ProcessPoolExecutor | None = None
    try:
        if executor is None:
            workers = workers or os.cpu_count() or 1
            if remaining is not None:
                workers = max(1, min(workers, remaining))
            if workers == 1:
                for task in tasks():
                    keep(_run_one(task))
                return ordered()
            check_memory(prep.options, nv, prep.scenario.log_every, runs=workers)
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
            executor = pool
        _drain(executor, tasks(), 2 * (workers or os.cpu_count() or 1), keep)
        if pool is not None:
            pool.shutdown(wait=True)
        return ordered()
    except KeyboardInterrupt as exc:
        if pool is not None:
            _stop_pool(pool)
        raise SweepInterrupted(ordered()) from exc
    except BaseException:
        if pool is not None:
            _stop_pool(pool)
        raise


def _drain(
    executor: Executor,
    tasks: Iterator[tuple[Any, ...]],
    window: int,
    keep: Callable[[SweepRecord], None],
) -> None:
    """Run ``tasks`` on ``executor`` with at most ``window`` in flight; ``keep`` each record
    as it arrives (out of order)."""
    pending: set[Future] = set()
    exhausted = False
    try:
        while True:
            while not exhausted and len(pending) < window:
                task = next(tasks, None)
                if task is None:
                    exhausted = True
                    break
                pending.add(executor.submit(_run_one, task))
            if not pending:
                return
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                keep(future.result())
    except BaseException:
        for future in pending:  # an external executor (Dask, Ray) drops what is queued
            future.cancel()
        raise


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and stop the workers now (an interrupted sweep does not wait for
    the runs in flight: they are run again by ``--resume``)."""
    pool.shutdown(wait=False, cancel_futures=True)
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive():
            process.terminate()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.join(timeout=5.0)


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
    """Per controller: runs, converged fraction, settling time median / max, and the
    correlation of settling time with log(initial error) over the converged runs."""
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
            "settling_median_s": float(np.median(ts)) if len(ok) else math.nan,
            "settling_max_s": float(np.max(ts)) if len(ok) else math.nan,
            "corr_settling_log_error": corr,
        }
    return out


@dataclass(frozen=True)
class SweepSettings:
    """What determines the runs of a CLI sweep, saved as ``sweep-config.json`` so that
    ``--resume DIR`` continues it with identical results.

    Attributes:
        scenario: the scenario file (absolute path) or shipped name.
        controllers: controller names, in order.
        n: number of random initial states.
        seed: seed of the initial states.
        mode: "log" or "uniform" (resolved from "auto").
        min_error, max_error: error range of the log mode [rad].
        duration: duration override [s] (None: the scenario's).
        band: settling band override [rad] (None: the scenario's).
    """

    scenario: str
    controllers: tuple[str, ...]
    n: int
    seed: int
    mode: str
    min_error: float
    max_error: float
    duration: float | None
    band: float | None

    def to_json(self) -> str:
        """The settings as JSON."""
        return json.dumps({**asdict(self), "controllers": list(self.controllers)}, indent=1)

    @classmethod
    def from_json(cls, text: str, where: str) -> SweepSettings:
        """Settings read from ``sweep-config.json`` (``where`` names it in errors)."""
        try:
            data = json.loads(text)
            data["controllers"] = tuple(data["controllers"])
            return cls(**data)
        except (ValueError, TypeError, KeyError) as exc:
            raise SweepError(
                f"{where} is not a sweep configuration ({exc}); it cannot be resumed"
            ) from None


def _record_from_json(line: str) -> SweepRecord | None:
    """A record of the journal, or None for a line cut by a crash."""
    try:
        data = json.loads(line)
        data["q0"], data["v0"] = tuple(data["q0"]), tuple(data["v0"])
        return SweepRecord(**data)
    except (ValueError, TypeError, KeyError):
        return None


class _Journal:
    """``runs.jsonl``: one JSON line per finished run, appended and fsynced at once."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: Any = None

    def read(self) -> list[SweepRecord]:
        if not self.path.is_file():
            return []
        records = []
        for line in self.path.read_text(encoding="utf-8").splitlines():
            record = _record_from_json(line)
            if record is not None:
                records.append(record)
        return records

    def open(self, records: Sequence[SweepRecord]) -> None:
        """Rewrite the journal with ``records`` only (drops a line cut by a crash), then
        append to it."""
        atomic_write_text(self.path, "".join(json.dumps(asdict(r)) + "\n" for r in records))
        try:
            self._file = open(self.path, "a", encoding="utf-8")
        except OSError as exc:
            raise output_error(exc, self.path) from None

    def append(self, record: SweepRecord) -> None:
        with critical():
            try:
                self._file.write(json.dumps(asdict(record)) + "\n")
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError as exc:
                raise output_error(exc, self.path) from None

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _settings_from_args(args: Any) -> tuple[SweepSettings, Any]:
    """Settings of a new sweep from the command line (validated), and the prepared scenario."""
    from .scenario import resolve_scenario_path

    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise SweepError(f"--duration must be a finite time > 0 s, got {args.duration:g}")
    if args.band is not None and not (args.band > 0 and math.isfinite(args.band)):
        raise SweepError(f"--band must be a finite settling band > 0 rad, got {args.band:g}")
    path = resolve_scenario_path(args.scenario)
    scenario = str(path.resolve())
    sc = _scenario_of(scenario, args.duration, args.band)
    prep = prepare(sc, controllers=args.controller)
    mode = args.mode
    if mode == "auto":
        mode = "log" if prep.system.kind == "pendulum" else "uniform"
    settings = SweepSettings(
        scenario=scenario,
        controllers=tuple(prep.controllers),
        n=args.n,
        seed=args.seed,
        mode=mode,
        min_error=args.min_error,
        max_error=args.max_error,
        duration=args.duration,
        band=args.band,
    )
    return settings, prep


def _scenario_of(scenario: str, duration: float | None, band: float | None) -> Scenario:
    sc = load_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(duration)
    if band is not None:
        sc = replace(sc, band=float(band))
    return sc


def _states_of(settings: SweepSettings, prep: Any) -> Iterator[InitialState]:
    """The initial states of a CLI sweep, generated lazily (identical on every call)."""
    if settings.seed < 0:
        raise SweepError(f"--seed must be an integer >= 0, got {settings.seed}")
    if settings.mode == "log":
        ref0 = prep.system.reference.sample(0.0)
        return iter_random_initial_states(
            ref0.q,
            ref0.v,
            settings.n,
            seed=settings.seed,
            min_error=settings.min_error,
            max_error=settings.max_error,
        )
    lo, hi = (
        prep.system.robot.position_limits
        if prep.system.robot is not None
        else (np.full(1, -np.pi), np.full(1, np.pi))
    )
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return iter_uniform_initial_states(lo, hi, settings.n, seed=settings.seed)


def run_sweep_cli(args) -> int:
    """``ftsmc-pin sweep SCENARIO`` (or ``--resume DIR``): run, print a summary, write the
    CSV/JSON, ``summary.json`` and the figure.

    Every finished run is appended to ``DIR/runs.jsonl`` at once; on Ctrl-C or SIGTERM the
    partial ``sweep.csv``, ``sweep.json`` and ``summary.json`` are written from the finished
    runs and ``--resume DIR`` runs the others (identical results).
    """
    from datetime import datetime

    from .outputs import SignalGuard

    resume = getattr(args, "resume", None)
    if resume is not None:
        folder = Path(resume)
        config = folder / CONFIG_NAME
        if not config.is_file():
            raise SweepError(
                f"--resume {resume}: no {CONFIG_NAME} there; give the folder of an earlier "
                "ftsmc-pin sweep"
            )
        settings = SweepSettings.from_json(config.read_text(encoding="utf-8"), str(config))
        if args.scenario is not None and Path(args.scenario).stem != Path(settings.scenario).stem:
            raise SweepError(
                f"--resume {resume} continues the sweep of {settings.scenario}, not "
                f"{args.scenario!r}: leave the scenario out"
            )
        sc = _scenario_of(settings.scenario, settings.duration, settings.band)
        prep = prepare(sc, controllers=list(settings.controllers))
    else:
        if args.scenario is None:
            raise SweepError("give a scenario (name or .toml path), or --resume DIR")
        settings, prep = _settings_from_args(args)
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        folder = (
            Path(args.out)
            if args.out is not None
            else Path("runs") / f"sweep-{prep.scenario.name}-{stamp}"
        )
        if args.out is not None and not args.out.strip():
            raise SweepError("--out is empty: give the output folder, e.g. --out runs/sweep")
    names = list(settings.controllers)
    runs = settings.n * len(names)
    check_sweep_size(runs, prep.system.model.nv)
    states = _states_of(settings, prep)  # checks n, seed and the ranges before anything runs
    workers = args.workers
    if workers is not None and not isinstance(workers, bool) and workers > runs:
        print(f"ftsmc-pin sweep: --workers {workers} capped to {runs} (one per run)")
        workers = runs
    folder = make_output_dir(folder)
    with OutputLock(folder):
        journal = _Journal(folder / JOURNAL_NAME)
        if resume is None:
            with critical():
                for stale in ("sweep.csv", "sweep.json", "summary.json", JOURNAL_NAME):
                    (folder / stale).unlink(missing_ok=True)
                atomic_write_text(folder / CONFIG_NAME, settings.to_json())
            previous: list[SweepRecord] = []
        else:
            previous = journal.read()
        journal.open(previous)
        done = {(r.controller, r.index) for r in previous}
        print(
            f"ftsmc-pin sweep: {prep.scenario.name}, {settings.n} initial states "
            f"({settings.mode}) x {len(names)} controllers"
            + (f"; resuming: {len(done)} runs done" if resume is not None else "")
        )
        interrupted = False
        reporter = Reporter(quiet=getattr(args, "quiet", False))
        bar = reporter.sweep_bar(runs - len(done))

        def on_record(record: SweepRecord) -> None:
            journal.append(record)
            bar(record)

        try:
            records = run_sweep(
                prep.scenario,
                states,
                controllers=names,
                workers=workers,
                count=settings.n,
                done=done,
                on_record=on_record,
            )
        except SweepInterrupted as exc:
            records, interrupted = exc.records, True
        finally:
            bar.close()
            journal.close()
        order = {name: k for k, name in enumerate(names)}
        if interrupted:  # the journal holds exactly the runs finished (a run is journaled first)
            records = list({(r.controller, r.index): r for r in journal.read()}.values())
        else:
            records = [*previous, *records]
        records = sorted(records, key=lambda r: (order[r.controller], r.index))
        if interrupted:
            guard = SignalGuard.active
            if guard is not None:
                guard.silence()  # the partial outputs are written whatever comes now
            print(
                f"ftsmc-pin sweep: interrupted; keeping the {len(records)} of {runs} runs "
                f"finished (continue with --resume {folder})"
            )
        written = _write_outputs(
            records, folder, prep, complete=not interrupted, runs=runs, reporter=reporter
        )
    if interrupted:
        return SignalGuard.active.exit_status if SignalGuard.active is not None else 130
    summary = summarize(records)
    for name, s in summary.items():
        print(
            f"  {name:<16} converged {s['converged']}/{s['runs']}, settling median "
            f"{s['settling_median_s']:.3g} s, max {s['settling_max_s']:.3g} s, "
            f"corr(T, log e0) = {s['corr_settling_log_error']:.2f}"
        )
    bound = _t_bound(prep)
    if bound is not None:
        print(f"  T' bound of the FTSMC's reaching law (Eq. 24 or Eq. 41 + T'_s): {bound:.3g} s")
    print(f"wrote {len(written)} files into {folder}")
    return 0


def _write_outputs(
    records: list[SweepRecord],
    folder: Path,
    prep: Any,
    *,
    complete: bool,
    runs: int,
    reporter: Reporter | None = None,
) -> list[Path]:
    """sweep.csv, sweep.json, summary.json and the figure (when there is a record)."""
    if not records:
        return []
    reporter = reporter if reporter is not None else Reporter(enabled=False)
    with reporter.writing("sweep.csv, sweep.json"):
        written = write_records(records, folder)
    bound = _t_bound(prep)
    summary = {
        "bound_s": bound,
        "complete": complete,
        "runs_done": len(records),
        "runs_total": runs,
        "controllers": summarize(records),
    }
    written.append(atomic_write_text(folder / "summary.json", strict_json(summary, indent=2)))
    if complete:
        from .plots import plot_sweep

        with reporter.writing("sweep_settling_time.png"), staging(folder) as tmp:
            for p in plot_sweep([asdict(r) for r in records], tmp, bound=bound):
                written.append(atomic_move(p, folder / p.name))
    return written


def _t_bound(prep) -> float | None:
    for ctrl in prep.controllers.values():
        bound = ctrl.t_bound
        if bound is not None:
            return float(bound)
    return None
