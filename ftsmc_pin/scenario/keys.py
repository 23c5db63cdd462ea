"""The keys of a scenario file's fixed tables: one data table that the reader checks against
and the documentation's key reference is generated from, so that the two cannot drift.

Each `Key` states the TOML type, the unit, the default and the check the reader
(`ftsmc_pin.scenario.file.parse_scenario`) applies. The tables whose keys depend on a
``type`` (``[reference]``, ``[disturbance]``, ``[[controllers]]``) keep their keys beside the
code that builds them: `ftsmc_pin.reference.parse.REFERENCE_KEYS`,
`SIGNAL_KEYS`, `ftsmc_pin.scenario.registry.FTSMC_KEYS` and
each controller's parameter dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Key:
    """One key of a scenario table.

    Attributes:
        name: the key as written in the file.
        type: its TOML type (e.g. ``float``, ``list of float``, ``table``).
        unit: its unit, ``-`` for none.
        default: the value when the key is absent (``required`` if it must be given).
        check: what the reader checks, in words.
    """

    name: str
    type: str
    unit: str
    default: str
    check: str


#: Table name as messages write it -> its keys, in the order the reference lists them.
TABLES: dict[str, tuple[Key, ...]] = {
    "top level": (
        Key("name", "string", "-", "the file's stem", "1–100 letters, digits, _ . + -"),
        Key("description", "string", "-", '""', "any text"),
        Key("duration", "float", "s", "required", "> 0, a whole number of periods dt"),
        Key("dt", "float", "s", "0.001", "0 < dt ≤ duration"),
        Key("substeps", 'integer or "auto"', "-", '"auto"', 'an integer ≥ 1 or "auto"'),
        Key("system", "table", "-", "required", "see [system]"),
        Key("disturbance", "table", "-", 'type = "zero"', "see [disturbance]"),
        Key("reference", "table", "-", "required", "see [reference]"),
        Key("initial", "table", "-", "y_des(0), at rest", "see [initial]"),
        Key("controllers", "array of tables", "-", "required", "non-empty, unique names"),
        Key("simulation", "table", "-", "{}", "see [simulation]"),
        Key("metrics", "table", "-", "{}", "see [metrics]"),
        Key("initial_conditions", "array of tables", "-", "[]", "see [[initial_conditions]]"),
        Key(
            "campaign",
            "table",
            "-",
            "none",
            "read by `ftsmc-pin campaign` (dotted key -> distribution); `run` ignores it",
        ),
        Key(
            "tune",
            "table",
            "-",
            "none",
            "read by `ftsmc-pin tune` (the gains to tune and the spec); `run` ignores it",
        ),
    ),
    "system": (
        Key("kind", "string", "-", '"robot"', '"robot" or "pendulum"'),
        Key(
            "source",
            "string",
            "-",
            "required for a robot",
            "a robots/ folder, a .urdf path (relative to the scenario) or an "
            "example-robot-data name",
        ),
        Key("joints", "list of string", "-", "every joint", "joint names of the model"),
        Key("lock", "list of string", "-", "[]", "joint names of the model"),
        Key(
            "locked_configuration",
            "table: joint name = float",
            "rad or m",
            "neutral",
            "locked joints only, e.g. { joint2 = 0.4 }",
        ),
        Key("package_dirs", "list of string", "-", "[]", "folders holding ROS packages"),
        Key(
            "perturbation",
            "string or table",
            "-",
            '"default"',
            '"default", "none" or a table of Perturbation fields',
        ),
        Key(
            "repair_inertia",
            "boolean",
            "-",
            "false",
            "true: make non-physical link inertias physical (printed) instead of refusing",
        ),
        Key(
            "plant",
            "string or table",
            "-",
            '"pinocchio"',
            '"pinocchio", "mujoco", or a table: engine, integrator, timestep, coulomb, mjcf '
            "(see [MuJoCo plant](mujoco.md))",
        ),
    ),
    "initial": (
        Key(
            "q", "list of float", "rad or m", "y_des(0) + offset", "one per joint; not with offset"
        ),
        Key("v", "list of float", "rad/s or m/s", "zeros", "one per joint"),
        Key("offset", "float or list of float", "rad or m", "0", "1 or nv entries; not with q"),
    ),
    "simulation": (
        Key(
            "torque_limit",
            'float, list of float or "urdf"',
            "N·m (N)",
            "none",
            'each > 0, 1 or nv entries; "urdf" needs effort limits > 0',
        ),
        Key("noise_q", "float", "rad", "0", "≥ 0 (standard deviation)"),
        Key("noise_v", "float", "rad/s", "0", "≥ 0 (standard deviation)"),
        Key("seed", "integer", "-", "0", "≥ 0"),
        Key("accelerometer", "boolean", "-", "false", "true or false"),
        Key("blowup", "float", "rad, rad/s", "1e6", "> 0"),
        Key("input_gain_floor", "float", "as h(x)", "not monitored", "finite, > 0"),
        Key("log_every", "integer", "periods", "1", "≥ 1"),
        Key(
            "delay_periods",
            "integer",
            "periods",
            "0 (ideal)",
            "≥ 0: the command computed from the measurement at t_k is applied from t_(k+d); "
            "zero torque before",
        ),
        Key(
            "encoder_resolution",
            "float or list of float",
            "rad (m) per count",
            "none (ideal)",
            "each > 0, 1 or nv entries: the controller sees positions rounded to the count",
        ),
        Key(
            "actuator_time_constant",
            "float or list of float",
            "s",
            "none (ideal)",
            "each > 0, 1 or nv entries: the applied torque follows the command through a "
            "first-order lag",
        ),
    ),
    "metrics": (
        Key("band", "float", "rad", "0.001", "finite, > 0"),
        Key("observer_band", "float", "-", "0.05", "finite, > 0 (relative to RMS D_a)"),
    ),
    "initial_conditions": (
        Key("label", "string", "-", '"case<i>"', "1–100 letters, digits, _ . + -"),
        Key("q", "list of float", "rad or m", "required", "one per joint"),
        Key("v", "list of float", "rad/s or m/s", "required", "one per joint"),
    ),
}


def key_names(table: str) -> set[str]:
    """The keys of one table of `TABLES` (``"top level"``, ``"system"`` …)."""
    return {k.name for k in TABLES[table]}
