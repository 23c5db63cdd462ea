"""A campaign: a scenario plus a ``[campaign]`` table of distributions, its checks, and its
draws.

Draw k of a campaign is a pure function of (seed, k): each variable draws its uniform numbers
from its own stream, ``SeedSequence(seed, spawn_key=(k, crc32(key)))``, so a draw does not
depend on the order of the runs, the number of workers, the executor, or on the other
variables of the table (adding one leaves the draws of the others unchanged).
"""

from __future__ import annotations

import hashlib
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FtsmcError, ScenarioError
from ..scenario.file import Scenario
from ..scenario.keys import TABLES
from ..scenario.overrides import (
    NAMED_ARRAYS,
    format_assignment,
    parse_overridden,
    read_scenario_data,
)
from ..validation import closest_keys_hint, unknown_keys_message
from .distributions import NAMES, Distribution, parse_distribution

#: The top-level table that holds a campaign's distributions.
CAMPAIGN_TABLE = "campaign"

#: Tables whose keys are fixed (the scenario key table, ftsmc_pin.scenario.keys).
_FIXED_TABLES = ("system", "initial", "simulation", "metrics")

#: Keys of [system] whose value is itself a table of keys a campaign may set.
_SUBTABLES = ("perturbation", "plant")


@dataclass(frozen=True)
class Campaign:
    """A scenario and the distributions of its campaign variables.

    Attributes:
        name: the scenario's name.
        path: the scenario file (None when built from data).
        data: the raw scenario (parsed TOML) without its ``[campaign]`` table.
        variables: one distribution per drawn key, in the table's order.
        digest: SHA-256 of the file's bytes (of the data's repr without a file): a resumed
            campaign checks it is still the same.
    """

    name: str
    path: Path | None
    data: Mapping[str, Any]
    variables: tuple[Distribution, ...]
    digest: str

    @property
    def keys(self) -> tuple[str, ...]:
        """The drawn keys, in order."""
        return tuple(v.key for v in self.variables)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """The (dotted key, distribution table) pairs of a ``[campaign]`` table, whether its keys
    are quoted (``"a.b" = {...}``) or bare (``a.b = {...}``, nested tables in TOML)."""
    out = []
    for key, value in table.items():
        full = f"{prefix}{key}"
        nested = (
            isinstance(value, Mapping)
            and value
            and not (set(value) & {*NAMES, "size"})
            and all(isinstance(v, Mapping) for v in value.values())
        )
        if nested:
            out.extend(_flatten(value, f"{full}."))
        else:
            out.append((full, value))
    return out


def _type_alternatives(type_text: str) -> list[str]:
    return [t.strip() for t in re.split(r",\s*|\s+or\s+", type_text) if t.strip()]


