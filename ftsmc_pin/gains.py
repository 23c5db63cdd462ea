"""Which fields of a parameter dataclass are gains, and the values each gain may take.

A field is a gain when its declared type carries a [`GainRange`][ftsmc_pin.gains.GainRange]
through ``typing.Annotated``, e.g. ``l1: Annotated[Gain, GainRange.positive()] = 0.03``, or
is ``Gain`` itself (``beta: Gain = 1.0``: a gain of unbounded range, `UNBOUNDED`).
[`gain_fields`][ftsmc_pin.gains.gain_fields] finds them from the resolved type hints
(``typing.get_type_hints``, so ``from __future__ import annotations`` is handled), also inside
an ``Optional`` (``Annotated[float, ...] | None``: a gain that may be switched off). There is no
list of gain names anywhere else: each law's record of gains (the structured dtype its compiled
step reads) is built from these fields, and a new gain is one declared field.

Each [`GainField`][ftsmc_pin.gains.GainField] says:

* ``range``: the interval the paper (or the law's derivation) allows, open or closed at each
  end, and ``log``: whether the gain spans decades, so that a search samples it
  log-uniformly (over its positive part when 0 is allowed); with the range, why the law needs
  it (``why``, and the gain's symbol in the paper). A range states the constraint on the gain
  alone, and it is the only statement of it: every parameter class checks its gains with
  [`check_ranges`][ftsmc_pin.gains.check_ranges], whose message names the gain, the range and
  the reason (tests/test_gains.py checks every gain of every law). Constraints between gains
  (λ1 > p1·μ1, c1 < 1/c4, α' > β') are checked by the parameter class after the ranges and
  named in its messages;
* ``per_joint``: whether it may be given one value per joint (declared ``Gain``) or is one
  number for every joint (declared ``float``);
* ``optional``: whether ``None`` is allowed.

This is what a tuning search builds its space from: ``[(f.name, f.range) for f in
gain_fields(SlidingParams)]``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Collection
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np

from .errors import InvalidParameter
from .validation import Gain

__all__ = [
    "UNBOUNDED",
    "Annotated",
    "GainField",
    "GainRange",
    "check_ranges",
    "gain_fields",
    "gain_names",
]


@dataclass(frozen=True)
class GainRange:
    """The values a gain may take: an interval, whether it spans decades, and why.

    Attributes:
        low: lower end (``-inf``: none).
        high: upper end (``inf``: none).
        low_closed: whether ``low`` itself is allowed.
        high_closed: whether ``high`` itself is allowed.
        log: the gain spans decades (sample it log-uniformly, over its positive part).
        symbol: the gain's symbol in the paper (``"Υ"``); given, a message states the range
            as ``needs 0 < Υ < 1``, else as ``must lie in (0, 1)`` (`requirement`).
        why: why the law needs the range, appended to the message (a leading ``,``, ``:``
            or ``;`` joins it without a space).
    """

    low: float = -math.inf
    high: float = math.inf
    low_closed: bool = False
    high_closed: bool = False
    log: bool = False
    symbol: str = ""
    why: str = ""

    def __post_init__(self) -> None:
        if not self.low < self.high:
            raise ValueError(f"a gain range needs low < high, got [{self.low}, {self.high}]")
        if self.log and self.low < 0:
            raise ValueError("a log-scale gain range must not extend below 0")

    @classmethod
    def positive(cls, log: bool = True, *, symbol: str = "", why: str = "") -> GainRange:
        """(0, ∞), log scale by default."""
        return cls(0.0, math.inf, log=log, symbol=symbol, why=why)

    @classmethod
    def non_negative(cls, log: bool = True, *, symbol: str = "", why: str = "") -> GainRange:
        """[0, ∞) (0 switches the term off), log scale by default."""
        return cls(0.0, math.inf, low_closed=True, log=log, symbol=symbol, why=why)

    @classmethod
    def above(
        cls, low: float, closed: bool = False, log: bool = False, *, symbol: str = "",
        why: str = "",
    ) -> GainRange:  # fmt: skip
        """(low, ∞), or [low, ∞) if ``closed``: an exponent above 1, say."""
        return cls(low, math.inf, low_closed=closed, log=log, symbol=symbol, why=why)

    @classmethod
    def between(
        cls, low: float, high: float, low_closed: bool = False, high_closed: bool = False,
        log: bool = False, *, symbol: str = "", why: str = "",
    ) -> GainRange:  # fmt: skip
        """An interval with both ends finite: (0, 1) for an exponent of a finite-time term."""
        return cls(low, high, low_closed, high_closed, log, symbol, why)

    def contains(self, value: object) -> bool:
        """Whether ``value`` (a number, or every entry of a per-joint gain) lies in the range."""
        x = np.atleast_1d(np.asarray(value, dtype=float))
        above = x >= self.low if self.low_closed else x > self.low
        below = x <= self.high if self.high_closed else x < self.high
        return bool(np.all(above & below))

    def interval(self) -> str:
        """The interval alone: ``(0, 1)``, ``[1, ∞)``."""
        low = "−∞" if self.low == -math.inf else f"{self.low:g}"
        high = "∞" if self.high == math.inf else f"{self.high:g}"
        return f"{'[' if self.low_closed else '('}{low}, {high}{']' if self.high_closed else ')'}"

    def requirement(self) -> str:
        """The range as a requirement: ``needs 0 < Υ < 1``, ``needs η ≥ 0`` (with a symbol),
        else ``must be > 0``, ``must be >= 1``, ``must lie in [1, 2)`` ("" when unbounded)."""
        low, high = math.isfinite(self.low), math.isfinite(self.high)
        if self.symbol:
            above = f"{'≥' if self.low_closed else '>'} {self.low:g}"
            below = f"{'≤' if self.high_closed else '<'} {self.high:g}"
            if low and high:
                lower = f"{self.low:g} {'≤' if self.low_closed else '<'}"
                return f"needs {lower} {self.symbol} {below}"
            if low or high:
                return f"needs {self.symbol} {above if low else below}"
            return ""
        if low and high:
            return f"must lie in {self.interval()}"
        if low:
            return f"must be {'>=' if self.low_closed else '>'} {self.low:g}"
        if high:
            return f"must be {'<=' if self.high_closed else '<'} {self.high:g}"
        return ""

    def message(self) -> str:
        """What a value outside the range is told: `requirement`, then ``why``."""
        if not self.why:
            return self.requirement()
        return self.requirement() + ("" if self.why[0] in ",:;" else " ") + self.why

    def __str__(self) -> str:
        return self.interval() + (", log scale" if self.log else "")


#: The range of a gain declared ``Gain`` without one: any real number (a search space needs
#: a declared range; every gain of the library has one).
UNBOUNDED = GainRange()


@dataclass(frozen=True)
class GainField:
    """One gain of a parameter dataclass (see the module docstring).

    Attributes:
        name: the field's name.
        range: the values it may take.
        per_joint: it may be one value per joint (declared ``Gain``), else one number.
        optional: ``None`` is allowed (the term it sets is then off).
        default: the field's default value.
    """

    name: str
    range: GainRange
    per_joint: bool
    optional: bool
    default: Any


def _split(hint: Any) -> tuple[GainRange | None, Any, bool]:
    """(the range a type hint carries, its base type, whether it admits None); a bare
    ``Gain`` carries the unbounded range."""
    if hint == Gain:
        return UNBOUNDED, hint, False
    origin = typing.get_origin(hint)
    if origin is Annotated:
        base, *meta = typing.get_args(hint)
        found = [m for m in meta if isinstance(m, GainRange)]
        inner, inner_base, optional = _split(base)
        return (found[0] if found else inner), (base if found else inner_base), optional
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        rest = tuple(a for a in args if a is not type(None))
        if len(rest) > 1 and typing.Union[rest] == Gain:  # noqa: UP007
            return UNBOUNDED, Gain, type(None) in args  # Gain | None
        optional = type(None) in args
        ranges = [_split(a) for a in args if a is not type(None)]
        with_range = [(r, b) for r, b, _ in ranges if r is not None]
        if with_range:
            return with_range[0][0], with_range[0][1], optional
        return None, hint, optional
    return None, hint, False


def _admits_tuple(base: Any) -> bool:
    if typing.get_origin(base) is tuple or base is tuple:
        return True
    if typing.get_origin(base) in (typing.Union, types.UnionType):
        return any(_admits_tuple(a) for a in typing.get_args(base))
    return False


@functools.cache
def gain_fields(cls: type) -> tuple[GainField, ...]:
    """The gains of the parameter dataclass ``cls``, in declaration order: every field whose
    type carries a [`GainRange`][ftsmc_pin.gains.GainRange] (module docstring)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    out = []
    for f in dataclasses.fields(cls):
        rng, base, optional = _split(hints[f.name])
        if rng is not None:
            out.append(GainField(f.name, rng, _admits_tuple(base), optional, f.default))
    return tuple(out)


def gain_names(cls: type, *, optional: bool | None = None) -> tuple[str, ...]:
    """Names of the gains of ``cls`` (only those that may be None, or only the others, when
    ``optional`` is given)."""
    return tuple(f.name for f in gain_fields(cls) if optional is None or f.optional == optional)


def check_ranges(params: object, *, skip: Collection[str] = ()) -> None:
    """Check every gain of the parameter dataclass instance ``params`` against its declared
    range: the one check of a single gain's range, called by each parameter class once its
    fields are numbers. A gain that is None (optional, switched off) passes.

    Args:
        params: the parameters.
        skip: gains whose range an explicit option of ``params`` relaxes (the class checks
            those itself; e.g. Ω ≤ 1 with ``allow_omega_below_one``).

    Raises:
        InvalidParameter: the first gain outside its range, named with its value, the range
            and why the law needs it (`GainRange.message`).
    """
    for f in gain_fields(type(params)):
        value = getattr(params, f.name)
        if value is None or f.name in skip:
            continue
        if not f.range.contains(value):
            raise InvalidParameter(f.name, value, f.range.message())
