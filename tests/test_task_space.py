"""Task-space references: a frame's path through pink's IK and a quintic spline.

Every check compares with the path's closed form (a circle: c + r(cos ωt, sin ωt, 0)), through
Pinocchio's kinematics evaluated here, not through the reference's own helpers.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import ftsmc_pin as fp
from ftsmc_pin.errors import InvalidParameter, PathNotFollowed, ScenarioError
from ftsmc_pin.reference import CirclePath, TaskSpaceReference, WaypointPath, reference_from_dict
from ftsmc_pin.scenario import ControllerSpec, prepare, robot_scenario, run_prepared

RADIUS = 0.05  # [m]: a circle of 10 cm diameter
PERIOD = 4.0  # [s]: one turn
DT = 1e-3  # [s]
#: The Panda's usual ready pose [rad] (its zero is near a wrist singularity).
PANDA_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
START = {"ur5": None, "panda": PANDA_READY}


def _frame_kinematics(robot, frame: str, q, v=None, a=None):
    """Frame position [m], velocity [m/s] and classical acceleration [m/s²] by Pinocchio."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    zero = np.zeros(robot.nv)
    pin.forwardKinematics(
        model, data, robot.configuration(q), zero if v is None else v, zero if a is None else a
    )
    pin.updateFramePlacements(model, data)
    frame_ref = pin.LOCAL_WORLD_ALIGNED
    return (
        data.oMf[fid].translation.copy(),
        pin.getFrameVelocity(model, data, fid, frame_ref).linear.copy(),
        pin.getFrameClassicalAcceleration(model, data, fid, frame_ref).linear.copy(),
    )


def _circle(ref: TaskSpaceReference, t: np.ndarray):
    """The closed form of the default circle (xy plane, through the start position)."""
    p0, _, _ = _frame_kinematics(ref.robot, ref.frame, ref.start)
    w = 2.0 * math.pi / PERIOD
    c = p0 - np.array([RADIUS, 0.0, 0.0])
    cos, sin, zero = np.cos(w * t), np.sin(w * t), np.zeros_like(t)
    pos = c + RADIUS * np.stack([cos, sin, zero], axis=1)
    vel = RADIUS * w * np.stack([-sin, cos, zero], axis=1)
    acc = -RADIUS * w * w * np.stack([cos, sin, zero], axis=1)
    return pos, vel, acc


@pytest.fixture(scope="module", params=["ur5", "panda"])
def circle(request):
    """The robot's default scenario with a 10 cm circle in 4 s, its FTSMC in both
    discretizations (the IK runs once per robot)."""
    name = request.param
    sc = robot_scenario(name, duration=PERIOD, circle=RADIUS, circle_period=PERIOD)
    reference = dict(sc.reference)
    if START[name] is not None:
        reference["start"] = START[name]
    ftsmc = [
        ControllerSpec("ftsmc", f"ftsmc_{d}", {"preset": "example2", "discretization": d})
        for d in ("implicit", "explicit")
    ]
    sc = replace(sc, reference=reference, controllers=tuple(ftsmc))
    return prepare(sc)


def test_reference_stays_on_the_circle_at_every_sample(circle):
    """y_des puts the end effector within 1e-5 m of the circle at every control sample and
    midpoint; ẏ_des and ÿ_des give the circle's velocity and acceleration through J and J̇."""
    ref = circle.system.reference
    assert isinstance(ref, TaskSpaceReference)
    t = np.arange(0.0, PERIOD + DT / 4, DT / 2)
    q, v, a = ref.sample_many(t)
    pos, vel, acc = _circle(ref, t)
    got = np.array([_frame_kinematics(ref.robot, ref.frame, *x) for x in zip(q, v, a, strict=True)])
    distance = np.linalg.norm(got[:, 0] - pos, axis=1)
    assert distance.max() <= 1e-5, distance.max()
    # the IK converges to 1e-11 m per sample; the quintic spline between samples adds
    # O(dt^6) of a smooth path: both far below the 1e-5 m the reference promises
    assert distance.max() < 1e-8
    # velocity (|ṗ| = rω = 7.9 cm/s): node errors of 1e-11 m differentiate to ~1e-8 m/s
    assert np.abs(got[:, 1] - vel).max() < 1e-6
    # acceleration (|p̈| = rω² = 0.12 m/s²): the same errors twice differentiated, ~1e-5
    assert np.abs(got[:, 2] - acc).max() < 1e-3
    assert ref.residual <= 1e-5


def test_ftsmc_follows_the_circle_within_a_tenth_of_a_millimetre(circle):
    """After settling (t ≥ T/2) the end effector stays within 0.1 mm of the circle with the
    FTSMC, implicit and explicit, on the perturbed plant; the metrics report the same error."""
    ref = circle.system.reference
    for name in circle.controllers:
        res = run_prepared(circle, name)
        assert res.completed, res.message
        steady = res.t >= 0.5 * PERIOD
        pos, _, _ = _circle(ref, res.t[steady])
        ee = np.array([_frame_kinematics(ref.robot, ref.frame, q)[0] for q in res.q[steady]])
        error_mm = 1e3 * np.linalg.norm(ee - pos, axis=1)
        assert error_mm.max() <= 0.1, (name, error_mm.max())
        m = fp.compute_metrics(res)
        assert m.ee_max_error_mm == pytest.approx(error_mm.max(), rel=1e-6, abs=1e-9)
        assert m.ee_rms_error_mm == pytest.approx(np.sqrt(np.mean(error_mm**2)), rel=1e-6, abs=1e-9)


