"""Evaluating a trial: its gains on the nominal scenario and on the campaign's draws.

A trial runs one controller with its gains on the nominal scenario (what ``best.toml``
reproduces) and on draws 0 … ``draws``−1 of the scenario's ``[campaign]`` with the study's
seed, so every trial sees the same draws. A task is a trial's runs, or one worker's share of
them: a module-level function of a picklable record, so a local process pool and a Dask
cluster run it alike; the driver scores a trial once all its runs are back.

Only the gains change from one trial to the next: a worker prepares each draw (its scenario
validated, its model, plant, reference and τ_d built) once and keeps it for every later
trial, and a task builds its controller once for all its runs.
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..campaign.spec import Campaign, draw_values, scenario_of_draw
from ..controllers.base import Controller
from ..errors import ScenarioError
from ..metrics import Metrics, metrics_or_not
from ..scenario import (
    ControllerSpec,
    Prepared,
    Scenario,
    build_controller,
    prepare,
    run_prepared,
)
from ..scenario.overrides import parse_overridden
from .space import SearchSpace
from .spec import CAPABILITY, LIMIT, TuneSpec

#: The index of a trial's nominal run (the draws are 0 … draws−1).
NOMINAL = -1

#: The constraint that no run of a trial diverged (its value: the runs that did not complete).
DIVERGED = "diverged_runs"


@dataclass(frozen=True)
class StudyRuns:
    """What every run of a tuning shares. Each task carries it (a process pool or a Dask
    worker needs nothing else); a worker keeps what it builds from it under ``key``.

    Attributes:
        key: identifies the scenario, its file and its campaign (`study_runs`).
        data: the raw scenario with its own gains (no [tune], no [campaign]).
        path: the scenario's file (relative paths are read from its folder), or None.
        campaign: the campaign whose draws the trials run on (None: nominal runs only).
        space: the tuned controller's search space (where each gain sits in its entry).
    """

    key: str
    data: Mapping[str, Any]
    path: Path | None
    campaign: Campaign | None
    space: SearchSpace

    @property
    def controller(self) -> str:
        """The tuned controller's name."""
        return self.space.controller


def study_runs(
    data: Mapping[str, Any], path: Path | None, campaign: Campaign | None, space: SearchSpace
) -> StudyRuns:
    """The shared part of a tuning's tasks, its key a digest of what a run's scenario and
    system depend on besides the trial's gains: the data, the file, the drawn variables."""
    variables = campaign.variables if campaign is not None else None
    text = repr((sorted(data.items(), key=str), str(path), variables))
    key = hashlib.sha256(text.encode()).hexdigest()
    if campaign is not None:  # one copy of the data in a pickled task
        campaign = replace(campaign, data=data)
    return StudyRuns(key, data, path, campaign, space)


@dataclass(frozen=True)
class TrialTask:
    """Runs of one trial with its gains: all of them, or one worker's share.

    Attributes:
        runs: what every run of the tuning shares.
        trial: the trial's number.
        gains: the trial's gains by name (``{"sliding.theta1": 1.5, ...}``).
        seed: seed of the draws.
        indices: the runs, in order (``NOMINAL``: the nominal scenario; k: draw k).
    """

    runs: StudyRuns
    trial: int
    gains: Mapping[str, Any]
    seed: int
    indices: tuple[int, ...]


@dataclass(frozen=True)
class RunOutcome:
    """The measured values of one run of a trial.

    Attributes:
        trial: the trial's number.
        index: the draw (``NOMINAL``: the nominal run).
        status: completed / diverged.
        message: why it did not complete ("" if it did).
        metrics: every scalar metric; ``inf`` where not reached (never settled).
        torque_peak: max |τ| commanded per joint [N·m].
        torque_limit: the run's torque limit per joint [N·m] (None: none).
        sim_wall_s: wall time of the simulation itself (the simulator's stepping loop) [s].
        run_wall_s: wall time of the whole run: its prepared draw looked up (built by the
            first trial in this process), its controller built (by the first run of a task),
            the simulation, the metrics [s].
        t_bound: the law's proven settling-time bound for these gains [s] (None: none).
        sim_cpu_s: CPU time of the simulator's call (its set-up, the loop and the log) [s].
        run_cpu_s: CPU time of the whole run [s].
    """

    trial: int
    index: int
    status: str
    message: str
    metrics: Mapping[str, float]
    torque_peak: tuple[float, ...]
    torque_limit: tuple[float, ...] | None
    sim_wall_s: float
    run_wall_s: float
    t_bound: float | None
    sim_cpu_s: float = 0.0
    run_cpu_s: float = 0.0


def scenario_of_draw_index(runs: StudyRuns, seed: int, index: int) -> Scenario:
    """The validated scenario of one run with the scenario's own gains: the nominal one
    (``NOMINAL``) or draw ``index`` of ``seed``."""
    if index == NOMINAL:
        return parse_overridden(runs.data, runs.path, [])
    if runs.campaign is None:
        raise ScenarioError("a draw of a trial needs the scenario's [campaign]")
    values = draw_values(runs.campaign, seed, index)
    return scenario_of_draw(runs.campaign, values, index)


