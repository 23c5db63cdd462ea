"""The declared plant seam: a plain subclass, a delegating wrapper and the library's plant give
the same motion, on every plant kind, and friction is counted once.

The three runs of each test make the same arithmetic (the same compiled friction, the same
Pinocchio, MuJoCo or Eq. 42 calls on the same numbers) in a different order of Python calls, so
their trajectories agree to rounding: 1e-12 rad over the run is far below any physical effect
(counting the friction twice, as the guessed seam did for a plain subclass, moved q by
1.4e-3 rad in 2 s) and well above the rounding of a few thousand RK4 steps (measured: exactly
0)."""

from __future__ import annotations

import numpy as np
import pytest

from ftsmc_pin.interfaces import FastPath
from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant
from ftsmc_pin.mujoco.plant import MujocoPlant
from ftsmc_pin.pendulum import Pendulum
from ftsmc_pin.robot import PerturbedRobot
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

TOLERANCE = 1e-12  # rad (module docstring)


class Wrapper:
    """A plain Python plant forwarding to another one; ``fast`` also forwards fast_path()."""

    def __init__(self, plant, fast: bool = False) -> None:
        self._plant = plant
        self.nv = plant.nv
        if fast:
            self.fast_path = plant.fast_path

    def forward_dynamics(self, q, v, tau):
        return self._plant.forward_dynamics(q, v, tau)


class SteppingWrapper(Wrapper):
    """A wrapper of a plant that advances itself (the SteppingPlant protocol)."""

    steps_itself = True

    def advance(self, q, v, tau, tau_d, dt):
        return self._plant.advance(q, v, tau, tau_d, dt)


class PlainRobot(PerturbedRobot):
    """A subclass that changes nothing."""


class PushedRobot(PerturbedRobot):
    """A subclass that overrides forward_dynamics: a constant extra torque."""

    push = 0.5

    def forward_dynamics(self, q, v, tau):
        return super().forward_dynamics(q, v, np.asarray(tau) + self.push)


class Shifted:
    """τ_d(t) + c: the pushed robot's extra torque as an external one."""

    def __init__(self, signal, c: float) -> None:
        self.signal, self.c, self.nv = signal, c, signal.nv

    def value(self, t):
        return np.asarray(self.signal.value(t), dtype=float) + self.c


def _motion(prep, plant, disturbance=None):
    prep.system.plant = plant
    if disturbance is not None:
        prep.system.disturbance = disturbance
    result = run_prepared(prep, "ftsmc")
    assert result.status == "completed", result.message
    return result


@pytest.fixture(scope="module")
def arm():
    """Example 2 for 2 s, its perturbed plant with viscous 2 and Coulomb 1 on both joints."""
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=2.0)
    robot = prep.system.robot
    library = robot.perturbed(
        prep.system.plant.perturbation, viscous_friction=2.0, coulomb_friction=1.0
    )
    return prep, robot, library


def test_pinocchio_plant_subclass_and_wrappers_agree_and_count_friction_once(arm):
    """Library plant, plain subclass, wrapper with and without fast_path(): the same q and τ."""
    prep, robot, library = arm
    reference = _motion(prep, library)
    others = (
        PlainRobot(robot, library.perturbation),
        Wrapper(library),
        Wrapper(library, fast=True),
    )
    for plant in others:
        result = _motion(prep, plant)
        assert np.max(np.abs(result.q - reference.q)) <= TOLERANCE, type(plant).__name__
        assert np.max(np.abs(result.tau - reference.tau)) <= 1e-9, type(plant).__name__
    assert reference.info.plant_engine == "pinocchio"


def test_a_subclass_that_overrides_forward_dynamics_is_run_through_its_override(arm):
    """The override's extra torque acts: the same motion as the library plant with that torque
    added to τ_d (a fast path that ignored the override would differ by ~1e-2 rad); the
    library's own fast path is withheld from the override."""
    prep, robot, library = arm
    pushed = PushedRobot(robot, library.perturbation)
    assert pushed.fast_path().pinocchio is None and pushed.fast_path().friction is None
    assert PlainRobot(robot, library.perturbation).fast_path().pinocchio is not None
    original = prep.system.disturbance
    try:
        a = _motion(prep, pushed)
        b = _motion(prep, library, Shifted(original, PushedRobot.push))
    finally:
        prep.system.disturbance = original
    # τ_d sampled by value() in both runs; the sum τ + c is formed in another order: rounding.
    assert np.max(np.abs(a.q - b.q)) <= 1e-10
    assert np.max(np.abs(a.q - _motion(prep, library).q)) > 1e-4


