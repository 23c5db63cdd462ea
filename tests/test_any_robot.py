"""Any URDF: the FTSMC tracks real manipulators under a perturbed payload (the default robot
scenario of ``ftsmc-pin run --robot``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ftsmc_pin.errors import JointNotFound, RobotNotFound
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared

MIXED = Path(__file__).parent / "data" / "mixed_arm" / "urdf" / "mixed_arm.urdf"


@pytest.mark.parametrize("source", ["ur5", "panda"])
def test_ftsmc_tracks_real_arms_under_payload(source):
    """UR5 and Panda (fingers locked), 1 kg payload and friction unknown to the controller,
    URDF torque limits: steady-state RMS error (t ≥ T/2 of 4 s) below 1e-3 rad."""
    prep = prepare(robot_scenario(source, duration=4.0), controllers=["ftsmc"])
    assert prep.system.plant.perturbation.payload_mass == 1.0
    if source == "panda":
        assert "panda_finger_joint1" not in prep.system.joint_names
        assert prep.system.model.nv == 7
    res = run_prepared(prep, "ftsmc")
    m = compute_metrics(res)
    assert m.status == "completed"
    assert m.rms_error_rad < 1e-3, m.rms_error_rad
    limit = np.asarray(prep.options.torque_limit)
    assert np.all(np.abs(res.tau) <= limit + 1e-12)  # the applied torque respects the URDF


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
