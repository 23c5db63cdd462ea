"""Li & Cai's fixed-time SMC as printed in Example 1 (Eq. 43–45)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _pendulum_loop import DT, closed_loop, s_dot_along_closed_loop, settling_time

from ftsmc_pin.controllers.li_cai import LiCai, LiCaiParams, smooth_reaching
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.functions import sig
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample
from ftsmc_pin.pendulum import IV1, IV2, Pendulum, PendulumParams


def test_reaching_fraction_is_tanh():
    """k'(e^(ρ̄s) − 1)/(e^(ρ̄s) + 1) of Eq. 44 equals k' tanh(ρ̄s/2)."""
    s = np.linspace(-0.2, 0.2, 41)
    frac = 2.0 * (np.exp(100 * s) - 1) / (np.exp(100 * s) + 1)
    expected = sig(s, 5 / 3) + sig(s, 5 / 9) + frac
    # 1e-12: e^20 ≈ 5e8 loses ~1e-16·5e8 relative in the fraction at the ends.
    np.testing.assert_allclose(smooth_reaching(s, 1, 1, 5 / 3, 5 / 9, 2, 100), expected, atol=1e-12)


def test_closed_loop_sliding_dynamics_match_derivation():
    """Along the true vector field, ṡ = −ā1b1|Ξ1|^(b1−1)s + ā2|z|^(1−1/b2)(D_a − R(s))."""
    plant = Pendulum()
    ctrl = LiCai(1, DT)
    p = ctrl.params
    rng = np.random.default_rng(7)
    for _ in range(25):
        t = rng.uniform(0, 4)
        x1, x2 = rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
        s_dot_fd, xi1, xi2, s, d_a = s_dot_along_closed_loop(ctrl, plant, t, x1, x2, eps=1e-6)
        z = xi2 + p.a1 * sig(xi1, p.b1)
        r = smooth_reaching(s, p.c1, p.c2, p.o1, p.o2, p.k, p.rho)
        s_dot = -p.a1 * p.b1 * abs(xi1) ** (p.b1 - 1) * s + p.a2 * abs(z) ** (1 - 1 / p.b2) * (
            d_a - r
        )
        # Central difference, step 1e-6: truncation O(eps²)·|s'''| and rounding ~1e-16/eps.
        assert s_dot_fd == pytest.approx(s_dot, rel=1e-6, abs=1e-6)
        assert ctrl.signals.s[0] == pytest.approx(s, abs=1e-15)


def test_converges_from_iv1_to_the_disturbance_boundary_layer():
    """From IV1, as printed, |Ξ1| enters the k'-tanh boundary layer and stays in it."""
    trace = closed_loop(LiCai(1, DT), Pendulum(), IV1, 10.0)
    assert not trace.diverged
    steady = trace.t >= 5.0
    rms = float(np.sqrt(np.mean(trace.xi1[steady] ** 2)))
    # Measured: rms 6.5e-3 rad, max 1.26e-2 rad over t >= 5 s, |Ξ1| < 2e-2 from 1.08 s on;
    # |Ξ1| < 1e-3 is never reached while D_a acts. Bound from the boundary layer: rejecting
    # |D_a| <= 2 needs R(s) ≈ 2, i.e. |s| ≈ 0.02, hence |Ξ1| <= 0.02^(1/b1) ≈ 0.028 rad.
    assert np.max(np.abs(trace.xi1[steady])) < 0.02 ** (1 / 1.1)
    assert rms < 0.02 ** (1 / 1.1)
    assert settling_time(trace, 0.02 ** (1 / 1.1)) < 2.0
    assert math.isinf(settling_time(trace, 1e-3))


def test_without_disturbance_settles_below_1e3_within_2s():
    """With D_a = 0 the residual boundary layer vanishes: |Ξ1| < 1e-3 rad from ~1.4 s on."""
    trace = closed_loop(LiCai(1, DT), Pendulum(PendulumParams(disturbance=False)), IV1, 5.0)
    assert not trace.diverged
    # Measured 1.38 s; 2 s leaves room for the 1 ms sampling.
    assert settling_time(trace, 1e-3) < 2.0


