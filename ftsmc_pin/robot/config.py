"""A robot folder's ``model.toml``: armature, gravity and the named perturbations."""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType

from ..errors import (
    InvalidParameter,
    ModelConfigError,
    PerturbationError,
)
from ..validation import real_array, reject_unknown_keys
from .perturbation import Perturbation

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


@dataclass(frozen=True)
class _ModelConfig:
    """What ``model.toml`` adds to a URDF (see robots/two_link_arm/model.toml)."""

    description: str = ""
    end_effector_frame: str | None = None
    gravity: tuple[float, float, float] | None = None
    armature: Mapping[str, float] | tuple[float, ...] | None = None
    default_perturbation: str | None = None
    perturbations: Mapping[str, Perturbation] = field(default_factory=dict)


def _read_model_toml(path: Path) -> _ModelConfig:
    try:
        with path.open("rb") as stream:
            data = tomllib.load(stream)
    except tomllib.TOMLDecodeError as error:
        raise ModelConfigError(f"{path}: not valid TOML: {error}") from None
    known = {f.name for f in fields(_ModelConfig)}
    reject_unknown_keys("", data, known, where=str(path), error=ModelConfigError)
    for key in ("description", "end_effector_frame", "default_perturbation"):
        value = data.get(key)
        if value is not None and not (isinstance(value, str) and (key == "description" or value)):
            raise ModelConfigError(f"{path}: {key} must be a non-empty string, got {value!r}")
    gravity = data.get("gravity")
    if gravity is not None:
        if isinstance(gravity, (int, float)) and not isinstance(gravity, bool):
            if not gravity > 0:
                raise ModelConfigError(
                    f"{path}: gravity = {gravity} must be a magnitude > 0 [m/s²] (along −z)"
                )
            gravity = (0.0, 0.0, -float(gravity))
        else:
            try:  # a boolean or a string is not a number
                array = real_array("gravity", gravity, size=3)
            except InvalidParameter:
                raise ModelConfigError(
                    f"{path}: gravity must be a magnitude [m/s²] or [gx, gy, gz], got {gravity!r}"
                ) from None
            gravity = tuple(float(x) for x in array)
    armature = data.get("armature")
    if armature is not None:
        values = list(armature.values()) if isinstance(armature, Mapping) else armature
        if not isinstance(values, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
            for x in values
        ):
            raise ModelConfigError(
                f"{path}: armature must be a list of one value ≥ 0 per joint [kg·m²] or a table "
                f"joint name -> value, got {armature!r}"
            )
        if isinstance(armature, Mapping):
            armature = MappingProxyType({str(k): float(x) for k, x in armature.items()})
        else:
            armature = tuple(float(x) for x in armature)
    tables = data.get("perturbations", {})
    if not isinstance(tables, Mapping):
        raise ModelConfigError(f"{path}: [perturbations] must be a table of named tables")
    try:
        perturbations = {
            key: Perturbation.from_dict(value, name=key) for key, value in tables.items()
        }
    except PerturbationError as error:
        raise ModelConfigError(f"{path}: {error}") from None
    default = data.get("default_perturbation")
    if default is not None and default not in perturbations:
        raise ModelConfigError(
            f"{path}: default_perturbation {default!r} is not in [perturbations]: "
            f"{', '.join(perturbations) or '(none)'}"
        )
    return _ModelConfig(
        description=str(data.get("description", "")),
        end_effector_frame=data.get("end_effector_frame"),
        gravity=gravity,
        armature=armature,
        default_perturbation=default,
        perturbations=MappingProxyType(perturbations),
    )
