"""Scenario files (TOML): everything a run needs, validated before anything is simulated.

A scenario names the system (a robot and its perturbed plant, or the analytic pendulum), the
external torque τ_d(t), the reference, the initial state, the controllers with their parameters
and the timing. Unknown keys are errors, never silently ignored. See
``examples/scenarios/paper_example2.toml`` for a commented example.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ._data import shipped_scenarios_dir
from .controllers.base import Controller
from .errors import FtsmcError, InvalidParameter, MemoryBudgetError, ScenarioError
from .interfaces import ControlModel, Plant, Reference
from .outputs import format_bytes, memory_budget, safe_name, sanitized
from .simulate import ProgressCallback, SimulationOptions, log_bytes, simulate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped scenarios: package data (the repository's examples/scenarios/, also
#: in an installed wheel).
SCENARIO_DIR = shipped_scenarios_dir()

_TOP_KEYS = {
    "name",
    "description",
    "duration",
    "dt",
    "substeps",
    "system",
    "disturbance",
    "reference",
    "initial",
    "controllers",
    "simulation",
    "metrics",
    "initial_conditions",
}
_SYSTEM_KEYS = {
    "kind",
    "source",
    "joints",
    "lock",
    "locked_configuration",
    "package_dirs",
    "perturbation",
}
_INITIAL_KEYS = {"q", "v", "offset"}
_SIM_KEYS = {
    "torque_limit",
    "noise_q",
    "noise_v",
    "seed",
    "accelerometer",
    "blowup",
    "input_gain_floor",
    "log_every",
}
_METRIC_KEYS = {"band", "observer_band"}


def _check_keys(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    if not isinstance(table, Mapping):
        raise ScenarioError(f"[{where}] must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(
            f"unknown key(s) {', '.join(map(repr, unknown))} in [{where}]; valid keys are: "
            f"{', '.join(sorted(allowed))}"
        )


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a scenario: its type, an optional display name and its options."""

    type: str
    name: str
    options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        name: scenario name (file stem by default).
        description: one paragraph saying what it reproduces.
        system: the [system] table (kind = "robot" or "pendulum").
        disturbance: the [disturbance] table (τ_d(t)).
        reference: the [reference] table.
        q0: initial joint positions [rad] (None: y_des(0) + q0_offset).
        v0: initial joint velocities [rad/s] (None: zero).
        controllers: the controllers to run, in order.
        options: timing, noise and saturation.
        band: settling band of the metrics [rad].
        observer_band: relative settling band of the disturbance estimate (see metrics).
        path: the file it was read from (None if built in code).
        q0_offset: start y_des(0) + this offset when ``q0`` is None [rad].
        torque_limit_from_urdf: limit torques to the URDF's effort limits.
        initial_conditions: extra (label, q0, v0) cases run for the first controller
            (the paper's IV1-IV3 of Figures 7-8).
        log_every: record every this many control periods (``[simulation] log_every``).
        defaults: for :func:`robot_scenario`, what it chose and why
            (:class:`~ftsmc_pin.defaults.RobotDefaults`); None otherwise.
    """

    name: str
    description: str
    system: Mapping[str, Any]
    disturbance: Mapping[str, Any]
    reference: Mapping[str, Any]
    q0: tuple[float, ...] | None
    v0: tuple[float, ...] | None
    controllers: tuple[ControllerSpec, ...]
    options: SimulationOptions
    band: float = 1e-3
    observer_band: float = 5e-2
    path: Path | None = None
    q0_offset: tuple[float, ...] = (0.0,)
    torque_limit_from_urdf: bool = False
    initial_conditions: tuple[tuple[str, tuple[float, ...], tuple[float, ...]], ...] = ()
    log_every: int = 1
    defaults: Any = None

    @property
    def controller_names(self) -> tuple[str, ...]:
        """Names of the scenario's controllers, in order."""
        return tuple(c.name for c in self.controllers)

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario with another duration [s]."""
        opts = SimulationOptions(**{**_options_dict(self.options), "duration": duration})
        return _replace(self, options=opts)


def _replace(sc: Scenario, **changes: Any) -> Scenario:
    return replace(sc, **changes)


def _options_dict(opts: SimulationOptions) -> dict[str, Any]:
    return {f.name: getattr(opts, f.name) for f in fields(opts)}


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file from a path or the name of a shipped scenario."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    shipped = SCENARIO_DIR / f"{p.stem if p.suffix == '.toml' else name_or_path}.toml"
    if shipped.is_file():
        return shipped
    available = sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
    raise ScenarioError(
        f"scenario {str(name_or_path)!r} not found: give a path to a .toml file or one of the "
        f"shipped scenarios: {', '.join(available)}"
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario file (a path or a shipped scenario's name)."""
    path = resolve_scenario_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path}: not a text file in UTF-8 (byte {exc.start}: {exc.reason}); a scenario is "
            "a TOML text file, save it as UTF-8"
        ) from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if "\x00" in text:
        raise ScenarioError(f"{path}: holds NUL bytes, not a TOML text file; give a .toml file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    try:
        sc = parse_scenario(data, default_name=path.stem)
    except FtsmcError as exc:  # keep the kind of a scenario error (e.g. UnsafeName)
        same = isinstance(exc, ScenarioError) and type(exc).__init__ is ScenarioError.__init__
        kind = type(exc) if same else ScenarioError
        raise kind(f"{path.name}: {exc}") from exc
    return _replace(sc, path=path)


def _floats(x: Any, where: str) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{where} must be a number or a list of numbers, got {x!r}") from exc
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{where} must be a flat list of finite numbers, got {x!r}")
    return tuple(float(v) for v in arr)


def _real(table: Mapping[str, Any], key: str, default: float | None, where: str) -> float:
    """A number of a scenario table (TOML int or float, not a bool or a string)."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"[{where}] {key} must be a number, got {value!r}")
    return float(value)


def _int(table: Mapping[str, Any], key: str, default: int, where: str) -> int:
    """An integer of a scenario table."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"[{where}] {key} must be an integer, got {value!r}")
    return value


def _bool(table: Mapping[str, Any], key: str, default: bool, where: str) -> bool:
    """A boolean of a scenario table (TOML true/false, not a string)."""
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"[{where}] {key} must be true or false, got {value!r}")
    return value


