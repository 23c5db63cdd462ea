"""Sampled-data closed-loop simulation, as on a real robot.

Every control period ``dt`` the controller reads the measured state (optionally noisy), its
torque is saturated and held (zero-order hold) while the true plant plus the external torque
τ_d(t) is integrated by fixed-step RK4 (``substeps`` steps per period; one step of 1 ms is the
paper's setting). ``substeps = "auto"`` (the default) takes as many RK4 steps per period as the
plant's fastest dissipative mode needs (:func:`auto_substeps`): joint friction on a light link
is stiff, and RK4 is stable only for h·rate < 2.785. The simulator owns time, hold,
integration, noise, saturation, the NaN and blow-up guard and logging; it knows nothing of the
paper's mathematics.

A run that produces NaN, blows up or is interrupted (Ctrl-C) stops early and returns what it
computed so far, with ``Result.status`` saying why.

**One loop for every plant and controller.** The period is a compiled state machine
(:func:`_advance`) that stops only when it needs something it cannot compute itself, and the
Python loop of :func:`simulate` provides it:

* the nominal terms g(x), h(x), h(x)⁻¹ of the controller's model: four Pinocchio calls for a
  :class:`~ftsmc_pin.robot.Robot` (``crba``, ``nonLinearEffects``, Cholesky ``decompose`` and
  ``computeMinv``), ``model.terms(q, v)`` for any other model;
* the true acceleration of each RK4 stage: ``pin.aba`` for a
  :class:`~ftsmc_pin.robot.PerturbedRobot` (its friction is added by the kernel),
  ``plant.forward_dynamics`` for any other plant;
* the command: a :class:`~ftsmc_pin.controllers.base.CompiledController`'s law is called
  directly on the loop's io array; any other controller (a user's plain Python class, or a
  subclass that overrides ``update``) through ``update(measurement, reference, model)``;
* the reference and τ_d, sampled in chunks of periods ahead (``sample_many`` where the
  object has it), and the measurement noise.

The analytic pendulum of Example 1 needs none of these: its terms and dynamics are compiled,
so its period runs in the kernel but for the controller's law.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from . import streaming
from ._jit import CompileTimer, jit
from .controllers.base import CompiledController, Controller, IOBuffer, io_offsets
from .errors import InvalidParameter, MemoryBudgetError, StateError
from .friction import add_friction
from .interfaces import (
    ControlModel,
    FloatArray,
    Measurement,
    NominalTerms,
    Plant,
    Reference,
    ReferenceSample,
)
from .outputs import format_bytes, memory_budget
from .pendulum import Pendulum
from .pendulum import drift as pendulum_drift
from .pendulum import forward_dynamics as pendulum_forward_dynamics
from .pendulum import input_gain as pendulum_input_gain
from .result import ARRAY_FIELDS, Result
from .robot import PerturbedRobot, Robot
from .streaming import lumped_disturbance, stream_period

#: A progress callback ``(k, n)``: called every few hundred steps with the step index and count.
ProgressCallback = Callable[[int, int], None]

#: Periods sampled ahead (reference, τ_d, noise) per chunk.
CHUNK = 2048


class _ZeroSignal:
    """τ_d(t) = 0."""

    is_zero = True

    def __init__(self, nv: int) -> None:
        self.nv = nv
        self._zero = np.zeros(nv)

    def value(self, t: float) -> FloatArray:
        return self._zero


@dataclass(frozen=True)
class SimulationOptions:
    """Options of a closed-loop run.

    Attributes:
        duration: simulated time [s].
        dt: control period [s] (the paper: 1 ms).
        substeps: RK4 steps per control period (1 = the paper's fixed 1 ms step), or "auto":
            the fewest steps that keep h·rate ≤ :data:`AUTO_STEP_RATE` for the plant's fastest
            friction mode along the run (:func:`auto_substeps`; 1 for Examples 1 and 2).
        torque_limit: symmetric actuator limit per joint [N·m] (scalar or (nv,)); None = none.
        noise_q: standard deviation of the position measurement noise [rad].
        noise_v: standard deviation of the velocity measurement noise [rad/s].
        seed: seed of the measurement-noise generator.
        accelerometer: hand the controller the true acceleration at the end of the previous
            period (an ideal accelerometer; the algebraic loop is broken by that one-period
            delay) instead of nothing (the observer then differences the measured velocity).
        blowup: a state component beyond this magnitude counts as a blow-up [rad, rad/s].
        input_gain_floor: b of Assumption 1; when set, the run records the instants where
            the smallest |eigenvalue| of h(x) falls below it (the pendulum's cos x1 → 0).
        progress_every: call the progress callback every this many steps.
        log_every: record every this many control periods (1: every period; the loop still
            runs at every period). With k > 1 the loop also keeps the metrics of every period
            (``Result.meta["full_rate"]``, see :mod:`ftsmc_pin.streaming`), so that
            :func:`~ftsmc_pin.metrics.compute_metrics` stays exact.
        band: settling band of the tracking error for those full-rate metrics [rad].
        observer_band: relative settling band of the disturbance estimate, likewise.
        extra: facts copied into ``Result.meta``.
    """

    duration: float
    dt: float = 1e-3
    substeps: int | str = "auto"
    torque_limit: float | tuple[float, ...] | None = None
    noise_q: float = 0.0
    noise_v: float = 0.0
    seed: int = 0
    accelerometer: bool = False
    blowup: float = 1e6
    input_gain_floor: float | None = None
    progress_every: int = 200
    log_every: int = 1
    band: float = 1e-3
    observer_band: float = 5e-2
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise InvalidParameter("duration", self.duration, "must be a finite time > 0 s")
        if not (self.dt > 0 and self.dt <= self.duration):
            raise InvalidParameter(
                "dt", self.dt, f"the control period must be > 0 and <= duration ({self.duration} s)"
            )
        if self.substeps != "auto":
            if (
                isinstance(self.substeps, (str, bool))
                or int(self.substeps) != self.substeps
                or self.substeps < 1
            ):
                raise InvalidParameter(
                    "substeps", self.substeps, 'must be an integer >= 1 or "auto"'
                )
            object.__setattr__(self, "substeps", int(self.substeps))  # 2.0 → 2
        if self.noise_q < 0 or self.noise_v < 0:
            raise InvalidParameter(
                "noise", (self.noise_q, self.noise_v), "noise standard deviations must be >= 0"
            )
        if self.torque_limit is not None:
            lim = np.atleast_1d(np.asarray(self.torque_limit, dtype=float))
            if np.any(~(lim > 0)):
                raise InvalidParameter(
                    "torque_limit", self.torque_limit, "every torque limit must be > 0 N·m"
                )
        if not self.blowup > 0:
            raise InvalidParameter("blowup", self.blowup, "must be > 0")
        for name in ("band", "observer_band"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidParameter(name, value, "a settling band must be a finite number > 0")
        for name in ("progress_every", "log_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise InvalidParameter(name, value, "must be an integer >= 1 (periods)")
            object.__setattr__(self, name, int(value))

    @property
    def n_steps(self) -> int:
        """Number of control periods."""
        return int(round(self.duration / self.dt))

    @property
    def n_logged(self) -> int:
        """Number of logged samples (every ``log_every``-th instant, the first included)."""
        return self.n_steps // self.log_every + 1


# --------------------------------------------------------------------------------------------
# The compiled period. The integer array ``iv`` holds the sizes, switches, offsets into the
# float array ``ws`` and the loop's counters; ``ws`` holds every buffer, the sampled chunk and
# the log.

# Requests the kernel returns (what Python must provide before resuming).
R_TERMS, R_FD, R_CONTROL, R_REFILL, R_PROGRESS, R_GAIN, R_DONE = range(7)
# Where the terms / accelerations come from.
K_PIN, K_PYTHON, K_PENDULUM = range(3)
# Final status.
S_RUNNING, S_COMPLETED, S_BAD_COMMAND, S_NAN_STATE, S_BLOWUP, S_BAD_TERMS = range(6)
# Phases of the state machine.
(P_START, P_ACCEL0, P_MEASURE, P_TERMS, P_TRUE_TERMS, P_GAIN, P_CONTROL, P_STAGE,
 P_ACCEL, P_IDLE) = range(10)  # fmt: skip

# iv: sizes and switches
(I_NV, I_NQ, I_N, I_SUB, I_TERMS_KIND, I_FD_KIND, I_NOISY, I_ACCELEROMETER, I_LIMITED,
 I_GAIN_CHECK, I_LOG_EVERY, I_PROGRESS_EVERY, I_FRICTION, I_N_SIMPLE, I_N_CONT, I_CHUNK,
 # counters
 I_K, I_PHASE, I_STAGE, I_SUBSTEP, I_ROW, I_CHUNK0, I_STATUS, I_STATUS_K,
 # offsets into ws
 O_IO, O_Q, O_V, O_QS, O_VS, O_U, O_QREQ, O_VREQ, O_ACC, O_TAU, O_TAU_CMD, O_A_PREV, O_LIMIT,
 O_VISCOUS, O_COULOMB, O_TRUE_G, O_TRUE_H, O_REF, O_TD, O_NOISE, O_LOG_T, O_LOG, O_PEND,
 O_SCALARS, O_U_HELD, O_STATS, I_STREAM,
 I_TABLES) = range(52)  # fmt: skip
# ws scalars (at O_SCALARS): dt, RK4 step h, blow-up bound, Coulomb smoothing.
W_DT, W_H, W_BLOWUP, W_SMOOTHING = range(4)
#: Logged fields after t, in the order of :data:`ftsmc_pin.result.ARRAY_FIELDS`.
_LOGGED = ARRAY_FIELDS[1:]
L_Q, L_V, L_Q_DES, L_V_DES, L_A_DES, L_TAU, L_TAU_CMD, L_TAU_D, L_A, L_S, L_D_HAT, L_D_TRUE, \
    L_OBS = range(13)  # fmt: skip


@jit
def _configuration(ws, src, dst, iv):
    """Pinocchio configuration at ``ws[dst:]`` of the joint coordinates at ``ws[src:]``: angles
    of continuous joints become (cos, sin), other joints are copied (index tables at
    ``iv[I_TABLES:]``)."""
    ns = iv[I_N_SIMPLE]
    nc = iv[I_N_CONT]
    base = I_TABLES
    for j in range(ns):
        ws[dst + iv[base + j]] = ws[src + iv[base + ns + j]]
    base += 2 * ns
    for j in range(nc):
        angle = ws[src + iv[base + nc + j]]
        ws[dst + iv[base + j]] = math.cos(angle)
        ws[dst + iv[base + j] + 1] = math.sin(angle)


@jit
def _request(ws, iv, q, v, u, dynamics):
    """Prepare the request of the true acceleration at the state ``ws[q:]``, ``ws[v:]`` under
    the torque ``ws[u:]`` (``dynamics``; friction is added here), or of the nominal terms at
    that state. The pendulum's are computed in place (returns False); otherwise Python must
    compute them from the request slots (returns True)."""
    nv = iv[I_NV]
    kind = iv[I_FD_KIND] if dynamics else iv[I_TERMS_KIND]
    q_req, v_req, u_req = iv[O_QREQ], iv[O_VREQ], iv[O_U]
    for i in range(nv):
        ws[v_req + i] = ws[v + i]
    if dynamics:
        if iv[I_FRICTION]:
            add_friction(
                ws[u : u + nv], ws[v : v + nv], ws[iv[O_VISCOUS] : iv[O_VISCOUS] + nv],
                ws[iv[O_COULOMB] : iv[O_COULOMB] + nv], ws[iv[O_SCALARS] + W_SMOOTHING],
                ws[u_req : u_req + nv],
            )  # fmt: skip
        else:
            for i in range(nv):
                ws[u_req + i] = ws[u + i]
    if kind == K_PIN:
        _configuration(ws, q, q_req, iv)
        return True
    for i in range(nv):
        ws[q_req + i] = ws[q + i]
    if kind == K_PYTHON:
        return True
    c = ws[iv[O_PEND] : iv[O_PEND] + 5]
    x1, x2 = ws[q], ws[v]
    if dynamics:
        stage = iv[I_STAGE]
        ws[iv[O_ACC] + stage * nv] = pendulum_forward_dynamics(x1, x2, ws[u_req], c)
        return False
    h = pendulum_input_gain(x1, c)
    g = pendulum_drift(x1, x2, c)
    if iv[I_PHASE] == P_TRUE_TERMS:
        ws[iv[O_TRUE_G]] = g
        ws[iv[O_TRUE_H]] = h
    else:
        o = io_offsets(nv)
        io = iv[O_IO]
        ws[io + o[5]] = g
        ws[io + o[8]] = h
        ws[io + o[9]] = 1.0 / h
    return False


@jit
def _log_row(ws, iv):
    """Write the period's row: state, reference, torques, acceleration, signals, D_a."""
    nv = iv[I_NV]
    rows = iv[I_N] // iv[I_LOG_EVERY] + 1
    row = iv[I_ROW]
    io = iv[O_IO]
    o = io_offsets(nv)
    if iv[I_NOISY]:  # D_a at the true state
        g, h = iv[O_TRUE_G], iv[O_TRUE_H]
    else:
        g, h = io + o[5], io + o[8]
    tau, acc = iv[O_TAU], iv[O_ACC]
    width = 2 * iv[I_SUB] + 1
    tau_d = iv[O_TD] + (iv[I_K] - iv[I_CHUNK0]) * width * nv
    ws[iv[O_LOG_T] + row] = iv[I_K] * ws[iv[O_SCALARS] + W_DT]
    sources = (iv[O_Q], iv[O_V], io + o[2], io + o[3], io + o[4], tau, iv[O_TAU_CMD], tau_d, acc,
               io + o[11], io + o[12], -1, io + o[13])  # fmt: skip
    for column in range(13):
        out = iv[O_LOG] + (column * rows + row) * nv
        src = sources[column]
        for i in range(nv):
            if column == L_D_TRUE:  # D_a = q̈ − g(x) − h(x) τ
                ws[out + i] = lumped_disturbance(ws, acc, g, h, tau, nv, i)
            else:
                ws[out + i] = ws[src + i]
    iv[I_ROW] = row + 1


@jit
def _record_period(ws, iv, log):
    """The period's sample: into the full-rate metrics (when a run keeps them), and into the
    log if ``log``."""
    if iv[I_STREAM]:
        nv = iv[I_NV]
        io = iv[O_IO]
        o = io_offsets(nv)
        if iv[I_NOISY]:  # D_a at the true state
            g, h = iv[O_TRUE_G], iv[O_TRUE_H]
        else:
            g, h = io + o[5], io + o[8]
        stream_period(
            ws, iv[O_STATS], nv, iv[I_K], iv[I_K] * ws[iv[O_SCALARS] + W_DT], iv[O_Q], io + o[2],
            iv[O_TAU], iv[O_TAU_CMD], io + o[12], iv[O_ACC], g, h, iv[O_LIMIT], iv[I_LIMITED] != 0,
        )  # fmt: skip
    if log:
        _log_row(ws, iv)


@jit
def _finite(ws, start, size):
    for i in range(start, start + size):
        if not math.isfinite(ws[i]):
            return False
    return True


@jit
def _advance(ws, iv):
    """Run the loop until it needs Python (returns the request) or ends (:data:`R_DONE`)."""
    nv = iv[I_NV]
    n = iv[I_N]
    io = iv[O_IO]
    o = io_offsets(nv)
    q, v, qs, vs, acc = iv[O_Q], iv[O_V], iv[O_QS], iv[O_VS], iv[O_ACC]
    tau, tau_cmd, u = iv[O_TAU], iv[O_TAU_CMD], iv[O_U_HELD]
    dt = ws[iv[O_SCALARS] + W_DT]
    hstep = ws[iv[O_SCALARS] + W_H]
    half = 0.5 * hstep
    sixth = hstep / 6.0
    width = 2 * iv[I_SUB] + 1
    while True:
        phase = iv[I_PHASE]
        k = iv[I_K]
        tau_d = iv[O_TD] + (k - iv[I_CHUNK0]) * width * nv  # τ_d at t_k + j·h/2: tau_d + j·nv
        if phase == P_IDLE:  # compile or load the kernels without running anything
            return R_DONE
        if phase == P_START:
            iv[I_PHASE] = P_MEASURE
            if iv[I_ACCELEROMETER]:  # what the accelerometer reads before the first command
                iv[I_PHASE] = P_ACCEL0
                iv[I_STAGE] = 0
                if _request(ws, iv, q, v, tau_d, True):
                    return R_FD
        elif phase == P_ACCEL0 or phase == P_ACCEL:
            for i in range(nv):
                ws[iv[O_A_PREV] + i] = ws[acc + i]
            iv[I_PHASE] = P_MEASURE
            if phase == P_ACCEL:
                iv[I_K] = k + 1
                if (k + 1) % iv[I_PROGRESS_EVERY] == 0:
                    return R_PROGRESS
        elif phase == P_MEASURE:
            if k >= iv[I_CHUNK0] + iv[I_CHUNK]:
                return R_REFILL
            ws[io] = k * dt
            ws[io + 1] = 1.0 if iv[I_ACCELEROMETER] else 0.0
            row = k - iv[I_CHUNK0]
            ref = iv[O_REF] + row * 3 * nv
            noise = iv[O_NOISE] + row * 2 * nv
            for i in range(nv):
                ws[io + o[2] + i] = ws[ref + i]
                ws[io + o[3] + i] = ws[ref + nv + i]
                ws[io + o[4] + i] = ws[ref + 2 * nv + i]
                ws[io + o[0] + i] = ws[q + i] + (ws[noise + i] if iv[I_NOISY] else 0.0)
                ws[io + o[1] + i] = ws[v + i] + (ws[noise + nv + i] if iv[I_NOISY] else 0.0)
                ws[io + o[6] + i] = ws[tau + i] if k > 0 else 0.0
                ws[io + o[7] + i] = ws[iv[O_A_PREV] + i] if iv[I_ACCELEROMETER] else np.nan
            iv[I_PHASE] = P_TERMS
            if _request(ws, iv, io + o[0], io + o[1], u, False):
                return R_TERMS
        elif phase == P_TERMS:
            if not (_finite(ws, io + o[5], nv) and _finite(ws, io + o[8], 2 * nv * nv)):
                iv[I_STATUS], iv[I_STATUS_K] = S_BAD_TERMS, k
                return R_DONE
            iv[I_PHASE] = P_GAIN
            if iv[I_NOISY]:
                iv[I_PHASE] = P_TRUE_TERMS
                if _request(ws, iv, q, v, u, False):
                    return R_TERMS
        elif phase == P_TRUE_TERMS:
            iv[I_PHASE] = P_GAIN
        elif phase == P_GAIN:
            iv[I_PHASE] = P_CONTROL
            return R_GAIN if iv[I_GAIN_CHECK] else R_CONTROL
        elif phase == P_CONTROL:
            # The controller wrote τ into io: saturate, hold, first RK4 stage.
            for i in range(nv):
                command = ws[io + o[10] + i]
                ws[tau_cmd + i] = command
                if iv[I_LIMITED]:
                    limit = ws[iv[O_LIMIT] + i]
                    command = min(max(command, -limit), limit)
                ws[tau + i] = command
                ws[u + i] = command + ws[tau_d + i]
            iv[I_SUBSTEP] = 0
            iv[I_STAGE] = 0
            iv[I_PHASE] = P_STAGE
            if not _finite(ws, u, nv):
                for i in range(nv):
                    ws[acc + i] = np.nan
                _record_period(ws, iv, True)
                iv[I_STATUS], iv[I_STATUS_K] = S_BAD_COMMAND, k
                return R_DONE
            if _request(ws, iv, q, v, u, True):
                return R_FD
        elif phase == P_STAGE:
            stage = iv[I_STAGE]
            sub = iv[I_SUBSTEP]
            a_stage = acc + stage * nv
            if stage == 0 and sub == 0:  # the acceleration at t_k: log the period
                good = _finite(ws, tau, nv) and _finite(ws, acc, nv)
                _record_period(ws, iv, k % iv[I_LOG_EVERY] == 0 or not good)
                if not good:
                    iv[I_STATUS], iv[I_STATUS_K] = S_BAD_COMMAND, k
                    return R_DONE
                if k == n:
                    iv[I_STATUS], iv[I_STATUS_K] = S_COMPLETED, k
                    return R_DONE
            if stage < 3:  # next stage: q + c·v_prev, v + c·a_prev, τ_d at its time
                step = half if stage < 2 else hstep
                later = 1 if stage < 2 else 2  # half-steps from the substep's start
                for i in range(nv):
                    v_prev = ws[v + i] if stage == 0 else ws[vs + i]
                    ws[qs + i] = ws[q + i] + step * v_prev
                    ws[vs + i] = ws[v + i] + step * ws[a_stage + i]
                    ws[u + i] = ws[tau + i] + ws[tau_d + (2 * sub + later) * nv + i]
                iv[I_STAGE] = stage + 1
                if _request(ws, iv, qs, vs, u, True):
                    return R_FD
                continue
            # The fourth stage is in: combine (v2 = v + h/2 a1, v3 = v + h/2 a2, v4 = v + h a3).
            bound = ws[iv[O_SCALARS] + W_BLOWUP]
            blown = False
            for i in range(nv):
                a1, a2 = ws[acc + i], ws[acc + nv + i]
                a3, a4 = ws[acc + 2 * nv + i], ws[acc + 3 * nv + i]
                v0 = ws[v + i]
                v2, v3, v4 = v0 + half * a1, v0 + half * a2, v0 + hstep * a3
                q_new = ws[q + i] + sixth * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
                v_new = v0 + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                ws[q + i] = q_new
                ws[v + i] = v_new
                if abs(q_new) > bound or abs(v_new) > bound:
                    blown = True
            if not (_finite(ws, q, nv) and _finite(ws, v, nv)):
                iv[I_STATUS], iv[I_STATUS_K] = S_NAN_STATE, k
                return R_DONE
            if blown:
                iv[I_STATUS], iv[I_STATUS_K] = S_BLOWUP, k
                return R_DONE
            sub += 1
            iv[I_STAGE] = 0
            if sub < iv[I_SUB]:
                iv[I_SUBSTEP] = sub
                for i in range(nv):
                    ws[u + i] = ws[tau + i] + ws[tau_d + 2 * sub * nv + i]
                if _request(ws, iv, q, v, u, True):
                    return R_FD
                continue
            if iv[I_ACCELEROMETER]:
                iv[I_PHASE] = P_ACCEL
                for i in range(nv):
                    ws[u + i] = ws[tau + i] + ws[tau_d + (width - 1) * nv + i]
                if _request(ws, iv, q, v, u, True):
                    return R_FD
                continue
            iv[I_K] = k + 1
            iv[I_PHASE] = P_MEASURE
            if (k + 1) % iv[I_PROGRESS_EVERY] == 0:
                return R_PROGRESS


@jit
def after_terms(ws, iv, first, second, third):
    """Resume after Python computed the nominal terms: (M, nle, M⁻¹) from Pinocchio, or
    (h⁻¹, g, h) from a model; at the true state only g and h are kept."""
    nv = iv[I_NV]
    io = iv[O_IO]
    o = io_offsets(nv)
    if iv[I_PHASE] == P_TRUE_TERMS:
        g, h = iv[O_TRUE_G], iv[O_TRUE_H]
    else:
        g, h = io + o[5], io + o[8]
        for i in range(nv):
            for j in range(nv):
                ws[io + o[9] + i * nv + j] = first[i, j]
    pin_terms = iv[I_TERMS_KIND] == K_PIN
    for i in range(nv):
        acc = 0.0
        for j in range(nv):
            ws[h + i * nv + j] = third[i, j]
            acc += third[i, j] * second[j]
        ws[g + i] = -acc if pin_terms else second[i]  # g = −M⁻¹ nle
    return _advance(ws, iv)


@jit
def after_fd(ws, iv, a):
    """Resume after Python computed the true acceleration of the requested stage."""
    nv = iv[I_NV]
    start = iv[O_ACC] + iv[I_STAGE] * nv
    for i in range(nv):
        ws[start + i] = a[i]
    return _advance(ws, iv)


@jit
def resume(ws, iv):
    """Resume after Python handled a request that leaves its results in ``ws``."""
    return _advance(ws, iv)


# --------------------------------------------------------------------------------------------
# The Python side of the loop


def _check_vector(name: str, x: object, nv: int) -> FloatArray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (nv,):
        raise StateError(
            f"{name} must have {nv} entries (one per controlled joint), got {arr.size}"
        )
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} must be finite, got {arr.tolist()}")
    return arr


class _Layout:
    """Regions of the float workspace, allocated in order."""

    def __init__(self) -> None:
        self.size = 0
        self.offsets: dict[int, int] = {}

    def add(self, slot: int, size: int) -> None:
        self.offsets[slot] = self.size
        self.size += int(size)


class _LoopModel:
    """The nominal model as the loop shows a Python controller: ``terms`` at the measured
    state returns the terms the loop already computed there; anything else is the model's."""

    def __init__(self, model: ControlModel, io: IOBuffer) -> None:
        self._model = model
        self._io = io

    @property
    def nv(self) -> int:
        return self._model.nv

    def terms(self, q: FloatArray, v: FloatArray) -> NominalTerms:
        io = self._io
        q_arr = np.asarray(q, dtype=float)
        v_arr = np.asarray(v, dtype=float)
        if (
            q_arr.shape == io.q.shape
            and v_arr.shape == io.v.shape
            and np.array_equal(q_arr, io.q)
            and np.array_equal(v_arr, io.v)
        ):
            return NominalTerms(g=io.g.copy(), h=io.h.copy(), h_inv=io.h_inv.copy())
        return self._model.terms(q, v)

    def __getattr__(self, name: str):
        return getattr(self._model, name)


def _kind_of_terms(model: ControlModel) -> int:
    if type(model) is Robot and type(model).terms is Robot.terms:
        return K_PIN
    if type(model) is Pendulum:
        return K_PENDULUM
    return K_PYTHON


def _kind_of_dynamics(plant: Plant) -> int:
    if type(plant) is PerturbedRobot:
        return K_PIN
    if type(plant) is Pendulum:
        return K_PENDULUM
    return K_PYTHON


def _tables(body: object) -> tuple[np.ndarray, ...]:
    names = ("_simple_q", "_simple_v", "_cont_q", "_cont_v")
    return tuple(np.asarray(getattr(body, n), dtype=np.int64) for n in names)


def _sampler(signal: object) -> Callable[[FloatArray], FloatArray]:
    """Values of τ_d (or the q part of a trajectory) at many times, (m, nv)."""
    if getattr(signal, "is_zero", False):
        nv = signal.nv  # type: ignore[attr-defined]
        return lambda t: np.zeros((t.size, nv))
    many = getattr(signal, "sample_many", None)
    if many is not None:
        return lambda t: np.asarray(many(t)[0], dtype=float)
    value = signal.value  # type: ignore[attr-defined]
    return lambda t: np.array([np.asarray(value(float(x)), dtype=float) for x in t])


def _reference_sampler(reference: Reference) -> Callable[[FloatArray], tuple]:
    many = getattr(reference, "sample_many", None)
    if many is not None:
        return many

    def loop(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        samples = [reference.sample(float(x)) for x in t]
        return tuple(np.array([getattr(s, f) for s in samples], dtype=float) for f in "qva")

    return loop


def _python_terms(terms: NominalTerms, nv: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(h⁻¹, g, h) of a model's terms as the kernel takes them."""
    return (
        np.ascontiguousarray(terms.h_inv, dtype=float).reshape(nv, nv),
        np.ascontiguousarray(terms.g, dtype=float).reshape(nv),
        np.ascontiguousarray(terms.h, dtype=float).reshape(nv, nv),
    )


#: h·rate that ``substeps = "auto"`` keeps for the plant's fastest friction mode (RK4's
#: real-axis stability limit is 2.785: the margin covers states off the sampled path).
AUTO_STEP_RATE = 1.0
#: Most RK4 steps per period ``substeps = "auto"`` takes before it refuses the plant.
MAX_AUTO_SUBSTEPS = 1000
#: Configurations sampled along the reference by :func:`auto_substeps`.
AUTO_SAMPLES = 64


def auto_substeps(
    plant: Plant, reference: Reference, q0: FloatArray, options: SimulationOptions
) -> tuple[int, float]:
    """RK4 steps per control period for ``substeps = "auto"``, and the rate they resolve [1/s].

    The stiff part of a robot plant is its dissipation: viscous plus smoothed Coulomb friction
    damp q̇ near zero speed at the rate λ_max(M⁻¹·diag(viscous + coulomb/ε))
    (:meth:`~ftsmc_pin.robot.PerturbedRobot.friction_rate`), which reaches 10⁴ s⁻¹ on a light
    wrist. The rate is evaluated at q(0) and at :data:`AUTO_SAMPLES` configurations of the
    reference over the run; the step h = dt/substeps keeps h·rate ≤ :data:`AUTO_STEP_RATE`.
    A plant without ``friction_rate`` (the pendulum, a user's plant) gets 1 step.

    Raises:
        InvalidParameter: the rate is infinite (Coulomb friction with exact sign, ε = 0) or
            needs more than :data:`MAX_AUTO_SUBSTEPS` steps; give ``substeps`` explicitly.
    """
    rate_of = getattr(plant, "friction_rate", None)
    if rate_of is None or not getattr(plant, "_has_friction", True):
        return 1, 0.0
    times = np.linspace(0.0, options.duration, AUTO_SAMPLES)
    many = getattr(reference, "sample_many", None)
    if many is not None:
        path = np.asarray(many(times)[0], dtype=float)
    else:
        path = np.array([reference.sample(float(t)).q for t in times], dtype=float)
    rate = max(float(rate_of(q)) for q in (q0, *path))
    if not math.isfinite(rate):
        raise InvalidParameter(
            "substeps",
            "auto",
            "the plant's Coulomb friction uses the exact sign (ε = 0), an "
            "infinitely stiff term: give coulomb_smoothing > 0 or an explicit substeps",
        )
    need = max(1, math.ceil(options.dt * rate / AUTO_STEP_RATE))
    if need > MAX_AUTO_SUBSTEPS:
        raise InvalidParameter(
            "substeps",
            "auto",
            f"the plant's friction damps at {rate:.3g} 1/s, which needs "
            f"{need} RK4 steps per {options.dt:g} s period (more than {MAX_AUTO_SUBSTEPS}): "
            "the friction is not physical for links this light; reduce it or give substeps",
        )
    return need, rate


def log_bytes(nv: int, samples: int) -> int:
    """Memory of a run's log [bytes]: every logged sample holds t and 13 vectors of nv."""
    return 8 * samples * ((len(ARRAY_FIELDS) - 1) * nv + 1)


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
        options: timing, noise, saturation.
        disturbance: external torque τ_d(t) with a ``value(t) -> (nv,)`` method [N·m];
            None = zero.
        progress: optional progress callback.
        scenario: scenario name stored in the result.
        joint_names: joint names stored in the result.

    Returns:
        The :class:`~ftsmc_pin.result.Result`; ``status`` is ``"completed"``, ``"diverged"``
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
    q = _check_vector("initial q", q0, nv).copy()
    v = _check_vector("initial v", v0, nv).copy()
    tau_d_signal = disturbance if disturbance is not None else _ZeroSignal(nv)
    if options.torque_limit is None:
        limit = None
    else:
        limit = np.broadcast_to(np.asarray(options.torque_limit, dtype=float), (nv,)).copy()
    if options.substeps == "auto":
        sub, rate = auto_substeps(plant, reference, q, options)
        extra = {**options.extra, "substeps_auto": True, "plant_friction_rate": rate}
        options = replace(options, substeps=sub, extra=extra)
    return _Loop(plant, model, controller, reference, tau_d_signal, q, v, options, limit).run(
        progress, scenario, tuple(joint_names)
    )


class _Loop:
    """Buffers of one run and the Python side of its loop (module docstring)."""

    def __init__(
        self,
        plant: Plant,
        model: ControlModel,
        controller: Controller,
        reference: Reference,
        tau_d_signal: object,
        q: FloatArray,
        v: FloatArray,
        options: SimulationOptions,
        limit: FloatArray | None,
    ) -> None:
        nv = plant.nv
        self.plant, self.model, self.controller = plant, model, controller
        self.options = options
        self.limit = limit
        self.terms_kind = _kind_of_terms(model)
        self.fd_kind = _kind_of_dynamics(plant)
        if self.terms_kind == K_PIN and self.fd_kind == K_PIN:
            if model.model.nq != plant.model.nq:  # type: ignore[attr-defined]
                self.terms_kind = K_PYTHON
        pin_body = plant if self.fd_kind == K_PIN else model if self.terms_kind == K_PIN else None
        nq = pin_body.model.nq if pin_body is not None else nv  # type: ignore[attr-defined]
        tables = _tables(pin_body) if pin_body is not None else (np.arange(nv),) * 2 + (
            np.zeros(0, dtype=np.int64),
        ) * 2  # fmt: skip
        sub = options.substeps
        n = options.n_steps
        rows = options.n_logged
        self.streams = options.log_every > 1  # a full log holds the metrics already
        chunk = min(CHUNK, n + 1)
        layout = _Layout()
        for slot, size in (
            (O_IO, IOBuffer.size(nv)), (O_Q, nv), (O_V, nv), (O_QS, nv), (O_VS, nv),
            (O_U, nv), (O_U_HELD, nv), (O_QREQ, max(nq, nv)), (O_VREQ, nv), (O_ACC, 4 * nv),
            (O_TAU, nv), (O_TAU_CMD, nv), (O_A_PREV, nv), (O_LIMIT, nv), (O_VISCOUS, nv),
            (O_COULOMB, nv),
            (O_TRUE_G, nv), (O_TRUE_H, nv * nv), (O_PEND, 5), (O_SCALARS, 4),
            (O_REF, chunk * 3 * nv), (O_TD, chunk * (2 * sub + 1) * nv),
            (O_NOISE, chunk * 2 * nv), (O_LOG_T, rows), (O_LOG, 13 * rows * nv),
            (O_STATS, streaming.block_size(nv, n + 1) if self.streams else 0),
        ):  # fmt: skip
            layout.add(slot, size)
        self.ws = ws = np.empty(layout.size)
        ws[: layout.offsets[O_LOG_T]] = 0.0
        iv = np.zeros(I_TABLES + sum(t.size for t in tables), dtype=np.int64)
        self.iv = iv
        for slot, offset in layout.offsets.items():
            iv[slot] = offset
        friction = isinstance(plant, PerturbedRobot) and bool(plant._has_friction)
        iv[I_NV], iv[I_NQ], iv[I_N], iv[I_SUB] = nv, nq, n, sub
        iv[I_TERMS_KIND], iv[I_FD_KIND] = self.terms_kind, self.fd_kind
        iv[I_NOISY] = options.noise_q > 0 or options.noise_v > 0
        iv[I_ACCELEROMETER] = options.accelerometer
        iv[I_LIMITED] = limit is not None
        iv[I_GAIN_CHECK] = options.input_gain_floor is not None
        iv[I_LOG_EVERY], iv[I_PROGRESS_EVERY] = options.log_every, options.progress_every
        iv[I_FRICTION] = friction
        iv[I_STREAM] = self.streams
        if self.streams:
            streaming.initialize(
                self._view(O_STATS, streaming.block_size(nv, n + 1)), nv, n + 1,
                0.5 * options.duration, float(getattr(controller, "t_obs", None) or 0.0),
                options.band, options.observer_band,
            )  # fmt: skip
        iv[I_N_SIMPLE], iv[I_N_CONT] = tables[0].size, tables[2].size
        iv[I_CHUNK] = chunk
        iv[I_CHUNK0] = -chunk  # nothing sampled yet
        iv[I_PHASE] = P_START
        iv[I_TABLES:] = np.concatenate(tables)
        self._view(O_Q, nv)[:] = q
        self._view(O_V, nv)[:] = v
        if limit is not None:
            self._view(O_LIMIT, nv)[:] = limit
        if friction:
            self._view(O_VISCOUS, nv)[:] = plant.viscous_friction  # type: ignore[attr-defined]
            self._view(O_COULOMB, nv)[:] = plant.coulomb_friction  # type: ignore[attr-defined]
        pendulum = plant if self.fd_kind == K_PENDULUM else model
        if isinstance(pendulum, Pendulum):
            self._view(O_PEND, 5)[:] = pendulum.constants
        scalars = self._view(O_SCALARS, 4)
        scalars[W_DT] = options.dt
        scalars[W_H] = options.dt / sub
        scalars[W_BLOWUP] = options.blowup
        scalars[W_SMOOTHING] = getattr(plant, "coulomb_smoothing", 0.0)
        self.io = IOBuffer(nv, self._view(O_IO, IOBuffer.size(nv)))
        self.sample_reference = _reference_sampler(reference)
        self.sample_tau_d = _sampler(tau_d_signal)
        self.rng = np.random.default_rng(options.seed)
        self.low_gain_times: list[float] = []

    def _view(self, slot: int, size: int) -> FloatArray:
        start = int(self.iv[slot])
        return self.ws[start : start + size]

    def _refill(self) -> None:
        """Sample the reference, τ_d and the noise for the next chunk of periods."""
        iv, nv, opts = self.iv, int(self.iv[I_NV]), self.options
        k0 = int(iv[I_CHUNK0] + iv[I_CHUNK]) if iv[I_CHUNK0] >= 0 else 0
        k0 = max(k0, int(iv[I_K]))
        m = min(int(iv[I_CHUNK]), int(iv[I_N]) + 1 - k0)
        sub = int(iv[I_SUB])
        times = (k0 + np.arange(m)) * opts.dt
        q_des, v_des, a_des = self.sample_reference(times)
        ref = self._view(O_REF, int(iv[I_CHUNK]) * 3 * nv).reshape(-1, 3, nv)
        ref[:m, 0], ref[:m, 1], ref[:m, 2] = q_des, v_des, a_des
        width = 2 * sub + 1
        half = 0.5 * opts.dt / sub
        stage_times = (times[:, None] + np.arange(width)[None, :] * half).reshape(-1)
        td = self._view(O_TD, int(iv[I_CHUNK]) * width * nv).reshape(-1, nv)
        td[: m * width] = self.sample_tau_d(stage_times).reshape(m * width, nv)
        if iv[I_NOISY]:
            noise = self._view(O_NOISE, int(iv[I_CHUNK]) * 2 * nv).reshape(-1, 2, nv)
            noise[:m, 0] = self.rng.normal(0.0, opts.noise_q, (m, nv))
            noise[:m, 1] = self.rng.normal(0.0, opts.noise_v, (m, nv))
        iv[I_CHUNK0] = k0

    def _python_control(self) -> None:
        """A controller that is not a compiled law: ``update()`` on copies of the io."""
        io, ctrl = self.io, self.controller
        meas = Measurement(
            t=float(io.array[0]),
            q=io.q.copy(),
            v=io.v.copy(),
            tau_applied=io.tau_applied.copy(),
            a=io.a_meas.copy() if self.options.accelerometer else None,
        )
        ref = ReferenceSample(q=io.q_des.copy(), v=io.v_des.copy(), a=io.a_des.copy())
        tau = np.asarray(ctrl.update(meas, ref, self._loop_model), dtype=float)
        if tau.shape != (ctrl.nv,):
            raise StateError(
                f"{type(ctrl).__name__}.update returned a torque of shape {tau.shape}; it must "
                f"return one value per joint, shape ({ctrl.nv},)"
            )
        io.tau[:] = tau
        sig = ctrl.signals
        io.s[:], io.d_hat[:], io.obs_error[:] = sig.s, sig.d_hat, sig.obs_error

    def _python_dynamics(self, q: FloatArray, v: FloatArray, u: FloatArray) -> FloatArray:
        """A plant's ``forward_dynamics`` at a requested stage; NaN where it refuses the
        stage (a StateError for a non-finite input: the run then ends 'diverged')."""
        nv = v.size
        try:
            a = self.plant.forward_dynamics(q[:nv].copy(), v.copy(), u.copy())
        except StateError:
            return np.full(nv, np.nan)
        return np.ascontiguousarray(a, dtype=float).reshape(nv)

    def _check_gain(self) -> None:
        h = self.io.h
        if h.shape == (1, 1):
            gain = abs(float(h[0, 0]))
        else:
            gain = float(np.min(np.abs(np.linalg.eigvals(h))))
        if gain < self.options.input_gain_floor:  # type: ignore[operator]
            self.low_gain_times.append(float(self.io.array[0]))

    def run(self, progress: ProgressCallback | None, scenario: str, joint_names: tuple) -> Result:
        ws, iv, ctrl, opts = self.ws, self.iv, self.controller, self.options
        nv, n = int(iv[I_NV]), int(iv[I_N])
        compiled = isinstance(ctrl, CompiledController) and ctrl.runs_compiled()
        law = type(ctrl).law if compiled else None
        self._loop_model = _LoopModel(self.model, self.io)
        pm = getattr(self.plant, "model", None)
        pd = getattr(self.plant, "data", None)
        nm = getattr(self.model, "model", None)
        nd = getattr(self.model, "data", None)
        aba, crba, nle = pin.aba, pin.crba, pin.nonLinearEffects
        decompose, minv = pin.cholesky.decompose, pin.cholesky.computeMinv
        qreq = self._view(O_QREQ, int(iv[I_NQ]))
        vreq = self._view(O_VREQ, nv)
        ureq = self._view(O_U, nv)
        io_array = self.io.array
        fd_pin = self.fd_kind == K_PIN
        terms_pin = self.terms_kind == K_PIN
        model = self.model
        ctrl.reset()
        timer = self._warm_up(law)
        status, message = "completed", ""
        start = time.perf_counter()
        with np.errstate(all="ignore"):
            try:
                self._refill()
                code = resume(ws, iv)
                # The requests by frequency: four dynamics, one terms, one control per period.
                fd, terms_req, control, gain = R_FD, R_TERMS, R_CONTROL, R_GAIN
                law_params, law_state = (
                    getattr(ctrl, "law_params", None),
                    getattr(ctrl, "law_state", None),
                )
                while True:
                    if code == fd:
                        if fd_pin:
                            code = after_fd(ws, iv, aba(pm, pd, qreq, vreq, ureq))
                        else:
                            code = after_fd(ws, iv, self._python_dynamics(qreq, vreq, ureq))
                    elif code == terms_req:
                        if terms_pin:
                            mass = crba(nm, nd, qreq)
                            bias = nle(nm, nd, qreq, vreq)
                            decompose(nm, nd)
                            code = after_terms(ws, iv, mass, bias, minv(nm, nd))
                        else:
                            terms = model.terms(qreq[:nv].copy(), vreq.copy())
                            code = after_terms(ws, iv, *_python_terms(terms, nv))
                    elif code == control or code == gain:
                        if code == gain:
                            self._check_gain()
                        try:
                            if law is not None:
                                failed = law(law_params, law_state, io_array)
                                if failed:
                                    raise StateError(ctrl.error_message(failed))
                            else:
                                self._python_control()
                        except StateError as error:
                            k = int(iv[I_K])
                            if k == 0:  # the first update: a bad input, not a divergence
                                raise
                            status = "diverged"  # e.g. G(x) overflowed: keep the run so far
                            message = f"the controller stopped at t = {k * opts.dt:.4f} s: {error}"
                            break
                        code = resume(ws, iv)
                    elif code == R_PROGRESS:
                        if progress is not None:
                            progress(int(iv[I_K]), n)
                        code = resume(ws, iv)
                    elif code == R_REFILL:
                        self._refill()
                        code = resume(ws, iv)
                    else:  # R_DONE
                        break
            except KeyboardInterrupt:
                status = "interrupted"
                message = f"interrupted by the user at t = {int(iv[I_K]) * opts.dt:.4f} s"
        wall = time.perf_counter() - start
        if status == "completed":
            status, message = self._final_status()
        if compiled:
            io = self.io
            ctrl.signals.s, ctrl.signals.d_hat = io.s.copy(), io.d_hat.copy()
            ctrl.signals.obs_error = io.obs_error.copy()
        keep = int(iv[I_ROW])
        if progress is not None:
            last = int(iv[I_K])
            progress(n if status == "completed" else min(last, n), n)
        return self._result(keep, status, message, wall, timer, scenario, joint_names)

    def _warm_up(self, law: Callable[..., int] | None) -> CompileTimer:
        """Compile (or load from the cache) every kernel the run calls, with the types of the
        run, timing it; nothing of the run is changed."""
        timer = CompileTimer()
        nv = int(self.iv[I_NV])
        idle = self.iv.copy()
        idle[I_PHASE] = P_IDLE
        scratch = self.ws.copy() if self.ws.size < 1 << 16 else self.ws[: int(idle[O_LOG_T])].copy()
        timer.first_call(resume, scratch, idle)
        timer.first_call(after_fd, scratch, idle, np.zeros(nv))
        if self.terms_kind == K_PIN:
            m, d = self.model.model, self.model.data  # type: ignore[attr-defined]
            q = pin.neutral(m)
            mass = pin.crba(m, d, q)
            bias = pin.nonLinearEffects(m, d, q, np.zeros(nv))
            pin.cholesky.decompose(m, d)
            timer.first_call(after_terms, scratch, idle, mass, bias, pin.cholesky.computeMinv(m, d))
        else:
            eye = np.eye(nv)
            timer.first_call(after_terms, scratch, idle, eye, np.zeros(nv), eye)
        if law is not None:
            ctrl = self.controller
            io = np.zeros(IOBuffer.size(nv))
            timer.first_call(law, ctrl.law_params, ctrl.law_state.copy(), io)
        return timer

    def _final_status(self) -> tuple[str, str]:
        iv, opts = self.iv, self.options
        code = int(iv[I_STATUS])
        t = int(iv[I_STATUS_K]) * opts.dt
        if code == S_COMPLETED:
            return "completed", ""
        if code == S_BAD_TERMS:
            where = "the initial state" if iv[I_STATUS_K] == 0 else f"t = {t:.4f} s"
            text = (
                f"the nominal model's g(x), h(x) or h(x)⁻¹ is not finite at {where} (NaN or "
                "inf in the measured state or the model)"
            )
            if iv[I_STATUS_K] == 0:
                raise StateError(text + "; check the initial state and the model")
            return "diverged", f"the controller stopped at t = {t:.4f} s: {text}"
        if code == S_BAD_COMMAND:
            return "diverged", f"non-finite torque or acceleration at t = {t:.4f} s"
        if code == S_NAN_STATE:
            return "diverged", f"state became NaN/inf during the period after t = {t:.4f} s"
        if code == S_BLOWUP:
            q = self._view(O_Q, int(iv[I_NV]))
            v = self._view(O_V, int(iv[I_NV]))
            return "diverged", (
                f"blow-up after t = {t:.4f} s: |state| exceeded {opts.blowup:g} "
                f"(max |q| = {np.max(np.abs(q)):.3g} rad, max |v| = {np.max(np.abs(v)):.3g} rad/s)"
            )
        return "interrupted", "the loop stopped before its end"

    def _result(
        self, keep: int, status: str, message: str, wall: float, timer: CompileTimer,
        scenario: str, joint_names: tuple,
    ) -> Result:  # fmt: skip
        iv, opts, ctrl = self.iv, self.options, self.controller
        nv = int(iv[I_NV])
        rows = opts.n_logged
        t_log = self._view(O_LOG_T, rows)
        log = self._view(O_LOG, 13 * rows * nv).reshape(13, rows, nv)
        meta = {
            "t_obs": getattr(ctrl, "t_obs", None),
            "controller_label": getattr(ctrl, "label", ctrl.name),
            "duration": opts.duration,
            "substeps": opts.substeps,
            "torque_limit": None if self.limit is None else self.limit.tolist(),
            "noise_q": opts.noise_q,
            "noise_v": opts.noise_v,
            "accelerometer": opts.accelerometer,
            "log_every": opts.log_every,
            "compiled_law": isinstance(ctrl, CompiledController) and ctrl.runs_compiled(),
            "compile_seconds": round(timer.seconds, 3),
        }
        if self.streams:
            block = self._view(O_STATS, streaming.block_size(nv, opts.n_steps + 1))
            meta["full_rate"] = streaming.finish(block, nv, opts.dt)
        if opts.input_gain_floor is not None:
            meta["input_gain_floor"] = opts.input_gain_floor
            meta["assumption1_violation_times"] = self.low_gain_times
        meta.update(opts.extra)
        return Result(
            t=t_log[:keep].copy(),
            **{name: log[i, :keep].copy() for i, name in enumerate(_LOGGED)},
            controller=ctrl.name,
            scenario=scenario,
            joint_names=joint_names,
            dt=opts.dt,
            status=status,
            message=message,
            wall_time=wall,
            meta=meta,
        )
