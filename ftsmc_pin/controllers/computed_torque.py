r"""Classical computed-torque control with PD feedback on the nominal model: a sanity reference.

.. math::

    τ = M_0 (ÿ_des − K_p Ξ_1 − K_d Ξ_2) + C_0 q̇ + G_0
      = M_0 (ÿ_des − K_p Ξ_1 − K_d Ξ_2 − g(x)),

with Ξ_1 = q − y_des, Ξ_2 = q̇ − ẏ_des (Eq. 2), C_0 q̇ + G_0 = −M_0 g(x), and per joint
K_p = ω_n², K_d = 2 ζ ω_n. On the plant q̈ = g + M_0⁻¹τ + D_a (Eq. 2) each joint's error obeys
the linear system Ξ̈_1 + K_d Ξ̇_1 + K_p Ξ_1 = D_a: exact tracking when the model is exact, and
for ζ ≥ 1 (non-negative impulse response of integral 1/ω_n²) a steady error bounded by
sup|D_a| / ω_n². The law is one compiled function, `computed_torque_step`.
Not in the paper; it shows what model knowledge alone achieves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, ClassVar

import numpy as np

from .._jit import jit
from ..gains import GainRange, check_ranges, gain_names
from ..interfaces import FloatArray
from ..validation import Gain, ParamSet, broadcast
from .base import (
    StatelessLaw,
    float_dtype,
    io_inputs,
    io_outputs,
    no_observer,
    torque,
)


@dataclass(frozen=True)
class ComputedTorqueParams(ParamSet):
    """Gains of the computed-torque PD law.

    Each field is one number (all joints) or one entry per joint; sequences are stored as
    tuples.

    Attributes:
        omega_n: natural frequency ω_n > 0 of each joint's error dynamics [rad/s].
        zeta: damping ratio ζ > 0 (1: critically damped, the default).
    """

    omega_n: Annotated[Gain, GainRange.positive(why="(every entry)")] = 10.0
    zeta: Annotated[Gain, GainRange.positive(why="(every entry)")] = 1.0

    _what: ClassVar[str] = "computed_torque"

    def __post_init__(self) -> None:
        self._gains()
        check_ranges(self)

    def gains(self, nv: int) -> tuple[FloatArray, FloatArray]:
        """K_p = ω_n² [1/s²] and K_d = 2ζω_n [1/s], each of shape (nv,).

        Raises:
            InvalidParameter: a per-joint tuple does not have ``nv`` entries.
        """
        omega_n = broadcast("omega_n", self.omega_n, nv)
        zeta = broadcast("zeta", self.zeta, nv)
        return omega_n**2, 2.0 * zeta * omega_n


#: Gains of one joint as `computed_torque_step` reads them: the gains of
#: `ComputedTorqueParams`, ω_n [rad/s] and ζ.
COMPUTED_TORQUE_DTYPE = float_dtype(*gain_names(ComputedTorqueParams))


@jit
def computed_torque_step(params, state, io):
    """τ = M_0 (ÿ_des − K_p Ξ_1 − K_d Ξ_2 − g(x)) for every joint [N·m], K_p = ω_n²,
    K_d = 2ζω_n."""
    nv = params.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat_out, obs_error_out = io_outputs(io, nv)
    accel = np.empty(nv)
    for i in range(nv):
        p = params[i]
        kp = p.omega_n**2
        kd = 2.0 * p.zeta * p.omega_n
        accel[i] = a_des[i] - kp * (q[i] - q_des[i]) - kd * (v[i] - v_des[i]) - g[i]
        s_out[i] = np.nan
    no_observer(d_hat_out, obs_error_out)
    torque(h_inv, accel, 1.0, tau)
    return 0


class ComputedTorquePD(StatelessLaw):
    """Computed torque with PD feedback on the nominal model (no sliding variable); law:
    `computed_torque_step`.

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
    law = computed_torque_step
    params_type = ComputedTorqueParams
    dtype = COMPUTED_TORQUE_DTYPE

    def __init__(
        self,
        nv: int,
        dt: float,
        params: ComputedTorqueParams | None = None,
        *,
        name: str | None = None,
    ) -> None:
        super().__init__(nv, dt, params, name=name)
        self.kp, self.kd = self.params.gains(self.nv)

    def reset(self) -> None:
        """Stateless: nothing to restore."""
