"""The paper's building blocks sig, χ, φ, χ^φ·sign and ψ against hand values and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftsmc_pin._jit import jit
from ftsmc_pin.functions import (
    backward_euler_start,
    backward_euler_step,
    chi,
    chi_pow_phi_sign,
    phi,
    psi,
    sig,
    sign,
)

# Printed gains of §4 (reaching law): p2, λ2, μ2 and c1..c4.
P2, LAM2, MU2 = 1.25, 0.25, 0.1
C1, C2, C3, C4 = 0.4, 5.0, 0.5, 1.5


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20250412)


def test_sig_hand_values() -> None:
    """sig(x)^a = |x|^a sign(x): sig(−8)^(1/3) = −2, sig(4)^(1/2) = 2, sig(0)^a = 0."""
    assert sig(-8.0, 1.0 / 3.0) == pytest.approx(-2.0, rel=1e-15)
    assert sig(4.0, 0.5) == pytest.approx(2.0, rel=1e-15)
    assert sig(0.0, 0.6) == 0.0
    assert sig(-0.0, 1.2) == 0.0


def test_sig_is_odd(rng: np.random.Generator) -> None:
    """sig(−x)^a = −sig(x)^a for any exponent (exact: |x| and sign are computed exactly)."""
    x = rng.normal(scale=10.0, size=200)
    a = rng.uniform(0.1, 3.0, size=200)
    np.testing.assert_array_equal(sig(-x, a), -sig(x, a))


def test_chi_zero_only_at_origin() -> None:
    """χ(0) = 0 and χ(x) = |x| + 1 > 1 for every x ≠ 0, down to the smallest doubles."""
    assert chi(0.0) == 0.0
    x = np.array([-1e300, -3.0, -1e-300, 5e-324, 1e-12, 0.7, 1e300])
    np.testing.assert_array_equal(chi(x), np.abs(x) + 1.0)
    assert np.all(chi(x) >= 1.0)
    assert np.all(chi(np.array([-2.5, 2.5])) > 1.0)


def test_phi_hand_values_and_limits() -> None:
    """φ(0) = p, φ(1) = (p + λ)/(1 + μ), φ → λ/μ as |x| → ∞."""
    assert phi(0.0, P2, LAM2, MU2) == P2
    assert phi(1.0, 1.3, 0.4, 0.1) == pytest.approx(1.7 / 1.1, rel=1e-15)
    # at |x| = 1e6, φ differs from λ/μ by (λ/μ − p)/(1 + μx²) ≈ 1e-11
    assert phi(1e6, P2, LAM2, MU2) == pytest.approx(LAM2 / MU2, rel=1e-10)


def test_phi_at_least_p_when_lambda_exceeds_p_mu(rng: np.random.Generator) -> None:
    """With p > 1 and λ > pμ, φ(x) ≥ p everywhere (the step φ ≥ p of Eq. 12 and 32)."""
    x = np.concatenate([rng.normal(scale=s, size=500) for s in (1e-3, 1.0, 1e3)])
    for p, lam, mu in [(1.3, 0.4, 0.1), (P2, LAM2, MU2), (1.01, 5.0, 4.9)]:
        assert np.all(phi(x, p, lam, mu) >= p)


def test_phi_drops_below_p_when_lambda_below_p_mu() -> None:
    """The constraint is needed: with λ < pμ, φ(x) < p away from the origin."""
    assert phi(3.0, 1.3, 0.1, 0.1) < 1.3


def test_chi_pow_phi_sign_values() -> None:
    """χ^φ sign at 0, ±1 and its lower bounds |x|^p and 1 used in Eq. 12 and 32."""
    assert chi_pow_phi_sign(0.0, P2, LAM2, MU2) == 0.0
    expected = 2.0 ** ((P2 + LAM2) / (1 + MU2))
    assert chi_pow_phi_sign(1.0, P2, LAM2, MU2) == pytest.approx(expected, rel=1e-15)
    assert chi_pow_phi_sign(-1.0, P2, LAM2, MU2) == pytest.approx(-expected, rel=1e-15)
    x = np.logspace(-8, 3, 300)
    mag = chi_pow_phi_sign(x, P2, LAM2, MU2)
    assert np.all(mag >= x**P2)
    assert np.all(mag >= 1.0)
    np.testing.assert_array_equal(chi_pow_phi_sign(-x, P2, LAM2, MU2), -mag)


def test_psi_hand_values_and_range(rng: np.random.Generator) -> None:
    """ψ(0) = c1c4, ψ(1) = (1 + c1 − 1/(1 + c2))c4, c1c4 ≤ ψ < (1 + c1)c4, even, increasing."""
    assert psi(0.0, C1, C2, C3, C4) == pytest.approx(C1 * C4, rel=1e-15)
    assert psi(1.0, C1, C2, C3, C4) == pytest.approx((1 + C1 - 1 / (1 + C2)) * C4, rel=1e-15)
    s = np.sort(np.abs(rng.normal(scale=100.0, size=1000)))
    values = psi(s, C1, C2, C3, C4)
    assert np.all(values >= C1 * C4)
    assert np.all(values < (1 + C1) * C4)
    assert np.all(np.diff(values) >= 0)
    np.testing.assert_array_equal(psi(-s, C1, C2, C3, C4), values)
    # far away ψ → (1 + c1)c4: at |s| = 1e12 the gap is c4/(1 + c2·1e6) ≈ 3e-7
    assert psi(1e12, C1, C2, C3, C4) == pytest.approx((1 + C1) * C4, rel=1e-6)


@jit
def _cubic_sgn(x, k):
    """R(x) = k·sign(x) + x³: odd, increasing, a jump of 2k at 0."""
    return k * sign(x) + x**3


@jit
def _solve_cubic(s, dt, k):
    st = backward_euler_start(s, dt)
    n = 0
    while not st.done:
        st = backward_euler_step(st, _cubic_sgn(st.x, k))
        n += 1
    return st.x, n


def test_backward_euler_solves_the_inclusion_for_any_rate() -> None:
    """The shared solver, on an R of its own (k·Sgn(x) + x³): z = 0 iff |s| ≤ dt·k, else
    z + dt·R(z) = s to 4 ulp of |s| (brentq on the same R agrees), |z| < |s|, the sign of s;
    from 1e-6 to 1e6 within 30 evaluations of R."""
    from scipy.optimize import brentq

    dt, k = 1e-3, 0.7
    rng = np.random.default_rng(3)
    for s in np.concatenate([10.0 ** rng.uniform(-6, 6, 200), [dt * k, np.nextafter(dt * k, 1)]]):
        for sgn in (1.0, -1.0):
            z, n = _solve_cubic(sgn * s, dt, k)
            assert n <= 30
            if s <= dt * k:
                assert z == 0.0
                continue
            assert np.sign(z) == sgn and abs(z) < s
            res = abs(z) + dt * (k + abs(z) ** 3) - s
            assert abs(res) <= 4 * np.finfo(float).eps * s, (s, z, res)
            ref = brentq(lambda x, s=s: x + dt * (k + x**3) - s, 0.0, s, xtol=1e-300, rtol=1e-15)
            assert abs(abs(z) - ref) <= 4 * np.finfo(float).eps * s
    assert math.isnan(_solve_cubic(math.nan, dt, k)[0])