@pytest.mark.parametrize("integrator", ["rk4", "implicitfast"])
def test_mujoco_plant_subclass_and_wrappers_agree(arm, integrator):
    """The MuJoCo plant in both modes (the simulator's RK4 on mj_forward, and mj_step): the
    library plant, a subclass, and wrappers with and without fast_path()."""
    prep, robot, _ = arm
    options = MujocoOptions(integrator=integrator)

    def make():
        return mujoco_plant(robot, robot.default_perturbation, options)

    reference = _motion(prep, make())
    subclass = make()
    subclass.__class__ = type("PlainMujoco", (MujocoPlant,), {})
    stepping = integrator != "rk4"
    wrap = SteppingWrapper if stepping else Wrapper
    for plant in (subclass, wrap(make()), wrap(make(), fast=True)):
        result = _motion(prep, plant)
        assert np.max(np.abs(result.q - reference.q)) <= TOLERANCE, type(plant).__name__
    assert reference.info.plant_engine == "mujoco"


class PlainPendulum(Pendulum):
    """A subclass that changes nothing."""


def test_pendulum_subclass_and_wrappers_agree():
    """Example 1's pendulum (IV1, 5 s): library, subclass, wrappers with and without
    fast_path(); the pendulum is a plant behind the same seam (its fast path is a declared
    q̈, no branch of the kernel)."""
    prep = prepare(load_scenario("paper_example1"), controllers=["ftsmc"], duration=5.0)
    library = prep.system.plant
    assert isinstance(library.fast_path(), FastPath) and library.fast_path().dynamics
    reference = _motion(prep, library)
    for plant in (PlainPendulum(library.params), Wrapper(library), Wrapper(library, True)):
        result = _motion(prep, plant)
        assert np.max(np.abs(result.q - reference.q)) <= TOLERANCE, type(plant).__name__
    assert reference.info.plant_engine == "analytic"


def test_the_loop_tests_no_exact_type_and_reads_no_private_name():
    """The simulator's Python side picks a path from what the plant declares: no exact type
    test, no private attribute of another module (read from the source)."""
    import inspect

    from ftsmc_pin import simulate
    from ftsmc_pin.simulate import kernel, loop, options

    for module in (simulate, loop, kernel, options):
        text = inspect.getsource(module)
        assert "type(plant) is" not in text and "type(model) is" not in text
        for private in ("_has_friction", "_stage_dynamics", "_simple_q", "_tables("):
            assert private not in text, (module.__name__, private)
        assert 'getattr(plant, "_' not in text and 'getattr(self.plant, "_' not in text


def test_a_model_subclass_keeps_or_drops_the_pinocchio_terms_by_its_override(arm):
    """A Robot subclass that changes nothing keeps the Pinocchio terms path; one that
    overrides terms is called through its override (counted), with the same motion when the
    override returns the library's terms (the kernel's g = −M⁻¹·nle against NumPy's matrix
    product: rounding only)."""
    from ftsmc_pin.robot import Robot

    prep, robot, library = arm
    calls = []

    class Counted(Robot):
        def terms(self, q, v):
            calls.append(1)
            return super().terms(q, v)

    reference = _motion(prep, library)
    original = prep.system.model
    try:
        plain = prep.system.model = type(robot).__new__(type("PlainModel", (Robot,), {}))
        plain.__dict__.update(robot.__dict__)
        assert plain.fast_terms().pinocchio is not None
        same = _motion(prep, library)
        counted = prep.system.model = type(robot).__new__(Counted)
        counted.__dict__.update(robot.__dict__)
        assert counted.fast_terms().pinocchio is None
        overridden = _motion(prep, library)
    finally:
        prep.system.model = original
    assert np.max(np.abs(same.q - reference.q)) <= TOLERANCE
    assert len(calls) >= len(reference.t)  # once a period at least
    assert np.max(np.abs(overridden.q - reference.q)) <= 1e-9
