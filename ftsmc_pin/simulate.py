"""Sampled-data closed-loop simulation, as on a real robot.

Every control period ``dt`` the controller reads the measured state (optionally noisy), its
torque is saturated and held (zero-order hold) while the true plant plus the external torque
τ_d(t) is integrated by fixed-step RK4 (``substeps`` steps per period; one step of 1 ms is the
paper's setting). The simulator owns time, hold, integration, noise, saturation, the NaN and
blow-up guard and logging; it knows nothing of the paper's mathematics.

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
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ._jit import CompileTimer, jit
from .controllers.base import CompiledController, Controller, IOBuffer, io_inputs, io_outputs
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
        substeps: RK4 steps per control period (1 = the paper's fixed 1 ms step).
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
            runs at every period).
        extra: facts copied into ``Result.meta``.
    """

    duration: float
    dt: float = 1e-3
    substeps: int = 1
    torque_limit: float | tuple[float, ...] | None = None
    noise_q: float = 0.0
    noise_v: float = 0.0
    seed: int = 0
    accelerometer: bool = False
    blowup: float = 1e6
    input_gain_floor: float | None = None
    progress_every: int = 200
    log_every: int = 1
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise InvalidParameter("duration", self.duration, "must be a finite time > 0 s")
        if not (self.dt > 0 and self.dt <= self.duration):
            raise InvalidParameter(
                "dt", self.dt, f"the control period must be > 0 and <= duration ({self.duration} s)"
            )
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise InvalidParameter("substeps", self.substeps, "must be an integer >= 1")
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
 O_SCALARS,
 I_TABLES) = range(49)  # fmt: skip
# ws scalars (at O_SCALARS): dt, RK4 step h, blow-up bound, Coulomb smoothing.
W_DT, W_H, W_BLOWUP, W_SMOOTHING = range(4)
#: Logged fields after t, in the order of :data:`ftsmc_pin.result.ARRAY_FIELDS`.
_LOGGED = ARRAY_FIELDS[1:]
L_Q, L_V, L_Q_DES, L_V_DES, L_A_DES, L_TAU, L_TAU_CMD, L_TAU_D, L_A, L_S, L_D_HAT, L_D_TRUE, \
    L_OBS = range(13)  # fmt: skip


@jit
def _configuration(q, out, iv):
    """Pinocchio configuration of joint coordinates ``q``: angles of continuous joints become
    (cos, sin); other joints are copied (index tables at ``iv[I_TABLES:]``)."""
    ns = iv[I_N_SIMPLE]
    nc = iv[I_N_CONT]
    base = I_TABLES
    for j in range(ns):
        out[iv[base + j]] = q[iv[base + ns + j]]
    base += 2 * ns
    for j in range(nc):
        angle = q[iv[base + nc + j]]
        out[iv[base + j]] = math.cos(angle)
        out[iv[base + j] + 1] = math.sin(angle)


@jit
def _copy(src, dst):
    """dst[i] = src[i] for the entries of ``src`` (a loop: no shape-check machinery to
    compile)."""
    for i in range(src.size):
        dst[i] = src[i]


@jit
def _finite(x):
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@jit
def _log(ws, iv):
    """The logging view (13, rows, nv) and the time column."""
    nv = iv[I_NV]
    rows = iv[I_N] // iv[I_LOG_EVERY] + 1
    log = ws[iv[O_LOG] : iv[O_LOG] + 13 * rows * nv].reshape((13, rows, nv))
    return ws[iv[O_LOG_T] : iv[O_LOG_T] + rows], log


@jit
def _slot(ws, iv, which):
    return ws[iv[which] : iv[which] + iv[I_NV]]


@jit
def _tau_d(ws, iv, half_steps):
    """τ_d at t_k + half_steps·h/2 (sampled in the chunk)."""
    nv = iv[I_NV]
    width = 2 * iv[I_SUB] + 1
    row = (iv[I_K] - iv[I_CHUNK0]) * width + half_steps
    start = iv[O_TD] + row * nv
    return ws[start : start + nv]


