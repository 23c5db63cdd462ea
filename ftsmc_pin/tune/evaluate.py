"""Evaluating a trial: its gains on the nominal scenario and on the campaign's draws.

A trial runs one controller with its gains on the nominal scenario (what ``best.toml``
reproduces) and on draws 0 … ``draws``−1 of the scenario's ``[campaign]`` with the study's
seed, so every trial sees the same draws. Each run is one task, a module-level function of a
picklable record, so a local process pool and a Dask cluster run it alike; the driver scores a
trial once all its runs are back.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..campaign.spec import Campaign, draw_values, scenario_of_draw
from ..errors import ScenarioError
from ..metrics import Metrics, metrics_or_not
from ..scenario import Prepared, Scenario, build_controller, prepare, run_prepared
from ..scenario.overrides import apply_overrides, parse_overridden
from .spec import CAPABILITY, LIMIT, TuneSpec

#: The index of a trial's nominal run (the draws are 0 … draws−1).
NOMINAL = -1

#: The constraint that no run of a trial diverged (its value: the runs that did not complete).
DIVERGED = "diverged_runs"


@dataclass(frozen=True)
class RunTask:
    """One run of a trial.

    Attributes:
        trial: the trial's number.
        data: the raw scenario with the trial's gains written in (no [tune], no [campaign]).
        path: the scenario's file (relative paths are read from its folder), or None.
        campaign: the campaign whose draws the trial runs on (None: nominal only).
        seed: seed of the draws.
        index: the draw (``NOMINAL``: the nominal scenario).
        controller: the controller's name.
    """

    trial: int
    data: Mapping[str, Any]
    path: Path | None
    campaign: Campaign | None
    seed: int
    index: int
    controller: str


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
        sim_wall_s: wall time of the simulation itself [s].
        run_wall_s: wall time of the whole run: its scenario, plant and controller built, the
            simulation, the metrics [s].
        t_bound: the law's proven settling-time bound for these gains [s] (None: none).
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


def scenario_of_task(task: RunTask) -> Scenario:
    """The validated scenario of one run."""
    if task.index == NOMINAL:
        return parse_overridden(task.data, task.path, [])
    if task.campaign is None:
        raise ScenarioError("a draw of a trial needs the scenario's [campaign]")
    campaign = replace(task.campaign, data=task.data)
    values = draw_values(campaign, task.seed, task.index)
    return scenario_of_draw(campaign, values, task.index)


#: Built systems (model, plant, reference, τ_d) kept per process, at most this many: every
#: trial runs on the same draws, and a draw's system does not depend on the gains.
SYSTEM_CACHE_SIZE = 64

_systems: OrderedDict[str, tuple[Any, Any]] = OrderedDict()


def _system_key(task: RunTask) -> str:
    """What a run's system depends on: the scenario without its controllers, the draw."""
    rest = {k: v for k, v in task.data.items() if k != "controllers"}
    variables = task.campaign.variables if task.campaign is not None else None
    text = repr((sorted(rest.items(), key=str), str(task.path), variables, task.seed, task.index))
    return hashlib.sha256(text.encode()).hexdigest()


def prepare_task(task: RunTask) -> tuple[Scenario, Prepared]:
    """The validated scenario of a run and its prepared controller, on the system built for
    the same draw by an earlier trial in this process when there is one (a draw's model,
    plant and reference are the same for every trial; only the controller's gains differ)."""
    sc = scenario_of_task(task)
    key = _system_key(task)
    built = _systems.get(key)
    if built is None:
        prep = prepare(sc, controllers=[task.controller])
        _systems[key] = (prep.system, prep.options)
        while len(_systems) > SYSTEM_CACHE_SIZE:
            _systems.popitem(last=False)
        return sc, prep
    _systems.move_to_end(key)
    system, options = built
    spec = next(s for s in sc.controllers if s.name == task.controller)
    controller = build_controller(spec, system.model.nv, sc.options.dt)
    return sc, Prepared(scenario=sc, system=system, controllers={spec.name: controller},
                        options=options)  # fmt: skip


def _value(x: Any) -> float:
    return math.inf if x is None else float(x)


def run_task(task: RunTask) -> RunOutcome:
    """Run one run of a trial and measure it (module level: it pickles to any executor).

    Raises:
        KeyboardInterrupt: the run was interrupted.
    """
    from .spec import metric_names

    start = time.perf_counter()
    sc, prep = prepare_task(task)
    result = run_prepared(prep, task.controller)
    if result.status == "interrupted":
        raise KeyboardInterrupt
    m = metrics_or_not(result, sc.band, sc.observer_band)
    values = {n: (_value(getattr(m, n)) if isinstance(m, Metrics) else math.inf)
              for n in metric_names()}  # fmt: skip
    tau = np.asarray(result.tau_cmd, dtype=float)
    peak = tuple(float(x) for x in np.max(np.abs(tau), axis=0)) if len(tau) else ()
    limit = prep.options.torque_limit
    if limit is not None:
        limit = tuple(float(x) for x in np.broadcast_to(np.asarray(limit, float), (len(peak),)))
    bound = prep.controllers[task.controller].t_bound
    return RunOutcome(
        trial=task.trial,
        index=task.index,
        status=result.status,
        message="" if result.completed else str(result.message),
        metrics=values,
        torque_peak=peak,
        torque_limit=limit,
        sim_wall_s=float(result.wall_time),
        run_wall_s=time.perf_counter() - start,
        t_bound=None if bound is None else float(bound),
    )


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
        sim_wall_s: simulation wall time of all its runs [s].
        run_wall_s: wall time of all its runs, each built and measured [s].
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
    )


def trial_tasks(
    trial: int,
    data: Mapping[str, Any],
    path: Path | None,
    campaign: Campaign | None,
    assignments: Sequence[str],
    controller: str,
    seed: int,
    draws: int,
    nominal: bool = True,
) -> list[RunTask]:
    """The runs of one trial: the nominal one (if ``nominal``), then draws 0 … draws−1."""
    with_gains = apply_overrides(data, assignments)
    indices = ([NOMINAL] if nominal else []) + list(range(draws))
    return [RunTask(trial, with_gains, path, campaign, seed, k, controller) for k in indices]
