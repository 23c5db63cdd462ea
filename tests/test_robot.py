"""Tests of ftsmc_pin.robot: URDF -> nominal model (Eq. 48-49) and perturbed true plant."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ftsmc_pin.errors import (
    JointNotFound,
    MeshNotFound,
    NonPhysicalInertia,
    PerturbationError,
    RobotNotFound,
    StateError,
    UrdfError,
)
from ftsmc_pin.robot import (
    FrameNotFound,
    ModelConfigError,
    Perturbation,
    PerturbedRobot,
    Robot,
    UnsupportedJoint,
    load_robot,
)

DATA = Path(__file__).parent / "data"
MIXED_URDF = DATA / "mixed_arm" / "urdf" / "mixed_arm.urdf"
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
# Example 2 (after Eq. 49).
M1, M2, L1, L2, J1, J2, GRAVITY = 0.5, 1.5, 1.0, 0.8, 5.0, 5.0, 9.8


def eq49(q, v, m1=M1, m2=M2, l1=L1, l2=L2, j1=J1, j2=J2):
    """M, Z (= C) and G of Eq. 49, as printed."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + j1
    m12 = m2 * l2**2 + m2 * l1 * l2 * c2
    m22 = m2 * l2**2 + j2
    mass = np.array([[m11, m12], [m12, m22]])
    k = m2 * l1 * l2 * s2
    coriolis = np.array([[-k * v[1], -k * (v[0] + v[1])], [k * v[0], 0.0]])
    g1 = (m1 + m2) * GRAVITY * l1 * np.cos(q[0]) + m2 * GRAVITY * l2 * np.cos(q[0] + q[1])
    g2 = m2 * GRAVITY * l2 * np.cos(q[0] + q[1])
    return mass, coriolis, np.array([g1, g2])


def random_states(robot: Robot, rng: np.random.Generator, count: int):
    """(q, v) pairs: q uniform within the position limits (±π where unlimited), v in ±2 rad/s."""
    lower, upper = robot.position_limits
    lower = np.where(np.isfinite(lower), lower, -np.pi)
    upper = np.where(np.isfinite(upper), upper, np.pi)
    for _ in range(count):
        yield rng.uniform(lower, upper), rng.uniform(-2.0, 2.0, robot.nv)


@pytest.fixture(scope="module")
def arm() -> Robot:
    return load_robot("two_link_arm")


@pytest.fixture(scope="module")
def mixed() -> Robot:
    return load_robot(MIXED_URDF)


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return load_robot("ur5")


@pytest.fixture(scope="module")
def panda() -> Robot:
    return load_robot("panda", lock=PANDA_FINGERS)


# ---------------------------------------------------------------------------------------------
# The two-link arm of Example 2
# ---------------------------------------------------------------------------------------------


def test_two_link_arm_matches_eq49_closed_form(arm):
    """M, C and G of the URDF arm equal Eq. 49's closed form on 1000 random states."""
    rng = np.random.default_rng(49)
    worst = 0.0
    for _ in range(1000):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-5.0, 5.0, 2)
        mass, coriolis, gravity = eq49(q, v)
        worst = max(
            worst,
            np.abs(arm.mass_matrix(q) - mass).max(),
            np.abs(arm.coriolis_matrix(q, v) - coriolis).max(),
            np.abs(arm.gravity(q) - gravity).max(),
        )
    # Entries are O(10-30); double rounding over a few operations stays far below 1e-10.
    assert worst < 1e-10


def test_two_link_arm_terms_are_g_and_h_of_example_2(arm):
    """terms() gives g = M0⁻¹(−Z0 q̇ − G0), h = M0⁻¹ and h_inv = M0 (after Eq. 49)."""
    rng = np.random.default_rng(2)
    for q, v in random_states(arm, rng, 50):
        mass, coriolis, gravity = eq49(q, v)
        terms = arm.terms(q, v)
        # M0 has condition number < 10 here: solving loses at most one digit.
        np.testing.assert_allclose(terms.h_inv, mass, rtol=0, atol=1e-12)
        np.testing.assert_allclose(terms.h, np.linalg.inv(mass), rtol=0, atol=1e-13)
        expected_g = np.linalg.solve(mass, -coriolis @ v - gravity)
        np.testing.assert_allclose(terms.g, expected_g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.g(q, v), expected_g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.h(q, v), terms.h, rtol=0, atol=0)


def test_two_link_arm_model_toml_settings(arm):
    """model.toml sets armature 5 kg·m², gravity 9.8 m/s² along −z, the end-effector frame."""
    np.testing.assert_array_equal(arm.model.armature, [5.0, 5.0])
    np.testing.assert_array_equal(arm.model.gravity.linear, [0.0, 0.0, -9.8])
    assert arm.end_effector_frame == "end_effector"
    assert arm.joint_names == ("joint1", "joint2")
    assert arm.nv == 2 and arm.nq == 4  # continuous joints: (cos, sin) each
    lower, upper = arm.position_limits
    assert np.all(lower == -np.inf) and np.all(upper == np.inf)
    assert np.all(arm.effort_limit == np.inf) and np.all(arm.velocity_limit == np.inf)
    assert arm.urdf_path is not None and arm.urdf_path.name == "two_link_arm.urdf"


