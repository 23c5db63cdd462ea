"""Settling-time bounds: hand values, Lemma 1 vs the exact bound vs quadrature, identities."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ftsmc_pin import bounds
from ftsmc_pin.controllers.ftsmc import reaching_settling_time
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.observer import observer_settling_time
from ftsmc_pin.params import ObserverParams, SlidingParams, example1, example2
from ftsmc_pin.settling import settling_time_report


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def test_t_obs_printed_gains() -> None:
    """T_Obs (Eq. 13) with the printed observer gains is ≈ 4.92 s (hand value 4.91632 s)."""
    # β1 = 2^1.15, β2 = 2, β3 = 2^0.8: 2/(2·0.4)·ln(1 + 2/2^0.8) + 2/(2^1.15·0.3)
    hand = 2 / (2 * 0.4) * math.log(1 + 2 / 2**0.8) + 2 / (2**1.15 * 0.3)
    assert bounds.t_obs(ObserverParams()) == pytest.approx(hand, rel=1e-14)
    assert bounds.t_obs(ObserverParams()) == pytest.approx(4.92, abs=5e-3)


def test_lemma1_hand_value() -> None:
    """Eq. 5: α = 2, β = 4, q1 = ½, q2 = 3/2 gives 1/(2·½) + 1/(4·½) = 1.5 s."""
    assert bounds.lemma1_bound(2.0, 4.0, 0.5, 1.5) == pytest.approx(1.5, rel=1e-15)


def test_exact_bound_symmetric_case() -> None:
    """p = 1 − a, q = 1 + a: the exact bound is π/(2a√(αβ)) (Parsegov et al. 2012)."""
    alpha, beta, a = 3.0, 0.7, 0.25
    expected = math.pi / (2 * a * math.sqrt(alpha * beta))
    assert bounds.exact_bound(alpha, 1 - a, beta, 1 + a) == pytest.approx(expected, rel=1e-14)


def test_exact_bound_never_above_lemma1_and_matches_quadrature(rng: np.random.Generator) -> None:
    """For random (α, p, β, q), exact ≤ Lemma 1 and exact = ∫₀^∞ dV/(αV^p + βV^q)."""
    for _ in range(40):
        alpha, beta = 10 ** rng.uniform(-1.5, 1.5, size=2)
        p = rng.uniform(0.05, 0.95)
        q = rng.uniform(1.05, 3.0)
        exact = bounds.exact_bound(alpha, p, beta, q)
        assert exact <= bounds.lemma1_bound(alpha, beta, p, q)
        quad = bounds.quadrature_bound([(alpha, p), (beta, q)])
        # quad runs at epsrel 1e-11 on pieces split at 1e-8..1e4: 1e-8 is ample
        assert quad == pytest.approx(exact, rel=1e-8)


def test_quadrature_partial_interval_is_closed_form() -> None:
    """∫_{0}^{v0} dV/(βV^½) = 2√v0/β, and the integral over an empty interval is 0."""
    assert bounds.quadrature_bound([(2.0, 0.5)], v0=9.0) == pytest.approx(3.0, rel=1e-10)
    assert bounds.quadrature_bound([(2.0, 0.5)], v0=1.0, v_end=1.0) == 0.0


def test_observer_bounds_are_ordered() -> None:
    """True error dynamics ≤ exact worst case of Eq. 12 ≤ T_Obs of Eq. 13."""
    observer = ObserverParams()
    b1, b2, b3 = (float(b[0]) for b in bounds.observer_betas(observer))
    quad = bounds.quadrature_bound([(b1, 1.15), (b2, 1.0), (b3, 0.8)])
    assert bounds.t_obs_quadrature(observer) == pytest.approx(quad, rel=1e-12)
    exact = observer_settling_time(observer)
    assert exact < bounds.t_obs_quadrature(observer) < bounds.t_obs(observer)
    # the ℓ2ℓ3 = 252 /s term dropped by Eq. 12 makes the true worst case ~30 ms
    assert exact == pytest.approx(0.02934, abs=1e-5)


def test_reaching_bound_hand_value() -> None:
    """T'_r (Eq. 23) with α4 = 1: 2/2·ln(1 + 2/(0.6√2)) + 2/(2^1.125·0.25)."""
    hand = math.log(1 + 2 / (0.6 * math.sqrt(2))) + 2 / (2**1.125 * 0.25)
    assert bounds.t_reach(SlidingParams()) == pytest.approx(hand, rel=1e-14)


def test_sliding_bound_is_lemma1_of_eq29() -> None:
    """Derived T'_s = Lemma 1 with (κ2, ½) and (κ1, (Ω+1)/2); the printed form differs."""
    sliding = SlidingParams()
    k = bounds.sliding_kappas(sliding)
    k1, k2 = float(k["kappa1"][0]), float(k["kappa2"][0])
    derived = bounds.lemma1_bound(k2, k1, 0.5, (1.2 + 1) / 2)
    assert bounds.t_slide(sliding) == pytest.approx(derived, rel=1e-14)
    assert bounds.t_slide(sliding) == pytest.approx(2 / k2 + 2 / (k1 * 0.2), rel=1e-14)
    assert bounds.t_slide_printed(sliding) == pytest.approx(2 / (k1 * 2.2) + 2 / k2, rel=1e-14)
    assert bounds.t_slide_printed(sliding) < bounds.t_slide(sliding)
    total = bounds.t_reach(sliding) + bounds.t_slide(sliding)
    assert bounds.t_total(sliding) == pytest.approx(total, rel=1e-15)


