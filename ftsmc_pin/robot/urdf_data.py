"""A URDF's joint and link data checked from its XML before Pinocchio builds anything.

Pinocchio's URDF parser (urdfdom) normalizes some data without a word (a joint axis of any
length), accepts some that cannot mean what it says (reversed limits, a zero axis, which then
gives a massless joint) and rejects the rest with a multi-line C++ message. So the XML is read
here first, and each joint's data is either refused in one line naming the joint, the field,
the value and what to do, or read in one of the stated ways below (each reading is returned as
a line that the run prints, and ``docs/your-robot.md`` lists them):

* ``lower = upper = 0`` on a revolute or prismatic joint (or both attributes absent, which
  urdfdom reads as 0): **no position limit** (the convention of several URDFs, e.g. the double
  pendulums of example-robot-data). Any other ``lower = upper`` is refused (a joint that cannot
  move), as is ``lower > upper``;
* ``effort = 0``: **no effort limit given**; ``velocity = 0``: **no velocity limit given**.
  Negative or non-finite values are refused;
* an axis that is not of unit length: **normalized** (as Pinocchio does; one so small or so
  large that its squared length under- or overflows, e.g. ``0 0 1e-300``, is scaled first, and
  Pinocchio is handed the unit axis), and said so. Only the exact zero vector, or a
  non-finite axis, is refused;
* a ``<mimic>`` joint (one coupled to another, e.g. a gripper's second finger) that is
  controlled: **refused**, naming the joint and its leader (ftsmc_pin controls each joint
  independently and cannot keep the coupling); lock it. A locked mimic joint is fine.

Links: a mass must be finite and ≥ 0 and a rotational inertia finite and positive
semi-definite (the triangle inequality is checked on the built model, ``robot/inertia``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import UrdfError

#: Joint types whose URDF data is checked here (the 1-DoF joints ftsmc_pin controls).
_MOVING = ("revolute", "continuous", "prismatic")
#: |‖axis‖ − 1| above which an axis is reported as normalized (rounding of printed decimals).
AXIS_TOLERANCE = 1e-9


def _number(urdf: Path, joint: str, field: str, text: str, fix: str) -> float:
    """``text`` as a finite float, else a one-line refusal naming joint and field."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise UrdfError(f"{urdf}: joint {joint!r}: {field}={text!r} is not a finite number; {fix}")
    return value


def check_joints_xml(urdf: Path, root: ET.Element) -> list[str]:
    """Check every moving joint's ``<limit>`` and ``<axis>`` (module docstring).

    Returns:
        the readings that apply, one line each (empty when the data is read literally).

    Raises:
        UrdfError: one line naming the joint, the field, the value and what to do.
    """
    unlimited: list[str] = []
    no_effort: list[str] = []
    no_velocity: list[str] = []
    normalized: list[str] = []
    for joint in root.findall("joint"):  # direct children: <transmission> also has <joint>
        kind = joint.get("type", "")
        name = joint.get("name", "?")
        if kind not in _MOVING:
            continue
        axis_el = joint.find("axis")
        if axis_el is not None:
            normalized += _check_axis(urdf, name, axis_el.get("xyz", "1 0 0"))
        limit = joint.find("limit")
        if limit is None:
            if kind != "continuous":
                raise UrdfError(
                    f"{urdf}: joint {name!r} ({kind}) has no <limit>: the URDF format requires "
                    "one with lower, upper, effort and velocity; add it, or make the joint "
                    'type="continuous" if it has no range'
                )
            continue
        for field, store in (("effort", no_effort), ("velocity", no_velocity)):
            text = limit.get(field)
            unit = "N·m or N" if field == "effort" else "rad/s or m/s"
            if text is None:
                raise UrdfError(
                    f"{urdf}: joint {name!r}: <limit> has no {field}, which the URDF format "
                    f"requires; give the actuator's {field} limit [{unit}]"
                )
            value = _number(urdf, name, f"<limit {field}", text, f"give the {field} limit [{unit}]")
            if value < 0.0:
                raise UrdfError(
                    f"{urdf}: joint {name!r}: <limit {field}={text!r}> is negative; a {field} "
                    f"limit is a magnitude [{unit}]: give it as a positive number"
                )
            if value == 0.0:
                store.append(name)
        if kind == "continuous":  # urdfdom ignores lower and upper of a continuous joint
            continue
        fix = "give the joint's range in rad (m for a prismatic joint)"
        lower = _number(urdf, name, "<limit lower", limit.get("lower", "0"), fix)
        upper = _number(urdf, name, "<limit upper", limit.get("upper", "0"), fix)
        if lower > upper:
            raise UrdfError(
                f"{urdf}: joint {name!r}: <limit lower={lower:g} upper={upper:g}> is reversed "
                "(lower > upper); swap the two values"
            )
        if lower == upper:
            if lower != 0.0:
                raise UrdfError(
                    f"{urdf}: joint {name!r}: <limit lower={lower:g} upper={upper:g}> has zero "
                    f'width at q = {lower:g}: the joint cannot move; make it type="fixed" (or '
                    "lock it), or give its range"
                )
            unlimited.append(name)
    readings = []
    if unlimited:
        readings.append(
            f"URDF reading: lower = upper = 0 read as no position limit on {', '.join(unlimited)}"
        )
    if no_effort:
        readings.append(
            f"URDF reading: effort = 0 read as no effort limit on {', '.join(no_effort)}"
        )
    if no_velocity:
        readings.append(
            f"URDF reading: velocity = 0 read as no velocity limit on {', '.join(no_velocity)}"
        )
    readings += normalized
    return readings


