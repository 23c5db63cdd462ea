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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..errors import InvalidParameter, ScenarioError
from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample
from .base import Controller


def _positive_tuple(name: str, value: object) -> tuple[float, ...]:
    """``value`` (a number or a sequence of numbers) as a tuple of finite positive floats."""
    if isinstance(value, np.ndarray):
        value = tuple(value.ravel().tolist())
    items = value if isinstance(value, Sequence) else (value,)
    if isinstance(value, str) or len(items) == 0:
        raise InvalidParameter(name, value, "must be a number or a non-empty list of numbers")
    out = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float, np.integer, np.floating)):
            raise InvalidParameter(name, value, "must be a number or a list of numbers")
        if not (np.isfinite(item) and item > 0.0):
            raise InvalidParameter(name, value, "every entry must be finite and > 0")
        out.append(float(item))
    return tuple(out)


@dataclass(frozen=True)
class ComputedTorqueParams:
    """Gains of the computed-torque PD law.

    Each field is one number (all joints) or one entry per joint; sequences are stored as
    tuples.

    Attributes:
        omega_n: natural frequency ω_n > 0 of each joint's error dynamics [rad/s].
        zeta: damping ratio ζ > 0 (1: critically damped, the default).
    """

    omega_n: float | tuple[float, ...] = 10.0
    zeta: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            values = _positive_tuple(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, values[0] if len(values) == 1 else values)

    def gains(self, nv: int) -> tuple[FloatArray, FloatArray]:
        """K_p = ω_n² [1/s²] and K_d = 2ζω_n [1/s], each of shape (nv,).

        Raises:
            InvalidParameter: a per-joint tuple does not have ``nv`` entries.
        """
        arrays = []
        for f in fields(self):
            value = np.atleast_1d(np.asarray(getattr(self, f.name), dtype=float))
            if value.size not in (1, nv):
                raise InvalidParameter(
                    f.name,
                    getattr(self, f.name),
                    f"give one number or exactly nv = {nv} entries, not {value.size}",
                )
            arrays.append(np.broadcast_to(value, (nv,)).copy())
        omega_n, zeta = arrays
        return omega_n**2, 2.0 * zeta * omega_n

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ComputedTorqueParams:
        """Build from a mapping (a scenario table); unknown keys are an error.

        Raises:
            ScenarioError: a key is not a parameter name (the valid names are listed).
            InvalidParameter: a value violates a constraint.
        """
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            raise ScenarioError(
                f"unknown computed-torque parameter(s) {', '.join(map(repr, unknown))}; "
                f"valid keys are: {', '.join(valid)}"
            )
        return cls(**dict(data))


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