@jit
def _pendulum_terms(q, v, c, g, h, h_inv):
    g[0] = pendulum_drift(q[0], v[0], c)
    h[0, 0] = pendulum_input_gain(q[0], c)
    h_inv[0, 0] = 1.0 / h[0, 0]


@jit
def _request_fd(ws, iv, q, v, u):
    """Ask for (or compute) the true acceleration at (q, v) under the torque u (+ friction)."""
    nv = iv[I_NV]
    ureq = _slot(ws, iv, O_U)
    if iv[I_FRICTION]:
        s = ws[iv[O_SCALARS] + W_SMOOTHING]
        add_friction(u, v, _slot(ws, iv, O_VISCOUS), _slot(ws, iv, O_COULOMB), s, ureq)
    else:
        _copy(u, ureq)
    vreq = _slot(ws, iv, O_VREQ)
    _copy(v, vreq)
    qreq = ws[iv[O_QREQ] : iv[O_QREQ] + iv[I_NQ]]
    if iv[I_FD_KIND] == K_PIN:
        _configuration(q, qreq, iv)
    else:
        _copy(q, qreq)
    if iv[I_FD_KIND] == K_PENDULUM:
        acc = ws[iv[O_ACC] : iv[O_ACC] + 4 * nv]
        c = ws[iv[O_PEND] : iv[O_PEND] + 5]
        acc[iv[I_STAGE] * nv] = pendulum_forward_dynamics(q[0], v[0], ureq[0], c)
        return False
    return True


@jit
def _request_terms(ws, iv, q, v):
    """Ask for (or compute) the nominal terms at (q, v) into the io array."""
    nv = iv[I_NV]
    qreq = ws[iv[O_QREQ] : iv[O_QREQ] + iv[I_NQ]]
    vreq = _slot(ws, iv, O_VREQ)
    _copy(v, vreq)
    if iv[I_TERMS_KIND] == K_PIN:
        _configuration(q, qreq, iv)
        return True
    _copy(q, qreq)
    if iv[I_TERMS_KIND] == K_PYTHON:
        return True
    io = ws[iv[O_IO] :]
    qq, vv, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    c = ws[iv[O_PEND] : iv[O_PEND] + 5]
    if iv[I_PHASE] == P_TRUE_TERMS:
        g = _slot(ws, iv, O_TRUE_G)
        h = ws[iv[O_TRUE_H] : iv[O_TRUE_H] + nv * nv].reshape((nv, nv))
        _pendulum_terms(q, v, c, g, h, np.empty((1, 1)))
    else:
        _pendulum_terms(q, v, c, g, h, h_inv)
    return False


@jit
def _store_terms(ws, iv, m, second, third):
    """Keep the terms Python computed: (M, nle, M⁻¹) from Pinocchio or (h⁻¹, g, h) from a
    model; at the true state only g and h are kept."""
    nv = iv[I_NV]
    io = ws[iv[O_IO] :]
    qq, vv, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    if iv[I_PHASE] == P_TRUE_TERMS:
        g = _slot(ws, iv, O_TRUE_G)
        h = ws[iv[O_TRUE_H] : iv[O_TRUE_H] + nv * nv].reshape((nv, nv))
    else:
        for i in range(nv):
            for j in range(nv):
                h_inv[i, j] = m[i, j]
    for i in range(nv):
        for j in range(nv):
            h[i, j] = third[i, j]
    if iv[I_TERMS_KIND] == K_PIN:
        for i in range(nv):  # g = −M⁻¹ nle
            acc = 0.0
            for j in range(nv):
                acc += third[i, j] * second[j]
            g[i] = -acc
    else:
        for i in range(nv):
            g[i] = second[i]


