"""Shared checks for the typed parameter dataclasses of the controllers and the pendulum.

One place for what every ``XParams.__post_init__`` and ``XParams.from_dict`` needs:

* `is_real`: whether a value is a real number (booleans and strings are not);
* `real`, `flag`, `gain`: turn a value into a finite float, a bool, or a gain
  (one number for every joint, or a tuple with one number per joint), raising
  `InvalidParameter` naming the field otherwise;
* `require`, `positive`: a constraint on a value (or on every entry of a gain),
  with a message that names the constraint and why it holds;
* `values`, `broadcast`: a gain's entries as a 1-D array, or as an array of
  shape (nv,);
* `ParamSet`: the mixin giving `ParamSet.from_dict`, which rejects unknown keys
  with `ScenarioError` listing the valid ones (unknown keys are a
  malformed scenario table; bad values are `InvalidParameter`).
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from dataclasses import fields
from typing import Any, ClassVar, TypeVar

import numpy as np

from .errors import InvalidParameter, ScenarioError
from .interfaces import FloatArray

#: A gain: one value for every joint, or one value per joint.
Gain = float | tuple[float, ...]

_P = TypeVar("_P", bound="ParamSet")


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (Python or NumPy), booleans excluded."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real(name: str, value: object) -> float:
    """``value`` as a finite float.

    Raises:
        InvalidParameter: ``value`` is not a real number (booleans and strings are not), or
            is not finite.
    """
    if not is_real(value):
        raise InvalidParameter(name, value, f"must be a real number, not {type(value).__name__}")
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number):
        raise InvalidParameter(name, value, "must be finite: give a finite real number")
    return number


def flag(name: str, value: object) -> bool:
    """``value`` unchanged if it is a bool (``1`` or ``"yes"`` are rejected, not converted)."""
    if not isinstance(value, bool):
        raise InvalidParameter(name, value, "must be true or false")
    return value


def gain(name: str, value: object) -> Gain:
    """``value`` (a number, or a flat list/tuple/array of numbers, one per joint) as a gain.

    A one-entry list becomes a plain float. Entries are not checked for sign: use
    `positive` or `require` with the constraint the gain must meet.

    Raises:
        InvalidParameter: not a number nor a non-empty flat list of numbers, or not finite.
    """
    if isinstance(value, np.ndarray):
        items: Iterable[object] = value.ravel().tolist()
    elif isinstance(value, (list, tuple)):
        items = value
    else:
        if is_real(value):
            return real(name, value)
        kind = "a boolean" if isinstance(value, (bool, np.bool_)) else type(value).__name__
        raise InvalidParameter(
            name,
            value,
            f"must be a number or a non-empty list of numbers (one per joint), not {kind}",
        )
    entries = tuple(items)
    if len(entries) == 0 or not all(is_real(v) for v in entries):
        raise InvalidParameter(
            name, value, "must be a number or a non-empty list of numbers (one per joint)"
        )
    floats = tuple(float(v) for v in entries)  # type: ignore[arg-type]
    if not all(math.isfinite(v) for v in floats):
        raise InvalidParameter(name, value, "every entry must be finite")
    return floats[0] if len(floats) == 1 else floats


def values(value: Gain) -> FloatArray:
    """The entries of a scalar or per-joint gain as a 1-D array."""
    return np.atleast_1d(np.asarray(value, dtype=float))


def require(name: str, value: object, ok: bool, reason: str) -> None:
    """Raise `InvalidParameter` ``invalid name = value: reason`` unless ``ok``.

    ``reason`` names the violated constraint and why the method needs it, e.g.
    ``"must be >= 1, or Eq. 44 is singular at zero error"``.
    """
    if not ok:
        raise InvalidParameter(name, value, reason)


def positive(name: str, value: Gain, reason: str = "must be > 0") -> None:
    """Require ``value > 0`` (every entry of a per-joint gain); ``reason`` says why."""
    require(name, value, bool(np.all(values(value) > 0.0)), reason)


def broadcast(name: str, value: Gain, nv: int) -> FloatArray:
    """Gain ``value`` of field ``name`` as a new array of shape (nv,).

    Raises:
        InvalidParameter: a per-joint gain does not have exactly ``nv`` entries.
    """
    entries = values(value)
    if entries.size not in (1, nv):
        raise InvalidParameter(
            name,
            value,
            f"give one number or exactly nv = {nv} entries, not {entries.size} "
            f"(the system has nv = {nv} joints)",
        )
    return np.broadcast_to(entries, (nv,)).copy()


def closest_keys_hint(unknown: Iterable[str], valid: Iterable[str]) -> str:
    """`` (did you mean 'duration'?)`` for the unknown keys that are close to a valid one
    (a typo), or ``""`` when none is.

    Args:
        unknown: the keys given that are not valid.
        valid: the accepted keys.
    """
    valid = [str(v) for v in valid]
    unknown = [str(k) for k in unknown]
    guesses = []
    for key in unknown:
        close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
        if close:
            guesses.append(f"{key!r} → {close[0]!r}" if len(unknown) > 1 else repr(close[0]))
    return f" (did you mean {', '.join(guesses)}?)" if guesses else ""


def unknown_keys_message(
    what: str, keys: Iterable[object], valid: Iterable[object], where: str = ""
) -> str | None:
    """The one form of the unknown-key message, or None when every key is valid.

    ``"unknown [what ]key(s) 'a', 'b'[ in where] (did you mean 'x'?); valid keys are: x, y"``:
    the unknown keys sorted and quoted, the closest valid key of each (a typo), and every
    valid key, in the order given (sorted when ``valid`` is a set).

    Args:
        what: what the keys configure, as a scenario file names it (``"li_cai"``,
            ``"perturbation"``), or ``""``.
        keys: the keys given.
        valid: the accepted keys.
        where: the table or file the keys are in (``"[simulation]"``, a model.toml path), or
            ``""``.

    Returns:
        The message, or None when no key is unknown.
    """
    accepted = sorted(map(str, valid)) if isinstance(valid, (set, frozenset)) else list(valid)
    accepted = [str(v) for v in accepted]
    unknown = sorted({str(k) for k in keys} - set(accepted))
    if not unknown:
        return None
    kind = f"{what} " if what else ""
    place = f" in {where}" if where else ""
    return (
        f"unknown {kind}key(s) {', '.join(map(repr, unknown))}{place}"
        f"{closest_keys_hint(unknown, accepted)}; valid keys are: {', '.join(accepted) or '(none)'}"
    )


def reject_unknown_keys(
    what: str,
    keys: Iterable[object],
    valid: Iterable[object],
    *,
    where: str = "",
    error: Callable[[str], Exception] = ScenarioError,
) -> None:
    """Raise ``error`` (a [`ScenarioError`][ftsmc_pin.errors.ScenarioError] by default) with
    [`unknown_keys_message`][ftsmc_pin.validation.unknown_keys_message] if some of ``keys``
    are not in ``valid``. Every reader of a table with fixed keys calls this one function.

    Args:
        what: what the keys configure, as a scenario file names it (e.g. ``"li_cai"``).
        keys: the keys given.
        valid: the accepted keys, listed in this order in the message.
        where: the table or file holding them, named after the keys (optional).
        error: the exception class to raise (e.g. ``ModelConfigError`` for a model.toml).
    """
    valid = valid if isinstance(valid, (set, frozenset)) else tuple(valid)
    message = unknown_keys_message(what, keys, valid, where)
    if message is not None:
        raise error(message)


# --------------------------------------------------------------------------------------------
# numbers read from files: a boolean or a string is never a number


def _kind(value: object) -> str:
    """How a message names the type of a value that is not a number."""
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    if isinstance(value, str):
        return f"a string ({value!r}; write the number without quotes)"
    return type(value).__name__


def _check_leaves(name: str, value: object, original: object) -> None:
    """Every leaf of a (nested) list is a real number, else InvalidParameter naming it."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise InvalidParameter(
                name, original, f"must hold numbers, not an array of {value.dtype}"
            )
        return
    if isinstance(value, (list, tuple)):
        for item in value:
            _check_leaves(name, item, original)
        return
    if not is_real(value):
        raise InvalidParameter(
            name, original, f"must be a number or a list of numbers, not {_kind(value)}"
        )


