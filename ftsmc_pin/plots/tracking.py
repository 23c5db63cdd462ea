"""Tracking and tracking-error figures (Figures 2–5, 10, 11 of the paper)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..errors import InvalidParameter
from ..result import Result
from .style import (
    ARM_STYLE,
    PlotStyle,
    _check_band,
    _clip_to_completed,
    _ensure_log_range,
    _finite,
    _joint_names,
    _legend,
    _mark_assumption1,
    _mark_time_markers,
    _new_figure,
    _plain_ticks,
    _Quantity,
    _Series,
    _series_of,
)


def _tracking_from_series(
    series: Sequence[_Series], quantity: _Quantity, style: PlotStyle, title: str
) -> Figure:
    """Per joint: y (or ẏ) of every series against the reference of the first one."""
    unit_of = style.position_unit_of if quantity == "position" else style.velocity_unit_of
    sym, ref = ("q", "q_des") if quantity == "position" else ("v", "v_des")
    names = _joint_names(series[0].result)
    fig, axes = _new_figure(len(names), 1, style, title)
    reference = series[0].result
    for j, name in enumerate(names):
        ax = axes[j, 0]
        ax.plot(
            reference.t,
            _finite(getattr(reference, ref)[:, j]),
            color="k",
            ls="--",
            lw=1.2,
            label="reference",
        )
        ys = []
        for s in series:
            y = _finite(getattr(s.result, sym)[:, j])
            ys.append(y)
            ax.plot(s.result.t, y, color=s.color, lw=1.1, label=s.label)
        _clip_to_completed(ax, series, ys)
        _mark_assumption1(ax, series)
        ax.set_title(name, fontsize="medium", loc="left", y=1.0)
        label = "position" if quantity == "position" else "velocity"
        ax.set_ylabel(f"{label} [{unit_of(j)}]")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
    _plain_ticks(fig)
    return fig


def tracking_figure(
    results: Sequence[Result],
    quantity: _Quantity = "position",
    *,
    style: PlotStyle | None = None,
) -> Figure:
    """Joint positions q (or velocities v) of every controller against the reference.

    Paper: Fig. 10 (arm), Fig. 2 (pendulum position), Fig. 4 (pendulum velocity). The
    reference drawn is the first result's (all runs of one scenario share it).

    Args:
        results: one result per controller, same robot.
        quantity: ``"position"`` (q vs q_des [rad]) or ``"velocity"`` (v vs v_des [rad/s]).
        style: labels, units and dpi (default `ARM_STYLE`).
    """
    style = style or ARM_STYLE
    if quantity not in ("position", "velocity"):
        raise InvalidParameter("quantity", quantity, "use 'position' or 'velocity'")
    title = "Position tracking" if quantity == "position" else "Velocity tracking"
    return _tracking_from_series(_series_of(results, style), quantity, style, title)


def _error_from_series(
    series: Sequence[_Series],
    quantity: _Quantity,
    style: PlotStyle,
    title: str,
    band: float | None,
    markers: Mapping[str, float] | None,
) -> Figure:
    """Per joint: the error in linear scale (left) and |error| in log scale (right)."""
    if quantity == "position":
        unit_of, sym = style.position_unit_of, r"$\Xi_1 = q - q_{des}$"
        abs_sym = r"$|\Xi_1|$"
    else:
        unit_of, sym = style.velocity_unit_of, r"$\Xi_2 = \dot q - \dot q_{des}$"
        abs_sym = r"$|\Xi_2|$"
    names = _joint_names(series[0].result)
    fig, axes = _new_figure(len(names), 2, style, title)
    for j, name in enumerate(names):
        lin, log = axes[j, 0], axes[j, 1]
        unit = unit_of(j)
        ys = []
        for s in series:
            err = s.result.error if quantity == "position" else s.result.error_rate
            y = _finite(err[:, j])
            ys.append(y)
            lin.plot(s.result.t, y, color=s.color, lw=1.1, label=s.label)
            log.semilogy(s.result.t, np.abs(y), color=s.color, lw=1.1, label=s.label)
        _clip_to_completed(lin, series, ys)
        _clip_to_completed(log, series, [np.abs(y) for y in ys])
        _ensure_log_range(log, [np.abs(y) for y in ys])
        lin.axhline(0.0, color="0.6", lw=0.8, label="_nolegend_")
        if band is not None:
            log.axhline(
                band,
                color="0.4",
                ls="--",
                lw=1.0,
                label=f"band {band:g} {style.units_note(quantity)}",
            )
        for ax in (lin, log):
            _mark_time_markers(ax, markers)
            _mark_assumption1(ax, series)
            ax.grid(True, alpha=0.3, which="both" if ax is log else "major")
        lin.set_title(f"{name}", fontsize="medium", loc="left", y=1.0)
        log.set_title(f"{name}, log scale", fontsize="medium", loc="left", y=1.0)
        lin.set_ylabel(f"{sym} [{unit}]")
        log.set_ylabel(f"{abs_sym} [{unit}]")
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
    _plain_ticks(fig)
    return fig


def error_figure(
    results: Sequence[Result],
    quantity: _Quantity = "position",
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> Figure:
    """Tracking error of every controller per joint, linear (left) and log |·| (right).

    Paper: Fig. 11 (arm), Fig. 3 (pendulum, Ξ1 = y − y_des of Eq. 2), Fig. 5 (Ξ2 = ẏ − ẏ_des).

    Args:
        results: one result per controller, same robot.
        quantity: ``"position"`` (Ξ1 [rad]) or ``"velocity"`` (Ξ2 [rad/s]).
        band: settling band drawn as a horizontal line on the log plot [rad] or [rad/s]
            (None: no line).
        markers: named times [s] drawn as vertical lines, e.g. ``{"T_Obs": 4.92}``.
        style: labels, units and dpi (default `ARM_STYLE`).
    """
    style = style or ARM_STYLE
    if quantity not in ("position", "velocity"):
        raise InvalidParameter("quantity", quantity, "use 'position' or 'velocity'")
    _check_band("band", band)
    title = "Position tracking error" if quantity == "position" else "Velocity tracking error"
    return _error_from_series(_series_of(results, style), quantity, style, title, band, markers)
