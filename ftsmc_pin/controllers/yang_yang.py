"""Yang & Yang's finite-time (non-singular fast terminal) sliding mode controller (Eq. 46–47).

With Ξ1 = y − y_des, Ξ2 = ẏ − ẏ_des and G(x) = g(x) − ÿ_des:

    s = Ξ1 + ā1 sig(Ξ1)^b1 + ā2 sig(Ξ2)^b2                                             (Eq. 46)
    u = −h(x)⁻¹ [G(x) − 1/(ā2 b2) · sig(Ξ2 (1 + ā1 b1 |Ξ1|^(b1−1)))^(2−b2)
                 + c1 sig(s)^o1 + c2 sig(s)^o2 + k' (e^(ρ̄s) − 1)/(e^(ρ̄s) + 1)]   (Eq. 47 as printed)

Check of the printed equivalent term (PAPER-NOTES item 6). Differentiating Eq. 46,

    ṡ = Ξ2 (1 + ā1 b1 |Ξ1|^(b1−1)) + ā2 b2 |Ξ2|^(b2−1) Ξ̇2,

and ṡ = ā2 b2 |Ξ2|^(b2−1) [D_a − R(s)] requires h u = −G − eq − R(s) with

    eq = + 1/(ā2 b2) · sig(Ξ2)^(2−b2) · (1 + ā1 b1 |Ξ1|^(b1−1))                        (derived)

(Ξ2/|Ξ2|^(b2−1) = sig(Ξ2)^(2−b2)). The printed term differs twice: its sign is − instead of +,
and the power 2 − b2 is applied to the factor (1 + ā1 b1 |Ξ1|^(b1−1)) as well. With the printed
sign, ṡ ≈ 2 Ξ2 (1 + …) + … instead of 0: the equivalent term doubles the drift of s instead of
cancelling it (positive feedback on Ξ2 with gain 1/(ā2 b2) ≈ 9.1).

Variants (``YangYangParams.variant``), all reachable so that each can be reported:

* ``"derived"`` (default, the fix): the derived term above, that of the non-singular fast
  terminal sliding mode law Eq. 46 belongs to;
* ``"as_printed"``: Eq. 47 exactly as printed (diverges on the pendulum, see the tests);
* ``"sign_fixed"``: the printed term with only its sign flipped (the one-character fix); it
  leaves ṡ a residual Ξ2 (1 + A)(1 − (1 + A)^(−b2+1)), A = ā1 b1 |Ξ1|^(b1−1), unjustified by
  Eq. 46, so it is offered for comparison only.

The law is one compiled function, `yang_yang_step`.
R(s) is `smooth_reaching` with k'(e^(ρ̄s) − 1)/(e^(ρ̄s) + 1) =
k' tanh(ρ̄s/2). b1 ≥ 1 and 1 ≤ b2 < 2 keep every power non-singular.

Measured on the pendulum (1 ms sampling, tests/test_yang_yang.py): as printed it diverges from
IV1, IV2, IV3 (at 2.44 s, 0.24 s, 3.22 s; the instants depend on rounding, since the loop
passes |h(x)| ≈ 0 first); derived, it converges but slowly (|Ξ1(10 s)| = 0.029
rad, |Ξ1| < 2e-2 from 10.2 s on): the reaching rate ā2 b2 |Ξ2|^(b2−1) R(s) is small with ā2 = 0.1.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Annotated, ClassVar

import numpy as np

from .._jit import jit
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
from .li_cai import FAR_EXPONENT, NEAR_EXPONENT, POSITIVE, SWITCHING_GAIN, smooth_reaching


class Variant(IntEnum):
    """The equivalent terms offered for Eq. 47 (module docstring), as ``equivalent_term``
    reads them (``variant`` of `YANG_YANG_LAW_DTYPE`)."""

    DERIVED = 0
    AS_PRINTED = 1
    SIGN_FIXED = 2


#: The names of the equivalent terms (``YangYangParams.variant``), in the order of `Variant`.
VARIANTS = tuple(v.name.lower() for v in Variant)


@dataclass(frozen=True)
class YangYangParams(ParamSet):
    """Gains of Eq. 46–47; defaults are Example 1's.

    Attributes:
        a1: ā1 > 0, weight of sig(Ξ1)^b1 in s.
        a2: ā2 > 0, weight of sig(Ξ2)^b2 in s.
        b1: b1 >= 1 (|Ξ1|^(b1−1) must stay bounded at Ξ1 = 0).
        b2: b2 in [1, 2) (1/|Ξ2|^(b2−1) must not appear and 2 − b2 must be > 0).
        c1, c2: reaching gains > 0.
        o1: exponent > 1 of the far-field reaching term.
        o2: exponent in (0, 1) of the near-field reaching term.
        k: k' >= 0, gain of the smoothed switching term [rad/s²].
        rho: ρ̄ > 0, steepness of the smoothed sign.
        variant: equivalent term of Eq. 47: ``"derived"`` (from Eq. 46, the default),
            ``"as_printed"`` or ``"sign_fixed"`` (see the module docstring).
    """

    a1: Annotated[float, POSITIVE] = 5.0
    a2: Annotated[float, POSITIVE] = 0.1
    b1: Annotated[
        float, GainRange.above(1.0, closed=True, why=", or Eq. 47 is singular at Ξ1 = 0")
    ] = 1.1
    b2: Annotated[
        float,
        GainRange.between(
            1.0, 2.0, low_closed=True, why=": the terminal power 2 − b2 must be in (0, 1]"
        ),
    ] = 1.1
    c1: Annotated[float, POSITIVE] = 1.0
    c2: Annotated[float, POSITIVE] = 1.0
    o1: Annotated[float, FAR_EXPONENT] = 5.0 / 3.0
    o2: Annotated[float, NEAR_EXPONENT] = 5.0 / 9.0
    k: Annotated[float, SWITCHING_GAIN] = 2.0
    rho: Annotated[float, POSITIVE] = 100.0
    variant: str = "derived"

    _what: ClassVar[str] = "yang_yang"

    def __post_init__(self) -> None:
        self._reals(*(name for name in self.field_names() if name != "variant"))
        check_ranges(self)
        self._check(
            "variant",
            self.variant in VARIANTS,
            f"must be one of {', '.join(map(repr, VARIANTS))}",
        )


#: The options of the whole law (one record): ``variant``, the index in `VARIANTS` of
#: the equivalent term of Eq. 47.
YANG_YANG_LAW_DTYPE = np.dtype([("variant", np.int8)])
DERIVED, AS_PRINTED, SIGN_FIXED = Variant.DERIVED, Variant.AS_PRINTED, Variant.SIGN_FIXED
#: Gains of one joint as `yang_yang_step` reads them: the gains of `YangYangParams`.
YANG_YANG_DTYPE = float_dtype(*gain_names(YangYangParams))


@jit
def sliding_variable(xi1, xi2, p):
    """s of Eq. 46 for one joint: Ξ1 + ā1 sig(Ξ1)^b1 + ā2 sig(Ξ2)^b2."""
    return xi1 + p.a1 * sig(xi1, p.b1) + p.a2 * sig(xi2, p.b2)


@jit
def equivalent_term(xi1, xi2, p, variant):
    """The equivalent-control term of Eq. 47 [rad/s²] for one joint, as ``variant`` says
    (`DERIVED`, `AS_PRINTED` or `SIGN_FIXED`)."""
    slope = 1.0 + p.a1 * p.b1 * abs(xi1) ** (p.b1 - 1.0)  # ∂s/∂Ξ1
    if variant == Variant.AS_PRINTED:
        return -sig(xi2 * slope, 2.0 - p.b2) / (p.a2 * p.b2)
    if variant == Variant.SIGN_FIXED:
        return sig(xi2 * slope, 2.0 - p.b2) / (p.a2 * p.b2)
    return sig(xi2, 2.0 - p.b2) * slope / (p.a2 * p.b2)  # derived


@jit
def yang_yang_step(params, state, io):
    """u of Eq. 47 for every joint [N·m] (the pendulum: cart force [N]).

    ``params`` is (options, gains): one record of `YANG_YANG_LAW_DTYPE` (in an array of
    one) and one record of `YANG_YANG_DTYPE` per joint.
    """
    options, gains = params
    variant = options[0].variant
    nv = gains.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat_out, obs_error_out = io_outputs(io, nv)
    bracket = np.empty(nv)
    for i in range(nv):
        p = gains[i]
        xi1 = q[i] - q_des[i]
        xi2 = v[i] - v_des[i]
        s = sliding_variable(xi1, xi2, p)
        bracket[i] = (
            g[i]
            - a_des[i]
            + equivalent_term(xi1, xi2, p, variant)
            + smooth_reaching(s, p.c1, p.c2, p.o1, p.o2, p.k, p.rho)
        )
        s_out[i] = s
    no_observer(d_hat_out, obs_error_out)
    torque(h_inv, bracket, -1.0, tau)
    return 0


class YangYang(StatelessLaw):
    """Yang & Yang's finite-time SMC (Eq. 46–47), joint by joint for nv >= 1 (law:
    `yang_yang_step`).

    Args:
        nv: number of controlled joints.
        dt: control period [s] (the law is static; dt is kept for the common interface).
        params: gains; Example 1's, with the derived equivalent term, by default.
    """

    name = "yang_yang"
    label = "Yang & Yang (finite-time)"
    law = yang_yang_step
    params_type = YangYangParams
    dtype = YANG_YANG_DTYPE

    def __init__(
        self, nv: int, dt: float, params: YangYangParams | None = None, *, name: str | None = None
    ) -> None:
        super().__init__(nv, dt, params, name=name)
        self.law_gains = self.law_params
        self.law_options = np.zeros(1, dtype=YANG_YANG_LAW_DTYPE)
        self.law_options["variant"] = VARIANTS.index(self.params.variant)
        self.law_params = (self.law_options, self.law_gains)
        if self.params.variant != "derived":
            variant = self.params.variant.replace("_", " ")
            self.label = f"Yang & Yang (finite-time, Eq. 47 {variant})"

    def sliding_variable(self, xi1: FloatArray, xi2: FloatArray) -> FloatArray:
        """s of Eq. 46 for errors Ξ1 [rad] and Ξ2 [rad/s]."""
        return per_joint(sliding_variable, self.law_gains, xi1, xi2)

    def equivalent_term(self, xi1: FloatArray, xi2: FloatArray) -> FloatArray:
        """The equivalent-control term of Eq. 47 [rad/s²] for the chosen variant."""
        variant = int(self.law_options[0]["variant"])
        return per_joint(
            lambda a, b, p: equivalent_term(a, b, p, variant), self.law_gains, xi1, xi2
        )
