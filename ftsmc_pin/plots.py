"""Matplotlib figures of closed-loop runs, read only from :class:`~ftsmc_pin.result.Result`.

The figures reproduce those of the paper's two examples:

=====================================  ==================  ==================
figure                                 Example 1 (SIP)     Example 2 (arm)
=====================================  ==================  ==================
position tracking y vs y_des           Fig. 2              Fig. 10
position error Ξ1 = y − y_des (Eq. 2)  Fig. 3              Fig. 11
velocity tracking ẏ vs ẏ_des           Fig. 4              –
velocity error Ξ2 = ẏ − ẏ_des          Fig. 5              –
lumped disturbance D_a vs D̂a (Eq. 10)  Fig. 6              Fig. 12
errors under initial conditions        Fig. 7, 8           –
control input of one controller        –                   Fig. 13, 14
=====================================  ==================  ==================

plus an overlay of all controllers' errors and torques, and the settling-time sweep against
the size of the initial error (PAPER-NOTES §9), with the bound T' of Eq. 24 as a line.

Every figure is a :class:`matplotlib.figure.Figure` built without pyplot (no global state,
no display needed; PNGs are written by the Agg canvas). Each ``*_figure`` function returns the
Figure (tests read its line data back); each ``plot_*`` function writes PNGs into a folder and
returns the paths written. Runs that diverged or were interrupted (shorter arrays, NaN, inf)
still plot: non-finite samples become gaps, the legend says where the run stopped, and the
y-range of a shared axis follows the completed runs so that one blown-up run does not flatten
the others.

Assumption 1 (|h(x)| ≥ b) fails for the pendulum (PAPER-NOTES §2); when a result's ``meta``
holds ``"assumption1_violation_times"`` (sample times [s], or ``[start, end]`` pairs) those
instants are shaded on the tracking and error plots by :func:`mark_events`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, NamedTuple

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from .errors import InvalidParameter, PlotError
from .interfaces import FloatArray
from .result import Result

#: Nice legend labels for the controller names of this package (unknown names are kept).
DEFAULT_LABELS: Mapping[str, str] = MappingProxyType(
    {
        "ftsmc": "FTSMC + FVECDO (proposed)",
        "ftsmc_smooth": "FTSMC + FVECDO, smoothed sign",
        "li_cai": "Li & Cai",
        "yang_yang": "Yang & Yang",
        "boukattaya": "Boukattaya et al.",
        "ve_standin": "variable-exponent stand-in (not Moulay et al.)",
        "ftsmc_eq22": "FTSMC + FVECDO, Eq. 22 law",
        "ftsmc_omega04": "FTSMC + FVECDO, Ω = 0.4 as printed",
        "computed_torque": "computed torque (PD)",
    }
)

#: x label of the sweep figure: the norm mixes the position error [rad] and the rate [rad/s].
SWEEP_X_LABEL = "initial error ‖(Ξ1(0), Ξ2(0))‖₂ (Ξ1 in rad, Ξ2 in rad/s)"

#: Key of :attr:`Result.meta` listing the times where Assumption 1 fails (|h(x)| < b).
ASSUMPTION1_KEY = "assumption1_violation_times"

_Quantity = Literal["position", "velocity"]
_MARKER_STYLES = (":", "-.", (0, (5, 2, 1, 2, 1, 2)), "--")


@dataclass(frozen=True)
class PlotStyle:
    """Labels, units and resolution shared by every figure.

    Attributes:
        dpi: resolution of the PNG files [dots per inch].
        labels: controller name → legend label (names not listed fall back to
            ``meta["controller_label"]``, then to the name itself).
        position_unit: unit of a joint coordinate (``"rad"``; ``"m"`` for prismatic joints).
        velocity_unit: unit of a joint velocity.
        effort_label: axis label of the control input, with its unit.
        row_height: height of one joint's row of axes [in].
        width: figure width [in].
    """

    dpi: int = 120
    labels: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_LABELS))
    position_unit: str = "rad"
    velocity_unit: str = "rad/s"
    effort_label: str = r"$\tau$ [N·m]"
    row_height: float = 2.3
    width: float = 9.0

    def __post_init__(self) -> None:
        if not (isinstance(self.dpi, int) and 20 <= self.dpi <= 1200):
            raise InvalidParameter("dpi", self.dpi, "must be an integer in [20, 1200]")
        if not self.row_height > 0 or not self.width > 0:
            raise InvalidParameter(
                "row_height/width", (self.row_height, self.width), "figure sizes must be > 0 in"
            )
        object.__setattr__(self, "labels", MappingProxyType(dict(self.labels)))

    @property
    def acceleration_unit(self) -> str:
        """Unit of D_a, D̂a (an acceleration: the velocity unit per second)."""
        return f"{self.velocity_unit.split('/')[0]}/s²"

    def label_of(self, result: Result) -> str:
        """Legend label of a result's controller."""
        name = result.controller
        if name in self.labels:
            return self.labels[name]
        return result.info.controller_label or name or "controller"


