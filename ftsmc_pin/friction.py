"""Joint friction of the simulated plant, written once for the robot class and the simulator.

τ_f = −viscous·q̇ − coulomb·tanh(q̇/ε) per joint [N·m] (sign(q̇) when ε = 0). Pinocchio stores
URDF friction and damping but no algorithm applies them: this is the only place friction
enters the plant.
"""

from __future__ import annotations

from ._jit import jit
from .functions import smooth_sign


@jit
def add_friction(tau, v, viscous, coulomb, smoothing, out):
    """out = τ + τ_f(q̇) for torques ``tau`` [N·m] at velocities ``v`` [rad/s], with viscous
    [N·m·s/rad] and Coulomb [N·m] coefficients per joint and the tanh width ``smoothing``
    [rad/s]."""
    for i in range(v.size):
        out[i] = tau[i] + (-viscous[i] * v[i] - coulomb[i] * smooth_sign(v[i], smoothing))
