r"""The paper's controller: fixed-time sliding mode control with the FVECDO (Eq. 16–22, 30).

Per joint i (Eq. 52–54; the vector form for several joints multiplies by h(x)⁻¹ = M0):

* sliding variable (Eq. 16): s = Ξ2 + ϑ1 sig(Ξ1)^Ω + ϑ2 tanh(Ξ1/ν1);
* equivalent part (Eq. 21): u_a = G(x) + D̂a + ϑ1 Ω |Ξ1|^(Ω−1) Ξ2
  + (ϑ2/ν1)(1 − tanh²(Ξ1/ν1)) Ξ2, with G = g(x) − ÿ_des and D̂a from the FVECDO;
* reaching part, Eq. (30) (default): u_b = ψ(s) χ(s)^φ(s) sign(s) + α5 s + α6 tanh(s/ν1),
  or Eq. (22): u_b = α4 χ(s)^φ(s) sign(s) + α5 s + α6 sign(s);
* switching gain (Eq. 19): α6 = α6* + |D̂a| + η for t ≤ T_Obs, α6* after, with t counted
  from the first update after [`FTSMC.reset`][ftsmc_pin.controllers.ftsmc.FTSMC.reset] and T_Obs
  from Eq. (13) unless given;
* torque (Eq. 20): u = −h(x)⁻¹ (u_a + u_b) = −M0 (u_a + u_b) [N·m].

Options of [`SlidingParams`][ftsmc_pin.params.SlidingParams] beside the printed law:
``smooth_sign`` (tanh(s/ν1) also in the first term of Eq. 30, PAPER-NOTES item 8) and
``high_degree_limit`` (saturation of χ(s)^φ(s), PAPER-NOTES item 9).

Where it lives: `ftsmc_step` is the whole per-period law (observer included), written
once with the pieces `sliding_variable`, `sliding_rate_terms`,
`switching_gain` and `reaching_term` (scalar functions of one joint); the
[`FTSMC`][ftsmc_pin.controllers.ftsmc.FTSMC] class validates the gains, holds the state and calls
it in ``update()``, and the
simulator calls the same function.

Sampled data (measured in tests/test_ftsmc.py, printed gains, dt = 1 ms, double integrator):
the loop converges only from |s(0)| < 89.1 rad/s (beyond, dt·ψχ^φ > 2|s| and s diverges in
a few samples; ``high_degree_limit=100`` removes the limit). In steady state the printed law
oscillates with period two (|s| ≈ 2·10⁻³ rad/s before T_Obs, 6.6·10⁻⁴ after);
``smooth_sign`` removes it only where dt·(c1c4 + α6)/ν1 < 2, i.e. after T_Obs with η = 2.

``discretization="implicit"`` samples the set-valued law by backward Euler instead (Acary &
Brogliato 2010; Polyakov, Efimov & Brogliato 2019): with s_k measured, z solves
z + dt·R(z) ∋ s_k (`implicit_sliding`) and u_b = (s_k − z)/dt, so the nominal
discrete loop lands on s_{k+1} = z: |s| never increases, reaches 0 exactly (z = 0 once
|s_k| ≤ dt·R(0⁺)) and stays there, from any s(0). The FVECDO's correction is sampled the same
way. One compiled law: the choice is an option of the law's record (``implicit``).

Long module: the law, its implicit variant and the settling times of its own reaching term
are one law's functions, compiled and edited together.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .. import bounds
from .._jit import jit
from ..errors import InvalidParameter
from ..functions import backward_euler_start, backward_euler_step, chi_pow_phi, psi, sig, sign
from ..observer import (
    FVECDO,
    OBSERVER_FIELDS,
    OBSERVER_JOINT_FIELDS,
    OBSERVER_STATUS_FIELDS,
    AccelerationSource,
    Discretization,
    ObserverState,
    check_discretization,
    fvecdo_reset,
    fvecdo_step,
    implicit_error_periods,
)
from ..params import ObserverParams, SlidingParams, preset
from .base import (
    IO_TIME,
    CompiledController,
    float_dtype,
    has_acceleration,
    io_inputs,
    io_outputs,
    record,
    torque,
    word_dtype,
    words,
)

#: Sliding gains of one joint, as the compiled law reads them (fields of SlidingParams).
SLIDING_FIELDS: tuple[str, ...] = SlidingParams._gain_fields
# (Observer fields last: a record that began with them would pass for the observer's own
# record type, and numba would reuse the observer's compiled step for it.)
#: The gains of one joint: sliding (Eq. 16–30), then observer (Eq. 8–10).
FTSMC_DTYPE = float_dtype(*SLIDING_FIELDS, *OBSERVER_FIELDS)


class ReachingLawCode(IntEnum):
    """``reaching_law`` of [`LAW_DTYPE`][ftsmc_pin.controllers.ftsmc.LAW_DTYPE]: Eq. (30),
    the simulated law, or Eq. (22), the law of the proofs."""

    EQ30 = 0
    EQ22 = 1


EQ30, EQ22 = ReachingLawCode.EQ30, ReachingLawCode.EQ22

#: The options of the law, one record for all joints: which reaching law, ``smooth_sign``,
#: whether χ^φ is saturated (``saturated``) and at which ``high_degree_limit``, T_Obs [s],
#: the control period dt [s], whether Θ̇1 is measured, whether the law is sampled implicitly.
LAW_DTYPE = np.dtype([
    ("reaching_law", np.int8), ("smooth_sign", np.bool_), ("saturated", np.bool_),
    ("high_degree_limit", np.float64), ("t_obs", np.float64), ("dt", np.float64),
    ("measured", np.bool_), ("implicit", np.bool_),
])  # fmt: skip


#: Return code of `ftsmc_step` when the measured acceleration is missing (0: no error). A
#: plain int: an IntEnum member returned to Python would be boxed at every call.
NEEDS_ACCELERATION = 1

#: The law's status, one record for all joints: the observer's (`OBSERVER_STATUS_DTYPE`),
#: then the Eq. 19 clock, ``clock_started`` at the first update since the reset, at the time
#: ``t0`` [s].
STATUS_DTYPE = word_dtype([
    *OBSERVER_STATUS_FIELDS, ("clock_started", np.bool_), ("t0", np.float64)
])  # fmt: skip
#: What the law keeps of each joint, one record per joint: α6 (Eq. 19) [rad/s²] and the two
#: parts of the command, u_a (Eq. 21) and u_b (Eq. 30 or 22) [rad/s²], of the last update;
#: then the observer's state of the joint (`OBSERVER_JOINT_DTYPE`).
JOINT_DTYPE = float_dtype("alpha6", "u_a", "u_b", *OBSERVER_JOINT_FIELDS)


def ftsmc_state_size(nv: int) -> int:
    """Number of float64 elements of the FTSMC's state array for ``nv`` joints: the status
    record, one joint record per joint, h(x_{k−1}) (nv × nv) for the observer."""
    return words(STATUS_DTYPE) + nv * words(JOINT_DTYPE) + nv * nv


# The float64 words of the status record and of one joint record (numba folds the constants).
_STATUS_WORDS, _JOINT_WORDS = words(STATUS_DTYPE), words(JOINT_DTYPE)


@jit
def ftsmc_parts(state, nv):
    """The FTSMC's state array by name: (status, joints, h_prev) (`FTSMCState`), views of the
    same memory. The observer reads the same three (its fields are among theirs)."""
    a = _STATUS_WORDS
    b = a + nv * _JOINT_WORDS
    return (state[:a].view(STATUS_DTYPE), state[a:b].view(JOINT_DTYPE),
            state[b : b + nv * nv].reshape((nv, nv)))  # fmt: skip


class FTSMCState(NamedTuple):
    """The FTSMC's state by name: views of its one float64 array (`ftsmc_parts`), which is
    what `ftsmc_step` is given (one float64 array is the cheapest argument for numba to
    dispatch on).

    Attributes:
        status: one record of `STATUS_DTYPE` (an array of one).
        joints: one record of `JOINT_DTYPE` per joint.
        h_prev: h(x_{k−1}) (nv × nv), for the observer's Eq. 8.
    """

    status: np.ndarray
    joints: np.ndarray
    h_prev: np.ndarray


def ftsmc_view(state: np.ndarray, nv: int) -> FTSMCState:
    """The FTSMC state array ``state`` by name (views, not copies)."""
    return FTSMCState(*ftsmc_parts.py_func(state, nv))


def observer_of_ftsmc(state: np.ndarray, nv: int) -> ObserverState:
    """The observer's parts of an FTSMC state array (its fields are among the FTSMC's)."""
    return ObserverState(*ftsmc_parts.py_func(state, nv))


@jit
def sliding_variable(xi1, xi2, p):
    r"""s = Ξ2 + ϑ1 sig(Ξ1)^Ω + ϑ2 tanh(Ξ1/ν1) (Eq. 16) [rad/s], one joint.

    Args:
        xi1: tracking error Ξ1 = y − y_des [rad].
        xi2: its rate Ξ2 = ẏ − ẏ_des [rad/s].
        p: the joint's gains (a record of `FTSMC_DTYPE`).
    """
    return xi2 + p.theta1 * sig(xi1, p.omega) + p.theta2 * math.tanh(xi1 / p.nu1)


@jit
def sliding_rate_terms(xi1, xi2, p):
    r"""ϑ1 Ω |Ξ1|^(Ω−1) Ξ2 + (ϑ2/ν1)(1 − tanh²(Ξ1/ν1)) Ξ2 (Eq. 17, 21) [rad/s²], one joint.

    ds/dt = Ξ̇2 + this. With Ω < 1 (opt-in only) the first term is unbounded as Ξ1 → 0.
    """
    th = math.tanh(xi1 / p.nu1)
    return (
        p.theta1 * p.omega * abs(xi1) ** (p.omega - 1.0) * xi2
        + (p.theta2 / p.nu1) * (1.0 - th * th) * xi2
    )


@jit
def switching_gain(elapsed, d_hat, p, t_obs):
    r"""α6 of Eq. (19): α6* + |D̂a| + η for 0 ≤ t ≤ T_Obs, α6* afterwards [rad/s²], one joint.

    Args:
        elapsed: time since the controller started [s].
        d_hat: disturbance estimate D̂a [rad/s²].
        p: the joint's gains.
        t_obs: T_Obs [s].
    """
    if elapsed <= t_obs:
        return p.alpha6_star + abs(d_hat) + p.eta
    return p.alpha6_star


@jit
def reaching_term(s, alpha6, p, law):
    r"""u_b of Eq. (30), or of Eq. (22) [rad/s²], one joint (gains ``p``, options ``law``).

    Eq. (30): ψ(s) χ(s)^φ(s) sign(s) + α5 s + α6 tanh(s/ν1) (``smooth_sign``: the first
    sign(s) becomes tanh(s/ν1) too). Eq. (22): α4 χ(s)^φ(s) sign(s) + α5 s + α6 sign(s).
    When ``saturated``, χ(s)^φ(s) is replaced by min(χ(s)^φ(s), L), L = ``high_degree_limit``.
    """
    power = chi_pow_phi(s, p.p2, p.lambda2, p.mu2)
    if law.saturated:
        power = min(power, law.high_degree_limit)
    if law.reaching_law == EQ22:
        return p.alpha4 * power * sign(s) + p.alpha5 * s + alpha6 * sign(s)
    smooth = math.tanh(s / p.nu1)
    first = smooth if law.smooth_sign else sign(s)
    return psi(s, p.c1, p.c2, p.c3, p.c4) * power * first + p.alpha5 * s + alpha6 * smooth


@jit
def implicit_sliding(s, alpha6, p, law):
    r"""Backward-Euler step of ṡ = −R(s): the z with z + dt·R(z) ∋ ``s`` [rad/s], one joint.

    R(x) = `reaching_term` (x, α6, p, law), the very function the explicit law applies, with
    its sign read as the set-valued Sgn (Sgn(0) = [−1, 1]); R is odd and increasing, so z is
    unique and lies between 0 and s, and z = 0 when |s| ≤ dt·R(0⁺) (c1c4 for Eq. 30, α4 + α6
    for Eq. 22, 0 with ``smooth_sign``); dt is ``law.dt``. Solved by
    `backward_euler_step`, the solver of the observer's implicit
    step too. The applied reaching term is
    u_b = (s − z)/dt, an element of R(z).
    """
    st = backward_euler_start(s, law.dt)
    while not st.done:
        st = backward_euler_step(st, reaching_term(st.x, alpha6, p, law))
    return st.x


@jit
def implicit_reaching_periods(s0, alpha6, p, law, band, max_periods):
    """Periods the implicit reaching map s ↦ z(s) (`implicit_sliding`, α6 fixed) takes
    from s0 into |s| ≤ ``band`` (``max_periods`` + 1 if it does not within that many)."""
    s = s0
    for k in range(max_periods + 1):
        if abs(s) <= band:
            return k
        s = implicit_sliding(s, alpha6, p, law)
    return max_periods + 1


@jit
def ftsmc_step(params, state, io):
    r"""One control period of the FTSMC with its FVECDO (Eq. 8–10, 16–22, 30), all joints.

    u = −h(x)⁻¹ (u_a + u_b) (Eq. 20) with u_a = G(x) + D̂a + ∂s/∂Ξ1·Ξ2 (Eq. 21), u_b the
    reaching term, α6 from Eq. (19) with t counted from the first update since the reset.

    Args:
        params: (options, gains): one record of `LAW_DTYPE` (in an array of one) and
            one record of `FTSMC_DTYPE` per joint.
        state: the law's state array (by name: `ftsmc_parts`), updated in place.
        io: inputs and outputs (`IOBuffer`).

    Returns:
        0, or `NEEDS_ACCELERATION`.
    """
    options, gains = params
    law = options[0]
    nv = gains.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat_out, obs_error_out = io_outputs(io, nv)
    if law.measured and not has_acceleration(io):
        return NEEDS_ACCELERATION
    status, joints, h_prev = ftsmc_parts(state, nv)
    xi2 = v - v_des
    drift = g - a_des  # G(x) = g(x) − ÿ_des
    xi2_dot = a_meas - a_des
    fvecdo_step(
        gains, (status, joints, h_prev), xi2, drift, h, tau_applied, xi2_dot, law.measured, law.dt,
        law.implicit,
    )  # fmt: skip
    clock = status[0]
    t = io[IO_TIME]
    if not clock.clock_started:
        clock.clock_started = True
        clock.t0 = t
    elapsed = t - clock.t0
    accel = np.empty(nv)
    for i in range(nv):
        p = gains[i]
        mine = joints[i]  # the FTSMC's fields and the observer's of joint i
        d_hat = mine.d_hat
        xi1 = q[i] - q_des[i]
        mine.alpha6 = switching_gain(elapsed, d_hat, p, law.t_obs)
        s = sliding_variable(xi1, xi2[i], p)
        mine.u_a = drift[i] + d_hat + sliding_rate_terms(xi1, xi2[i], p)
        if law.implicit:  # u_b = (s_k − z)/dt ∈ R(z), z + dt·R(z) ∋ s_k
            mine.u_b = (s - implicit_sliding(s, mine.alpha6, p, law)) / law.dt
        else:
            mine.u_b = reaching_term(s, mine.alpha6, p, law)
        accel[i] = mine.u_a + mine.u_b
        s_out[i] = s
        d_hat_out[i] = d_hat
        obs_error_out[i] = mine.theta1_tilde
    torque(h_inv, accel, -1.0, tau)  # Eq. 20
    return 0


def _ftsmc_reset(state: FTSMCState, theta1_hat0: np.ndarray) -> None:
    observer = ObserverState(*state)  # the observer's fields are among the FTSMC's
    fvecdo_reset(observer, np.zeros(theta1_hat0.size), False, theta1_hat0)  # Ξ̂2(0) = Ξ2(0)
    state.status["clock_started"] = False
    state.status["t0"] = 0.0
    state.joints["alpha6"] = np.nan  # before the first update
    state.joints["u_a"] = 0.0
    state.joints["u_b"] = 0.0


class FTSMC(CompiledController):
    r"""The proposed controller: FTSMC (Eq. 20–22/30) with the FVECDO (Eq. 8–10).

    With the tracking error Ξ1 = y − y_des and its rate Ξ2 = ẏ − ẏ_des, the sliding variable
    is s = Ξ2 + ϑ1 sig(Ξ1)^Ω + ϑ2 tanh(Ξ1/ν1) (Eq. 16, `sliding_variable`). The torque
    is u = −h(x)⁻¹(u_a + u_b) (Eq. 20): u_a is the equivalent term of Eq. 21, which uses the
    observer's estimate D̂a, and u_b the reaching law of Eq. 30,
    ψ(s) χ^φ(s) sign(s) + α5 s + α6 tanh(s/ν1), or of Eq. 22 (`reaching_term`).
    The law is `ftsmc_step`.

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
        discretization: how the law is sampled: ``"explicit"`` (default, the paper's scheme:
            Eq. 30/22 evaluated at s_k, the observer's correction by explicit Euler) or
            ``"implicit"`` (backward Euler of the set-valued law: u_b = (s_k − z)/dt with
            z + dt·R(z) ∋ s_k, `implicit_sliding`, and the observer's correction by
            `implicit_error_step`).
        name: the instance's name (files, metrics); ``"ftsmc"`` by default.

    Attributes:
        law_gains: the gains as the law reads them, one record of `FTSMC_DTYPE` per
            joint (sliding and observer gains, by name).
        law_options: the law's options, one record of `LAW_DTYPE` (in an array of one).
        law_params: (``law_options``, ``law_gains``), what `ftsmc_step` is called with.
        law_state: the law's state, one float64 array (what `ftsmc_step` updates).
        state: the same state by name (`FTSMCState`: records viewing ``law_state``).
        t_bound: the proven bound of the law in use [s]: Eq. 24 (with the derived T'_s) for
            the Eq. 22 law, T'_r of Eq. 41 plus T'_s for the Eq. 30 law (practical fixed
            time, δ0 = 0.5).
    """

    name = "ftsmc"
    label = "FTSMC (proposed)"
    law = ftsmc_step
    errors = {
        NEEDS_ACCELERATION: "FTSMC(acceleration='measured') needs Measurement.a; simulate an "
        "ideal accelerometer or use acceleration='finite_difference'"
    }

    def __init__(
        self,
        nv: int,
        dt: float,
        observer: ObserverParams | None = None,
        sliding: SlidingParams | None = None,
        acceleration: AccelerationSource = "finite_difference",
        t_obs: float | None = None,
        theta1_hat0: float | ArrayLike | None = None,
        discretization: Discretization = "explicit",
        name: str | None = None,
    ) -> None:
        super().__init__(nv, dt, name=name)
        self.discretization = check_discretization(discretization)
        if self.discretization == "implicit":
            self.label = "FTSMC (proposed), implicit discretization"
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
        # Validates the observer gains and the acceleration source.
        self.observer = FVECDO(
            self.nv, self.dt, self.observer_params, acceleration, self.discretization
        )
        if t_obs is None:
            t_obs = bounds.t_obs(self.observer_params)
        if isinstance(t_obs, bool) or not isinstance(t_obs, (int, float, np.floating)):
            raise InvalidParameter("t_obs", t_obs, "must be a time in s (a number)")
        if not (np.isfinite(t_obs) and t_obs >= 0):
            raise InvalidParameter(
                "t_obs", t_obs, "the switching time of Eq. 19 must be a finite time ≥ 0 s"
            )
        self._t_obs = float(t_obs)
        if self.sliding_params.reaching_law == "eq22":
            self.t_bound = bounds.t_total(self.sliding_params)
        else:
            self.t_bound = bounds.t_total_practical(self.sliding_params)
        self.law_state = np.zeros(ftsmc_state_size(self.nv))
        # The observer's state is the law's: ``self.observer`` shows the live FVECDO (Θ̃1, D̂a,
        # ...) of this controller, not a second copy.
        self.observer.share(self.law_state, observer_of_ftsmc)
        self._build_params()
        self.reset()

    def _build_params(self) -> None:
        sp = self.sliding_params
        obs = self.observer.gains
        self.law_gains = record(
            FTSMC_DTYPE,
            self.nv,
            **{n: getattr(obs, n) for n in OBSERVER_FIELDS},
            **{n: getattr(self.gains, n) for n in SLIDING_FIELDS},
        )
        self.law_options = np.zeros(1, dtype=LAW_DTYPE)
        law = self.law_options[0]
        law["reaching_law"] = EQ22 if sp.reaching_law == "eq22" else EQ30
        law["smooth_sign"] = sp.smooth_sign
        law["saturated"] = sp.high_degree_limit is not None
        law["high_degree_limit"] = (
            math.nan if sp.high_degree_limit is None else sp.high_degree_limit
        )
        law["t_obs"] = self._t_obs
        law["dt"] = self.dt
        law["measured"] = self.observer.acceleration == "measured"
        law["implicit"] = self.discretization == "implicit"
        self.law_params = (self.law_options, self.law_gains)

    @property
    def t_obs(self) -> float:
        """Switching time T_Obs of Eq. (19) [s]."""
        return self._t_obs

    @t_obs.setter
    def t_obs(self, value: float) -> None:
        if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value >= 0):
            raise InvalidParameter("t_obs", value, "must be a finite time ≥ 0 s")
        self._t_obs = float(value)
        self.law_options["t_obs"] = self._t_obs

    @classmethod
    def from_preset(cls, name: str, nv: int, dt: float, **overrides: Any) -> FTSMC:
        """Controller with a named preset's gains (``params.PRESETS``, the presets of scenario
        files: ``"example1"``, ``"example2"``, ``"example2_printed"``).

        Each override goes to the parameter set that has it (observer or sliding gains), or
        to the constructor (``acceleration``, ``t_obs``, ``theta1_hat0``,
        ``discretization``, ``name``); unknown names are an error.
        """
        observer, sliding = preset(name)
        obs_keys = set(ObserverParams.field_names())
        sl_keys = set(SlidingParams.field_names())
        ctor_keys = {"acceleration", "t_obs", "theta1_hat0", "discretization", "name"}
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

    def gain_records(self) -> tuple[tuple[str, Any], ...]:
        """The observer's gains under ``observer`` and the sliding variable's and reaching
        law's under ``sliding`` (the scenario entry's sub-tables)."""
        return (("observer", self.observer_params), ("sliding", self.sliding_params))

    def reset(self) -> None:
        """Reset the observer (Ξ̂2(0) = Ξ2(0), Θ̂1(0) = ``theta1_hat0`` or 0) and the Eq. 19
        clock."""
        hat0 = np.zeros(self.nv) if self.theta1_hat0 is None else self.theta1_hat0
        _ftsmc_reset(self.state, hat0)
        self.signals.s[:] = np.nan
        self.signals.d_hat[:] = np.nan
        self.signals.obs_error[:] = np.nan

    @property
    def state(self) -> FTSMCState:
        """The law's state by name (`FTSMCState`), views of ``law_state``."""
        return ftsmc_view(self.law_state, self.nv)

    def _field(self, name: str) -> np.ndarray:
        return self.state.joints[name].copy()

    @property
    def alpha6(self) -> np.ndarray:
        """Switching gain α6 of the last update (Eq. 19) [rad/s²] (NaN before the first)."""
        return self._field("alpha6")

    @property
    def u_a(self) -> np.ndarray:
        """Equivalent part u_a of the last update (Eq. 21) [rad/s²]."""
        return self._field("u_a")

    @property
    def u_b(self) -> np.ndarray:
        """Reaching part u_b of the last update (Eq. 30 or 22) [rad/s²]."""
        return self._field("u_b")


