r"""Settling-time bounds of the paper, as functions of the parameters.

All Lyapunov functions are V = ½x² (x = Θ̃1, s or Ξ1), so |x|^k = 2^(k/2) V^(k/2): the
exponents below are V-exponents, as in Lemma 1.

* Lemma 1 / Eq. (5): V̇ ≤ −αV^q1 − βV^q2 ⇒ T ≤ 1/(α(1 − q1)) + 1/(β(q2 − 1)).
* The exact worst case of V̇ = −αV^p − βV^q (p < 1 < q) is
  ∫₀^∞ dV/(αV^p + βV^q) = π(α/β)^m / (α(q − p) sin(πm)), m = (1 − p)/(q − p)
  (Parsegov et al. 2012; Aldana-López et al. 2019), never above Lemma 1's bound.
* Observer (Eq. 12–13): β1 = α1 2^((p1+1)/2), β2 = 2α2, β3 = α3 2^((Υ+1)/2),
  T_Obs = 2/(β2(1 − Υ)) ln(1 + β2/β3) + 2/(β1(p1 − 1)).
* Reaching, Eq. (22) law (Eq. 23, 27): β4 = α4 2^((p2+1)/2), β5 = 2α5 (the paper's Eq. 27
  prints "β2" — a typo), β6 = α6*√2, T'_r = 2/β5 ln(1 + β5/β6) + 2/(β4(p2 − 1)).
* Sliding (Eq. 29): κ1 = ϑ1 2^((Ω+1)/2), κ2 = √2 ϑ2 (the paper's χ1, χ2). Lemma 1 with
  exponents ½ and (Ω+1)/2 gives T'_s = 2/κ2 + 2/(κ1(Ω − 1)) (used here; PAPER-NOTES item 7);
  Eq. (24) prints 2/(κ1(Ω + 1)) + 2/κ2 (offered for comparison). T' = T'_r + T'_s (Eq. 24).
* Practical, Eq. (30) law (Eq. 33–41): ι = c1c4, κ3 = ι 2^((p2+1)/2), κ4 = 2α5,
  κ5 = α6*√2 (the paper's χ3, χ4, χ5, renamed so they do not collide with the function χ),
  residual term α6 ϖ ν1 with ϖ = 0.2785 (Lemma 2), δ0 ∈ (0, 1).

Gains may be per joint; every function of parameters returns the worst joint (the largest
time, the largest residual radius).

This module holds the closed forms, functions of the parameters only, and imports no law. The
settling times that the compiled laws themselves give live with those laws
(`observer.observer_settling_time`, `controllers.ftsmc.reaching_settling_time`,
`controllers.ftsmc.implicit_periods`, which integrate or iterate the laws' own F and R), and
`ftsmc_pin.settling` reports them beside these bounds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidParameter
from .params import ObserverParams, SlidingParams

#: ϖ of Lemma 2: 0 ≤ |l| − l·tanh(l/ς) ≤ ϖς. The paper's condition ϖ = e^(−1/ϖ) has no
#: positive root; 0.2785 is the root of ϖ = e^(−(ϖ + 1)), the constant of this inequality.
VARPI = 0.2785


def _arr(x: ArrayLike) -> np.ndarray:
    return np.atleast_1d(np.asarray(x, dtype=float))


def _check_delta0(delta0: float) -> None:
    if not 0.0 < delta0 < 1.0:
        raise InvalidParameter("delta0", delta0, "needs 0 < δ0 < 1 (Eq. 34–36)")


# --- generic bounds -------------------------------------------------------------------------


def lemma1_bound(alpha: float, beta: float, q1: float, q2: float) -> float:
    r"""Lemma 1 / Eq. (5): T ≤ 1/(α(1 − q1)) + 1/(β(q2 − 1)) for V̇ ≤ −αV^q1 − βV^q2 [s].

    Args:
        alpha, beta: positive gains [1/s · V^(1−q)].
        q1: exponent in (0, 1).
        q2: exponent > 1.
    """
    if not (alpha > 0 and beta > 0):
        raise InvalidParameter("alpha, beta", (alpha, beta), "Lemma 1 needs α, β > 0")
    if not (0 < q1 < 1 < q2):
        raise InvalidParameter("q1, q2", (q1, q2), "Lemma 1 needs 0 < q1 < 1 < q2")
    return 1.0 / (alpha * (1.0 - q1)) + 1.0 / (beta * (q2 - 1.0))


def exact_bound(alpha: float, p: float, beta: float, q: float) -> float:
    r"""Exact ∫₀^∞ dV/(αV^p + βV^q) = π(α/β)^m / (α(q − p) sin(πm)), m = (1−p)/(q−p) [s].

    The supremum over V(0) of the settling time of V̇ = −αV^p − βV^q (0 ≤ p < 1 < q).
    """
    if not (alpha > 0 and beta > 0):
        raise InvalidParameter("alpha, beta", (alpha, beta), "needs α, β > 0")
    if not (0 <= p < 1 < q):
        raise InvalidParameter("p, q", (p, q), "needs 0 ≤ p < 1 < q")
    m = (1.0 - p) / (q - p)
    return math.pi * (alpha / beta) ** m / (alpha * (q - p) * math.sin(math.pi * m))


def quadrature_bound(
    terms: Sequence[tuple[float, float]], v0: float = math.inf, v_end: float = 0.0
) -> float:
    r"""∫_{v_end}^{v0} dV / Σ_i c_i V^(e_i) by adaptive quadrature (scipy.integrate.quad) [s].

    The settling time of the comparison system V̇ = −Σ c_i V^(e_i) from V(0) = v0 to v_end;
    with v0 = ∞ and v_end = 0 its supremum over initial conditions (e.g. the three-term
    forms of Eq. 12 and 27).

    Args:
        terms: pairs (c_i > 0, e_i ≥ 0) of gain and V-exponent.
        v0: initial value of V (may be ∞).
        v_end: final value of V (0 for the settling time).
    """
    coefs = np.array([c for c, _ in terms], dtype=float)
    exps = np.array([e for _, e in terms], dtype=float)
    if coefs.size == 0 or np.any(coefs <= 0) or np.any(exps < 0):
        raise InvalidParameter("terms", terms, "needs pairs (c > 0, e ≥ 0)")
    if not 0 <= v_end <= v0:
        raise InvalidParameter("v0, v_end", (v0, v_end), "needs 0 ≤ v_end ≤ v0")
    if v0 == v_end:
        return 0.0

    def integrand(v: float) -> float:
        return 1.0 / float(np.sum(coefs * v**exps))

    from scipy import integrate  # here, not at import: SciPy's integrate takes a while to load

    # split at decades around V = 1 so that both the singular and the far end are resolved
    edges = [v_end] + [b for b in (1e-8, 1e-4, 1.0, 1e4) if v_end < b < v0] + [v0]
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        value, _ = integrate.quad(integrand, a, b, limit=200, epsabs=0.0, epsrel=1e-11)
        total += value
    return total


# --- observer (Eq. 12, 13) ------------------------------------------------------------------


def observer_betas(observer: ObserverParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """β1 = α1 2^((p1+1)/2), β2 = 2α2, β3 = α3 2^((Υ+1)/2) of Eq. (12), per joint."""
    a1, a2, a3 = _arr(observer.alpha1), _arr(observer.alpha2), _arr(observer.alpha3)
    p1, ups = _arr(observer.p1), _arr(observer.upsilon)
    return a1 * 2 ** ((p1 + 1) / 2), 2 * a2, a3 * 2 ** ((ups + 1) / 2)


def t_obs(observer: ObserverParams) -> float:
    r"""T_Obs of Eq. (13): 2/(β2(1 − Υ)) ln(1 + β2/β3) + 2/(β1(p1 − 1)) [s] (≈ 4.92 printed)."""
    b1, b2, b3 = observer_betas(observer)
    p1, ups = _arr(observer.p1), _arr(observer.upsilon)
    value = 2 / (b2 * (1 - ups)) * np.log1p(b2 / b3) + 2 / (b1 * (p1 - 1))
    return float(np.max(value))


def t_obs_quadrature(observer: ObserverParams) -> float:
    r"""∫₀^∞ dV1/(β1 V1^((p1+1)/2) + β2 V1 + β3 V1^((Υ+1)/2)): the exact worst case of Eq. 12 [s].

    Never above T_Obs (Eq. 13 bounds this integral).
    """
    b1, b2, b3 = observer_betas(observer)
    p1, ups = _arr(observer.p1), _arr(observer.upsilon)
    b1, b2, b3, p1, ups = np.broadcast_arrays(b1, b2, b3, p1, ups)
    return max(
        quadrature_bound([(x1, (pp + 1) / 2), (x2, 1.0), (x3, (u + 1) / 2)])
        for x1, x2, x3, pp, u in zip(b1, b2, b3, p1, ups, strict=True)
    )


def settling_integral(rate, x0: float, band: float) -> float:
    """∫_band^x0 dx / rate(x) by adaptive quadrature, split at decades [s]: the time ẋ = −rate(x)
    takes from x0 down to band (rate > 0 there)."""
    from scipy import integrate  # here, not at import: SciPy's integrate takes a while to load

    edges = [band] + [b for b in (1e-8, 1e-4, 1e-2, 1.0, 1e2, 1e4) if band < b < x0] + [x0]
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        value, _ = integrate.quad(
            lambda x: 1.0 / float(rate(x)), a, b, limit=200, epsabs=0.0, epsrel=1e-11
        )
        total += value
    return total


# --- controller, Eq. (22) law (Eq. 23, 24, 27, 29) ------------------------------------------


def reaching_betas(sliding: SlidingParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """β4 = α4 2^((p2+1)/2), β5 = 2α5, β6 = α6*√2 of Eq. (27), per joint."""
    p2 = _arr(sliding.p2)
    return (
        _arr(sliding.alpha4) * 2 ** ((p2 + 1) / 2),
        2 * _arr(sliding.alpha5),
        _arr(sliding.alpha6_star) * math.sqrt(2),
    )


def sliding_kappas(sliding: SlidingParams) -> dict[str, np.ndarray]:
    r"""κ1..κ5, the paper's χ1..χ5 (Eq. 29, 33), per joint.

    κ1 = ϑ1 2^((Ω+1)/2), κ2 = √2 ϑ2, κ3 = ι 2^((p2+1)/2) with ι = c1c4, κ4 = 2α5,
    κ5 = α6*√2.
    """
    omega, p2 = _arr(sliding.omega), _arr(sliding.p2)
    iota = _arr(sliding.c1) * _arr(sliding.c4)
    return {
        "kappa1": _arr(sliding.theta1) * 2 ** ((omega + 1) / 2),
        "kappa2": math.sqrt(2) * _arr(sliding.theta2),
        "kappa3": iota * 2 ** ((p2 + 1) / 2),
        "kappa4": 2 * _arr(sliding.alpha5),
        "kappa5": _arr(sliding.alpha6_star) * math.sqrt(2),
    }


def t_reach(sliding: SlidingParams) -> float:
    r"""T'_r of Eq. (23) (law Eq. 22, gain α4): 2/β5 ln(1 + β5/β6) + 2/(β4(p2 − 1)) [s]."""
    b4, b5, b6 = reaching_betas(sliding)
    p2 = _arr(sliding.p2)
    return float(np.max(2 / b5 * np.log1p(b5 / b6) + 2 / (b4 * (p2 - 1))))