def test_a_3_m_circle_on_the_ur5_is_refused_with_time_and_distance():
    """A circle of 3 m radius leaves the UR5's reach (0.85 m): PathNotFollowed names when,
    how far and why."""
    robot = fp.load_robot("ur5")
    with pytest.raises(PathNotFollowed) as info:
        TaskSpaceReference(robot, CirclePath(3.0, PERIOD), duration=PERIOD)
    err = info.value
    assert 0.0 < err.time < PERIOD and err.distance > 1e-5
    assert err.cause.startswith(("unreachable", "joint limit", "singularity"))
    assert f"t = {err.time:.4g} s" in str(err) and f"{err.distance:.3g} m" in str(err)


def test_waypoint_times_must_increase():
    """A waypoint list whose times do not increase is refused, from Python and from a
    scenario table."""
    positions = [[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]]
    for times in ([0.0, 1.0, 1.0], [0.0, 2.0, 1.0]):
        with pytest.raises(InvalidParameter, match="strictly increasing"):
            WaypointPath(times=times, positions=positions)
    robot = fp.load_robot("ur5")
    table = {"type": "waypoints", "times": [0.0, 1.0, 0.5], "positions": positions}
    with pytest.raises(ScenarioError, match="strictly increasing"):
        reference_from_dict(table, nv=robot.nv, robot=robot, duration=1.0, dt=DT)


def test_scenario_tables_are_checked():
    """Unknown keys are refused with the valid ones listed; a task-space type needs a robot."""
    robot = fp.load_robot("ur5")
    with pytest.raises(ScenarioError, match="valid keys"):
        reference_from_dict(
            {"type": "circle", "radius": 0.05, "speed": 1}, robot=robot, duration=1.0, dt=DT
        )
    with pytest.raises(ScenarioError, match="needs a robot"):
        reference_from_dict({"type": "circle", "radius": 0.05}, nv=2)