@jit
def _log_row(ws, iv):
    """Write the period's row: state, reference, torques, acceleration, signals, D_a."""
    nv = iv[I_NV]
    k = iv[I_K]
    t_log, log = _log(ws, iv)
    row = iv[I_ROW]
    io = ws[iv[O_IO] :]
    qq, vv, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau_out, s, d_hat, obs_error = io_outputs(io, nv)
    if iv[I_NOISY]:
        g = _slot(ws, iv, O_TRUE_G)
        h = ws[iv[O_TRUE_H] : iv[O_TRUE_H] + nv * nv].reshape((nv, nv))
    q = _slot(ws, iv, O_Q)
    v = _slot(ws, iv, O_V)
    tau = _slot(ws, iv, O_TAU)
    a = ws[iv[O_ACC] : iv[O_ACC] + nv]
    tau_d = _tau_d(ws, iv, 0)
    t_log[row] = k * ws[iv[O_SCALARS] + W_DT]
    for i in range(nv):
        log[L_Q, row, i] = q[i]
        log[L_V, row, i] = v[i]
        log[L_Q_DES, row, i] = q_des[i]
        log[L_V_DES, row, i] = v_des[i]
        log[L_A_DES, row, i] = a_des[i]
        log[L_TAU, row, i] = tau[i]
        log[L_TAU_CMD, row, i] = ws[iv[O_TAU_CMD] + i]
        log[L_TAU_D, row, i] = tau_d[i]
        log[L_A, row, i] = a[i]
        log[L_S, row, i] = s[i]
        log[L_D_HAT, row, i] = d_hat[i]
        log[L_OBS, row, i] = obs_error[i]
        hu = 0.0
        for j in range(nv):
            hu += h[i, j] * tau[j]
        log[L_D_TRUE, row, i] = a[i] - g[i] - hu
    iv[I_ROW] = row + 1


@jit
def _stop(iv, status):
    iv[I_STATUS] = status
    iv[I_STATUS_K] = iv[I_K]
    return R_DONE


