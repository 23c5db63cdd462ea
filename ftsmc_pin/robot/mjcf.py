"""An MJCF file as a robot: MuJoCo compiles the file (defaults classes, ``inertiafromgeom``,
``angle="degree"``, armature, actuators: what MuJoCo's compiler says the file means), the
Pinocchio model is built from the compiled ``MjModel`` body by body, and the two are
cross-checked at load (M(q) and the bias forces at seeded states).

Readings (each is one line of ``Robot.readings``, printed in the run header):

* A top-level body with a free joint and no hinge or slide below it (a free object) is left
  out of the robot. A free joint with hinges or slides below it is a floating-base robot:
  refused, naming the body. Ball joints are refused, naming the joint.
* Every tree with a hinge or slide joint belongs to the robot; ``--lock`` removes joints that
  are not arm joints (a goal marker on slides, fingers). Bodies welded to the world (no joint
  between them and it) are the fixed base: their mass does not move.
* A joint ``ref`` is honoured: the robot's coordinate is MuJoCo's ``qpos`` (the body is where
  the file puts it at q = ref). A joint stiffness (spring) or a body's ``gravcomp`` is a
  passive force of MuJoCo's only: said in a reading.
* The effort limit of a joint is read from the actuators acting on it through a joint
  transmission: ``gear`` x gain x ``ctrlrange`` (the smaller of |low|, |high|) of a motor,
  ``forcerange`` of any actuator (the smaller of |low|, |high|), and the joint's
  ``actuatorfrcrange``; the smallest of those that apply. Two or more actuators on one joint:
  the sum of their limits (they can push together). No actuator: no effort limit.
* ``damping`` and ``frictionloss`` become the viscous and Coulomb friction of the named
  perturbation ``mjcf_friction`` (the default perturbation unless ``model.toml`` names one);
  Coulomb friction through tanh(q̇/ε) with the perturbation's default ε.

Long module: reading the compiled model, building Pinocchio's, its checks and the load-time
cross-check are one conversion, each step relying on the one before.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..errors import (
    MjcfMismatch,
    ModelConfigError,
    NonPhysicalInertia,
    UnsupportedJoint,
    UrdfError,
)
from .inertia import InertiaRepair, _physical_moments
from .models import Robot
from .perturbation import Perturbation

if TYPE_CHECKING:  # MuJoCo itself is imported where an MJCF model is read (see `_mujoco`)
    import mujoco

#: Relative tolerance of the load-time cross-check: an entry of M(q) (or of the bias forces)
#: differs when |MuJoCo - Pinocchio| > CROSS_CHECK_TOLERANCE x the largest |entry|. Both are
#: exact rigid-body algorithms in double precision on the same numbers: they agree to ~1e-14.
CROSS_CHECK_TOLERANCE = 1e-9
#: Number of seeded states (q, v) of the cross-check.
CROSS_CHECK_STATES = 3
#: Seed of the cross-check states (the same check on every load).
CROSS_CHECK_SEED = 20250
#: Name of the perturbation holding the file's ``damping`` and ``frictionloss``.
FRICTION_PERTURBATION = "mjcf_friction"

_NO_LIMIT = np.finfo(float).max


def _mujoco() -> Any:
    """The ``mujoco`` module, imported by the first function that reads an MJCF model: a
    robot read from a URDF never needs it, and importing it takes a good part of a second."""
    import mujoco

    return mujoco


def joint_types() -> tuple[int, int, int, int]:
    """MuJoCo's joint type codes (``mjtJoint``): hinge, slide, free, ball."""
    kinds = _mujoco().mjtJoint
    return (
        int(kinds.mjJNT_HINGE), int(kinds.mjJNT_SLIDE), int(kinds.mjJNT_FREE),
        int(kinds.mjJNT_BALL),
    )  # fmt: skip


def is_mjcf(path: Path) -> bool:
    """Whether the XML file at ``path`` is an MJCF model (its root element is <mujoco>)."""
    try:
        for _, element in ET.iterparse(path, events=("start",)):
            return element.tag == "mujoco"
    except ET.ParseError:
        return False
    return False