#: The arm (Example 2, and any URDF robot with revolute joints).
ARM_STYLE = PlotStyle()
#: The inverted pendulum of Example 1: the input u of Eq. (42) is a force on the cart.
PENDULUM_STYLE = PlotStyle(effort_label="u [N]")


class _Series(NamedTuple):
    """One curve family: a result with its legend label and color."""

    label: str
    color: str
    result: Result


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


def _color(index: int) -> str:
    """Matplotlib's default cycle color ``C{index}`` (kept per controller across figures)."""
    return f"C{index % 10}"


def _finite(x: FloatArray) -> FloatArray:
    """``x`` as float with ±inf replaced by NaN (matplotlib draws NaN as a gap)."""
    x = np.asarray(x, dtype=float)
    return np.where(np.isfinite(x), x, np.nan)


def _series_of(results: Sequence[Result], style: PlotStyle) -> list[_Series]:
    """Label and color each result; check they can share axes."""
    results = list(results)
    if not results:
        raise PlotError("no results to plot: pass at least one Result")
    for r in results:
        if not isinstance(r, Result):
            raise PlotError(f"expected ftsmc_pin.result.Result objects, got {type(r).__name__}")
    nvs = {r.nv for r in results}
    if len(nvs) > 1:
        detail = ", ".join(f"{r.controller or '?'}: {r.nv}" for r in results)
        raise PlotError(
            f"results have different joint counts ({detail}); plot runs of one robot together"
        )
    return [
        _Series(_decorated_label(style.label_of(r), r), _color(i), r) for i, r in enumerate(results)
    ]


def _decorated_label(label: str, result: Result) -> str:
    """``label``, with where the run stopped when it did not complete."""
    if result.completed:
        return label
    end = f" at t = {result.t[-1]:.3g} s" if result.n_samples else ""
    return f"{label} ({result.status}{end})"


def _joint_names(result: Result) -> list[str]:
    """Joint names, padded with ``joint i`` when the result carries fewer names than joints."""
    names = list(result.joint_names)[: result.nv]
    return names + [f"joint {i + 1}" for i in range(len(names), result.nv)]


def _safe_name(text: str) -> str:
    """A file-name-safe version of a controller or case name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def _new_figure(n_rows: int, n_cols: int, style: PlotStyle, title: str) -> tuple[Figure, Any]:
    """A constrained-layout figure with a grid of axes (always a 2-D array) sharing x."""
    fig = Figure(
        figsize=(style.width, 0.9 + style.row_height * n_rows),
        layout="constrained",
    )
    axes = fig.subplots(n_rows, n_cols, sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes


def _legend(fig: Figure, axes: Iterable[Axes]) -> None:
    """One legend for the whole figure, below the axes so it never covers data."""
    handles, labels, seen = [], [], set()
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in seen and not lab.startswith("_"):
                seen.add(lab)
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            ncols=min(len(labels), 3 if max(len(lab) for lab in labels) < 36 else 2),
            fontsize="small",
            frameon=False,
        )


def _save(fig: Figure, path: Path, style: PlotStyle) -> Path:
    """Write ``fig`` as PNG (Agg) and return the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=style.dpi, format="png")
    return path


