"""The PNG writers: each ``plot_*`` writes its figures into a folder and returns the paths;
`plot_all` writes every figure of a run."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any, Literal

from ..errors import InvalidParameter
from ..result import Result
from .cases import initial_conditions_figure, sweep_figure
from .disturbance import disturbance_figure, has_observer
from .parallel import FigureBatch, FigureJob
from .style import (
    ARM_STYLE,
    PENDULUM_STYLE,
    SWEEP_X_LABEL,
    PlotStyle,
    _safe_name,
    _save,
    _series_of,
)
from .torque import overlay_figure, torque_figure, torque_panels_figure
from .tracking import error_figure, tracking_figure


def _job(build, path: Path, style: PlotStyle) -> FigureJob:
    """A figure to write as ``path`` at the style's dpi (a
    [`FigureJob`][ftsmc_pin.plots.parallel.FigureJob])."""
    return FigureJob(build, path, partial(_save, style=style))


def _run(jobs: Sequence[FigureJob]) -> list[Path]:
    return [job.run() for job in jobs]


def _tracking_jobs(results, out: Path, style: PlotStyle) -> list[FigureJob]:
    return [
        _job(partial(tracking_figure, results, q, style=style), out / f"tracking_{q}.png", style)
        for q in ("position", "velocity")
    ]


def plot_tracking(
    results: Sequence[Result], out: str | Path, *, style: PlotStyle | None = None
) -> list[Path]:
    """Write ``tracking_position.png`` and ``tracking_velocity.png`` (Fig. 2, 4, 10)."""
    return _run(_tracking_jobs(results, Path(out), style or ARM_STYLE))


def _error_jobs(results, out: Path, band, velocity_band, markers, style) -> list[FigureJob]:
    return [
        _job(
            partial(error_figure, results, q, band=b, markers=markers, style=style),
            out / f"error_{q}.png",
            style,
        )
        for q, b in (("position", band), ("velocity", velocity_band))
    ]


def plot_errors(
    results: Sequence[Result],
    out: str | Path,
    *,
    band: float | None = 1e-3,
    velocity_band: float | None = None,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``error_position.png`` and ``error_velocity.png`` (Fig. 3, 5, 11).

    Args:
        band: settling band on the position log plot [rad] (None: no line).
        velocity_band: settling band on the velocity log plot [rad/s] (None: no line).
        markers: named times [s] drawn as vertical lines (T_Obs, T'...).
    """
    style = style or ARM_STYLE
    return _run(_error_jobs(results, Path(out), band, velocity_band, markers, style))


def _per_result_jobs(results, out: Path, prefix: str, build, keep=None) -> list[FigureJob]:
    """One figure per result (``keep(result)``: which results get one), written as
    ``<prefix>_<controller>.png``; two runs of one controller get the second's index too,
    so that neither file replaces the other. ``build(result)`` is the figure's job builder."""
    jobs, used = [], set()
    for i, r in enumerate(results):
        stem = _safe_name(r.controller)
        if stem in used:
            stem = f"{stem}_{i}"
        used.add(stem)
        if keep is None or keep(r):
            jobs.append(build(r, out / f"{prefix}_{stem}.png"))
    return jobs


def _disturbance_jobs(results, out: Path, markers, style) -> list[FigureJob]:
    _series_of(results, style)

    def build(r: Result, path: Path) -> FigureJob:
        return _job(partial(disturbance_figure, r, markers=markers, style=style), path, style)

    return _per_result_jobs(results, out, "disturbance", build, keep=has_observer)


