r"""The fixed-time variable-exponent-coefficient disturbance observer (FVECDO), Eq. (7)–(10).

Continuous-time equations, one copy per joint (for several joints h(x)u is the vector
M0⁻¹τ):

* Eq. (8), auxiliary system: dΞ̂2/dt = −ℓ1 Ξ̂2 + h(x) u, and Θ1 = Ξ2 − Ξ̂2, Θ2 = ℓ2 Θ1.
* Eq. (10): dΘ̂1/dt = −ℓ2ℓ3 Θ̂1 + ℓ2⁻¹ Θ̇2 + α1 χ(Θ̃1)^φ(Θ̃1) sign(Θ̃1) + ℓ3 Θ2 + α2 Θ̃1
  + α3 sig(Θ̃1)^Υ, with Θ̃1 = Θ1 − Θ̂1; d̂* = ℓ2⁻¹(ℓ1ℓ2 Θ̂1 + Θ̇2) = ℓ1 Θ̂1 + Θ̇1 and
  D̂a = d̂* − ℓ1 Ξ2 − G(x).

Two facts follow from the algebra (and are what the tests check):

* the error obeys the *autonomous* scalar ODE dΘ̃1/dt = −F(Θ̃1) with
  F(x) = (ℓ2ℓ3 + α2) x + α1 χ(x)^φ(x) sign(x) + α3 sig(x)^Υ — the disturbance d* cancels
  exactly because Θ̇1 is fed in (Eq. 12 keeps only a bound of this);
* D̂a = (Ξ̇2 − G(x) − h(x)u) − ℓ1 Θ̃1 (Eq. 15): the estimate is the model inversion of the
  measured acceleration error, offset by ℓ1 Θ̃1. It is exact once Θ̃1 = 0, and never better
  than the acceleration signal it is given (PAPER-NOTES, "The observer needs the
  acceleration").

Discretization at the control period dt (sampled data). Instant k is t_k = t_0 + k·dt; the
torque τ_{k−1} computed at t_{k−1} was held over [t_{k−1}, t_k] and arrives as
``tau_applied`` at t_k.

* Eq. (8) by explicit Euler with the gain at the start of the period:
  Ξ̂2[k] = Ξ̂2[k−1] + dt·(−ℓ1 Ξ̂2[k−1] + h(x_{k−1}) τ_{k−1}). (ℓ1·dt = 3·10⁻⁵: the scheme's
  error is immaterial, and using the same scheme in D̂a keeps the identity above exact.)
* Θ̂1 integrates Θ̇1 exactly (its integral over the period is ΔΘ1 = Θ1[k] − Θ1[k−1]) and the
  correction terms by explicit Euler, so Θ̃1[k] = Θ̃1[k−1] − dt·F(Θ̃1[k−1]) whatever the
  disturbance. Near 0 the sign term makes Θ̃1 chatter within about α1·dt; far away the
  explicit step overshoots once dt·F(x) > 2|x|: with the printed gains at 1 ms the sampled
  error converges only from |Θ̃1(0)| < 12.51 rad/s (measured, tests/test_observer.py) — the
  default initialization Θ̃1(0) = 0 never goes there.
* ``acceleration="finite_difference"`` (default): Θ̇1 ≈ ΔΘ1/dt, and D̂a[k] is Eq. (10)
  evaluated at the start of the period, t_{k−1}:
  D̂a[k] = ℓ1 Θ̂1[k−1] + ΔΘ1/dt − ℓ1 Ξ2[k−1] − G(x_{k−1})
        = ΔΞ2/dt − G(x_{k−1}) − h(x_{k−1}) τ_{k−1} − ℓ1 Θ̃1[k−1]   (exactly).
  ΔΞ2/dt is the mean of Ξ̇2 over [t_{k−1}, t_k], so D̂a[k] = D_a(t_{k−1}) + (dt/2)·dΞ̇2/dt
  + O(dt²) − ℓ1 Θ̃1[k−1]: **the estimate available at t_k refers to t_{k−1}** (one period
  late, i.e. half a period late with respect to the midpoint t_{k−½} where the difference
  quotient is centred). At the first update there is no previous sample: D̂a[0] = 0.
* ``acceleration="measured"``: Θ̇1(t_k) = Ξ̇2(t_k) − (−ℓ1 Ξ̂2[k] + h(x_k) τ_{k−1}) with the
  supplied acceleration error Ξ̇2(t_k) = q̈(t_k) − ÿ_des(t_k), measured at the end of the last
  period (so produced by τ_{k−1}), and D̂a[k] = ℓ1 Θ̂1[k] + Θ̇1(t_k) − ℓ1 Ξ2[k] − G(x_k)
  = Ξ̇2(t_k) − G(x_k) − h(x_k) τ_{k−1} − ℓ1 Θ̃1[k]: **the estimate refers to t_k**.

Initialization (:meth:`FVECDO.reset`): by default Ξ̂2(0) = Ξ2(0), so Θ1(0) = 0, and
Θ̂1(0) = 0, so Θ̃1(0) = 0 and Θ̃1 stays 0: D̂a is the model inversion from the first
difference on. Pass ``xi2_hat0`` (and/or ``theta1_hat0``) to start with an observer error
Θ̃1(0) = Ξ2(0) − Ξ̂2(0) − Θ̂1(0), which the correction terms remove in fixed time
(bound T_Obs of Eq. 13, :func:`ftsmc_pin.bounds.t_obs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidParameter, StateError
from .interfaces import FloatArray
from .params import ObserverArrays, ObserverParams

AccelerationSource = Literal["finite_difference", "measured"]
ACCELERATION_SOURCES: tuple[str, ...] = ("finite_difference", "measured")


def error_rate(theta_tilde: ArrayLike, gains: ObserverArrays) -> FloatArray:
    r"""F(Θ̃1), so that dΘ̃1/dt = −F(Θ̃1) (Eq. 9 and 10 combined; Eq. 12 bounds V̇1 = −Θ̃1 F).

    F(x) = (ℓ2ℓ3 + α2) x + α1 χ(x)^φ(x) sign(x) + α3 sig(x)^Υ.

    Args:
        theta_tilde: observer error Θ̃1 [rad/s].
        gains: observer gains broadcast to the joints (or scalars).
    """
    x = np.asarray(theta_tilde, dtype=float)
    return _error_rate(x, gains, gains.l2 * gains.l3 + gains.alpha2)


def _error_rate(x: FloatArray, g: ObserverArrays, linear: FloatArray) -> FloatArray:
    """:func:`error_rate` with ℓ2ℓ3 + α2 given; sign(x) evaluated once (same operations as
    :func:`~ftsmc_pin.functions.chi`, :func:`~ftsmc_pin.functions.phi` and
    :func:`~ftsmc_pin.functions.sig`, so the same bits)."""
    sign_x = np.sign(x)
    x2 = np.square(x)
    power = np.abs(x + sign_x) ** ((g.p1 + g.lambda1 * x2) / (1.0 + g.mu1 * x2))
    return linear * x + g.alpha1 * power * sign_x + g.alpha3 * (np.abs(x) ** g.upsilon * sign_x)


@dataclass(frozen=True)
class ObserverOutput:
    """What one :meth:`FVECDO.update` returns (arrays of shape (nv,)).

    Attributes:
        d_hat: D̂a, estimate of the lumped disturbance (Eq. 10) [rad/s²]; see the module
            docstring for the instant it refers to.
        theta1: Θ1 = Ξ2 − Ξ̂2 at t_k (Eq. 9) [rad/s].
        theta1_hat: Θ̂1 at t_k [rad/s].
        theta1_tilde: Θ̃1 = Θ1 − Θ̂1 at t_k [rad/s]; D̂a − D_a = −ℓ1 Θ̃1 (Eq. 15).
    """

    d_hat: FloatArray
    theta1: FloatArray
    theta1_hat: FloatArray
    theta1_tilde: FloatArray


class FVECDO:
    r"""FVECDO, Eq. (8)–(10), one per joint, vectorized over joints, sampled at ``dt``.

    Args:
        nv: number of joints.
        dt: control period [s].
        params: observer gains (scalars or one per joint).
        acceleration: ``"finite_difference"`` (Θ̇1 from the measured velocity error over the
            last period; causal, D̂a refers to the previous instant) or ``"measured"``
            (a supplied acceleration error at the current instant).
    """

    def __init__(
        self,
        nv: int,
        dt: float,
        params: ObserverParams,
        acceleration: AccelerationSource = "finite_difference",
    ) -> None:
        if nv < 1:
            raise InvalidParameter("nv", nv, "the observer needs at least one joint")
        if not (dt > 0 and np.isfinite(dt)):
            raise InvalidParameter("dt", dt, "the control period must be a finite time > 0 s")
        if acceleration not in ACCELERATION_SOURCES:
            raise InvalidParameter(
                "acceleration",
                acceleration,
                "must be 'finite_difference' (difference of the measured velocity) or "
                "'measured' (supply the acceleration error)",
            )
        if not isinstance(params, ObserverParams):
            raise InvalidParameter("params", params, "must be an ObserverParams")
        self.nv = int(nv)
        self.dt = float(dt)
        self.params = params
        self.acceleration: AccelerationSource = acceleration
        self.gains = params.broadcast(self.nv)
        g = self.gains
        self._lin = g.l2 * g.l3 + g.alpha2
        self._xi2_hat0: FloatArray | None = None
        self._theta1_hat0 = np.zeros(self.nv)
        self.reset()

    def reset(
        self, xi2_hat0: ArrayLike | None = None, theta1_hat0: ArrayLike | None = None
    ) -> None:
        """Forget the past and set the initial observer states.

        Args:
            xi2_hat0: Ξ̂2(0) [rad/s]; ``None`` sets Ξ̂2(0) = Ξ2(0) at the first update
                (Θ1(0) = 0).
            theta1_hat0: Θ̂1(0) [rad/s]; ``None`` means 0.
        """
        self._xi2_hat0 = None if xi2_hat0 is None else self._vec("xi2_hat0", xi2_hat0)
        self._theta1_hat0 = (
            np.zeros(self.nv) if theta1_hat0 is None else self._vec("theta1_hat0", theta1_hat0)
        )
        self._started = False
        self.xi2_hat = np.zeros(self.nv)
        self.theta1_hat = self._theta1_hat0.copy()
        self.theta1 = np.zeros(self.nv)
        self.theta1_tilde = np.zeros(self.nv)
        self.d_hat = np.zeros(self.nv)
        self._xi2_prev = np.zeros(self.nv)
        self._drift_prev = np.zeros(self.nv)
        self._h_prev = np.zeros((self.nv, self.nv))

    def _vec(self, name: str, value: ArrayLike) -> FloatArray:
        if (
            type(value) is np.ndarray
            and value.dtype == np.float64
            and value.shape == (self.nv,)
            and math.isfinite(value.dot(value))  # finite x·x ⇒ every entry finite
        ):
            return value
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.nv, float(arr))
        if arr.shape != (self.nv,):
            raise StateError(f"{name} must have shape ({self.nv},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise StateError(f"{name} must be finite, got {arr}")
        return arr

    def _mat(self, h: ArrayLike) -> FloatArray:
        if type(h) is np.ndarray and h.dtype == np.float64 and h.shape == (self.nv, self.nv):
            return h
        arr = np.asarray(h, dtype=float)
        if arr.shape != (self.nv, self.nv):
            if self.nv == 1 and arr.size == 1:
                return arr.reshape(1, 1)
            raise StateError(f"h must have shape ({self.nv}, {self.nv}), got {arr.shape}")
        return arr

    def update(
        self,
        xi2: ArrayLike,
        drift: ArrayLike,
        h: ArrayLike,
        tau_applied: ArrayLike,
        xi2_dot: ArrayLike | None = None,
    ) -> ObserverOutput:
        """One control period: propagate Eq. (8) and (10) to t_k and return D̂a.

        Args:
            xi2: velocity error Ξ2 = q̇ − ẏ_des at t_k [rad/s].
            drift: G(x_k) = g(x_k) − ÿ_des(t_k) [rad/s²].
            h: input gain h(x_k) = M0⁻¹, shape (nv, nv) [1/(kg·m²)].
            tau_applied: torque held over [t_{k−1}, t_k] [N·m] (ignored at the first update).
            xi2_dot: acceleration error Ξ̇2 = q̈ − ÿ_des at t_k [rad/s²]; required with
                ``acceleration="measured"``, ignored otherwise.

        Returns:
            D̂a and Θ1, Θ̂1, Θ̃1 at t_k.
        """
        xi2 = self._vec("xi2", xi2)
        drift = self._vec("drift", drift)
        h = self._mat(h)
        dt = self.dt
        l1 = self.gains.l1
        measured = self.acceleration == "measured"
        if measured:
            if xi2_dot is None:
                raise StateError(
                    "acceleration='measured' needs the acceleration error xi2_dot at every "
                    "update (Measurement.a − ÿ_des); use 'finite_difference' without one"
                )
            xi2_dot = self._vec("xi2_dot", xi2_dot)

        if not self._started:
            self._started = True
            self.xi2_hat = xi2.copy() if self._xi2_hat0 is None else self._xi2_hat0.copy()
            self.theta1 = xi2 - self.xi2_hat
            self.theta1_hat = self._theta1_hat0.copy()
            self.theta1_tilde = self.theta1 - self.theta1_hat
            if measured:
                tau = self._vec("tau_applied", tau_applied)
                theta1_dot = xi2_dot - (-l1 * self.xi2_hat + h @ tau)
                self.d_hat = l1 * self.theta1_hat + theta1_dot - l1 * xi2 - drift
            else:
                self.d_hat = np.zeros(self.nv)  # no velocity difference yet
        else:
            tau = self._vec("tau_applied", tau_applied)
            input_prev = self._h_prev @ tau  # h(x_{k−1}) τ_{k−1}
            theta_tilde_prev = self.theta1_tilde
            theta1_prev = self.theta1
            theta1_hat_prev = self.theta1_hat
            # Eq. (8), explicit Euler over the last period.
            self.xi2_hat = self.xi2_hat + dt * (-l1 * self.xi2_hat + input_prev)
            self.theta1 = xi2 - self.xi2_hat
            delta_theta1 = self.theta1 - theta1_prev
            # Eq. (10): ∫Θ̇1 = ΔΘ1 exactly; correction terms −ℓ2ℓ3Θ̂1 + ℓ3Θ2 = ℓ2ℓ3Θ̃1, etc.
            correction = _error_rate(theta_tilde_prev, self.gains, self._lin)
            self.theta1_hat = theta1_hat_prev + delta_theta1 + dt * correction
            self.theta1_tilde = self.theta1 - self.theta1_hat
            if measured:
                theta1_dot = xi2_dot - (-l1 * self.xi2_hat + h @ tau)
                self.d_hat = l1 * self.theta1_hat + theta1_dot - l1 * xi2 - drift
            else:
                self.d_hat = (
                    l1 * theta1_hat_prev
                    + delta_theta1 / dt
                    - l1 * self._xi2_prev
                    - self._drift_prev
                )
        self._xi2_prev = xi2
        self._drift_prev = drift
        self._h_prev = h
        return ObserverOutput(
            d_hat=self.d_hat,
            theta1=self.theta1,
            theta1_hat=self.theta1_hat,
            theta1_tilde=self.theta1_tilde,
        )
