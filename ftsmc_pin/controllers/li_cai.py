"""Li & Cai's fixed-time sliding mode controller, as printed in Example 1 (Eq. 43–45).

With Ξ1 = y − y_des, Ξ2 = ẏ − ẏ_des, G(x) = g(x) − ÿ_des and z = Ξ2 + ā1 sig(Ξ1)^b1:

    s = sig(Ξ1)^b1 + ā2 b2 / (2 b2 − 1) · sig(z)^(2 − 1/b2)                          (Eq. 43)
    u = −h(x)⁻¹ [G(x) + ā1 b1 |Ξ1|^(b1−1) (φ̄/ā1 + Ξ2)
                 + c1 sig(s)^o1 + c2 sig(s)^o2 + k' (e^(ρ̄s) − 1)/(e^(ρ̄s) + 1)]       (Eq. 44)
    φ̄ = (1/ā2) sig(z)^(1/b2) + ā1 b2 / (2 b2 − 1) · z                                  (Eq. 45)

The last fraction equals tanh(ρ̄ s / 2), which is what the code evaluates (no overflow of e^(ρ̄s)).

Check of the printed law (no fix needed). Since ā2 b2/(2b2 − 1) · (2 − 1/b2) = ā2,
ṡ = b1|Ξ1|^(b1−1) Ξ2 + ā2 |z|^(1−1/b2) ż with ż = G + h u + D_a + ā1 b1 |Ξ1|^(b1−1) Ξ2.
Substituting Eq. 44–45 gives exactly

    ṡ = −ā1 b1 |Ξ1|^(b1−1) s + ā2 |z|^(1−1/b2) [D_a − R(s)],

R(s) = c1 sig(s)^o1 + c2 sig(s)^o2 + k' tanh(ρ̄ s/2), a stable law: signs and exponents as
printed are consistent. b1 ≥ 1 and b2 ≥ 1 keep every power non-singular at Ξ1 = 0, z = 0.
The law is one compiled function, `li_cai_step`.
No disturbance estimate is used; the k' term (k' ≥ |D_a|) rejects D_a up to its boundary layer.
Measured on the pendulum (1 ms sampling, IV1, 10 s): |Ξ1| < 2e-2 rad from 1.08 s on, RMS 6.5e-3
rad over t ≥ 5 s; |Ξ1| < 1e-3 is never held under D_a (the tanh boundary layer), but is from
1.38 s on with D_a = 0 (tests/test_li_cai.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, ClassVar

import numpy as np

from .._jit import jit, ufunc
from ..functions import sig
from ..gains import GainRange, check_ranges, gain_names
from ..interfaces import FloatArray
from ..validation import ParamSet
from .base import (
    StatelessLaw,
    float_dtype,
    io_inputs,
    io_outputs,
    no_observer,
    per_joint,
    torque,
)


@ufunc
def smooth_reaching(s, c1, c2, o1, o2, k, rho):
    """R(s) = c1 sig(s)^o1 + c2 sig(s)^o2 + k' tanh(ρ̄ s / 2), the reaching part of Eq. 44 and 47.

    k' (e^(ρ̄s) − 1)/(e^(ρ̄s) + 1) = k' tanh(ρ̄s/2) exactly; tanh never overflows.
    """
    return c1 * sig(s, o1) + c2 * sig(s, o2) + k * math.tanh(0.5 * rho * s)


#: The ranges of the gains of `smooth_reaching` (shared by Eq. 44 and Eq. 47): c1, c2 and ρ̄
#: positive, the far-field exponent o1 > 1, the near-field one in (0, 1), k' >= 0.
POSITIVE = GainRange.positive()
FAR_EXPONENT = GainRange.above(1.0, why="(the fast far-field term)")
NEAR_EXPONENT = GainRange.between(0.0, 1.0, why="(the finite-time near term)")
SWITCHING_GAIN = GainRange.non_negative(why="(choose k' >= the bound of |D_a|)")


#: The range of the exponents b1, b2 of Eq. 43.
_SURFACE_EXPONENT = GainRange.above(1.0, closed=True, why=", or Eq. 44 is singular at zero error")


@dataclass(frozen=True)
class LiCaiParams(ParamSet):
    """Gains of Eq. 43–45; defaults are Example 1's.

    Attributes:
        a1: ā1 > 0, weight of sig(Ξ1)^b1 in z.
        a2: ā2 > 0, weight of the z term in s.
        b1: b1 >= 1 (|Ξ1|^(b1−1) must stay bounded at Ξ1 = 0).
        b2: b2 >= 1 (|z|^(1−1/b2) must stay bounded at z = 0).
        c1, c2: reaching gains > 0.
        o1: exponent > 1 of the far-field reaching term.
        o2: exponent in (0, 1) of the near-field reaching term.
        k: k' >= 0, gain of the smoothed switching term [rad/s²].
        rho: ρ̄ > 0, steepness of the smoothed sign.
    """

    a1: Annotated[float, POSITIVE] = 3.0
    a2: Annotated[float, POSITIVE] = 0.1
    b1: Annotated[float, _SURFACE_EXPONENT] = 1.1
    b2: Annotated[float, _SURFACE_EXPONENT] = 1.1
    c1: Annotated[float, POSITIVE] = 1.0
    c2: Annotated[float, POSITIVE] = 1.0
    o1: Annotated[float, FAR_EXPONENT] = 5.0 / 3.0
    o2: Annotated[float, NEAR_EXPONENT] = 5.0 / 9.0
    k: Annotated[float, SWITCHING_GAIN] = 2.0
    rho: Annotated[float, POSITIVE] = 100.0

    _what: ClassVar[str] = "li_cai"

    def __post_init__(self) -> None:
        self._reals()
        check_ranges(self)


#: Gains of one joint as `li_cai_step` reads them: the gains of `LiCaiParams`.
LI_CAI_DTYPE = float_dtype(*gain_names(LiCaiParams))


@jit
def surface(xi1, xi2, p):
    """(z, s) for one joint: z = Ξ2 + ā1 sig(Ξ1)^b1 and s of Eq. 43."""
    z = xi2 + p.a1 * sig(xi1, p.b1)
    s = sig(xi1, p.b1) + p.a2 * p.b2 / (2.0 * p.b2 - 1.0) * sig(z, 2.0 - 1.0 / p.b2)
    return z, s


@jit
def li_cai_step(params, state, io):
    """u of Eq. 44 (with φ̄ of Eq. 45) for every joint [N·m] (the pendulum: cart force [N])."""
    nv = params.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat_out, obs_error_out = io_outputs(io, nv)
    bracket = np.empty(nv)
    for i in range(nv):
        p = params[i]
        xi1 = q[i] - q_des[i]
        xi2 = v[i] - v_des[i]
        z, s = surface(xi1, xi2, p)
        phi_bar = sig(z, 1.0 / p.b2) / p.a2 + p.a1 * p.b2 / (2.0 * p.b2 - 1.0) * z  # Eq. 45
        bracket[i] = (
            g[i]
            - a_des[i]  # G(x) = g(x) − ÿ_des
            + p.a1 * p.b1 * abs(xi1) ** (p.b1 - 1.0) * (phi_bar / p.a1 + xi2)
            + smooth_reaching(s, p.c1, p.c2, p.o1, p.o2, p.k, p.rho)
        )
        s_out[i] = s
    no_observer(d_hat_out, obs_error_out)
    torque(h_inv, bracket, -1.0, tau)
    return 0


class LiCai(StatelessLaw):
    """Li & Cai's fixed-time SMC (Eq. 43–45), joint by joint for nv >= 1 (law:
    `li_cai_step`).

    Args:
        nv: number of controlled joints.
        dt: control period [s] (the law is static; dt is kept for the common interface).
        params: gains; Example 1's by default.
    """

    name = "li_cai"
    label = "Li & Cai (fixed-time)"
    law = li_cai_step
    params_type = LiCaiParams
    dtype = LI_CAI_DTYPE

    def sliding_variable(self, xi1: FloatArray, xi2: FloatArray) -> FloatArray:
        """s of Eq. 43 for errors Ξ1 [rad] and Ξ2 [rad/s]."""
        return per_joint(lambda a, b, p: surface(a, b, p)[1], self.law_params, xi1, xi2)
