"""The distributions of a campaign's variables, and their draws from uniform numbers.

Each distribution turns independent uniform numbers u in (0, 1) into one value, through its
inverse distribution function, so a draw depends only on the uniform stream it is given (see
`draw_values`) and never on NumPy's sampling
algorithms:

| TOML | value | draw |
|---|---|---|
| ``{ uniform = [lo, hi] }`` | float in [lo, hi] | lo + (hi − lo)·u |
| ``{ log_uniform = [lo, hi] }`` | float in [lo, hi], lo > 0 | lo·(hi/lo)^u |
| ``{ normal = { mean = m, std = s, min = a, max = b } }`` | float in [a, b] | m + s·Φ⁻¹(p) |
| ``{ integers = [lo, hi] }`` | integer in [lo, hi] (both included) | lo + ⌊u·(hi − lo + 1)⌋ |
| ``{ choice = [v0, v1, ...] }`` | one of the values, equally likely | v[⌊u·n⌋] |
| ``{ list = [v0, v1, ...] }`` | draw k takes v[k mod n] (no randomness) | |

A numeric bound, mean or standard deviation may be a list (one per joint): the draw is then a
list, each entry drawn independently; ``size = n`` draws n independent entries from scalar
parameters.

The truncated normal takes p = Φ(α) + u·(Φ(β) − Φ(α)) with α = (a − m)/s, β = (b − m)/s
(α = −∞, β = +∞ without min, max).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from ..errors import ScenarioError

#: Half of the spacing of NumPy's uniform doubles (multiples of 2**-53 in [0, 1)): added to
#: them, they lie in the open interval (0, 1), where Φ⁻¹ is finite.
_HALF_ULP = 2.0**-54

#: The distribution names a campaign table accepts.
NAMES = ("uniform", "log_uniform", "normal", "integers", "choice", "list")


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _params(key: str, what: str, value: Any) -> np.ndarray:
    """A numeric parameter (a number or a flat list of numbers), checked finite."""
    flat = value if isinstance(value, list) else [value]
    if not flat or not all(_number(x) for x in flat):
        raise ScenarioError(
            f"[campaign] {key!r}: {what} must be a number or a list of numbers (one per "
            f"joint), got {value!r}"
        )
    arr = np.asarray(flat, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"[campaign] {key!r}: {what} = {value!r} must be finite (no NaN, inf)")
    return arr


@dataclass(frozen=True)
class Distribution:
    """One variable of a campaign.

    Attributes:
        key: the scenario key it sets, by its dotted path.
        kind: one of `NAMES`.
        params: the numeric parameters as arrays (lo, hi; or mean, std, min, max), each of
            one entry or one per joint; empty for choice and list.
        values: the candidate values of choice and list (TOML values).
        size: entries of a per-joint draw; None for a scalar draw.
    """

    key: str
    kind: str
    params: tuple[np.ndarray, ...] = ()
    values: tuple[Any, ...] = ()
    size: int | None = None

    @property
    def numeric(self) -> bool:
        """Whether it draws floats (uniform, log-uniform, normal)."""
        return self.kind in ("uniform", "log_uniform", "normal")

    @property
    def candidates(self) -> tuple[Any, ...]:
        """The values a choice or list can take (empty for the others)."""
        return self.values

    @property
    def uniforms(self) -> int:
        """Uniform numbers one draw consumes."""
        if self.kind == "list":
            return 0
        return self.size if self.size is not None else 1

    def draw(self, u: np.ndarray, index: int) -> Any:
        """The value for the uniform numbers ``u`` (``uniforms`` of them, in [0, 1)) of draw
        ``index`` (used by ``list`` only); a float, an int, a list or a candidate value."""
        if self.kind == "list":
            return self.values[index % len(self.values)]
        u = np.asarray(u, dtype=float)
        if self.kind == "choice":
            return self.values[min(int(u[0] * len(self.values)), len(self.values) - 1)]
        if self.kind == "integers":
            lo, hi = int(self.params[0][0]), int(self.params[1][0])
            return lo + min(int(u[0] * (hi - lo + 1)), hi - lo)
        if self.kind == "uniform":
            lo, hi = self.params
            x = lo + (hi - lo) * u
        elif self.kind == "log_uniform":
            lo, hi = self.params
            x = np.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * u)
            x = np.clip(x, lo, hi)  # exp(log(hi)) may round past hi
        else:
            mean, std, lo, hi = self.params
            x = self._normal(u, mean, std, lo, hi)
        values = [float(v) for v in x]
        return values if self.size is not None else values[0]

    @staticmethod
    def _normal(u, mean, std, lo, hi) -> np.ndarray:
        """The inverse distribution function of the normal truncated to [lo, hi]."""
        u = u + _HALF_ULP  # (0, 1): Φ⁻¹ finite
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha = np.where(std > 0, (lo - mean) / np.where(std > 0, std, 1.0), -np.inf)
            beta = np.where(std > 0, (hi - mean) / np.where(std > 0, std, 1.0), np.inf)
        p_lo, p_hi = ndtr(alpha), ndtr(beta)
        x = mean + std * ndtri(p_lo + u * (p_hi - p_lo))
        return np.clip(np.where(std > 0, x, mean), lo, hi)

    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance of the draw, per entry (numeric and integer kinds), in closed
        form; the tests check the draws against them."""
        if self.kind == "uniform":
            lo, hi = self.params
            return (lo + hi) / 2, (hi - lo) ** 2 / 12
        if self.kind == "log_uniform":
            lo, hi = self.params
            r = np.log(hi) - np.log(lo)
            m = (hi - lo) / r
            return m, (hi**2 - lo**2) / (2 * r) - m**2
        if self.kind == "integers":
            lo, hi = float(self.params[0][0]), float(self.params[1][0])
            n = hi - lo + 1
            return np.array([(lo + hi) / 2]), np.array([(n * n - 1) / 12])
        if self.kind == "normal":
            mean, std, lo, hi = self.params
            a, b = (lo - mean) / std, (hi - mean) / std

            def pdf(z):
                return np.where(np.isfinite(z), np.exp(-0.5 * z**2), 0.0) / math.sqrt(2 * math.pi)

            za = np.where(np.isfinite(a), a, 0.0)
            zb = np.where(np.isfinite(b), b, 0.0)
            mass = ndtr(b) - ndtr(a)
            shift = (pdf(a) - pdf(b)) / mass
            spread = (za * pdf(a) - zb * pdf(b)) / mass
            return mean + std * shift, std**2 * (1 + spread - shift**2)
        raise ScenarioError(f"a {self.kind} distribution has no moments")


