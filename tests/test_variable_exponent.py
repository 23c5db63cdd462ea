"""The variable-exponent reaching-law stand-in (not Moulay et al.'s law)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _pendulum_loop import DT, Trace, closed_loop, reference, settling_time

from ftsmc_pin.controllers.variable_exponent import (
    VariableExponentParams,
    VariableExponentStandIn,
)
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.interfaces import Measurement
from ftsmc_pin.pendulum import IV1, IV2, IV3, Pendulum, PendulumParams


def sliding(trace: Trace, c: float) -> np.ndarray:
    """s = Ξ2 + c Ξ1 along a trace, with ẏ_des = (π/2) cos(πt/2)."""
    xi2 = trace.v - (math.pi / 2) * np.cos(math.pi / 2 * trace.t)
    return xi2 + c * trace.xi1


def test_exponent_rises_from_p_to_lambda_over_mu():
    """a(0) = p = 5/3, a(s) >= p for all s, a(s) → λ/μ = 2.5 as |s| → ∞."""
    ctrl = VariableExponentStandIn(1, DT)
    s = np.linspace(-50, 50, 2001)
    a = ctrl.exponent(s)
    assert ctrl.exponent(0.0) == pytest.approx(5 / 3, rel=1e-15)
    assert np.all(a >= 5 / 3 - 1e-15)  # 1e-15: rounding of the quotient
    # (p + λs²)/(1 + μs²) − λ/μ = (p − λ/μ)/(1 + μs²): 1e6 gives 2.5 − (5/6)/(1 + 1e11).
    assert ctrl.exponent(1e6) == pytest.approx(2.5 - (2.5 - 5 / 3) / (1 + 0.1e12), rel=1e-12)


def test_closed_loop_reaching_law_is_exact():
    """Along the true vector field ṡ = D_a − R(s), R(s) = k1 sig^a(s) + k2 sig^b + k' tanh."""
    plant = Pendulum()
    ctrl = VariableExponentStandIn(1, DT)
    rng = np.random.default_rng(3)
    for _ in range(25):
        t, x1, x2 = rng.uniform(0, 4), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
        ref = reference(t)
        meas = Measurement(t=t, q=np.array([x1]), v=np.array([x2]), tau_applied=np.zeros(1))
        u = ctrl.update(meas, ref, plant)
        xi1, xi2 = x1 - ref.q[0], x2 - ref.v[0]
        xi2_dot = plant.forward_dynamics(meas.q, meas.v, u)[0] - ref.a[0]
        s = xi2 + 5.0 * xi1
        assert ctrl.signals.s[0] == pytest.approx(s, abs=1e-15)
        # s is linear, so ṡ = Ξ̇2 + c Ξ2 exactly; 1e-10 absolute: |terms| <= ~1e3 here.
        expected = plant.lumped_disturbance(meas.q, meas.v)[0] - ctrl.reaching(s)
        assert xi2_dot + 5.0 * xi2 == pytest.approx(expected, abs=1e-10)


@pytest.mark.parametrize("iv", [IV1, IV2, IV3])
def test_disturbance_free_reaching_within_fixed_time_bound(iv):
    """Without D_a, |s| is ~0 by T = 1/(k1(p − 1)) + 1/(k2(1 − b)) = 1.5 + 2.25 s, any s(0)."""
    ctrl = VariableExponentStandIn(1, DT)
    trace = closed_loop(ctrl, Pendulum(PendulumParams(disturbance=False)), iv, 5.0)
    assert not trace.diverged
    s = sliding(trace, ctrl.params.c)
    bound = 1 / (1.0 * (5 / 3 - 1)) + 1 / (1.0 * (1 - 5 / 9))
    # s(0) = 3.9, 13.4, 24.4. Measured max |s| after the bound 8.7e-5: the held force lets s
    # drift by O(dt) per period as ÿ_des changes, hence 1e-3 rather than 0.
    assert np.max(np.abs(s[trace.t >= bound])) < 1e-3


@pytest.mark.parametrize("iv", [IV1, IV2, IV3])
def test_converges_to_boundary_layer_with_disturbance(iv):
    """With D_a, |Ξ1| <= s*/c for t >= 5 s, where R(s*) = max|D_a| = 2 gives s* ≈ 0.035."""
    ctrl = VariableExponentStandIn(1, DT)
    trace = closed_loop(ctrl, Pendulum(), iv, 10.0)
    assert not trace.diverged
    # R(0.035) = 2 tanh(1.75) + 0.035^(5/9) + ... ≈ 2.04 > 2: |s| ends below 0.035, and on
    # Ξ̇1 = −c Ξ1 + s this leaves |Ξ1| <= 0.035/5 = 7e-3. Measured: max |Ξ1| 2.67e-3 and
    # RMS 1.36e-3 rad over t >= 5 s for every IV; |Ξ1| < 1e-3 is not held under D_a.
    assert ctrl.reaching(0.035) > 2.0
    steady = trace.t >= 5.0
    assert np.max(np.abs(trace.xi1[steady])) < 0.035 / 5.0
    assert math.isinf(settling_time(trace, 1e-3)) or settling_time(trace, 1e-3) > 5.0


def test_name_and_label_say_stand_in():
    """The controller is never labelled as Moulay et al.'s."""
    ctrl = VariableExponentStandIn(1, DT)
    assert ctrl.name == "ve_standin"
    assert ctrl.label == "Variable-exponent stand-in (not Moulay et al.)"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"c": 0.0}, "invalid c"),
        ({"p": 1.0}, r"p = 1.0: must be > 1 \(the exponent a\(0\) = p"),
        ({"lam": 0.1}, "must be > p·mu"),
        ({"mu": 0.0}, "invalid mu"),
        ({"b": 1.0}, r"must lie in \(0, 1\)"),
        ({"k": -1.0}, r"k = -1.0: must be >= 0 \(choose k'"),
        ({"k1": float("inf")}, "finite real number"),
    ],
)
def test_invalid_params_raise(kwargs: dict, match: str):
    """Gains that break a(s) >= p > 1 or the reaching law's constraints are rejected."""
    with pytest.raises(InvalidParameter, match=match):
        VariableExponentParams(**kwargs)


def test_from_dict_rejects_unknown_keys():
    """from_dict builds known keys and rejects unknown ones, listing the valid keys."""
    assert VariableExponentParams.from_dict({"c": 2.0}).c == 2.0
    with pytest.raises(ScenarioError, match="unknown ve_standin key.*valid keys are: c, k1"):
        VariableExponentParams.from_dict({"lambda": 0.3})
