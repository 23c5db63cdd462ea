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

The law is one compiled function, `variable_exponent_step`.

Default gains (chosen once, before any simulation, to match the baselines of Example 1 and
not tuned on results): k1 = k2 = 1, b = 5/9, k' = 2, ρ̄ = 100 as in Eq. 44 and 47; p = 5/3
(Eq. 44's o1) with λ = 0.25, μ = 0.1 (the paper's λ2, μ2, so a(s) → 2.5); c = 5 s⁻¹ (Eq. 46's ā1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .._jit import jit
from ..functions import phi, sig
from ..gains import GainRange, check_ranges, gain_names
from ..interfaces import FloatArray
from ..validation import ParamSet
from .base import (
    StatelessLaw,
    float_dtype,
    io_inputs,
    io_outputs,
    no_observer,
    torque,
)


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

    c: Annotated[float, GainRange.positive()] = 5.0
    k1: Annotated[float, GainRange.positive()] = 1.0
    p: Annotated[float, GainRange.above(1.0, why="(the exponent a(0) = p near the surface)")] = (
        5.0 / 3.0
    )
    lam: Annotated[float, GainRange.positive()] = 0.25
    mu: Annotated[float, GainRange.positive()] = 0.1
    k2: Annotated[float, GainRange.positive()] = 1.0
    b: Annotated[float, GainRange.between(0.0, 1.0, why="(the near-field exponent)")] = 5.0 / 9.0
    k: Annotated[float, GainRange.non_negative(why="(choose k' >= the bound of |D_a|)")] = 2.0
    rho: Annotated[float, GainRange.positive()] = 100.0

    _what: ClassVar[str] = "ve_standin"

    def __post_init__(self) -> None:
        self._reals()
        check_ranges(self)
        self._check(
            "lam",
            self.lam > self.p * self.mu,
            f"must be > p·mu = {self.p * self.mu:g} so that a(s) >= p > 1 for every s",
        )


#: Gains of one joint as `variable_exponent_step` reads them: the gains of
#: `VariableExponentParams`.
VARIABLE_EXPONENT_DTYPE = float_dtype(*gain_names(VariableExponentParams))


@jit
def exponent(s, p):
    """a(s) = (p + λ s²)/(1 + μ s²), from p at s = 0 to λ/μ as |s| → ∞ (one joint)."""
    return phi(s, p.p, p.lam, p.mu)


@jit
def reaching(s, p):
    """R(s) = k1 sig(s)^a(s) + k2 sig(s)^b + k' tanh(ρ̄ s/2) [rad/s²] (one joint)."""
    return p.k1 * sig(s, exponent(s, p)) + p.k2 * sig(s, p.b) + p.k * math.tanh(0.5 * p.rho * s)


@jit
def variable_exponent_step(params, state, io):
    """u = −h⁻¹ [G + c Ξ2 + R(s)] with s = Ξ2 + c Ξ1, every joint [N·m] (pendulum: [N])."""
    nv = params.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat_out, obs_error_out = io_outputs(io, nv)
    bracket = np.empty(nv)
    for i in range(nv):
        p = params[i]
        xi1 = q[i] - q_des[i]
        xi2 = v[i] - v_des[i]
        s = xi2 + p.c * xi1
        bracket[i] = g[i] - a_des[i] + p.c * xi2 + reaching(s, p)
        s_out[i] = s
    no_observer(d_hat_out, obs_error_out)
    torque(h_inv, bracket, -1.0, tau)
    return 0


class VariableExponentStandIn(StatelessLaw):
    """Variable-exponent reaching-law SMC, a labelled stand-in for Moulay et al. (nv >= 1);
    law: `variable_exponent_step`.

    Args:
        nv: number of controlled joints.
        dt: control period [s] (the law is static; dt is kept for the common interface).
        params: gains (module docstring for the defaults and why).
    """

    name = "ve_standin"
    label = "Variable-exponent stand-in (not Moulay et al.)"
    law = variable_exponent_step
    params_type = VariableExponentParams
    dtype = VARIABLE_EXPONENT_DTYPE

    def exponent(self, s: ArrayLike) -> FloatArray | float:
        """a(s) of the first joint's gains at ``s`` (scalar or array)."""
        return _map(exponent, s, self.law_params[0])

    def reaching(self, s: ArrayLike) -> FloatArray | float:
        """R(s) of the first joint's gains at ``s`` [rad/s²] (scalar or array)."""
        return _map(reaching, s, self.law_params[0])


def _map(fn, s: ArrayLike, p) -> FloatArray | float:
    arr = np.asarray(s, dtype=float)
    if arr.ndim == 0:
        return float(fn(float(arr), p))
    return np.array([fn(float(x), p) for x in arr.reshape(-1)]).reshape(arr.shape)
