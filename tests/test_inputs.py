"""Inputs that used to be taken silently or explained wrongly (issue 31): each is refused in
one line naming what is wrong, or read in a stated way."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ftsmc_pin as fp
from ftsmc_pin.cli import build_parser, main
from ftsmc_pin.errors import (
    InvalidParameter,
    MjcfMismatch,
    ModelConfigError,
    PathNotFollowed,
    PerturbationError,
    ScenarioError,
    UnsupportedJoint,
)
from ftsmc_pin.reference import CirclePath, LinePath, TaskSpaceReference, reference_from_dict
from ftsmc_pin.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "robots" / "two_link_arm"

#: The smallest valid scenario (a pendulum: nothing to load).
PENDULUM = {
    "duration": 1.0,
    "system": {"kind": "pendulum"},
    "reference": {"type": "paper_example1"},
    "controllers": [{"type": "li_cai"}],
}


@pytest.fixture(scope="module")
def arm():
    return fp.load_robot("two_link_arm")


def _error(argv: list[str], capsys) -> str:
    """The stderr of ``ftsmc-pin ARGV``, which must fail with status 2."""
    assert main(argv) == 2
    return capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# the command line


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["run", "--plant", "mujoco", "--mjcf", ""], "argument --mjcf: empty: give the path"),
        (["run", ""], "argument scenario: empty"),
        (["run", "--robot", " "], "argument --robot: empty"),
        (["run", "--robot", "ur5", "--package-dir", ""], "argument --package-dir: empty"),
        (["view", ""], "argument source: empty"),
        (["sweep", "--resume", ""], "argument --resume: empty"),
        (["run", "--out", ""], "--out is empty"),
    ],
)
def test_an_empty_path_is_refused(argv, named, capsys):
    """An empty string for a path option is refused, naming the option (``--mjcf ""`` used to
    be dropped and the plant built from the URDF)."""
    assert named in _error(argv, capsys)


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["run", "--circle-period", "3"], "--circle-period applies only with --circle"),
        (["run", "--speed", "2"], "--speed applies only with --meshcat"),
        (["run", "--zmq-url", "tcp://127.0.0.1:6000"], "--zmq-url applies only with --meshcat"),
        (["run", "--lock", "joint1"], "--lock applies only with --robot"),
        (["run", "--mjcf", "a.xml"], "--integrator and --mjcf need --plant mujoco"),
        (["run", "--robot", "ur5", "--set", "duration=1"], "--set overrides keys of a scenario"),
        (["run", "paper_example1", "--robot", "ur5"], "scenario 'paper_example1' would be ignored"),
        (["sweep", "paper_example2", "--min-error", "0.1"], "--min-error applies to --mode log"),
        (["sweep", "--resume", "x", "--max-error", "1"], "leave out --max-error"),
    ],
)
def test_an_option_given_without_the_one_it_needs_is_refused(argv, named, capsys, tmp_path):
    """An option that applies only with another is refused alone, even when it has a default
    (``--circle-period`` used to be ignored without ``--circle``)."""
    assert named in _error([*argv, "--out", str(tmp_path / "o")], capsys)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf"])
def test_a_circle_period_must_be_a_positive_time(value, capsys):
    """``--circle-period -1`` used to be ignored."""
    err = _error(["run", "--robot", "ur5", "--circle", "0.05", "--circle-period", value], capsys)
    assert "argument --circle-period" in err and "must be a finite number > 0" in err


def test_view_without_a_robot_says_what_to_give(capsys):
    """``ftsmc-pin view`` alone: what to pass and an example, not a bare argparse error."""
    err = _error(["view"], capsys)
    assert "view needs a robot" in err and "ftsmc-pin view ur5" in err
    assert err.count("\n") == 1  # one line


def test_every_option_of_every_command_has_help():
    """Each option and positional of every command says what it does in ``--help``."""
    import argparse

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = [
        f"{name} {action.option_strings or action.dest}"
        for name, command in commands.choices.items()
        for action in command._actions
        if not isinstance(action, argparse._HelpAction) and not action.help
    ]
    assert missing == []
    sweep = commands.choices["sweep"].format_help()
    for option in ("--seed", "--controller", "--out"):
        assert option in sweep


def test_sensor_flags_become_the_simulation_options():
    """``--delay-periods``, ``--encoder-resolution`` and ``--actuator-time-constant`` give
    the run's SimulationOptions those values (one number: every joint; several: one each)."""
    from ftsmc_pin.sensor_options import with_sensor_options

    args = build_parser().parse_args(
        ["run", "--delay-periods", "2", "--encoder-resolution", "1e-4", "2e-4",
         "--actuator-time-constant", "0.002"]
    )  # fmt: skip
    sc, changes = with_sensor_options(load_scenario("paper_example2"), args)
    assert sc.options.delay_periods == 2
    assert sc.options.encoder_resolution == (1e-4, 2e-4)
    assert sc.options.actuator_time_constant == 0.002
    assert changes == {"delay_periods": 2, "encoder_resolution": (1e-4, 2e-4),
                       "actuator_time_constant": 0.002}  # fmt: skip
    untouched, none = with_sensor_options(
        load_scenario("paper_example2"), build_parser().parse_args(["run"])
    )
    assert untouched.options == load_scenario("paper_example2").options and none == {}


