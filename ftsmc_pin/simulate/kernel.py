"""The compiled period: a state machine over the arrays ``ws`` and ``iv`` laid out by the
tables of [`ftsmc_pin.simulate.layout`][ftsmc_pin.simulate.layout].
[`advance`][ftsmc_pin.simulate.kernel.advance] runs it until it needs Python and returns the
request; [`store_terms`][ftsmc_pin.simulate.kernel.store_terms] stores the nominal terms
Python computed.

Between the law and the plant sit the sensors and the actuator: the measurement gets its
noise and is rounded to encoder counts (the velocity then differenced from the counts); the
command is saturated, waits ``delay`` periods, and the applied torque follows it through a
first-order lag, exactly for the held command: τ(t) = u + (τ(t_k) − u)·e^{−(t − t_k)/T}. The
torque at each half-step of the period (applied plus τ_d) is computed once per period into
``u_at``; the RK4 stages read it.

One entry point runs the machine (numba compiles a copy of every callee into each caller), and
no helper takes a constant argument (numba compiles one version per literal value). The kernel
calls no control law and no plant: the loop calls them from Python (an edit of a law never
recompiles the kernel, [`ftsmc_pin._jit`][ftsmc_pin._jit]), nor the streamed metrics: it
writes each period's row into a table of recent rows that Python hands to
[`stream_rows`][ftsmc_pin.streaming.stream_rows] once per chunk."""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..controllers.base import (
    IO_A_DES,
    IO_A_MEAS,
    IO_G,
    IO_H,
    IO_H_INV,
    IO_HAS_ACCELERATION,
    IO_Q,
    IO_Q_DES,
    IO_TAU,
    IO_TAU_APPLIED,
    IO_TIME,
    IO_V,
    IO_V_DES,
    io_offsets,
)
from ..friction import add_friction
from .layout import (
    HALVES,
    I_TABLES,
    LAYOUT_ID,
    NOISE_ROWS,
    REFERENCE_ROWS,
    STAGES,
    F,
    I,
    W,
    switches,
)

# Requests the kernel returns (what Python must provide before resuming).
R_TERMS, R_FD, R_CONTROL, R_REFILL, R_PROGRESS, R_GAIN, R_DONE, R_ADVANCE = range(8)
# Final status.
(S_RUNNING, S_COMPLETED, S_BAD_COMMAND, S_NAN_STATE, S_BLOWUP, S_BAD_TERMS,
 S_BAD_LAYOUT) = range(7)  # fmt: skip
# Phases of the state machine.
(P_START, P_ACCEL0, P_MEASURE, P_TERMS, P_TRUE_TERMS, P_CONTROL, P_STAGE, P_ACCEL,
 P_IDLE) = range(9)  # fmt: skip
#: The "stage" of a plant that advanced itself.
ADVANCED = STAGES


@jit
def _configuration(ws, iv, sw, src, dst):
    """Pinocchio configuration at ``ws[dst:]`` of the joint coordinates at ``ws[src:]``: angles
    of continuous joints become (cos, sin), other joints are copied (index tables from
    ``iv[I_TABLES]``: simple q, simple v, continuous q, continuous v)."""
    idx = I_TABLES
    ns, nc = iv[I.N_SIMPLE], iv[I.N_CONT]
    for j in range(ns):
        ws[dst + iv[idx + j]] = ws[src + iv[idx + ns + j]]
    for j in range(nc):
        angle = ws[src + iv[idx + 2 * ns + nc + j]]
        ws[dst + iv[idx + 2 * ns + j]] = math.cos(angle)
        ws[dst + iv[idx + 2 * ns + j] + 1] = math.sin(angle)


@jit
def _request_state(ws, iv, sw, q, v, pin):
    """Fill the request's state slots with the state at ``ws[q:]``, ``ws[v:]`` (the
    configuration if ``pin``)."""
    nv = iv[I.NV]
    for i in range(nv):
        ws[iv[I.AT_V_REQ] + i] = ws[v + i]
    if pin:
        _configuration(ws, iv, sw, q, iv[I.AT_Q_REQ])
    else:
        for i in range(nv):
            ws[iv[I.AT_Q_REQ] + i] = ws[q + i]


