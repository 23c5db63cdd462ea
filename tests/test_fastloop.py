"""Tests of the compiled closed loop (ftsmc_pin.fastloop): bit for bit the NumPy loop.

The compiled loop runs two controllers: the FTSMC (with its FVECDO) and Boukattaya et al.'s
adaptive NFTSMC (Eq. 55–57; section 13 and the Boukattaya cases of the other sections).
Every case runs the same plant, model, controller, reference and options through
``backend="compiled"`` and ``backend="numpy"`` and compares the two Results exactly: status,
message, length and every array of ``ARRAY_FIELDS`` (NaN where NaN, and the same bits, so a
−0.0 against a +0.0 counts as a difference). ``Result.meta["backend"]`` says which loop
produced a run, so each case also checks that the compiled loop really ran (and did not hand
the run back to the NumPy loop, which would make the comparison vacuous) — or, for the replay
cases, that it did hand it back. Runs the compiled loop must not take (user reference or τ_d
classes, methods replaced on an instance, an FVECDO subclass) are checked the other way round:
"compiled" raises, "auto" runs the NumPy loop and calls the user's code.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from ftsmc_pin import fastloop
from ftsmc_pin.controllers.boukattaya import Boukattaya, BoukattayaParams
from ftsmc_pin.controllers.ftsmc import FTSMC
from ftsmc_pin.errors import InvalidParameter, StateError
from ftsmc_pin.observer import FVECDO
from ftsmc_pin.reference import ConstantReference, QuinticWaypoints, Sinusoids, Trajectory
from ftsmc_pin.result import ARRAY_FIELDS
from ftsmc_pin.robot import Perturbation, load_robot
from ftsmc_pin.scenario import load_scenario, prepare, robot_scenario, run_prepared
from ftsmc_pin.simulate import SimulationOptions, simulate

REASON = fastloop.check()
DT = 1e-3
#: The controllers the compiled loop runs, by scenario type.
CONTROLLERS = ("ftsmc", "boukattaya")


def make_controller(name: str, nv: int, dt: float = DT):
    """A fresh controller the compiled loop runs: Example 2's FTSMC or Boukattaya et al.'s
    (default gains) for ``nv`` joints."""
    if name == "ftsmc":
        return FTSMC.from_preset("example2", nv, dt)
    return Boukattaya(nv, dt)


@pytest.fixture(autouse=True)
def _needs_the_compiled_loop(request):
    """Skip every test but the availability check when the compiled loop cannot run here."""
    if REASON and request.node.originalname != "test_compiled_loop_is_available":
        pytest.skip(f"the compiled loop is unavailable on this machine: {REASON}")


# --------------------------------------------------------------------------------------------
# helpers


def assert_same(fast, ref) -> None:
    """The two Results are identical: status, message, length, every array bit for bit.

    Every array of ``ARRAY_FIELDS`` is compared (``np.testing.assert_array_equal``: NaN where
    NaN; then the bits of the other entries, which tells −0.0 from +0.0) and the failure names
    every field that differs.
    """
    assert fast.status == ref.status, (fast.status, fast.message, ref.status, ref.message)
    assert fast.message == ref.message
    assert len(fast.t) == len(ref.t)
    failures: dict[str, str] = {}
    for name in ARRAY_FIELDS:
        x = np.asarray(getattr(fast, name))
        y = np.asarray(getattr(ref, name))
        try:
            np.testing.assert_array_equal(
                x, y, strict=True, err_msg=f"Result.{name}: compiled loop != NumPy loop"
            )
        except AssertionError as error:
            failures[name] = str(error).strip()
            continue
        keep = ~np.isnan(x)
        bits = x[keep].view(np.uint64) != y[keep].view(np.uint64)
        if bits.any():
            failures[name] = (
                f"Result.{name}: compiled loop != NumPy loop in the sign of "
                f"{int(bits.sum())} zero(s)"
            )
    if failures:
        pytest.fail(
            f"{len(failures)} field(s) differ: {', '.join(failures)}\n\n"
            + "\n\n".join(failures.values()),
            pytrace=False,
        )


def run_both(
    plant,
    model,
    controller,
    reference,
    q0,
    v0,
    options,
    disturbance=None,
    progress_factory=None,
    expect_compiled=True,
    snapshot=None,
):
    """Simulate with ``backend="compiled"`` then ``"numpy"``; returns (compiled, numpy).

    ``progress_factory`` makes a fresh progress callback for each run. With
    ``expect_compiled`` the compiled run must have been produced by the compiled loop
    (``False``: it must have been handed back to the NumPy loop). ``snapshot`` (e.g.
    :func:`_boukattaya_state`) is taken of the controller after each run and the two
    snapshots must be equal, arrays bit for bit.
    """
    out, states = [], []
    for backend in ("compiled", "numpy"):
        out.append(
            simulate(
                plant,
                model,
                controller,
                reference,
                q0,
                v0,
                dataclasses.replace(options, backend=backend),
                disturbance=disturbance,
                progress=None if progress_factory is None else progress_factory(),
            )
        )
        if snapshot is not None:
            states.append(snapshot(controller))
    fast, ref = out
    assert ref.meta["backend"] == "numpy"
    expected = "compiled" if expect_compiled else "numpy"
    assert fast.meta["backend"] == expected, (
        f"the compiled run was produced by the {fast.meta['backend']} loop, expected {expected}"
    )
    if snapshot is not None:
        assert_same_state(*states)
    return fast, ref


def run_prepared_both(prep, name="ftsmc"):
    """run_prepared with ``backend="compiled"`` then ``"numpy"``; returns (compiled, numpy)."""
    out = []
    for backend in ("compiled", "numpy"):
        options = dataclasses.replace(prep.options, backend=backend)
        out.append(run_prepared(dataclasses.replace(prep, options=options), name))
    fast, ref = out
    assert fast.meta["backend"] == "compiled", "the compiled loop did not run"
    assert ref.meta["backend"] == "numpy"
    return fast, ref


def _link(name: str, mass: float, length: float) -> str:
    inertia = mass * length**2 / 12.0 + 1e-3
    return f"""  <link name="{name}">
    <inertial>
      <origin xyz="{length / 2} 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/>
    </inertial>
  </link>
"""


def _joint(name: str, kind: str, parent: str, child: str, x: float, axis: str) -> str:
    limits = 'lower="-2.5" upper="2.5" ' if kind == "revolute" else ""
    return f"""  <joint name="{name}" type="{kind}">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{x} 0 0" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit {limits}effort="80" velocity="5"/>
  </joint>
"""


def write_urdf(path, kinds) -> str:
    """A serial arm with one joint per entry of ``kinds`` (revolute / continuous), 0.5 m
    links with mass and inertia, alternating pitch and yaw axes; returns the path."""
    text = '<?xml version="1.0"?>\n<robot name="fastloop_arm">\n  <link name="base"/>\n'
    parent, x = "base", 0.0
    for i, kind in enumerate(kinds):
        text += _link(f"link{i}", 1.0 + 0.5 * i, 0.5)
        text += _joint(f"joint{i}", kind, parent, f"link{i}", x, "0 1 0" if i % 2 == 0 else "0 0 1")
        parent, x = f"link{i}", 0.5
    path.write_text(text + "</robot>\n")
    return str(path)


class Chirp:
    """A user τ_d(t) that is not a Sinusoids (the compiled loop refuses it: a user class may
    not be a pure function of t)."""

    def __init__(self, nv: int) -> None:
        self.gain = 0.5 + np.arange(nv)

    def value(self, t: float) -> np.ndarray:
        return self.gain * np.sin(3.0 * t + 2.0 * t * t)


class UserSinusoids(Sinusoids):
    """A user subclass of Sinusoids (may override value / sample: the compiled loop refuses
    it as a reference and as τ_d)."""


class ShiftedReference(Trajectory):
    """A user Trajectory (defined here, not in ftsmc_pin.reference): another reference
    sampled ``shift`` seconds ahead."""

    def __init__(self, inner, shift: float) -> None:
        self.inner = inner
        self.shift = shift
        self.samples = 0

    @property
    def nv(self) -> int:
        return self.inner.nv

    def sample(self, t: float):
        self.samples += 1
        return self.inner.sample(t + self.shift)

    def sample_many(self, t):
        return self.inner.sample_many(np.asarray(t, dtype=float) + self.shift)

    def describe(self) -> str:
        return f"{self.inner.describe()} shifted by {self.shift} s"


@pytest.fixture(scope="module")
def arm():
    """paper_example2 (two-link arm, Eq. 50 τ_d, Eq. 51 reference), FTSMC only, 1.5 s."""
    return prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=1.5)


def arm_controller(arm, name: str):
    """The arm's controller ``name``: the prepared FTSMC, or a fresh Boukattaya et al.'s
    controller with Example 2's (default) gains."""
    return arm.controllers["ftsmc"] if name == "ftsmc" else Boukattaya(2, DT)


