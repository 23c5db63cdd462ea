"""The implicit (backward-Euler) discretization of the FTSMC and the FVECDO (issue 17).

With s_k measured the law solves z + dt·R(z) ∋ s_k (R the reaching term with sign read as the
set-valued Sgn) and applies u_b = (s_k − z)/dt; the observer's error map is
Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1]. Checked here against scipy's brentq on an independent
transcription (tests/_oracle.py), on the nominal double integrator, and in closed loop.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from _oracle import (
    oracle_error_rate,
    oracle_implicit,
    oracle_reaching,
    oracle_reaching_at_zero,
)

from ftsmc_pin.controllers.ftsmc import FTSMC, implicit_periods, implicit_sliding
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.observer import implicit_error_step, observer_record, observer_settling_time
from ftsmc_pin.params import ObserverParams, SlidingParams
from ftsmc_pin.settling import settling_time_report

DT = 1e-3  # [s]
SLIDING = SlidingParams()  # Example 1 as printed, η = 2
VARIANTS = {
    "eq30": SLIDING,
    "smooth": SLIDING.with_overrides(smooth_sign=True),
    "eq22": SLIDING.with_overrides(reaching_law="eq22"),
    "limited": SLIDING.with_overrides(high_degree_limit=100.0),
}
# Residual of the solved inclusion, relative to |s|: the secant solver stops at a relative
# step of 1e-11 in its superlinear phase, leaving |z| within ~2e-15·|s| of the root (measured
# against brentq), and the residual |z + dt·R(z) − s| ≤ (1 + dt·R'(z))·δz plus the rounding of
# dt·R(z) ≈ s: measured ≤ 2e-15·|s|; 1e-12 is the target.
RES_TOL = 1e-12

#: A few units in the last place, relative.
ULPS = 8 * np.finfo(float).eps


def _scalar(record) -> SimpleNamespace:
    return SimpleNamespace(**{n: float(record[n]) for n in record.dtype.names})


def _random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    mags = 10.0 ** rng.uniform(-8, 6, n)
    return mags * rng.choice([-1.0, 1.0], n)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_reaching_inclusion_solved_to_1e12(variant: str) -> None:
    """z + dt·R(z) = s to 1e-12 relative (z ≠ 0), |s| ≤ dt·R(0⁺) when z = 0, z of the same sign
    as s and |z| < |s|; z agrees with brentq on the oracle's transcription."""
    sp = VARIANTS[variant]
    ctrl = FTSMC(1, DT, sliding=sp, discretization="implicit")
    rec, law = ctrl.law_gains, ctrl.law_options[0]
    g = _scalar(rec[0])
    rng = np.random.default_rng(17)
    for alpha6 in (0.6, 2.6, 9.4):
        r0 = oracle_reaching_at_zero(alpha6, g, sp)
        thr = DT * r0
        states = list(_random_states(rng, 300))
        if thr > 0:  # exactly at the Sgn threshold, and one ulp either side
            for x in (thr, np.nextafter(thr, 0.0), np.nextafter(thr, 1.0), 0.5 * thr):
                states += [x, -x]
        states += [0.0, -0.0]
        for s in states:
            z = float(implicit_sliding(s, alpha6, rec[0], law))
            # The law finds R(0⁺) as R at the smallest normal float, where ψ rounds
            # (1 + c1 − 1)·c4 rather than c1·c4: the threshold is exact to a few ulp.
            if z == 0.0:
                assert abs(s) <= thr * (1 + ULPS), (s, thr)
            else:
                assert abs(s) > thr * (1 - ULPS) and math.copysign(1, z) == math.copysign(1, s)
                assert abs(z) < abs(s)
                res = z + DT * oracle_reaching(z, alpha6, g, sp) - s
                assert abs(res) <= RES_TOL * abs(s), (s, z, res)
            ref = oracle_implicit(s, lambda x, a6=alpha6: oracle_reaching(x, a6, g, sp), r0, DT)
            assert abs(z - ref) <= RES_TOL * abs(s), (s, z, ref)


def test_observer_inclusion_solved_to_1e12() -> None:
    """z + dt·F(z) = Θ̃1[k−1] to 1e-12 relative, z = 0 iff |Θ̃1[k−1]| ≤ dt·α1 (Sgn), brentq."""
    params = ObserverParams()
    rec = observer_record(params.broadcast(1))
    g = _scalar(rec[0])
    thr = DT * g.alpha1
    rng = np.random.default_rng(7)
    states = list(_random_states(rng, 400))
    for x in (thr, np.nextafter(thr, 0.0), np.nextafter(thr, 1.0)):
        states += [x, -x]
    for x in states:
        z = float(implicit_error_step(x, rec[0], DT))
        if z == 0.0:
            assert abs(x) <= thr
        else:
            assert abs(x) > thr and math.copysign(1, z) == math.copysign(1, x)
            res = z + DT * oracle_error_rate(z, g) - x
            assert abs(res) <= RES_TOL * abs(x), (x, z, res)
        ref = oracle_implicit(x, lambda y: oracle_error_rate(y, g), g.alpha1, DT)
        assert abs(z - ref) <= RES_TOL * abs(x)


