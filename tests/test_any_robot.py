"""Any URDF: the default robot scenario of ``ftsmc-pin run --robot`` on every fixed-base robot
of example-robot-data settles (three with the explicit inertia repair)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from ftsmc_pin.defaults import TORQUE_FRACTION, robot_defaults
from ftsmc_pin.errors import (
    InfeasibleReference,
    JointNotFound,
    NonPhysicalInertia,
    RobotNotFound,
)
from ftsmc_pin.gallery import NEEDS_INERTIA_REPAIR, fixed_base_robots
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.robot import Perturbation, load_robot
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared

MIXED = Path(__file__).parent / "data" / "mixed_arm" / "urdf" / "mixed_arm.urdf"

#: What the default scenario does on each robot (measured; a change is a regression or an
#: improvement to look at): "settles" = completes 2 s with the FTSMC settled to 1e-3 rad,
#: steady RMS < 1e-4 rad under the URDF's effort limits; "settles, repaired" = the same with
#: the explicit inertia repair (gallery.NEEDS_INERTIA_REPAIR), and refused without it.
EXPECTED = {
    "alex_nub_hands": "settles",
    "alex_psyonic_hands": "settles, repaired",  # LeftPsyonicAbilityBaseLink, by 4.6 %
    "alex_sake_hands": "settles",
    "allegro_left_hand": "settles, repaired",  # link_3.0, by 11.3 %
    "allegro_right_hand": "settles, repaired",
    "asr_twodof": "settles",
    "baxter": "settles",  # at a home it searched: the middle of the range needs 98 % at right_s1
    "bravo7_gripper": "settles",
    "bravo7_no_ee": "settles",
    "double_pendulum": "settles",
    "double_pendulum_continuous": "settles",
    "double_pendulum_simple": "settles",
    "finger_edu": "settles",
    "kinova": "settles",
    "panda": "settles",
    "panda_collision": "settles",
    "talos_arm": "settles",
    "tiago": "settles",
    "tiago_dual": "settles",
    "tiago_no_hand": "settles",
    "tiago_pro": "settles",
    "ur3": "settles",
    "ur3_gripper": "settles",
    "ur3_limited": "settles",
    "ur5": "settles",
    "ur5_gripper": "settles",
    "ur5_limited": "settles",
    "ur10": "settles",
    "ur10_limited": "settles",
    "xarm7": "settles",
    "z1": "settles",
}


def _quiet(call, *args, **kwargs):
    with contextlib.redirect_stderr(io.StringIO()):  # urdfdom's warnings on some URDFs
        return call(*args, **kwargs)


def test_every_fixed_base_robot_has_an_expectation():
    """A robot added to example-robot-data must be added here (and to the gallery); the
    gallery repairs exactly the robots expected to need it."""
    assert set(fixed_base_robots()) == set(EXPECTED)
    repaired = {name for name, outcome in EXPECTED.items() if outcome.endswith("repaired")}
    assert repaired == set(NEEDS_INERTIA_REPAIR)


@pytest.mark.slow  # the gallery: the default scenario on each of the 31 robots
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_default_scenario_on_every_fixed_base_robot(name):
    """2 s of the default scenario: the FTSMC settles to 1e-3 rad within 2 s, RMS error over
    t ≥ 1 s below 1e-4 rad and |τ| within the URDF effort limits (a robot of
    NEEDS_INERTIA_REPAIR with the repair, each change printed, and refused without it with a
    one-line message naming the option)."""
    repair = EXPECTED[name] == "settles, repaired"
    if repair:
        with pytest.raises(NonPhysicalInertia) as info:
            _quiet(robot_defaults, name)
        message = str(info.value)
        assert "\n" not in message and "link '" in message and "triangle inequality" in message
        assert "--repair-inertia" in message
    sc = _quiet(robot_scenario, name, duration=2.0, repair_inertia=repair)
    printed = "\n".join(sc.defaults.lines())
    assert ("inertia repaired (--repair-inertia): link" in printed) == repair
    prep = prepare(sc, controllers=["ftsmc"])
    res = run_prepared(prep, "ftsmc")
    m = compute_metrics(res)
    assert m.status == "completed", res.message
    assert m.settling_time_s is not None and m.settling_time_s <= 2.0, m.settling_time_s
    steady = res.t >= 1.0  # the gallery's window (gallery.STEADY_FROM)
    rms = float(np.sqrt(np.mean((res.q[steady] - res.q_des[steady]) ** 2)))
    assert rms < 1e-4, rms
    if prep.options.torque_limit is not None:
        limit = np.asarray(prep.options.torque_limit)
        assert np.all(np.abs(res.tau) <= limit + 1e-12)
        assert max(sc.defaults.peak_torque) <= TORQUE_FRACTION + 1e-9


def test_payload_is_on_the_last_moving_link_never_on_the_base():
    """The payload frame moves with the deepest controlled joint, for robots whose last body
    frame is on the fixed base (the failure of the fixed default)."""
    for name in ("baxter", "tiago_no_hand", "ur5"):
        try:
            chosen = _quiet(robot_defaults, name, torque_limit="none")
        except InfeasibleReference:  # pragma: no cover - not with torque_limit = "none"
            raise
        robot = _quiet(load_robot, name, lock=list(chosen.locked))
        frame = robot.model.frames[robot.model.getFrameId(chosen.payload_frame)]
        assert frame.parentJoint > 0
        assert chosen.payload_mass > 0.0
        assert chosen.inertia_ratio <= 1.5 + 1e-12


def test_joints_without_limits_get_a_range_around_home():
    """The double pendulum's URDF gives lower = upper = 0: the reference moves ±π around home."""
    chosen = _quiet(robot_defaults, "double_pendulum")
    assert set(chosen.free_joints) == {"joint1", "joint2"}
    assert np.allclose(np.array(chosen.upper) - np.array(chosen.lower), 2 * np.pi)
    assert min(chosen.amplitude) > 0.0


