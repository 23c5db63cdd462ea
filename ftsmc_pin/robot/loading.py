"""Finding and loading a robot: robot folders, URDF and MJCF paths, example-robot-data names,
meshes, URDF checks with urdfdom's messages, locked joints."""

from __future__ import annotations

import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from ..errors import (
    InvalidParameter,
    JointNotFound,
    MeshNotFound,
    ModelConfigError,
    RobotNotFound,
    UnsupportedJoint,
    UnsupportedRobot,
    UrdfError,
)
from ..interfaces import FloatArray
from ..validation import real
from .config import _ModelConfig, _read_model_toml
from .inertia import InertiaRepair, _check_urdf_inertias, _link_inertias, _repair_inertias
from .mjcf import MjcfRobot, check_actuators, is_mjcf, load_mjcf_model, mjcf_friction
from .models import Robot
from .rigid_body import _joint_kind
from .urdf_data import (
    axes_out_of_range,
    check_inertial_xml,
    check_joints_xml,
    mimic_joints_xml,
    normalize_axes,
)

ROBOTS_ENV_VAR = "FTSMC_PIN_ROBOTS"
"""Environment variable: extra folders (``os.pathsep``-separated) searched for robot folders."""

DEFAULT_LOCKED_JOINTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {"panda": ("panda_finger_joint1", "panda_finger_joint2")}
)
"""Joints locked by default for some example-robot-data robots (when neither ``joints`` nor
``lock`` is given): the Panda's gripper fingers are not arm joints."""


def default_robots_dirs() -> tuple[Path, ...]:
    """Folders searched for robot folders: ``$FTSMC_PIN_ROBOTS`` entries, then the shipped
    robots (package data: the repository's top-level robots/, also in an installed wheel)."""
    from .._data import shipped_robots_dir

    extra = [Path(p) for p in os.environ.get(ROBOTS_ENV_VAR, "").split(os.pathsep) if p]
    return (*extra, shipped_robots_dir())


def _example_robot_names() -> tuple[str, ...]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - example-robot-data is a dependency
        return ()
    return tuple(ROBOTS)


def _named_robot(text: str) -> tuple[str, str] | None:
    """How a bare robot name (no path separator, no suffix) resolves: ("robots/ folder",
    its path) or ("example-robot-data robot", the name); None for paths and unknown names.
    Named robots come before a file or folder of the current folder of the same name (write
    ``./name`` for that one)."""
    if not text or os.sep in text or "/" in text or text.startswith(".") or Path(text).suffix:
        return None
    for folder in default_robots_dirs():
        if (folder / text).is_dir():
            return "robots/ folder", str(folder / text)
    if text in _example_robot_names():
        return "example-robot-data robot", text
    return None


def _check_example_is_urdf(name: str) -> None:
    """An example-robot-data robot described only in SDF cannot be loaded: say so."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - example-robot-data is a dependency
        return
    loader = ROBOTS.get(name)
    if loader is None or getattr(loader, "urdf_filename", "x"):
        return
    sdf = getattr(loader, "sdf_filename", "") or "an SDF file"
    raise UnsupportedRobot(
        f"example-robot-data robot {name!r} is described only in SDF ({sdf}), not in URDF: "
        "ftsmc_pin loads URDF robots; give a URDF robot (a robots/ folder, a .urdf path or an "
        "example-robot-data name with a URDF, e.g. ur5 or panda)"
    )


def _fixed_base_example_names() -> tuple[str, ...]:
    """The example-robot-data names whose loader has no free flyer (the ones that can load)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - example-robot-data is a dependency
        return ()
    return tuple(name for name, loader in ROBOTS.items() if not getattr(loader, "free_flyer", True))


def _local_robot_names() -> list[str]:
    names = []
    for folder in default_robots_dirs():
        if folder.is_dir():
            names += [p.name for p in folder.iterdir() if p.is_dir() and any(p.glob("*.urdf"))]
    return names


def _resolve_mesh(filename: str, urdf_dir: Path, package_dirs: Sequence[Path]) -> Path | None:
    if filename.startswith("package://"):
        relative = filename[len("package://") :]
        package, _, rest = relative.partition("/")
        for folder in package_dirs:
            for candidate in (folder / relative, folder / rest if folder.name == package else None):
                if candidate is not None and candidate.is_file():
                    return candidate
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    path = Path(filename)
    path = path if path.is_absolute() else urdf_dir / path
    return path if path.is_file() else None


