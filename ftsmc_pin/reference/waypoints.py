"""Minimum-jerk (quintic) segments through waypoints, and regulation to a fixed configuration."""

from __future__ import annotations

import bisect
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidParameter, ScenarioError
from ..interfaces import FloatArray, ReferenceSample
from ..validation import real_array
from .base import Trajectory, _check_keys, _float_vector, _fmt

# --------------------------------------------------------------------------------------------
# quintic waypoints


class QuinticWaypoints(Trajectory):
    r"""Minimum-jerk segments through waypoints, at rest at each waypoint.

    On [t_k, t_{k+1}], with T = t_{k+1} − t_k and τ = (t − t_k)/T:

        y = p_k + (p_{k+1} − p_k) σ(τ),   σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵,
        ẏ = (p_{k+1} − p_k) σ'(τ)/T,      σ' = 30τ² − 60τ³ + 30τ⁴,
        ÿ = (p_{k+1} − p_k) σ''(τ)/T²,    σ'' = 60τ − 180τ² + 120τ³.

    σ(0) = 0, σ(1) = 1 and σ', σ'' vanish at both ends, so the trajectory is C2 with zero
    velocity and acceleration at every waypoint. It holds the first waypoint before t_0 and the
    last after t_M.

    Args:
        times: waypoint times, strictly increasing, shape (M,) [s], M ≥ 2.
        waypoints: configurations, shape (M, nv) [rad or m].

    Raises:
        InvalidParameter: wrong shapes, non-increasing times, non-finite values.
    """

    def __init__(self, times: ArrayLike, waypoints: ArrayLike) -> None:
        t = _float_vector("times", times)
        if t.size < 2:
            raise InvalidParameter(
                "times", times, "need at least 2 waypoints (use ConstantReference for one)"
            )
        if np.any(np.diff(t) <= 0.0):
            k = int(np.flatnonzero(np.diff(t) <= 0.0)[0])
            raise InvalidParameter(
                "times", times, f"must be strictly increasing (times[{k}] >= times[{k + 1}])"
            )
        p = real_array("waypoints", waypoints, ndim=None)
        if p.ndim != 2 or p.shape[0] != t.size or p.shape[1] < 1:
            raise InvalidParameter(
                "waypoints",
                waypoints,
                f"must have shape (len(times), nv) = ({t.size}, nv), got {p.shape}",
            )
        self.times = t
        self.waypoints = p
        self._start = t[:-1]
        self._duration = np.diff(t)
        self._delta = np.diff(p, axis=0)
        self._times_list = t.tolist()
        for arr in (self.times, self.waypoints, self._start, self._duration, self._delta):
            arr.setflags(write=False)

    @property
    def nv(self) -> int:
        return int(self.waypoints.shape[1])

    def sample(self, t: float) -> ReferenceSample:
        times = self.times
        if t <= times[0]:
            return ReferenceSample(self.waypoints[0].copy(), np.zeros(self.nv), np.zeros(self.nv))
        if t >= times[-1]:
            return ReferenceSample(self.waypoints[-1].copy(), np.zeros(self.nv), np.zeros(self.nv))
        k = bisect.bisect_right(self._times_list, t) - 1
        T = self._duration[k]
        tau = (t - self._start[k]) / T
        tau2 = tau * tau
        sig = tau2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
        dsig = tau2 * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
        ddsig = tau * (60.0 + tau * (-180.0 + 120.0 * tau)) / (T * T)
        d = self._delta[k]
        return ReferenceSample(self.waypoints[k] + sig * d, dsig * d, ddsig * d)

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self._start.size - 1)
        T = self._duration[k]
        tau = np.clip((t - self._start[k]) / T, 0.0, 1.0)  # clipping = holding the ends
        sig = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        dsig = tau**2 * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
        ddsig = tau * (60.0 + tau * (-180.0 + 120.0 * tau)) / (T * T)
        d = self._delta[k]
        return (
            self.waypoints[k] + sig[:, None] * d,
            dsig[:, None] * d,
            ddsig[:, None] * d,
        )

    def describe(self) -> str:
        return (
            f"QuinticWaypoints(nv={self.nv}, {self.times.size} waypoints over "
            f"[{_fmt(self.times[0])}, {_fmt(self.times[-1])}] s, minimum jerk, at rest at each)"
        )

    DICT_KEYS = ("times", "waypoints")

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> QuinticWaypoints:
        """From ``{"times": [t0, t1, ...] [s], "waypoints": [[...], [...], ...]}``."""
        _check_keys("quintic", d, cls.DICT_KEYS)
        for key in cls.DICT_KEYS:
            if key not in d:
                raise ScenarioError(f"quintic: missing {key!r} (valid keys: times, waypoints)")
        return cls(d["times"], d["waypoints"])  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# constant


class ConstantReference(Trajectory):
    """Regulation: y_des = q*, ẏ_des = ÿ_des = 0.

    Args:
        q: the target configuration, shape (nv,) [rad or m].
    """

    def __init__(self, q: ArrayLike) -> None:
        self.q = _float_vector("q", q).copy()
        if self.q.size < 1:
            raise InvalidParameter("q", q, "needs at least one joint")
        self.q.setflags(write=False)

    @property
    def nv(self) -> int:
        return int(self.q.size)

    def sample(self, t: float) -> ReferenceSample:
        return ReferenceSample(self.q.copy(), np.zeros(self.nv), np.zeros(self.nv))

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = np.asarray(t, dtype=float).reshape(-1).size
        return np.tile(self.q, (n, 1)), np.zeros((n, self.nv)), np.zeros((n, self.nv))

    def describe(self) -> str:
        return f"ConstantReference(q = [{', '.join(_fmt(x) for x in self.q)}])"
