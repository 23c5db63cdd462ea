"""The controller's terms come from its model and the plant's dynamics from the plant, whatever
their kinds (a Pinocchio robot, the analytic pendulum, a user's Python class): the compiled
kernel, which recognizes the library's kinds, gives the same run as the path in which model and
plant are opaque Python objects that the kernel cannot recognize."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ftsmc_pin.pendulum import Pendulum, PendulumParams
from ftsmc_pin.robot import load_robot
from ftsmc_pin.scenario import load_scenario, prepare
from ftsmc_pin.simulate import simulate


class Opaque:
    """A plain Python model and plant that forwards to ``inner``: the kernel sees a user's
    class and asks Python for its terms and dynamics."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.nv = inner.nv

    def terms(self, q, v):
        return self.inner.terms(q, v)

    def forward_dynamics(self, q, v, tau):
        return self.inner.forward_dynamics(q, v, tau)


def _run(prep, plant, model, duration: float):
    sys_ = prep.system
    ctrl = next(iter(prep.controllers.values()))
    opts = replace(prep.options, duration=duration, substeps=1)
    return simulate(plant, model, ctrl, sys_.reference, sys_.q0, sys_.v0, opts,
                    disturbance=sys_.disturbance)  # fmt: skip


def _close(a, b, tol_tau: float, tol_q: float) -> None:
    assert a.status == b.status == "completed"
    assert np.max(np.abs(a.tau - b.tau)) <= tol_tau
    assert np.max(np.abs(a.q - b.q)) <= tol_q
    assert np.max(np.abs(a.d_true - b.d_true)) <= tol_tau
    assert np.max(np.abs(a.d_hat - b.d_hat)) <= tol_tau


@pytest.fixture(scope="module")
def pendulum_prep():
    return prepare(load_scenario("paper_example1"), controllers=["ftsmc"], duration=1.0)


# The pendulum runs differ only in the order of a few floating-point operations (the compiled
# g, h against the same compiled functions called from Python, and 1/h): rounding amplified by
# 1 s of a sliding-mode loop with gains of order 10² stays below 1e-9 N (measured here: 0).
@pytest.mark.parametrize("wrap_model", [False, True])
@pytest.mark.parametrize("wrap_plant", [False, True])
def test_pendulum_controller_sees_its_nominal_model(pendulum_prep, wrap_model, wrap_plant):
    """A pendulum plant heavier than the model (m_p = 0.3 kg against 0.1 kg): the controller's
    torques are those of the nominal model in every combination of library and Python
    objects, and differ from the torques of a controller handed the true pendulum."""
    true = Pendulum(PendulumParams(pole_mass=0.3))
    nominal = Pendulum()
    plant = Opaque(true) if wrap_plant else true
    model = Opaque(nominal) if wrap_model else nominal
    run = _run(pendulum_prep, plant, model, 1.0)
    reference = _run(pendulum_prep, Opaque(true), Opaque(nominal), 1.0)
    _close(run, reference, 1e-9, 1e-12)
    told_the_truth = _run(pendulum_prep, Opaque(true), Opaque(true), 1.0)
    assert np.max(np.abs(run.tau - told_the_truth.tau)) > 1.0  # the model matters: N, not bits


@pytest.fixture(scope="module")
def arm_prep():
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=0.3)
    assert prep.system.plant.model.inertias[1].mass != prep.system.model.model.inertias[1].mass
    return prep


# The robot's compiled path computes g = −M⁻¹·nle in a plain loop, Robot.terms with NumPy: the
# last bits differ; over 0.3 s of Example 2 they stay below 1e-9 N·m and 1e-12 rad (measured
# here: 5.9e-12 N·m, 0 rad).
@pytest.mark.parametrize("wrap_model", [False, True])
@pytest.mark.parametrize("wrap_plant", [False, True])
def test_robot_controller_sees_its_nominal_model(arm_prep, wrap_model, wrap_plant):
    """Example 2's perturbed plant (link masses changed) under a controller of the nominal
    robot: every combination of Pinocchio and Python model and plant gives the same run."""
    sys_ = arm_prep.system
    plant = Opaque(sys_.plant) if wrap_plant else sys_.plant
    model = Opaque(sys_.model) if wrap_model else sys_.model
    run = _run(arm_prep, plant, model, 0.3)
    reference = _run(arm_prep, Opaque(sys_.plant), Opaque(sys_.model), 0.3)
    _close(run, reference, 1e-9, 1e-12)


def test_a_pendulum_model_on_a_python_plant_keeps_its_own_constants(pendulum_prep):
    """The nominal pendulum's constants reach the controller when the plant is a Python class
    (no pendulum constants on the plant's side to mix them with), and the plant's when the
    model is one."""
    true = Pendulum(PendulumParams(pole_mass=0.3, half_length=0.6))
    nominal = Pendulum()
    a = _run(pendulum_prep, Opaque(true), nominal, 0.5)
    b = _run(pendulum_prep, true, Opaque(nominal), 0.5)
    ref = _run(pendulum_prep, Opaque(true), Opaque(nominal), 0.5)
    _close(a, ref, 1e-9, 1e-12)
    _close(b, ref, 1e-9, 1e-12)


@pytest.fixture(scope="module")
def one_joint_arm():
    """The two-link arm with its elbow locked: a one-joint Pinocchio robot and its perturbed
    copy (the default perturbation of the arm), to pair with the pendulum."""
    robot = load_robot("two_link_arm", lock=["joint2"])
    return robot, robot.perturbed(robot.default_perturbation)


# Tolerances as for the pendulum above: the same compiled or Pinocchio functions, called from
# the kernel or from Python.
@pytest.mark.parametrize("pairing", ["pendulum model, robot plant", "robot model, pendulum plant"])
def test_a_pendulum_and_a_robot_in_one_loop(pendulum_prep, one_joint_arm, pairing):
    """Kinds mixed across the loop: a pendulum model on a Pinocchio plant and a Pinocchio
    model on a pendulum plant give the runs of the same objects behind Python wrappers."""
    robot, plant_robot = one_joint_arm
    if pairing.startswith("pendulum"):
        model, plant = Pendulum(), plant_robot
    else:
        model, plant = robot, Pendulum(PendulumParams(pole_mass=0.3))
    run = _run(pendulum_prep, plant, model, 0.3)
    reference = _run(pendulum_prep, Opaque(plant), Opaque(model), 0.3)
    assert run.status == reference.status
    assert run.t.size == reference.t.size > 10
    for field in ("tau", "q", "d_true", "d_hat"):
        a, b = getattr(run, field), getattr(reference, field)
        assert np.allclose(a, b, rtol=0.0, atol=1e-9 if field != "q" else 1e-12, equal_nan=True)
