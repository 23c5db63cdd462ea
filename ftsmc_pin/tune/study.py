"""The Optuna study of a tuning: ask, evaluate on the campaign's executor, tell.

The study lives in ``DIR/study.db`` (SQLite): ``--trials N`` is its total of finished trials, so
the same command run again after an interrupt finishes the same study, and a larger N extends
it. Trial 0 is the scenario's own gains (enqueued). The driver asks trials as workers free
up, submits each trial's runs to the executor (a local process pool or a Dask cluster) as one
task per worker, keeping one task queued per worker (`ftsmc_pin.pool.run_tasks`, which starts,
feeds and stops the pool of the campaign and the sweep too), and tells a trial once all its
runs are back: only the driver writes the database (each finished trial in one transaction,
`TuneStudy`). The spec is told as Optuna constraints (``Trial.set_constraint``: ≤ 0 is met),
never as a penalty.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from ..campaign.spec import Campaign, campaign_from_data
from ..errors import ScenarioError, UsageError
from ..pool import TASKS_PER_WORKER, run_tasks
from ..scenario import Scenario, prepare
from ..scenario.overrides import parse_overridden, read_scenario_data
from .evaluate import (
    RunOutcome,
    StudyRuns,
    TrialScore,
    TrialTask,
    check_capabilities,
    run_task,
    score_trial,
    study_runs,
    trial_tasks,
)
from .space import SearchSpace, build_space
from .spec import LIMIT, TUNE_TABLE, TuneSpec, parse_tune

#: The study database in the output folder.
STUDY_FILE = "study.db"

#: Most trials one study accepts.
MAX_TRIALS = 100_000

#: The trial user attribute the driver writes when it tells a trial (one write: each is a
#: database commit), a dict of the keys below.
ATTR_RESULT = "tune"
KEY_GAINS = "gains"  # the gains evaluated (the law's admissible point), by gain name
KEY_REPAIRED = "repaired"  # why the law refused the sampled point ("" if it did not)
KEY_KEPT = "segment_kept"  # fraction of the segment from trial 0 kept by the repair
KEY_NOMINAL = "nominal_metrics"  # every metric of the nominal run (inf written "inf")
KEY_MARGINS = "margins"  # bound − score of each constraint
KEY_SIM_WALL = "sim_wall_s"  # wall time of the trial's simulations [s]
KEY_RUN_WALL = "run_wall_s"  # ... and of its runs, each with its scenario built [s]
KEY_SIM_CPU = "sim_cpu_s"  # CPU time of the trial's simulator calls (loop and set-up) [s]
KEY_RUN_CPU = "run_cpu_s"  # ... and of its runs, each with its scenario built [s]
KEY_BOUND = "t_bound_s"  # the law's proven settling-time bound for the gains [s]
#: The user attribute of an enqueued trial saying where its point comes from.
ATTR_ORIGIN = "origin"


@dataclass(frozen=True)
class TuneSetup:
    """Everything a study needs, checked before the first trial.

    Attributes:
        name: the scenario's name.
        path: the scenario file.
        data: the raw scenario without ``[tune]`` and ``[campaign]``.
        raw: the raw scenario as read (with both tables).
        campaign: the scenario's campaign (None: nominal runs only).
        spec: the ``[tune]`` table.
        space: the controller's search space.
        scenario: the nominal scenario.
        digest: identifies the study (the table, the scenario, the controller).
        runs: what every task of the study carries (`study_runs`).
    """

    name: str
    path: Path | None
    data: Mapping[str, Any]
    raw: Mapping[str, Any]
    campaign: Campaign | None
    spec: TuneSpec
    space: SearchSpace
    scenario: Scenario
    digest: str
    runs: StudyRuns

    @property
    def controller(self) -> str:
        """The tuned controller's name."""
        return self.space.controller

    @property
    def study_name(self) -> str:
        """The study's name in the database."""
        return f"{self.name}-{self.controller}"

    def tasks(
        self, trial: int, gains: Mapping[str, Any], seed: int | None = None,
        draws: int | None = None, parts: int = 1,
    ) -> list[TrialTask]:  # fmt: skip
        """The runs of one trial with ``gains`` (default: the study's draws and seed), in
        ``parts`` tasks."""
        return trial_tasks(
            self.runs, trial, gains, self.spec.seed if seed is None else seed,
            self.spec.draws if draws is None else draws, parts,
        )  # fmt: skip