# --- the laws' own settling, beside the closed-form bounds of ftsmc_pin.bounds ----------------


def reaching_settling_time(
    sliding: SlidingParams,
    s0: float = math.inf,
    band: float = 0.0,
    alpha6: float | None = None,
) -> float:
    r"""Exact time for |s| to go from ``s0`` to ``band`` under ṡ = −R(s) in continuous time [s].

    The reaching phase of the nominal loop (ṡ = −u_b once u_a cancels the rest, Eq. 20–21),
    with R the law's own compiled `reaching_term` and α6
    held fixed: ∫_band^s0 ds/R(s), the worst joint. It is what T'_r of Eq. (23)/(41) bounds for
    the printed law, and it follows an edit of R (a new gain, another ψ) where those closed
    forms, written for the printed law, cannot.

    Args:
        sliding: sliding gains.
        s0: initial |s| [rad/s] (∞ for the supremum over initial states).
        band: final |s| [rad/s].
        alpha6: α6 [rad/s²]; default α6* (its value after T_Obs, Eq. 19).
    """
    if not 0 <= band <= s0:
        raise InvalidParameter("band, s0", (band, s0), "needs 0 ≤ band ≤ s0")
    ctrl = FTSMC(sliding.n_joints or 1, 1e-3, sliding=sliding)
    law = ctrl.law_options[0]
    return max(
        bounds.settling_integral(
            lambda x, r=rec: reaching_term(
                x, r["alpha6_star"] if alpha6 is None else alpha6, r, law
            ),
            s0,
            band,
        )
        for rec in ctrl.law_gains
    )