def _fits(alternative: str, value: Any) -> bool:
    """Whether a TOML value is of one alternative of a key's type (keys.py's words)."""

    def number(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    if alternative == "float":
        return number(value)
    if alternative == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if alternative == "boolean":
        return isinstance(value, bool)
    if alternative == "string":
        return isinstance(value, str)
    if alternative == "table":
        return isinstance(value, Mapping)
    if alternative == "list of float":
        return isinstance(value, list) and bool(value) and all(number(x) for x in value)
    if alternative == "list of string":
        return isinstance(value, list) and all(isinstance(x, str) for x in value)
    if alternative == "array of tables":
        return isinstance(value, list) and all(isinstance(x, Mapping) for x in value)
    if alternative.startswith('"'):
        return value == alternative.strip('"')
    return True  # a type this check does not know: the reader decides


def _check_type(dist: Distribution, type_text: str) -> None:
    """Refuse a distribution whose draws cannot be of the key's type."""
    alts = _type_alternatives(type_text)
    key = dist.key
    if dist.numeric:
        want = "list of float" if dist.size is not None else "float"
        if want not in alts:
            drawn = "a list of floats (one per joint)" if dist.size else "a float"
            hint = (
                "; give its per-joint bounds as lists, or size = N"
                if "list of float" in alts
                else "; use choice, list or integers for it"
                if "integer" in alts or "boolean" in alts or "string" in alts
                else ""
            )
            raise ScenarioError(
                f"[campaign] {key!r}: {dist.kind} draws {drawn} but {key} takes {type_text}{hint}"
            )
        return
    if dist.kind == "integers":
        if not {"integer", "float"} & set(alts):
            raise ScenarioError(
                f"[campaign] {key!r}: integers draws an integer but {key} takes {type_text}"
            )
        return
    for value in dist.candidates:
        if not any(_fits(a, value) for a in alts):
            raise ScenarioError(
                f"[campaign] {key!r}: {dist.kind} value {value!r} is not of the key's type "
                f"({type_text})"
            )


def _key_type(parts: Sequence[str], data: Mapping[str, Any]) -> str | None:
    """The type (keys.py's words) of a dotted key, or None where the table's keys depend on
    its ``type`` (controllers, reference, disturbance, a perturbation's fields); refuses a key
    the scenario does not have."""
    key = ".".join(parts)
    top = {k.name: k for k in TABLES["top level"]}
    head = parts[0]
    if head == CAMPAIGN_TABLE or head not in top:
        names = sorted(set(top) - {CAMPAIGN_TABLE})
        raise ScenarioError(f"[campaign] {key!r}: {unknown_keys_message('', [head], names)}")
    if top[head].type not in ("table", "array of tables"):
        if len(parts) > 1:
            raise ScenarioError(f"[campaign] {key!r}: {head} is a {top[head].type}, not a table")
        return top[head].type
    if len(parts) < 2:
        raise ScenarioError(f"[campaign] {key!r}: name a key of [{head}] (e.g. {head}.KEY)")
    if head in _FIXED_TABLES:
        table = {k.name: k for k in TABLES[head]}
        if parts[1] not in table:
            message = unknown_keys_message("", [parts[1]], sorted(table), where=f"[{head}]")
            raise ScenarioError(f"[campaign] {key!r}: {message}")
        if len(parts) == 2:
            return table[parts[1]].type
        if head == "system" and parts[1] == "perturbation":
            from ..robot import Perturbation

            known = {f.name for f in fields(Perturbation)}
            if parts[2] not in known:
                message = unknown_keys_message("perturbation", [parts[2]], sorted(known))
                raise ScenarioError(f"[campaign] {key!r}: {message}")
            return None
        if head == "system" and parts[1] in _SUBTABLES:
            return None
        raise ScenarioError(
            f"[campaign] {key!r}: [{head}] {parts[1]} is a {table[parts[1]].type}, not a table"
        )
    if head in NAMED_ARRAYS:
        entries = data.get(head, [])
        naming = NAMED_ARRAYS[head]
        names = [
            str(next((e[k] for k in naming if k in e), ""))
            for e in entries
            if isinstance(e, Mapping)
        ]
        if parts[1] not in names:
            raise ScenarioError(
                f"[campaign] {key!r}: the scenario has no {head} entry named {parts[1]!r}"
                f"{closest_keys_hint([parts[1]], names)}; its entries are: "
                f"{', '.join(names) or 'none'}"
            )
        if len(parts) < 3:
            raise ScenarioError(f"[campaign] {key!r}: name a key of that entry ({key}.KEY)")
    return None


def _base_value(data: Mapping[str, Any], parts: Sequence[str]) -> Any:
    """The scenario's own value at a path (None if it has none)."""
    node: Any = data
    for depth, part in enumerate(parts):
        if isinstance(node, list) and depth >= 1 and parts[depth - 1] in NAMED_ARRAYS:
            naming = NAMED_ARRAYS[parts[depth - 1]]
            node = next(
                (e for e in node if isinstance(e, Mapping)
                 and next((e[k] for k in naming if k in e), None) == part),
                None,
            )  # fmt: skip
        elif isinstance(node, Mapping):
            node = node.get(part)
        else:
            return None
        if node is None:
            return None
    return node


def campaign_from_data(
    data: Mapping[str, Any], path: Path | None = None, digest: str | None = None
) -> Campaign:
    """A campaign from a parsed scenario with a ``[campaign]`` table, its keys and
    distributions checked (not yet its draws: see
    `check_campaign`).

    Raises:
        ScenarioError: no ``[campaign]`` table, an unknown key, a distribution that does not
            match the key's type, NaN, lower > upper; one line naming the key.
    """
    table = data.get(CAMPAIGN_TABLE)
    where = f"{path.name}: " if path is not None else ""
    if not isinstance(table, Mapping) or not table:
        raise ScenarioError(
            f"{where}no [campaign] table: a campaign scenario maps scenario keys to "
            'distributions, e.g. [campaign] "system.perturbation.mass_scale" = '
            "{ uniform = [0.8, 1.2] }"
        )
    base = {k: v for k, v in data.items() if k != CAMPAIGN_TABLE}
    variables = []
    try:
        for key, value in _flatten(table):
            parts = tuple(p.strip() for p in key.split("."))
            if any(not p for p in parts):
                raise ScenarioError(f"[campaign] {key!r}: not a dotted key (an empty part)")
            key = ".".join(parts)
            dist = parse_distribution(key, value)
            type_text = _key_type(parts, base)
            if type_text is not None:
                _check_type(dist, type_text)
            else:
                own = _base_value(base, parts)
                if dist.numeric and isinstance(own, (str, bool, Mapping)):
                    raise ScenarioError(
                        f"[campaign] {key!r}: {dist.kind} draws numbers but the scenario's "
                        f"{key} is {own!r}"
                    )
            variables.append(dist)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}{exc}") from None
    name = path.stem if path is not None else str(base.get("name", "campaign"))
    name = str(base.get("name", name))
    if digest is None:
        digest = hashlib.sha256(repr(sorted(data.items(), key=str)).encode()).hexdigest()
    return Campaign(name=name, path=path, data=base, variables=tuple(variables), digest=digest)