def snapshot_of(name: str):
    """The controller-state snapshot for controller type ``name`` (see section 11)."""
    return _controller_state if name == "ftsmc" else _boukattaya_state


def arm_run(arm, controller=None, options=None, **changes):
    """run_both on the arm with its plant, model, reference, τ_d and start unless changed."""
    system = arm.system
    kwargs = dict(
        plant=system.plant,
        model=system.model,
        controller=arm.controllers["ftsmc"] if controller is None else controller,
        reference=system.reference,
        q0=system.q0,
        v0=system.v0,
        options=arm.options if options is None else options,
        disturbance=system.disturbance,
    )
    kwargs.update(changes)
    return run_both(**kwargs)


# --------------------------------------------------------------------------------------------
# 1. availability


def test_compiled_loop_is_available():
    """fastloop.check() finds the compiled loop usable on this machine (else says why)."""
    assert fastloop.check() == "", fastloop.check()


#: Run in a fresh interpreter (check() has not run yet): THREADS threads build their own
#: prepared paper_example2 (1 s), wait for each other, then run it with backend="compiled" at
#: the same time, so that they all reach the first check() together; prints a JSON summary.
_FIRST_USE_SCRIPT = textwrap.dedent(
    """
    import dataclasses, hashlib, json, threading
    import numpy as np
    from ftsmc_pin import fastloop
    from ftsmc_pin.result import ARRAY_FIELDS
    from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

    THREADS = 3
    checked_before = fastloop._STATUS.checked
    barrier = threading.Barrier(THREADS)
    runs = [None] * THREADS

    def digest(res):
        h = hashlib.sha256(f"{res.status}|{res.message}|{len(res.t)}".encode())
        for name in ARRAY_FIELDS:
            h.update(np.ascontiguousarray(getattr(res, name)).tobytes())
        return h.hexdigest()

    def work(i):
        try:
            prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=1.0)
            options = dataclasses.replace(prep.options, backend="compiled")
            prep = dataclasses.replace(prep, options=options)
            barrier.wait(timeout=60)
            res = run_prepared(prep, "ftsmc")
            runs[i] = dict(backend=res.meta["backend"], status=res.status, n=len(res.t),
                           digest=digest(res))
        except BaseException as error:
            runs[i] = dict(error=f"{type(error).__name__}: {error}")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(THREADS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=1.0)
    prep = dataclasses.replace(prep, options=dataclasses.replace(prep.options, backend="numpy"))
    numpy_run = run_prepared(prep, "ftsmc")
    print(json.dumps(dict(checked_before=checked_before, reason=fastloop.check(), runs=runs,
                          numpy_digest=digest(numpy_run))))
    """
)


def test_first_use_from_several_threads_at_once():
    """check() is guarded by a lock and marks the loop as checked only once it is ready: in
    a fresh interpreter, three threads that run paper_example2 (1 s) with backend="compiled"
    at the same time all complete with the compiled loop and give identical Results (the
    NumPy loop's too), none of them failing on a half-done check()."""
    env = {k: v for k, v in os.environ.items() if k != "FTSMC_PIN_BACKEND"}
    proc = subprocess.run(
        [sys.executable, "-c", _FIRST_USE_SCRIPT],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=Path(__file__).resolve().parent.parent,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["checked_before"] is False, "check() already ran: the test is vacuous"
    assert summary["reason"] == ""
    runs = summary["runs"]
    assert len(runs) == 3
    for run in runs:
        assert "error" not in run, run["error"]
        assert (run["backend"], run["status"], run["n"]) == ("compiled", "completed", 1001)
    assert {run["digest"] for run in runs} == {summary["numpy_digest"]}


# --------------------------------------------------------------------------------------------
# 2-3. shipped scenarios and real robots


@pytest.mark.parametrize("name", CONTROLLERS)
def test_paper_example2_three_seconds_default_options(name):
    """paper_example2, FTSMC or Boukattaya et al. (the scenario's two controllers), 3 s with
    the scenario's options: the default "auto" backend runs the compiled loop and gives
    exactly the NumPy loop's Result."""
    prep = prepare(load_scenario("paper_example2"), controllers=[name], duration=3.0)
    assert prep.options.backend == "auto"
    assert type(prep.controllers[name]) is {"ftsmc": FTSMC, "boukattaya": Boukattaya}[name]
    auto = run_prepared(prep, name)
    assert auto.meta["backend"] == "compiled"
    numpy_prep = dataclasses.replace(
        prep, options=dataclasses.replace(prep.options, backend="numpy")
    )
    ref = run_prepared(numpy_prep, name)
    assert ref.meta["backend"] == "numpy"
    assert auto.status == "completed" and len(auto.t) == 3001
    assert_same(auto, ref)


@pytest.mark.parametrize("source", ["ur5", "panda"])
def test_real_robots(source):
    """UR5 and Panda (default robot scenario: payload, friction, URDF torque limits), 1 s:
    compiled == NumPy."""
    prep = prepare(robot_scenario(source, duration=1.0), controllers=["ftsmc"])
    assert prep.options.torque_limit is not None
    fast, ref = run_prepared_both(prep)
    assert fast.status == "completed"
    assert_same(fast, ref)


def test_shipped_mixed_arm_with_a_prismatic_joint():
    """tests/data/mixed_arm (continuous, revolute and prismatic joints), 1 s: compiled ==
    NumPy."""
    urdf = Path(__file__).parent / "data" / "mixed_arm" / "urdf" / "mixed_arm.urdf"
    prep = prepare(robot_scenario(str(urdf), duration=1.0), controllers=["ftsmc"])
    assert prep.system.robot.nq == prep.system.robot.nv + 1
    fast, ref = run_prepared_both(prep)
    assert fast.status == "completed"
    assert_same(fast, ref)


# --------------------------------------------------------------------------------------------
# 4. options


OPTION_VARIANTS = {
    "noise": dict(noise_q=1e-4, noise_v=1e-3, seed=3),
    "noise_v_only": dict(noise_v=1e-3, seed=4),
    "noise_q_only": dict(noise_q=1e-4, seed=5),
    "torque_limit_30": dict(torque_limit=30.0),
    "torque_limit_per_joint": dict(torque_limit=(40.0, 15.0)),
    "substeps_2": dict(substeps=2),
    "substeps_3": dict(substeps=3),
    "substeps_2_noise_limit": dict(substeps=2, noise_q=1e-4, noise_v=1e-3, torque_limit=50.0),
    "blowup_inf": dict(blowup=float("inf")),
    "progress_every_7": dict(progress_every=7),
}


@pytest.mark.parametrize("changes", OPTION_VARIANTS.values(), ids=OPTION_VARIANTS.keys())
def test_option_variants(arm, changes):
    """The arm with measurement noise, torque limits, RK4 substeps, an infinite blow-up
    limit or another progress period: compiled == NumPy (and a torque limit saturates)."""
    options = dataclasses.replace(arm.options, **changes)
    fast, ref = arm_run(arm, options=options)
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)
    if options.torque_limit is not None:
        limit = np.broadcast_to(np.asarray(options.torque_limit, dtype=float), (2,))
        assert np.any(np.abs(fast.tau_cmd) > limit), "the torque limit never saturated"
        assert np.all(np.abs(fast.tau) <= limit)


def test_blow_up_branch(arm):
    """A blow-up limit the arm exceeds after a few dozen periods (start at rest at q = 0,
    |state| > 0.5): status "diverged" with the same blow-up message and arrays."""
    options = dataclasses.replace(arm.options, blowup=0.5)
    fast, ref = arm_run(arm, options=options, q0=np.zeros(2), v0=np.zeros(2))
    assert fast.status == "diverged"
    assert fast.message.startswith("blow-up after t = "), fast.message
    assert 10 < len(fast.t) < 1000
    assert_same(fast, ref)


def test_progress_calls_are_the_same(arm):
    """The progress callback is called with the same (k, n) sequence by both loops."""
    calls: dict[str, list] = {}

    def factory():
        log = calls.setdefault(f"run{len(calls)}", [])
        return lambda k, n: log.append((k, n))

    options = dataclasses.replace(arm.options, duration=0.5, progress_every=50)
    fast, ref = arm_run(arm, options=options, progress_factory=factory)
    assert_same(fast, ref)
    assert calls["run0"] == calls["run1"]
    assert calls["run0"][:3] == [(0, 500), (50, 500), (100, 500)]


