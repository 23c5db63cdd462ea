"""Tests of ftsmc_pin.viewer: loopback meshcat server, scene contents, HTML export in Chromium."""

from __future__ import annotations

import base64
import re
import socket
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

sys.path.insert(0, str(Path(__file__).parent))

from browser import chromium_path, screenshot  # noqa: E402

from ftsmc_pin import viewer  # noqa: E402
from ftsmc_pin.errors import ViewerError  # noqa: E402
from ftsmc_pin.result import Result  # noqa: E402
from ftsmc_pin.robot import load_robot  # noqa: E402

needs_chromium = pytest.mark.skipif(
    chromium_path() is None, reason="no /usr/bin/chromium (apt-get install -y chromium)"
)


def fake_result(name: str, duration: float, nv: int = 2, dt: float = 0.01) -> Result:
    """A small run: q_des a slow sinusoid, q converging to it from 0.3 rad away."""
    t = np.arange(0.0, duration + dt / 2, dt)
    q_des = np.column_stack([0.8 * np.sin(0.5 * t + k) for k in range(nv)])
    q = q_des + 0.3 * np.exp(-t)[:, None]
    zero = np.zeros_like(q)
    return Result(
        t=t, q=q, v=zero, q_des=q_des, v_des=zero, a_des=zero, tau=zero, tau_cmd=zero,
        tau_d=zero, a=zero, s=zero, d_hat=zero, d_true=zero, obs_error=zero,
        controller=name, dt=dt,
    )  # fmt: skip


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link_arm")


def decode_commands(html: str) -> list[dict]:
    """The meshcat commands (msgpack, base64) embedded in an exported page."""
    blobs = re.findall(r'base64,([A-Za-z0-9+/=]{16,})"', html)  # meshcat's own export
    blobs += re.findall(r'^"([A-Za-z0-9+/=]{16,})",?$', html, re.M)  # ours
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) with a socket listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:
                found.add(address)
    return found


def joint_pose(robot, q: np.ndarray, joint: str) -> np.ndarray:
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.configuration(q))
    return data.oMi[robot.model.getJointId(joint)].homogeneous


def test_server_on_loopback_holds_robot_scene_and_final_pose(arm):
    """Played live, the server's scene has every visual geometry node and the last joint poses."""
    result = fake_result("FTSMC", duration=0.5)
    with viewer.MeshcatViewer() as view:
        assert view.url.startswith("http://127.0.0.1:")
        web_port = int(re.search(r":(\d+)/", view.url).group(1))
        # the web port is bound to loopback only (meshcat's own server binds every interface)
        assert listening_addresses(web_port) == {"0100007F"}
        viewer.play(view, [result], arm, speed=20.0)
        commands = decode_commands(view.static_html())
        process = view._process
    assert process.poll() is not None, "the server must be stopped on leaving the with block"
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for obj in arm.visual_model.geometryObjects:
        joint = arm.model.names[obj.parentJoint]
        for part in ("robot", "ghost"):
            assert f"/meshcat/ftsmc/FTSMC/{part}/joints/{joint}/{obj.name}" in objects
    assert "/meshcat/ftsmc/FTSMC/trace_actual" in objects
    transforms = {c["path"]: c["matrix"] for c in commands if c["type"] == "set_transform"}
    for part, q in (("robot", result.q[-1]), ("ghost", result.q_des[-1])):
        sent = np.array(transforms[f"/meshcat/ftsmc/FTSMC/{part}/joints/joint2"]).reshape(4, 4).T
        # 1e-9: the matrix travels as float64 through msgpack, only the sin/cos rounding differs
        np.testing.assert_allclose(sent, joint_pose(arm, q, "joint2"), atol=1e-9)


def test_unreachable_server_raises_and_keeps_saved_results(tmp_path):
    """A zmq_url with no server behind gives ViewerError after the timeout; results stay."""
    saved = fake_result("FTSMC", duration=0.2).save(tmp_path / "ftsmc.npz")
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]  # free: nothing listens there once the socket closes
    with pytest.raises(ViewerError, match=r"no meshcat server answered at tcp://127\.0\.0\.1"):
        viewer.MeshcatViewer(zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.5)
    assert saved.is_file()
    np.testing.assert_array_equal(Result.load(saved).q, fake_result("FTSMC", 0.2).q)


@pytest.mark.parametrize("which", ["web_port", "zmq_port"])
def test_busy_port_raises_port_busy(which, tmp_path):
    """Asking for a port that another socket holds gives a 'busy' ViewerError."""
    saved = fake_result("SMC", duration=0.2).save(tmp_path / "smc.npz")
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(ViewerError, match=rf"port {port} on 127\.0\.0\.1 is busy"):
            viewer.MeshcatViewer(**{which: port})
    assert saved.is_file()


def test_server_that_cannot_bind_its_host_raises():
    """A host that is not an address of this machine gives 'could not start' (no traffic sent)."""
    with pytest.raises(ViewerError, match="could not start"):
        viewer.MeshcatViewer(host="203.0.113.7")  # TEST-NET-3: never local