def test_two_link_end_effector_is_the_link2_tip(arm):
    """The end effector is at (l1 cos q1 + l2 cos(q1+q2), 0, l1 sin q1 + l2 sin(q1+q2))."""
    rng = np.random.default_rng(3)
    for q, _ in random_states(arm, rng, 20):
        x = L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1])
        z = L1 * np.sin(q[0]) + L2 * np.sin(q[0] + q[1])
        np.testing.assert_allclose(arm.frame_position(q), [x, 0.0, z], rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            arm.frame_position(q, "link2"), [L1 * np.cos(q[0]), 0.0, L1 * np.sin(q[0])], atol=1e-14
        )


def test_default_perturbation_is_heavier_link2_with_friction(arm):
    """The model.toml default: m1 × 1.1, m2 × 1.2, friction −0.5 q̇ − 0.2 tanh(q̇/ε)."""
    default = arm.default_perturbation
    assert default is not None and default.name == "heavier_link2_with_friction"
    plant = arm.perturbed(default)
    rng = np.random.default_rng(4)
    for q, v in random_states(arm, rng, 100):
        mass, coriolis, gravity = eq49(q, v, m1=1.1 * M1, m2=1.2 * M2)
        np.testing.assert_allclose(plant.mass_matrix(q), mass, rtol=0, atol=1e-10)
        np.testing.assert_allclose(plant.coriolis_matrix(q, v), coriolis, rtol=0, atol=1e-10)
        np.testing.assert_allclose(plant.gravity(q), gravity, rtol=0, atol=1e-10)
        friction = -0.5 * v - 0.2 * np.tanh(v / 0.01)
        np.testing.assert_allclose(plant.friction_torque(v), friction, rtol=0, atol=1e-15)
        tau = rng.uniform(-20.0, 20.0, 2)
        expected = np.linalg.solve(mass, tau + friction - coriolis @ v - gravity)
        # ABA vs a dense solve of a well-conditioned 2x2 system: rounding only.
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), expected, rtol=0, atol=1e-11)


def test_payload_at_tip_and_com_offset_match_eq49(arm):
    """A tip payload Δm equals m2 + Δm; a com shift δ along link 2 equals l2 + δ in Eq. 49."""
    payload = arm.perturbed(payload_mass=0.7)
    shifted = arm.perturbed(com_offset={"link2": [0.1, 0.0, 0.0]})
    armature = arm.perturbed(armature_scale=[1.0, 1.5])
    rng = np.random.default_rng(5)
    for q, v in random_states(arm, rng, 50):
        mass, coriolis, gravity = eq49(q, v, m2=M2 + 0.7)
        np.testing.assert_allclose(payload.mass_matrix(q), mass, atol=1e-10)
        np.testing.assert_allclose(payload.coriolis_matrix(q, v), coriolis, atol=1e-10)
        np.testing.assert_allclose(payload.gravity(q), gravity, atol=1e-10)
        mass, coriolis, gravity = eq49(q, v, l2=L2 + 0.1)  # l2 enters Eq. 49 only via m2
        np.testing.assert_allclose(shifted.mass_matrix(q), mass, atol=1e-10)
        np.testing.assert_allclose(shifted.gravity(q), gravity, atol=1e-10)
        np.testing.assert_allclose(armature.mass_matrix(q), eq49(q, v, j2=7.5)[0], atol=1e-10)


# ---------------------------------------------------------------------------------------------
# Identities on example-robot-data robots
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_mass_matrix_symmetric_positive_definite(name, request):
    """M(q) is symmetric positive definite on random configurations."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(6)
    for q, _ in random_states(robot, rng, 50):
        mass = robot.mass_matrix(q)
        np.testing.assert_array_equal(mass, mass.T)
        assert np.linalg.eigvalsh(mass)[0] > 0.0


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_mdot_minus_2c_is_skew_symmetric(name, request):
    """Ṁ − 2C is skew-symmetric, Ṁ by central finite differences along q̇."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(7)
    step = 1e-6  # [s] central difference: truncation O(step²) ~ 1e-12, rounding ~ 1e-16/step
    for q, v in random_states(robot, rng, 20):
        mdot = (
            robot.mass_matrix(robot.integrate(q, v, step))
            - robot.mass_matrix(robot.integrate(q, v, -step))
        ) / (2 * step)
        skew = mdot - 2.0 * robot.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(mdot).max())
        # Rounding of M (~1e-16·|M|, |M| ≤ 10) divided by 2·step dominates: ~1e-9.
        assert np.abs(skew + skew.T).max() < 1e-7 * scale


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_equation_of_motion_equals_rnea(name, request):
    """M q̈ + C q̇ + G equals RNEA(q, q̇, q̈), and forward dynamics inverts it."""
    robot = request.getfixturevalue(name)
    plant = robot.perturbed()
    rng = np.random.default_rng(8)
    for q, v in random_states(robot, rng, 50):
        a = rng.uniform(-5.0, 5.0, robot.nv)
        lhs = robot.mass_matrix(q) @ a + robot.coriolis_matrix(q, v) @ v + robot.gravity(q)
        tau = robot.rnea(q, v, a)
        # Torques are O(100) N·m; the two algorithms round differently at ~1e-13 relative.
        np.testing.assert_allclose(lhs, tau, rtol=0, atol=1e-10)
        np.testing.assert_allclose(
            robot.nonlinear_effects(q, v), robot.rnea(q, v, 0 * a), atol=1e-10
        )
        terms = robot.terms(q, v)
        np.testing.assert_allclose(terms.h @ terms.h_inv, np.eye(robot.nv), atol=1e-9)
        np.testing.assert_allclose(terms.g + terms.h @ tau, a, atol=1e-8)  # κ(M) ≲ 1e4
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), a, atol=1e-8)


