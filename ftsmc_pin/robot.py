r"""Robot dynamics: a URDF turned into the nominal model M0, C0, G0 and a perturbed true plant.

The paper writes a robot as Eq. (48),

    M(q) q̈ + Z(q, q̇) q̇ + G(q) = τ + τ_d,

and, with x = (q, q̇), as the control-affine system of Eq. (2) with (after Eq. 49)

    g(x) = M0⁻¹(q) (−C0(q, q̇) q̇ − G0(q)),    h(x) = M0⁻¹(q),
    D_a  = M0⁻¹ (τ_d − ΔM q̈ − ΔC q̇ − ΔG)   (plus friction, here),

where M = M0 + ΔM etc. split the true dynamics into a nominal part the controller knows and an
unknown part. :class:`Robot` is the nominal model (a :class:`~ftsmc_pin.interfaces.ControlModel`)
and :class:`PerturbedRobot` the true plant (a :class:`~ftsmc_pin.interfaces.Plant`), built from
the nominal by a :class:`Perturbation` (scaled masses and inertias, moved centres of mass, a
payload, scaled armature, joint friction, random inertial errors).

Coordinates. Every vector in this module has length ``nv``: one coordinate per 1-DoF joint, an
angle [rad] for revolute and continuous joints (continuous ones as an unwrapped angle) and a
position [m] for prismatic ones. Pinocchio stores a continuous joint as (cos θ, sin θ), so its
configuration has ``nq ≥ nv`` entries; :meth:`Robot.configuration` and
:meth:`Robot.joint_coordinates` convert, and :meth:`Robot.integrate` is ``q + v·dt``, which is
what ``pin.integrate`` does in these coordinates.

Armature. Pinocchio never reads rotor inertia from a URDF; ``model.toml`` beside the URDF can
set ``model.armature`` (the J̄1, J̄2 of Eq. 49 are armature, see PAPER-NOTES) and the gravity.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import (
    FrameNotFound,
    InvalidParameter,
    JointNotFound,
    MeshNotFound,
    ModelConfigError,
    NonPhysicalInertia,
    PerturbationError,
    RobotNotFound,
    StateError,
    UnsupportedJoint,
    UnsupportedRobot,
    UrdfError,
)
from .friction import add_friction
from .interfaces import FloatArray, NominalTerms

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "FrameNotFound",
    "ModelConfigError",
    "Perturbation",
    "PerturbedRobot",
    "Robot",
    "UnsupportedJoint",
    "default_robots_dirs",
    "load_robot",
]

ROBOTS_ENV_VAR = "FTSMC_PIN_ROBOTS"
"""Environment variable: extra folders (``os.pathsep``-separated) searched for robot folders."""

DEFAULT_LOCKED_JOINTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {"panda": ("panda_finger_joint1", "panda_finger_joint2")}
)
"""Joints locked by default for some example-robot-data robots (when neither ``joints`` nor
``lock`` is given): the Panda's gripper fingers are not arm joints."""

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


# --------------------------------------------------------------------------------------------
# Perturbation
# --------------------------------------------------------------------------------------------


