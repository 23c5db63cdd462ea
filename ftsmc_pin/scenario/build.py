"""Building the objects of a scenario: the robot or pendulum and its plant, the reference and
the disturbance. The controllers are built by the registry of controller types
(``scenario/registry``), whose names this module also exports."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError, UrdfError
from ..interfaces import ControlModel, Plant, Reference
from ..mujoco.options import plant_options
from .file import Scenario
from .registry import (  # the registry of controller types, named here too
    CONTROLLERS,
    FTSMC_KEYS,
    ControllerSpec,
    build_controller,
    register_controller,
)

__all__ = [
    "CONTROLLERS",
    "FTSMC_KEYS",
    "ControllerSpec",
    "System",
    "build_controller",
    "build_system",
    "register_controller",
]


#: The ``[simulation]`` options given as one number for every joint or one per joint.
PER_JOINT_OPTIONS = ("torque_limit", "encoder_resolution", "actuator_time_constant")


def _base_dir(sc: Scenario) -> Path | None:
    """The folder a scenario's relative paths are read from (the scenario file's)."""
    return Path(sc.path).resolve().parent if sc.path is not None else None


@dataclass
class System:
    """The objects a scenario builds: nominal model, true plant, reference, τ_d.

    Attributes:
        model: the nominal model the controllers believe.
        plant: the true system the simulator integrates.
        reference: the desired trajectory.
        disturbance: τ_d(t) (``value(t)``) or None.
        q0, v0: initial state [rad], [rad/s].
        joint_names: controlled joints.
        robot: the nominal Robot (None for the pendulum), for the viewer.
        kind: "robot" or "pendulum".
        torque_limit: the torque limit the run applies [N·m] (None: none).
        perturbation: the `Perturbation` from the model to the plant (None: the plant is
            the model, or the pendulum).
        plant_note: one line saying what the plant is (model + which perturbation, or the
            model and why), printed in the run header and recorded in the run info as
            ``meta["plant_note"]``; None for the pendulum.
    """

    model: ControlModel
    plant: Plant
    reference: Reference
    disturbance: Any
    q0: np.ndarray
    v0: np.ndarray
    joint_names: tuple[str, ...]
    robot: Any = None
    kind: str = "robot"
    torque_limit: Any = None
    perturbation: Any = None
    plant_note: str | None = None


#: What the run header and the run info say when ``perturbation = "default"`` finds none.
NO_DEFAULT_PERTURBATION = "plant = model: this robot declares no default perturbation"


def _perturbation(robot: Any, value: object) -> tuple[Any, str]:
    """The ``[system] perturbation`` of a robot scenario, and one line saying what the plant
    is: the model plus which perturbation, or the model itself, and why (a
    ``perturbation = "default"`` that finds no default is said so, never silent)."""
    from ..robot import Perturbation

    if value == "default":
        found = robot.default_perturbation
        if found is None:
            return None, (
                f"{NO_DEFAULT_PERTURBATION} (perturbation = 'default'; give [system] "
                "perturbation = { ... } for model error, or 'none' to say it)"
            )
        return found, f"plant = model + its default perturbation {found.describe()}"
    if value in ("none", None):
        return None, "plant = model (perturbation = 'none': no model error)"
    if isinstance(value, Mapping):
        found = Perturbation.from_dict(dict(value))
        return found, f"plant = model + perturbation {found.describe()}"
    raise ScenarioError(
        f"[system] perturbation must be 'default', 'none' or a table, got {value!r}"
    )


def _own_mjcf(robot: Any, engine: Any, perturbation: Any, note: str) -> tuple[Any, Any, str]:
    """An MJCF robot's MuJoCo plant is its own file unless ``mjcf`` names another. MuJoCo
    then applies the file's damping and frictionloss itself, so the perturbation that holds
    them for the Pinocchio plant (``mjcf_friction``) is not added a second time."""
    from dataclasses import replace

    from ..robot.mjcf import FRICTION_PERTURBATION

    if robot.mjcf_path is None or engine.mjcf is not None:
        return engine, perturbation, note
    engine = replace(engine, mjcf=robot.mjcf_path)
    note = f"{note}; MuJoCo plant: the robot's own MJCF {robot.mjcf_path.name}"
    if perturbation is not None and perturbation.name == FRICTION_PERTURBATION:
        perturbation = replace(perturbation, viscous_friction=0.0, coulomb_friction=0.0)
        note += " (its damping and frictionloss are MuJoCo's own, not added again)"
    return engine, perturbation, note


def build_system(sc: Scenario) -> System:
    """Build the nominal model, the plant, the reference and τ_d of a scenario."""
    from ..errors import StateError
    from ..reference import reference_from_dict, signal_from_dict

    system = dict(sc.system)
    kind = system.get("kind", "robot")
    if kind == "pendulum":
        from ..pendulum import Pendulum

        unknown = set(system) - {"kind"}
        if unknown:
            raise ScenarioError(
                f"[system] keys {sorted(unknown)} do not apply to the pendulum (only 'kind')"
            )
        pend = Pendulum()
        model = plant = pend
        perturbation, plant_note = None, None
        robot = None
        joint_names = ("x1",)
        limits = None
        effort = None
    else:
        from ..robot import load_robot

        source = system["source"]
        if not isinstance(source, str) or not source.strip():
            raise ScenarioError(
                f"[system] source must be a robots/ folder, a URDF path or an "
                f"example-robot-data name (a non-empty string), got {source!r}"
            )
        package_dirs = system.get("package_dirs")
        if package_dirs is not None and (
            not isinstance(package_dirs, list)
            or not all(isinstance(p, str) and p.strip() for p in package_dirs)
        ):
            raise ScenarioError(
                "[system] package_dirs must be a list of folders (non-empty strings), got "
                f"{package_dirs!r}"
            )
        if sc.path is not None:  # relative paths of a scenario file: from the scenario's folder
            base = Path(sc.path).resolve().parent
            looks_like_path = "/" in source or source.startswith(".") or bool(Path(source).suffix)
            if looks_like_path and not Path(source).expanduser().is_absolute():
                source = str(base / source)
            if isinstance(package_dirs, list):
                package_dirs = [
                    str(base / p) if isinstance(p, str) and not Path(p).is_absolute() else p
                    for p in package_dirs
                ]
        repair = system.get("repair_inertia", False)
        if not isinstance(repair, bool):
            raise ScenarioError(
                f"[system] repair_inertia must be true or false, got {repair!r} (true: make a "
                "non-physical URDF link inertia physical instead of refusing the robot)"
            )
        robot = load_robot(
            source,
            joints=system.get("joints"),
            lock=system.get("lock"),
            locked_configuration=system.get("locked_configuration"),
            package_dirs=package_dirs,
            repair_inertia=repair,
        )
        massless = robot.massless_joints()
        if massless:
            every = len(massless) == robot.nv
            raise UrdfError(
                f"robot {robot.name!r}: "
                + ("every joint moves" if every else f"joint(s) {', '.join(massless)} move")
                + " no mass (M(q) is singular: the links after them have no <inertial> mass); "
                + ("give the links their <inertial> mass and inertia" if every else
                   "lock them ([system] lock = [...]) or give those links their <inertial>")
            )  # fmt: skip
        perturbation, plant_note = _perturbation(robot, system.get("perturbation", "default"))
        engine = plant_options(system.get("plant"), base_dir=_base_dir(sc))
        if engine is not None:
            engine, perturbation, plant_note = _own_mjcf(robot, engine, perturbation, plant_note)
        if engine is None:
            plant = robot.perturbed(perturbation)
        else:  # the same perturbation, on MuJoCo's fields (ftsmc_pin.mujoco)
            from ..mujoco.plant import check_timestep, mujoco_plant

            check_timestep(engine, sc.options.dt)
            plant = mujoco_plant(
                robot, perturbation, engine,
                locked_configuration=system.get("locked_configuration"),
            )  # fmt: skip
        model = robot
        joint_names = tuple(robot.joint_names)
        limits = robot.position_limits
        effort = robot.effort_limit
    nv = model.nv
    base_dir = Path(sc.path).resolve().parent if sc.path is not None else None
    reference = reference_from_dict(
        dict(sc.reference),
        nv=nv,
        robot_limits=limits,
        base_dir=base_dir,
        robot=robot,
        duration=sc.options.duration,
        dt=sc.options.dt,
    )
    disturbance = signal_from_dict(dict(sc.disturbance), nv=nv)
    if sc.q0 is None:
        offset = np.asarray(sc.q0_offset, dtype=float)
        if offset.size not in (1, nv):
            raise StateError(f"[initial] offset needs 1 or {nv} entries, got {offset.size}")
        q0 = reference.sample(0.0).q + offset
    else:
        q0 = np.asarray(sc.q0, dtype=float)
    v0 = np.zeros(nv) if sc.v0 is None else np.asarray(sc.v0, dtype=float)
    for label, vec in (("[initial] q", q0), ("[initial] v", v0)):
        if vec.shape != (nv,):
            raise StateError(
                f"{label} has {vec.size} entries but the system has {nv} controlled joints "
                f"({', '.join(joint_names)})"
            )
    torque_limit = sc.options.torque_limit
    for key in PER_JOINT_OPTIONS:
        value = getattr(sc.options, key)
        entries = np.atleast_1d(np.asarray(value if value is not None else 0.0, dtype=float))
        if entries.size not in (1, nv):
            raise ScenarioError(
                f"[simulation] {key} has {entries.size} entries but the system has {nv} "
                f"controlled joints ({', '.join(joint_names)}): give one number for every joint "
                f"or exactly {nv}"
            )
    if sc.torque_limit_from_urdf:
        if effort is None or not np.any(np.isfinite(effort)):
            raise ScenarioError("torque_limit = 'urdf' but the URDF gives no effort limit")
        missing = [j for j, e in zip(joint_names, effort, strict=True) if not np.isfinite(e)]
        if missing:
            raise ScenarioError(
                f"torque_limit = 'urdf' but the URDF gives joint(s) {', '.join(missing)} no "
                "effort limit: add <limit effort=...> to them, or give [simulation] "
                "torque_limit = [...] with one limit per joint"
            )
        zero = [j for j, e in zip(joint_names, effort, strict=True) if not e > 0]
        if zero:
            raise ScenarioError(
                f"torque_limit = 'urdf' but the URDF gives joint(s) {', '.join(zero)} an effort "
                "limit of 0 N·m (no torque at all): set a positive effort in the URDF, or give "
                "[simulation] torque_limit = [...] with one limit per joint"
            )
        torque_limit = tuple(float(e) for e in effort)
    return System(
        model=model,
        plant=plant,
        reference=reference,
        disturbance=disturbance,
        q0=q0,
        v0=v0,
        joint_names=joint_names,
        robot=robot,
        kind=kind,
        torque_limit=torque_limit,
        perturbation=perturbation,
        plant_note=plant_note,
    )
