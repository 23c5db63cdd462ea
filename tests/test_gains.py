"""Gains are found by type and declare their range; each law's record is built from them."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Annotated, Optional  # noqa: UP035 (Optional is what the test is about)

import pytest

from ftsmc_pin.controllers.boukattaya import BOUKATTAYA_DTYPE, BoukattayaParams
from ftsmc_pin.controllers.computed_torque import COMPUTED_TORQUE_DTYPE, ComputedTorqueParams
from ftsmc_pin.controllers.ftsmc import FTSMC_DTYPE
from ftsmc_pin.controllers.li_cai import LI_CAI_DTYPE, LiCaiParams
from ftsmc_pin.controllers.variable_exponent import (
    VARIABLE_EXPONENT_DTYPE,
    VariableExponentParams,
)
from ftsmc_pin.controllers.yang_yang import YANG_YANG_DTYPE, YangYangParams
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.gains import UNBOUNDED, GainRange, gain_fields, gain_names
from ftsmc_pin.observer import OBSERVER_DTYPE
from ftsmc_pin.params import ObserverParams, SlidingParams
from ftsmc_pin.validation import Gain

PARAMS = (
    ObserverParams,
    SlidingParams,
    BoukattayaParams,
    LiCaiParams,
    YangYangParams,
    VariableExponentParams,
    ComputedTorqueParams,
)


@dataclass(frozen=True)
class _Example:
    a: Annotated[Gain, GainRange.positive()] = 1.0
    b: Annotated[float, GainRange.above(1.0)] | None = None
    c: float = 2.0  # a number without a range: not a gain
    d: Optional[Annotated[Gain, GainRange.between(0.0, 1.0)]] = 0.5  # noqa: UP045
    e: bool = False
    f: Gain = 1.0  # a gain of no declared range
    g: Gain | None = None


def test_gains_are_found_by_type_under_postponed_annotations_and_optional() -> None:
    """This module has ``from __future__ import annotations`` (every hint is a string): the
    ranges are found in the resolved hints, inside ``X | None`` and ``Optional[X]`` too."""
    found = {f.name: f for f in gain_fields(_Example)}
    assert list(found) == ["a", "b", "d", "f", "g"]
    assert found["f"].range == UNBOUNDED and found["g"].optional
    assert (found["a"].per_joint, found["a"].optional) == (True, False)
    assert (found["b"].per_joint, found["b"].optional) == (False, True)
    assert (found["d"].per_joint, found["d"].optional) == (True, True)
    assert found["d"].range == GainRange(0.0, 1.0)
    assert gain_names(_Example, optional=False) == ("a", "f")


def test_ranges_read_as_intervals() -> None:
    assert str(GainRange.positive()) == "(0, ∞), log scale"
    assert str(GainRange.non_negative(log=False)) == "[0, ∞)"
    assert str(GainRange.between(1.0, 2.0, low_closed=True)) == "[1, 2)"
    r = GainRange.between(0.0, 1.0)
    assert r.contains(0.5) and r.contains((0.1, 0.9))
    assert not r.contains(0.0) and not r.contains(1.0) and not r.contains((0.5, 1.5))
    with pytest.raises(ValueError):
        GainRange(2.0, 1.0)
    with pytest.raises(ValueError):
        GainRange(-1.0, 1.0, log=True)


def _outside(rng: GainRange) -> list[float]:
    """Values just outside each finite end of the range."""
    out = []
    for end, closed, side in ((rng.low, rng.low_closed, -1.0), (rng.high, rng.high_closed, 1.0)):
        if math.isfinite(end):
            out.append(end + side * max(1e-3, 1e-3 * abs(end)) if closed else end)
    return out


@pytest.mark.parametrize("cls", PARAMS, ids=lambda c: c.__name__)
def test_every_gain_declares_a_range_its_class_enforces(cls: type) -> None:
    """Each law's gains have ranges; the default lies inside, and the class rejects a value
    just outside each finite end, naming that gain and stating its declared range (the
    range is the check: `check_ranges`). So a search space built from the ranges never
    proposes a value the laws refuse at a single gain's boundary."""
    fields = gain_fields(cls)
    assert fields, f"{cls.__name__} has no gains"
    default = cls()
    for f in fields:
        assert f.range != UNBOUNDED, f"{cls.__name__}.{f.name} declares no range"
        value = getattr(default, f.name)
        assert (value is None and f.optional) or f.range.contains(value), f.name
        for bad in _outside(f.range):
            with pytest.raises(InvalidParameter) as err:
                replace(default, **{f.name: bad})
            assert err.value.name == f.name, (f.name, bad, str(err.value))
            assert f.range.message() in str(err.value), (f.name, bad, str(err.value))


def test_no_numeric_field_of_a_law_is_left_without_a_range() -> None:
    """Every number a law's parameters hold is a gain (with its range), so none drops out of
    the records or of a search space because of how its type is written."""
    for cls in PARAMS:
        gains = set(gain_names(cls))
        for name in cls.field_names():
            value = getattr(cls(), name)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                assert name in gains, f"{cls.__name__}.{name} is a number but not a gain"


def test_each_law_record_is_its_gains() -> None:
    """The structured records the compiled laws read list exactly the declared gains."""
    assert LI_CAI_DTYPE.names == gain_names(LiCaiParams)
    assert YANG_YANG_DTYPE.names == gain_names(YangYangParams)
    assert VARIABLE_EXPONENT_DTYPE.names == gain_names(VariableExponentParams)
    assert COMPUTED_TORQUE_DTYPE.names == gain_names(ComputedTorqueParams)
    assert BOUKATTAYA_DTYPE.names == (*gain_names(BoukattayaParams), "dt")
    assert OBSERVER_DTYPE.names == gain_names(ObserverParams)
    per_joint = tuple(f.name for f in gain_fields(SlidingParams) if f.per_joint)
    assert FTSMC_DTYPE.names == (*per_joint, *gain_names(ObserverParams))
    assert gain_names(SlidingParams, optional=True) == ("high_degree_limit",)
