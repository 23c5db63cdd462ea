"""What every figure shares: labels, the arm and pendulum styles, series of runs, legends,
clipping of blown-up runs, event shading and saving."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, NamedTuple

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import Formatter, Locator, LogLocator, MaxNLocator

from ..errors import InvalidParameter, PlotError
from ..interfaces import FloatArray
from ..result import Result
from .layout import GridLayout

#: Nice legend labels for the controller names of this package (unknown names are kept).
DEFAULT_LABELS: Mapping[str, str] = MappingProxyType(
    {
        "ftsmc": "FTSMC + FVECDO (proposed)",
        "ftsmc_smooth": "FTSMC + FVECDO, smoothed sign",
        "ftsmc_implicit": "FTSMC + FVECDO, implicit (backward Euler)",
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

#: Key of `Result.meta` listing the times where Assumption 1 fails (|h(x)| < b).
ASSUMPTION1_KEY = "assumption1_violation_times"

_Quantity = Literal["position", "velocity"]

#: A bound line (a torque limit, a settling-time bound) is drawn when it lies within this
#: many times the largest value of what it bounds; farther, it would squeeze the data into a
#: thin band, so it is written out as off scale instead.
BOUND_IN_VIEW = 1.5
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
        prismatic: per joint, whether it is prismatic (its coordinate in m, its effort in N);
            joints not listed use the units above (revolute: rad, N·m).
    """

    dpi: int = 120
    labels: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_LABELS))
    position_unit: str = "rad"
    velocity_unit: str = "rad/s"
    effort_label: str = r"$\tau$ [N·m]"
    row_height: float = 2.3
    width: float = 9.0
    prismatic: tuple[bool, ...] = ()

    def __post_init__(self) -> None:
        if not (isinstance(self.dpi, int) and 20 <= self.dpi <= 1200):
            raise InvalidParameter("dpi", self.dpi, "must be an integer in [20, 1200]")
        if not self.row_height > 0 or not self.width > 0:
            raise InvalidParameter(
                "row_height/width", (self.row_height, self.width), "figure sizes must be > 0 in"
            )
        object.__setattr__(self, "labels", MappingProxyType(dict(self.labels)))
        object.__setattr__(self, "prismatic", tuple(bool(p) for p in self.prismatic))

    def is_prismatic(self, joint: int) -> bool:
        """Whether joint ``joint`` (0-based) is prismatic."""
        return 0 <= joint < len(self.prismatic) and self.prismatic[joint]

    def position_unit_of(self, joint: int) -> str:
        """Unit of joint ``joint``'s coordinate: m for a prismatic joint."""
        return "m" if self.is_prismatic(joint) else self.position_unit

    def velocity_unit_of(self, joint: int) -> str:
        """Unit of joint ``joint``'s velocity: m/s for a prismatic joint."""
        return "m/s" if self.is_prismatic(joint) else self.velocity_unit

    def acceleration_unit_of(self, joint: int) -> str:
        """Unit of joint ``joint``'s acceleration (D_a, D̂a)."""
        return f"{self.velocity_unit_of(joint).split('/')[0]}/s²"

    def effort_unit_of(self, joint: int) -> str:
        """Unit of joint ``joint``'s control input: N for a prismatic joint."""
        if self.is_prismatic(joint):
            return "N"
        found = re.search(r"\[([^\]]+)\]", self.effort_label)
        return found.group(1) if found else ""

    def effort_label_of(self, joint: int) -> str:
        """Axis label of joint ``joint``'s control input, with its unit."""
        if not self.is_prismatic(joint):
            return self.effort_label
        return (
            re.sub(r"\[[^\]]+\]", "[N]", self.effort_label)
            if "[" in self.effort_label
            else (f"{self.effort_label} [N]")
        )

    def units_note(self, quantity: str) -> str:
        """The unit of a figure-wide quantity (``"position"``, ``"velocity"``): one unit, or
        both when some joints are prismatic (``"rad (m for prismatic joints)"``)."""
        unit = self.position_unit if quantity == "position" else self.velocity_unit
        if any(self.prismatic):
            other = "m" if quantity == "position" else "m/s"
            return f"{unit} ({other} for prismatic joints)"
        return unit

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


