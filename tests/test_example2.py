"""The paper's Example 2 end to end: the acceptance tests of the main job."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ftsmc_pin import bounds
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.params import example2
from ftsmc_pin.scenario import ControllerSpec, load_scenario, prepare, run_prepared


@pytest.fixture(scope="module")
def ftsmc_run():
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"])
    return run_prepared(prep, "ftsmc")


def test_ftsmc_settles_within_the_bound(ftsmc_run):
    """FTSMC: max |Ξ1| < 1e-3 rad within T' (Eq. 24, derived T'_s) and steady RMS < 1e-4 rad."""
    m = compute_metrics(ftsmc_run, band=1e-3)
    assert m.status == "completed"
    _, sliding = example2()
    t_bound = bounds.t_total(sliding)
    assert m.settling_time_s is not None and m.settling_time_s < t_bound
    assert m.rms_error_rad < 1e-4


def test_observer_matches_the_true_disturbance_one_period_earlier(ftsmc_run):
    """After T_Obs, D̂a[k] equals D_a[k−1] (the instant of its finite-difference acceleration)
    within 1 % of RMS |D_a| on each joint."""
    res = ftsmc_run
    t_obs = res.meta["t_obs"]
    after = np.flatnonzero(res.t >= t_obs)
    lag = res.d_hat[after] - res.d_true[after - 1]
    rms_lag = np.sqrt(np.mean(lag**2, axis=0))
    rms_d = np.sqrt(np.mean(res.d_true[after] ** 2, axis=0))
    assert np.all(rms_lag < 0.01 * rms_d), (rms_lag, rms_d)
    m = compute_metrics(res)
    assert m.dhat_rms_error is not None and all(e > 0 for e in m.dhat_rms_error)


@pytest.mark.parametrize("name", ["boukattaya", "computed_torque"])
def test_baselines_run_on_example2(name):
    """Each Example 2 baseline runs (2 s) and reports its metrics."""
    prep = prepare(load_scenario("paper_example2"), controllers=[name], duration=2.0)
    res = run_prepared(prep, name)
    m = compute_metrics(res)
    assert m.status == "completed"
    assert np.isfinite(m.max_torque_nm) and m.rms_error_rad < 0.1


@pytest.mark.parametrize("theta0", [0.1, 1.0, 10.0])
def test_observer_started_wrong_converges_in_the_closed_loop(theta0):
    """An FVECDO started with Θ̃1(0) = θ0 inside the Example 2 loop brings |Θ̃1| below 3e-3 rad/s
    (above its sampled chatter, 5.8e-4 measured) before T_Obs (Eq. 13), whatever θ0."""
    sc = load_scenario("paper_example2")
    spec = ControllerSpec(
        type="ftsmc", name="ftsmc", options={"preset": "example2", "theta1_hat0": -theta0}
    )
    prep = prepare(replace(sc, controllers=(spec,)), duration=1.0)
    res = run_prepared(prep, "ftsmc")
    assert res.status == "completed"
    assert abs(res.obs_error[0, 0] - theta0) < 1e-12  # the observer did start wrong
    worst = np.max(np.abs(res.obs_error), axis=1)
    entry = res.t[np.flatnonzero(worst >= 3e-3)[-1] + 1]
    assert entry < bounds.t_obs(example2()[0])
    assert entry < 0.05  # measured 7-20 ms from 0.1-12 rad/s: the fixed-time behaviour


def test_sampled_observer_diverges_beyond_its_far_field_limit():
    """At 1 ms the sampled FVECDO diverges from Θ̃1(0) = 13 rad/s (PAPER-NOTES item 9: one
    period of the χ^φ term overshoots; the limit measured in test_observer is 12.5 rad/s)."""
    sc = load_scenario("paper_example2")
    spec = ControllerSpec(
        type="ftsmc", name="ftsmc", options={"preset": "example2", "theta1_hat0": -13.0}
    )
    res = run_prepared(prepare(replace(sc, controllers=(spec,)), duration=1.0), "ftsmc")
    assert res.status == "diverged"


def test_ftsmc_with_an_ideal_accelerometer_runs_and_tracks():
    """acceleration = "measured" with [simulation] accelerometer = true: the observer gets the
    true acceleration; Example 2 (2 s) still settles below 1e-3 rad."""
    sc = load_scenario("paper_example2")
    spec = ControllerSpec(
        type="ftsmc", name="ftsmc", options={"preset": "example2", "acceleration": "measured"}
    )
    sc = replace(sc, controllers=(spec,), options=replace(sc.options, accelerometer=True))
    res = run_prepared(prepare(sc, duration=2.0), "ftsmc")
    m = compute_metrics(res)
    assert m.status == "completed" and m.settling_time_s is not None
