"""Tests of the run metrics (ftsmc_pin.metrics)."""

from __future__ import annotations

import json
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


def test_a_settling_in_the_last_tenth_of_the_run_is_inconclusive():
    """e(t) = e^{-t} enters the band 1e-3 at ln(1000) = 6.91 s: settled in a 10 s run (3.1 s
    in the band, over 10 % of it), inconclusive in a 7.5 s run (0.59 s, under 10 %), where
    the entry time is kept apart and the table says so."""
    from ftsmc_pin.metrics import MIN_DWELL_FRACTION, conclusive_settling, format_metrics_table

    assert MIN_DWELL_FRACTION == 0.1
    for duration, conclusive in ((10.0, True), (7.5, False)):
        t = np.arange(0, duration + 1e-9, 1e-3)
        m = compute_metrics(make_result(t, np.exp(-t)[:, None]))
        entry = m.settling_time_s if conclusive else m.settling_inconclusive_s
        assert abs(entry - math.log(1000)) <= 1e-3, duration
        assert (m.settling_time_s is None) is not conclusive
        assert (m.settling_inconclusive_s is None) is conclusive
    assert "inconclusive" in format_metrics_table({"c": m}).splitlines()[2]
    # the rule at its edge: 10 % of the run in the band settles, a period less does not
    assert conclusive_settling(9.0, 0.0, 10.0) == (9.0, None)
    assert conclusive_settling(9.001, 0.0, 10.0) == (None, 9.001)
    assert conclusive_settling(float("nan"), 0.0, 10.0) == (None, None)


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


def _reject(name: str) -> None:
    raise ValueError(f"non-standard JSON constant {name}")


def test_strict_json_turns_non_finite_into_null():
    """NaN and ±inf, as Python or NumPy floats, nested anywhere, become null; the text parses
    with a parser that rejects NaN."""
    from ftsmc_pin.outputs import strict_json

    obj = {"a": math.nan, "b": [1.0, np.float64(np.inf), (np.float32(-np.inf),)], "c": np.arange(2)}
    text = strict_json(obj)
    assert json.loads(text, parse_constant=_reject) == {
        "a": None,
        "b": [1.0, None, [None]],
        "c": [0, 1],
    }


def test_table_says_never_for_times_not_reached_and_names_windows():
    """A completed run that never settles and an observer that never converges both read
    "never"; a controller without observer reads "—"; the error headers name t ≥ T/2."""
    from ftsmc_pin.metrics import NEVER, NOT_APPLICABLE, format_metrics_table

    t = np.linspace(0.0, 2.0, 201)
    q = np.full((t.size, 1), 0.5)  # never inside the band
    d_true = np.sin(10 * t)[:, None]
    with_obs = compute_metrics(make_result(t, q, d_hat=d_true + 1.0, d_true=d_true))
    without = compute_metrics(make_result(t, q))
    assert with_obs.observer_convergence_time_s is None and with_obs.dhat_rms_error is not None
    table = format_metrics_table({"obs": with_obs.as_dict(), "plain": without.as_dict()})
    lines = table.splitlines()
    header, obs_row, plain_row = lines[0], lines[2], lines[3]
    assert "RMS err t≥T/2 [rad]" in header and "max err t≥T/2 [rad]" in header
    assert "settle [s]" in header and "below 0.001 rad" in lines[-1]
    start = header.index("D̂a conv")
    assert obs_row[start:].split()[0] == NEVER
    assert plain_row[start:].split()[0] == NOT_APPLICABLE
    assert obs_row.split()[2] == NEVER and plain_row.split()[2] == NEVER  # settling
    assert NEVER in lines[-1] and NOT_APPLICABLE in lines[-1]  # the legend
