"""The sensor and actuator options that ``ftsmc-pin run`` and ``ftsmc-pin sweep`` share
(``--delay-periods``, ``--encoder-resolution``, ``--actuator-time-constant``, declared by
`ftsmc_pin.cli.add_sensor_arguments`), turned into the scenario's
``[simulation]`` settings in one place. A module of its own, so that the sweep's command can
use it without importing the command line (which imports the sweep)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import InvalidParameter, UsageError
from .validation import is_real

if TYPE_CHECKING:
    from .scenario import Scenario

#: The ``[simulation]`` keys that
#: `ftsmc_pin.cli.add_sensor_arguments` declares as options, each
#: as the option of the same name (``delay_periods`` is ``--delay-periods``).
SENSOR_KEYS = ("delay_periods", "encoder_resolution", "actuator_time_constant")


def with_sensor_options(sc: Scenario, options: object) -> tuple[Scenario, dict[str, Any]]:
    """The scenario with the sensor and actuator options of
    `ftsmc_pin.cli.add_sensor_arguments` (each
    replaces the scenario's ``[simulation]`` key of the same name), and the changes made.

    ``ftsmc-pin run`` and ``ftsmc-pin sweep`` both turn the options into the scenario's
    settings here, and a sweep's ``--resume`` turns its saved settings back the same way, so
    a value means the same and a bad value gets the same error in every case.

    Args:
        sc: the scenario.
        options: the parsed command line, or anything with attributes named as
            `SENSOR_KEYS` (a sweep's saved settings). An attribute that is None or missing
            leaves the scenario's value; a list or tuple of one value gives it to every
            joint, of several values one to each joint.

    Returns:
        The scenario, and the changes (key -> value, only the options given; a one-value
        list is its number, a longer one a tuple): what a sweep saves to be resumed.

    Raises:
        UsageError: a value the option refuses (named by its option).
    """
    changes: dict[str, Any] = {}
    for key in SENSOR_KEYS:
        value = getattr(options, key, None)
        if isinstance(value, list | tuple):
            value = value[0] if len(value) == 1 else tuple(value)
        if value is not None:
            changes[key] = value
    delay = changes.get("delay_periods")
    if is_real(delay) and delay < 0:
        raise UsageError(
            f"--delay-periods {delay}: give an integer >= 0 (control periods between a "
            "measurement and its command reaching the plant; 0 = none)"
        )
    if not changes:
        return sc, changes
    try:
        return sc.with_options(**changes), changes
    except InvalidParameter as exc:
        raise UsageError(f"--{exc.name.replace('_', '-')}: {exc}") from None
