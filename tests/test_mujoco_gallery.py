"""Every robot of the gallery that runs on the Pinocchio plant (all 31 fixed-base robots of
example-robot-data, three with the explicit inertia repair, baxter at its searched home) runs on
the MuJoCo plant built from the same URDF: the same q̈ at random states (so the same closed
loop), and on a few of them the default scenario's 2 s run settles at the same time
(docs/mujoco.md, "Measured")."""

from __future__ import annotations

import contextlib
import functools
import io
from dataclasses import replace

import numpy as np
import pytest
from test_any_robot import EXPECTED

from ftsmc_pin.gallery import NEEDS_INERTIA_REPAIR
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared

#: The whole gallery on MuJoCo, robot by robot (over a minute here): `.ci/run` runs it.
pytestmark = pytest.mark.slow

#: Every robot whose default scenario settles on the Pinocchio plant (with the repair if needed).
SETTLES = sorted(name for name, outcome in EXPECTED.items() if outcome.startswith("settles"))

#: The FTSMC's settling time [s] of the default scenario on the Pinocchio plant (docs/robots.md's
#: gallery), for the robots run closed loop here (tiago_no_hand: the lightest link, 4e-6 kg·m²;
#: allegro_left_hand: four links with repaired inertias, 1 s of wall time).
SETTLING = {"ur5": 0.29, "panda": 0.29, "tiago_no_hand": 0.50, "allegro_left_hand": 0.29}


@functools.cache  # built once per robot for both tests; never modified
def _prepared(name, duration=2.0):
    with contextlib.redirect_stderr(io.StringIO()):
        sc = robot_scenario(name, duration=duration, repair_inertia=name in NEEDS_INERTIA_REPAIR)
        return prepare(sc, controllers=["ftsmc"])


@pytest.mark.parametrize("name", SETTLES)
def test_mujoco_plant_has_pinocchios_dynamics(name):
    """MuJoCo's q̈ of the default scenario's plant (payload and friction included, locked
    joints fused, repaired inertias) equals Pinocchio's within 1e-9 of its size at five random
    states."""
    prep = _prepared(name)
    plant = prep.system.plant
    mj = mujoco_plant(prep.system.robot, plant.perturbation, MujocoOptions())
    rng = np.random.default_rng(0)
    lower, upper = prep.system.robot.position_limits
    for _ in range(5):
        lo = np.where(np.isfinite(lower), lower, -np.pi)
        hi = np.where(np.isfinite(upper), upper, np.pi)
        q = rng.uniform(lo, np.maximum(lo, hi))
        v = rng.uniform(-1.0, 1.0, plant.nv)
        tau = (
            0.1 * rng.uniform(-1.0, 1.0, plant.nv) * np.minimum(prep.system.robot.effort_limit, 10)
        )
        a, b = plant.forward_dynamics(q, v, tau), mj.forward_dynamics(q, v, tau)
        # rounding of two engines; finger_edu's rounding-level inertia repair is 1e-13 of q̈; a
        # repaired link (I3 = I1 + I2 exactly) gets 1e-12 of I3 more in MuJoCo's model
        assert np.max(np.abs(a - b)) <= 1e-9 * (1.0 + np.max(np.abs(a))), (a, b)


@pytest.mark.parametrize("name", NEEDS_INERTIA_REPAIR)
def test_mujoco_model_has_the_repaired_inertias(name):
    """Each link the explicit repair changed has, in the MuJoCo model built from the robot,
    the repaired principal moments (not the URDF's): within 1e-9 of I3, far below the repair
    itself (4.6 % to 11.3 % of the link's inertia) and above the 1e-12 MuJoCo's model adds."""
    import mujoco

    robot = _prepared(name).system.robot
    assert robot.inertia_repairs, name
    model = mujoco_plant(robot).model
    for repair in robot.inertia_repairs:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, repair.link)
        moments = np.sort(model.body_inertia[body])
        assert np.allclose(moments, repair.after, rtol=0.0, atol=1e-9 * repair.after[2])
        assert not np.allclose(moments, repair.before, rtol=0.0, atol=1e-9 * repair.after[2])


@pytest.mark.parametrize("name", sorted(SETTLING))
def test_default_scenario_settles_on_mujoco_as_on_pinocchio(name):
    """2 s of the default scenario on the MuJoCo plant (RK4): the FTSMC settles to 1e-3 rad
    within 2 s, at the Pinocchio plant's time (within two periods)."""
    prep = _prepared(name)
    plant = mujoco_plant(prep.system.robot, prep.system.plant.perturbation)
    prep = replace(prep, system=replace(prep.system, plant=plant))
    res = run_prepared(prep, "ftsmc")
    m = compute_metrics(res)
    assert m.status == "completed", res.message
    assert m.settling_time_s is not None and m.settling_time_s <= 2.0
    assert abs(m.settling_time_s - SETTLING[name]) <= 0.005 + 2 * prep.options.dt
