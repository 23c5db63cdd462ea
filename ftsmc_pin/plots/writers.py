"""The PNG writers: each ``plot_*`` writes its figures into a folder and returns the paths;
:func:`plot_all` writes every figure of a run."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

from ..errors import InvalidParameter
from ..result import Result
from .cases import initial_conditions_figure, sweep_figure
from .disturbance import disturbance_figure, has_observer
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


def plot_tracking(
    results: Sequence[Result], out: str | Path, *, style: PlotStyle | None = None
) -> list[Path]:
    """Write ``tracking_position.png`` and ``tracking_velocity.png`` (Fig. 2, 4, 10)."""
    style = style or ARM_STYLE
    out = Path(out)
    return [
        _save(tracking_figure(results, q, style=style), out / f"tracking_{q}.png", style)
        for q in ("position", "velocity")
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
    out = Path(out)
    pos = error_figure(results, "position", band=band, markers=markers, style=style)
    vel = error_figure(results, "velocity", band=velocity_band, markers=markers, style=style)
    return [
        _save(pos, out / "error_position.png", style),
        _save(vel, out / "error_velocity.png", style),
    ]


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
    style = style or ARM_STYLE
    out = Path(out)
    _series_of(results, style)
    return [
        _save(
            disturbance_figure(r, markers=markers, style=style),
            out / f"disturbance_{_safe_name(r.controller)}.png",
            style,
        )
        for r in results
        if has_observer(r)
    ]


def plot_torques(
    results: Sequence[Result], out: str | Path, *, style: PlotStyle | None = None
) -> list[Path]:
    """Write ``torque_<controller>.png``, one per controller (Fig. 13, 14)."""
    style = style or ARM_STYLE
    out = Path(out)
    _series_of(results, style)
    paths, used = [], set()
    for i, r in enumerate(results):
        stem = _safe_name(r.controller)
        if stem in used:  # two runs of one controller: keep both files
            stem = f"{stem}_{i}"
        used.add(stem)
        paths.append(_save(torque_figure(r, style=style), out / f"torque_{stem}.png", style))
    return paths


def plot_overlay(
    results: Sequence[Result],
    out: str | Path,
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``comparison.png``: every controller's |Ξ1| and τ overlaid."""
    style = style or ARM_STYLE
    fig = overlay_figure(results, band=band, markers=markers, style=style)
    return [_save(fig, Path(out) / "comparison.png", style)]


def plot_torque_panels(
    results: Sequence[Result],
    out: str | Path,
    *,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> list[Path]:
    """Write ``comparison_torque.png``: every controller's τ in its own row of panels."""
    style = style or ARM_STYLE
    fig = torque_panels_figure(results, markers=markers, style=style)
    return [_save(fig, Path(out) / "comparison_torque.png", style)]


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
    out = Path(out)
    return [
        _save(
            initial_conditions_figure(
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


def plot_sweep(
    records: Sequence[Any],
    out: str | Path,
    bound: float | None = None,
    *,
    x_label: str = SWEEP_X_LABEL,
    style: PlotStyle | None = None,
    duration: float | None = None,
) -> list[Path]:
    """Write ``sweep_settling_time.png`` (see :func:`sweep_figure`; ``duration``: the runs'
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
) -> list[Path]:
    """Every figure of one scenario, as the CLI writes them; returns the PNG paths.

    Args:
        results: one result per controller (the FTSMC first, by convention).
        out: output folder (created).
        kind: ``"arm"`` (Example 2, input τ [N·m]) or ``"pendulum"`` (Example 1, input u [N]).
        markers: named times [s] drawn as vertical lines (T_Obs, T'...).
        band: settling band on the position error plots [rad].
        labels: controller name → legend label, added to :data:`DEFAULT_LABELS`.
        initial_conditions: optional case → result map for Fig. 7–8.
        sweep: optional settling-time sweep records (see :func:`sweep_figure`).
        sweep_bound: the bound T' [s] drawn on the sweep figure.
    """
    if kind not in ("arm", "pendulum"):
        raise InvalidParameter("kind", kind, "use 'arm' (Example 2) or 'pendulum' (Example 1)")
    base = ARM_STYLE if kind == "arm" else PENDULUM_STYLE
    style = replace(base, labels={**base.labels, **labels}) if labels else base
    paths = plot_tracking(results, out, style=style)
    paths += plot_errors(results, out, band=band, markers=markers, style=style)
    paths += plot_disturbance(results, out, markers=markers, style=style)
    paths += plot_torques(results, out, style=style)
    paths += plot_overlay(results, out, band=band, markers=markers, style=style)
    paths += plot_torque_panels(results, out, markers=markers, style=style)
    if initial_conditions:
        paths += plot_initial_conditions(
            initial_conditions, out, band=band, markers=markers, style=style
        )
    if sweep:
        paths += plot_sweep(sweep, out, sweep_bound, style=style)
    return paths