def t_slide(sliding: SlidingParams) -> float:
    r"""T'_s derived from Eq. (29) by Lemma 1: 2/κ2 + 2/(κ1(Ω − 1)) [s] (∞ if Ω ≤ 1).

    PAPER-NOTES item 7: Eq. (24) prints 2/(κ1(Ω + 1)) instead; see `t_slide_printed`.
    """
    k = sliding_kappas(sliding)
    omega = _arr(sliding.omega)
    if np.any(omega <= 1):
        return math.inf
    return float(np.max(2 / k["kappa2"] + 2 / (k["kappa1"] * (omega - 1))))


def t_slide_printed(sliding: SlidingParams) -> float:
    r"""T'_s as printed after Eq. (29) and in Eq. (24): 2/(κ1(Ω + 1)) + 2/κ2 [s]."""
    k = sliding_kappas(sliding)
    omega = _arr(sliding.omega)
    return float(np.max(2 / (k["kappa1"] * (omega + 1)) + 2 / k["kappa2"]))


def t_total(sliding: SlidingParams) -> float:
    r"""T' ≤ T'_r + T'_s (Eq. 24) with the derived T'_s [s]."""
    return t_reach(sliding) + t_slide(sliding)


def t_total_printed(sliding: SlidingParams) -> float:
    r"""T' of Eq. (24) as printed (with 2/(κ1(Ω + 1))) [s]."""
    return t_reach(sliding) + t_slide_printed(sliding)