def test_sweep_passes_the_sensor_options_to_its_runs():
    """The sweep's scenario (and so every run of it, and its ``--resume``) has the flags'
    values."""
    from ftsmc_pin.sweep.command import SweepSettings, _prepare

    args = build_parser().parse_args(
        ["sweep", "paper_example1", "--delay-periods", "1", "--encoder-resolution", "1e-3"]
    )
    prep, changes = _prepare("paper_example1", None, None, None, args)
    sc = prep.scenario
    assert sc.options.delay_periods == 1 and sc.options.encoder_resolution == 1e-3
    assert changes == {"delay_periods": 1, "encoder_resolution": 1e-3}
    settings = SweepSettings("x", ("li_cai",), 2, 0, "log", 0.01, 10.0, None, None, 1,
                             (1e-3, 2e-3), None)  # fmt: skip
    assert SweepSettings.from_json(settings.to_json(), "here") == settings


def test_the_run_header_names_non_ideal_sensors():
    from ftsmc_pin.cli import _sensor_line
    from ftsmc_pin.simulate import SimulationOptions

    assert _sensor_line(SimulationOptions(duration=1.0)) == ""
    line = _sensor_line(
        SimulationOptions(duration=1.0, delay_periods=1, encoder_resolution=(1e-4, 2e-4),
                          actuator_time_constant=0.002)
    )  # fmt: skip
    assert line == (
        "sensors and actuators: delay 1 period, encoder counts of [0.0001, 0.0002] rad (m), "
        "actuator lag 0.002 s"
    )


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--delay-periods", "-1"], "--delay-periods -1: give an integer >= 0"),
        (["--delay-periods", "1.5"], "argument --delay-periods: invalid int value"),
        (["--encoder-resolution", "0"], "argument --encoder-resolution: 0 must be a finite"),
        (["--actuator-time-constant", "nan"], "--actuator-time-constant: nan must be a finite"),
    ],
)
def test_bad_sensor_flags_are_refused(argv, named, capsys):
    assert named in _error(["run", *argv, "--no-plots"], capsys)


# --------------------------------------------------------------------------------------------
# numbers: a boolean or a string is never one