def setup_from_data(raw: Mapping[str, Any], path: Path | None, controller: str) -> TuneSetup:
    """Read and check a tuning scenario for one controller.

    Raises:
        ScenarioError: a bad ``[tune]`` or ``[campaign]`` table, an unknown controller, a
            metric the controller does not have (one line naming the key).
    """
    where = f"{path.name}: " if path is not None else ""
    try:
        has_campaign = "campaign" in raw
        spec = parse_tune(raw, has_campaign)
        base = {k: v for k, v in raw.items() if k != TUNE_TABLE}
        campaign = campaign_from_data(base, path) if has_campaign else None
        data = {k: v for k, v in base.items() if k != "campaign"}
        sc = parse_overridden(data, path, [])
        names = sc.controller_names
        if controller not in names:
            raise ScenarioError(
                f"--controller {controller!r}: the scenario's controllers are {', '.join(names)}"
            )
        unknown = [k for k in spec.gains if k not in names]
        if unknown:
            raise ScenarioError(
                f"[tune.gains] {unknown[0]!r} is not a controller of the scenario "
                f"({', '.join(names)})"
            )
        prep = prepare(sc.with_duration(sc.options.dt), controllers=[controller])
        limited = [n for n, b in spec.constraints.items() if b == LIMIT]
        if limited and prep.options.torque_limit is None:
            raise ScenarioError(
                f'[tune.constraints] {limited[0]} = "limit": the scenario sets no torque limit '
                "and the robot's URDF gives none; set [simulation] torque_limit or give a number"
            )
        ctrl_spec = next(s for s in sc.controllers if s.name == controller)
        space = build_space(
            ctrl_spec, prep.controllers[controller], prep.system.model.nv, sc.options.dt,
            spec.gains.get(controller), campaign.keys if campaign is not None else (),
        )  # fmt: skip
        check_capabilities(spec, sc, controller)
    except ScenarioError as exc:
        message = str(exc)
        raise ScenarioError(message if message.startswith(where) else where + message) from None
    digest = spec.digest(repr(sorted(data.items(), key=str)), controller,
                         repr(campaign.variables if campaign else None))  # fmt: skip
    runs = study_runs(data, path, campaign, space)
    return TuneSetup(sc.name, path, data, raw, campaign, spec, space, sc, digest, runs)


def read_setup(name_or_path: str | Path, controller: str) -> TuneSetup:
    """`setup_from_data` of a scenario file or a
    shipped scenario's name."""
    path, raw = read_scenario_data(name_or_path)
    return setup_from_data(raw, path, controller)


def _sampler(spec: TuneSpec):
    import optuna

    if spec.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=spec.sampler_seed)
    return optuna.samplers.TPESampler(seed=spec.sampler_seed, multivariate=True)


def study_storage(path: Path):
    """Optuna's RDB storage of the SQLite file ``path``, in write-ahead-log mode with normal
    synchronization: a commit does not wait for the disk (each of a trial's parameters and
    attributes is one), and the file stays consistent whatever stops the process; a power
    loss may cost the last trials told, which a rerun evaluates again."""
    import sqlite3

    import optuna

    file = str(path.resolve())

    def connect() -> sqlite3.Connection:
        connection = sqlite3.connect(file, check_same_thread=False)
        connection.execute("PRAGMA journal_mode=WAL")
        connection.execute("PRAGMA synchronous=NORMAL")
        return connection

    return optuna.storages.RDBStorage(f"sqlite:///{file}", engine_kwargs={"creator": connect})


