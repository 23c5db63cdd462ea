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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import integrate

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


def _settling_integral(rate, x0: float, band: float) -> float:
    """∫_band^x0 dx / rate(x) by adaptive quadrature, split at decades [s]."""
    edges = [band] + [b for b in (1e-8, 1e-4, 1e-2, 1.0, 1e2, 1e4) if band < b < x0] + [x0]
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        value, _ = integrate.quad(
            lambda x: 1.0 / float(rate(x)), a, b, limit=200, epsabs=0.0, epsrel=1e-11
        )
        total += value
    return total


def observer_settling_time(
    observer: ObserverParams, theta0: float = math.inf, band: float = 0.0
) -> float:
    r"""Exact time for |Θ̃1| to go from ``theta0`` to ``band`` in continuous time [s].

    The error dynamics are the autonomous ODE dΘ̃1/dt = −F(Θ̃1) (see
    :mod:`ftsmc_pin.observer`), so this is ∫_band^theta0 dx/F(x), with F the observer's own
    compiled :func:`~ftsmc_pin.observer.error_rate_scalar` (an edit of F reaches this bound).
    It keeps the ℓ2ℓ3 term and the full χ^φ term that Eq. (12) drops, hence is far below T_Obs.

    Args:
        observer: observer gains.
        theta0: initial |Θ̃1| [rad/s] (∞ for the supremum over initial errors).
        band: final |Θ̃1| [rad/s].
    """
    from .observer import error_rate_scalar, observer_record

    if not 0 <= band <= theta0:
        raise InvalidParameter("band, theta0", (band, theta0), "needs 0 ≤ band ≤ theta0")
    records = observer_record(observer.broadcast(observer.n_joints or 1))
    return max(
        _settling_integral(lambda x, r=rec: error_rate_scalar(x, r), theta0, band)
        for rec in records
    )


def reaching_settling_time(
    sliding: SlidingParams,
    s0: float = math.inf,
    band: float = 0.0,
    alpha6: float | None = None,
) -> float:
    r"""Exact time for |s| to go from ``s0`` to ``band`` under ṡ = −R(s) in continuous time [s].

    The reaching phase of the nominal loop (ṡ = −u_b once u_a cancels the rest, Eq. 20–21),
    with R the law's own compiled :func:`~ftsmc_pin.controllers.ftsmc.reaching_term` and α6
    held fixed: ∫_band^s0 ds/R(s), the worst joint. It is what T'_r of Eq. (23)/(41) bounds for
    the printed law, and it follows an edit of R (a new gain, another ψ) where those closed
    forms, written for the printed law, cannot.

    Args:
        sliding: sliding gains.
        s0: initial |s| [rad/s] (∞ for the supremum over initial states).
        band: final |s| [rad/s].
        alpha6: α6 [rad/s²]; default α6* (its value after T_Obs, Eq. 19).
    """
    from .controllers.ftsmc import FTSMC, reaching_term

    if not 0 <= band <= s0:
        raise InvalidParameter("band, s0", (band, s0), "needs 0 ≤ band ≤ s0")
    ctrl = FTSMC(sliding.n_joints or 1, 1e-3, sliding=sliding)
    law = ctrl.law_options[0]
    return max(
        _settling_integral(
            lambda x, r=rec: reaching_term(
                x, r["alpha6_star"] if alpha6 is None else alpha6, r, law
            ),
            s0,
            band,
        )
        for rec in ctrl.law_gains
    )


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

    PAPER-NOTES item 7: Eq. (24) prints 2/(κ1(Ω + 1)) instead; see :func:`t_slide_printed`.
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


