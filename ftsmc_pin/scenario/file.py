"""Reading a scenario file: its keys, the typed `Scenario`, and every check that can be
made before anything is built."""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._data import shipped_scenarios_dir
from ..errors import FtsmcError, InvalidParameter, ScenarioError
from ..outputs import safe_name
from ..simulate import SimulationOptions
from ..validation import closest_keys_hint, is_real, real_array, reject_unknown_keys
from .keys import key_names
from .registry import CONTROLLERS, ControllerSpec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


#: Folder of the shipped scenarios: package data (the repository's examples/scenarios/, also
#: in an installed wheel).
SCENARIO_DIR = shipped_scenarios_dir()

_TOP_KEYS = key_names("top level")
_SYSTEM_KEYS = key_names("system")
_INITIAL_KEYS = key_names("initial")
_SIM_KEYS = key_names("simulation")
_METRIC_KEYS = key_names("metrics")


def _check_keys(table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    if not isinstance(table, Mapping):
        raise ScenarioError(f"[{where}] must be a table, got {type(table).__name__}")
    place = (
        "the top level"
        if where == "top level"
        else where
        if where.startswith("[")
        else f"[{where}]"
    )
    reject_unknown_keys("", table, allowed, where=place)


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
        defaults: for `robot_scenario`, what it chose and why
            (`RobotDefaults`); None otherwise.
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

    @property
    def duration(self) -> float:
        """Simulated time [s] (held by `options`; change it with `with_duration`)."""
        return self.options.duration

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario with another duration [s].

        This is the supported way to shorten a run from Python (or ``prepare(scenario,
        duration=...)``): ``dataclasses.replace(scenario, duration=...)`` does not apply, the
        duration being a field of `options`, not of the scenario.
        """
        return self.with_options(duration=duration)

    def with_options(self, **changes: Any) -> Scenario:
        """The same scenario with some fields of its `SimulationOptions` changed (e.g.
        ``delay_periods=1``), checked as the options check them.

        Raises:
            InvalidParameter: a changed value violates its option's constraint.
        """
        opts = SimulationOptions(**{**_options_dict(self.options), **changes})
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


def read_scenario_data(name_or_path: str | Path) -> tuple[Path, dict]:
    """The file of a scenario (a path or a shipped name) and its parsed TOML, not validated
    (`load_scenario` validates it; `ftsmc_pin.scenario.overrides` first applies overrides).

    Raises:
        ScenarioError: not found, not UTF-8 text, holding NUL bytes, or not valid TOML.
    """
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
        return path, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario file (a path or a shipped scenario's name)."""
    path, data = read_scenario_data(name_or_path)
    try:
        sc = parse_scenario(data, default_name=path.stem)
    except FtsmcError as exc:  # keep the kind of a scenario error (e.g. UnsafeName)
        same = isinstance(exc, ScenarioError) and type(exc).__init__ is ScenarioError.__init__
        kind = type(exc) if same else ScenarioError
        raise kind(f"{path.name}: {exc}") from exc
    return _replace(sc, path=path)


def _floats(x: Any, where: str) -> tuple[float, ...]:
    """A number or a flat list of finite numbers (a boolean or a string is not a number)."""
    try:
        arr = real_array(where, x)
    except InvalidParameter as exc:
        raise ScenarioError(str(exc)) from None
    return tuple(float(v) for v in arr)


def _real(
    table: Mapping[str, Any], key: str, default: float | None, where: str, finite: bool = True
) -> float:
    """A number of a scenario table (TOML int or float, not a bool or a string), not NaN, and
    finite unless ``finite`` is False (an infinite bound that never trips)."""
    value = table.get(key, default)
    place = where if where == "top level" else f"[{where}]"
    if not is_real(value):
        raise ScenarioError(f"{place} {key} must be a number, got {value!r}")
    number = float(value)  # type: ignore[arg-type]
    if math.isnan(number) or (finite and math.isinf(number)):
        raise ScenarioError(f"{place} {key} = {number}: give a finite number")
    return number


def _int(table: Mapping[str, Any], key: str, default: int, where: str) -> int:
    """An integer of a scenario table."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"[{where}] {key} must be an integer, got {value!r}")
    return value


def _per_joint(table: Mapping[str, Any], key: str, where: str) -> float | tuple[float, ...] | None:
    """An optional number or list of numbers (one per joint) of a scenario table, > 0 each."""
    if table.get(key) is None:
        return None
    values = _floats(table[key], f"[{where}] {key}")
    if not all(v > 0.0 for v in values):
        raise ScenarioError(
            f"[{where}] {key} = {table[key]!r}: every entry must be > 0 (leave the key out for "
            "the ideal sensor or actuator)"
        )
    return values[0] if len(values) == 1 else values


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
    for key in ("campaign", "tune"):  # read by ftsmc-pin campaign / tune; run ignores them
        _table(data, key)
    system = _table(data, "system")
    _check_keys(system, _SYSTEM_KEYS, "system")
    kind = system.get("kind", "robot")
    if kind not in ("robot", "pendulum"):
        raise ScenarioError(f"[system] kind must be 'robot' or 'pendulum', got {kind!r}")
    if kind == "robot" and "source" not in system:
        raise ScenarioError("[system] needs a 'source' (robots/ folder, URDF path or name)")
    if "plant" in system:
        from ..mujoco.options import plant_options  # imports no MuJoCo

        plant_options(system["plant"])  # checked now; built with the scenario's folder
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
            given = [str(k) for k in table] if isinstance(table, Mapping) else []
            hint = closest_keys_hint(given, ("type",))
            raise ScenarioError(
                f"[[controllers]] #{i + 1} needs a 'type' ({', '.join(CONTROLLERS)})"
                + (f"; it has {', '.join(map(repr, given))}{hint}" if given else "")
            )
        ctype = table["type"]
        if ctype not in CONTROLLERS:
            raise ScenarioError(
                f"unknown controller type {ctype!r}{closest_keys_hint([str(ctype)], CONTROLLERS)}"
                f"; valid types: {', '.join(CONTROLLERS)}"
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
    delay = _int(sim, "delay_periods", 0, "simulation")
    if delay < 0:
        raise ScenarioError(
            f"[simulation] delay_periods = {delay} must be an integer >= 0 (control periods "
            "between a measurement and its command reaching the plant; 0 = no latency)"
        )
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
            blowup=_real(sim, "blowup", 1e6, "simulation", finite=False),
            input_gain_floor=gain_floor,
            delay_periods=delay,
            encoder_resolution=_per_joint(sim, "encoder_resolution", "simulation"),
            actuator_time_constant=_per_joint(sim, "actuator_time_constant", "simulation"),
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
        _check_keys(table, key_names("initial_conditions"), f"[[initial_conditions]] #{i + 1}")
        if "q" not in table or "v" not in table:
            raise ScenarioError(f"[[initial_conditions]] #{i + 1} needs both 'q' and 'v'")
        label = safe_name(
            table.get("label", f"case{i + 1}"), f"[[initial_conditions]] #{i + 1} label"
        )
        cases.append((label, _floats(table["q"], f"{label} q"), _floats(table["v"], f"{label} v")))
    return replace(sc, initial_conditions=tuple(cases))