# --- practical bounds, Eq. (30) law (Eq. 33–41) ---------------------------------------------


def _residual_term(sliding: SlidingParams, alpha6: ArrayLike | None) -> np.ndarray:
    a6 = _arr(sliding.alpha6_star) if alpha6 is None else _arr(alpha6)
    return a6 * VARPI * _arr(sliding.nu1)


def t_reach1_practical(sliding: SlidingParams, delta0: float = 0.5) -> float:
    r"""T'_r1 of Eq. (39): 2/κ4 ln(1 + κ4/κ5) + 2/(δ0 κ3 (p2 − 1)) [s]."""
    _check_delta0(delta0)
    k = sliding_kappas(sliding)
    p2 = _arr(sliding.p2)
    value = 2 / k["kappa4"] * np.log1p(k["kappa4"] / k["kappa5"]) + 2 / (
        delta0 * k["kappa3"] * (p2 - 1)
    )
    return float(np.max(value))


def t_reach_practical(sliding: SlidingParams, delta0: float = 0.5) -> float:
    r"""T'_r of Eq. (41): the largest of the three forms of Eq. (34)–(36) [s]."""
    _check_delta0(delta0)
    k = sliding_kappas(sliding)
    k3, k4, k5 = k["kappa3"], k["kappa4"], k["kappa5"]
    p2 = _arr(sliding.p2)
    d = delta0
    forms = np.stack(
        np.broadcast_arrays(
            2 / k4 * np.log1p(k4 / k5) + 2 / (d * k3 * (p2 - 1)),
            2 / (d * k4) * np.log1p(d * k4 / k5) + 2 / (k3 * (p2 - 1)),
            2 / k4 * np.log1p(k4 / (d * k5)) + 2 / (k3 * (p2 - 1)),
        )
    )
    return float(np.max(forms))


