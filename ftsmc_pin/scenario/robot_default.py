"""The default scenario of ``ftsmc-pin run --robot NAME``, scaled to the robot."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..outputs import sanitized
from .file import Scenario, parse_scenario


def robot_scenario(
    source: str,
    lock: list[str] | None = None,
    duration: float = 10.0,
    package_dirs: list[str] | None = None,
    torque_limit: str = "urdf",
    circle: float | None = None,
    circle_period: float = 4.0,
    repair_inertia: bool = False,
) -> Scenario:
    """The default tracking scenario for any fixed-base robot (``ftsmc-pin run --robot``),
    scaled to the robot by `ftsmc_pin.defaults.robot_defaults` (locked grippers and
    hands, payload, friction, ranges, amplitude, torque limits: every choice is explicit in the
    scenario and listed by ``Scenario.defaults.lines()``).

    ``package_dirs`` name folders holding the URDF's ``package://`` packages (default: the
    URDF's folder and its parents); ``torque_limit`` is "urdf" or "none"; ``repair_inertia``
    makes non-physical link inertias physical (``[system] repair_inertia``, ``load_robot``)
    instead of refusing the robot (`NonPhysicalInertia`). With
    ``circle`` = r [m], the reference is instead the end effector's circle of radius r in the
    world xy plane through its start position, one turn per ``circle_period`` [s], turned into
    joints by inverse kinematics (`TaskSpaceReference`, started
    from `ready_configuration`). Start 0.1 rad off the
    reference; the plant is integrated with automatic RK4 substeps. Controllers: the FTSMC
    with Example 2's gains (in acceleration units, so they carry over to any arm once
    multiplied by M0), sampled with ``discretization = "implicit"`` (backward Euler: no
    numerical chattering at 1 ms), and a computed-torque PD for reference.

    Raises:
        InfeasibleReference: the reference needs more than a joint's effort limit at rest, at
            the best home found (`ftsmc_pin.defaults.robot_defaults`).
        NonPhysicalInertia: a link inertia violates the triangle inequality (without
            ``repair_inertia``).
    """
    from ..defaults import ZERO_EFFORT, robot_defaults

    if torque_limit not in ("urdf", "none"):
        raise ScenarioError(f"torque_limit must be 'urdf' or 'none', got {torque_limit!r}")
    if not isinstance(repair_inertia, bool):
        raise ScenarioError(f"repair_inertia must be true or false, got {repair_inertia!r}")
    chosen = robot_defaults(
        source, lock=lock, package_dirs=package_dirs, torque_limit=torque_limit,
        repair_inertia=repair_inertia,
    )  # fmt: skip
    stem = (
        Path(str(source)).stem
        if str(source).endswith((".urdf", ".xml"))
        else Path(str(source)).name
    )
    stem = sanitized(stem)
    data: dict[str, Any] = {
        "name": f"{stem}_tracking",
        "description": f"FTSMC tracking on {chosen.robot}; "
        + "; ".join(line.strip() for line in chosen.lines()[1:]),
        "duration": duration,
        "dt": 1e-3,
        "substeps": "auto",
        "system": {
            "kind": "robot",
            "source": str(source),
            "lock": list(chosen.locked),
            **({"package_dirs": [str(p) for p in package_dirs]} if package_dirs else {}),
            **({"repair_inertia": True} if repair_inertia else {}),
            "perturbation": {
                "name": "robot defaults",
                "payload_mass": chosen.payload_mass,
                "payload_frame": chosen.payload_frame,
                "payload_offset": list(chosen.payload_offset),
                "viscous_friction": list(chosen.viscous),
                "coulomb_friction": list(chosen.coulomb),
                "coulomb_smoothing": chosen.coulomb_smoothing,
            },
        },
        "reference": {
            "type": "within_limits",
            "home": list(chosen.home),
            "lower": list(chosen.lower),
            "upper": list(chosen.upper),
            "amplitude": list(chosen.amplitude),
            "periods": [8.0, 3.0],
        },
        "disturbance": {"type": "zero"},
        "initial": {"offset": 0.1},
        # the implicit (backward-Euler) reaching law: no numerical chattering at 1 ms
        "controllers": [
            {"type": "ftsmc", "preset": "example2", "discretization": "implicit"},
            {"type": "computed_torque"},
        ],
        "simulation": (
            {"torque_limit": list(chosen.torque_limit)}
            if chosen.torque_limit is not None
            else {"torque_limit": "urdf"}
            if chosen.limit_note == ZERO_EFFORT  # build_system names the joints at 0 N·m
            else {}
        ),
    }
    if circle is not None:
        data["reference"] = {"type": "circle", "radius": circle, "period": circle_period}
        data["name"] = f"{stem}_circle"
        data["description"] = (
            f"FTSMC tracking of a {circle:g} m end-effector circle on {chosen.robot}; "
            + "; ".join(line.strip() for line in circle_lines(chosen.lines(), circle)[1:])
        )
    return replace(parse_scenario(data), defaults=chosen)


def circle_lines(lines: list[str], radius: float) -> list[str]:
    """The default scenario's lines (``defaults.lines()``) when ``--circle`` replaced its
    joint sinusoids: the reference line says so, the torque check says what it was made on."""
    out = []
    for line in lines:
        if line.strip().startswith("reference:"):
            indent = line[: len(line) - len(line.lstrip())]
            line = (
                f"{indent}reference: an end-effector circle of radius {radius:g} m in the world "
                "xy plane (--circle), through pink's inverse kinematics"
            )
        elif "the reference needs" in line:
            line += " (checked on the joint sinusoids the circle replaces)"
        out.append(line)
    return out
