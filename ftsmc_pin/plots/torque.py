"""Control-input figures: one controller (Figures 13, 14), all controllers side by side, and
the overlay of every controller's errors and torques; spikes are cut off and written out."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from ..errors import InvalidParameter
from ..interfaces import FloatArray
from ..result import Result
from .disturbance import _zoom_slice
from .layout import GridLayout
from .style import (
    ARM_STYLE,
    BOUND_IN_VIEW,
    MAX_JOINT_COLUMNS,
    PlotStyle,
    _check_band,
    _clip_to_completed,
    _ensure_log_range,
    _finite,
    _joint_names,
    _legend,
    _mark_time_markers,
    _new_figure,
    _plain_ticks,
    _row_height,
    _Series,
    _series_of,
)


def _torque_limit(result: Result) -> FloatArray | None:
    """The symmetric torque limit per joint [N·m] of a run (``info.torque_limit``)."""
    limit = result.info.torque_limit
    if limit is None:
        return None
    lim = np.broadcast_to(np.asarray(limit, dtype=float), (result.nv,))
    return lim if np.all(np.isfinite(lim)) else None


#: Legend label of the torque limit lines (their value per joint is in each panel's title).
LIMIT_LABEL = "torque limit (value in each panel's title)"


def _limit_in_view(limit: float | None, ys: Sequence[FloatArray]) -> bool:
    """Whether the ±limit lines can be drawn without stretching the axis far beyond the data
    (`BOUND_IN_VIEW`)."""
    if limit is None:
        return False
    peaks = [float(np.max(np.abs(y[np.isfinite(y)]))) for y in ys if np.isfinite(y).any()]
    return bool(peaks) and limit <= BOUND_IN_VIEW * max(peaks)


def _draw_limit(
    ax: Axes, limit: float | None, unit: str, ys: Sequence[FloatArray]
) -> tuple[float | None, str]:
    """Dashed red lines at ±limit (one legend entry for every panel), when they do not
    stretch the axis far beyond the curves ``ys`` (`BOUND_IN_VIEW`).

    Returns the limit drawn (None if not drawn) and the note for the panel's title:
    ``"limit ±87 N·m"``, or ``"limit ±2000 N, off scale"`` when the lines are not drawn.
    """
    if limit is None:
        return None, ""
    value = f"{limit:.0f}" if abs(limit) >= 100 else f"{limit:.3g}"
    if not _limit_in_view(limit, ys):
        return None, f"limit ±{value} {unit}, off scale"
    ax.axhline(limit, color="tab:red", ls="--", lw=1.0, label=LIMIT_LABEL)
    ax.axhline(-limit, color="tab:red", ls="--", lw=1.0, label="_limit")
    return limit, f"limit ±{value} {unit}"


def _with_note(title: str, note: str) -> str:
    return f"{title} ({note})" if note else title


def robust_range(ys: Sequence[FloatArray], outlier_factor: float = 4.0) -> tuple[float, float]:
    """A y-range that keeps every "typical" curve readable.

    Each curve's typical range is its 0.5 % – 99.5 % quantile range, so rare spikes do not
    count. A curve whose typical amplitude exceeds ``outlier_factor`` times the median
    amplitude of all curves (Ω = 0.4's thousands of N·m next to tens) does not count either.
    Returns the union of the counted ranges, padded by 10 %.
    """
    ranges = []
    for y in ys:
        y = np.asarray(y, dtype=float)
        y = y[np.isfinite(y)]
        if y.size:
            ranges.append((float(np.quantile(y, 0.005)), float(np.quantile(y, 0.995))))
    if not ranges:
        return (-1.0, 1.0)
    amps = np.array([max(abs(lo), abs(hi)) for lo, hi in ranges])
    typical = float(np.median(amps))
    kept = [r for r, a in zip(ranges, amps, strict=True) if a <= outlier_factor * typical]
    lo = min(r[0] for r in kept)
    hi = max(r[1] for r in kept)
    span = max(hi - lo, 1e-9 * max(1.0, abs(hi)), 1e-12)
    return lo - 0.1 * span, hi + 0.1 * span


def _clip_and_annotate(
    ax: Axes,
    series: Sequence[_Series],
    ys: Sequence[FloatArray],
    unit: str,
    limit: float | None,
) -> list[str]:
    """Set a robust y-range (see `robust_range`) and mark the peaks it cuts off.

    Each curve that leaves the range gets a triangle at the axis edge at the time of its
    largest |value| and a line of text "label: peak P unit at t = T s", in a box at the top
    of the axes, above the curves; a curve whose typical range is itself off scale is drawn
    faintly, behind the others. The ±limit lines stay in range when within 3× of it.
    Returns the notes written (empty: nothing was cut off and the range is matplotlib's).
    """
    lo, hi = robust_range(ys)
    kept_lo, kept_hi = lo, hi
    if limit is not None and limit <= 3.0 * max(abs(lo), abs(hi)):
        lo, hi = min(lo, -1.1 * limit), max(hi, 1.1 * limit)
    every = [np.asarray(y, dtype=float)[np.isfinite(y)] for y in ys]
    every = [y for y in every if y.size]
    if every:
        lo_all = min(float(y.min()) for y in every)
        hi_all = max(float(y.max()) for y in every)
        if lo_all >= lo - 0.5 * (hi - lo) and hi_all <= hi + 0.5 * (hi - lo):
            return []  # nothing far off scale: matplotlib's own range shows everything
    cut = []
    for s, y, line in zip(series, ys, _lines_of(ax, series), strict=True):
        y = np.asarray(y, dtype=float)
        ok = np.isfinite(y)
        if ok.any() and (y[ok].min() < lo or y[ok].max() > hi):
            cut.append((s, y, line))
    if not cut:
        return []
    share = min(0.6, 0.1 + 0.08 * len(cut))  # top share of the axes kept for the notes
    ax.set_ylim(lo, hi + share / (1.0 - share) * (hi - lo))
    edge = blended_transform_factory(ax.transData, ax.transAxes)
    notes = []
    for s, y, line in cut:
        finite = y[np.isfinite(y)]
        typical = np.quantile(finite, [0.005, 0.995])
        if line is not None and (typical[0] < kept_lo or typical[1] > kept_hi):
            line.set_zorder(1.5)  # mostly off scale: drawn faintly, behind the readable curves
            line.set_alpha(0.2)
        k = int(np.argmax(np.where(np.isfinite(y), np.abs(y), -np.inf)))
        above = y[k] > 0
        ax.plot(
            [s.result.t[k]],
            [0.985 if above else 0.015],
            "^" if above else "v",
            color=s.color,
            ms=7,
            transform=edge,
            clip_on=False,
            label="_peak",
        )
        peak = f"{y[k]:.0f}" if abs(y[k]) >= 100 else f"{y[k]:.3g}"
        who = f"{s.result.controller or s.label}: " if len(series) > 1 else ""
        notes.append(f"{who}peak {peak} {unit} at t = {s.result.t[k]:.3g} s")
    note = ax.text(
        0.01,
        0.97,
        "off scale (▲▼): " + "\n".join(notes),
        transform=ax.transAxes,
        va="top",
        ha="left",
        fontsize="x-small",
        bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "0.7"},
        zorder=5,
    )
    note.set_in_layout(False)
    return notes


def torque_panels_figure(
    results: Sequence[Result],
    *,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> Figure:
    """The control input of every controller, one row per controller, one column per joint
    (up to `MAX_JOINT_COLUMNS` joints; beyond, one column per
    controller and one row per joint).

    Each panel has its own robust range (`robust_range`): a controller's rare spikes
    are cut off, marked at the edge and written out with value and time, so its steady
    torque and chatter stay readable whatever the other controllers do. The torque limit of
    each run (``meta["torque_limit"]``) is drawn as dashed red lines.
    """
    style = style or ARM_STYLE
    series = _series_of(results, style)
    names = _joint_names(series[0].result)
    by_row = len(names) > MAX_JOINT_COLUMNS  # many joints: a row per joint, a column each run
    if by_row:
        height = 0.9 + _row_height(len(names), style) * len(names)
        fig = Figure(figsize=(style.width, height), layout=GridLayout())
        axes = fig.subplots(len(names), len(series), sharex=True, squeeze=False).T
    else:
        height = 0.9 + 0.75 * style.row_height * len(series)
        fig = Figure(figsize=(style.width, height), layout=GridLayout())
        axes = fig.subplots(len(series), len(names), sharex=True, squeeze=False)
    fig.suptitle("Control input of each controller (own scale per panel)")
    for i, s in enumerate(series):
        limit = _torque_limit(s.result)
        for j, name in enumerate(names):
            ax = axes[i, j]
            unit = style.effort_unit_of(j)
            tau = _finite(s.result.tau[:, j])
            ax.plot(s.result.t, tau, color=s.color, lw=0.7, label=s.label)
            lim, note = _draw_limit(ax, None if limit is None else float(limit[j]), unit, [tau])
            _clip_and_annotate(ax, [s], [tau], unit, lim)
            _mark_time_markers(ax, markers)
            ax.grid(True, alpha=0.3)
            if by_row:  # the controller heads its column; each panel names its joint
                title = _with_note(name, note)
                ax.set_title(f"{s.label}\n{title}" if j == 0 else title, fontsize="small",
                             loc="left", y=1.0)  # fmt: skip
                if i == 0:
                    ax.set_ylabel(style.effort_label_of(j))
            else:
                ax.set_title(_with_note(f"{s.label}, {name}", note), fontsize="small", loc="left",
                             y=1.0)  # fmt: skip
                if j == 0 or style.is_prismatic(j) != style.is_prismatic(0):
                    ax.set_ylabel(style.effort_label_of(j))
    bottom = axes[:, -1] if by_row else axes[-1]
    for ax in bottom:
        ax.set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
    _plain_ticks(fig)
    return fig


def _lines_of(ax: Axes, series: Sequence[_Series]) -> list[Any]:
    """The line of each series on ``ax`` (by legend label; None where there is none)."""
    by_label = {ln.get_label(): ln for ln in ax.get_lines()}
    return [by_label.get(s.label) for s in series]


def torque_figure(
    result: Result, *, style: PlotStyle | None = None, zoom_samples: int = 40
) -> Figure:
    """Control input of one controller per joint (Fig. 13 for the FTSMC, Fig. 14 for Boukattaya).

    Left, the whole run: the applied torque τ solid; the commanded τ_cmd dashed, only where
    saturation made it differ; the torque limit (``meta["torque_limit"]``) as dashed red lines.
    Right, a zoom on the last ``zoom_samples`` samples (the steady state, shaded on the left)
    with every sample marked, where a period-two chatter shows as a zigzag.
    """
    style = style or ARM_STYLE
    (series,) = _series_of([result], style)
    if not (isinstance(zoom_samples, int) and zoom_samples >= 2):
        raise InvalidParameter("zoom_samples", zoom_samples, "must be an integer >= 2")
    names = _joint_names(result)
    limit = _torque_limit(result)
    fig = Figure(figsize=(style.width, 0.9 + style.row_height * len(names)), layout=GridLayout())
    grid = fig.add_gridspec(len(names), 2, width_ratios=(3.0, 1.0))
    main = [fig.add_subplot(grid[j, 0]) for j in range(len(names))]
    zooms = [fig.add_subplot(grid[j, 1]) for j in range(len(names))]
    for ax in main[1:]:
        ax.sharex(main[0])
    fig.suptitle(f"Control input: {series.label}")
    zoom = _zoom_slice(result, zoom_samples)
    t = result.t
    for j, name in enumerate(names):
        ax, zax = main[j], zooms[j]
        applied = _finite(result.tau[:, j])
        ax.plot(t, applied, color=series.color, lw=0.9, label="applied")
        commanded = _finite(result.tau_cmd[:, j])
        differs = ~np.isclose(commanded, applied, equal_nan=True)
        saturated = bool(differs.any())
        if saturated:
            # only where it differs (one sample of margin each side, so short episodes show)
            near = differs | np.roll(differs, 1) | np.roll(differs, -1)
            commanded = np.where(near, commanded, np.nan)
            ax.plot(t, commanded, color="0.3", lw=0.8, ls="--", label="commanded")
        _, note = _draw_limit(
            ax, None if limit is None else float(limit[j]), style.effort_unit_of(j),
            [applied, commanded],
        )  # fmt: skip
        ax.set_title(_with_note(name, note), fontsize="medium", loc="left", y=1.0)
        ax.set_ylabel(style.effort_label_of(j))
        ax.grid(True, alpha=0.3)
        if zoom.stop - zoom.start >= 2:
            ax.axvspan(t[zoom.start], t[zoom.stop - 1], color="0.5", alpha=0.3, lw=0)
            zax.plot(t[zoom], applied[zoom], "o-", color=series.color, ms=2.5, lw=0.8)
            if saturated:
                zax.plot(t[zoom], commanded[zoom], "--", color="0.3", lw=0.8)
            zax.set_title(
                f"zoom: last {1e3 * (t[zoom.stop - 1] - t[zoom.start]):.3g} ms",
                fontsize="small",
                loc="left",
                y=1.0,
            )
            zax.tick_params(axis="x", labelsize="x-small")
        zax.grid(True, alpha=0.3)
    main[-1].set_xlabel("time t [s]")
    zooms[-1].set_xlabel("time t [s]")
    _legend(fig, main)
    _plain_ticks(fig)
    return fig


def overlay_figure(
    results: Sequence[Result],
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> Figure:
    """All controllers in one comparison: |Ξ1| in log scale (left) and τ (right) per joint.

    The torque axes keep every controller readable: their range is `robust_range` of
    the curves, and the peaks it cuts off (the FTSMC's spikes, Ω = 0.4's thousands of N·m)
    are marked at the edge and written out with their value and time. The first run's torque
    limit is drawn as dashed red lines.
    """
    style = style or ARM_STYLE
    _check_band("band", band)
    series = _series_of(results, style)
    names = _joint_names(series[0].result)
    fig, axes = _new_figure(len(names), 2, style, "Comparison of controllers")
    for j, name in enumerate(names):
        unit, effort_unit = style.position_unit_of(j), style.effort_unit_of(j)
        err_ax, tau_ax = axes[j, 0], axes[j, 1]
        errs, taus = [], []
        for s in series:
            err = np.abs(_finite(s.result.error[:, j]))
            errs.append(err)
            err_ax.semilogy(s.result.t, err, color=s.color, lw=1.0, label=s.label)
            tau = _finite(s.result.tau[:, j])
            taus.append(tau)
            tau_ax.plot(s.result.t, tau, color=s.color, lw=0.8, alpha=0.85, label=s.label)
        _clip_to_completed(err_ax, series, errs)
        _ensure_log_range(err_ax, errs)
        limit = _torque_limit(series[0].result)
        lim, note = _draw_limit(
            tau_ax, None if limit is None else float(limit[j]), effort_unit, taus
        )
        _clip_and_annotate(tau_ax, series, taus, effort_unit, lim)
        if band is not None:
            band_label = f"band {band:g} {style.units_note('position')}"
            err_ax.axhline(band, color="0.4", ls="--", lw=1.0, label=band_label)
        for ax in (err_ax, tau_ax):
            _mark_time_markers(ax, markers)
            ax.grid(True, alpha=0.3)
        err_ax.set_title(f"{name}: tracking error", fontsize="medium", loc="left", y=1.0)
        tau_ax.set_title(
            _with_note(f"{name}: control input", note), fontsize="medium", loc="left", y=1.0
        )
        err_ax.set_ylabel(rf"$|\Xi_1|$ [{unit}]")
        tau_ax.set_ylabel(style.effort_label_of(j))
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
    _plain_ticks(fig)
    return fig
