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
* ``discretization="implicit"``: the correction is a backward-Euler step of the set-valued
  law, Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1] (`implicit_error_step`; Sgn(0) = [−1, 1],
  so z = 0 once |Θ̃1[k−1]| ≤ dt·α1). |Θ̃1| then never increases, reaches 0 exactly and stays
  there, from any initial error (Acary & Brogliato 2010; Polyakov, Efimov & Brogliato 2019).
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

The whole sampled step is one compiled function, `fvecdo_step`, written in the paper's order
so that it can be read beside Eq. 8–10: Eq. 8 (Ξ̂2), Eq. 9 (Θ1), Eq. 10's dΘ̂1/dt as its
ℓ2⁻¹Θ̇2 term (integrated exactly) plus F(Θ̃1) (`error_rate_scalar`, its other terms one by
one), then the acceleration Θ̇1, decided once for the chosen source, and d̂*, D̂a. The implicit
variant solves with the same F. Its state is named: the observer's own states Ξ̂2 and Θ̂1 and
what it keeps of the last period are fields of one record per joint (`ObserverState`); the
`FVECDO` class validates and holds it, and the FTSMC's compiled law calls the same function
on the observer's fields of its own records.

Initialization ([`FVECDO.reset`][ftsmc_pin.observer.FVECDO.reset]): by default Ξ̂2(0) = Ξ2(0), so
    Θ1(0) = 0, and