def real_array(
    name: str,
    value: object,
    *,
    ndim: int | None = 1,
    size: int | None = None,
    columns: int | None = None,
    finite: bool | None = True,
) -> FloatArray:
    """``value`` (a number, a list of numbers or a list of rows) as a new finite float array.

    The one reader of numbers given in a scenario, a model.toml or a constructor: a TOML
    boolean or a string is never a number (``np.array(True, dtype=float)`` would be 1.0, and
    ``"1.5"`` would be 1.5).

    Args:
        name: the key, for the message.
        value: the value given.
        ndim: 1 (a scalar becomes one entry), 2 (a table of rows), or None (any shape: the
            caller checks it).
        size: the number of entries (rows for ``ndim = 2``) required, or None.
        columns: with ``ndim = 2``, the number of columns required, or None.
        finite: True: refuse NaN and infinite entries; False: refuse NaN only (an infinite
            joint limit); None: check neither (the caller reports them, e.g. by row).

    Raises:
        InvalidParameter: a boolean, a string or another non-number anywhere in ``value``, a
            ragged or wrongly shaped list, or a non-finite entry.
    """
    _check_leaves(name, value, value)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(
            name, value, "must be a list of numbers (rows of one length)"
        ) from exc
    if ndim == 1 and arr.ndim == 0:
        arr = arr.reshape(1)
    if ndim is not None and arr.ndim != ndim:
        what = "a flat list of numbers" if ndim == 1 else "a list of rows of numbers"
        raise InvalidParameter(name, value, f"must be {what}, got shape {arr.shape}")
    if size is not None and (arr.ndim == 0 or arr.shape[0] != size):
        each = "one entry per joint" if ndim == 1 else "one row each"
        raise InvalidParameter(
            name, value, f"must have {size} entries ({each}), got {arr.shape[0]}"
        )
    if columns is not None and arr.shape[1] != columns:
        raise InvalidParameter(
            name, value, f"each row must have {columns} numbers, got {arr.shape[1]}"
        )
    if finite is None:
        return arr
    bad_entries = ~np.isfinite(arr) if finite else np.isnan(arr)
    if np.any(bad_entries):
        bad = int(np.flatnonzero(bad_entries.ravel())[0])
        raise InvalidParameter(
            name, value, f"must be finite (entry {bad} is {arr.ravel()[bad]}): give finite numbers"
        )
    return arr