def _urdf_root(urdf: Path) -> ET.Element:
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as error:
        raise UrdfError(f"{urdf}: malformed URDF (XML error: {error}); fix the file") from None
    if root.tag != "robot":
        raise UrdfError(f"{urdf}: not a URDF, the root element is <{root.tag}> instead of <robot>")
    return root


def _check_urdf(urdf: Path, package_dirs: Sequence[Path]) -> list[str]:
    """Parse the XML (clear error if malformed), check every link's and joint's data
    (``robot/urdf_data``) and resolve every mesh before Pinocchio does; return the readings."""
    root = _urdf_root(urdf)
    for link in root.findall("link"):
        check_inertial_xml(urdf, link)
    readings = check_joints_xml(urdf, root)
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if _resolve_mesh(filename, urdf.parent, package_dirs) is None:
            searched = ", ".join(str(p) for p in package_dirs)
            raise MeshNotFound(
                f"{urdf}: mesh {filename!r} not found (package folders searched: {searched}); pass "
                "package_dirs=[folder that contains the package folder] or fix the path"
            )
    return readings


def _check_model_inertias(model: pin.Model, name: str) -> None:
    """Every body of a built model has a mass >= 0 (for models not read from our URDF check)."""
    for joint_id in range(1, model.njoints):
        mass = float(model.inertias[joint_id].mass)
        if not (math.isfinite(mass) and mass >= 0.0):
            raise UrdfError(
                f"robot {name!r}: the body of joint {model.names[joint_id]!r} has mass "
                f"{mass:g} kg, which is not physical (a mass must be >= 0 kg); fix the URDF"
            )


@contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Capture what C++ code (urdfdom) writes on file descriptor 2; the lines end up in the
    yielded list when the block ends (and are not shown)."""
    lines: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable fd 2: nothing to capture
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def _urdfdom_message(lines: Sequence[str]) -> str:
    """urdfdom's error lines without the ``at line N in file.cpp`` locations."""
    kept = []
    for line in lines:
        text = line.strip()
        if not text or text.startswith("at line"):
            continue
        kept.append(text.removeprefix("Error:").strip())
    return "; ".join(kept)


def _pin_package_dirs(package_dirs: Sequence[Path]) -> list[str]:
    """Pinocchio looks for package://pkg/x at dir/pkg/x: also give each folder's parent."""
    out: list[str] = []
    for folder in package_dirs:
        for candidate in (folder, folder.parent):
            if str(candidate) not in out:
                out.append(str(candidate))
    return out


#: The models read from each robot source in this process, newest last (at most
#: `SOURCES_KEPT`): the default scenario of ``--robot`` loads its robot three times (all
#: joints, to choose the locks; with the locks; and the scenario's system), and parsing the
#: URDF and building its geometry is most of each load. A URDF file is keyed by its path,
#: size and modification time, so an edited file is read again.
_SOURCES: dict[tuple, tuple] = {}
#: Sources kept in `_SOURCES`.
SOURCES_KEPT = 8


def _read_once(key: tuple, read) -> tuple:
    """What ``read()`` returns for ``key`` (model, visual model, collision model, then
    anything else), read once per process; each call gets its own copies of the three models,
    which the loading then changes (armature, gravity, repaired inertias, locked joints)."""
    if key not in _SOURCES:
        value = read()  # an error is raised here, and nothing is kept
        while len(_SOURCES) >= SOURCES_KEPT:
            del _SOURCES[next(iter(_SOURCES))]
        _SOURCES[key] = value
    model, visual, collision, *rest = _SOURCES[key]
    return (model.copy(), visual.copy(), collision.copy(), *rest)


def _file_key(path: Path) -> tuple:
    """A file's identity for `_read_once`: its resolved path, size and modification time."""
    stat = path.stat()
    return (str(path.resolve()), stat.st_size, stat.st_mtime_ns)


