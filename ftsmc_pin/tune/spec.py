"""The ``[tune]`` table of a scenario: the specification, the objectives, the robustness.

```toml
[tune]
objectives = ["max_torque_nm", "chattering"]   # metric names, minimized (several: a front)
draws = 8            # runs of the [campaign] per trial (the same draws for every trial)
seed = 0             # seed of those draws
score = "worst"      # or a quantile in (0, 1], e.g. 0.9: how a trial's runs make one value
verify_draws = 16    # fresh draws the chosen gains are verified on (seed verify_seed)

[tune.constraints]   # the spec: metric <= bound on the score; no run may diverge
settling_time_s = 1.5
max_torque_nm = "limit"   # the scenario's or the URDF's torque limit, on the command

[tune.gains.ftsmc]   # the controller named ftsmc: narrow, freeze
"sliding.theta1" = [0.5, 5.0]
observer = "frozen"
```

Metric names are the scalar fields of `Metrics` that measure
a run (settling time, errors, torques, chattering ...), found from its type hints.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from ..errors import ScenarioError
from ..metrics import Metrics
from ..validation import closest_keys_hint, unknown_keys_message

#: The top-level table of a tuning scenario.
TUNE_TABLE = "tune"

#: Scalar fields of Metrics that describe the run's bookkeeping, not its performance.
BOOKKEEPING = ("band_rad", "wall_time_s", "simulated_time_s", "settling_inconclusive_s",
               "assumption1_first_time_s")  # fmt: skip

#: Metrics a run has only when the law or the scenario provides what they measure: the
#: capability each needs (probed on the scenario, ftsmc_pin.tune.evaluate.capabilities).
CAPABILITY = {
    "observer_convergence_time_s": "a disturbance observer",
    "ee_rms_error_mm": "a task-space reference",
    "ee_max_error_mm": "a task-space reference",
    "assumption1_violations": "[simulation] input_gain_floor (Assumption 1 monitored)",
}

#: The constraint bound that reads the torque limit of the scenario or the URDF.
LIMIT = "limit"

#: Metrics a ``"limit"`` bound applies to (the command's peak per joint against the limit).
LIMITED_METRICS = ("max_torque_nm",)

#: The score of a trial: the largest value over its runs.
WORST = "worst"

#: The samplers a table may name.
SAMPLERS = ("tpe", "nsga2")

#: Keys of [tune] (besides the sub-tables constraints and gains), with their defaults.
_DEFAULTS: dict[str, Any] = {
    "objectives": None,
    "draws": 8,
    "seed": 0,
    "score": WORST,
    "verify_draws": 16,
    "verify_seed": None,
    "sampler": "tpe",
    "sampler_seed": 0,
    "choose": "balanced",
}
_TABLES = ("constraints", "gains")


@functools.cache
def metric_names() -> tuple[str, ...]:
    """The metrics a [tune] table may name: the scalar fields of Metrics (numbers or None),
    without the bookkeeping ones (read once per process: every run of a trial reports them)."""
    hints = typing.get_type_hints(Metrics)
    out = []
    for f in fields(Metrics):
        args = set(typing.get_args(hints[f.name])) or {hints[f.name]}
        if args <= {float, int, type(None)} and f.name not in BOOKKEEPING:
            out.append(f.name)
    return tuple(out)


@dataclass(frozen=True)
class TuneSpec:
    """A parsed ``[tune]`` table.

    Attributes:
        objectives: metric names to minimize (score over the trial's runs).
        constraints: metric name -> bound (a number, or ``"limit"``): score ≤ bound.
        draws: campaign runs per trial (0 without a ``[campaign]``: the nominal run only).
        seed: seed of the trials' draws.
        score: ``"worst"`` or a quantile in (0, 1].
        verify_draws: fresh draws of the verification of the chosen gains.
        verify_seed: their seed (default ``seed + 1``).
        sampler: ``"tpe"`` or ``"nsga2"``.
        sampler_seed: the sampler's seed.
        choose: which feasible front point becomes best.toml: ``"balanced"`` (the closest to
            the ideal point, each objective scaled to its range over the front) or an
            objective's name (its minimum).
        gains: per controller name, its ``[tune.gains.NAME]`` table.
        table: the raw table (its digest identifies the study).
    """

    objectives: tuple[str, ...]
    constraints: Mapping[str, float | str]
    draws: int
    seed: int
    score: str | float
    verify_draws: int
    verify_seed: int
    sampler: str
    sampler_seed: int
    choose: str
    gains: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    table: Mapping[str, Any] = field(default_factory=dict)

    @property
    def metrics(self) -> tuple[str, ...]:
        """Every metric the study reads (objectives, then constrained ones)."""
        return tuple(dict.fromkeys([*self.objectives, *self.constraints]))

    def digest(self, *parts: str) -> str:
        """SHA-256 of the table and ``parts`` (the scenario, the controller)."""
        text = json.dumps(self.table, sort_keys=True, default=str) + "\n".join(parts)
        return hashlib.sha256(text.encode()).hexdigest()

    def score_of(self, values: Sequence[float]) -> float:
        """The score of a trial's values of one metric (infinite: not reached)."""
        import numpy as np

        x = np.asarray(values, dtype=float)
        if self.score == WORST:
            return float(np.max(x))
        return float(np.quantile(x, float(self.score), method="higher"))


def _int(table: Mapping[str, Any], key: str, low: int) -> int:
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ScenarioError(f"[tune] {key} = {value!r}: give an integer >= {low}")
    return value


def _metric(key: str, name: Any, valid: Sequence[str]) -> str:
    if not isinstance(name, str) or name not in valid:
        raise ScenarioError(
            f"[tune] {key}: {name!r} is not a metric{closest_keys_hint([str(name)], valid)}; the "
            f"metrics are: {', '.join(valid)}"
        )
    return name


def parse_tune(data: Mapping[str, Any], has_campaign: bool) -> TuneSpec:
    """The ``[tune]`` table of a raw scenario, checked.

    Args:
        data: the parsed TOML of the scenario.
        has_campaign: whether the scenario has a ``[campaign]`` table (draws need one).

    Raises:
        ScenarioError: no table, an unknown key or metric, a bad value; one line naming the
            key.
    """
    raw = data.get(TUNE_TABLE)
    if not isinstance(raw, Mapping) or not raw:
        raise ScenarioError(
            "no [tune] table: a tuning scenario names its objectives and its spec, e.g. "
            '[tune] objectives = ["max_torque_nm"] and [tune.constraints] settling_time_s = 1.5'
        )
    unknown = [k for k in raw if k not in _DEFAULTS and k not in _TABLES]
    if unknown:
        raise ScenarioError(unknown_keys_message("", unknown, [*_DEFAULTS, *_TABLES], "[tune]"))
    table = {**_DEFAULTS, **{k: v for k, v in raw.items() if k in _DEFAULTS}}
    valid = metric_names()
    objectives = table["objectives"]
    if isinstance(objectives, str):
        objectives = [objectives]
    if not isinstance(objectives, list) or not objectives:
        raise ScenarioError(
            '[tune] objectives: give one metric name or a list, e.g. ["max_torque_nm", '
            '"chattering"]'
        )
    objectives = [_metric("objectives", o, valid) for o in objectives]
    if len(set(objectives)) != len(objectives):
        raise ScenarioError(f"[tune] objectives: {objectives!r} names a metric twice")
    constraints_raw = raw.get("constraints", {})
    if not isinstance(constraints_raw, Mapping):
        raise ScenarioError("[tune] constraints must be a table: metric = bound")
    constraints: dict[str, float | str] = {}
    for name, bound in constraints_raw.items():
        _metric(f"constraints.{name}", name, valid)
        if bound == LIMIT:
            if name not in LIMITED_METRICS:
                raise ScenarioError(
                    f'[tune.constraints] {name} = "limit": only {", ".join(LIMITED_METRICS)} '
                    "takes the torque limit; give a number"
                )
            constraints[name] = LIMIT
            continue
        if isinstance(bound, bool) or not isinstance(bound, (int, float)) or math.isnan(bound):
            raise ScenarioError(
                f"[tune.constraints] {name} = {bound!r}: give the largest value allowed (a "
                'number) or "limit"'
            )
        constraints[name] = float(bound)
    draws = _int(table, "draws", 0)
    if draws and not has_campaign:
        if "draws" in raw:
            raise ScenarioError(
                f"[tune] draws = {draws}: the scenario has no [campaign] to draw from; add one "
                "or set draws = 0 (each trial is then the nominal run alone)"
            )
        draws = 0
    if has_campaign and draws == 0:
        raise ScenarioError("[tune] draws = 0 with a [campaign]: give the runs per trial (>= 1)")
    seed = _int(table, "seed", 0)
    verify_draws = _int(table, "verify_draws", 0) if has_campaign else 0
    verify_seed = seed + 1 if table["verify_seed"] is None else _int(table, "verify_seed", 0)
    if has_campaign and verify_draws and verify_seed == seed:
        raise ScenarioError(
            f"[tune] verify_seed = {verify_seed} is the trials' seed: the verification needs "
            "fresh draws; give another seed"
        )
    score = table["score"]
    if score != WORST:
        ok = isinstance(score, (int, float)) and not isinstance(score, bool) and 0 < score <= 1
        if not ok:
            raise ScenarioError(
                f'[tune] score = {score!r}: give "worst" or a quantile in (0, 1], e.g. 0.9'
            )
        score = float(score)
    sampler = table["sampler"]
    if sampler not in SAMPLERS:
        raise ScenarioError(f"[tune] sampler = {sampler!r}: give one of {', '.join(SAMPLERS)}")
    choose = table["choose"]
    if choose != "balanced" and choose not in objectives:
        raise ScenarioError(
            f'[tune] choose = {choose!r}: give "balanced" or one of the objectives '
            f"({', '.join(objectives)})"
        )
    gains = raw.get("gains", {})
    if not isinstance(gains, Mapping) or not all(isinstance(v, Mapping) for v in gains.values()):
        raise ScenarioError(
            "[tune] gains must hold one table per controller: [tune.gains.NAME] with "
            '"gain" = [low, high] or "frozen"'
        )
    return TuneSpec(
        objectives=tuple(objectives),
        constraints=constraints,
        draws=draws,
        seed=seed,
        score=score,
        verify_draws=verify_draws,
        verify_seed=verify_seed,
        sampler=sampler,
        sampler_seed=_int(table, "sampler_seed", 0),
        choose=choose,
        gains={k: dict(v) for k, v in gains.items()},
        table=dict(raw),
    )