# --- report ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class SettlingTimeReport:
    """All bounds for one parameter set (times in s, radii in rad/s or rad).

    Attributes:
        t_obs: T_Obs, Eq. (13).
        t_obs_eq12_worst_case: the worst case over Θ̃1(0) of Eq. (12)'s comparison system
            V̇1 = −β1V1^((p1+1)/2) − β2V1 − β3V1^((Υ+1)/2), by quadrature: what T_Obs bounds.
        t_obs_true_dynamics_worst_case: the worst case over Θ̃1(0) of the observer's true
            continuous error dynamics, which Eq. (12) simplifies (drops ℓ2ℓ3's linear term).
        t_reach: T'_r, Eq. (23) (Eq. 22 law, α4).
        t_reach_true_dynamics_worst_case: the worst case over s(0) of ṡ = −R(s) with the law's
            own reaching term and α6 = α6* (:func:`reaching_settling_time`), for the reaching
            law the parameters select.
        t_slide: T'_s derived from Eq. (29) (2/κ2 + 2/(κ1(Ω − 1))).
        t_slide_printed: T'_s as printed (2/(κ1(Ω + 1)) + 2/κ2).
        t_total: T' = T'_r + T'_s, Eq. (24) with the derived T'_s.
        t_total_printed: Eq. (24) as printed.
        delta0: δ0 used in Eq. (34)–(41).
        t_reach1_practical: T'_r1, Eq. (39) (Eq. 30 law).
        t_reach_practical: T'_r, Eq. (41) (Eq. 30 law).
        t_total_practical: Eq. (41) + derived T'_s.
        residual_s_eq38: |s| radius of Eq. (38) [rad/s].
        residual_s: |s| radius of Φ, Eq. (40) [rad/s].
        residual_xi1: |Ξ1| radius from Eq. (29) and Lemma 1 [rad].
        reaching_law: the law the parameters select.
        dt: control period of the discrete-time view [s].
        discrete_s_max: largest |s(0)| and |Θ̃1(0)| of its grid [rad/s].
        implicit_reach_periods: periods the implicit (backward-Euler) reaching law takes to
            bring s to 0 exactly on the nominal loop (s_{k+1} = z_k), worst over the grid, with
            α6 = α6* (its smallest value, Eq. 19).
        implicit_reach_worst_s0: the |s(0)| of that worst case [rad/s].
        implicit_obs_periods: periods the implicit observer correction takes to bring Θ̃1 to 0
            exactly, worst over the grid.
        implicit_obs_worst_error0: the |Θ̃1(0)| of that worst case [rad/s].
    """

    t_obs: float
    t_obs_eq12_worst_case: float
    t_obs_true_dynamics_worst_case: float
    t_reach: float
    t_reach_true_dynamics_worst_case: float
    t_slide: float
    t_slide_printed: float
    t_total: float
    t_total_printed: float
    delta0: float
    t_reach1_practical: float
    t_reach_practical: float
    t_total_practical: float
    residual_s_eq38: float
    residual_s: float
    residual_xi1: float
    reaching_law: str
    dt: float
    discrete_s_max: float
    implicit_reach_periods: int
    implicit_reach_worst_s0: float
    implicit_obs_periods: int
    implicit_obs_worst_error0: float

    def as_dict(self) -> dict[str, float | str]:
        """Plain dict (for JSON)."""
        return asdict(self)

    def format(self) -> str:
        """Readable multi-line text with equation numbers and units."""
        rows = [
            ("Observer", None, None),
            ("T_Obs, Eq. 13", self.t_obs, "s"),
            ("  worst case of Eq. 12's comparison system", self.t_obs_eq12_worst_case, "s"),
            ("  worst case of the true error dynamics", self.t_obs_true_dynamics_worst_case, "s"),
            ("Controller, Eq. 22 law (α4)", None, None),
            ("T'_r, Eq. 23", self.t_reach, "s"),
            ("  worst case of ṡ = −R(s), the law's R, α6 = α6*",
             self.t_reach_true_dynamics_worst_case, "s"),
            ("T'_s, derived from Eq. 29 (2/κ2 + 2/(κ1(Ω−1)))", self.t_slide, "s"),
            ("T'_s, as printed (2/(κ1(Ω+1)) + 2/κ2)", self.t_slide_printed, "s"),
            ("T' = T'_r + T'_s, Eq. 24 (derived T'_s)", self.t_total, "s"),
            ("T', Eq. 24 as printed", self.t_total_printed, "s"),
            (f"Controller, Eq. 30 law (ψ, tanh), δ0 = {self.delta0:g}", None, None),
            ("T'_r1, Eq. 39", self.t_reach1_practical, "s"),
            ("T'_r, Eq. 41", self.t_reach_practical, "s"),
            ("T' = T'_r (Eq. 41) + T'_s", self.t_total_practical, "s"),
            ("|s| residual, Eq. 38", self.residual_s_eq38, "rad/s"),
            ("|s| residual Φ, Eq. 40", self.residual_s, "rad/s"),
            ("|Ξ1| residual, Eq. 29 + Lemma 1", self.residual_xi1, "rad"),
            (f"Discrete time, implicit scheme at dt = {self.dt:g} s, worst over a grid of "
             f"|x(0)| up to {self.discrete_s_max:g} rad/s", None, None),
            ("reaching law to s = 0 (α6 = α6*)", self.implicit_reach_periods, "periods"),
            ("  in seconds, beside T'_r above", self.implicit_reach_periods * self.dt, "s"),
            ("  from the worst |s(0)| of the grid", self.implicit_reach_worst_s0, "rad/s"),
            ("observer to Θ̃1 = 0", self.implicit_obs_periods, "periods"),
            ("  in seconds, beside T_Obs above", self.implicit_obs_periods * self.dt, "s"),
            ("  from the worst |Θ̃1(0)| of the grid", self.implicit_obs_worst_error0, "rad/s"),
        ]  # fmt: skip
        lines = [f"Settling-time bounds (reaching law of the parameters: {self.reaching_law})"]
        for label, value, unit in rows:
            if value is None:
                lines.append(label + ":")
            else:
                lines.append(f"  {label:<52s} {value:12.6g} {unit}")
        return "\n".join(lines)


