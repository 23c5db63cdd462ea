"""Many runs of one controller: initial conditions (Figures 7, 8) and the settling-time sweep."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from ..errors import InvalidParameter, PlotError
from ..result import Result
from .layout import GridLayout
from .style import (
    ARM_STYLE,
    BOUND_IN_VIEW,
    SWEEP_X_LABEL,
    PlotStyle,
    _check_band,
    _color,
    _decorated_label,
    _legend,
    _plain_ticks,
    _Quantity,
    _Series,
    _series_of,
)
from .tracking import _error_from_series


def initial_conditions_figure(
    results_by_iv: Mapping[str, Result],
    quantity: _Quantity = "position",
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> Figure:
    """Errors of one controller under several initial conditions (Fig. 7 position, Fig. 8 velocity).

    Args:
        results_by_iv: case label (``"IV1"``...) → result; the legend shows the label and the
            initial value y(0) of each case.
        quantity: ``"position"`` (Ξ1) or ``"velocity"`` (Ξ2).
        band: settling band on the log plot (None: no line).
        markers: named times [s] drawn as vertical lines.
        style: labels, units and dpi (default `ARM_STYLE`).
    """
    style = style or ARM_STYLE
    if quantity not in ("position", "velocity"):
        raise InvalidParameter("quantity", quantity, "use 'position' or 'velocity'")
    _check_band("band", band)
    if not results_by_iv:
        raise PlotError("no initial conditions to plot: pass {'IV1': result, ...}")
    base = _series_of(list(results_by_iv.values()), style)
    series = []
    for (case, _), s in zip(results_by_iv.items(), base, strict=True):
        q0 = s.result.q[0] if s.result.n_samples else np.array([])
        init = ", ".join(f"{x:.3g}" for x in q0)
        label = _decorated_label(
            f"{case}: q(0) = [{init}] {style.units_note('position')}", s.result
        )
        series.append(_Series(label, s.color, s.result))
    what = "Position" if quantity == "position" else "Velocity"
    title = f"{what} tracking errors under different initial conditions: {base[0].label}"
    return _error_from_series(series, quantity, style, title, band, markers)


def _record_value(record: Any, key: str) -> Any:
    """``record[key]`` for mappings, ``record.key`` otherwise."""
    if isinstance(record, Mapping):
        if key not in record:
            raise PlotError(f"sweep record {dict(record)!r} lacks the key {key!r}")
        return record[key]
    if not hasattr(record, key):
        raise PlotError(f"sweep record {record!r} lacks the attribute {key!r}")
    return getattr(record, key)


def sweep_figure(
    records: Sequence[Any],
    *,
    bound: float | None = None,
    labels: Mapping[str, str] | None = None,
    x_label: str = SWEEP_X_LABEL,
    style: PlotStyle | None = None,
    duration: float | None = None,
) -> Figure:
    """Settling time against the size of the initial error, per controller (log x).

    Fixed-time stability (Eq. 24) predicts a settling time below T' whatever the initial
    error; PAPER-NOTES §9 explains why a sampled loop loses this far away. Runs that did not
    settle (settling time NaN/None) are drawn as crosses: at the run's duration when it is
    given (they did not settle within it), else near the top edge of the axes, staggered by
    controller (0.97, 0.945, 0.92, 0.895 of its height for the 1st..4th, then repeating).
    Runs whose record has a finite ``settling_inconclusive_s`` (in the band only over the end
    of the run) are drawn as open circles at that instant ("inconclusive"). Only what is
    drawn is in the legend.

    Args:
        records: mappings or objects with ``controller``, ``initial_error`` (> 0) and
            ``settling_time_s`` [s] (NaN or None when the run did not settle); optionally
            ``settling_inconclusive_s`` [s].
        bound: the bound T' [s] drawn as a horizontal line (None: no line).
        duration: the runs' duration [s]; the "did not settle" crosses are drawn there.
        labels: controller name → legend label (default: the style's labels).
        x_label: label of the x axis, with its unit.
        style: labels, units and dpi (default `ARM_STYLE`).
    """
    style = style or ARM_STYLE
    names = labels if labels is not None else style.labels
    if not records:
        raise PlotError("no sweep records to plot")
    if bound is not None and not (np.isfinite(bound) and bound > 0):
        raise InvalidParameter("bound", bound, "the settling-time bound must be finite and > 0 s")
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise InvalidParameter("duration", duration, "the runs' duration must be finite and > 0 s")
    by_controller: dict[str, list[tuple[float, float, float]]] = {}
    for rec in records:
        ctrl = str(_record_value(rec, "controller"))
        x = float(_record_value(rec, "initial_error"))
        raw = _record_value(rec, "settling_time_s")
        y = math.nan if raw is None else float(raw)
        late = (
            rec.get("settling_inconclusive_s")
            if isinstance(rec, Mapping)
            else getattr(rec, "settling_inconclusive_s", None)
        )
        late = math.nan if late is None else float(late)
        if not (np.isfinite(x) and x > 0):
            raise PlotError(
                f"initial_error must be finite and > 0 for a log axis, got {x} ({ctrl})"
            )
        by_controller.setdefault(ctrl, []).append((x, y, late))
    fig = Figure(figsize=(style.width * 0.8, 4.6), layout=GridLayout())
    ax = fig.add_subplot()
    top = blended_transform_factory(ax.transData, ax.transAxes)
    finite_y = []
    crosses_at_duration = False  # the "did not settle" crosses are drawn at the duration
    for i, (ctrl, points) in enumerate(by_controller.items()):
        points.sort()
        xs = np.array([p[0] for p in points])
        ys = np.array([p[1] for p in points])
        lates = np.array([p[2] for p in points])
        ok = np.isfinite(ys)
        late = ~ok & np.isfinite(lates)
        missed = ~ok & ~late
        finite_y.extend(ys[ok])
        label = names.get(ctrl, ctrl)
        if ok.any():
            ax.plot(xs[ok], ys[ok], "o", color=_color(i), ms=4, label=label)
        if late.any():
            finite_y.extend(lates[late])
            ax.plot(
                xs[late], lates[late], "o", mfc="none", color=_color(i), ms=6,
                label=f"{label}: inconclusive",
            )  # fmt: skip
        if missed.any():
            on_duration = duration is not None
            crosses_at_duration |= on_duration
            ax.plot(
                xs[missed],
                np.full(missed.sum(), duration if on_duration else 0.97 - 0.025 * (i % 4)),
                "x",
                color=_color(i),
                ms=8,
                mew=2,
                transform=ax.transData if on_duration else top,
                clip_on=False,
                label=f"{label}: did not settle"
                + (f" within {duration:g} s" if on_duration else ""),
            )
    # A bound line is drawn where it does not squeeze the points into a thin band (within
    # BOUND_IN_VIEW times the highest point); farther, it is written above the axes instead.
    data_max = max(finite_y) if finite_y else 0.0
    off_scale = []
    for value, line_label, line_style in (
        (bound, f"bound T' = {bound:.3g} s" if bound is not None else "", ("k", "--")),
        (
            duration,
            f"end of the runs, {duration:g} s" if duration is not None else "",
            ("0.5", ":"),
        ),
    ):
        if value is None:
            continue
        needed = value is duration and crosses_at_duration
        if needed or data_max <= 0 or value <= BOUND_IN_VIEW * data_max:
            ax.axhline(value, color=line_style[0], ls=line_style[1], lw=1.0, label=line_label)
            finite_y.append(value)
        else:
            off_scale.append(line_label)
    if off_scale:
        ax.text(
            0.99, 0.99, "off scale (above): " + "; ".join(off_scale), transform=ax.transAxes,
            ha="right", va="top", fontsize="x-small",
            bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "0.7"},
        )  # fmt: skip
    ax.set_xscale("log")
    # Leave the top 15 % of the axes free for the "did not settle" crosses (staggered by
    # controller so that coincident ones stay visible) and the off-scale note.
    ymax = max(finite_y) if finite_y else 1.0
    ax.set_ylim(0.0, ymax / 0.85 if ymax > 0 else 1.0)
    ax.set_xlabel(x_label)
    ax.set_ylabel("settling time [s]")
    ax.set_title("Settling time against the initial error", fontsize="medium", y=1.0)
    ax.grid(True, alpha=0.3, which="both")
    _legend(fig, [ax])
    _plain_ticks(fig)
    return fig
