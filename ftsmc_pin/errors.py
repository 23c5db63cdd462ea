"""Exception hierarchy of ftsmc_pin.

Every error the package raises on purpose derives from `FtsmcError`; each subclass also
derives from the matching builtin so that ``except ValueError`` keeps working. Messages say what
is wrong *and* how to fix it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class FtsmcError(Exception):
    """Root of every error raised by ftsmc_pin."""


class InvalidParameter(FtsmcError, ValueError):
    """A gain or option violates a constraint of the paper (or a physical one).

    Attributes:
        name: name of the offending parameter.
        value: the value given.
    """

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        super().__init__(f"invalid {name} = {value!r}: {reason}")


class RobotNotFound(FtsmcError, FileNotFoundError):
    """A robot source (folder, URDF path or example-robot-data name) does not exist."""

    def __init__(self, source: str, available: list[str] | tuple[str, ...] = ()) -> None:
        self.source = source
        self.available = tuple(available)
        hint = ""
        if self.available:
            hint = " Valid names: " + ", ".join(sorted(self.available)) + "."
        super().__init__(
            f"robot {source!r} not found: give a folder under robots/, a path to a .urdf file, "
            f"or an example-robot-data name.{hint}"
        )


class UrdfError(FtsmcError, ValueError):
    """A URDF file could not be parsed or references files that do not exist."""


class MeshNotFound(FtsmcError, FileNotFoundError):
    """A mesh referenced by a URDF (package:// or relative path) cannot be resolved."""


class NameNotFound(FtsmcError, KeyError):
    """A joint or frame name is not in the model; the message lists the model's names.

    Attributes:
        available: the names of that kind the model has.
    """

    kind = "name"

    def __init__(self, name: str, available: Sequence[str]) -> None:
        self.available = tuple(available)
        super().__init__(
            f"{self.kind} {name!r} not found; the model's {self.kind}s are: "
            f"{', '.join(self.available)}"
        )

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])


class JointNotFound(NameNotFound):
    """A joint name is not in the model.

    Attributes:
        joint: the requested name.
        available: the joint names the model has.
    """

    kind = "joint"

    def __init__(self, joint: str, available: Sequence[str]) -> None:
        self.joint = joint
        super().__init__(joint, available)


class FrameNotFound(NameNotFound):
    """A frame name is not in the model.

    Attributes:
        frame: the requested name.
        available: the model's frame names.
    """

    kind = "frame"

    def __init__(self, frame: str, available: Sequence[str]) -> None:
        self.frame = frame
        super().__init__(frame, available)


class UnsupportedJoint(UrdfError):
    """The robot has a joint this package cannot control (floating base, spherical, planar...)."""


class UnsupportedRobot(UrdfError):
    """A robot source that exists but cannot be used (e.g. described only in SDF)."""


class ModelConfigError(FtsmcError, ValueError):
    """A robot folder's ``model.toml`` is malformed (unknown key, wrong type or length)."""


class MjcfMismatch(FtsmcError, ValueError):
    """An MJCF model's joints do not match the URDF's (a missing joint, an extra joint that
    is neither controlled nor locked, or a different joint type), or an actuator gives a
    controlled joint no torque in one direction (a zero gear, a one-sided ``ctrlrange``); the
    message names them."""


class TrajectoryError(FtsmcError, ValueError):
    """A trajectory's data are malformed (CSV content, non-monotonic time, NaN...)."""


class TrajectoryFileNotFound(FtsmcError, FileNotFoundError):
    """A trajectory file does not exist."""


class PathNotFollowed(TrajectoryError):
    """A task-space path cannot be turned into a joint reference within its tolerance: the
    inverse kinematics and its spline miss the path somewhere.

    Attributes:
        time: the first time at which the miss exceeds the tolerance [s].
        distance: the distance between the frame and the path there [m].
        cause: why: ``unreachable: ...``, ``joint limit: ...`` or ``singularity: ...``.
    """

    def __init__(self, time: float, distance: float, cause: str, detail: str = "") -> None:
        self.time = time
        self.distance = distance
        self.cause = cause
        extra = f" ({detail})" if detail else ""
        super().__init__(
            f"the task-space path cannot be followed: at t = {time:.4g} s the frame is "
            f"{distance:.3g} m from the path{extra}; cause: {cause}. Make the path smaller or "
            "move it (centre, radius, waypoints), or start the IK from another configuration "
            "(start = [...])"
        )


class StateError(FtsmcError, ValueError):
    """A state, torque or reference vector has the wrong shape or is not finite."""


class PerturbationError(FtsmcError, ValueError):
    """A perturbation makes the plant non-physical (negative mass, indefinite inertia...)."""


class ScenarioError(FtsmcError, ValueError):
    """A scenario file is malformed: unknown key, wrong type, missing field, bad value."""


class SimulationDiverged(FtsmcError, RuntimeError):
    """A closed-loop run produced NaN or blew up. The partial result is attached.

    Attributes:
        result: the `Result` computed up to the failure.
    """

    def __init__(self, message: str, result: object = None) -> None:
        self.result = result
        super().__init__(message)


class ViewerError(FtsmcError, RuntimeError):
    """The meshcat viewer could not start or connect (busy port, unreachable server)."""


class SweepError(FtsmcError, ValueError):
    """A sweep grid or random set is empty or malformed."""


class PlotError(FtsmcError, ValueError):
    """The data handed to a plotting function cannot be plotted (empty, mixed joint counts...)."""


class MetricsError(FtsmcError, ValueError):
    """A result cannot be measured (it holds no sample, or a band is not positive)."""


class UsageError(FtsmcError, ValueError):
    """A command-line option that does not apply, or an invalid combination of options."""


class OutputError(FtsmcError, OSError):
    """An output file or folder cannot be written (a file in the way, read-only, disk full)."""


class OutputInUse(OutputError):
    """Another ftsmc-pin process holds the lock of the output folder.

    Attributes:
        folder: the output folder.
        pid: the process holding it (None when it could not be read).
    """

    def __init__(self, folder: object, pid: int | None) -> None:
        self.folder = folder
        self.pid = pid
        who = f"process {pid}" if pid is not None else "another process"
        super().__init__(
            f"output folder {folder} is in use by another ftsmc-pin run ({who}); wait for it "
            "to finish or give another --out"
        )

    def __str__(self) -> str:  # OSError formats its arguments otherwise
        return str(self.args[0])


class UnsafeName(ScenarioError):
    """A name used as a file or folder name (scenario, controller, case label) is unsafe."""


class MemoryBudgetError(FtsmcError, MemoryError):
    """A run or a sweep would need more memory than is available; nothing was allocated."""


class InfeasibleReference(ScenarioError):
    """The default reference needs more torque than a joint's effort limit allows."""


class NonPhysicalInertia(UrdfError):
    """A URDF link's own inertia is not that of a rigid body (triangle inequality)."""


# --------------------------------------------------------------------------------------------
# Interruptions. These are not errors: they derive from KeyboardInterrupt, as Ctrl-C does, so
# that code catching Exception does not swallow them.


class Terminated(KeyboardInterrupt):
    """SIGTERM (a job scheduler, ``timeout``, ``kill``): handled like Ctrl-C, exit status 143."""


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; ``records`` holds the runs completed before it, in order."""

    def __init__(self, records: list[Any]) -> None:
        self.records = records
        super().__init__(f"sweep interrupted after {len(records)} runs")


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a campaign; ``records`` holds the runs finished before it
    (each a ``ftsmc_pin.campaign.CampaignRecord``)."""

    def __init__(self, records: list[Any]) -> None:
        super().__init__("campaign interrupted")
        self.records = records