def test_iv2_crosses_half_pi_and_assumption1_violation_is_flagged():
    """From IV2 = (3, 0) the angle crosses π/2 (h = 0) and assumption1_violated flags it."""
    plant = Pendulum()
    trace = closed_loop(LiCai(1, DT), plant, IV2, 3.0)
    assert not trace.diverged
    above = trace.q > math.pi / 2
    crossings = np.nonzero(above[:-1] & ~above[1:])[0]
    assert crossings.size >= 1
    b = 0.05
    # |h| < b is a band of ≈ 2·b·0.5·(4/3)·1.1 ≈ 0.073 rad around π/2: a sample falls in it if
    # the angle moves less than that per period, i.e. |x2| < 73 rad/s near the crossing.
    k = crossings[0]
    assert np.max(np.abs(trace.v[max(k - 50, 0) : k + 50])) * DT < 0.073
    flags = np.array([plant.assumption1_violated([x], b) for x in trace.q])
    assert flags[max(k - 50, 0) : k + 50].any()
    # Measured: the loop then tracks; peak |u| ≈ 2.6e3 N at the crossing (1/h blows up).
    assert np.max(np.abs(trace.xi1[trace.t >= 2.0])) < 0.02 ** (1 / 1.1)


class DecoupledModel:
    """A decoupled model: g_j = a_j q_j + b_j v_j, h = diag(h_j)."""

    def __init__(self, a, b, h) -> None:
        self.a, self.b, self.h = np.asarray(a), np.asarray(b), np.asarray(h)

    @property
    def nv(self) -> int:
        return self.a.size

    def terms(self, q, v) -> NominalTerms:
        return NominalTerms(
            g=self.a * q + self.b * v, h=np.diag(self.h), h_inv=np.diag(1.0 / self.h)
        )


def test_vectorized_over_joints_matches_single_joint():
    """For nv = 2 with a decoupled model, each joint's force equals the nv = 1 law."""
    a, b, h = np.array([1.0, -3.0]), np.array([0.2, -2.0]), np.array([1.5, 0.5])
    q, v = np.array([0.3, -0.4]), np.array([1.0, 0.2])
    ref = ReferenceSample(q=np.array([0.1, 0.2]), v=np.array([0.0, 0.5]), a=np.array([1.0, -1]))
    both = LiCai(2, DT).update(Measurement(0.0, q, v, np.zeros(2)), ref, DecoupledModel(a, b, h))
    for j in range(2):
        one = LiCai(1, DT).update(
            Measurement(0.0, q[j : j + 1], v[j : j + 1], np.zeros(1)),
            ReferenceSample(q=ref.q[j : j + 1], v=ref.v[j : j + 1], a=ref.a[j : j + 1]),
            DecoupledModel(a[j : j + 1], b[j : j + 1], h[j : j + 1]),
        )
        # 1e-14 relative: the same operations in the same order, up to BLAS rounding.
        assert both[j] == pytest.approx(one[0], rel=1e-14)


def test_defaults_and_names_are_example1s():
    """Defaults are ā1 = 3, ā2 = 0.1, b1 = b2 = 1.1, c = 1, o = 5/3, 5/9, k' = 2, ρ̄ = 100."""
    p = LiCaiParams()
    assert (p.a1, p.a2, p.b1, p.b2, p.c1, p.c2) == (3.0, 0.1, 1.1, 1.1, 1.0, 1.0)
    assert (p.o1, p.o2, p.k, p.rho) == (5 / 3, 5 / 9, 2.0, 100.0)
    ctrl = LiCai(1, DT)
    assert (ctrl.name, ctrl.label) == ("li_cai", "Li & Cai (fixed-time)")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"a1": 0.0}, "invalid a1"),
        ({"a2": -1.0}, "invalid a2"),
        ({"b1": 0.9}, "b1 = 0.9: must be >= 1"),
        ({"b2": 0.5}, "b2 = 0.5: must be >= 1"),
        ({"o1": 1.0}, r"o1 = 1.0: must be > 1 \(the fast far-field term\)"),
        ({"o2": 1.0}, r"o2 = 1.0: must lie in \(0, 1\) \(the finite-time"),
        ({"k": -1.0}, r"k = -1.0: must be >= 0 \(choose k' >= the bound"),
        ({"rho": 0.0}, "invalid rho"),
        ({"c1": float("nan")}, "finite real number"),
    ],
)
def test_invalid_params_raise(kwargs: dict, match: str):
    """Gains outside the law's constraints are rejected, naming the constraint."""
    with pytest.raises(InvalidParameter, match=match):
        LiCaiParams(**kwargs)


def test_from_dict_rejects_unknown_keys():
    """from_dict builds known keys and rejects unknown ones, listing the valid keys."""
    assert LiCaiParams.from_dict({"a1": 2.0}).a1 == 2.0
    with pytest.raises(ScenarioError, match="unknown li_cai key.*valid keys are: a1, a2"):
        LiCaiParams.from_dict({"alpha": 2.0})
