"""Watch closed-loop runs in the browser with meshcat: live, or as a self-contained HTML file.

Scene layout (one scene per run, whatever the number of controllers):

* one *actor* per controller, placed side by side along +y (spacing 0.7 m for a planar arm,
  2.2 × the robot's reach otherwise); each actor stands on a **colored base plate** and carries
  a **billboard label** (a sprite that always faces the camera) with the controller's name in
  the same color;
* the desired motion y_des(t) is a translucent **ghost** of the same robot (same geometry, the
  actor's color at opacity 0.3);
* the end-effector paths, actual (actor color) and desired (light grey), are drawn as line
  segments;
* camera: a side view looking along +y for planar robots (35° oblique when several actors stand
  side by side, so they do not hide each other), a 3/4 view for spatial robots (UR5, Panda).

The pendulum of Example 1 has no URDF: :class:`PendulumBody` draws it as a box cart and a 1 m
pole (a cylinder and a bob) rotating about the cart's top by the angle x1 from the upright
(positive x1 tilts the pole towards +x).

Scene tree: ``/meshcat/ftsmc/<label>/{plate,label,robot,ghost,trace_actual,trace_desired}``;
under ``robot`` and ``ghost`` one group per Pinocchio joint (``joints/<joint name>``, placed at
``data.oMi``) holding that joint's visual geometries at their fixed placements. Only the joint
groups move, which keeps the exported animation small.

The web server of meshcat 0.3.2 listens on every interface; :class:`MeshcatViewer` therefore
starts its own meshcat server process bound to loopback (``127.0.0.1`` by default) on free
ports, and stops it on :meth:`MeshcatViewer.close`, on leaving its ``with`` block and at exit.
Every failure raises :class:`~ftsmc_pin.errors.ViewerError` with a message that says how to
fix it; nothing here catches an error to carry on silently, and nothing here writes or deletes
result files (the CLI saves results before any viewer starts).
"""

from __future__ import annotations

import atexit
import base64
import colorsys
import io
import math
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
import webbrowser
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import meshcat
import meshcat.geometry as mg
import numpy as np
import umsgpack
import zmq
from meshcat.animation import Animation

from .errors import ViewerError
from .interfaces import FloatArray

if TYPE_CHECKING:
    from .result import Result

__all__ = [
    "CameraPreset",
    "MeshcatViewer",
    "PendulumBody",
    "RobotBody",
    "Scene",
    "build_scene",
    "export_animation",
    "play",
    "record_html",
    "show",
    "view_robot",
    "watch_live",
]

#: Opacity of the ghost that shows the desired motion.
GHOST_OPACITY = 0.3
#: Color of the desired end-effector path (RGB in [0, 1]).
DESIRED_TRACE_RGB = (0.85, 0.85, 0.85)
#: Actor colors (RGB in [0, 1]), in controller order (matplotlib's tab10).
ACTOR_COLORS = (
    (0.12, 0.47, 0.71),
    (1.00, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
)
#: Vertical field of view of meshcat's default camera [deg].
_CAMERA_FOV_DEG = 75.0
#: Seconds to wait for a meshcat server to start or to answer.
DEFAULT_TIMEOUT = 5.0
_ROOT = "ftsmc"


# --------------------------------------------------------------------------------------------
# Server and connection
# --------------------------------------------------------------------------------------------

#: Runs meshcat's ZMQ/websocket bridge with its web port bound to one address (meshcat 0.3.2
#: itself binds the web port on every interface). Arguments: host zmq_port web_port.
_SERVER_SCRIPT = r"""
import sys
from meshcat.servers.zmqserver import ZMQWebSocketBridge

host, zmq_port, web_port = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])

class LoopbackBridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen
        def listen_on_host(port, **kwargs):
            return listen(port, address=self.host, **kwargs)
        app.listen = listen_on_host
        return app

try:
    bridge = LoopbackBridge(zmq_url="tcp://%s:%d" % (host, zmq_port), host=host, port=web_port)
except OSError as exc:
    print("error=web port %d: %s" % (web_port, exc), flush=True)
    sys.exit(3)
except Exception as exc:
    print("error=zmq port %d: %s" % (zmq_port, exc), flush=True)
    sys.exit(3)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
bridge.run()
"""


def _free_port(host: str) -> int:
    """A TCP port that is free on ``host`` right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def _check_port_free(host: str, port: int, what: str) -> None:
    """Raise :class:`ViewerError` if ``host:port`` cannot be bound."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise ViewerError(
                f"{what} port {port} on {host} is busy ({exc.strerror}): choose another port, "
                f"or leave it unset to use a free one"
            ) from exc


