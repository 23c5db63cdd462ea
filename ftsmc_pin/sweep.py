"""The fixed-time study: settling time over many initial states.

A sweep runs one scenario from a grid or a seeded random set of initial states, for each
controller, through any :class:`concurrent.futures.Executor` (a process pool by default; Dask's
``Client.get_executor()`` or Ray's executor unchanged on a cluster). It keeps each run's
metrics, never its trajectories, so memory stays flat however many runs it holds.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .errors import SweepError
from .metrics import strict_json
from .progress import Reporter
from .scenario import Scenario, load_scenario, prepare, run_prepared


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


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``records`` holds the runs completed before it, in order."""

    def __init__(self, records: list[SweepRecord]) -> None:
        self.records = records
        super().__init__(f"sweep interrupted after {len(records)} runs")


def _validate_states(states: Sequence[InitialState], nv: int) -> list[InitialState]:
    states = list(states)
    if not states:
        raise SweepError("the sweep has no initial state: give n >= 1 or a non-empty grid")
    for i, st in enumerate(states):
        q = np.asarray(st.q, dtype=float)
        v = np.asarray(st.v, dtype=float)
        if q.shape != (nv,) or v.shape != (nv,):
            raise SweepError(
                f"initial state #{i} has q of {q.size} and v of {v.size} entries; the system "
                f"has {nv} joints"
            )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise SweepError(f"initial state #{i} is not finite: q = {st.q}, v = {st.v}")
    return states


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
    if n < 1:
        raise SweepError(f"n must be >= 1, got {n}")
    if not (0 < min_error <= max_error) or not math.isfinite(max_error):
        raise SweepError(
            f"need 0 < min_error <= max_error < inf, got min_error={min_error}, "
            f"max_error={max_error}"
        )
    rng = np.random.default_rng(seed)
    nv = len(q_des0)
    states = []
    for _ in range(n):
        mags = np.exp(rng.uniform(np.log(min_error), np.log(max_error), 2))
        dq = rng.normal(size=nv)
        dv = rng.normal(size=nv)
        dq *= mags[0] / np.linalg.norm(dq)
        dv *= velocity_ratio * mags[1] / np.linalg.norm(dv)
        states.append(InitialState(tuple(q_des0 + dq), tuple(v_des0 + dv)))
    return states


def uniform_initial_states(
    lower: Sequence[float], upper: Sequence[float], n: int, seed: int = 0
) -> list[InitialState]:
    """Seeded q(0) uniform in the box [lower, upper] [rad], q̇(0) = 0."""
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    if n < 1:
        raise SweepError(f"n must be >= 1, got {n}")
    if lo.shape != hi.shape or np.any(~(hi > lo)) or not np.all(np.isfinite(lo + hi)):
        raise SweepError(f"need finite lower < upper of equal length, got {lower} and {upper}")
    rng = np.random.default_rng(seed)
    return [InitialState(tuple(rng.uniform(lo, hi)), tuple(np.zeros(lo.size))) for _ in range(n)]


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


