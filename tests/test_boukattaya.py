"""Tests of Boukattaya et al.'s controller (Eq. 55–57) on the Eq. 49 two-link arm."""

from __future__ import annotations

import numpy as np
import pytest
from _arm_model import DT, NOMINAL, PERTURBED, Q0, reference, simulate, tau_d
from scipy.optimize import brentq

from ftsmc_pin.controllers.boukattaya import Boukattaya, BoukattayaParams
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.interfaces import Measurement

# ---------------------------------------------------------------------------------------------
# Instantaneous properties
# ---------------------------------------------------------------------------------------------


def _random_state(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    t = float(rng.uniform(0.0, 20.0))
    return t, rng.uniform(-1.5, 1.5, 2), rng.uniform(-2.0, 2.0, 2)


@pytest.mark.parametrize("eps", [0.0, 1e-3, 0.1])
def test_closed_loop_gives_the_reaching_law(eps: float) -> None:
    """Eq. 56 on Eq. 48 gives ṡ = b'2β'|q'2|^(β'−1)(−k's − K·tanh(s/ε) + D_a) (sign if ε = 0)."""
    rng = np.random.default_rng(0)
    p = BoukattayaParams(boundary_layer=eps, b0_init=0.3, b1_init=0.2, b2_init=0.1)
    for _ in range(20):
        ctrl = Boukattaya(2, DT, p)
        t, q, v = _random_state(rng)
        ref = reference(t)
        tau = ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), ref, NOMINAL)
        accel = PERTURBED.forward_dynamics(q, v, tau + tau_d(t))
        terms = NOMINAL.terms(q, v)
        d_a = accel - terms.g - terms.h @ tau
        e, e_dot, e_ddot = q - ref.q, v - ref.v, accel - ref.a
        s = (
            e
            + p.b1 * np.abs(e) ** p.alpha * np.sign(e)
            + p.b2 * np.abs(e_dot) ** p.beta * np.sign(e_dot)
        )
        # ṡ by the chain rule on Eq. 55.
        s_dot = e_dot * (1 + p.b1 * p.alpha * np.abs(e) ** (p.alpha - 1)) + (
            p.b2 * p.beta * np.abs(e_dot) ** (p.beta - 1) * e_ddot
        )
        gain = 0.3 + 0.2 * np.linalg.norm(q) + 0.1 * (v @ v) + p.xi
        switch = np.tanh(s / eps) if eps > 0 else np.sign(s)
        expected = p.b2 * p.beta * np.abs(e_dot) ** (p.beta - 1) * (-p.k * s - gain * switch + d_a)
        np.testing.assert_allclose(ctrl.signals.s, s, rtol=1e-12, atol=1e-15)
        # 1e-9: rounding of M⁻¹ and the solve on O(10) torques; a sign error would be O(1).
        np.testing.assert_allclose(s_dot, expected, rtol=1e-9, atol=1e-9)


def test_adaptive_gains_never_decrease_and_reset_restores_them() -> None:
    """b̂0, b̂1, b̂2 are non-decreasing along a run, grow off the surface, reset() restores them."""
    p = BoukattayaParams(b0_init=0.5, b1_init=0.25, b2_init=0.125)
    ctrl = Boukattaya(2, DT, p)
    initial = ctrl.adaptive_gains
    np.testing.assert_array_equal(initial, np.repeat([[0.5], [0.25], [0.125]], 2, axis=1))
    history = [initial]
    for k in range(500):
        t = k * DT
        q = np.array(Q0) + 0.1 * np.sin(3 * t)
        v = np.array([0.3, -0.2]) * np.cos(3 * t)
        ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), reference(t), NOMINAL)
        history.append(ctrl.adaptive_gains)
    steps = np.diff(np.array(history), axis=0)
    assert np.all(steps >= 0.0)
    assert np.all(history[-1] > initial)  # the errors are far from zero here
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.adaptive_gains, initial)
    assert np.all(np.isnan(ctrl.signals.s))


def test_adaptive_gain_step_is_forward_euler_of_eq_57() -> None:
    """One update advances b̂ by dt·λ·|s|·|q'2|^(β'−1)·(1, ‖q‖, ‖q̇‖²)."""
    p = BoukattayaParams(lambda0=2.0, lambda1=3.0, lambda2=4.0)
    ctrl = Boukattaya(2, DT, p)
    t, q, v = 0.7, np.array([0.4, -0.3]), np.array([0.5, 1.2])
    ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), reference(t), NOMINAL)
    e_dot = v - reference(t).v
    rate = DT * np.abs(ctrl.signals.s) * np.abs(e_dot) ** (p.beta - 1)
    expected = np.array([2.0 * rate, 3.0 * rate * np.linalg.norm(q), 4.0 * rate * (v @ v)])
    np.testing.assert_allclose(ctrl.adaptive_gains, expected, rtol=1e-13)


# ---------------------------------------------------------------------------------------------
# Closed loop on the arm (Eq. 49–51)
# ---------------------------------------------------------------------------------------------