Θ̂1(0) = 0, so Θ̃1(0) = 0 and Θ̃1 stays 0: D̂a is the model inversion from the first
difference on. Pass ``xi2_hat0`` (and/or ``theta1_hat0``) to start with an observer error
Θ̃1(0) = Ξ2(0) − Ξ̂2(0) − Θ̂1(0), which the correction terms remove in fixed time
(bound T_Obs of Eq. 13, `ftsmc_pin.bounds.t_obs`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._jit import jit
from .bounds import settling_integral
from .controllers.base import float_dtype, record, word_dtype, words
from .errors import InvalidParameter, StateError
from .functions import backward_euler_start, backward_euler_step, chi_pow_phi_sign, sig
from .interfaces import FloatArray
from .params import ObserverArrays, ObserverParams

AccelerationSource = Literal["finite_difference", "measured"]
ACCELERATION_SOURCES: tuple[str, ...] = ("finite_difference", "measured")
Discretization = Literal["explicit", "implicit"]
#: How the correction terms (and the FTSMC's reaching law) are sampled: ``"explicit"`` (the
#: paper's explicit Euler) or ``"implicit"`` (backward Euler of the set-valued law).
DISCRETIZATIONS: tuple[str, ...] = ("explicit", "implicit")


def check_discretization(value: object) -> Discretization:
    """``value`` if it names a discretization, else
    [`InvalidParameter`][ftsmc_pin.errors.InvalidParameter]."""
    if value not in DISCRETIZATIONS:
        raise InvalidParameter(
            "discretization",
            value,
            "must be 'explicit' (the paper's explicit Euler step) or 'implicit' (backward "
            "Euler of the set-valued law: no numerical chattering, any initial state)",
        )
    return value  # type: ignore[return-value]


#: Observer gains of one joint, as the compiled step reads them (fields of ObserverParams).
OBSERVER_FIELDS: tuple[str, ...] = ObserverParams._gain_fields
OBSERVER_DTYPE = float_dtype(*OBSERVER_FIELDS)

#: The observer's status, one record for all joints: ``started`` once the first update has set
#: the initial states, and ``given_xi2_hat0`` when Ξ̂2(0) was given (else Ξ̂2(0) = Ξ2(0)).
OBSERVER_STATUS_FIELDS: list[tuple[str, type]] = [
    ("started", np.bool_), ("given_xi2_hat0", np.bool_)
]  # fmt: skip
OBSERVER_STATUS_DTYPE = word_dtype(OBSERVER_STATUS_FIELDS)

#: The observer's state of one joint, by name: its own states Ξ̂2 (Eq. 8) and Θ̂1 (Eq. 10);
#: Θ1 = Ξ2 − Ξ̂2 (Eq. 9), Θ̃1 = Θ1 − Θ̂1 and D̂a (Eq. 10) of the last update; Ξ2 and G(x) of the
#: previous instant (where the finite-difference estimate refers to); the initial states
#: Ξ̂2(0) and Θ̂1(0) of the next reset. All in rad/s, D̂a and G in rad/s².
OBSERVER_JOINT_FIELDS: tuple[str, ...] = (
    "xi2_hat", "theta1_hat", "theta1", "theta1_tilde", "d_hat", "xi2_prev", "drift_prev",
    "xi2_hat0", "theta1_hat0",
)  # fmt: skip
OBSERVER_JOINT_DTYPE = float_dtype(*OBSERVER_JOINT_FIELDS)


class ObserverState(NamedTuple):
    """The observer's state for ``nv`` joints, by name. `fvecdo_step` takes the three as a
    plain tuple; its records may hold more fields than the observer's (the FTSMC keeps its
    own beside them, in the same records: `FTSMC.state`).

    Attributes:
        status: one record with the fields of `OBSERVER_STATUS_DTYPE` (an array of one).
        joints: one record with the fields of `OBSERVER_JOINT_DTYPE` per joint.
        h_prev: h(x_{k−1}) of the previous update (nv × nv), for Eq. 8 over the last period.
    """

    status: np.ndarray
    joints: np.ndarray
    h_prev: np.ndarray


def state_size(nv: int) -> int:
    """Number of float64 elements of a standalone observer's state array for ``nv`` joints:
    the status record, one joint record per joint, h(x_{k−1}) (nv × nv)."""
    return words(OBSERVER_STATUS_DTYPE) + nv * words(OBSERVER_JOINT_DTYPE) + nv * nv


def observer_view(state: FloatArray, nv: int) -> ObserverState:
    """The parts of a standalone observer's state array, by name (views, not copies)."""
    a = words(OBSERVER_STATUS_DTYPE)
    b = a + nv * words(OBSERVER_JOINT_DTYPE)
    return ObserverState(
        state[:a].view(OBSERVER_STATUS_DTYPE),
        state[a:b].view(OBSERVER_JOINT_DTYPE),
        state[b : b + nv * nv].reshape(nv, nv),
    )


@jit
def error_rate_scalar(x, p):
    r"""F(x): the terms of Eq. 10's dΘ̂1/dt other than ℓ2⁻¹Θ̇2, at Θ̃1 = x, one joint's gains ``p``.

    Eq. 10: dΘ̂1/dt = −ℓ2ℓ3 Θ̂1 + ℓ2⁻¹ Θ̇2 + α1 χ(Θ̃1)^φ(Θ̃1) sign(Θ̃1) + ℓ3 Θ2 + α2 Θ̃1
    + α3 sig(Θ̃1)^Υ. With Θ2 = ℓ2 Θ1 (Eq. 9), −ℓ2ℓ3 Θ̂1 + ℓ3 Θ2 = ℓ2ℓ3 (Θ1 − Θ̂1) = ℓ2ℓ3 Θ̃1,
    so dΘ̂1/dt = ℓ2⁻¹Θ̇2 + F(Θ̃1) and the error obeys dΘ̃1/dt = −F(Θ̃1) (Eq. 12 bounds
    V̇1 = −Θ̃1 F). The two linear terms are evaluated in this grouped form: printed apart, the
    rounding of −ℓ2ℓ3Θ̂1 + ℓ3Θ2 leaves F ≈ ±1e-17 where Θ̃1 = 0 exactly, and sign(Θ̃1) in the
    next period turns that into a kick of α1·dt.
    """
    linear = p.l2 * p.l3 * x  # −ℓ2ℓ3 Θ̂1 + ℓ3 Θ2 of Eq. 10, = ℓ2ℓ3 Θ̃1 by Eq. 9
    variable_exponent = p.alpha1 * chi_pow_phi_sign(x, p.p1, p.lambda1, p.mu1)  # α1 χ^φ sign
    proportional = p.alpha2 * x  # α2 Θ̃1
    finite_time = p.alpha3 * sig(x, p.upsilon)  # α3 sig(Θ̃1)^Υ
    return linear + variable_exponent + proportional + finite_time


@jit
def implicit_error_step(prev, p, dt):
    r"""Backward-Euler step of dΘ̃1/dt = −F(Θ̃1): the z with z + dt·F(z) ∋ ``prev`` [rad/s].

    F is `error_rate_scalar`, the function of the explicit step, with its sign term read
    as the set-valued Sgn: z = 0 when |prev| ≤ dt·F(0⁺) = dt·α1; otherwise z has the sign of
    ``prev`` and 0 < |z| < |prev| (F is increasing). Solved by
    `backward_euler_step`, the solver of the FTSMC's implicit step.
    """
    st = backward_euler_start(prev, dt)
    while not st.done:
        st = backward_euler_step(st, error_rate_scalar(st.x, p))
    return st.x


@jit
def implicit_error_periods(x0, p, dt, band, max_periods):
    """Periods the implicit error map (`implicit_error_step`) takes from Θ̃1(0) = x0 into
    |Θ̃1| ≤ ``band`` (``max_periods`` + 1 if it does not within that many)."""
    x = x0
    for k in range(max_periods + 1):
        if abs(x) <= band:
            return k
        x = implicit_error_step(x, p, dt)
    return max_periods + 1


def fvecdo_reset(state: ObserverState, xi2_hat0: FloatArray, given_xi2_hat0: bool,
                 theta1_hat0: FloatArray) -> None:  # fmt: skip
    """Forget the past: Ξ̂2(0) = ``xi2_hat0`` (or Ξ2(0) at the first update when
    ``given_xi2_hat0`` is False) and Θ̂1(0) = ``theta1_hat0``."""
    state.status["started"] = False
    state.status["given_xi2_hat0"] = given_xi2_hat0
    for name in OBSERVER_JOINT_FIELDS:
        state.joints[name] = 0.0
    state.joints["xi2_hat0"] = xi2_hat0
    state.joints["theta1_hat0"] = theta1_hat0
    state.joints["theta1_hat"] = theta1_hat0
    state.h_prev[:] = 0.0


@jit
def fvecdo_step(p, state, xi2, drift, h, tau_applied, xi2_dot, measured, dt, implicit):
    r"""One control period of the FVECDO (Eq. 8–10) for every joint, from t_{k−1} to t_k.

    Updates ``state`` in place: Ξ̂2 (Eq. 8), Θ1 (Eq. 9), Θ̂1 (Eq. 10), Θ̃1 = Θ1 − Θ̂1 and the
    estimate D̂a (Eq. 10), read from ``state.joints[i]`` by name afterwards. The sampling of
    each equation is the module docstring's.

    Args:
        p: gains, one record per joint (fields of `OBSERVER_FIELDS`).
        state: the observer's state, (status, joints, h_prev) (`ObserverState`), updated in
            place.
        xi2: Ξ2 = q̇ − ẏ_des at t_k [rad/s].
        drift: G(x_k) = g(x_k) − ÿ_des(t_k) [rad/s²].
        h: h(x_k) = M0⁻¹ (nv × nv).
        tau_applied: u = τ_{k−1}, held over [t_{k−1}, t_k] [N·m] (unused at the first update
            in the finite-difference form).
        xi2_dot: Ξ̇2(t_k) [rad/s²] when ``measured``, else unused.
        measured: Θ̇1 from the measured acceleration (else from the difference of Θ1).
        dt: control period [s].
        implicit: the terms F(Θ̃1) by backward Euler (`implicit_error_step`), else by
            explicit Euler (the paper's scheme).
    """
    nv = xi2.size
    status, joints, h_prev = state
    first = not status[0].started
    status[0].started = True
    for i in range(nv):
        g = p[i]
        o = joints[i]
        theta1_prev = o.theta1
        theta1_hat_prev = o.theta1_hat
        theta1_tilde_prev = o.theta1_tilde
        if first:  # the initial states (FVECDO.reset)
            o.xi2_hat = o.xi2_hat0 if status[0].given_xi2_hat0 else xi2[i]
            o.theta1 = xi2[i] - o.xi2_hat  # Eq. 9
            o.theta1_hat = o.theta1_hat0
        else:
            hu_prev = 0.0  # h(x_{k−1}) u over the last period
            for j in range(nv):
                hu_prev += h_prev[i, j] * tau_applied[j]
            # Eq. 8, dΞ̂2/dt = −ℓ1 Ξ̂2 + h(x) u: explicit Euler over [t_{k−1}, t_k].
            o.xi2_hat = o.xi2_hat + dt * (-g.l1 * o.xi2_hat + hu_prev)
            # Eq. 9: Θ1 = Ξ2 − Ξ̂2 (and Θ2 = ℓ2 Θ1).
            o.theta1 = xi2[i] - o.xi2_hat
            # Eq. 10, dΘ̂1/dt = ℓ2⁻¹Θ̇2 + F(Θ̃1) (error_rate_scalar), integrated over the period:
            # ℓ2⁻¹Θ̇2 = Θ̇1, whose integral is the change of Θ1, exactly;
            output_term = o.theta1 - theta1_prev
            # the other terms F(Θ̃1), by explicit Euler from Θ̃1[k−1], or by backward Euler:
            # Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1], the same F.
            if implicit:
                f_terms = theta1_tilde_prev - implicit_error_step(theta1_tilde_prev, g, dt)
            else:
                f_terms = dt * error_rate_scalar(theta1_tilde_prev, g)
            o.theta1_hat = theta1_hat_prev + output_term + f_terms
        o.theta1_tilde = o.theta1 - o.theta1_hat
        # The acceleration the observer needs, Θ̇1 = ℓ2⁻¹Θ̇2 in d̂* of Eq. 10, and the instant
        # the estimate refers to (Θ̂1, Ξ2 and G(x) of that instant):
        if measured:  # Θ̇1(t_k) = Ξ̇2(t_k) − dΞ̂2/dt(t_k), with Eq. 8 at t_k: D̂a at t_k
            hu = 0.0  # h(x_k) u
            for j in range(nv):
                hu += h[i, j] * tau_applied[j]
            theta1_dot = xi2_dot[i] - (-g.l1 * o.xi2_hat + hu)
            theta1_hat_at, xi2_at, drift_at = o.theta1_hat, xi2[i], drift[i]
        else:  # ΔΘ1/dt, the mean of Θ̇1 over the last period: D̂a at t_{k−1}
            theta1_dot = (o.theta1 - theta1_prev) / dt
            theta1_hat_at, xi2_at, drift_at = theta1_hat_prev, o.xi2_prev, o.drift_prev
        if first and not measured:
            o.d_hat = 0.0  # no previous sample, no difference yet
        else:
            # Eq. 10: d̂* = ℓ2⁻¹(ℓ1ℓ2 Θ̂1 + Θ̇2) = ℓ1 Θ̂1 + Θ̇1, and D̂a = d̂* − ℓ1 Ξ2 − G(x).
            d_star = g.l1 * theta1_hat_at + theta1_dot
            o.d_hat = d_star - g.l1 * xi2_at - drift_at
        o.xi2_prev = xi2[i]
        o.drift_prev = drift[i]
    for i in range(nv):
        for j in range(nv):
            h_prev[i, j] = h[i, j]


@jit
def _error_rate_array(x, p, out):
    for i in range(x.size):
        out[i] = error_rate_scalar(x[i], p[i % p.size])


def observer_record(gains: ObserverArrays) -> np.ndarray:
    """The observer gains (broadcast to nv joints) as the compiled step reads them."""
    return record(OBSERVER_DTYPE, gains.l1.size, **{n: getattr(gains, n) for n in OBSERVER_FIELDS})


def error_rate(theta_tilde: ArrayLike, gains: ObserverArrays) -> FloatArray:
    r"""F(Θ̃1), so that dΘ̃1/dt = −F(Θ̃1), joint by joint (`error_rate_scalar`).

    Args:
        theta_tilde: observer error Θ̃1 [rad/s], shape (nv,) or (m, nv) (or any shape for one
            joint's gains).
        gains: observer gains broadcast to the joints.
    """
    x = np.asarray(theta_tilde, dtype=float)
    rec = observer_record(gains)
    flat = np.ascontiguousarray(x).reshape(-1)
    if rec.size > 1 and (x.ndim == 0 or x.shape[-1] != rec.size):
        raise StateError(f"theta_tilde must end with {rec.size} joints, got shape {x.shape}")
    out = np.empty_like(flat)
    _error_rate_array(flat, rec, out)
    return out.reshape(x.shape)


def observer_settling_time(
    observer: ObserverParams, theta0: float = math.inf, band: float = 0.0
) -> float:
    r"""Exact time for |Θ̃1| to go from ``theta0`` to ``band`` in continuous time [s].

    The error dynamics are the autonomous ODE dΘ̃1/dt = −F(Θ̃1) (module docstring), so this
    is ∫_band^theta0 dx/F(x), with F the observer's own compiled `error_rate_scalar` (an edit
    of F reaches this time).
    It keeps the ℓ2ℓ3 term and the full χ^φ term that Eq. (12) drops, hence is far below T_Obs.

    Args:
        observer: observer gains.
        theta0: initial |Θ̃1| [rad/s] (∞ for the supremum over initial errors).
        band: final |Θ̃1| [rad/s].
    """
    if not 0 <= band <= theta0:
        raise InvalidParameter("band, theta0", (band, theta0), "needs 0 ≤ band ≤ theta0")
    records = observer_record(observer.broadcast(observer.n_joints or 1))
    return max(
        settling_integral(lambda x, r=rec: error_rate_scalar(x, r), theta0, band) for rec in records
    )


@dataclass(frozen=True)
class ObserverOutput:
    """What one [`FVECDO.update`][ftsmc_pin.observer.FVECDO.update] returns (arrays of shape (nv,)).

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
    r"""FVECDO, Eq. (8)–(10), one per joint, sampled at ``dt`` (the step: `fvecdo_step`).

    Args:
        nv: number of joints.
        dt: control period [s].
        params: observer gains (scalars or one per joint).
        acceleration: ``"finite_difference"`` (Θ̇1 from the measured velocity error over the
            last period; causal, D̂a refers to the previous instant) or ``"measured"``
            (a supplied acceleration error at the current instant).
        discretization: ``"explicit"`` (default, the paper's explicit Euler correction) or
            ``"implicit"`` (Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1], Sgn set-valued).

    Attributes:
        state: the float64 array that holds the state (the FTSMC's whole state array when
            this is an FTSMC's observer).
        parts: the state by name (`ObserverState`): views of ``state``, made afresh at each
            access (so a copy or a pickle of the observer stays consistent).
    """

    def __init__(
        self,
        nv: int,
        dt: float,
        params: ObserverParams,
        acceleration: AccelerationSource = "finite_difference",
        discretization: Discretization = "explicit",
    ) -> None:
        if isinstance(nv, bool) or not isinstance(nv, (int, np.integer)) or nv < 1:
            raise InvalidParameter("nv", nv, "the observer needs at least one joint")
        if not (isinstance(dt, (int, float, np.floating)) and dt > 0 and np.isfinite(dt)):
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
        self.discretization = check_discretization(discretization)
        self.gains = params.broadcast(self.nv)
        self.law_params = observer_record(self.gains)
        self.state = np.zeros(state_size(self.nv))
        self._parts_of: Callable[[FloatArray, int], ObserverState] = observer_view
        self._no_xi2_dot = np.zeros(self.nv)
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
        zeros = np.zeros(self.nv)
        x0 = zeros if xi2_hat0 is None else self._vec("xi2_hat0", xi2_hat0)
        t0 = zeros if theta1_hat0 is None else self._vec("theta1_hat0", theta1_hat0)
        fvecdo_reset(self.parts, x0, xi2_hat0 is not None, t0)

    def _field(self, name: str) -> FloatArray:
        return self.parts.joints[name].copy()

    @property
    def parts(self) -> ObserverState:
        """The state by name (`ObserverState`), views of ``state``."""
        return self._parts_of(self.state, self.nv)

    def share(self, state: FloatArray, parts_of: Callable[[FloatArray, int], ObserverState]):
        """Show another law's observer: its state array ``state``, whose observer parts
        ``parts_of(state, nv)`` gives (a module-level function, so that the observer pickles).
        The FTSMC makes its observer so."""
        self.state = state
        self._parts_of = parts_of

    @property
    def xi2_hat(self) -> FloatArray:
        """Ξ̂2, state of the auxiliary system Eq. (8) [rad/s]."""
        return self._field("xi2_hat")

    @property
    def theta1(self) -> FloatArray:
        """Θ1 = Ξ2 − Ξ̂2 (Eq. 9) [rad/s]."""
        return self._field("theta1")

    @property
    def theta1_hat(self) -> FloatArray:
        """Θ̂1, the observer's estimate of Θ1 (Eq. 10) [rad/s]."""
        return self._field("theta1_hat")

    @property
    def theta1_tilde(self) -> FloatArray:
        """Θ̃1 = Θ1 − Θ̂1 [rad/s]."""
        return self._field("theta1_tilde")

    @property
    def d_hat(self) -> FloatArray:
        """D̂a, the last disturbance estimate [rad/s²]."""
        return self._field("d_hat")

    def _vec(self, name: str, value: ArrayLike) -> FloatArray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.nv, float(arr))
        if arr.shape != (self.nv,):
            raise StateError(f"{name} must have shape ({self.nv},), got {arr.shape}")
        if not math.isfinite(float(arr.dot(arr))) and not np.all(np.isfinite(arr)):
            raise StateError(f"{name} must be finite, got {arr}")
        return arr

    def _mat(self, h: ArrayLike) -> FloatArray:
        arr = np.asarray(h, dtype=float)
        if arr.shape != (self.nv, self.nv):
            if self.nv == 1 and arr.size == 1:
                return arr.reshape(1, 1)
            raise StateError(f"h must have shape ({self.nv}, {self.nv}), got {arr.shape}")
        return np.ascontiguousarray(arr)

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
            tau_applied: torque held over the last period, from t_{k−1} to t_k [N·m] (ignored
                at the first update).
            xi2_dot: acceleration error Ξ̇2 = q̈ − ÿ_des at t_k [rad/s²]; required with
                ``acceleration="measured"``, ignored otherwise.

        Returns:
            D̂a and Θ1, Θ̂1, Θ̃1 at t_k.
        """
        xi2 = self._vec("xi2", xi2)
        drift = self._vec("drift", drift)
        h = self._mat(h)
        tau = self._vec("tau_applied", tau_applied)
        measured = self.acceleration == "measured"
        if measured:
            if xi2_dot is None:
                raise StateError(
                    "acceleration='measured' needs the acceleration error xi2_dot at every "
                    "update (Measurement.a − ÿ_des); use 'finite_difference' without one"
                )
            acc = self._vec("xi2_dot", xi2_dot)
        else:
            acc = self._no_xi2_dot
        implicit = self.discretization == "implicit"
        fvecdo_step(
            self.law_params, tuple(self.parts), xi2, drift, h, tau, acc, measured, self.dt, implicit
        )
        return ObserverOutput(
            d_hat=self.d_hat,
            theta1=self.theta1,
            theta1_hat=self.theta1_hat,
            theta1_tilde=self.theta1_tilde,
        )
