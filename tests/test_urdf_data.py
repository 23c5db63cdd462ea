"""URDF joint data checked before Pinocchio builds (ftsmc_pin.robot.urdf_data): each kind of
malformed data is refused in one line naming the joint, the field and the value, or read in
the way the run's printout states; and the opt-in repair of non-physical link inertias."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ftsmc_pin.defaults import robot_defaults
from ftsmc_pin.errors import NonPhysicalInertia, UrdfError
from ftsmc_pin.robot import load_robot
from ftsmc_pin.robot.inertia import _physical_moments
from ftsmc_pin.scenario import load_scenario, prepare


def arm(
    limit: str = 'lower="-1" upper="1" effort="10" velocity="2"',
    axis: str = "0 0 1",
    kind: str = "revolute",
    mass2: str = "1",
    inertia2: str = "0.01 0.01 0.01",
) -> str:
    """Two links on revolute joints: j1 (data under test) then j2 (valid)."""
    ixx, iyy, izz = inertia2.split()
    return f"""<?xml version="1.0"?>
<robot name="arm"><link name="base"/>
  <joint name="j1" type="{kind}"><parent link="base"/><child link="l1"/><axis xyz="{axis}"/>
    <limit {limit}/></joint>
  <link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
    <origin xyz="0.4 0 0"/><limit lower="-2" upper="2" effort="5" velocity="2"/></joint>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="{mass2}"/>
    <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <transmission name="t1"><joint name="j1"/></transmission>
</robot>"""


def write(tmp_path, text: str):
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    ("limit", "axis", "field", "value"),
    [
        ('lower="1" upper="-1" effort="10" velocity="2"', "0 0 1", "lower=1 upper=-1", "reversed"),
        (
            'lower="0.5" upper="0.5" effort="10" velocity="2"',
            "0 0 1",
            "lower=0.5 upper=0.5",
            "zero width at q = 0.5",
        ),
        (
            'lower="-inf" upper="1" effort="10" velocity="2"',
            "0 0 1",
            "<limit lower='-inf'",
            "not a finite number",
        ),
        (
            'lower="-1" upper="1" effort="nan" velocity="2"',
            "0 0 1",
            "<limit effort='nan'",
            "not a finite number",
        ),
        (
            'lower="-1" upper="1" effort="-3" velocity="2"',
            "0 0 1",
            "<limit effort='-3'",
            "negative",
        ),
        (
            'lower="-1" upper="1" effort="10" velocity="-1"',
            "0 0 1",
            "<limit velocity='-1'",
            "negative",
        ),
        ('lower="-1" upper="1" velocity="2"', "0 0 1", "no effort", "requires"),
        (
            'lower="-1" upper="1" effort="10" velocity="2"',
            "0 0 0",
            "<axis xyz='0 0 0'",
            "zero vector",
        ),
        (
            'lower="-1" upper="1" effort="10" velocity="2"',
            "0 nan 1",
            "<axis xyz='nan'",
            "not a finite number",
        ),
        ('lower="-1" upper="1" effort="10" velocity="2"', "0 1", "<axis xyz='0 1'", "2 components"),
    ],
)
def test_malformed_joint_data_is_refused_in_one_line(tmp_path, limit, axis, field, value):
    """Reversed limits (read as "no limit" before), a zero-width range away from 0, non-finite
    or negative effort and velocity, a missing effort, and an axis that is no direction (a
    zero axis used to be reported as "massless" and locked): one line naming joint and field."""
    with pytest.raises(UrdfError) as info:
        load_robot(write(tmp_path, arm(limit, axis)))
    message = str(info.value)
    assert "\n" not in message
    assert "joint 'j1'" in message and field in message and value in message, message


def test_a_revolute_joint_without_limit_is_refused(tmp_path):
    text = arm().replace('<limit lower="-1" upper="1" effort="10" velocity="2"/>', "", 1)
    with pytest.raises(UrdfError, match=r"joint 'j1' \(revolute\) has no <limit>.*continuous"):
        load_robot(write(tmp_path, text))


def test_zero_limits_are_read_as_no_limit_and_said_so(tmp_path):
    """lower = upper = 0 (and effort = velocity = 0) are the stated readings, printed by the
    default scenario; the joint gets ±inf limits and the reference home ± π."""
    robot = load_robot(write(tmp_path, arm('lower="0" upper="0" effort="0" velocity="0"')))
    lower, upper = robot.position_limits
    assert lower[0] == -np.inf and upper[0] == np.inf and lower[1] == -2.0
    assert robot.velocity_limit[0] == np.inf and robot.effort_limit[0] == 0.0
    assert "lower = upper = 0 read as no position limit on j1" in robot.readings[0]
    assert any("effort = 0 read as no effort limit on j1" in r for r in robot.readings)
    chosen = robot_defaults(write(tmp_path, arm('lower="0" upper="0" effort="0" velocity="0"')))
    printed = "\n".join(chosen.lines())
    assert "lower = upper = 0 read as no position limit on j1" in printed
    assert chosen.free_joints == ("j1",)


def test_a_non_unit_axis_is_normalized_and_said_so(tmp_path):
    """Pinocchio normalizes an axis silently: the same dynamics as the unit axis, and a line."""
    robot = load_robot(write(tmp_path, arm(axis="0 0 2")))
    unit = load_robot(write(tmp_path, arm(axis="0 0 1")))
    q = np.array([0.3, -0.4])
    assert np.allclose(robot.mass_matrix(q), unit.mass_matrix(q), rtol=1e-12, atol=0)
    assert robot.readings == ("URDF reading: joint 'j1' axis '0 0 2' has length 2; normalized "
                              "to '0 0 1'",)  # fmt: skip
    assert unit.readings == ()


def test_an_all_massless_robot_is_refused_as_massless(tmp_path):
    """Used to be refused as "has no moving joint": now it says the links carry no mass."""
    text = arm(mass2="0").replace('<mass value="1"/>', '<mass value="0"/>')
    text = text.replace('ixx="0.01" iyy="0.01" izz="0.01"', 'ixx="0" iyy="0" izz="0"')
    with pytest.raises(UrdfError, match=r"every joint moves no mass.*<inertial>") as info:
        robot_defaults(write(tmp_path, text))
    assert "\n" not in str(info.value)
    scenario = tmp_path / "s.toml"  # a scenario file: the same cause, not a non-finite g(x)
    scenario.write_text(
        'name = "s"\nduration = 0.1\n[system]\nkind = "robot"\nsource = "arm.urdf"\n'
        '[reference]\ntype = "within_limits"\nhome = [0.0, 0.0]\namplitude = [0.1, 0.1]\n'
        '[[controllers]]\ntype = "ftsmc"\n'
    )
    with pytest.raises(UrdfError, match=r"every joint moves no mass"):
        prepare(load_scenario(scenario))


def test_physical_moments_raise_the_two_smallest_just_enough():
    """I1 + I2 = I3 after the repair, I3 kept, each of I1, I2 raised by half the excess; and a
    physical set is unchanged."""
    fixed = _physical_moments(np.array([1.0, 2.0, 5.0]))
    assert np.allclose(fixed, [2.0, 3.0, 5.0], rtol=0, atol=1e-15)
    same = np.array([1.0, 2.0, 2.5])
    assert np.array_equal(_physical_moments(same), same)


def test_repair_is_opt_in_and_names_the_option(tmp_path):
    """A link with principal moments 0.01, 0.01, 0.03 is refused by default with a message that
    names --repair-inertia; with repair_inertia=True it loads with moments 0.015, 0.015, 0.03,
    the change is in the readings, and the model's dynamics are those of the repaired URDF."""
    bad = write(tmp_path, arm(inertia2="0.01 0.01 0.03"))
    with pytest.raises(NonPhysicalInertia, match=r"link 'l2'.*--repair-inertia") as info:
        load_robot(bad)
    assert "\n" not in str(info.value)
    robot = load_robot(bad, repair_inertia=True)
    (repair,) = robot.inertia_repairs
    assert repair.link == "l2"
    assert np.allclose(repair.after, [0.015, 0.015, 0.03], rtol=1e-12)
    # ‖ΔI‖_F / ‖I‖_F = ‖(0.005, 0.005, 0)‖ / ‖(0.01, 0.01, 0.03)‖
    assert repair.relative == pytest.approx(np.sqrt(2) / (2 * np.sqrt(11)), rel=1e-9)
    assert "link 'l2'" in robot.readings[-1] and "21.3%" in robot.readings[-1]
    reference = tmp_path / "ok"
    reference.mkdir()
    good = load_robot(write(reference, arm(inertia2="0.015 0.015 0.03")))
    q, v, a = np.array([0.2, 0.7]), np.array([0.3, -0.1]), np.array([1.0, 2.0])
    assert np.allclose(robot.rnea(q, v, a), good.rnea(q, v, a), rtol=1e-12, atol=1e-15)
    assert np.allclose(robot.mass_matrix(q), good.mass_matrix(q), rtol=1e-12, atol=1e-15)


