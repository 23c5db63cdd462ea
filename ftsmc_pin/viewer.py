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
  side by side, so they do not hide each other), a 3/4 view for one spatial robot (UR5, Panda)
  and a view of the row from its +x side (azimuth 75°) for several.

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
import errno
import gzip
import io
import json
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
from html import escape as html_escape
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
#: Width / height of the window the camera framing assumes (wider windows only add margin).
CAMERA_ASPECT = 4.0 / 3.0
#: Height of an actor's label, as a fraction of the view's height.
LABEL_HEIGHT_FRACTION = 0.045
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
        try:
            sock.bind((host, 0))
        except OSError as exc:
            raise ViewerError(
                f"the meshcat server could not start: cannot bind {host!r} ({exc}); give an "
                f"address of this machine, e.g. host='127.0.0.1'"
            ) from exc
        return int(sock.getsockname()[1])


def _check_port_free(host: str, port: int, what: str) -> None:
    """Raise :class:`ViewerError` if ``host:port`` cannot be bound."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE:
                raise ViewerError(
                    f"the meshcat server could not start: cannot bind {host}:{port} ({exc})"
                ) from exc
            raise ViewerError(
                f"{what} port {port} on {host} is busy ({exc.strerror}): choose another port, "
                f"or leave it unset to use a free one"
            ) from exc


#: Slice in which a blocking wait on the meshcat server polls its socket [ms].
_POLL_MS = 100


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
            raise ViewerError(
                f"the meshcat server at {self.zmq_url} did not send its scene"
            ) from exc

    def wait(self) -> str:
        """Block until a browser has connected. The reply is polled in short slices, not
        awaited in one blocking receive: a SIGTERM or SIGINT that the kernel delivers to
        another thread of the process (BLAS, progress bars) does not interrupt a blocking
        receive of the main thread, whose Python handler would then never run."""
        self.zmq_socket.send(b"wait")
        while not self.zmq_socket.poll(_POLL_MS):
            pass  # Python runs pending signal handlers between the slices
        return self.zmq_socket.recv().decode("utf-8")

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
        self._window.wait()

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


#: Strings and byte strings at least this long inside a recorded command (mesh files, texture
#: images, vertex buffers) are stored once per page however many actors and ghosts use them.
_SHARED_MIN_BYTES = 4096


def _large_payloads(value: object, out: list[bytes]) -> list[bytes]:
    """The long str / bytes / array payloads of a lowered command, in msgpack packing order."""
    if isinstance(value, dict):
        for item in value.values():  # umsgpack packs a dict in items() order
            _large_payloads(item, out)
    elif isinstance(value, (list, tuple)):
        for item in value:
            _large_payloads(item, out)
    elif isinstance(value, str):
        if len(value) >= _SHARED_MIN_BYTES:
            out.append(value.encode("utf-8"))
    elif isinstance(value, (bytes, bytearray)):
        if len(value) >= _SHARED_MIN_BYTES:
            out.append(bytes(value))
    elif isinstance(value, umsgpack.Ext):
        if len(value.data) >= _SHARED_MIN_BYTES:
            out.append(bytes(value.data))
    return out


def _split_packed(packed: bytes, payloads: Sequence[bytes]) -> list[bytes]:
    """``packed`` cut around the raw bytes of each payload: [head, payload, between, ...].

    msgpack stores str, bin and ext payloads verbatim after a length header, so each payload
    is a contiguous slice of the packed command; pieces at odd indices are the payloads.
    """
    pieces: list[bytes] = []
    pos = 0
    for payload in payloads:
        at = packed.find(payload, pos)
        if at < 0:  # not verbatim (cannot happen with umsgpack): keep it inline
            continue
        pieces += [packed[pos:at], payload]
        pos = at + len(payload)
    pieces.append(packed[pos:])
    return pieces


class _SceneRecorder:
    """Stands in for meshcat's ViewerWindow: keeps the commands and writes them as HTML.

    It keeps the scene with the semantics of meshcat's server (a later ``set_object`` replaces
    an object and drops its properties, the last ``set_transform`` wins), so the page it writes
    is what a browser connected to a server would show, without starting one. Floats are
    packed in single precision, each long payload (a mesh file: every actor and ghost loads
    the same ones) is stored once, and everything is gzip-compressed, to keep the file small.
    """

    def __init__(self) -> None:
        self._nodes: dict[str, dict] = {}
        self._animation: list[bytes] | None = None

    def send(self, command: object) -> None:
        data = command.lower()
        packed = umsgpack.packb(data, force_float_precision="single")
        pieces = _split_packed(packed, _large_payloads(data, []))
        kind = data["type"]
        if kind == "set_animation":
            self._animation = pieces
            return
        path = data["path"]
        if kind == "delete":
            for key in [k for k in self._nodes if k == path or k.startswith(path + "/")]:
                del self._nodes[key]
            return
        node = self._nodes.setdefault(path, {"object": None, "properties": [], "transform": None})
        if kind == "set_object":
            node["object"] = pieces
            node["properties"] = []
        elif kind == "set_property":
            node["properties"].append(pieces)
        elif kind == "set_transform":
            node["transform"] = pieces
        else:
            raise ViewerError(f"cannot record the meshcat command {kind!r} in an HTML file")

    def paths(self) -> list[str]:
        """Paths of the recorded scene nodes."""
        return list(self._nodes)

    def _pieces(self) -> list[list[bytes]]:
        out: list[list[bytes]] = []
        for node in self._nodes.values():
            if node["object"] is not None:
                out.append(node["object"])
            out.extend(node["properties"])
            if node["transform"] is not None:
                out.append(node["transform"])
        if self._animation is not None:
            out.append(self._animation)
        return out

    def commands(self) -> list[bytes]:
        """The packed commands, in the order a server would replay them."""
        return [b"".join(pieces) for pieces in self._pieces()]

    def packed_page_data(self) -> tuple[list[bytes], list[list[tuple[int, int, int]]]]:
        """(blobs, commands): blob 0 holds the small pieces end to end, blobs 1… the distinct
        long payloads; command i is the concatenation of its (blob, offset, length) slices."""
        inline = bytearray()
        shared: dict[bytes, int] = {}
        blobs: list[bytes] = [b""]
        commands: list[list[tuple[int, int, int]]] = []
        for pieces in self._pieces():
            refs = []
            for i, piece in enumerate(pieces):
                if i % 2:  # a long payload
                    if piece not in shared:
                        shared[piece] = len(blobs)
                        blobs.append(piece)
                    refs.append((shared[piece], 0, len(piece)))
                elif piece:
                    refs.append((0, len(inline), len(piece)))
                    inline += piece
            commands.append(refs)
        blobs[0] = bytes(inline)
        return blobs, commands

    def html(self, title: str = "ftsmc_pin", time_offset: float | None = None) -> str:
        """A self-contained page: three.js/meshcat inline, the scene, a seek hook.

        The scene travels as gzip-compressed blobs (base64) that the page inflates with the
        browser's ``DecompressionStream`` (Chrome/Edge 80+, Firefox 113+, Safari 16.4+), then
        applies the commands in order. Opening ``animation.html#t=2.5`` pauses the animation at
        t = 2.5 s (for screenshots). Once loaded, ``window.ftsmcReady`` is true and
        ``<body data-ftsmc>`` is "ready", or "error" with the error shown on the page (a command
        that throws does not stop the others).

        With ``time_offset`` [s] (the run's time at the animation's first frame) the page shows
        a time readout ``t = 2.50 s`` at its top left (``<div id="ftsmc-time">``), redrawn at
        every animation frame, while playing, after a seek and on opening with ``#t=``.
        """
        main_js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()
        blobs, commands = self.packed_page_data()
        blob_text = ",\n".join(
            '"' + base64.b64encode(gzip.compress(b, 6, mtime=0)).decode("ascii") + '"'
            for b in blobs
        )
        return (
            "<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>"
            + html_escape(title)
            + "</title>\n<style>body{margin:0}#meshcat-pane{width:100vw;height:100vh;"
            "overflow:hidden}#ftsmc-error{position:fixed;top:1em;left:1em;color:#b00;"
            "font:16px sans-serif}#ftsmc-time{position:fixed;top:0.5em;left:0.5em;"
            "padding:0.15em 0.5em;background:rgba(20,20,30,0.65);color:#fff;"
            "font:bold 20px monospace;border-radius:4px}</style></head>\n<body>\n"
            '<div id="meshcat-pane"></div>\n'
            + ("" if time_offset is None else '<div id="ftsmc-time">t = ? s</div>\n')
            + "<script>\n"
            + main_js
            + "\n</script>\n<script>\n"
            'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            "var ftsmcBlobs = [\n" + blob_text + "\n];\n"
            "var ftsmcCommands = " + json.dumps(commands, separators=(",", ":")) + ";\n"
            "window.ftsmcReady = false;\n"
            + (
                ""
                if time_offset is None
                else "var ftsmcT0 = " + repr(float(time_offset)) + ";\n"
                "function ftsmcClock() {\n"
                '  var div = document.getElementById("ftsmc-time"), t = 0;\n'
                "  viewer.animator.actions.forEach(function (a) { t = Math.max(t, a.time); });\n"
                '  var text = "t = " + (ftsmcT0 + t).toFixed(2) + " s";\n'
                "  if (div.textContent !== text) div.textContent = text;\n"
                "}\n"
                "function ftsmcTick() { ftsmcClock(); requestAnimationFrame(ftsmcTick); }\n"
            )
            + "function ftsmcBytes(s) {\n"
            "  var b = atob(s), a = new Uint8Array(b.length);\n"
            "  for (var i = 0; i < b.length; i++) a[i] = b.charCodeAt(i);\n"
            "  return a;\n"
            "}\n"
            "function ftsmcInflate(s) {\n"
            "  var stream = new Blob([ftsmcBytes(s)]).stream()\n"
            '    .pipeThrough(new DecompressionStream("gzip"));\n'
            "  return new Response(stream).arrayBuffer().then(function (b) {\n"
            "    return new Uint8Array(b); });\n"
            "}\n"
            "function ftsmcLoad(blobs) {\n"
            "  var failed = [];\n"
            "  ftsmcCommands.forEach(function (refs, k) {\n"
            "    var n = 0, at = 0;\n"
            "    refs.forEach(function (r) { n += r[2]; });\n"
            "    var a = new Uint8Array(n);\n"
            "    refs.forEach(function (r) {\n"
            "      a.set(blobs[r[0]].subarray(r[1], r[1] + r[2]), at); at += r[2]; });\n"
            "    try { viewer.handle_command_bytearray(a); }\n"
            '    catch (e) { failed.push("command " + k + ": " + e); }\n'
            "  });\n"
            "  if (failed.length > 0) {\n"
            '    ftsmcFail(failed.length + " scene command(s) failed, e.g. " + failed[0]);\n'
            "  }\n"
            "  var ftsmcSeek = /[#?&]t=([0-9.eE+-]+)/.exec(location.hash || location.search);\n"
            "  if (ftsmcSeek && viewer.animator.actions.length > 0) {\n"
            "    viewer.animator.pause();\n"
            "    viewer.animator.seek(parseFloat(ftsmcSeek[1])"
            + ("" if time_offset is None else " - ftsmcT0")
            + ");\n"
            "  }\n"
            + ("" if time_offset is None else "  ftsmcClock(); ftsmcTick();\n")
            + "  window.ftsmcReady = true;\n"
            '  if (!document.body.dataset.ftsmc) document.body.dataset.ftsmc = "ready";\n'
            "}\n"
            "function ftsmcFail(message) {\n"
            '  var div = document.createElement("div");\n'
            '  div.id = "ftsmc-error"; div.textContent = message;\n'
            '  document.body.appendChild(div); document.body.dataset.ftsmc = "error";\n'
            "}\n"
            'if (typeof DecompressionStream === "undefined") {\n'
            '  ftsmcFail("This animation needs a browser with DecompressionStream "\n'
            '    + "(Chrome/Edge 80+, Firefox 113+, Safari 16.4+).");\n'
            "} else {\n"
            "  Promise.all(ftsmcBlobs.map(ftsmcInflate)).then(ftsmcLoad).catch(function (e) {\n"
            '    ftsmcFail("Cannot load the animation: " + e); });\n'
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


# --------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------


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
        be with every corner in view (see :meth:`fit_points`)."""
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

    Built by :func:`build_scene`; works on a live viewer or on an HTML recorder alike.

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
    :class:`Scene`, whose :meth:`Scene.display` moves an actor.
    """
    if not actors:
        raise ViewerError("build_scene needs at least one (label, robot) actor")
    robots = {id(robot) for _, robot in actors}
    if len(robots) != 1:
        raise ViewerError("all actors of a scene must show the same robot (one per controller)")
    body = _as_body(actors[0][1])
    return Scene(vis, body, [label for label, _ in actors], ghosts, bounds)


# --------------------------------------------------------------------------------------------
# Results → frames
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# What the CLI calls
# --------------------------------------------------------------------------------------------


def play(
    viewer: MeshcatViewer,
    results: Sequence[Result],
    robot: RobotLike | None,
    speed: float = 1.0,
    fps: float = 30.0,
) -> Scene:
    """Build the scene in ``viewer`` and play the runs live at ``speed`` × real time.

    Args:
        viewer: an open :class:`MeshcatViewer`.
        results: one result per controller, all of the same robot.
        robot: the robot they ran on (``None``: the pendulum of Example 1).
        speed: playback rate (2 = twice real time); > 0.
        fps: frames sent per second of wall time [1/s].

    The desired end-effector path is drawn at once, the actual one grows as the run plays.
    Returns the scene (left showing the last frame).
    """
    if not (speed > 0 and math.isfinite(speed)):
        raise ViewerError(f"speed = {speed!r} must be > 0 (1 = real time)")
    body = _as_body(robot)
    _check_results(results, body)
    times, qs, qds = _frames(results, fps / speed)
    tips = [_tips(body, q) for q in qs]
    tips_des = [_tips(body, qd) for qd in qds]
    scene = _result_scene(viewer.visualizer, results, body, tips + tips_des)
    for k, tip_des in enumerate(tips_des):
        scene.set_traces(k, None, tip_des)
    start = time.monotonic()
    trace_every = max(1, int(round(0.25 * fps)))
    for i, t in enumerate(times):
        delay = start + (t - times[0]) / speed - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for k in range(len(results)):
            scene.display(k, qs[k][i], qds[k][i])
            if i % trace_every == 0 or i == len(times) - 1:
                scene.set_traces(k, tips[k][: i + 1], None)
    return scene


def record_html(
    results: Sequence[Result],
    robot: RobotLike | None,
    path: str | Path,
    fps: float = 25.0,
) -> Path:
    """Write a self-contained HTML animation of the runs (no server, works offline).

    The runs are resampled at ``fps`` [1/s] (linear interpolation of q and q_des), which keeps
    the file small; the end-effector paths are drawn from the full-rate samples. The page plays
    once on opening; ``animation.html#t=2.5`` opens it paused at t = 2.5 s. Returns the path.
    """
    body = _as_body(robot)
    _check_results(results, body)
    times, qs, qds = _frames(results, fps)
    recorder = _SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    paths = []
    for result in results:
        step = max(1, len(result.t) // 2000)  # ≤ 2000 points per path
        paths.append((_tips(body, result.q[::step]), _tips(body, result.q_des[::step])))
    scene = _result_scene(vis, results, body, [p for pair in paths for p in pair])
    for k, (actual, desired) in enumerate(paths):
        scene.set_traces(k, actual, desired)
        scene.display(k, qs[k][0], qds[k][0])
    vis.set_animation(scene.animation(fps, qs, qds), play=True, repetitions=1)
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            recorder.html(title=f"ftsmc_pin: {body.name}", time_offset=float(times[0])),
            encoding="utf-8",
        )
    except OSError as exc:
        raise ViewerError(f"cannot write the animation to {path}: {exc.strerror}") from exc
    return path


def show(
    viewer: MeshcatViewer | meshcat.Visualizer, robot: RobotLike, q: FloatArray | None = None
) -> Scene:
    """Show ``robot`` at joint coordinates ``q`` [rad] (default: neutral) in ``viewer``."""
    vis = viewer.visualizer if isinstance(viewer, MeshcatViewer) else viewer
    body = _as_body(robot)
    q = np.asarray(robot.neutral() if q is None else q, dtype=float)
    if q.shape != (body.nv,):
        raise ViewerError(f"q has shape {q.shape}, the robot {body.name!r} needs ({body.nv},)")
    scene = Scene(vis, body, [body.name], ghosts=False)
    scene.display(0, q)
    return scene


def export_animation(
    results: Sequence[Result],
    robot: RobotLike | None,
    path: str | Path,
    fps: float = 25.0,
    kind: str = "robot",
) -> Path:
    """CLI entry: write ``path`` (an ``animation.html``); ``kind="pendulum"`` for Example 1."""
    if kind not in ("robot", "pendulum"):
        raise ViewerError(f"kind = {kind!r}: use 'robot' or 'pendulum'")
    if kind == "robot" and robot is None:
        raise ViewerError("export_animation(kind='robot') needs the robot the runs were made on")
    return record_html(results, None if kind == "pendulum" else robot, path, fps)


def watch_live(
    results: Sequence[Result],
    robot: RobotLike | None,
    speed: float = 1.0,
    zmq_url: str | None = None,
    open_browser: bool = False,
    wait_for_browser: bool = True,
    hold: bool = True,
    kind: str = "robot",
    viewer: MeshcatViewer | None = None,
) -> Scene:
    """CLI entry of ``run --meshcat``: start (or connect to) a viewer, print its URL, play.

    Args:
        results: one result per controller (saved beforehand: nothing here writes files).
        robot: the robot they ran on; ignored for ``kind="pendulum"`` (Example 1).
        speed: playback rate (1 = real time) [-].
        zmq_url: a running meshcat server to use instead of starting one on loopback.
        open_browser: open the page in the default browser.
        wait_for_browser: start playing once a page is connected (prints that it waits; a
            browser that connects later would miss the start).
        hold: after playback keep the server up until Ctrl-C.
        kind: "robot" or "pendulum".
        viewer: an open viewer to play in (left open); by default one is started for the
            call and stopped on return (tests pass their own to inspect the scene).

    Returns the scene (showing the last frame).
    """
    if kind not in ("robot", "pendulum"):
        raise ViewerError(f"kind = {kind!r}: use 'robot' or 'pendulum'")
    if kind == "robot" and robot is None:
        raise ViewerError("watch_live(kind='robot') needs the robot the runs were made on")
    if not (speed > 0 and math.isfinite(speed)):
        raise ViewerError(f"speed = {speed!r} must be > 0 (1 = real time)")
    body_robot = None if kind == "pendulum" else robot
    own = viewer is None
    view = MeshcatViewer(zmq_url=zmq_url, open_browser=open_browser) if own else viewer
    try:
        print(f"meshcat viewer: {view.url}", flush=True)
        if wait_for_browser:
            print(
                "waiting for a browser to open that page (Ctrl-C to stop)...",
                flush=True,
            )
            view.wait_for_browser()
        duration = max(float(r.t[-1] - r.t[0]) for r in results) if results else 0.0
        print(f"playing {duration:g} s at {speed:g}x real time", flush=True)
        scene = play(view, results, body_robot, speed=speed)
        if hold:
            _hold()
    finally:
        if own:
            view.close()
    return scene


def view_robot(
    source_robot: str | RobotLike,
    zmq_url: str | None = None,
    block: bool = True,
    open_browser: bool = False,
) -> MeshcatViewer | None:
    """CLI entry of ``ftsmc-pin view SOURCE``: show a robot at its neutral configuration.

    ``source_robot`` is a robot source (for :func:`ftsmc_pin.robot.load_robot`) or a Robot.
    With ``block`` it prints the URL and waits for Ctrl-C, then stops the server; otherwise it
    returns the open viewer (close it).
    """
    if isinstance(source_robot, str):
        from .robot import load_robot

        robot = load_robot(source_robot)
    else:
        robot = source_robot
    viewer = MeshcatViewer(zmq_url=zmq_url, open_browser=open_browser)
    try:
        show(viewer, robot)
        print(f"meshcat viewer: {viewer.url}", flush=True)
        if not block:
            return viewer
        _hold()
    except BaseException:
        viewer.close()
        raise
    viewer.close()
    return None


def _hold() -> None:
    print("press Ctrl-C to stop the viewer", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


def actor_color(k: int) -> tuple[float, float, float]:
    """RGB [0, 1] of actor k (the plate, label, ghost and actual trace of controller k)."""
    return ACTOR_COLORS[k % len(ACTOR_COLORS)]