def test_baxter_runs_at_a_home_it_found_and_printed():
    """Baxter's middle of the range needs 98 % of right_s1's 50 N·m at rest: the default
    scenario searches the joint ranges for a home that needs less and prints it; the torque
    that home needs at rest (RNEA of the plant, q̇ = q̈ = 0) is recomputed here."""
    sc = _quiet(robot_scenario, "baxter", duration=2.0)
    chosen = sc.defaults
    assert chosen.home_label.startswith("home found by a search of the joint ranges")
    printed = "\n".join(chosen.lines())
    assert "home: " + ", ".join(f"{x:.3g}" for x in chosen.home) in printed
    assert "where the middle of the range needed 98% at 'right_s1'" in printed
    prep = prepare(sc, controllers=["ftsmc"])
    plant, nv = prep.system.plant, prep.system.plant.nv
    rest = np.abs(plant.rnea(np.array(chosen.home), np.zeros(nv), np.zeros(nv)))
    assert np.all(rest <= TORQUE_FRACTION * np.array(chosen.torque_limit))
    lower, upper = np.array(chosen.lower), np.array(chosen.upper)
    assert np.all(np.array(chosen.home) >= lower) and np.all(np.array(chosen.home) <= upper)


def test_infeasible_reference_names_the_joint_and_torques(tmp_path):
    """A one-joint arm whose effort limit cannot hold its link anywhere in its range: after the
    search, InfeasibleReference names the joint and the torques, and the way out works."""
    urdf = tmp_path / "weak.urdf"
    urdf.write_text(
        """<?xml version="1.0"?>
<robot name="weak"><link name="base"/>
  <link name="rod"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="rod"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="2" velocity="1"/></joint>
</robot>"""
    )
    with pytest.raises(InfeasibleReference, match=r"N·m at joint 'j'.*effort limit is 2 N·m"):
        _quiet(robot_scenario, str(urdf))
    sc = _quiet(robot_scenario, str(urdf), torque_limit="none")  # the way out it names
    assert sc.options.torque_limit is None


def test_perturbed_valid_robots_never_violate_the_triangle_inequality():
    """Random inertial errors of up to 30 % and inertia scales on physically valid robots
    (the UR5, the Panda, the Kinova): never the triangle-inequality error."""
    for name in ("ur5", "panda", "kinova"):
        robot = _quiet(load_robot, name)
        for seed in range(20):
            robot.perturbed(Perturbation(random_percent=30.0, seed=seed, inertia_scale=1.3))


