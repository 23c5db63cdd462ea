"""Overriding any key of a scenario by its dotted path: ``--set KEY=VALUE`` and campaign draws.

A path walks the scenario's tables: ``simulation.noise_q``, ``system.perturbation.mass_scale``,
``initial.q``. In an array of tables the next part picks one entry by its name:
``controllers.ftsmc.sliding.beta`` is ``sliding.beta`` of the controller named ``ftsmc`` (a
controller without ``name`` is named by its ``type``, as the scenario reader names it), and
``initial_conditions.IV1.q`` the case labelled ``IV1``. Missing tables on the way are created;
a path through a value that is not a table is refused.

``VALUE`` is a TOML value, parsed as the file's own values are: ``0.5``, ``[1, 2]``, ``true``,
``"implicit"`` (a string is quoted), ``{ uniform = [0, 1] }``. The overridden data then go
through the same validated reader (`parse_scenario`) as
a file, so a bad value gets the error a bad file gets, with the assignment that caused it.
`format_toml_value` writes a value back as
TOML text that reads back to the same value (floats to the last bit): a campaign writes each
draw as the ``--set`` assignments that replay it.
"""

from __future__ import annotations

import copy
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import FtsmcError, ScenarioError
from .file import Scenario, parse_scenario, read_scenario_data

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Arrays of tables whose entries a path part picks by name, and the keys naming an entry
#: (the first present wins), as the scenario reader names them.
NAMED_ARRAYS: dict[str, tuple[str, ...]] = {
    "controllers": ("name", "type"),
    "initial_conditions": ("label",),
}

#: A bare TOML key: what a path part may be without quotes when written back.
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def parse_assignment(text: str) -> tuple[tuple[str, ...], Any]:
    """``"dotted.key=VALUE"`` as (the path's parts, the value parsed as TOML).

    Raises:
        ScenarioError: no ``=``, an empty key or part, or a value that is not TOML.
    """
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError(
            f"--set {text!r}: an override is KEY=VALUE with a dotted key, e.g. "
            "simulation.noise_q=1e-4"
        )
    key, _, value_text = text.partition("=")
    key = key.strip()
    parts = tuple(p.strip() for p in key.split("."))
    if not key or any(not p for p in parts):
        raise ScenarioError(
            f"--set {text!r}: {key!r} is not a dotted key (parts separated by single dots, "
            "e.g. system.perturbation.mass_scale)"
        )
    try:
        value = tomllib.loads(f"value = {value_text.strip()}")["value"]
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(
            f"--set {text!r}: {value_text.strip()!r} is not a TOML value ({exc}); write numbers "
            'as 0.5, lists as [1, 2], booleans as true, strings in quotes as "implicit"'
        ) from None
    return parts, value


def _entry(array: list, parts: tuple[str, ...], depth: int, where: str) -> dict:
    """The entry of an array of tables named ``parts[depth]``."""
    keys = NAMED_ARRAYS.get(parts[depth - 1]) if depth >= 1 else None
    wanted = parts[depth]
    names = []
    for item in array:
        if not isinstance(item, dict):
            continue
        name = next((item[k] for k in keys or ("name",) if k in item), None)
        names.append(str(name))
        if name == wanted:
            return item
    path = ".".join(parts[:depth])
    raise ScenarioError(
        f"{where}: {path} has no entry named {wanted!r}; its entries are: "
        f"{', '.join(names) or 'none'}"
    )


def set_value(data: dict, parts: Sequence[str], value: Any, where: str) -> None:
    """Set ``value`` at the path ``parts`` of ``data`` in place (tables created on the way).

    Args:
        data: the raw scenario (the parsed TOML), modified in place.
        parts: the path's parts.
        value: the new value.
        where: how messages name the assignment (e.g. ``--set a.b=1``).

    Raises:
        ScenarioError: the path goes through a value that is not a table, or names an entry
            an array of tables does not have.
    """
    parts = tuple(parts)
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _entry(node, parts, depth, where)
            continue
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if isinstance(child, list) and parts[depth] in NAMED_ARRAYS:
            node = child
            continue
        if not isinstance(child, dict):
            path = ".".join(parts[: depth + 1])
            raise ScenarioError(
                f"{where}: {path} is {format_toml_value(child)}, not a table, so it has no key "
                f"{parts[depth + 1]!r}; write {path} as a table in the scenario (e.g. "
                f"[{path}] with its keys) to override one of them"
            )
        node = child
    if isinstance(node, list):
        raise ScenarioError(
            f"{where}: {'.'.join(parts)} names a whole entry of an array of tables; override "
            f"one of its keys ({'.'.join(parts)}.KEY=VALUE)"
        )
    node[parts[-1]] = value