def implicit_periods(
    observer: ObserverParams,
    sliding: SlidingParams,
    dt: float = 1e-3,
    s_max: float = 1e6,
    n: int = 241,
) -> tuple[int, float, int, float]:
    """The discrete-time view of the implicit scheme: periods to s = 0 and to Θ̃1 = 0.

    Iterates the implicit maps (the nominal loop: s_{k+1} = z_k with z_k + dt·R(z_k) ∋ s_k,
    α6 = α6*; Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1]) from every point of a log grid of
    ``n`` values in [1e-6, ``s_max``] (R and F are odd: one sign suffices), worst joint.

    Returns:
        (reaching periods, worst |s(0)|, observer periods, worst |Θ̃1(0)|).
    """
    from .controllers.ftsmc import FTSMC, implicit_reaching_periods
    from .observer import implicit_error_periods

    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise InvalidParameter("dt", dt, "the control period must be a finite time > 0 s")
    if not (isinstance(s_max, (int, float)) and 1e-6 < s_max < math.inf):
        raise InvalidParameter("s_max", s_max, "must be a finite number above 1e-6 rad/s")
    nv = max(np.size(getattr(sliding, f)) for f in sliding._gain_fields)
    nv = max(nv, max(np.size(getattr(observer, f)) for f in observer._gain_fields))
    ctrl = FTSMC(nv, float(dt), observer=observer, sliding=sliding, discretization="implicit")
    grid = np.logspace(-6, math.log10(s_max), n)
    most = 10_000_000
    reach, reach_at, obs, obs_at = -1, math.nan, -1, math.nan
    law = ctrl.law_options[0]
    for rec in ctrl.law_gains:
        for x0 in grid:
            k = int(implicit_reaching_periods(x0, rec["alpha6_star"], rec, law, 0.0, most))
            if k > reach:
                reach, reach_at = k, float(x0)
            k = int(implicit_error_periods(x0, rec, float(dt), 0.0, most))
            if k > obs:
                obs, obs_at = k, float(x0)
    return reach, reach_at, obs, obs_at


def settling_time_report(
    observer: ObserverParams, sliding: SlidingParams, delta0: float = 0.5, dt: float = 1e-3
) -> SettlingTimeReport:
    """Every bound for one parameter set (worst joint for per-joint gains), and the
    discrete-time view of the implicit scheme at the control period ``dt``
    (:func:`implicit_periods`)."""
    _check_delta0(delta0)
    s_max = 1e6
    reach, reach_at, obs, obs_at = implicit_periods(observer, sliding, dt, s_max)
    return SettlingTimeReport(
        t_obs=t_obs(observer),
        t_obs_eq12_worst_case=t_obs_quadrature(observer),
        t_obs_true_dynamics_worst_case=observer_settling_time(observer),
        t_reach=t_reach(sliding),
        t_reach_true_dynamics_worst_case=reaching_settling_time(sliding),
        t_slide=t_slide(sliding),
        t_slide_printed=t_slide_printed(sliding),
        t_total=t_total(sliding),
        t_total_printed=t_total_printed(sliding),
        delta0=delta0,
        t_reach1_practical=t_reach1_practical(sliding, delta0),
        t_reach_practical=t_reach_practical(sliding, delta0),
        t_total_practical=t_total_practical(sliding, delta0),
        residual_s_eq38=residual_s_eq38(sliding, delta0),
        residual_s=residual_s(sliding, delta0),
        residual_xi1=residual_xi1(sliding, delta0),
        reaching_law=sliding.reaching_law,
        dt=float(dt),
        discrete_s_max=s_max,
        implicit_reach_periods=reach,
        implicit_reach_worst_s0=reach_at,
        implicit_obs_periods=obs,
        implicit_obs_worst_error0=obs_at,
    )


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
