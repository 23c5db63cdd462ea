"""The implicit scheme in closed loop: far field, observer from large errors, chattering.

The targets of issue 17, measured by the run's own metrics (Example 2 at 1 ms, default plant)
and on the nominal double integrator. Each comparison names its reference: the explicit law
run alongside, Boukattaya's regression reference (tests/data/examples_reference.json, which
tests/test_examples_regression.py keeps within 1 % of the live law), or an independent count.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from _oracle import oracle_error_rate, oracle_implicit

from ftsmc_pin import sampling
from ftsmc_pin.controllers.ftsmc import FTSMC, sliding_variable
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.observer import FVECDO
from ftsmc_pin.params import ObserverParams, SlidingParams, example2
from ftsmc_pin.scenario import load_scenario, parse_scenario, prepare, robot_scenario, run_prepared

DT = 1e-3  # [s]
REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "examples_reference.json").read_text(encoding="utf-8")
)


class DoubleIntegrator:
    """ControlModel of q̈ = τ: g = 0, h = h⁻¹ = 1."""

    nv = 1

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        return NominalTerms(np.zeros(1), np.eye(1), np.eye(1))


def _double_integrator(s0: float, periods: int, discretization: str) -> np.ndarray:
    """FTSMC + FVECDO on q̈ = τ, exact ZOH, from Ξ1 = 0, Ξ2 = s(0) = s0; s_k per period."""
    ctrl = FTSMC(1, DT, sliding=SlidingParams(), discretization=discretization)
    model, ref = DoubleIntegrator(), ReferenceSample(np.zeros(1), np.zeros(1), np.zeros(1))
    q, v, tau = np.zeros(1), np.array([s0]), np.zeros(1)
    s = np.full(periods, np.nan)
    for k in range(periods):
        u = ctrl.update(Measurement(k * DT, q, v, tau), ref, model)
        s[k] = ctrl.signals.s[0]
        if not np.all(np.isfinite(u)) or abs(v[0]) > 1e9:
            break
        q, v, tau = q + v * DT + 0.5 * u * DT**2, v + u * DT, u
    return s


def test_double_integrator_from_any_velocity_in_bounded_periods() -> None:
    """The whole loop (s includes the Ξ1 terms, the observer runs) from s(0) = ±1e-4 … ±1e6
    rad/s: under the implicit law s enters |s| ≤ 1e-3 for good within a number of periods that
    stops growing with s(0) — measured 193 (from 1), 377–384 (from 89 to 1e5), 469 (from
    1e6), against the reaching map's 382–384 periods for α6 = α6* + η (tests/test_implicit.py)
    — and ends at rounding level or on its way there (|s| < 1e-3 over the last 400 periods).
    The explicit law diverges from 100 rad/s (its limit 89.1 rad/s, tests/test_ftsmc.py).

    (|s_k| is not monotone in this loop: while Ξ1 crosses the tanh(Ξ1/ν1) layer, ν1 = 1e-3 rad,
    the part ϑ2 tanh(Ξ1/ν1) of s changes non-linearly within one period, which the law, built
    on the value at t_k, cannot anticipate; s leaves the band once by up to 5e-3 from s(0) = 1.)
    """
    entries = {}
    for s0 in (1e-4, 1.0, 89.0, 1e2, 1e3, 1e4, 1e5, 1e6):
        for sign in (1.0, -1.0):
            s = _double_integrator(sign * s0, 1000, "implicit")
            assert np.isfinite(s).all()
            outside = np.flatnonzero(np.abs(s) > 1e-3)
            entries[sign * s0] = 0 if outside.size == 0 else int(outside[-1]) + 1
            assert np.abs(s[600:]).max() < 1e-3
    assert max(entries.values()) <= 500  # measured 469, from ±1e6 rad/s
    assert not np.isfinite(_double_integrator(100.0, 1000, "explicit")).all()


@pytest.fixture(scope="module")
def recorded():
    """2 s of Example 2 under the implicit law, logged every period, and its model."""
    prep = prepare(load_scenario("paper_example2_variants").with_duration(2.0),
                   controllers=["ftsmc_implicit"])  # fmt: skip
    return run_prepared(prep, "ftsmc_implicit"), prep.system.model


def _oracle_periods(x0: float, g, dt: float) -> int:
    x, k = x0, 0
    while x != 0.0:
        x = oracle_implicit(x, lambda y: oracle_error_rate(y, g), g.alpha1, dt)
        k += 1
    return k


def test_observer_alone_from_large_errors(recorded) -> None:
    """The FVECDO fed a recorded run from Θ̃1(0) up to ±1e4 rad/s: the implicit correction
    brings Θ̃1 to 0 (to rounding, 1e-9) in the number of periods brentq's iteration of the
    inclusion gives (±1), after which D̂a is that of the observer started consistent; the
    explicit correction diverges from 12.6 rad/s (its limit 12.51, tests/test_observer.py)."""
    from types import SimpleNamespace

    res, model = recorded
    obs, _ = example2()
    g = SimpleNamespace(**{n: float(getattr(obs, n)) for n in ObserverParams._gain_fields})
    ref = sampling.replay_observer(res, model, obs, 0.0, "implicit", DT)
    for e0 in (12.6, -100.0, 1e3, 1e4, -1e4):
        rep = sampling.replay_observer(res, model, obs, e0, "implicit", DT)
        k = rep.periods_to_zero(1e-9)
        assert k is not None
        assert abs(k - _oracle_periods(e0, g, DT)) <= 1
        assert k <= 40  # measured 34–36 (the report's worst case over 1e-6…1e6: 37)
        # after Θ̃1 = 0 the estimate is the model inversion; Θ̃1 ≲ 1e-13 moves it by ℓ1·Θ̃1
        np.testing.assert_allclose(rep.d_hat[k + 1 :], ref.d_hat[k + 1 :], rtol=0, atol=1e-9)
    explicit = sampling.replay_observer(res, model, obs, 12.6, "explicit", DT)
    assert explicit.periods_to_zero(1e-2) is None


def _example2_runs(tables, duration):
    prep = prepare(sampling.scenario_variant("paper_example2", tables, duration=duration))
    return {name: run_prepared(prep, name) for name in prep.controllers}


def test_closed_loop_observer_started_far_off() -> None:
    """Example 2 with Θ̂1(0) = ±1e3 rad/s: the implicit loop settles within 5 % of the
    consistent start's settling time (measured 1.104 and 1.112 s against 1.111 s); the
    explicit loop diverges from Θ̂1(0) = 12.6."""
    runs = _example2_runs(
        [
            {"type": "ftsmc", "name": "consistent", "discretization": "implicit"},
            {"type": "ftsmc", "name": "plus", "discretization": "implicit", "theta1_hat0": 1e3},
            {"type": "ftsmc", "name": "minus", "discretization": "implicit", "theta1_hat0": -1e3},
            {"type": "ftsmc", "name": "explicit", "theta1_hat0": 12.6},
        ],
        2.0,
    )
    base = compute_metrics(runs["consistent"]).settling_time_s
    for name in ("plus", "minus"):
        m = compute_metrics(runs[name])
        assert m.status == "completed"
        assert abs(m.settling_time_s - base) <= 0.05 * base
        assert np.all(np.abs(runs[name].obs_error[40:]) <= 1e-9)  # Θ̃1 = 0 from period ≤ 36
    assert compute_metrics(runs["explicit"]).status == "diverged"


def test_arm_from_large_joint_velocities() -> None:
    """The two-link arm of Example 2 from q̇(0) = (±1000, ±1000) rad/s (every sign pattern):
    the implicit law settles to 1e-3 rad; the explicit law diverges from 100 rad/s."""
    tables = [dict(c) for c in sampling.FTSMC_BOTH]
    prep = prepare(sampling.scenario_variant("paper_example2", tables, duration=3.0))
    for v0 in ((1000.0, 1000.0), (1000.0, -1000.0), (-1000.0, 1000.0), (-1000.0, -1000.0)):
        m = compute_metrics(run_prepared(prep, "implicit", v0=np.array(v0)))
        assert m.status == "completed" and m.settling_time_s is not None, v0
    m = compute_metrics(run_prepared(prep, "explicit", v0=np.array([100.0, 100.0])))
    assert m.status == "diverged"


def test_example2_chattering_and_accuracy_targets() -> None:
    """Example 2 at 1 ms (20 s, default plant): the implicit law's steady chattering index is
    below Boukattaya's, its whole-run chattering below 1 % of the explicit law's, steady RMS
    Ξ1 ≤ 1e-8 rad, settling within 5 % of the explicit law's, max |τ| and RMS τ not above.

    Measured: steady chattering 14.3 against 18.9 N·m/s (Boukattaya), whole run 114 against
    69 900 N·m/s (0.16 %), RMS Ξ1 3.6e-9 rad, settling 1.111 s for both, max |τ| 465 against
    485 N·m, RMS τ 28.6 against 35.8 N·m.
    """
    prep = prepare(load_scenario("paper_example2_variants"),
                   controllers=["ftsmc", "ftsmc_implicit"])  # fmt: skip
    exp = compute_metrics(run_prepared(prep, "ftsmc"))
    imp = compute_metrics(run_prepared(prep, "ftsmc_implicit"))
    bouk = REFERENCE["paper_example2/boukattaya"]
    assert imp.chattering_steady < bouk["chattering_steady"]
    assert imp.chattering < 0.01 * exp.chattering
    assert imp.rms_error_rad <= 1e-8
    assert abs(imp.settling_time_s - exp.settling_time_s) <= 0.05 * exp.settling_time_s
    assert imp.max_torque_nm <= exp.max_torque_nm
    assert imp.rms_torque_nm <= exp.rms_torque_nm


def test_discretization_defaults_and_errors() -> None:
    """Explicit by default (Examples 1 and 2 keep the paper's scheme); the --robot scenario
    uses the implicit scheme; a wrong name is an InvalidParameter / ScenarioError."""
    assert not FTSMC(1, DT).law_options["implicit"][0]
    assert FVECDO(1, DT, ObserverParams()).discretization == "explicit"
    for name in ("paper_example1", "paper_example2"):
        prep = prepare(load_scenario(name))
        for ctrl in prep.controllers.values():
            if isinstance(ctrl, FTSMC):
                assert ctrl.discretization == "explicit"
    sc = robot_scenario("two_link_arm", duration=0.01)
    ftsmc = [c for c in prepare(sc).controllers.values() if isinstance(c, FTSMC)]
    assert ftsmc and all(c.discretization == "implicit" for c in ftsmc)
    assert FTSMC.from_preset("example2", 2, DT, discretization="implicit").discretization == (
        "implicit"
    )
    with pytest.raises(InvalidParameter, match="discretization"):
        FTSMC(1, DT, discretization="backward")
    with pytest.raises(InvalidParameter, match="discretization"):
        FVECDO(1, DT, ObserverParams(), discretization=None)  # type: ignore[arg-type]
    data = {
        "duration": 0.01,
        "system": {"kind": "pendulum"},
        "reference": {"type": "paper_example1"},
        "controllers": [{"type": "ftsmc", "preset": "example1", "discretization": "Implicit"}],
    }
    with pytest.raises((ScenarioError, InvalidParameter), match="discretization"):
        prepare(parse_scenario(data))
    with pytest.raises(InvalidParameter, match="q0/v0"):
        sampling.scenario_variant("paper_example2", sampling.FTSMC_BOTH, q0=[0.0, 0.0])


def test_sliding_variable_unchanged_by_the_field() -> None:
    """The explicit law reads the same gains: the record's new field does not move s."""
    rec = FTSMC(1, DT).law_gains[0]
    assert float(sliding_variable(0.3, -0.2, rec)) == pytest.approx(
        -0.2 + 1.5 * 0.3**1.2 + 0.3 * math.tanh(0.3 / 0.001), rel=1e-15
    )


def test_pendulum_sweep_from_large_errors() -> None:
    """``ftsmc-pin sweep``'s states (seed 0, --n 60 --min-error 1 --max-error 100) on Example 1:
    the implicit law settles in 59 of 60 runs (max 3.23 s) against the explicit law's 36; the
    one run it loses crosses x1 ≡ π/2 (mod 2π) where h(x) = 0 (Assumption 1 fails: the run
    records |h| < b) and the torque −h⁻¹(u_a + u_b) blows up (the explicit law, on another
    trajectory from the same state, passes there)."""
    from ftsmc_pin.sweep import iter_random_initial_states, run_sweep

    both = [
        {"type": "ftsmc", "name": "explicit", "preset": "example1"},
        {"type": "ftsmc", "name": "implicit", "preset": "example1", "discretization": "implicit"},
    ]
    sc = sampling.scenario_variant("paper_example1", both)
    ref0 = prepare(sc).system.reference.sample(0.0)
    states = list(iter_random_initial_states(ref0.q, ref0.v, 60, seed=0, min_error=1.0,
                                             max_error=100.0))  # fmt: skip
    recs = run_sweep(sc, states, workers=1)
    imp = [r for r in recs if r.controller == "implicit"]
    exp = [r for r in recs if r.controller == "explicit"]
    lost = [r for r in imp if not math.isfinite(r.settling_time_s)]
    assert len(lost) <= 1 and all(r.assumption1_violations > 0 for r in lost)
    assert max(r.settling_time_s for r in imp if r not in lost) < 3.5  # measured 3.23 s
    assert sum(math.isfinite(r.settling_time_s) for r in exp) <= 40  # measured 36