def residual_s_eq38(
    sliding: SlidingParams, delta0: float = 0.5, alpha6: ArrayLike | None = None
) -> float:
    r"""Radius of Eq. (38): |s| ≤ √(2 (α6ϖν1/(κ3(1 − δ0)))^(2/(p2+1))) [rad/s].

    Args:
        sliding: gains.
        delta0: δ0 ∈ (0, 1).
        alpha6: α6 in the residual term α6ϖν1 (default α6*, i.e. after T_Obs) [rad/s²].
    """
    _check_delta0(delta0)
    k3 = sliding_kappas(sliding)["kappa3"]
    p2 = _arr(sliding.p2)
    r = _residual_term(sliding, alpha6)
    return float(np.max(np.sqrt(2 * (r / (k3 * (1 - delta0))) ** (2 / (p2 + 1)))))


def residual_s(
    sliding: SlidingParams, delta0: float = 0.5, alpha6: ArrayLike | None = None
) -> float:
    r"""Radius of the residual set Φ of Eq. (40): the smallest of the three radii [rad/s].

    min{√(2(r/(κ3(1−δ0)))^(2/(p2+1))), √(2 r/(κ4(1−δ0))), √(2 (r/(κ5(1−δ0)))²)},
    r = α6ϖν1 (α6 = α6* unless given).
    """
    _check_delta0(delta0)
    k = sliding_kappas(sliding)
    p2 = _arr(sliding.p2)
    r = _residual_term(sliding, alpha6)
    one = 1 - delta0
    radii = np.stack(
        np.broadcast_arrays(
            np.sqrt(2 * (r / (k["kappa3"] * one)) ** (2 / (p2 + 1))),
            np.sqrt(2 * r / (k["kappa4"] * one)),
            np.sqrt(2 * (r / (k["kappa5"] * one)) ** 2),
        )
    )
    return float(np.max(np.min(radii, axis=0)))


def residual_xi1(sliding: SlidingParams, delta0: float = 0.5) -> float:
    r"""Residual radius of |Ξ1| from Eq. (29) and Lemma 1 (with v_θ = δ0) [rad].

    V3 ≤ min{(r/((1−δ0)κ1))^(2/(Ω+1)), (r/((1−δ0)κ2))²}, r = ϑ2ϖν1, |Ξ1| = √(2V3).
    """
    _check_delta0(delta0)
    k = sliding_kappas(sliding)
    omega = _arr(sliding.omega)
    r = _arr(sliding.theta2) * VARPI * _arr(sliding.nu1)
    one = 1 - delta0
    v3 = np.minimum((r / (one * k["kappa1"])) ** (2 / (omega + 1)), (r / (one * k["kappa2"])) ** 2)
    return float(np.max(np.sqrt(2 * v3)))


def t_total_practical(sliding: SlidingParams, delta0: float = 0.5) -> float:
    r"""T' with the Eq. (30) law: T'_r of Eq. (41) + the derived T'_s [s]."""
    return t_reach_practical(sliding, delta0) + t_slide(sliding)


#: How each preset's gains relate to the paper's §4 (the first line of ``ftsmc-pin bounds``).
GAINS_LABELS = {
    "example1": "Gains: example1, as printed in §4 of the paper",
    "example2": (
        "Gains: example2, as printed in §4 except Ω = 1.2 (Example 1's value);\n"
        "  the printed Ω = 0.4 violates Eq. 16's Ω > 1 (docs/paper-notes.md, item 1)"
    ),
}


def gains_label(preset: str) -> str:
    """The line that says where a preset's gains come from (``example1``, ``example2``)."""
    return GAINS_LABELS.get(preset, f"Gains: {preset}")