def _load_urdf(
    urdf: Path, package_dirs: Sequence[Path] | None
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, tuple[Path, ...], list[str]]:
    urdf = urdf.resolve()
    if package_dirs is None:
        dirs = (urdf.parent, *urdf.parents[1:])
    else:
        dirs = tuple(Path(p).expanduser().resolve() for p in package_dirs)
        missing = [str(p) for p in dirs if not p.is_dir()]
        if missing:
            raise MeshNotFound(f"package folder(s) not found: {', '.join(missing)}")
    readings = _check_urdf(urdf, dirs)
    root = _urdf_root(urdf)
    try:
        with _stderr_captured() as parser_output:
            if axes_out_of_range(root):  # Pinocchio gets unit axes (geometry: from the file)
                normalize_axes(root)
                model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
            else:
                model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as error:
        cause = _urdfdom_message(parser_output) or _urdfdom_message(
            str(error).split("model.", 1)[-1].splitlines()
        )
        detail = f": {cause}" if cause else f": {error}"
        raise UrdfError(
            f"{urdf}: not a valid URDF model (urdfdom says{detail}); fix the file"
        ) from None
    pin_dirs = _pin_package_dirs(dirs)
    try:
        visual = pin.buildGeomFromUrdf(
            model, str(urdf), pin.GeometryType.VISUAL, package_dirs=pin_dirs
        )
        collision = pin.buildGeomFromUrdf(
            model, str(urdf), pin.GeometryType.COLLISION, package_dirs=pin_dirs
        )
    except ValueError as error:
        raise MeshNotFound(f"{urdf}: {error}; pass package_dirs=[...]") from None
    return model, visual, collision, dirs, readings