@pytest.mark.parametrize("name", CONTROLLERS)
def test_float_substeps_are_normalized(arm, name):
    """SimulationOptions(substeps=2.0) is the int 2: both loops complete (the NumPy loop used
    to raise TypeError in range(2.0)) with the same Result as substeps=2."""
    options = dataclasses.replace(arm.options, substeps=2.0, duration=0.5)
    assert options.substeps == 2 and type(options.substeps) is int
    assert SimulationOptions(duration=1.0, substeps=3.0).substeps.__class__ is int
    fast, ref = arm_run(arm, controller=arm_controller(arm, name), options=options)
    assert fast.status == "completed", fast.message
    assert fast.meta["substeps"] == 2 and type(fast.meta["substeps"]) is int
    assert_same(fast, ref)
    as_int = dataclasses.replace(options, substeps=2, backend="numpy")
    system = arm.system
    plain = simulate(
        system.plant,
        system.model,
        arm_controller(arm, name),
        system.reference,
        system.q0,
        system.v0,
        as_int,
        disturbance=system.disturbance,
    )
    assert_same(ref, plain)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_other_control_period(arm, name):
    """dt = 2 ms (controller and simulator; Boukattaya's Euler step of Eq. 57), 1 s:
    compiled == NumPy."""
    ctrl = make_controller(name, 2, 2e-3)
    options = dataclasses.replace(arm.options, dt=2e-3, duration=1.0)
    fast, ref = arm_run(arm, controller=ctrl, options=options)
    assert len(fast.t) == 501
    assert_same(fast, ref)


# --------------------------------------------------------------------------------------------
# 5. controller variants


CONTROLLER_VARIANTS = {
    "smooth_sign": dict(smooth_sign=True),
    "eq22": dict(reaching_law="eq22"),
    "eq22_smooth_sign": dict(reaching_law="eq22", smooth_sign=True),
    "theta1_hat0": dict(theta1_hat0=0.5),
    "theta1_hat0_per_joint": dict(theta1_hat0=(0.5, -2.0)),
    "t_obs_0.3": dict(t_obs=0.3),
    "t_obs_0": dict(t_obs=0.0),
    "per_joint_gains": dict(eta=(2.0, 1.0), alpha5=(1.0, 2.0), l1=(0.03, 0.05)),
    "printed_omega": dict(omega=0.4, allow_omega_below_one=True),
}


@pytest.mark.parametrize("overrides", CONTROLLER_VARIANTS.values(), ids=CONTROLLER_VARIANTS.keys())
def test_controller_variants(arm, overrides):
    """FTSMC variants (smooth sign, Eq. 22 law, wrong initial observer state, switch of
    Eq. 19 inside the run, per-joint gains, Ω < 1): compiled == NumPy."""
    ctrl = FTSMC.from_preset("example2", 2, DT, **overrides)
    fast, ref = arm_run(arm, controller=ctrl)
    assert_same(fast, ref)
    if "theta1_hat0" in overrides:  # the observer really starts wrong: Θ̃1(0) = −Θ̂1(0)
        expected = -np.broadcast_to(np.asarray(overrides["theta1_hat0"]), (2,))
        np.testing.assert_array_equal(fast.obs_error[0], expected)
    if "t_obs" in overrides:  # the switch of Eq. 19 happened: α6 = α6* at the end
        assert fast.t[-1] > overrides["t_obs"]
        np.testing.assert_array_equal(ctrl.alpha6, ctrl.gains.alpha6_star)


def test_high_degree_limit_active(arm):
    """high_degree_limit = 100 from a far start (q0 + (3, −2) rad, v0 = (20, −10) rad/s),
    where χ(s)^φ(s) exceeds the limit: compiled == NumPy."""
    ctrl = FTSMC.from_preset("example2", 2, DT, high_degree_limit=100.0)
    q0 = arm.system.q0 + np.array([3.0, -2.0])
    v0 = np.array([20.0, -10.0])
    fast, ref = arm_run(arm, controller=ctrl, q0=q0, v0=v0)
    assert_same(fast, ref)
    g = ctrl.gains
    s = fast.s
    power = np.abs(s + np.sign(s)) ** ((g.p2 + g.lambda2 * s**2) / (1.0 + g.mu2 * s**2))
    assert np.nanmax(power) > 100.0, "the high-degree limit was never active"


# --------------------------------------------------------------------------------------------
# 6. plants, references and disturbances


PLANTS = {
    "nominal": lambda robot: robot.perturbed(),
    "mass_only": lambda robot: robot.perturbed(
        Perturbation(mass_scale={"link1": 1.1, "link2": 1.2})
    ),
    "coulomb_exact_sign": lambda robot: robot.perturbed(
        "heavier_link2_with_friction", coulomb_smoothing=0.0
    ),
    "viscous_only": lambda robot: robot.perturbed(Perturbation(viscous_friction=(0.5, 0.2))),
    "coulomb_only": lambda robot: robot.perturbed(Perturbation(coulomb_friction=0.3)),
    "random20": lambda robot: robot.perturbed("random20_with_friction"),
}


@pytest.mark.parametrize("kind", PLANTS.keys())
def test_plant_variants(arm, kind):
    """The arm with no model error, no friction, exact-sign Coulomb friction (ε = 0), one
    kind of friction only, or random inertial errors: compiled == NumPy."""
    plant = PLANTS[kind](arm.system.robot)
    if kind in ("nominal", "mass_only"):
        assert not np.any(plant.viscous_friction) and not np.any(plant.coulomb_friction)
    if kind == "coulomb_exact_sign":
        assert plant.coulomb_smoothing == 0.0 and np.all(plant.coulomb_friction > 0)
    fast, ref = arm_run(arm, plant=plant)
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)


def test_zero_disturbance(arm):
    """disturbance=None (τ_d = 0): compiled == NumPy, τ_d logged as zeros."""
    fast, ref = arm_run(arm, disturbance=None)
    assert_same(fast, ref)
    assert not np.any(fast.tau_d)


def _references():
    return {
        "quintic": QuinticWaypoints(
            [0.0, 0.4, 1.0, 1.3], [[1.0, 0.2], [0.5, -0.3], [0.8, 0.6], [0.2, 0.0]]
        ),
        "constant": ConstantReference([0.7, -0.4]),
        "sinusoids_constant_joint": Sinusoids(
            [[(0.3, 2.0, 0.0), (0.1, 7.0, 1.0)], []], offset=[0.5, 0.1]
        ),
        "sinusoids_no_terms": Sinusoids([[], []], offset=[0.9, 0.3]),
    }


@pytest.mark.parametrize(
    "kind", ["quintic", "constant", "sinusoids_constant_joint", "sinusoids_no_terms"]
)
def test_reference_variants(arm, kind):
    """References other than Eq. 51: quintic waypoints and a constant (tabulated through
    Python), sinusoids with a constant joint or without terms: compiled == NumPy."""
    fast, ref = arm_run(arm, reference=_references()[kind])
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)


def _user_signals(arm, kind):
    """(reference, τ_d, the reason fragment why_not gives) for a user class ``kind``."""
    system = arm.system
    eq51 = system.reference
    if kind == "chirp_tau_d":
        return eq51, Chirp(2), "tabulates a Sinusoids τ_d only, not Chirp"
    if kind == "sinusoids_subclass_tau_d":
        tau_d = UserSinusoids([[(1.0, 3.0, 0.0)], [(0.5, 2.0, 1.0)]], offset=[0.2, -0.1])
        return eq51, tau_d, "tabulates a Sinusoids τ_d only, not UserSinusoids"
    if kind == "trajectory_subclass_reference":
        reason = "tabulates the library's references only, not ShiftedReference"
        return ShiftedReference(eq51, 0.1), system.disturbance, reason
    reference = UserSinusoids(eq51.terms, offset=eq51.offset)  # "sinusoids_subclass_reference"
    reason = "tabulates the library's references only, not UserSinusoids"
    return reference, system.disturbance, reason


USER_SIGNALS = {
    "chirp_tau_d": ("chirp_tau_d", 1),
    "chirp_tau_d_substeps_3": ("chirp_tau_d", 3),
    "sinusoids_subclass_tau_d": ("sinusoids_subclass_tau_d", 1),
    "trajectory_subclass_reference": ("trajectory_subclass_reference", 1),
    "sinusoids_subclass_reference": ("sinusoids_subclass_reference", 1),
}


