r"""A path of one frame (the end effector) turned into a joint reference by inverse kinematics.

The controllers of the paper act in joint space (Ξ1 = y − y_des, Eq. 2); a manipulator's task
is usually stated for the tool. :class:`TaskSpaceReference` bridges the two before the run:

1. **The path.** A :class:`CirclePath`, :class:`LinePath` or :class:`WaypointPath` gives the
   frame's target pose T*(t) ∈ SE(3) at any time, in the world frame or relative to the pose
   the frame has at the start configuration (orientation held at the start's by default).
2. **Inverse kinematics, offline, at the control rate.** At every sample t_k = k·dt, pink's
   ``solve_ik`` (a QP, solved by daqp) computes a joint step from q_{k−1} toward T*(t_k), with
   a posture task that keeps the solution near the start configuration and the model's
   configuration limits as constraints. Then the same frame task alone (limits kept) is
   solved again from the new configuration, a few times, until the pose error is below
   1e-11 m and 1e-10 rad: a Gauss–Newton iteration on the pose, which removes the lag of a
   single differential-IK step (about 80 µm on a 10 cm circle in 4 s at 1 ms).
3. **A twice-differentiable joint path.** The joint samples q_k are interpolated by a
   quintic spline (C4), which gives y_des, ẏ_des and ÿ_des exactly (Assumption 3).
4. **A check.** At every sample and at every midpoint between samples, the frame's position
   at the spline's q is compared with the path: farther than ``tolerance`` (1e-5 m) and the
   reference is refused with :class:`~ftsmc_pin.errors.PathNotFollowed`, which gives the
   time, the distance and the cause (unreachable, a joint limit or a singularity).

Units: positions in m, angles in rad, times in s.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InvalidParameter, PathNotFollowed, ScenarioError
from ..interfaces import FloatArray, ReferenceSample
from .base import Trajectory, _check_keys, _float_vector, _fmt

#: Planes a circle may lie in: the two world axes (u, v) spanning it.
PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}

#: Frames in which a path's positions are given.
PATH_FRAMES = ("start", "world")

#: Pose error below which the per-sample correction stops [m], [rad].
POSITION_CONVERGED = 1e-11
ORIENTATION_CONVERGED = 1e-10

#: A joint closer than this to a position limit counts as "at the limit" [rad or m].
LIMIT_MARGIN = 1e-3

#: Time constant of the posture task's pull toward the start configuration [s].
POSTURE_TIME = 1.0

#: Fraction of each joint's range kept free at both ends by :func:`ready_configuration`.
READY_MARGIN = 0.15

#: Jacobian whose smallest singular value is below this fraction of its largest is singular.
SINGULAR_RATIO = 1e-3


# --------------------------------------------------------------------------------------------
# paths


def _unit(name: str, value: ArrayLike) -> FloatArray:
    vec = _float_vector(name, value, 3)
    norm = float(np.linalg.norm(vec))
    if not norm > 0.0:
        raise InvalidParameter(name, value, "must be a nonzero 3-vector")
    return vec / norm


def _check_frame(frame: str) -> None:
    if frame not in PATH_FRAMES:
        raise InvalidParameter("frame", frame, f"must be one of {', '.join(PATH_FRAMES)}")


def _positive(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(name, value, "must be a number") from exc
    if not (math.isfinite(x) and x > 0.0):
        raise InvalidParameter(name, value, "must be a finite number > 0")
    return x


class FramePath(ABC):
    """A target pose T*(t) of one frame, given the pose ``start`` it has at t = 0 [m, rad]."""

    @abstractmethod
    def pose(self, t: float, start: pin.SE3) -> pin.SE3:
        """Target pose at time ``t`` [s] (world frame)."""

    @abstractmethod
    def describe(self) -> str:
        """One line saying what the path is."""

    def positions_at(self, t: ArrayLike, start: pin.SE3) -> FloatArray:
        """Target positions (N, 3) [m] at the times ``t`` [s]."""
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.array([self.pose(float(x), start).translation for x in t]).reshape(-1, 3)


@dataclass(frozen=True)
class CirclePath(FramePath):
    r"""A circle at constant speed, orientation held at the start's.

    p(t) = c + r (cos ωt · u + sin ωt · v), ω = 2π / period, with (u, v) the plane's world axes
    (``xy``: x, y). ``centre`` is relative to the start position (``frame = "start"``) or in
    the world frame; by default it is the start position − r·u, so that the circle starts at
    the frame's start position (p(0) = start).

    Args:
        radius: r [m].
        period: one turn [s].
        plane: ``xy``, ``yz`` or ``xz``.
        centre: c (3,) [m], or None for the default above.
        frame: ``start`` or ``world`` (how ``centre`` is read).
    """

    radius: float
    period: float = 4.0
    plane: str = "xy"
    centre: tuple[float, float, float] | None = None
    frame: str = "start"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive("radius", self.radius))
        object.__setattr__(self, "period", _positive("period", self.period))
        if self.plane not in PLANES:
            raise InvalidParameter("plane", self.plane, f"must be one of {', '.join(PLANES)}")
        if self.centre is not None:
            object.__setattr__(self, "centre", tuple(_float_vector("centre", self.centre, 3)))
        _check_frame(self.frame)

    def _centre(self, start: pin.SE3) -> FloatArray:
        u = np.zeros(3)
        u[PLANES[self.plane][0]] = 1.0
        if self.centre is None:
            return start.translation - self.radius * u
        c = np.array(self.centre)
        return c + start.translation if self.frame == "start" else c

    def pose(self, t: float, start: pin.SE3) -> pin.SE3:
        i, j = PLANES[self.plane]
        angle = 2.0 * math.pi * t / self.period
        p = self._centre(start).copy()
        p[i] += self.radius * math.cos(angle)
        p[j] += self.radius * math.sin(angle)
        return pin.SE3(start.rotation, p)

    def describe(self) -> str:
        return (
            f"circle of radius {_fmt(self.radius)} m in the {self.plane} plane, one turn in "
            f"{_fmt(self.period)} s"
        )


@dataclass(frozen=True)
class LinePath(FramePath):
    r"""Back and forth on a straight segment, orientation held at the start's.

    p(t) = c + (L/2) sin(ωt) d, ω = 2π / period, d the unit ``direction``: it starts at the
    centre c, reaches both ends and comes back once per period.

    Args:
        length: L [m], end to end.
        period: one back-and-forth [s].
        direction: ``x``, ``y``, ``z`` or a 3-vector (normalized).
        centre: c (3,) [m]: relative to the start position (``frame = "start"``, default
            (0, 0, 0)) or in the world frame.
        frame: ``start`` or ``world``.
    """

    length: float
    period: float = 4.0
    direction: str | tuple[float, float, float] = "x"
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str = "start"

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive("length", self.length))
        object.__setattr__(self, "period", _positive("period", self.period))
        if isinstance(self.direction, str):
            if self.direction not in ("x", "y", "z"):
                raise InvalidParameter("direction", self.direction, "must be x, y, z or a 3-vector")
        else:
            object.__setattr__(self, "direction", tuple(_unit("direction", self.direction)))
        object.__setattr__(self, "centre", tuple(_float_vector("centre", self.centre, 3)))
        _check_frame(self.frame)

    def _direction(self) -> FloatArray:
        if isinstance(self.direction, str):
            d = np.zeros(3)
            d["xyz".index(self.direction)] = 1.0
            return d
        return np.array(self.direction)

    def pose(self, t: float, start: pin.SE3) -> pin.SE3:
        c = np.array(self.centre) + (start.translation if self.frame == "start" else 0.0)
        s = 0.5 * self.length * math.sin(2.0 * math.pi * t / self.period)
        return pin.SE3(start.rotation, c + s * self._direction())

    def describe(self) -> str:
        return f"line of {_fmt(self.length)} m, back and forth in {_fmt(self.period)} s"


@dataclass(frozen=True)
class WaypointPath(FramePath):
    r"""Minimum-jerk segments through poses, at rest at each one.

    On [t_k, t_{k+1}], with σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and τ = (t − t_k)/(t_{k+1} − t_k) (the
    timing of :class:`~ftsmc_pin.reference.QuinticWaypoints`):

        p(t) = p_k + σ(τ) (p_{k+1} − p_k),   R(t) = R_k exp(σ(τ) log(R_kᵀ R_{k+1})).

    Before t_0 the first pose is held, after the last time the last one.

    Args:
        times: strictly increasing (M,) [s], M ≥ 2.
        positions: (M, 3) [m]: offsets from the start position in world axes
            (``frame = "start"``) or world positions.
        orientations: None (held at the start orientation) or (M, 3) roll, pitch, yaw [rad]:
            the rotation relative to the start orientation, in the frame's own axes
            (``frame = "start"``: R_k = R_start · R(rpy_k)), or world orientations.
        frame: ``start`` or ``world``.

    Raises:
        InvalidParameter: shapes, non-increasing times, non-finite values.
    """

    times: tuple[float, ...]
    positions: tuple[tuple[float, float, float], ...]
    orientations: tuple[tuple[float, float, float], ...] | None = None
    frame: str = "start"
    _rotations: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = _float_vector("times", self.times)
        if t.size < 2:
            raise InvalidParameter("times", self.times, "need at least 2 waypoints")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            k = int(np.flatnonzero(steps <= 0.0)[0])
            raise InvalidParameter(
                "times",
                self.times,
                f"must be strictly increasing (times[{k}] = {_fmt(t[k])} s >= times[{k + 1}] "
                f"= {_fmt(t[k + 1])} s); give each waypoint a later time than the one before",
            )
        p = self._table("positions", self.positions, t.size)
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "positions", tuple(map(tuple, p.tolist())))
        if self.orientations is not None:
            r = self._table("orientations", self.orientations, t.size)
            object.__setattr__(self, "orientations", tuple(map(tuple, r.tolist())))
            rotations = tuple(pin.rpy.rpyToMatrix(*row) for row in r)
        else:
            rotations = ()
        object.__setattr__(self, "_rotations", rotations)
        _check_frame(self.frame)

    @staticmethod
    def _table(name: str, value: object, rows: int) -> FloatArray:
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidParameter(name, value, "must be a list of [x, y, z] rows") from exc
        if arr.shape != (rows, 3):
            raise InvalidParameter(
                name, value, f"must have shape (len(times), 3) = ({rows}, 3), got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidParameter(name, value, "must be finite (no NaN or inf)")
        return arr

    def _pose_k(self, k: int, start: pin.SE3) -> tuple[FloatArray, FloatArray]:
        p = np.array(self.positions[k])
        if self.frame == "start":
            p = p + start.translation
        if not self._rotations:
            return p, start.rotation
        rot = self._rotations[k]
        return p, (start.rotation @ rot if self.frame == "start" else rot)

    def pose(self, t: float, start: pin.SE3) -> pin.SE3:
        times = self.times
        if t <= times[0]:
            p, rot = self._pose_k(0, start)
            return pin.SE3(rot, p)
        if t >= times[-1]:
            p, rot = self._pose_k(len(times) - 1, start)
            return pin.SE3(rot, p)
        k = int(np.searchsorted(times, t, side="right")) - 1
        tau = (t - times[k]) / (times[k + 1] - times[k])
        sig = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        p0, r0 = self._pose_k(k, start)
        p1, r1 = self._pose_k(k + 1, start)
        rot = r0 @ pin.exp3(sig * pin.log3(r0.T @ r1))
        return pin.SE3(rot, p0 + sig * (p1 - p0))

    def describe(self) -> str:
        what = "poses" if self.orientations is not None else "positions"
        return (
            f"{len(self.times)} waypoint {what} ({self.frame} frame) over "
            f"[{_fmt(self.times[0])}, {_fmt(self.times[-1])}] s, minimum jerk"
        )


# --------------------------------------------------------------------------------------------
# start configuration


def _jacobian_ratio(model: pin.Model, data: pin.Data, q_pin: FloatArray, frame_id: int,
                    position_only: bool) -> float:  # fmt: skip
    """σ_min / σ_max of the frame's Jacobian (its position rows if ``position_only``)."""
    jac = pin.computeFrameJacobian(model, data, q_pin, frame_id, pin.LOCAL_WORLD_ALIGNED)
    if position_only:
        jac = jac[:3]
    sv = np.linalg.svd(jac, compute_uv=False)
    rank_needed = jac.shape[0]
    if sv.size < rank_needed:  # fewer joints than task coordinates: never full rank
        return 0.0
    return float(sv[rank_needed - 1] / sv[0]) if sv[0] > 0 else 0.0


