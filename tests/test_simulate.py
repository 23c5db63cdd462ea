"""Tests of the sampled-data simulator (ftsmc_pin.simulate)."""

from __future__ import annotations

import numpy as np
import pytest

from ftsmc_pin.controllers.base import Controller
from ftsmc_pin.errors import InvalidParameter, StateError
from ftsmc_pin.interfaces import NominalTerms, ReferenceSample
from ftsmc_pin.result import Result
from ftsmc_pin.simulate import SimulationOptions, simulate


class UnitMass:
    """q̈ = τ (a double integrator per joint) as both nominal model and plant."""

    def __init__(self, nv: int = 2, mass: float = 1.0) -> None:
        self.nv = nv
        self.mass = mass

    def terms(self, q, v):
        eye = np.eye(self.nv)
        return NominalTerms(g=np.zeros(self.nv), h=eye / self.mass, h_inv=eye * self.mass)

    def forward_dynamics(self, q, v, tau):
        return np.asarray(tau, dtype=float) / self.mass


class Fixed:
    """A constant reference at the origin."""

    def __init__(self, nv: int) -> None:
        self.nv = nv
        self._z = np.zeros(nv)

    def sample(self, t):
        return ReferenceSample(self._z, self._z, self._z)


class ConstantTorque(Controller):
    name = "constant"

    def __init__(self, nv, dt, tau):
        super().__init__(nv, dt)
        self.tau = np.asarray(tau, dtype=float)
        self.seen = []

    def reset(self):
        self.seen = []

    def update(self, measurement, reference, model):
        self.seen.append(measurement)
        return self.tau


class Explosive(ConstantTorque):
    name = "explosive"

    def update(self, measurement, reference, model):
        return np.full(self.nv, 1e300) * (1.0 + measurement.t) ** 50


class Interrupting(ConstantTorque):
    name = "interrupting"

    def update(self, measurement, reference, model):
        if measurement.t >= 0.05:
            raise KeyboardInterrupt
        return self.tau


def test_constant_torque_matches_closed_form():
    """Under a constant held torque, RK4 reproduces q = q0 + v0 t + ½ (τ/m) t² exactly."""
    plant = UnitMass(2, mass=2.0)
    ctrl = ConstantTorque(2, 1e-3, [1.0, -3.0])
    res = simulate(plant, plant, ctrl, Fixed(2), [0.1, 0.2], [0.5, 0.0], SimulationOptions(1.0))
    t = res.t[:, None]
    expected = np.array([0.1, 0.2]) + np.array([0.5, 0.0]) * t + 0.5 * np.array([0.5, -1.5]) * t**2
    # RK4 is exact on quadratics: only rounding error accumulates over 1000 steps.
    np.testing.assert_allclose(res.q, expected, atol=1e-12)
    assert res.status == "completed" and res.n_samples == 1001


def test_zoh_torque_and_saturation_feed_the_observer_input():
    """The controller receives, as tau_applied, the previous period's torque after saturation."""
    plant = UnitMass(1)
    ctrl = ConstantTorque(1, 1e-3, [5.0])
    opts = SimulationOptions(0.01, torque_limit=2.0)
    res = simulate(plant, plant, ctrl, Fixed(1), [0.0], [0.0], opts)
    assert np.all(res.tau == 2.0) and np.all(res.tau_cmd == 5.0)
    assert np.all(ctrl.seen[0].tau_applied == 0.0)
    assert all(np.all(m.tau_applied == 2.0) for m in ctrl.seen[1:])


def test_true_lumped_disturbance_is_logged():
    """d_true = q̈ − g − hτ: for a plant heavier than the model, D_a = τ/m_true − τ/m0 + τ_d/m."""

    class Disturbance:
        def value(self, t):
            return np.array([np.sin(t)])

    model = UnitMass(1, mass=1.0)
    plant = UnitMass(1, mass=2.0)
    ctrl = ConstantTorque(1, 1e-3, [4.0])
    res = simulate(
        plant,
        model,
        ctrl,
        Fixed(1),
        [0.0],
        [0.0],
        SimulationOptions(0.5),
        disturbance=Disturbance(),
    )
    expected = (4.0 + np.sin(res.t)) / 2.0 - 4.0
    np.testing.assert_allclose(res.d_true[:, 0], expected, atol=1e-14)


def test_blow_up_stops_and_keeps_partial_result():
    """A run whose torque overflows stops with status 'diverged' and the samples before it."""
    plant = UnitMass(1)
    res = simulate(
        plant, plant, Explosive(1, 1e-3, [0.0]), Fixed(1), [0.0], [0.0], SimulationOptions(1.0)
    )
    assert res.status == "diverged"
    assert "t =" in res.message
    assert 0 < res.n_samples < 1001
    assert np.all(np.isfinite(res.q))


class CheckedUnitMass(UnitMass):
    """A UnitMass whose dynamics refuses non-finite inputs, as PerturbedRobot's checked one."""

    def forward_dynamics(self, q, v, tau):
        for name, x in (("q", q), ("v", v), ("tau", tau)):
            if not np.all(np.isfinite(x)):
                raise StateError(f"{name} must be finite")
        return super().forward_dynamics(q, v, tau)


class NaNAfter(ConstantTorque):
    """A constant torque that becomes NaN from t = 5 ms on."""

    name = "nan_after"

    def update(self, measurement, reference, model):
        return self.tau * (np.nan if measurement.t >= 0.005 else 1.0)


class FailingAt(ConstantTorque):
    """A controller that raises StateError at t = ``at``."""

    name = "failing"

    def __init__(self, nv, dt, tau, at):
        super().__init__(nv, dt, tau)
        self.at = at

    def update(self, measurement, reference, model):
        if measurement.t >= self.at:
            raise StateError("G(x) must be finite")
        return self.tau


