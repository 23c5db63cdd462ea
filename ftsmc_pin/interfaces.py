"""The seams between the blocks of the paper's Figure 1.

* :class:`ControlModel` is what a controller may know about the system: the nominal drift
  g(x) and input gain h(x) of Eq. (1)-(2). A Pinocchio :class:`~ftsmc_pin.robot.Robot` and the
  analytic :class:`~ftsmc_pin.pendulum.Pendulum` both provide it.
* :class:`Plant` is the *true* system the simulator integrates (perturbed model, friction).
  Only the simulator and validation plots use it; controllers never see it. A
  :class:`SteppingPlant` advances itself over each control period (MuJoCo's ``mj_step``).
* :class:`Reference` gives y_des, ẏ_des, ÿ_des (Assumption 3).
* :class:`Measurement` is what the controller receives every control period.

All vectors are joint-space arrays of length ``nv`` (one coordinate per 1-DoF joint: an angle
in rad for revolute and continuous joints, a position in m for prismatic ones).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class NominalTerms(NamedTuple):
    """The nominal model's terms at one state, computed together for speed.

    Attributes:
        g: drift g(x) = M0⁻¹(−C0 q̇ − G0), shape (nv,) [rad/s²].
        h: input gain h(x) = M0⁻¹, shape (nv, nv).
        h_inv: h(x)⁻¹ = M0, shape (nv, nv) (so controllers never invert a matrix).
    """

    g: FloatArray
    h: FloatArray
    h_inv: FloatArray


@runtime_checkable
class ControlModel(Protocol):
    """What a controller may know: the nominal model of Eq. (1)."""

    @property
    def nv(self) -> int:
        """Number of controlled joints."""
        ...

    def terms(self, q: FloatArray, v: FloatArray) -> NominalTerms:
        """g(x), h(x) and h(x)⁻¹ at x = (q, q̇)."""
        ...


@runtime_checkable
class Plant(Protocol):
    """The true system the simulator integrates."""

    @property
    def nv(self) -> int:
        """Number of joints."""
        ...

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """True acceleration q̈ for the total joint torque ``tau`` (control + external) [N·m]."""
        ...


@runtime_checkable
class SteppingPlant(Plant, Protocol):
    """A plant that advances itself over a control period (MuJoCo's ``mj_step``): when
    ``steps_itself`` is true, the simulator asks ``forward_dynamics`` for q̈ at t_k (logged)
    and then calls :meth:`advance` once per period instead of integrating RK4 stages."""

    @property
    def steps_itself(self) -> bool:
        """True to be advanced by :meth:`advance`."""
        ...

    def advance(
        self, q: FloatArray, v: FloatArray, tau: FloatArray, tau_d: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """(q, q̇) at t + dt from (q, q̇) at t under the held control torque ``tau`` [N·m], with
        τ_d sampled at the m equally spaced instants of [t, t + dt] in ``tau_d`` (m, nv)."""
        ...


@dataclass(frozen=True)
class ReferenceSample:
    """Desired motion at one instant (Assumption 3).

    Attributes:
        q: y_des [rad].
        v: ẏ_des [rad/s].
        a: ÿ_des [rad/s²].
    """

    q: FloatArray
    v: FloatArray
    a: FloatArray


@runtime_checkable
class Reference(Protocol):
    """A twice-differentiable desired trajectory."""

    @property
    def nv(self) -> int:
        """Number of joints it drives."""
        ...

    def sample(self, t: float) -> ReferenceSample:
        """y_des, ẏ_des, ÿ_des at time ``t`` [s]."""
        ...


@dataclass(frozen=True)
class Measurement:
    """What the controller receives at a control instant.

    Attributes:
        t: time [s].
        q: measured joint positions [rad].
        v: measured joint velocities [rad/s].
        tau_applied: torque actually applied over the last control period, after saturation
            [N·m] (zeros at the first instant). The observer (Eq. 8) integrates h(x)·u with it.
        a: measured joint acceleration [rad/s²] when an ideal accelerometer is simulated, else
            ``None`` (the observer then differences the measured velocity).
    """

    t: float
    q: FloatArray
    v: FloatArray
    tau_applied: FloatArray
    a: FloatArray | None = None
