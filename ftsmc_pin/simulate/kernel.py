"""The compiled period: a state machine over one float array ``ws`` (every buffer, the sampled
chunk and the log) and one integer array ``iv`` (sizes, switches, offsets into ``ws``, the
loop's counters). :func:`advance` runs it until it needs Python and returns the request;
:func:`store_terms` stores the nominal terms Python computed.

One entry point runs the machine: numba compiles a copy of every function a compiled function
calls into it, so each entry point that called the machine (there were three) compiled it
again. No helper takes a constant argument either (numba compiles one version per literal
value). The kernel calls no control law: the loop calls the law from Python, so that an edit
of a law never recompiles the kernel (:mod:`ftsmc_pin._jit`). Nor does it call the streamed
metrics: it writes each period's row into a table of recent rows, which Python hands to
:func:`ftsmc_pin.streaming.stream_rows` once per chunk of periods (so a run that logs every
period never compiles the streaming code)."""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..controllers.base import (
    IO_A_DES,
    IO_A_MEAS,
    IO_D_HAT,
    IO_G,
    IO_H,
    IO_H_INV,
    IO_HAS_ACCELERATION,
    IO_OBS_ERROR,
    IO_Q,
    IO_Q_DES,
    IO_S,
    IO_TAU,
    IO_TAU_APPLIED,
    IO_TIME,
    IO_V,
    IO_V_DES,
    io_offsets,
)
from ..friction import add_friction
from ..pendulum import drift as pendulum_drift
from ..pendulum import forward_dynamics as pendulum_forward_dynamics
from ..pendulum import input_gain as pendulum_input_gain
from ..result import ARRAY_FIELDS

# --------------------------------------------------------------------------------------------
# The compiled period. The integer array ``iv`` holds the sizes, switches, offsets into the
# float array ``ws`` and the loop's counters; ``ws`` holds every buffer, the sampled chunk and
# the log.

# Requests the kernel returns (what Python must provide before resuming).
R_TERMS, R_FD, R_CONTROL, R_REFILL, R_PROGRESS, R_GAIN, R_DONE = range(7)
# Where the terms / accelerations come from.
K_PIN, K_PYTHON, K_PENDULUM = range(3)
#: A Python plant that advances itself over a control period (MuJoCo's mj_step): the kernel
#: requests its q̈ at t_k (:data:`R_FD`, logged) and then its state at t_k + dt (:data:`R_ADVANCE`).
K_STEPPING = 3
R_ADVANCE = 7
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
 O_VISCOUS, O_COULOMB, O_TRUE_G, O_TRUE_H, O_REF, O_TD, O_NOISE, O_LOG_T, O_LOG, O_PEND_MODEL,
 O_PEND_PLANT, O_SCALARS, O_U_HELD, O_STATS, I_STREAM, O_RECENT_T, O_RECENT, I_RECENT, I_RECENT_K0,
 I_TABLES) = range(57)  # fmt: skip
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
def _request_dynamics(ws, iv, q, v, u):
    """Prepare the request of the true acceleration at the state ``ws[q:]``, ``ws[v:]`` under
    the torque ``ws[u:]`` (the plant's friction is added here). The pendulum's is computed in
    place from the plant's constants (returns False); otherwise Python must compute it from the
    request slots (returns True)."""
    nv = iv[I_NV]
    kind = iv[I_FD_KIND]
    q_req, v_req, u_req = iv[O_QREQ], iv[O_VREQ], iv[O_U]
    for i in range(nv):
        ws[v_req + i] = ws[v + i]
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
    if kind == K_PYTHON or kind == K_STEPPING:
        return True
    c = ws[iv[O_PEND_PLANT] : iv[O_PEND_PLANT] + 5]  # the plant's constants
    ws[iv[O_ACC] + iv[I_STAGE] * nv] = pendulum_forward_dynamics(ws[q], ws[v], ws[u_req], c)
    return False


@jit
def _request_terms(ws, iv, q, v):
    """Prepare the request of the nominal terms at the state ``ws[q:]``, ``ws[v:]``: the
    pendulum's are computed in place from the model's constants (returns False); otherwise
    Python must compute them from the request slots (returns True)."""
    nv = iv[I_NV]
    kind = iv[I_TERMS_KIND]
    q_req, v_req = iv[O_QREQ], iv[O_VREQ]
    for i in range(nv):
        ws[v_req + i] = ws[v + i]
    if kind == K_PIN:
        _configuration(ws, q, q_req, iv)
        return True
    for i in range(nv):
        ws[q_req + i] = ws[q + i]
    if kind == K_PYTHON:
        return True
    c = ws[iv[O_PEND_MODEL] : iv[O_PEND_MODEL] + 5]  # the model's constants
    x1, x2 = ws[q], ws[v]
    h = pendulum_input_gain(x1, c)
    g = pendulum_drift(x1, x2, c)
    if iv[I_PHASE] == P_TRUE_TERMS:
        ws[iv[O_TRUE_G]] = g
        ws[iv[O_TRUE_H]] = h
    else:
        o = io_offsets(nv)
        io = iv[O_IO]
        ws[io + o[IO_G]] = g
        ws[io + o[IO_H]] = h
        ws[io + o[IO_H_INV]] = 1.0 / h
    return False