@dataclass
class MjcfRobotModel:
    """The Pinocchio model of a compiled MJCF and what was read on the way.

    Attributes:
        model: the Pinocchio model (one joint per hinge or slide, armature, limits, efforts,
            gravity set).
        link_inertias: each moving MuJoCo body's own inertia in its body frame.
        damping, frictionloss: per joint of ``model`` [N·m·s/rad], [N·m].
        readings: how the file was read where it is not literal.
        mj: the compiled MuJoCo model.
        repairs: the inertias made physical (``repair_inertia``).
    """

    model: pin.Model
    link_inertias: dict[str, pin.Inertia]
    damping: dict[str, float]
    frictionloss: dict[str, float]
    readings: list[str]
    mj: mujoco.MjModel
    repairs: list[InertiaRepair] = field(default_factory=list)


def _repair_spec(spec: mujoco.MjSpec) -> list[InertiaRepair]:
    """Make every explicit body inertia that violates the triangle inequality physical, in
    ``spec`` (in place), by the URDF loader's rule (`_physical_moments`: the two smallest
    principal moments raised by half the excess, same axes; plus 1e-12·I3 each so that the
    rounding of I1 + I2 leaves MuJoCo's check no excess)."""
    from ..mujoco.model import quaternion_of

    repairs = []
    for body in spec.bodies:
        if not body.explicitinertial:
            continue
        full = np.asarray(body.fullinertia, dtype=float)
        if np.isfinite(full[0]):
            xx, yy, zz, xy, xz, yz = full
            rotational = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        else:
            rotation = _rotation(body.iquat)
            rotational = rotation @ np.diag(np.asarray(body.inertia, dtype=float)) @ rotation.T
        moments, axes = np.linalg.eigh(rotational)
        if not moments[2] > moments[0] + moments[1]:
            continue
        if np.linalg.det(axes) < 0:
            axes[:, 0] = -axes[:, 0]
        fixed = _physical_moments(moments) + np.array([1.0, 1.0, 0.0]) * 1e-12 * moments[2]
        body.inertia = fixed
        body.iquat = quaternion_of(axes)
        body.fullinertia = np.full(6, np.nan)
        after = axes @ np.diag(fixed) @ axes.T
        change = float(np.linalg.norm(after - rotational) / np.linalg.norm(rotational))
        repairs.append(
            InertiaRepair(
                body.name,
                tuple(float(m) for m in moments),  # type: ignore[arg-type]
                tuple(float(m) for m in fixed),  # type: ignore[arg-type]
                change,
            )
        )
    return repairs


def _element(message: str) -> str:
    """The element MuJoCo's compiler message names ("Element name 'x'"), or ''."""
    found = re.search(r"Element name '([^']*)'", message)
    return found.group(1) if found else ""


def compile_mjcf(
    path: Path, repair_inertia: bool = False
) -> tuple[mujoco.MjModel, list[InertiaRepair]]:
    """MuJoCo's compilation of the file. A non-physical inertia is refused in one line naming
    the body, or with ``repair_inertia`` made physical (`_repair_spec`, each change an
    `InertiaRepair`).

    Raises:
        NonPhysicalInertia: a body inertia violates the triangle inequality (without
            ``repair_inertia``).
        UrdfError: MuJoCo cannot read or compile the file: a body with a joint and zero mass
            and inertia, a range with lower > upper, or MuJoCo's own message, naming the
            element.
    """
    mujoco = _mujoco()
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as error:
        message = " ".join(str(error).split())
        raise UrdfError(f"MJCF {path.name}: MuJoCo cannot read it: {message}") from None
    repairs = _repair_spec(spec) if repair_inertia else []
    try:
        compiled = spec.compile()
    except ValueError as error:
        message = " ".join(str(error).split())
        element = _element(message)
        if "A + B >= C" in message:
            raise NonPhysicalInertia(
                f"MJCF {path.name}: body {element!r} has a non-physical inertia (principal "
                "moments violate I1 + I2 >= I3); fix its <inertial>, or pass --repair-inertia "
                "(repair_inertia=True)"
            ) from None
        if "mass and inertia of moving bodies" in message:
            raise UrdfError(
                f"MJCF {path.name}: body {element!r} has a joint and zero mass and inertia (no "
                "<inertial> and no geom giving it mass); give it an <inertial> or geoms with "
                "mass"
            ) from None
        if "range[0] should be smaller than range[1]" in message:
            raise UrdfError(
                f"MJCF {path.name}: joint {element!r} has a range with lower > upper; give "
                'range="lower upper" with lower <= upper'
            ) from None
        raise UrdfError(f"MJCF {path.name}: MuJoCo cannot compile it: {message}") from None
    return compiled, repairs


