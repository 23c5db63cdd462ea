"""Metrics accumulated at every control period, inside the simulator's compiled loop.

A run that records every k-th period (``SimulationOptions.log_every = k``) still reports the
metrics of every period: the loop feeds each period to `stream_period` (in chunks of
periods, `stream_rows`: the simulator's kernel does not compile this code), which keeps
sums, extrema and times in a small block of floats, and `finish` turns that block into the
quantities [`ftsmc_pin.metrics.compute_metrics`][ftsmc_pin.metrics.compute_metrics] reports,
computed as it computes them from
a full-rate log (same windows, same NaN rules).

The observer's convergence time is the one metric whose threshold is known only at the end: it
is ``observer_band`` × RMS(D_a) over the whole run. It is still exact: the last period where
|D̂a[k] − D_a[k−1]| reaches the threshold is one of the periods whose value exceeds every later
value, so each joint keeps only those (a decreasing stack), and drops the ones below a lower
bound of the final threshold (the RMS so far over the largest possible sample count). A stack
that fills up (more than `STACK_CAPACITY` such periods) is reported, and the metric then
falls back to the recorded samples.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit

#: Most candidate periods one joint's observer stack holds.
STACK_CAPACITY = 1 << 15

# Scalars at the start of the block.
(H_SAMPLES, H_T_FIRST, H_T_LAST, H_K_OUTSIDE, H_STEADY, H_STEADY_E2, H_STEADY_MAX_E,
 H_STEADY_T_FIRST, H_STEADY_T_LAST, H_STEADY_TV, H_MAX_TAU, H_TAU2, H_TV, H_SATURATED,
 H_OBS, H_OBS_LAG, H_HAS_OBSERVER, H_OVERFLOW, H_STEADY_FROM, H_T_OBS, H_OBS_BAND, H_BAND,
 H_N_MAX, H_K_LAST, N_HEADER) = range(25)  # fmt: skip
# Per-joint arrays after the scalars, in this order.
(A_STEADY_E2, A_PREV_TAU, A_OBS_ERR2, A_OBS_LAG2, A_OBS_D2, A_D2, A_PREV_D, A_STACK_SIZE,
 N_ARRAYS) = range(9)  # fmt: skip


def block_size(nv: int, n_max: int) -> int:
    """Floats of the block for ``nv`` joints and at most ``n_max`` periods."""
    return N_HEADER + N_ARRAYS * nv + 2 * nv * int(stack_capacity(n_max))


@jit
def stack_capacity(n_max):
    """Entries of each joint's observer stack (never more than the periods of the run)."""
    return min(STACK_CAPACITY, max(n_max, 1))


def initialize(block: np.ndarray, nv: int, n_max: int, steady_from: float, t_obs: float,
               band: float, observer_band: float) -> None:  # fmt: skip
    """Reset ``block`` for a run of at most ``n_max`` samples.

    Args:
        steady_from: start of the steady window (T/2) [s].
        t_obs: start of the observer's error window (T_Obs; 0 without one) [s].
        band: the settling band of the tracking error [rad].
        observer_band: the relative settling band of the disturbance estimate.
    """
    block[:] = 0.0
    block[H_K_OUTSIDE] = -1.0
    block[H_K_LAST] = -1.0
    block[H_STEADY_T_FIRST] = np.nan
    block[H_STEADY_FROM], block[H_T_OBS] = steady_from, t_obs
    block[H_BAND], block[H_OBS_BAND] = band, observer_band
    block[H_N_MAX] = n_max


@jit
def _max_nan(m, x):
    """max(m, x) that keeps NaN once it has met one (as NumPy's max does)."""
    if x > m or x != x:
        return x
    return m


@jit
def stream_rows(ws, base, nv, k0, count, t, q, q_des, tau, tau_cmd, d_hat, d_true, limit,
                limited):  # fmt: skip
    """Add ``count`` consecutive periods from k0 on to the block at ``ws[base:]``, read from a
    table of rows (the simulator's recent rows): ``t`` is the offset of their times [s], the
    other arguments the offsets of their columns (row r of a column at ``offset + r·nv``);
    ``limited``: ``limit`` holds the torque limit per joint."""
    for r in range(count):
        at = r * nv
        stream_period(ws, base, nv, k0 + r, ws[t + r], q + at, q_des + at, tau + at,
                      tau_cmd + at, d_hat + at, d_true + at, limit, limited)  # fmt: skip


