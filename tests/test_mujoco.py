"""The MuJoCo plant: MuJoCo's q̈ against Pinocchio's ABA (an independent engine), the closed
loop of Example 2 on both engines, mj_step, the MJCF of the two-link arm and its joint
matching, perturbations on MuJoCo's fields, actuator limits, scenario keys."""

from __future__ import annotations

import contextlib
import io
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import ftsmc_pin as fp
from ftsmc_pin.errors import MjcfMismatch, PerturbationError, ScenarioError
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant, plant_options
from ftsmc_pin.scenario import load_scenario, parse_scenario, prepare, run_prepared

ARM_MJCF = Path(__file__).resolve().parents[1] / "robots" / "two_link_arm" / "two_link_arm.xml"


def _quiet(call, *args, **kwargs):
    with contextlib.redirect_stderr(io.StringIO()):
        return call(*args, **kwargs)


def _states(nv, n=5, seed=0):
    rng = np.random.default_rng(seed)
    return [
        (rng.uniform(-2, 2, nv), rng.uniform(-2, 2, nv), rng.uniform(-5, 5, nv)) for _ in range(n)
    ]


def _agree(pin_plant, mj_plant, scale=1.0):
    for q, v, tau in _states(pin_plant.nv):
        a = pin_plant.forward_dynamics(q, v, tau * scale)
        b = mj_plant.forward_dynamics(q, v, tau * scale)
        # The two engines differ only by rounding and by the 1e-12 kg·m² MuJoCo needs on a
        # point mass (INERTIA_FLOOR): relative 1e-9 of the acceleration is far above both.
        assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * (1 + np.abs(a).max())), (a, b)


def test_arm_forward_dynamics_equals_pinocchio_with_the_default_perturbation():
    """q̈ of the two-link arm (heavier links, viscous and tanh Coulomb friction) by MuJoCo's
    mj_forward equals Pinocchio's ABA with the toolkit's friction."""
    robot = fp.load_robot("two_link_arm")
    _agree(robot.perturbed(robot.default_perturbation),
           mujoco_plant(robot, robot.default_perturbation))  # fmt: skip


def test_every_perturbation_field_maps_to_mujoco():
    """Mass and inertia scales, a moved centre of mass, random inertial error, a payload,
    armature and friction on the UR5 (locked nothing) and the Panda (fingers locked, so
    fused): the same q̈ on both engines."""
    pert = fp.Perturbation(
        mass_scale={"forearm_link": 1.3}, inertia_scale=1.1,
        com_offset={"wrist_1_link": (0.01, -0.02, 0.005)}, random_percent=10.0, seed=3,
        payload_mass=0.7, payload_offset=(0.0, 0.0, 0.05), armature_scale=1.0,
        viscous_friction=0.3, coulomb_friction=0.1, coulomb_smoothing=0.05,
    )  # fmt: skip
    ur5 = _quiet(fp.load_robot, "ur5")
    _agree(ur5.perturbed(pert), mujoco_plant(ur5, pert))
    panda = _quiet(fp.load_robot, "panda")
    assert panda.nv == 7  # the fingers are locked, and stay locked on MuJoCo
    change = replace(pert, mass_scale=1.2, com_offset={"panda_link5": (0.0, 0.01, 0.0)})
    plant = mujoco_plant(panda, change)
    assert plant.model.nv == 7
    _agree(panda.perturbed(change), plant)


def test_unknown_link_is_refused_by_name():
    robot = fp.load_robot("two_link_arm")
    with pytest.raises(PerturbationError, match="link3"):
        mujoco_plant(robot, fp.Perturbation(mass_scale={"link3": 2.0}))


@pytest.mark.parametrize(
    ("scenario", "controller"),
    [("paper_example2", "ftsmc"), ("paper_example2_variants", "ftsmc_implicit")],
)
def test_example2_closed_loop_on_mujoco_rk4_equals_pinocchio(scenario, controller):
    """6 s of Example 2, explicit and implicit discretizations: the MuJoCo plant with the
    simulator's RK4 follows the Pinocchio plant within 1e-9 rad (measured: 2e-14 rad)."""
    prep = prepare(load_scenario(scenario), controllers=[controller], duration=6.0)
    robot = prep.system.robot
    a = run_prepared(prep, controller)
    prep.system.plant = mujoco_plant(robot, robot.default_perturbation)
    b = run_prepared(prep, controller)
    assert a.status == b.status == "completed"
    assert np.max(np.abs(a.q - b.q)) <= 1e-9
    assert b.info.plant_engine == "mujoco" and a.info.plant_engine == "pinocchio"
    assert b.info.plant_integrator.startswith("rk4")
    # D_a is logged from MuJoCo's q̈: the same lumped disturbance
    assert np.allclose(a.d_true, b.d_true, rtol=0, atol=1e-6 * np.abs(a.d_true).max())