def integer(name: str, value: object, minimum: int | None = None) -> int:
    """``value`` as an int (an integer number; a boolean, a string or 2.0 is not one).

    Raises:
        InvalidParameter: not an integer, or below ``minimum``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InvalidParameter(name, value, f"must be an integer, not {_kind(value)}")
    if minimum is not None and value < minimum:
        raise InvalidParameter(name, value, f"must be an integer >= {minimum}")
    return int(value)


def nonnegative(name: str, value: object, reason: str = "must be >= 0") -> float:
    """``value`` as a finite float >= 0 (`real`, then the sign); ``reason`` says why."""
    number = real(name, value)
    require(name, value, number >= 0.0, reason)
    return number


class ParamSet:
    """Mixin for a frozen parameter dataclass built from a scenario table.

    Subclasses set `_what` to the name scenario files use for them.
    """

    #: What the parameters configure, as scenario files name it (used in messages).
    _what: ClassVar[str] = "parameter"

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names accepted by `from_dict`, in declaration order."""
        return tuple(f.name for f in fields(cls))  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls: type[_P], data: Mapping[str, Any]) -> _P:
        """Build from a mapping (a scenario table); missing keys take the defaults.

        Raises:
            ScenarioError: a key is not a parameter name (the valid names are listed).
            InvalidParameter: a value violates a constraint.
        """
        reject_unknown_keys(cls._what, data.keys(), cls.field_names())
        return cls(**dict(data))

    def _store(self, name: str, value: object) -> None:
        """Replace field ``name`` of this frozen instance (for normalization in __post_init__)."""
        object.__setattr__(self, name, value)

    def _reals(self, *names: str) -> None:
        """Store each named field (every field if none is named) as a finite float."""
        for name in names or self.field_names():
            self._store(name, real(name, getattr(self, name)))

    def _gains(self, *names: str) -> None:
        """Store each named field (every field if none is named) as a `Gain`."""
        for name in names or self.field_names():
            self._store(name, gain(name, getattr(self, name)))

    def _check(self, name: str, ok: bool, reason: str) -> None:
        """`require` on field ``name``."""
        require(name, getattr(self, name), ok, reason)

    def _positive(self, names: Iterable[str], reason: str = "must be > 0") -> None:
        """`positive` on each named field."""
        for name in names:
            positive(name, getattr(self, name), reason)
