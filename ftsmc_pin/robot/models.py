"""The nominal [`Robot`][ftsmc_pin.robot.models.Robot] (what the controller believes) and the
[`PerturbedRobot`][ftsmc_pin.robot.models.PerturbedRobot]
(the true plant the simulator integrates)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import (
    FrameNotFound,
    InvalidParameter,
    ModelConfigError,
    PerturbationError,
    UnsupportedJoint,
)
from ..friction import add_friction
from ..interfaces import FastPath, FloatArray, Friction, uses_own
from ..validation import reject_unknown_keys
from .inertia import _link_inertias, _link_table, _per_joint, perturbed_link_inertias
from .perturbation import Perturbation
from .rigid_body import _NO_LIMIT, _as_vector, _joint_kind, _RigidBody


class Robot(_RigidBody):
    """Nominal rigid-body model M0, C0, G0 of a fixed-base robot with 1-DoF joints.

    Implements [`ControlModel`][ftsmc_pin.interfaces.ControlModel]. Build it with
    [`load_robot`][ftsmc_pin.robot.load_robot].

    Attributes:
        name: robot name (folder, URDF or example-robot-data name).
        nv: number of controlled joints.
        joint_names: controlled joints, in Pinocchio's (URDF tree) order.
        model: the reduced ``pin.Model`` (locked joints removed), armature and gravity set.
        data: its ``pin.Data`` (scratch space of every call).
        visual_model, collision_model: reduced geometry models (for the meshcat viewer).
        urdf_path: the URDF file, or ``None``.
        mjcf_path: the MJCF file of a robot read from one (``ftsmc_pin.robot.mjcf.MjcfRobot``:
            its MuJoCo plant's default file), ``None`` for any other robot.
        package_dirs: folders searched for ``package://`` paths.
        position_limits: (lower, upper) (nv,) [rad or m]; ±inf for continuous joints and for
            lower = upper = 0 (the stated reading "no position limit", ``robot/urdf_data``).
        velocity_limit: (nv,) [rad/s or m/s]; inf where the URDF gives none (or 0).
        effort_limit: (nv,) [N·m or N]; inf where the URDF gives none; 0 where it gives 0
            (read as no limit when every joint has 0, refused with torque_limit = "urdf"
            when only some have).
        readings: how the URDF's data was read where it is not literal (lines the run
            prints: ``robot/urdf_data``), and each inertia repair.
        inertia_repairs: the `InertiaRepair` records.
        end_effector_frame: frame traced by `frame_position` by default.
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
        readings: Sequence[str] = (),
        inertia_repairs: Sequence[object] = (),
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
        self.mjcf_path: Path | None = None
        self.package_dirs = tuple(package_dirs)
        self.perturbations: Mapping[str, Perturbation] = MappingProxyType(dict(perturbations or {}))
        if default_perturbation is not None and default_perturbation not in self.perturbations:
            raise ModelConfigError(
                f"default_perturbation {default_perturbation!r} is not one of the named "
                f"perturbations: {', '.join(self.perturbations) or '(none)'}"
            )
        self._default_perturbation = default_perturbation
        self.readings = tuple(readings)
        self.inertia_repairs = tuple(inertia_repairs)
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
        # the stated reading of lower = upper = 0 (robot/urdf_data): no position limit
        zero = (lower == 0.0) & (upper == 0.0)
        lower[zero], upper[zero] = -np.inf, np.inf
        self.position_limits: tuple[FloatArray, FloatArray] = (lower, upper)
        self.velocity_limit = np.where(
            (np.abs(model.velocityLimit) >= _NO_LIMIT) | (model.velocityLimit == 0.0),
            np.inf,
            model.velocityLimit,
        )
        self.effort_limit = np.where(
            np.abs(model.effortLimit) >= _NO_LIMIT, np.inf, model.effortLimit
        )

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, joints={list(self.joint_names)})"

    def massless_joints(self) -> tuple[str, ...]:
        """Joints that move no mass: M_ii ≤ 1e-12 (kg·m² or kg) at the neutral configuration
        (their subtree's links carry no <inertial>), which makes M(q) singular."""
        mass = pin.crba(self.model, self.data, pin.neutral(self.model))
        return tuple(n for i, n in enumerate(self.joint_names) if not mass[i, i] > 1e-12)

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
            perturbation: a [`Perturbation`][ftsmc_pin.robot.perturbation.Perturbation], the name
                of one of `perturbations`, or
                ``None`` for no model error (only ``changes`` apply).
            **changes: fields of [`Perturbation`][ftsmc_pin.robot.perturbation.Perturbation]
                overriding those of ``perturbation``.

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
            valid = [f.name for f in fields(Perturbation)]
            reject_unknown_keys("perturbation", changes, valid, error=PerturbationError)
            perturbation = replace(perturbation, **changes)
        return PerturbedRobot(self, perturbation)


class PerturbedRobot(_RigidBody):
    """True plant M, C, G of Eq. (48) with joint friction: a [`Plant`][ftsmc_pin.interfaces.Plant].

    Attributes:
        nominal_name: name of the nominal robot it was built from.
        perturbation: the [`Perturbation`][ftsmc_pin.robot.perturbation.Perturbation] applied.
        viscous_friction, coulomb_friction: per-joint coefficients (nv,) [N·m·s/rad], [N·m].
        coulomb_smoothing: ε of tanh(q̇/ε) [rad/s] (0: sign).
    """

    def __init__(self, nominal: Robot, perturbation: Perturbation) -> None:
        model = nominal.model.copy()
        links = nominal._links
        names = nominal.joint_names
        perturbed = perturbed_link_inertias(perturbation, links)  # the rule of every engine
        for link, (mass, lever, rotational) in perturbed.items():
            entry = links[link]
            old = entry.inertia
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

    def fast_path(self) -> FastPath:
        """The simulator's path (see `ftsmc_pin.interfaces.FastPath`): ``pin.aba``
        of this model, the friction added by the simulator. A subclass that overrides
        [`forward_dynamics`][ftsmc_pin.robot.models.PerturbedRobot.forward_dynamics] gets the
        generic path through its override instead."""
        if not uses_own(self, PerturbedRobot, "forward_dynamics"):
            return FastPath(engine="pinocchio")
        friction = None
        if self._has_friction:
            friction = Friction(self.viscous_friction, self.coulomb_friction,
                                self.coulomb_smoothing)  # fmt: skip
        return FastPath(pinocchio=self.pinocchio_body(), friction=friction, engine="pinocchio")

    def friction_torque(self, v: FloatArray) -> FloatArray:
        """τ_f = −viscous·q̇ − coulomb·tanh(q̇/ε) (nv,) [N·m]; sign(q̇) when ε = 0
        (`ftsmc_pin.friction.add_friction`)."""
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
        """[`forward_dynamics`][ftsmc_pin.robot.models.PerturbedRobot.forward_dynamics] for float64
        (nv,) arrays known to be finite (the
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
            q: joint positions [rad].
            v: joint velocities [rad/s].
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