@jit
def _advance(ws, iv):
    """Run the loop until it needs Python (returns the request) or ends (:data:`R_DONE`)."""
    nv = iv[I_NV]
    n = iv[I_N]
    io = ws[iv[O_IO] :]
    qq, vv, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau_out, s_out, d_hat_out, obs_out = io_outputs(io, nv)
    q = _slot(ws, iv, O_Q)
    v = _slot(ws, iv, O_V)
    qs = _slot(ws, iv, O_QS)
    vs = _slot(ws, iv, O_VS)
    acc = ws[iv[O_ACC] : iv[O_ACC] + 4 * nv]
    tau = _slot(ws, iv, O_TAU)
    tau_cmd = _slot(ws, iv, O_TAU_CMD)
    u = np.empty(nv)
    dt = ws[iv[O_SCALARS] + W_DT]
    hstep = ws[iv[O_SCALARS] + W_H]
    half = 0.5 * hstep
    sixth = hstep / 6.0
    while True:
        phase = iv[I_PHASE]
        if phase == P_IDLE:  # compile or load the kernels without running anything
            return R_DONE
        if phase == P_START:
            if iv[I_ACCELEROMETER]:
                iv[I_PHASE] = P_ACCEL0
                iv[I_STAGE] = 0
                if _request_fd(ws, iv, q, v, _tau_d(ws, iv, 0)):
                    return R_FD
                continue
            iv[I_PHASE] = P_MEASURE
        elif phase == P_ACCEL0 or phase == P_ACCEL:
            for i in range(nv):
                ws[iv[O_A_PREV] + i] = acc[i]
            if phase == P_ACCEL:
                iv[I_K] += 1
            iv[I_PHASE] = P_MEASURE
            if phase == P_ACCEL and iv[I_K] % iv[I_PROGRESS_EVERY] == 0:
                return R_PROGRESS
        elif phase == P_MEASURE:
            k = iv[I_K]
            if k >= iv[I_CHUNK0] + iv[I_CHUNK]:
                return R_REFILL
            io[0] = k * dt
            row = k - iv[I_CHUNK0]
            ref = ws[iv[O_REF] + row * 3 * nv : iv[O_REF] + (row + 1) * 3 * nv]
            noise = ws[iv[O_NOISE] + row * 2 * nv : iv[O_NOISE] + (row + 1) * 2 * nv]
            for i in range(nv):
                q_des[i] = ref[i]
                v_des[i] = ref[nv + i]
                a_des[i] = ref[2 * nv + i]
                if iv[I_NOISY]:
                    qq[i] = q[i] + noise[i]
                    vv[i] = v[i] + noise[nv + i]
                else:
                    qq[i] = q[i]
                    vv[i] = v[i]
                if k == 0:
                    tau_applied[i] = 0.0
                else:
                    tau_applied[i] = tau[i]
                if iv[I_ACCELEROMETER]:
                    a_meas[i] = ws[iv[O_A_PREV] + i]
                else:
                    a_meas[i] = np.nan
            io[1] = 1.0 if iv[I_ACCELEROMETER] else 0.0
            iv[I_PHASE] = P_TERMS
            if _request_terms(ws, iv, qq, vv):
                return R_TERMS
        elif phase == P_TERMS:
            ok = _finite(g)
            for i in range(nv):
                for j in range(nv):
                    if not (math.isfinite(h[i, j]) and math.isfinite(h_inv[i, j])):
                        ok = False
            if not ok:
                return _stop(iv, S_BAD_TERMS)
            if iv[I_NOISY]:
                iv[I_PHASE] = P_TRUE_TERMS
                if _request_terms(ws, iv, q, v):
                    return R_TERMS
            else:
                iv[I_PHASE] = P_GAIN
        elif phase == P_TRUE_TERMS:
            iv[I_PHASE] = P_GAIN
        elif phase == P_GAIN:
            iv[I_PHASE] = P_CONTROL
            if iv[I_GAIN_CHECK]:
                return R_GAIN
            return R_CONTROL
        elif phase == P_CONTROL:
            # The controller wrote τ into io: saturate, hold, first RK4 stage.
            for i in range(nv):
                tau_cmd[i] = tau_out[i]
                if iv[I_LIMITED]:
                    lim = ws[iv[O_LIMIT] + i]
                    tau[i] = min(max(tau_out[i], -lim), lim)
                else:
                    tau[i] = tau_out[i]
            tau_d = _tau_d(ws, iv, 0)
            for i in range(nv):
                u[i] = tau[i] + tau_d[i]
            iv[I_SUBSTEP] = 0
            iv[I_STAGE] = 0
            iv[I_PHASE] = P_STAGE
            if not _finite(u):
                for i in range(nv):
                    acc[i] = np.nan
                _log_row(ws, iv)
                return _stop(iv, S_BAD_COMMAND)
            if _request_fd(ws, iv, q, v, u):
                return R_FD
        elif phase == P_STAGE:
            stage = iv[I_STAGE]
            sub = iv[I_SUBSTEP]
            a_stage = acc[stage * nv : (stage + 1) * nv]
            if stage == 0 and sub == 0:  # the acceleration at t_k: log the period
                k = iv[I_K]
                if k % iv[I_LOG_EVERY] == 0 or not (_finite(tau) and _finite(a_stage)):
                    _log_row(ws, iv)
                if not (_finite(tau) and _finite(a_stage)):
                    return _stop(iv, S_BAD_COMMAND)
                if k == n:
                    return _stop(iv, S_COMPLETED)
            a1 = acc[0:nv]
            a2 = acc[nv : 2 * nv]
            a3 = acc[2 * nv : 3 * nv]
            a4 = acc[3 * nv : 4 * nv]
            if stage < 3:
                step = half if stage < 2 else hstep
                base_v = v if stage == 0 else vs
                for i in range(nv):
                    qs_i = q[i] + step * base_v[i]
                    vs[i] = v[i] + step * a_stage[i]
                    qs[i] = qs_i
                iv[I_STAGE] = stage + 1
                tau_d = _tau_d(ws, iv, 2 * sub + (1 if stage < 2 else 2))
                for i in range(nv):
                    u[i] = tau[i] + tau_d[i]
                if _request_fd(ws, iv, qs, vs, u):
                    return R_FD
                continue
            # stage 3 done: combine. The stage states are recomputed from q, v and the
            # accelerations (q2 = q + h/2 v, v2 = v + h/2 a1, ...).
            for i in range(nv):
                v2 = v[i] + half * a1[i]
                v3 = v[i] + half * a2[i]
                v4 = v[i] + hstep * a3[i]
                q[i] = q[i] + sixth * (v[i] + 2.0 * v2 + 2.0 * v3 + v4)
                v[i] = v[i] + sixth * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
            bound = ws[iv[O_SCALARS] + W_BLOWUP]
            if not (_finite(q) and _finite(v)):
                return _stop(iv, S_NAN_STATE)
            for i in range(nv):
                if abs(q[i]) > bound or abs(v[i]) > bound:
                    return _stop(iv, S_BLOWUP)
            sub += 1
            if sub < iv[I_SUB]:
                iv[I_SUBSTEP] = sub
                iv[I_STAGE] = 0
                tau_d = _tau_d(ws, iv, 2 * sub)
                for i in range(nv):
                    u[i] = tau[i] + tau_d[i]
                if _request_fd(ws, iv, q, v, u):
                    return R_FD
                continue
            if iv[I_ACCELEROMETER]:
                iv[I_PHASE] = P_ACCEL
                iv[I_STAGE] = 0
                tau_d = _tau_d(ws, iv, 2 * iv[I_SUB])
                for i in range(nv):
                    u[i] = tau[i] + tau_d[i]
                if _request_fd(ws, iv, q, v, u):
                    return R_FD
                continue
            iv[I_K] += 1
            iv[I_PHASE] = P_MEASURE
            if iv[I_K] % iv[I_PROGRESS_EVERY] == 0:
                return R_PROGRESS