def test_panda_fingers_are_locked(panda):
    """Panda loads with the fingers locked (by name, and by default): 7 arm joints."""
    assert panda.nv == 7
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert load_robot("panda").joint_names == panda.joint_names
    # The locked fingers' mass moved onto joint 7: same total mass as the model with the
    # first finger free (the second one mimics it: a <mimic> joint cannot be controlled).
    full = load_robot("panda", lock=["panda_finger_joint2"])
    assert full.nv == 8
    total = sum(i.mass for i in panda.model.inertias)
    assert total == pytest.approx(sum(i.mass for i in full.model.inertias), rel=1e-12)
    assert len(panda.visual_model.geometryObjects) == len(full.visual_model.geometryObjects)


def test_ur5_limits_come_from_urdf(ur5):
    """UR5 position, velocity and effort limits are those of its URDF."""
    lower, upper = ur5.position_limits
    np.testing.assert_allclose(upper[2], np.pi)
    np.testing.assert_allclose(ur5.effort_limit, [150, 150, 150, 28, 28, 28])
    np.testing.assert_allclose(ur5.velocity_limit, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert ur5.end_effector_frame == "tool0"


# ---------------------------------------------------------------------------------------------
# Lumped disturbance (Eq. 2, Example 2)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["two_link_arm", "ur5"])
def test_true_acceleration_is_g_plus_h_tau_plus_lumped_disturbance(name, arm, ur5):
    """q̈_true = g(x) + h(x)τ + D_a with D_a = M0⁻¹(τ_d + τ_f − ΔM q̈ − ΔC q̇ − ΔG)."""
    robot = arm if name == "two_link_arm" else ur5
    plant = robot.perturbed(
        mass_scale=1.2, random_percent=10.0, seed=3, viscous_friction=0.5, coulomb_friction=0.2
    )
    rng = np.random.default_rng(9)
    for q, v in random_states(robot, rng, 30):
        tau = rng.uniform(-10.0, 10.0, robot.nv)
        tau_d = rng.uniform(-5.0, 5.0, robot.nv)
        a_true = plant.forward_dynamics(q, v, tau + tau_d)
        d_a = plant.lumped_disturbance(robot, q, v, tau, tau_d)
        terms = robot.terms(q, v)
        # Independent formula of Example 2, friction added to the ΔZ part.
        delta_m = plant.mass_matrix(q) - robot.mass_matrix(q)
        delta_c = plant.coriolis_matrix(q, v) - robot.coriolis_matrix(q, v)
        delta_g = plant.gravity(q) - robot.gravity(q)
        rhs = tau_d + plant.friction_torque(v) - delta_m @ a_true - delta_c @ v - delta_g
        # Accelerations up to ~1e3 rad/s² on the UR5 wrist; κ(M0) ≲ 1e4 on these states.
        np.testing.assert_allclose(d_a, np.linalg.solve(robot.mass_matrix(q), rhs), atol=1e-7)
        np.testing.assert_allclose(a_true, terms.g + terms.h @ tau + d_a, atol=1e-7)


def test_identity_perturbation_has_zero_lumped_disturbance_without_tau_d(arm):
    """With no model error and τ_d = 0, D_a = 0."""
    plant = arm.perturbed()
    assert plant.perturbation.is_identity
    rng = np.random.default_rng(10)
    for q, v in random_states(arm, rng, 20):
        tau = rng.uniform(-10.0, 10.0, 2)
        d_a = plant.lumped_disturbance(arm, q, v, tau, np.zeros(2))
        np.testing.assert_allclose(d_a, 0.0, atol=1e-12)  # rounding of ABA vs Cholesky


# ---------------------------------------------------------------------------------------------
# Perturbations: independence, reproducibility, physicality
# ---------------------------------------------------------------------------------------------


def test_perturbing_never_changes_the_nominal(ur5):
    """A strong perturbation leaves the nominal inertias, armature and dynamics unchanged."""
    q = np.linspace(-1.0, 1.0, 6)
    mass_before = ur5.mass_matrix(q)
    inertias_before = [i.toDynamicParameters().copy() for i in ur5.model.inertias]
    armature_before = ur5.model.armature.copy()
    plant = ur5.perturbed(
        mass_scale=2.0,
        inertia_scale={"wrist_1_link": 3.0},
        com_offset={"forearm_link": [0.0, 0.1, 0.0]},
        payload_mass=2.0,
        armature_scale=2.0,
        random_percent=30.0,
        seed=1,
    )
    assert isinstance(plant, PerturbedRobot)
    assert not np.allclose(plant.mass_matrix(q), mass_before)
    np.testing.assert_array_equal(ur5.mass_matrix(q), mass_before)
    for inertia, before in zip(ur5.model.inertias, inertias_before, strict=True):
        np.testing.assert_array_equal(inertia.toDynamicParameters(), before)
    np.testing.assert_array_equal(ur5.model.armature, armature_before)


def test_same_seed_same_plant_different_seed_differs(ur5):
    """random_percent with one seed gives one plant; another seed gives another."""
    q = np.array([0.1, -0.7, 1.2, 0.3, -0.4, 0.9])
    first = ur5.perturbed(random_percent=20.0, seed=11).mass_matrix(q)
    again = ur5.perturbed(random_percent=20.0, seed=11).mass_matrix(q)
    other = ur5.perturbed(random_percent=20.0, seed=12).mass_matrix(q)
    np.testing.assert_array_equal(first, again)
    assert np.abs(first - other).max() > 1e-3


def test_random_perturbation_stays_physical_and_within_bounds(mixed):
    """Every perturbed link mass is within ±x %, and every link inertia stays physical."""
    nominal = {name: mixed._links[name].inertia for name in mixed.link_names}
    for seed in range(20):
        plant = mixed.perturbed(random_percent=40.0, seed=seed)
        # Each joint's inertia is the sum of its links: check through total mass per joint.
        for joint_id in range(1, plant.model.njoints):
            links = [n for n in mixed.link_names if mixed._links[n].joint_id == joint_id]
            nominal_mass = sum(nominal[n].mass for n in links)
            mass = plant.model.inertias[joint_id].mass
            assert 0.6 * nominal_mass - 1e-12 <= mass <= 1.4 * nominal_mass + 1e-12
            moments = np.linalg.eigvalsh(plant.model.inertias[joint_id].inertia)
            assert moments[0] >= -1e-12 and moments[2] <= moments[0] + moments[1] + 1e-12


def test_mass_scale_on_fixed_jointed_link(mixed):
    """Scaling the tool link (attached by a fixed joint) changes only its share of the inertia."""
    tool = mixed._links["tool"]
    assert tool.inertia.mass == pytest.approx(0.2)
    np.testing.assert_allclose(tool.inertia.lever, [0.02, 0.0, 0.0], atol=1e-15)
    carriage = mixed._links["carriage"]
    assert carriage.inertia.mass == pytest.approx(0.5)
    # The carriage <inertial> origin has rpy = (0.1, 0.2, 0.3): its lever is still (0.05, 0, 0).
    np.testing.assert_allclose(carriage.inertia.lever, [0.05, 0.0, 0.0], atol=1e-15)
    plant = mixed.perturbed(mass_scale={"tool": 2.0})
    joint = tool.joint_id
    # Joint 3 carries carriage (0.5 kg at x = 0.05) and tool (0.2 kg at x = 0.12 in the joint).
    assert plant.model.inertias[joint].mass == pytest.approx(0.9, rel=1e-14)
    np.testing.assert_allclose(
        plant.model.inertias[joint].lever, [(0.5 * 0.05 + 0.4 * 0.12) / 0.9, 0.0, 0.0], atol=1e-14
    )


def test_link_inertias_survive_locking(mixed):
    """After locking, each link keeps its own URDF inertia and the joint sums are unchanged."""
    reduced = load_robot(MIXED_URDF, joints=["spin"])
    assert set(reduced.link_names) == {"turret", "arm", "carriage", "tool"}
    for name in reduced.link_names:
        ours, full = reduced._links[name].inertia, mixed._links[name].inertia
        np.testing.assert_allclose(
            ours.toDynamicParameters(), full.toDynamicParameters(), atol=1e-14
        )
    total = sum(
        (
            link.placement.act(link.inertia).toDynamicParameters()
            for link in reduced._links.values()
        ),
        np.zeros(10),
    )
    np.testing.assert_allclose(total, reduced.model.inertias[1].toDynamicParameters(), atol=1e-14)
    # Doubling every mass through the per-link path doubles the joint's mass exactly.
    plant = reduced.perturbed(mass_scale={name: 2.0 for name in reduced.link_names})
    assert plant.model.inertias[1].mass == pytest.approx(2 * 3.9, rel=1e-14)


def test_perturbation_from_dict_and_named(arm):
    """from_dict builds the same object as the constructor; robots resolve perturbation names."""
    made = Perturbation.from_dict({"mass_scale": {"link2": 1.2}, "viscous_friction": [0.1, 0.2]})
    assert made == Perturbation(mass_scale={"link2": 1.2}, viscous_friction=(0.1, 0.2))
    assert Perturbation.from_dict(made.to_dict()) == made
    assert hash(Perturbation.from_dict(made.to_dict())) == hash(made)
    assert arm.perturbed("nominal").perturbation.is_identity
    plant = arm.perturbed("heavier_link2_with_friction", coulomb_friction=0.0)
    np.testing.assert_array_equal(plant.coulomb_friction, [0.0, 0.0])
    np.testing.assert_array_equal(plant.viscous_friction, [0.5, 0.5])


def test_friction_rate_and_rk4_at_1ms(arm, panda):
    """friction_rate is the top eigenvalue of M⁻¹D; RK4 at 1 ms is stable and accurate below it."""
    plant = arm.perturbed(arm.default_perturbation)
    q = np.array([0.3, -0.2])
    damping = np.diag([0.5 + 0.2 / 0.01] * 2)
    expected = np.linalg.eigvals(np.linalg.solve(plant.mass_matrix(q), damping)).real.max()
    assert plant.friction_rate(q) == pytest.approx(expected, rel=1e-12)
    assert plant.friction_rate(q) * 1e-3 < 0.01  # far inside RK4's 2.78
    # The default ε keeps the Panda's wrist inside RK4's limit at 1 ms too.
    stiff = panda.perturbed(viscous_friction=0.5, coulomb_friction=0.2)
    rng = np.random.default_rng(13)
    worst = max(stiff.friction_rate(q) for q, _ in random_states(panda, rng, 50))
    assert worst * 1e-3 < 2.78
    assert arm.perturbed(coulomb_friction=0.2, coulomb_smoothing=0.0).friction_rate(q) == np.inf

    def rk4(step: float, duration: float = 1.0) -> np.ndarray:
        x = np.array([0.3, -0.2, 0.0, 0.0])

        def f(x: np.ndarray) -> np.ndarray:
            return np.concatenate([x[2:], plant.forward_dynamics(x[:2], x[2:], np.zeros(2))])

        for _ in range(round(duration / step)):
            k1 = f(x)
            k2 = f(x + step / 2 * k1)
            k3 = f(x + step / 2 * k2)
            k4 = f(x + step * k3)
            x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    # RK4 error ∝ step⁴: 1 ms against 0.25 ms agree to ~1e-10 when friction is not stiff.
    assert np.abs(rk4(1e-3) - rk4(2.5e-4)).max() < 1e-8


def test_exact_sign_coulomb_when_smoothing_is_zero(arm):
    """coulomb_smoothing = 0 gives τ_f = −c·sign(q̇)."""
    plant = arm.perturbed(coulomb_friction=[0.2, 0.3], coulomb_smoothing=0.0)
    np.testing.assert_array_equal(plant.friction_torque(np.array([1e-9, -2.0])), [-0.2, 0.3])


# ---------------------------------------------------------------------------------------------
# Coordinates, continuous joints, locking, meshes
# ---------------------------------------------------------------------------------------------


def test_mixed_arm_loads_with_package_mesh(mixed):
    """The test URDF loads: continuous + revolute + prismatic joints, package:// mesh resolved."""
    assert mixed.joint_names == ("spin", "shoulder", "slide")
    assert (mixed.nv, mixed.nq) == (3, 4)
    meshes = [g.meshPath for g in mixed.visual_model.geometryObjects if g.meshPath.endswith(".stl")]
    assert len(meshes) == 2 and all(Path(m).is_file() for m in meshes)
    lower, upper = mixed.position_limits
    np.testing.assert_array_equal(lower, [-np.inf, -2.0, 0.0])
    np.testing.assert_array_equal(upper, [np.inf, 2.0, 0.3])
    np.testing.assert_array_equal(mixed.effort_limit, [np.inf, 40.0, 100.0])
    assert mixed.end_effector_frame == "tool"


def test_integrate_equals_pin_integrate_with_continuous_joint(mixed):
    """configuration(integrate(q, v, dt)) = pin.integrate(configuration(q), v·dt)."""
    rng = np.random.default_rng(12)
    for _ in range(100):
        q = rng.uniform(-4.0, 4.0, 3)  # beyond ±π: unwrapped angle on the continuous joint
        v = rng.uniform(-10.0, 10.0, 3)
        dt = rng.uniform(0.0, 0.5)
        ours = mixed.configuration(mixed.integrate(q, v, dt))
        theirs = pin.integrate(mixed.model, mixed.configuration(q), v * dt)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-14)
        # Back to coordinates: the continuous angle comes back wrapped to (−π, π].
        back = mixed.joint_coordinates(mixed.configuration(q))
        np.testing.assert_allclose(np.angle(np.exp(1j * (back[0] - q[0]))), 0.0, atol=1e-14)
        np.testing.assert_allclose(back[1:], q[1:], atol=0)
    np.testing.assert_array_equal(mixed.neutral(), np.zeros(3))


