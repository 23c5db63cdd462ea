"""An MJCF file as a robot (ftsmc_pin.robot.mjcf): MuJoCo's compilation turned into the
Pinocchio model, the load-time cross-check, the readings and refusals, and the round trip
URDF -> MuJoCo -> MJCF -> robot."""

from __future__ import annotations

import contextlib
import io
import math
import shutil
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from ftsmc_pin.errors import MjcfMismatch, NonPhysicalInertia, UnsupportedJoint, UrdfError
from ftsmc_pin.robot import load_robot
from ftsmc_pin.robot.mjcf import (
    FRICTION_PERTURBATION,
    MjcfRobot,
    compile_mjcf,
    cross_check,
    pinocchio_model,
)

DATA = Path(__file__).parent / "data"
ARM = DATA / "mjcf_arm.xml"
ROBOTS = Path(__file__).resolve().parents[1] / "robots"
TWO_LINK_XML = ROBOTS / "two_link_arm" / "two_link_arm.xml"
DENSITY = 1000.0  # kg/m^3, the density of tests/data/mjcf_arm.xml


def _capsule(radius, length):
    return DENSITY * (math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3)


def _sphere(radius):
    return DENSITY * 4.0 / 3.0 * math.pi * radius**3


def _write(tmp_path, body, actuators="", compiler=""):
    path = tmp_path / "model.xml"
    path.write_text(
        f"<mujoco>{compiler}<worldbody>{body}</worldbody><actuator>{actuators}</actuator></mujoco>"
    )
    return path


LINK = '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'


@pytest.fixture(scope="module")
def arm():
    return load_robot(ARM)


def test_masses_from_geoms_are_the_closed_forms(arm):
    """inertiafromgeom: each link's mass is density x volume of its capsules and spheres
    (closed forms; MuJoCo computes the same volumes in double precision: 1e-12 relative)."""
    expected = {
        "upper": _capsule(0.03, 0.4),
        "fore": _capsule(0.025, 0.3) + _sphere(0.04),
        "slider": _sphere(0.03),
    }
    masses = {name: float(link.inertia.mass) for name, link in arm._links.items()}
    assert set(masses) == set(expected)
    for name, mass in expected.items():
        assert masses[name] == pytest.approx(mass, rel=1e-12)


def test_degrees_defaults_slide_gear_and_free_object(arm):
    """angle="degree" ranges in rad; the default class's armature and damping; the slide
    joint prismatic in metres; gear 2 x ctrlrange 50; two actuators summed; the free object
    left out with a reading."""
    assert isinstance(arm, MjcfRobot)
    assert arm.joint_names == ("shoulder", "elbow", "extend")
    lower, upper = arm.position_limits
    np.testing.assert_allclose(lower, [-math.pi / 2, -5 * math.pi / 6, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(upper, [2 * math.pi / 3, 5 * math.pi / 6, 0.1], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(arm.model.armature, [0.1, 0.1, 0.01])
    assert arm.model.joints[3].shortname() == "JointModelPrismaticUnaligned"
    np.testing.assert_array_equal(arm.effort_limit, [100.0, 30.0, 30.0])
    friction = arm.perturbations[FRICTION_PERTURBATION]
    assert arm.default_perturbation is friction
    assert friction.viscous_friction == (0.3, 0.3, 0.0)
    text = "\n".join(arm.readings)
    assert "'loose_ball' (a free object) is not part of the robot" in text
    assert "'extend' is driven by 2 actuators (m_extend_a, m_extend_b)" in text


def test_dynamics_and_kinematics_equal_mujocos(arm):
    """At random states: M(q), the bias forces and the site 'tip' of the robot equal MuJoCo's
    own (mj_fullM, qfrc_bias, site_xpos) within 1e-12 relative: the same rigid bodies (the
    joint ref, the anchor off the body origin and the Euler angles included)."""
    mj = mujoco.MjModel.from_xml_path(str(ARM))
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(3)
    adr = [int(mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n)])
           for n in arm.joint_names]  # fmt: skip
    dof = [int(mj.jnt_dofadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n)])
           for n in arm.joint_names]  # fmt: skip
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, 3) * [1.5, 2.5, 0.1]
        v = rng.uniform(-1.0, 1.0, 3)
        mujoco.mj_resetData(mj, data)
        data.qpos[adr], data.qvel[dof] = q, v
        mujoco.mj_forward(mj, data)
        full = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, data, full)
        mass = arm.mass_matrix(q)
        np.testing.assert_allclose(
            mass, full[np.ix_(dof, dof)], rtol=0, atol=1e-12 * abs(mass).max()
        )
        bias = arm.nonlinear_effects(q, v)
        np.testing.assert_allclose(bias, data.qfrc_bias[dof], rtol=0, atol=1e-12 * abs(bias).max())
        site = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, "tip")
        np.testing.assert_allclose(arm.frame_position(q, "tip"), data.site_xpos[site], atol=1e-13)


