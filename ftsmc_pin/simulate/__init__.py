"""Sampled-data closed-loop simulation, as on a real robot.

Every control period ``dt`` the controller reads the measured state, its command goes through
the actuator, and the true plant plus the external torque τ_d(t) is integrated by fixed-step
RK4 (``substeps`` steps per period; one step of 1 ms is the paper's setting).
``substeps = "auto"`` (the default) takes as many RK4 steps per period as the plant's fastest
dissipative mode needs ([`auto_substeps`][ftsmc_pin.simulate.auto_substeps]): joint friction
on a light link is stiff, and RK4 is stable only for h·rate < 2.785. The simulator owns time,
hold, integration, the sensors and the actuator, the NaN and blow-up guard and logging; it
knows nothing of the paper's mathematics.

**Sensors and actuator** sit between the law and the plant, and the law never knows about
them ([`SimulationOptions`][ftsmc_pin.simulate.SimulationOptions], all ideal by default): the
measured position gets its noise (``noise_q``) and is then rounded to encoder counts
(``encoder_resolution``), the measured velocity is then the backward difference of the counts
over the period, plus ``noise_v``; the command is saturated (``torque_limit``, and the plant's
own actuator limits), waits ``delay_periods`` periods (zero torque before) and is followed by
the applied torque through a first-order lag (``actuator_time_constant``, exact for the held
command inside the RK4 stages). The controller is told the torque actually applied (its mean
over the last period), which its observer integrates.

A run that produces NaN, blows up or is interrupted (Ctrl-C) stops early and returns what it
computed so far, with ``Result.status`` saying why.

**One loop for every plant and controller.** The period is a compiled state machine
([`advance`][ftsmc_pin.simulate.kernel.advance], laid out by the tables of
[`ftsmc_pin.simulate.layout`][ftsmc_pin.simulate.layout]) that stops only when it needs
something it cannot compute itself, and the Python loop of `simulate` provides it:

* the nominal terms g(x), h(x), h(x)⁻¹ of the controller's model: four Pinocchio calls for a
  model that declares its Pinocchio body (``fast_terms()``, a
  [`Robot`][ftsmc_pin.robot.Robot]), ``model.terms(q, v)`` for any other model;
* the true acceleration of each RK4 stage, as the plant declares through its optional
  ``fast_path()`` ([`FastPath`][ftsmc_pin.interfaces.FastPath]): ``pin.aba`` of its body (the
  Pinocchio plant, whose friction the kernel then adds), its own fast q̈ (MuJoCo, the
  pendulum), or ``plant.forward_dynamics`` (any other plant, and a subclass that overrides
  it); a plant that advances itself (mj_step) is asked its state once per period;
* the command: a [`CompiledController`][ftsmc_pin.controllers.base.CompiledController]'s law
  is called directly on the loop's io array; any other controller (a user's plain Python
  class, or a subclass that overrides ``update``) through ``update(measurement, reference,
  model)``;
* the reference and τ_d, sampled in chunks of periods ahead (``sample_many`` where the
  object has it), and the measurement noise;
* the full-rate metrics of a run that records every k-th period: the kernel keeps the rows of
  the current chunk, and Python passes them to
  [`stream_rows`][ftsmc_pin.streaming.stream_rows].

Modules: ``options`` (`SimulationOptions`, automatic substeps), ``layout`` (the one table of
the kernel's slots, buffers and logged columns), ``kernel`` (the compiled period), ``loop``
(its Python side and the [`Result`][ftsmc_pin.result.Result]).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..controllers.base import Controller
from ..errors import InvalidParameter, MemoryBudgetError, StateError
from ..interfaces import ControlModel, FloatArray, Plant, Reference
from ..outputs import format_bytes, memory_budget
from ..result import Result
from .loop import _check_vector, _Loop, plant_path
from .options import (
    AUTO_SAMPLES,
    AUTO_STEP_RATE,
    CHUNK,
    MAX_AUTO_SUBSTEPS,
    ProgressCallback,
    SimulationOptions,
    _ZeroSignal,
    auto_substeps,
    log_bytes,
)

__all__ = [
    "AUTO_SAMPLES",
    "AUTO_STEP_RATE",
    "CHUNK",
    "MAX_AUTO_SUBSTEPS",
    "ProgressCallback",
    "SimulationOptions",
    "auto_substeps",
    "log_bytes",
    "simulate",
]


def simulate(
    plant: Plant,
    model: ControlModel,
    controller: Controller,
    reference: Reference,
    q0: FloatArray,
    v0: FloatArray,
    options: SimulationOptions,
    disturbance: object | None = None,
    progress: ProgressCallback | None = None,
    scenario: str = "",
    joint_names: tuple[str, ...] = (),
) -> Result:
    """Run one closed loop and log it.

    Args:
        plant: the true system (perturbed robot or analytic plant).
        model: the nominal model the controller believes (also used to compute the exact D_a).
        controller: the controller; it is reset before the run.
        reference: the desired trajectory.
        q0: initial joint positions [rad].
        v0: initial joint velocities [rad/s].
        options: timing, the sensors (noise, encoder) and the actuator (saturation, delay,
            lag), logging.
        disturbance: external torque τ_d(t) with a ``value(t) -> (nv,)`` method [N·m];
            None = zero.
        progress: optional progress callback.
        scenario: scenario name stored in the result.
        joint_names: joint names stored in the result.

    Returns:
        The [`Result`][ftsmc_pin.result.Result]; ``status`` is ``"completed"``, ``"diverged"``
        (NaN or blow-up: ``message`` says when and what) or ``"interrupted"``.
    """
    nv = plant.nv
    if model.nv != nv or controller.nv != nv or reference.nv != nv:
        raise StateError(
            f"dimension mismatch: plant has {nv} joints, model {model.nv}, controller "
            f"{controller.nv}, reference {reference.nv}"
        )
    channels = getattr(disturbance, "nv", nv)
    if channels != nv:
        raise StateError(
            f"dimension mismatch: the disturbance τ_d has {channels} channels, the plant {nv} "
            "joints; give one channel per joint"
        )
    if abs(controller.dt - options.dt) > 1e-12:
        raise InvalidParameter(
            "dt", options.dt, f"the controller was built for dt = {controller.dt} s"
        )
    need = log_bytes(nv, options.n_logged)
    budget = memory_budget()
    if need > budget:
        raise MemoryBudgetError(
            f"the log of {options.n_logged} samples needs {format_bytes(need)} but only "
            f"{format_bytes(budget)} of memory is available: record every k-th period with "
            f"log_every = {math.ceil(need * options.log_every / budget) + 1} or shorten the run"
        )
    for name in ("encoder_resolution", "actuator_time_constant"):
        options.per_joint(name, nv)  # a tuple of the wrong length: a clear error now
    q = _check_vector("initial q", q0, nv).copy()
    v = _check_vector("initial v", v0, nv).copy()
    tau_d_signal = disturbance if disturbance is not None else _ZeroSignal(nv)
    if options.torque_limit is None:
        limit = None
    else:
        limit = np.broadcast_to(np.asarray(options.torque_limit, dtype=float), (nv,)).copy()
    path = plant_path(plant)
    actuator = path.actuator_limit  # a plant's own actuator limits (MJCF)
    if actuator is not None and np.any(np.isfinite(actuator)):
        actuator = np.broadcast_to(np.asarray(actuator, dtype=float), (nv,))
        limit = actuator.copy() if limit is None else np.minimum(limit, actuator)
    if options.substeps == "auto":
        sub, rate = auto_substeps(plant, reference, q, options)
        extra = {**options.extra, "substeps_auto": True, "plant_friction_rate": rate}
        options = replace(options, substeps=sub, extra=extra)
    if not path.steps_itself and getattr(plant, "steps_itself", False) is True:
        path = replace(path, steps_itself=True)  # a SteppingPlant without a fast path
    info = {
        "plant_engine": path.engine or str(getattr(plant, "engine", type(plant).__name__)),
        "plant_integrator": str(getattr(plant, "integrator", "rk4")),
    }
    options = replace(options, extra={**options.extra, **info})
    return _Loop(plant, model, controller, reference, tau_d_signal, q, v, options, limit, path).run(
        progress, scenario, tuple(joint_names)
    )
