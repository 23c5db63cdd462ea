"""The generated parts of the documentation site, read from the code they document.

Each function returns Markdown. The MkDocs hook (``hooks.py`` beside this file) puts it where
a page writes ``<!-- generated: NAME -->``; the tests call the same functions and compare them
with what the code accepts, so the reference cannot drift from the validator.

* ``scenario_keys``: every key of a scenario file (`ftsmc_pin.scenario.keys`, the
  reference and disturbance types of `ftsmc_pin.reference.parse`, the controllers of
  `ftsmc_pin.scenario.build.CONTROLLERS` and their parameter dataclasses);
* ``cli``: the ``ftsmc-pin`` commands and options, from `ftsmc_pin.cli.build_parser`;
* ``errors``: the exception hierarchy of `ftsmc_pin.errors`;
* ``api``: a mkdocstrings directive for every name of ``ftsmc_pin.__all__``.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import re
from collections.abc import Callable, Iterator


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _attribute_docs(cls: type) -> dict[str, str]:
    """The ``Attributes:`` entries of a class docstring (Google style): name -> text."""
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" not in doc:
        return {}
    body = doc.split("Attributes:", 1)[1]
    out: dict[str, str] = {}
    names: list[str] = []
    for line in body.splitlines():
        if line and not line.startswith(" "):
            break  # the next section
        m = re.match(r"^    (\w+(?:, \w+)*)(?: \([^)]*\))?: ?(.*)$", line)
        if m:  # "name: text" or "c1, c2: text" (one text for several fields)
            names = m.group(1).split(", ")
            for name in names:
                out[name] = m.group(2).strip()
        elif names and line.strip():
            for name in names:
                out[name] += " " + line.strip()
    return out


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        return f"`{f.default!r}`"
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f"`{f.default_factory()!r}`"  # type: ignore[misc]
    return "required"


def _dataclass_rows(cls: type, skip: tuple[str, ...] = ()) -> Iterator[str]:
    docs = _attribute_docs(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        yield f"| `{f.name}` | {_default(f)} | {_cell(docs.get(f.name, ''))} |"


def _import(path: str) -> object:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


def scenario_tables() -> dict[str, set[str]]:
    """Table -> the keys this reference lists for it (what the tests compare)."""
    from ftsmc_pin.params import ObserverParams, SlidingParams
    from ftsmc_pin.reference.parse import REFERENCE_KEYS, SIGNAL_KEYS
    from ftsmc_pin.reference.sinusoids import Sinusoids
    from ftsmc_pin.robot.perturbation import Perturbation
    from ftsmc_pin.scenario.build import CONTROLLERS, FTSMC_KEYS
    from ftsmc_pin.scenario.keys import TABLES

    out = {name: {k.name for k in keys} for name, keys in TABLES.items()}
    out["system.perturbation"] = {f.name for f in dataclasses.fields(Perturbation)}
    for kind, keys in REFERENCE_KEYS.items():
        out[f"reference.{kind}"] = {"type", *keys}
    for kind, keys in SIGNAL_KEYS.items():
        out[f"disturbance.{kind}"] = {"type", *keys}
    out["sinusoids.terms"] = set(Sinusoids.TERM_KEYS)
    for ctype, builder in CONTROLLERS.items():
        if ctype == "ftsmc":
            out["controllers.ftsmc"] = {"type", "name", *FTSMC_KEYS}
        elif hasattr(builder, "params_class"):
            params = _import(builder.params_class)
            out[f"controllers.{ctype}"] = {"type", "name", *params.field_names()}
    out["controllers.ftsmc.observer"] = set(ObserverParams.field_names())
    out["controllers.ftsmc.sliding"] = set(SlidingParams.field_names())
    return out


def scenario_keys() -> str:
    """Markdown: every key of a scenario file, with type, unit, default and check."""
    from ftsmc_pin.params import ObserverParams, SlidingParams
    from ftsmc_pin.reference.parse import REFERENCE_KEYS, SIGNAL_KEYS
    from ftsmc_pin.reference.sinusoids import Sinusoids
    from ftsmc_pin.robot.perturbation import Perturbation
    from ftsmc_pin.scenario.build import CONTROLLERS, FTSMC_KEYS
    from ftsmc_pin.scenario.keys import TABLES

    lines: list[str] = []
    for table, keys in TABLES.items():
        title = {
            "top level": "Top level",
            "initial_conditions": "[[initial_conditions]]",
        }.get(table, f"[{table}]")
        lines += [
            f"### {title}",
            "",
            "| key | type | unit | default | check |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| `{k.name}` | {_cell(k.type)} | {_cell(k.unit)} | {_cell(k.default)} | "
            f"{_cell(k.check)} |"
            for k in keys
        ]
        lines.append("")
    lines += [
        "### [system] perturbation = { ... }",
        "",
        'The fields of `Perturbation` (a table instead of `"default"` or `"none"`):',
        "",
        "| key | default | meaning |",
        "|---|---|---|",
        *_dataclass_rows(Perturbation),
        "",
        "### [reference] and [disturbance]",
        "",
        "Each is keyed by `type`; a type accepts the keys below and no other.",
        "",
        "| table | type | keys besides `type` |",
        "|---|---|---|",
    ]
    for name, table in (("reference", REFERENCE_KEYS), ("disturbance", SIGNAL_KEYS)):
        for kind, keys in table.items():
            listed = ", ".join(f"`{k}`" for k in keys) or "none"
            lines.append(f"| `[{name}]` | `{kind}` | {listed} |")
    terms = ", ".join(f"`{k}`" for k in Sinusoids.TERM_KEYS)
    lines += [
        "",
        f"A `sinusoids` table's `terms` is an array of tables with the keys {terms} "
        "(see `Sinusoids.from_dict`).",
        "",
        "### [[controllers]]",
        "",
        "Every entry has `type` (one of "
        + ", ".join(f"`{c}`" for c in CONTROLLERS)
        + ") and an optional `name` (default: the type; unique within the file). The other "
        "keys depend on the type.",
        "",
        '#### type = "ftsmc"',
        "",
        "| key | takes |",
        "|---|---|",
        *[f"| `{k}` | {_cell(v)} |" for k, v in FTSMC_KEYS.items()],
        "",
        "`[controllers.observer]`, the FVECDO's gains (Eq. 8–10):",
        "",
        "| key | default (`example2`) | meaning |",
        "|---|---|---|",
        *_dataclass_rows(ObserverParams),
        "",
        "`[controllers.sliding]`, the sliding surface and reaching law (Eq. 16–22, 30); a gain "
        "may be a list with one value per joint:",
        "",
        "| key | default (`example2`) | meaning |",
        "|---|---|---|",
        *_dataclass_rows(SlidingParams),
        "",
    ]
    for ctype, builder in CONTROLLERS.items():
        if ctype == "ftsmc" or not hasattr(builder, "params_class"):
            continue
        params = _import(builder.params_class)
        lines += [
            f'#### type = "{ctype}"',
            "",
            f"The fields of `{params.__name__}`:",
            "",
            "| key | default | meaning |",
            "|---|---|---|",
            *_dataclass_rows(params),
            "",
        ]
    return "\n".join(lines)


def _usage(parser: argparse.ArgumentParser) -> str:
    return " ".join(parser.format_usage().split())


def _option_rows(parser: argparse.ArgumentParser) -> Iterator[str]:
    for action in parser._actions:  # noqa: SLF001 (argparse has no public list)
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            name = ", ".join(action.option_strings)
            if action.nargs != 0:
                name += f" {action.metavar or action.dest.upper()}"
        else:
            name = action.metavar or action.dest.upper()
        extra = []
        if action.choices:
            extra.append("one of " + ", ".join(f"`{c}`" for c in action.choices))
        if action.default not in (None, False, argparse.SUPPRESS) and action.nargs != 0:
            extra.append(f"default `{action.default}`")
        if action.nargs == "?" and not action.option_strings:
            extra.append("optional")
        text = (action.help or "") + (" (" + "; ".join(extra) + ")" if extra else "")
        yield f"| `{_cell(name)}` | {_cell(text)} |"


def cli() -> str:
    """Markdown: every ``ftsmc-pin`` command with its usage and options."""
    from ftsmc_pin.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    lines = []
    for name, command in sub.choices.items():
        lines += [
            f"### ftsmc-pin {name}",
            "",
            helps.get(name, "") or "",
            "",
            f"```\n{_usage(command)}\n```",
            "",
            "| argument | meaning |",
            "|---|---|",
            *_option_rows(command),
            "",
        ]
    return "\n".join(lines)


def cli_commands() -> dict[str, set[str]]:
    """Command -> its option strings and positional names (what the tests compare)."""
    from ftsmc_pin.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, command in sub.choices.items():
        names = set()
        for action in command._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            names |= set(action.option_strings) or {action.metavar or action.dest.upper()}
        out[name] = names
    return out


def errors() -> str:
    """Markdown: the exception hierarchy of ``ftsmc_pin.errors``, as a nested list."""
    from ftsmc_pin import errors as E

    classes = [
        c
        for _, c in inspect.getmembers(E, inspect.isclass)
        if c.__module__ == E.__name__ and issubclass(c, BaseException)
    ]
    lines: list[str] = []

    def first_line(c: type) -> str:
        return (inspect.getdoc(c) or "").split("\n\n")[0].replace("\n", " ")

    def walk(parent: type, depth: int) -> None:
        children = sorted((c for c in classes if parent in c.__bases__), key=lambda c: c.__name__)
        for c in children:
            builtins = [b.__name__ for b in c.__bases__ if b.__module__ == "builtins"]
            also = f" (derives from `{'`, `'.join(builtins)}` too)" if builtins else ""
            lines.append(f"{'    ' * depth}- **`{c.__name__}`**{also}: {first_line(c)}")
            walk(c, depth + 1)

    lines.append(f"- **`FtsmcError`**: {first_line(E.FtsmcError)}")
    walk(E.FtsmcError, 1)
    interrupts = [c for c in classes if not issubclass(c, E.FtsmcError)]
    lines += ["", "Interruptions (not errors: they derive from `KeyboardInterrupt`):", ""]
    lines += [f"- **`{c.__name__}`**: {first_line(c)}" for c in interrupts]
    return "\n".join(lines)


def api_names() -> dict[str, str]:
    """Public name -> the module that defines it (``ftsmc_pin._LOCATIONS``)."""
    import ftsmc_pin

    return {name: ftsmc_pin._LOCATIONS[name] for name in ftsmc_pin.__all__}


def _defining_module(name: str, module: str) -> str:
    """The module whose source holds ``name`` (a package re-exports its modules' names)."""
    obj = getattr(importlib.import_module(f"ftsmc_pin.{module}"), name)
    return getattr(obj, "__module__", f"ftsmc_pin.{module}") or f"ftsmc_pin.{module}"


#: Extension points documented beside ``__all__``: (section title, dotted paths).
EXTENSION_POINTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "Writing a compiled law",
        (
            "ftsmc_pin.controllers.base.io_inputs",
            "ftsmc_pin.controllers.base.io_outputs",
            "ftsmc_pin.controllers.base.float_dtype",
            "ftsmc_pin.controllers.base.record",
            "ftsmc_pin.controllers.base.StatelessLaw",
        ),
    ),
    (
        "Gains, their ranges and the settling times they prove",
        (
            "ftsmc_pin.gains.GainRange",
            "ftsmc_pin.gains.GainField",
            "ftsmc_pin.gains.gain_fields",
            "ftsmc_pin.gains.gain_names",
            "ftsmc_pin.settling.settling_time_report",
        ),
    ),
    (
        "Scenario files",
        (
            "ftsmc_pin.scenario.registry.build_controller",
            "ftsmc_pin.scenario.registry.ControllerSpec",
            "ftsmc_pin.scenario.keys.Key",
        ),
    ),
    (
        "Files written atomically",
        (
            "ftsmc_pin.outputs.atomic_write",
            "ftsmc_pin.outputs.atomic_write_text",
            "ftsmc_pin.outputs.make_output_dir",
            "ftsmc_pin.outputs.OutputLock",
            "ftsmc_pin.outputs.safe_name",
        ),
    ),
    (
        "The seams",
        (
            "ftsmc_pin.interfaces.ControlModel",
            "ftsmc_pin.interfaces.Plant",
            "ftsmc_pin.interfaces.Measurement",
            "ftsmc_pin.interfaces.ReferenceSample",
            "ftsmc_pin.interfaces.NominalTerms",
            "ftsmc_pin.interfaces.FastPath",
            "ftsmc_pin.interfaces.FastTerms",
            "ftsmc_pin.interfaces.PinocchioBody",
            "ftsmc_pin.interfaces.Friction",
        ),
    ),
)

