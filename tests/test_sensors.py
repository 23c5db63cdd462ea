"""The sensor and actuator options of a run: delay, encoder resolution, actuator lag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.simulate import SimulationOptions


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("delay_periods", True),
        ("delay_periods", -1),
        ("delay_periods", 1.5),
        ("delay_periods", math.nan),
        ("delay_periods", "1"),
        ("encoder_resolution", 0.0),
        ("encoder_resolution", -1e-3),
        ("encoder_resolution", math.inf),
        ("encoder_resolution", (1e-3, math.nan)),
        ("encoder_resolution", True),
        ("encoder_resolution", ()),
        ("actuator_time_constant", 0.0),
        ("actuator_time_constant", "fast"),
        ("actuator_time_constant", ((1.0,),)),
    ],
)
def test_a_bad_sensor_or_actuator_option_names_the_field(field, value):
    """Each invalid value is refused with an error that names the field."""
    with pytest.raises(InvalidParameter, match=field):
        SimulationOptions(duration=1.0, **{field: value})


def test_sensor_options_are_normalized_and_broadcast_per_joint():
    """An integral float delay becomes an int; a list becomes a tuple; per_joint broadcasts a
    scalar and refuses a tuple of the wrong length."""
    opts = SimulationOptions(
        duration=1.0, delay_periods=2.0, encoder_resolution=[1e-3, 2e-3],
        actuator_time_constant=0.002,
    )  # fmt: skip
    assert opts.delay_periods == 2 and isinstance(opts.delay_periods, int)
    assert opts.encoder_resolution == (1e-3, 2e-3)
    assert np.array_equal(opts.per_joint("actuator_time_constant", 3), [0.002] * 3)
    assert opts.per_joint("encoder_resolution", 2).tolist() == [1e-3, 2e-3]
    with pytest.raises(InvalidParameter, match="encoder_resolution"):
        opts.per_joint("encoder_resolution", 3)
    ideal = SimulationOptions(duration=1.0)
    assert ideal.delay_periods == 0 and ideal.per_joint("encoder_resolution", 2) is None