def test_lock_and_model_toml(tmp_path):
    """--lock removes a joint of an MJCF robot; a folder holding one MJCF and a model.toml
    reads both (its default perturbation wins over the file's friction)."""
    locked = load_robot(ARM, lock=["extend"])
    assert locked.joint_names == ("shoulder", "elbow")
    assert locked.mjcf_joint_names == ("shoulder", "elbow", "extend")
    folder = tmp_path / "two_link_mjcf"
    folder.mkdir()
    shutil.copy(TWO_LINK_XML, folder)
    shutil.copy(ROBOTS / "two_link_arm" / "model.toml", folder)
    robot = load_robot(folder)
    assert isinstance(robot, MjcfRobot)
    assert robot.default_perturbation.name == "heavier_link2_with_friction"
    assert robot.end_effector_frame == "end_effector"
    assert FRICTION_PERTURBATION in robot.perturbations


def test_cross_check_refuses_a_wrong_model_naming_the_joint():
    """A Pinocchio model that differs from MuJoCo's compilation (here: the elbow's body 1 %
    heavier, as a converter that missed part of the body would build) is refused, naming the
    first joint whose row of M(q) differs (the elbow's mass moves the shoulder's M too, so
    the first row that differs is the shoulder's)."""
    mj, _ = compile_mjcf(ARM)
    built = pinocchio_model(mj, ARM)
    cross_check(mj, built.model, ARM)  # the right model passes
    wrong = built.model.copy()
    inertia = wrong.inertias[3]
    wrong.inertias[3] = pin.Inertia(1.01 * inertia.mass, inertia.lever, inertia.inertia)
    with pytest.raises(MjcfMismatch, match="first at joint 'shoulder'"):
        cross_check(mj, wrong, ARM)
    wrong = built.model.copy()
    wrong.armature[2] = 0.02  # only the slide's own diagonal entry changes
    with pytest.raises(MjcfMismatch, match="M\\(q\\) first at joint 'extend'"):
        cross_check(mj, wrong, ARM)


@pytest.mark.parametrize(
    ("body", "actuators", "error", "match"),
    [
        (f'<body name="base"><freejoint/>{LINK}<body name="l1"><joint name="j1"/>{LINK}</body>'
         "</body>", "", UnsupportedJoint, "body 'base' has a free joint"),
        (f'<body name="b"><joint name="ball" type="ball"/>{LINK}</body>', "", UnsupportedJoint,
         "joint 'ball' is a ball joint"),
        (f'<body name="b"><freejoint/>{LINK}</body>', "", UnsupportedJoint, "no hinge or slide"),
        ('<body name="b"><joint name="j1"/><body name="c"><joint name="j2"/>'
         f"{LINK}</body></body>", "", UrdfError, "body 'b' has a joint and zero mass"),
        (f'<body name="b"><joint name="j1" range="1 -1"/>{LINK}</body>', "", UrdfError,
         "joint 'j1' has a range with lower > upper"),
        ('<body name="b"><joint name="j1"/><inertial pos="0 0 0" mass="1" '
         'diaginertia="1 1 3"/></body>', "", NonPhysicalInertia, "body 'b' has a non-physical"),
        (f'<body name="b"><joint name="j1"/>{LINK}</body>',
         '<motor name="m" joint="j1" ctrlrange="0 10"/>', MjcfMismatch,
         "actuator 'm' on joint 'j1' has ctrlrange = \"0 10\""),
    ],
)  # fmt: skip
def test_refusals_name_the_element(tmp_path, body, actuators, error, match):
    """Each refusal is one line naming the body, joint or actuator."""
    path = _write(tmp_path, body, actuators)
    with pytest.raises(error, match=match) as caught:
        load_robot(path)
    assert "\n" not in str(caught.value)