@pytest.mark.parametrize(
    ("table", "named"),
    [
        ({"type": "circle", "radius": True}, "invalid radius = True: must be a real number"),
        ({"type": "circle", "radius": "0.1"}, "invalid radius = '0.1'"),
        ({"type": "circle", "radius": 0.05, "tolerance": True}, "invalid tolerance = True"),
        ({"type": "circle", "radius": 0.05, "period": "4"}, "invalid period = '4'"),
        ({"type": "circle", "radius": 0.05, "centre": [0, True, 0]}, "not a boolean"),
        ({"type": "line", "length": 0.1, "direction": [0, 0, "1"]}, "not a string"),
        ({"type": "circle", "radius": 0.05, "posture_cost": -1}, "invalid posture_cost = -1"),
        ({"type": "circle", "radius": 0.05, "posture_cost": math.nan}, "posture_cost = nan"),
        ({"type": "circle", "radius": 0.05, "orientation_cost": math.nan}, "orientation_cost"),
        ({"type": "circle", "radius": 0.05, "orientation_cost": -0.5}, "orientation_cost = -0.5"),
        ({"type": "circle", "radius": 0.05, "orientation_cost": True}, "orientation_cost = True"),
        ({"type": "circle", "radius": 0.05, "start": [True, 0.0]}, "invalid start"),
        (
            {"type": "waypoints", "times": [0, 1], "positions": [[0, 0, 0], [0, 0, True]]},
            "invalid positions",
        ),
    ],
)
def test_task_space_numbers_are_numbers(arm, table, named):
    """In a path reference, ``radius = true`` used to run a 1 m circle, and ``tolerance =
    true`` disabled the path check; a NaN cost was reported as "q_pin must be finite". Each is
    refused by its key, before any inverse kinematics."""
    with pytest.raises(ScenarioError, match=re.escape(named)):
        reference_from_dict(table, nv=2, robot=arm, duration=1.0, dt=1e-3)


@pytest.mark.parametrize(
    "table",
    [
        {"type": "constant", "q": [True, 0.0]},
        {"type": "within_limits", "lower": [-1, -1], "upper": [1, 1], "margin": "0.1"},
        {"type": "within_limits", "lower": [-1, -1], "upper": [1, True]},
        {"type": "within_limits", "lower": [-1, -1], "upper": [1, 1], "amplitude": True},
        {"type": "quintic", "times": [0, True], "waypoints": [[0, 0], [1, 1]]},
        {"type": "sinusoids", "nv": True},
        {"type": "sinusoids", "nv": 2, "terms": [{"joint": 0, "amplitude": True, "omega": 1}]},
        {"type": "sinusoids", "nv": 2, "terms": [{"joint": 0, "amplitude": 1, "omega": "1"}]},
        {"type": "sinusoids", "offset": [0.0, "1"]},
    ],
)
def test_joint_reference_numbers_are_numbers(table):
    with pytest.raises(ScenarioError, match=r"boolean|string|must be a real number|integer"):
        reference_from_dict(table, nv=2)


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"initial": {"q": [True]}}, "[initial] q"),
        ({"initial": {"offset": "0.1"}}, "[initial] offset"),
        ({"simulation": {"torque_limit": [True]}}, "[simulation] torque_limit"),
        ({"simulation": {"noise_q": math.nan}}, "[simulation] noise_q = nan"),
        ({"simulation": {"noise_v": math.inf}}, "[simulation] noise_v = inf"),
        ({"duration": True}, "top level duration must be a number"),
        ({"metrics": {"band": "0.01"}}, "[metrics] band must be a number"),
        ({"initial_conditions": [{"q": [0.0], "v": [False]}]}, "case1 v"),
    ],
)
def test_scenario_numbers_are_numbers(changes, named):
    with pytest.raises(ScenarioError, match=re.escape(named)):
        parse_scenario({**PENDULUM, **changes})


def test_perturbation_and_model_toml_vectors_are_numbers(tmp_path):
    with pytest.raises(PerturbationError, match="payload_offset must be three finite numbers"):
        fp.Perturbation(payload_offset=(0.0, True, 0.0))
    with pytest.raises(PerturbationError, match="com_offset"):
        fp.Perturbation(com_offset={"link1": ["0", 0, 0]})
    folder = tmp_path / "arm"
    shutil.copytree(ARM, folder)
    toml = folder / "model.toml"
    toml.write_text(toml.read_text().replace("gravity = 9.8", "gravity = [0, 0, true]"))
    with pytest.raises(ModelConfigError, match="gravity must be a magnitude"):
        fp.load_robot(folder)