@dataclass
class TuneStudy:
    """A tuning's study: its record in ``DIR/study.db`` and the copy the sampler works on.

    The sampler asks and is told in memory (``live``); each finished trial is then written to
    the SQLite study (``record``) in one transaction, in the order the trials were asked, so
    the two number their trials alike and the record holds finished trials only (an
    interrupt loses the trials in flight, which a rerun asks again). Writing every parameter
    and attribute as it is set costs about ten times as much (one commit each).

    Attributes:
        record: the Optuna study of ``DIR/study.db`` (what ``optuna.load_study`` and
            ``optuna-dashboard`` read).
        live: the in-memory study the sampler runs on (the record's trials, then the new ones).
        written: trials of ``live`` written to the record (its first ones).
        seconds: the driver's wall time by phase [s], summed over the trials run here:
            ``"sample"`` (the sampler's ask), ``"repair"`` (the law's validation of the
            sampled gains, `SearchSpace.admissible`), ``"tell"`` (scoring, the sampler's
            tell), ``"record"`` (writing study.db).
    """

    record: Any
    live: Any
    written: int
    seconds: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(("sample", "repair", "tell", "record"), 0.0)
    )

    def flush(self) -> int:
        """Write to the record the finished trials that follow its last one, in order;
        returns how many."""
        from optuna.trial import TrialState

        start = time.perf_counter()
        trials = self.live.get_trials(deepcopy=False)
        count = 0
        for t in trials[self.written :]:
            if t.state != TrialState.COMPLETE:
                break
            self.record.add_trial(t)
            self.written += 1
            count += 1
        self.seconds["record"] += time.perf_counter() - start
        return count


def open_study(setup: TuneSetup, out: Path) -> TuneStudy:
    """Create or load the study in ``out/study.db``: a new study starts with trial 0, the
    scenario's gains (enqueued); a study run before goes on from its finished trials.

    Raises:
        UsageError: the database holds a study of another table, scenario or controller.
    """
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    storage = study_storage(out / STUDY_FILE)
    names = optuna.study.get_all_study_names(storage)
    if names and setup.study_name not in names:
        raise UsageError(
            f"{out / STUDY_FILE} holds the study {names[0]!r}, not {setup.study_name!r}: give "
            "another --out for another scenario or controller"
        )
    directions = ["minimize"] * len(setup.spec.objectives)
    record = optuna.create_study(
        storage=storage, study_name=setup.study_name, directions=directions, load_if_exists=True
    )
    digest = record.user_attrs.get("digest")
    if digest is None:
        record.set_user_attr("digest", setup.digest)
        record.set_user_attr("objectives", list(setup.spec.objectives))
        record.set_user_attr("controller", setup.controller)
    elif digest != setup.digest:
        raise UsageError(
            f"{out / STUDY_FILE} holds a study of another [tune] table or scenario: the "
            "trials would not be comparable; give another --out (or remove the folder)"
        )
    live = optuna.create_study(sampler=_sampler(setup.spec), directions=directions)
    done = record.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(done) != len(record.get_trials(deepcopy=False)):
        raise UsageError(
            f"{out / STUDY_FILE} holds trials that did not finish: it was not written by "
            "ftsmc-pin tune; give another --out"
        )
    live.add_trials(done)
    if not done:
        live.enqueue_trial(setup.space.base_point(), user_attrs={ATTR_ORIGIN: "scenario"})
    return TuneStudy(record=record, live=live, written=len(done))


def completed(study: TuneStudy) -> int:
    """Finished trials of a study, as its record holds them."""
    return study.written


@dataclass
class _Pending:
    trial: Any
    expected: int
    asked: dict[str, Any]
    outcomes: list[RunOutcome] = field(default_factory=list)


