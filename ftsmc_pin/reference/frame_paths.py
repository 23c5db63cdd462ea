r"""Paths of one frame in SE(3): a circle, a back-and-forth line, minimum-jerk waypoints.

Each `FramePath` gives the frame's target pose T*(t) at any time t [s], knowing the
pose the frame has at the start (t = 0): positions in m, angles in rad. They are the input of
`TaskSpaceReference`, which turns one into joints.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InvalidParameter
from ..interfaces import FloatArray
from ..validation import real, real_array
from .base import _float_vector, _fmt

#: Planes a circle may lie in: the two world axes (u, v) spanning it.
PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}

#: Frames in which a path's positions are given.
PATH_FRAMES = ("start", "world")

# --------------------------------------------------------------------------------------------
# paths


def _unit(name: str, value: ArrayLike) -> FloatArray:
    """A 3-vector scaled to unit length: divided by its largest entry first, so that a tiny
    one (1e-300) is normalized instead of underflowing to "zero"; only (0, 0, 0) is refused."""
    vec = _float_vector(name, value, 3)
    largest = float(np.max(np.abs(vec)))
    if largest == 0.0:
        raise InvalidParameter(name, value, "is the zero vector, which is no direction")
    scaled = vec / largest
    return scaled / float(np.linalg.norm(scaled))


def _check_frame(frame: str) -> None:
    if frame not in PATH_FRAMES:
        raise InvalidParameter("frame", frame, f"must be one of {', '.join(PATH_FRAMES)}")


def _positive(name: str, value: float) -> float:
    """``value`` as a finite float > 0 (a boolean or a string is not a number)."""
    x = real(name, value)
    if not x > 0.0:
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
    timing of `QuinticWaypoints`):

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
        arr = real_array(name, value, ndim=2, size=rows, columns=3)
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
