"""The scene of a set of runs: one actor per controller side by side, ghosts of the desired
motion, end-effector traces, labels and a camera framing them; and the frames the runs give it."""

from __future__ import annotations

import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import meshcat
import meshcat.geometry as mg
import numpy as np
from meshcat.animation import Animation

from ..errors import ViewerError
from ..interfaces import FloatArray
from .bodies import RobotLike, _as_body, _Body, _rgba_int, _translation
from .style import (
    _CAMERA_FOV_DEG,
    _ROOT,
    ACTOR_COLORS,
    CAMERA_ASPECT,
    DESIRED_TRACE_RGB,
    GHOST_OPACITY,
    LABEL_HEIGHT_FRACTION,
)

if TYPE_CHECKING:
    from ..result import Result


@dataclass(frozen=True)
class CameraPreset:
    """A camera looking at ``target`` from ``eye`` (world frame, z up) [m]."""

    target: tuple[float, float, float]
    eye: tuple[float, float, float]

    @staticmethod
    def framing(
        center: FloatArray, radius: float, azimuth_deg: float, elevation_deg: float
    ) -> CameraPreset:
        """A camera at the distance that fits a sphere of ``radius`` [m] about ``center``.

        azimuth 0° looks along +y (camera on the −y side); positive azimuths move the camera
        towards +x; elevation is above the horizontal.
        """
        half_fov = math.radians(_CAMERA_FOV_DEG) / 2
        distance = radius / math.tan(half_fov)  # the sphere fills the view's height
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        direction = np.array(
            [math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el)]
        )
        eye = np.asarray(center, dtype=float) + distance * direction
        return CameraPreset(tuple(map(float, center)), tuple(map(float, eye)))

    @staticmethod
    def fit_box(
        lower: FloatArray,
        upper: FloatArray,
        azimuth_deg: float,
        elevation_deg: float,
        aspect: float = CAMERA_ASPECT,
        margin: float = 1.08,
    ) -> CameraPreset:
        """A camera looking at the box [lower, upper] [m] from a direction, as close as it can
        be with every corner in view (see `fit_points`)."""
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        return CameraPreset.fit_points(corners, azimuth_deg, elevation_deg, aspect, margin)

    @staticmethod
    def fit_points(
        points: FloatArray,
        azimuth_deg: float,
        elevation_deg: float,
        aspect: float = CAMERA_ASPECT,
        margin: float = 1.08,
    ) -> CameraPreset:
        """A camera looking at the middle of ``points`` (N, 3) [m] from a direction, as close
        as it can be with every point in view (a window of width/height ``aspect``, meshcat's
        75° vertical field of view), its distance times ``margin``.

        azimuth 0° looks along +y (camera on the −y side); positive azimuths move the camera
        towards +x; elevation is above the horizontal.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            raise ViewerError("the camera has nothing to frame (no finite point)")
        center = (pts.min(axis=0) + pts.max(axis=0)) / 2
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        back = np.array([math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el)])
        right = np.cross(-back, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, -back)
        tan_half = math.tan(math.radians(_CAMERA_FOV_DEG) / 2)
        rel = pts - center
        needed = rel @ back + np.maximum(
            np.abs(rel @ up) / tan_half, np.abs(rel @ right) / (tan_half * aspect)
        )
        distance = max(margin * float(needed.max()), 0.3)
        eye = center + distance * back
        return CameraPreset(tuple(map(float, center)), tuple(map(float, eye)))


def _label_png(text: str, rgb: Sequence[float]) -> tuple[bytes, float]:
    """A PNG of ``text`` on a translucent dark card, and its aspect ratio (width / height)."""
    from PIL import Image, ImageDraw, ImageFont

    try:
        font = ImageFont.load_default(size=48)
    except TypeError:  # Pillow < 10.1 has only the small bitmap font
        font = ImageFont.load_default()
    left, top, right, bottom = font.getbbox(text)
    pad = 16
    width, height = right - left + 2 * pad, bottom - top + 2 * pad
    image = Image.new("RGBA", (width, height), (20, 20, 30, 170))
    draw = ImageDraw.Draw(image)
    draw.text((pad - left, pad - top), text, font=font, fill=tuple(int(255 * c) for c in rgb))
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue(), width / height


class _SpriteMaterial(mg.GenericMaterial):
    _type = "SpriteMaterial"


class _Sprite(mg.Object):
    """A camera-facing quad (three.js Sprite); meshcat 0.3.2 has no text object."""

    _type = "Sprite"


def _safe_label(label: str, used: set[str]) -> str:
    name = re.sub(r"[^A-Za-z0-9_.+-]+", "_", label).strip("_") or "actor"
    base, k = name, 2
    while name in used:
        name, k = f"{base}_{k}", k + 1
    used.add(name)
    return name


def _polyline_segments(points: FloatArray) -> FloatArray:
    """Vertices (3, 2(N−1)) of the segments joining consecutive points (N, 3)."""
    pts = np.asarray(points, dtype=np.float32)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 2:
        pts = np.vstack([pts, pts]) if len(pts) else np.zeros((2, 3), np.float32)
    return np.repeat(pts, 2, axis=0)[1:-1].T.copy()


class Scene:
    """Actors (one per controller) placed side by side, their ghosts and traces.

    Built by `build_scene`; works on a live viewer or on an HTML recorder alike.

    Attributes:
        labels: controller names, in actor order.
        paths: meshcat node name of each actor (under ``/meshcat/ftsmc``).
        offsets: position of each actor's base [m], (n, 3).
        body: what each actor draws.
        camera: the camera preset used.
    """

    def __init__(
        self,
        vis: meshcat.Visualizer,
        body: _Body,
        labels: Sequence[str],
        ghosts: bool,
        bounds: tuple[FloatArray, FloatArray] | None = None,
        points: FloatArray | None = None,
    ) -> None:
        if not labels:
            raise ViewerError("a scene needs at least one actor (label, robot)")
        self.vis = vis
        self.body = body
        self.labels = tuple(labels)
        used: set[str] = set()
        self.paths = tuple(_safe_label(label, used) for label in self.labels)
        self.ghosts = ghosts
        n = len(self.labels)
        if bounds is None:
            r = body.reach
            lo, hi = np.array([-r, -0.2, -0.2 * r]), np.array([r, 0.2, r])
        else:
            lo, hi = (np.asarray(b, dtype=float) for b in bounds)
        self.plate = 0.5 if body.planar else 0.35 * body.reach
        half = self.plate / 2  # the base plate is part of what the camera frames
        lo = np.minimum(lo, [-half, -half, body.base_bottom])
        hi = np.maximum(hi, [half, half, 0.0])
        if body.planar:
            # the motion is in the x-z plane: actors side by side along x, seen exactly from
            # the side (looking along +y), so that none hides another
            width = max(float(hi[0] - lo[0]), self.plate)
            step = np.array([width + 0.25 * body.reach, 0.0, 0.0])
            azimuth, elevation = 0.0, 0.0
        else:
            # spatial robots stand along +y; one is seen in 3/4 view, a row from its +x side
            step = np.array([0.0, 2.2 * body.reach, 0.0])
            azimuth, elevation = (50.0, 25.0) if n == 1 else (75.0, 25.0)
        self.offsets = np.array([k * step for k in range(n)])
        az = math.radians(azimuth)
        #: horizontal unit vector from an actor's base towards the camera
        self._towards_camera = np.array([math.sin(az), -math.cos(az), 0.0])
        # frame the row, then size the labels to the view and frame again with them
        if points is None:  # the box of one actor, repeated along the row
            corners = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
        else:  # the points each actor reaches, and its base plate
            plate = [[x, y, body.base_bottom] for x in (-half, half) for y in (-half, half)]
            corners = np.vstack([np.asarray(points, dtype=float).reshape(-1, 3), plate])
        cloud = np.vstack([corners + offset for offset in self.offsets])
        first = CameraPreset.fit_points(cloud, azimuth, elevation)
        view_height = (
            2.0
            * math.tan(math.radians(_CAMERA_FOV_DEG) / 2)
            * float(np.linalg.norm(np.subtract(first.eye, first.target)))
        )
        self.label_height = LABEL_HEIGHT_FRACTION * view_height
        self.label_position = np.array(
            [*(0.5 * self.plate * self._towards_camera[:2]), body.base_bottom - self.label_height]
        )
        label_lo = self.label_position - [0.0, 0.0, 0.8 * self.label_height]
        self.camera = CameraPreset.fit_points(
            np.vstack([cloud, label_lo + self.offsets]), azimuth, elevation
        )
        self._build()

    def _actor(self, k: int) -> meshcat.Visualizer:
        return self.vis[f"{_ROOT}/{self.paths[k]}"]

    def _build(self) -> None:
        vis = self.vis
        target = np.asarray(self.camera.target)
        eye = np.asarray(self.camera.eye) - target
        # meshcat 0.3.2's orbit controls always look at the world origin: move the scene so
        # that the target is there, and the grid with it.
        vis[_ROOT].set_transform(_translation(-target))
        vis["/Grid"].set_transform(_translation([0.0, 0.0, self.body.base_bottom - target[2]]))
        vis["/Axes"].set_property("visible", False)
        vis["/Cameras/default"].set_transform(np.eye(4))
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )
        for k, label in enumerate(self.labels):
            rgb = ACTOR_COLORS[k % len(ACTOR_COLORS)]
            actor = self._actor(k)
            actor.set_transform(_translation(self.offsets[k]))
            plate = self.plate
            actor["plate"].set_object(
                mg.Box([plate, plate, 0.01]), mg.MeshPhongMaterial(color=_rgba_int(rgb))
            )
            actor["plate"].set_transform(_translation([0.0, 0.0, self.body.base_bottom - 0.006]))
            png, aspect = _label_png(label, rgb)
            texture = mg.ImageTexture(mg.PngImage(png))
            actor["label"].set_object(
                _Sprite(
                    mg.Box([1, 1, 1]),
                    _SpriteMaterial(map=texture, transparent=True, depthTest=False),
                )
            )
            height = self.label_height
            scale = np.diag([height * aspect, height, 1.0, 1.0])
            # under its own robot, on the camera's side of its base plate
            actor["label"].set_transform(_translation(self.label_position) @ scale)
            self.body.load(actor["robot"], None)
            if self.ghosts:
                self.body.load(actor["ghost"], (*rgb, GHOST_OPACITY))

    def set_traces(self, k: int, actual: FloatArray | None, desired: FloatArray | None) -> None:
        """Draw actor k's end-effector paths [m], (N, 3) each, in the actor's frame."""
        actor = self._actor(k)
        rgb = ACTOR_COLORS[k % len(ACTOR_COLORS)]
        for name, points, color in (
            ("trace_desired", desired, DESIRED_TRACE_RGB),
            ("trace_actual", actual, rgb),
        ):
            if points is None:
                continue
            actor[name].set_object(
                mg.LineSegments(
                    mg.PointsGeometry(_polyline_segments(points)),
                    mg.LineBasicMaterial(color=_rgba_int(color), linewidth=2),
                )
            )

    def display(self, k: int, q: FloatArray, q_des: FloatArray | None = None) -> None:
        """Place actor k at joint coordinates q [rad] (and its ghost at q_des) now."""
        actor = self._actor(k)
        for path, transform in self.body.poses(q).items():
            actor[f"robot/{path}"].set_transform(transform)
        if self.ghosts and q_des is not None:
            for path, transform in self.body.poses(q_des).items():
                actor[f"ghost/{path}"].set_transform(transform)

    def animation(
        self, fps: float, q: Sequence[FloatArray], q_des: Sequence[FloatArray | None]
    ) -> Animation:
        """A meshcat animation: frame i of actor k is q[k][i] (and its ghost q_des[k][i])."""
        animation = Animation(default_framerate=fps)
        for k in range(len(self.labels)):
            for part, samples in (("robot", q[k]), ("ghost", q_des[k])):
                if samples is None or (part == "ghost" and not self.ghosts):
                    continue
                for i, qi in enumerate(samples):
                    with animation.at_frame(self._actor(k)[part], i) as frame:
                        for path, transform in self.body.poses(qi).items():
                            frame[path].set_transform(transform)
        return animation


def build_scene(
    vis: meshcat.Visualizer,
    actors: Sequence[tuple[str, RobotLike | _Body | None]],
    ghosts: bool = True,
    bounds: tuple[FloatArray, FloatArray] | None = None,
) -> Scene:
    """Build the scene for ``actors`` = [(label, robot)], one robot per controller.

    All actors must share one robot (``None`` = the pendulum of Example 1). ``bounds`` =
    (lower, upper) corners [m] of the box one actor moves in, in its base frame, which the
    camera frames (default: a box of the robot's reach). Returns the
    `Scene`, whose `Scene.display` moves an actor.
    """
    if not actors:
        raise ViewerError("build_scene needs at least one (label, robot) actor")
    robots = {id(robot) for _, robot in actors}
    if len(robots) != 1:
        raise ViewerError("all actors of a scene must show the same robot (one per controller)")
    body = _as_body(actors[0][1])
    return Scene(vis, body, [label for label, _ in actors], ghosts, bounds)


def _check_results(results: Sequence[Result], body: _Body) -> None:
    if not results:
        raise ViewerError("no result to show: pass at least one Result")
    for result in results:
        if result.q.shape[1] != body.nv or result.q_des.shape[1] != body.nv:
            raise ViewerError(
                f"result {result.controller!r} has {result.q.shape[1]} joints but the robot "
                f"{body.name!r} has {body.nv}: show it with the robot it was run on"
            )
        if result.n_samples == 0:
            raise ViewerError(f"result {result.controller!r} has no sample to show")


def _resample(t: FloatArray, x: FloatArray, times: FloatArray) -> FloatArray:
    """x (N, nv) sampled at t, linearly interpolated at ``times``; held past the last finite."""
    finite = np.all(np.isfinite(x), axis=1)
    if not finite.any():
        return np.full((len(times), x.shape[1]), np.nan)
    last = int(np.nonzero(finite)[0][-1]) + 1
    t, x = np.asarray(t[:last], float), np.asarray(x[:last], float)
    keep = finite[:last]
    t, x = t[keep], x[keep]
    return np.column_stack([np.interp(times, t, x[:, j]) for j in range(x.shape[1])])


def _frames(
    results: Sequence[Result], fps: float
) -> tuple[FloatArray, list[FloatArray], list[FloatArray]]:
    """Common frame times [s] and each result's q, q_des [rad] at them."""
    if not (fps > 0 and math.isfinite(fps)):
        raise ViewerError(f"fps = {fps!r} must be a positive frame rate [1/s]")
    t0 = min(float(r.t[0]) for r in results)
    t1 = max(float(r.t[-1]) for r in results)
    # frame i at t0 + i / fps; the last frame is at or past t1 and holds the last sample
    times = t0 + np.arange(int(math.ceil((t1 - t0) * fps - 1e-9)) + 1) / fps
    qs = [_resample(r.t, r.q, times) for r in results]
    qds = [_resample(r.t, r.q_des, times) for r in results]
    for r, q in zip(results, qs, strict=True):
        if not np.isfinite(q).all():
            raise ViewerError(f"result {r.controller!r} has no finite joint position to show")
    return times, qs, qds


def _tips(body: _Body, samples: FloatArray) -> FloatArray:
    return np.array([body.tip(q) if np.isfinite(q).all() else np.full(3, np.nan) for q in samples])


def _labels(results: Sequence[Result]) -> list[str]:
    return [r.controller or f"run {k + 1}" for k, r in enumerate(results)]


def _result_scene(
    vis: meshcat.Visualizer, results: Sequence[Result], body: _Body, tips: Sequence[FloatArray]
) -> Scene:
    """The scene of ``results``, framed on the space the robot sweeps: the end-effector paths
    ``tips`` [m] and the joint origins along the runs (200 samples each), plus a margin of
    8 % of the reach for the links' thickness."""
    joints = []
    for result in results:
        finite = result.q[np.all(np.isfinite(result.q), axis=1)]
        for q in finite[:: max(1, len(finite) // 200)]:
            joints += [np.asarray(pose)[:3, 3] for pose in body.poses(q).values()]
    points = np.vstack([np.zeros((1, 3)), *tips, *(np.array(joints).reshape(-1, 3),)])
    points = points[np.all(np.isfinite(points), axis=1)]
    margin = 0.08 * max(body.reach, 0.5)
    bounds = (points.min(axis=0) - margin, points.max(axis=0) + margin)
    cube = margin * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    padded = (points[:, None, :] + cube[None, :, :]).reshape(-1, 3)
    return Scene(vis, body, _labels(results), ghosts=True, bounds=bounds, points=padded)
