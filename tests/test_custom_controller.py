"""The researcher's path: a subclass override, a plain Python controller and a new compiled
law in its own file all run in the one simulator loop, with the same semantics."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from _my_law import MySMC, register

from ftsmc_pin.controllers.base import Controller
from ftsmc_pin.controllers.computed_torque import ComputedTorquePD
from ftsmc_pin.controllers.ftsmc import FTSMC
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.scenario import load_scenario, prepare, register_controller, run_prepared
from ftsmc_pin.simulate import SimulationOptions, simulate

DT = 1e-3  # [s]


@pytest.fixture(scope="module")
def example2():
    return prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=2.0)


def _run(prep, ctrl, **options):
    system = prep.system
    return simulate(
        system.plant, system.model, ctrl, system.reference, system.q0, system.v0,
        SimulationOptions(duration=prep.options.duration, **options),
        disturbance=system.disturbance,
    )  # fmt: skip


class HalfFTSMC(FTSMC):
    """The FTSMC with its torque halved, by overriding ``update`` in Python."""

    def update(self, measurement, reference, model):
        return 0.5 * super().update(measurement, reference, model)


def test_an_update_override_in_a_subclass_runs_in_the_simulator(example2) -> None:
    """The simulator calls the subclass's ``update``: every logged command is the override's,
    i.e. half the compiled law's command at the same inputs."""
    ctrl = HalfFTSMC.from_preset("example2", 2, DT)
    res = _run(example2, ctrl)
    assert res.meta["compiled_law"] is False
    twin = FTSMC.from_preset("example2", 2, DT)
    from ftsmc_pin.interfaces import Measurement, ReferenceSample

    model = example2.system.model
    for k in range(0, 400):
        meas = Measurement(
            t=res.t[k], q=res.q[k], v=res.v[k], tau_applied=res.tau[k - 1] if k else np.zeros(2)
        )
        ref = ReferenceSample(q=res.q_des[k], v=res.v_des[k], a=res.a_des[k])
        full = twin.update(meas, ref, model)
        np.testing.assert_allclose(res.tau_cmd[k], 0.5 * full, rtol=1e-12, atol=1e-12)


class PythonPD(Controller):
    """Computed torque PD written in plain NumPy (no compiled law)."""

    name = "python_pd"

    def __init__(self, nv: int, dt: float, kp: float = 100.0, kd: float = 20.0) -> None:
        super().__init__(nv, dt)
        self.kp, self.kd = kp, kd

    def reset(self) -> None:
        pass

    def update(self, measurement, reference, model):
        terms = model.terms(measurement.q, measurement.v)
        accel = (
            reference.a
            - self.kp * (measurement.q - reference.q)
            - self.kd * (measurement.v - reference.v)
            - terms.g
        )
        return terms.h_inv @ accel


@pytest.mark.parametrize(
    "options",
    [{}, {"torque_limit": 20.0, "substeps": 2}, {"noise_q": 1e-4, "noise_v": 1e-3, "seed": 3}],
)
def test_a_plain_python_controller_gets_the_same_loop(example2, options) -> None:
    """A NumPy controller and the compiled computed-torque law (same gains) give the same run
    — hold, saturation, substeps, noise and logging are the loop's, not the controller's.
    Tolerance: the two evaluate M0·(…) in a different order (1e-16 relative per period); the
    PD loop is contracting, so the trajectories stay within 1e-10 rad."""
    a = _run(example2, PythonPD(2, DT), **options)
    b = _run(example2, ComputedTorquePD(2, DT), **options)
    assert a.meta["compiled_law"] is False and b.meta["compiled_law"] is True
    assert a.status == b.status == "completed"
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(a.d_true, b.d_true, rtol=1e-8, atol=1e-8)


class PythonSMC(Controller):
    """The law of tests/_my_law.py in NumPy, to check the compiled one."""

    name = "python_smc"

    def __init__(self, nv, dt, c=5.0, k=5.0, K=2.0, eps=0.01):
        super().__init__(nv, dt)
        self.c, self.k, self.K, self.eps = c, k, K, eps

    def reset(self) -> None:
        pass

    def update(self, measurement, reference, model):
        terms = model.terms(measurement.q, measurement.v)
        e1, e2 = measurement.q - reference.q, measurement.v - reference.v
        s = e2 + self.c * e1
        self.signals.s = s
        g = terms.g - reference.a + self.c * e2 + self.k * s + self.K * np.tanh(s / self.eps)
        return -terms.h_inv @ g


