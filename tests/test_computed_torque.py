"""Tests of the computed-torque PD reference controller on the Eq. 49 two-link arm."""

from __future__ import annotations

import numpy as np
import pytest
from _arm_model import DT, NOMINAL, PERTURBED, Q0, reference, simulate

from ftsmc_pin.controllers.computed_torque import ComputedTorqueParams, ComputedTorquePD
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.interfaces import Measurement

# ---------------------------------------------------------------------------------------------
# Instantaneous properties
# ---------------------------------------------------------------------------------------------


def test_exact_model_gives_linear_error_dynamics() -> None:
    """On the exact model, ë = −Kp e − Kd ė at any state (computed-torque identity)."""
    rng = np.random.default_rng(1)
    ctrl = ComputedTorquePD(2, DT, ComputedTorqueParams(omega_n=(8.0, 12.0), zeta=(1.0, 0.7)))
    for _ in range(20):
        t = float(rng.uniform(0.0, 20.0))
        q, v = rng.uniform(-1.5, 1.5, 2), rng.uniform(-2.0, 2.0, 2)
        ref = reference(t)
        tau = ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), ref, NOMINAL)
        e_ddot = NOMINAL.forward_dynamics(q, v, tau) - ref.a
        expected = -ctrl.kp * (q - ref.q) - ctrl.kd * (v - ref.v)
        # 1e-10: rounding of M⁻¹ and the solve on O(100) accelerations.
        np.testing.assert_allclose(e_ddot, expected, rtol=1e-10, atol=1e-10)


def test_gains_follow_natural_frequency_and_damping() -> None:
    """Kp = ωn², Kd = 2ζωn, per joint or broadcast; no sliding variable is exposed."""
    ctrl = ComputedTorquePD(2, DT)
    np.testing.assert_array_equal(ctrl.kp, [100.0, 100.0])
    np.testing.assert_array_equal(ctrl.kd, [20.0, 20.0])
    ctrl = ComputedTorquePD(2, DT, ComputedTorqueParams(omega_n=[5.0, 20.0], zeta=0.5))
    np.testing.assert_array_equal(ctrl.kp, [25.0, 400.0])
    np.testing.assert_array_equal(ctrl.kd, [5.0, 20.0])
    assert (ctrl.name, ctrl.label) == ("computed_torque", "Computed torque (PD)")
    ctrl.update(Measurement(0.0, np.zeros(2), np.zeros(2), np.zeros(2)), reference(0), NOMINAL)
    assert np.all(np.isnan(ctrl.signals.s))


# ---------------------------------------------------------------------------------------------
# Closed loop on the arm (Eq. 49–51)
# ---------------------------------------------------------------------------------------------


def _critically_damped(t: np.ndarray, e0: np.ndarray, e_dot0: np.ndarray, w: float) -> np.ndarray:
    """Solution of ë + 2wė + w²e = 0: e(t) = (e0 + (ė0 + w e0) t) e^(−wt)."""
    t = t[:, None]
    return (e0 + (e_dot0 + w * e0) * t) * np.exp(-w * t)


def test_exact_model_tracks_the_critically_damped_solution() -> None:
    """Sampled loop on the exact arm matches the analytic e(t) to first order in dt."""
    w = 10.0
    ref0 = reference(0.0)
    e0, e_dot0 = np.array(Q0) - ref0.q, -ref0.v
    deviation = {}
    for dt in (DT, DT / 2):
        run = simulate(ComputedTorquePD(2, dt), NOMINAL, 3.0, dt=dt, disturbance=False)
        deviation[dt] = np.abs(run.e - _critically_damped(run.t, e0, e_dot0, w)).max()
    # Holding the torque over a period acts like a dt/2 delay of the commanded acceleration:
    # a forcing of size (dt/2)·sup|e'''| through the loop's impulse response (integral 1/w²).
    # e''' of the analytic solution peaks at t = 0: −w³e0 + 3w²(ė0 + w e0).
    e_third0 = np.abs(-(w**3) * e0 + 3 * w**2 * (e_dot0 + w * e0)).max()
    assert deviation[DT] <= DT / 2 * e_third0 / w**2  # measured 1.1e-3 vs 6.0e-3
    # First order in dt: halving the period halves the deviation (measured ratio 2.00).
    assert deviation[DT] / deviation[DT / 2] == pytest.approx(2.0, rel=0.05)


def test_perturbed_arm_error_stays_below_the_linear_bound() -> None:
    """With m2 +20 %, friction and Eq. 50, |e_i| <= sup|D_a,i| / ωn² once the transient is over."""
    w = 10.0
    run = simulate(ComputedTorquePD(2, DT), PERTURBED, 20.0)
    # ë + 2wė + w²e = D_a per joint; the impulse response t·e^(−wt) is >= 0 with integral 1/w².
    # For t >= 10 s, D_a before 5 s and the initial transient weigh ≤ 50·e^(−50): negligible.
    bound = np.abs(run.d_a[run.t >= 5.0]).max(axis=0) / w**2
    tail = np.abs(run.e[run.t >= 10.0]).max(axis=0)
    # (1 + w·dt): the held torque delays the feedback by up to one period (measured 0.90–0.97).
    assert np.all(tail <= bound * (1 + w * DT))
    assert np.all(tail > 0.1 * bound)  # the disturbance is really felt (no vacuous pass)


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omega_n": 0.0}, r"invalid omega_n = 0.0: must be > 0 \(every entry\)"),
        ({"omega_n": (10.0, -1.0)}, r"invalid omega_n"),
        ({"zeta": float("inf")}, r"invalid zeta .* finite"),
        ({"zeta": ()}, r"non-empty list"),
        ({"omega_n": "10"}, r"number or a non-empty list"),
        ({"omega_n": (10.0, None)}, r"list of numbers"),
    ],
)
def test_invalid_parameters_raise(kwargs: dict, match: str) -> None:
    """Non-positive, non-finite or non-numeric gains raise InvalidParameter."""
    with pytest.raises(InvalidParameter, match=match):
        ComputedTorqueParams(**kwargs)


def test_per_joint_gains_must_match_nv() -> None:
    """A per-joint tuple of the wrong length is rejected when the controller is built."""
    with pytest.raises(InvalidParameter, match=r"exactly nv = 2 entries, not 3"):
        ComputedTorquePD(2, DT, ComputedTorqueParams(omega_n=(1.0, 2.0, 3.0)))


def test_from_dict_builds_and_rejects_unknown_keys() -> None:
    """from_dict turns lists into tuples and lists the valid keys for an unknown one."""
    params = ComputedTorqueParams.from_dict({"omega_n": [5, 6], "zeta": 1})
    assert params == ComputedTorqueParams(omega_n=(5.0, 6.0), zeta=1.0)
    with pytest.raises(ScenarioError, match=r"'kp'.*valid keys are: omega_n, zeta"):
        ComputedTorqueParams.from_dict({"kp": 100.0})
