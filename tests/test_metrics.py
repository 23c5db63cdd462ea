"""Tests of the run metrics (ftsmc_pin.metrics)."""

from __future__ import annotations

import math

import numpy as np

from ftsmc_pin.metrics import compute_metrics, settling_time
from ftsmc_pin.result import Result


def make_result(t, q, tau=None, d_hat=None, d_true=None, obs=None, status="completed", **meta):
    n, nv = q.shape
    z = np.zeros((n, nv))
    nan = np.full((n, nv), np.nan)
    return Result(
        t=t,
        q=q,
        v=z,
        q_des=z,
        v_des=z,
        a_des=z,
        tau=z if tau is None else tau,
        tau_cmd=z if tau is None else tau,
        tau_d=z,
        a=z,
        s=nan,
        d_hat=nan if d_hat is None else d_hat,
        d_true=z if d_true is None else d_true,
        obs_error=nan if obs is None else obs,
        controller="c",
        dt=float(t[1] - t[0]),
        status=status,
        meta={"duration": float(t[-1]), **meta},
    )


def test_settling_time_of_an_exponential():
    """e(t) = e^{-t} leaves the band 1e-3 for good at t = ln(1000) (to one sample)."""
    t = np.arange(0, 10.0001, 1e-3)
    err = np.exp(-t)[:, None]
    assert abs(settling_time(t, err, 1e-3) - math.log(1000)) <= 1e-3


def test_settling_time_counts_late_excursions_and_never():
    """A late excursion resets the settling time; ending outside the band gives NaN."""
    t = np.arange(0, 10.0001, 1e-3)
    err = np.zeros((t.size, 2))
    err[t < 1.0, 1] = 1.0
    err[(t > 5.0) & (t < 6.0), 0] = 0.01
    st = settling_time(t, err, 1e-3)
    assert 5.99 < st < 6.01
    err[-1, 0] = 1.0
    assert math.isnan(settling_time(t, err, 1e-3))


def test_steady_rms_max_and_chattering():
    """RMS and max use t ≥ T/2; chattering is the total variation of τ per second."""
    t = np.linspace(0, 10, 10001)
    q = np.where(t[:, None] < 5, 1.0, 0.002 * np.sin(2 * np.pi * t[:, None]))
    tau = np.repeat(np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)[:, None], 1, axis=1)
    m = compute_metrics(make_result(t, q, tau=tau))
    assert abs(m.rms_error_rad - 0.002 / math.sqrt(2)) < 1e-5  # RMS of a sinusoid, 5 periods
    assert abs(m.max_error_rad - 0.002) < 1e-6
    assert abs(m.chattering - 2.0 * 10000 / 10.0) < 1e-9  # 10000 jumps of 2 N·m in 10 s
    assert m.max_torque_nm == 1.0
    assert m.observer_convergence_time_s is None and m.dhat_rms_error is None


def test_observer_metrics_after_t_obs():
    """D̂a errors are measured after T_Obs only, same-instant and one sample lagged; the
    convergence time is when D̂a[k] stays within 1 % of RMS(D_a) of D_a[k−1]."""
    t = np.linspace(0, 10, 10001)
    d_true = np.sin(t)[:, None]
    d_hat = np.r_[[[5.0]], d_true[:-1]]  # exactly one sample late...
    d_hat[t < 2.0] += 0.5  # ...and off by 0.5 until t = 2 s
    res = make_result(
        t, np.zeros_like(d_true), d_hat=d_hat, d_true=d_true, obs=np.zeros_like(d_true), t_obs=2.5
    )
    m = compute_metrics(res)
    assert m.dhat_rms_error_lagged[0] < 1e-15
    assert 0 < m.dhat_rms_error[0] < 2e-3  # |sin(t) − sin(t − 1 ms)| ≤ 1e-3
    assert abs(m.observer_convergence_time_s - 2.0) < 1.5e-3  # one sample


def test_diverged_run_has_no_steady_metrics():
    """A diverged run reports no settling time nor steady error, but keeps what is known."""
    t = np.linspace(0, 1, 101)
    m = compute_metrics(make_result(t, np.ones((101, 1)), status="diverged", duration=10.0))
    assert m.status == "diverged"
    assert m.settling_time_s is None and m.rms_error_rad is None
    assert m.simulated_time_s == 1.0