@jit
def stream_period(ws, base, nv, k, t, q, q_des, tau, tau_cmd, d_hat, d_true, limit, limited):
    """Add the sample of period ``k`` at time ``t`` [s] to the block at ``ws[base:]``; the other
    arguments are offsets into ``ws`` of the period's values (``d_true``: D_a; ``limited``:
    ``limit`` holds the torque limit per joint)."""
    arrays = base + N_HEADER
    stacks = arrays + N_ARRAYS * nv
    cap = stack_capacity(int(ws[base + H_N_MAX]))
    first = ws[base + H_SAMPLES] == 0.0
    ws[base + H_SAMPLES] += 1.0
    if first:
        ws[base + H_T_FIRST] = t
    ws[base + H_T_LAST] = t
    ws[base + H_K_LAST] = k
    steady = t >= ws[base + H_STEADY_FROM]
    steady_first = steady and ws[base + H_STEADY] == 0.0
    if steady:
        ws[base + H_STEADY] += 1.0
        if steady_first:
            ws[base + H_STEADY_T_FIRST] = t
        ws[base + H_STEADY_T_LAST] = t
    worst = 0.0
    saturated = False
    for i in range(nv):
        e = ws[q + i] - ws[q_des + i]
        worst = _max_nan(worst, abs(e))
        u = ws[tau + i]
        ws[base + H_MAX_TAU] = _max_nan(ws[base + H_MAX_TAU], abs(u))
        ws[base + H_TAU2] += u * u
        prev = arrays + A_PREV_TAU * nv + i
        if not first:
            step = abs(u - ws[prev])
            ws[base + H_TV] += step
            if steady and not steady_first:
                ws[base + H_STEADY_TV] += step
        ws[prev] = u
        if steady:
            ws[base + H_STEADY_E2] += e * e
            ws[arrays + A_STEADY_E2 * nv + i] += e * e
            ws[base + H_STEADY_MAX_E] = _max_nan(ws[base + H_STEADY_MAX_E], abs(e))
        if limited and abs(ws[tau_cmd + i]) > ws[limit + i]:
            saturated = True
    if saturated:
        ws[base + H_SATURATED] += 1.0
    if not (worst < ws[base + H_BAND]):  # NaN counts as outside, as in metrics.settling_time
        ws[base + H_K_OUTSIDE] = k
    _stream_observer(ws, base, arrays, stacks, cap, nv, k, t, d_hat, d_true, first)


@jit
def _stream_observer(ws, base, arrays, stacks, cap, nv, k, t, d_hat, d_true, first):
    after = t >= ws[base + H_T_OBS]
    if after:
        ws[base + H_OBS] += 1.0
        if not first:
            ws[base + H_OBS_LAG] += 1.0
    for i in range(nv):
        d_a = ws[d_true + i]
        estimate = ws[d_hat + i]
        if math.isfinite(estimate):
            ws[base + H_HAS_OBSERVER] = 1.0
        ws[arrays + A_D2 * nv + i] += d_a * d_a
        if after:
            diff = estimate - d_a
            ws[arrays + A_OBS_ERR2 * nv + i] += diff * diff
            ws[arrays + A_OBS_D2 * nv + i] += d_a * d_a
        prev = arrays + A_PREV_D * nv + i
        if not first:
            lagged = estimate - ws[prev]
            if after:
                ws[arrays + A_OBS_LAG2 * nv + i] += lagged * lagged
            value = abs(lagged) if lagged == lagged else np.inf
            _push(ws, base, arrays, stacks, cap, nv, i, k, value)
        ws[prev] = d_a


@jit
def _push(ws, base, arrays, stacks, cap, nv, i, k, value):
    """Keep period k as a candidate of joint i's last crossing. The stack holds decreasing
    values at increasing periods: the new value removes the candidates it dominates (not
    larger) and those below a lower bound of the final threshold, which can never be crossed
    again; it is kept only if it is not below that bound itself."""
    size_at = arrays + A_STACK_SIZE * nv + i
    size = int(ws[size_at])
    stack = stacks + 2 * cap * i
    # RMS(D_a) at the end ≥ sqrt(Σ D_a² so far / most samples); a small margin for rounding.
    floor = ws[base + H_OBS_BAND] * math.sqrt(ws[arrays + A_D2 * nv + i] / ws[base + H_N_MAX])
    floor *= 1.0 - 1e-9
    while size > 0:
        top = ws[stack + 2 * (size - 1) + 1]
        if top <= value or top < floor:
            size -= 1
        else:
            break
    if not (value < floor):
        if size < cap:
            ws[stack + 2 * size] = k
            ws[stack + 2 * size + 1] = value
            size += 1
        else:
            ws[base + H_OVERFLOW] = 1.0  # the metric falls back to the recorded samples
    ws[size_at] = size


