"""Gains: printed presets, the paper's constraints, per-joint broadcasting, dict construction."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.params import (
    ObserverParams,
    SlidingParams,
    example1,
    example2,
    preset,
)

PRINTED_OBSERVER = dict(
    l1=0.03, l2=12.0, l3=21.0, alpha1=1.0, alpha2=1.0, alpha3=1.0, p1=1.3, lambda1=0.4,
    mu1=0.1, upsilon=0.6,
)  # fmt: skip
PRINTED_SLIDING = dict(
    theta1=1.5, theta2=0.3, omega=1.2, nu1=0.001, alpha5=1.0, alpha6_star=0.6, p2=1.25,
    lambda2=0.25, mu2=0.1, c1=0.4, c2=5.0, c3=0.5, c4=1.5,
)  # fmt: skip


def test_example1_is_printed() -> None:
    """example1() returns every gain printed in §4.1, the eq30 law and η = 2."""
    observer, sliding = example1()
    for name, value in PRINTED_OBSERVER.items():
        assert getattr(observer, name) == value, name
    for name, value in PRINTED_SLIDING.items():
        assert getattr(sliding, name) == value, name
    assert sliding.eta == 2.0
    assert sliding.reaching_law == "eq30"
    assert not sliding.smooth_sign and sliding.high_degree_limit is None


def test_example2_uses_omega_above_one_unless_printed_requested() -> None:
    """example2() uses Ω = 1.2; printed_omega=True gives the printed 0.4 with the opt-in."""
    observer, sliding = example2()
    assert observer == example1()[0]
    assert sliding.omega == 1.2
    _, printed = example2(printed_omega=True)
    assert printed.omega == 0.4 and printed.allow_omega_below_one
    assert dataclasses.replace(printed, omega=1.2, allow_omega_below_one=False) == sliding


def test_preset_by_name_and_unknown_name() -> None:
    """preset() knows example1/example2 and lists the valid names otherwise."""
    assert preset("example1") == example1()
    with pytest.raises(InvalidParameter, match="example1, example2"):
        preset("example3")


def test_omega_below_one_needs_opt_in() -> None:
    """Ω = 0.4 is rejected with the singularity explained, and accepted with the opt-in."""
    with pytest.raises(InvalidParameter, match=r"Ω > 1.*unbounded as Ξ1 → 0.*allow_omega"):
        SlidingParams(omega=0.4)
    with pytest.raises(InvalidParameter, match="Ω > 1"):
        SlidingParams(omega=1.0)
    assert SlidingParams(omega=0.4, allow_omega_below_one=True).omega == 0.4
    with pytest.raises(InvalidParameter, match="> 0 even with the opt-in"):
        SlidingParams(omega=0.0, allow_omega_below_one=True)


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("l1", 0.0, r"must be > 0 \(Eq. 8–10\)"),
        ("l2", -1.0, "must be > 0"),
        ("l3", 0.0, "must be > 0"),
        ("alpha1", 0.0, "must be > 0"),
        ("alpha2", -0.5, "must be > 0"),
        ("alpha3", 0.0, "must be > 0"),
        ("mu1", 0.0, "must be > 0"),
        ("upsilon", 1.0, "0 < Υ < 1"),
        ("upsilon", 0.0, "0 < Υ < 1"),
        ("p1", 1.0, r"p1 > 1.*infinite"),
        ("lambda1", 0.13, r"λ1 > p1·μ1 \(= 0.13\)"),
        ("alpha1", float("nan"), "finite"),
        ("l2", True, "not a boolean"),
        ("l3", "fast", "must be a number"),
        ("l1", "10", "not str"),  # a numeric string is not a number either
    ],
)
def test_observer_constraint_violations_raise(name: str, value: object, match: str) -> None:
    """Each violated observer constraint raises InvalidParameter naming it."""
    with pytest.raises(InvalidParameter, match=match) as info:
        ObserverParams(**{name: value})
    assert info.value.name == name


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("theta1", 0.0, "must be > 0"),
        ("theta2", -0.3, "must be > 0"),
        ("alpha4", 0.0, "must be > 0"),
        ("alpha5", 0.0, "must be > 0"),
        ("alpha6_star", 0.0, "must be > 0"),
        ("mu2", 0.0, "must be > 0"),
        ("nu1", 1.0, "0 < ν1 < 1"),
        ("nu1", 0.0, "0 < ν1 < 1"),
        ("p2", 1.0, r"p2 > 1.*infinite"),
        ("lambda2", 0.125, r"λ2 > p2·μ2 \(= 0.125\)"),
        ("c2", 0.0, "must be > 0"),
        ("c3", -1.0, "must be > 0"),
        ("c4", 1.0, "c4 > 1"),
        ("c1", 0.0, r"needs 0 < c1 < 1 \(Eq. 30\): ψ\(0\)"),
        ("c1", 1.0, r"needs 0 < c1 < 1"),
        ("c1", 0.7, r"c1 < 1/c4 \(= 0.666667\)"),
        ("eta", -0.1, "η ≥ 0"),
        ("reaching_law", "eq18", "'eq30'.*'eq22'"),
        ("smooth_sign", 1, "true or false"),
        ("high_degree_limit", 1.0, "> 1"),
        ("high_degree_limit", float("inf"), "finite"),
        ("high_degree_limit", "big", "number or None"),
        ("allow_omega_below_one", "yes", "true or false"),
    ],
)
def test_sliding_constraint_violations_raise(name: str, value: object, match: str) -> None:
    """Each violated sliding/reaching-law constraint raises InvalidParameter naming it."""
    with pytest.raises(InvalidParameter, match=match) as info:
        SlidingParams(**{name: value})
    assert info.value.name == name


def test_invalid_parameter_is_value_error() -> None:
    """InvalidParameter is also a ValueError, so generic handlers keep working."""
    with pytest.raises(ValueError, match="invalid p2"):
        SlidingParams(p2=0.5)


def test_zero_eta_is_allowed() -> None:
    """η = 0 is valid (Assumption 2 with a perfectly known disturbance bound of 0)."""
    assert SlidingParams(eta=0.0).eta == 0.0


def test_per_joint_gains_broadcast() -> None:
    """Tuples are one value per joint; scalars are repeated; lists become tuples."""
    sliding = SlidingParams(theta1=[1.5, 2.0], eta=(1.0, 3.0))
    assert sliding.theta1 == (1.5, 2.0)
    assert sliding.n_joints == 2
    arrays = sliding.broadcast(2)
    np.testing.assert_array_equal(arrays.theta1, [1.5, 2.0])
    np.testing.assert_array_equal(arrays.c4, [1.5, 1.5])
    assert SlidingParams().n_joints is None
    np.testing.assert_array_equal(ObserverParams().broadcast(3).l2, [12.0, 12.0, 12.0])
    assert SlidingParams(theta1=[2.0]).theta1 == 2.0  # a one-element list is a scalar


def test_per_joint_constraints_checked_elementwise() -> None:
    """A constraint violated by one joint only is still rejected (λ2 > p2μ2 per joint)."""
    with pytest.raises(InvalidParameter, match="λ2 > p2·μ2"):
        SlidingParams(lambda2=(0.25, 0.25), p2=(1.25, 3.0))
    with pytest.raises(InvalidParameter, match="c1 < 1/c4"):
        SlidingParams(c1=(0.4, 0.4), c4=(1.5, 3.0))


def test_per_joint_length_mismatch_raises() -> None:
    """Per-joint gains of different lengths, or not matching nv, are rejected."""
    with pytest.raises(InvalidParameter, match="same length"):
        ObserverParams(l1=(0.03, 0.03), l2=(12.0, 12.0, 12.0))
    with pytest.raises(InvalidParameter, match="nv = 3 joints"):
        SlidingParams(theta1=(1.5, 2.0)).broadcast(3)
    with pytest.raises(InvalidParameter, match="valid gains are"):
        SlidingParams().vector("reaching_law", 2)


def test_from_dict_rejects_unknown_keys_listing_valid_ones() -> None:
    """from_dict and with_overrides reject unknown keys (ScenarioError), suggest the closest
    valid key for a typo and list the valid ones."""
    with pytest.raises(
        ScenarioError, match=r"unknown observer key\(s\) 'gamma'; valid keys are: l1, l2"
    ):
        ObserverParams.from_dict({"l1": 0.05, "gamma": 1.0})
    with pytest.raises(
        ScenarioError,
        match=r"unknown sliding key\(s\) 'omgea' \(did you mean 'omega'\?\); valid keys are: "
        r"theta1, theta2, omega",
    ):
        SlidingParams().with_overrides(omgea=1.3)


def test_from_dict_and_overrides_validate() -> None:
    """Missing keys take the printed defaults; overridden values are validated again."""
    observer = ObserverParams.from_dict({"l1": 0.05, "alpha1": [1.0, 2.0]})
    assert observer.l1 == 0.05 and observer.alpha1 == (1.0, 2.0) and observer.l2 == 12.0
    sliding = SlidingParams.from_dict({"reaching_law": "eq22", "alpha4": 0.6})
    assert sliding.reaching_law == "eq22" and sliding.alpha4 == 0.6
    assert sliding.with_overrides(eta=5.0).eta == 5.0
    with pytest.raises(InvalidParameter, match="Ω > 1"):
        sliding.with_overrides(omega=0.4)


def test_as_dict_round_trip() -> None:
    """as_dict() gives plain values that from_dict() turns back into an equal object."""
    sliding = SlidingParams(theta1=(1.5, 2.0), high_degree_limit=1e3, smooth_sign=True)
    data = sliding.as_dict()
    assert data["theta1"] == [1.5, 2.0]
    assert SlidingParams.from_dict(data) == sliding
    observer = ObserverParams()
    assert ObserverParams.from_dict(observer.as_dict()) == observer


def test_params_are_frozen() -> None:
    """Gains cannot be changed in place (use with_overrides)."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        ObserverParams().l1 = 1.0  # type: ignore[misc]