@jit
def after_terms(ws, iv, first, second, third):
    """Resume after Python computed the nominal terms (see :func:`_store_terms`)."""
    _store_terms(ws, iv, first, second, third)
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


def _kind_of_terms(model: ControlModel, plant: Plant) -> int:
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
        self.terms_kind = _kind_of_terms(model, plant)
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
        chunk = min(CHUNK, n + 1)
        layout = _Layout()
        for slot, size in (
            (O_IO, IOBuffer.size(nv)), (O_Q, nv), (O_V, nv), (O_QS, nv), (O_VS, nv),
            (O_U, nv), (O_QREQ, max(nq, nv)), (O_VREQ, nv), (O_ACC, 4 * nv), (O_TAU, nv),
            (O_TAU_CMD, nv), (O_A_PREV, nv), (O_LIMIT, nv), (O_VISCOUS, nv), (O_COULOMB, nv),
            (O_TRUE_G, nv), (O_TRUE_H, nv * nv), (O_PEND, 5), (O_SCALARS, 4),
            (O_REF, chunk * 3 * nv), (O_TD, chunk * (2 * sub + 1) * nv),
            (O_NOISE, chunk * 2 * nv), (O_LOG_T, rows), (O_LOG, 13 * rows * nv),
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
                while True:
                    if code == R_FD:
                        if fd_pin:
                            code = after_fd(ws, iv, aba(pm, pd, qreq, vreq, ureq))
                        else:
                            code = after_fd(ws, iv, self._python_dynamics(qreq, vreq, ureq))
                    elif code == R_TERMS:
                        if terms_pin:
                            mass = crba(nm, nd, qreq)
                            bias = nle(nm, nd, qreq, vreq)
                            decompose(nm, nd)
                            code = after_terms(ws, iv, mass, bias, minv(nm, nd))
                        else:
                            terms = model.terms(qreq[:nv].copy(), vreq.copy())
                            code = after_terms(ws, iv, *_python_terms(terms, nv))
                    elif code == R_CONTROL or code == R_GAIN:
                        if code == R_GAIN:
                            self._check_gain()
                        k = int(iv[I_K])
                        try:
                            if law is not None:
                                failed = law(ctrl.law_params, ctrl.law_state, io_array)
                                if failed:
                                    raise StateError(ctrl.error_message(failed))
                            else:
                                self._python_control()
                        except StateError as error:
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
