"""Run a prepared scenario and write everything a run promises, in one place.

``ftsmc-pin run`` and the example scripts call [`run_and_write`][ftsmc_pin.runner.run_and_write]:
one ``.npz`` per
controller (saved as soon as it is computed, so an interrupted or diverged run keeps what it
has), the extra initial-condition cases, ``metrics.json``, the figures and ``animation.html``,
and, for a robot's default scenario (``--robot``), ``default_scenario.json``.
"""

from __future__ import annotations

import json
import sys
from contextlib import ExitStack, nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from ._warm import ahead
from .errors import FtsmcError, OutputError
from .metrics import (
    Metrics,
    NotMeasured,
    format_metrics_table,  # noqa: F401  (re-exported: examples import it here)
    metrics_or_not,
)
from .outputs import (
    NAME_PATTERN,
    OutputLock,
    atomic_move,
    atomic_write_text,
    critical,
    make_output_dir,
    staging,
    stoppable,
    strict_json,
)
from .progress import Reporter
from .result import Result
from .scenario import Prepared, run_prepared
from .simulate.loop import law_job

if TYPE_CHECKING:
    from .figure_workers import FigurePool


@dataclass
class RunOutput:
    """What [`run_and_write`][ftsmc_pin.runner.run_and_write] produced.

    Attributes:
        out: the output folder.
        results: one result per controller, in the scenario's order.
        metrics: metrics per controller (and per ``controller@case``): typed
            [`Metrics`][ftsmc_pin.metrics.Metrics] records
            ([`NotMeasured`][ftsmc_pin.metrics.NotMeasured]
            for a run stopped before its first sample); ``metrics.json`` holds their dicts.
        cases: results of the extra initial conditions, keyed by their legend label.
        files: every file written.
        interrupted: whether a run was interrupted (Ctrl-C); later runs were skipped.
    """

    out: Path
    results: dict[str, Result] = field(default_factory=dict)
    metrics: dict[str, Metrics | NotMeasured] = field(default_factory=dict)
    cases: dict[str, Result] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    interrupted: bool = False


def _markers(results: dict[str, Result]) -> dict[str, float]:
    """Vertical lines for the figures: T_Obs and the proven bound of the FTSMC run, when
    they fall inside the simulated time (a bound past the end would only stretch the axes)."""
    markers: dict[str, float] = {}
    for res in results.values():
        end = float(res.t[-1]) if res.n_samples else 0.0
        info = res.info
        for value, label in ((info.t_obs, "T_Obs (Eq. 13)"), (info.t_bound, "T' bound")):
            if value and float(value) <= end:
                markers[label] = float(value)
    return markers


#: What a robot's default scenario chose (``ftsmc-pin run --robot``), written beside its
#: results so that the run can be reproduced from a scenario file.
DEFAULTS_FILE = "default_scenario.json"


