"""The public API at the top of the package: ``import ftsmc_pin as fp``.

As python-control checks its own: every public name is there, documented, and the public
constructors and functions reject unknown keyword arguments instead of ignoring them.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import ftsmc_pin as fp
from ftsmc_pin import errors

ROOT = Path(__file__).resolve().parents[1]  # python -c imports this checkout from there

#: The names the package promises at the top (issue 15); ``__all__`` may hold more.
PROMISED = {
    "load_robot",
    "Robot",
    "PerturbedRobot",
    "Perturbation",
    "FTSMC",
    "FVECDO",
    "Boukattaya",
    "BoukattayaParams",
    "LiCai",
    "LiCaiParams",
    "YangYang",
    "YangYangParams",
    "VariableExponentStandIn",
    "VariableExponentParams",
    "ComputedTorquePD",
    "ComputedTorqueParams",
    "Controller",
    "CompiledController",
    "ObserverParams",
    "SlidingParams",
    "example1",
    "example2",
    "preset",
    "Trajectory",
    "Sinusoids",
    "QuinticWaypoints",
    "CsvTrajectory",
    "ConstantReference",
    "simulate",
    "SimulationOptions",
    "Result",
    "compute_metrics",
    "load_scenario",
    "prepare",
    "run_prepared",
    "run_and_write",
    "register_controller",
    "FtsmcError",
}


def _public_objects():
    return [(name, getattr(fp, name)) for name in fp.__all__]


def _is_exception(obj: object) -> bool:
    return isinstance(obj, type) and issubclass(obj, BaseException)


def test_promised_names_are_exported():
    assert PROMISED <= set(fp.__all__), sorted(PROMISED - set(fp.__all__))
    assert len(fp.__all__) == len(set(fp.__all__))
    for name in fp.__all__:
        assert getattr(fp, name) is not None
    assert set(fp.__all__) <= set(dir(fp))


def test_exports_are_the_defining_modules_objects():
    assert fp.FTSMC is importlib.import_module("ftsmc_pin.controllers.ftsmc").FTSMC
    assert fp.load_robot is importlib.import_module("ftsmc_pin.robot").load_robot
    assert fp.simulate is importlib.import_module("ftsmc_pin.simulate").simulate
    assert fp.FtsmcError is errors.FtsmcError
    for name, obj in _public_objects():
        module = importlib.import_module(obj.__module__)
        assert getattr(module, name) is obj, f"fp.{name} is not {obj.__module__}.{name}"


def test_a_submodule_of_the_same_name_does_not_replace_the_function():
    """``ftsmc_pin.simulate`` is also a module: loading it first must not shadow the function."""
    code = (
        "import ftsmc_pin.scenario, ftsmc_pin.simulate as module\n"  # loads the module first
        "import ftsmc_pin as fp\n"
        "from ftsmc_pin.simulate import simulate\n"
        "print(fp.simulate is simulate, callable(fp.simulate))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["True", "True"]
    for name in fp.__all__:
        assert not isinstance(getattr(fp, name), type(fp)), f"fp.{name} is a module"


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        _ = fp.not_a_name
    assert not hasattr(fp, "FTSMCC")


def test_every_errors_subclass_is_exported():
    """Every ``FtsmcError`` subclass defined in a public module is at the top."""
    for info in pkgutil.walk_packages(fp.__path__, "ftsmc_pin."):
        importlib.import_module(info.name)
    found, todo = set(), [errors.FtsmcError]
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            if sub.__module__.startswith("ftsmc_pin."):
                found.add(sub.__name__)
            todo.append(sub)
    assert found, "no FtsmcError subclass found"
    assert found <= set(fp.__all__), sorted(found - set(fp.__all__))
    for name in fp.__all__:
        obj = getattr(fp, name)
        if _is_exception(obj):  # the interruptions behave as Ctrl-C does
            assert issubclass(obj, (errors.FtsmcError, KeyboardInterrupt)), name


def test_import_is_lazy():
    """``import ftsmc_pin`` loads neither Pinocchio nor numba; the first use of a name does."""
    code = (
        "import sys, ftsmc_pin as fp\n"
        "print('pinocchio' in sys.modules, 'numba' in sys.modules)\n"
        "fp.FTSMC\n"
        "print('ftsmc_pin.controllers.ftsmc' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "False", "True"]


def _own_doc(obj: object) -> str:
    doc = obj.__dict__.get("__doc__") if isinstance(obj, type) else obj.__doc__
    return (doc or "").strip()


@pytest.mark.parametrize("name", fp.__all__)
def test_every_public_name_is_documented(name):
    obj = getattr(fp, name)
    doc = _own_doc(obj)
    assert doc, f"fp.{name} has no docstring"
    # A dataclass without a docstring gets a generated one: "Name(field: type, ...)".
    assert not doc.startswith(f"{name}("), f"fp.{name} has only the generated dataclass doc"
    assert len(doc) >= 20, f"fp.{name}'s docstring is too short to say anything: {doc!r}"


def _callables():
    return [
        name
        for name, obj in _public_objects()
        if callable(obj) and not _is_exception(obj) and not isinstance(obj, str)
    ]


@pytest.mark.parametrize("name", _callables())
def test_unknown_keyword_is_rejected(name):
    """A misspelt keyword is a TypeError naming it, never silently ignored."""
    obj = getattr(fp, name)
    params = inspect.signature(obj).parameters.values()
    assert not any(p.kind is p.VAR_KEYWORD for p in params), (
        f"fp.{name} takes **kwargs: check here that it rejects unknown keys"
    )
    if inspect.isabstract(obj) or (isinstance(obj, type) and "__init__" not in vars(obj)):
        # Cannot be called as is: its constructor's signature must still refuse the keyword.
        with pytest.raises(TypeError, match="not_an_argument"):
            inspect.signature(obj).bind_partial(not_an_argument=1)
        return
    with pytest.raises(TypeError, match="not_an_argument"):
        obj(not_an_argument=1)


def test_misspelt_keyword_with_valid_arguments():
    """With every required argument given, a misspelt one is still refused."""
    observer, sliding = fp.example2()
    with pytest.raises(TypeError, match="sliding_params"):
        fp.FTSMC(2, 1e-3, observer=observer, sliding_params=sliding)
    with pytest.raises(TypeError, match="durration"):
        fp.SimulationOptions(durration=1.0)
    with pytest.raises(TypeError, match="theta_1"):
        fp.SlidingParams(theta_1=1.0)


def test_every_exception_of_the_package_is_defined_in_errors():
    """One hierarchy in one module: every FtsmcError subclass of the package (and the two
    interruptions, Terminated and SweepInterrupted) is defined in ``ftsmc_pin.errors``; other
    modules only import them."""
    for info in pkgutil.walk_packages(fp.__path__, "ftsmc_pin."):
        importlib.import_module(info.name)
    defined_elsewhere, todo = [], [errors.FtsmcError, KeyboardInterrupt]
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            todo.append(sub)
            if sub.__module__.startswith("ftsmc_pin") and sub.__module__ != "ftsmc_pin.errors":
                defined_elsewhere.append(f"{sub.__module__}.{sub.__name__}")
    assert not defined_elsewhere, defined_elsewhere
    assert issubclass(fp.Terminated, KeyboardInterrupt)
    assert issubclass(fp.SweepInterrupted, KeyboardInterrupt)