def _clip_to_completed(ax: Axes, series: Sequence[_Series], ys: Sequence[FloatArray]) -> None:
    """Fit the y-range to the completed runs when an unfinished one overshoots it.

    A run that diverged can reach values orders of magnitude beyond the others; it is still
    drawn (up to the axis edge) but no longer decides the scale. Linear axes fit the
    completed runs' range; log axes stop three decades above their maximum.
    """
    done = [y for s, y in zip(series, ys, strict=True) if s.result.completed]
    if not done or len(done) == len(ys):
        return
    finite = np.concatenate([y[np.isfinite(y)] for y in done])
    everything = np.concatenate([y[np.isfinite(y)] for y in ys])
    if finite.size == 0 or everything.size == 0:
        return
    if ax.get_yscale() == "log":
        finite, everything = finite[finite > 0], everything[everything > 0]
        if finite.size and everything.size and everything.max() > 1e3 * finite.max():
            # Three decades above the completed runs still show the blow-up's onset.
            ax.set_ylim(top=1e3 * float(finite.max()))
        return
    lo, hi = float(finite.min()), float(finite.max())
    span = max(hi - lo, 1e-12)
    if everything.min() < lo - span or everything.max() > hi + span:
        ax.set_ylim(lo - 0.1 * span, hi + 0.1 * span)


def _ensure_log_range(ax: Axes, ys: Sequence[FloatArray]) -> None:
    """Give a log axis a default range [1e-6, 1] when it has no positive finite data.

    An empty run (diverged at its first step) otherwise leaves matplotlib a singular range.
    """
    if not any(np.any(np.isfinite(y) & (y > 0)) for y in ys):
        ax.set_ylim(1e-6, 1.0)


def _event_intervals(times: Any) -> list[tuple[float, float]]:
    """Times [s] (or ``[start, end]`` pairs) as closed intervals; consecutive samples merge."""
    arr = np.asarray(times, dtype=float)
    if arr.size == 0:
        return []
    if arr.ndim == 2 and arr.shape[1] == 2:
        return [(float(a), float(b)) for a, b in arr if np.isfinite(a) and np.isfinite(b)]
    if arr.ndim != 1:
        raise PlotError(
            f"event times must be a list of times or of [start, end] pairs, got shape {arr.shape}"
        )
    arr = np.sort(arr[np.isfinite(arr)])
    if arr.size == 0:
        return []
    steps = np.diff(arr)
    positive = steps[steps > 0]
    # Samples closer than 1.5 sampling periods belong to one episode.
    gap = 1.5 * float(positive.min()) if positive.size else 0.0
    breaks = np.flatnonzero(steps > gap)
    starts = np.concatenate(([0], breaks + 1))
    ends = np.concatenate((breaks, [arr.size - 1]))
    return [(float(arr[a]), float(arr[b])) for a, b in zip(starts, ends, strict=True)]


def mark_events(
    ax: Axes,
    times: Sequence[float] | FloatArray,
    label: str,
    *,
    color: str = "tab:red",
    alpha: float = 0.15,
) -> list[Any]:
    """Shade the episodes given by ``times`` on ``ax``.

    Consecutive sample times (closer than 1.5 of their smallest spacing) merge into one
    shaded span; an isolated time becomes a vertical line. Only the first artist carries
    ``label``, so the legend lists the event once.

    Args:
        ax: axes to draw on (time on x, in [s]).
        times: event times [s], or an (k, 2) array of [start, end] intervals [s].
        label: legend label of the event, e.g. ``"|h(x)| < b"``.
        color: color of the shading.
        alpha: opacity of the shading.

    Returns:
        The artists drawn (empty when there is no event).
    """
    artists = []
    for i, (start, end) in enumerate(_event_intervals(times)):
        lab = label if i == 0 else "_nolegend_"
        if end > start:
            artists.append(ax.axvspan(start, end, color=color, alpha=alpha, lw=0, label=lab))
        else:
            artists.append(ax.axvline(start, color=color, alpha=0.6, lw=1.0, label=lab))
    return artists