def test_example2_with_implicitfast_settles_within_five_percent():
    """MuJoCo's own mj_step (implicitfast, 1 ms): Example 2 settles within 5 % of the time
    on the Pinocchio plant (measured: the same 1.111 s)."""
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=3.0)
    robot = prep.system.robot
    a = run_prepared(prep, "ftsmc")
    options = MujocoOptions(integrator="implicitfast", timestep=1e-3)
    prep.system.plant = mujoco_plant(robot, robot.default_perturbation, options)
    b = run_prepared(prep, "ftsmc")
    ta, tb = compute_metrics(a).settling_time_s, compute_metrics(b).settling_time_s
    assert b.status == "completed" and ta is not None and tb is not None
    assert abs(tb - ta) <= 0.05 * ta, (ta, tb)
    assert "implicitfast" in b.info.plant_integrator
    # not the RK4 trajectory: mj_step is another integrator (first order)
    assert np.max(np.abs(a.q - b.q)) > 1e-9


def test_mj_step_converges_to_the_rk4_trajectory_as_its_timestep_shrinks():
    """The plant integrates at the timestep it is given: mj_step's RK4 at dt/2 and dt/8 comes
    closer to the simulator's RK4 trajectory as the step shrinks, at first order at least
    (MuJoCo holds qfrc_applied, so the tanh friction and τ_d, over each of its steps), and both
    are closer than one implicitfast step per period."""
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=1.0)
    robot = prep.system.robot
    a = run_prepared(prep, "ftsmc")
    gaps = []
    for options in (MujocoOptions(integrator="implicitfast"),
                    MujocoOptions(integrator="mj_rk4", timestep=5e-4),
                    MujocoOptions(integrator="mj_rk4", timestep=1.25e-4)):  # fmt: skip
        prep.system.plant = mujoco_plant(robot, robot.default_perturbation, options)
        gaps.append(np.max(np.abs(run_prepared(prep, "ftsmc").q - a.q)))
    assert gaps[2] < 0.5 * gaps[1] < 0.5 * gaps[0], gaps


def test_shipped_mjcf_matches_the_urdf_run_with_the_same_friction():
    """robots/two_link_arm/two_link_arm.xml (Eq. 48–49, armature 5, damping 0.5) against the
    URDF with viscous friction 0.5: Example 2's metrics within 1 % (3 s)."""
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=3.0)
    robot = prep.system.robot
    prep.system.plant = robot.perturbed(None, viscous_friction=0.5)
    a = compute_metrics(run_prepared(prep, "ftsmc"))
    plant = mujoco_plant(robot, None, MujocoOptions(mjcf=ARM_MJCF))
    assert np.array_equal(plant.actuator_limit, [1000.0, 1000.0])
    prep.system.plant = plant
    b = compute_metrics(run_prepared(prep, "ftsmc"))
    for name in ("settling_time_s", "rms_error_rad", "max_torque_nm", "rms_torque_nm"):
        x, y = getattr(a, name), getattr(b, name)
        assert abs(x - y) <= 0.01 * abs(x), (name, x, y)


def _arm_mjcf(tmp_path, old, new):
    text = ARM_MJCF.read_text().replace(old, new)
    path = tmp_path / "arm.xml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("old", "new", "names"),
    [
        ('"joint2"', '"elbow"', ["joint2", "elbow"]),
        ('name="joint2" type="hinge"', 'name="joint2" type="slide"', ["joint2", "slide"]),
        ('<inertial pos="0.8 0 0"', '<joint name="extra" axis="1 0 0"/><inertial pos="0.8 0 0"',
         ["extra"]),
    ],
)  # fmt: skip
def test_mismatched_mjcf_gets_one_line_naming_the_joints(tmp_path, old, new, names):
    robot = fp.load_robot("two_link_arm")
    path = _arm_mjcf(tmp_path, old, new)
    with pytest.raises(MjcfMismatch) as info:
        mujoco_plant(robot, None, MujocoOptions(mjcf=path))
    message = str(info.value)
    assert "\n" not in message
    for name in names:
        assert name in message, message