@jit
def _request(ws, iv, sw, q, v, u, pin):
    """Fill the request slots for the dynamics: the state (`_request_state`) and the torque at
    ``ws[u:]`` plus the friction the kernel owns."""
    _request_state(ws, iv, sw, q, v, pin)
    nv = iv[I.NV]
    if sw[F.FRICTION]:
        viscous, coulomb, out = iv[I.AT_VISCOUS], iv[I.AT_COULOMB], iv[I.AT_U_REQ]
        add_friction(ws[u : u + nv], ws[v : v + nv], ws[viscous : viscous + nv],
                     ws[coulomb : coulomb + nv], ws[iv[I.AT_SCALARS] + W.SMOOTHING],
                     ws[out : out + nv])  # fmt: skip
    else:
        for i in range(nv):
            ws[iv[I.AT_U_REQ] + i] = ws[u + i]


@jit
def _lumped_disturbance(ws, iv, sw):
    """D_a = q̈ − g(x) − h(x)·τ at t_k into its buffer, with the nominal terms at the true
    state (the measured ones when the measurement is exact)."""
    nv = iv[I.NV]
    o = io_offsets(nv)
    g, h = (
        (iv[I.AT_IO] + o[IO_G], iv[I.AT_IO] + o[IO_H])
        if sw[F.EXACT]
        else (iv[I.AT_TRUE_G], iv[I.AT_TRUE_H])
    )
    for i in range(nv):
        hu = 0.0
        for j in range(nv):
            hu += ws[h + i * nv + j] * ws[iv[I.AT_TAU] + j]
        ws[iv[I.AT_D_TRUE] + i] = ws[iv[I.AT_ACC] + i] - ws[g + i] - hu


@jit
def _write_row(ws, iv, sw, t_base, base, rows, row):
    """The period's row as row ``row`` of a table of ``rows`` rows: the time at
    ``ws[t_base + row]``, each logged column (``LOG_FROM``) a ``rows`` × nv block from
    ``ws[base:]``. The count of columns is read from ``iv``: a constant one has LLVM unroll
    the loop into one vectorized copy per column, four times the compiled code of the rest of
    the kernel for a copy of a few numbers."""
    nv = iv[I.NV]
    ws[t_base + row] = iv[I.K] * ws[iv[I.AT_SCALARS] + W.DT]
    for column in range(iv[I.LOGGED]):
        out = base + (column * rows + row) * nv
        src = iv[I.LOG_FROM + column]
        for i in range(nv):
            ws[out + i] = ws[src + i]


@jit
def _record(ws, iv, sw, log):
    """The period's row: into the recent rows of the streamed metrics (when kept), and into
    the log if ``log``."""
    _lumped_disturbance(ws, iv, sw)
    if sw[F.STREAM]:
        if iv[I.RECENT_ROWS] == 0:
            iv[I.RECENT_K0] = iv[I.K]
        _write_row(ws, iv, sw, iv[I.AT_RECENT_T], iv[I.AT_RECENT], iv[I.CHUNK], iv[I.RECENT_ROWS])
        iv[I.RECENT_ROWS] += 1
    if log:
        _write_row(ws, iv, sw, iv[I.AT_LOG_T], iv[I.AT_LOG], iv[I.ROWS], iv[I.ROW])
        iv[I.ROW] += 1


@jit
def _finite(ws, start, size):
    for i in range(start, start + size):
        if not math.isfinite(ws[i]):
            return False
    return True


