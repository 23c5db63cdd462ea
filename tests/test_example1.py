"""The paper's Example 1 (inverted pendulum) end to end."""

from __future__ import annotations

import numpy as np
import pytest

from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.pendulum import IV2
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared


@pytest.fixture(scope="module")
def prepared():
    return prepare(load_scenario("paper_example1"))


@pytest.mark.parametrize("name", ["ftsmc", "li_cai", "yang_yang", "ve_standin"])
def test_each_controller_runs_from_iv1(prepared, name):
    """Every Example 1 controller runs the 10 s from IV1 and reports its metrics."""
    res = run_prepared(prepared, name)
    m = compute_metrics(res)
    assert m.status == "completed"
    assert m.rms_error_rad is not None and m.max_torque_nm is not None
    if name == "ftsmc":
        assert m.settling_time_s is not None and m.settling_time_s < 10.0
        assert m.max_error_rad < 1e-3


def test_assumption1_event_is_reported_for_iv2(prepared):
    """From IV2 = (3, 0) the angle crosses π/2 where h(x) = 0: the run records |h| < b."""
    res = run_prepared(prepared, "ftsmc", q0=np.array([IV2[0]]), v0=np.array([IV2[1]]))
    m = compute_metrics(res)
    assert m.assumption1_violations and m.assumption1_violations > 0
    assert 0 < m.assumption1_first_time_s < 2.0
    times = np.array(res.meta["assumption1_violation_times"])
    k = np.searchsorted(res.t, times)
    # at every recorded instant the angle is within b of the singular cos x1 = 0
    assert np.all(np.abs(np.cos(res.q[k, 0])) < 0.05)
