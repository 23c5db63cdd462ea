"""The lumped disturbance D_a against the observer's estimate D̂a (Figures 6, 12)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..errors import InvalidParameter, PlotError
from ..result import Result
from .layout import GridLayout
from .style import (
    ARM_STYLE,
    MAX_JOINT_COLUMNS,
    PlotStyle,
    _ensure_log_range,
    _finite,
    _joint_names,
    _legend,
    _mark_time_markers,
    _plain_ticks,
    _row_height,
    _series_of,
)


def has_observer(result: Result) -> bool:
    """Whether a result carries an observer estimate (D̂a not all NaN)."""
    return bool(result.n_samples) and not bool(np.isnan(result.d_hat).all())


def _zoom_slice(result: Result, samples: int) -> slice:
    """The last ``samples`` finite samples of a run (its steady state, after T_Obs)."""
    n = result.n_samples
    finite = np.flatnonzero(np.all(np.isfinite(result.tau), axis=1))
    end = int(finite[-1]) + 1 if finite.size else n
    return slice(max(0, end - samples), end)


def disturbance_figure(
    result: Result,
    *,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
    zoom_samples: int = 30,
) -> Figure:
    """Lumped disturbance D_a against its estimate D̂a (Eq. 10), a zoom, and the estimation error.

    Paper: Fig. 12 (arm), Fig. 6 (pendulum). Per joint (a column each up to
    `MAX_JOINT_COLUMNS` joints, else a row each, with the three
    panels side by side):

    - top: D_a = q̈ − g(x) − h(x)τ (Eq. 2), thin black, drawn over D̂a, wide and translucent,
      so both stay visible where they chatter together;
    - middle: the last ``zoom_samples`` samples, D_a[k] and D̂a[k] as markers: with the
      finite-difference acceleration D̂a[k] follows D_a one control period late;
    - bottom (log): the same-instant error |D̂a[k] − D_a[k]| and the lagged error
      |D̂a[k] − D_a[k−1]|, the one the observer's own error dynamics (Eq. 14–15, ℓ1|Θ̃1|)
      drive to zero within T_Obs (Eq. 13).

    Args:
        result: a run whose controller has an observer (see `has_observer`).
        markers: named times [s] drawn as vertical lines, e.g. ``{"T_Obs": 4.92}``.
        style: labels, units and dpi (default `ARM_STYLE`).
        zoom_samples: number of samples of the middle row (≥ 2).
    """
    style = style or ARM_STYLE
    (series,) = _series_of([result], style)
    if not has_observer(result):
        raise PlotError(
            f"result of controller {result.controller!r} has no observer estimate "
            "(d_hat is all NaN); filter with has_observer()"
        )
    if not (isinstance(zoom_samples, int) and zoom_samples >= 2):
        raise InvalidParameter("zoom_samples", zoom_samples, "must be an integer >= 2")
    names = _joint_names(result)
    by_row = len(names) > MAX_JOINT_COLUMNS  # many joints: one row per joint, 3 columns
    if by_row:
        height = 0.9 + _row_height(len(names), style) * len(names)
        fig = Figure(figsize=(style.width, height), layout=GridLayout())
        axes = fig.subplots(len(names), 3, squeeze=False, sharex="col").T
    else:
        fig = Figure(figsize=(style.width, 0.9 + style.row_height * 3), layout=GridLayout())
        axes = fig.subplots(3, len(names), squeeze=False)
    fig.suptitle(f"Lumped disturbance and its estimate: {series.label}")
    zoom = _zoom_slice(result, zoom_samples)
    t = result.t
    for j, name in enumerate(names):
        top, mid, bottom = axes[0, j], axes[1, j], axes[2, j]
        unit = style.acceleration_unit_of(j)
        last = not by_row or j == len(names) - 1  # x labels: on the bottom row only
        d_true = _finite(result.d_true[:, j])
        d_hat = _finite(result.d_hat[:, j])
        top.plot(t, d_hat, color=series.color, lw=2.6, alpha=0.45, label=r"$\hat{D}_a$")
        top.plot(t, d_true, color="k", lw=0.6, label=r"$D_a$ (true)")
        top.set_title(name, fontsize="medium" if not by_row else "small", loc="left", y=1.0)
        top.set_ylabel(f"disturbance [{unit}]" if not by_row else f"[{unit}]")
        if zoom.stop - zoom.start >= 2:
            top.axvspan(t[zoom.start], t[zoom.stop - 1], color="0.5", alpha=0.25, lw=0)
            mid.plot(t[zoom], d_true[zoom], "o-", color="k", ms=3.5, lw=0.7, label="_D_a zoom")
            mid.plot(
                t[zoom],
                d_hat[zoom],
                "x--",
                color=series.color,
                ms=6,
                mew=1.5,
                lw=0.7,
                label="_D_hat zoom",
            )
            title = f"zoom, last {zoom.stop - zoom.start} samples"
            mid.set_title(
                f"{title}: ● D_a, × D̂a" if by_row else f"{title} (shaded above): ● D_a, × D̂a",
                fontsize="small",
                loc="left",
                y=1.0,
            )
            mid.xaxis.set_major_locator(MaxNLocator(nbins=3))
        if not by_row:
            mid.set_ylabel(f"disturbance [{unit}]")
        same = np.abs(d_hat - d_true)
        lagged = np.full_like(same, np.nan)
        lagged[1:] = np.abs(d_hat[1:] - d_true[:-1])
        bottom.semilogy(
            t,
            same,
            color=series.color,
            lw=0.8,
            alpha=0.6,
            label=r"$|\hat{D}_a[k] - D_a[k]|$ (same instant)",
        )
        bottom.semilogy(
            t, lagged, color="k", lw=0.8, label=r"$|\hat{D}_a[k] - D_a[k-1]|$ (one period lag)"
        )
        _ensure_log_range(bottom, [same, lagged])
        if by_row:
            bottom.set_title(f"{name}: estimation error", fontsize="small", loc="left", y=1.0)
        else:
            bottom.set_ylabel(f"estimation error [{unit}]")
        if last:
            for ax in (top, mid, bottom):
                ax.set_xlabel("time t [s]")
        for ax in (top, bottom):
            _mark_time_markers(ax, markers)
        for ax in (top, mid, bottom):
            ax.grid(True, alpha=0.3)
    _legend(fig, axes.ravel())
    _plain_ticks(fig)
    return fig
