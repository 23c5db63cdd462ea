"""How a MuJoCo plant integrates and applies friction: `MujocoOptions`, and the
``[system] plant`` value of a scenario file (which does not import MuJoCo)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..validation import reject_unknown_keys

#: ``integrator`` values: the toolkit's RK4 on MuJoCo's q̈, or mj_step with MuJoCo's integrator.
INTEGRATORS = ("rk4", "implicitfast", "implicit", "euler", "mj_rk4")
#: ``coulomb`` values: the toolkit's tanh law as a generalized force, or MuJoCo's frictionloss.
COULOMB_MODELS = ("tanh", "frictionloss")
#: Plant engines of ``[system] plant``.
ENGINES = ("pinocchio", "mujoco")


@dataclass(frozen=True)
class MujocoOptions:
    """Options of a `MujocoPlant`.

    Attributes:
        integrator: ``"rk4"`` (default): the simulator's own RK4 stages, each q̈ from
            ``mj_forward`` with MuJoCo's constraints, contacts and actuators disabled (pure
            rigid-body dynamics: the exact cross-check of Pinocchio's ABA); or one of MuJoCo's
            integrators, ``"implicitfast"``, ``"implicit"``, ``"euler"``, ``"mj_rk4"``: the
            plant advances itself with ``mj_step`` over each control period, with MuJoCo's
            joint limits, contacts and other constraints.
        timestep: ``mj_step``'s step [s]; it must divide the control period. ``None``: one step
            per control period. Ignored (must be ``None``) with ``"rk4"``.
        coulomb: ``"tanh"`` (default): the perturbation's Coulomb friction as the toolkit's law
            −coulomb·tanh(q̇/ε), applied as a generalized force; ``"frictionloss"``: MuJoCo's
            ``dof_frictionloss`` (a constraint: ``mj_step`` integrators only).
        mjcf: an MJCF file to use as the plant instead of the model built from the URDF; its
            joints are matched to the URDF's by name. ``None``: built from the URDF.
    """

    integrator: str = "rk4"
    timestep: float | None = None
    coulomb: str = "tanh"
    mjcf: Path | None = None

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ScenarioError(
                f"MuJoCo integrator {self.integrator!r} is not one of {', '.join(INTEGRATORS)} "
                "('rk4': the toolkit's RK4 on MuJoCo's q̈; the others: mj_step)"
            )
        if self.coulomb not in COULOMB_MODELS:
            raise ScenarioError(
                f"coulomb = {self.coulomb!r} is not one of {', '.join(COULOMB_MODELS)}"
            )
        if self.timestep is not None:
            value = self.timestep
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"MuJoCo timestep must be a number [s], got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ScenarioError(f"MuJoCo timestep = {value!r} s must be finite and > 0")
            if self.integrator == "rk4":
                raise ScenarioError(
                    "MuJoCo timestep applies to mj_step integrators only; with integrator = "
                    "'rk4' the toolkit's RK4 steps (substeps) are used: remove timestep or "
                    "choose e.g. integrator = 'implicitfast'"
                )
            object.__setattr__(self, "timestep", float(value))
        if self.coulomb == "frictionloss" and self.integrator == "rk4":
            raise ScenarioError(
                "coulomb = 'frictionloss' is a MuJoCo constraint, which integrator = 'rk4' "
                "disables: use coulomb = 'tanh', or an mj_step integrator such as 'implicitfast'"
            )
        if self.mjcf is not None:
            object.__setattr__(self, "mjcf", Path(self.mjcf))

    @property
    def steps_itself(self) -> bool:
        """True when MuJoCo's ``mj_step`` advances the plant (every integrator but "rk4")."""
        return self.integrator != "rk4"

    @property
    def label(self) -> str:
        """A short description, as the run's info records it."""
        if not self.steps_itself:
            return "rk4 (the toolkit's, on MuJoCo's q̈)"
        step = "one step per period" if self.timestep is None else f"{self.timestep:g} s steps"
        return f"mj_step {self.integrator} ({step})"


_KEYS = ("engine", "integrator", "timestep", "coulomb", "mjcf")


def plant_options(value: Any, base_dir: Path | None = None) -> MujocoOptions | None:
    """The ``[system] plant`` of a scenario: ``None`` for Pinocchio (the default), else the
    MuJoCo plant's options.

    Args:
        value: ``None``, ``"pinocchio"``, ``"mujoco"``, or a table with ``engine`` and the
            fields of `MujocoOptions` (``integrator``, ``timestep``, ``coulomb``,
            ``mjcf``).
        base_dir: folder against which a relative ``mjcf`` path is read (the scenario's).

    Raises:
        ScenarioError: an unknown engine or key, or an invalid option.
    """
    if value is None or value == "pinocchio":
        return None
    if value == "mujoco":
        return MujocoOptions()
    if isinstance(value, str):
        raise ScenarioError(
            f"[system] plant = {value!r} is not a plant engine; valid: {', '.join(ENGINES)}, or "
            "a table { engine = 'mujoco', integrator = ..., timestep = ..., coulomb = ..., "
            "mjcf = ... }"
        )
    if not isinstance(value, Mapping):
        raise ScenarioError(f"[system] plant must be a string or a table, got {value!r}")
    reject_unknown_keys("", value, _KEYS, where="[system.plant]")
    engine = value.get("engine", "mujoco")
    if engine not in ENGINES:
        raise ScenarioError(
            f"[system.plant] engine = {engine!r} is not one of {', '.join(ENGINES)}"
        )
    if engine == "pinocchio":
        extra = sorted(set(value) - {"engine"})
        if extra:
            raise ScenarioError(
                f"[system.plant] key(s) {', '.join(extra)} apply to engine = 'mujoco' only"
            )
        return None
    mjcf = value.get("mjcf")
    if mjcf is not None:
        if not isinstance(mjcf, str) or not mjcf.strip():
            raise ScenarioError(
                f"[system.plant] mjcf must be the path of an MJCF file (a non-empty string), got "
                f"{mjcf!r}; leave it out to build the plant from the URDF"
            )
        path = Path(mjcf).expanduser()
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        mjcf = path
    known = {f.name for f in fields(MujocoOptions)}
    given = {k: v for k, v in value.items() if k in known and k != "mjcf"}
    return MujocoOptions(**given, mjcf=mjcf)