def test_from_preset_accepts_every_scenario_preset():
    """FTSMC.from_preset and scenario files read one table (params.PRESETS): the printed
    Example 2 (Ω = 0.4) comes with its opt-in, and the opt-in check still applies to overrides."""
    from ftsmc_pin.controllers.ftsmc import FTSMC
    from ftsmc_pin.errors import InvalidParameter
    from ftsmc_pin.params import PRESETS
    from ftsmc_pin.scenario.build import CONTROLLERS
    from ftsmc_pin.scenario.file import ControllerSpec

    assert set(PRESETS) == {"example1", "example2", "example2_printed"}
    for name in PRESETS:
        ctrl = FTSMC.from_preset(name, 2, 1e-3)
        spec = ControllerSpec("ftsmc", "ftsmc", {"preset": name})
        built = CONTROLLERS["ftsmc"](spec, 2, 1e-3)
        assert ctrl.sliding_params == built.sliding_params
        assert ctrl.observer_params == built.observer_params
    printed = FTSMC.from_preset("example2_printed", 2, 1e-3)
    assert printed.sliding_params.omega == 0.4
    assert printed.sliding_params.allow_omega_below_one
    with pytest.raises(InvalidParameter, match="allow_omega_below_one"):
        FTSMC.from_preset("example2", 2, 1e-3, omega=0.4)
    with pytest.raises(InvalidParameter, match="example2_printed"):
        FTSMC.from_preset("example3", 2, 1e-3)
