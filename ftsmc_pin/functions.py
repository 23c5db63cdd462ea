"""The paper's building blocks, shared by the observer and every controller.

Each block is written once, as a scalar function compiled into a NumPy ufunc
(:func:`ftsmc_pin._jit.ufunc`): from Python it broadcasts over arrays like any ufunc, and
inside the compiled control laws it is an ordinary scalar function. These are the only places
where sig, χ, φ, χ^φ and ψ are written.
"""

from __future__ import annotations

import math

from ._jit import ufunc


@ufunc
def sign(x):
    """sign(x) ∈ {−1, 0, 1} (NaN for NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x * 0.0  # 0 for ±0, NaN for NaN


@ufunc
def sig(x, a):
    r"""sig(x)^a = |x|^a · sign(x) (notation of §2.2).

    Args:
        x: input.
        a: positive exponent.
    """
    return abs(x) ** a * sign(x)


@ufunc
def chi(x):
    r"""χ(x) = |x + sign(x)| (after Eq. 10 and Eq. 18): χ(0) = 0, χ(x) = |x| + 1 otherwise."""
    return abs(x + sign(x))


@ufunc
def phi(x, p, lam, mu):
    r"""Variable exponent φ(x) = (p + λx²) / (1 + μx²) (after Eq. 10 and Eq. 18).

    With p > 1 and λ > pμ, φ(x) ≥ p and φ → λ/μ as |x| → ∞.
    """
    x2 = x * x
    return (p + lam * x2) / (1.0 + mu * x2)


@ufunc
def chi_pow_phi(x, p, lam, mu):
    r"""χ(x)^φ(x), the variable-exponent magnitude of Eq. 10, 18, 22 and 30."""
    return chi(x) ** phi(x, p, lam, mu)


@ufunc
def chi_pow_phi_sign(x, p, lam, mu):
    r"""χ(x)^φ(x) · sign(x), the variable-exponent term of Eq. 10, 18, 22 and 30."""
    return chi_pow_phi(x, p, lam, mu) * sign(x)


@ufunc
def psi(s, c1, c2, c3, c4):
    r"""Variable gain ψ(s) = [1 + c1 − 1/(1 + c2|s|^c3)] · c4 (Eq. 30).

    ψ(0) = c1·c4 and ψ → (1 + c1)·c4 as |s| → ∞.
    """
    return (1.0 + c1 - 1.0 / (1.0 + c2 * abs(s) ** c3)) * c4


@ufunc
def smooth_sign(x, width):
    r"""tanh(x/ε), the boundary-layer sign used by every smoothed law; sign(x) when ε = 0."""
    if width > 0.0:
        return math.tanh(x / width)
    return sign(x)
