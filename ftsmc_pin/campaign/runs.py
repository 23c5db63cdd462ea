"""Running a campaign: one draw per task, through any Executor, keeping only metrics.

A task is one draw: its scenario is built through the validated reader, every controller runs
on it, and the task returns one `CampaignRecord` per
controller (metrics only: the run's log is dropped as soon as it is measured, so memory stays
flat in the number of draws). A draw is a pure function of (seed, index), so the records do not
depend on where or in which order the tasks run.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import CampaignInterrupted, FtsmcError, SweepError
from ..outputs import strict_json
from ..pool import run_tasks
from ..scenario import check_memory, prepare, run_prepared
from .spec import Campaign, draw_error, draw_values, scenario_of_draw

#: Most draws one campaign accepts (its records stay in memory, about 1 kB each).
MAX_DRAWS = 1_000_000

#: Times the local pool is started again after a worker died, before the campaign gives up
#: (a draw that kills its worker every time must not loop forever).
MAX_POOL_RESTARTS = 3

#: The metrics a record keeps, all floats (NaN: not reached, or does not apply).
METRIC_FIELDS = (
    "settling_time_s",
    "settling_inconclusive_s",
    "rms_error_rad",
    "max_error_rad",
    "max_torque_nm",
    "chattering",
    "saturated_fraction",
    "t_bound_s",
    "simulated_time_s",
)


@dataclass(frozen=True)
class CampaignRecord:
    """The metrics of one controller on one draw of a campaign (no trajectory).

    Attributes:
        index: the draw's index k.
        controller: the controller's name.
        values: the drawn value of each campaign key (TOML values: floats, lists, strings).
        status: completed / diverged.
        settling_time_s: first time after which max |Ξ1| stays in the band [s]; NaN if never
            (or too late in the run to tell: ``settling_inconclusive_s``).
        settling_inconclusive_s: the entry into the band when it came too late to count [s].
        rms_error_rad: RMS of Ξ1 over t ≥ T/2 [rad] (NaN if the run did not complete).
        max_error_rad: max |Ξ1| over t ≥ T/2 [rad].
        max_torque_nm: max |τ| over the run [N·m].
        chattering: total variation of τ per second, whole run [N·m/s].
        saturated_fraction: fraction of periods with a saturated joint.
        t_bound_s: the settling-time bound the law proves for its gains [s] (NaN: none).
        simulated_time_s: the time the run reached [s].
        message: why a run did not complete ("" if it did).
    """

    index: int
    controller: str
    values: Mapping[str, Any]
    status: str
    settling_time_s: float
    settling_inconclusive_s: float
    rms_error_rad: float
    max_error_rad: float
    max_torque_nm: float
    chattering: float
    saturated_fraction: float
    t_bound_s: float
    simulated_time_s: float
    message: str = ""

    @property
    def settled(self) -> bool:
        """Whether the run settled."""
        return math.isfinite(self.settling_time_s)

    @property
    def within_bound(self) -> bool | None:
        """Whether it settled no later than the proven bound: None where the law proves none,
        or where a run that has not settled yet ended before the bound (too short to tell); a
        run that did not complete is not within it."""
        if not math.isfinite(self.t_bound_s):
            return None
        if self.settled:
            return self.settling_time_s <= self.t_bound_s
        if self.status == "completed" and self.simulated_time_s < self.t_bound_s:
            return None
        return False

    def to_json(self) -> str:
        """One journal line, strict JSON (NaN written as null)."""
        return strict_json(asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CampaignRecord:
        """A record from its JSON dict (null read back as NaN)."""
        data = dict(data)
        for key in METRIC_FIELDS:
            data[key] = math.nan if data.get(key) is None else float(data[key])
        return cls(**data)


def _nan(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _record(index: int, name: str, values: Mapping[str, Any], result, m, bound) -> CampaignRecord:
    get = (lambda key: _nan(getattr(m, key, None))) if m is not None else (lambda key: math.nan)
    return CampaignRecord(
        index=index,
        controller=name,
        values=dict(values),
        status=result.status,
        settling_time_s=get("settling_time_s"),
        settling_inconclusive_s=get("settling_inconclusive_s"),
        rms_error_rad=get("rms_error_rad"),
        max_error_rad=get("max_error_rad"),
        max_torque_nm=get("max_torque_nm"),
        chattering=get("chattering"),
        saturated_fraction=get("saturated_fraction"),
        t_bound_s=_nan(bound),
        simulated_time_s=get("simulated_time_s"),
        message="" if result.status == "completed" else str(result.message),
    )


@dataclass(frozen=True)
class DrawTask:
    """One task of a campaign: draw ``index`` of ``campaign`` with ``seed``.

    Attributes:
        campaign: the campaign.
        seed: the campaign's seed.
        index: the draw's index.
        controllers: the controllers to run (None: the scenario's).
        duration: duration override [s] (None: the scenario's).
    """

    campaign: Campaign
    seed: int
    index: int
    controllers: tuple[str, ...] | None
    duration: float | None


def run_draw(task: DrawTask) -> list[CampaignRecord]:
    """Run every controller on one draw; module level, so it pickles to any executor.

    Raises:
        ScenarioError: the draw makes the scenario invalid (the message names the draw and
            its key).
        KeyboardInterrupt: a run was interrupted (in-process campaigns).
    """
    from ..metrics import Metrics, metrics_or_not

    campaign = task.campaign
    values = draw_values(campaign, task.seed, task.index)
    sc = scenario_of_draw(campaign, values, task.index, task.duration)
    names = list(task.controllers) if task.controllers else None
    try:
        prep = prepare(sc, controllers=names)
    except FtsmcError as exc:
        raise draw_error(campaign, values, task.index, exc, task.duration, names) from None
    records = []
    for name, ctrl in prep.controllers.items():
        result = run_prepared(prep, name)
        if result.status == "interrupted":  # Ctrl-C stops the campaign: not a result
            raise KeyboardInterrupt
        m = metrics_or_not(result, sc.band, sc.observer_band)
        bound = getattr(ctrl, "t_bound", None)
        records.append(
            _record(task.index, name, values, result, m if isinstance(m, Metrics) else None, bound)
        )
    return records


def check_draw_count(n: object) -> int:
    """``n`` as the number of draws of a campaign (an integer, 1 ≤ n ≤ ``MAX_DRAWS``).

    Raises:
        SweepError: not such an integer.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_DRAWS:
        raise SweepError(
            f"--n must be an integer from 1 to {MAX_DRAWS} (the number of draws), got {n!r}"
        )
    return n


def run_campaign(
    campaign: Campaign,
    n: int,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    executor: Executor | None = None,
    workers: int | None = None,
    *,
    duration: float | None = None,
    done: Collection[int] = (),
    on_draw: Callable[[list[CampaignRecord]], None] | None = None,
) -> list[CampaignRecord]:
    """Run draws 0 … n−1 of a campaign (those not in ``done``).

    Args:
        campaign: the campaign (checked first with
            `check_campaign` by the CLI).
        n: number of draws.
        seed: the campaign's seed.
        controllers: names of the controllers to run; None = the scenario's.
        executor: where to run (e.g. Dask's ``Client.get_executor()``); None = a process pool
            of ``workers`` processes (1: in this process).
        workers: processes of the default pool (default: the CPUs; at most one per draw).
        duration: duration override of every run [s].
        done: indices of draws already run (``--resume``): skipped.
        on_draw: called with the records of each draw as soon as it ends (the CLI journals
            them there), once per draw.

    A worker of the default pool that dies costs the draws it held: the pool is started again
    (at most ``MAX_POOL_RESTARTS`` times) and runs them; a Dask cluster does the same by
    itself.

    Returns:
        The records of the draws run here, ordered by draw, then controller.

    Raises:
        SweepError: a bad n or worker count.
        ScenarioError: a bad draw (named).
        CampaignInterrupted: Ctrl-C or SIGTERM; it holds the records finished.
    """
    n = check_draw_count(n)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):  # fmt: skip
        raise SweepError(f"workers must be an integer >= 1 (or None for all CPUs), got {workers!r}")
    names = tuple(controllers) if controllers else None
    done = set(done)
    todo = [k for k in range(n) if k not in done]
    records: list[CampaignRecord] = []

    finished: set[int] = set()

    def keep(draw: list[CampaignRecord]) -> None:
        if not draw or draw[0].index in finished:  # a draw run twice counts once
            return
        finished.add(draw[0].index)
        if on_draw is not None:
            on_draw(draw)
        records.extend(draw)

    def tasks() -> Iterator[DrawTask]:
        for k in todo:
            if k not in finished:
                yield DrawTask(campaign, seed, k, names, duration)

    def check_first(workers: int) -> None:  # before a local pool: its memory
        first = prepare(
            scenario_of_draw(campaign, draw_values(campaign, seed, 0), 0, duration),
            controllers=list(names) if names else None,
        )
        check_memory(first.options, first.system.model.nv, first.scenario.log_every, workers)

    try:
        run_tasks(
            run_draw,
            tasks,
            keep,
            executor=executor,
            workers=workers,
            count=len(todo),
            before_pool=check_first,
            restarts=MAX_POOL_RESTARTS,
        )
    except KeyboardInterrupt as exc:
        raise CampaignInterrupted(sort_records(records)) from exc
    return sort_records(records)


def sort_records(records: Sequence[CampaignRecord]) -> list[CampaignRecord]:
    """Records by draw index, then in the order their controllers ran (stable)."""
    return sorted(records, key=lambda r: r.index)


def records_from_json(line: str) -> tuple[int, list[CampaignRecord]] | None:
    """A journal line: (draw index, its records), or None for a line cut by a crash."""
    try:
        data = json.loads(line)
        records = [CampaignRecord.from_dict(r) for r in data["records"]]
        return int(data["index"]), records
    except (ValueError, TypeError, KeyError, AttributeError):
        return None


def records_to_json(index: int, records: Sequence[CampaignRecord]) -> str:
    """The journal line of one draw."""
    return strict_json({"index": index, "records": [asdict(r) for r in records]})