@pytest.mark.parametrize(("kind", "substeps"), USER_SIGNALS.values(), ids=USER_SIGNALS.keys())
def test_user_reference_or_disturbance_class_runs_in_the_numpy_loop(arm, kind, substeps):
    """A τ_d that is not a Sinusoids (a user class, or a subclass of Sinusoids) or a
    reference whose class is not defined in ftsmc_pin.reference (a Trajectory subclass
    defined here, a subclass of Sinusoids) may not be a pure function of t, so the compiled
    loop, which tabulates them before the loop, refuses them: why_not names the class,
    backend="compiled" raises InvalidParameter with that reason, and "auto" runs the NumPy
    loop, with exactly the Result of backend="numpy" (τ_d sampled at every RK4 stage time)."""
    system = arm.system
    reference, tau_d, fragment = _user_signals(arm, kind)
    options = dataclasses.replace(arm.options, duration=0.5, substeps=substeps)
    ctrl = FTSMC.from_preset("example2", 2, DT)
    reason = fastloop.why_not(system.plant, system.model, ctrl, options, reference, tau_d)
    assert fragment in reason, reason
    assert "may not be a pure function of t" in reason

    def run(backend):
        return simulate(
            system.plant,
            system.model,
            ctrl,
            reference,
            system.q0,
            system.v0,
            dataclasses.replace(options, backend=backend),
            disturbance=tau_d,
        )

    with pytest.raises(InvalidParameter, match=fragment) as info:
        run("compiled")
    assert info.value.name == "backend"
    assert reason in str(info.value)
    auto = run("auto")
    assert auto.meta["backend"] == "numpy"
    ref = run("numpy")
    assert auto.status == "completed", auto.message
    assert_same(auto, ref)
    assert np.any(auto.tau_d)
    if isinstance(reference, ShiftedReference):  # the user's sample really ran
        assert reference.samples > 0
        np.testing.assert_array_equal(auto.q_des[0], system.reference.sample(0.1).q)


# --------------------------------------------------------------------------------------------
# 7. joints of mixed kinds


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("noisy", [False, True], ids=["exact", "noisy"])
def test_mixed_revolute_and_continuous_joints(tmp_path, noisy, name):
    """A 3-joint URDF (revolute, continuous, revolute), perturbed with friction, FTSMC or
    Boukattaya et al. (‖q‖ over the joint angles), sinusoids within the limits, 1 s (with
    and without measurement noise): the gathered / scattered configuration gives compiled ==
    NumPy."""
    robot = load_robot(write_urdf(tmp_path / "mixed.urdf", ["revolute", "continuous", "revolute"]))
    assert (robot.nv, robot.nq) == (3, 4)
    lower, upper = robot.position_limits
    assert np.isfinite(lower[0]) and not np.isfinite(lower[1])
    plant = robot.perturbed(
        Perturbation(mass_scale=1.2, viscous_friction=0.3, coulomb_friction=0.1)
    )
    reference = Sinusoids(
        [[(0.3, 2.0, 0.1), (0.1, 5.0, 0.0)], [(0.5, 1.5, 0.0)], [(0.2, 3.0, 0.3)]],
        offset=[0.2, 1.0, -0.3],
    )
    q, _, _ = reference.sample_many(np.linspace(0.0, 1.0, 101))
    assert np.all(np.abs(q[:, [0, 2]]) < 2.5)
    options = SimulationOptions(
        duration=1.0, noise_q=1e-4 if noisy else 0.0, noise_v=1e-3 if noisy else 0.0, seed=7
    )
    fast, ref = run_both(
        plant,
        robot,
        make_controller(name, 3),
        reference,
        reference.sample(0.0).q + 0.1,
        np.zeros(3),
        options,
        disturbance=Sinusoids([[(0.5, 3.0, 0.0)], [(0.2, 4.0, 1.0)], [(0.3, 2.0, 0.5)]]),
        snapshot=_boukattaya_state if name == "boukattaya" else _controller_state,
    )
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize(
    "signal", ["reference", "disturbance"], ids=["two_term_reference", "two_term_disturbance"]
)
def test_one_joint_robot_with_multi_term_sinusoids(tmp_path, signal, name):
    """A 1-joint robot whose reference (or τ_d) has two sine terms on its joint (Sinusoids
    with a (1, 2) amplitude matrix), FTSMC or Boukattaya et al. (default α' = 2: NumPy's
    square path of x ** 2.0 on a single element; ‖q‖ and q̇·q̇ of one entry; h⁻¹ @ x of a
    one-row matrix), 1 s: compiled == NumPy."""
    robot = load_robot(write_urdf(tmp_path / "one.urdf", ["revolute"]))
    assert robot.nv == 1
    plant = robot.perturbed(Perturbation(mass_scale=1.2, viscous_friction=0.3))
    two = [[(0.3, 2.0, 0.1), (0.1, 5.0, 0.0)]]
    one = [[(0.3, 2.0, 0.1)]]
    reference = Sinusoids(two if signal == "reference" else one, offset=[0.2])
    disturbance = Sinusoids(two if signal == "disturbance" else one)
    fast, ref = run_both(
        plant,
        robot,
        make_controller(name, 1),
        reference,
        reference.sample(0.0).q + 0.1,
        np.zeros(1),
        SimulationOptions(duration=1.0),
        disturbance=disturbance,
        snapshot=_boukattaya_state if name == "boukattaya" else _controller_state,
    )
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)


# --------------------------------------------------------------------------------------------
# 8. divergence


@pytest.mark.parametrize("name", CONTROLLERS)
def test_far_start_blows_up_identically(arm, name):
    """The arm 6 rad off with |v0| = 100 rad/s (FTSMC or Boukattaya et al.): the loop blows
    up within a few periods; both loops stop at the same step with the same message, arrays
    and controller state."""
    q0 = arm.system.q0 + np.array([6.0, -6.0])
    fast, ref = arm_run(
        arm,
        controller=arm_controller(arm, name),
        q0=q0,
        v0=np.array([100.0, -100.0]),
        snapshot=snapshot_of(name),
    )
    assert fast.status != "completed"
    assert fast.status == "diverged" and "blow-up" in fast.message
    assert_same(fast, ref)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_non_finite_acceleration_with_finite_torque(arm, name):
    """A plant with viscous friction 1e300 N·m·s/rad started at |v| = 1e9 rad/s: the torque
    is finite but the plant's q̈ is not; both loops log that sample and stop with the same
    "non-finite torque or acceleration" message (the compiled loop's own DIVERGED branch)."""
    plant = arm.system.robot.perturbed(Perturbation(viscous_friction=1e300))
    fast, ref = arm_run(
        arm, controller=arm_controller(arm, name), plant=plant, v0=np.array([1e9, 0.0])
    )
    assert fast.status == "diverged"
    assert fast.message == "non-finite torque or acceleration at t = 0.0000 s"
    assert np.all(np.isfinite(fast.tau)) and not np.all(np.isfinite(fast.a))
    assert_same(fast, ref)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_huge_start_is_replayed_by_the_numpy_loop(arm, name):
    """|v0| = 1e30 rad/s: the state becomes non-finite within the first period, the compiled
    loop hands the run back to the NumPy loop (replay), and the Result (and the controller
    state) is the NumPy loop's."""
    options = dataclasses.replace(arm.options, blowup=1e308)
    fast, ref = arm_run(
        arm,
        controller=arm_controller(arm, name),
        options=options,
        v0=np.array([1e30, -1e30]),
        expect_compiled=False,
        snapshot=snapshot_of(name),
    )
    assert fast.status != "completed"
    assert fast.status == "diverged" and "NaN/inf" in fast.message
    assert_same(fast, ref)


#: Runs the compiled loop hands back to the NumPy loop after a few reported steps (the NumPy
#: loop then ends them as "diverged" a few periods in): controller, option changes, v0.
LATE_REPLAYS = {
    "ftsmc_theta1_hat0_30_limit_50": (
        lambda: FTSMC.from_preset("example2", 2, DT, theta1_hat0=30.0),
        dict(torque_limit=50.0),
        None,
    ),
    "boukattaya_v0_1e3": (lambda: Boukattaya(2, DT), dict(blowup=1e308), np.array([1e3, -1e3])),
}


