r"""Classical computed-torque control with PD feedback on the nominal model: a sanity reference.

.. math::

    τ = M_0 (ÿ_des − K_p Ξ_1 − K_d Ξ_2) + C_0 q̇ + G_0
      = M_0 (ÿ_des − K_p Ξ_1 − K_d Ξ_2 − g(x)),

with Ξ_1 = q − y_des, Ξ_2 = q̇ − ẏ_des (Eq. 2), C_0 q̇ + G_0 = −M_0 g(x), and per joint
K_p = ω_n², K_d = 2 ζ ω_n. On the plant q̈ = g + M_0⁻¹τ + D_a (Eq. 2) each joint's error obeys
the linear system Ξ̈_1 + K_d Ξ̇_1 + K_p Ξ_1 = D_a: exact tracking when the model is exact, and
for ζ ≥ 1 (non-negative impulse response of integral 1/ω_n²) a steady error bounded by
sup|D_a| / ω_n². Not in the paper; it shows what model knowledge alone achieves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample
from ..validation import Gain, ParamSet, broadcast
from .base import Controller


@dataclass(frozen=True)
class ComputedTorqueParams(ParamSet):
    """Gains of the computed-torque PD law.

    Each field is one number (all joints) or one entry per joint; sequences are stored as
    tuples.

    Attributes:
        omega_n: natural frequency ω_n > 0 of each joint's error dynamics [rad/s].
        zeta: damping ratio ζ > 0 (1: critically damped, the default).
    """

    omega_n: Gain = 10.0
    zeta: Gain = 1.0

    _what: ClassVar[str] = "computed_torque"

    def __post_init__(self) -> None:
        self._gains()
        self._positive(self.field_names(), "every entry must be finite and > 0")

    def gains(self, nv: int) -> tuple[FloatArray, FloatArray]:
        """K_p = ω_n² [1/s²] and K_d = 2ζω_n [1/s], each of shape (nv,).

        Raises:
            InvalidParameter: a per-joint tuple does not have ``nv`` entries.
        """
        omega_n = broadcast("omega_n", self.omega_n, nv)
        zeta = broadcast("zeta", self.zeta, nv)
        return omega_n**2, 2.0 * zeta * omega_n


class ComputedTorquePD(Controller):
    """Computed torque with PD feedback on the nominal model (no sliding variable).

    Args:
        nv: number of controlled joints.
        dt: control period [s].
        params: gains; ω_n = 10 rad/s, ζ = 1 by default.

    Attributes:
        params: the gains.
        kp: K_p per joint [1/s²].
        kd: K_d per joint [1/s].
    """

    name = "computed_torque"
    label = "Computed torque (PD)"

    def __init__(self, nv: int, dt: float, params: ComputedTorqueParams | None = None) -> None:
        super().__init__(nv, dt)
        self.params = params if params is not None else ComputedTorqueParams()
        self.kp, self.kd = self.params.gains(self.nv)

    def reset(self) -> None:
        """Stateless: nothing to restore."""

    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """τ = M_0 (ÿ_des − K_p Ξ_1 − K_d Ξ_2 − g(x)).

        Args:
            measurement: measured q [rad], q̇ [rad/s].
            reference: y_des [rad], ẏ_des [rad/s], ÿ_des [rad/s²].
            model: nominal model; g(x) and h(x)⁻¹ = M_0 are used.

        Returns:
            Joint torque, shape (nv,) [N·m].
        """
        q = np.asarray(measurement.q, dtype=float)
        v = np.asarray(measurement.v, dtype=float)
        terms = model.terms(q, v)
        accel = reference.a - self.kp * (q - reference.q) - self.kd * (v - reference.v) - terms.g
        return terms.h_inv @ accel