def _name(mj: mujoco.MjModel, kind: mujoco.mjtObj, index: int, what: str) -> str:
    mujoco = _mujoco()
    return mujoco.mj_id2name(mj, kind, index) or f"{what}{index}"


def _body(mj: mujoco.MjModel, b: int) -> str:
    mujoco = _mujoco()
    return _name(mj, mujoco.mjtObj.mjOBJ_BODY, b, "body")


def _joint(mj: mujoco.MjModel, j: int) -> str:
    mujoco = _mujoco()
    return _name(mj, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")


def _rotation(quat: np.ndarray) -> np.ndarray:
    mujoco = _mujoco()
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


def _subtree_joint_types(mj: mujoco.MjModel, root: int) -> set[int]:
    types: set[int] = set()
    for b in range(mj.nbody):
        top = b
        while top != 0 and int(mj.body_parentid[top]) != 0 and top != root:
            top = int(mj.body_parentid[top])
        if top == root:
            adr, num = int(mj.body_jntadr[b]), int(mj.body_jntnum[b])
            types |= {int(mj.jnt_type[j]) for j in range(adr, adr + num)}
    return types


def _left_out(mj: mujoco.MjModel, path: Path) -> tuple[set[int], list[str]]:
    """Top-level bodies left out of the robot (free objects), after refusing a floating base
    and ball joints."""
    hinge, slide, free, ball = joint_types()
    left: set[int] = set()
    readings = []
    for b in range(1, mj.nbody):
        if int(mj.body_parentid[b]) != 0:
            continue
        types = _subtree_joint_types(mj, b)
        if free in types:
            if types & {hinge, slide}:
                raise UnsupportedJoint(
                    f"MJCF {path.name}: body {_body(mj, b)!r} has a free joint (a floating "
                    "base) with hinges or slides below it; only fixed-base robots are "
                    "supported: remove the <freejoint> to fix the base to the world"
                )
            left.add(b)
            readings.append(
                f"MJCF reading: body {_body(mj, b)!r} (a free object) is not part of the robot: "
                "left out of the controlled model"
            )
    for j in range(mj.njnt):
        if int(mj.jnt_type[j]) == ball:
            raise UnsupportedJoint(
                f"MJCF {path.name}: joint {_joint(mj, j)!r} is a ball joint; only hinge and "
                "slide joints are supported (as URDF revolute and prismatic)"
            )
    return left, readings


def _effort_limits(
    mj: mujoco.MjModel, path: Path, joints: Sequence[int]
) -> tuple[dict[int, float], list[str]]:
    """The effort limit of each joint from its actuators (module docstring), and the readings."""
    mujoco = _mujoco()
    trn_joint = int(mujoco.mjtTrn.mjTRN_JOINT)
    fixed, no_bias = int(mujoco.mjtGain.mjGAIN_FIXED), int(mujoco.mjtBias.mjBIAS_NONE)
    acting: dict[int, list[float]] = {j: [] for j in joints}
    names: dict[int, list[str]] = {j: [] for j in joints}
    readings = []
    for a in range(mj.nu):
        actuator = _name(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, a, "actuator#")
        if int(mj.actuator_trntype[a]) != trn_joint:
            readings.append(
                f"MJCF reading: actuator {actuator!r} does not act through a joint transmission "
                "(tendon, site, body...): not read as an effort limit"
            )
            continue
        j = int(mj.actuator_trnid[a, 0])
        if j not in acting:
            continue
        gear = abs(float(mj.actuator_gear[a, 0]))
        bounds = []
        motor = int(mj.actuator_gaintype[a]) == fixed and int(mj.actuator_biastype[a]) == no_bias
        if motor and mj.actuator_ctrllimited[a]:
            low, high = (float(x) for x in mj.actuator_ctrlrange[a])
            bounds.append(gear * abs(float(mj.actuator_gainprm[a, 0])) * min(abs(low), abs(high)))
        if mj.actuator_forcelimited[a]:
            low, high = (float(x) for x in mj.actuator_forcerange[a])
            bounds.append(gear * min(abs(low), abs(high)))
        acting[j].append(min(bounds) if bounds else np.inf)
        names[j].append(actuator)
    out: dict[int, float] = {}
    none = []
    for j in joints:
        limit = float(sum(acting[j])) if acting[j] else np.inf
        if mj.jnt_actfrclimited[j]:
            low, high = (float(x) for x in mj.jnt_actfrcrange[j])
            limit = min(limit, min(abs(low), abs(high)))
        out[j] = limit
        if len(acting[j]) > 1:
            readings.append(
                f"MJCF reading: joint {_joint(mj, j)!r} is driven by {len(acting[j])} actuators "
                f"({', '.join(names[j])}): its effort limit is the sum of theirs, {limit:g}"
            )
        elif not acting[j] and not mj.jnt_actfrclimited[j]:
            none.append(_joint(mj, j))
    if none:
        readings.append(
            f"MJCF reading: no actuator drives joint(s) {', '.join(none)}: no effort limit"
        )
    return out, readings


def _inertia(mj: mujoco.MjModel, b: int) -> pin.Inertia:
    """Body ``b``'s own inertia in its body frame."""
    rotation = _rotation(mj.body_iquat[b])
    rotational = rotation @ np.diag(mj.body_inertia[b]) @ rotation.T
    return pin.Inertia(float(mj.body_mass[b]), mj.body_ipos[b].copy(), rotational)


def _joint_model(kind: int, axis: np.ndarray) -> pin.JointModel:
    unit = axis / np.linalg.norm(axis)
    hinge = joint_types()[0]
    if kind == hinge:
        return pin.JointModelRevoluteUnaligned(*unit)
    return pin.JointModelPrismaticUnaligned(*unit)


def pinocchio_model(mj: mujoco.MjModel, path: Path) -> MjcfRobotModel:
    """Build the Pinocchio model of a compiled MJCF (module docstring for the readings).

    Raises:
        UnsupportedJoint: a floating base, a ball joint, or no hinge or slide at all.
        UrdfError: a body with a joint and zero mass and inertia; a range with lower > upper.
    """
    mujoco = _mujoco()
    hinge = joint_types()[0]
    left, readings = _left_out(mj, path)
    model = pin.Model()
    gravity = np.asarray(mj.opt.gravity, dtype=float)
    if mj.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY):
        gravity = np.zeros(3)
        readings.append('MJCF reading: gravity is disabled (<flag gravity="disable"/>): none')
    model.gravity = pin.Motion(np.array([*gravity, 0.0, 0.0, 0.0]))
    # (Pinocchio joint id, placement of the MuJoCo body frame in that joint's frame) per body
    where: dict[int, tuple[int, pin.SE3]] = {0: (0, pin.SE3.Identity())}
    frame_of: dict[int, int] = {0: 0}
    links: dict[str, pin.Inertia] = {}
    damping: dict[str, float] = {}
    frictionloss: dict[str, float] = {}
    joints: list[int] = []
    for b in range(1, mj.nbody):
        parent = int(mj.body_parentid[b])
        top = b
        while int(mj.body_parentid[top]) != 0:
            top = int(mj.body_parentid[top])
        if top in left:
            continue
        parent_joint, parent_in_joint = where[parent]
        body_in_parent = pin.SE3(_rotation(mj.body_quat[b]), mj.body_pos[b].copy())
        placement = parent_in_joint * body_in_parent  # body frame at qpos0, in the joint frame
        name = _body(mj, b)
        adr, num = int(mj.body_jntadr[b]), int(mj.body_jntnum[b])
        joint_id, current, parent_frame = parent_joint, placement, frame_of[parent]
        for j in range(adr, adr + num):
            kind, axis, anchor = int(mj.jnt_type[j]), mj.jnt_axis[j].copy(), mj.jnt_pos[j].copy()
            ref = float(mj.qpos0[mj.jnt_qposadr[j]])
            unit = axis / np.linalg.norm(axis)
            # the joint's motion is the identity at q = ref (qpos0): there the body is where
            # the file puts it; each joint of a body moves the frame the next one is placed in
            offset = (
                pin.SE3(pin.exp3(-ref * unit), np.zeros(3))
                if kind == hinge
                else pin.SE3(np.eye(3), -ref * unit)
            )
            joint_placement = current * pin.SE3(np.eye(3), anchor) * offset
            joint_name = _joint(mj, j)
            dof = int(mj.jnt_dofadr[j])
            lower, upper = -_NO_LIMIT, _NO_LIMIT
            low, high = (float(x) for x in mj.jnt_range[j])
            if low > high:  # MuJoCo's limited="auto" reads it as no limit, without a word
                raise UrdfError(
                    f"MJCF {path.name}: joint {joint_name!r} has a range with lower > upper "
                    f'(range="{low:g} {high:g}" as compiled); give range="lower upper" with '
                    "lower <= upper"
                )
            if mj.jnt_limited[j]:
                lower, upper = low, high
            joint_id = model.addJoint(
                joint_id,
                _joint_model(kind, axis),
                joint_placement,
                joint_name,
                np.array([np.inf]),
                np.array([np.inf]),
                np.array([lower]),
                np.array([upper]),
            )
            parent_frame = model.addJointFrame(joint_id, parent_frame)
            model.armature[model.joints[joint_id].idx_v] = float(mj.dof_armature[dof])
            damping[joint_name] = float(mj.dof_damping[dof])
            frictionloss[joint_name] = float(mj.dof_frictionloss[dof])
            joints.append(j)
            current = pin.SE3(np.eye(3), -anchor)
        body_in_joint = current
        inertia = _inertia(mj, b)
        if num and inertia.mass <= 0.0 and not np.any(mj.body_inertia[b] > 0.0):
            raise UrdfError(
                f"MJCF {path.name}: body {name!r} has a joint and zero mass and inertia (no "
                "<inertial>, no geom giving it mass); give it an <inertial> or geoms with mass"
            )
        if joint_id > 0:
            model.appendBodyToJoint(joint_id, inertia, body_in_joint)
            links[name] = inertia
        frame = model.addFrame(
            pin.Frame(name, joint_id, parent_frame, body_in_joint, pin.FrameType.BODY),
            False,  # the inertia is the joint's already (appendBodyToJoint)
        )
        frame_of[b] = frame
        where[b] = (joint_id, body_in_joint)
    for s in range(mj.nsite):
        b = int(mj.site_bodyid[s])
        if b not in where:
            continue
        joint_id, body_in_joint = where[b]
        site = pin.SE3(_rotation(mj.site_quat[s]), mj.site_pos[s].copy())
        model.addFrame(
            pin.Frame(
                _name(mj, mujoco.mjtObj.mjOBJ_SITE, s, "site"),
                joint_id,
                frame_of[b],
                body_in_joint * site,
                pin.FrameType.OP_FRAME,
            )
        )
    if mj.neq:
        names = ", ".join(
            _name(mj, mujoco.mjtObj.mjOBJ_EQUALITY, e, "equality#") for e in range(mj.neq)
        )
        readings.append(
            f"MJCF reading: equality constraint(s) {names}: MuJoCo's plant keeps them, the "
            "Pinocchio model and plant do not (lock joints they couple)"
        )
    springs = [_joint(mj, j) for j in joints if float(mj.jnt_stiffness[j]) != 0.0]
    if springs:
        readings.append(
            f"MJCF reading: joint(s) {', '.join(springs)} have a stiffness (a spring): MuJoCo "
            "applies it as a passive force; the Pinocchio model and plant have no spring"
        )
    compensated = [_body(mj, b) for b in where if b and float(mj.body_gravcomp[b]) != 0.0]
    if compensated:
        readings.append(
            f"MJCF reading: body(ies) {', '.join(compensated)} have gravcomp: MuJoCo applies it "
            "as a passive force; the Pinocchio model and plant have full gravity"
        )
    if not joints:
        raise UnsupportedJoint(
            f"MJCF {path.name}: the model has no hinge or slide joint: nothing to control"
        )
    efforts, effort_readings = _effort_limits(mj, path, joints)
    for j in joints:
        idx = model.joints[model.getJointId(_joint(mj, j))].idx_v
        model.effortLimit[idx] = efforts[j] if np.isfinite(efforts[j]) else _NO_LIMIT
    return MjcfRobotModel(
        model=model,
        link_inertias=links,
        damping=damping,
        frictionloss=frictionloss,
        readings=[*readings, *effort_readings],
        mj=mj,
    )