def test_repair_inertia_and_no_actuator(tmp_path):
    """--repair-inertia applies the URDF loader's rule to an MJCF body (two smallest moments
    raised by half the excess); a joint without an actuator has no effort limit, stated."""
    path = _write(
        tmp_path,
        '<body name="b"><joint name="j1"/><inertial pos="0 0 0" mass="1" '
        'diaginertia="1 1 3"/></body>',
    )
    robot = load_robot(path, repair_inertia=True)
    np.testing.assert_allclose(
        np.linalg.eigvalsh(robot._links["b"].inertia.inertia), [1.5, 1.5, 3.0], rtol=1e-11
    )
    assert robot.inertia_repairs[0].link == "b"
    assert robot.effort_limit[0] == np.inf
    assert any("no actuator drives joint(s) j1: no effort limit" in r for r in robot.readings)


def test_mujoco_plant_uses_the_same_file():
    """For an MJCF robot, [system] plant = "mujoco" is MuJoCo on the robot's own file."""
    from ftsmc_pin.scenario import robot_scenario
    from ftsmc_pin.scenario.build import build_system

    with contextlib.redirect_stderr(io.StringIO()):
        sc = robot_scenario(str(TWO_LINK_XML), duration=0.1)
    system = build_system(replace(sc, system={**sc.system, "plant": "mujoco"}))
    assert Path(system.plant.source) == TWO_LINK_XML.resolve()
    assert "the robot's own MJCF two_link_arm.xml" in system.plant_note


def _two_link_mjcf_folder(tmp_path):
    """A robot folder holding the shipped two_link_arm.xml and the arm's model.toml."""
    folder = tmp_path / "two_link_mjcf"
    folder.mkdir()
    shutil.copy(TWO_LINK_XML, folder)
    shutil.copy(ROBOTS / "two_link_arm" / "model.toml", folder)
    return folder


def test_two_link_xml_reproduces_example_2(tmp_path):
    """The shipped two_link_arm.xml as the robot (with the arm's model.toml beside it) runs
    Example 2 as the URDF does: the FTSMC's q(t) agrees within 1e-9 rad over 1 s. The two
    models differ only by the 1e-12 kg·m² the MJCF gives each point mass (< 1e-12 of M's
    smallest entry, 5 kg·m²), so 1e-9 rad leaves room for that and for rounding over
    1000 steps, and a wrong placement, axis, mass or armature would be far outside it."""
    from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

    urdf = load_scenario("paper_example2")
    mjcf = replace(urdf, system={**urdf.system, "source": str(_two_link_mjcf_folder(tmp_path))})
    runs = []
    for sc in (urdf, mjcf):
        with contextlib.redirect_stderr(io.StringIO()):
            prep = prepare(sc, controllers=["ftsmc"], duration=1.0)
        assert prep.system.plant_note.startswith("plant = model + its default perturbation")
        runs.append(run_prepared(prep, "ftsmc"))
    assert isinstance(prep.system.robot, MjcfRobot)
    assert runs[0].completed and runs[1].completed
    assert np.abs(runs[0].q).max() > 0.1  # the arm moves: the comparison is not of zeros
    np.testing.assert_allclose(runs[1].q, runs[0].q, rtol=0, atol=1e-9)


def _numbers(values):
    return " ".join(repr(float(x)) for x in values)


def _full_precision(text, compiled):
    """MuJoCo's XML writer prints 6 significant digits; put back the compiled model's
    placements, axes, armature, ranges and explicit inertials in full precision (17 digits),
    so that the file holds the model itself rather than a rounding of it."""
    root = ET.fromstring(text)
    body_obj, joint_obj = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
    for element in root.iter("body"):
        b = mujoco.mj_name2id(compiled, body_obj, element.get("name"))
        element.set("pos", _numbers(compiled.body_pos[b]))
        element.set("quat", _numbers(compiled.body_quat[b]))
        inertial = element.find("inertial")
        if inertial is not None:
            inertial.set("pos", _numbers(compiled.body_ipos[b]))
            inertial.set("quat", _numbers(compiled.body_iquat[b]))
            inertial.set("mass", repr(float(compiled.body_mass[b])))
            inertial.set("diaginertia", _numbers(compiled.body_inertia[b]))
        for joint in element.findall("joint"):
            j = mujoco.mj_name2id(compiled, joint_obj, joint.get("name"))
            joint.set("pos", _numbers(compiled.jnt_pos[j]))
            joint.set("axis", _numbers(compiled.jnt_axis[j]))
            joint.set("armature", repr(float(compiled.dof_armature[compiled.jnt_dofadr[j]])))
            if compiled.jnt_limited[j]:
                joint.set("range", _numbers(compiled.jnt_range[j]))
    return ET.tostring(root, encoding="unicode")


