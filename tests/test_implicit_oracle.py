"""The compiled implicit FTSMC + FVECDO against the NumPy transcription solved by brentq.

The harness of tests/test_laws_oracle.py (a coupled 3-joint model whose M0 and g change every
period, the same inputs to both) with ``discretization="implicit"``: the oracle solves each
joint's inclusion z + dt·R(z) ∋ s and z + dt·F(z) ∋ Θ̃1 with scipy's brentq on its own
transcription of R (Eq. 30/22) and F (Eq. 9–10). Tolerance: both solve to ~1e-15 relative, and
u_b = (s − z)/dt divides that by dt = 1e-3: 1e-12 of the torque's scale, as for the explicit
laws.
"""

from __future__ import annotations

import numpy as np
import pytest
from _oracle import OracleFTSMC
from test_laws_oracle import (
    DT,
    NV,
    OBSERVER,
    OBSERVER_PER_JOINT,
    SLIDING2,
    SLIDING_PER_JOINT,
    _compare,
)

from ftsmc_pin.controllers.ftsmc import FTSMC
from ftsmc_pin.params import SlidingParams

CASES = {
    "eq30": (SLIDING2, {}),
    "eq30-example1": (SlidingParams(), {}),
    "eq22": (SLIDING2.with_overrides(reaching_law="eq22", alpha4=1.3), {}),
    "smooth_sign": (SLIDING2.with_overrides(smooth_sign=True), {}),
    "high_degree_limit": (SLIDING2.with_overrides(high_degree_limit=3.0), {}),
    "per_joint_gains": (SLIDING2.with_overrides(alpha5=(1.0, 2.0, 0.5), eta=(2.0, 1.0, 0.0)), {}),
    "observer_far_off": (SLIDING2, {"theta1_hat0": 40.0}),  # beyond the explicit 12.5 rad/s
    "far_states": (SLIDING2, {"scale": 60.0}),  # |s| up to ~1e2 rad/s: the solve is exercised
}


def _pair(sliding: SlidingParams, theta1_hat0=None, observer=OBSERVER):
    ctrl = FTSMC(NV, DT, observer=observer, sliding=sliding, t_obs=0.15,
                 theta1_hat0=theta1_hat0, discretization="implicit")  # fmt: skip
    hat0 = None if theta1_hat0 is None else np.full(NV, float(theta1_hat0))
    oracle = OracleFTSMC(observer.broadcast(NV), sliding.broadcast(NV), sliding, DT, 0.15,
                         theta1_hat0=hat0, implicit=True)  # fmt: skip
    return ctrl, oracle


@pytest.mark.parametrize("case", sorted(CASES))
def test_implicit_ftsmc_matches_the_transcription(case: str) -> None:
    """τ, s, D̂a and Θ̃1 of the implicit law, period by period, against brentq's solution."""
    sliding, extra = CASES[case]
    ctrl, oracle = _pair(sliding, extra.get("theta1_hat0"))
    _compare(ctrl, oracle, seed=11, scale=extra.get("scale", 1.0))


@pytest.mark.parametrize("law", ["eq30", "eq22"])
def test_implicit_ftsmc_with_per_joint_gains_everywhere(law: str) -> None:
    """Every gain non-default and different per joint, far states (|s| up to ~1e2 rad/s) and
    an observer started 40 rad/s off: both implicit solves use each joint's own gains."""
    sliding = SLIDING_PER_JOINT.with_overrides(reaching_law=law, alpha4=(1.3, 0.9, 2.0))
    ctrl, oracle = _pair(sliding, theta1_hat0=40.0, observer=OBSERVER_PER_JOINT)
    _compare(ctrl, oracle, seed=11, scale=30.0)


@pytest.mark.parametrize("gain", ["alpha5", "alpha1"])
def test_a_one_term_change_of_the_implicit_law_is_caught(gain: str) -> None:
    """Tripling a gain of the compiled record (reaching law, observer) breaks the agreement."""
    ctrl, oracle = _pair(SLIDING2, theta1_hat0=5.0)
    ctrl.law_gains[gain] *= 3.0
    with pytest.raises(AssertionError):
        _compare(ctrl, oracle, seed=11)


def test_implicit_and_explicit_differ() -> None:
    """The option reaches the law: the explicit law does not match the implicit oracle."""
    ctrl = FTSMC(NV, DT, observer=OBSERVER, sliding=SLIDING2, t_obs=0.15)
    _, oracle = _pair(SLIDING2)
    with pytest.raises(AssertionError):
        _compare(ctrl, oracle, seed=11)