def test_locked_joint_fixes_it_at_its_configuration(mixed):
    """joints=["spin"] with the shoulder locked at 0.6 rad gives M_11 of the full model there."""
    reduced = load_robot(MIXED_URDF, joints=["spin"], locked_configuration={"shoulder": 0.6})
    assert reduced.joint_names == ("spin",)
    for spin in (0.0, 1.0, -2.5):
        full = mixed.mass_matrix(np.array([spin, 0.6, 0.0]))
        np.testing.assert_allclose(reduced.mass_matrix(np.array([spin])), full[:1, :1], atol=1e-14)
    locked = load_robot(MIXED_URDF, lock=["slide"], locked_configuration={"slide": 0.2})
    q = np.array([0.3, -0.4])
    np.testing.assert_allclose(
        locked.gravity(q), mixed.gravity(np.array([0.3, -0.4, 0.2]))[:2], atol=1e-13
    )


def test_robot_folder_path_and_env_var(tmp_path, monkeypatch):
    """A robot folder is found by path and, through FTSMC_PIN_ROBOTS, by name."""
    folder = tmp_path / "robots" / "my_arm"
    shutil.copytree(DATA / "mixed_arm", folder)
    (folder / "urdf" / "mixed_arm.urdf").rename(folder / "my_arm.urdf")
    shutil.rmtree(folder / "urdf")
    # The mesh is package://mixed_arm/...: name the package folder explicitly.
    (tmp_path / "pkgs").mkdir()
    shutil.copytree(DATA / "mixed_arm", tmp_path / "pkgs" / "mixed_arm")
    by_urdf = load_robot(folder / "my_arm.urdf", package_dirs=[tmp_path / "pkgs"])
    assert by_urdf.nv == 3 and by_urdf.package_dirs == ((tmp_path / "pkgs").resolve(),)
    shutil.copytree(DATA / "mixed_arm" / "meshes", tmp_path / "robots" / "mixed_arm" / "meshes")
    assert load_robot(folder).name == "my_arm"
    monkeypatch.setenv("FTSMC_PIN_ROBOTS", str(tmp_path / "robots"))
    assert load_robot("my_arm").joint_names == ("spin", "shoulder", "slide")


