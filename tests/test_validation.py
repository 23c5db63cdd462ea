"""Tests of the shared parameter checks (ftsmc_pin.validation)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.validation import (
    Gain,
    ParamSet,
    broadcast,
    flag,
    gain,
    positive,
    real,
    reject_unknown_keys,
)


@dataclass(frozen=True)
class _Demo(ParamSet):
    """A two-field parameter set: a positive per-joint gain and a real offset."""

    width: Gain = 1.0
    offset: float = 0.0

    _what: ClassVar[str] = "demo"

    def __post_init__(self) -> None:
        self._gains("width")
        self._reals("offset")
        self._positive(("width",), "must be > 0 (a width)")


def test_real_returns_float_for_python_and_numpy_numbers() -> None:
    """Integers and NumPy scalars become plain Python floats of the same value."""
    for value in (3, np.int64(3), np.float32(3.0), 3.0):
        out = real("x", value)
        assert type(out) is float and out == 3.0


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (True, "must be a real number, not bool"),
        (np.bool_(True), "must be a real number"),
        ("2", "must be a real number, not str"),
        (None, "must be a real number"),
        (float("nan"), "must be finite: give a finite real number"),
        (float("-inf"), "must be finite"),
    ],
)
def test_real_rejects_non_numbers_and_non_finite(value: object, match: str) -> None:
    """Booleans, strings, None and non-finite values raise InvalidParameter naming the field."""
    with pytest.raises(InvalidParameter, match=r"invalid x = .*" + match) as info:
        real("x", value)
    assert info.value.name == "x"


def test_flag_accepts_only_bool() -> None:
    """True/False pass unchanged; 1 is not silently read as True."""
    assert flag("f", True) is True and flag("f", False) is False
    with pytest.raises(InvalidParameter, match="invalid f = 1: must be true or false"):
        flag("f", 1)


def test_gain_normalizes_scalars_lists_and_arrays() -> None:
    """A number is a float, a one-entry list a float, longer lists and arrays float tuples."""
    assert gain("g", 2) == 2.0 and type(gain("g", 2)) is float
    assert gain("g", [5]) == 5.0
    assert gain("g", [1, 2.5]) == (1.0, 2.5)
    assert gain("g", np.array([[1.0, 2.0]])) == (1.0, 2.0)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ((), "non-empty list of numbers"),
        ("10", r"number or a non-empty list of numbers \(one per joint\), not str"),
        (True, "not a boolean"),
        ([1.0, None], "list of numbers"),
        ([[1.0], [2.0]], "list of numbers"),  # nested lists are not flattened
        ([1.0, True], "list of numbers"),
        ([1.0, float("inf")], "every entry must be finite"),
        (float("nan"), "must be finite"),
    ],
)
def test_gain_rejects_malformed_values(value: object, match: str) -> None:
    """Empty, non-numeric, nested, boolean and non-finite gains raise InvalidParameter."""
    with pytest.raises(InvalidParameter, match=match):
        gain("g", value)


def test_positive_checks_every_entry() -> None:
    """One non-positive entry of a per-joint gain is enough to fail, with the given reason."""
    positive("g", (1.0, 2.0))
    with pytest.raises(InvalidParameter, match=r"invalid g = \(1.0, 0.0\): must be > 0"):
        positive("g", (1.0, 0.0))


def test_broadcast_shapes_and_length_mismatch() -> None:
    """A scalar fills (nv,); a per-joint gain must have exactly nv entries."""
    np.testing.assert_array_equal(broadcast("g", 2.0, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(broadcast("g", (1.0, 2.0), 2), [1.0, 2.0])
    with pytest.raises(InvalidParameter, match=r"exactly nv = 2 entries, not 3.*nv = 2 joints"):
        broadcast("g", (1.0, 2.0, 3.0), 2)


def test_reject_unknown_keys_lists_valid_keys_in_order() -> None:
    """Unknown keys raise ScenarioError (a ValueError) naming them, valid keys in given order."""
    reject_unknown_keys("demo", ["b"], ["b", "a"])
    with pytest.raises(
        ScenarioError, match=r"unknown demo key\(s\) 'x', 'y'; valid keys are: b, a$"
    ) as info:
        reject_unknown_keys("demo", ["y", "b", "x"], ["b", "a"])
    assert isinstance(info.value, ValueError)


def test_param_set_from_dict_normalizes_and_validates() -> None:
    """from_dict builds with defaults for missing keys, normalizes values, rejects bad ones."""
    demo = _Demo.from_dict({"width": [1, 2]})
    assert demo == _Demo(width=(1.0, 2.0), offset=0.0)
    assert _Demo.field_names() == ("width", "offset")
    with pytest.raises(ScenarioError, match="unknown demo key.*'wdith'.*width, offset"):
        _Demo.from_dict({"wdith": 1.0})
    with pytest.raises(InvalidParameter, match=r"invalid width = \(1.0, -1.0\): must be > 0"):
        _Demo.from_dict({"width": (1.0, -1.0)})


#: The one form of the unknown-key message (``validation.unknown_keys_message``).
_UNKNOWN_FORM = (
    r"^unknown (?:[\w.]+ )?key\(s\) 'zz_typo'(?: in .+?)?(?: \(did you mean .+\?\))?; "
    r"valid keys are: [\w.]+(?:, [\w.]+)*$"
)


def test_every_unknown_key_message_has_the_one_form(tmp_path) -> None:
    """Each reader of a table with fixed keys (a parameter set, a reference, a model.toml, a
    perturbation, the MuJoCo plant table, a scenario table, an FTSMC entry) words an unknown
    key the same way, because all of them call ``reject_unknown_keys``."""
    import re
    import shutil
    from pathlib import Path

    from ftsmc_pin.errors import ModelConfigError, PerturbationError
    from ftsmc_pin.mujoco.options import plant_options
    from ftsmc_pin.reference import reference_from_dict
    from ftsmc_pin.robot import Perturbation, load_robot
    from ftsmc_pin.scenario import ControllerSpec, build_controller, parse_scenario

    folder = tmp_path / "arm"
    shutil.copytree(Path(__file__).parents[1] / "robots" / "two_link_arm", folder)
    toml = folder / "model.toml"
    toml.write_text("zz_typo = 1\n" + toml.read_text())
    scenario = {
        "duration": 1.0,
        "system": {"kind": "pendulum"},
        "reference": {"type": "paper_example1"},
        "controllers": [{"type": "li_cai"}],
    }
    places = {
        "parameter set": lambda: _Demo.from_dict({"zz_typo": 1}),
        "reference": lambda: reference_from_dict({"type": "constant", "zz_typo": 1}),
        "model.toml": lambda: load_robot(folder),
        "perturbation": lambda: Perturbation.from_dict({"zz_typo": 1}),
        "MuJoCo plant": lambda: plant_options({"engine": "mujoco", "zz_typo": 1}),
        "scenario top level": lambda: parse_scenario({**scenario, "zz_typo": 1}),
        "scenario table": lambda: parse_scenario({**scenario, "simulation": {"zz_typo": 1}}),
        "ftsmc entry": lambda: build_controller(
            ControllerSpec("ftsmc", "ftsmc", {"zz_typo": 1}), 2, 1e-3
        ),
    }
    kinds = {}
    for place, build in places.items():
        with pytest.raises(Exception) as info:  # noqa: PT011 (each place has its own class)
            build()
        message = str(info.value).removeprefix("controller 'ftsmc': ")
        assert re.match(_UNKNOWN_FORM, message), (place, message)
        kinds[place] = type(info.value)
    assert kinds["model.toml"] is ModelConfigError
    assert kinds["perturbation"] is PerturbationError
    assert issubclass(kinds["scenario table"], ScenarioError)


def test_unknown_keys_message_names_place_and_guess() -> None:
    """The message: what the keys configure, the keys, where they are, the closest valid key,
    and every valid key (sorted when the valid keys are a set)."""
    from ftsmc_pin.validation import unknown_keys_message

    assert unknown_keys_message("demo", ["a"], ["a", "b"]) is None
    assert unknown_keys_message("demo", ["wdith"], ["width", "offset"], where="[x]") == (
        "unknown demo key(s) 'wdith' in [x] (did you mean 'width'?); valid keys are: width, offset"
    )
    assert unknown_keys_message("", ["q"], {"b", "a"}) == (
        "unknown key(s) 'q'; valid keys are: a, b"
    )
    assert unknown_keys_message("", ["q"], ()) == "unknown key(s) 'q'; valid keys are: (none)"
