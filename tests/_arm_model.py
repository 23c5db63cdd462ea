"""Closed-form test system shared by the tests of the controllers on the Eq. 49 two-link arm.

Not a test module (pytest collects only ``test_*.py``); imported by name as
``from _arm_model import ...``, which works because ``tests/`` has no ``__init__.py``
and pytest's default ("prepend") import mode puts it on ``sys.path``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftsmc_pin.controllers.base import Controller
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample

# ---------------------------------------------------------------------------------------------
# Test system: the two-link arm of Eq. 49 in closed form (point masses at the link ends,
# J1, J2 on the diagonal, angles from the horizontal, gravity 9.8 m/s²), the disturbance of
# Eq. 50, the reference of Eq. 51 and a sampled loop: controller every dt, torque held over the
# period, RK4 plant with the same step.
# ---------------------------------------------------------------------------------------------

DT = 1e-3  # control period and RK4 step [s], as in the paper's simulations
Q0 = (1.0, 0.2)  # initial joint positions of Example 2 [rad]


@dataclass(frozen=True)
class TwoLinkArm:
    """Eq. 49 arm; as a ControlModel (terms) and as a Plant (forward dynamics).

    Attributes:
        m1, m2: masses at the link ends [kg]; l1, l2: link lengths [m];
        j1, j2: joint armature [kg·m²]; friction: viscous joint friction [N·m·s/rad].
    """

    m1: float = 0.5
    m2: float = 1.5
    l1: float = 1.0
    l2: float = 0.8
    j1: float = 5.0
    j2: float = 5.0
    friction: float = 0.0
    gravity: float = 9.8
    nv: int = 2

    def mcg(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(q), Z(q, q̇) and G(q) of Eq. 49."""
        m1, m2, l1, l2 = self.m1, self.m2, self.l1, self.l2
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        m12 = m2 * l2**2 + m2 * l1 * l2 * c2
        mass = np.array(
            [
                [(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + self.j1, m12],
                [m12, m2 * l2**2 + self.j2],
            ]
        )
        h = m2 * l1 * l2 * s2
        coriolis = np.array([[-h * v[1], -h * (v[0] + v[1])], [h * v[0], 0.0]])
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        g = self.gravity
        gravity = np.array([(m1 + m2) * g * l1 * c1 + m2 * g * l2 * c12, m2 * g * l2 * c12])
        return mass, coriolis, gravity

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        """g = M⁻¹(−Z q̇ − G), h = M⁻¹, h⁻¹ = M (friction is not part of the nominal model)."""
        mass, coriolis, gravity = self.mcg(q, v)
        mass_inv = np.linalg.inv(mass)
        return NominalTerms(g=mass_inv @ (-coriolis @ v - gravity), h=mass_inv, h_inv=mass)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(τ − Z q̇ − G − friction·q̇)."""
        mass, coriolis, gravity = self.mcg(q, v)
        return np.linalg.solve(mass, tau - coriolis @ v - gravity - self.friction * v)


NOMINAL = TwoLinkArm()
#: Our perturbed plant (the paper gives no ΔM, ΔZ, ΔG): second mass +20 %, viscous friction.
PERTURBED = TwoLinkArm(m2=1.8, friction=0.5)


def tau_d(t: float) -> np.ndarray:
    """External disturbance of Eq. 50 [N·m]."""
    return np.array(
        [6 * np.sin(2 * t) + 2 * np.cos(np.pi * t), 5 * np.cos(2 * t) + np.sin(np.pi * t)]
    )


def reference(t: float) -> ReferenceSample:
    """y_des of Eq. 51 and its first two derivatives."""
    a, b = 0.7 * t, 0.5 * t - 0.2
    return ReferenceSample(
        q=np.array([0.2 * np.cos(a) + 0.2 * np.cos(b), 0.2 * np.cos(b) - 0.2 * np.cos(a)]),
        v=np.array([-0.14 * np.sin(a) - 0.1 * np.sin(b), 0.14 * np.sin(a) - 0.1 * np.sin(b)]),
        a=np.array([-0.098 * np.cos(a) - 0.05 * np.cos(b), 0.098 * np.cos(a) - 0.05 * np.cos(b)]),
    )


@dataclass
class Run:
    """Samples of one closed-loop run at the control instants."""

    t: np.ndarray  # [s], (N,)
    e: np.ndarray  # Ξ1 = q − y_des [rad], (N, 2)
    tau: np.ndarray  # control torque [N·m], (N, 2)
    s: np.ndarray  # controller's sliding variable, (N, 2)
    d_a: np.ndarray  # lumped disturbance D_a = q̈ − g − h·τ [rad/s²], (N, 2)

    def settling_time(self, tol: float) -> float:
        """First instant after which max_i |e_i| stays <= tol [s] (inf if never)."""
        above = np.nonzero(np.abs(self.e).max(axis=1) > tol)[0]
        if above.size == 0:
            return 0.0
        return float(self.t[above[-1] + 1]) if above[-1] + 1 < self.t.size else np.inf


def simulate(
    controller: Controller,
    plant: TwoLinkArm,
    t_end: float,
    dt: float = DT,
    disturbance: bool = True,
) -> Run:
    """Sampled loop from q(0) = Q0, q̇(0) = 0 on ``plant``, controller given the nominal model."""
    external = tau_d if disturbance else (lambda t: np.zeros(2))

    def f(t: float, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.concatenate([x[2:], plant.forward_dynamics(x[:2], x[2:], tau + external(t))])

    n = int(round(t_end / dt)) + 1
    t = np.arange(n) * dt
    e, taus, s, d_a = (np.empty((n, 2)) for _ in range(4))
    x = np.array([*Q0, 0.0, 0.0])
    tau_prev = np.zeros(2)
    controller.reset()
    for k in range(n):
        ref = reference(t[k])
        meas = Measurement(t=t[k], q=x[:2].copy(), v=x[2:].copy(), tau_applied=tau_prev)
        tau = controller.update(meas, ref, NOMINAL)
        k1 = f(t[k], x, tau)
        nominal_terms = NOMINAL.terms(x[:2], x[2:])
        e[k], taus[k], s[k] = x[:2] - ref.q, tau, controller.signals.s
        d_a[k] = k1[2:] - nominal_terms.g - nominal_terms.h @ tau
        k2 = f(t[k] + dt / 2, x + dt / 2 * k1, tau)
        k3 = f(t[k] + dt / 2, x + dt / 2 * k2, tau)
        k4 = f(t[k] + dt, x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tau_prev = tau
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"closed loop diverged at t = {t[k]:.3f} s")
    return Run(t=t, e=e, tau=taus, s=s, d_a=d_a)