def _ultimate_bound(p: BoukattayaParams, d_sup: float) -> float:
    """s* solving k's + ξ·tanh(s/ε) = sup|D_a|: V̇ < 0 for |s| > s* since K >= ξ (b̂ >= 0).

    Inside |s| <= s*, Eq. 55 gives sign(q'2) = −sign(q'1) whenever |q'1| > s*, so |q'1|
    ultimately satisfies |q'1| + b'1|q'1|^α' <= s*, hence |q'1| <= s* as well.
    """
    return brentq(lambda s: p.k * s + p.xi * np.tanh(s / p.boundary_layer) - d_sup, 0.0, 1e3)


@pytest.mark.parametrize("eps", [1e-3, 1e-2])
def test_converges_within_the_boundary_layer_bound_on_the_perturbed_arm(eps: float) -> None:
    """With m2 +20 %, friction and Eq. 50, |s| and |e| end below s*(ε, sup|D_a|), per joint."""
    p = BoukattayaParams(boundary_layer=eps)
    run = simulate(Boukattaya(2, DT, p), PERTURBED, 20.0)
    tail = run.t >= 10.0
    # sup of D_a over t >= 5 s: the lumped disturbance the loop faces once the transient
    # (where ΔM·q̈ is large) is over; the bound then holds from t = 10 s on.
    d_sup = np.abs(run.d_a[run.t >= 5.0]).max(axis=0)
    bound = np.array([_ultimate_bound(p, d) for d in d_sup])
    # No margin: the bound already drops k's and b̂ >= 0 (both shrink it); measured 0.85–0.91.
    assert np.all(np.abs(run.s[tail]).max(axis=0) <= bound)
    assert np.all(np.abs(run.e[tail]).max(axis=0) <= bound)
    if eps == 1e-3:  # s* ≈ 8e-4 < 1e-3: the error must settle to 1e-3 and stay there
        assert run.settling_time(1e-3) < 10.0


def test_converges_to_zero_on_the_exact_nominal_arm() -> None:
    """With D_a = 0 the continuous-time error reaches 0; the sampled loop ends below 1e-6 rad."""
    run = simulate(Boukattaya(2, DT, BoukattayaParams()), NOMINAL, 10.0, disturbance=False)
    # 1e-6 rad: 1000× below the 1e-3 settling threshold and 1000× below s* of the perturbed
    # run, while the sampled residual measured is ~3e-8 rad.
    assert np.abs(run.e[run.t >= 8.0]).max() < 1e-6
    assert np.abs(run.d_a).max() < 1e-12  # the test model really is exact


# ---------------------------------------------------------------------------------------------
# Parameters and interface
# ---------------------------------------------------------------------------------------------


def test_defaults_are_example_2_values_and_identity() -> None:
    """Default gains are those printed after Eq. 57; name and label are fixed."""
    p = BoukattayaParams()
    assert (p.alpha, p.beta, p.xi, p.b1, p.b2, p.k) == (2.0, 5.0 / 3.0, 2.0, 1.0, 1.0, 2.0)
    assert (p.lambda0, p.lambda1, p.lambda2) == (1.0, 1.0, 1.0)
    assert (p.b0_init, p.b1_init, p.b2_init) == (0.0, 0.0, 0.0)
    ctrl = Boukattaya(2, DT, p)
    assert (ctrl.name, ctrl.label) == ("boukattaya", "Boukattaya et al.")
    np.testing.assert_array_equal(ctrl.adaptive_gains, np.zeros((3, 2)))


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"beta": 2.0}, r"1 < β' < 2"),
        ({"beta": 1.0}, r"1 < β' < 2"),
        ({"alpha": 1.5}, r"α' > β'"),
        ({"k": 0.0}, r"invalid k = 0.0: must be > 0"),
        ({"xi": -1.0}, r"invalid xi"),
        ({"b2": 0.0}, r"invalid b2"),
        ({"lambda1": -0.1}, r"invalid lambda1 .* >= 0"),
        ({"b0_init": -1.0}, r"invalid b0_init"),
        ({"boundary_layer": -1e-3}, r"invalid boundary_layer .* >= 0"),
        ({"k": float("nan")}, r"must be finite"),
        ({"k": "2"}, r"must be a real number"),
        ({"xi": True}, r"must be a real number"),
    ],
)
def test_invalid_parameters_raise(changes: dict, match: str) -> None:
    """Each violated constraint raises InvalidParameter naming it."""
    with pytest.raises(InvalidParameter, match=match):
        BoukattayaParams(**changes)


def test_from_dict_builds_and_rejects_unknown_keys() -> None:
    """from_dict accepts parameter names and lists the valid ones for an unknown key."""
    assert BoukattayaParams.from_dict({"k": 3, "boundary_layer": 0}) == BoukattayaParams(
        k=3.0, boundary_layer=0.0
    )
    with pytest.raises(ScenarioError, match=r"'gamma'.*valid keys are: alpha, beta"):
        BoukattayaParams.from_dict({"gamma": 1.0})
    with pytest.raises(ValueError, match="α' > β'"):  # InvalidParameter is a ValueError
        BoukattayaParams.from_dict({"alpha": 1.2})