@pytest.mark.parametrize("case", LATE_REPLAYS.keys())
def test_replay_does_not_report_progress_twice(arm, case, monkeypatch):
    """progress_every=1 on a run the compiled loop hands back (returns None) after reporting
    some steps: the replay reports only the steps not reported yet, so the (k, n) calls are
    the NumPy loop's (increasing, none repeated), and both loops end the run "diverged" with
    the same Result."""
    make, changes, v0 = LATE_REPLAYS[case]
    system = arm.system
    real_run = fastloop.run
    spy = {"inside": False, "outcome": "not called"}

    def spied_run(*args, **kwargs):
        spy["inside"] = True
        try:
            spy["outcome"] = real_run(*args, **kwargs)
            return spy["outcome"]
        finally:
            spy["inside"] = False

    monkeypatch.setattr(fastloop, "run", spied_run)
    calls, inside, results = {}, {}, {}
    for backend in ("compiled", "numpy"):
        log = calls[backend] = []
        inside[backend] = 0

        def progress(k, n, log=log, backend=backend):
            log.append((k, n))
            inside[backend] += spy["inside"]

        options = dataclasses.replace(arm.options, progress_every=1, backend=backend, **changes)
        results[backend] = simulate(
            system.plant,
            system.model,
            make(),
            system.reference,
            system.q0,
            system.v0 if v0 is None else v0,
            options,
            disturbance=system.disturbance,
            progress=progress,
        )
    assert spy["outcome"] is None, "the compiled loop did not hand the run back"
    assert inside["compiled"] >= 2, "the compiled loop reported no step before the replay"
    assert inside["numpy"] == 0
    assert results["numpy"].status == "diverged", results["numpy"].message
    assert_same(results["compiled"], results["numpy"])
    ks = [k for k, _ in calls["compiled"]]
    assert all(a < b for a, b in zip(ks, ks[1:], strict=False)), ks
    assert calls["compiled"] == calls["numpy"]


@pytest.mark.parametrize("limit", [None, 30.0], ids=["no_limit", "limit_30"])
@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("v0", [1e60, 1e150, 1e200])
def test_start_that_overflows(arm, v0, name, limit):
    """|v0| so large that τ, q̇ or G(x) overflow, with and without a torque limit (np.clip
    keeps a NaN torque). After the first period the run ends "diverged" and keeps its
    samples; if G(x) already overflows at the first update, the FTSMC's observer raises
    StateError naming the non-finite input. Both backends do exactly the same."""
    system = arm.system
    ctrl = arm_controller(arm, name)
    options = dataclasses.replace(arm.options, torque_limit=limit)
    outcomes = []
    for backend in ("compiled", "numpy"):
        try:
            res = simulate(
                system.plant,
                system.model,
                ctrl,
                system.reference,
                system.q0,
                np.array([v0, -v0]),
                dataclasses.replace(options, backend=backend),
                disturbance=system.disturbance,
            )
        except StateError as error:
            outcomes.append(("raised", str(error)))
        else:
            outcomes.append(("result", res))
    (kind_fast, fast), (kind_ref, ref) = outcomes
    assert kind_fast == kind_ref, outcomes
    if kind_ref == "raised":
        assert v0 == 1e200 and name == "ftsmc", ref
        assert "must be finite" in ref
        assert fast == ref
    else:
        assert ref.status == "diverged", ref.message
        assert len(ref.t) >= 1
        assert_same(fast, ref)


# --------------------------------------------------------------------------------------------
# 9. Ctrl-C


class _CtrlC:
    """A progress callback that raises KeyboardInterrupt once, at the first k >= ``at``."""

    def __init__(self, at: int = 300) -> None:
        self.at = at
        self.fired = False

    def __call__(self, k: int, n: int) -> None:
        if k >= self.at and not self.fired:
            self.fired = True
            raise KeyboardInterrupt


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize(("at", "samples"), [(300, 401), (0, 1)], ids=["at_step_400", "at_step_0"])
def test_ctrl_c_interrupts_identically(arm, at, samples, name):
    """Ctrl-C in the progress callback (the first call with k >= 300, i.e. k = 400; or the
    very first call, k = 0), FTSMC or Boukattaya et al.: status "interrupted", same message,
    arrays and controller state in both loops."""
    fast, ref = arm_run(
        arm,
        controller=arm_controller(arm, name),
        progress_factory=lambda: _CtrlC(at),
        snapshot=snapshot_of(name),
    )
    assert fast.status == "interrupted"
    assert fast.message == f"interrupted by the user at t = {samples * DT:.4f} s"
    assert len(fast.t) == samples
    assert_same(fast, ref)


class _CtrlCOnFirstSample:
    """A reference whose first sample is interrupted by Ctrl-C (the NumPy loop's first step)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.nv = inner.nv

    def sample(self, t: float):
        raise KeyboardInterrupt


def test_ctrl_c_while_tabulating(arm, monkeypatch):
    """Ctrl-C while the compiled loop tabulates the reference and τ_d (before the first
    period): status "interrupted", "interrupted by the user at t = 0.0000 s", no sample, no
    exception — the NumPy loop's Result when Ctrl-C hits its first reference sample."""

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(fastloop, "_tables", interrupted)
    system = arm.system
    results, calls = [], []
    for backend, reference in (
        ("compiled", system.reference),
        ("numpy", _CtrlCOnFirstSample(system.reference)),
    ):
        log = []
        try:
            res = simulate(
                system.plant,
                system.model,
                FTSMC.from_preset("example2", 2, DT),
                reference,
                system.q0,
                system.v0,
                dataclasses.replace(arm.options, backend=backend),
                disturbance=system.disturbance,
                progress=lambda k, n, log=log: log.append((k, n)),
            )
        except KeyboardInterrupt:  # fail this test, not the whole session
            pytest.fail(f"Ctrl-C escaped simulate(backend={backend!r})")
        results.append(res)
        calls.append(log)
    fast, ref = results
    assert fast.meta["backend"] == "compiled"
    assert fast.status == "interrupted"
    assert fast.message == "interrupted by the user at t = 0.0000 s"
    assert len(fast.t) == 0 and fast.q.shape == (0, 2)
    assert_same(fast, ref)
    assert calls[0] == calls[1]


def test_error_while_tabulating_hands_the_run_back(arm, monkeypatch):
    """An ordinary exception while the compiled loop tabulates (here a ValueError) makes it
    hand the run back to the NumPy loop: backend="compiled" gives the NumPy loop's Result,
    meta backend "numpy"."""
    attempts = []

    def broken(*args, **kwargs):
        attempts.append(1)
        raise ValueError("no table")

    monkeypatch.setattr(fastloop, "_tables", broken)
    fast, ref = arm_run(
        arm,
        controller=FTSMC.from_preset("example2", 2, DT),
        options=dataclasses.replace(arm.options, duration=0.5),
        expect_compiled=False,
    )
    assert attempts == [1], "the compiled loop did not try to tabulate"
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_other_exception_in_progress_leaves_the_same_controller(arm, name):
    """A progress callback raising RuntimeError at k = 400 propagates out of both loops, and
    the controller (FTSMC or Boukattaya et al.) is left as the NumPy loop leaves it (updated
    through step 400)."""

    def boom(k, n):
        if k >= 300:
            raise RuntimeError("stop")

    ctrl = make_controller(name, 2)
    snapshot = snapshot_of(name)
    system = arm.system
    states = []
    for backend in ("compiled", "numpy"):
        with pytest.raises(RuntimeError, match="stop"):
            simulate(
                system.plant,
                system.model,
                ctrl,
                system.reference,
                system.q0,
                system.v0,
                dataclasses.replace(arm.options, backend=backend),
                disturbance=system.disturbance,
                progress=boom,
            )
        states.append(snapshot(ctrl))
    assert_same_state(*states)


# --------------------------------------------------------------------------------------------
# 10. errors


@pytest.mark.parametrize(
    ("kind", "cls"),
    [("computed_torque", "ComputedTorquePD"), ("li_cai", "LiCai"), ("yang_yang", "YangYang")],
)
def test_compiled_backend_with_another_controller_raises(kind, cls):
    """backend="compiled" with a controller the compiled loop does not run (the
    computed-torque PD, Li & Cai, Yang & Yang) raises InvalidParameter naming the reason;
    "auto" runs it in the NumPy loop instead."""
    prep = prepare(load_scenario("paper_example2"), controllers=[kind], duration=0.2)
    system = prep.system
    ctrl = prep.controllers[kind]
    assert type(ctrl).__name__ == cls
    reason = fastloop.why_not(system.plant, system.model, ctrl, prep.options)
    assert reason.endswith(f"not {cls}"), reason
    args = (system.plant, system.model, ctrl, system.reference, system.q0, system.v0)
    only = "FTSMC and Boukattaya et al.'s controller only"
    with pytest.raises(InvalidParameter, match=only) as info:
        simulate(*args, dataclasses.replace(prep.options, backend="compiled"))
    assert reason in str(info.value)
    assert info.value.name == "backend"
    auto = simulate(*args, prep.options)
    assert auto.meta["backend"] == "numpy" and auto.status == "completed"