@jit
def _measure(ws, iv, sw):
    """The controller's inputs at t_k: reference, measured state, applied torque, q̈."""
    nv, k, io = iv[I.NV], iv[I.K], iv[I.AT_IO]
    o = io_offsets(nv)
    ws[io + IO_TIME] = k * ws[iv[I.AT_SCALARS] + W.DT]
    ws[io + IO_HAS_ACCELERATION] = 1.0 if sw[F.ACCELEROMETER] else 0.0
    row = k - iv[I.CHUNK0]
    ref = iv[I.AT_REF] + row * REFERENCE_ROWS * nv
    noise = iv[I.AT_NOISE] + row * NOISE_ROWS * nv
    for i in range(nv):
        ws[io + o[IO_Q_DES] + i] = ws[ref + i]
        ws[io + o[IO_V_DES] + i] = ws[ref + nv + i]
        ws[io + o[IO_A_DES] + i] = ws[ref + 2 * nv + i]
        q = ws[iv[I.AT_Q] + i] + (ws[noise + i] if sw[F.NOISY] else 0.0)
        v = ws[iv[I.AT_V] + i]
        if sw[F.ENCODER]:  # the nearest count; q̇ from the counts (the true q̇ at t_0)
            step = ws[iv[I.AT_RESOLUTION] + i]
            q = np.rint(q / step) * step
            if k > 0:
                v = (q - ws[iv[I.AT_COUNTS] + i]) / ws[iv[I.AT_SCALARS] + W.DT]
            ws[iv[I.AT_COUNTS] + i] = q
        ws[io + o[IO_Q] + i] = q
        ws[io + o[IO_V] + i] = v + (ws[noise + nv + i] if sw[F.NOISY] else 0.0)
        ws[io + o[IO_TAU_APPLIED] + i] = ws[iv[I.AT_TAU_MEAN] + i]
        ws[io + o[IO_A_MEAS] + i] = ws[iv[I.AT_A_PREV] + i] if sw[F.ACCELEROMETER] else np.nan


@jit
def _actuate(ws, iv, sw):
    """The law wrote its command: saturate it, queue it ``delay`` periods, and tabulate the
    torque on the plant (applied, through the lag, plus τ_d) at the period's half-steps."""
    nv, k, d = iv[I.NV], iv[I.K], iv[I.DELAY]
    cmd = iv[I.AT_IO] + io_offsets(nv)[IO_TAU]
    width = iv[I.WIDTH]
    td = iv[I.AT_TD] + (k - iv[I.CHUNK0]) * width * nv
    for i in range(nv):
        command = ws[cmd + i]
        ws[iv[I.AT_TAU_CMD] + i] = command
        if sw[F.LIMITED]:
            command = min(max(command, -ws[iv[I.AT_LIMIT] + i]), ws[iv[I.AT_LIMIT] + i])
        ws[iv[I.AT_PENDING] + (k % (d + 1)) * nv + i] = command
        u = ws[iv[I.AT_PENDING] + ((k - d) % (d + 1)) * nv + i] if k >= d else 0.0
        ws[iv[I.AT_TARGET] + i] = u
        if not sw[F.LAG]:
            ws[iv[I.AT_TAU] + i] = u
        tau0 = ws[iv[I.AT_TAU] + i]
        for j in range(width):
            applied = u
            if sw[F.LAG]:
                applied = u + (tau0 - u) * math.exp(
                    -j * 0.5 * ws[iv[I.AT_SCALARS] + W.H] / ws[iv[I.AT_TIME_CONSTANT] + i]
                )
            ws[iv[I.AT_U_AT] + j * nv + i] = applied + ws[td + j * nv + i]
        ws[iv[I.AT_TAU_D] + i] = ws[td + i]


@jit
def _end_of_period(ws, iv, sw):
    """The applied torque at t_{k+1} and its mean over the period (what the observer reads)."""
    for i in range(iv[I.NV]):
        u, tau0 = ws[iv[I.AT_TARGET] + i], ws[iv[I.AT_TAU] + i]
        if sw[F.LAG]:
            ratio = ws[iv[I.AT_SCALARS] + W.DT] / ws[iv[I.AT_TIME_CONSTANT] + i]
            decay = math.exp(-ratio)
            ws[iv[I.AT_TAU] + i] = u + (tau0 - u) * decay
            ws[iv[I.AT_TAU_MEAN] + i] = u + (tau0 - u) * (-math.expm1(-ratio)) / ratio
        else:
            ws[iv[I.AT_TAU_MEAN] + i] = u


@jit
def _stop(iv, status):
    """End the run with ``status`` (an int64 variable, never a bare constant: numba would
    compile one version per value)."""
    iv[I.STATUS], iv[I.STATUS_K] = status, iv[I.K]
    return R_DONE


