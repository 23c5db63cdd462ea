"""Link inertias as the URDF gave them, their physical checks (triangle inequality) and the
per-link and per-joint values of a perturbation."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import (
    NonPhysicalInertia,
    PerturbationError,
)
from ..interfaces import FloatArray

if TYPE_CHECKING:
    from .perturbation import Perturbation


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
                f"{excess:.1%} of their sum): fix that link's <inertia> in the URDF, or repair "
                "it explicitly with --repair-inertia (scenario [system] repair_inertia = true, "
                "load_robot(..., repair_inertia=True))"
            )


@dataclass(frozen=True)
class InertiaRepair:
    """One link's rotational inertia made physical by `_repair_inertias`.

    Attributes:
        link: the URDF link.
        before, after: its principal moments I1 ≤ I2 ≤ I3 [kg·m²] (same principal axes).
        relative: ‖I_after − I_before‖_F / ‖I_before‖_F of the rotational inertia.
    """

    link: str
    before: tuple[float, float, float]
    after: tuple[float, float, float]
    relative: float

    def line(self) -> str:
        """One line, as the run prints it."""
        return (
            f"inertia repaired (--repair-inertia): link {self.link!r} principal moments "
            f"{', '.join(f'{m:.4g}' for m in self.before)} → "
            f"{', '.join(f'{m:.4g}' for m in self.after)} kg·m² "
            f"(change {self.relative:.1%} of its inertia)"
        )


def _physical_moments(moments: FloatArray) -> FloatArray:
    """Principal moments I1 ≤ I2 ≤ I3 with I3 > I1 + I2 raised to satisfy I3 = I1 + I2: the two
    smallest each by half the excess δ = I3 − I1 − I2. Of the moments that only add inertia
    (I_k' ≥ I_k), this is the nearest in the Euclidean norm; the order is kept, as
    I2 + δ/2 ≤ I3 ⇔ I2 − I1 ≤ I3."""
    excess = float(moments[2] - moments[0] - moments[1])
    if excess <= 0.0:
        return moments
    return moments + np.array([0.5 * excess, 0.5 * excess, 0.0])


def _repair_inertias(model: pin.Model, links: Mapping[str, pin.Inertia]) -> list[InertiaRepair]:
    """Make every link whose own inertia violates the triangle inequality (beyond
    `TRIANGLE_TOLERANCE`) physical, in ``model`` (in place): its rotational inertia
    about its centre of mass gets the moments of `_physical_moments` on the same
    principal axes; mass and centre of mass are kept. The joint inertia that carries the link
    changes by the difference (dynamic parameters are linear in the inertia), and so does the
    copy on the link's FIXED_JOINT frame, so `_link_inertias` reads the repaired link.
    Must run on a model fresh from the URDF parser, before any reduction."""
    repairs = []
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY or frame.name not in links:
            continue
        old = links[frame.name]
        if old.mass <= 0.0 or _triangle_excess(old.inertia) <= TRIANGLE_TOLERANCE:
            continue
        moments, axes = np.linalg.eigh(0.5 * (old.inertia + old.inertia.T))
        fixed = _physical_moments(moments)
        rotational = axes @ np.diag(fixed) @ axes.T
        new = pin.Inertia(old.mass, old.lever, rotational)
        delta = (
            frame.placement.act(new).toDynamicParameters()
            - frame.placement.act(old).toDynamicParameters()
        )
        joint = int(frame.parentJoint)
        model.inertias[joint] = pin.Inertia.FromDynamicParameters(
            model.inertias[joint].toDynamicParameters() + delta
        )
        previous = model.frames[frame.parentFrame]
        if previous.type == pin.FrameType.FIXED_JOINT:
            in_joint = frame.placement.act(new)
            previous.inertia = previous.placement.actInv(in_joint)
            model.frames[frame.parentFrame] = previous
        repairs.append(
            InertiaRepair(
                frame.name,
                tuple(float(m) for m in moments),  # type: ignore[arg-type]
                tuple(float(m) for m in fixed),  # type: ignore[arg-type]
                float(np.linalg.norm(rotational - old.inertia) / np.linalg.norm(old.inertia)),
            )
        )
    return repairs


def _check_physical(link: str, mass: float, rotational: FloatArray, slack: float = 0.0) -> None:
    """Mass > 0, rotational inertia PSD, principal moments satisfy the triangle inequality
    (up to ``slack``, the relative excess the URDF's own inertia of the link already has,
    within `TRIANGLE_TOLERANCE`)."""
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


def perturbed_link_inertias(
    perturbation: Perturbation,
    links: Mapping[str, _Link],
    start: Mapping[str, tuple[float, FloatArray, FloatArray]] | None = None,
) -> dict[str, tuple[float, FloatArray, FloatArray]]:
    """The inertia of every link with mass under ``perturbation``, the one rule for every
    plant engine (Pinocchio's `PerturbedRobot` and the MuJoCo plant).

    Each link's mass is multiplied by its ``mass_scale``, its centre of mass moved by its
    ``com_offset`` and its rotational inertia multiplied by its ``inertia_scale``; then, with
    ``random_percent`` > 0, the random inertial error of `_random_inertia`, drawn link by
    link in the table's order from ``default_rng(seed)``, so that every engine draws the same.

    Args:
        perturbation: the `Perturbation` applied.
        links: the robot's link table (link name -> its own inertia and attachment).
        start: per link, the (mass [kg], lever (3,) [m], rotational (3, 3) [kg·m²]) to perturb
            instead of the link's own URDF inertia (an MJCF body's); default: the URDF's.

    Returns:
        Link name -> the perturbed (mass, lever, rotational inertia about the centre of mass),
        in the link's body frame, for every link with mass.

    Raises:
        PerturbationError: an unknown link, a change of a massless link, or a result that is not
            a physical inertia (named).
    """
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
    out = {}
    for link, entry in links.items():
        if entry.inertia.mass <= 0.0:
            continue
        if start is not None and link in start:
            old_mass, old_lever, old_rot = start[link]
        else:
            own = entry.inertia
            old_mass, old_lever, old_rot = float(own.mass), own.lever, own.inertia
        old_lever = np.array(old_lever, dtype=float)
        old_rot = np.array(old_rot, dtype=float)
        offset = np.asarray(perturbation.com_offset.get(link, (0.0, 0.0, 0.0)), dtype=float)
        mass = old_mass * mass_scale[link]
        lever = old_lever + offset
        rotational = old_rot * inertia_scale[link]
        if perturbation.random_percent > 0.0:
            mass, lever, rotational = _random_inertia(
                mass, lever, rotational, perturbation.random_percent, rng
            )
        _check_physical(link, mass, rotational, _triangle_excess(old_rot))
        out[link] = (mass, lever, rotational)
    return out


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