def _finite_float(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise PerturbationError(f"{name} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise PerturbationError(f"{name} must be finite, got {value!r}")
    return out


def _scalar_or_mapping(name: str, value: object, positive: bool) -> float | Mapping[str, float]:
    """A float, or a read-only mapping name -> float; each > 0 if ``positive``."""
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise PerturbationError(f"{name} keys must be link names (str), got {key!r}")
            out[key] = _scalar_or_mapping(f"{name}[{key!r}]", item, positive)
        return MappingProxyType(out)
    number = _finite_float(name, value)
    if positive and number <= 0.0:
        raise PerturbationError(
            f"{name} = {number} must be > 0: a scale of zero or less makes a mass or an "
            "inertia non-physical; use e.g. 0.9 for 10 % lighter"
        )
    return number


def _scalar_or_sequence(
    name: str, value: object, minimum: float, strict: bool
) -> float | tuple[float, ...]:
    """A float or a tuple of floats, each ≥ minimum (> minimum if ``strict``)."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(
            _scalar_or_sequence(f"{name}[{i}]", v, minimum, strict) for i, v in enumerate(value)
        )  # type: ignore[misc]
    number = _finite_float(name, value)
    if number < minimum or (strict and number == minimum):
        relation = ">" if strict else "≥"
        raise PerturbationError(f"{name} = {number} must be {relation} {minimum}")
    return number


def _vector3(name: str, value: object) -> tuple[float, float, float]:
    array = np.asarray(value, dtype=float) if not isinstance(value, (str, bytes)) else None
    if array is None or array.shape != (3,) or not np.all(np.isfinite(array)):
        raise PerturbationError(
            f"{name} must be three finite numbers [x, y, z] in metres, got {value!r}"
        )
    return (float(array[0]), float(array[1]), float(array[2]))


@dataclass(frozen=True)
class Perturbation:
    """Model error between the nominal robot and the true plant (ΔM, ΔC, ΔG of Eq. 48–49).

    Each link's inertia (mass m, centre of mass c in the link frame, rotational inertia I_c
    about the centre of mass) becomes, in this order:

    1. m ← m · mass_scale, c ← c + com_offset, I_c ← I_c · inertia_scale (``mass_scale`` scales
       the mass only; scale ``inertia_scale`` too for a uniformly denser link);
    2. with ``random_percent`` = x > 0, each parameter is multiplied by an independent factor
       (1 + u), u uniform in [−x/100, x/100] drawn from ``seed``: m, each coordinate of c, and
       the three principal second moments σ_i = tr(I_c)/2 − λ_i of I_c (λ_i its principal
       moments), so that the perturbed inertia stays physical (σ_i ≥ 0 is exactly the
       triangle inequality of the λ_i);
    3. a point payload of ``payload_mass`` is added at ``payload_offset`` in ``payload_frame``.

    The joint armature is multiplied by ``armature_scale``; the joints get the friction torque
    τ_f = −viscous·q̇ − coulomb·tanh(q̇/ε) with ε = ``coulomb_smoothing`` (see
    :meth:`PerturbedRobot.friction_torque`).

    Attributes:
        name: label for reports and plots.
        mass_scale: factor on every link mass, or a mapping link name -> factor (others 1) [-].
        com_offset: mapping link name -> [x, y, z] shift of its centre of mass, in the link
            frame [m].
        inertia_scale: factor on every rotational inertia about the centre of mass, or a
            mapping link name -> factor [-].
        payload_mass: point mass added at the payload frame [kg] (0 for none).
        payload_frame: frame that carries the payload; ``None`` means the robot's end effector.
        payload_offset: payload position in the payload frame [m].
        armature_scale: factor on the joint armature, one for all or one per joint [-].
        viscous_friction: viscous friction coefficient, one for all or one per joint
            [N·m·s/rad] (N·s/m for prismatic joints).
        coulomb_friction: Coulomb friction torque, one for all or one per joint [N·m].
        coulomb_smoothing: velocity scale ε of tanh(q̇/ε) replacing sign(q̇) [rad/s]; 0 means
            the discontinuous sign(q̇). Near q̇ = 0 the friction acts like a damper of rate
            up to (viscous + coulomb/ε)/λ_min(M) (:meth:`PerturbedRobot.friction_rate`), and
            RK4 with step dt is stable while dt·rate < 2.78. The default 0.05 rad/s keeps
            Coulomb 0.2 N·m below that at 1 ms even for the Panda's wrist (λ_min(M) ≈ 0.0045
            kg·m²: rate ≈ 0.9 /ms); the two-link arm (λ_min ≈ 5 kg·m²) can use 0.01.
        random_percent: amplitude x of the uniform relative error on every inertial
            parameter [%], 0 ≤ x < 100.
        seed: seed of the random inertial error (same seed, same plant).
    """

    name: str = "custom"
    mass_scale: float | Mapping[str, float] = 1.0
    com_offset: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    inertia_scale: float | Mapping[str, float] = 1.0
    payload_mass: float = 0.0
    payload_frame: str | None = None
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    armature_scale: float | tuple[float, ...] = 1.0
    viscous_friction: float | tuple[float, ...] = 0.0
    coulomb_friction: float | tuple[float, ...] = 0.0
    coulomb_smoothing: float = 0.05
    random_percent: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.name, str):
            raise PerturbationError(f"name must be a string, got {self.name!r}")
        set_(self, "mass_scale", _scalar_or_mapping("mass_scale", self.mass_scale, positive=True))
        set_(
            self,
            "inertia_scale",
            _scalar_or_mapping("inertia_scale", self.inertia_scale, positive=True),
        )
        if not isinstance(self.com_offset, Mapping):
            raise PerturbationError(
                f"com_offset must be a mapping link name -> [x, y, z] [m], got {self.com_offset!r}"
            )
        set_(
            self,
            "com_offset",
            MappingProxyType(
                {str(k): _vector3(f"com_offset[{k!r}]", v) for k, v in self.com_offset.items()}
            ),
        )
        payload = _finite_float("payload_mass", self.payload_mass)
        if payload < 0.0:
            raise PerturbationError(f"payload_mass = {payload} kg must be ≥ 0 (0 for no payload)")
        set_(self, "payload_mass", payload)
        if self.payload_frame is not None and not isinstance(self.payload_frame, str):
            raise PerturbationError(
                f"payload_frame must be a frame name or None, got {self.payload_frame!r}"
            )
        set_(self, "payload_offset", _vector3("payload_offset", self.payload_offset))
        set_(
            self,
            "armature_scale",
            _scalar_or_sequence("armature_scale", self.armature_scale, 0.0, strict=False),
        )
        for name in ("viscous_friction", "coulomb_friction"):
            set_(self, name, _scalar_or_sequence(name, getattr(self, name), 0.0, strict=False))
        smoothing = _finite_float("coulomb_smoothing", self.coulomb_smoothing)
        if smoothing < 0.0:
            raise PerturbationError(
                f"coulomb_smoothing = {smoothing} rad/s must be ≥ 0 (0: exact sign)"
            )
        set_(self, "coulomb_smoothing", smoothing)
        percent = _finite_float("random_percent", self.random_percent)
        if not 0.0 <= percent < 100.0:
            raise PerturbationError(
                f"random_percent = {percent} must be in [0, 100): at 100 % a mass can reach zero"
            )
        set_(self, "random_percent", percent)
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or self.seed < 0
        ):
            raise PerturbationError(f"seed must be a non-negative integer, got {self.seed!r}")
        set_(self, "seed", int(self.seed))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str | None = None) -> Perturbation:
        """Build from a scenario or ``model.toml`` table; unknown keys are an error.

        Args:
            data: mapping of field names to values (lists for vectors).
            name: label used when ``data`` has no ``name`` key.
        """
        if not isinstance(data, Mapping):
            raise PerturbationError(f"a perturbation must be a table of fields, got {data!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise PerturbationError(
                f"unknown perturbation key(s) {', '.join(unknown)}; "
                f"valid keys: {', '.join(sorted(known))}"
            )
        values = dict(data)
        if name is not None:
            values.setdefault("name", name)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain TOML/JSON-friendly fields (inverse of :meth:`from_dict`)."""
        out: dict[str, Any] = {}
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, Mapping):
                value = {k: list(v) if isinstance(v, tuple) else v for k, v in value.items()}
            elif isinstance(value, tuple):
                value = list(value)
            if value is not None:
                out[item.name] = value
        return out

    def __hash__(self) -> int:
        items = []
        for key, value in self.to_dict().items():
            if isinstance(value, dict):
                value = tuple(
                    sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in value.items())
                )
            elif isinstance(value, list):
                value = tuple(value)
            items.append((key, value))
        return hash(tuple(items))

    @property
    def is_identity(self) -> bool:
        """True when the plant equals the nominal model (no inertial change, no friction)."""
        return self == Perturbation(
            name=self.name, coulomb_smoothing=self.coulomb_smoothing, seed=self.seed
        )


