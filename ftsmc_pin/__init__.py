"""ftsmc_pin: fixed-time sliding mode control with a fixed-time disturbance observer.

The paper's FTSMC (Eq. 16-22, 30) fed by one FVECDO per joint (Eq. 8-10), on any robot
described by a URDF through Pinocchio, with the paper's baselines, a sampled-data simulator,
metrics, plots and a meshcat viewer.

The public API is here::

    import ftsmc_pin as fp

    robot = fp.load_robot("two_link_arm")
    observer, sliding = fp.example2()
    controller = fp.FTSMC(robot.nv, 1e-3, observer=observer, sliding=sliding)

Every name of ``__all__`` is imported on first use (PEP 562), so ``import ftsmc_pin`` stays
fast: Pinocchio, numba and the compiled laws load only when a name that needs them is used.
"""

from __future__ import annotations

import sys
from importlib import import_module
from types import ModuleType
from typing import Any

__version__ = "0.1.0"

#: Public name -> the module (relative to the package) that defines it.
_LOCATIONS: dict[str, str] = {
    # Robot models and the perturbed plant
    "load_robot": "robot",
    "Robot": "robot",
    "PerturbedRobot": "robot",
    "Perturbation": "robot",
    # The plant on MuJoCo (a second engine; the nominal model stays Pinocchio's)
    "MujocoOptions": "mujoco.options",
    "MujocoPlant": "mujoco.plant",
    "mujoco_plant": "mujoco.plant",
    # Controllers and their parameters
    "Controller": "controllers.base",
    "CompiledController": "controllers.base",
    "FTSMC": "controllers.ftsmc",
    "FVECDO": "observer",
    "ObserverParams": "params",
    "SlidingParams": "params",
    "example1": "params",
    "example2": "params",
    "preset": "params",
    "Boukattaya": "controllers.boukattaya",
    "BoukattayaParams": "controllers.boukattaya",
    "LiCai": "controllers.li_cai",
    "LiCaiParams": "controllers.li_cai",
    "YangYang": "controllers.yang_yang",
    "YangYangParams": "controllers.yang_yang",
    "VariableExponentStandIn": "controllers.variable_exponent",
    "VariableExponentParams": "controllers.variable_exponent",
    "ComputedTorquePD": "controllers.computed_torque",
    "ComputedTorqueParams": "controllers.computed_torque",
    # Trajectories (references and disturbance signals)
    "Trajectory": "reference",
    "Sinusoids": "reference",
    "SineTerm": "reference",
    "QuinticWaypoints": "reference",
    "CsvTrajectory": "reference",
    "TaskSpaceReference": "reference",
    "CirclePath": "reference",
    "LinePath": "reference",
    "WaypointPath": "reference",
    "ConstantReference": "reference",
    "sinusoids_within_limits": "reference",
    # Simulation, results and metrics
    "simulate": "simulate",
    "SimulationOptions": "simulate",
    "Result": "result",
    "RunInfo": "result",
    "compute_metrics": "metrics",
    "Metrics": "metrics",
    "NotMeasured": "metrics",
    "format_metrics_table": "metrics",
    # Scenarios
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "prepare": "scenario",
    "run_prepared": "scenario",
    "register_controller": "scenario",
    "run_and_write": "runner",
    # Errors: one hierarchy under FtsmcError
    "FtsmcError": "errors",
    "InvalidParameter": "errors",
    "RobotNotFound": "errors",
    "UrdfError": "errors",
    "MeshNotFound": "errors",
    "NameNotFound": "errors",
    "JointNotFound": "errors",
    "StateError": "errors",
    "PerturbationError": "errors",
    "ScenarioError": "errors",
    "SimulationDiverged": "errors",
    "ViewerError": "errors",
    "SweepError": "errors",
    "OutputError": "errors",
    "OutputInUse": "errors",
    "UnsafeName": "errors",
    "MemoryBudgetError": "errors",
    "InfeasibleReference": "errors",
    "NonPhysicalInertia": "errors",
    "FrameNotFound": "errors",
    "UnsupportedJoint": "errors",
    "UnsupportedRobot": "errors",
    "ModelConfigError": "errors",
    "MjcfMismatch": "errors",
    "TrajectoryError": "errors",
    "TrajectoryFileNotFound": "errors",
    "PathNotFollowed": "errors",
    "PlotError": "errors",
    "MetricsError": "errors",
    "UsageError": "errors",
    "Terminated": "errors",
    "SweepInterrupted": "errors",
}

__all__ = list(_LOCATIONS)

#: Public names that are also the name of a submodule (``simulate``): the name means the
#: function, as ``from .simulate import simulate`` here would make it.
_SHADOWED = frozenset(name for name, module in _LOCATIONS.items() if module == name)


class _Package(ModuleType):
    """The package's module type: loading a submodule does not replace a public name.

    Python's import system sets ``ftsmc_pin.<submodule>`` on the package when it first loads
    a submodule; without this, ``fp.simulate`` would be the function or the module depending
    on what was imported first.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _SHADOWED and isinstance(value, ModuleType):
            return  # the submodule stays reachable through sys.modules and ``from ... import``
        super().__setattr__(name, value)


def __getattr__(name: str) -> Any:
    module = _LOCATIONS.get(name)
    if module is None:
        raise AttributeError(f"module 'ftsmc_pin' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


sys.modules[__name__].__class__ = _Package