# ---------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------


URDF_HEAD = '<?xml version="1.0"?>\n<robot name="bad">\n<link name="base"/>\n'


def write(tmp_path: Path, body: str, name: str = "bad.urdf") -> Path:
    path = tmp_path / name
    path.write_text(URDF_HEAD + body + "</robot>\n")
    return path


def test_missing_file_and_unknown_name_raise_robot_not_found(tmp_path):
    """A missing .urdf and an unknown robot name raise RobotNotFound listing valid names."""
    with pytest.raises(RobotNotFound, match="not found"):
        load_robot(tmp_path / "nothing.urdf")
    with pytest.raises(RobotNotFound, match=r"Valid names: .*two_link_arm.*ur5"):
        load_robot("no_such_robot")


def test_malformed_urdf_raises_urdf_error(tmp_path):
    """Broken XML and a non-URDF root raise UrdfError."""
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(UrdfError, match="malformed URDF"):
        load_robot(broken)
    other = tmp_path / "other.urdf"
    other.write_text("<sdf/>")
    with pytest.raises(UrdfError, match="root element is <sdf>"):
        load_robot(other)
    empty = tmp_path / "empty_folder"
    empty.mkdir()
    with pytest.raises(UrdfError, match="exactly one .urdf"):
        load_robot(empty)