#: Sections of the API page: title -> the ``_LOCATIONS`` comment that starts them.
_SECTION_OF: tuple[tuple[str, Callable[[str], bool]], ...] = (
    ("Robots", lambda m: m.startswith("robot")),
    ("Controllers and gains", lambda m: m.startswith(("controllers", "params", "observer"))),
    ("Trajectories", lambda m: m.startswith("reference")),
    ("Simulation, results, metrics", lambda m: m in ("simulate", "result", "metrics")),
    ("Scenarios and runs", lambda m: m in ("scenario", "runner")),
    ("Errors", lambda m: m == "errors"),
)


def api() -> str:
    """Markdown: one mkdocstrings directive per public name, then the extension points."""
    names = api_names()
    lines: list[str] = []
    done: set[str] = set()
    for title, belongs in _SECTION_OF:
        members = [n for n, m in names.items() if belongs(m)]
        if not members:
            continue
        lines += [f"## {title}", ""]
        for n in members:
            lines += [f"::: {_defining_module(n, names[n])}.{n}", ""]
            done.add(n)
    rest = [n for n in names if n not in done]
    if rest:
        lines += ["## Other", ""]
        lines += [f"::: {_defining_module(n, names[n])}.{n}\n" for n in rest]
    lines += ["## Extension points", ""]
    for title, paths in EXTENSION_POINTS:
        lines += [f"### {title}", ""]
        lines += [f"::: {p}\n" for p in paths]
    return "\n".join(lines)


