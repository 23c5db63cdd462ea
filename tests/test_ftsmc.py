"""FTSMC (Eq. 16–22, 30) with the FVECDO: the law, fixed-time convergence, sampled-data limits."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ftsmc_pin import bounds
from ftsmc_pin.controllers.base import per_joint
from ftsmc_pin.controllers.ftsmc import (
    FTSMC,
    reaching_term,
    sliding_rate_terms,
    sliding_variable,
    switching_gain,
)
from ftsmc_pin.errors import InvalidParameter, StateError
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample
from ftsmc_pin.params import ObserverParams, SlidingParams

DT = 1e-3  # [s] control period of the paper
SLIDING = SlidingParams()  # Example 1 as printed, η = 2
T_OBS = bounds.t_obs(ObserverParams())


class Law(NamedTuple):
    """What the compiled law reads: its options (one record) and the gains of every joint."""

    options: np.void
    rec: np.ndarray


def gains(params: SlidingParams, nv: int = 1) -> Law:
    """The records the compiled law reads for these sliding gains (T_Obs of Eq. 13)."""
    ctrl = FTSMC(nv, DT, sliding=params)
    return Law(ctrl.law_options[0], ctrl.law_gains)


GAINS = gains(SLIDING)


def reach(s, alpha6, g: Law) -> np.ndarray:
    """u_b (Eq. 30 or 22) joint by joint."""
    return per_joint(lambda x, a6, p: reaching_term(x, a6, p, g.options), g.rec, s, alpha6)


def switching(t, d_hat, g: Law) -> np.ndarray:
    """α6 of Eq. 19 joint by joint."""
    return per_joint(lambda e, d, p: switching_gain(e, d, p, g.options["t_obs"]), g.rec, t, d_hat)


class DoubleIntegrator:
    """ControlModel of q̈ = τ: g = 0, h = h⁻¹ = 1."""

    nv = 1

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        return NominalTerms(np.zeros(1), np.eye(1), np.eye(1))


class Pendulum1:
    """ControlModel of q̈ = −2 sin q + 0.5 τ (g = −2 sin q, h = 0.5, h⁻¹ = 2)."""

    nv = 1

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        return NominalTerms(-2.0 * np.sin(q), np.array([[0.5]]), np.array([[2.0]]))


ZERO_REF = ReferenceSample(np.zeros(1), np.zeros(1), np.zeros(1))


def test_torque_matches_hand_computation() -> None:
    """First update on a pendulum model: τ = −h⁻¹(u_a + u_b) with Eq. 16, 19, 21, 30 by hand."""
    ctrl = FTSMC(1, DT)
    meas = Measurement(0.0, np.array([0.3]), np.array([-0.2]), np.zeros(1))
    ref = ReferenceSample(np.array([0.1]), np.array([0.05]), np.array([0.4]))
    tau = ctrl.update(meas, ref, Pendulum1())
    xi1, xi2 = 0.2, -0.25
    drift = -2.0 * math.sin(0.3) - 0.4
    s = xi2 + 1.5 * xi1**1.2 + 0.3 * math.tanh(xi1 / 0.001)
    u_a = drift + 0.0 + 1.5 * 1.2 * xi1**0.2 * xi2 + 300.0 * (1 - math.tanh(200.0) ** 2) * xi2
    psi = (1 + 0.4 - 1 / (1 + 5 * abs(s) ** 0.5)) * 1.5
    phi = (1.25 + 0.25 * s * s) / (1 + 0.1 * s * s)
    alpha6 = 0.6 + 0.0 + 2.0  # D̂a[0] = 0 (no velocity difference yet), η = 2
    u_b = psi * (abs(s) + 1) ** phi * math.copysign(1, s) + s + alpha6 * math.tanh(s / 0.001)
    assert tau[0] == pytest.approx(-2.0 * (u_a + u_b), rel=1e-13)
    assert ctrl.signals.s[0] == pytest.approx(s, rel=1e-14)
    assert ctrl.signals.d_hat[0] == 0.0 and ctrl.signals.obs_error[0] == 0.0


def test_torque_uses_inverse_gain_matrix() -> None:
    """With two coupled joints u = −M0 (u_a + u_b), M0 = h(x)⁻¹ (not elementwise)."""
    m0 = np.array([[2.0, 0.4], [0.4, 1.0]])

    class Coupled:
        nv = 2

        def terms(self, q, v):
            return NominalTerms(np.array([0.1, -0.2]), np.linalg.inv(m0), m0)

    ctrl = FTSMC(2, DT)
    q, v = np.array([0.3, -0.1]), np.array([0.2, 0.5])
    ref = ReferenceSample(np.zeros(2), np.zeros(2), np.zeros(2))
    tau = ctrl.update(Measurement(0.0, q, v, np.zeros(2)), ref, Coupled())
    g2 = gains(SLIDING, 2)
    s = per_joint(sliding_variable, g2.rec, q, v)
    u_a = np.array([0.1, -0.2]) + per_joint(sliding_rate_terms, g2.rec, q, v)
    u_b = reach(s, switching(0.0, np.zeros(2), g2), g2)
    np.testing.assert_allclose(tau, -m0 @ (u_a + u_b), rtol=1e-14)


def test_switching_gain_drops_at_t_obs() -> None:
    """Eq. 19: α6 = α6* + |D̂a| + η up to T_Obs (counted from the first update), α6* after."""
    ctrl = FTSMC(1, DT, t_obs=0.5)
    state = (np.array([0.1]), np.array([0.0]))
    for t in (10.0, 10.5):  # the clock starts at the first update, t = 10 s
        ctrl.update(Measurement(t, *state, np.zeros(1)), ZERO_REF, DoubleIntegrator())
        expected = 0.6 + abs(ctrl.signals.d_hat[0]) + 2.0
        assert ctrl.alpha6[0] == pytest.approx(expected, rel=1e-15)
    ctrl.update(Measurement(10.501, *state, np.zeros(1)), ZERO_REF, DoubleIntegrator())
    assert ctrl.alpha6[0] == 0.6
    ctrl.reset()
    ctrl.update(Measurement(20.0, *state, np.zeros(1)), ZERO_REF, DoubleIntegrator())
    assert ctrl.alpha6[0] == pytest.approx(2.6)
    assert FTSMC(1, DT).t_obs == pytest.approx(T_OBS)  # Eq. 13 by default, ≈ 4.92 s


def test_reaching_law_forms() -> None:
    """Eq. 22 uses α4 and sign; Eq. 30 jumps by 2c1c4 at s = 0; smooth_sign removes the jump."""
    a6 = np.array([0.6])
    s = np.array([0.7])
    chi_phi = 1.7 ** ((1.25 + 0.25 * 0.49) / (1 + 0.1 * 0.49))
    eq22 = SLIDING.with_overrides(reaching_law="eq22", alpha4=2.0)
    assert reach(s, a6, gains(eq22))[0] == pytest.approx(2.0 * chi_phi + 0.7 + 0.6, rel=1e-14)
    eps = np.array([1e-20])  # ψ rises like √|s| (c3 = ½): ψ(ε) − c1c4 ≈ 7.5e-10

    def jump(params: SlidingParams) -> float:
        g = gains(params)
        return float(reach(eps, a6, g)[0] - reach(-eps, a6, g)[0])

    # ψ(ε) − ψ(0), α6 tanh(ε/ν1) and α5 ε add ~1e-9 to the jump
    assert jump(SLIDING) == pytest.approx(2 * 0.4 * 1.5, abs=1e-8)
    assert abs(jump(SLIDING.with_overrides(smooth_sign=True))) < 1e-8
    assert jump(eq22) == pytest.approx(2 * (2.0 + 0.6), abs=1e-8)


def test_high_degree_limit_caps_the_power_term() -> None:
    """With high_degree_limit L, the first term of Eq. 30 is ψ(s)·min(χ^φ, L)·sign(s)."""
    limited = SLIDING.with_overrides(high_degree_limit=50.0)
    g = gains(limited)
    s = np.array([-100.0])
    psi = (1 + 0.4 - 1 / (1 + 5 * 10.0)) * 1.5
    assert reach(s, np.array([0.6]), g)[0] == pytest.approx(-psi * 50.0 - 100.0 - 0.6, rel=1e-14)
    small = np.array([0.3])  # χ^φ = 1.3^1.27 < 50: untouched
    assert reach(small, np.array([0.6]), g)[0] == pytest.approx(
        reach(small, np.array([0.6]), GAINS)[0], rel=1e-15
    )


def test_from_preset_routes_overrides() -> None:
    """from_preset sends each override to the observer, the sliding gains or the constructor."""
    ctrl = FTSMC.from_preset("example2", 2, DT, l1=0.05, eta=3.0, t_obs=1.0)
    assert ctrl.observer_params.l1 == 0.05
    assert ctrl.sliding_params.eta == 3.0 and ctrl.sliding_params.omega == 1.2
    assert ctrl.t_obs == 1.0
    assert ctrl.name == "ftsmc" and ctrl.label == "FTSMC (proposed)"
    with pytest.raises(InvalidParameter, match="unknown; valid names are: alpha1"):
        FTSMC.from_preset("example1", 1, DT, gain=1.0)
    with pytest.raises(InvalidParameter, match="Ω > 1"):
        FTSMC.from_preset("example2", 2, DT, omega=0.4)


def test_invalid_use_raises() -> None:
    """Bad t_obs, a missing measured acceleration and wrong shapes are rejected."""
    with pytest.raises(InvalidParameter, match="switching time"):
        FTSMC(1, DT, t_obs=-1.0)
    ctrl = FTSMC(1, DT, acceleration="measured")
    meas = Measurement(0.0, np.zeros(1), np.zeros(1), np.zeros(1))
    with pytest.raises(StateError, match="needs Measurement.a"):
        ctrl.update(meas, ZERO_REF, DoubleIntegrator())
    with pytest.raises(StateError, match=r"shape \(1,\)"):
        FTSMC(1, DT).update(
            Measurement(0.0, np.zeros(2), np.zeros(2), np.zeros(2)), ZERO_REF, DoubleIntegrator()
        )


# --- continuous time ------------------------------------------------------------------------


def _disturbance(t: float) -> float:
    """A known bounded disturbance: 0.8 sin 3t + 0.5·[t ≥ 1] [rad/s²] (|D| ≤ 1.3 ≤ η)."""
    return 0.8 * math.sin(3 * t) + (0.5 if t >= 1.0 else 0.0)


def test_double_integrator_fixed_time_continuous() -> None:
    """Ξ̈1 = u + D(t) under the Eq. 30 law, exact estimate D̂a = D (continuous time): s enters
    Φ (Eq. 40) before T'_r (Eq. 41) and Ξ1 its residual set before T' = T'_r + T'_s, from
    Ξ1(0) = 1e-2 … 1e3; the entry time saturates (fixed time).

    Exact estimate: D̂a = D(t) cancels the disturbance, which still enters α6 (Eq. 19) through
    |D̂a| until T_Obs. Then ds/dt = −u_b(s) is autonomous and reaches s = 0 in finite time
    (terminal event), after which the motion slides on s = 0 (Filippov: ψ(0) = c1c4 > 0 is
    enough since nothing pushes s off): Ξ̇1 = −ϑ1 sig(Ξ1)^Ω − ϑ2 tanh(Ξ1/ν1). Both phases are
    stiff (φ → λ2/μ2 = 2.5 far away, slope ϑ2/ν1 = 300 /s near 0): Radau.
    """
    g = GAINS

    def s_of(y: np.ndarray) -> float:
        return float(sliding_variable(y[0], y[1], g.rec[0]))

    def reaching(t: float, y: np.ndarray) -> list[float]:
        xi1, xi2 = np.array([y[0]]), np.array([y[1]])
        d = _disturbance(t)
        s = per_joint(sliding_variable, g.rec, xi1, xi2)
        alpha6 = switching(t, np.array([d]), g)
        u = -(d + per_joint(sliding_rate_terms, g.rec, xi1, xi2) + reach(s, alpha6, g))
        return [y[1], float(u[0]) + d]

    def sliding(t: float, y: np.ndarray) -> list[float]:
        x = y[0]
        return [-(1.5 * abs(x) ** 1.2 * math.copysign(1, x) + 0.3 * math.tanh(x / 0.001))]

    phi_radius = bounds.residual_s(SLIDING)  # 5.6e-4 rad/s
    xi1_radius = bounds.residual_xi1(SLIDING)  # 5.6e-4 rad
    t_reach = bounds.t_reach_practical(SLIDING)  # Eq. 41: 13.4 s
    t_total = bounds.t_total_practical(SLIDING)  # + T'_s: 21.3 s

    def s_in_phi(t, y):
        return abs(s_of(y)) - phi_radius

    def s_zero(t, y):
        return s_of(y)

    def xi1_in(t, y):
        return abs(y[0]) - xi1_radius

    s_zero.terminal = True  # type: ignore[attr-defined]
    xi1_in.direction = -1  # type: ignore[attr-defined]
    entries, reach_times = [], []
    for x0 in (1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3):
        sol = solve_ivp(reaching, (0.0, t_total), [x0, 0.0], method="Radau",
                        events=[s_in_phi, s_zero, xi1_in], rtol=1e-9, atol=1e-12)  # fmt: skip
        assert sol.t_events[0].size and sol.t_events[1].size
        assert sol.t_events[0][0] < t_reach  # s ∈ Φ before Eq. 41
        t_s, xi1_s = float(sol.t_events[1][0]), float(sol.y_events[1][0][0])
        reach_times.append(t_s)
        if abs(xi1_s) <= xi1_radius:  # inside at s = 0, and |Ξ1| only decreases afterwards
            entries.append(float(sol.t_events[2][-1]))
            continue
        slide = solve_ivp(sliding, (t_s, t_total), [xi1_s], method="Radau", events=xi1_in,
                          rtol=1e-9, atol=1e-13)  # fmt: skip
        assert slide.t_events[0].size, f"Ξ1 did not enter its residual set from {x0}"
        entries.append(float(slide.t_events[0][0]))
    assert max(entries) < t_total
    # fixed time: the reaching time saturates, and after s = 0 the time from |Ξ1| = ∞ down to
    # 1 is at most 1/(ϑ1(Ω − 1)) = 3.33 s (ẋ = −ϑ1 x^Ω alone), finite because Ω > 1
    assert max(reach_times) < 0.36  # measured 0.3553 s for Ξ1(0) = 1e2 and 1e3
    below_one = solve_ivp(sliding, (0, 10), [1.0], method="Radau", events=xi1_in, rtol=1e-9,
                          atol=1e-13)  # fmt: skip
    sup = 0.36 + 1 / (1.5 * 0.2) + float(below_one.t_events[0][0])
    assert max(entries) < sup
    increments = np.diff(entries)
    assert np.all(np.diff(increments[2:]) < 0)  # decades 1→10→100→1000 add less and less


# --- sampled data (1 ms) --------------------------------------------------------------------


def _run_sampled(s0: float, duration: float, sliding: SlidingParams = SLIDING) -> tuple:
    """FTSMC + FVECDO on the double integrator q̈ = τ, exact ZOH, from Ξ1 = 0, Ξ2 = s(0) = s0."""
    ctrl = FTSMC(1, DT, sliding=sliding)
    model = DoubleIntegrator()
    q, v, tau = np.zeros(1), np.array([s0]), np.zeros(1)
    s_log = []
    for k in range(int(round(duration / DT))):
        u = ctrl.update(Measurement(k * DT, q, v, tau), ZERO_REF, model)
        if not (np.all(np.isfinite(u)) and abs(v[0]) < 1e6):
            return False, np.array(s_log)
        q, v, tau = q + v * DT + 0.5 * u * DT**2, v + u * DT, u
        s_log.append(ctrl.signals.s[0])
    return bool(abs(s_log[-1]) < 1e-2), np.array(s_log)


def _overshoot_limit(rate) -> float:
    """The |x| > 0 where one explicit period lands on −x: dt·R(x) = 2x (brentq, 1e-12)."""
    from scipy.optimize import brentq

    return brentq(lambda x: DT * rate(x) - 2.0 * x, 1.0, 1e4, xtol=1e-12)


def test_sampled_loop_convergence_limit() -> None:
    """At 1 ms the sampled law converges only below the overshoot limit dt·R(s) = 2|s|.

    The explicit reaching map s ↦ s − dt·R(s) (R = reaching_term, α6 = α6* + η as before
    T_Obs) lands beyond −s once dt·R(s) > 2|s| (R ≈ 2.1·|s|^2.5 far away) and diverges: the
    bisection of that map on s(0) finds the root of dt·R(s) = 2s, to its width. The closed
    loop (double integrator, observer, Ξ1 terms) diverges at or below that limit (measured
    89.11 against the map's 96.43 rad/s with the printed Example 1 gains): "independent of the
    initial conditions" holds in continuous time only (PAPER-NOTES item 9). Saturating χ^φ at
    L = 100 (high_degree_limit) restores convergence from 10× beyond the limit.
    """
    ctrl = FTSMC(1, DT, sliding=SLIDING)
    rec, law = ctrl.law_gains[0], ctrl.law_options[0]
    alpha6 = float(rec["alpha6_star"] + rec["eta"])
    limit = _overshoot_limit(lambda x: reaching_term(x, alpha6, rec, law))

    def map_converges(s0: float) -> bool:
        s = s0
        for _ in range(2000):
            s = s - DT * reaching_term(s, alpha6, rec, law)
            if not abs(s) < 1e6:
                return False
        return abs(s) < 1e-2

    lo, hi = 10.0, 200.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if map_converges(mid) else (lo, mid)
    assert lo <= limit <= hi + 1e-9 and hi - lo < 1e-9  # the map's limit is the root
    lo, hi = 10.0, 200.0
    while hi - lo > 0.02:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _run_sampled(mid, 1.0)[0] else (lo, mid)
    assert lo <= limit  # the closed loop cannot converge where the reaching map overshoots
    for s0 in (-lo + 0.1, 0.5 * lo, 1.0):
        assert _run_sampled(s0, 1.0)[0]
    assert not _run_sampled(-(hi + 0.1), 1.0)[0]
    limited = SLIDING.with_overrides(high_degree_limit=100.0)
    assert _run_sampled(10 * hi, 4.0, limited)[0]


def test_sampled_chattering_of_printed_and_smooth_law() -> None:
    """At 1 ms the printed law settles into a period-two oscillation of s; smooth_sign removes
    it only after T_Obs, when dt·(c1c4 + α6)/ν1 = 1.2 < 2 (before: (0.6 + 2.6)·1 = 3.2 > 2)."""
    _, printed = _run_sampled(5.0, 6.0)
    _, smooth = _run_sampled(5.0, 6.0, SLIDING.with_overrides(smooth_sign=True))
    before, after = slice(3000, 4500), slice(5500, 6000)  # T_Obs ≈ 4.92 s
    assert np.abs(printed[before]).max() > 1e-3
    assert np.abs(printed[after]).max() > 5e-4  # ≈ 6.6e-4: the sign jump 2c1c4·dt/2
    assert np.abs(smooth[before]).max() > 1e-3
    assert np.abs(smooth[after]).max() < 1e-12


class _Arm:
    """A 2-DoF analytic plant: constant coupled inertia, gravity-like terms, friction.

    Nominal: M0 q̈ + G0(q) = τ. True: 1.2·M0, 1.1·G0, viscous friction 0.5 N·m·s/rad and
    τ_d(t) = [sin 2t + 0.5, 0.8 cos 3t] N·m.
    """

    nv = 2
    m0 = np.array([[2.0, 0.4], [0.4, 1.0]])
    m0_inv = np.linalg.inv(m0)
    m_true_inv = np.linalg.inv(1.2 * m0)

    @staticmethod
    def gravity(q: np.ndarray) -> np.ndarray:
        return np.array([6 * np.sin(q[0]) + 2 * np.sin(q[0] + q[1]), 2 * np.sin(q[0] + q[1])])

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        return NominalTerms(self.m0_inv @ -self.gravity(q), self.m0_inv, self.m0)

    def forward_dynamics(self, t: float, q, v, tau) -> np.ndarray:
        tau_d = np.array([np.sin(2 * t) + 0.5, 0.8 * np.cos(3 * t)])
        return self.m_true_inv @ (tau + tau_d - 1.1 * self.gravity(q) - 0.5 * v)


def _reference(t: float) -> ReferenceSample:
    """Eq. 51's trajectory of Example 2 [rad]."""
    a, b = 0.7 * t, 0.5 * t - 0.2
    return ReferenceSample(
        np.array([0.2 * np.cos(a) + 0.2 * np.cos(b), 0.2 * np.cos(b) - 0.2 * np.cos(a)]),
        np.array([-0.14 * np.sin(a) - 0.1 * np.sin(b), -0.1 * np.sin(b) + 0.14 * np.sin(a)]),
        np.array([-0.098 * np.cos(a) - 0.05 * np.cos(b), -0.05 * np.cos(b) + 0.098 * np.cos(a)]),
    )


@pytest.mark.parametrize("acceleration", ["finite_difference", "measured"])
def test_sampled_tracking_on_nonlinear_plant(acceleration: str) -> None:
    """FTSMC + FVECDO at 1 ms on a perturbed 2-DoF plant: |Ξ1| < 1e-3 well before T' (21.3 s)
    and it stays there through the α6 switch at T_Obs (6 s simulated, RK4, 2 substeps)."""
    plant = _Arm()
    ctrl = FTSMC(2, DT, acceleration=acceleration)
    q, v, tau = np.array([0.6, -0.3]), np.zeros(2), np.zeros(2)
    accel = plant.forward_dynamics(0.0, q, v, tau)
    n, sub = 6000, 2
    h = DT / sub
    err = np.zeros(n)
    for k in range(n):
        t = k * DT
        ref = _reference(t)
        u = ctrl.update(Measurement(t, q, v, tau, accel), ref, plant)
        err[k] = np.abs(q - ref.q).max()
        for j in range(sub):  # RK4 with the torque held (ZOH)
            tj = t + j * h

            def f(tt, qq, vv, u=u):
                return vv, plant.forward_dynamics(tt, qq, vv, u)

            k1 = f(tj, q, v)
            k2 = f(tj + h / 2, q + h / 2 * k1[0], v + h / 2 * k1[1])
            k3 = f(tj + h / 2, q + h / 2 * k2[0], v + h / 2 * k2[1])
            k4 = f(tj + h, q + h * k3[0], v + h * k3[1])
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        tau, accel = u, plant.forward_dynamics(t + DT, q, v, u)
    above = np.nonzero(err >= 1e-3)[0]
    entry = (above[-1] + 1) * DT
    assert entry < bounds.t_total_practical(SLIDING)
    assert entry < 1.0  # measured ≈ 0.73 s
    assert err[-1000:].max() < 1e-6  # measured ≈ 1e-8 in steady state


def test_observer_attribute_is_the_live_observer_of_the_law() -> None:
    """``ctrl.observer`` reads the FVECDO state the compiled law updates (Θ̃1, D̂a)."""
    ctrl = FTSMC(1, DT, theta1_hat0=0.3)
    for k in range(5):
        meas = Measurement(k * DT, np.array([0.1]), np.array([0.2 - 0.01 * k]), np.zeros(1))
        ctrl.update(meas, ZERO_REF, DoubleIntegrator())
        np.testing.assert_array_equal(ctrl.observer.theta1_tilde, ctrl.signals.obs_error)
        np.testing.assert_array_equal(ctrl.observer.d_hat, ctrl.signals.d_hat)
    assert ctrl.observer.theta1_tilde[0] != 0.0
    ctrl.reset()
    assert ctrl.observer.theta1_hat[0] == pytest.approx(0.3)