def cross_check(mj: mujoco.MjModel, model: pin.Model, path: Path) -> None:
    """M(q) and the bias forces C(q, q̇)q̇ + G(q) of MuJoCo (``mj_fullM`` after
    ``mj_forward``, ``qfrc_bias``) and of ``model`` (``crba``, ``rnea(q, q̇, 0)``) agree within
    `CROSS_CHECK_TOLERANCE` relative at `CROSS_CHECK_STATES` seeded states. MuJoCo's M
    holds the armature, as ``crba`` does with ``model.armature``; ``qfrc_bias`` holds no
    passive force (damping), nor does ``rnea`` with zero acceleration.

    Raises:
        MjcfMismatch: they differ, naming the joint of the first differing dof.
    """
    mujoco = _mujoco()
    data = mujoco.MjData(mj)
    pdata = model.createData()
    rng = np.random.default_rng(CROSS_CHECK_SEED)
    qpos_of, dof_of, names = [], [], []
    for j in range(1, model.njoints):
        jid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, model.names[j])
        qpos_of.append(int(mj.jnt_qposadr[jid]))
        dof_of.append(int(mj.jnt_dofadr[jid]))
        names.append(model.names[j])
    qpos_of_a, dof_of_a = np.array(qpos_of), np.array(dof_of)
    full = np.zeros((mj.nv, mj.nv))
    for _ in range(CROSS_CHECK_STATES):
        q = rng.uniform(-np.pi, np.pi, model.nq)
        v = rng.uniform(-2.0, 2.0, model.nv)
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        bounded = (lower > -_NO_LIMIT) & (upper < _NO_LIMIT)
        q[bounded] = lower[bounded] + rng.uniform(0, 1, int(bounded.sum())) * (
            upper[bounded] - lower[bounded]
        )
        mujoco.mj_resetData(mj, data)
        data.qpos[qpos_of_a] = q
        data.qvel[dof_of_a] = v
        mujoco.mj_forward(mj, data)
        try:
            mujoco.mj_fullM(mj, data, full)  # MuJoCo 4
        except TypeError:  # pragma: no cover - MuJoCo 3: mj_fullM(m, dst, qM)
            mujoco.mj_fullM(mj, full, data.qM)
        mass_mj = full[np.ix_(dof_of_a, dof_of_a)]
        bias_mj = data.qfrc_bias[dof_of_a]
        mass_pin = pin.crba(model, pdata, q)
        mass_pin = np.triu(mass_pin) + np.triu(mass_pin, 1).T
        bias_pin = pin.rnea(model, pdata, q, v, np.zeros(model.nv))
        # the bias forces' scale: what M(q) makes of the state's speeds and of gravity (a bias
        # near 0, e.g. a vertical axis at rest, is compared at the size it could have had)
        size = float(np.abs(mass_mj).max())
        reach = size * (1.0 + float(np.abs(v).max()) ** 2 + float(np.linalg.norm(mj.opt.gravity)))
        for label, a, b, floor in (
            ("M(q)", mass_mj, mass_pin, size),
            ("bias forces", bias_mj, bias_pin, reach),
        ):
            scale = max(float(np.abs(a).max()), float(np.abs(b).max()), floor, 1e-300)
            bad = np.abs(a - b) > CROSS_CHECK_TOLERANCE * scale
            if np.any(bad):
                rows = np.nonzero(bad.any(axis=1) if bad.ndim == 2 else bad)[0]
                i = int(rows[0])
                raise MjcfMismatch(
                    f"MJCF {path.name}: the Pinocchio model built from MuJoCo's compilation "
                    f"differs from MuJoCo's {label} first at joint {names[i]!r} (dof {i}; "
                    f"largest difference {float(np.abs(a - b).max()):.3g}, relative "
                    f"{float(np.abs(a - b).max()) / scale:.3g} > {CROSS_CHECK_TOLERANCE:g}); "
                    "this MJCF uses a feature the conversion does not reproduce (please report "
                    "it)"
                )


