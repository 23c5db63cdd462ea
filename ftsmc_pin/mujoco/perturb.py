"""A `Perturbation` applied to MuJoCo's own fields: ``body_mass``,
``body_ipos``, ``body_inertia`` and ``body_iquat`` (mass and inertia scales, moved centres of
mass, random inertial error, the payload), ``dof_armature`` (armature scale), ``dof_damping``
(viscous friction) and ``dof_frictionloss`` (Coulomb friction, when MuJoCo's own model is
chosen). The rules are those of `PerturbedRobot`, in the same order,
with the same random draws; bodies are found by the URDF's link names."""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import PerturbationError
from ..robot.inertia import _per_joint, perturbed_link_inertias
from ..robot.perturbation import Perturbation
from .model import BuiltModel, _principal


def _body(model: mujoco.MjModel, name: str, what: str) -> int:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid < 0:
        kind = mujoco.mjtObj.mjOBJ_BODY
        bodies = [mujoco.mj_id2name(model, kind, b) for b in range(1, model.nbody)]
        raise PerturbationError(
            f"{what}: link {name!r} is not a body of the MuJoCo model, so the perturbation "
            f"cannot be applied to it; its bodies: {', '.join(b or '?' for b in bodies)}"
        )
    return bid


def _rotational(model: mujoco.MjModel, bid: int) -> np.ndarray:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, model.body_iquat[bid])
    rot = mat.reshape(3, 3)
    return rot @ np.diag(model.body_inertia[bid]) @ rot.T


def _write(model: mujoco.MjModel, bid: int, mass: float, lever, rotational) -> None:
    moments, quat = _principal(np.asarray(rotational, dtype=float))
    model.body_mass[bid] = mass
    model.body_ipos[bid] = lever
    model.body_inertia[bid] = moments
    model.body_iquat[bid] = quat


def _point_frame(built: BuiltModel, robot, frame: str, offset) -> tuple[int, np.ndarray]:
    """The body that carries a point of ``frame`` at ``offset`` [m], and the point in it."""
    model = built.model
    offset = np.asarray(offset, dtype=float)
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, frame)
    if bid >= 0:
        return bid, offset
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, frame)
    if sid >= 0:
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, model.site_quat[sid])
        return int(model.site_bodyid[sid]), model.site_pos[sid] + mat.reshape(3, 3) @ offset
    pm = robot.model
    if built.generated and pm.existFrame(frame):
        pf = pm.frames[pm.getFrameId(frame)]
        joint = pm.names[pf.parentJoint]
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        return int(model.jnt_bodyid[jid]), pf.placement.act(offset)
    raise PerturbationError(
        f"payload_frame {frame!r} is neither a body nor a site of the MuJoCo model: name one "
        "of its bodies or sites"
    )


def _add_point_mass(model: mujoco.MjModel, bid: int, mass: float, point: np.ndarray) -> None:
    """Body ``bid`` plus a point mass at ``point`` (body frame): the composite inertia."""
    m0, c0 = float(model.body_mass[bid]), model.body_ipos[bid].copy()
    total = m0 + mass
    com = (m0 * c0 + mass * point) / total

    def steiner(m: float, d: np.ndarray) -> np.ndarray:
        return m * (float(d @ d) * np.eye(3) - np.outer(d, d))

    rot = _rotational(model, bid) + steiner(m0, c0 - com) + steiner(mass, point - com)
    _write(model, bid, total, com, rot)


def perturb(built: BuiltModel, robot, perturbation: Perturbation, coulomb_model: str) -> np.ndarray:
    """Apply ``perturbation`` to ``built.model`` in place; returns the Coulomb coefficients
    [N·m] left to the toolkit's tanh law (zeros when MuJoCo's frictionloss takes them).

    Raises:
        PerturbationError: a link, frame or value the MuJoCo model cannot take (named).
    """
    model = built.model
    links = robot._links
    names = robot.joint_names
    inertial = (
        perturbation.mass_scale != 1.0
        or perturbation.inertia_scale != 1.0
        or bool(perturbation.com_offset)
        or perturbation.random_percent > 0.0
    )
    if inertial:
        what = "mass_scale, inertia_scale, com_offset or random_percent"
        bodies = {
            link: _body(model, link, what)
            for link, entry in links.items()
            if entry.inertia.mass > 0.0
        }
        current = {
            link: (float(model.body_mass[b]), model.body_ipos[b].copy(), _rotational(model, b))
            for link, b in bodies.items()
        }
        # A model built from the URDF starts from the link's own inertia, as the Pinocchio
        # plant does (the principal axes of two equal moments are not unique, and the random
        # error scales them one by one); its body holds that inertia plus INERTIA_FLOOR, kept.
        start = None if built.generated else current
        for link, (mass, lever, rot) in perturbed_link_inertias(perturbation, links, start).items():
            extra = np.zeros((3, 3))
            if built.generated:
                extra = current[link][2] - np.asarray(links[link].inertia.inertia, dtype=float)
            _write(model, bodies[link], mass, lever, rot + extra)
    if perturbation.payload_mass > 0.0:
        frame = perturbation.payload_frame or robot.end_effector_frame
        bid, point = _point_frame(built, robot, frame, perturbation.payload_offset)
        if bid == 0:
            raise PerturbationError(
                f"payload_frame {frame!r} is on the fixed base: a payload there changes nothing"
            )
        _add_point_mass(model, bid, perturbation.payload_mass, point)
    dof = built.dof
    model.dof_armature[dof] *= _per_joint("armature_scale", perturbation.armature_scale, names)
    model.dof_damping[dof] += _per_joint("viscous_friction", perturbation.viscous_friction, names)
    coulomb = _per_joint("coulomb_friction", perturbation.coulomb_friction, names)
    if coulomb_model == "frictionloss":
        model.dof_frictionloss[dof] += coulomb
        coulomb = np.zeros_like(coulomb)
    return coulomb