def _round_trip(name, tmp_path):
    """The robot loaded from its URDF (mimic joints locked, as the default scenario does),
    MuJoCo's model of it (ftsmc_pin.mujoco.model: explicit inertials) written as MJCF with the
    URDF's effort limits as motors, and that file loaded back as an MJCF robot."""
    from ftsmc_pin.gallery import NEEDS_INERTIA_REPAIR
    from ftsmc_pin.mujoco.model import spec_from_robot

    with contextlib.redirect_stderr(io.StringIO()):
        robot = load_robot(name, repair_inertia=name in NEEDS_INERTIA_REPAIR, lock_mimics=True)
    spec = spec_from_robot(robot)
    compiled = spec.compile()
    path = tmp_path / f"{name}.xml"
    root = ET.fromstring(_full_precision(spec.to_xml(), compiled))
    actuators = root.find("actuator")
    if actuators is None:
        actuators = ET.SubElement(root, "actuator")
    for joint, effort in zip(robot.joint_names, robot.effort_limit, strict=True):
        if np.isfinite(effort) and effort > 0:  # the URDF's effort limit as a motor of gear 1
            limit = repr(float(effort))
            ET.SubElement(actuators, "motor", joint=joint, ctrlrange=f"-{limit} {limit}")
    path.write_text(ET.tostring(root, encoding="unicode"))
    with contextlib.redirect_stderr(io.StringIO()):
        return robot, load_robot(path)


def _check_round_trip(robot, back):
    """M(q) of the MJCF robot equals the URDF robot's within 1e-9 of its largest entry at five
    random configurations. The MJCF carries the URDF's inertias in MuJoCo's principal form
    (printed to 17 digits) and MuJoCo's 1e-12 floor on a massless body: both far below 1e-9."""
    assert back.joint_names == robot.joint_names
    given = np.where(robot.effort_limit > 0, robot.effort_limit, np.inf)  # 0: none given
    np.testing.assert_array_equal(back.effort_limit, given)
    rng = np.random.default_rng(0)
    lower, upper = robot.position_limits
    lo = np.where(np.isfinite(lower), lower, -np.pi)
    hi = np.where(np.isfinite(upper), upper, np.pi)
    for _ in range(5):
        q = rng.uniform(lo, np.maximum(lo, hi))
        expected = robot.mass_matrix(q)
        np.testing.assert_allclose(
            back.mass_matrix(q), expected, rtol=0, atol=1e-9 * np.abs(expected).max()
        )
        g = robot.gravity(q)
        np.testing.assert_allclose(
            back.gravity(q), g, rtol=0, atol=1e-9 * max(np.abs(g).max(), 1.0)
        )


@pytest.mark.parametrize("name", ["two_link_arm", "ur5"])
def test_round_trip(name, tmp_path):
    """URDF -> MuJoCo -> MJCF -> robot keeps M(q) and G(q) (two robots in the fast suite)."""
    _check_round_trip(*_round_trip(name, tmp_path))


@pytest.mark.slow
def test_round_trip_whole_gallery(tmp_path):
    """Every robot of the gallery (ftsmc_pin.gallery.fixed_base_robots, with the inertia repair
    where the gallery needs it) survives URDF -> MuJoCo -> MJCF -> robot with M(q) and G(q)
    within 1e-9 (_check_round_trip)."""
    from ftsmc_pin.gallery import fixed_base_robots

    names = fixed_base_robots()
    assert len(names) == 31
    for name in names:
        folder = tmp_path / name
        folder.mkdir()
        _check_round_trip(*_round_trip(name, folder))


#: How far the settling times may differ [s] when the default scenario's home, found by a
#: local search (L-BFGS-B), ends a few mrad apart on the two models (baxter: up to 5.4e-3 rad
#: apart, both runs settle at 0.291 s): 50 control periods.
SETTLE_SLACK = 0.05


