"""The search space of a tuning study, read from the law's own gain records.

A controller's gains are the ``Gain`` fields of the parameter records it declares
(`Controller.gain_records`, read with `gain_fields`), each with the range the law allows and
whether it spans decades. The FTSMC has two records, the observer's (``observer.l1`` ...) and the
sliding variable's (``sliding.theta1`` ...); a baseline has one, whose gains are named bare
(``k``, ``xi``). A gain the scenario gives per joint is searched per joint (``sliding.theta1[1]``).

Each searched gain gets a finite interval inside its valid range, around the scenario's own
value unless the ``[tune]`` table narrows it: one decade either side on a log scale, and up to
ten times the distance from the range's finite end on a linear one (ten times max(|value|, 1)
either side of a gain with no bound at all). The study samples a point
of that box; the law's own validation (building the controller) decides whether the gains are
admissible. A point the law refuses (λ1 > p1·μ1, c1 < 1/c4, α' > β' ...) is mapped to the
admissible point furthest from the scenario's gains on the segment between the two (the
scenario's gains are admissible), found by bisection: a deterministic reparametrization, so
the objective stays a function of the sampled point and no simulation ever runs on gains the
law refuses.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..controllers.base import Controller
from ..errors import FtsmcError, ScenarioError
from ..gains import GainRange, gain_fields
from ..scenario import ControllerSpec, build_controller
from ..scenario.overrides import format_assignment
from ..validation import closest_keys_hint

#: Decades either side of the scenario's value that a log-scale gain is searched over when its
#: range has no finite end there and the ``[tune]`` table does not narrow it.
DEFAULT_DECADES = 1.0

#: Multiple of the distance from the range's finite lower end to the scenario's value that a
#: linear gain with no upper end is searched up to (Ω ∈ (1, ∞) at 1.2 gives (1, 3)).
DEFAULT_LINEAR_SPAN = 10.0

#: Bisection steps of the repair of a refused point (the admissible fraction of the segment
#: is found to 2⁻²⁰, about 1e-6).
REPAIR_STEPS = 20


@dataclass(frozen=True)
class Dimension:
    """One searched coordinate: a gain, or one joint's entry of a per-joint gain.

    Attributes:
        name: the study's parameter name (``sliding.theta1``, ``sliding.theta1[1]``, ``k``).
        gain: the gain's name in the controller entry (``sliding.theta1``).
        table: the sub-table of the controller entry (``sliding``; ``""`` for a baseline).
        field: the record's field (``theta1``).
        joint: the joint of a per-joint gain (None: one value for every joint).
        low: lower end of the search interval.
        high: upper end of the search interval.
        log: sampled on a log scale.
        base: the scenario's own value.
        valid: the range the law allows.
    """

    name: str
    gain: str
    table: str
    field: str
    joint: int | None
    low: float
    high: float
    log: bool
    base: float
    valid: GainRange

    def to_unit(self, value: float) -> float:
        """``value`` in the coordinate the repair interpolates in (log10 on a log scale)."""
        return math.log10(value) if self.log else value

    def from_unit(self, x: float) -> float:
        """The inverse of ``to_unit``, clipped to the search interval."""
        value = 10.0**x if self.log else x
        return min(max(value, self.low), self.high)


@dataclass(frozen=True)
class GainInfo:
    """One gain of a controller entry, as the law declares it.

    Attributes:
        gain: its name in the entry (``sliding.theta1``).
        table: the entry's sub-table (``""`` for a baseline).
        field: the record's field.
        valid: the values the law allows.
        base: the scenario's value (a float, a tuple per joint, or None when off).
    """

    gain: str
    table: str
    field: str
    valid: GainRange
    base: Any


def controller_gains(spec: ControllerSpec, controller: Controller) -> dict[str, GainInfo]:
    """Every gain of a built controller, by its name in the scenario entry, from the records
    the controller declares (`Controller.gain_records`: the ``Gain`` fields of each, with
    their ranges, `gain_fields`).

    Raises:
        ScenarioError: the controller declares no gains.
    """
    out: dict[str, GainInfo] = {}
    for table, record in controller.gain_records():
        for f in gain_fields(type(record)):
            name = f"{table}.{f.name}" if table else f.name
            out[name] = GainInfo(name, table, f.name, f.range, getattr(record, f.name))
    if not out:
        raise ScenarioError(
            f"controller {spec.name!r} ({spec.type}) declares no gains to tune: its gain "
            "records (Controller.gain_records) hold no Gain fields"
        )
    return out


def _open_low(r: GainRange, low: float) -> float:
    return math.nextafter(low, math.inf) if (low == r.low and not r.low_closed) else low


def _open_high(r: GainRange, high: float) -> float:
    return math.nextafter(high, -math.inf) if (high == r.high and not r.high_closed) else high


def default_interval(info: GainInfo, base: float) -> tuple[float, float]:
    """The search interval of a gain the table does not narrow (module docstring)."""
    r = info.valid
    if r.log:
        low = max(base / 10**DEFAULT_DECADES, r.low)
        high = min(base * 10**DEFAULT_DECADES, r.high)
    else:
        scale = max(abs(base), 1.0)
        low = r.low if math.isfinite(r.low) else base - DEFAULT_LINEAR_SPAN * scale
        if math.isfinite(r.high):
            high = r.high
        elif math.isfinite(r.low):
            high = r.low + DEFAULT_LINEAR_SPAN * (base - r.low if base > r.low else scale)
        else:
            high = base + DEFAULT_LINEAR_SPAN * scale
    return _open_low(r, low), _open_high(r, high)


@dataclass(frozen=True)
class SearchSpace:
    """The searched gains of one controller, the frozen ones, and the law's validation.

    Attributes:
        controller: the controller's name in the scenario.
        spec: its scenario entry (type and options, the scenario's own gains).
        nv: number of joints.
        dt: control period [s].
        dimensions: the searched coordinates, in the records' order.
        frozen: the gains kept at the scenario's value.
    """

    controller: str
    spec: ControllerSpec
    nv: int
    dt: float
    dimensions: tuple[Dimension, ...]
    frozen: tuple[str, ...]

    def distributions(self) -> dict[str, Any]:
        """The study's distributions (Optuna ``FloatDistribution``), by parameter name."""
        from optuna.distributions import FloatDistribution

        return {d.name: FloatDistribution(d.low, d.high, log=d.log) for d in self.dimensions}

    def base_point(self) -> dict[str, float]:
        """The scenario's own gains as a point of the space (the study's trial 0)."""
        return {d.name: d.base for d in self.dimensions}

    def gains(self, point: Mapping[str, float]) -> dict[str, Any]:
        """The gain values of a point: ``{"sliding.theta1": 1.5, "sliding.nu1": [..]}``."""
        out: dict[str, Any] = {}
        for d in self.dimensions:
            value = float(point[d.name])
            if d.joint is None:
                out[d.gain] = value
            else:
                out.setdefault(d.gain, [None] * self.nv)[d.joint] = value
        return out

    def assignments(self, gains: Mapping[str, Any]) -> list[str]:
        """The scenario overrides (``controllers.NAME.sliding.theta1=1.5``) that set ``gains``."""
        return [
            format_assignment(f"controllers.{self.controller}.{g}", v) for g, v in gains.items()
        ]

    def options(self, gains: Mapping[str, Any]) -> dict[str, Any]:
        """The controller entry's options with ``gains`` written in."""
        return self.entry(self.spec.options, gains)

    def entry(self, options: Mapping[str, Any], gains: Mapping[str, Any]) -> dict[str, Any]:
        """A copy of the entry's ``options`` with ``gains`` written in (each in its record's
        sub-table)."""
        opts = copy.deepcopy(dict(options))
        for d in self.dimensions:
            if d.gain not in gains:
                continue
            node = opts.setdefault(d.table, {}) if d.table else opts
            node[d.field] = gains[d.gain]
        return opts

    def refusal(self, gains: Mapping[str, Any]) -> str | None:
        """Why the law refuses ``gains`` (its own validation: the controller is built), or
        None when it accepts them."""
        try:
            build_controller(
                ControllerSpec(self.spec.type, self.spec.name, self.options(gains)),
                self.nv,
                self.dt,
            )
        except FtsmcError as exc:
            return str(exc).splitlines()[0]
        return None

    def admissible(self, point: Mapping[str, float]) -> tuple[dict[str, float], float, str | None]:
        """The admissible point of the law that a sampled point stands for (module docstring).

        Returns:
            (the point, the fraction of the segment from the scenario's gains kept: 1.0 when
            the law accepts the point as sampled, why the law refused it (None if it did not)).
        """
        why = self.refusal(self.gains(point))
        if why is None:
            return dict(point), 1.0, None
        base = self.base_point()
        a = {d.name: d.to_unit(base[d.name]) for d in self.dimensions}
        b = {d.name: d.to_unit(float(point[d.name])) for d in self.dimensions}

        def at(t: float) -> dict[str, float]:
            return {d.name: d.from_unit(a[d.name] + t * (b[d.name] - a[d.name]))
                    for d in self.dimensions}  # fmt: skip

        good, bad = 0.0, 1.0
        for _ in range(REPAIR_STEPS):
            mid = 0.5 * (good + bad)
            if self.refusal(self.gains(at(mid))) is None:
                good = mid
            else:
                bad = mid
        return (base if good == 0.0 else at(good)), good, why


def _interval(key: str, value: Any, info: GainInfo, base: float) -> tuple[float, float]:
    """A narrowed range ``[low, high]`` of the ``[tune]`` table, checked."""
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    )
    if not ok:
        raise ScenarioError(
            f'[tune.gains] {key!r} = {value!r}: give a range [low, high] or "frozen"'
        )
    low, high = float(value[0]), float(value[1])
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise ScenarioError(
            f"[tune.gains] {key!r} = {value!r} is an empty range: it needs finite low < high"
        )
    if not (info.valid.contains(low) and info.valid.contains(high)):
        raise ScenarioError(
            f"[tune.gains] {key!r} = {value!r} leaves the gain's valid range {info.valid}"
        )
    if not low <= base <= high:
        raise ScenarioError(
            f"[tune.gains] {key!r} = {value!r} excludes the scenario's own value {base!r} "
            "(trial 0 of the study); widen the range or change the scenario's gain"
        )
    return low, high