def test_the_shared_reader_refuses_what_numpy_would_convert():
    """``np.array(True, dtype=float)`` is 1.0 and ``np.array("1.5", dtype=float)`` is 1.5: the
    one reader refuses both, anywhere in a nested list, and names the entry that is not
    finite."""
    from ftsmc_pin.validation import integer, real_array

    np.testing.assert_array_equal(real_array("x", [1, 2.5]), [1.0, 2.5])
    np.testing.assert_array_equal(real_array("x", 3), [3.0])
    for bad in (True, "1.5", [1.0, True], [[1.0], ["2"]], np.array([True]), None):
        with pytest.raises(InvalidParameter, match=r"invalid x = "):
            real_array("x", bad, ndim=None)
    with pytest.raises(InvalidParameter, match=r"entry 1 is nan"):
        real_array("x", [0.0, math.nan])
    assert real_array("x", [-math.inf, 1.0], finite=False)[0] == -math.inf
    with pytest.raises(InvalidParameter, match=r"must have 3 entries"):
        real_array("x", [1.0, 2.0], size=3)
    assert integer("n", 3) == 3
    for bad in (True, 3.0, "3"):
        with pytest.raises(InvalidParameter, match="must be an integer"):
            integer("n", bad)


# --------------------------------------------------------------------------------------------
# the new [simulation] keys and the [campaign] table


def test_sensor_and_actuator_keys_become_the_simulation_options():
    sc = parse_scenario(
        {**PENDULUM, "simulation": {"delay_periods": 2, "encoder_resolution": [1e-4],
                                    "actuator_time_constant": [2e-3, 3e-3]}}
    )  # fmt: skip
    assert sc.options.delay_periods == 2
    assert sc.options.encoder_resolution == 1e-4  # a one-entry list: every joint
    assert sc.options.actuator_time_constant == (2e-3, 3e-3)
    ideal = parse_scenario(PENDULUM).options
    assert (ideal.delay_periods, ideal.encoder_resolution, ideal.actuator_time_constant) == (
        0,
        None,
        None,
    )


@pytest.mark.parametrize(
    ("simulation", "named"),
    [
        ({"delay_periods": True}, "delay_periods must be an integer, got True"),
        ({"delay_periods": 1.0}, "delay_periods must be an integer, got 1.0"),
        ({"delay_periods": -1}, "delay_periods = -1 must be an integer >= 0"),
        ({"encoder_resolution": True}, "encoder_resolution = True"),
        ({"encoder_resolution": "1e-3"}, "not a string"),
        ({"encoder_resolution": [1e-3, 0.0]}, "every entry must be > 0"),
        ({"actuator_time_constant": -1e-3}, "every entry must be > 0"),
        ({"actuator_time_constant": math.nan}, "actuator_time_constant = nan"),
    ],
)
def test_bad_sensor_and_actuator_keys_are_refused(simulation, named):
    with pytest.raises(ScenarioError, match=re.escape(named)):
        parse_scenario({**PENDULUM, "simulation": simulation})


def test_a_per_joint_option_must_have_one_value_per_joint():
    from ftsmc_pin.scenario import prepare

    data = {**PENDULUM, "simulation": {"encoder_resolution": [1e-3, 1e-3]}}
    with pytest.raises(
        ScenarioError, match="encoder_resolution has 2 entries but the system has 1"
    ):
        prepare(parse_scenario(data))


def test_a_campaign_and_a_tune_table_are_accepted_and_ignored_by_run():
    """``[campaign]`` and ``[tune]`` are read by their commands; the scenario reader checks
    only that each is a table."""
    with_tables = parse_scenario(
        {**PENDULUM, "campaign": {"simulation.noise_q": {"uniform": [0, 1e-3]}}, "tune": {}}
    )
    assert with_tables.options == parse_scenario(PENDULUM).options
    with pytest.raises(ScenarioError, match="campaign must be a table"):
        parse_scenario({**PENDULUM, "campaign": 3})