def _reaching_map_periods(s0: float, alpha6: float, rec, law, band: float) -> tuple[int, bool]:
    """Periods for s_{k+1} = s_k − dt·u_b(s_k) (the reaching dynamics ṡ = −u_b of the nominal
    double integrator, exact under ZOH) to enter |s| ≤ band; also whether |s| ever grew."""
    s, k, grew = s0, 0, False
    while abs(s) > band:
        nxt = float(implicit_sliding(s, alpha6, rec, law))
        grew |= abs(nxt) > abs(s)
        s, k = nxt, k + 1
        assert k < 10_000
    return k, grew


def _continuous_reaching_periods(s0: float, alpha6: float, g, sp) -> float:
    """∫_0^|s0| ds/R(s) / dt: the continuous-time reaching time of ṡ = −R(s), in periods."""
    from scipy.integrate import quad

    knots = [0.0] + [x for x in 10.0 ** np.arange(-6, 7) if x < abs(s0)] + [abs(s0)]
    total = sum(
        quad(lambda s: 1.0 / oracle_reaching(s, alpha6, g, sp), a, b, limit=200)[0]
        for a, b in zip(knots[:-1], knots[1:], strict=True)
    )
    return total / DT


def test_reaching_map_monotone_and_fixed_number_of_periods() -> None:
    """On ṡ = −u_b sampled exactly, |s_k| never increases from any s(0) up to 1e6 rad/s and
    reaches s = 0 exactly in a number of periods bounded independently of s(0).

    Reference: backward Euler on ṡ = −R(s) with R increasing lags the exact flow (the flow
    over one period satisfies s(dt) + dt·R(s(dt)) ≤ s_k = z + dt·R(z), so s(dt) ≤ z): the
    count is at least T_r(s0)/dt, T_r = ∫_0^|s0| ds/R the continuous reaching time, which is
    bounded in s0 (fixed time). Measured: at most 9 periods more (the last periods, where
    the exact flow's finite-time arrival is faster than the geometric approach of the steps).
    """
    ctrl = FTSMC(1, DT, sliding=SLIDING, discretization="implicit")
    rec, law = ctrl.law_gains[0], ctrl.law_options[0]
    g = _scalar(rec)
    for alpha6 in (0.6, 2.6):
        counts = []
        for s0 in np.concatenate([-np.logspace(-6, 6, 25), np.logspace(-6, 6, 25)]):
            k, grew = _reaching_map_periods(float(s0), alpha6, rec, law, 0.0)
            assert not grew
            counts.append(k)
            if abs(s0) >= 1.0:
                t_r = _continuous_reaching_periods(float(s0), alpha6, g, SLIDING)
                assert t_r <= k <= t_r + 10, (s0, alpha6, k, t_r)
        # the count saturates: measured 509 → 512 (α6 = 0.6) and 382 → 384 (2.6), 1e2 → 1e6
        assert max(counts) - counts[-9] <= 3
        sup = _continuous_reaching_periods(1e12, alpha6, g, SLIDING)  # ≈ T_r(∞)
        assert max(counts) <= sup + 10


def test_report_discrete_view_against_continuous_times() -> None:
    """The settling-time report's periods of the implicit scheme lie at or above the
    continuous-time worst cases (backward Euler lags the flow: see above) and within 10
    periods of them: reaching with α6 = α6*, ∫_0^∞ ds/R = 503.4 periods against 512; the
    observer, ∫_0^∞ dx/F (observer_settling_time) = 29.3 periods against 37."""
    from ftsmc_pin.params import example1

    observer, sliding = example1()
    report = settling_time_report(observer, sliding)
    rec = FTSMC(1, DT, sliding=sliding, discretization="implicit").law_gains[0]
    t_r = _continuous_reaching_periods(1e12, float(rec["alpha6_star"]), _scalar(rec), sliding)
    assert t_r <= report.implicit_reach_periods <= t_r + 10
    t_obs = observer_settling_time(observer) / DT
    assert t_obs <= report.implicit_obs_periods <= t_obs + 10
    assert report.dt == DT and report.discrete_s_max == 1e6
    assert 1e-6 <= report.implicit_reach_worst_s0 <= 1e6
    text = report.format()
    assert "implicit scheme" in text and f"{report.implicit_reach_periods} periods" in text
    with pytest.raises(InvalidParameter, match="dt"):
        implicit_periods(observer, sliding, dt=0.0)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_implicit_z_solves_the_inclusion_with_the_explicit_laws_R(variant: str) -> None:
    """z + dt·R(z) = s with R the compiled reaching_term itself (the function the explicit law
    applies), to RES_TOL of |s|; so the applied u_b = (s − z)/dt is R(z), the explicit term
    evaluated at the next state. The same for the observer's z with error_rate_scalar."""
    from ftsmc_pin.controllers.ftsmc import reaching_term
    from ftsmc_pin.observer import error_rate_scalar

    ctrl = FTSMC(1, DT, sliding=VARIANTS[variant], discretization="implicit")
    rec, law = ctrl.law_gains[0], ctrl.law_options[0]
    obs = observer_record(ObserverParams().broadcast(1))[0]
    tol = RES_TOL
    for s in _random_states(np.random.default_rng(5), 200):
        z = float(implicit_sliding(s, 2.6, rec, law))
        if z != 0.0:
            assert abs(z + DT * float(reaching_term(z, 2.6, rec, law)) - s) <= tol * abs(s)
        z = float(implicit_error_step(s, obs, DT))
        if z != 0.0:
            assert abs(z + DT * float(error_rate_scalar(z, obs)) - s) <= tol * abs(s)