def _size(key: str, table: Mapping[str, Any], arrays: Sequence[np.ndarray]) -> int | None:
    """The entries of a draw: the common length of the list parameters, or ``size``."""
    lengths = {a.size for a in arrays if a.size > 1}
    size = table.get("size")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 1):
        raise ScenarioError(f"[campaign] {key!r}: size must be an integer >= 1, got {size!r}")
    if len(lengths) > 1:
        raise ScenarioError(
            f"[campaign] {key!r}: its per-joint parameters have different lengths "
            f"({', '.join(map(str, sorted(lengths)))}); give one entry per joint in each"
        )
    if lengths and size is not None and size not in lengths:
        raise ScenarioError(
            f"[campaign] {key!r}: size = {size} but its parameters have {lengths.pop()} entries"
        )
    listed = any(isinstance(v, list) for v in _flat_params(table))
    if lengths:
        return lengths.pop()
    if size is not None:
        return size
    return 1 if listed else None


def _flat_params(table: Mapping[str, Any]) -> list[Any]:
    out: list[Any] = []
    for name in ("uniform", "log_uniform"):
        if isinstance(table.get(name), list):
            out.extend(table[name])
    if isinstance(table.get("normal"), Mapping):
        out.extend(table["normal"].values())
    return out


def _bounds(key: str, kind: str, value: Any) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(
            f"[campaign] {key!r}: {kind} takes [lower, upper] (numbers, or lists with one "
            f"entry per joint), got {value!r}"
        )
    lo = _params(key, f"the lower bound of {kind}", value[0])
    hi = _params(key, f"the upper bound of {kind}", value[1])
    if lo.size != hi.size and 1 not in (lo.size, hi.size):
        raise ScenarioError(
            f"[campaign] {key!r}: {kind} bounds of {lo.size} and {hi.size} entries; give the "
            "same number of entries (one per joint)"
        )
    lo, hi = np.broadcast_arrays(lo, hi)
    if np.any(lo > hi):
        raise ScenarioError(
            f"[campaign] {key!r}: {kind} lower bound {value[0]!r} > upper bound {value[1]!r}"
        )
    return lo.copy(), hi.copy()


