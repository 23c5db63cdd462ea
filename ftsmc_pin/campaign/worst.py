"""The worst runs of a campaign as scenario files, each with the command that replays it.

Each file is the scenario of one draw (the campaign's scenario with the drawn values written
in, its ``[campaign]`` table left out), headed by the ``ftsmc-pin run ... --set`` line that
replays the same run from the campaign's own scenario.
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..scenario.file import SCENARIO_DIR
from ..scenario.overrides import apply_overrides, format_toml_key, format_toml_value
from .runs import CampaignRecord
from .spec import Campaign, draw_assignments


def _is_table(value: Any) -> bool:
    return isinstance(value, Mapping)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, Mapping) for v in value)


def _dump_table(data: Mapping[str, Any], prefix: tuple[str, ...], lines: list[str]) -> None:
    for key, value in data.items():
        if not _is_table(value) and not _is_table_array(value):
            lines.append(f"{format_toml_key(key)} = {format_toml_value(value)}")
    for key, value in data.items():
        path = (*prefix, key)
        name = ".".join(format_toml_key(p) for p in path)
        if _is_table(value):
            lines.extend(["", f"[{name}]"])
            _dump_table(value, path, lines)
        elif _is_table_array(value):
            for item in value:
                lines.extend(["", f"[[{name}]]"])
                _dump_table(item, path, lines)


def dumps_toml(data: Mapping[str, Any]) -> str:
    """A raw scenario (nested dicts, lists, arrays of tables) as TOML text that reads back to
    equal data (``tomllib.loads(dumps_toml(d)) == d``)."""
    lines: list[str] = []
    _dump_table(data, (), lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def scenario_argument(campaign: Campaign) -> str:
    """How a command names the campaign's scenario: a shipped one by its name, another by its
    absolute path."""
    path = campaign.path
    if path is None:
        return campaign.name
    shipped = SCENARIO_DIR / path.name
    if shipped.is_file() and shipped.resolve() == path.resolve():
        return path.stem
    return str(path.resolve())


def replay_command(
    campaign: Campaign,
    values: Mapping[str, Any],
    controller: str,
    duration: float | None = None,
) -> str:
    """The ``ftsmc-pin run`` command (shell-quoted) that replays one run of a campaign."""
    words = ["ftsmc-pin", "run", scenario_argument(campaign)]
    for assignment in draw_assignments(values):
        words += ["--set", assignment]
    words += ["--controller", controller]
    if duration is not None:
        words += ["--duration", repr(float(duration))]
    return " ".join(shlex.quote(w) for w in words)


def _absolute_paths(data: dict, base: Path | None) -> dict:
    """``[system] source`` and ``package_dirs`` made absolute (the file is written elsewhere
    than the scenario it comes from)."""
    system = data.get("system")
    if base is None or not isinstance(system, dict):
        return data
    source = system.get("source")
    if isinstance(source, str):
        looks_like_path = "/" in source or source.startswith(".") or bool(Path(source).suffix)
        if looks_like_path and not Path(source).expanduser().is_absolute():
            system["source"] = str((base / source).resolve())
    dirs = system.get("package_dirs")
    if isinstance(dirs, list):
        system["package_dirs"] = [
            str((base / p).resolve()) if isinstance(p, str) and not Path(p).is_absolute() else p
            for p in dirs
        ]
    return data


def worst_scenario_text(
    campaign: Campaign,
    record: CampaignRecord,
    rank: int,
    duration: float | None = None,
) -> str:
    """The scenario file of one worst run: a header with why it is listed and its replay
    command, then the scenario of its draw."""
    data = apply_overrides(campaign.data, draw_assignments(record.values))
    if duration is not None:
        data["duration"] = float(duration)
    data["name"] = f"{campaign.name}-draw{record.index}"
    base = campaign.path.resolve().parent if campaign.path is not None else None
    data = _absolute_paths(data, base)
    if record.status != "completed":
        why = f"{record.status}: {record.message}"
    elif record.settled:
        why = f"settled at {record.settling_time_s:.6g} s"
    else:
        why = f"never settled (RMS error over t >= T/2: {record.rms_error_rad:.3g} rad)"
    header = [
        f"# Worst run #{rank} of campaign {campaign.name!r}: draw {record.index}, controller "
        f"{record.controller!r}, {why}.",
        "# Replay it from the campaign's scenario:",
        f"#   {replay_command(campaign, record.values, record.controller, duration)}",
        "# or run this file:",
        f"#   ftsmc-pin run <this file> --controller {shlex.quote(record.controller)}",
        "# Other relative paths (reference files) are read from this file's folder.",
        "",
    ]
    return "\n".join(header) + dumps_toml(data)


def worst_file_name(record: CampaignRecord) -> str:
    """``draw-000037-ftsmc.toml``."""
    return f"draw-{record.index:06d}-{record.controller}.toml"


def write_worst(
    campaign: Campaign,
    worst: Sequence[CampaignRecord],
    folder: Path,
    duration: float | None = None,
) -> list[tuple[Path, str]]:
    """Write one scenario file per worst run into ``folder``; returns (path, replay command)
    of each."""
    from ..outputs import atomic_write_text

    out = []
    for rank, record in enumerate(worst, start=1):
        path = atomic_write_text(
            folder / worst_file_name(record),
            worst_scenario_text(campaign, record, rank, duration),
        )
        out.append((path, replay_command(campaign, record.values, record.controller, duration)))
    return out
