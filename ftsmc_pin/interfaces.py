"""The seams between the blocks of the paper's Figure 1.

* [`ControlModel`][ftsmc_pin.interfaces.ControlModel] is what a controller may know about the
  system: the nominal drift
  g(x) and input gain h(x) of Eq. (1)-(2). A Pinocchio [`Robot`][ftsmc_pin.robot.Robot] and the
  analytic `Pendulum` both provide it.
* [`Plant`][ftsmc_pin.interfaces.Plant] is the *true* system the simulator integrates (perturbed
  model, friction).
  Only the simulator and validation plots use it; controllers never see it. A
  `SteppingPlant` advances itself over each control period (MuJoCo's ``mj_step``).
* A plant or model may declare a faster path for the simulator: ``Plant.fast_path()``
  returns a `ftsmc_pin.interfaces.FastPath` and ``ControlModel.fast_terms()`` a
  `ftsmc_pin.interfaces.FastTerms` (both optional; see their docs).
* `Reference` gives y_des, ẏ_des, ÿ_des (Assumption 3).
* [`Measurement`][ftsmc_pin.interfaces.Measurement] is what the controller receives every control
  period.

All vectors are joint-space arrays of length ``nv`` (one coordinate per 1-DoF joint: an angle
in rad for revolute and continuous joints, a position in m for prismatic ones).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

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


def uses_own(obj: object, owner: type, name: str) -> bool:
    """Whether ``obj``'s class runs ``owner``'s method ``name`` (no subclass overrode it): a
    fast path describes the physics of that method, so a plant offers it only then."""
    return getattr(type(obj), name, None) is getattr(owner, name)


@dataclass(frozen=True)
class PinocchioBody:
    """A Pinocchio model the simulator may call directly (``pin.aba`` for a plant; ``crba``,
    ``nonLinearEffects`` and the Cholesky M⁻¹ for a model's terms), with how the nv joint
    coordinates map to its configuration.

    Attributes:
        model: the ``pin.Model``.
        data: its ``pin.Data`` (the simulator overwrites it).
        nq: size of the configuration.
        tables: (simple_q, simple_v, cont_q, cont_v) int arrays: the configuration index and
            joint coordinate of each joint copied as is, then of each continuous joint (whose
            angle θ becomes cos θ, sin θ at cont_q, cont_q + 1).
    """

    model: Any
    data: Any
    nq: int
    tables: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Friction:
    """Joint friction τ_f = −viscous·q̇ − coulomb·tanh(q̇/ε) that the simulator adds to the
    torque before the plant's q̈ (see `ftsmc_pin.friction.add_friction`).

    Attributes:
        viscous: (nv,) [N·m·s/rad].
        coulomb: (nv,) [N·m].
        smoothing: ε [rad/s] (0: the exact sign).
    """

    viscous: FloatArray
    coulomb: FloatArray
    smoothing: float


@dataclass(frozen=True)
class FastPath:
    """What a plant tells the simulator through its optional ``fast_path()`` method.

    A plant without the method (or whose record leaves ``pinocchio`` and ``dynamics`` unset)
    runs the generic path: its ``forward_dynamics`` at every RK4 stage, which includes
    whatever friction the plant has. With ``pinocchio`` or ``dynamics`` the simulator skips
    ``forward_dynamics``, so the record must describe the same physics.

    **Friction has one owner.** ``friction`` set: the simulator adds it to the torque and then
    calls ``pinocchio`` or ``dynamics``, which must not add it again; ``friction`` None: the
    plant's own dynamics includes its friction (or it has none).

    **Subclasses.** The library's plants (the Pinocchio plant, the MuJoCo plant, the
    pendulum) offer ``pinocchio``/``dynamics``/``friction`` only while ``forward_dynamics``
    is their own: a subclass that overrides ``forward_dynamics`` runs the generic path
    through its override (and keeps ``steps_itself``, ``actuator_limit`` and ``engine``); a
    subclass that changes nothing inherits the fast path and its physics. A wrapper that
    forwards ``fast_path()`` gets the same path as the plant it wraps.

    Attributes:
        pinocchio: the plant's q̈ is ``pin.aba`` of this body (armature included).
        dynamics: a faster ``forward_dynamics(q, v, tau) -> q̈`` for the simulator's
            requests: it gets float64 (nv,) arrays it must not keep, may return a buffer of
            its own (read before the next call) and returns NaN rather than raise for a
            non-finite input.
        friction: the friction the simulator adds (see above), or None.
        steps_itself: the plant advances itself over a period (``advance``, MuJoCo's
            ``mj_step``): the simulator then asks q̈ at t_k only, for the log.
        actuator_limit: the plant's own symmetric torque limits (nv,) [N·m] (inf: none);
            the simulator applies the stricter of these and its ``torque_limit``.
        engine: what computes the dynamics, for the run's info (``"pinocchio"``, ...).
    """

    pinocchio: PinocchioBody | None = None
    dynamics: Callable[[FloatArray, FloatArray, FloatArray], FloatArray] | None = None
    friction: Friction | None = None
    steps_itself: bool = False
    actuator_limit: FloatArray | None = None
    engine: str = ""


@dataclass(frozen=True)
class FastTerms:
    """What a model tells the simulator through its optional ``fast_terms()`` method: how to
    get exactly its ``terms`` faster (none set: the simulator calls ``terms``).

    Attributes:
        pinocchio: a body whose ``crba``, ``nonLinearEffects`` and Cholesky M⁻¹ are the terms
            (g = −M⁻¹·nle, h = M⁻¹, h⁻¹ = M); the simulator calls Pinocchio itself.
        terms: ``terms(q, v) -> (h⁻¹, g, h)`` as C-contiguous float64 arrays of shapes
            (nv, nv), (nv,), (nv, nv), which may be buffers of its own (read before the next
            call); it gets arrays it must not keep.
    """

    pinocchio: PinocchioBody | None = None
    terms: Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray]] | None = (
        None
    )


@runtime_checkable
class ControlModel(Protocol):
    """What a controller may know: the nominal model of Eq. (1).

    Optional: ``fast_terms() -> FastTerms``, a faster way to the same ``terms`` (see
    `ftsmc_pin.interfaces.FastTerms`).
    """

    @property
    def nv(self) -> int:
        """Number of controlled joints."""
        ...

    def terms(self, q: FloatArray, v: FloatArray) -> NominalTerms:
        """g(x), h(x) and h(x)⁻¹ at x = (q, q̇)."""
        ...


@runtime_checkable
class Plant(Protocol):
    """The true system the simulator integrates.

    Optional: ``fast_path() -> FastPath``, what the simulator may use instead of
    ``forward_dynamics`` (see `ftsmc_pin.interfaces.FastPath`).
    """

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
    and then calls `advance` once per period instead of integrating RK4 stages."""

    @property
    def steps_itself(self) -> bool:
        """True to be advanced by `advance`."""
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
