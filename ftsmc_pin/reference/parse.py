"""Trajectories and time signals from the tables of a scenario file."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from numpy.typing import ArrayLike

from ..errors import (
    InvalidParameter,
    PathNotFollowed,
    ScenarioError,
    TrajectoryError,
    TrajectoryFileNotFound,
)
from ..validation import closest_keys_hint, integer, nonnegative
from .base import Trajectory, _check_keys
from .csv_file import CsvTrajectory
from .sinusoids import Sinusoids, default_home, sinusoids_within_limits
from .task_space import TASK_SPACE_KEYS, TASK_SPACE_TYPES, task_space_from_dict
from .waypoints import ConstantReference, QuinticWaypoints

# --------------------------------------------------------------------------------------------
# factories for scenario files

REFERENCE_TYPES = (
    "sinusoids",
    "paper_eq51",
    "paper_example1",
    "within_limits",
    "quintic",
    "csv",
    "constant",
    "circle",
    "line",
    "waypoints",
)
WITHIN_LIMITS_KEYS = ("home", "lower", "upper", "amplitude", "periods", "margin", "detune")
CSV_KEYS = ("path", "joint_names", "bc_type", "outside")
SIGNAL_TYPES = ("sinusoids", "paper_eq50", "zero")
#: Reference type -> the keys its table accepts besides ``type`` (checked here, listed by the
#: documentation's scenario reference).
REFERENCE_KEYS: dict[str, tuple[str, ...]] = {
    "sinusoids": Sinusoids.DICT_KEYS,
    "paper_eq51": (),
    "paper_example1": (),
    "within_limits": WITHIN_LIMITS_KEYS,
    "quintic": QuinticWaypoints.DICT_KEYS,
    "csv": CSV_KEYS,
    "constant": ("q",),
    **TASK_SPACE_KEYS,
}
#: Disturbance (τ_d) type -> the keys its table accepts besides ``type``.
SIGNAL_KEYS: dict[str, tuple[str, ...]] = {
    "sinusoids": Sinusoids.DICT_KEYS,
    "paper_eq50": (),
    "zero": ("nv",),
}


def _split_type(d: Mapping[str, object], where: str, valid: Sequence[str]) -> tuple[str, dict]:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where} must be a table, got {d!r}")
    if "type" not in d:
        given = [str(k) for k in d]
        hint = closest_keys_hint(given, ("type",))
        named = f"; it has {', '.join(map(repr, given))}{hint}" if given else ""
        raise ScenarioError(f"[{where}] needs a 'type' key, one of: {', '.join(valid)}{named}")
    kind = d["type"]
    if kind not in valid:
        raise ScenarioError(
            f"{where}.type = {kind!r} is unknown{closest_keys_hint([str(kind)], valid)}; "
            f"valid types: {', '.join(valid)}"
        )
    rest = {k: v for k, v in d.items() if k != "type"}
    return str(kind), rest


def reference_from_dict(
    d: Mapping[str, object],
    nv: int | None = None,
    robot_limits: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    home: ArrayLike | None = None,
    base_dir: str | Path | None = None,
    robot: object | None = None,
    duration: float | None = None,
    dt: float | None = None,
) -> Trajectory:
    """Build a reference from a scenario table keyed by ``type``.

    Types and their keys (anything else is an error that lists the valid keys):

    * ``sinusoids``: see `Sinusoids.from_dict` (offset, nv, terms, name).
    * ``paper_eq51``, ``paper_example1``: no other key.
    * ``within_limits``: home, lower, upper, amplitude, periods, margin, detune (see
      `sinusoids_within_limits`); lower/upper default to ``robot_limits``, home to the
      ``home`` argument, else `default_home`.
    * ``quintic``: times, waypoints.
    * ``csv``: path (relative to ``base_dir``), joint_names, bc_type, outside.
    * ``constant``: q (defaults to the ``home`` argument).
    * ``circle``, ``line``, ``waypoints``: a path of one frame (the end effector by default),
      turned into joint space by inverse kinematics (see
      `task_space_from_dict`); they need ``robot``,
      ``duration`` and ``dt``.

    Args:
        d: the table.
        nv: the robot's number of joints; the reference must match it.
        robot_limits: (lower, upper) joint limits [rad or m], e.g. from the Pinocchio model.
        home: the robot's home configuration [rad or m].
        base_dir: folder against which a relative CSV path is resolved (the scenario's).
        robot: the nominal Robot (task-space types only).
        duration: the run's length [s] (task-space types only).
        dt: the control period [s] (task-space types only).

    Raises:
        ScenarioError: unknown type or key, missing value, nv mismatch, invalid value.
        TrajectoryFileNotFound: the CSV file does not exist.
        PathNotFollowed: a task-space path that the IK cannot follow within its tolerance.
    """
    kind, rest = _split_type(d, "reference", REFERENCE_TYPES)
    where = f"reference (type {kind!r})"
    try:
        ref: Trajectory
        if kind == "sinusoids":
            ref = Sinusoids.from_dict(rest, nv=nv)
        elif kind in ("paper_eq51", "paper_example1"):
            _check_keys(where, rest, REFERENCE_KEYS[kind])
            ref = Sinusoids.paper_eq51() if kind == "paper_eq51" else Sinusoids.paper_example1()
        elif kind == "within_limits":
            _check_keys(where, rest, REFERENCE_KEYS[kind])
            if robot_limits is not None:
                lower, upper = robot_limits
            else:
                lower, upper = None, None
            lower = rest.get("lower", lower)
            upper = rest.get("upper", upper)
            if lower is None or upper is None:
                raise ScenarioError(
                    f"{where}: joint limits unknown; give 'lower' and 'upper' or a robot"
                )
            options = {
                k: rest[k] for k in ("amplitude", "periods", "margin", "detune") if k in rest
            }
            h = rest.get("home", home)
            if h is None:
                h = default_home(
                    lower,  # type: ignore[arg-type]
                    upper,  # type: ignore[arg-type]
                    amplitude=options.get("amplitude", 0.3),  # type: ignore[arg-type]
                    margin=nonnegative("margin", options.get("margin", 0.05)),
                )
            ref = sinusoids_within_limits(h, lower, upper, **options)  # type: ignore[arg-type]
        elif kind == "quintic":
            ref = QuinticWaypoints.from_dict(rest)
        elif kind in TASK_SPACE_TYPES:
            ref = task_space_from_dict(kind, rest, robot, duration=duration, dt=dt, home=home)
        elif kind == "csv":
            _check_keys(where, rest, REFERENCE_KEYS[kind])
            if "path" not in rest:
                raise ScenarioError(f"{where}: missing 'path' (valid keys: {', '.join(CSV_KEYS)})")
            if not isinstance(rest["path"], str) or not rest["path"].strip():
                raise ScenarioError(
                    f"{where}: path = {rest['path']!r} is not a file path: give the CSV file "
                    "(relative to the scenario's folder), e.g. path = 'trajectory.csv'"
                )
            path = Path(rest["path"])
            if base_dir is not None and not path.is_absolute():
                path = Path(base_dir) / path
            ref = CsvTrajectory.from_csv(
                path,
                joint_names=rest.get("joint_names"),  # type: ignore[arg-type]
                nv=nv,
                bc_type=str(rest.get("bc_type", "not-a-knot")),
                outside=str(rest.get("outside", "hold")),
            )
        else:  # constant
            _check_keys(where, rest, REFERENCE_KEYS[kind])
            q = rest.get("q", home)
            if q is None:
                raise ScenarioError(f"{where}: missing 'q' (the target configuration)")
            ref = ConstantReference(q)  # type: ignore[arg-type]
    except ScenarioError:
        raise
    except (TrajectoryFileNotFound, PathNotFollowed):
        raise
    except (InvalidParameter, TrajectoryError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    if nv is not None and ref.nv != nv:
        raise ScenarioError(f"{where}: drives {ref.nv} joint(s) but the robot has nv = {nv}")
    return ref


def signal_from_dict(d: Mapping[str, object], nv: int | None = None) -> Sinusoids:
    """Build the external torque τ_d(t) [N·m] from a scenario table keyed by ``type``.

    * ``sinusoids``: see `Sinusoids.from_dict`.
    * ``paper_eq50``: Eq. (50), two channels; no other key.
    * ``zero``: no disturbance; optional ``nv`` key (else the ``nv`` argument).

    Raises:
        ScenarioError: unknown type or key, nv mismatch, invalid value.
    """
    kind, rest = _split_type(d, "disturbance", SIGNAL_TYPES)
    where = f"disturbance (type {kind!r})"
    try:
        if kind == "sinusoids":
            sig = Sinusoids.from_dict(rest, nv=nv)
        elif kind == "paper_eq50":
            _check_keys(where, rest, SIGNAL_KEYS[kind])
            sig = Sinusoids.paper_eq50_disturbance()
        else:
            _check_keys(where, rest, SIGNAL_KEYS[kind])
            n = rest.get("nv", nv)
            if n is None:
                raise ScenarioError(f"{where}: number of channels unknown; give 'nv'")
            sig = Sinusoids.zero(integer(f"{where}: nv", n, minimum=1))
    except ScenarioError:
        raise
    except (InvalidParameter, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    if nv is not None and sig.nv != nv:
        raise ScenarioError(f"{where}: has {sig.nv} channel(s) but the robot has nv = {nv}")
    return sig
