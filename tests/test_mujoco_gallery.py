"""Every robot of the gallery that runs on the Pinocchio plant runs on the MuJoCo plant built
from the same URDF: the same q̈ at random states (so the same closed loop), and on a few of
them the default scenario's 2 s run settles at the same time (README "Check it on MuJoCo")."""

from __future__ import annotations

import contextlib
import functools
import io
from dataclasses import replace

import numpy as np
import pytest
from test_any_robot import EXPECTED

from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared

SETTLES = sorted(name for name, outcome in EXPECTED.items() if outcome == "settles")

#: The FTSMC's settling time [s] of the default scenario on the Pinocchio plant (README's robot
#: gallery), for the robots run closed loop here (tiago_no_hand: the lightest link, 4e-6 kg·m²).
SETTLING = {"ur5": 0.29, "panda": 0.29, "tiago_no_hand": 0.50}


@functools.cache  # built once per robot for both tests; never modified
def _prepared(name, duration=2.0):
    with contextlib.redirect_stderr(io.StringIO()):
        sc = robot_scenario(name, duration=duration)
        return prepare(sc, controllers=["ftsmc"])


@pytest.mark.parametrize("name", SETTLES)
def test_mujoco_plant_has_pinocchios_dynamics(name):
    """MuJoCo's q̈ of the default scenario's plant (payload and friction included, locked
    joints fused) equals Pinocchio's within 1e-9 of its size at five random states."""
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
        # rounding of two engines; finger_edu's rounding-level inertia repair is 1e-13 of q̈
        assert np.max(np.abs(a - b)) <= 1e-9 * (1.0 + np.max(np.abs(a))), (a, b)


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