def test_sliding_bound_infinite_for_omega_at_most_one() -> None:
    """With the printed Example 2 Ω = 0.4 the derived T'_s is infinite (no fixed time)."""
    _, printed = example2(printed_omega=True)
    assert bounds.t_slide(printed) == math.inf
    assert math.isfinite(bounds.t_slide_printed(printed))


def test_practical_bounds_reduce_to_eq23_when_alpha4_is_iota() -> None:
    """Eq. 39 with δ0 → 1 equals Eq. 23 with α4 = ι = c1c4 (κ3 = β4, κ4 = β5, κ5 = β6)."""
    sliding = SlidingParams(alpha4=0.4 * 1.5)
    delta0 = 1 - 1e-12
    # the 1e-12 shift of δ0 changes the bound by ~1e-12 relative
    assert bounds.t_reach1_practical(sliding, delta0) == pytest.approx(
        bounds.t_reach(sliding), rel=1e-10
    )


def test_practical_bounds_hand_values_and_order() -> None:
    """Eq. 39 ≤ Eq. 41; Φ (Eq. 40) ≤ Eq. 38 radius; hand values of the three radii."""
    sliding = SlidingParams()
    for delta0 in (0.1, 0.5, 0.9):
        assert bounds.t_reach1_practical(sliding, delta0) <= bounds.t_reach_practical(
            sliding, delta0
        )
        assert bounds.residual_s(sliding, delta0) <= bounds.residual_s_eq38(sliding, delta0)
    r = 0.6 * 0.2785 * 0.001  # α6* ϖ ν1
    k3, k4, k5 = 0.6 * 2**1.125, 2.0, 0.6 * math.sqrt(2)
    radii = [
        math.sqrt(2 * (r / (k3 * 0.5)) ** (2 / 2.25)),
        math.sqrt(2 * r / (k4 * 0.5)),
        math.sqrt(2 * (r / (k5 * 0.5)) ** 2),
    ]
    assert bounds.residual_s_eq38(sliding, 0.5) == pytest.approx(radii[0], rel=1e-14)
    assert bounds.residual_s(sliding, 0.5) == pytest.approx(min(radii), rel=1e-14)
    forms = [
        2 / k4 * math.log(1 + k4 / k5) + 2 / (0.5 * k3 * 0.25),
        2 / (0.5 * k4) * math.log(1 + 0.5 * k4 / k5) + 2 / (k3 * 0.25),
        2 / k4 * math.log(1 + k4 / (0.5 * k5)) + 2 / (k3 * 0.25),
    ]
    assert bounds.t_reach_practical(sliding, 0.5) == pytest.approx(max(forms), rel=1e-14)
    total = bounds.t_reach_practical(sliding, 0.5) + bounds.t_slide(sliding)
    assert bounds.t_total_practical(sliding, 0.5) == pytest.approx(total, rel=1e-15)
    # a larger α6 (before T_Obs) gives a larger residual set
    assert bounds.residual_s(sliding, 0.5, alpha6=3.0) > bounds.residual_s(sliding, 0.5)


def test_residual_xi1_hand_value() -> None:
    """|Ξ1| residual: V3 ≤ min{(r/(½κ1))^(2/(Ω+1)), (r/(½κ2))²}, r = ϑ2ϖν1."""
    sliding = SlidingParams()
    r = 0.3 * 0.2785 * 0.001
    k1, k2 = 1.5 * 2**1.1, math.sqrt(2) * 0.3
    v3 = min((r / (0.5 * k1)) ** (2 / 2.2), (r / (0.5 * k2)) ** 2)
    assert bounds.residual_xi1(sliding, 0.5) == pytest.approx(math.sqrt(2 * v3), rel=1e-14)


def test_per_joint_bounds_take_the_worst_joint() -> None:
    """With per-joint gains every bound is the worst (largest) over the joints."""
    slow = SlidingParams(alpha5=0.5)
    both = SlidingParams(alpha5=(1.0, 0.5))
    assert bounds.t_reach(both) == pytest.approx(bounds.t_reach(slow), rel=1e-15)
    assert bounds.residual_s(both) == pytest.approx(
        max(bounds.residual_s(slow), bounds.residual_s(SlidingParams())), rel=1e-15
    )
    obs_both = ObserverParams(alpha1=(1.0, 0.5))
    assert bounds.t_obs(obs_both) == pytest.approx(bounds.t_obs(ObserverParams(alpha1=0.5)))
    assert observer_settling_time(obs_both) == pytest.approx(
        observer_settling_time(ObserverParams(alpha1=0.5)), rel=1e-12
    )