def test_unsupported_joints_raise(tmp_path):
    """A floating or planar joint raises UnsupportedJoint (a UrdfError) naming it."""
    floating = write(
        tmp_path,
        '<joint name="float" type="floating"><parent link="base"/><child link="b"/></joint>\n'
        '<link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>\n',
    )
    with pytest.raises(
        UnsupportedJoint, match=r"'float' is a JointModelFreeFlyer \(a floating base"
    ):
        load_robot(floating)
    planar = write(
        tmp_path,
        '<joint name="plane" type="planar"><parent link="base"/><child link="b"/>'
        '<axis xyz="0 0 1"/></joint>\n'
        '<link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>\n',
        "planar.urdf",
    )
    with pytest.raises(UrdfError, match="'plane' is a JointModelPlanar"):
        load_robot(planar)


def test_missing_mesh_and_package_folder_raise_mesh_not_found(tmp_path):
    """An unresolvable mesh or a package folder that does not exist raise MeshNotFound."""
    missing = write(
        tmp_path,
        '<link name="m"><visual><geometry><mesh filename="package://nopkg/x.stl"/></geometry>'
        "</visual></link>\n"
        '<joint name="j" type="fixed"><parent link="base"/><child link="m"/></joint>\n',
    )
    with pytest.raises(MeshNotFound, match="nopkg/x.stl"):
        load_robot(missing)
    with pytest.raises(MeshNotFound, match="package folder"):
        load_robot(MIXED_URDF, package_dirs=[tmp_path / "does_not_exist"])
    with pytest.raises(MeshNotFound, match="mixed_arm/meshes/tetrahedron.stl"):
        load_robot(MIXED_URDF, package_dirs=[tmp_path])


def test_unknown_joint_raises_joint_not_found():
    """An unknown name in joints, lock or locked_configuration raises JointNotFound."""
    with pytest.raises(JointNotFound, match=r"'elbow' not found.*spin, shoulder, slide"):
        load_robot(MIXED_URDF, joints=["elbow"])
    with pytest.raises(JointNotFound, match="'wrist'"):
        load_robot(MIXED_URDF, lock=["wrist"])
    with pytest.raises(JointNotFound, match="'knee'"):
        load_robot(MIXED_URDF, lock=["slide"], locked_configuration={"knee": 0.1})
    with pytest.raises(ValueError, match="not locked"):
        load_robot(MIXED_URDF, locked_configuration={"slide": 0.1})
    with pytest.raises(ValueError, match="both selected"):
        load_robot(MIXED_URDF, joints=["spin"], lock=["spin"])