def load_mjcf_model(path: Path, repair_inertia: bool = False) -> MjcfRobotModel:
    """Compile ``path`` with MuJoCo, build its Pinocchio model and cross-check the two.

    Raises:
        ModelConfigError: the file does not exist.
        UrdfError (and subclasses), MjcfMismatch: see `pinocchio_model`, `cross_check`.
    """
    if not path.is_file():
        raise ModelConfigError(f"MJCF file {str(path)!r} not found")
    mj, repairs = compile_mjcf(path, repair_inertia)
    built = pinocchio_model(mj, path)
    built.repairs = repairs
    cross_check(mj, built.model, path)
    return built


def mjcf_friction(
    built: MjcfRobotModel,
    joints: Sequence[str],
    perturbations: Mapping[str, Perturbation],
    default: str | None,
) -> tuple[dict[str, Perturbation], str | None, list[str]]:
    """The file's ``damping`` and ``frictionloss`` on the controlled ``joints`` as the named
    perturbation `FRICTION_PERTURBATION` (the default unless ``model.toml`` names one), and
    the reading that says so; nothing when the file has neither."""
    viscous = tuple(built.damping[j] for j in joints)
    coulomb = tuple(built.frictionloss[j] for j in joints)
    out = dict(perturbations)
    if not (any(viscous) or any(coulomb)):
        return out, default, []
    out[FRICTION_PERTURBATION] = Perturbation(
        name=FRICTION_PERTURBATION, viscous_friction=viscous, coulomb_friction=coulomb
    )
    chosen = default if default is not None else FRICTION_PERTURBATION
    which = (
        "the default perturbation"
        if chosen == FRICTION_PERTURBATION
        else f"not the default: model.toml names {default!r}"
    )
    pairs = ", ".join(f"{j} {v:g}/{c:g}" for j, v, c in zip(joints, viscous, coulomb, strict=True))
    line = (
        f"MJCF reading: damping/frictionloss ({pairs}; N·m·s/rad / N·m, N·s/m / N on a slide) "
        "are the viscous and Coulomb friction "
        f"of perturbation {FRICTION_PERTURBATION!r} ({which}; Coulomb through tanh(q̇/ε), "
        f"ε = {out[FRICTION_PERTURBATION].coulomb_smoothing:g} rad/s), not of the nominal model"
    )
    return out, chosen, [line]


class MjcfRobot(Robot):
    """A `Robot` read from an MJCF file (built by `load_robot`).

    Attributes:
        mjcf_path: the MJCF file (the default file of its MuJoCo plant).
        mjcf_joint_names: every hinge and slide joint of the robot in the file, locked ones
            included (the joints a MuJoCo plant of the same file may hold).
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        *,
        mjcf_path: Path,
        mjcf_joint_names: Sequence[str],
        **kwargs: Any,
    ) -> None:
        super().__init__(model, visual_model, collision_model, **kwargs)
        self.mjcf_path = Path(mjcf_path)
        self.mjcf_joint_names = tuple(mjcf_joint_names)


def check_actuators(built: MjcfRobotModel, path: Path, controlled: Sequence[str]) -> None:
    """Refuse an actuator that leaves a controlled joint 0 N·m in one direction (the MJCF
    plant's own check, ``ftsmc_pin.mujoco.model``), once the locked joints are known.

    Raises:
        MjcfMismatch: such an actuator, in one line naming it and its joint.
    """
    from ..mujoco.model import check_actuators as check_plant_actuators

    check_plant_actuators(built.mj, path, set(controlled))
