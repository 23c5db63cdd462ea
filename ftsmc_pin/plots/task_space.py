"""The task-space figure: the end effector's commanded path against the path it followed."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..errors import PlotError
from ..result import Result
from .layout import GridLayout
from .style import ARM_STYLE, PlotStyle, _finite, _legend, _plain_ticks, _save, _series_of

#: World axes' names, for the projection's labels.
_AXES = "xyz"


def _projection_axes(target: np.ndarray) -> tuple[int, int]:
    """The two world axes along which the commanded path spreads most (its plane, for a
    circle); ties keep the axes' order."""
    spread = np.ptp(target, axis=0) if target.size else np.zeros(3)
    first, second = sorted(np.argsort(-spread, kind="stable")[:2])
    return int(first), int(second)


def task_space_figure(
    results: Sequence[Result], reference, *, style: PlotStyle | None = None
) -> Figure:
    """Left: the commanded path and each controller's end-effector path, projected on the
    two world axes the path spans most [mm, relative to the path's start]. Right: the
    distance between the end effector and the path over time [mm], log scale.

    Args:
        results: the runs (same robot) of a
            [`TaskSpaceReference`][ftsmc_pin.reference.TaskSpaceReference].
        reference: that reference (its path and the robot's kinematics).
        style: dpi and labels (default `ARM_STYLE`).
    """
    style = style or ARM_STYLE
    if not hasattr(reference, "tracking_error"):
        raise PlotError("task_space_figure needs the run's TaskSpaceReference")
    series = _series_of(results, style)
    t_all = series[0].result.t
    target = reference.target_positions(t_all)
    origin = target[0] if target.size else np.zeros(3)
    i, j = _projection_axes(target)
    fig = Figure(figsize=(style.width, 4.2), layout=GridLayout())
    proj, err_ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.4]})
    fig.suptitle(f"End effector {reference.frame!r}: {reference.path.describe()}")
    proj.plot(
        1e3 * (target[:, i] - origin[i]),
        1e3 * (target[:, j] - origin[j]),
        color="0.2",
        lw=2.4,
        alpha=0.35,
        label="commanded path",
    )
    for s in series:
        res = s.result
        if not res.n_samples:
            continue
        followed = reference.frame_positions(_finite(res.q))
        proj.plot(
            1e3 * (followed[:, i] - origin[i]),
            1e3 * (followed[:, j] - origin[j]),
            color=s.color,
            lw=1.0,
            label=s.label,
        )
        error = 1e3 * reference.tracking_error(res.t, _finite(res.q))
        err_ax.semilogy(res.t, np.where(error > 0, error, np.nan), color=s.color, lw=1.0,
                        label=s.label)  # fmt: skip
    proj.set_xlabel(f"{_AXES[i]} − {_AXES[i]}(0) [mm]")
    proj.set_ylabel(f"{_AXES[j]} − {_AXES[j]}(0) [mm]")
    proj.set_aspect("equal", adjustable="datalim")
    proj.grid(True, alpha=0.3)
    duration = float(t_all[-1]) if t_all.size else 0.0
    err_ax.axvline(0.5 * duration, color="0.5", ls=":", lw=1.0, label="T/2 (metrics window)")
    err_ax.set_xlabel("time t [s]")
    err_ax.set_ylabel("|p − p_des| [mm]")
    err_ax.grid(True, which="both", alpha=0.3)
    _legend(fig, [proj, err_ax])
    _plain_ticks(fig)
    return fig


def plot_task_space(
    results: Sequence[Result], reference, out: str | Path, *, style: PlotStyle | None = None
) -> list[Path]:
    """Write ``task_space.png`` (`task_space_figure`) into ``out``; returns its path."""
    style = style or ARM_STYLE
    return [_save(task_space_figure(results, reference, style=style), Path(out) / "task_space.png",
                  style)]  # fmt: skip