# --------------------------------------------------------------------------------------------
# the default perturbation is never silent


def _robot_scenario(perturbation):
    from ftsmc_pin.scenario import prepare

    data = {
        "duration": 0.01,
        "system": {"source": "ur5", "perturbation": perturbation},
        "reference": {"type": "within_limits"},
        "controllers": [{"type": "computed_torque"}],
    }
    return prepare(parse_scenario(data))


def test_a_missing_default_perturbation_is_said():
    """UR5 declares no default perturbation: ``perturbation = "default"`` gives a plant equal
    to the model, and the system says so (the run header prints it and the run info records
    it as ``meta["plant_note"]``)."""
    from ftsmc_pin.scenario.build import NO_DEFAULT_PERTURBATION

    prep = _robot_scenario("default")
    assert prep.system.perturbation is None
    assert prep.system.plant_note.startswith(NO_DEFAULT_PERTURBATION)
    assert "plant = model: this robot declares no default perturbation" in NO_DEFAULT_PERTURBATION
    named = _robot_scenario({"name": "heavy", "payload_mass": 1.0})
    assert named.system.plant_note == "plant = model + perturbation 'heavy': payload 1 kg on " \
        "the end effector"  # fmt: skip
    assert _robot_scenario("none").system.plant_note.startswith("plant = model (perturbation")


def test_the_run_header_and_the_run_info_name_the_plant(tmp_path, capsys):
    """The two-link arm's default is named in the header and in each result's meta; a run
    of the default --robot scenario prints the perturbation it uses."""
    from ftsmc_pin.result import Result

    out = tmp_path / "run"
    argv = ["run", "--duration", "0.01", "--no-plots", "--no-html", "--controller", "ftsmc"]
    assert main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    line = "plant = model + its default perturbation 'heavier_link2_with_friction'"
    assert line in printed
    meta = Result.load(out / "ftsmc.npz").meta
    assert meta["plant_note"].startswith(line)
    assert meta["perturbation"]["name"] == "heavier_link2_with_friction"


# --------------------------------------------------------------------------------------------
# URDF and MJCF


def test_a_controlled_mimic_joint_is_refused_and_a_locked_one_is_fine():
    """The Panda's second finger mimics the first: controlled, it is refused naming both; the
    default scenario's loader locks it with a reading."""
    with pytest.raises(UnsupportedJoint, match=r"'panda_finger_joint2' mimics 'panda_finger"):
        fp.load_robot("panda", lock=[])
    assert fp.load_robot("panda", lock=["panda_finger_joint2"]).nv == 8
    locked = fp.load_robot("panda", lock=[], lock_mimics=True)
    assert "panda_finger_joint2" not in locked.joint_names and locked.nv == 8
    assert any("mimic joint(s) panda_finger_joint2 locked" in r for r in locked.readings)


def _arm_with_axis(tmp_path: Path, xyz: str) -> Path:
    folder = tmp_path / "arm"
    shutil.copytree(ARM, folder)
    urdf = folder / "two_link_arm.urdf"
    urdf.write_text(urdf.read_text().replace('<axis xyz="0 -1 0"/>', f'<axis xyz="{xyz}"/>', 1))
    return folder


