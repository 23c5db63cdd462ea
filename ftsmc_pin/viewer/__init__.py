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

The pendulum of Example 1 has no URDF: `PendulumBody` draws it as a box cart and a 1 m
pole (a cylinder and a bob) rotating about the cart's top by the angle x1 from the upright
(positive x1 tilts the pole towards +x).

Scene tree: ``/meshcat/ftsmc/<label>/{plate,label,robot,ghost,trace_actual,trace_desired}``;
under ``robot`` and ``ghost`` one group per Pinocchio joint (``joints/<joint name>``, placed at
``data.oMi``) holding that joint's visual geometries at their fixed placements. Only the joint
groups move, which keeps the exported animation small.

Modules: ``server`` (the meshcat server process on loopback and its client), ``bodies`` (what
an actor draws), ``scene`` (actors, ghosts, traces, labels, camera; runs → frames), ``page``
(the self-contained HTML animation; its player is ``animation.js``), ``playback`` (what the
CLI calls), ``style`` (colors and sizes).

The web server of meshcat 0.3.2 listens on every interface; `MeshcatViewer` therefore
starts its own meshcat server process bound to loopback (``127.0.0.1`` by default) on free
ports, and stops it on `MeshcatViewer.close`, on leaving its ``with`` block and at exit.
Every failure raises [`ViewerError`][ftsmc_pin.errors.ViewerError] with a message that says how to
fix it; nothing here catches an error to carry on silently, and nothing here writes or deletes
result files (the CLI saves results before any viewer starts).
"""

from __future__ import annotations

from .bodies import PendulumBody, RobotBody, RobotLike
from .playback import (
    export_animation,
    play,
    record_html,
    show,
    view_robot,
    watch_live,
)
from .scene import CameraPreset, Scene, build_scene
from .server import MeshcatViewer
from .style import ACTOR_COLORS, GHOST_OPACITY, actor_color

__all__ = [
    "ACTOR_COLORS",
    "GHOST_OPACITY",
    "CameraPreset",
    "MeshcatViewer",
    "PendulumBody",
    "RobotBody",
    "RobotLike",
    "Scene",
    "actor_color",
    "build_scene",
    "export_animation",
    "play",
    "record_html",
    "show",
    "view_robot",
    "watch_live",
]
