"""Building the objects of a scenario: the robot or pendulum and its plant, the reference, the
disturbance, and the controllers (with the registry of controller types)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.base import Controller
from ..errors import FtsmcError, InvalidParameter, ScenarioError, UrdfError
from ..interfaces import ControlModel, Plant, Reference
from ..mujoco.options import plant_options
from .file import ControllerSpec, Scenario, _check_keys

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass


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
        robot = None
        joint_names = ("x1",)
        limits = None
        effort = None
    else:
        from ..robot import Perturbation, load_robot

        source = system["source"]
        if not isinstance(source, str):
            raise ScenarioError(
                f"[system] source must be a string (robots/ folder, URDF path or "
                f"example-robot-data name), got {source!r}"
            )
        package_dirs = system.get("package_dirs")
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
        pert = system.get("perturbation", "default")
        if pert == "default":
            perturbation = robot.default_perturbation
        elif pert in ("none", None):
            perturbation = None
        elif isinstance(pert, Mapping):
            perturbation = Perturbation.from_dict(dict(pert))
        else:
            raise ScenarioError(
                f"[system] perturbation must be 'default', 'none' or a table, got {pert!r}"
            )
        engine = plant_options(system.get("plant"), base_dir=_base_dir(sc))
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
    if torque_limit is not None:
        entries = np.atleast_1d(np.asarray(torque_limit, dtype=float))
        if entries.size not in (1, nv):
            raise ScenarioError(
                f"[simulation] torque_limit has {entries.size} entries but the system has {nv} "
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
    )


#: The keys of a ``[[controllers]]`` table of type ``ftsmc`` (besides ``type`` and ``name``),
#: with what each one takes; ``observer`` and ``sliding`` take the fields of
#: :class:`~ftsmc_pin.params.ObserverParams` and :class:`~ftsmc_pin.params.SlidingParams`.
FTSMC_KEYS: dict[str, str] = {
    "preset": 'the gains to start from: "example1", "example2" (default), "example2_printed"',
    "observer": "a table of ObserverParams fields overriding the preset",
    "sliding": "a table of SlidingParams fields overriding the preset",
    "acceleration": '"finite_difference" (default) or "measured" (needs accelerometer = true)',
    "t_obs": "when α6 switches (Eq. 19) [s]; default T_Obs of Eq. 13",
    "theta1_hat0": "the observer's initial Θ̂1 [rad/s] (per joint or one); default 0",
    "discretization": '"explicit" (the paper\'s, default) or "implicit" (backward Euler)',
}


def _ftsmc(spec: ControllerSpec, nv: int, dt: float) -> Controller:
    from .. import params as P
    from ..controllers.ftsmc import FTSMC

    opts = dict(spec.options)
    _check_keys(opts, set(FTSMC_KEYS), f"controllers.{spec.name}")
    preset = opts.get("preset", "example2")
    if preset not in P.PRESETS:  # the one table FTSMC.from_preset also reads
        raise ScenarioError(f"unknown FTSMC preset {preset!r}; valid: {', '.join(P.PRESETS)}")
    obs, sld = P.preset(preset)
    for key in ("observer", "sliding"):
        if key in opts and not isinstance(opts[key], Mapping):
            raise ScenarioError(
                f"controllers.{spec.name}.{key} must be a table of gains "
                f"([controllers.{key}] under the [[controllers]] entry), got {opts[key]!r}"
            )
    if "observer" in opts:
        obs = obs.with_overrides(**dict(opts["observer"]))
    if "sliding" in opts:
        sld = sld.with_overrides(**dict(opts["sliding"]))
    return FTSMC(
        nv,
        dt,
        observer=obs,
        sliding=sld,
        acceleration=opts.get("acceleration", "finite_difference"),
        t_obs=opts.get("t_obs"),
        theta1_hat0=opts.get("theta1_hat0"),
        discretization=opts.get("discretization", "explicit"),
        name=spec.name,
    )


def _simple(
    module: str, cls: str, params_cls: str
) -> Callable[[ControllerSpec, int, float], Controller]:
    def build(spec: ControllerSpec, nv: int, dt: float) -> Controller:
        import importlib

        mod = importlib.import_module(f"..controllers.{module}", __package__)
        params = getattr(mod, params_cls).from_dict(dict(spec.options))
        return getattr(mod, cls)(nv, dt, params, name=spec.name)

    #: where the keys of this type's table are (the parameter dataclass's fields)
    build.params_class = f"ftsmc_pin.controllers.{module}.{params_cls}"  # type: ignore[attr-defined]
    return build


#: Controller types a scenario may name, with their builders.
CONTROLLERS: dict[str, Callable[[ControllerSpec, int, float], Controller]] = {
    "ftsmc": _ftsmc,
    "boukattaya": _simple("boukattaya", "Boukattaya", "BoukattayaParams"),
    "computed_torque": _simple("computed_torque", "ComputedTorquePD", "ComputedTorqueParams"),
    "li_cai": _simple("li_cai", "LiCai", "LiCaiParams"),
    "yang_yang": _simple("yang_yang", "YangYang", "YangYangParams"),
    "ve_standin": _simple("variable_exponent", "VariableExponentStandIn", "VariableExponentParams"),
}


def register_controller(
    type_name: str, builder: Callable[[ControllerSpec, int, float], Controller]
) -> None:
    """Let scenario files name a controller type of your own (``type = "type_name"``).

    Args:
        type_name: the name used in ``[[controllers]] type = ...``.
        builder: ``builder(spec, nv, dt)`` returns the controller; ``spec.options`` holds the
            entry's other keys.
    """
    if not isinstance(type_name, str) or not type_name.isidentifier():
        raise InvalidParameter("type_name", type_name, "must be an identifier such as 'my_smc'")
    if type_name in CONTROLLERS and CONTROLLERS[type_name] is not builder:
        raise InvalidParameter(
            "type_name", type_name, "is already a controller type; choose another name"
        )
    CONTROLLERS[type_name] = builder


def build_controller(spec: ControllerSpec, nv: int, dt: float) -> Controller:
    """Instantiate one controller of a scenario (parameters validated here); the builder
    passes the entry's name to the controller's constructor."""
    try:
        ctrl = CONTROLLERS[spec.type](spec, nv, dt)
    except FtsmcError as exc:
        raise ScenarioError(f"controller {spec.name!r}: {exc}") from exc
    if getattr(ctrl, "name", None) != spec.name:
        raise ScenarioError(
            f"controller {spec.name!r}: the builder of type {spec.type!r} returned a "
            f"controller named {getattr(ctrl, 'name', None)!r}; pass name=spec.name to its "
            f"constructor"
        )
    return ctrl