@jit
def _disturbance_terms(iv):
    """Offsets of the g(x) and h(x) that D_a = q̈ − g − hτ is taken with: the nominal terms
    at the true state (the measured ones when the measurement is exact)."""
    if iv[I_NOISY]:
        return iv[O_TRUE_G], iv[O_TRUE_H]
    io = iv[O_IO]
    o = io_offsets(iv[I_NV])
    return io + o[IO_G], io + o[IO_H]


@jit
def lumped_disturbance(ws, acc, g, h, tau, nv, i):
    """D_a of joint i: q̈ − g(x) − h(x) τ, from the buffers at those offsets of ``ws``."""
    hu = 0.0
    for j in range(nv):
        hu += ws[h + i * nv + j] * ws[tau + j]
    return ws[acc + i] - ws[g + i] - hu


@jit
def _write_row(ws, iv, t_base, base, rows, row):
    """Write the period's row (state, reference, torques, acceleration, signals, D_a) as row
    ``row`` of a table of ``rows`` rows: times at ``ws[t_base:]``, the 13 columns of
    :data:`_LOGGED` one after the other from ``ws[base:]``, each ``rows`` × nv."""
    nv = iv[I_NV]
    io = iv[O_IO]
    o = io_offsets(nv)
    g, h = _disturbance_terms(iv)
    tau, acc = iv[O_TAU], iv[O_ACC]
    width = 2 * iv[I_SUB] + 1
    tau_d = iv[O_TD] + (iv[I_K] - iv[I_CHUNK0]) * width * nv
    ws[t_base + row] = iv[I_K] * ws[iv[O_SCALARS] + W_DT]
    sources = (iv[O_Q], iv[O_V], io + o[IO_Q_DES], io + o[IO_V_DES], io + o[IO_A_DES], tau,
               iv[O_TAU_CMD], tau_d, acc, io + o[IO_S], io + o[IO_D_HAT], -1,
               io + o[IO_OBS_ERROR])  # fmt: skip
    for column in range(13):
        out = base + (column * rows + row) * nv
        src = sources[column]
        for i in range(nv):
            if column == L_D_TRUE:  # D_a = q̈ − g(x) − h(x) τ
                ws[out + i] = lumped_disturbance(ws, acc, g, h, tau, nv, i)
            else:
                ws[out + i] = ws[src + i]


