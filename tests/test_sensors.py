"""The sensor and actuator options of a run: delay, encoder resolution, actuator lag."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ftsmc_pin.controllers.base import Controller
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.interfaces import NominalTerms, ReferenceSample
from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
from ftsmc_pin.simulate import SimulationOptions, simulate


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("delay_periods", True),
        ("delay_periods", -1),
        ("delay_periods", 1.5),
        ("delay_periods", math.nan),
        ("delay_periods", "1"),
        ("encoder_resolution", 0.0),
        ("encoder_resolution", -1e-3),
        ("encoder_resolution", math.inf),
        ("encoder_resolution", (1e-3, math.nan)),
        ("encoder_resolution", True),
        ("encoder_resolution", ()),
        ("actuator_time_constant", 0.0),
        ("actuator_time_constant", "fast"),
        ("actuator_time_constant", ((1.0,),)),
    ],
)
def test_a_bad_sensor_or_actuator_option_names_the_field(field, value):
    """Each invalid value is refused with an error that names the field."""
    with pytest.raises(InvalidParameter, match=field):
        SimulationOptions(duration=1.0, **{field: value})


def test_sensor_options_are_normalized_and_broadcast_per_joint():
    """An integral float delay becomes an int; a list becomes a tuple; per_joint broadcasts a
    scalar and refuses a tuple of the wrong length."""
    opts = SimulationOptions(
        duration=1.0, delay_periods=2.0, encoder_resolution=[1e-3, 2e-3],
        actuator_time_constant=0.002,
    )  # fmt: skip
    assert opts.delay_periods == 2 and isinstance(opts.delay_periods, int)
    assert opts.encoder_resolution == (1e-3, 2e-3)
    assert np.array_equal(opts.per_joint("actuator_time_constant", 3), [0.002] * 3)
    assert opts.per_joint("encoder_resolution", 2).tolist() == [1e-3, 2e-3]
    with pytest.raises(InvalidParameter, match="encoder_resolution"):
        opts.per_joint("encoder_resolution", 3)
    ideal = SimulationOptions(duration=1.0)
    assert ideal.delay_periods == 0 and ideal.per_joint("encoder_resolution", 2) is None


# --------------------------------------------------------------------------------------------
# The effects, against closed forms, on every plant kind and with a plain Python controller

DT = 1e-3


class UnitMass:
    """q̈ = τ per joint, as model and plant (a plain Python plant)."""

    def __init__(self, nv: int = 2) -> None:
        self.nv = nv

    def terms(self, q, v):
        eye = np.eye(self.nv)
        return NominalTerms(g=np.zeros(self.nv), h=eye, h_inv=eye)

    def forward_dynamics(self, q, v, tau):
        return np.asarray(tau, dtype=float).copy()


class Still:
    def __init__(self, nv: int) -> None:
        self.nv = nv

    def sample(self, t):
        z = np.zeros(self.nv)
        return ReferenceSample(z, z, z)


class Recorder(Controller):
    """A plain Python controller: a PD law (or a constant command), keeping what it saw."""

    name = "recorder"

    def __init__(self, nv, constant=None):
        super().__init__(nv, DT)
        self.constant = constant
        self.seen = []

    def reset(self):
        self.seen = []

    def update(self, measurement, reference, model):
        self.seen.append(measurement)
        if self.constant is not None:
            return np.array(self.constant, dtype=float)
        return -40.0 * (measurement.q - reference.q) - 8.0 * (measurement.v - reference.v)


def _python_run(options, constant=None, q0=(0.3, -0.2)):
    plant, ctrl = UnitMass(len(q0)), Recorder(len(q0), constant)
    result = simulate(plant, plant, ctrl, Still(len(q0)), q0, [0.0] * len(q0), options)
    assert result.status == "completed", result.message
    return result, ctrl


def _plants():
    """Example 2's library plant on Pinocchio, on MuJoCo (RK4 and mj_step), and Example 1's
    pendulum, each with its FTSMC (a compiled law), 1 s, no torque limit."""
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=1.0)
    robot = prep.system.robot
    yield "pinocchio", prep
    for integrator in ("rk4", "implicitfast"):
        prep.system.plant = mujoco_plant(
            robot, robot.default_perturbation, MujocoOptions(integrator=integrator)
        )
        yield f"mujoco-{integrator}", prep
    yield "pendulum", prepare(load_scenario("paper_example1"), controllers=["ftsmc"],
                              duration=1.0)  # fmt: skip


def _run(prep, **changes):
    saved = prep.options
    prep.options = replace(saved, torque_limit=None, **changes)
    try:
        result = run_prepared(prep, "ftsmc")
    finally:
        prep.options = saved
    return result


@pytest.mark.parametrize("d", [1, 2])
def test_a_delay_applies_each_command_d_periods_later_on_every_plant(d):
    """tau[k] = tau_cmd[k − d] exactly (no torque limit), zero before; the Python controller
    receives as the applied torque the command of d periods before its last one."""
    for label, prep in _plants():
        res = _run(prep, delay_periods=d)
        assert res.status == "completed", (label, res.message)
        assert np.array_equal(res.tau[d:], res.tau_cmd[:-d]), label
        assert not np.any(res.tau[:d]), label
    res, ctrl = _python_run(SimulationOptions(0.2, delay_periods=d))
    assert np.array_equal(res.tau[d:], res.tau_cmd[:-d])
    applied = np.array([m.tau_applied for m in ctrl.seen])
    assert np.array_equal(applied[1:], res.tau[:-1])  # what was applied over the last period


def test_a_delay_changes_the_motion():
    """Not a relabelling of the log: a delayed PD loop moves differently (measured: 9e-4 rad
    apart in 0.5 s; rounding would be 1e-15)."""
    ideal, _ = _python_run(SimulationOptions(0.5))
    late, _ = _python_run(SimulationOptions(0.5, delay_periods=2))
    assert np.max(np.abs(ideal.q - late.q)) > 1e-4


@pytest.mark.parametrize("bits", [10, 17])
def test_encoder_positions_are_on_the_grid_and_within_half_a_count(bits):
    """Each received position is a whole number of counts ρ and within ρ/2 (the nearest count)
    of the true one; the velocity the controller gets is the backward difference of those
    counts over the period (the true v at t_0), on every plant."""
    rho = 2 * np.pi / 2**bits
    res, ctrl = _python_run(SimulationOptions(0.3, encoder_resolution=rho))
    q_seen = np.array([m.q for m in ctrl.seen])
    v_seen = np.array([m.v for m in ctrl.seen])
    for q_meas, q in ((q_seen, res.q), (res.q_meas, res.q)):
        counts = q_meas / rho
        assert np.max(np.abs(counts - np.rint(counts))) <= 1e-9
        assert np.max(np.abs(q_meas - q)) <= 0.5 * rho * (1 + 1e-9)
    assert np.allclose(v_seen[1:], np.diff(q_seen, axis=0) / DT, rtol=1e-12, atol=1e-9)
    assert np.array_equal(v_seen[0], [0.0, 0.0])
    if bits < 17:
        return
    for label, prep in _plants():
        # Example 2's FTSMC diverges with any encoder (the velocity differenced from the counts
        # lags by half a period: docs/results.md); the rows before that are checked.
        res = _run(prep, encoder_resolution=rho)
        sane = np.all(np.abs(res.q) < 100.0, axis=1)
        assert np.count_nonzero(sane) >= 300, label
        q_meas, q = res.q_meas[sane], res.q[sane]
        counts = q_meas / rho
        assert np.max(np.abs(counts - np.rint(counts))) <= 1e-9, label
        assert np.max(np.abs(q_meas - q)) <= 0.5 * rho * (1 + 1e-9), label


def test_encoder_with_noise_quantizes_the_noisy_position():
    """Noise is added to the true position before the counts are taken: still on the grid,
    within noise + half a count of the truth."""
    rho = 1e-3
    opts = SimulationOptions(0.3, encoder_resolution=rho, noise_q=2e-4, seed=1)
    res, _ = _python_run(opts)
    counts = res.q_meas / rho
    assert np.max(np.abs(counts - np.rint(counts))) <= 1e-9
    assert np.max(np.abs(res.q_meas - res.q)) <= 0.5 * rho + 6 * 2e-4


def test_a_lag_follows_a_constant_command_by_the_closed_form():
    """A constant command u through a lag T: the applied torque is u(1 − e^{−t/T}) at every
    sample (to 1e-6; it is the exact solution, so it agrees to rounding), the unit mass moves
    as q(t) = u (t²/2 − T t + T²(1 − e^{−t/T})) (RK4 on the exact torque: O(h⁴)), and the
    controller receives the mean applied torque of the last period."""
    T, u = 2e-3, np.array([1.5, -0.5])
    res, ctrl = _python_run(SimulationOptions(0.05, actuator_time_constant=T), u, (0.0, 0.0))
    t = res.t[:, None]
    assert np.max(np.abs(res.tau - u * (1 - np.exp(-t / T)))) <= 1e-6
    assert np.array_equal(res.tau_cmd, np.broadcast_to(u, res.tau_cmd.shape))
    q = u * (t**2 / 2 - T * t + T**2 * (1 - np.exp(-t / T)))
    error = np.max(np.abs(res.q - q))
    assert error <= 1e-8  # RK4 with h = T/2 on τ(t): measured 3.6e-9 rad
    finer, _ = _python_run(
        SimulationOptions(0.05, substeps=2, actuator_time_constant=T), u, (0.0, 0.0)
    )
    # The stages see the exact torque at their times: fourth order (a held torque would give
    # first order, a ratio of 2).
    assert error / np.max(np.abs(finer.q - q)) >= 10.0
    mean = u * (1 - T / DT * (np.exp(-(t[:-1]) / T) - np.exp(-(t[1:]) / T)))
    applied = np.array([m.tau_applied for m in ctrl.seen])
    assert np.max(np.abs(applied[1:] - mean)) <= 1e-9
    assert not np.any(applied[0])


def test_a_lag_per_joint_on_every_plant():
    """On each plant with its compiled FTSMC: the applied torque obeys the exact step of the
    lag under the held (saturated, here unsaturated) command, one time constant per joint."""
    for label, prep in _plants():
        nv = prep.system.model.nv
        lag = tuple(2e-3 * (1 + i) for i in range(nv))
        res = _run(prep, actuator_time_constant=lag if nv > 1 else lag[0])
        assert res.status == "completed", (label, res.message)
        decay = np.exp(-DT / np.array(lag))
        expected = res.tau_cmd[:-1] + (res.tau[:-1] - res.tau_cmd[:-1]) * decay
        scale = 1 + np.abs(res.tau_cmd).max()
        assert np.max(np.abs(res.tau[1:] - expected)) <= 1e-12 * scale, label
        assert not np.any(res.tau[0]), label


def test_delay_and_lag_compose_and_saturation_acts_on_the_command():
    """The saturated command waits d periods, then the lag follows it."""
    T, d, limit = 3e-3, 2, 0.4
    opts = SimulationOptions(0.1, delay_periods=d, actuator_time_constant=T, torque_limit=limit)
    res, _ = _python_run(opts)
    target = np.clip(res.tau_cmd, -limit, limit)
    expected = target[: -d - 1] + (res.tau[d:-1] - target[: -d - 1]) * np.exp(-DT / T)
    assert np.max(np.abs(res.tau[d + 1 :] - expected)) <= 1e-12
    assert np.max(np.abs(res.tau)) <= limit


def test_a_non_finite_command_stops_the_run_when_it_is_computed_not_when_it_arrives():
    """With a delay the bad command is still caught at its own period."""

    class Bad(Recorder):
        def update(self, measurement, reference, model):
            return np.full(self.nv, np.nan) if measurement.t >= 0.05 else np.zeros(self.nv)

    plant = UnitMass(2)
    options = SimulationOptions(0.2, delay_periods=3)
    res = simulate(plant, plant, Bad(2), Still(2), [0.0, 0.0], [0.0, 0.0], options)
    assert res.status == "diverged" and "t = 0.0500" in res.message
