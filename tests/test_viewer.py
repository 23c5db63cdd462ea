"""Tests of ftsmc_pin.viewer: loopback meshcat server, scene contents, HTML export in Chromium."""

from __future__ import annotations

import base64
import gzip
import json
import re
import socket
import sys
from pathlib import Path

import meshcat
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
    """The meshcat commands embedded in a page: meshcat's own export, or ours."""
    blobs = re.findall(r'base64,([A-Za-z0-9+/=]{16,})"', html)  # meshcat's own export
    commands = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    return commands + [umsgpack.unpackb(c) for c in packed_page_commands(html)]


def page_blobs(html: str) -> list[bytes]:
    """The inflated blobs of one of our pages (blob 0: small pieces; then long payloads)."""
    found = re.search(r"^var ftsmcBlobs = \[\n(.*?)\n\];$", html, re.M | re.S)
    if found is None:
        return []
    return [gzip.decompress(base64.b64decode(line.strip('",'))) for line in found[1].split("\n")]


def packed_page_commands(html: str) -> list[bytes]:
    """Our page's commands, reassembled from their (blob, offset, length) slices."""
    found = re.search(r"^var ftsmcCommands = (.*);$", html, re.M)
    if found is None:
        return []
    blobs = page_blobs(html)
    return [b"".join(blobs[b][o : o + n] for b, o, n in refs) for refs in json.loads(found[1])]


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
    # three.js names each meshcat group after its path element; the player (animation.js)
    # seeks right after applying the scene's commands
    assert text.count("var ftsmcSeek") == 1
    text = text.replace("var ftsmcSeek", hide + "var ftsmcSeek", 1)
    out.write_text(text)
    return out


@pytest.mark.slow  # a browser per page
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


@pytest.mark.slow  # a browser per page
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


# --------------------------------------------------------------------------------------------
# Mesh robots (UR5, Panda): each mesh file once in the page, ghosts in one translucent color


@pytest.fixture(scope="module", params=["ur5", "panda"])
def mesh_robot(request):
    return load_robot(request.param)


def mesh_files(robot) -> dict[str, bytes]:
    """Distinct visual mesh files of a robot: path -> bytes."""
    return {o.meshPath: Path(o.meshPath).read_bytes() for o in robot.visual_model.geometryObjects}


def test_mesh_robot_page_embeds_each_mesh_file_once_and_is_small(mesh_robot, tmp_path):
    """4 s, 2 controllers (4 robots with ghosts): every .dae once, page < 12 MB."""
    results = [
        fake_result("FTSMC", 4.0, nv=mesh_robot.nv),
        fake_result("PD", 4.0, nv=mesh_robot.nv),
    ]
    path = viewer.export_animation(results, mesh_robot, tmp_path / "animation.html")
    html = path.read_text()
    # measured 3.8 MB (UR5) and 6.1 MB (Panda); 37 MB for the UR5 with every mesh 4 times
    assert path.stat().st_size < 12e6
    blobs = page_blobs(html)
    files = set(mesh_files(mesh_robot).values())
    # Panda's two fingers share finger.dae: each distinct file is one blob (the other long
    # payloads are the label images)
    assert sorted(b for b in blobs[1:] if b in files) == sorted(files)
    assert len(set(blobs)) == len(blobs)
    assert not any(f in blobs[0] for f in files)
    commands = decode_commands(html)
    assert not [c for c in commands if c["type"] == "set_property" and c["property"] == "color"]
    objects = {c["path"]: c for c in commands if c["type"] == "set_object"}
    for actor in ("FTSMC", "PD"):
        for obj in mesh_robot.visual_model.geometryObjects:
            joint = mesh_robot.model.names[obj.parentJoint]
            for part in ("robot", "ghost"):
                assert f"/meshcat/ftsmc/{actor}/{part}/joints/{joint}/{obj.name}" in objects


