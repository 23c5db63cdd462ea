"""A second, independent plant engine: the same controller (its nominal model stays
Pinocchio's) on a MuJoCo plant built from the same URDF or read from an MJCF file.

Modules: ``options`` (`MujocoOptions`, the scenario's ``[system] plant``; imports no
MuJoCo), ``model`` (the MuJoCo model from the Pinocchio model, or an MJCF matched to the URDF),
``perturb`` (a `Perturbation` on MuJoCo's fields), ``plant``
(`MujocoPlant` and `mujoco_plant`).
"""

from __future__ import annotations

from .options import COULOMB_MODELS, INTEGRATORS, MujocoOptions, plant_options

__all__ = [
    "COULOMB_MODELS",
    "INTEGRATORS",
    "MujocoOptions",
    "MujocoPlant",
    "mujoco_plant",
    "plant_options",
]


def __getattr__(name: str):
    if name in ("MujocoPlant", "mujoco_plant", "check_timestep", "actuator_limits"):
        from . import plant

        return getattr(plant, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
