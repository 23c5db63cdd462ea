"""The registry of controller types a scenario may name, and building one controller.

Both the scenario reader (``scenario/file``, which checks each ``[[controllers]] type``) and
the builders (``scenario/build``, ``scenario/prepare``) read it; it imports neither of them,
so the dependency goes one way.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..controllers.base import Controller
from ..errors import FtsmcError, InvalidParameter, ScenarioError
from ..validation import reject_unknown_keys


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a scenario: its type, an optional display name and its options."""

    type: str
    name: str
    options: Mapping[str, Any] = field(default_factory=dict)


#: The keys of a ``[[controllers]]`` table of type ``ftsmc`` (besides ``type`` and ``name``),
#: with what each one takes; ``observer`` and ``sliding`` take the fields of
#: `ObserverParams` and `SlidingParams`.
FTSMC_KEYS: dict[str, str] = {
    "preset": 'the gains to start from: "example1", "example2" (default), "example2_printed"',
    "observer": "a table of ObserverParams fields overriding the preset",
    "sliding": "a table of SlidingParams fields overriding the preset",
    "acceleration": '"finite_difference" (default) or "measured" (needs accelerometer = true)',
    "t_obs": "when α6 switches (Eq. 19) [s]; default T_Obs of Eq. 13",
    "theta1_hat0": "the observer's initial Θ̂1 [rad/s] (per joint or one); default 0",
    "discretization": '"explicit" (the paper\'s, default) or "implicit" (backward Euler)',
}


@functools.cache
def _preset_gains(factory: Callable[[], tuple[Any, Any]]) -> tuple[Any, Any]:
    """The records of a preset's factory (a value of `PRESETS`), built once: they are frozen,
    and a tuner builds the controller many times from them."""
    return factory()


def _ftsmc(spec: ControllerSpec, nv: int, dt: float) -> Controller:
    from .. import params as P
    from ..controllers.ftsmc import FTSMC

    opts = dict(spec.options)
    reject_unknown_keys("ftsmc", opts, FTSMC_KEYS, where=f"controllers.{spec.name}")
    preset = opts.get("preset", "example2")
    if preset not in P.PRESETS:  # the one table FTSMC.from_preset also reads
        raise ScenarioError(f"unknown FTSMC preset {preset!r}; valid: {', '.join(P.PRESETS)}")
    obs, sld = _preset_gains(P.PRESETS[preset])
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
