r"""Robot dynamics: a URDF turned into the nominal model M0, C0, G0 and a perturbed true plant.

The paper writes a robot as Eq. (48),

    M(q) q̈ + Z(q, q̇) q̇ + G(q) = τ + τ_d,

and, with x = (q, q̇), as the control-affine system of Eq. (2) with (after Eq. 49)

    g(x) = M0⁻¹(q) (−C0(q, q̇) q̇ − G0(q)),    h(x) = M0⁻¹(q),
    D_a  = M0⁻¹ (τ_d − ΔM q̈ − ΔC q̇ − ΔG)   (plus friction, here),

where M = M0 + ΔM etc. split the true dynamics into a nominal part the controller knows and an
unknown part. `Robot` is the nominal model (a `ControlModel`)
and `PerturbedRobot` the true plant (a `Plant`), built from
the nominal by a `Perturbation` (scaled masses and inertias, moved centres of mass, a
payload, scaled armature, joint friction, random inertial errors).

Coordinates. Every vector in this module has length ``nv``: one coordinate per 1-DoF joint, an
angle [rad] for revolute and continuous joints (continuous ones as an unwrapped angle) and a
position [m] for prismatic ones. Pinocchio stores a continuous joint as (cos θ, sin θ), so its
configuration has ``nq ≥ nv`` entries; `Robot.configuration` and
`Robot.joint_coordinates` convert, and `Robot.integrate` is ``q + v·dt``, which is
what ``pin.integrate`` does in these coordinates.

Modules: ``loading`` (robot sources, URDF checks, locked joints), ``mjcf`` (an MJCF file as a
robot: MuJoCo's compilation, cross-checked at load), ``config`` (``model.toml``),
``perturbation``, ``rigid_body`` (the model in nv coordinates), ``inertia`` (link inertias and
their checks), ``models`` (`Robot`, `PerturbedRobot`).

Armature. Pinocchio never reads rotor inertia from a URDF; ``model.toml`` beside the URDF can
set ``model.armature`` (the J̄1, J̄2 of Eq. 49 are armature, see PAPER-NOTES) and the gravity.
"""

from __future__ import annotations

from ..errors import FrameNotFound, ModelConfigError, UnsupportedJoint, UnsupportedRobot
from .inertia import TRIANGLE_TOLERANCE
from .loading import (
    DEFAULT_LOCKED_JOINTS,
    ROBOTS_ENV_VAR,
    default_robots_dirs,
    load_robot,
)
from .mjcf import MjcfRobot
from .models import PerturbedRobot, Robot
from .perturbation import Perturbation

__all__ = [
    "DEFAULT_LOCKED_JOINTS",
    "FrameNotFound",
    "MjcfRobot",
    "ModelConfigError",
    "Perturbation",
    "PerturbedRobot",
    "ROBOTS_ENV_VAR",
    "Robot",
    "TRIANGLE_TOLERANCE",
    "UnsupportedJoint",
    "UnsupportedRobot",
    "default_robots_dirs",
    "load_robot",
]