def ready_configuration(
    robot, home: ArrayLike, frame: str | None = None, *, position_only: bool = False
) -> FloatArray:
    """A start configuration away from singularities, near ``home`` [rad or m].

    A robot's home (all joints at zero or at mid-range) is often singular for a task-space
    path: a UR5 at zero is stretched out, its wrist axes aligned. This returns the candidate
    ``home + a·s`` (a ∈ {0, 0.25, 0.5, 0.75, 1} rad, s = (+1, −1, +1, ...) or its opposite,
    clipped to the middle 70 % of each joint's range, so that the path has room before a
    limit) whose frame Jacobian has the largest ratio σ_min/σ_max (6 rows, or 3 with
    ``position_only``).
    """
    q_home = _float_vector("home", home, robot.nv)
    low, high = robot.position_limits
    span = np.where(np.isfinite(high - low), high - low, 0.0)
    lower = np.where(np.isfinite(low), low + READY_MARGIN * span, -np.inf)
    upper = np.where(np.isfinite(high), high - READY_MARGIN * span, np.inf)
    model = robot.model
    data = model.createData()
    frame_id = robot.frame_id(frame or robot.end_effector_frame)
    alternating = np.array([1.0 if i % 2 == 0 else -1.0 for i in range(robot.nv)])
    best, best_ratio = q_home, -1.0
    for a in (0.0, 0.25, 0.5, 0.75, 1.0):
        for sign in (1.0, -1.0):
            q = np.clip(q_home + a * sign * alternating, lower, upper)
            ratio = _jacobian_ratio(model, data, robot.configuration(q), frame_id, position_only)
            if ratio > best_ratio * (1.0 + 1e-9):
                best, best_ratio = q, ratio
            if a == 0.0:
                break
    return best