def _mark_time_markers(ax: Axes, markers: Mapping[str, float] | None) -> None:
    """Vertical lines at named times [s] (T_Obs of Eq. 13, the bound T' of Eq. 24...)."""
    for i, (name, t) in enumerate((markers or {}).items()):
        if t is None or not np.isfinite(t):
            continue
        ax.axvline(
            float(t),
            color="0.25",
            lw=1.0,
            ls=_MARKER_STYLES[i % len(_MARKER_STYLES)],
            label=f"{name} = {float(t):.3g} s",
        )


def _mark_assumption1(ax: Axes, series: Sequence[_Series]) -> None:
    """Shade where a run reports Assumption 1 violated (|h(x)| < b, PAPER-NOTES §2)."""
    for s in series:
        times = s.result.info.assumption1_violation_times
        if times is None or len(times) == 0:
            continue
        mark_events(ax, times, f"|h(x)| < b ({s.label})", color=s.color, alpha=0.12)


def _check_band(name: str, value: float | None) -> None:
    """A settling band must be a positive finite number (or None)."""
    if value is not None and not (np.isfinite(value) and value > 0):
        raise InvalidParameter(name, value, "the settling band must be a finite number > 0")


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------


def _tracking_from_series(
    series: Sequence[_Series], quantity: _Quantity, style: PlotStyle, title: str
) -> Figure:
    """Per joint: y (or ẏ) of every series against the reference of the first one."""
    unit = style.position_unit if quantity == "position" else style.velocity_unit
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
        ax.set_title(name, fontsize="medium", loc="left")
        label = "position" if quantity == "position" else "velocity"
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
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
        style: labels, units and dpi (default :data:`ARM_STYLE`).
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
        unit, sym = style.position_unit, r"$\Xi_1 = q - q_{des}$"
        abs_sym = r"$|\Xi_1|$"
    else:
        unit, sym = style.velocity_unit, r"$\Xi_2 = \dot q - \dot q_{des}$"
        abs_sym = r"$|\Xi_2|$"
    names = _joint_names(series[0].result)
    fig, axes = _new_figure(len(names), 2, style, title)
    for j, name in enumerate(names):
        lin, log = axes[j, 0], axes[j, 1]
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
            log.axhline(band, color="0.4", ls="--", lw=1.0, label=f"band {band:g} {unit}")
        for ax in (lin, log):
            _mark_time_markers(ax, markers)
            _mark_assumption1(ax, series)
            ax.grid(True, alpha=0.3, which="both" if ax is log else "major")
        lin.set_title(f"{name}", fontsize="medium", loc="left")
        log.set_title(f"{name}, log scale", fontsize="medium", loc="left")
        lin.set_ylabel(f"{sym} [{unit}]")
        log.set_ylabel(f"{abs_sym} [{unit}]")
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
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
        style: labels, units and dpi (default :data:`ARM_STYLE`).
    """
    style = style or ARM_STYLE
    if quantity not in ("position", "velocity"):
        raise InvalidParameter("quantity", quantity, "use 'position' or 'velocity'")
    _check_band("band", band)
    title = "Position tracking error" if quantity == "position" else "Velocity tracking error"
    return _error_from_series(_series_of(results, style), quantity, style, title, band, markers)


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

    Paper: Fig. 12 (arm), Fig. 6 (pendulum). Per joint (columns):

    - top: D_a = q̈ − g(x) − h(x)τ (Eq. 2), thin black, drawn over D̂a, wide and translucent,
      so both stay visible where they chatter together;
    - middle: the last ``zoom_samples`` samples, D_a[k] and D̂a[k] as markers: with the
      finite-difference acceleration D̂a[k] follows D_a one control period late;
    - bottom (log): the same-instant error |D̂a[k] − D_a[k]| and the lagged error
      |D̂a[k] − D_a[k−1]|, the one the observer's own error dynamics (Eq. 14–15, ℓ1|Θ̃1|)
      drive to zero within T_Obs (Eq. 13).

    Args:
        result: a run whose controller has an observer (see :func:`has_observer`).
        markers: named times [s] drawn as vertical lines, e.g. ``{"T_Obs": 4.92}``.
        style: labels, units and dpi (default :data:`ARM_STYLE`).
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
    unit = style.acceleration_unit
    names = _joint_names(result)
    fig = Figure(figsize=(style.width, 0.9 + style.row_height * 3), layout="constrained")
    axes = fig.subplots(3, len(names), squeeze=False)
    fig.suptitle(f"Lumped disturbance and its estimate: {series.label}")
    zoom = _zoom_slice(result, zoom_samples)
    t = result.t
    for j, name in enumerate(names):
        top, mid, bottom = axes[0, j], axes[1, j], axes[2, j]
        d_true = _finite(result.d_true[:, j])
        d_hat = _finite(result.d_hat[:, j])
        top.plot(t, d_hat, color=series.color, lw=2.6, alpha=0.45, label=r"$\hat{D}_a$")
        top.plot(t, d_true, color="k", lw=0.6, label=r"$D_a$ (true)")
        top.set_title(name, fontsize="medium", loc="left")
        top.set_ylabel(f"disturbance [{unit}]")
        top.set_xlabel("time t [s]")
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
            mid.set_title(
                f"zoom, last {zoom.stop - zoom.start} samples (shaded above): ● D_a, × D̂a",
                fontsize="small",
                loc="left",
            )
        mid.set_ylabel(f"disturbance [{unit}]")
        mid.set_xlabel("time t [s]")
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
        bottom.set_ylabel(f"estimation error [{unit}]")
        bottom.set_xlabel("time t [s]")
        for ax in (top, bottom):
            _mark_time_markers(ax, markers)
        for ax in (top, mid, bottom):
            ax.grid(True, alpha=0.3)
    _legend(fig, axes.ravel())
    return fig


def _effort_unit(style: PlotStyle) -> str:
    """The unit inside the brackets of the effort label (``N·m``, ``N``)."""
    found = re.search(r"\[([^\]]+)\]", style.effort_label)
    return found.group(1) if found else ""


def _torque_limit(result: Result) -> FloatArray | None:
    """The symmetric torque limit per joint [N·m] of a run (``info.torque_limit``)."""
    limit = result.info.torque_limit
    if limit is None:
        return None
    lim = np.broadcast_to(np.asarray(limit, dtype=float), (result.nv,))
    return lim if np.all(np.isfinite(lim)) else None


def _draw_limit(ax: Axes, limit: float | None, unit: str) -> None:
    """Dashed red lines at ±limit, labelled once."""
    if limit is None:
        return
    ax.axhline(limit, color="tab:red", ls="--", lw=1.0, label=f"torque limit (±{limit:.3g} {unit})")
    ax.axhline(-limit, color="tab:red", ls="--", lw=1.0, label="_limit")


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
    """Set a robust y-range (see :func:`robust_range`) and mark the peaks it cuts off.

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
    """The control input of every controller, one row per controller, one column per joint.

    Each panel has its own robust range (:func:`robust_range`): a controller's rare spikes
    are cut off, marked at the edge and written out with value and time, so its steady
    torque and chatter stay readable whatever the other controllers do. The torque limit of
    each run (``meta["torque_limit"]``) is drawn as dashed red lines.
    """
    style = style or ARM_STYLE
    series = _series_of(results, style)
    names = _joint_names(series[0].result)
    unit = _effort_unit(style)
    fig = Figure(
        figsize=(style.width, 0.9 + 0.75 * style.row_height * len(series)), layout="constrained"
    )
    axes = fig.subplots(len(series), len(names), sharex=True, squeeze=False)
    fig.suptitle("Control input of each controller (own scale per panel)")
    for i, s in enumerate(series):
        limit = _torque_limit(s.result)
        for j, name in enumerate(names):
            ax = axes[i, j]
            tau = _finite(s.result.tau[:, j])
            ax.plot(s.result.t, tau, color=s.color, lw=0.7, label=s.label)
            lim = None if limit is None else float(limit[j])
            _draw_limit(ax, lim, unit)
            _clip_and_annotate(ax, [s], [tau], unit, lim)
            _mark_time_markers(ax, markers)
            ax.grid(True, alpha=0.3)
            ax.set_title(f"{s.label}, {name}", fontsize="small", loc="left")
            if j == 0:
                ax.set_ylabel(style.effort_label)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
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
    unit = _effort_unit(style)
    limit = _torque_limit(result)
    fig = Figure(figsize=(style.width, 0.9 + style.row_height * len(names)), layout="constrained")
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
        _draw_limit(ax, None if limit is None else float(limit[j]), unit)
        ax.set_title(name, fontsize="medium", loc="left")
        ax.set_ylabel(style.effort_label)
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
            )
            zax.tick_params(axis="x", labelsize="x-small")
        zax.grid(True, alpha=0.3)
    main[-1].set_xlabel("time t [s]")
    zooms[-1].set_xlabel("time t [s]")
    _legend(fig, main)
    return fig


