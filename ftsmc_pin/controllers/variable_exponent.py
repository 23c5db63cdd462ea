"""A variable-exponent reaching-law sliding mode controller: a stand-in, NOT Moulay et al.'s law.

Example 1 compares the FTSMC with "Moulay's variable exponent coefficient fixed-time
controller ... as in Moulay et al." but prints neither its law nor its gains (PAPER-NOTES
item 5). This module offers a baseline of the same family, of our own design, under a name
that says so ("ve_standin"). It must never be reported as Moulay et al.'s controller.

Form (no disturbance observer). With Ξ1 = y − y_des, Ξ2 = ẏ − ẏ_des, G(x) = g(x) − ÿ_des:

    s = Ξ2 + c Ξ1                                                      (linear sliding surface)
    ṡ = −k1 sig(s)^a(s) − k2 sig(s)^b − k' tanh(ρ̄ s / 2)                       (reaching law)
    a(s) = (p + λ s²) / (1 + μ s²)           (state-dependent exponent, functions.phi)
    u = −h(x)⁻¹ [G(x) + c Ξ2 + k1 sig(s)^a(s) + k2 sig(s)^b + k' tanh(ρ̄ s / 2)]

so that ṡ = D_a − R(s) in closed loop. With p > 1, λ > p μ (so a(s) ≥ p > 1, rising to λ/μ far
away) and 0 < b < 1, the disturbance-free reaching phase is fixed-time: V = s²/2 obeys
V̇ ≤ −k1 2^((p+1)/2) V^((p+1)/2) while |s| ≥ 1 (|s| = 1 is reached within a time independent
of s(0), since (p+1)/2 > 1) and V̇ ≤ −k2 2^((b+1)/2) V^((b+1)/2) while |s| < 1 (finite time,
since (b+1)/2 < 1). On s = 0 the error decays exponentially, Ξ1(t) =
Ξ1(t0) e^(−c (t − t0)): the surface is linear, so only the reaching is fixed-time. The k' term
(k' ≥ |D_a|) rejects D_a up to its boundary layer of width ~ 1/ρ̄.

Default gains (chosen once, before any simulation, to match the baselines of Example 1 and
not tuned on results): k1 = k2 = 1, b = 5/9, k' = 2, ρ̄ = 100 as in Eq. 44 and 47; p = 5/3
(Eq. 44's o1) with λ = 0.25, μ = 0.1 (the paper's λ2, μ2, so a(s) → 2.5); c = 5 s⁻¹ (Eq. 46's ā1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..functions import phi, sig
from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample
from ..validation import ParamSet
from .base import StatelessController


@dataclass(frozen=True)
class VariableExponentParams(ParamSet):
    """Gains of the variable-exponent stand-in (see the module docstring).

    Attributes:
        c: slope c > 0 of the linear surface s = Ξ2 + c Ξ1 [1/s].
        k1: gain > 0 of the variable-exponent term.
        p: exponent a(0) = p > 1 near the surface.
        lam: λ > p μ, so that a(s) ≥ p everywhere.
        mu: μ > 0; a(s) → λ/μ far from the surface.
        k2: gain > 0 of the near-field term.
        b: exponent in (0, 1) of the near-field term.
        k: k' >= 0, gain of the smoothed switching term [rad/s²].
        rho: ρ̄ > 0, steepness of the smoothed sign.
    """

    c: float = 5.0
    k1: float = 1.0
    p: float = 5.0 / 3.0
    lam: float = 0.25
    mu: float = 0.1
    k2: float = 1.0
    b: float = 5.0 / 9.0
    k: float = 2.0
    rho: float = 100.0

    _what: ClassVar[str] = "ve_standin"

    def __post_init__(self) -> None:
        self._reals()
        self._positive(("c", "k1", "mu", "k2", "rho"))
        self._check("p", self.p > 1, "the exponent a(0) = p must be > 1")
        self._check(
            "lam",
            self.lam > self.p * self.mu,
            f"must be > p·mu = {self.p * self.mu:g} so that a(s) >= p > 1 for every s",
        )
        self._check("b", 0 < self.b < 1, "the near-field exponent must lie in (0, 1)")
        self._check("k", self.k >= 0, "k' must be >= 0 (choose k' >= bound of |D_a|)")


class VariableExponentStandIn(StatelessController[VariableExponentParams]):
    """Variable-exponent reaching-law SMC, a labelled stand-in for Moulay et al. (nv >= 1).

    Args:
        nv: number of controlled joints.
        dt: control period [s] (the law is static; dt is kept for the common interface).
        params: gains (module docstring for the defaults and why).
    """

    params_type = VariableExponentParams
    name = "ve_standin"
    label = "Variable-exponent stand-in (not Moulay et al.)"

    def exponent(self, s: ArrayLike) -> FloatArray:
        """a(s) = (p + λ s²)/(1 + μ s²), from p at s = 0 to λ/μ as |s| → ∞."""
        p = self.params
        return phi(s, p.p, p.lam, p.mu)

    def reaching(self, s: ArrayLike) -> FloatArray:
        """R(s) = k1 sig(s)^a(s) + k2 sig(s)^b + k' tanh(ρ̄ s/2) [rad/s²]."""
        p = self.params
        s = np.asarray(s, dtype=float)
        return p.k1 * sig(s, self.exponent(s)) + p.k2 * sig(s, p.b) + p.k * np.tanh(0.5 * p.rho * s)

    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """u = −h⁻¹ [G + c Ξ2 + R(s)] [N·m] (for the pendulum: cart force [N])."""
        p = self.params
        terms = model.terms(measurement.q, measurement.v)
        xi1 = measurement.q - reference.q
        xi2 = measurement.v - reference.v
        s = xi2 + p.c * xi1
        bracket = terms.g - reference.a + p.c * xi2 + self.reaching(s)
        self.signals.s = s
        return -(terms.h_inv @ bracket)