class _TimedWindow(meshcat.visualizer.ViewerWindow):
    """meshcat's client window, but every request times out instead of blocking forever."""

    def __init__(self, zmq_url: str, web_url: str | None, timeout: float) -> None:
        # meshcat.visualizer.ViewerWindow.__init__ would block on an unreachable server.
        self.server_proc = None
        self.zmq_url = zmq_url
        self._timeout_ms = max(1, int(timeout * 1000))
        self.connect_zmq()
        if web_url is None:
            try:
                web_url = self.request_web_url()
            except zmq.Again as exc:
                self.zmq_socket.close(linger=0)
                raise ViewerError(
                    f"no meshcat server answered at {zmq_url} within {timeout:g} s: start one "
                    f"(`meshcat-server`) and pass the zmq_url it prints, or pass no zmq_url to "
                    f"let ftsmc-pin start its own"
                ) from exc
            # meshcat reconnects after asking for the URL (its server's receive callback
            # misbehaves otherwise), and so do we.
            self.zmq_socket.close(linger=0)
            self.connect_zmq()
        self.web_url = web_url

    def connect_zmq(self) -> None:
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self.zmq_socket.connect(self.zmq_url)

    def send(self, command: object) -> None:
        try:
            super().send(command)
        except zmq.Again as exc:
            raise ViewerError(
                f"the meshcat server at {self.zmq_url} stopped answering (no reply within "
                f"{self._timeout_ms / 1000:g} s); restart the viewer"
            ) from exc

    def get_scene(self) -> str:
        try:
            return super().get_scene()
        except zmq.Again as exc:
            raise ViewerError(f"the meshcat server at {self.zmq_url} did not send its scene") from exc

    def close(self) -> None:
        self.zmq_socket.close(linger=0)