def finish(block: np.ndarray, nv: int, dt: float) -> dict:
    """The full-rate quantities of a streamed run (JSON-friendly; NaN where undefined).

    Keys: ``samples``, ``simulated_time_s``, ``settling_time_s`` (NaN if the last period is
    outside the band), ``steady_samples``, ``rms_error_rad``, ``max_error_rad``,
    ``rms_error_per_joint_rad``, ``max_torque_nm``, ``rms_torque_nm``, ``chattering``,
    ``chattering_steady``, ``saturated_fraction``, ``has_observer``,
    ``observer_convergence_time_s`` (NaN if never), ``observer_stack_overflow`` (the time is
    then not known),
    ``dhat_rms_error``, ``dhat_rms_error_lagged``, ``d_true_rms`` (None without two samples
    after T_Obs), ``band``, ``observer_band``.
    """
    b = block
    arrays = N_HEADER
    stacks = arrays + N_ARRAYS * nv
    cap = int(stack_capacity(int(b[H_N_MAX])))

    def per_joint(index: int) -> np.ndarray:
        return b[arrays + index * nv : arrays + (index + 1) * nv]

    samples = int(b[H_SAMPLES])
    steady = b[H_STEADY]
    span = b[H_T_LAST] - b[H_T_FIRST] if samples > 1 else math.nan
    span_s = b[H_STEADY_T_LAST] - b[H_STEADY_T_FIRST] if steady > 1 else math.nan
    k_out, k_last = int(b[H_K_OUTSIDE]), int(b[H_K_LAST])
    if k_out < 0:
        settling = b[H_T_FIRST]
    elif k_out >= k_last:
        settling = math.nan
    else:
        settling = (k_out + 1) * dt
    out: dict = {
        "samples": samples,
        "band": float(b[H_BAND]),
        "observer_band": float(b[H_OBS_BAND]),
        "simulated_time_s": float(b[H_T_LAST]),
        "settling_time_s": float(settling),
        "steady_samples": int(steady),
        "rms_error_rad": math.sqrt(b[H_STEADY_E2] / (steady * nv)) if steady else math.nan,
        "max_error_rad": float(b[H_STEADY_MAX_E]) if steady else math.nan,
        "rms_error_per_joint_rad": (np.sqrt(per_joint(A_STEADY_E2) / steady)).tolist()
        if steady
        else [math.nan] * nv,
        "max_torque_nm": float(b[H_MAX_TAU]),
        "rms_torque_nm": math.sqrt(b[H_TAU2] / (samples * nv)) if samples else math.nan,
        "chattering": float(b[H_TV] / span) if span > 0 else None,
        "chattering_steady": float(b[H_STEADY_TV] / span_s) if span_s > 0 else None,
        "saturated_fraction": float(b[H_SATURATED] / samples) if samples else 0.0,
        "has_observer": bool(b[H_HAS_OBSERVER]),
    }
    obs, lag = b[H_OBS], b[H_OBS_LAG]
    if obs > 1:
        out["dhat_rms_error"] = np.sqrt(per_joint(A_OBS_ERR2) / obs).tolist()
        out["dhat_rms_error_lagged"] = np.sqrt(per_joint(A_OBS_LAG2) / lag).tolist()
        out["d_true_rms"] = np.sqrt(per_joint(A_OBS_D2) / obs).tolist()
    else:
        out["dhat_rms_error"] = out["dhat_rms_error_lagged"] = out["d_true_rms"] = None
    out["observer_stack_overflow"] = bool(b[H_OVERFLOW])
    if b[H_OVERFLOW]:
        out["observer_convergence_time_s"] = math.nan
    elif samples > 1:
        scale = np.sqrt(per_joint(A_D2) / samples)
        scale = np.where(scale > 0, scale, 1.0)
        last = -1
        for i in range(nv):
            size = int(b[arrays + A_STACK_SIZE * nv + i])
            stack = b[stacks + 2 * cap * i : stacks + 2 * cap * i + 2 * size].reshape(size, 2)
            for m in range(size - 1, -1, -1):  # newest first: the last crossing of joint i
                if not (stack[m, 1] / scale[i] < b[H_OBS_BAND]):
                    last = max(last, int(stack[m, 0]))
                    break
        first_lagged = int(round(b[H_T_FIRST] / dt)) + 1
        if last < 0:
            out["observer_convergence_time_s"] = first_lagged * dt
        elif last >= k_last:
            out["observer_convergence_time_s"] = math.nan
        else:
            out["observer_convergence_time_s"] = (last + 1) * dt
    else:
        out["observer_convergence_time_s"] = math.nan
    return out
