"""The plant integration: RK4 with automatic substeps resolves stiff friction on light links.

Reference: ``scipy.integrate.solve_ivp(method="Radau", rtol=1e-10)`` of the same plant under
the torque the simulator held over each period (a stiff, implicit, 5th-order method at a
tolerance far below the 1e-6 rad compared)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ftsmc_pin.controllers.computed_torque import ComputedTorquePD
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.reference import ConstantReference
from ftsmc_pin.robot import Perturbation, load_robot
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared
from ftsmc_pin.simulate import AUTO_STEP_RATE, SimulationOptions, simulate

TINY_ARM = """<?xml version="1.0"?>
<robot name="tiny_wrist">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/>
    <inertia ixx="0.008" iyy="0.008" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wrist"><inertial><origin xyz="0 0 0"/><mass value="0.001"/>
    <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="50" velocity="5"/></joint>
  <joint name="wrist_roll" type="revolute"><parent link="upper"/><child link="wrist"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="5" velocity="5"/></joint>
</robot>
"""


def radau_replay(plant, result, tau_d=None):
    """q at every period end, from Radau with the result's applied torque held per period."""
    nv = plant.nv
    x = np.concatenate([result.q[0], result.v[0]])
    out = [result.q[0].copy()]
    dt = result.dt
    for k in range(result.t.size - 1):
        tau = result.tau[k] + (0.0 if tau_d is None else tau_d[k])

        def rhs(_t, y, tau=tau):
            return np.concatenate([y[nv:], plant.forward_dynamics(y[:nv], y[nv:], tau)])

        sol = solve_ivp(rhs, (0.0, dt), x, method="Radau", rtol=1e-10, atol=1e-12)
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out.append(x[:nv].copy())
    return np.array(out)


def test_light_link_with_friction_is_stable_at_1ms(tmp_path):
    """A 1e-6 kg·m² link behind a joint with friction (viscous 5e-3 N·m·s/rad, Coulomb 4e-4
    N·m, ε = 0.05 rad/s): friction alone damps it at ~1.3e4 1/s, the viscous part alone at
    5e3 1/s, beyond RK4's stability limit (2.785/h) at 1 ms. With automatic substeps the run
    completes and matches Radau within 1e-6 rad; one RK4 step per period diverges (the failure
    this guards against)."""
    urdf = tmp_path / "tiny_wrist.urdf"
    urdf.write_text(TINY_ARM)
    robot = load_robot(str(urdf))
    plant = robot.perturbed(
        Perturbation(viscous_friction=(0.5, 5e-3), coulomb_friction=(0.2, 4e-4))
    )
    q0 = np.array([0.3, 0.2])
    rate = plant.friction_rate(q0)
    assert rate * 1e-3 > 2.785 * 4  # stiff: beyond RK4's stability limit at 1 ms
    ctrl = ComputedTorquePD(2, 1e-3)
    ref = ConstantReference([0.2, -0.1])
    opts = SimulationOptions(duration=0.5)  # substeps = "auto"
    res = simulate(plant, robot, ctrl, ref, q0, [0.0, 1.0], opts)
    assert res.status == "completed"
    assert res.meta["substeps"] * AUTO_STEP_RATE >= rate * 1e-3
    replay = radau_replay(plant, res)
    assert np.max(np.abs(replay - res.q)) < 1e-6
    one = simulate(plant, robot, ctrl, ref, q0, [0.0, 1.0], SimulationOptions(duration=0.5,
                   substeps=1))  # fmt: skip
    assert one.status == "diverged"


def test_unphysical_friction_on_a_light_link_is_refused(tmp_path):
    """0.5 N·m·s/rad on the 1e-6 kg·m² link (a 2 µs time constant) would need thousands of
    RK4 steps per period: refused with the rate and what to do."""
    urdf = tmp_path / "tiny_wrist.urdf"
    urdf.write_text(TINY_ARM)
    robot = load_robot(str(urdf))
    plant = robot.perturbed(Perturbation(viscous_friction=0.5, coulomb_friction=0.2))
    with pytest.raises(InvalidParameter, match="not physical for links this light"):
        simulate(plant, robot, ComputedTorquePD(2, 1e-3), ConstantReference([0.0, 0.0]),
                 [0.0, 0.0], [0.0, 0.0], SimulationOptions(duration=0.1))  # fmt: skip


