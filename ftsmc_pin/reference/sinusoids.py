"""Sums of sinusoids per joint (the paper's references and τ_d of Eq. 50), and sinusoids
around a home configuration that provably stay within the joint limits."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidParameter, ScenarioError
from ..interfaces import FloatArray, ReferenceSample
from ..validation import integer, is_real, nonnegative, real, real_array
from .base import (
    UNBOUNDED_LIMIT,
    Trajectory,
    _broadcast_per_joint,
    _check_keys,
    _float_vector,
    _fmt,
)

# --------------------------------------------------------------------------------------------
# sinusoids


@dataclass(frozen=True)
class SineTerm:
    """One term a·sin(ω t + φ) of a `Sinusoids` (a cosine is φ + π/2).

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
            if not (is_real(value) and math.isfinite(value)):  # type: ignore[arg-type]
                raise InvalidParameter(name, value, "a sine term needs a finite number")


class Sinusoids(Trajectory):
    r"""Per joint i: y_i(t) = c_i + Σ_k a_ik sin(ω_ik t + φ_ik).

    Derivatives are exact: ẏ_i = Σ a ω cos(ω t + φ), ÿ_i = −Σ a ω² sin(ω t + φ). The terms of
    all joints are stored as flat arrays and evaluated together (one sin and one cos over all
    terms, then three small matrix-vector products), so `sample` costs a few µs.

    Also used for the external torque τ_d(t) (Eq. 50), of which only `value` is read.

    Args:
        terms: one list per joint of `SineTerm` or (amplitude, omega, phase) tuples; a
            joint with an empty list is constant. ``len(terms)`` is nv.
        offset: c, shape (nv,) [rad] (zeros by default).
        name: short label for `describe` (e.g. "paper Eq. 51").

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

    #: Keys of `from_dict`.
    DICT_KEYS = ("offset", "nv", "terms", "name")
    #: Keys of one entry of ``terms`` in `from_dict`.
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
            try:
                candidates.append(("nv key", integer("sinusoids.nv", d["nv"], minimum=1)))
            except InvalidParameter as exc:
                raise ScenarioError(str(exc)) from exc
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
            where = f"sinusoids.terms[{k}]"
            try:
                phase = real(f"{where}.phase", term.get("phase", 0.0))
                phase += math.pi / 2.0 if kind == "cos" else 0.0
                amplitude = real(f"{where}.amplitude", term["amplitude"])
                st = SineTerm(amplitude, real(f"{where}.omega", term["omega"]), phase)
            except InvalidParameter as exc:
                raise ScenarioError(str(exc)) from exc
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
    lo = real_array("lower", lower, finite=False)
    up = real_array("upper", upper, finite=False)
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
    or |limit| ≥ `UNBOUNDED_LIMIT`, as Pinocchio stores continuous joints) impose no
    bound, so A_i = amplitude_i there. y(0) = home.

    Args:
        home: centre configuration, shape (nv,) [rad or m].
        lower: lower joint limits, shape (nv,) [rad or m].
        upper: upper joint limits, shape (nv,) [rad or m].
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
    margin = nonnegative("margin", margin, "must be a finite number >= 0 [rad or m]")
    detune = nonnegative("detune", detune, "must be a finite number >= 0")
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