# --------------------------------------------------------------------------------------------
# the reference


class TaskSpaceReference(Trajectory):
    r"""A frame's path as a joint reference: pink IK at every sample, then a quintic spline.

    See the module docstring for the method. The IK runs in the constructor (for a 10 cm
    circle in 4 s at 1 ms on a UR5: about 1 s here).

    Args:
        robot: the nominal :class:`~ftsmc_pin.robot.Robot` (its kinematics and limits).
        path: a :class:`FramePath` (circle, line, waypoints).
        duration: the run's length [s]; the IK covers [0, duration + 5·dt].
        dt: the sample period [s] (the control period).
        frame: the tracked frame (default: the robot's end effector).
        start: the configuration the IK starts from at t = 0 and the posture task's target
            [rad or m] (default: :func:`ready_configuration` of the robot's neutral
            configuration). The path's relative positions are taken from the frame's pose
            there.
        posture_cost: weight of the posture task relative to the frame task [cost/rad].
        orientation_cost: weight of the orientation error [cost/rad] (position: 1 cost/m);
            0 tracks the position only (any orientation).
        tolerance: largest distance allowed between the path and the frame at the spline's
            q, at every sample and midpoint [m].
        max_corrections: frame-task solves per sample after the first one.

    Raises:
        PathNotFollowed: the IK and spline miss the path by more than ``tolerance``
            somewhere; the error names the time, the distance and the cause.
        InvalidParameter: bad arguments.
    """

    def __init__(
        self,
        robot,
        path: FramePath,
        *,
        duration: float,
        dt: float = 1e-3,
        frame: str | None = None,
        start: ArrayLike | None = None,
        posture_cost: float = 1e-3,
        orientation_cost: float = 1.0,
        tolerance: float = 1e-5,
        max_corrections: int = 6,
    ) -> None:
        if not isinstance(path, FramePath):
            raise InvalidParameter("path", path, "must be a CirclePath, LinePath or WaypointPath")
        duration = _positive("duration", duration)
        dt = _positive("dt", dt)
        tolerance = _positive("tolerance", tolerance)
        if not (isinstance(orientation_cost, (int, float)) and orientation_cost >= 0.0):
            raise InvalidParameter("orientation_cost", orientation_cost, "must be >= 0")
        if (
            orientation_cost == 0.0
            and isinstance(path, WaypointPath)
            and path.orientations is not None
        ):
            raise InvalidParameter(
                "orientation_cost", orientation_cost, "must be > 0 when waypoints give orientations"
            )
        self.robot = robot
        self.path = path
        self.frame = frame or robot.end_effector_frame
        self.frame_id = robot.frame_id(self.frame)
        self.dt = dt
        self.duration = duration
        self.tolerance = tolerance
        self.position_only = orientation_cost == 0.0
        if start is None:
            start = ready_configuration(
                robot, robot.neutral(), self.frame, position_only=self.position_only
            )
        self.start = _float_vector("start", start, robot.nv).copy()
        lower, upper = robot.position_limits
        if np.any(self.start < lower) or np.any(self.start > upper):
            raise InvalidParameter("start", start, "must be within the joint limits")
        self._data = robot.model.createData()
        self.start_pose = self._pose(self.start)
        n = int(math.ceil(duration / dt - 1e-9)) + 5
        self.times = dt * np.arange(n + 1)
        began = time.perf_counter()
        nodes = self._solve(posture_cost, float(orientation_cost), max_corrections)
        self.ik_seconds = time.perf_counter() - began
        from scipy.interpolate import make_interp_spline

        self._spline = make_interp_spline(self.times, nodes, k=5)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self.q_nodes = nodes
        self.residual = self._check()
        for arr in (self.times, self.q_nodes, self.start):
            arr.setflags(write=False)

    # -- kinematics ----------------------------------------------------------------------------

    def _pose(self, q: FloatArray) -> pin.SE3:
        model = self.robot.model
        pin.forwardKinematics(model, self._data, self.robot.configuration(q))
        return pin.updateFramePlacement(model, self._data, self.frame_id).copy()

    def frame_positions(self, q: ArrayLike) -> FloatArray:
        """World positions (N, 3) [m] of the tracked frame at the configurations ``q`` (N, nv)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.nv)
        return np.array([self._pose(row).translation for row in q]).reshape(-1, 3)

    def target_positions(self, t: ArrayLike) -> FloatArray:
        """The path's positions (N, 3) [m] at the times ``t`` [s]."""
        return self.path.positions_at(t, self.start_pose)

    def tracking_error(self, t: ArrayLike, q: ArrayLike) -> FloatArray:
        """Distance (N,) [m] between the frame at the configurations ``q`` (N, nv) and the
        path at the times ``t`` (N,) [s]: the task-space error of a run."""
        return np.linalg.norm(self.frame_positions(q) - self.target_positions(t), axis=1)

    def run_summary(self, t: ArrayLike, q: ArrayLike, duration: float) -> dict:
        """What a run's ``meta["task_space"]`` holds (JSON-friendly): the frame, the path,
        the end-effector error in mm (RMS and max over t ≥ duration/2, NaN → None), the
        reference's own residual [m] and the IK's wall time [s]."""
        t = np.asarray(t, dtype=float).reshape(-1)
        error = self.tracking_error(t, q) if t.size else np.zeros(0)
        steady = error[t >= 0.5 * duration]

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "frame": self.frame,
            "path": self.path.describe(),
            "ee_rms_error_mm": num(1e3 * float(np.sqrt(np.mean(steady**2))))
            if steady.size
            else None,
            "ee_max_error_mm": num(1e3 * float(np.max(steady))) if steady.size else None,
            "reference_residual_m": self.residual,
            "ik_seconds": self.ik_seconds,
        }

    # -- IK ------------------------------------------------------------------------------------

    def _solve(self, posture_cost: float, orientation_cost: float, corrections: int) -> FloatArray:
        import pink
        from pink.exceptions import PinkError
        from pink.limits import ConfigurationLimit
        from pink.tasks import FrameTask, PostureTask

        robot = self.robot
        model = robot.model
        config = pink.Configuration(model, model.createData(), robot.configuration(self.start))
        frame_task = FrameTask(self.frame, position_cost=1.0, orientation_cost=orientation_cost)
        # a gain dt/τ pulls toward the start configuration with time constant τ = 1 s
        # (gain 1 would correct the null space dead-beat, in one sample, and jump with it)
        posture = PostureTask(cost=float(posture_cost), gain=min(1.0, self.dt / POSTURE_TIME))
        posture.set_target(robot.configuration(self.start))
        limits = [ConfigurationLimit(model)]
        nodes = np.empty((self.times.size, robot.nv))
        cont = robot._cont_v  # continuous joints: unwrap their angles below
        previous = self.start.copy()
        for k, t in enumerate(self.times):
            target = self.path.pose(float(t), self.start_pose)
            frame_task.set_target(target)
            # sample 0 may start away from the path: iterate longer there
            budget = corrections if k > 0 else 50 * corrections
            try:
                v = pink.solve_ik(config, [frame_task, posture], self.dt, solver="daqp",
                                  limits=limits)  # fmt: skip
                config.integrate_inplace(v, self.dt)
                for _ in range(budget):
                    err = frame_task.compute_error(config)
                    if (
                        np.linalg.norm(err[:3]) < POSITION_CONVERGED
                        and (self.position_only or np.linalg.norm(err[3:]) < ORIENTATION_CONVERGED)
                    ):  # fmt: skip
                        break
                    v = pink.solve_ik(config, [frame_task], self.dt, solver="daqp",
                                      limits=limits)  # fmt: skip
                    config.integrate_inplace(v, self.dt)
            except PinkError as exc:
                q = robot.joint_coordinates(config.q)
                raise PathNotFollowed(
                    float(t),
                    float(np.linalg.norm(self._pose(q).translation - target.translation)),
                    self._cause(q, target),
                    detail=f"pink found no solution ({type(exc).__name__})",
                ) from exc
            q = robot.joint_coordinates(config.q)
            if cont.size:  # keep continuous joints' angles continuous in time
                q[cont] = previous[cont] + np.angle(np.exp(1j * (q[cont] - previous[cont])))
            nodes[k] = q
            previous = q
        return nodes

    def _cause(self, q: FloatArray, target: pin.SE3) -> str:
        """Why the frame misses ``target`` at ``q``: unreachable, joint limit or singularity."""
        robot = self.robot
        model = robot.model
        data = self._data
        pin.forwardKinematics(model, data, robot.configuration(q))
        frame_pos = pin.updateFramePlacement(model, data, self.frame_id).translation
        # reach: the chain's link lengths from the first joint to the frame (an upper bound)
        chain = []
        joint = model.frames[self.frame_id].parentJoint
        while joint > 0:
            chain.append(data.oMi[joint].translation.copy())
            joint = model.parents[joint]
        points = [frame_pos, *chain]
        reach = sum(
            float(np.linalg.norm(a - b)) for a, b in zip(points[:-1], points[1:], strict=True)
        )
        base = chain[-1] if chain else np.zeros(3)
        target_dist = float(np.linalg.norm(target.translation - base))
        if target_dist > reach:
            return (
                f"unreachable: the target is {target_dist:.3g} m from the first joint, beyond "
                f"the chain's reach of {reach:.3g} m"
            )
        lower, upper = robot.position_limits
        at_limit = [
            robot.joint_names[j]
            for j in range(robot.nv)
            if q[j] - lower[j] < LIMIT_MARGIN or upper[j] - q[j] < LIMIT_MARGIN
        ]
        if at_limit:
            return f"joint limit: {', '.join(at_limit)} at its position limit"
        ratio = _jacobian_ratio(model, data, robot.configuration(q), self.frame_id,
                                self.position_only)  # fmt: skip
        if ratio < SINGULAR_RATIO:
            if target_dist > float(np.linalg.norm(frame_pos - base)):
                return (
                    "unreachable: the arm is stretched out toward the target (singular "
                    f"Jacobian, σ_min/σ_max = {ratio:.2g}) and the target lies farther out"
                )
            return f"singularity: the frame Jacobian lost rank (σ_min/σ_max = {ratio:.2g})"
        return "unreachable: the IK did not converge to the target from the previous sample"

    def _check(self) -> float:
        """Largest distance [m] between the path and the frame at the spline's q, at every
        sample and midpoint; PathNotFollowed beyond ``tolerance``."""
        dt = self.dt
        t = np.sort(np.concatenate([self.times, self.times[:-1] + 0.5 * dt]))
        q = self._spline(t)
        distance = np.linalg.norm(self.frame_positions(q) - self.target_positions(t), axis=1)
        bad = np.flatnonzero(~(distance <= self.tolerance))
        if bad.size:
            i = int(bad[0])
            target = self.path.pose(float(t[i]), self.start_pose)
            raise PathNotFollowed(float(t[i]), float(distance[i]), self._cause(q[i], target))
        self.residual_samples = distance[::2]
        return float(np.max(distance))

    # -- Trajectory ----------------------------------------------------------------------------

    @property
    def nv(self) -> int:
        return int(self.robot.nv)

    def sample(self, t: float) -> ReferenceSample:
        q, v, a = self.sample_many(np.array([t]))
        return ReferenceSample(q[0], v[0], a[0])

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, v, a) of the spline at ``t`` [s]; outside [0, end] the end is held at rest."""
        t = np.asarray(t, dtype=float).reshape(-1)
        inside = (t >= self.times[0]) & (t <= self.times[-1])
        tc = np.clip(t, self.times[0], self.times[-1])
        q = self._spline(tc)
        v = np.where(inside[:, None], self._d1(tc), 0.0)
        a = np.where(inside[:, None], self._d2(tc), 0.0)
        return q, v, a

    def describe(self) -> str:
        return (
            f"TaskSpaceReference(frame {self.frame!r}: {self.path.describe()}; pink IK at "
            f"{_fmt(self.dt * 1e3)} ms + quintic spline, residual ≤ {self.residual:.2g} m)"
        )


# --------------------------------------------------------------------------------------------
# scenario tables

TASK_SPACE_TYPES = ("circle", "line", "waypoints")
_COMMON_KEYS = ("frame", "start", "posture_cost", "orientation_cost", "tolerance")
CIRCLE_KEYS = ("radius", "period", "plane", "centre", "path_frame", *_COMMON_KEYS)
LINE_KEYS = ("length", "period", "direction", "centre", "path_frame", *_COMMON_KEYS)
WAYPOINT_KEYS = ("times", "positions", "orientations", "path_frame", *_COMMON_KEYS)


def task_space_from_dict(
    kind: str,
    d: Mapping[str, object],
    robot,
    *,
    duration: float,
    dt: float,
    home: Sequence[float] | None = None,
) -> TaskSpaceReference:
    """A :class:`TaskSpaceReference` from a scenario's ``[reference]`` table.

    ``type = "circle"`` (radius, period, plane, centre), ``"line"`` (length, period,
    direction, centre) or ``"waypoints"`` (times, positions, orientations); ``path_frame`` is
    ``start`` (default) or ``world``; and for all: frame, start (the IK's start configuration,
    default: ``home`` if given, else :func:`ready_configuration`), posture_cost,
    orientation_cost, tolerance.
    """
    valid = {"circle": CIRCLE_KEYS, "line": LINE_KEYS, "waypoints": WAYPOINT_KEYS}[kind]
    where = f"reference (type {kind!r})"
    _check_keys(where, d, valid)
    required = {"circle": ("radius",), "line": ("length",), "waypoints": ("times", "positions")}
    for key in required[kind]:
        if key not in d:
            raise ScenarioError(f"{where}: missing {key!r} (valid keys: {', '.join(valid)})")
    path_keys = {k: d[k] for k in valid if k in d and k not in _COMMON_KEYS}
    if "path_frame" in path_keys:
        path_keys["frame"] = path_keys.pop("path_frame")
    path: FramePath
    if kind == "circle":
        path = CirclePath(**path_keys)  # type: ignore[arg-type]
    elif kind == "line":
        path = LinePath(**path_keys)  # type: ignore[arg-type]
    else:
        path = WaypointPath(**path_keys)  # type: ignore[arg-type]
    start = d.get("start", home)
    options = {k: d[k] for k in ("posture_cost", "orientation_cost", "tolerance") if k in d}
    return TaskSpaceReference(
        robot,
        path,
        duration=duration,
        dt=dt,
        frame=d.get("frame"),  # type: ignore[arg-type]
        start=start,  # type: ignore[arg-type]
        **options,  # type: ignore[arg-type]
    )
