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
from .style import (
    ARM_STYLE,
    SWEEP_X_LABEL,
    PlotStyle,
    _check_band,
    _color,
    _decorated_label,
    _legend,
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
        style: labels, units and dpi (default :data:`ARM_STYLE`).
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
        label = _decorated_label(f"{case}: q(0) = [{init}] {style.position_unit}", s.result)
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
) -> Figure:
    """Settling time against the size of the initial error, per controller (log x).

    Fixed-time stability (Eq. 24) predicts a settling time below T' whatever the initial
    error; PAPER-NOTES §9 explains why a sampled loop loses this far away. Runs that did not
    settle (settling time NaN/None) are drawn as crosses near the top edge of the axes, at
    0.97, 0.945, 0.92, 0.895 of its height for the 1st..4th controller (then repeating).

    Args:
        records: mappings or objects with ``controller``, ``initial_error`` (> 0) and
            ``settling_time_s`` [s] (NaN or None when the run did not settle).
        bound: the bound T' [s] drawn as a horizontal line (None: no line).
        labels: controller name → legend label (default: the style's labels).
        x_label: label of the x axis, with its unit.
        style: labels, units and dpi (default :data:`ARM_STYLE`).
    """
    style = style or ARM_STYLE
    names = labels if labels is not None else style.labels
    if not records:
        raise PlotError("no sweep records to plot")
    if bound is not None and not (np.isfinite(bound) and bound > 0):
        raise InvalidParameter("bound", bound, "the settling-time bound must be finite and > 0 s")
    by_controller: dict[str, list[tuple[float, float]]] = {}
    for rec in records:
        ctrl = str(_record_value(rec, "controller"))
        x = float(_record_value(rec, "initial_error"))
        raw = _record_value(rec, "settling_time_s")
        y = math.nan if raw is None else float(raw)
        if not (np.isfinite(x) and x > 0):
            raise PlotError(
                f"initial_error must be finite and > 0 for a log axis, got {x} ({ctrl})"
            )
        by_controller.setdefault(ctrl, []).append((x, y))
    fig = Figure(figsize=(style.width * 0.8, 4.6), layout="constrained")
    ax = fig.add_subplot()
    top = blended_transform_factory(ax.transData, ax.transAxes)
    finite_y = []
    for i, (ctrl, points) in enumerate(by_controller.items()):
        points.sort()
        xs = np.array([p[0] for p in points])
        ys = np.array([p[1] for p in points])
        ok = np.isfinite(ys)
        finite_y.extend(ys[ok])
        label = names.get(ctrl, ctrl)
        ax.plot(xs, np.where(ok, ys, np.nan), "o", color=_color(i), ms=4, label=label)
        if (~ok).any():
            ax.plot(
                xs[~ok],
                np.full((~ok).sum(), 0.97 - 0.025 * (i % 4)),
                "x",
                color=_color(i),
                ms=8,
                mew=2,
                transform=top,
                clip_on=False,
                label=f"{label}: did not settle",
            )
    if bound is not None:
        ax.axhline(bound, color="k", ls="--", lw=1.0, label=f"bound T' = {bound:.3g} s")
        finite_y.append(bound)
    ax.set_xscale("log")
    # Leave the top 15 % of the axes free for the "did not settle" crosses (staggered by
    # controller so that coincident ones stay visible).
    ymax = max(finite_y) if finite_y else 1.0
    ax.set_ylim(0.0, ymax / 0.85 if ymax > 0 else 1.0)
    ax.set_xlabel(x_label)
    ax.set_ylabel("settling time [s]")
    ax.set_title("Settling time against the initial error", fontsize="medium")
    ax.grid(True, alpha=0.3, which="both")
    _legend(fig, [ax])
    return fig
