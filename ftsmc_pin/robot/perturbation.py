"""The difference between the nominal model and the true plant: scaled masses and inertias,
moved centres of mass, a payload, armature, joint friction, seeded random inertial errors."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import (
    InvalidParameter,
    PerturbationError,
)
from ..validation import real_array, reject_unknown_keys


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
    """Three finite numbers (a boolean or a string is not a number)."""
    try:
        array = real_array(name, value, size=3)
    except InvalidParameter:
        raise PerturbationError(
            f"{name} must be three finite numbers [x, y, z] in metres, got {value!r}"
        ) from None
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
    `PerturbedRobot.friction_torque`).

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
            up to (viscous + coulomb/ε)/λ_min(M) (`PerturbedRobot.friction_rate`), and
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
        reject_unknown_keys("perturbation", data, known, error=PerturbationError)
        values = dict(data)
        if name is not None:
            values.setdefault("name", name)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain TOML/JSON-friendly fields (inverse of `from_dict`)."""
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

    def describe(self) -> str:
        """One line naming the perturbation and each of its non-identity fields, e.g.
        ``"'heavier': mass ×1.2, payload 0.5 kg on tool0, viscous friction 0.3"``."""

        def amount(value: object, unit: str = "") -> str:
            if isinstance(value, Mapping):
                return "{" + ", ".join(f"{k} {amount(v, unit)}" for k, v in value.items()) + "}"
            if isinstance(value, tuple):  # one per joint: 4 digits each
                return "[" + ", ".join(f"{x:.4g}" for x in value) + "]" + unit
            return f"{value:.4g}{unit}"

        parts = []
        for key, label in (("mass_scale", "mass ×"), ("inertia_scale", "inertia ×"),
                           ("armature_scale", "armature ×")):  # fmt: skip
            value = getattr(self, key)
            if value != 1.0:
                parts.append(f"{label}{amount(value)}")
        if self.com_offset:
            parts.append(f"centre of mass moved on {', '.join(self.com_offset)}")
        if self.payload_mass > 0.0:
            where = self.payload_frame or "the end effector"
            parts.append(f"payload {self.payload_mass:.4g} kg on {where}")
        for key, label in (("viscous_friction", "viscous friction "),
                           ("coulomb_friction", "Coulomb friction ")):  # fmt: skip
            value = getattr(self, key)
            if value != 0.0:
                parts.append(f"{label}{amount(value)}")
        if self.random_percent > 0.0:
            parts.append(f"±{self.random_percent:g} % random inertial error (seed {self.seed})")
        return f"{self.name!r}: " + (", ".join(parts) if parts else "no change")

    @property
    def is_identity(self) -> bool:
        """True when the plant equals the nominal model (no inertial change, no friction)."""
        return self == Perturbation(
            name=self.name, coulomb_smoothing=self.coulomb_smoothing, seed=self.seed
        )