# --------------------------------------------------------------------------------------------
# Rigid-body model in nv coordinates
# --------------------------------------------------------------------------------------------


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
    """``value`` as a finite float array of shape (size,), else :class:`StateError`."""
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
        """:meth:`configuration` of a float64 (nv,) array known to be valid (no copy if no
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
        """Index of a frame, or :class:`FrameNotFound` listing the valid names."""
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            raise FrameNotFound(str(frame), [f.name for f in self.model.frames])
        return int(self.model.getFrameId(frame))

    def frame_position(self, q: FloatArray, frame: str | None = None) -> FloatArray:
        """World position (3,) [m] of ``frame`` (default: the end effector) at ``q``."""
        frame_id = self.frame_id(self.end_effector_frame if frame is None else frame)
        pin.forwardKinematics(self.model, self.data, self.configuration(q))
        return pin.updateFramePlacement(self.model, self.data, frame_id).translation.copy()


# --------------------------------------------------------------------------------------------
# Link inertias (what a URDF <inertial> gave each link, recovered from Pinocchio's model)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Link:
    """One URDF link of a (possibly reduced) model: its own inertia and where it is attached.

    Attributes:
        joint_id: joint that carries it.
        placement: its body frame in that joint's frame.
        inertia: its own inertia (URDF ``<inertial>``), in its body frame.
    """

    joint_id: int
    placement: pin.SE3
    inertia: pin.Inertia


def _link_inertias(model: pin.Model) -> dict[str, pin.Inertia]:
    """Each moving link's own inertia, in its body frame, from a model fresh from the URDF parser.

    Pinocchio's URDF parser adds the inertia of a link attached by a fixed joint to the parent
    joint's inertia and keeps a copy on the FIXED_JOINT frame; the child link of a moving joint
    is the joint's inertia minus those copies. (``buildReducedModel`` breaks this convention:
    a locked joint's frame carries the whole subtree, so this must run before reduction.)
    """
    carried: dict[int, FloatArray] = {}
    for frame in model.frames:
        if frame.type == pin.FrameType.FIXED_JOINT and frame.parentJoint > 0:
            params = frame.placement.act(frame.inertia).toDynamicParameters()
            carried[frame.parentJoint] = carried.get(frame.parentJoint, 0.0) + params
    out: dict[str, pin.Inertia] = {}
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY or frame.parentJoint == 0:
            continue
        previous = model.frames[frame.parentFrame]
        joint_id = int(frame.parentJoint)
        if previous.type == pin.FrameType.FIXED_JOINT:
            in_joint = previous.placement.act(previous.inertia)
        else:
            params = model.inertias[joint_id].toDynamicParameters() - carried.get(joint_id, 0.0)
            if abs(params[0]) <= 1e-12 * max(1.0, model.inertias[joint_id].mass):
                out[frame.name] = pin.Inertia.Zero()
                continue
            in_joint = pin.Inertia.FromDynamicParameters(params)
        if in_joint.mass <= 0.0:
            out[frame.name] = pin.Inertia.Zero()
        else:
            out[frame.name] = _psd_rounded(frame.placement.actInv(in_joint))
    return out


def _link_table(model: pin.Model, inertias: Mapping[str, pin.Inertia]) -> dict[str, _Link]:
    """Links of ``model`` that move with a joint (those on the fixed base are left out)."""
    table: dict[str, _Link] = {}
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint > 0 and frame.name in inertias:
            table[frame.name] = _Link(
                int(frame.parentJoint), pin.SE3(frame.placement), inertias[frame.name]
            )
    return table


def _psd_rounded(inertia: pin.Inertia) -> pin.Inertia:
    """``inertia`` with rounding-level negative principal moments (from a subtraction) set to 0."""
    moments, axes = np.linalg.eigh(0.5 * (inertia.inertia + inertia.inertia.T))
    tolerance = 1e-12 * max(1.0, inertia.mass * float(inertia.lever @ inertia.lever))
    moments = np.where(np.abs(moments) <= tolerance, 0.0, moments)
    return pin.Inertia(inertia.mass, inertia.lever, axes @ np.diag(moments) @ axes.T)


#: Relative excess (I3 − I1 − I2)/(I1 + I2 + I3) of a URDF link's principal moments accepted as
#: rounding of the printed values; beyond it the URDF's inertia is not a rigid body's.
TRIANGLE_TOLERANCE = 1e-6


def _triangle_excess(rotational: FloatArray) -> float:
    """(I3 − I1 − I2)/(I1 + I2 + I3) of the principal moments (≤ 0 for a rigid body; 0 for
    no inertia)."""
    moments = np.linalg.eigvalsh(0.5 * (rotational + rotational.T))
    total = float(np.sum(np.abs(moments)))
    return 0.0 if total == 0.0 else float(moments[2] - moments[0] - moments[1]) / total


def _check_urdf_inertias(links: Mapping[str, pin.Inertia], name: str) -> None:
    """Every link's own inertia (as the URDF gives it) satisfies the triangle inequality."""
    for link, inertia in links.items():
        if inertia.mass <= 0.0:
            continue
        excess = _triangle_excess(inertia.inertia)
        if excess > TRIANGLE_TOLERANCE:
            moments = np.linalg.eigvalsh(0.5 * (inertia.inertia + inertia.inertia.T))
            raise NonPhysicalInertia(
                f"robot {name!r}: the URDF gives link {link!r} principal moments "
                f"{', '.join(f'{m:.4g}' for m in moments)} kg·m², which violate the triangle "
                "inequality I3 ≤ I1 + I2 of every rigid body (by "
                f"{excess:.1%} of their sum): fix that link's <inertia> in the URDF"
            )


def _check_physical(link: str, mass: float, rotational: FloatArray, slack: float = 0.0) -> None:
    """Mass > 0, rotational inertia PSD, principal moments satisfy the triangle inequality
    (up to ``slack``, the relative excess the URDF's own inertia of the link already has,
    within :data:`TRIANGLE_TOLERANCE`)."""
    if not (mass > 0.0 and math.isfinite(mass)):
        raise PerturbationError(
            f"link {link!r}: perturbed mass {mass} kg is not physical (must be > 0)"
        )
    moments = np.linalg.eigvalsh(0.5 * (rotational + rotational.T))
    tolerance = 1e-12 * max(1.0, float(np.sum(np.abs(moments))))  # rounding of eigvalsh
    if moments[0] < -tolerance:
        raise PerturbationError(
            f"link {link!r}: perturbed rotational inertia has principal moments {moments} kg·m²; "
            "they must be ≥ 0 (positive semi-definite)"
        )
    allowed = tolerance + (max(slack, 0.0) + 1e-9) * float(np.sum(np.abs(moments)))
    if moments[2] > moments[0] + moments[1] + allowed:
        raise PerturbationError(
            f"link {link!r}: perturbed principal moments {moments} kg·m² violate the triangle "
            "inequality I3 ≤ I1 + I2 that every rigid body satisfies"
        )


def _random_inertia(
    mass: float, lever: FloatArray, rotational: FloatArray, percent: float, rng: np.random.Generator
) -> tuple[float, FloatArray, FloatArray]:
    """Each of m, c_x, c_y, c_z and the three principal second moments times (1 + u), |u| ≤ x %."""
    u = rng.uniform(-percent / 100.0, percent / 100.0, size=7)
    moments, axes = np.linalg.eigh(0.5 * (rotational + rotational.T))
    second = np.maximum(0.5 * moments.sum() - moments, 0.0) * (1.0 + u[4:])
    new_moments = second.sum() - second
    return mass * (1.0 + u[0]), lever * (1.0 + u[1:4]), axes @ np.diag(new_moments) @ axes.T


def _per_joint(
    name: str, value: float | tuple[float, ...], joint_names: tuple[str, ...]
) -> FloatArray:
    if isinstance(value, tuple):
        if len(value) != len(joint_names):
            raise PerturbationError(
                f"{name} has {len(value)} entries but the robot has {len(joint_names)} joints "
                f"({', '.join(joint_names)}): give one value per joint or a single number"
            )
        return np.array(value, dtype=float)
    return np.full(len(joint_names), float(value))