@jit
def _record(ws, iv, log):
    """The period's row: into the recent rows the streamed metrics read (when the run keeps
    them: Python feeds them to :func:`ftsmc_pin.streaming.stream_rows` before they are
    overwritten), and into the log if ``log``."""
    if iv[I_STREAM]:
        if iv[I_RECENT] == 0:
            iv[I_RECENT_K0] = iv[I_K]
        _write_row(ws, iv, iv[O_RECENT_T], iv[O_RECENT], iv[I_CHUNK], iv[I_RECENT])
        iv[I_RECENT] += 1
    if log:
        _write_row(ws, iv, iv[O_LOG_T], iv[O_LOG], iv[I_N] // iv[I_LOG_EVERY] + 1, iv[I_ROW])
        iv[I_ROW] += 1


@jit
def _finite(ws, start, size):
    for i in range(start, start + size):
        if not math.isfinite(ws[i]):
            return False
    return True


@jit
def advance(ws, iv, a):
    """Run the loop until it needs Python (returns the request) or ends (:data:`R_DONE`).
    ``a``: the true acceleration of the stage Python was asked for (:data:`R_FD`), else empty."""
    nv = iv[I_NV]
    if a.size:
        start = iv[O_ACC] + iv[I_STAGE] * nv
        for i in range(nv):
            ws[start + i] = a[i]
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
                if _request_dynamics(ws, iv, q, v, tau_d):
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
            ws[io + IO_TIME] = k * dt
            ws[io + IO_HAS_ACCELERATION] = 1.0 if iv[I_ACCELEROMETER] else 0.0
            row = k - iv[I_CHUNK0]
            ref = iv[O_REF] + row * 3 * nv
            noise = iv[O_NOISE] + row * 2 * nv
            for i in range(nv):
                ws[io + o[IO_Q_DES] + i] = ws[ref + i]
                ws[io + o[IO_V_DES] + i] = ws[ref + nv + i]
                ws[io + o[IO_A_DES] + i] = ws[ref + 2 * nv + i]
                ws[io + o[IO_Q] + i] = ws[q + i] + (ws[noise + i] if iv[I_NOISY] else 0.0)
                ws[io + o[IO_V] + i] = ws[v + i] + (ws[noise + nv + i] if iv[I_NOISY] else 0.0)
                ws[io + o[IO_TAU_APPLIED] + i] = ws[tau + i] if k > 0 else 0.0
                ws[io + o[IO_A_MEAS] + i] = ws[iv[O_A_PREV] + i] if iv[I_ACCELEROMETER] else np.nan
            iv[I_PHASE] = P_TERMS
            if _request_terms(ws, iv, io + o[IO_Q], io + o[IO_V]):
                return R_TERMS
        elif phase == P_TERMS:
            if not (_finite(ws, io + o[IO_G], nv) and _finite(ws, io + o[IO_H], 2 * nv * nv)):
                iv[I_STATUS], iv[I_STATUS_K] = S_BAD_TERMS, k
                return R_DONE
            iv[I_PHASE] = P_GAIN
            if iv[I_NOISY]:
                iv[I_PHASE] = P_TRUE_TERMS
                if _request_terms(ws, iv, q, v):
                    return R_TERMS
        elif phase == P_TRUE_TERMS:
            iv[I_PHASE] = P_GAIN
        elif phase == P_GAIN:
            iv[I_PHASE] = P_CONTROL
            return R_GAIN if iv[I_GAIN_CHECK] else R_CONTROL
        elif phase == P_CONTROL:
            # The controller wrote τ into io: saturate, hold, first RK4 stage.
            for i in range(nv):
                command = ws[io + o[IO_TAU] + i]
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
                _record(ws, iv, k >= 0)  # always logged (computed: numba compiles one version)
                iv[I_STATUS], iv[I_STATUS_K] = S_BAD_COMMAND, k
                return R_DONE
            if _request_dynamics(ws, iv, q, v, u):
                return R_FD
        elif phase == P_STAGE:
            stage = iv[I_STAGE]
            sub = iv[I_SUBSTEP]
            a_stage = acc + stage * nv
            if stage == 0 and sub == 0:  # the acceleration at t_k: log the period
                good = _finite(ws, tau, nv) and _finite(ws, acc, nv)
                _record(ws, iv, k % iv[I_LOG_EVERY] == 0 or not good)
                if not good:
                    iv[I_STATUS], iv[I_STATUS_K] = S_BAD_COMMAND, k
                    return R_DONE
                if k == n:
                    iv[I_STATUS], iv[I_STATUS_K] = S_COMPLETED, k
                    return R_DONE
                if iv[I_FD_KIND] == K_STEPPING:  # Python writes the state at t_k + dt
                    iv[I_STAGE] = 4
                    iv[I_SUBSTEP] = iv[I_SUB] - 1
                    return R_ADVANCE
            if stage < 3:  # next stage: q + c·v_prev, v + c·a_prev, τ_d at its time
                step = half if stage < 2 else hstep
                later = 1 if stage < 2 else 2  # half-steps from the substep's start
                for i in range(nv):
                    v_prev = ws[v + i] if stage == 0 else ws[vs + i]
                    ws[qs + i] = ws[q + i] + step * v_prev
                    ws[vs + i] = ws[v + i] + step * ws[a_stage + i]
                    ws[u + i] = ws[tau + i] + ws[tau_d + (2 * sub + later) * nv + i]
                iv[I_STAGE] = stage + 1
                if _request_dynamics(ws, iv, qs, vs, u):
                    return R_FD
                continue
            # The fourth stage is in: combine (v2 = v + h/2 a1, v3 = v + h/2 a2, v4 = v + h a3).
            bound = ws[iv[O_SCALARS] + W_BLOWUP]
            blown = False
            for i in range(nv if stage == 3 else 0):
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
            for i in range(nv if stage == 4 else 0):  # the state the plant advanced itself to
                if abs(ws[q + i]) > bound or abs(ws[v + i]) > bound:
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
                if _request_dynamics(ws, iv, q, v, u):
                    return R_FD
                continue
            if iv[I_ACCELEROMETER]:
                iv[I_PHASE] = P_ACCEL
                for i in range(nv):
                    ws[u + i] = ws[tau + i] + ws[tau_d + (width - 1) * nv + i]
                if _request_dynamics(ws, iv, q, v, u):
                    return R_FD
                continue
            iv[I_K] = k + 1
            iv[I_PHASE] = P_MEASURE
            if (k + 1) % iv[I_PROGRESS_EVERY] == 0:
                return R_PROGRESS


@jit
def store_terms(ws, iv, first, second, third):
    """Store the nominal terms Python computed: (M, nle, M⁻¹) from Pinocchio, or (h⁻¹, g, h)
    from a model; at the true state only g and h are kept. The loop then resumes
    :func:`advance`."""
    nv = iv[I_NV]
    io = iv[O_IO]
    o = io_offsets(nv)
    if iv[I_PHASE] == P_TRUE_TERMS:
        g, h = iv[O_TRUE_G], iv[O_TRUE_H]
    else:
        g, h = io + o[IO_G], io + o[IO_H]
        for i in range(nv):
            for j in range(nv):
                ws[io + o[IO_H_INV] + i * nv + j] = first[i, j]
    pin_terms = iv[I_TERMS_KIND] == K_PIN
    for i in range(nv):
        acc = 0.0
        for j in range(nv):
            ws[h + i * nv + j] = third[i, j]
            acc += third[i, j] * second[j]
        ws[g + i] = -acc if pin_terms else second[i]  # g = −M⁻¹ nle