def overlay_figure(
    results: Sequence[Result],
    *,
    band: float | None = 1e-3,
    markers: Mapping[str, float] | None = None,
    style: PlotStyle | None = None,
) -> Figure:
    """All controllers in one comparison: |Ξ1| in log scale (left) and τ (right) per joint.

    The torque axes keep every controller readable: their range is :func:`robust_range` of
    the curves, and the peaks it cuts off (the FTSMC's spikes, Ω = 0.4's thousands of N·m)
    are marked at the edge and written out with their value and time. The first run's torque
    limit is drawn as dashed red lines.
    """
    style = style or ARM_STYLE
    _check_band("band", band)
    series = _series_of(results, style)
    names = _joint_names(series[0].result)
    fig, axes = _new_figure(len(names), 2, style, "Comparison of controllers")
    unit = style.position_unit
    for j, name in enumerate(names):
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
        _draw_limit(tau_ax, None if limit is None else float(limit[j]), _effort_unit(style))
        _clip_and_annotate(
            tau_ax, series, taus, _effort_unit(style), None if limit is None else float(limit[j])
        )
        if band is not None:
            err_ax.axhline(band, color="0.4", ls="--", lw=1.0, label=f"band {band:g} {unit}")
        for ax in (err_ax, tau_ax):
            _mark_time_markers(ax, markers)
            ax.grid(True, alpha=0.3)
        err_ax.set_title(f"{name}: tracking error", fontsize="medium", loc="left")
        tau_ax.set_title(f"{name}: control input", fontsize="medium", loc="left")
        err_ax.set_ylabel(rf"$|\Xi_1|$ [{unit}]")
        tau_ax.set_ylabel(style.effort_label)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    _legend(fig, axes.ravel())
    return fig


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


# ---------------------------------------------------------------------------------------------
# PNG writers
# ---------------------------------------------------------------------------------------------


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
) -> list[Path]:
    """Write ``sweep_settling_time.png`` (see :func:`sweep_figure`)."""
    style = style or ARM_STYLE
    fig = sweep_figure(records, bound=bound, x_label=x_label, style=style)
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