def test_locked_joint_of_an_mjcf_is_fixed_at_its_value():
    """The arm with joint2 locked at 0.4 rad: the MJCF's joint2 is removed and its body turned
    by 0.4 rad; q̈ of joint1 equals the reduced Pinocchio plant's."""
    robot = fp.load_robot("two_link_arm", lock=["joint2"], locked_configuration={"joint2": 0.4})
    plant = mujoco_plant(robot, None, MujocoOptions(mjcf=ARM_MJCF),
                         locked_configuration={"joint2": 0.4})  # fmt: skip
    reference = robot.perturbed(None, viscous_friction=0.5)  # the MJCF's damping
    assert plant.model.nv == 1
    _agree(reference, plant)


def test_actuator_limit_applies_unless_the_scenario_is_stricter(tmp_path):
    """An MJCF motor limited to 50 N·m clips the torque at 50 N·m; a scenario limit of 30 N·m
    wins over it."""
    path = _arm_mjcf(tmp_path, 'ctrlrange="-1000 1000"/>\n    <motor name="motor2"',
                     'ctrlrange="-50 50"/>\n    <motor name="motor2"')  # fmt: skip
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=0.5)
    robot = prep.system.robot
    prep.system.plant = mujoco_plant(robot, None, MujocoOptions(mjcf=path))
    res = run_prepared(prep, "ftsmc")
    assert np.max(np.abs(res.tau[:, 0])) == pytest.approx(50.0)
    assert np.max(np.abs(res.tau[:, 1])) > 50.0
    prep.options = replace(prep.options, torque_limit=30.0)
    res = run_prepared(prep, "ftsmc")
    assert np.max(np.abs(res.tau)) == pytest.approx(30.0)


def _scenario(plant):
    sc = load_scenario("paper_example2")
    data = {
        "duration": 0.2, "system": {"source": "two_link_arm", "plant": plant},
        "reference": dict(sc.reference), "disturbance": dict(sc.disturbance),
        "initial": {"q": list(sc.q0), "v": list(sc.v0)},
        "controllers": [{"type": "ftsmc"}],
    }  # fmt: skip
    return parse_scenario(data)


def test_scenario_plant_keys():
    """[system] plant: "mujoco" or a table; unknown keys, engines and bad options refused."""
    assert plant_options(None) is None and plant_options("pinocchio") is None
    assert plant_options("mujoco") == MujocoOptions()
    for bad, match in (
        ({"engine": "mujoco", "integrator": "verlet"}, "verlet"),
        ({"engine": "mujoco", "substeps": 2}, "substeps"),
        ("bullet", "bullet"),
        ({"engine": "mujoco", "integrator": "rk4", "coulomb": "frictionloss"}, "frictionloss"),
        ({"engine": "mujoco", "timestep": 1e-3}, "mj_step"),
    ):
        with pytest.raises(ScenarioError, match=match):
            _scenario(bad)
    sc = _scenario({"engine": "mujoco", "integrator": "implicitfast", "timestep": 3e-4})
    with pytest.raises(ScenarioError, match="does not divide"):
        prepare(sc)
    prep = prepare(
        _scenario({"engine": "mujoco", "integrator": "euler", "coulomb": "frictionloss"})
    )
    res = run_prepared(prep, "ftsmc")
    assert res.status == "completed" and res.info.plant_engine == "mujoco"
    assert prep.system.plant.model.dof_frictionloss.tolist() == [0.2, 0.2]


def test_generated_model_has_the_urdfs_joint_limits_in_radians():
    """The UR5's URDF limits (±2π, ±π) become MuJoCo joint ranges in rad (MJCF's default unit
    is the degree: ±6.28° would stop every joint), enforced by mj_step only."""
    robot = _quiet(fp.load_robot, "ur5")
    plant = mujoco_plant(robot, None, MujocoOptions(integrator="implicitfast"))
    lower, upper = robot.position_limits
    assert np.allclose(plant.model.jnt_range[:, 0], lower)
    assert np.allclose(plant.model.jnt_range[:, 1], upper)
    assert plant.model.jnt_limited.all()
