"""Bodies: what an actor draws. A robot (its Pinocchio visual model, one group per joint)
or the pendulum of Example 1 (a cart and a pole), placed from a configuration."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import meshcat
import meshcat.geometry as mg
import numpy as np
import umsgpack

from ..errors import ViewerError
from ..interfaces import FloatArray

if TYPE_CHECKING:
    pass


class RobotLike(Protocol):
    """What the viewer needs of [`ftsmc_pin.robot.Robot`][ftsmc_pin.robot.Robot]."""

    name: str
    nv: int
    model: object
    visual_model: object
    collision_model: object
    end_effector_frame: str

    def configuration(self, q: FloatArray) -> FloatArray: ...

    def neutral(self) -> FloatArray: ...


def _rgba_int(rgb: Sequence[float]) -> int:
    return int(rgb[0] * 255) * 256**2 + int(rgb[1] * 255) * 256 + int(rgb[2] * 255)


def _translation(xyz: Sequence[float]) -> FloatArray:
    transform = np.eye(4)
    transform[:3, 3] = xyz
    return transform


class _Body:
    """Geometry of one actor: nodes to load once, poses of its moving groups per sample."""

    name: str
    nv: int
    #: whether all motion is in the x–z plane (side camera).
    planar: bool
    #: a bound on the distance from the base of any point of the body [m].
    reach: float
    #: height of the bottom of the base [m] (the plate goes just below).
    base_bottom: float

    def load(self, vis: meshcat.Visualizer, rgba: Sequence[float] | None) -> None:
        """Create the body's nodes under ``vis``; ``rgba`` overrides the colors (ghost)."""
        raise NotImplementedError

    def poses(self, q: FloatArray) -> dict[str, FloatArray]:
        """Rigid transforms (4×4) of the moving groups (paths relative to the body) at q."""
        raise NotImplementedError

    def tip(self, q: FloatArray) -> FloatArray:
        """End-effector (or bob) position [m], (3,), in the body's frame."""
        raise NotImplementedError


#: Mesh file formats meshcat's browser code parses.
_MESH_FORMATS = {".dae": "dae", ".obj": "obj", ".stl": "stl"}


def _mesh_file(obj: object) -> Path | None:
    """The mesh file of a Pinocchio geometry object, if it is drawn from one."""
    path = Path(getattr(obj, "meshPath", "") or "")
    return path if path.suffix.lower() in _MESH_FORMATS and path.is_file() else None


class _MeshFileGeometry(mg.Geometry):
    """A mesh file (.dae, .obj, .stl) parsed in the browser into one geometry.

    Unlike meshcat's ``_meshfile_object`` it takes the material of the Mesh it belongs to.
    """

    def __init__(self, path: Path, data: str | umsgpack.Ext | None = None) -> None:
        super().__init__()
        self.format = _MESH_FORMATS[path.suffix.lower()]
        if data is None:
            try:
                if self.format == "stl":  # binary or ASCII: the browser's STLLoader decides
                    data = umsgpack.Ext(mg.threejs_type(np.uint8)[1], path.read_bytes())
                else:
                    data = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise ViewerError(f"cannot read the mesh {path}: {exc}") from exc
        self.data = data

    def lower(self, object_data: object) -> dict:
        return {
            "type": "_meshfile_geometry",
            "uuid": self.uuid,
            "format": self.format,
            "data": self.data,
        }


class RobotBody(_Body):
    """A Pinocchio robot: visual geometries (collision ones if it has none), one group per joint.

    Geometry is loaded with `pinocchio.visualize.MeshcatVisualizer` (meshes, primitives,
    materials), each geometry under its parent joint's group at its fixed placement.
    """

    def __init__(self, robot: RobotLike) -> None:
        import pinocchio as pin

        self.robot = robot
        self.name = robot.name
        self.nv = int(robot.nv)
        self.model = robot.model
        self.data = self.model.createData()
        geometry = robot.visual_model
        if geometry is None or len(geometry.geometryObjects) == 0:
            geometry = robot.collision_model
        if geometry is None or len(geometry.geometryObjects) == 0:
            raise ViewerError(
                f"robot {robot.name!r} has no visual or collision geometry to draw: add "
                f"<visual> elements to its URDF"
            )
        self.geometry = geometry
        self._mesh_data: dict[Path, str | umsgpack.Ext] = {}
        self._ee_id = self.model.getFrameId(robot.end_effector_frame)
        if self._ee_id >= self.model.nframes:
            raise ViewerError(f"end-effector frame {robot.end_effector_frame!r} not in the model")
        self._joint_paths = {j: f"joints/{self.model.names[j]}" for j in range(self.model.njoints)}
        q0 = robot.configuration(np.asarray(robot.neutral(), dtype=float))
        pin.computeJointJacobians(self.model, self.data, q0)
        jac = np.asarray(self.data.J)
        # planar in x–z: only ω_y and v_x, v_z appear in the joint motion subspaces.
        self.planar = bool(np.allclose(jac[[1, 3, 5], :], 0.0, atol=1e-9) if jac.size else False)
        reach = sum(
            float(np.linalg.norm(self.model.jointPlacements[j].translation))
            for j in range(1, self.model.njoints)
        )
        reach += float(np.linalg.norm(self.model.frames[self._ee_id].placement.translation))
        self.reach = max(reach, 0.3)
        bottom = 0.0
        for obj in geometry.geometryObjects:
            if obj.parentJoint == 0:
                z = float(obj.placement.translation[2])
                half = getattr(obj.geometry, "halfSide", None)
                if half is not None:
                    z -= float(half[2])
                bottom = min(bottom, z)
        self.base_bottom = bottom

    def load(self, vis: meshcat.Visualizer, rgba: Sequence[float] | None) -> None:
        """Load every geometry; with ``rgba`` (the ghost) all in that one translucent color.

        Mesh files of a ghost are sent as plain geometries with our material: meshcat cannot
        override the materials of a .dae object, and its ``color`` property throws on meshes
        with several materials (UR5, Panda), which stopped the rest of the scene loading.
        """
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        loader = MeshcatVisualizer(self.model, None, self.geometry)
        loader.initViewer(viewer=vis)
        for obj in self.geometry.geometryObjects:
            group = self._joint_paths[obj.parentJoint]
            node = vis[f"{group}/{obj.name}"]
            mesh_file = _mesh_file(obj) if rgba is not None else None
            if mesh_file is not None:
                material = mg.MeshPhongMaterial(
                    color=_rgba_int(rgba), opacity=float(rgba[3]), transparent=True
                )
                node.set_object(mg.Mesh(self._mesh_geometry(mesh_file), material))
            else:
                loader.viewerVisualGroupName = group
                loader.loadViewerGeometryObject(
                    obj, pin.GeometryType.VISUAL, None if rgba is None else np.asarray(rgba)
                )
            node.set_transform(obj.placement.homogeneous @ np.diag([*obj.meshScale, 1.0]))

    def _mesh_geometry(self, path: Path) -> _MeshFileGeometry:
        """A new geometry (own uuid) of the mesh file, read once per body."""
        if path not in self._mesh_data:
            self._mesh_data[path] = _MeshFileGeometry(path).data
        return _MeshFileGeometry(path, self._mesh_data[path])

    def poses(self, q: FloatArray) -> dict[str, FloatArray]:
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, self.robot.configuration(q))
        return {
            self._joint_paths[j]: self.data.oMi[j].homogeneous for j in range(1, self.model.njoints)
        }

    def tip(self, q: FloatArray) -> FloatArray:
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, self.robot.configuration(q))
        pin.updateFramePlacement(self.model, self.data, self._ee_id)
        return np.array(self.data.oMf[self._ee_id].translation)