@jit
def advance(ws, iv, a):
    """Run the loop until it needs Python (returns the request) or ends (``R_DONE``).
    ``a``: the true q̈ of the stage Python was asked for (``R_FD``), else empty."""
    # Laid out by other tables than this kernel was compiled for: stop before reading them.
    status = S_RUNNING if iv[I.LAYOUT] == LAYOUT_ID else S_BAD_LAYOUT
    if status != S_RUNNING:
        return _stop(iv, status)
    sw = switches(iv)
    nv = iv[I.NV]
    for i in range(a.size):
        ws[iv[I.AT_ACC] + iv[I.STAGE] * nv + i] = a[i]
    io, o = iv[I.AT_IO], io_offsets(nv)
    q, v, qs, vs, acc, u_at = (
        iv[I.AT_Q],
        iv[I.AT_V],
        iv[I.AT_QS],
        iv[I.AT_VS],
        iv[I.AT_ACC],
        iv[I.AT_U_AT],
    )
    hstep = ws[iv[I.AT_SCALARS] + W.H]
    half, sixth = 0.5 * hstep, hstep / 6.0
    width = iv[I.WIDTH]
    # The loop is left for the dynamics at the state (ws[fq:], ws[fv:]) under the torque at
    # ws[fu:] (R_FD, one call that fills the request), or by a stop that sets the status.
    fq = fv = fu = 0
    while True:
        phase, k = iv[I.PHASE], iv[I.K]
        if phase == P_IDLE:  # compile or load the kernel without running anything
            return R_DONE
        if phase == P_START:
            iv[I.PHASE] = P_MEASURE
            if sw[F.ACCELEROMETER]:  # what the accelerometer reads before the first command
                iv[I.PHASE], iv[I.STAGE] = P_ACCEL0, 0
                fq, fv, fu = q, v, iv[I.AT_TD]  # τ_d(0): nothing applied
                break
        elif phase == P_ACCEL0 or phase == P_ACCEL:
            for i in range(nv):
                ws[iv[I.AT_A_PREV] + i] = ws[acc + i]
            iv[I.PHASE] = P_MEASURE
            if phase == P_ACCEL:
                iv[I.K] = k + 1
                if (k + 1) % iv[I.PROGRESS_EVERY] == 0:
                    return R_PROGRESS
        elif phase == P_MEASURE:
            if k >= iv[I.CHUNK0] + iv[I.CHUNK]:
                return R_REFILL
            _measure(ws, iv, sw)
            iv[I.PHASE] = P_TERMS
            _request_state(ws, iv, sw, io + o[IO_Q], io + o[IO_V], sw[F.PIN_TERMS])
            return R_TERMS
        elif phase == P_CONTROL:
            _actuate(ws, iv, sw)
            iv[I.SUBSTEP], iv[I.STAGE], iv[I.PHASE] = 0, 0, P_STAGE
            if not (_finite(ws, iv[I.AT_TAU_CMD], nv) and _finite(ws, u_at, width * nv)):
                for i in range(nv):
                    ws[acc + i] = np.nan
                _record(ws, iv, sw, k >= 0)  # always logged (computed: numba compiles one version)
                status = S_BAD_COMMAND
                break
            fq, fv, fu = q, v, u_at
            break
        elif phase == P_STAGE:
            stage, sub = iv[I.STAGE], iv[I.SUBSTEP]
            if stage == 0 and sub == 0:  # the acceleration at t_k: log the period
                good = _finite(ws, iv[I.AT_TAU], nv) and _finite(ws, acc, nv)
                _record(ws, iv, sw, k % iv[I.LOG_EVERY] == 0 or not good)
                if not good:
                    status = S_BAD_COMMAND
                    break
                if k == iv[I.N]:
                    status = S_COMPLETED
                    break
                if sw[F.STEPPING]:  # Python writes the state at t_k + dt
                    iv[I.STAGE], iv[I.SUBSTEP] = ADVANCED, iv[I.SUB] - 1
                    return R_ADVANCE
            if stage < STAGES - 1:  # next stage: q + c·v_prev, v + c·a_prev, its torque
                step = half if stage < 2 else hstep
                later = 1 if stage < 2 else 2  # half-steps from the substep's start
                for i in range(nv):
                    v_prev = ws[v + i] if stage == 0 else ws[vs + i]
                    ws[qs + i] = ws[q + i] + step * v_prev
                    ws[vs + i] = ws[v + i] + step * ws[acc + stage * nv + i]
                iv[I.STAGE] = stage + 1
                fq, fv, fu = qs, vs, u_at + (HALVES * sub + later) * nv
                break
            # The fourth stage is in: combine (v2 = v + h/2 a1, v3 = v + h/2 a2, v4 = v + h a3).
            bound = ws[iv[I.AT_SCALARS] + W.BLOWUP]
            blown = False
            for i in range(nv if stage == STAGES - 1 else 0):
                a1, a2 = ws[acc + i], ws[acc + nv + i]
                a3, a4 = ws[acc + 2 * nv + i], ws[acc + 3 * nv + i]  # stages 1 to 4
                v0 = ws[v + i]
                v2, v3, v4 = v0 + half * a1, v0 + half * a2, v0 + hstep * a3
                ws[q + i] = ws[q + i] + sixth * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
                ws[v + i] = v0 + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            for i in range(nv):
                if abs(ws[q + i]) > bound or abs(ws[v + i]) > bound:
                    blown = True
            if not (_finite(ws, q, nv) and _finite(ws, v, nv)):
                status = S_NAN_STATE
                break
            if blown:
                status = S_BLOWUP
                break
            iv[I.STAGE], iv[I.SUBSTEP] = 0, sub + 1
            if sub + 1 < iv[I.SUB]:
                fq, fv, fu = q, v, u_at + HALVES * (sub + 1) * nv
                break
            _end_of_period(ws, iv, sw)
            if sw[F.ACCELEROMETER]:
                iv[I.PHASE] = P_ACCEL
                fq, fv, fu = q, v, u_at + (width - 1) * nv
                break
            iv[I.K], iv[I.PHASE] = k + 1, P_MEASURE
            if (k + 1) % iv[I.PROGRESS_EVERY] == 0:
                return R_PROGRESS
    if status != S_RUNNING:
        return _stop(iv, status)
    _request(ws, iv, sw, fq, fv, fu, sw[F.PIN_PLANT])
    return R_FD


