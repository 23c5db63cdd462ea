"""FVECDO (Eq. 8–10): fixed-time convergence of Θ̃1, the identity D̂a = D_a − ℓ1Θ̃1, sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ftsmc_pin import bounds
from ftsmc_pin.errors import InvalidParameter, StateError
from ftsmc_pin.observer import FVECDO, error_rate, observer_settling_time
from ftsmc_pin.params import ObserverParams

PARAMS = ObserverParams()  # printed gains
GAINS = PARAMS.broadcast(1)
L1, L2, L3 = 0.03, 12.0, 21.0
T_OBS = bounds.t_obs(PARAMS)  # ≈ 4.92 s
BAND = 1e-4  # [rad/s] target band of |Θ̃1|
T_STEP = 0.01  # [s] time of the step in the test disturbances
H_GAIN = 2.0  # [1/(kg·m²)] constant input gain of the test system


def d_star(t: float) -> float:
    """A smooth disturbance plus a step: d*(t) = 2 sin(5t) + 1.5·[t ≥ T_STEP] [rad/s²]."""
    return 2.0 * math.sin(5.0 * t) + (1.5 if t >= T_STEP else 0.0)


def test_error_enters_band_in_fixed_time_continuous() -> None:
    """Eq. 9–10 integrated as printed ([Θ1, Θ̂1] with d*(t)): |Θ̃1| ≤ 1e-4 before T_Obs from
    |Θ̃1(0)| = 1e-2 … 1e3, at the time ∫dx/F(x) predicts, and the entry time saturates.

    The far field is stiff (φ → λ1/μ1 = 4, F(1e3) ≈ 1e12 /s), so Radau with a terminal event
    integrates the continuous dynamics; the step of d* is handled by restarting at T_STEP.
    """

    def rhs(t: float, y: np.ndarray) -> list[float]:
        theta1, theta1_hat = y
        theta_tilde = theta1 - theta1_hat
        theta1_dot = -L1 * theta1 + d_star(t)  # Eq. 9
        theta1_hat_dot = (  # Eq. 10 with ℓ2⁻¹Θ̇2 = Θ̇1 and Θ2 = ℓ2Θ1
            -L2 * L3 * theta1_hat
            + theta1_dot
            + float(GAINS.alpha1[0] * (abs(theta_tilde) + 1) ** _phi(theta_tilde))
            * np.sign(theta_tilde)
            + L3 * L2 * theta1
            + theta_tilde
            + np.sign(theta_tilde) * abs(theta_tilde) ** 0.6
        )
        return [theta1_dot, theta1_hat_dot]

    def entered(t: float, y: np.ndarray) -> float:
        return abs(y[0] - y[1]) - BAND

    entered.terminal = True  # type: ignore[attr-defined]
    initial_errors = [1e-2, -1e-1, 1.0, 1e1, -1e2, 1e3]
    entries = []
    for e0 in initial_errors:
        y0 = [0.5, 0.5 - e0]
        entry = None
        for t0, t1 in [(0.0, T_STEP), (T_STEP, T_OBS)]:
            sol = solve_ivp(rhs, (t0, t1), y0, method="Radau", events=entered, rtol=1e-10,
                            atol=1e-12)  # fmt: skip
            if sol.t_events[0].size:
                entry = float(sol.t_events[0][0])
                break
            y0 = sol.y[:, -1]
        assert entry is not None, f"|Θ̃1| never entered the band from {e0}"
        assert entry < T_OBS
        # the error dynamics are autonomous: the entry time is ∫_band^|e0| dx/F(x); the solver
        # runs at rtol 1e-10, so 1e-6 relative is comfortable
        assert entry == pytest.approx(observer_settling_time(PARAMS, abs(e0), BAND), rel=1e-6)
        entries.append(entry)
    # fixed time: the entry time stays below the supremum over all initial errors ...
    sup = observer_settling_time(PARAMS, math.inf, BAND)
    assert max(entries) <= sup
    # ... and stops growing: a linear observer (rate ℓ2ℓ3 + α2) would add ln(10)/253 ≈ 9 ms
    # per decade; here the decade 1e2 → 1e3 adds less than 1 µs
    linear_decade = math.log(10) / (L2 * L3 + 1.0)
    assert entries[4] - entries[3] < linear_decade / 10
    assert entries[5] - entries[4] < 1e-6


def _phi(x: float) -> float:
    return (1.3 + 0.4 * x * x) / (1 + 0.1 * x * x)


def _drift(t: float) -> float:
    """G(t) = cos t [rad/s²] (a function of time only, so Ξ2 has a closed form)."""
    return math.cos(t)


def _disturbance(t: float) -> float:
    """D_a(t) = 0.5 sin 3t + 0.3·[t ≥ T_STEP] [rad/s²]."""
    return 0.5 * math.sin(3 * t) + (0.3 if t >= T_STEP else 0.0)


def _torque(t: float) -> float:
    """Open-loop torque τ(t_k) = 0.5 sin 2t_k, held over each period [N·m]."""
    return 0.5 * math.sin(2 * t)


def _run_observer(
    observer: FVECDO, n: int, xi2_0: float = 0.2, scale: float = 1.0, measured: bool = False
) -> dict[str, np.ndarray]:
    """Feed the observer the exact samples of Ξ̇2 = G + h τ + scale·D_a (ZOH torque)."""
    dt = observer.dt
    t = np.arange(n) * dt
    tau = np.array([_torque(tk) for tk in t])
    tau_int = np.concatenate([[0.0], np.cumsum(tau[:-1]) * dt])  # ∫ τ over [0, t_k]
    step = scale * 0.3 * np.maximum(t - T_STEP, 0.0)
    xi2 = xi2_0 + np.sin(t) + H_GAIN * tau_int + scale * 0.5 / 3 * (1 - np.cos(3 * t)) + step
    out = {k: np.zeros(n) for k in ("d_hat", "theta_tilde", "theta1")}
    h = np.array([[H_GAIN]])
    for k in range(n):
        tau_prev = np.array([tau[k - 1] if k else 0.0])
        xi2_dot = None
        if measured:  # acceleration at t_k produced by τ_{k−1}
            xi2_dot = [_drift(t[k]) + H_GAIN * tau_prev[0] + scale * _disturbance(t[k])]
        res = observer.update([xi2[k]], [_drift(t[k])], h, tau_prev, xi2_dot)
        out["d_hat"][k] = res.d_hat[0]
        out["theta_tilde"][k] = res.theta1_tilde[0]
        out["theta1"][k] = res.theta1[0]
    out["t"], out["xi2"], out["tau"] = t, xi2, tau
    return out


def test_default_initialization_gives_model_inversion() -> None:
    """With Ξ̂2(0) = Ξ2(0), Θ̃1 ≡ 0 and D̂a[k] = ΔΞ2/dt − G(t_{k−1}) − hτ_{k−1} (D̂a[0] = 0)."""
    dt = 1e-3
    run = _run_observer(FVECDO(1, dt, PARAMS), 3000)
    np.testing.assert_array_equal(run["theta_tilde"], 0.0)
    assert run["d_hat"][0] == 0.0  # no velocity difference at the first update
    drift_prev = np.array([_drift(tk) for tk in run["t"][:-1]])
    fd = np.diff(run["xi2"]) / dt - drift_prev - H_GAIN * run["tau"][:-1]
    # rounding of a difference of O(1) values divided by dt = 1e-3: ~1e-12
    np.testing.assert_allclose(run["d_hat"][1:], fd, rtol=0, atol=1e-10)


def test_finite_difference_estimate_refers_to_previous_instant() -> None:
    """At 1 ms, |D̂a[k] − D_a(t_{k−1})| ≤ (dt/2)·max|Ġ + Ḋa| (+ O(dt²)) outside the step."""
    dt = 1e-3
    run = _run_observer(FVECDO(1, dt, PARAMS), 3000)
    t = run["t"]
    d_prev = np.array([_disturbance(tk) for tk in t[:-1]])
    err = np.abs(run["d_hat"][1:] - d_prev)
    err[np.abs(t[:-1] - T_STEP) < 1.5 * dt] = 0.0  # the period containing the step
    # max|Ġ + Ḋa| ≤ 1 + 1.5; the O(dt²) remainder (≤ dt²/6·(1 + 4.5)) is covered by 1e-6
    assert err.max() <= dt / 2 * 2.5 + 1e-6
    # and it is not a better estimate of D_a(t_k): the lag is real
    d_now = np.array([_disturbance(tk) for tk in t[1:]])
    assert np.abs(run["d_hat"][1:] - d_now)[100:].max() > err.max()


def test_measured_acceleration_estimate_refers_to_current_instant() -> None:
    """With a measured acceleration error, D̂a[k] = D_a(t_k) exactly (Θ̃1 ≡ 0), from k = 0."""
    run = _run_observer(FVECDO(1, 1e-3, PARAMS, acceleration="measured"), 2000, measured=True)
    d_now = np.array([_disturbance(tk) for tk in run["t"]])
    # pure algebra on O(1) values: rounding only
    np.testing.assert_allclose(run["d_hat"], d_now, rtol=0, atol=1e-12)


def test_offset_is_l1_times_error() -> None:
    """With an initial error, D̂a[k] = D_FD[k] − ℓ1 Θ̃1[k−1] (Eq. 15, discrete form)."""
    dt = 1e-3
    observer = FVECDO(1, dt, PARAMS)
    observer.reset(xi2_hat0=0.2 - 3.0)  # Θ̃1(0) = 3 rad/s
    run = _run_observer(observer, 500)
    assert run["theta_tilde"][0] == pytest.approx(3.0)
    drift_prev = np.array([_drift(tk) for tk in run["t"][:-1]])
    fd = np.diff(run["xi2"]) / dt - drift_prev - H_GAIN * run["tau"][:-1]
    np.testing.assert_allclose(
        run["d_hat"][1:], fd - L1 * run["theta_tilde"][:-1], rtol=0, atol=1e-10
    )


def test_error_sequence_does_not_depend_on_disturbance() -> None:
    """Θ̃1[k] follows Θ̃1[k−1] − dt·F(Θ̃1[k−1]) whatever D_a is (d* cancels exactly)."""
    dt = 1e-3
    runs = []
    for scale in (0.0, 1.0, 5.0):
        observer = FVECDO(1, dt, PARAMS)
        observer.reset(xi2_hat0=0.2 - 5.0)
        runs.append(_run_observer(observer, 300, scale=scale)["theta_tilde"])
    x = np.array([5.0])
    expected = [x[0]]
    for _ in range(299):
        x = x - dt * error_rate(x, GAINS)
        expected.append(x[0])
    for run in runs:
        # Θ̃1 = Θ1 − Θ̂1 with |Θ1| ≲ 10: rounding of the difference accumulates to ~1e-13
        np.testing.assert_allclose(run, expected, rtol=0, atol=1e-11)


def test_sampled_error_enters_band_and_stays() -> None:
    """At dt = 20 µs (chatter α1·dt = 2e-5 < band) Θ̃1 enters |Θ̃1| ≤ 1e-4 near the continuous
    entry time, before T_Obs, from 1e-2 … 1e1, and stays there."""
    dt = 2e-5
    for e0 in (1e-2, -1e-1, 1.0, 1e1):
        observer = FVECDO(1, dt, PARAMS)
        observer.reset(xi2_hat0=0.2 - e0)
        run = _run_observer(observer, 5000)  # 0.1 s
        inside = np.abs(run["theta_tilde"]) <= BAND
        first = int(np.argmax(inside))
        assert inside[first:].all(), f"left the band after entering (e0 = {e0})"
        entry = run["t"][first]
        assert entry < T_OBS
        # explicit Euler at dt = 20 µs on time constants ≥ 4 ms: within 5 steps of ∫dx/F
        cont = observer_settling_time(PARAMS, abs(e0), BAND)
        assert abs(entry - cont) <= 5 * dt


@pytest.mark.slow
def test_sampling_limit_at_one_millisecond() -> None:
    """At dt = 1 ms the sampled error map converges only below the root of dt·F(x) = 2|x|.

    Beyond it one period's correction dt·F(x) exceeds 2|x| (F grows like |x|^4) and the
    iteration diverges; with the printed gains the root is 12.51 rad/s (PAPER-NOTES item 9).
    The default initialization Θ̃1(0) = 0 is immune.
    """
    dt = 1e-3

    def converges(x0: float) -> bool:
        x = np.array([x0])
        for _ in range(3000):
            x = x - dt * error_rate(x, GAINS)
            if not abs(x[0]) < 1e6:
                return False
        return bool(abs(x[0]) < 1e-2)

    lo, hi = 1.0, 100.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if converges(mid) else (lo, mid)
    # The limit is where one period lands on −x: dt·F(x) = 2x, with the observer's own F.
    limit = brentq(
        lambda x: dt * float(error_rate(np.array([x]), GAINS)[0]) - 2.0 * x, 1.0, 100.0, xtol=1e-12
    )
    assert lo <= limit <= hi + 1e-9  # the bisection brackets the root (width 1e-7)
    assert all(converges(x) for x in np.linspace(-12.4, 12.4, 63))


def test_vectorized_over_joints_with_per_joint_gains() -> None:
    """Three joints with different α1 evolve like three independent scalar observers."""
    params = ObserverParams(alpha1=(0.5, 1.0, 2.0))
    dt = 1e-3
    multi = FVECDO(3, dt, params)
    x0 = np.array([2.0, -1.0, 0.5])
    multi.reset(xi2_hat0=-x0)  # Ξ2 = 0 below: Θ̃1(0) = x0
    h = np.diag([1.0, 2.0, 3.0])
    singles = []
    for j in range(3):
        obs = FVECDO(1, dt, ObserverParams(alpha1=params.alpha1[j]))
        obs.reset(xi2_hat0=[-x0[j]])
        singles.append(obs)
    for k in range(200):
        tau = np.full(3, 0.1 * k)
        out = multi.update(np.zeros(3), np.ones(3), h, tau)
        for j, obs in enumerate(singles):
            one = obs.update([0.0], [1.0], [[h[j, j]]], [tau[j]])
            # same operations per joint, up to the order of the matrix product: rounding
            assert out.theta1_tilde[j] == pytest.approx(one.theta1_tilde[0], abs=1e-12)
            assert out.d_hat[j] == pytest.approx(one.d_hat[0], abs=1e-9)


def test_reset_restores_initial_state() -> None:
    """After reset() the observer replays the same outputs."""
    observer = FVECDO(1, 1e-3, PARAMS)
    observer.reset(xi2_hat0=-1.0)
    first = _run_observer(observer, 200)["d_hat"]
    observer.reset(xi2_hat0=-1.0)
    np.testing.assert_array_equal(_run_observer(observer, 200)["d_hat"], first)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "control period"),
        ({"acceleration": "imu"}, "'finite_difference'"),
        ({"nv": 0}, "at least one joint"),
        ({"params": {"l1": 0.03}}, "ObserverParams"),
    ],
)
def test_invalid_construction_raises(kwargs: dict, match: str) -> None:
    """Bad dt, acceleration source, nv or params raise InvalidParameter."""
    args = {"nv": 1, "dt": 1e-3, "params": PARAMS} | kwargs
    with pytest.raises(InvalidParameter, match=match):
        FVECDO(**args)


def test_invalid_inputs_raise() -> None:
    """Wrong shapes, non-finite values and a missing measured acceleration raise StateError."""
    observer = FVECDO(2, 1e-3, PARAMS)
    with pytest.raises(StateError, match=r"xi2 must have shape \(2,\)"):
        observer.update([0.0], [0.0, 0.0], np.eye(2), [0.0, 0.0])
    with pytest.raises(StateError, match=r"h must have shape \(2, 2\)"):
        observer.update([0.0, 0.0], [0.0, 0.0], np.eye(3), [0.0, 0.0])
    with pytest.raises(StateError, match="finite"):
        observer.update([np.nan, 0.0], [0.0, 0.0], np.eye(2), [0.0, 0.0])
    measured = FVECDO(1, 1e-3, PARAMS, acceleration="measured")
    with pytest.raises(StateError, match="needs the acceleration error"):
        measured.update([0.0], [0.0], [[1.0]], [0.0])
