"""What the CLI and users call: play runs live, record or export the HTML animation, show a
robot, watch runs in the browser."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import meshcat
import numpy as np

from ..errors import ViewerError
from ..interfaces import FloatArray
from .bodies import RobotLike, _as_body
from .page import _SceneRecorder
from .scene import Scene, _check_results, _frames, _result_scene, _tips
from .server import MeshcatViewer

if TYPE_CHECKING:
    from ..result import Result


def play(
    viewer: MeshcatViewer,
    results: Sequence[Result],
    robot: RobotLike | None,
    speed: float = 1.0,
    fps: float = 30.0,
    target: FloatArray | None = None,
) -> Scene:
    """Build the scene in ``viewer`` and play the runs live at ``speed`` × real time.

    Args:
        viewer: an open `MeshcatViewer`.
        results: one result per controller, all of the same robot.
        robot: the robot they ran on (``None``: the pendulum of Example 1).
        speed: playback rate (2 = twice real time); > 0.
        fps: frames sent per second of wall time [1/s].
        target: the commanded end-effector path (N, 3) [m] of a task-space reference, drawn
            as the desired path (default: the end effector at y_des).

    The desired end-effector path is drawn at once, the actual one grows as the run plays.
    Returns the scene (left showing the last frame).
    """
    if not (speed > 0 and math.isfinite(speed)):
        raise ViewerError(f"speed = {speed!r} must be > 0 (1 = real time)")
    body = _as_body(robot)
    _check_results(results, body)
    times, qs, qds = _frames(results, fps / speed)
    tips = [_tips(body, q) for q in qs]
    tips_des = [_tips(body, qd) for qd in qds] if target is None else [_target(target)] * len(qs)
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
    target: FloatArray | None = None,
) -> Path:
    """Write a self-contained HTML animation of the runs (no server, works offline).

    The runs are resampled at ``fps`` [1/s] (linear interpolation of q and q_des), which keeps
    the file small, and so are the end-effector paths (the page shows the robot at those
    frames only). The page plays
    once on opening; ``animation.html#t=2.5`` opens it paused at t = 2.5 s. ``target``: the
    commanded end-effector path (N, 3) [m] of a task-space reference, drawn as the desired
    path (default: the end effector at y_des). Returns the path.
    """
    body = _as_body(robot)
    _check_results(results, body)
    times, qs, qds = _frames(results, fps)
    recorder = _SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    # The paths at the frames the page plays (the animation shows nothing in between).
    paths = []
    for q, qd in zip(qs, qds, strict=True):
        desired = (
            _tips(body, qd)
            if target is None
            else _target(target)[:: max(1, len(target) // len(times))]
        )
        paths.append((_tips(body, q), desired))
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
    target: FloatArray | None = None,
) -> Path:
    """CLI entry: write ``path`` (an ``animation.html``); ``kind="pendulum"`` for Example 1;
    ``target``: a task-space reference's commanded end-effector path (N, 3) [m]."""
    if kind not in ("robot", "pendulum"):
        raise ViewerError(f"kind = {kind!r}: use 'robot' or 'pendulum'")
    if kind == "robot" and robot is None:
        raise ViewerError("export_animation(kind='robot') needs the robot the runs were made on")
    return record_html(results, None if kind == "pendulum" else robot, path, fps, target)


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
    target: FloatArray | None = None,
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
        target: a task-space reference's commanded end-effector path (N, 3) [m], drawn as
            the desired path.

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
        scene = play(view, results, body_robot, speed=speed, target=target)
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

    ``source_robot`` is a robot source (for
    [`ftsmc_pin.robot.load_robot`][ftsmc_pin.robot.load_robot]) or a Robot.
    With ``block`` it prints the URL and waits for Ctrl-C, then stops the server; otherwise it
    returns the open viewer (close it).
    """
    if isinstance(source_robot, str):
        from ..robot import load_robot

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


def _target(target: FloatArray) -> FloatArray:
    """A commanded end-effector path as a finite (N, 3) array [m], else ViewerError."""
    points = np.asarray(target, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        raise ViewerError(f"target must be an (N, 3) array of positions [m], got {points.shape}")
    if not np.isfinite(points).all():
        raise ViewerError("target holds non-finite positions")
    return points


def _hold() -> None:
    print("press Ctrl-C to stop the viewer", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