def test_invalid_urdf_inertia_gets_the_urdfs_own_error(tmp_path):
    """A URDF link with principal moments 1, 1, 3 (I3 > I1 + I2) is refused at load, naming
    the link; no perturbation is involved."""
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(
        """<?xml version="1.0"?>
<robot name="bad"><link name="base"/>
  <link name="rod"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>
    <inertia ixx="1" iyy="1" izz="3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="rod"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"""
    )
    with pytest.raises(NonPhysicalInertia, match="link 'rod'.*triangle inequality"):
        load_robot(str(urdf))


def test_reference_stays_inside_the_joint_limits():
    """The default reference of a robot never leaves its joint limits."""
    prep = prepare(robot_scenario("panda", duration=1.0), controllers=["ftsmc"])
    lower, upper = prep.system.robot.position_limits
    t = np.linspace(0.0, 60.0, 6001)
    q, _, _ = prep.system.reference.sample_many(t)
    assert np.all(q >= lower) and np.all(q <= upper)


def test_urdf_with_a_continuous_joint_tracks():
    """A URDF path with a continuous, a revolute and a prismatic joint runs and converges."""
    prep = prepare(robot_scenario(str(MIXED), duration=3.0), controllers=["ftsmc"])
    assert prep.system.robot.nq == prep.system.robot.nv + 1  # the continuous joint: cos, sin
    res = run_prepared(prep, "ftsmc")
    m = compute_metrics(res)
    assert m.status == "completed" and m.rms_error_rad < 1e-3


def test_bad_robot_sources_fail_clearly(tmp_path):
    """A bad URDF path and an unknown joint to lock give errors that say what to do."""
    with pytest.raises(RobotNotFound, match="not found"):
        robot_scenario(str(tmp_path / "nope.urdf"))
    with pytest.raises(JointNotFound, match="the model's joints are"):
        robot_scenario("ur5", lock=["elbow_jiont"])


def test_cli_prints_and_writes_the_choices(tmp_path, capsys):
    """`ftsmc-pin run --robot ur5` prints every choice of the default scenario and writes them
    to default_scenario.json (under the folder's lock, like the results); the payload there is
    the scenario's. A later run in the same folder removes it with the earlier results."""
    import json

    from ftsmc_pin.cli import main

    out = tmp_path / "run"
    argv = ["run", "--robot", "ur5", "--duration", "0.05", "--no-plots", "--no-html"]
    assert main([*argv, "--controller", "ftsmc", "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "default scenario for ur5" in printed and "payload" in printed
    chosen = json.loads((out / "default_scenario.json").read_text())
    sc = robot_scenario("ur5")
    assert chosen["payload_mass"] == sc.system["perturbation"]["payload_mass"]
    assert chosen["payload_frame"] == "wrist_3_link"
    assert f"wrote 3 files into {out}" in printed  # ftsmc.npz, metrics.json and this file
    # a later run of a scenario file in the same folder leaves none of this run behind
    assert main(["run", "paper_example1", "--duration", "0.05", "--no-plots", "--no-html",
                 "--controller", "ftsmc", "--quiet", "--out", str(out)]) == 0  # fmt: skip
    names = sorted(p.name for p in out.iterdir())
    assert "default_scenario.json" not in names and "metrics.json" in names


def test_cli_torque_limit_none_and_its_misuse(capsys):
    """--torque-limit applies only with --robot."""
    from ftsmc_pin.cli import main

    assert main(["run", "--torque-limit", "none", "--duration", "0.01"]) != 0
    assert "--torque-limit applies only with --robot" in capsys.readouterr().err


def test_cli_repair_inertia_prints_each_change(tmp_path, capsys):
    """`--robot allegro_left_hand` is refused naming the option; with --repair-inertia it runs,
    prints every repaired link and writes the scenario key; without --robot the flag is an
    error."""
    from ftsmc_pin.cli import main

    argv = ["run", "--robot", "allegro_left_hand", "--duration", "0.02", "--no-plots",
            "--no-html", "--controller", "ftsmc", "--quiet"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "a")]) != 0
    assert "--repair-inertia" in capsys.readouterr().err
    assert main([*argv, "--repair-inertia", "--out", str(tmp_path / "b")]) == 0
    printed = capsys.readouterr().out
    assert printed.count("inertia repaired (--repair-inertia): link") == 4
    sc = _quiet(robot_scenario, "allegro_left_hand", repair_inertia=True)
    assert sc.system["repair_inertia"] is True
    assert main(["run", "--repair-inertia", "--duration", "0.01"]) != 0
    assert "--repair-inertia applies only with --robot" in capsys.readouterr().err