#: Prepared runs (scenario, model, plant, reference, τ_d, options) kept per thread, at most
#: this many: every trial runs on the same draws, and only the controller's gains differ from
#: one trial to the next.
SYSTEM_CACHE_SIZE = 64

#: Each thread's prepared runs: a simulation writes into its plant's and model's working
#: data, so two threads (a Dask worker running tasks in threads) never share one.
_local = threading.local()


def prepared_run(runs: StudyRuns, seed: int, index: int) -> Prepared:
    """The prepared run of a draw with the scenario's own gains, built once per thread (the
    scenario validated, the system built, the log's memory checked)."""
    cache: OrderedDict[tuple[str, int, int], Prepared] | None = getattr(_local, "prepared", None)
    if cache is None:
        cache = _local.prepared = OrderedDict()
    key = (runs.key, seed, index)
    prep = cache.get(key)
    if prep is not None:
        cache.move_to_end(key)
        return prep
    prep = prepare(scenario_of_draw_index(runs, seed, index), controllers=[runs.controller])
    cache[key] = prep
    while len(cache) > SYSTEM_CACHE_SIZE:
        cache.popitem(last=False)
    return prep


def trial_entry(runs: StudyRuns, prep: Prepared, gains: Mapping[str, Any]) -> ControllerSpec:
    """The controller's entry of a run with the trial's gains written in (over the draw's
    entry: a campaign may draw keys of the entry that the study does not search)."""
    spec = next(s for s in prep.scenario.controllers if s.name == runs.controller)
    return ControllerSpec(spec.type, spec.name, runs.space.entry(spec.options, gains))


def _value(x: Any) -> float:
    return math.inf if x is None else float(x)


def run_task(task: TrialTask, stop: Callable[[], bool] | None = None) -> tuple[RunOutcome, ...]:
    """Run the runs of a task and measure each (module level: it pickles to any executor).

    The controller is built once for the task's runs whose entries are the same (the
    simulator resets it before each run, `Controller.reset`), on the prepared run of each
    draw (`prepared_run`).

    Args:
        task: the runs.
        stop: asked before each run; True raises KeyboardInterrupt (the command's Ctrl-C).

    Raises:
        KeyboardInterrupt: a run was interrupted, or ``stop`` said so.
    """
    from .spec import metric_names

    runs = task.runs
    names = metric_names()
    out = []
    built: tuple[ControllerSpec, Controller] | None = None
    for index in task.indices:
        if stop is not None and stop():
            raise KeyboardInterrupt
        start, start_cpu = time.perf_counter(), time.process_time()
        base = prepared_run(runs, task.seed, index)
        spec = trial_entry(runs, base, task.gains)
        if built is None or built[0] != spec:
            built = (spec, build_controller(spec, base.system.model.nv, base.options.dt))
        ctrl = built[1]
        prep = replace(base, controllers={spec.name: ctrl})
        sim_cpu = time.process_time()
        result = run_prepared(prep, spec.name)
        sim_cpu = time.process_time() - sim_cpu
        if result.status == "interrupted":
            raise KeyboardInterrupt
        sc = prep.scenario
        m = metrics_or_not(result, sc.band, sc.observer_band)
        values = {n: (_value(getattr(m, n)) if isinstance(m, Metrics) else math.inf)
                  for n in names}  # fmt: skip
        tau = np.asarray(result.tau_cmd, dtype=float)
        peak = tuple(float(x) for x in np.max(np.abs(tau), axis=0)) if len(tau) else ()
        limit = prep.options.torque_limit
        if limit is not None:
            limit = tuple(float(x) for x in np.broadcast_to(np.asarray(limit, float), (len(peak),)))
        bound = ctrl.t_bound
        out.append(RunOutcome(
            trial=task.trial,
            index=index,
            status=result.status,
            message="" if result.completed else str(result.message),
            metrics=values,
            torque_peak=peak,
            torque_limit=limit,
            sim_wall_s=float(result.wall_time),
            run_wall_s=time.perf_counter() - start,
            t_bound=None if bound is None else float(bound),
            sim_cpu_s=sim_cpu,
            run_cpu_s=time.process_time() - start_cpu,
        ))  # fmt: skip
    return tuple(out)


def capabilities(sc: Scenario, controller: str, periods: int = 20) -> dict[str, bool]:
    """Which capability-bound metrics (``CAPABILITY``) a controller has on a scenario,
    probed by a run of a few periods: an observer's estimate, a task-space path, Assumption 1
    monitored."""
    prep = prepare(sc.with_duration(periods * sc.options.dt), controllers=[controller])
    result = run_prepared(prep, controller)
    has = {
        "a disturbance observer": bool(np.any(np.isfinite(result.d_hat))),
        "a task-space reference": "task_space" in result.meta,
        "[simulation] input_gain_floor (Assumption 1 monitored)": (
            result.info.assumption1_violation_times is not None
        ),
    }
    return {metric: has[need] for metric, need in CAPABILITY.items()}