def _check_axis(urdf: Path, joint: str, text: str) -> list[str]:
    parts = text.split()
    fix = 'give the joint axis as three finite numbers, e.g. xyz="0 0 1"'
    if len(parts) != 3:
        raise UrdfError(
            f"{urdf}: joint {joint!r}: <axis xyz={text!r}> has {len(parts)} components; {fix}"
        )
    axis = np.array([_number(urdf, joint, "<axis xyz", p, fix) for p in parts])
    largest = float(np.max(np.abs(axis)))
    if largest == 0.0:
        raise UrdfError(
            f"{urdf}: joint {joint!r}: <axis xyz={text!r}> is the zero vector, which is no "
            'direction; give the joint\'s axis, e.g. xyz="0 0 1"'
        )
    norm = largest * float(np.linalg.norm(axis / largest))  # scaled first: 1e-300 is no zero
    if abs(norm - 1.0) > AXIS_TOLERANCE:
        unit = " ".join(f"{x:.6g}" for x in unit_axis(axis))
        return [
            f"URDF reading: joint {joint!r} axis {text!r} has length {norm:.6g}; normalized to "
            f"{unit!r}"
        ]
    return []


def unit_axis(axis: np.ndarray) -> np.ndarray:
    """A non-zero finite 3-vector scaled to unit length, divided by its largest entry first so
    that neither a tiny (1e-300) nor a huge (1e300) vector under- or overflows."""
    scaled = axis / float(np.max(np.abs(axis)))
    return scaled / float(np.linalg.norm(scaled))


def axes_out_of_range(root: ET.Element) -> bool:
    """Whether a moving joint's axis has a squared length that underflows to 0 or overflows
    to inf (e.g. ``"0 0 1e-300"``): Pinocchio's own normalization would then leave it as
    given (a joint that moves nothing) or make it zero, so `normalize_axes` must be applied
    first. The joints have passed `check_joints_xml`."""
    for joint in root.findall("joint"):
        axis_el = joint.find("axis")
        if joint.get("type", "") not in _MOVING or axis_el is None:
            continue
        axis = np.array([float(p) for p in axis_el.get("xyz", "1 0 0").split()])
        with np.errstate(over="ignore", under="ignore"):  # what Pinocchio's sum would give
            squared = float(axis @ axis)
        if squared == 0.0 or not math.isfinite(squared):
            return True
    return False


def normalize_axes(root: ET.Element) -> None:
    """Write every moving joint's axis of ``root`` at unit length (in place), in full
    precision, so that Pinocchio reads the direction the URDF gives."""
    for joint in root.findall("joint"):
        axis_el = joint.find("axis")
        if joint.get("type", "") not in _MOVING or axis_el is None:
            continue
        axis = np.array([float(p) for p in axis_el.get("xyz", "1 0 0").split()])
        axis_el.set("xyz", " ".join(repr(float(x)) for x in unit_axis(axis)))


def mimic_joints_xml(root: ET.Element) -> dict[str, str]:
    """The joints with a ``<mimic joint="leader">`` element: name -> leader's name."""
    out = {}
    for joint in root.findall("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and joint.get("type", "") in _MOVING:
            out[joint.get("name", "?")] = mimic.get("joint", "?")
    return out


def check_inertial_xml(urdf: Path, link: ET.Element) -> None:
    """A link's <inertial>: mass finite and >= 0, rotational inertia positive semi-definite."""
    name = link.get("name", "?")
    inertial = link.find("inertial")
    if inertial is None:
        return
    mass_el = inertial.find("mass")
    try:
        mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
    except ValueError:
        raise UrdfError(
            f"{urdf}: link {name!r}: <mass value={mass_el.get('value')!r}> is not a number; "
            "fix the URDF"
        ) from None
    if not (math.isfinite(mass) and mass >= 0.0):
        raise UrdfError(
            f"{urdf}: link {name!r} has mass {mass:g} kg, which is not physical: a mass must be "
            ">= 0 kg; fix <mass value=...> in the URDF"
        )
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        return
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        xx, xy, xz, yy, yz, zz = (float(inertia_el.get(k, "0")) for k in keys)
    except ValueError:
        raise UrdfError(
            f"{urdf}: link {name!r}: an <inertia> entry is not a number; fix the URDF"
        ) from None
    matrix = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if not np.all(np.isfinite(matrix)):
        raise UrdfError(f"{urdf}: link {name!r}: <inertia> is not finite; fix the URDF")
    moments = np.linalg.eigvalsh(matrix)
    tolerance = 1e-12 * max(1.0, float(np.sum(np.abs(moments))))
    if moments[0] < -tolerance:
        raise UrdfError(
            f"{urdf}: link {name!r} has a rotational inertia with principal moments "
            f"{', '.join(f'{m:.4g}' for m in moments)} kg·m², which is not physical: they must "
            "be >= 0 (e.g. ixx, iyy, izz >= 0 with small products); fix <inertia> in the URDF"
        )


__all__ = [
    "AXIS_TOLERANCE",
    "axes_out_of_range",
    "check_inertial_xml",
    "check_joints_xml",
    "mimic_joints_xml",
    "normalize_axes",
    "unit_axis",
]