def test_subclass_of_boukattaya_is_not_compiled(arm):
    """A subclass of Boukattaya (which may override update) is not run by the compiled loop:
    "compiled" raises, "auto" uses the NumPy loop and runs the subclass's own update."""

    class Shifted(Boukattaya):
        def update(self, measurement, reference, model):
            return super().update(measurement, reference, model) + 1.0

    system = arm.system
    ctrl = Shifted(2, DT)
    reason = fastloop.why_not(system.plant, system.model, ctrl, arm.options)
    assert reason.endswith("not Shifted"), reason
    args = (system.plant, system.model, ctrl, system.reference, system.q0, system.v0)
    options = dataclasses.replace(arm.options, duration=0.2)
    with pytest.raises(InvalidParameter, match="not Shifted"):
        simulate(*args, dataclasses.replace(options, backend="compiled"))
    auto = simulate(*args, options)
    assert auto.meta["backend"] == "numpy"
    plain = simulate(*args[:2], Boukattaya(2, DT), *args[3:], options)
    np.testing.assert_array_equal(auto.tau_cmd[0], plain.tau_cmd[0] + 1.0)


@contextmanager
def replaced(obj, name: str, wrapper):
    """``obj.name = wrapper`` on the instance for the duration of the block (then deleted, so
    the class's method shows again and the instance's ``vars`` are as before)."""
    assert name not in vars(obj)
    setattr(obj, name, wrapper)
    try:
        yield
    finally:
        delattr(obj, name)


#: Methods replaced on an instance: (controller type, object (as why_not names it), method,
#: the wrapper adds 1 N·m to the command).
REPLACED_METHODS = {
    "ftsmc.update": ("ftsmc", "controller", "update", True),
    "boukattaya.update": ("boukattaya", "controller", "update", True),
    "observer.update": ("ftsmc", "observer", "update", False),
    "model.terms": ("ftsmc", "model", "terms", False),
    "boukattaya_model.terms": ("boukattaya", "model", "terms", False),
    "plant._forward_dynamics_unchecked": ("ftsmc", "plant", "_forward_dynamics_unchecked", False),
    "reference.sample": ("ftsmc", "reference", "sample", False),
    "disturbance.value": ("boukattaya", "disturbance", "value", False),
}


@pytest.mark.parametrize("case", REPLACED_METHODS.keys())
def test_method_replaced_on_an_instance_runs_in_the_numpy_loop(arm, case):
    """A method replaced on an instance (controller.update, observer.update, model.terms,
    plant._forward_dynamics_unchecked, reference.sample, τ_d's value) would not be called by
    the compiled loop: why_not names the object and the method, "compiled" raises
    InvalidParameter with that reason, and "auto" runs the NumPy loop, which calls the
    wrapper (a +1 N·m bias on the command shows in tau_cmd; a pass-through wrapper gives the
    plain NumPy Result)."""
    name, what, method, bias = REPLACED_METHODS[case]
    system = arm.system
    ctrl = make_controller(name, 2)
    obj = {
        "controller": ctrl,
        "observer": getattr(ctrl, "observer", None),
        "model": system.model,
        "plant": system.plant,
        "reference": system.reference,
        "disturbance": system.disturbance,
    }[what]
    original = getattr(obj, method)
    calls = []

    def wrapper(*args, **kwargs):
        calls.append(1)
        out = original(*args, **kwargs)
        return out + 1.0 if bias else out

    options = dataclasses.replace(arm.options, duration=0.2)
    args = (system.plant, system.model, ctrl, system.reference, system.q0, system.v0)

    def run(backend):
        return simulate(
            *args, dataclasses.replace(options, backend=backend), disturbance=system.disturbance
        )

    with replaced(obj, method, wrapper):
        reason = fastloop.why_not(*args[:3], options, system.reference, system.disturbance)
        assert reason == f"the compiled loop would not call the {what}'s replaced {method}"
        with pytest.raises(InvalidParameter, match=f"{what}'s replaced {method}") as info:
            run("compiled")
        assert info.value.name == "backend"
        assert not calls
        auto = run("auto")
    assert auto.meta["backend"] == "numpy"
    assert calls, "the NumPy loop did not call the replaced method"
    assert fastloop.why_not(*args[:3], options, system.reference, system.disturbance) == ""
    plain = run("numpy")
    if bias:
        np.testing.assert_array_equal(auto.tau_cmd[0], plain.tau_cmd[0] + 1.0, strict=True)
    else:
        assert_same(auto, plain)


class _CountingFVECDO(FVECDO):
    """A user subclass of the FVECDO (counts its updates)."""

    def update(self, *args, **kwargs):
        self.updates += 1
        return super().update(*args, **kwargs)


def test_fvecdo_subclass_as_the_observer_runs_in_the_numpy_loop(arm):
    """An FVECDO subclass assigned as ctrl.observer is refused by the compiled loop ("its own
    FVECDO only"): "compiled" raises, "auto" runs the NumPy loop, which calls the subclass's
    update (a pass-through here: the Result of the plain FTSMC)."""
    system = arm.system
    ctrl = FTSMC.from_preset("example2", 2, DT)
    observer = _CountingFVECDO(2, DT, ctrl.observer_params)
    observer.updates = 0
    ctrl.observer = observer
    options = dataclasses.replace(arm.options, duration=0.2)
    reason = fastloop.why_not(system.plant, system.model, ctrl, options)
    assert "FTSMC with its own FVECDO only" in reason, reason
    args = (system.plant, system.model, ctrl, system.reference, system.q0, system.v0)
    kwargs = dict(disturbance=system.disturbance)
    with pytest.raises(InvalidParameter, match="its own FVECDO only"):
        simulate(*args, dataclasses.replace(options, backend="compiled"), **kwargs)
    assert observer.updates == 0
    auto = simulate(*args, options, **kwargs)
    assert auto.meta["backend"] == "numpy"
    assert observer.updates == len(auto.t)
    plain = simulate(
        *args[:2],
        FTSMC.from_preset("example2", 2, DT),
        *args[3:],
        dataclasses.replace(options, backend="numpy"),
        **kwargs,
    )
    assert_same(auto, plain)


@pytest.mark.parametrize("backend", ["compiled", "numpy", "auto"])
@pytest.mark.parametrize("name", CONTROLLERS)
def test_one_channel_disturbance_on_two_joints_raises(arm, name, backend):
    """A Sinusoids τ_d with 1 channel on the 2-joint arm raises StateError ("dimension
    mismatch ... channels") in every backend (the NumPy loop used to broadcast it, the
    compiled loop to read past its table)."""
    system = arm.system
    with pytest.raises(StateError, match=r"dimension mismatch: the disturbance .* 1 channels"):
        simulate(
            system.plant,
            system.model,
            make_controller(name, 2),
            system.reference,
            system.q0,
            system.v0,
            dataclasses.replace(arm.options, duration=0.2, backend=backend),
            disturbance=Sinusoids([[(1.0, 3.0, 0.0)]]),
        )


def test_unknown_backend_raises():
    """SimulationOptions(backend="fast") raises InvalidParameter listing the backends."""
    with pytest.raises(InvalidParameter, match="'auto', 'numpy', 'compiled'"):
        SimulationOptions(duration=1, backend="fast")


# --------------------------------------------------------------------------------------------
# 11. controller state after a run


def _controller_state(ctrl) -> dict[str, object]:
    obs = ctrl.observer
    return {
        "observer.theta1_hat": obs.theta1_hat.copy(),
        "observer.xi2_hat": obs.xi2_hat.copy(),
        "observer.theta1": obs.theta1.copy(),
        "observer.theta1_tilde": obs.theta1_tilde.copy(),
        "observer.d_hat": obs.d_hat.copy(),
        "observer._xi2_prev": np.array(obs._xi2_prev, copy=True),
        "observer._drift_prev": np.array(obs._drift_prev, copy=True),
        "observer._h_prev": np.array(obs._h_prev, copy=True),
        "observer._started": obs._started,
        "signals.s": ctrl.signals.s.copy(),
        "signals.d_hat": ctrl.signals.d_hat.copy(),
        "signals.obs_error": ctrl.signals.obs_error.copy(),
        "alpha6": ctrl.alpha6.copy(),
        "u_a": ctrl.u_a.copy(),
        "u_b": ctrl.u_b.copy(),
        "_t0": ctrl._t0,
    }


