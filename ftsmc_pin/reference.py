r"""Desired trajectories y_des(t) and time signals (Assumption 3).

Assumption 3 of the paper asks for a reference y_des that is twice differentiable, with y_des,
ẏ_des and ÿ_des known: the sliding variable (Eq. 16) uses Ξ1 = y − y_des and
Ξ2 = ẏ − ẏ_des, and the drift of the error dynamics is G(x) = g(x) − ÿ_des (Eq. 2). Every
class here gives the three **exactly** (closed-form or spline derivatives, never finite
differences) through :meth:`sample`, which the simulator calls once per control period (1 ms):

* :class:`Sinusoids` — offset + Σ a·sin(ω t + φ) per joint. Presets: Example 1's
  y_des = sin(πt/2) (:meth:`Sinusoids.paper_example1`), Example 2's y_des of Eq. 51
  (:meth:`Sinusoids.paper_eq51`). The same class is the external torque τ_d(t) of Eq. 50
  (:meth:`Sinusoids.paper_eq50_disturbance`, read with :meth:`Sinusoids.value`).
* :func:`sinusoids_within_limits` — sinusoids around a home configuration that provably stay
  within the joint limits (minus a margin), for arbitrary URDF robots.
* :class:`QuinticWaypoints` — minimum-jerk segments through waypoints, at rest at each one (C2).
* :class:`CsvTrajectory` — a recorded trajectory, interpolated by a C2 cubic spline.
* :class:`ConstantReference` — regulation to a fixed configuration.

Scenario files build them with :func:`reference_from_dict` and :func:`signal_from_dict`.

Units: positions in rad (revolute/continuous joints) or m (prismatic), velocities in rad/s,
accelerations in rad/s², time in s. When a :class:`Sinusoids` is used as a torque signal its
values are in N·m.

Thread safety: :meth:`sample` keeps no scratch state (each call allocates its few small
temporaries, about 1 µs in all), so one object may be shared between threads.
"""

from __future__ import annotations

import bisect
import csv
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from .errors import InvalidParameter, ScenarioError, TrajectoryError, TrajectoryFileNotFound
from .interfaces import FloatArray, ReferenceSample