def test_exported_animation_is_small_self_contained_and_ends_at_last_sample(arm, tmp_path):
    """20 s, 2 controllers at 25 fps: < 3 MB, no external script, 501 keys ending at q(T)."""
    results = [fake_result("FTSMC+FVECDO", 20.0, dt=0.001), fake_result("SMC", 20.0, dt=0.001)]
    path = viewer.export_animation(results, arm, tmp_path / "animation.html", fps=25)
    html = path.read_text()
    assert path.stat().st_size < 3e6  # measured 1.5 MB; three.js alone is 0.85 MB
    assert "<script src" not in html
    commands = decode_commands(html)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    clip = clips["/meshcat/ftsmc/SMC/robot/joints/joint2"]
    position = next(t for t in clip["tracks"] if t["name"] == ".position")
    assert len(position["keys"]) == 20 * 25 + 1
    last = joint_pose(arm, results[1].q[-1], "joint2")[:3, 3]
    # 1e-6: keys are packed in single precision (relative 6e-8 on values of order 1 m)
    np.testing.assert_allclose(position["keys"][-1]["value"], last, atol=1e-6)
    assert position["keys"][-1]["time"] == 500  # frames; the clip's fps turns them into 20 s
    assert clip["fps"] == 25


def test_pendulum_tip_is_pole_length_along_the_angle():
    """The bob sits at pivot + l (sin x1, 0, cos x1): up at 0, along +x at π/2."""
    body = viewer.PendulumBody()
    pivot = np.array([0.0, 0.0, body.CART_SIZE[2]])
    np.testing.assert_allclose(body.tip(np.array([0.0])), pivot + [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(body.tip(np.array([np.pi / 2])), pivot + [1.0, 0.0, 0.0], atol=1e-15)


def test_result_of_another_robot_is_refused(arm, tmp_path):
    """A 3-joint result on the 2-joint arm gives a ViewerError naming both sizes."""
    with pytest.raises(ViewerError, match="has 3 joints but the robot 'two_link_arm' has 2"):
        viewer.record_html([fake_result("x", 1.0, nv=3)], arm, tmp_path / "a.html")


def changed_pixels(a: Path, b: Path) -> np.ndarray:
    from PIL import Image

    first = np.asarray(Image.open(a).convert("RGB"), dtype=int)
    second = np.asarray(Image.open(b).convert("RGB"), dtype=int)
    return np.abs(first - second).sum(axis=2) > 30  # 30/765: above antialiasing noise


def hidden_robot_copy(html: Path, out: Path) -> Path:
    """The same page with the robots and ghosts made invisible (the background reference)."""
    text = html.read_text()
    hide = (
        "\nviewer.scene.traverse(function (o) {\n"
        "  if (/^(robot|ghost)$/.test(o.name)) o.visible = false; });\n"
    )
    # three.js names each meshcat group after its path element
    text = text.replace("var ftsmcSeek", hide + "var ftsmcSeek", 1)
    out.write_text(text)
    return out


@needs_chromium
def test_exported_html_draws_the_arm_and_moves_it(arm, tmp_path):
    """In Chromium the arm's pixels differ from the robot-less page, and t=0 differs from t=3."""
    results = [fake_result("FTSMC", 4.0), fake_result("SMC", 4.0)]
    page = viewer.record_html(results, arm, tmp_path / "animation.html", fps=25)
    empty = hidden_robot_copy(page, tmp_path / "empty.html")
    shot0 = screenshot(f"file://{page}#t=0", tmp_path / "t0.png")
    shot3 = screenshot(f"file://{page}#t=3", tmp_path / "t3.png")
    shot_empty = screenshot(f"file://{empty}#t=0", tmp_path / "empty.png")
    robot_pixels = changed_pixels(shot0, shot_empty)
    moved = changed_pixels(shot0, shot3)
    total = robot_pixels.size
    # two 1.8 m arms and ghosts at this framing cover ~2 % of 800×600; 0.3 % is a safe floor
    assert robot_pixels.sum() > 0.003 * total
    assert moved.sum() > 0.003 * total
    # the motion happens where robots are drawn (in either shot), not in the background
    robot_pixels_t3 = changed_pixels(shot3, shot_empty)
    assert (moved & ~(robot_pixels | robot_pixels_t3)).sum() < 0.05 * moved.sum()


@needs_chromium
def test_exported_pendulum_html_draws_the_pole_falling(tmp_path):
    """Example 1's display: the pole drawn upright at t=0 and tilted at t=2 differ in pixels."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    angle = (0.1 * np.exp(1.5 * t))[:, None]  # falling from 0.1 rad to ~2 rad
    zero = np.zeros_like(angle)
    result = Result(
        t=t, q=angle, v=zero, q_des=zero, v_des=zero, a_des=zero, tau=zero, tau_cmd=zero,
        tau_d=zero, a=zero, s=zero, d_hat=zero, d_true=zero, obs_error=zero, controller="SMC",
    )  # fmt: skip
    page = viewer.export_animation([result], None, tmp_path / "pendulum.html", kind="pendulum")
    shot0 = screenshot(f"file://{page}#t=0", tmp_path / "p0.png")
    shot2 = screenshot(f"file://{page}#t=2", tmp_path / "p2.png")
    # a 1 m pole and bob swinging by 2 rad sweep well over 0.3 % of the image
    assert changed_pixels(shot0, shot2).sum() > 0.003 * 800 * 600