def _boukattaya_state(ctrl) -> dict[str, object]:
    """Boukattaya et al.'s state: the adaptive gains b̂_0, b̂_1, b̂_2 of Eq. 57 (the public
    copy and the array itself) and the logged signals (s; d_hat and obs_error stay NaN)."""
    return {
        "adaptive_gains": ctrl.adaptive_gains,
        "_b_hat": ctrl._b_hat.copy(),
        "signals.s": ctrl.signals.s.copy(),
        "signals.d_hat": ctrl.signals.d_hat.copy(),
        "signals.obs_error": ctrl.signals.obs_error.copy(),
    }


def assert_same_state(fast: dict[str, object], ref: dict[str, object]) -> None:
    """Two snapshots of :func:`_controller_state` are equal, arrays bit for bit."""
    for name, value in ref.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(
                fast[name], value, strict=True, err_msg=f"controller {name} differs"
            )
            assert fast[name].tobytes() == value.tobytes(), f"controller {name}: signed zeros"
        else:
            assert fast[name] == value, f"controller {name}: {fast[name]!r} != {value!r}"


@pytest.mark.parametrize("case", ["completed", "interrupted", "blow-up", "noisy"])
def test_controller_left_as_the_numpy_loop_leaves_it(arm, case):
    """After a run (completed, interrupted, blown up, noisy) the controller's observer
    state, signals, α6, u_a and u_b are bitwise those the NumPy loop leaves."""
    ctrl = FTSMC.from_preset("example2", 2, DT, theta1_hat0=0.3, t_obs=0.5)
    options = dataclasses.replace(arm.options, duration=1.0)
    q0 = arm.system.q0
    if case == "blow-up":
        options = dataclasses.replace(options, blowup=0.5)
        q0 = np.zeros(2)
    elif case == "noisy":
        options = dataclasses.replace(options, noise_q=1e-4, noise_v=1e-3, seed=11)
    system = arm.system
    states, results = [], []
    for backend in ("compiled", "numpy"):
        progress = _CtrlC() if case == "interrupted" else None
        res = simulate(
            system.plant,
            system.model,
            ctrl,
            system.reference,
            q0,
            system.v0,
            dataclasses.replace(options, backend=backend),
            disturbance=system.disturbance,
            progress=progress,
        )
        results.append(res)
        states.append(_controller_state(ctrl))
    assert results[0].meta["backend"] == "compiled"
    expected_status = {"interrupted": "interrupted", "blow-up": "diverged"}.get(case, "completed")
    assert results[0].status == expected_status
    assert_same(*results)
    assert_same_state(*states)


# --------------------------------------------------------------------------------------------
# 12. why_not


def test_why_not(arm):
    """why_not is "" for the paper_example2 FTSMC and Boukattaya setups and names the reason
    otherwise (accelerometer, measured acceleration, Assumption 1 recording, another plant)."""
    system = arm.system
    plant, model = system.plant, system.model
    ctrl = arm.controllers["ftsmc"]
    assert fastloop.why_not(plant, model, ctrl, arm.options) == ""
    bouk = Boukattaya(2, DT)
    assert fastloop.why_not(plant, model, bouk, arm.options) == ""
    with_accel = dataclasses.replace(arm.options, accelerometer=True)
    assert "accelerometer" in fastloop.why_not(plant, model, bouk, with_accel)
    with_floor = dataclasses.replace(arm.options, input_gain_floor=0.1)
    assert "input_gain_floor" in fastloop.why_not(plant, model, bouk, with_floor)
    assert "PerturbedRobot" in fastloop.why_not(model, model, bouk, arm.options)
    accel = dataclasses.replace(arm.options, accelerometer=True)
    assert "accelerometer" in fastloop.why_not(plant, model, ctrl, accel)
    measured = FTSMC.from_preset("example2", 2, DT, acceleration="measured")
    assert "finite-difference" in fastloop.why_not(plant, model, measured, arm.options)
    floor = dataclasses.replace(arm.options, input_gain_floor=0.1)
    assert fastloop.why_not(plant, model, ctrl, floor) != ""
    assert "PerturbedRobot" in fastloop.why_not(model, model, ctrl, arm.options)


def test_observer_once_reset_with_xi2_hat0_is_compiled(arm):
    """An FTSMC whose observer was reset with xi2_hat0=... (simulate resets it anyway, to
    Ξ̂2(0) = Ξ2(0)) is not refused: backend="compiled" runs the compiled loop, with the
    NumPy loop's Result and controller state (Θ̃1(0) = 0: the xi2_hat0 was dropped)."""
    system = arm.system
    ctrl = FTSMC.from_preset("example2", 2, DT)
    options = dataclasses.replace(arm.options, duration=1.0)
    results, states = [], []
    for backend in ("compiled", "numpy"):
        ctrl.observer.reset(xi2_hat0=np.ones(2))
        assert ctrl.observer._xi2_hat0 is not None
        reason = fastloop.why_not(
            system.plant, system.model, ctrl, options, system.reference, system.disturbance
        )
        assert reason == ""
        results.append(
            simulate(
                system.plant,
                system.model,
                ctrl,
                system.reference,
                system.q0,
                system.v0,
                dataclasses.replace(options, backend=backend),
                disturbance=system.disturbance,
            )
        )
        states.append(_controller_state(ctrl))
    fast, ref = results
    assert fast.meta["backend"] == "compiled" and ref.meta["backend"] == "numpy"
    assert fast.status == "completed", fast.message
    np.testing.assert_array_equal(fast.obs_error[0], np.zeros(2))
    assert_same(fast, ref)
    assert_same_state(*states)


# --------------------------------------------------------------------------------------------
# 13. Boukattaya et al.'s controller (Eq. 55–57)
#
# Its Python-float exponents (|e| ** α', |ė| ** β', |ė| ** (2 − β'), |e| ** (α' − 1),
# |ė| ** (β' − 1)) run through NumPy's power loop with a stride-0 exponent, which takes its own
# paths for 2.0 (square), 0.5 (sqrt), 1.0, −1.0 and 0.0; ‖q‖ and q̇·q̇ are BLAS ddot.


def bouk_run(arm, params=None, **changes):
    """arm_run with a fresh Boukattaya et al.'s controller (``params``; Example 2's gains by
    default) whose state after both runs must be the same; returns (compiled, numpy,
    controller as the NumPy run left it)."""
    ctrl = Boukattaya(2, DT, params)
    fast, ref = arm_run(arm, controller=ctrl, snapshot=_boukattaya_state, **changes)
    return fast, ref, ctrl


BOUKATTAYA_OPTIONS = {
    "noise": dict(noise_q=1e-4, noise_v=1e-3, seed=3),
    "torque_limit_30": dict(torque_limit=30.0),
    "torque_limit_per_joint": dict(torque_limit=(40.0, 15.0)),
    "substeps_2": dict(substeps=2),
    "substeps_2_noise_limit": dict(substeps=2, noise_q=1e-4, noise_v=1e-3, torque_limit=30.0),
    "progress_every_7": dict(progress_every=7),
}


@pytest.mark.parametrize("changes", BOUKATTAYA_OPTIONS.values(), ids=BOUKATTAYA_OPTIONS.keys())
def test_boukattaya_option_variants(arm, changes):
    """The arm under Boukattaya et al.'s controller with measurement noise, saturating torque
    limits, RK4 substeps or another progress period, 1.5 s: compiled == NumPy, and the
    controller's state after the run too. It has no observer: d_hat and obs_error are NaN."""
    options = dataclasses.replace(arm.options, **changes)
    fast, ref, _ = bouk_run(arm, options=options)
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)
    assert np.all(np.isnan(fast.d_hat)) and np.all(np.isnan(fast.obs_error))
    if options.torque_limit is not None:
        limit = np.broadcast_to(np.asarray(options.torque_limit, dtype=float), (2,))
        assert np.any(np.abs(fast.tau_cmd) > limit), "the torque limit never saturated"
        assert np.all(np.abs(fast.tau) <= limit)


def test_boukattaya_blow_up_branch(arm):
    """Boukattaya et al.'s controller from rest at q = 0 with a blow-up limit of 0.5: status
    "diverged" with the same blow-up message, arrays and adaptive gains."""
    options = dataclasses.replace(arm.options, blowup=0.5)
    fast, ref, _ = bouk_run(arm, options=options, q0=np.zeros(2), v0=np.zeros(2))
    assert fast.status == "diverged"
    assert fast.message.startswith("blow-up after t = "), fast.message
    assert 10 < len(fast.t) < 1000
    assert_same(fast, ref)


