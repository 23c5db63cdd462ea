"""The MuJoCo model of a robot: built from the Pinocchio model's own joint placements and link
inertias (whatever the URDF's meshes), or read from a user's MJCF file whose joints are matched
to the URDF's by name."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import MjcfMismatch, ModelConfigError
from ..robot.inertia import _physical_moments
from ..robot.rigid_body import _joint_kind

#: Mass [kg] and principal moment [kg·m²] given to a moving MuJoCo body that has none: MuJoCo
#: refuses a moving body without mass or rotational inertia (a point mass, a massless link
#: between two joints), which Pinocchio accepts. 1e-12 is far below any robot's inertia (the
#: two-link arm's M is ≥ 5 kg·m²) and far above MuJoCo's threshold (mjMINVAL = 1e-15).
INERTIA_FLOOR = 1e-12

_HINGE, _SLIDE = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE
_MJ_TYPE = {"revolute": _HINGE, "continuous": _HINGE, "prismatic": _SLIDE}
_TYPE_NAME = {
    mujoco.mjtJoint.mjJNT_FREE: "free",
    mujoco.mjtJoint.mjJNT_BALL: "ball",
    _SLIDE: "slide",
    _HINGE: "hinge",
}


@dataclass
class BuiltModel:
    """A compiled MuJoCo model and how its coordinates map to the robot's joints.

    Attributes:
        model: the ``mujoco.MjModel`` (not yet perturbed).
        qpos: index in ``qpos`` of each controlled joint, in the robot's order.
        dof: index in ``qvel`` (and every dof array) of each controlled joint.
        source: ``"urdf"`` (built from the Pinocchio model) or the MJCF path.
        generated: True when built from the Pinocchio model (bodies and frames named as the
            URDF's links; a Pinocchio frame maps to its joint's body).
    """

    model: mujoco.MjModel
    qpos: np.ndarray
    dof: np.ndarray
    source: str
    generated: bool


def quaternion_of(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    out = np.empty(4)
    mujoco.mju_mat2Quat(out, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return out


def _principal(rotational: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (≥ 0, rounding set to 0) and the quaternion of their axes."""
    moments, axes = np.linalg.eigh(0.5 * (rotational + rotational.T))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    tolerance = 1e-14 * max(1.0, float(np.abs(moments).max()))
    moments = np.where(np.abs(moments) <= tolerance, 0.0, moments)
    return moments, quaternion_of(axes)


def _set_inertial(body: mujoco.MjsBody, mass: float, lever, rotational: np.ndarray) -> None:
    """The body's inertial. MuJoCo refuses principal moments with I3 > I1 + I2 by any amount;
    the robot loader accepts an excess up to 1e-6 of their sum as rounding of the URDF's
    printed values (finger_edu's finger_lower_link), so such an excess is removed here by
    raising I1 and I2 by half of it (the repair's own rule, `_physical_moments`; a change of
    the link's inertia below 1e-6 of its sum), plus 1e-12·I3 each so that the rounding of
    I1 + I2 cannot leave an excess."""
    moments, quat = _principal(rotational)
    if moments[2] > moments[0] + moments[1]:
        moments = _physical_moments(moments) + np.array([1.0, 1.0, 0.0]) * 1e-12 * moments[2]
    body.mass = float(mass)
    body.ipos = np.asarray(lever, dtype=float)
    body.iquat = quat
    body.inertia = moments
    body.explicitinertial = True