def _table(data: Mapping[str, Any], key: str, default: Mapping[str, Any] | None = None) -> dict:
    """The table ``[key]`` of a scenario (a copy), or a ScenarioError saying it is not one."""
    value = data.get(key, default if default is not None else {})
    if not isinstance(value, Mapping):
        raise ScenarioError(
            f"{key} must be a table ([{key}] followed by key = value lines), got "
            f"{type(value).__name__} {value!r}"
        )
    return dict(value)


def check_log_every(value: object, where: str = "[simulation] log_every") -> int:
    """``value`` as the number of control periods between two recorded samples (an int >= 1).

    Raises:
        ScenarioError: not an integer >= 1.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ScenarioError(
            f"{where} must be an integer >= 1 (1 records every control period, k every k-th), "
            f"got {value!r}"
        )
    return int(value)


def check_timing(options: SimulationOptions, where: str = "duration") -> None:
    """The duration must be a whole number of control periods (else the run would silently
    end at another time).

    Raises:
        ScenarioError: ``duration / dt`` is not an integer.
    """
    n = options.n_steps
    if abs(n * options.dt - options.duration) > 1e-9 * max(options.duration, options.dt):
        lower, upper = math.floor(options.duration / options.dt), n
        upper = upper if upper != lower else lower + 1
        raise ScenarioError(
            f"{where} = {options.duration:g} s is not a whole number of control periods "
            f"(dt = {options.dt:g} s): the run would end at another time; give duration = "
            f"{max(lower, 1) * options.dt:g} or {upper * options.dt:g} s"
        )


def parse_scenario(data: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML)."""
    _check_keys(data, _TOP_KEYS, "top level")
    for key in ("system", "reference", "controllers", "duration"):
        if key not in data:
            raise ScenarioError(f"missing required key {key!r} at the top level")
    for key in ("system", "reference", "disturbance", "initial", "simulation", "metrics"):
        _table(data, key)
    system = _table(data, "system")
    _check_keys(system, _SYSTEM_KEYS, "system")
    kind = system.get("kind", "robot")
    if kind not in ("robot", "pendulum"):
        raise ScenarioError(f"[system] kind must be 'robot' or 'pendulum', got {kind!r}")
    if kind == "robot" and "source" not in system:
        raise ScenarioError("[system] needs a 'source' (robots/ folder, URDF path or name)")
    initial = _table(data, "initial")
    _check_keys(initial, _INITIAL_KEYS, "initial")
    sim = _table(data, "simulation")
    _check_keys(sim, _SIM_KEYS, "simulation")
    metrics = _table(data, "metrics")
    _check_keys(metrics, _METRIC_KEYS, "metrics")
    ctrl_tables = data["controllers"]
    if not isinstance(ctrl_tables, list) or not ctrl_tables:
        raise ScenarioError("'controllers' must be a non-empty array of tables [[controllers]]")
    specs = []
    for i, table in enumerate(ctrl_tables):
        if not isinstance(table, Mapping) or "type" not in table:
            raise ScenarioError(
                f"[[controllers]] #{i + 1} needs a 'type' ({', '.join(CONTROLLERS)})"
            )
        ctype = table["type"]
        if ctype not in CONTROLLERS:
            raise ScenarioError(
                f"unknown controller type {ctype!r}; valid types: {', '.join(CONTROLLERS)}"
            )
        opts = {k: v for k, v in table.items() if k not in ("type", "name")}
        name = safe_name(table.get("name", ctype), f"[[controllers]] #{i + 1} name")
        specs.append(ControllerSpec(type=ctype, name=name, options=opts))
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ScenarioError(f"controller names must be unique, got {names}; set 'name = ...'")
    torque_limit = sim.get("torque_limit")
    urdf_limit = torque_limit == "urdf"
    if isinstance(torque_limit, str):
        if not urdf_limit:
            raise ScenarioError(
                "[simulation] torque_limit must be a number, a list or 'urdf', got "
                f"{torque_limit!r}"
            )
        torque_limit = None
    elif torque_limit is not None:
        torque_limit = _floats(torque_limit, "[simulation] torque_limit")
        torque_limit = torque_limit[0] if len(torque_limit) == 1 else torque_limit
    seed = _int(sim, "seed", 0, "simulation")
    if seed < 0:
        raise ScenarioError(
            f"[simulation] seed = {seed} must be an integer >= 0 (the noise generator's seed)"
        )
    gain_floor = (
        None
        if sim.get("input_gain_floor") is None
        else _real(sim, "input_gain_floor", None, "simulation")
    )
    if gain_floor is not None and not (gain_floor > 0 and math.isfinite(gain_floor)):
        raise ScenarioError(
            f"[simulation] input_gain_floor = {gain_floor:g} must be a finite number > 0 (b of "
            "Assumption 1, a lower bound on |h(x)|); leave it out not to monitor Assumption 1"
        )
    log_every = check_log_every(sim.get("log_every", 1))
    try:
        options = SimulationOptions(
            duration=_real(data, "duration", None, "top level"),
            dt=_real(data, "dt", 1e-3, "top level"),
            substeps=(
                "auto"
                if data.get("substeps", "auto") == "auto"
                else _int(data, "substeps", 1, "top level")
            ),
            torque_limit=torque_limit,
            noise_q=_real(sim, "noise_q", 0.0, "simulation"),
            noise_v=_real(sim, "noise_v", 0.0, "simulation"),
            seed=seed,
            accelerometer=_bool(sim, "accelerometer", False, "simulation"),
            blowup=_real(sim, "blowup", 1e6, "simulation"),
            input_gain_floor=gain_floor,
        )
    except InvalidParameter as exc:
        raise ScenarioError(str(exc)) from exc
    check_timing(options)
    band = _real(metrics, "band", 1e-3, "metrics")
    observer_band = _real(metrics, "observer_band", 5e-2, "metrics")
    for key, value in (("band", band), ("observer_band", observer_band)):
        if not (value > 0 and math.isfinite(value)):
            raise ScenarioError(f"[metrics] {key} = {value:g} must be a finite number > 0")
    sc = Scenario(
        name=safe_name(data.get("name", default_name), "scenario name"),
        description=str(data.get("description", "")),
        system=system,
        disturbance=_table(data, "disturbance", {"type": "zero"}),
        reference=_table(data, "reference"),
        q0=_floats(initial["q"], "[initial] q") if "q" in initial else None,
        v0=_floats(initial["v"], "[initial] v") if "v" in initial else None,
        controllers=tuple(specs),
        options=options,
        band=band,
        observer_band=observer_band,
        q0_offset=_floats(initial.get("offset", 0.0), "[initial] offset"),
        torque_limit_from_urdf=urdf_limit,
        log_every=log_every,
    )
    if sc.q0 is not None and "offset" in initial:
        raise ScenarioError("[initial] takes either 'q' or 'offset' (from y_des(0)), not both")
    cases = []
    tables = data.get("initial_conditions", [])
    if not isinstance(tables, list):
        raise ScenarioError(
            "'initial_conditions' must be an array of tables [[initial_conditions]]"
        )
    for i, table in enumerate(tables):
        _check_keys(table, {"label", "q", "v"}, f"initial_conditions #{i + 1}")
        if "q" not in table or "v" not in table:
            raise ScenarioError(f"[[initial_conditions]] #{i + 1} needs both 'q' and 'v'")
        label = safe_name(
            table.get("label", f"case{i + 1}"), f"[[initial_conditions]] #{i + 1} label"
        )
        cases.append((label, _floats(table["q"], f"{label} q"), _floats(table["v"], f"{label} v")))
    return replace(sc, initial_conditions=tuple(cases))