def test_default_scenario_on_the_light_link_settles(tmp_path):
    """The default robot scenario scales the friction to the 1e-6 kg·m² link and runs it."""
    urdf = tmp_path / "tiny_wrist.urdf"
    urdf.write_text(TINY_ARM)
    sc = robot_scenario(str(urdf), duration=2.0)
    assert sc.defaults.viscous[1] < 1e-3  # scaled to the link's inertia
    prep = prepare(sc, controllers=["ftsmc"])
    res = run_prepared(prep, "ftsmc")
    assert res.status == "completed"
    assert compute_metrics(res).settling_time_s is not None


#: The two robots of the gallery with the lightest mode, λ_min(M) at home: 4.0e-6 and
#: 8.8e-5 kg·m² (see the robot gallery in docs/robots.md).
STIFFEST = ("tiago_no_hand", "kinova")


@pytest.mark.parametrize("name", STIFFEST)
def test_plant_matches_radau_on_the_stiffest_robots(name):
    """2 s of the default scenario's closed loop (FTSMC). Every period, Radau (rtol 1e-10)
    integrates the plant from the simulator's state under the torque the simulator held: the
    simulator's next sample agrees within 1e-6 rad (the issue's bound; measured 2.3e-9 rad on
    the Kinova, 3.8e-7 rad on tiago_no_hand, both at the FTSMC's torque spike as it enters
    its band) and 1e-3 rad/s (a velocity error that moves q by at most 1e-6 rad over the next
    period; measured 1.0e-6 and 4.0e-4 rad/s). Restarting each period compares the
    integration, not the open-loop plant's sensitivity: replayed open-loop from t = 0, the two
    trajectories of the unstable arm separate by e-folds of about 0.1 s (docs/robots.md)."""
    prep = prepare(robot_scenario(name, duration=2.0), controllers=["ftsmc"])
    res = run_prepared(prep, "ftsmc")
    assert res.status == "completed"
    plant, nv = prep.system.plant, prep.system.plant.nv
    worst_q = worst_v = 0.0
    for k in range(res.t.size - 1):
        tau = res.tau[k]

        def rhs(_t, y, tau=tau):
            return np.concatenate([y[nv:], plant.forward_dynamics(y[:nv], y[nv:], tau)])

        x0 = np.concatenate([res.q[k], res.v[k]])
        sol = solve_ivp(rhs, (0.0, res.dt), x0, method="Radau", rtol=1e-10, atol=1e-12)
        assert sol.success, sol.message
        worst_q = max(worst_q, float(np.max(np.abs(sol.y[:nv, -1] - res.q[k + 1]))))
        worst_v = max(worst_v, float(np.max(np.abs(sol.y[nv:, -1] - res.v[k + 1]))))
    assert worst_q < 1e-6, worst_q
    assert worst_v < 1e-3, worst_v


def test_auto_substeps_leave_the_papers_examples_at_one_step():
    """Example 2's plant (J = 5 kg·m² armature, friction 0.5 + 0.2/0.01) damps at 4.0 1/s:
    "auto" gives the paper's single 1 ms step, so its results cannot change; the pendulum
    has no friction."""
    from ftsmc_pin.scenario import load_scenario
    from ftsmc_pin.simulate import auto_substeps

    for name in ("paper_example2", "paper_example1"):
        prep = prepare(load_scenario(name))
        sub, rate = auto_substeps(prep.system.plant, prep.system.reference, prep.system.q0,
                                  prep.options)  # fmt: skip
        assert sub == 1 and rate < 10.0, (name, sub, rate)


@pytest.mark.parametrize("bad", ["fast", 0, 1.5, True])
def test_substeps_must_be_auto_or_a_positive_integer(bad):
    with pytest.raises(InvalidParameter, match="substeps"):
        SimulationOptions(duration=1.0, substeps=bad)
