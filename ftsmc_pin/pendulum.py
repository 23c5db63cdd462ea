"""The single inverted pendulum of Example 1 (Eq. 42), as an analytic plant and nominal model.

The classic cart–pole pendulum reduced to its angle (PAPER-NOTES, "The pendulum"): cart mass
m_c = 1 kg, pole mass m_p = 0.1 kg, pole half-length l = 0.5 m, gravity 9.8 m/s², so that
1.1 = m_c + m_p and 0.05 = m_p·l in Eq. 42:

    g(x) = [9.8 sin x1 − 0.05 sin x1 cos x1 x2² / 1.1] / (0.5 [4/3 − 0.1 cos² x1 / 1.1])
    h(x) = [cos x1 / 1.1] / (0.5 [4/3 − 0.1 cos² x1 / 1.1])
    D_a  = sin(10 x1) + cos(x2)                                                  (Eq. 42)

x1 [rad] is the pole angle from the upright position, x2 = ẋ1 [rad/s], and the input u is the
force on the cart [N] (the interfaces call it "torque"; for this plant it is a force).
`Pendulum.terms` is the nominal model a controller may know (g, h); the true plant
integrated by a simulator (`Pendulum.forward_dynamics`) adds the lumped disturbance D_a.

**Assumption 1 fails** (PAPER-NOTES item 2): h(x) ∝ cos x1 vanishes at x1 = ±π/2 (mod π) and is
negative beyond, so no b > 0 with h(x) > b for all x exists. IV2 = (3, 0) and IV3 = (5, 1) must
cross a zero of h to reach y_des = sin(πt/2) ∈ [−1, 1]. Behaviour chosen here:

* `Pendulum.terms` returns h⁻¹ = 1/h unclipped. For every finite double x1, cos x1 is
  never exactly 0 (its smallest magnitude near π/2 is about 6e-17), so h⁻¹ is finite, if huge
  (≈1e16) next to the zero; an exact zero (impossible from cos, kept for safety) gives ±inf
  without ZeroDivisionError. Controllers then command a huge force; the simulator's torque
  limit and NaN/blow-up guard act on it. Nothing is hidden by a clip.
* `Pendulum.assumption1_violated` reports |h(x)| < b (the singularity of u = −h⁻¹(…)),
  or, with ``strict=True``, the letter of Assumption 1, h(x) < b (also true wherever h < 0).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ._jit import jit
from .errors import InvalidParameter, StateError
from .interfaces import FastPath, FastTerms, FloatArray, NominalTerms, uses_own
from .validation import ParamSet, flag

#: Initial values of Example 1 (x1 [rad], x2 [rad/s]), paper §4.1 and Figures 7–8.
IV1: tuple[float, float] = (1.0, 0.5)
IV2: tuple[float, float] = (3.0, 0.0)
IV3: tuple[float, float] = (5.0, 1.0)


@dataclass(frozen=True)
class PendulumParams(ParamSet):
    """Physical constants of the cart–pole pendulum of Eq. 42.

    Attributes:
        cart_mass: m_c [kg] (Eq. 42: 1.1 − 0.1 = 1).
        pole_mass: m_p [kg] (Eq. 42: 0.1).
        half_length: l, the pole's half-length [m] (Eq. 42: 0.5).
        gravity: gravitational acceleration [m/s²] (Eq. 42: 9.8).
        disturbance: add D_a = sin(10 x1) + cos(x2) of Eq. 42 [rad/s²] to the true plant's
            acceleration (the nominal `Pendulum.terms` never includes it).
    """

    cart_mass: float = 1.0
    pole_mass: float = 0.1
    half_length: float = 0.5
    gravity: float = 9.8
    disturbance: bool = True

    _what: ClassVar[str] = "pendulum"

    def __post_init__(self) -> None:
        self._reals("cart_mass", "pole_mass", "half_length", "gravity")
        self._positive(("cart_mass", "pole_mass", "half_length"), "a mass or length must be > 0")
        flag("disturbance", self.disturbance)


#: Physical constants as the compiled dynamics read them (a float64 array).
CART_MASS, POLE_MASS, HALF_LENGTH, GRAVITY, DISTURBANCE = range(5)


@jit
def _denominator(x1, c):
    """l·[4/3 − m_p cos² x1 / (m_c + m_p)] of Eq. 42 [m] (> 0 for every x1)."""
    cos1 = math.cos(x1)
    return c[HALF_LENGTH] * (4.0 / 3.0 - c[POLE_MASS] * cos1 * cos1 / (c[CART_MASS] + c[POLE_MASS]))


@jit
def drift(x1, x2, c):
    """g(x) of Eq. 42 [rad/s²] for the constants ``c``."""
    total = c[CART_MASS] + c[POLE_MASS]
    s1, c1 = math.sin(x1), math.cos(x1)
    numerator = c[GRAVITY] * s1 - c[POLE_MASS] * c[HALF_LENGTH] * s1 * c1 * x2 * x2 / total
    return numerator / _denominator(x1, c)


@jit
def input_gain(x1, c):
    """h(x) of Eq. 42 [rad/(s²·N)]; zero at x1 = ±π/2 (mod π)."""
    return (math.cos(x1) / (c[CART_MASS] + c[POLE_MASS])) / _denominator(x1, c)


@jit
def lumped_disturbance(x1, x2, c):
    """D_a = sin(10 x1) + cos(x2) of Eq. 42 [rad/s²] (0 when disabled)."""
    if c[DISTURBANCE] == 0.0:
        return 0.0
    return math.sin(10.0 * x1) + math.cos(x2)


@jit
def forward_dynamics(x1, x2, u, c):
    """True ẍ1 = g(x) + h(x)·u + D_a (Eq. 1–2 with Eq. 42) [rad/s²]."""
    return lumped_disturbance(x1, x2, c) + (drift(x1, x2, c) + input_gain(x1, c) * u)


@jit
def _acceleration_into(c, out, q, v, tau):
    """out[0] = ẍ1 of Eq. 42 at q[0], v[0] under tau[0] (the simulator's requests)."""
    out[0] = forward_dynamics(q[0], v[0], tau[0], c)
    return out


@jit
def _terms_into(c, h_inv, g, h, q, v):
    """(h⁻¹, g, h) of Eq. 42 at q[0], v[0] into 1 × 1 buffers; h⁻¹ = 1/h unclipped."""
    h[0, 0] = input_gain(q[0], c)
    g[0] = drift(q[0], v[0], c)
    h_inv[0, 0] = 1.0 / h[0, 0]
    return h_inv, g, h


def _scalar(x: ArrayLike, what: str) -> float:
    """The single coordinate of a length-1 state vector (or a scalar)."""
    a = np.asarray(x, dtype=float)
    if a.size != 1:
        raise StateError(f"the pendulum has one joint: {what} must have shape (1,), got {a.shape}")
    value = float(a.reshape(-1)[0])
    if not math.isfinite(value):
        raise StateError(f"{what} must be finite, got {value}")
    return value


class Pendulum:
    """Single inverted pendulum of Eq. 42: a [`ControlModel`][ftsmc_pin.interfaces.ControlModel]
    and a
    [`Plant`][ftsmc_pin.interfaces.Plant] with nv = 1.

    Args:
        params: physical constants; the defaults are Eq. 42's.
    """

    def __init__(self, params: PendulumParams | None = None) -> None:
        self.params = params if params is not None else PendulumParams()
        p = self.params
        #: The constants as the compiled dynamics read them.
        self.constants = np.array(
            [p.cart_mass, p.pole_mass, p.half_length, p.gravity, 1.0 if p.disturbance else 0.0]
        )

    @property
    def nv(self) -> int:
        """One joint: the pole angle."""
        return 1

    def drift(self, q: ArrayLike, v: ArrayLike) -> float:
        """g(x) of Eq. 42 [rad/s²] at angle ``q`` [rad] and rate ``v`` [rad/s]."""
        return float(drift(_scalar(q, "q"), _scalar(v, "v"), self.constants))

    def input_gain(self, q: ArrayLike) -> float:
        """h(x) of Eq. 42 [rad/(s²·N)] at angle ``q`` [rad]; zero at x1 = ±π/2 (mod π)."""
        return float(input_gain(_scalar(q, "q"), self.constants))

    def lumped_disturbance(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """D_a = sin(10 x1) + cos(x2) of Eq. 42 [rad/s²], shape (1,) (zero if disabled)."""
        return np.array([lumped_disturbance(_scalar(q, "q"), _scalar(v, "v"), self.constants)])

    def terms(self, q: FloatArray, v: FloatArray) -> NominalTerms:
        """Nominal g(x), h(x), h(x)⁻¹ of Eq. 42, shapes (1,), (1, 1), (1, 1).

        h⁻¹ = 1/h is not clipped: huge (but finite for every finite x1) next to |x1| = π/2,
        ±inf only if h were exactly 0 (see the module docstring).
        """
        g = self.drift(q, v)
        h = self.input_gain(q)
        with np.errstate(divide="ignore"):
            h_inv = np.float64(1.0) / np.float64(h)
        return NominalTerms(g=np.array([g]), h=np.array([[h]]), h_inv=np.array([[h_inv]]))

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """True ẍ1 = g(x) + h(x)·u + D_a (Eq. 1–2 with Eq. 42) [rad/s²], shape (1,).

        Args:
            q: angle x1 [rad], shape (1,).
            v: rate x2 [rad/s], shape (1,).
            tau: cart force u [N], shape (1,).
        """
        x1, x2, u = _scalar(q, "q"), _scalar(v, "v"), _scalar(tau, "tau")
        return np.array([forward_dynamics(x1, x2, u, self.constants)])

    def fast_path(self) -> FastPath:
        """The simulator's path (see `ftsmc_pin.interfaces.FastPath`): the compiled
        Eq. 42 without the checks and copies of `forward_dynamics` (NaN in, NaN out). A
        subclass that overrides `forward_dynamics` gets its override called instead."""
        if not uses_own(self, Pendulum, "forward_dynamics"):
            return FastPath(engine="analytic")
        dynamics = functools.partial(_acceleration_into, self.constants, np.empty(1))
        return FastPath(dynamics=dynamics, engine="analytic")

    def fast_terms(self) -> FastTerms:
        """The simulator's way to `terms` (see
        `ftsmc_pin.interfaces.FastTerms`): the same compiled g, h and 1/h into
        buffers, without the checks and copies; nothing for a subclass that overrides
        `terms`."""
        if not uses_own(self, Pendulum, "terms"):
            return FastTerms()
        buffers = (np.empty((1, 1)), np.empty(1), np.empty((1, 1)))  # h⁻¹, g, h
        return FastTerms(terms=functools.partial(_terms_into, self.constants, *buffers))

    def assumption1_violated(self, q: ArrayLike, b: float, strict: bool = False) -> bool:
        """Whether Assumption 1 fails at angle ``q`` [rad] for the bound ``b`` > 0.

        Args:
            q: angle x1 [rad].
            b: the lower bound b of Assumption 1 [rad/(s²·N)].
            strict: ``False`` tests |h(x)| < b, where u = −h⁻¹(…) becomes singular (a
                negative h only flips the sign of h⁻¹ and is harmless to the control laws);
                ``True`` tests the letter of Assumption 1, h(x) < b (true for all
                |x1| > π/2 mod 2π).
        """
        if not (math.isfinite(b) and b > 0):
            raise InvalidParameter("b", b, "the bound of Assumption 1 must be a finite number > 0")
        h = self.input_gain(q)
        return bool(h < b) if strict else bool(abs(h) < b)