def test_cli_circle_writes_the_task_space_figure_and_metrics(tmp_path, capsys):
    """`ftsmc-pin run --robot ur5 --circle R` writes task_space.png and the end-effector
    error into metrics.json and the table; --circle without --robot is a usage error."""
    import json

    from ftsmc_pin.cli import main

    out = tmp_path / "run"
    argv = ["run", "--robot", "ur5", "--circle", "0.05", "--duration", "1", "--out", str(out)]
    assert main([*argv, "--controller", "ftsmc", "--no-html", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "EE RMS t≥T/2 [mm]" in printed and "circle of radius 0.05 m" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert 0.0 < metrics["ftsmc"]["ee_max_error_mm"] <= 0.1
    assert (out / "task_space.png").stat().st_size > 0
    assert main(["run", "--circle", "0.05", "--out", str(tmp_path / "x")]) == 2
    assert "--circle applies only with --robot" in capsys.readouterr().err


def test_viewer_draws_the_commanded_path(tmp_path, monkeypatch):
    """The HTML animation (and the live view, through the same Scene) draws the target path it
    is given as the desired trace, next to the traced end effector."""
    from ftsmc_pin import viewer
    from ftsmc_pin.result import Result
    from ftsmc_pin.viewer.scene import Scene

    robot = fp.load_robot("two_link_arm")
    t = np.arange(0.0, 1.0 + 1e-9, 0.01)
    q = np.column_stack([0.3 * np.sin(t), 0.2 * np.cos(t)])
    zero = np.zeros_like(q)
    arrays = dict(q=q, v=zero, q_des=q, v_des=zero, a_des=zero, tau=zero, tau_cmd=zero)
    arrays.update(tau_d=zero, a=zero, s=zero, d_hat=zero, d_true=zero, obs_error=zero)
    result = Result(t=t, **arrays, controller="ftsmc", dt=0.01)
    # a target away from the end effector at q_des: only a drawn target can match it
    target = np.column_stack([0.5 + 0.1 * np.cos(t), 0.1 * np.sin(t), 0.2 + 0 * t])
    drawn = []
    original = Scene.set_traces

    def spy(self, k, actual, desired):
        drawn.append((actual, desired))
        return original(self, k, actual, desired)

    monkeypatch.setattr(Scene, "set_traces", spy)
    fps = 25.0  # export_animation's frame rate: the page shows the robot at these frames only
    viewer.export_animation([result], robot, tmp_path / "a.html", target=target, fps=fps)
    ((actual, desired),) = drawn
    # the drawn target is the given one, thinned to about one point per frame: its rows are
    # target rows in order, from the first to within one thinning step of the last
    rows = [int(np.flatnonzero((target == p).all(axis=1))[0]) for p in desired]
    step = rows[1] - rows[0]
    assert rows[0] == 0 and np.all(np.diff(rows) == step) and len(target) - 1 - rows[-1] < step
    # the traced end effector: at each frame t_i = i / fps, q linearly interpolated there
    frames = np.arange(int(math.ceil(t[-1] * fps - 1e-9)) + 1) / fps
    q_frames = np.column_stack([np.interp(frames, t, q[:, j]) for j in range(q.shape[1])])
    tip = np.array([robot.frame_position(x) for x in q_frames])
    np.testing.assert_allclose(actual, tip, atol=1e-12)
    # the live view draws it too (a recording window stands in for the meshcat server)
    import meshcat

    from ftsmc_pin.viewer.page import _SceneRecorder

    class Recording:
        visualizer = meshcat.Visualizer(window=_SceneRecorder())

    drawn.clear()
    viewer.play(Recording(), [result], robot, speed=1000.0, target=target)
    np.testing.assert_array_equal(drawn[0][1], target)
    with pytest.raises(fp.ViewerError, match="target must be an"):
        viewer.export_animation([result], robot, tmp_path / "b.html", target=target[:, :2])


def test_a_joint_at_its_limit_is_named():
    """From the pose ready_configuration picks on the Panda, a 10 cm circle drives joint 3
    (range ±2.8973 rad) into its limit: refused with the cause 'joint limit' naming it.

    Where the joint stops depends on the last bits of the IK's linear algebra: 0.0067 rad
    from its limit with OpenBLAS's SkylakeX kernel, 0.014 rad with its Haswell kernel (an
    AVX2 machine), on either side of the 0.01 rad margin. Both are held by the limit in the
    failing sample, which is what names the joint.
    """
    robot = fp.load_robot("panda", lock=["panda_finger_joint1", "panda_finger_joint2"])
    with pytest.raises(PathNotFollowed) as info:
        TaskSpaceReference(robot, CirclePath(RADIUS, PERIOD), duration=PERIOD)
    assert info.value.cause.startswith("joint limit") and "panda_joint3" in info.value.cause


def test_held_by_limit_is_the_active_row_of_pinks_limit():
    """A joint counts as held when the IK step reaches the largest one pink's limit allows,
    gain × distance to the limit (gain 0.5): at the bound held, 1 % short of it not held, and
    the same step away from the limit not held, at an upper and at a lower limit."""
    from pink import Configuration
    from pink.limits import ConfigurationLimit

    from ftsmc_pin.reference.task_space import _held_by_limit

    robot = fp.load_robot("ur5")
    model = robot.model
    lower, upper = robot.position_limits
    q = 0.5 * (lower + upper)
    q[1] = upper[1] - 0.2  # 0.2 rad below joint 2's upper limit
    q[4] = lower[4] + 0.4  # 0.4 rad above joint 5's lower limit
    config = Configuration(model, model.createData(), robot.configuration(q))
    limit = ConfigurationLimit(model)
    dt = 1e-3
    v = np.zeros(robot.nv)
    v[1], v[4] = 0.5 * 0.2 / dt, -0.5 * 0.4 / dt
    np.testing.assert_array_equal(np.flatnonzero(_held_by_limit(limit, config, v, dt)), [1, 4])
    np.testing.assert_array_equal(np.flatnonzero(_held_by_limit(limit, config, 0.99 * v, dt)), [])
    np.testing.assert_array_equal(np.flatnonzero(_held_by_limit(limit, config, -v, dt)), [])


def test_panda_waypoint_scenario_reaches_its_poses():
    """The shipped panda_waypoints scenario (shortened to 2.5 s) runs: y_des puts the hand at
    the waypoint poses at their times (positions from the start, rotations in the hand's
    axes), and the implicit FTSMC follows within 0.1 mm after T/2."""
    from ftsmc_pin.scenario import load_scenario

    prep = prepare(load_scenario("panda_waypoints"), controllers=["ftsmc"], duration=2.5)
    ref = prep.system.reference
    model, data = ref.robot.model, ref.robot.model.createData()
    fid = model.getFrameId(ref.frame)

    def pose(q):
        pin.framesForwardKinematics(model, data, ref.robot.configuration(q))
        return data.oMf[fid].copy()

    start = pose(np.array(PANDA_READY))
    for t, offset, rpy in (
        (1.0, [0.06, 0, 0], [0, 0, 0.3]),
        (2.0, [0.06, 0.06, -0.04], [0.2, 0, 0.3]),
    ):
        got = pose(ref.sample(t).q)
        np.testing.assert_allclose(got.translation, start.translation + offset, atol=1e-5)
        want = start.rotation @ pin.rpy.rpyToMatrix(*rpy)
        # the orientation is tracked by the same IK (cost 1/rad) to its 1e-10 rad stop
        assert np.linalg.norm(pin.log3(want.T @ got.rotation)) < 1e-6
    res = run_prepared(prep, "ftsmc")
    assert res.completed and 0.0 < fp.compute_metrics(res).ee_max_error_mm <= 0.1
