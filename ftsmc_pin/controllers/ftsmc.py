r"""The paper's controller: fixed-time sliding mode control with the FVECDO (Eq. 16–22, 30).

Per joint i (Eq. 52–54; the vector form for several joints multiplies by h(x)⁻¹ = M0):

* sliding variable (Eq. 16): s = Ξ2 + ϑ1 sig(Ξ1)^Ω + ϑ2 tanh(Ξ1/ν1);
* equivalent part (Eq. 21): u_a = G(x) + D̂a + ϑ1 Ω |Ξ1|^(Ω−1) Ξ2
  + (ϑ2/ν1)(1 − tanh²(Ξ1/ν1)) Ξ2, with G = g(x) − ÿ_des and D̂a from the FVECDO;
* reaching part, Eq. (30) (default): u_b = ψ(s) χ(s)^φ(s) sign(s) + α5 s + α6 tanh(s/ν1),
  or Eq. (22): u_b = α4 χ(s)^φ(s) sign(s) + α5 s + α6 sign(s);
* switching gain (Eq. 19): α6 = α6* + |D̂a| + η for t ≤ T_Obs, α6* after, with t counted
  from the first update after :meth:`FTSMC.reset` and T_Obs from Eq. (13) unless given;
* torque (Eq. 20): u = −h(x)⁻¹ (u_a + u_b) = −M0 (u_a + u_b) [N·m].

Options of :class:`~ftsmc_pin.params.SlidingParams` beside the printed law:
``smooth_sign`` (tanh(s/ν1) also in the first term of Eq. 30, PAPER-NOTES item 8) and
``high_degree_limit`` (saturation of χ(s)^φ(s), PAPER-NOTES item 9).

Sampled data (measured in tests/test_ftsmc.py, printed gains, dt = 1 ms, double integrator):
the loop converges only from |s(0)| < 89.1 rad/s (beyond, dt·ψχ^φ > 2|s| and s diverges in
a few samples; ``high_degree_limit=100`` removes the limit). In steady state the printed law
oscillates with period two (|s| ≈ 2·10⁻³ rad/s before T_Obs, 6.6·10⁻⁴ after);
``smooth_sign`` removes it only where dt·(c1c4 + α6)/ν1 < 2, i.e. after T_Obs with η = 2.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .. import bounds
from ..errors import InvalidParameter, StateError
from ..functions import chi, phi, psi, sig
from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample
from ..observer import FVECDO, AccelerationSource
from ..params import ObserverParams, SlidingArrays, SlidingParams, preset
from .base import Controller


def sliding_variable(xi1: ArrayLike, xi2: ArrayLike, gains: SlidingArrays) -> FloatArray:
    r"""s = Ξ2 + ϑ1 sig(Ξ1)^Ω + ϑ2 tanh(Ξ1/ν1) (Eq. 16) [rad/s].

    Args:
        xi1: tracking error Ξ1 = y − y_des [rad].
        xi2: its rate Ξ2 = ẏ − ẏ_des [rad/s].
        gains: sliding gains broadcast to the joints.
    """
    xi1 = np.asarray(xi1, dtype=float)
    g = gains
    return np.asarray(xi2) + g.theta1 * sig(xi1, g.omega) + g.theta2 * np.tanh(xi1 / g.nu1)


def sliding_rate_terms(xi1: ArrayLike, xi2: ArrayLike, gains: SlidingArrays) -> FloatArray:
    r"""ϑ1 Ω |Ξ1|^(Ω−1) Ξ2 + (ϑ2/ν1)(1 − tanh²(Ξ1/ν1)) Ξ2 (Eq. 17, 21) [rad/s²].

    ds/dt = Ξ̇2 + this. With Ω < 1 (opt-in only) the first term is unbounded as Ξ1 → 0.
    """
    xi1 = np.asarray(xi1, dtype=float)
    xi2 = np.asarray(xi2, dtype=float)
    g = gains
    th = np.tanh(xi1 / g.nu1)
    return (
        g.theta1 * g.omega * np.abs(xi1) ** (g.omega - 1.0) * xi2
        + (g.theta2 / g.nu1) * (1.0 - th * th) * xi2
    )


def reaching_term(
    s: ArrayLike, alpha6: ArrayLike, gains: SlidingArrays, params: SlidingParams
) -> FloatArray:
    r"""u_b of Eq. (30) or Eq. (22), as selected by ``params.reaching_law`` [rad/s²].

    Eq. (30): ψ(s) χ(s)^φ(s) sign(s) + α5 s + α6 tanh(s/ν1) (``smooth_sign``: the first
    sign(s) becomes tanh(s/ν1) too). Eq. (22): α4 χ(s)^φ(s) sign(s) + α5 s + α6 sign(s).
    With ``high_degree_limit`` L, χ(s)^φ(s) is replaced by min(χ(s)^φ(s), L).

    Args:
        s: sliding variable [rad/s].
        alpha6: switching gain α6 (Eq. 19) [rad/s²].
        gains: sliding gains broadcast to the joints.
        params: the same gains as parameters (for the law and its options).
    """
    s = np.asarray(s, dtype=float)
    g = gains
    power = chi(s) ** phi(s, g.p2, g.lambda2, g.mu2)
    if params.high_degree_limit is not None:
        power = np.minimum(power, params.high_degree_limit)
    sign_s = np.sign(s)
    if params.reaching_law == "eq22":
        return g.alpha4 * power * sign_s + g.alpha5 * s + alpha6 * sign_s
    smooth = np.tanh(s / g.nu1)
    first = smooth if params.smooth_sign else sign_s
    return psi(s, g.c1, g.c2, g.c3, g.c4) * power * first + g.alpha5 * s + alpha6 * smooth


def switching_gain(
    elapsed: float, d_hat: ArrayLike, t_obs: float, gains: SlidingArrays
) -> FloatArray:
    r"""α6 of Eq. (19): α6* + |D̂a| + η for 0 ≤ t ≤ T_Obs, α6* afterwards [rad/s²].

    Args:
        elapsed: time since the controller started [s].
        d_hat: disturbance estimate D̂a [rad/s²].
        t_obs: switching time T_Obs [s].
        gains: sliding gains broadcast to the joints.
    """
    if elapsed <= t_obs:
        return gains.alpha6_star + np.abs(np.asarray(d_hat, dtype=float)) + gains.eta
    return gains.alpha6_star.copy()


class _Constants(NamedTuple):
    """Products of sliding gains used by every :meth:`FTSMC.update`."""

    theta1_omega: FloatArray
    omega_minus_1: FloatArray
    theta2_nu1: FloatArray
    one_plus_c1: FloatArray


class FTSMC(Controller):
    r"""The proposed controller: FTSMC (Eq. 20–22/30) with the FVECDO (Eq. 8–10).

    Args:
        nv: number of controlled joints.
        dt: control period [s].
        observer: FVECDO gains (default: printed in §4).
        sliding: sliding-variable and reaching-law gains (default: Example 1, η = 2).
        acceleration: how the observer gets Θ̇1: ``"finite_difference"`` of the measured
            velocity (default) or ``"measured"`` (uses ``Measurement.a``).
        t_obs: switching time of Eq. (19) [s]; default T_Obs of Eq. (13) from the observer
            gains (≈ 4.92 s for the printed ones).
        theta1_hat0: initial observer state Θ̂1(0) [rad/s], scalar or per joint; default 0,
            so Θ̃1(0) = 0 (the observer starts consistent). A non-zero value starts the
            observer with the error Θ̃1(0) = −Θ̂1(0), to watch its fixed-time convergence
            (Theorem 1) inside the closed loop.
    """

    name = "ftsmc"
    label = "FTSMC (proposed)"

    def __init__(
        self,
        nv: int,
        dt: float,
        observer: ObserverParams | None = None,
        sliding: SlidingParams | None = None,
        acceleration: AccelerationSource = "finite_difference",
        t_obs: float | None = None,
        theta1_hat0: float | ArrayLike | None = None,
    ) -> None:
        super().__init__(nv, dt)
        self.theta1_hat0 = None
        if theta1_hat0 is not None:
            try:
                value = np.broadcast_to(np.asarray(theta1_hat0, dtype=float), (self.nv,)).copy()
            except (TypeError, ValueError) as exc:
                raise InvalidParameter(
                    "theta1_hat0", theta1_hat0, f"give one number or {self.nv} (one per joint)"
                ) from exc
            if not np.all(np.isfinite(value)):
                raise InvalidParameter("theta1_hat0", theta1_hat0, "must be finite [rad/s]")
            self.theta1_hat0 = value
        self.observer_params = ObserverParams() if observer is None else observer
        self.sliding_params = SlidingParams() if sliding is None else sliding
        if not isinstance(self.observer_params, ObserverParams):
            raise InvalidParameter("observer", observer, "must be an ObserverParams")
        if not isinstance(self.sliding_params, SlidingParams):
            raise InvalidParameter("sliding", sliding, "must be a SlidingParams")
        self.gains = self.sliding_params.broadcast(self.nv)
        self._constants_of: SlidingArrays | None = None
        self.observer = FVECDO(self.nv, self.dt, self.observer_params, acceleration)
        if t_obs is None:
            t_obs = bounds.t_obs(self.observer_params)
        if isinstance(t_obs, bool) or not isinstance(t_obs, (int, float, np.floating)):
            raise InvalidParameter("t_obs", t_obs, "must be a time in s (a number)")
        if not (np.isfinite(t_obs) and t_obs >= 0):
            raise InvalidParameter(
                "t_obs", t_obs, "the switching time of Eq. 19 must be a finite time ≥ 0 s"
            )
        self.t_obs = float(t_obs)
        self.reset()

    @classmethod
    def from_preset(cls, name: str, nv: int, dt: float, **overrides: Any) -> FTSMC:
        """Controller with a named preset's gains (``"example1"``, ``"example2"``).

        Each override goes to the parameter set that has it (observer or sliding gains), or
        to the constructor (``acceleration``, ``t_obs``); unknown names are an error.
        """
        observer, sliding = preset(name)
        obs_keys = set(ObserverParams.field_names())
        sl_keys = set(SlidingParams.field_names())
        ctor_keys = {"acceleration", "t_obs", "theta1_hat0"}
        unknown = sorted(set(overrides) - obs_keys - sl_keys - ctor_keys)
        if unknown:
            valid = sorted(obs_keys) + sorted(sl_keys) + sorted(ctor_keys)
            raise InvalidParameter(
                "FTSMC override(s)", unknown, "unknown; valid names are: " + ", ".join(valid)
            )
        observer = observer.with_overrides(**{k: v for k, v in overrides.items() if k in obs_keys})
        sliding = sliding.with_overrides(**{k: v for k, v in overrides.items() if k in sl_keys})
        ctor = {k: v for k, v in overrides.items() if k in ctor_keys}
        return cls(nv, dt, observer=observer, sliding=sliding, **ctor)

    def reset(self) -> None:
        """Reset the observer (Ξ̂2(0) = Ξ2(0), Θ̂1(0) = ``theta1_hat0`` or 0) and the Eq. 19
        clock."""
        self.observer.reset(theta1_hat0=self.theta1_hat0)
        self._t0: float | None = None
        self.alpha6 = np.full(self.nv, np.nan)
        self.u_a = np.zeros(self.nv)
        self.u_b = np.zeros(self.nv)

    def _constants(self) -> _Constants:
        """Gain products of the update, recomputed if :attr:`gains` was replaced."""
        if self._constants_of is not self.gains:
            g = self.gains
            self._const = _Constants(
                theta1_omega=g.theta1 * g.omega,
                omega_minus_1=g.omega - 1.0,
                theta2_nu1=g.theta2 / g.nu1,
                one_plus_c1=1.0 + g.c1,
            )
            self._constants_of = g
        return self._const

    def _reaching(self, s: FloatArray) -> FloatArray:
        """:func:`reaching_term` at s with α6 = :attr:`alpha6` (same operations)."""
        g = self.gains
        params = self.sliding_params
        sign_s = np.sign(s)
        s2 = np.square(s)
        power = np.abs(s + sign_s) ** ((g.p2 + g.lambda2 * s2) / (1.0 + g.mu2 * s2))
        if params.high_degree_limit is not None:
            power = np.minimum(power, params.high_degree_limit)
        if params.reaching_law == "eq22":
            return g.alpha4 * power * sign_s + g.alpha5 * s + self.alpha6 * sign_s
        smooth = np.tanh(s / g.nu1)
        first = smooth if params.smooth_sign else sign_s
        psi_s = (self._const.one_plus_c1 - 1.0 / (1.0 + g.c2 * np.abs(s) ** g.c3)) * g.c4
        return psi_s * power * first + g.alpha5 * s + self.alpha6 * smooth

    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """Torque u = −h(x)⁻¹ (u_a + u_b) (Eq. 20) for this control period [N·m]."""
        q = np.asarray(measurement.q, dtype=float)
        v = np.asarray(measurement.v, dtype=float)
        if q.shape != (self.nv,) or v.shape != (self.nv,):
            raise StateError(
                f"measurement q, v must have shape ({self.nv},), got {q.shape} and {v.shape}"
            )
        terms = model.terms(q, v)
        xi1 = q - reference.q
        xi2 = v - reference.v
        drift = terms.g - reference.a  # G(x) = g(x) − ÿ_des
        xi2_dot = None
        if self.observer.acceleration == "measured":
            if measurement.a is None:
                raise StateError(
                    "FTSMC(acceleration='measured') needs Measurement.a; simulate an ideal "
                    "accelerometer or use acceleration='finite_difference'"
                )
            xi2_dot = np.asarray(measurement.a, dtype=float) - reference.a
        est = self.observer.update(xi2, drift, terms.h, measurement.tau_applied, xi2_dot)

        if self._t0 is None:
            self._t0 = float(measurement.t)
        elapsed = float(measurement.t) - self._t0
        # The operations of switching_gain, sliding_variable, sliding_rate_terms and
        # reaching_term in the same order (so the same bits), with gain products, sign(Ξ1),
        # |Ξ1|, tanh(Ξ1/ν1) and sign(s) evaluated once (issue 7: speed).
        g = self.gains
        c = self._constants()
        d_hat = est.d_hat
        if elapsed <= self.t_obs:
            self.alpha6 = g.alpha6_star + np.abs(d_hat) + g.eta
        else:
            self.alpha6 = g.alpha6_star.copy()
        abs_xi1 = np.abs(xi1)
        th = np.tanh(xi1 / g.nu1)
        s = xi2 + g.theta1 * (abs_xi1**g.omega * np.sign(xi1)) + g.theta2 * th
        rate = (
            c.theta1_omega * abs_xi1**c.omega_minus_1 * xi2 + c.theta2_nu1 * (1.0 - th * th) * xi2
        )
        self.u_a = drift + d_hat + rate
        self.u_b = self._reaching(s)
        h_inv = np.asarray(terms.h_inv, dtype=float).reshape(self.nv, self.nv)
        tau = -(h_inv @ (self.u_a + self.u_b))

        self.signals.s = s
        self.signals.d_hat = est.d_hat.copy()
        self.signals.obs_error = est.theta1_tilde.copy()
        return tau