def spec_from_robot(robot) -> mujoco.MjSpec:
    """An MjSpec of a (reduced) `Robot`: one body per moving joint at
    Pinocchio's joint placement, with a hinge or slide joint along Pinocchio's axis, the
    nominal armature and the URDF's position limits (MuJoCo enforces them with ``mj_step``
    only); each link of the robot a body welded to its joint's body, named as the link, with
    the link's own inertia. Locked joints are already fused in the reduced model. No geometry:
    the URDF's meshes are irrelevant to the dynamics."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # joint ranges in rad (MJCF's default unit is the degree)
    spec.modelname = str(robot.name)
    spec.option.gravity = np.asarray(model.gravity.linear, dtype=float)
    links_of: dict[int, list[tuple[str, object]]] = {}
    for name, link in robot._links.items():
        links_of.setdefault(link.joint_id, []).append((name, link))
    bodies: dict[int, mujoco.MjsBody] = {0: spec.worldbody}
    lower, upper = robot.position_limits
    for j in range(1, model.njoints):
        joint = model.joints[j]
        kind = _joint_kind(joint)
        own = [(n, lk) for n, lk in links_of.get(j, []) if lk.placement.isIdentity(1e-12)]
        name = own[0][0] if own else f"{model.names[j]}_frame"
        placement = model.jointPlacements[j]
        body = bodies[int(model.parents[j])].add_body(
            name=name, pos=placement.translation.copy(), quat=quaternion_of(placement.rotation)
        )
        bodies[j] = body
        motion = np.asarray(data.joints[j].S).reshape(6)
        axis = motion[3:] if _MJ_TYPE[kind] == _HINGE else motion[:3]
        i = joint.idx_v
        limited = bool(np.isfinite(lower[i]) and np.isfinite(upper[i]) and lower[i] < upper[i])
        body.add_joint(
            name=model.names[j], type=_MJ_TYPE[kind], axis=axis / np.linalg.norm(axis),
            armature=float(model.armature[i]),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE if limited
            else mujoco.mjtLimited.mjLIMITED_FALSE,
            range=[float(lower[i]), float(upper[i])] if limited else [0.0, 0.0],
        )  # fmt: skip
        total = pin.Inertia.Zero()
        for link_name, link in links_of.get(j, []):
            total = total + link.placement.act(link.inertia)
            if own and link_name == own[0][0]:
                target = body
            else:
                target = body.add_body(
                    name=link_name, pos=link.placement.translation.copy(),
                    quat=quaternion_of(link.placement.rotation),
                )  # fmt: skip
            if link.inertia.mass > 0.0:
                _set_inertial(target, link.inertia.mass, link.inertia.lever, link.inertia.inertia)
        smallest = np.linalg.eigvalsh(total.inertia)[0] if total.mass > 0 else 0.0
        if total.mass < INERTIA_FLOOR or smallest < INERTIA_FLOOR:
            # Adding δ·I about the body's own centre of mass raises every principal moment of
            # the joint's rigid group by δ; a massless group also gets a tiny mass at the joint.
            if own and own[0][1].inertia.mass > 0.0:
                inertia = own[0][1].inertia
                mass, lever, rot = inertia.mass, inertia.lever, inertia.inertia
            else:
                mass, lever, rot = INERTIA_FLOOR, np.zeros(3), np.zeros((3, 3))
            _set_inertial(body, mass, lever, rot + INERTIA_FLOOR * np.eye(3))
    return spec


def _bake_locked(spec: mujoco.MjSpec, compiled: mujoco.MjModel, name: str, value: float) -> None:
    """Fix a joint of an MJCF at ``value`` [rad or m]: its body's pose gets the joint's motion
    and the joint is deleted (with the actuators that drive it)."""
    jid = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_JOINT, name)
    bid = int(compiled.jnt_bodyid[jid])
    if int(compiled.body_jntnum[bid]) != 1:
        raise MjcfMismatch(
            f"locked joint {name!r} shares its MJCF body with other joints, which cannot be "
            "locked one by one: lock it in the MJCF itself (remove the joint)"
        )
    kind = int(compiled.jnt_type[jid])
    angle = value - float(compiled.qpos0[compiled.jnt_qposadr[jid]])
    axis = compiled.jnt_axis[jid].copy()
    anchor = compiled.jnt_pos[jid].copy()
    rotation = np.eye(3)
    shift = np.zeros(3)
    if kind == _HINGE:
        quat = np.empty(4)
        mujoco.mju_axisAngle2Quat(quat, axis, angle)
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, quat)
        rotation = mat.reshape(3, 3)
        shift = anchor - rotation @ anchor
    elif kind == _SLIDE:
        shift = axis * angle
    else:
        raise MjcfMismatch(f"locked joint {name!r} is a {_TYPE_NAME[kind]} joint in the MJCF")
    body_quat = compiled.body_quat[bid].copy()
    body_mat = np.empty(9)
    mujoco.mju_quat2Mat(body_mat, body_quat)
    body = spec.body(mujoco.mj_id2name(compiled, mujoco.mjtObj.mjOBJ_BODY, bid))
    body.pos = compiled.body_pos[bid] + body_mat.reshape(3, 3) @ shift
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    body.quat = quaternion_of(body_mat.reshape(3, 3) @ rotation)
    for actuator in list(spec.actuators):
        if actuator.target == name:
            spec.delete(actuator)
    spec.delete(spec.joint(name))


def _one_sided(low: float, high: float) -> bool:
    """Whether the range [low, high] leaves zero force in one direction (it does not hold
    values of both signs), which a symmetric torque limit ±min(|low|, |high|) reads as 0."""
    return not (low < 0.0 < high)


def check_actuators(compiled: mujoco.MjModel, path: Path, controlled: set[str]) -> None:
    """Refuse an actuator that gives a controlled joint no torque in one direction, in one
    line naming the actuator, the joint and the field: a zero gear or motor gain, a
    ``forcerange`` or a motor's ``ctrlrange`` that does not hold both signs (e.g. "0 1000",
    legal in MuJoCo), or such a joint ``actuatorfrcrange``. The simulator's torque limit is
    symmetric (the smallest of |low|, |high|), so each would hold the joint at 0 N·m for the
    whole run.

    Raises:
        MjcfMismatch: such an actuator or joint range.
    """
    joint_obj, actuator_obj = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
    fix = 'give a range around 0 (e.g. ctrlrange="-1000 1000"), or remove the actuator'
    for a in range(compiled.nu):
        if int(compiled.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        joint = mujoco.mj_id2name(compiled, joint_obj, int(compiled.actuator_trnid[a, 0]))
        if joint not in controlled:
            continue
        name = mujoco.mj_id2name(compiled, actuator_obj, a) or f"#{a} (unnamed)"
        where = f"MJCF {path.name}: actuator {name!r} on joint {joint!r}"
        gear = float(compiled.actuator_gear[a, 0])
        if gear == 0.0:
            raise MjcfMismatch(
                f"{where} has gear = 0: it applies no torque at all; give it a gear "
                '(e.g. gear="1"), or remove the actuator'
            )
        if compiled.actuator_forcelimited[a]:
            low, high = (float(x) for x in compiled.actuator_forcerange[a])
            if _one_sided(low, high):
                raise MjcfMismatch(
                    f'{where} has forcerange = "{low:g} {high:g}", which leaves the joint '
                    "0 N·m in one direction (the torque limit is symmetric: ±min(|low|, "
                    f"|high|)); {fix.replace('ctrlrange', 'forcerange')}"
                )
        motor = int(compiled.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED) and int(
            compiled.actuator_biastype[a]
        ) == int(mujoco.mjtBias.mjBIAS_NONE)
        if motor and float(compiled.actuator_gainprm[a, 0]) == 0.0:
            raise MjcfMismatch(
                f'{where} has gain = 0: it applies no torque at all; give it a gain (e.g. gear="1" '
                "on a <motor>), or remove the actuator"
            )
        if motor and compiled.actuator_ctrllimited[a]:
            low, high = (float(x) for x in compiled.actuator_ctrlrange[a])
            if _one_sided(low, high):
                raise MjcfMismatch(
                    f'{where} has ctrlrange = "{low:g} {high:g}", which leaves the joint '
                    "0 N·m in one direction (the torque limit is symmetric: ±gear·min(|low|, "
                    f"|high|)); {fix}"
                )
    for j in range(compiled.njnt):
        joint = mujoco.mj_id2name(compiled, joint_obj, j)
        if joint in controlled and compiled.jnt_actfrclimited[j]:
            low, high = (float(x) for x in compiled.jnt_actfrcrange[j])
            if _one_sided(low, high):
                raise MjcfMismatch(
                    f'MJCF {path.name}: joint {joint!r} has actuatorfrcrange = "{low:g} '
                    f'{high:g}", which leaves it 0 N·m in one direction (the torque limit is '
                    'symmetric); give a range around 0, e.g. actuatorfrcrange="-100 100"'
                )


def _urdf_joint_names(robot) -> tuple[str, ...]:
    """Every joint of the robot's URDF, or of its MJCF for an MJCF robot (locked ones
    included)."""
    if robot.mjcf_path is not None:
        return robot.mjcf_joint_names
    if robot.urdf_path is None:
        return tuple(robot.joint_names)
    full = pin.buildModelFromUrdf(str(robot.urdf_path))
    return tuple(full.names[1:])


def spec_from_mjcf(
    robot, path: Path, locked_configuration: Mapping[str, float] | None = None
) -> mujoco.MjSpec:
    """The MjSpec of an MJCF file, with the joints the robot locks fixed at their value.

    Raises:
        MjcfMismatch: a controlled joint is missing or of another type, or a joint of the MJCF
            is neither controlled nor a locked joint of the URDF (one line naming them).
        ModelConfigError: the file cannot be read or compiled by MuJoCo.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelConfigError(f"MJCF file {str(path)!r} not found: give a path to a .xml file")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        compiled = spec.compile()
    except ValueError as error:
        message = " ".join(str(error).split())
        raise ModelConfigError(f"MuJoCo cannot load {path.name}: {message}") from None

    joint = mujoco.mjtObj.mjOBJ_JOINT
    names = [mujoco.mj_id2name(compiled, joint, j) for j in range(compiled.njnt)]
    urdf_names = set(_urdf_joint_names(robot))
    controlled = dict(zip(robot.joint_names, robot.model.joints[1:], strict=True))
    missing = [j for j in robot.joint_names if j not in names]
    extra = [n or f"#{j} (unnamed)" for j, n in enumerate(names)
             if n not in controlled and n not in urdf_names]  # fmt: skip
    types = []
    for j, name in enumerate(names):
        if name in controlled:
            want = _joint_kind(controlled[name])
            got = int(compiled.jnt_type[j])
            if got != _MJ_TYPE[want]:
                types.append(f"{name} is {_TYPE_NAME[got]} in the MJCF but {want} in the URDF")
    if missing or extra or types:
        parts = []
        if missing:
            parts.append(f"missing joint(s) {', '.join(missing)}")
        if extra:
            why = (
                "not joints of the robot: its MuJoCo plant holds the robot's joints only, "
                "remove the free object from the file or give another mjcf"
                if robot.mjcf_path is not None
                else "not in the URDF, so not locked"
            )
            parts.append(f"extra joint(s) {', '.join(extra)} ({why})")
        if types:
            parts.append("different type: " + "; ".join(types))
        raise MjcfMismatch(
            f"MJCF {path.name} does not match robot {robot.name!r}: {'; '.join(parts)}; the "
            f"controlled joints are {', '.join(robot.joint_names)}"
        )
    check_actuators(compiled, path, set(controlled))
    values = dict(locked_configuration or {})
    locked = [n for n in names if n not in controlled]
    for key in list(spec.keys):
        spec.delete(key)  # a keyframe holds the joints being removed
    for name in locked:
        _bake_locked(spec, compiled, name, float(values.get(name, 0.0)))
    return spec


def build_model(
    robot, mjcf: Path | None = None, locked_configuration: Mapping[str, float] | None = None
) -> BuiltModel:
    """Compile the MuJoCo model of ``robot`` (from an MJCF file if given) and map its joints."""
    spec = (
        spec_from_robot(robot)
        if mjcf is None
        else spec_from_mjcf(robot, mjcf, locked_configuration)
    )
    try:
        model = spec.compile()
    except ValueError as error:
        message = " ".join(str(error).split())
        raise ModelConfigError(
            f"MuJoCo cannot compile the model of {robot.name!r}: {message}"
        ) from None
    qpos, dof = [], []
    for name in robot.joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        qpos.append(int(model.jnt_qposadr[jid]))
        dof.append(int(model.jnt_dofadr[jid]))
    return BuiltModel(
        model=model, qpos=np.array(qpos, dtype=np.int64), dof=np.array(dof, dtype=np.int64),
        source="urdf" if mjcf is None else str(mjcf), generated=mjcf is None,
    )  # fmt: skip