def package_imports() -> dict[str, tuple[set[str], set[str]]]:
    """Module (``robot/models``) -> (package modules it imports at load, those it imports
    only inside functions), read from the ``import`` statements of its source."""
    import ast
    from pathlib import Path

    import ftsmc_pin

    root = Path(ftsmc_pin.__file__).parent
    modules = {
        "/".join(p.relative_to(root).with_suffix("").parts): p
        for p in root.rglob("*.py")
        if p.relative_to(root).parts[0] != "data"
    }

    def name_of(parts: list[str]) -> str | None:
        """The module a dotted path inside the package names (a package: its __init__)."""
        for k in range(len(parts), 0, -1):
            cand = "/".join(parts[:k])
            if cand in modules:
                return cand
            if cand + "/__init__" in modules:
                return cand
        return None

    out = {}
    for mod, path in sorted(modules.items()):
        if mod.endswith("__init__"):
            continue
        here = mod.split("/")[:-1]
        tree = ast.parse(path.read_text(encoding="utf-8"))
        at_load, deferred = set(), set()
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[: len(here) - node.level + 1]
                elif node.module and node.module.startswith("ftsmc_pin"):
                    base, node_module = [], node.module.split(".", 1)[1:]
                    targets = [base + (node_module[0].split(".") if node_module else [])]
                    base = None
                else:
                    continue
                if base is not None:
                    dotted = base + (node.module.split(".") if node.module else [])
                    targets = [dotted + [a.name] for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [
                    a.name.split(".")[1:] for a in node.names if a.name.startswith("ftsmc_pin.")
                ]
            for t in targets:
                name = name_of(t)
                if name is None or name == mod:
                    continue
                (at_load if id(node) in top or _in_type_checking(tree, node) else deferred).add(
                    name
                )
        out[mod] = (at_load, deferred - at_load)
    return out


def _in_type_checking(tree, node) -> bool:
    """Whether ``node`` is a top-level ``if TYPE_CHECKING:`` import (counted as at load)."""
    import ast

    for top in tree.body:
        if isinstance(top, ast.If) and "TYPE_CHECKING" in ast.unparse(top.test):
            if any(n is node for n in ast.walk(top)):
                return True
        if isinstance(top, ast.Try) and any(n is node for n in ast.walk(top)):
            return True
    return False


def imports() -> str:
    """Markdown: the package modules each module imports, at load and inside functions."""
    lines = ["| module | imports at load | imports inside functions |", "|---|---|---|"]
    for mod, (at_load, deferred) in package_imports().items():

        def names(ms: set[str]) -> str:
            return ", ".join(f"`{m}`" for m in sorted(ms)) or "—"

        lines.append(f"| `{mod}` | {names(at_load)} | {names(deferred)} |")
    return "\n".join(lines)


#: Generated blocks by the name a page writes in ``<!-- generated: NAME -->``.
GENERATORS: dict[str, Callable[[], str]] = {
    "scenario_keys": scenario_keys,
    "cli": cli,
    "errors": errors,
    "api": api,
    "imports": imports,
}
