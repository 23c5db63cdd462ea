r"""Desired trajectories y_des(t) and time signals (Assumption 3).

Assumption 3 of the paper asks for a reference y_des that is twice differentiable, with y_des,
ẏ_des and ÿ_des known: the sliding variable (Eq. 16) uses Ξ1 = y − y_des and
Ξ2 = ẏ − ẏ_des, and the drift of the error dynamics is G(x) = g(x) − ÿ_des (Eq. 2). Every
class here gives the three **exactly** (closed-form or spline derivatives, never finite
differences) through `sample`, which the simulator calls once per control period (1 ms):

* `Sinusoids` — offset + Σ a·sin(ω t + φ) per joint. Presets: Example 1's
  y_des = sin(πt/2) (`Sinusoids.paper_example1`), Example 2's y_des of Eq. 51
  (`Sinusoids.paper_eq51`). The same class is the external torque τ_d(t) of Eq. 50
  (`Sinusoids.paper_eq50_disturbance`, read with `Sinusoids.value`).
* `sinusoids_within_limits` — sinusoids around a home configuration that provably stay
  within the joint limits (minus a margin), for arbitrary URDF robots.
* `QuinticWaypoints` — minimum-jerk segments through waypoints, at rest at each one (C2).
* `CsvTrajectory` — a recorded trajectory, interpolated by a C2 cubic spline.
* `ConstantReference` — regulation to a fixed configuration.
* `TaskSpaceReference` — a path of the end effector (`CirclePath`,
  `LinePath`, `WaypointPath`) turned into joints by pink's inverse kinematics
  and a quintic spline, checked within 1e-5 m of the path.

Scenario files build them with `reference_from_dict` and `signal_from_dict`.

Modules: ``base`` (the interface), ``sinusoids``, ``waypoints`` (quintic, constant),
``csv_file``, ``frame_paths`` (circle, line, waypoints of a frame), ``task_space`` (their
IK), ``parse`` (scenario tables).

Units: positions in rad (revolute/continuous joints) or m (prismatic), velocities in rad/s,
accelerations in rad/s², time in s. When a `Sinusoids` is used as a torque signal its
values are in N·m.

Thread safety: `sample` keeps no scratch state (each call allocates its few small
temporaries, about 1 µs in all), so one object may be shared between threads.
"""

from __future__ import annotations

from ..errors import TrajectoryError, TrajectoryFileNotFound
from .base import UNBOUNDED_LIMIT, Trajectory
from .csv_file import CsvTrajectory
from .frame_paths import CirclePath, FramePath, LinePath, WaypointPath
from .parse import reference_from_dict, signal_from_dict
from .sinusoids import SineTerm, Sinusoids, default_home, sinusoids_within_limits
from .task_space import TaskSpaceReference, ready_configuration
from .waypoints import ConstantReference, QuinticWaypoints

__all__ = [
    "CirclePath",
    "FramePath",
    "LinePath",
    "TaskSpaceReference",
    "WaypointPath",
    "ready_configuration",
    "ConstantReference",
    "CsvTrajectory",
    "QuinticWaypoints",
    "SineTerm",
    "Sinusoids",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryFileNotFound",
    "UNBOUNDED_LIMIT",
    "default_home",
    "reference_from_dict",
    "signal_from_dict",
    "sinusoids_within_limits",
]