@jit
def store_terms(ws, iv, first, second, third):
    """Store the nominal terms Python computed for the request ``R_TERMS``: (M, nle, M⁻¹) from
    Pinocchio, or (h⁻¹, g, h) from a model; at the true state only g and h are kept. Returns
    the next request, as [`advance`][ftsmc_pin.simulate.kernel.advance] does (one call less
    per period): the terms at the true state (a measurement that is not exact: D_a is logged
    with them), the command, or the end of a run whose measured terms are not finite."""
    sw = switches(iv)
    nv, io = iv[I.NV], iv[I.AT_IO]
    o = io_offsets(nv)
    true_state = iv[I.PHASE] == P_TRUE_TERMS
    if true_state:
        g, h = iv[I.AT_TRUE_G], iv[I.AT_TRUE_H]
    else:
        g, h = io + o[IO_G], io + o[IO_H]
        for i in range(nv):
            for j in range(nv):
                ws[io + o[IO_H_INV] + i * nv + j] = first[i, j]
    for i in range(nv):
        acc = 0.0
        for j in range(nv):
            ws[h + i * nv + j] = third[i, j]
            acc += third[i, j] * second[j]
        ws[g + i] = -acc if sw[F.PIN_TERMS] else second[i]  # g = −M⁻¹ nle
    if not true_state:
        if not (
            _finite(ws, io + o[IO_G], nv)
            and _finite(ws, io + o[IO_H], nv * nv)
            and _finite(ws, io + o[IO_H_INV], nv * nv)
        ):
            return _stop(iv, np.int64(S_BAD_TERMS))  # typed as advance's status
        if not sw[F.EXACT]:
            iv[I.PHASE] = P_TRUE_TERMS
            _request_state(ws, iv, sw, iv[I.AT_Q], iv[I.AT_V], sw[F.PIN_TERMS])
            return R_TERMS
    iv[I.PHASE] = P_CONTROL
    return R_GAIN if sw[F.GAIN_CHECK] else R_CONTROL