def parse_distribution(key: str, table: Any) -> Distribution:
    """The distribution of one ``[campaign]`` entry.

    Args:
        key: its dotted scenario key (for messages).
        table: its TOML value, e.g. ``{"uniform": [0.8, 1.2]}``.

    Raises:
        ScenarioError: not one known distribution, or bad parameters (NaN, lower > upper, a
            negative standard deviation, a log-uniform bound <= 0, an empty choice); one line
            naming the key.
    """
    if not isinstance(table, Mapping):
        raise ScenarioError(
            f"[campaign] {key!r} = {table!r}: give a distribution table, one of "
            + ", ".join(f"{{ {n} = ... }}" for n in NAMES)
        )
    kinds = [k for k in table if k in NAMES]
    extra = sorted(set(table) - set(NAMES) - {"size"})
    if len(kinds) != 1 or extra:
        got = ", ".join(map(repr, table)) or "nothing"
        raise ScenarioError(
            f"[campaign] {key!r}: a distribution is exactly one of {', '.join(NAMES)} (with an "
            f"optional size for the numeric ones), got {got}"
        )
    kind = kinds[0]
    value = table[kind]
    if kind in ("choice", "list"):
        if "size" in table:
            raise ScenarioError(f"[campaign] {key!r}: size does not apply to {kind}")
        if not isinstance(value, list) or not value:
            raise ScenarioError(
                f"[campaign] {key!r}: {kind} takes a non-empty list of values, got {value!r}"
            )
        for v in value:
            if isinstance(v, float) and math.isnan(v):
                raise ScenarioError(f"[campaign] {key!r}: {kind} holds NaN")
        return Distribution(key=key, kind=kind, values=tuple(value))
    if kind == "integers":
        if "size" in table:
            raise ScenarioError(f"[campaign] {key!r}: size does not apply to integers")
        if (
            not isinstance(value, list)
            or len(value) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        ):
            raise ScenarioError(
                f"[campaign] {key!r}: integers takes [lower, upper], two integers, got {value!r}"
            )
        if value[0] > value[1]:
            raise ScenarioError(
                f"[campaign] {key!r}: integers lower bound {value[0]} > upper bound {value[1]}"
            )
        lo, hi = (np.array([float(v)]) for v in value)
        return Distribution(key=key, kind=kind, params=(lo, hi))
    if kind in ("uniform", "log_uniform"):
        lo, hi = _bounds(key, kind, value)
        if kind == "log_uniform" and np.any(lo <= 0):
            raise ScenarioError(
                f"[campaign] {key!r}: log_uniform bounds must be > 0, got {value!r} (use "
                "uniform for a range that reaches 0)"
            )
        size = _size(key, table, (lo, hi))
        lo, hi = (np.broadcast_to(a, (size or 1,)).copy() for a in (lo, hi))
        return Distribution(key=key, kind=kind, params=(lo, hi), size=size)
    if not isinstance(value, Mapping):
        raise ScenarioError(
            f"[campaign] {key!r}: normal takes a table {{ mean = ..., std = ..., min = ..., "
            f"max = ... }} (min, max optional), got {value!r}"
        )
    unknown = sorted(set(value) - {"mean", "std", "min", "max"})
    if unknown or "mean" not in value or "std" not in value:
        raise ScenarioError(
            f"[campaign] {key!r}: normal takes mean, std and optionally min, max (a truncated "
            f"normal), got {', '.join(map(repr, value)) or 'nothing'}"
        )
    mean = _params(key, "mean", value["mean"])
    std = _params(key, "std", value["std"])
    lo = _params(key, "min", value["min"]) if "min" in value else np.array([-np.inf])
    hi = _params(key, "max", value["max"]) if "max" in value else np.array([np.inf])
    if np.any(std < 0):
        raise ScenarioError(f"[campaign] {key!r}: normal std = {value['std']!r} must be >= 0")
    size = _size(key, table, (mean, std, lo, hi))
    mean, std, lo, hi = (np.broadcast_to(a, (size or 1,)).copy() for a in (mean, std, lo, hi))
    if np.any(lo >= hi):
        raise ScenarioError(
            f"[campaign] {key!r}: normal min {value.get('min')!r} must be < max "
            f"{value.get('max')!r}"
        )
    mass = ndtr((hi - mean) / np.where(std > 0, std, 1.0)) - ndtr(
        (lo - mean) / np.where(std > 0, std, 1.0)
    )
    if np.any((std > 0) & (mass < 1e-12)) or np.any((std == 0) & ((mean < lo) | (mean > hi))):
        raise ScenarioError(
            f"[campaign] {key!r}: normal [min, max] = [{value.get('min')!r}, "
            f"{value.get('max')!r}] holds (almost) none of its mass: put the mean inside or "
            "widen the range"
        )
    return Distribution(key=key, kind=kind, params=(mean, std, lo, hi), size=size)