def implicit_periods(
    observer: ObserverParams,
    sliding: SlidingParams,
    dt: float = 1e-3,
    s_max: float = 1e6,
    n: int = 241,
) -> tuple[int, float, int, float]:
    """The discrete-time view of the implicit scheme: periods to s = 0 and to Θ̃1 = 0.

    Iterates the implicit maps (the nominal loop: s_{k+1} = z_k with z_k + dt·R(z_k) ∋ s_k,
    α6 = α6*; Θ̃1[k] = z with z + dt·F(z) ∋ Θ̃1[k−1]) from every point of a log grid of
    ``n`` values in [1e-6, ``s_max``] (R and F are odd: one sign suffices), worst joint.

    Returns:
        (reaching periods, worst |s(0)|, observer periods, worst |Θ̃1(0)|).
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise InvalidParameter("dt", dt, "the control period must be a finite time > 0 s")
    if not (isinstance(s_max, (int, float)) and 1e-6 < s_max < math.inf):
        raise InvalidParameter("s_max", s_max, "must be a finite number above 1e-6 rad/s")
    nv = max(np.size(getattr(sliding, f)) for f in sliding._gain_fields)
    nv = max(nv, max(np.size(getattr(observer, f)) for f in observer._gain_fields))
    ctrl = FTSMC(nv, float(dt), observer=observer, sliding=sliding, discretization="implicit")
    grid = np.logspace(-6, math.log10(s_max), n)
    most = 10_000_000
    reach, reach_at, obs, obs_at = -1, math.nan, -1, math.nan
    law = ctrl.law_options[0]
    for rec in ctrl.law_gains:
        for x0 in grid:
            k = int(implicit_reaching_periods(x0, rec["alpha6_star"], rec, law, 0.0, most))
            if k > reach:
                reach, reach_at = k, float(x0)
            k = int(implicit_error_periods(x0, rec, float(dt), 0.0, most))
            if k > obs:
                obs, obs_at = k, float(x0)
    return reach, reach_at, obs, obs_at