#: BoukattayaParams variants (1 < β' < 2, α' > β'), with the exponents among α', β', 2 − β',
#: α' − 1, β' − 1 that hit a special path of NumPy's power loop.
BOUKATTAYA_PARAMS = {
    "defaults": ({}, {2.0, 1.0}),  # α' = 2: square; α' − 1 = 1
    "beta_1.5": (dict(beta=1.5), {2.0, 1.0, 0.5}),  # 2 − β' = β' − 1 = 0.5: sqrt
    "alpha_3": (dict(alpha=3.0), {2.0}),  # α' − 1 = 2: square
    "beta_4/3": (dict(beta=4.0 / 3.0), {2.0, 1.0}),
    "alpha_1.5_beta_1.25": (dict(alpha=1.5, beta=1.25), {0.5}),  # α' − 1 = 0.5: sqrt
    "beta_1.9_alpha_4": (dict(alpha=4.0, beta=1.9), set()),
    "boundary_layer_0": (dict(boundary_layer=0.0), {2.0, 1.0}),  # the exact sign(s)
    "boundary_layer_0.1": (dict(boundary_layer=0.1), {2.0, 1.0}),
    "frozen_gains": (dict(lambda0=0.0, lambda1=0.0, lambda2=0.0), {2.0, 1.0}),
    "initial_gains": (dict(b0_init=0.5, b1_init=0.2, b2_init=0.05), {2.0, 1.0}),
    "frozen_initial_gains": (
        dict(lambda0=0.0, lambda1=0.0, lambda2=0.0, b0_init=0.5, b1_init=0.2, b2_init=0.05),
        {2.0, 1.0},
    ),
    "other_gains": (
        dict(b1=0.5, b2=2.0, k=5.0, xi=0.5, lambda0=3.0, lambda1=0.5, lambda2=0.1),
        {2.0, 1.0},
    ),
}


@pytest.mark.parametrize("case", BOUKATTAYA_PARAMS.keys())
def test_boukattaya_parameter_variants(arm, case):
    """BoukattayaParams variants (exponents on NumPy's square / sqrt / unit paths or on its
    general pow, the exact sign, frozen or non-zero initial adaptive gains, other gains),
    1.5 s: compiled == NumPy, and the adaptive gains and s after the run too. A gain with
    λ = 0 stays at its initial value; one with λ > 0 grows."""
    overrides, special = BOUKATTAYA_PARAMS[case]
    p = BoukattayaParams(**overrides)
    exponents = {p.alpha, p.beta, 2.0 - p.beta, p.alpha - 1.0, p.beta - 1.0}
    assert exponents & {2.0, 0.5, 1.0, -1.0, 0.0} == special
    fast, ref, ctrl = bouk_run(arm, p)
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)
    gains = ctrl.adaptive_gains
    initial = (p.b0_init, p.b1_init, p.b2_init)
    for row, rate in enumerate((p.lambda0, p.lambda1, p.lambda2)):
        if rate == 0.0:
            assert np.all(gains[row] == initial[row]), f"b̂_{row} moved with λ_{row} = 0"
        else:
            assert np.all(gains[row] > initial[row]), f"b̂_{row} did not adapt"


def test_boukattaya_start_on_the_reference(arm):
    """Started exactly on the reference (e = ė = 0 at t = 0: 0 ** a, sign(0) and tanh(0) in
    Eq. 55–57) with the exact sign: compiled == NumPy."""
    start = arm.system.reference.sample(0.0)
    p = BoukattayaParams(boundary_layer=0.0, beta=1.5)
    fast, ref, _ = bouk_run(arm, p, q0=start.q.copy(), v0=start.v.copy())
    assert fast.s[0].tolist() == [0.0, 0.0]
    assert_same(fast, ref)


@pytest.mark.parametrize("source", ["ur5", "panda"])
def test_boukattaya_on_real_robots(source):
    """UR5 and Panda (default robot scenario: payload, friction, URDF torque limits) under
    Boukattaya et al.'s controller, 1 s: compiled == NumPy, adaptive gains and s too."""
    prep = prepare(robot_scenario(source, duration=1.0), controllers=["ftsmc"])
    system = prep.system
    assert prep.options.torque_limit is not None
    nv = system.model.nv
    fast, ref = run_both(
        system.plant,
        system.model,
        Boukattaya(nv, prep.options.dt),
        system.reference,
        system.q0,
        system.v0,
        prep.options,
        disturbance=system.disturbance,
        snapshot=_boukattaya_state,
    )
    assert fast.status == "completed", fast.message
    assert fast.s.shape == (1001, nv)
    assert_same(fast, ref)


def test_boukattaya_on_the_shipped_mixed_arm():
    """tests/data/mixed_arm (continuous, revolute and prismatic joints) under Boukattaya et
    al.'s controller (built by the scenario layer from its type name), 1 s: compiled ==
    NumPy."""
    urdf = Path(__file__).parent / "data" / "mixed_arm" / "urdf" / "mixed_arm.urdf"
    prep = prepare(robot_scenario(str(urdf), duration=1.0), controllers=["boukattaya"])
    assert type(prep.controllers["boukattaya"]) is Boukattaya
    fast, ref = run_prepared_both(prep, "boukattaya")
    assert fast.status == "completed", fast.message
    assert_same(fast, ref)


@pytest.mark.parametrize("case", ["completed", "interrupted", "blow-up", "noisy"])
def test_boukattaya_left_as_the_numpy_loop_leaves_it(arm, case):
    """After a run (completed, interrupted by Ctrl-C at k = 400, blown up, noisy) Boukattaya
    et al.'s adaptive gains (``adaptive_gains`` and ``_b_hat``) and ``signals.s`` are bitwise
    those the NumPy loop leaves; s is the last logged one and the gains have grown from b̂(0)."""
    p = BoukattayaParams(b0_init=0.3, b1_init=0.1, b2_init=0.02, lambda0=2.0)
    ctrl = Boukattaya(2, DT, p)
    options = dataclasses.replace(arm.options, duration=1.0)
    q0 = arm.system.q0
    if case == "blow-up":
        options = dataclasses.replace(options, blowup=0.5)
        q0 = np.zeros(2)
    elif case == "noisy":
        options = dataclasses.replace(options, noise_q=1e-4, noise_v=1e-3, seed=11)
    system = arm.system
    states, results = [], []
    for backend in ("compiled", "numpy"):
        res = simulate(
            system.plant,
            system.model,
            ctrl,
            system.reference,
            q0,
            system.v0,
            dataclasses.replace(options, backend=backend),
            disturbance=system.disturbance,
            progress=_CtrlC() if case == "interrupted" else None,
        )
        results.append(res)
        states.append(_boukattaya_state(ctrl))
    fast = results[0]
    assert fast.meta["backend"] == "compiled"
    expected_status = {"interrupted": "interrupted", "blow-up": "diverged"}.get(case, "completed")
    assert fast.status == expected_status
    if case == "interrupted":
        assert len(fast.t) == 401
    assert_same(*results)
    assert_same_state(*states)
    compiled_state = states[0]
    np.testing.assert_array_equal(compiled_state["signals.s"], fast.s[-1], strict=True)
    np.testing.assert_array_equal(compiled_state["adaptive_gains"], compiled_state["_b_hat"])
    initial = np.array([p.b0_init, p.b1_init, p.b2_init])[:, None]
    assert np.all(compiled_state["adaptive_gains"] > initial)


def test_boukattaya_reused_controller_starts_again_from_its_initial_gains(arm):
    """A Boukattaya controller that already ran (gains grown) is reset by the compiled loop
    as by the NumPy loop: NumPy run, then two compiled runs on the same object, all equal."""
    p = BoukattayaParams(b0_init=0.3)
    ctrl = Boukattaya(2, DT, p)
    system = arm.system
    options = dataclasses.replace(arm.options, duration=0.5)
    runs, states = [], []
    for backend in ("numpy", "compiled", "compiled"):
        runs.append(
            simulate(
                system.plant,
                system.model,
                ctrl,
                system.reference,
                system.q0,
                system.v0,
                dataclasses.replace(options, backend=backend),
                disturbance=system.disturbance,
            )
        )
        states.append(_boukattaya_state(ctrl))
    assert [r.meta["backend"] for r in runs] == ["numpy", "compiled", "compiled"]
    assert np.all(states[0]["adaptive_gains"][0] > p.b0_init)
    for run, state in zip(runs[1:], states[1:], strict=True):
        assert_same(run, runs[0])
        assert_same_state(state, states[0])