@pytest.mark.parametrize("xyz", ["0 -1e-300 0", "0 -1e300 0", "0 -3 0"])
def test_a_tiny_or_huge_axis_is_normalized(tmp_path, xyz):
    """The docs promise an axis of any non-zero length is normalized: ``0 -1e-300 0`` used to
    be called "the zero vector" (the norm underflows), and Pinocchio then kept it as given (a
    joint moving nothing). The joint's motion is the unit axis's: the model equals the
    shipped one (M(q) to 1e-12 of its norm, the same at any q by construction: only the axis
    differs)."""
    robot = fp.load_robot(_arm_with_axis(tmp_path, xyz))
    assert any("normalized to '0 -1 0'" in r for r in robot.readings)
    shipped = fp.load_robot("two_link_arm")
    q = np.array([0.3, -0.7])
    mass = pin.crba(robot.model, robot.model.createData(), robot.configuration(q))
    expected = pin.crba(shipped.model, shipped.model.createData(), shipped.configuration(q))
    np.testing.assert_allclose(mass, expected, rtol=0, atol=1e-12 * np.linalg.norm(expected))


def test_only_the_zero_axis_is_the_zero_vector(tmp_path):
    from ftsmc_pin.errors import UrdfError

    with pytest.raises(UrdfError, match="is the zero vector"):
        fp.load_robot(_arm_with_axis(tmp_path, "0 0 0"))