def test_mesh_ghost_is_the_file_geometry_in_one_translucent_actor_color(tmp_path):
    """The UR5 ghost's forearm: the .dae as a geometry with a Phong material, opacity 0.3."""
    ur5 = load_robot("ur5")
    page = viewer.record_html([fake_result("FTSMC", 1.0, nv=6)], ur5, tmp_path / "a.html")
    commands = decode_commands(page.read_text())
    (obj,) = [o for o in ur5.visual_model.geometryObjects if o.name.startswith("forearm")]
    path = f"/meshcat/ftsmc/FTSMC/ghost/joints/{ur5.model.names[obj.parentJoint]}/{obj.name}"
    (ghost,) = [c["object"] for c in commands if c["type"] == "set_object" and c["path"] == path]
    (geometry,) = ghost["geometries"]
    assert geometry["type"] == "_meshfile_geometry" and geometry["format"] == "dae"
    assert geometry["data"] == Path(obj.meshPath).read_text()
    (material,) = ghost["materials"]
    assert ghost["object"]["material"] == material["uuid"]
    assert material["opacity"] == pytest.approx(viewer.GHOST_OPACITY) and material["transparent"]
    rgb = viewer.actor_color(0)
    assert material["color"] == viewer.bodies._rgba_int(rgb)
    robot_path = path.replace("/ghost/", "/robot/")
    (robot,) = [
        c["object"] for c in commands if c["type"] == "set_object" and c["path"] == robot_path
    ]
    assert robot["object"]["type"] == "_meshfile_object"  # the robot keeps the file's materials


@pytest.mark.slow  # a browser per page
@needs_chromium
def test_ur5_page_loads_every_command_in_chromium(tmp_path):
    """The UR5 page (multi-material .dae meshes) reports ready, with no failed command."""
    from browser import dump_dom

    ur5 = load_robot("ur5")
    page = viewer.record_html([fake_result("FTSMC", 1.0, nv=6)], ur5, tmp_path / "a.html")
    # 50 ms of page time: rendering 1M-triangle meshes in software WebGL is slow (~5 s a frame)
    dom = dump_dom(f"file://{page}", budget_ms=50, timeout=120)
    assert re.search(r'<body data-ftsmc="ready">', dom), dom[-500:]
    assert '<div id="ftsmc-error"' not in dom


@pytest.mark.slow  # a browser per page
@needs_chromium
def test_stl_mesh_robot_and_ghost_are_drawn(tmp_path):
    """mixed_arm (package:// STL + cylinder): robot and ghost pixels over the empty page."""
    from browser import dump_dom

    robot = load_robot(
        str(Path(__file__).parent / "data" / "mixed_arm" / "urdf" / "mixed_arm.urdf")
    )
    result = fake_result("FTSMC", 2.0, nv=robot.nv)
    result.q_des[:] = result.q_des + 0.5  # the ghost apart from the robot
    page = viewer.record_html([result], robot, tmp_path / "animation.html")
    assert 'data-ftsmc="ready"' in dump_dom(f"file://{page}#t=1", budget_ms=500)
    empty = hidden_robot_copy(page, tmp_path / "empty.html")
    shot = screenshot(f"file://{page}#t=1", tmp_path / "t1.png")
    shot_empty = screenshot(f"file://{empty}#t=1", tmp_path / "empty.png")
    # a 0.1 m tetrahedron, a 0.5 m rod and their ghosts: ~1 % of 800×600; 0.2 % is a floor
    assert changed_pixels(shot, shot_empty).sum() > 0.002 * 800 * 600


# --------------------------------------------------------------------------------------------
# Live: watch_live (ftsmc-pin run --meshcat) and view_robot (ftsmc-pin view)


def server_scene(view: viewer.MeshcatViewer) -> tuple[set[str], dict[str, np.ndarray]]:
    """Paths with an object, and the last transform of each path, on the server now."""
    commands = decode_commands(view.static_html())
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    transforms = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T
        for c in commands
        if c["type"] == "set_transform"
    }
    return objects, transforms


def test_watch_live_prints_url_plays_and_leaves_last_frame(arm, capsys):
    """Without waiting or holding: URL printed, both actors on the server, last poses sent."""
    results = [fake_result("FTSMC", 0.5), fake_result("SMC", 0.5)]
    with viewer.MeshcatViewer() as view:
        viewer.watch_live(results, arm, speed=10.0, wait_for_browser=False, hold=False, viewer=view)
        objects, transforms = server_scene(view)
    out = capsys.readouterr().out
    assert f"meshcat viewer: {view.url}" in out and "playing 0.5 s at 10x" in out
    for name, result in zip(("FTSMC", "SMC"), results, strict=True):
        for part in ("robot", "ghost"):
            assert f"/meshcat/ftsmc/{name}/{part}/joints/joint1/link1_0" in objects
        sent = transforms[f"/meshcat/ftsmc/{name}/robot/joints/joint2"]
        # 1e-9: float64 through msgpack, only the sin/cos rounding differs
        np.testing.assert_allclose(sent, joint_pose(arm, result.q[-1], "joint2"), atol=1e-9)


