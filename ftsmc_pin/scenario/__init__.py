"""Scenario files (TOML): everything a run needs, validated before anything is simulated.

A scenario names the system (a robot and its perturbed plant, or the analytic pendulum), the
external torque τ_d(t), the reference, the initial state, the controllers with their parameters
and the timing. Unknown keys are errors, never silently ignored. See
``examples/scenarios/paper_example2.toml`` for a commented example.

Modules: ``keys`` (the table of the fixed tables' keys), ``registry`` (the controller types a
scenario may name, and building one), ``file`` (reading a file: `Scenario`, the checks),
``build`` (the system: robot or pendulum, plant, reference, disturbance), ``prepare``
(validated and sized before the first step; running a controller), ``robot_default`` (the
default scenario of ``--robot``). Each imports only those before it in this list.
"""

from __future__ import annotations

from .build import System, build_system
from .file import (
    SCENARIO_DIR,
    Scenario,
    check_log_every,
    check_timing,
    load_scenario,
    parse_scenario,
    resolve_scenario_path,
)
from .prepare import LogEstimate, Prepared, check_memory, estimate_log, prepare, run_prepared
from .registry import CONTROLLERS, ControllerSpec, build_controller, register_controller
from .robot_default import robot_scenario

__all__ = [
    "CONTROLLERS",
    "ControllerSpec",
    "LogEstimate",
    "Prepared",
    "SCENARIO_DIR",
    "Scenario",
    "System",
    "build_controller",
    "build_system",
    "check_log_every",
    "check_memory",
    "check_timing",
    "estimate_log",
    "load_scenario",
    "parse_scenario",
    "prepare",
    "register_controller",
    "resolve_scenario_path",
    "robot_scenario",
    "run_prepared",
]