def test_a_tiny_line_direction_is_normalized():
    """A task-space line's ``direction`` of (0, 0, 1e-300) is the unit z axis."""
    assert LinePath(0.1, direction=(0.0, 0.0, 1e-300)).direction == (0.0, 0.0, 1.0)
    with pytest.raises(InvalidParameter, match="zero vector"):
        LinePath(0.1, direction=(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("old", "new", "named"),
    [
        ('ctrlrange="-1000 1000"/>', 'ctrlrange="0 1000"/>', 'ctrlrange = "0 1000"'),
        ('ctrlrange="-1000 1000"/>', 'ctrlrange="-1000 0"/>', 'ctrlrange = "-1000 0"'),
        ('joint="joint1" gear="1"', 'joint="joint1" gear="0"', "gear = 0"),
        (
            'ctrlrange="-1000 1000"/>',
            'ctrlrange="-1000 1000" forcelimited="true" forcerange="0 50"/>',
            'forcerange = "0 50"',
        ),
    ],
)
def test_an_actuator_that_cannot_push_both_ways_is_refused(arm, tmp_path, old, new, named):
    """An MJCF actuator with a one-sided range (legal in MuJoCo) or a zero gear used to give
    its joint a 0 N·m limit for the whole run: refused, naming the actuator and the joint."""
    from ftsmc_pin.mujoco.model import build_model

    mjcf = tmp_path / "arm.xml"
    mjcf.write_text((ARM / "two_link_arm.xml").read_text().replace(old, new, 1))
    with pytest.raises(MjcfMismatch, match=re.escape(named)) as info:
        build_model(arm, mjcf)
    assert "actuator 'motor1' on joint 'joint1'" in str(info.value)
    assert build_model(arm, ARM / "two_link_arm.xml").model.nu == 2  # the shipped one loads


# --------------------------------------------------------------------------------------------
# task space


def test_a_circle_out_of_a_planar_arms_plane_is_unreachable(arm):
    """The two-link arm moves its end effector in the xz plane only; a circle in the xy plane
    leaves it at once. That is unreachable, not a singularity (the arm is not singular: its
    Jacobian spans the plane at every configuration)."""
    with pytest.raises(PathNotFollowed) as info:
        TaskSpaceReference(arm, CirclePath(0.05), duration=1.0, start=[0.3, 0.6],
                           orientation_cost=0.0)  # fmt: skip
    assert info.value.cause.startswith("unreachable: the joints move the frame")
    assert "in a plane only" in info.value.cause
    # the same circle in the arm's plane is followed
    ref = TaskSpaceReference(arm, CirclePath(0.05, plane="xz"), duration=0.2, start=[0.3, 0.6],
                             orientation_cost=0.0)  # fmt: skip
    assert ref.residual <= ref.tolerance


@pytest.mark.parametrize(
    ("system", "reference", "named"),
    [
        ({"source": ""}, {"type": "paper_eq51"}, "[system] source must be a robots/ folder"),
        ({"source": "ur5", "package_dirs": [""]}, {"type": "paper_eq51"}, "package_dirs"),
        (
            {"source": "two_link_arm", "plant": {"engine": "mujoco", "mjcf": ""}},
            {"type": "paper_eq51"},
            "[system.plant] mjcf must be the path of an MJCF file",
        ),
        ({"source": "two_link_arm"}, {"type": "csv", "path": " "}, "is not a file path"),
    ],
)
def test_an_empty_path_in_a_scenario_is_refused(system, reference, named):
    """The scenario file's path keys refuse an empty string as the command line does."""
    from ftsmc_pin.scenario import prepare

    data = {**PENDULUM, "system": system, "reference": reference}
    with pytest.raises(ScenarioError, match=re.escape(named)):
        prepare(parse_scenario(data))


def test_a_locked_joint_value_is_a_number():
    """``locked_configuration = { joint2 = true }`` used to lock the joint at 1 rad."""
    with pytest.raises(InvalidParameter, match=r"locked_configuration\['joint2'\] = True"):
        fp.load_robot("two_link_arm", lock=["joint2"], locked_configuration={"joint2": True})
    assert fp.load_robot("two_link_arm", lock=["joint2"], locked_configuration={"joint2": 0.5})


@pytest.mark.parametrize("workers", ["0", "-3"])
def test_sweep_workers_below_one_are_refused_before_the_folder_is_made(workers, capsys, tmp_path):
    argv = [
        "sweep",
        "paper_example1",
        "--n",
        "2",
        "--workers",
        workers,
        "--out",
        str(tmp_path / "s"),
    ]
    assert f"--workers {workers}: give a number of processes >= 1" in _error(argv, capsys)
    assert not (tmp_path / "s").exists()


def test_a_perturbation_describes_each_change():
    """The run header's line: the name and every field that differs from the model."""
    pert = fp.Perturbation(name="x", mass_scale={"link2": 1.2}, payload_mass=0.5,
                           payload_frame="tool", viscous_friction=(0.5, 0.25),
                           random_percent=5, seed=3)  # fmt: skip
    assert pert.describe() == (
        "'x': mass ×{link2 1.2}, payload 0.5 kg on tool, viscous friction [0.5, 0.25], ±5 % "
        "random inertial error (seed 3)"
    )
    assert fp.Perturbation(name="none").describe() == "'none': no change"


@pytest.mark.parametrize("frame", ["", 3, True])
def test_a_path_frame_name_is_a_string(arm, frame):
    """``frame = ""`` (or a number) used to fall back to the end effector without a word."""
    with pytest.raises(ScenarioError, match="must be a frame name"):
        reference_from_dict({"type": "circle", "radius": 0.05, "frame": frame}, nv=2, robot=arm,
                            duration=1.0, dt=1e-3)  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"lock": "joint2"}, "invalid lock = 'joint2': must be a list of joint names"),
        ({"joints": ["joint1", 3]}, "invalid joints = ['joint1', 3]"),
        ({"lock": ["joint2"], "locked_configuration": [0.1]}, "must be a table joint name"),
    ],
)
def test_joint_lists_are_lists_of_names(kwargs, named):
    """``lock = "joint2"`` used to be read letter by letter ("joint 'j' not found"), and a
    list for locked_configuration crashed."""
    with pytest.raises(InvalidParameter, match=re.escape(named)):
        fp.load_robot("two_link_arm", **kwargs)


@pytest.mark.parametrize("line", ["end_effector_frame = 3", 'end_effector_frame = ""'])
def test_model_toml_names_are_strings(tmp_path, line):
    folder = tmp_path / "arm"
    shutil.copytree(ARM, folder)
    toml = folder / "model.toml"
    text = "\n".join(x for x in toml.read_text().splitlines() if "end_effector_frame" not in x)
    toml.write_text(f"{line}\n{text}\n")
    with pytest.raises(ModelConfigError, match="end_effector_frame must be a non-empty string"):
        fp.load_robot(folder)
