"""A Pinocchio model in nv coordinates (one per 1-DoF joint): configuration conversions, the
nominal terms M, C q̇, G and forward dynamics, shared by the nominal robot and the plant."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import (
    FrameNotFound,
    StateError,
)
from ..interfaces import FastTerms, FloatArray, NominalTerms, PinocchioBody, uses_own

_REVOLUTE = frozenset(
    {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
)
_CONTINUOUS = frozenset(
    {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}
)
_PRISMATIC = frozenset(
    {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
)
_NO_LIMIT = 1e300  # Pinocchio writes ±max(double) for an absent limit: treat |x| ≥ this as ±inf.


def _joint_kind(joint: pin.JointModel) -> str:
    shortname = joint.shortname()
    if shortname in _REVOLUTE:
        return "revolute"
    if shortname in _CONTINUOUS:
        return "continuous"
    if shortname in _PRISMATIC:
        return "prismatic"
    return shortname


def _as_vector(name: str, value: object, size: int, unit: str) -> FloatArray:
    """``value`` as a finite float array of shape (size,), else
    [`StateError`][ftsmc_pin.errors.StateError]."""
    try:
        array = value if type(value) is np.ndarray else np.asarray(value, dtype=float)
        if array.dtype != np.float64:
            array = array.astype(float)
    except (TypeError, ValueError) as error:
        raise StateError(
            f"{name} must be a numeric vector of length {size} [{unit}]: {error}"
        ) from None
    if array.shape != (size,):
        raise StateError(
            f"{name} must have shape ({size},) — one entry per joint [{unit}] — "
            f"got shape {array.shape}"
        )
    # x·x is finite only if every entry is (NaN and inf propagate); a huge finite entry can
    # overflow it, hence the exact check before raising. 0.3 µs instead of 1 µs for tiny nv.
    if not math.isfinite(array.dot(array)) and not np.isfinite(array).all():
        raise StateError(
            f"{name} must be finite, got {array} (NaN or inf: check the integrator or input)"
        )
    return array


class _RigidBody:
    """Pinocchio model + data, every method in nv joint coordinates (base of both classes)."""

    def __init__(
        self, model: pin.Model, joint_names: tuple[str, ...], end_effector_frame: str
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.joint_names = joint_names
        self.end_effector_frame = end_effector_frame
        simple_q, simple_v, cont_q, cont_v = [], [], [], []
        for joint in model.joints[1:]:
            if _joint_kind(joint) == "continuous":
                cont_q.append(joint.idx_q)
                cont_v.append(joint.idx_v)
            else:
                simple_q.append(joint.idx_q)
                simple_v.append(joint.idx_v)
        self._simple_q = np.array(simple_q, dtype=int)
        self._simple_v = np.array(simple_v, dtype=int)
        self._cont_q = np.array(cont_q, dtype=int)
        self._cont_v = np.array(cont_v, dtype=int)
        self._lower = np.tril_indices(model.nv, -1)
        self._upper_mask = np.triu(np.ones((model.nv, model.nv), dtype=bool))
        # Every joint continuous, in order: configuration is (cos q0, sin q0, cos q1, ...).
        self._all_continuous = bool(
            self._cont_q.size == model.nv
            and np.array_equal(self._cont_v, np.arange(model.nv))
            and np.array_equal(self._cont_q, 2 * np.arange(model.nv))
        )

    def _symmetric(self, upper: FloatArray) -> FloatArray:
        """Copy of a matrix of which Pinocchio filled the upper triangle, mirrored below."""
        return np.where(self._upper_mask, upper, upper.T)

    def _configuration_unchecked(self, q: FloatArray) -> FloatArray:
        """`configuration` of a float64 (nv,) array known to be valid (no copy if no
        continuous joint: Pinocchio only reads it)."""
        if not self._cont_q.size:
            return q
        if self._all_continuous:  # the same cos and sin of the same contiguous angles
            q_pin = np.empty(2 * q.size)
            q_pin[0::2] = np.cos(q)
            q_pin[1::2] = np.sin(q)
            return q_pin
        q_pin = np.empty(self.model.nq)
        q_pin[self._simple_q] = q[self._simple_v]
        angles = q[self._cont_v]
        q_pin[self._cont_q] = np.cos(angles)
        q_pin[self._cont_q + 1] = np.sin(angles)
        return q_pin

    def pinocchio_body(self) -> PinocchioBody:
        """The model, its data and the configuration's index tables, for the simulator."""
        tables = (self._simple_q, self._simple_v, self._cont_q, self._cont_v)
        return PinocchioBody(self.model, self.data, self.nq, tables)

    def fast_terms(self) -> FastTerms:
        """The Pinocchio body whose ``crba``, ``nonLinearEffects`` and Cholesky M⁻¹ are
        `terms` (the simulator calls them itself), or nothing when a subclass overrides
        `terms` (the simulator then calls the override)."""
        own = uses_own(self, _RigidBody, "terms")
        return FastTerms(pinocchio=self.pinocchio_body() if own else None)

    @property
    def nv(self) -> int:
        """Number of joints (length of every q, v, τ vector)."""
        return int(self.model.nv)

    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration vector (2 per continuous joint)."""
        return int(self.model.nq)

    # -- coordinates ---------------------------------------------------------------------------

    def neutral(self) -> FloatArray:
        """Neutral joint coordinates (all zero) [rad or m]."""
        return self.joint_coordinates(pin.neutral(self.model))

    def configuration(self, q: FloatArray) -> FloatArray:
        """Pinocchio configuration (nq,) of joint coordinates ``q`` (nv,) [rad or m].

        A continuous joint at angle θ becomes (cos θ, sin θ); other joints are copied.
        """
        q = _as_vector("q", q, self.nv, "rad or m")
        if not self._cont_q.size:
            return q.copy()
        return self._configuration_unchecked(q)

    def joint_coordinates(self, q_pin: FloatArray) -> FloatArray:
        """Joint coordinates (nv,) of a Pinocchio configuration ``q_pin`` (nq,).

        A continuous joint's angle is atan2(sin, cos) ∈ (−π, π]: the configuration does not
        know how many turns were made.
        """
        q_pin = _as_vector("q_pin", q_pin, self.nq, "Pinocchio configuration")
        q = np.empty(self.nv)
        q[self._simple_v] = q_pin[self._simple_q]
        q[self._cont_v] = np.arctan2(q_pin[self._cont_q + 1], q_pin[self._cont_q])
        return q

    def integrate(self, q: FloatArray, v: FloatArray, dt: float) -> FloatArray:
        """q + v·dt: ``pin.integrate(configuration(q), v·dt)`` in joint coordinates.

        Args:
            q: joint coordinates [rad or m].
            v: joint velocities [rad/s or m/s].
            dt: time step [s].
        """
        q = _as_vector("q", q, self.nv, "rad or m")
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        return q + v * float(dt)

    # -- dynamics -----------------------------------------------------------------------------

    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """Joint-space inertia matrix M(q) (nv, nv) [kg·m²], armature included (``pin.crba``)."""
        mass = pin.crba(self.model, self.data, self.configuration(q))
        return self._symmetric(mass)

    def coriolis_matrix(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Coriolis matrix C(q, q̇) (nv, nv) [N·m·s/rad], Christoffel form (Ṁ − 2C skew)."""
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        return pin.computeCoriolisMatrix(self.model, self.data, self.configuration(q), v).copy()

    def gravity(self, q: FloatArray) -> FloatArray:
        """Generalized gravity G(q) (nv,) [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q)).copy()

    def nonlinear_effects(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """C(q, q̇) q̇ + G(q) (nv,) [N·m]."""
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        return pin.nonLinearEffects(self.model, self.data, self.configuration(q), v).copy()

    def rnea(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """Inverse dynamics M q̈ + C q̇ + G (nv,) [N·m] by the recursive Newton–Euler algorithm."""
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        a = _as_vector("a", a, self.nv, "rad/s² or m/s²")
        return pin.rnea(self.model, self.data, self.configuration(q), v, a).copy()

    def terms(self, q: FloatArray, v: FloatArray) -> NominalTerms:
        """g(x) = M⁻¹(−C q̇ − G), h(x) = M⁻¹ and h⁻¹ = M at x = (q, q̇) (after Eq. 49).

        Three Pinocchio calls: ``crba``, ``nonLinearEffects`` and M⁻¹ from the sparse Cholesky
        factor of ``data.M`` (faster than ``computeMinverse`` or ``numpy.linalg.inv``: 12 µs vs
        21 µs and 15 µs in total for the two-link arm, 14 vs 24 and 18 µs for the Panda).
        """
        q_pin = self._configuration_unchecked(_as_vector("q", q, self.nv, "rad or m"))
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        mass = pin.crba(self.model, self.data, q_pin)
        mass = self._symmetric(mass)
        nle = pin.nonLinearEffects(self.model, self.data, q_pin, v)
        pin.cholesky.decompose(self.model, self.data)
        mass_inv = pin.cholesky.computeMinv(self.model, self.data).copy()
        return NominalTerms(g=-(mass_inv @ nle), h=mass_inv, h_inv=mass)

    def g(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Drift g(x) = M⁻¹(−C q̇ − G) (nv,) [rad/s²]."""
        return self.terms(q, v).g

    def h(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Input gain h(x) = M⁻¹ (nv, nv) [1/(kg·m²)]; ``v`` only for the signature of Eq. 2."""
        _as_vector("v", v, self.nv, "rad/s or m/s")
        return self.terms(q, np.zeros(self.nv)).h

    # -- kinematics ---------------------------------------------------------------------------

    def frame_id(self, frame: str) -> int:
        """Index of a frame, or [`FrameNotFound`][ftsmc_pin.errors.FrameNotFound] listing the valid
        names."""
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise FrameNotFound(str(frame), [f.name for f in self.model.frames])
        return int(self.model.getFrameId(frame))

    def frame_position(self, q: FloatArray, frame: str | None = None) -> FloatArray:
        """World position (3,) [m] of ``frame`` (default: the end effector) at ``q``."""
        frame_id = self.frame_id(self.end_effector_frame if frame is None else frame)
        pin.forwardKinematics(self.model, self.data, self.configuration(q))
        return pin.updateFramePlacement(self.model, self.data, frame_id).translation.copy()