def test_watch_live_starts_and_stops_its_own_server_for_the_pendulum(capsys):
    """kind='pendulum' with no robot: it starts a loopback server, plays, and stops it."""
    t = np.arange(0.0, 0.3, 0.01)
    angle = (0.1 * np.exp(t))[:, None]
    zero = np.zeros_like(angle)
    result = Result(
        t=t, q=angle, v=zero, q_des=zero, v_des=zero, a_des=zero, tau=zero, tau_cmd=zero,
        tau_d=zero, a=zero, s=zero, d_hat=zero, d_true=zero, obs_error=zero, controller="SMC",
    )  # fmt: skip
    viewer.watch_live(
        [result], None, speed=5.0, wait_for_browser=False, hold=False, kind="pendulum"
    )
    url = re.search(r"meshcat viewer: http://127\.0\.0\.1:(\d+)/", capsys.readouterr().out)
    assert url is not None
    with socket.socket() as sock:  # the web port is free again: the server was stopped
        sock.bind(("127.0.0.1", int(url[1])))


def test_watch_live_refuses_a_robot_run_without_its_robot():
    """kind='robot' with robot=None is a ViewerError before any server starts."""
    with pytest.raises(ViewerError, match="needs the robot"):
        viewer.watch_live([fake_result("x", 0.1)], None, wait_for_browser=False, hold=False)


@pytest.mark.parametrize(
    "source", ["two_link_arm", str(Path(__file__).parent / "data/mixed_arm/urdf/mixed_arm.urdf")]
)
def test_view_robot_no_block_shows_every_geometry_at_neutral(source, capsys):
    """view_robot(block=False) (ftsmc-pin view --no-block): every visual node, neutral pose."""
    robot = load_robot(source)
    view = viewer.view_robot(source, block=False)
    try:
        assert f"meshcat viewer: {view.url}" in capsys.readouterr().out
        objects, transforms = server_scene(view)
    finally:
        view.close()
    label = viewer.scene._safe_label(robot.name, set())
    for obj in robot.visual_model.geometryObjects:
        joint = robot.model.names[obj.parentJoint]
        assert f"/meshcat/ftsmc/{label}/robot/joints/{joint}/{obj.name}" in objects
    last = robot.model.names[robot.model.njoints - 1]
    sent = transforms[f"/meshcat/ftsmc/{label}/robot/joints/{last}"]
    # 1e-9: float64 through msgpack
    np.testing.assert_allclose(sent, joint_pose(robot, robot.neutral(), last), atol=1e-9)


# --------------------------------------------------------------------------------------------
# What a newcomer sees: a time readout, a true side view, labels under their robot, framing


@pytest.mark.slow  # a browser per page
@needs_chromium
def test_animation_page_shows_its_time_readout_at_two_seek_times(arm, tmp_path):
    """Opened at #t=0.5 and at #t=2.5, headless Chromium's DOM holds the readout of that time
    (the readout is redrawn from the animation clock at each frame)."""
    from browser import dump_dom

    page = viewer.record_html([fake_result("FTSMC", 3.0)], arm, tmp_path / "a.html", fps=25)
    for seek, text in (("0.5", "t = 0.50 s"), ("2.5", "t = 2.50 s")):
        dom = dump_dom(f"file://{page}#t={seek}", budget_ms=1500)
        assert 'data-ftsmc="ready"' in dom
        found = re.search(r'<div id="ftsmc-time">([^<]*)</div>', dom)
        assert found is not None and found[1] == text, (seek, found and found[1])


def test_planar_actors_stand_along_x_and_are_seen_exactly_from_the_side(arm):
    """Planar robots (the arm, the pendulum) stand side by side in their plane of motion and
    the camera looks along +y, horizontally: a true side view where none hides another."""
    for robot in (arm, None):
        vis = meshcat.Visualizer(window=viewer.page._SceneRecorder())
        body = viewer.bodies._as_body(robot)
        scene = viewer.Scene(vis, body, ["a", "b", "c"], ghosts=False)
        assert np.all(scene.offsets[:, 1:] == 0) and np.all(np.diff(scene.offsets[:, 0]) > 0)
        # actors at least a plate apart: their boxes do not overlap
        assert np.diff(scene.offsets[:, 0]).min() > scene.plate
        look = np.subtract(scene.camera.target, scene.camera.eye)
        assert look[0] == pytest.approx(0, abs=1e-9) and look[2] == pytest.approx(0, abs=1e-9)
        assert look[1] > 0