def test_report_contents_and_format() -> None:
    """The report holds every bound, serializes to JSON and prints equation numbers/units."""
    observer, sliding = example1()
    report = settling_time_report(observer, sliding, delta0=0.5)
    assert report.t_obs == pytest.approx(bounds.t_obs(observer))
    assert report.t_total_practical == pytest.approx(bounds.t_total_practical(sliding, 0.5))
    data = json.loads(json.dumps(report.as_dict()))
    assert data["reaching_law"] == "eq30" and data["delta0"] == 0.5
    text = report.format()
    for needle in ("Eq. 13", "Eq. 23", "Eq. 24", "Eq. 39", "Eq. 40", "Eq. 41", " s", "rad/s"):
        assert needle in text


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: bounds.lemma1_bound(1.0, 1.0, 1.0, 2.0), "0 < q1 < 1 < q2"),
        (lambda: bounds.lemma1_bound(0.0, 1.0, 0.5, 2.0), "α, β > 0"),
        (lambda: bounds.exact_bound(1.0, 0.5, 1.0, 1.0), "0 ≤ p < 1 < q"),
        (lambda: bounds.quadrature_bound([(-1.0, 0.5)]), "c > 0"),
        (lambda: bounds.residual_s(SlidingParams(), delta0=1.0), "0 < δ0 < 1"),
        (lambda: observer_settling_time(ObserverParams(), 1.0, 2.0), "band"),
    ],
)
def test_invalid_bound_arguments_raise(call, match: str) -> None:
    """Bound functions reject arguments outside their hypotheses."""
    with pytest.raises(InvalidParameter, match=match):
        call()


def test_report_names_say_what_each_observer_time_is() -> None:
    """The JSON keys and the text name the same two worst cases, in the same order: Eq. 12's
    comparison system (what T_Obs bounds, 3.5 s) and the true error dynamics (0.03 s)."""
    observer, sliding = example1()
    report = settling_time_report(observer, sliding)
    data = report.as_dict()
    assert "t_obs_exact" not in data and "t_obs_quadrature" not in data
    assert data["t_obs_eq12_worst_case"] == pytest.approx(bounds.t_obs_quadrature(observer))
    assert data["t_obs_true_dynamics_worst_case"] == pytest.approx(observer_settling_time(observer))
    assert data["t_obs_true_dynamics_worst_case"] < data["t_obs_eq12_worst_case"] < data["t_obs"]
    text = report.format()
    assert "exact worst case" not in text
    assert text.index("Eq. 12's comparison system") < text.index("true error dynamics")


def test_bounds_cli_says_which_gains_are_not_as_printed(capsys) -> None:
    """`ftsmc-pin bounds example2` says Ω = 1.2 replaces the printed 0.4; example1 is as printed;
    `--json` is strict JSON with the report's keys."""
    from ftsmc_pin.cli import main

    assert main(["bounds", "example2"]) == 0
    out = capsys.readouterr().out
    assert "except Ω = 1.2" in out and "printed Ω = 0.4" in out
    assert main(["bounds", "example1"]) == 0
    assert "Gains: example1, as printed in §4 of the paper" in capsys.readouterr().out
    assert main(["bounds", "example2", "--json"]) == 0

    def reject(name: str) -> None:
        raise ValueError(f"non-standard JSON constant {name}")

    data = json.loads(capsys.readouterr().out, parse_constant=reject)
    assert set(data) == set(settling_time_report(*example2()).as_dict())


def test_reaching_settling_time_integrates_the_laws_R() -> None:
    """∫ds/R(s) of ṡ = −R(s) with the compiled reaching term equals the quadrature of the NumPy
    transcription's R (tests/_oracle.py) to 1e-9 (both quad at 1e-11), per joint the worst, and
    for the Eq. 22 law stays below T'_r of Eq. 23, the bound proven for it."""
    from types import SimpleNamespace

    from _oracle import oracle_reaching
    from scipy.integrate import quad

    def oracle_time(sp: SlidingParams, joint: int = 0) -> float:
        g = sp.broadcast(sp.n_joints or 1)
        gj = SimpleNamespace(**{n: float(getattr(g, n)[joint]) for n in sp._gain_fields})
        knots = [0.0, 1e-8, 1e-4, 1e-2, 1.0, 1e2, 1e4, math.inf]
        return sum(
            quad(lambda s: 1.0 / oracle_reaching(s, gj.alpha6_star, gj, sp), a, b, limit=200,
                 epsabs=0.0, epsrel=1e-11)[0]
            for a, b in zip(knots[:-1], knots[1:], strict=True)
        )  # fmt: skip

    for sp in (SlidingParams(), SlidingParams(reaching_law="eq22", alpha4=1.3)):
        assert reaching_settling_time(sp) == pytest.approx(oracle_time(sp), rel=1e-9)
    eq22 = SlidingParams(reaching_law="eq22")
    assert reaching_settling_time(eq22) < bounds.t_reach(eq22)
    per_joint = SlidingParams(alpha5=(1.0, 0.5))  # the slower joint decides
    assert reaching_settling_time(per_joint) == pytest.approx(oracle_time(per_joint, 1), rel=1e-9)
    with pytest.raises(InvalidParameter, match="band"):
        reaching_settling_time(SlidingParams(), 1.0, 2.0)
