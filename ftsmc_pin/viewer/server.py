"""The meshcat server process of a viewer, bound to loopback, and its client connection.

The web server of meshcat 0.3.2 listens on every interface; `MeshcatViewer` therefore
starts its own meshcat server process bound to one address (``127.0.0.1`` by default) on free
ports, and stops it on `MeshcatViewer.close`, on leaving its ``with`` block and at exit.
Every request times out instead of blocking forever, and a blocking wait polls, so SIGINT and
SIGTERM always end it.
"""

from __future__ import annotations

import atexit
import errno
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
import webbrowser
from pathlib import Path
from typing import TYPE_CHECKING

import meshcat
import zmq

from ..errors import ViewerError
from .style import DEFAULT_TIMEOUT

if TYPE_CHECKING:
    pass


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
    """Raise [`ViewerError`][ftsmc_pin.errors.ViewerError] if ``host:port`` cannot be bound."""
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
            busy raises [`ViewerError`][ftsmc_pin.errors.ViewerError].
        timeout: how long to wait for the server to start or to answer a request [s].

    Attributes:
        url: the web page to open.
        zmq_url: the server's command socket.
        visualizer: the `meshcat.Visualizer` client.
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
        """Block until a browser has opened `url` (Ctrl-C to give up)."""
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