def test_bad_state_raises_state_error(arm):
    """Wrong-length, NaN or non-numeric states raise StateError."""
    with pytest.raises(StateError, match=r"q must have shape \(2,\)"):
        arm.mass_matrix(np.zeros(3))
    with pytest.raises(StateError, match="v must be finite"):
        arm.terms(np.zeros(2), np.array([0.0, np.nan]))
    with pytest.raises(StateError, match="tau must have shape"):
        arm.perturbed().forward_dynamics(np.zeros(2), np.zeros(2), np.zeros(1))
    with pytest.raises(StateError, match="numeric vector"):
        arm.gravity(["a", "b"])
    with pytest.raises(StateError, match="q_pin must have shape"):
        arm.joint_coordinates(np.zeros(2))


def test_unknown_frame_raises_frame_not_found(arm):
    """frame_position of an unknown frame lists the model's frames."""
    with pytest.raises(FrameNotFound, match=r"'hand' not found.*end_effector"):
        arm.frame_position(np.zeros(2), "hand")


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"mass_scale": 0.0}, "must be > 0"),
        ({"mass_scale": {"link2": -1.0}}, "must be > 0"),
        ({"inertia_scale": -2.0}, "must be > 0"),
        ({"payload_mass": -1.0}, "payload_mass"),
        ({"viscous_friction": -0.1}, "viscous_friction"),
        ({"coulomb_friction": [0.1, -0.1]}, r"coulomb_friction\[1\]"),
        ({"random_percent": 100.0}, r"\[0, 100\)"),
        ({"seed": -1}, "seed"),
        ({"com_offset": {"link1": [0.0, 0.0]}}, r"\[x, y, z\]"),
        ({"mass_scale": float("nan")}, "finite"),
    ],
)
def test_non_physical_perturbation_raises(fields, match):
    """Non-positive scales, negative friction or payload, bad random settings are rejected."""
    with pytest.raises(PerturbationError, match=match):
        Perturbation(**fields)


def test_perturbation_names_are_checked_against_the_robot(arm):
    """Unknown links, frames, fields or per-joint lengths raise PerturbationError."""
    with pytest.raises(PerturbationError, match=r"unknown link\(s\) link3.*link1, link2"):
        arm.perturbed(mass_scale={"link3": 1.1})
    with pytest.raises(PerturbationError, match=r"com_offset: unknown link\(s\) base_link"):
        arm.perturbed(com_offset={"base_link": [0, 0, 0.1]})
    with pytest.raises(PerturbationError, match="payload_frame 'hand' not found"):
        arm.perturbed(payload_mass=1.0, payload_frame="hand")
    with pytest.raises(PerturbationError, match="fixed base"):
        arm.perturbed(payload_mass=1.0, payload_frame="base_link")
    with pytest.raises(PerturbationError, match="has no mass"):
        arm.perturbed(mass_scale={"end_effector": 2.0})
    with pytest.raises(PerturbationError, match="3 entries but the robot has 2 joints"):
        arm.perturbed(viscous_friction=[0.1, 0.2, 0.3])
    with pytest.raises(PerturbationError, match=r"unknown perturbation key\(s\) .mass."):
        arm.perturbed(mass=2.0)
    with pytest.raises(PerturbationError, match="no perturbation named 'heavy'"):
        arm.perturbed("heavy")
    with pytest.raises(PerturbationError, match=r"unknown perturbation key\(s\) 'masses'"):
        Perturbation.from_dict({"masses": 2.0})


def test_non_physical_link_inertia_is_rejected(tmp_path):
    """A link inertia violating the triangle inequality is the URDF's error, raised at load and
    naming the link (it used to surface as a perturbation error)."""
    urdf = write(
        tmp_path,
        '<joint name="j" type="revolute"><parent link="base"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n'
        '<link name="b"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/></inertial></link>\n',
    )
    with pytest.raises(NonPhysicalInertia, match="link 'b'.*triangle inequality"):
        load_robot(urdf)


def test_bad_model_toml_raises(tmp_path):
    """Unknown keys, a wrong armature length and an unknown default raise ModelConfigError."""
    folder = tmp_path / "arm"
    shutil.copytree(Path(__file__).parents[1] / "robots" / "two_link_arm", folder)
    toml = folder / "model.toml"
    text = toml.read_text()
    toml.write_text("colour = 'red'\n" + text)
    with pytest.raises(ModelConfigError, match=r"unknown key\(s\) 'colour' in .*model.toml"):
        load_robot(folder)
    toml.write_text(text.replace("armature = [5.0, 5.0]", "armature = [5.0]"))
    with pytest.raises(ModelConfigError, match="armature has 1 values"):
        load_robot(folder)
    toml.write_text(
        text.replace('default_perturbation = "heavier', 'default_perturbation = "lighter')
    )
    with pytest.raises(ModelConfigError, match="default_perturbation 'lighter"):
        load_robot(folder)
    toml.write_text(text.replace("viscous_friction = 0.5     #", "viscous = 0.5     #", 1))
    with pytest.raises(
        ModelConfigError,
        match=r"unknown perturbation key\(s\) 'viscous' \(did you mean 'viscous_friction'\?\)",
    ):
        load_robot(folder)


