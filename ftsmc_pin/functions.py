"""The paper's building blocks, shared by the observer and every controller.

Each function is vectorized (NumPy broadcasting) and allocation-light; they are the only
place where sig, χ, φ and ψ are written.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def sig(x: ArrayLike, a: ArrayLike) -> FloatArray:
    r"""sig(x)^a = |x|^a · sign(x) (notation of §2.2).

    Args:
        x: input.
        a: positive exponent.
    """
    x = np.asarray(x, dtype=float)
    return np.abs(x) ** a * np.sign(x)


def chi(x: ArrayLike) -> FloatArray:
    r"""χ(x) = |x + sign(x)| (after Eq. 10 and Eq. 18).

    χ(0) = 0 and χ(x) = |x| + 1 > 1 otherwise.
    """
    x = np.asarray(x, dtype=float)
    return np.abs(x + np.sign(x))


def phi(x: ArrayLike, p: ArrayLike, lam: ArrayLike, mu: ArrayLike) -> FloatArray:
    r"""Variable exponent φ(x) = (p + λx²) / (1 + μx²) (after Eq. 10 and Eq. 18).

    With p > 1 and λ > pμ, φ(x) ≥ p and φ → λ/μ as |x| → ∞.
    """
    x2 = np.square(np.asarray(x, dtype=float))
    return (p + lam * x2) / (1.0 + mu * x2)


def chi_pow_phi_sign(x: ArrayLike, p: ArrayLike, lam: ArrayLike, mu: ArrayLike) -> FloatArray:
    r"""χ(x)^φ(x) · sign(x), the variable-exponent term of Eq. 10, 18, 22 and 30."""
    x = np.asarray(x, dtype=float)
    return chi(x) ** phi(x, p, lam, mu) * np.sign(x)


def psi(s: ArrayLike, c1: ArrayLike, c2: ArrayLike, c3: ArrayLike, c4: ArrayLike) -> FloatArray:
    r"""Variable gain ψ(s) = [1 + c1 − 1/(1 + c2|s|^c3)] · c4 (Eq. 30).

    ψ(0) = c1·c4 and ψ → (1 + c1)·c4 as |s| → ∞.
    """
    s = np.asarray(s, dtype=float)
    return (1.0 + c1 - 1.0 / (1.0 + c2 * np.abs(s) ** c3)) * c4