def plot_disturbance(
    results: Sequence[Result],
    out: str | Path,
    *,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``disturbance_<controller>.png`` for each result with an observer (Fig. 6, 12).

    Results whose d_hat is all NaN (controllers without an observer) are skipped; the list
    is empty when none has one.
    """
    return _run(_disturbance_jobs(results, Path(out), markers, style or ARM_STYLE))


def _torque_jobs(results, out: Path, style: PlotStyle) -> list[FigureJob]:
    _series_of(results, style)

    def build(r: Result, path: Path) -> FigureJob:
        return _job(partial(torque_figure, r, style=style), path, style)

    return _per_result_jobs(results, out, "torque", build)


def plot_torques(
    results: Sequence[Result], out: str | Path, *, style: PlotStyle | None = None
) -> list[Path]:
    """Write ``torque_<controller>.png``, one per controller (Fig. 13, 14)."""
    return _run(_torque_jobs(results, Path(out), style or ARM_STYLE))


def _overlay_jobs(results, out: Path, band, markers, style) -> list[FigureJob]:
    build = partial(overlay_figure, results, band=band, markers=markers, style=style)
    return [_job(build, out / "comparison.png", style)]


def plot_overlay(
    results: Sequence[Result],
    out: str | Path,
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``comparison.png``: every controller's |Ξ1| and τ overlaid."""
    return _run(_overlay_jobs(results, Path(out), band, markers, style or ARM_STYLE))


def _panels_jobs(results, out: Path, markers, style) -> list[FigureJob]:
    build = partial(torque_panels_figure, results, markers=markers, style=style)
    return [_job(build, out / "comparison_torque.png", style)]


def plot_torque_panels(
    results: Sequence[Result],
    out: str | Path,
    *,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``comparison_torque.png``: every controller's τ in its own row of panels."""
    return _run(_panels_jobs(results, Path(out), markers, style or ARM_STYLE))


def _initial_conditions_jobs(results_by_iv, out: Path, band, markers, style) -> list[FigureJob]:
    return [
        _job(
            partial(
                initial_conditions_figure,
                results_by_iv,
                q,
                band=band if q == "position" else None,
                markers=markers,
                style=style,
            ),
            out / f"ic_error_{q}.png",
            style,
        )
        for q in ("position", "velocity")
    ]


def plot_initial_conditions(
    results_by_iv: Mapping[str, Result],
    out: str | Path,
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``ic_error_position.png`` and ``ic_error_velocity.png`` (Fig. 7, 8)."""
    style = style or ARM_STYLE
    return _run(_initial_conditions_jobs(results_by_iv, Path(out), band, markers, style))


def plot_sweep(
    records: Sequence[Any],
    out: str | Path,
    bound: float | None = None,
    *,
    x_label: str = SWEEP_X_LABEL,
    style: PlotStyle | None = None,
    duration: float | None = None,
) -> list[Path]:
    """Write ``sweep_settling_time.png`` (see `sweep_figure`; ``duration``: the runs'
    duration [s], where the "did not settle" crosses are drawn)."""
    style = style or ARM_STYLE
    fig = sweep_figure(records, bound=bound, x_label=x_label, style=style, duration=duration)
    return [_save(fig, Path(out) / "sweep_settling_time.png", style)]


def plot_all(
    results: Sequence[Result],
    out: str | Path,
    kind: Literal["arm", "pendulum"] = "arm",
    markers: Mapping[str, float] | None = None,
    *,
    band: float | None = 1e-3,
    labels: Mapping[str, str] | None = None,
    initial_conditions: Mapping[str, Result] | None = None,
    sweep: Sequence[Any] | None = None,
    sweep_bound: float | None = None,
    workers: int | None = None,
) -> list[Path]:
    """Every figure of one scenario, as the CLI writes them; returns the PNG paths.

    The figures are written by worker processes where there are cores to spare (see
    [`FigureBatch`][ftsmc_pin.plots.parallel.FigureBatch]; ``workers``: how many, 0 for none;
    default: ``FTSMC_PIN_PLOT_WORKERS`` or one per core).

    Args:
        results: one result per controller (the FTSMC first, by convention).
        out: output folder (created).
        kind: ``"arm"`` (Example 2, input τ [N·m]) or ``"pendulum"`` (Example 1, input u [N]).
        markers: named times [s] drawn as vertical lines (T_Obs, T'...).
        band: settling band on the position error plots [rad].
        labels: controller name → legend label, added to `DEFAULT_LABELS`.
        initial_conditions: optional case → result map for Fig. 7–8.
        sweep: optional settling-time sweep records (see `sweep_figure`).
        sweep_bound: the bound T' [s] drawn on the sweep figure.
    """
    jobs = figure_jobs(
        results,
        out,
        kind,
        markers,
        band=band,
        labels=labels,
        initial_conditions=initial_conditions,
        sweep=sweep,
        sweep_bound=sweep_bound,
    )
    with FigureBatch(jobs, workers=workers) as batch:
        return batch.wait()


def figure_jobs(
    results: Sequence[Result],
    out: str | Path,
    kind: Literal["arm", "pendulum"] = "arm",
    markers: Mapping[str, float] | None = None,
    *,
    band: float | None = 1e-3,
    labels: Mapping[str, str] | None = None,
    initial_conditions: Mapping[str, Result] | None = None,
    sweep: Sequence[Any] | None = None,
    sweep_bound: float | None = None,
    style: PlotStyle | None = None,
    prismatic: tuple[bool, ...] = (),
    parts: Literal["all", "own", "shared"] = "all",
) -> list[FigureJob]:
    """The figures [`plot_all`][ftsmc_pin.plots.plot_all] writes, as jobs not yet run (for a
    [`FigureBatch`][ftsmc_pin.plots.parallel.FigureBatch]); the arguments are plot_all's, and
    ``style`` replaces the kind's style; ``prismatic`` (per joint, whether it is prismatic)
    is set on it, for units in m and N. ``parts``: every figure (``"all"``), only those of
    one result each (``"own"``: the disturbance and torque figures, which a run can have
    drawn as soon as its result exists), or only the others (``"shared"``)."""
    if kind not in ("arm", "pendulum"):
        raise InvalidParameter("kind", kind, "use 'arm' (Example 2) or 'pendulum' (Example 1)")
    if parts not in ("all", "own", "shared"):
        raise InvalidParameter("parts", parts, "use 'all', 'own' or 'shared'")
    out = Path(out)
    base = style or (ARM_STYLE if kind == "arm" else PENDULUM_STYLE)
    style = replace(base, labels={**base.labels, **labels}) if labels else base
    if prismatic:
        style = replace(style, prismatic=tuple(prismatic))
    own = parts in ("all", "own")
    shared = parts in ("all", "shared")
    jobs = _tracking_jobs(results, out, style) if shared else []
    if shared:
        jobs += _error_jobs(results, out, band, None, markers, style)
    if own:
        jobs += _disturbance_jobs(results, out, markers, style)
        jobs += _torque_jobs(results, out, style)
    if shared:
        jobs += _overlay_jobs(results, out, band, markers, style)
        jobs += _panels_jobs(results, out, markers, style)
    if initial_conditions and shared:
        jobs += _initial_conditions_jobs(initial_conditions, out, band, markers, style)
    if sweep and shared:
        build = partial(sweep_figure, sweep, bound=sweep_bound, style=style)
        jobs.append(_job(build, out / "sweep_settling_time.png", style))
    return jobs


def task_space_job(results: Sequence[Result], reference: Any, out: str | Path) -> FigureJob:
    """``task_space.png`` (see [`plot_task_space`][ftsmc_pin.plots.task_space.plot_task_space])
    as a job for a [`FigureBatch`][ftsmc_pin.plots.parallel.FigureBatch]."""
    from .task_space import task_space_figure

    build = partial(task_space_figure, results, reference, style=ARM_STYLE)
    return _job(build, Path(out) / "task_space.png", ARM_STYLE)