def _tell(study: TuneStudy, setup: TuneSetup, pending: _Pending) -> tuple[Any, TrialScore]:
    start = time.perf_counter()
    score = score_trial(setup.spec, pending.outcomes)
    trial = pending.trial
    for name, value in score.constraints.items():
        trial.set_constraint(name, value)
    trial.set_user_attr(ATTR_RESULT, {
        **pending.asked,
        KEY_NOMINAL: {k: _json_float(v) for k, v in score.nominal.items()},
        KEY_MARGINS: {k: _json_float(v) for k, v in score.margins.items()},
        KEY_SIM_WALL: score.sim_wall_s,
        KEY_RUN_WALL: score.run_wall_s,
        KEY_SIM_CPU: score.sim_cpu_s,
        KEY_RUN_CPU: score.run_cpu_s,
        KEY_BOUND: score.t_bound,
    })  # fmt: skip
    frozen = study.live.tell(trial, list(score.objectives))
    study.seconds["tell"] += time.perf_counter() - start
    study.flush()
    return frozen, score


def _json_float(x: float) -> float | str:
    """A float as the study's JSON attributes hold it (inf as a string)."""
    return x if math.isfinite(x) else repr(x)


def ask(study: TuneStudy, setup: TuneSetup) -> tuple[Any, dict[str, Any]]:
    """Ask a trial and fix its gains: the law's admissible point for the sampled one.
    Returns the trial and what its result attribute will record of it (the gains first)."""
    start = time.perf_counter()
    trial = study.live.ask(setup.space.distributions())
    sampled = time.perf_counter()
    point, kept, why = setup.space.admissible(trial.params)
    study.seconds["sample"] += sampled - start
    study.seconds["repair"] += time.perf_counter() - sampled
    return trial, {KEY_GAINS: setup.space.gains(point), KEY_REPAIRED: why or "", KEY_KEPT: kept}