class MeshcatViewer:
    """A meshcat server on loopback (or a connection to a running one) and its client.

    Args:
        zmq_url: URL of a running meshcat server (``tcp://127.0.0.1:6000``); ``None`` starts a
            server of our own, bound to ``host``.
        host: address our server binds, zmq and web ports alike (loopback by default).
        open_browser: open the web page in the default browser once ready.
        zmq_port, web_port: ports for our server; ``None`` = a free port. A given port that is
            busy raises :class:`ViewerError`.
        timeout: how long to wait for the server to start or to answer a request [s].

    Attributes:
        url: the web page to open.
        zmq_url: the server's command socket.
        visualizer: the :class:`meshcat.Visualizer` client.
    """

    def __init__(
        self,
        zmq_url: str | None = None,
        host: str = "127.0.0.1",
        open_browser: bool = False,
        zmq_port: int | None = None,
        web_port: int | None = None,
        timeout: float = DEFAULT_TIMEOUT,
    ) -> None:
        if timeout <= 0:
            raise ViewerError(f"timeout = {timeout!r} s must be > 0")
        self._process: subprocess.Popen[bytes] | None = None
        self._log_path: Path | None = None
        self._closed = False
        web_url: str | None = None
        if zmq_url is None:
            zmq_url, web_url = self._start_server(host, zmq_port, web_port, timeout)
        elif not re.match(r"^(tcp|ipc)://", zmq_url):
            raise ViewerError(
                f"zmq_url {zmq_url!r} is not a zmq address: write it as tcp://HOST:PORT "
                f"(what `meshcat-server` prints)"
            )
        atexit.register(self.close)
        try:
            self._window = _TimedWindow(zmq_url, web_url, timeout)
        except BaseException:
            self.close()
            raise
        self.zmq_url = zmq_url
        self.url = self._window.web_url
        self.visualizer = meshcat.Visualizer(window=self._window)
        if open_browser:
            webbrowser.open(self.url, new=2)

    def _start_server(
        self, host: str, zmq_port: int | None, web_port: int | None, timeout: float
    ) -> tuple[str, str]:
        if zmq_port is not None:
            _check_port_free(host, zmq_port, "zmq")
        if web_port is not None:
            _check_port_free(host, web_port, "web")
        fd, log_name = tempfile.mkstemp(prefix="ftsmc-meshcat-", suffix=".log")
        self._log_path = Path(log_name)
        zp = zmq_port if zmq_port is not None else _free_port(host)
        wp = web_port if web_port is not None else _free_port(host)
        with os.fdopen(fd, "wb") as log:
            self._process = subprocess.Popen(
                [sys.executable, "-u", "-c", _SERVER_SCRIPT, host, str(zp), str(wp)],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        deadline = time.monotonic() + max(timeout, 10.0)  # Python + tornado import: a few s
        while time.monotonic() < deadline:
            text = self._log_path.read_text(errors="replace")
            web = re.search(r"^web_url=(\S+)$", text, re.M)
            if web:
                return f"tcp://{host}:{zp}", web.group(1)
            if self._process.poll() is not None:
                self._process = None
                error = re.search(r"^error=(.*)$", text, re.M)
                if error and "in use" in error.group(1).lower():
                    raise ViewerError(
                        f"the meshcat server could not bind {host}: {error.group(1)}; the port "
                        f"is busy, choose another one or leave it unset"
                    )
                raise ViewerError(
                    f"the meshcat server could not start on {host} (zmq port {zp}, web port "
                    f"{wp}); its output:\n{text.strip()}"
                )
            time.sleep(0.05)
        self.close()
        raise ViewerError(
            f"the meshcat server did not report ready within {max(timeout, 10.0):g} s; "
            f"its output so far:\n{text.strip()}"
        )

    @property
    def owns_server(self) -> bool:
        """Whether this viewer started (and will stop) its meshcat server."""
        return self._process is not None

    def static_html(self) -> str:
        """The server's current scene as a self-contained HTML page (meshcat's own export)."""
        return self._window.get_scene()

    def wait_for_browser(self) -> None:
        """Block until a browser has opened :attr:`url` (Ctrl-C to give up)."""
        self._window.zmq_socket.setsockopt(zmq.RCVTIMEO, -1)
        try:
            self._window.wait()
        finally:
            self._window.zmq_socket.setsockopt(zmq.RCVTIMEO, self._window._timeout_ms)

    def close(self) -> None:
        """Disconnect, and stop the server if this viewer started it. Idempotent."""
        if self._closed:
            return
        self._closed = True
        window = getattr(self, "_window", None)
        if window is not None:
            window.close()
        if self._process is not None:
            self._process.terminate()
            try:
                self._process.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None
        if self._log_path is not None:
            self._log_path.unlink(missing_ok=True)
            self._log_path = None
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatViewer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class _SceneRecorder:
    """Stands in for meshcat's ViewerWindow: keeps the commands and writes them as HTML.

    It keeps the scene with the semantics of meshcat's server (a later ``set_object`` replaces
    an object and drops its properties, the last ``set_transform`` wins), so the page it writes
    is what a browser connected to a server would show, without starting one. Floats are
    packed in single precision to keep the file small.
    """

    def __init__(self) -> None:
        self._nodes: dict[str, dict] = {}
        self._animation: bytes | None = None

    def send(self, command: object) -> None:
        data = command.lower()
        packed = umsgpack.packb(data, force_float_precision="single")
        kind = data["type"]
        if kind == "set_animation":
            self._animation = packed
            return
        path = data["path"]
        if kind == "delete":
            for key in [k for k in self._nodes if k == path or k.startswith(path + "/")]:
                del self._nodes[key]
            return
        node = self._nodes.setdefault(path, {"object": None, "properties": [], "transform": None})
        if kind == "set_object":
            node["object"] = packed
            node["properties"] = []
        elif kind == "set_property":
            node["properties"].append(packed)
        elif kind == "set_transform":
            node["transform"] = packed
        else:
            raise ViewerError(f"cannot record the meshcat command {kind!r} in an HTML file")

    def paths(self) -> list[str]:
        """Paths of the recorded scene nodes."""
        return list(self._nodes)

    def commands(self) -> list[bytes]:
        """The packed commands, in the order a server would replay them."""
        out: list[bytes] = []
        for node in self._nodes.values():
            if node["object"] is not None:
                out.append(node["object"])
            out.extend(node["properties"])
            if node["transform"] is not None:
                out.append(node["transform"])
        if self._animation is not None:
            out.append(self._animation)
        return out

    def html(self, title: str = "ftsmc_pin") -> str:
        """A self-contained page: three.js/meshcat inline, the scene, a seek hook.

        Opening ``animation.html#t=2.5`` pauses the animation at t = 2.5 s (for screenshots).
        Commands are decoded and applied synchronously, in order.
        """
        main_js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()
        blobs = ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in self.commands())
        return (
            "<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>"
            + title
            + "</title>\n<style>body{margin:0}#meshcat-pane{width:100vw;height:100vh;"
            "overflow:hidden}</style></head>\n<body>\n<div id=\"meshcat-pane\"></div>\n<script>\n"
            + main_js
            + "\n</script>\n<script>\n"
            'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            "var ftsmcCommands = [\n"
            + blobs
            + "];\n"
            "ftsmcCommands.forEach(function (s) {\n"
            "  var b = atob(s), a = new Uint8Array(b.length);\n"
            "  for (var i = 0; i < b.length; i++) a[i] = b.charCodeAt(i);\n"
            "  viewer.handle_command_bytearray(a);\n"
            "});\n"
            "var ftsmcSeek = /[#?&]t=([0-9.eE+-]+)/.exec(location.hash || location.search);\n"
            "if (ftsmcSeek && viewer.animator.actions.length > 0) {\n"
            "  viewer.animator.pause();\n"
            "  viewer.animator.seek(parseFloat(ftsmcSeek[1]));\n"
            "}\n"
            "</script>\n</body>\n</html>\n"
        )