def test_non_finite_torque_ends_the_run_diverged_with_a_checked_plant():
    """A NaN torque with a plant that refuses non-finite inputs: the run ends 'diverged' at
    that sample and keeps the samples before it (no exception)."""
    plant = CheckedUnitMass(1)
    res = simulate(
        plant, plant, NaNAfter(1, 1e-3, [1.0]), Fixed(1), [0.0], [0.0], SimulationOptions(0.1)
    )
    assert res.status == "diverged"
    assert "non-finite torque or acceleration at t = 0.0050 s" in res.message
    assert res.n_samples == 6
    assert np.all(np.isfinite(res.q))


class CheckedRunaway(CheckedUnitMass):
    """q̈ = τ + 1e10·q̇: a velocity of 1e297 rad/s overflows within one RK4 period."""

    def forward_dynamics(self, q, v, tau):
        return super().forward_dynamics(q, v, tau) + 1e10 * np.asarray(v, dtype=float)


def test_overflowing_stage_ends_the_run_diverged_with_a_checked_plant():
    """An RK4 stage whose state overflows, on a plant that refuses non-finite inputs (it
    raises StateError inside the period): 'diverged' (state became NaN/inf), the first sample
    kept, no exception."""
    plant = CheckedRunaway(1)
    res = simulate(
        plant, plant, ConstantTorque(1, 1e-3, [0.0]), Fixed(1), [0.0], [1e297],
        SimulationOptions(0.1, blowup=float("inf")),
    )  # fmt: skip
    assert res.status == "diverged"
    assert res.message == "state became NaN/inf during the period after t = 0.0000 s"
    assert res.n_samples == 1
    assert np.all(np.isfinite(res.q))


def test_controller_error_after_the_first_period_ends_the_run_diverged():
    """A StateError from the controller after the first period (e.g. an overflow of G(x))
    ends the run 'diverged' with the error in the message; at the first period it is raised
    (a bad input, not a divergence)."""
    plant = UnitMass(1)
    res = simulate(
        plant, plant, FailingAt(1, 1e-3, [1.0], 0.003), Fixed(1), [0.0], [0.0],
        SimulationOptions(0.1),
    )  # fmt: skip
    assert res.status == "diverged"
    assert "the controller stopped at t = 0.0030 s" in res.message
    assert "G(x) must be finite" in res.message
    assert res.n_samples == 3
    with pytest.raises(StateError, match="G\\(x\\) must be finite"):
        simulate(
            plant, plant, FailingAt(1, 1e-3, [1.0], 0.0), Fixed(1), [0.0], [0.0],
            SimulationOptions(0.1),
        )  # fmt: skip


def test_interrupt_keeps_partial_result(tmp_path):
    """Ctrl-C midway returns the samples computed so far, which save and load."""
    plant = UnitMass(1)
    res = simulate(
        plant, plant, Interrupting(1, 1e-3, [1.0]), Fixed(1), [0.0], [0.0], SimulationOptions(1.0)
    )
    assert res.status == "interrupted"
    assert res.n_samples == 50
    back = Result.load(res.save(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.q, res.q)
    assert back.status == "interrupted"


def test_noise_is_seeded():
    """The same seed gives the same noisy measurements; another seed differs."""
    plant = UnitMass(1)

    def measured(seed):
        ctrl = ConstantTorque(1, 1e-3, [0.0])
        simulate(
            plant,
            plant,
            ctrl,
            Fixed(1),
            [0.0],
            [0.0],
            SimulationOptions(0.01, noise_q=1e-3, seed=seed),
        )
        return np.array([m.q[0] for m in ctrl.seen])

    np.testing.assert_array_equal(measured(1), measured(1))
    assert not np.allclose(measured(1), measured(2))


def test_bad_inputs_raise():
    """Wrong-length or NaN initial states and bad options raise clear errors."""
    plant = UnitMass(2)
    ctrl = ConstantTorque(2, 1e-3, [0.0, 0.0])
    with pytest.raises(StateError, match="must have 2 entries"):
        simulate(plant, plant, ctrl, Fixed(2), [0.0], [0.0, 0.0], SimulationOptions(0.1))
    with pytest.raises(StateError, match="finite"):
        simulate(plant, plant, ctrl, Fixed(2), [np.nan, 0], [0.0, 0.0], SimulationOptions(0.1))
    with pytest.raises(InvalidParameter, match="duration"):
        SimulationOptions(-1.0)
    with pytest.raises(InvalidParameter, match="torque"):
        SimulationOptions(1.0, torque_limit=-2.0)
    with pytest.raises(InvalidParameter, match="built for dt"):
        simulate(plant, plant, ctrl, Fixed(2), [0, 0], [0, 0], SimulationOptions(0.1, dt=2e-3))


def test_accelerometer_hands_the_controller_the_previous_acceleration():
    """With an ideal accelerometer, Measurement.a at t_k is the acceleration at t_k under the
    torque held over the previous period (τ_{k−1}), available from the very first instant."""
    plant = UnitMass(1, mass=2.0)
    ctrl = ConstantTorque(1, 1e-3, [4.0])
    simulate(
        plant, plant, ctrl, Fixed(1), [0.0], [0.0], SimulationOptions(0.005, accelerometer=True)
    )
    assert ctrl.seen[0].a is not None and ctrl.seen[0].a[0] == 0.0  # τ = 0 before the start
    assert all(m.a[0] == 2.0 for m in ctrl.seen[1:])  # τ/m = 4/2