# ---------------------------------------------------------------------------------------------
# Issue 14: every bad robot input gets its named error


def one_joint(mass: str = "1", ixx: str = "0.01", effort: str = "1", joint_type="revolute"):
    return (
        f'<joint name="j" type="{joint_type}"><parent link="base"/><child link="b"/>'
        f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="{effort}" velocity="1"/>'
        f'</joint>\n<link name="b"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
        "</link>\n"
    )


def test_negative_link_mass_is_refused_at_load(tmp_path):
    """A negative mass used to load (and 'diverge' at t = 0): now a UrdfError naming the link."""
    with pytest.raises(UrdfError, match=r"link 'b' has mass -1 kg.*must be >= 0 kg"):
        load_robot(write(tmp_path, one_joint(mass="-1")))


def test_negative_inertia_is_refused_at_load(tmp_path):
    """A negative principal moment used to raise Pinocchio's RuntimeError: now a UrdfError."""
    with pytest.raises(UrdfError, match=r"link 'b'.*principal moments -0\.01.*must be >= 0"):
        load_robot(write(tmp_path, one_joint(ixx="-0.01")))


def test_urdf_parse_error_carries_urdfdoms_message(tmp_path, capfd):
    """An unknown joint type: the message says what urdfdom found, not only 'not valid'."""
    with pytest.raises(UrdfError, match=r"urdfdom says: Joint \[j\] has no known type"):
        load_robot(write(tmp_path, one_joint(joint_type="revolutex")))
    assert "has no known type" not in capfd.readouterr().err  # captured, not printed


def test_sdf_only_example_robot_is_named():
    """cassie is described only in SDF: a clear UnsupportedRobot, not an ImportError."""
    from ftsmc_pin.robot import UnsupportedRobot

    with pytest.raises(UnsupportedRobot, match=r"'cassie' is described only in SDF"):
        load_robot("cassie")


def test_bare_name_prefers_the_named_robot_over_a_local_folder(tmp_path, monkeypatch, capsys):
    """A folder ./two_link_arm (or ./ur5) in the current folder no longer hides the named
    robot; a note says how each was read, and ./NAME reaches the local folder."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "two_link_arm").mkdir()
    robot = load_robot("two_link_arm")
    assert robot.nv == 2 and robot.urdf_path.parent.parent.name == "robots"
    note = capsys.readouterr().err
    assert "read as the robots/ folder" in note and "./two_link_arm" in note
    with pytest.raises(UrdfError, match="exactly one .urdf"):
        load_robot("./two_link_arm")  # the local (empty) folder, as asked
    (tmp_path / "ur5").mkdir()
    assert load_robot("ur5").nv == 6
    assert "read as the example-robot-data robot ur5" in capsys.readouterr().err


def test_effort_zero_is_refused_instead_of_dropping_every_limit(tmp_path):
    """A joint with effort 0 made --robot silently drop every joint's torque limit."""
    from ftsmc_pin.errors import ScenarioError
    from ftsmc_pin.scenario import prepare, robot_scenario

    two = one_joint() + (
        '<joint name="j2" type="revolute"><parent link="b"/><child link="c"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>\n'
        '<link name="c"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>\n'
    )
    sc = robot_scenario(str(write(tmp_path, two, "two.urdf")), duration=0.1)
    with pytest.raises(ScenarioError, match=r"joint\(s\) j2 an effort limit of 0"):
        prepare(sc)


# ---------------------------------------------------------------------------------------------
# A source read once per process
# ---------------------------------------------------------------------------------------------


def test_a_source_loaded_again_gives_its_own_models(tmp_path):
    """The second load of a URDF reads nothing again, yet gives a robot of its own: changing
    its model (armature, a link's mass) leaves the first robot's dynamics as they were, and a
    repaired load does not make the next plain load take the repaired inertia."""
    first = load_robot(MIXED_URDF)
    q = np.full(first.nv, 0.3)
    before = first.mass_matrix(q).copy()
    second = load_robot(MIXED_URDF)
    assert second.model is not first.model
    assert np.array_equal(second.mass_matrix(q), before)
    second.model.armature[:] = 1.0
    second.model.inertias[1].mass = 10.0 * second.model.inertias[1].mass
    assert np.array_equal(first.mass_matrix(q), before)
    assert np.array_equal(load_robot(MIXED_URDF).mass_matrix(q), before)
    from test_urdf_data import arm

    bad = tmp_path / "bad.urdf"
    bad.write_text(arm(inertia2="0.01 0.01 0.03"))
    assert load_robot(bad, repair_inertia=True).inertia_repairs
    with pytest.raises(NonPhysicalInertia):
        load_robot(bad)


def test_an_edited_urdf_is_read_again(tmp_path):
    """A URDF file changed on disk since its last load (another size or modification time) is
    read again: the new link mass is the one the robot gets."""
    from test_urdf_data import arm

    path = tmp_path / "arm.urdf"
    path.write_text(arm(mass2="1"))
    light = load_robot(path)
    path.write_text(arm(mass2="3"))  # the same size: the modification time tells
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    heavy = load_robot(path)
    masses = [float(i.mass) for i in light.model.inertias[1:]]
    assert [float(i.mass) for i in heavy.model.inertias[1:]] != masses