def run_sweep(
    scenario: Scenario,
    states: Sequence[InitialState],
    controllers: Sequence[str] | None = None,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: Callable[[SweepRecord], None] | None = None,
) -> list[SweepRecord]:
    """Run every controller from every initial state.

    Args:
        scenario: the scenario (its own initial state is ignored).
        states: the initial states.
        controllers: controller names; None = the scenario's.
        executor: where to run; None = a process pool of ``workers`` processes (1 = in process).
        workers: number of processes of the default pool (default: number of CPUs).
        progress: called with each record as it is collected (in order), e.g. a
            :class:`~ftsmc_pin.progress.SweepBar`.

    Returns:
        Records in a deterministic order (controller, then state index), whatever the executor.
    """
    prep = prepare(scenario, controllers=list(controllers) if controllers else None)
    names = list(prep.controllers)
    states = _validate_states(states, prep.system.model.nv)
    tasks = [
        (prep.scenario, name, i, st, scenario.band, scenario.observer_band)
        for name in names
        for i, st in enumerate(states)
    ]
    if workers is not None and (
        isinstance(workers, bool) or int(workers) != workers or workers < 1
    ):
        raise SweepError(f"workers must be an integer >= 1 (or None for all CPUs), got {workers!r}")
    records: list[SweepRecord] = []

    def collect(it) -> list[SweepRecord]:
        for record in it:
            records.append(record)
            if progress is not None:
                progress(record)
        return records

    try:
        if executor is not None:
            return collect(executor.map(_run_one, tasks))
        workers = workers or os.cpu_count() or 1
        if workers == 1:
            return collect(_run_one(t) for t in tasks)
        with ProcessPoolExecutor(max_workers=workers) as pool:
            chunk = max(1, min(4, len(tasks) // (4 * workers)))  # small: progress stays live
            return collect(pool.map(_run_one, tasks, chunksize=chunk))
    except KeyboardInterrupt as exc:
        raise SweepInterrupted(records) from exc


def write_records(records: Sequence[SweepRecord], out: Path) -> list[Path]:
    """Write ``sweep.csv`` and ``sweep.json`` into ``out``; returns the paths."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [asdict(r) for r in records]
    csv_path = out / "sweep.csv"
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: (" ".join(map(str, v)) if isinstance(v, tuple) else v) for k, v in row.items()}
            )
    json_path = out / "sweep.json"
    json_path.write_text(strict_json(rows, indent=1))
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


def run_sweep_cli(args) -> int:
    """``ftsmc-pin sweep SCENARIO``: run, print a summary, write CSV/JSON and the figure."""
    from datetime import datetime

    sc = load_scenario(args.scenario)
    if args.duration:
        sc = sc.with_duration(args.duration)
    if getattr(args, "band", None):
        sc = replace(sc, band=float(args.band))
    prep = prepare(sc, controllers=args.controller)
    ref0 = prep.system.reference.sample(0.0)
    mode = args.mode
    if mode == "auto":
        mode = "log" if prep.system.kind == "pendulum" else "uniform"
    if mode == "log":
        states = random_initial_states(
            ref0.q,
            ref0.v,
            args.n,
            seed=args.seed,
            min_error=args.min_error,
            max_error=args.max_error,
        )
    else:
        lo, hi = (
            prep.system.robot.position_limits
            if prep.system.robot is not None
            else (np.full(1, -np.pi), np.full(1, np.pi))
        )
        lo = np.where(np.isfinite(lo), lo, -np.pi)
        hi = np.where(np.isfinite(hi), hi, np.pi)
        states = uniform_initial_states(lo, hi, args.n, seed=args.seed)
    names = list(prep.controllers)
    print(
        f"ftsmc-pin sweep: {sc.name}, {len(states)} initial states ({mode}) x "
        f"{len(names)} controllers"
    )
    interrupted = False
    reporter = Reporter(quiet=getattr(args, "quiet", False))
    bar = reporter.sweep_bar(len(states) * len(names))
    try:
        records = run_sweep(sc, states, controllers=names, workers=args.workers, progress=bar)
    except SweepInterrupted as exc:
        records, interrupted = exc.records, True
        print(f"ftsmc-pin sweep: interrupted; keeping the {len(records)} runs completed")
        if not records:
            return 130
    finally:
        bar.close()
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"sweep-{sc.name}-{stamp}"
    with reporter.writing("sweep.csv, sweep.json"):
        written = write_records(records, out)
    summary = summarize(records)
    bound = _t_bound(prep)
    summary_path = out / "summary.json"
    summary_path.write_text(strict_json({"bound_s": bound, "controllers": summary}, indent=2))
    written.append(summary_path)
    from .plots import plot_sweep

    with reporter.writing("sweep_settling_time.png"):
        written += plot_sweep([asdict(r) for r in records], out, bound=bound)
    for name, s in summary.items():
        print(
            f"  {name:<16} converged {s['converged']}/{s['runs']}, settling median "
            f"{s['settling_median_s']:.3g} s, max {s['settling_max_s']:.3g} s, "
            f"corr(T, log e0) = {s['corr_settling_log_error']:.2f}"
        )
    if bound is not None:
        print(f"  T' bound of the FTSMC's reaching law (Eq. 24 or Eq. 41 + T'_s): {bound:.3g} s")
    print(f"wrote {len(written)} files into {out}")
    return 130 if interrupted else 0


def _t_bound(prep) -> float | None:
    for ctrl in prep.controllers.values():
        bound = getattr(ctrl, "t_bound", None)
        if bound is not None:
            return float(bound)
    return None