#: The layout follows the number of joints nv. A figure that gives each joint a column (the
#: disturbance figure, the torque panels) does so up to this many joints; beyond, each joint
#: gets a row (the columns would be too narrow for their titles and tick labels).
MAX_JOINT_COLUMNS = 3
#: Beyond this many rows (joints), rows are `COMPACT_ROW_FACTOR` × ``row_height`` tall,
#: so a 17-joint robot's figure stays one screen-scrollable page.
MANY_ROWS, COMPACT_ROW_FACTOR = 8, 0.7


def _row_height(n_rows: int, style: PlotStyle) -> float:
    """Height of one row of axes [in] for a figure of ``n_rows`` rows."""
    return style.row_height * (COMPACT_ROW_FACTOR if n_rows > MANY_ROWS else 1.0)


def _new_figure(n_rows: int, n_cols: int, style: PlotStyle, title: str) -> tuple[Figure, Any]:
    """A figure laid out by [`GridLayout`][ftsmc_pin.plots.layout.GridLayout] with a grid of
    axes (always a 2-D array) sharing x."""
    fig = Figure(
        figsize=(style.width, 0.9 + _row_height(n_rows, style) * n_rows),
        layout=GridLayout(),
    )
    axes = fig.subplots(n_rows, n_cols, sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes


def _legend_columns(longest: int) -> int:
    """Columns of a figure legend whose longest label has ``longest`` characters: three for
    short labels, two, one for labels that would not fit side by side."""
    return 3 if longest < 36 else 2 if longest < 56 else 1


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
            ncols=min(len(labels), _legend_columns(max(len(lab) for lab in labels))),
            fontsize="small",
            frameon=False,
        )


class PlainFormatter(Formatter):
    """Tick labels that each carry their whole value, in as few digits as tell the ticks
    apart: ``−15.492``, ``0.25``, ``2.0e-08``; no offset (``+1.549e1``) and no common factor
    (``1e-8``) written apart at the axis's end."""

    #: Beyond these magnitudes a label is written in scientific notation.
    SCIENTIFIC_ABOVE, SCIENTIFIC_BELOW = 1e5, 1e-3
    #: Most decimals (fixed) or significant digits (scientific) a label gets.
    MAX_DIGITS = 8

    def __call__(self, x: float, pos: int | None = None) -> str:
        return self.format_ticks([x])[0]

    def format_ticks(self, values: Any) -> list[str]:
        return list(_plain_labels(tuple(float(v) for v in values)))

    @staticmethod
    def _minus(text: str) -> str:
        if text.startswith("-") and float(text) == 0.0:
            text = text[1:]
        return text.replace("-", "\N{MINUS SIGN}", 1) if text.startswith("-") else text

    def get_offset(self) -> str:
        return ""


@lru_cache(maxsize=4096)
def _plain_labels(values: tuple[float, ...]) -> tuple[str, ...]:
    """The labels of [`PlainFormatter`][ftsmc_pin.plots.style.PlainFormatter] for these tick
    values (an axis asks for them at every layout step: cached)."""
    finite = sorted({v for v in values if math.isfinite(v)})
    if not finite:
        return tuple(f"{v:g}" for v in values)
    big = max(abs(finite[0]), abs(finite[-1]))
    steps = [b - a for a, b in zip(finite[:-1], finite[1:], strict=True)]
    step = min(steps) if steps else (big or 1.0)
    minus = PlainFormatter._minus
    if big >= PlainFormatter.SCIENTIFIC_ABOVE or 0.0 < big < PlainFormatter.SCIENTIFIC_BELOW:
        digits = min(max(math.ceil(math.log10(big / step)) + 1, 1), PlainFormatter.MAX_DIGITS)
        return tuple(minus("0" if v == 0 else f"{v:.{digits - 1}e}") for v in values)
    decimals = next(
        (
            d
            for d in range(PlainFormatter.MAX_DIGITS + 1)
            if all(abs(round(v, d) - v) <= 1e-6 * step for v in finite)
        ),
        PlainFormatter.MAX_DIGITS,
    )
    return tuple(minus(f"{v:.{decimals}f}") for v in values)


