"""A prepared scenario, its memory estimate, and running one of its controllers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..controllers.base import Controller
from ..errors import InvalidParameter, MemoryBudgetError, ScenarioError
from ..outputs import format_bytes, memory_budget
from ..simulate import ProgressCallback, SimulationOptions, log_bytes, simulate
from .build import System, build_system
from .file import Scenario, _options_dict, _replace, check_log_every, check_timing
from .registry import CONTROLLERS, ControllerSpec, build_controller


@dataclass
class Prepared:
    """A scenario with everything built and validated, ready to simulate."""

    scenario: Scenario
    system: System
    controllers: dict[str, Controller]
    options: SimulationOptions


#: Bytes per logged sample and joint: the arrays of a Result but the time (float64).

#: Working copies beyond the log itself (metrics, the .npz writer, figures) [× log size].
MEMORY_HEADROOM = 2.0


@dataclass(frozen=True)
class LogEstimate:
    """The memory the log of one run needs.

    Attributes:
        samples: logged samples (every ``log_every``-th control period, and t = 0).
        nbytes: bytes of the log arrays [B].
        needed: bytes planned for, with the working copies (``MEMORY_HEADROOM`` × ``nbytes``).
    """

    samples: int
    nbytes: int
    needed: int


def estimate_log(options: SimulationOptions, nv: int, log_every: int = 1) -> LogEstimate:
    """The size of the log of a run of ``options`` on ``nv`` joints, recording every
    ``log_every``-th period."""
    samples = options.n_steps // log_every + 1
    nbytes = log_bytes(nv, samples)
    return LogEstimate(samples=samples, nbytes=nbytes, needed=int(MEMORY_HEADROOM * nbytes))


def check_memory(
    options: SimulationOptions,
    nv: int,
    log_every: int = 1,
    runs: int = 1,
    budget: int | None = None,
) -> LogEstimate:
    """Refuse, before anything is allocated, a run whose log does not fit in memory.

    Args:
        options: the run's options (duration, dt).
        nv: number of joints.
        log_every: periods between two recorded samples.
        runs: runs held in memory at once (a sweep's workers).
        budget: bytes available (default `memory_budget`).

    Raises:
        MemoryBudgetError: the log would not fit; the message names the ``log_every`` that
            would make it fit.
    """
    est = estimate_log(options, nv, log_every)
    budget = memory_budget() if budget is None else budget
    if est.needed * runs <= budget:
        return est
    per_period = est.needed / max(est.samples, 1) * log_every
    k = max(log_every + 1, math.ceil(per_period * options.n_steps * runs / max(budget, 1)))
    times = f"{runs} runs at once × " if runs > 1 else ""
    raise MemoryBudgetError(
        f"the run would log {est.samples} samples ({times}{format_bytes(est.nbytes)}, "
        f"{format_bytes(est.needed * runs)} with working copies) but only "
        f"{format_bytes(budget)} of memory is available: record every k-th period with "
        f"[simulation] log_every = {k} (or --log-every {k}), or shorten the duration"
    )


def duration_error(exc: InvalidParameter) -> ScenarioError:
    """The error of a refused ``--duration`` (``exc``: what the simulation options said),
    naming the option: ``prepare`` and the commands that check it before they read their
    scenario give the same."""
    return ScenarioError(f"--duration: {exc}")


def prepare(
    sc: Scenario,
    controllers: list[str] | None = None,
    duration: float | None = None,
    log_every: int | None = None,
) -> Prepared:
    """Build and validate everything before the first step is simulated.

    Args:
        sc: the scenario.
        controllers: names (or types) of the controllers to run; None = all of the scenario's.
        duration: override of the duration [s].
        log_every: override of ``[simulation] log_every`` (record every k-th period).

    Raises:
        ScenarioError: an invalid scenario (see `parse_scenario`).
        MemoryBudgetError: the log of one run would not fit in memory.
    """
    if duration is not None:
        try:
            sc = sc.with_duration(duration)
        except InvalidParameter as exc:
            raise duration_error(exc) from None
    if log_every is not None:
        sc = _replace(sc, log_every=check_log_every(log_every, "--log-every"))
    check_timing(sc.options)
    specs = list(sc.controllers)
    if controllers:
        chosen = []
        for name in controllers:
            match = [s for s in specs if s.name == name] or [s for s in specs if s.type == name]
            if not match:
                if name in CONTROLLERS:
                    match = [ControllerSpec(type=name, name=name)]
                else:
                    raise ScenarioError(
                        f"unknown controller {name!r}: the scenario has "
                        f"{', '.join(sc.controller_names)}; other types: {', '.join(CONTROLLERS)}"
                    )
            chosen.extend(match)
        specs = chosen
    system = build_system(sc)
    check_memory(sc.options, system.model.nv, sc.log_every)
    ctrls = {s.name: build_controller(s, system.model.nv, sc.options.dt) for s in specs}
    opts = sc.options
    if system.torque_limit is not opts.torque_limit:
        opts = SimulationOptions(**{**_options_dict(opts), "torque_limit": system.torque_limit})
    return Prepared(scenario=sc, system=system, controllers=ctrls, options=opts)


def run_prepared(
    prep: Prepared,
    name: str,
    progress: ProgressCallback | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
):
    """Simulate one controller of a prepared scenario; returns its Result."""
    system = prep.system
    ctrl = prep.controllers[name]
    extra = {"scenario_path": str(prep.scenario.path) if prep.scenario.path else None}
    if system.robot is not None:
        extra["robot"] = system.robot.name
    extra["kind"] = system.kind
    if system.plant_note is not None:  # what the plant is: never a silent "no model error"
        extra["plant_note"] = system.plant_note
        extra["perturbation"] = (
            None if system.perturbation is None else system.perturbation.to_dict()
        )
    extra["t_bound"] = ctrl.t_bound
    changes: dict[str, Any] = {
        "extra": extra,
        "log_every": prep.scenario.log_every,
        "band": prep.scenario.band,
        "observer_band": prep.scenario.observer_band,
    }
    opts = SimulationOptions(**{**_options_dict(prep.options), **changes})
    result = simulate(
        system.plant,
        system.model,
        ctrl,
        system.reference,
        system.q0 if q0 is None else q0,
        system.v0 if v0 is None else v0,
        opts,
        disturbance=system.disturbance,
        progress=progress,
        scenario=prep.scenario.name,
        joint_names=system.joint_names,
    )
    from ..reference.task_space import TaskSpaceReference

    if isinstance(system.reference, TaskSpaceReference):  # the end effector's error, in mm
        result.meta["task_space"] = system.reference.run_summary(
            result.t, result.q, prep.options.duration
        )
    return result
