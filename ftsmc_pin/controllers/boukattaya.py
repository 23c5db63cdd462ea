r"""Boukattaya et al.'s adaptive nonsingular fast terminal sliding mode controller (Eq. 55–57).

The baseline of the paper's Example 2, implemented as printed there, per joint i (vectorized):

.. math::

    s = q'_1 + b'_1 |q'_1|^{α'} \operatorname{sign}(q'_1)
          + b'_2 |q'_2|^{β'} \operatorname{sign}(q'_2)                                  (55)

    u = Z_0 q̇ + G_0 + M_0 ÿ_d
        − \frac{M_0}{b'_2 β'} |q'_2|^{2−β'} (1 + b'_1 α' |q'_1|^{α'−1}) \operatorname{sign}(q'_2)
        − M_0 \big(k' s + (\hat b_0 + \hat b_1 |q| + \hat b_2 |q̇|^2 + ξ) \operatorname{sign}(s)\big)
                                                                                         (56)

    \dot{\hat b}_0 = λ_0 |s| |q'_2|^{β'−1},\quad
    \dot{\hat b}_1 = λ_1 |s| |q| |q'_2|^{β'−1},\quad
    \dot{\hat b}_2 = λ_2 |s| |q̇|^2 |q'_2|^{β'−1}                                      (57)

with q'_1 = q − y_des and q'_2 = q̇ − ẏ_des the position and velocity tracking errors
(PAPER-NOTES item 6; the paper's Ξ1, Ξ2). Since Z_0 q̇ + G_0 = −M_0 g(x), Eq. 56 is
u = M_0 [ÿ_d − g − (…)], which only needs `ControlModel.terms`.

Decisions, each checked against the closed loop:

* **Signs and exponents of Eq. 56 as printed are correct** (no fix needed). With
  q̈ = g + M_0⁻¹u + D_a, the error dynamics are
  q̈'_2 = −(1/(b'_2β'))|q'_2|^{2−β'}(1 + b'_1α'|q'_1|^{α'−1}) sign(q'_2) − k's − K sign(s) + D_a,
  and differentiating Eq. 55, ṡ = q'_2 (1 + b'_1α'|q'_1|^{α'−1}) + b'_2β'|q'_2|^{β'−1} q̈'_2,
  the equivalent term cancels exactly (|q'_2|^{β'−1}|q'_2|^{2−β'} sign q'_2 = q'_2), leaving

      ṡ = b'_2 β' |q'_2|^{β'−1} (−k's − K sign(s) + D_a),   K = b̂_0 + b̂_1|q| + b̂_2|q̇|² + ξ.

  The positive factor b'_2β'|q'_2|^{β'−1} is why Eq. 57 carries |q'_2|^{β'−1}. The printed
  "|q'_2|^{2−β}" and "|q'_1|^{α−1}" are read as β', α' (the only exponents defined).
* **|q| and |q̇|² in Eq. 56–57 are Euclidean norms ‖q‖, ‖q̇‖² of the whole joint state**,
  the classic robot-uncertainty bound ‖D_a‖ ≤ b_0 + b_1‖q‖ + b_2‖q̇‖² (gravity and Coriolis
  errors of every link enter every joint). The adaptive gains are **per joint** (shape (nv,)):
  joint i adapts with its own |s_i| |q'_{2,i}|^{β'−1}. With V = Σ_i [s_i²/2 +
  b'_2β'/(2λ_k) (b̂_{k,i} − b_k)²] this gives V̇ ≤ −Σ_i b'_2β'|q'_{2,i}|^{β'−1}|s_i|(k'|s_i| + ξ).
* **Boundary layer.** The paper says (after Fig. 14) the controller uses tanh(x/ε) in place of
  sign(s) but gives no ε. We use ε = 0.001 by default, the same boundary layer ν_1 = 0.001 as
  the proposed controller's tanh(s/ν_1) in Eq. 54, so neither controller gets a softer
  switching term than the other. ε = 0 gives the exact sign. The boundary layer replaces only
  sign(s); the sign(q'_2) of the equivalent term multiplies |q'_2|^{2−β'} and is continuous.
  Eq. 57 uses the raw |s|, so the gains keep growing slowly inside the layer (no dead zone).
* **Adaptation** is integrated by forward Euler once per control period: the torque at t_k
  uses b̂(t_k), then b̂(t_{k+1}) = b̂(t_k) + dt · (Eq. 57 at t_k). The gains never decrease.

The law is one compiled function, `boukattaya_step`; the class validates the gains and
holds the adaptive gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, ClassVar

import numpy as np

from .._jit import jit
from ..functions import sig, smooth_sign
from ..gains import GainRange, check_ranges, gain_names
from ..interfaces import FloatArray
from ..validation import ParamSet
from .base import (
    CompiledController,
    float_dtype,
    io_inputs,
    io_outputs,
    no_observer,
    per_joint,
    record,
    torque,
)

#: The range of the gains of Eq. 55–56 that must be positive.
_POSITIVE = GainRange.positive(why="(Eq. 55–56)")

#: The range of the adaptation rates and initial gains of Eq. 57.
_ADAPTIVE = GainRange.non_negative(why="(Eq. 57 gains never go negative)")


@dataclass(frozen=True)
class BoukattayaParams(ParamSet):
    """Gains of Boukattaya et al.'s controller (Eq. 55–57); defaults are Example 2's.

    Attributes:
        alpha: α' > β', exponent of the position error in Eq. 55.
        beta: β' ∈ (1, 2), exponent of the velocity error in Eq. 55.
        b1: b'_1 > 0, weight of |q'_1|^α' in Eq. 55.
        b2: b'_2 > 0, weight of |q'_2|^β' in Eq. 55.
        k: k' > 0, linear reaching gain [1/s²] (s is in rad).
        xi: ξ > 0, constant margin of the switching gain [rad/s²].
        lambda0, lambda1, lambda2: λ_0, λ_1, λ_2 ≥ 0, adaptation rates of Eq. 57
            (0 freezes that gain at its initial value).
        b0_init, b1_init, b2_init: initial adaptive gains b̂_0(0), b̂_1(0), b̂_2(0) ≥ 0.
        boundary_layer: ε ≥ 0 [rad] of tanh(s/ε) in place of sign(s) (ε = 0: exact sign).
            The paper gives none; 0.001 matches ν_1 of the proposed controller (Eq. 54).
    """

    alpha: Annotated[
        float, GainRange.above(1.0, symbol="α'", why="(Eq. 55; α' > β' > 1, choose e.g. 2)")
    ] = 2.0
    beta: Annotated[
        float,
        GainRange.between(
            1.0,
            2.0,
            symbol="β'",
            why="(Eq. 55–57: β' >= 2 makes |q'_2|^(2−β')·sign(q'_2) of Eq. 56 discontinuous or "
            "singular at q'_2 = 0, β' < 1 makes |q'_2|^(β'−1) of Eq. 57 singular, β' = 1 is not "
            "a terminal surface); choose e.g. 5/3",
        ),
    ] = 5.0 / 3.0
    b1: Annotated[float, _POSITIVE] = 1.0
    b2: Annotated[float, _POSITIVE] = 1.0
    k: Annotated[float, _POSITIVE] = 2.0
    xi: Annotated[float, _POSITIVE] = 2.0
    lambda0: Annotated[float, _ADAPTIVE] = 1.0
    lambda1: Annotated[float, _ADAPTIVE] = 1.0
    lambda2: Annotated[float, _ADAPTIVE] = 1.0
    b0_init: Annotated[float, _ADAPTIVE] = 0.0
    b1_init: Annotated[float, _ADAPTIVE] = 0.0
    b2_init: Annotated[float, _ADAPTIVE] = 0.0
    boundary_layer: Annotated[
        float, GainRange.non_negative(why="(the width ε of tanh(s/ε); 0 selects the exact sign)")
    ] = 1e-3

    _what: ClassVar[str] = "boukattaya"

    def __post_init__(self) -> None:
        self._reals()
        check_ranges(self)
        self._check(
            "alpha", self.alpha > self.beta, f"Eq. 55 needs α' > β' = {self.beta}; choose e.g. 2"
        )


#: Gains of one joint as `boukattaya_step` reads them: the gains of `BoukattayaParams` (the
#: initial b̂(0) among them, which only `Boukattaya.reset` reads) and the period dt [s].
BOUKATTAYA_DTYPE = float_dtype(*gain_names(BoukattayaParams), "dt")

#: The adaptive gains of one joint (Eq. 57), the law's state: b̂_0 [rad/s²], b̂_1
#: [1/s²], b̂_2 [1/rad].
B_HAT_DTYPE = float_dtype("b0_hat", "b1_hat", "b2_hat")


@jit
def sliding_variable(e, e_dot, p):
    """s of Eq. 55 for one joint: e + b'_1 sig(e)^α' + b'_2 sig(ė)^β' [rad]."""
    return e + p.b1 * sig(e, p.alpha) + p.b2 * sig(e_dot, p.beta)


@jit
def equivalent_term(e, e_dot, p):
    """(1/(b'_2β')) |ė|^(2−β') sign(ė) (1 + b'_1 α' |e|^(α'−1)) of Eq. 56 [rad/s²], one joint."""
    return (
        sig(e_dot, 2.0 - p.beta)
        * (1.0 + p.b1 * p.alpha * abs(e) ** (p.alpha - 1.0))
        / (p.b2 * p.beta)
    )


@jit
def boukattaya_step(params, state, io):
    """One control period of Eq. 55–57 for every joint: the torque of Eq. 56 at b̂(t_k), then
    one Euler step of Eq. 57 (``state``: one record of `B_HAT_DTYPE` per joint)."""
    nv = params.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat_out, obs_error_out = io_outputs(io, nv)
    q_norm_sq = 0.0
    v_norm_sq = 0.0
    for i in range(nv):
        q_norm_sq += q[i] * q[i]
        v_norm_sq += v[i] * v[i]
    q_norm = math.sqrt(q_norm_sq)  # |q| of Eq. 56–57 (module docstring)
    accel = np.empty(nv)
    for i in range(nv):
        p = params[i]
        b_hat = state[i]  # b̂_0, b̂_1, b̂_2 of joint i (Eq. 57)
        e = q[i] - q_des[i]  # q'_1
        e_dot = v[i] - v_des[i]  # q'_2
        s = sliding_variable(e, e_dot, p)  # Eq. 55
        gain = b_hat.b0_hat + b_hat.b1_hat * q_norm + b_hat.b2_hat * v_norm_sq + p.xi
        switch = smooth_sign(s, p.boundary_layer)
        # Eq. 56 divided by M_0: ÿ_d − g − equivalent term − reaching law.
        accel[i] = a_des[i] - g[i] - equivalent_term(e, e_dot, p) - (p.k * s + gain * switch)
        # Eq. 57, forward Euler over one control period.
        rate = abs(s) * abs(e_dot) ** (p.beta - 1.0)
        b_hat.b0_hat += p.dt * p.lambda0 * rate
        b_hat.b1_hat += p.dt * p.lambda1 * rate * q_norm
        b_hat.b2_hat += p.dt * p.lambda2 * rate * v_norm_sq
        s_out[i] = s
    no_observer(d_hat_out, obs_error_out)
    torque(h_inv, accel, 1.0, tau)
    return 0


class Boukattaya(CompiledController):
    """Adaptive nonsingular fast terminal sliding mode control (Eq. 55–57), per joint.

    The law is `boukattaya_step`.

    Args:
        nv: number of controlled joints.
        dt: control period [s] (also the Euler step of the adaptive laws, Eq. 57).
        params: gains; Example 2's by default.

    Attributes:
        params: the gains.
    """

    name = "boukattaya"
    label = "Boukattaya et al."
    law = boukattaya_step

    def __init__(
        self, nv: int, dt: float, params: BoukattayaParams | None = None, *, name: str | None = None
    ) -> None:
        super().__init__(nv, dt, name=name)
        self.params = params if params is not None else BoukattayaParams()
        p = self.params
        self.law_params = record(
            BOUKATTAYA_DTYPE,
            self.nv,
            **{n: getattr(p, n) for n in gain_names(BoukattayaParams)},
            dt=self.dt,
        )
        self.law_state = np.zeros(self.nv, dtype=B_HAT_DTYPE)
        self.reset()

    @property
    def adaptive_gains(self) -> FloatArray:
        """Copy of the adaptive gains, rows b̂_0, b̂_1, b̂_2 (Eq. 57), shape (3, nv)."""
        return np.stack([self.law_state[name] for name in B_HAT_DTYPE.names])

    def reset(self) -> None:
        """Restore b̂_0, b̂_1, b̂_2 to their initial values and clear the signals."""
        p = self.params
        self.law_state["b0_hat"] = p.b0_init
        self.law_state["b1_hat"] = p.b1_init
        self.law_state["b2_hat"] = p.b2_init
        self.signals.s[:] = np.nan

    def sliding_variable(self, e: FloatArray, e_dot: FloatArray) -> FloatArray:
        """s of Eq. 55 for position errors ``e`` [rad] and velocity errors ``e_dot`` [rad/s]."""
        return per_joint(sliding_variable, self.law_params, e, e_dot)