def _remove_previous_run(out: Path) -> None:
    """Remove the results of an earlier run in ``out`` (the ``.npz`` files its metrics.json
    lists, then that metrics.json, and the default scenario it ran), so the folder never
    mixes two runs. Nothing else is touched; figures are overwritten by the new run."""
    (out / DEFAULTS_FILE).unlink(missing_ok=True)
    metrics_path = out / "metrics.json"
    try:
        previous = json.loads(metrics_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if not isinstance(previous, dict):
        return
    for label in previous:
        if isinstance(label, str) and NAME_PATTERN.fullmatch(label.replace("@", "_")):
            (out / f"{label}.npz").unlink(missing_ok=True)
    metrics_path.unlink(missing_ok=True)


def _metrics_json(metrics: dict[str, Metrics | NotMeasured]) -> str:
    """``metrics.json``: one entry per run, in the order they ran (strict JSON)."""
    return strict_json({label: m.as_dict() for label, m in metrics.items()}, indent=2)


def run_and_write(
    prep: Prepared,
    out: str | Path,
    *,
    plots: bool = True,
    html: bool = True,
    progress: bool = True,
    log: TextIO | None = None,
    figure_workers: FigurePool | None = None,
) -> RunOutput:
    """Simulate every controller of a prepared scenario and write all outputs into ``out``.

    Every file is written atomically. The output folder is locked for the whole call: a second
    process writing the same folder is refused with [`OutputInUse`][ftsmc_pin.errors.OutputInUse].
    Each result is saved as soon as it is computed, together with its entry in
    ``metrics.json``, in a section that SIGINT / SIGTERM cannot cut (under the CLI's
    `SignalGuard`): whenever the process is interrupted, every
    ``.npz`` present loads and ``metrics.json`` lists exactly those ``.npz`` files.

    Args:
        prep: the prepared (validated) scenario.
        out: output folder (created).
        plots: write the PNG figures.
        html: write ``animation.html``.
        progress: show a progress bar per run and a line per output on stderr (only when it
            is a terminal, see `Reporter`).
        log: where warnings go (default stderr).
        figure_workers: the figures' worker processes, started earlier by
            `start_figure_workers` (left open);
            by default they are started here, before the simulation (``ftsmc-pin run``
            starts them earlier, before it reads the scenario).

    Raises:
        OutputError: ``out`` is a file, not writable, or the disk is full.
        OutputInUse: another process is writing into ``out``.
    """
    folder = make_output_dir(out)
    log = log if log is not None else sys.stderr
    with OutputLock(folder):
        return _run_and_write_locked(
            prep, folder, plots=plots, html=html, progress=progress, log=log,
            workers=figure_workers,
        )  # fmt: skip


def start_figure_workers() -> FigurePool:
    """Fork the figures' worker processes now (see
    [`FigurePool`][ftsmc_pin.figure_workers.FigurePool]; none where no core is spare), to
    pass to [`run_and_write`][ftsmc_pin.runner.run_and_write] as ``figure_workers``.

    Started before the scenario is prepared, the workers import matplotlib while it is
    (loading a robot takes about as long), instead of while the run's first results are
    already waiting for them. Close the pool afterwards (it is a context manager)."""
    from .figure_workers import FigurePool

    return FigurePool()


def _run_and_write_locked(
    prep: Prepared,
    folder: Path,
    *,
    plots: bool,
    html: bool,
    progress: bool,
    log: TextIO,
    workers: FigurePool | None,
) -> RunOutput:
    # The figures' worker processes are forked now (unless the caller started them), so that
    # they import matplotlib while the simulation runs (where the machine has cores to spare;
    # see ftsmc_pin.figure_workers).
    own = workers is None and plots  # the pool is started here, and stopped on leaving
    with start_figure_workers() if own else nullcontext(workers) as pool:
        return _simulate_and_write(
            prep, folder, plots=plots, html=html, progress=progress, log=log, pool=pool
        )


def _simulate_and_write(
    prep: Prepared,
    folder: Path,
    *,
    plots: bool,
    html: bool,
    progress: bool,
    log: TextIO,
    pool: FigurePool | None,
) -> RunOutput:
    sc = prep.scenario
    run = RunOutput(out=folder)
    reporter = Reporter(quiet=not progress)
    with critical():
        _remove_previous_run(folder)
        if sc.defaults is not None:  # what the robot's default scenario chose, to reproduce it
            text = json.dumps(sc.defaults.as_dict(), indent=1)
            run.files.append(atomic_write_text(folder / DEFAULTS_FILE, text))

    # While numba compiles (the first run, on a cold cache) a line counts the seconds; it
    # stops at the first simulated step, when everything is compiled.
    from .simulate.loop import to_compile

    ticker = reporter.compiling()
    if to_compile(prep.controllers):
        ticker.start()

    def simulate_one(name: str, label: str, **initial: np.ndarray) -> Result:
        bar = reporter.run_bar(label, before_first=ticker.stop)
        # The run and the writing of its result form one section that a signal cannot cut: a
        # signal ends the simulation at its next progress call (kept as 'interrupted'), the
        # result and its metrics entry are written, then the signal takes effect.
        with critical():
            try:
                res = run_prepared(prep, name, progress=stoppable(bar), **initial)
            finally:
                ticker.stop()
                bar.close()
            if initial:
                res.meta["initial_condition"] = label
            run.files.append(res.save(folder / f"{label}.npz"))
            run.metrics[label] = metrics_or_not(res, sc.band, sc.observer_band)
            atomic_write_text(folder / "metrics.json", _metrics_json(run.metrics))
        if res.status != "completed":
            print(f"  {label}: {res.status}: {res.message} (partial result saved)", file=log)
        run.interrupted = res.status == "interrupted"
        return res

    kind = prep.system.kind
    figure_args = {
        "kind": "pendulum" if kind == "pendulum" else "arm",
        "band": sc.band,
        "prismatic": joint_is_prismatic(prep),
    }
    with ExitStack() as stack:
        figure_tmp: Path | None = None

        def figures_folder() -> Path:
            nonlocal figure_tmp
            if figure_tmp is None:
                figure_tmp = stack.enter_context(staging(folder))
            return figure_tmp

        # The first result's own figures (disturbance, torque) are drawn by the workers while
        # the other runs simulate, when the workers would otherwise wait.
        early, early_markers = None, None
        # The first run compiles the laws of the others too, while a worker compiles the kernel.
        later = [law_job(c) for c in list(prep.controllers.values())[1:]]
        more_runs = len(prep.controllers) > 1 or bool(sc.initial_conditions)
        with ahead([job for job in later if job is not None]):
            for name in prep.controllers:
                res = run.results[name] = simulate_one(name, name)
                if run.interrupted:
                    break
                if early is None and more_runs and plots and pool is not None and pool.workers:
                    if res.n_samples > 0:
                        early_markers = _markers({name: res})
                        early = pool.plan(
                            figures_folder(), results=[res], markers=early_markers,
                            parts="own", **figure_args,
                        )  # fmt: skip
        if sc.initial_conditions and not run.interrupted:
            first = next(iter(prep.controllers))  # Figures 7-8 show the proposed controller
            for label, q0, v0 in sc.initial_conditions:
                res = simulate_one(first, f"{first}@{label}", q0=np.array(q0), v0=np.array(v0))
                # the figure appends q(0) to the label itself
                run.cases[f"{label} (v(0) = {', '.join(f'{x:g}' for x in v0)})"] = res
                if run.interrupted:
                    break
        metrics_path = folder / "metrics.json"
        if not metrics_path.is_file():  # no run at all (nothing to list): an empty table
            atomic_write_text(metrics_path, _metrics_json(run.metrics))
        run.files.append(metrics_path)
        results = [r for r in run.results.values() if r.n_samples > 0]
        cases = {k: r for k, r in run.cases.items() if r.n_samples > 0}
        target = task_space_target(prep, results)
        # The figures are written by the worker processes (where there are cores to spare)
        # while this process writes the animation; each finished file is moved into the folder.
        planned = None
        if plots and results and pool is not None:
            markers = _markers(run.results)
            planned = pool.plan(
                figures_folder(),
                # the first result's early figures stand if the other runs add no marker
                after=early if markers == early_markers else None,
                results=results,
                markers=markers,
                initial_conditions=cases or None,
                **figure_args,
            )
        if html and results:
            from .viewer import export_animation

            try:
                with reporter.writing("animation.html"), staging(folder) as tmp:
                    page = export_animation(
                        results, prep.system.robot, tmp / "animation.html", kind=kind, target=target
                    )
                    run.files.append(atomic_move(page, folder / "animation.html"))
            except OutputError:
                raise
            except FtsmcError as exc:
                print(f"animation not written: {exc}", file=log)
        if planned is not None and figure_tmp is not None:
            with reporter.writing("figures"):
                written = planned.wait()
                if target is not None:  # a task-space reference: commanded vs followed path
                    from .plots.writers import task_space_job

                    written.append(task_space_job(results, prep.system.reference, figure_tmp).run())
            run.files += [atomic_move(p, folder / p.relative_to(figure_tmp)) for p in written]
    return run


#: Pinocchio's names of the prismatic joint models (``JointModel.shortname()``).
_PRISMATIC_JOINTS = frozenset(
    {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
)


def joint_is_prismatic(prep: Prepared) -> tuple[bool, ...]:
    """Per controlled joint, in the results' order, whether it is prismatic (read from the
    prepared robot's Pinocchio model; empty for the pendulum, which has no robot)."""
    robot = getattr(prep.system, "robot", None)
    model = getattr(robot, "model", None)
    if model is None:
        return ()
    kinds = {
        name: joint.shortname() in _PRISMATIC_JOINTS
        for name, joint in zip(model.names[1:], model.joints[1:], strict=True)
    }
    names = getattr(robot, "joint_names", None) or tuple(model.names[1:])
    return tuple(kinds.get(name, False) for name in names)


def plot_style(prep: Prepared):
    """The figures' style of a prepared scenario: Example 1's (an input force u [N]) for the
    pendulum, else the arm's with each joint's type, so that prismatic joints are drawn in m
    and N."""
    from .plots.style import ARM_STYLE, PENDULUM_STYLE

    if prep.system.kind == "pendulum":
        return PENDULUM_STYLE
    return replace(ARM_STYLE, prismatic=joint_is_prismatic(prep))


def task_space_target(prep: Prepared, results: list[Result]) -> np.ndarray | None:
    """The commanded end-effector path (N, 3) [m] at the first run's sample times, when the
    scenario's reference is a task-space path (else None): the line the viewer draws."""
    from .reference.task_space import TaskSpaceReference

    reference = prep.system.reference
    if not isinstance(reference, TaskSpaceReference) or not results:
        return None
    longest = max(results, key=lambda r: r.n_samples)
    return reference.target_positions(longest.t)
