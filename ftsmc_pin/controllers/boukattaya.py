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
u = M_0 [ÿ_d − g − (…)], which only needs :meth:`ControlModel.terms`.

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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..functions import sig
from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample
from ..validation import ParamSet
from .base import Controller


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

    alpha: float = 2.0
    beta: float = 5.0 / 3.0
    b1: float = 1.0
    b2: float = 1.0
    k: float = 2.0
    xi: float = 2.0
    lambda0: float = 1.0
    lambda1: float = 1.0
    lambda2: float = 1.0
    b0_init: float = 0.0
    b1_init: float = 0.0
    b2_init: float = 0.0
    boundary_layer: float = 1e-3

    _what: ClassVar[str] = "boukattaya"

    def __post_init__(self) -> None:
        self._reals()
        self._check(
            "beta",
            1.0 < self.beta < 2.0,
            "Eq. 55–57 need 1 < β' < 2 (β' >= 2 makes |q'_2|^(2−β')·sign(q'_2) of Eq. 56 "
            "discontinuous or singular at q'_2 = 0, β' < 1 makes |q'_2|^(β'−1) of Eq. 57 "
            "singular, β' = 1 is not a terminal surface); choose e.g. 5/3",
        )
        self._check(
            "alpha", self.alpha > self.beta, f"Eq. 55 needs α' > β' = {self.beta}; choose e.g. 2"
        )
        self._positive(("b1", "b2", "k", "xi"), "must be > 0 (Eq. 55–56)")
        for name in ("lambda0", "lambda1", "lambda2", "b0_init", "b1_init", "b2_init"):
            self._check(
                name, getattr(self, name) >= 0.0, "must be >= 0 (Eq. 57 gains never go negative)"
            )
        self._check(
            "boundary_layer",
            self.boundary_layer >= 0.0,
            "the tanh(s/ε) width must be >= 0 (0 selects the exact sign)",
        )


class Boukattaya(Controller):
    """Adaptive nonsingular fast terminal sliding mode control (Eq. 55–57), per joint.

    Args:
        nv: number of controlled joints.
        dt: control period [s] (also the Euler step of the adaptive laws, Eq. 57).
        params: gains; Example 2's by default.

    Attributes:
        params: the gains.
    """

    name = "boukattaya"
    label = "Boukattaya et al."

    def __init__(self, nv: int, dt: float, params: BoukattayaParams | None = None) -> None:
        super().__init__(nv, dt)
        self.params = params if params is not None else BoukattayaParams()
        self._b_hat = np.empty((3, self.nv))
        self.reset()

    @property
    def adaptive_gains(self) -> FloatArray:
        """Copy of the adaptive gains, rows b̂_0, b̂_1, b̂_2 (Eq. 57), shape (3, nv)."""
        return self._b_hat.copy()

    def reset(self) -> None:
        """Restore b̂_0, b̂_1, b̂_2 to their initial values and clear the signals."""
        p = self.params
        self._b_hat[0] = p.b0_init
        self._b_hat[1] = p.b1_init
        self._b_hat[2] = p.b2_init
        self.signals.s[:] = np.nan

    def sliding_variable(self, e: FloatArray, e_dot: FloatArray) -> FloatArray:
        """s of Eq. 55 for position errors ``e`` [rad] and velocity errors ``e_dot`` [rad/s]."""
        p = self.params
        return e + p.b1 * sig(e, p.alpha) + p.b2 * sig(e_dot, p.beta)

    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """Torque of Eq. 56 at this control instant, then one Euler step of Eq. 57.

        Args:
            measurement: measured q [rad], q̇ [rad/s].
            reference: y_des [rad], ẏ_des [rad/s], ÿ_des [rad/s²].
            model: nominal model; only g(x) and h(x)⁻¹ = M_0 are used.

        Returns:
            Joint torque u, shape (nv,) [N·m].
        """
        p = self.params
        q = np.asarray(measurement.q, dtype=float)
        v = np.asarray(measurement.v, dtype=float)
        e = q - reference.q  # q'_1
        e_dot = v - reference.v  # q'_2
        s = self.sliding_variable(e, e_dot)  # Eq. 55

        q_norm = float(np.linalg.norm(q))  # |q| of Eq. 56–57 (see module docstring)
        v_norm_sq = float(v @ v)  # |q̇|²
        b0, b1, b2 = self._b_hat
        switching_gain = b0 + b1 * q_norm + b2 * v_norm_sq + p.xi
        if p.boundary_layer > 0.0:
            switch = np.tanh(s / p.boundary_layer)
        else:
            switch = np.sign(s)

        # Eq. 56 divided by M_0: ÿ_d − g − equivalent term − reaching law.
        equivalent = (
            sig(e_dot, 2.0 - p.beta)
            * (1.0 + p.b1 * p.alpha * np.abs(e) ** (p.alpha - 1.0))
            / (p.b2 * p.beta)
        )
        terms = model.terms(q, v)
        accel = reference.a - terms.g - equivalent - (p.k * s + switching_gain * switch)
        tau = terms.h_inv @ accel

        # Eq. 57, forward Euler over one control period.
        rate = np.abs(s) * np.abs(e_dot) ** (p.beta - 1.0)
        self._b_hat[0] += self.dt * p.lambda0 * rate
        self._b_hat[1] += self.dt * p.lambda1 * rate * q_norm
        self._b_hat[2] += self.dt * p.lambda2 * rate * v_norm_sq

        self.signals.s[:] = s
        return tau