def test_labels_sit_under_their_own_robot(arm):
    """Each label is below its own base, nearer its own actor than any neighbour."""
    for robot in (arm, None):
        vis = meshcat.Visualizer(window=viewer.page._SceneRecorder())
        scene = viewer.Scene(vis, viewer.bodies._as_body(robot), ["a", "b", "c", "d"], ghosts=False)
        labels = scene.offsets + scene.label_position
        assert np.all(labels[:, 2] < scene.body.base_bottom)
        gaps = np.linalg.norm(labels[:, None, :2] - scene.offsets[None, :, :2], axis=2)
        assert np.all(np.argmin(gaps, axis=1) == np.arange(4))


def _worst_in_view(corners: np.ndarray, eye: np.ndarray, target: np.ndarray) -> float:
    """The largest of |u|/(depth·tan 37.5°) and |r|/(depth·tan 37.5°·4/3) over the corners
    seen from ``eye`` looking at ``target``: ≤ 1 when every corner is in a 4:3 view."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_half = np.tan(np.radians(75.0) / 2)
    rel = corners - eye
    depth = rel @ forward
    return max(
        np.max(np.abs(rel @ up) / (depth * tan_half)),
        np.max(np.abs(rel @ right) / (depth * tan_half * 4 / 3)),
    )


def test_camera_frames_the_workspace_tightly():
    """fit_box puts every corner of the box in view, and the box fills the view: some corner
    would leave the view from 20 % closer."""
    lo, hi = np.array([-0.6, -0.2, -0.1]), np.array([0.9, 0.3, 1.0])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])  # fmt: skip
    for azimuth, elevation in ((0.0, 0.0), (50.0, 25.0), (75.0, 25.0)):
        cam = viewer.CameraPreset.fit_box(lo, hi, azimuth, elevation, aspect=4 / 3)
        eye, target = np.array(cam.eye), np.array(cam.target)
        assert _worst_in_view(corners, eye, target) <= 1.0
        assert _worst_in_view(corners, target + 0.8 * (eye - target), target) > 1.0


@pytest.mark.parametrize("source", ["two_link_arm", "ur5"])
def test_result_scene_frames_the_space_the_robot_sweeps(source):
    """Every joint origin along the runs is in view, and the robots fill the view: some
    joint sits beyond 45 % of the half-view from its middle (a UR5 no longer looks small)."""
    robot = load_robot(source)
    body = viewer.bodies._as_body(robot)
    one = [fake_result("A", 2.0, nv=robot.nv)]
    for runs in (one, one + [fake_result("B", 2.0, nv=robot.nv)]):
        tips = [viewer.scene._tips(body, r.q[::20]) for r in runs]
        vis = meshcat.Visualizer(window=viewer.page._SceneRecorder())
        scene = viewer.scene._result_scene(vis, runs, body, tips)
        joints = np.array(
            [
                np.asarray(pose)[:3, 3] + scene.offsets[k]
                for k, r in enumerate(runs)
                for q in r.q[::20]
                for pose in body.poses(q).values()
            ]
        )
        worst = _worst_in_view(joints, np.array(scene.camera.eye), np.array(scene.camera.target))
        assert 0.45 < worst <= 1.0, (source, len(runs), worst)


_SIGNAL_ON_ANOTHER_THREAD = """
import signal, threading, time
from ftsmc_pin.outputs import SignalGuard
from ftsmc_pin.viewer import MeshcatViewer

def send_to_this_thread():
    time.sleep(1.0)
    signal.pthread_kill(threading.get_ident(), signal.SIGTERM)

with SignalGuard():
    view = MeshcatViewer()
    try:
        threading.Thread(target=send_to_this_thread, daemon=True).start()
        start = time.monotonic()
        try:
            view.wait_for_browser()
        except BaseException as exc:
            print(type(exc).__name__, time.monotonic() - start)
    finally:
        view.close()
"""


def test_waiting_for_a_browser_ends_on_a_signal_delivered_to_another_thread():
    """The kernel may deliver SIGTERM to any thread of the process (BLAS workers, progress
    bars). A blocking receive in the main thread is then never interrupted and its Python
    handler never runs: `run --meshcat` waiting for a browser hung until killed. The wait must
    end within a poll slice of the signal."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-c", _SIGNAL_ON_ANOTHER_THREAD],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    name, seconds = proc.stdout.split()
    assert name == "Terminated"
    assert 0.9 < float(seconds) < 3.0  # signal at 1 s, noticed within a 0.1 s poll slice