def _settles_alike(name, folder):
    """The default ``--robot`` scenario (2 s, FTSMC) on the URDF robot and on its round-trip
    MJCF: both complete and settle; with the same home, at the same time and with q(t) within
    1e-9 rad (the two models agree to rounding, so the runs do: within 1e-15 rad on ur5 and
    panda here); with a searched home that differs in its last digits' consequences (a local
    search can end elsewhere), within `SETTLE_SLACK`."""
    from ftsmc_pin.gallery import NEEDS_INERTIA_REPAIR
    from ftsmc_pin.metrics import compute_metrics
    from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared

    _, back = _round_trip(name, folder)
    runs = []
    for source, repair in (
        (name, name in NEEDS_INERTIA_REPAIR),
        (str(folder / f"{name}.xml"), False),
    ):
        with contextlib.redirect_stderr(io.StringIO()):
            sc = robot_scenario(source, duration=2.0, repair_inertia=repair)
            prep = prepare(sc, controllers=["ftsmc"])
        runs.append(run_prepared(prep, "ftsmc"))
    urdf, mjcf = (compute_metrics(r) for r in runs)
    assert mjcf.status == urdf.status == "completed", name
    assert urdf.settling_time_s is not None and mjcf.settling_time_s is not None, name
    homes = [np.asarray(r.q_des[0]) for r in runs]
    if np.allclose(homes[0], homes[1], rtol=0, atol=1e-12):
        assert mjcf.settling_time_s == urdf.settling_time_s, name
        np.testing.assert_allclose(runs[1].q, runs[0].q, rtol=0, atol=1e-9, err_msg=name)
    else:  # a home found by a local search may be another minimum: only the settling compares
        assert abs(mjcf.settling_time_s - urdf.settling_time_s) <= SETTLE_SLACK, name


@pytest.mark.slow
def test_round_trip_default_scenario_settles_as_the_urdf(tmp_path):
    """The round-trip MJCF of each gallery robot whose default scenario settles runs that
    scenario as its URDF does (_settles_alike)."""
    from test_any_robot import EXPECTED

    settles = sorted(name for name, outcome in EXPECTED.items() if outcome.startswith("settles"))
    assert settles
    for name in settles:
        folder = tmp_path / name
        folder.mkdir()
        _settles_alike(name, folder)


def test_a_body_with_two_joints_and_the_folder_rule(tmp_path):
    """A body holding two hinges at different anchors (each placed in the frame the previous
    one moves) loads, its site where MuJoCo puts it (within 1e-13 m); a folder with a URDF
    and an MJCF is the URDF's robot."""
    body = (
        '<body name="a" pos="0 0 0.2"><joint name="j1" axis="0 0 1" pos="0.05 0 0"/>'
        '<joint name="j2" axis="0 1 0" pos="0 0.1 0"/>'
        '<inertial pos="0.3 0 0" mass="2" diaginertia="0.02 0.03 0.04"/>'
        '<site name="s" pos="0.5 0.1 -0.2"/></body>'
    )
    path = _write(tmp_path, body)
    robot = load_robot(path)
    mj = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(mj)
    for q in ([0.4, -0.9], [-2.0, 1.3]):
        data.qpos[:] = q
        mujoco.mj_forward(mj, data)
        np.testing.assert_allclose(robot.frame_position(np.array(q), "s"), data.site_xpos[0],
                                   atol=1e-13)  # fmt: skip
    assert not isinstance(load_robot("two_link_arm"), MjcfRobot)


def test_mujoco_plant_of_the_own_file_with_a_lock_and_a_free_object():
    """A locked joint of an MJCF robot is fixed in its MuJoCo plant of the same file; a file
    holding a free object cannot be that plant (refused, naming the joint and why)."""
    from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant
    from ftsmc_pin.scenario.build import _own_mjcf

    robot = load_robot(TWO_LINK_XML, lock=["joint2"])
    engine, _, _ = _own_mjcf(robot, MujocoOptions(), None, "plant = model")
    plant = mujoco_plant(robot, None, engine)
    assert plant.nv == 1 and Path(plant.source) == TWO_LINK_XML.resolve()
    arm = load_robot(ARM)
    engine, _, _ = _own_mjcf(arm, MujocoOptions(), None, "plant = model")
    with pytest.raises(MjcfMismatch, match="not joints of the robot"):
        mujoco_plant(arm, None, engine)


def test_a_locked_joints_actuator_is_not_checked(tmp_path):
    """A one-sided actuator refuses the robot only while its joint is controlled: locked, the
    joint needs no torque (the actuator goes with it)."""
    body = (
        f'<body name="a"><joint name="j1"/>{LINK}<body name="b" pos="0.2 0 0">'
        f'<joint name="j2"/>{LINK}</body></body>'
    )
    path = _write(tmp_path, body, '<motor name="m2" joint="j2" ctrlrange="0 5"/>')
    with pytest.raises(MjcfMismatch, match="actuator 'm2' on joint 'j2'"):
        load_robot(path)
    assert load_robot(path, lock=["j2"]).joint_names == ("j1",)
