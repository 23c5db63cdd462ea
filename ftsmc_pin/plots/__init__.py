"""Matplotlib figures of closed-loop runs, read only from [`Result`][ftsmc_pin.result.Result].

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

Every figure is a `matplotlib.figure.Figure` built without pyplot (no global state,
no display needed; PNGs are written by the Agg canvas). Each ``*_figure`` function returns the
Figure (tests read its line data back); each ``plot_*`` function writes PNGs into a folder and
returns the paths written. Runs that diverged or were interrupted (shorter arrays, NaN, inf)
still plot: non-finite samples become gaps, the legend says where the run stopped, and the
y-range of a shared axis follows the completed runs so that one blown-up run does not flatten
the others.

Modules: ``style`` (what every figure shares), ``tracking``, ``disturbance``, ``torque``,
``cases`` (initial conditions and the sweep), ``writers`` (the ``plot_*`` PNG writers).

Assumption 1 (|h(x)| ≥ b) fails for the pendulum (PAPER-NOTES §2); when a result's ``meta``
holds ``"assumption1_violation_times"`` (sample times [s], or ``[start, end]`` pairs) those
instants are shaded on the tracking and error plots by `mark_events`.
"""

from __future__ import annotations

from ..errors import PlotError
from .cases import initial_conditions_figure, sweep_figure
from .disturbance import disturbance_figure, has_observer
from .style import (
    ARM_STYLE,
    ASSUMPTION1_KEY,
    DEFAULT_LABELS,
    PENDULUM_STYLE,
    SWEEP_X_LABEL,
    PlotStyle,
    mark_events,
)
from .torque import overlay_figure, robust_range, torque_figure, torque_panels_figure
from .tracking import error_figure, tracking_figure
from .writers import (
    plot_all,
    plot_disturbance,
    plot_errors,
    plot_initial_conditions,
    plot_overlay,
    plot_sweep,
    plot_torque_panels,
    plot_torques,
    plot_tracking,
)

__all__ = [
    "ARM_STYLE",
    "ASSUMPTION1_KEY",
    "DEFAULT_LABELS",
    "PENDULUM_STYLE",
    "PlotError",
    "PlotStyle",
    "SWEEP_X_LABEL",
    "disturbance_figure",
    "error_figure",
    "has_observer",
    "initial_conditions_figure",
    "mark_events",
    "overlay_figure",
    "plot_all",
    "plot_disturbance",
    "plot_errors",
    "plot_initial_conditions",
    "plot_overlay",
    "plot_sweep",
    "plot_torque_panels",
    "plot_torques",
    "plot_tracking",
    "robust_range",
    "sweep_figure",
    "torque_figure",
    "torque_panels_figure",
    "tracking_figure",
]