#: The values of a ``[tune.gains.NAME]`` key that keep a gain (or a whole record) as it is.
FROZEN = "frozen"

#: The key of ``[tune.gains.NAME]`` that says what the gains it does not name do.
OTHERS_KEY = "others"


def build_space(
    spec: ControllerSpec,
    controller: Controller,
    nv: int,
    dt: float,
    table: Mapping[str, Any] | None,
    drawn: Sequence[str] = (),
) -> SearchSpace:
    """The search space of one controller of a scenario.

    Args:
        spec: the controller's scenario entry.
        controller: the controller built from it (its records hold the scenario's gains).
        nv: number of joints.
        dt: control period [s].
        table: the ``[tune.gains.NAME]`` table: ``"gain" = [low, high]`` narrows a range,
            ``"gain" = "frozen"`` (or a record's name, ``"observer" = "frozen"``) keeps the
            scenario's value, ``others = "frozen"`` keeps every gain not named (default
            ``"search"``).
        drawn: the scenario keys the campaign draws (a searched gain may not be one of them).

    Raises:
        ScenarioError: an unknown gain or value, an empty or invalid range, a range that
            excludes the scenario's value, a gain the campaign draws; one line naming the key.
    """
    gains = controller_gains(spec, controller)
    table = dict(table or {})
    others = table.pop(OTHERS_KEY, "search")
    if others not in ("search", FROZEN):
        raise ScenarioError(f'[tune.gains] {OTHERS_KEY} = {others!r}: give "search" or "frozen"')
    records = {g.table for g in gains.values() if g.table}
    for key in table:
        if key not in gains and key not in records:
            raise ScenarioError(
                f"[tune.gains] {key!r} is not a gain of controller {spec.name!r} ({spec.type})"
                f"{closest_keys_hint([key], [*gains, *records])}; its gains are: "
                + ", ".join(gains)
            )
        if key in records and table[key] != FROZEN:
            raise ScenarioError(f'[tune.gains] {key!r} names a record: only "frozen" applies')
    dims: list[Dimension] = []
    frozen: list[str] = []
    for name, info in gains.items():
        setting = table.get(name, table.get(info.table, None))
        if setting == FROZEN or (setting is None and others == FROZEN):
            frozen.append(name)
            continue
        if info.base is None:
            if setting is not None:
                raise ScenarioError(
                    f"[tune.gains] {name!r}: the scenario switches this gain off (None); set a "
                    "value in the scenario's controller entry to tune it"
                )
            frozen.append(name)
            continue
        key = f"controllers.{spec.name}.{name}"
        if any(d == key or d.startswith(key + ".") for d in drawn):
            if setting is not None:
                raise ScenarioError(
                    f"[tune.gains] {name!r} is drawn by the [campaign] ({key}); freeze it here or "
                    "remove it from the campaign"
                )
            frozen.append(name)
            continue
        values = list(info.base) if isinstance(info.base, tuple) else [info.base]
        per_joint = isinstance(info.base, tuple)
        if info.valid.log and any(v <= 0 for v in values):
            if setting is not None:
                raise ScenarioError(
                    f"[tune.gains] {name!r}: the scenario's value {info.base!r} switches its term "
                    "off and lies outside a log-scale search; set a value > 0 in the scenario"
                )
            frozen.append(name)
            continue
        for j, base in enumerate(values):
            if setting is None:
                low, high = default_interval(info, float(base))
            else:
                low, high = _interval(name, setting, info, float(base))
            dims.append(
                Dimension(
                    name=f"{name}[{j}]" if per_joint else name,
                    gain=name,
                    table=info.table,
                    field=info.field,
                    joint=j if per_joint else None,
                    low=low,
                    high=high,
                    log=info.valid.log,
                    base=float(base),
                    valid=info.valid,
                )
            )
    if not dims:
        raise ScenarioError(
            f"[tune.gains] every gain of controller {spec.name!r} is frozen: nothing to tune"
        )
    return SearchSpace(spec.name, spec, nv, dt, tuple(dims), tuple(frozen))