def test_repair_of_a_link_on_a_fixed_joint(tmp_path):
    """A non-physical link attached by a fixed joint (its inertia merged into the parent joint
    by Pinocchio) is repaired too: the dynamics equal the URDF with the repaired values."""

    def with_tool(izz: str) -> str:
        tool = (
            '<joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/>'
            '<origin xyz="0.4 0 0"/></joint><link name="tool"><inertial><origin xyz="0 0.1 0"/>'
            f'<mass value="0.5"/><inertia ixx="0.001" iyy="0.002" izz="{izz}" ixy="0" '
            'ixz="0" iyz="0"/></inertial></link></robot>'
        )
        return arm().replace("</robot>", tool)

    robot = load_robot(write(tmp_path, with_tool("0.005")), repair_inertia=True)
    assert [r.link for r in robot.inertia_repairs] == ["tool"]
    folder = tmp_path / "ok"
    folder.mkdir()
    # moments 0.001, 0.002, 0.005: excess 0.002, each of the two smallest raised by 0.001
    fixed = with_tool("0.005").replace('ixx="0.001" iyy="0.002"', 'ixx="0.002" iyy="0.003"')
    good = load_robot(write(folder, fixed))
    q, v, a = np.array([-0.4, 0.9]), np.array([0.5, 0.2]), np.array([-1.0, 0.5])
    assert np.allclose(robot.rnea(q, v, a), good.rnea(q, v, a), rtol=1e-12, atol=1e-15)
    assert isinstance(robot.model, pin.Model)


def test_a_scenario_file_run_prints_the_readings(tmp_path, capsys):
    """`ftsmc-pin run SCENARIO.toml` on a URDF with lower = upper = 0 prints the reading."""
    from ftsmc_pin.cli import main

    write(tmp_path, arm('lower="0" upper="0" effort="10" velocity="2"'))
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'name = "s"\nduration = 0.02\n[system]\nkind = "robot"\nsource = "arm.urdf"\n'
        '[reference]\ntype = "within_limits"\nhome = [0.0, 0.0]\namplitude = [0.1, 0.1]\n'
        "lower = [-1.0, -2.0]\nupper = [1.0, 2.0]\n"
        '[[controllers]]\ntype = "ftsmc"\n'
    )
    argv = ["run", str(scenario), "--no-plots", "--no-html", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 0
    assert "URDF reading: lower = upper = 0 read as no position limit on j1" in (
        capsys.readouterr().out
    )