def check_capabilities(spec: TuneSpec, sc: Scenario, controller: str) -> None:
    """Refuse a [tune] table that names a metric the controller does not have.

    Raises:
        ScenarioError: one line naming the key.
    """
    has = capabilities(sc, controller)
    for where, names in (("objectives", spec.objectives), ("constraints", spec.constraints)):
        for name in names:
            if not has.get(name, True):
                raise ScenarioError(
                    f"[tune] {where}: {name} needs {CAPABILITY[name]}, which controller "
                    f"{controller!r} on this scenario does not have"
                )


@dataclass(frozen=True)
class TrialScore:
    """A trial's scores, constraint values and margins.

    Attributes:
        objectives: score of each objective (inf: not reached on some run).
        constraints: Optuna's constraint values (≤ 0: met), by name.
        margins: bound − score of each constrained metric (≥ 0: met).
        nominal: every metric of the nominal run.
        feasible: every constraint met.
        sim_wall_s: simulation wall time of all its runs (the stepping loops) [s].
        run_wall_s: wall time of all its runs, each built and measured [s].
        sim_cpu_s: CPU time of all its runs' simulator calls (each loop and its set-up) [s].
        run_cpu_s: CPU time of all its runs, each built and measured [s].
        t_bound: the law's proven settling-time bound [s] (None: none).
        diverged: runs that did not complete.
    """

    objectives: tuple[float, ...]
    constraints: Mapping[str, float]
    margins: Mapping[str, float]
    nominal: Mapping[str, float]
    feasible: bool
    sim_wall_s: float
    run_wall_s: float
    t_bound: float | None
    diverged: int
    sim_cpu_s: float = 0.0
    run_cpu_s: float = 0.0


def limit_excess(outcomes: Sequence[RunOutcome], where: str) -> float:
    """The largest excess of the commanded torque over the limit, over runs and joints
    [N·m] (≤ 0: within the limit).

    Raises:
        ScenarioError: the scenario has no torque limit.
    """
    worst = -math.inf
    for o in outcomes:
        if o.torque_limit is None:
            raise ScenarioError(
                f'[tune.constraints] {where} = "limit": the scenario sets no torque limit and '
                "the robot's URDF gives none; set [simulation] torque_limit or give a number"
            )
        worst = max(worst, *(p - lim for p, lim in zip(o.torque_peak, o.torque_limit, strict=True)))
    return worst


def score_trial(spec: TuneSpec, outcomes: Sequence[RunOutcome]) -> TrialScore:
    """Score a trial from all its runs: each metric's score over the draws (over the nominal
    run when there are none), the constraints and their margins."""
    nominal = next(o for o in outcomes if o.index == NOMINAL)
    draws = [o for o in outcomes if o.index != NOMINAL] or [nominal]
    objectives = tuple(spec.score_of([o.metrics[n] for o in draws]) for n in spec.objectives)
    constraints: dict[str, float] = {}
    margins: dict[str, float] = {}
    for name, bound in spec.constraints.items():
        if bound == LIMIT:
            excess = limit_excess(draws, name)
            constraints[name], margins[name] = excess, -excess
        else:
            value = spec.score_of([o.metrics[name] for o in draws])
            constraints[name], margins[name] = value - float(bound), float(bound) - value
    diverged = sum(o.status != "completed" for o in outcomes)
    constraints[DIVERGED] = float(diverged)
    return TrialScore(
        objectives=objectives,
        constraints=constraints,
        margins=margins,
        nominal=dict(nominal.metrics),
        feasible=all(v <= 0 for v in constraints.values()),
        sim_wall_s=sum(o.sim_wall_s for o in outcomes),
        run_wall_s=sum(o.run_wall_s for o in outcomes),
        t_bound=nominal.t_bound,
        diverged=diverged,
        sim_cpu_s=sum(o.sim_cpu_s for o in outcomes),
        run_cpu_s=sum(o.run_cpu_s for o in outcomes),
    )


def split(indices: Sequence[int], parts: int) -> list[tuple[int, ...]]:
    """``indices`` in at most ``parts`` consecutive groups of nearly equal size (none empty)."""
    parts = max(1, min(parts, len(indices)))
    size, extra = divmod(len(indices), parts)
    out, at = [], 0
    for k in range(parts):
        n = size + (k < extra)
        out.append(tuple(indices[at : at + n]))
        at += n
    return out


def trial_tasks(
    runs: StudyRuns,
    trial: int,
    gains: Mapping[str, Any],
    seed: int,
    draws: int,
    parts: int = 1,
    nominal: bool = True,
) -> list[TrialTask]:
    """The runs of one trial, the nominal one (if ``nominal``) then draws 0 … draws−1, in
    ``parts`` tasks (one per worker that shares them)."""
    indices = ([NOMINAL] if nominal else []) + list(range(draws))
    return [TrialTask(runs, trial, dict(gains), seed, group) for group in split(indices, parts)]