def run_trials(
    study: TuneStudy,
    setup: TuneSetup,
    total: int,
    executor: Executor | None = None,
    workers: int = 1,
    on_trial: Callable[[Any, TrialScore], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> int:
    """Run trials until the study holds ``total`` finished ones; returns how many ran here.

    Args:
        study: the study (`open_study`).
        setup: the tuning.
        total: the study's total of finished trials.
        executor: where the runs go (a Dask cluster's executor); None: a local pool of
            ``workers`` processes (1: this process).
        workers: local processes (or the cluster's workers: a trial's runs are split into
            one task per worker, `TASKS_PER_WORKER` tasks kept in flight per worker, one
            running and one queued: a worker never waits for the driver to ask the next
            trial).
        on_trial: called with each trial told and its score.
        stop: asked between runs (with a pool: as each task's results arrive); True stops
            the study as Ctrl-C does (the command's Ctrl-C handler sets it, so that the
            interrupt is raised here, never inside a library's finalizer where Python would
            drop it).

    Raises:
        KeyboardInterrupt: Ctrl-C; the record keeps every trial finished in order, the
            trials in flight are dropped (a rerun asks again): their tasks not started are
            cancelled, and a local pool is stopped without waiting for the others.
    """
    if isinstance(total, bool) or not isinstance(total, int) or not 1 <= total <= MAX_TRIALS:
        raise UsageError(f"--trials must be an integer from 1 to {MAX_TRIALS}, got {total!r}")
    todo = total - completed(study)
    if todo <= 0:
        return 0
    pending: dict[int, _Pending] = {}
    told = 0
    parts = _parts(executor, workers, max(workers, 1))  # one task per worker sharing them

    def check() -> None:
        if stop is not None and stop():
            raise KeyboardInterrupt

    def tasks() -> Iterator[TrialTask]:
        for _ in range(todo):
            check()
            trial, asked = ask(study, setup)
            share = setup.tasks(trial.number, asked[KEY_GAINS], parts=parts)
            pending[trial.number] = _Pending(trial, sum(len(t.indices) for t in share), asked)
            yield from share

    def keep(outcomes: Sequence[RunOutcome]) -> None:
        nonlocal told
        check()
        p = pending[outcomes[0].trial]
        p.outcomes.extend(outcomes)
        if len(p.outcomes) == p.expected:
            del pending[outcomes[0].trial]
            frozen, score = _tell(study, setup, p)
            told += 1
            if on_trial is not None:
                on_trial(frozen, score)

    # on an exception the trials in flight are dropped: a rerun asks them again
    run_tasks(run_task, tasks, keep, executor=executor, workers=max(workers, 1),
              fn_here=partial(run_task, stop=stop))  # fmt: skip
    return told


def _parts(executor: Executor | None, workers: int, parts: int) -> int:
    """How many tasks a trial's runs are split into: one in this process (no executor, one
    worker: `run_tasks` then runs the tasks here, in order), else ``parts``."""
    return 1 if executor is None and workers <= 1 else parts


def default_workers() -> int:
    """Local processes by default: the CPUs."""
    return os.cpu_count() or 1


def check_workers(workers: object) -> int:
    """``--workers`` as an integer >= 1.

    Raises:
        UsageError: not such an integer.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"--workers must be an integer >= 1, got {workers!r}")
    return workers


def evaluate_gains(
    setup: TuneSetup,
    gains: Mapping[str, Any],
    seed: int,
    draws: int,
    executor: Executor | None = None,
    workers: int = 1,
    stop: Callable[[], bool] | None = None,
) -> list[RunOutcome]:
    """Run gains on the nominal scenario and ``draws`` draws of ``seed`` (the verification
    of the chosen gains); returns the outcomes, nominal first.

    Args:
        stop: asked as in `run_trials` (between runs, or as each task's results arrive);
            True stops the verification as Ctrl-C does.

    Raises:
        KeyboardInterrupt: Ctrl-C or ``stop``; nothing of the verification is kept (the
            study's record is untouched: a rerun verifies again).
    """
    parts = _parts(executor, workers, TASKS_PER_WORKER * max(workers, 1))
    tasks = setup.tasks(-1, gains, seed=seed, draws=draws, parts=parts)
    out: list[RunOutcome] = []

    def keep(outcomes: Sequence[RunOutcome]) -> None:
        if stop is not None and stop():
            raise KeyboardInterrupt
        out.extend(outcomes)

    run_tasks(run_task, lambda: iter(tasks), keep, executor=executor,
              workers=max(workers, 1), fn_here=partial(run_task, stop=stop))  # fmt: skip
    return sorted(out, key=lambda o: o.index)


def trial_gains(trial) -> dict[str, Any]:
    """The gains a finished trial evaluated."""
    return dict(trial.user_attrs[ATTR_RESULT][KEY_GAINS])


def feasible(trial) -> bool:
    """Whether a finished trial met every constraint."""
    values = [v for k, v in trial.system_attrs.items() if k.startswith("constraints:")]
    return all(v <= 0 for v in values)


def violation(trial) -> float:
    """Sum of a trial's positive constraint values (0: feasible)."""
    values = [v for k, v in trial.system_attrs.items() if k.startswith("constraints:")]
    return float(sum(max(v, 0.0) for v in values))


def choose(study, spec: TuneSpec) -> tuple[Any, list[Any]]:
    """The trial whose gains become best.toml, and the feasible Pareto front (the best
    feasible trials; empty if none met the spec, then the least violating trial is chosen).
    """
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not trials:
        raise UsageError("the study holds no finished trial")
    front = [t for t in study.best_trials if feasible(t)]
    if not front:
        return min(trials, key=lambda t: (violation(t), t.number)), []
    k = len(spec.objectives)
    if spec.choose != "balanced":
        i = spec.objectives.index(spec.choose)
        return min(front, key=lambda t: (t.values[i], t.number)), front
    lows = [min(t.values[i] for t in front) for i in range(k)]
    highs = [max(t.values[i] for t in front) for i in range(k)]

    def distance(t) -> float:
        return math.fsum(
            ((t.values[i] - lows[i]) / (highs[i] - lows[i])) ** 2
            for i in range(k)
            if highs[i] > lows[i]
        )

    return min(front, key=lambda t: (distance(t), t.number)), front


__all__: Sequence[str] = (
    "TuneSetup", "TuneStudy", "choose", "evaluate_gains", "open_study", "read_setup", "run_trials",
    "setup_from_data",
)  # fmt: skip