def test_a_new_compiled_law_plugs_in_from_its_own_file(example2, tmp_path) -> None:
    """tests/_my_law.py (a law, its gains record and a CompiledController, nothing else
    edited) runs compiled in simulate() and, once registered, from a scenario file; it equals
    the same law in NumPy."""
    res = _run(example2, MySMC(2, DT))
    assert res.meta["compiled_law"] is True and res.status == "completed"
    ref = _run(example2, PythonSMC(2, DT))
    np.testing.assert_allclose(res.q, ref.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.s, ref.s, rtol=0, atol=1e-8)
    register()
    text = (load_scenario("paper_example2").path).read_text(encoding="utf-8")
    head = text.split("[[controllers]]")[0]
    path = tmp_path / "mine.toml"
    path.write_text(
        head
        + textwrap.dedent("""
        [[controllers]]
        type = "my_smc"
        c = 4.0
        """),
        encoding="utf-8",
    )
    prep = prepare(load_scenario(path), duration=0.5)
    out = run_prepared(prep, "my_smc")
    assert out.status == "completed" and out.meta["compiled_law"] is True
    assert prep.controllers["my_smc"].law_params["c"][0] == 4.0


def test_register_controller_refuses_a_taken_name() -> None:
    with pytest.raises(InvalidParameter, match="already a controller type"):
        register_controller("ftsmc", lambda spec, nv, dt: None)
    with pytest.raises(InvalidParameter, match="identifier"):
        register_controller("my law", lambda spec, nv, dt: None)


def test_controllers_take_their_name_and_state_their_bound_in_the_constructor(tmp_path) -> None:
    """The scenario does not patch built controllers: the name reaches the constructor, the
    FTSMC states the bound of its own reaching law (Eq. 24 for Eq. 22, Eq. 41 + T'_s for
    Eq. 30), baselines state none, and a builder that drops the name is refused by name."""
    from ftsmc_pin import bounds, params
    from ftsmc_pin.errors import ScenarioError, UnsafeName

    obs, sld = params.example2()
    ctrl = FTSMC(2, DT, observer=obs, sliding=sld, name="ftsmc_eq30")
    assert ctrl.name == "ftsmc_eq30" and FTSMC(2, DT).name == "ftsmc"
    assert ctrl.t_bound == pytest.approx(bounds.t_total_practical(sld), rel=1e-15)
    eq22 = sld.with_overrides(reaching_law="eq22")
    assert FTSMC(2, DT, observer=obs, sliding=eq22).t_bound == pytest.approx(
        bounds.t_total(eq22), rel=1e-15
    )
    assert ComputedTorquePD(2, DT, name="pd").t_bound is None
    with pytest.raises(UnsafeName, match="path separator"):
        ComputedTorquePD(2, DT, name="../escaped")

    register_controller("nameless_pd", lambda spec, nv, dt: ComputedTorquePD(nv, dt))
    head = load_scenario("paper_example2").path.read_text(encoding="utf-8")
    path = tmp_path / "s.toml"
    path.write_text(
        head.split("[[controllers]]")[0]
        + textwrap.dedent("""
        [[controllers]]
        type = "nameless_pd"
        name = "my_pd"
        """),
        encoding="utf-8",
    )
    with pytest.raises(ScenarioError, match=r"'my_pd'.*pass name=spec.name"):
        prepare(load_scenario(path), duration=0.1)


def test_the_readme_shows_the_compiled_example_as_it_is() -> None:
    """docs/controller.md ("Change the controller") shows tests/_my_law.py's gains, law and
    class verbatim."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    src = (root / "tests" / "_my_law.py").read_text(encoding="utf-8")
    body = src[src.index("@dataclass(frozen=True)") : src.index("def register()")].rstrip()
    readme = (root / "docs" / "controller.md").read_text(encoding="utf-8")
    assert "```text\n" + body + "\n```" in readme