# --------------------------------------------------------------------------------------------
# Bodies: what an actor draws
# --------------------------------------------------------------------------------------------


class RobotLike(Protocol):
    """What the viewer needs of :class:`ftsmc_pin.robot.Robot`."""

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


class RobotBody(_Body):
    """A Pinocchio robot: visual geometries (collision ones if it has none), one group per joint.

    Geometry is loaded with :class:`pinocchio.visualize.MeshcatVisualizer` (meshes, primitives,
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
        self._ee_id = self.model.getFrameId(robot.end_effector_frame)
        if self._ee_id >= self.model.nframes:
            raise ViewerError(f"end-effector frame {robot.end_effector_frame!r} not in the model")
        self._joint_paths = {j: f"joints/{self.model.names[j]}" for j in range(self.model.njoints)}
        q0 = robot.configuration(np.asarray(robot.neutral(), dtype=float))
        pin.computeJointJacobians(self.model, self.data, q0)
        jac = np.asarray(self.data.J)
        # planar in x–z: only ω_y and v_x, v_z appear in the joint motion subspaces.
        self.planar = bool(
            np.allclose(jac[[1, 3, 5], :], 0.0, atol=1e-9) if jac.size else False
        )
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
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        loader = MeshcatVisualizer(self.model, None, self.geometry)
        loader.initViewer(viewer=vis)
        for obj in self.geometry.geometryObjects:
            group = self._joint_paths[obj.parentJoint]
            loader.viewerVisualGroupName = group
            loader.loadViewerGeometryObject(
                obj, pin.GeometryType.VISUAL, None if rgba is None else np.asarray(rgba)
            )
            node = vis[f"{group}/{obj.name}"]
            node.set_transform(obj.placement.homogeneous @ np.diag([*obj.meshScale, 1.0]))
            if rgba is not None:
                # meshes (.dae) keep their own materials; this recolors every child mesh.
                node.set_property("color", [float(c) for c in rgba])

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