def read_campaign(name_or_path: str | Path) -> Campaign:
    """Read a campaign scenario (a path or a shipped name); see
    `campaign_from_data`."""
    path, data = read_scenario_data(name_or_path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return campaign_from_data(data, path=path, digest=digest)


def _stream(seed: int, index: int, key: str) -> np.random.Generator:
    """The uniform stream of one variable of one draw."""
    ss = np.random.SeedSequence(entropy=seed, spawn_key=(index, zlib.crc32(key.encode())))
    return np.random.Generator(np.random.PCG64(ss))


def draw_values(campaign: Campaign, seed: int, index: int) -> dict[str, Any]:
    """The drawn value of every variable for draw ``index`` (a pure function of the campaign's
    distributions, ``seed`` and ``index``).

    Raises:
        ScenarioError: a seed or an index that is not an integer >= 0.
    """
    for what, value in (("seed", seed), ("draw index", index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ScenarioError(f"the campaign's {what} must be an integer >= 0, got {value!r}")
    out = {}
    for dist in campaign.variables:
        n = dist.uniforms
        u = _stream(int(seed), int(index), dist.key).random(n) if n else np.empty(0)
        out[dist.key] = dist.draw(u, int(index))
    return out


def draw_assignments(values: Mapping[str, Any]) -> list[str]:
    """The ``--set`` assignments of drawn values (each value reads back exactly)."""
    return [format_assignment(key, value) for key, value in values.items()]


def scenario_of_draw(
    campaign: Campaign, values: Mapping[str, Any], index: int, duration: float | None = None
) -> Scenario:
    """The validated scenario of one draw.

    Raises:
        ScenarioError: the draw makes the scenario invalid; the message names the draw, the
            key that makes it so (when one alone does) and its value.
    """
    assignments = draw_assignments(values)
    try:
        sc = parse_overridden(campaign.data, campaign.path, assignments, what=None)
        return sc if duration is None else sc.with_duration(duration)
    except FtsmcError as exc:
        raise draw_error(campaign, values, index, exc, duration) from None


def draw_error(
    campaign: Campaign,
    values: Mapping[str, Any],
    index: int,
    exc: BaseException,
    duration: float | None = None,
    controllers: Sequence[str] | None = None,
) -> ScenarioError:
    """The error of a bad draw: one line with the draw and the key that makes it bad (the
    first whose value alone breaks the scenario), or every drawn value if none alone does."""
    from ..scenario import prepare

    def refusal(assignments: list[str]) -> str | None:
        """The reader's message for these assignments alone (None: accepted)."""
        try:
            sc = parse_overridden(campaign.data, campaign.path, assignments, what=None)
            if duration is not None:
                sc = sc.with_duration(duration)
            prepare(sc, controllers=list(controllers) if controllers else None)
        except FtsmcError as err:
            return str(err).splitlines()[0] if str(err) else type(err).__name__
        return None

    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    for assignment in draw_assignments(values):
        alone = refusal([assignment])
        if alone is not None:
            return ScenarioError(
                f"[campaign] draw {index} sets {assignment}, which the scenario refuses: "
                f"{alone}; fix that key or narrow its distribution"
            )
    given = ", ".join(draw_assignments(values))
    return ScenarioError(f"[campaign] draw {index} ({given}) is refused: {message}")


def check_campaign(
    campaign: Campaign,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    duration: float | None = None,
):
    """Check a campaign before it runs: draw 0 is built through the validated reader (the
    scenario, the plant and the controllers), and so is each value of every choice and list
    on its own. Returns the prepared draw 0 (`Prepared`).

    Raises:
        ScenarioError: a key the reader refuses (one line naming it), or a bad draw 0.
    """
    from ..scenario import prepare

    names = list(controllers) if controllers else None
    for dist in campaign.variables:
        for value in dict.fromkeys(map(repr, dist.candidates)):
            candidate = dist.candidates[[repr(c) for c in dist.candidates].index(value)]
            assignment = format_assignment(dist.key, candidate)
            try:
                sc = parse_overridden(campaign.data, campaign.path, [assignment])
                prepare(sc if duration is None else sc.with_duration(duration), controllers=names)
            except FtsmcError as exc:
                message = str(exc).splitlines()[0]
                raise ScenarioError(
                    f"[campaign] {dist.key!r}: {dist.kind} value {candidate!r} is refused: "
                    f"{message}"
                ) from None
    values = draw_values(campaign, seed, 0)
    sc = scenario_of_draw(campaign, values, 0, duration)
    try:
        return prepare(sc, controllers=names)
    except FtsmcError as exc:
        raise draw_error(campaign, values, 0, exc, duration, names) from None
