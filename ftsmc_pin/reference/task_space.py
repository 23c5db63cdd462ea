r"""A path of one frame (the end effector) turned into a joint reference by inverse kinematics.

The controllers of the paper act in joint space (Ξ1 = y − y_des, Eq. 2); a manipulator's task
is usually stated for the tool. `TaskSpaceReference` bridges the two before the run:

1. **The path.** A `CirclePath`, `LinePath` or `WaypointPath` gives the
   frame's target pose T*(t) ∈ SE(3) at any time, in the world frame or relative to the pose
   the frame has at the start configuration (orientation held at the start's by default).
2. **Inverse kinematics, offline, at the control rate.** At every sample t_k = k·dt, pink's
   ``solve_ik`` (a QP, solved by daqp) computes a joint step from q_{k−1} toward T*(t_k), with
   a posture task that keeps the solution near the start configuration and the model's
   configuration limits as constraints. Aiming each step at the sample's own target (task
   gain 1) feeds the path's motion over the period forward: one solve per sample misses a
   10 cm circle on the UR5 by at most 1.4e-8 m. Then the same frame task alone (limits kept)
   is solved again from the new configuration, a few times, until the pose error is below
   1e-11 m and 1e-10 rad: a Gauss–Newton iteration on the pose (the miss falls to 6.5e-16 m).
3. **A twice-differentiable joint path.** The joint samples q_k are interpolated by a
   quintic spline (C4), which gives y_des, ẏ_des and ÿ_des exactly (Assumption 3).
4. **A check.** At every sample and at every midpoint between samples, the frame's position
   at the spline's q is compared with the path: farther than ``tolerance`` (1e-5 m) and the
   reference is refused with `PathNotFollowed`, which gives the
   time, the distance and the cause (unreachable, a joint limit or a singularity).

Units: positions in m, angles in rad, times in s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InvalidParameter, PathNotFollowed, ScenarioError
from ..interfaces import FloatArray, ReferenceSample
from ..validation import integer, nonnegative
from .base import Trajectory, _check_keys, _float_vector, _fmt
from .frame_paths import CirclePath, FramePath, LinePath, WaypointPath, _positive

if TYPE_CHECKING:
    from ..robot import Robot

#: Pose error below which the per-sample correction stops [m], [rad].
POSITION_CONVERGED = 1e-11
ORIENTATION_CONVERGED = 1e-10

#: A joint closer than this to a position limit counts as "at the limit" [rad or m].
LIMIT_MARGIN = 1e-2

#: A limit row of pink's QP whose slack is below this fraction of its bound is active.
ACTIVE_SLACK = 1e-6

#: Time constant of the posture task's pull toward the start configuration [s].
POSTURE_TIME = 1.0

#: Fraction of each joint's range kept free at both ends by `ready_configuration`.
READY_MARGIN = 0.15

#: Jacobian whose smallest singular value is below this fraction of its largest is singular.
SINGULAR_RATIO = 1e-2

#: Configurations (besides the start) at which the frame's directions of motion are sampled
#: to tell a planar arm (whose frame never leaves a plane) from a singular configuration.
MOTION_SAMPLES = 8

#: |cos| between the Jacobian's weakest direction and the radial one above which a singular
#: arm counts as stretched out (at its workspace's boundary).
STRETCHED_ALIGNMENT = 0.9


# --------------------------------------------------------------------------------------------
# start configuration


def _held_by_limit(limit, configuration, v: FloatArray, dt: float) -> FloatArray:
    """Which joints' position limits held the IK step ``v`` [rad/s or m/s] taken at
    ``configuration``: their row of pink's ``ConfigurationLimit`` is active (Δq = v dt reaches
    the largest step the limit allows, a fraction of the distance to the limit).

    Returns a boolean array, shape (nv,).
    """
    held = np.zeros(v.size, dtype=bool)
    rows = limit.compute_qp_inequalities(configuration, dt)
    if rows is None:  # no joint has a position limit
        return held
    G, h = rows
    active = h - G @ (v * dt) <= ACTIVE_SLACK * np.abs(h)
    held[np.argmax(np.abs(G[active]), axis=1)] = True
    return held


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
    robot: Robot, home: ArrayLike, frame: str | None = None, *, position_only: bool = False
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
    circle in 4 s at 1 ms on a UR5: 1.2–2.7 s measured here, more on a loaded machine).

    Args:
        robot: the nominal `Robot` (its kinematics and limits).
        path: a `FramePath` (circle, line, waypoints).
        duration: the run's length [s]; the IK covers [0, duration + 5·dt].
        dt: the sample period [s] (the control period).
        frame: the tracked frame (default: the robot's end effector).
        start: the configuration the IK starts from at t = 0 and the posture task's target
            [rad or m] (default: `ready_configuration` of the robot's neutral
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
        robot: Robot,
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
        posture_cost = nonnegative(
            "posture_cost", posture_cost, "must be a cost >= 0 (0: no pull toward the start)"
        )
        orientation_cost = nonnegative(
            "orientation_cost", orientation_cost, "must be a cost >= 0 (0: position only)"
        )
        max_corrections = integer("max_corrections", max_corrections, minimum=0)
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
        limit = ConfigurationLimit(model)
        nodes = np.empty((self.times.size, robot.nv))
        cont = robot._cont_v  # continuous joints: unwrap their angles below
        previous = self.start.copy()
        held = np.zeros(robot.nv, dtype=bool)  # joints whose limit held a step of this sample

        def step(tasks: list) -> None:
            v = pink.solve_ik(config, tasks, self.dt, solver="daqp", limits=[limit])
            np.logical_or(held, _held_by_limit(limit, config, v, self.dt), out=held)
            config.integrate_inplace(v, self.dt)

        for k, t in enumerate(self.times):
            target = self.path.pose(float(t), self.start_pose)
            frame_task.set_target(target)
            held[:] = False
            # sample 0 may start away from the path: iterate longer there
            budget = corrections if k > 0 else 50 * corrections
            try:
                step([frame_task, posture])
                for _ in range(budget):
                    err = frame_task.compute_error(config)
                    if (
                        np.linalg.norm(err[:3]) < POSITION_CONVERGED
                        and (self.position_only or np.linalg.norm(err[3:]) < ORIENTATION_CONVERGED)
                    ):  # fmt: skip
                        break
                    step([frame_task])
            except PinkError as exc:
                q = robot.joint_coordinates(config.q)
                raise PathNotFollowed(
                    float(t),
                    float(np.linalg.norm(self._pose(q).translation - target.translation)),
                    self._cause(q, target, held),
                    detail=f"pink found no solution ({type(exc).__name__})",
                ) from exc
            q = robot.joint_coordinates(config.q)
            # the spline passes through the nodes: a node off the path is refused at once
            miss = float(np.linalg.norm(self._pose(q).translation - target.translation))
            if not miss <= self.tolerance:
                raise PathNotFollowed(float(t), miss, self._cause(q, target, held))
            if cont.size:  # keep continuous joints' angles continuous in time
                q[cont] = previous[cont] + np.angle(np.exp(1j * (q[cont] - previous[cont])))
            nodes[k] = q
            previous = q
        return nodes

    def _cause(self, q: FloatArray, target: pin.SE3, held: FloatArray | None = None) -> str:
        """Why the frame misses ``target`` at ``q``: unreachable, joint limit or singularity.

        ``held``: the joints whose position limit held an IK step toward ``target`` (a boolean
        array, shape (nv,)); they count as at their limit wherever they stopped.
        """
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
        off_plane = self._out_of_motion_plane(frame_pos, target.translation)
        if off_plane is not None:
            return off_plane
        lower, upper = robot.position_limits
        gap = np.minimum(q - lower, upper - q)
        at_limit = [
            f"{robot.joint_names[j]} ({gap[j]:.2g} from it)"
            for j in range(robot.nv)
            if gap[j] < LIMIT_MARGIN or (held is not None and held[j])
        ]
        if at_limit:
            return f"joint limit: the IK is held by the position limit of {', '.join(at_limit)}"
        ratio = _jacobian_ratio(model, data, robot.configuration(q), self.frame_id,
                                self.position_only)  # fmt: skip
        if ratio < SINGULAR_RATIO:
            # the direction the position Jacobian can hardly move along: the radial one when
            # the arm is stretched out (the workspace's boundary), another one inside
            jac = pin.computeFrameJacobian(
                model, data, robot.configuration(q), self.frame_id, pin.LOCAL_WORLD_ALIGNED
            )[:3]
            weakest = np.linalg.svd(jac)[0][:, -1]
            radial = frame_pos - base
            radial = radial / max(float(np.linalg.norm(radial)), 1e-12)
            stretched = abs(float(weakest @ radial)) > STRETCHED_ALIGNMENT
            if stretched and target_dist > float(np.linalg.norm(frame_pos - base)):
                return (
                    "unreachable: the arm is stretched out toward the target (singular "
                    f"Jacobian, σ_min/σ_max = {ratio:.2g}) and the target lies farther out"
                )
            return f"singularity: the frame Jacobian lost rank (σ_min/σ_max = {ratio:.2g})"
        return (
            "unreachable: the IK did not converge to the target from the previous sample (the "
            f"target is {target_dist:.3g} m from the first joint, the chain's reach at most "
            f"{reach:.3g} m; the path may move faster than the arm can follow from there)"
        )

    def _out_of_motion_plane(self, frame_pos: FloatArray, target: FloatArray) -> str | None:
        """ "unreachable: ..." when the joints move the frame only in a plane or along a line
        (a planar arm: its position Jacobians at every configuration span fewer than 3
        directions) and ``target`` [m] lies off it; else None.

        The span is that of the Jacobians at `MOTION_SAMPLES` configurations drawn
        (seeded) within the joint limits and at the start: a direction none of them moves
        along is one no configuration does, unless it is tried by none of the samples.
        """
        robot = self.robot
        model = robot.model
        data = model.createData()
        low, high = robot.position_limits
        low = np.where(np.isfinite(low), low, -np.pi)
        high = np.where(np.isfinite(high), high, np.pi)
        rng = np.random.default_rng(0)
        samples = [self.start, *(rng.uniform(low, high) for _ in range(MOTION_SAMPLES))]
        columns = np.hstack([
            pin.computeFrameJacobian(
                model, data, robot.configuration(q), self.frame_id, pin.LOCAL_WORLD_ALIGNED
            )[:3]
            for q in samples
        ])  # fmt: skip
        u, sv, _ = np.linalg.svd(columns)
        rank = int(np.sum(sv > SINGULAR_RATIO * sv[0])) if sv.size and sv[0] > 0 else 0
        if rank >= 3:
            return None
        fixed = u[:, rank:]  # the directions the frame never moves along
        away = float(np.linalg.norm(fixed.T @ (target - frame_pos)))
        if not away > self.tolerance:
            return None
        shape = "a plane" if rank == 2 else "a line" if rank == 1 else "a point"
        return (
            f"unreachable: the joints move the frame {self.frame!r} in {shape} only (its "
            f"position Jacobian spans {rank} of 3 directions at every configuration), and the "
            f"target lies {away:.3g} m off it; put the path in the arm's plane of motion "
            "(e.g. plane = 'xz' or a centre in that plane)"
        )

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

_COMMON_KEYS = ("frame", "start", "posture_cost", "orientation_cost", "tolerance")
#: Task-space reference type -> the keys its table accepts besides ``type``.
TASK_SPACE_KEYS: dict[str, tuple[str, ...]] = {
    "circle": ("radius", "period", "plane", "centre", "path_frame", *_COMMON_KEYS),
    "line": ("length", "period", "direction", "centre", "path_frame", *_COMMON_KEYS),
    "waypoints": ("times", "positions", "orientations", "path_frame", *_COMMON_KEYS),
}
TASK_SPACE_TYPES = tuple(TASK_SPACE_KEYS)


def task_space_from_dict(
    kind: str,
    d: Mapping[str, object],
    robot: Robot | None,
    *,
    duration: float | None,
    dt: float | None,
    home: Sequence[float] | None = None,
) -> TaskSpaceReference:
    """A `TaskSpaceReference` from a scenario's ``[reference]`` table.

    ``type = "circle"`` (radius, period, plane, centre), ``"line"`` (length, period,
    direction, centre) or ``"waypoints"`` (times, positions, orientations); ``path_frame`` is
    ``start`` (default) or ``world``; and for all: frame, start (the IK's start configuration,
    default: ``home`` if given, else `ready_configuration`), posture_cost,
    orientation_cost, tolerance.
    """
    valid = TASK_SPACE_KEYS[kind]
    where = f"reference (type {kind!r})"
    _check_keys(where, d, valid)
    if robot is None or duration is None or dt is None:
        raise ScenarioError(
            f"{where}: a task-space path needs a robot ([system] kind = 'robot'), "
            "the run's duration and dt"
        )
    for key in ("frame", "path_frame"):  # an empty or non-string name would pick the default
        if key in d and not (isinstance(d[key], str) and d[key].strip()):
            raise ScenarioError(f"{where}: {key} = {d[key]!r} must be a frame name (a string)")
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