# --------------------------------------------------------------------------------------------
# Building the objects of a scenario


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
    from .errors import StateError
    from .reference import reference_from_dict, signal_from_dict

    system = dict(sc.system)
    kind = system.get("kind", "robot")
    if kind == "pendulum":
        from .pendulum import Pendulum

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
        from .robot import Perturbation, load_robot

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
        robot = load_robot(
            source,
            joints=system.get("joints"),
            lock=system.get("lock"),
            locked_configuration=system.get("locked_configuration"),
            package_dirs=package_dirs,
        )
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
        plant = robot.perturbed(perturbation) if perturbation is not None else robot.perturbed()
        model = robot
        joint_names = tuple(robot.joint_names)
        limits = robot.position_limits
        effort = robot.effort_limit
    nv = model.nv
    base_dir = Path(sc.path).resolve().parent if sc.path is not None else None
    reference = reference_from_dict(
        dict(sc.reference), nv=nv, robot_limits=limits, base_dir=base_dir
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


def _ftsmc(spec: ControllerSpec, nv: int, dt: float) -> Controller:
    from . import params as P
    from .controllers.ftsmc import FTSMC

    opts = dict(spec.options)
    _check_keys(
        opts,
        {
            "preset",
            "observer",
            "sliding",
            "acceleration",
            "t_obs",
            "theta1_hat0",
            "discretization",
        },
        f"controllers.{spec.name}",
    )
    preset = opts.get("preset", "example2")
    presets: dict[str, Callable[[], tuple[Any, Any]]] = {
        "example1": P.example1,
        "example2": P.example2,
        "example2_printed": lambda: P.example2(printed_omega=True),
    }
    if preset not in presets:
        raise ScenarioError(f"unknown FTSMC preset {preset!r}; valid: {', '.join(presets)}")
    obs, sld = presets[preset]()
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

        mod = importlib.import_module(f".controllers.{module}", __package__)
        params = getattr(mod, params_cls).from_dict(dict(spec.options))
        return getattr(mod, cls)(nv, dt, params, name=spec.name)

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


@dataclass
class Prepared:
    """A scenario with everything built and validated, ready to simulate."""

    scenario: Scenario
    system: System
    controllers: dict[str, Controller]
    options: SimulationOptions


#: Bytes per logged sample and joint: the arrays of a Result but the time (float64).

#: Working copies beyond the log itself (metrics, the .npz writer, figures) [× log size].
MEMORY_HEADROOM = 2.0


@dataclass(frozen=True)
class LogEstimate:
    """The memory the log of one run needs.

    Attributes:
        samples: logged samples (every ``log_every``-th control period, and t = 0).
        nbytes: bytes of the log arrays [B].
        needed: bytes planned for, with the working copies (``MEMORY_HEADROOM`` × ``nbytes``).
    """

    samples: int
    nbytes: int
    needed: int


def estimate_log(options: SimulationOptions, nv: int, log_every: int = 1) -> LogEstimate:
    """The size of the log of a run of ``options`` on ``nv`` joints, recording every
    ``log_every``-th period."""
    samples = options.n_steps // log_every + 1
    nbytes = log_bytes(nv, samples)
    return LogEstimate(samples=samples, nbytes=nbytes, needed=int(MEMORY_HEADROOM * nbytes))


def check_memory(
    options: SimulationOptions,
    nv: int,
    log_every: int = 1,
    runs: int = 1,
    budget: int | None = None,
) -> LogEstimate:
    """Refuse, before anything is allocated, a run whose log does not fit in memory.

    Args:
        options: the run's options (duration, dt).
        nv: number of joints.
        log_every: periods between two recorded samples.
        runs: runs held in memory at once (a sweep's workers).
        budget: bytes available (default :func:`~ftsmc_pin.outputs.memory_budget`).

    Raises:
        MemoryBudgetError: the log would not fit; the message names the ``log_every`` that
            would make it fit.
    """
    est = estimate_log(options, nv, log_every)
    budget = memory_budget() if budget is None else budget
    if est.needed * runs <= budget:
        return est
    per_period = est.needed / max(est.samples, 1) * log_every
    k = max(log_every + 1, math.ceil(per_period * options.n_steps * runs / max(budget, 1)))
    times = f"{runs} runs at once × " if runs > 1 else ""
    raise MemoryBudgetError(
        f"the run would log {est.samples} samples ({times}{format_bytes(est.nbytes)}, "
        f"{format_bytes(est.needed * runs)} with working copies) but only "
        f"{format_bytes(budget)} of memory is available: record every k-th period with "
        f"[simulation] log_every = {k} (or --log-every {k}), or shorten the duration"
    )


def prepare(
    sc: Scenario,
    controllers: list[str] | None = None,
    duration: float | None = None,
    log_every: int | None = None,
) -> Prepared:
    """Build and validate everything before the first step is simulated.

    Args:
        sc: the scenario.
        controllers: names (or types) of the controllers to run; None = all of the scenario's.
        duration: override of the duration [s].
        log_every: override of ``[simulation] log_every`` (record every k-th period).

    Raises:
        ScenarioError: an invalid scenario (see :func:`parse_scenario`).
        MemoryBudgetError: the log of one run would not fit in memory.
    """
    if duration is not None:
        try:
            sc = sc.with_duration(duration)
        except InvalidParameter as exc:
            raise ScenarioError(f"--duration: {exc}") from None
    if log_every is not None:
        sc = _replace(sc, log_every=check_log_every(log_every, "--log-every"))
    check_timing(sc.options)
    specs = list(sc.controllers)
    if controllers:
        chosen = []
        for name in controllers:
            match = [s for s in specs if s.name == name] or [s for s in specs if s.type == name]
            if not match:
                if name in CONTROLLERS:
                    match = [ControllerSpec(type=name, name=name)]
                else:
                    raise ScenarioError(
                        f"unknown controller {name!r}: the scenario has "
                        f"{', '.join(sc.controller_names)}; other types: {', '.join(CONTROLLERS)}"
                    )
            chosen.extend(match)
        specs = chosen
    system = build_system(sc)
    check_memory(sc.options, system.model.nv, sc.log_every)
    ctrls = {s.name: build_controller(s, system.model.nv, sc.options.dt) for s in specs}
    opts = sc.options
    if system.torque_limit is not opts.torque_limit:
        opts = SimulationOptions(**{**_options_dict(opts), "torque_limit": system.torque_limit})
    return Prepared(scenario=sc, system=system, controllers=ctrls, options=opts)


def run_prepared(
    prep: Prepared,
    name: str,
    progress: ProgressCallback | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
):
    """Simulate one controller of a prepared scenario; returns its Result."""
    system = prep.system
    ctrl = prep.controllers[name]
    extra = {"scenario_path": str(prep.scenario.path) if prep.scenario.path else None}
    if system.robot is not None:
        extra["robot"] = system.robot.name
    extra["kind"] = system.kind
    extra["t_bound"] = ctrl.t_bound
    changes: dict[str, Any] = {
        "extra": extra,
        "log_every": prep.scenario.log_every,
        "band": prep.scenario.band,
        "observer_band": prep.scenario.observer_band,
    }
    opts = SimulationOptions(**{**_options_dict(prep.options), **changes})
    return simulate(
        system.plant,
        system.model,
        ctrl,
        system.reference,
        system.q0 if q0 is None else q0,
        system.v0 if v0 is None else v0,
        opts,
        disturbance=system.disturbance,
        progress=progress,
        scenario=prep.scenario.name,
        joint_names=system.joint_names,
    )


def robot_scenario(
    source: str,
    lock: list[str] | None = None,
    duration: float = 10.0,
    package_dirs: list[str] | None = None,
    torque_limit: str = "urdf",
) -> Scenario:
    """The default tracking scenario for any fixed-base robot (``ftsmc-pin run --robot``),
    scaled to the robot by :func:`ftsmc_pin.defaults.robot_defaults` (locked grippers and
    hands, payload, friction, ranges, amplitude, torque limits: every choice is explicit in the
    scenario and listed by ``Scenario.defaults.lines()``).

    ``package_dirs`` name folders holding the URDF's ``package://`` packages (default: the
    URDF's folder and its parents); ``torque_limit`` is "urdf" or "none". Start 0.1 rad off the
    reference; the plant is integrated with automatic RK4 substeps. Controllers: the FTSMC
    with Example 2's gains (in acceleration units, so they carry over to any arm once
    multiplied by M0), sampled with ``discretization = "implicit"`` (backward Euler: no
    numerical chattering at 1 ms), and a computed-torque PD for reference.

    Raises:
        InfeasibleReference: the reference needs more than a joint's effort limit at rest.
    """
    from .defaults import ZERO_EFFORT, robot_defaults

    if torque_limit not in ("urdf", "none"):
        raise ScenarioError(f"torque_limit must be 'urdf' or 'none', got {torque_limit!r}")
    chosen = robot_defaults(source, lock=lock, package_dirs=package_dirs, torque_limit=torque_limit)
    stem = Path(str(source)).stem if str(source).endswith(".urdf") else Path(str(source)).name
    stem = sanitized(stem)
    data: dict[str, Any] = {
        "name": f"{stem}_tracking",
        "description": f"FTSMC tracking on {chosen.robot}; "
        + "; ".join(line.strip() for line in chosen.lines()[1:]),
        "duration": duration,
        "dt": 1e-3,
        "substeps": "auto",
        "system": {
            "kind": "robot",
            "source": str(source),
            "lock": list(chosen.locked),
            **({"package_dirs": [str(p) for p in package_dirs]} if package_dirs else {}),
            "perturbation": {
                "payload_mass": chosen.payload_mass,
                "payload_frame": chosen.payload_frame,
                "payload_offset": list(chosen.payload_offset),
                "viscous_friction": list(chosen.viscous),
                "coulomb_friction": list(chosen.coulomb),
                "coulomb_smoothing": chosen.coulomb_smoothing,
            },
        },
        "reference": {
            "type": "within_limits",
            "home": list(chosen.home),
            "lower": list(chosen.lower),
            "upper": list(chosen.upper),
            "amplitude": list(chosen.amplitude),
            "periods": [8.0, 3.0],
        },
        "disturbance": {"type": "zero"},
        "initial": {"offset": 0.1},
        # the implicit (backward-Euler) reaching law: no numerical chattering at 1 ms
        "controllers": [
            {"type": "ftsmc", "preset": "example2", "discretization": "implicit"},
            {"type": "computed_torque"},
        ],
        "simulation": (
            {"torque_limit": list(chosen.torque_limit)}
            if chosen.torque_limit is not None
            else {"torque_limit": "urdf"}
            if chosen.limit_note == ZERO_EFFORT  # build_system names the joints at 0 N·m
            else {}
        ),
    }
    return replace(parse_scenario(data), defaults=chosen)


__all__ = [
    "LogEstimate",
    "check_log_every",
    "check_memory",
    "check_timing",
    "estimate_log",
    "robot_scenario",
    "CONTROLLERS",
    "ControllerSpec",
    "Prepared",
    "SCENARIO_DIR",
    "Scenario",
    "System",
    "build_controller",
    "register_controller",
    "build_system",
    "load_scenario",
    "parse_scenario",
    "prepare",
    "run_prepared",
]