class InViewLocator(Locator):
    """The ticks of another locator that fall within the axis's view interval.

    Matplotlib's locators also return a tick beyond each end of the view, which the axis
    builds (a tick is a tick mark, a grid line and a label) but never draws; on a figure of
    many axes they are about a quarter of all ticks. The ticks in view, and so the figure,
    are those of the wrapped locator: a tick within a billionth of the view's width (in the
    axis's scale) of an end is kept, more than matplotlib's own test for drawing one.

    An axis asks its locators for the ticks many times while a figure is laid out and drawn
    (each measurement of the axis, of its label and of its spines); the ticks of
    matplotlib's linear and log locators depend only on the view interval and on the number
    of ticks the axis's length leaves room for (``get_tick_space``), so they are computed
    once for each pair of these (the array returned is read-only)."""

    #: A tick this close to an end of the view [fraction of its width] is in view.
    TOLERANCE = 1e-9

    def __init__(self, base: Locator) -> None:
        self.base = base
        self._cached: tuple[Any, np.ndarray] | None = None

    def set_axis(self, axis: Any) -> None:
        super().set_axis(axis)
        self.base.set_axis(axis)
        self._cached = None

    def __call__(self) -> Any:
        if self.axis is None:
            return self.base()
        key = None
        view = tuple(self.axis.get_view_interval())
        # (a log locator reads the data's smallest positive value for a view reaching 0)
        log_at_zero = isinstance(self.base, LogLocator) and min(view) <= 0
        if isinstance(self.base, (MaxNLocator, LogLocator)) and not log_at_zero:
            key = (*view, self.axis.get_tick_space())
            if self._cached is not None and self._cached[0] == key:
                return self._cached[1]
        locs = np.asarray(self.base(), dtype=float)
        if locs.size:
            transform = self.axis.get_transform()
            view = np.asarray(self.axis.get_view_interval(), float)
            lo, hi = sorted(transform.transform(view))
            slack = self.TOLERANCE * (hi - lo) if np.isfinite(hi - lo) else 0.0
            with np.errstate(all="ignore"):
                where = transform.transform(locs)
            locs = locs[~((where < lo - slack) | (where > hi + slack))]  # NaN (log 0) is kept
        if key is not None:
            locs.setflags(write=False)
            self._cached = (key, locs)
        return locs

    def set_params(self, **kwargs: Any) -> None:
        """Set the wrapped locator's parameters (``ax.locator_params`` reaches it here)."""
        self.base.set_params(**kwargs)
        self._cached = None

    def tick_values(self, vmin: float, vmax: float) -> Any:
        return self.base.tick_values(vmin, vmax)

    def view_limits(self, vmin: float, vmax: float) -> Any:
        return self.base.view_limits(vmin, vmax)

    def nonsingular(self, v0: float, v1: float) -> Any:
        return self.base.nonsingular(v0, v1)


def _plain_ticks(fig: Figure) -> None:
    """Give every linear axis of ``fig`` a [`PlainFormatter`][ftsmc_pin.plots.style.PlainFormatter]:
    no offset or common-factor text anywhere (log axes write powers of ten, without offset).
    Every axis also builds only the ticks it draws
    ([`InViewLocator`][ftsmc_pin.plots.style.InViewLocator])."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "linear":
                axis.set_major_formatter(PlainFormatter())
            for locator, setter in (
                (axis.get_major_locator(), axis.set_major_locator),
                (axis.get_minor_locator(), axis.set_minor_locator),
            ):
                if not isinstance(locator, InViewLocator):  # shared axes share their locators
                    setter(InViewLocator(locator))


def _save(fig: Figure, path: Path, style: PlotStyle) -> Path:
    """Write ``fig`` as PNG (Agg, laid out once, long lines reduced to their pixel extremes:
    see [`render_png`][ftsmc_pin.plots.render.render_png]) and return the path."""
    from .render import render_png

    return render_png(fig, path, style.dpi)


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