def apply_overrides(data: Mapping[str, Any], assignments: Sequence[str]) -> dict:
    """A copy of the raw scenario ``data`` with each ``"dotted.key=VALUE"`` applied, in order.

    Args:
        data: the parsed TOML of a scenario (not modified).
        assignments: the overrides, each ``KEY=VALUE`` with ``VALUE`` a TOML value.

    Returns:
        The overridden raw scenario (a new dict); validate it with
        `parse_scenario`.

    Raises:
        ScenarioError: a malformed assignment, or a path through a value that is not a table;
            the message names the assignment.
    """
    out = copy.deepcopy(dict(data))
    for text in assignments:
        parts, value = parse_assignment(text)
        set_value(out, parts, value, f"--set {text}")
    return out


def parse_overridden(
    data: Mapping[str, Any],
    path: Path | None,
    assignments: Sequence[str],
    what: str | None = "--set",
) -> Scenario:
    """Validate the raw scenario ``data`` of the file ``path`` with ``assignments`` applied.

    A top-level ``[campaign]`` table (the distributions of a campaign) is left out: a single
    run does not draw.

    Args:
        data: the parsed TOML.
        path: the file it was read from (relative paths are read from its folder), or None.
        assignments: ``KEY=VALUE`` overrides.
        what: how messages name the overrides (``--set``, ``draw 7``); None: not at all.

    Raises:
        ScenarioError: the overridden scenario is invalid; the message names the file and
            the overrides.
    """
    merged = apply_overrides(data, assignments)
    merged.pop("campaign", None)
    name = path.stem if path is not None else "scenario"
    try:
        sc = parse_scenario(merged, default_name=name)
    except FtsmcError as exc:
        prefix = f"{path.name}: " if path is not None else ""
        given = f" (with {what} {', '.join(assignments)})" if assignments and what else ""
        raise ScenarioError(f"{prefix}{exc}{given}") from exc
    return replace(sc, path=path)


def load_scenario_with_overrides(name_or_path: str | Path, assignments: Sequence[str]) -> Scenario:
    """Read a scenario file as `load_scenario` does, with
    each ``"dotted.key=VALUE"`` of ``assignments`` applied before it is validated.

    Raises:
        ScenarioError: a malformed assignment, or the overridden scenario is invalid (the
            message names the assignments).
    """
    path, data = read_scenario_data(name_or_path)
    return parse_overridden(data, path, assignments)


def format_key(parts: Sequence[str]) -> str:
    """A path's parts as a dotted key (each part bare, as scenario names are)."""
    return ".".join(parts)


def format_toml_value(value: Any) -> str:
    """``value`` as TOML text that reads back to an equal value (a float to the last bit).

    Raises:
        ScenarioError: a value TOML cannot hold (None, a non-finite float is written as
            ``nan`` / ``inf`` and reads back as one).
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string (JSON's escapes are TOML's)
    if isinstance(value, Mapping):
        items = ", ".join(
            f"{format_toml_key(k)} = {format_toml_value(v)}" for k, v in value.items()
        )
        return "{ " + items + " }" if items else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_toml_value(v) for v in value) + "]"
    if hasattr(value, "item") and hasattr(value, "dtype"):  # a NumPy scalar
        return format_toml_value(value.item())
    raise ScenarioError(f"{value!r} ({type(value).__name__}) cannot be written as a TOML value")


def format_toml_key(key: str) -> str:
    """A table key as TOML writes it: bare when it can be, else quoted."""
    return key if _BARE_KEY.fullmatch(key) else json.dumps(key)


def format_assignment(key: str, value: Any) -> str:
    """The ``--set`` assignment ``key=VALUE`` that sets ``value`` (read back exactly)."""
    return f"{key}={format_toml_value(value)}"