def _set_joint_value(
    model: pin.Model, q_pin: FloatArray, joint_id: int, value: float, name: str
) -> None:
    joint = model.joints[joint_id]
    kind = _joint_kind(joint)
    if kind == "continuous":
        q_pin[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
    elif joint.nq == 1:
        q_pin[joint.idx_q] = value
    else:
        raise InvalidParameter(
            "locked_configuration", {name: value}, f"joint {name!r} ({kind}) is not a 1-DoF joint"
        )


def _reduce(
    model: pin.Model,
    geometry: list[pin.GeometryModel],
    joints: Sequence[str] | None,
    lock: Sequence[str] | None,
    locked_configuration: Mapping[str, float] | None,
) -> tuple[pin.Model, list[pin.GeometryModel]]:
    names = list(model.names[1:])
    for label, given in (("joints", joints), ("lock", lock)):
        if isinstance(given, str) or (
            given is not None and not all(isinstance(j, str) for j in given)
        ):
            raise InvalidParameter(
                label, given, f"must be a list of joint names, e.g. {label}=[{names[-1]!r}]"
            )
    if locked_configuration is not None and not isinstance(locked_configuration, Mapping):
        raise InvalidParameter(
            "locked_configuration",
            locked_configuration,
            f"must be a table joint name -> value [rad or m], e.g. {{{names[-1]!r}: 0.0}}",
        )
    for given in (joints or ()), (lock or ()), (locked_configuration or {}):
        for joint in given:
            if joint not in names:
                raise JointNotFound(joint, names)
    to_lock = set(lock or ())
    if joints is not None:
        if len(set(joints)) == 0:
            raise InvalidParameter("joints", list(joints), "select at least one joint to control")
        both = to_lock & set(joints)
        if both:
            raise InvalidParameter(
                "lock", sorted(both), "these joints are both selected (joints=) and locked"
            )
        to_lock |= set(names) - set(joints)
    if locked_configuration:
        free = sorted(set(locked_configuration) - to_lock)
        if free:
            raise InvalidParameter(
                "locked_configuration",
                free,
                "these joints are not locked: their value is the state's",
            )
    if not to_lock:
        return model, geometry
    reference = pin.neutral(model)
    for joint, value in (locked_configuration or {}).items():
        number = real(f"locked_configuration[{joint!r}]", value)  # a boolean is no angle
        _set_joint_value(model, reference, model.getJointId(joint), number, joint)
    ids = sorted(model.getJointId(joint) for joint in to_lock)
    reduced, reduced_geometry = pin.buildReducedModel(model, geometry, ids, reference)
    return reduced, list(reduced_geometry)


def _refuse_mimics(coupled: Sequence[str], mimics: Mapping[str, str], name: str) -> None:
    """A ``<mimic>`` joint left controlled is refused, naming it and its leader: the
    controllers drive every joint independently, so the coupling would be lost without a
    word. A locked mimic joint is fine."""
    pairs = ", ".join(f"{j!r} mimics {mimics[j]!r}" for j in coupled)
    locks = ", ".join(repr(j) for j in coupled)
    raise UnsupportedJoint(
        f"robot {name!r}: {pairs} (<mimic> in the URDF): ftsmc_pin controls each joint "
        "independently and cannot keep a joint coupled to another; lock it ([system] "
        f"lock = [{locks}], --lock, or lock=[...])"
    )


def load_robot(
    source: str | os.PathLike[str],
    joints: Sequence[str] | None = None,
    lock: Sequence[str] | None = None,
    locked_configuration: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] | None = None,
    repair_inertia: bool = False,
    lock_mimics: bool = False,
) -> Robot:
    """Load a fixed-base robot as the nominal `Robot`.

    Args:
        source: a folder name under robots/ (or under a folder of ``$FTSMC_PIN_ROBOTS``), a path
            to a robot folder (one .urdf, or else one MJCF .xml; optionally a model.toml), a
            path to a .urdf file or to an MJCF file (root element <mujoco>), or an
            example-robot-data name ("ur5", "panda", ...). An MJCF file is compiled by MuJoCo
            and its Pinocchio model built from the compiled model and cross-checked against it
            (`ftsmc_pin.robot.mjcf`); the result is an `MjcfRobot`.
        joints: names of the joints to control (default: all); the others are locked.
        lock: names of joints to lock (default: none, except the Panda's fingers for "panda").
        locked_configuration: joint name -> value [rad or m] of locked joints (default neutral).
        package_dirs: folders searched for ``package://`` meshes (default: the URDF's folder and
            its parents).
        repair_inertia: make a link (MJCF: body) inertia that violates the triangle inequality
            physical
            (its two smallest principal moments raised just enough, ``robot/inertia``) instead
            of refusing it; each change is in ``Robot.readings``.
        lock_mimics: lock every ``<mimic>`` joint left controlled (at its neutral value;
            said in ``Robot.readings``) instead of refusing the robot (the default scenario
            of ``--robot`` does). Not with ``joints``: a selected joint is never locked.

    Raises:
        RobotNotFound: no such file, folder or robot name (valid names listed).
        UrdfError: malformed URDF or joint data (one line naming the joint and the field);
            `UnsupportedJoint` for a joint that is not 1-DoF, or a ``<mimic>`` joint left
            controlled (lock it).
        NonPhysicalInertia: a link inertia violates the triangle inequality (without
            ``repair_inertia``).
        MeshNotFound: a mesh or a package folder cannot be found.
        JointNotFound: a name in ``joints``, ``lock`` or ``locked_configuration`` is not a joint.
        ModelConfigError: a malformed model.toml.
        MjcfMismatch: an MJCF's Pinocchio model differs from MuJoCo's compilation at load
            (naming the joint), or an actuator leaves its joint 0 N·m in one direction.
    """
    text = os.fspath(source)
    path = Path(text).expanduser()
    config = _ModelConfig()
    example = None
    mjcf = False
    named = _named_robot(text)
    if named is not None:  # a bare name: a robots/ folder or an example-robot-data robot
        kind, where = named
        if path.exists():
            print(
                f"ftsmc-pin: note: robot {text!r} read as the {kind} {where}, not as "
                f"{'the folder' if path.is_dir() else 'the file'} ./{text} of the current "
                f"folder (write ./{text} for that one)",
                file=sys.stderr,
            )
        path = Path(where) if kind == "robots/ folder" else path
    if named is not None and named[0] == "example-robot-data robot":
        example, name, urdf = text, text, None
    elif path.suffix in (".urdf", ".xml") or (path.is_file() and named is None):
        if not path.is_file():
            raise RobotNotFound(text)
        urdf, name = path, path.stem
        mjcf = is_mjcf(path)
    elif path.is_dir() or (
        not path.is_absolute() and any((d / text).is_dir() for d in default_robots_dirs())
    ):
        folder = (
            path
            if path.is_dir()
            else next(d / text for d in default_robots_dirs() if (d / text).is_dir())
        )
        urdfs = sorted(folder.glob("*.urdf"))
        xmls = [p for p in sorted(folder.glob("*.xml")) if is_mjcf(p)]
        if not urdfs and len(xmls) == 1:  # a folder of one MJCF (a URDF beside it wins)
            urdfs, mjcf = xmls, True
        if len(urdfs) != 1:
            found = ", ".join(p.name for p in urdfs) or "none"
            raise UrdfError(
                f"robot folder {folder} must hold exactly one .urdf file (found: {found})"
            )
        urdf, name = urdfs[0], folder.name
        if (folder / "model.toml").is_file():
            config = _read_model_toml(folder / "model.toml")
    else:
        raise RobotNotFound(text, [*_local_robot_names(), *_fixed_base_example_names()])

    if example is not None:
        import example_robot_data

        _check_example_is_urdf(example)

        def read_example() -> tuple:
            try:
                wrapper = example_robot_data.load(example)
            except (ImportError, RuntimeError, ValueError, OSError) as error:
                raise UrdfError(
                    f"example-robot-data robot {example!r} cannot be loaded: {error}; give a "
                    "URDF robot (a robots/ folder, a .urdf path or another name)"
                ) from None
            where = Path(wrapper.urdf).resolve() if getattr(wrapper, "urdf", None) else None
            return wrapper.model, wrapper.visual_model, wrapper.collision_model, where

        model, visual, collision, urdf_path = _read_once(("example", example), read_example)
        readings = check_joints_xml(urdf_path, _urdf_root(urdf_path)) if urdf_path else []
        dirs = tuple(urdf_path.parents) if urdf_path is not None else ()
        if lock is None and joints is None:
            lock = DEFAULT_LOCKED_JOINTS.get(example)
    elif mjcf:
        built = load_mjcf_model(urdf.resolve(), repair_inertia)
        model, visual, collision = built.model, pin.GeometryModel(), pin.GeometryModel()
        readings, dirs, urdf_path = built.readings, (), None
    else:
        dirs_key = None if package_dirs is None else tuple(os.fspath(d) for d in package_dirs)
        model, visual, collision, dirs, readings = _read_once(
            ("urdf", *_file_key(urdf), dirs_key), lambda: _load_urdf(urdf, package_dirs)
        )
        readings = list(readings)
        urdf_path = urdf.resolve()

    full_names = list(model.names[1:])
    if config.armature is not None:
        armature = config.armature
        if not isinstance(armature, Mapping):
            if len(armature) != model.nv:
                raise ModelConfigError(
                    f"model.toml armature has {len(armature)} values but {name!r} has {model.nv} "
                    f"joints ({', '.join(full_names)})"
                )
            armature = dict(zip(full_names, armature, strict=True))
        for joint, value in armature.items():
            if joint not in full_names:
                raise JointNotFound(joint, full_names)
            model.armature[model.joints[model.getJointId(joint)].idx_v] = value
    if config.gravity is not None:
        model.gravity = pin.Motion(np.array([*config.gravity, 0.0, 0.0, 0.0]))

    _check_model_inertias(model, name)
    try:
        link_inertias = built.link_inertias if mjcf else _link_inertias(model)
    except RuntimeError as error:  # Pinocchio refuses a non-physical inertia
        raise UrdfError(
            f"robot {name!r}: a link inertia is not physical ({error}); fix the URDF"
        ) from None
    repairs: list[InertiaRepair] = built.repairs if mjcf else []
    if repair_inertia and not mjcf:  # an MJCF's: MuJoCo's balanceinertia (robot/mjcf)
        repairs = _repair_inertias(model, link_inertias)
        if repairs:
            link_inertias = _link_inertias(model)
    _check_urdf_inertias(link_inertias, name)
    mimics = mimic_joints_xml(_urdf_root(urdf_path)) if urdf_path is not None else {}
    full = model
    model, (visual_r, collision_r) = _reduce(
        full, [visual, collision], joints, lock, locked_configuration
    )
    coupled = [j for j in model.names[1:] if j in mimics]
    if coupled and lock_mimics and joints is None:
        lock = [*(lock or ()), *coupled]
        model, (visual_r, collision_r) = _reduce(
            full, [visual, collision], joints, lock, locked_configuration
        )
        readings = [
            *readings,
            f"URDF reading: mimic joint(s) {', '.join(coupled)} locked (coupled to "
            f"{', '.join(sorted({mimics[j] for j in coupled}))} by <mimic>, which independent "
            "joint control cannot keep)",
        ]
    elif coupled:
        _refuse_mimics(coupled, mimics, name)
    visual, collision = visual_r, collision_r
    perturbations, default = config.perturbations, config.default_perturbation
    if mjcf:
        check_actuators(built, urdf, model.names[1:])
        perturbations, default, lines = mjcf_friction(
            built, model.names[1:], perturbations, default
        )
        readings = [*readings, *lines]
    kind = MjcfRobot if mjcf else Robot
    extra = {"mjcf_path": urdf.resolve(), "mjcf_joint_names": tuple(full.names[1:])} if mjcf else {}
    return kind(
        model,
        visual,
        collision,
        name=name,
        urdf_path=urdf_path,
        package_dirs=dirs,
        end_effector_frame=config.end_effector_frame,
        perturbations=perturbations,
        default_perturbation=default,
        link_inertias=link_inertias,
        readings=(*readings, *(r.line() for r in repairs)),
        inertia_repairs=tuple(repairs),
        **extra,
    )