def _per_link(
    name: str, value: float | Mapping[str, float], table: Mapping[str, _Link]
) -> dict[str, float]:
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(table))
        if unknown:
            raise PerturbationError(
                f"{name}: unknown link(s) {', '.join(unknown)}; "
                f"the moving links are: {', '.join(table)}"
            )
        return {link: float(value.get(link, 1.0)) for link in table}
    return dict.fromkeys(table, float(value))


# --------------------------------------------------------------------------------------------
# Nominal robot and perturbed plant
# --------------------------------------------------------------------------------------------


class Robot(_RigidBody):
    """Nominal rigid-body model M0, C0, G0 of a fixed-base robot with 1-DoF joints.

    Implements :class:`~ftsmc_pin.interfaces.ControlModel`. Build it with :func:`load_robot`.

    Attributes:
        name: robot name (folder, URDF or example-robot-data name).
        nv: number of controlled joints.
        joint_names: controlled joints, in Pinocchio's (URDF tree) order.
        model: the reduced ``pin.Model`` (locked joints removed), armature and gravity set.
        data: its ``pin.Data`` (scratch space of every call).
        visual_model, collision_model: reduced geometry models (for the meshcat viewer).
        urdf_path: the URDF file, or ``None``.
        package_dirs: folders searched for ``package://`` paths.
        position_limits: (lower, upper) (nv,) [rad or m]; ±inf for continuous joints.
        velocity_limit: (nv,) [rad/s or m/s]; inf where the URDF gives none.
        effort_limit: (nv,) [N·m or N]; inf where the URDF gives none.
        end_effector_frame: frame traced by :meth:`frame_position` by default.
        perturbations: named perturbations of ``model.toml``.
        default_perturbation: the ``model.toml`` default, or ``None``.

    The constructor takes a model fresh from Pinocchio's URDF parser; for a reduced model, pass
    ``link_inertias`` (each link's own inertia, computed before the reduction) so that per-link
    perturbations stay exact. The model is not copied: do not share it.
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        *,
        name: str = "robot",
        urdf_path: Path | None = None,
        package_dirs: Sequence[Path] = (),
        end_effector_frame: str | None = None,
        perturbations: Mapping[str, Perturbation] | None = None,
        default_perturbation: str | None = None,
        link_inertias: Mapping[str, pin.Inertia] | None = None,
    ) -> None:
        _check_supported(model, name)
        joint_names = tuple(model.names[1:])
        if end_effector_frame is None:
            end_effector_frame = _last_body_frame(model)
        elif not model.existFrame(end_effector_frame):
            raise FrameNotFound(end_effector_frame, [f.name for f in model.frames])
        super().__init__(model, joint_names, end_effector_frame)
        self.name = name
        self.visual_model = visual_model if visual_model is not None else pin.GeometryModel()
        self.collision_model = (
            collision_model if collision_model is not None else pin.GeometryModel()
        )
        self.urdf_path = urdf_path
        self.package_dirs = tuple(package_dirs)
        self.perturbations: Mapping[str, Perturbation] = MappingProxyType(dict(perturbations or {}))
        if default_perturbation is not None and default_perturbation not in self.perturbations:
            raise ModelConfigError(
                f"default_perturbation {default_perturbation!r} is not one of the named "
                f"perturbations: {', '.join(self.perturbations) or '(none)'}"
            )
        self._default_perturbation = default_perturbation
        if link_inertias is None:
            link_inertias = _link_inertias(model)
        self._links = _link_table(model, link_inertias)
        lower = np.full(self.nv, -np.inf)
        upper = np.full(self.nv, np.inf)
        for joint in model.joints[1:]:
            if _joint_kind(joint) != "continuous":
                lower[joint.idx_v] = model.lowerPositionLimit[joint.idx_q]
                upper[joint.idx_v] = model.upperPositionLimit[joint.idx_q]
        lower[lower <= -_NO_LIMIT] = -np.inf
        upper[upper >= _NO_LIMIT] = np.inf
        self.position_limits: tuple[FloatArray, FloatArray] = (lower, upper)
        self.velocity_limit = np.where(
            np.abs(model.velocityLimit) >= _NO_LIMIT, np.inf, model.velocityLimit
        )
        self.effort_limit = np.where(
            np.abs(model.effortLimit) >= _NO_LIMIT, np.inf, model.effortLimit
        )

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, joints={list(self.joint_names)})"

    @property
    def link_names(self) -> tuple[str, ...]:
        """Links that move with a joint: the valid keys of per-link perturbation fields."""
        return tuple(self._links)

    @property
    def default_perturbation(self) -> Perturbation | None:
        """The perturbation named by ``default_perturbation`` in ``model.toml``, or ``None``."""
        if self._default_perturbation is None:
            return None
        return self.perturbations[self._default_perturbation]

    def perturbed(
        self, perturbation: Perturbation | str | None = None, **changes: Any
    ) -> PerturbedRobot:
        """The true plant: an independent copy of this model with ``perturbation`` applied.

        Args:
            perturbation: a :class:`Perturbation`, the name of one of :attr:`perturbations`, or
                ``None`` for no model error (only ``changes`` apply).
            **changes: fields of :class:`Perturbation` overriding those of ``perturbation``.

        The nominal robot is never modified (the Pinocchio model is deep-copied).
        """
        if isinstance(perturbation, str):
            if perturbation not in self.perturbations:
                raise PerturbationError(
                    f"no perturbation named {perturbation!r} for robot {self.name!r}; named ones: "
                    f"{', '.join(self.perturbations) or '(none)'}"
                )
            perturbation = self.perturbations[perturbation]
        elif perturbation is None:
            perturbation = Perturbation(name="nominal" if not changes else "custom")
        elif not isinstance(perturbation, Perturbation):
            raise PerturbationError(
                f"perturbation must be a Perturbation or a name, got {perturbation!r}"
            )
        if changes:
            unknown = sorted(set(changes) - {f.name for f in fields(Perturbation)})
            if unknown:
                raise PerturbationError(
                    f"unknown perturbation field(s) {', '.join(unknown)}; valid: "
                    f"{', '.join(f.name for f in fields(Perturbation))}"
                )
            perturbation = replace(perturbation, **changes)
        return PerturbedRobot(self, perturbation)


class PerturbedRobot(_RigidBody):
    """True plant M, C, G of Eq. (48) with joint friction: a :class:`~ftsmc_pin.interfaces.Plant`.

    Attributes:
        nominal_name: name of the nominal robot it was built from.
        perturbation: the :class:`Perturbation` applied.
        viscous_friction, coulomb_friction: per-joint coefficients (nv,) [N·m·s/rad], [N·m].
        coulomb_smoothing: ε of tanh(q̇/ε) [rad/s] (0: sign).
    """

    def __init__(self, nominal: Robot, perturbation: Perturbation) -> None:
        model = nominal.model.copy()
        links = nominal._links
        names = nominal.joint_names
        mass_scale = _per_link("mass_scale", perturbation.mass_scale, links)
        inertia_scale = _per_link("inertia_scale", perturbation.inertia_scale, links)
        unknown = sorted(set(perturbation.com_offset) - set(links))
        if unknown:
            raise PerturbationError(
                f"com_offset: unknown link(s) {', '.join(unknown)}; "
                f"the moving links are: {', '.join(links)}"
            )
        explicit = set(perturbation.com_offset)
        for field_name in ("mass_scale", "inertia_scale"):
            value = getattr(perturbation, field_name)
            if isinstance(value, Mapping):
                explicit |= {link for link, scale in value.items() if scale != 1.0}
        for link in sorted(explicit):
            if links[link].inertia.mass <= 0.0:
                raise PerturbationError(
                    f"link {link!r} has no mass, so a change of its mass, inertia or centre of "
                    f"mass has no effect; links with mass: "
                    f"{', '.join(k for k, v in links.items() if v.inertia.mass > 0.0)}"
                )
        rng = np.random.default_rng(perturbation.seed)
        for link, entry in links.items():
            old = entry.inertia
            if old.mass <= 0.0:
                continue
            offset = np.asarray(perturbation.com_offset.get(link, (0.0, 0.0, 0.0)))
            mass = old.mass * mass_scale[link]
            lever = old.lever + offset
            rotational = old.inertia * inertia_scale[link]
            if perturbation.random_percent > 0.0:
                mass, lever, rotational = _random_inertia(
                    mass, lever, rotational, perturbation.random_percent, rng
                )
            _check_physical(link, mass, rotational, _triangle_excess(old.inertia))
            new = pin.Inertia(mass, lever, rotational)
            delta = (
                entry.placement.act(new).toDynamicParameters()
                - entry.placement.act(old).toDynamicParameters()
            )
            joint_params = model.inertias[entry.joint_id].toDynamicParameters() + delta
            model.inertias[entry.joint_id] = pin.Inertia.FromDynamicParameters(joint_params)
        if perturbation.payload_mass > 0.0:
            frame_name = perturbation.payload_frame or nominal.end_effector_frame
            if not model.existFrame(frame_name):
                raise PerturbationError(
                    f"payload_frame {frame_name!r} not found; "
                    f"frames: {', '.join(f.name for f in model.frames)}"
                )
            frame = model.frames[model.getFrameId(frame_name)]
            if frame.parentJoint == 0:
                raise PerturbationError(
                    f"payload_frame {frame_name!r} is on the fixed base: "
                    "a payload there changes nothing"
                )
            at = frame.placement * pin.SE3(np.eye(3), np.asarray(perturbation.payload_offset))
            payload = pin.Inertia(perturbation.payload_mass, np.zeros(3), np.zeros((3, 3)))
            joint_params = model.inertias[frame.parentJoint].toDynamicParameters()
            joint_params = joint_params + at.act(payload).toDynamicParameters()
            model.inertias[frame.parentJoint] = pin.Inertia.FromDynamicParameters(joint_params)
        model.armature = model.armature * _per_joint(
            "armature_scale", perturbation.armature_scale, names
        )
        super().__init__(model, names, nominal.end_effector_frame)
        self.nominal_name = nominal.name
        self.perturbation = perturbation
        self.viscous_friction = _per_joint("viscous_friction", perturbation.viscous_friction, names)
        self.coulomb_friction = _per_joint("coulomb_friction", perturbation.coulomb_friction, names)
        self.coulomb_smoothing = perturbation.coulomb_smoothing
        self._has_friction = bool(np.any(self.viscous_friction) or np.any(self.coulomb_friction))

    def __repr__(self) -> str:
        return f"PerturbedRobot({self.nominal_name!r}, perturbation={self.perturbation.name!r})"

    def friction_torque(self, v: FloatArray) -> FloatArray:
        """τ_f = −viscous·q̇ − coulomb·tanh(q̇/ε) (nv,) [N·m]; sign(q̇) when ε = 0
        (:func:`ftsmc_pin.friction.add_friction`)."""
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        out = np.empty(self.nv)
        add_friction(
            np.zeros(self.nv), v, self.viscous_friction, self.coulomb_friction,
            self.coulomb_smoothing, out,
        )  # fmt: skip
        return out

    def friction_rate(self, q: FloatArray) -> float:
        """Largest eigenvalue of M⁻¹·diag(viscous + coulomb/ε) at ``q`` [1/s].

        The rate at which friction alone damps q̇ near q̇ = 0 (the linearization of
        tanh(q̇/ε) there); inf for exact sign (ε = 0) with Coulomb friction. An explicit
        integrator of step dt needs dt·rate below its stability limit (2.78 for RK4).
        """
        with np.errstate(divide="ignore"):
            coulomb = np.where(
                self.coulomb_friction > 0.0, self.coulomb_friction / self.coulomb_smoothing, 0.0
            )
        damping = self.viscous_friction + coulomb
        if not np.all(np.isfinite(damping)):
            return math.inf
        root = np.sqrt(damping)  # M⁻¹D is similar to the symmetric D½ M⁻¹ D½
        symmetric = root[:, None] * self.terms(q, np.zeros(self.nv)).h * root[None, :]
        return float(np.linalg.eigvalsh(symmetric)[-1])

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """True q̈ = M⁻¹(τ + τ_f − C q̇ − G) (nv,) [rad/s²] by ``pin.aba`` (armature included).

        Args:
            q: joint coordinates [rad or m].
            v: joint velocities [rad/s or m/s].
            tau: total joint torque, control plus external τ_d [N·m].
        """
        v = _as_vector("v", v, self.nv, "rad/s or m/s")
        tau = _as_vector("tau", tau, self.nv, "N·m or N")
        q = _as_vector("q", q, self.nv, "rad or m")
        return self._forward_dynamics_unchecked(q, v, tau)

    def _forward_dynamics_unchecked(
        self, q: FloatArray, v: FloatArray, tau: FloatArray
    ) -> FloatArray:
        """:meth:`forward_dynamics` for float64 (nv,) arrays known to be finite (the
        simulator's inner loop: it checks the state itself)."""
        if self._has_friction:
            total = np.empty(self.nv)
            add_friction(
                tau, v, self.viscous_friction, self.coulomb_friction, self.coulomb_smoothing,
                total,
            )  # fmt: skip
            tau = total
        return pin.aba(self.model, self.data, self._configuration_unchecked(q), v, tau).copy()

    def lumped_disturbance(
        self, nominal: Robot, q: FloatArray, v: FloatArray, tau: FloatArray, tau_d: FloatArray
    ) -> FloatArray:
        """D_a = q̈_true − g(x) − h(x)·τ (Eq. 2 and after Eq. 49) [rad/s²].

        Equals M0⁻¹(τ_d + τ_f − ΔM q̈ − ΔC q̇ − ΔG) with Δ = true − nominal.

        Args:
            nominal: the controller's model (same joints).
            q, v: state [rad, rad/s].
            tau: control torque [N·m].
            tau_d: external disturbance torque [N·m].
        """
        if nominal.joint_names != self.joint_names:
            raise InvalidParameter(
                "nominal",
                nominal.name,
                f"its joints {list(nominal.joint_names)} differ from the plant's "
                f"{list(self.joint_names)}",
            )
        tau = _as_vector("tau", tau, self.nv, "N·m or N")
        tau_d = _as_vector("tau_d", tau_d, self.nv, "N·m or N")
        terms = nominal.terms(q, v)
        return self.forward_dynamics(q, v, tau + tau_d) - terms.g - terms.h @ tau


def _check_supported(model: pin.Model, name: str) -> None:
    if model.njoints <= 1:
        raise UnsupportedJoint(f"robot {name!r} has no moving joint: nothing to control")
    for joint_id in range(1, model.njoints):
        kind = _joint_kind(model.joints[joint_id])
        joint = model.names[joint_id]
        if "FreeFlyer" in kind:
            raise UnsupportedJoint(
                f"robot {name!r}: joint {joint!r} is a {kind} (a floating base); only "
                "fixed-base robots are supported"
            )
        if kind not in ("revolute", "continuous", "prismatic"):
            raise UnsupportedJoint(
                f"robot {name!r}: joint {joint!r} is a {kind}; only revolute, continuous and "
                "prismatic joints are supported — lock it with lock=[...]"
            )


def _last_body_frame(model: pin.Model) -> str:
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    return bodies[-1] if bodies else model.frames[len(model.frames) - 1].name


# --------------------------------------------------------------------------------------------
# model.toml
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _ModelConfig:
    """What ``model.toml`` adds to a URDF (see robots/two_link_arm/model.toml)."""

    description: str = ""
    end_effector_frame: str | None = None
    gravity: tuple[float, float, float] | None = None
    armature: Mapping[str, float] | tuple[float, ...] | None = None
    default_perturbation: str | None = None
    perturbations: Mapping[str, Perturbation] = field(default_factory=dict)


def _read_model_toml(path: Path) -> _ModelConfig:
    try:
        with path.open("rb") as stream:
            data = tomllib.load(stream)
    except tomllib.TOMLDecodeError as error:
        raise ModelConfigError(f"{path}: not valid TOML: {error}") from None
    known = {f.name for f in fields(_ModelConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ModelConfigError(
            f"{path}: unknown key(s) {', '.join(unknown)}; valid keys: {', '.join(sorted(known))}"
        )
    gravity = data.get("gravity")
    if gravity is not None:
        if isinstance(gravity, (int, float)) and not isinstance(gravity, bool):
            if not gravity > 0:
                raise ModelConfigError(
                    f"{path}: gravity = {gravity} must be a magnitude > 0 [m/s²] (along −z)"
                )
            gravity = (0.0, 0.0, -float(gravity))
        else:
            array = np.asarray(gravity, dtype=float)
            if array.shape != (3,) or not np.all(np.isfinite(array)):
                raise ModelConfigError(
                    f"{path}: gravity must be a magnitude [m/s²] or [gx, gy, gz], got {gravity!r}"
                )
            gravity = tuple(float(x) for x in array)
    armature = data.get("armature")
    if armature is not None:
        values = list(armature.values()) if isinstance(armature, Mapping) else armature
        if not isinstance(values, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
            for x in values
        ):
            raise ModelConfigError(
                f"{path}: armature must be a list of one value ≥ 0 per joint [kg·m²] or a table "
                f"joint name -> value, got {armature!r}"
            )
        if isinstance(armature, Mapping):
            armature = MappingProxyType({str(k): float(x) for k, x in armature.items()})
        else:
            armature = tuple(float(x) for x in armature)
    tables = data.get("perturbations", {})
    if not isinstance(tables, Mapping):
        raise ModelConfigError(f"{path}: [perturbations] must be a table of named tables")
    try:
        perturbations = {
            key: Perturbation.from_dict(value, name=key) for key, value in tables.items()
        }
    except PerturbationError as error:
        raise ModelConfigError(f"{path}: {error}") from None
    default = data.get("default_perturbation")
    if default is not None and default not in perturbations:
        raise ModelConfigError(
            f"{path}: default_perturbation {default!r} is not in [perturbations]: "
            f"{', '.join(perturbations) or '(none)'}"
        )
    return _ModelConfig(
        description=str(data.get("description", "")),
        end_effector_frame=data.get("end_effector_frame"),
        gravity=gravity,
        armature=armature,
        default_perturbation=default,
        perturbations=MappingProxyType(perturbations),
    )


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def default_robots_dirs() -> tuple[Path, ...]:
    """Folders searched for robot folders: ``$FTSMC_PIN_ROBOTS`` entries, then the shipped
    robots (package data: the repository's top-level robots/, also in an installed wheel)."""
    from ._data import shipped_robots_dir

    extra = [Path(p) for p in os.environ.get(ROBOTS_ENV_VAR, "").split(os.pathsep) if p]
    return (*extra, shipped_robots_dir())


def _example_robot_names() -> tuple[str, ...]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - example-robot-data is a dependency
        return ()
    return tuple(ROBOTS)


def _named_robot(text: str) -> tuple[str, str] | None:
    """How a bare robot name (no path separator, no suffix) resolves: ("robots/ folder",
    its path) or ("example-robot-data robot", the name); None for paths and unknown names.
    Named robots come before a file or folder of the current folder of the same name (write
    ``./name`` for that one)."""
    if not text or os.sep in text or "/" in text or text.startswith(".") or Path(text).suffix:
        return None
    for folder in default_robots_dirs():
        if (folder / text).is_dir():
            return "robots/ folder", str(folder / text)
    if text in _example_robot_names():
        return "example-robot-data robot", text
    return None


def _check_example_is_urdf(name: str) -> None:
    """An example-robot-data robot described only in SDF cannot be loaded: say so."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - example-robot-data is a dependency
        return
    loader = ROBOTS.get(name)
    if loader is None or getattr(loader, "urdf_filename", "x"):
        return
    sdf = getattr(loader, "sdf_filename", "") or "an SDF file"
    raise UnsupportedRobot(
        f"example-robot-data robot {name!r} is described only in SDF ({sdf}), not in URDF: "
        "ftsmc_pin loads URDF robots; give a URDF robot (a robots/ folder, a .urdf path or an "
        "example-robot-data name with a URDF, e.g. ur5 or panda)"
    )


def _fixed_base_example_names() -> tuple[str, ...]:
    """The example-robot-data names whose loader has no free flyer (the ones that can load)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - example-robot-data is a dependency
        return ()
    return tuple(name for name, loader in ROBOTS.items() if not getattr(loader, "free_flyer", True))


def _local_robot_names() -> list[str]:
    names = []
    for folder in default_robots_dirs():
        if folder.is_dir():
            names += [p.name for p in folder.iterdir() if p.is_dir() and any(p.glob("*.urdf"))]
    return names


def _resolve_mesh(filename: str, urdf_dir: Path, package_dirs: Sequence[Path]) -> Path | None:
    if filename.startswith("package://"):
        relative = filename[len("package://") :]
        package, _, rest = relative.partition("/")
        for folder in package_dirs:
            for candidate in (folder / relative, folder / rest if folder.name == package else None):
                if candidate is not None and candidate.is_file():
                    return candidate
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    path = Path(filename)
    path = path if path.is_absolute() else urdf_dir / path
    return path if path.is_file() else None


def _check_urdf(urdf: Path, package_dirs: Sequence[Path]) -> None:
    """Parse the XML (clear error if malformed) and resolve every mesh before Pinocchio does."""
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as error:
        raise UrdfError(f"{urdf}: malformed URDF (XML error: {error}); fix the file") from None
    if root.tag != "robot":
        raise UrdfError(f"{urdf}: not a URDF, the root element is <{root.tag}> instead of <robot>")
    for link in root.iter("link"):
        _check_inertial_xml(urdf, link)
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if _resolve_mesh(filename, urdf.parent, package_dirs) is None:
            searched = ", ".join(str(p) for p in package_dirs)
            raise MeshNotFound(
                f"{urdf}: mesh {filename!r} not found (package folders searched: {searched}); pass "
                "package_dirs=[folder that contains the package folder] or fix the path"
            )


def _check_inertial_xml(urdf: Path, link: ET.Element) -> None:
    """A link's <inertial>: mass finite and >= 0, rotational inertia positive semi-definite."""
    name = link.get("name", "?")
    inertial = link.find("inertial")
    if inertial is None:
        return
    mass_el = inertial.find("mass")
    try:
        mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
    except ValueError:
        raise UrdfError(
            f"{urdf}: link {name!r}: <mass value={mass_el.get('value')!r}> is not a number; "
            "fix the URDF"
        ) from None
    if not (math.isfinite(mass) and mass >= 0.0):
        raise UrdfError(
            f"{urdf}: link {name!r} has mass {mass:g} kg, which is not physical: a mass must be "
            ">= 0 kg; fix <mass value=...> in the URDF"
        )
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        return
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        xx, xy, xz, yy, yz, zz = (float(inertia_el.get(k, "0")) for k in keys)
    except ValueError:
        raise UrdfError(
            f"{urdf}: link {name!r}: an <inertia> entry is not a number; fix the URDF"
        ) from None
    matrix = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if not np.all(np.isfinite(matrix)):
        raise UrdfError(f"{urdf}: link {name!r}: <inertia> is not finite; fix the URDF")
    moments = np.linalg.eigvalsh(matrix)
    tolerance = 1e-12 * max(1.0, float(np.sum(np.abs(moments))))
    if moments[0] < -tolerance:
        raise UrdfError(
            f"{urdf}: link {name!r} has a rotational inertia with principal moments "
            f"{', '.join(f'{m:.4g}' for m in moments)} kg·m², which is not physical: they must "
            "be >= 0 (e.g. ixx, iyy, izz >= 0 with small products); fix <inertia> in the URDF"
        )


def _check_model_inertias(model: pin.Model, name: str) -> None:
    """Every body of a built model has a mass >= 0 (for models not read from our URDF check)."""
    for joint_id in range(1, model.njoints):
        mass = float(model.inertias[joint_id].mass)
        if not (math.isfinite(mass) and mass >= 0.0):
            raise UrdfError(
                f"robot {name!r}: the body of joint {model.names[joint_id]!r} has mass "
                f"{mass:g} kg, which is not physical (a mass must be >= 0 kg); fix the URDF"
            )


@contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Capture what C++ code (urdfdom) writes on file descriptor 2; the lines end up in the
    yielded list when the block ends (and are not shown)."""
    lines: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable fd 2: nothing to capture
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def _urdfdom_message(lines: Sequence[str]) -> str:
    """urdfdom's error lines without the ``at line N in file.cpp`` locations."""
    kept = []
    for line in lines:
        text = line.strip()
        if not text or text.startswith("at line"):
            continue
        kept.append(text.removeprefix("Error:").strip())
    return "; ".join(kept)


def _pin_package_dirs(package_dirs: Sequence[Path]) -> list[str]:
    """Pinocchio looks for package://pkg/x at dir/pkg/x: also give each folder's parent."""
    out: list[str] = []
    for folder in package_dirs:
        for candidate in (folder, folder.parent):
            if str(candidate) not in out:
                out.append(str(candidate))
    return out


def _load_urdf(
    urdf: Path, package_dirs: Sequence[Path] | None
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, tuple[Path, ...]]:
    urdf = urdf.resolve()
    if package_dirs is None:
        dirs = (urdf.parent, *urdf.parents[1:])
    else:
        dirs = tuple(Path(p).expanduser().resolve() for p in package_dirs)
        missing = [str(p) for p in dirs if not p.is_dir()]
        if missing:
            raise MeshNotFound(f"package folder(s) not found: {', '.join(missing)}")
    _check_urdf(urdf, dirs)
    try:
        with _stderr_captured() as parser_output:
            model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as error:
        cause = _urdfdom_message(parser_output) or _urdfdom_message(
            str(error).split("model.", 1)[-1].splitlines()
        )
        detail = f": {cause}" if cause else f": {error}"
        raise UrdfError(
            f"{urdf}: not a valid URDF model (urdfdom says{detail}); fix the file"
        ) from None
    pin_dirs = _pin_package_dirs(dirs)
    try:
        visual = pin.buildGeomFromUrdf(
            model, str(urdf), pin.GeometryType.VISUAL, package_dirs=pin_dirs
        )
        collision = pin.buildGeomFromUrdf(
            model, str(urdf), pin.GeometryType.COLLISION, package_dirs=pin_dirs
        )
    except ValueError as error:
        raise MeshNotFound(f"{urdf}: {error}; pass package_dirs=[...]") from None
    return model, visual, collision, dirs


def _set_joint_value(
    model: pin.Model, q_pin: FloatArray, joint_id: int, value: float, name: str
) -> None:
    joint = model.joints[joint_id]
    kind = _joint_kind(joint)
    if kind == "continuous":
        q_pin[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
    elif joint.nq == 1:
        q_pin[joint.idx_q] = value
    else:
        raise InvalidParameter(
            "locked_configuration", {name: value}, f"joint {name!r} ({kind}) is not a 1-DoF joint"
        )


def _reduce(
    model: pin.Model,
    geometry: list[pin.GeometryModel],
    joints: Sequence[str] | None,
    lock: Sequence[str] | None,
    locked_configuration: Mapping[str, float] | None,
) -> tuple[pin.Model, list[pin.GeometryModel]]:
    names = list(model.names[1:])
    for given in (joints or ()), (lock or ()), (locked_configuration or {}):
        for joint in given:
            if joint not in names:
                raise JointNotFound(joint, names)
    to_lock = set(lock or ())
    if joints is not None:
        if len(set(joints)) == 0:
            raise InvalidParameter("joints", list(joints), "select at least one joint to control")
        both = to_lock & set(joints)
        if both:
            raise InvalidParameter(
                "lock", sorted(both), "these joints are both selected (joints=) and locked"
            )
        to_lock |= set(names) - set(joints)
    if locked_configuration:
        free = sorted(set(locked_configuration) - to_lock)
        if free:
            raise InvalidParameter(
                "locked_configuration",
                free,
                "these joints are not locked: their value is the state's",
            )
    if not to_lock:
        return model, geometry
    reference = pin.neutral(model)
    for joint, value in (locked_configuration or {}).items():
        _set_joint_value(model, reference, model.getJointId(joint), float(value), joint)
    ids = sorted(model.getJointId(joint) for joint in to_lock)
    reduced, reduced_geometry = pin.buildReducedModel(model, geometry, ids, reference)
    return reduced, list(reduced_geometry)


def load_robot(
    source: str | os.PathLike[str],
    joints: Sequence[str] | None = None,
    lock: Sequence[str] | None = None,
    locked_configuration: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] | None = None,
) -> Robot:
    """Load a fixed-base robot as the nominal :class:`Robot`.

    Args:
        source: a folder name under robots/ (or under a folder of ``$FTSMC_PIN_ROBOTS``), a path
            to a robot folder (one .urdf, optionally a model.toml), a path to a .urdf file, or an
            example-robot-data name ("ur5", "panda", ...).
        joints: names of the joints to control (default: all); the others are locked.
        lock: names of joints to lock (default: none, except the Panda's fingers for "panda").
        locked_configuration: joint name -> value [rad or m] of locked joints (default neutral).
        package_dirs: folders searched for ``package://`` meshes (default: the URDF's folder and
            its parents).

    Raises:
        RobotNotFound: no such file, folder or robot name (valid names listed).
        UrdfError: malformed URDF; :class:`UnsupportedJoint` for a joint that is not 1-DoF.
        MeshNotFound: a mesh or a package folder cannot be found.
        JointNotFound: a name in ``joints``, ``lock`` or ``locked_configuration`` is not a joint.
        ModelConfigError: a malformed model.toml.
    """
    text = os.fspath(source)
    path = Path(text).expanduser()
    config = _ModelConfig()
    example = None
    named = _named_robot(text)
    if named is not None:  # a bare name: a robots/ folder or an example-robot-data robot
        kind, where = named
        if path.exists():
            print(
                f"ftsmc-pin: note: robot {text!r} read as the {kind} {where}, not as "
                f"{'the folder' if path.is_dir() else 'the file'} ./{text} of the current "
                f"folder (write ./{text} for that one)",
                file=sys.stderr,
            )
        path = Path(where) if kind == "robots/ folder" else path
    if named is not None and named[0] == "example-robot-data robot":
        example, name, urdf = text, text, None
    elif path.suffix == ".urdf" or (path.is_file() and named is None):
        if not path.is_file():
            raise RobotNotFound(text)
        urdf, name = path, path.stem
    elif path.is_dir() or (
        not path.is_absolute() and any((d / text).is_dir() for d in default_robots_dirs())
    ):
        folder = (
            path
            if path.is_dir()
            else next(d / text for d in default_robots_dirs() if (d / text).is_dir())
        )
        urdfs = sorted(folder.glob("*.urdf"))
        if len(urdfs) != 1:
            found = ", ".join(p.name for p in urdfs) or "none"
            raise UrdfError(
                f"robot folder {folder} must hold exactly one .urdf file (found: {found})"
            )
        urdf, name = urdfs[0], folder.name
        if (folder / "model.toml").is_file():
            config = _read_model_toml(folder / "model.toml")
    else:
        raise RobotNotFound(text, [*_local_robot_names(), *_fixed_base_example_names()])

    if example is not None:
        import example_robot_data

        _check_example_is_urdf(example)
        try:
            wrapper = example_robot_data.load(example)
        except (ImportError, RuntimeError, ValueError, OSError) as error:
            raise UrdfError(
                f"example-robot-data robot {example!r} cannot be loaded: {error}; give a URDF "
                "robot (a robots/ folder, a .urdf path or another name)"
            ) from None
        model, visual, collision = wrapper.model, wrapper.visual_model, wrapper.collision_model
        urdf_path = Path(wrapper.urdf).resolve() if getattr(wrapper, "urdf", None) else None
        dirs = tuple(urdf_path.parents) if urdf_path is not None else ()
        if lock is None and joints is None:
            lock = DEFAULT_LOCKED_JOINTS.get(example)
    else:
        model, visual, collision, dirs = _load_urdf(urdf, package_dirs)
        urdf_path = urdf.resolve()

    full_names = list(model.names[1:])
    if config.armature is not None:
        armature = config.armature
        if not isinstance(armature, Mapping):
            if len(armature) != model.nv:
                raise ModelConfigError(
                    f"model.toml armature has {len(armature)} values but {name!r} has {model.nv} "
                    f"joints ({', '.join(full_names)})"
                )
            armature = dict(zip(full_names, armature, strict=True))
        for joint, value in armature.items():
            if joint not in full_names:
                raise JointNotFound(joint, full_names)
            model.armature[model.joints[model.getJointId(joint)].idx_v] = value
    if config.gravity is not None:
        model.gravity = pin.Motion(np.array([*config.gravity, 0.0, 0.0, 0.0]))

    _check_model_inertias(model, name)
    try:
        link_inertias = _link_inertias(model)
    except RuntimeError as error:  # Pinocchio refuses a non-physical inertia
        raise UrdfError(
            f"robot {name!r}: a link inertia is not physical ({error}); fix the URDF"
        ) from None
    _check_urdf_inertias(link_inertias, name)
    model, (visual, collision) = _reduce(
        model, [visual, collision], joints, lock, locked_configuration
    )
    return Robot(
        model,
        visual,
        collision,
        name=name,
        urdf_path=urdf_path,
        package_dirs=dirs,
        end_effector_frame=config.end_effector_frame,
        perturbations=config.perturbations,
        default_perturbation=config.default_perturbation,
        link_inertias=link_inertias,
    )