__all__ = [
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

#: A joint limit whose magnitude is at least this is treated as absent [rad or m]. Pinocchio
#: stores "no limit" (continuous joints, free models) as ±numeric_limits<double>::max().
UNBOUNDED_LIMIT = 1e10

#: Fewest rows a CSV trajectory must have: with fewer, the not-a-knot cubic spline degenerates
#: to a single polynomial of degree < 3 and cannot describe a varying acceleration.
MIN_CSV_ROWS = 4


# --------------------------------------------------------------------------------------------
# helpers


def _float_vector(name: str, value: ArrayLike, nv: int | None = None) -> FloatArray:
    """``value`` as a finite 1-D float array (of length ``nv`` if given), else InvalidParameter."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(name, value, "must be a list of numbers") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise InvalidParameter(name, value, f"must be 1-D, got shape {arr.shape}")
    if nv is not None and arr.shape[0] != nv:
        raise InvalidParameter(name, value, f"must have one entry per joint ({nv}), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InvalidParameter(name, value, "must be finite (no NaN or inf)")
    return arr


def _broadcast_per_joint(name: str, value: ArrayLike, nv: int) -> FloatArray:
    """A scalar or a per-joint list as an array of shape (nv,)."""
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    return _float_vector(name, arr, nv)


def _check_keys(where: str, d: Mapping[str, object], valid: Sequence[str]) -> None:
    """Raise ScenarioError if ``d`` has a key outside ``valid``, listing the valid ones."""
    unknown = sorted(set(d) - set(valid))
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"valid keys are: {', '.join(valid)}"
        )


def _fmt(x: float) -> str:
    return f"{x:.6g}"


# --------------------------------------------------------------------------------------------
# base


class Trajectory(ABC):
    """Base of every reference here: the :class:`~ftsmc_pin.interfaces.Reference` protocol
    (``nv``, ``sample``) plus ``sample_many`` (plots, the viewer's ghost), ``describe`` and
    ``to_csv``."""

    @property
    @abstractmethod
    def nv(self) -> int:
        """Number of joints it drives."""

    @abstractmethod
    def sample(self, t: float) -> ReferenceSample:
        """y_des, ẏ_des, ÿ_des at time ``t`` [s], each of shape (nv,)."""

    @abstractmethod
    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, v, a) at the times ``t`` [s], each of shape (N, nv), vectorized."""

    @abstractmethod
    def describe(self) -> str:
        """One human-readable line saying what the trajectory is."""

    def __repr__(self) -> str:
        return self.describe()

    def to_csv(
        self, path: str | Path, t: ArrayLike, joint_names: Sequence[str] | None = None
    ) -> Path:
        """Write the positions sampled at times ``t`` [s] to a CSV file readable by
        :meth:`CsvTrajectory.from_csv`.

        The header is ``t`` then one column per joint (``joint_names`` or ``q0, q1, ...``);
        numbers are written as Python float repr (shortest exact form), so reading it back gives the
        same nodes bit for bit.

        Returns:
            The path written.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        names = _column_names(joint_names, self.nv)
        q, _, _ = self.sample_many(t)
        path = Path(path)
        with path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["t", *names])
            for ti, qi in zip(t, q, strict=True):
                writer.writerow([repr(float(ti)), *(repr(float(x)) for x in qi)])
        return path


def _column_names(joint_names: Sequence[str] | None, nv: int) -> list[str]:
    if joint_names is None:
        return [f"q{i}" for i in range(nv)]
    names = [str(n) for n in joint_names]
    if len(names) != nv:
        raise InvalidParameter("joint_names", joint_names, f"needs one name per joint ({nv})")
    return names


# --------------------------------------------------------------------------------------------
# sinusoids


@dataclass(frozen=True)
class SineTerm:
    """One term a·sin(ω t + φ) of a :class:`Sinusoids` (a cosine is φ + π/2).

    Attributes:
        amplitude: a [rad], [m] or [N·m] (the unit of the signal).
        omega: angular frequency ω [rad/s].
        phase: φ [rad].
    """

    amplitude: float
    omega: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(
                value
            ):
                raise InvalidParameter(name, value, "a sine term needs a finite number")


class Sinusoids(Trajectory):
    r"""Per joint i: y_i(t) = c_i + Σ_k a_ik sin(ω_ik t + φ_ik).

    Derivatives are exact: ẏ_i = Σ a ω cos(ω t + φ), ÿ_i = −Σ a ω² sin(ω t + φ). The terms of
    all joints are stored as flat arrays and evaluated together (one sin and one cos over all
    terms, then three small matrix-vector products), so :meth:`sample` costs a few µs.

    Also used for the external torque τ_d(t) (Eq. 50), of which only :meth:`value` is read.

    Args:
        terms: one list per joint of :class:`SineTerm` or (amplitude, omega, phase) tuples; a
            joint with an empty list is constant. ``len(terms)`` is nv.
        offset: c, shape (nv,) [rad] (zeros by default).
        name: short label for :meth:`describe` (e.g. "paper Eq. 51").

    Raises:
        InvalidParameter: no joints, wrong offset length, non-finite values.
    """

    def __init__(
        self,
        terms: Sequence[Sequence[SineTerm | tuple[float, ...]]],
        offset: ArrayLike | None = None,
        name: str = "sinusoids",
    ) -> None:
        nv = len(terms)
        if nv < 1:
            raise InvalidParameter("terms", terms, "give one (possibly empty) list per joint")
        self._nv = nv
        self.name = str(name)
        self.offset = (
            np.zeros(nv) if offset is None else _float_vector("offset", offset, nv)
        ).copy()
        parsed: list[list[SineTerm]] = []
        for joint_terms in terms:
            parsed.append([tm if isinstance(tm, SineTerm) else SineTerm(*tm) for tm in joint_terms])
        self.terms: tuple[tuple[SineTerm, ...], ...] = tuple(tuple(p) for p in parsed)
        joint = [i for i, p in enumerate(parsed) for _ in p]
        flat = [tm for p in parsed for tm in p]
        n_terms = len(flat)
        self._omega = np.array([tm.omega for tm in flat], dtype=float)
        self._phase = np.array([tm.phase for tm in flat], dtype=float)
        amp = np.array([tm.amplitude for tm in flat], dtype=float)
        # Selection matrices, shape (nv, K): y = c + A_q sin θ, ẏ = A_v cos θ, ÿ = A_a sin θ.
        self._a_q = np.zeros((nv, n_terms))
        self._a_q[joint, np.arange(n_terms)] = amp
        self._a_v = self._a_q * self._omega
        self._a_a = -self._a_q * self._omega**2
        for arr in (self.offset, self._omega, self._phase, self._a_q, self._a_v, self._a_a):
            arr.setflags(write=False)

    @property
    def nv(self) -> int:
        """Number of joints (or torque channels)."""
        return self._nv

    def sample(self, t: float) -> ReferenceSample:
        """y, ẏ, ÿ at time ``t`` [s] (closed form)."""
        theta = self._omega * t
        theta += self._phase
        s = np.sin(theta)
        q = self._a_q @ s
        q += self.offset
        return ReferenceSample(q=q, v=self._a_v @ np.cos(theta), a=self._a_a @ s)

    def value(self, t: float) -> FloatArray:
        """y(t) only, shape (nv,): the fast path for a torque signal τ_d(t) [N·m]."""
        theta = self._omega * t
        theta += self._phase
        q = self._a_q @ np.sin(theta)
        q += self.offset
        return q

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(y, ẏ, ÿ) at times ``t`` [s], each of shape (N, nv)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        theta = np.outer(t, self._omega) + self._phase
        s = np.sin(theta)
        return s @ self._a_q.T + self.offset, np.cos(theta) @ self._a_v.T, s @ self._a_a.T

    def describe(self) -> str:
        parts = []
        for i, joint_terms in enumerate(self.terms):
            expr = [_fmt(self.offset[i])] if self.offset[i] != 0.0 or not joint_terms else []
            expr += [
                f"{_fmt(tm.amplitude)}·sin({_fmt(tm.omega)}t{tm.phase:+.6g})" for tm in joint_terms
            ]
            parts.append(f"y{i} = " + " + ".join(expr).replace("+ -", "− "))
        return f"Sinusoids[{self.name}]({'; '.join(parts)})"

    # -- constructors ------------------------------------------------------------------------

    @classmethod
    def zero(cls, nv: int) -> Sinusoids:
        """The zero signal on ``nv`` channels (no external disturbance)."""
        if int(nv) < 1:
            raise InvalidParameter("nv", nv, "needs at least one channel")
        return cls([[] for _ in range(int(nv))], name="zero")

    @classmethod
    def paper_example1(cls) -> Sinusoids:
        """Example 1's reference y_des = sin(πt/2) [rad] (one joint, the pendulum of Eq. 42)."""
        return cls([[SineTerm(1.0, math.pi / 2.0, 0.0)]], name="paper Example 1")

    @classmethod
    def paper_eq51(cls) -> Sinusoids:
        r"""Example 2's reference, Eq. (51) [rad]:

        y_des = [0.2 cos(0.7t) + 0.2 cos(0.5t − 0.2),  0.2 cos(0.5t − 0.2) − 0.2 cos(0.7t)].
        """
        half_pi = math.pi / 2.0
        return cls(
            [
                [SineTerm(0.2, 0.7, half_pi), SineTerm(0.2, 0.5, half_pi - 0.2)],
                [SineTerm(0.2, 0.5, half_pi - 0.2), SineTerm(-0.2, 0.7, half_pi)],
            ],
            name="paper Eq. 51",
        )

    @classmethod
    def paper_eq50_disturbance(cls) -> Sinusoids:
        r"""Example 2's external torque, Eq. (50) [N·m]:

        τ_d = [6 sin(2t) + 2 cos(πt),  5 cos(2t) + sin(πt)].
        """
        half_pi = math.pi / 2.0
        return cls(
            [
                [SineTerm(6.0, 2.0, 0.0), SineTerm(2.0, math.pi, half_pi)],
                [SineTerm(5.0, 2.0, half_pi), SineTerm(1.0, math.pi, 0.0)],
            ],
            name="paper Eq. 50",
        )

    #: Keys of :meth:`from_dict`.
    DICT_KEYS = ("offset", "nv", "terms", "name")
    #: Keys of one entry of ``terms`` in :meth:`from_dict`.
    TERM_KEYS = ("joint", "amplitude", "omega", "phase", "kind")

    @classmethod
    def from_dict(cls, d: Mapping[str, object], nv: int | None = None) -> Sinusoids:
        """Build from a TOML-friendly table.

        Format (every key optional except that nv must be known one way or another)::

            offset = [0.0, 0.1]          # c, one per joint [rad] (default zeros)
            nv = 2                       # number of joints, if no offset is given
            [[terms]]                    # any number of terms
            joint = 0                    # 0-based joint index
            amplitude = 0.2              # a [rad] (or [N·m] for a torque signal)
            omega = 0.7                  # ω [rad/s]
            phase = 0.0                  # φ [rad] (default 0)
            kind = "cos"                 # "sin" (default) or "cos" = phase + π/2

        nv is taken from, in order: ``offset``'s length, ``nv``, the ``nv`` argument (the
        robot's), the largest ``joint`` + 1; any two that disagree are an error.

        Raises:
            ScenarioError: unknown key, joint out of range, inconsistent nv, bad value.
        """
        _check_keys("sinusoids", d, cls.DICT_KEYS)
        raw_terms = d.get("terms", [])
        if not isinstance(raw_terms, Sequence) or isinstance(raw_terms, str):
            raise ScenarioError("sinusoids.terms must be a list of tables")
        candidates: list[tuple[str, int]] = []
        if "offset" in d:
            try:
                offset = _float_vector("sinusoids.offset", d["offset"])
            except InvalidParameter as exc:
                raise ScenarioError(str(exc)) from exc
            candidates.append(("len(offset)", offset.size))
        else:
            offset = None
        if "nv" in d:
            candidates.append(("nv key", int(d["nv"])))  # type: ignore[call-overload]
        if nv is not None:
            candidates.append(("robot nv", int(nv)))
        parsed: list[tuple[int, SineTerm]] = []
        for k, term in enumerate(raw_terms):
            if not isinstance(term, Mapping):
                raise ScenarioError(f"sinusoids.terms[{k}] must be a table, got {term!r}")
            _check_keys(f"sinusoids.terms[{k}]", term, cls.TERM_KEYS)
            for key in ("joint", "amplitude", "omega"):
                if key not in term:
                    raise ScenarioError(f"sinusoids.terms[{k}] is missing {key!r}")
            kind = term.get("kind", "sin")
            if kind not in ("sin", "cos"):
                raise ScenarioError(f"sinusoids.terms[{k}].kind = {kind!r}: use 'sin' or 'cos'")
            joint = term["joint"]
            if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or joint < 0:
                raise ScenarioError(f"sinusoids.terms[{k}].joint = {joint!r}: needs an int >= 0")
            try:
                phase = float(term.get("phase", 0.0)) + (math.pi / 2.0 if kind == "cos" else 0.0)
                st = SineTerm(float(term["amplitude"]), float(term["omega"]), phase)
            except (TypeError, ValueError) as exc:
                raise ScenarioError(f"sinusoids.terms[{k}]: {exc}") from exc
            parsed.append((int(joint), st))
        if not candidates:
            if not parsed:
                raise ScenarioError("sinusoids: give 'offset', 'nv' or at least one term")
            candidates.append(("largest joint + 1", max(j for j, _ in parsed) + 1))
        n = candidates[0][1]
        for label, value in candidates[1:]:
            if value != n:
                raise ScenarioError(
                    f"sinusoids: inconsistent number of joints: {candidates[0][0]} = {n} "
                    f"but {label} = {value}"
                )
        if n < 1:
            raise ScenarioError(f"sinusoids: nv = {n}, needs at least one joint")
        per_joint: list[list[SineTerm]] = [[] for _ in range(n)]
        for joint, st in parsed:
            if joint >= n:
                raise ScenarioError(
                    f"sinusoids: term for joint {joint} but there are only {n} joints (0..{n - 1})"
                )
            per_joint[joint].append(st)
        return cls(per_joint, offset=offset, name=str(d.get("name", "sinusoids")))


# --------------------------------------------------------------------------------------------
# sinusoids within joint limits


def _limits(
    lower: ArrayLike, upper: ArrayLike, nv: int | None = None
) -> tuple[FloatArray, FloatArray]:
    """Lower/upper limits as arrays with ±inf for absent limits (|limit| ≥ UNBOUNDED_LIMIT)."""
    lo = np.array(lower, dtype=float).reshape(-1)
    up = np.array(upper, dtype=float).reshape(-1)
    if nv is not None and (lo.size != nv or up.size != nv):
        raise InvalidParameter("lower/upper", (lower, upper), f"need one limit per joint ({nv})")
    if lo.size != up.size:
        raise InvalidParameter("lower/upper", (lower, upper), "must have the same length")
    if np.any(np.isnan(lo)) or np.any(np.isnan(up)):
        raise InvalidParameter("lower/upper", (lower, upper), "contain NaN")
    lo = np.where(lo <= -UNBOUNDED_LIMIT, -np.inf, lo)
    up = np.where(up >= UNBOUNDED_LIMIT, np.inf, up)
    if np.any(lo > up):
        bad = np.flatnonzero(lo > up).tolist()
        raise InvalidParameter("lower/upper", (lower, upper), f"lower > upper at joints {bad}")
    return lo, up


def default_home(
    lower: ArrayLike, upper: ArrayLike, amplitude: ArrayLike = 0.0, margin: float = 0.0
) -> FloatArray:
    """A home configuration with room to move: the middle of finite limits, 0 for unbounded
    joints, and for a joint limited on one side only, 0 or (if that is too close to the limit)
    the limit moved inwards by ``amplitude + margin`` [rad].
    """
    lo, up = _limits(lower, upper)
    amp = _broadcast_per_joint("amplitude", amplitude, lo.size)
    home = np.zeros(lo.size)
    both = np.isfinite(lo) & np.isfinite(up)
    home[both] = 0.5 * (lo[both] + up[both])
    only_lo = np.isfinite(lo) & ~np.isfinite(up)
    home[only_lo] = np.maximum(0.0, lo[only_lo] + amp[only_lo] + margin)
    only_up = ~np.isfinite(lo) & np.isfinite(up)
    home[only_up] = np.minimum(0.0, up[only_up] - amp[only_up] - margin)
    return home


def sinusoids_within_limits(
    home: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    amplitude: ArrayLike = 0.3,
    periods: Sequence[float] = (8.0, 3.0),
    margin: float = 0.05,
    detune: float = 0.15,
) -> Sinusoids:
    r"""Sums of sinusoids around ``home`` that stay inside [lower + margin, upper − margin].

    Joint i follows y_i(t) = home_i + Σ_k (A_i/K) sin(ω_ik t), k = 1..K = len(periods), with
    ω_ik = 2π(1 + detune·i)/periods[k] (the detuning keeps joints from moving in lockstep).
    Since |Σ_k (A_i/K) sin(·)| ≤ A_i, choosing

        A_i = min(amplitude_i, home_i − lower_i − margin, upper_i − margin − home_i)

    guarantees the limits at all times (up to floating-point rounding). Absent limits (±inf,
    or |limit| ≥ :data:`UNBOUNDED_LIMIT`, as Pinocchio stores continuous joints) impose no
    bound, so A_i = amplitude_i there. y(0) = home.

    Args:
        home: centre configuration, shape (nv,) [rad or m].
        lower, upper: joint limits, shape (nv,) [rad or m].
        amplitude: requested total amplitude A, scalar or (nv,) [rad or m]; reduced per joint
            to fit the limits.
        periods: periods of the K terms [s] (> 0).
        margin: distance kept from each finite limit [rad or m] (≥ 0).
        detune: relative frequency increase per joint index (≥ 0).

    Raises:
        InvalidParameter: home outside the limits or closer than ``margin`` to one, bad
            shapes, non-positive period, negative margin/amplitude.
    """
    home_arr = _float_vector("home", home)
    nv = home_arr.size
    lo, up = _limits(lower, upper, nv)
    amp = _broadcast_per_joint("amplitude", amplitude, nv)
    if np.any(amp < 0.0):
        raise InvalidParameter("amplitude", amplitude, "must be >= 0")
    if not (math.isfinite(margin) and margin >= 0.0):
        raise InvalidParameter("margin", margin, "must be a finite number >= 0 [rad or m]")
    if not (math.isfinite(detune) and detune >= 0.0):
        raise InvalidParameter("detune", detune, "must be a finite number >= 0")
    per = _float_vector("periods", periods)
    if per.size == 0 or np.any(per <= 0.0):
        raise InvalidParameter("periods", periods, "need at least one period, all > 0 s")
    outside = (home_arr < lo) | (home_arr > up)
    if np.any(outside):
        j = np.flatnonzero(outside).tolist()
        raise InvalidParameter(
            "home",
            home_arr.tolist(),
            f"joints {j} are outside their limits [{lo[j].tolist()}, {up[j].tolist()}]; "
            "give a home configuration inside the joint limits",
        )
    room = np.minimum(home_arr - lo - margin, up - margin - home_arr)
    if np.any(room < 0.0):
        j = np.flatnonzero(room < 0.0).tolist()
        raise InvalidParameter(
            "home",
            home_arr.tolist(),
            f"joints {j} are closer than margin = {margin} to a limit; move home inwards "
            "or reduce the margin",
        )
    total = np.minimum(amp, room)  # room is +inf for unbounded joints
    n_terms = per.size
    terms = [
        [
            SineTerm(float(total[i] / n_terms), 2.0 * math.pi * (1.0 + detune * i) / float(p))
            for p in per
        ]
        for i in range(nv)
    ]
    return Sinusoids(terms, offset=home_arr, name="within limits")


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
        try:
            p = np.array(waypoints, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidParameter("waypoints", waypoints, "must be a (M, nv) array") from exc
        if p.ndim != 2 or p.shape[0] != t.size or p.shape[1] < 1:
            raise InvalidParameter(
                "waypoints",
                waypoints,
                f"must have shape (len(times), nv) = ({t.size}, nv), got {p.shape}",
            )
        if not np.all(np.isfinite(p)):
            raise InvalidParameter("waypoints", waypoints, "must be finite (no NaN or inf)")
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
# CSV trajectory


class CsvTrajectory(Trajectory):
    r"""A sampled trajectory, interpolated by a C2 cubic spline per joint.

    y(t) is the cubic spline through the nodes (t_j, y_j) (``scipy.interpolate.CubicSpline``,
    not-a-knot by default); ẏ and ÿ are its exact derivatives, continuous on [t_0, t_N]. The
    spline passes through the nodes exactly; between them the interpolation error of a smooth
    trajectory is O(h⁴) in position (h = node spacing).

    Outside [t_0, t_N], ``outside="hold"`` holds the end position with zero velocity and
    acceleration (continuous in position only, unless the recording starts and ends at rest:
    use ``bc_type="clamped"`` for zero end velocity); ``outside="extrapolate"`` continues the
    end cubics.

    Args:
        times: node times, strictly increasing, shape (N,) [s], N ≥ 4.
        positions: node positions, shape (N, nv) [rad or m].
        joint_names: column names (for :meth:`describe` and :meth:`to_csv`).
        bc_type: spline end condition: "not-a-knot", "natural" (ÿ = 0 at the ends) or
            "clamped" (ẏ = 0 at the ends).
        outside: "hold" or "extrapolate".
        source: where the data came from (for :meth:`describe`).

    Raises:
        TrajectoryError: too few rows, non-increasing times, NaN, wrong shapes, bad option.
    """

    BC_TYPES = ("not-a-knot", "natural", "clamped")
    OUTSIDE = ("hold", "extrapolate")

    def __init__(
        self,
        times: ArrayLike,
        positions: ArrayLike,
        joint_names: Sequence[str] | None = None,
        bc_type: str = "not-a-knot",
        outside: str = "hold",
        source: str = "arrays",
    ) -> None:
        t = np.array(times, dtype=float).reshape(-1)
        y = np.array(positions, dtype=float)
        if y.ndim == 1:
            y = y[:, None]
        if y.ndim != 2 or y.shape[0] != t.size or y.shape[1] < 1:
            raise TrajectoryError(
                f"{source}: positions must have shape (len(times), nv) = ({t.size}, nv), "
                f"got {y.shape}"
            )
        if t.size < MIN_CSV_ROWS:
            raise TrajectoryError(
                f"{source}: too few rows ({t.size}); a C2 spline trajectory needs at least "
                f"{MIN_CSV_ROWS} samples"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            bad = sorted(
                set(np.flatnonzero(~np.isfinite(t)).tolist())
                | set(np.flatnonzero(~np.all(np.isfinite(y), axis=1)).tolist())
            )
            raise TrajectoryError(f"{source}: NaN or inf in data rows {bad[:10]} (0-based)")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            k = int(np.flatnonzero(steps <= 0.0)[0])
            raise TrajectoryError(
                f"{source}: time must be strictly increasing, but t[{k}] = {float(t[k])!r} >= "
                f"t[{k + 1}] = {float(t[k + 1])!r} (data rows {k} and {k + 1}, 0-based)"
            )
        if bc_type not in self.BC_TYPES:
            raise TrajectoryError(f"bc_type = {bc_type!r}: use one of {', '.join(self.BC_TYPES)}")
        if outside not in self.OUTSIDE:
            raise TrajectoryError(f"outside = {outside!r}: use one of {', '.join(self.OUTSIDE)}")
        self.joint_names = tuple(_column_names(joint_names, y.shape[1]))
        self.times = t
        self.positions = y
        self.bc_type = bc_type
        self.outside = outside
        self.source = source
        self.spline = CubicSpline(t, y, axis=0, bc_type=bc_type, extrapolate=True)
        # c[m, k, j] multiplies (t − t_k)^(3−m) on segment k.
        self._c = np.ascontiguousarray(self.spline.c)
        # Per segment (4, nv) blocks, contiguous, so sample() slices one row of this array.
        self._c_seg = np.ascontiguousarray(self._c.transpose(1, 0, 2))
        self._last = self._c.shape[1] - 1
        self._times_list = t.tolist()  # bisect on a list beats np.searchsorted for one scalar
        for arr in (self.times, self.positions, self._c, self._c_seg):
            arr.setflags(write=False)
        self._zeros = np.zeros(self.nv)
        self._zeros.setflags(write=False)

    @property
    def nv(self) -> int:
        return int(self.positions.shape[1])

    def sample(self, t: float) -> ReferenceSample:
        times = self.times
        if self.outside == "hold":
            if t < times[0]:
                return ReferenceSample(
                    self.positions[0].copy(), self._zeros.copy(), self._zeros.copy()
                )
            if t > times[-1]:
                return ReferenceSample(
                    self.positions[-1].copy(), self._zeros.copy(), self._zeros.copy()
                )
        k = min(max(bisect.bisect_right(self._times_list, t) - 1, 0), self._last)
        h = t - self._times_list[k]
        h2 = h * h
        # Rows: d^n/dh^n of [h³, h², h, 1] for n = 0, 1, 2; one (3, 4) @ (4, nv) product.
        powers = np.array(
            [[h2 * h, h2, h, 1.0], [3.0 * h2, 2.0 * h, 1.0, 0.0], [6.0 * h, 2.0, 0.0, 0.0]]
        )
        out = powers @ self._c_seg[k]
        if t == self._times_list[-1]:
            out[0] = self.positions[-1]  # the last node exactly, not via rounding
        return ReferenceSample(out[0], out[1], out[2])

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self._last)
        h = (t - self.times[k])[:, None]
        c0, c1, c2, c3 = self._c[:, k, :]
        q = ((c0 * h + c1) * h + c2) * h + c3
        v = (3.0 * c0 * h + 2.0 * c1) * h + c2
        a = 6.0 * c0 * h + 2.0 * c1
        q[t == self.times[-1]] = self.positions[-1]  # the last node exactly, not via rounding
        if self.outside == "hold":
            before = t < self.times[0]
            after = t > self.times[-1]
            q[before] = self.positions[0]
            q[after] = self.positions[-1]
            v[before | after] = 0.0
            a[before | after] = 0.0
        return q, v, a

    def describe(self) -> str:
        return (
            f"CsvTrajectory({self.source}: nv={self.nv} [{', '.join(self.joint_names)}], "
            f"{self.times.size} samples over [{_fmt(self.times[0])}, {_fmt(self.times[-1])}] s, "
            f"cubic spline {self.bc_type}, {self.outside} outside)"
        )

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        joint_names: Sequence[str] | None = None,
        nv: int | None = None,
        bc_type: str = "not-a-knot",
        outside: str = "hold",
    ) -> CsvTrajectory:
        """Read a CSV file: a header row ``t,<name>,<name>,...`` then one row per sample.

        Blank lines and lines starting with ``#`` are skipped. The first header cell must be
        ``t`` (or ``time``); the other names are free.

        Args:
            path: the CSV file.
            joint_names: if given, the columns to use, in this order (others are ignored).
            nv: if given, the number of joint columns the file must have (without
                ``joint_names``) or the number of names (with them).
            bc_type, outside: see :class:`CsvTrajectory`.

        Raises:
            TrajectoryFileNotFound: the file does not exist.
            TrajectoryError: missing header, wrong column count, unknown joint name,
                non-numeric cell, NaN, non-monotonic time, too few rows.
        """
        path = Path(path)
        if not path.is_file():
            raise TrajectoryFileNotFound(
                f"trajectory file {str(path)!r} not found (absolute: {path.absolute()}); "
                "relative paths in a scenario are resolved from the scenario's folder"
            )
        with path.open(newline="") as f:
            rows = [
                (lineno, [cell.strip() for cell in row])
                for lineno, row in enumerate(csv.reader(f), start=1)
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
            ]
        if not rows:
            raise TrajectoryError(f"{path}: empty file; expected a header row 't,<joint>,...'")
        header_line, header = rows[0]
        if header[0].lower() not in ("t", "time"):
            raise TrajectoryError(
                f"{path}:{header_line}: the first row must be a header whose first column is "
                f"'t' (then one column per joint), got {header!r}"
            )
        names = header[1:]
        if not names:
            raise TrajectoryError(f"{path}: no joint columns after 't' in the header")
        if len(set(names)) != len(names):
            raise TrajectoryError(f"{path}: duplicate column names in header {names!r}")
        if joint_names is not None:
            wanted = [str(n) for n in joint_names]
            missing = [n for n in wanted if n not in names]
            if missing:
                raise TrajectoryError(
                    f"{path}: joint column(s) {missing!r} not in the header; columns are: "
                    f"{', '.join(names)}"
                )
            columns = [names.index(n) + 1 for n in wanted]
        else:
            wanted = names
            columns = list(range(1, len(names) + 1))
        if nv is not None and len(wanted) != nv:
            raise TrajectoryError(
                f"{path}: wrong column count: {len(wanted)} joint column(s) "
                f"{wanted!r} but the robot has nv = {nv}"
            )
        data = np.empty((len(rows) - 1, len(header)))
        for r, (lineno, row) in enumerate(rows[1:]):
            if len(row) != len(header):
                raise TrajectoryError(
                    f"{path}:{lineno}: wrong column count: {len(row)} value(s), the header has "
                    f"{len(header)}"
                )
            try:
                data[r] = [float(c) for c in row]
            except ValueError as exc:
                raise TrajectoryError(f"{path}:{lineno}: non-numeric value ({exc})") from exc
        nan_rows = np.flatnonzero(~np.all(np.isfinite(data[:, [0, *columns]]), axis=1))
        if nan_rows.size:
            lines = [rows[1 + i][0] for i in nan_rows[:10]]
            raise TrajectoryError(f"{path}: NaN or inf on line(s) {lines}")
        steps = np.diff(data[:, 0])
        if np.any(steps <= 0.0):
            i = int(np.flatnonzero(steps <= 0.0)[0])
            raise TrajectoryError(
                f"{path}:{rows[2 + i][0]}: time must be strictly increasing, but "
                f"t = {float(data[i + 1, 0])!r} follows t = {float(data[i, 0])!r} "
                f"(line {rows[1 + i][0]})"
            )
        return cls(
            data[:, 0],
            data[:, columns],
            joint_names=wanted,
            bc_type=bc_type,
            outside=outside,
            source=str(path),
        )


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


# --------------------------------------------------------------------------------------------
# factories for scenario files

REFERENCE_TYPES = (
    "sinusoids",
    "paper_eq51",
    "paper_example1",
    "within_limits",
    "quintic",
    "csv",
    "constant",
)
WITHIN_LIMITS_KEYS = ("home", "lower", "upper", "amplitude", "periods", "margin", "detune")
CSV_KEYS = ("path", "joint_names", "bc_type", "outside")
SIGNAL_TYPES = ("sinusoids", "paper_eq50", "zero")


def _split_type(d: Mapping[str, object], where: str, valid: Sequence[str]) -> tuple[str, dict]:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where} must be a table, got {d!r}")
    if "type" not in d:
        raise ScenarioError(f"{where} needs a 'type' key, one of: {', '.join(valid)}")
    kind = d["type"]
    if kind not in valid:
        raise ScenarioError(f"{where}.type = {kind!r} is unknown; valid types: {', '.join(valid)}")
    rest = {k: v for k, v in d.items() if k != "type"}
    return str(kind), rest


def reference_from_dict(
    d: Mapping[str, object],
    nv: int | None = None,
    robot_limits: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    home: ArrayLike | None = None,
    base_dir: str | Path | None = None,
) -> Trajectory:
    """Build a reference from a scenario table keyed by ``type``.

    Types and their keys (anything else is an error that lists the valid keys):

    * ``sinusoids``: see :meth:`Sinusoids.from_dict` (offset, nv, terms, name).
    * ``paper_eq51``, ``paper_example1``: no other key.
    * ``within_limits``: home, lower, upper, amplitude, periods, margin, detune (see
      :func:`sinusoids_within_limits`); lower/upper default to ``robot_limits``, home to the
      ``home`` argument, else :func:`default_home`.
    * ``quintic``: times, waypoints.
    * ``csv``: path (relative to ``base_dir``), joint_names, bc_type, outside.
    * ``constant``: q (defaults to the ``home`` argument).

    Args:
        d: the table.
        nv: the robot's number of joints; the reference must match it.
        robot_limits: (lower, upper) joint limits [rad or m], e.g. from the Pinocchio model.
        home: the robot's home configuration [rad or m].
        base_dir: folder against which a relative CSV path is resolved (the scenario's).

    Raises:
        ScenarioError: unknown type or key, missing value, nv mismatch, invalid value.
        TrajectoryFileNotFound: the CSV file does not exist.
    """
    kind, rest = _split_type(d, "reference", REFERENCE_TYPES)
    where = f"reference (type {kind!r})"
    try:
        ref: Trajectory
        if kind == "sinusoids":
            ref = Sinusoids.from_dict(rest, nv=nv)
        elif kind in ("paper_eq51", "paper_example1"):
            _check_keys(where, rest, ())
            ref = Sinusoids.paper_eq51() if kind == "paper_eq51" else Sinusoids.paper_example1()
        elif kind == "within_limits":
            _check_keys(where, rest, WITHIN_LIMITS_KEYS)
            if robot_limits is not None:
                lower, upper = robot_limits
            else:
                lower, upper = None, None
            lower = rest.get("lower", lower)
            upper = rest.get("upper", upper)
            if lower is None or upper is None:
                raise ScenarioError(
                    f"{where}: joint limits unknown; give 'lower' and 'upper' or a robot"
                )
            options = {
                k: rest[k] for k in ("amplitude", "periods", "margin", "detune") if k in rest
            }
            h = rest.get("home", home)
            if h is None:
                h = default_home(
                    lower,  # type: ignore[arg-type]
                    upper,  # type: ignore[arg-type]
                    amplitude=options.get("amplitude", 0.3),  # type: ignore[arg-type]
                    margin=float(options.get("margin", 0.05)),  # type: ignore[arg-type]
                )
            ref = sinusoids_within_limits(h, lower, upper, **options)  # type: ignore[arg-type]
        elif kind == "quintic":
            ref = QuinticWaypoints.from_dict(rest)
        elif kind == "csv":
            _check_keys(where, rest, CSV_KEYS)
            if "path" not in rest:
                raise ScenarioError(f"{where}: missing 'path' (valid keys: {', '.join(CSV_KEYS)})")
            path = Path(str(rest["path"]))
            if base_dir is not None and not path.is_absolute():
                path = Path(base_dir) / path
            ref = CsvTrajectory.from_csv(
                path,
                joint_names=rest.get("joint_names"),  # type: ignore[arg-type]
                nv=nv,
                bc_type=str(rest.get("bc_type", "not-a-knot")),
                outside=str(rest.get("outside", "hold")),
            )
        else:  # constant
            _check_keys(where, rest, ("q",))
            q = rest.get("q", home)
            if q is None:
                raise ScenarioError(f"{where}: missing 'q' (the target configuration)")
            ref = ConstantReference(q)  # type: ignore[arg-type]
    except ScenarioError:
        raise
    except TrajectoryFileNotFound:
        raise
    except (InvalidParameter, TrajectoryError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    if nv is not None and ref.nv != nv:
        raise ScenarioError(f"{where}: drives {ref.nv} joint(s) but the robot has nv = {nv}")
    return ref


def signal_from_dict(d: Mapping[str, object], nv: int | None = None) -> Sinusoids:
    """Build the external torque τ_d(t) [N·m] from a scenario table keyed by ``type``.

    * ``sinusoids``: see :meth:`Sinusoids.from_dict`.
    * ``paper_eq50``: Eq. (50), two channels; no other key.
    * ``zero``: no disturbance; optional ``nv`` key (else the ``nv`` argument).

    Raises:
        ScenarioError: unknown type or key, nv mismatch, invalid value.
    """
    kind, rest = _split_type(d, "disturbance", SIGNAL_TYPES)
    where = f"disturbance (type {kind!r})"
    try:
        if kind == "sinusoids":
            sig = Sinusoids.from_dict(rest, nv=nv)
        elif kind == "paper_eq50":
            _check_keys(where, rest, ())
            sig = Sinusoids.paper_eq50_disturbance()
        else:
            _check_keys(where, rest, ("nv",))
            n = rest.get("nv", nv)
            if n is None:
                raise ScenarioError(f"{where}: number of channels unknown; give 'nv'")
            sig = Sinusoids.zero(int(n))  # type: ignore[call-overload]
    except ScenarioError:
        raise
    except (InvalidParameter, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    if nv is not None and sig.nv != nv:
        raise ScenarioError(f"{where}: has {sig.nv} channel(s) but the robot has nv = {nv}")
    return sig