class _RotatedCylinder(mg.Cylinder):
    """meshcat's cylinder runs along y; this one runs along z (as in URDF and Pinocchio)."""

    def intrinsic_transform(self) -> FloatArray:
        return np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


class PendulumBody(_Body):
    """The inverted pendulum of Example 1, drawn as a cart and a pole.

    The state is the single angle x1 [rad] from the upright; the cart does not move (the
    paper reduces the cart–pole to its angle). The pole (length 2 × 0.5 m, Example 1's
    half-length) rotates about the top of the cart about +y: its tip is at
    pivot + l (sin x1, 0, cos x1).
    """

    #: pole length [m] (Example 1: half-length 0.5 m).
    POLE_LENGTH = 1.0
    #: cart size (x, y, z) [m].
    CART_SIZE = (0.4, 0.25, 0.15)

    def __init__(self) -> None:
        self.name = "pendulum"
        self.nv = 1
        self.planar = True
        self.reach = self.POLE_LENGTH + self.CART_SIZE[2]
        self.base_bottom = 0.0
        self._pivot = np.array([0.0, 0.0, self.CART_SIZE[2]])

    def load(self, vis: meshcat.Visualizer, rgba: Sequence[float] | None) -> None:
        def material(rgb: Sequence[float]) -> mg.MeshPhongMaterial:
            if rgba is None:
                return mg.MeshPhongMaterial(color=_rgba_int(rgb))
            return mg.MeshPhongMaterial(color=_rgba_int(rgba), opacity=float(rgba[3]))

        if rgba is None:  # the ghost shows the desired pole only
            cart = vis["cart"]
            cart.set_object(mg.Box(self.CART_SIZE), material((0.35, 0.35, 0.38)))
            cart.set_transform(_translation([0.0, 0.0, self.CART_SIZE[2] / 2]))
            for side in (-1, 1):
                wheel = vis[f"wheel_{'left' if side < 0 else 'right'}"]
                wheel.set_object(mg.Cylinder(0.27, 0.04), material((0.1, 0.1, 0.1)))
                wheel.set_transform(_translation([0.12 * side, 0.0, 0.0]))
        vis["pole/rod"].set_object(
            _RotatedCylinder(self.POLE_LENGTH, 0.02), material((0.20, 0.45, 0.80))
        )
        vis["pole/rod"].set_transform(_translation([0.0, 0.0, self.POLE_LENGTH / 2]))
        vis["pole/bob"].set_object(mg.Sphere(0.06), material((0.15, 0.15, 0.15)))
        vis["pole/bob"].set_transform(_translation([0.0, 0.0, self.POLE_LENGTH]))

    def poses(self, q: FloatArray) -> dict[str, FloatArray]:
        angle = float(np.asarray(q).reshape(-1)[0])
        c, s = math.cos(angle), math.sin(angle)
        transform = np.eye(4)
        transform[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]  # R_y(x1)
        transform[:3, 3] = self._pivot
        return {"pole": transform}

    def tip(self, q: FloatArray) -> FloatArray:
        angle = float(np.asarray(q).reshape(-1)[0])
        return self._pivot + self.POLE_LENGTH * np.array([math.sin(angle), 0.0, math.cos(angle)])


def _as_body(robot: RobotLike | _Body | None) -> _Body:
    if robot is None:
        return PendulumBody()
    if isinstance(robot, _Body):
        return robot
    return RobotBody(robot)
